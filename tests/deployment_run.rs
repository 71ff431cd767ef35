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
