//! The plot intake every consumer (calibrator, integrator, tools) runs: one
//! subscriber on the plots service, woken by its event service, that
//! validates every batch header and runs every plot through the process's one
//! [`PlotCheck`] (a process never trusts what another wrote into shared memory;
//! nothing behind the intake checks again), and delivers the accepted plots
//! either on arrival ([`Delivery::Live`]) or in global measurement-time order
//! behind the per-radar watermarks ([`Delivery::Deterministic`]).

use crate::check::PlotCheck;
use crate::order::WatermarkMerge;
use crate::plot::{Plot, PlotBatchHeader, PlotRejection, PlotsReady};
use crate::radar::RadarSet;
use crate::services::{
    Listener, PlotService, PlotSubscriber, ReadyPublisher, ReadyService, ServiceError, Services,
    PLOTS_SERVICE,
};
use crate::time::monotonic_ns;
use iceoryx2::prelude::*;
use std::time::Duration;

/// Batches one live drain delivers at most before the intake flushes and looks for signals.
pub const MAX_LIVE_BATCHES_PER_DRAIN: usize = 256;

/// Plots the deterministic intake holds at most before it stops taking batches of radars
/// that are ahead of the slowest one.
pub const MAX_PENDING_PLOTS: usize = 200_000;

/// How often an idle intake flushes its sink and looks for signals.
const IDLE_TICK: Duration = Duration::from_millis(100);

/// Largest step of a radar's batch sequence between two batches a consumer reads: batches
/// a stalled consumer missed (the publisher discards for it) make steps, never 2³² of them.
pub const MAX_BATCH_STEP: u64 = 1 << 32;
/// Largest batch a plausible publisher sends: the published total may advance by at most
/// this many plots per batch missed, besides the batch's own.
pub const MAX_PLOTS_PER_BATCH: u64 = 1 << 20;
/// Largest step of a radar's plot sequence between two accepted plots (plots lost between
/// them): 2³² is days of a saturated radar; 2⁶² is a garbage or forged number that, once
/// believed, would make every later genuine plot a "duplicate".
pub const MAX_SEQUENCE_STEP: u64 = 1 << 32;

/// Why the intake did not believe a batch, or a plot, that passed the field-by-field checks
/// (shared memory is data, not truth: docs/threat-model.md). The stream's state is left as
/// it was, so the radar's next genuine batch is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Implausible {
    /// A batch sequence not after the stream's last, or more than [`MAX_BATCH_STEP`] after it
    /// (a replayed or forged header).
    BatchSequence,
    /// A published total that does not grow by the batch's plots, or grows by more than the
    /// batches missed can hold ([`MAX_PLOTS_PER_BATCH`]): it would count plots as lost that
    /// no radar sent.
    PublishedTotal,
    /// A batch (an end of stream, say) from another publisher than the one whose stream this
    /// is, that does not continue that stream (its batch sequence is not the next).
    ForeignPublisher,
    /// A plot whose sequence is more than [`MAX_SEQUENCE_STEP`] after its radar's last.
    SequenceJump,
}

impl Implausible {
    pub const ALL: [Implausible; 4] = [
        Self::BatchSequence,
        Self::PublishedTotal,
        Self::ForeignPublisher,
        Self::SequenceJump,
    ];
    /// Short stable name for reports (snake_case), beside [`PlotRejection::name`]'s.
    pub fn name(self) -> &'static str {
        match self {
            Self::BatchSequence => "implausible_batch_sequence",
            Self::PublishedTotal => "implausible_published_total",
            Self::ForeignPublisher => "foreign_publisher",
            Self::SequenceJump => "sequence_jump",
        }
    }
    pub fn index(self) -> usize {
        self as usize
    }
}

/// What the intake believes of one radar's stream: the publisher it comes from, its last
/// batch sequence and published total (from believed headers only).
#[derive(Debug, Clone, Copy, Default)]
struct StreamState {
    publisher: Option<iceoryx2::identifiers::UniquePublisherId>,
    batch_sequence: u64,
    total: u64,
}

impl StreamState {
    /// The plausibility of a header (see [`Implausible`]) from `publisher` with `n` plots.
    fn judge(
        &self,
        publisher: iceoryx2::identifiers::UniquePublisherId,
        header: &PlotBatchHeader,
        n: u64,
    ) -> Result<(), Implausible> {
        let b = header.batch_sequence;
        let (b0, t0) = (self.batch_sequence, self.total);
        if self.publisher.is_some_and(|p| p != publisher) && b != b0.wrapping_add(1) {
            return Err(Implausible::ForeignPublisher);
        }
        if b <= b0 || b - b0 > MAX_BATCH_STEP {
            return Err(Implausible::BatchSequence);
        }
        let missed = b - b0 - 1;
        let grown = header.plots_published_total.checked_sub(t0);
        match grown {
            Some(g) if g >= n && g - n <= missed.saturating_mul(MAX_PLOTS_PER_BATCH) => Ok(()),
            _ => Err(Implausible::PublishedTotal),
        }
    }
}

/// How accepted plots are handed to the sink.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// On arrival, batch by batch (lowest latency).
    Live,
    /// In (measurement time, radar id, sequence) order behind the watermarks; a radar that
    /// makes no progress for `max_wait` stops holding the others back.
    Deterministic { max_wait: Duration },
}

/// Per-radar intake figures.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RadarIntake {
    pub radar_id: u16,
    /// Plots received in batches of this radar (accepted or not).
    pub received: u64,
    pub accepted: u64,
    /// The radar's own count of plots published, from its newest batch header.
    pub published_total: u64,
    pub ended: bool,
}

/// What an intake saw. `lost = Σ published_total − Σ received` once every stream ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct IntakeStats {
    pub batches: u64,
    pub plots_received: u64,
    pub plots_accepted: u64,
    /// Rejections per [`PlotRejection::index`] (the intake's [`PlotCheck`]).
    pub rejected: [u64; PlotRejection::ALL.len()],
    /// Batches whose header was invalid (their plots are counted as rejected).
    pub bad_batches: u64,
    /// Plots missing according to per-radar sequence gaps.
    pub sequence_gaps: u64,
    /// Batches not believed, per [`Implausible::index`] (for `SequenceJump`: plots).
    pub implausible_batches: [u64; Implausible::ALL.len()],
    /// Plots not used because their batch (or the plot itself) was not believed, per
    /// [`Implausible::index`]; part of [`IntakeStats::rejected_total`].
    pub implausible_plots: [u64; Implausible::ALL.len()],
    pub late_plots: u64,
    pub stall_releases: u64,
    pub radars: Vec<RadarIntake>,
}

impl IntakeStats {
    /// Plots received and not used: the check's rejections and the implausible ones.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum::<u64>() + self.implausible_plots.iter().sum::<u64>()
    }
    pub fn published_total(&self) -> u64 {
        self.radars.iter().map(|r| r.published_total).sum()
    }
    /// Plots the radars say they published that never arrived here, radar by radar (the
    /// totals of believed headers less the plots of believed batches).
    pub fn lost(&self) -> u64 {
        self.radars
            .iter()
            .map(|r| r.published_total.saturating_sub(r.received))
            .sum()
    }
    /// (reason, plots) of every reason with plots not used: [`PlotRejection`]'s, then
    /// [`Implausible`]'s.
    pub fn rejected_by_reason(&self) -> Vec<(&'static str, u64)> {
        PlotRejection::ALL
            .iter()
            .map(|r| (r.name(), self.rejected[r.index()]))
            .chain(
                Implausible::ALL
                    .iter()
                    .map(|r| (r.name(), self.implausible_plots[r.index()])),
            )
            .filter(|(_, n)| *n > 0)
            .collect()
    }
    /// (reason, batches) of every [`Implausible`] reason that occurred (an end of stream from
    /// a foreign publisher holds no plot, but is counted here).
    pub fn implausible_by_reason(&self) -> Vec<(&'static str, u64)> {
        Implausible::ALL
            .iter()
            .map(|r| (r.name(), self.implausible_batches[r.index()]))
            .filter(|(_, n)| *n > 0)
            .collect()
    }
}

/// The consumer's side of the intake.
pub trait PlotSink {
    /// Accepted plots of one received batch: on arrival (live), or in global order of the
    /// batches' newest plots (deterministic).
    fn plots(&mut self, plots: &[Plot]);
    /// Called once per wake-up after the plots were delivered, and at least every
    /// `tick` while idle: publish what is due, poll other services.
    fn flush(&mut self) {}
}

/// Why [`PlotIntake::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntakeEnd {
    /// Every radar sent END_OF_STREAM and every plot was delivered.
    AllStreamsEnded,
    /// SIGINT or SIGTERM.
    Terminated,
}

pub struct PlotIntake {
    /// One subscriber per radar, indexed like the radar set; the services stay open with them.
    subscribers: Vec<(PlotService, PlotSubscriber)>,
    /// Per radar: the answer port, and whether we answered already.
    ready: Vec<(ReadyService, ReadyPublisher, bool)>,
    consumer_id: u64,
    listener: Option<Listener>,
    /// The process's one check of every plot (and its rejection counts).
    check: PlotCheck,
    merge: Option<WatermarkMerge>,
    stats: IntakeStats,
    accepted_buf: Vec<Plot>,
    /// Live mode: the next batch of each radar, waiting for the oldest-first delivery.
    heads: Vec<Vec<Plot>>,
    /// Per radar: what the believed headers said so far.
    streams: Vec<StreamState>,
}

/// What [`PlotIntake::take_one`] learnt of a batch besides its plots.
struct Taken {
    /// `None`: a bad batch (counted), whose plots are not used.
    radar_index: Option<usize>,
    watermark_utc_ns: i64,
    end_of_stream: bool,
    received_mono_ns: u64,
}

impl PlotIntake {
    /// Creates the subscriber and listener. Create it before the publishers start, or
    /// their first plots are not seen (the plots service keeps no history).
    pub fn new(
        services: &Services,
        radars: RadarSet,
        delivery: Delivery,
    ) -> Result<Self, ServiceError> {
        Self::with_check(services, PlotCheck::new(radars), delivery)
    }

    /// [`PlotIntake::new`] with a given check, e.g. one that continues a persisted order
    /// check (a restarted calibrator); its radars are the intake's.
    pub fn with_check(
        services: &Services,
        check: PlotCheck,
        delivery: Delivery,
    ) -> Result<Self, ServiceError> {
        let radars = check.radars().clone();
        let radar_count = radars.len();
        let mut subscribers = Vec::with_capacity(radar_count);
        let mut ready = Vec::with_capacity(radars.len());
        for &id in radars.ids() {
            let svc = services.plots(id)?;
            let sub = services.plot_subscriber(&svc)?;
            subscribers.push((svc, sub));
            let rsvc = services.plots_ready(id)?;
            let rpub = rsvc
                .publisher_builder()
                .create()
                .map_err(|e| ServiceError::Port {
                    service: PLOTS_SERVICE,
                    cause: format!("ready: {e:?}"),
                })?;
            ready.push((rsvc, rpub, false));
        }
        let consumer_id = crate::services::new_consumer_id();
        let listener = services.listener(&services.plots_event, PLOTS_SERVICE)?;
        let merge = match delivery {
            Delivery::Live => None,
            Delivery::Deterministic { max_wait } => Some(WatermarkMerge::new(
                radars.ids(),
                max_wait.as_nanos() as u64,
                monotonic_ns(),
            )),
        };
        let stats = IntakeStats {
            radars: radars
                .ids()
                .iter()
                .map(|&id| RadarIntake {
                    radar_id: id,
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        };
        Ok(Self {
            subscribers,
            ready,
            consumer_id,
            listener: Some(listener),
            check,
            merge,
            stats,
            accepted_buf: Vec::new(),
            heads: vec![Vec::new(); radar_count],
            streams: vec![StreamState::default(); radar_count],
        })
    }

    pub fn stats(&self) -> IntakeStats {
        let mut s = self.stats.clone();
        s.rejected = *self.check.rejections();
        s.sequence_gaps = self.check.sequence_gaps();
        if let Some(m) = &self.merge {
            s.late_plots = m.late_plots;
            s.stall_releases = m.stall_releases;
        }
        s
    }

    fn all_ended(&self) -> bool {
        self.stats.radars.iter().all(|r| r.ended)
    }

    /// Blocks, delivering plots to `sink`, until every stream ended or a termination signal.
    pub fn run(&mut self, sink: &mut impl PlotSink) -> Result<IntakeEnd, ServiceError> {
        let Some(listener) = self.listener.take() else {
            return Err(ServiceError::Port {
                service: PLOTS_SERVICE,
                cause: "intake already running".into(),
            });
        };
        let result = self.run_with(&listener, sink);
        self.listener = Some(listener);
        result
    }

    fn run_with(
        &mut self,
        listener: &Listener,
        sink: &mut impl PlotSink,
    ) -> Result<IntakeEnd, ServiceError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(|e| ServiceError::Port {
                service: PLOTS_SERVICE,
                cause: format!("waitset: {e:?}"),
            })?;
        let guard = waitset
            .attach_notification(listener)
            .map_err(|e| ServiceError::Port {
                service: PLOTS_SERVICE,
                cause: format!("attach: {e:?}"),
            })?;
        let mut more = false;
        loop {
            // Drain first: plots may have been sent before we attached.
            more |= self.drain(sink)?;
            sink.flush();
            if self.all_ended() && self.merge.as_ref().is_none_or(|m| m.is_finished()) && !more {
                return Ok(IntakeEnd::AllStreamsEnded);
            }
            // Batches left waiting by a bounded drain: only look for signals, do not sleep.
            let timeout = if more { Duration::ZERO } else { IDLE_TICK };
            more = false;
            let mut woke = false;
            let result = waitset.wait_and_process_once_with_timeout(
                |id| {
                    woke |= id.has_event_from(&guard);
                    CallbackProgression::Continue
                },
                timeout,
            );
            match result {
                // A stop and continue interrupts the wait too: only SIGINT/SIGTERM end it.
                Ok(r) if crate::signals::classify(&r) == crate::signals::Wake::Terminate => {
                    return Ok(IntakeEnd::Terminated)
                }
                Ok(_) => {}
                Err(e) => {
                    return Err(ServiceError::Port {
                        service: PLOTS_SERVICE,
                        cause: format!("wait: {e:?}"),
                    })
                }
            }
            if woke {
                // Latency: the plots first, then the events consumed (they coalesce; two
                // system calls, ~1–2 µs on a VM, that need not delay the plot). The drain at
                // the top of the loop reads whatever came in between, so nothing waits for
                // a later event.
                more |= self.drain(sink)?;
                sink.flush();
                listener.try_wait(|_| {}).map_err(|e| ServiceError::Port {
                    service: PLOTS_SERVICE,
                    cause: format!("{e:?}"),
                })?;
            }
        }
    }

    /// Reads every batch waiting in the subscribers and delivers what is ready.
    ///
    /// Live mode delivers at once, but when several radars have batches waiting (the
    /// consumer fell behind, or sector slices arrived together) it delivers them oldest
    /// first, by their newest plot: a k-way merge with one batch of look-ahead per radar.
    /// Draining one radar's whole queue before the next made most plots arrive seconds out
    /// of sequence under load (62 % of 192,209 in a saturating run at 1,000 aircraft), each
    /// gated against 155 candidate tracks. With one batch waiting, nothing changes.
    ///
    /// Returns `true` when live delivery stopped at [`MAX_LIVE_BATCHES_PER_DRAIN`] with
    /// batches possibly still waiting: under sustained overload the queues never empty, and
    /// the caller must still flush (publish, serve late joiners) and see signals.
    fn drain(&mut self, sink: &mut impl PlotSink) -> Result<bool, ServiceError> {
        if self.merge.is_some() {
            for k in 0..self.subscribers.len() {
                self.drain_one(k)?;
            }
            self.release(sink);
            return Ok(false);
        }
        for _ in 0..MAX_LIVE_BATCHES_PER_DRAIN {
            for k in 0..self.subscribers.len() {
                while self.heads[k].is_empty() {
                    if self.take_one(k)?.is_none() {
                        break;
                    }
                    std::mem::swap(&mut self.heads[k], &mut self.accepted_buf);
                }
            }
            let oldest = (0..self.heads.len())
                .filter(|&k| !self.heads[k].is_empty())
                .min_by_key(|&k| self.heads[k].iter().map(|p| p.measured_utc_ns).max());
            let Some(k) = oldest else { return Ok(false) };
            sink.plots(&self.heads[k]);
            self.heads[k].clear();
        }
        Ok(true)
    }

    /// Deterministic mode: every batch waiting for radar `k` into the watermark merge.
    fn drain_one(&mut self, k: usize) -> Result<(), ServiceError> {
        loop {
            // Bounded memory: when many plots wait for a slow radar, a radar that is ahead
            // stays in its shared-memory queue, whose back-pressure then slows its publisher.
            if let Some(merge) = &self.merge {
                if merge.pending() >= MAX_PENDING_PLOTS && merge.is_ahead(k) {
                    break;
                }
            }
            let Some(taken) = self.take_one(k)? else {
                break;
            };
            if let (Some(merge), Some(radar_index)) = (&mut self.merge, taken.radar_index) {
                merge.push_batch(
                    radar_index,
                    taken.watermark_utc_ns,
                    taken.end_of_stream,
                    &self.accepted_buf,
                    taken.received_mono_ns,
                );
            }
        }
        Ok(())
    }

    /// Receives one batch of radar `k`, counts and checks it, and leaves its accepted plots
    /// in `accepted_buf` (empty for a bad batch or a watermark). `None`: the queue is empty.
    fn take_one(&mut self, k: usize) -> Result<Option<Taken>, ServiceError> {
        self.accepted_buf.clear();
        let sample = match self.subscribers[k].1.receive() {
            Ok(Some(s)) => s,
            Ok(None) => return Ok(None),
            Err(e) => {
                return Err(ServiceError::Port {
                    service: PLOTS_SERVICE,
                    cause: format!("receive: {e:?}"),
                })
            }
        };
        let header = *sample.user_header();
        let plots: &[Plot] = sample.payload();
        self.stats.batches += 1;
        self.stats.plots_received += plots.len() as u64;
        let publisher = sample.header().publisher_id();
        let radar_index = match header.validate(self.check.radars(), plots.len()) {
            // A radar's service carries only that radar's plots.
            Ok(()) if self.check.radars().index_of(header.radar_id) == Some(k) => {
                match self.streams[k].judge(publisher, &header, plots.len() as u64) {
                    Ok(()) => Some(k),
                    Err(why) => {
                        self.stats.implausible_batches[why.index()] += 1;
                        self.stats.implausible_plots[why.index()] += plots.len() as u64;
                        None
                    }
                }
            }
            Ok(()) => {
                self.stats.bad_batches += 1;
                self.check
                    .count_rejected(PlotRejection::UnknownRadar, plots.len() as u64);
                None
            }
            Err(reason) => {
                self.stats.bad_batches += 1;
                self.check.count_rejected(reason, plots.len() as u64);
                None
            }
        };
        let now = monotonic_ns();
        let taken = Taken {
            radar_index,
            watermark_utc_ns: header.watermark_utc_ns,
            end_of_stream: header.is_end_of_stream(),
            received_mono_ns: now,
        };
        let Some(radar_index) = radar_index else {
            return Ok(Some(taken));
        };
        if !self.ready[k].2 {
            // This batch came through, so our subscriber is connected: say so.
            let answer = PlotsReady {
                consumer_id: self.consumer_id,
                radar_id: header.radar_id,
                _reserved: [0; 6],
            };
            self.ready[k].2 = match self.ready[k].1.loan_uninit() {
                Ok(s) => s.write_payload(answer).send().is_ok(),
                Err(_) => false,
            };
        }
        self.streams[radar_index] = StreamState {
            publisher: Some(publisher),
            batch_sequence: header.batch_sequence,
            total: header.plots_published_total,
        };
        let radar = &mut self.stats.radars[radar_index];
        radar.received += plots.len() as u64;
        radar.published_total = header.plots_published_total;
        radar.ended |= header.is_end_of_stream();

        let jump = Implausible::SequenceJump.index();
        for plot in plots {
            let last = self.check.order().last_accepted()[radar_index];
            if last.is_some_and(|(_, seq)| plot.sequence.saturating_sub(seq) > MAX_SEQUENCE_STEP) {
                self.stats.implausible_batches[jump] += 1;
                self.stats.implausible_plots[jump] += 1;
                continue;
            }
            if self.check.check_from(header.radar_id, plot).is_ok() {
                self.accepted_buf.push(*plot);
            }
        }
        self.stats.plots_accepted += self.accepted_buf.len() as u64;
        self.stats.radars[radar_index].accepted += self.accepted_buf.len() as u64;
        Ok(Some(taken))
    }

    /// Deterministic mode: hands over every batch the watermarks allow, whole, in order.
    fn release(&mut self, sink: &mut impl PlotSink) {
        let Some(merge) = &mut self.merge else { return };
        let now = monotonic_ns();
        while let Some(batch) = merge.pop_ready(now) {
            sink.plots(&batch);
        }
    }
}
