//! The calibrator's configuration, with the defaults the product ships and the
//! validation [`crate::Calibrator::new`] runs.

use serde::{Deserialize, Serialize};

/// Which estimator's value is *the* published correction. Both are always
/// computed and reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// The method's recursive average of M6 corrections ([`crate::estimator::RunningMeanEstimator`]).
    RunningMean,
    /// Inverse-covariance weighted, jointly per sample ([`crate::estimator::WeightedEstimator`]).
    Weighted,
    /// Azimuth bias, range offset, range gain and time offset per radar, with the height
    /// eliminated per sample ([`crate::estimator::JointEstimator`]); computed only when
    /// selected. The default: every real radar has range and time errors besides the azimuth,
    /// and the azimuth-only estimators turn them into azimuth errors of 5–15 σ.
    #[default]
    Joint,
}

impl EstimatorKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::RunningMean => "running-mean",
            Self::Weighted => "weighted",
            Self::Joint => "joint",
        }
    }
}

/// The joint estimator ([`crate::estimator::JointEstimator`]): which parameters it
/// estimates, the atmosphere its height prior comes from, and its consistency test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct JointConfig {
    /// Parameters besides the azimuth bias (range offset, time offset and the common
    /// atmosphere corrections and the range gain on).
    pub layout: crate::estimator::JointLayout,
    /// The ISA deviation the pressure altitudes are converted under, kelvin, in [−60, 60].
    pub isa_deviation_k: f64,
    /// Geoid height of the area (geoid above the ellipsoid), metres, |N| ≤ 150.
    pub geoid_height_m: f64,
    /// σ₀ of the height prior, independent from aircraft to aircraft: altimeter, report
    /// quantisation, local pressure differences; metres (≥ 0). What all aircraft share (the
    /// sea-level pressure, the air's temperature) is the atmosphere correction's, not this.
    pub height_sigma_m: f64,
    /// σ of the local ISA deviation about the common one, kelvin (≥ 0): adds σ_ΔT·∂h/∂ΔT to
    /// the prior, growing with altitude. Both σ 0: the converted height (with the common
    /// corrections) is taken as exact.
    pub isa_deviation_sigma_k: f64,
    /// σ of each aircraft's transponder delay, metres (≥ 0; 0: not modelled): a range error
    /// the same in every radar and every sample of the aircraft, eliminated per aircraft
    /// ([`crate::estimator::aircraft_effect`]). Default 25 m: ICAO's ±0.25 µs (Mode S) to
    /// ±0.5 µs (Mode A/C) reply-delay tolerance is ±37 to ±75 m.
    pub transponder_delay_sigma_m: f64,
    /// Samples in the χ² window (the window holds between half and all of them), ≥ 2.
    pub window_samples: u64,
    /// χ² quantile above which the window says model mismatch, in (0, 1).
    pub mismatch_probability: f64,
}

impl Default for JointConfig {
    fn default() -> Self {
        Self {
            layout: crate::estimator::JointLayout::default(),
            isa_deviation_k: 0.0,
            geoid_height_m: 0.0,
            height_sigma_m: 50.0,
            isa_deviation_sigma_k: 2.0,
            transponder_delay_sigma_m: 25.0,
            window_samples: 400,
            mismatch_probability: 0.999,
        }
    }
}

impl JointConfig {
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    pub fn atmosphere(&self) -> crate::atmosphere::Atmosphere {
        crate::atmosphere::Atmosphere {
            isa_deviation_k: self.isa_deviation_k,
            geoid_height_m: self.geoid_height_m,
        }
    }

    /// The height prior σ at a pressure altitude: √(σ₀² + (σ_ΔT ∂h/∂ΔT)²).
    pub fn height_sigma_at_m(&self, pressure_altitude_m: f64) -> f64 {
        self.atmosphere().height_sigma_m(
            pressure_altitude_m,
            self.isa_deviation_sigma_k,
            0.0,
            self.height_sigma_m,
        )
    }
}

/// Forgetting factor, so that a bias that drifts is followed (docs/method.md, "What the
/// source leaves open", "Recursive averaging"). Applied to both estimators' accumulated statistics before
/// each new sample; never to the Cramér–Rao bound, which is the bound of all
/// samples used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Forgetting {
    /// Plain accumulation: every sample weighs the same forever.
    #[default]
    None,
    /// Everything accumulated so far is multiplied by λ ∈ (0, 1] at every sample.
    PerSample { lambda: f64 },
    /// … by λ^Δt, Δt the seconds since the previous sample (λ ∈ (0, 1]): the memory
    /// is a time span, whatever the traffic.
    PerSecond { lambda: f64 },
}

impl Forgetting {
    /// The factor to apply before a sample that comes `dt_s` after the previous one.
    pub fn decay(self, dt_s: f64) -> f64 {
        match self {
            Self::None => 1.0,
            Self::PerSample { lambda } => lambda,
            Self::PerSecond { lambda } => lambda.powf(dt_s.max(0.0)),
        }
    }
}

/// How the other radars' plots are brought to the reference plot's time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SyncMode {
    /// Interpolate the other radars' consecutive plots of the aircraft linearly in
    /// each radar's own local east-north-up frame (exact for straight flight).
    #[default]
    Interpolate,
    /// Use only plots measured within `tolerance_ns` of each other, as they are (no
    /// interpolation). For scenarios whose radars see each aircraft at the same
    /// instants: a test or benchmark compares it with `Interpolate` to measure the
    /// error interpolation adds.
    Simultaneous { tolerance_ns: i64 },
}

/// Synchronized samples (docs/method.md, "What the source leaves open", "Same time" and "Same target").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SyncConfig {
    pub mode: SyncMode,
    /// Longest time between the two consecutive plots of one radar that are
    /// interpolated, in scans of that radar (default 1.5: one missed detection is
    /// not bridged, which keeps a manoeuvre's interpolation error small).
    pub max_gap_scans: f64,
    /// Gate around the other radars' plots for plots without a usable identity
    /// (no Mode S address, no discrete Mode 3/A code), metres, in 3-D. It must hold
    /// the displacement the alignment errors cause (0.3° at 250 km ≈ 1.3 km) plus
    /// the motion since the other radar's plot.
    pub association_gate_m: f64,
    /// A plot farther than this many σ from where the radar's last two plots of the
    /// aircraft predict it is off the track and not used ([`crate::sync`], "Plots off the
    /// aircraft's track"); σ² = 6 σ_plot² + `manoeuvre_m`². Default 5.
    pub track_gate_sigmas: f64,
    /// What a manoeuvre may move an aircraft from its straight-line prediction over a scan,
    /// metres (default 300: 10 m/s² over 7.5 s).
    pub manoeuvre_m: f64,
}

fn default_track_gate_sigmas() -> f64 {
    5.0
}

fn default_manoeuvre_m() -> f64 {
    300.0
}

impl Default for SyncConfig {
    fn default() -> Self {
        Self {
            mode: SyncMode::Interpolate,
            max_gap_scans: 1.5,
            association_gate_m: 3000.0,
            track_gate_sigmas: default_track_gate_sigmas(),
            manoeuvre_m: default_manoeuvre_m(),
        }
    }
}

/// Range intersection, method rules M1–M5.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IntersectionConfig {
    /// M2: the largest x (radii extended by x·σ_range) before a pair whose circles
    /// do not meet is rejected. Default 3 (a 3σ range inconsistency).
    pub m2_max_x: f64,
    /// M3 criterion: of two intersections, the nearer is adopted when its distance
    /// (to the measured positions, summed; or to the track prediction) is at most
    /// this ratio times the farther one's; otherwise the pair is undecidable.
    /// In (0, 1); default 0.5.
    pub m3_decision_ratio: f64,
    /// M1: how old the newest reference point of an aircraft may be for its track
    /// to predict a position, seconds (default 30).
    pub track_max_age_s: f64,
}

impl Default for IntersectionConfig {
    fn default() -> Self {
        Self {
            m2_max_x: 3.0,
            m3_decision_ratio: 0.5,
            track_max_age_s: 30.0,
        }
    }
}

/// Residual gate: after warm-up, a sample whose normalized residual (χ² with
/// 2·radars − 2 degrees of freedom) exceeds the `probability` quantile is taken as
/// mis-associated and rejected (counted), for both estimators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ResidualGateConfig {
    pub enabled: bool,
    /// Samples the weighted estimator must have used for every radar of the
    /// sample before the gate is applied.
    pub warmup_samples: u64,
    /// χ² quantile of the gate, in (0, 1). Default 0.999.
    pub probability: f64,
}

impl Default for ResidualGateConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            warmup_samples: 20,
            probability: 0.999,
        }
    }
}

/// When a radar's published correction counts as converged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ConvergenceConfig {
    /// Samples used at least.
    pub min_samples: u64,
    /// σ of the selected estimator at most, radians (default 0.02°).
    pub max_sigma_rad: f64,
}

impl Default for ConvergenceConfig {
    fn default() -> Self {
        Self {
            min_samples: 20,
            max_sigma_rad: 0.02_f64.to_radians(),
        }
    }
}

/// Everything the engine can be told. `Default` is the product's default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CalibratorConfig {
    /// The estimator whose value is published.
    pub estimator: EstimatorKind,
    pub sync: SyncConfig,
    pub intersection: IntersectionConfig,
    /// Samples whose best pairwise crossing angle (the angle between two radars'
    /// lines of sight at Q, folded into [0°, 90°]) is below this are rejected
    /// (counted): near the baseline the range circles cross at a grazing angle and
    /// Q is ill-conditioned (docs/method.md, "What the source leaves open", "Grazing angles"). Default 10°.
    pub min_crossing_angle_deg: f64,
    pub forgetting: Forgetting,
    pub residual_gate: ResidualGateConfig,
    pub convergence: ConvergenceConfig,
    /// An eigenvalue of an information matrix at or below this fraction of its
    /// largest eigenvalue spans an unobservable direction; the radars touching it
    /// are reported unobservable (never inverted). Default 1e-9.
    pub unobservable_rcond: f64,
    /// A sample whose M6 correction for any radar exceeds this magnitude is not an
    /// alignment error (mis-association) and is rejected, radians. Default 0.1 rad
    /// (≈ 5.7°), the wire contract's bound on a correction.
    pub max_correction_rad: f64,
    /// The joint estimator's settings (used when it is selected; left out of a persisted
    /// state while they are the defaults, so that the other estimators' states stay as they were).
    #[serde(skip_serializing_if = "JointConfig::is_default")]
    pub joint: JointConfig,
}

impl Default for CalibratorConfig {
    fn default() -> Self {
        Self {
            estimator: EstimatorKind::default(),
            sync: SyncConfig::default(),
            intersection: IntersectionConfig::default(),
            min_crossing_angle_deg: 10.0,
            forgetting: Forgetting::None,
            residual_gate: ResidualGateConfig::default(),
            convergence: ConvergenceConfig::default(),
            unobservable_rcond: 1e-9,
            max_correction_rad: boresight_wire::correction::MAX_AZIMUTH_CORRECTION_RAD,
            joint: JointConfig::default(),
        }
    }
}

/// Why [`crate::Calibrator::new`] refused its inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("no radar sites")]
    NoSites,
    #[error("more than {max} radar sites", max = boresight_wire::MAX_RADARS)]
    TooManySites,
    #[error("radar id {0} is 0 or given twice")]
    BadRadarId(u16),
    #[error("radar {id}: {what} is not finite and positive (or the position is not finite)")]
    BadSite { id: u16, what: &'static str },
    #[error("system origin is not finite")]
    BadOrigin,
    #[error("configuration value {0} is out of its range")]
    BadValue(&'static str),
}

impl CalibratorConfig {
    /// Checks every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.sync.max_gap_scans) {
            return Err(ConfigError::BadValue("sync.max_gap_scans"));
        }
        if !pos(self.sync.association_gate_m) {
            return Err(ConfigError::BadValue("sync.association_gate_m"));
        }
        if !pos(self.sync.track_gate_sigmas) {
            return Err(ConfigError::BadValue("sync.track_gate_sigmas"));
        }
        if !(self.sync.manoeuvre_m.is_finite() && self.sync.manoeuvre_m >= 0.0) {
            return Err(ConfigError::BadValue("sync.manoeuvre_m"));
        }
        if let SyncMode::Simultaneous { tolerance_ns } = self.sync.mode {
            if tolerance_ns < 0 {
                return Err(ConfigError::BadValue("sync.mode.tolerance_ns"));
            }
        }
        if !(self.intersection.m2_max_x.is_finite() && self.intersection.m2_max_x >= 0.0) {
            return Err(ConfigError::BadValue("intersection.m2_max_x"));
        }
        let r = self.intersection.m3_decision_ratio;
        if !(r > 0.0 && r < 1.0) {
            return Err(ConfigError::BadValue("intersection.m3_decision_ratio"));
        }
        if !(self.intersection.track_max_age_s.is_finite()
            && self.intersection.track_max_age_s >= 0.0)
        {
            return Err(ConfigError::BadValue("intersection.track_max_age_s"));
        }
        if !(self.min_crossing_angle_deg.is_finite()
            && (0.0..90.0).contains(&self.min_crossing_angle_deg))
        {
            return Err(ConfigError::BadValue("min_crossing_angle_deg"));
        }
        match self.forgetting {
            Forgetting::None => {}
            Forgetting::PerSample { lambda } | Forgetting::PerSecond { lambda } => {
                if !(lambda > 0.0 && lambda <= 1.0) {
                    return Err(ConfigError::BadValue("forgetting.lambda"));
                }
            }
        }
        let p = self.residual_gate.probability;
        if !(p > 0.0 && p < 1.0) {
            return Err(ConfigError::BadValue("residual_gate.probability"));
        }
        if !pos(self.convergence.max_sigma_rad) {
            return Err(ConfigError::BadValue("convergence.max_sigma_rad"));
        }
        if !(self.unobservable_rcond > 0.0 && self.unobservable_rcond < 1.0) {
            return Err(ConfigError::BadValue("unobservable_rcond"));
        }
        if !pos(self.max_correction_rad) {
            return Err(ConfigError::BadValue("max_correction_rad"));
        }
        let j = &self.joint;
        if !(j.isa_deviation_k.is_finite() && j.isa_deviation_k.abs() <= 60.0) {
            return Err(ConfigError::BadValue("joint.isa_deviation_k"));
        }
        if !(j.geoid_height_m.is_finite() && j.geoid_height_m.abs() <= 150.0) {
            return Err(ConfigError::BadValue("joint.geoid_height_m"));
        }
        if !(j.height_sigma_m.is_finite() && j.height_sigma_m >= 0.0) {
            return Err(ConfigError::BadValue("joint.height_sigma_m"));
        }
        if !(j.isa_deviation_sigma_k.is_finite() && j.isa_deviation_sigma_k >= 0.0) {
            return Err(ConfigError::BadValue("joint.isa_deviation_sigma_k"));
        }
        if !(j.transponder_delay_sigma_m.is_finite() && j.transponder_delay_sigma_m >= 0.0) {
            return Err(ConfigError::BadValue("joint.transponder_delay_sigma_m"));
        }
        if j.window_samples < 2 {
            return Err(ConfigError::BadValue("joint.window_samples"));
        }
        let p = j.mismatch_probability;
        if !(p > 0.0 && p < 1.0) {
            return Err(ConfigError::BadValue("joint.mismatch_probability"));
        }
        Ok(())
    }
}
