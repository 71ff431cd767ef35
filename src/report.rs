//! The demo's and the run's reports (docs/architecture.md, "The demo report"), built from what
//! the processes reported; `boresight_report` defines them and renders them (text and HTML).

use crate::evaluation::{FusionRuns, TruthEvaluator};
use boresight_calibrator::{CalibratorReport, EstimateReport};
use boresight_integrator::IntegratorReport;
use boresight_publisher::source::SourceStats;
use boresight_publisher::PublisherStats;
use boresight_report::{
    DeploymentSummary, Frame, FusionBlock, PageReport, PlotCounts, ProcessReport, RadarReport,
    Report, RunProcesses, RunRadarReport, RunReport, ScenarioSummary, TargetSummary,
};
use boresight_scenario::deployment::Deployment;
use boresight_scenario::{Batching, Scenario};
use boresight_wire::{Percentiles, Target};

/// The report of `boresight demo`: the scenario, what the processes reported, and the fusion
/// block measured against the truth.
pub fn build(
    scenario: &Scenario,
    publishers: &[PublisherStats],
    calibrator: &CalibratorReport,
    integrator: &IntegratorReport,
    fusion: FusionBlock,
    latency_us: Percentiles,
    wall_s: f64,
) -> Report {
    let published: u64 = publishers.iter().map(|p| p.plots_published).sum();
    let aircraft =
        scenario.targets.len() + scenario.traffic.as_ref().map_or(0, |t| t.count as usize);
    Report {
        scenario: ScenarioSummary {
            seed: scenario.seed,
            duration_s: scenario.duration_s,
            speed: scenario.speed,
            batching: match scenario.batching {
                Batching::Plot => "plot",
                Batching::Sector => "sector",
            },
            radars: scenario.radars.len(),
            aircraft,
        },
        wall_s,
        plots: plot_counts(
            published,
            calibrator,
            integrator,
            publishers.iter().map(|p| (p, None)),
        ),
        radars: scenario
            .radars
            .iter()
            .map(|r| {
                let missing = EstimateReport {
                    id: r.site.id,
                    estimated_azimuth_bias_deg: f64::NAN,
                    estimated_sigma_deg: None,
                    crlb_sigma_deg: None,
                    estimator: String::new(),
                    weighted_bias_deg: f64::NAN,
                    weighted_sigma_deg: None,
                    running_mean_bias_deg: f64::NAN,
                    running_mean_sigma_deg: None,
                    samples: 0,
                    samples_rejected: 0,
                    state: "missing".into(),
                    joint: Default::default(),
                };
                let e = calibrator
                    .radars
                    .iter()
                    .find(|e| e.id == r.site.id)
                    .unwrap_or(&missing);
                let published = publishers
                    .iter()
                    .filter(|p| p.radar_id == r.site.id)
                    .map(|p| p.plots_published)
                    .sum();
                RadarReport::of_estimate(r, e, published, true)
            })
            .collect(),
        fusion,
        latency_us,
        processes: ProcessReport {
            publishers: publishers.to_vec(),
            calibrator: calibrator.clone(),
            integrator: integrator.clone(),
        },
    }
}

/// The plot counts of a run: what the publishers sent, what every consumer received, and
/// every plot lost on the way, by where (docs/architecture.md, "Faults").
fn plot_counts<'a>(
    published: u64,
    calibrator: &CalibratorReport,
    integrator: &IntegratorReport,
    feeds: impl Iterator<Item = (&'a PublisherStats, Option<&'a SourceStats>)>,
) -> PlotCounts {
    let received = calibrator.plots_received.min(integrator.plots_received);
    let mut counts = PlotCounts {
        published,
        received,
        lost_in_transit: published.saturating_sub(received),
        rejected: calibrator.plots_rejected.max(integrator.plots_rejected),
        calibrator_received: calibrator.plots_received,
        integrator_received: integrator.plots_received,
        ..Default::default()
    };
    for (p, source) in feeds {
        counts.lost_unsent += p.plots_unsent;
        if p.terminated {
            counts.publishers_terminated.push(p.radar_id);
        }
        if let Some(s) = source {
            counts.lost_in_sources += s.plots_lost();
            counts.bytes_skipped += s.bytes_skipped;
            counts.duplicates_dropped += s.duplicates;
            counts.datagrams_dropped +=
                s.datagrams_dropped_by_kernel + s.datagrams_dropped_in_queue;
        }
    }
    counts.lost = counts.lost_in_sources + counts.lost_unsent + counts.lost_in_transit;
    counts.lost_is_lower_bound = counts.bytes_skipped > 0 || counts.datagrams_dropped > 0;
    counts
}

/// Whether a run lost data: a plot lost anywhere, bytes of a recording skipped, UDP
/// datagrams dropped, or a publisher that ended before its source was exhausted (exit
/// code 3).
pub fn data_lost(p: &PlotCounts) -> bool {
    p.lost > 0
        || p.bytes_skipped > 0
        || p.datagrams_dropped > 0
        || !p.publishers_terminated.is_empty()
}

/// The report of `boresight run` (real sources): the demo's, without truth.
pub fn build_run(
    d: &Deployment,
    publishers: &[serde_json::Value],
    calibrator: &CalibratorReport,
    integrator: &IntegratorReport,
    targets: &[Target],
    latency_us: Percentiles,
    wall_s: f64,
) -> RunReport {
    let published_of = |id: u16| {
        publishers
            .iter()
            .filter(|p| p["radar_id"].as_u64() == Some(u64::from(id)))
            .filter_map(|p| p["plots_published"].as_u64())
            .sum::<u64>()
    };
    let published: u64 = d.radars.iter().map(|x| published_of(x.site.id)).sum();
    // Each feed's publisher and source figures (a result that does not parse counts as
    // nothing: the launcher checked that every publisher succeeded).
    let feeds: Vec<(PublisherStats, Option<SourceStats>)> = publishers
        .iter()
        .filter_map(|p| {
            let stats = serde_json::from_value::<PublisherStats>(p.clone()).ok()?;
            let source = serde_json::from_value::<SourceStats>(p["source"].clone()).ok();
            Some((stats, source))
        })
        .collect();
    let tracks: std::collections::BTreeSet<u64> = targets.iter().map(|t| t.track_id).collect();
    let confirmed: std::collections::BTreeSet<u64> = targets
        .iter()
        .filter(|t| t.status() == Some(boresight_wire::TargetStatus::Confirmed))
        .map(|t| t.track_id)
        .collect();
    RunReport {
        deployment: DeploymentSummary {
            radars: d.radars.len(),
            origin_lat_deg: d.origin.lat_deg,
            origin_lon_deg: d.origin.lon_deg,
        },
        wall_s,
        plots: plot_counts(
            published,
            calibrator,
            integrator,
            feeds.iter().map(|(p, s)| (p, s.as_ref())),
        ),
        radars: d
            .radars
            .iter()
            .filter_map(|x| {
                let e = calibrator
                    .radars
                    .iter()
                    .find(|e| e.id == x.site.id)?
                    .clone();
                Some(RunRadarReport {
                    id: x.site.id,
                    name: x.site.name.clone(),
                    sac: x.sac,
                    sic: x.sic,
                    source: x.source.clone(),
                    estimate: e,
                    plots_published: published_of(x.site.id),
                })
            })
            .collect(),
        targets: TargetSummary {
            updates: targets.len(),
            tracks: tracks.len(),
            confirmed_tracks: confirmed.len(),
        },
        latency_us,
        processes: RunProcesses {
            publishers: publishers.to_vec(),
            calibrator: calibrator.clone(),
            integrator: integrator.clone(),
        },
    }
}

/// Writes the report for a person (`--report DIR`): `DIR/index.html`, self-contained, with
/// `boresight_report`'s figures, and `DIR/report.json` (this report, and the figures' series
/// under `figures`). `runs` holds the baselines' targets, `live_targets` the live run's.
pub fn write_html(
    dir: &std::path::Path,
    report: &Report,
    scenario: &Scenario,
    truth: &TruthEvaluator,
    runs: &FusionRuns,
    live_targets: &[Target],
) -> anyhow::Result<()> {
    use boresight_report::{FusionRun, ReportData, TruthView};
    let position = |id: u64, t_utc_ns: i64| truth.run.position(id, t_utc_ns);
    let fusion = [
        FusionRun {
            key: "uncorrected_wide_gate",
            title: "uncorrected + wide gate",
            targets: &runs.uncorrected_wide_gate,
        },
        FusionRun {
            key: "uncorrected_tight_gate",
            title: "uncorrected + tight gate",
            targets: &runs.uncorrected_tight_gate,
        },
        FusionRun {
            key: "corrected_tight_gate",
            title: "corrected + tight gate",
            targets: live_targets,
        },
    ];
    let data = ReportData {
        report: PageReport::Demo(report),
        frame: &Frame::of_scenario(scenario),
        plots: &truth.run.plots,
        fusion: &fusion,
        truth: Some(TruthView {
            position: &position,
            intervals: &truth.intervals,
            scan_window_ns: truth.scan_window_ns,
        }),
    };
    boresight_report::write_report(dir, &data)
        .map_err(|e| anyhow::anyhow!("writing the report to {}: {e}", dir.display()))
}

/// `boresight run --report DIR`: the report for a person without truth (no injected values, no
/// fusion metrics, no air picture: the plots stay in the publishers' processes), from the
/// calibrator's history and samples and the fused targets, on the deployment's sites and
/// plane, from the first target update to the last (at least 1 s).
pub fn write_run_html(
    dir: &std::path::Path,
    report: &RunReport,
    deployment: &Deployment,
    targets: &[Target],
) -> anyhow::Result<()> {
    use boresight_report::{FusionRun, ReportData};
    let start_utc_ns = targets.iter().map(|t| t.time_utc_ns).min().unwrap_or(0);
    let end_utc_ns = targets
        .iter()
        .map(|t| t.time_utc_ns)
        .max()
        .unwrap_or(start_utc_ns);
    let frame = Frame {
        sites: deployment.sites(),
        origin: deployment.origin,
        start_utc_ns,
        duration_s: ((end_utc_ns - start_utc_ns) as f64 * 1e-9).max(1.0),
    };
    let fusion = [FusionRun {
        key: "corrected_tight_gate",
        title: "corrected + tight gate",
        targets,
    }];
    let data = ReportData {
        report: PageReport::Run(report),
        frame: &frame,
        plots: &[],
        fusion: &fusion,
        truth: None,
    };
    boresight_report::write_report(dir, &data)
        .map_err(|e| anyhow::anyhow!("writing the report to {}: {e}", dir.display()))
}
