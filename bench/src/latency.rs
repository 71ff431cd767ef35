//! `boresight bench latency`: three latency measurements in one
//! run, each an HDR histogram of at least `samples` one-way latencies after a
//! warm-up, all on CLOCK_MONOTONIC (comparable across processes on one host).
//!
//! - `iceoryx2_hop`: one [`Plot`](boresight_wire::Plot) from a sender process to
//!   this process over the plots service of one radar (the pipeline's own
//!   service, QoS and [`send`](boresight_publisher::run::send)), woken as the
//!   pipeline's consumers are: a WaitSet on the plots event's listener. Latency =
//!   receipt − the plot's `published_mono_ns`. The receiver answers every plot
//!   (a pong over a second pub/sub + event) and the sender waits for it, so one
//!   plot is in flight at a time: latency, never queueing.
//! - `udp_hop`: the same plot between two processes over UDP loopback, CAT048
//!   encoded (boresight's own ASTERIX codec; the send time travels in the SP
//!   field), blocking `recv`; latency = decoded on receipt − taken before
//!   encoding. Same ping-pong.
//! - `pipeline`: a bench publisher (one process for all radars of a scenario:
//!   the publisher role's `send`, `Services`, `simulated_batches` and handshake,
//!   one-plot samples paced by a rate limiter) → the real `integrator` role in
//!   live mode → this process subscribed to the fused targets, with the real
//!   `calibrator` role consuming the same plots. Latency = receipt of the target
//!   update whose newest plot is the plot − the plot's publication. Every
//!   measured plot must come back in a target update.
//!
//! Knobs ([`Knobs`]): CPU affinity and SCHED_FIFO when permitted (never
//! required, and reported), no busy polling unless `spin` (which makes this
//! process and the hop senders spin on their subscribers; the roles always block
//! in their WaitSet). Placement: every process of a measured path on one CPU
//! (the last), each stage at a higher SCHED_FIFO priority than the one that
//! wakes it, so a wake-up is a context switch on that CPU; the calibrator, off
//! the measured path, on CPU 0 at normal priority. On a virtual machine a wake-up
//! across vCPUs costs tens of microseconds (an interrupt to a halted vCPU),
//! more than the hop itself. With `spin`, a spinning process gets a CPU of its
//! own where it can (the hop sender, this subscriber: CPU 0) and no real-time
//! priority; the blocking ones keep theirs.

use crate::peer::{
    self, histogram, knob_report, place_self, spawn_peer, unplace_self, write_bench_scenario,
    IoxReceiver, KnobReport, Knobs, Pacing, PeerRole, PublishConfig, PublishReport, RunDir,
    UdpReceiver,
};
use anyhow::{bail, Context as _};
use boresight_calibrator::CalibratorReport;
use boresight_integrator::IntegratorReport;
use boresight_lifecycle::{last_json_line, ManagedProcess, STOP_GRACE};
use boresight_scenario::Batching;
use boresight_wire::percentiles::NS_PER_US;
use boresight_wire::services::{Services, TARGETS_SERVICE};
use boresight_wire::Percentiles;
use boresight_wire::TargetStatus;
use serde::Serialize;
use std::collections::HashSet;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Goal: `pipeline.p50 ≤ 2 × (2 × iceoryx2_hop.p50)`, i.e. the intake, tracking and
/// publication between the pipeline's two hops cost no more than the two hops themselves.
pub const GOAL_P50_RATIO: f64 = 2.0;
/// Goal: `pipeline.p99 < udp_hop.p99`: the whole fusion path over shared memory has a shorter
/// tail than one bare UDP hop, the transport a fusion computer would otherwise use.
pub const GOAL_P99_RATIO: f64 = 1.0;

/// What to run.
#[derive(Debug, Clone)]
pub struct LatencyArgs {
    /// The `boresight` binary (peers and roles are started from it).
    pub exe: PathBuf,
    /// Measured samples per part (after the warm-up).
    pub samples: u64,
    /// Unmeasured samples first (default: a tenth of `samples`, at least 100).
    pub warmup: Option<u64>,
    pub knobs: Knobs,
    /// The pipeline's rate limiter: one plot every this many microseconds.
    pub interval_us: f64,
    /// Aircraft of the pipeline's scenario (the default scenario's three radars).
    pub aircraft: u32,
}

impl LatencyArgs {
    pub fn new(exe: PathBuf) -> Self {
        Self {
            exe,
            samples: 100_000,
            warmup: None,
            knobs: Knobs {
                affinity: true,
                realtime: true,
                spin: false,
            },
            interval_us: 200.0,
            aircraft: 1_000,
        }
    }
    fn warmup(&self) -> u64 {
        self.warmup.unwrap_or((self.samples / 10).max(100))
    }
}

/// One hop's bookkeeping.
#[derive(Debug, Clone, Default, Serialize)]
pub struct HopDetails {
    pub warmup: u64,
    pub sent: u64,
    pub received: u64,
    pub wall_s: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct PipelineDetails {
    pub aircraft: u32,
    pub radars: usize,
    pub interval_us: f64,
    pub warmup: u64,
    /// Plots published after the warm-up, and how many of them came back in a target update.
    pub plots_measured: u64,
    pub plots_received: u64,
    pub plots_missing: u64,
    /// Plot slots the rate limiter sent more than one interval late (the publisher was late).
    pub late_slots: u64,
    pub integrator_plots_received: u64,
    pub integrator_lost: u64,
    pub integrator_rejected: u64,
    pub calibrator_plots_received: u64,
    pub calibrator_lost: u64,
    /// Where each process ran: `cpuN`/`any`, `fifo`/`other`, as read back from the kernel.
    pub placement: Vec<(String, String)>,
    /// CPU seconds of each process over the run.
    pub cpu_s: Vec<(String, f64)>,
    pub wall_s: f64,
    /// The pipeline's latency in two stages: the plot's publication → the integrator's
    /// publication of the target slice holding it (hop 1 + the integrator's work), and that
    /// → this subscriber's receipt (hop 2).
    pub plot_to_integrator_publish: Percentiles,
    pub integrator_publish_to_receipt: Percentiles,
    /// The integrator's own split of its part (its report, over the whole run with the
    /// warm-up): plot publication → taken in, taken in → updates sent.
    pub integrator_arrival_us: Percentiles,
    pub integrator_processing_us: Percentiles,
    pub integrator_tracking_us: Percentiles,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Goals {
    /// `pipeline.p50 ≤ 2 × (2 × iceoryx2_hop.p50)`.
    pub pipeline_p50_within_twice_two_hops: bool,
    /// `pipeline.p99 < udp_hop.p99`.
    pub pipeline_p99_below_udp_hop_p99: bool,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Details {
    pub iceoryx2_hop: HopDetails,
    pub udp_hop: HopDetails,
    pub pipeline: PipelineDetails,
}

/// The result: `--json` prints this object. Latencies in microseconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LatencyReport {
    pub unit: String,
    pub iceoryx2_hop: Percentiles,
    pub udp_hop: Percentiles,
    pub pipeline: Percentiles,
    /// `pipeline.p50 / (2 × iceoryx2_hop.p50)` (goal ≤ 2).
    pub ratio_pipeline_p50_to_2x_iceoryx2_hop_p50: f64,
    /// `pipeline.p99 / udp_hop.p99` (goal < 1).
    pub ratio_pipeline_p99_to_udp_hop_p99: f64,
    pub goals: Goals,
    pub knobs: KnobReport,
    pub details: Details,
}

/// Runs the three measurements, one after the other.
pub fn run(args: &LatencyArgs) -> anyhow::Result<LatencyReport> {
    let knobs = knob_report(&args.knobs);
    let (iceoryx2_hop, iox) = iceoryx2_hop(args, &knobs).context("iceoryx2_hop")?;
    let (udp_hop, udp) = udp_hop(args, &knobs).context("udp_hop")?;
    let (pipeline, pipe) = pipeline(args, &knobs).context("pipeline")?;
    let r50 = pipeline.p50 / (2.0 * iceoryx2_hop.p50);
    let r99 = pipeline.p99 / udp_hop.p99;
    Ok(LatencyReport {
        unit: "us".into(),
        iceoryx2_hop,
        udp_hop,
        pipeline,
        ratio_pipeline_p50_to_2x_iceoryx2_hop_p50: r50,
        ratio_pipeline_p99_to_udp_hop_p99: r99,
        goals: Goals {
            pipeline_p50_within_twice_two_hops: r50 <= GOAL_P50_RATIO,
            pipeline_p99_below_udp_hop_p99: r99 < GOAL_P99_RATIO,
        },
        knobs,
        details: Details {
            iceoryx2_hop: iox,
            udp_hop: udp,
            pipeline: pipe,
        },
    })
}

/// Sender and receiver (this thread) on the path CPU, the receiver preempting the sender.
fn iceoryx2_hop(args: &LatencyArgs, kr: &KnobReport) -> anyhow::Result<(Percentiles, HopDetails)> {
    let cpu = peer::path_cpu();
    let run = RunDir::new("h")?;
    let warmup = args.warmup();
    let count = warmup + args.samples;
    let receiver = IoxReceiver::new(&run.prefix)?;
    let role = PeerRole::IoxSender {
        prefix: run.prefix.clone(),
        count,
        spin: args.knobs.spin,
    };
    let started = Instant::now();
    // Spinning, sender and receiver need a CPU each; blocking, they share the path CPU.
    let spin = args.knobs.spin;
    let sender_cpu = if spin { peer::spin_cpu() } else { cpu };
    let mut sender = spawn_peer(
        "iceoryx2 hop sender",
        &args.exe,
        &role,
        args.knobs.placement(kr, sender_cpu, Some(0), spin),
    )?;
    let mut hist = histogram();
    place_self(&args.knobs.placement(kr, cpu, Some(1), spin));
    let received = receiver.run(warmup, args.knobs.spin, &mut hist, || {
        sender.poll().is_none()
    });
    unplace_self();
    let (exit, out) = sender.finish(Duration::from_secs(10), STOP_GRACE);
    let received = received?;
    let sent = sender_report(exit.success(), &out, "iceoryx2 hop sender")?;
    drop(receiver);
    Ok((
        Percentiles::of(&hist, NS_PER_US),
        HopDetails {
            warmup,
            sent,
            received,
            wall_s: started.elapsed().as_secs_f64(),
        },
    ))
}

fn udp_hop(args: &LatencyArgs, kr: &KnobReport) -> anyhow::Result<(Percentiles, HopDetails)> {
    let cpu = peer::path_cpu();
    let warmup = args.warmup();
    let count = warmup + args.samples;
    let receiver = UdpReceiver::new()?;
    let role = PeerRole::UdpSender {
        port: receiver.port()?,
        count,
    };
    let started = Instant::now();
    // UDP always blocks in recv (the baseline), so it may run at SCHED_FIFO even with --spin.
    let mut sender = spawn_peer(
        "UDP hop sender",
        &args.exe,
        &role,
        args.knobs.placement(kr, cpu, Some(0), false),
    )?;
    let mut hist = histogram();
    place_self(&args.knobs.placement(kr, cpu, Some(1), false));
    let received = receiver.run(warmup, &mut hist, || sender.poll().is_none());
    unplace_self();
    let (exit, out) = sender.finish(Duration::from_secs(10), STOP_GRACE);
    let received = received?;
    let sent = sender_report(exit.success(), &out, "UDP hop sender")?;
    Ok((
        Percentiles::of(&hist, NS_PER_US),
        HopDetails {
            warmup,
            sent,
            received,
            wall_s: started.elapsed().as_secs_f64(),
        },
    ))
}

fn sender_report(ok: bool, out: &str, name: &str) -> anyhow::Result<u64> {
    if !ok {
        bail!("{name} failed");
    }
    let line = last_json_line(out).with_context(|| format!("{name} printed no result"))?;
    let r: peer::SenderReport =
        serde_json::from_str(line).with_context(|| format!("{name}'s result"))?;
    Ok(r.sent)
}

/// Where each process of the pipeline runs: publisher → integrator → this subscriber on the
/// path CPU, each at a higher SCHED_FIFO priority than the stage that wakes it; the
/// calibrator (off the measured path) on CPU 0 at normal priority.
fn pipeline(args: &LatencyArgs, kr: &KnobReport) -> anyhow::Result<(Percentiles, PipelineDetails)> {
    let cpu = peer::path_cpu();
    let run = RunDir::new("p")?;
    let warmup = args.warmup();
    let needed = warmup + args.samples;
    let duration_s =
        needed as f64 / (peer::PLOTS_PER_AIRCRAFT_S * f64::from(args.aircraft.max(1))) * 1.2 + 30.0;
    let (path, scenario) = write_bench_scenario(
        run.dir(),
        "latency.toml",
        args.aircraft,
        duration_s,
        Batching::Plot,
    )?;
    let services = Services::open(&run.prefix, "bench_targets")?;
    // Subscribed before the integrator starts, so it sees every update.
    let mut subscriber = services.target_receiver()?;
    let listener = services.listener(&services.targets_event, TARGETS_SERVICE)?;
    let role_args = |role: &str, extra: &[&str]| peer::role_args(role, &run.prefix, &path, extra);
    let started = Instant::now();
    let mut peers: Vec<ManagedProcess> = Vec::new();
    peers.push(peer::spawn_placed(
        "calibrator",
        &args.exe,
        &role_args("calibrator", &[]),
        args.knobs.placement(kr, 0, None, false),
    )?);
    peers.push(peer::spawn_placed(
        "integrator",
        &args.exe,
        &role_args(
            "integrator",
            &["--mode", "live", "--wait-target-subscribers", "1"],
        ),
        args.knobs.placement(kr, cpu, Some(1), false),
    )?);
    let interval_ns = (args.interval_us * 1e3).round().max(1.0) as u64;
    let cfg = PublishConfig {
        prefix: run.prefix.clone(),
        scenario: path.clone(),
        wait_subscribers: 2,
        pacing: Pacing::Interval {
            interval_ns,
            warmup,
            measured: args.samples,
        },
    };
    peers.push(spawn_peer(
        "publisher",
        &args.exe,
        &PeerRole::Publish(cfg),
        args.knobs.placement(kr, cpu, Some(0), false),
    )?);
    let mut placement = Vec::new();
    std::thread::sleep(Duration::from_millis(50));
    for p in &peers {
        let (fifo, cpus) = peer::placement_seen(p.pid());
        placement.push((p.name().to_string(), placement_text(fifo, cpus)));
    }
    // Spinning, this subscriber leaves the path CPU to the integrator and spins beside the calibrator.
    let self_place = if args.knobs.spin {
        args.knobs.placement(kr, peer::spin_cpu(), Some(2), true)
    } else {
        args.knobs.placement(kr, cpu, Some(2), false)
    };
    place_self(&self_place);
    placement.push((
        "target subscriber".into(),
        placement_text(
            self_place.fifo_priority.is_some(),
            if self_place.cpu.is_some() {
                1
            } else {
                peer::nproc()
            },
        ),
    ));

    // (radar id, sequence, published, latency, integrator's publish time) of every target update.
    let mut seen: Vec<(u16, u64, u64, u64, u64)> = Vec::with_capacity(needed as usize + 1024);
    let deadline = Duration::from_secs_f64(needed as f64 * args.interval_us * 1e-6 * 4.0 + 180.0);
    let collected = peer::collect_targets(
        &listener,
        &mut subscriber,
        args.knobs.spin,
        &mut peers,
        deadline,
        |now, integrator_published, targets| {
            for t in targets {
                if t.validate().is_ok()
                    && t.status() != Some(TargetStatus::Deleted)
                    && t.newest_plot_published_mono_ns > 0
                {
                    seen.push((
                        t.newest_plot_radar_id,
                        t.newest_plot_sequence,
                        t.newest_plot_published_mono_ns,
                        now.saturating_sub(t.newest_plot_published_mono_ns).max(1),
                        integrator_published,
                    ));
                }
            }
        },
    )?;
    let mut failure = collected.failure;
    unplace_self();
    let mut outputs = Vec::new();
    let mut cpu_s = Vec::new();
    for p in &mut peers {
        let (exit, out) = p.finish(Duration::from_secs(30), STOP_GRACE);
        if !exit.success() && failure.is_none() {
            failure = Some(format!("{} failed", p.name()));
        }
        cpu_s.push((p.name().to_string(), exit.cpu.total_s()));
        outputs.push(out);
    }
    drop(peers);
    if let Some(f) = failure {
        bail!("{f}");
    }
    let parse_line = |i: usize, name: &str| -> anyhow::Result<String> {
        Ok(last_json_line(&outputs[i])
            .with_context(|| format!("{name} printed no result"))?
            .to_string())
    };
    let calibrator: CalibratorReport =
        serde_json::from_str(&parse_line(0, "calibrator")?).context("calibrator's result")?;
    let integrator: IntegratorReport =
        serde_json::from_str(&parse_line(1, "integrator")?).context("integrator's result")?;
    let publisher: PublishReport =
        serde_json::from_str(&parse_line(2, "publisher")?).context("publisher's result")?;

    let mut hist = histogram();
    let (mut to_integrator_out, mut to_receipt) = (histogram(), histogram());
    let mut distinct = HashSet::with_capacity(seen.len());
    for &(radar, seq, published, latency, integrator_published) in &seen {
        if published >= publisher.first_measured_mono_ns && distinct.insert((radar, seq)) {
            let _ = hist.record(latency);
            let residence = integrator_published.saturating_sub(published).max(1);
            let _ = to_integrator_out.record(residence);
            let _ = to_receipt.record(
                (published + latency)
                    .saturating_sub(integrator_published)
                    .max(1),
            );
        }
    }
    let received = distinct.len() as u64;
    drop(subscriber);
    drop(listener);
    drop(services);
    Ok((
        Percentiles::of(&hist, NS_PER_US),
        PipelineDetails {
            aircraft: args.aircraft,
            radars: scenario.radars.len(),
            interval_us: args.interval_us,
            warmup,
            plots_measured: publisher.plots_measured,
            plots_received: received,
            plots_missing: publisher.plots_measured.saturating_sub(received),
            late_slots: publisher.late_slots,
            integrator_plots_received: integrator.plots_received,
            integrator_lost: integrator.lost,
            integrator_rejected: integrator.plots_rejected,
            calibrator_plots_received: calibrator.plots_received,
            calibrator_lost: calibrator.lost,
            placement,
            cpu_s,
            wall_s: started.elapsed().as_secs_f64(),
            integrator_arrival_us: integrator.arrival_us,
            integrator_processing_us: integrator.processing_us,
            integrator_tracking_us: integrator.tracking_us,
            plot_to_integrator_publish: Percentiles::of(&to_integrator_out, NS_PER_US),
            integrator_publish_to_receipt: Percentiles::of(&to_receipt, NS_PER_US),
        },
    ))
}

fn placement_text(fifo: bool, cpus: usize) -> String {
    let n = peer::nproc();
    let cpu = if cpus == 1 && n > 1 {
        "one cpu".to_string()
    } else {
        format!("{cpus} cpus")
    };
    format!("{cpu}, {}", if fifo { "SCHED_FIFO" } else { "SCHED_OTHER" })
}

/// The report as a table.
pub fn render_text(r: &LatencyReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "latency (µs, CLOCK_MONOTONIC, one way)   nproc {}  affinity: {}  SCHED_FIFO: {}  spin: {}\n",
        r.knobs.nproc, r.knobs.affinity, r.knobs.realtime, r.knobs.spin
    ));
    s.push_str(&format!(
        "{:<14} {:>9} {:>9} {:>9} {:>9} {:>10} {:>9}\n",
        "", "p50", "p90", "p99", "p99.9", "max", "samples"
    ));
    let p = &r.details.pipeline;
    for (name, h) in [
        ("iceoryx2_hop", &r.iceoryx2_hop),
        ("udp_hop", &r.udp_hop),
        ("pipeline", &r.pipeline),
        (" to integrator out", &p.plot_to_integrator_publish),
        (" then to receipt", &p.integrator_publish_to_receipt),
    ] {
        s.push_str(&format!(
            "{name:<14} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10.1} {:>9}\n",
            h.p50, h.p90, h.p99, h.p999, h.max, h.samples
        ));
    }
    for (name, h) in [
        (" integrator: arrival", &p.integrator_arrival_us),
        (" integrator: work", &p.integrator_processing_us),
        (" of it tracking", &p.integrator_tracking_us),
    ] {
        s.push_str(&format!(
            "{name:<14} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10.1} {:>9}\n",
            h.p50, h.p90, h.p99, h.p999, h.max, h.samples
        ));
    }
    s.push_str(&format!(
        "pipeline: {} aircraft, {} radars, one plot every {} µs; {} of {} measured plots came back ({} missing); integrator lost {}, calibrator lost {}\n",
        p.aircraft, p.radars, p.interval_us, p.plots_received, p.plots_measured, p.plots_missing, p.integrator_lost, p.calibrator_lost
    ));
    s.push_str(&format!(
        "pipeline.p50 / (2 × iceoryx2_hop.p50) = {:.2} (goal ≤ 2: {})\n",
        r.ratio_pipeline_p50_to_2x_iceoryx2_hop_p50,
        if r.goals.pipeline_p50_within_twice_two_hops {
            "met"
        } else {
            "missed"
        }
    ));
    s.push_str(&format!(
        "pipeline.p99 / udp_hop.p99 = {:.2} (goal < 1: {})\n",
        r.ratio_pipeline_p99_to_udp_hop_p99,
        if r.goals.pipeline_p99_below_udp_hop_p99 {
            "met"
        } else {
            "missed"
        }
    ));
    s
}
