//! The `Hypothesiser` role: for one plot, the tracks it may belong to, each with the gate's
//! score (the associator's input). Stone Soup's `DistanceHypothesiser` is the model: predict
//! every candidate track to the plot's time, predict the measurement, gate, score.
//!
//! Variant: [`DistanceHypothesiser`] (candidates from the spatial index, the cheap motion
//! bound of [`crate::prefilter`] before the prediction, the union of the mode-matched gates).

mod distance;

pub use distance::DistanceHypothesiser;

use crate::associator::Hypothesis;
use crate::prefilter::GateBounds;
use crate::spatial_index::UniformGrid;
use crate::track::Track;
use crate::types::Measurement;
use std::collections::BTreeMap;

/// What a hypothesiser sees of the tracker: its tracks by id, the spatial index of their
/// positions (each with its gating bound), and the tracker's clock.
pub struct TrackView<'a> {
    pub(crate) tracks: &'a BTreeMap<u64, Track>,
    pub(crate) index: &'a UniformGrid<GateBounds>,
    /// Newest measurement time processed, UTC ns.
    pub clock_utc_ns: i64,
    /// A plot without a flight level placed again at a track's height (its altitude, or the
    /// height its radars' ranges agree on), for that track's gate; `None` when the track has
    /// no height or the plot has a flight level (`Tracker::placed_for_track`).
    pub(crate) place_for_track: &'a dyn Fn(&Measurement, &Track) -> Option<Measurement>,
}

/// How many candidate tracks a call predicted and gated exactly, and how many the cheap
/// bound excluded without predicting.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CandidateCounts {
    pub predicted: u64,
    pub excluded: u64,
}

/// The role: one plot (measurement z at time t, covariance R) and the tracks → a
/// [`Hypothesis`] (plot index, track id, score) for every track that may hold the plot, in
/// increasing track id order. For a track of motion models j with probabilities μⱼ:
///
/// xⱼ(t), Pⱼ(t) = the track predicted to t ([`crate::predictor`]; an older plot is predicted
/// from the posterior before it),
///
/// νⱼ = z − H xⱼ(t),  Sⱼ = H Pⱼ(t) Hᵀ + R  ([`crate::updater`]),
///
/// admitted when some model j has |νⱼ| ≤ G (`max_gate_radius_m`) and its gate admits (νⱼ, Sⱼ)
/// ([`crate::gate`]: the union of the mode-matched gates), scored
/// [`GateScore::of_mixture`](crate::gate::GateScore::of_mixture) over (μⱼ, νⱼ, Sⱼ). A track is
/// left out without predicting it only when it cannot be admitted (the spatial index's radius
/// and the prefilter's bound are exact for in-sequence plots; see [`crate::tracker`]).
pub trait Hypothesiser {
    fn hypothesise(
        &mut self,
        plot: usize,
        m: &Measurement,
        tracks: &TrackView<'_>,
        out: &mut Vec<Hypothesis>,
    ) -> CandidateCounts;
}
