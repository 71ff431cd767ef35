//! The calibration engine: plots in, per-radar corrections out (method rule M8,
//! from "plots of the same targets" to "corrections per radar").
//!
//! [`Calibrator::process_plot`] takes plots in global measurement-time order, checked
//! (the process's intake runs every plot through the wire contract's [`PlotCheck`] once:
//! validation, each radar's order; in-process callers run it themselves), forms synchronized
//! samples ([`crate::sync`]), computes their reference points (M1–M5,
//! [`crate::intersection`]) and M6 corrections ([`crate::correction`]), rejects
//! grazing, implausible and (after warm-up) mis-associated samples, and feeds both
//! estimators and the Cramér–Rao bound (and, when it is selected, the joint estimator
//! and its bound; the residual gate then tests the joint model's residual). Every sample
//! defect is counted by reason and skipped.
//!
//! The whole state is serialisable ([`Calibrator`] implements `Serialize` and
//! `Deserialize`; [`Calibrator::to_state_json`], [`Calibrator::resume`]): a restart
//! resumes with sample counts, estimates, pending samples and counters intact, and
//! continues exactly as the uninterrupted run would. The state includes each radar's last
//! plot, so the process's plot check continues too ([`Calibrator::plot_check`]).

use boresight_geo::{Ecef, Geodetic, Stereographic};
use boresight_wire::correction::{measured_azimuth_rad, measured_slant_range_m};
use boresight_wire::{
    Correction, CorrectionState, Plot, PlotCheck, PlotOrderCheck, PlotRejection, RadarId, RadarSet,
    RadarSite, SystemOrigin,
};
use serde::{Deserialize, Serialize};

use crate::config::{CalibratorConfig, ConfigError, EstimatorKind};
use crate::correction::m6_correction_rad;
use crate::crlb::{
    CrlbAccumulator, CrlbRadar, JointCrlbAccumulator, JointCrlbRadar, JointCrlbTarget,
};
use crate::earth::{SiteGeometry, SurfacePoint};
use crate::estimator::{
    height_gradients, BiasEstimate, BiasEstimator, EstimatorSample, HeightPrior, JointEstimate,
    JointEstimator, JointParameterKind, RadarObservation, RunningMeanEstimator, WeightedEstimator,
    PARAMETERS_PER_RADAR,
};
use crate::intersection::{reference_point, IntersectionFailure, ReferencePoint, Rule};
use crate::sync::{interpolation_variance_factor, AircraftKey, Sample, SyncStats, Synchronizer};

/// Why a synchronized sample was not used. Counted per reason, and per radar of the sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error, Serialize, Deserialize)]
pub enum SampleRejection {
    #[error("a slant range does not reach the reported altitude")]
    Unreachable,
    #[error("range circles do not meet within the maximum M2 extension")]
    NoIntersection,
    #[error("degenerate geometry")]
    Degenerate,
    #[error("crossing angle below the configured minimum")]
    LowCrossingAngle,
    #[error("M6 correction larger than any alignment error (mis-association)")]
    ImplausibleCorrection,
    #[error("residual beyond the gate (mis-association)")]
    ResidualGate,
}

impl SampleRejection {
    pub const ALL: [SampleRejection; 6] = [
        Self::Unreachable,
        Self::NoIntersection,
        Self::Degenerate,
        Self::LowCrossingAngle,
        Self::ImplausibleCorrection,
        Self::ResidualGate,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Self::Unreachable => "unreachable",
            Self::NoIntersection => "no_intersection",
            Self::Degenerate => "degenerate",
            Self::LowCrossingAngle => "low_crossing_angle",
            Self::ImplausibleCorrection => "implausible_correction",
            Self::ResidualGate => "residual_gate",
        }
    }
    pub fn index(self) -> usize {
        Self::ALL.iter().position(|&r| r == self).unwrap_or(0)
    }
}

impl From<IntersectionFailure> for SampleRejection {
    fn from(f: IntersectionFailure) -> Self {
        match f {
            IntersectionFailure::Unreachable => Self::Unreachable,
            IntersectionFailure::NoIntersection => Self::NoIntersection,
            IntersectionFailure::Degenerate => Self::Degenerate,
        }
    }
}

/// Counters of everything the engine saw, by reason. (The plots' rejections are the
/// [`PlotCheck`]'s, which runs before the engine.)
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CalibratorStats {
    /// Plots given to [`Calibrator::process_plot`].
    pub plots_received: u64,
    /// Of those, the plots of radars the engine knows (all of them behind a [`PlotCheck`] of
    /// the engine's radars): the plots processed.
    pub plots_accepted: u64,
    /// Accepted plots measured before a plot of another radar already processed
    /// (the global order was violated; they are processed anyway).
    pub plots_late: u64,
    /// Plots missing according to sequence-number gaps between the plots processed, per radar
    /// (dense index): the gaps the [`PlotCheck`] before the engine counts.
    pub plots_lost: Vec<u64>,
    pub samples_formed: u64,
    pub samples_used: u64,
    /// By [`SampleRejection::index`].
    sample_rejections: [u64; SampleRejection::ALL.len()],
    /// Reference points by rule ([`Rule::index`]), whether or not the sample was used later.
    rules: [u64; Rule::ALL.len()],
    /// The synchronizer's counters.
    pub sync: SyncStats,
}

impl CalibratorStats {
    pub fn samples_rejected(&self, reason: SampleRejection) -> u64 {
        self.sample_rejections[reason.index()]
    }
    pub fn samples_rejected_total(&self) -> u64 {
        self.sample_rejections.iter().sum()
    }
    pub fn rule_count(&self, rule: Rule) -> u64 {
        self.rules[rule.index()]
    }
    /// (name, count) of every sample rejection reason.
    pub fn sample_rejection_counts(&self) -> Vec<(&'static str, u64)> {
        SampleRejection::ALL
            .iter()
            .map(|r| (r.name(), self.sample_rejections[r.index()]))
            .collect()
    }
    /// (name, count) of every rule.
    pub fn rule_counts(&self) -> Vec<(&'static str, u64)> {
        Rule::ALL
            .iter()
            .map(|r| (r.name(), self.rules[r.index()]))
            .collect()
    }
}

/// What one call did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ProcessOutcome {
    /// Samples completed and used by the estimators.
    pub samples_used: u32,
    /// Samples completed and rejected.
    pub samples_rejected: u32,
}

impl ProcessOutcome {
    fn add(&mut self, other: ProcessOutcome) {
        self.samples_used += other.samples_used;
        self.samples_rejected += other.samples_rejected;
    }
}

/// One radar's current estimates, both estimators and the bound side by side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadarEstimate {
    pub radar_id: RadarId,
    /// The method's recursive average of M6 corrections.
    pub running_mean: BiasEstimate,
    /// The inverse-covariance weighted estimator.
    pub weighted: BiasEstimate,
    /// The joint estimator's azimuth part ([`JointEstimate::azimuth`]); unknown when the joint
    /// estimator is not selected (it is computed only then).
    pub joint_azimuth: BiasEstimate,
    /// The joint estimator's full estimate, when it is selected.
    pub joint: Option<JointEstimate>,
    /// √CRLB of the azimuth bias for the samples used, radians; `None` when unobservable.
    /// Of the selected estimator's model: the joint bound's azimuth when `joint` is selected,
    /// otherwise the azimuth-only bound.
    pub crlb_sigma_rad: Option<f64>,
    /// The joint bound of every parameter ([`JointParameterKind::slot`] order), when the joint
    /// estimator is selected.
    pub joint_crlb: Option<[Option<f64>; PARAMETERS_PER_RADAR]>,
    /// Which of the two is published ([`CalibratorConfig::estimator`]).
    pub selected: EstimatorKind,
    /// Samples the selected estimator used for this radar.
    pub samples_used: u64,
    /// Samples with this radar that were rejected.
    pub samples_rejected: u64,
    /// Of the selected estimator: `Unobservable` when it cannot give this radar a
    /// correction with an uncertainty (no samples, a singular information matrix,
    /// or the running mean with fewer than two samples); `Converged` with at least
    /// the configured samples and σ at most the configured threshold; otherwise
    /// `WarmingUp`.
    pub state: CorrectionState,
}

impl RadarEstimate {
    /// The selected estimator's estimate.
    pub fn selected_estimate(&self) -> &BiasEstimate {
        match self.selected {
            EstimatorKind::RunningMean => &self.running_mean,
            EstimatorKind::Weighted => &self.weighted,
            EstimatorKind::Joint => &self.joint_azimuth,
        }
    }

    /// The published form ([`crate::correction::published_correction`]: the azimuth, and the
    /// joint estimator's observable range and time parameters).
    pub fn to_correction(&self, epoch: u64, valid_from_utc_ns: i64) -> Correction {
        crate::correction::published_correction(self, epoch, valid_from_utc_ns)
    }
}

/// Why a persisted state could not be restored.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    #[error("state is not valid JSON for this version: {0}")]
    Parse(#[from] serde_json::Error),
    #[error("state format {found} is not the supported {supported}")]
    Format { found: u32, supported: u32 },
    #[error("state is inconsistent: {0}")]
    Inconsistent(&'static str),
    #[error("the radar sites or the system origin differ from the persisted state's")]
    SitesChanged,
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// The calibration engine (module documentation).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "CalibratorState", try_from = "CalibratorState")]
pub struct Calibrator {
    config: CalibratorConfig,
    sites: Vec<RadarSite>,
    origin: SystemOrigin,
    radar_set: RadarSet,
    geometry: Vec<SiteGeometry>,
    plane: Stereographic,
    /// Each radar's last plot processed (measurement time, sequence), by radar index: what the
    /// process's plot check resumes from ([`Calibrator::plot_check`]).
    order_last: Vec<Option<(i64, u64)>>,
    sync: Synchronizer,
    running_mean: RunningMeanEstimator,
    weighted: WeightedEstimator,
    crlb: CrlbAccumulator,
    /// The joint estimator and its bound, only while it is the selected estimator.
    joint: Option<JointEstimator>,
    joint_crlb: Option<JointCrlbAccumulator>,
    samples_rejected: Vec<u64>,
    last_sample_ns: Option<i64>,
    stats: CalibratorStats,
    /// What every sample was and became, bounded (not persisted: a resumed engine starts a new log).
    sample_log: SampleLog,
    /// Where the sample being processed lies, once known (handed from `process_sample` to the log).
    log_point: Option<LogPoint>,
    /// The residual gate's χ² thresholds computed so far (derived from the configuration, not persisted).
    chi2: Chi2Cache,
}

impl Calibrator {
    /// A fresh engine for these radars (any order; ids unique and non-zero), system
    /// plane origin and configuration.
    pub fn new(
        sites: Vec<RadarSite>,
        origin: SystemOrigin,
        config: CalibratorConfig,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        if sites.is_empty() {
            return Err(ConfigError::NoSites);
        }
        if sites.len() > boresight_wire::MAX_RADARS {
            return Err(ConfigError::TooManySites);
        }
        let mut sites = sites;
        sites.sort_by_key(|s| s.id);
        for w in sites.windows(2) {
            if w[0].id == w[1].id {
                return Err(ConfigError::BadRadarId(w[0].id));
            }
        }
        if let Some(s) = sites.iter().find(|s| s.id == 0) {
            return Err(ConfigError::BadRadarId(s.id));
        }
        if !(origin.lat_deg.is_finite()
            && origin.lon_deg.is_finite()
            && origin.alt_m.is_finite()
            && origin.lat_deg.abs() < 90.0)
        {
            return Err(ConfigError::BadOrigin);
        }
        let plane = Stereographic::new(Geodetic::from_degrees(
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
        ));
        let radar_set = RadarSet::new(sites.iter().map(|s| s.id));
        let geometry = sites
            .iter()
            .enumerate()
            .map(|(i, s)| SiteGeometry::new(i, s, &plane))
            .collect::<Result<Vec<_>, _>>()?;
        let n = sites.len();
        let (joint, joint_crlb) = joint_for(&config, n);
        Ok(Self {
            joint,
            joint_crlb,
            order_last: vec![None; n],
            sync: Synchronizer::new(),
            running_mean: RunningMeanEstimator::new(n),
            weighted: WeightedEstimator::new(n, config.unobservable_rcond),
            crlb: CrlbAccumulator::new(n),
            samples_rejected: vec![0; n],
            last_sample_ns: None,
            stats: CalibratorStats {
                plots_lost: vec![0; n],
                ..Default::default()
            },
            sample_log: SampleLog::default(),
            log_point: None,
            chi2: Chi2Cache::default(),
            config,
            sites,
            origin,
            radar_set,
            geometry,
            plane,
        })
    }

    pub fn config(&self) -> &CalibratorConfig {
        &self.config
    }

    /// The radar sites, sorted by id (the dense index order).
    pub fn sites(&self) -> &[RadarSite] {
        &self.sites
    }

    /// Measurement time of the newest sample used, UTC ns.
    pub fn last_sample_utc_ns(&self) -> Option<i64> {
        self.last_sample_ns
    }

    /// The newest measurement time seen, UTC ns.
    pub fn now_utc_ns(&self) -> i64 {
        self.sync.now_ns()
    }

    /// Processes one plot that passed the process's [`PlotCheck`] (a check of this engine's
    /// radars, [`Calibrator::plot_check`]: valid, each radar's plots in order, no duplicates;
    /// the engine does not check again). Plots are expected in global measurement-time order
    /// (each radar's in order, and across radars as the role's watermarks give them). A plot
    /// corrected at its source (M7b) has its applied correction taken out again first
    /// ([`measured_azimuth_rad`], [`measured_slant_range_m`]; the stamp is always the radar's
    /// own), so the engine always estimates the radar's raw errors. Returns what the samples completed by this plot did, or
    /// [`PlotRejection::UnknownRadar`] for a plot of a radar the engine was not made for.
    pub fn process_plot(&mut self, plot: &Plot) -> Result<ProcessOutcome, PlotRejection> {
        self.stats.plots_received += 1;
        let Some(index) = self.radar_set.index_of(plot.radar_id) else {
            return Err(PlotRejection::UnknownRadar);
        };
        // The sequence gap since the radar's last plot: plots lost on the way (the check's count).
        let lost = match self.order_last[index] {
            Some((_, seq)) => plot.sequence.saturating_sub(seq.saturating_add(1)),
            None => plot.sequence.saturating_sub(1),
        };
        self.stats.plots_lost[index] += lost;
        self.order_last[index] = Some((plot.measured_utc_ns, plot.sequence));
        self.stats.plots_accepted += 1;
        if plot.measured_utc_ns < self.sync.now_ns() {
            self.stats.plots_late += 1;
        }
        let raw = Plot {
            azimuth_rad: measured_azimuth_rad(plot),
            slant_range_m: measured_slant_range_m(plot),
            ..*plot
        };
        let samples = self
            .sync
            .push(&self.geometry, &self.config.sync, index, &raw);
        Ok(self.process_samples(&samples))
    }

    /// The plot check of the process that feeds this engine: for a new engine, a fresh
    /// [`PlotCheck`] of its radars; for a resumed one, a check that goes on after each radar's
    /// last plot processed, with its gaps counted ([`PlotOrderCheck::resume`]), so a plot the
    /// engine processed before the restart is a duplicate after it too.
    pub fn plot_check(&self) -> Result<PlotCheck, StateError> {
        let order =
            PlotOrderCheck::resume(&self.radar_set, &self.order_last, &self.stats.plots_lost)
                .map_err(|_| StateError::Inconsistent("order state"))?;
        Ok(PlotCheck::with_order(order, self.radar_set.clone()))
    }

    /// Moves the clock to `t_ns` without a plot (every radar's watermark is past
    /// it): samples still waiting for a radar that will not deliver are completed.
    pub fn advance_to(&mut self, t_ns: i64) -> ProcessOutcome {
        let samples = self
            .sync
            .advance_to(&self.geometry, &self.config.sync, t_ns);
        self.process_samples(&samples)
    }

    /// End of every stream: completes all waiting samples with what they have.
    pub fn flush(&mut self) -> ProcessOutcome {
        let samples = self.sync.flush();
        self.process_samples(&samples)
    }

    /// Both estimators, the bound and the state, per radar in id order.
    pub fn estimates(&self) -> Vec<RadarEstimate> {
        let rm = self.running_mean.estimates();
        let w = self.weighted.estimates();
        let crlb = self.crlb.sigmas(self.config.unobservable_rcond);
        let joint = self.joint.as_ref().map(JointEstimator::joint_estimates);
        let joint_crlb = self
            .joint_crlb
            .as_ref()
            .map(|b| b.sigmas(self.config.unobservable_rcond));
        let conv = &self.config.convergence;
        (0..self.sites.len())
            .map(|i| {
                let selected = self.config.estimator;
                let joint_i = joint.as_ref().and_then(|j| j.get(i).copied());
                let joint_azimuth = joint_i.map_or(BiasEstimate::UNKNOWN, |e| e.azimuth());
                let joint_crlb_i = joint_crlb.as_ref().and_then(|b| b.get(i).copied());
                let sel = match selected {
                    EstimatorKind::RunningMean => rm[i],
                    EstimatorKind::Weighted => w[i],
                    EstimatorKind::Joint => joint_azimuth,
                };
                let state = if !sel.observable || !sel.sigma_rad.is_finite() {
                    CorrectionState::Unobservable
                } else if sel.samples >= conv.min_samples && sel.sigma_rad <= conv.max_sigma_rad {
                    CorrectionState::Converged
                } else {
                    CorrectionState::WarmingUp
                };
                RadarEstimate {
                    radar_id: self.sites[i].id,
                    running_mean: rm[i],
                    weighted: w[i],
                    joint_azimuth,
                    joint: joint_i,
                    crlb_sigma_rad: match selected {
                        EstimatorKind::Joint => {
                            joint_crlb_i.and_then(|b| b[JointParameterKind::AzimuthBias.slot()])
                        }
                        _ => crlb[i],
                    },
                    joint_crlb: joint_crlb_i,
                    selected,
                    samples_used: sel.samples,
                    samples_rejected: self.samples_rejected[i],
                    state,
                }
            })
            .collect()
    }

    /// Per radar in id order, √CRLB of the azimuth bias were it the joint model's only
    /// unknown, on the joint bound's samples and noise model
    /// ([`JointCrlbAccumulator::azimuth_only_sigmas`]), radians; empty unless the joint
    /// estimator is selected.
    pub fn joint_azimuth_only_crlb_sigmas(&self) -> Vec<Option<f64>> {
        self.joint_crlb.as_ref().map_or_else(Vec::new, |b| {
            b.azimuth_only_sigmas(self.config.unobservable_rcond)
        })
    }

    /// The correction table to publish at `epoch` (valid from the newest sample).
    pub fn corrections(&self, epoch: u64) -> Vec<Correction> {
        let t = self.last_sample_ns.unwrap_or(0);
        self.estimates()
            .iter()
            .map(|e| e.to_correction(epoch, t))
            .collect()
    }

    /// All counters (a copy, with the synchronizer's included).
    pub fn stats(&self) -> CalibratorStats {
        let mut s = self.stats.clone();
        s.sync = self.sync.stats.clone();
        s
    }

    /// The bounded log of samples used and rejected (see [`SampleLog`]).
    pub fn sample_log(&self) -> &SampleLog {
        &self.sample_log
    }

    /// The whole state as JSON (for persistence).
    pub fn to_state_json(&self) -> Result<String, StateError> {
        Ok(serde_json::to_string(self)?)
    }

    /// Restores a state written by [`Calibrator::to_state_json`] for the same radar
    /// sites and origin, continuing under `config` (which may differ from the
    /// persisted one, e.g. another published estimator).
    pub fn resume(
        sites: Vec<RadarSite>,
        origin: SystemOrigin,
        config: CalibratorConfig,
        state_json: &str,
    ) -> Result<Self, StateError> {
        config.validate()?;
        let mut restored: Calibrator = serde_json::from_str(state_json)?;
        let mut sites = sites;
        sites.sort_by_key(|s| s.id);
        if sites != restored.sites || origin != restored.origin {
            return Err(StateError::SitesChanged);
        }
        restored.weighted.set_rcond(config.unobservable_rcond);
        // The joint estimator runs only while selected: kept (with the new settings) if it
        // was running, started afresh if it was not, dropped if it is no longer selected.
        match (config.estimator, restored.joint.as_mut()) {
            (EstimatorKind::Joint, Some(j)) => {
                let jc = &config.joint;
                j.reconfigure(
                    jc.layout,
                    config.unobservable_rcond,
                    jc.window_samples,
                    jc.mismatch_probability,
                );
                j.set_transponder_delay(jc.transponder_delay_sigma_m);
                match restored.joint_crlb.as_mut() {
                    Some(b) => {
                        b.set_layout(jc.layout);
                        b.set_transponder_delay(jc.transponder_delay_sigma_m);
                    }
                    None => restored.joint_crlb = joint_for(&config, restored.sites.len()).1,
                }
            }
            _ => (restored.joint, restored.joint_crlb) = joint_for(&config, restored.sites.len()),
        }
        restored.config = config;
        Ok(restored)
    }

    fn process_samples(&mut self, samples: &[Sample]) -> ProcessOutcome {
        let mut out = ProcessOutcome::default();
        for s in samples {
            self.log_point = None;
            let result = self.process_sample(s);
            self.log_sample(s, result.err());
            out.add(match result {
                Ok(()) => ProcessOutcome {
                    samples_used: 1,
                    samples_rejected: 0,
                },
                Err(r) => {
                    self.stats.sample_rejections[r.index()] += 1;
                    for m in &s.members {
                        if let Some(c) = self.samples_rejected.get_mut(m.radar_index) {
                            *c += 1;
                        }
                    }
                    ProcessOutcome {
                        samples_used: 0,
                        samples_rejected: 1,
                    }
                }
            });
        }
        out
    }

    /// M1–M6 for one sample, the gates, and the estimators' update.
    fn process_sample(&mut self, s: &Sample) -> Result<(), SampleRejection> {
        self.stats.samples_formed += 1;
        let cfg = &self.config;
        let max_age_ns = (cfg.intersection.track_max_age_s * 1e9) as i64;
        let predicted = self.sync.predict_reference(s.key, s.t_ns, max_age_ns);
        // With the joint estimator, M1–M5 reduce the slant ranges at the height it linearises
        // at, not at the pressure altitude: in warm air that is hundreds of metres below the
        // aircraft, which put Q tens to hundreds of metres off it horizontally, and the
        // linearisation's second-order error there biased the range offsets and gains and,
        // with two radars, the azimuths (noise-free plots, docs/accuracy.md).
        let altitude_m = self.joint.as_ref().map_or(s.altitude_m, |j| {
            self.joint_height_m(s.altitude_m, j.atmosphere_held())
        });
        let rp = reference_point(
            &s.members,
            altitude_m,
            &self.geometry,
            &self.plane,
            predicted,
            &cfg.intersection,
        )?;
        self.stats.rules[rp.rule.index()] += 1;
        let q_xy = self.plane.project(&rp.q_surface.geodetic);
        self.log_point = Some(LogPoint {
            xy: q_xy,
            at_q: true,
            crossing_angle_rad: Some(rp.crossing_angle_rad),
        });
        if rp.crossing_angle_rad < cfg.min_crossing_angle_deg.to_radians() {
            return Err(SampleRejection::LowCrossingAngle);
        }
        let q = rp.q;
        let mut observations = Vec::with_capacity(s.members.len());
        for m in &s.members {
            let site = &self.geometry[m.radar_index];
            let m6 = m6_correction_rad(site, &q, m.azimuth());
            if !(m6.abs() <= cfg.max_correction_rad) {
                return Err(SampleRejection::ImplausibleCorrection);
            }
            let (range_gradient, azimuth_gradient) = site.gradients_at_surface(&rp.q_surface);
            observations.push(RadarObservation {
                radar_index: m.radar_index,
                contributes: rp.contributing.contains(&m.radar_index),
                m6_correction_rad: m6,
                range_residual_m: m.slant_range_m - q.distance_m(&site.ecef),
                azimuth_residual_rad: -m6,
                range_gradient,
                azimuth_gradient,
                sigma_range_m: site.sigma_range_m,
                sigma_azimuth_rad: site.sigma_azimuth_rad,
                ..RadarObservation::default()
            });
        }
        let sample = EstimatorSample {
            t_ns: s.t_ns,
            observations,
            ..EstimatorSample::default()
        };
        let joint_sample = self
            .joint
            .as_ref()
            .map(|j| self.joint_sample(s, &rp, j.atmosphere_held()));
        // The elimination (W′) once, for the gate and the update.
        let prepared = self
            .joint
            .as_ref()
            .zip(joint_sample.as_ref())
            .map(|(j, (js, _))| j.prepare(js));
        // The gate tests the selected model: the joint one's residual when it runs.
        if let (true, Some(joint), Some((js, _)), Some(prep)) = (
            cfg.residual_gate.enabled,
            self.joint.as_ref(),
            joint_sample.as_ref(),
            prepared.as_ref(),
        ) {
            let warm = js.observations.iter().all(|o| {
                joint.samples(o.radar_index) >= cfg.residual_gate.warmup_samples
                    && joint
                        .held(o.radar_index, JointParameterKind::AzimuthBias)
                        .is_some()
            });
            if warm {
                if let Some((d2, dof)) = joint.prepared_residual(prep) {
                    if d2 > self.chi2.quantile(dof, cfg.residual_gate.probability) {
                        return Err(SampleRejection::ResidualGate);
                    }
                }
            }
        } else if cfg.residual_gate.enabled {
            let sol = self.weighted.solution();
            let warm = sample.observations.iter().all(|o| {
                self.weighted.samples(o.radar_index) >= cfg.residual_gate.warmup_samples
                    && sol.variance[o.radar_index].is_some()
            });
            if warm {
                if let Some((d2, dof)) = self.weighted.normalized_residual(&sample, &sol.estimate) {
                    if d2 > self.chi2.quantile(dof, cfg.residual_gate.probability) {
                        return Err(SampleRejection::ResidualGate);
                    }
                }
            }
        }
        let dt_s = self
            .last_sample_ns
            .map_or(0.0, |t| (s.t_ns - t) as f64 * 1e-9);
        let decay = cfg.forgetting.decay(dt_s);
        self.running_mean.update(&sample, decay);
        self.weighted.update(&sample, decay);
        let crlb_radars: Vec<CrlbRadar> = s
            .members
            .iter()
            .map(|m| {
                let g = &self.geometry[m.radar_index];
                CrlbRadar {
                    radar_index: m.radar_index,
                    site: g.plane,
                    sigma_range_m: g.sigma_range_m,
                    sigma_azimuth_rad: g.sigma_azimuth_rad,
                }
            })
            .collect();
        self.crlb.update(&q_xy, &crlb_radars);
        let reference_scan_s = self.reference_scan_s(s);
        if let (Some(joint), Some(bound), Some((sample, height_m)), Some(prep)) = (
            self.joint.as_mut(),
            self.joint_crlb.as_mut(),
            joint_sample,
            prepared,
        ) {
            joint.update_prepared(prep, decay);
            let velocity_mps = s.velocity_ecef_mps.map(|v| {
                let moved = Ecef {
                    x_m: q.x_m + v[0],
                    y_m: q.y_m + v[1],
                    z_m: q.z_m + v[2],
                };
                let p = self.plane.project(&moved.to_geodetic());
                [p.x_m - q_xy.x_m, p.y_m - q_xy.y_m]
            });
            let target = JointCrlbTarget {
                position: q_xy,
                height_m,
                velocity_mps,
                height_sigma_m: sample.height.map(|h| h.sigma_m),
                height_per_kelvin_m: sample.height.map_or(0.0, |h| h.per_kelvin_m),
                aircraft: sample.aircraft,
                t_ns: s.t_ns,
            };
            let radars: Vec<JointCrlbRadar> = s
                .members
                .iter()
                .map(|m| {
                    let g = &self.geometry[m.radar_index];
                    let noise = interpolation_variance_factor(m, reference_scan_s).sqrt();
                    JointCrlbRadar {
                        radar_index: m.radar_index,
                        site: g.plane,
                        site_height_m: g.geodetic.alt_m,
                        sigma_range_m: g.sigma_range_m * noise,
                        sigma_azimuth_rad: g.sigma_azimuth_rad * noise,
                    }
                })
                .collect();
            bound.update(&target, &radars);
        }
        self.last_sample_ns = Some(self.last_sample_ns.map_or(s.t_ns, |t| t.max(s.t_ns)));
        if rp.decided {
            self.sync.record_reference(s.key, s.t_ns, &q);
        }
        self.stats.samples_used += 1;
        Ok(())
    }
}

impl Calibrator {
    /// The scan period of the sample's reference radar (its first member), seconds.
    fn reference_scan_s(&self, s: &Sample) -> f64 {
        s.members
            .first()
            .and_then(|r| self.geometry.get(r.radar_index))
            .map_or(0.0, |g| g.scan_period_s)
    }

    /// The height the joint estimator linearises at: the reported pressure altitude converted
    /// by the configured atmosphere and corrected by the estimator's held atmosphere
    /// corrections, metres above the ellipsoid.
    fn joint_height_m(&self, pressure_altitude_m: f64, atmosphere_held: [f64; 2]) -> f64 {
        let atmosphere = self.config.joint.atmosphere();
        atmosphere.height_above_ellipsoid_m(pressure_altitude_m)
            + atmosphere_held[0]
            + atmosphere_held[1] * atmosphere.height_per_kelvin_m(pressure_altitude_m)
    }

    /// The joint estimator's sample: the model linearised at Q moved along its vertical to the
    /// reported pressure altitude converted by the configured atmosphere and corrected by the
    /// estimator's held atmosphere corrections ([`Self::joint_height_m`], the height M1–M5
    /// located Q at: at the pressure altitude, up to a kilometre below the aircraft, Q was off
    /// it horizontally too, and the linearisation's second-order error there is metres), the
    /// converted height its prior, and the aircraft's velocity in Q's tangent frame; and the
    /// height it is linearised at.
    fn joint_sample(
        &self,
        s: &Sample,
        rp: &ReferencePoint,
        atmosphere_held: [f64; 2],
    ) -> (EstimatorSample, f64) {
        let jc = &self.config.joint;
        let converted_m = jc.atmosphere().height_above_ellipsoid_m(s.altitude_m);
        let per_kelvin_m = jc.atmosphere().height_per_kelvin_m(s.altitude_m);
        let linearised_m = self.joint_height_m(s.altitude_m, atmosphere_held);
        let g = rp.q_surface.geodetic;
        let qj = SurfacePoint::new(g.lat_rad, g.lon_rad, linearised_m);
        let reference_scan_s = self.reference_scan_s(s);
        let observations = s
            .members
            .iter()
            .map(|m| {
                let site = &self.geometry[m.radar_index];
                // An interpolated member's noise, as the plots it shares with the aircraft's
                // other samples allow (crate::sync::interpolation_variance_factor).
                let noise = interpolation_variance_factor(m, reference_scan_s).sqrt();
                let m6 = m6_correction_rad(site, &qj.ecef, m.azimuth());
                let (range_gradient, azimuth_gradient) = site.gradients_at_surface(&qj);
                let (range_height_gradient, azimuth_height_gradient) = height_gradients(site, &qj);
                RadarObservation {
                    radar_index: m.radar_index,
                    contributes: rp.contributing.contains(&m.radar_index),
                    m6_correction_rad: m6,
                    range_residual_m: m.slant_range_m - qj.ecef.distance_m(&site.ecef),
                    azimuth_residual_rad: -m6,
                    range_gradient,
                    azimuth_gradient,
                    sigma_range_m: site.sigma_range_m * noise,
                    sigma_azimuth_rad: site.sigma_azimuth_rad * noise,
                    slant_range_m: m.slant_range_m,
                    range_height_gradient,
                    azimuth_height_gradient,
                }
            })
            .collect();
        let along = |v: &[f64; 3], a: &[f64; 3]| v[0] * a[0] + v[1] * a[1] + v[2] * a[2];
        let sample = EstimatorSample {
            t_ns: s.t_ns,
            observations,
            velocity_mps: s
                .velocity_ecef_mps
                .map(|v| [along(&v, &qj.axes[0]), along(&v, &qj.axes[1])]),
            height: Some(HeightPrior {
                residual_m: converted_m - linearised_m,
                sigma_m: jc.height_sigma_at_m(s.altitude_m),
                per_kelvin_m,
            }),
            velocity_covariance: s.velocity_covariance_enu.zip(s.members.first()).and_then(
                |(c, m)| {
                    // The reference radar's east-north axes seen in Q's tangent frame.
                    let r = self.geometry.get(m.radar_index)?.frame.rotation();
                    let a = |i: usize, j: usize| along(&qj.axes[i], &r[j]);
                    let (a00, a01, a10, a11) = (a(0, 0), a(0, 1), a(1, 0), a(1, 1));
                    let (cee, cen, cnn) = (c[0], c[1], c[2]);
                    // A Σ Aᵀ.
                    let row = |x0: f64, x1: f64, y0: f64, y1: f64| {
                        x0 * (cee * y0 + cen * y1) + x1 * (cen * y0 + cnn * y1)
                    };
                    Some([
                        row(a00, a01, a00, a01),
                        row(a00, a01, a10, a11),
                        row(a10, a11, a10, a11),
                    ])
                },
            ),
            aircraft: Some(aircraft_id(s.key)),
        };
        (sample, linearised_m)
    }
}

/// A stable number per aircraft key (its transponder delay's key): the kind in the top byte.
fn aircraft_id(key: AircraftKey) -> u64 {
    match key {
        AircraftKey::ModeS(a) => (1 << 56) | u64::from(a),
        AircraftKey::Mode3A(c) => (2 << 56) | u64::from(c),
        AircraftKey::Anonymous(n) => (3 << 56) | (n & ((1 << 56) - 1)),
    }
}

/// The joint estimator and its bound for `config` (both `None` unless it is selected).
fn joint_for(
    config: &CalibratorConfig,
    radars: usize,
) -> (Option<JointEstimator>, Option<JointCrlbAccumulator>) {
    if config.estimator != EstimatorKind::Joint {
        return (None, None);
    }
    let jc = &config.joint;
    (
        Some(
            JointEstimator::new(
                radars,
                jc.layout,
                config.unobservable_rcond,
                jc.window_samples,
                jc.mismatch_probability,
            )
            .with_transponder_delay(jc.transponder_delay_sigma_m),
        ),
        Some(
            JointCrlbAccumulator::new(radars, jc.layout)
                .with_transponder_delay(jc.transponder_delay_sigma_m),
        ),
    )
}

impl Calibrator {
    /// Appends one sample to the log: at Q when it was computed, otherwise at the reference
    /// plot's measured position at the sample's altitude (M1–M5 failed before Q existed).
    fn log_sample(&mut self, s: &Sample, rejection: Option<SampleRejection>) {
        let point = self.log_point.take().or_else(|| {
            let m = s.members.first()?;
            let g = self.geometry.get(m.radar_index)?;
            let p = g
                .position_at_altitude(m.slant_range_m, m.azimuth(), s.altitude_m)
                .or_else(|_| g.position_at_altitude(m.slant_range_m, m.azimuth(), g.geodetic.alt_m))
                .ok()?;
            Some(LogPoint {
                xy: self.plane.project(&p.to_geodetic()),
                at_q: false,
                crossing_angle_rad: None,
            })
        });
        let index = self.stats.samples_formed.saturating_sub(1);
        let Some(point) = point.filter(|p| p.xy.x_m.is_finite() && p.xy.y_m.is_finite()) else {
            self.sample_log.unplaced += 1;
            return;
        };
        let round = |v: f64, step: f64| (v / step).round() * step;
        let entry = SampleLogEntry {
            index,
            t_utc_ns: s.t_ns,
            x_m: round(point.xy.x_m, 0.1),
            y_m: round(point.xy.y_m, 0.1),
            at_q: point.at_q,
            crossing_angle_deg: point
                .crossing_angle_rad
                .filter(|a| a.is_finite())
                .map(|a| round(a.to_degrees(), 0.01)),
            radars: s
                .members
                .iter()
                .filter_map(|m| self.sites.get(m.radar_index).map(|site| site.id))
                .collect(),
            outcome: SampleOutcome::from(rejection),
        };
        if rejection.is_some() {
            self.sample_log.rejected.push(entry);
        } else {
            self.sample_log.used.push(entry);
        }
    }
}

/// Where a sample lies in the system plane, for the log.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LogPoint {
    xy: boresight_geo::PlaneXy,
    at_q: bool,
    crossing_angle_rad: Option<f64>,
}

/// A bounded, deterministic log: at most `capacity` entries spread evenly over everything
/// offered. It keeps every `stride`-th offered entry; when it is full it drops every other
/// kept entry and doubles the stride, so `entries[j]` is always the `j·stride`-th entry
/// offered, whatever the length of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecimatedLog<T> {
    pub capacity: usize,
    /// Every `stride`-th offered entry is kept.
    pub stride: u64,
    /// Entries offered so far.
    pub offered: u64,
    pub entries: Vec<T>,
}

impl<T> DecimatedLog<T> {
    /// An empty log of at most `capacity` (at least 2) entries.
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(2),
            stride: 1,
            offered: 0,
            entries: Vec::new(),
        }
    }

    pub fn push(&mut self, entry: T) {
        let k = self.offered;
        self.offered += 1;
        if !k.is_multiple_of(self.stride) {
            return;
        }
        if self.entries.len() >= self.capacity {
            let mut position = 0usize;
            self.entries.retain(|_| {
                position += 1;
                position % 2 == 1
            });
            self.stride = self.stride.saturating_mul(2);
            if !k.is_multiple_of(self.stride) {
                return;
            }
        }
        self.entries.push(entry);
    }
}

/// What became of a sample (the used samples, and [`SampleRejection`] by its name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleOutcome {
    Used,
    Unreachable,
    NoIntersection,
    Degenerate,
    LowCrossingAngle,
    ImplausibleCorrection,
    ResidualGate,
}

impl SampleOutcome {
    /// `used`, or the rejection's [`SampleRejection::name`].
    pub fn name(self) -> &'static str {
        match self {
            Self::Used => "used",
            Self::Unreachable => SampleRejection::Unreachable.name(),
            Self::NoIntersection => SampleRejection::NoIntersection.name(),
            Self::Degenerate => SampleRejection::Degenerate.name(),
            Self::LowCrossingAngle => SampleRejection::LowCrossingAngle.name(),
            Self::ImplausibleCorrection => SampleRejection::ImplausibleCorrection.name(),
            Self::ResidualGate => SampleRejection::ResidualGate.name(),
        }
    }
}

impl From<Option<SampleRejection>> for SampleOutcome {
    fn from(r: Option<SampleRejection>) -> Self {
        match r {
            None => Self::Used,
            Some(SampleRejection::Unreachable) => Self::Unreachable,
            Some(SampleRejection::NoIntersection) => Self::NoIntersection,
            Some(SampleRejection::Degenerate) => Self::Degenerate,
            Some(SampleRejection::LowCrossingAngle) => Self::LowCrossingAngle,
            Some(SampleRejection::ImplausibleCorrection) => Self::ImplausibleCorrection,
            Some(SampleRejection::ResidualGate) => Self::ResidualGate,
        }
    }
}

/// One synchronized sample in the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleLogEntry {
    /// The sample's number in formation order, from 0 (shows the decimation).
    pub index: u64,
    /// The sample's time (its reference plot's measurement time), UTC ns.
    pub t_utc_ns: i64,
    /// Where it lies in the system plane, metres (0.1 m): the reference point Q when it was
    /// computed (`at_q`), otherwise the reference plot's measured position.
    pub x_m: f64,
    pub y_m: f64,
    pub at_q: bool,
    /// Largest crossing angle of the range circles at Q, degrees (with Q only).
    pub crossing_angle_deg: Option<f64>,
    /// The radars of the sample, the reference radar first.
    pub radars: Vec<RadarId>,
    pub outcome: SampleOutcome,
}

/// Default bound of the used samples' log.
pub const SAMPLE_LOG_USED: usize = 15_000;
/// Default bound of the rejected samples' log (kept apart so that the rarer rejections are not
/// thinned out by the used samples).
pub const SAMPLE_LOG_REJECTED: usize = 5_000;

/// Samples used and rejected, each a [`DecimatedLog`], in formation order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleLog {
    pub used: DecimatedLog<SampleLogEntry>,
    pub rejected: DecimatedLog<SampleLogEntry>,
    /// Samples that could not be placed in the plane at all (not in the log).
    pub unplaced: u64,
}

impl SampleLog {
    pub fn with_capacity(used: usize, rejected: usize) -> Self {
        Self {
            used: DecimatedLog::new(used),
            rejected: DecimatedLog::new(rejected),
            unplaced: 0,
        }
    }
}

impl Default for SampleLog {
    fn default() -> Self {
        Self::with_capacity(SAMPLE_LOG_USED, SAMPLE_LOG_REJECTED)
    }
}

/// [`chi2_quantile`] by (degrees of freedom, probability), computed once: its bisection
/// costs microseconds, and the residual gate asks for the same one or two values on every
/// sample.
#[derive(Debug, Clone, Default)]
struct Chi2Cache {
    /// (dof, probability's bits, quantile).
    entries: Vec<(usize, u64, f64)>,
}

impl Chi2Cache {
    /// At most this many entries (the gate uses two); beyond, values are computed each time.
    const CAPACITY: usize = 8;

    fn quantile(&mut self, dof: usize, p: f64) -> f64 {
        if let Some(&(_, _, q)) = self
            .entries
            .iter()
            .find(|e| e.0 == dof && e.1 == p.to_bits())
        {
            return q;
        }
        let q = chi2_quantile(dof, p);
        if self.entries.len() < Self::CAPACITY {
            self.entries.push((dof, p.to_bits(), q));
        }
        q
    }
}

/// The `p` quantile of the χ² distribution with an even number of degrees of
/// freedom `dof` (the gate uses 2 and 4), by bisection on the closed-form survival
/// function S(x) = e^{−x/2} Σ_{j<dof/2} (x/2)^j / j!.
pub fn chi2_quantile(dof: usize, p: f64) -> f64 {
    let k = (dof / 2).max(1);
    let survival = |x: f64| {
        let h = 0.5 * x;
        let mut term = 1.0;
        let mut sum = 1.0;
        for j in 1..k {
            term *= h / j as f64;
            sum += term;
        }
        (-h).exp() * sum
    };
    let target = 1.0 - p;
    let (mut lo, mut hi) = (0.0, 1.0);
    while survival(hi) > target && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if survival(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Serde mirror of a [`RadarSite`] (the wire type is not serialisable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SiteRecord {
    id: RadarId,
    name: String,
    lat_deg: f64,
    lon_deg: f64,
    alt_m: f64,
    sigma_range_m: f64,
    sigma_azimuth_rad: f64,
    scan_period_s: f64,
    max_range_m: f64,
}

impl From<&RadarSite> for SiteRecord {
    fn from(s: &RadarSite) -> Self {
        Self {
            id: s.id,
            name: s.name.clone(),
            lat_deg: s.lat_deg,
            lon_deg: s.lon_deg,
            alt_m: s.alt_m,
            sigma_range_m: s.sigma_range_m,
            sigma_azimuth_rad: s.sigma_azimuth_rad,
            scan_period_s: s.scan_period_s,
            max_range_m: s.max_range_m,
        }
    }
}

impl From<SiteRecord> for RadarSite {
    fn from(s: SiteRecord) -> Self {
        Self {
            id: s.id,
            name: s.name,
            lat_deg: s.lat_deg,
            lon_deg: s.lon_deg,
            alt_m: s.alt_m,
            sigma_range_m: s.sigma_range_m,
            sigma_azimuth_rad: s.sigma_azimuth_rad,
            scan_period_s: s.scan_period_s,
            max_range_m: s.max_range_m,
        }
    }
}

/// Version of the persisted state's layout.
pub const STATE_FORMAT: u32 = 1;

/// The persisted form of a [`Calibrator`]: everything that is not derived from
/// the sites, the origin and the configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CalibratorState {
    format: u32,
    config: CalibratorConfig,
    sites: Vec<SiteRecord>,
    origin: [f64; 3],
    order_last: Vec<Option<(i64, u64)>>,
    order_gaps: Vec<u64>,
    sync: Synchronizer,
    running_mean: RunningMeanEstimator,
    weighted: WeightedEstimator,
    crlb: CrlbAccumulator,
    /// Only while the joint estimator is selected (absent from the states of the others).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    joint: Option<JointEstimator>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    joint_crlb: Option<JointCrlbAccumulator>,
    samples_rejected: Vec<u64>,
    last_sample_ns: Option<i64>,
    stats: CalibratorStats,
}

impl From<Calibrator> for CalibratorState {
    fn from(c: Calibrator) -> Self {
        Self {
            format: STATE_FORMAT,
            sites: c.sites.iter().map(SiteRecord::from).collect(),
            origin: [c.origin.lat_deg, c.origin.lon_deg, c.origin.alt_m],
            order_gaps: c.stats.plots_lost.clone(),
            order_last: c.order_last,
            config: c.config,
            sync: c.sync,
            running_mean: c.running_mean,
            weighted: c.weighted,
            crlb: c.crlb,
            joint: c.joint,
            joint_crlb: c.joint_crlb,
            samples_rejected: c.samples_rejected,
            last_sample_ns: c.last_sample_ns,
            stats: c.stats,
        }
    }
}

impl TryFrom<CalibratorState> for Calibrator {
    type Error = StateError;
    fn try_from(s: CalibratorState) -> Result<Self, StateError> {
        if s.format != STATE_FORMAT {
            return Err(StateError::Format {
                found: s.format,
                supported: STATE_FORMAT,
            });
        }
        let origin = SystemOrigin {
            lat_deg: s.origin[0],
            lon_deg: s.origin[1],
            alt_m: s.origin[2],
        };
        let sites: Vec<RadarSite> = s.sites.into_iter().map(RadarSite::from).collect();
        let mut c = Calibrator::new(sites, origin, s.config)?;
        let n = c.sites.len();
        if s.order_last.len() != n
            || s.order_gaps.len() != n
            || s.samples_rejected.len() != n
            || s.stats.plots_lost.len() != n
            || !s.running_mean.is_consistent(n)
            || !s.weighted.is_consistent(n)
            || !s.crlb.is_consistent(n)
            || !s.joint.as_ref().is_none_or(|j| j.is_consistent(n))
            || !s.joint_crlb.as_ref().is_none_or(|b| b.is_consistent(n))
            || !s.sync.is_consistent(n)
        {
            return Err(StateError::Inconsistent(
                "per-radar arrays do not match the sites",
            ));
        }
        // The order state must resume a plot check (each radar's last plot, in radar order).
        PlotOrderCheck::resume(&c.radar_set, &s.order_last, &s.order_gaps)
            .map_err(|_| StateError::Inconsistent("order state"))?;
        c.order_last = s.order_last;
        c.sync = s.sync;
        c.running_mean = s.running_mean;
        c.weighted = s.weighted;
        c.crlb = s.crlb;
        // A state written by the joint estimator restores it; `resume` then decides by the
        // configuration it continues under.
        if s.joint.is_some() {
            c.joint = s.joint;
            c.joint_crlb = s.joint_crlb;
        }
        c.samples_rejected = s.samples_rejected;
        c.last_sample_ns = s.last_sample_ns;
        c.stats = s.stats;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimated_log_keeps_evenly_spaced_entries_within_its_bound() {
        let mut log = DecimatedLog::new(8);
        for k in 0..100u64 {
            log.push(k);
            assert!(log.entries.len() <= 8);
            // entries[j] is the j·stride-th offered entry.
            assert!(log
                .entries
                .iter()
                .enumerate()
                .all(|(j, &e)| e == j as u64 * log.stride));
        }
        assert_eq!((log.offered, log.stride), (100, 16));
        assert_eq!(log.entries, vec![0, 16, 32, 48, 64, 80, 96]);
    }

    #[test]
    fn chi2_quantiles_match_tables() {
        assert!((chi2_quantile(2, 0.99) - 9.2103).abs() < 1e-3);
        assert!((chi2_quantile(2, 0.999) - 13.8155).abs() < 1e-3);
        assert!((chi2_quantile(4, 0.999) - 18.4668).abs() < 1e-3);
    }
}
