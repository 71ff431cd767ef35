//! The prior-art integrator: no alignment correction at all.

use super::{AppliedCorrection, CorrectedPlot, CorrectionTable, Corrector};
use boresight_geo::Azimuth;
use boresight_wire::correction::{measured_azimuth_rad, measured_slant_range_m};
use boresight_wire::Plot;

/// θ_fused = θ_measured, ρ_fused = ρ_measured, t_fused = the stamp, σ_b = `bias_sigma_rad` (0 in
/// the baseline presets: today's integrators do not model the alignment error, they hide it
/// with the gate).
///
/// A plot corrected at source (M7b) has its source correction taken out again
/// ([`measured_azimuth_rad`], [`measured_slant_range_m`]; its stamp is the radar's own), so the
/// baseline replayed on the plots of an M7b run sees what the radars measured. The correction
/// table is ignored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncorrectedCorrector {
    pub bias_sigma_rad: f64,
}

impl Corrector for UncorrectedCorrector {
    fn correct(&self, plot: &Plot, _table: &CorrectionTable) -> CorrectedPlot {
        CorrectedPlot {
            slant_range_m: measured_slant_range_m(plot),
            azimuth: Azimuth::from_radians(measured_azimuth_rad(plot)),
            t_utc_ns: plot.measured_utc_ns,
            bias_sigma_rad: self.bias_sigma_rad,
            range_bias_sigma_m: 0.0,
            applied: AppliedCorrection::None,
            // The prior art places a flight level as if it were geometric height.
            atmosphere: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_wire::{Correction, CorrectionState, PlotFlags, RadarSet};

    #[test]
    fn the_baseline_uses_measured_azimuths_even_for_source_corrected_plots() {
        let mut t = CorrectionTable::new(RadarSet::new([1]));
        t.update(&Correction {
            epoch: 1,
            radar_id: 1,
            azimuth_correction_rad: 0.004,
            azimuth_sigma_rad: 1e-4,
            state: CorrectionState::Converged as u8,
            ..Default::default()
        })
        .unwrap();
        let u = UncorrectedCorrector {
            bias_sigma_rad: 0.0,
        };
        let p = Plot {
            radar_id: 1,
            azimuth_rad: 1.0,
            slant_range_m: 5e4,
            ..Default::default()
        };
        assert_eq!(u.correct(&p, &t).azimuth.radians(), 1.0);
        let q = Plot {
            azimuth_rad: 1.004,
            applied_correction_rad: 0.004,
            correction_epoch: 1,
            flags: PlotFlags::CORRECTED_AT_SOURCE,
            ..p
        };
        let out = u.correct(&q, &t);
        assert!((out.azimuth.radians() - 1.0).abs() < 1e-12);
        assert_eq!(out.bias_sigma_rad, 0.0);
        assert_eq!(out.applied, AppliedCorrection::None);
    }
}
