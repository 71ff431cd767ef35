//! Outside check of the mapping: PyPI `libasterix` decodes the CAT062 records that
//! `cat062_from_target` makes from fused targets, and the CAT048 records that
//! `cat048_from_plot` makes from plots, to the targets' and plots' own values within the
//! ASTERIX LSB; and PROJ `sterea` (pyproj), inverting each target's true system-plane
//! position, agrees with the WGS-84 position in I062/105 (an outside check of the
//! unprojection too). Script: tests/python/cat062_targets_reference.py (interpreter from
//! BORESIGHT_PYTHON or <workspace>/.venv, made by scripts/setup-python.sh).

mod common;

use boresight_asterix::mapping::{cat048_from_plot, cat062_from_target, time_of_day_from_utc_ns};
use boresight_asterix::{encode_datagram, Block, NM_M};
use boresight_geo::{Azimuth, Geodetic, Stereographic};
use boresight_wire::{Plot, PlotFlags, Target, TargetStatus};
use common::{hex, python, scratch, workspace_root};
use rand::{Rng, SeedableRng};
use serde_json::Value;
use std::f64::consts::TAU;
use std::process::Command;

const LAT0: f64 = 50.0;
const LON0: f64 = 8.5;

fn target(r: &mut impl Rng, id: u64) -> Target {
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
        altitude_m: f64::from(r.random_range(-60..=6000)) * 25.0 * 0.3048,
        radar_mask: r.random_range(1..8),
        mode_s_address: r.random_range(1..=0xFF_FFFF),
        newest_plot_truth_id: r.random_range(0..3),
        status: status as u8,
        ..Target::default()
    }
    .with_report(r)
}

trait WithReport {
    fn with_report(self, r: &mut impl Rng) -> Self;
}

impl WithReport for Target {
    /// v3: callsign, update times, the newest plot's measured report (each maybe absent).
    fn with_report(self, r: &mut impl Rng) -> Target {
        let t = self.time_utc_ns;
        let ago = |r: &mut dyn rand::RngCore| {
            if r.random_bool(0.8) {
                t - r.random_range(0..70_000_000_000i64)
            } else {
                0
            }
        };
        let callsigns = [*b"DLH4AB  ", *b"AFR1234 ", *b"BAW9    ", [0; 8]];
        Target {
            callsign: callsigns[r.random_range(0..4)],
            started_utc_ns: t - r.random_range(0..100_000_000_000i64),
            last_psr_utc_ns: ago(r),
            last_ssr_utc_ns: ago(r),
            last_mode_s_utc_ns: ago(r),
            measured_flags: [0u8, 1, 2, 3, 5, 7][r.random_range(0..6)]
                | Target::MEASURED_POSITION
                | if r.random_bool(0.7) {
                    Target::MEASURED_FLIGHT_LEVEL
                } else {
                    0
                }
                | if r.random_bool(0.8) {
                    Target::MEASURED_DATA_SOURCE
                } else {
                    0
                }
                | if r.random_bool(0.2) {
                    Target::MEASURED_SIMULATED
                } else {
                    0
                },
            measured_slant_range_m: r.random_range(1.0..255.0 * NM_M),
            measured_azimuth_rad: r.random_range(0.0..TAU),
            measured_flight_level_qfl: r.random_range(-60..=6000),
            measured_mode_3a: if r.random_bool(0.8) {
                Target::MODE_3A_PRESENT | r.random_range(0..=0o7777)
            } else {
                0
            },
            measured_data_source: r.random(),
            recent_detections: r.random_range(0..8),
            ..self
        }
    }
}

fn plot(r: &mut impl Rng, seq: u64) -> Plot {
    Plot {
        measured_utc_ns: 1_780_315_080_000_000_000 + r.random_range(0..900_000_000_000),
        sequence: seq,
        slant_range_m: r.random_range(1.0..255.0 * NM_M),
        azimuth_rad: r.random_range(0.0..TAU),
        radar_id: 1,
        flight_level_qfl: r.random_range(-60..=6000),
        mode_s_address: r.random_range(1..=0xFF_FFFF),
        mode_3a: r.random_range(0..=0o7777),
        track_number: r.random_range(0..=4095),
        callsign: [*b"DLH4AB  ", *b"AFR1234 ", *b"BAW9    "][r.random_range(0..3)],
        flags: PlotFlags::SSR
            | PlotFlags::MODE_S_VALID
            | PlotFlags::MODE_3A_VALID
            | PlotFlags::FLIGHT_LEVEL_VALID
            | PlotFlags::TRACK_NUMBER_VALID
            | PlotFlags::CALLSIGN_VALID,
        ..Plot::default()
    }
}

fn q(rec: &Value, key: &str) -> f64 {
    rec["q"][key][0]
        .as_f64()
        .unwrap_or_else(|| panic!("libasterix has no quantity {key}: {rec}"))
}

fn n(rec: &Value, key: &str) -> u64 {
    rec["nodes"][key]
        .as_u64()
        .unwrap_or_else(|| panic!("libasterix has no element {key}: {rec}"))
}

fn seconds_of_day(t_ns: i64) -> f64 {
    t_ns.rem_euclid(86_400_000_000_000) as f64 * 1e-9
}

#[test]
fn libasterix_and_proj_read_our_targets_and_plots_back() {
    let plane = Stereographic::new(Geodetic::from_degrees(LAT0, LON0, 0.0));
    let mut r = rand::rngs::StdRng::seed_from_u64(6_248);
    let targets: Vec<Target> = (0..400).map(|i| target(&mut r, 40_000 + i * 613)).collect();
    let plots: Vec<Plot> = (1..=400).map(|i| plot(&mut r, i)).collect();

    // One datagram per 20 targets (and per 40 plots), several records per block.
    let mut lines = String::new();
    let mut sent: Vec<(Vec<Target>, Vec<Plot>)> = Vec::new();
    for chunk in targets.chunks(20) {
        let recs: Vec<_> = chunk
            .iter()
            .map(|t| {
                cat062_from_target(
                    t,
                    25,
                    100,
                    4,
                    &plane,
                    time_of_day_from_utc_ns(t.time_utc_ns),
                )
                .expect("maps")
            })
            .collect();
        let bytes = encode_datagram(&[Block::Cat062(recs)]).expect("encode");
        let xy: Vec<[f64; 2]> = chunk.iter().map(|t| [t.x_m, t.y_m]).collect();
        lines.push_str(&serde_json::json!({"data": hex(&bytes), "xy": xy}).to_string());
        lines.push('\n');
        sent.push((chunk.to_vec(), Vec::new()));
    }
    for chunk in plots.chunks(40) {
        let recs: Vec<_> = chunk
            .iter()
            .map(|p| cat048_from_plot(p, 25, 7).expect("maps"))
            .collect();
        let bytes = encode_datagram(&[
            Block::Cat048(recs[..20].to_vec()),
            Block::Cat048(recs[20..].to_vec()),
        ])
        .expect("encode");
        lines.push_str(&serde_json::json!({"data": hex(&bytes), "xy": []}).to_string());
        lines.push('\n');
        sent.push((Vec::new(), chunk.to_vec()));
    }
    let dir = scratch("mapping");
    let input = dir.join("ours.jsonl");
    let output = dir.join("theirs.jsonl");
    std::fs::write(&input, lines).expect("write");
    let res = Command::new(python())
        .arg(workspace_root().join("tests/python/cat062_targets_reference.py"))
        .args([&input, &output])
        .args([LAT0.to_string(), LON0.to_string()])
        .output()
        .expect("start the reference script");
    assert!(
        res.status.success(),
        "cat062_targets_reference.py failed: {}\n(if modules are missing: run scripts/setup-python.sh)",
        String::from_utf8_lossy(&res.stderr)
    );
    let theirs: Vec<Value> = std::fs::read_to_string(&output)
        .expect("read")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(theirs.len(), sent.len());

    let latlon_lsb_deg = 180.0 / f64::from(1u32 << 25);
    let (mut n062, mut n048, mut n_reported) = (0, 0, 0);
    let (mut max_dlat, mut max_dxy, mut max_dv) = (0.0f64, 0.0f64, 0.0f64);
    let (mut max_drho, mut max_dtheta) = (0.0f64, 0.0f64);
    for ((ts, ps), t) in sent.iter().zip(&theirs) {
        let recs: Vec<&Value> = t["blocks"]
            .as_array()
            .expect("blocks")
            .iter()
            .flat_map(|b| {
                b["records"]
                    .as_array()
                    .unwrap_or_else(|| panic!("libasterix rejects our block: {b}"))
                    .iter()
            })
            .collect();
        assert_eq!(recs.len(), ts.len() + ps.len());
        let refs = t["ref_latlon"].as_array().expect("ref");
        for ((tg, rec), reference) in ts.iter().zip(&recs).zip(refs) {
            n062 += 1;
            let (rlat, rlon) = (
                reference[0].as_f64().unwrap_or(f64::NAN),
                reference[1].as_f64().unwrap_or(f64::NAN),
            );
            // Half an LSB of rounding, plus PROJ-vs-boresight-geo agreement (1e-9 ° ≈ 0.1 mm).
            let dlat = (q(rec, "105.LAT") - rlat)
                .abs()
                .max((q(rec, "105.LON") - rlon).abs());
            assert!(
                dlat <= latlon_lsb_deg / 2.0 + 1e-9,
                "track {}: lat/lon off by {dlat}°",
                tg.track_id
            );
            let dxy = (q(rec, "100.X") - tg.x_m)
                .abs()
                .max((q(rec, "100.Y") - tg.y_m).abs());
            assert!(dxy <= 0.25 + 1e-9, "x/y off by {dxy} m");
            let dv = (q(rec, "185.VX") - tg.vx_mps)
                .abs()
                .max((q(rec, "185.VY") - tg.vy_mps).abs());
            assert!(dv <= 0.125 + 1e-9, "velocity off by {dv} m/s");
            (max_dlat, max_dxy, max_dv) = (max_dlat.max(dlat), max_dxy.max(dxy), max_dv.max(dv));
            assert!((q(rec, "070") - seconds_of_day(tg.time_utc_ns)).abs() <= 1.0 / 256.0 + 1e-9);
            assert_eq!(n(rec, "040"), tg.track_id % 65_536);
            let status = tg.status().expect("status");
            assert_eq!(n(rec, "080.CNF") == 1, status == TargetStatus::Tentative);
            // MON: a mono-sensor track (one radar contributed).
            assert_eq!(n(rec, "080.MON") == 1, tg.radar_mask.count_ones() == 1);
            let ext = |k: &str| rec["nodes"][k].as_u64().unwrap_or(0) == 1;
            assert_eq!(ext("080.TSE"), status == TargetStatus::Deleted);
            assert_eq!(ext("080.SIM"), tg.newest_plot_truth_id != 0);
            // Which kinds of detection updated the track within its scan period (bit clear),
            // ADS-B never.
            for (k, bit) in [
                ("080.PSR", Target::RECENT_PSR),
                ("080.SSR", Target::RECENT_SSR),
                ("080.MDS", Target::RECENT_MODE_S),
            ] {
                assert_eq!(n(rec, k) == 1, tg.recent_detections & bit == 0, "{k}");
            }
            assert_eq!((n(rec, "080.ADS"), n(rec, "080.CST")), (1, 0));
            assert!((q(rec, "136") * 100.0 * 0.3048 - tg.altitude_m).abs() < 1e-6);
            assert_eq!(n(rec, "380.ADR"), u64::from(tg.mode_s_address));
            assert_eq!(
                (n(rec, "010.SAC"), n(rec, "010.SIC"), n(rec, "015")),
                (25, 100, 4)
            );
            check_report(tg, rec);
            n_reported += 1;
        }
        for (p, rec) in ps.iter().zip(&recs) {
            n048 += 1;
            let drho = (q(rec, "040.RHO") * NM_M - p.slant_range_m).abs();
            assert!(drho <= NM_M / 512.0 + 1e-9, "range off by {drho} m");
            let theta = Azimuth::from_degrees(q(rec, "040.THETA"));
            let dtheta = theta
                .signed_diff_rad(Azimuth::from_radians(p.azimuth_rad))
                .abs();
            assert!(
                dtheta <= TAU / 131_072.0 + 1e-12,
                "azimuth off by {dtheta} rad"
            );
            (max_drho, max_dtheta) = (max_drho.max(drho), max_dtheta.max(dtheta));
            assert!(
                (q(rec, "140") - seconds_of_day(p.measured_utc_ns)).abs() <= 1.0 / 256.0 + 1e-9
            );
            assert_eq!(n(rec, "020.TYP"), 5);
            assert_eq!(q(rec, "090.FL"), f64::from(p.flight_level_qfl) / 4.0);
            assert_eq!((n(rec, "090.V"), n(rec, "090.G")), (0, 0));
            assert_eq!(n(rec, "220"), u64::from(p.mode_s_address));
            assert_eq!(n(rec, "161.TRN"), u64::from(p.track_number));
            assert_eq!(n(rec, "070.MODE3A"), u64::from(p.mode_3a));
            assert_eq!((n(rec, "070.V"), n(rec, "070.G")), (0, 0));
            assert_eq!((n(rec, "010.SAC"), n(rec, "010.SIC")), (25, 7));
            let id = rec["s"]["240"].as_str().expect("I048/240 text");
            assert_eq!(id.trim_end(), p.callsign_text().expect("callsign"));
        }
    }
    eprintln!(
        "libasterix read {n062} CAT062 targets: lat/lon vs PROJ inverse within {max_dlat:.2e}° \
         (LSB/2 {:.2e}), x/y within {max_dxy:.3} m, velocity within {max_dv:.3} m/s; \
         {n048} CAT048 plots: ρ within {max_drho:.3} m, θ within {max_dtheta:.2e} rad",
        latlon_lsb_deg / 2.0
    );
    assert_eq!((n062, n048, n_reported), (400, 400, 400));
}

/// I062/245, 290 and 340 as libasterix reads them, against the target's v3 fields.
fn check_report(tg: &Target, rec: &Value) {
    let ctx = format!("track {}", tg.track_id);
    let has = |k: &str| !rec["nodes"][k].is_null();
    match tg.callsign_text() {
        Some(c) => {
            assert_eq!(n(rec, "245.STI"), 0, "{ctx}");
            assert_eq!(
                rec["s"]["245.CHR"].as_str().map(str::trim_end),
                Some(c),
                "{ctx}"
            );
        }
        None => assert!(rec["items"]["245"].is_null(), "{ctx}"),
    }
    for (k, at) in [
        ("290.TRK", tg.started_utc_ns),
        ("290.PSR", tg.last_psr_utc_ns),
        ("290.SSR", tg.last_ssr_utc_ns),
        ("290.MDS", tg.last_mode_s_utc_ns),
    ] {
        if at == 0 {
            assert!(!has(k), "{ctx}: {k}");
        } else {
            let age_s = ((tg.time_utc_ns - at) as f64 * 1e-9).min(63.75);
            assert!((q(rec, k) - age_s).abs() <= 0.125 + 1e-9, "{ctx}: {k}");
        }
    }
    let f = tg.measured_flags;
    if f & Target::MEASURED_DATA_SOURCE != 0 {
        let [sac, sic] = tg.measured_data_source.to_be_bytes();
        assert_eq!(
            (n(rec, "340.SID.SAC"), n(rec, "340.SID.SIC")),
            (u64::from(sac), u64::from(sic)),
            "{ctx}"
        );
    } else {
        assert!(!has("340.SID.SAC"), "{ctx}");
    }
    let drho = (q(rec, "340.POS.RHO") * NM_M - tg.measured_slant_range_m).abs();
    assert!(drho <= NM_M / 512.0 + 1e-9, "{ctx}: ρ off by {drho} m");
    let dtheta = Azimuth::from_degrees(q(rec, "340.POS.THETA"))
        .signed_diff_rad(Azimuth::from_radians(tg.measured_azimuth_rad))
        .abs();
    assert!(
        dtheta <= TAU / 131_072.0 + 1e-12,
        "{ctx}: θ off by {dtheta}"
    );
    if f & Target::MEASURED_FLIGHT_LEVEL != 0 {
        let fl = f64::from(tg.measured_flight_level_qfl) / 4.0;
        assert_eq!(q(rec, "340.MDC.LMC"), fl, "{ctx}");
        assert_eq!((n(rec, "340.MDC.V"), n(rec, "340.MDC.G")), (0, 0), "{ctx}");
    } else {
        assert!(!has("340.MDC.LMC"), "{ctx}");
    }
    if tg.measured_mode_3a & Target::MODE_3A_PRESENT != 0 {
        assert_eq!(
            n(rec, "340.MDA.MODE3A"),
            u64::from(tg.measured_mode_3a & 0o7777),
            "{ctx}"
        );
    } else {
        assert!(!has("340.MDA.MODE3A"), "{ctx}");
    }
    match f & Target::MEASURED_TYP_MASK {
        0 => assert!(!has("340.TYP.TYP"), "{ctx}"),
        typ => {
            assert_eq!(n(rec, "340.TYP.TYP"), u64::from(typ), "{ctx}");
            assert_eq!(
                n(rec, "340.TYP.SIM") == 1,
                f & Target::MEASURED_SIMULATED != 0,
                "{ctx}"
            );
        }
    }
}
