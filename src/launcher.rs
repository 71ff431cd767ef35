//! `boresight demo` and `boresight run`: start one publisher per radar, the calibrator and
//! the integrator as separate OS processes under an iceoryx2 prefix of their own, watch
//! them, stop them all when the run ends or one fails (and on Ctrl-C), always reap them,
//! leave no shared memory behind, and print the report.
//!
//! Both commands build one [`Plan`] (from the scenario or from the deployment file) and
//! [`launch`] executes it; the processes' life (spawn, stop, reap) is `boresight_lifecycle`'s.

use crate::report;
use anyhow::{bail, Context};
use boresight_calibrator::CalibratorReport;
use boresight_integrator::IntegratorReport;
use boresight_lifecycle::{
    last_json_line, remove_leftovers, stop_all, unique_prefix, ManagedProcess, RunDir, STOP_GRACE,
};
use boresight_publisher::PublisherStats;
use boresight_scenario::deployment::Deployment;
use boresight_scenario::Scenario;
use boresight_wire::services::TARGETS_SERVICE;
use boresight_wire::{monotonic_ns, RadarId, Services, Target};
use iceoryx2::prelude::*;
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The processes of one run; dropping it stops and reaps whatever still runs, so that no
/// way out of a run (`?` included) leaves a child behind.
struct Fleet(Vec<ManagedProcess>);

impl Fleet {
    /// SIGTERM to all, [`STOP_GRACE`], SIGKILL to the rest, reap all.
    fn stop_all(&mut self) {
        stop_all(&mut self.0, STOP_GRACE);
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        self.stop_all();
    }
}

/// A role of the pipeline as the launcher starts it: its subcommand, its name in messages,
/// and the result it must print as its last JSON line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Prints a [`CalibratorReport`].
    Calibrator,
    /// Prints an [`IntegratorReport`].
    Integrator,
    /// One radar's publisher; prints its statistics (kept as JSON: `boresight demo` reads
    /// them as [`PublisherStats`], `boresight run` reports them as they are).
    Publisher(RadarId),
}

impl Role {
    fn subcommand(self) -> &'static str {
        match self {
            Role::Calibrator => "calibrator",
            Role::Integrator => "integrator",
            Role::Publisher(_) => "publisher",
        }
    }

    fn name(self) -> String {
        match self {
            Role::Publisher(id) => format!("publisher {id}"),
            other => other.subcommand().to_string(),
        }
    }
}

/// One process of a plan: its role, the arguments only it gets, and whether to stop it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedProcess {
    pub role: Role,
    pub args: Vec<String>,
    /// Stop it (SIGTERM: a publisher ends its streams cleanly) this long after the start.
    pub stop_after: Option<Duration>,
}

/// The calibrator's state file, in the run's directory or in `[calibrator] state_dir`.
pub const CALIBRATOR_STATE_FILE: &str = "calibrator-state.json";

/// What a run starts and what it expects of it. Every process gets
/// `ROLE --prefix P --json RADAR_ARGS` and then its own arguments; the calibrator also
/// `--state FILE`, a file in the run's own directory (it persists its state as it would in
/// service). Each must exit with 0 and print its result as its last JSON line; the run
/// ends when all of them ended, and fails as soon as one fails.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Arguments that name the radars to every role: `--scenario FILE` or `--config FILE`.
    pub radar_args: Vec<String>,
    /// Started in this order.
    pub processes: Vec<PlannedProcess>,
    /// A progress line on standard error while the run goes (only on a terminal).
    pub progress: bool,
}

impl Plan {
    /// `boresight demo`: the simulated scenario (the embedded default when `scenario_path`
    /// is `None`).
    pub fn from_scenario(
        scenario: &Scenario,
        scenario_path: Option<&Path>,
        progress: bool,
    ) -> Self {
        let mut radar_args = Vec::new();
        if let Some(p) = scenario_path {
            radar_args.push("--scenario".into());
            radar_args.push(p.display().to_string());
        }
        // Live mode is for paced radars. With speed = 0 every publisher runs as fast as it can,
        // minutes of measurement time apart from the others, so the integrator orders the plots
        // behind the watermarks (deterministic), as a replay must.
        let mode = if scenario.speed > 0.0 {
            "live"
        } else {
            "deterministic"
        };
        Self::pipeline(
            radar_args,
            mode,
            scenario.radar_ids().into_iter().map(|id| (id, Vec::new())),
            None,
            progress,
        )
    }

    /// `boresight run --config FILE`: real radar sources. With `duration` the publishers
    /// read their sources for that long.
    pub fn from_deployment(
        deployment: &Deployment,
        config_path: &Path,
        duration: Option<f64>,
        progress: bool,
    ) -> Self {
        // Recordings are replays: ordered behind the watermarks. Live feeds: on arrival.
        // `[integrator] mode` overrides.
        let mode = match deployment.integrator.mode.as_deref() {
            Some(m) => m,
            None if all_sources_recorded(deployment) => "deterministic",
            None => "live",
        };
        let mut duration_args = Vec::new();
        if let Some(d) = duration {
            duration_args.push("--duration-s".into());
            duration_args.push(d.to_string());
        }
        // Belt and braces for live sources: the publishers stop themselves after `duration`.
        // The CLI checked `duration` (finite, at most 1e9 s); a bad value here stops nothing.
        let stop_publishers_after =
            duration.and_then(|d| Duration::try_from_secs_f64(d.max(0.0) + 5.0).ok());
        let mut plan = Self::pipeline(
            vec!["--config".into(), config_path.display().to_string()],
            mode,
            deployment
                .radars
                .iter()
                .map(|r| (r.site.id, duration_args.clone())),
            stop_publishers_after,
            progress,
        );
        let integrator_args = deployment_integrator_args(deployment);
        for p in plan
            .processes
            .iter_mut()
            .filter(|p| p.role == Role::Integrator)
        {
            p.args.extend(integrator_args.iter().cloned());
        }
        // [calibrator] state_dir: the state is kept there across runs, and a restart
        // continues the registration from it (said in the calibrator's log and report).
        match &deployment.calibrator_state_dir {
            Some(dir) => plan.with_calibrator_args([
                "--state".to_string(),
                dir.join(CALIBRATOR_STATE_FILE).display().to_string(),
                "--resume".to_string(),
                "--new-streams".to_string(),
            ]),
            None => plan,
        }
    }

    /// The plan with `args` added to the calibrator's own arguments (`--estimator joint`).
    pub fn with_calibrator_args(mut self, args: impl IntoIterator<Item = String>) -> Self {
        let args: Vec<String> = args.into_iter().collect();
        for p in self
            .processes
            .iter_mut()
            .filter(|p| p.role == Role::Calibrator)
        {
            p.args.extend(args.iter().cloned());
        }
        self
    }

    /// The arguments `planned` is started with, under `prefix`, the calibrator keeping its
    /// state in `state_file`.
    fn command_line(
        &self,
        planned: &PlannedProcess,
        prefix: &str,
        state_file: &str,
    ) -> Vec<String> {
        let mut args = vec![
            planned.role.subcommand().to_string(),
            "--prefix".into(),
            prefix.to_string(),
            "--json".into(),
        ];
        args.extend(self.radar_args.iter().cloned());
        args.extend(planned.args.iter().cloned());
        // Unless the deployment keeps the state elsewhere ([calibrator] state_dir).
        if planned.role == Role::Calibrator && !planned.args.iter().any(|a| a == "--state") {
            args.extend(["--state".to_string(), state_file.to_string()]);
        }
        args
    }

    /// The pipeline, whatever feeds it: the calibrator, the integrator (ordering the plots
    /// per `mode`, waiting for the launcher's target subscriber), then one publisher per
    /// radar (with its extra arguments), each waiting for both consumers.
    fn pipeline(
        radar_args: Vec<String>,
        mode: &str,
        radars: impl IntoIterator<Item = (RadarId, Vec<String>)>,
        stop_publishers_after: Option<Duration>,
        progress: bool,
    ) -> Self {
        let consumers = 2;
        let mut processes = vec![
            PlannedProcess {
                role: Role::Calibrator,
                args: Vec::new(),
                stop_after: None,
            },
            PlannedProcess {
                role: Role::Integrator,
                args: vec![
                    "--mode".into(),
                    mode.into(),
                    "--wait-target-subscribers".into(),
                    "1".into(),
                ],
                stop_after: None,
            },
        ];
        for (id, extra) in radars {
            let mut args = vec![
                "--radar".into(),
                id.to_string(),
                "--wait-subscribers".into(),
                consumers.to_string(),
            ];
            args.extend(extra);
            processes.push(PlannedProcess {
                role: Role::Publisher(id),
                args,
                stop_after: stop_publishers_after,
            });
        }
        Self {
            radar_args,
            processes,
            progress,
        }
    }
}

/// The integrator's arguments from the deployment file's `[integrator]` and `[output]`.
fn deployment_integrator_args(deployment: &Deployment) -> Vec<String> {
    let mut args = Vec::new();
    let i = &deployment.integrator;
    if let Some(f) = &i.fusion {
        args.extend(["--fusion".to_string(), f.clone()]);
    }
    if let Some(p) = i.gate_probability {
        args.extend(["--gate-probability".to_string(), p.to_string()]);
    }
    if let Some(w) = i.wide_gate_m {
        args.extend(["--wide-gate-m".to_string(), w.to_string()]);
    }
    if let Some(o) = &deployment.output {
        args.extend([
            "--cat062".to_string(),
            o.destination.clone(),
            "--cat062-sac".to_string(),
            o.sac.to_string(),
            "--cat062-sic".to_string(),
            o.sic.to_string(),
        ]);
    }
    args
}

/// Whether every radar of the deployment reads a recording (the run then ends when they
/// are exhausted).
fn all_sources_recorded(deployment: &Deployment) -> bool {
    deployment.radars.iter().all(|r| {
        boresight_publisher::source::SourceSpec::parse(&r.source)
            .map(|s| s.is_recorded())
            .unwrap_or(false)
    })
}

/// What the processes reported.
pub struct FleetResult {
    /// Each publisher's last JSON line, parsed.
    pub publishers: Vec<serde_json::Value>,
    pub calibrator: CalibratorReport,
    pub integrator: IntegratorReport,
    pub targets: Vec<Target>,
    pub latency: boresight_wire::Percentiles,
    pub wall_s: f64,
}

/// Runs a plan; the exit code is non-zero when a child failed.
pub fn launch(
    plan: &Plan,
    prefix: Option<String>,
    timeout: Duration,
    finish: impl FnOnce(FleetResult) -> anyhow::Result<ExitCode>,
) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let prefix = prefix.unwrap_or_else(|| unique_prefix("bsd"));
    boresight_wire::services::config_with_prefix(&prefix)?;
    // One run per prefix: a second one is refused at once, and never sweeps the first's
    // shared memory. Held until the run's own sweep is done.
    let _lock = boresight_lifecycle::PrefixLock::acquire(&prefix)?;
    // With the lock ours, whatever carries the prefix is stale (a killed earlier run).
    let stale = remove_leftovers(&prefix);
    if stale > 0 {
        tracing::warn!(
            "removed {stale} stale shared-memory entries of an earlier run under prefix {prefix}"
        );
    }
    let result = run_fleet(plan, &prefix, timeout, started);
    // Everything of ours is reaped by now: whatever iceoryx2 left is stale.
    remove_leftovers(&prefix);
    match result? {
        Outcome::Finished(r) => finish(*r),
        Outcome::ChildFailed(msg) => {
            tracing::error!("{msg}; stopped the others");
            Ok(ExitCode::from(crate::exit::FAILURE))
        }
        Outcome::Interrupted => {
            let code = crate::exit::termination_code();
            tracing::warn!("interrupted; stopped every process (exit {code})");
            Ok(ExitCode::from(code))
        }
    }
}

/// `boresight demo`: the simulated scenario through the whole pipeline, evaluated against the
/// truth; `estimator` (its `--estimator` name) is passed to the calibrator when given.
#[allow(clippy::too_many_arguments)]
pub fn demo(
    scenario: &Scenario,
    scenario_path: Option<&Path>,
    estimator: Option<&str>,
    json: bool,
    timeout: Duration,
    prefix: Option<String>,
    progress: bool,
    report_dir: Option<&Path>,
) -> anyhow::Result<ExitCode> {
    let plan = Plan::from_scenario(scenario, scenario_path, progress).with_calibrator_args(
        estimator
            .into_iter()
            .flat_map(|e| ["--estimator".to_string(), e.to_string()]),
    );
    launch(&plan, prefix, timeout, |r| {
        let publishers: Vec<PublisherStats> = r
            .publishers
            .iter()
            .map(|v| serde_json::from_value(v.clone()))
            .collect::<Result<_, _>>()
            .context("a publisher's result")?;
        let truth = crate::evaluation::TruthEvaluator::simulate(scenario);
        let runs = crate::evaluation::fusion_runs(scenario, &truth, &r.targets)?;
        let report = report::build(
            scenario,
            &publishers,
            &r.calibrator,
            &r.integrator,
            runs.block.clone(),
            r.latency,
            r.wall_s,
        );
        if let Some(dir) = report_dir {
            report::write_html(dir, &report, scenario, &truth, &runs, &r.targets)?;
            tracing::info!("report written to {}", dir.join("index.html").display());
        }
        let text = || boresight_report::text::render_text(&report);
        emit_report(&report, json, text, report::data_lost(&report.plots))
    })
}

enum Outcome {
    Finished(Box<FleetResult>),
    ChildFailed(String),
    Interrupted,
}

/// Executes any plan: starts its processes in order, watches them and the fused targets
/// until all ended (or one failed, the timeout passed, or a termination signal came), and
/// collects every process's result.
fn run_fleet(
    plan: &Plan,
    prefix: &str,
    timeout: Duration,
    started: Instant,
) -> anyhow::Result<Outcome> {
    let services = Services::open(prefix, "launcher")?;
    // The launcher subscribes to the fused targets (for the evaluator and the end-to-end
    // latency) before the integrator starts, so it sees every update.
    let mut target_subscriber = services.target_receiver()?;
    let target_listener = services.listener(&services.targets_event, TARGETS_SERVICE)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let _guard = waitset
        .attach_notification(&target_listener)
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    // After the WaitSet installed iceoryx2's handlers: which signal ends the run sets the exit code.
    crate::exit::watch_termination_signals();
    let mut collector = TargetCollector::new();
    let corrections = services.correction_subscriber()?;
    let mut progress =
        Progress::new(plan.progress && std::io::IsTerminal::is_terminal(&std::io::stderr()));
    // Made before the fleet, so it is removed only after every process was stopped.
    let run_dir = RunDir::in_temp(&format!("boresight-{prefix}"))?;
    let state = run_dir
        .path()
        .join(CALIBRATOR_STATE_FILE)
        .display()
        .to_string();
    let exe = std::env::current_exe().context("locating the boresight binary")?;
    let mut fleet = Fleet(Vec::new());
    for planned in &plan.processes {
        let name = planned.role.name();
        let child = ManagedProcess::spawn_prefixed(
            &name,
            &exe,
            &plan.command_line(planned, prefix, &state),
        )?;
        // One plain line per process, a contract scripts (and the tests) read the pids from.
        eprintln!("launcher: started {name} (pid {})", child.pid());
        fleet.0.push(child);
    }
    let mut stop_sent = vec![false; plan.processes.len()];

    loop {
        crate::exit::watch_termination_signals();
        let woke = waitset.wait_and_process_once_with_timeout(
            |_| {
                let _ = target_listener.try_wait(|_| {});
                CallbackProgression::Continue
            },
            Duration::from_millis(10),
        );
        // A stop and continue of the launcher interrupts the wait too: only SIGINT/SIGTERM
        // stop the run.
        if woke.as_ref().is_ok_and(|r| {
            boresight_wire::signals::classify(r) == boresight_wire::signals::Wake::Terminate
        }) {
            fleet.stop_all();
            return Ok(Outcome::Interrupted);
        }
        collector.drain(&mut target_subscriber);
        progress.update(&collector, &corrections);
        for ((planned, child), sent) in plan.processes.iter().zip(&mut fleet.0).zip(&mut stop_sent)
        {
            if !*sent && planned.stop_after.is_some_and(|d| started.elapsed() >= d) {
                *sent = true;
                child.terminate();
            }
        }
        let mut all_done = true;
        for c in &mut fleet.0 {
            match c.poll() {
                None => all_done = false,
                // A role ended by SIGTERM/SIGINT (the launcher's own stop of a live publisher,
                // or someone else's) exits 143/130 after printing its result: its report says
                // what it did not do (a terminated publisher is data lost), it is no failure.
                Some(exit) if exit.success() || ended_by_termination_request(&exit) => {}
                Some(exit) => {
                    let msg = format!("{} (pid {}) failed with {exit}", c.name(), c.pid());
                    fleet.stop_all();
                    return Ok(Outcome::ChildFailed(msg));
                }
            }
        }
        if all_done {
            break;
        }
        if started.elapsed() > timeout {
            fleet.stop_all();
            bail!(
                "the run exceeded {:.0} s; stopped every process",
                timeout.as_secs_f64()
            );
        }
    }

    collector.drain(&mut target_subscriber);
    progress.clear();
    let mut publishers = Vec::new();
    let mut calibrator = None;
    let mut integrator = None;
    for (planned, c) in plan.processes.iter().zip(&mut fleet.0) {
        let out = c.take_output();
        let line =
            last_json_line(&out).with_context(|| format!("{} printed no result", c.name()))?;
        match planned.role {
            Role::Publisher(_) => publishers.push(
                serde_json::from_str::<serde_json::Value>(line)
                    .with_context(|| format!("{}'s result", c.name()))?,
            ),
            Role::Calibrator => {
                let c = serde_json::from_str::<CalibratorReport>(line)
                    .context("calibrator's result")?;
                // The report's JSON carries it too; said here so a person sees it.
                if c.state_write_failures > 0 {
                    tracing::error!(
                        "the calibrator could not write its state {} times (last: {})",
                        c.state_write_failures,
                        c.state_last_error.as_deref().unwrap_or("unknown")
                    );
                }
                calibrator = Some(c);
            }
            Role::Integrator => {
                integrator = Some(
                    serde_json::from_str::<IntegratorReport>(line)
                        .context("integrator's result")?,
                );
            }
        }
    }
    let (Some(calibrator), Some(integrator)) = (calibrator, integrator) else {
        bail!("a consumer's result is missing");
    };
    let latency = collector.latency();
    Ok(Outcome::Finished(Box::new(FleetResult {
        publishers,
        calibrator,
        integrator,
        targets: collector.targets,
        latency,
        wall_s: started.elapsed().as_secs_f64(),
    })))
}

/// A role's exit after SIGTERM or SIGINT ended its loop (its result printed): 143 or 130.
fn ended_by_termination_request(exit: &boresight_lifecycle::Exit) -> bool {
    matches!(
        exit.code(),
        Some(c) if c == i32::from(crate::exit::SIGTERM) || c == i32::from(crate::exit::SIGINT)
    )
}

/// The progress line: simulated (measurement) time, fused plots per second, current estimates.
struct Progress {
    enabled: bool,
    last: Instant,
    last_count: usize,
    estimates: std::collections::BTreeMap<u16, (f64, u8)>,
}

impl Progress {
    fn new(enabled: bool) -> Self {
        Self {
            enabled,
            last: Instant::now(),
            last_count: 0,
            estimates: Default::default(),
        }
    }

    fn update(
        &mut self,
        collector: &TargetCollector,
        corrections: &boresight_wire::services::CorrectionSubscriber,
    ) {
        if !self.enabled {
            return;
        }
        while let Ok(Some(table)) = corrections.receive() {
            for c in table.payload() {
                self.estimates.insert(
                    c.radar_id,
                    (-c.azimuth_correction_rad.to_degrees(), c.state),
                );
            }
        }
        let dt = self.last.elapsed().as_secs_f64();
        if dt < 0.5 {
            return;
        }
        let rate = (collector.targets.len() - self.last_count) as f64 / dt;
        self.last = Instant::now();
        self.last_count = collector.targets.len();
        let first = collector.targets.first().map_or(0, |t| t.time_utc_ns);
        let t_s = collector
            .targets
            .iter()
            .map(|t| t.time_utc_ns)
            .max()
            .map_or(0.0, |t| (t - first) as f64 * 1e-9);
        let mut line =
            format!("\r[boresight] t = {t_s:7.1} s simulated | {rate:9.0} plots/s fused");
        for (id, (bias, state)) in &self.estimates {
            let mark = if *state == boresight_wire::CorrectionState::Converged as u8 {
                ""
            } else {
                "?"
            };
            line += &format!(" | radar {id}: {bias:+.4}°{mark}");
        }
        eprint!("{line}   ");
    }

    fn clear(&self) {
        if self.enabled {
            eprintln!();
        }
    }
}

/// Takes in the integrator's target updates: keeps them for the evaluator, and the time from
/// each update's newest plot's publication to its receipt here (CLOCK_MONOTONIC, comparable
/// across processes) for the end-to-end latency.
struct TargetCollector {
    targets: Vec<Target>,
    latency_ns: hdrhistogram::Histogram<u64>,
    ended: bool,
    rejected: u64,
}

impl TargetCollector {
    fn new() -> Self {
        Self {
            targets: Vec::new(),
            // 1 ns .. 10 min, 3 significant digits.
            latency_ns: hdrhistogram::Histogram::new_with_bounds(1, 600_000_000_000, 3)
                .unwrap_or_else(|_| {
                    hdrhistogram::Histogram::new(3).unwrap_or_else(|_| unreachable!())
                }),
            ended: false,
            rejected: 0,
        }
    }

    fn drain(&mut self, subscriber: &mut boresight_wire::services::TargetReceiver) {
        while let Ok(Some(sample)) = subscriber.receive() {
            let now = monotonic_ns();
            self.ended |=
                sample.user_header().flags & boresight_wire::TargetHeader::END_OF_STREAM != 0;
            for t in sample.payload() {
                if t.validate().is_err() {
                    self.rejected += 1;
                    continue;
                }
                if t.newest_plot_published_mono_ns > 0
                    && t.status() != Some(boresight_wire::TargetStatus::Deleted)
                {
                    let _ = self
                        .latency_ns
                        .record(now.saturating_sub(t.newest_plot_published_mono_ns).max(1));
                }
                self.targets.push(*t);
            }
        }
    }

    fn latency(&self) -> boresight_wire::Percentiles {
        boresight_wire::Percentiles::of(&self.latency_ns, boresight_wire::percentiles::NS_PER_US)
    }
}

/// `boresight run --config FILE`: the pipeline on real radar sources. Recorded sources are
/// replayed as fast as the pipeline takes them and the run ends when they are exhausted;
/// live sources run for `duration` (or until Ctrl-C).
// The command line's options, one argument each; the CLI calls it from one place.
#[allow(clippy::too_many_arguments)]
pub fn run_deployment(
    deployment: &Deployment,
    config_path: &Path,
    json: bool,
    duration: Option<f64>,
    timeout: Duration,
    prefix: Option<String>,
    progress: bool,
    report_dir: Option<&Path>,
) -> anyhow::Result<ExitCode> {
    // A recording that cannot be one (missing, a directory, a FIFO, empty) is refused before
    // any process starts, with the radar and the reason.
    for r in &deployment.radars {
        use boresight_publisher::source::{check_recording, SourceSpec};
        let spec = SourceSpec::parse(&r.source)?;
        if let SourceSpec::File(path) | SourceSpec::Pcap(path) = &spec {
            check_recording(path).map_err(|cause| {
                crate::exit::UsageError(format!("radar {} source {spec}: {cause}", r.site.id))
            })?;
        }
    }
    if !all_sources_recorded(deployment) && duration.is_none() {
        tracing::info!("live sources run until SIGINT/SIGTERM (or give --duration-s S)");
    }
    let plan = Plan::from_deployment(deployment, config_path, duration, progress);
    launch(&plan, prefix, timeout, |r| {
        let report = report::build_run(
            deployment,
            &r.publishers,
            &r.calibrator,
            &r.integrator,
            &r.targets,
            r.latency,
            r.wall_s,
        );
        if let Some(dir) = report_dir {
            report::write_run_html(dir, &report, deployment, &r.targets)?;
            tracing::info!("report written to {}", dir.join("index.html").display());
        }
        let text = || boresight_report::text::render_run_text(&report);
        // A radar whose stream stopped and never came back is data lost too (exit 3): the
        // report's `processes.integrator.radar_silences` says which and since when.
        let stopped: Vec<String> = r
            .integrator
            .radar_silences
            .iter()
            .filter(|s| s.silent_at_end)
            .map(|s| s.radar_id.to_string())
            .collect();
        if !stopped.is_empty() {
            tracing::warn!(
                "radars {} stopped sending and never came back (exit 3)",
                stopped.join(", ")
            );
        }
        let lost = report::data_lost(&report.plots) || !stopped.is_empty();
        emit_report(&report, json, text, lost)
    })
}

/// Prints a finished run's report (one JSON object with `--json`, else the text for a
/// person) and gives the exit code: 3 when data was lost ([`report::data_lost`]), so a
/// script cannot miss it.
fn emit_report<R: serde::Serialize>(
    report: &R,
    json: bool,
    text: impl FnOnce() -> String,
    data_lost: bool,
) -> anyhow::Result<ExitCode> {
    if json {
        println!("{}", serde_json::to_string(report)?);
    } else {
        print!("{}", text());
    }
    Ok(if !data_lost {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::exit::DATA_LOST)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command_lines(plan: &Plan) -> Vec<(String, String, Option<Duration>)> {
        plan.processes
            .iter()
            .map(|p| {
                (
                    p.role.name(),
                    plan.command_line(p, "P_", "/run/state.json").join(" "),
                    p.stop_after,
                )
            })
            .collect()
    }

    #[test]
    fn a_scenario_plan_starts_the_consumers_then_one_publisher_per_radar() {
        let scenario = Scenario::embedded_default();
        let plan = Plan::from_scenario(&scenario, Some(Path::new("/s.toml")), true);
        let common = "--prefix P_ --json --scenario /s.toml";
        let publisher = |id: u16| {
            (
                format!("publisher {id}"),
                format!("publisher {common} --radar {id} --wait-subscribers 2"),
                None,
            )
        };
        assert_eq!(
            command_lines(&plan),
            vec![
                (
                    "calibrator".into(),
                    format!("calibrator {common} --state /run/state.json"),
                    None
                ),
                (
                    "integrator".into(),
                    format!("integrator {common} --mode deterministic --wait-target-subscribers 1"),
                    None
                ),
                publisher(1),
                publisher(2),
                publisher(3),
            ]
        );
        assert!(plan.progress);
        // The embedded default has no file: the roles load their own embedded default.
        let plan = Plan::from_scenario(&scenario, None, false);
        assert!(plan.radar_args.is_empty());
        assert_eq!(
            plan.command_line(&plan.processes[0], "P_", "S"),
            ["calibrator", "--prefix", "P_", "--json", "--state", "S"]
        );
        // `boresight demo --estimator joint` passes it to the calibrator only.
        let joint = Plan::from_scenario(&scenario, None, false)
            .with_calibrator_args(["--estimator".into(), "joint".into()]);
        assert_eq!(
            joint.command_line(&joint.processes[0], "P_", "S"),
            [
                "calibrator",
                "--prefix",
                "P_",
                "--json",
                "--estimator",
                "joint",
                "--state",
                "S"
            ]
        );
        assert_eq!(joint.processes[1..], plan.processes[1..]);
        // Paced radars are live.
        let paced = Scenario {
            speed: 10.0,
            ..scenario
        };
        let plan = Plan::from_scenario(&paced, None, false);
        assert_eq!(
            plan.processes[1].args,
            ["--mode", "live", "--wait-target-subscribers", "1"]
        );
    }

    /// Two radars, 4 and 7, whose sources are `SOURCE4` and `SOURCE7`.
    const DEPLOYMENT_TEXT: &str = "[origin]\nlat_deg = 48.0\nlon_deg = 11.0\nalt_m = 0.0\n\
        [[radar]]\nid = 4\nname = \"R4\"\nsac = 0\nsic = 4\nlat_deg = 48.0\nlon_deg = 10.5\nalt_m = 300.0\n\
        sigma_range_m = 50.0\nsigma_azimuth_deg = 0.05\nsource = \"SOURCE4\"\n\
        [[radar]]\nid = 7\nname = \"R7\"\nsac = 0\nsic = 7\nlat_deg = 48.0\nlon_deg = 11.5\nalt_m = 300.0\n\
        sigma_range_m = 50.0\nsigma_azimuth_deg = 0.05\nsource = \"SOURCE7\"\n";

    fn deployment(sources: [&str; 2]) -> Deployment {
        let text = DEPLOYMENT_TEXT
            .replace("SOURCE4", sources[0])
            .replace("SOURCE7", sources[1]);
        Deployment::from_toml_str(&text, "test deployment").expect("deployment")
    }

    #[test]
    fn a_deployment_plan_reads_live_sources_for_the_duration() {
        let d = deployment(["udp://127.0.0.1:41004", "file:/rec/r7.ast"]);
        let plan = Plan::from_deployment(&d, Path::new("/d.toml"), Some(16.0), false);
        let common = "--prefix P_ --json --config /d.toml";
        let stop = Some(Duration::from_secs(21));
        let publisher = |id: u16| {
            (
                format!("publisher {id}"),
                format!("publisher {common} --radar {id} --wait-subscribers 2 --duration-s 16"),
                stop,
            )
        };
        assert_eq!(
            command_lines(&plan),
            vec![
                (
                    "calibrator".into(),
                    format!("calibrator {common} --state /run/state.json"),
                    None
                ),
                (
                    "integrator".into(),
                    format!("integrator {common} --mode live --wait-target-subscribers 1"),
                    None
                ),
                publisher(4),
                publisher(7),
            ]
        );
    }

    #[test]
    fn a_deployment_file_gives_the_integrator_its_output_and_settings() {
        let text = format!(
            "{}\n[output]\ncat062 = \"udp://239.255.0.62:8600\"\nsic = 9\n\n\
             [integrator]\nmode = \"live\"\nfusion = \"uncorrected-wide-gate\"\n\
             gate_probability = 0.95\nwide_gate_m = 1500.0\n",
            DEPLOYMENT_TEXT
                .replace("SOURCE4", "file:/rec/r4.ast")
                .replace("SOURCE7", "file:/rec/r7.ast")
        );
        let d = Deployment::from_toml_str(&text, "t").expect("deployment");
        let plan = Plan::from_deployment(&d, Path::new("/d.toml"), None, false);
        assert_eq!(
            plan.processes[1].args.join(" "),
            "--mode live --wait-target-subscribers 1 --fusion uncorrected-wide-gate \
             --gate-probability 0.95 --wide-gate-m 1500 \
             --cat062 udp://239.255.0.62:8600 --cat062-sac 0 --cat062-sic 9"
        );
        // Only the integrator gets them.
        assert!(plan.processes.iter().all(
            |p| p.role == Role::Integrator || !p.args.iter().any(|a| a.starts_with("--cat062"))
        ));
    }

    #[test]
    fn a_deployment_of_recordings_is_a_replay_without_a_stop() {
        let d = deployment(["pcap:/rec/r4.pcap", "file:/rec/r7.ast"]);
        assert!(all_sources_recorded(&d));
        let plan = Plan::from_deployment(&d, Path::new("/d.toml"), None, false);
        assert_eq!(
            plan.processes[1].args,
            ["--mode", "deterministic", "--wait-target-subscribers", "1"]
        );
        assert_eq!(
            plan.processes[2].args,
            ["--radar", "4", "--wait-subscribers", "2"]
        );
        assert!(plan.processes.iter().all(|p| p.stop_after.is_none()));
    }
}
