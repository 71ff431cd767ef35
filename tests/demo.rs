//! Multi-process tests of the demo launcher: the real binary, real processes,
//! real shared memory, each test under its own iceoryx2 prefix.

mod common;
use common::*;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn short_demo_delivers_every_plot_and_leaves_no_shared_memory() {
    let dir = scratch("short");
    let pfx = prefix("short");
    let scenario = write(&dir, "s.toml", &short_scenario(180.0, 20, 0.0));
    let out = run(
        &[
            "demo",
            "--scenario",
            scenario.to_str().unwrap(),
            "--json",
            "--prefix",
            &pfx,
        ],
        Duration::from_secs(120),
    );
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(
        out.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = json(&out.stdout);
    let published = r["plots"]["published"].as_u64().unwrap();
    assert!(published > 1_000, "{published} plots");
    assert_eq!(r["plots"]["received"].as_u64(), Some(published));
    assert_eq!(r["plots"]["lost"].as_u64(), Some(0));
    assert_eq!(r["plots"]["rejected"].as_u64(), Some(0));
    assert_eq!(r["radars"].as_array().map(Vec::len), Some(3));
    // Each radar's count is what its publisher published.
    let per_radar: u64 = r["radars"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["plots_published"].as_u64().unwrap())
        .sum();
    assert_eq!(per_radar, published);
    assert_eq!(
        r["processes"]["calibrator"]["out_of_order"].as_u64(),
        Some(0),
        "deterministic delivery is ordered"
    );
    // The joint estimator's keys are there, with values: it is the default estimator.
    for radar in r["radars"].as_array().unwrap() {
        assert!(
            radar["injected_range_bias_m"]
                .as_f64()
                .is_some_and(f64::is_finite),
            "{radar}"
        );
        assert_eq!(radar["estimator"], "joint", "{radar}");
        for key in JOINT_KEYS {
            assert!(radar.get(key).is_some(), "{key} in {radar}");
        }
    }
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

/// The joint estimator's per-radar keys of the demo and run reports.
const JOINT_KEYS: [&str; 8] = [
    "estimated_range_bias_m",
    "estimated_range_sigma_m",
    "estimated_range_gain_ppm",
    "estimated_range_gain_sigma_ppm",
    "estimated_time_bias_s",
    "estimated_time_sigma_s",
    "crlb_range_sigma_m",
    "crlb_time_sigma_s",
];

#[test]
fn a_joint_demo_reports_the_range_and_time_estimates() {
    let dir = scratch("joint");
    let pfx = prefix("joint");
    let scenario = write(&dir, "s.toml", &short_scenario(180.0, 20, 0.0));
    let out = run(
        &[
            "demo",
            "--scenario",
            scenario.to_str().unwrap(),
            "--estimator",
            "joint",
            "--json",
            "--prefix",
            &pfx,
        ],
        Duration::from_secs(120),
    );
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(
        out.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = json(&out.stdout);
    for radar in r["radars"].as_array().unwrap() {
        assert_eq!(radar["estimator"], "joint", "{radar}");
        assert!(radar["injected_range_bias_m"].is_f64());
        for key in JOINT_KEYS {
            assert!(radar.get(key).is_some(), "{key} missing in {radar}");
        }
        // The default layout estimates the range offset and gain and the time offset.
        if radar["state"] != "unobservable" {
            for key in [
                "estimated_range_bias_m",
                "estimated_range_sigma_m",
                "crlb_range_sigma_m",
                "estimated_range_gain_ppm",
                "estimated_range_gain_sigma_ppm",
            ] {
                assert!(
                    radar[key].as_f64().is_some_and(f64::is_finite),
                    "{key} in {radar}"
                );
            }
        }
        for key in [
            "estimated_range_sigma_m",
            "estimated_time_sigma_s",
            "crlb_range_sigma_m",
            "crlb_time_sigma_s",
        ] {
            assert!(
                radar[key].is_null() || radar[key].as_f64().is_some_and(|x| x > 0.0),
                "{key} in {radar}"
            );
        }
    }
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

/// The method's claimed effect (M9), measured, with margins: with correction and a tight gate
/// at most 0.5 % false merges and splits and at least 97 % completeness; without, at least five
/// times the position error under the tight gate, and under the wide gate at least twice the
/// position error and more merges.
fn check_fusion_goals(r: &serde_json::Value) {
    let f = &r["fusion"];
    let get = |cfg: &str, key: &str| {
        f[cfg][key]
            .as_f64()
            .unwrap_or_else(|| panic!("{cfg}.{key} in {f}"))
    };
    let corrected = |k| get("corrected_tight_gate", k);
    assert!(corrected("false_merge_rate") <= 0.005, "{f}");
    assert!(corrected("split_rate") <= 0.005, "{f}");
    assert!(corrected("completeness") >= 0.97, "{f}");
    // Without correction the bias makes one aircraft several tracks under the tight gate (a
    // second track is dropped as a duplicate or breaks the first, so few splits are shown)
    // and its position far off ...
    assert!(
        get("uncorrected_tight_gate", "rmse_m") >= 5.0 * corrected("rmse_m"),
        "{f}"
    );
    // ... and the wide gate costs accuracy and merges neighbours.
    assert!(
        get("uncorrected_wide_gate", "rmse_m") >= 2.0 * corrected("rmse_m"),
        "{f}"
    );
    assert!(
        get("uncorrected_wide_gate", "false_merge_rate") > corrected("false_merge_rate"),
        "{f}"
    );
}

#[test]
fn same_scenario_and_seed_give_the_same_plot_stream() {
    let dir = scratch("determinism");
    let scenario = write(&dir, "s.toml", &short_scenario(120.0, 15, 0.0));
    let mut digests = Vec::new();
    for run_no in 0..2 {
        let pfx = prefix(&format!("det{run_no}"));
        let out = run(
            &[
                "demo",
                "--scenario",
                scenario.to_str().unwrap(),
                "--json",
                "--prefix",
                &pfx,
            ],
            Duration::from_secs(120),
        );
        sweep(&pfx);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r = json(&out.stdout);
        digests.push((
            r["processes"]["calibrator"]["delivery_digest"]
                .as_str()
                .unwrap()
                .to_string(),
            r["plots"]["published"].as_u64().unwrap(),
        ));
    }
    assert_eq!(
        digests[0], digests[1],
        "the ordered plot streams of two runs differ"
    );
    // And another seed gives another stream.
    let other = write(
        &dir,
        "o.toml",
        &short_scenario(120.0, 15, 0.0).replace("seed = 7", "seed = 8"),
    );
    let pfx = prefix("det_other");
    let out = run(
        &[
            "demo",
            "--scenario",
            other.to_str().unwrap(),
            "--json",
            "--prefix",
            &pfx,
        ],
        Duration::from_secs(120),
    );
    sweep(&pfx);
    let r = json(&out.stdout);
    assert_ne!(
        r["processes"]["calibrator"]["delivery_digest"]
            .as_str()
            .unwrap(),
        digests[0].0
    );
}

/// Starts a paced demo, reads the children's pids from its log, and returns them with the
/// scratch directory, which must outlive the demo (its children read the scenario file).
fn start_paced_demo(
    test: &str,
) -> (
    std::process::Child,
    Vec<(String, u32)>,
    String,
    BufReader<std::process::ChildStderr>,
    Scratch,
) {
    let dir = scratch(test);
    let pfx = prefix(test);
    // 10 × real time for 600 s: a minute of wall time, far longer than the test needs.
    let scenario = write(&dir, "s.toml", &short_scenario(600.0, 20, 10.0));
    let mut child = Command::new(bin())
        .args([
            "demo",
            "--scenario",
            scenario.to_str().unwrap(),
            "--json",
            "--prefix",
            &pfx,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start demo");
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut pids = Vec::new();
    let mut line = String::new();
    while pids.len() < 5 {
        line.clear();
        if stderr.read_line(&mut line).unwrap_or(0) == 0 {
            break;
        }
        // "launcher: started publisher 2 (pid 1234)"
        if let Some(rest) = line.trim().strip_prefix("launcher: started ") {
            if let Some((name, pid)) = rest.rsplit_once(" (pid ") {
                pids.push((name.to_string(), pid.trim_end_matches(')').parse().unwrap()));
            }
        }
    }
    assert_eq!(pids.len(), 5, "expected 5 children, saw {pids:?}");
    (child, pids, pfx, stderr, dir)
}

#[test]
fn killing_a_child_stops_the_rest_and_the_launcher_fails() {
    let (mut launcher, pids, pfx, mut stderr, _dir) = start_paced_demo("kill");
    std::thread::sleep(Duration::from_millis(1500));
    let (victim_name, victim) = pids
        .iter()
        .find(|(n, _)| n == "publisher 2")
        .cloned()
        .unwrap();
    // SAFETY: kill(2) on a process this test's child started; SIGKILL, no cleanup possible.
    unsafe { libc_kill(victim as i32, 9) };
    wait_with_deadline(&mut launcher, Duration::from_secs(30));
    let status = launcher.wait().unwrap();
    let mut rest = String::new();
    let _ = std::io::Read::read_to_string(&mut stderr, &mut rest);
    let deadline = Instant::now() + Duration::from_secs(5);
    while pids.iter().any(|(_, p)| alive(*p)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let survivors: Vec<_> = pids.iter().filter(|(_, p)| alive(*p)).cloned().collect();
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(
        !status.success(),
        "launcher must fail when {victim_name} dies"
    );
    assert!(
        rest.contains(&format!("{victim_name} (pid {victim}) failed")),
        "{rest}"
    );
    assert!(survivors.is_empty(), "still running: {survivors:?}");
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

#[test]
fn interrupting_the_launcher_stops_every_process() {
    let (mut launcher, pids, pfx, _stderr, _dir) = start_paced_demo("sigint");
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: SIGINT to the launcher this test started.
    unsafe { libc_kill(launcher.id() as i32, 2) };
    wait_with_deadline(&mut launcher, Duration::from_secs(30));
    let status = launcher.wait().unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let survivors: Vec<_> = pids.iter().filter(|(_, p)| alive(*p)).cloned().collect();
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert_eq!(status.code(), Some(130));
    assert!(survivors.is_empty(), "still running: {survivors:?}");
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

#[test]
fn bad_scenario_files_give_one_clear_error_line() {
    let dir = scratch("bad");
    let base = short_scenario(60.0, 5, 0.0);
    let cases = [
        (
            "missing",
            base.replacen("scan_period_s = 4.0\n", "", 1),
            "missing field `scan_period_s`",
        ),
        (
            "nan",
            base.replacen("sigma_range_m = 60.0", "sigma_range_m = nan", 1),
            "radar[1].sigma_range_m: must be a finite number",
        ),
        (
            "negative",
            base.replacen("sigma_range_m = 50.0", "sigma_range_m = -50.0", 1),
            "radar[0].sigma_range_m: must be positive, got -50",
        ),
        (
            "duplicate",
            base.replacen("id = 3", "id = 1", 1),
            "radar[2].id: duplicate radar id 1",
        ),
        (
            "no_overlap",
            base.replacen(
                "position_m = [50000.0, 100000.0, 480.0]",
                "position_m = [50000.0, 1500000.0, 480.0]",
                1,
            ),
            "radar 3 (C) overlaps no other radar's coverage",
        ),
        (
            "unknown_key",
            base.replacen("p_detect = 0.97", "p_detect = 0.97\ncolour = 1", 1),
            "unknown field `colour`",
        ),
    ];
    for (name, text, expected) in cases {
        let path = write(&dir, &format!("{name}.toml"), &text);
        let out = run(
            &["demo", "--scenario", path.to_str().unwrap()],
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{name}: {err}");
        assert!(lines[0].contains(expected), "{name}: {err}");
        assert!(
            lines[0].contains(&format!("{name}.toml")),
            "{name}: the error names the file: {err}"
        );
    }
    let out = run(
        &["demo", "--scenario", "/nonexistent/s.toml"],
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("cannot read scenario file /nonexistent/s.toml"),
        "{err}"
    );
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

#[test]
fn default_demo_estimates_every_bias_within_three_crlb_sigmas() {
    let pfx = prefix("default");
    let out = run(
        &["demo", "--json", "--prefix", &pfx],
        Duration::from_secs(300),
    );
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = json(&out.stdout);
    assert_eq!(r["plots"]["lost"].as_u64(), Some(0));
    assert_eq!(r["plots"]["published"], r["plots"]["received"]);
    for radar in r["radars"].as_array().unwrap() {
        assert_eq!(radar["state"], "converged", "{radar}");
        assert_eq!(radar["estimator"], "joint");
        let err = radar["error_in_crlb_sigmas"].as_f64().unwrap();
        assert!(err.abs() <= 3.0, "radar {}: {err} CRLB σ off", radar["id"]);
        // Both estimators are reported, with the bound beside them.
        assert!(radar["running_mean_bias_deg"].as_f64().unwrap().is_finite());
        assert!(radar["crlb_sigma_deg"].as_f64().unwrap() > 0.0);
    }
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    check_fusion_goals(&r);
}

#[test]
fn dense_pairs_fuse_without_merges_once_corrected() {
    let pfx = prefix("dense");
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/dense-pairs.toml");
    let out = run(
        &["demo", "--scenario", path, "--json", "--prefix", &pfx],
        Duration::from_secs(300),
    );
    sweep(&pfx);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = json(&out.stdout);
    assert_eq!(r["plots"]["lost"].as_u64(), Some(0));
    check_fusion_goals(&r);
}

/// The default scenario shortened, with range offsets, range gains and clock offsets on the
/// radars (scenarios/realistic.toml's values): (range_bias_m, range_gain_ppm, time_bias_s).
const IMPAIRMENTS: [(f64, f64, f64); 3] =
    [(60.0, 40.0, 0.25), (-45.0, -25.0, 0.0), (30.0, 15.0, -0.15)];

fn impaired_scenario(duration_s: f64, aircraft: u32) -> String {
    let mut text = short_scenario(duration_s, aircraft, 0.0);
    for (bias, gain, time) in IMPAIRMENTS {
        text = text.replacen(
            "range_bias_m = 0.0\n",
            &format!(
                "range_bias_m = {bias:?}\nrange_gain_ppm = {gain:?}\ntime_bias_s = {time:?}\n"
            ),
            1,
        );
    }
    assert!(!text.contains("range_bias_m = 0.0"), "every radar impaired");
    text
}

/// Every key a radar entry of the demo and run reports has for the joint estimator.
const RADAR_KEYS: [&str; 13] = [
    "estimated_azimuth_bias_deg",
    "estimated_sigma_deg",
    "crlb_sigma_deg",
    "estimated_range_bias_m",
    "estimated_range_sigma_m",
    "estimated_range_gain_ppm",
    "estimated_range_gain_sigma_ppm",
    "estimated_time_bias_s",
    "estimated_time_sigma_s",
    "crlb_range_sigma_m",
    "crlb_range_gain_sigma_ppm",
    "crlb_time_sigma_s",
    "state",
];

/// One radar entry's joint parameters against what was injected (time offsets relative to
/// their mean over the radars, as the estimator reports them): every key there, every value
/// finite, σ and bound positive, the σ not below the bound by more than the estimate of it
/// can wander (half), and the estimate within 5 reported σ of the truth.
fn check_joint_entry(radar: &serde_json::Value, injected: (f64, f64, f64, f64), mean_time_s: f64) {
    for key in RADAR_KEYS {
        assert!(radar.get(key).is_some(), "{key} missing in {radar}");
    }
    let state = radar["state"].as_str().expect("state");
    assert!(
        ["warming_up", "converged", "model_mismatch"].contains(&state),
        "{state}: {radar}"
    );
    assert_eq!(radar["estimator"], "joint");
    let (az, range, gain, time) = injected;
    for (value, sigma, bound, truth) in [
        (
            "estimated_azimuth_bias_deg",
            "estimated_sigma_deg",
            "crlb_sigma_deg",
            az,
        ),
        (
            "estimated_range_bias_m",
            "estimated_range_sigma_m",
            "crlb_range_sigma_m",
            range,
        ),
        (
            "estimated_range_gain_ppm",
            "estimated_range_gain_sigma_ppm",
            "crlb_range_gain_sigma_ppm",
            gain,
        ),
        (
            "estimated_time_bias_s",
            "estimated_time_sigma_s",
            "crlb_time_sigma_s",
            time - mean_time_s,
        ),
    ] {
        let get = |k: &str| {
            radar[k]
                .as_f64()
                .filter(|v| v.is_finite())
                .unwrap_or_else(|| panic!("{k} is not a number in {radar}"))
        };
        let (v, s, b) = (get(value), get(sigma), get(bound));
        assert!(s > 0.0 && b > 0.0, "{sigma} {s}, {bound} {b}: {radar}");
        assert!(
            s >= 0.5 * b,
            "{sigma} {s} below half the bound {b}: {radar}"
        );
        assert!(
            (v - truth).abs() <= 5.0 * s,
            "{value} {v} vs injected {truth}: {:.1} σ off; {radar}",
            (v - truth) / s
        );
    }
}

#[test]
fn demo_and_run_report_every_joint_parameter_with_sane_values() {
    let dir = scratch("joint-keys");
    let text = impaired_scenario(240.0, 25);
    let scenario_path = write(&dir, "s.toml", &text);
    let scenario = boresight_scenario::Scenario::from_toml_str(&text, "s.toml").expect("scenario");
    let mean_time_s = IMPAIRMENTS.iter().map(|i| i.2).sum::<f64>() / 3.0;

    // The demo: the estimates and the injected values.
    let pfx = prefix("jointkeys_demo");
    let out = run(
        &[
            "demo",
            "--scenario",
            scenario_path.to_str().unwrap(),
            "--json",
            "--prefix",
            &pfx,
        ],
        Duration::from_secs(180),
    );
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(
        out.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    let demo = json(&out.stdout);
    let radars = demo["radars"].as_array().expect("radars");
    assert_eq!(radars.len(), 3);
    for (radar, (spec, (bias, gain, time))) in
        radars.iter().zip(scenario.radars.iter().zip(IMPAIRMENTS))
    {
        assert_eq!(radar["id"].as_u64(), Some(u64::from(spec.site.id)));
        assert_eq!(
            radar["injected_azimuth_bias_deg"].as_f64(),
            Some(spec.azimuth_bias_deg)
        );
        assert_eq!(
            radar["injected_range_bias_m"].as_f64(),
            Some(bias),
            "{radar}"
        );
        assert_eq!(
            radar["injected_range_gain_ppm"].as_f64(),
            Some(gain),
            "{radar}"
        );
        assert_eq!(
            radar["injected_time_bias_s"].as_f64(),
            Some(time),
            "{radar}"
        );
        check_joint_entry(
            radar,
            (spec.azimuth_bias_deg, bias, gain, time),
            mean_time_s,
        );
    }

    // The same radars recorded as CAT048 files, through `boresight run`.
    let mut deployment = format!(
        "[origin]\nlat_deg = {:?}\nlon_deg = {:?}\nalt_m = {:?}\n\n[recording]\ndate = \"2026-06-01\"\n",
        scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m
    );
    for r in &scenario.radars {
        let site = &r.site;
        let batches =
            boresight_publisher::run::simulated_batches(&scenario, site.id).expect("plots");
        let plots: Vec<_> = batches.iter().flat_map(|b| b.plots.clone()).collect();
        let mut file = Vec::new();
        for chunk in plots.chunks(8) {
            let records: Vec<_> = chunk
                .iter()
                .filter_map(|p| {
                    boresight_asterix::mapping::cat048_from_plot(p, 0, site.id as u8).ok()
                })
                .collect();
            file.extend(
                boresight_asterix::Block::Cat048(records)
                    .encode()
                    .expect("encodes"),
            );
        }
        let path = write(&dir, &format!("r{}.ast", site.id), "");
        std::fs::write(&path, &file).expect("recording");
        deployment += &format!(
            "\n[[radar]]\nid = {}\nname = \"{}\"\nsac = 0\nsic = {}\nlat_deg = {:?}\nlon_deg = {:?}\nalt_m = {:?}\n\
             sigma_range_m = {:?}\nsigma_azimuth_deg = {:?}\nscan_period_s = {:?}\nmax_range_m = {:?}\nsource = \"file:{}\"\n",
            site.id,
            site.name,
            site.id,
            site.lat_deg,
            site.lon_deg,
            site.alt_m,
            site.sigma_range_m,
            site.sigma_azimuth_rad.to_degrees(),
            site.scan_period_s,
            site.max_range_m,
            path.display(),
        );
    }
    let deploy = write(&dir, "deploy.toml", &deployment);
    let pfx = prefix("jointkeys_run");
    let out = run(
        &[
            "run",
            "--config",
            deploy.to_str().unwrap(),
            "--json",
            "--quiet",
            "--prefix",
            &pfx,
        ],
        Duration::from_secs(180),
    );
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(
        out.status.success(),
        "run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    let live = json(&out.stdout);
    let radars = live["radars"].as_array().expect("radars");
    assert_eq!(radars.len(), 3);
    for (radar, (spec, (bias, gain, time))) in
        radars.iter().zip(scenario.radars.iter().zip(IMPAIRMENTS))
    {
        assert_eq!(radar["id"].as_u64(), Some(u64::from(spec.site.id)));
        // No truth in a run: nothing injected is claimed.
        assert!(radar.get("injected_range_bias_m").is_none(), "{radar}");
        check_joint_entry(
            radar,
            (spec.azimuth_bias_deg, bias, gain, time),
            mean_time_s,
        );
    }
}
