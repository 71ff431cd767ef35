//! Our CAT062 (fused tracks) and CAT048 (plots) against a second outside decoder:
//! Wireshark's ASTERIX dissector (`tshark`, Debian's package; scripts/test.sh installs it).
//! The test writes a pcap of UDP datagrams to port 8600 (the dissector's default ASTERIX
//! port) and compares tshark's decoding field by field with what was encoded.
//!
//! Without tshark the test fails with the command that installs it: it never skips silently.

use boresight_asterix::capture::{udp_ethernet_frame, PcapWriter};
use boresight_asterix::cat048::{FlightLevel, Mode3A};
use boresight_asterix::mapping::{cat062_from_target, time_of_day_from_utc_ns};
use boresight_asterix::{encode_datagram, Block, Callsign, Cat048Record, MeasuredPolar, SacSic};
use boresight_geo::{Geodetic, Stereographic};
use boresight_wire::{Target, TargetStatus};
use std::net::{Ipv4Addr, SocketAddrV4};
use std::process::Command;

mod common;

/// The dissector's default UDP port for ASTERIX.
const ASTERIX_PORT: u16 = 8600;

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

/// Writes one datagram per payload to a pcap, to udp/8600.
fn write_pcap(path: &std::path::Path, payloads: &[Vec<u8>]) {
    let file = std::fs::File::create(path).expect("create pcap");
    let mut w = PcapWriter::new(std::io::BufWriter::new(file), 1, false).expect("pcap header");
    let src = SocketAddrV4::new(Ipv4Addr::new(10, 0, 0, 1), 40_000);
    let dst = SocketAddrV4::new(Ipv4Addr::new(239, 255, 0, 62), ASTERIX_PORT);
    for (i, p) in payloads.iter().enumerate() {
        let frame = udp_ethernet_frame(src, dst, p, None);
        w.write_packet(1_700_000_000_000_000_000 + i as i64 * 1_000_000, &frame)
            .expect("packet");
    }
    use std::io::Write;
    w.into_inner().flush().expect("flush");
}

/// tshark's decoding: one row per packet, the fields in `fields` order.
fn decode(path: &std::path::Path, fields: &[&str]) -> Vec<Vec<String>> {
    let mut cmd = Command::new(tshark());
    cmd.args(["-r", path.to_str().expect("path"), "-d"])
        .arg(format!("udp.port=={ASTERIX_PORT},asterix"))
        .args(["-T", "fields", "-E", "separator=|", "-E", "occurrence=f"]);
    for f in fields {
        cmd.args(["-e", f]);
    }
    let out = cmd.output().expect("run tshark");
    assert!(
        out.status.success(),
        "tshark: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| l.split('|').map(str::to_string).collect())
        .collect()
}

fn num(s: &str) -> f64 {
    s.trim()
        .parse()
        .unwrap_or_else(|_| panic!("not a number: {s:?}"))
}

/// tshark shows numbers as decimal or 0x-hex.
fn int(s: &str) -> u64 {
    let s = s.trim();
    match s.strip_prefix("0x") {
        Some(h) => u64::from_str_radix(h, 16).unwrap_or_else(|_| panic!("not hex: {s:?}")),
        None => s
            .parse()
            .unwrap_or_else(|_| panic!("not an integer: {s:?}")),
    }
}

fn targets() -> Vec<Target> {
    // Deterministic: a spread of positions, speeds, codes, statuses and contributors.
    (0..40u64)
        .map(|i| {
            let f = i as f64;
            Target {
                track_id: 100 + i * 37,
                time_utc_ns: 1_781_000_000_000_000_000 + i as i64 * 250_000_000,
                x_m: -150_000.0 + f * 7_321.5,
                y_m: 120_000.0 - f * 5_003.25,
                vx_mps: -240.0 + f * 11.75,
                vy_mps: 180.0 - f * 9.5,
                altitude_m: if i % 5 == 4 {
                    f64::NAN
                } else {
                    (100 + i * 10) as f64 * 100.0 * 0.3048
                },
                radar_mask: [1, 3, 7, 4][i as usize % 4],
                mode_s_address: if i % 3 == 0 { 0 } else { 0x3C_6500 + i as u32 },
                mode_3a: if i % 4 == 1 {
                    0
                } else {
                    Target::MODE_3A_PRESENT | ((i as u16 * 0o123) & 0o7777)
                },
                status: [
                    TargetStatus::Tentative,
                    TargetStatus::Confirmed,
                    TargetStatus::Deleted,
                ][i as usize % 3] as u8,
                ..Target::default()
            }
        })
        .collect()
}

#[test]
fn tshark_decodes_our_cat062_item_by_item() {
    let dir = common::scratch("tshark062");
    let plane = Stereographic::new(Geodetic::from_degrees(48.35, 11.78, 0.0));
    let targets = targets();
    let records: Vec<_> = targets
        .iter()
        .map(|t| {
            cat062_from_target(
                t,
                25,
                100,
                1,
                &plane,
                time_of_day_from_utc_ns(t.time_utc_ns),
            )
            .expect("representable")
        })
        .collect();
    let payloads: Vec<Vec<u8>> = records
        .iter()
        .map(|r| encode_datagram(&[Block::Cat062(vec![r.clone()])]).expect("encode"))
        .collect();
    let pcap = dir.join("cat062.pcap");
    write_pcap(&pcap, &payloads);
    let fields = [
        "asterix.062_010_SAC",
        "asterix.062_010_SIC",
        "asterix.062_040_VALUE",
        "asterix.062_100_X",
        "asterix.062_100_Y",
        "asterix.062_185_VX",
        "asterix.062_185_VY",
        "asterix.062_105_LAT",
        "asterix.062_105_LON",
        "asterix.062_080_MON",
        "asterix.062_080_CNF",
        "asterix.062_080_TSE",
        "asterix.062_060_MODE3A",
        "asterix.062_136_VALUE",
        "asterix.062_380_ADR_VALUE",
    ];
    let rows = decode(&pcap, &fields);
    assert_eq!(rows.len(), targets.len(), "one decoded packet per datagram");
    for ((t, rec), row) in targets.iter().zip(&records).zip(&rows) {
        let ctx = format!("track {}: {row:?}", t.track_id);
        assert_eq!(row.len(), fields.len(), "{ctx}");
        assert_eq!((int(&row[0]), int(&row[1])), (25, 100), "{ctx}");
        assert_eq!(int(&row[2]), t.track_id % 65_536, "{ctx}");
        // I062/100: 0.5 m LSB; I062/185: 0.25 m/s.
        assert!((num(&row[3]) - t.x_m).abs() <= 0.25 + 1e-9, "{ctx}");
        assert!((num(&row[4]) - t.y_m).abs() <= 0.25 + 1e-9, "{ctx}");
        assert!((num(&row[5]) - t.vx_mps).abs() <= 0.125 + 1e-9, "{ctx}");
        assert!((num(&row[6]) - t.vy_mps).abs() <= 0.125 + 1e-9, "{ctx}");
        let w = rec.wgs84.expect("I062/105");
        assert!((num(&row[7]) - w.lat_deg()).abs() < 1e-6, "{ctx}");
        assert!((num(&row[8]) - w.lon_deg()).abs() < 1e-6, "{ctx}");
        // MON = 1: mono-sensor (one radar contributed).
        assert_eq!(int(&row[9]) == 1, t.radar_mask.count_ones() == 1, "{ctx}");
        let status = t.status().expect("status");
        assert_eq!(
            int(&row[10]) == 1,
            status == TargetStatus::Tentative,
            "{ctx}"
        );
        let tse = !row[11].trim().is_empty() && int(&row[11]) == 1;
        assert_eq!(tse, status == TargetStatus::Deleted, "{ctx}");
        match t.mode_3a_code() {
            // `-T fields` gives the 12-bit code's value (the display shows it in octal).
            Some(code) => assert_eq!(int(&row[12]), u64::from(code), "{ctx}"),
            None => assert!(row[12].trim().is_empty(), "{ctx}"),
        }
        if t.altitude_m.is_nan() {
            assert!(row[13].trim().is_empty(), "{ctx}");
        } else {
            let fl = t.altitude_m / 0.3048 / 100.0;
            assert!((num(&row[13]) - fl).abs() <= 0.125 + 1e-9, "{ctx}");
        }
        if t.mode_s_address == 0 {
            assert!(row[14].trim().is_empty(), "{ctx}");
        } else {
            assert_eq!(int(&row[14]), u64::from(t.mode_s_address), "{ctx}");
        }
    }
}

/// Targets with what v3 added: callsign, update times, the newest plot's measured report.
fn targets_v3() -> Vec<Target> {
    let callsigns = [*b"DLH4AB  ", *b"AFR1234 ", [0; 8], *b"EZY77QX "];
    targets()
        .into_iter()
        .enumerate()
        .map(|(i, t)| {
            let k = i as i64;
            let typ = [1u8, 2, 3, 5, 7, 0][i % 6];
            Target {
                callsign: callsigns[i % callsigns.len()],
                // Ages: 0.25 s steps, one beyond the 63.75 s the item can carry.
                started_utc_ns: t.time_utc_ns - (1 + k * 3) * 1_750_000_000,
                last_psr_utc_ns: if i % 3 == 1 {
                    0
                } else {
                    t.time_utc_ns - k * 250_000_000
                },
                last_ssr_utc_ns: t.time_utc_ns - k * 500_000_000,
                last_mode_s_utc_ns: if i % 2 == 0 {
                    0
                } else {
                    t.time_utc_ns - 4_000_000_000
                },
                measured_flags: typ
                    | Target::MEASURED_POSITION
                    | if i % 4 != 3 {
                        Target::MEASURED_FLIGHT_LEVEL
                    } else {
                        0
                    }
                    | if i % 5 != 2 {
                        Target::MEASURED_DATA_SOURCE
                    } else {
                        0
                    }
                    | if i % 7 == 0 {
                        Target::MEASURED_SIMULATED
                    } else {
                        0
                    },
                measured_slant_range_m: 15_000.0 + i as f64 * 8_123.0,
                measured_azimuth_rad: (i as f64 * 23.7).to_radians(),
                measured_flight_level_qfl: 300 + i as i16 * 41 - 200,
                measured_mode_3a: if i % 4 == 2 {
                    0
                } else {
                    Target::MODE_3A_PRESENT | ((i as u16 * 0o321) & 0o7777)
                },
                measured_data_source: 25 << 8 | (i as u16 % 4 + 1),
                recent_detections: (i % 8) as u8,
                ..t
            }
        })
        .collect()
}

#[test]
fn tshark_decodes_our_cat062_identification_ages_and_measured_information() {
    let dir = common::scratch("tshark062v3");
    let plane = Stereographic::new(Geodetic::from_degrees(48.35, 11.78, 0.0));
    let targets = targets_v3();
    let payloads: Vec<Vec<u8>> = targets
        .iter()
        .map(|t| {
            let rec = cat062_from_target(
                t,
                25,
                100,
                1,
                &plane,
                time_of_day_from_utc_ns(t.time_utc_ns),
            )
            .expect("representable");
            encode_datagram(&[Block::Cat062(vec![rec])]).expect("encode")
        })
        .collect();
    let pcap = dir.join("cat062v3.pcap");
    write_pcap(&pcap, &payloads);
    let fields = [
        "asterix.062_245_STI",
        "asterix.062_245_CHR",
        "asterix.062_290_TRK_VALUE",
        "asterix.062_290_PSR_VALUE",
        "asterix.062_290_SSR_VALUE",
        "asterix.062_290_MDS_VALUE",
        "asterix.062_340_SID_SAC",
        "asterix.062_340_SID_SIC",
        "asterix.062_340_POS_RHO",
        "asterix.062_340_POS_THETA",
        "asterix.062_340_MDC_LMC",
        "asterix.062_340_MDA_MODE3A",
        "asterix.062_340_TYP_TYP",
        "asterix.062_340_TYP_SIM",
        "asterix.062_340_MDC_V",
        "asterix.062_340_MDA_V",
        "asterix.062_080_PSR",
        "asterix.062_080_SSR",
        "asterix.062_080_MDS",
        "asterix.062_080_ADS",
        "asterix.062_080_MON",
    ];
    let rows = decode(&pcap, &fields);
    assert_eq!(rows.len(), targets.len(), "one decoded packet per datagram");
    let empty = |s: &str| s.trim().is_empty();
    for (t, row) in targets.iter().zip(&rows) {
        let ctx = format!("track {}: {row:?}", t.track_id);
        assert_eq!(row.len(), fields.len(), "{ctx}");
        match t.callsign_text() {
            Some(c) => {
                assert_eq!(int(&row[0]), 0, "{ctx}: STI 0, downlinked");
                assert_eq!(row[1].trim(), c, "{ctx}");
            }
            None => assert!(empty(&row[0]) && empty(&row[1]), "{ctx}"),
        }
        let age = |at: i64| {
            (at != 0).then(|| {
                ((t.time_utc_ns - at) as f64 * 1e-9 / 0.25)
                    .round()
                    .min(255.0)
                    * 0.25
            })
        };
        for (col, at) in [
            (2, t.started_utc_ns),
            (3, t.last_psr_utc_ns),
            (4, t.last_ssr_utc_ns),
            (5, t.last_mode_s_utc_ns),
        ] {
            match age(at) {
                Some(a) => assert!((num(&row[col]) - a).abs() < 1e-9, "{ctx}: {}", fields[col]),
                None => assert!(empty(&row[col]), "{ctx}: {}", fields[col]),
            }
        }
        let f = t.measured_flags;
        if f & Target::MEASURED_DATA_SOURCE != 0 {
            let [sac, sic] = t.measured_data_source.to_be_bytes();
            assert_eq!(
                (int(&row[6]), int(&row[7])),
                (u64::from(sac), u64::from(sic)),
                "{ctx}"
            );
        } else {
            assert!(empty(&row[6]) && empty(&row[7]), "{ctx}");
        }
        // POS: RHO in NM (1/256 NM), THETA in degrees (360/2^16 °), to half an LSB.
        let rho_nm = t.measured_slant_range_m / 1852.0;
        assert!((num(&row[8]) - rho_nm).abs() <= 0.5 / 256.0 + 1e-9, "{ctx}");
        let theta_deg = t.measured_azimuth_rad.to_degrees().rem_euclid(360.0);
        assert!(
            (num(&row[9]) - theta_deg).abs() <= 0.5 * 360.0 / 65_536.0 + 1e-9,
            "{ctx}"
        );
        if f & Target::MEASURED_FLIGHT_LEVEL != 0 {
            let fl = f64::from(t.measured_flight_level_qfl) / 4.0;
            assert!((num(&row[10]) - fl).abs() < 1e-9, "{ctx}");
            assert_eq!(int(&row[14]), 0, "{ctx}: MDC validated");
        } else {
            assert!(empty(&row[10]), "{ctx}");
        }
        if t.measured_mode_3a & Target::MODE_3A_PRESENT != 0 {
            assert_eq!(
                int(&row[11]),
                u64::from(t.measured_mode_3a & 0o7777),
                "{ctx}"
            );
            assert_eq!(int(&row[15]), 0, "{ctx}: MDA validated");
        } else {
            assert!(empty(&row[11]), "{ctx}");
        }
        match f & Target::MEASURED_TYP_MASK {
            0 => assert!(empty(&row[12]), "{ctx}"),
            typ => {
                assert_eq!(int(&row[12]), u64::from(typ), "{ctx}");
                assert_eq!(
                    int(&row[13]) == 1,
                    f & Target::MEASURED_SIMULATED != 0,
                    "{ctx}"
                );
            }
        }
        // I062/080: the kinds of detection that did not update the track within its scan
        // period are set (ADS always: no ADS-B), MON for a one-radar track.
        for (col, bit) in [
            (16, Target::RECENT_PSR),
            (17, Target::RECENT_SSR),
            (18, Target::RECENT_MODE_S),
        ] {
            assert_eq!(
                int(&row[col]) == 1,
                t.recent_detections & bit == 0,
                "{ctx}: {}",
                fields[col]
            );
        }
        assert_eq!(int(&row[19]), 1, "{ctx}: ADS");
        assert_eq!(
            int(&row[20]) == 1,
            t.radar_mask.count_ones() <= 1,
            "{ctx}: MON"
        );
    }
}

#[test]
fn tshark_decodes_our_cat048_item_by_item() {
    let dir = common::scratch("tshark048");
    let callsigns = ["DLH4AB", "AFR1234", "BAW9", "EZY77QX"];
    let records: Vec<Cat048Record> = (0..24u32)
        .map(|i| Cat048Record {
            data_source: Some(SacSic::new(25, 3)),
            time_of_day: Some(time_of_day_from_utc_ns(
                1_781_000_000_000_000_000 + i64::from(i) * 1_000_000_000,
            )),
            polar: MeasuredPolar::from_si(
                20_000.0 + f64::from(i) * 9_876.5,
                (f64::from(i) * 14.9).to_radians(),
            ),
            mode_3a: Some(Mode3A {
                code: (i as u16 * 0o271) & 0o7777,
                ..Mode3A::default()
            }),
            flight_level: Some(FlightLevel {
                v: false,
                g: false,
                quarter_fl: (i as i16) * 37 + 400,
            }),
            aircraft_address: Some(0x4B_0000 + i),
            aircraft_id: Some(
                Callsign::from_text(callsigns[i as usize % callsigns.len()]).expect("callsign"),
            ),
            ..Cat048Record::default()
        })
        .collect();
    let payloads: Vec<Vec<u8>> = records
        .iter()
        .map(|r| encode_datagram(&[Block::Cat048(vec![r.clone()])]).expect("encode"))
        .collect();
    let pcap = dir.join("cat048.pcap");
    write_pcap(&pcap, &payloads);
    let fields = [
        "asterix.048_010_SAC",
        "asterix.048_010_SIC",
        "asterix.048_040_RHO",
        "asterix.048_040_THETA",
        "asterix.048_070_MODE3A",
        "asterix.048_090_FL",
        "asterix.048_220_VALUE",
        "asterix.048_240_VALUE",
    ];
    let rows = decode(&pcap, &fields);
    assert_eq!(rows.len(), records.len());
    for (rec, row) in records.iter().zip(&rows) {
        let ctx = format!("{row:?}");
        assert_eq!((int(&row[0]), int(&row[1])), (25, 3), "{ctx}");
        let p = rec.polar.expect("I048/040");
        // RHO in NM (1/256 NM LSB), THETA in degrees (360/2^16 LSB).
        assert!(
            (num(&row[2]) - f64::from(p.rho) / 256.0).abs() < 1e-6,
            "{ctx}"
        );
        assert!(
            (num(&row[3]) - f64::from(p.theta) * 360.0 / 65_536.0).abs() < 1e-6,
            "{ctx}"
        );
        let code = rec.mode_3a.expect("I048/070").code;
        assert_eq!(int(&row[4]), u64::from(code), "{ctx}");
        let fl = f64::from(rec.flight_level.expect("I048/090").quarter_fl) / 4.0;
        assert!((num(&row[5]) - fl).abs() < 1e-9, "{ctx}");
        assert_eq!(
            int(&row[6]),
            u64::from(rec.aircraft_address.expect("220")),
            "{ctx}"
        );
        let id = rec.aircraft_id.expect("I048/240").text();
        assert_eq!(row[7].trim(), id.trim(), "{ctx}");
    }
}
