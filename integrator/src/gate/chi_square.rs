//! The statistical gate on the innovation.

use super::{Gate, GateScore};
use crate::updater::MeasurementPrediction;

/// Admit when d² = νᵀ S⁻¹ ν ≤ γ, γ the χ² quantile with 2 degrees of freedom at the gate
/// probability P_G: for 2 degrees of freedom the χ² distribution is exponential, so
/// γ = −2 ln(1 − P_G) exactly (9.21 at 99 %, 13.8 at 99.9 %). A true plot falls outside with
/// probability 1 − P_G.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChiSquareGate {
    pub threshold: f64,
}

impl ChiSquareGate {
    /// `None` unless 0 < probability < 1.
    pub fn from_probability(probability: f64) -> Option<Self> {
        (probability > 0.0 && probability < 1.0).then(|| Self {
            threshold: -2.0 * (-probability).ln_1p(),
        })
    }
}

impl Gate for ChiSquareGate {
    fn gate(&self, p: &MeasurementPrediction) -> Option<GateScore> {
        let score = GateScore::of(p);
        (score.mahalanobis2 <= self.threshold).then_some(score)
    }
    /// νᵀS⁻¹ν ≥ |ν|²/λ_max(S), so d² ≤ γ needs |ν| ≤ √(γ λ_max).
    fn max_distance_m(&self, s_max_eigenvalue_m2: f64) -> f64 {
        (self.threshold * s_max_eigenvalue_m2.max(0.0)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gate::tests::prediction;
    use nalgebra::Matrix2;

    #[test]
    fn the_threshold_is_the_chi_square_quantile() {
        assert!((ChiSquareGate::from_probability(0.99).unwrap().threshold - 9.2103).abs() < 1e-4);
        assert!((ChiSquareGate::from_probability(0.999).unwrap().threshold - 13.8155).abs() < 1e-4);
        assert!(ChiSquareGate::from_probability(1.0).is_none());
        assert!(ChiSquareGate::from_probability(0.0).is_none());
        assert!(ChiSquareGate::from_probability(f64::NAN).is_none());
    }

    #[test]
    fn the_gate_is_an_ellipse_shaped_by_s() {
        let g = ChiSquareGate::from_probability(0.99).unwrap();
        // σ = 100 m along x, 300 m along y: 3σ along y is inside, 3.1σ along x is not.
        let s = Matrix2::new(100.0f64.powi(2), 0.0, 0.0, 300.0f64.powi(2));
        assert!(g.gate(&prediction((0.0, 900.0), s)).is_some());
        assert!(g.gate(&prediction((310.0, 0.0), s)).is_none());
        assert!(g.gate(&prediction((250.0, 500.0), s)).is_some()); // 6.25 + 2.78 = 9.03
    }
}
