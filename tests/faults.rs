//! Faults against the real binary (docs/architecture.md, "Faults"): paused
//! processes, a publisher stopped mid-run, damaged recordings, sources that are no
//! recordings, and numbers no run can use. Each test runs under its own prefix, reaps what
//! it started and checks that nothing is left in shared memory. Assertions are on counts
//! and exit codes, never on timings.

mod common;
use boresight_asterix::Block;
use common::*;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}
const SIGTERM: i32 = 15;
const SIGCONT: i32 = 18;
const SIGSTOP: i32 = 19;

/// Starts the binary with `args`; its standard error comes line by line on the channel
/// (and whole from the thread, once it ended), its standard output is collected.
fn spawn_watched(
    args: &[&str],
) -> (
    Collecting,
    i32,
    std::sync::mpsc::Receiver<String>,
    std::thread::JoinHandle<String>,
) {
    let mut child = Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start boresight");
    let pid = child.id() as i32;
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    // Read to the end: a closed pipe would fail the launcher's (and its children's) writes.
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            all += &line;
            all.push('\n');
        }
        all
    });
    (Collecting::new(child), pid, rx, reader)
}

/// A paced demo (live integrator, ~6 s wall) whose process `target` ("publisher 1",
/// "calibrator", "integrator", or "launcher") gets `signals` (signal, then pause after it)
/// a second after the last publisher started. Returns the launcher's output.
fn demo_with_signals(test: &str, target: &str, signals: &[(i32, Duration)]) -> (Output, String) {
    let dir = scratch(test);
    let pfx = prefix(test);
    let scenario = write(&dir, "s.toml", &short_scenario(120.0, 10, 20.0));
    let sc = scenario.to_str().unwrap();
    let (collecting, launcher_pid, rx, reader) = spawn_watched(&[
        "demo",
        "--scenario",
        sc,
        "--json",
        "--quiet",
        "--prefix",
        &pfx,
    ]);
    // "launcher: started publisher 3 (pid N)": every process runs.
    let mut pids = std::collections::BTreeMap::new();
    while let Ok(line) = rx.recv_timeout(Duration::from_secs(60)) {
        if let Some(rest) = line.strip_prefix("launcher: started ") {
            if let Some((name, pid)) = rest.split_once(" (pid ") {
                let pid: i32 = pid.trim_end_matches(')').parse().expect("pid");
                pids.insert(name.to_string(), pid);
            }
        }
        if pids.len() == 5 {
            break;
        }
    }
    assert_eq!(pids.len(), 5, "the launcher started {pids:?}");
    let pid = if target == "launcher" {
        launcher_pid
    } else {
        pids[target]
    };
    std::thread::sleep(Duration::from_secs(1));
    for &(sig, after) in signals {
        // SAFETY: kill(2) on a process this test started (or its launcher's child).
        unsafe { kill(pid, sig) };
        std::thread::sleep(after);
    }
    let out = collecting.finish(Duration::from_secs(120));
    let stderr = reader.join().unwrap_or_default();
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    (out, stderr)
}

/// SIGSTOP, a pause, SIGCONT: the process resumes and nothing is lost.
fn paused_and_resumed(test: &str, target: &str) {
    let (out, stderr) = demo_with_signals(
        test,
        target,
        &[
            (SIGSTOP, Duration::from_millis(800)),
            (SIGCONT, Duration::ZERO),
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{target}: {stderr}");
    let r = json(&out.stdout);
    let p = &r["plots"];
    assert!(p["published"].as_u64().unwrap() > 300, "{p}");
    assert_eq!(p["lost"].as_u64(), Some(0), "{p}");
    assert_eq!(p["received"], p["published"], "{p}");
    for publisher in r["processes"]["publishers"].as_array().unwrap() {
        assert_eq!(publisher["terminated"], false, "{publisher}");
        assert_eq!(publisher["plots_unsent"].as_u64(), Some(0), "{publisher}");
    }
    for role in ["calibrator", "integrator"] {
        assert_eq!(
            r["processes"][role]["ended"], "all_streams_ended",
            "{role} after {target} was paused"
        );
    }
}

#[test]
fn a_paused_publisher_resumes() {
    paused_and_resumed("stop_pub", "publisher 1");
}

#[test]
fn a_paused_calibrator_resumes() {
    paused_and_resumed("stop_cal", "calibrator");
}

#[test]
fn a_paused_integrator_resumes() {
    paused_and_resumed("stop_int", "integrator");
}

#[test]
fn a_paused_launcher_resumes() {
    paused_and_resumed("stop_lau", "launcher");
}

#[test]
fn a_publisher_terminated_mid_run_is_data_lost() {
    let (out, stderr) = demo_with_signals("term_pub", "publisher 1", &[(SIGTERM, Duration::ZERO)]);
    assert_eq!(out.status.code(), Some(3), "exit 3 = data lost: {stderr}");
    let r = json(&out.stdout);
    let p = &r["plots"];
    assert_eq!(p["publishers_terminated"], serde_json::json!([1]), "{p}");
    let unsent = p["lost_unsent"].as_u64().unwrap();
    assert!(unsent > 0, "{p}");
    assert_eq!(
        p["lost"].as_u64().unwrap(),
        unsent + p["lost_in_transit"].as_u64().unwrap() + p["lost_in_sources"].as_u64().unwrap()
    );
    let radar1 = &r["processes"]["publishers"][0];
    assert_eq!(radar1["terminated"], true, "{radar1}");
    assert_eq!(radar1["plots_unsent"].as_u64(), Some(unsent));
}

// ---------------------------------------------------------------- damaged recordings

/// `YYYY-MM-DDTHH:MM:SSZ` of now, so a recording's times of day resolve unambiguously near
/// the system clock (a file carries no date).
fn now_rfc3339() -> String {
    rfc3339_from_now(0)
}

/// `YYYY-MM-DDTHH:MM:SSZ` of now + `offset_s`.
fn rfc3339_from_now(offset_s: i64) -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("clock")
        .as_secs() as i64
        + offset_s;
    let (days, sod) = (s.div_euclid(86_400), s.rem_euclid(86_400));
    // Civil from days (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        sod / 3600,
        sod / 60 % 60,
        sod % 60
    )
}

/// One radar's recording: its CAT048 blocks, and the number of records in them.
type Recording = (Vec<Vec<u8>>, u64);

/// A scenario starting now; its radars' plots as CAT048 blocks of up to 8 records each
/// (SAC 0, SIC = radar id), per radar, and the number of records.
fn recordings(seconds: f64) -> (boresight_scenario::Scenario, Vec<Recording>) {
    recordings_from(seconds, 0)
}

/// As [`recordings`], starting `offset_s` after now.
fn recordings_from(seconds: f64, offset_s: i64) -> (boresight_scenario::Scenario, Vec<Recording>) {
    let start = if offset_s == 0 {
        now_rfc3339()
    } else {
        rfc3339_from_now(offset_s)
    };
    let text = short_scenario(seconds, 10, 0.0).replace(
        "start_utc = 2026-06-01T11:58:00Z",
        &format!("start_utc = {start}"),
    );
    let scenario =
        boresight_scenario::Scenario::from_toml_str(&text, "faults scenario").expect("scenario");
    let per_radar = scenario
        .radar_ids()
        .into_iter()
        .map(|id| {
            let batches =
                boresight_publisher::run::simulated_batches(&scenario, id).expect("plots");
            let plots: Vec<_> = batches.iter().flat_map(|b| b.plots.clone()).collect();
            let mut blocks = Vec::new();
            let mut n = 0;
            for chunk in plots.chunks(8) {
                let recs: Vec<_> = chunk
                    .iter()
                    .filter_map(|p| {
                        boresight_asterix::mapping::cat048_from_plot(p, 0, id as u8).ok()
                    })
                    .collect();
                n += recs.len() as u64;
                blocks.push(Block::Cat048(recs).encode().expect("encodes"));
            }
            (blocks, n)
        })
        .collect();
    (scenario, per_radar)
}

/// A deployment of the scenario's radars, each reading `sources[i]`.
fn deployment(scenario: &boresight_scenario::Scenario, sources: &[String]) -> String {
    let mut text = format!(
        "[origin]\nlat_deg = {}\nlon_deg = {}\nalt_m = {}\n",
        scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m
    );
    for (site, source) in scenario.sites().iter().zip(sources) {
        text += &format!(
            "\n[[radar]]\nid = {id}\nname = \"R{id}\"\nsac = 0\nsic = {id}\nlat_deg = {}\nlon_deg = {}\nalt_m = {}\n\
             sigma_range_m = {}\nsigma_azimuth_deg = {}\nsource = \"{source}\"\n",
            site.lat_deg,
            site.lon_deg,
            site.alt_m,
            site.sigma_range_m,
            site.sigma_azimuth_rad.to_degrees(),
            id = site.id,
        );
    }
    text
}

fn run_deployment(test: &str, dir: &Path, text: &str) -> Output {
    let deploy = write(dir, "deploy.toml", text);
    let pfx = prefix(test);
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
        Duration::from_secs(120),
    );
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    out
}

/// A time of day 6 h off in the record's I048/140 (3 octets of 1/128 s after the FSPEC and
/// I048/010): the record is found by decoding, changed, and encoded again.
fn shift_time_of_day(block: &[u8], record: usize, by_s: f64) -> Vec<u8> {
    let Ok(Block::Cat048(mut recs)) = boresight_asterix::decode_block(block) else {
        panic!("a CAT048 block");
    };
    let tod = recs[record].time_of_day.expect("I048/140");
    let shifted = (tod.seconds() + by_s).rem_euclid(86_400.0);
    recs[record].time_of_day = boresight_asterix::TimeOfDay::from_seconds(shifted);
    Block::Cat048(recs).encode().expect("encodes")
}

#[test]
fn damaged_recordings_resynchronise_and_count_what_they_lost() {
    let dir = scratch("damaged");
    let (scenario, radars) = recordings(90.0);
    let mut sources = Vec::new();
    let mut damaged_records = 0u64;
    for (i, (blocks, _)) in radars.iter().enumerate() {
        let mut file = Vec::new();
        let mid = blocks.len() / 2;
        for (k, b) in blocks.iter().enumerate() {
            match (i, k) {
                // Radar 1: a block with a damaged LEN, and 2 KB of garbage further on.
                (0, k) if k == mid => {
                    let mut bad = b.clone();
                    bad[1..3].copy_from_slice(&0x0fffu16.to_be_bytes());
                    damaged_records =
                        boresight_asterix::decode_block(b).map_or(0, |x| x.len()) as u64;
                    file.extend(bad);
                }
                (0, k) if k == mid + 5 => {
                    file.extend(b);
                    file.extend((0..2048u32).map(|j| (j.wrapping_mul(2_654_435_761) >> 11) as u8));
                }
                // Radar 2: one record 6 h off.
                (1, k) if k == mid => file.extend(shift_time_of_day(b, 0, 6.0 * 3600.0)),
                // Radar 3: every block sent twice.
                (2, _) => {
                    file.extend(b);
                    file.extend(b);
                }
                _ => file.extend(b),
            }
        }
        let path = dir.join(format!("r{}.ast", i + 1));
        std::fs::write(&path, &file).expect("recording");
        sources.push(format!("file:{}", path.display()));
    }
    let out = run_deployment("damaged", &dir, &deployment(&scenario, &sources));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "data lost: exit 3; {stderr}");
    let r = json(&out.stdout);
    let feeds = r["processes"]["publishers"].as_array().unwrap();
    let published = |i: usize| feeds[i]["plots_published"].as_u64().unwrap();
    let source = |i: usize| &feeds[i]["source"];
    let written: Vec<u64> = radars.iter().map(|(_, n)| *n).collect();
    // Radar 1: the damaged block's records are lost, and nothing after it.
    assert!(damaged_records > 0);
    assert!(
        published(0) >= written[0] - damaged_records && published(0) < written[0],
        "radar 1: {} of {} published, {damaged_records} in the damaged block; {}",
        published(0),
        written[0],
        source(0)
    );
    let skipped = source(0)["bytes_skipped"].as_u64().unwrap();
    assert!(skipped >= 2048, "{}", source(0));
    assert_eq!(
        source(0)["rejected"]["capture.resync"].as_u64(),
        Some(2),
        "{}",
        source(0)
    );
    // Radar 2: that one plot rejected, the rest of its stream kept.
    assert_eq!(published(1), written[1] - 1, "{}", source(1));
    assert_eq!(source(1)["rejected"]["cat048.time_jump"].as_u64(), Some(1));
    assert_eq!(source(1)["time_backwards"].as_u64(), Some(0));
    // Radar 3: every duplicate counted and dropped.
    assert_eq!(published(2), written[2], "{}", source(2));
    assert_eq!(source(2)["duplicates"].as_u64(), Some(written[2]));
    // The headline adds it up; the consumers rejected nothing.
    let p = &r["plots"];
    assert_eq!(p["lost_in_transit"].as_u64(), Some(0), "{p}");
    assert_eq!(p["rejected"].as_u64(), Some(0), "{p}");
    assert_eq!(p["bytes_skipped"].as_u64(), Some(skipped));
    assert_eq!(p["duplicates_dropped"].as_u64(), Some(written[2]));
    assert_eq!(
        p["lost_in_sources"].as_u64(),
        Some(1),
        "radar 2's plot: {p}"
    );
    assert!(p["lost"].as_u64().unwrap() >= 1);
}

/// `run` with one radar reading `source`: must fail with `code` and say `expected`.
fn refused_source(test: &str, dir: &Path, source: &str, code: i32, expected: &str) {
    let (scenario, _) = recordings(10.0);
    let sources = vec![source.to_string()];
    let out = run_deployment(test, dir, &deployment(&scenario, &sources));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{source}: {stderr}");
    assert!(
        stderr.contains(expected),
        "{source}: no {expected:?} in {stderr}"
    );
}

#[test]
fn sources_that_are_no_recording_are_refused_with_a_clear_error() {
    let dir = scratch("badsrc");
    let empty = dir.join("empty.ast");
    std::fs::write(&empty, b"").unwrap();
    let fifo = dir.join("fifo.ast");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo(3) on a path of this test's own directory.
    assert_eq!(unsafe { mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
    // Refused before any process starts: exit 2, one line naming the radar and the reason.
    for (path, reason) in [
        (empty.clone(), "the file is empty"),
        (dir.to_path_buf(), "is a directory"),
        (fifo.clone(), "FIFO"),
        (dir.join("missing.ast"), "No such file"),
    ] {
        refused_source(
            "badsrc",
            &dir,
            &format!("file:{}", path.display()),
            2,
            reason,
        );
    }
    // Read, and found to hold no plot: the publisher fails, the run with it.
    let random = dir.join("random.ast");
    std::fs::write(
        &random,
        (0..20_000u32)
            .map(|j| (j.wrapping_mul(2_654_435_761) >> 9) as u8)
            .collect::<Vec<u8>>(),
    )
    .unwrap();
    refused_source(
        "badsrc",
        &dir,
        &format!("file:{}", random.display()),
        1,
        "holds no plot of radar 1",
    );
    // A pcap of an unsupported link type (LINKTYPE_IEEE802_11 = 105) with one packet.
    let mut pcap = vec![0xD4, 0xC3, 0xB2, 0xA1, 2, 0, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0];
    pcap.extend(65535u32.to_le_bytes());
    pcap.extend(105u32.to_le_bytes());
    for _ in 0..3 {
        pcap.extend([0u8; 8]);
        pcap.extend(40u32.to_le_bytes());
        pcap.extend(40u32.to_le_bytes());
        pcap.extend([0u8; 40]);
    }
    let wlan = dir.join("wlan.pcap");
    std::fs::write(&wlan, &pcap).unwrap();
    refused_source(
        "badsrc",
        &dir,
        &format!("pcap:{}", wlan.display()),
        1,
        "capture.unsupported_link_type",
    );
    // A recording of another radar only.
    let (_, radars) = recordings(10.0);
    let other = dir.join("other.ast");
    std::fs::write(&other, radars[1].0.concat()).unwrap();
    refused_source(
        "badsrc",
        &dir,
        &format!("file:{}", other.display()),
        1,
        "records of other radars: CAT048 0/2",
    );
}

extern "C" {
    fn mkfifo(path: *const std::ffi::c_char, mode: u32) -> i32;
}

// ---------------------------------------------------------------- numbers from a user

/// The binary with `args` fails at once with exit 2 and one error line that says `expected`.
fn refused(args: &[&str], expected: &str) {
    let out = run(args, Duration::from_secs(30));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: one line, got {stderr}");
    assert!(lines[0].contains(expected), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn numbers_no_run_can_use_are_one_clear_error() {
    let dir = scratch("numbers");
    refused(&["demo", "--timeout-s", "inf"], "--timeout-s must be");
    refused(&["demo", "--timeout-s", "NaN"], "--timeout-s must be");
    refused(&["demo", "--timeout-s=-5"], "--timeout-s must be");
    let (scenario, _) = recordings(10.0);
    let deploy = write(
        &dir,
        "udp.toml",
        &deployment(&scenario, &["udp://127.0.0.1:47001".to_string()]),
    );
    let d = deploy.to_str().unwrap();
    refused(
        &["run", "--config", d, "--duration", "1e30"],
        "--duration-s must be",
    );
    refused(
        &["run", "--config", d, "--timeout-s", "1e300"],
        "--timeout-s must be",
    );
    let slow = write(
        &dir,
        "slow.toml",
        &short_scenario(60.0, 5, 0.0).replace("speed = 0.0 ", "speed = 1e-300 "),
    );
    refused(&["demo", "--scenario", slow.to_str().unwrap()], "speed");
    // Two radars at one site.
    let mut sites = scenario.sites();
    sites[1].lat_deg = sites[0].lat_deg;
    sites[1].lon_deg = sites[0].lon_deg;
    let mut same = boresight_scenario::Scenario::clone(&scenario);
    for (r, s) in same.radars.iter_mut().zip(&sites) {
        r.site = s.clone();
    }
    let same_site = write(
        &dir,
        "same.toml",
        &deployment(
            &same,
            &[
                "udp://127.0.0.1:47001".to_string(),
                "udp://127.0.0.1:47002".to_string(),
            ],
        ),
    );
    refused(
        &["run", "--config", same_site.to_str().unwrap()],
        "two radars at one site",
    );
    let port0 = write(
        &dir,
        "port0.toml",
        &deployment(&scenario, &["udp://127.0.0.1:0".to_string()]),
    );
    refused(&["run", "--config", port0.to_str().unwrap()], "port 0");
    // The simulator's scenario file: two radars at one site.
    let text = short_scenario(60.0, 5, 0.0);
    let twin = write(&dir, "twin.toml", &same_site_scenario(&text));
    refused(
        &["demo", "--scenario", twin.to_str().unwrap()],
        "two radars at one site",
    );
}

/// The scenario text with radar 2 moved onto radar 1's position.
fn same_site_scenario(text: &str) -> String {
    // The default's radars give `position_m = [east, north, up]`, one per [[radar]].
    let positions: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("position_m"))
        .collect();
    assert!(positions.len() >= 2, "positions in the default scenario");
    text.replacen(positions[1], positions[0], 1)
}

// ---------------------------------------------------------------- a run owns its prefix

#[test]
fn a_second_run_on_a_prefix_is_refused_and_a_shorter_prefix_leaves_a_longer_ones_files() {
    let dir = scratch("prefix");
    let scenario = write(&dir, "s.toml", &short_scenario(120.0, 10, 20.0));
    let s = scenario.to_str().unwrap();
    // Not ending in `_`: `<pfx>X` starts with it, as `zzAX` starts with `zzA`.
    let short = format!("zz{}A", std::process::id());
    let long = format!("{short}X");
    let mut first = Command::new(bin())
        .args([
            "demo",
            "--scenario",
            s,
            "--json",
            "--quiet",
            "--prefix",
            &long,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start boresight");
    let stderr = first.stderr.take().expect("stderr");
    let mut lines = BufReader::new(stderr).lines().map_while(Result::ok);
    assert!(
        lines.any(|l| l.contains("started publisher 3")),
        "the first run started"
    );
    let first = Collecting::new(first);
    let before = shm_leftovers(&long).len();
    assert!(before > 0, "the first run has shared memory");
    // The same prefix: refused at once, one line, the first run untouched.
    let second = run(
        &["demo", "--scenario", s, "--json", "--prefix", &long],
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(err.contains("another run is using prefix"), "{err}");
    // A prefix the first one's starts with: runs, sweeps its own files only.
    let other = run(
        &[
            "demo",
            "--scenario",
            s,
            "--json",
            "--quiet",
            "--prefix",
            &short,
        ],
        Duration::from_secs(120),
    );
    assert_eq!(
        other.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&other.stderr)
    );
    let out = first.finish(Duration::from_secs(120));
    assert_eq!(
        out.status.code(),
        Some(0),
        "the first run was not disturbed"
    );
    let r = json(&out.stdout);
    assert_eq!(r["plots"]["lost"].as_u64(), Some(0), "{}", r["plots"]);
    let leftovers = [shm_leftovers(&long), shm_leftovers(&short)].concat();
    sweep(&long);
    sweep(&short);
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

// ---------------------------------------------------------------- one writer, private state

/// Starts the binary with `args`, standard error collected.
fn spawn_quiet(args: &[&str]) -> std::process::Child {
    Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start boresight")
}

/// Waits until `count()` is `want` (the process under test has created its port).
fn wait_for(what: &str, want: usize, count: impl Fn() -> usize) {
    let start = std::time::Instant::now();
    while count() != want {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "{what}: {}",
            count()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_second_publisher_of_a_radar_and_a_second_calibrator_are_refused() {
    use iceoryx2::prelude::PortFactory;
    let dir = scratch("writer");
    let pfx = prefix("writer");
    let scenario = write(&dir, "s.toml", &short_scenario(60.0, 5, 20.0));
    let sc = scenario.to_str().unwrap();
    let services = boresight_wire::Services::open(&pfx, "faults_test").expect("services");
    let plots = services.plots(1).expect("plots service");
    let publisher = [
        "publisher",
        "--prefix",
        &pfx,
        "--scenario",
        sc,
        "--radar",
        "1",
        "--wait-subscribers",
        "1",
        "--wait-timeout-s",
        "60",
    ];
    let first_publisher = Collecting::new(spawn_quiet(&publisher));
    // Whatever happens below, neither first process outlives the test.
    struct KillOnDrop(Vec<i32>);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            for &pid in &self.0 {
                // SAFETY: kill(2) on a process this test started (reaped by its Collecting).
                unsafe { kill(pid, 9) };
            }
        }
    }
    let mut guard = KillOnDrop(vec![first_publisher.pid()]);
    wait_for("the first publisher's port", 1, || {
        plots.dynamic_config().number_of_publishers()
    });
    let second = run(&publisher, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "second publisher: {stderr}");
    assert!(
        stderr.contains("a publisher of boresight/plots/1 is already running"),
        "{stderr}"
    );
    assert_eq!(plots.dynamic_config().number_of_publishers(), 1);

    let calibrator = ["calibrator", "--prefix", &pfx, "--scenario", sc];
    let first_calibrator = Collecting::new(spawn_quiet(&calibrator));
    guard.0.push(first_calibrator.pid());
    wait_for("the first calibrator's port", 1, || {
        services.corrections.dynamic_config().number_of_publishers()
    });
    let second = run(&calibrator, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "second calibrator: {stderr}");
    assert!(
        stderr.contains("a calibrator is already running"),
        "{stderr}"
    );
    for c in [&first_publisher, &first_calibrator] {
        // SAFETY: kill(2) on a process this test started.
        unsafe { kill(c.pid(), SIGTERM) };
    }
    let _ = first_publisher.finish(Duration::from_secs(30));
    let _ = first_calibrator.finish(Duration::from_secs(30));
    guard.0.clear();
    drop(plots);
    drop(services);
    // iceoryx2 keeps the node management file of this test's own node; the sweep takes it.
    let leftovers: Vec<_> = shm_leftovers(&pfx)
        .into_iter()
        .filter(|f| !f.ends_with(".global_mgmt"))
        .collect();
    sweep(&pfx);
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

/// `calibrator --state STATE EXTRA...` under its own prefix: must fail at start (exit 2,
/// as every error of the command line or of the files it names) with one error line that says `expected` (before any radar is waited for).
fn refused_state(test: &str, scenario: &Path, state: &Path, extra: &[&str], expected: &str) {
    let pfx = prefix(test);
    let mut args = vec![
        "calibrator",
        "--prefix",
        &pfx,
        "--scenario",
        scenario.to_str().unwrap(),
        "--state",
        state.to_str().unwrap(),
    ];
    args.extend(extra);
    let out = run(&args, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&out.stderr);
    sweep(&pfx);
    assert_eq!(out.status.code(), Some(2), "{}: {stderr}", state.display());
    assert!(stderr.contains(expected), "{}: {stderr}", state.display());
    assert_eq!(stderr.trim().lines().count(), 1, "one error line: {stderr}");
}

#[test]
fn the_calibrator_state_is_private_never_followed_through_a_symlink_and_never_resumed_silently() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("state");
    let scenario = write(&dir, "s.toml", &short_scenario(60.0, 5, 20.0));
    // A directory others can enter (the scratch directory itself, 0755).
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    refused_state(
        "st_open",
        &scenario,
        &dir.join("cal.json"),
        &[],
        "has mode 0755",
    );
    // A symlink planted at the state directory.
    let private = dir.join("private");
    std::fs::create_dir(&private).unwrap();
    std::fs::set_permissions(&private, std::fs::Permissions::from_mode(0o700)).unwrap();
    let link = dir.join("link");
    std::os::unix::fs::symlink(&private, &link).unwrap();
    refused_state(
        "st_link",
        &scenario,
        &link.join("cal.json"),
        &[],
        "is a symlink",
    );
    // A symlink planted at the state file: refused, its target untouched.
    let victim = dir.join("victim");
    std::fs::write(&victim, "keep").unwrap();
    std::os::unix::fs::symlink(&victim, private.join("cal.json")).unwrap();
    refused_state(
        "st_flink",
        &scenario,
        &private.join("cal.json"),
        &["--resume"],
        "is a symlink",
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
    std::fs::remove_file(private.join("cal.json")).unwrap();
    // An unwritable state path (its directory would be below a regular file): at start.
    refused_state(
        "st_unwr",
        &scenario,
        &victim.join("state").join("cal.json"),
        &[],
        "Not a directory",
    );
    // A state left by an earlier (or a killed) run: not resumed without --resume.
    let stale = private.join("cal.json");
    std::fs::write(&stale, r#"{"epoch":7,"engine":{}}"#).unwrap();
    std::fs::set_permissions(&stale, std::fs::Permissions::from_mode(0o600)).unwrap();
    refused_state("st_stale", &scenario, &stale, &[], "pass --resume");
    // A state others can read is not trusted either.
    std::fs::set_permissions(&stale, std::fs::Permissions::from_mode(0o644)).unwrap();
    refused_state("st_read", &scenario, &stale, &["--resume"], "has mode 0644");
}

#[test]
fn a_state_write_that_fails_mid_run_is_logged_counted_and_the_corrections_go_on() {
    let dir = scratch("stwrite");
    let pfx = prefix("stwrite");
    let scenario = write(&dir, "s.toml", &short_scenario(240.0, 10, 20.0));
    let (collecting, _pid, _rx, reader) = spawn_watched(&[
        "demo",
        "--scenario",
        scenario.to_str().unwrap(),
        "--json",
        "--quiet",
        "--prefix",
        &pfx,
    ]);
    // The launcher keeps the state in its run's private directory.
    let run_dir = std::env::temp_dir().join(format!("boresight-{pfx}"));
    let state = run_dir.join("calibrator-state.json");
    let start = std::time::Instant::now();
    let epoch = || -> u64 {
        std::fs::read_to_string(&state)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["epoch"].as_u64())
            .unwrap_or(0)
    };
    while epoch() < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no state written"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The directory is taken away and a file put in its place: every later write fails.
    std::fs::remove_dir_all(&run_dir).expect("remove the run directory");
    std::fs::write(&run_dir, "in the way").expect("a file in its place");
    let out = collecting.finish(Duration::from_secs(120));
    let stderr = reader.join().unwrap_or_default();
    let _ = std::fs::remove_file(&run_dir);
    let leftovers = shm_leftovers(&pfx);
    sweep(&pfx);
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    assert!(out.status.success(), "{stderr}");
    let r = json(&out.stdout);
    let cal = &r["processes"]["calibrator"];
    let failures = cal["state_write_failures"].as_u64().unwrap();
    let published = cal["epochs_published"].as_u64().unwrap();
    // 240 s at a 10 s period: ~24 publications, at least 2 before the failure.
    assert!(failures >= 5, "{failures} failures of {published}: {cal}");
    assert!(published > failures, "publications went on: {cal}");
    assert!(
        cal["state_last_error"]
            .as_str()
            .unwrap()
            .contains("is not a directory"),
        "{cal}"
    );
    assert_eq!(
        stderr
            .matches("the corrections are still published")
            .count(),
        1,
        "logged once: {stderr}"
    );
    assert!(
        stderr.contains("the calibrator could not write its state"),
        "{stderr}"
    );
}

#[test]
fn the_deployment_s_state_dir_keeps_the_state_across_runs_and_a_restart_continues() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("keep");
    let state_dir = dir.join("state");
    let run_once = |n: usize| {
        // The second run's recording follows the first's (60 s later).
        let (scenario, radars) = recordings_from(60.0, 60 * (n as i64 - 1));
        let sources: Vec<String> = radars
            .iter()
            .enumerate()
            .map(|(i, (blocks, _))| {
                let path = dir.join(format!("run{n}-r{}.ast", i + 1));
                std::fs::write(&path, blocks.concat()).expect("recording");
                format!("file:{}", path.display())
            })
            .collect();
        let text = format!(
            "[calibrator]\nstate_dir = \"{}\"\n\n{}",
            state_dir.display(),
            deployment(&scenario, &sources)
        );
        let out = run_deployment(&format!("keep{n}"), &dir, &text);
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "run {n}: {stderr}");
        (json(&out.stdout), stderr)
    };
    let (first, _) = run_once(1);
    let cal = &first["processes"]["calibrator"];
    assert_eq!(cal["resumed"], false, "{cal}");
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
    assert_eq!(mode(&state_dir), 0o700);
    let file = state_dir.join("calibrator-state.json");
    assert_eq!(mode(&file), 0o600);
    let samples_first = cal["samples_used"].as_u64().unwrap();
    assert!(samples_first > 0, "{cal}");
    // A later recording: the registration continues.
    let (second, stderr) = run_once(2);
    let cal = &second["processes"]["calibrator"];
    assert_eq!(cal["resumed"], true, "{cal}");
    assert!(stderr.contains("resuming from the state at"), "{stderr}");
    assert!(
        cal["samples_used"].as_u64().unwrap() > samples_first,
        "samples continue from {samples_first}: {cal}"
    );
}

// ---------------------------------------------------------------- shared memory is data

/// Sends one batch with the header the caller gives (a forger's: any sequence, total or
/// flags), and wakes the consumers.
fn send_forged(
    publisher: &boresight_wire::services::PlotPublisher,
    notifier: &boresight_wire::services::Notifier,
    header: boresight_wire::PlotBatchHeader,
    plots: &[boresight_wire::Plot],
) {
    let mut sample = publisher
        .loan_slice_uninit(plots.len())
        .expect("loan a batch");
    *sample.user_header_mut() = header;
    let sample = sample.write_from_fn(|i| plots[i]);
    sample.send().expect("send the forged batch");
    notifier.notify().expect("notify");
}

/// One correction table (every radar's entry at `epoch`), converged at `c_rad` (radar 1's
/// entry at `radar1_rad`), σ = 1e-4 rad.
fn send_table(
    publisher: &boresight_wire::services::CorrectionPublisher,
    notifier: &boresight_wire::services::Notifier,
    epoch: u64,
    radar1_rad: f64,
) {
    let table: Vec<boresight_wire::Correction> = [1u16, 2, 3]
        .iter()
        .map(|&id| boresight_wire::Correction {
            epoch,
            radar_id: id,
            azimuth_correction_rad: if id == 1 { radar1_rad } else { 0.0 },
            azimuth_sigma_rad: 1e-4,
            state: boresight_wire::CorrectionState::Converged as u8,
            samples_used: 100,
            ..Default::default()
        })
        .collect();
    let mut sample = publisher
        .loan_slice_uninit(table.len())
        .expect("loan a table");
    *sample.user_header_mut() = boresight_wire::CorrectionHeader::new(
        epoch,
        boresight_wire::monotonic_ns(),
        table.len() as u32,
    );
    let sample = sample.write_from_fn(|i| table[i]);
    sample.send().expect("send the table");
    notifier.notify().expect("notify");
}

/// A same-user process (this test) takes the publishers' and the calibrator's places on a
/// run's services and writes values no genuine writer would: a published total of
/// 999,999,997,417, a batch sequence of 2⁶², a plot sequence of 2⁶², an end of stream from a
/// second publisher, a correction of 0.05 rad (~350 σ from the current one), an epoch of 2⁶²
/// and an epoch that goes backwards. The integrator started by hand rejects and counts each,
/// loses no genuine plot, and keeps every radar to the genuine end of its stream.
#[test]
fn forged_values_in_shared_memory_are_refused_counted_and_no_radar_is_lost() {
    use boresight_wire::PlotBatchHeader;
    use std::sync::atomic::{AtomicBool, AtomicU64};
    use std::sync::Arc;
    let dir = scratch("forge");
    let pfx = prefix("forge");
    let text = short_scenario(60.0, 10, 0.0);
    let sc = write(&dir, "s.toml", &text);
    let scenario =
        boresight_scenario::Scenario::from_toml_str(&text, "forge scenario").expect("scenario");
    let ids = scenario.radar_ids();
    assert_eq!(ids, vec![1, 2, 3]);
    let services = boresight_wire::Services::open(&pfx, "forger").expect("services");
    let plot_services: Vec<_> = ids
        .iter()
        .map(|&id| services.plots(id).expect("plots service"))
        .collect();
    let integrator = spawn_quiet(&[
        "integrator",
        "--prefix",
        &pfx,
        "--scenario",
        sc.to_str().unwrap(),
        "--json",
    ]);
    let integrator = Collecting::new(integrator);
    struct KillOnDrop(i32);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            // SAFETY: kill(2) on a process this test started (reaped by its Collecting).
            unsafe { kill(self.0, 9) };
        }
    }
    let guard = KillOnDrop(integrator.pid());
    use iceoryx2::prelude::PortFactory;
    for svc in &plot_services {
        wait_for("the integrator's subscriber", 1, || {
            svc.dynamic_config().number_of_subscribers()
        });
    }
    let notifier = services
        .notifier(&services.plots_event, "plots")
        .expect("notifier");
    let new_publisher = |k: usize| {
        services
            .plot_publisher(
                &plot_services[k],
                Arc::new(AtomicU64::new(0)),
                Arc::new(AtomicBool::new(false)),
            )
            .expect("plot publisher")
    };
    // Corrections first (the integrator reads them before each batch): epoch 1, a jump of
    // radar 1 to 0.05 rad, an epoch of 2⁶², a genuine epoch 2, epoch 1 again, a genuine 3.
    let corrections = services.correction_publisher().expect("corrections");
    let c_notifier = services
        .notifier(&services.corrections_event, "corrections")
        .expect("notifier");
    for (epoch, radar1_rad) in [
        (1, 0.0),
        (2, 0.05),
        (1 << 62, 0.0),
        (2, 0.0),
        (1, 0.0),
        (3, 0.0),
    ] {
        send_table(&corrections, &c_notifier, epoch, radar1_rad);
    }

    // Every radar's genuine batches, in watermark order across radars.
    let mut batches: Vec<(i64, usize, boresight_publisher::run::Batch)> = Vec::new();
    for (k, &id) in ids.iter().enumerate() {
        for b in boresight_publisher::run::simulated_batches(&scenario, id).expect("batches") {
            batches.push((b.watermark_utc_ns, k, b));
        }
    }
    batches.sort_by_key(|(w, k, _)| (*w, *k));
    let genuine: Vec<u64> = (0..3)
        .map(|k| {
            batches
                .iter()
                .filter(|(_, j, _)| *j == k)
                .map(|(_, _, b)| b.plots.len() as u64)
                .sum()
        })
        .collect();
    let radar1_batches = batches.iter().filter(|(_, k, _)| *k == 0).count();
    let mut publishers: Vec<_> = (0..3).map(|k| Some(new_publisher(k))).collect();
    let mut stats: Vec<boresight_publisher::run::PublisherStats> = ids
        .iter()
        .map(|&id| boresight_publisher::run::PublisherStats {
            radar_id: id,
            ..Default::default()
        })
        .collect();
    let mut sent1 = 0;
    let forged_header = |s: &boresight_publisher::run::PublisherStats, w: i64| PlotBatchHeader {
        watermark_utc_ns: w,
        published_mono_ns: boresight_wire::monotonic_ns(),
        batch_sequence: s.batches + 1,
        plots_published_total: s.plots_published,
        radar_id: 1,
        flags: 0,
        plot_count: 0,
    };
    let mut jumped_plot = false;
    for (w, k, mut b) in batches {
        if k == 0 {
            sent1 += 1;
            let p = publishers[0].as_ref().unwrap();
            if sent1 == radar1_batches / 4 {
                // A published total no radar sent, then a batch sequence of 2⁶².
                let s = &stats[0];
                send_forged(
                    p,
                    &notifier,
                    PlotBatchHeader {
                        plots_published_total: 999_999_997_417,
                        ..forged_header(s, w)
                    },
                    &[],
                );
                send_forged(
                    p,
                    &notifier,
                    PlotBatchHeader {
                        batch_sequence: 1 << 62,
                        ..forged_header(s, w)
                    },
                    &[],
                );
            }
            if sent1 >= radar1_batches / 3 && !jumped_plot && !b.plots.is_empty() {
                // One plot numbered 2⁶² inside a genuine batch.
                b.plots[0].sequence = 1 << 62;
                jumped_plot = true;
            }
            if sent1 == radar1_batches / 2 {
                // The radar's publisher goes; a second one says "end of stream"; then the
                // genuine stream continues from a third.
                std::thread::sleep(Duration::from_millis(500));
                publishers[0] = None;
                let other = new_publisher(0);
                send_forged(
                    &other,
                    &notifier,
                    PlotBatchHeader {
                        batch_sequence: 1,
                        plots_published_total: 0,
                        flags: PlotBatchHeader::END_OF_STREAM,
                        ..forged_header(&stats[0], w)
                    },
                    &[],
                );
                std::thread::sleep(Duration::from_millis(500));
                drop(other);
                publishers[0] = Some(new_publisher(0));
            }
        }
        boresight_publisher::run::send(
            publishers[k].as_ref().unwrap(),
            &notifier,
            ids[k],
            w,
            &b.plots,
            false,
            &mut stats[k],
        )
        .expect("send");
    }
    assert!(jumped_plot);
    for k in 0..3 {
        boresight_publisher::run::send(
            publishers[k].as_ref().unwrap(),
            &notifier,
            ids[k],
            i64::MAX / 2,
            &[],
            true,
            &mut stats[k],
        )
        .expect("end of stream");
    }
    let out = integrator.finish(Duration::from_secs(120));
    std::mem::forget(guard);
    drop(publishers);
    drop(corrections);
    drop(c_notifier);
    drop(notifier);
    drop(plot_services);
    drop(services);
    let leftovers: Vec<_> = shm_leftovers(&pfx)
        .into_iter()
        .filter(|f| !f.ends_with(".global_mgmt"))
        .collect();
    sweep(&pfx);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    let r = json(&out.stdout);
    // Every radar to the genuine end of its stream, nothing counted lost that was sent.
    assert_eq!(r["ended"], "all_streams_ended", "{r}");
    assert_eq!(r["lost"].as_u64(), Some(0), "{r}");
    assert_eq!(
        r["plots_published_by_radars"].as_u64(),
        Some(genuine.iter().sum::<u64>()),
        "{r}"
    );
    let pairs = |key: &str| -> std::collections::BTreeMap<String, u64> {
        serde_json::from_value::<Vec<(String, u64)>>(r[key].clone())
            .expect(key)
            .into_iter()
            .collect()
    };
    let by_reason = pairs("plots_rejected_by_reason");
    let implausible = pairs("implausible_batches");
    assert_eq!(by_reason.get("sequence_jump"), Some(&1), "{r}");
    assert_eq!(
        implausible.get("implausible_published_total"),
        Some(&1),
        "{r}"
    );
    assert_eq!(
        implausible.get("implausible_batch_sequence"),
        Some(&1),
        "{r}"
    );
    assert_eq!(implausible.get("foreign_publisher"), Some(&1), "{r}");
    // The only plot not used is the forged one (the tracker may reject for its own reasons,
    // named otherwise).
    let intake_rejected: u64 = by_reason
        .iter()
        .filter(|(k, _)| {
            boresight_wire::PlotRejection::ALL
                .iter()
                .any(|p| p.name() == k.as_str())
        })
        .map(|(_, n)| n)
        .sum();
    assert_eq!(intake_rejected, 0, "{r}");
    // Corrections: the jump, the three entries of epoch 2⁶², the three of epoch 1 again.
    assert_eq!(r["corrections_rejected"].as_u64(), Some(7), "{r}");
    assert!(r["plots_corrected_central"].as_u64().unwrap() > 0, "{r}");
}

/// The binary with `args` in a mount namespace of its own whose /dev/shm is a 256 KiB tmpfs
/// (as in a container started without --shm-size).
fn run_with_tiny_shm(args: &[&str]) -> Output {
    let mut command = format!(
        "mount -t tmpfs -o size=256k tmpfs /dev/shm && exec {}",
        bin()
    );
    for a in args {
        command += &format!(" '{a}'");
    }
    let child = Command::new("unshare")
        .args(["--mount", "--propagation", "private", "sh", "-c", &command])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("unshare (util-linux) runs the binary in a mount namespace");
    Collecting::new(child).finish(Duration::from_secs(60))
}

#[test]
fn a_shared_memory_too_small_is_one_clear_error_not_a_sigbus() {
    use std::os::unix::process::ExitStatusExt;
    let dir = scratch("tinyshm");
    let scenario = write(&dir, "s.toml", &short_scenario(30.0, 5, 0.0));
    let sc = scenario.to_str().unwrap();
    for (role, args) in [
        (
            "publisher",
            vec!["publisher", "--scenario", sc, "--radar", "1"],
        ),
        ("integrator", vec!["integrator", "--scenario", sc]),
        ("demo", vec!["demo", "--scenario", sc, "--quiet"]),
    ] {
        let pfx = prefix(&format!("tiny{role}"));
        let mut args = args.clone();
        args.extend(["--prefix", &pfx]);
        let out = run_with_tiny_shm(&args);
        sweep(&pfx);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !stderr.contains("mount:") && !stderr.contains("unshare:"),
            "the test needs a mount namespace (root or user namespaces): {stderr}"
        );
        assert_eq!(
            out.status.signal(),
            None,
            "{role}: killed by a signal: {stderr}"
        );
        assert!(!out.status.success(), "{role}: {stderr}");
        assert!(
            stderr.contains("/dev/shm has 256 KiB free"),
            "{role}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{role}: {stderr}");
    }
}

/// The table's row "InternalError for a user without /dev/shm access": in a mount namespace
/// whose /dev/shm is root's alone (tmpfs, mode 0700), each role run as another user
/// (`nobody`, through setpriv) says in one line that /dev/shm is not usable by this user,
/// exits 1, and neither panics nor dies by a signal.
#[test]
fn a_user_without_access_to_dev_shm_gets_one_clear_error() {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::ExitStatusExt;
    let dir = scratch("noshmaccess");
    // `nobody` must reach the binary: a copy in a directory anyone may enter.
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let exe = dir.join("boresight");
    std::fs::copy(bin(), &exe).expect("copy the binary");
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    for role in [
        vec!["demo", "--quiet"],
        vec!["integrator"],
        vec!["publisher", "--radar", "1"],
        vec!["calibrator"],
    ] {
        let pfx = prefix("noshm");
        let command = format!(
            "mount -t tmpfs -o size=64m,mode=0700 tmpfs /dev/shm && exec setpriv --reuid=65534 \
             --regid=65534 --clear-groups {} {} --prefix {pfx}",
            exe.display(),
            role.join(" ")
        );
        let child = Command::new("unshare")
            .args(["--mount", "--propagation", "private", "sh", "-c", &command])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("unshare (util-linux) runs the binary in a mount namespace");
        let out = Collecting::new(child).finish(Duration::from_secs(60));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !stderr.contains("mount:")
                && !stderr.contains("unshare:")
                && !stderr.contains("setpriv:"),
            "the test needs a mount namespace and setpriv (root): {stderr}"
        );
        assert_eq!(out.status.signal(), None, "{role:?}: {stderr}");
        assert_eq!(out.status.code(), Some(1), "{role:?}: {stderr}");
        assert!(
            stderr.contains("/dev/shm is not usable for shared memory by this user"),
            "{role:?}: {stderr}"
        );
        assert!(
            !stderr.contains("panicked") && !stderr.contains("InternalError"),
            "{role:?}: {stderr}"
        );
        assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    }
}

// ---------------------------------------------------------------- defaults that are safe

/// The table's row "the roles started by hand with their defaults on three recordings":
/// each publisher started first with its defaults waits for both consumers (the calibrator
/// and the integrator, started later, a second apart), and the integrator, default mode,
/// orders the recordings behind the watermarks: every record of every file is published,
/// received and used by both consumers; no plot is rejected; each reason is listed once.
#[test]
fn roles_started_by_hand_with_their_defaults_on_recordings_lose_nothing() {
    let dir = scratch("byhand");
    let pfx = prefix("byhand");
    let (scenario, radars) = recordings(120.0);
    let mut sources = Vec::new();
    for (i, (blocks, _)) in radars.iter().enumerate() {
        let path = dir.join(format!("r{}.ast", i + 1));
        std::fs::write(&path, blocks.concat()).expect("recording");
        sources.push(format!("file:{}", path.display()));
    }
    let deploy = write(&dir, "deploy.toml", &deployment(&scenario, &sources));
    let d = deploy.to_str().unwrap();
    let common = ["--config", d, "--prefix", &pfx, "--json"];
    let role = |args: &[&str]| {
        let mut all: Vec<&str> = args.to_vec();
        all.extend(common);
        Collecting::new(spawn_quiet(&all))
    };
    let publishers: Vec<Collecting> = (1..=3)
        .map(|id| role(&["publisher", "--radar", &id.to_string()]))
        .collect();
    std::thread::sleep(Duration::from_secs(1));
    let integrator = role(&["integrator"]);
    std::thread::sleep(Duration::from_secs(1));
    let calibrator = role(&["calibrator"]);
    let outs: Vec<Output> = publishers
        .into_iter()
        .chain([integrator, calibrator])
        .map(|c| c.finish(Duration::from_secs(120)))
        .collect();
    let leftovers: Vec<_> = shm_leftovers(&pfx)
        .into_iter()
        .filter(|f| !f.ends_with(".global_mgmt"))
        .collect();
    sweep(&pfx);
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
    for o in &outs {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let written: u64 = radars.iter().map(|(_, n)| n).sum();
    let published: u64 = outs[..3]
        .iter()
        .map(|o| {
            let r = json(&o.stdout);
            // The feed's report has the publisher's figures flattened beside `source`.
            r["plots_published"]
                .as_u64()
                .unwrap_or_else(|| panic!("{r}"))
        })
        .sum();
    assert_eq!(published, written);
    let integrator = json(&outs[3].stdout);
    assert_eq!(integrator["mode"], "deterministic", "{integrator}");
    let calibrator = json(&outs[4].stdout);
    for (name, r) in [("integrator", &integrator), ("calibrator", &calibrator)] {
        assert_eq!(r["plots_received"].as_u64(), Some(written), "{name}: {r}");
        assert_eq!(r["lost"].as_u64(), Some(0), "{name}: {r}");
        assert_eq!(r["plots_rejected"].as_u64(), Some(0), "{name}: {r}");
        let reasons: Vec<String> =
            serde_json::from_value::<Vec<(String, u64)>>(r["plots_rejected_by_reason"].clone())
                .expect("reasons")
                .into_iter()
                .map(|(k, _)| k)
                .collect();
        let mut unique = reasons.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), reasons.len(), "{name}: {reasons:?}");
    }
    assert_eq!(
        integrator["plots_accepted"].as_u64(),
        Some(written),
        "{integrator}"
    );
}
