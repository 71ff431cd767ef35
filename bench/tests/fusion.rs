//! The outside comparison on a short realistic scenario, through the test environment's
//! Python (scripts/setup-python.sh creates it; scripts/test.sh sets BORESIGHT_PYTHON): both
//! trackers produce confirmed tracks, Stone Soup's output parses, both are scored by the
//! same evaluator, and Stone Soup was given exactly the measurements boresight fuses.

use boresight_bench::fusion::{self, FusionArgs, PlaneMeasurer, Scorer, StoneSoupConfig};
use boresight_calibrator::CalibratorConfig;
use boresight_integrator::{
    evaluate, EvaluationConfig, FusionMetrics, Tracker, TrackerConfig, TruthInterval,
};
use boresight_scenario::Scenario;
use boresight_simulator::SimulatedRun;
use boresight_wire::{Target, TargetStatus};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The venv's Python: a missing one fails the test (it is never skipped).
fn python() -> PathBuf {
    let p = std::env::var_os("BORESIGHT_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python"));
    assert!(
        p.exists(),
        "the test environment's Python is missing ({}): run `bash scripts/setup-python.sh` \
         (scripts/test.sh does) or set BORESIGHT_PYTHON",
        p.display()
    );
    p
}

/// scenarios/realistic.toml cut to 40 s and 12 aircraft (false, primary-only and reflected
/// plots, range and clock offsets all on).
fn short_realistic() -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/realistic.toml");
    let mut s = Scenario::load(Some(&path)).expect("scenarios/realistic.toml");
    s.duration_s = 40.0;
    if let Some(t) = &mut s.traffic {
        t.count = 12;
    }
    s
}

struct Truth {
    run: SimulatedRun,
    intervals: Vec<TruthInterval>,
    window: EvaluationConfig,
}

impl Truth {
    fn of(s: &Scenario) -> Self {
        let run = SimulatedRun::of(s);
        let intervals = run
            .observed()
            .into_iter()
            .map(|o| TruthInterval {
                truth_id: o.truth_id,
                start_utc_ns: o.first_utc_ns,
                end_utc_ns: o.last_utc_ns,
            })
            .collect();
        Self {
            run,
            intervals,
            window: EvaluationConfig {
                scan_window_ns: 7_500_000_000,
            },
        }
    }
    fn metrics(&self, targets: &[Target]) -> FusionMetrics {
        evaluate(
            targets,
            |id, t| self.run.position(id, t),
            &self.intervals,
            &self.window,
        )
        .expect("evaluate")
    }
}

fn args(python: PathBuf) -> FusionArgs {
    let tracker = TrackerConfig::corrected_tight_gate();
    FusionArgs {
        python,
        stonesoup: StoneSoupConfig::like(&tracker, 5.0),
        tracker,
        calibrator: CalibratorConfig::default(),
        correction_period_s: 1.0,
        keep_dir: None,
    }
}

#[test]
fn both_trackers_track_the_same_measurements_scored_by_one_evaluator() {
    let python = python();
    let s = short_realistic();
    let truth = Truth::of(&s);
    let metrics = |t: &[Target]| Ok(truth.metrics(t));
    let scorer = Scorer {
        metrics: &metrics,
        aircraft_observed: truth.intervals.len(),
        scan_window_ns: truth.window.scan_window_ns,
    };
    let args = args(python);
    let run = fusion::run("short-realistic", &s, &truth.run.plots, &scorer, &args)
        .expect("the comparison runs");
    let c = &run.comparison;
    eprintln!("{}", fusion::render_text(c));

    // Both fed every measurable plot; false plots are in the stream.
    assert!(c.plots_fed > 300, "{} plots fed", c.plots_fed);
    assert_eq!(c.boresight.plots, c.plots_fed);
    assert_eq!(c.stonesoup.plots, c.plots_fed);
    assert!(truth.run.plots.iter().any(|p| p.truth_id == 0));
    assert_eq!(c.stonesoup_version, "1.9.1");

    // Both confirm tracks; every figure is finite.
    for side in [&c.boresight, &c.stonesoup] {
        let m = &side.metrics;
        assert!(m.confirmed_tracks > 0, "{}: no confirmed track", side.name);
        assert!(
            m.completeness > 0.5,
            "{}: completeness {}",
            side.name,
            m.completeness
        );
        for v in [
            m.false_merge_rate,
            m.split_rate,
            m.rmse_m,
            m.completeness,
            m.tracks_per_aircraft,
            m.false_track_time_fraction,
            side.loop_wall_s,
            side.plots_per_s,
        ] {
            assert!(v.is_finite() && v >= 0.0, "{}: {v}", side.name);
        }
        assert!(side.plots_per_s > 0.0);
    }
    assert!(c.speed_ratio.is_finite() && c.speed_ratio > 0.0);

    // One evaluator: the figures are the evaluator's of each returned stream.
    for (side, targets) in [
        (&c.boresight, &run.boresight_targets),
        (&c.stonesoup, &run.stonesoup_targets),
    ] {
        let m = truth.metrics(targets);
        assert_eq!(side.metrics.confirmed_tracks, m.confirmed_tracks);
        assert_eq!(side.metrics.false_merge_rate, m.false_merge_rate);
        assert_eq!(side.metrics.split_rate, m.split_rate);
        assert_eq!(side.metrics.rmse_m, m.rmse_m);
        assert_eq!(side.metrics.completeness, m.completeness);
        assert_eq!(
            side.metrics.tracks_per_aircraft,
            m.confirmed_tracks as f64 / truth.intervals.len() as f64
        );
    }

    // The same measurements: a track started from one plot sits at that plot's plane
    // measurement with its covariance, in both trackers.
    let stream = fusion::corrected_stream(&s, &truth.run.plots, &args.calibrator, 1.0).unwrap();
    let plane = *Tracker::new(s.sites(), s.origin, args.tracker.clone())
        .unwrap()
        .plane();
    let measurer = PlaneMeasurer::new(&s, &args.tracker, plane);
    let by_plot: BTreeMap<(u16, u64), ([f64; 2], [f64; 3])> = stream
        .plots
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            measurer
                .plane_measurement(p, &stream.tables[stream.table_of[i]])
                .map(|m| ((p.radar_id, p.sequence), m))
        })
        .collect();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1.0);
    let mut first_seen: BTreeMap<u64, ()> = BTreeMap::new();
    let mut checked = [0u32; 2];
    for (k, targets) in [&run.boresight_targets, &run.stonesoup_targets]
        .into_iter()
        .enumerate()
    {
        first_seen.clear();
        for t in targets {
            if first_seen.insert(t.track_id, ()).is_some()
                || t.status() == Some(TargetStatus::Deleted)
            {
                continue;
            }
            // boresight: the initiating update (one plot); Stone Soup: the holding track's first.
            if k == 0 && t.plot_count != 1 {
                continue;
            }
            let (z, r) = by_plot[&(t.newest_plot_radar_id, t.newest_plot_sequence)];
            assert!(
                close(t.x_m, z[0]) && close(t.y_m, z[1]),
                "tracker {k}: track {} at ({}, {}), its plot at {z:?}",
                t.track_id,
                t.x_m,
                t.y_m
            );
            let p = &t.covariance;
            assert!(
                close(p[0], r[0]) && close(p[1], r[1]) && close(p[4], r[2]),
                "tracker {k}: track {} covariance {p:?}, R {r:?}",
                t.track_id
            );
            checked[k] += 1;
        }
    }
    assert!(checked[0] > 0 && checked[1] > 0, "{checked:?}");
}

#[test]
fn a_missing_python_is_a_clear_error() {
    let s = short_realistic();
    let truth = Truth::of(&s);
    let metrics = |t: &[Target]| Ok(truth.metrics(t));
    let scorer = Scorer {
        metrics: &metrics,
        aircraft_observed: truth.intervals.len(),
        scan_window_ns: truth.window.scan_window_ns,
    };
    let args = args(PathBuf::from("/nonexistent/boresight/python"));
    let err = match fusion::run("short", &s, &truth.run.plots, &scorer, &args) {
        Ok(_) => panic!("ran without Python"),
        Err(e) => format!("{e:#}"),
    };
    assert!(err.contains("setup-python.sh"), "{err}");
}

#[test]
fn malformed_stonesoup_output_is_an_error_naming_the_line() {
    let dir = std::env::temp_dir().join(format!("boresight-fusion-parse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("out.jsonl");
    let plots = [boresight_wire::Plot::default()];
    for (text, want) in [
        (
            "{\"track\": 1, \"status\": \"confirmed\", \"i\": 5, \"t_ns\": 0, \"p\": []}\n",
            "does not exist",
        ),
        (
            "{\"track\": 1, \"status\": \"lost\", \"i\": 0, \"t_ns\": 0}\n",
            "unknown status",
        ),
        (
            "{\"track\": 1, \"status\": \"deleted\", \"i\": 0, \"t_ns\": 0}\n",
            "unknown track",
        ),
        ("not json\n", "line 1"),
        ("", "no summary"),
    ] {
        std::fs::write(&path, text).unwrap();
        let err = format!(
            "{:#}",
            fusion::parse_stonesoup_output(&path, &plots).unwrap_err()
        );
        assert!(err.contains(want), "{text:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
