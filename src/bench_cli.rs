//! `boresight bench latency | throughput | fusion`, and the hidden `bench peer`
//! that the benchmarks start their peer processes with. The benchmarks live in
//! `boresight_bench::{latency, throughput, fusion}`; this file only parses and prints
//! (and, for `fusion`, hands the bench the demo's evaluator: [`TruthEvaluator`]).

use crate::evaluation::TruthEvaluator;
use anyhow::Context as _;
use boresight_bench::{fusion, latency, peer, throughput};
use boresight_scenario::{Batching, Scenario};
use clap::Subcommand;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BatchingArg {
    /// One-plot samples.
    Plot,
    /// Per-sector slices.
    Sector,
}

#[derive(Subcommand, Debug)]
pub enum PerfCommand {
    /// End-to-end latency in one run: iceoryx2_hop (raw iceoryx2 pub/sub + event wake-up),
    /// udp_hop (CAT048 over UDP loopback) and pipeline (publisher → integrator → targets,
    /// calibrator running), as HDR percentiles and the ratios.
    Latency {
        /// Print the result as one JSON object on standard output.
        #[arg(long)]
        json: bool,
        /// Measured samples per part, after the warm-up.
        #[arg(long, default_value_t = 100_000)]
        samples: u64,
        /// Unmeasured samples first (default: a tenth of --samples, at least 100).
        #[arg(long)]
        warmup: Option<u64>,
        /// Spin on the subscribers instead of blocking in the WaitSet (for spare cores).
        #[arg(long)]
        spin: bool,
        /// Do not pin processes to CPUs.
        #[arg(long)]
        no_affinity: bool,
        /// Do not use SCHED_FIFO.
        #[arg(long)]
        no_realtime: bool,
        /// The pipeline's rate limiter: one plot every this many microseconds.
        #[arg(long, default_value_t = 200.0)]
        interval_us: f64,
        /// Aircraft in the pipeline's scenario.
        #[arg(long, default_value_t = 1_000)]
        aircraft: u32,
    },
    /// Highest zero-loss plots/s end to end (one-plot samples and sector slices; 100, 1,000
    /// and 10,000 aircraft), and the integrator's processing cost per plot.
    Throughput {
        /// Print the result as one JSON object on standard output.
        #[arg(long)]
        json: bool,
        /// Wall seconds of each pipeline run.
        #[arg(long, default_value_t = 10.0)]
        duration_s: f64,
        /// Picture sizes (simultaneous aircraft).
        #[arg(long, value_delimiter = ',', default_values_t = [100u32, 1_000, 10_000])]
        aircraft: Vec<u32>,
        /// How the publishers batch: one plot per sample, or one antenna sector per sample.
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [BatchingArg::Plot, BatchingArg::Sector])]
        batching: Vec<BatchingArg>,
        /// Timed plots of the in-process integrator cost, about.
        #[arg(long, default_value_t = 300_000)]
        cost_plots: u64,
        /// Only the in-process integrator cost (no pipeline runs).
        #[arg(long)]
        cost_only: bool,
    },
    /// The outside comparison: the same plots (same corrections, same plane measurements and
    /// covariances) through boresight's tracker and Stone Soup's GNN tracker (the test
    /// environment's Python), both scored by the demo's evaluator, side by side with the
    /// plots per second of each tracking loop.
    Fusion {
        /// Scenario file (TOML); default: the embedded default scenario.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Print the result as one JSON object on standard output.
        #[arg(long)]
        json: bool,
        /// Simulate only the first this many seconds of the scenario (Stone Soup tracks
        /// some tens of plots per second).
        #[arg(long)]
        duration_s: Option<f64>,
        /// The Python with Stone Soup; default: $BORESIGHT_PYTHON, else the checkout's
        /// .venv/bin/python (`bash scripts/setup-python.sh` creates it).
        #[arg(long)]
        python: Option<PathBuf>,
        /// Stone Soup's constant-velocity white-acceleration PSD, m²/s³.
        #[arg(long)]
        stonesoup_psd: Option<f64>,
        /// Stone Soup's M (updates of a holding track to confirm it).
        #[arg(long)]
        stonesoup_min_points: Option<u32>,
        /// Keep the interchange files (measurements, Stone Soup's tracks) in this directory.
        #[arg(long)]
        keep_dir: Option<PathBuf>,
    },
    /// A benchmark's peer process (started by the benchmarks themselves).
    #[command(hide = true)]
    Peer {
        /// The peer's role, as JSON.
        #[arg(long)]
        config: String,
    },
}

pub fn dispatch(cmd: PerfCommand) -> anyhow::Result<ExitCode> {
    let exe = || std::env::current_exe().context("locating the boresight binary");
    match cmd {
        PerfCommand::Latency {
            json,
            samples,
            warmup,
            spin,
            no_affinity,
            no_realtime,
            interval_us,
            aircraft,
        } => {
            let mut args = latency::LatencyArgs::new(exe()?);
            args.samples = samples.max(1);
            args.warmup = warmup;
            args.knobs = peer::Knobs {
                affinity: !no_affinity,
                realtime: !no_realtime,
                spin,
            };
            args.interval_us = interval_us;
            args.aircraft = aircraft.max(1);
            let started = std::time::Instant::now();
            let report = latency::run(&args)?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", latency::render_text(&report));
            }
            eprintln!(
                "bench latency: {:.1} s wall",
                started.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        PerfCommand::Throughput {
            json,
            duration_s,
            aircraft,
            batching,
            cost_plots,
            cost_only,
        } => {
            let mut args = throughput::ThroughputArgs::new(exe()?);
            args.duration_s = duration_s.max(0.1);
            args.aircraft = aircraft;
            args.batchings = batching
                .iter()
                .map(|b| match b {
                    BatchingArg::Plot => Batching::Plot,
                    BatchingArg::Sector => Batching::Sector,
                })
                .collect();
            args.cost_plots = cost_plots;
            args.pipeline = !cost_only;
            let started = std::time::Instant::now();
            let report = throughput::run(&args)?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", throughput::render_text(&report));
            }
            eprintln!(
                "bench throughput: {:.1} s wall",
                started.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        PerfCommand::Fusion {
            scenario,
            json,
            duration_s,
            python,
            stonesoup_psd,
            stonesoup_min_points,
            keep_dir,
        } => {
            let name = scenario
                .as_ref()
                .and_then(|p| p.file_stem())
                .map_or_else(|| "default".into(), |s| s.to_string_lossy().into_owned());
            let mut scn = Scenario::load(scenario.as_deref())?;
            if let Some(d) = duration_s {
                if !(d.is_finite() && d > 0.0) {
                    anyhow::bail!("--duration-s must be positive, got {d}");
                }
                scn.duration_s = scn.duration_s.min(d);
            }
            let started = std::time::Instant::now();
            let truth = TruthEvaluator::simulate(&scn);
            let metrics = |t: &[boresight_wire::Target]| truth.metrics(t);
            let scorer = fusion::Scorer {
                metrics: &metrics,
                aircraft_observed: truth.intervals.len(),
                scan_window_ns: truth.scan_window_ns,
            };
            let tracker = boresight_integrator::TrackerConfig::corrected_tight_gate();
            let longest_scan_s = scn
                .radars
                .iter()
                .map(|r| r.site.scan_period_s)
                .fold(0.0, f64::max);
            let mut stonesoup = fusion::StoneSoupConfig::like(&tracker, longest_scan_s);
            if let Some(q) = stonesoup_psd {
                stonesoup.accel_psd_m2_per_s3 = q;
            }
            if let Some(m) = stonesoup_min_points {
                stonesoup.min_points = m.max(1);
            }
            let args = fusion::FusionArgs {
                python: python.unwrap_or_else(default_python),
                stonesoup,
                tracker,
                calibrator: boresight_calibrator::CalibratorConfig::default(),
                correction_period_s: 1.0,
                keep_dir,
            };
            let run = fusion::run(&name, &scn, &truth.run.plots, &scorer, &args)?;
            if json {
                println!("{}", serde_json::to_string(&run.comparison)?);
            } else {
                print!("{}", fusion::render_text(&run.comparison));
            }
            eprintln!(
                "bench fusion: {:.1} s wall",
                started.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        PerfCommand::Peer { config } => {
            peer::run_peer(&config)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// $BORESIGHT_PYTHON, else the checkout's `.venv/bin/python` (scripts/setup-python.sh).
fn default_python() -> PathBuf {
    std::env::var_os("BORESIGHT_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"))
}
