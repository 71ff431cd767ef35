//! CAT062 out: the fused targets as ASTERIX CAT062 system tracks (position in WGS-84 and
//! in the system plane, velocity, track number, status, flight level), to UDP (unicast or
//! multicast) or appended to a file of concatenated blocks, the way fusion systems hand
//! their tracks on.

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
    /// Unbuffered: a failed write is the failure of the block it carried.
    File(std::fs::File),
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
            Sink::File(file)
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
            Sink::File(f) => f.write_all(block),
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

    /// Flushes a file sink to disk.
    pub fn finish(&mut self) -> Result<(), Cat062Error> {
        if let Sink::File(f) = &mut self.sink {
            f.flush().map_err(|e| Cat062Error::Io {
                what: "flushing".into(),
                cause: e.to_string(),
            })?;
        }
        Ok(())
    }
}

/// Batches the fusion thread may have queued for the CAT062 thread before it drops the
/// newest (a slow or stuck receiver): ~2 s of updates at 1000 updates/s in 8-target batches.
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

/// The CAT062 output on its own thread behind a bounded queue: [`Cat062Thread::submit`]
/// never blocks the fusion thread. A full queue drops the batch (counted), a failed send
/// loses its block (counted); both are logged at most once a second and fusion goes on.
pub struct Cat062Thread {
    tx: Option<crossbeam::channel::Sender<Vec<Target>>>,
    handle: Option<std::thread::JoinHandle<()>>,
    shared: Shared,
    full_log: RateLimitedLog,
}

impl Cat062Thread {
    /// Starts the thread around an opened output, with a queue of `capacity` batches.
    pub fn start(mut output: Cat062Output, capacity: usize) -> Result<Self, Cat062Error> {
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
            handle: Some(handle),
            shared,
            full_log: RateLimitedLog::new(),
        })
    }

    /// Queues a batch of target updates for sending; never blocks.
    pub fn submit(&mut self, targets: &[Target]) {
        if targets.is_empty() {
            return;
        }
        let Some(tx) = &self.tx else { return };
        if let Err(e) = tx.try_send(targets.to_vec()) {
            let n = e.into_inner().len() as u64;
            if let Ok(mut s) = self.shared.lock() {
                s.1.queue_full_batches += 1;
                s.1.queue_full_targets += n;
            }
            self.full_log.event(|k| {
                tracing::warn!(target: "boresight::cat062", "CAT062 queue full: {k} batches dropped since the last report (the receiver is slower than fusion); fusion goes on")
            });
        }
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
}
