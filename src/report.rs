//! The demo report (architecture.md, "The demo report"): one JSON object with
//! `--json`, the same content as text for a person otherwise.

use crate::roles::RoleStats;
use boresight_publisher::PublisherStats;
use boresight_scenario::{Batching, Scenario};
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

#[derive(Debug, Clone, Serialize)]
pub struct PlotCounts {
    pub published: u64,
    /// Received by every consumer (the smaller of the calibrator's and the integrator's count).
    pub received: u64,
    pub lost: u64,
    pub rejected: u64,
    pub calibrator_received: u64,
    pub integrator_received: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RadarReport {
    pub id: u16,
    pub name: String,
    pub injected_azimuth_bias_deg: f64,
    pub plots_published: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub scenario: ScenarioSummary,
    pub wall_s: f64,
    pub plots: PlotCounts,
    pub radars: Vec<RadarReport>,
    pub processes: ProcessReport,
}

#[derive(Debug, Clone, Serialize)]
pub struct ProcessReport {
    pub publishers: Vec<PublisherStats>,
    pub calibrator: RoleStats,
    pub integrator: RoleStats,
}

pub fn build(
    scenario: &Scenario,
    publishers: &[PublisherStats],
    calibrator: &RoleStats,
    integrator: &RoleStats,
    wall_s: f64,
) -> Report {
    let published: u64 = publishers.iter().map(|p| p.plots_published).sum();
    let received = calibrator.plots_received.min(integrator.plots_received);
    let aircraft = scenario.targets.len() + scenario.traffic.as_ref().map_or(0, |t| t.count as usize);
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
        plots: PlotCounts {
            published,
            received,
            lost: published.saturating_sub(received),
            rejected: calibrator.plots_rejected.max(integrator.plots_rejected),
            calibrator_received: calibrator.plots_received,
            integrator_received: integrator.plots_received,
        },
        radars: scenario
            .radars
            .iter()
            .map(|r| RadarReport {
                id: r.site.id,
                name: r.site.name.clone(),
                injected_azimuth_bias_deg: r.azimuth_bias_deg,
                plots_published: publishers.iter().filter(|p| p.radar_id == r.site.id).map(|p| p.plots_published).sum(),
            })
            .collect(),
        processes: ProcessReport {
            publishers: publishers.to_vec(),
            calibrator: calibrator.clone(),
            integrator: integrator.clone(),
        },
    }
}

/// The report for a person.
pub fn render_text(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "boresight demo: seed {}, {:.0} s simulated, {} radars, {} aircraft, {:.2} s wall",
        r.scenario.seed, r.scenario.duration_s, r.scenario.radars, r.scenario.aircraft, r.wall_s
    );
    let _ = writeln!(
        s,
        "plots: {} published, {} received, {} lost, {} rejected",
        r.plots.published, r.plots.received, r.plots.lost, r.plots.rejected
    );
    let _ = writeln!(s, "{:>5} {:>6} {:>14} {:>8}", "radar", "name", "injected [deg]", "plots");
    for radar in &r.radars {
        let _ = writeln!(
            s,
            "{:>5} {:>6} {:>+14.3} {:>8}",
            radar.id, radar.name, radar.injected_azimuth_bias_deg, radar.plots_published
        );
    }
    s
}
