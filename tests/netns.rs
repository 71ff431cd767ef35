//! Several hosts, the way sites are built: ASTERIX over UDP multicast between network
//! namespaces, each a host with its own interface, joined by veth pairs to a bridge (the
//! site LAN) in a namespace of its own.
//!
//! ```text
//!   radar heads 10.77.0.1 ─┐
//!   fusion A    10.77.0.2 ─┤ br0 (LAN namespace)
//!   fusion B    10.77.0.3 ─┤
//!   consumer    10.77.0.4 ─┘
//! ```
//!
//! The radar heads send each radar's CAT048/CAT034 to its own group (239.255.1.ID:8600,
//! `boresight publisher --emit`); fusion A and B (a hot-standby pair) each run
//! `boresight run --config` on the same groups and send CAT062 to 239.255.0.62:8600 (A) and
//! 239.255.0.63:8601 (B); the consumer receives both and compares them.
//!
//! It needs root (or CAP_NET_ADMIN) and `ip` (iproute2). Where namespaces cannot be made the
//! test fails, saying why; `BORESIGHT_SKIP_NETNS=1` turns that into a pass that prints
//! `SKIPPED` and the reason (an explicit choice, never a silent skip).

mod common;
use boresight_asterix::{Block, Cat062Record};
use boresight_scenario::Scenario;
use common::*;
use std::collections::BTreeMap;
use std::net::{Ipv4Addr, UdpSocket};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `ip ARGS…`, its error output on failure.
fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run `ip`: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// The namespaces of one test and the processes started in them: dropped (pass, fail or
/// panic), it stops the processes (SIGTERM, then SIGKILL after 5 s), reaps them, and deletes
/// the namespaces (their veth pairs go with them).
struct Site {
    tag: String,
    namespaces: Vec<String>,
    children: Vec<Started>,
}

/// A process started in a namespace; `output` is `None` once it was reaped.
struct Started {
    pid: i32,
    output: Option<std::sync::mpsc::Receiver<std::io::Result<std::process::Output>>>,
}

impl Site {
    /// The LAN (a bridge) and one namespace per host, `10.77.0.(i+1)` for `hosts[i]`.
    fn build(tag: &str, hosts: &[&str]) -> Result<Site, String> {
        let mut site = Site {
            tag: tag.to_string(),
            namespaces: Vec::new(),
            children: Vec::new(),
        };
        let lan = site.add_namespace("lan")?;
        ip(&[
            "-n",
            &lan,
            "link",
            "add",
            "br0",
            "type",
            "bridge",
            // Without IGMP snooping the bridge floods multicast to every port, as a
            // small unmanaged switch does; no querier is needed.
            "mcast_snooping",
            "0",
        ])?;
        ip(&["-n", &lan, "link", "set", "br0", "up"])?;
        for (i, host) in hosts.iter().enumerate() {
            let ns = site.add_namespace(host)?;
            let port = format!("p{}", i + 1);
            let addr = format!("{}/24", Self::addr(i));
            ip(&["-n", &ns, "link", "set", "lo", "up"])?;
            ip(&[
                "-n", &lan, "link", "add", &port, "type", "veth", "peer", "name", "eth0", "netns",
                &ns,
            ])?;
            ip(&["-n", &lan, "link", "set", &port, "master", "br0"])?;
            ip(&["-n", &lan, "link", "set", &port, "up"])?;
            ip(&["-n", &ns, "addr", "add", &addr, "dev", "eth0"])?;
            ip(&["-n", &ns, "link", "set", "eth0", "up"])?;
            ip(&["-n", &ns, "route", "add", "224.0.0.0/4", "dev", "eth0"])?;
        }
        Ok(site)
    }

    fn addr(i: usize) -> Ipv4Addr {
        Ipv4Addr::new(10, 77, 0, i as u8 + 1)
    }

    fn ns(&self, host: &str) -> String {
        format!("{}-{host}", self.tag)
    }

    fn add_namespace(&mut self, host: &str) -> Result<String, String> {
        let ns = self.ns(host);
        // A namespace of a killed earlier run of this test (same pid, unlikely) goes first.
        let _ = ip(&["netns", "del", &ns]);
        ip(&["netns", "add", &ns])?;
        self.namespaces.push(ns.clone());
        Ok(ns)
    }

    /// `boresight ARGS…` on `host`; standard output collected on a thread while it runs (a
    /// report larger than a pipe must not block it), standard error ours.
    fn spawn(&mut self, host: &str, args: &[&str]) -> usize {
        let child = Command::new("ip")
            .args(["netns", "exec", &self.ns(host), bin()])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("ip netns exec boresight");
        // `ip netns exec` execs boresight: the pid is boresight's.
        let pid = child.id() as i32;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(child.wait_with_output());
        });
        self.children.push(Started {
            pid,
            output: Some(rx),
        });
        self.children.len() - 1
    }

    /// Waits for child `i` (stopped at the deadline), returns its exit code and standard output.
    fn finish(&mut self, i: usize, deadline: Duration) -> (Option<i32>, String) {
        let c = &mut self.children[i];
        let rx = c.output.take().expect("finished once");
        match rx.recv_timeout(deadline) {
            Ok(Ok(out)) => (
                out.status.code(),
                String::from_utf8_lossy(&out.stdout).into_owned(),
            ),
            Ok(Err(e)) => panic!("process {}: {e}", c.pid),
            Err(_) => {
                c.output = Some(rx); // the guard stops and reaps it
                panic!("process {} did not finish within {deadline:?}", c.pid);
            }
        }
    }

    /// Receives on `host` what arrives at each `(group, port)`, a thread per group (a burst
    /// to one never overflows another's socket buffer), until [`Receiver::finish`]; each
    /// thread enters the namespace (setns affects only the calling thread).
    fn receiver(&self, host_index: usize, host: &str, groups: Vec<(Ipv4Addr, u16)>) -> Receiver {
        let ns_path = format!("/run/netns/{}", self.ns(host));
        let iface = Self::addr(host_index);
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let threads = groups
            .into_iter()
            .map(|(group, port)| {
                let (flag, ready, ns_path) = (stop.clone(), ready_tx.clone(), ns_path.clone());
                std::thread::spawn(move || {
                    let f = std::fs::File::open(&ns_path).expect("namespace file");
                    // SAFETY: setns on this thread with a namespace descriptor we hold open.
                    let r = unsafe {
                        libc::setns(std::os::fd::AsRawFd::as_raw_fd(&f), libc::CLONE_NEWNET)
                    };
                    assert_eq!(r, 0, "setns: {}", std::io::Error::last_os_error());
                    let s = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, port)).expect("bind");
                    s.join_multicast_v4(&group, &iface).expect("join");
                    s.set_read_timeout(Some(Duration::from_millis(20)))
                        .expect("timeout");
                    let _ = ready.send(());
                    let mut got = Vec::new();
                    let mut buf = vec![0u8; 65_536];
                    while !flag.load(Ordering::Relaxed) {
                        if let Ok((n, _)) = s.recv_from(&mut buf) {
                            got.push(buf[..n].to_vec());
                        }
                    }
                    got
                })
            })
            .collect::<Vec<_>>();
        for _ in &threads {
            ready_rx
                .recv_timeout(Duration::from_secs(10))
                .expect("receiver ready");
        }
        Receiver { stop, threads }
    }
}

impl Drop for Site {
    fn drop(&mut self) {
        let running: Vec<&Started> = self
            .children
            .iter()
            .filter(|c| c.output.is_some())
            .collect();
        for c in &running {
            // SAFETY: kill(2) on our own child, not yet reaped (its thread reaps it).
            unsafe { libc::kill(c.pid, libc::SIGTERM) };
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        for c in &running {
            let rx = c.output.as_ref().expect("running");
            let left = deadline.saturating_duration_since(Instant::now());
            if rx.recv_timeout(left).is_err() {
                // SAFETY: as above; SIGKILL, then its thread reaps it.
                unsafe { libc::kill(c.pid, libc::SIGKILL) };
                let _ = rx.recv_timeout(Duration::from_secs(5));
            }
        }
        for ns in self.namespaces.iter().rev() {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

struct Receiver {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<Vec<Vec<u8>>>>,
}

impl Receiver {
    /// The datagrams of each group, in the order given.
    fn finish(self) -> Vec<Vec<Vec<u8>>> {
        self.stop.store(true, Ordering::Relaxed);
        self.threads
            .into_iter()
            .map(|t| t.join().expect("receiver thread"))
            .collect()
    }
}

/// The CAT062 records of the datagrams (each must decode whole).
fn cat062(datagrams: &[Vec<u8>]) -> Vec<Cat062Record> {
    let mut records = Vec::new();
    for d in datagrams {
        let (blocks, errors) = boresight_asterix::decode_datagram(d);
        assert!(errors.is_empty(), "{errors:?}");
        for b in blocks {
            match b {
                Block::Cat062(v) => records.extend(v),
                other => panic!("not CAT062: {other:?}"),
            }
        }
    }
    records
}

/// The deployment of `host` (its interface `iface`): the scenario's radars on their groups
/// 239.255.1.ID:8600, CAT062 out to `output`.
fn deployment(scenario: &Scenario, iface: Ipv4Addr, output: &str, sic: u8) -> String {
    let mut text = udp_deployment(scenario, 40_000);
    for id in scenario.radar_ids() {
        text = text.replace(
            &format!("\"udp://127.0.0.1:{}\"", 40_000 + id),
            &format!("\"udp://239.255.1.{id}:8600?iface={iface}\""),
        );
    }
    // A hot standby fuses in measurement-time order behind the radars' watermarks
    // (deterministic), not as the datagrams happen to wake its loop: live, the two hosts'
    // batches differ under load and so, now and then, do their track numbers (measured on a
    // loaded machine: 71 % of records matched live).
    text + &format!(
        "\n[output]\ncat062 = \"{output}\"\nsac = 25\nsic = {sic}\n\n[integrator]\nmode = \"deterministic\"\n"
    )
}

/// Namespaces, or the reason they cannot be made (a failure unless skipping was asked for).
fn site_or_reason(tag: &str, hosts: &[&str]) -> Option<Site> {
    match Site::build(tag, hosts) {
        Ok(s) => Some(s),
        Err(reason) => {
            if std::env::var_os("BORESIGHT_SKIP_NETNS").is_some_and(|v| v == "1") {
                eprintln!("SKIPPED (BORESIGHT_SKIP_NETNS=1): network namespaces cannot be made here: {reason}");
                None
            } else {
                panic!(
                    "network namespaces cannot be made here (root or CAP_NET_ADMIN and iproute2 are needed; \
                     BORESIGHT_SKIP_NETNS=1 skips this test explicitly): {reason}"
                );
            }
        }
    }
}

#[test]
fn radar_heads_fusion_pair_and_consumer_on_four_hosts() {
    let tag = format!("bst{}", std::process::id());
    let hosts = ["radars", "fusion-a", "fusion-b", "consumer"];
    let Some(mut site) = site_or_reason(&tag, &hosts) else {
        return;
    };
    let dir = scratch("netns");
    // 180 s of traffic at 30× real time: 6 s of multicast.
    let text = short_scenario(180.0, 12, 30.0);
    let scenario_path = write(&dir, "s.toml", &text);
    let scenario = Scenario::from_toml_str(&text, "s.toml").expect("scenario");
    let fusion = [
        (1usize, "fusion-a", "udp://239.255.0.62:8600", 100u8),
        (2, "fusion-b", "udp://239.255.0.63:8601", 101),
    ];
    let mut runs = Vec::new();
    for (i, host, out, sic) in fusion {
        let iface = Site::addr(i);
        let config = write(
            &dir,
            &format!("{host}.toml"),
            &deployment(&scenario, iface, &format!("{out}?iface={iface}"), sic),
        );
        let pfx = prefix(&format!("netns_{}", i));
        let args = [
            "run",
            "--config",
            config.to_str().expect("path"),
            "--json",
            "--duration-s",
            "14",
            "--prefix",
            &pfx,
        ];
        runs.push((site.spawn(host, &args), pfx));
    }
    let receiver = site.receiver(
        3,
        "consumer",
        vec![
            (Ipv4Addr::new(239, 255, 0, 62), 8600),
            (Ipv4Addr::new(239, 255, 0, 63), 8601),
        ],
    );
    std::thread::sleep(Duration::from_secs(3)); // both runs joined their groups
    let radars: Vec<usize> = scenario
        .radar_ids()
        .iter()
        .map(|id| {
            let target = format!("udp://239.255.1.{id}:8600?iface={}", Site::addr(0));
            site.spawn(
                "radars",
                &[
                    "publisher",
                    "--scenario",
                    scenario_path.to_str().expect("path"),
                    "--radar",
                    &id.to_string(),
                    "--emit",
                    &target,
                    "--json",
                ],
            )
        })
        .collect();
    let mut sent = BTreeMap::new();
    for (k, i) in radars.into_iter().enumerate() {
        let (code, out) = site.finish(i, Duration::from_secs(60));
        assert_eq!(code, Some(0), "emitter {k}");
        let r = json(out.as_bytes());
        let id = scenario.radar_ids()[k];
        sent.insert(
            id,
            (
                r["plots_published"].as_u64().expect("plots"),
                r["emit"]["datagrams"].as_u64().expect("datagrams"),
            ),
        );
    }
    let mut reports = Vec::new();
    for (i, pfx) in &runs {
        let (code, out) = site.finish(*i, Duration::from_secs(90));
        sweep(pfx);
        assert_eq!(code, Some(0), "run on fusion host {i}: {out}");
        reports.push(json(out.as_bytes()));
    }
    std::thread::sleep(Duration::from_millis(300)); // the last CAT062 datagrams
    let got = receiver.finish();
    drop(site);

    // Every plot the radar heads sent crossed to both fusion hosts.
    for (host, report) in ["A", "B"].iter().zip(&reports) {
        for p in report["processes"]["publishers"]
            .as_array()
            .expect("publishers")
        {
            let id = p["radar_id"].as_u64().expect("radar id") as u16;
            let (plots, datagrams) = sent[&id];
            assert_eq!(
                p["source"]["plots"].as_u64(),
                Some(plots),
                "fusion {host}, radar {id}: {p}"
            );
            assert_eq!(p["source"]["datagrams"].as_u64(), Some(datagrams), "{p}");
            eprintln!(
                "netns: radar {id}: {plots} plots in {datagrams} datagrams crossed to fusion {host}"
            );
        }
        assert_eq!(
            report["plots"]["lost"].as_u64(),
            Some(0),
            "{}",
            report["plots"]
        );
    }
    // The CAT062 of both crossed to the consumer, whole and as each counted it.
    let a = cat062(&got[0]);
    let b = cat062(&got[1]);
    for (host, records, report, sic) in [("A", &a, &reports[0], 100), ("B", &b, &reports[1], 101)] {
        let sent = report["processes"]["integrator"]["cat062"]["records"]
            .as_u64()
            .expect("records");
        assert_eq!(records.len() as u64, sent, "fusion {host}'s CAT062");
        assert!(records.len() > 100, "{} records", records.len());
        assert!(records
            .iter()
            .all(|r| r.data_source == Some(boresight_asterix::SacSic::new(25, sic))));
        let tracks: std::collections::BTreeSet<u16> =
            records.iter().filter_map(|r| r.track_number).collect();
        eprintln!(
            "netns: fusion {host}: {} CAT062 records of {} tracks in {} datagrams crossed to the consumer",
            records.len(),
            tracks.len(),
            got[if host == "A" { 0 } else { 1 }].len()
        );
    }
    // Hot standby: the same tracks. Each record of A is matched with B's of the same track
    // number and time of track.
    let key = |r: &Cat062Record| (r.track_number, r.time_of_track.map(|t| t.0));
    let b_by_key: BTreeMap<_, &Cat062Record> = b.iter().map(|r| (key(r), r)).collect();
    let tracks_a: std::collections::BTreeSet<u16> =
        a.iter().filter_map(|r| r.track_number).collect();
    let tracks_b: std::collections::BTreeSet<u16> =
        b.iter().filter_map(|r| r.track_number).collect();
    let mut matched = 0usize;
    let mut distances_m = Vec::new();
    for r in &a {
        if let Some(o) = b_by_key.get(&key(r)) {
            matched += 1;
            if let (Some(p), Some(q)) = (r.cartesian, o.cartesian) {
                let dx = (p.x - q.x) as f64 * 0.5;
                let dy = (p.y - q.y) as f64 * 0.5;
                distances_m.push(dx.hypot(dy));
            }
        }
    }
    distances_m.sort_by(f64::total_cmp);
    let pct = |q: f64| distances_m[((distances_m.len() - 1) as f64 * q) as usize];
    eprintln!(
        "netns: hot standby: tracks A {} B {} (common {}); records A {} B {}, matched {matched}; \
         position difference median {:.2} m, p99 {:.2} m, max {:.2} m",
        tracks_a.len(),
        tracks_b.len(),
        tracks_a.intersection(&tracks_b).count(),
        a.len(),
        b.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0)
    );
    assert_eq!(tracks_a, tracks_b, "the standby holds the same tracks");
    // Live intake: each instance batches what arrived when its loop woke, so on a loaded
    // machine a few updates fall in another batch on one of the two (measured 97–100 % of
    // records matched with the same tracks); the track set above is the standby's contract.
    assert!(
        matched as f64 >= 0.95 * a.len() as f64,
        "{matched} of {} records matched",
        a.len()
    );
    assert!(pct(0.5) < 1.0, "median {} m", pct(0.5));
}
