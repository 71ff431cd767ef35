//! ASTERIX sources of the publisher, for real radars (`boresight run --config FILE`): one
//! radar's CAT048 plots and CAT034 watermarks out of a raw ASTERIX recording (`file:PATH`), a
//! pcap / pcapng capture of its UDP feed (`pcap:PATH`) or the live feed
//! (`udp://GROUP:PORT[?iface=ADDR]`, unicast or multicast), as the [`Batch`]es the publisher
//! sends into shared memory.
//!
//! - [`SourceSpec`]: the `source` text of the deployment file, parsed.
//! - [`AsterixSource`]: the decoding, selection (SAC/SIC), time resolution and ordering,
//!   driven by datagrams; no I/O, so tests feed it anything.
//! - [`DatagramInput`]: the file, capture or socket, polled with a timeout.
//! - [`RadarSource`]: both together, what a publisher process runs:
//!
//! ```no_run
//! use boresight_publisher::source::{RadarSource, SourceConfig, SourcePoll, SourceSpec};
//! use std::time::Duration;
//! let spec = SourceSpec::parse("udp://239.255.0.1:8600?iface=127.0.0.1")?;
//! let mut source = RadarSource::open(&spec, SourceConfig::new(1, 25, 1))?;
//! loop {
//!     match source.poll(Duration::from_millis(50))? {
//!         SourcePoll::Batch(batch) => { /* publish it */ }
//!         SourcePoll::Idle => { /* look at the termination flag */ }
//!         SourcePoll::End(last) => { /* publish `last` if any, then END_OF_STREAM */ break }
//!     }
//! }
//! # Ok::<(), boresight_publisher::source::SourceError>(())
//! ```
//!
//! [`Batch`]: crate::run::Batch

mod input;
mod spec;
mod stream;
mod udp;

pub use input::{capture_error_kind, check_recording, now_utc_ns, DatagramInput, InputPoll};
pub use spec::{SourceSpec, UdpSpec};
pub use stream::AsterixSource;
pub(crate) use udp::sender as udp_sender;
pub use udp::{BoundUdp, UdpDrops, UdpOptions, UdpReceiver, QUEUE_DATAGRAMS, RECEIVE_BUFFER_BYTES};

use crate::run::Batch;
use boresight_wire::RadarId;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Default reorder window, ns (the deployment file's default `reorder_window_s`).
pub const DEFAULT_REORDER_WINDOW_NS: i64 =
    (boresight_scenario::deployment::DEFAULT_REORDER_WINDOW_S * 1e9) as i64;

/// Why a source could not be set up or read.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The source text is not `file:PATH`, `pcap:PATH` or `udp://GROUP:PORT[?iface=ADDR]`.
    #[error("source {spec:?}: {reason}")]
    BadSpec { spec: String, reason: String },
    /// The file or capture cannot be opened (or is not a pcap / pcapng file).
    #[error("source {spec}: cannot open: {cause}")]
    Open { spec: String, cause: String },
    /// A socket operation failed.
    #[error("source {spec}: {what}: {cause}")]
    Socket {
        spec: String,
        what: &'static str,
        cause: std::io::Error,
    },
}

/// Which radar to take from a feed, and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceConfig {
    /// The radar's id in the deployment (the plots' `radar_id`).
    pub radar_id: RadarId,
    /// The SAC/SIC (I048/010, I034/010) that selects its records in the feed.
    pub sac: u8,
    pub sic: u8,
    /// How long plots are held behind the newest time seen, to put them in time order
    /// (see [`AsterixSource`]), ns.
    pub reorder_window_ns: i64,
    /// A UTC time near the first record (the recording's date): the first time of day is
    /// placed within ±12 h of it. `None`: the first datagram's capture time, else now.
    pub reference_utc_ns: Option<i64>,
}

impl SourceConfig {
    /// Radar `radar_id` is `sac`/`sic` in the feed; default reorder window, no reference.
    pub fn new(radar_id: RadarId, sac: u8, sic: u8) -> Self {
        SourceConfig {
            radar_id,
            sac,
            sic,
            reorder_window_ns: DEFAULT_REORDER_WINDOW_NS,
            reference_utc_ns: None,
        }
    }
}

impl SourceConfig {
    /// The configuration of a radar of the deployment file (its SAC/SIC and reorder
    /// window); the recording's date is left to the capture times (or now).
    pub fn from_deployed(radar: &boresight_scenario::deployment::DeployedRadar) -> Self {
        SourceConfig {
            reorder_window_ns: (radar.reorder_window_s * 1e9).round() as i64,
            ..SourceConfig::new(radar.site.id, radar.sac, radar.sic)
        }
    }
}

/// What a source saw, for the report. Reasons are short stable names: `decode.<kind>` (a
/// block that does not decode), `cat048.<kind>` (a record that is no plot, e.g.
/// `cat048.no_detection`), `cat034.<kind>`, `capture.<kind>` (a packet or file the capture
/// reader skipped).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SourceStats {
    pub radar_id: RadarId,
    pub sac: u8,
    pub sic: u8,
    /// Datagrams (raw file: blocks) and their bytes.
    pub datagrams: u64,
    pub bytes: u64,
    /// Records of this radar: CAT048 target reports and CAT034 service messages.
    pub cat048_records: u64,
    pub cat034_records: u64,
    /// North markers and sector crossings of this radar that gave a time.
    pub north_markers: u64,
    pub sector_crossings: u64,
    /// CAT034 messages of other types (not used).
    pub service_other: u64,
    /// North markers and sector crossings that came before any plot, far from the feed's
    /// clock: not taken as the stream's time (they could lock the radar out); no batch.
    pub service_unanchored: u64,
    /// Plots given out, and batches.
    pub plots: u64,
    pub batches: u64,
    /// Plots dropped because they are older than a watermark already given out.
    pub time_backwards: u64,
    /// Records skipped, by reason.
    pub rejected: BTreeMap<String, u64>,
    /// The first message of each reason, for the log.
    pub examples: BTreeMap<String, Vec<String>>,
    /// Records of other radars, by "CATnnn SAC/SIC".
    pub other_sources: BTreeMap<String, u64>,
    /// Blocks of categories that are not this radar's plots (CAT062, unknown ones), by
    /// category number.
    pub other_categories: BTreeMap<String, u64>,
    /// The source is exhausted.
    pub end_of_stream: bool,
    /// Bytes of a damaged recording skipped to find the next plausible block
    /// (resynchronisation, `capture.resync`).
    #[serde(default)]
    pub bytes_skipped: u64,
    /// Records of this radar seen twice (same time, position and track number), dropped.
    #[serde(default)]
    pub duplicates: u64,
    /// A live UDP input's datagrams dropped by the kernel (its receive buffer full:
    /// `SO_RXQ_OVFL`) and by the queue behind the receive thread (full, or left queued when
    /// the feed was stopped): data lost, their plots unknown.
    #[serde(default)]
    pub datagrams_dropped_by_kernel: u64,
    #[serde(default)]
    pub datagrams_dropped_in_queue: u64,
}

impl SourceStats {
    fn reject(&mut self, reason: impl Into<String>, detail: &str, examples: usize) {
        let reason = reason.into();
        let list = self.examples.entry(reason.clone()).or_default();
        if list.len() < examples {
            list.push(detail.to_string());
        }
        *self.rejected.entry(reason).or_default() += 1;
    }

    /// Everything skipped, over all reasons.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.values().sum()
    }

    /// Plots this source held and did not give out: records of this radar that could not
    /// become a plot (except those that are no plot by nature: `cat048.no_detection`),
    /// blocks that did not decode (at least one record each), plots older than a
    /// watermark already given (`time_backwards`) and implausible times. Duplicates and
    /// other radars' records are not lost; bytes skipped by resynchronisation are counted
    /// apart ([`SourceStats::bytes_skipped`]), their records being unknown.
    pub fn plots_lost(&self) -> u64 {
        let lost_reason = |r: &str| {
            (r.starts_with("cat048.") && r != "cat048.no_detection") || r.starts_with("decode.")
        };
        self.rejected
            .iter()
            .filter(|(r, _)| lost_reason(r))
            .map(|(_, n)| n)
            .sum::<u64>()
            + self.time_backwards
    }
}

/// What [`RadarSource::poll`] gave.
#[derive(Debug, Clone, PartialEq)]
pub enum SourcePoll {
    /// The next batch.
    Batch(Batch),
    /// Nothing within the timeout (a live feed, or a recording with nothing of this radar
    /// in what was read so far): look at the termination flag and poll again.
    Idle,
    /// The recording is exhausted; the last batch (plots still held), if any. Every later
    /// poll gives `End(None)`.
    End(Option<Batch>),
}

/// A source and its input: what a publisher process polls.
#[derive(Debug)]
pub struct RadarSource {
    input: DatagramInput,
    source: AsterixSource,
    spec: SourceSpec,
}

impl RadarSource {
    /// Opens the input of `spec` for the radar of `cfg`.
    pub fn open(spec: &SourceSpec, cfg: SourceConfig) -> Result<Self, SourceError> {
        Ok(RadarSource {
            input: DatagramInput::open(spec)?,
            source: AsterixSource::new(cfg),
            spec: spec.clone(),
        })
    }

    pub fn spec(&self) -> &SourceSpec {
        &self.spec
    }

    pub fn stats(&self) -> &SourceStats {
        self.source.stats()
    }

    /// Whether the input is a recording (it ends) rather than a live feed.
    pub fn is_recorded(&self) -> bool {
        self.input.is_recorded()
    }

    /// The bound address of a UDP input (its port when the spec said 0).
    pub fn local_addr(&self) -> Option<std::net::SocketAddrV4> {
        match &self.input {
            DatagramInput::Udp(u) => u.local_addr(),
            _ => None,
        }
    }

    /// Ends the stream (a live feed that is stopped): the plots still held, as the last
    /// batch. Later polls give `End(None)`.
    pub fn finish(&mut self) -> Option<Batch> {
        if let DatagramInput::Udp(u) = &mut self.input {
            let drops = u.close();
            self.source.set_udp_drops(drops);
        }
        self.source.finish()
    }

    /// Reads until a batch is complete, the recording ends, or `timeout` has passed
    /// (recordings are read as fast as they come; the timeout only bounds how long a call
    /// can go without returning, at most about twice `timeout`, so a caller can stop on
    /// SIGTERM).
    pub fn poll(&mut self, timeout: Duration) -> Result<SourcePoll, SourceError> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.source.stats().end_of_stream {
                return Ok(SourcePoll::End(None));
            }
            // The whole timeout for each read (not what is left of it): the socket's timeout
            // then stays as it is, with no system call to change it per datagram; a call
            // returns within twice the timeout.
            let polled = self.input.poll(timeout)?;
            if let DatagramInput::Udp(u) = &self.input {
                self.source.set_udp_drops(u.drops());
            }
            match polled {
                InputPoll::Datagram {
                    payload,
                    capture_utc_ns,
                } => {
                    if let Some(b) = self.source.push_datagram(&payload, capture_utc_ns) {
                        return Ok(SourcePoll::Batch(b));
                    }
                }
                InputPoll::Skipped {
                    reason,
                    detail,
                    bytes,
                } => self.source.skip(reason, &detail, bytes),
                InputPoll::Timeout => return Ok(SourcePoll::Idle),
                InputPoll::End => return Ok(SourcePoll::End(self.source.finish())),
            }
            if Instant::now() >= deadline {
                return Ok(SourcePoll::Idle);
            }
        }
    }
}
