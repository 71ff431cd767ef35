//! The `Predictor` role: a track's state carried to another instant.

use crate::types::{dt_s, GaussianState, ImmState, MODES};
use nalgebra::{Matrix2, Matrix4, Vector4};

/// The role: prior → prediction at t (the same for every motion model j):
///
/// xⱼ(t) = Fⱼ(Δt) x⁰ⱼ,  Pⱼ(t) = Fⱼ(Δt) P⁰ⱼ Fⱼ(Δt)ᵀ + Qⱼ(|Δt|),  Δt = t − t_state (seconds),
///
/// where (x⁰ⱼ, P⁰ⱼ) is the prior as seen by model j (for the IMM, after mixing). A negative Δt
/// (an out-of-sequence plot) runs the model backwards and still *adds* Q(|Δt|).
pub trait Predictor {
    fn predict(&self, prior: &ImmState, t_utc_ns: i64) -> ImmState;
    /// One model's prediction without mixing (retrodiction).
    fn predict_mode(&self, mode: usize, prior: &GaussianState, t_utc_ns: i64) -> GaussianState;
    /// Fⱼ(Δt), for the cross-covariance of a retrodicted (out-of-sequence) update.
    fn transition_matrix(&self, mode: usize, dt_s: f64) -> Matrix4<f64>;
}

/// A linear motion model of the state (x, y, vx, vy) in the plane (x east, y north).
///
/// Both variants use continuous white-noise acceleration of density q (m²/s³):
/// Q = q [[Δt³/3 I, Δt²/2 I], [Δt²/2 I, Δt I]]. This form (not the piecewise-constant "discrete
/// white noise" one) composes: predicting by Δt₁ then Δt₂ gives the Q of Δt₁ + Δt₂, which
/// matters when several radars update a track at irregular, often sub-second, intervals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionModel {
    /// F = [[I, Δt I], [0, I]].
    ConstantVelocity { accel_psd_m2_per_s3: f64 },
    /// Coordinated turn at a known rate ω (rad/s, positive = anticlockwise = left turn):
    /// the velocity turns by ωΔt, the position follows the arc,
    /// F = [[1, 0, s/ω, −(1−c)/ω], [0, 1, (1−c)/ω, s/ω], [0, 0, c, −s], [0, 0, s, c]],
    /// s = sin ωΔt, c = cos ωΔt.
    CoordinatedTurn {
        turn_rate_rad_s: f64,
        accel_psd_m2_per_s3: f64,
    },
}

impl MotionModel {
    pub fn transition(&self, dt: f64) -> Matrix4<f64> {
        let mut f = Matrix4::identity();
        match *self {
            MotionModel::CoordinatedTurn {
                turn_rate_rad_s: w, ..
            } if (w * dt).abs() > 1e-9 => {
                let (s, c) = (w * dt).sin_cos();
                f[(0, 2)] = s / w;
                f[(0, 3)] = -(1.0 - c) / w;
                f[(1, 2)] = (1.0 - c) / w;
                f[(1, 3)] = s / w;
                f[(2, 2)] = c;
                f[(2, 3)] = -s;
                f[(3, 2)] = s;
                f[(3, 3)] = c;
            }
            _ => {
                f[(0, 2)] = dt;
                f[(1, 3)] = dt;
            }
        }
        f
    }

    fn psd(&self) -> f64 {
        match *self {
            MotionModel::ConstantVelocity {
                accel_psd_m2_per_s3,
            } => accel_psd_m2_per_s3,
            MotionModel::CoordinatedTurn {
                accel_psd_m2_per_s3,
                ..
            } => accel_psd_m2_per_s3,
        }
    }

    pub fn process_noise(&self, dt: f64) -> Matrix4<f64> {
        let dt = dt.abs();
        let q = self.psd();
        let (a, b, c) = (q * dt.powi(3) / 3.0, q * dt * dt / 2.0, q * dt);
        let i = Matrix2::<f64>::identity();
        let mut out = Matrix4::zeros();
        out.fixed_view_mut::<2, 2>(0, 0).copy_from(&(i * a));
        out.fixed_view_mut::<2, 2>(0, 2).copy_from(&(i * b));
        out.fixed_view_mut::<2, 2>(2, 0).copy_from(&(i * b));
        out.fixed_view_mut::<2, 2>(2, 2).copy_from(&(i * c));
        out
    }

    pub fn predict(&self, prior: &GaussianState, t_utc_ns: i64) -> GaussianState {
        let dt = dt_s(t_utc_ns, prior.t_utc_ns);
        if dt == 0.0 {
            return GaussianState { t_utc_ns, ..*prior };
        }
        let f = self.transition(dt);
        let p = f * prior.p * f.transpose() + self.process_noise(dt);
        GaussianState {
            x: f * prior.x,
            p: (p + p.transpose()) * 0.5,
            t_utc_ns,
        }
    }
}

/// Interacting multiple model prediction (Blom & Bar-Shalom) with the three models of air
/// traffic: 0 quiet constant velocity (q₀ ≈ (1–3 m/s²)²·s: straight flight, speed changes),
/// 1 and 2 coordinated turns left and right at a nominal rate ω (≈ rate-one, 3°/s) with a
/// larger q that absorbs the difference between ω and the real rate. The filter follows a
/// straight leg as precisely as a constant-velocity filter and a turn without losing the
/// aircraft; its gate is the union of the models' gates.
///
/// Model switching is a continuous-time Markov chain: quiet → each of the K = 2 turns at rate
/// λ/K (λ = 1/τ_quiet), a turn → quiet at rate μ = 1/τ_turn. For any Δt, with
/// a = μ/(λ+μ) + λ/(λ+μ) e^{−(λ+μ)Δt} and b = μ/(λ+μ) (1 − e^{−(λ+μ)Δt}):
/// p(Q→Q) = a, p(Q→Tₖ) = (1−a)/K, p(Tₖ→Q) = b, p(Tₖ→Tₖ) = (1−b)/K + (1−1/K) e^{−μΔt},
/// p(Tₖ→Tₗ) = (1−b)/K − e^{−μΔt}/K (exact, so it composes like Q).
///
/// Mixing: cⱼ = Σᵢ pᵢⱼ μᵢ (the predicted model probabilities), μᵢ|ⱼ = pᵢⱼ μᵢ / cⱼ,
/// x⁰ⱼ = Σᵢ μᵢ|ⱼ xᵢ, P⁰ⱼ = Σᵢ μᵢ|ⱼ (Pᵢ + (xᵢ − x⁰ⱼ)(xᵢ − x⁰ⱼ)ᵀ); then each model predicts as in
/// [`Predictor`]. With identical models this is exactly a single filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImmPredictor {
    pub models: [MotionModel; MODES],
    /// Mean time in the quiet model and in a turn, seconds.
    pub quiet_mean_s: f64,
    pub turn_mean_s: f64,
}

impl ImmPredictor {
    /// pᵢⱼ(Δt).
    pub fn switching(&self, dt: f64) -> [[f64; MODES]; MODES] {
        let k = (MODES - 1) as f64;
        let lambda = 1.0 / self.quiet_mean_s;
        let mu = 1.0 / self.turn_mean_s;
        let total = lambda + mu;
        let e = (-total * dt.abs()).exp();
        let a = mu / total + lambda / total * e;
        let b = mu / total * (1.0 - e);
        let em = (-mu * dt.abs()).exp();
        let mut p = [[0.0; MODES]; MODES];
        for (i, row) in p.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = match (i, j) {
                    (0, 0) => a,
                    (0, _) => (1.0 - a) / k,
                    (_, 0) => b,
                    (i, j) if i == j => (1.0 - b) / k + (1.0 - 1.0 / k) * em,
                    _ => ((1.0 - b) / k - em / k).max(0.0),
                };
            }
        }
        p
    }

    /// The stationary model probabilities, the prior of a new track: τ_quiet/(τ_quiet + τ_turn)
    /// for the quiet model, the rest shared by the turns.
    pub fn stationary(&self) -> [f64; MODES] {
        let quiet = self.quiet_mean_s / (self.quiet_mean_s + self.turn_mean_s);
        let mut out = [(1.0 - quiet) / (MODES - 1) as f64; MODES];
        out[0] = quiet;
        out
    }
}

impl Predictor for ImmPredictor {
    fn predict(&self, prior: &ImmState, t_utc_ns: i64) -> ImmState {
        let dt = dt_s(t_utc_ns, prior.t_utc_ns());
        let p = self.switching(dt);
        let c: [f64; MODES] =
            std::array::from_fn(|j| (0..MODES).map(|i| p[i][j] * prior.probabilities[i]).sum());
        let mut modes = prior.modes;
        for j in 0..MODES {
            let w: [f64; MODES] = if c[j] > 1e-300 {
                std::array::from_fn(|i| p[i][j] * prior.probabilities[i] / c[j])
            } else {
                prior.probabilities
            };
            let mut x = Vector4::zeros();
            for (m, wi) in prior.modes.iter().zip(w) {
                x += m.x * wi;
            }
            let mut cov = Matrix4::zeros();
            for (m, wi) in prior.modes.iter().zip(w) {
                let d = m.x - x;
                cov += (m.p + d * d.transpose()) * wi;
            }
            let mixed = GaussianState {
                x,
                p: cov,
                t_utc_ns: prior.t_utc_ns(),
            };
            modes[j] = self.models[j].predict(&mixed, t_utc_ns);
        }
        let total: f64 = c.iter().sum();
        let probabilities = if total > 0.0 {
            c.map(|v| v / total)
        } else {
            prior.probabilities
        };
        ImmState {
            modes,
            probabilities,
        }
    }

    fn predict_mode(&self, mode: usize, prior: &GaussianState, t_utc_ns: i64) -> GaussianState {
        self.models[mode.min(MODES - 1)].predict(prior, t_utc_ns)
    }

    fn transition_matrix(&self, mode: usize, dt_s: f64) -> Matrix4<f64> {
        self.models[mode.min(MODES - 1)].transition(dt_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> GaussianState {
        GaussianState {
            x: Vector4::new(1000.0, -2000.0, 100.0, 50.0),
            p: Matrix4::from_diagonal(&Vector4::new(100.0, 100.0, 25.0, 25.0)),
            t_utc_ns: 1_000_000_000,
        }
    }

    #[test]
    fn constant_velocity_moves_the_mean_and_grows_the_covariance() {
        let m = MotionModel::ConstantVelocity {
            accel_psd_m2_per_s3: 4.0,
        };
        let out = m.predict(&state(), 5_000_000_000);
        assert_eq!(out.x, Vector4::new(1400.0, -1800.0, 100.0, 50.0));
        // Var(x) = 100 + 16·25 + 4·64/3.
        assert!((out.p[(0, 0)] - (100.0 + 400.0 + 4.0 * 64.0 / 3.0)).abs() < 1e-9);
        assert!((out.p[(2, 2)] - (25.0 + 16.0)).abs() < 1e-9);
        assert!((out.p[(0, 2)] - (4.0 * 25.0 + 4.0 * 16.0 / 2.0)).abs() < 1e-9);
    }

    #[test]
    fn prediction_composes_and_retrodiction_adds_noise() {
        for m in [
            MotionModel::ConstantVelocity {
                accel_psd_m2_per_s3: 9.0,
            },
            MotionModel::CoordinatedTurn {
                turn_rate_rad_s: 0.05,
                accel_psd_m2_per_s3: 9.0,
            },
        ] {
            let once = m.predict(&state(), 7_000_000_000);
            let twice = m.predict(&m.predict(&state(), 2_500_000_000), 7_000_000_000);
            assert!((once.x - twice.x).norm() < 1e-9);
            let back = m.predict(&state(), 0);
            assert!(back.p[(0, 0)] > state().p[(0, 0)]);
            let there_and_back = m.predict(&m.predict(&state(), 0), 1_000_000_000);
            assert!((there_and_back.x - state().x).norm() < 1e-9);
        }
    }

    #[test]
    fn a_coordinated_turn_follows_the_circle() {
        // 100 m/s north, turning left at 0.1 rad/s: a circle of radius 1 km centred 1 km west.
        let m = MotionModel::CoordinatedTurn {
            turn_rate_rad_s: 0.1,
            accel_psd_m2_per_s3: 0.0,
        };
        let s = GaussianState {
            x: Vector4::new(0.0, 0.0, 0.0, 100.0),
            p: Matrix4::zeros(),
            t_utc_ns: 0,
        };
        let quarter = m.predict(&s, (std::f64::consts::FRAC_PI_2 / 0.1 * 1e9) as i64);
        assert!(
            (quarter.x - Vector4::new(-1000.0, 1000.0, -100.0, 0.0)).norm() < 1e-3,
            "{}",
            quarter.x
        );
    }

    fn imm() -> ImmPredictor {
        ImmPredictor {
            models: [
                MotionModel::ConstantVelocity {
                    accel_psd_m2_per_s3: 1.0,
                },
                MotionModel::CoordinatedTurn {
                    turn_rate_rad_s: 0.05,
                    accel_psd_m2_per_s3: 50.0,
                },
                MotionModel::CoordinatedTurn {
                    turn_rate_rad_s: -0.05,
                    accel_psd_m2_per_s3: 50.0,
                },
            ],
            quiet_mean_s: 60.0,
            turn_mean_s: 20.0,
        }
    }

    #[test]
    fn switching_probabilities_are_stochastic_compose_and_tend_to_the_stationary_ones() {
        let p = imm();
        let (a, b, ab) = (p.switching(3.0), p.switching(2.0), p.switching(5.0));
        for i in 0..MODES {
            assert!((a[i].iter().sum::<f64>() - 1.0).abs() < 1e-12);
            for j in 0..MODES {
                let composed: f64 = (0..MODES).map(|k| a[i][k] * b[k][j]).sum();
                assert!((composed - ab[i][j]).abs() < 1e-12, "{i} {j}");
                assert!(a[i][j] >= 0.0);
            }
        }
        let far = p.switching(1e6);
        let st = p.stationary();
        assert_eq!(st, [0.75, 0.125, 0.125]);
        for row in far {
            for j in 0..MODES {
                assert!((row[j] - st[j]).abs() < 1e-9);
            }
        }
        let zero = p.switching(0.0);
        for (i, row) in zero.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn identical_models_make_the_imm_a_single_filter() {
        let cv = MotionModel::ConstantVelocity {
            accel_psd_m2_per_s3: 9.0,
        };
        let p = ImmPredictor {
            models: [cv; MODES],
            quiet_mean_s: 60.0,
            turn_mean_s: 20.0,
        };
        let out = p
            .predict(&ImmState::uniform(state(), [0.3, 0.3, 0.4]), 4_000_000_000)
            .combined();
        let single = cv.predict(&state(), 4_000_000_000);
        assert!((out.x - single.x).norm() < 1e-9 && (out.p - single.p).norm() < 1e-6);
    }

    #[test]
    fn the_turn_models_bend_the_prediction_both_ways() {
        let out = imm().predict(
            &ImmState::uniform(state(), imm().stationary()),
            11_000_000_000,
        );
        let straight = out.modes[0].x;
        // Velocity (100, 50) turned left (anticlockwise) and right.
        assert!(out.modes[1].x[3] > straight[3] && out.modes[2].x[3] < straight[3]);
        assert!((out.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
