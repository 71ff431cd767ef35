//! pcapng: section header (SHB, which sets the byte order), interface descriptions (IDB,
//! with if_tsresol and if_tsoffset), enhanced / simple / obsolete packet blocks (EPB, SPB,
//! OPB). Other block types are skipped by their length.

use super::{read_full, read_or_eof, CaptureError, Packet, PacketSource, MAX_PACKET_BYTES};
use std::io::Read;

const SHB: u32 = 0x0A0D_0D0A;
const IDB: u32 = 1;
const OPB: u32 = 2;
const SPB: u32 = 3;
const EPB: u32 = 6;
const BYTE_ORDER_MAGIC: u32 = 0x1A2B_3C4D;
/// Largest block accepted (name resolution or custom blocks can exceed a packet).
const MAX_BLOCK_BYTES: usize = 16 * 1024 * 1024;

#[derive(Debug, Clone, Copy)]
struct Interface {
    link_type: u32,
    snaplen: u32,
    /// if_tsresol: bit 7 clear, 10^-n s; set, 2^-n s. Default 6 (microseconds).
    tsresol: u8,
    /// if_tsoffset, seconds added to every timestamp.
    tsoffset_s: i64,
}

/// Reads a pcapng file, section by section.
#[derive(Debug)]
pub struct PcapngReader<R> {
    r: R,
    big_endian: bool,
    interfaces: Vec<Interface>,
    offset: u64,
    done: bool,
}

impl<R: Read> PcapngReader<R> {
    /// Reads the first section header block.
    pub fn new(mut r: R) -> Result<Self, CaptureError> {
        let mut magic = [0u8; 4];
        read_full(&mut r, &mut magic, 0, "pcapng section header")?;
        if u32::from_le_bytes(magic) != SHB {
            return Err(CaptureError::UnknownFormat {
                magic: u32::from_be_bytes(magic),
            });
        }
        Self::after_magic(r)
    }

    pub(crate) fn after_magic(r: R) -> Result<Self, CaptureError> {
        let mut me = PcapngReader {
            r,
            big_endian: false,
            interfaces: Vec::new(),
            offset: 0,
            done: false,
        };
        me.section_header(0)?;
        Ok(me)
    }

    fn u32(&self, b: &[u8], i: usize) -> u32 {
        let a = [b[i], b[i + 1], b[i + 2], b[i + 3]];
        if self.big_endian {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        }
    }

    fn u16(&self, b: &[u8], i: usize) -> u16 {
        let a = [b[i], b[i + 1]];
        if self.big_endian {
            u16::from_be_bytes(a)
        } else {
            u16::from_le_bytes(a)
        }
    }

    fn corrupt(&self, at: u64, what: &'static str, reason: impl Into<String>) -> CaptureError {
        CaptureError::Corrupt {
            offset: at,
            what,
            reason: reason.into(),
        }
    }

    /// Reads an SHB whose 4-octet type at `at` was consumed.
    fn section_header(&mut self, at: u64) -> Result<(), CaptureError> {
        let mut len = [0u8; 4];
        read_full(&mut self.r, &mut len, at + 4, "pcapng section header")?;
        self.section_header_with_len(at, len)
    }

    fn interface(&self, id: u32) -> Result<Interface, CaptureError> {
        self.interfaces
            .get(id as usize)
            .copied()
            .ok_or(CaptureError::UnknownInterface(id))
    }

    fn timestamp_ns(iface: &Interface, high: u32, low: u32) -> Option<i64> {
        let units = u128::from(high) << 32 | u128::from(low);
        let res = iface.tsresol;
        let ns: u128 = if res & 0x80 == 0 {
            let n = u32::from(res);
            if n <= 9 {
                units.checked_mul(10u128.pow(9 - n))?
            } else {
                units / 10u128.checked_pow(n - 9)?
            }
        } else {
            let n = u32::from(res & 0x7F);
            if n > 100 {
                return None;
            }
            units.checked_mul(1_000_000_000)? >> n
        };
        i64::try_from(ns)
            .ok()?
            .checked_add(iface.tsoffset_s.checked_mul(1_000_000_000)?)
    }

    fn parse_idb(&self, body: &[u8], at: u64) -> Result<Interface, CaptureError> {
        if body.len() < 8 {
            return Err(self.corrupt(at, "pcapng interface block", "too short"));
        }
        let mut iface = Interface {
            link_type: u32::from(self.u16(body, 0)),
            snaplen: self.u32(body, 4),
            tsresol: 6,
            tsoffset_s: 0,
        };
        let mut i = 8;
        while i + 4 <= body.len() {
            let code = self.u16(body, i);
            let len = usize::from(self.u16(body, i + 2));
            let start = i + 4;
            if code == 0 || start + len > body.len() {
                break;
            }
            let v = &body[start..start + len];
            match (code, len) {
                (9, 1) => iface.tsresol = v[0],
                (14, 8) => {
                    let a: [u8; 8] = [v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]];
                    iface.tsoffset_s = if self.big_endian {
                        i64::from_be_bytes(a)
                    } else {
                        i64::from_le_bytes(a)
                    };
                }
                _ => {}
            }
            i = start + len.div_ceil(4) * 4;
        }
        Ok(iface)
    }

    /// Reads blocks until a packet, a non-fatal packet error, or the end.
    fn read_packet(&mut self) -> Result<Option<Packet>, CaptureError> {
        loop {
            let at = self.offset;
            let mut h = [0u8; 8];
            if !read_or_eof(&mut self.r, &mut h, at, "pcapng block header")? {
                return Ok(None);
            }
            let typ = self.u32(&h, 0);
            if typ == SHB {
                // The length of an SHB is in the byte order its own magic announces.
                let mut rest_h = [0u8; 4];
                rest_h.copy_from_slice(&h[4..8]);
                self.section_header_with_len(at, rest_h)?;
                continue;
            }
            let len = self.u32(&h, 4) as usize;
            if len < 12 || !len.is_multiple_of(4) || len > MAX_BLOCK_BYTES {
                return Err(self.corrupt(at, "pcapng block", format!("block length {len}")));
            }
            let mut rest = vec![0u8; len - 8];
            read_full(&mut self.r, &mut rest, at + 8, "pcapng block")?;
            self.offset = at + len as u64;
            if self.u32(&rest, rest.len() - 4) as usize != len {
                return Err(self.corrupt(at, "pcapng block", "trailing length differs"));
            }
            let body = &rest[..rest.len() - 4];
            match typ {
                IDB => {
                    let iface = self.parse_idb(body, at)?;
                    self.interfaces.push(iface);
                }
                EPB | OPB => {
                    if body.len() < 20 {
                        return Err(self.corrupt(at, "pcapng packet block", "too short"));
                    }
                    let (id, high, low, cap, orig) = if typ == EPB {
                        (
                            self.u32(body, 0),
                            self.u32(body, 4),
                            self.u32(body, 8),
                            self.u32(body, 12) as usize,
                            self.u32(body, 16),
                        )
                    } else {
                        (
                            u32::from(self.u16(body, 0)),
                            self.u32(body, 4),
                            self.u32(body, 8),
                            self.u32(body, 12) as usize,
                            self.u32(body, 16),
                        )
                    };
                    if cap > MAX_PACKET_BYTES || 20 + cap > body.len() {
                        return Err(self.corrupt(
                            at,
                            "pcapng packet block",
                            format!("captured length {cap} beyond the block"),
                        ));
                    }
                    let iface = self.interface(id)?;
                    return Ok(Some(Packet {
                        t_ns: Self::timestamp_ns(&iface, high, low),
                        link_type: iface.link_type,
                        data: body[20..20 + cap].to_vec(),
                        orig_len: orig,
                    }));
                }
                SPB => {
                    if body.len() < 4 {
                        return Err(self.corrupt(at, "pcapng simple packet block", "too short"));
                    }
                    let iface = self.interface(0)?;
                    let orig = self.u32(body, 0);
                    let mut cap = (orig as usize).min(body.len() - 4);
                    if iface.snaplen > 0 {
                        cap = cap.min(iface.snaplen as usize);
                    }
                    return Ok(Some(Packet {
                        t_ns: None,
                        link_type: iface.link_type,
                        data: body[4..4 + cap].to_vec(),
                        orig_len: orig,
                    }));
                }
                _ => {}
            }
        }
    }

    /// Reads the rest of an SHB (its length octets already read): sets the byte order
    /// and forgets the previous section's interfaces.
    fn section_header_with_len(&mut self, at: u64, len_bytes: [u8; 4]) -> Result<(), CaptureError> {
        let mut bom = [0u8; 4];
        read_full(&mut self.r, &mut bom, at + 8, "pcapng section header")?;
        self.big_endian = if u32::from_le_bytes(bom) == BYTE_ORDER_MAGIC {
            false
        } else if u32::from_be_bytes(bom) == BYTE_ORDER_MAGIC {
            true
        } else {
            return Err(self.corrupt(at, "pcapng section header", "bad byte-order magic"));
        };
        let len = self.u32(&len_bytes, 0) as usize;
        if len < 28 || !len.is_multiple_of(4) || len > MAX_BLOCK_BYTES {
            return Err(self.corrupt(at, "pcapng section header", format!("block length {len}")));
        }
        let mut rest = vec![0u8; len - 12];
        read_full(&mut self.r, &mut rest, at + 12, "pcapng section header")?;
        if self.u32(&rest, rest.len() - 4) as usize != len {
            return Err(self.corrupt(at, "pcapng section header", "trailing length differs"));
        }
        self.interfaces.clear();
        self.offset = at + len as u64;
        Ok(())
    }
}

impl<R: Read> PacketSource for PcapngReader<R> {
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
                if e.is_fatal() {
                    self.done = true;
                }
                Some(Err(e))
            }
        }
    }
}

impl<R: Read> Iterator for PcapngReader<R> {
    type Item = Result<Packet, CaptureError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_packet()
    }
}
