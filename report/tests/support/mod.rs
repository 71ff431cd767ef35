//! A run in-process, for the tests and the example: the simulator, the calibrator's replay, the
//! tracker in the three fusion configurations, the evaluator, and the demo report.
#![allow(dead_code)]

use boresight_calibrator::run::{replay, CalibratorRoleConfig};
use boresight_calibrator::{Calibrator, CalibratorConfig, CalibratorReport};
use boresight_integrator::{
    evaluate, CorrectionTable, EvaluationConfig, FusionMetrics, IntegratorReport, Tracker,
    TrackerConfig, TruthInterval,
};
use boresight_report::{
    FusionBlock, PlotCounts, ProcessReport, RadarReport, Report, ScenarioSummary, FUSION_KEYS,
};
use boresight_scenario::Scenario;
use boresight_simulator::{SimulatedRun, World};
use boresight_wire::{Percentiles, Plot, RadarSet, Target};

pub use boresight_integrator::WIDE_GATE_M;

/// The embedded default, shortened to `duration_s` and `aircraft`.
pub fn scenario(duration_s: f64, aircraft: u32) -> Scenario {
    let text = include_str!("../../../scenario/src/default.toml")
        .replace(
            "duration_s = 900.0",
            &format!("duration_s = {duration_s:.1}"),
        )
        .replace("count = 60", &format!("count = {aircraft}"));
    Scenario::from_toml_str(&text, "short").expect("scenario")
}

/// Per radar (range_bias_m, range_gain_ppm, time_bias_s), scenarios/realistic.toml's values.
pub const IMPAIRMENTS: [(f64, f64, f64); 3] =
    [(60.0, 40.0, 0.25), (-45.0, -25.0, 0.0), (30.0, 15.0, -0.15)];

/// The scenario with [`IMPAIRMENTS`] on its three radars (range offsets, gains and clock
/// offsets, for the joint estimator to find).
pub fn impaired(scenario: Scenario) -> Scenario {
    let mut scenario = scenario;
    assert_eq!(scenario.radars.len(), IMPAIRMENTS.len());
    for (r, (bias, gain, time)) in scenario.radars.iter_mut().zip(IMPAIRMENTS) {
        r.range_bias_m = bias;
        r.range_gain_ppm = gain;
        r.time_bias_s = time;
    }
    scenario
}

pub struct Run {
    pub scenario: Scenario,
    pub world: World,
    pub plots: Vec<Plot>,
    pub intervals: Vec<TruthInterval>,
    pub scan_window_ns: i64,
    pub calibrator: CalibratorReport,
    pub targets: Vec<(String, Vec<Target>)>,
    pub metrics: Vec<FusionMetrics>,
}

pub fn simulate(scenario: Scenario) -> Run {
    let run = SimulatedRun::of(&scenario);
    let intervals: Vec<TruthInterval> = run
        .observed()
        .into_iter()
        .map(|o| TruthInterval {
            truth_id: o.truth_id,
            start_utc_ns: o.first_utc_ns,
            end_utc_ns: o.last_utc_ns,
        })
        .collect();
    let SimulatedRun { world, plots } = run;
    let longest_scan_s = scenario
        .radars
        .iter()
        .map(|r| r.site.scan_period_s)
        .fold(0.0, f64::max);
    let scan_window_ns = (1.5 * longest_scan_s * 1e9) as i64;

    let role = CalibratorRoleConfig::new("unused", scenario.sites(), scenario.origin);
    let calibrator = replay(&role, &plots).expect("calibrator replay");

    // The three configurations; the corrected one gets the calibrator's table every 10 s of
    // measurement time (M7a, as the integrator does live).
    let mut targets = Vec::new();
    for key in FUSION_KEYS {
        let config = match key {
            "uncorrected_wide_gate" => TrackerConfig::uncorrected_wide_gate(WIDE_GATE_M),
            "uncorrected_tight_gate" => TrackerConfig::uncorrected_tight_gate(),
            _ => TrackerConfig::corrected_tight_gate(),
        };
        let corrected = key == "corrected_tight_gate";
        let mut tracker = Tracker::new(scenario.sites(), scenario.origin, config).expect("tracker");
        let mut table = CorrectionTable::new(RadarSet::new(scenario.radar_ids()));
        let mut engine = Calibrator::new(
            scenario.sites(),
            scenario.origin,
            CalibratorConfig::default(),
        )
        .expect("engine");
        let (mut epoch, mut next_ns) = (0u64, plots[0].measured_utc_ns);
        let mut out = Vec::new();
        for p in &plots {
            if corrected {
                let _ = engine.process_plot(p);
                if p.measured_utc_ns >= next_ns {
                    epoch += 1;
                    table.update_all(&engine.corrections(epoch));
                    next_ns = p.measured_utc_ns + 10_000_000_000;
                }
            }
            out.extend(tracker.process_batch(std::slice::from_ref(p), &table));
        }
        if let Some(clock) = tracker.clock_utc_ns() {
            out.extend(tracker.advance_to(clock + 3_600_000_000_000));
        }
        targets.push((key.to_string(), out));
    }
    let metrics = targets
        .iter()
        .map(|(_, t)| {
            evaluate(
                t,
                |id, t_ns| world.truth_at_utc(id, t_ns).map(|s| s.plane),
                &intervals,
                &EvaluationConfig { scan_window_ns },
            )
            .expect("metrics")
        })
        .collect();
    Run {
        scenario,
        world,
        plots,
        intervals,
        scan_window_ns,
        calibrator,
        targets,
        metrics,
    }
}

/// The demo report (docs/architecture.md, "The demo report"), as the launcher's
/// `report::build` makes it.
pub fn report(run: &Run) -> Report {
    let radars = run
        .scenario
        .radars
        .iter()
        .map(|r| {
            let e = run
                .calibrator
                .radars
                .iter()
                .find(|e| e.id == r.site.id)
                .expect("estimate");
            let published = run.plots.iter().filter(|p| p.radar_id == r.site.id).count();
            RadarReport::of_estimate(r, e, published as u64, true)
        })
        .collect();
    let n = run.plots.len() as u64;
    Report {
        scenario: ScenarioSummary {
            seed: run.scenario.seed,
            duration_s: run.scenario.duration_s,
            speed: 0.0,
            batching: "plot",
            radars: run.scenario.radars.len(),
            aircraft: run.world.aircraft.len(),
        },
        wall_s: 0.5,
        plots: PlotCounts {
            published: n,
            received: n,
            lost: 0,
            rejected: 0,
            calibrator_received: n,
            integrator_received: n,
            ..Default::default()
        },
        radars,
        fusion: FusionBlock {
            uncorrected_wide_gate: run.metrics[0].into(),
            uncorrected_tight_gate: run.metrics[1].into(),
            corrected_tight_gate: run.metrics[2].into(),
            wide_gate_m: WIDE_GATE_M,
            aircraft_observed: run.intervals.len(),
        },
        latency_us: Percentiles {
            p50: 12.5,
            p90: 20.0,
            p99: 40.0,
            p999: 80.0,
            max: 120.0,
            samples: 1000,
        },
        processes: ProcessReport {
            publishers: Vec::new(),
            calibrator: run.calibrator.clone(),
            integrator: IntegratorReport::default(),
        },
    }
}

pub fn titles(key: &str) -> &'static str {
    match key {
        "uncorrected_wide_gate" => "uncorrected + wide gate",
        "uncorrected_tight_gate" => "uncorrected + tight gate",
        _ => "corrected + tight gate",
    }
}
