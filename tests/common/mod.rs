//! Helpers of the multi-process tests: they start the real `boresight` binary.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_boresight")
}

/// A prefix of this test alone (iceoryx2 resources under it are invisible to others).
pub fn prefix(test: &str) -> String {
    format!("bst_{}_{}_", test, std::process::id())
}

/// Shared-memory entries still present under `prefix`.
pub fn shm_leftovers(prefix: &str) -> Vec<String> {
    boresight_lifecycle::find_leftovers(prefix)
        .iter()
        .map(|p| p.display().to_string())
        .collect()
}

/// Removes what a failed test may have left (never what another test owns).
pub fn sweep(prefix: &str) {
    boresight_lifecycle::remove_leftovers(prefix);
}

/// A scratch directory of this test, removed when the test ends (pass or fail), so the test
/// command leaves nothing in the temporary directory.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A new, empty scratch directory of this test.
pub fn scratch(test: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("boresight-test-{}-{}", test, std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    Scratch(d)
}

/// The embedded default, shortened and thinned so a test runs in seconds.
pub fn short_scenario(duration_s: f64, aircraft: u32, speed: f64) -> String {
    let base = include_str!("../../scenario/src/default.toml");
    base.replace(
        "duration_s = 900.0",
        &format!("duration_s = {duration_s:.1}"),
    )
    .replace("count = 60", &format!("count = {aircraft}"))
    .replace("speed = 0.0 ", &format!("speed = {speed:.1} "))
}

pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write scenario");
    p
}

/// Runs the binary to completion with a deadline (stops it on expiry). Its output is read
/// while it runs: a report larger than a pipe's buffer must not block it.
pub fn run(args: &[&str], deadline: Duration) -> Output {
    let child = Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start boresight");
    Collecting::new(child).finish(deadline)
}

/// Collects a child's output while it runs (a large report must not block it on a full
/// pipe); `finish` waits for it with a deadline.
pub struct Collecting {
    pid: i32,
    rx: std::sync::mpsc::Receiver<std::io::Result<Output>>,
}

impl Collecting {
    pub fn new(child: Child) -> Self {
        let pid = child.id() as i32;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(child.wait_with_output());
        });
        Self { pid, rx }
    }

    pub fn pid(&self) -> i32 {
        self.pid
    }

    pub fn finish(self, deadline: Duration) -> Output {
        match self.rx.recv_timeout(deadline) {
            Ok(out) => out.expect("collect output"),
            Err(_) => {
                // SAFETY: kill(2) on our own child: SIGTERM, then SIGKILL.
                unsafe { kill(self.pid, 15) };
                std::thread::sleep(Duration::from_secs(5));
                unsafe { kill(self.pid, 9) };
                panic!("process {} did not finish within {deadline:?}", self.pid);
            }
        }
    }
}

pub fn wait_with_deadline(child: &mut Child, deadline: Duration) {
    let start = Instant::now();
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        if start.elapsed() > deadline {
            // SIGTERM first, so a launcher stops and reaps its children; then SIGKILL.
            // SAFETY: kill(2) on our own child.
            unsafe { kill(child.id() as i32, 15) };
            std::thread::sleep(Duration::from_secs(5));
            let _ = child.kill();
            let _ = child.wait();
            panic!("boresight did not finish within {deadline:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// True while a process with this pid exists and is not a zombie.
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit(')')
            .next()
            .unwrap_or("")
            .trim_start()
            .starts_with('Z'),
        Err(_) => false,
    }
}

pub fn json(stdout: &[u8]) -> serde_json::Value {
    let text = String::from_utf8_lossy(stdout);
    let line =
        boresight_lifecycle::last_json_line(&text).unwrap_or_else(|| panic!("no JSON in {text}"));
    serde_json::from_str(line).expect("valid JSON")
}

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

/// A deployment file (`[origin]` and every `[[radar]]`) for the scenario's radars, each
/// reading live UDP on loopback at `base_port + id`.
pub fn udp_deployment(scenario: &boresight_scenario::Scenario, base_port: u16) -> String {
    let mut s = format!(
        "[origin]\nlat_deg = {:?}\nlon_deg = {:?}\nalt_m = {:?}\n",
        scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m
    );
    for r in &scenario.radars {
        let site = &r.site;
        s += &format!(
            "\n[[radar]]\nid = {}\nname = \"{}\"\nsac = 0\nsic = {}\nlat_deg = {:?}\nlon_deg = {:?}\nalt_m = {:?}\n\
             sigma_range_m = {:?}\nsigma_azimuth_deg = {:?}\nscan_period_s = {:?}\nmax_range_m = {:?}\nsource = \"udp://127.0.0.1:{}\"\n",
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
            base_port + site.id,
        );
    }
    s
}
