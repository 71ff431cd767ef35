//! Link layer → IP (v4 or v6) → UDP: what radar feeds use, behind Ethernet (802.1Q /
//! 802.1ad tags skipped), Linux cooked capture (SLL, SLL2), raw IP or BSD loopback. IPv6
//! extension headers (hop-by-hop, routing, destination options, authentication) are
//! skipped; fragments (IPv4, and the IPv6 fragment header) come out as [`IpView::Fragment`]
//! for [`super::Reassembler`]. Header checksums are not checked: captures taken on the
//! sending host carry zero checksums when the NIC computes them.

use super::CaptureError;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};

/// LINKTYPE_* numbers understood by [`udp_from_frame`].
pub mod link_type {
    /// BSD loopback: 4-octet address family in the capturing host's byte order.
    pub const NULL: u32 = 0;
    /// Ethernet II / 802.3.
    pub const ETHERNET: u32 = 1;
    /// Raw IP (the first nibble gives the version).
    pub const RAW: u32 = 101;
    /// Linux cooked capture v1.
    pub const LINUX_SLL: u32 = 113;
    /// Raw IPv4.
    pub const IPV4: u32 = 228;
    /// Raw IPv6.
    pub const IPV6: u32 = 229;
    /// Linux cooked capture v2.
    pub const LINUX_SLL2: u32 = 276;
}

const ETHERTYPE_IPV4: u16 = 0x0800;
const ETHERTYPE_IPV6: u16 = 0x86DD;
const VLAN_TAGS: [u16; 3] = [0x8100, 0x88A8, 0x9100];
/// BSD loopback address families of IPv6 (Linux/NetBSD 10 is not used there; FreeBSD 28,
/// OpenBSD 24, macOS 30).
const AF_INET6: [u32; 3] = [24, 28, 30];

/// A UDP datagram inside a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpView<'a> {
    pub src: SocketAddr,
    pub dst: SocketAddr,
    /// The payload, cut to the UDP length (link-layer padding removed).
    pub payload: &'a [u8],
}

/// What identifies the fragments of one IP datagram (RFC 791 / RFC 8200).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FragmentKey {
    pub src: IpAddr,
    pub dst: IpAddr,
    /// IPv4 identification (16 bits) or IPv6 fragment identification (32 bits).
    pub id: u32,
    /// IPv4 protocol; IPv6: the fragment header's next header.
    pub protocol: u8,
}

/// One fragment of an IP datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FragmentView<'a> {
    pub key: FragmentKey,
    /// Where `data` goes in the reassembled payload, octets (a multiple of 8).
    pub offset: usize,
    /// More fragments follow this one.
    pub more: bool,
    /// The fragment's part of the payload (for IPv6: of the fragmentable part).
    pub data: &'a [u8],
}

/// The IP layer of a frame: a whole UDP datagram, or a fragment of one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IpView<'a> {
    Udp(UdpView<'a>),
    Fragment(FragmentView<'a>),
}

fn be16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_be_bytes([*b.get(at)?, *b.get(at + 1)?]))
}

/// Finds the UDP datagram in a captured frame of the given link type. A fragment is
/// [`CaptureError::Fragment`]: reassembly needs the other fragments (see
/// [`super::UdpDatagrams`], which does it).
pub fn udp_from_frame(link: u32, frame: &[u8]) -> Result<UdpView<'_>, CaptureError> {
    match ip_from_frame(link, frame)? {
        IpView::Udp(u) => Ok(u),
        IpView::Fragment(f) => Err(CaptureError::Fragment {
            offset_octets: f.offset as u32,
            more: f.more,
        }),
    }
}

/// The IP layer of a captured frame of the given link type.
pub fn ip_from_frame(link: u32, frame: &[u8]) -> Result<IpView<'_>, CaptureError> {
    let short = || CaptureError::MalformedPacket("frame shorter than its link-layer header");
    let by_ethertype = |t: u16| -> Result<(), CaptureError> {
        if t != ETHERTYPE_IPV4 && t != ETHERTYPE_IPV6 {
            return Err(CaptureError::NotIp(u32::from(t)));
        }
        Ok(())
    };
    let ip = match link {
        link_type::ETHERNET => {
            let mut at = 12;
            let mut ethertype = be16(frame, at).ok_or_else(short)?;
            while VLAN_TAGS.contains(&ethertype) {
                at += 4;
                ethertype = be16(frame, at).ok_or(CaptureError::MalformedPacket(
                    "frame shorter than its VLAN tags",
                ))?;
            }
            by_ethertype(ethertype)?;
            &frame[at + 2..]
        }
        link_type::LINUX_SLL => {
            let proto = be16(frame, 14).ok_or_else(short)?;
            by_ethertype(proto)?;
            &frame[16..]
        }
        link_type::LINUX_SLL2 => {
            let proto = be16(frame, 0).ok_or_else(short)?;
            if frame.len() < 20 {
                return Err(short());
            }
            by_ethertype(proto)?;
            &frame[20..]
        }
        link_type::NULL => {
            let fam = frame.get(..4).ok_or_else(short)?;
            let le = u32::from_le_bytes([fam[0], fam[1], fam[2], fam[3]]);
            let be = u32::from_be_bytes([fam[0], fam[1], fam[2], fam[3]]);
            let ip = le == 2 || be == 2 || AF_INET6.contains(&le) || AF_INET6.contains(&be);
            if !ip {
                return Err(CaptureError::NotIp(le));
            }
            &frame[4..]
        }
        link_type::RAW | link_type::IPV4 | link_type::IPV6 => frame,
        other => return Err(CaptureError::UnsupportedLinkType(other)),
    };
    let first = *ip
        .first()
        .ok_or(CaptureError::MalformedPacket("empty IP packet"))?;
    match first >> 4 {
        4 => ipv4(ip),
        6 => ipv6(ip),
        v => Err(CaptureError::NotIp(u32::from(v))),
    }
}

fn ipv4(ip: &[u8]) -> Result<IpView<'_>, CaptureError> {
    let ihl = usize::from(ip[0] & 0x0F) * 4;
    if ihl < 20 {
        return Err(CaptureError::MalformedPacket("IPv4 header length below 20"));
    }
    if ip.len() < ihl {
        return Err(CaptureError::MalformedPacket("IPv4 header cut off"));
    }
    let total = usize::from(u16::from_be_bytes([ip[2], ip[3]]));
    if total < ihl {
        return Err(CaptureError::MalformedPacket(
            "IPv4 total length below its header",
        ));
    }
    if total > ip.len() {
        return Err(CaptureError::MalformedPacket(
            "IPv4 packet cut off (snap length?)",
        ));
    }
    let src = IpAddr::V4(Ipv4Addr::new(ip[12], ip[13], ip[14], ip[15]));
    let dst = IpAddr::V4(Ipv4Addr::new(ip[16], ip[17], ip[18], ip[19]));
    let frag = u16::from_be_bytes([ip[6], ip[7]]);
    let more = frag & 0x2000 != 0;
    let offset = usize::from(frag & 0x1FFF) * 8;
    let body = &ip[ihl..total];
    if more || offset != 0 {
        return Ok(IpView::Fragment(FragmentView {
            key: FragmentKey {
                src,
                dst,
                id: u32::from(u16::from_be_bytes([ip[4], ip[5]])),
                protocol: ip[9],
            },
            offset,
            more,
            data: body,
        }));
    }
    if ip[9] != 17 {
        return Err(CaptureError::NotUdp(ip[9]));
    }
    udp(src, dst, body).map(IpView::Udp)
}

fn ipv6(ip: &[u8]) -> Result<IpView<'_>, CaptureError> {
    if ip.len() < 40 {
        return Err(CaptureError::MalformedPacket("IPv6 header cut off"));
    }
    let plen = usize::from(u16::from_be_bytes([ip[4], ip[5]]));
    if plen == 0 {
        return Err(CaptureError::MalformedPacket(
            "IPv6 payload length 0 (jumbogram or empty)",
        ));
    }
    if 40 + plen > ip.len() {
        return Err(CaptureError::MalformedPacket(
            "IPv6 packet cut off (snap length?)",
        ));
    }
    let addr = |at: usize| {
        let mut o = [0u8; 16];
        o.copy_from_slice(&ip[at..at + 16]);
        IpAddr::V6(Ipv6Addr::from(o))
    };
    let (src, dst) = (addr(8), addr(24));
    let mut next = ip[6];
    let mut rest = &ip[40..40 + plen];
    loop {
        match ipv6_next(next, rest)? {
            Ipv6Step::Header(n, r) => (next, rest) = (n, r),
            Ipv6Step::Udp(u) => return udp(src, dst, u).map(IpView::Udp),
            Ipv6Step::Fragment {
                next,
                offset,
                more,
                id,
                data,
            } => {
                if !more && offset == 0 {
                    // An atomic fragment (RFC 6946): the whole datagram.
                    return ipv6_payload(src, dst, next, data);
                }
                return Ok(IpView::Fragment(FragmentView {
                    key: FragmentKey {
                        src,
                        dst,
                        id,
                        protocol: next,
                    },
                    offset,
                    more,
                    data,
                }));
            }
        }
    }
}

/// The UDP datagram in a (reassembled) IPv6 payload that starts with header `next`.
pub(crate) fn ipv6_payload(
    src: IpAddr,
    dst: IpAddr,
    mut next: u8,
    mut rest: &[u8],
) -> Result<IpView<'_>, CaptureError> {
    loop {
        match ipv6_next(next, rest)? {
            Ipv6Step::Header(n, r) => (next, rest) = (n, r),
            Ipv6Step::Udp(u) => return udp(src, dst, u).map(IpView::Udp),
            Ipv6Step::Fragment { .. } => {
                return Err(CaptureError::MalformedPacket(
                    "IPv6 fragment header inside a reassembled payload",
                ))
            }
        }
    }
}

enum Ipv6Step<'a> {
    Header(u8, &'a [u8]),
    Udp(&'a [u8]),
    Fragment {
        next: u8,
        offset: usize,
        more: bool,
        id: u32,
        data: &'a [u8],
    },
}

fn ipv6_next(next: u8, rest: &[u8]) -> Result<Ipv6Step<'_>, CaptureError> {
    let cut = || CaptureError::MalformedPacket("IPv6 extension header cut off");
    match next {
        // Hop-by-hop, routing, destination options: length in 8 octets, less the first 8.
        0 | 43 | 60 => {
            let n = usize::from(*rest.get(1).ok_or_else(cut)?) * 8 + 8;
            let r = rest.get(n..).ok_or_else(cut)?;
            Ok(Ipv6Step::Header(rest[0], r))
        }
        // Authentication header: length in 4 octets, less 2.
        51 => {
            let n = (usize::from(*rest.get(1).ok_or_else(cut)?) + 2) * 4;
            let r = rest.get(n..).ok_or_else(cut)?;
            Ok(Ipv6Step::Header(rest[0], r))
        }
        44 => {
            let h = rest.get(..8).ok_or_else(cut)?;
            let field = u16::from_be_bytes([h[2], h[3]]);
            Ok(Ipv6Step::Fragment {
                next: h[0],
                offset: usize::from(field >> 3) * 8,
                more: field & 1 != 0,
                id: u32::from_be_bytes([h[4], h[5], h[6], h[7]]),
                data: &rest[8..],
            })
        }
        17 => Ok(Ipv6Step::Udp(rest)),
        other => Err(CaptureError::NotUdp(other)),
    }
}

/// The UDP datagram in an IP payload.
pub(crate) fn udp(src: IpAddr, dst: IpAddr, udp: &[u8]) -> Result<UdpView<'_>, CaptureError> {
    if udp.len() < 8 {
        return Err(CaptureError::MalformedPacket("UDP header cut off"));
    }
    let ulen = usize::from(u16::from_be_bytes([udp[4], udp[5]]));
    if ulen < 8 || ulen > udp.len() {
        return Err(CaptureError::MalformedPacket(
            "UDP length outside the IP payload",
        ));
    }
    Ok(UdpView {
        src: SocketAddr::new(src, u16::from_be_bytes([udp[0], udp[1]])),
        dst: SocketAddr::new(dst, u16::from_be_bytes([udp[2], udp[3]])),
        payload: &udp[8..ulen],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::udp_ethernet_frame;

    fn addr(s: &str) -> std::net::SocketAddrV4 {
        s.parse().unwrap()
    }

    #[test]
    fn ethernet_with_vlan_and_padding() {
        let src = addr("10.1.2.3:4000");
        let dst = addr("239.1.1.1:8600");
        for vlan in [None, Some(42)] {
            let mut f = udp_ethernet_frame(src, dst, &[1, 2, 3], vlan);
            f.extend_from_slice(&[0; 20]); // Ethernet padding to the minimum frame size
            let u = udp_from_frame(link_type::ETHERNET, &f).unwrap();
            assert_eq!(
                (u.src, u.dst, u.payload),
                (src.into(), dst.into(), &[1u8, 2, 3][..])
            );
        }
    }

    #[test]
    fn other_link_types() {
        let src = addr("10.1.2.3:4000");
        let dst = addr("10.9.9.9:5000");
        let eth = udp_ethernet_frame(src, dst, b"abc", None);
        let ip = &eth[14..];
        assert_eq!(udp_from_frame(link_type::RAW, ip).unwrap().payload, b"abc");
        assert_eq!(udp_from_frame(link_type::IPV4, ip).unwrap().payload, b"abc");
        let mut null = vec![2, 0, 0, 0];
        null.extend_from_slice(ip);
        assert_eq!(
            udp_from_frame(link_type::NULL, &null).unwrap().payload,
            b"abc"
        );
        let mut sll = vec![0u8; 14];
        sll.extend_from_slice(&[0x08, 0x00]);
        sll.extend_from_slice(ip);
        assert_eq!(
            udp_from_frame(link_type::LINUX_SLL, &sll).unwrap().dst,
            dst.into()
        );
        let mut sll2 = vec![0x08, 0x00];
        sll2.extend_from_slice(&[0u8; 18]);
        sll2.extend_from_slice(ip);
        assert_eq!(
            udp_from_frame(link_type::LINUX_SLL2, &sll2).unwrap().src,
            src.into()
        );
        assert!(matches!(
            udp_from_frame(147, ip),
            Err(CaptureError::UnsupportedLinkType(147))
        ));
    }

    #[test]
    fn rejects_fragments_non_udp_and_cut_frames() {
        let src = addr("10.1.2.3:4000");
        let dst = addr("10.9.9.9:5000");
        let eth = udp_ethernet_frame(src, dst, b"abcdef", None);
        let mut frag = eth.clone();
        frag[14 + 6] = 0x20; // more fragments
        assert!(matches!(
            udp_from_frame(link_type::ETHERNET, &frag),
            Err(CaptureError::Fragment { more: true, .. })
        ));
        let mut frag2 = eth.clone();
        frag2[14 + 7] = 0x03; // offset 24
        assert!(matches!(
            udp_from_frame(link_type::ETHERNET, &frag2),
            Err(CaptureError::Fragment {
                offset_octets: 24,
                more: false
            })
        ));
        let mut tcp = eth.clone();
        tcp[14 + 9] = 6;
        assert!(matches!(
            udp_from_frame(link_type::ETHERNET, &tcp),
            Err(CaptureError::NotUdp(6))
        ));
        let mut arp = eth.clone();
        arp[12..14].copy_from_slice(&[0x08, 0x06]);
        assert!(matches!(
            udp_from_frame(link_type::ETHERNET, &arp),
            Err(CaptureError::NotIp(0x0806))
        ));
        for n in 0..eth.len() {
            assert!(
                udp_from_frame(link_type::ETHERNET, &eth[..n]).is_err(),
                "cut at {n}"
            );
        }
    }
}
