//! One radar's plots and watermarks out of an ASTERIX feed.

use super::{SourceConfig, SourceStats};
use crate::run::Batch;
use boresight_asterix::mapping::{plot_from_cat048, ServiceMessage};
use boresight_asterix::{split_blocks, Block, DecodeError, SacSic, TimeOfDayResolver};
use boresight_wire::Plot;

/// How many examples of each reason [`SourceStats::examples`] keeps.
const EXAMPLES_PER_REASON: usize = 1;

/// How far ahead of the radar's newest time a time may be before it must be confirmed
/// (the consumers' guard, `boresight_wire::check::MAX_FORWARD_JUMP_NS`).
pub const MAX_TIME_JUMP_NS: i64 = boresight_wire::check::MAX_FORWARD_JUMP_NS;
/// Consecutive plots, agreeing with each other, that confirm a jump of the radar's clock
/// (a recording with a pause, a clock that was stepped): held meanwhile, not dropped.
pub const TIME_JUMP_CONFIRMATIONS: usize = 3;
/// Released plots remembered for the duplicate check (a feed sent twice arrives within a
/// few datagrams of the original).
const RECENT_KEYS: usize = 8192;

/// What makes two records of one radar the same plot: time, position and track number.
type PlotKey = (i64, u64, u64, u16);

fn plot_key(p: &Plot) -> PlotKey {
    (
        p.measured_utc_ns,
        p.slant_range_m.to_bits(),
        p.azimuth_rad.to_bits(),
        p.track_number,
    )
}

/// Turns the datagrams of a feed, in arrival order, into the [`Batch`]es of one radar
/// (selected by its SAC/SIC): its CAT048 target reports as plots in measurement-time order,
/// behind watermarks that follow its CAT034 north markers and sector crossings and its plot
/// times.
///
/// Ordering (docs/architecture.md, "Time, order and determinism"): each batch's watermark
/// promises that no later batch holds a plot measured before it. Radars send the plots of a
/// sector a little out of time order, and some after the sector's CAT034 message, so the
/// source holds plots `reorder_window_ns` behind the newest time it has seen (from plots and
/// from north markers / sector crossings), sorts them, and releases those at or before that
/// horizon with the horizon as the watermark. A plot older than a watermark already given
/// cannot be delivered without breaking the promise: it is counted as
/// [`SourceStats::time_backwards`] and dropped (a growing count says the window is too
/// short, or the radar's clock stepped back). With a zero window and an in-order feed, every
/// plot goes out at once with its own time as the watermark, and every north marker or
/// sector crossing as an empty batch with its time, which is how the simulator's `plot`
/// batching looks.
///
/// Times of day become UTC through one [`TimeOfDayResolver`] per radar, started near
/// [`SourceConfig::reference_utc_ns`], else the first datagram's capture time, else the
/// system clock, and following the data across midnight.
///
/// Nothing here panics on input: a block that does not decode is counted by reason (the
/// codec rejects a whole block when one record in it is bad, since what follows cannot be
/// trusted) and the datagram's other blocks are kept; a record that cannot be a plot is
/// counted by reason and its neighbours are kept. Sequence numbers are given in release
/// order, from 1, without gaps.
#[derive(Debug, Clone)]
pub struct AsterixSource {
    cfg: SourceConfig,
    clock: Option<TimeOfDayResolver>,
    /// Plots held behind the horizon, with their arrival number (ties keep arrival order).
    pending: Vec<(u64, Plot)>,
    arrivals: u64,
    /// Newest time seen (plots and service messages), UTC ns.
    latest_ns: Option<i64>,
    /// Watermark of the last batch given out.
    watermark_ns: Option<i64>,
    next_sequence: u64,
    ended: bool,
    stats: SourceStats,
    /// Plots far ahead of the newest time, held until [`TIME_JUMP_CONFIRMATIONS`] agree
    /// (with the clock that placed the last of them).
    jump_held: Vec<Plot>,
    jump_clock: Option<TimeOfDayResolver>,
    /// Keys of the plots held and recently released (duplicate check), in arrival order.
    recent: std::collections::HashSet<PlotKey>,
    recent_order: std::collections::VecDeque<PlotKey>,
}

impl AsterixSource {
    pub fn new(cfg: SourceConfig) -> Self {
        AsterixSource {
            stats: SourceStats {
                radar_id: cfg.radar_id,
                sac: cfg.sac,
                sic: cfg.sic,
                ..SourceStats::default()
            },
            cfg,
            clock: None,
            pending: Vec::new(),
            arrivals: 0,
            latest_ns: None,
            watermark_ns: None,
            next_sequence: 1,
            ended: false,
            jump_held: Vec::new(),
            jump_clock: None,
            recent: Default::default(),
            recent_order: Default::default(),
        }
    }

    pub fn config(&self) -> &SourceConfig {
        &self.cfg
    }

    pub fn stats(&self) -> &SourceStats {
        &self.stats
    }

    /// The live input's drop counts so far ([`super::UdpDrops`]).
    pub fn set_udp_drops(&mut self, drops: super::UdpDrops) {
        self.stats.datagrams_dropped_by_kernel = drops.by_kernel;
        self.stats.datagrams_dropped_in_queue = drops.in_queue;
    }

    /// Counts something the input skipped (a packet that is not UDP, a damaged file), with
    /// the octets of the recording it skipped (resynchronisation), if any.
    pub fn skip(&mut self, reason: &'static str, detail: &str, bytes: u64) {
        self.stats.reject(reason, detail, EXAMPLES_PER_REASON);
        self.stats.bytes_skipped += bytes;
    }

    fn clock(&mut self, capture_utc_ns: Option<i64>) -> &mut TimeOfDayResolver {
        let reference = self.cfg.reference_utc_ns.or(capture_utc_ns);
        self.clock.get_or_insert_with(|| {
            TimeOfDayResolver::near(reference.unwrap_or_else(super::input::now_utc_ns))
        })
    }

    /// Takes in one datagram (a UDP payload, or a block of a raw file) and its capture time;
    /// gives the batch it completes, if any (at most one).
    pub fn push_datagram(&mut self, payload: &[u8], capture_utc_ns: Option<i64>) -> Option<Batch> {
        if self.ended {
            self.stats.reject(
                "after_end",
                "datagram after the end of the stream",
                EXAMPLES_PER_REASON,
            );
            return None;
        }
        self.stats.datagrams += 1;
        self.stats.bytes += payload.len() as u64;
        let mut service = false;
        for raw in split_blocks(payload) {
            let block = match raw.and_then(|b| b.decode()) {
                Ok(b) => b,
                Err(DecodeError::UnknownCategory { category, .. }) => {
                    *self
                        .stats
                        .other_categories
                        .entry(category.to_string())
                        .or_default() += 1;
                    continue;
                }
                Err(e) => {
                    let reason = format!("decode.{}", e.kind());
                    self.stats
                        .reject(reason, &e.to_string(), EXAMPLES_PER_REASON);
                    continue;
                }
            };
            match block {
                Block::Cat048(recs) => {
                    for rec in recs {
                        self.cat048(&rec, capture_utc_ns);
                    }
                }
                Block::Cat034(recs) => {
                    for rec in recs {
                        service |= self.cat034(&rec, capture_utc_ns);
                    }
                }
                Block::Cat062(_) => {
                    *self.stats.other_categories.entry("62".into()).or_default() += 1;
                }
            }
        }
        self.release(service)
    }

    fn selected(&mut self, source: Option<SacSic>, category: u8) -> bool {
        match source {
            Some(s) if (s.sac, s.sic) == (self.cfg.sac, self.cfg.sic) => true,
            Some(s) => {
                let key = format!("CAT{category:03} {}/{}", s.sac, s.sic);
                *self.stats.other_sources.entry(key).or_default() += 1;
                false
            }
            // Without I0xx/010 the record cannot be told to be this radar's.
            None => {
                let reason = if category == 48 {
                    "cat048.missing_i048_010"
                } else {
                    "cat034.missing_i034_010"
                };
                self.stats.reject(
                    reason,
                    "record without a data source identifier",
                    EXAMPLES_PER_REASON,
                );
                false
            }
        }
    }

    fn cat048(&mut self, rec: &boresight_asterix::Cat048Record, capture_utc_ns: Option<i64>) {
        if !self.selected(rec.data_source, 48) {
            return;
        }
        self.stats.cat048_records += 1;
        let radar_id = self.cfg.radar_id;
        // The time is placed on a trial clock: an implausible time must not move the
        // radar's clock (which would drop the rest of its stream as `time_backwards`).
        let mut trial = *self.clock(capture_utc_ns);
        // The sequence number is given when the plot is released, in time order.
        let plot = match plot_from_cat048(rec, radar_id, &mut trial, 0) {
            Ok(p) => p,
            Err(e) => {
                let reason = format!("cat048.{}", e.kind());
                self.stats
                    .reject(reason, &e.to_string(), EXAMPLES_PER_REASON);
                return;
            }
        };
        if self.recent.contains(&plot_key(&plot))
            || self
                .jump_held
                .iter()
                .any(|h| plot_key(h) == plot_key(&plot))
        {
            self.stats.duplicates += 1;
            return;
        }
        let far_ahead = self
            .latest_ns
            .is_some_and(|l| plot.measured_utc_ns > l.saturating_add(MAX_TIME_JUMP_NS));
        // The first time of a stream has no newest time to be checked against: if it is far
        // from the feed's clock (the recording's date, else the capture time, else now), it
        // must be confirmed like a jump. Else one bad first time of day would become the
        // radar's horizon and every good plot after it fall behind the watermark
        // (`time_backwards`): the radar locked out. A first time near the clock is taken at
        // once (the batches of a live feed stay one for one).
        let unanchored = self.latest_ns.is_none()
            && plot
                .measured_utc_ns
                .abs_diff(self.anchor_utc_ns(capture_utc_ns))
                > MAX_TIME_JUMP_NS as u64;
        if far_ahead || unanchored {
            self.hold_jump(plot, trial);
            return;
        }
        // A plausible time: plots held as a jump were the implausible ones.
        self.reject_held_jump();
        if self.watermark_ns.is_some_and(|w| plot.measured_utc_ns < w) {
            self.stats.time_backwards += 1;
            return;
        }
        self.clock = Some(trial);
        self.accept(plot);
    }

    fn accept(&mut self, plot: Plot) {
        self.latest_ns = Some(
            self.latest_ns
                .map_or(plot.measured_utc_ns, |l| l.max(plot.measured_utc_ns)),
        );
        self.remember(plot_key(&plot));
        self.arrivals += 1;
        self.pending.push((self.arrivals, plot));
    }

    fn remember(&mut self, key: PlotKey) {
        if self.recent.insert(key) {
            self.recent_order.push_back(key);
            if self.recent_order.len() > RECENT_KEYS {
                if let Some(old) = self.recent_order.pop_front() {
                    self.recent.remove(&old);
                }
            }
        }
    }

    /// A plot more than [`MAX_TIME_JUMP_NS`] ahead of the radar's newest time (or a stream's
    /// first plot far from the feed's clock): one such time is a garbage time of day and
    /// rejects that plot alone; [`TIME_JUMP_CONFIRMATIONS`] consecutive ones that agree are
    /// the radar's new time (all of them kept).
    fn hold_jump(&mut self, plot: Plot, clock: TimeOfDayResolver) {
        // Either side: plots of one sector come a little out of time order.
        let agrees = self.jump_held.last().is_none_or(|h| {
            plot.measured_utc_ns.abs_diff(h.measured_utc_ns) <= MAX_TIME_JUMP_NS as u64
        });
        if !agrees {
            self.reject_held_jump();
        }
        self.jump_held.push(plot);
        self.jump_clock = Some(clock);
        if self.jump_held.len() >= TIME_JUMP_CONFIRMATIONS {
            self.clock = self.jump_clock.take();
            for p in std::mem::take(&mut self.jump_held) {
                self.accept(p);
            }
        }
    }

    fn reject_held_jump(&mut self) {
        self.jump_clock = None;
        for p in std::mem::take(&mut self.jump_held) {
            self.stats.reject(
                "cat048.time_jump",
                &match self.latest_ns {
                    Some(latest) => format!(
                        "time {} ns is more than {} s ahead of the radar's newest time {latest} ns, and no later plot confirms it",
                        p.measured_utc_ns,
                        MAX_TIME_JUMP_NS / 1_000_000_000,
                    ),
                    None => format!(
                        "the stream's first time {} ns is more than {} s from the feed's clock, and no later plot confirms it",
                        p.measured_utc_ns,
                        MAX_TIME_JUMP_NS / 1_000_000_000,
                    ),
                },
                EXAMPLES_PER_REASON,
            );
        }
    }

    /// A north marker or sector crossing moves the newest time on; returns whether the
    /// record was one (each gives a batch, with no plot if none is due: the radar's
    /// sector boundaries stay visible one for one).
    fn cat034(
        &mut self,
        rec: &boresight_asterix::Cat034Record,
        capture_utc_ns: Option<i64>,
    ) -> bool {
        if !self.selected(rec.data_source, 34) {
            return false;
        }
        self.stats.cat034_records += 1;
        let Some(msg) = ServiceMessage::of(rec) else {
            // Other service messages (jamming strobes, ...) say nothing about time.
            self.stats.service_other += 1;
            return false;
        };
        let Some(tod) = rec.time_of_day else {
            self.stats.reject(
                "cat034.missing_i034_030",
                "north marker / sector crossing without a time",
                EXAMPLES_PER_REASON,
            );
            return false;
        };
        let mut trial = *self.clock(capture_utc_ns);
        let t = match trial.resolve(tod) {
            Ok(t)
                if self
                    .latest_ns
                    .is_some_and(|l| t > l.saturating_add(MAX_TIME_JUMP_NS)) =>
            {
                // A service message's time far ahead: not believed (it would move the
                // radar's horizon); plots confirm a real jump.
                self.stats.reject(
                    "cat034.time_jump",
                    &format!("time {t} ns far ahead of the radar's newest time"),
                    EXAMPLES_PER_REASON,
                );
                return false;
            }
            Ok(t)
                if self.latest_ns.is_none()
                    && self.jump_held.is_empty()
                    && t.abs_diff(self.anchor_utc_ns(capture_utc_ns)) > MAX_TIME_JUMP_NS as u64 =>
            {
                // A stream's first time from a service message, far from the feed's clock and
                // with no plot to confirm it: not the radar's newest time nor its clock (a bad
                // one, later than the truth, would put every good plot behind the watermark:
                // the radar locked out, as a first plot's would). The plots anchor the
                // stream; this boundary gives no batch.
                self.stats.service_unanchored += 1;
                return false;
            }
            Ok(t) => {
                // The stream's first plots, held for being far from the feed's clock: a
                // service time near them confirms them, one far from them condemns them.
                if self.latest_ns.is_none() && !self.jump_held.is_empty() {
                    if self
                        .jump_held
                        .iter()
                        .all(|h| h.measured_utc_ns.abs_diff(t) <= MAX_TIME_JUMP_NS as u64)
                    {
                        self.jump_clock = None;
                        for p in std::mem::take(&mut self.jump_held) {
                            self.accept(p);
                        }
                    } else {
                        self.reject_held_jump();
                    }
                }
                self.clock = Some(trial);
                t
            }
            Err(e) => {
                self.stats.reject(
                    "cat034.invalid_time_of_day",
                    &e.to_string(),
                    EXAMPLES_PER_REASON,
                );
                return false;
            }
        };
        match msg {
            ServiceMessage::NorthMarker => self.stats.north_markers += 1,
            ServiceMessage::SectorCrossing { .. } => self.stats.sector_crossings += 1,
        }
        self.latest_ns = Some(self.latest_ns.map_or(t, |l| l.max(t)));
        true
    }

    /// The feed's clock a stream's first time is checked against: the recording's date,
    /// else the capture time, else now.
    fn anchor_utc_ns(&self, capture_utc_ns: Option<i64>) -> i64 {
        self.cfg
            .reference_utc_ns
            .or(capture_utc_ns)
            .unwrap_or_else(super::input::now_utc_ns)
    }

    /// Gives out the plots at or before the horizon, with the horizon as the watermark:
    /// when there are such plots, or after a north marker or sector crossing.
    fn release(&mut self, service: bool) -> Option<Batch> {
        let latest = self.latest_ns?;
        let horizon = latest.saturating_sub(self.cfg.reorder_window_ns);
        let watermark = self.watermark_ns.map_or(horizon, |w| w.max(horizon));
        let due = self
            .pending
            .iter()
            .any(|(_, p)| p.measured_utc_ns <= horizon);
        if !due && !service {
            return None;
        }
        self.pending.sort_by_key(|(n, p)| (p.measured_utc_ns, *n));
        let split = self
            .pending
            .partition_point(|(_, p)| p.measured_utc_ns <= horizon);
        let plots = self.take(split);
        Some(self.batch(watermark, plots))
    }

    fn take(&mut self, n: usize) -> Vec<Plot> {
        self.pending
            .drain(..n)
            .map(|(_, p)| {
                let seq = self.next_sequence;
                self.next_sequence += 1;
                Plot { sequence: seq, ..p }
            })
            .collect()
    }

    fn batch(&mut self, watermark_utc_ns: i64, plots: Vec<Plot>) -> Batch {
        self.watermark_ns = Some(watermark_utc_ns);
        self.stats.batches += 1;
        self.stats.plots += plots.len() as u64;
        Batch {
            watermark_utc_ns,
            plots,
        }
    }

    /// The end of the stream: every plot still held, in time order, with the newest time
    /// seen as the watermark (`None` when there is nothing left to say). Datagrams pushed
    /// afterwards are counted and ignored.
    pub fn finish(&mut self) -> Option<Batch> {
        if self.ended {
            return None;
        }
        self.ended = true;
        self.stats.end_of_stream = true;
        // Too few to confirm a jump: implausible times; but a stream that never had a
        // confirmed time holds nothing they contradict: given out.
        if self.latest_ns.is_none() {
            self.jump_clock = None;
            for p in std::mem::take(&mut self.jump_held) {
                self.accept(p);
            }
        }
        self.reject_held_jump();
        let latest = self.latest_ns?;
        let watermark = self.watermark_ns.map_or(latest, |w| w.max(latest));
        if self.pending.is_empty() && self.watermark_ns == Some(watermark) {
            return None;
        }
        self.pending.sort_by_key(|(n, p)| (p.measured_utc_ns, *n));
        let n = self.pending.len();
        let plots = self.take(n);
        Some(self.batch(watermark, plots))
    }
}
