//! boresight_asterix::mapping: Plot → CAT048 → bytes → CAT048 → Plot within the ASTERIX
//! LSB (across midnight), the rejections with their reasons, the recorded captures' CAT048
//! records as plots, CAT034 sector messages, and Target → CAT062 → bytes → values.

use boresight_asterix::cat048::{FlightLevel, Mode3A, ReportDescriptor};
use boresight_asterix::mapping::{
    cat034_sector_message, cat048_from_plot, cat062_from_target, plot_from_cat048,
    plot_from_cat048_at, time_of_day_from_utc_ns, MappingError, ServiceMessage,
    TRACK_NUMBER_MODULUS,
};
use boresight_asterix::{
    capture::read_udp_datagrams, decode_datagram, encode_datagram, utc_midnight_ns, Block,
    Cat048Record, TimeOfDay, TimeOfDayResolver, NM_M, TOD_LSB_NS,
};
use boresight_geo::{Geodetic, PlaneXy, Stereographic};
use boresight_wire::{Plot, PlotFlags, Target, TargetStatus};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::Path;

const RANGE_LSB_M: f64 = NM_M / 256.0;
const AZIMUTH_LSB_RAD: f64 = TAU / 65536.0;

fn random_plot(r: &mut impl Rng, t_ns: i64, seq: u64) -> Plot {
    let mut flags = 0;
    for f in [
        PlotFlags::PSR,
        PlotFlags::SSR,
        PlotFlags::MODE_S_VALID,
        PlotFlags::MODE_3A_VALID,
        PlotFlags::FLIGHT_LEVEL_VALID,
        PlotFlags::TRACK_NUMBER_VALID,
        PlotFlags::CALLSIGN_VALID,
    ] {
        if r.random_bool(0.7) {
            flags |= f;
        }
    }
    let has = |f: u32| flags & f != 0;
    Plot {
        measured_utc_ns: t_ns,
        sequence: seq,
        // ρ from one LSB to just under 256 NM.
        slant_range_m: r.random_range(RANGE_LSB_M..255.99 * NM_M),
        azimuth_rad: r.random_range(0.0..TAU),
        radar_id: 7,
        flight_level_qfl: if has(PlotFlags::FLIGHT_LEVEL_VALID) {
            r.random_range(-60..=6000)
        } else {
            0
        },
        mode_s_address: if has(PlotFlags::MODE_S_VALID) {
            r.random_range(1..=0xFF_FFFF)
        } else {
            0
        },
        mode_3a: if has(PlotFlags::MODE_3A_VALID) {
            r.random_range(0..=0o7777)
        } else {
            0
        },
        track_number: if has(PlotFlags::TRACK_NUMBER_VALID) {
            r.random_range(0..=4095)
        } else {
            0
        },
        callsign: if has(PlotFlags::CALLSIGN_VALID) {
            // Up to eight of the ICAO set's characters, space padded.
            const SET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 ";
            let n = r.random_range(1..=8);
            let mut c = [b' '; 8];
            for ch in c.iter_mut().take(n) {
                *ch = SET[r.random_range(0..SET.len())];
            }
            c
        } else {
            [0; 8]
        },
        flags,
        ..Plot::default()
    }
}

#[test]
fn plots_survive_cat048_within_the_lsb_across_midnight() {
    let mut r = rand::rngs::StdRng::seed_from_u64(48_048);
    // 20 000 plots over about 7 minutes around midnight 2026-06-01/02, at random intervals.
    let midnight = utc_midnight_ns(2026, 6, 2).expect("date");
    let mut t = midnight - 200 * 1_000_000_000;
    let plots: Vec<Plot> = (1..=20_000)
        .map(|seq| {
            t += r.random_range(0..40_000_000);
            random_plot(&mut r, t, seq)
        })
        .collect();
    // Several records per block, several blocks per datagram, as a radar sends them.
    let records: Vec<Cat048Record> = plots
        .iter()
        .map(|p| cat048_from_plot(p, 25, 147).expect("representable plot"))
        .collect();
    let mut decoded = Vec::new();
    for chunk in records.chunks(60) {
        let blocks: Vec<Block> = chunk
            .chunks(20)
            .map(|c| Block::Cat048(c.to_vec()))
            .collect();
        let bytes = encode_datagram(&blocks).expect("encode");
        let (back, errors) = decode_datagram(&bytes);
        assert!(errors.is_empty(), "{errors:?}");
        for b in back {
            match b {
                Block::Cat048(recs) => decoded.extend(recs),
                other => panic!("unexpected block {other:?}"),
            }
        }
    }
    assert_eq!(decoded, records);
    // The receiver knows the date only roughly (a capture clock 3 h off): the resolver
    // places the first record within ±12 h and follows the data across midnight.
    let mut clock = TimeOfDayResolver::near(plots[0].measured_utc_ns + 3 * 3_600_000_000_000);
    let (mut max_dr, mut max_da, mut max_dt) = (0.0f64, 0.0f64, 0i64);
    for (i, (rec, p)) in decoded.iter().zip(&plots).enumerate() {
        let q = plot_from_cat048(rec, p.radar_id, &mut clock, p.sequence).expect("maps back");
        let dr = (q.slant_range_m - p.slant_range_m).abs();
        let da = boresight_geo::Azimuth::from_radians(q.azimuth_rad)
            .signed_diff_rad(boresight_geo::Azimuth::from_radians(p.azimuth_rad))
            .abs();
        let dt = (q.measured_utc_ns - p.measured_utc_ns).abs();
        assert!(
            dr <= RANGE_LSB_M / 2.0 + 1e-9,
            "plot {i}: range off by {dr} m"
        );
        assert!(
            da <= AZIMUTH_LSB_RAD / 2.0 + 1e-12,
            "plot {i}: azimuth off by {da} rad"
        );
        assert!(dt <= TOD_LSB_NS as i64 / 2, "plot {i}: time off by {dt} ns");
        (max_dr, max_da, max_dt) = (max_dr.max(dr), max_da.max(da), max_dt.max(dt));
        // Back from CAT048 a plot also knows its radar's SAC/SIC as received (I048/010).
        assert_eq!(q.flags, p.flags | PlotFlags::DATA_SOURCE_VALID, "plot {i}");
        assert_eq!(q.data_source, 25 << 8 | 147, "plot {i}");
        assert_eq!(q.callsign, p.callsign, "plot {i}: I048/240");
        assert_eq!(
            (
                q.flight_level_qfl,
                q.mode_s_address,
                q.mode_3a,
                q.track_number,
                q.sequence,
                q.radar_id
            ),
            (
                p.flight_level_qfl,
                p.mode_s_address,
                p.mode_3a,
                p.track_number,
                p.sequence,
                p.radar_id
            ),
            "plot {i}"
        );
        // A second trip is exact: the first one already sits on the LSB grid.
        assert_eq!(
            cat048_from_plot(&q, 25, 147).expect("again"),
            *rec,
            "plot {i}"
        );
    }
    eprintln!(
        "20 000 plots through CAT048: max |Δρ| {max_dr:.3} m (LSB/2 {:.3}), max |Δθ| {:.3e} rad \
         (LSB/2 {:.3e}), max |Δt| {max_dt} ns (LSB/2 {})",
        RANGE_LSB_M / 2.0,
        max_da,
        AZIMUTH_LSB_RAD / 2.0,
        TOD_LSB_NS / 2
    );
    assert!(
        plots.first().unwrap().measured_utc_ns < midnight
            && plots.last().unwrap().measured_utc_ns > midnight
    );
}

fn good_record() -> Cat048Record {
    let p = Plot {
        measured_utc_ns: utc_midnight_ns(2026, 6, 1).unwrap_or(0) + 43_200_000_000_000,
        sequence: 1,
        slant_range_m: 100_000.0,
        azimuth_rad: 1.0,
        radar_id: 1,
        flight_level_qfl: 1400,
        mode_s_address: 0x3C660C,
        mode_3a: 0o1234,
        flags: PlotFlags::SSR
            | PlotFlags::MODE_S_VALID
            | PlotFlags::MODE_3A_VALID
            | PlotFlags::FLIGHT_LEVEL_VALID,
        ..Plot::default()
    };
    cat048_from_plot(&p, 1, 2).expect("good plot")
}

#[test]
fn records_that_are_not_measurements_are_rejected_with_their_reason() {
    let t = utc_midnight_ns(2026, 6, 1).unwrap_or(0) + 43_200_000_000_000;
    let good = good_record();
    assert_eq!(good.report_descriptor.as_ref().map(|d| d.typ), Some(5));
    assert!(plot_from_cat048_at(&good, 1, t, 1).is_ok());
    let cases: Vec<(Cat048Record, &str)> = vec![
        (
            Cat048Record {
                data_source: None,
                ..good.clone()
            },
            "missing_i048_010",
        ),
        (
            Cat048Record {
                polar: None,
                ..good.clone()
            },
            "missing_i048_040",
        ),
        (
            Cat048Record {
                time_of_day: None,
                ..good.clone()
            },
            "missing_i048_140",
        ),
        (
            Cat048Record {
                time_of_day: Some(TimeOfDay(86_400 * 128)),
                ..good.clone()
            },
            "invalid_time_of_day",
        ),
        (
            Cat048Record {
                report_descriptor: Some(ReportDescriptor {
                    typ: 0,
                    ..ReportDescriptor::default()
                }),
                ..good.clone()
            },
            "no_detection",
        ),
        (
            Cat048Record {
                polar: Some(boresight_asterix::MeasuredPolar { rho: 0, theta: 5 }),
                ..good.clone()
            },
            "range_out_of_bounds",
        ),
    ];
    let mut clock = TimeOfDayResolver::near(t);
    for (rec, reason) in cases {
        let e = plot_from_cat048(&rec, 1, &mut clock, 1).expect_err(reason);
        assert_eq!(e.kind(), reason, "{e}");
        assert!(!e.to_string().is_empty());
        // A rejected record leaves the resolver alone.
        assert_eq!(clock, TimeOfDayResolver::near(t));
    }
    // Not validated or garbled codes, and incredible flight levels, are dropped: the plot
    // keeps its position.
    for (v, g) in [(true, false), (false, true)] {
        let rec = Cat048Record {
            mode_3a: good.mode_3a.map(|m| Mode3A { v, g, ..m }),
            flight_level: good.flight_level.map(|f| FlightLevel { v, g, ..f }),
            ..good.clone()
        };
        let p = plot_from_cat048_at(&rec, 1, t, 1).expect("still a plot");
        assert!(!p.has(PlotFlags::MODE_3A_VALID) && !p.has(PlotFlags::FLIGHT_LEVEL_VALID));
        assert!(p.has(PlotFlags::MODE_S_VALID) && p.has(PlotFlags::SSR));
    }
    let smoothed = Cat048Record {
        mode_3a: good.mode_3a.map(|m| Mode3A { l: true, ..m }),
        ..good.clone()
    };
    assert!(plot_from_cat048_at(&smoothed, 1, t, 1)
        .expect("plot")
        .has(PlotFlags::MODE_3A_VALID));
    let deep = Cat048Record {
        flight_level: Some(FlightLevel {
            v: false,
            g: false,
            quarter_fl: -2000,
        }),
        ..good.clone()
    };
    let p = plot_from_cat048_at(&deep, 1, t, 1).expect("plot");
    assert!(!p.has(PlotFlags::FLIGHT_LEVEL_VALID));
    // TYP to PSR/SSR flags.
    for (typ, flags) in [
        (1, PlotFlags::PSR),
        (2, PlotFlags::SSR),
        (3, PlotFlags::SSR | PlotFlags::PSR),
        (4, PlotFlags::SSR),
        (5, PlotFlags::SSR),
        (6, PlotFlags::SSR | PlotFlags::PSR),
        (7, PlotFlags::SSR | PlotFlags::PSR),
    ] {
        let rec = Cat048Record {
            report_descriptor: Some(ReportDescriptor {
                typ,
                ..ReportDescriptor::default()
            }),
            ..good.clone()
        };
        let p = plot_from_cat048_at(&rec, 1, t, 1).expect("plot");
        assert_eq!(
            p.flags & (PlotFlags::PSR | PlotFlags::SSR),
            flags,
            "TYP {typ}"
        );
    }
}

/// I048/240 into the plot: a callsign of the ICAO set is carried (ASCII), one with a code
/// outside it is dropped while the plot keeps everything else.
#[test]
fn aircraft_identification_is_carried_or_dropped_alone() {
    let mut rec = good_record();
    rec.aircraft_id = Some(boresight_asterix::Callsign::from_text("DLH4AB").expect("text"));
    let p = plot_from_cat048_at(&rec, 7, 1_700_000_000_000_000_000, 1).expect("plot");
    assert!(p.has(PlotFlags::CALLSIGN_VALID));
    assert_eq!(&p.callsign, b"DLH4AB  ");
    assert_eq!(p.callsign_text(), Some("DLH4AB"));
    // Code 0 is not a character: the callsign goes, the plot stays.
    rec.aircraft_id = Some(boresight_asterix::Callsign(0));
    let p = plot_from_cat048_at(&rec, 7, 1_700_000_000_000_000_000, 1).expect("plot");
    assert!(!p.has(PlotFlags::CALLSIGN_VALID));
    assert_eq!(p.callsign, [0; 8]);
    assert!(p.slant_range_m > 0.0);
    // A plot whose callsign is not of the set cannot be sent as CAT048.
    let bad = Plot {
        callsign: *b"dlh4ab  ",
        ..p
    };
    assert!(
        cat048_from_plot(&bad, 25, 7).is_ok(),
        "without the flag it is not sent"
    );
    let bad = Plot {
        flags: p.flags | PlotFlags::CALLSIGN_VALID,
        ..bad
    };
    assert!(cat048_from_plot(&bad, 25, 7).is_err());
}

#[test]
fn plots_that_asterix_cannot_carry_are_refused() {
    let good = Plot {
        measured_utc_ns: 1_780_315_080_000_000_000,
        slant_range_m: 1000.0,
        azimuth_rad: 0.1,
        radar_id: 1,
        ..Plot::default()
    };
    let cases = [
        Plot {
            slant_range_m: 256.0 * NM_M,
            ..good
        },
        Plot {
            slant_range_m: -5.0,
            ..good
        },
        Plot {
            azimuth_rad: f64::NAN,
            ..good
        },
        Plot {
            flight_level_qfl: 9000,
            flags: PlotFlags::FLIGHT_LEVEL_VALID,
            ..good
        },
        Plot {
            mode_3a: 0o10000,
            flags: PlotFlags::MODE_3A_VALID,
            ..good
        },
        Plot {
            mode_s_address: 0x100_0000,
            flags: PlotFlags::MODE_S_VALID,
            ..good
        },
        Plot {
            track_number: 4096,
            flags: PlotFlags::TRACK_NUMBER_VALID,
            ..good
        },
    ];
    for p in cases {
        let e = cat048_from_plot(&p, 1, 1).expect_err("not representable");
        assert!(matches!(e, MappingError::NotRepresentable { .. }), "{e}");
    }
    // No PSR/SSR claim: no I048/020 at all (TYP 0 would say "no detection").
    assert_eq!(
        cat048_from_plot(&good, 1, 1).expect("ok").report_descriptor,
        None
    );
    // Azimuths wrap onto the 16-bit grid.
    let wrapped = cat048_from_plot(
        &Plot {
            azimuth_rad: TAU - 1e-7,
            ..good
        },
        1,
        1,
    )
    .expect("ok");
    assert_eq!(wrapped.polar.map(|p| p.theta), Some(0));
}

#[test]
fn recorded_cat048_records_become_plots_or_are_rejected_by_reason() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    // file -> (plots, rejections by reason)
    let mut summary = BTreeMap::<&str, (usize, BTreeMap<&'static str, usize>)>::new();
    for file in ["sample.pcap", "example-asterix.pcapng"] {
        let mut clock = None;
        let entry = summary.entry(file).or_default();
        for d in read_udp_datagrams(data.join(file)).expect("open") {
            let d = d.expect("UDP");
            let clock = clock.get_or_insert_with(|| TimeOfDayResolver::near(d.t_ns.unwrap_or(0)));
            for b in decode_datagram(&d.payload).0 {
                let Block::Cat048(recs) = b else { continue };
                for rec in recs {
                    match plot_from_cat048(&rec, 1, clock, entry.0 as u64 + 1) {
                        Ok(p) => {
                            // The capture clock and the radar clock agree to a second.
                            let lag = d.t_ns.unwrap_or(0) - p.measured_utc_ns;
                            assert!((0..1_000_000_000).contains(&lag), "{file}: lag {lag} ns");
                            entry.0 += 1;
                        }
                        Err(e) => *entry.1.entry(e.kind()).or_default() += 1,
                    }
                }
            }
        }
    }
    eprintln!("recorded CAT048 records as plots: {summary:?}");
    // sample.pcap: 18 records of 147/25, all Mode S detections (TYP 5 and 7).
    assert_eq!(summary["sample.pcap"], (18, BTreeMap::new()));
    // example-asterix.pcapng: 62 records of 0/1, half of them TYP 0 (no detection).
    assert_eq!(
        summary["example-asterix.pcapng"],
        (31, BTreeMap::from([("no_detection", 31)]))
    );
}

#[test]
fn sector_messages_carry_time_and_azimuth() {
    let t = utc_midnight_ns(2026, 6, 1).unwrap_or(0) + 1_234_567_890;
    let tod = time_of_day_from_utc_ns(t);
    assert_eq!(tod, TimeOfDay(158)); // 1.234567890 s × 128 = 158.02
    let recs = vec![
        cat034_sector_message(3, 4, tod, 0.0),
        cat034_sector_message(3, 4, tod, TAU * 5.0 / 32.0),
    ];
    let bytes = encode_datagram(&[Block::Cat034(recs.clone())]).expect("encode");
    let (back, errors) = decode_datagram(&bytes);
    assert!(errors.is_empty());
    assert_eq!(back, vec![Block::Cat034(recs)]);
    let Block::Cat034(r) = &back[0] else {
        unreachable!()
    };
    assert_eq!(ServiceMessage::of(&r[0]), Some(ServiceMessage::NorthMarker));
    assert_eq!(
        ServiceMessage::of(&r[1]),
        Some(ServiceMessage::SectorCrossing {
            sector_azimuth_rad: Some(TAU * 5.0 / 32.0)
        })
    );
    assert_eq!(r[1].time_of_day, Some(tod));
}

pub fn random_target(r: &mut impl Rng, id: u64) -> Target {
    let status = [
        TargetStatus::Tentative,
        TargetStatus::Confirmed,
        TargetStatus::Deleted,
    ][r.random_range(0..3)];
    Target {
        track_id: id,
        time_utc_ns: 1_780_315_080_000_000_000 + r.random_range(0..900_000_000_000),
        x_m: r.random_range(-400_000.0..400_000.0),
        y_m: r.random_range(-400_000.0..400_000.0),
        vx_mps: r.random_range(-300.0..300.0),
        vy_mps: r.random_range(-300.0..300.0),
        altitude_m: if r.random_bool(0.8) {
            f64::from(r.random_range(-60..=6000)) * 25.0 * 0.3048
        } else {
            f64::NAN
        },
        radar_mask: r.random_range(1..8),
        mode_s_address: if r.random_bool(0.7) {
            r.random_range(1..=0xFF_FFFF)
        } else {
            0
        },
        newest_plot_truth_id: if r.random_bool(0.5) {
            r.random_range(1..100)
        } else {
            0
        },
        mode_3a: if r.random_bool(0.6) {
            Target::MODE_3A_PRESENT | r.random_range(0..=0o7777)
        } else {
            0
        },
        status: status as u8,
        recent_detections: r.random_range(0..8),
        ..Target::default()
    }
}

#[test]
fn targets_become_cat062_records_within_the_lsb() {
    let plane = Stereographic::new(Geodetic::from_degrees(50.0, 8.5, 0.0));
    let mut r = rand::rngs::StdRng::seed_from_u64(62_062);
    let mut targets: Vec<Target> = (0..2000)
        .map(|i| random_target(&mut r, 1 + i * 977))
        .collect();
    targets[0].track_id = 3 * TRACK_NUMBER_MODULUS + 17;
    let recs: Vec<_> = targets
        .iter()
        .map(|t| {
            cat062_from_target(t, 9, 10, 3, &plane, time_of_day_from_utc_ns(t.time_utc_ns))
                .expect("maps")
        })
        .collect();
    let blocks: Vec<Block> = recs.chunks(25).map(|c| Block::Cat062(c.to_vec())).collect();
    let (back, errors) = decode_datagram(&encode_datagram(&blocks).expect("encode"));
    assert!(errors.is_empty(), "{errors:?}");
    let decoded: Vec<_> = back
        .into_iter()
        .flat_map(|b| match b {
            Block::Cat062(v) => v,
            _ => Vec::new(),
        })
        .collect();
    assert_eq!(decoded, recs);
    let lat_lsb_deg = 180.0 / f64::from(1u32 << 25);
    let mut max_plane_m = 0.0f64;
    for (t, rec) in targets.iter().zip(&decoded) {
        let c = rec.cartesian.expect("I062/100");
        assert!((c.x_m() - t.x_m).abs() <= 0.25 && (c.y_m() - t.y_m).abs() <= 0.25);
        let v = rec.velocity.expect("I062/185");
        assert!((v.vx_mps() - t.vx_mps).abs() <= 0.125 && (v.vy_mps() - t.vy_mps).abs() <= 0.125);
        // I062/105 is the system-plane position on the ellipsoid: projected back, it lands
        // within the LSB (180/2^25 ° ≈ 0.6 m north, less east).
        let w = rec.wgs84.expect("I062/105");
        let g = plane.unproject(
            &PlaneXy {
                x_m: t.x_m,
                y_m: t.y_m,
            },
            0.0,
        );
        assert!((w.lat_deg() - g.lat_deg()).abs() <= lat_lsb_deg / 2.0 + 1e-12);
        assert!((w.lon_deg() - g.lon_deg()).abs() <= lat_lsb_deg / 2.0 + 1e-12);
        let xy = plane.project(&Geodetic::from_degrees(w.lat_deg(), w.lon_deg(), 0.0));
        max_plane_m = max_plane_m.max(xy.distance_m(&PlaneXy {
            x_m: t.x_m,
            y_m: t.y_m,
        }));
        assert_eq!(rec.track_number, Some((t.track_id % 65_536) as u16));
        let s = rec.track_status.as_ref().expect("I062/080");
        let status = t.status().expect("status");
        assert_eq!(s.cnf, status == TargetStatus::Tentative);
        assert_eq!(s.tse().unwrap_or(false), status == TargetStatus::Deleted);
        assert_eq!(s.sim().unwrap_or(false), t.newest_plot_truth_id != 0);
        // MON: 1 = mono-sensor track.
        assert_eq!(s.mon, t.radar_mask.count_ones() <= 1);
        // Which kinds of detection updated the track within its scan period: a clear bit.
        let stale = |bit: u8| Some(t.recent_detections & bit == 0);
        assert_eq!(s.psr(), stale(Target::RECENT_PSR));
        assert_eq!(s.ssr(), stale(Target::RECENT_SSR));
        assert_eq!(s.mds(), stale(Target::RECENT_MODE_S));
        assert_eq!((s.ads(), s.cst()), (Some(true), Some(false)));
        assert_eq!(rec.mode_3a.map(|m| m.code), t.mode_3a_code());
        match rec.measured_flight_level {
            Some(q) => assert!((f64::from(q) * 25.0 * 0.3048 - t.altitude_m).abs() < 1e-6),
            None => assert!(t.altitude_m.is_nan()),
        }
        let adr = rec.aircraft_derived.as_ref().and_then(|d| d.adr);
        assert_eq!(adr, (t.mode_s_address != 0).then_some(t.mode_s_address));
        assert_eq!(
            rec.time_of_track,
            Some(time_of_day_from_utc_ns(t.time_utc_ns))
        );
        assert_eq!(rec.service_id, Some(3));
        assert_eq!(rec.data_source, Some(boresight_asterix::SacSic::new(9, 10)));
    }
    assert_eq!(decoded[0].track_number, Some(17));
    eprintln!(
        "2000 targets through CAT062: I062/105 projected back within {max_plane_m:.3} m of x/y"
    );
    assert!(max_plane_m < 0.6);
    // What CAT062 cannot carry is refused.
    let far = Target {
        x_m: 5.0e6,
        ..targets[1]
    };
    assert!(cat062_from_target(&far, 1, 1, 1, &plane, TimeOfDay(0)).is_err());
    let bad = Target {
        status: 9,
        ..targets[1]
    };
    assert!(cat062_from_target(&bad, 1, 1, 1, &plane, TimeOfDay(0)).is_err());
    let nan = Target {
        vx_mps: f64::NAN,
        ..targets[1]
    };
    assert!(cat062_from_target(&nan, 1, 1, 1, &plane, TimeOfDay(0)).is_err());
}
