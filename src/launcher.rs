//! `boresight demo`: starts one publisher per radar, the calibrator and the
//! integrator as separate OS processes under an iceoryx2 prefix of its own,
//! watches them, stops them all when the run ends or one fails (and on
//! Ctrl-C), always reaps them, leaves no shared memory behind, and prints the
//! report.

use crate::report::{self, Report};
use anyhow::{bail, Context};
use boresight_calibrator::CalibratorReport;
use boresight_publisher::PublisherStats;
use boresight_scenario::Scenario;
use boresight_integrator::IntegratorReport;
use boresight_wire::services::TARGETS_SERVICE;
use boresight_wire::{monotonic_ns, Services, Target};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, ExitCode, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Grace period between SIGTERM and SIGKILL when stopping children.
const STOP_GRACE: Duration = Duration::from_secs(3);

struct Managed {
    name: String,
    child: Child,
    stdout: Option<JoinHandle<String>>,
    status: Option<ExitStatus>,
}

impl Managed {
    fn spawn(name: &str, args: &[String]) -> anyhow::Result<Self> {
        let exe = std::env::current_exe().context("locating the boresight binary")?;
        let mut command = Command::new(exe);
        // A child must not outlive the launcher, even one killed with SIGKILL.
        // SAFETY: prctl in the forked child before exec only sets its parent-death signal.
        unsafe {
            use std::os::unix::process::CommandExt;
            command.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let mut child = command
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        let mut out = child.stdout.take();
        let stdout = std::thread::spawn(move || {
            let mut s = String::new();
            if let Some(o) = out.as_mut() {
                let _ = o.read_to_string(&mut s);
            }
            s
        });
        eprintln!("launcher: started {name} (pid {})", child.id());
        Ok(Self { name: name.to_string(), child, stdout: Some(stdout), status: None })
    }

    fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    fn terminate(&mut self) {
        if self.poll().is_none() {
            // SIGTERM lets the role end its loop and release its iceoryx2 resources.
            // SAFETY: kill(2) on the pid of a child we spawned and have not reaped yet.
            unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        }
    }

    fn kill(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
        }
    }

    /// Reaps the child (blocking) and returns its standard output.
    fn reap(&mut self) -> String {
        if self.status.is_none() {
            self.status = self.child.wait().ok();
        }
        self.stdout.take().and_then(|h| h.join().ok()).unwrap_or_default()
    }

    fn last_json_line(output: &str) -> Option<&str> {
        output.lines().rev().find(|l| l.trim_start().starts_with('{'))
    }
}

/// Children of one run; dropping it stops and reaps whatever still runs.
struct Fleet {
    children: Vec<Managed>,
}

impl Fleet {
    fn stop_all(&mut self) {
        for c in &mut self.children {
            c.terminate();
        }
        let deadline = Instant::now() + STOP_GRACE;
        while Instant::now() < deadline && self.children.iter_mut().any(|c| c.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(10));
        }
        for c in &mut self.children {
            c.kill();
        }
        for c in &mut self.children {
            c.reap();
        }
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        self.stop_all();
    }
}

/// Removes a directory of the run when the run ends, however it ends.
struct RemoveOnDrop(std::path::PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A prefix no other run on this host uses.
fn unique_prefix() -> String {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    format!("bsd{}x{:x}_", std::process::id(), nanos)
}

/// Removes what iceoryx2 left under `prefix` (after every process of the run ended).
pub fn remove_shared_memory(prefix: &str) -> usize {
    fn sweep(dir: &Path, prefix: &str, removed: &mut usize) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.flatten() {
            let path = e.path();
            let name = e.file_name();
            let matches = name.to_string_lossy().starts_with(prefix);
            if path.is_dir() && !matches {
                sweep(&path, prefix, removed);
            } else if matches {
                let ok = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
                if ok.is_ok() {
                    *removed += 1;
                }
            }
        }
    }
    let mut removed = 0;
    sweep(Path::new("/dev/shm"), prefix, &mut removed);
    sweep(Path::new("/tmp/iceoryx2"), prefix, &mut removed);
    removed
}

fn exit_text(s: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(sig)) => format!("signal {sig}"),
        _ => "unknown status".into(),
    }
}

/// Runs the demo; the exit code is non-zero when a child failed.
pub fn demo(
    scenario: &Scenario,
    scenario_path: Option<&Path>,
    json: bool,
    timeout: Duration,
    prefix: Option<String>,
) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let prefix = prefix.unwrap_or_else(unique_prefix);
    boresight_wire::services::config_with_prefix(&prefix)?;
    let result = run_fleet(scenario, scenario_path, &prefix, timeout, started);
    // Everything of ours is reaped by now: whatever iceoryx2 left is stale.
    remove_shared_memory(&prefix);
    let outcome = result?;
    match outcome {
        Outcome::Finished(report) => {
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", report::render_text(&report));
            }
            Ok(if report.plots.lost == 0 { ExitCode::SUCCESS } else { ExitCode::from(3) })
        }
        Outcome::ChildFailed(msg) => {
            eprintln!("launcher: {msg}; stopped the others");
            Ok(ExitCode::from(1))
        }
        Outcome::Interrupted => {
            eprintln!("launcher: interrupted; stopped every process");
            Ok(ExitCode::from(130))
        }
    }
}

enum Outcome {
    Finished(Box<Report>),
    ChildFailed(String),
    Interrupted,
}

fn run_fleet(
    scenario: &Scenario,
    scenario_path: Option<&Path>,
    prefix: &str,
    timeout: Duration,
    started: Instant,
) -> anyhow::Result<Outcome> {
    let services = Services::open(prefix, "launcher")?;
    // The launcher subscribes to the fused targets (for the evaluator and the end-to-end
    // latency) before the integrator starts, so it sees every update.
    let target_subscriber = services.target_subscriber()?;
    let target_listener = services.listener(&services.targets_event, TARGETS_SERVICE)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let _guard = waitset.attach_notification(&target_listener).map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let mut collector = TargetCollector::new();
    let mut common = vec!["--prefix".to_string(), prefix.to_string(), "--json".to_string()];
    if let Some(p) = scenario_path {
        common.push("--scenario".into());
        common.push(p.display().to_string());
    }
    let args = |role: &str, extra: &[String]| -> Vec<String> {
        let mut v = vec![role.to_string()];
        v.extend(common.iter().cloned());
        v.extend(extra.iter().cloned());
        v
    };
    let mut fleet = Fleet { children: Vec::new() };
    // The calibrator persists its state as it would in service; the file lives with the run.
    let state_dir = std::env::temp_dir().join(format!("boresight-{prefix}"));
    std::fs::create_dir_all(&state_dir).with_context(|| format!("creating {}", state_dir.display()))?;
    let _state_dir_guard = RemoveOnDrop(state_dir.clone());
    let state = state_dir.join("calibrator-state.json").display().to_string();
    fleet.children.push(Managed::spawn("calibrator", &args("calibrator", &["--state".into(), state]))?);
    // Live mode is for paced radars. With speed = 0 every publisher runs as fast as it can,
    // minutes of measurement time apart from the others, so the integrator orders the plots
    // behind the watermarks (deterministic), as a replay must.
    let mode = if scenario.speed > 0.0 { "live" } else { "deterministic" };
    fleet.children.push(Managed::spawn("integrator", &args("integrator", &["--mode".into(), mode.into()]))?);
    let consumers = 2;
    for id in scenario.radar_ids() {
        let extra = vec!["--radar".into(), id.to_string(), "--wait-subscribers".into(), consumers.to_string()];
        fleet.children.push(Managed::spawn(&format!("publisher {id}"), &args("publisher", &extra))?);
    }

    loop {
        let woke = waitset.wait_and_process_once_with_timeout(
            |_| {
                let _ = target_listener.try_wait(|_| {});
                CallbackProgression::Continue
            },
            Duration::from_millis(10),
        );
        if matches!(woke, Ok(WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt)) {
            fleet.stop_all();
            return Ok(Outcome::Interrupted);
        }
        collector.drain(&target_subscriber);
        let mut all_done = true;
        for c in &mut fleet.children {
            match c.poll() {
                None => all_done = false,
                Some(s) if s.success() => {}
                Some(s) => {
                    let msg = format!("{} (pid {}) failed with {}", c.name, c.child.id(), exit_text(s));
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
            bail!("the run exceeded {:.0} s; stopped every process", timeout.as_secs_f64());
        }
    }

    collector.drain(&target_subscriber);
    let mut publishers = Vec::new();
    let mut calibrator = None;
    let mut integrator = None;
    for c in &mut fleet.children {
        let out = c.reap();
        let line = Managed::last_json_line(&out).with_context(|| format!("{} printed no result", c.name))?;
        if c.name.starts_with("publisher") {
            publishers.push(serde_json::from_str::<PublisherStats>(line).with_context(|| format!("{}'s result", c.name))?);
        } else if c.name == "calibrator" {
            calibrator = Some(serde_json::from_str::<CalibratorReport>(line).context("calibrator's result")?);
        } else {
            integrator = Some(serde_json::from_str::<IntegratorReport>(line).context("integrator's result")?);
        }
    }
    let (Some(calibrator), Some(integrator)) = (calibrator, integrator) else {
        bail!("a consumer's result is missing");
    };
    let wall_s = started.elapsed().as_secs_f64();
    let truth = crate::evaluation::Truth::simulate(scenario);
    let fusion = crate::evaluation::fusion_block(scenario, &truth, &collector.targets)?;
    Ok(Outcome::Finished(Box::new(report::build(
        scenario,
        &publishers,
        &calibrator,
        &integrator,
        fusion,
        collector.latency(),
        wall_s,
    ))))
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
                .unwrap_or_else(|_| hdrhistogram::Histogram::new(3).unwrap_or_else(|_| unreachable!())),
            ended: false,
            rejected: 0,
        }
    }

    fn drain(&mut self, subscriber: &boresight_wire::services::TargetSubscriber) {
        while let Ok(Some(sample)) = subscriber.receive() {
            let now = monotonic_ns();
            self.ended |= sample.user_header().flags & boresight_wire::TargetHeader::END_OF_STREAM != 0;
            for t in sample.payload() {
                if t.validate().is_err() {
                    self.rejected += 1;
                    continue;
                }
                if t.newest_plot_published_mono_ns > 0 && t.status() != Some(boresight_wire::TargetStatus::Deleted) {
                    let _ = self.latency_ns.record(now.saturating_sub(t.newest_plot_published_mono_ns).max(1));
                }
                self.targets.push(*t);
            }
        }
    }

    fn latency(&self) -> report::LatencyReport {
        let h = &self.latency_ns;
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
        report::LatencyReport {
            p50: us(0.5),
            p90: us(0.9),
            p99: us(0.99),
            p999: us(0.999),
            max: h.max() as f64 / 1e3,
            samples: h.len(),
        }
    }
}
