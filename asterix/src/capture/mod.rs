//! Recorded ASTERIX: raw files of concatenated blocks, and pcap / pcapng captures of UDP
//! feeds (Ethernet with 802.1Q/802.1ad tags, Linux cooked SLL/SLL2, raw IPv4/IPv6, BSD
//! loopback; IPv4 and IPv6, fragmented or not), turned into UDP payloads with their
//! capture time and addresses.
//!
//! Readers stream from any [`std::io::Read`]; nothing is loaded whole. A packet that is
//! not an IP/UDP datagram (ARP, TCP, a frame cut by the snap length) is reported as a
//! non-fatal [`CaptureError`] and reading goes on; fragments are reassembled
//! ([`Reassembler`]: bounded, a datagram that never completes is a counted
//! [`CaptureError::IncompleteDatagram`]); a damaged file ends the iteration with a fatal
//! error ([`CaptureError::is_fatal`]).
//!
//! Why our own readers rather than the `pcap-file` crate: these stream, know the link
//! types radar captures use, report every unusable packet as a counted non-fatal error and
//! are fuzzed (tests/fuzz*.rs); `pcap-file` reads the same two file formats and nothing
//! of the IP layer, where IPv6 and fragments live.

mod defrag;
mod net;
mod pcap;
mod pcapng;
mod raw;
mod write;

pub use defrag::{
    IncompleteReason, Reassembled, Reassembler, FRAGMENT_TIMEOUT_NS, FRAGMENT_TIMEOUT_PACKETS,
    MAX_FRAGMENTS_PER_DATAGRAM, MAX_PENDING_DATAGRAMS, MAX_REASSEMBLED_OCTETS,
};
pub use net::{
    ip_from_frame, link_type, udp_from_frame, FragmentKey, FragmentView, IpView, UdpView,
};
pub use pcap::PcapReader;
pub use pcapng::PcapngReader;
pub use raw::{RawAsterixReader, RawFileBlock};
pub use write::{
    ipv4_fragment_frames, ipv6_fragment_frames, udp_ethernet_frame, udp_ipv6_ethernet_frame,
    PcapWriter, PcapngWriter,
};

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufReader, Read};
use std::net::SocketAddr;
use std::path::Path;

/// Largest packet or block accepted from a file; larger sizes are taken as corruption.
pub const MAX_PACKET_BYTES: usize = 256 * 1024;

/// One captured link-layer frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Capture time, ns since the Unix epoch (UTC); `None` for pcapng simple packets.
    pub t_ns: Option<i64>,
    /// Link-layer type of the frame (LINKTYPE_* number).
    pub link_type: u32,
    /// The captured bytes (maybe cut by the snap length).
    pub data: Vec<u8>,
    /// Length of the frame on the wire.
    pub orig_len: u32,
}

/// A UDP datagram from a capture.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UdpDatagram {
    /// Capture time, ns since the Unix epoch (UTC); `None` when the capture has none.
    pub t_ns: Option<i64>,
    /// Source address and port (IPv4 or IPv6).
    pub src: SocketAddr,
    /// Destination address and port (a multicast group for most radar feeds).
    pub dst: SocketAddr,
    /// UDP payload (link-layer padding removed).
    pub payload: Vec<u8>,
}

/// Why a capture, or a packet in it, could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// Reading the underlying file failed.
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
    /// The file starts with neither a pcap nor a pcapng magic number.
    #[error("not a pcap or pcapng file (starts with {magic:08x})")]
    UnknownFormat { magic: u32 },
    /// The file ends inside a header, packet or block.
    #[error("file truncated at offset {offset} inside {what}")]
    Truncated { offset: u64, what: &'static str },
    /// A structurally impossible header or block.
    #[error("corrupt {what} at offset {offset}: {reason}")]
    Corrupt {
        offset: u64,
        what: &'static str,
        reason: String,
    },
    /// A packet of a link type this reader cannot unwrap (non-fatal).
    #[error("link type {0} is not supported")]
    UnsupportedLinkType(u32),
    /// A frame that carries neither IPv4 nor IPv6 (non-fatal).
    #[error("not IP (ethertype/protocol/version {0:#06x})")]
    NotIp(u32),
    /// An IP packet that is not UDP (non-fatal).
    #[error("IP protocol {0} is not UDP")]
    NotUdp(u8),
    /// An IP fragment given to [`udp_from_frame`], which sees one frame only (non-fatal;
    /// [`UdpDatagrams`] reassembles).
    #[error("IP fragment (offset {offset_octets}, more fragments {more})")]
    Fragment { offset_octets: u32, more: bool },
    /// An IP datagram whose fragments never all arrived, or contradict each other: its
    /// fragments are dropped (non-fatal).
    #[error("IP datagram dropped ({why}): {fragments} fragments, {octets} octets received")]
    IncompleteDatagram {
        fragments: u32,
        octets: u64,
        why: &'static str,
    },
    /// A frame cut or malformed inside a header (non-fatal).
    #[error("malformed packet: {0}")]
    MalformedPacket(&'static str),
    /// Octets of a raw recording that hold no plausible block, skipped to the next one
    /// (non-fatal; `to_end`: there was none up to the end of the file).
    #[error("{skipped} octets from offset {offset} skipped: no plausible ASTERIX block{}", if *to_end { " up to the end of the file" } else { "" })]
    Resynchronised {
        offset: u64,
        skipped: u64,
        to_end: bool,
    },
    /// A pcapng packet that refers to an interface not described before it (non-fatal).
    #[error("pcapng packet for undeclared interface {0}")]
    UnknownInterface(u32),
}

impl CaptureError {
    /// Whether the error ends the file (as opposed to one skipped packet).
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            CaptureError::Io(_)
                | CaptureError::UnknownFormat { .. }
                | CaptureError::Truncated { .. }
                | CaptureError::Corrupt { .. }
        )
    }
}

/// Something that yields captured frames.
pub trait PacketSource {
    /// The next frame, a non-fatal error for one unusable frame, or `None` at the end
    /// (also after a fatal error).
    fn next_packet(&mut self) -> Option<Result<Packet, CaptureError>>;
}

/// A pcap or pcapng reader, chosen by the file's magic number.
#[derive(Debug)]
pub enum CaptureReader<R: Read> {
    Pcap(PcapReader<R>),
    Pcapng(PcapngReader<R>),
}

impl<R: Read> CaptureReader<R> {
    /// Reads the first four octets and opens the matching reader.
    pub fn new(mut r: R) -> Result<Self, CaptureError> {
        let mut magic = [0u8; 4];
        read_full(&mut r, &mut magic, 0, "file magic")?;
        if magic == [0x0A, 0x0D, 0x0D, 0x0A] {
            return Ok(CaptureReader::Pcapng(PcapngReader::after_magic(r)?));
        }
        Ok(CaptureReader::Pcap(PcapReader::after_magic(r, magic)?))
    }

    /// Adapts the reader to yield UDP datagrams.
    pub fn udp(self) -> UdpDatagrams<Self> {
        UdpDatagrams::new(self)
    }
}

impl<R: Read> PacketSource for CaptureReader<R> {
    fn next_packet(&mut self) -> Option<Result<Packet, CaptureError>> {
        match self {
            CaptureReader::Pcap(p) => p.next_packet(),
            CaptureReader::Pcapng(p) => p.next_packet(),
        }
    }
}

impl<R: Read> Iterator for CaptureReader<R> {
    type Item = Result<Packet, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_packet()
    }
}

/// Opens a pcap or pcapng file for reading its frames.
pub fn open_capture(
    path: impl AsRef<Path>,
) -> Result<CaptureReader<BufReader<File>>, CaptureError> {
    CaptureReader::new(BufReader::new(File::open(path)?))
}

/// Opens a pcap or pcapng file and yields its IPv4/UDP datagrams.
pub fn read_udp_datagrams(
    path: impl AsRef<Path>,
) -> Result<UdpDatagrams<CaptureReader<BufReader<File>>>, CaptureError> {
    Ok(open_capture(path)?.udp())
}

/// Turns frames into UDP datagrams (IPv4 or IPv6, fragments reassembled); frames that are
/// not IP/UDP and datagrams that never completed come out as non-fatal errors.
#[derive(Debug)]
pub struct UdpDatagrams<S> {
    source: S,
    reassembler: Reassembler,
    /// Errors (given-up datagrams) to hand out before the next packet.
    queued: VecDeque<CaptureError>,
    ended: bool,
}

impl<S: PacketSource> UdpDatagrams<S> {
    /// Wraps any frame source.
    pub fn new(source: S) -> Self {
        UdpDatagrams {
            source,
            reassembler: Reassembler::new(),
            queued: VecDeque::new(),
            ended: false,
        }
    }
}

impl<S: PacketSource> Iterator for UdpDatagrams<S> {
    type Item = Result<UdpDatagram, CaptureError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(e) = self.queued.pop_front() {
                return Some(Err(e));
            }
            if self.ended {
                return None;
            }
            let packet = match self.source.next_packet() {
                Some(Ok(p)) => p,
                Some(Err(e)) => return Some(Err(e)),
                None => {
                    self.ended = true;
                    self.queued.extend(self.reassembler.finish());
                    continue;
                }
            };
            self.queued.extend(self.reassembler.tick(packet.t_ns));
            let datagram = |u: UdpView<'_>| UdpDatagram {
                t_ns: packet.t_ns,
                src: u.src,
                dst: u.dst,
                payload: u.payload.to_vec(),
            };
            let fragment = match ip_from_frame(packet.link_type, &packet.data) {
                Ok(IpView::Udp(u)) => return Some(Ok(datagram(u))),
                Ok(IpView::Fragment(f)) => f,
                Err(e) => return Some(Err(e)),
            };
            let (whole, given_up) = self.reassembler.push(packet.t_ns, &fragment);
            self.queued.extend(given_up);
            let Some(whole) = whole else { continue };
            let k = whole.key;
            // The datagram is delivered at its last fragment's capture time, as a host's
            // stack would.
            let view = if k.src.is_ipv6() {
                net::ipv6_payload(k.src, k.dst, k.protocol, &whole.payload)
            } else if k.protocol == 17 {
                net::udp(k.src, k.dst, &whole.payload).map(IpView::Udp)
            } else {
                Err(CaptureError::NotUdp(k.protocol))
            };
            match view {
                Ok(IpView::Udp(u)) => return Some(Ok(datagram(u))),
                Ok(IpView::Fragment(_)) => {
                    return Some(Err(CaptureError::MalformedPacket(
                        "fragment inside a reassembled datagram",
                    )))
                }
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

/// Fills `buf` completely. `Ok(false)` at a clean end of file (nothing read); a partial
/// read is [`CaptureError::Truncated`].
pub(crate) fn read_or_eof<R: Read>(
    r: &mut R,
    buf: &mut [u8],
    offset: u64,
    what: &'static str,
) -> Result<bool, CaptureError> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(CaptureError::Io(e)),
        }
    }
    if got == 0 && !buf.is_empty() {
        return Ok(false);
    }
    if got < buf.len() {
        return Err(CaptureError::Truncated {
            offset: offset + got as u64,
            what,
        });
    }
    Ok(true)
}

/// Fills `buf` completely; the end of file is [`CaptureError::Truncated`].
pub(crate) fn read_full<R: Read>(
    r: &mut R,
    buf: &mut [u8],
    offset: u64,
    what: &'static str,
) -> Result<(), CaptureError> {
    if read_or_eof(r, buf, offset, what)? {
        Ok(())
    } else {
        Err(CaptureError::Truncated { offset, what })
    }
}
