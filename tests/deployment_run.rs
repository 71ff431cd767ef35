//! `boresight run --config` as a deployment: the `[output]` CAT062 of the deployment file
//! sent while the radars feed live UDP, SIGTERM ending the run with 143, and a deployment
//! file that is wrong refused with exit 2 before anything starts.

mod common;
use boresight_scenario::Scenario;
use common::*;
use std::process::{Command, Stdio};
use std::time::Duration;

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

/// The scenario's radars as live UDP feeds on loopback, CAT062 out to `output`.
fn deployment_for(scenario: &Scenario, base_port: u16, output: &str) -> String {
    udp_deployment(scenario, base_port)
        + &format!("\n[output]\ncat062 = \"{output}\"\nsac = 25\nsic = 100\n")
}

fn emitters(scenario: &Scenario, s: &str, base_port: u16) -> Vec<std::process::Child> {
    scenario
        .radar_ids()
        .iter()
        .map(|id| {
            let target = format!("udp://127.0.0.1:{}", base_port + id);
            Command::new(bin())
                .args(["publisher", "--scenario", s, "--radar", &id.to_string()])
                .args(["--emit", &target, "--json"])
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()
                .expect("emitter")
        })
        .collect()
}

#[test]
fn a_live_deployment_sends_its_cat062_output() {
    let dir = scratch("deploy_out");
    let text = short_scenario(120.0, 10, 30.0);
    let scenario_path = write(&dir, "s.toml", &text);
    let scenario = Scenario::from_toml_str(&text, "s.toml").expect("scenario");
    let base_port = 43_000 + (std::process::id() % 500) as u16 * 8;
    let out_file = dir.join("tracks.ast");
    let deploy = write(
        &dir,
        "deploy.toml",
        &deployment_for(
            &scenario,
            base_port,
            &format!("file:{}", out_file.display()),
        ),
    );
    let pfx = prefix("deploy_out");
    let runner = Command::new(bin())
        .args(["run", "--config", deploy.to_str().expect("path"), "--json"])
        .args(["--duration-s", "8", "--prefix", &pfx])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("run");
    let runner = Collecting::new(runner);
    std::thread::sleep(Duration::from_secs(2)); // the feeds bind their sockets
    for mut e in emitters(&scenario, scenario_path.to_str().expect("path"), base_port) {
        wait_with_deadline(&mut e, Duration::from_secs(60));
    }
    let out = runner.finish(Duration::from_secs(90));
    sweep(&pfx);
    assert!(out.status.success(), "exit {:?}", out.status.code());
    let report = json(&out.stdout);
    let integrator = &report["processes"]["integrator"];
    let cat062 = &integrator["cat062"];
    // The CAT062 that left decodes: every block CAT062 of SAC/SIC 25/100.
    let bytes = std::fs::read(&out_file).expect("the [output] file was written");
    let (blocks, errors) = boresight_asterix::decode_datagram(&bytes);
    assert!(errors.is_empty(), "{errors:?}");
    let records: Vec<_> = blocks
        .into_iter()
        .flat_map(|b| match b {
            boresight_asterix::Block::Cat062(v) => v,
            _ => panic!("not CAT062"),
        })
        .collect();
    assert!(
        records.len() > 50,
        "{} records; report {report}",
        records.len()
    );
    assert!(records
        .iter()
        .all(|r| r.data_source == Some(boresight_asterix::SacSic::new(25, 100))));
    // What the radars sent travels on: every record has the track's age (I062/290 TRK) and
    // the newest plot as its radar measured it (I062/340), whose SID is one of the
    // deployment's radars (SAC 0, SIC = id, as received in I048/010).
    let sids: Vec<boresight_asterix::SacSic> = scenario
        .radar_ids()
        .iter()
        .map(|&id| boresight_asterix::SacSic::new(0, id as u8))
        .collect();
    for r in &records {
        let ages = r.update_ages.expect("I062/290");
        assert!(ages.trk.is_some(), "{r:?}");
        let m = r.measured_information.expect("I062/340");
        assert!(m.sid.is_some_and(|s| sids.contains(&s)), "{r:?}");
        assert!(m.pos.is_some() && m.typ.is_some(), "{r:?}");
    }
    // Tracks several radars saw (I062/080 MON clear), with secondary detections within
    // their scan (SSR clear).
    assert!(
        records.iter().any(|r| r
            .track_status
            .as_ref()
            .is_some_and(|s| !s.mon && s.ssr() == Some(false))),
        "no multi-radar SSR track"
    );
    assert_eq!(
        cat062["records"].as_u64(),
        Some(records.len() as u64),
        "the report counts what was sent: {integrator}"
    );
    // Nothing lost on the way to a file.
    let losses = &integrator["cat062_losses"];
    assert_eq!(losses["send_errors"].as_u64(), Some(0), "{losses}");
    assert_eq!(losses["queue_full_targets"].as_u64(), Some(0), "{losses}");
}

#[test]
fn sigterm_ends_a_live_run_with_143_and_a_bad_file_with_2() {
    let dir = scratch("deploy_term");
    let text = short_scenario(600.0, 4, 1.0);
    let scenario = Scenario::from_toml_str(&text, "s.toml").expect("scenario");
    let base_port = 45_000 + (std::process::id() % 500) as u16 * 8;
    let deploy = write(
        &dir,
        "deploy.toml",
        &deployment_for(&scenario, base_port, "udp://127.0.0.1:9"),
    );
    let pfx = prefix("deploy_term");
    let child = Command::new(bin())
        .args([
            "run",
            "--config",
            deploy.to_str().expect("path"),
            "--prefix",
            &pfx,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("run");
    let pid = child.id() as i32;
    let runner = Collecting::new(child);
    std::thread::sleep(Duration::from_secs(4)); // every process started
                                                // SAFETY: kill(2) on our own child.
    unsafe { kill(pid, 15) };
    std::thread::sleep(Duration::from_millis(1));
    let out = runner.finish(Duration::from_secs(60));
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert_eq!(out.status.code(), Some(143), "SIGTERM: exit 143");
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // A wrong [output] is a usage error: exit 2, naming the key, nothing started.
    let bad = write(
        &dir,
        "bad.toml",
        &deployment_for(&scenario, base_port, "tcp://127.0.0.1:9"),
    );
    let out = run(
        &["run", "--config", bad.to_str().expect("path")],
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("output.cat062"), "{stderr}");
    // An unknown key too.
    let unknown = write(
        &dir,
        "unknown.toml",
        &deployment_for(&scenario, base_port, "file:/dev/null")
            .replace("sic = 100", "sic = 100\nsicc = 1"),
    );
    let out = run(
        &["run", "--config", unknown.to_str().expect("path")],
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sicc"));
}

/// A radar whose stream stops is a failure the report and the exit code show:
/// three live feeds, radar 2's radar head stops after 2 s and never comes back. The others
/// go on; the integrator logs radar 2 as silent, the report counts its silent period (still
/// open at the end), and the run exits 3 (data lost). Every child's log line says whose it is.
#[test]
fn a_radar_that_stops_for_good_is_silent_in_the_report_and_exits_3() {
    let dir = scratch("deploy_silent");
    // 300 s at 30× real time: 10 s of traffic per radar head.
    let text = short_scenario(300.0, 8, 30.0);
    let scenario_path = write(&dir, "s.toml", &text);
    let scenario = Scenario::from_toml_str(&text, "s.toml").expect("scenario");
    let base_port = 47_000 + (std::process::id() % 500) as u16 * 8;
    let deploy = write(
        &dir,
        "deploy.toml",
        &deployment_for(&scenario, base_port, "file:/dev/null"),
    );
    let pfx = prefix("deploy_silent");
    let runner = Command::new(bin())
        .args(["run", "--config", deploy.to_str().expect("path"), "--json"])
        .args(["--duration-s", "13", "--prefix", &pfx])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run");
    let runner = Collecting::new(runner);
    std::thread::sleep(Duration::from_secs(2)); // the feeds bind their sockets
    let mut heads = emitters(&scenario, scenario_path.to_str().expect("path"), base_port);
    std::thread::sleep(Duration::from_secs(2));
    let ids = scenario.radar_ids();
    let stopped = ids[1];
    // SAFETY: kill(2) on our own child: radar 2's head stops sending.
    unsafe { kill(heads[1].id() as i32, 9) };
    for e in &mut heads {
        wait_with_deadline(e, Duration::from_secs(60));
    }
    let out = runner.finish(Duration::from_secs(90));
    sweep(&pfx);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "exit 3 = data lost: {stderr}");
    let report = json(&out.stdout);
    let silences = report["processes"]["integrator"]["radar_silences"]
        .as_array()
        .expect("radar_silences");
    for s in silences {
        let id = s["radar_id"].as_u64().expect("id") as u16;
        if id == stopped {
            // Once for good; on a loaded machine its head may also start late enough to
            // count a silence before its first plot (a radar that never sent counts from
            // the first plot of any radar): measured 1, and 2 in some loaded runs.
            assert!(
                s["periods"].as_u64().is_some_and(|n| (1..=2).contains(&n)),
                "{s}"
            );
            assert_eq!(s["silent_at_end"], true, "{s}");
            // Stopped after ~2 s of 10 (60 of 300 s of measurement time): silent ≥ 150 s.
            assert!(s["silent_s"].as_f64().expect("silent_s") > 150.0, "{s}");
        } else {
            assert_eq!(s["periods"].as_u64(), Some(0), "{s}");
            assert!(s["plots"].as_u64().expect("plots") > 0, "{s}");
        }
    }
    // The log says it, once, from the integrator, behind the child's name.
    let silent_lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains(&format!("radar {stopped} (")) && l.contains("is silent"))
        .collect();
    // Once, or twice with the start-up silence above (its plots then came late, in a burst).
    assert!((1..=2).contains(&silent_lines.len()), "{stderr}");
    assert!(silent_lines[0].starts_with("[integrator] "), "{stderr}");
    assert!(
        stderr.contains(&format!("radar {stopped} (")) && stderr.contains("never came back"),
        "{stderr}"
    );
    // The status line, every 10 s of a live run: plots/s per radar, the estimates, tracks.
    let status = stderr
        .lines()
        .find(|l| l.starts_with("[integrator] ") && l.contains("status: radar"))
        .unwrap_or_else(|| panic!("no status line: {stderr}"));
    assert!(
        status.contains("plots/s") && status.contains("tracks"),
        "{status}"
    );
    for id in &ids {
        assert!(
            stderr
                .lines()
                .any(|l| l.starts_with(&format!("[publisher {id}] "))),
            "no line of publisher {id}: {stderr}"
        );
    }
}

/// `[recording] date`: a raw CAT048 recording carries times of day only; the deployment
/// file says which day they are. Recorded from the scenario (2026-06-01, 11:58 UTC on), the
/// files are run with `date = "2025-03-14"`: every time the run reports lands on that date,
/// at the recording's times of day.
#[test]
fn a_raw_recording_is_placed_on_the_recording_date() {
    use boresight_asterix::Block;
    let dir = scratch("deploy_date");
    let text = short_scenario(90.0, 8, 0.0);
    let scenario = Scenario::from_toml_str(&text, "s.toml").expect("scenario");
    let mut deployment = udp_deployment(&scenario, 40_000);
    let mut records = 0u64;
    for id in scenario.radar_ids() {
        let batches = boresight_publisher::run::simulated_batches(&scenario, id).expect("plots");
        let plots: Vec<_> = batches.iter().flat_map(|b| b.plots.clone()).collect();
        let mut bytes = Vec::new();
        for chunk in plots.chunks(8) {
            let recs: Vec<_> = chunk
                .iter()
                .filter_map(|p| boresight_asterix::mapping::cat048_from_plot(p, 0, id as u8).ok())
                .collect();
            records += recs.len() as u64;
            bytes.extend(Block::Cat048(recs).encode().expect("encodes"));
        }
        let file = write(&dir, &format!("r{id}.ast"), "");
        std::fs::write(&file, bytes).expect("recording");
        deployment = deployment.replace(
            &format!("\"udp://127.0.0.1:{}\"", 40_000 + id),
            &format!("\"file:{}\"", file.display()),
        );
    }
    deployment += "\n[recording]\ndate = \"2025-03-14\"\n";
    let deploy = write(&dir, "deploy.toml", &deployment);
    let pfx = prefix("deploy_date");
    let out = run(
        &[
            "run",
            "--config",
            deploy.to_str().expect("path"),
            "--json",
            "--prefix",
            &pfx,
        ],
        Duration::from_secs(120),
    );
    sweep(&pfx);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = json(&out.stdout);
    assert_eq!(report["plots"]["published"].as_u64(), Some(records));
    // 2025-03-14T00:00:00Z and the recording's span of the day (11:58 to 12:00 UTC).
    const DAY_NS: i64 = 1_741_910_400 * 1_000_000_000;
    let from = DAY_NS + (11 * 3600 + 58 * 60) * 1_000_000_000;
    let to = DAY_NS + (12 * 3600 + 60) * 1_000_000_000;
    let history = report["processes"]["calibrator"]["estimate_history"]
        .as_array()
        .expect("estimate_history");
    assert!(!history.is_empty(), "{report}");
    for h in history {
        let t = h["t_utc_ns"].as_i64().expect("t_utc_ns");
        assert!(
            (from..=to).contains(&t),
            "{t} ns is not 2025-03-14 11:58..12:01 UTC"
        );
    }
}
