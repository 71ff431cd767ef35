//! The evaluator (in the launcher, never inside the integrator): the
//! simulator's truth against the fused targets, and the prior-art baselines
//! replayed in-process on the very same plots (method rule M9 measured).

use boresight_integrator::{
    evaluate, CorrectionTable, EvaluationConfig, FusionMetrics, FusionPreset, Tracker,
    TrackerConfig, TruthInterval, WIDE_GATE_M,
};
use boresight_report::FusionBlock;
use boresight_scenario::Scenario;
use boresight_simulator::SimulatedRun;
use boresight_wire::{RadarSet, Target};

/// Target streams against the truth of a simulated run: the run (the world and every radar's
/// plots, merged in global order), each aircraft's observable interval, and the scan window
/// W = 1.5 × the longest scan period.
pub struct TruthEvaluator {
    pub run: SimulatedRun,
    /// Per aircraft: from its first to its last plot by any radar (the time it was observable).
    pub intervals: Vec<TruthInterval>,
    pub scan_window_ns: i64,
}

impl TruthEvaluator {
    /// Simulates the scenario and evaluates against that run.
    pub fn simulate(scenario: &Scenario) -> Self {
        let run = SimulatedRun::of(scenario);
        let longest_scan_s = scenario
            .radars
            .iter()
            .map(|r| r.site.scan_period_s)
            .fold(0.0, f64::max);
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
            scan_window_ns: (1.5 * longest_scan_s * 1e9) as i64,
        }
    }

    /// The metrics of a target stream against this truth.
    pub fn metrics(&self, targets: &[Target]) -> anyhow::Result<FusionMetrics> {
        Ok(evaluate(
            targets,
            |id, t| self.run.position(id, t),
            &self.intervals,
            &EvaluationConfig {
                scan_window_ns: self.scan_window_ns,
            },
        )?)
    }

    /// Runs a tracker in-process over the plots (global order, one plot per batch, as the
    /// live integrator sees them with one-plot samples), without corrections.
    pub fn replay(
        &self,
        scenario: &Scenario,
        config: TrackerConfig,
    ) -> anyhow::Result<Vec<Target>> {
        let mut tracker = Tracker::new(scenario.sites(), scenario.origin, config)?;
        let table = CorrectionTable::new(RadarSet::new(scenario.radar_ids()));
        Ok(boresight_integrator::replay(&mut tracker, &self.run.plots, &table).targets)
    }
}

/// The fusion block with the target streams behind it: the baselines replayed, and the live
/// run's (corrected + tight gate), for the HTML report's fused-tracks figure.
pub struct FusionRuns {
    pub block: FusionBlock,
    pub uncorrected_wide_gate: Vec<Target>,
    pub uncorrected_tight_gate: Vec<Target>,
}

/// The fusion block: the live run's targets (corrected + tight gate), and both baselines
/// replayed in-process on the same plots, keeping the baselines' targets.
pub fn fusion_runs(
    scenario: &Scenario,
    truth: &TruthEvaluator,
    live_targets: &[Target],
) -> anyhow::Result<FusionRuns> {
    let wide = truth.replay(
        scenario,
        TrackerConfig::preset(FusionPreset::UncorrectedWideGate, 0.99, WIDE_GATE_M),
    )?;
    let tight = truth.replay(
        scenario,
        TrackerConfig::preset(FusionPreset::UncorrectedTightGate, 0.99, WIDE_GATE_M),
    )?;
    Ok(FusionRuns {
        block: FusionBlock {
            uncorrected_wide_gate: truth.metrics(&wide)?.into(),
            uncorrected_tight_gate: truth.metrics(&tight)?.into(),
            corrected_tight_gate: truth.metrics(live_targets)?.into(),
            wide_gate_m: WIDE_GATE_M,
            aircraft_observed: truth.intervals.len(),
        },
        uncorrected_wide_gate: wide,
        uncorrected_tight_gate: tight,
    })
}
