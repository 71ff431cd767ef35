//! Outside checks against PyPI `libasterix` 0.36.3 and its random generator `ast-tool-py`
//! (tests/python/asterix_libasterix.py; interpreter from BORESIGHT_PYTHON or
//! <workspace>/.venv, made by scripts/setup-python.sh):
//! (a) libasterix decodes what we encode, field by field;
//! (b) we decode what ast-tool-py generates (≥ 10 000 random valid records in all, 3 500 to
//!     4 000 per category; BORESIGHT_ASTERIX_RANDOM_RECORDS=N asks for N per category),
//!     every record decoded or rejected with a reason, none misread;
//! (c) the recorded captures give the same UDP datagrams as scapy and the same per-SAC/SIC
//!     record counts (and fields) as libasterix.
//! The three tests run in parallel threads, so their Python processes share both cores.

mod common;

use boresight_asterix::capture::{read_udp_datagrams, RawAsterixReader};
use boresight_asterix::{decode_datagram, encode_datagram, Block};
use common::{compare, flat_block, hex, scratch, unhex, Reference, Tally};
use rand::SeedableRng;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Category, ast-tool-py seed and records for (b): 11 000 in all. The pure-Python
/// generator and decoder cost 1 to 3.5 ms a record, so this keeps the suite near 20 s.
const RANDOM_RUNS: [(u8, u64, usize); 3] = [
    (34, 34_001, 4_000),
    (48, 48_001, 3_500),
    (62, 62_001, 3_500),
];

/// Compares our decoding of one datagram with libasterix's; returns (records compared,
/// records we rejected with their reasons, mismatches).
fn compare_datagram(
    ours: &(Vec<Block>, Vec<boresight_asterix::DecodeError>),
    theirs: &Value,
    exact_bytes: bool,
    tally: &mut Tally,
    rejected: &mut BTreeMap<String, usize>,
) -> Vec<String> {
    let mut bad = Vec::new();
    let empty = Vec::new();
    let their_blocks = theirs["blocks"].as_array().unwrap_or(&empty);
    // Re-frame ours block by block: decode_datagram drops failed blocks, so decode each
    // framed block again to align with libasterix's list.
    let data = unhex(theirs["data"].as_str().unwrap_or(""));
    let framed: Vec<_> = boresight_asterix::split_blocks(&data).collect();
    if framed.len() != their_blocks.len() {
        bad.push(format!(
            "{} blocks framed by us, {} by libasterix",
            framed.len(),
            their_blocks.len()
        ));
        return bad;
    }
    let _ = ours;
    for (raw, tb) in framed.iter().zip(their_blocks) {
        let their_recs = tb["records"].as_array();
        let ours = raw.as_ref().map_err(|e| e.clone()).and_then(|b| b.decode());
        match (ours, their_recs) {
            (Ok(block), Some(recs)) => {
                let flats = flat_block(&block);
                if flats.len() != recs.len() {
                    bad.push(format!(
                        "{} records ours, {} libasterix",
                        flats.len(),
                        recs.len()
                    ));
                    continue;
                }
                for ((flat, bytes), rec) in flats.iter().zip(recs) {
                    bad.extend(compare(flat, bytes, rec, exact_bytes, tally));
                }
            }
            (Err(e), Some(recs)) => {
                *rejected.entry(format!("{}: {}", e.kind(), e)).or_default() += recs.len();
            }
            (Ok(block), None) => bad.push(format!(
                "we decoded a block of {} records that libasterix rejects: {}",
                block.len(),
                tb["error"]
            )),
            (Err(_), None) => {}
        }
    }
    bad
}

fn report(what: &str, bad: &[String]) {
    if !bad.is_empty() {
        // One example per kind of mismatch (the text before the first digit-free colon).
        let mut kinds = BTreeMap::new();
        for b in bad {
            let kind: String = b
                .split(':')
                .next()
                .unwrap_or("")
                .chars()
                .filter(|c| !c.is_ascii_digit())
                .collect();
            kinds.entry(kind).or_insert(b);
        }
        let shown: Vec<_> = kinds.values().take(40).collect();
        panic!("{what}: {} mismatches, first: {shown:#?}", bad.len());
    }
}

#[test]
fn libasterix_decodes_what_we_encode() {
    let dir = scratch("encode");
    let input = dir.join("ours.hex");
    let output = dir.join("libasterix.jsonl");
    let mut rng = rand::rngs::StdRng::seed_from_u64(202_406);
    let mut lines = String::new();
    let mut datagrams = Vec::new();
    for cat in [34u8, 48, 62] {
        for _ in 0..350 {
            let blocks = common::gen::datagram(&mut rng, cat);
            let bytes = encode_datagram(&blocks).expect("random records encode");
            lines.push_str(&hex(&bytes));
            lines.push('\n');
            datagrams.push(blocks);
        }
    }
    std::fs::write(&input, lines).expect("write datagrams");
    let theirs = Reference::start("decode", &output, &["decode", input.to_str().unwrap()]).finish();
    assert_eq!(theirs.len(), datagrams.len());
    let mut tally = Tally::default();
    let mut bad = Vec::new();
    let mut by_cat = BTreeMap::<u8, usize>::new();
    for (blocks, t) in datagrams.iter().zip(&theirs) {
        let their_blocks = t["blocks"].as_array().expect("blocks");
        assert_eq!(blocks.len(), their_blocks.len());
        for (b, tb) in blocks.iter().zip(their_blocks) {
            let Some(recs) = tb["records"].as_array() else {
                bad.push(format!(
                    "libasterix rejects our CAT{:03} block: {}",
                    b.category(),
                    tb["error"]
                ));
                continue;
            };
            *by_cat.entry(b.category()).or_default() += recs.len();
            let flats = flat_block(b);
            assert_eq!(flats.len(), recs.len());
            for ((flat, bytes), rec) in flats.iter().zip(recs) {
                bad.extend(compare(flat, bytes, rec, true, &mut tally));
            }
        }
    }
    eprintln!(
        "(a) libasterix decoded our {} records {by_cat:?}: {} raw fields, {} SI values, {} texts compared",
        tally.records, tally.fields, tally.si_values, tally.texts
    );
    report("(a) libasterix decoding of our encoding", &bad);
    assert!(by_cat.values().all(|&n| n >= 1000));
}

#[test]
fn we_decode_what_libasterix_encodes() {
    let dir = scratch("random");
    let per_cat: Option<usize> = std::env::var("BORESIGHT_ASTERIX_RANDOM_RECORDS")
        .ok()
        .and_then(|v| v.parse().ok());
    let runs: Vec<_> = RANDOM_RUNS
        .iter()
        .map(|&(cat, seed, count)| {
            let count = per_cat.unwrap_or(count);
            let out = dir.join(format!("random{cat}.jsonl"));
            let what = format!("ast-tool-py random CAT{cat:03}");
            let args = [
                "random",
                &cat.to_string(),
                &seed.to_string(),
                &count.to_string(),
            ];
            (cat, count, Reference::start(&what, &out, &args))
        })
        .collect();
    let mut all_bad = Vec::new();
    let mut grand_total = 0;
    for (cat, count, run) in runs {
        let theirs = run.finish();
        let mut tally = Tally::default();
        let mut rejected = BTreeMap::new();
        let mut total = 0usize;
        for t in &theirs {
            let data = unhex(t["data"].as_str().expect("data"));
            total += t["blocks"]
                .as_array()
                .map(|bs| {
                    bs.iter()
                        .filter_map(|b| b["records"].as_array())
                        .map(Vec::len)
                        .sum::<usize>()
                })
                .unwrap_or(0);
            let ours = decode_datagram(&data);
            let bad = compare_datagram(&ours, t, true, &mut tally, &mut rejected);
            all_bad.extend(bad.into_iter().map(|b| format!("CAT{cat:03} {b}")));
        }
        let n_rejected: usize = rejected.values().sum();
        eprintln!(
            "(b) CAT{cat:03}: {total} ast-tool-py records in {} datagrams: {} decoded and compared \
             ({} raw fields, {} SI values, {} texts), {n_rejected} rejected {rejected:?}",
            theirs.len(),
            tally.records,
            tally.fields,
            tally.si_values,
            tally.texts
        );
        assert!(total >= count);
        grand_total += total;
        assert_eq!(
            tally.records + n_rejected,
            total,
            "every record decoded or rejected"
        );
        // All generated records are valid: none may be rejected.
        assert_eq!(
            n_rejected, 0,
            "CAT{cat:03} valid records rejected: {rejected:?}"
        );
    }
    assert!(grand_total >= 10_000, "{grand_total} records");
    report("(b) our decoding of ast-tool-py records", &all_bad);
}

#[test]
fn recorded_captures_match_libasterix() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let files = ["sample.pcap", "example-asterix.pcapng", "cat062_sample.bin"];
    let dir = scratch("captures");
    let out = dir.join("captures.jsonl");
    let mut args = vec!["capture".to_string()];
    args.extend(
        files
            .iter()
            .map(|f| data.join(f).to_str().unwrap().to_string()),
    );
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let theirs = Reference::start("capture", &out, &args).finish();

    let mut bad = Vec::new();
    let mut tally = Tally::default();
    let mut rejected = BTreeMap::new();
    // (file, cat, sac, sic) -> records, ours and libasterix's.
    let mut ours_count = BTreeMap::<(String, u8, u8, u8), usize>::new();
    let mut their_count = BTreeMap::<(String, u8, u8, u8), usize>::new();
    for file in files {
        let path = data.join(file);
        let payloads: Vec<(Option<i64>, String, String, Vec<u8>)> = if file.ends_with(".bin") {
            let bytes: Vec<u8> = RawAsterixReader::new(std::fs::File::open(&path).expect("open"))
                .flat_map(|b| b.expect("raw block").data)
                .collect();
            vec![(None, String::new(), String::new(), bytes)]
        } else {
            read_udp_datagrams(&path)
                .expect("open capture")
                .map(|d| d.expect("IPv4/UDP only in these captures"))
                .map(|d| (d.t_ns, d.src.to_string(), d.dst.to_string(), d.payload))
                .collect()
        };
        let mine: Vec<&Value> = theirs.iter().filter(|t| t["file"] == file).collect();
        assert_eq!(
            payloads.len(),
            mine.len(),
            "{file}: datagrams, ours vs scapy"
        );
        for ((t_ns, src, dst, payload), t) in payloads.iter().zip(&mine) {
            assert_eq!(
                hex(payload),
                t["data"].as_str().unwrap_or(""),
                "{file}: payload"
            );
            if let Some(t_ns) = t_ns {
                // scapy's timestamp is a float of seconds: compare to the microsecond.
                let theirs_ns = t["t_ns"].as_i64().unwrap_or(0);
                assert!(
                    (t_ns - theirs_ns).abs() < 1000,
                    "{file}: time {t_ns} vs {theirs_ns}"
                );
                assert_eq!(src, t["src"].as_str().unwrap_or(""), "{file}: source");
                assert_eq!(dst, t["dst"].as_str().unwrap_or(""), "{file}: destination");
            }
            let decoded = decode_datagram(payload);
            for b in &decoded.0 {
                let sacsic = |s: Option<boresight_asterix::SacSic>| {
                    s.map(|s| (s.sac, s.sic)).unwrap_or((0, 0))
                };
                let keys: Vec<(u8, u8)> = match b {
                    Block::Cat034(rs) => rs.iter().map(|r| sacsic(r.data_source)).collect(),
                    Block::Cat048(rs) => rs.iter().map(|r| sacsic(r.data_source)).collect(),
                    Block::Cat062(rs) => rs.iter().map(|r| sacsic(r.data_source)).collect(),
                };
                for (sac, sic) in keys {
                    *ours_count
                        .entry((file.to_string(), b.category(), sac, sic))
                        .or_default() += 1;
                }
            }
            for tb in t["blocks"].as_array().into_iter().flatten() {
                for rec in tb["records"].as_array().into_iter().flatten() {
                    let node = |k: &str| rec["nodes"][k].as_u64().unwrap_or(0) as u8;
                    let cat = tb["cat"].as_u64().unwrap_or(0) as u8;
                    *their_count
                        .entry((file.to_string(), cat, node("010.SAC"), node("010.SIC")))
                        .or_default() += 1;
                }
            }
            // Field by field too (spare bits may be set in real data, so bytes may differ).
            bad.extend(compare_datagram(
                &decoded,
                t,
                false,
                &mut tally,
                &mut rejected,
            ));
        }
    }
    eprintln!("(c) per file, category, SAC, SIC: ours {ours_count:?}");
    eprintln!("(c) libasterix: {their_count:?}");
    eprintln!(
        "(c) {} records compared field by field ({} raw fields, {} SI values), {} re-encode to \
         the same bytes (the others have a non-minimal FSPEC or set spare bits), rejected by us \
         {rejected:?}",
        tally.records, tally.fields, tally.si_values, tally.same_bytes
    );
    assert_eq!(ours_count, their_count, "per-SAC/SIC record counts");
    assert!(
        rejected.is_empty(),
        "records libasterix decodes and we reject: {rejected:?}"
    );
    report("(c) captures", &bad);
}
