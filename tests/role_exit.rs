//! The roles started by hand (`boresight publisher|calibrator|integrator`) keep the command
//! line's exit-code contract (docs/deploying.md, "Exit codes"), as `run` and `demo` do:
//! SIGTERM ends them with 143 and SIGINT with 130, after they printed their result and
//! persisted their state.

mod common;
use common::*;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Starts `boresight ARGS…`, lets it settle, sends `signal`, and returns its exit code and
/// its standard output.
fn signalled(args: &[String], signal: i32) -> (Option<i32>, String, String) {
    let child = Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the role");
    let pid = child.id() as i32;
    let running = Collecting::new(child);
    // Waiting for its peers by then (none come).
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(pid, signal) };
    let out = running.finish(Duration::from_secs(30));
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn role_args(role: &str, pfx: &str, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [role, "--prefix", pfx, "--json"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

#[test]
fn hand_started_roles_exit_143_on_sigterm_and_130_on_sigint() {
    for (role, extra) in [("publisher", vec!["--radar", "1"]), ("integrator", vec![])] {
        for (signal, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
            let pfx = prefix(&format!("exit_{role}_{signal}"));
            let (got, stdout, stderr) = signalled(&role_args(role, &pfx, &extra), signal);
            sweep(&pfx);
            assert_eq!(got, Some(code), "{role} after signal {signal}: {stderr}");
            // Its result was printed before it ended.
            let result = json(stdout.as_bytes());
            if role == "publisher" {
                assert_eq!(result["terminated"], true, "{result}");
            } else {
                assert_eq!(result["ended"], "terminated", "{result}");
            }
        }
    }
}

#[test]
fn a_calibrator_persists_its_state_then_exits_143() {
    let dir = scratch("exit_cal");
    let state_dir = dir.join("state");
    let state = state_dir.join("calibrator-state.json");
    let pfx = prefix("exit_cal");
    let args = role_args(
        "calibrator",
        &pfx,
        &["--state", state.to_str().expect("path")],
    );
    let (got, stdout, stderr) = signalled(&args, libc::SIGTERM);
    sweep(&pfx);
    assert_eq!(got, Some(143), "{stderr}");
    let result = json(stdout.as_bytes());
    assert_eq!(result["ended"], "terminated", "{result}");
    let persisted = std::fs::read_to_string(&state).expect("the state was persisted");
    let persisted: serde_json::Value = serde_json::from_str(&persisted).expect("state JSON");
    assert!(persisted.get("epoch").is_some(), "{persisted}");

    // SIGINT: 130, and the state is there for a resume.
    let pfx = prefix("exit_cal_int");
    let args = role_args(
        "calibrator",
        &pfx,
        &["--state", state.to_str().expect("path"), "--resume"],
    );
    let (got, _, stderr) = signalled(&args, libc::SIGINT);
    sweep(&pfx);
    assert_eq!(got, Some(130), "{stderr}");
    assert!(stderr.contains("resuming from the state"), "{stderr}");
}
