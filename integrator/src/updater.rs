//! The `Updater` role: a predicted state corrected by a measurement.

use crate::types::{GaussianState, ImmState, Measurement, MODES};
use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2};

/// The measurement predicted from a state: innovation ν = z − H x̂, its covariance
/// S = H P̂ Hᵀ + R and S⁻¹ (the gate and the associator work on these).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementPrediction {
    pub innovation: Vector2<f64>,
    pub s: Matrix2<f64>,
    pub s_inv: Matrix2<f64>,
}

/// The role. For each motion model j of the predicted state:
///
/// νⱼ = z − H x̂ⱼ, Sⱼ = H P̂ⱼ Hᵀ + R, Kⱼ = P̂ⱼ Hᵀ Sⱼ⁻¹, xⱼ = x̂ⱼ + Kⱼ νⱼ,
/// Pⱼ = (I − Kⱼ H) P̂ⱼ (I − Kⱼ H)ᵀ + Kⱼ R Kⱼᵀ (Joseph form),
///
/// and the model probabilities μⱼ ∝ cⱼ N(νⱼ; 0, Sⱼ). The gate and the associator work on the
/// mode-matched measurement predictions (νⱼ, Sⱼ).
pub trait Updater {
    /// Per motion model; `None` when an S is not positive definite (a degenerate measurement).
    fn predict_measurement(
        &self,
        predicted: &ImmState,
        m: &Measurement,
    ) -> Option<[MeasurementPrediction; MODES]>;
    fn update(&self, predicted: &ImmState, m: &Measurement) -> Option<ImmState>;
}

/// The linear Kalman filter per model, position-only measurement H = [I₂ 0], with the IMM's
/// model-probability update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImmKalmanUpdater;

pub(crate) fn h() -> Matrix2x4<f64> {
    Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

/// S⁻¹ of a 2×2 covariance when it is positive definite.
pub(crate) fn inverse_spd(s: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let det = s.determinant();
    if !(det.is_finite() && det > 0.0 && s[(0, 0)] > 0.0) {
        return None;
    }
    s.try_inverse()
}

/// ν, S, S⁻¹ of one Gaussian.
pub fn predict_gaussian(
    predicted: &GaussianState,
    m: &Measurement,
) -> Option<MeasurementPrediction> {
    let s = predicted.p.fixed_view::<2, 2>(0, 0).into_owned() + m.r;
    let s = (s + s.transpose()) * 0.5;
    let s_inv = inverse_spd(&s)?;
    Some(MeasurementPrediction {
        innovation: m.z - predicted.position(),
        s,
        s_inv,
    })
}

/// One Kalman update, and the log-likelihood ln N(ν; 0, S) of the measurement.
pub fn kalman_update(predicted: &GaussianState, m: &Measurement) -> Option<(GaussianState, f64)> {
    let mp = predict_gaussian(predicted, m)?;
    let h = h();
    let k = predicted.p * h.transpose() * mp.s_inv;
    let x = predicted.x + k * mp.innovation;
    let ikh = Matrix4::identity() - k * h;
    let p = ikh * predicted.p * ikh.transpose() + k * m.r * k.transpose();
    let d2 = (mp.innovation.transpose() * mp.s_inv * mp.innovation)[0];
    let log_likelihood =
        -0.5 * d2 - 0.5 * mp.s.determinant().ln() - (2.0 * std::f64::consts::PI).ln();
    Some((
        GaussianState {
            x,
            p: (p + p.transpose()) * 0.5,
            t_utc_ns: predicted.t_utc_ns,
        },
        log_likelihood,
    ))
}

impl Updater for ImmKalmanUpdater {
    fn predict_measurement(
        &self,
        predicted: &ImmState,
        m: &Measurement,
    ) -> Option<[MeasurementPrediction; MODES]> {
        let mut out = [predict_gaussian(&predicted.modes[0], m)?; MODES];
        for (j, o) in out.iter_mut().enumerate().skip(1) {
            *o = predict_gaussian(&predicted.modes[j], m)?;
        }
        Some(out)
    }

    fn update(&self, predicted: &ImmState, m: &Measurement) -> Option<ImmState> {
        let mut modes = predicted.modes;
        let mut log_w = [f64::NEG_INFINITY; MODES];
        for j in 0..MODES {
            let (post, ll) = kalman_update(&predicted.modes[j], m)?;
            modes[j] = post;
            log_w[j] = predicted.probabilities[j].ln() + ll;
        }
        let max = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !max.is_finite() {
            return None;
        }
        let w = log_w.map(|l| (l - max).exp());
        let total: f64 = w.iter().sum();
        // A floor keeps a model from dying out numerically during a long straight leg.
        let mut probabilities = w.map(|v| (v / total).max(1e-9));
        let total: f64 = probabilities.iter().sum();
        probabilities = probabilities.map(|v| v / total);
        let out = ImmState {
            modes,
            probabilities,
        };
        out.is_finite().then_some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::PlotOrigin;
    use nalgebra::Vector4;

    fn origin() -> PlotOrigin {
        PlotOrigin {
            radar_id: 1,
            radar_index: 0,
            sequence: 1,
            published_mono_ns: 0,
            truth_id: 0,
            mode_s_address: None,
            altitude_m: None,
            ..Default::default()
        }
    }

    fn measurement(z: (f64, f64), var: f64) -> Measurement {
        Measurement {
            z: Vector2::new(z.0, z.1),
            r: Matrix2::from_diagonal(&Vector2::new(var, var)),
            t_utc_ns: 5,
            origin: origin(),
        }
    }

    #[test]
    fn equal_variances_meet_half_way_and_the_variance_halves() {
        let prior = GaussianState {
            x: Vector4::new(0.0, 0.0, 10.0, 0.0),
            p: Matrix4::from_diagonal(&Vector4::new(100.0, 100.0, 1.0, 1.0)),
            t_utc_ns: 5,
        };
        let m = measurement((20.0, -10.0), 100.0);
        let (post, _) = kalman_update(&prior, &m).unwrap();
        assert!((post.x[0] - 10.0).abs() < 1e-12 && (post.x[1] + 5.0).abs() < 1e-12);
        assert!((post.p[(0, 0)] - 50.0).abs() < 1e-9);
        assert_eq!(
            post.x[2], 10.0,
            "no position-velocity correlation, velocity unchanged"
        );
        let imm = ImmState::uniform(prior, [0.5, 0.25, 0.25]);
        let mp = ImmKalmanUpdater.predict_measurement(&imm, &m).unwrap()[1];
        assert_eq!(mp.s, Matrix2::from_diagonal(&Vector2::new(200.0, 200.0)));
        let out = ImmKalmanUpdater.update(&imm, &m).unwrap();
        assert!((out.combined().x - post.x).norm() < 1e-12);
    }

    #[test]
    fn the_model_that_explains_the_plot_gains_probability() {
        let quiet = GaussianState {
            x: Vector4::zeros(),
            p: Matrix4::from_diagonal(&Vector4::new(100.0, 100.0, 1.0, 1.0)),
            t_utc_ns: 5,
        };
        let wide = GaussianState {
            p: Matrix4::from_diagonal(&Vector4::new(1e4, 1e4, 100.0, 100.0)),
            ..quiet
        };
        let s = ImmState {
            modes: [quiet, wide, wide],
            probabilities: [0.9, 0.05, 0.05],
        };
        let near = ImmKalmanUpdater
            .update(&s, &measurement((5.0, 5.0), 100.0))
            .unwrap();
        assert!(near.probabilities[0] > 0.9);
        let far = ImmKalmanUpdater
            .update(&s, &measurement((150.0, 0.0), 100.0))
            .unwrap();
        assert!(
            far.probabilities[1] + far.probabilities[2] > 0.5,
            "{:?}",
            far.probabilities
        );
        assert!((far.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_degenerate_innovation_covariance_is_refused() {
        let prior = GaussianState {
            x: Vector4::zeros(),
            p: Matrix4::zeros(),
            t_utc_ns: 0,
        };
        let m = Measurement {
            z: Vector2::zeros(),
            r: Matrix2::zeros(),
            t_utc_ns: 0,
            origin: origin(),
        };
        assert!(ImmKalmanUpdater
            .update(&ImmState::uniform(prior, [0.5, 0.25, 0.25]), &m)
            .is_none());
    }
}
