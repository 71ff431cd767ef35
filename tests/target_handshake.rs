//! The integrator's handshake with its target consumers (`TargetsReady`): with
//! `--wait-target-subscribers N` it takes no plot in before N consumers proved their
//! subscriber connected, so no update can fall into the queue of an unconnected one.

mod common;
use boresight_wire::Services;
use common::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn an_integrator_waiting_for_a_consumer_that_never_comes_fails_clearly() {
    let dir = scratch("ths_none");
    let scenario = write(&dir, "s.toml", &short_scenario(60.0, 5, 0.0));
    let pfx = prefix("ths_none");
    let out = run(
        &[
            "integrator",
            "--prefix",
            &pfx,
            "--scenario",
            scenario.to_str().unwrap(),
            "--wait-target-subscribers",
            "1",
            "--wait-timeout-s",
            "0.5",
        ],
        Duration::from_secs(30),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail: {stderr}");
    assert!(
        stderr.contains("0 of 1 target consumers answered"),
        "{stderr}"
    );
    sweep(&pfx);
    assert!(shm_leftovers(&pfx).is_empty());
}

#[test]
fn a_consumer_that_subscribes_late_is_waited_for_and_answered() {
    let dir = scratch("ths_late");
    let scenario = write(&dir, "s.toml", &short_scenario(60.0, 5, 0.0));
    let pfx = prefix("ths_late");
    let child = Command::new(bin())
        .args([
            "integrator",
            "--prefix",
            &pfx,
            "--scenario",
            scenario.to_str().unwrap(),
        ])
        .args([
            "--wait-target-subscribers",
            "1",
            "--wait-timeout-s",
            "60",
            "--json",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start integrator");
    let pid = child.id() as i32;
    let integrator = Collecting::new(child);
    // Subscribe well after the integrator started: its repeated empty slice reaches us.
    std::thread::sleep(Duration::from_millis(400));
    let services = Services::open(&pfx, "ths_consumer").expect("services");
    let mut receiver = services.target_receiver().expect("receiver");
    let start = Instant::now();
    let mut empty_slices = 0;
    while !receiver.answered() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no target slice reached the late consumer"
        );
        if let Some(s) = receiver.receive().expect("receive") {
            assert!(s.payload().is_empty(), "no update before the handshake");
            empty_slices += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(empty_slices >= 1);
    // The integrator goes on to its plot intake; SIGTERM ends it cleanly.
    std::thread::sleep(Duration::from_millis(200));
    unsafe { libc::kill(pid, libc::SIGTERM) };
    let out = integrator.finish(Duration::from_secs(20));
    // A hand-started role ends a SIGTERM with 143 after its report (docs/deploying.md).
    assert_eq!(
        out.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = json(&out.stdout);
    assert_eq!(report["ended"], "terminated", "{report}");
    drop(receiver);
    drop(services);
    sweep(&pfx);
}
