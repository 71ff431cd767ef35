//! Candidates from the spatial index, excluded early by the motion bound, predicted, gated.

use super::{CandidateCounts, Hypothesiser, TrackView};
use crate::associator::Hypothesis;
use crate::config::TrackerConfig;
use crate::gate::{Gate, GateScore};
use crate::predictor::ImmPredictor;
use crate::prefilter::{GateBounds, MotionLimits};
use crate::types::{Measurement, MODES};
use crate::updater::{ImmKalmanUpdater, MeasurementPrediction, Updater};
use boresight_geo::PlaneXy;

/// The tracker's hypothesiser. Candidates of a plot at t: with the spatial index, the tracks
/// indexed within G + D + v_max (t_clock − t)⁺ of z (G = `max_gate_radius_m`, D =
/// `reindex_distance_m`, v_max = `max_speed_mps`); without it (`use_spatial_index = false`,
/// the brute-force reference), every track. With `use_prefilter`, a candidate whose
/// [`GateBounds`] say no gate can hold the plot is excluded before its prediction. Each
/// remaining candidate is predicted, gated and scored as the role's contract says.
pub struct DistanceHypothesiser {
    predictor: ImmPredictor,
    updater: ImmKalmanUpdater,
    gate: Box<dyn Gate + Send + Sync>,
    max_gate_radius_m: f64,
    use_spatial_index: bool,
    use_prefilter: bool,
    reindex_distance_m: f64,
    max_speed_mps: f64,
    limits: MotionLimits,
    /// Scratch: the candidates of the plot in hand.
    candidates: Vec<u64>,
}

impl DistanceHypothesiser {
    /// The hypothesiser of `config`, predicting with the tracker's `predictor`.
    pub(crate) fn new(config: &TrackerConfig, predictor: ImmPredictor) -> Self {
        Self {
            predictor,
            updater: ImmKalmanUpdater,
            gate: config.gate_role(),
            max_gate_radius_m: config.max_gate_radius_m,
            use_spatial_index: config.use_spatial_index,
            use_prefilter: config.use_prefilter,
            reindex_distance_m: config.reindex_distance_m,
            max_speed_mps: config.max_speed_mps,
            limits: MotionLimits {
                max_turn_rate_rad_s: config.turn_rate_rad_s.abs(),
                max_accel_psd_m2_per_s3: config
                    .quiet_accel_psd_m2_per_s3
                    .max(config.turn_accel_psd_m2_per_s3),
            },
            candidates: Vec::new(),
        }
    }
}

impl Hypothesiser for DistanceHypothesiser {
    fn hypothesise(
        &mut self,
        plot: usize,
        m: &Measurement,
        tracks: &TrackView<'_>,
        out: &mut Vec<Hypothesis>,
    ) -> CandidateCounts {
        let g = self.max_gate_radius_m;
        let mut candidates = std::mem::take(&mut self.candidates);
        let r_trace_m2 = m.r[(0, 0)] + m.r[(1, 1)];
        let gate = &self.gate;
        let gate_radius_m = |s: f64| g.min(gate.max_distance_m(s));
        let limits = self.limits;
        let prefilter = self.use_prefilter;
        let mut counts = CandidateCounts::default();
        // A plot without a flight level is gated at each track's height, not where it was
        // placed: the cheap bound, computed for the placement, is not a bound for it.
        let heightless = m.origin.altitude_m.is_none();
        let mut may_admit = |b: &GateBounds| {
            let may = !prefilter
                || heightless
                || b.may_admit(&m.z, m.t_utc_ns, r_trace_m2, &limits, gate_radius_m);
            counts.excluded += u64::from(!may);
            may
        };
        if self.use_spatial_index {
            let lag_s = (tracks.clock_utc_ns.saturating_sub(m.t_utc_ns)).max(0) as f64 * 1e-9;
            let radius = g + self.reindex_distance_m + self.max_speed_mps * lag_s;
            let centre = PlaneXy {
                x_m: m.z[0],
                y_m: m.z[1],
            };
            tracks
                .index
                .query_where(centre, radius, may_admit, &mut candidates);
        } else {
            candidates.clear();
            candidates.extend(
                tracks
                    .tracks
                    .iter()
                    .filter(|(_, t)| may_admit(&t.bound))
                    .map(|(id, _)| *id),
            );
        }
        for &id in &candidates {
            let Some(track) = tracks.tracks.get(&id) else {
                continue;
            };
            counts.predicted += 1;
            let predicted = track.state_at(m.t_utc_ns, &self.predictor);
            let at_height = if heightless {
                (tracks.place_for_track)(m, track)
            } else {
                None
            };
            let m = at_height.as_ref().unwrap_or(m);
            let Some(mps) = self.updater.predict_measurement(&predicted, m) else {
                continue;
            };
            // Union of the mode-matched gates, each cut at G.
            let admitted = mps
                .iter()
                .any(|mp| mp.innovation.norm() <= g && self.gate.gate(mp).is_some());
            if !admitted {
                continue;
            }
            let parts: [(f64, MeasurementPrediction); MODES] =
                std::array::from_fn(|j| (predicted.probabilities[j], mps[j]));
            if let Some(score) = GateScore::of_mixture(&parts) {
                out.push(Hypothesis {
                    plot,
                    track: id,
                    score,
                });
            }
        }
        self.candidates = candidates;
        counts
    }
}
