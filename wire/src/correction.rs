//! `Correction`: the calibrator's current registration correction of one radar; the table of
//! every radar's latest one ([`CorrectionTable`]); and the correction arithmetic, defined once
//! for every process that applies or undoes a correction.
//!
//! Sign convention (docs/architecture.md, "Sign convention"): every error is
//! measured − true. The azimuth is carried as its correction c = −b_θ (as before); the range
//! and time errors are carried as the errors themselves, in the joint estimator's model
//! (docs/method.md, M6; `calibrator/src/estimator/joint.rs`, "Model"):
//!
//!   ρ_measured = (1 + g·10⁻⁶) ρ_true + b_r,   t_stamped = t_true + τ,
//!
//! so a correction is applied (method rule M6, by M7a and M7b alike) as
//!
//! θ_corrected = θ_measured + c                    (wrapped into [0, 2π))
//! ρ_corrected = (ρ_measured − b_r) / (1 + g·10⁻⁶)
//! t_corrected = t_stamped − round(τ · 10⁹) ns
//!
//! each with only the parameters the correction marks valid ([`CorrectionParameters`]; the
//! others are 0). A plot corrected at its source (M7b) carries what it got
//! (`applied_correction_rad` = c, `applied_range_bias_m`, `applied_range_gain_ppm`,
//! `applied_time_bias_ns`) and its epoch, so any consumer can undo it:
//!
//! θ_measured = θ_plot − c_applied (wrapped),   ρ_measured = ρ_plot (1 + g_applied·10⁻⁶) + b_applied
//!
//! The time is the one correction a source does not write into the plot: `measured_utc_ns`
//! stays the radar's own stamp, because that clock orders the radar's stream, its watermarks
//! and every consumer's order check (wire/src/check.rs, wire/src/order.rs), and a time
//! correction that changes between epochs would make a corrected stream run backwards. The
//! plot carries the time bias instead, and every consumer fuses it at
//! [`corrected_time_utc_ns`] = stamp − `applied_time_bias_ns`, as M7a does with the table's.
//!
//! [`corrected_measurement`] is the whole arithmetic of one plot and one correction (the
//! integrator's M7a and, through [`corrected_at_source`], the radar's M7b: both give
//! bit-identical azimuths, ranges and times), [`measured_azimuth_rad`] and
//! [`measured_slant_range_m`] undo it (the calibrator, which estimates the raw errors, and the
//! uncorrected baseline integrator).
//!
//! # Versions
//! The layout of [`Correction`] and [`CorrectionHeader`] is version 2
//! ([`CORRECTION_LAYOUT_VERSION`]); version 1 (96 bytes) carried only the azimuth and a range
//! correction that was never set. A process built against another layout cannot open the
//! corrections service at all (iceoryx2 compares the pinned type names
//! `boresight::Correction::v2`, `boresight::CorrectionHeader::v2`; the error says so), and a
//! table whose header says another version is refused whole and counted
//! ([`CorrectionTable::update_table`]).

use crate::plot::{Plot, PlotFlags};
use crate::radar::{RadarId, RadarSet};
use boresight_geo::Azimuth;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use std::collections::BTreeMap;

/// The layout version of [`Correction`] and [`CorrectionHeader`] (also in their type names).
pub const CORRECTION_LAYOUT_VERSION: u32 = 2;

/// State of a radar's estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum CorrectionState {
    /// Too few samples, or σ above the convergence threshold: apply with care
    /// (the integrator widens the covariance by `azimuth_sigma_rad`).
    WarmingUp = 1,
    /// σ below threshold after the minimum sample count.
    Converged = 2,
    /// The samples seen cannot observe this radar's bias (e.g. targets on the baseline only).
    Unobservable = 3,
}

impl CorrectionState {
    pub fn from_u8(v: u8) -> Option<Self> {
        match v {
            1 => Some(Self::WarmingUp),
            2 => Some(Self::Converged),
            3 => Some(Self::Unobservable),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::WarmingUp => "warming_up",
            Self::Converged => "converged",
            Self::Unobservable => "unobservable",
        }
    }
}

/// Bits of [`Correction::valid`] and [`Correction::estimated`]: the parameters besides the
/// azimuth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CorrectionParameters;
impl CorrectionParameters {
    /// `range_bias_m` (the range offset).
    pub const RANGE_BIAS: u8 = 1 << 0;
    /// `range_gain_ppm`.
    pub const RANGE_GAIN: u8 = 1 << 1;
    /// `time_bias_s`.
    pub const TIME_BIAS: u8 = 1 << 2;
    pub const ALL: u8 = (1 << 3) - 1;
}

/// One radar's correction. Published as a slice holding every radar's current
/// correction, so one sample (kept as history) is the whole current table.
///
/// The range and time parameters are applied only when their bit of `valid` is set
/// (estimated, observable and within bounds); otherwise they are 0. `estimated` says which the
/// calibrator estimates at all: estimated but not valid is a parameter the geometry so far
/// cannot observe (held, not applied).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::Correction::v2")]
pub struct Correction {
    /// Increases by one at every publication of the table; never 0 on the wire.
    pub epoch: u64,
    /// Measurement time (UTC ns) of the newest sample included.
    pub valid_from_utc_ns: i64,
    /// Azimuth correction to add to measured azimuths, radians (the configured estimator's).
    pub azimuth_correction_rad: f64,
    /// Its standard deviation, radians.
    pub azimuth_sigma_rad: f64,
    /// Cramér–Rao bound σ for the samples used, radians (NaN while unobservable).
    pub crlb_sigma_rad: f64,
    /// The method's own running mean of M6 corrections, reported beside it.
    pub running_mean_correction_rad: f64,
    pub running_mean_sigma_rad: f64,
    /// Range offset b_r, measured − true beyond the gain, metres (0 unless valid).
    pub range_bias_m: f64,
    pub range_bias_sigma_m: f64,
    /// Range gain g: measured = (1 + g·10⁻⁶) true + b_r, ppm (0 unless valid).
    pub range_gain_ppm: f64,
    pub range_gain_sigma_ppm: f64,
    /// Time-stamp offset τ, stamped − true plot time, seconds (0 unless valid). The joint
    /// estimator gives it relative to the radars' mean (the mean needs an absolute reference).
    pub time_bias_s: f64,
    pub time_bias_sigma_s: f64,
    /// Samples that contributed / were rejected.
    pub samples_used: u64,
    pub samples_rejected: u64,
    pub radar_id: RadarId,
    /// [`CorrectionState`] as u8.
    pub state: u8,
    /// [`CorrectionParameters`] bits: applied.
    pub valid: u8,
    /// [`CorrectionParameters`] bits: estimated by the calibrator (observable or not).
    pub estimated: u8,
    pub _reserved: [u8; 3],
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
const _: () =
    assert!(std::mem::size_of::<Correction>() == 128 && std::mem::align_of::<Correction>() == 8);

impl Default for Correction {
    fn default() -> Self {
        Self {
            epoch: 0,
            valid_from_utc_ns: 0,
            azimuth_correction_rad: 0.0,
            azimuth_sigma_rad: 0.0,
            crlb_sigma_rad: f64::NAN,
            running_mean_correction_rad: 0.0,
            running_mean_sigma_rad: 0.0,
            range_bias_m: 0.0,
            range_bias_sigma_m: 0.0,
            range_gain_ppm: 0.0,
            range_gain_sigma_ppm: 0.0,
            time_bias_s: 0.0,
            time_bias_sigma_s: 0.0,
            samples_used: 0,
            samples_rejected: 0,
            radar_id: 0,
            state: CorrectionState::WarmingUp as u8,
            valid: 0,
            estimated: 0,
            _reserved: [0; 3],
        }
    }
}

/// Header of a correction table.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::CorrectionHeader::v2")]
pub struct CorrectionHeader {
    pub epoch: u64,
    pub published_mono_ns: u64,
    /// Entries in the slice (must equal its length).
    pub count: u32,
    /// [`CORRECTION_LAYOUT_VERSION`] of the publisher.
    pub layout_version: u32,
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
const _: () = assert!(
    std::mem::size_of::<CorrectionHeader>() == 24 && std::mem::align_of::<CorrectionHeader>() == 8
);

impl CorrectionHeader {
    /// A header of this layout version.
    pub fn new(epoch: u64, published_mono_ns: u64, count: u32) -> Self {
        Self {
            epoch,
            published_mono_ns,
            count,
            layout_version: CORRECTION_LAYOUT_VERSION,
        }
    }
}

/// Largest azimuth correction (≈ 5.7°), for a published [`Correction`] as for the correction a
/// plot says was applied at its source ([`Plot::applied_correction_rad`]): anything larger is
/// not an alignment error.
pub const MAX_AZIMUTH_CORRECTION_RAD: f64 = 0.1;
/// Largest range offset, metres: ten times EUROCONTROL's 100 m limit for a surveillance radar
/// (the joint estimator's largest σ still reported, `UNOBSERVABLE_SIGMA`, is the same 1 km).
pub const MAX_RANGE_BIAS_M: f64 = 1000.0;
/// Largest range gain, ppm: ten times the 1 m/NM (540 ppm) limit.
pub const MAX_RANGE_GAIN_PPM: f64 = 5000.0;
/// Largest time-stamp offset, seconds: a clock more than this far off is not a bias to
/// correct but a broken time source.
pub const MAX_TIME_BIAS_S: f64 = 5.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CorrectionRejection {
    #[error("correction for unknown radar id")]
    UnknownRadar,
    #[error("non-finite correction or σ")]
    NonFinite,
    #[error("azimuth correction beyond {MAX_AZIMUTH_CORRECTION_RAD} rad, range offset beyond {MAX_RANGE_BIAS_M} m, gain beyond {MAX_RANGE_GAIN_PPM} ppm, time offset beyond {MAX_TIME_BIAS_S} s, or a negative σ")]
    OutOfBounds,
    #[error("unknown state")]
    BadState,
    #[error("epoch 0")]
    BadEpoch,
    #[error("unknown parameter bits, a valid parameter not estimated, or a value for a parameter not valid")]
    BadFlags,
}

impl Correction {
    pub fn state(&self) -> Option<CorrectionState> {
        CorrectionState::from_u8(self.state)
    }

    /// True when the parameter ([`CorrectionParameters`] bit) is applied.
    pub fn is_valid(&self, parameter: u8) -> bool {
        self.valid & parameter != 0
    }

    /// The range offset applied, metres (0 unless valid).
    pub fn applied_range_bias_m(&self) -> f64 {
        if self.is_valid(CorrectionParameters::RANGE_BIAS) {
            self.range_bias_m
        } else {
            0.0
        }
    }

    /// The range gain applied, ppm (0 unless valid).
    pub fn applied_range_gain_ppm(&self) -> f64 {
        if self.is_valid(CorrectionParameters::RANGE_GAIN) {
            self.range_gain_ppm
        } else {
            0.0
        }
    }

    /// The time bias applied, whole ns: round(τ·10⁹) (0 unless valid). Exact in i64 for every
    /// τ within [`MAX_TIME_BIAS_S`].
    pub fn applied_time_bias_ns(&self) -> i64 {
        if self.is_valid(CorrectionParameters::TIME_BIAS) {
            (self.time_bias_s * 1e9).round() as i64
        } else {
            0
        }
    }

    /// σ of the range correction at `slant_range_m`: √(σ_b² + (ρ·10⁻⁶·σ_g)²) over the valid
    /// parameters (their correlation is not on the wire; it is negative for a radar whose
    /// ranges spread little, so this errs on the wide side).
    pub fn range_sigma_m(&self, slant_range_m: f64) -> f64 {
        let b = if self.is_valid(CorrectionParameters::RANGE_BIAS) {
            self.range_bias_sigma_m
        } else {
            0.0
        };
        let g = if self.is_valid(CorrectionParameters::RANGE_GAIN) {
            slant_range_m * 1e-6 * self.range_gain_sigma_ppm
        } else {
            0.0
        };
        b.hypot(g)
    }

    /// Validates a received correction. NaN is allowed only for `crlb_sigma_rad`
    /// (unobservable) and the running mean's σ (fewer than two samples); the σ of a range or
    /// time parameter that is not valid may be ∞ (unobservable) or 0 (not estimated).
    pub fn validate(&self, radars: &RadarSet) -> Result<(), CorrectionRejection> {
        if !radars.contains(self.radar_id) {
            return Err(CorrectionRejection::UnknownRadar);
        }
        if self.epoch == 0 {
            return Err(CorrectionRejection::BadEpoch);
        }
        let Some(state) = self.state() else {
            return Err(CorrectionRejection::BadState);
        };
        let parameters = [
            (
                CorrectionParameters::RANGE_BIAS,
                self.range_bias_m,
                self.range_bias_sigma_m,
                MAX_RANGE_BIAS_M,
            ),
            (
                CorrectionParameters::RANGE_GAIN,
                self.range_gain_ppm,
                self.range_gain_sigma_ppm,
                MAX_RANGE_GAIN_PPM,
            ),
            (
                CorrectionParameters::TIME_BIAS,
                self.time_bias_s,
                self.time_bias_sigma_s,
                MAX_TIME_BIAS_S,
            ),
        ];
        if !(self.azimuth_correction_rad.is_finite()
            && self.running_mean_correction_rad.is_finite()
            && parameters.iter().all(|&(bit, v, s, _)| {
                v.is_finite() && !s.is_nan() && (!self.is_valid(bit) || s.is_finite())
            }))
        {
            return Err(CorrectionRejection::NonFinite);
        }
        // An unobservable radar's σ is infinite by definition.
        if !self.azimuth_sigma_rad.is_finite() && state != CorrectionState::Unobservable {
            return Err(CorrectionRejection::NonFinite);
        }
        if self.valid & !CorrectionParameters::ALL != 0
            || self.estimated & !CorrectionParameters::ALL != 0
            || self.valid & !self.estimated != 0
            || parameters
                .iter()
                .any(|&(bit, v, _, _)| !self.is_valid(bit) && v != 0.0)
        {
            return Err(CorrectionRejection::BadFlags);
        }
        if self.azimuth_correction_rad.abs() > MAX_AZIMUTH_CORRECTION_RAD
            || self.azimuth_sigma_rad < 0.0
            || parameters
                .iter()
                .any(|&(_, v, s, max)| v.abs() > max || s < 0.0)
        {
            return Err(CorrectionRejection::OutOfBounds);
        }
        Ok(())
    }
}

/// M6 (applied by M7a and M7b): θ_corrected = θ_measured + c, wrapped into [0, 2π).
pub fn corrected_azimuth(measured_azimuth_rad: f64, correction_rad: f64) -> Azimuth {
    Azimuth::from_radians(measured_azimuth_rad + correction_rad)
}

/// ρ_corrected = (ρ_measured − b_r) / (1 + g·10⁻⁶) (the joint estimator's range model inverted).
pub fn corrected_slant_range_m(measured_m: f64, range_bias_m: f64, range_gain_ppm: f64) -> f64 {
    (measured_m - range_bias_m) / (1.0 + range_gain_ppm * 1e-6)
}

/// t_corrected = t_stamped − τ (whole ns; saturating, so no stamp can overflow).
pub fn corrected_time_utc_ns(stamped_utc_ns: i64, time_bias_ns: i64) -> i64 {
    stamped_utc_ns.saturating_sub(time_bias_ns)
}

/// A plot's measurement once corrected: what the integrator fuses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectedMeasurement {
    pub slant_range_m: f64,
    pub azimuth: Azimuth,
    /// The true measurement time, UTC ns (the stamp less the time bias).
    pub t_utc_ns: i64,
}

/// M6 applied to a plot as the radar measured it (M7a in the integrator, M7b at the radar:
/// the same function): azimuth [`corrected_azimuth`], range [`corrected_slant_range_m`], time
/// [`corrected_time_utc_ns`], each with the correction's valid parameters only.
pub fn corrected_measurement(plot: &Plot, correction: &Correction) -> CorrectedMeasurement {
    CorrectedMeasurement {
        slant_range_m: corrected_slant_range_m(
            plot.slant_range_m,
            correction.applied_range_bias_m(),
            correction.applied_range_gain_ppm(),
        ),
        azimuth: corrected_azimuth(plot.azimuth_rad, correction.azimuth_correction_rad),
        t_utc_ns: corrected_time_utc_ns(plot.measured_utc_ns, correction.applied_time_bias_ns()),
    }
}

/// M7b at the radar: `plot` as its source publishes it once corrected with `correction`:
/// azimuth and range of [`corrected_measurement`], the stamp unchanged (module
/// documentation), `applied_correction_rad` = c, `applied_range_bias_m`,
/// `applied_range_gain_ppm` and `applied_time_bias_ns` as applied, `correction_epoch` = the
/// correction's epoch, and [`PlotFlags::CORRECTED_AT_SOURCE`] set (so no consumer corrects it
/// twice). The caller decides whether the correction is fit to apply (the publisher applies
/// only converged ones).
pub fn corrected_at_source(plot: &Plot, correction: &Correction) -> Plot {
    let m = corrected_measurement(plot, correction);
    Plot {
        azimuth_rad: m.azimuth.radians(),
        slant_range_m: m.slant_range_m,
        applied_correction_rad: correction.azimuth_correction_rad,
        applied_range_bias_m: correction.applied_range_bias_m(),
        applied_range_gain_ppm: correction.applied_range_gain_ppm(),
        applied_time_bias_ns: correction.applied_time_bias_ns(),
        correction_epoch: correction.epoch,
        flags: plot.flags | PlotFlags::CORRECTED_AT_SOURCE,
        ..*plot
    }
}

/// The measurement a plot corrected at its source fuses as, from the plot alone: its azimuth
/// and range as they are, its time [`corrected_time_utc_ns`]`(stamp, applied_time_bias_ns)`.
/// For a plot with the same correction, equal to [`corrected_measurement`] of the plot before
/// the source corrected it, bit for bit.
pub fn source_corrected_measurement(plot: &Plot) -> CorrectedMeasurement {
    CorrectedMeasurement {
        slant_range_m: plot.slant_range_m,
        azimuth: Azimuth::from_radians(plot.azimuth_rad),
        t_utc_ns: corrected_time_utc_ns(plot.measured_utc_ns, plot.applied_time_bias_ns),
    }
}

/// The azimuth the radar measured, radians: θ_plot − c_applied (wrapped into [0, 2π)) for a
/// plot corrected at its source (M7b undone), θ_plot as it is otherwise.
pub fn measured_azimuth_rad(plot: &Plot) -> f64 {
    if plot.has(PlotFlags::CORRECTED_AT_SOURCE) {
        Azimuth::from_radians(plot.azimuth_rad - plot.applied_correction_rad).radians()
    } else {
        plot.azimuth_rad
    }
}

/// The slant range the radar measured, metres: ρ_plot (1 + g_applied·10⁻⁶) + b_applied for a
/// plot corrected at its source (M7b undone; exact to rounding), ρ_plot otherwise (bit for
/// bit).
pub fn measured_slant_range_m(plot: &Plot) -> f64 {
    if plot.has(PlotFlags::CORRECTED_AT_SOURCE)
        && (plot.applied_range_bias_m != 0.0 || plot.applied_range_gain_ppm != 0.0)
    {
        plot.slant_range_m * (1.0 + plot.applied_range_gain_ppm * 1e-6) + plot.applied_range_bias_m
    } else {
        plot.slant_range_m
    }
}

/// Why a correction was not taken into the table.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CorrectionTableError {
    /// `Correction::validate` failed (NaN, unknown radar, out of bounds, bad state, epoch 0,
    /// bad parameter bits).
    #[error("invalid correction: {0}")]
    Invalid(#[from] CorrectionRejection),
    /// The epoch went backwards for this radar: a stale or replayed table.
    #[error("correction epoch {got} of radar {radar_id} is older than the current {current}")]
    EpochBackwards {
        radar_id: RadarId,
        current: u64,
        got: u64,
    },
    /// The table's header names another layout (a calibrator of another version).
    #[error("correction table of layout version {got}; this process reads version {CORRECTION_LAYOUT_VERSION}")]
    LayoutVersion { got: u32 },
    #[error("correction table header counts {header} entries, the slice holds {slice}")]
    Count { header: u32, slice: usize },
    /// The azimuth correction exceeds the consumer's configured limit
    /// ([`CorrectionLimits::max_azimuth_correction_rad`]).
    #[error("azimuth correction {got_rad} rad of radar {radar_id} beyond the configured {limit_rad} rad")]
    OverLimit {
        radar_id: RadarId,
        got_rad: f64,
        limit_rad: f64,
    },
    /// The epoch advanced by more than [`CorrectionLimits::max_epoch_step`] (a forged or
    /// garbage epoch that would lock every later genuine table out as "backwards").
    #[error(
        "correction epoch {got} of radar {radar_id} jumps from {current} by more than {max_step}"
    )]
    EpochJump {
        radar_id: RadarId,
        current: u64,
        got: u64,
        max_step: u64,
    },
    /// A converged azimuth correction that differs from the current converged one by more
    /// than [`CorrectionLimits::max_jump_sigmas`] of their combined σ, not (yet) confirmed.
    #[error("azimuth correction of radar {radar_id} jumps by {jump_rad} rad, {sigmas:.1} σ")]
    Jump {
        radar_id: RadarId,
        jump_rad: f64,
        sigmas: f64,
    },
}

/// What a consumer believes of a correction beyond its field-by-field validation
/// ([`Correction::validate`]): shared memory is data, not truth (docs/threat-model.md).
///
/// A correction c with σ for a radar whose current converged correction is c₀ with σ₀ is
/// taken when
///
///   |c| ≤ `max_azimuth_correction_rad`,
///   epoch₀ < epoch ≤ epoch₀ + `max_epoch_step`,
///   |c − c₀| ≤ `max_jump_sigmas` · √(σ² + σ₀²)   (both converged),
///
/// A jump beyond the last bound is taken once [`JUMP_CONFIRMATIONS`] consecutive
/// corrections of that radar agree with one another (within the same bound): a real change
/// of the estimate (a radar re-aligned) is followed after a few publications, one garbage
/// table is not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectionLimits {
    pub max_azimuth_correction_rad: f64,
    pub max_epoch_step: u64,
    pub max_jump_sigmas: f64,
}

/// Consecutive agreeing corrections that confirm a jump ([`CorrectionLimits`]).
pub const JUMP_CONFIRMATIONS: u32 = 3;

/// Largest epoch step a table may take: the calibrator publishes one epoch at a time, a
/// consumer that missed tables (the corrections service overwrites old ones) sees larger
/// steps, but never 10⁶ publications between two it read.
pub const MAX_EPOCH_STEP: u64 = 1_000_000;

/// Jumps of a converged correction beyond this many combined σ need confirmation.
pub const MAX_JUMP_SIGMAS: f64 = 8.0;

impl Default for CorrectionLimits {
    fn default() -> Self {
        Self {
            max_azimuth_correction_rad: MAX_AZIMUTH_CORRECTION_RAD,
            max_epoch_step: MAX_EPOCH_STEP,
            max_jump_sigmas: MAX_JUMP_SIGMAS,
        }
    }
}

impl CorrectionLimits {
    /// The default limits with the configured largest azimuth correction (e.g. the
    /// calibrator's `max_correction_rad`), never above the wire's
    /// [`MAX_AZIMUTH_CORRECTION_RAD`]; a limit that is not a positive number keeps the wire's.
    pub fn with_max_azimuth_correction_rad(max_rad: f64) -> Self {
        let max_azimuth_correction_rad = if max_rad > 0.0 {
            max_rad.min(MAX_AZIMUTH_CORRECTION_RAD)
        } else {
            MAX_AZIMUTH_CORRECTION_RAD
        };
        Self {
            max_azimuth_correction_rad,
            ..Self::default()
        }
    }

    /// `Some(σ multiple)` when `c` jumps from `current` by more than the bound (both
    /// converged, finite σ); the one definition every consumer uses.
    pub fn jump_sigmas(&self, current: &Correction, c: &Correction) -> Option<f64> {
        let converged = |x: &Correction| x.state() == Some(CorrectionState::Converged);
        if !(converged(current) && converged(c)) {
            return None;
        }
        let sigma = c.azimuth_sigma_rad.hypot(current.azimuth_sigma_rad);
        if !sigma.is_finite() {
            return None;
        }
        let jump = (c.azimuth_correction_rad - current.azimuth_correction_rad).abs();
        // σ = 0 (an exact correction): any jump at all is beyond it.
        (jump > self.max_jump_sigmas * sigma).then(|| {
            if sigma > 0.0 {
                jump / sigma
            } else {
                f64::INFINITY
            }
        })
    }
}

/// Counters of [`CorrectionTable::update`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CorrectionTableStats {
    pub accepted: u64,
    /// Same epoch received again (history re-delivery): accepted, nothing changes.
    pub repeated: u64,
    pub rejected_unknown_radar: u64,
    pub rejected_non_finite: u64,
    pub rejected_out_of_bounds: u64,
    pub rejected_bad_state: u64,
    pub rejected_bad_epoch: u64,
    pub rejected_epoch_backwards: u64,
    pub rejected_bad_flags: u64,
    /// Beyond the configured azimuth limit ([`CorrectionLimits::max_azimuth_correction_rad`]).
    pub rejected_over_limit: u64,
    /// Epoch steps beyond [`CorrectionLimits::max_epoch_step`].
    pub rejected_epoch_jump: u64,
    /// Unconfirmed jumps beyond [`CorrectionLimits::max_jump_sigmas`].
    pub rejected_jump: u64,
    /// Whole tables refused because their header names another layout version
    /// ([`CORRECTION_LAYOUT_VERSION`]) or a count that is not the slice's length; their
    /// entries are not counted one by one.
    pub rejected_tables: u64,
}

impl CorrectionTableStats {
    pub fn rejected_total(&self) -> u64 {
        self.rejected_unknown_radar
            + self.rejected_non_finite
            + self.rejected_out_of_bounds
            + self.rejected_bad_state
            + self.rejected_bad_epoch
            + self.rejected_epoch_backwards
            + self.rejected_bad_flags
            + self.rejected_over_limit
            + self.rejected_epoch_jump
            + self.rejected_jump
    }
}

/// The latest valid correction of each radar, as received from the calibrator.
///
/// Every correction is validated (`Correction::validate`), must not go back in epoch and
/// must pass the table's [`CorrectionLimits`]; rejected ones are counted per reason and leave
/// the table unchanged. The integrator (M7a) and the publisher's source-side corrector (M7b)
/// both take corrections through this table, so both believe the same ones.
#[derive(Debug, Clone, Default)]
pub struct CorrectionTable {
    radars: RadarSet,
    entries: BTreeMap<RadarId, Correction>,
    stats: CorrectionTableStats,
    limits: CorrectionLimits,
    /// Per radar: the last rejected jump and how many consecutive ones agreed with it.
    jumps: BTreeMap<RadarId, (Correction, u32)>,
}

impl CorrectionTable {
    /// An empty table that accepts corrections of `radars`, with the default
    /// [`CorrectionLimits`].
    pub fn new(radars: RadarSet) -> Self {
        Self::with_limits(radars, CorrectionLimits::default())
    }

    /// An empty table with the given limits.
    pub fn with_limits(radars: RadarSet, limits: CorrectionLimits) -> Self {
        Self {
            radars,
            entries: BTreeMap::new(),
            stats: CorrectionTableStats::default(),
            limits,
            jumps: BTreeMap::new(),
        }
    }

    pub fn limits(&self) -> &CorrectionLimits {
        &self.limits
    }

    /// Takes one correction (the newest of its radar replaces the older one).
    pub fn update(&mut self, correction: &Correction) -> Result<(), CorrectionTableError> {
        let result = self.try_update(correction);
        match result {
            Ok(()) => {}
            Err(CorrectionTableError::EpochBackwards { .. }) => {
                self.stats.rejected_epoch_backwards += 1
            }
            Err(CorrectionTableError::OverLimit { .. }) => self.stats.rejected_over_limit += 1,
            Err(CorrectionTableError::EpochJump { .. }) => self.stats.rejected_epoch_jump += 1,
            Err(CorrectionTableError::Jump { .. }) => self.stats.rejected_jump += 1,
            // Not produced for one entry.
            Err(
                CorrectionTableError::LayoutVersion { .. } | CorrectionTableError::Count { .. },
            ) => self.stats.rejected_tables += 1,
            Err(CorrectionTableError::Invalid(r)) => match r {
                CorrectionRejection::UnknownRadar => self.stats.rejected_unknown_radar += 1,
                CorrectionRejection::NonFinite => self.stats.rejected_non_finite += 1,
                CorrectionRejection::OutOfBounds => self.stats.rejected_out_of_bounds += 1,
                CorrectionRejection::BadState => self.stats.rejected_bad_state += 1,
                CorrectionRejection::BadEpoch => self.stats.rejected_bad_epoch += 1,
                CorrectionRejection::BadFlags => self.stats.rejected_bad_flags += 1,
            },
        }
        result
    }

    fn try_update(&mut self, c: &Correction) -> Result<(), CorrectionTableError> {
        c.validate(&self.radars)?;
        if c.azimuth_correction_rad.abs() > self.limits.max_azimuth_correction_rad {
            return Err(CorrectionTableError::OverLimit {
                radar_id: c.radar_id,
                got_rad: c.azimuth_correction_rad,
                limit_rad: self.limits.max_azimuth_correction_rad,
            });
        }
        if let Some(current) = self.entries.get(&c.radar_id) {
            if c.epoch < current.epoch {
                return Err(CorrectionTableError::EpochBackwards {
                    radar_id: c.radar_id,
                    current: current.epoch,
                    got: c.epoch,
                });
            }
            if c.epoch == current.epoch {
                self.stats.repeated += 1;
                return Ok(());
            }
            if c.epoch - current.epoch > self.limits.max_epoch_step {
                return Err(CorrectionTableError::EpochJump {
                    radar_id: c.radar_id,
                    current: current.epoch,
                    got: c.epoch,
                    max_step: self.limits.max_epoch_step,
                });
            }
            if let Some(sigmas) = self.limits.jump_sigmas(current, c) {
                // Confirmed by consecutive corrections that agree with the first jump.
                let count = match self.jumps.get(&c.radar_id) {
                    Some((first, n))
                        if c.epoch > first.epoch && self.limits.jump_sigmas(first, c).is_none() =>
                    {
                        n + 1
                    }
                    _ => 1,
                };
                if count < JUMP_CONFIRMATIONS {
                    let first = match self.jumps.get(&c.radar_id) {
                        Some((first, _)) if count > 1 => *first,
                        _ => *c,
                    };
                    self.jumps.insert(c.radar_id, (first, count));
                    return Err(CorrectionTableError::Jump {
                        radar_id: c.radar_id,
                        jump_rad: (c.azimuth_correction_rad - current.azimuth_correction_rad).abs(),
                        sigmas,
                    });
                }
            }
        }
        self.jumps.remove(&c.radar_id);
        self.entries.insert(c.radar_id, *c);
        self.stats.accepted += 1;
        Ok(())
    }

    /// Takes a whole published table (one slice); returns how many entries were accepted.
    /// Rejections are counted in [`CorrectionTable::stats`].
    pub fn update_all(&mut self, corrections: &[Correction]) -> usize {
        corrections
            .iter()
            .filter(|c| self.update(c).is_ok())
            .count()
    }

    /// Takes a published table with its header: refused whole (and counted in
    /// `rejected_tables`) when the header's layout version is not [`CORRECTION_LAYOUT_VERSION`]
    /// or its count is not the slice's length; otherwise [`CorrectionTable::update_all`].
    pub fn update_table(
        &mut self,
        header: &CorrectionHeader,
        corrections: &[Correction],
    ) -> Result<usize, CorrectionTableError> {
        if header.layout_version != CORRECTION_LAYOUT_VERSION {
            self.stats.rejected_tables += 1;
            return Err(CorrectionTableError::LayoutVersion {
                got: header.layout_version,
            });
        }
        if header.count as usize != corrections.len() {
            self.stats.rejected_tables += 1;
            return Err(CorrectionTableError::Count {
                header: header.count,
                slice: corrections.len(),
            });
        }
        Ok(self.update_all(corrections))
    }

    /// The latest valid correction of a radar, whatever its state.
    pub fn get(&self, radar_id: RadarId) -> Option<&Correction> {
        self.entries.get(&radar_id)
    }

    /// The latest correction of a radar if it is converged (the only ones M7a applies).
    pub fn converged(&self, radar_id: RadarId) -> Option<&Correction> {
        self.get(radar_id)
            .filter(|c| c.state() == Some(CorrectionState::Converged))
    }

    pub fn stats(&self) -> &CorrectionTableStats {
        &self.stats
    }

    pub fn radars(&self) -> &RadarSet {
        &self.radars
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn validation_names_the_defect() {
        let radars = RadarSet::new([1]);
        let good = Correction {
            epoch: 1,
            radar_id: 1,
            azimuth_sigma_rad: 1e-4,
            ..Default::default()
        };
        assert_eq!(good.validate(&radars), Ok(()));
        assert_eq!(
            Correction {
                radar_id: 2,
                ..good
            }
            .validate(&radars),
            Err(CorrectionRejection::UnknownRadar)
        );
        assert_eq!(
            Correction { epoch: 0, ..good }.validate(&radars),
            Err(CorrectionRejection::BadEpoch)
        );
        assert_eq!(
            Correction { state: 9, ..good }.validate(&radars),
            Err(CorrectionRejection::BadState)
        );
        assert_eq!(
            Correction {
                azimuth_correction_rad: f64::NAN,
                ..good
            }
            .validate(&radars),
            Err(CorrectionRejection::NonFinite)
        );
        assert_eq!(
            Correction {
                azimuth_correction_rad: 0.5,
                ..good
            }
            .validate(&radars),
            Err(CorrectionRejection::OutOfBounds)
        );
        let unobservable = Correction {
            azimuth_sigma_rad: f64::INFINITY,
            state: CorrectionState::Unobservable as u8,
            ..good
        };
        assert_eq!(unobservable.validate(&radars), Ok(()));
    }

    fn converged(radar_id: RadarId, epoch: u64, c_rad: f64, sigma_rad: f64) -> Correction {
        Correction {
            epoch,
            radar_id,
            azimuth_correction_rad: c_rad,
            azimuth_sigma_rad: sigma_rad,
            state: CorrectionState::Converged as u8,
            samples_used: 100,
            ..Default::default()
        }
    }

    #[test]
    fn the_table_keeps_the_newest_valid_correction_and_counts_the_rest() {
        let mut t = CorrectionTable::new(RadarSet::new([1, 2]));
        assert_eq!(t.update(&converged(1, 3, 0.001, 1e-4)), Ok(()));
        assert_eq!(t.update(&converged(1, 3, 0.001, 1e-4)), Ok(())); // re-delivered
        assert_eq!(t.update(&converged(1, 4, 0.002, 1e-4)), Ok(()));
        assert_eq!(
            t.update(&converged(1, 2, 0.009, 1e-4)),
            Err(CorrectionTableError::EpochBackwards {
                radar_id: 1,
                current: 4,
                got: 2
            })
        );
        assert!(t.update(&converged(7, 5, 0.0, 1e-4)).is_err());
        assert!(t.update(&converged(2, 5, f64::NAN, 1e-4)).is_err());
        assert!(t.update(&converged(2, 0, 0.0, 1e-4)).is_err());
        assert!(t.update(&converged(2, 5, 0.5, 1e-4)).is_err());
        assert_eq!(t.get(1).map(|c| c.azimuth_correction_rad), Some(0.002));
        assert!(t.get(2).is_none());
        let s = t.stats();
        assert_eq!((s.accepted, s.repeated), (2, 1));
        assert_eq!(
            (
                s.rejected_epoch_backwards,
                s.rejected_unknown_radar,
                s.rejected_non_finite,
                s.rejected_bad_epoch,
                s.rejected_out_of_bounds
            ),
            (1, 1, 1, 1, 1)
        );
        assert_eq!(s.rejected_total(), 5);
    }

    #[test]
    fn a_correction_beyond_the_limit_an_epoch_jump_and_an_unconfirmed_jump_are_refused() {
        let limits = CorrectionLimits::with_max_azimuth_correction_rad(0.02);
        let mut t = CorrectionTable::with_limits(RadarSet::new([1]), limits);
        assert_eq!(t.update(&converged(1, 1, 0.004, 1e-4)), Ok(()));
        // 0.05 rad: within the wire's 0.1 rad, beyond the configured 0.02 rad.
        assert!(matches!(
            t.update(&converged(1, 2, 0.05, 1e-4)),
            Err(CorrectionTableError::OverLimit { .. })
        ));
        // An epoch of 2⁶² would make every later genuine table "backwards": refused.
        assert!(matches!(
            t.update(&converged(1, 1 << 62, 0.004, 1e-4)),
            Err(CorrectionTableError::EpochJump { .. })
        ));
        assert_eq!(t.update(&converged(1, 3, 0.0041, 1e-4)), Ok(()));
        // 0.015 rad from 0.0041 at σ = 1e-4: ~77 σ. One table is not believed...
        assert!(matches!(
            t.update(&converged(1, 4, 0.015, 1e-4)),
            Err(CorrectionTableError::Jump { .. })
        ));
        assert_eq!(t.converged(1).unwrap().azimuth_correction_rad, 0.0041);
        // ... a genuine next table is, and forgets the candidate.
        assert_eq!(t.update(&converged(1, 5, 0.0042, 1e-4)), Ok(()));
        // A real re-alignment: three agreeing tables in a row confirm it.
        for epoch in 6..8 {
            assert!(t.update(&converged(1, epoch, 0.015, 1e-4)).is_err());
        }
        assert_eq!(t.update(&converged(1, 8, 0.0151, 1e-4)), Ok(()));
        assert_eq!(t.converged(1).unwrap().azimuth_correction_rad, 0.0151);
        let s = t.stats();
        assert_eq!(
            (
                s.rejected_over_limit,
                s.rejected_epoch_jump,
                s.rejected_jump
            ),
            (1, 1, 3)
        );
        assert_eq!(s.rejected_total(), 5);
        assert_eq!(s.accepted, 4);
    }

    #[test]
    fn only_converged_corrections_are_offered_for_m7a() {
        let mut t = CorrectionTable::new(RadarSet::new([1]));
        let warming = Correction {
            state: CorrectionState::WarmingUp as u8,
            ..converged(1, 1, 0.003, 1e-3)
        };
        t.update(&warming).unwrap();
        assert!(t.get(1).is_some());
        assert!(t.converged(1).is_none());
        t.update(&converged(1, 2, 0.003, 1e-4)).unwrap();
        assert!(t.converged(1).is_some());
    }

    #[test]
    fn a_correction_applied_at_the_source_is_undone_exactly() {
        let c = converged(1, 4, -0.005, 1e-4);
        let p = Plot {
            radar_id: 1,
            azimuth_rad: 0.002,
            slant_range_m: 5e4,
            measured_utc_ns: 1,
            ..Default::default()
        };
        // Wraps below north: 0.002 − 0.005 → 2π − 0.003.
        let q = corrected_at_source(&p, &c);
        assert!((q.azimuth_rad - (std::f64::consts::TAU - 0.003)).abs() < 1e-12);
        assert_eq!(
            q.azimuth_rad,
            corrected_azimuth(p.azimuth_rad, c.azimuth_correction_rad).radians()
        );
        assert_eq!((q.applied_correction_rad, q.correction_epoch), (-0.005, 4));
        assert!(q.has(PlotFlags::CORRECTED_AT_SOURCE));
        assert!((measured_azimuth_rad(&q) - 0.002).abs() < 1e-12);
        // A plot not corrected at source is its own measurement, bit for bit.
        assert_eq!(measured_azimuth_rad(&p).to_bits(), p.azimuth_rad.to_bits());
    }

    /// A converged correction with every parameter valid.
    fn full(radar_id: RadarId, epoch: u64) -> Correction {
        Correction {
            range_bias_m: 60.0,
            range_bias_sigma_m: 2.0,
            range_gain_ppm: 25.0,
            range_gain_sigma_ppm: 3.0,
            time_bias_s: 0.25,
            time_bias_sigma_s: 0.004,
            valid: CorrectionParameters::ALL,
            estimated: CorrectionParameters::ALL,
            ..converged(radar_id, epoch, -0.004, 1e-4)
        }
    }

    #[test]
    fn range_and_time_parameters_are_validated() {
        let radars = RadarSet::new([1]);
        let good = full(1, 1);
        assert_eq!(good.validate(&radars), Ok(()));
        type Defect = (fn(&mut Correction), CorrectionRejection);
        let cases: [Defect; 10] = [
            (
                |c| c.range_bias_m = f64::NAN,
                CorrectionRejection::NonFinite,
            ),
            (
                |c| c.time_bias_s = f64::INFINITY,
                CorrectionRejection::NonFinite,
            ),
            (
                |c| c.range_gain_sigma_ppm = f64::NAN,
                CorrectionRejection::NonFinite,
            ),
            (|c| c.range_gain_ppm = 1e6, CorrectionRejection::OutOfBounds),
            (
                |c| c.range_bias_m = -1500.0,
                CorrectionRejection::OutOfBounds,
            ),
            (|c| c.time_bias_s = 7.0, CorrectionRejection::OutOfBounds),
            (
                |c| c.range_bias_sigma_m = -1.0,
                CorrectionRejection::OutOfBounds,
            ),
            (|c| c.valid |= 1 << 5, CorrectionRejection::BadFlags),
            (|c| c.estimated = 0, CorrectionRejection::BadFlags),
            // A value for a parameter that is not applied.
            (
                |c| c.valid = CorrectionParameters::RANGE_BIAS,
                CorrectionRejection::BadFlags,
            ),
        ];
        for (mutate, want) in cases {
            let mut c = good;
            mutate(&mut c);
            assert_eq!(c.validate(&radars), Err(want), "{c:?}");
        }
        // Estimated but unobservable: 0, σ ∞, not valid.
        let held = Correction {
            time_bias_s: 0.0,
            time_bias_sigma_s: f64::INFINITY,
            valid: CorrectionParameters::RANGE_BIAS | CorrectionParameters::RANGE_GAIN,
            ..good
        };
        assert_eq!(held.validate(&radars), Ok(()));
        assert_eq!(held.applied_time_bias_ns(), 0);
        // A valid parameter's σ must be finite.
        assert_eq!(
            Correction {
                range_bias_sigma_m: f64::INFINITY,
                ..good
            }
            .validate(&radars),
            Err(CorrectionRejection::NonFinite)
        );
    }

    #[test]
    fn bad_entries_are_counted_and_skipped_and_the_good_ones_kept() {
        let mut t = CorrectionTable::new(RadarSet::new([1, 2, 3, 4]));
        let nan = Correction {
            range_bias_m: f64::NAN,
            ..full(2, 1)
        };
        let huge_gain = Correction {
            range_gain_ppm: 1e6,
            ..full(3, 1)
        };
        let unknown = full(9, 1);
        let table = [full(1, 1), nan, huge_gain, unknown, full(4, 1)];
        let header = CorrectionHeader::new(1, 1, table.len() as u32);
        assert_eq!(t.update_table(&header, &table), Ok(2));
        assert_eq!(t.get(1).map(|c| c.range_gain_ppm), Some(25.0));
        assert!(t.get(4).is_some());
        assert!(t.get(2).is_none() && t.get(3).is_none());
        let s = t.stats();
        assert_eq!(
            (
                s.accepted,
                s.rejected_non_finite,
                s.rejected_out_of_bounds,
                s.rejected_unknown_radar
            ),
            (2, 1, 1, 1)
        );
        assert_eq!(s.rejected_total(), 3);
    }

    #[test]
    fn a_table_of_another_layout_version_is_refused_whole() {
        let mut t = CorrectionTable::new(RadarSet::new([1]));
        let table = [full(1, 1)];
        let old = CorrectionHeader {
            layout_version: 1,
            ..CorrectionHeader::new(1, 1, 1)
        };
        let err = t.update_table(&old, &table).unwrap_err();
        assert_eq!(err, CorrectionTableError::LayoutVersion { got: 1 });
        assert!(err.to_string().contains("layout version 1"), "{err}");
        // A v1 publisher's header has 0 in these bytes (its `_reserved`).
        let v1 = CorrectionHeader {
            layout_version: 0,
            ..CorrectionHeader::new(1, 1, 1)
        };
        assert!(t.update_table(&v1, &table).is_err());
        let short = CorrectionHeader::new(1, 1, 2);
        assert!(t.update_table(&short, &table).is_err());
        assert!(t.get(1).is_none());
        assert_eq!(t.stats().rejected_tables, 3);
        assert_eq!(
            t.update_table(&CorrectionHeader::new(1, 1, 1), &table),
            Ok(1)
        );
    }

    #[test]
    fn range_and_time_are_corrected_once_and_undone() {
        let c = full(1, 7);
        let p = Plot {
            radar_id: 1,
            azimuth_rad: 1.0,
            slant_range_m: 150_000.0,
            measured_utc_ns: 1_000_000_000_000,
            ..Default::default()
        };
        let m = corrected_measurement(&p, &c);
        // (150 000 − 60) / (1 + 25e-6)
        assert!((m.slant_range_m - 149_936.251_593_7).abs() < 1e-6, "{m:?}");
        assert_eq!(m.t_utc_ns, 1_000_000_000_000 - 250_000_000);
        assert!((m.azimuth.radians() - 0.996).abs() < 1e-12);
        // M7b: the source's plot fuses as M7a's, bit for bit; the stamp is unchanged.
        let q = corrected_at_source(&p, &c);
        assert_eq!(q.measured_utc_ns, p.measured_utc_ns);
        assert_eq!(q.applied_time_bias_ns, 250_000_000);
        assert_eq!(
            (q.applied_range_bias_m, q.applied_range_gain_ppm),
            (60.0, 25.0)
        );
        assert_eq!(q.validate(&RadarSet::new([1])), Ok(()));
        let n = source_corrected_measurement(&q);
        assert_eq!(n.slant_range_m.to_bits(), m.slant_range_m.to_bits());
        assert_eq!(n.azimuth.radians().to_bits(), m.azimuth.radians().to_bits());
        assert_eq!(n.t_utc_ns, m.t_utc_ns);
        // Undone (the calibrator's raw measurement).
        assert!((measured_slant_range_m(&q) - 150_000.0).abs() < 1e-9);
        assert!((measured_azimuth_rad(&q) - 1.0).abs() < 1e-12);
        assert_eq!(
            measured_slant_range_m(&p).to_bits(),
            p.slant_range_m.to_bits()
        );
        // Parameters not valid are not applied.
        let azimuth_only = Correction {
            range_bias_m: 0.0,
            range_gain_ppm: 0.0,
            time_bias_s: 0.0,
            valid: 0,
            ..c
        };
        let a = corrected_measurement(&p, &azimuth_only);
        assert_eq!(a.slant_range_m, p.slant_range_m);
        assert_eq!(a.t_utc_ns, p.measured_utc_ns);
        // σ of the range correction over the valid parameters.
        assert!((c.range_sigma_m(100_000.0) - (4.0f64 + 0.09).sqrt()).abs() < 1e-12);
        assert_eq!(azimuth_only.range_sigma_m(100_000.0), 0.0);
    }
}
