//! The `Gate` role: which plots may belong to a track at all.
//!
//! Variants: [`ChiSquareGate`] (the statistical "tight gate" of M8/M9) and [`WindowGate`] (the
//! fixed window in metres of today's integrators, the prior-art baseline).

mod chi_square;
mod window;

pub use chi_square::ChiSquareGate;
pub use window::WindowGate;

use crate::updater::MeasurementPrediction;

/// What the gate measured of an admitted plot–track pair; the associator's costs come from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateScore {
    /// d² = νᵀ S⁻¹ ν (for a track with several motion models: the smallest).
    pub mahalanobis2: f64,
    /// |ν|, metres (smallest over the motion models).
    pub distance_m: f64,
    /// ln |S| (S in m²) of the model with the smallest d².
    pub ln_det_s: f64,
    /// −2 ln of the plot's likelihood under the track, without the constant 2 ln 2π:
    /// d² + ln |S| for one Gaussian; −2 ln Σⱼ cⱼ exp(−(dⱼ² + ln |Sⱼ|)/2) for a track with motion
    /// models j of predicted probabilities cⱼ. The global nearest neighbour's cost.
    pub neg_log_likelihood: f64,
}

impl GateScore {
    pub fn of(p: &MeasurementPrediction) -> Self {
        let nu = p.innovation;
        let mahalanobis2 = (nu.transpose() * p.s_inv * nu)[0];
        let ln_det_s = p.s.determinant().ln();
        Self {
            mahalanobis2,
            distance_m: nu.norm(),
            ln_det_s,
            neg_log_likelihood: mahalanobis2 + ln_det_s,
        }
    }

    /// The score of a mixture of predictions (weight, prediction), weights summing to 1.
    pub fn of_mixture(parts: &[(f64, MeasurementPrediction)]) -> Option<Self> {
        let scores: Vec<(f64, GateScore)> = parts.iter().map(|(w, p)| (*w, Self::of(p))).collect();
        let best = scores
            .iter()
            .map(|(_, s)| *s)
            .min_by(|a, b| a.mahalanobis2.total_cmp(&b.mahalanobis2))?;
        // log-sum-exp of ln cⱼ − nllⱼ/2.
        let terms: Vec<f64> = scores
            .iter()
            .map(|(w, s)| w.ln() - 0.5 * s.neg_log_likelihood)
            .collect();
        let max = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !max.is_finite() {
            return None;
        }
        let lse = max + terms.iter().map(|t| (t - max).exp()).sum::<f64>().ln();
        let distance_m = scores
            .iter()
            .map(|(_, s)| s.distance_m)
            .fold(f64::INFINITY, f64::min);
        Some(Self {
            distance_m,
            neg_log_likelihood: -2.0 * lse,
            ..best
        })
    }
}

/// The role: admit(ν, S) → a score, or nothing when the plot is outside. A track with several
/// motion models admits a plot that any of its models admits (the union of the mode-matched
/// gates: the manoeuvre model's wider gate is what lets a turning aircraft keep its track).
pub trait Gate {
    fn gate(&self, p: &MeasurementPrediction) -> Option<GateScore>;
    /// The largest innovation |ν| (metres) this gate can admit when the innovation
    /// covariance's largest eigenvalue is at most `s_max_eigenvalue_m2` (used to exclude
    /// candidates before predicting them; infinite when the gate has no such bound).
    fn max_distance_m(&self, s_max_eigenvalue_m2: f64) -> f64 {
        let _ = s_max_eigenvalue_m2;
        f64::INFINITY
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::updater::inverse_spd;
    use nalgebra::{Matrix2, Vector2};

    pub(crate) fn prediction(nu: (f64, f64), s: Matrix2<f64>) -> MeasurementPrediction {
        MeasurementPrediction {
            innovation: Vector2::new(nu.0, nu.1),
            s,
            s_inv: inverse_spd(&s).unwrap(),
        }
    }

    #[test]
    fn the_score_holds_distance_mahalanobis_and_log_determinant() {
        let p = prediction((30.0, 40.0), Matrix2::new(100.0, 0.0, 0.0, 400.0));
        let s = GateScore::of(&p);
        assert!((s.distance_m - 50.0).abs() < 1e-12);
        assert!((s.mahalanobis2 - (9.0 + 4.0)).abs() < 1e-12);
        assert!((s.ln_det_s - 40000f64.ln()).abs() < 1e-12);
        assert!((s.neg_log_likelihood - (13.0 + 40000f64.ln())).abs() < 1e-12);
    }

    #[test]
    fn a_mixture_score_is_the_mixture_likelihood() {
        let a = prediction((30.0, 40.0), Matrix2::new(100.0, 0.0, 0.0, 400.0));
        let b = prediction((30.0, 40.0), Matrix2::new(900.0, 0.0, 0.0, 900.0));
        let (sa, sb) = (GateScore::of(&a), GateScore::of(&b));
        let m = GateScore::of_mixture(&[(0.75, a), (0.25, b)]).unwrap();
        let want = -2.0
            * (0.75 * (-0.5 * sa.neg_log_likelihood).exp()
                + 0.25 * (-0.5 * sb.neg_log_likelihood).exp())
            .ln();
        assert!((m.neg_log_likelihood - want).abs() < 1e-9);
        assert_eq!(m.mahalanobis2, sb.mahalanobis2);
        // One component: the plain score.
        assert_eq!(GateScore::of_mixture(&[(1.0, a)]).unwrap(), sa);
    }
}
