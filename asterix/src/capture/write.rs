//! Writing captures: a minimal pcap writer and an Ethernet/IPv4/UDP frame builder, for
//! recording feeds and for tests that need captures of every flavour.

use std::io::Write;
use std::net::SocketAddrV4;

/// Builds an Ethernet II frame (optionally with one 802.1Q tag) carrying an IPv4/UDP
/// datagram. The IPv4 header checksum is computed; the UDP checksum is left zero
/// (allowed for IPv4).
pub fn udp_ethernet_frame(
    src: SocketAddrV4,
    dst: SocketAddrV4,
    payload: &[u8],
    vlan: Option<u16>,
) -> Vec<u8> {
    let mut f = Vec::with_capacity(payload.len() + 46);
    let d = dst.ip().octets();
    // Multicast groups map to 01:00:5e + low 23 bits; unicast gets a fixed local MAC.
    if dst.ip().is_multicast() {
        f.extend_from_slice(&[0x01, 0x00, 0x5E, d[1] & 0x7F, d[2], d[3]]);
    } else {
        f.extend_from_slice(&[0x02, 0, 0, 0, 0, 0x02]);
    }
    f.extend_from_slice(&[0x02, 0, 0, 0, 0, 0x01]);
    if let Some(v) = vlan {
        f.extend_from_slice(&[0x81, 0x00]);
        f.extend_from_slice(&(v & 0x0FFF).to_be_bytes());
    }
    f.extend_from_slice(&[0x08, 0x00]);
    let total = (20 + 8 + payload.len()) as u16;
    let mut ip = [0u8; 20];
    ip[0] = 0x45;
    ip[2..4].copy_from_slice(&total.to_be_bytes());
    ip[8] = 32; // TTL
    ip[9] = 17; // UDP
    ip[12..16].copy_from_slice(&src.ip().octets());
    ip[16..20].copy_from_slice(&d);
    let sum = ip
        .chunks(2)
        .map(|c| u32::from(u16::from_be_bytes([c[0], c[1]])))
        .sum::<u32>();
    let folded = (sum & 0xFFFF) + (sum >> 16);
    let checksum = !((folded & 0xFFFF) + (folded >> 16)) as u16;
    ip[10..12].copy_from_slice(&checksum.to_be_bytes());
    f.extend_from_slice(&ip);
    f.extend_from_slice(&src.port().to_be_bytes());
    f.extend_from_slice(&dst.port().to_be_bytes());
    f.extend_from_slice(&((8 + payload.len()) as u16).to_be_bytes());
    f.extend_from_slice(&[0, 0]);
    f.extend_from_slice(payload);
    f
}

/// Writes a classic pcap file (little-endian, microsecond or nanosecond timestamps).
#[derive(Debug)]
pub struct PcapWriter<W: Write> {
    w: W,
    nanos: bool,
}

impl<W: Write> PcapWriter<W> {
    /// Writes the file header for `link_type` (see [`link_type`](super::link_type)).
    pub fn new(mut w: W, link_type: u32, nanos: bool) -> std::io::Result<Self> {
        let magic: u32 = if nanos { 0xA1B2_3C4D } else { 0xA1B2_C3D4 };
        w.write_all(&magic.to_le_bytes())?;
        w.write_all(&2u16.to_le_bytes())?;
        w.write_all(&4u16.to_le_bytes())?;
        w.write_all(&0i32.to_le_bytes())?;
        w.write_all(&0u32.to_le_bytes())?;
        w.write_all(&65535u32.to_le_bytes())?;
        w.write_all(&link_type.to_le_bytes())?;
        Ok(PcapWriter { w, nanos })
    }

    /// Writes one frame captured at `t_ns` (ns since the Unix epoch, not before it).
    pub fn write_packet(&mut self, t_ns: i64, frame: &[u8]) -> std::io::Result<()> {
        let t = t_ns.max(0);
        let sec = (t / 1_000_000_000) as u32;
        let sub = t % 1_000_000_000;
        let frac = if self.nanos { sub } else { sub / 1000 } as u32;
        let len = u32::try_from(frame.len())
            .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidInput, "frame too long"))?;
        for v in [sec, frac, len, len] {
            self.w.write_all(&v.to_le_bytes())?;
        }
        self.w.write_all(frame)
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.w
    }
}
