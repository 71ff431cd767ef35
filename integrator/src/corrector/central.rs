//! M7a with the M7b rule: the integrator corrects centrally, except plots corrected at source.

use super::{AppliedCorrection, CorrectedPlot, CorrectionTable, Corrector};
use boresight_geo::Azimuth;
use boresight_wire::correction::{corrected_measurement, source_corrected_measurement};
use boresight_wire::{Plot, PlotFlags};

/// M7a: the latest *converged* correction of the plot's radar is applied with the wire
/// contract's arithmetic ([`corrected_measurement`]): θ + c, (ρ − b_r)/(1 + g·10⁻⁶), t − τ, each
/// parameter only when the correction marks it valid; σ_b = its `azimuth_sigma_rad`,
/// σ_rb = [`Correction::range_sigma_m`](boresight_wire::Correction::range_sigma_m) at the
/// plot's range.
///
/// M7b: a plot flagged `CORRECTED_AT_SOURCE` already contains its source's correction; it is
/// never corrected twice: azimuth and range as they are, time stamp − `applied_time_bias_ns`
/// ([`source_corrected_measurement`]). σ_b, σ_rb are those of the table's converged correction
/// of that radar (the source applies the same table), or `unconverged_bias_sigma_rad` and 0
/// when the table has none.
///
/// Heights: the table's latest valid atmosphere estimate (the correction header's,
/// [`CorrectionTable::atmosphere`]) goes with every plot, whatever its radar's state and
/// whether it was corrected at source, so the measurement model converts its flight level to
/// geometric height the same way in M7a and M7b.
///
/// A radar without a converged correction (none yet, warming up, unobservable) is fused
/// uncorrected, with σ_b = `unconverged_bias_sigma_rad`: the prior bound on an alignment
/// error, so its plots still associate; it is never dropped.
///
/// M7a and M7b give bit-identical output: both compute the corrected azimuth, range and time
/// with [`corrected_measurement`] (M7b at the radar, through `corrected_at_source`), with the
/// same converged correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentralCorrector {
    pub unconverged_bias_sigma_rad: f64,
}

impl Corrector for CentralCorrector {
    fn correct(&self, plot: &Plot, table: &CorrectionTable) -> CorrectedPlot {
        let converged = table.converged(plot.radar_id);
        let (m, applied) = if plot.has(PlotFlags::CORRECTED_AT_SOURCE) {
            (
                source_corrected_measurement(plot),
                AppliedCorrection::AtSource {
                    epoch: plot.correction_epoch,
                },
            )
        } else if let Some(c) = converged {
            (
                corrected_measurement(plot, c),
                AppliedCorrection::Central { epoch: c.epoch },
            )
        } else {
            (
                boresight_wire::correction::CorrectedMeasurement {
                    slant_range_m: plot.slant_range_m,
                    azimuth: Azimuth::from_radians(plot.azimuth_rad),
                    t_utc_ns: plot.measured_utc_ns,
                },
                AppliedCorrection::None,
            )
        };
        let (bias_sigma_rad, range_bias_sigma_m) = match converged {
            Some(c) => (c.azimuth_sigma_rad, c.range_sigma_m(m.slant_range_m)),
            None => (self.unconverged_bias_sigma_rad, 0.0),
        };
        CorrectedPlot {
            slant_range_m: m.slant_range_m,
            azimuth: m.azimuth,
            t_utc_ns: m.t_utc_ns,
            bias_sigma_rad,
            range_bias_sigma_m,
            applied,
            atmosphere: table.atmosphere().copied(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_wire::{Correction, CorrectionParameters, CorrectionState, RadarSet};

    fn table(state: CorrectionState) -> CorrectionTable {
        let mut t = CorrectionTable::new(RadarSet::new([1, 2]));
        t.update(&Correction {
            epoch: 5,
            radar_id: 1,
            azimuth_correction_rad: -0.005,
            azimuth_sigma_rad: 2e-4,
            state: state as u8,
            ..Default::default()
        })
        .unwrap();
        t
    }

    fn plot(az: f64) -> Plot {
        Plot {
            radar_id: 1,
            slant_range_m: 1e5,
            azimuth_rad: az,
            measured_utc_ns: 1,
            ..Default::default()
        }
    }

    const C: CentralCorrector = CentralCorrector {
        unconverged_bias_sigma_rad: 0.005,
    };

    #[test]
    fn m7a_adds_the_converged_correction_and_wraps() {
        let out = C.correct(&plot(0.002), &table(CorrectionState::Converged));
        assert!((out.azimuth.radians() - (std::f64::consts::TAU - 0.003)).abs() < 1e-12);
        assert_eq!(out.bias_sigma_rad, 2e-4);
        assert_eq!(out.applied, AppliedCorrection::Central { epoch: 5 });
    }

    #[test]
    fn m7b_plots_are_never_corrected_twice() {
        let mut p = plot(1.0);
        p.flags |= PlotFlags::CORRECTED_AT_SOURCE;
        p.correction_epoch = 4;
        p.applied_correction_rad = -0.005;
        let out = C.correct(&p, &table(CorrectionState::Converged));
        assert_eq!(out.azimuth.radians(), 1.0);
        assert_eq!(out.bias_sigma_rad, 2e-4);
        assert_eq!(out.applied, AppliedCorrection::AtSource { epoch: 4 });
        // Without a converged table entry, the source-corrected plot keeps its azimuth and the prior σ.
        let out = C.correct(&p, &CorrectionTable::new(RadarSet::new([1])));
        assert_eq!(out.azimuth.radians(), 1.0);
        assert_eq!(out.bias_sigma_rad, 0.005);
    }

    #[test]
    fn an_unconverged_radar_is_fused_uncorrected_with_a_wider_sigma() {
        for t in [
            table(CorrectionState::WarmingUp),
            table(CorrectionState::Unobservable),
            CorrectionTable::default(),
        ] {
            let out = C.correct(&plot(1.0), &t);
            assert_eq!(out.azimuth.radians(), 1.0);
            assert_eq!(out.bias_sigma_rad, 0.005);
            assert_eq!(out.applied, AppliedCorrection::None);
        }
        // Radar 2 has no entry at all.
        let mut p = plot(1.0);
        p.radar_id = 2;
        assert_eq!(
            C.correct(&p, &table(CorrectionState::Converged)).applied,
            AppliedCorrection::None
        );
    }

    fn full_table() -> (CorrectionTable, Correction) {
        let mut t = CorrectionTable::new(RadarSet::new([1]));
        let c = Correction {
            epoch: 3,
            radar_id: 1,
            azimuth_correction_rad: -0.002,
            azimuth_sigma_rad: 1e-4,
            range_bias_m: 40.0,
            range_bias_sigma_m: 5.0,
            range_gain_ppm: 20.0,
            range_gain_sigma_ppm: 2.0,
            time_bias_s: -0.15,
            time_bias_sigma_s: 0.003,
            valid: CorrectionParameters::ALL,
            estimated: CorrectionParameters::ALL,
            state: CorrectionState::Converged as u8,
            ..Default::default()
        };
        t.update(&c).unwrap();
        (t, c)
    }

    #[test]
    fn range_offset_gain_and_time_offset_are_applied() {
        let (t, _) = full_table();
        let out = C.correct(&plot(1.0), &t);
        assert!((out.slant_range_m - (1e5 - 40.0) / (1.0 + 20e-6)).abs() < 1e-9);
        assert_eq!(out.t_utc_ns, 1 + 150_000_000);
        assert!((out.azimuth.radians() - 0.998).abs() < 1e-12);
        let sigma = (25.0f64 + (out.slant_range_m * 2e-6).powi(2)).sqrt();
        assert!((out.range_bias_sigma_m - sigma).abs() < 1e-12);
        assert_eq!(out.applied, AppliedCorrection::Central { epoch: 3 });
    }

    #[test]
    fn m7a_and_m7b_fuse_the_same_range_azimuth_and_time() {
        let (t, c) = full_table();
        let p = plot(0.5);
        let central = C.correct(&p, &t);
        let at_source = C.correct(&boresight_wire::correction::corrected_at_source(&p, &c), &t);
        assert_eq!(
            central.slant_range_m.to_bits(),
            at_source.slant_range_m.to_bits()
        );
        assert_eq!(
            central.azimuth.radians().to_bits(),
            at_source.azimuth.radians().to_bits()
        );
        assert_eq!(central.t_utc_ns, at_source.t_utc_ns);
        assert_eq!(
            (central.bias_sigma_rad, central.range_bias_sigma_m),
            (at_source.bias_sigma_rad, at_source.range_bias_sigma_m)
        );
        assert_eq!(at_source.applied, AppliedCorrection::AtSource { epoch: 3 });
    }
}
