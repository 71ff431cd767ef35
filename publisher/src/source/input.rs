//! The three kinds of input, each yielding UDP payloads (or, for a raw file, blocks) with
//! their capture time when there is one.

use super::spec::SourceSpec;
use super::udp::UdpReceiver;
use super::SourceError;
use boresight_asterix::capture::{CaptureError, CaptureReader, RawAsterixReader, UdpDatagrams};
use std::fs::File;
use std::io::BufReader;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// What one look at an input gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum InputPoll {
    /// A datagram (or a raw file's block), with the capture time (UTC ns) when known.
    Datagram {
        payload: Vec<u8>,
        capture_utc_ns: Option<i64>,
    },
    /// Something unusable that was skipped: a short reason for counters and its detail.
    Skipped {
        reason: &'static str,
        detail: String,
        /// Octets of the recording skipped with it (resynchronisation), else 0.
        bytes: u64,
    },
    /// Nothing arrived within the timeout (live input only).
    Timeout,
    /// The recording is exhausted (also after a damaged file could not be read further).
    End,
}

/// A short, stable name for a capture error.
pub fn capture_error_kind(e: &CaptureError) -> &'static str {
    match e {
        CaptureError::Io(_) => "capture.io",
        CaptureError::UnknownFormat { .. } => "capture.unknown_format",
        CaptureError::Truncated { .. } => "capture.truncated",
        CaptureError::Corrupt { .. } => "capture.corrupt",
        CaptureError::UnsupportedLinkType(_) => "capture.unsupported_link_type",
        CaptureError::NotIp(_) => "capture.not_ip",
        CaptureError::NotUdp(_) => "capture.not_udp",
        CaptureError::Fragment { .. } => "capture.fragment",
        CaptureError::IncompleteDatagram { .. } => "capture.incomplete_datagram",
        CaptureError::MalformedPacket(_) => "capture.malformed_packet",
        CaptureError::UnknownInterface(_) => "capture.unknown_interface",
        CaptureError::Resynchronised { .. } => "capture.resync",
    }
}

fn skipped(e: &CaptureError) -> InputPoll {
    InputPoll::Skipped {
        reason: capture_error_kind(e),
        detail: e.to_string(),
        bytes: match e {
            CaptureError::Resynchronised { skipped, .. } => *skipped,
            _ => 0,
        },
    }
}

/// A recording must be a regular, non-empty file: a directory cannot be read, a FIFO or
/// device would block until a writer comes (and never ends: a recording must), and an
/// empty file holds nothing. Looked at before opening, so a FIFO never blocks the open.
pub fn check_recording(path: &std::path::Path) -> Result<(), String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    let kind = meta.file_type();
    if kind.is_dir() {
        return Err("is a directory, not a recording".into());
    }
    if !kind.is_file() {
        use std::os::unix::fs::FileTypeExt;
        let what = if kind.is_fifo() {
            "a FIFO (named pipe)"
        } else if kind.is_socket() {
            "a socket"
        } else if kind.is_char_device() || kind.is_block_device() {
            "a device"
        } else {
            "not a regular file"
        };
        return Err(format!(
            "is {what}: a recording must be a regular file (a live feed is udp://GROUP:PORT)"
        ));
    }
    if meta.len() == 0 {
        return Err("the file is empty".into());
    }
    Ok(())
}

/// An opened input.
#[derive(Debug)]
pub enum DatagramInput {
    File(RawAsterixReader<BufReader<File>>),
    Pcap(UdpDatagrams<CaptureReader<BufReader<File>>>),
    Udp(UdpReceiver),
}

/// Now, UTC ns since the Unix epoch (the capture time of a live datagram).
pub fn now_utc_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

impl DatagramInput {
    /// Opens the file, capture or socket.
    pub fn open(spec: &SourceSpec) -> Result<Self, SourceError> {
        let open = |p: &std::path::Path| {
            check_recording(p).map_err(|cause| SourceError::Open {
                spec: spec.to_string(),
                cause,
            })?;
            File::open(p)
                .map(BufReader::new)
                .map_err(|e| SourceError::Open {
                    spec: spec.to_string(),
                    cause: e.to_string(),
                })
        };
        Ok(match spec {
            SourceSpec::File(p) => DatagramInput::File(RawAsterixReader::new(open(p)?)),
            SourceSpec::Pcap(p) => {
                let reader = CaptureReader::new(open(p)?).map_err(|e| SourceError::Open {
                    spec: spec.to_string(),
                    cause: e.to_string(),
                })?;
                DatagramInput::Pcap(reader.udp())
            }
            SourceSpec::Udp(u) => DatagramInput::Udp(UdpReceiver::open(u)?),
        })
    }

    /// Whether this is a recording (it ends) rather than a live feed.
    pub fn is_recorded(&self) -> bool {
        !matches!(self, DatagramInput::Udp(_))
    }

    /// The next datagram. A recording answers at once; a live socket waits up to
    /// `timeout`. Only a failing socket is an error: damaged recordings are
    /// [`InputPoll::Skipped`] (and then [`InputPoll::End`] if nothing more can be read).
    pub fn poll(&mut self, timeout: Duration) -> Result<InputPoll, SourceError> {
        Ok(match self {
            DatagramInput::File(r) => match r.next() {
                None => InputPoll::End,
                Some(Ok(b)) => InputPoll::Datagram {
                    payload: b.data,
                    capture_utc_ns: None,
                },
                Some(Err(e)) => skipped(&e),
            },
            DatagramInput::Pcap(r) => match r.next() {
                None => InputPoll::End,
                Some(Ok(d)) => InputPoll::Datagram {
                    payload: d.payload,
                    capture_utc_ns: d.t_ns,
                },
                Some(Err(e)) => skipped(&e),
            },
            DatagramInput::Udp(u) => match u.recv(timeout)? {
                Some(payload) => InputPoll::Datagram {
                    payload,
                    capture_utc_ns: Some(now_utc_ns()),
                },
                None => InputPoll::Timeout,
            },
        })
    }
}
