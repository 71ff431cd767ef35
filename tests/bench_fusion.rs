//! `boresight bench fusion` through the real binary on a tiny scenario: the demo's
//! evaluator scores both trackers and the JSON has both sides; a missing Python is a clear
//! error. The venv's Python is required (scripts/setup-python.sh; scripts/test.sh sets
//! BORESIGHT_PYTHON): a missing one fails the test, it is never skipped.

mod common;

use std::path::PathBuf;
use std::time::Duration;

fn python() -> String {
    let p = std::env::var_os("BORESIGHT_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"));
    assert!(
        p.exists(),
        "the test environment's Python is missing ({}): run `bash scripts/setup-python.sh` \
         (scripts/test.sh does) or set BORESIGHT_PYTHON",
        p.display()
    );
    p.display().to_string()
}

#[test]
fn bench_fusion_prints_both_trackers_scored_by_the_demo_evaluator() {
    let python = python();
    let dir = common::scratch("bench_fusion");
    let scenario = common::write(&dir, "short.toml", &common::short_scenario(30.0, 6, 0.0));
    let out = common::run(
        &[
            "bench",
            "fusion",
            "--scenario",
            scenario.to_str().unwrap(),
            "--python",
            &python,
            "--json",
        ],
        Duration::from_secs(300),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "bench fusion failed: {stderr}");
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("one JSON object");
    assert_eq!(v["scenario"], "short");
    assert_eq!(v["aircraft_observed"], 6);
    let fed = v["plots_fed"].as_u64().unwrap();
    assert!(fed > 100, "{fed} plots fed");
    for side in ["boresight", "stonesoup"] {
        let s = &v[side];
        assert_eq!(s["plots"].as_u64(), Some(fed), "{side}");
        assert!(
            s["metrics"]["confirmed_tracks"].as_u64().unwrap() > 0,
            "{side}"
        );
        for key in [
            "completeness",
            "false_merge_rate",
            "split_rate",
            "rmse_m",
            "tracks_per_aircraft",
            "false_track_time_fraction",
        ] {
            let x = s["metrics"][key].as_f64().unwrap_or(f64::NAN);
            assert!(x.is_finite() && x >= 0.0, "{side}.{key} = {x}");
        }
        assert!(s["plots_per_s"].as_f64().unwrap() > 0.0, "{side}");
    }
    assert!(v["speed_ratio"].as_f64().unwrap() > 0.0);
}

#[test]
fn bench_fusion_without_python_names_the_set_up_script() {
    let out = common::run(
        &[
            "bench",
            "fusion",
            "--duration-s",
            "5",
            "--python",
            "/nonexistent/boresight/python",
        ],
        Duration::from_secs(120),
    );
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("setup-python.sh"), "{stderr}");
}
