//! Command line: parses arguments, loads the scenario, calls the role.

use crate::launcher;
use anyhow::Context;
use boresight_integrator::{FusionPreset, TrackerConfig};
use boresight_scenario::Scenario;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Radar antenna alignment correction by range intersection, and multi-radar fusion,
/// as cooperating processes over iceoryx2 shared memory.
#[derive(Parser, Debug)]
#[command(name = "boresight", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Debug, Clone)]
struct Common {
    /// Scenario file (TOML); the embedded default when omitted.
    #[arg(long, conflicts_with = "config")]
    scenario: Option<PathBuf>,
    /// Deployment file (TOML): real radars and their ASTERIX sources, instead of a scenario.
    #[arg(long)]
    config: Option<PathBuf>,
    /// iceoryx2 prefix shared by the processes of one deployment.
    #[arg(long, env = "BORESIGHT_PREFIX", default_value = "boresight")]
    prefix: String,
    /// Print the result as one JSON object on standard output.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum EstimatorArg {
    /// The method's recursive average of M6 corrections.
    RunningMean,
    /// Inverse-covariance weighting; reaches the Cramér–Rao bound.
    Weighted,
    /// Azimuth bias, range offset and gain, time offset per radar, jointly.
    Joint,
}

impl EstimatorArg {
    fn kind(self) -> boresight_calibrator::EstimatorKind {
        match self {
            EstimatorArg::RunningMean => boresight_calibrator::EstimatorKind::RunningMean,
            EstimatorArg::Weighted => boresight_calibrator::EstimatorKind::Weighted,
            EstimatorArg::Joint => boresight_calibrator::EstimatorKind::Joint,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorMode {
    Live,
    Deterministic,
}

/// `--fusion`: the integrator's presets under their command-line names (the library's
/// [`FusionPreset`] stays free of clap).
// The shared `…Gate` postfix is the command line's value names (`corrected-tight-gate`, …).
#[allow(clippy::enum_variant_names)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FusionArg {
    CorrectedTightGate,
    UncorrectedTightGate,
    UncorrectedWideGate,
}

impl From<FusionArg> for FusionPreset {
    fn from(a: FusionArg) -> Self {
        match a {
            FusionArg::CorrectedTightGate => FusionPreset::CorrectedTightGate,
            FusionArg::UncorrectedTightGate => FusionPreset::UncorrectedTightGate,
            FusionArg::UncorrectedWideGate => FusionPreset::UncorrectedWideGate,
        }
    }
}

/// How long a silent radar may hold the others back in deterministic mode.
pub const DETERMINISTIC_MAX_WAIT: Duration = Duration::from_secs(10);

#[derive(Subcommand, Debug)]
enum Command {
    /// One radar's front end: publishes its plots into shared memory.
    Publisher(PublisherArgs),
    /// Estimates every radar's alignment error from synchronized samples.
    Calibrator(CalibratorArgs),
    /// Applies the corrections and fuses the plots of all radars into targets.
    Integrator(IntegratorArgs),
    /// Runs the pipeline on real radar sources (ASTERIX files, pcap, live UDP) described by a
    /// deployment file, and prints the report (without truth).
    Run(RunArgs),
    /// Benchmarks: accuracy of the calibrator against the Cramér–Rao bound.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// Starts one publisher per radar, the calibrator and the integrator as separate
    /// processes, watches them, and prints the report.
    Demo(DemoArgs),
}

// The subcommands' arguments carry no doc comment of their own: the variant's is the help text.

#[derive(clap::Args, Debug)]
struct PublisherArgs {
    #[command(flatten)]
    common: Common,
    /// The radar's id in the scenario.
    #[arg(long)]
    radar: u16,
    /// Plot subscribers (calibrator, integrator, ...) to wait for before publishing
    /// (default: the calibrator and the integrator every deployment runs, 2).
    #[arg(long, default_value_t = IMPLIED_CONSUMERS)]
    wait_subscribers: usize,
    /// How long to wait for them, seconds.
    #[arg(long, default_value_t = 30.0)]
    wait_timeout_s: f64,
    /// Method rule M7b: correct this radar's plots with the calibrator's corrections
    /// before publishing them.
    #[arg(long)]
    apply_corrections: bool,
    /// Send the simulated radar as a real one would, over UDP instead of shared memory:
    /// CAT048 plots and CAT034 sector messages to udp://GROUP:PORT[?iface=ADDR].
    #[arg(long, conflicts_with = "config")]
    emit: Option<String>,
    /// SAC the emitted ASTERIX carries (I048/010, I034/010).
    #[arg(long, default_value_t = 0)]
    sac: u8,
    /// SIC the emitted ASTERIX carries (default: the radar id).
    #[arg(long)]
    sic: Option<u8>,
    /// With --config: stop a live source after this many seconds.
    #[arg(long)]
    duration_s: Option<f64>,
}

#[derive(clap::Args, Debug)]
struct CalibratorArgs {
    #[command(flatten)]
    common: Common,
    /// Persist the state here at every publication: a file in a private directory (created
    /// 0700 when missing; a symlink or a directory others can enter is refused).
    #[arg(long)]
    state: Option<PathBuf>,
    /// Continue from the state found at --state (without it, a state found there is an
    /// error: a killed run's state is never resumed silently).
    #[arg(long, requires = "state")]
    resume: bool,
    /// With --resume: the publishers start new streams (a new run, the state kept across
    /// runs): the estimates continue, the plots' order check starts afresh.
    #[arg(long, requires = "resume")]
    new_streams: bool,
    /// The estimator whose value is published (both are always reported).
    #[arg(long, value_enum, default_value_t = EstimatorArg::Joint)]
    estimator: EstimatorArg,
    /// Publish the corrections at least this often, in measurement time (s).
    #[arg(long, default_value_t = 10.0)]
    publish_period_s: f64,
}

#[derive(clap::Args, Debug)]
struct IntegratorArgs {
    #[command(flatten)]
    common: Common,
    /// live: each plot on arrival (lowest latency); deterministic: behind the watermarks.
    /// Default: deterministic for recordings and unpaced scenarios (a replay), live for
    /// live feeds and paced scenarios (as `run`/`demo` choose).
    #[arg(long, value_enum)]
    mode: Option<IntegratorMode>,
    /// The fusion configuration: corrected + tight gate (the product), or a baseline.
    #[arg(long, value_enum, default_value_t = FusionArg::CorrectedTightGate)]
    fusion: FusionArg,
    /// Tight gate probability (chi-square on the innovation).
    #[arg(long, default_value_t = 0.99)]
    gate_probability: f64,
    /// The baseline's fixed window, metres (with --fusion uncorrected-wide-gate).
    #[arg(long, default_value_t = boresight_integrator::WIDE_GATE_M)]
    wide_gate_m: f64,
    /// Send the fused targets as ASTERIX CAT062 to udp://ADDR:PORT[?iface=ADDR] or file:PATH.
    #[arg(long)]
    cat062: Option<String>,
    /// SAC of the CAT062 output (I062/010).
    #[arg(long, default_value_t = 0)]
    cat062_sac: u8,
    /// SIC of the CAT062 output (I062/010).
    #[arg(long, default_value_t = 100)]
    cat062_sic: u8,
    /// Target consumers that must be connected (handshake) before the first plot is
    /// taken in; 0: updates go to whoever is connected.
    #[arg(long, default_value_t = 0)]
    wait_target_subscribers: usize,
    /// How long to wait for them, seconds.
    #[arg(long, default_value_t = 30.0)]
    wait_timeout_s: f64,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// The deployment file (TOML): radars, their sources, [output], [recording], [integrator].
    #[arg(long)]
    config: PathBuf,
    /// Print the report as one JSON object on standard output.
    #[arg(long)]
    json: bool,
    /// Stop live sources after this many seconds (recordings end on their own).
    /// `--duration` is the old name.
    #[arg(long = "duration-s", alias = "duration")]
    duration_s: Option<f64>,
    /// Stop everything and fail after this many seconds.
    #[arg(long, default_value_t = 3600.0)]
    timeout_s: f64,
    /// iceoryx2 prefix of the run (default: a fresh one per run).
    #[arg(long)]
    prefix: Option<String>,
    /// No progress line (there is none anyway when standard error is not a terminal).
    #[arg(long)]
    quiet: bool,
    /// Also write a report for a person: DIR/index.html and DIR/report.json.
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
struct DemoArgs {
    /// Scenario file (TOML); the embedded default when omitted.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
    /// Stop everything and fail after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    timeout_s: f64,
    /// iceoryx2 prefix of the run (default: a fresh one per run).
    #[arg(long)]
    prefix: Option<String>,
    /// No progress line (there is none anyway when standard error is not a terminal).
    #[arg(long)]
    quiet: bool,
    /// Also write a report for a person: DIR/index.html (self-contained, SVG figures)
    /// and DIR/report.json.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The estimator the calibrator publishes (its own default, joint, when omitted).
    #[arg(long, value_enum)]
    estimator: Option<EstimatorArg>,
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    #[command(flatten)]
    Perf(crate::bench_cli::PerfCommand),
    /// Monte Carlo over seeds of the default and a two-radar long-baseline scenario,
    /// in-process: bias, RMSE and RMSE/√CRLB per radar and estimator.
    Accuracy(BenchAccuracyArgs),
}

#[derive(clap::Args, Debug)]
struct BenchAccuracyArgs {
    /// Monte Carlo runs per scenario (one seed each).
    #[arg(long, default_value_t = 50)]
    seeds: u32,
    /// The first seed; the runs take first-seed, first-seed + 1, ...
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// The calibrator's minimum crossing angle, degrees.
    #[arg(long, default_value_t = 10.0)]
    min_crossing_angle_deg: f64,
    /// The estimator the calibrator publishes; `joint` adds the joint estimator's
    /// parameters and goals to the report.
    #[arg(long, value_enum, default_value_t = EstimatorArg::Joint)]
    estimator: EstimatorArg,
    /// Scenario file (TOML), repeatable; replaces the default list (the embedded default
    /// and the two-radar long baseline) when given. Named by the file's stem.
    #[arg(long = "scenario")]
    scenarios: Vec<PathBuf>,
    /// The calibrator's configuration as JSON (any subset of its keys; the rest default),
    /// e.g. `{"joint": {"layout": {"range_gain": true}}}`; `--estimator` and
    /// `--min-crossing-angle-deg` override it.
    #[arg(long)]
    calibrator_config: Option<PathBuf>,
    /// Multiplies the simulator's plot noise (range and azimuth σ of every radar) by this,
    /// the calibrator keeping the scenario's σ: 0 gives noise-free plots with every other
    /// impairment on (a model error then shows in one seed).
    #[arg(long, default_value_t = 1.0)]
    plot_noise_scale: f64,
    /// Print the report as one JSON object on standard output.
    #[arg(long)]
    json: bool,
}

/// Longest time a command-line option may give, seconds (~31 years): beyond it a timer
/// overflows, and no run is meant to be that long.
const MAX_SECONDS: f64 = 1e9;

/// A number of seconds from the command line (`--flag`): finite and within
/// [`min`, [`MAX_SECONDS`]], or one clear error line.
fn seconds(flag: &str, value: f64, min: f64) -> anyhow::Result<Duration> {
    if !(value.is_finite() && (min..=MAX_SECONDS).contains(&value)) {
        return Err(crate::exit::UsageError(format!(
            "--{flag} must be a number of seconds within [{min}, {MAX_SECONDS:e}], got {value}"
        ))
        .into());
    }
    Ok(Duration::from_secs_f64(value))
}

fn load(path: &Option<PathBuf>) -> anyhow::Result<Scenario> {
    Ok(Scenario::load(path.as_deref())?)
}

/// The radars a consumer role knows: from the deployment file, or from the scenario.
fn radars_of(
    common: &Common,
) -> anyhow::Result<(Vec<boresight_wire::RadarSite>, boresight_wire::SystemOrigin)> {
    match &common.config {
        Some(path) => {
            let d = boresight_scenario::deployment::Deployment::from_file(path)?;
            Ok((d.sites(), d.origin))
        }
        None => {
            let s = load(&common.scenario)?;
            Ok((s.sites(), s.origin))
        }
    }
}

/// Plot consumers a deployment (or a demo) always runs: the calibrator and the integrator;
/// a hand-started publisher waits for both, or one of them misses the radar's first plots.
const IMPLIED_CONSUMERS: usize = 2;

/// Whether the radars of `common` replay unpaced: a deployment's `[integrator] mode`, else
/// all sources recorded; a scenario with `speed = 0`. `None`: the deployment says `live`.
fn is_replay(common: &Common) -> anyhow::Result<Option<bool>> {
    match &common.config {
        Some(path) => {
            let d = boresight_scenario::deployment::Deployment::from_file(path)?;
            Ok(match d.integrator.mode.as_deref() {
                Some("deterministic") => Some(true),
                Some(_) => None,
                None => Some(d.radars.iter().all(|r| {
                    boresight_publisher::source::SourceSpec::parse(&r.source)
                        .map(|s| s.is_recorded())
                        .unwrap_or(false)
                })),
            })
        }
        None => Ok(Some(load(&common.scenario)?.speed <= 0.0)),
    }
}

fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    println!(
        "{}",
        serde_json::to_string(value).context("serialising the result")?
    );
    Ok(())
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    // Every log line of a role says which process it is ("publisher{radar=3}: ..."), so the
    // children's lines on the launcher's standard error tell themselves apart.
    let span = match &cli.command {
        Command::Publisher(a) => tracing::info_span!("publisher", radar = a.radar),
        Command::Calibrator(_) => tracing::info_span!("calibrator"),
        Command::Integrator(_) => tracing::info_span!("integrator"),
        Command::Run(_) => tracing::info_span!("run"),
        Command::Demo(_) => tracing::info_span!("demo"),
        Command::Bench { .. } => tracing::info_span!("bench"),
    };
    let _entered = span.enter();
    // A role started by hand ends with 143 (SIGTERM) or 130 (SIGINT) after it persisted its
    // state and printed its result, as `run` and `demo` do.
    let role = matches!(
        cli.command,
        Command::Publisher(_) | Command::Calibrator(_) | Command::Integrator(_)
    );
    if role {
        crate::exit::watch_termination_signals_from_start();
    }
    match dispatch(cli.command) {
        Ok(code) if role && code == ExitCode::SUCCESS => {
            crate::exit::termination_signal_code().map_or(code, ExitCode::from)
        }
        Ok(code) => code,
        Err(e) => {
            eprintln!("boresight: error: {e:#}");
            ExitCode::from(crate::exit::code_of(&e))
        }
    }
}

fn dispatch(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Publisher(args) => publisher(args),
        Command::Calibrator(args) => calibrator(args),
        Command::Integrator(args) => integrator(args),
        Command::Run(args) => run(args),
        Command::Bench {
            which: BenchCommand::Perf(c),
        } => crate::bench_cli::dispatch(c),
        Command::Bench {
            which: BenchCommand::Accuracy(args),
        } => bench_accuracy(args),
        Command::Demo(args) => demo(args),
    }
}

/// `boresight publisher`: a deployed radar's feed (`--config`), or a simulated radar sent as
/// ASTERIX (`--emit`) or into shared memory.
fn publisher(args: PublisherArgs) -> anyhow::Result<ExitCode> {
    if let Some(path) = &args.common.config {
        return publish_deployed(&args, path);
    }
    let scenario = load(&args.common.scenario)?;
    if let Some(target) = &args.emit {
        return publish_emitted(&args, &scenario, target);
    }
    let PublisherArgs {
        common,
        radar,
        wait_subscribers,
        wait_timeout_s,
        apply_corrections,
        ..
    } = args;
    let cfg = boresight_publisher::PublisherConfig {
        prefix: common.prefix,
        radar_id: radar,
        scenario,
        wait_subscribers,
        wait_timeout: seconds("wait-timeout-s", wait_timeout_s, 0.0)?,
        apply_corrections,
    };
    let stats = boresight_publisher::run(&cfg)?;
    if common.json {
        print_json(&stats)?;
    } else {
        eprintln!(
            "publisher {}: {} plots in {} batches ({} watermarks) in {:.2} s{}",
            stats.radar_id,
            stats.plots_published,
            stats.batches,
            stats.watermarks,
            stats.wall_s,
            if stats.terminated {
                ", terminated early"
            } else {
                ""
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A radar of the deployment file at `path`: its source (recording or live feed) into shared memory.
fn publish_deployed(args: &PublisherArgs, path: &std::path::Path) -> anyhow::Result<ExitCode> {
    let radar = args.radar;
    let deployment = boresight_scenario::deployment::Deployment::from_file(path)?;
    let deployed = deployment
        .radar(radar)
        .with_context(|| format!("radar {radar} is not in {}", path.display()))?;
    let spec = boresight_publisher::source::SourceSpec::parse(&deployed.source)?;
    let mut source = boresight_publisher::source::SourceConfig::from_deployed(deployed);
    // A raw recording carries only times of day: `[recording] date` says which day.
    // Captures (pcap) carry their own dates, and a live feed is now.
    if matches!(spec, boresight_publisher::source::SourceSpec::File(_)) {
        if let Some(reference) = deployment.recording_reference_utc_ns() {
            source.reference_utc_ns = Some(reference);
        }
    }
    let cfg = boresight_publisher::feeds::FeedConfig {
        prefix: args.common.prefix.clone(),
        radar_id: radar,
        spec,
        source,
        wait_subscribers: args.wait_subscribers,
        wait_timeout: seconds("wait-timeout-s", args.wait_timeout_s, 0.0)?,
        duration: args
            .duration_s
            .map(|d| seconds("duration-s", d, 0.0))
            .transpose()?,
    };
    tracing::info!("reading {} ({})", deployed.source, deployed.site.name);
    let report = boresight_publisher::feeds::run_feed(&cfg)?;
    let s = &report.source;
    tracing::info!(
        "{} plots from {} datagrams, {} bytes; {} rejected",
        s.plots,
        s.datagrams,
        s.bytes,
        s.rejected.values().sum::<u64>()
    );
    if args.common.json {
        print_json(&report)?;
    } else {
        eprintln!(
            "publisher {radar}: {} plots from {}",
            report.publisher.plots_published, deployed.source
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A simulated radar sent as a real one would, as ASTERIX over UDP to `target`.
fn publish_emitted(
    args: &PublisherArgs,
    scenario: &Scenario,
    target: &str,
) -> anyhow::Result<ExitCode> {
    let radar = args.radar;
    tracing::info!("sending radar {radar} as ASTERIX to {target}");
    let report = boresight_publisher::feeds::run_emit(
        scenario,
        radar,
        target,
        args.sac,
        args.sic.unwrap_or(radar as u8),
    )?;
    if args.common.json {
        print_json(&report)?;
    } else {
        eprintln!(
            "publisher {radar}: {} plots in {} datagrams to {target}",
            report.publisher.plots_published, report.emit.datagrams
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `boresight calibrator`.
fn calibrator(args: CalibratorArgs) -> anyhow::Result<ExitCode> {
    let CalibratorArgs {
        common,
        state,
        resume,
        new_streams,
        estimator,
        publish_period_s,
    } = args;
    let (sites, origin) = radars_of(&common)?;
    let mut cfg = boresight_calibrator::CalibratorRoleConfig::new(&common.prefix, sites, origin);
    cfg.state_path = state;
    cfg.resume = resume;
    cfg.new_streams = new_streams;
    if !(publish_period_s.is_finite() && publish_period_s > 0.0 && publish_period_s <= MAX_SECONDS)
    {
        return Err(crate::exit::UsageError(format!(
            "--publish-period-s must be a positive number of seconds up to {MAX_SECONDS:e}, got {publish_period_s}"
        ))
        .into());
    }
    cfg.publish_period_s = publish_period_s;
    cfg.engine.estimator = estimator.kind();
    let report = boresight_calibrator::run(&cfg)?;
    if common.json {
        print_json(&report)?;
    } else {
        for r in &report.radars {
            eprintln!(
                "calibrator: radar {} bias {:+.4}° ± {} (CRLB {}) from {} samples, {}",
                r.id,
                r.estimated_azimuth_bias_deg,
                r.estimated_sigma_deg
                    .map_or("n/a".to_string(), |c| format!("{c:.4}°")),
                r.crlb_sigma_deg
                    .map_or("n/a".to_string(), |c| format!("{c:.4}°")),
                r.samples,
                r.state
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `boresight integrator`.
fn integrator(args: IntegratorArgs) -> anyhow::Result<ExitCode> {
    let IntegratorArgs {
        common,
        mode,
        fusion,
        gate_probability,
        wide_gate_m,
        cat062,
        cat062_sac,
        cat062_sic,
        wait_target_subscribers,
        wait_timeout_s,
    } = args;
    let (sites, origin) = radars_of(&common)?;
    let replay = is_replay(&common)?;
    let mode = match (mode, replay) {
        (Some(m), _) => m,
        (None, Some(true)) => IntegratorMode::Deterministic,
        (None, _) => IntegratorMode::Live,
    };
    if mode == IntegratorMode::Live && replay == Some(true) {
        // Recordings replay as fast as they are read, each radar minutes of measurement time
        // from the others: live delivery would reject most of them as time jumps.
        eprintln!("integrator: warning: --mode live on recordings (or an unpaced scenario): plots arrive out of time order and are rejected as time_jump; --mode deterministic orders them behind the watermarks");
    }
    let mut cfg = boresight_integrator::IntegratorRoleConfig::new(&common.prefix, sites, origin);
    cfg.wait_target_subscribers = wait_target_subscribers;
    cfg.wait_timeout = seconds("wait-timeout-s", wait_timeout_s, 0.0)?;
    cfg.cat062 = cat062.map(|d| (d, cat062_sac, cat062_sic));
    cfg.delivery = match mode {
        IntegratorMode::Live => boresight_wire::consumer::Delivery::Live,
        IntegratorMode::Deterministic => boresight_wire::consumer::Delivery::Deterministic {
            max_wait: DETERMINISTIC_MAX_WAIT,
        },
    };
    cfg.tracker = TrackerConfig::preset(fusion.into(), gate_probability, wide_gate_m);
    let report = boresight_integrator::run(&cfg)?;
    if common.json {
        print_json(&report)?;
    } else {
        eprintln!(
            "integrator: {} plots received, {} associated, {} initiated, {} rejected, {} lost; {} tracks confirmed; {} target updates",
            report.plots_received,
            report.plots_associated,
            report.plots_initiated,
            report.plots_rejected,
            report.lost,
            report.tracks_confirmed,
            report.target_updates_published
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `boresight bench accuracy`.
fn bench_accuracy(args: BenchAccuracyArgs) -> anyhow::Result<ExitCode> {
    use boresight_bench::accuracy;
    let BenchAccuracyArgs {
        seeds,
        first_seed,
        threads,
        min_crossing_angle_deg,
        estimator,
        scenarios,
        calibrator_config,
        plot_noise_scale,
        json,
    } = args;
    let base: boresight_calibrator::CalibratorConfig = match &calibrator_config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
        }
        None => Default::default(),
    };
    let scenarios = if scenarios.is_empty() {
        accuracy::default_scenarios()
    } else {
        scenarios
            .iter()
            .map(|p| {
                let name = p.file_stem().map_or_else(
                    || p.display().to_string(),
                    |s| s.to_string_lossy().into_owned(),
                );
                Ok((name, Scenario::load(Some(p))?))
            })
            .collect::<anyhow::Result<_>>()?
    };
    let args = accuracy::AccuracyArgs {
        seeds,
        first_seed,
        threads,
        scenarios,
    };
    let config = boresight_calibrator::CalibratorConfig {
        min_crossing_angle_deg,
        estimator: estimator.kind(),
        ..base
    };
    let started = std::time::Instant::now();
    let options = accuracy::SimulationOptions { plot_noise_scale };
    let report = accuracy::run_with_options(&args, &config, &options)?;
    if json {
        print_json(&report)?;
    } else {
        print!("{}", accuracy::render_text(&report));
    }
    eprintln!(
        "bench accuracy: {seeds} seeds in {:.1} s wall",
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

/// `boresight run`.
fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let RunArgs {
        config,
        json,
        duration_s: duration,
        timeout_s,
        prefix,
        quiet,
        report,
    } = args;
    let timeout = seconds("timeout-s", timeout_s, 1.0)?;
    if let Some(d) = duration {
        seconds("duration-s", d, 0.0)?;
    }
    let deployment = boresight_scenario::deployment::Deployment::from_file(&config)?;
    launcher::run_deployment(
        &deployment,
        &config,
        json,
        duration,
        timeout,
        prefix,
        !quiet,
        report.as_deref(),
    )
}

/// `boresight demo`.
fn demo(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let DemoArgs {
        scenario,
        json,
        timeout_s,
        prefix,
        quiet,
        report,
        estimator,
    } = args;
    let timeout = seconds("timeout-s", timeout_s, 1.0)?;
    let loaded = load(&scenario)?;
    let estimator = estimator.map(|e| e.kind().name());
    launcher::demo(
        &loaded,
        scenario.as_deref(),
        estimator,
        json,
        timeout,
        prefix,
        !quiet,
        report.as_deref(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// Every argument of every subcommand says what it is in `--help`.
    #[test]
    fn every_argument_has_help_text() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for a in cmd.get_arguments() {
                let id = a.get_id().as_str();
                if id == "help" || id == "version" || a.is_positional() && a.get_help().is_some() {
                    continue;
                }
                if a.get_help().is_none() && a.get_long_help().is_none() {
                    missing.push(format!("{path} --{}", a.get_long().unwrap_or(id)));
                }
            }
            for sub in cmd.get_subcommands() {
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&Cli::command(), "boresight", &mut missing);
        assert!(missing.is_empty(), "arguments without help: {missing:?}");
        Cli::command().debug_assert();
    }

    /// Durations are `--…-s` everywhere; `run --duration` stays as a hidden alias.
    #[test]
    fn durations_are_named_with_their_unit() {
        let cli =
            Cli::try_parse_from(["boresight", "run", "--config", "d.toml", "--duration", "5"])
                .expect("old name still parses");
        let Command::Run(args) = cli.command else {
            panic!("run")
        };
        assert_eq!(args.duration_s, Some(5.0));
        let cli = Cli::try_parse_from([
            "boresight",
            "run",
            "--config",
            "d.toml",
            "--duration-s",
            "7",
        ])
        .expect("new name");
        let Command::Run(args) = cli.command else {
            panic!("run")
        };
        assert_eq!(args.duration_s, Some(7.0));
        fn walk(cmd: &clap::Command, bad: &mut Vec<String>) {
            for a in cmd.get_arguments() {
                let long = a.get_long().unwrap_or("");
                let timed = ["duration", "timeout", "period"]
                    .iter()
                    .any(|w| long.contains(w));
                if timed && !long.ends_with("-s") {
                    bad.push(long.to_string());
                }
            }
            cmd.get_subcommands().for_each(|s| walk(s, bad));
        }
        let mut bad = Vec::new();
        walk(&Cli::command(), &mut bad);
        assert!(bad.is_empty(), "durations without a unit: {bad:?}");
    }
}
