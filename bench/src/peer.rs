//! What the latency and throughput benchmarks share: the peer
//! processes they start, placement of processes on cores (CPU affinity,
//! SCHED_FIFO), the run directory, HDR histogram summaries, the bench scenarios and
//! the merged plot stream. Spawning, stopping and reaping the children, the run's
//! prefix and its cleanup are `boresight_lifecycle`'s.
//!
//! Peers are the `boresight` binary itself (`boresight bench peer --config
//! JSON`): the benchmark serialises a [`PeerRole`] and the child runs it with
//! [`run_peer`]. The process roles under test (calibrator, integrator) are
//! started through their own subcommands, exactly as the demo starts them.

use anyhow::{anyhow, bail, Context as _};
use boresight_asterix::cat048::{FlightLevel, Mode3A, ReportDescriptor};
use boresight_asterix::{decode_datagram, Block, Cat048Record, MeasuredPolar, SacSic, TimeOfDay};
use boresight_lifecycle::{remove_leftovers, unique_prefix, ManagedProcess};
use boresight_publisher::run::{radar_batches, send, Batch};
use boresight_publisher::PublisherStats;
use boresight_scenario::{Batching, Scenario, DEFAULT_SCENARIO_TOML};
use boresight_simulator::SimulatedRun;
use boresight_wire::services::{Listener, Notifier, PlotPublisher, Services, PLOTS_SERVICE};
use boresight_wire::{monotonic_ns, Plot, PlotFlags, RadarId};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use serde::{Deserialize, Serialize};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------------
// Placement: CPU affinity and real-time priority, when the system permits.

/// Where a process runs: pinned to one CPU and/or at a SCHED_FIFO priority. `None` leaves
/// the process free (all CPUs) and under the normal time-sharing scheduler.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Placement {
    pub cpu: Option<usize>,
    pub fifo_priority: Option<i32>,
}

/// The real-time priority the benchmarks use: the lowest band, above every normal process
/// (so a build does not delay a wake-up), far below kernel threads.
pub const FIFO_PRIORITY: i32 = 10;

/// Which latency knobs a run asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Knobs {
    /// Pin each process of a measurement to a CPU.
    pub affinity: bool,
    /// SCHED_FIFO for the processes on the measured path (never for a spinning one).
    pub realtime: bool,
    /// Spin on the subscriber instead of blocking in the WaitSet.
    pub spin: bool,
}

/// What the system let us do, for the report.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KnobReport {
    pub nproc: usize,
    /// "applied", "not permitted", "off" or "single cpu".
    pub affinity: String,
    /// "applied", "applied to the blocking processes (not the spinning ones)", "not
    /// permitted" or "off".
    pub realtime: String,
    /// Whether SCHED_FIFO is permitted at all (the UDP hop, which always blocks, uses it
    /// even when the others spin).
    pub realtime_permitted: bool,
    pub spin: bool,
}

pub fn nproc() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn cpu_set_of(cpu: Option<usize>) -> libc::cpu_set_t {
    // SAFETY: cpu_set_t is a plain bit array; all-zero is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let n = nproc();
    for c in 0..n {
        if cpu.is_none_or(|want| want % n == c) {
            // SAFETY: c < nproc ≤ CPU_SETSIZE.
            unsafe { libc::CPU_SET(c, &mut set) };
        }
    }
    set
}

/// A placement as its system calls take it. Prepared before a fork (the CPU set needs the
/// CPU count, whose lookup allocates), so that applying it between fork and exec makes
/// only system calls.
#[derive(Clone, Copy)]
struct PlacementCalls {
    set: libc::cpu_set_t,
    policy: libc::c_int,
    param: libc::sched_param,
}

impl PlacementCalls {
    fn of(p: &Placement) -> Self {
        let (policy, prio) = match p.fifo_priority {
            Some(prio) => (libc::SCHED_FIFO, prio),
            None => (libc::SCHED_OTHER, 0),
        };
        Self {
            set: cpu_set_of(p.cpu),
            policy,
            param: libc::sched_param {
                sched_priority: prio,
            },
        }
    }

    /// Applies it to the calling thread (or, before exec, to the process). Returns
    /// (affinity ok, realtime ok).
    fn apply(&self) -> (bool, bool) {
        // SAFETY: sched_setaffinity/sched_setscheduler on the calling thread with valid arguments.
        let affinity = unsafe {
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &self.set)
        } == 0;
        // SAFETY: as above.
        let realtime = unsafe { libc::sched_setscheduler(0, self.policy, &self.param) } == 0;
        (affinity, realtime)
    }
}

fn apply_placement_raw(p: &Placement) -> (bool, bool) {
    PlacementCalls::of(p).apply()
}

/// Applies `p` to the calling thread; returns what took effect.
pub fn place_self(p: &Placement) -> (bool, bool) {
    apply_placement_raw(p)
}

/// Back to all CPUs and the normal scheduler.
pub fn unplace_self() {
    let _ = apply_placement_raw(&Placement::default());
}

/// Whether this process may pin threads and use SCHED_FIFO: tried on a short-lived thread.
pub fn probe_permissions() -> (bool, bool) {
    std::thread::spawn(|| {
        let r = apply_placement_raw(&Placement {
            cpu: Some(0),
            fifo_priority: Some(FIFO_PRIORITY),
        });
        unplace_self();
        r
    })
    .join()
    .unwrap_or((false, false))
}

/// The knob report for a run, after probing what the system permits.
pub fn knob_report(knobs: &Knobs) -> KnobReport {
    let (aff_ok, rt_ok) = probe_permissions();
    let n = nproc();
    KnobReport {
        nproc: n,
        affinity: match (knobs.affinity, n > 1, aff_ok) {
            (false, _, _) => "off".into(),
            (true, false, _) => "single cpu".into(),
            (true, true, false) => "not permitted".into(),
            (true, true, true) => "applied".into(),
        },
        realtime: match (knobs.realtime, knobs.spin, rt_ok) {
            (false, _, _) => "off".into(),
            (true, true, true) => {
                "applied to the blocking processes (not the spinning ones)".into()
            }
            (true, true, false) => "not permitted".into(),
            (true, false, false) => "not permitted".into(),
            (true, false, true) => "applied".into(),
        },
        realtime_permitted: rt_ok,
        spin: knobs.spin,
    }
}

impl Knobs {
    /// The placement of a process on `cpu`; `rank`: its place on the measured path (`None`:
    /// off the path), which gets SCHED_FIFO at [`FIFO_PRIORITY`] + rank when permitted, so
    /// that each stage preempts the one that woke it. A process that `spins` never runs at a
    /// real-time priority: on a shared core it would starve what it waits for.
    pub fn placement(
        &self,
        report: &KnobReport,
        cpu: usize,
        rank: Option<i32>,
        spins: bool,
    ) -> Placement {
        Placement {
            cpu: (report.affinity == "applied").then_some(cpu),
            fifo_priority: rank
                .filter(|_| self.realtime && report.realtime_permitted && !spins)
                .map(|r| FIFO_PRIORITY + r),
        }
    }
}

/// The CPU a spinning process gets: another one than the path's, when there is one.
pub fn spin_cpu() -> usize {
    0
}

/// The CPU of the measured path: the last one (CPU 0 takes most interrupts).
pub fn path_cpu() -> usize {
    nproc().saturating_sub(1)
}

// ---------------------------------------------------------------------------------------------
// Children: `boresight_lifecycle`'s processes, placed before exec.

/// Starts `exe args…` with `placement` applied before exec. The rest of its life (standard
/// output collected, stopped, reaped with its CPU time) is [`ManagedProcess`]'s.
pub fn spawn_placed(
    name: &str,
    exe: &Path,
    args: &[String],
    placement: Placement,
) -> anyhow::Result<ManagedProcess> {
    let calls = PlacementCalls::of(&placement);
    // SAFETY: the step makes only the sched_setaffinity/sched_setscheduler system calls.
    let process = unsafe {
        ManagedProcess::spawn_with_pre_exec(name, exe, args, move || {
            let _ = calls.apply();
            Ok(())
        })
    }?;
    Ok(process)
}

/// A role's command line in a benchmark run: `role --prefix P --json --scenario FILE extra…`,
/// the arguments every role of one run shares (prefix and scenario) ahead of its own.
pub fn role_args(role: &str, prefix: &str, scenario: &Path, extra: &[&str]) -> Vec<String> {
    let mut v = vec![
        role.to_string(),
        "--prefix".to_string(),
        prefix.to_string(),
        "--json".to_string(),
        "--scenario".to_string(),
        scenario.display().to_string(),
    ];
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

/// The scheduling policy and CPU count a running child actually has (read from outside).
pub fn placement_seen(pid: libc::pid_t) -> (bool, usize) {
    // SAFETY: sched_getscheduler / sched_getaffinity on a live child's pid.
    let fifo = unsafe { libc::sched_getscheduler(pid) } == libc::SCHED_FIFO;
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let r =
        unsafe { libc::sched_getaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    let cpus = if r == 0 {
        (unsafe { libc::CPU_COUNT(&set) }) as usize
    } else {
        0
    };
    (fifo, cpus)
}

/// A run's prefix and scratch directory; dropping it removes the directory and what
/// iceoryx2 left under the prefix (drop it only once every process of the run was reaped).
pub struct RunDir {
    pub prefix: String,
    dir: boresight_lifecycle::RunDir,
}

impl RunDir {
    pub fn new(tag: &str) -> anyhow::Result<Self> {
        // `bsb`: a benchmark's prefix, by which the tests find what a run left.
        let prefix = unique_prefix(&format!("bsb{tag}"));
        boresight_wire::services::config_with_prefix(&prefix)?;
        let dir = boresight_lifecycle::RunDir::in_temp(&format!("boresight-bench-{prefix}"))?;
        Ok(Self { prefix, dir })
    }

    pub fn dir(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        remove_leftovers(&self.prefix);
    }
}

// ---------------------------------------------------------------------------------------------
// Histograms.

/// An HDR histogram of nanoseconds: 1 ns .. 100 s, 3 significant digits.
pub fn histogram() -> hdrhistogram::Histogram<u64> {
    hdrhistogram::Histogram::new_with_bounds(1, 100_000_000_000, 3).unwrap_or_else(|_| {
        hdrhistogram::Histogram::new(3).unwrap_or_else(|_| unreachable!("3 digits is valid"))
    })
}

// ---------------------------------------------------------------------------------------------
// Bench scenarios and the merged plot stream.

/// Aircraft density of every bench scenario: 10,000 aircraft in a disk of 200 km radius
/// (≈ 3.5 km between neighbours, a very busy sky), so that pictures of 100, 1,000 and
/// 10,000 aircraft differ in size, not in density: the per-plot cost then shows how the
/// integrator scales with the number of tracks.
pub const BENCH_DENSITY_PER_KM2: f64 = 10_000.0 / (std::f64::consts::PI * 200.0 * 200.0);

/// Plots per second of simulated time per aircraft with the default scenario's three radars
/// (measured: 34,856 plots of 60 aircraft in 900 s; all inside coverage).
pub const PLOTS_PER_AIRCRAFT_S: f64 = 0.645;

/// The default scenario's three radars with `aircraft` random aircraft at the bench density,
/// for `duration_s`, as TOML text.
pub fn bench_scenario_toml(
    aircraft: u32,
    duration_s: f64,
    batching: Batching,
    seed: u64,
) -> anyhow::Result<String> {
    let mut t: toml::Table = DEFAULT_SCENARIO_TOML
        .parse()
        .context("parsing the default scenario")?;
    t.insert("seed".into(), toml::Value::Integer(seed as i64));
    t.insert("duration_s".into(), toml::Value::Float(duration_s));
    t.insert("speed".into(), toml::Value::Float(0.0));
    let b = match batching {
        Batching::Plot => "plot",
        Batching::Sector => "sector",
    };
    t.insert("batching".into(), toml::Value::String(b.into()));
    let traffic = t
        .get_mut("traffic")
        .and_then(|v| v.as_table_mut())
        .ok_or_else(|| anyhow!("no [traffic]"))?;
    traffic.insert("count".into(), toml::Value::Integer(i64::from(aircraft)));
    let radius_m =
        (f64::from(aircraft) / BENCH_DENSITY_PER_KM2 / std::f64::consts::PI).sqrt() * 1e3;
    traffic.insert("area_radius_m".into(), toml::Value::Float(radius_m.round()));
    Ok(toml::to_string(&t)?)
}

/// Writes a bench scenario to `dir` and loads it back (as every process will).
pub fn write_bench_scenario(
    dir: &Path,
    name: &str,
    aircraft: u32,
    duration_s: f64,
    batching: Batching,
) -> anyhow::Result<(PathBuf, Scenario)> {
    write_bench_scenario_seeded(dir, name, aircraft, duration_s, batching, 7)
}

pub fn write_bench_scenario_seeded(
    dir: &Path,
    name: &str,
    aircraft: u32,
    duration_s: f64,
    batching: Batching,
    seed: u64,
) -> anyhow::Result<(PathBuf, Scenario)> {
    let path = dir.join(name);
    std::fs::write(
        &path,
        bench_scenario_toml(aircraft, duration_s, batching, seed)?,
    )
    .with_context(|| format!("writing {}", path.display()))?;
    let scenario = Scenario::from_file(&path)?;
    Ok((path, scenario))
}

/// Every radar's batches of a scenario merged in (watermark, radar id) order (a stable sort:
/// each radar's own order is kept), as one process publishing all radars sends them, so the
/// integrator sees the radars in measurement-time order.
pub struct MergedStream {
    pub batches: Vec<(RadarId, Batch)>,
    pub plots: u64,
    /// Time shift between two replays of the stream, UTC ns.
    pub span_ns: i64,
    /// Per radar (id, plots in the stream): the sequence offset of a replay.
    pub plots_per_radar: Vec<(RadarId, u64)>,
}

impl MergedStream {
    pub fn of(scenario: &Scenario) -> anyhow::Result<Self> {
        let run = SimulatedRun::of(scenario);
        let mut batches = Vec::new();
        let mut plots_per_radar = Vec::new();
        for spec in &scenario.radars {
            let id = spec.site.id;
            let own: Vec<Plot> = run.radar_plots(id).copied().collect();
            let b = radar_batches(scenario, spec, &own);
            plots_per_radar.push((id, b.iter().map(|x| x.plots.len() as u64).sum()));
            batches.extend(b.into_iter().map(|x| (id, x)));
        }
        batches.sort_by_key(|(id, b)| (b.watermark_utc_ns, *id));
        let plots = plots_per_radar.iter().map(|(_, n)| n).sum();
        // One second more than the scenario: replays never run backwards in time.
        let span_ns = ((scenario.duration_s + 1.0) * 1e9) as i64;
        Ok(Self {
            batches,
            plots,
            span_ns,
            plots_per_radar,
        })
    }

    /// Batch `i` of replay `round` into `out`: times shifted by `round` spans, sequence
    /// numbers continued, so the radars' order checks hold across replays.
    pub fn batch_into(&self, i: usize, round: u64, out: &mut Vec<Plot>) -> (RadarId, i64) {
        let (id, b) = &self.batches[i];
        let shift = self.span_ns * round as i64;
        let seq_offset = self
            .plots_per_radar
            .iter()
            .find(|(r, _)| r == id)
            .map_or(0, |(_, n)| n * round);
        out.clear();
        out.extend(b.plots.iter().map(|p| Plot {
            measured_utc_ns: p.measured_utc_ns + shift,
            sequence: p.sequence + seq_offset,
            ..*p
        }));
        (*id, b.watermark_utc_ns + shift)
    }
}

// ---------------------------------------------------------------------------------------------
// The peer roles.

/// What a peer process does; serialised as the `--config` of `boresight bench peer`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum PeerRole {
    /// Sends one plot at a time over the plots service of radar 1 and waits for the
    /// receiver's pong before the next (iceoryx2_hop).
    IoxSender {
        prefix: String,
        count: u64,
        spin: bool,
    },
    /// Answers every plot on the plots service of radar 1 with a pong, until the end of
    /// stream (the far end of the criterion round-trip benchmark).
    IoxEcho { prefix: String, spin: bool },
    /// Sends one CAT048-encoded plot at a time over UDP loopback to `port` and waits for
    /// the pong (udp_hop).
    UdpSender { port: u16, count: u64 },
    /// Publishes a scenario's plots for every radar, merged in measurement-time order.
    Publish(PublishConfig),
}

/// The pipeline's publisher for the benchmarks: composed of the publisher role's own parts
/// (`Services`, `send`, `radar_batches`, the PlotsReady handshake), paced or saturating.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PublishConfig {
    pub prefix: String,
    pub scenario: PathBuf,
    /// Consumers (calibrator, integrator) to wait for on every radar's service.
    pub wait_subscribers: usize,
    pub pacing: Pacing,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub enum Pacing {
    /// One plot batch every `interval_ns` (a rate limiter: latency, not queueing); the first
    /// `warmup` plots are not measured; `measured` plots follow.
    Interval {
        interval_ns: u64,
        warmup: u64,
        measured: u64,
    },
    /// As fast as back-pressure lets the batches go, for `duration_s` of wall time.
    Saturate { duration_s: f64 },
}

/// What the bench publisher reports on standard output.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct PublishReport {
    pub plots_published: u64,
    pub batches: u64,
    /// CLOCK_MONOTONIC of the first plot sent, and of the first measured plot (Interval).
    pub first_send_mono_ns: u64,
    pub first_measured_mono_ns: u64,
    pub last_send_mono_ns: u64,
    pub plots_measured: u64,
    /// Replays of the stream (0: the stream was long enough).
    pub replays: u64,
    /// Plot batches sent later than their slot by more than one interval (Interval).
    pub late_slots: u64,
    pub stalled_discards: u64,
    pub terminated: bool,
}

/// What a hop sender reports.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct SenderReport {
    pub sent: u64,
    pub pongs: u64,
}

/// Runs a peer role from its JSON (the hidden `boresight bench peer --config`).
pub fn run_peer(config_json: &str) -> anyhow::Result<()> {
    let role: PeerRole = serde_json::from_str(config_json).context("peer configuration")?;
    let out = match role {
        PeerRole::IoxSender {
            prefix,
            count,
            spin,
        } => serde_json::to_string(&iox_sender(&prefix, count, spin)?)?,
        PeerRole::IoxEcho { prefix, spin } => {
            let receiver = IoxReceiver::new(&prefix)?;
            let mut hist = histogram();
            let received = receiver.run(u64::MAX, spin, &mut hist, || true)?;
            serde_json::to_string(&SenderReport {
                sent: 0,
                pongs: received,
            })?
        }
        PeerRole::UdpSender { port, count } => serde_json::to_string(&udp_sender(port, count)?)?,
        PeerRole::Publish(cfg) => serde_json::to_string(&publish(&cfg)?)?,
    };
    println!("{out}");
    Ok(())
}

/// Starts a peer: `exe bench peer --config JSON`.
pub fn spawn_peer(
    name: &str,
    exe: &Path,
    role: &PeerRole,
    placement: Placement,
) -> anyhow::Result<ManagedProcess> {
    let args = vec![
        "bench".to_string(),
        "peer".into(),
        "--config".into(),
        serde_json::to_string(role)?,
    ];
    spawn_placed(name, exe, &args, placement)
}

// ----- iceoryx2 hop -------------------------------------------------------------------------

/// The receiver's answer in the iceoryx2 hop: "batch `batch_sequence` arrived".
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("boresight::bench::Pong::v1")]
pub struct Pong {
    pub batch_sequence: u64,
}

/// The hop benchmark's answer service (pub/sub + its event), under the run's own prefix.
pub const PONG_SERVICE: &str = "boresight/bench/pong";
/// The radar whose plots service the hop uses.
pub const HOP_RADAR: RadarId = 1;

pub type PongService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Pong, ()>;
pub type PongEvent = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

pub fn open_pong(services: &Services) -> anyhow::Result<(PongService, PongEvent)> {
    let name = ServiceName::new(PONG_SERVICE).map_err(|e| anyhow!("{PONG_SERVICE}: {e:?}"))?;
    let ps = services
        .node
        .service_builder(&name)
        .publish_subscribe::<Pong>()
        .history_size(0)
        .subscriber_max_buffer_size(64)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| anyhow!("{PONG_SERVICE}: {e:?}"))?;
    let ev = services
        .node
        .service_builder(&name)
        .event()
        .open_or_create()
        .map_err(|e| anyhow!("{PONG_SERVICE} event: {e:?}"))?;
    Ok((ps, ev))
}

/// A plausible SSR plot of radar 1 (the hops carry this one, numbered).
pub fn hop_plot(sequence: u64) -> Plot {
    Plot {
        measured_utc_ns: boresight_scenario::DEFAULT_START_UTC_NS + sequence as i64 * 1_000_000,
        sequence,
        slant_range_m: 92_600.0,
        azimuth_rad: 0.75,
        radar_id: HOP_RADAR,
        flight_level_qfl: 1400,
        mode_s_address: 0x3C_660C,
        mode_3a: 0o1234,
        truth_id: 1,
        flags: boresight_simulator::PLOT_FLAGS,
        ..Plot::default()
    }
}

/// What a [`serve`] step says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Done,
}

/// The wake-up loop of every bench receiver: `drain(state)` after every wake-up (and once
/// first) returns whether it found data and whether the run is done; `idle(state)` is
/// called when nothing came for `tick`. Blocks in one WaitSet on `listener` (the pipeline's
/// own wake-up path), or with `spin` polls `drain` in a busy loop (consuming the listener's
/// events after data, so its queue never fills). Returns false on SIGINT/SIGTERM.
pub fn serve<S>(
    listener: &Listener,
    spin: bool,
    tick: Duration,
    state: &mut S,
    mut drain: impl FnMut(&mut S) -> anyhow::Result<(bool, Flow)>,
    mut idle: impl FnMut(&mut S) -> anyhow::Result<Flow>,
) -> anyhow::Result<bool> {
    let mut last = Instant::now();
    if spin {
        let mut spins = 0u32;
        loop {
            let (any, flow) = drain(state)?;
            if flow == Flow::Done {
                return Ok(true);
            }
            if any {
                let _ = listener.try_wait(|_| {});
                last = Instant::now();
                continue;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1024) && last.elapsed() >= tick {
                if idle(state)? == Flow::Done {
                    return Ok(true);
                }
                last = Instant::now();
            }
            std::hint::spin_loop();
        }
    }
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    let _guard = waitset
        .attach_notification(listener)
        .map_err(|e| anyhow!("attach: {e:?}"))?;
    loop {
        let (any, flow) = drain(state)?;
        if flow == Flow::Done {
            return Ok(true);
        }
        if any {
            last = Instant::now();
        } else if last.elapsed() >= tick {
            if idle(state)? == Flow::Done {
                return Ok(true);
            }
            last = Instant::now();
        }
        let left = tick
            .saturating_sub(last.elapsed())
            .max(Duration::from_micros(100));
        let mut woke = false;
        let r = waitset
            .wait_and_process_once_with_timeout(
                |_| {
                    woke = true;
                    CallbackProgression::Continue
                },
                left,
            )
            .map_err(|e| anyhow!("wait: {e:?}"))?;
        if matches!(
            r,
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
        ) {
            return Ok(false);
        }
        if woke {
            // The pipeline's wake-up path (`boresight_wire::consumer`): the data first, then
            // the events consumed (two system calls off the measured path); the drain at the
            // top of the loop reads what came in between.
            let (any, flow) = drain(state)?;
            if flow == Flow::Done {
                return Ok(true);
            }
            if any {
                last = Instant::now();
            }
            let _ = listener.try_wait(|_| {});
        }
    }
}

/// How [`collect_targets`] ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Collected {
    /// Why it stopped early (a child failed, the `deadline` passed, a termination signal).
    pub failure: Option<String>,
    /// The integrator's end-of-stream batch arrived. It can be missing although the
    /// integrator ended well: its last batches (the retirement of every track at the end of
    /// the streams, then the end of stream) may need a larger slice than any before, which
    /// iceoryx2 puts into a new shared-memory segment; when the integrator exits before this
    /// subscriber has mapped that segment, the segment is gone and those samples with it.
    pub end_seen: bool,
    pub batches: u64,
}

/// The benchmarks' subscriber of the fused targets: hands every received batch to
/// `on_batch(receipt mono ns, the integrator's publish time of the batch, targets)` until the integrator's end of stream, or until the
/// integrator ended successfully and nothing more came for a second.
pub fn collect_targets(
    listener: &Listener,
    subscriber: &mut boresight_wire::services::TargetReceiver,
    spin: bool,
    peers: &mut [ManagedProcess],
    deadline: Duration,
    mut on_batch: impl FnMut(u64, u64, &[boresight_wire::Target]),
) -> anyhow::Result<Collected> {
    struct Watch<'a> {
        peers: &'a mut [ManagedProcess],
        failure: Option<String>,
        integrator_gone: Option<Instant>,
        started: Instant,
        batches: u64,
        end_seen: bool,
    }
    let mut w = Watch {
        peers,
        failure: None,
        integrator_gone: None,
        started: Instant::now(),
        batches: 0,
        end_seen: false,
    };
    let completed = serve(
        listener,
        spin,
        Duration::from_millis(200),
        &mut w,
        |w| {
            let mut any = false;
            let mut ended = false;
            while let Some(sample) = subscriber
                .receive()
                .map_err(|e| anyhow!("targets: {e:?}"))?
            {
                let now = monotonic_ns();
                any = true;
                ended |=
                    sample.user_header().flags & boresight_wire::TargetHeader::END_OF_STREAM != 0;
                if ended {
                    tracing::debug!("bench: end of stream received");
                }
                w.batches += 1;
                on_batch(
                    now,
                    sample.user_header().published_mono_ns,
                    sample.payload(),
                );
            }
            w.end_seen |= ended;
            Ok((any, if ended { Flow::Done } else { Flow::Continue }))
        },
        |w| {
            for p in w.peers.iter_mut() {
                match p.poll().map(|exit| exit.success()) {
                    Some(false) => w.failure = Some(format!("{} failed", p.name())),
                    Some(true) if p.name() == "integrator" => {
                        w.integrator_gone.get_or_insert_with(Instant::now);
                    }
                    _ => {}
                }
            }
            tracing::trace!(
                "bench: idle at {:?}; {} target batches; integrator gone {:?}",
                w.started.elapsed(),
                w.batches,
                w.integrator_gone.map(|t| t.elapsed())
            );
            if w.started.elapsed() > deadline {
                w.failure = Some(format!(
                    "no end of stream after {:.0} s",
                    deadline.as_secs_f64()
                ));
            }
            // Ended well and idle for a second since: everything it sent that can arrive did.
            let drained = w
                .integrator_gone
                .is_some_and(|t| t.elapsed() > Duration::from_secs(1));
            Ok(if w.failure.is_some() || drained {
                Flow::Done
            } else {
                Flow::Continue
            })
        },
    )?;
    if !completed {
        w.failure.get_or_insert_with(|| "terminated".into());
    }
    Ok(Collected {
        failure: w.failure,
        end_seen: w.end_seen,
        batches: w.batches,
    })
}

struct HopPorts {
    services: Services,
    _plots: boresight_wire::services::PlotService,
    publisher: PlotPublisher,
    notifier: Notifier,
    _pong: PongService,
    pongs: iceoryx2::port::subscriber::Subscriber<ipc::Service, Pong, ()>,
    listener: Listener,
}

#[derive(Default)]
struct HopState {
    stats: PublisherStats,
    sent: u64,
    /// The batch sequence whose pong we wait for; 0 while handshaking.
    awaited: u64,
    /// Round trips left in the current call.
    left: u64,
    idle_ticks: u32,
    failure: Option<String>,
}

/// The sending side of the iceoryx2 hop: one plot on the plots service of
/// [`HOP_RADAR`], then block (WaitSet) or spin until the receiver's pong for it.
pub struct HopClient {
    ports: HopPorts,
    st: HopState,
}

impl HopClient {
    pub fn new(prefix: &str, node_name: &str) -> anyhow::Result<Self> {
        let services = Services::open(prefix, node_name)?;
        let plots = services.plots(HOP_RADAR)?;
        let publisher =
            services.plot_publisher(&plots, Arc::new(AtomicU64::new(0)), Default::default())?;
        let notifier = services.notifier(&services.plots_event, PLOTS_SERVICE)?;
        let (pong, pong_ev) = open_pong(&services)?;
        let pongs = pong
            .subscriber_builder()
            .buffer_size(64)
            .create()
            .map_err(|e| anyhow!("pong subscriber: {e:?}"))?;
        let listener = pong_ev
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("pong listener: {e:?}"))?;
        Ok(Self {
            ports: HopPorts {
                services,
                _plots: plots,
                publisher,
                notifier,
                _pong: pong,
                pongs,
                listener,
            },
            st: HopState {
                stats: PublisherStats {
                    radar_id: HOP_RADAR,
                    ..Default::default()
                },
                ..Default::default()
            },
        })
    }

    /// An empty batch every 10 ms until the receiver answers one (its subscriber is then
    /// connected; the service keeps no history).
    pub fn handshake(&mut self) -> anyhow::Result<()> {
        let p = &self.ports;
        let t0 = hop_plot(0).measured_utc_ns;
        self.st.awaited = 0;
        self.st.idle_ticks = 0;
        send(
            &p.publisher,
            &p.notifier,
            HOP_RADAR,
            t0,
            &[],
            false,
            &mut self.st.stats,
        )?;
        let completed = serve(
            &p.listener,
            false,
            Duration::from_millis(10),
            &mut self.st,
            |_| {
                let mut any = false;
                while p
                    .pongs
                    .receive()
                    .map_err(|e| anyhow!("pong: {e:?}"))?
                    .is_some()
                {
                    any = true;
                }
                Ok((any, if any { Flow::Done } else { Flow::Continue }))
            },
            |st| {
                st.idle_ticks += 1;
                if st.idle_ticks > 3_000 {
                    st.failure = Some("the hop receiver did not answer within 30 s".into());
                    return Ok(Flow::Done);
                }
                send(
                    &p.publisher,
                    &p.notifier,
                    HOP_RADAR,
                    t0,
                    &[],
                    false,
                    &mut st.stats,
                )?;
                Ok(Flow::Continue)
            },
        )?;
        self.finish_call(completed)
    }

    fn finish_call(&mut self, completed: bool) -> anyhow::Result<()> {
        if let Some(f) = self.st.failure.take() {
            bail!("{f}");
        }
        if !completed {
            bail!("terminated");
        }
        Ok(())
    }

    /// `n` round trips, one after the other; returns their total wall time.
    pub fn round_trips(&mut self, n: u64, spin: bool) -> anyhow::Result<Duration> {
        if n == 0 {
            return Ok(Duration::ZERO);
        }
        let p = &self.ports;
        let next = |st: &mut HopState| -> anyhow::Result<Flow> {
            if st.left == 0 {
                return Ok(Flow::Done);
            }
            st.left -= 1;
            st.sent += 1;
            let plot = [hop_plot(st.sent)];
            send(
                &p.publisher,
                &p.notifier,
                HOP_RADAR,
                plot[0].measured_utc_ns,
                &plot,
                false,
                &mut st.stats,
            )?;
            st.awaited = st.stats.batches;
            Ok(Flow::Continue)
        };
        self.st.left = n;
        self.st.idle_ticks = 0;
        let start = Instant::now();
        next(&mut self.st)?;
        let completed = serve(
            &p.listener,
            spin,
            Duration::from_millis(10),
            &mut self.st,
            |st| {
                let mut any = false;
                let mut go = false;
                while let Some(s) = p.pongs.receive().map_err(|e| anyhow!("pong: {e:?}"))? {
                    any = true;
                    // Late answers to hellos carry older sequences: ignored.
                    go |= s.payload().batch_sequence == st.awaited;
                }
                if go {
                    st.idle_ticks = 0;
                    return Ok((any, next(st)?));
                }
                Ok((any, Flow::Continue))
            },
            |st| {
                st.idle_ticks += 1;
                if p.services.node.wait(Duration::ZERO).is_err() {
                    st.failure = Some("terminated".into());
                    return Ok(Flow::Done);
                }
                if st.idle_ticks > 1_000 {
                    st.failure = Some(format!("no pong for plot {} within 10 s", st.sent));
                    return Ok(Flow::Done);
                }
                Ok(Flow::Continue)
            },
        )?;
        let elapsed = start.elapsed();
        self.finish_call(completed)?;
        Ok(elapsed)
    }

    /// The end of stream: the receiver stops.
    pub fn end(&mut self) -> anyhow::Result<()> {
        let p = &self.ports;
        send(
            &p.publisher,
            &p.notifier,
            HOP_RADAR,
            hop_plot(self.st.sent).measured_utc_ns,
            &[],
            true,
            &mut self.st.stats,
        )?;
        Ok(())
    }

    pub fn sent(&self) -> u64 {
        self.st.sent
    }

    pub fn services(&self) -> &Services {
        &self.ports.services
    }
}

fn iox_sender(prefix: &str, count: u64, spin: bool) -> anyhow::Result<SenderReport> {
    let mut client = HopClient::new(prefix, "bench_hop_sender")?;
    client.handshake()?;
    client.round_trips(count, spin)?;
    client.end()?;
    Ok(SenderReport {
        sent: client.sent(),
        pongs: client.sent(),
    })
}

/// The in-process receiver of the iceoryx2 hop: records `receipt − published_mono_ns` of
/// every plot after the first `warmup`, and answers each batch with a pong.
pub struct IoxReceiver {
    pub services: Services,
    _plots: boresight_wire::services::PlotService,
    subscriber: boresight_wire::services::PlotSubscriber,
    listener: Listener,
    _pong: PongService,
    pong_pub: iceoryx2::port::publisher::Publisher<ipc::Service, Pong, ()>,
    pong_notifier: Notifier,
}

impl IoxReceiver {
    /// Create before the sender starts.
    pub fn new(prefix: &str) -> anyhow::Result<Self> {
        let services = Services::open(prefix, "bench_hop_receiver")?;
        let plots = services.plots(HOP_RADAR)?;
        let subscriber = services.plot_subscriber(&plots)?;
        let listener = services.listener(&services.plots_event, PLOTS_SERVICE)?;
        let (pong, pong_ev) = open_pong(&services)?;
        let pong_pub = pong
            .publisher_builder()
            .create()
            .map_err(|e| anyhow!("pong publisher: {e:?}"))?;
        let pong_notifier = pong_ev
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("pong notifier: {e:?}"))?;
        Ok(Self {
            services,
            _plots: plots,
            subscriber,
            listener,
            _pong: pong,
            pong_pub,
            pong_notifier,
        })
    }

    /// Runs until the sender's end of stream; `alive` is polled while idle.
    pub fn run(
        &self,
        warmup: u64,
        spin: bool,
        hist: &mut hdrhistogram::Histogram<u64>,
        mut alive: impl FnMut() -> bool,
    ) -> anyhow::Result<u64> {
        let mut state = (0u64, false, hist);
        let completed = serve(
            &self.listener,
            spin,
            Duration::from_millis(200),
            &mut state,
            |(received, gone, hist)| {
                let _ = gone;
                let mut any = false;
                let mut ended = false;
                while let Some(sample) = self
                    .subscriber
                    .receive()
                    .map_err(|e| anyhow!("receive: {e:?}"))?
                {
                    let now = monotonic_ns();
                    any = true;
                    let header = *sample.user_header();
                    if let Some(p) = sample.payload().first() {
                        *received += 1;
                        if p.sequence > warmup {
                            let _ = hist.record(now.saturating_sub(p.published_mono_ns).max(1));
                        }
                    }
                    drop(sample);
                    ended |= header.is_end_of_stream();
                    if !header.is_end_of_stream() {
                        self.pong_pub
                            .loan_uninit()
                            .map_err(|e| anyhow!("pong loan: {e:?}"))?
                            .write_payload(Pong {
                                batch_sequence: header.batch_sequence,
                            })
                            .send()
                            .map_err(|e| anyhow!("pong send: {e:?}"))?;
                        self.pong_notifier
                            .notify()
                            .map_err(|e| anyhow!("pong notify: {e:?}"))?;
                    }
                }
                Ok((any, if ended { Flow::Done } else { Flow::Continue }))
            },
            |(_, gone, _)| {
                if alive() {
                    Ok(Flow::Continue)
                } else {
                    *gone = true;
                    Ok(Flow::Done)
                }
            },
        )?;
        if state.1 {
            bail!("the hop sender ended before its end of stream");
        }
        if !completed {
            bail!("terminated");
        }
        Ok(state.0)
    }
}

// ----- UDP hop ------------------------------------------------------------------------------

const DAY_NS: i64 = 86_400 * 1_000_000_000;
/// The end of a UDP hop run: this sequence number in the special-purpose field.
const UDP_END: u64 = u64::MAX;

/// The plot as a CAT048 target report (I048/010, 140, 020, 040, 070, 090, 220) plus the
/// send time and sequence number in the special-purpose field (SP), one record per block.
pub fn cat048_datagram(plot: &Plot, sent_mono_ns: u64, sequence: u64) -> anyhow::Result<Vec<u8>> {
    let mut sp = Vec::with_capacity(16);
    sp.extend_from_slice(&sent_mono_ns.to_be_bytes());
    sp.extend_from_slice(&sequence.to_be_bytes());
    let rec = Cat048Record {
        data_source: Some(SacSic::new(0, plot.radar_id as u8)),
        time_of_day: TimeOfDay::from_seconds(plot.measured_utc_ns.rem_euclid(DAY_NS) as f64 * 1e-9),
        report_descriptor: Some(ReportDescriptor {
            typ: 5,
            sim: plot.has(PlotFlags::SIMULATED),
            ..Default::default()
        }),
        polar: MeasuredPolar::from_si(plot.slant_range_m, plot.azimuth_rad),
        mode_3a: plot.has(PlotFlags::MODE_3A_VALID).then_some(Mode3A {
            code: plot.mode_3a,
            ..Default::default()
        }),
        flight_level: plot
            .has(PlotFlags::FLIGHT_LEVEL_VALID)
            .then_some(FlightLevel {
                quarter_fl: plot.flight_level_qfl,
                ..Default::default()
            }),
        aircraft_address: plot
            .has(PlotFlags::MODE_S_VALID)
            .then_some(plot.mode_s_address),
        special_purpose: Some(sp),
        ..Default::default()
    };
    Block::Cat048(vec![rec])
        .encode()
        .map_err(|e| anyhow!("CAT048 encode: {e}"))
}

/// Decodes a hop datagram back into a plot, with the send time and sequence from SP.
pub fn plot_of_cat048(buf: &[u8], midnight_utc_ns: i64) -> Option<(Plot, u64, u64)> {
    let (blocks, errors) = decode_datagram(buf);
    if !errors.is_empty() {
        return None;
    }
    let Some(Block::Cat048(recs)) = blocks.into_iter().next() else {
        return None;
    };
    let rec = recs.into_iter().next()?;
    let sp = rec.special_purpose.as_ref().filter(|s| s.len() == 16)?;
    let sent = u64::from_be_bytes(sp[..8].try_into().ok()?);
    let seq = u64::from_be_bytes(sp[8..].try_into().ok()?);
    let polar = rec.polar?;
    let mut flags = PlotFlags::SSR;
    let mut plot = Plot {
        measured_utc_ns: midnight_utc_ns + rec.time_of_day.map_or(0, |t| t.nanos() as i64),
        sequence: seq,
        slant_range_m: polar.rho_m(),
        azimuth_rad: polar.theta_rad(),
        radar_id: RadarId::from(rec.data_source?.sic),
        ..Plot::default()
    };
    if let Some(fl) = rec.flight_level {
        plot.flight_level_qfl = fl.quarter_fl;
        flags |= PlotFlags::FLIGHT_LEVEL_VALID;
    }
    if let Some(m) = rec.mode_3a {
        plot.mode_3a = m.code;
        flags |= PlotFlags::MODE_3A_VALID;
    }
    if let Some(a) = rec.aircraft_address {
        plot.mode_s_address = a;
        flags |= PlotFlags::MODE_S_VALID;
    }
    plot.flags = flags;
    Some((plot, sent, seq))
}

fn udp_sender(port: u16, count: u64) -> anyhow::Result<SenderReport> {
    let socket = UdpSocket::bind("127.0.0.1:0").context("binding the UDP sender")?;
    socket
        .connect(("127.0.0.1", port))
        .context("connecting the UDP sender")?;
    let mut report = SenderReport::default();
    let mut buf = [0u8; 64];
    // Handshake: sequence 0 until the receiver answers.
    socket.set_read_timeout(Some(Duration::from_millis(10)))?;
    let start = Instant::now();
    loop {
        socket.send(&cat048_datagram(&hop_plot(0), monotonic_ns(), 0)?)?;
        if socket.recv(&mut buf).is_ok() {
            break;
        }
        if start.elapsed() > Duration::from_secs(30) {
            bail!("the UDP hop receiver did not answer within 30 s");
        }
    }
    std::thread::sleep(Duration::from_millis(20));
    socket.set_nonblocking(true)?;
    while socket.recv(&mut buf).is_ok() {}
    socket.set_nonblocking(false)?;
    socket.set_read_timeout(Some(Duration::from_secs(10)))?;
    for i in 1..=count {
        let plot = hop_plot(i);
        // The send time is taken before encoding: the codec is part of the UDP path.
        let t = monotonic_ns();
        socket.send(&cat048_datagram(&plot, t, i)?)?;
        report.sent += 1;
        loop {
            let n = socket
                .recv(&mut buf)
                .with_context(|| format!("no pong for plot {i}"))?;
            if n == 8 && u64::from_be_bytes(buf[..8].try_into()?) == i {
                break;
            }
        }
        report.pongs += 1;
    }
    socket.send(&cat048_datagram(&hop_plot(0), monotonic_ns(), UDP_END)?)?;
    Ok(report)
}

/// The in-process receiver of the UDP hop (blocking `recv_from`).
pub struct UdpReceiver {
    socket: UdpSocket,
}

impl UdpReceiver {
    pub fn new() -> anyhow::Result<Self> {
        let socket = UdpSocket::bind("127.0.0.1:0").context("binding the UDP receiver")?;
        socket.set_read_timeout(Some(Duration::from_millis(200)))?;
        Ok(Self { socket })
    }
    pub fn port(&self) -> anyhow::Result<u16> {
        Ok(self.socket.local_addr()?.port())
    }
    /// Records `receipt (after decoding) − send time` of every plot after the first `warmup`.
    pub fn run(
        &self,
        warmup: u64,
        hist: &mut hdrhistogram::Histogram<u64>,
        mut alive: impl FnMut() -> bool,
    ) -> anyhow::Result<u64> {
        let midnight = hop_plot(0).measured_utc_ns.div_euclid(DAY_NS) * DAY_NS;
        let mut buf = [0u8; 2048];
        let mut received = 0;
        loop {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(x) => x,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    if !alive() {
                        bail!("the UDP sender ended before its end of stream");
                    }
                    continue;
                }
                Err(e) => return Err(e).context("UDP receive"),
            };
            let Some((plot, sent, seq)) = plot_of_cat048(&buf[..n], midnight) else {
                bail!("undecodable hop datagram ({n} bytes)");
            };
            let now = monotonic_ns();
            if seq == UDP_END {
                return Ok(received);
            }
            if seq > 0 {
                received += 1;
                if plot.sequence > warmup {
                    let _ = hist.record(now.saturating_sub(sent).max(1));
                }
            }
            self.socket
                .send_to(&seq.to_be_bytes(), from)
                .context("UDP pong")?;
        }
    }
}

// ----- the bench publisher ------------------------------------------------------------------

struct RadarPort {
    id: RadarId,
    _service: boresight_wire::services::PlotService,
    publisher: PlotPublisher,
    stats: PublisherStats,
}

fn publish(cfg: &PublishConfig) -> anyhow::Result<PublishReport> {
    let scenario = Scenario::from_file(&cfg.scenario)?;
    let stream = MergedStream::of(&scenario)?;
    if stream.plots == 0 {
        bail!("the scenario makes no plots");
    }
    let services = Services::open(&cfg.prefix, "bench_publisher")?;
    let notifier = services.notifier(&services.plots_event, PLOTS_SERVICE)?;
    let discards = Arc::new(AtomicU64::new(0));
    // Set before the streams' last batches: those wait for a full consumer, never dropped.
    let end_of_stream = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut ports = Vec::new();
    for id in scenario.radar_ids() {
        let service = services.plots(id)?;
        let publisher =
            services.plot_publisher(&service, discards.clone(), end_of_stream.clone())?;
        ports.push(RadarPort {
            id,
            _service: service,
            publisher,
            stats: PublisherStats {
                radar_id: id,
                ..Default::default()
            },
        });
    }
    let mut report = PublishReport::default();
    let t0 = scenario.start_utc_ns;
    if !handshake(&services, &notifier, &mut ports, cfg.wait_subscribers, t0)? {
        report.terminated = true;
        return Ok(report);
    }

    let mut buf = Vec::new();
    let mut round = 0u64;
    let mut i = 0usize;
    let mut plot_batches = 0u64;
    let started = Instant::now();
    let mut last_signal_check = Instant::now();
    let (interval, warmup, measured) = match cfg.pacing {
        Pacing::Interval {
            interval_ns,
            warmup,
            measured,
        } => (interval_ns, warmup, measured),
        Pacing::Saturate { .. } => (0, 0, u64::MAX),
    };
    let wall0 = monotonic_ns();
    loop {
        match cfg.pacing {
            Pacing::Interval { .. } => {
                if report.plots_published >= warmup + measured {
                    break;
                }
            }
            Pacing::Saturate { duration_s } => {
                if started.elapsed().as_secs_f64() >= duration_s {
                    break;
                }
                if last_signal_check.elapsed() > Duration::from_millis(20) {
                    last_signal_check = Instant::now();
                    if services.node.wait(Duration::ZERO).is_err() {
                        report.terminated = true;
                        break;
                    }
                }
            }
        }
        if i == stream.batches.len() {
            i = 0;
            round += 1;
        }
        let (id, watermark) = stream.batch_into(i, round, &mut buf);
        i += 1;
        let Some(port) = ports.iter_mut().find(|p| p.id == id) else {
            continue;
        };
        if !buf.is_empty() && interval > 0 {
            // The rate limiter: plot batch k leaves at its slot; watermarks go at once.
            let due = wall0 + plot_batches * interval;
            let now = monotonic_ns();
            if due > now {
                if services.node.wait(Duration::from_nanos(due - now)).is_err() {
                    report.terminated = true;
                    break;
                }
            } else if now - due > interval {
                report.late_slots += 1;
            }
        }
        let measuring = report.plots_published >= warmup;
        if measuring && !buf.is_empty() && report.first_measured_mono_ns == 0 {
            // Taken before `send` stamps the first measured plot and after every earlier
            // send returned: plots published at or after it are the measured ones.
            report.first_measured_mono_ns = monotonic_ns();
        }
        if !buf.is_empty() && report.first_send_mono_ns == 0 {
            report.first_send_mono_ns = monotonic_ns();
        }
        send(
            &port.publisher,
            &notifier,
            id,
            watermark,
            &buf,
            false,
            &mut port.stats,
        )?;
        if !buf.is_empty() {
            plot_batches += 1;
            report.last_send_mono_ns = monotonic_ns();
            report.plots_published += buf.len() as u64;
            if measuring {
                report.plots_measured += buf.len() as u64;
            }
        }
    }
    end_of_stream.store(true, std::sync::atomic::Ordering::Relaxed);
    for port in &mut ports {
        let end = t0 + stream.span_ns * (round as i64 + 1);
        send(
            &port.publisher,
            &notifier,
            port.id,
            end,
            &[],
            true,
            &mut port.stats,
        )?;
        report.batches += port.stats.batches;
    }
    report.replays = round;
    report.stalled_discards = discards.load(std::sync::atomic::Ordering::Relaxed);
    Ok(report)
}

/// The publisher role's handshake (`boresight_wire::plot::PlotsReady`), for every radar at
/// once: an empty batch every 50 ms until `want` consumers answered on each radar's service.
/// False on a termination request.
fn handshake(
    services: &Services,
    notifier: &Notifier,
    ports: &mut [RadarPort],
    want: usize,
    t0: i64,
) -> anyhow::Result<bool> {
    let mut ready = Vec::new();
    for p in ports.iter() {
        let svc = services.plots_ready(p.id)?;
        let sub = svc
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow!("ready subscriber: {e:?}"))?;
        ready.push((svc, sub, std::collections::BTreeSet::new()));
    }
    let start = Instant::now();
    let mut last_hello: Option<Instant> = None;
    loop {
        if last_hello.is_none_or(|t| t.elapsed() > Duration::from_millis(50)) {
            for (p, (_, _, answered)) in ports.iter_mut().zip(&ready) {
                if answered.len() < want {
                    send(&p.publisher, notifier, p.id, t0, &[], false, &mut p.stats)?;
                }
            }
            last_hello = Some(Instant::now());
        }
        for (p, (_, sub, answered)) in ports.iter().zip(ready.iter_mut()) {
            while let Ok(Some(a)) = sub.receive() {
                if a.radar_id == p.id {
                    answered.insert(a.consumer_id);
                }
            }
        }
        if ready.iter().all(|(_, _, a)| a.len() >= want) {
            return Ok(true);
        }
        if start.elapsed() > Duration::from_secs(120) {
            bail!("the plot consumers did not answer within 120 s");
        }
        if services.node.wait(Duration::from_millis(2)).is_err() {
            return Ok(false);
        }
    }
}
