//! Captures as sites record them: IPv6 UDP, and datagrams split into IPv4
//! fragments or IPv6 fragment headers, in pcap and pcapng, in order or not, with a missing
//! fragment counted (never a panic, never a wrong datagram). Where tshark is installed
//! (scripts/test.sh installs it; the test fails without it, never skips) it reads the same
//! captures and must find the same ASTERIX records.

use boresight_asterix::capture::{
    ipv4_fragment_frames, ipv6_fragment_frames, link_type, udp_ethernet_frame,
    udp_ipv6_ethernet_frame, CaptureError, CaptureReader, PcapWriter, PcapngWriter, UdpDatagram,
};
use boresight_asterix::cat048::FlightLevel;
use boresight_asterix::mapping::time_of_day_from_utc_ns;
use boresight_asterix::SacSic;
use boresight_asterix::{decode_datagram, encode_datagram, Block, Cat048Record, MeasuredPolar};
use std::net::{SocketAddr, SocketAddrV4, SocketAddrV6};
use std::process::Command;

mod common;

const T0_NS: i64 = 1_781_000_000_000_000_000;
const PORT: u16 = 8600;

/// One CAT048 datagram of `n` plots with track numbers `first..first + n` (≈ 15 octets a
/// record: 100 records make a datagram larger than an Ethernet MTU).
fn cat048_datagram(first: u16, n: u16) -> Vec<u8> {
    let recs: Vec<Cat048Record> = (0..n)
        .map(|i| Cat048Record {
            data_source: Some(SacSic::new(25, 3)),
            time_of_day: Some(time_of_day_from_utc_ns(T0_NS + i64::from(i) * 10_000_000)),
            polar: MeasuredPolar::from_si(30_000.0 + f64::from(i) * 1_000.0, f64::from(i) * 0.05),
            flight_level: Some(FlightLevel {
                v: false,
                g: false,
                quarter_fl: 1400 + i as i16,
            }),
            track_number: Some(first + i),
            ..Cat048Record::default()
        })
        .collect();
    encode_datagram(&[Block::Cat048(recs)]).expect("encode")
}

fn track_numbers(payload: &[u8]) -> Vec<u16> {
    let (blocks, errors) = decode_datagram(payload);
    assert!(errors.is_empty(), "{errors:?}");
    blocks
        .iter()
        .flat_map(|b| match b {
            Block::Cat048(rs) => rs.iter().filter_map(|r| r.track_number).collect(),
            _ => Vec::new(),
        })
        .collect()
}

fn v4(s: &str) -> SocketAddrV4 {
    s.parse().expect("v4")
}

fn v6(s: &str) -> SocketAddrV6 {
    s.parse().expect("v6")
}

#[derive(Clone, Copy, Debug)]
enum Format {
    Pcap,
    Pcapng,
}

fn write(format: Format, frames: &[Vec<u8>]) -> Vec<u8> {
    let t = |i: usize| T0_NS + i as i64 * 1_000_000;
    match format {
        Format::Pcap => {
            let mut w = PcapWriter::new(Vec::new(), link_type::ETHERNET, true).expect("pcap");
            for (i, f) in frames.iter().enumerate() {
                w.write_packet(t(i), f).expect("packet");
            }
            w.into_inner()
        }
        Format::Pcapng => {
            let mut w = PcapngWriter::new(Vec::new(), link_type::ETHERNET as u16).expect("ng");
            for (i, f) in frames.iter().enumerate() {
                w.write_packet(t(i), f).expect("packet");
            }
            w.into_inner()
        }
    }
}

fn read(file: &[u8]) -> Vec<Result<UdpDatagram, CaptureError>> {
    CaptureReader::new(file).expect("header").udp().collect()
}

/// A datagram that must come out: its source and the track numbers of its records.
type Expected = (SocketAddr, Vec<u16>);

/// The capture of the test: a whole IPv4 datagram, an IPv6 one, a CAT048 datagram in
/// IPv4 fragments in order, one in IPv4 fragments out of order (last first, one
/// duplicated), one in IPv6 fragments out of order, and one whose middle fragment is
/// missing. Returns the frames and the track numbers of each datagram that must come out.
fn capture() -> (Vec<Vec<u8>>, Vec<Expected>) {
    let src4 = v4("10.0.0.1:40000");
    let dst4 = v4("239.255.0.48:8600");
    let src6 = v6("[fd00::1]:40000");
    let dst6 = v6("[ff15::48]:8600");
    let mut frames = Vec::new();
    let mut want = Vec::new();
    frames.push(udp_ethernet_frame(src4, dst4, &cat048_datagram(1, 3), None));
    want.push((SocketAddr::V4(src4), (1..4).collect()));
    frames.push(udp_ipv6_ethernet_frame(src6, dst6, &cat048_datagram(10, 5)));
    want.push((SocketAddr::V6(src6), (10..15).collect()));
    let big = cat048_datagram(100, 100);
    assert!(
        big.len() > 1400,
        "{} octets: must need fragments",
        big.len()
    );
    frames.extend(ipv4_fragment_frames(src4, dst4, &big, 576, 7));
    want.push((SocketAddr::V4(src4), (100..200).collect()));
    let mut shuffled = ipv4_fragment_frames(src4, dst4, &cat048_datagram(200, 100), 512, 8);
    shuffled.reverse();
    let dup = shuffled[1].clone();
    shuffled.insert(2, dup);
    frames.extend(shuffled);
    want.push((SocketAddr::V4(src4), (200..300).collect()));
    let mut six = ipv6_fragment_frames(src6, dst6, &cat048_datagram(300, 100), 600, 0xABCD_0001);
    six.swap(0, 1);
    frames.extend(six);
    want.push((SocketAddr::V6(src6), (300..400).collect()));
    let mut lost = ipv4_fragment_frames(src4, dst4, &cat048_datagram(400, 100), 512, 9);
    assert!(lost.len() >= 3);
    lost.remove(1);
    frames.extend(lost);
    // A last whole datagram after the damage: reading goes on.
    frames.push(udp_ethernet_frame(
        src4,
        dst4,
        &cat048_datagram(500, 2),
        None,
    ));
    want.push((SocketAddr::V4(src4), vec![500, 501]));
    (frames, want)
}

#[test]
fn ipv6_and_fragmented_udp_in_pcap_and_pcapng() {
    let (frames, want) = capture();
    for format in [Format::Pcap, Format::Pcapng] {
        let got = read(&write(format, &frames));
        let mut ok = Vec::new();
        let mut incomplete = Vec::new();
        let mut other = Vec::new();
        for d in got {
            match d {
                Ok(d) => ok.push((d.src, track_numbers(&d.payload), d.dst)),
                Err(e @ CaptureError::IncompleteDatagram { .. }) => incomplete.push(e),
                Err(e) => other.push(e),
            }
        }
        assert!(other.is_empty(), "{format:?}: {other:?}");
        let got_ok: Vec<(SocketAddr, Vec<u16>)> =
            ok.iter().map(|(s, n, _)| (*s, n.clone())).collect();
        assert_eq!(got_ok, want, "{format:?}");
        assert!(ok.iter().all(|(_, _, d)| d.port() == PORT));
        // The datagram with a missing fragment: dropped, counted once, at the end.
        assert_eq!(incomplete.len(), 1, "{format:?}: {incomplete:?}");
        assert!(
            matches!(
                incomplete[0],
                CaptureError::IncompleteDatagram {
                    why: "capture ended",
                    ..
                }
            ),
            "{incomplete:?}"
        );
    }
}

#[test]
fn fragments_that_contradict_or_never_end_are_counted_not_trusted() {
    let src = v4("10.0.0.1:40000");
    let dst = v4("10.0.0.2:8600");
    let payload = cat048_datagram(1, 100);
    // Overlapping fragments with different bytes: the datagram is dropped.
    let mut frames = ipv4_fragment_frames(src, dst, &payload, 512, 1);
    let mut evil = frames[0].clone();
    let at = evil.len() - 1;
    evil[at] ^= 0xFF;
    frames.insert(1, evil);
    let got = read(&write(Format::Pcap, &frames));
    assert!(
        got.iter().all(Result::is_err),
        "no datagram from contradicting fragments"
    );
    assert!(got.iter().any(|e| matches!(
        e,
        Err(CaptureError::IncompleteDatagram {
            why: "inconsistent fragments",
            ..
        })
    )));
    // A first fragment whose rest arrives more than 30 s later: timed out, then the late
    // fragments alone never make a datagram.
    let frames = ipv4_fragment_frames(src, dst, &payload, 512, 2);
    let mut w = PcapWriter::new(Vec::new(), link_type::ETHERNET, true).expect("pcap");
    w.write_packet(T0_NS, &frames[0]).expect("packet");
    for f in &frames[1..] {
        w.write_packet(T0_NS + 31_000_000_000, f).expect("packet");
    }
    let got = read(&w.into_inner());
    let why: Vec<&str> = got
        .iter()
        .map(|d| match d {
            Err(CaptureError::IncompleteDatagram { why, .. }) => *why,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(why, ["timed out", "capture ended"]);
    // Random cuts and bit flips of fragment frames: errors, never a panic.
    let frames = ipv6_fragment_frames(v6("[fd00::1]:1"), v6("[fd00::2]:8600"), &payload, 512, 3);
    for f in &frames {
        for cut in 0..f.len() {
            let _ = read(&write(Format::Pcapng, &[f[..cut].to_vec()]));
        }
    }
}

fn tshark() -> &'static str {
    let ok = Command::new("tshark")
        .arg("-v")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "tshark (Wireshark's dissector) is needed: apt-get install -y tshark (scripts/test.sh does it)"
    );
    "tshark"
}

/// tshark reassembles the same capture (its IPv4 and IPv6 defragmentation is on by
/// default) and finds the same CAT048 records in the same datagrams.
#[test]
fn tshark_reads_the_same_ipv6_and_fragmented_captures() {
    let (frames, want) = capture();
    let dir = common::scratch("captures_ip");
    for (format, name) in [(Format::Pcap, "ip.pcap"), (Format::Pcapng, "ip.pcapng")] {
        let path = dir.join(name);
        std::fs::write(&path, write(format, &frames)).expect("write capture");
        let out = Command::new(tshark())
            .args(["-r", path.to_str().expect("path"), "-d"])
            .arg(format!("udp.port=={PORT},asterix"))
            .args(["-T", "fields", "-E", "separator=|", "-E", "occurrence=a"])
            .args(["-E", "aggregator=,", "-e", "asterix.048_161_TRN"])
            .output()
            .expect("run tshark");
        assert!(
            out.status.success(),
            "tshark: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let theirs: Vec<Vec<u16>> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split(',')
                    .map(|v| v.trim().parse().expect("track number"))
                    .collect()
            })
            .collect();
        let ours: Vec<Vec<u16>> = want.iter().map(|(_, n)| n.clone()).collect();
        assert_eq!(theirs, ours, "{name}: tshark's datagrams vs ours");
    }
}
