//! Engine behaviour: bad plots, unobservable biases, persistence, interpolation
//! error, gates, forgetting, association without identity, M7b input.

mod common;

use boresight_calibrator::earth::SiteGeometry;
use boresight_calibrator::intersection::Rule;
use boresight_calibrator::sync::{interpolate, TrackPlot};
use boresight_calibrator::{Calibrator, CalibratorConfig, Forgetting, SampleRejection, SyncMode};
use boresight_geo::{Geodetic, Stereographic};
use boresight_wire::{CorrectionState, Plot, PlotFlags, PlotRejection, RadarSet};
use common::*;

fn run(scn: &Scenario, seed: u64, cfg: CalibratorConfig) -> Calibrator {
    let mut cal = Calibrator::new(scn.sites(), ORIGIN, cfg).unwrap();
    for p in scn.plots(seed) {
        cal.process_plot(&p).unwrap();
    }
    cal.flush();
    cal
}

#[test]
fn bad_plots_are_counted_by_reason_and_skipped() {
    let scn = Scenario::pair(1, 3, 120.0);
    let plots = scn.plots(1);
    let mut cal = Calibrator::new(scn.sites(), ORIGIN, config()).unwrap();
    // The process's one check before the engine, as its intake runs it.
    let mut check = cal.plot_check().unwrap();
    let mut reference = Calibrator::new(scn.sites(), ORIGIN, config()).unwrap();
    let mut expected = 0;
    for (k, p) in plots.iter().enumerate() {
        reference.process_plot(p).unwrap();
        check.check(p).unwrap();
        cal.process_plot(p).unwrap();
        if k % 10 != 5 {
            continue;
        }
        let bad: [(Plot, PlotRejection); 5] = [
            (
                Plot {
                    slant_range_m: f64::NAN,
                    ..*p
                },
                PlotRejection::NonFinite,
            ),
            (
                Plot {
                    azimuth_rad: f64::INFINITY,
                    ..*p
                },
                PlotRejection::NonFinite,
            ),
            (Plot { radar_id: 99, ..*p }, PlotRejection::UnknownRadar),
            // The same plot again.
            (*p, PlotRejection::Duplicate),
            // Newer sequence number, older time.
            (
                Plot {
                    sequence: p.sequence + 1,
                    measured_utc_ns: p.measured_utc_ns - 1,
                    ..*p
                },
                PlotRejection::TimeBackwards,
            ),
        ];
        for (b, want) in bad {
            assert_eq!(check.check(&b), Err(want));
            expected += 1;
        }
    }
    cal.flush();
    reference.flush();
    assert_eq!(check.rejected_total(), expected);
    assert_eq!(check.rejected(PlotRejection::NonFinite), 2 * expected / 5);
    assert_eq!(check.rejected(PlotRejection::UnknownRadar), expected / 5);
    assert_eq!(check.rejected(PlotRejection::Duplicate), expected / 5);
    assert_eq!(check.rejected(PlotRejection::TimeBackwards), expected / 5);
    // Skipped without a trace: the estimates are those of the clean stream.
    assert_eq!(cal.estimates(), reference.estimates());
    // A plot without a flight level is valid but cannot be used.
    let mut p = plots[plots.len() - 1];
    p.sequence += 100;
    p.measured_utc_ns += 1;
    p.flags &= !PlotFlags::FLIGHT_LEVEL_VALID;
    assert!(check.check(&p).is_ok());
    assert!(cal.process_plot(&p).is_ok());
    assert_eq!(cal.stats().sync.plots_without_altitude, 1);
    assert_eq!(cal.stats().plots_lost[0] + cal.stats().plots_lost[1], 99);
    assert_eq!(check.sequence_gaps(), 99);
}

#[test]
fn random_garbage_never_panics() {
    use rand::{Rng, SeedableRng};
    let scn = Scenario::triangle(1, 2, 60.0);
    let mut cal = Calibrator::new(scn.sites(), ORIGIN, config()).unwrap();
    let mut check = cal.plot_check().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let specials = [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300, 6.3, 3.0, 150e3];
    for i in 0..20_000u64 {
        let pick =
            |rng: &mut rand_chacha::ChaCha8Rng| specials[rng.random_range(0..specials.len())];
        let p = Plot {
            measured_utc_ns: T0_NS + rng.random_range(-5..2_000) * 100_000_000,
            sequence: i / 3 + rng.random_range(0..3),
            slant_range_m: if rng.random() {
                pick(&mut rng)
            } else {
                rng.random_range(1.0..300e3)
            },
            azimuth_rad: if rng.random() {
                pick(&mut rng)
            } else {
                rng.random_range(0.0..std::f64::consts::TAU)
            },
            radar_id: rng.random_range(0..5),
            flight_level_qfl: rng.random_range(-100..7000),
            mode_s_address: rng.random_range(0..4),
            mode_3a: rng.random_range(0..0o10000),
            flags: rng.random_range(0..512),
            ..Plot::default()
        };
        if check.check(&p).is_ok() {
            cal.process_plot(&p).unwrap();
        }
    }
    cal.flush();
    let _ = cal.estimates();
    let _ = cal.corrections(1);
    let s = cal.stats();
    assert_eq!(check.accepted + check.rejected_total(), 20_000);
    assert_eq!(
        (s.plots_received, s.plots_accepted),
        (check.accepted, check.accepted)
    );
}

#[test]
fn a_radar_that_shares_no_aircraft_is_unobservable() {
    let mut scn = Scenario::pair(2, 6, 300.0);
    // A third radar 900 km away: it sees nothing the others see.
    scn.radars.push(radar(3, 900.0, 0.0, 4.0, 0.1));
    let cal = run(&scn, 2, config());
    let est = cal.estimates();
    assert_eq!(est[2].state, CorrectionState::Unobservable);
    assert_eq!(est[2].crlb_sigma_rad, None);
    assert!(!est[2].weighted.observable && est[2].weighted.sigma_rad.is_infinite());
    assert_eq!(est[0].state, CorrectionState::Converged);
    let radars = RadarSet::new([1, 2, 3]);
    for c in cal.corrections(7) {
        c.validate(&radars).unwrap();
    }
    let c = cal.corrections(7)[2];
    assert_eq!(c.state, CorrectionState::Unobservable as u8);
    assert!(c.crlb_sigma_rad.is_nan() && c.azimuth_sigma_rad.is_infinite());
}

#[test]
fn samples_on_the_baseline_extension_leave_the_biases_unobservable() {
    // One aircraft holding still (a hovering target) on the line through both sites,
    // beyond radar 2: every sample has the same geometry, crossing angle 0, and the
    // information matrix has rank one. Nothing is inverted.
    let mut scn = Scenario::pair(3, 0, 200.0);
    scn.noise = false;
    scn.simultaneous_period_s = Some(4.0);
    scn.aircraft.push(AircraftSpec {
        start_m: [160e3, 0.0],
        velocity_mps: [0.0, 0.0],
        turn_rate_rad_s: 0.0,
        flight_level_qfl: 1400,
        mode_s: Some(0xABCDEF),
        mode_3a: None,
    });
    let mut cfg = config();
    cfg.min_crossing_angle_deg = 0.0;
    cfg.sync.mode = SyncMode::Simultaneous { tolerance_ns: 0 };
    let cal = run(&scn, 3, cfg);
    let s = cal.stats();
    assert!(s.samples_used >= 40, "{s:?}");
    for e in cal.estimates() {
        assert_eq!(e.state, CorrectionState::Unobservable, "{e:?}");
        assert_eq!(e.crlb_sigma_rad, None);
    }
    // With the default crossing gate the same samples are rejected instead.
    let cal = run(&scn, 3, {
        let mut c = config();
        c.sync.mode = SyncMode::Simultaneous { tolerance_ns: 0 };
        c
    });
    assert_eq!(cal.stats().samples_used, 0);
    assert!(
        cal.stats()
            .samples_rejected(SampleRejection::LowCrossingAngle)
            >= 40
    );
}

#[test]
fn state_round_trips_through_json_and_continues_identically() {
    let scn = Scenario::triangle(4, 8, 400.0);
    let plots = scn.plots(4);
    let cut = plots.len() / 2;
    let mut a = Calibrator::new(scn.sites(), ORIGIN, config()).unwrap();
    let mut check_a = a.plot_check().unwrap();
    for p in &plots[..cut] {
        check_a.check(p).unwrap();
        a.process_plot(p).unwrap();
    }
    let json = a.to_state_json().unwrap();
    let mut b = Calibrator::resume(scn.sites(), ORIGIN, config(), &json).unwrap();
    let mut check_b = b.plot_check().unwrap();
    assert_eq!(a.estimates(), b.estimates());
    assert_eq!(a.stats(), b.stats());
    // Persisting the restored engine gives the same bytes.
    assert_eq!(b.to_state_json().unwrap(), json);
    assert!(a.stats().samples_used > 100);
    // The order check is restored too: the last plot again is a duplicate.
    assert_eq!(
        check_b.clone().check(&plots[cut - 1]),
        Err(PlotRejection::Duplicate)
    );
    assert_eq!(check_b.order().gaps, check_a.order().gaps);
    for p in &plots[cut..] {
        assert_eq!(check_a.check(p), check_b.check(p));
        assert_eq!(a.process_plot(p), b.process_plot(p));
    }
    a.flush();
    b.flush();
    assert_eq!(a.estimates(), b.estimates());
    assert_eq!(a.stats(), b.stats());
    assert_eq!(a.corrections(3), b.corrections(3));
    println!("state: {} bytes of JSON at the cut", json.len());
    // Other sites: refused.
    let mut other = scn.sites();
    other[0].lat_deg += 0.01;
    assert!(matches!(
        Calibrator::resume(other, ORIGIN, config(), &json),
        Err(boresight_calibrator::StateError::SitesChanged)
    ));
    assert!(Calibrator::resume(scn.sites(), ORIGIN, config(), "{\"format\": 1}").is_err());
}

/// Interpolated measurements against the exact simultaneous (noise-free)
/// measurement at the reference time: the error interpolation adds.
#[test]
fn interpolation_error_against_simultaneous_plots() {
    let plane = Stereographic::new(Geodetic::from_degrees(ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0));
    let scn = Scenario::triangle(0, 0, 0.0);
    let sites: Vec<SiteGeometry> = scn
        .sites()
        .iter()
        .enumerate()
        .map(|(i, s)| SiteGeometry::new(i, s, &plane).unwrap())
        .collect();
    let site = &sites[0];
    let measure = |ac: &AircraftSpec, t_s: f64| {
        let p = site.polar_of(&position(ac, t_s));
        let t_ns = T0_NS + (t_s * 1e9).round() as i64;
        (t_ns, p)
    };
    let report = |name: &str, ac: AircraftSpec, gap_s: f64| {
        let (mut max_range, mut max_cross) = (0.0f64, 0.0f64);
        for k in 0..50 {
            let t0 = 10.0 + 2.0 * k as f64;
            let (ta, pa) = measure(&ac, t0);
            let (tb, pb) = measure(&ac, t0 + gap_s);
            let h = altitude_m(ac.flight_level_qfl);
            let a = TrackPlot::from_measurement(site, ta, pa.slant_range_m, pa.azimuth, h).unwrap();
            let b = TrackPlot::from_measurement(site, tb, pb.slant_range_m, pb.azimuth, h).unwrap();
            for frac in [0.25, 0.5, 0.75] {
                let (t, exact) = measure(&ac, t0 + frac * gap_s);
                let m = interpolate(&a, &b, t).unwrap();
                max_range = max_range.max((m.slant_range_m - exact.slant_range_m).abs());
                max_cross = max_cross
                    .max(m.azimuth.signed_diff_rad(exact.azimuth).abs() * exact.slant_range_m);
            }
        }
        println!("interpolation over {gap_s} s, {name}: max range error {max_range:.4} m, max cross-range error {max_cross:.4} m");
        (max_range, max_cross)
    };
    let straight = AircraftSpec {
        start_m: [80e3, 60e3],
        velocity_mps: [-180.0, 160.0],
        turn_rate_rad_s: 0.0,
        flight_level_qfl: 1400,
        mode_s: None,
        mode_3a: None,
    };
    for gap in [4.0, 6.0, 12.0] {
        let (r, c) = report("straight flight", straight.clone(), gap);
        assert!(
            r < 0.2 && c < 0.2,
            "straight flight interpolates (almost) exactly: {r} {c}"
        );
    }
    let turning = AircraftSpec {
        turn_rate_rad_s: 3f64.to_radians(),
        ..straight
    };
    let (r, c) = report("standard-rate turn", turning, 6.0);
    assert!(r.max(c) > 5.0, "a turn is not straight: the error shows");
}

/// The same traffic measured at the same instants by all radars, once used as it
/// is and once interpolated from rotating radars: what interpolation costs in the
/// estimate (noise-free, so the difference is the interpolation's alone).
#[test]
fn interpolation_error_in_the_estimate_is_negligible() {
    let mut scn = Scenario::triangle(9, 8, 400.0);
    scn.noise = false;
    let rotating = run(&scn, 9, config());
    scn.simultaneous_period_s = Some(5.0);
    let mut cfg = config();
    cfg.sync.mode = SyncMode::Simultaneous { tolerance_ns: 0 };
    let simultaneous = run(&scn, 9, cfg);
    let truth = scn.true_corrections(0.0);
    for ((r, s), t) in rotating
        .estimates()
        .iter()
        .zip(simultaneous.estimates())
        .zip(truth)
    {
        let (er, es) = (r.weighted.correction_rad - t, s.weighted.correction_rad - t);
        println!(
            "radar {}: error with interpolation {er:.2e} rad, with simultaneous plots {es:.2e} rad",
            r.radar_id
        );
        assert!(es.abs() < 1e-11);
        assert!(er.abs() < 1e-8);
    }
}

#[test]
fn the_residual_gate_rejects_mis_associated_samples() {
    let scn = Scenario::triangle(5, 8, 600.0);
    let mut plots = scn.plots(5);
    // From t = 300 s on, radar 2 reports aircraft 1 under aircraft 0's address (and
    // drops aircraft 0's own plots): a mis-association that lasts.
    let half = T0_NS + 300_000_000_000;
    let a0 = scn.aircraft[0].mode_s.unwrap();
    let a1 = scn.aircraft[1].mode_s.unwrap();
    plots.retain(|p| !(p.radar_id == 2 && p.measured_utc_ns > half && p.mode_s_address == a0));
    let mut swapped = 0;
    for p in plots.iter_mut() {
        if p.radar_id == 2 && p.measured_utc_ns > half && p.mode_s_address == a1 {
            p.mode_s_address = a0;
            p.flags &= !PlotFlags::MODE_3A_VALID;
            swapped += 1;
        }
    }
    // Sequence numbers of radar 2 renumbered after the removal.
    let mut seq = 0;
    for p in plots.iter_mut().filter(|p| p.radar_id == 2) {
        seq += 1;
        p.sequence = seq;
    }
    let mut cal = Calibrator::new(scn.sites(), ORIGIN, config()).unwrap();
    for p in &plots {
        cal.process_plot(p).unwrap();
    }
    cal.flush();
    let s = cal.stats();
    let gated = s.samples_rejected(SampleRejection::ResidualGate)
        + s.samples_rejected(SampleRejection::ImplausibleCorrection);
    println!(
        "swapped plots {swapped}, gated {gated} ({:?})",
        s.sample_rejection_counts()
    );
    assert!(
        swapped > 20 && gated as f64 >= 0.8 * swapped as f64 / 2.0,
        "{swapped} {gated}"
    );
    for (e, t) in cal.estimates().iter().zip(scn.true_corrections(0.0)) {
        assert!(
            (e.weighted.correction_rad - t).abs() < 3.0 * e.crlb_sigma_rad.unwrap(),
            "{e:?}"
        );
    }
}

#[test]
fn forgetting_follows_a_drifting_bias() {
    let mut scn = Scenario::triangle(6, 10, 1200.0);
    // Radar 1's bias drifts by 0.1° over the run.
    scn.radars[0].drift_rad_per_s = 0.1f64.to_radians() / 1200.0;
    let mut plain = config();
    plain.residual_gate.enabled = false;
    let mut forgetting = plain.clone();
    forgetting.forgetting = Forgetting::PerSecond {
        lambda: 0.5f64.powf(1.0 / 120.0),
    };
    let a = run(&scn, 6, plain);
    let b = run(&scn, 6, forgetting);
    let truth_end = scn.true_corrections(1200.0)[0];
    let (ea, eb) = (a.estimates()[0], b.estimates()[0]);
    println!(
        "drift: truth at end {:+.4}°, without forgetting {:+.4}°, with (half-life 120 s) {:+.4}° ± {:.4}°",
        truth_end.to_degrees(),
        ea.weighted.correction_rad.to_degrees(),
        eb.weighted.correction_rad.to_degrees(),
        eb.weighted.sigma_rad.to_degrees()
    );
    // An exponential memory of time constant τ = 120 s / ln 2 lags a linear drift by
    // drift·τ: it estimates the bias of about τ ago.
    let tau_s = 120.0 / std::f64::consts::LN_2;
    let truth_lagged = scn.true_corrections(1200.0 - tau_s)[0];
    assert!(
        (eb.weighted.correction_rad - truth_lagged).abs()
            < 3.0 * eb.weighted.sigma_rad + 0.003f64.to_radians()
    );
    assert!((eb.weighted.correction_rad - truth_end).abs() < 0.03f64.to_radians());
    assert!((ea.weighted.correction_rad - truth_end).abs() > 0.045f64.to_radians());
    assert!(
        (eb.running_mean.correction_rad - truth_end).abs()
            < (ea.running_mean.correction_rad - truth_end).abs()
    );
}

#[test]
fn plots_without_identity_are_associated_by_the_gate() {
    let mut scn = Scenario::triangle(8, 6, 400.0);
    for ac in &mut scn.aircraft {
        ac.mode_s = None;
        ac.mode_3a = None;
    }
    let cal = run(&scn, 8, config());
    let s = cal.stats();
    println!(
        "gated {} ambiguous {} used {} rejected {:?}",
        s.sync.plots_gated,
        s.sync.plots_ambiguous,
        s.samples_used,
        s.sample_rejection_counts()
    );
    assert!(s.sync.plots_gated > 1000);
    assert!(s.samples_used > 300);
    for (e, t) in cal.estimates().iter().zip(scn.true_corrections(0.0)) {
        assert!(
            (e.weighted.correction_rad - t).abs() < 3.0 * e.crlb_sigma_rad.unwrap(),
            "{e:?}"
        );
    }
}

#[test]
fn plots_corrected_at_the_source_give_the_raw_bias() {
    let scn = Scenario::triangle(10, 6, 300.0);
    let raw = run(&scn, 10, config());
    let mut cal = Calibrator::new(scn.sites(), ORIGIN, config()).unwrap();
    for mut p in scn.plots(10) {
        if p.radar_id == 1 {
            // M7b: the radar already applied +0.25° (of some epoch).
            p.applied_correction_rad = 0.25f64.to_radians();
            p.azimuth_rad =
                boresight_geo::Azimuth::from_radians(p.azimuth_rad + p.applied_correction_rad)
                    .radians();
            p.correction_epoch = 4;
            p.flags |= PlotFlags::CORRECTED_AT_SOURCE;
        }
        cal.process_plot(&p).unwrap();
    }
    cal.flush();
    for (a, b) in raw.estimates().iter().zip(cal.estimates()) {
        assert!((a.weighted.correction_rad - b.weighted.correction_rad).abs() < 1e-9);
    }
}

#[test]
fn the_methods_rules_are_counted_and_the_estimator_selectable() {
    let scn = Scenario::baseline_crossing(2, 8, 600.0);
    let mut cfg = config();
    cfg.estimator = boresight_calibrator::EstimatorKind::RunningMean;
    let cal = run(&scn, 2, cfg);
    let s = cal.stats();
    println!(
        "rules {:?}\nrejections {:?}",
        s.rule_counts(),
        s.sample_rejection_counts()
    );
    assert!(s.rule_count(Rule::M1MeasuredPositions) > 100);
    assert!(s.samples_rejected(SampleRejection::LowCrossingAngle) > 0);
    for (e, c) in cal.estimates().iter().zip(cal.corrections(1)) {
        assert_eq!(c.azimuth_correction_rad, e.running_mean.correction_rad);
        assert_eq!(c.running_mean_correction_rad, e.running_mean.correction_rad);
        assert_eq!(c.samples_used, e.running_mean.samples);
    }
}

#[test]
fn configuration_errors_are_named() {
    use boresight_calibrator::ConfigError;
    let scn = Scenario::pair(1, 1, 10.0);
    assert_eq!(
        Calibrator::new(vec![], ORIGIN, config()).err(),
        Some(ConfigError::NoSites)
    );
    let mut dup = scn.sites();
    dup[1].id = dup[0].id;
    assert_eq!(
        Calibrator::new(dup, ORIGIN, config()).err(),
        Some(ConfigError::BadRadarId(1))
    );
    let mut bad = scn.sites();
    bad[0].sigma_range_m = 0.0;
    assert!(matches!(
        Calibrator::new(bad, ORIGIN, config()).err(),
        Some(ConfigError::BadSite { id: 1, .. })
    ));
    let mut cfg = config();
    cfg.forgetting = Forgetting::PerSample { lambda: 1.5 };
    assert!(matches!(
        Calibrator::new(scn.sites(), ORIGIN, cfg).err(),
        Some(ConfigError::BadValue(_))
    ));
    // The default configuration round-trips through JSON.
    let json = serde_json::to_string(&config()).unwrap();
    assert_eq!(
        serde_json::from_str::<CalibratorConfig>(&json).unwrap(),
        config()
    );
    // An empty configuration is the product's default, with the joint estimator.
    let empty = serde_json::from_str::<CalibratorConfig>("{}").unwrap();
    assert_eq!(empty, CalibratorConfig::default());
    assert_eq!(empty.estimator, boresight_calibrator::EstimatorKind::Joint);
}
