//! `boresight bench throughput`.
//!
//! **Pipeline.** For one-plot samples and per-sector slices, with 100, 1,000 and
//! 10,000 simultaneous aircraft: the bench publisher (all radars of the scenario
//! from one process, merged in measurement-time order) sends as fast as the
//! consumers take the plots — iceoryx2 back-pressure, so nothing is ever
//! dropped — for `duration_s` of wall time, through the real `calibrator` and
//! `integrator` (live) roles to this process subscribed to the targets. The
//! rate is the plots published over the time from the first send to the receipt
//! of the last target update; the run counts only when it lost nothing: every
//! plot published was received by both consumers, and every target update the
//! integrator published was received here. When the simulated stream is shorter
//! than the run it is replayed, shifted in time (sequence numbers continue), so
//! tracks restart once per replay.
//!
//! **Integrator cost per plot.** In-process: a fresh [`Tracker`] with converged
//! corrections for every radar takes the same merged stream batch by batch
//! ([`Tracker::process_batch`]); the first scans (track initiation) are
//! processed untimed, the rest timed; scenarios of one duration for every size
//! (see [`integrator_cost`]).
//!
//! Scenarios: the default scenario's three radars and [`peer::BENCH_DENSITY_PER_KM2`]
//! (the picture grows in area, not in density).

use crate::peer::{
    self, write_bench_scenario, MergedStream, Pacing, PeerRole, Placement, PublishConfig,
    PublishReport, RunDir,
};
use anyhow::{bail, Context as _};
use boresight_calibrator::CalibratorReport;
use boresight_integrator::{CorrectionTable, IntegratorReport, Tracker, TrackerConfig};
use boresight_lifecycle::{last_json_line, STOP_GRACE};
use boresight_scenario::{Batching, Scenario};
use boresight_wire::services::{Services, TARGETS_SERVICE};
use boresight_wire::{Correction, CorrectionState, Plot, RadarSet, TargetStatus};
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Goal: sector slices carried end to end, without loss, at this rate or more.
pub const GOAL_SLICES_PLOTS_PER_S: f64 = 1_000_000.0;
/// Goal: integrator cost per plot at 10,000 aircraft at most this times that at 100, so that
/// the cost per plot grows far slower than the picture (100 times the tracks).
pub const GOAL_COST_RATIO: f64 = 2.0;
/// Simulated seconds processed untimed before the integrator's cost is timed (≈ 4 scans).
pub const COST_WARMUP_S: f64 = 20.0;
/// Simulated seconds of every cost scenario (warm-up included).
pub const COST_DURATION_S: f64 = 60.0;

#[derive(Debug, Clone)]
pub struct ThroughputArgs {
    pub exe: PathBuf,
    /// Wall seconds of each pipeline run.
    pub duration_s: f64,
    pub aircraft: Vec<u32>,
    pub batchings: Vec<Batching>,
    /// Timed plots of the in-process cost measurement, about.
    pub cost_plots: u64,
    /// Skip the multi-process runs (cost only).
    pub pipeline: bool,
}

impl ThroughputArgs {
    pub fn new(exe: PathBuf) -> Self {
        Self {
            exe,
            duration_s: 10.0,
            aircraft: vec![100, 1_000, 10_000],
            batchings: vec![Batching::Plot, Batching::Sector],
            cost_plots: 300_000,
            pipeline: true,
        }
    }
}

pub fn batching_name(b: Batching) -> &'static str {
    match b {
        Batching::Plot => "plot",
        Batching::Sector => "sector",
    }
}

/// One pipeline run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PipelineRun {
    pub aircraft: u32,
    pub batching: String,
    /// Plots published over the time from the first send until both consumers were done
    /// (the last target update received here, the calibrator's exit after its last plot).
    pub plots_per_s: f64,
    /// The same until the last target update only (the integrator's path).
    pub integrator_plots_per_s: f64,
    /// How long the publisher sent (back-pressure paces it to the slowest live consumer).
    pub publish_s: f64,
    pub zero_loss: bool,
    pub plots_published: u64,
    pub batches_published: u64,
    pub wall_s: f64,
    pub integrator_plots_received: u64,
    pub integrator_lost: u64,
    /// The integrator's out-of-sequence plots and exactly predicted candidates per plot.
    pub integrator_out_of_sequence: u64,
    pub integrator_candidates_predicted_per_plot: f64,
    pub calibrator_plots_received: u64,
    pub calibrator_lost: u64,
    pub target_updates_published: u64,
    pub target_updates_received: u64,
    /// Whether the integrator's end-of-stream batch arrived, and whether the only target
    /// updates missing are its final retirement of the tracks alive at the end (lost with
    /// the integrator's exit, see `peer::Collected::end_seen`; not a loss during the run).
    pub end_of_stream_received: bool,
    pub final_retirement_lost: bool,
    pub stalled_discards: u64,
    /// Replays of the simulated stream (tracks restart at each).
    pub replays: u64,
    /// CPU seconds of each process over the run.
    pub cpu_s: Vec<(String, f64)>,
    /// The integrator's CPU time per plot in the pipeline, µs.
    pub integrator_cpu_us_per_plot: f64,
    pub calibrator_cpu_us_per_plot: f64,
}

/// The integrator's in-process cost at one size.
#[derive(Debug, Clone, Default, Serialize)]
pub struct IntegratorCost {
    pub aircraft: u32,
    pub batching: String,
    pub plots_timed: u64,
    pub ns_per_plot: f64,
    /// Tracks alive at the end, and the share of timed plots that updated a track.
    pub tracks: usize,
    pub associated_fraction: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct ThroughputGoals {
    /// The lowest slice rate over the sizes, and whether it reaches 1,000,000 plots/s.
    pub slices_min_plots_per_s: f64,
    pub slices_reach_1m_plots_per_s: bool,
    /// Cost per plot at the largest size over that at the smallest, per batching.
    pub cost_ratio_largest_to_smallest: Vec<(String, f64)>,
    pub cost_within_2x: bool,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct ThroughputReport {
    pub nproc: usize,
    pub duration_s: f64,
    pub pipeline: Vec<PipelineRun>,
    pub integrator_cost: Vec<IntegratorCost>,
    pub goals: ThroughputGoals,
}

pub fn run(args: &ThroughputArgs) -> anyhow::Result<ThroughputReport> {
    let mut report = ThroughputReport {
        nproc: peer::nproc(),
        duration_s: args.duration_s,
        ..Default::default()
    };
    for &n in &args.aircraft {
        for &b in &args.batchings {
            let c = integrator_cost(n, b, args.cost_plots)
                .with_context(|| format!("integrator cost, {n} aircraft, {}", batching_name(b)))?;
            eprintln!(
                "bench throughput: integrator {n} aircraft, {}: {:.0} ns/plot",
                batching_name(b),
                c.ns_per_plot
            );
            report.integrator_cost.push(c);
        }
    }
    if args.pipeline {
        for &n in &args.aircraft {
            for &b in &args.batchings {
                let r = pipeline_run(args, n, b)
                    .with_context(|| format!("pipeline, {n} aircraft, {}", batching_name(b)))?;
                eprintln!(
                    "bench throughput: pipeline {n} aircraft, {}: {:.0} plots/s, zero loss: {}",
                    batching_name(b),
                    r.plots_per_s,
                    r.zero_loss
                );
                report.pipeline.push(r);
            }
        }
    }
    let slices: Vec<f64> = report
        .pipeline
        .iter()
        .filter(|r| r.batching == "sector")
        .map(|r| if r.zero_loss { r.plots_per_s } else { 0.0 })
        .collect();
    report.goals.slices_min_plots_per_s = slices.iter().copied().fold(f64::INFINITY, f64::min);
    if slices.is_empty() {
        report.goals.slices_min_plots_per_s = 0.0;
    }
    report.goals.slices_reach_1m_plots_per_s =
        !slices.is_empty() && report.goals.slices_min_plots_per_s >= GOAL_SLICES_PLOTS_PER_S;
    let (small, large) = (
        args.aircraft.iter().min().copied(),
        args.aircraft.iter().max().copied(),
    );
    for &b in &args.batchings {
        let cost = |n: Option<u32>| {
            report
                .integrator_cost
                .iter()
                .find(|c| Some(c.aircraft) == n && c.batching == batching_name(b))
                .map(|c| c.ns_per_plot)
        };
        if let (Some(s), Some(l)) = (cost(small), cost(large)) {
            report
                .goals
                .cost_ratio_largest_to_smallest
                .push((batching_name(b).into(), l / s));
        }
    }
    report.goals.cost_within_2x = !report.goals.cost_ratio_largest_to_smallest.is_empty()
        && report
            .goals
            .cost_ratio_largest_to_smallest
            .iter()
            .all(|(_, r)| *r <= GOAL_COST_RATIO);
    Ok(report)
}

/// A converged correction table that removes every radar's injected bias (the calibrator's
/// steady state), so the gates are the tight ones of the product.
pub fn converged_table(scenario: &Scenario) -> CorrectionTable {
    let radars = RadarSet::new(scenario.radar_ids());
    let mut table = CorrectionTable::new(radars);
    for r in &scenario.radars {
        let c = Correction {
            epoch: 1,
            valid_from_utc_ns: scenario.start_utc_ns,
            azimuth_correction_rad: -r.azimuth_bias_deg.to_radians(),
            azimuth_sigma_rad: 0.005f64.to_radians(),
            crlb_sigma_rad: 0.005f64.to_radians(),
            running_mean_correction_rad: -r.azimuth_bias_deg.to_radians(),
            running_mean_sigma_rad: 0.005f64.to_radians(),
            samples_used: 1_000,
            radar_id: r.site.id,
            state: CorrectionState::Converged as u8,
            ..Correction::default()
        };
        let _ = table.update(&c);
    }
    table
}

/// Simulated seconds that give about `plots` plots with `aircraft` aircraft.
fn duration_for(plots: u64, aircraft: u32, min_s: f64, max_s: f64) -> f64 {
    (plots as f64 / (peer::PLOTS_PER_AIRCRAFT_S * f64::from(aircraft.max(1)))).clamp(min_s, max_s)
}

/// The integrator's processing cost per plot, in-process. Every scenario lasts
/// [`COST_DURATION_S`] whatever its size: a random aircraft's flight crosses the traffic
/// area over the scenario's duration, so a longer scenario spreads a small picture over a
/// larger area (it would be sparser, hence cheaper per plot, than the large one). Small
/// pictures are measured over several seeds until about `plots` plots were timed.
pub fn integrator_cost(
    aircraft: u32,
    batching: Batching,
    plots: u64,
) -> anyhow::Result<IntegratorCost> {
    let run = RunDir::new("c")?;
    let mut timed = 0u64;
    let mut associated = 0u64;
    let mut elapsed = Duration::ZERO;
    let mut tracks = 0usize;
    let mut seed = 1u64;
    while timed < plots && seed <= 64 {
        let (_, scenario) = peer::write_bench_scenario_seeded(
            run.dir(),
            "cost.toml",
            aircraft,
            COST_DURATION_S,
            batching,
            seed,
        )?;
        seed += 1;
        let stream = MergedStream::of(&scenario)?;
        let mut tracker = Tracker::new(
            scenario.sites(),
            scenario.origin,
            TrackerConfig::corrected_tight_gate(),
        )?;
        let table = converged_table(&scenario);
        let timed_from = scenario.start_utc_ns + (COST_WARMUP_S * 1e9) as i64;
        let batches: Vec<&[Plot]> = stream
            .batches
            .iter()
            .map(|(_, b)| b.plots.as_slice())
            .filter(|p| !p.is_empty())
            .collect();
        let split = batches
            .iter()
            .position(|b| b[0].measured_utc_ns >= timed_from)
            .unwrap_or(batches.len());
        for b in &batches[..split] {
            let _ = tracker.process_batch(b, &table);
        }
        let before = tracker.stats().plots_associated;
        let start = Instant::now();
        for b in &batches[split..] {
            std::hint::black_box(tracker.process_batch(b, &table));
        }
        elapsed += start.elapsed();
        timed += batches[split..].iter().map(|b| b.len() as u64).sum::<u64>();
        associated += tracker.stats().plots_associated - before;
        tracks = tracks.max(tracker.track_count());
    }
    if timed == 0 {
        bail!("no plots after the warm-up");
    }
    Ok(IntegratorCost {
        aircraft,
        batching: batching_name(batching).into(),
        plots_timed: timed,
        ns_per_plot: elapsed.as_nanos() as f64 / timed as f64,
        tracks,
        associated_fraction: associated as f64 / timed as f64,
    })
}

/// One saturating pipeline run.
pub fn pipeline_run(
    args: &ThroughputArgs,
    aircraft: u32,
    batching: Batching,
) -> anyhow::Result<PipelineRun> {
    let run = RunDir::new("t")?;
    let duration_s = duration_for(1_000_000, aircraft, 60.0, 300.0);
    let (path, _) =
        write_bench_scenario(run.dir(), "throughput.toml", aircraft, duration_s, batching)?;
    let services = Services::open(&run.prefix, "bench_targets")?;
    let mut subscriber = services.target_receiver()?;
    let listener = services.listener(&services.targets_event, TARGETS_SERVICE)?;
    let role_args = |role: &str, extra: &[&str]| peer::role_args(role, &run.prefix, &path, extra);
    let free = Placement::default();
    let mut peers = vec![
        peer::spawn_placed("calibrator", &args.exe, &role_args("calibrator", &[]), free)?,
        peer::spawn_placed(
            "integrator",
            &args.exe,
            &role_args(
                "integrator",
                &["--mode", "live", "--wait-target-subscribers", "1"],
            ),
            free,
        )?,
    ];
    let cfg = PublishConfig {
        prefix: run.prefix.clone(),
        scenario: path.clone(),
        wait_subscribers: 2,
        pacing: Pacing::Saturate {
            duration_s: args.duration_s,
        },
    };
    peers.push(peer::spawn_peer(
        "publisher",
        &args.exe,
        &PeerRole::Publish(cfg),
        free,
    )?);

    let mut targets_received = 0u64;
    let mut last_target_ns = 0u64;
    // Generation of the stream, the handshake, the run and the drain.
    let deadline = Duration::from_secs_f64(args.duration_s * 3.0 + 300.0);
    let cpu_before = thread_cpu_s();
    // Track ids seen and deleted: the tracks alive when the streams ended.
    let mut alive = std::collections::HashSet::new();
    let collected = peer::collect_targets(
        &listener,
        &mut subscriber,
        false,
        &mut peers,
        deadline,
        |now, _published, targets| {
            targets_received += targets.len() as u64;
            for t in targets {
                if t.status() == Some(TargetStatus::Deleted) {
                    alive.remove(&t.track_id);
                } else {
                    alive.insert(t.track_id);
                    last_target_ns = now;
                }
            }
        },
    )?;
    let mut failure = collected.failure;
    let subscriber_cpu = thread_cpu_s() - cpu_before;
    let mut outputs = Vec::new();
    let mut cpu_s = Vec::new();
    let mut calibrator_end_ns = 0;
    for p in &mut peers {
        // The calibrator orders plots behind the watermarks in memory (its intake takes every
        // batch at once, so it never holds the publisher back): it may still be working.
        let patience = if p.name() == "calibrator" {
            deadline
        } else {
            Duration::from_secs(60)
        };
        let (exit, out) = p.finish(patience, STOP_GRACE);
        if p.name() == "calibrator" {
            calibrator_end_ns = exit.ended_mono_ns;
        }
        if !exit.success() && failure.is_none() {
            failure = Some(format!("{} failed", p.name()));
        }
        cpu_s.push((p.name().to_string(), exit.cpu.total_s()));
        outputs.push(out);
    }
    cpu_s.push(("target subscriber".into(), subscriber_cpu));
    drop(peers);
    if let Some(f) = failure {
        bail!("{f}");
    }
    let line = |i: usize, name: &str| -> anyhow::Result<String> {
        Ok(last_json_line(&outputs[i])
            .with_context(|| format!("{name} printed no result"))?
            .to_string())
    };
    let calibrator: CalibratorReport =
        serde_json::from_str(&line(0, "calibrator")?).context("calibrator's result")?;
    let integrator: IntegratorReport =
        serde_json::from_str(&line(1, "integrator")?).context("integrator's result")?;
    let publisher: PublishReport =
        serde_json::from_str(&line(2, "publisher")?).context("publisher's result")?;
    let published = publisher.plots_published;
    // End to end: until the last target update arrived here and the calibrator, the other
    // consumer, finished the last plot (it exits once every stream ended and was processed).
    let integrator_s = last_target_ns.saturating_sub(publisher.first_send_mono_ns) as f64 * 1e-9;
    let wall_s = last_target_ns
        .max(calibrator_end_ns)
        .saturating_sub(publisher.first_send_mono_ns) as f64
        * 1e-9;
    let publish_s = publisher
        .last_send_mono_ns
        .saturating_sub(publisher.first_send_mono_ns) as f64
        * 1e-9;
    // Target updates not received: none, or (see `peer::Collected::end_seen`) exactly the
    // final retirement of the tracks alive at the end, lost with the integrator's exit.
    let targets_missing = integrator
        .target_updates_published
        .saturating_sub(targets_received);
    let final_retirement_lost =
        !collected.end_seen && targets_missing > 0 && targets_missing == alive.len() as u64;
    let zero_loss = integrator.lost == 0
        && integrator.plots_received == published
        && calibrator.lost == 0
        && calibrator.plots_received == published
        && (targets_missing == 0 || final_retirement_lost)
        && publisher.stalled_discards == 0
        && integrator.target_stalled_discards == 0;
    let cpu_of = |name: &str| {
        cpu_s
            .iter()
            .find(|(n, _)| n == name)
            .map_or(0.0, |(_, c)| *c)
    };
    let per_plot = |c: f64| {
        if published > 0 {
            c / published as f64 * 1e6
        } else {
            0.0
        }
    };
    drop(subscriber);
    drop(listener);
    drop(services);
    Ok(PipelineRun {
        aircraft,
        batching: batching_name(batching).into(),
        plots_per_s: if wall_s > 0.0 {
            published as f64 / wall_s
        } else {
            0.0
        },
        integrator_plots_per_s: if integrator_s > 0.0 {
            published as f64 / integrator_s
        } else {
            0.0
        },
        publish_s,
        zero_loss,
        plots_published: published,
        batches_published: publisher.batches,
        wall_s,
        integrator_plots_received: integrator.plots_received,
        integrator_lost: integrator.lost,
        integrator_out_of_sequence: integrator.plots_out_of_sequence,
        integrator_candidates_predicted_per_plot: integrator.candidates_predicted as f64
            / integrator.plots_received.max(1) as f64,
        calibrator_plots_received: calibrator.plots_received,
        calibrator_lost: calibrator.lost,
        target_updates_published: integrator.target_updates_published,
        target_updates_received: targets_received,
        end_of_stream_received: collected.end_seen,
        final_retirement_lost,
        stalled_discards: publisher.stalled_discards,
        replays: publisher.replays,
        integrator_cpu_us_per_plot: per_plot(cpu_of("integrator")),
        calibrator_cpu_us_per_plot: per_plot(cpu_of("calibrator")),
        cpu_s,
    })
}

/// CPU seconds of the calling thread so far.
fn thread_cpu_s() -> f64 {
    // SAFETY: getrusage of the calling thread into a zeroed struct we own.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut u) } != 0 {
        return 0.0;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

pub fn render_text(r: &ThroughputReport) -> String {
    let mut s = format!(
        "throughput end to end, {} s per run, nproc {}\n",
        r.duration_s, r.nproc
    );
    s.push_str(&format!(
        "{:>9} {:>8} {:>12} {:>14} {:>10} {:>10} {:>9} {:>12} {:>12}\n",
        "aircraft",
        "batching",
        "plots/s",
        "integ plots/s",
        "zero loss",
        "plots",
        "wall s",
        "integ µs/pl",
        "calib µs/pl"
    ));
    for p in &r.pipeline {
        s.push_str(&format!(
            "{:>9} {:>8} {:>12.0} {:>14.0} {:>10} {:>10} {:>9.1} {:>12.2} {:>12.2}\n",
            p.aircraft,
            p.batching,
            p.plots_per_s,
            p.integrator_plots_per_s,
            p.zero_loss,
            p.plots_published,
            p.wall_s,
            p.integrator_cpu_us_per_plot,
            p.calibrator_cpu_us_per_plot
        ));
    }
    s.push_str("integrator cost per plot, in-process (Tracker::process_batch)\n");
    s.push_str(&format!(
        "{:>9} {:>8} {:>12} {:>10} {:>8} {:>11}\n",
        "aircraft", "batching", "ns/plot", "plots", "tracks", "associated"
    ));
    for c in &r.integrator_cost {
        s.push_str(&format!(
            "{:>9} {:>8} {:>12.0} {:>10} {:>8} {:>10.1}%\n",
            c.aircraft,
            c.batching,
            c.ns_per_plot,
            c.plots_timed,
            c.tracks,
            c.associated_fraction * 100.0
        ));
    }
    let g = &r.goals;
    s.push_str(&format!(
        "slices ≥ 1,000,000 plots/s with zero loss: {} (lowest {:.0} plots/s)\n",
        if g.slices_reach_1m_plots_per_s {
            "met"
        } else {
            "missed"
        },
        g.slices_min_plots_per_s
    ));
    for (b, ratio) in &g.cost_ratio_largest_to_smallest {
        s.push_str(&format!(
            "integrator cost largest/smallest picture ({b}): {ratio:.2} (goal ≤ 2)\n"
        ));
    }
    s
}
