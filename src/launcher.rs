//! `boresight demo`: starts one publisher per radar, the calibrator and the
//! integrator as separate OS processes under an iceoryx2 prefix of its own,
//! watches them, stops them all when the run ends or one fails (and on
//! Ctrl-C), always reaps them, leaves no shared memory behind, and prints the
//! report.

use crate::report::{self, Report};
use crate::roles::RoleStats;
use anyhow::{bail, Context};
use boresight_calibrator::CalibratorReport;
use boresight_publisher::PublisherStats;
use boresight_scenario::Scenario;
use boresight_wire::Services;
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
        let mut child = Command::new(exe)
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
    fleet.children.push(Managed::spawn("integrator", &args("integrator", &[]))?);
    let consumers = 2;
    for id in scenario.radar_ids() {
        let extra = vec!["--radar".into(), id.to_string(), "--wait-subscribers".into(), consumers.to_string()];
        fleet.children.push(Managed::spawn(&format!("publisher {id}"), &args("publisher", &extra))?);
    }

    loop {
        if services.node.wait(Duration::from_millis(10)).is_err() {
            fleet.stop_all();
            return Ok(Outcome::Interrupted);
        }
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
            integrator = Some(serde_json::from_str::<RoleStats>(line).context("integrator's result")?);
        }
    }
    let (Some(calibrator), Some(integrator)) = (calibrator, integrator) else {
        bail!("a consumer's result is missing");
    };
    Ok(Outcome::Finished(Box::new(report::build(
        scenario,
        &publishers,
        &calibrator,
        &integrator,
        started.elapsed().as_secs_f64(),
    ))))
}
