//! Method rule M7, both ways: (a) the integrator corrects every plot centrally, (b) each
//! radar's publisher corrects its own plots before sending them. For the same scenario,
//! seed and correction table, both give the same fused output, bit for bit: azimuth, range
//! offset, range gain and time-stamp offset corrected. The table also holds defective entries
//! (NaN, a gain of 10⁶ ppm, an unknown radar), which both consumers count and skip.
//!
//! The table's header carries an atmosphere estimate, with which both modes convert every
//! Mode C flight level to geometric height.
//!
//! The test process itself publishes a fixed, converged correction table (as a calibrator
//! would, with history), so the comparison does not depend on when corrections arrive.

mod common;
use boresight_wire::{
    AtmosphereCorrection, Correction, CorrectionHeader, CorrectionParameters, CorrectionState,
    Services, Target, TargetHeader,
};
use common::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn spawn(args: &[&str]) -> Child {
    Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn")
}

/// Runs integrator + publishers under `prefix` with a fixed correction table; returns the
/// targets and the integrator's report.
fn fused(prefix: &str, scenario: &str, at_source: bool) -> (Vec<Target>, serde_json::Value) {
    let services = Services::open(prefix, "m7_test").expect("services");
    // Azimuth, range offset, range gain and time offset of every radar, all valid.
    let good: Vec<Correction> = [
        (1u16, -0.30f64, 60.0, 40.0, 0.25),
        (2, 0.22, -45.0, -25.0, 0.0),
        (3, -0.12, 30.0, 15.0, -0.15),
    ]
    .iter()
    .map(|&(id, deg, bias_m, gain_ppm, time_s)| Correction {
        epoch: 1,
        radar_id: id,
        azimuth_correction_rad: deg.to_radians(),
        azimuth_sigma_rad: 0.001f64.to_radians(),
        crlb_sigma_rad: 0.001f64.to_radians(),
        range_bias_m: bias_m,
        range_bias_sigma_m: 2.0,
        range_gain_ppm: gain_ppm,
        range_gain_sigma_ppm: 3.0,
        time_bias_s: time_s,
        time_bias_sigma_s: 0.004,
        valid: CorrectionParameters::ALL,
        estimated: CorrectionParameters::ALL,
        samples_used: 1000,
        state: CorrectionState::Converged as u8,
        ..Default::default()
    })
    .collect();
    // Defective entries in the same table, each before its radar's good one: counted and
    // skipped by every consumer, the good ones used.
    let table = [
        good[0],
        Correction {
            range_bias_m: f64::NAN,
            ..good[1]
        },
        good[1],
        Correction {
            range_gain_ppm: 1e6,
            ..good[2]
        },
        good[2],
        Correction {
            radar_id: 9,
            ..good[0]
        },
    ];
    let corrections = services
        .correction_publisher()
        .expect("correction publisher");
    let mut sample = corrections.loan_slice_uninit(table.len()).expect("loan");
    // With the atmosphere estimate a calibrator publishes (ISA + 15 K, a 40 m offset): both
    // modes convert every flight level with it.
    *sample.user_header_mut() = CorrectionHeader::new(1, 1, table.len() as u32).with_atmosphere(
        Some(AtmosphereCorrection {
            isa_deviation_k: 15.0,
            isa_deviation_sigma_k: 0.5,
            height_offset_m: 40.0,
            height_offset_sigma_m: 8.0,
        }),
    );
    sample.write_from_fn(|i| table[i]).send().expect("send");
    let mut targets_sub = services.target_receiver().expect("target subscriber");

    let mut integrator = spawn(&[
        "integrator",
        "--prefix",
        prefix,
        "--scenario",
        scenario,
        "--mode",
        "deterministic",
        "--wait-target-subscribers",
        "1",
        "--json",
    ]);
    let mut publishers: Vec<Child> = ["1", "2", "3"]
        .iter()
        .map(|r| {
            let mut args = vec![
                "publisher",
                "--prefix",
                prefix,
                "--scenario",
                scenario,
                "--radar",
                r,
                "--wait-subscribers",
                "1",
                "--json",
            ];
            if at_source {
                args.push("--apply-corrections");
            }
            spawn(&args)
        })
        .collect();
    let mut targets = Vec::new();
    let start = Instant::now();
    let mut ended = false;
    while !ended {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no end of the target stream"
        );
        // Late joiners (the publishers' correction subscribers) get the table from history.
        boresight_wire::services::serve_late_joiners(&corrections).expect("update connections");
        while let Ok(Some(s)) = targets_sub.receive() {
            targets.extend_from_slice(s.payload());
            ended |= s.user_header().flags & TargetHeader::END_OF_STREAM != 0;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    for p in &mut publishers {
        wait_with_deadline(p, Duration::from_secs(60));
        assert!(p.wait().unwrap().success());
    }
    wait_with_deadline(&mut integrator, Duration::from_secs(60));
    let out = integrator.wait_with_output().unwrap();
    assert!(out.status.success());
    for p in publishers {
        let o = p.wait_with_output().unwrap();
        let r = json(&o.stdout);
        if at_source {
            assert_eq!(r["corrections_rejected"], 3, "NaN, 1e6 ppm, radar 9: {r}");
            assert!(r["plots_corrected"].as_u64().unwrap() > 0, "{r}");
            assert_eq!(
                r["plots_corrected"], r["plots_published"],
                "every plot corrected at its source: {r}"
            );
        }
    }
    drop(targets_sub);
    drop(corrections);
    drop(services);
    (targets, json(&out.stdout))
}

#[test]
fn central_and_source_correction_give_the_same_fused_output() {
    let dir = scratch("m7");
    let scenario = write(&dir, "s.toml", &short_scenario(240.0, 20, 0.0));
    let s = scenario.to_str().unwrap();
    let pa = prefix("m7a");
    let (a, ra) = fused(&pa, s, false);
    sweep(&pa);
    let pb = prefix("m7b");
    let (b, rb) = fused(&pb, s, true);
    sweep(&pb);
    let accepted = ra["plots_accepted"].as_u64().unwrap();
    assert!(accepted > 1_000);
    assert_eq!(
        ra["plots_corrected_central"].as_u64(),
        Some(accepted),
        "M7a corrects every plot centrally: {ra}"
    );
    assert_eq!(ra["plots_corrected_at_source"].as_u64(), Some(0));
    assert_eq!(
        rb["plots_corrected_at_source"].as_u64(),
        Some(accepted),
        "M7b plots are never corrected twice: {rb}"
    );
    assert_eq!(rb["plots_corrected_central"].as_u64(), Some(0));
    // Every plot with a flight level converted to geometric height with the header's
    // atmosphere, in both modes (most of the default scenario's plots carry Mode C).
    let converted = ra["plots_height_converted"].as_u64().unwrap();
    assert!(converted > accepted / 2, "{ra}");
    assert_eq!(
        rb["plots_height_converted"].as_u64(),
        Some(converted),
        "{rb}"
    );
    for r in [&ra, &rb] {
        assert_eq!(r["corrections_rejected"], 3, "NaN, 1e6 ppm, radar 9: {r}");
    }
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 1_000);
    // Everything but the wall-clock publish time of the newest plot (latency bookkeeping)
    // and the measured position before correction (I062/340): M7b's plot carries the
    // corrected values and the correction applied, so its raw azimuth and range are
    // reconstructed (corrected − applied) and may differ from M7a's in the last bit.
    let fused_part = |t: &Target| Target {
        newest_plot_published_mono_ns: 0,
        measured_azimuth_rad: 0.0,
        measured_slant_range_m: 0.0,
        ..*t
    };
    let close = |p: f64, q: f64, tol: f64| (p.is_nan() && q.is_nan()) || (p - q).abs() < tol;
    for (x, y) in a.iter().zip(&b) {
        assert!(
            close(x.measured_azimuth_rad, y.measured_azimuth_rad, 1e-12)
                && close(x.measured_slant_range_m, y.measured_slant_range_m, 1e-6),
            "measured position: M7a {x:?}\nM7b {y:?}"
        );
    }
    let differing = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| fused_part(x) != fused_part(y))
        .count();
    for (x, y) in a
        .iter()
        .zip(&b)
        .filter(|(x, y)| fused_part(x) != fused_part(y))
        .take(4)
    {
        eprintln!("M7a {x:?}\nM7b {y:?}");
    }
    assert_eq!(
        differing,
        0,
        "{differing} of {} target updates differ",
        a.len()
    );
}
