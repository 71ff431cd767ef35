//! ASTERIX in and out through the real processes: a simulated scenario fed through the UDP
//! ingest path exactly as real radars would feed it (CAT048 + CAT034 on loopback), a
//! recorded capture replayed, and the fused targets out as CAT062.

mod common;
use boresight_scenario::Scenario;
use common::*;
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn udp_ingest_gives_the_shared_memory_estimates() {
    let dir = scratch("udp");
    // 300 s at 30 × real time: 10 s of wall time; UDP has no back-pressure, so it is paced.
    let text = short_scenario(300.0, 30, 30.0);
    let scenario_path = write(&dir, "s.toml", &text);
    let scenario = Scenario::from_toml_str(&text, "s.toml").unwrap();
    let base_port = 41_000 + (std::process::id() % 500) as u16 * 8;
    let deploy = write(&dir, "deploy.toml", &udp_deployment(&scenario, base_port));
    let s = scenario_path.to_str().unwrap();

    // The shared-memory demo on the same scenario and seed.
    let pfx = prefix("udp_shm");
    let shm = run(
        &["demo", "--scenario", s, "--json", "--prefix", &pfx],
        Duration::from_secs(120),
    );
    sweep(&pfx);
    assert!(
        shm.status.success(),
        "{}",
        String::from_utf8_lossy(&shm.stderr)
    );
    let shm = json(&shm.stdout);

    // The same radars as UDP heads, into `boresight run` with udp:// sources.
    let pfx = prefix("udp_run");
    let runner = Command::new(bin())
        .args([
            "run",
            "--config",
            deploy.to_str().unwrap(),
            "--json",
            "--duration",
            "16",
            "--prefix",
            &pfx,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let runner = Collecting::new(runner);
    std::thread::sleep(Duration::from_secs(2)); // the feeds bind their sockets
    let emitters: Vec<_> = scenario
        .radar_ids()
        .iter()
        .map(|id| {
            let target = format!("udp://127.0.0.1:{}", base_port + id);
            Command::new(bin())
                .args([
                    "publisher",
                    "--scenario",
                    s,
                    "--radar",
                    &id.to_string(),
                    "--emit",
                    &target,
                    "--json",
                ])
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut e in emitters {
        wait_with_deadline(&mut e, Duration::from_secs(60));
        assert!(e.wait().unwrap().success());
    }
    let out = runner.finish(Duration::from_secs(60));
    sweep(&pfx);
    assert!(out.status.success());
    let udp = json(&out.stdout);

    assert_eq!(
        udp["plots"]["published"], shm["plots"]["published"],
        "every plot crossed UDP"
    );
    assert_eq!(udp["plots"]["lost"].as_u64(), Some(0));
    for (a, b) in shm["radars"]
        .as_array()
        .unwrap()
        .iter()
        .zip(udp["radars"].as_array().unwrap())
    {
        let (ea, eb) = (
            a["estimated_azimuth_bias_deg"].as_f64().unwrap(),
            b["estimated_azimuth_bias_deg"].as_f64().unwrap(),
        );
        let sigma = a["estimated_sigma_deg"].as_f64().unwrap();
        eprintln!(
            "radar {}: shm {ea:+.5}°, udp {eb:+.5}°, σ {sigma:.5}°",
            a["id"]
        );
        assert!(
            (ea - eb).abs() <= sigma,
            "radar {}: shm {ea}, udp {eb}, σ {sigma}",
            a["id"]
        );
        assert_eq!(b["state"], a["state"]);
    }
}

#[test]
fn a_recorded_capture_replays_through_the_pipeline() {
    let dir = scratch("pcap");
    let capture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/asterix/tests/data/sample.pcap"
    );
    let deploy = write(
        &dir,
        "deploy.toml",
        &format!(
            "[[radar]]\nid = 1\nname = \"recorded\"\nsac = 147\nsic = 25\nlat_deg = 46.0\nlon_deg = 14.5\nalt_m = 300.0\n\
             sigma_range_m = 60.0\nsigma_azimuth_deg = 0.08\nsource = \"pcap:{capture}\"\n"
        ),
    );
    let pfx = prefix("pcap");
    let report_dir = dir.join("report");
    let out = run(
        &[
            "run",
            "--config",
            deploy.to_str().unwrap(),
            "--json",
            "--prefix",
            &pfx,
            "--report",
            report_dir.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = json(&out.stdout);
    // The capture holds 18 CAT048 plots of 147/25 (the outside decoder's count).
    assert_eq!(r["plots"]["published"].as_u64(), Some(18), "{r}");
    assert_eq!(r["plots"]["received"].as_u64(), Some(18));
    assert_eq!(r["plots"]["lost"].as_u64(), Some(0));
    // One radar alone cannot be calibrated, and says so.
    assert_eq!(r["radars"][0]["state"], "unobservable", "{r}");
    // The report for a person is written without truth, too.
    let html = std::fs::read_to_string(report_dir.join("index.html")).expect("index.html");
    assert!(html.contains("<svg"), "the report has figures");
    let report_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report_dir.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report_json["plots"]["published"].as_u64(), Some(18));
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// Captures as they come: the recorded sample's datagrams again, sent over IPv6 and split
/// into 16-octet fragments that arrive last first, in a pcapng, plus a copy of one datagram
/// whose second fragment never arrived. The pipeline takes every plot of the sample, and
/// the broken copy is one counted rejection, not a plot.
#[test]
fn a_capture_of_ipv6_fragments_replays_like_the_recording() {
    use boresight_asterix::capture::{ipv6_fragment_frames, link_type, PcapngWriter};
    let dir = scratch("pcap6");
    let sample = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/asterix/tests/data/sample.pcap"
    );
    let datagrams: Vec<_> = boresight_asterix::capture::read_udp_datagrams(sample)
        .expect("sample")
        .filter_map(Result::ok)
        .collect();
    assert_eq!(datagrams.len(), 44, "the sample's UDP datagrams");
    let src: std::net::SocketAddrV6 = "[fd00::147:25]:40000".parse().expect("src");
    let dst: std::net::SocketAddrV6 = "[ff15::48]:8600".parse().expect("dst");
    let mut w = PcapngWriter::new(Vec::new(), link_type::ETHERNET as u16).expect("pcapng");
    let mut fragments = 0;
    for (i, d) in datagrams.iter().enumerate() {
        let mut frames = ipv6_fragment_frames(src, dst, &d.payload, 16, i as u32 + 1);
        fragments += frames.len();
        frames.reverse();
        for f in &frames {
            w.write_packet(d.t_ns.expect("time"), f).expect("packet");
        }
    }
    let last = datagrams.last().expect("a datagram");
    let mut broken = ipv6_fragment_frames(src, dst, &datagrams[0].payload, 16, 9_999);
    assert!(broken.len() >= 3, "the copy needs a middle fragment");
    broken.remove(1);
    for f in &broken {
        w.write_packet(last.t_ns.expect("time"), f).expect("packet");
    }
    let capture = dir.join("sample6.pcapng");
    std::fs::write(&capture, w.into_inner()).expect("write capture");
    assert!(fragments > 2 * datagrams.len(), "{fragments} fragments");
    let deploy = write(
        &dir,
        "deploy.toml",
        &format!(
            "[[radar]]\nid = 1\nname = \"recorded\"\nsac = 147\nsic = 25\nlat_deg = 46.0\nlon_deg = 14.5\nalt_m = 300.0\n\
             sigma_range_m = 60.0\nsigma_azimuth_deg = 0.08\nsource = \"pcap:{}\"\n",
            capture.display()
        ),
    );
    let pfx = prefix("pcap6");
    let out = run(
        &[
            "run",
            "--config",
            deploy.to_str().expect("path"),
            "--json",
            "--prefix",
            &pfx,
        ],
        Duration::from_secs(60),
    );
    sweep(&pfx);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = json(&out.stdout);
    // The same 18 CAT048 plots of 147/25 as the IPv4 recording.
    assert_eq!(r["plots"]["published"].as_u64(), Some(18), "{r}");
    assert_eq!(r["plots"]["lost"].as_u64(), Some(0), "{r}");
    // Every datagram of the sample reassembled; the copy without its middle counted.
    let source = &r["processes"]["publishers"][0]["source"];
    assert_eq!(source["datagrams"].as_u64(), Some(44), "{source}");
    assert_eq!(source["cat048_records"].as_u64(), Some(18), "{source}");
    assert_eq!(
        source["rejected"]["capture.incomplete_datagram"].as_u64(),
        Some(1),
        "{source}"
    );
}

#[test]
fn fused_targets_go_out_as_cat062() {
    let dir = scratch("cat062");
    let scenario = write(&dir, "s.toml", &short_scenario(120.0, 10, 0.0));
    let s = scenario.to_str().unwrap();
    let out_file = dir.join("targets.ast");
    let dest = format!("file:{}", out_file.display());
    let pfx = prefix("cat062");
    let spawn = |args: &[&str]| {
        Command::new(bin())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap()
    };
    let integrator = Collecting::new(spawn(&[
        "integrator",
        "--prefix",
        &pfx,
        "--scenario",
        s,
        "--mode",
        "deterministic",
        "--cat062",
        &dest,
        "--json",
    ]));
    let mut publishers: Vec<_> = ["1", "2", "3"]
        .iter()
        .map(|r| {
            spawn(&[
                "publisher",
                "--prefix",
                &pfx,
                "--scenario",
                s,
                "--radar",
                r,
                "--wait-subscribers",
                "1",
                "--json",
            ])
        })
        .collect();
    for p in &mut publishers {
        wait_with_deadline(p, Duration::from_secs(60));
    }
    let report = json(&integrator.finish(Duration::from_secs(60)).stdout);
    for p in publishers {
        let _ = p.wait_with_output();
    }
    sweep(&pfx);
    let cat062 = &report["cat062"];
    let records = cat062["records"].as_u64().unwrap();
    assert!(records > 500, "{report}");
    // Every update is sent, unrepresentable, or counted lost (a failed write, or dropped
    // because the writer thread fell behind fusion: that never blocks fusion).
    let queue_dropped = report["cat062_losses"]["queue_full_targets"]
        .as_u64()
        .unwrap_or(0);
    assert_eq!(
        records
            + cat062["not_representable"].as_u64().unwrap()
            + cat062["records_lost"].as_u64().unwrap_or(0)
            + queue_dropped,
        report["target_updates_published"].as_u64().unwrap(),
        "{report}"
    );
    // Our decoder reads the file back: every block CAT062, every record there.
    let bytes = std::fs::read(&out_file).unwrap();
    let (blocks, errors) = boresight_asterix::decode_datagram(&bytes);
    assert!(errors.is_empty(), "{errors:?}");
    let decoded: usize = blocks.iter().map(|b| b.len()).sum();
    assert_eq!(decoded as u64, records);
    assert!(blocks.iter().all(|b| b.category() == 62));
    // And so does the outside decoder (libasterix).
    let py = std::env::var("BORESIGHT_PYTHON")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/.venv/bin/python").to_string());
    let script = r#"
import sys
from asterix.base import Bits, RawDatablock
import asterix.generated as gen
data = open(sys.argv[1], 'rb').read()
n = 0
i = 0
while i < len(data):
    ln = (data[i + 1] << 8) | data[i + 2]
    raw = RawDatablock.parse(Bits.from_bytes(data[i:i + ln]))
    assert not isinstance(raw, ValueError) and len(raw) == 1, raw
    assert data[i] == 62
    recs = gen.Cat_062_1_21.cv_uap.parse(raw[0].get_raw_records())
    assert not isinstance(recs, ValueError), recs
    n += len(recs)
    i += ln
print(n)
"#;
    let out = Command::new(&py)
        .args(["-c", script, out_file.to_str().unwrap()])
        .output()
        .expect("run scripts/setup-python.sh first");
    assert!(
        out.status.success(),
        "libasterix: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        records.to_string()
    );
}
