//! CAT062 out: the fused targets as ASTERIX CAT062 system tracks (position in WGS-84 and
//! in the system plane, velocity, track number, status, measured flight level, Mode 3/A,
//! target identification, Mode S address, update ages, measured information; see
//! `boresight_asterix::mapping::cat062_from_target`), to UDP (unicast or multicast) or
//! appended to a file of concatenated blocks, the way fusion systems hand their tracks on.
//!
//! Back-pressure: a network receiver (UDP, or a pipe / FIFO / socket named by `file:`) may
//! be slow or gone, and fusion must not wait for it, so a full queue drops (counted). A
//! `file:` that is a regular file is a recording: it must hold every update, in order, the
//! same on every run, and a disk is never "gone" the way a receiver is, so the fusion
//! thread waits for the queue instead of dropping (the waits are counted).

use boresight_asterix::mapping::{cat062_from_target, time_of_day_from_utc_ns};
use boresight_geo::{Geodetic, Stereographic};
use boresight_wire::{SystemOrigin, Target};
use std::io::Write;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::path::PathBuf;

/// Largest datagram we send (fits an Ethernet MTU with IP and UDP headers).
pub const MAX_DATAGRAM_BYTES: usize = 1400;

#[derive(Debug, thiserror::Error)]
pub enum Cat062Error {
    #[error("bad CAT062 destination {0:?}: expected udp://ADDR:PORT[?iface=ADDR] or file:PATH")]
    BadSpec(String),
    #[error("CAT062 output {what}: {cause}")]
    Io { what: String, cause: String },
}

enum Sink {
    Udp {
        socket: UdpSocket,
        dest: SocketAddrV4,
    },
    /// Unbuffered: a failed write is the failure of the block it carried. `recording`: a
    /// regular file (not a FIFO, socket or device).
    File {
        file: std::fs::File,
        recording: bool,
    },
}

/// Counters of the CAT062 output.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Cat062Stats {
    /// Records sent (in blocks whose send succeeded).
    pub records: u64,
    /// Records in blocks whose send failed.
    #[serde(default)]
    pub records_lost: u64,
    pub blocks: u64,
    pub bytes: u64,
    /// Targets that CAT062 cannot represent (e.g. outside I062/100's ±4194 km), by count.
    pub not_representable: u64,
}

/// Encodes target updates as CAT062 and sends them.
pub struct Cat062Output {
    sink: Sink,
    sac: u8,
    sic: u8,
    service_id: u8,
    plane: Stereographic,
    /// Records in the block being built.
    pending: u64,
    pub stats: Cat062Stats,
}

impl Cat062Output {
    /// `destination`: `udp://ADDR:PORT[?iface=ADDR]` or `file:PATH`.
    pub fn open(
        destination: &str,
        sac: u8,
        sic: u8,
        origin: SystemOrigin,
    ) -> Result<Self, Cat062Error> {
        let bad = || Cat062Error::BadSpec(destination.to_string());
        let io = |what: &str| {
            let what = format!("{what} {destination}");
            move |e: std::io::Error| Cat062Error::Io {
                what: what.clone(),
                cause: e.to_string(),
            }
        };
        let sink = if let Some(path) = destination.strip_prefix("file:") {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(PathBuf::from(path))
                .map_err(io("opening"))?;
            let recording = file.metadata().map_err(io("inspecting"))?.is_file();
            Sink::File { file, recording }
        } else if let Some(rest) = destination.strip_prefix("udp://") {
            let (addr, query) = rest.split_once('?').unwrap_or((rest, ""));
            let dest: SocketAddrV4 = addr.parse().map_err(|_| bad())?;
            let iface: Option<Ipv4Addr> = match query.strip_prefix("iface=") {
                Some(a) => Some(a.parse().map_err(|_| bad())?),
                None if query.is_empty() => None,
                None => return Err(bad()),
            };
            let socket = socket2::Socket::new(
                socket2::Domain::IPV4,
                socket2::Type::DGRAM,
                Some(socket2::Protocol::UDP),
            )
            .map_err(io("socket for"))?;
            if dest.ip().is_multicast() {
                // Without IP_MULTICAST_IF the datagrams leave by the default route's interface.
                if let Some(i) = iface {
                    socket
                        .set_multicast_if_v4(&i)
                        .map_err(io("multicast interface for"))?;
                }
                socket
                    .set_multicast_loop_v4(true)
                    .map_err(io("multicast loop for"))?;
            }
            let bind = SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0);
            socket.bind(&bind.into()).map_err(io("binding for"))?;
            Sink::Udp {
                socket: socket.into(),
                dest,
            }
        } else {
            return Err(bad());
        };
        let plane = Stereographic::new(Geodetic::from_degrees(
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
        ));
        Ok(Self {
            sink,
            sac,
            sic,
            service_id: 1,
            plane,
            pending: 0,
            stats: Cat062Stats::default(),
        })
    }

    /// Sends one batch of target updates: as many records per block as fit a datagram.
    pub fn send(&mut self, targets: &[Target]) -> Result<(), Cat062Error> {
        let mut block: Vec<u8> = Vec::with_capacity(MAX_DATAGRAM_BYTES);
        let mut record = Vec::with_capacity(128);
        for t in targets {
            let tod = time_of_day_from_utc_ns(t.time_utc_ns);
            let rec = match cat062_from_target(
                t,
                self.sac,
                self.sic,
                self.service_id,
                &self.plane,
                tod,
            ) {
                Ok(r) => r,
                Err(_) => {
                    self.stats.not_representable += 1;
                    continue;
                }
            };
            record.clear();
            if rec.encode(&mut record).is_err() {
                self.stats.not_representable += 1;
                continue;
            }
            if !block.is_empty() && block.len() + record.len() > MAX_DATAGRAM_BYTES {
                self.flush(&mut block)?;
            }
            if block.is_empty() {
                block.extend_from_slice(&[62, 0, 0]);
            }
            block.extend_from_slice(&record);
            self.pending += 1;
        }
        self.flush(&mut block)
    }

    fn flush(&mut self, block: &mut Vec<u8>) -> Result<(), Cat062Error> {
        if block.is_empty() {
            return Ok(());
        }
        let len = block.len() as u16;
        block[1..3].copy_from_slice(&len.to_be_bytes());
        let io = |e: std::io::Error| Cat062Error::Io {
            what: "sending".into(),
            cause: e.to_string(),
        };
        let sent = match &mut self.sink {
            Sink::Udp { socket, dest } => socket.send_to(block, *dest).map(|_| ()),
            Sink::File { file, .. } => file.write_all(block),
        };
        let pending = std::mem::take(&mut self.pending);
        let bytes = block.len() as u64;
        block.clear();
        match sent {
            Ok(()) => {
                self.stats.records += pending;
                self.stats.blocks += 1;
                self.stats.bytes += bytes;
                Ok(())
            }
            Err(e) => {
                self.stats.records_lost += pending;
                Err(io(e))
            }
        }
    }

    /// The output is a recording (a regular file): it must not drop updates (see the
    /// module documentation).
    pub fn is_recording(&self) -> bool {
        matches!(
            self.sink,
            Sink::File {
                recording: true,
                ..
            }
        )
    }

    /// Flushes a file sink to disk.
    pub fn finish(&mut self) -> Result<(), Cat062Error> {
        if let Sink::File { file, .. } = &mut self.sink {
            file.flush().map_err(|e| Cat062Error::Io {
                what: "flushing".into(),
                cause: e.to_string(),
            })?;
        }
        Ok(())
    }
}

/// Batches the fusion thread may have queued for the CAT062 thread before it drops the
/// newest (a slow or stuck receiver) or, for a recording, waits: ~2 s of updates at 1000
/// updates/s in 8-target batches.
pub const CAT062_QUEUE_BATCHES: usize = 256;

/// What the CAT062 thread and its queue counted: sends that failed and batches the queue
/// could not take. Neither stops fusion.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Cat062Losses {
    /// Blocks whose send (or write) failed: their records are lost.
    pub send_errors: u64,
    /// Target updates (and their batches) dropped because the queue to the CAT062 thread
    /// was full (the receiver or the disk is slower than fusion).
    pub queue_full_targets: u64,
    pub queue_full_batches: u64,
    /// A recording (regular file) does not drop: the batches for which the fusion thread
    /// found the queue full and waited, and how long it waited in all, ns.
    #[serde(default)]
    pub queue_full_waits: u64,
    #[serde(default)]
    pub queue_wait_ns: u64,
}

/// At most one log line per second per kind of trouble, with the count since the last one.
#[derive(Debug)]
struct RateLimitedLog {
    last: Option<std::time::Instant>,
    suppressed: u64,
}

impl RateLimitedLog {
    fn new() -> Self {
        Self {
            last: None,
            suppressed: 0,
        }
    }

    /// Calls `log(n)` with the events since the last line, if a second has passed.
    fn event(&mut self, log: impl FnOnce(u64)) {
        self.suppressed += 1;
        let now = std::time::Instant::now();
        if self
            .last
            .is_none_or(|t| now.duration_since(t) >= std::time::Duration::from_secs(1))
        {
            log(self.suppressed);
            self.suppressed = 0;
            self.last = Some(now);
        }
    }
}

type Shared = std::sync::Arc<std::sync::Mutex<(Cat062Stats, Cat062Losses)>>;

/// The CAT062 output on its own thread behind a bounded queue. To a receiver,
/// [`Cat062Thread::submit`] never blocks the fusion thread: a full queue drops the batch
/// (counted). To a recording (a regular file) a full queue makes it wait (counted): the file
/// holds every update. A failed send loses its block (counted); drops, waits and failures are
/// logged at most once a second and fusion goes on.
pub struct Cat062Thread {
    tx: Option<crossbeam::channel::Sender<Vec<Target>>>,
    /// Wait instead of dropping (the output is a recording).
    blocking: bool,
    handle: Option<std::thread::JoinHandle<()>>,
    shared: Shared,
    full_log: RateLimitedLog,
}

impl Cat062Thread {
    /// Starts the thread around an opened output, with a queue of `capacity` batches.
    pub fn start(mut output: Cat062Output, capacity: usize) -> Result<Self, Cat062Error> {
        let blocking = output.is_recording();
        let (tx, rx) = crossbeam::channel::bounded::<Vec<Target>>(capacity.max(1));
        let shared: Shared = Default::default();
        let theirs = shared.clone();
        let handle = std::thread::Builder::new()
            .name("cat062-out".into())
            .spawn(move || {
                let mut errors = RateLimitedLog::new();
                for batch in rx {
                    let result = output.send(&batch);
                    let failed = u64::from(result.is_err());
                    if let Ok(mut s) = theirs.lock() {
                        s.0 = output.stats;
                        s.1.send_errors += failed;
                    }
                    if let Err(e) = result {
                        errors.event(|n| {
                            tracing::warn!(target: "boresight::cat062", "{e} ({n} failed sends since the last report); fusion goes on")
                        });
                    }
                }
                if let Err(e) = output.finish() {
                    tracing::warn!(target: "boresight::cat062", "{e}");
                    if let Ok(mut s) = theirs.lock() {
                        s.1.send_errors += 1;
                    }
                }
                if let Ok(mut s) = theirs.lock() {
                    s.0 = output.stats;
                }
            })
            .map_err(|e| Cat062Error::Io {
                what: "starting the CAT062 thread".into(),
                cause: e.to_string(),
            })?;
        Ok(Self {
            tx: Some(tx),
            blocking,
            handle: Some(handle),
            shared,
            full_log: RateLimitedLog::new(),
        })
    }

    /// Queues a batch of target updates for sending; never blocks, except for a recording
    /// whose queue is full (it waits until the writer took a batch).
    pub fn submit(&mut self, targets: &[Target]) {
        if targets.is_empty() {
            return;
        }
        let Some(tx) = self.tx.as_ref() else { return };
        let tried = tx.try_send(targets.to_vec());
        if let Err(e) = tried {
            let batch = match e {
                crossbeam::channel::TrySendError::Full(b) => b,
                // The writer thread is gone (it ended early): nothing will take the batch.
                crossbeam::channel::TrySendError::Disconnected(b) => {
                    self.count_dropped(b.len() as u64);
                    return;
                }
            };
            if self.blocking {
                let waited = std::time::Instant::now();
                let sent = match self.tx.as_ref() {
                    Some(tx) => tx.send(batch),
                    None => Err(crossbeam::channel::SendError(batch)),
                };
                let wait_ns = waited.elapsed().as_nanos() as u64;
                if let Ok(mut s) = self.shared.lock() {
                    s.1.queue_full_waits += 1;
                    s.1.queue_wait_ns += wait_ns;
                }
                if let Err(e) = sent {
                    self.count_dropped(e.into_inner().len() as u64);
                }
                return;
            }
            self.count_dropped(batch.len() as u64);
        }
    }

    fn count_dropped(&mut self, n: u64) {
        if let Ok(mut s) = self.shared.lock() {
            s.1.queue_full_batches += 1;
            s.1.queue_full_targets += n;
        }
        self.full_log.event(|k| {
            tracing::warn!(target: "boresight::cat062", "CAT062 queue full: {k} batches dropped since the last report (the receiver is slower than fusion); fusion goes on")
        });
    }

    /// What was sent and lost so far.
    pub fn stats(&self) -> (Cat062Stats, Cat062Losses) {
        self.shared.lock().map(|s| *s).unwrap_or_default()
    }

    /// Sends what is queued, flushes, stops the thread; the final counts.
    pub fn finish(&mut self) -> (Cat062Stats, Cat062Losses) {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        self.stats()
    }
}

impl Drop for Cat062Thread {
    fn drop(&mut self) {
        self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_wire::TargetStatus;

    fn target(i: u64) -> Target {
        Target {
            track_id: i + 1,
            time_utc_ns: 1_700_000_000_000_000_000 + i as i64 * 1_000_000,
            x_m: 1000.0 + i as f64,
            y_m: -2000.0,
            vx_mps: 200.0,
            vy_mps: 0.0,
            altitude_m: 9000.0,
            status: TargetStatus::Confirmed as u8,
            ..Target::default()
        }
    }

    fn origin() -> SystemOrigin {
        SystemOrigin {
            lat_deg: 48.0,
            lon_deg: 11.0,
            alt_m: 0.0,
        }
    }

    fn fifo(name: &str) -> std::path::PathBuf {
        let path = std::env::temp_dir().join(format!("boresight-{name}-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).expect("path");
        // SAFETY: mkfifo on a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
        path
    }

    /// A receiver that reads a little and then disappears (the read end of a pipe closes):
    /// every batch is still taken without blocking, the failed writes are counted.
    #[test]
    fn a_receiver_that_disappears_costs_only_a_counter() {
        let path = fifo("cat062-gone");
        let reader_path = path.clone();
        let mut reader = Some(std::thread::spawn(move || {
            use std::io::Read;
            let mut f = std::fs::File::open(&reader_path).expect("open fifo for reading");
            let mut buf = vec![0u8; 4096];
            let _ = f.read_exact(&mut buf);
            // Gone: the writer's next writes fail with EPIPE.
        }));
        let out = Cat062Output::open(&format!("file:{}", path.display()), 0, 100, origin())
            .expect("open fifo for writing");
        // Room for every batch: what is lost here is lost to the receiver leaving alone.
        let mut thread = Cat062Thread::start(out, 4096).expect("thread");
        let mut submitted = 0u64;
        for b in 0..2000u64 {
            let batch: Vec<Target> = (0..8).map(|i| target(b * 8 + i)).collect();
            thread.submit(&batch);
            submitted += batch.len() as u64;
        }
        if let Some(r) = reader.take() {
            r.join().expect("reader");
        }
        let (stats, losses) = thread.finish();
        assert!(losses.send_errors > 0, "{losses:?}");
        assert!(stats.records_lost > 0, "{stats:?}");
        // Every update is accounted for: sent, lost in a failed send, or dropped at the queue.
        assert_eq!(
            stats.records
                + stats.records_lost
                + stats.not_representable
                + losses.queue_full_targets,
            submitted,
            "{stats:?} {losses:?}"
        );
        // What was read before the receiver left arrived.
        assert!(stats.records > 0, "{stats:?}");
        let _ = std::fs::remove_file(&path);
    }

    /// A receiver that stops reading (the pipe fills): the queue fills, further batches are
    /// dropped and counted, and submit still returns at once.
    #[test]
    fn a_stuck_receiver_fills_the_queue_and_drops_are_counted() {
        let path = fifo("cat062-stuck");
        let reader_path = path.clone();
        let (release_tx, release_rx) = std::sync::mpsc::channel::<()>();
        let reader = std::thread::spawn(move || {
            let f = std::fs::File::open(&reader_path).expect("open fifo for reading");
            // Reads nothing until released: the writer blocks once the pipe is full.
            let _ = release_rx.recv();
            drop(f);
        });
        let out = Cat062Output::open(&format!("file:{}", path.display()), 0, 100, origin())
            .expect("open fifo for writing");
        let mut thread = Cat062Thread::start(out, 4).expect("thread");
        // ~2000 × 8 records of ~40 bytes: far more than a 64 KiB pipe and 4 queued batches.
        for b in 0..2000u64 {
            let batch: Vec<Target> = (0..8).map(|i| target(b * 8 + i)).collect();
            thread.submit(&batch);
        }
        let (_, losses) = thread.stats();
        assert!(losses.queue_full_batches > 0, "{losses:?}");
        assert_eq!(losses.queue_full_targets, losses.queue_full_batches * 8);
        release_tx.send(()).expect("release");
        reader.join().expect("reader");
        let (_, losses) = thread.finish();
        assert!(losses.queue_full_batches > 0);
        let _ = std::fs::remove_file(&path);
    }

    /// A recording (a regular file) behind a queue of one batch: the fusion thread waits
    /// instead of dropping, and the file holds every update in the order submitted,
    /// byte-identical from one run to the next.
    #[test]
    fn a_recording_waits_instead_of_dropping_and_holds_every_update() {
        let run = |name: &str| {
            let path =
                std::env::temp_dir().join(format!("boresight-{name}-{}.ast", std::process::id()));
            let _ = std::fs::remove_file(&path);
            let out = Cat062Output::open(&format!("file:{}", path.display()), 0, 100, origin())
                .expect("open recording");
            assert!(out.is_recording());
            let mut thread = Cat062Thread::start(out, 1).expect("thread");
            for b in 0..2000u64 {
                let batch: Vec<Target> = (0..8).map(|i| target(b * 8 + i)).collect();
                thread.submit(&batch);
            }
            let (stats, losses) = thread.finish();
            let bytes = std::fs::read(&path).expect("read recording");
            let _ = std::fs::remove_file(&path);
            (bytes, stats, losses)
        };
        let (bytes, stats, losses) = run("cat062-rec-a");
        assert_eq!(
            (
                losses.queue_full_batches,
                losses.queue_full_targets,
                losses.send_errors
            ),
            (0, 0, 0),
            "{losses:?}"
        );
        assert_eq!(
            (stats.records, stats.records_lost),
            (16_000, 0),
            "{stats:?}"
        );
        let mut numbers = Vec::new();
        for block in boresight_asterix::split_blocks(&bytes) {
            match block.expect("block").decode().expect("decodes") {
                boresight_asterix::Block::Cat062(records) => {
                    numbers.extend(records.iter().map(|r| r.track_number.expect("040")))
                }
                other => panic!("not CAT062: {other:?}"),
            }
        }
        let want: Vec<u16> = (0..16_000u64).map(|i| ((i + 1) % 65_536) as u16).collect();
        assert_eq!(numbers, want, "every update, in order");
        let (again, ..) = run("cat062-rec-b");
        assert_eq!(again, bytes, "the same recording on every run");
    }

    /// A FIFO named by `file:` is a receiver, not a recording: it keeps the drop semantics.
    #[test]
    fn a_fifo_is_a_receiver_not_a_recording() {
        let path = fifo("cat062-kind");
        let reader_path = path.clone();
        let reader = std::thread::spawn(move || {
            use std::io::Read;
            let mut f = std::fs::File::open(&reader_path).expect("open fifo for reading");
            let mut sink = Vec::new();
            let _ = f.read_to_end(&mut sink);
        });
        let out = Cat062Output::open(&format!("file:{}", path.display()), 0, 100, origin())
            .expect("open fifo for writing");
        assert!(!out.is_recording());
        drop(out);
        reader.join().expect("reader");
        let _ = std::fs::remove_file(&path);
    }

    /// End to end through the tracker: plots of two radars (one SSR + Mode S with a
    /// callsign, one PSR only), each with its SAC/SIC as received, make a target whose
    /// CAT062 record carries I062/245 (the callsign), I062/290 (track, PSR, SSR, Mode S
    /// ages) and I062/340 (the newest plot's SAC/SIC, position as measured, Mode C, Mode
    /// 3/A, TYP), and I062/080 MON says two radars contributed.
    #[test]
    fn the_tracker_fills_identification_ages_and_measured_information() {
        use boresight_asterix::mapping::cat062_from_target;
        use boresight_geo::LocalFrame;
        use boresight_wire::{Plot, PlotFlags, RadarSite};
        let site = |id: u16, lat: f64, lon: f64| RadarSite {
            id,
            name: format!("R{id}"),
            lat_deg: lat,
            lon_deg: lon,
            alt_m: 300.0,
            sigma_range_m: 30.0,
            sigma_azimuth_rad: 0.001,
            scan_period_s: 4.0,
            max_range_m: 400_000.0,
        };
        let sites = vec![site(1, 48.0, 10.5), site(2, 48.0, 11.5)];
        let origin = origin();
        let mut tracker = crate::Tracker::new(
            sites.clone(),
            origin,
            crate::TrackerConfig::corrected_tight_gate(),
        )
        .expect("tracker");
        let table = crate::CorrectionTable::new(boresight_wire::RadarSet::new([1, 2]));
        let t0 = 1_781_000_000_000_000_000i64;
        let fl_qfl = 1400i16;
        let mut targets = Vec::new();
        let mut newest = Plot::default();
        let mut seq = [0u64; 2];
        for k in 0..24i64 {
            // Radar 1 at t0 + 4k s, radar 2 two seconds later; 200 m/s east at FL 350.
            for (r, s) in sites.iter().enumerate() {
                let t = t0 + k * 4_000_000_000 + r as i64 * 2_000_000_000;
                let east_m = -20_000.0 + 200.0 * (t - t0) as f64 * 1e-9;
                let frame = LocalFrame::new(Geodetic::from_degrees(48.2, 11.0, 0.0));
                let at = frame.ecef_from_enu(&boresight_geo::Enu {
                    east_m,
                    north_m: 0.0,
                    up_m: f64::from(fl_qfl) * 25.0 * 0.3048,
                });
                let radar = LocalFrame::new(Geodetic::from_degrees(s.lat_deg, s.lon_deg, s.alt_m));
                let polar = radar.polar_of(&at);
                seq[r] += 1;
                let mut p = Plot {
                    measured_utc_ns: t,
                    sequence: seq[r],
                    slant_range_m: polar.slant_range_m,
                    azimuth_rad: polar.azimuth.radians(),
                    radar_id: s.id,
                    flight_level_qfl: fl_qfl,
                    data_source: 25 << 8 | s.id,
                    flags: PlotFlags::FLIGHT_LEVEL_VALID | PlotFlags::DATA_SOURCE_VALID,
                    ..Plot::default()
                };
                if s.id == 1 {
                    p.flags |= PlotFlags::SSR
                        | PlotFlags::MODE_S_VALID
                        | PlotFlags::MODE_3A_VALID
                        | PlotFlags::CALLSIGN_VALID;
                    p.mode_s_address = 0x3C_6589;
                    p.mode_3a = 0o1234;
                    p.callsign = *b"DLH4AB  ";
                } else {
                    p.flags |= PlotFlags::PSR;
                }
                newest = p;
                targets.extend(tracker.process_batch(&[p], &table));
            }
        }
        let t = targets
            .iter()
            .rev()
            .find(|t| t.newest_plot_sequence == newest.sequence && t.newest_plot_radar_id == 2)
            .copied()
            .expect("a target updated by the last plot");
        assert_eq!(t.callsign_text(), Some("DLH4AB"));
        assert_eq!(t.started_utc_ns, t0, "the first plot started the track");
        assert_eq!(t.last_psr_utc_ns, newest.measured_utc_ns);
        assert_eq!(t.last_ssr_utc_ns, newest.measured_utc_ns - 2_000_000_000);
        assert_eq!(t.last_mode_s_utc_ns, t.last_ssr_utc_ns);
        // Radar 1's Mode S plot 2 s before, within the 4 s scan: all three kinds are recent.
        assert_eq!(
            t.recent_detections,
            Target::RECENT_PSR | Target::RECENT_SSR | Target::RECENT_MODE_S
        );
        let plane = Stereographic::new(Geodetic::from_degrees(
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
        ));
        let rec = cat062_from_target(
            &t,
            0,
            100,
            1,
            &plane,
            time_of_day_from_utc_ns(t.time_utc_ns),
        )
        .expect("maps");
        let mut bytes = Vec::new();
        rec.encode(&mut bytes).expect("encodes");
        assert_eq!(
            rec.target_id.map(|i| (i.sti, i.callsign.text())),
            Some((0, "DLH4AB  ".to_string()))
        );
        let ages = rec.update_ages.expect("I062/290");
        // 23 scans of 4 s plus 2 s: beyond what 8 bits carry, so TRK saturates at 63.75 s.
        assert_eq!(ages.trk, Some(255));
        assert_eq!((ages.psr, ages.ssr, ages.mds), (Some(0), Some(8), Some(8)));
        let m = rec.measured_information.expect("I062/340");
        assert_eq!(m.sid.map(|s| (s.sac, s.sic)), Some((25, 2)));
        let pos = m.pos.expect("POS");
        assert!((pos.rho_m() - newest.slant_range_m).abs() <= 1852.0 / 512.0 + 1e-9);
        assert!(
            (pos.theta_rad() - newest.azimuth_rad).abs()
                <= std::f64::consts::TAU / 131_072.0 + 1e-12
        );
        assert_eq!(m.mdc.map(|c| c.quarter_fl), Some(fl_qfl));
        assert_eq!(m.mda, None, "the newest plot (PSR only) had no Mode 3/A");
        assert_eq!(m.typ.map(|t| t.typ), Some(1), "single PSR detection");
        let status = rec.track_status.as_ref().expect("I062/080");
        assert!(!status.mon, "two radars");
        assert_eq!(
            (status.psr(), status.ssr(), status.mds(), status.ads()),
            (Some(false), Some(false), Some(false), Some(true)),
            "PSR, SSR and Mode S within the scan, no ADS-B"
        );
        assert_eq!(rec.mode_3a.map(|m| m.code), Some(0o1234));
        assert_eq!(
            rec.aircraft_derived.as_ref().and_then(|d| d.adr),
            Some(0x3C_6589)
        );
        assert_eq!(rec.measured_flight_level, Some(fl_qfl));
    }
}
