//! The typed report (docs/architecture.md, "The demo report"): what `boresight demo --json` and
//! `boresight run --json` print as one JSON object each, and what `report.json` holds beside
//! the page. The binary builds it from what its processes reported; this crate defines it and
//! renders it (as text in [`crate::text`], as the page in [`crate::render`]).

use boresight_calibrator::{CalibratorReport, EstimateReport, JointParametersReport};
use boresight_integrator::{FusionMetrics, IntegratorReport};
use boresight_publisher::PublisherStats;
use boresight_wire::Percentiles;
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct ScenarioSummary {
    pub seed: u64,
    pub duration_s: f64,
    pub speed: f64,
    pub batching: &'static str,
    pub radars: usize,
    pub aircraft: usize,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct PlotCounts {
    pub published: u64,
    /// Received by every consumer (the smaller of the calibrator's and the integrator's count).
    pub received: u64,
    /// Every plot lost on the way (docs/architecture.md, "Faults"):
    /// `lost_in_sources + lost_unsent + lost_in_transit`.
    pub lost: u64,
    /// Published but not received by every consumer (`published - received`).
    pub lost_in_transit: u64,
    /// Never sent: the publisher ended before its source was exhausted.
    pub lost_unsent: u64,
    /// Held by a source and not given out (records that did not decode or map, plots
    /// behind a watermark, implausible times).
    pub lost_in_sources: u64,
    /// Bytes of damaged recordings skipped by resynchronisation (their records unknown).
    pub bytes_skipped: u64,
    /// Records seen twice at a source, dropped (not lost).
    pub duplicates_dropped: u64,
    /// Datagrams of live UDP inputs dropped by the kernel or the receive queue (data lost,
    /// their plots unknown).
    pub datagrams_dropped: u64,
    /// Radars whose publisher ended before its source was exhausted.
    pub publishers_terminated: Vec<u16>,
    pub rejected: u64,
    pub calibrator_received: u64,
    pub integrator_received: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RadarReport {
    pub id: u16,
    pub name: String,
    pub injected_azimuth_bias_deg: f64,
    /// The configured estimator's estimate (bias = measured − true) and its σ.
    pub estimated_azimuth_bias_deg: f64,
    pub estimated_sigma_deg: Option<f64>,
    /// Cramér–Rao bound σ for the samples used; null when unobservable.
    pub crlb_sigma_deg: Option<f64>,
    /// (estimated − injected) / σ_CRLB.
    pub error_in_crlb_sigmas: Option<f64>,
    pub samples: u64,
    pub samples_rejected: u64,
    pub state: String,
    pub estimator: String,
    pub weighted_bias_deg: f64,
    pub weighted_sigma_deg: Option<f64>,
    pub running_mean_bias_deg: f64,
    pub running_mean_sigma_deg: Option<f64>,
    pub plots_published: u64,
    /// Injected range error (measured − true), metres.
    pub injected_range_bias_m: f64,
    /// Injected range gain (ppm) and time-stamp offset (s), when the scenario injects them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub injected_range_gain_ppm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub injected_time_bias_s: Option<f64>,
    /// The joint estimator's range and time parameters (null with another estimator).
    #[serde(flatten)]
    pub joint: JointParametersReport,
}

impl RadarReport {
    /// One radar's line of the demo report: what the scenario injected (`spec`) beside the
    /// calibrator's estimate `e` of it, with `plots_published` from that radar's publisher.
    /// `simulated_gain_and_clock`: the run simulated the range gain and clock offset, so they
    /// are reported as injected (a hand-built run leaves them out).
    pub fn of_estimate(
        spec: &boresight_scenario::RadarSpec,
        e: &EstimateReport,
        plots_published: u64,
        simulated_gain_and_clock: bool,
    ) -> Self {
        Self {
            id: spec.site.id,
            name: spec.site.name.clone(),
            injected_azimuth_bias_deg: spec.azimuth_bias_deg,
            estimated_azimuth_bias_deg: e.estimated_azimuth_bias_deg,
            estimated_sigma_deg: e.estimated_sigma_deg,
            crlb_sigma_deg: e.crlb_sigma_deg,
            error_in_crlb_sigmas: e
                .crlb_sigma_deg
                .map(|c| (e.estimated_azimuth_bias_deg - spec.azimuth_bias_deg) / c),
            samples: e.samples,
            samples_rejected: e.samples_rejected,
            state: e.state.clone(),
            estimator: e.estimator.clone(),
            weighted_bias_deg: e.weighted_bias_deg,
            weighted_sigma_deg: e.weighted_sigma_deg,
            running_mean_bias_deg: e.running_mean_bias_deg,
            running_mean_sigma_deg: e.running_mean_sigma_deg,
            plots_published,
            injected_range_bias_m: spec.range_bias_m,
            injected_range_gain_ppm: simulated_gain_and_clock.then_some(spec.range_gain_ppm),
            injected_time_bias_s: simulated_gain_and_clock.then_some(spec.time_bias_s),
            joint: e.joint.clone(),
        }
    }

    /// The calibrator's part of the line, in the form `boresight run` reports it.
    pub fn estimate(&self) -> EstimateReport {
        EstimateReport {
            id: self.id,
            estimated_azimuth_bias_deg: self.estimated_azimuth_bias_deg,
            estimated_sigma_deg: self.estimated_sigma_deg,
            crlb_sigma_deg: self.crlb_sigma_deg,
            estimator: self.estimator.clone(),
            weighted_bias_deg: self.weighted_bias_deg,
            weighted_sigma_deg: self.weighted_sigma_deg,
            running_mean_bias_deg: self.running_mean_bias_deg,
            running_mean_sigma_deg: self.running_mean_sigma_deg,
            samples: self.samples,
            samples_rejected: self.samples_rejected,
            state: self.state.clone(),
            joint: self.joint.clone(),
        }
    }
}

/// The report of `boresight demo` (a simulated scenario, evaluated against its truth).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub scenario: ScenarioSummary,
    pub wall_s: f64,
    pub plots: PlotCounts,
    pub radars: Vec<RadarReport>,
    pub fusion: FusionBlock,
    /// From a plot's publication to the launcher's receipt of the target update that contains
    /// it, µs. With `speed = 0` the publishers run ahead of the pipeline, so this includes
    /// queueing; paced runs (`speed` > 0) and `boresight bench latency` measure the pipeline itself.
    pub latency_us: Percentiles,
    pub processes: ProcessReport,
}

#[derive(Debug, Clone, Serialize)]
pub struct ProcessReport {
    pub publishers: Vec<PublisherStats>,
    pub calibrator: CalibratorReport,
    pub integrator: IntegratorReport,
}

/// One configuration's fusion quality (the report's `fusion` entries).
#[derive(Debug, Clone, Serialize)]
pub struct FusionReport {
    pub false_merge_rate: f64,
    pub split_rate: f64,
    pub rmse_m: f64,
    pub completeness: f64,
    pub confirmed_tracks: u64,
    pub confirmed_updates: u64,
    pub merged_updates: u64,
    pub aircraft_time_s: f64,
    pub split_time_s: f64,
    /// Confirmed tracks / aircraft observed (false tracks included).
    pub confirmed_tracks_per_aircraft: f64,
    /// Confirmed track-time showing no aircraft, seconds and as a fraction of all confirmed
    /// track-time.
    pub false_track_time_s: f64,
    pub false_track_time_fraction: f64,
    pub confirmed_track_time_s: f64,
    /// Confirmed tracks that never showed an aircraft, and per hour of the run.
    pub false_tracks: u64,
    pub false_tracks_per_hour: f64,
    /// Σ over aircraft of (tracks that showed it − 1).
    pub track_breaks: u64,
}

impl From<FusionMetrics> for FusionReport {
    fn from(m: FusionMetrics) -> Self {
        Self {
            false_merge_rate: m.false_merge_rate,
            split_rate: m.split_rate,
            rmse_m: m.rmse_m,
            completeness: m.completeness,
            confirmed_tracks: m.confirmed_tracks,
            confirmed_updates: m.confirmed_updates,
            merged_updates: m.merged_updates,
            aircraft_time_s: m.aircraft_time_s,
            split_time_s: m.split_time_s,
            confirmed_tracks_per_aircraft: m.confirmed_tracks_per_aircraft,
            false_track_time_s: m.false_track_time_s,
            false_track_time_fraction: m.false_track_time_fraction,
            confirmed_track_time_s: m.confirmed_track_time_s,
            false_tracks: m.false_tracks,
            false_tracks_per_hour: m.false_tracks_per_hour,
            track_breaks: m.track_breaks,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FusionBlock {
    pub uncorrected_wide_gate: FusionReport,
    pub uncorrected_tight_gate: FusionReport,
    pub corrected_tight_gate: FusionReport,
    /// The wide gate's window, metres.
    pub wide_gate_m: f64,
    /// Aircraft in the truth that some radar saw.
    pub aircraft_observed: usize,
}

impl FusionBlock {
    /// A configuration's entry by its key (one of [`crate::FUSION_KEYS`]).
    pub fn get(&self, key: &str) -> Option<&FusionReport> {
        match key {
            "uncorrected_wide_gate" => Some(&self.uncorrected_wide_gate),
            "uncorrected_tight_gate" => Some(&self.uncorrected_tight_gate),
            "corrected_tight_gate" => Some(&self.corrected_tight_gate),
            _ => None,
        }
    }
}

/// The report of `boresight run` (real sources): the demo's, without truth.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub deployment: DeploymentSummary,
    pub wall_s: f64,
    pub plots: PlotCounts,
    pub radars: Vec<RunRadarReport>,
    pub targets: TargetSummary,
    pub latency_us: Percentiles,
    pub processes: RunProcesses,
}

#[derive(Debug, Clone, Serialize)]
pub struct DeploymentSummary {
    pub radars: usize,
    pub origin_lat_deg: f64,
    pub origin_lon_deg: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RunRadarReport {
    pub id: u16,
    pub name: String,
    pub sac: u8,
    pub sic: u8,
    pub source: String,
    #[serde(flatten)]
    pub estimate: EstimateReport,
    pub plots_published: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct TargetSummary {
    pub updates: usize,
    pub tracks: usize,
    pub confirmed_tracks: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct RunProcesses {
    /// Each publisher's result as it printed it (a feed's report, not [`PublisherStats`]).
    pub publishers: Vec<serde_json::Value>,
    pub calibrator: CalibratorReport,
    pub integrator: IntegratorReport,
}

/// The report a page shows: the demo's, or a run's on real sources.
#[derive(Debug, Clone, Copy)]
pub enum PageReport<'a> {
    Demo(&'a Report),
    Run(&'a RunReport),
}

/// What the page shows of one radar, from either report.
#[derive(Debug, Clone)]
pub struct RadarLine<'a> {
    pub id: u16,
    pub name: &'a str,
    /// In a simulation.
    pub injected_azimuth_bias_deg: Option<f64>,
    /// In a simulation: the injected range offset (m), and the range gain (ppm) and time-stamp
    /// offset (s) when the run simulated them.
    pub injected_range_bias_m: Option<f64>,
    pub injected_range_gain_ppm: Option<f64>,
    pub injected_time_bias_s: Option<f64>,
    pub error_in_crlb_sigmas: Option<f64>,
    pub estimate: EstimateReport,
    pub plots_published: u64,
}

impl<'a> PageReport<'a> {
    /// The simulated scenario (none for real sources).
    pub fn scenario(&self) -> Option<&'a ScenarioSummary> {
        match self {
            Self::Demo(r) => Some(&r.scenario),
            Self::Run(_) => None,
        }
    }

    pub fn wall_s(&self) -> f64 {
        match self {
            Self::Demo(r) => r.wall_s,
            Self::Run(r) => r.wall_s,
        }
    }

    pub fn plots(&self) -> &'a PlotCounts {
        match self {
            Self::Demo(r) => &r.plots,
            Self::Run(r) => &r.plots,
        }
    }

    /// The fusion quality against truth (none without truth).
    pub fn fusion(&self) -> Option<&'a FusionBlock> {
        match self {
            Self::Demo(r) => Some(&r.fusion),
            Self::Run(_) => None,
        }
    }

    pub fn latency_us(&self) -> &'a Percentiles {
        match self {
            Self::Demo(r) => &r.latency_us,
            Self::Run(r) => &r.latency_us,
        }
    }

    /// The calibrator's report, with its estimate history and sample log.
    pub fn calibrator(&self) -> &'a CalibratorReport {
        match self {
            Self::Demo(r) => &r.processes.calibrator,
            Self::Run(r) => &r.processes.calibrator,
        }
    }

    /// Per radar, in the report's order.
    pub fn radars(&self) -> Vec<RadarLine<'a>> {
        match self {
            Self::Demo(r) => r
                .radars
                .iter()
                .map(|x| RadarLine {
                    id: x.id,
                    name: &x.name,
                    injected_azimuth_bias_deg: Some(x.injected_azimuth_bias_deg),
                    injected_range_bias_m: Some(x.injected_range_bias_m),
                    injected_range_gain_ppm: x.injected_range_gain_ppm,
                    injected_time_bias_s: x.injected_time_bias_s,
                    error_in_crlb_sigmas: x.error_in_crlb_sigmas,
                    estimate: x.estimate(),
                    plots_published: x.plots_published,
                })
                .collect(),
            Self::Run(r) => r
                .radars
                .iter()
                .map(|x| RadarLine {
                    id: x.id,
                    name: &x.name,
                    injected_azimuth_bias_deg: None,
                    injected_range_bias_m: None,
                    injected_range_gain_ppm: None,
                    injected_time_bias_s: None,
                    error_in_crlb_sigmas: None,
                    estimate: x.estimate.clone(),
                    plots_published: x.plots_published,
                })
                .collect(),
        }
    }

    /// The report as `--json` prints it.
    pub fn to_json(&self) -> Result<serde_json::Value, serde_json::Error> {
        match self {
            Self::Demo(r) => serde_json::to_value(r),
            Self::Run(r) => serde_json::to_value(r),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_calibrator::JointParametersReport;

    fn estimate(id: u16) -> EstimateReport {
        EstimateReport {
            id,
            estimated_azimuth_bias_deg: 0.301,
            estimated_sigma_deg: Some(0.002),
            crlb_sigma_deg: Some(0.0018),
            estimator: "joint".into(),
            weighted_bias_deg: 0.29,
            weighted_sigma_deg: Some(0.001),
            running_mean_bias_deg: 0.28,
            running_mean_sigma_deg: Some(0.004),
            samples: 1200,
            samples_rejected: 3,
            state: "model_mismatch".into(),
            joint: JointParametersReport {
                estimated_range_bias_m: Some(58.0),
                estimated_range_sigma_m: Some(2.5),
                estimated_range_gain_ppm: Some(41.0),
                estimated_range_gain_sigma_ppm: Some(6.0),
                estimated_time_bias_s: Some(0.21),
                estimated_time_sigma_s: Some(0.01),
                crlb_range_sigma_m: Some(2.4),
                crlb_range_gain_sigma_ppm: Some(5.5),
                crlb_time_sigma_s: Some(0.009),
            },
        }
    }

    const ESTIMATE_KEYS: [&str; 13] = [
        "estimated_azimuth_bias_deg",
        "estimated_sigma_deg",
        "crlb_sigma_deg",
        "estimated_range_bias_m",
        "estimated_range_sigma_m",
        "estimated_range_gain_ppm",
        "estimated_range_gain_sigma_ppm",
        "estimated_time_bias_s",
        "estimated_time_sigma_s",
        "crlb_range_sigma_m",
        "crlb_range_gain_sigma_ppm",
        "crlb_time_sigma_s",
        "state",
    ];

    #[test]
    fn a_demo_radar_entry_has_every_parameter_and_what_was_injected() {
        let scenario = boresight_scenario::Scenario::from_toml_str(
            include_str!("../../scenario/src/default.toml"),
            "default",
        )
        .expect("scenario");
        let mut spec = scenario.radars[0].clone();
        spec.range_bias_m = 60.0;
        spec.range_gain_ppm = 40.0;
        spec.time_bias_s = 0.25;
        let line = RadarReport::of_estimate(&spec, &estimate(spec.site.id), 5000, true);
        let v = serde_json::to_value(&line).expect("json");
        for key in ESTIMATE_KEYS {
            assert!(v[key].is_number() || v[key].is_string(), "{key} in {v}");
        }
        assert_eq!(v["state"], "model_mismatch");
        assert_eq!(v["injected_azimuth_bias_deg"], 0.30);
        assert_eq!(v["injected_range_bias_m"], 60.0);
        assert_eq!(v["injected_range_gain_ppm"], 40.0);
        assert_eq!(v["injected_time_bias_s"], 0.25);
        // (0.301 − 0.30) / 0.0018
        assert!((v["error_in_crlb_sigmas"].as_f64().expect("error") - 0.001 / 0.0018).abs() < 1e-9);
        // The page's view carries the injected values; the calibrator's part round-trips.
        let report_line = RadarLine {
            id: line.id,
            name: &line.name,
            injected_azimuth_bias_deg: Some(line.injected_azimuth_bias_deg),
            injected_range_bias_m: Some(line.injected_range_bias_m),
            injected_range_gain_ppm: line.injected_range_gain_ppm,
            injected_time_bias_s: line.injected_time_bias_s,
            error_in_crlb_sigmas: line.error_in_crlb_sigmas,
            estimate: line.estimate(),
            plots_published: line.plots_published,
        };
        assert_eq!(report_line.estimate, estimate(spec.site.id));
        // A hand-built run that did not simulate the gain and the clock claims neither.
        let v = serde_json::to_value(RadarReport::of_estimate(&spec, &estimate(1), 1, false))
            .expect("json");
        assert!(
            v.get("injected_range_gain_ppm").is_none() && v.get("injected_time_bias_s").is_none()
        );
        assert_eq!(v["injected_range_bias_m"], 60.0);
    }

    #[test]
    fn a_run_radar_entry_has_every_parameter_and_nothing_injected() {
        let entry = RunRadarReport {
            id: 4,
            name: "D".into(),
            sac: 1,
            sic: 4,
            source: "file:r.ast".into(),
            estimate: estimate(4),
            plots_published: 10,
        };
        let v = serde_json::to_value(&entry).expect("json");
        for key in ESTIMATE_KEYS {
            assert!(v[key].is_number() || v[key].is_string(), "{key} in {v}");
        }
        assert!(v
            .as_object()
            .expect("object")
            .keys()
            .all(|k| !k.starts_with("injected")));
        // An unknown parameter is null, not left out.
        let mut unknown = entry.clone();
        unknown.estimate.joint = JointParametersReport::default();
        let v = serde_json::to_value(&unknown).expect("json");
        for key in &ESTIMATE_KEYS[3..12] {
            assert!(v[*key].is_null(), "{key} in {v}");
        }
        // What reports from before the range-gain bound read as: None.
        let mut old = serde_json::to_value(&entry.estimate).expect("json");
        old.as_object_mut()
            .expect("object")
            .remove("crlb_range_gain_sigma_ppm");
        let back: EstimateReport = serde_json::from_value(old).expect("an older report reads");
        assert_eq!(back.joint.crlb_range_gain_sigma_ppm, None);
    }
}
