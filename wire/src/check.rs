//! The checks a consumer runs on every plot it takes in: [`Plot::validate`], then each
//! radar's order and the time-jump guard ([`PlotOrderCheck`]), with every rejection counted by
//! reason ([`PlotCheck`]). Every process runs them once, at its intake
//! ([`crate::consumer::PlotIntake`]); in-process callers (tests, replays, benchmarks) run
//! [`PlotCheck`] themselves before handing plots to an engine.

use crate::plot::{Plot, PlotRejection};
use crate::radar::{RadarId, RadarSet};

/// Per-radar ordering check every consumer runs after [`Plot::validate`]:
/// each radar's plots come in measurement-time order with increasing
/// sequence numbers. Counts the gaps in sequence numbers (plots lost on the way).
///
/// It also guards the consumers' clocks: a plot measured more than
/// [`MAX_FORWARD_JUMP_NS`] after the newest plot of every radar (plus the time that passed
/// on the consumer's own clock since that plot was accepted: live data may resume after
/// any silence) would move a tracker's
/// clock so far that every track falls due for deletion (a garbage timestamp, or one radar's
/// clock off by an hour). Such a plot is rejected ([`PlotRejection::TimeJump`]) unless the
/// new time is confirmed: by another radar's plot near it, or by [`JUMP_CONFIRMATIONS`]
/// consecutive plots of the radar when no other radar had a plot accepted in the last
/// [`ACTIVE_WINDOW_NS`] of the consumer's own (monotonic) clock. So a radar with a wrong
/// clock stays out while the others are live; after an outage of the whole picture (or with
/// one radar) the stream resumes after a few plots; a recording with a pause costs the first
/// plot(s) of the first radar to jump. Every rejection is counted.
#[derive(Debug, Clone, Default)]
pub struct PlotOrderCheck {
    last: Vec<Option<(i64, u64)>>,
    /// Plots missing according to sequence-number gaps, per radar index.
    pub gaps: Vec<u64>,
    /// Newest accepted measurement time over all radars.
    newest_ns: Option<i64>,
    /// Per radar: the latest rejected far-ahead plot (time, sequence) and how many
    /// consecutive ones agreed with it.
    jump: Vec<Option<(i64, u64, u32)>>,
    /// Per radar: CLOCK_MONOTONIC ns when its last plot was accepted (0: never).
    accepted_mono_ns: Vec<u64>,
    /// CLOCK_MONOTONIC ns of the last plot accepted from any radar.
    newest_accepted_mono_ns: u64,
}

/// How far ahead of every radar's newest plot a plot may be without confirmation: four
/// scans of the slowest surveillance radar.
pub const MAX_FORWARD_JUMP_NS: i64 = 60_000_000_000;
/// Consecutive plots that confirm a jump of a radar when no other radar is live.
pub const JUMP_CONFIRMATIONS: u32 = 3;
/// A radar counts as live while it had a plot accepted this recently (consumer's clock).
pub const ACTIVE_WINDOW_NS: u64 = 10_000_000_000;

impl PlotOrderCheck {
    pub fn new(radars: &RadarSet) -> Self {
        let n = radars.len();
        Self {
            last: vec![None; n],
            gaps: vec![0; n],
            newest_ns: None,
            jump: vec![None; n],
            accepted_mono_ns: vec![0; n],
            newest_accepted_mono_ns: 0,
        }
    }

    /// The time-jump guard (see the type's documentation); `Err` leaves the state as it was
    /// except for the jump candidates.
    fn check_jump(
        &mut self,
        radar_index: usize,
        plot: &Plot,
        now_mono_ns: u64,
    ) -> Result<(), PlotRejection> {
        let t = plot.measured_utc_ns;
        let Some(newest) = self.newest_ns else {
            return Ok(());
        };
        let waited_ns = i64::try_from(now_mono_ns.saturating_sub(self.newest_accepted_mono_ns))
            .unwrap_or(i64::MAX);
        if t <= newest
            .saturating_add(MAX_FORWARD_JUMP_NS)
            .saturating_add(waited_ns)
        {
            self.jump[radar_index] = None;
            return Ok(());
        }
        let count = match self.jump[radar_index] {
            Some((ct, cs, n)) if t >= ct && plot.sequence > cs => n + 1,
            _ => 1,
        };
        self.jump[radar_index] = Some((t, plot.sequence, count));
        let others = (0..self.jump.len()).filter(|&q| q != radar_index);
        let agreed = others.clone().any(|q| {
            self.jump[q].is_some_and(|(ct, _, _)| ct.abs_diff(t) <= MAX_FORWARD_JUMP_NS as u64)
        });
        let others_live = others.clone().any(|q| {
            let a = self.accepted_mono_ns[q];
            a != 0 && now_mono_ns.saturating_sub(a) < ACTIVE_WINDOW_NS
        });
        let confirmed = agreed || (count >= JUMP_CONFIRMATIONS && !others_live);
        if !confirmed {
            return Err(PlotRejection::TimeJump);
        }
        self.jump[radar_index] = None;
        Ok(())
    }
    /// `radar_index` from [`RadarSet::index_of`]. Accepts the plot and
    /// remembers it, or rejects it without changing state.
    pub fn check(&mut self, radar_index: usize, plot: &Plot) -> Result<(), PlotRejection> {
        self.check_at(radar_index, plot, crate::time::monotonic_ns())
    }

    /// [`PlotOrderCheck::check`] at a given consumer clock (CLOCK_MONOTONIC ns), for tests.
    pub fn check_at(
        &mut self,
        radar_index: usize,
        plot: &Plot,
        now_mono_ns: u64,
    ) -> Result<(), PlotRejection> {
        let Some(slot) = self.last.get_mut(radar_index) else {
            return Err(PlotRejection::UnknownRadar);
        };
        if let Some((t, seq)) = *slot {
            if plot.sequence <= seq {
                return Err(PlotRejection::Duplicate);
            }
            if plot.measured_utc_ns < t {
                return Err(PlotRejection::TimeBackwards);
            }
            self.check_jump(radar_index, plot, now_mono_ns)?;
            if plot.sequence != seq + 1 {
                tracing::debug!(
                    radar = plot.radar_id,
                    "sequence gap after {} to {}",
                    seq,
                    plot.sequence
                );
            }
            self.gaps[radar_index] += plot.sequence - seq - 1;
        } else {
            self.check_jump(radar_index, plot, now_mono_ns)?;
            if plot.sequence > 1 {
                self.gaps[radar_index] += plot.sequence - 1;
            }
        }
        self.last[radar_index] = Some((plot.measured_utc_ns, plot.sequence));
        self.accepted_mono_ns[radar_index] = now_mono_ns.max(1);
        self.newest_accepted_mono_ns = self.newest_accepted_mono_ns.max(now_mono_ns);
        self.newest_ns = Some(
            self.newest_ns
                .map_or(plot.measured_utc_ns, |n| n.max(plot.measured_utc_ns)),
        );
        Ok(())
    }
}

impl PlotOrderCheck {
    /// Each radar's newest accepted plot (measurement time, sequence), by radar index: what a
    /// consumer that persists its state keeps, to resume the check with [`PlotOrderCheck::resume`].
    pub fn last_accepted(&self) -> &[Option<(i64, u64)>] {
        &self.last
    }

    /// A check that continues after each radar's last accepted plot `last[i]` (by radar
    /// index, as [`PlotOrderCheck::last_accepted`] gave it) with `gaps` already counted: each
    /// last plot is checked again on a fresh check, radar by radar, so the time-jump guard
    /// starts from them too (they count as accepted now). Fails when the lengths do not match
    /// the radars or the last plots do not pass in that order.
    pub fn resume(
        radars: &RadarSet,
        last: &[Option<(i64, u64)>],
        gaps: &[u64],
    ) -> Result<Self, PlotRejection> {
        if last.len() != radars.len() || gaps.len() != radars.len() {
            return Err(PlotRejection::UnknownRadar);
        }
        let mut check = Self::new(radars);
        for (i, l) in last.iter().enumerate() {
            if let Some((t, seq)) = *l {
                check.check(
                    i,
                    &Plot {
                        measured_utc_ns: t,
                        sequence: seq,
                        ..Plot::default()
                    },
                )?;
            }
        }
        check.gaps = gaps.to_vec();
        Ok(check)
    }
}

/// The one check of a consumer's plot intake (once per process): a plot may be used when
/// [`Plot::validate`] accepts it, it came from the radar whose service carried it
/// ([`PlotCheck::check_from`]; a plot of another radar there is [`PlotRejection::BadFlags`]),
/// and [`PlotOrderCheck`] accepts it (its radar's order, duplicates, the time-jump guard).
/// Every other plot is counted under its [`PlotRejection`] and must not be used; so are the
/// plots of a batch whose header was invalid ([`PlotCheck::count_rejected`]).
///
/// Counts: plots seen = `accepted` + [`PlotCheck::rejected_total`]. The engines
/// (`Tracker`, `Calibrator`) take only plots that passed: the process's intake runs this
/// check, and in-process callers (tests, replays, benchmarks) run it themselves.
#[derive(Debug, Clone)]
pub struct PlotCheck {
    radars: RadarSet,
    order: PlotOrderCheck,
    /// Rejections per [`PlotRejection::index`].
    rejected: [u64; PlotRejection::ALL.len()],
    /// Plots that passed.
    pub accepted: u64,
}

impl PlotCheck {
    /// A check of plots of `radars`, nothing seen yet.
    pub fn new(radars: RadarSet) -> Self {
        Self::with_order(PlotOrderCheck::new(&radars), radars)
    }

    /// A check that continues an order check (e.g. one [`PlotOrderCheck::resume`]d from a
    /// persisted state), counts from zero.
    pub fn with_order(order: PlotOrderCheck, radars: RadarSet) -> Self {
        Self {
            radars,
            order,
            rejected: [0; PlotRejection::ALL.len()],
            accepted: 0,
        }
    }

    pub fn radars(&self) -> &RadarSet {
        &self.radars
    }

    /// The order check's state (its gaps and last accepted plots).
    pub fn order(&self) -> &PlotOrderCheck {
        &self.order
    }

    /// Checks one plot and counts the verdict: `Ok` with its radar's index when it may be
    /// used.
    pub fn check(&mut self, plot: &Plot) -> Result<usize, PlotRejection> {
        self.check_from(plot.radar_id, plot)
    }

    /// [`PlotCheck::check`] of a plot that came in a batch of radar `radar_id`.
    pub fn check_from(&mut self, radar_id: RadarId, plot: &Plot) -> Result<usize, PlotRejection> {
        let verdict = self.verdict(radar_id, plot);
        match verdict {
            Ok(_) => self.accepted += 1,
            Err(reason) => self.rejected[reason.index()] += 1,
        }
        verdict
    }

    fn verdict(&mut self, radar_id: RadarId, plot: &Plot) -> Result<usize, PlotRejection> {
        plot.validate(&self.radars)?;
        if plot.radar_id != radar_id {
            return Err(PlotRejection::BadFlags);
        }
        let index = self
            .radars
            .index_of(plot.radar_id)
            .ok_or(PlotRejection::UnknownRadar)?;
        self.order.check(index, plot)?;
        Ok(index)
    }

    /// The plots of `plots` that pass, in their order (the others counted).
    pub fn accept(&mut self, plots: &[Plot]) -> Vec<Plot> {
        plots
            .iter()
            .filter(|p| self.check(p).is_ok())
            .copied()
            .collect()
    }

    /// Counts `n` plots rejected for `reason` without looking at them (the plots of a batch
    /// whose header was invalid).
    pub fn count_rejected(&mut self, reason: PlotRejection, n: u64) {
        self.rejected[reason.index()] += n;
    }

    pub fn rejected(&self, reason: PlotRejection) -> u64 {
        self.rejected[reason.index()]
    }

    /// Rejections per [`PlotRejection::index`].
    pub fn rejections(&self) -> &[u64; PlotRejection::ALL.len()] {
        &self.rejected
    }

    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// (reason name, count) of every reason with rejections, in [`PlotRejection::ALL`] order.
    pub fn rejected_by_reason(&self) -> Vec<(&'static str, u64)> {
        PlotRejection::ALL
            .iter()
            .map(|r| (r.name(), self.rejected(*r)))
            .filter(|(_, n)| *n > 0)
            .collect()
    }

    /// Plots missing according to the radars' sequence gaps, all radars.
    pub fn sequence_gaps(&self) -> u64 {
        self.order.gaps.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::tests::good;

    fn at(radar: u16, t_s: f64, seq: u64) -> Plot {
        Plot {
            radar_id: radar,
            measured_utc_ns: 1_700_000_000_000_000_000 + (t_s * 1e9) as i64,
            sequence: seq,
            ..good()
        }
    }

    #[test]
    fn a_far_future_timestamp_is_rejected_and_the_stream_goes_on() {
        let radars = RadarSet::new([1, 2]);
        let mut c = PlotOrderCheck::new(&radars);
        assert_eq!(c.check(0, &at(1, 0.0, 1)), Ok(()));
        assert_eq!(c.check(1, &at(2, 1.0, 1)), Ok(()));
        // One garbage time an hour ahead: rejected, and the radar's next good plot passes.
        assert_eq!(c.check(0, &at(1, 3600.0, 2)), Err(PlotRejection::TimeJump));
        assert_eq!(c.check(0, &at(1, 4.0, 3)), Ok(()));
        // A radar silent for longer than the jump limit rejoins at the others' time.
        assert_eq!(c.check(0, &at(1, 50.0, 4)), Ok(()));
        assert_eq!(c.check(0, &at(1, 100.0, 5)), Ok(()));
        assert_eq!(c.check(1, &at(2, 100.5, 2)), Ok(()));
        // A new radar's first plot far ahead is a jump too.
        let mut c2 = PlotOrderCheck::new(&radars);
        assert_eq!(c2.check(0, &at(1, 0.0, 1)), Ok(()));
        assert_eq!(c2.check(1, &at(2, 7200.0, 1)), Err(PlotRejection::TimeJump));
    }

    #[test]
    fn one_radar_with_a_wrong_clock_stays_rejected_while_a_confirmed_jump_is_taken() {
        let radars = RadarSet::new([1, 2]);
        let mut c = PlotOrderCheck::new(&radars);
        assert_eq!(c.check(0, &at(1, 0.0, 1)), Ok(()));
        assert_eq!(c.check(1, &at(2, 0.5, 1)), Ok(()));
        // Radar 2's clock jumps an hour ahead and stays there: every plot rejected, radar 1 goes on.
        for k in 0..20u64 {
            assert_eq!(
                c.check(1, &at(2, 3600.0 + k as f64, 2 + k)),
                Err(PlotRejection::TimeJump)
            );
            assert_eq!(c.check(0, &at(1, 1.0 + k as f64, 2 + k)), Ok(()));
        }
        // The whole picture jumps (both radars): the second radar to jump confirms it.
        let mut c = PlotOrderCheck::new(&radars);
        assert_eq!(c.check(0, &at(1, 0.0, 1)), Ok(()));
        assert_eq!(c.check(1, &at(2, 0.5, 1)), Ok(()));
        assert_eq!(c.check(0, &at(1, 900.0, 2)), Err(PlotRejection::TimeJump));
        assert_eq!(c.check(1, &at(2, 900.5, 2)), Ok(()));
        assert_eq!(c.check(0, &at(1, 901.0, 3)), Ok(()));
        // Live data after an hour's silence of every radar: the consumer's clock moved an hour
        // too, so nothing is rejected; a sparse radar (70 s between plots, live) neither.
        let sec = 1_000_000_000u64;
        let mut c = PlotOrderCheck::new(&radars);
        assert_eq!(c.check_at(0, &at(1, 0.0, 1), sec), Ok(()));
        assert_eq!(c.check_at(1, &at(2, 0.5, 1), sec), Ok(()));
        assert_eq!(c.check_at(0, &at(1, 3600.0, 2), sec + 3600 * sec), Ok(()));
        for k in 0..4u64 {
            let t = 3600.0 + 70.0 * (k + 1) as f64;
            assert_eq!(
                c.check_at(0, &at(1, t, 3 + k), sec + (3600 + 70 * (k + 1)) * sec),
                Ok(())
            );
        }
        // Measurement time two hours ahead after one hour of silence (no radar live): one
        // radar's consistent plots confirm the new time by themselves; the other follows.
        let mut c = PlotOrderCheck::new(&radars);
        assert_eq!(c.check_at(0, &at(1, 0.0, 1), sec), Ok(()));
        assert_eq!(c.check_at(1, &at(2, 0.5, 1), sec), Ok(()));
        let later = sec + 3600 * sec;
        for k in 0..JUMP_CONFIRMATIONS as u64 - 1 {
            assert_eq!(
                c.check_at(0, &at(1, 7200.0 + 4.0 * k as f64, 2 + k), later),
                Err(PlotRejection::TimeJump)
            );
        }
        assert_eq!(c.check_at(0, &at(1, 7212.0, 9), later), Ok(()));
        assert_eq!(c.check_at(1, &at(2, 7213.0, 2), later), Ok(()));
        // A single radar confirms a jump by itself after JUMP_CONFIRMATIONS plots.
        let one = RadarSet::new([1]);
        let mut c = PlotOrderCheck::new(&one);
        assert_eq!(c.check(0, &at(1, 0.0, 1)), Ok(()));
        for k in 0..JUMP_CONFIRMATIONS as u64 - 1 {
            assert_eq!(
                c.check(0, &at(1, 900.0 + k as f64, 2 + k)),
                Err(PlotRejection::TimeJump)
            );
        }
        assert_eq!(c.check(0, &at(1, 905.0, 9)), Ok(()));
        assert_eq!(c.check(0, &at(1, 906.0, 10)), Ok(()));
    }

    #[test]
    fn order_check_rejects_backwards_time_and_duplicates_and_counts_gaps() {
        let radars = RadarSet::new([1]);
        let mut check = PlotOrderCheck::new(&radars);
        let mut p = good();
        assert_eq!(check.check(0, &p), Ok(()));
        assert_eq!(check.check(0, &p), Err(PlotRejection::Duplicate));
        p.sequence = 4;
        p.measured_utc_ns -= 1;
        assert_eq!(check.check(0, &p), Err(PlotRejection::TimeBackwards));
        p.measured_utc_ns += 10;
        assert_eq!(check.check(0, &p), Ok(()));
        assert_eq!(check.gaps[0], 2);
    }

    #[test]
    fn the_plot_check_validates_orders_and_counts_every_verdict() {
        let radars = RadarSet::new([1, 2]);
        let mut check = PlotCheck::new(radars.clone());
        let p = at(2, 0.0, 1);
        assert_eq!(check.check(&p), Ok(1));
        assert_eq!(check.check(&p), Err(PlotRejection::Duplicate));
        assert_eq!(
            check.check(&Plot {
                slant_range_m: f64::NAN,
                ..at(1, 0.0, 1)
            }),
            Err(PlotRejection::NonFinite)
        );
        // A plot of radar 1 in a batch of radar 2.
        assert_eq!(
            check.check_from(2, &at(1, 1.0, 1)),
            Err(PlotRejection::BadFlags)
        );
        check.count_rejected(PlotRejection::BadTime, 3);
        let kept = check.accept(&[at(1, 1.0, 1), at(1, 0.5, 2), at(2, 2.0, 5)]);
        assert_eq!(
            kept.iter().map(|p| p.sequence).collect::<Vec<_>>(),
            vec![1, 5]
        );
        assert_eq!(check.accepted, 3);
        assert_eq!(check.rejected_total(), 7);
        assert_eq!(check.sequence_gaps(), 3);
        assert_eq!(
            check.rejected_by_reason(),
            vec![
                ("non_finite", 1),
                ("bad_time", 3),
                ("bad_flags", 1),
                ("time_backwards", 1),
                ("duplicate", 1)
            ]
        );
    }

    #[test]
    fn a_resumed_order_check_goes_on_where_the_persisted_one_stopped() {
        let radars = RadarSet::new([1, 2]);
        let mut a = PlotOrderCheck::new(&radars);
        assert_eq!(a.check(0, &at(1, 0.0, 1)), Ok(()));
        assert_eq!(a.check(0, &at(1, 1.0, 4)), Ok(()));
        let mut b = PlotOrderCheck::resume(&radars, a.last_accepted(), &a.gaps).unwrap();
        assert_eq!(b.last_accepted(), a.last_accepted());
        assert_eq!(b.gaps, vec![2, 0]);
        assert_eq!(b.check(0, &at(1, 1.0, 4)), Err(PlotRejection::Duplicate));
        assert_eq!(b.check(0, &at(1, 2.0, 6)), Ok(()));
        assert_eq!(b.gaps, vec![3, 0]);
        assert!(PlotOrderCheck::resume(&radars, &[None], &[0]).is_err());
    }
}
