//! The consumer roles' process shells: intake of plots behind the per-radar
//! watermarks, counting. (The calibration and fusion engines plug in here.)

use boresight_scenario::Scenario;
use boresight_wire::consumer::{Delivery, IntakeEnd, IntakeStats, PlotIntake, PlotSink};
use boresight_wire::{Plot, RadarSet, Services};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorMode {
    Live,
    Deterministic,
}

/// How long a silent radar may hold the others back in deterministic mode.
pub const DETERMINISTIC_MAX_WAIT: Duration = Duration::from_secs(10);

/// What a consumer role reports when it ends (its last line of standard output with `--json`).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct RoleStats {
    pub role: String,
    pub ended: String,
    pub batches: u64,
    pub plots_received: u64,
    pub plots_accepted: u64,
    pub plots_rejected: u64,
    pub rejected_by_reason: Vec<(String, u64)>,
    pub plots_published_by_radars: u64,
    pub lost: u64,
    pub sequence_gaps: u64,
    pub late_plots: u64,
    pub stall_releases: u64,
    /// Plots delivered out of global time order (0 in deterministic mode).
    pub out_of_order: u64,
    /// FNV-1a hash of the delivered plot sequence (radar, sequence, time): equal on equal runs.
    pub delivery_digest: String,
    pub wall_s: f64,
}

impl RoleStats {
    fn from_intake(role: &str, end: IntakeEnd, s: &IntakeStats, counter: &Counter, wall_s: f64) -> Self {
        Self {
            role: role.into(),
            ended: match end {
                IntakeEnd::AllStreamsEnded => "all_streams_ended".into(),
                IntakeEnd::Terminated => "terminated".into(),
            },
            batches: s.batches,
            plots_received: s.plots_received,
            plots_accepted: s.plots_accepted,
            plots_rejected: s.rejected_total(),
            rejected_by_reason: s.rejected_by_reason().into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
            plots_published_by_radars: s.published_total(),
            lost: s.lost(),
            sequence_gaps: s.sequence_gaps,
            late_plots: s.late_plots,
            stall_releases: s.stall_releases,
            out_of_order: counter.out_of_order,
            delivery_digest: format!("{:016x}", counter.digest),
            wall_s,
        }
    }
}

/// Counts delivered plots and hashes their order.
struct Counter {
    last_t: i64,
    out_of_order: u64,
    digest: u64,
}

impl Counter {
    fn new() -> Self {
        Self { last_t: i64::MIN, out_of_order: 0, digest: 0xcbf2_9ce4_8422_2325 }
    }
}

impl PlotSink for Counter {
    fn plots(&mut self, plots: &[Plot]) {
        for p in plots {
            if p.measured_utc_ns < self.last_t {
                self.out_of_order += 1;
            }
            self.last_t = self.last_t.max(p.measured_utc_ns);
            for v in [u64::from(p.radar_id), p.sequence, p.measured_utc_ns as u64] {
                self.digest = (self.digest ^ v).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
}

fn consume(role: &str, prefix: &str, scenario: &Scenario, delivery: Delivery) -> anyhow::Result<RoleStats> {
    let started = Instant::now();
    let services = Services::open(prefix, role)?;
    let radars = RadarSet::new(scenario.radar_ids());
    let mut intake = PlotIntake::new(&services, radars, delivery)?;
    let mut counter = Counter::new();
    let end = intake.run(&mut counter)?;
    Ok(RoleStats::from_intake(role, end, &intake.stats(), &counter, started.elapsed().as_secs_f64()))
}

pub fn run_integrator(prefix: &str, scenario: &Scenario, mode: IntegratorMode) -> anyhow::Result<RoleStats> {
    let delivery = match mode {
        IntegratorMode::Live => Delivery::Live,
        IntegratorMode::Deterministic => Delivery::Deterministic { max_wait: DETERMINISTIC_MAX_WAIT },
    };
    consume("integrator", prefix, scenario, delivery)
}

pub fn print_role_stats(role: &str, stats: &RoleStats, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(stats)?);
    } else {
        eprintln!(
            "{role}: {} plots received, {} accepted, {} rejected, {} lost, in {:.2} s",
            stats.plots_received, stats.plots_accepted, stats.plots_rejected, stats.lost, stats.wall_s
        );
    }
    Ok(())
}
