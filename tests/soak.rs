//! Live UDP faults through the real binary, and a short soak (every fault at once, the totals checked): this test
//! is the radars' sender, feeding CAT048 over loopback into `boresight run --config` with
//! `udp://` sources, while it pauses processes (SIGSTOP / SIGCONT), floods a feed and, in
//! the soak, a third radar reads a damaged recording. Every test checks that the totals add
//! up exactly: what was sent = what the integrator fused + every loss and rejection the
//! report counts, and that the exit code is 3 when anything was lost.
//!
//! Assertions are on counts and exit codes, never on timings. Where a count depends on a
//! race it is made certain by construction:
//!
//! - a feed that must lose nothing is sent in bursts, each only once the socket's receive
//!   queue is empty again (`/proc/net/udp`), and holds fewer datagrams than the publisher's
//!   queue behind its socket (`QUEUE_DATAGRAMS`): no drop is possible;
//! - a flood is sent while its publisher is stopped (SIGSTOP, every thread seen stopped), in
//!   datagrams padded to [`FLOOD_DATAGRAM_BYTES`] with a block of a category the source does
//!   not read, more bytes than the largest receive buffer the publisher can get
//!   (`2 × min(RECEIVE_BUFFER_BYTES, net.core.rmem_max)`): the kernel must drop some.
//!
//! Each test runs under its own prefix, reaps what it started (the launcher reaps its
//! roles) and checks that nothing is left in shared memory.

mod common;
use boresight_asterix::{Block, Cat048Record};
use common::*;
use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}
const SIGCONT: i32 = 18;
const SIGSTOP: i32 = 19;

/// A flood's datagram: one CAT048 record and a padding block, 60 000 bytes (under the
/// largest UDP payload, 65 507).
const FLOOD_DATAGRAM_BYTES: usize = 60_000;
/// The padding block's category: radar video (CAT240), which a plot source does not read
/// (counted under `other_categories`, not a loss).
const PADDING_CATEGORY: u8 = 240;
/// Datagrams a loss-free feed sends before it waits for the socket's queue to empty.
const BURST_DATAGRAMS: usize = 25;
/// How long a live run goes on (its publishers stop after it); the sending takes a few
/// seconds, so it has ended well before (on the loaded CI machine it once took more than
/// 20 s: the run ended first and the feed's socket was gone).
const RUN_DURATION_S: f64 = 45.0;

// ---------------------------------------------------------------- the radars' records

/// `YYYY-MM-DDTHH:MM:SSZ` of now: a live feed's times of day are placed near the clock.
fn now_rfc3339() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("clock")
        .as_secs() as i64;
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

/// A scenario of `aircraft` starting now, 60 s long (within the consumers' time-jump guard
/// of 60 s, so radars replayed at different paces never trip it), and each radar's plots as
/// CAT048 records (SAC 0, SIC = radar id), in time order.
fn scenario_records(aircraft: u32) -> (boresight_scenario::Scenario, Vec<Vec<Cat048Record>>) {
    let text = short_scenario(60.0, aircraft, 0.0).replace(
        "start_utc = 2026-06-01T11:58:00Z",
        &format!("start_utc = {}", now_rfc3339()),
    );
    let scenario =
        boresight_scenario::Scenario::from_toml_str(&text, "soak scenario").expect("scenario");
    let records = scenario
        .radar_ids()
        .into_iter()
        .map(|id| {
            boresight_publisher::run::simulated_batches(&scenario, id)
                .expect("plots")
                .iter()
                .flat_map(|b| b.plots.clone())
                .filter_map(|p| boresight_asterix::mapping::cat048_from_plot(&p, 0, id as u8).ok())
                .collect()
        })
        .collect();
    (scenario, records)
}

/// One record as a datagram (a CAT048 block of one record): a lost datagram is one plot.
fn datagram(rec: &Cat048Record) -> Vec<u8> {
    Block::Cat048(vec![rec.clone()]).encode().expect("encodes")
}

/// One record and a padding block of another category, [`FLOOD_DATAGRAM_BYTES`] in all.
fn padded_datagram(rec: &Cat048Record) -> Vec<u8> {
    let mut d = datagram(rec);
    let pad = FLOOD_DATAGRAM_BYTES - d.len();
    d.push(PADDING_CATEGORY);
    d.extend((pad as u16).to_be_bytes());
    d.resize(FLOOD_DATAGRAM_BYTES, 0x5a);
    d
}

/// The record with its time of day (I048/140) `by_s` later.
fn shifted(rec: &Cat048Record, by_s: f64) -> Cat048Record {
    let tod = rec.time_of_day.expect("I048/140").seconds();
    Cat048Record {
        time_of_day: boresight_asterix::TimeOfDay::from_seconds((tod + by_s).rem_euclid(86_400.0)),
        ..rec.clone()
    }
}

/// A deployment of the scenario's radars, radar i reading `sources[i]`.
fn deployment(scenario: &boresight_scenario::Scenario, sources: &[String]) -> String {
    let mut text = format!(
        "[origin]\nlat_deg = {}\nlon_deg = {}\nalt_m = {}\n",
        scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m
    );
    for (site, source) in scenario.sites().iter().zip(sources) {
        text += &format!(
            "\n[[radar]]\nid = {id}\nname = \"R{id}\"\nsac = 0\nsic = {id}\nlat_deg = {}\nlon_deg = {}\nalt_m = {}\n\
             sigma_range_m = {}\nsigma_azimuth_deg = {}\nscan_period_s = {}\nsource = \"{source}\"\n",
            site.lat_deg,
            site.lon_deg,
            site.alt_m,
            site.sigma_range_m,
            site.sigma_azimuth_rad.to_degrees(),
            site.scan_period_s,
            id = site.id,
        );
    }
    text
}

// ---------------------------------------------------------------- sockets, from outside

/// A loopback UDP port free now (bound and released: the publisher binds it next).
fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port()
}

/// The kernel's view of the socket bound to 127.0.0.1:`port` (`/proc/net/udp`): bytes in
/// its receive queue and datagrams it dropped. `None` while nothing is bound there.
fn socket_state(port: u16) -> Option<(u64, u64)> {
    let table = std::fs::read_to_string("/proc/net/udp").expect("/proc/net/udp");
    let local = format!("0100007F:{port:04X}");
    table.lines().skip(1).find_map(|line| {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.get(1) != Some(&local.as_str()) {
            return None;
        }
        let rx_queue = u64::from_str_radix(f[4].split(':').nth(1)?, 16).ok()?;
        let drops = f.last()?.parse().ok()?;
        Some((rx_queue, drops))
    })
}

/// Waits until the socket on `port` has nothing queued: its reader took everything sent.
fn wait_drained(port: u16) {
    let start = Instant::now();
    while socket_state(port).is_none_or(|(queued, _)| queued > 0) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "port {port}: {:?} (queued bytes, drops) after 60 s",
            socket_state(port)
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The test's side of the feeds: one socket, and what it sent to each port.
struct Sender {
    socket: UdpSocket,
    sent: std::collections::BTreeMap<u16, u64>,
}

impl Sender {
    fn new() -> Self {
        Sender {
            socket: UdpSocket::bind("127.0.0.1:0").expect("sender socket"),
            sent: Default::default(),
        }
    }

    /// Sends as fast as it can (a flood: whatever the receiver cannot hold is dropped).
    fn flood(&mut self, port: u16, datagrams: &[Vec<u8>]) {
        for d in datagrams {
            self.socket
                .send_to(d, ("127.0.0.1", port))
                .expect("send a datagram");
            *self.sent.entry(port).or_default() += 1;
        }
    }

    /// Sends with no loss possible: in bursts, each once the receive queue is empty, of at
    /// most [`BURST_DATAGRAMS`] and a quarter of the socket's receive buffer (a datagram
    /// takes at most twice its payload there), but at least one datagram.
    fn lossless(&mut self, port: u16, datagrams: &[Vec<u8>]) {
        let budget_bytes = receive_buffer_bytes() / 4;
        let mut rest = datagrams;
        while !rest.is_empty() {
            let mut n = 1;
            let mut bytes = rest[0].len();
            while n < rest.len().min(BURST_DATAGRAMS) && bytes + rest[n].len() <= budget_bytes {
                bytes += rest[n].len();
                n += 1;
            }
            wait_drained(port);
            self.flood(port, &rest[..n]);
            rest = &rest[n..];
        }
        wait_drained(port);
    }

    fn sent(&self, port: u16) -> u64 {
        self.sent.get(&port).copied().unwrap_or(0)
    }
}

// ---------------------------------------------------------------- processes

/// Stops `pid` and waits until every one of its threads is stopped (SIGSTOP is delivered
/// asynchronously; until then the process could still read its socket).
fn stop(pid: i32) {
    // SAFETY: kill(2) on a role of the run this test started.
    assert_eq!(unsafe { kill(pid, SIGSTOP) }, 0, "SIGSTOP {pid}");
    let stopped = || {
        std::fs::read_dir(format!("/proc/{pid}/task"))
            .expect("the process's threads")
            .filter_map(Result::ok)
            .all(|t| {
                std::fs::read_to_string(t.path().join("stat")).is_ok_and(|s| {
                    let state = s.rsplit(')').next().unwrap_or("").trim_start();
                    state.starts_with('T') || state.starts_with('t')
                })
            })
    };
    let start = Instant::now();
    while !stopped() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{pid} not stopped"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn resume(pid: i32) {
    // SAFETY: kill(2) on a role of the run this test started.
    assert_eq!(unsafe { kill(pid, SIGCONT) }, 0, "SIGCONT {pid}");
}

/// A `boresight run --config` under its own prefix, the roles' pids read from the
/// launcher's "launcher: started NAME (pid N)" lines.
struct LiveRun {
    prefix: String,
    collecting: Collecting,
    reader: std::thread::JoinHandle<String>,
    pids: std::collections::BTreeMap<String, i32>,
    started: Instant,
}

impl LiveRun {
    fn start(test: &str, deploy: &std::path::Path, radars: usize) -> Self {
        let prefix = prefix(test);
        let started = Instant::now();
        let mut child = Command::new(bin())
            .args(["run", "--config", deploy.to_str().expect("path")])
            .args(["--json", "--quiet", "--prefix", &prefix])
            .args(["--duration-s", &RUN_DURATION_S.to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start boresight run");
        let stderr = child.stderr.take().expect("stderr");
        let collecting = Collecting::new(child);
        let (tx, rx) = std::sync::mpsc::channel::<String>();
        // Read to the end: a closed pipe would fail the launcher's (and its roles') writes.
        let reader = std::thread::spawn(move || {
            let mut all = String::new();
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line.clone());
                all += &line;
                all.push('\n');
            }
            all
        });
        let mut pids = std::collections::BTreeMap::new();
        while pids.len() < radars + 2 {
            let Ok(line) = rx.recv_timeout(Duration::from_secs(60)) else {
                break;
            };
            if let Some((name, pid)) = line
                .strip_prefix("launcher: started ")
                .and_then(|rest| rest.split_once(" (pid "))
            {
                let pid: i32 = pid.trim_end_matches(')').parse().expect("pid");
                pids.insert(name.to_string(), pid);
            }
        }
        let run = LiveRun {
            prefix,
            collecting,
            reader,
            pids,
            started,
        };
        if run.pids.len() < radars + 2 {
            let pids = run.pids.clone();
            let (out, stderr) = run.finish();
            panic!(
                "the launcher started only {pids:?}: {:?}\n{stderr}",
                out.status
            );
        }
        run
    }

    fn pid(&self, role: &str) -> i32 {
        self.pids[role]
    }

    /// The sending must be over before the live publishers stop (else datagrams would go
    /// to closed sockets, uncounted): a precondition of the test, said if it failed.
    fn check_in_time(&self) {
        assert!(
            self.started.elapsed().as_secs_f64() < RUN_DURATION_S - 2.0,
            "the test took {:.1} s to send its feeds, too close to the run's {RUN_DURATION_S} s",
            self.started.elapsed().as_secs_f64()
        );
    }

    /// Waits for the run's end: its output and standard error; nothing left behind.
    fn finish(self) -> (Output, String) {
        let out = self.collecting.finish(Duration::from_secs(120));
        let stderr = self.reader.join().unwrap_or_default();
        let leftovers = shm_leftovers(&self.prefix);
        sweep(&self.prefix);
        assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
        (out, stderr)
    }
}

// ---------------------------------------------------------------- the totals

/// One radar's figures in the run's report.
struct Feed<'a> {
    published: u64,
    source: &'a serde_json::Value,
}

impl Feed<'_> {
    fn count(&self, key: &str) -> u64 {
        self.source[key]
            .as_u64()
            .unwrap_or_else(|| panic!("{key}: {}", self.source))
    }
    fn rejected(&self, reason: &str) -> u64 {
        self.source["rejected"][reason].as_u64().unwrap_or(0)
    }
    fn dropped(&self) -> u64 {
        self.count("datagrams_dropped_by_kernel") + self.count("datagrams_dropped_in_queue")
    }
    /// Plots the source held and did not give out (`SourceStats::plots_lost`).
    fn lost_in_source(&self) -> u64 {
        let lost: u64 = self.source["rejected"]
            .as_object()
            .expect("rejected")
            .iter()
            .filter(|(r, _)| {
                (r.starts_with("cat048.") && *r != "cat048.no_detection")
                    || r.starts_with("decode.")
            })
            .map(|(_, n)| n.as_u64().unwrap_or(0))
            .sum();
        lost + self.count("time_backwards")
    }
}

fn feeds(r: &serde_json::Value) -> Vec<Feed<'_>> {
    r["processes"]["publishers"]
        .as_array()
        .expect("publishers")
        .iter()
        .map(|p| Feed {
            published: p["plots_published"]
                .as_u64()
                .unwrap_or_else(|| panic!("{p}")),
            source: &p["source"],
        })
        .collect()
}

/// A live feed of one record per datagram: every datagram sent reached the source or was
/// counted as dropped; every record the source read was published, counted as lost, or
/// counted as a duplicate. Returns the plots the feed lost (counted).
fn live_feed_adds_up(name: &str, f: &Feed, sent: u64) -> u64 {
    let read = f.count("datagrams");
    assert_eq!(
        read + f.dropped(),
        sent,
        "{name}: datagrams sent; {}",
        f.source
    );
    assert_eq!(
        f.count("cat048_records"),
        read,
        "{name}: one record each; {}",
        f.source
    );
    assert_eq!(f.count("plots"), f.published, "{name}: {}", f.source);
    eprintln!(
        "{name}: {sent} datagrams sent, {read} read, {} dropped by the kernel, {} in the queue; \
         {} published, {} lost in the source, {} duplicates",
        f.count("datagrams_dropped_by_kernel"),
        f.count("datagrams_dropped_in_queue"),
        f.published,
        f.lost_in_source(),
        f.count("duplicates")
    );
    assert_eq!(
        f.published + f.lost_in_source() + f.count("duplicates") + f.dropped(),
        sent,
        "{name}: records sent = published + lost + duplicates + dropped; {}",
        f.source
    );
    f.lost_in_source() + f.dropped()
}

/// What the consumers did with what was published: nothing lost in transit, and the
/// integrator fused (accepted) or rejected, counted, every plot it received. Returns the
/// plots fused and rejected by the integrator.
fn consumers_add_up(r: &serde_json::Value) -> (u64, u64) {
    let p = &r["plots"];
    let published: u64 = feeds(r).iter().map(|f| f.published).sum();
    assert_eq!(p["published"].as_u64(), Some(published), "{p}");
    let integrator = &r["processes"]["integrator"];
    let calibrator = &r["processes"]["calibrator"];
    let received = integrator["plots_received"].as_u64().unwrap();
    let fused = integrator["plots_accepted"].as_u64().unwrap();
    let rejected = integrator["plots_rejected"].as_u64().unwrap();
    assert_eq!(fused + rejected, received, "{integrator}");
    eprintln!(
        "consumers: {published} published, integrator {received} received, {fused} fused, \
         {rejected} rejected {}; headline {p}",
        integrator["plots_rejected_by_reason"]
    );
    for (name, role) in [("integrator", integrator), ("calibrator", calibrator)] {
        assert_eq!(role["ended"], "all_streams_ended", "{name}: {role}");
        assert_eq!(role["lost"].as_u64(), Some(0), "{name}: {role}");
        assert_eq!(
            role["plots_received"].as_u64(),
            Some(published),
            "{name}: {role}"
        );
    }
    assert_eq!(p["lost_in_transit"].as_u64(), Some(0), "{p}");
    assert_eq!(p["lost_unsent"].as_u64(), Some(0), "{p}");
    assert_eq!(
        p["lost"].as_u64(),
        p["lost_in_sources"].as_u64(),
        "the headline adds up: {p}"
    );
    for publisher in r["processes"]["publishers"].as_array().unwrap() {
        assert_eq!(publisher["terminated"], false, "{publisher}");
    }
    (fused, rejected)
}

/// A live-UDP deployment of the scenario's radars on free loopback ports.
fn udp_sources(scenario: &boresight_scenario::Scenario) -> (Vec<u16>, Vec<String>) {
    let ports: Vec<u16> = scenario
        .radar_ids()
        .iter()
        .map(|_| free_udp_port())
        .collect();
    let sources = ports
        .iter()
        .map(|p| format!("udp://127.0.0.1:{p}"))
        .collect();
    (ports, sources)
}

/// Waits until every live feed's socket is bound (datagrams sent before would be refused by
/// the kernel, counted nowhere).
fn wait_bound(ports: &[u16]) {
    let start = Instant::now();
    while ports.iter().any(|&p| socket_state(p).is_none()) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "ports {ports:?} not bound"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The receive buffer a publisher's socket gets: it asks `RECEIVE_BUFFER_BYTES`, the
/// kernel caps that at `net.core.rmem_max` and doubles it.
fn receive_buffer_bytes() -> usize {
    let rmem_max: usize = std::fs::read_to_string("/proc/sys/net/core/rmem_max")
        .expect("net.core.rmem_max")
        .trim()
        .parse()
        .expect("a number");
    2 * boresight_publisher::source::RECEIVE_BUFFER_BYTES.min(rmem_max)
}

/// The most the kernel can hold for a publisher's socket: its buffer, and one datagram
/// over it (the kernel charges a datagram before it checks the limit).
fn largest_receive_buffer_bytes() -> usize {
    receive_buffer_bytes() + 65_536
}

/// Datagrams of [`FLOOD_DATAGRAM_BYTES`] that overflow the largest receive buffer.
fn flood_datagrams() -> usize {
    largest_receive_buffer_bytes() / FLOOD_DATAGRAM_BYTES + 16
}

// ---------------------------------------------------------------- the tests

/// The table's rows "one plot with a time of day 6 h off" and "every datagram sent twice",
/// over live UDP: radar 1's feed carries one record 6 h off in its middle, radar 3 its very
/// first record 6 h off, radar 2 sends every datagram twice. Each bad time rejects that one
/// plot (counted `cat048.time_jump`), not the radar's stream; every duplicate is counted and
/// dropped; exit 3 (plots were lost).
#[test]
fn live_udp_a_time_6_h_off_rejects_one_plot_and_duplicates_are_dropped() {
    let dir = scratch("soak_live");
    let (scenario, records) = scenario_records(10);
    let (ports, sources) = udp_sources(&scenario);
    let deploy = write(&dir, "deploy.toml", &deployment(&scenario, &sources));
    let run = LiveRun::start("soak_live", &deploy, ports.len());
    wait_bound(&ports);
    let mut sender = Sender::new();
    let mid = records[0].len() / 2;
    let radar1: Vec<Vec<u8>> = records[0]
        .iter()
        .enumerate()
        .map(|(i, r)| {
            datagram(&if i == mid {
                shifted(r, 6.0 * 3600.0)
            } else {
                r.clone()
            })
        })
        .collect();
    let radar2: Vec<Vec<u8>> = records[1]
        .iter()
        .flat_map(|r| [datagram(r), datagram(r)])
        .collect();
    // Radar 3: its very first record 6 h off (nothing yet to compare it with).
    let radar3: Vec<Vec<u8>> = records[2]
        .iter()
        .enumerate()
        .map(|(i, r)| {
            datagram(&if i == 0 {
                shifted(r, 6.0 * 3600.0)
            } else {
                r.clone()
            })
        })
        .collect();
    for (port, feed) in ports.iter().zip([&radar1, &radar2, &radar3]) {
        assert!(feed.len() < boresight_publisher::source::QUEUE_DATAGRAMS);
        sender.lossless(*port, feed);
    }
    run.check_in_time();
    let (out, stderr) = run.finish();
    assert_eq!(
        out.status.code(),
        Some(3),
        "a plot was lost: exit 3; {stderr}"
    );
    let r = json(&out.stdout);
    let f = feeds(&r);
    let lost: u64 = (0..3)
        .map(|i| live_feed_adds_up(&format!("radar {}", i + 1), &f[i], sender.sent(ports[i])))
        .sum();
    let written: Vec<u64> = records.iter().map(|r| r.len() as u64).collect();
    // Radar 1: that one plot, and only it.
    assert_eq!(f[0].published, written[0] - 1, "{}", f[0].source);
    assert_eq!(f[0].rejected("cat048.time_jump"), 1, "{}", f[0].source);
    assert_eq!(f[0].count("time_backwards"), 0, "{}", f[0].source);
    // Radar 2: every record once, every second copy counted and dropped.
    assert_eq!(f[1].published, written[1], "{}", f[1].source);
    assert_eq!(f[1].count("duplicates"), written[1], "{}", f[1].source);
    assert_eq!(f[2].published, written[2] - 1, "{}", f[2].source);
    assert_eq!(f[2].rejected("cat048.time_jump"), 1, "{}", f[2].source);
    assert_eq!(f[2].count("time_backwards"), 0, "{}", f[2].source);
    for feed in &f {
        assert_eq!(feed.dropped(), 0, "sent losslessly: {}", feed.source);
    }
    let (fused, rejected) = consumers_add_up(&r);
    let p = &r["plots"];
    assert_eq!(p["lost_in_sources"].as_u64(), Some(2), "{p}");
    assert_eq!(p["duplicates_dropped"].as_u64(), Some(written[1]), "{p}");
    assert_eq!(p["datagrams_dropped"].as_u64(), Some(0), "{p}");
    assert_eq!(
        p["lost_is_lower_bound"], false,
        "nothing of unknown size lost: {p}"
    );
    let sent: u64 = ports.iter().map(|&port| sender.sent(port)).sum();
    assert_eq!(
        sent,
        fused + rejected + lost + written[1],
        "sent = fused + counted"
    );
}

/// The table's row "a UDP feed faster than the pipeline takes it", end to end: radar 3's
/// publisher is stopped while its feed floods (more bytes than its socket can hold), then
/// resumed, once in the middle of its feed and once at its end. Every datagram the kernel dropped is in the report (the same count the kernel
/// gives for the socket), in the headline, and the exit code is 3; the clean radars lose
/// nothing; everything sent is fused or counted.
#[test]
fn a_udp_flood_through_the_binary_is_counted_in_the_report_and_the_exit_code() {
    let dir = scratch("soak_flood");
    let flood = flood_datagrams();
    // Enough aircraft (60) that radar 3's feed, one plot per datagram, holds two floods and
    // more.
    let (scenario, records) = scenario_records(60);
    assert!(records[2].len() > 3 * flood, "{} plots", records[2].len());
    let (ports, sources) = udp_sources(&scenario);
    let deploy = write(&dir, "deploy.toml", &deployment(&scenario, &sources));
    let run = LiveRun::start("soak_flood", &deploy, ports.len());
    wait_bound(&ports);
    let mut sender = Sender::new();
    for i in 0..2 {
        let feed: Vec<Vec<u8>> = records[i].iter().map(datagram).collect();
        sender.lossless(ports[i], &feed);
    }
    // Two floods: one in the middle (its drops reach the publisher with the next datagram,
    // SO_RXQ_OVFL) and one at the very end (no datagram after it: only the count read when
    // the socket is closed, SO_MEMINFO, has them).
    let radar3: Vec<Vec<u8>> = records[2].iter().map(padded_datagram).collect();
    let (before, rest) = radar3.split_at(radar3.len() / 4);
    let (flood1, rest) = rest.split_at(flood);
    let (between, flood2) = rest.split_at(rest.len() - flood);
    sender.lossless(ports[2], before);
    let publisher3 = run.pid("publisher 3");
    for (flooded, after) in [(flood1, between), (flood2, &[][..])] {
        stop(publisher3);
        sender.flood(ports[2], flooded);
        resume(publisher3);
        sender.lossless(ports[2], after);
    }
    wait_drained(ports[2]);
    let (_, kernel_drops) = socket_state(ports[2]).expect("radar 3's socket");
    run.check_in_time();
    let (out, stderr) = run.finish();
    assert_eq!(
        out.status.code(),
        Some(3),
        "datagrams dropped: exit 3; {stderr}"
    );
    let r = json(&out.stdout);
    let f = feeds(&r);
    let lost: Vec<u64> = (0..3)
        .map(|i| live_feed_adds_up(&format!("radar {}", i + 1), &f[i], sender.sent(ports[i])))
        .collect();
    assert_eq!(lost[..2], [0, 0], "the clean feeds");
    assert!(kernel_drops > 0, "the flood overflowed the socket");
    assert_eq!(
        f[2].count("datagrams_dropped_by_kernel"),
        kernel_drops,
        "the kernel's count: {}",
        f[2].source
    );
    // Every padding block read, none counted as a loss.
    assert_eq!(
        f[2].source["other_categories"][PADDING_CATEGORY.to_string()].as_u64(),
        Some(f[2].count("datagrams")),
        "{}",
        f[2].source
    );
    let (fused, rejected) = consumers_add_up(&r);
    let p = &r["plots"];
    assert_eq!(p["datagrams_dropped"].as_u64(), Some(f[2].dropped()), "{p}");
    assert_eq!(p["lost_is_lower_bound"], true, "{p}");
    assert_eq!(p["lost_in_sources"].as_u64(), Some(0), "{p}");
    let sent: u64 = ports.iter().map(|&port| sender.sent(port)).sum();
    assert_eq!(sent, fused + rejected + lost[2], "sent = fused + counted");
}

/// The short soak of item 9: a live run whose radar 1 reads a damaged recording (a block
/// with a wrong LEN, 2 KB of garbage further on), radar 2 a clean live feed during which the
/// integrator is paused and resumed, and radar 3 a live feed flooded while its publisher is
/// paused and resumed. The totals add up: every record sent live is fused or counted; the
/// recording loses at most the damaged block's records, with the bytes skipped counted; the
/// exit code is 3.
#[test]
fn soak_a_paused_integrator_a_paused_flooded_publisher_and_a_damaged_file_add_up() {
    let dir = scratch("soak");
    let flood = flood_datagrams();
    let (scenario, records) = scenario_records(60);
    assert!(records[2].len() > 3 * flood, "{} plots", records[2].len());
    // Radar 1: a recording, damaged as in faults.rs (blocks of up to 8 records).
    let blocks: Vec<Vec<u8>> = records[0]
        .chunks(8)
        .map(|c| Block::Cat048(c.to_vec()).encode().expect("encodes"))
        .collect();
    let mid = blocks.len() / 2;
    let mut file = Vec::new();
    let mut damaged_records = 0u64;
    for (k, b) in blocks.iter().enumerate() {
        if k == mid {
            let mut bad = b.clone();
            bad[1..3].copy_from_slice(&0x0fffu16.to_be_bytes());
            damaged_records = records[0].chunks(8).nth(k).map_or(0, |c| c.len()) as u64;
            file.extend(bad);
        } else {
            file.extend(b);
        }
        if k == mid + 5 {
            file.extend((0..2048u32).map(|j| (j.wrapping_mul(2_654_435_761) >> 11) as u8));
        }
    }
    let recording = dir.join("r1.ast");
    std::fs::write(&recording, &file).expect("recording");
    let (mut ports, mut sources) = udp_sources(&scenario);
    ports.remove(0);
    sources[0] = format!("file:{}", recording.display());
    let deploy = write(&dir, "deploy.toml", &deployment(&scenario, &sources));
    let run = LiveRun::start("soak", &deploy, 3);
    wait_bound(&ports);
    let mut sender = Sender::new();
    // Radar 2: the integrator paused for a while in the middle of its feed.
    let radar2: Vec<Vec<u8>> = records[1].iter().map(datagram).collect();
    let (first, second) = radar2.split_at(radar2.len() / 2);
    sender.lossless(ports[0], first);
    let integrator = run.pid("integrator");
    stop(integrator);
    sender.lossless(ports[0], &second[..second.len() / 2]);
    std::thread::sleep(Duration::from_millis(500));
    resume(integrator);
    sender.lossless(ports[0], &second[second.len() / 2..]);
    // Radar 3: flooded while its publisher is paused.
    let radar3: Vec<Vec<u8>> = records[2].iter().map(padded_datagram).collect();
    let (before, rest) = radar3.split_at(radar3.len() / 3);
    let (flooded, after) = rest.split_at(flood);
    sender.lossless(ports[1], before);
    let publisher3 = run.pid("publisher 3");
    stop(publisher3);
    sender.flood(ports[1], flooded);
    resume(publisher3);
    sender.lossless(ports[1], after);
    run.check_in_time();
    let (out, stderr) = run.finish();
    assert_eq!(out.status.code(), Some(3), "data lost: exit 3; {stderr}");
    let r = json(&out.stdout);
    let f = feeds(&r);
    // The recording: at most the damaged block's records lost, the skipped bytes counted.
    let written1 = records[0].len() as u64;
    assert!(damaged_records > 0);
    assert!(
        f[0].published >= written1 - damaged_records && f[0].published < written1,
        "radar 1: {} of {written1} published, {damaged_records} in the damaged block; {}",
        f[0].published,
        f[0].source
    );
    assert_eq!(f[0].rejected("capture.resync"), 2, "{}", f[0].source);
    assert!(f[0].count("bytes_skipped") >= 2048, "{}", f[0].source);
    assert_eq!(f[0].source["end_of_stream"], true, "{}", f[0].source);
    // The live feeds: every datagram and record accounted for.
    let lost2 = live_feed_adds_up("radar 2", &f[1], sender.sent(ports[0]));
    let lost3 = live_feed_adds_up("radar 3", &f[2], sender.sent(ports[1]));
    assert_eq!(lost2, 0, "radar 2, sent losslessly: {}", f[1].source);
    assert!(
        f[2].count("datagrams_dropped_by_kernel") > 0,
        "{}",
        f[2].source
    );
    let (fused, rejected) = consumers_add_up(&r);
    let p = &r["plots"];
    assert_eq!(
        p["bytes_skipped"].as_u64(),
        Some(f[0].count("bytes_skipped")),
        "{p}"
    );
    assert_eq!(p["datagrams_dropped"].as_u64(), Some(f[2].dropped()), "{p}");
    // Datagrams dropped and bytes skipped: their plots' number is unknown, `lost` only
    // what is known, and the report says so.
    assert_eq!(p["lost_is_lower_bound"], true, "{p}");
    assert_eq!(
        p["lost_in_sources"].as_u64(),
        Some(f[0].lost_in_source() + f[1].lost_in_source() + f[2].lost_in_source()),
        "{p}"
    );
    // Sent = fused + counted: the live records exactly, the recording's up to what the
    // resynchronisation skipped (its records unknown, its bytes counted).
    let sent = sender.sent(ports[0]) + sender.sent(ports[1]) + written1;
    let counted = fused + rejected + lost3 + f[0].lost_in_source();
    assert!(
        sent >= counted && sent - counted <= damaged_records,
        "sent {sent}, fused {fused} + rejected {rejected} + counted losses; {p}"
    );
}
