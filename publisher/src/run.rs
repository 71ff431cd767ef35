//! The publisher role's entry point: publishes one radar's plots in
//! measurement-time order, paced by the scenario's `speed` (N × real time) or,
//! with `speed = 0`, as fast as the consumers take them **without losing
//! any**: the plots service never overwrites, a full subscriber makes `send`
//! wait (iceoryx2 back-pressure), and the publisher waits for its expected
//! subscribers before the first plot, because the service keeps no history.

use boresight_scenario::{Batching, RadarSpec, Scenario};
use boresight_simulator::{sector_boundaries, SimulatedRadar, World};
use boresight_wire::services::{Handshake, PlotPublisher, ServiceError, Services, PLOTS_SERVICE};
use boresight_wire::{monotonic_ns, Plot, PlotBatchHeader, RadarId};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What one publisher process does.
#[derive(Debug, Clone)]
pub struct PublisherConfig {
    /// iceoryx2 prefix of the deployment.
    pub prefix: String,
    pub radar_id: RadarId,
    pub scenario: Scenario,
    /// Subscribers of the plots service to wait for before the first plot.
    pub wait_subscribers: usize,
    pub wait_timeout: Duration,
    /// Method rule M7b: subscribe to the calibrator's corrections and correct this radar's
    /// plots before publishing (marking the correction and its epoch in each plot).
    pub apply_corrections: bool,
}

/// What a publisher did, for the report.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PublisherStats {
    pub radar_id: RadarId,
    pub plots_published: u64,
    pub batches: u64,
    /// Empty batches that only carry a watermark (sector crossings).
    pub watermarks: u64,
    /// Plots corrected at the source (M7b), and correction tables received.
    pub plots_corrected: u64,
    pub correction_tables_received: u64,
    /// Correction entries rejected (NaN, unknown radar, out of bounds, ...); the good entries
    /// of the same table are used.
    pub corrections_rejected: u64,
    /// Whole correction tables refused (another layout version, a wrong count).
    #[serde(default)]
    pub correction_tables_rejected: u64,
    /// True when a termination signal ended the run before the source was exhausted.
    pub terminated: bool,
    /// Plots of the source that were never sent because the run ended early (a simulated
    /// radar knows them all; a recording's rest is not read, and only `terminated` says so).
    #[serde(default)]
    pub plots_unsent: u64,
    /// Samples discarded for a subscriber that took nothing for
    /// `qos::STALLED_RECEIVER_TIMEOUT` (a dead or hung consumer); 0 in a healthy run.
    pub stalled_discards: u64,
    pub wall_s: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum PublisherError {
    #[error("radar {0} is not in the scenario")]
    UnknownRadar(RadarId),
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error("{have} of {want} plot consumers answered after {waited_s:.1} s: start the calibrator and integrator first")]
    NoSubscribers {
        have: usize,
        want: usize,
        waited_s: f64,
    },
    #[error("sending on {PLOTS_SERVICE} failed: {0}")]
    Send(String),
    #[error("radar source: {0}")]
    Source(String),
}

/// How long an M7b publisher waits at start for the calibrator's current correction table.
pub const CORRECTION_TABLE_WAIT: Duration = Duration::from_secs(1);

/// One batch to publish: its plots and the radar's watermark after it.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    pub watermark_utc_ns: i64,
    pub plots: Vec<Plot>,
}

/// Cuts a radar's ordered plots into batches: with [`Batching::Plot`] one
/// batch per plot plus an empty watermark batch at every sector boundary; with
/// [`Batching::Sector`] one batch per antenna sector. Every batch's watermark
/// is a time no later plot precedes.
pub fn batches(plots: &[Plot], boundaries_utc_ns: &[i64], batching: Batching) -> Vec<Batch> {
    let mut out = Vec::new();
    let mut i = 0;
    for &b in boundaries_utc_ns {
        let start = i;
        while i < plots.len() && plots[i].measured_utc_ns <= b {
            i += 1;
        }
        match batching {
            Batching::Plot => {
                out.extend(plots[start..i].iter().map(|p| Batch {
                    watermark_utc_ns: p.measured_utc_ns,
                    plots: vec![*p],
                }));
                out.push(Batch {
                    watermark_utc_ns: b,
                    plots: Vec::new(),
                });
            }
            Batching::Sector => out.push(Batch {
                watermark_utc_ns: b,
                plots: plots[start..i].to_vec(),
            }),
        }
    }
    // Plots after the last boundary (none in practice: the last boundary is near the end).
    for p in &plots[i..] {
        out.push(Batch {
            watermark_utc_ns: p.measured_utc_ns,
            plots: vec![*p],
        });
    }
    out
}

/// Builds the simulated radar's batches for a scenario.
pub fn simulated_batches(
    scenario: &Scenario,
    radar_id: RadarId,
) -> Result<Vec<Batch>, PublisherError> {
    let spec = scenario
        .radar(radar_id)
        .ok_or(PublisherError::UnknownRadar(radar_id))?;
    let world = World::from_scenario(scenario);
    let plots = SimulatedRadar::new(spec).plots(&world, scenario.seed);
    Ok(radar_batches(scenario, spec, &plots))
}

/// Cuts a simulated radar's ordered plots into the batches its publisher sends: the
/// scenario's batching at the radar's antenna sector boundaries.
pub fn radar_batches(scenario: &Scenario, spec: &RadarSpec, plots: &[Plot]) -> Vec<Batch> {
    let boundaries = sector_boundaries(
        spec,
        scenario.sectors_per_scan,
        scenario.start_utc_ns,
        scenario.duration_s,
    );
    batches(plots, &boundaries, scenario.batching)
}

/// A radar's way into shared memory: its plots service, the back-pressured publisher, the
/// wake-up notifier, and the consumers' handshake.
pub struct Outlet {
    pub services: Services,
    _plots: boresight_wire::services::PlotService,
    publisher: PlotPublisher,
    notifier: boresight_wire::services::Notifier,
    stalled_discards: Arc<AtomicU64>,
    end_of_stream: Arc<std::sync::atomic::AtomicBool>,
    radar_id: RadarId,
}

impl Outlet {
    pub fn open(prefix: &str, radar_id: RadarId) -> Result<Self, PublisherError> {
        let services = Services::open(prefix, &format!("publisher_{radar_id}"))?;
        let plots = services.plots(radar_id)?;
        let stalled_discards = Arc::new(AtomicU64::new(0));
        let end_of_stream = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let publisher =
            services.plot_publisher(&plots, stalled_discards.clone(), end_of_stream.clone())?;
        let notifier = services.notifier(&services.plots_event, PLOTS_SERVICE)?;
        Ok(Self {
            services,
            _plots: plots,
            publisher,
            notifier,
            stalled_discards,
            end_of_stream,
            radar_id,
        })
    }

    /// Handshake (see `boresight_wire::plot::PlotsReady`): an empty batch at `t0_utc_ns`,
    /// repeated every 50 ms for consumers that subscribe later (the service keeps no
    /// history), until `wait_subscribers` consumers answered that their subscriber is
    /// connected. `Ok(false)`: a termination signal came first.
    pub fn handshake(
        &self,
        wait_subscribers: usize,
        wait_timeout: Duration,
        t0_utc_ns: i64,
        stats: &mut PublisherStats,
    ) -> Result<bool, PublisherError> {
        let ready_service = self.services.plots_ready(self.radar_id)?;
        let ready = ready_service
            .subscriber_builder()
            .create()
            .map_err(|e| PublisherError::Send(format!("ready subscriber: {e:?}")))?;
        let outcome = boresight_wire::services::await_consumers(
            &self.services.node,
            wait_subscribers,
            wait_timeout,
            || self.send(t0_utc_ns, &[], false, stats),
            |answered| {
                while let Ok(Some(answer)) = ready.receive() {
                    if answer.radar_id == self.radar_id {
                        answered.insert(answer.consumer_id);
                    }
                }
            },
        )?;
        match outcome {
            Handshake::Complete => Ok(true),
            Handshake::Terminated => Ok(false),
            Handshake::TimedOut { answered, waited } => Err(PublisherError::NoSubscribers {
                have: answered,
                want: wait_subscribers,
                waited_s: waited.as_secs_f64(),
            }),
        }
    }

    /// Sends one batch (waiting while a consumer is full) and wakes the consumers. A batch
    /// larger than the publisher's first allocation goes out as several slices (each but the
    /// last with its own newest plot as watermark): a larger slice makes iceoryx2 map a new
    /// segment, which vanishes with this process if a subscriber has not opened it yet.
    pub fn send(
        &self,
        watermark_utc_ns: i64,
        plots: &[Plot],
        end_of_stream: bool,
        stats: &mut PublisherStats,
    ) -> Result<(), PublisherError> {
        let chunk = boresight_wire::services::qos::PLOTS_INITIAL_SLICE_LEN;
        let mut rest = plots;
        while rest.len() > chunk {
            let (head, tail) = rest.split_at(chunk);
            let head_watermark = head
                .iter()
                .map(|p| p.measured_utc_ns)
                .max()
                .unwrap_or(watermark_utc_ns);
            send(
                &self.publisher,
                &self.notifier,
                self.radar_id,
                head_watermark,
                head,
                false,
                stats,
            )?;
            rest = tail;
        }
        self.end_of_stream.store(end_of_stream, Ordering::Relaxed);
        send(
            &self.publisher,
            &self.notifier,
            self.radar_id,
            watermark_utc_ns,
            rest,
            end_of_stream,
            stats,
        )?;
        stats.stalled_discards = self.stalled_discards.load(Ordering::Relaxed);
        Ok(())
    }

    /// True once SIGINT/SIGTERM arrived (checks without sleeping).
    pub fn terminated(&self) -> bool {
        boresight_wire::signals::termination_requested()
    }
}

/// Runs the publisher until its source is exhausted or SIGINT/SIGTERM.
pub fn run(cfg: &PublisherConfig) -> Result<PublisherStats, PublisherError> {
    let started = Instant::now();
    let batches = simulated_batches(&cfg.scenario, cfg.radar_id)?;
    let outlet = Outlet::open(&cfg.prefix, cfg.radar_id)?;
    let services = &outlet.services;
    let mut stats = PublisherStats {
        radar_id: cfg.radar_id,
        ..Default::default()
    };
    let t0 = cfg.scenario.start_utc_ns;
    let total: u64 = batches.iter().map(|b| b.plots.len() as u64).sum();
    if !outlet.handshake(cfg.wait_subscribers, cfg.wait_timeout, t0, &mut stats)? {
        stats.terminated = true;
        stats.plots_unsent = total;
        stats.wall_s = started.elapsed().as_secs_f64();
        return Ok(stats);
    }

    let mut m7b = if cfg.apply_corrections {
        Some(SourceCorrector::new(services, cfg.radar_id, &cfg.scenario)?)
    } else {
        None
    };
    // M7b: a radar that starts while a calibrator runs takes the current table (its history)
    // before its first plot; without a calibrator it starts uncorrected after a short wait.
    if let Some(corrector) = &mut m7b {
        let wait_start = Instant::now();
        while corrector.current().is_none() && wait_start.elapsed() < CORRECTION_TABLE_WAIT {
            corrector.poll(&mut stats);
            if boresight_wire::signals::pause(&services.node, Duration::from_millis(2)) {
                stats.terminated = true;
                break;
            }
        }
    }
    let speed = cfg.scenario.speed;
    let wall0 = Instant::now();
    let mut last_signal_check = Instant::now();
    for batch in &batches {
        if speed > 0.0 {
            // Pace: the batch leaves when the simulated time reaches its watermark.
            let due = Duration::try_from_secs_f64(
                ((batch.watermark_utc_ns - t0) as f64 * 1e-9 / speed).max(0.0),
            )
            .unwrap_or(Duration::MAX);
            let now = wall0.elapsed();
            if due > now && boresight_wire::signals::pause(&services.node, due - now) {
                stats.terminated = true;
                break;
            }
        } else if last_signal_check.elapsed() > Duration::from_millis(20) {
            last_signal_check = Instant::now();
            if outlet.terminated() {
                stats.terminated = true;
                break;
            }
        }
        match &mut m7b {
            Some(corrector) => {
                corrector.poll(&mut stats);
                let corrected: Vec<Plot> = batch
                    .plots
                    .iter()
                    .map(|p| corrector.apply(p, &mut stats))
                    .collect();
                outlet.send(batch.watermark_utc_ns, &corrected, false, &mut stats)?;
            }
            None => outlet.send(batch.watermark_utc_ns, &batch.plots, false, &mut stats)?,
        }
    }
    // The end of the stream, also after a termination request, so consumers finish cleanly.
    let end = batches.last().map_or(t0, |b| b.watermark_utc_ns);
    outlet.send(end, &[], true, &mut stats)?;
    stats.plots_unsent = total.saturating_sub(stats.plots_published);
    stats.wall_s = started.elapsed().as_secs_f64();
    Ok(stats)
}

/// Method rule M7b at the radar: the latest *converged* correction of this radar from the
/// calibrator's table is applied to every plot before it is published (azimuth, range offset
/// and gain, and the time-stamp offset, each only when the correction marks it valid), and the
/// plot is marked `CORRECTED_AT_SOURCE` with what was applied and the correction's epoch, so
/// the integrator never corrects it twice. Without a converged correction, plots go out
/// uncorrected (the integrator then fuses them with a widened covariance). The plot is
/// corrected with the wire contract's arithmetic
/// ([`boresight_wire::correction::corrected_at_source`]), the same the integrator's central
/// corrector uses (M7a), so both modes give the same fused output.
///
/// Every table is taken into a [`CorrectionTable`](boresight_wire::CorrectionTable), as the
/// integrator does: every entry validated (any radar's: a table with NaN, an unknown radar or
/// a gain of 10⁶ ppm is a defective table, counted per entry in `corrections_rejected`), the
/// good entries kept, a table of another layout version refused whole
/// (`correction_tables_rejected`).
pub struct SourceCorrector {
    subscriber: boresight_wire::services::CorrectionSubscriber,
    table: boresight_wire::CorrectionTable,
    radar_id: RadarId,
}

impl SourceCorrector {
    pub fn new(
        services: &Services,
        radar_id: RadarId,
        scenario: &Scenario,
    ) -> Result<Self, PublisherError> {
        Ok(Self {
            subscriber: services.correction_subscriber()?,
            table: boresight_wire::CorrectionTable::new(boresight_wire::RadarSet::new(
                scenario.radar_ids(),
            )),
            radar_id,
        })
    }

    /// Takes in every waiting correction table.
    pub fn poll(&mut self, stats: &mut PublisherStats) {
        while let Ok(Some(sample)) = self.subscriber.receive() {
            stats.correction_tables_received += 1;
            self.take(sample.user_header(), sample.payload(), stats);
        }
    }

    /// Takes one table (validated, counted; module documentation).
    pub fn take(
        &mut self,
        header: &boresight_wire::CorrectionHeader,
        corrections: &[boresight_wire::Correction],
        stats: &mut PublisherStats,
    ) {
        let _ = self.table.update_table(header, corrections);
        let s = self.table.stats();
        stats.corrections_rejected = s.rejected_total();
        stats.correction_tables_rejected = s.rejected_tables;
    }

    /// This radar's newest valid correction, whatever its state.
    pub fn current(&self) -> Option<&boresight_wire::Correction> {
        self.table.get(self.radar_id)
    }

    pub fn apply(&self, plot: &Plot, stats: &mut PublisherStats) -> Plot {
        match self.table.converged(self.radar_id) {
            Some(c) => {
                stats.plots_corrected += 1;
                boresight_wire::correction::corrected_at_source(plot, c)
            }
            None => *plot,
        }
    }
}

/// Sends one batch and wakes the consumers.
pub fn send(
    publisher: &PlotPublisher,
    notifier: &boresight_wire::services::Notifier,
    radar_id: RadarId,
    watermark_utc_ns: i64,
    plots: &[Plot],
    end_of_stream: bool,
    stats: &mut PublisherStats,
) -> Result<(), PublisherError> {
    let mut sample = publisher
        .loan_slice_uninit(plots.len())
        .map_err(|e| PublisherError::Send(format!("{e:?}")))?;
    let now = monotonic_ns();
    stats.batches += 1;
    stats.plots_published += plots.len() as u64;
    if plots.is_empty() {
        stats.watermarks += 1;
    }
    *sample.user_header_mut() = PlotBatchHeader {
        watermark_utc_ns,
        published_mono_ns: now,
        batch_sequence: stats.batches,
        plots_published_total: stats.plots_published,
        radar_id,
        flags: if end_of_stream {
            PlotBatchHeader::END_OF_STREAM
        } else {
            0
        },
        plot_count: plots.len() as u32,
    };
    let sample = sample.write_from_fn(|i| Plot {
        published_mono_ns: now,
        ..plots[i]
    });
    sample
        .send()
        .map_err(|e| PublisherError::Send(format!("{e:?}")))?;
    notifier
        .notify()
        .map_err(|e| PublisherError::Send(format!("notify: {e:?}")))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(t: i64, seq: u64) -> Plot {
        Plot {
            measured_utc_ns: t,
            sequence: seq,
            ..Plot::default()
        }
    }

    #[test]
    fn batching_keeps_every_plot_and_honours_watermarks() {
        let plots = [p(1, 1), p(5, 2), p(5, 3), p(12, 4), p(31, 5)];
        let bounds = [10, 20, 30];
        for mode in [Batching::Plot, Batching::Sector] {
            let b = batches(&plots, &bounds, mode);
            let flat: Vec<u64> = b
                .iter()
                .flat_map(|x| x.plots.iter().map(|q| q.sequence))
                .collect();
            assert_eq!(flat, vec![1, 2, 3, 4, 5], "{mode:?}");
            // No plot of a later batch is older than an earlier batch's watermark.
            for (i, x) in b.iter().enumerate() {
                for y in &b[i + 1..] {
                    assert!(
                        y.plots
                            .iter()
                            .all(|q| q.measured_utc_ns >= x.watermark_utc_ns),
                        "{mode:?}"
                    );
                }
            }
        }
        assert_eq!(batches(&plots, &bounds, Batching::Sector).len(), 4);
        assert_eq!(batches(&plots, &bounds, Batching::Plot).len(), 8);
    }
}
