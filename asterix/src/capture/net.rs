//! Link layer → IPv4 → UDP. Only what radar feeds use: unfragmented IPv4 UDP, behind
//! Ethernet (802.1Q / 802.1ad tags skipped), Linux cooked capture (SLL, SLL2), raw IP or
//! BSD loopback. Header checksums are not checked: captures taken on the sending host
//! carry zero checksums when the NIC computes them.

use super::CaptureError;
use std::net::{Ipv4Addr, SocketAddrV4};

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
    /// Linux cooked capture v2.
    pub const LINUX_SLL2: u32 = 276;
}

const ETHERTYPE_IPV4: u16 = 0x0800;
const VLAN_TAGS: [u16; 3] = [0x8100, 0x88A8, 0x9100];

/// A UDP datagram inside a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpView<'a> {
    pub src: SocketAddrV4,
    pub dst: SocketAddrV4,
    /// The payload, cut to the UDP length (link-layer padding removed).
    pub payload: &'a [u8],
}

fn be16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_be_bytes([*b.get(at)?, *b.get(at + 1)?]))
}

/// Finds the UDP datagram in a captured frame of the given link type.
pub fn udp_from_frame(link: u32, frame: &[u8]) -> Result<UdpView<'_>, CaptureError> {
    let short = || CaptureError::MalformedPacket("frame shorter than its link-layer header");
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
            if ethertype != ETHERTYPE_IPV4 {
                return Err(CaptureError::NotIpv4(u32::from(ethertype)));
            }
            &frame[at + 2..]
        }
        link_type::LINUX_SLL => {
            let proto = be16(frame, 14).ok_or_else(short)?;
            if proto != ETHERTYPE_IPV4 {
                return Err(CaptureError::NotIpv4(u32::from(proto)));
            }
            &frame[16..]
        }
        link_type::LINUX_SLL2 => {
            let proto = be16(frame, 0).ok_or_else(short)?;
            if frame.len() < 20 {
                return Err(short());
            }
            if proto != ETHERTYPE_IPV4 {
                return Err(CaptureError::NotIpv4(u32::from(proto)));
            }
            &frame[20..]
        }
        link_type::NULL => {
            let fam = frame.get(..4).ok_or_else(short)?;
            let le = u32::from_le_bytes([fam[0], fam[1], fam[2], fam[3]]);
            let be = u32::from_be_bytes([fam[0], fam[1], fam[2], fam[3]]);
            if le != 2 && be != 2 {
                return Err(CaptureError::NotIpv4(le));
            }
            &frame[4..]
        }
        link_type::RAW | link_type::IPV4 => frame,
        other => return Err(CaptureError::UnsupportedLinkType(other)),
    };
    udp_from_ipv4(ip)
}

fn udp_from_ipv4(ip: &[u8]) -> Result<UdpView<'_>, CaptureError> {
    let first = *ip
        .first()
        .ok_or(CaptureError::MalformedPacket("empty IP packet"))?;
    if first >> 4 != 4 {
        return Err(CaptureError::NotIpv4(u32::from(first >> 4)));
    }
    let ihl = usize::from(first & 0x0F) * 4;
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
    let frag = u16::from_be_bytes([ip[6], ip[7]]);
    let more = frag & 0x2000 != 0;
    let offset_octets = u32::from(frag & 0x1FFF) * 8;
    if more || offset_octets != 0 {
        return Err(CaptureError::Ipv4Fragment {
            offset_octets,
            more,
        });
    }
    if ip[9] != 17 {
        return Err(CaptureError::NotUdp(ip[9]));
    }
    let src = Ipv4Addr::new(ip[12], ip[13], ip[14], ip[15]);
    let dst = Ipv4Addr::new(ip[16], ip[17], ip[18], ip[19]);
    let udp = &ip[ihl..total];
    if udp.len() < 8 {
        return Err(CaptureError::MalformedPacket("UDP header cut off"));
    }
    let ulen = usize::from(u16::from_be_bytes([udp[4], udp[5]]));
    if ulen < 8 || ulen > udp.len() {
        return Err(CaptureError::MalformedPacket(
            "UDP length outside the IPv4 payload",
        ));
    }
    Ok(UdpView {
        src: SocketAddrV4::new(src, u16::from_be_bytes([udp[0], udp[1]])),
        dst: SocketAddrV4::new(dst, u16::from_be_bytes([udp[2], udp[3]])),
        payload: &udp[8..ulen],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::udp_ethernet_frame;

    fn addr(s: &str) -> SocketAddrV4 {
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
            assert_eq!((u.src, u.dst, u.payload), (src, dst, &[1u8, 2, 3][..]));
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
        assert_eq!(udp_from_frame(link_type::LINUX_SLL, &sll).unwrap().dst, dst);
        let mut sll2 = vec![0x08, 0x00];
        sll2.extend_from_slice(&[0u8; 18]);
        sll2.extend_from_slice(ip);
        assert_eq!(
            udp_from_frame(link_type::LINUX_SLL2, &sll2).unwrap().src,
            src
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
            Err(CaptureError::Ipv4Fragment { more: true, .. })
        ));
        let mut frag2 = eth.clone();
        frag2[14 + 7] = 0x03; // offset 24
        assert!(matches!(
            udp_from_frame(link_type::ETHERNET, &frag2),
            Err(CaptureError::Ipv4Fragment {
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
            Err(CaptureError::NotIpv4(0x0806))
        ));
        for n in 0..eth.len() {
            assert!(
                udp_from_frame(link_type::ETHERNET, &eth[..n]).is_err(),
                "cut at {n}"
            );
        }
    }
}
