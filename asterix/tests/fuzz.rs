//! Malformed input never panics: random bytes, random bytes behind a valid block header,
//! and mutated valid datagrams (bit flips, cuts, inserted and deleted bytes) go through the
//! decoders; capture readers get the same treatment. Whatever decodes must re-encode and
//! decode to the same records. Case counts are fixed, so the run time is bounded.

mod common;

use boresight_asterix::capture::{
    CaptureReader, PcapReader, PcapngReader, RawAsterixReader, UdpDatagrams,
};
use boresight_asterix::{decode_block, decode_datagram, encode_datagram};
use proptest::collection::vec;
use proptest::prelude::*;
use rand::SeedableRng;

fn check(bytes: &[u8]) {
    let (blocks, errors) = decode_datagram(bytes);
    for e in &errors {
        assert!(
            e.offset() <= bytes.len(),
            "offset {} beyond {} bytes: {e}",
            e.offset(),
            bytes.len()
        );
        assert!(!e.to_string().is_empty());
    }
    for b in &blocks {
        let enc = b.encode().expect("a decoded block re-encodes");
        assert_eq!(&decode_block(&enc).expect("re-encoded block decodes"), b);
    }
    let _ = decode_block(bytes);
}

fn mutate(mut d: Vec<u8>, muts: &[(u16, u8, u8)]) -> Vec<u8> {
    for &(pos, val, op) in muts {
        if d.is_empty() {
            break;
        }
        let at = usize::from(pos) % d.len();
        match op {
            0 => d[at] ^= 1 << (val % 8),
            1 => d.truncate(at),
            2 => d.insert(at, val),
            _ => {
                d.remove(at);
            }
        }
    }
    d
}

fn drain<I: Iterator>(it: I) -> usize {
    it.take(100_000).count()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes(bytes in vec(any::<u8>(), 0..600)) {
        check(&bytes);
    }

    #[test]
    fn random_bytes_of_concatenated_headers(parts in vec((prop::sample::select(vec![34u8, 48, 62, 1]), vec(any::<u8>(), 0..60)), 1..6)) {
        // Several well-framed blocks of random content in one datagram.
        let mut d = Vec::new();
        for (cat, body) in parts {
            d.extend([cat, 0, 0]);
            let at = d.len() - 2;
            d.extend(&body);
            let n = (body.len() + 3) as u16;
            d[at..at + 2].copy_from_slice(&n.to_be_bytes());
        }
        check(&d);
    }

    #[test]
    fn random_records_behind_a_valid_header(cat in prop::sample::select(vec![34u8, 48, 62]), body in vec(any::<u8>(), 0..400)) {
        let mut d = vec![cat, 0, 0];
        d.extend(&body);
        let n = d.len() as u16;
        d[1..3].copy_from_slice(&n.to_be_bytes());
        check(&d);
    }

    #[test]
    fn mutated_valid_datagrams(
        seed in any::<u64>(),
        cat in prop::sample::select(vec![34u8, 48, 62]),
        muts in vec((any::<u16>(), any::<u8>(), 0u8..4), 1..6),
    ) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let blocks = common::gen::datagram(&mut rng, cat);
        let d = encode_datagram(&blocks).expect("random records encode");
        check(&mutate(d, &muts));
    }

    #[test]
    fn capture_readers(kind in 0u8..3, body in vec(any::<u8>(), 0..800)) {
        let mut d: Vec<u8> = match kind {
            0 => vec![0xD4, 0xC3, 0xB2, 0xA1, 2, 0, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xFF, 0xFF, 0, 0, 1, 0, 0, 0],
            1 => {
                let mut shb = vec![0x0A, 0x0D, 0x0D, 0x0A, 28, 0, 0, 0, 0x4D, 0x3C, 0x2B, 0x1A, 1, 0, 0, 0];
                shb.extend([0xFF; 8]);
                shb.extend([28, 0, 0, 0]);
                shb
            }
            _ => Vec::new(),
        };
        d.extend(&body);
        if let Ok(r) = CaptureReader::new(&d[..]) {
            drain(UdpDatagrams::new(r));
        }
        if let Ok(r) = PcapReader::new(&d[..]) {
            drain(r);
        }
        if let Ok(r) = PcapngReader::new(&d[..]) {
            drain(r);
        }
        drain(RawAsterixReader::new(&d[..]));
    }
}
