//! The integrator role's process shell around [`Tracker`]: plots of all radars, each checked
//! once by the intake's [`PlotCheck`](boresight_wire::PlotCheck), on arrival (live, the default: lowest latency; out-of-sequence plots are
//! handled by the tracker, never dropped) or behind the per-radar watermarks
//! (deterministic: the same output on every run), the calibrator's latest
//! correction table (M7a), and a [`Target`] for every track update on the
//! targets service, carrying the newest plot's publish time for end-to-end
//! latency.

use crate::{CorrectionTable, Tracker, TrackerConfig};
use boresight_wire::consumer::{Delivery, IntakeEnd, IntakeStats, PlotIntake, PlotSink};
use boresight_wire::percentiles::NS_PER_US;
use boresight_wire::services::{
    await_consumers, CorrectionSubscriber, Handshake, Notifier, ServiceError, Services,
    TargetPublisher, TARGETS_SERVICE,
};
use boresight_wire::{monotonic_ns, Plot, RadarSet, RadarSite, SystemOrigin, Target, TargetHeader};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// What one integrator process does.
#[derive(Debug, Clone)]
pub struct IntegratorRoleConfig {
    pub prefix: String,
    pub sites: Vec<RadarSite>,
    pub origin: SystemOrigin,
    pub tracker: TrackerConfig,
    pub delivery: Delivery,
    /// CAT062 out (`udp://…` or `file:…`), with the SAC/SIC it sends as.
    pub cat062: Option<(String, u8, u8)>,
    /// Target consumers ([`boresight_wire::services::TargetReceiver`]) that must have
    /// answered the handshake before the first plot is taken in (0: none, updates go to
    /// whoever is connected), and how long to wait for them.
    pub wait_target_subscribers: usize,
    pub wait_timeout: Duration,
}

impl IntegratorRoleConfig {
    pub fn new(prefix: &str, sites: Vec<RadarSite>, origin: SystemOrigin) -> Self {
        Self {
            prefix: prefix.to_string(),
            sites,
            origin,
            tracker: TrackerConfig::corrected_tight_gate(),
            delivery: Delivery::Live,
            cat062: None,
            wait_target_subscribers: 0,
            wait_timeout: Duration::from_secs(30),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum IntegratorRoleError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error(transparent)]
    Config(#[from] crate::ConfigError),
    #[error("cannot publish targets: {0}")]
    Publish(String),
    #[error("cannot read corrections: {0}")]
    Corrections(String),
    #[error(transparent)]
    Cat062(#[from] super::cat062_out::Cat062Error),
    #[error("{have} of {want} target consumers answered after {waited_s:.1} s: start them before the integrator")]
    NoTargetSubscribers {
        have: usize,
        want: usize,
        waited_s: f64,
    },
}

/// What the integrator reports when it ends.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct IntegratorReport {
    pub ended: String,
    pub mode: String,
    pub plots_received: u64,
    pub plots_accepted: u64,
    pub plots_rejected: u64,
    pub plots_rejected_by_reason: Vec<(String, u64)>,
    /// Batches whose header the intake did not believe (a forged or garbage sequence,
    /// total, or a foreign publisher's end of stream), by reason.
    #[serde(default)]
    pub implausible_batches: Vec<(String, u64)>,
    pub plots_published_by_radars: u64,
    pub lost: u64,
    pub plots_associated: u64,
    pub plots_initiated: u64,
    pub plots_out_of_sequence: u64,
    /// Candidate tracks predicted and gated exactly, and those the cheap bound excluded.
    pub candidates_predicted: u64,
    pub candidates_excluded: u64,
    pub plots_corrected_central: u64,
    pub plots_corrected_at_source: u64,
    pub plots_uncorrected: u64,
    pub tracks_initiated: u64,
    pub tracks_confirmed: u64,
    pub tracks_deleted: u64,
    pub target_updates_published: u64,
    /// Target slices discarded for a consumer that took nothing for 2 s (taken for dead).
    pub target_stalled_discards: u64,
    pub correction_tables_received: u64,
    /// Correction entries rejected (NaN, unknown radar, out of bounds, ...), each skipped while
    /// the table's good entries are used.
    pub corrections_rejected: u64,
    /// Whole correction tables refused (another layout version, a wrong count).
    #[serde(default)]
    pub correction_tables_rejected: u64,
    pub cat062: Option<super::cat062_out::Cat062Stats>,
    /// What the CAT062 output lost without stopping fusion (failed sends, a full queue).
    #[serde(default)]
    pub cat062_losses: Option<super::cat062_out::Cat062Losses>,
    /// Per radar: the times it went silent (no plot while others delivered), for how long,
    /// and whether it was still silent at the end (`role/status.rs`).
    #[serde(default)]
    pub radar_silences: Vec<super::status::RadarSilence>,
    /// Per plot batch, µs: from the newest plot's publication to the integrator taking it
    /// (the hop, plus any queueing), and from taking it to its target updates being sent
    /// (correction lookup, tracking, publication).
    pub arrival_us: Percentiles,
    pub processing_us: Percentiles,
    /// Of the processing, the tracker's share alone (placement, gating, association, update).
    pub tracking_us: Percentiles,
    pub wall_s: f64,
}

/// The latency summaries of the report (µs): the wire contract's one percentile type.
pub use boresight_wire::Percentiles;

/// 1 ns .. 10 min at 3 significant digits.
fn latency_histogram() -> hdrhistogram::Histogram<u64> {
    hdrhistogram::Histogram::new_with_bounds(1, 600_000_000_000, 3).unwrap_or_else(|_| {
        hdrhistogram::Histogram::new(3)
            .unwrap_or_else(|_| unreachable!("3 significant digits are valid"))
    })
}

struct Shell {
    tracker: Tracker,
    table: CorrectionTable,
    corrections: CorrectionSubscriber,
    publisher: TargetPublisher,
    /// Target slices discarded for a consumer taken for dead (see `Services::target_publisher`).
    stalled_discards: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// Set while the last slice goes out (it waits longer for a full consumer).
    end_of_stream: std::sync::Arc<std::sync::atomic::AtomicBool>,
    notifier: Notifier,
    batch_sequence: u64,
    targets_published: u64,
    tables_received: u64,
    /// The CAT062 output's thread: fed without blocking, its failures only counted.
    cat062: Option<super::cat062_out::Cat062Thread>,
    failure: Option<IntegratorRoleError>,
    arrival_ns: hdrhistogram::Histogram<u64>,
    processing_ns: hdrhistogram::Histogram<u64>,
    tracking_ns: hdrhistogram::Histogram<u64>,
    /// Plots per radar, silences and the status line.
    watch: super::status::RadarWatch,
}

impl Shell {
    /// Takes in every correction table waiting (the newest wins; each entry is validated).
    fn poll_corrections(&mut self) {
        loop {
            match self.corrections.receive() {
                Ok(Some(sample)) => {
                    self.tables_received += 1;
                    // A table of another layout version is refused whole and counted.
                    let _ = self
                        .table
                        .update_table(sample.user_header(), sample.payload());
                }
                Ok(None) => break,
                Err(e) => {
                    self.failure
                        .get_or_insert(IntegratorRoleError::Corrections(format!("{e:?}")));
                    break;
                }
            }
        }
    }

    /// Publishes target updates in slices of at most the publisher's first allocation:
    /// a larger slice makes iceoryx2 map a new segment, which vanishes with this process if
    /// a subscriber has not opened it yet (the last updates before exit would be lost).
    fn publish(
        &mut self,
        targets: &[Target],
        end_of_stream: bool,
    ) -> Result<(), IntegratorRoleError> {
        let mut chunks: Vec<&[Target]> = targets.chunks(TARGETS_CHUNK).collect();
        if chunks.is_empty() && end_of_stream {
            chunks.push(&[]);
        }
        let last = chunks.len();
        for (i, chunk) in chunks.into_iter().enumerate() {
            self.publish_slice(chunk, end_of_stream && i + 1 == last)?;
        }
        Ok(())
    }

    fn publish_slice(
        &mut self,
        targets: &[Target],
        end_of_stream: bool,
    ) -> Result<(), IntegratorRoleError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(targets.len())
            .map_err(|e| IntegratorRoleError::Publish(format!("{e:?}")))?;
        self.batch_sequence += 1;
        *sample.user_header_mut() = TargetHeader {
            batch_sequence: self.batch_sequence,
            published_mono_ns: monotonic_ns(),
            count: targets.len() as u32,
            flags: if end_of_stream {
                TargetHeader::END_OF_STREAM
            } else {
                0
            },
        };
        let sample = sample.write_from_fn(|i| targets[i]);
        self.end_of_stream
            .store(end_of_stream, std::sync::atomic::Ordering::Relaxed);
        sample
            .send()
            .map_err(|e| IntegratorRoleError::Publish(format!("{e:?}")))?;
        self.notifier
            .notify()
            .map_err(|e| IntegratorRoleError::Publish(format!("notify: {e:?}")))?;
        self.targets_published += targets.len() as u64;
        if let Some(out) = &mut self.cat062 {
            out.submit(targets);
        }
        Ok(())
    }
}

/// Handshake with the target consumers (see [`boresight_wire::TargetsReady`] and
/// [`await_consumers`]), the hello an empty target slice. `Ok(false)`: SIGINT/SIGTERM came first.
fn target_handshake(
    services: &Services,
    shell: &mut Shell,
    want: usize,
    timeout: Duration,
) -> Result<bool, IntegratorRoleError> {
    if want == 0 {
        return Ok(true);
    }
    let answers = services
        .targets_ready()?
        .subscriber_builder()
        .create()
        .map_err(|e| IntegratorRoleError::Publish(format!("targets ready subscriber: {e:?}")))?;
    let outcome = await_consumers(
        &services.node,
        want,
        timeout,
        || shell.publish_slice(&[], false),
        |answered| {
            while let Ok(Some(answer)) = answers.receive() {
                answered.insert(answer.consumer_id);
            }
        },
    )?;
    match outcome {
        Handshake::Complete => Ok(true),
        Handshake::Terminated => Ok(false),
        Handshake::TimedOut { answered, waited } => Err(IntegratorRoleError::NoTargetSubscribers {
            have: answered,
            want,
            waited_s: waited.as_secs_f64(),
        }),
    }
}

/// Largest target slice published (the publisher's first allocation).
const TARGETS_CHUNK: usize = boresight_wire::services::qos::TARGETS_INITIAL_SLICE_LEN;

impl PlotSink for Shell {
    fn plots(&mut self, plots: &[Plot]) {
        if self.failure.is_some() {
            return;
        }
        let taken = monotonic_ns();
        self.watch.plots(plots);
        let newest_published = plots.iter().map(|p| p.published_mono_ns).max().unwrap_or(0);
        if newest_published > 0 && newest_published <= taken {
            let _ = self.arrival_ns.record((taken - newest_published).max(1));
        }
        self.poll_corrections();
        let tracking = monotonic_ns();
        let targets = self.tracker.process_batch(plots, &self.table);
        let _ = self
            .tracking_ns
            .record(monotonic_ns().saturating_sub(tracking).max(1));
        if let Err(e) = self.publish(&targets, false) {
            self.failure = Some(e);
        }
        let _ = self
            .processing_ns
            .record(monotonic_ns().saturating_sub(taken).max(1));
    }

    fn flush(&mut self) {
        self.poll_corrections();
        let (tracker, cat062) = (&self.tracker, &self.cat062);
        self.watch
            .tick(&self.table, || super::status::StatusCounts {
                tracks: tracker.track_count(),
                tracks_confirmed: tracker.stats().tracks_confirmed,
                rejected: tracker.stats().rejected_total(),
                cat062_dropped: cat062.as_ref().map_or(0, |o| {
                    let losses = o.stats().1;
                    losses.queue_full_targets
                }),
            });
    }
}

/// Runs the integrator until every radar's stream ended, or SIGINT/SIGTERM.
pub fn run(cfg: &IntegratorRoleConfig) -> Result<IntegratorReport, IntegratorRoleError> {
    let started = Instant::now();
    let tracker = Tracker::new(cfg.sites.clone(), cfg.origin, cfg.tracker.clone())?;
    let radars = RadarSet::new(cfg.sites.iter().map(|s| s.id));
    let services = Services::open(&cfg.prefix, "integrator")?;
    // Subscribe to targets' consumers first? No: they subscribe to us; corrections come with
    // history, so the current table arrives at once even when the calibrator started earlier.
    let corrections = services.correction_subscriber()?;
    let stalled_discards = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let end_of_stream = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let publisher = services.target_publisher(stalled_discards.clone(), end_of_stream.clone())?;
    let notifier = services.notifier(&services.targets_event, TARGETS_SERVICE)?;
    let mut intake = PlotIntake::new(&services, radars.clone(), cfg.delivery)?;
    let mut shell = Shell {
        tracker,
        table: CorrectionTable::new(radars),
        corrections,
        publisher,
        stalled_discards,
        end_of_stream,
        notifier,
        batch_sequence: 0,
        targets_published: 0,
        tables_received: 0,
        cat062: match &cfg.cat062 {
            Some((dest, sac, sic)) => Some(super::cat062_out::Cat062Thread::start(
                super::cat062_out::Cat062Output::open(dest, *sac, *sic, cfg.origin)?,
                super::cat062_out::CAT062_QUEUE_BATCHES,
            )?),
            None => None,
        },
        failure: None,
        arrival_ns: latency_histogram(),
        processing_ns: latency_histogram(),
        tracking_ns: latency_histogram(),
        watch: super::status::RadarWatch::new(&cfg.sites, matches!(cfg.delivery, Delivery::Live)),
    };
    // The plots publishers wait for our plot handshake meanwhile, so nothing is missed.
    if !target_handshake(
        &services,
        &mut shell,
        cfg.wait_target_subscribers,
        cfg.wait_timeout,
    )? {
        return Ok(report(
            &shell,
            &intake.stats(),
            IntakeEnd::Terminated,
            cfg.delivery,
            started.elapsed().as_secs_f64(),
        ));
    }
    let end = intake.run(&mut shell)?;
    if end == IntakeEnd::AllStreamsEnded {
        shell.watch.finish();
    }
    if let Some(e) = shell.failure.take() {
        return Err(e);
    }
    // Retire what is left at the end of the streams, then tell the consumers we are done.
    if let Some(clock) = shell.tracker.clock_utc_ns() {
        let horizon = clock + Duration::from_secs(3600).as_nanos() as i64;
        let last = shell.tracker.advance_to(horizon);
        shell.publish(&last, false)?;
    }
    shell.publish(&[], true)?;
    if let Some(out) = &mut shell.cat062 {
        out.finish();
    }
    Ok(report(
        &shell,
        &intake.stats(),
        end,
        cfg.delivery,
        started.elapsed().as_secs_f64(),
    ))
}

fn report(
    shell: &Shell,
    intake: &IntakeStats,
    end: IntakeEnd,
    delivery: Delivery,
    wall_s: f64,
) -> IntegratorReport {
    let t = shell.tracker.stats();
    let mut rejected: Vec<(String, u64)> = intake
        .rejected_by_reason()
        .into_iter()
        .map(|(k, n)| (k.to_string(), n))
        .collect();
    // Each reason once: the tracker's count of a reason the intake names too is added to it.
    for (k, n) in t.rejections().filter(|(_, n)| *n > 0) {
        match rejected.iter_mut().find(|(m, _)| m == k) {
            Some(entry) => entry.1 += n,
            None => rejected.push((k.to_string(), n)),
        }
    }
    IntegratorReport {
        ended: match end {
            IntakeEnd::AllStreamsEnded => "all_streams_ended".into(),
            IntakeEnd::Terminated => "terminated".into(),
        },
        mode: match delivery {
            Delivery::Live => "live".into(),
            Delivery::Deterministic { .. } => "deterministic".into(),
        },
        plots_received: intake.plots_received,
        plots_accepted: t.plots_associated + t.plots_initiated,
        plots_rejected: intake.rejected_total() + t.rejected_total(),
        plots_rejected_by_reason: rejected,
        implausible_batches: intake
            .implausible_by_reason()
            .into_iter()
            .map(|(k, n)| (k.to_string(), n))
            .collect(),
        plots_published_by_radars: intake.published_total(),
        lost: intake.lost(),
        plots_associated: t.plots_associated,
        plots_initiated: t.plots_initiated,
        plots_out_of_sequence: t.plots_out_of_sequence,
        candidates_predicted: t.candidates_predicted,
        candidates_excluded: t.candidates_excluded,
        plots_corrected_central: t.plots_corrected_central,
        plots_corrected_at_source: t.plots_corrected_at_source,
        plots_uncorrected: t.plots_uncorrected,
        tracks_initiated: t.tracks_initiated,
        tracks_confirmed: t.tracks_confirmed,
        tracks_deleted: t.tracks_deleted,
        target_updates_published: shell.targets_published,
        target_stalled_discards: shell
            .stalled_discards
            .load(std::sync::atomic::Ordering::Relaxed),
        correction_tables_received: shell.tables_received,
        corrections_rejected: shell.table.stats().rejected_total(),
        correction_tables_rejected: shell.table.stats().rejected_tables,
        cat062: shell.cat062.as_ref().map(|o| o.stats().0),
        cat062_losses: shell.cat062.as_ref().map(|o| o.stats().1),
        arrival_us: Percentiles::of(&shell.arrival_ns, NS_PER_US),
        processing_us: Percentiles::of(&shell.processing_ns, NS_PER_US),
        tracking_us: Percentiles::of(&shell.tracking_ns, NS_PER_US),
        radar_silences: shell.watch.silences(),
        wall_s,
    }
}
