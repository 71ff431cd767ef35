//! Capture readers: pcap of both byte orders and resolutions, pcapng sections of both byte
//! orders with several interfaces (EPB, SPB, unknown blocks, if_tsresol, if_tsoffset),
//! link types and VLAN tags, packets that are not usable UDP, damaged files; and the
//! recorded samples with their times of day resolved against the capture time.

use boresight_asterix::capture::{
    link_type, open_capture, read_udp_datagrams, udp_ethernet_frame, CaptureError, CaptureReader,
    PcapWriter, RawAsterixReader, UdpDatagram,
};
use boresight_asterix::time::{resolve_near, TimeOfDayResolver};
use boresight_asterix::{decode_block, decode_datagram, Block, SacSic, TimeOfDay};
use std::collections::BTreeMap;
use std::net::SocketAddrV4;
use std::path::Path;

fn a(s: &str) -> SocketAddrV4 {
    s.parse().unwrap()
}

fn put32(out: &mut Vec<u8>, v: u32, big: bool) {
    out.extend(if big {
        v.to_be_bytes()
    } else {
        v.to_le_bytes()
    });
}

fn put16(out: &mut Vec<u8>, v: u16, big: bool) {
    out.extend(if big {
        v.to_be_bytes()
    } else {
        v.to_le_bytes()
    });
}

/// A pcap file of the given byte order and resolution.
fn pcap(big: bool, nanos: bool, link: u32, packets: &[(u32, u32, Vec<u8>)]) -> Vec<u8> {
    let mut f = Vec::new();
    put32(&mut f, if nanos { 0xA1B2_3C4D } else { 0xA1B2_C3D4 }, big);
    put16(&mut f, 2, big);
    put16(&mut f, 4, big);
    put32(&mut f, 0, big);
    put32(&mut f, 0, big);
    put32(&mut f, 65535, big);
    put32(&mut f, link, big);
    for (sec, frac, data) in packets {
        put32(&mut f, *sec, big);
        put32(&mut f, *frac, big);
        put32(&mut f, data.len() as u32, big);
        put32(&mut f, data.len() as u32, big);
        f.extend(data);
    }
    f
}

fn ngblock(big: bool, typ: u32, body: &[u8]) -> Vec<u8> {
    let mut b = body.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let len = 12 + b.len() as u32;
    let mut out = Vec::new();
    put32(&mut out, typ, big);
    put32(&mut out, len, big);
    out.extend(b);
    put32(&mut out, len, big);
    out
}

fn shb(big: bool) -> Vec<u8> {
    let mut body = Vec::new();
    put32(&mut body, 0x1A2B_3C4D, big);
    put16(&mut body, 1, big);
    put16(&mut body, 0, big);
    body.extend([0xFF; 8]);
    ngblock(big, 0x0A0D_0D0A, &body)
}

fn idb(big: bool, link: u16, tsresol: Option<u8>, tsoffset: Option<i64>) -> Vec<u8> {
    let mut body = Vec::new();
    put16(&mut body, link, big);
    put16(&mut body, 0, big);
    put32(&mut body, 0, big);
    // An option we do not know, first (it must be skipped by its length).
    put16(&mut body, 2, big);
    put16(&mut body, 3, big);
    body.extend(b"eth\0");
    if let Some(r) = tsresol {
        put16(&mut body, 9, big);
        put16(&mut body, 1, big);
        body.extend([r, 0, 0, 0]);
    }
    if let Some(o) = tsoffset {
        put16(&mut body, 14, big);
        put16(&mut body, 8, big);
        body.extend(if big {
            o.to_be_bytes()
        } else {
            o.to_le_bytes()
        });
    }
    put16(&mut body, 0, big);
    put16(&mut body, 0, big);
    ngblock(big, 1, &body)
}

fn epb(big: bool, iface: u32, ts: u64, data: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    put32(&mut body, iface, big);
    put32(&mut body, (ts >> 32) as u32, big);
    put32(&mut body, ts as u32, big);
    put32(&mut body, data.len() as u32, big);
    put32(&mut body, data.len() as u32, big);
    body.extend(data);
    ngblock(big, 6, &body)
}

fn spb(big: bool, data: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    put32(&mut body, data.len() as u32, big);
    body.extend(data);
    ngblock(big, 3, &body)
}

fn datagrams(file: &[u8]) -> Vec<Result<UdpDatagram, CaptureError>> {
    CaptureReader::new(file)
        .expect("capture header")
        .udp()
        .collect()
}

const T0: u32 = 1_700_000_000;

#[test]
fn pcap_both_byte_orders_and_resolutions() {
    let src = a("192.168.1.10:5000");
    let dst = a("239.10.10.1:21048");
    let frame = udp_ethernet_frame(src, dst, b"\x22\x00\x04\x00", None);
    for big in [false, true] {
        for nanos in [false, true] {
            let frac = if nanos { 123_456_789 } else { 123_456 };
            let f = pcap(
                big,
                nanos,
                link_type::ETHERNET,
                &[(T0, frac, frame.clone())],
            );
            let got = datagrams(&f);
            assert_eq!(got.len(), 1, "big {big} nanos {nanos}");
            let d = got[0].as_ref().unwrap();
            let want_ns =
                i64::from(T0) * 1_000_000_000 + if nanos { 123_456_789 } else { 123_456_000 };
            assert_eq!(d.t_ns, Some(want_ns));
            assert_eq!(
                (d.src, d.dst, d.payload.as_slice()),
                (src.into(), dst.into(), &b"\x22\x00\x04\x00"[..])
            );
        }
    }
    // Our own writer gives the same.
    let mut w = PcapWriter::new(Vec::new(), link_type::ETHERNET, true).unwrap();
    w.write_packet(i64::from(T0) * 1_000_000_000 + 5, &frame)
        .unwrap();
    let got = datagrams(&w.into_inner());
    assert_eq!(
        got[0].as_ref().unwrap().t_ns,
        Some(i64::from(T0) * 1_000_000_000 + 5)
    );
}

#[test]
fn link_types_vlan_and_unusable_packets() {
    let src = a("10.0.0.1:4000");
    let dst = a("10.0.0.2:4001");
    let eth = udp_ethernet_frame(src, dst, b"xyz", None);
    let mut qinq = eth[..12].to_vec();
    qinq.extend([0x88, 0xA8, 0x00, 0x05, 0x81, 0x00, 0x00, 0x07]);
    qinq.extend(&eth[12..]);
    let mut frag = eth.clone();
    frag[14 + 6] = 0x20;
    let mut arp = eth.clone();
    arp[12..14].copy_from_slice(&[0x08, 0x06]);
    let f = pcap(
        false,
        false,
        link_type::ETHERNET,
        &[
            (T0, 0, qinq),
            (T0, 1, frag),
            (T0, 2, arp),
            (T0, 3, udp_ethernet_frame(src, dst, b"ok", Some(12))),
        ],
    );
    let got = datagrams(&f);
    assert_eq!(got.len(), 4);
    assert_eq!(got[0].as_ref().unwrap().payload, b"xyz");
    // A first fragment (more fragments set) of 11 octets, not a multiple of 8: no datagram
    // can be made of it; dropped and counted at once.
    let e = got[1].as_ref().unwrap_err();
    assert!(
        matches!(
            e,
            CaptureError::IncompleteDatagram {
                fragments: 1,
                why: "inconsistent fragments",
                ..
            }
        ) && !e.is_fatal(),
        "{e:?}"
    );
    assert!(matches!(got[2], Err(CaptureError::NotIp(0x0806))));
    assert_eq!(got[3].as_ref().unwrap().payload, b"ok");

    let ip = eth[14..].to_vec();
    let mut sll = vec![0u8; 14];
    sll.extend([0x08, 0x00]);
    sll.extend(&ip);
    for (link, frame) in [(link_type::RAW, ip.clone()), (link_type::LINUX_SLL, sll)] {
        let got = datagrams(&pcap(true, false, link, &[(T0, 0, frame)]));
        assert_eq!(got[0].as_ref().unwrap().dst, dst.into(), "link {link}");
    }
    let got = datagrams(&pcap(false, false, 147, &[(T0, 0, ip)]));
    assert!(matches!(
        got[0],
        Err(CaptureError::UnsupportedLinkType(147))
    ));
}

#[test]
fn pcapng_sections_interfaces_and_blocks() {
    let src = a("10.0.0.1:4000");
    let dst = a("239.0.0.9:4001");
    let eth = udp_ethernet_frame(src, dst, b"one", None);
    let ip = udp_ethernet_frame(src, dst, b"two", None)[14..].to_vec();
    let mut f = shb(false);
    f.extend(idb(false, 1, None, None)); // Ethernet, microseconds
    f.extend(idb(false, 228, Some(9), Some(10))); // raw IPv4, nanoseconds, +10 s
    f.extend(ngblock(false, 0x0BAD_0001, b"unknown block, skipped"));
    let us = u64::from(T0) * 1_000_000 + 250_000;
    f.extend(epb(false, 0, us, &eth));
    let ns = u64::from(T0) * 1_000_000_000 + 7;
    f.extend(epb(false, 1, ns, &ip));
    f.extend(epb(false, 5, ns, &ip)); // undeclared interface
                                      // A big-endian section: interfaces start afresh; SPB uses interface 0.
    f.extend(shb(true));
    f.extend(idb(true, 1, Some(0x80 | 10), None)); // 2^-10 s
    f.extend(spb(true, &udp_ethernet_frame(src, dst, b"three", None)));
    f.extend(epb(true, 0, u64::from(T0) * 1024 + 512, &eth));
    let got = datagrams(&f);
    assert_eq!(got.len(), 5);
    let ok = |i: usize| got[i].as_ref().unwrap();
    assert_eq!(ok(0).payload, b"one");
    assert_eq!(
        ok(0).t_ns,
        Some(i64::from(T0) * 1_000_000_000 + 250_000_000)
    );
    assert_eq!(ok(1).payload, b"two");
    assert_eq!(ok(1).t_ns, Some(i64::from(T0 + 10) * 1_000_000_000 + 7));
    assert!(matches!(got[2], Err(CaptureError::UnknownInterface(5))));
    assert_eq!(ok(3).payload, b"three");
    assert_eq!(ok(3).t_ns, None);
    assert_eq!(
        ok(4).t_ns,
        Some(i64::from(T0) * 1_000_000_000 + 500_000_000)
    );
}

#[test]
fn damaged_files_end_with_a_fatal_error() {
    let frame = udp_ethernet_frame(a("1.2.3.4:1"), a("5.6.7.8:2"), b"payload", None);
    let f = pcap(
        false,
        false,
        1,
        &[(T0, 0, frame.clone()), (T0, 1, frame.clone())],
    );
    let cut = &f[..f.len() - 3];
    let got = datagrams(cut);
    assert_eq!(got.len(), 2);
    assert!(got[0].is_ok());
    assert!(matches!(&got[1], Err(e @ CaptureError::Truncated { .. }) if e.is_fatal()));
    assert!(matches!(
        CaptureReader::new(&b"GIF89a.."[..]),
        Err(CaptureError::UnknownFormat { .. })
    ));
    let mut ng = shb(false);
    ng.extend(idb(false, 1, None, None));
    let mut bad = epb(false, 0, 0, &frame);
    bad[4] = 0xFF; // length field no longer matches the trailing copy
    ng.extend(bad);
    let got = datagrams(&ng);
    assert!(matches!(&got[..], [Err(CaptureError::Corrupt { .. })]));
}

fn data(file: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(file)
}

type Counts = BTreeMap<(u8, u8, u8), usize>;

/// Records per (category, SAC, SIC) of every UDP datagram in a capture, and decode errors
/// by kind.
fn counts(dgs: &[UdpDatagram]) -> (Counts, BTreeMap<&'static str, usize>) {
    let mut c = BTreeMap::new();
    let mut e = BTreeMap::new();
    let key = |s: Option<SacSic>| s.map(|s| (s.sac, s.sic)).unwrap_or_default();
    for d in dgs {
        let (blocks, errors) = decode_datagram(&d.payload);
        for b in blocks {
            let ks: Vec<_> = match &b {
                Block::Cat034(r) => r.iter().map(|r| key(r.data_source)).collect(),
                Block::Cat048(r) => r.iter().map(|r| key(r.data_source)).collect(),
                Block::Cat062(r) => r.iter().map(|r| key(r.data_source)).collect(),
            };
            for (sac, sic) in ks {
                *c.entry((b.category(), sac, sic)).or_default() += 1;
            }
        }
        for err in errors {
            *e.entry(err.kind()).or_default() += 1;
        }
    }
    (c, e)
}

/// The samples decode to the counts libasterix gives (checked live against it in
/// outside_libasterix.rs; pinned here so the readers are tested without Python too).
#[test]
fn recorded_samples() {
    let pcap: Vec<_> = read_udp_datagrams(data("sample.pcap"))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(pcap.len(), 44);
    assert_eq!(pcap[0].t_ns, Some(1_369_900_442_942_827_000));
    assert_eq!(pcap[0].dst, a("224.1.1.1:20103").into());
    let (c, e) = counts(&pcap);
    assert_eq!(
        c,
        BTreeMap::from([((34, 147, 25), 11), ((48, 147, 25), 18), ((62, 1, 2), 150)])
    );
    // Blocks of categories 0 (1), 3 (150), 4 (1), 63 (6), 65 (3) are skipped by their LEN,
    // one error each.
    assert_eq!(e, BTreeMap::from([("unknown_category", 161)]));

    let ng: Vec<_> = read_udp_datagrams(data("example-asterix.pcapng"))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(ng.len(), 92);
    let (c, e) = counts(&ng);
    assert_eq!(c, BTreeMap::from([((34, 0, 1), 30), ((48, 0, 1), 62)]));
    assert!(e.is_empty());
    assert!(open_capture(data("example-asterix.pcapng"))
        .unwrap()
        .all(|p| p.is_ok()));

    let blocks: Vec<_> =
        RawAsterixReader::new(std::fs::File::open(data("cat062_sample.bin")).unwrap())
            .map(Result::unwrap)
            .collect();
    assert_eq!(blocks.len(), 1);
    let Block::Cat062(recs) = decode_block(&blocks[0].data).unwrap() else {
        panic!("CAT062")
    };
    assert_eq!(recs.len(), 2);
    assert_eq!(recs[0].data_source, Some(SacSic::new(25, 100)));
}

/// Times of day of the recorded plots, resolved against each packet's capture time, fall
/// within seconds of it; the running resolver agrees with the per-packet one.
#[test]
fn sample_times_of_day_resolve_near_capture_time() {
    for file in ["sample.pcap", "example-asterix.pcapng"] {
        let dgs: Vec<_> = read_udp_datagrams(data(file))
            .unwrap()
            .map(Result::unwrap)
            .collect();
        let first = dgs[0].t_ns.unwrap();
        let mut running = TimeOfDayResolver::near(first);
        let mut n = 0;
        let mut worst_s = 0.0f64;
        for d in &dgs {
            let (blocks, _) = decode_datagram(&d.payload);
            for b in blocks {
                let tods: Vec<TimeOfDay> = match &b {
                    Block::Cat048(r) => r.iter().filter_map(|r| r.time_of_day).collect(),
                    Block::Cat034(r) => r.iter().filter_map(|r| r.time_of_day).collect(),
                    Block::Cat062(r) => r.iter().filter_map(|r| r.time_of_track).collect(),
                };
                for tod in tods {
                    let packet = d.t_ns.unwrap();
                    let near = resolve_near(tod, packet).unwrap();
                    assert_eq!(running.resolve(tod).unwrap(), near, "{file}");
                    worst_s = worst_s.max((near - packet).abs() as f64 / 1e9);
                    n += 1;
                }
            }
        }
        eprintln!("{file}: {n} times of day, at most {worst_s:.3} s from the capture time");
        assert!(n > 0);
        assert!(worst_s < 3600.0, "{file}: {worst_s} s");
    }
}
