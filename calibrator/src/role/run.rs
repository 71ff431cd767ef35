//! The calibrator role's process shell around [`Calibrator`]: plots of all
//! radars, each checked once by the intake's [`PlotCheck`] (resumed with the
//! engine's state after a restart), in measurement-time order behind the
//! per-radar watermarks (so the result is identical on every run of a scenario
//! and seed), a correction
//! table published at a configured period of measurement time and whenever
//! an estimate moves by more than a fraction of its σ, on a service whose
//! history gives a late-joining subscriber the current table at once; the
//! engine's whole state persisted in a private directory, atomically and durably
//! (temporary file + fsync + rename + fsync of the directory), at start (so an
//! unwritable path fails at once) and at every publication (a failed write is
//! logged, counted and retried; the corrections go on), and resumed from on a
//! restart only when asked (`resume`), never silently.

use crate::engine::{DecimatedLog, SampleLog};
use crate::{Calibrator, CalibratorConfig, StateError};
use boresight_lifecycle::{PrivateDir, PrivateDirError};
use boresight_wire::consumer::{Delivery, IntakeEnd, IntakeStats, PlotIntake, PlotSink};
use boresight_wire::services::{
    CorrectionPublisher, Notifier, ServiceError, Services, CORRECTIONS_SERVICE,
};
use boresight_wire::{
    monotonic_ns, Correction, CorrectionHeader, Plot, PlotCheck, RadarSet, RadarSite, SystemOrigin,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What one calibrator process does.
#[derive(Debug, Clone)]
pub struct CalibratorRoleConfig {
    pub prefix: String,
    pub sites: Vec<RadarSite>,
    pub origin: SystemOrigin,
    pub engine: CalibratorConfig,
    /// Where the state is persisted, a file in a private directory ([`PrivateDir`]: created
    /// 0700 when missing; a symlink, another user's or an open directory is refused).
    pub state_path: Option<PathBuf>,
    /// Continue from a state found at `state_path`. Without it a state found there (a killed
    /// run's, or an earlier run's) is an error at start: it is never resumed silently.
    pub resume: bool,
    /// With `resume`: the publishers start new streams (a new run of the pipeline, the
    /// state kept across runs): the estimates continue, the plots' order check starts
    /// afresh. Without it a resume continues the streams (a calibrator restarted mid-run).
    pub new_streams: bool,
    /// Publish at least this often, in measurement time.
    pub publish_period_s: f64,
    /// Publish also when an estimate moved by more than this fraction of its σ ...
    pub publish_sigma_fraction: f64,
    /// ... but not more often than this, in measurement time.
    pub min_publish_interval_s: f64,
    /// A silent radar holds the others back at most this long (wall time).
    pub max_wait: Duration,
}

impl CalibratorRoleConfig {
    pub fn new(prefix: &str, sites: Vec<RadarSite>, origin: SystemOrigin) -> Self {
        Self {
            prefix: prefix.to_string(),
            sites,
            origin,
            engine: CalibratorConfig::default(),
            state_path: None,
            resume: false,
            new_streams: false,
            publish_period_s: 10.0,
            publish_sigma_fraction: 0.5,
            min_publish_interval_s: 1.0,
            max_wait: Duration::from_secs(10),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CalibratorRoleError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error(transparent)]
    Config(#[from] crate::ConfigError),
    #[error("cannot resume from {path}: {source}")]
    Resume { path: String, source: StateError },
    #[error("cannot read state {path}: {cause}")]
    ReadState { path: String, cause: String },
    #[error("cannot persist state to {path}: {cause}")]
    Persist { path: String, cause: String },
    #[error("the calibrator state {path} cannot be used: {cause}")]
    StateDir {
        path: String,
        cause: PrivateDirError,
    },
    #[error("a calibrator state exists at {path} (epoch {epoch}, from an earlier or a killed run); pass --resume to continue from it (or set [calibrator] state_dir), or remove it to start afresh")]
    StaleState { path: String, epoch: u64 },
    #[error("cannot publish corrections: {0}")]
    Publish(String),
}

/// One radar's result, as the demo report gives it (degrees; bias = −correction).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateReport {
    pub id: u16,
    /// The configured estimator's bias estimate and σ.
    pub estimated_azimuth_bias_deg: f64,
    /// None: unknown (unobservable).
    pub estimated_sigma_deg: Option<f64>,
    pub crlb_sigma_deg: Option<f64>,
    pub estimator: String,
    pub weighted_bias_deg: f64,
    pub weighted_sigma_deg: Option<f64>,
    pub running_mean_bias_deg: f64,
    pub running_mean_sigma_deg: Option<f64>,
    pub samples: u64,
    pub samples_rejected: u64,
    /// The selected estimator's state; `model_mismatch` when the joint estimator's window
    /// does not fit its model.
    pub state: String,
    /// The joint estimator's other parameters (all null with another estimator).
    #[serde(flatten)]
    pub joint: JointParametersReport,
}

/// A radar's joint-estimator parameters besides the azimuth, as the reports give them (bias
/// convention measured − true; the time offset relative to the mean over the radars). Each is
/// `None` when the joint estimator is not selected, the parameter is not estimated (fixed by
/// the configuration) or it is unobservable.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointParametersReport {
    pub estimated_range_bias_m: Option<f64>,
    pub estimated_range_sigma_m: Option<f64>,
    pub estimated_range_gain_ppm: Option<f64>,
    pub estimated_range_gain_sigma_ppm: Option<f64>,
    pub estimated_time_bias_s: Option<f64>,
    pub estimated_time_sigma_s: Option<f64>,
    /// √CRLB of the joint model's range offset, range gain and time offset for the samples
    /// used (each `None` when the parameter is not estimated or the bound is not finite).
    pub crlb_range_sigma_m: Option<f64>,
    /// Absent from reports written before it was added (read as `None`).
    #[serde(default)]
    pub crlb_range_gain_sigma_ppm: Option<f64>,
    pub crlb_time_sigma_s: Option<f64>,
}

impl JointParametersReport {
    /// From the engine's estimate of one radar (all `None` unless the joint estimator ran).
    pub fn of(e: &crate::RadarEstimate) -> Self {
        use crate::estimator::{JointParameter, JointParameterKind};
        let Some(j) = &e.joint else {
            return Self::default();
        };
        let known = |p: &JointParameter| {
            p.estimated && p.observable && p.value.is_finite() && p.sigma.is_finite()
        };
        let value = |p: &JointParameter| known(p).then_some(p.value);
        let sigma = |p: &JointParameter| known(p).then_some(p.sigma);
        let bound = |k: JointParameterKind| {
            e.joint_crlb
                .and_then(|c| c[k.slot()])
                .filter(|b| b.is_finite())
        };
        Self {
            estimated_range_bias_m: value(&j.range_offset_m),
            estimated_range_sigma_m: sigma(&j.range_offset_m),
            estimated_range_gain_ppm: value(&j.range_gain_ppm),
            estimated_range_gain_sigma_ppm: sigma(&j.range_gain_ppm),
            estimated_time_bias_s: value(&j.time_offset_s),
            estimated_time_sigma_s: sigma(&j.time_offset_s),
            crlb_range_sigma_m: j
                .range_offset_m
                .estimated
                .then(|| bound(JointParameterKind::RangeOffset))
                .flatten(),
            crlb_range_gain_sigma_ppm: j
                .range_gain_ppm
                .estimated
                .then(|| bound(JointParameterKind::RangeGain))
                .flatten(),
            crlb_time_sigma_s: j
                .time_offset_s
                .estimated
                .then(|| bound(JointParameterKind::TimeOffset))
                .flatten(),
        }
    }
}

/// What the calibrator reports when it ends.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CalibratorReport {
    pub ended: String,
    pub resumed: bool,
    /// The state file, when the state is persisted.
    #[serde(default)]
    pub state_path: Option<String>,
    /// Writes of the state that failed (each logged, and retried at the next publication;
    /// the corrections keep being published meanwhile).
    #[serde(default)]
    pub state_write_failures: u64,
    /// The last failed write's error, when one failed.
    #[serde(default)]
    pub state_last_error: Option<String>,
    /// Per radar (id, samples used) when the process started: non-zero after a resume.
    pub samples_at_start: Vec<(u16, u64)>,
    pub epochs_published: u64,
    pub last_epoch: u64,
    pub radars: Vec<EstimateReport>,
    pub plots_received: u64,
    pub plots_accepted: u64,
    pub plots_rejected: u64,
    pub plots_rejected_by_reason: Vec<(String, u64)>,
    pub plots_published_by_radars: u64,
    pub lost: u64,
    pub samples_used: u64,
    pub samples_rejected_by_reason: Vec<(String, u64)>,
    pub rules: Vec<(String, u64)>,
    /// FNV-1a digest of the plot stream as delivered (radar, sequence, time, range, azimuth):
    /// equal on every run of a scenario and seed.
    pub delivery_digest: String,
    /// Plots delivered older than a plot delivered before them (0 behind the watermarks).
    pub out_of_order: u64,
    pub wall_s: f64,
    /// At every publication of this process (not before a resume): the measurement time and,
    /// per radar, both estimators and the bound; at most [`ESTIMATE_HISTORY_CAPACITY`]
    /// publications, evenly thinned beyond that.
    #[serde(default)]
    pub estimate_history: Vec<EstimateHistoryEntry>,
    /// The engine's bounded log of the samples used and rejected ([`SampleLog`]).
    #[serde(default)]
    pub sample_log: SampleLog,
}

/// Publications kept in [`CalibratorReport::estimate_history`].
pub const ESTIMATE_HISTORY_CAPACITY: usize = 10_000;

/// One radar at one publication (degrees; bias = −correction). `None` where the value is not
/// known (no samples, unobservable, an infinite σ). The fields added with the joint estimator
/// (the selected estimator's azimuth and the joint parameters) read as `None` from a report
/// written before them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatePoint {
    pub id: u16,
    pub running_mean_bias_deg: Option<f64>,
    pub running_mean_sigma_deg: Option<f64>,
    pub weighted_bias_deg: Option<f64>,
    pub weighted_sigma_deg: Option<f64>,
    /// The bound of the selected estimator's model (the joint bound's azimuth with `joint`).
    pub crlb_sigma_deg: Option<f64>,
    /// The selected (published) estimator's azimuth bias and σ.
    #[serde(default)]
    pub estimated_azimuth_bias_deg: Option<f64>,
    #[serde(default)]
    pub estimated_sigma_deg: Option<f64>,
    /// The joint estimator's range and time parameters and their bounds, as
    /// [`EstimateReport`] gives them at the end.
    #[serde(flatten)]
    pub joint: JointParametersReport,
    /// Samples the published estimator used for this radar.
    pub samples: u64,
    /// As [`EstimateReport::state`] (`model_mismatch` included).
    pub state: String,
}

/// The estimates at one publication.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateHistoryEntry {
    /// The engine's clock (newest measurement time), UTC ns.
    pub t_utc_ns: i64,
    pub epoch: u64,
    pub radars: Vec<EstimatePoint>,
}

impl EstimateHistoryEntry {
    /// The engine's current estimates, as published at `epoch`.
    pub fn of(engine: &Calibrator, epoch: u64) -> Self {
        let finite = |v: f64| v.is_finite().then_some(v);
        let bias = |e: &crate::BiasEstimate| {
            (e.observable && e.samples > 0)
                .then(|| -e.correction_rad.to_degrees())
                .and_then(finite)
        };
        let sigma = |e: &crate::BiasEstimate| finite(e.sigma_rad.to_degrees());
        Self {
            t_utc_ns: engine.now_utc_ns(),
            epoch,
            radars: engine
                .estimates()
                .iter()
                .map(|e| EstimatePoint {
                    id: e.radar_id,
                    running_mean_bias_deg: bias(&e.running_mean),
                    running_mean_sigma_deg: sigma(&e.running_mean),
                    weighted_bias_deg: bias(&e.weighted),
                    weighted_sigma_deg: sigma(&e.weighted),
                    crlb_sigma_deg: e.crlb_sigma_rad.map(f64::to_degrees).and_then(finite),
                    estimated_azimuth_bias_deg: bias(e.selected_estimate()),
                    estimated_sigma_deg: sigma(e.selected_estimate()),
                    joint: JointParametersReport::of(e),
                    samples: e.samples_used,
                    state: report_state(e).into(),
                })
                .collect(),
        }
    }
}

struct Shell {
    engine: Calibrator,
    publisher: CorrectionPublisher,
    notifier: Notifier,
    state: Option<StateFile>,
    epoch: u64,
    epochs_published: u64,
    last_published_utc_ns: Option<i64>,
    last_table: Vec<Correction>,
    period_ns: i64,
    min_interval_ns: i64,
    sigma_fraction: f64,
    failure: Option<CalibratorRoleError>,
    digest: u64,
    newest_delivered_utc_ns: i64,
    out_of_order: u64,
    history: DecimatedLog<EstimateHistoryEntry>,
}

impl Shell {
    fn due(&self) -> bool {
        let now = self.engine.now_utc_ns();
        let Some(last) = self.last_published_utc_ns else {
            return self.engine.last_sample_utc_ns().is_some();
        };
        if now - last >= self.period_ns {
            return true;
        }
        if now - last < self.min_interval_ns {
            return false;
        }
        let table = self.engine.corrections(self.epoch + 1);
        table.iter().zip(&self.last_table).any(|(new, old)| {
            new.state != old.state
                || (new.azimuth_correction_rad - old.azimuth_correction_rad).abs()
                    > self.sigma_fraction * old.azimuth_sigma_rad.min(new.azimuth_sigma_rad)
        })
    }

    fn publish(&mut self) -> Result<(), CalibratorRoleError> {
        self.epoch += 1;
        let table = self.engine.corrections(self.epoch);
        let mut sample = self
            .publisher
            .loan_slice_uninit(table.len())
            .map_err(|e| CalibratorRoleError::Publish(format!("{e:?}")))?;
        *sample.user_header_mut() =
            CorrectionHeader::new(self.epoch, monotonic_ns(), table.len() as u32);
        let sample = sample.write_from_fn(|i| table[i]);
        sample
            .send()
            .map_err(|e| CalibratorRoleError::Publish(format!("{e:?}")))?;
        self.notifier
            .notify()
            .map_err(|e| CalibratorRoleError::Publish(format!("notify: {e:?}")))?;
        self.epochs_published += 1;
        self.history
            .push(EstimateHistoryEntry::of(&self.engine, self.epoch));
        self.last_published_utc_ns = Some(self.engine.now_utc_ns());
        self.last_table = table;
        if let Some(state) = &mut self.state {
            state.persist(&self.engine, self.epoch);
        }
        Ok(())
    }
}

/// The persisted state's file in its private directory, and the count of failed writes.
struct StateFile {
    path: PathBuf,
    dir_path: PathBuf,
    name: String,
    /// `None` after a failed write: reopened (and checked again) at the next attempt.
    dir: Option<PrivateDir>,
    failures: u64,
    last_error: Option<String>,
    failing: bool,
}

impl StateFile {
    /// The state file at `path` (its directory opened, or created private).
    fn open(path: &Path) -> Result<Self, CalibratorRoleError> {
        let shown = path.display().to_string();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| CalibratorRoleError::ReadState {
                path: shown.clone(),
                cause: "not a file name".into(),
            })?
            .to_string();
        let dir_path = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let dir = PrivateDir::open_or_create(&dir_path).map_err(|source| {
            CalibratorRoleError::StateDir {
                path: shown,
                cause: source,
            }
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            dir_path,
            name,
            dir: Some(dir),
            failures: 0,
            last_error: None,
            failing: false,
        })
    }

    fn read(&self) -> Result<Option<Vec<u8>>, CalibratorRoleError> {
        let Some(dir) = &self.dir else {
            return Ok(None);
        };
        dir.read(&self.name)
            .map_err(|source| CalibratorRoleError::StateDir {
                path: self.path.display().to_string(),
                cause: source,
            })
    }

    /// Writes the state at once; an error is returned (the start fails on it).
    fn write_now(&mut self, engine: &Calibrator, epoch: u64) -> Result<(), CalibratorRoleError> {
        let text = state_text(engine, epoch).map_err(|cause| CalibratorRoleError::Persist {
            path: self.path.display().to_string(),
            cause,
        })?;
        let dir = match self.dir.take() {
            Some(d) => d,
            None => PrivateDir::open_or_create(&self.dir_path).map_err(|source| {
                CalibratorRoleError::StateDir {
                    path: self.path.display().to_string(),
                    cause: source,
                }
            })?,
        };
        let written = dir.write_atomic(&self.name, text.as_bytes());
        match written {
            Ok(()) => {
                self.dir = Some(dir);
                Ok(())
            }
            Err(source) => Err(CalibratorRoleError::StateDir {
                path: self.path.display().to_string(),
                cause: source,
            }),
        }
    }

    /// A failed write never stops the corrections. It is logged (once per
    /// run of failures, and when writes work again), counted, and retried at the next
    /// publication with the directory opened and checked anew.
    fn persist(&mut self, engine: &Calibrator, epoch: u64) {
        match self.write_now(engine, epoch) {
            Ok(()) => {
                if self.failing {
                    tracing::info!(
                        "the state is written to {} again (after {} failed writes)",
                        self.path.display(),
                        self.failures
                    );
                }
                self.failing = false;
            }
            Err(e) => {
                self.failures += 1;
                if !self.failing {
                    tracing::error!("{e}; the corrections are still published, the write is retried at each publication");
                }
                self.failing = true;
                self.last_error = Some(e.to_string());
            }
        }
    }
}

impl PlotSink for Shell {
    fn flush(&mut self) {
        // Late joiners (an integrator or a radar restarted) get the current table now.
        if let Err(e) = boresight_wire::services::serve_late_joiners(&self.publisher) {
            self.failure
                .get_or_insert(CalibratorRoleError::Publish(e.to_string()));
        }
    }

    fn plots(&mut self, plots: &[Plot]) {
        for p in plots {
            if p.measured_utc_ns < self.newest_delivered_utc_ns {
                self.out_of_order += 1;
            }
            self.newest_delivered_utc_ns = self.newest_delivered_utc_ns.max(p.measured_utc_ns);
            for v in [
                u64::from(p.radar_id),
                p.sequence,
                p.measured_utc_ns as u64,
                p.slant_range_m.to_bits(),
                p.azimuth_rad.to_bits(),
            ] {
                self.digest = (self.digest ^ v).wrapping_mul(0x0000_0100_0000_01b3);
            }
            // Checked by the intake; the engine knows every radar the intake accepts.
            let _ = self.engine.process_plot(p);
        }
        if self.failure.is_none() && self.due() {
            if let Err(e) = self.publish() {
                self.failure = Some(e);
            }
        }
    }
}

/// The persisted file: the engine's state and the last epoch.
#[derive(Serialize, Deserialize)]
struct Persisted {
    epoch: u64,
    engine: serde_json::Value,
}

/// The persisted file's text: the engine's state and the epoch.
fn state_text(engine: &Calibrator, epoch: u64) -> Result<String, String> {
    let engine_json = engine.to_state_json().map_err(|e| e.to_string())?;
    let value: serde_json::Value = serde_json::from_str(&engine_json).map_err(|e| e.to_string())?;
    serde_json::to_string(&Persisted {
        epoch,
        engine: value,
    })
    .map_err(|e| e.to_string())
}

/// The engine to start with: a new one, or (with `resume`) the persisted one. A state found
/// without `resume` is refused ([`CalibratorRoleError::StaleState`]), never taken silently.
fn load(
    cfg: &CalibratorRoleConfig,
    state: Option<&StateFile>,
) -> Result<(Calibrator, u64, bool), CalibratorRoleError> {
    if let Some(state) = state {
        if let Some(bytes) = state.read()? {
            let shown = state.path.display().to_string();
            let persisted: Persisted =
                serde_json::from_slice(&bytes).map_err(|e| CalibratorRoleError::Resume {
                    path: shown.clone(),
                    source: StateError::Parse(e),
                })?;
            if !cfg.resume {
                return Err(CalibratorRoleError::StaleState {
                    path: shown,
                    epoch: persisted.epoch,
                });
            }
            let engine = Calibrator::resume(
                cfg.sites.clone(),
                cfg.origin,
                cfg.engine.clone(),
                &persisted.engine.to_string(),
            )
            .map_err(|source| CalibratorRoleError::Resume {
                path: shown.clone(),
                source,
            })?;
            tracing::info!(
                "resuming from the state at {shown} (epoch {})",
                persisted.epoch
            );
            return Ok((engine, persisted.epoch, true));
        }
        if cfg.resume {
            tracing::info!("no state at {} yet; starting afresh", state.path.display());
        }
    }
    Ok((
        Calibrator::new(cfg.sites.clone(), cfg.origin, cfg.engine.clone())?,
        0,
        false,
    ))
}

/// Runs the calibrator until every radar's stream ended, or SIGINT/SIGTERM.
pub fn run(cfg: &CalibratorRoleConfig) -> Result<CalibratorReport, CalibratorRoleError> {
    let started = Instant::now();
    let mut state = cfg.state_path.as_deref().map(StateFile::open).transpose()?;
    let (engine, epoch, resumed) = load(cfg, state.as_ref())?;
    // An unwritable state path fails here, at start, not at the first publication.
    if let Some(state) = &mut state {
        state.write_now(&engine, epoch)?;
    }
    let samples_at_start: Vec<(u16, u64)> = engine
        .estimates()
        .iter()
        .map(|e| (e.radar_id, e.samples_used))
        .collect();
    let services = Services::open(&cfg.prefix, "calibrator")?;
    // After a restart the check goes on where the persisted engine's input stopped; in a
    // new run (new streams) it starts afresh.
    let check = if cfg.new_streams {
        Ok(PlotCheck::new(RadarSet::new(
            cfg.sites.iter().map(|s| s.id),
        )))
    } else {
        engine.plot_check()
    };
    let check = check.map_err(|source| CalibratorRoleError::Resume {
        path: cfg
            .state_path
            .as_deref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        source,
    })?;
    let mut intake = PlotIntake::with_check(
        &services,
        check,
        Delivery::Deterministic {
            max_wait: cfg.max_wait,
        },
    )?;
    let publisher = services.correction_publisher()?;
    let notifier = services.notifier(&services.corrections_event, CORRECTIONS_SERVICE)?;
    let mut shell = Shell {
        last_table: engine.corrections(epoch),
        engine,
        publisher,
        notifier,
        state,
        epoch,
        epochs_published: 0,
        last_published_utc_ns: None,
        period_ns: (cfg.publish_period_s * 1e9) as i64,
        min_interval_ns: (cfg.min_publish_interval_s * 1e9) as i64,
        sigma_fraction: cfg.publish_sigma_fraction,
        failure: None,
        digest: 0xcbf2_9ce4_8422_2325,
        newest_delivered_utc_ns: i64::MIN,
        out_of_order: 0,
        history: DecimatedLog::new(ESTIMATE_HISTORY_CAPACITY),
    };
    let end = intake.run(&mut shell)?;
    if let Some(e) = shell.failure.take() {
        return Err(e);
    }
    if end == IntakeEnd::AllStreamsEnded {
        shell.engine.flush();
    }
    shell.publish()?;
    let mut r = report(
        &shell,
        &intake.stats(),
        end,
        resumed,
        started.elapsed().as_secs_f64(),
    );
    r.samples_at_start = samples_at_start;
    Ok(r)
}

fn report(
    shell: &Shell,
    intake: &IntakeStats,
    end: IntakeEnd,
    resumed: bool,
    wall_s: f64,
) -> CalibratorReport {
    let stats = shell.engine.stats();
    let radars = estimate_reports(&shell.engine);
    let own = |v: Vec<(&'static str, u64)>| {
        v.into_iter()
            .map(|(k, n)| (k.to_string(), n))
            .collect::<Vec<_>>()
    };
    CalibratorReport {
        ended: match end {
            IntakeEnd::AllStreamsEnded => "all_streams_ended".into(),
            IntakeEnd::Terminated => "terminated".into(),
        },
        resumed,
        state_path: shell.state.as_ref().map(|s| s.path.display().to_string()),
        state_write_failures: shell.state.as_ref().map_or(0, |s| s.failures),
        state_last_error: shell.state.as_ref().and_then(|s| s.last_error.clone()),
        samples_at_start: Vec::new(),
        epochs_published: shell.epochs_published,
        last_epoch: shell.epoch,
        radars,
        plots_received: intake.plots_received,
        plots_accepted: stats.plots_accepted,
        plots_rejected: intake.rejected_total(),
        plots_rejected_by_reason: own(intake.rejected_by_reason()),
        plots_published_by_radars: intake.published_total(),
        lost: intake.lost(),
        samples_used: shell
            .engine
            .estimates()
            .iter()
            .map(|e| e.samples_used)
            .max()
            .unwrap_or(0),
        samples_rejected_by_reason: own(stats.sample_rejection_counts())
            .into_iter()
            .filter(|(_, n)| *n > 0)
            .collect(),
        rules: own(stats.rule_counts()),
        delivery_digest: format!("{:016x}", shell.digest),
        out_of_order: shell.out_of_order,
        wall_s,
        estimate_history: shell.history.entries.clone(),
        sample_log: shell.engine.sample_log().clone(),
    }
}

/// The state string of a radar: the published state, or `model_mismatch` when the joint
/// estimator's consistency test rejects its model (the state alone would hide it).
fn report_state(e: &crate::RadarEstimate) -> &'static str {
    match &e.joint {
        Some(j) if j.state == crate::JointState::ModelMismatch => j.state.name(),
        _ => e.state.name(),
    }
}

/// Per radar, the report's row for the engine's current estimates (as [`run`] reports them).
pub fn estimate_reports(engine: &Calibrator) -> Vec<EstimateReport> {
    let deg = f64::to_degrees;
    engine
        .estimates()
        .iter()
        .map(|e| {
            let sel = e.selected_estimate();
            EstimateReport {
                id: e.radar_id,
                estimated_azimuth_bias_deg: -deg(sel.correction_rad),
                estimated_sigma_deg: sel.sigma_rad.is_finite().then(|| deg(sel.sigma_rad)),
                crlb_sigma_deg: e.crlb_sigma_rad.map(deg),
                estimator: e.selected.name().into(),
                weighted_bias_deg: -deg(e.weighted.correction_rad),
                weighted_sigma_deg: e
                    .weighted
                    .sigma_rad
                    .is_finite()
                    .then(|| deg(e.weighted.sigma_rad)),
                running_mean_bias_deg: -deg(e.running_mean.correction_rad),
                running_mean_sigma_deg: e
                    .running_mean
                    .sigma_rad
                    .is_finite()
                    .then(|| deg(e.running_mean.sigma_rad)),
                samples: e.samples_used,
                samples_rejected: e.samples_rejected,
                state: report_state(e).into(),
                joint: JointParametersReport::of(e),
            }
        })
        .collect()
}

/// The calibrator role without a process or shared memory (tests, reports of recorded data):
/// the engine of `cfg` fed `plots` in the order given (global measurement-time order, as the
/// role's watermarks deliver them), each through the intake's [`PlotCheck`] first, publishing
/// on the role's schedule (the period, the σ fraction and the minimum interval of `cfg`, in
/// measurement time), and the report the process would print. Nothing is persisted; the
/// intake's counters (loss, rejections at the wire) are those of the check.
pub fn replay(
    cfg: &CalibratorRoleConfig,
    plots: &[Plot],
) -> Result<CalibratorReport, CalibratorRoleError> {
    let started = Instant::now();
    let mut engine = Calibrator::new(cfg.sites.clone(), cfg.origin, cfg.engine.clone())?;
    let mut check = PlotCheck::new(RadarSet::new(cfg.sites.iter().map(|s| s.id)));
    let period_ns = (cfg.publish_period_s * 1e9) as i64;
    let min_interval_ns = (cfg.min_publish_interval_s * 1e9) as i64;
    let mut epoch = 0u64;
    let mut last_table = engine.corrections(epoch);
    let mut last_published: Option<i64> = None;
    let mut history = DecimatedLog::new(ESTIMATE_HISTORY_CAPACITY);
    let mut digest: u64 = 0xcbf2_9ce4_8422_2325;
    let mut newest = i64::MIN;
    let mut out_of_order = 0u64;
    // The role's rule (`Shell::due`), on the engine alone.
    let due = |engine: &Calibrator, epoch: u64, last: Option<i64>, last_table: &[Correction]| {
        let now = engine.now_utc_ns();
        let Some(last) = last else {
            return engine.last_sample_utc_ns().is_some();
        };
        if now - last >= period_ns {
            return true;
        }
        if now - last < min_interval_ns {
            return false;
        }
        engine
            .corrections(epoch + 1)
            .iter()
            .zip(last_table)
            .any(|(new, old)| {
                new.state != old.state
                    || (new.azimuth_correction_rad - old.azimuth_correction_rad).abs()
                        > cfg.publish_sigma_fraction
                            * old.azimuth_sigma_rad.min(new.azimuth_sigma_rad)
            })
    };
    for p in plots {
        if p.measured_utc_ns < newest {
            out_of_order += 1;
        }
        newest = newest.max(p.measured_utc_ns);
        for v in [
            u64::from(p.radar_id),
            p.sequence,
            p.measured_utc_ns as u64,
            p.slant_range_m.to_bits(),
            p.azimuth_rad.to_bits(),
        ] {
            digest = (digest ^ v).wrapping_mul(0x0000_0100_0000_01b3);
        }
        if check.check(p).is_ok() {
            let _ = engine.process_plot(p);
        }
        if due(&engine, epoch, last_published, &last_table) {
            epoch += 1;
            last_table = engine.corrections(epoch);
            history.push(EstimateHistoryEntry::of(&engine, epoch));
            last_published = Some(engine.now_utc_ns());
        }
    }
    engine.flush();
    epoch += 1;
    history.push(EstimateHistoryEntry::of(&engine, epoch));
    let stats = engine.stats();
    let own = |v: Vec<(&'static str, u64)>| {
        v.into_iter()
            .map(|(k, n)| (k.to_string(), n))
            .collect::<Vec<_>>()
    };
    let radars = estimate_reports(&engine);
    Ok(CalibratorReport {
        ended: "all_streams_ended".into(),
        resumed: false,
        state_path: None,
        state_write_failures: 0,
        state_last_error: None,
        samples_at_start: Vec::new(),
        epochs_published: epoch,
        last_epoch: epoch,
        samples_used: radars.iter().map(|e| e.samples).max().unwrap_or(0),
        radars,
        plots_received: check.accepted + check.rejected_total(),
        plots_accepted: stats.plots_accepted,
        plots_rejected: check.rejected_total(),
        plots_rejected_by_reason: own(check.rejected_by_reason()),
        plots_published_by_radars: plots.len() as u64,
        lost: stats.plots_lost.iter().sum(),
        samples_rejected_by_reason: own(stats.sample_rejection_counts())
            .into_iter()
            .filter(|(_, n)| *n > 0)
            .collect(),
        rules: own(stats.rule_counts()),
        delivery_digest: format!("{digest:016x}"),
        out_of_order,
        wall_s: started.elapsed().as_secs_f64(),
        estimate_history: history.entries,
        sample_log: engine.sample_log().clone(),
    })
}
