//! The codec without outside help: hand-checked byte vectors (signed values, scaling),
//! malformed input rejected with the right error and offset, encoding refusals, and
//! round trips of random records of every category.

mod common;

use boresight_asterix::cat034::{message_type, Cat034Record, CollimationError, SitePosition};
use boresight_asterix::cat048::{CartesianPosition, FlightLevel, Mode3A, ModeSMb};
use boresight_asterix::cat062::{TrackPosition, TrackVelocity, WgsPosition};
use boresight_asterix::{
    decode_block, decode_datagram, encode_cat048_block, encode_datagram, Block, Cat048Record,
    Cat062Record, DecodeError, EncodeError, MeasuredPolar, RawItem, SacSic, TimeOfDay,
};
use common::{hex, unhex};
use rand::SeedableRng;
use std::f64::consts::PI;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// The example datagram of libasterix's README (north marker, sector crossing at 0°, a
/// CAT048 plot at 10 NM / 45° squawking 7777, sector crossing at 45°).
#[test]
fn libasterix_readme_datagram() {
    let bytes = unhex("220007c0010201220008d00102020030000c9801020a0020000fff220008d001020220");
    let (blocks, errors) = decode_datagram(&bytes);
    assert!(errors.is_empty(), "{errors:?}");
    assert_eq!(blocks.len(), 4);
    let Block::Cat034(nm) = &blocks[0] else {
        panic!("CAT034 first")
    };
    assert!(nm[0].is_north_marker());
    assert_eq!(nm[0].data_source, Some(SacSic::new(1, 2)));
    let Block::Cat048(plot) = &blocks[2] else {
        panic!("CAT048 third")
    };
    let p = plot[0].polar.expect("I048/040");
    assert!(close(p.rho_m(), 10.0 * 1852.0));
    assert!(close(p.theta_rad(), PI / 4.0));
    assert_eq!(
        plot[0].mode_3a.map(|m| m.code_octal()),
        Some("7777".to_string())
    );
    let Block::Cat034(sc) = &blocks[3] else {
        panic!("CAT034 last")
    };
    assert_eq!(sc[0].message_type, Some(message_type::SECTOR_CROSSING));
    assert!(close(sc[0].sector_azimuth_rad().unwrap(), PI / 4.0));
    // And we encode the same bytes from the typed records.
    assert_eq!(hex(&encode_datagram(&blocks).unwrap()), hex(&bytes));
}

#[test]
fn signed_and_scaled_cat048_fields() {
    let rec = Cat048Record {
        data_source: Some(SacSic::new(25, 7)),
        time_of_day: Some(TimeOfDay(86_399 * 128 + 127)),
        polar: Some(MeasuredPolar {
            rho: 1,
            theta: 0xC000,
        }),
        mode_3a: Some(Mode3A {
            v: true,
            g: false,
            l: true,
            code: 0o7700,
        }),
        flight_level: Some(FlightLevel {
            v: false,
            g: true,
            quarter_fl: -20,
        }),
        cartesian: Some(CartesianPosition { x: -128, y: 32767 }),
        mode_s_mb: Some(vec![ModeSMb {
            mb_data: 0x00AB_CDEF_0123_4567,
            bds1: 4,
            bds2: 0,
        }]),
        track_number: Some(4095),
        ..Default::default()
    };
    let bytes = encode_cat048_block(std::slice::from_ref(&rec)).unwrap();
    assert_eq!(
        hex(&bytes),
        concat!(
            "30",
            "0021", // CAT, LEN 33
            "dd",
            "38",                 // FSPEC: 010 140 - 040 070 090 - FX | - - 250 161 042 - -
            "1907",               // SAC SIC
            "a8bfff",             // 86399.9921875 s
            "0001c000",           // rho 1/256 NM, theta 270°
            "afc0",               // V, L, 7700
            "7fec",               // G, FL -5 (-20 quarters, 14-bit two's complement)
            "01abcdef0123456740", // one MB entry, BDS 4,0
            "0fff",               // track 4095
            "ff807fff"            // x -1 NM, y 255.99 NM
        )
    );
    let Block::Cat048(back) = decode_block(&bytes).unwrap() else {
        panic!("CAT048")
    };
    assert_eq!(back, vec![rec.clone()]);
    let fl = back[0].flight_level.unwrap();
    assert_eq!(fl.flight_level(), -5.0);
    assert!(close(fl.altitude_m(), -5.0 * 30.48));
    let c = back[0].cartesian.unwrap();
    assert!(close(c.x_m(), -1852.0));
    assert!(close(back[0].polar.unwrap().theta_rad(), 1.5 * PI));
    assert!(close(back[0].polar.unwrap().rho_m(), 1852.0 / 256.0));
    assert!(close(back[0].time_of_day_s().unwrap(), 86_399.992_187_5));
}

#[test]
fn signed_and_scaled_cat062_and_cat034_fields() {
    let rec = Cat062Record {
        data_source: Some(SacSic::new(1, 2)),
        wgs84: Some(WgsPosition {
            lat: 1 << 24,
            lon: -(1 << 23),
        }),
        cartesian: Some(TrackPosition {
            x: -1,
            y: -8_388_608,
        }),
        velocity: Some(TrackVelocity { vx: -4, vy: 1000 }),
        measured_flight_level: Some(-1),
        ..Default::default()
    };
    let bytes = Block::Cat062(vec![rec.clone()]).encode().unwrap();
    assert_eq!(
        hex(&bytes),
        concat!(
            "3e", "001c", "8f", "01", "20", // FSPEC: 010 105 100 185 | - | 136
            "0102", "01000000", "ff800000", // 90°, -45°
            "ffffff", "800000", // -0.5 m, -4194304 m
            "fffc", "03e8", // -1 m/s, 250 m/s
            "ffff"
        ) // I062/136 -0.25 FL
    );
    let Block::Cat062(back) = decode_block(&bytes).unwrap() else {
        panic!("CAT062")
    };
    assert_eq!(back[0], rec);
    let p = back[0].wgs84.unwrap();
    assert!(close(p.lat_deg(), 90.0) && close(p.lon_deg(), -45.0));
    assert!(close(back[0].cartesian.unwrap().x_m(), -0.5));
    assert!(close(back[0].cartesian.unwrap().y_m(), -4_194_304.0));
    assert!(close(back[0].velocity.unwrap().vx_mps(), -1.0));
    assert_eq!(back[0].measured_flight_level_fl(), Some(-0.25));

    let svc = Cat034Record {
        data_source: Some(SacSic::new(1, 2)),
        message_type: Some(message_type::NORTH_MARKER),
        site_position: SitePosition::from_deg(-33.5, 151.25, -12.0),
        collimation_error: Some(CollimationError {
            range: -128,
            azimuth: -1,
        }),
        ..Default::default()
    };
    let bytes = Block::Cat034(vec![svc.clone()]).encode().unwrap();
    let Block::Cat034(back) = decode_block(&bytes).unwrap() else {
        panic!("CAT034")
    };
    assert_eq!(back[0], svc);
    let s = back[0].site_position.unwrap();
    assert!((s.lat_rad().to_degrees() + 33.5).abs() < 180.0 / 8_388_608.0);
    assert!((s.lon_rad().to_degrees() - 151.25).abs() < 180.0 / 8_388_608.0);
    assert_eq!(s.height_m(), -12.0);
    let c = back[0].collimation_error.unwrap();
    assert!(close(c.range_m(), -1852.0));
    assert!(close(c.azimuth_rad(), -2.0 * PI / 16384.0));
}

#[test]
fn malformed_blocks_are_rejected_with_offsets() {
    use DecodeError::*;
    let cases: Vec<(&str, Vec<u8>, DecodeError)> = vec![
        (
            "header cut",
            vec![48, 0],
            Truncated {
                offset: 0,
                what: "block header",
                needed: 3,
                available: 2,
            },
        ),
        (
            "LEN below 3",
            vec![48, 0, 2],
            LengthTooSmall { offset: 0, len: 2 },
        ),
        (
            "LEN beyond data",
            vec![48, 0, 9, 0x80, 1],
            LengthExceedsData {
                offset: 0,
                len: 9,
                available: 5,
            },
        ),
        (
            "FSPEC off the end",
            vec![48, 0, 5, 0x81, 0x81],
            Truncated {
                offset: 5,
                what: "CAT048 FSPEC",
                needed: 1,
                available: 0,
            },
        ),
        (
            "FSPEC over 4 octets",
            vec![48, 0, 7, 1, 1, 1, 1],
            FspecOverflow {
                offset: 6,
                what: "CAT048 FSPEC",
                max_octets: 4,
            },
        ),
        (
            "item cut",
            vec![48, 0, 6, 0x10, 0x12, 0x34],
            Truncated {
                offset: 4,
                what: "I048/040",
                needed: 4,
                available: 2,
            },
        ),
        (
            "unknown category",
            vec![1, 0, 4, 0],
            UnknownCategory {
                offset: 0,
                category: 1,
            },
        ),
        (
            "CAT062 spare FRN 2",
            vec![62, 0, 4, 0x40],
            UndefinedItem {
                offset: 3,
                what: "CAT062 FSPEC",
                frn: 2,
            },
        ),
        (
            "SP length 0",
            vec![48, 0, 8, 1, 1, 1, 0x04, 0],
            BadExplicitLength {
                offset: 7,
                what: "I048/SP",
                len: 0,
            },
        ),
        (
            "compound spare subfield",
            vec![34, 0, 6, 0x04, 0x40, 0x00],
            UndefinedItem {
                offset: 4,
                what: "I034/050",
                frn: 2,
            },
        ),
    ];
    for (name, bytes, want) in cases {
        assert_eq!(decode_block(&bytes).unwrap_err(), want, "{name}");
        let (blocks, errors) = decode_datagram(&bytes);
        assert!(blocks.is_empty(), "{name}");
        assert_eq!(errors, vec![want], "{name}");
    }
    let mut trailing = vec![34, 0, 4, 0];
    trailing.push(7);
    assert_eq!(
        decode_block(&trailing).unwrap_err(),
        TrailingBytes {
            offset: 4,
            count: 1
        }
    );
}

#[test]
fn datagram_keeps_good_blocks_around_bad_ones() {
    let good = Block::Cat034(vec![Cat034Record {
        message_type: Some(1),
        ..Default::default()
    }])
    .encode()
    .unwrap();
    let bad_record = vec![48u8, 0, 6, 0x10, 0x12, 0x34]; // framing fine, record cut
    let unknown = vec![2u8, 0, 4, 0];
    let mut d = good.clone();
    d.extend(&bad_record);
    d.extend(&good);
    d.extend(&unknown);
    d.extend(&good);
    d.extend([48, 0, 200]); // framing broken: ends the datagram
    d.extend(&good);
    let (blocks, errors) = decode_datagram(&d);
    assert_eq!(blocks.len(), 3);
    let n = good.len();
    assert_eq!(errors.len(), 3);
    assert_eq!(
        errors[0].offset(),
        n + 4,
        "offsets count from the datagram start"
    );
    assert_eq!(errors[0].kind(), "truncated");
    assert_eq!(
        errors[1],
        DecodeError::UnknownCategory {
            offset: 2 * n + 6,
            category: 2
        }
    );
    assert!(matches!(
        errors[2],
        DecodeError::LengthExceedsData { len: 200, .. }
    ));
}

#[test]
fn encoding_refuses_what_does_not_fit() {
    let enc = |r: Cat048Record| encode_cat048_block(&[r]);
    let bad_code = Cat048Record {
        mode_3a: Some(Mode3A {
            code: 0o10000,
            ..Default::default()
        }),
        ..Default::default()
    };
    assert!(matches!(
        enc(bad_code),
        Err(EncodeError::OutOfRange {
            what: "I048/070 code",
            ..
        })
    ));
    let bad_fl = Cat048Record {
        flight_level: Some(FlightLevel {
            quarter_fl: 8192,
            ..Default::default()
        }),
        ..Default::default()
    };
    assert!(matches!(
        enc(bad_fl),
        Err(EncodeError::OutOfRange {
            min: -8192,
            max: 8191,
            ..
        })
    ));
    let typed_frn = Cat048Record {
        other: vec![RawItem {
            frn: 4,
            data: vec![0; 4],
        }],
        ..Default::default()
    };
    assert!(matches!(
        enc(typed_frn),
        Err(EncodeError::RawItemFrn { frn: 4, .. })
    ));
    let bad_raw = Cat048Record {
        other: vec![RawItem {
            frn: 15,
            data: vec![0; 3],
        }],
        ..Default::default()
    };
    assert!(matches!(
        enc(bad_raw),
        Err(EncodeError::BadRawItem {
            what: "I048/210",
            ..
        })
    ));
    let long_sp = Cat048Record {
        special_purpose: Some(vec![0; 255]),
        ..Default::default()
    };
    assert!(matches!(
        enc(long_sp),
        Err(EncodeError::ExplicitTooLong { .. })
    ));
    let many_mb = Cat048Record {
        mode_s_mb: Some(vec![ModeSMb::default(); 256]),
        ..Default::default()
    };
    assert!(matches!(
        enc(many_mb),
        Err(EncodeError::TooManyRepetitions { count: 256, .. })
    ));
    let big = vec![
        Cat048Record {
            special_purpose: Some(vec![0; 250]),
            ..Default::default()
        };
        300
    ];
    assert!(matches!(
        encode_cat048_block(&big),
        Err(EncodeError::BlockTooLong { .. })
    ));
    // A failed encode leaves the output untouched.
    let mut out = vec![9u8];
    assert!(Block::Cat048(big).encode_into(&mut out).is_err());
    assert_eq!(out, vec![9u8]);
}

#[test]
fn si_constructors_round_to_the_nearest_lsb() {
    let p = MeasuredPolar::from_si(100_000.0, -0.25 * PI).unwrap();
    assert_eq!(p.theta, 0xE000);
    assert!((p.rho_m() - 100_000.0).abs() <= 1852.0 / 512.0);
    assert_eq!(MeasuredPolar::from_si(0.0, 2.0 * PI).unwrap().theta, 0);
    assert!(MeasuredPolar::from_si(256.0 * 1852.0, 0.0).is_none());
    assert!(MeasuredPolar::from_si(f64::NAN, 0.0).is_none());
    assert!(MeasuredPolar::from_si(1.0, f64::INFINITY).is_none());
    assert_eq!(
        TrackVelocity::from_mps(-0.3, 1.0),
        Some(TrackVelocity { vx: -1, vy: 4 })
    );
    assert_eq!(
        TrackPosition::from_m(0.74, -0.76),
        Some(TrackPosition { x: 1, y: -2 })
    );
    assert!(TrackPosition::from_m(5.0e6, 0.0).is_none());
    assert!(WgsPosition::from_deg(f64::NAN, 0.0).is_none());
}

/// Random records of each category survive encode → decode unchanged, and the bytes
/// survive decode → encode unchanged.
#[test]
fn random_records_round_trip() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for cat in [34u8, 48, 62] {
        for _ in 0..700 {
            let blocks = common::gen::datagram(&mut rng, cat);
            let bytes = encode_datagram(&blocks).unwrap();
            let (back, errors) = decode_datagram(&bytes);
            assert!(errors.is_empty(), "CAT{cat:03}: {errors:?}");
            assert_eq!(back, blocks);
            assert_eq!(encode_datagram(&back).unwrap(), bytes);
        }
    }
}
