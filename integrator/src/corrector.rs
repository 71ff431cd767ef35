//! The `Corrector` role: which azimuth (and range) of a plot the integrator fuses, and how
//! uncertain its alignment is (method rule M7).
//!
//! Variants: [`CentralCorrector`] (M7a, with the M7b "never correct twice" rule) and
//! [`UncorrectedCorrector`] (the prior-art integrators, which know nothing of alignment
//! errors). The corrections themselves arrive in a [`CorrectionTable`], which keeps the latest
//! valid [`Correction`] of each radar.

mod central;
mod uncorrected;

pub use central::CentralCorrector;
pub use uncorrected::UncorrectedCorrector;

use boresight_geo::Azimuth;
use boresight_wire::{Correction, CorrectionRejection, CorrectionState, Plot, RadarId, RadarSet};
use std::collections::BTreeMap;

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
    /// Standard deviation of the azimuth error left after correction (the alignment
    /// uncertainty), radians; added to the radar's random σ_θ in quadrature.
    pub bias_sigma_rad: f64,
    /// Same for the range (from an estimated range correction), metres.
    pub range_bias_sigma_m: f64,
    pub applied: AppliedCorrection,
}

/// The role. Equations (architecture.md sign convention: bias = measured − true, correction = −bias):
///
/// θ_fused = θ_measured + c  (M6/M7a, c = `azimuth_correction_rad` of the radar's converged correction)
///
/// θ_fused = θ_plot          (M7b: the plot says `CORRECTED_AT_SOURCE`; the source already added c)
///
/// and the residual alignment uncertainty σ_b that the measurement model adds to σ_θ:
/// R_xy = J diag(σ_r² + σ_rb², σ_θ² + σ_b²) Jᵀ.
pub trait Corrector {
    fn correct(&self, plot: &Plot, table: &CorrectionTable) -> CorrectedPlot;
}

/// Why a correction was not taken into the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CorrectionTableError {
    /// `Correction::validate` failed (NaN, unknown radar, out of bounds, bad state, epoch 0).
    #[error("invalid correction: {0}")]
    Invalid(#[from] CorrectionRejection),
    /// The epoch went backwards for this radar: a stale or replayed table.
    #[error("correction epoch {got} of radar {radar_id} is older than the current {current}")]
    EpochBackwards {
        radar_id: RadarId,
        current: u64,
        got: u64,
    },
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
}

impl CorrectionTableStats {
    pub fn rejected_total(&self) -> u64 {
        self.rejected_unknown_radar
            + self.rejected_non_finite
            + self.rejected_out_of_bounds
            + self.rejected_bad_state
            + self.rejected_bad_epoch
            + self.rejected_epoch_backwards
    }
}

/// The latest valid correction of each radar, as received from the calibrator.
///
/// Every correction is validated (`Correction::validate`) and must not go back in epoch;
/// rejected ones are counted per reason and leave the table unchanged.
#[derive(Debug, Clone, Default)]
pub struct CorrectionTable {
    radars: RadarSet,
    entries: BTreeMap<RadarId, Correction>,
    stats: CorrectionTableStats,
}

impl CorrectionTable {
    /// An empty table that accepts corrections of `radars`.
    pub fn new(radars: RadarSet) -> Self {
        Self {
            radars,
            entries: BTreeMap::new(),
            stats: CorrectionTableStats::default(),
        }
    }

    /// Takes one correction (the newest of its radar replaces the older one).
    pub fn update(&mut self, correction: &Correction) -> Result<(), CorrectionTableError> {
        let result = self.try_update(correction);
        match result {
            Ok(()) => {}
            Err(CorrectionTableError::EpochBackwards { .. }) => {
                self.stats.rejected_epoch_backwards += 1
            }
            Err(CorrectionTableError::Invalid(r)) => match r {
                CorrectionRejection::UnknownRadar => self.stats.rejected_unknown_radar += 1,
                CorrectionRejection::NonFinite => self.stats.rejected_non_finite += 1,
                CorrectionRejection::OutOfBounds => self.stats.rejected_out_of_bounds += 1,
                CorrectionRejection::BadState => self.stats.rejected_bad_state += 1,
                CorrectionRejection::BadEpoch => self.stats.rejected_bad_epoch += 1,
            },
        }
        result
    }

    fn try_update(&mut self, c: &Correction) -> Result<(), CorrectionTableError> {
        c.validate(&self.radars)?;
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
        }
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

    pub(crate) fn converged(
        radar_id: RadarId,
        epoch: u64,
        c_rad: f64,
        sigma_rad: f64,
    ) -> Correction {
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
}
