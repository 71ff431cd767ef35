//! The calibrator is killed mid-run (SIGKILL: no chance to clean up), restarted,
//! and continues from its persisted state: sample count and estimate continue,
//! nothing is reset, and the rest of the pipeline keeps running meanwhile.

mod common;
use common::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn spawn(args: &[&str]) -> Child {
    Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn")
}

fn read_state(path: &std::path::Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// Total samples the weighted estimator has used, from a persisted state file.
fn persisted_epoch(state: &serde_json::Value) -> u64 {
    state["epoch"].as_u64().unwrap_or(0)
}

struct Reaper(Vec<Child>);
impl Drop for Reaper {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn killed_calibrator_resumes_from_its_persisted_state() {
    let dir = scratch("restart");
    let pfx = prefix("restart");
    // 300 s at 20 × real time: 15 s of wall time.
    let scenario = write(&dir, "s.toml", &short_scenario(300.0, 30, 20.0));
    let s = scenario.to_str().unwrap();
    // In a private directory the calibrator creates (0700).
    let state = dir.join("state").join("calibrator-state.json");
    let st = state.to_str().unwrap();
    let mut procs = Reaper(Vec::new());
    let calibrator = spawn(&[
        "calibrator",
        "--prefix",
        &pfx,
        "--scenario",
        s,
        "--state",
        st,
        "--json",
        "--publish-period-s",
        "5",
    ]);
    procs.0.push(calibrator);
    procs.0.push(spawn(&[
        "integrator",
        "--prefix",
        &pfx,
        "--scenario",
        s,
        "--json",
    ]));
    for r in ["1", "2", "3"] {
        procs.0.push(spawn(&[
            "publisher",
            "--prefix",
            &pfx,
            "--scenario",
            s,
            "--radar",
            r,
            "--wait-subscribers",
            "2",
            "--json",
        ]));
    }
    // Wait until the calibrator has persisted a state with samples (~100 s simulated).
    let start = Instant::now();
    let before = loop {
        if let Some(v) = read_state(&state) {
            if persisted_epoch(&v) >= 10 {
                break v;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no persisted state"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let _ = procs.0[0].kill();
    let _ = procs.0[0].wait();
    let killed_at_epoch = persisted_epoch(&before);
    std::thread::sleep(Duration::from_millis(500));
    let restarted = spawn(&[
        "calibrator",
        "--prefix",
        &pfx,
        "--scenario",
        s,
        "--state",
        st,
        // A state found is resumed only when asked.
        "--resume",
        "--json",
        "--publish-period-s",
        "5",
    ]);
    procs.0[0] = restarted;
    // Everything ends on its own once the publishers are through (outputs read meanwhile).
    let collecting: Vec<Collecting> = std::mem::take(&mut procs.0)
        .into_iter()
        .map(Collecting::new)
        .collect();
    let outputs: Vec<_> = collecting
        .into_iter()
        .map(|c| c.finish(Duration::from_secs(90)))
        .collect();
    sweep(&pfx);
    for o in &outputs {
        assert!(o.status.success(), "a process failed: {:?}", o.status);
    }
    let report = json(&outputs[0].stdout);
    assert_eq!(report["resumed"], true);
    assert!(
        report["last_epoch"].as_u64().unwrap() > killed_at_epoch,
        "epochs continue: {report}"
    );
    // The persisted samples are still counted, and new ones were added.
    let at_start = report["samples_at_start"].as_array().unwrap();
    assert_eq!(at_start.len(), 3);
    for r in report["radars"].as_array().unwrap() {
        let id = r["id"].as_u64().unwrap();
        let resumed_with = at_start.iter().find(|p| p[0].as_u64() == Some(id)).unwrap()[1]
            .as_u64()
            .unwrap();
        assert!(
            resumed_with > 50,
            "radar {id} resumed with {resumed_with} samples"
        );
        assert!(
            r["samples"].as_u64().unwrap() > resumed_with,
            "radar {id}: samples continue from {resumed_with}: {r}"
        );
        assert_eq!(r["state"], "converged", "{r}");
        let injected = match r["id"].as_u64().unwrap() {
            1 => 0.30,
            2 => -0.22,
            _ => 0.12,
        };
        let est = r["estimated_azimuth_bias_deg"].as_f64().unwrap();
        let crlb = r["crlb_sigma_deg"].as_f64().unwrap();
        assert!(
            (est - injected).abs() < 4.0 * crlb,
            "radar {}: {est} vs {injected} (σ {crlb})",
            r["id"]
        );
    }
    // The integrator kept running through the calibrator's death: it got every plot.
    let integrator = json(&outputs[1].stdout);
    assert_eq!(integrator["lost"].as_u64(), Some(0), "{integrator}");
}
