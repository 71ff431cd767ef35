use super::*;

fn bad(edit: impl Fn(&str) -> String) -> ScenarioError {
    let text = edit(DEFAULT_SCENARIO_TOML);
    Scenario::from_toml_str(&text, "s.toml").expect_err("scenario should be rejected")
}

#[test]
fn embedded_default_matches_the_issue() {
    let s = Scenario::embedded_default();
    assert_eq!(s.radars.len(), 3);
    assert_eq!(s.seed, 7);
    assert_eq!(s.duration_s, 900.0);
    assert_eq!(s.start_utc_ns, DEFAULT_START_UTC_NS);
    let plane = s.system_plane();
    let xy: Vec<_> = s.radars.iter().map(|r| plane.project(&r.geodetic())).collect();
    for i in 0..3 {
        for j in i + 1..3 {
            let d = (xy[i].x_m - xy[j].x_m).hypot(xy[i].y_m - xy[j].y_m);
            assert!((90_000.0..=150_000.0).contains(&d), "sites {i},{j} are {d} m apart");
        }
    }
    // position_m is east/north in the system plane: the projection gives it back.
    assert!((xy[1].x_m - 120_000.0).abs() < 1e-3 && xy[1].y_m.abs() < 1e-3);
    let biases: Vec<f64> = s.radars.iter().map(|r| r.azimuth_bias_deg).collect();
    assert_eq!(biases, vec![0.30, -0.22, 0.12]);
    assert!(s.radars.iter().all(|r| r.site.sigma_azimuth_rad == 0.08f64.to_radians()));
    assert_eq!(s.traffic.as_ref().map(|t| t.count), Some(60));
}

#[test]
fn start_time_is_utc() {
    assert_eq!(days_from_civil(1970, 1, 1), 0);
    assert_eq!(days_from_civil(2000, 3, 1), 11_017);
    let s = Scenario::from_toml_str(
        &DEFAULT_SCENARIO_TOML.replace("2026-06-01T11:58:00Z", "2026-06-01T13:58:00+02:00"),
        "s.toml",
    )
    .unwrap();
    assert_eq!(s.start_utc_ns, DEFAULT_START_UTC_NS);
    assert_eq!(DEFAULT_START_UTC_NS, (days_from_civil(2026, 6, 1) * 86_400 + 11 * 3600 + 58 * 60) * 1_000_000_000);
}

#[test]
fn missing_key_is_named() {
    let e = bad(|t| t.replacen("scan_period_s = 4.0\n", "", 1));
    let msg = e.to_string();
    assert!(msg.contains("scan_period_s") && msg.contains("missing"), "{msg}");
    assert_eq!(msg.lines().count(), 1, "{msg}");
}

#[test]
fn unknown_key_is_named() {
    let e = bad(|t| t.replacen("p_detect = 0.97", "p_detect = 0.97\nbeam_width_deg = 1.2", 1));
    let msg = e.to_string();
    assert!(msg.contains("beam_width_deg"), "{msg}");
    assert_eq!(msg.lines().count(), 1, "{msg}");
}

#[test]
fn nan_is_rejected_with_its_key() {
    let e = bad(|t| t.replacen("sigma_range_m = 60.0", "sigma_range_m = nan", 1));
    assert_eq!(
        e,
        ScenarioError::Invalid {
            source_name: "s.toml".into(),
            key: "radar[1].sigma_range_m".into(),
            reason: "must be a finite number, got NaN".into()
        }
    );
}

#[test]
fn negative_sigma_is_rejected() {
    let e = bad(|t| t.replacen("sigma_azimuth_deg = 0.08", "sigma_azimuth_deg = -0.08", 1));
    assert_eq!(e.to_string(), "s.toml: radar[0].sigma_azimuth_deg: must be positive, got -0.08");
}

#[test]
fn duplicate_radar_id_is_rejected() {
    let e = bad(|t| t.replacen("id = 3", "id = 2", 1));
    assert_eq!(e.to_string(), "s.toml: radar[2].id: duplicate radar id 2");
}

#[test]
fn radar_without_overlap_is_rejected() {
    let e = bad(|t| t.replacen("position_m = [50000.0, 100000.0, 480.0]", "position_m = [50000.0, 900000.0, 480.0]", 1));
    assert_eq!(e.to_string(), "s.toml: radar[2]: radar 3 (C) overlaps no other radar's coverage");
}

#[test]
fn probability_and_ranges_are_bounded() {
    let e = bad(|t| t.replacen("p_detect = 0.97", "p_detect = 1.5", 1));
    assert_eq!(e.to_string(), "s.toml: radar[0].p_detect: must be within [0, 1], got 1.5");
    let e = bad(|t| t.replace("speed_mps = [120.0, 260.0]", "speed_mps = [260.0, 120.0]"));
    assert!(e.to_string().contains("traffic.speed_mps"), "{e}");
}

#[test]
fn syntax_error_gives_a_line() {
    let e = bad(|t| t.replacen("seed = 7", "seed = = 7", 1));
    match e {
        ScenarioError::Syntax { line, .. } => assert_eq!(line, 5),
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_file_is_a_clear_error() {
    let e = Scenario::from_file(Path::new("/nonexistent/scenario.toml")).unwrap_err();
    assert!(e.to_string().starts_with("cannot read scenario file /nonexistent/scenario.toml"), "{e}");
}

#[test]
fn sites_can_be_geodetic() {
    let text = DEFAULT_SCENARIO_TOML.replacen(
        "position_m = [0.0, 0.0, 120.0]",
        "lat_deg = 50.0\nlon_deg = 8.5\nalt_m = 120.0",
        1,
    );
    let s = Scenario::from_toml_str(&text, "s.toml").unwrap();
    assert_eq!(s.radars[0].site.lat_deg, 50.0);
    assert_eq!(s.radars[0].site.alt_m, 120.0);
    let both = DEFAULT_SCENARIO_TOML.replacen("position_m = [0.0, 0.0, 120.0]", "position_m = [0.0, 0.0, 120.0]\nlat_deg = 50.0\nlon_deg = 8.5", 1);
    assert!(Scenario::from_toml_str(&both, "s.toml").is_err());
}
