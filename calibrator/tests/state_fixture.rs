//! The persisted calibrator state written before the correction carried range and time
//! (fixtures/state-v1-*.json: main at 8a5730b, `boresight calibrator --state` on
//! fixtures/state-v1-scenario.toml, 120 s, 12 aircraft, three radars, once with the then
//! default `weighted` estimator and once with `--estimator joint`) still loads: under the new
//! default (joint) the weighted estimator's statistics continue and the joint estimator starts
//! from zero where the state had none; the published correction then carries no range or
//! time parameter until the joint estimator observes them.

use boresight_calibrator::{Calibrator, CalibratorConfig, EstimatorKind, StateError};
use boresight_wire::{CorrectionParameters, CorrectionState, RadarSite, SystemOrigin};

fn fixture(name: &str) -> (Vec<RadarSite>, SystemOrigin, String, u64) {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("fixture");
    let v: serde_json::Value = serde_json::from_str(&text).expect("fixture JSON");
    let engine = &v["engine"];
    let sites = engine["sites"]
        .as_array()
        .expect("sites")
        .iter()
        .map(|s| RadarSite {
            id: s["id"].as_u64().unwrap() as u16,
            name: s["name"].as_str().unwrap().to_string(),
            lat_deg: s["lat_deg"].as_f64().unwrap(),
            lon_deg: s["lon_deg"].as_f64().unwrap(),
            alt_m: s["alt_m"].as_f64().unwrap(),
            sigma_range_m: s["sigma_range_m"].as_f64().unwrap(),
            sigma_azimuth_rad: s["sigma_azimuth_rad"].as_f64().unwrap(),
            scan_period_s: s["scan_period_s"].as_f64().unwrap(),
            max_range_m: s["max_range_m"].as_f64().unwrap(),
        })
        .collect();
    let o = &engine["origin"];
    let origin = SystemOrigin {
        lat_deg: o[0].as_f64().unwrap(),
        lon_deg: o[1].as_f64().unwrap(),
        alt_m: o[2].as_f64().unwrap(),
    };
    (
        sites,
        origin,
        engine.to_string(),
        v["epoch"].as_u64().unwrap(),
    )
}

/// Weighted azimuth biases main's calibrator reported at the end of the fixture's run (its
/// `--json` report, `weighted_bias_deg`), radars 1, 2, 3.
const WEIGHTED_BIAS_DEG_RADAR_1: f64 = 0.30827054525080627;

#[test]
fn a_weighted_state_of_the_old_format_loads_under_the_joint_default() {
    let (sites, origin, json, epoch) = fixture("state-v1-weighted.json");
    assert_eq!(epoch, 28);
    let config = CalibratorConfig::default();
    assert_eq!(config.estimator, EstimatorKind::Joint);
    let c = Calibrator::resume(sites.clone(), origin, config, &json).expect("old state loads");
    let e = c.estimates();
    assert_eq!(e.len(), 3);
    // The weighted estimator continues where it was.
    assert!(
        (-e[0].weighted.correction_rad.to_degrees() - WEIGHTED_BIAS_DEG_RADAR_1).abs() < 1e-12,
        "{:?}",
        e[0].weighted
    );
    assert!(e.iter().all(|r| r.weighted.samples > 200));
    // The joint estimator starts from zero: nothing observed, nothing applied.
    for r in &e {
        let j = r.joint.expect("joint estimate");
        assert_eq!(j.samples, 0);
        let w = r.to_correction(epoch + 1, 1);
        assert_eq!(w.state(), Some(CorrectionState::Unobservable));
        assert_eq!(w.valid, 0);
        assert_eq!(w.estimated, CorrectionParameters::ALL);
        assert_eq!(
            (w.range_bias_m, w.range_gain_ppm, w.time_bias_s),
            (0.0, 0.0, 0.0)
        );
    }
    // Under the estimator it was written with, it publishes what it did before.
    let weighted = CalibratorConfig {
        estimator: EstimatorKind::Weighted,
        ..CalibratorConfig::default()
    };
    let c = Calibrator::resume(sites, origin, weighted, &json).expect("old state loads");
    let w = c.corrections(epoch + 1);
    assert!((-w[0].azimuth_correction_rad.to_degrees() - WEIGHTED_BIAS_DEG_RADAR_1).abs() < 1e-12);
    assert!(w.iter().all(|c| c.valid == 0 && c.estimated == 0));
}

#[test]
fn a_joint_state_of_the_old_format_continues_and_publishes_range_and_time() {
    let (sites, origin, json, epoch) = fixture("state-v1-joint.json");
    let c = Calibrator::resume(sites, origin, CalibratorConfig::default(), &json)
        .expect("old joint state loads");
    let radars = boresight_wire::RadarSet::new([1, 2, 3]);
    for r in c.estimates() {
        let j = r.joint.expect("joint estimate");
        assert!(j.samples > 200, "{j:?}");
        let w = r.to_correction(epoch + 1, 1);
        assert_eq!(w.validate(&radars), Ok(()));
        // Three radars: range offsets are observable; what is valid carries its value.
        if w.is_valid(CorrectionParameters::RANGE_BIAS) {
            assert_eq!(w.range_bias_m, j.range_offset_m.value);
            assert!(w.range_bias_sigma_m.is_finite());
        } else {
            assert_eq!(w.range_bias_m, 0.0);
        }
        assert_eq!(
            w.is_valid(CorrectionParameters::TIME_BIAS),
            j.time_offset_s.observable && w.state() != Some(CorrectionState::Unobservable)
        );
    }
}

#[test]
fn a_state_of_an_unknown_format_fails_with_a_clear_message() {
    let (sites, origin, json, _) = fixture("state-v1-weighted.json");
    let future = json.replacen("\"format\":1", "\"format\":99", 1);
    assert_ne!(future, json);
    let err = Calibrator::resume(sites, origin, CalibratorConfig::default(), &future).unwrap_err();
    // Raised inside deserialisation, so it arrives as a parse error with the format's message.
    assert!(matches!(err, StateError::Parse(_)), "{err}");
    assert!(
        err.to_string()
            .contains("state format 99 is not the supported 1"),
        "{err}"
    );
}
