//! Bias estimators: the role that turns a stream of samples into each radar's
//! azimuth correction.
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
//! The variants:
//! - [`RunningMeanEstimator`] (`running-mean`): the method's recursive average of
//!   the M6 corrections of the radars that contributed to Q;
//! - [`WeightedEstimator`] (`weighted`): the linearised joint maximum likelihood,
//!   every sample weighted by its inverse covariance with the aircraft position
//!   eliminated (Schur complement), which reaches the Cramér–Rao bound;
//! - [`JointEstimator`] (`joint`): the same maximum likelihood for the model of real
//!   radars: per radar an azimuth bias, a range offset, optionally a range gain and a
//!   time-stamp offset, with the aircraft's pressure altitude converted by an
//!   atmosphere and its height eliminated per sample like its position, and a windowed
//!   χ² that says when the data contradict the model. Its module documentation has the
//!   equations, the observability analysis and the choices made.
//!
//! The running mean and the weighted estimator read only the azimuth part of a
//! sample; the fields for the joint model ([`RadarObservation::slant_range_m`], the
//! height gradients, [`EstimatorSample::velocity_mps`], [`EstimatorSample::height`])
//! are ignored by them.

pub mod aircraft_effect;
mod joint;
mod running_mean;
mod weighted;

pub use joint::{
    chi2_quantile_wilson_hilferty, height_gradients, parameter_count, solve_joint_information,
    AtmosphereEstimate, AtmosphereParameter, Consistency, JointEstimate, JointEstimator,
    JointLayout, JointParameter, JointParameterKind, JointSkips, JointState, PreparedSample,
    ATMOSPHERE_PARAMETERS, HOLD_REFRESH, PARAMETERS_PER_RADAR, UNOBSERVABLE_ATMOSPHERE_SIGMA,
    UNOBSERVABLE_SIGMA,
};
pub use running_mean::RunningMeanEstimator;
pub use weighted::WeightedEstimator;

use serde::{Deserialize, Serialize};

/// One radar's part of a used sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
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
    /// Measured slant range, metres (the range gain's column; joint only).
    #[serde(default)]
    pub slant_range_m: f64,
    /// ∂ρ/∂h at Q along Q's vertical (joint only): how a height error shows in the range.
    #[serde(default)]
    pub range_height_gradient: f64,
    /// ∂θ/∂h at Q along Q's vertical, radians per metre (joint only; ≈ 0: the vertical at Q
    /// leans away from the site, which moves Q radially).
    #[serde(default)]
    pub azimuth_height_gradient: f64,
}

/// The prior of a sample's geometric height (joint only): the reported pressure altitude
/// converted by the configured atmosphere ([`crate::atmosphere`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeightPrior {
    /// Converted height − the height Q was computed at (the reported altitude), metres.
    pub residual_m: f64,
    /// Its standard deviation, metres; 0 takes the converted height as exact (no nuisance).
    pub sigma_m: f64,
    /// ∂h/∂ΔT of the conversion at this altitude, metres per kelvin (the ISA-deviation
    /// correction's column).
    #[serde(default)]
    pub per_kelvin_m: f64,
}

/// A used sample as the estimators see it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSample {
    pub t_ns: i64,
    pub observations: Vec<RadarObservation>,
    /// The aircraft's horizontal velocity at Q (east, north of Q's tangent frame), m/s, from
    /// the plots the synchronizer interpolated; `None` when not known (joint only: no
    /// time-offset information from this sample).
    #[serde(default)]
    pub velocity_mps: Option<[f64; 2]>,
    /// The height prior; `None` keeps the height at Q's (joint only).
    #[serde(default)]
    pub height: Option<HeightPrior>,
    /// The noise covariance of `velocity_mps` (ee, en, nn), m²/s²; the joint estimator takes
    /// its expected contribution off the time offsets' information (joint only; module
    /// documentation of the joint estimator, "Errors in the velocity").
    #[serde(default)]
    pub velocity_covariance: Option<[f64; 3]>,
    /// The aircraft (a stable key per aircraft), for its transponder delay (joint only).
    #[serde(default)]
    pub aircraft: Option<u64>,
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
    pub const UNKNOWN: BiasEstimate = BiasEstimate {
        correction_rad: 0.0,
        sigma_rad: f64::INFINITY,
        samples: 0,
        observable: false,
    };
}

/// The estimator role (module documentation has the contract and equations).
pub trait BiasEstimator {
    /// Configuration name (`running-mean`, `weighted`, `joint`).
    fn name(&self) -> &'static str;
    /// Scales the accumulated statistics by `decay`, then folds in `sample`.
    fn update(&mut self, sample: &EstimatorSample, decay: f64);
    /// The current estimate for one radar.
    fn estimate(&self, radar_index: usize) -> BiasEstimate;
    /// The current estimates for all radars, by dense index.
    fn estimates(&self) -> Vec<BiasEstimate>;
}
