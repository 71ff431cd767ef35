//! The accuracy benchmark on a few seeds of shortened scenarios: the weighted
//! estimator is near its Cramér–Rao bound, the report is internally consistent,
//! and it does not depend on the number of threads.

use boresight_bench::accuracy::{self, AccuracyArgs, AccuracyReport, EstimatorAccuracy};

/// Both default scenarios, cut to `duration_s`.
fn short_scenarios(duration_s: f64) -> Vec<(String, boresight_scenario::Scenario)> {
    accuracy::default_scenarios()
        .into_iter()
        .map(|(name, mut s)| {
            s.duration_s = duration_s;
            for t in &mut s.targets {
                t.start_s = t.start_s.min(duration_s);
            }
            (name, s)
        })
        .collect()
}

fn args(seeds: u32, duration_s: f64, threads: usize) -> AccuracyArgs {
    AccuracyArgs {
        seeds,
        first_seed: 1,
        scenarios: short_scenarios(duration_s),
        threads,
    }
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300)
}

/// The statistics of one estimator agree with each other.
fn check_estimator(e: &EstimatorAccuracy, runs: u32) {
    assert_eq!(e.runs, runs, "{}: every run observable", e.estimator);
    assert_eq!(e.unobservable_runs, 0);
    let (mean, se, std, rmse) = (
        e.mean_error_deg.unwrap(),
        e.standard_error_deg.unwrap(),
        e.error_std_deg.unwrap(),
        e.rmse_deg.unwrap(),
    );
    let n = f64::from(runs);
    assert!(close(se, std / n.sqrt(), 1e-12));
    // RMSE² = mean² + (n − 1)/n · std².
    assert!(
        close(rmse * rmse, mean * mean + (n - 1.0) / n * std * std, 1e-9),
        "{e:?}"
    );
    assert!(close(e.mean_error_in_se.unwrap(), mean.abs() / se, 1e-12));
    assert_eq!(e.mean_within_2se, Some(mean.abs() <= 2.0 * se));
    assert!(close(
        e.rmse_over_root_crlb.unwrap(),
        rmse / e.rms_root_crlb_deg.unwrap(),
        1e-12
    ));
    let ratio_se = e.rmse_over_root_crlb_standard_error.unwrap();
    assert!(ratio_se > 0.0 && ratio_se < e.rmse_over_root_crlb.unwrap());
    assert!(close(
        e.reported_sigma_over_rmse.unwrap(),
        e.mean_reported_sigma_deg.unwrap() / rmse,
        1e-12
    ));
    assert!(e.max_abs_error_deg.unwrap() >= rmse && e.max_abs_error_deg.unwrap() >= mean.abs());
    assert!(e.within_3_root_crlb_runs <= runs);
    assert!(e.samples_used_per_run > 0.0);
}

fn check_report(report: &AccuracyReport, seeds: u32) {
    assert_eq!(report.scenarios.len(), 2);
    for s in &report.scenarios {
        assert_eq!(s.runs, seeds);
        assert_eq!(s.radars.len(), s.radar_count);
        assert_eq!(
            s.plots_rejected_per_run, 0.0,
            "{}: simulated plots are valid",
            s.name
        );
        assert!(close(
            s.samples_formed_per_run,
            s.samples_used_per_run + s.samples_rejected_per_run,
            1e-12
        ));
        let by_reason: f64 = s.sample_rejections.iter().map(|r| r.per_run).sum();
        assert!(close(by_reason, s.samples_rejected_per_run, 1e-12));
        assert!(
            s.samples_used_per_run > 100.0,
            "{}: {} samples",
            s.name,
            s.samples_used_per_run
        );
        for r in &s.radars {
            check_estimator(&r.running_mean, seeds);
            check_estimator(&r.weighted, seeds);
            // Both estimators count the same samples.
            assert!(r.weighted.samples_used_per_run >= r.running_mean.samples_used_per_run);
            assert_eq!(r.crlb_observable_runs, seeds);
            assert_eq!(r.plot_noise.runs, seeds);
            // The genie's noise mean is tiny against the plot σ (0.08°).
            assert!(r.plot_noise.rms_deg.unwrap() < 0.01);
            let w = &r.weighted;
            println!(
                "{} radar {}: weighted RMSE/√CRLB {:.3}, σ/RMSE {:.3}; running-mean RMSE/√CRLB {:.3}",
                s.name,
                r.radar_id,
                w.rmse_over_root_crlb.unwrap(),
                w.reported_sigma_over_rmse.unwrap(),
                r.running_mean.rmse_over_root_crlb.unwrap()
            );
            // Generous: 4 runs estimate an RMSE only to about ±35 %.
            let ratio = w.rmse_over_root_crlb.unwrap();
            assert!(
                (0.4..=1.6).contains(&ratio),
                "{} radar {}: weighted RMSE/√CRLB {ratio}",
                s.name,
                r.radar_id
            );
            // The weighted estimator's σ is its information, which the bound recomputes independently.
            let sigma_over_crlb =
                w.mean_reported_sigma_deg.unwrap() / r.mean_root_crlb_deg.unwrap();
            assert!(
                (0.97..=1.03).contains(&sigma_over_crlb),
                "σ/√CRLB {sigma_over_crlb}"
            );
        }
        let g = &s.goal;
        let worst = s
            .radars
            .iter()
            .map(|r| r.weighted.rmse_over_root_crlb.unwrap())
            .fold(0.0, f64::max);
        assert_eq!(g.worst_weighted_rmse_over_root_crlb, Some(worst));
        assert_eq!(g.rmse_goal_met, worst <= accuracy::GOAL_RMSE_OVER_ROOT_CRLB);
        assert_eq!(
            g.mean_error_goal_met,
            s.radars
                .iter()
                .all(|r| r.weighted.mean_within_2se == Some(true))
        );
        // Weighting by the inverse covariance beats the plain running mean (pooled over the radars).
        assert!(
            g.pooled_weighted_rmse_over_root_crlb.unwrap()
                < g.pooled_running_mean_rmse_over_root_crlb.unwrap()
        );
    }
}

#[test]
fn weighted_is_near_the_bound_and_the_report_is_consistent() {
    // The weighted estimator's σ is compared with the azimuth-only bound, so the weighted
    // configuration is selected (the default, joint, reports the joint problem's bound).
    let report = accuracy::run_with_config(
        &args(4, 300.0, 2),
        &boresight_calibrator::CalibratorConfig {
            estimator: boresight_calibrator::EstimatorKind::Weighted,
            ..Default::default()
        },
    )
    .unwrap();
    check_report(&report, 4);
    let text = accuracy::render_text(&report);
    println!("{text}");
    for s in &report.scenarios {
        assert!(text.contains(&format!("scenario {}:", s.name)));
        for r in &s.radars {
            assert!(text.contains(&format!("{} {}", r.radar_id, r.name)));
        }
    }
    // One table row per radar and estimator: "<id> <name> <estimator> …".
    let rows = |estimator: &str| {
        text.lines()
            .map(|l| l.split_whitespace().collect::<Vec<_>>())
            .filter(|w| w.len() > 2 && w[0].parse::<u16>().is_ok() && w[2] == estimator)
            .count()
    };
    assert_eq!(rows("running-mean"), 5);
    assert_eq!(rows("weighted"), 5);
    // The JSON form carries every scenario and radar.
    let json: serde_json::Value =
        serde_json::from_str(&serde_json::to_string(&report).unwrap()).unwrap();
    assert_eq!(json["scenarios"][1]["name"], "two-radars-long-baseline");
    assert_eq!(json["scenarios"][1]["radars"].as_array().unwrap().len(), 2);
    assert!(json["scenarios"][0]["radars"][0]["weighted"]["rmse_over_root_crlb"].is_f64());
}

#[test]
fn the_report_does_not_depend_on_the_number_of_threads() {
    let one = accuracy::run(&args(3, 150.0, 1)).unwrap();
    let three = accuracy::run(&args(3, 150.0, 3)).unwrap();
    assert_eq!(
        serde_json::to_string(&one).unwrap(),
        serde_json::to_string(&three).unwrap()
    );
    // And another seed range gives other numbers.
    let other = accuracy::run(&AccuracyArgs {
        first_seed: 100,
        ..args(3, 150.0, 2)
    })
    .unwrap();
    assert_ne!(
        one.scenarios[0].radars[0].weighted.mean_error_deg,
        other.scenarios[0].radars[0].weighted.mean_error_deg
    );
}

#[test]
fn the_harder_scenario_is_two_radars_on_a_long_baseline() {
    let s = accuracy::two_radars_long_baseline();
    assert_eq!(s.radars.len(), 2);
    let plane = s.system_plane();
    let xy: Vec<_> = s
        .radars
        .iter()
        .map(|r| plane.project(&r.geodetic()))
        .collect();
    let baseline_m = (xy[1].x_m - xy[0].x_m).hypot(xy[1].y_m - xy[0].y_m);
    assert!((195e3..=205e3).contains(&baseline_m), "{baseline_m}");
    for r in &s.radars {
        assert!((50.0..=70.0).contains(&r.site.sigma_range_m));
        assert!((r.site.sigma_azimuth_rad.to_degrees() - 0.08).abs() < 1e-12);
    }
    assert_eq!(s.radars[0].azimuth_bias_deg, 0.25);
    assert_eq!(s.radars[1].azimuth_bias_deg, -0.15);
    assert_eq!(s.duration_s, 900.0);
    // The traffic is centred on the middle of the baseline, and every explicit target crosses it.
    let t = s.traffic.as_ref().unwrap();
    assert!(
        (t.area_center_m[0] - 0.5 * (xy[0].x_m + xy[1].x_m)).abs() < 1e3
            && t.area_center_m[1].abs() < 1e3
    );
    assert!(!s.targets.is_empty());
    for (i, target) in s.targets.iter().enumerate() {
        let fly_s = s.duration_s - target.start_s;
        let y_end = target.start_m[1] + target.velocity_mps[1] * fly_s;
        assert!(
            target.start_m[1].signum() != y_end.signum(),
            "target {i} does not cross y = 0"
        );
        let cross_s = -target.start_m[1] / target.velocity_mps[1];
        let x_cross = target.start_m[0] + target.velocity_mps[0] * cross_s;
        assert!(
            (0.0..=200e3).contains(&x_cross),
            "target {i} crosses outside the baseline at x = {x_cross}"
        );
    }
    let names: Vec<String> = accuracy::default_scenarios()
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    assert_eq!(names, ["default", "two-radars-long-baseline"]);
}

#[test]
fn bad_arguments_are_errors() {
    assert!(accuracy::run(&AccuracyArgs {
        seeds: 0,
        ..args(1, 100.0, 1)
    })
    .is_err());
    assert!(accuracy::run(&AccuracyArgs {
        scenarios: Vec::new(),
        ..args(1, 100.0, 1)
    })
    .is_err());
}

#[test]
fn the_joint_summary_of_constructed_errors_has_the_known_rmse_and_nees() {
    // Errors ±1, ±2 with σ reported 1, 1, 2, 2 and a bound of 1 in every run.
    let points = [
        (1.0, 1.0, 1.0),
        (-1.0, 1.0, 1.0),
        (2.0, 2.0, 1.0),
        (-2.0, 2.0, 1.0),
    ];
    let p = accuracy::joint_parameter_accuracy("range_offset", "m", 5.0, &points, 1);
    assert_eq!(
        (p.parameter.as_str(), p.unit.as_str(), p.injected),
        ("range_offset", "m", 5.0)
    );
    assert_eq!((p.runs, p.unobservable_runs), (4, 1));
    assert_eq!(p.mean_error, Some(0.0));
    // Sample std √(10/3), SE = std/2.
    assert!(close(
        p.standard_error.unwrap(),
        (10.0f64 / 3.0).sqrt() / 2.0,
        1e-12
    ));
    assert_eq!(p.mean_within_2se, Some(true));
    assert!(close(p.rmse.unwrap(), 2.5f64.sqrt(), 1e-12));
    assert_eq!(p.root_crlb, Some(1.0));
    assert!(close(p.rmse_over_root_crlb.unwrap(), 2.5f64.sqrt(), 1e-12));
    assert_eq!(p.mean_reported_sigma, Some(1.5));
    // Every (error/σ)² is 1.
    assert!(close(p.nees.unwrap(), 1.0, 1e-12));
    assert_eq!(p.within_3_sigma_runs, 4);
    // σ reported twice too large: NEES (1/4 + 1/4 + 1 + 1)/4 = 0.625; one error beyond 3σ.
    let points = [
        (1.0, 2.0, 1.0),
        (-1.0, 2.0, 1.0),
        (2.0, 2.0, 1.0),
        (-7.0, 2.0, 1.0),
    ];
    let p = accuracy::joint_parameter_accuracy("time_offset", "s", 0.0, &points, 0);
    assert!(close(
        p.nees.unwrap(),
        (0.25 + 0.25 + 1.0 + 12.25) / 4.0,
        1e-12
    ));
    assert!(close(p.mean_error.unwrap(), -1.25, 1e-12));
    assert!(close(p.rmse.unwrap(), (55.0f64 / 4.0).sqrt(), 1e-12));
    assert_eq!(p.within_3_sigma_runs, 3);
    // No runs: nothing defined.
    let p = accuracy::joint_parameter_accuracy("range_gain", "ppm", 0.0, &[], 3);
    assert_eq!(
        (p.runs, p.mean_error, p.rmse, p.nees, p.rmse_over_root_crlb),
        (0, None, None, None, None)
    );
}

#[test]
fn a_joint_run_reports_every_estimated_parameter_and_its_goals() {
    let args = AccuracyArgs {
        seeds: 2,
        first_seed: 1,
        scenarios: short_scenarios(900.0)[..1].to_vec(),
        threads: 2,
    };
    let config = boresight_calibrator::CalibratorConfig {
        estimator: boresight_calibrator::EstimatorKind::Joint,
        ..Default::default()
    };
    let report = accuracy::run_with_config(&args, &config).unwrap();
    let text = accuracy::render_text(&report);
    println!("{text}");
    assert!(text.contains("goals (joint): RMSE/√CRLB ≤ 1.10"));
    let json: serde_json::Value = serde_json::to_value(&report).unwrap();
    let s = &json["scenarios"][0];
    assert_eq!(s["name"], "default");
    let finite = |v: &serde_json::Value, key: &str| {
        assert!(
            v[key].as_f64().is_some_and(f64::is_finite),
            "{key} not a finite number in {v}"
        );
    };
    let radars = s["radars"].as_array().unwrap();
    assert_eq!(radars.len(), 3);
    for r in radars {
        let j = &r["joint"];
        finite(j, "samples_used_per_run");
        assert!(j["model_mismatch_runs"].as_u64().is_some());
        let params = j["parameters"].as_array().unwrap();
        // The default layout: azimuth bias, range offset and gain, time offset.
        let names: Vec<&str> = params
            .iter()
            .map(|p| p["parameter"].as_str().unwrap())
            .collect();
        assert_eq!(
            names,
            ["azimuth_bias", "range_offset", "range_gain", "time_offset"]
        );
        for p in params {
            assert_eq!(p["runs"], 2, "{p}");
            for key in [
                "injected",
                "mean_error",
                "standard_error",
                "mean_error_in_se",
                "rmse",
                "root_crlb",
                "rmse_over_root_crlb",
                "mean_reported_sigma",
                "nees",
            ] {
                finite(p, key);
            }
            assert!(p["mean_within_2se"].is_boolean());
            assert!(p["within_3_sigma_runs"].as_u64().is_some_and(|n| n <= 2));
        }
        // The azimuth's price: the joint σ against the azimuth-only bound on the same samples.
        // Knowing the other parameters can only help: the joint bound is at least the
        // azimuth-only one; on the default scenario (three radars) estimating them costs the
        // azimuth far less than the goal's factor 2.
        let price = &j["azimuth_price"];
        assert_eq!(price["runs"], 2, "{price}");
        finite(price, "mean_azimuth_only_root_crlb_deg");
        let bound_ratio = price["mean_joint_bound_over_azimuth_only_bound"]
            .as_f64()
            .unwrap();
        assert!((1.0..2.0).contains(&bound_ratio), "{price}");
        let sigma_ratio = price["max_sigma_over_azimuth_only_bound"].as_f64().unwrap();
        assert!((1.0..2.0).contains(&sigma_ratio), "{price}");
    }
    assert!(text.contains("σ az(joint)/√CRLB az-only mean"));
    assert!(text.contains("goals (joint azimuth): every radar's error within 3σ:"));
    let g = &s["joint_goal"];
    for key in [
        "rmse_over_root_crlb_max",
        "mean_error_max_se",
        "worst_rmse_over_root_crlb",
        "nees_min",
        "nees_max",
    ] {
        finite(g, key);
    }
    finite(g, "worst_azimuth_sigma_over_azimuth_only_bound");
    assert_eq!(g["azimuth_runs"], 6);
    assert!(g["azimuth_within_3_sigma_runs"]
        .as_u64()
        .is_some_and(|n| n <= 6));
    for key in [
        "rmse_goal_met",
        "mean_error_goal_met",
        "nees_goal_met",
        "azimuth_price_goal_met",
    ] {
        assert!(g[key].is_boolean(), "{key}");
    }
    assert_eq!(g["nees_range"], serde_json::json!([0.7, 1.4]));
    // The weighted estimator's report has neither.
    let weighted = accuracy::run_with_config(
        &AccuracyArgs { seeds: 1, ..args },
        &boresight_calibrator::CalibratorConfig {
            estimator: boresight_calibrator::EstimatorKind::Weighted,
            ..Default::default()
        },
    )
    .unwrap();
    let json = serde_json::to_value(&weighted).unwrap();
    assert!(json["scenarios"][0].get("joint_goal").is_none());
    assert!(json["scenarios"][0]["radars"][0].get("joint").is_none());
    assert!(!accuracy::render_text(&weighted).contains("joint"));
}

#[test]
fn the_azimuth_price_of_constructed_runs_is_the_known_ratio() {
    // (σ reported, √CRLB joint, √CRLB azimuth-only): ratios 1.5 and 2.5 of σ, 1.2 and 2 of the
    // bound; a run without a finite azimuth-only bound is left out.
    let points = [(3.0, 2.4, 2.0), (5.0, 4.0, 2.0), (1.0, 1.0, f64::INFINITY)];
    let p = accuracy::azimuth_price(&points).unwrap();
    assert_eq!(p.runs, 2);
    assert!(close(p.mean_sigma_over_azimuth_only_bound, 2.0, 1e-12));
    assert!(close(p.max_sigma_over_azimuth_only_bound, 2.5, 1e-12));
    assert!(close(
        p.mean_joint_bound_over_azimuth_only_bound,
        1.6,
        1e-12
    ));
    assert!(close(
        p.mean_azimuth_only_root_crlb_deg,
        2f64.to_degrees(),
        1e-12
    ));
    assert!(accuracy::azimuth_price(&[]).is_none());
}

/// Noise-free plots of the two-radar realistic scenario (every other impairment on, the
/// transponder delays off so that one seed has no random error left): the joint estimator
/// finds every parameter. Before M1–M5 reduced the ranges at the joint estimator's converted
/// height (they used the pressure altitude, 500 m below the aircraft in the scenario's ISA
/// +15 K air), seed 1 gave radar B's azimuth +0.00042°, its range offset −4.6 m and its gain
/// +24 ppm, and A's offset −2.4 m; now within 0.0001°, 0.5 m and 4 ppm.
#[test]
fn noise_free_plots_give_the_injected_biases_back() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/realistic-two-radars.toml"
    );
    let mut scenario = boresight_scenario::Scenario::load(Some(std::path::Path::new(path)))
        .expect("scenario loads");
    scenario
        .traffic
        .as_mut()
        .expect("the scenario has traffic")
        .transponder_delay_sigma_m = 0.0;
    let args = AccuracyArgs {
        seeds: 1,
        first_seed: 1,
        scenarios: vec![("realistic-two-radars".to_string(), scenario)],
        threads: 1,
    };
    let config = boresight_calibrator::CalibratorConfig {
        estimator: boresight_calibrator::EstimatorKind::Joint,
        ..Default::default()
    };
    let report = accuracy::run_with_options(
        &args,
        &config,
        &accuracy::SimulationOptions {
            plot_noise_scale: 0.0,
        },
    )
    .unwrap();
    let s = &report.scenarios[0];
    assert_eq!(s.radars.len(), 2);
    for r in &s.radars {
        let j = r.joint.as_ref().expect("joint parameters reported");
        let error = |name: &str| {
            j.parameters
                .iter()
                .find(|p| p.parameter == name)
                .and_then(|p| p.mean_error)
                .unwrap_or_else(|| panic!("{name} not estimated"))
        };
        let (azimuth_deg, offset_m, gain_ppm) = (
            error("azimuth_bias"),
            error("range_offset"),
            error("range_gain"),
        );
        println!("azimuth {azimuth_deg:+.5}° offset {offset_m:+.2} m gain {gain_ppm:+.2} ppm");
        assert!(azimuth_deg.abs() < 0.0001, "azimuth error {azimuth_deg}°");
        assert!(offset_m.abs() < 0.5, "range offset error {offset_m} m");
        assert!(gain_ppm.abs() < 4.0, "range gain error {gain_ppm} ppm");
    }
}
