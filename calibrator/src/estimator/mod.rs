//! Bias estimators: the role that turns a stream of samples into each radar's
//! azimuth correction (issue 3, item 3).
//!
//! # The contract ([`BiasEstimator`])
//! An estimator receives, per used sample k, an [`EstimatorSample`]: for every radar
//! i of the sample, its M6 correction θᵢₖ = az_i(Qₖ) − θ_meas,ik (method rule M6),
//! and the measurement model linearised at Qₖ:
//!
//!   ρ_ik = ρᵢ(pₖ) + n_ρ,  θ_ik = θᵢ(pₖ) + βᵢ + n_θ,  Rᵢ = diag(σ_ρᵢ², σ_θᵢ²),
//!
//! with pₖ the aircraft's horizontal position (east, north in the tangent frame at
//! Qₖ, at the reported altitude), βᵢ = measured − true azimuth (the bias; the
//! correction is −βᵢ), residuals yᵢₖ = (ρ_ik − ρᵢ(Qₖ), θ_ik − θᵢ(Qₖ)) and gradients
//! ∂ρᵢ/∂p, ∂θᵢ/∂p. Before folding a sample in it multiplies everything accumulated
//! by the forgetting factor `decay` ∈ (0, 1] (1 without forgetting). It reports
//! per radar a [`BiasEstimate`]: correction, its standard deviation, samples used
//! and whether the samples observe the bias at all.
//!
//! The two variants:
//! - [`RunningMeanEstimator`] (`running-mean`): the method's recursive average of
//!   the M6 corrections of the radars that contributed to Q;
//! - [`WeightedEstimator`] (`weighted`): the linearised joint maximum likelihood,
//!   every sample weighted by its inverse covariance with the aircraft position
//!   eliminated (Schur complement), which reaches the Cramér–Rao bound.

mod running_mean;
mod weighted;

pub use running_mean::RunningMeanEstimator;
pub use weighted::WeightedEstimator;

use serde::{Deserialize, Serialize};

/// One radar's part of a used sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadarObservation {
    /// Dense radar index.
    pub radar_index: usize,
    /// True when the radar contributed to Q under the method's rules (M1–M5); the
    /// running mean averages only these radars' M6 corrections.
    pub contributes: bool,
    /// M6: azimuth of Q from the site − measured azimuth, radians (= −yθ).
    pub m6_correction_rad: f64,
    /// Measured − modelled slant range at Q, metres.
    pub range_residual_m: f64,
    /// Measured − modelled azimuth at Q, radians (bias + noise).
    pub azimuth_residual_rad: f64,
    /// ∂ρ/∂(east, north) at Q, per metre.
    pub range_gradient: [f64; 2],
    /// ∂θ/∂(east, north) at Q, radians per metre.
    pub azimuth_gradient: [f64; 2],
    pub sigma_range_m: f64,
    pub sigma_azimuth_rad: f64,
}

/// A used sample as the estimators see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSample {
    pub t_ns: i64,
    pub observations: Vec<RadarObservation>,
}

/// One estimator's view of one radar.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BiasEstimate {
    /// Correction to add to measured azimuths, radians (−bias); 0 when unknown.
    pub correction_rad: f64,
    /// Its standard deviation, radians; infinite when not known (unobservable, or
    /// the running mean with fewer than two samples).
    pub sigma_rad: f64,
    /// Samples this estimator used for this radar.
    pub samples: u64,
    /// False when the samples cannot observe the bias (never inverted).
    pub observable: bool,
}

impl BiasEstimate {
    pub const UNKNOWN: BiasEstimate =
        BiasEstimate { correction_rad: 0.0, sigma_rad: f64::INFINITY, samples: 0, observable: false };
}

/// The estimator role (module documentation has the contract and equations).
pub trait BiasEstimator {
    /// Configuration name (`running-mean`, `weighted`).
    fn name(&self) -> &'static str;
    /// Scales the accumulated statistics by `decay`, then folds in `sample`.
    fn update(&mut self, sample: &EstimatorSample, decay: f64);
    /// The current estimate for one radar.
    fn estimate(&self, radar_index: usize) -> BiasEstimate;
    /// The current estimates for all radars, by dense index.
    fn estimates(&self) -> Vec<BiasEstimate>;
}
