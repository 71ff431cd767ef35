//! The calibrator's accuracy benchmark (docs/accuracy.md, "Measuring the calibrator"): a
//! Monte Carlo over
//! seeds of whole scenarios, in-process (no IPC).
//!
//! For every scenario and every seed (the seed replaces the scenario's own;
//! everything else stays equal) it builds the simulated world, lets every radar
//! of the scenario make its plots ([`SimulatedRadar::plots`]: injected alignment
//! errors and noise), merges them in global (measured_utc_ns, radar_id, sequence)
//! order ([`SimulatedRun`]), feeds them to a fresh [`Calibrator`] with the
//! product's default configuration, flushes it, and compares both estimators'
//! results with the injected biases.
//!
//! [`SimulatedRadar::plots`]: boresight_simulator::SimulatedRadar::plots
//!
//! Per radar and estimator (`running-mean`, `weighted`) it reports, over the runs:
//! - the **mean error** (estimated bias − injected bias), its **standard error**
//!   (sample standard deviation / √runs) and whether it lies within 2 standard
//!   errors of zero (a bias test at ≈ 95 %);
//! - the **RMSE**, the RMS over the runs of each run's √CRLB (the calibrator's
//!   online Cramér–Rao bound for the samples it used) and their ratio
//!   **RMSE/√CRLB** (1 = efficient; the goal for `weighted` is ≤ 1.10);
//! - the mean σ the estimator reported against the RMSE (σ/RMSE ≈ 1 when the
//!   reported uncertainty is honest);
//! - samples used and rejected, and per scenario the rejections by reason.
//!
//! Runs are spread over `threads` std threads; each run's result is stored under
//! its seed index and everything is aggregated in seed order, so the report is
//! bit-for-bit the same whatever the number of threads.
//!
//! A run in which an estimator (or the bound) reports a radar unobservable is
//! not inverted and not counted in that radar's error statistics; it is counted
//! in `unobservable_runs`.
//!
//! With the joint estimator selected (`CalibratorConfig::estimator`), every radar also
//! gets, for every parameter the joint estimator estimates (azimuth bias in degrees,
//! range offset in m, range gain in ppm, time offset in s), [`JointParameterAccuracy`]:
//! mean error ± standard error, RMSE, √CRLB (the mean of the per-run joint bound),
//! RMSE/√CRLB, NEES = mean over the runs of (error/σ reported)² (1 when the reported σ
//! is honest) and the runs within 3 σ reported; and every scenario [`JointGoalOutcome`]:
//! RMSE/√CRLB ≤ 1.10 for every parameter, |mean error| ≤ 2 SE, NEES in [0.7, 1.4]. The
//! time offsets are relative to their mean over the radars (the estimator cannot see the
//! mean), so they are compared with the injected time bias minus its mean over the radars.
//! The weighted and running-mean rows then use the joint bound's azimuth as √CRLB (the
//! engine computes only the selected model's bound).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use anyhow::Context as _;
use boresight_calibrator::engine::SampleRejection;
use boresight_calibrator::estimator::{JointParameter, JointParameterKind};
use boresight_calibrator::intersection::Rule;
use boresight_calibrator::sync::SyncStats;
use boresight_calibrator::{BiasEstimate, Calibrator, CalibratorConfig, JointState};
use boresight_geo::{Azimuth, LocalFrame};
use boresight_scenario::Scenario;
use boresight_simulator::{SimulatedRun, World};
use boresight_wire::{CorrectionState, Plot, RadarId};
use serde::Serialize;

/// The harder scenario: two radars 200 km apart, traffic crossing the baseline.
pub const TWO_RADARS_LONG_BASELINE_TOML: &str =
    include_str!("../../scenarios/two-radars-long-baseline.toml");

/// Goal for the `weighted` estimator, RMSE/√CRLB at most this: efficient to within 10 %
/// (about the ratio's standard error at 50 runs).
pub const GOAL_RMSE_OVER_ROOT_CRLB: f64 = 1.10;
/// Goal: |mean error| within this many standard errors of zero (unbiased, tested at about 95 %).
pub const GOAL_MEAN_ERROR_SE: f64 = 2.0;
/// Goal for the joint estimator: NEES (mean of (error/σ reported)²) in this range.
pub const GOAL_NEES_RANGE: [f64; 2] = [0.7, 1.4];

/// What to run.
#[derive(Debug, Clone)]
pub struct AccuracyArgs {
    /// Monte-Carlo runs per scenario (default 50).
    pub seeds: u32,
    /// Run k uses seed `first_seed + k` (default 1).
    pub first_seed: u64,
    /// (name, scenario); each scenario's own seed is replaced by the run's.
    pub scenarios: Vec<(String, Scenario)>,
    /// Worker threads over the seeds (default 2; 0 = the machine's parallelism).
    /// The report does not depend on it.
    pub threads: usize,
}

impl Default for AccuracyArgs {
    /// 50 seeds from 1 of [`default_scenarios`] on 2 threads.
    fn default() -> Self {
        Self {
            seeds: 50,
            first_seed: 1,
            scenarios: default_scenarios(),
            threads: 2,
        }
    }
}

/// The embedded harder scenario ([`TWO_RADARS_LONG_BASELINE_TOML`]).
pub fn two_radars_long_baseline() -> Scenario {
    // The text is part of the build and parsed by this crate's tests.
    Scenario::from_toml_str(
        TWO_RADARS_LONG_BASELINE_TOML,
        "scenarios/two-radars-long-baseline.toml",
    )
    .unwrap_or_else(|e| unreachable!("embedded scenario two-radars-long-baseline is invalid: {e}"))
}

/// `[("default", embedded default), ("two-radars-long-baseline", the harder one)]`.
pub fn default_scenarios() -> Vec<(String, Scenario)> {
    vec![
        ("default".to_string(), Scenario::embedded_default()),
        (
            "two-radars-long-baseline".to_string(),
            two_radars_long_baseline(),
        ),
    ]
}

/// The whole benchmark's result (its `serde_json` form is the `--json` output).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracyReport {
    pub seeds: u32,
    pub first_seed: u64,
    /// The engine's configuration used for every run.
    pub calibrator_config: CalibratorConfig,
    pub goals: GoalThresholds,
    pub scenarios: Vec<ScenarioAccuracy>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalThresholds {
    /// `weighted`: RMSE/√CRLB at most this.
    pub weighted_rmse_over_root_crlb_max: f64,
    /// `weighted`: |mean error| at most this many standard errors.
    pub mean_error_max_se: f64,
}

/// One scenario over all its runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioAccuracy {
    pub name: String,
    pub radar_count: usize,
    /// Explicit targets plus random traffic.
    pub aircraft: u64,
    pub duration_s: f64,
    pub runs: u32,
    /// Means per run.
    pub plots_per_run: f64,
    pub plots_rejected_per_run: f64,
    pub samples_formed_per_run: f64,
    pub samples_used_per_run: f64,
    pub samples_rejected_per_run: f64,
    /// Sample rejections by reason, every reason listed.
    pub sample_rejections: Vec<ReasonCount>,
    /// Reference points by method rule (M1–M5), whether or not the sample was used.
    pub rules: Vec<ReasonCount>,
    /// The synchronizer's counters, summed over the runs.
    pub sync_totals: SyncStats,
    pub radars: Vec<RadarAccuracy>,
    /// `weighted`, over this scenario's radars.
    pub goal: GoalOutcome,
    /// The joint estimator's, when it is selected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint_goal: Option<JointGoalOutcome>,
}

/// A counter summed over the runs, and its mean per run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReasonCount {
    pub reason: String,
    pub total: u64,
    pub per_run: f64,
}

/// One radar of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RadarAccuracy {
    pub radar_id: RadarId,
    pub name: String,
    /// Injected alignment error (measured − true azimuth), degrees.
    pub injected_bias_deg: f64,
    /// Runs in which the Cramér–Rao bound was defined for this radar.
    pub crlb_observable_runs: u32,
    /// Mean over the runs of √CRLB, degrees.
    pub mean_root_crlb_deg: Option<f64>,
    /// Samples with this radar that were rejected, mean per run.
    pub samples_rejected_per_run: f64,
    /// Runs that ended with the published (weighted) correction `converged`.
    pub converged_runs: u32,
    /// The azimuth noise the simulator drew for this radar, averaged over its plots per run.
    pub plot_noise: PlotNoiseSummary,
    pub running_mean: EstimatorAccuracy,
    pub weighted: EstimatorAccuracy,
    /// The joint estimator's parameters, when it is selected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint: Option<JointAccuracy>,
}

/// The joint estimator for one radar over the runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointAccuracy {
    /// Runs that ended with the joint state `model_mismatch` (σ inflated).
    pub model_mismatch_runs: u32,
    /// Samples the joint estimator used for this radar, mean per run.
    pub samples_used_per_run: f64,
    /// Every estimated parameter, in the order azimuth bias, range offset, range gain, time offset.
    pub parameters: Vec<JointParameterAccuracy>,
    /// The azimuth's price of estimating the other parameters (`None` without runs with both).
    pub azimuth_price: Option<AzimuthPrice>,
}

/// The joint azimuth σ against the azimuth-only bound on the same samples
/// ([`boresight_calibrator::crlb::JointCrlbAccumulator::azimuth_only_sigmas`]: the bound if the
/// azimuth bias were the only unknown), per run, over the runs with both.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AzimuthPrice {
    pub runs: u32,
    /// Mean over the runs of √CRLB_azimuth-only, degrees.
    pub mean_azimuth_only_root_crlb_deg: f64,
    /// Mean and largest over the runs of σ_azimuth(joint, reported) / √CRLB_azimuth-only.
    pub mean_sigma_over_azimuth_only_bound: f64,
    pub max_sigma_over_azimuth_only_bound: f64,
    /// Mean over the runs of √CRLB_azimuth(joint) / √CRLB_azimuth-only (the bound's own price).
    pub mean_joint_bound_over_azimuth_only_bound: f64,
}

/// [`AzimuthPrice`] of (σ reported, √CRLB joint, √CRLB azimuth-only) per run, radians.
pub fn azimuth_price(points: &[(f64, f64, f64)]) -> Option<AzimuthPrice> {
    let ok: Vec<&(f64, f64, f64)> = points
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite() && p.2 > 0.0)
        .collect();
    if ok.is_empty() {
        return None;
    }
    let n = ok.len() as f64;
    let sigma_ratio: Vec<f64> = ok.iter().map(|p| p.0 / p.2).collect();
    Some(AzimuthPrice {
        runs: ok.len() as u32,
        mean_azimuth_only_root_crlb_deg: ok.iter().map(|p| p.2.to_degrees()).sum::<f64>() / n,
        mean_sigma_over_azimuth_only_bound: sigma_ratio.iter().sum::<f64>() / n,
        max_sigma_over_azimuth_only_bound: sigma_ratio.iter().copied().fold(0.0, f64::max),
        mean_joint_bound_over_azimuth_only_bound: ok.iter().map(|p| p.1 / p.2).sum::<f64>() / n,
    })
}

/// One joint parameter of one radar over the runs, in `unit`. `None` where a statistic is
/// undefined (too few runs with an observable estimate and a bound).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointParameterAccuracy {
    /// `azimuth_bias`, `range_offset`, `range_gain` or `time_offset`.
    pub parameter: String,
    /// `deg`, `m`, `ppm` or `s`.
    pub unit: String,
    /// The value compared with (measured − true; the time offset minus its mean over the radars).
    pub injected: f64,
    /// Runs with an observable estimate, a finite σ and a bound (the statistics' runs).
    pub runs: u32,
    pub unobservable_runs: u32,
    /// Mean of (estimated − injected).
    pub mean_error: Option<f64>,
    /// Sample standard deviation / √runs.
    pub standard_error: Option<f64>,
    pub mean_error_in_se: Option<f64>,
    pub mean_within_2se: Option<bool>,
    pub rmse: Option<f64>,
    /// Mean over the runs of the per-run √CRLB.
    pub root_crlb: Option<f64>,
    /// RMSE / √CRLB.
    pub rmse_over_root_crlb: Option<f64>,
    /// Mean over the runs of σ reported.
    pub mean_reported_sigma: Option<f64>,
    /// Mean over the runs of (error / σ reported)².
    pub nees: Option<f64>,
    /// Runs with |error| ≤ 3 σ reported.
    pub within_3_sigma_runs: u32,
}

/// The joint estimator's goals on one scenario, over every radar and estimated parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointGoalOutcome {
    pub rmse_over_root_crlb_max: f64,
    pub mean_error_max_se: f64,
    pub nees_range: [f64; 2],
    pub worst_rmse_over_root_crlb: Option<f64>,
    pub nees_min: Option<f64>,
    pub nees_max: Option<f64>,
    /// Every parameter's RMSE/√CRLB ≤ the goal.
    pub rmse_goal_met: bool,
    /// Every parameter's |mean error| ≤ 2 standard errors.
    pub mean_error_goal_met: bool,
    /// Every parameter's NEES in the goal's range.
    pub nees_goal_met: bool,
    /// Runs (over every radar) whose azimuth error is within 3 σ reported, of the runs.
    pub azimuth_within_3_sigma_runs: u32,
    pub azimuth_runs: u32,
    /// The largest over the radars and runs of σ_azimuth(joint)/√CRLB_azimuth-only, and whether
    /// it is at most [`GOAL_AZIMUTH_PRICE_MAX`].
    pub worst_azimuth_sigma_over_azimuth_only_bound: Option<f64>,
    pub azimuth_price_goal_met: bool,
}

/// The goal: the joint azimuth σ at most this times the azimuth-only bound.
pub const GOAL_AZIMUTH_PRICE_MAX: f64 = 2.0;

/// Per run, the mean over a radar's plots of the drawn azimuth noise (measured −
/// true − injected bias): the error of a genie that knows every true position and
/// averages all of the radar's plots. Over the runs, its RMS is a floor for any
/// estimator's RMSE from these plots (tighter than the engine's nominal CRLB when
/// interpolation averages plots, looser when samples use only part of the plots),
/// and its mean shows how far the noise draw of these seeds is from zero.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlotNoiseSummary {
    pub runs: u32,
    pub mean_deg: Option<f64>,
    pub standard_error_deg: Option<f64>,
    pub mean_in_se: Option<f64>,
    pub rms_deg: Option<f64>,
}

/// One estimator for one radar over the runs. Angles in degrees. `None` where
/// a statistic is undefined (too few runs with an observable estimate).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimatorAccuracy {
    pub estimator: String,
    /// Runs with an observable estimate and a defined bound (the statistics' runs).
    pub runs: u32,
    /// Runs left out because the estimator or the bound reported the radar unobservable.
    pub unobservable_runs: u32,
    /// Mean of (estimated − injected bias).
    pub mean_error_deg: Option<f64>,
    /// Standard error of that mean: sample standard deviation / √runs.
    pub standard_error_deg: Option<f64>,
    /// |mean error| / standard error.
    pub mean_error_in_se: Option<f64>,
    /// |mean error| ≤ 2 standard errors.
    pub mean_within_2se: Option<bool>,
    /// Sample standard deviation of the error.
    pub error_std_deg: Option<f64>,
    pub rmse_deg: Option<f64>,
    /// RMS over the same runs of the per-run √CRLB.
    pub rms_root_crlb_deg: Option<f64>,
    /// RMSE / RMS √CRLB.
    pub rmse_over_root_crlb: Option<f64>,
    /// Its standard error from the spread of the squared errors (delta method,
    /// the bound taken as fixed): ≈ ratio/√(2·runs) for Gaussian errors, i.e. about
    /// ±10 % with 50 runs, so a single 50-seed run can cross 1.10 by chance when
    /// the true ratio is near 1.
    pub rmse_over_root_crlb_standard_error: Option<f64>,
    /// Mean of the σ the estimator reported (runs with a finite σ).
    pub mean_reported_sigma_deg: Option<f64>,
    /// Mean reported σ / RMSE.
    pub reported_sigma_over_rmse: Option<f64>,
    /// Runs whose |error| ≤ 3·√CRLB of that run.
    pub within_3_root_crlb_runs: u32,
    pub max_abs_error_deg: Option<f64>,
    /// The error minus the run's plot-noise mean ([`PlotNoiseSummary`]), averaged over
    /// the runs: the part of the mean error that is not the noise draw's (a paired,
    /// sharper test of the engine's own bias).
    pub net_of_plot_noise_mean_deg: Option<f64>,
    pub net_of_plot_noise_standard_error_deg: Option<f64>,
    pub net_of_plot_noise_in_se: Option<f64>,
    /// RMSE / RMS of the plot-noise mean (≥ 1 on average: the genie's floor).
    pub rmse_over_plot_noise_rms: Option<f64>,
    /// Samples this estimator used for this radar, mean per run.
    pub samples_used_per_run: f64,
}

/// The goals for `weighted`, checked on one scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalOutcome {
    /// Largest RMSE/√CRLB of `weighted` over the radars.
    pub worst_weighted_rmse_over_root_crlb: Option<f64>,
    /// √(Σ err² / Σ CRLB) over all radars and runs, per estimator.
    pub pooled_weighted_rmse_over_root_crlb: Option<f64>,
    pub pooled_running_mean_rmse_over_root_crlb: Option<f64>,
    /// Every radar's `weighted` RMSE/√CRLB ≤ the goal.
    pub rmse_goal_met: bool,
    /// Every radar's `weighted` |mean error| ≤ 2 standard errors.
    pub mean_error_goal_met: bool,
    /// Every radar's `weighted` error net of the plot-noise draw within 2 of its
    /// standard errors: no engine bias visible (diagnostic, not the goal).
    pub net_of_plot_noise_within_2se: bool,
}

/// One radar's outcome in one run.
#[derive(Debug, Clone, Copy)]
struct RunRadar {
    injected_bias_rad: f64,
    /// [`plot_noise_means`] of this radar.
    plot_noise_mean_rad: Option<f64>,
    running_mean: BiasEstimate,
    weighted: BiasEstimate,
    crlb_sigma_rad: Option<f64>,
    samples_rejected: u64,
    converged: bool,
    joint: Option<JointRun>,
}

/// One radar's joint estimate in one run, with the values it is compared with.
#[derive(Debug, Clone, Copy)]
struct JointRun {
    /// In [`JointParameterKind::slot`] order, in the parameters' units (rad, m, ppm, s).
    parameters: [JointParameter; 4],
    crlb: [Option<f64>; 4],
    /// √CRLB of the azimuth bias were it the only unknown, same samples (rad).
    azimuth_only_crlb: Option<f64>,
    truth: [f64; 4],
    samples: u64,
    model_mismatch: bool,
}

/// Per radar (in `specs` order) the values the joint estimator's parameters are compared
/// with, in [`JointParameterKind::slot`] order and the parameters' units: the injected
/// azimuth bias (rad), range offset (m), range gain (ppm) and time offset (s), the last
/// minus its mean over the radars (as the estimator reports it).
fn joint_truths(specs: &[&boresight_scenario::RadarSpec]) -> Vec<[f64; 4]> {
    let gain_ppm = |spec: &boresight_scenario::RadarSpec| spec.range_gain_ppm;
    let time_s = |spec: &boresight_scenario::RadarSpec| spec.time_bias_s;
    let mean_time_s = mean(&specs.iter().map(|s| time_s(s)).collect::<Vec<_>>()).unwrap_or(0.0);
    specs
        .iter()
        .map(|s| {
            [
                s.azimuth_bias_deg.to_radians(),
                s.range_bias_m,
                gain_ppm(s),
                time_s(s) - mean_time_s,
            ]
        })
        .collect()
}

/// One run's outcome.
#[derive(Debug, Clone)]
struct RunResult {
    radars: Vec<RunRadar>,
    plots: u64,
    plots_rejected: u64,
    samples_formed: u64,
    samples_used: u64,
    rejections: Vec<u64>,
    rules: Vec<u64>,
    sync: SyncStats,
}

/// Runs the benchmark with the product's default engine configuration.
pub fn run(args: &AccuracyArgs) -> anyhow::Result<AccuracyReport> {
    run_with_config(args, &CalibratorConfig::default())
}

/// Runs the benchmark with the given engine configuration (for investigations,
/// e.g. another crossing-angle gate).
pub fn run_with_config(
    args: &AccuracyArgs,
    config: &CalibratorConfig,
) -> anyhow::Result<AccuracyReport> {
    run_with_options(args, config, &SimulationOptions::default())
}

/// What the simulated plots differ in from the scenario the calibrator is configured with
/// (investigations only; the default changes nothing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulationOptions {
    /// The simulator's plot noise (every radar's SSR and primary σ of range and azimuth) is
    /// multiplied by this; the calibrator keeps the scenario's σ. 0: noise-free plots with
    /// every other impairment (biases, offsets, gains, clocks, atmosphere, Mode C steps,
    /// transponder delays, false plots, reflections) as the scenario has it, so that an
    /// error of the model shows in one seed instead of hiding in the noise of 200.
    pub plot_noise_scale: f64,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        Self {
            plot_noise_scale: 1.0,
        }
    }
}

/// [`run_with_config`] with plots simulated as `options` say.
pub fn run_with_options(
    args: &AccuracyArgs,
    config: &CalibratorConfig,
    options: &SimulationOptions,
) -> anyhow::Result<AccuracyReport> {
    anyhow::ensure!(
        options.plot_noise_scale.is_finite() && options.plot_noise_scale >= 0.0,
        "the plot noise scale must be finite and at least 0, not {}",
        options.plot_noise_scale
    );
    anyhow::ensure!(args.seeds > 0, "at least one seed is needed");
    anyhow::ensure!(
        !args.scenarios.is_empty(),
        "at least one scenario is needed"
    );
    config.validate().context("calibrator configuration")?;
    let threads = match args.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let mut scenarios = Vec::with_capacity(args.scenarios.len());
    for (name, scenario) in &args.scenarios {
        let runs = run_scenario(
            scenario,
            args.seeds,
            args.first_seed,
            threads,
            config,
            options,
        )
        .with_context(|| format!("scenario {name}"))?;
        scenarios.push(summarise(name, scenario, &runs));
    }
    Ok(AccuracyReport {
        seeds: args.seeds,
        first_seed: args.first_seed,
        calibrator_config: config.clone(),
        goals: GoalThresholds {
            weighted_rmse_over_root_crlb_max: GOAL_RMSE_OVER_ROOT_CRLB,
            mean_error_max_se: GOAL_MEAN_ERROR_SE,
        },
        scenarios,
    })
}

/// All runs of one scenario, in seed order whatever the threads did.
fn run_scenario(
    scenario: &Scenario,
    seeds: u32,
    first_seed: u64,
    threads: usize,
    config: &CalibratorConfig,
    options: &SimulationOptions,
) -> anyhow::Result<Vec<RunResult>> {
    let n = seeds as usize;
    let slots: Mutex<Vec<Option<anyhow::Result<RunResult>>>> =
        Mutex::new((0..n).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..threads.min(n).max(1) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= n {
                    break;
                }
                let seed = first_seed.wrapping_add(k as u64);
                let result = run_once(scenario, seed, config, options)
                    .with_context(|| format!("seed {seed}"));
                // A worker that panicked poisons the lock; the scope re-raises its panic anyway,
                // so the others just go on storing their results.
                slots
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)[k] = Some(result);
            });
        }
    });
    let slots = slots
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    slots
        .into_iter()
        .enumerate()
        .map(|(k, r)| r.unwrap_or_else(|| Err(anyhow::anyhow!("run {k} produced no result"))))
        .collect()
}

/// Per radar (in `specs` order), the mean over its plots of the azimuth noise the
/// simulator drew: measured − true azimuth (in the site's own frame, as the radar
/// measures) − injected bias. This is the error of a "genie" estimator that knows
/// every true position and averages all of the radar's plots; no estimator that
/// sees only these plots can do better on average, and the part of an
/// estimator's error it explains is the noise draw's, not the engine's.
fn plot_noise_means(
    specs: &[&boresight_scenario::RadarSpec],
    world: &World,
    plots: &[Plot],
) -> Vec<Option<f64>> {
    specs
        .iter()
        .map(|spec| {
            let frame = LocalFrame::new(spec.geodetic());
            let bias = spec.azimuth_bias_deg.to_radians();
            let (mut sum, mut n) = (0.0, 0u64);
            for p in plots.iter().filter(|p| p.radar_id == spec.site.id) {
                let Some(truth) = world.truth_at_utc(p.truth_id, p.measured_utc_ns) else {
                    continue;
                };
                let true_az = frame.polar_of(&truth.position.to_ecef()).azimuth;
                sum += Azimuth::from_radians(p.azimuth_rad).signed_diff_rad(true_az) - bias;
                n += 1;
            }
            (n > 0).then(|| sum / n as f64)
        })
        .collect()
}

/// One Monte-Carlo run: the scenario with `seed`, through a fresh engine.
fn run_once(
    scenario: &Scenario,
    seed: u64,
    config: &CalibratorConfig,
    options: &SimulationOptions,
) -> anyhow::Result<RunResult> {
    let mut s = scenario.clone();
    s.seed = seed;
    // The plots in the order the calibrator role processes them in behind its watermarks;
    // the calibrator below is configured from `s`, the simulator from its scaled copy.
    let mut simulated = s.clone();
    let k = options.plot_noise_scale;
    for r in &mut simulated.radars {
        r.site.sigma_range_m *= k;
        r.site.sigma_azimuth_rad *= k;
        r.psr_sigma_range_m *= k;
        r.psr_sigma_azimuth_rad *= k;
    }
    let SimulatedRun { world, plots } = SimulatedRun::of(&simulated);
    let mut specs: Vec<&boresight_scenario::RadarSpec> = s.radars.iter().collect();
    specs.sort_by_key(|r| r.site.id);
    let noise = plot_noise_means(&specs, &world, &plots);
    let truths = joint_truths(&specs);
    let mut cal = Calibrator::new(s.sites(), s.origin, config.clone())?;
    // The process's one check before the engine; a rejected plot is counted there and reported.
    let mut check = cal.plot_check()?;
    for p in plots.iter().filter(|p| check.check(p).is_ok()) {
        let _ = cal.process_plot(p);
    }
    cal.flush();
    let stats = cal.stats();
    let azimuth_only = cal.joint_azimuth_only_crlb_sigmas();
    let mut radars = Vec::new();
    for (k, e) in cal.estimates().into_iter().enumerate() {
        let i = specs
            .iter()
            .position(|r| r.site.id == e.radar_id)
            .with_context(|| format!("engine reported unknown radar {}", e.radar_id))?;
        let spec = specs[i];
        radars.push(RunRadar {
            plot_noise_mean_rad: noise[i],
            injected_bias_rad: spec.azimuth_bias_deg.to_radians(),
            running_mean: e.running_mean,
            weighted: e.weighted,
            crlb_sigma_rad: e.crlb_sigma_rad,
            samples_rejected: e.samples_rejected,
            converged: e.state == CorrectionState::Converged,
            joint: e.joint.map(|j| JointRun {
                parameters: [
                    j.azimuth_bias_rad,
                    j.range_offset_m,
                    j.range_gain_ppm,
                    j.time_offset_s,
                ],
                crlb: e.joint_crlb.unwrap_or([None; 4]),
                azimuth_only_crlb: azimuth_only.get(k).copied().flatten(),
                truth: truths[i],
                samples: j.samples,
                model_mismatch: j.state == JointState::ModelMismatch,
            }),
        });
    }
    Ok(RunResult {
        radars,
        plots: plots.len() as u64,
        plots_rejected: check.rejected_total(),
        samples_formed: stats.samples_formed,
        samples_used: stats.samples_used,
        rejections: SampleRejection::ALL
            .iter()
            .map(|&r| stats.samples_rejected(r))
            .collect(),
        rules: Rule::ALL.iter().map(|&r| stats.rule_count(r)).collect(),
        sync: stats.sync.clone(),
    })
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

/// Sample standard deviation (n − 1).
fn sample_std(v: &[f64]) -> Option<f64> {
    let m = mean(v)?;
    (v.len() >= 2)
        .then(|| (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt())
}

/// Standard error of the mean: sample standard deviation / √n.
fn standard_error(v: &[f64]) -> Option<f64> {
    sample_std(v).map(|sd| sd / (v.len() as f64).sqrt())
}

/// Standard error of RMSE/c for errors `e` and a fixed c: with m = mean(e²),
/// RMSE = √m and se(RMSE) ≈ se(m) / (2√m) (delta method).
fn ratio_standard_error(e: &[f64], c: Option<f64>) -> Option<f64> {
    let sq: Vec<f64> = e.iter().map(|x| x * x).collect();
    let m = mean(&sq)?;
    let se_m = standard_error(&sq)?;
    let c = c.filter(|c| *c > 0.0)?;
    (m > 0.0).then(|| se_m / (2.0 * m.sqrt()) / c)
}

/// |mean| / standard error.
fn in_se(mean: Option<f64>, se: Option<f64>) -> Option<f64> {
    match (mean, se) {
        (Some(m), Some(se)) if se > 0.0 => Some(m.abs() / se),
        _ => None,
    }
}

fn deg(v: Option<f64>) -> Option<f64> {
    v.map(f64::to_degrees)
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    }
}

/// Errors (radians) and the runs' CRLB variances of one estimator for one radar.
struct ErrorSeries {
    errors: Vec<f64>,
    crlb_var: Vec<f64>,
    /// error − plot-noise mean, for the runs that have both.
    net: Vec<f64>,
    /// The plot-noise means of the same runs.
    noise: Vec<f64>,
}

fn error_series(
    runs: &[RunResult],
    radar: usize,
    pick: fn(&RunRadar) -> BiasEstimate,
) -> ErrorSeries {
    let mut out = ErrorSeries {
        errors: Vec::new(),
        crlb_var: Vec::new(),
        net: Vec::new(),
        noise: Vec::new(),
    };
    for r in runs {
        let rr = &r.radars[radar];
        let est = pick(rr);
        if let (true, Some(c)) = (est.observable, rr.crlb_sigma_rad) {
            // Estimated bias = −correction.
            let err = -est.correction_rad - rr.injected_bias_rad;
            out.errors.push(err);
            out.crlb_var.push(c * c);
            if let Some(n) = rr.plot_noise_mean_rad {
                out.net.push(err - n);
                out.noise.push(n);
            }
        }
    }
    out
}

fn estimator_accuracy(
    name: &str,
    runs: &[RunResult],
    radar: usize,
    pick: fn(&RunRadar) -> BiasEstimate,
) -> EstimatorAccuracy {
    let s = error_series(runs, radar, pick);
    let n = s.errors.len();
    let mean_error = mean(&s.errors);
    let std = sample_std(&s.errors);
    let se = standard_error(&s.errors);
    let mean_in_se = in_se(mean_error, se);
    let net_mean = mean(&s.net);
    let net_se = standard_error(&s.net);
    let rmse = rms(&s.errors);
    let rms_root_crlb = mean(&s.crlb_var).map(f64::sqrt);
    let sigmas: Vec<f64> = runs
        .iter()
        .map(|r| pick(&r.radars[radar]))
        .filter(|e| e.observable && e.sigma_rad.is_finite())
        .map(|e| e.sigma_rad)
        .collect();
    let mean_sigma = mean(&sigmas);
    let within_3 = s
        .errors
        .iter()
        .zip(&s.crlb_var)
        .filter(|(e, v)| e.abs() <= 3.0 * v.sqrt())
        .count() as u32;
    let used: Vec<f64> = runs
        .iter()
        .map(|r| pick(&r.radars[radar]).samples as f64)
        .collect();
    EstimatorAccuracy {
        estimator: name.to_string(),
        runs: n as u32,
        unobservable_runs: (runs.len() - n) as u32,
        mean_error_deg: deg(mean_error),
        standard_error_deg: deg(se),
        mean_error_in_se: mean_in_se,
        mean_within_2se: mean_in_se.map(|x| x <= GOAL_MEAN_ERROR_SE),
        error_std_deg: deg(std),
        rmse_deg: deg(rmse),
        rms_root_crlb_deg: deg(rms_root_crlb),
        rmse_over_root_crlb: ratio(rmse, rms_root_crlb),
        rmse_over_root_crlb_standard_error: ratio_standard_error(&s.errors, rms_root_crlb),
        mean_reported_sigma_deg: deg(mean_sigma),
        reported_sigma_over_rmse: ratio(mean_sigma, rmse),
        within_3_root_crlb_runs: within_3,
        max_abs_error_deg: deg(s.errors.iter().map(|e| e.abs()).reduce(f64::max)),
        net_of_plot_noise_mean_deg: deg(net_mean),
        net_of_plot_noise_standard_error_deg: deg(net_se),
        net_of_plot_noise_in_se: in_se(net_mean, net_se),
        rmse_over_plot_noise_rms: if s.noise.len() == n {
            ratio(rmse, rms(&s.noise))
        } else {
            None
        },
        samples_used_per_run: mean(&used).unwrap_or(0.0),
    }
}

/// One run's point of a joint parameter: (error, σ reported, √CRLB), in the parameter's unit.
pub type JointPoint = (f64, f64, f64);

/// The statistics of one joint parameter over its runs' points; `injected` and
/// `unobservable_runs` are only reported.
pub fn joint_parameter_accuracy(
    parameter: &str,
    unit: &str,
    injected: f64,
    points: &[JointPoint],
    unobservable_runs: u32,
) -> JointParameterAccuracy {
    let errors: Vec<f64> = points.iter().map(|p| p.0).collect();
    let sigmas: Vec<f64> = points.iter().map(|p| p.1).collect();
    let bounds: Vec<f64> = points.iter().map(|p| p.2).collect();
    let normalised: Vec<f64> = points
        .iter()
        .filter(|p| p.1 > 0.0)
        .map(|p| (p.0 / p.1).powi(2))
        .collect();
    let mean_error = mean(&errors);
    let se = standard_error(&errors);
    let mean_in_se = in_se(mean_error, se);
    let rmse = rms(&errors);
    let root_crlb = mean(&bounds);
    JointParameterAccuracy {
        parameter: parameter.to_string(),
        unit: unit.to_string(),
        injected,
        runs: points.len() as u32,
        unobservable_runs,
        mean_error,
        standard_error: se,
        mean_error_in_se: mean_in_se,
        mean_within_2se: mean_in_se.map(|x| x <= GOAL_MEAN_ERROR_SE),
        rmse,
        root_crlb,
        rmse_over_root_crlb: ratio(rmse, root_crlb),
        mean_reported_sigma: mean(&sigmas),
        nees: if normalised.len() == points.len() {
            mean(&normalised)
        } else {
            None
        },
        within_3_sigma_runs: points.iter().filter(|p| p.0.abs() <= 3.0 * p.1).count() as u32,
    }
}

/// The joint estimator's accuracy for radar `radar`, or `None` when no run has a joint estimate.
fn joint_accuracy(runs: &[RunResult], radar: usize) -> Option<JointAccuracy> {
    let joint: Vec<JointRun> = runs.iter().filter_map(|r| r.radars[radar].joint).collect();
    let first = joint.first()?;
    let mut parameters = Vec::new();
    for kind in JointParameterKind::ALL {
        let k = kind.slot();
        if !first.parameters[k].estimated {
            continue;
        }
        // The azimuth is reported in degrees, the others in their own units.
        let (name, unit, scale) = match kind {
            JointParameterKind::AzimuthBias => ("azimuth_bias", "deg", 1f64.to_degrees()),
            JointParameterKind::RangeOffset => ("range_offset", "m", 1.0),
            JointParameterKind::RangeGain => ("range_gain", "ppm", 1.0),
            JointParameterKind::TimeOffset => ("time_offset", "s", 1.0),
        };
        let points: Vec<JointPoint> = joint
            .iter()
            .filter_map(|j| {
                let p = j.parameters[k];
                let bound = j.crlb[k]?;
                (p.observable && p.value.is_finite() && p.sigma.is_finite() && bound.is_finite())
                    .then(|| {
                        (
                            (p.value - j.truth[k]) * scale,
                            p.sigma * scale,
                            bound * scale,
                        )
                    })
            })
            .collect();
        let unobservable = (runs.len() - points.len()) as u32;
        parameters.push(joint_parameter_accuracy(
            name,
            unit,
            first.truth[k] * scale,
            &points,
            unobservable,
        ));
    }
    let az = JointParameterKind::AzimuthBias.slot();
    let price: Vec<(f64, f64, f64)> = joint
        .iter()
        .filter(|j| j.parameters[az].observable)
        .filter_map(|j| Some((j.parameters[az].sigma, j.crlb[az]?, j.azimuth_only_crlb?)))
        .collect();
    Some(JointAccuracy {
        model_mismatch_runs: joint.iter().filter(|j| j.model_mismatch).count() as u32,
        samples_used_per_run: joint.iter().map(|j| j.samples as f64).sum::<f64>()
            / runs.len().max(1) as f64,
        parameters,
        azimuth_price: azimuth_price(&price),
    })
}

/// The joint goals over `radars`, or `None` when none has joint statistics.
pub fn joint_goal(radars: &[RadarAccuracy]) -> Option<JointGoalOutcome> {
    let params: Vec<&JointParameterAccuracy> = radars
        .iter()
        .filter_map(|r| r.joint.as_ref())
        .flat_map(|j| j.parameters.iter())
        .collect();
    if radars.iter().all(|r| r.joint.is_none()) {
        return None;
    }
    let nees: Vec<f64> = params.iter().filter_map(|p| p.nees).collect();
    let [lo, hi] = GOAL_NEES_RANGE;
    let azimuths: Vec<&JointParameterAccuracy> = params
        .iter()
        .copied()
        .filter(|p| p.parameter == "azimuth_bias")
        .collect();
    let worst_price = radars
        .iter()
        .filter_map(|r| r.joint.as_ref()?.azimuth_price.as_ref())
        .map(|p| p.max_sigma_over_azimuth_only_bound)
        .reduce(f64::max);
    Some(JointGoalOutcome {
        rmse_over_root_crlb_max: GOAL_RMSE_OVER_ROOT_CRLB,
        mean_error_max_se: GOAL_MEAN_ERROR_SE,
        nees_range: GOAL_NEES_RANGE,
        worst_rmse_over_root_crlb: params
            .iter()
            .filter_map(|p| p.rmse_over_root_crlb)
            .reduce(f64::max),
        nees_min: nees.iter().copied().reduce(f64::min),
        nees_max: nees.iter().copied().reduce(f64::max),
        rmse_goal_met: params.iter().all(|p| {
            p.rmse_over_root_crlb
                .is_some_and(|x| x <= GOAL_RMSE_OVER_ROOT_CRLB)
        }),
        mean_error_goal_met: params.iter().all(|p| p.mean_within_2se == Some(true)),
        nees_goal_met: params
            .iter()
            .all(|p| p.nees.is_some_and(|x| (lo..=hi).contains(&x))),
        azimuth_within_3_sigma_runs: azimuths.iter().map(|p| p.within_3_sigma_runs).sum(),
        azimuth_runs: azimuths.iter().map(|p| p.runs).sum(),
        worst_azimuth_sigma_over_azimuth_only_bound: worst_price,
        azimuth_price_goal_met: worst_price.is_some_and(|x| x <= GOAL_AZIMUTH_PRICE_MAX),
    })
}

fn pooled_ratio(
    runs: &[RunResult],
    radars: usize,
    pick: fn(&RunRadar) -> BiasEstimate,
) -> Option<f64> {
    let (mut e2, mut c2) = (0.0, 0.0);
    for i in 0..radars {
        let s = error_series(runs, i, pick);
        e2 += s.errors.iter().map(|e| e * e).sum::<f64>();
        c2 += s.crlb_var.iter().sum::<f64>();
    }
    (c2 > 0.0).then(|| (e2 / c2).sqrt())
}

fn count(reason: &str, values: impl Iterator<Item = u64>, runs: usize) -> ReasonCount {
    let total: u64 = values.sum();
    ReasonCount {
        reason: reason.to_string(),
        total,
        per_run: total as f64 / runs.max(1) as f64,
    }
}

fn add_sync(total: &mut SyncStats, s: &SyncStats) {
    total.plots_without_altitude += s.plots_without_altitude;
    total.plots_unreachable += s.plots_unreachable;
    total.plots_gated += s.plots_gated;
    total.plots_ambiguous += s.plots_ambiguous;
    total.interpolations += s.interpolations;
    total.interpolations_on_arc += s.interpolations_on_arc;
    total.simultaneous += s.simultaneous;
    total.gaps_too_long += s.gaps_too_long;
    total.waits_expired += s.waits_expired;
    total.references_without_partner += s.references_without_partner;
    total.samples_two_radars += s.samples_two_radars;
    total.samples_three_radars += s.samples_three_radars;
    total.aircraft_purged += s.aircraft_purged;
}

fn summarise(name: &str, scenario: &Scenario, runs: &[RunResult]) -> ScenarioAccuracy {
    let nr = runs.len();
    let per_run =
        |f: fn(&RunResult) -> u64| runs.iter().map(f).sum::<u64>() as f64 / nr.max(1) as f64;
    let mut sites = scenario.radars.clone();
    sites.sort_by_key(|r| r.site.id);
    let radars: Vec<RadarAccuracy> = sites
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let crlb: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.radars[i].crlb_sigma_rad)
                .collect();
            let noise: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.radars[i].plot_noise_mean_rad)
                .collect();
            let (noise_mean, noise_se) = (mean(&noise), standard_error(&noise));
            RadarAccuracy {
                radar_id: spec.site.id,
                name: spec.site.name.clone(),
                injected_bias_deg: spec.azimuth_bias_deg,
                crlb_observable_runs: crlb.len() as u32,
                mean_root_crlb_deg: deg(mean(&crlb)),
                samples_rejected_per_run: runs
                    .iter()
                    .map(|r| r.radars[i].samples_rejected as f64)
                    .sum::<f64>()
                    / nr.max(1) as f64,
                converged_runs: runs.iter().filter(|r| r.radars[i].converged).count() as u32,
                plot_noise: PlotNoiseSummary {
                    runs: noise.len() as u32,
                    mean_deg: deg(noise_mean),
                    standard_error_deg: deg(noise_se),
                    mean_in_se: in_se(noise_mean, noise_se),
                    rms_deg: deg(rms(&noise)),
                },
                running_mean: estimator_accuracy("running-mean", runs, i, |r| r.running_mean),
                weighted: estimator_accuracy("weighted", runs, i, |r| r.weighted),
                joint: joint_accuracy(runs, i),
            }
        })
        .collect();
    let worst = radars
        .iter()
        .filter_map(|r| r.weighted.rmse_over_root_crlb)
        .reduce(f64::max);
    let all_defined = radars
        .iter()
        .all(|r| r.weighted.rmse_over_root_crlb.is_some());
    let goal = GoalOutcome {
        worst_weighted_rmse_over_root_crlb: worst,
        pooled_weighted_rmse_over_root_crlb: pooled_ratio(runs, sites.len(), |r| r.weighted),
        pooled_running_mean_rmse_over_root_crlb: pooled_ratio(runs, sites.len(), |r| {
            r.running_mean
        }),
        rmse_goal_met: all_defined && worst.is_some_and(|w| w <= GOAL_RMSE_OVER_ROOT_CRLB),
        mean_error_goal_met: radars
            .iter()
            .all(|r| r.weighted.mean_within_2se == Some(true)),
        net_of_plot_noise_within_2se: radars.iter().all(|r| {
            r.weighted
                .net_of_plot_noise_in_se
                .is_some_and(|x| x <= GOAL_MEAN_ERROR_SE)
        }),
    };
    let joint_goal = joint_goal(&radars);
    let mut sync_totals = SyncStats::default();
    for r in runs {
        add_sync(&mut sync_totals, &r.sync);
    }
    ScenarioAccuracy {
        name: name.to_string(),
        radar_count: scenario.radars.len(),
        aircraft: scenario.targets.len() as u64
            + scenario.traffic.as_ref().map_or(0, |t| u64::from(t.count)),
        duration_s: scenario.duration_s,
        runs: nr as u32,
        plots_per_run: per_run(|r| r.plots),
        plots_rejected_per_run: per_run(|r| r.plots_rejected),
        samples_formed_per_run: per_run(|r| r.samples_formed),
        samples_used_per_run: per_run(|r| r.samples_used),
        samples_rejected_per_run: per_run(|r| r.rejections.iter().sum()),
        sample_rejections: SampleRejection::ALL
            .iter()
            .enumerate()
            .map(|(k, reason)| count(reason.name(), runs.iter().map(|r| r.rejections[k]), nr))
            .collect(),
        rules: Rule::ALL
            .iter()
            .enumerate()
            .map(|(k, rule)| count(rule.name(), runs.iter().map(|r| r.rules[k]), nr))
            .collect(),
        sync_totals,
        radars,
        goal,
        joint_goal,
    }
}

fn f(v: Option<f64>, width: usize, prec: usize) -> String {
    match v {
        Some(x) => format!("{x:>width$.prec$}"),
        None => format!("{:>width$}", "-"),
    }
}

fn signed(v: Option<f64>, width: usize, prec: usize) -> String {
    match v {
        Some(x) => format!("{x:>+width$.prec$}"),
        None => format!("{:>width$}", "-"),
    }
}

/// The report as a table for people.
pub fn render_text(report: &AccuracyReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let last = report
        .first_seed
        .wrapping_add(u64::from(report.seeds).saturating_sub(1));
    let _ = writeln!(
        out,
        "calibrator accuracy: Monte Carlo over {} seeds ({}..={}) per scenario; engine defaults (published estimator {}, min crossing angle {}°)",
        report.seeds,
        report.first_seed,
        last,
        report.calibrator_config.estimator.name(),
        report.calibrator_config.min_crossing_angle_deg
    );
    let _ = writeln!(
        out,
        "error = estimated − injected azimuth bias; SE = std/√runs; 2SE: |mean| ≤ 2 SE; √CRLB = RMS over runs of the engine's per-run bound;"
    );
    let _ = writeln!(
        out,
        "σ rep = mean σ the estimator reported; ≤3√C = runs with |error| ≤ 3√CRLB; used = samples per run; rejectd = rejected samples with the radar per run;"
    );
    let _ = writeln!(
        out,
        "plot noise = the simulator's drawn azimuth noise averaged over the radar's plots (the error of a genie knowing all true positions); angles in degrees"
    );
    for s in &report.scenarios {
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "scenario {}: {} radars, {} aircraft, {} s, {} runs",
            s.name, s.radar_count, s.aircraft, s.duration_s, s.runs
        );
        let rejected: Vec<String> = s
            .sample_rejections
            .iter()
            .filter(|r| r.total > 0)
            .map(|r| format!("{} {:.1}", r.reason, r.per_run))
            .collect();
        let _ = writeln!(
            out,
            "  per run: plots {:.0} (rejected {:.1}), samples formed {:.1}, used {:.1}, rejected {:.1}{}",
            s.plots_per_run,
            s.plots_rejected_per_run,
            s.samples_formed_per_run,
            s.samples_used_per_run,
            s.samples_rejected_per_run,
            if rejected.is_empty() { String::new() } else { format!(" ({})", rejected.join(", ")) }
        );
        let rules: Vec<String> = s
            .rules
            .iter()
            .filter(|r| r.total > 0)
            .map(|r| format!("{} {:.1}", r.reason, r.per_run))
            .collect();
        let _ = writeln!(out, "  rules per run: {}", rules.join(", "));
        let _ = writeln!(
            out,
            "  {:<10} {:<12} {:>8} {:>9} {:>8} {:>6} {:>4} {:>8} {:>8} {:>14} {:>8} {:>7} {:>7} {:>8} {:>7} {:>5}",
            "radar",
            "estimator",
            "injected",
            "mean err",
            "SE",
            "|m|/SE",
            "2SE",
            "RMSE",
            "√CRLB",
            "RMSE/√C ± SE",
            "σ rep",
            "σ/RMSE",
            "≤3√C",
            "used",
            "rejectd",
            "unobs"
        );
        for r in &s.radars {
            for e in [&r.running_mean, &r.weighted] {
                let _ = writeln!(
                    out,
                    "  {:<10} {:<12} {:>+8.3} {} {} {} {:>4} {} {} {} ± {} {} {} {:>7} {:>8.1} {:>7.1} {:>5}",
                    format!("{} {}", r.radar_id, r.name),
                    e.estimator,
                    r.injected_bias_deg,
                    signed(e.mean_error_deg, 9, 5),
                    f(e.standard_error_deg, 8, 5),
                    f(e.mean_error_in_se, 6, 2),
                    match e.mean_within_2se {
                        Some(true) => "yes",
                        Some(false) => "NO",
                        None => "-",
                    },
                    f(e.rmse_deg, 8, 5),
                    f(e.rms_root_crlb_deg, 8, 5),
                    f(e.rmse_over_root_crlb, 6, 3),
                    f(e.rmse_over_root_crlb_standard_error, 5, 3),
                    f(e.mean_reported_sigma_deg, 8, 5),
                    f(e.reported_sigma_over_rmse, 7, 3),
                    format!("{}/{}", e.within_3_root_crlb_runs, e.runs),
                    e.samples_used_per_run,
                    r.samples_rejected_per_run,
                    e.unobservable_runs
                );
            }
            let n = &r.plot_noise;
            let w = &r.weighted;
            let _ = writeln!(
                out,
                "  {:<10} converged {}/{}; plot noise mean {} ± {} ({} SE), RMS {}; weighted − plot noise {} ± {} ({} SE); weighted RMSE / plot-noise RMS {}",
                "",
                r.converged_runs,
                s.runs,
                signed(n.mean_deg, 0, 5),
                f(n.standard_error_deg, 0, 5),
                f(n.mean_in_se, 0, 2),
                f(n.rms_deg, 0, 5),
                signed(w.net_of_plot_noise_mean_deg, 0, 5),
                f(w.net_of_plot_noise_standard_error_deg, 0, 5),
                f(w.net_of_plot_noise_in_se, 0, 2),
                f(w.rmse_over_plot_noise_rms, 0, 3)
            );
        }
        let g = &s.goal;
        let _ = writeln!(
            out,
            "  pooled RMSE/√CRLB: weighted {}, running-mean {}",
            f(g.pooled_weighted_rmse_over_root_crlb, 0, 3),
            f(g.pooled_running_mean_rmse_over_root_crlb, 0, 3)
        );
        let _ = writeln!(
            out,
            "  goals (weighted): RMSE/√CRLB ≤ {:.2}: {} (worst {}); mean error within {} SE: {} (net of the plot-noise draw: {})",
            report.goals.weighted_rmse_over_root_crlb_max,
            if g.rmse_goal_met { "met" } else { "MISSED" },
            f(g.worst_weighted_rmse_over_root_crlb, 0, 3),
            report.goals.mean_error_max_se,
            if g.mean_error_goal_met { "met" } else { "MISSED" },
            if g.net_of_plot_noise_within_2se { "within" } else { "NOT within" }
        );
        render_joint(&mut out, s);
    }
    out
}

/// The joint estimator's table and goal line of one scenario (nothing without them).
fn render_joint(out: &mut String, s: &ScenarioAccuracy) {
    use std::fmt::Write as _;
    let Some(g) = &s.joint_goal else { return };
    let _ = writeln!(
        out,
        "  joint estimator (error = estimated − injected; time offsets relative to their mean over the radars; √CRLB = mean of the per-run joint bound; NEES = mean (error/σ rep)²; ≤3σ = runs with |error| ≤ 3 σ rep; the rows above use the joint bound's azimuth as √CRLB):"
    );
    let _ = writeln!(
        out,
        "  {:<10} {:<13} {:>4} {:>10} {:>11} {:>10} {:>6} {:>4} {:>10} {:>10} {:>7} {:>10} {:>6} {:>7} {:>5}",
        "radar", "parameter", "unit", "injected", "mean err", "SE", "|m|/SE", "2SE", "RMSE", "√CRLB", "RMSE/√C", "σ rep", "NEES", "≤3σ", "unobs"
    );
    for r in &s.radars {
        let Some(j) = &r.joint else { continue };
        for p in &j.parameters {
            let _ = writeln!(
                out,
                "  {:<10} {:<13} {:>4} {:>+10.4} {} {} {} {:>4} {} {} {} {} {} {:>7} {:>5}",
                format!("{} {}", r.radar_id, r.name),
                p.parameter,
                p.unit,
                p.injected,
                signed(p.mean_error, 11, 6),
                f(p.standard_error, 10, 6),
                f(p.mean_error_in_se, 6, 2),
                match p.mean_within_2se {
                    Some(true) => "yes",
                    Some(false) => "NO",
                    None => "-",
                },
                f(p.rmse, 10, 6),
                f(p.root_crlb, 10, 6),
                f(p.rmse_over_root_crlb, 7, 3),
                f(p.mean_reported_sigma, 10, 6),
                f(p.nees, 6, 3),
                format!("{}/{}", p.within_3_sigma_runs, p.runs),
                p.unobservable_runs
            );
        }
        let _ = writeln!(
            out,
            "  {:<10} joint: {:.1} samples per run, model mismatch in {}/{} runs",
            "", j.samples_used_per_run, j.model_mismatch_runs, s.runs
        );
        if let Some(p) = &j.azimuth_price {
            let _ = writeln!(
                out,
                "  {:<10} azimuth vs the azimuth-only bound on the same samples ({} runs): √CRLB az-only {:.6} deg; σ az(joint)/√CRLB az-only mean {:.3}, max {:.3}; √CRLB az(joint)/√CRLB az-only {:.3}",
                "",
                p.runs,
                p.mean_azimuth_only_root_crlb_deg,
                p.mean_sigma_over_azimuth_only_bound,
                p.max_sigma_over_azimuth_only_bound,
                p.mean_joint_bound_over_azimuth_only_bound
            );
        }
    }
    let met = |b: bool| if b { "met" } else { "MISSED" };
    let _ = writeln!(
        out,
        "  goals (joint): RMSE/√CRLB ≤ {:.2}: {} (worst {}); mean error within {} SE: {}; NEES in [{}, {}]: {} (range {} .. {})",
        g.rmse_over_root_crlb_max,
        met(g.rmse_goal_met),
        f(g.worst_rmse_over_root_crlb, 0, 3),
        g.mean_error_max_se,
        met(g.mean_error_goal_met),
        g.nees_range[0],
        g.nees_range[1],
        met(g.nees_goal_met),
        f(g.nees_min, 0, 3),
        f(g.nees_max, 0, 3)
    );
    let _ = writeln!(
        out,
        "  goals (joint azimuth): every radar's error within 3σ: {}/{} runs; σ az(joint) ≤ {:.0} × the azimuth-only bound: {} (worst {})",
        g.azimuth_within_3_sigma_runs,
        g.azimuth_runs,
        GOAL_AZIMUTH_PRICE_MAX,
        met(g.azimuth_price_goal_met),
        f(g.worst_azimuth_sigma_over_azimuth_only_bound, 0, 3)
    );
}
