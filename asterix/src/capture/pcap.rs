//! Classic pcap: a 24-octet file header (magic a1b2c3d4 for microsecond, a1b23c4d for
//! nanosecond timestamps, in the writer's byte order) and 16-octet record headers.

use super::{read_full, read_or_eof, CaptureError, Packet, PacketSource, MAX_PACKET_BYTES};
use std::io::Read;

/// Reads a pcap file of either byte order and timestamp resolution.
#[derive(Debug)]
pub struct PcapReader<R> {
    r: R,
    big_endian: bool,
    nanos: bool,
    link_type: u32,
    offset: u64,
    done: bool,
}

impl<R: Read> PcapReader<R> {
    /// Reads the file header.
    pub fn new(mut r: R) -> Result<Self, CaptureError> {
        let mut magic = [0u8; 4];
        read_full(&mut r, &mut magic, 0, "pcap file header")?;
        Self::after_magic(r, magic)
    }

    pub(crate) fn after_magic(mut r: R, magic: [u8; 4]) -> Result<Self, CaptureError> {
        let (big_endian, nanos) = match magic {
            [0xD4, 0xC3, 0xB2, 0xA1] => (false, false),
            [0xA1, 0xB2, 0xC3, 0xD4] => (true, false),
            [0x4D, 0x3C, 0xB2, 0xA1] => (false, true),
            [0xA1, 0xB2, 0x3C, 0x4D] => (true, true),
            _ => {
                return Err(CaptureError::UnknownFormat {
                    magic: u32::from_be_bytes(magic),
                })
            }
        };
        let mut rest = [0u8; 20];
        read_full(&mut r, &mut rest, 4, "pcap file header")?;
        let u32at = |i: usize| {
            let b = [rest[i], rest[i + 1], rest[i + 2], rest[i + 3]];
            if big_endian {
                u32::from_be_bytes(b)
            } else {
                u32::from_le_bytes(b)
            }
        };
        // Upper bits of the link type field carry FCS information (pcap-linktype(7)).
        let link_type = u32at(16) & 0x03FF_FFFF;
        Ok(PcapReader {
            r,
            big_endian,
            nanos,
            link_type,
            offset: 24,
            done: false,
        })
    }

    /// The file's link-layer type.
    pub fn link_type(&self) -> u32 {
        self.link_type
    }

    /// Whether timestamps are in nanoseconds (else microseconds).
    pub fn is_nanosecond(&self) -> bool {
        self.nanos
    }

    fn read_packet(&mut self) -> Result<Option<Packet>, CaptureError> {
        let mut h = [0u8; 16];
        if !read_or_eof(&mut self.r, &mut h, self.offset, "pcap record header")? {
            return Ok(None);
        }
        let at = self.offset;
        let u32at = |i: usize| {
            let b = [h[i], h[i + 1], h[i + 2], h[i + 3]];
            if self.big_endian {
                u32::from_be_bytes(b)
            } else {
                u32::from_le_bytes(b)
            }
        };
        let (sec, frac, incl, orig) = (u32at(0), u32at(4), u32at(8), u32at(12));
        if incl as usize > MAX_PACKET_BYTES {
            return Err(CaptureError::Corrupt {
                offset: at,
                what: "pcap record header",
                reason: format!("captured length {incl} is implausible"),
            });
        }
        let frac_ns = if self.nanos {
            i64::from(frac)
        } else {
            i64::from(frac) * 1000
        };
        let mut data = vec![0u8; incl as usize];
        read_full(&mut self.r, &mut data, at + 16, "pcap packet data")?;
        self.offset = at + 16 + u64::from(incl);
        Ok(Some(Packet {
            t_ns: Some(i64::from(sec) * 1_000_000_000 + frac_ns),
            link_type: self.link_type,
            data,
            orig_len: orig,
        }))
    }
}

impl<R: Read> PacketSource for PcapReader<R> {
    fn next_packet(&mut self) -> Option<Result<Packet, CaptureError>> {
        if self.done {
            return None;
        }
        match self.read_packet() {
            Ok(Some(p)) => Some(Ok(p)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

impl<R: Read> Iterator for PcapReader<R> {
    type Item = Result<Packet, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_packet()
    }
}
