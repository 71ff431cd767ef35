//! Every decoder and reader on 10,000 damaged inputs per format (a damaged recording or datagram must be a counted rejection, never a panic or a hang):
//! valid CAT034 / CAT048 / CAT062 blocks, raw recordings, pcap and pcapng captures, each
//! damaged by 1–5 mutations (bit flips, cuts, inserted and deleted octets, a LEN
//! overwritten). Deterministic: proptest's runner with a fixed seed, no failure files.
//! No input may panic or loop; every rejection is counted, and the counts must add up.

mod common;

use boresight_asterix::capture::{
    udp_ethernet_frame, CaptureReader, PcapWriter, RawAsterixReader, UdpDatagrams,
};
use boresight_asterix::{decode_block, encode_datagram};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use rand::SeedableRng;
use std::cell::Cell;
use std::net::{Ipv4Addr, SocketAddrV4};

/// Damaged inputs per format.
const CASES: u32 = 10_000;

/// One mutation: position, value, kind.
type Mutation = (u16, u8, u8);

fn mutate(mut d: Vec<u8>, muts: &[Mutation]) -> Vec<u8> {
    for &(pos, val, op) in muts {
        if d.is_empty() {
            break;
        }
        let at = usize::from(pos) % d.len();
        match op {
            0 => d[at] ^= 1 << (val % 8),
            1 => d.truncate(at),
            2 => d.insert(at, val),
            3 => {
                d.remove(at);
            }
            // A LEN-like pair of octets overwritten.
            _ => {
                if at + 1 < d.len() {
                    d[at] = val;
                    d[at + 1] = val.rotate_left(3);
                }
            }
        }
    }
    d
}

/// Runs `case` on [`CASES`] damaged inputs built by `valid` (from a seed) and [`mutate`];
/// `case` says whether the input was rejected. Returns (inputs, rejected).
fn fuzz(seed: u64, valid: impl Fn(u64) -> Vec<u8>, case: impl Fn(&[u8]) -> bool) -> (u64, u64) {
    let mut runner = TestRunner::new(Config {
        cases: CASES,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    });
    let inputs = Cell::new(0u64);
    let rejected = Cell::new(0u64);
    let strategy = (any::<u64>(), vec((any::<u16>(), any::<u8>(), 0u8..5), 1..6));
    runner
        .run(&strategy, |(s, muts)| {
            let d = mutate(valid(s), &muts);
            inputs.set(inputs.get() + 1);
            if case(&d) {
                rejected.set(rejected.get() + 1);
            }
            Ok(())
        })
        .expect("no damaged input panics");
    (inputs.get(), rejected.get())
}

fn datagram(seed: u64, category: u8) -> Vec<u8> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    encode_datagram(&common::gen::datagram(&mut rng, category)).expect("random records encode")
}

fn check_counts(format: &str, (inputs, rejected): (u64, u64)) {
    eprintln!("{format}: {inputs} damaged inputs, {rejected} rejected");
    assert_eq!(inputs, u64::from(CASES), "{format}");
    assert!(
        rejected > 0 && rejected <= inputs,
        "{format}: {rejected} rejected"
    );
}

#[test]
fn damaged_blocks_of_each_category_are_rejected_and_counted() {
    for (cat, seed) in [(34u8, 34u64), (48, 48), (62, 62)] {
        let counts = fuzz(
            seed,
            |s| {
                // One block: the first of a random datagram.
                let d = datagram(s, cat);
                let len = usize::from(u16::from_be_bytes([d[1], d[2]]));
                d[..len].to_vec()
            },
            |d| match decode_block(d) {
                Ok(b) => {
                    // What decodes re-encodes to the same records.
                    let enc = b.encode().expect("a decoded block re-encodes");
                    assert_eq!(decode_block(&enc).expect("re-encoded decodes"), b);
                    false
                }
                Err(e) => {
                    assert!(e.offset() <= d.len(), "{e}");
                    true
                }
            },
        );
        check_counts(&format!("CAT{cat:03} block"), counts);
    }
}

#[test]
fn damaged_raw_recordings_resynchronise_and_count_what_they_skip() {
    let counts = fuzz(
        7,
        |s| {
            let mut d = datagram(s, 48);
            d.extend(datagram(s ^ 1, 34));
            d.extend(datagram(s ^ 2, 48));
            d
        },
        |d| {
            let mut reader = RawAsterixReader::new(d);
            let (mut block_bytes, mut errors, mut items) = (0usize, 0u64, 0usize);
            for item in reader.by_ref() {
                items += 1;
                assert!(items <= d.len() + 2, "the reader loops");
                match item {
                    Ok(b) => block_bytes += b.data.len(),
                    Err(_) => errors += 1,
                }
            }
            // Every octet is given out in a block, skipped and counted, or in a cut tail.
            assert!(
                block_bytes as u64 + reader.bytes_skipped() <= d.len() as u64,
                "{block_bytes} + {} > {}",
                reader.bytes_skipped(),
                d.len()
            );
            errors > 0
        },
    );
    check_counts("raw recording", counts);
}

fn frames(seed: u64) -> Vec<Vec<u8>> {
    let src = SocketAddrV4::new(Ipv4Addr::new(10, 0, 0, 1), 4000);
    let dst = SocketAddrV4::new(Ipv4Addr::new(239, 255, 0, 1), 8600);
    (0..3)
        .map(|k| udp_ethernet_frame(src, dst, &datagram(seed ^ k, 48), None))
        .collect()
}

/// Drains a capture; whether anything in it was rejected.
fn drain_capture(d: &[u8]) -> bool {
    match CaptureReader::new(d) {
        Err(_) => true,
        Ok(r) => {
            let mut rejected = false;
            for item in UdpDatagrams::new(r).take(100_000) {
                rejected |= item.is_err();
            }
            rejected
        }
    }
}

#[test]
fn damaged_pcap_captures_are_rejected_and_counted() {
    let counts = fuzz(
        11,
        |s| {
            let mut w = PcapWriter::new(Vec::new(), 1, false).expect("pcap");
            for (k, f) in frames(s).iter().enumerate() {
                w.write_packet(1_780_315_080_000_000_000 + k as i64 * 1_000_000, f)
                    .expect("packet");
            }
            w.into_inner()
        },
        drain_capture,
    );
    check_counts("pcap", counts);
}

#[test]
fn damaged_pcapng_captures_are_rejected_and_counted() {
    fn block(kind: u32, body: &[u8]) -> Vec<u8> {
        let mut body = body.to_vec();
        while !body.len().is_multiple_of(4) {
            body.push(0);
        }
        let len = (body.len() + 12) as u32;
        let mut b = Vec::new();
        b.extend(kind.to_le_bytes());
        b.extend(len.to_le_bytes());
        b.extend(body);
        b.extend(len.to_le_bytes());
        b
    }
    let counts = fuzz(
        13,
        |s| {
            let mut shb = Vec::new();
            shb.extend(0x1A2B_3C4Du32.to_le_bytes());
            shb.extend(1u16.to_le_bytes());
            shb.extend(0u16.to_le_bytes());
            shb.extend((-1i64).to_le_bytes());
            let mut d = block(0x0A0D_0D0A, &shb);
            let mut idb = Vec::new();
            idb.extend(1u16.to_le_bytes());
            idb.extend(0u16.to_le_bytes());
            idb.extend(65535u32.to_le_bytes());
            d.extend(block(1, &idb));
            for f in frames(s) {
                let mut epb = Vec::new();
                epb.extend(0u32.to_le_bytes());
                epb.extend(0u32.to_le_bytes());
                epb.extend(0u32.to_le_bytes());
                epb.extend((f.len() as u32).to_le_bytes());
                epb.extend((f.len() as u32).to_le_bytes());
                epb.extend(&f);
                d.extend(block(6, &epb));
            }
            d
        },
        drain_capture,
    );
    check_counts("pcapng", counts);
}

#[test]
fn the_undamaged_inputs_are_read_whole() {
    // The generators themselves are sound: without mutations nothing is rejected.
    let d = datagram(5, 48);
    let mut reader = RawAsterixReader::new(&d[..]);
    assert!(reader.by_ref().all(|b| b.is_ok()));
    assert_eq!(reader.bytes_skipped(), 0);
    let mut w = PcapWriter::new(Vec::new(), 1, false).expect("pcap");
    for f in frames(5) {
        w.write_packet(1_780_315_080_000_000_000, &f)
            .expect("packet");
    }
    assert!(!drain_capture(&w.into_inner()));
}
