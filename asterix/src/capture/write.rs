//! Writing captures: minimal pcap and pcapng writers and Ethernet/IP/UDP frame builders
//! (IPv4, IPv6, fragmented or not), for recording feeds and for tests that need captures
//! of every flavour.

use std::io::Write;
use std::net::{SocketAddrV4, SocketAddrV6};

fn ethernet_header(f: &mut Vec<u8>, dst_mac: [u8; 6], ethertype: u16) {
    f.extend_from_slice(&dst_mac);
    f.extend_from_slice(&[0x02, 0, 0, 0, 0, 0x01]);
    f.extend_from_slice(&ethertype.to_be_bytes());
}

fn mac_v4(dst: &SocketAddrV4) -> [u8; 6] {
    let d = dst.ip().octets();
    if dst.ip().is_multicast() {
        [0x01, 0x00, 0x5E, d[1] & 0x7F, d[2], d[3]]
    } else {
        [0x02, 0, 0, 0, 0, 0x02]
    }
}

fn mac_v6(dst: &SocketAddrV6) -> [u8; 6] {
    let d = dst.ip().octets();
    // IPv6 multicast maps to 33:33 + the low 32 bits.
    if dst.ip().is_multicast() {
        [0x33, 0x33, d[12], d[13], d[14], d[15]]
    } else {
        [0x02, 0, 0, 0, 0, 0x02]
    }
}

fn ones_complement_sum(data: &[u8], mut sum: u32) -> u32 {
    for c in data.chunks(2) {
        let hi = u32::from(c[0]) << 8;
        let lo = c.get(1).copied().map_or(0, u32::from);
        sum += hi | lo;
    }
    sum
}

fn fold(mut sum: u32) -> u16 {
    while sum >> 16 != 0 {
        sum = (sum & 0xFFFF) + (sum >> 16);
    }
    !(sum as u16)
}

fn ipv4_header(
    src: &SocketAddrV4,
    dst: &SocketAddrV4,
    body_len: usize,
    id: u16,
    frag: u16,
) -> [u8; 20] {
    let mut ip = [0u8; 20];
    ip[0] = 0x45;
    ip[2..4].copy_from_slice(&((20 + body_len) as u16).to_be_bytes());
    ip[4..6].copy_from_slice(&id.to_be_bytes());
    ip[6..8].copy_from_slice(&frag.to_be_bytes());
    ip[8] = 32; // TTL
    ip[9] = 17; // UDP
    ip[12..16].copy_from_slice(&src.ip().octets());
    ip[16..20].copy_from_slice(&dst.ip().octets());
    let checksum = fold(ones_complement_sum(&ip, 0));
    ip[10..12].copy_from_slice(&checksum.to_be_bytes());
    ip
}

/// UDP header and payload; `checksum_v6`: compute the checksum over the IPv6 pseudo header
/// (mandatory there), else leave it 0 (allowed for IPv4).
fn udp_segment(
    sport: u16,
    dport: u16,
    payload: &[u8],
    checksum_v6: Option<(&SocketAddrV6, &SocketAddrV6)>,
) -> Vec<u8> {
    let len = (8 + payload.len()) as u16;
    let mut u = Vec::with_capacity(8 + payload.len());
    u.extend_from_slice(&sport.to_be_bytes());
    u.extend_from_slice(&dport.to_be_bytes());
    u.extend_from_slice(&len.to_be_bytes());
    u.extend_from_slice(&[0, 0]);
    u.extend_from_slice(payload);
    if let Some((s, d)) = checksum_v6 {
        let mut sum = ones_complement_sum(&s.ip().octets(), 0);
        sum = ones_complement_sum(&d.ip().octets(), sum);
        sum += u32::from(len) + 17;
        let c = match fold(ones_complement_sum(&u, sum)) {
            0 => 0xFFFF,
            c => c,
        };
        u[6..8].copy_from_slice(&c.to_be_bytes());
    }
    u
}

fn ipv6_header(src: &SocketAddrV6, dst: &SocketAddrV6, payload_len: usize, next: u8) -> [u8; 40] {
    let mut ip = [0u8; 40];
    ip[0] = 0x60;
    ip[4..6].copy_from_slice(&(payload_len as u16).to_be_bytes());
    ip[6] = next;
    ip[7] = 32; // hop limit
    ip[8..24].copy_from_slice(&src.ip().octets());
    ip[24..40].copy_from_slice(&dst.ip().octets());
    ip
}

/// An Ethernet II frame carrying an IPv6/UDP datagram (UDP checksum computed).
pub fn udp_ipv6_ethernet_frame(src: SocketAddrV6, dst: SocketAddrV6, payload: &[u8]) -> Vec<u8> {
    let udp = udp_segment(src.port(), dst.port(), payload, Some((&src, &dst)));
    let mut f = Vec::with_capacity(54 + udp.len());
    ethernet_header(&mut f, mac_v6(&dst), 0x86DD);
    f.extend_from_slice(&ipv6_header(&src, &dst, udp.len(), 17));
    f.extend_from_slice(&udp);
    f
}

/// The Ethernet II frames of one IPv4/UDP datagram split into fragments of at most
/// `max_fragment_octets` of IP payload each (rounded down to a multiple of 8), with
/// identification `id`, in order (first fragment first).
pub fn ipv4_fragment_frames(
    src: SocketAddrV4,
    dst: SocketAddrV4,
    payload: &[u8],
    max_fragment_octets: usize,
    id: u16,
) -> Vec<Vec<u8>> {
    let udp = udp_segment(src.port(), dst.port(), payload, None);
    let step = (max_fragment_octets / 8).max(1) * 8;
    let n = udp.len().div_ceil(step);
    (0..n)
        .map(|i| {
            let part = &udp[i * step..((i + 1) * step).min(udp.len())];
            let more = u16::from(i + 1 < n) << 13;
            let frag = more | ((i * step / 8) as u16 & 0x1FFF);
            let mut f = Vec::with_capacity(34 + part.len());
            ethernet_header(&mut f, mac_v4(&dst), 0x0800);
            f.extend_from_slice(&ipv4_header(&src, &dst, part.len(), id, frag));
            f.extend_from_slice(part);
            f
        })
        .collect()
}

/// The same for IPv6: each frame carries a fragment header (next header UDP) with
/// identification `id`.
pub fn ipv6_fragment_frames(
    src: SocketAddrV6,
    dst: SocketAddrV6,
    payload: &[u8],
    max_fragment_octets: usize,
    id: u32,
) -> Vec<Vec<u8>> {
    let udp = udp_segment(src.port(), dst.port(), payload, Some((&src, &dst)));
    let step = (max_fragment_octets / 8).max(1) * 8;
    let n = udp.len().div_ceil(step);
    (0..n)
        .map(|i| {
            let part = &udp[i * step..((i + 1) * step).min(udp.len())];
            let field = ((i * step / 8) as u16) << 3 | u16::from(i + 1 < n);
            let mut f = Vec::with_capacity(62 + part.len());
            ethernet_header(&mut f, mac_v6(&dst), 0x86DD);
            f.extend_from_slice(&ipv6_header(&src, &dst, 8 + part.len(), 44));
            f.extend_from_slice(&[17, 0]);
            f.extend_from_slice(&field.to_be_bytes());
            f.extend_from_slice(&id.to_be_bytes());
            f.extend_from_slice(part);
            f
        })
        .collect()
}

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

/// Writes a pcapng file: one section, one interface of `link_type` with nanosecond
/// timestamps (`if_tsresol` 9), enhanced packet blocks.
#[derive(Debug)]
pub struct PcapngWriter<W: Write> {
    w: W,
}

impl<W: Write> PcapngWriter<W> {
    /// Writes the section header and the interface description.
    pub fn new(mut w: W, link_type: u16) -> std::io::Result<Self> {
        // Section header block: no options.
        let shb_len: u32 = 28;
        w.write_all(&0x0A0D_0D0Au32.to_le_bytes())?;
        w.write_all(&shb_len.to_le_bytes())?;
        w.write_all(&0x1A2B_3C4Du32.to_le_bytes())?;
        w.write_all(&1u16.to_le_bytes())?;
        w.write_all(&0u16.to_le_bytes())?;
        w.write_all(&(-1i64).to_le_bytes())?;
        w.write_all(&shb_len.to_le_bytes())?;
        // Interface description block with if_tsresol = 9 and opt_endofopt.
        let idb_len: u32 = 20 + 8 + 4;
        w.write_all(&1u32.to_le_bytes())?;
        w.write_all(&idb_len.to_le_bytes())?;
        w.write_all(&link_type.to_le_bytes())?;
        w.write_all(&0u16.to_le_bytes())?;
        w.write_all(&65535u32.to_le_bytes())?;
        w.write_all(&9u16.to_le_bytes())?;
        w.write_all(&1u16.to_le_bytes())?;
        w.write_all(&[9, 0, 0, 0])?;
        w.write_all(&[0, 0, 0, 0])?;
        w.write_all(&idb_len.to_le_bytes())?;
        Ok(Self { w })
    }

    /// Writes one frame captured at `t_ns` (ns since the Unix epoch, not before it).
    pub fn write_packet(&mut self, t_ns: i64, frame: &[u8]) -> std::io::Result<()> {
        let t = t_ns.max(0) as u64;
        let cap = u32::try_from(frame.len())
            .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidInput, "frame too long"))?;
        let padded = frame.len().div_ceil(4) * 4;
        let len = (32 + padded) as u32;
        for v in [6u32, len, 0, (t >> 32) as u32, t as u32, cap, cap] {
            self.w.write_all(&v.to_le_bytes())?;
        }
        self.w.write_all(frame)?;
        self.w.write_all(&[0u8; 3][..padded - frame.len()])?;
        self.w.write_all(&len.to_le_bytes())
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.w
    }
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
