//! The tracker's configuration, and the three configurations the product compares (M9).

use crate::associator::{Associator, GlobalNearestNeighbourAssociator, NearestNeighbourAssociator};
use crate::corrector::{CentralCorrector, Corrector, UncorrectedCorrector};
use crate::gate::{ChiSquareGate, Gate, WindowGate};
use boresight_wire::{RadarId, MAX_RADARS};

/// How plots are corrected (method rule M7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CorrectionConfig {
    /// M7a, with M7b plots never corrected twice ([`CentralCorrector`]).
    Central {
        /// σ_b of a radar without a converged correction, radians.
        unconverged_bias_sigma_rad: f64,
    },
    /// No correction ([`UncorrectedCorrector`]).
    Uncorrected {
        /// σ_b added to every plot, radians (0 in the presets: the baseline ignores the bias).
        bias_sigma_rad: f64,
    },
}

/// Which gate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GateConfig {
    /// χ² on the innovation at this probability ([`ChiSquareGate`]); the tight gate.
    ChiSquare { probability: f64 },
    /// A fixed window of this radius in metres ([`WindowGate`]); the prior art.
    Window { window_m: f64 },
}

/// Which associator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssociationConfig {
    /// [`GlobalNearestNeighbourAssociator`] per batch.
    GlobalNearestNeighbour,
    /// [`NearestNeighbourAssociator`], plot by plot.
    NearestNeighbour,
}

/// How tentative tracks are confirmed and tracks deleted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitiationConfig {
    /// M of N scan slots confirm ([`crate::initiator::MofN`]); deletion after
    /// `delete_after_missed_scans` scans without a plot ([`crate::deleter::MissedScansDeleter`]).
    MofN,
    /// The sequential track score with SPRT thresholds ([`crate::score`]): confirmation
    /// ([`crate::initiator::SprtConfirmer`]) and deletion ([`crate::deleter::ScoreDeleter`]) by
    /// the score, against the false-plot density of [`crate::clutter`].
    SequentialScore,
}

/// The sequential track score's parameters ([`crate::score`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreConfig {
    /// P_D assumed per radar scan of a track (below the radars' true one: a miss then costs
    /// less than it should, so a real track is not deleted by one radar's bad scans).
    pub detection_probability: f64,
    /// α: probability that a track of false plots confirms (the SPRT's upper threshold
    /// T₂ = ln((1 − β)/α)).
    pub false_confirm_probability: f64,
    /// β: probability that a real aircraft's tentative track is deleted (the lower threshold
    /// T₁ = ln(β/(1 − α))).
    pub false_delete_probability: f64,
    /// A confirmed track is deleted once its score fell this far below its maximum.
    pub confirmed_delete_drop: f64,
    /// A tentative track that has neither confirmed nor failed by this many scans (of the
    /// radar that started it) is dropped.
    pub max_tentative_scans: u32,
    /// Log-likelihood ratio a plot's Mode S address adds when it equals the track's, and a
    /// Mode 3/A code that equals the track's (with `use_codes`).
    pub mode_s_match_llr: f64,
    pub mode_3a_match_llr: f64,
    /// What a Mode 3/A code different from the track's costs a plot without an agreeing Mode S
    /// address (a squawk is changed in flight: weak evidence, not a veto; [`crate::identity`]).
    pub mode_3a_change_llr: f64,
}

/// The false-plot density β_FT (per m², per scan of a radar) the score is computed against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClutterConfig {
    /// One density everywhere, for every radar.
    Fixed { density_per_m2: f64 },
    /// Estimated per radar and per cell from the plots no confirmed track took
    /// ([`crate::clutter::CellClutterEstimator`]), starting from (and pulled towards) a prior.
    Estimated {
        cell_m: f64,
        /// Memory of the recursive average, seconds.
        time_constant_s: f64,
        prior_density_per_m2: f64,
        /// Weight of the prior, in seconds of observation.
        prior_weight_s: f64,
    },
}

/// Everything the tracker can be told. Build from a preset and adjust fields.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    pub correction: CorrectionConfig,
    pub gate: GateConfig,
    pub association: AssociationConfig,
    /// Power spectral density of the white acceleration noise of the IMM's quiet model
    /// (straight flight), m²/s³ (≈ σ_a² per second).
    pub quiet_accel_psd_m2_per_s3: f64,
    /// Nominal turn rate of the IMM's two coordinated-turn models (left and right), rad/s.
    pub turn_rate_rad_s: f64,
    /// Acceleration noise of the turn models, m²/s³: absorbs the difference between the
    /// nominal and the real turn rate.
    pub turn_accel_psd_m2_per_s3: f64,
    /// Mean time an aircraft flies straight, and turns, seconds (the IMM's switching chain).
    pub quiet_mean_duration_s: f64,
    pub turn_mean_duration_s: f64,
    /// σ of the unknown velocity of a track started from one plot, m/s.
    pub initial_velocity_sigma_mps: f64,
    /// M of N scan slots to confirm a tentative track.
    pub confirm_m: u32,
    pub confirm_n: u32,
    /// Scans without a plot after which a track is deleted (with [`InitiationConfig::MofN`];
    /// with the score, the backstop for a track no radar has seen for that long).
    pub delete_after_missed_scans: u32,
    /// M of N, or the sequential score.
    pub initiation: InitiationConfig,
    pub score: ScoreConfig,
    pub clutter: ClutterConfig,
    /// Mode S address and Mode 3/A code as association aids ([`crate::identity`]): a code that
    /// disagrees with the track's forbids the pair, one that agrees adds evidence. `false`:
    /// position only.
    pub use_codes: bool,
    /// σ of a track's altitude when it places a plot without a flight level, metres
    /// ([`crate::measurement`]).
    pub track_altitude_sigma_m: f64,
    /// A confirmed track without a flight level learns its height from pairs of radars'
    /// slant ranges ([`crate::height`]) and places its heightless plots there. `false`: at
    /// the assumed altitude, as a plot without a track.
    pub height_from_ranges: bool,
    /// A tentative track about to be confirmed whose position is within this squared
    /// Mahalanobis distance of a confirmed track's prediction (the two position covariances
    /// summed) is a second track of that aircraft and is dropped instead.
    pub duplicate_gate_d2: f64,
    /// Largest distance from a track's predicted position at which it may take a plot, metres:
    /// a gate that would reach further (a vague young track) is cut at this circle. Also the
    /// base radius of spatial-index queries.
    pub max_gate_radius_m: f64,
    /// A track's reference position in the spatial index is refreshed once it has moved this far.
    pub reindex_distance_m: f64,
    /// Side of the spatial grid's cells, metres.
    pub grid_cell_m: f64,
    /// Speed bound used when looking back for out-of-sequence plots in the spatial index, m/s.
    pub max_speed_mps: f64,
    /// How far back (s) a track keeps its plots so that an out-of-sequence plot is fused by an
    /// exact re-run; older ones are fused by a one-step retrodicted update.
    pub oosm_window_s: f64,
    /// Altitude assumed for plots without a flight level, metres, and its σ.
    pub assumed_altitude_m: f64,
    pub assumed_altitude_sigma_m: f64,
    /// σ of the geometric height a flight level stands for, as a fraction of the height above
    /// the radar ([`crate::measurement`]): Mode C is pressure altitude.
    pub flight_level_sigma_fraction: f64,
    /// `false`: gate against every track (brute force; for tests and benchmarks).
    pub use_spatial_index: bool,
    /// `false`: predict every candidate before gating, without the cheap exclusion bound of
    /// [`crate::prefilter`] (which never changes the output; for tests and benchmarks).
    pub use_prefilter: bool,
}

/// 0.3°: the size of alignment error the product is built to remove; the σ given to a radar
/// whose correction has not converged yet.
pub const DEFAULT_UNCONVERGED_BIAS_SIGMA_RAD: f64 = 0.3 * std::f64::consts::PI / 180.0;
/// The quiet model's acceleration noise: (1 m/s²)² per second.
const QUIET_PSD: f64 = 1.0;
/// Nominal rate of the turn models: 2.5°/s, between a half-rate airliner turn (1.5°/s) and
/// a rate-one turn (3°/s).
const TURN_RATE_RAD_S: f64 = 2.5 * std::f64::consts::PI / 180.0;
/// The turn models' noise: (7 m/s²)² per second, about the centripetal acceleration of a
/// 1.5°/s rate error at 250 m/s.
const TURN_PSD: f64 = 50.0;
/// The tight gate's probability (χ²₂ threshold 9.21).
pub const DEFAULT_GATE_PROBABILITY: f64 = 0.99;
/// The baseline's fixed association window (the method's "gate size"): 3 NM, the terminal-area
/// separation minimum, wide enough to hold one aircraft's plots of all radars despite
/// alignment errors of a few tenths of a degree at 150 km (≈ 0.8 km).
pub const WIDE_GATE_M: f64 = 3.0 * 1852.0;

/// The three configurations the product compares (M9), by name: which corrector, gate and
/// associator [`TrackerConfig::preset`] puts together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FusionPreset {
    /// The product: [`TrackerConfig::corrected_tight_gate`].
    CorrectedTightGate,
    /// [`TrackerConfig::uncorrected_tight_gate`].
    UncorrectedTightGate,
    /// The prior art: [`TrackerConfig::uncorrected_wide_gate`].
    UncorrectedWideGate,
}

impl TrackerConfig {
    /// The product (M8/M9): M7a/M7b corrections, χ² gate at 99 %, global nearest neighbour.
    pub fn corrected_tight_gate() -> Self {
        Self {
            correction: CorrectionConfig::Central {
                unconverged_bias_sigma_rad: DEFAULT_UNCONVERGED_BIAS_SIGMA_RAD,
            },
            gate: GateConfig::ChiSquare {
                probability: DEFAULT_GATE_PROBABILITY,
            },
            association: AssociationConfig::GlobalNearestNeighbour,
            quiet_accel_psd_m2_per_s3: QUIET_PSD,
            turn_rate_rad_s: TURN_RATE_RAD_S,
            turn_accel_psd_m2_per_s3: TURN_PSD,
            quiet_mean_duration_s: 60.0,
            turn_mean_duration_s: 30.0,
            initial_velocity_sigma_mps: 200.0,
            confirm_m: 2,
            confirm_n: 3,
            delete_after_missed_scans: 3,
            initiation: InitiationConfig::SequentialScore,
            score: ScoreConfig::default(),
            clutter: ClutterConfig::default(),
            use_codes: true,
            track_altitude_sigma_m: 300.0,
            height_from_ranges: true,
            // χ²₂ at 99.9 %.
            duplicate_gate_d2: 13.8,
            max_gate_radius_m: 10_000.0,
            reindex_distance_m: 1_000.0,
            grid_cell_m: 5_000.0,
            max_speed_mps: 700.0,
            oosm_window_s: 20.0,
            assumed_altitude_m: 6_000.0,
            assumed_altitude_sigma_m: 3_000.0,
            // ≈ ISA ± 15 K (0.35 % per kelvin).
            flight_level_sigma_fraction: 0.05,
            use_spatial_index: true,
            use_prefilter: true,
        }
    }

    /// The same tracker without corrections: shows what the alignment errors do to a tight gate
    /// (splits).
    pub fn uncorrected_tight_gate() -> Self {
        Self {
            correction: CorrectionConfig::Uncorrected {
                bias_sigma_rad: 0.0,
            },
            ..Self::corrected_tight_gate()
        }
    }

    /// The prior-art baseline: no correction, a fixed window of `window_m` metres instead of
    /// the statistical gate, plot-by-plot nearest neighbour, M-of-N initiation, position only.
    pub fn uncorrected_wide_gate(window_m: f64) -> Self {
        let base = Self::uncorrected_tight_gate();
        Self {
            gate: GateConfig::Window { window_m },
            association: AssociationConfig::NearestNeighbour,
            initiation: InitiationConfig::MofN,
            use_codes: false,
            max_gate_radius_m: base.max_gate_radius_m.max(window_m),
            ..base
        }
    }

    /// A preset's configuration, its χ² gate (the tight presets) at `gate_probability`, its
    /// window (the wide preset) `wide_gate_m` metres wide.
    pub fn preset(preset: FusionPreset, gate_probability: f64, wide_gate_m: f64) -> Self {
        let mut cfg = match preset {
            FusionPreset::CorrectedTightGate => Self::corrected_tight_gate(),
            FusionPreset::UncorrectedTightGate => Self::uncorrected_tight_gate(),
            FusionPreset::UncorrectedWideGate => Self::uncorrected_wide_gate(wide_gate_m),
        };
        if let GateConfig::ChiSquare { probability } = &mut cfg.gate {
            *probability = gate_probability;
        }
        cfg
    }

    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        let positive = |v: f64, name: &'static str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::NotPositive { name, value: v })
            }
        };
        let non_negative = |v: f64, name: &'static str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ConfigError::Negative { name, value: v })
            }
        };
        match self.correction {
            CorrectionConfig::Central {
                unconverged_bias_sigma_rad,
            } => non_negative(unconverged_bias_sigma_rad, "unconverged_bias_sigma_rad")?,
            CorrectionConfig::Uncorrected { bias_sigma_rad } => {
                non_negative(bias_sigma_rad, "bias_sigma_rad")?
            }
        }
        match self.gate {
            GateConfig::ChiSquare { probability } => {
                if ChiSquareGate::from_probability(probability).is_none() {
                    return Err(ConfigError::GateProbability(probability));
                }
            }
            GateConfig::Window { window_m } => positive(window_m, "window_m")?,
        }
        non_negative(self.quiet_accel_psd_m2_per_s3, "quiet_accel_psd_m2_per_s3")?;
        non_negative(self.turn_accel_psd_m2_per_s3, "turn_accel_psd_m2_per_s3")?;
        non_negative(self.turn_rate_rad_s, "turn_rate_rad_s")?;
        positive(self.quiet_mean_duration_s, "quiet_mean_duration_s")?;
        positive(self.turn_mean_duration_s, "turn_mean_duration_s")?;
        positive(
            self.initial_velocity_sigma_mps,
            "initial_velocity_sigma_mps",
        )?;
        if self.confirm_m == 0 || self.confirm_m > self.confirm_n || self.confirm_n > 64 {
            return Err(ConfigError::MofN {
                m: self.confirm_m,
                n: self.confirm_n,
            });
        }
        let sc = &self.score;
        let probability = |v: f64, name: &'static str| {
            if v.is_finite() && v > 0.0 && v < 1.0 {
                Ok(())
            } else {
                Err(ConfigError::Probability { name, value: v })
            }
        };
        probability(sc.detection_probability, "detection_probability")?;
        probability(sc.false_confirm_probability, "false_confirm_probability")?;
        probability(sc.false_delete_probability, "false_delete_probability")?;
        positive(sc.confirmed_delete_drop, "confirmed_delete_drop")?;
        non_negative(sc.mode_s_match_llr, "mode_s_match_llr")?;
        non_negative(sc.mode_3a_match_llr, "mode_3a_match_llr")?;
        non_negative(sc.mode_3a_change_llr, "mode_3a_change_llr")?;
        if sc.max_tentative_scans == 0 || sc.max_tentative_scans > 64 {
            return Err(ConfigError::NotPositive {
                name: "max_tentative_scans (1..=64)",
                value: f64::from(sc.max_tentative_scans),
            });
        }
        match self.clutter {
            ClutterConfig::Fixed { density_per_m2 } => positive(density_per_m2, "density_per_m2")?,
            ClutterConfig::Estimated {
                cell_m,
                time_constant_s,
                prior_density_per_m2,
                prior_weight_s,
            } => {
                positive(cell_m, "cell_m")?;
                positive(time_constant_s, "time_constant_s")?;
                positive(prior_density_per_m2, "prior_density_per_m2")?;
                positive(prior_weight_s, "prior_weight_s")?;
            }
        }
        non_negative(self.track_altitude_sigma_m, "track_altitude_sigma_m")?;
        non_negative(self.duplicate_gate_d2, "duplicate_gate_d2")?;
        if self.delete_after_missed_scans == 0 {
            return Err(ConfigError::NotPositive {
                name: "delete_after_missed_scans",
                value: 0.0,
            });
        }
        positive(self.max_gate_radius_m, "max_gate_radius_m")?;
        positive(self.reindex_distance_m, "reindex_distance_m")?;
        positive(self.grid_cell_m, "grid_cell_m")?;
        positive(self.max_speed_mps, "max_speed_mps")?;
        positive(self.oosm_window_s, "oosm_window_s")?;
        if !self.assumed_altitude_m.is_finite() {
            return Err(ConfigError::NotPositive {
                name: "assumed_altitude_m",
                value: self.assumed_altitude_m,
            });
        }
        non_negative(self.assumed_altitude_sigma_m, "assumed_altitude_sigma_m")?;
        non_negative(
            self.flight_level_sigma_fraction,
            "flight_level_sigma_fraction",
        )?;
        Ok(())
    }

    /// The corrector of this configuration (M7a, or none).
    pub fn corrector(&self) -> Box<dyn Corrector + Send + Sync> {
        match self.correction {
            CorrectionConfig::Central {
                unconverged_bias_sigma_rad,
            } => Box::new(CentralCorrector {
                unconverged_bias_sigma_rad,
            }),
            CorrectionConfig::Uncorrected { bias_sigma_rad } => {
                Box::new(UncorrectedCorrector { bias_sigma_rad })
            }
        }
    }

    /// The measurement model of this configuration in the system plane `plane`: the tracker's,
    /// and any outside tracker's that must see the same measurements.
    pub fn measurement_model(
        &self,
        plane: boresight_geo::Stereographic,
    ) -> crate::measurement::StereographicMeasurementModel {
        crate::measurement::StereographicMeasurementModel {
            plane,
            assumed_altitude_m: self.assumed_altitude_m,
            assumed_altitude_sigma_m: self.assumed_altitude_sigma_m,
            flight_level_sigma_fraction: self.flight_level_sigma_fraction,
        }
    }

    pub(crate) fn gate_role(&self) -> Box<dyn Gate + Send + Sync> {
        match self.gate {
            GateConfig::ChiSquare { probability } => Box::new(
                ChiSquareGate::from_probability(probability).unwrap_or(ChiSquareGate {
                    threshold: -2.0 * (-DEFAULT_GATE_PROBABILITY).ln_1p(),
                }),
            ),
            GateConfig::Window { window_m } => Box::new(WindowGate { window_m }),
        }
    }

    pub(crate) fn associator(&self) -> Box<dyn Associator + Send + Sync> {
        match self.association {
            AssociationConfig::GlobalNearestNeighbour => Box::new(GlobalNearestNeighbourAssociator),
            AssociationConfig::NearestNeighbour => Box::new(NearestNeighbourAssociator),
        }
    }
}

impl Default for ScoreConfig {
    fn default() -> Self {
        Self {
            detection_probability: 0.9,
            false_confirm_probability: 1e-6,
            false_delete_probability: 0.01,
            // Four misses at P_D = 0.9 (with at most `delete_after_missed_scans` = 3 counted per
            // radar, a track of one radar is deleted by the missed-scans backstop).
            confirmed_delete_drop: 4.0 * -(0.1f64.ln()),
            max_tentative_scans: 5,
            // ≈ ln 10⁴: an address is unique, but a plot may carry a garbled one.
            mode_s_match_llr: 9.0,
            // ≈ ln 50: codes repeat (7000, 2000, …) across aircraft.
            mode_3a_match_llr: 4.0,
            // ≈ ln 20: squawk changes are rare per scan, but a plot of another aircraft at the
            // track's position (with its own code) is rarer still on a tight gate.
            mode_3a_change_llr: 3.0,
        }
    }
}

impl Default for ClutterConfig {
    fn default() -> Self {
        Self::Estimated {
            cell_m: 20_000.0,
            time_constant_s: 120.0,
            // One false plot per scan over a 250 km coverage.
            prior_density_per_m2: 5e-12,
            prior_weight_s: 6.0,
        }
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self::corrected_tight_gate()
    }
}

/// Why a tracker cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("{name} must be positive and finite, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("{name} must be non-negative and finite, got {value}")]
    Negative { name: &'static str, value: f64 },
    #[error("{name} must be a probability in (0, 1), got {value}")]
    Probability { name: &'static str, value: f64 },
    #[error("gate probability must be in (0, 1), got {0}")]
    GateProbability(f64),
    #[error("M of N needs 1 ≤ M ≤ N ≤ 64, got {m} of {n}")]
    MofN { m: u32, n: u32 },
    #[error("no radar sites")]
    NoSites,
    #[error("more than {MAX_RADARS} radar sites ({0})")]
    TooManySites(usize),
    #[error("radar id {0} is 0 or appears twice")]
    BadRadarId(RadarId),
    #[error("radar {id}: {what}")]
    BadSite { id: RadarId, what: &'static str },
    #[error("system origin is not a finite latitude/longitude/altitude")]
    BadOrigin,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_presets_differ_where_the_method_says() {
        let c = TrackerConfig::corrected_tight_gate();
        let u = TrackerConfig::uncorrected_tight_gate();
        let w = TrackerConfig::uncorrected_wide_gate(15_000.0);
        assert!(matches!(c.correction, CorrectionConfig::Central { .. }));
        assert_eq!(
            u.correction,
            CorrectionConfig::Uncorrected {
                bias_sigma_rad: 0.0
            }
        );
        assert_eq!(u.gate, c.gate);
        assert_eq!(w.gate, GateConfig::Window { window_m: 15_000.0 });
        assert_eq!(w.association, AssociationConfig::NearestNeighbour);
        assert_eq!(w.max_gate_radius_m, 15_000.0);
        for cfg in [c, u, w] {
            assert_eq!(cfg.validate(), Ok(()));
        }
    }

    #[test]
    fn a_preset_is_its_constructor_with_the_given_gate() {
        let c = TrackerConfig::preset(FusionPreset::CorrectedTightGate, 0.95, WIDE_GATE_M);
        assert_eq!(c.gate, GateConfig::ChiSquare { probability: 0.95 });
        assert_eq!(
            c.correction,
            TrackerConfig::corrected_tight_gate().correction
        );
        let u = TrackerConfig::preset(
            FusionPreset::UncorrectedTightGate,
            DEFAULT_GATE_PROBABILITY,
            WIDE_GATE_M,
        );
        assert_eq!(u, TrackerConfig::uncorrected_tight_gate());
        let w = TrackerConfig::preset(FusionPreset::UncorrectedWideGate, 0.95, 8_000.0);
        assert_eq!(w, TrackerConfig::uncorrected_wide_gate(8_000.0));
    }

    #[test]
    fn bad_values_are_named() {
        let c = TrackerConfig {
            gate: GateConfig::ChiSquare { probability: 1.0 },
            ..Default::default()
        };
        assert_eq!(c.validate(), Err(ConfigError::GateProbability(1.0)));
        let c = TrackerConfig {
            confirm_m: 4,
            ..Default::default()
        };
        assert_eq!(c.validate(), Err(ConfigError::MofN { m: 4, n: 3 }));
        let c = TrackerConfig::uncorrected_wide_gate(f64::NAN);
        assert!(matches!(
            c.validate(),
            Err(ConfigError::NotPositive {
                name: "window_m",
                ..
            })
        ));
        let c = TrackerConfig {
            grid_cell_m: 0.0,
            ..Default::default()
        };
        assert!(c.validate().is_err());
    }
}
