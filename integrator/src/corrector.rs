//! The `Corrector` role: which azimuth (and range) of a plot the integrator fuses, and how
//! uncertain its alignment is (method rule M7).
//!
//! Variants: [`CentralCorrector`] (M7a, with the M7b "never correct twice" rule) and
//! [`UncorrectedCorrector`] (the prior-art integrators, which know nothing of alignment
//! errors). The corrections themselves arrive in a [`CorrectionTable`] (the wire contract's),
//! which keeps the latest valid [`Correction`](boresight_wire::Correction) of each radar; the
//! arithmetic of applying and undoing a correction is the wire contract's too
//! ([`boresight_wire::correction`]), so the radar (M7b), the calibrator and this corrector
//! compute it alike.

mod central;
mod uncorrected;

pub use central::CentralCorrector;
pub use uncorrected::UncorrectedCorrector;

pub use boresight_wire::correction::{CorrectionTable, CorrectionTableError, CorrectionTableStats};

use boresight_geo::Azimuth;
use boresight_wire::{AtmosphereCorrection, Plot};

/// Which correction a plot's fused azimuth contains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AppliedCorrection {
    /// The azimuth as measured (no correction known, not converged, or the uncorrected baseline).
    None,
    /// M7a: corrected here with the table's correction of this epoch.
    Central { epoch: u64 },
    /// M7b: corrected by the radar itself with this epoch; not corrected again.
    AtSource { epoch: u64 },
}

/// A plot as the measurement model sees it after the corrector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectedPlot {
    pub slant_range_m: f64,
    pub azimuth: Azimuth,
    /// The time the plot is fused at, UTC ns: its stamp less the radar's time-stamp offset
    /// when one is applied.
    pub t_utc_ns: i64,
    /// Standard deviation of the azimuth error left after correction (the alignment
    /// uncertainty), radians; added to the radar's random σ_θ in quadrature.
    pub bias_sigma_rad: f64,
    /// Same for the range (from an estimated range offset and gain), metres.
    pub range_bias_sigma_m: f64,
    pub applied: AppliedCorrection,
    /// The atmosphere the plot's flight level (pressure altitude) is converted to geometric
    /// height under: the table's latest valid estimate (M7a and M7b alike: a source does not
    /// change heights); `None` (none received, or the uncorrected baseline): the pressure
    /// altitude is taken as the height, with a wider σ ([`crate::measurement`]).
    pub atmosphere: Option<AtmosphereCorrection>,
}

/// The role. Equations (docs/architecture.md, "Sign convention": bias = measured − true,
/// correction = −bias):
///
/// θ_fused = θ_measured + c,  ρ_fused = (ρ_measured − b_r)/(1 + g·10⁻⁶),  t_fused = t_stamp − τ
///   (M6/M7a, with the radar's converged correction's valid parameters,
///   [`boresight_wire::correction::corrected_measurement`])
///
/// θ_fused = θ_plot, ρ_fused = ρ_plot, t_fused = t_stamp − τ_applied
///   (M7b: the plot says `CORRECTED_AT_SOURCE`; the source already corrected it,
///   [`boresight_wire::correction::source_corrected_measurement`])
///
/// and the residual alignment uncertainty σ_b that the measurement model adds to σ_θ:
/// R_xy = J diag(σ_r² + σ_rb², σ_θ² + σ_b²) Jᵀ; and the atmosphere a flight level's height
/// is converted under ([`CorrectedPlot::atmosphere`]).
pub trait Corrector {
    fn correct(&self, plot: &Plot, table: &CorrectionTable) -> CorrectedPlot;
}
