//! The tracker: plots of all radars in, system-track updates out (method rule M8's last step,
//! "target integration of corrected plots with a gate").
//!
//! The plots come checked: the process's intake ran each through the wire contract's
//! [`PlotCheck`](boresight_wire::PlotCheck) (validation, each radar's order, the time-jump
//! guard), and in-process callers do the same; the tracker does not check them again.
//!
//! Per batch (the plots of one radar's antenna sector, or a single plot):
//!
//! 1. every plot is counted, corrected (M7a/M7b, [`crate::corrector`]) and placed in the
//!    system plane ([`crate::measurement`]); a plot that fits no geometry is counted per
//!    [`Rejection`] reason;
//! 2. the tracker's clock moves to the batch's newest plot: tracks due for deletion are
//!    deleted ([`crate::deleter`], M of N failure), and spatial-index positions are refreshed;
//! 3. each plot's hypotheses come from the hypothesiser ([`crate::hypothesiser`]): candidate
//!    tracks from the spatial index, each predicted to the plot's time ([`crate::predictor`],
//!    an interacting multiple model filter: straight flight and left/right coordinated turns)
//!    and gated ([`crate::gate`]) with the union of its models' gates, each cut at
//!    `max_gate_radius_m`;
//! 4. the batch is associated ([`crate::associator`]), the tracks updated in plot-time order
//!    ([`crate::updater`]), and the plots left over start tentative tracks
//!    ([`crate::initiator`]).
//!
//! A [`Target`] is returned for every track update: initiation (tentative), each fused plot,
//! and deletion (status `Deleted`, the state predicted to the time the track fell due, which
//! is also its `time_utc_ns`).
//!
//! Out-of-sequence plots (older than a track's last update, as happens in live mode when
//! radars' plots interleave) are never dropped: within `oosm_window_s` the track is re-run
//! from the state before the plot with the plot in its place (identical to in-order
//! processing); older ones get a one-step retrodicted update. Both are counted.
//!
//! Spatial index: a track is indexed at its combined position at a reference time t_i and
//! re-indexed once it may have moved `reindex_distance_m` (D) since (at the speed of its
//! fastest model, which bounds the combined prediction's motion), so for any plot at t ≥ t_i
//! its predicted position is within D of the indexed one. A plot at t is looked up with radius
//! G + D + v_max (t_clock − t)⁺, G = `max_gate_radius_m` (the cut applied to every gate, index
//! or not), v_max = `max_speed_mps` for plots older than the clock. In-sequence lookups are
//! therefore exactly those of a brute-force pass (a test checks the whole output is
//! identical); out-of-sequence ones are exact for tracks slower than v_max less the filter's
//! corrections since the plot's time, which the generous default bound covers.

use crate::associator::Associator;
use crate::clutter::{CellClutterEstimator, ClutterModel, FixedClutter};
use crate::config::{ClutterConfig, ConfigError, InitiationConfig, TrackerConfig};
use crate::corrector::{AppliedCorrection, CorrectionTable, Corrector};
use crate::deleter::{Deleter, MissedScansDeleter, ScoreDeleter, TrackActivity};
use crate::hypothesiser::{DistanceHypothesiser, Hypothesiser, TrackView};
use crate::identity::CodeAid;
use crate::initiator::{Initiator, MofN, SinglePointInitiator, SprtConfirmer};
use crate::measurement::{MeasurementModel, SiteModel, StereographicMeasurementModel};
use crate::predictor::{ImmPredictor, MotionModel, Predictor};
use crate::prefilter::GateBounds;
use crate::score::ScoreThresholds;
use crate::spatial_index::UniformGrid;
use crate::track::{Filters, Sequencing, Track};
use crate::types::{Measurement, PlotOrigin, PlotPolar, PlotReport};
use crate::updater::ImmKalmanUpdater;
use boresight_geo::{Geodetic, PlaneXy, Stereographic};
use boresight_wire::{
    Plot, PlotFlags, PlotRejection, RadarSet, RadarSite, SystemOrigin, Target, TargetStatus,
    MAX_RADARS,
};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

/// Why a plot was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// A plot of a radar the tracker was not made for ([`PlotRejection::UnknownRadar`]; the
    /// process's `PlotCheck` rejects every other invalid plot before the tracker).
    Invalid(PlotRejection),
    /// Valid on its own, but its range and altitude fit no geometry (or the corrected range is not positive).
    Unmeasurable,
}

impl Rejection {
    pub const COUNT: usize = PlotRejection::ALL.len() + 1;

    /// Every reason, in the order of [`TrackerStats::plots_rejected`].
    pub fn all() -> [Rejection; Self::COUNT] {
        let mut out = [Rejection::Unmeasurable; Self::COUNT];
        for (i, r) in PlotRejection::ALL.iter().enumerate() {
            out[i] = Rejection::Invalid(*r);
        }
        out
    }

    pub fn index(self) -> usize {
        match self {
            Rejection::Invalid(r) => r.index(),
            Rejection::Unmeasurable => PlotRejection::ALL.len(),
        }
    }

    /// Short stable name for reports (snake_case).
    pub fn name(self) -> &'static str {
        match self {
            Rejection::Invalid(r) => r.name(),
            Rejection::Unmeasurable => "unmeasurable",
        }
    }
}

/// Counters of a tracker. `plots_received = rejected + associated + initiated` always holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TrackerStats {
    pub plots_received: u64,
    /// Per [`Rejection::index`].
    pub plots_rejected: [u64; Rejection::COUNT],
    /// Plots fused into an existing track (out-of-sequence ones included).
    pub plots_associated: u64,
    /// Plots that started a track.
    pub plots_initiated: u64,
    /// Associated plots older than their track's last update (re-run or retrodicted).
    pub plots_out_of_sequence: u64,
    /// Of those, fused by a retrodicted update (older than the re-run window).
    pub plots_retrodicted: u64,
    /// Candidate tracks of the spatial index that were predicted and gated exactly, and those
    /// the cheap bound ([`crate::prefilter`]) excluded without predicting.
    pub candidates_predicted: u64,
    pub candidates_excluded: u64,
    /// Accepted plots by correction: corrected here (M7a), at source (M7b), or fused uncorrected.
    pub plots_corrected_central: u64,
    pub plots_corrected_at_source: u64,
    pub plots_uncorrected: u64,
    pub tracks_initiated: u64,
    pub tracks_confirmed: u64,
    /// All deletions, tentative ones included.
    pub tracks_deleted: u64,
    /// Tentative tracks deleted without ever being confirmed.
    pub tentative_tracks_dropped: u64,
    /// Confirmed tracks deleted by their score ([`crate::deleter::ScoreDeleter`]) rather than
    /// by the missed-scans backstop.
    pub confirmed_deleted_by_score: u64,
    /// Plot–track pairs inside the position gate that a disagreeing code forbade, and pairs
    /// a code agreed on ([`crate::identity`]).
    pub pairs_forbidden_by_codes: u64,
    /// Plots without a flight level fused at their track's altitude ([`crate::measurement`]).
    pub plots_placed_at_track_height: u64,
    /// Of those, plots of a track without a flight level placed at the height its radars'
    /// slant ranges agree on ([`crate::height`]).
    pub plots_placed_at_height_from_ranges: u64,
    /// Plots whose flight level was converted to geometric height with the calibrator's
    /// atmosphere estimate ([`crate::measurement`]); the other flight levels are placed as
    /// heights.
    pub plots_height_converted: u64,
    /// Tentative tracks dropped at confirmation as a second track of an aircraft a confirmed
    /// track shows, and those that took over a confirmed track of their Mode S address.
    pub duplicate_tracks_dropped: u64,
    pub tracks_handed_over: u64,
}

impl TrackerStats {
    pub fn rejected(&self, reason: Rejection) -> u64 {
        self.plots_rejected[reason.index()]
    }
    pub fn rejected_total(&self) -> u64 {
        self.plots_rejected.iter().sum()
    }
    /// (reason name, count) for every reason.
    pub fn rejections(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        Rejection::all()
            .into_iter()
            .map(|r| (r.name(), self.rejected(r)))
    }
}

/// A queue entry: (due time, track id). A track has at most one live entry per queue, the
/// one whose due time it holds (`Track::queued_*`); others are stale and skipped. An update
/// pushes only when it brings the due time forward, and an entry that falls due for a track
/// whose due time moved later is pushed again at the new time: a few heap operations per
/// track and scan instead of two per plot, on heaps as large as the track count (on a cold
/// cache, every heap level is a miss).
type Due = Reverse<(i64, u64)>;

/// What a confirming tentative track is to the confirmed ones ([`Tracker::duplicate_of`]).
enum Duplicate {
    None,
    /// Sits in a confirmed track's gate: a second track of its aircraft.
    Of,
    /// Carries this confirmed track's Mode S address away from it: its successor.
    TakesOver(u64),
}

/// The fusion engine. See the module documentation for the flow.
pub struct Tracker {
    config: TrackerConfig,
    radars: RadarSet,
    /// By radar index.
    sites: Vec<SiteModel>,
    model: StereographicMeasurementModel,
    corrector: Box<dyn Corrector + Send + Sync>,
    predictor: ImmPredictor,
    updater: ImmKalmanUpdater,
    hypothesiser: DistanceHypothesiser,
    associator: Box<dyn Associator + Send + Sync>,
    initiator: SinglePointInitiator,
    deleter: MissedScansDeleter,
    mofn: MofN,
    sprt: SprtConfirmer,
    score_deleter: ScoreDeleter,
    clutter: Box<dyn ClutterModel + Send + Sync>,
    /// `None` with `use_codes = false`.
    codes: Option<CodeAid>,
    tracks: BTreeMap<u64, Track>,
    /// Tracks by position, each with its gating bound ([`crate::prefilter`]).
    index: UniformGrid<GateBounds>,
    reindex_queue: BinaryHeap<Due>,
    delete_queue: BinaryHeap<Due>,
    next_track_id: u64,
    /// Newest measurement time processed, UTC ns.
    clock_utc_ns: i64,
    /// Per radar index, its newest plot's time (a radar's misses are known up to there).
    radar_clock_utc_ns: Vec<i64>,
    stats: TrackerStats,
}

fn check_site(s: &RadarSite) -> Result<(), ConfigError> {
    let bad = |what| Err(ConfigError::BadSite { id: s.id, what });
    if !(s.lat_deg.is_finite()
        && s.lat_deg.abs() <= 90.0
        && s.lon_deg.is_finite()
        && s.alt_m.is_finite())
    {
        return bad("position is not a finite latitude/longitude/altitude");
    }
    if !(s.sigma_range_m.is_finite() && s.sigma_range_m > 0.0) {
        return bad("sigma_range_m must be positive");
    }
    if !(s.sigma_azimuth_rad.is_finite() && s.sigma_azimuth_rad > 0.0) {
        return bad("sigma_azimuth_rad must be positive");
    }
    if !(s.scan_period_s.is_finite() && s.scan_period_s > 0.0 && s.scan_period_s < 3600.0) {
        return bad("scan_period_s must be in (0, 3600)");
    }
    Ok(())
}

impl Tracker {
    /// A tracker for these radars (any order; radar indices follow the sorted ids), with the
    /// system plane tangent at `origin`. Fails on an invalid configuration, no or too many
    /// sites, a duplicate or zero radar id, a site with non-finite or non-positive figures, or
    /// a non-finite origin.
    pub fn new(
        sites: Vec<RadarSite>,
        origin: SystemOrigin,
        config: TrackerConfig,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        if sites.is_empty() {
            return Err(ConfigError::NoSites);
        }
        if sites.len() > MAX_RADARS {
            return Err(ConfigError::TooManySites(sites.len()));
        }
        if !(origin.lat_deg.is_finite()
            && origin.lat_deg.abs() < 90.0
            && origin.lon_deg.is_finite()
            && origin.alt_m.is_finite())
        {
            return Err(ConfigError::BadOrigin);
        }
        let mut sites = sites;
        sites.sort_by_key(|s| s.id);
        for (i, s) in sites.iter().enumerate() {
            if s.id == 0 || (i > 0 && sites[i - 1].id == s.id) {
                return Err(ConfigError::BadRadarId(s.id));
            }
            check_site(s)?;
        }
        let radars = RadarSet::new(sites.iter().map(|s| s.id));
        let plane = Stereographic::new(Geodetic::from_degrees(
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
        ));
        let site_models: Vec<SiteModel> = sites
            .iter()
            .enumerate()
            .map(|(i, s)| SiteModel::new(s, i, &plane))
            .collect();
        let sc = &config.score;
        let thresholds = ScoreThresholds::new(
            sc.detection_probability,
            sc.false_confirm_probability,
            sc.false_delete_probability,
            sc.confirmed_delete_drop,
            config.delete_after_missed_scans,
        );
        let clutter: Box<dyn ClutterModel + Send + Sync> = match config.clutter {
            ClutterConfig::Fixed { density_per_m2 } => Box::new(FixedClutter { density_per_m2 }),
            ClutterConfig::Estimated {
                cell_m,
                time_constant_s,
                prior_density_per_m2,
                prior_weight_s,
            } => Box::new(CellClutterEstimator::new(
                &site_models,
                cell_m,
                time_constant_s,
                prior_density_per_m2,
                prior_weight_s,
            )),
        };
        let turn = |w: f64| MotionModel::CoordinatedTurn {
            turn_rate_rad_s: w,
            accel_psd_m2_per_s3: config.turn_accel_psd_m2_per_s3,
        };
        let predictor = ImmPredictor {
            models: [
                MotionModel::ConstantVelocity {
                    accel_psd_m2_per_s3: config.quiet_accel_psd_m2_per_s3,
                },
                turn(config.turn_rate_rad_s),
                turn(-config.turn_rate_rad_s),
            ],
            quiet_mean_s: config.quiet_mean_duration_s,
            turn_mean_s: config.turn_mean_duration_s,
        };
        Ok(Self {
            model: config.measurement_model(plane),
            corrector: config.corrector(),
            predictor,
            updater: ImmKalmanUpdater,
            hypothesiser: DistanceHypothesiser::new(&config, predictor),
            associator: config.associator(),
            initiator: SinglePointInitiator {
                initial_velocity_sigma_mps: config.initial_velocity_sigma_mps,
                probabilities: predictor.stationary(),
            },
            deleter: MissedScansDeleter {
                missed_scans: config.delete_after_missed_scans,
            },
            mofn: MofN {
                m: config.confirm_m,
                n: config.confirm_n,
            },
            sprt: SprtConfirmer {
                thresholds,
                max_tentative_scans: config.score.max_tentative_scans,
            },
            score_deleter: ScoreDeleter { thresholds },
            clutter,
            codes: config.use_codes.then_some(CodeAid {
                mode_s_match_llr: config.score.mode_s_match_llr,
                mode_3a_match_llr: config.score.mode_3a_match_llr,
                mode_3a_change_llr: config.score.mode_3a_change_llr,
            }),
            tracks: BTreeMap::new(),
            index: UniformGrid::with_payload(config.grid_cell_m),
            reindex_queue: BinaryHeap::new(),
            delete_queue: BinaryHeap::new(),
            next_track_id: 1,
            clock_utc_ns: i64::MIN,
            radar_clock_utc_ns: vec![i64::MIN; sites.len()],
            stats: TrackerStats::default(),
            sites: site_models,
            radars,
            config,
        })
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }
    pub fn radars(&self) -> &RadarSet {
        &self.radars
    }
    pub fn stats(&self) -> &TrackerStats {
        &self.stats
    }
    /// The system plane (for placing truth or displays in the same coordinates).
    pub fn plane(&self) -> &Stereographic {
        &self.model.plane
    }
    /// Newest measurement time processed (`None` before the first plot).
    pub fn clock_utc_ns(&self) -> Option<i64> {
        (self.clock_utc_ns != i64::MIN).then_some(self.clock_utc_ns)
    }
    pub fn track_count(&self) -> usize {
        self.tracks.len()
    }

    /// The current state of every track (not predicted), in track-id order.
    pub fn snapshot(&self) -> Vec<Target> {
        self.tracks
            .values()
            .map(|t| self.target_of(t, None))
            .collect()
    }

    /// Processes one batch: the plots of one radar's sector, or a single plot (live mode).
    /// Returns a [`Target`] for every track update it caused (see the module documentation),
    /// deletions of tracks that fell due by the batch's newest plot first. `corrections` is
    /// the latest table received (M7a); plots corrected at source (M7b) are not corrected
    /// again. The plots must have passed a [`PlotCheck`](boresight_wire::PlotCheck) of the
    /// tracker's radars (valid, each radar's in its own order; the tracker does not check
    /// again); radars may interleave in any order.
    pub fn process_batch(&mut self, plots: &[Plot], corrections: &CorrectionTable) -> Vec<Target> {
        let mut out = Vec::new();
        let mut batch: Vec<Measurement> = Vec::with_capacity(plots.len());
        for plot in plots {
            self.stats.plots_received += 1;
            match self.measure(plot, corrections) {
                Ok(m) => batch.push(m),
                Err(r) => self.stats.plots_rejected[r.index()] += 1,
            }
        }
        let Some(newest) = batch.iter().map(|m| m.t_utc_ns).max() else {
            return out;
        };
        for m in &batch {
            if let Some(c) = self.radar_clock_utc_ns.get_mut(m.origin.radar_index) {
                *c = (*c).max(m.t_utc_ns);
            }
        }
        self.advance(newest, &mut out);

        let mut hypotheses = Vec::new();
        let (model, sites, config) = (&self.model, &self.sites, &self.config);
        let place_for_track =
            |m: &Measurement, t: &Track| placed_for_track(model, sites, config, m, t);
        for (i, m) in batch.iter().enumerate() {
            let view = TrackView {
                tracks: &self.tracks,
                index: &self.index,
                clock_utc_ns: self.clock_utc_ns,
                place_for_track: &place_for_track,
            };
            let counts = self.hypothesiser.hypothesise(i, m, &view, &mut hypotheses);
            self.stats.candidates_predicted += counts.predicted;
            self.stats.candidates_excluded += counts.excluded;
        }
        if let Some(codes) = &self.codes {
            let tracks = &self.tracks;
            self.stats.pairs_forbidden_by_codes += codes.apply(
                &mut hypotheses,
                |i| batch.get(i).map(|m| &m.origin),
                |id| tracks.get(&id).map(|t| t.identity()),
            );
        }
        let assignments = self.associator.associate(&hypotheses);
        // (time, plot, track, the pair's −2 ln L): the score's evidence.
        let mut updates: Vec<(i64, usize, u64, f64)> = assignments
            .iter()
            .map(|a| {
                let nll = hypotheses
                    .iter()
                    .find(|h| h.plot == a.plot && h.track == a.track)
                    .map_or(f64::INFINITY, |h| h.score.neg_log_likelihood);
                (batch[a.plot].t_utc_ns, a.plot, a.track, nll)
            })
            .collect();
        updates.sort_unstable_by_key(|u| (u.0, u.1, u.2));
        let mut taken = vec![false; batch.len()];
        let mut claimed = vec![false; batch.len()];
        for (_, i, track_id, nll) in updates {
            claimed[i] = self.tracks.get(&track_id).is_some_and(|t| t.confirmed);
            taken[i] = self.update_track(track_id, batch[i], nll, &mut out);
        }
        // The false-plot density learns from the plots no confirmed track took.
        for (m, _) in batch.iter().zip(&claimed).filter(|(_, c)| !**c) {
            self.clutter
                .observe_unclaimed(m.origin.radar_index, &m.z, m.t_utc_ns);
        }
        for (m, _) in batch.iter().zip(&taken).filter(|(_, t)| !**t) {
            self.start_track(*m, &mut out);
        }
        out
    }

    /// Moves the clock to `t_utc_ns` without plots (a watermark, or the end of the stream):
    /// deletes the tracks due by then. Returns their `Deleted` updates.
    pub fn advance_to(&mut self, t_utc_ns: i64) -> Vec<Target> {
        let mut out = Vec::new();
        self.advance(t_utc_ns, &mut out);
        out
    }

    fn measure(
        &mut self,
        plot: &Plot,
        corrections: &CorrectionTable,
    ) -> Result<Measurement, Rejection> {
        let index = self
            .radars
            .index_of(plot.radar_id)
            .ok_or(Rejection::Invalid(PlotRejection::UnknownRadar))?;
        let site = &self.sites[index];
        let corrected = self.corrector.correct(plot, corrections);
        let altitude_m = plot.altitude_m();
        let placed = self
            .model
            .measure(site, &corrected, altitude_m)
            .map_err(|_| Rejection::Unmeasurable)?;
        match corrected.applied {
            AppliedCorrection::Central { .. } => self.stats.plots_corrected_central += 1,
            AppliedCorrection::AtSource { .. } => self.stats.plots_corrected_at_source += 1,
            AppliedCorrection::None => self.stats.plots_uncorrected += 1,
        }
        if altitude_m.is_some() && corrected.atmosphere.is_some() {
            self.stats.plots_height_converted += 1;
        }
        Ok(Measurement {
            z: placed.z,
            r: placed.r,
            // The corrector's time: the stamp less the radar's time-stamp offset (M7a/M7b).
            t_utc_ns: corrected.t_utc_ns,
            origin: PlotOrigin {
                radar_id: plot.radar_id,
                radar_index: index,
                sequence: plot.sequence,
                published_mono_ns: plot.published_mono_ns,
                truth_id: plot.truth_id,
                mode_s_address: plot
                    .has(PlotFlags::MODE_S_VALID)
                    .then_some(plot.mode_s_address),
                mode_3a: plot.has(PlotFlags::MODE_3A_VALID).then_some(plot.mode_3a),
                altitude_m,
                // The height it was placed at, exactly (no atmosphere: the pressure altitude).
                height_m: altitude_m
                    .map(|h| self.model.flight_level_height_m(site, &corrected, h).0),
                polar: PlotPolar {
                    slant_range_m: corrected.slant_range_m,
                    azimuth_rad: corrected.azimuth.radians(),
                    bias_sigma_rad: corrected.bias_sigma_rad,
                    range_bias_sigma_m: corrected.range_bias_sigma_m,
                },
                report: PlotReport::of(plot),
            },
        })
    }

    /// [`placed_for_track`] with the tracker's model.
    fn at_track_height(
        &self,
        m: Measurement,
        track_height: Option<(f64, f64)>,
    ) -> Option<Measurement> {
        place_at_height(&self.model, &self.sites, m, track_height)
    }

    fn scan_ns(&self, radar_index: usize) -> i64 {
        self.sites.get(radar_index).map_or(0, |s| s.scan_period_ns)
    }

    /// Fuses plot `m` into track `id`; `nll` is the pair's −2 ln L from the hypothesiser (codes'
    /// evidence included), the track score's evidence.
    fn update_track(&mut self, id: u64, m: Measurement, nll: f64, out: &mut Vec<Target>) -> bool {
        let window_ns = (self.config.oosm_window_s * 1e9) as i64;
        let Some(track) = self.tracks.get(&id) else {
            return false;
        };
        if track.known_height_m().is_none()
            && m.origin.altitude_m.is_none()
            && track.confirmed
            && self.config.height_from_ranges
        {
            let s = track.state_at(m.t_utc_ns, &self.predictor).combined();
            let velocity_cov = s.p.fixed_view::<2, 2>(2, 2).into_owned();
            if let Some(track) = self.tracks.get_mut(&id) {
                track.height_from_ranges.learn(
                    &self.model,
                    &self.sites,
                    &m,
                    s.velocity(),
                    velocity_cov,
                    self.model.assumed_altitude_m,
                );
            }
        }
        let Some(track) = self.tracks.get(&id) else {
            return false;
        };
        let height = track_height(&self.model, &self.config, track, m.t_utc_ns);
        let from_ranges = height.is_some() && track.known_height_m().is_none();
        let m = match self.at_track_height(m, height) {
            Some(placed) => {
                self.stats.plots_placed_at_track_height += 1;
                if from_ranges {
                    self.stats.plots_placed_at_height_from_ranges += 1;
                }
                placed
            }
            None => m,
        };
        let plot_llr = self.sprt.thresholds.plot_llr(
            nll,
            self.clutter
                .density_per_m2(m.origin.radar_index, &m.z, m.t_utc_ns),
        );
        let scan_ns = self.scan_ns(m.origin.radar_index);
        let Some(track) = self.tracks.get_mut(&id) else {
            return false;
        };
        let filters = Filters {
            predictor: &self.predictor,
            updater: &self.updater,
            initiator: &self.initiator,
            mofn: self.mofn,
            window_ns,
        };
        let Some(seq) = track.apply(m, &filters) else {
            return false;
        };
        self.stats.plots_associated += 1;
        match seq {
            Sequencing::InSequence => {}
            Sequencing::OosmRerun => self.stats.plots_out_of_sequence += 1,
            Sequencing::OosmRetrodicted => {
                self.stats.plots_out_of_sequence += 1;
                self.stats.plots_retrodicted += 1;
            }
        }
        if track.confirmed {
            // A tentative track keeps every radar's misses: they are what keeps a track of
            // false plots from two radars from confirming.
            let sites = &self.sites;
            track.score.retire_lost_radars(
                m.t_utc_ns,
                |i| sites.get(i).map_or(0, |s| s.scan_period_ns),
                &self.sprt.thresholds,
            );
        }
        track.score.record_plot(
            m.origin.radar_index,
            m.t_utc_ns,
            scan_ns,
            plot_llr,
            &self.sprt.thresholds,
        );
        let confirms = match self.config.initiation {
            InitiationConfig::MofN => track.confirmation.is_confirmed(self.mofn),
            InitiationConfig::SequentialScore => self.sprt.is_confirmed(&track.score),
        };
        if !track.confirmed && confirms {
            match self.duplicate_of(id) {
                Duplicate::None => {
                    if let Some(track) = self.tracks.get_mut(&id) {
                        track.confirmed = true;
                    }
                    self.stats.tracks_confirmed += 1;
                }
                Duplicate::Of => {
                    // A second track of an aircraft already shown: it goes, the plot stays
                    // fused in it (the confirmed track's own plots are untouched).
                    if let Some(track) = self.tracks.remove(&id) {
                        self.index.remove_point(id);
                        self.stats.tracks_deleted += 1;
                        self.stats.tentative_tracks_dropped += 1;
                        self.stats.duplicate_tracks_dropped += 1;
                        out.push(self.target_of(&track, Some(track.state.t_utc_ns())));
                    }
                    return true;
                }
                Duplicate::TakesOver(old) => {
                    self.hand_over(id, old, out);
                    return true;
                }
            }
        }
        let track = &self.tracks[&id];
        out.push(self.target_of(track, None));
        self.schedule(id);
        true
    }

    /// What tentative track `id`, about to be confirmed, is to the confirmed tracks: a second
    /// track of an aircraft one of them already shows (its position within the confirmed
    /// track's prediction's gate, d² ≤ `duplicate_gate_d2` on the two position covariances
    /// summed, and no disagreeing Mode S address), the successor of one that lost its aircraft
    /// (the same Mode S address, outside that gate), or neither.
    fn duplicate_of(&self, id: u64) -> Duplicate {
        let Some(t) = self.tracks.get(&id) else {
            return Duplicate::None;
        };
        let ts = t.state.combined();
        let address = t.identity().mode_s_address;
        let mut same_address = None;
        let mut in_gate = false;
        for c in self.tracks.values().filter(|c| c.confirmed && c.id != id) {
            let ca = c.identity().mode_s_address;
            if let (Some(a), Some(b)) = (address, ca) {
                if a != b {
                    continue;
                }
            }
            let cs = self.predictor.predict(&c.state, ts.t_utc_ns).combined();
            let d = ts.position() - cs.position();
            if d.x.abs().max(d.y.abs()) > self.config.max_gate_radius_m {
                if address.is_some() && address == ca {
                    same_address = Some(c.id);
                }
                continue;
            }
            let s = ts.p.fixed_view::<2, 2>(0, 0) + cs.p.fixed_view::<2, 2>(0, 0);
            let Some(inv) = s.try_inverse() else {
                continue;
            };
            let d2 = (d.transpose() * inv * d)[(0, 0)];
            if d2 <= self.config.duplicate_gate_d2 {
                in_gate = true;
            } else if address.is_some() && address == ca {
                same_address = Some(c.id);
            }
        }
        match (in_gate, same_address) {
            (true, _) => Duplicate::Of,
            (false, Some(c)) => Duplicate::TakesOver(c),
            (false, None) => Duplicate::None,
        }
    }

    /// Track `new` (tentative, confirming) replaces confirmed track `old` of the same Mode S
    /// address, which lost its aircraft: `old` keeps its id and takes `new`'s filter, plots and
    /// score (one track per aircraft for the picture's users); `new`'s id is deleted.
    fn hand_over(&mut self, new: u64, old: u64, out: &mut Vec<Target>) {
        let Some(mut successor) = self.tracks.remove(&new) else {
            return;
        };
        self.index.remove_point(new);
        self.stats.tracks_deleted += 1;
        self.stats.tentative_tracks_dropped += 1;
        self.stats.tracks_handed_over += 1;
        out.push(self.target_of(&successor, Some(successor.state.t_utc_ns())));
        let Some(previous) = self.tracks.get(&old) else {
            return;
        };
        successor.id = old;
        successor.confirmed = true;
        successor.plot_count = successor.plot_count.saturating_add(previous.plot_count);
        // The queues' entries of `old` are stale now; `schedule` pushes fresh ones.
        successor.queued_delete_utc_ns = i64::MAX;
        successor.queued_reindex_utc_ns = i64::MAX;
        self.tracks.insert(old, successor);
        let track = &self.tracks[&old];
        out.push(self.target_of(track, None));
        self.schedule(old);
    }

    fn start_track(&mut self, m: Measurement, out: &mut Vec<Target>) {
        let id = self.next_track_id;
        self.next_track_id += 1;
        let state = self.initiator.initiate(&m);
        let mut track = Track::new(id, m, state, self.scan_ns(m.origin.radar_index), self.mofn);
        if self.config.initiation == InitiationConfig::SequentialScore {
            // L₁ = 0 < T₂: a track of one plot is never confirmed by the score.
            track.confirmed = self.sprt.is_confirmed(&track.score);
        }
        self.stats.plots_initiated += 1;
        self.stats.tracks_initiated += 1;
        if track.confirmed {
            self.stats.tracks_confirmed += 1;
        }
        out.push(self.target_of(&track, None));
        self.tracks.insert(id, track);
        self.schedule(id);
    }

    /// Re-indexes a changed track and queues its re-index and deletion checks.
    fn schedule(&mut self, id: u64) {
        if let Some(track) = self.tracks.get_mut(&id) {
            track.bound = track.gate_bounds();
        }
        let Some(track) = self.tracks.get(&id) else {
            return;
        };
        let s = track.state.combined();
        self.index.insert_with(
            id,
            PlaneXy {
                x_m: s.x[0],
                y_m: s.x[1],
            },
            track.bound,
        );
        let reindex_due = self.reindex_due(s.t_utc_ns, track.state.max_speed_mps());
        let delete_due = self.deletion_due(track);
        let Some(track) = self.tracks.get_mut(&id) else {
            return;
        };
        track.reindex_due_utc_ns = reindex_due;
        if reindex_due < track.queued_reindex_utc_ns {
            track.queued_reindex_utc_ns = reindex_due;
            self.reindex_queue.push(Reverse((reindex_due, id)));
        }
        if delete_due < track.queued_delete_utc_ns {
            track.queued_delete_utc_ns = delete_due;
            self.delete_queue.push(Reverse((delete_due, id)));
        }
    }

    fn reindex_due(&self, t_utc_ns: i64, speed_mps: f64) -> i64 {
        let dt_s = self.config.reindex_distance_m / speed_mps.max(1.0);
        t_utc_ns.saturating_add((dt_s * 1e9).min(1e17) as i64)
    }

    fn deletion_due(&self, track: &Track) -> i64 {
        self.deletion_due_by(track).0
    }

    /// When the track is deleted, and whether by its score (the sequential score's rule
    /// falling due before the missed-scans backstop).
    fn deletion_due_by(&self, track: &Track) -> (i64, bool) {
        let activity = TrackActivity {
            last_update_utc_ns: track.state.t_utc_ns(),
            scan_period_ns: track.scan_period_ns(|i| self.scan_ns(i)),
        };
        let missed = self.deleter.deletion_due_utc_ns(&activity);
        match self.config.initiation {
            InitiationConfig::MofN => {
                if track.confirmed {
                    (missed, false)
                } else {
                    (
                        missed.min(track.confirmation.deadline_utc_ns(self.mofn)),
                        false,
                    )
                }
            }
            InitiationConfig::SequentialScore => {
                let mut due = missed;
                if !track.confirmed {
                    let c = &track.confirmation;
                    due = due.min(self.sprt.deadline_utc_ns(c.start_utc_ns(), c.slot_ns()));
                }
                let timing = |i: usize| {
                    let lag = self
                        .radar_clock_utc_ns
                        .get(i)
                        .filter(|&&t| t != i64::MIN)
                        .map_or(0, |&t| self.clock_utc_ns.saturating_sub(t).max(0));
                    (self.scan_ns(i), lag)
                };
                match self
                    .score_deleter
                    .deletion_due_utc_ns(&track.score, track.confirmed, timing)
                {
                    Some(by_score) if by_score < due => (by_score, true),
                    _ => (due, false),
                }
            }
        }
    }

    fn advance(&mut self, t_utc_ns: i64, out: &mut Vec<Target>) {
        if t_utc_ns <= self.clock_utc_ns {
            return;
        }
        self.clock_utc_ns = t_utc_ns;
        let now = t_utc_ns;
        while let Some(&Reverse((due, id))) = self.delete_queue.peek() {
            if due > now {
                break;
            }
            self.delete_queue.pop();
            let Some(track) = self.tracks.get(&id) else {
                continue;
            };
            if track.queued_delete_utc_ns != due {
                continue;
            }
            let actual = self.deletion_due(track);
            if actual > due {
                // Updated since: due later (in this loop's order if already by `now`).
                if let Some(track) = self.tracks.get_mut(&id) {
                    track.queued_delete_utc_ns = actual;
                }
                self.delete_queue.push(Reverse((actual, id)));
                continue;
            }
            let Some(track) = self.tracks.remove(&id) else {
                continue;
            };
            self.index.remove_point(id);
            self.stats.tracks_deleted += 1;
            if !track.confirmed {
                self.stats.tentative_tracks_dropped += 1;
            } else if self.deletion_due_by(&track).1 {
                self.stats.confirmed_deleted_by_score += 1;
            }
            // Deleted when it fell due (not at `now`, which may be a far watermark).
            out.push(self.target_of(&track, Some(due.max(track.state.t_utc_ns()))));
        }
        while let Some(&Reverse((due, id))) = self.reindex_queue.peek() {
            if due > now {
                break;
            }
            self.reindex_queue.pop();
            let Some(track) = self.tracks.get_mut(&id) else {
                continue;
            };
            if track.queued_reindex_utc_ns != due {
                continue;
            }
            if track.reindex_due_utc_ns > due {
                track.queued_reindex_utc_ns = track.reindex_due_utc_ns;
                self.reindex_queue
                    .push(Reverse((track.reindex_due_utc_ns, id)));
                continue;
            }
            let track = &*track;
            let predicted = self.predictor.predict(&track.state, now);
            let s = predicted.combined();
            self.index.insert_with(
                id,
                PlaneXy {
                    x_m: s.x[0],
                    y_m: s.x[1],
                },
                track.bound,
            );
            let next = self.reindex_due(now, predicted.max_speed_mps());
            if let Some(track) = self.tracks.get_mut(&id) {
                track.reindex_due_utc_ns = next;
                track.queued_reindex_utc_ns = next;
            }
            self.reindex_queue.push(Reverse((next, id)));
        }
    }

    /// The published update of a track; `deleted_at`: its last update, predicted to then.
    fn target_of(&self, track: &Track, deleted_at: Option<i64>) -> Target {
        let state = match deleted_at {
            Some(t) => self.predictor.predict(&track.state, t),
            None => track.state,
        }
        .combined();
        let p = &state.p;
        let status = match (deleted_at, track.confirmed) {
            (Some(_), _) => TargetStatus::Deleted,
            (None, true) => TargetStatus::Confirmed,
            (None, false) => TargetStatus::Tentative,
        };
        let scan_ns = track.scan_period_ns(|i| self.scan_ns(i));
        Target {
            track_id: track.id,
            time_utc_ns: state.t_utc_ns,
            newest_plot_published_mono_ns: track.newest.published_mono_ns,
            newest_plot_truth_id: track.newest.truth_id,
            newest_plot_sequence: track.newest.sequence,
            x_m: state.x[0],
            y_m: state.x[1],
            vx_mps: state.x[2],
            vy_mps: state.x[3],
            covariance: [
                p[(0, 0)],
                p[(0, 1)],
                p[(0, 2)],
                p[(0, 3)],
                p[(1, 1)],
                p[(1, 2)],
                p[(1, 3)],
                p[(2, 2)],
                p[(2, 3)],
                p[(3, 3)],
            ],
            altitude_m: track.altitude_m(),
            plot_count: track.plot_count,
            radar_mask: track.radar_mask(scan_ns),
            mode_s_address: track.mode_s_address(),
            newest_plot_radar_id: track.newest.radar_id,
            status: status as u8,
            _reserved: 0,
            mode_3a: track
                .identity()
                .mode_3a
                .map_or(0, |c| Target::MODE_3A_PRESENT | (c & 0x0FFF)),
            ..track.reported(Target::default(), scan_ns)
        }
    }
}

/// The height a track places its plots without a flight level at, with its σ: its newest
/// altitude (σ = `track_altitude_sigma_m`), else the height its radars' slant ranges agree on
/// once that is better known than the assumed one ([`crate::height`]).
fn track_height(
    model: &StereographicMeasurementModel,
    config: &TrackerConfig,
    track: &Track,
    t_utc_ns: i64,
) -> Option<(f64, f64)> {
    match track.known_height_m() {
        Some(h) => Some((h, config.track_altitude_sigma_m)),
        None if config.height_from_ranges => track
            .height_from_ranges
            .at(t_utc_ns)
            .filter(|&(_, sigma)| sigma < model.assumed_altitude_sigma_m),
        None => None,
    }
}

/// A plot without a flight level placed again, for the gate of a track without a flight
/// level, at the height that track's radars agree on ([`crate::height`]); `None` when the
/// plot has a flight level, the track has one (a track's Mode C is pressure altitude: at
/// `track_altitude_sigma_m` it would gate primary plots too tightly where the air is not
/// standard, measured: splits 0.05 % → 0.4 % on `scenarios/realistic.toml`) or no height
/// yet, or the geometry is impossible.
fn placed_for_track(
    model: &StereographicMeasurementModel,
    sites: &[SiteModel],
    config: &TrackerConfig,
    m: &Measurement,
    track: &Track,
) -> Option<Measurement> {
    if m.origin.altitude_m.is_some() || track.known_height_m().is_some() {
        return None;
    }
    place_at_height(
        model,
        sites,
        *m,
        track_height(model, config, track, m.t_utc_ns),
    )
}

/// Plot `m` without a flight level placed at `height` = (h, σ_h) instead of the assumed
/// one. Unchanged (`None`) when it has a flight level, there is no height, or that geometry
/// is impossible.
fn place_at_height(
    model: &StereographicMeasurementModel,
    sites: &[SiteModel],
    m: Measurement,
    height: Option<(f64, f64)>,
) -> Option<Measurement> {
    if m.origin.altitude_m.is_some() {
        return None;
    }
    let (h, sigma_h_m) = height?;
    let site = sites.get(m.origin.radar_index)?;
    let corrected = m.origin.polar.at_given_height(m.t_utc_ns);
    let placed = model
        .measure_at_height(site, &corrected, h, sigma_h_m)
        .ok()?;
    Some(Measurement {
        z: placed.z,
        r: placed.r,
        ..m
    })
}
