//! `boresight bench fusion`: the outside comparison (docs/accuracy.md, "Outside comparison:
//! Stone Soup's GNN"). The same plots through boresight's tracker and through Stone Soup's
//! GNN tracker (`tests/python/stonesoup_gnn.py`, run by the test environment's Python), both
//! scored by one evaluator, both timed over their tracking loop alone.
//!
//! The measurement stream both trackers get:
//!
//! 1. the plots, checked once ([`PlotCheck`], as a process's intake does);
//! 2. the corrections: the calibration engine runs over the same plots in the same order, and
//!    the table a plot is corrected with is the engine's table as of the last whole
//!    `correction_period_s` of measurement time before it (the role publishes on such a
//!    schedule; M7a);
//! 3. boresight's tracker gets each plot as a one-plot batch with that table; Stone Soup gets
//!    the same plot corrected by the same corrector and placed in the system plane by the
//!    same measurement model (position z and covariance R_xy, [`crate::fusion`]'s
//!    [`plane_measurement`]), one detection per tracker step, in the same order. A plot the
//!    model cannot place is left out of both (boresight counts it `unmeasurable`).
//!
//! Plots per second = plots fed / wall time of the tracking loop (boresight: the
//! `process_batch` calls, including the correction and the WGS-84 placement of every plot;
//! Stone Soup: its loop over ready-made detections), same machine, same run.

use anyhow::{bail, Context as _};
use boresight_calibrator::{Calibrator, CalibratorConfig};
use boresight_geo::Stereographic;
use boresight_integrator::corrector::Corrector;
use boresight_integrator::measurement::{
    MeasurementModel, SiteModel, StereographicMeasurementModel,
};
use boresight_integrator::{CorrectionTable, FusionMetrics, GateConfig, Tracker, TrackerConfig};
use boresight_scenario::Scenario;
use boresight_wire::{Plot, PlotCheck, RadarSet, Target, TargetStatus};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{BufRead as _, Write as _};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The Stone Soup tracker script, embedded so that the binary runs it from anywhere.
pub const STONESOUP_SCRIPT: &str = include_str!("../../tests/python/stonesoup_gnn.py");
/// The interchange format's name (first line of the measurement file).
const FORMAT: &str = "boresight-plane-measurements/1";

/// Stone Soup's tracker: a constant-velocity Kalman filter, a Mahalanobis gate, GNN and
/// M-of-N initiation (the script's documentation has the components).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StoneSoupConfig {
    /// White-acceleration PSD of each axis' ConstantVelocity model, m²/s³.
    pub accel_psd_m2_per_s3: f64,
    /// The gate: Mahalanobis distance (√ of the χ²₂ quantile of boresight's gate probability).
    pub gate_mahalanobis: f64,
    /// σ of the unknown velocity of a track started from one detection, m/s (boresight's).
    pub initial_velocity_sigma_mps: f64,
    /// Updates a holding track needs to be confirmed (M).
    pub min_points: u32,
    /// A holding track without an update this long is dropped, s.
    pub holding_time_s: f64,
    /// A confirmed track without an update this long is deleted, s.
    pub delete_time_s: f64,
}

impl StoneSoupConfig {
    /// Stone Soup set up as boresight is where the two have the same knob (gate probability,
    /// initial velocity σ, deletion after `delete_after_missed_scans` of the longest scan);
    /// M = 3 updates, each within 1.5 scans of the last (the longest scan period).
    pub fn like(config: &TrackerConfig, longest_scan_s: f64) -> Self {
        let p = match config.gate {
            GateConfig::ChiSquare { probability } => probability,
            GateConfig::Window { .. } => boresight_integrator::config::DEFAULT_GATE_PROBABILITY,
        };
        Self {
            accel_psd_m2_per_s3: 10.0,
            // χ²₂ quantile: −2 ln(1 − p).
            gate_mahalanobis: (-2.0 * (-p).ln_1p()).sqrt(),
            initial_velocity_sigma_mps: config.initial_velocity_sigma_mps,
            min_points: 3,
            holding_time_s: 1.5 * longest_scan_s,
            delete_time_s: f64::from(config.delete_after_missed_scans) * longest_scan_s,
        }
    }
}

/// What the bench needs besides the scenario.
#[derive(Debug, Clone)]
pub struct FusionArgs {
    /// The Python with Stone Soup (the venv's).
    pub python: PathBuf,
    pub stonesoup: StoneSoupConfig,
    /// boresight's tracker.
    pub tracker: TrackerConfig,
    pub calibrator: CalibratorConfig,
    /// The correction table is refreshed from the calibration engine this often, measurement
    /// time.
    pub correction_period_s: f64,
    /// Keep the interchange files here (default: a scratch directory, removed).
    pub keep_dir: Option<PathBuf>,
}

/// The evaluator's figures of one tracker, and its speed.
#[derive(Debug, Clone, Serialize)]
pub struct TrackerResult {
    pub name: String,
    pub metrics: FusionFigures,
    /// Plots fed to the tracking loop.
    pub plots: u64,
    /// Wall time of the tracking loop alone, s.
    pub loop_wall_s: f64,
    pub plots_per_s: f64,
    /// Target updates the tracker produced (all statuses).
    pub target_updates: u64,
}

/// The evaluator's metrics of one tracker.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FusionFigures {
    pub false_merge_rate: f64,
    pub split_rate: f64,
    pub rmse_m: f64,
    pub completeness: f64,
    pub confirmed_tracks: u64,
    pub confirmed_updates: u64,
    pub merged_updates: u64,
    pub aircraft_time_s: f64,
    pub split_time_s: f64,
    /// Confirmed tracks per observed aircraft.
    pub tracks_per_aircraft: f64,
    /// Confirmed track-time matched to no aircraft / all confirmed track-time.
    pub false_track_time_fraction: f64,
    pub confirmed_track_time_s: f64,
    pub false_track_time_s: f64,
}

/// The side-by-side result.
#[derive(Debug, Clone, Serialize)]
pub struct FusionComparison {
    pub scenario: String,
    pub duration_s: f64,
    pub aircraft_observed: usize,
    /// Plots in the simulated run, and those the check and the measurement model accepted.
    pub plots_simulated: u64,
    pub plots_fed: u64,
    pub correction_tables: usize,
    pub boresight: TrackerResult,
    pub stonesoup: TrackerResult,
    pub stonesoup_config: StoneSoupConfig,
    pub stonesoup_version: String,
    /// boresight's plots/s over Stone Soup's.
    pub speed_ratio: f64,
}

/// The truth a comparison is scored against: the evaluator (the same function for both
/// trackers), the number of aircraft and the scan window W it uses.
pub struct Scorer<'a> {
    pub metrics: &'a dyn Fn(&[Target]) -> anyhow::Result<FusionMetrics>,
    pub aircraft_observed: usize,
    pub scan_window_ns: i64,
}

/// The plots in the order both trackers get them, each with the correction table to apply.
pub struct CorrectedStream {
    pub plots: Vec<Plot>,
    /// `table_of[i]` indexes `tables` for `plots[i]`.
    pub table_of: Vec<usize>,
    pub tables: Vec<CorrectionTable>,
}

/// Steps 1 and 2 of the module documentation: the checked plots and, for each, the
/// calibration engine's table as of the last `period_s` boundary of measurement time before it.
pub fn corrected_stream(
    scenario: &Scenario,
    plots: &[Plot],
    calibrator: &CalibratorConfig,
    period_s: f64,
) -> anyhow::Result<CorrectedStream> {
    if !(period_s.is_finite() && period_s > 0.0) {
        bail!("correction period must be positive, got {period_s} s");
    }
    let radars = RadarSet::new(scenario.radar_ids());
    let mut check = PlotCheck::new(radars.clone());
    let mut engine = Calibrator::new(scenario.sites(), scenario.origin, calibrator.clone())
        .context("building the calibration engine")?;
    let period_ns = (period_s * 1e9) as i64;
    let mut tables = vec![CorrectionTable::new(radars.clone())];
    let mut next_ns: Option<i64> = None;
    let mut out = CorrectedStream {
        plots: Vec::with_capacity(plots.len()),
        table_of: Vec::with_capacity(plots.len()),
        tables: Vec::new(),
    };
    for p in plots {
        if check.check(p).is_err() {
            continue;
        }
        let t = p.measured_utc_ns;
        let due = *next_ns.get_or_insert(t.saturating_add(period_ns));
        if t >= due {
            let mut table = tables
                .last()
                .cloned()
                .unwrap_or_else(|| CorrectionTable::new(radars.clone()));
            table.update_all(&engine.corrections(tables.len() as u64));
            tables.push(table);
            next_ns = Some(due.saturating_add(period_ns * ((t - due) / period_ns + 1)));
        }
        out.plots.push(*p);
        out.table_of.push(tables.len() - 1);
        // The engine sees the plot after the table was chosen: the correction a plot gets
        // never contains the plot itself.
        let _ = engine.process_plot(p);
    }
    out.tables = tables;
    Ok(out)
}

/// One plot as boresight's tracker places it: the same corrector and measurement model
/// (`Tracker::measure`), so Stone Soup gets the very z and R_xy boresight fuses.
pub struct PlaneMeasurer {
    corrector: Box<dyn Corrector + Send + Sync>,
    model: StereographicMeasurementModel,
    sites: BTreeMap<u16, SiteModel>,
}

impl PlaneMeasurer {
    pub fn new(scenario: &Scenario, config: &TrackerConfig, plane: Stereographic) -> Self {
        let corrector = config.corrector();
        let mut sites = scenario.sites();
        sites.sort_by_key(|s| s.id);
        let sites = sites
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id, SiteModel::new(s, i, &plane)))
            .collect();
        Self {
            corrector,
            model: config.measurement_model(plane),
            sites,
        }
    }

    /// (x, y) and R_xy = [xx, xy, yy], or `None` for a plot the model cannot place.
    pub fn plane_measurement(
        &self,
        plot: &Plot,
        table: &CorrectionTable,
    ) -> Option<([f64; 2], [f64; 3])> {
        let site = self.sites.get(&plot.radar_id)?;
        let corrected = self.corrector.correct(plot, table);
        let m = self
            .model
            .measure(site, &corrected, plot.altitude_m())
            .ok()?;
        Some(([m.z[0], m.z[1]], [m.r[(0, 0)], m.r[(0, 1)], m.r[(1, 1)]]))
    }
}

/// boresight's tracker over the stream: one-plot batches, the loop timed; then the clock
/// moved an hour on (outside the timing) so every track ends with its deletion.
fn run_boresight(
    scenario: &Scenario,
    stream: &CorrectedStream,
    fed: &[usize],
    config: &TrackerConfig,
) -> anyhow::Result<(Vec<Target>, f64)> {
    let mut tracker = Tracker::new(scenario.sites(), scenario.origin, config.clone())?;
    let mut out = Vec::with_capacity(fed.len() * 2);
    let started = Instant::now();
    for &i in fed {
        let table = &stream.tables[stream.table_of[i]];
        out.extend(tracker.process_batch(std::slice::from_ref(&stream.plots[i]), table));
    }
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(clock) = tracker.clock_utc_ns() {
        out.extend(tracker.advance_to(clock + 3_600_000_000_000));
    }
    Ok((out, wall_s))
}

#[derive(serde::Deserialize)]
struct SsEvent {
    track: u64,
    status: String,
    i: usize,
    t_ns: i64,
    #[serde(default)]
    x: f64,
    #[serde(default)]
    y: f64,
    #[serde(default)]
    vx: f64,
    #[serde(default)]
    vy: f64,
    #[serde(default)]
    p: Vec<f64>,
}

#[derive(serde::Deserialize)]
struct SsSummary {
    plots: u64,
    loop_wall_s: f64,
    stonesoup_version: String,
}

/// Stone Soup's output as target updates: each event becomes a [`Target`] carrying the plot
/// it fused (radar, sequence, truth id), as boresight's do; a deletion carries the track's
/// last state.
pub fn parse_stonesoup_output(
    path: &Path,
    plots: &[Plot],
) -> anyhow::Result<(Vec<Target>, u64, f64, String)> {
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut targets = Vec::new();
    let mut last: BTreeMap<u64, Target> = BTreeMap::new();
    let mut summary: Option<SsSummary> = None;
    for (n, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.with_context(|| format!("reading {}", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let at = || format!("{} line {}", path.display(), n + 1);
        let value: serde_json::Value = serde_json::from_str(&line).with_context(at)?;
        if let Some(s) = value.get("summary") {
            summary = Some(serde_json::from_value(s.clone()).with_context(at)?);
            continue;
        }
        let e: SsEvent = serde_json::from_value(value).with_context(at)?;
        let Some(plot) = plots.get(e.i) else {
            bail!("{}: measurement {} does not exist", at(), e.i);
        };
        let status = match e.status.as_str() {
            "tentative" => TargetStatus::Tentative,
            "confirmed" => TargetStatus::Confirmed,
            "deleted" => TargetStatus::Deleted,
            other => bail!("{}: unknown status {other:?}", at()),
        };
        if e.track == 0 {
            bail!("{}: track id 0", at());
        }
        let target = if status == TargetStatus::Deleted {
            let Some(prev) = last.get(&e.track) else {
                bail!("{}: deletion of unknown track {}", at(), e.track);
            };
            Target {
                time_utc_ns: e.t_ns,
                status: status as u8,
                ..*prev
            }
        } else {
            let covariance: [f64; 10] = e.p.as_slice().try_into().map_err(|_| {
                anyhow::anyhow!("{}: covariance has {} values, not 10", at(), e.p.len())
            })?;
            Target {
                track_id: e.track,
                time_utc_ns: e.t_ns,
                newest_plot_truth_id: plot.truth_id,
                newest_plot_sequence: plot.sequence,
                newest_plot_radar_id: plot.radar_id,
                x_m: e.x,
                y_m: e.y,
                vx_mps: e.vx,
                vy_mps: e.vy,
                covariance,
                altitude_m: f64::NAN,
                status: status as u8,
                ..Default::default()
            }
        };
        last.insert(e.track, target);
        targets.push(target);
    }
    let Some(s) = summary else {
        bail!(
            "{}: no summary line (the script did not finish)",
            path.display()
        );
    };
    Ok((targets, s.plots, s.loop_wall_s, s.stonesoup_version))
}

/// Runs Stone Soup's tracker on the stream's measurements `fed` (indices into the stream),
/// each with its plane measurement.
fn run_stonesoup(
    args: &FusionArgs,
    stream: &CorrectedStream,
    measured: &[(usize, [f64; 2], [f64; 3])],
    dir: &Path,
) -> anyhow::Result<(Vec<Target>, u64, f64, String)> {
    let script = dir.join("stonesoup_gnn.py");
    std::fs::write(&script, STONESOUP_SCRIPT).context("writing the Stone Soup script")?;
    let input = dir.join("measurements.jsonl");
    let output = dir.join("stonesoup_tracks.jsonl");
    {
        let file = std::fs::File::create(&input)
            .with_context(|| format!("creating {}", input.display()))?;
        let mut w = std::io::BufWriter::new(file);
        let header = serde_json::json!({ "format": FORMAT, "tracker": args.stonesoup });
        writeln!(w, "{header}")?;
        for &(i, z, r) in measured {
            let row = serde_json::json!({
                "i": i,
                "t_ns": stream.plots[i].measured_utc_ns,
                "x": z[0], "y": z[1], "r": r,
            });
            writeln!(w, "{row}")?;
        }
        w.flush()?;
    }
    let result = Command::new(&args.python)
        .arg(&script)
        .arg(&input)
        .arg(&output)
        // One thread: the 4×4 algebra gains nothing from more, and boresight runs on one.
        .env("OPENBLAS_NUM_THREADS", "1")
        .env("OMP_NUM_THREADS", "1")
        .env("MKL_NUM_THREADS", "1")
        .output()
        .with_context(|| format!("starting {}", args.python.display()))?;
    if !result.status.success() {
        bail!(
            "Stone Soup's tracker failed ({}): {}",
            result.status,
            String::from_utf8_lossy(&result.stderr).trim()
        );
    }
    parse_stonesoup_output(&output, &stream.plots)
}

/// The bench's figures: the evaluator's (`integrator/src/evaluate.rs`, its definitions of
/// confirmed track-time, false track-time and tracks per aircraft; the bench had kept a copy
/// of its own that cut a track's life at the newest plot instead).
fn figures(m: &FusionMetrics) -> FusionFigures {
    FusionFigures {
        false_merge_rate: m.false_merge_rate,
        split_rate: m.split_rate,
        rmse_m: m.rmse_m,
        completeness: m.completeness,
        confirmed_tracks: m.confirmed_tracks,
        confirmed_updates: m.confirmed_updates,
        merged_updates: m.merged_updates,
        aircraft_time_s: m.aircraft_time_s,
        split_time_s: m.split_time_s,
        tracks_per_aircraft: m.confirmed_tracks_per_aircraft,
        false_track_time_fraction: m.false_track_time_fraction,
        confirmed_track_time_s: m.confirmed_track_time_s,
        false_track_time_s: m.false_track_time_s,
    }
}

/// A comparison with the target streams behind it (for tests).
pub struct FusionRun {
    pub comparison: FusionComparison,
    pub boresight_targets: Vec<Target>,
    pub stonesoup_targets: Vec<Target>,
}

/// The whole comparison of the module documentation on `plots` (the scenario's simulated
/// plots in global order), scored by `scorer`.
pub fn run(
    scenario_name: &str,
    scenario: &Scenario,
    plots: &[Plot],
    scorer: &Scorer<'_>,
    args: &FusionArgs,
) -> anyhow::Result<FusionRun> {
    if !args.python.exists() {
        bail!(
            "the Python with Stone Soup is missing: {} (run `bash scripts/setup-python.sh`, or set BORESIGHT_PYTHON)",
            args.python.display()
        );
    }
    let stream = corrected_stream(scenario, plots, &args.calibrator, args.correction_period_s)?;
    let plane = *Tracker::new(scenario.sites(), scenario.origin, args.tracker.clone())?.plane();
    let measurer = PlaneMeasurer::new(scenario, &args.tracker, plane);
    let measured: Vec<(usize, [f64; 2], [f64; 3])> = stream
        .plots
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            measurer
                .plane_measurement(p, &stream.tables[stream.table_of[i]])
                .map(|(z, r)| (i, z, r))
        })
        .collect();
    let fed: Vec<usize> = measured.iter().map(|m| m.0).collect();

    let (b_targets, b_wall) = run_boresight(scenario, &stream, &fed, &args.tracker)?;

    let scratch;
    let dir = match &args.keep_dir {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            d.clone()
        }
        None => {
            scratch = ScratchDir::new()?;
            scratch.0.clone()
        }
    };
    let (s_targets, s_plots, s_wall, version) = run_stonesoup(args, &stream, &measured, &dir)?;
    if s_plots != fed.len() as u64 {
        bail!(
            "Stone Soup tracked {s_plots} measurements of the {} given",
            fed.len()
        );
    }

    let b_metrics = (scorer.metrics)(&b_targets)?;
    let s_metrics = (scorer.metrics)(&s_targets)?;
    let per_s = |n: u64, wall: f64| if wall > 0.0 { n as f64 / wall } else { 0.0 };
    let boresight = TrackerResult {
        name: "boresight".into(),
        metrics: figures(&b_metrics),
        plots: fed.len() as u64,
        loop_wall_s: b_wall,
        plots_per_s: per_s(fed.len() as u64, b_wall),
        target_updates: b_targets.len() as u64,
    };
    let stonesoup = TrackerResult {
        name: "stonesoup_gnn".into(),
        metrics: figures(&s_metrics),
        plots: s_plots,
        loop_wall_s: s_wall,
        plots_per_s: per_s(s_plots, s_wall),
        target_updates: s_targets.len() as u64,
    };
    let speed_ratio = if stonesoup.plots_per_s > 0.0 {
        boresight.plots_per_s / stonesoup.plots_per_s
    } else {
        f64::INFINITY
    };
    Ok(FusionRun {
        comparison: FusionComparison {
            scenario: scenario_name.to_string(),
            duration_s: scenario.duration_s,
            aircraft_observed: scorer.aircraft_observed,
            plots_simulated: plots.len() as u64,
            plots_fed: fed.len() as u64,
            correction_tables: stream.tables.len(),
            boresight,
            stonesoup,
            stonesoup_config: args.stonesoup,
            stonesoup_version: version,
            speed_ratio,
        },
        boresight_targets: b_targets,
        stonesoup_targets: s_targets,
    })
}

/// A scratch directory, removed when dropped.
struct ScratchDir(PathBuf);

impl ScratchDir {
    fn new() -> anyhow::Result<Self> {
        let d = std::env::temp_dir().join(format!(
            "boresight-bench-fusion-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos())
        ));
        std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
        Ok(Self(d))
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The side-by-side table.
pub fn render_text(c: &FusionComparison) -> String {
    let (b, s) = (&c.boresight.metrics, &c.stonesoup.metrics);
    let pct = |v: f64| format!("{:.2} %", 100.0 * v);
    let rows: Vec<(&str, String, String)> = vec![
        (
            "confirmed tracks per aircraft",
            format!("{:.3}", b.tracks_per_aircraft),
            format!("{:.3}", s.tracks_per_aircraft),
        ),
        (
            "confirmed tracks",
            b.confirmed_tracks.to_string(),
            s.confirmed_tracks.to_string(),
        ),
        (
            "false confirmed track-time",
            pct(b.false_track_time_fraction),
            pct(s.false_track_time_fraction),
        ),
        ("completeness", pct(b.completeness), pct(s.completeness)),
        (
            "false merges (of confirmed updates)",
            pct(b.false_merge_rate),
            pct(s.false_merge_rate),
        ),
        (
            "splits (of aircraft-time)",
            pct(b.split_rate),
            pct(s.split_rate),
        ),
        (
            "position RMSE",
            format!("{:.1} m", b.rmse_m),
            format!("{:.1} m", s.rmse_m),
        ),
        (
            "plots fed",
            c.boresight.plots.to_string(),
            c.stonesoup.plots.to_string(),
        ),
        (
            "tracking loop wall",
            format!("{:.3} s", c.boresight.loop_wall_s),
            format!("{:.1} s", c.stonesoup.loop_wall_s),
        ),
        (
            "plots per second",
            format!("{:.0}", c.boresight.plots_per_s),
            format!("{:.1}", c.stonesoup.plots_per_s),
        ),
    ];
    let mut out = format!(
        "bench fusion: {} ({:.0} s simulated, {} aircraft observed, {} plots, {} fed to both, {} correction tables)\n",
        c.scenario, c.duration_s, c.aircraft_observed, c.plots_simulated, c.plots_fed, c.correction_tables
    );
    out += &format!(
        "{:<38} {:>14} {:>18}\n",
        "",
        "boresight",
        format!("Stone Soup {}", c.stonesoup_version)
    );
    for (name, bv, sv) in rows {
        out += &format!("{name:<38} {bv:>14} {sv:>18}\n");
    }
    out += &format!(
        "speed ratio (boresight / Stone Soup plots per second): {:.0}x\n",
        c.speed_ratio
    );
    let k = &c.stonesoup_config;
    out += &format!(
        "Stone Soup: CV Kalman (PSD {} m²/s³), Mahalanobis gate {:.3}, GNN (2D assignment), {}-point initiation within {:.1} s gaps, deletion after {:.1} s\n",
        k.accel_psd_m2_per_s3, k.gate_mahalanobis, k.min_points, k.holding_time_s, k.delete_time_s
    );
    out
}
