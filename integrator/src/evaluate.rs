//! The evaluator's metrics (method rule M9 turned into numbers; docs/accuracy.md, "Measuring
//! fusion (M9)"): pure
//! functions of a run's [`Target`] stream and the caller's truth. The tracker never uses this
//! module, and nothing here looks at anything but the published targets.
//!
//! # Definitions
//!
//! Let W = [`EvaluationConfig::scan_window_ns`] ("the last scan"; use the longest scan period
//! of the radars, or a little more to absorb the antennas' timing jitter).
//!
//! - **Plots of an update.** Every non-`Deleted` target update carries exactly one new plot,
//!   identified by (`newest_plot_radar_id`, `newest_plot_sequence`), of aircraft
//!   `newest_plot_truth_id` (0 = no aircraft, e.g. clutter: ignored), at `time_utc_ns`.
//!   The plots of track k over the last scan at an update at time u are the plots track k
//!   received up to and including that update with time in (u − W, u]; A(update) is the set of
//!   their aircraft.
//! - **Confirmed life of a track**: from the time of its first update with status `Confirmed`
//!   to the time of its `Deleted` update (or forever).
//! - **Confirmed updates**: updates with status `Confirmed` (tentative tracks are not shown to
//!   anyone, deletions carry no plot).
//! - **False merge rate** = (confirmed updates with |A| ≥ 2) / (confirmed updates).
//! - **Track k shows aircraft a at time t** when k is in its confirmed life at t and has a plot
//!   of a with time in (t − W, t]: each plot of a at u makes k show a on [u, u + W) ∩ its
//!   confirmed life.
//! - **Aircraft-time**: Σ over the listed aircraft of their existence intervals
//!   [start, end) (the caller clips them to radar coverage if it wants).
//! - **Completeness** = (aircraft-time shown by ≥ 1 track) / (aircraft-time).
//! - **Split rate** = (aircraft-time shown by ≥ 2 distinct tracks) / (aircraft-time).
//! - **Position RMSE** = √(mean over confirmed updates of |(x, y) − truth(a, u)|²), a the
//!   aircraft with most plots in A (ties: the update's own plot's aircraft, else the lowest
//!   id); updates with empty A or without truth at u are skipped.
//!
//! - **Run end** E: the time of the newest non-`Deleted` update (nothing after the last plot
//!   is observed; a track's deletion after E is cut at E).
//! - **Confirmed track-time**: Σ over tracks of their confirmed life ∩ (−∞, E + W), cut at
//!   the track's last update + W (a track coasting without plots for longer than W, deleted
//!   or not, counts only up to then).
//! - **False track-time**: the part of the confirmed track-time during which the track shows
//!   no aircraft (false plots feeding it, or plots of no aircraft after its own was lost);
//!   **false track-time fraction** = false / confirmed track-time.
//! - **False tracks**: confirmed tracks that show no aircraft at any time of their confirmed
//!   life; **per hour** of the run's span (first to last update).
//! - **Confirmed tracks per aircraft** = (tracks ever confirmed, false ones included) /
//!   (listed aircraft).
//! - **Track breaks** = Σ over aircraft of (distinct tracks that ever show it − 1)⁺: each
//!   track beyond an aircraft's first, whether it took over after a loss or ran beside the
//!   first (a split).
//!
//! Rates with an empty denominator are 0 (the counts say so). All times are exact (interval
//! arithmetic in ns), no sampling.

use boresight_geo::PlaneXy;
use boresight_wire::{RadarId, Target, TargetStatus};
use std::collections::{BTreeMap, BTreeSet};

/// One aircraft of the truth and when it exists (UTC ns, end exclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TruthInterval {
    pub truth_id: u64,
    pub start_utc_ns: i64,
    pub end_utc_ns: i64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvaluationConfig {
    /// W, "the last scan", ns.
    pub scan_window_ns: i64,
}

/// The metrics, with the counts behind them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FusionMetrics {
    pub false_merge_rate: f64,
    pub split_rate: f64,
    pub rmse_m: f64,
    pub completeness: f64,
    pub confirmed_updates: u64,
    pub merged_updates: u64,
    pub rmse_samples: u64,
    pub aircraft_time_s: f64,
    pub covered_time_s: f64,
    pub split_time_s: f64,
    /// Tracks that were ever confirmed.
    pub confirmed_tracks: u64,
    /// Targets that failed `Target::validate` and were left out.
    pub targets_ignored: u64,
    /// Σ of the tracks' confirmed lives (see the module documentation), seconds.
    pub confirmed_track_time_s: f64,
    /// Of which no aircraft shown, seconds, and as a fraction of `confirmed_track_time_s`.
    pub false_track_time_s: f64,
    pub false_track_time_fraction: f64,
    /// Confirmed tracks that never show an aircraft, and that count per hour of the run.
    pub false_tracks: u64,
    pub false_tracks_per_hour: f64,
    /// `confirmed_tracks` / listed aircraft.
    pub confirmed_tracks_per_aircraft: f64,
    /// Σ over aircraft of (distinct tracks showing it − 1)⁺.
    pub track_breaks: u64,
    /// First to last update, seconds (the "per hour" denominator).
    pub run_span_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EvaluateError {
    #[error("scan window must be positive, got {0} ns")]
    BadWindow(i64),
    #[error("truth interval of aircraft {0} ends before it starts")]
    BadInterval(u64),
    #[error("aircraft {0} is listed twice")]
    DuplicateAircraft(u64),
}

/// The scan window and each aircraft's life, or why the inputs are unusable.
#[allow(clippy::type_complexity)]
fn checked_inputs(
    aircraft: &[TruthInterval],
    config: &EvaluationConfig,
) -> Result<(i64, BTreeMap<u64, (i64, i64)>), EvaluateError> {
    let w = config.scan_window_ns;
    if w <= 0 {
        return Err(EvaluateError::BadWindow(w));
    }
    let mut lives: BTreeMap<u64, (i64, i64)> = BTreeMap::new();
    for a in aircraft {
        if a.end_utc_ns < a.start_utc_ns {
            return Err(EvaluateError::BadInterval(a.truth_id));
        }
        if lives
            .insert(a.truth_id, (a.start_utc_ns, a.end_utc_ns))
            .is_some()
        {
            return Err(EvaluateError::DuplicateAircraft(a.truth_id));
        }
    }
    Ok((w, lives))
}

/// Computes the metrics of one run (see the module documentation for the exact definitions).
/// `targets` in the order they were published; `truth(truth_id, t_utc_ns)` gives an aircraft's
/// true position in the system plane.
pub fn evaluate<F>(
    targets: &[Target],
    truth: F,
    aircraft: &[TruthInterval],
    config: &EvaluationConfig,
) -> Result<FusionMetrics, EvaluateError>
where
    F: Fn(u64, i64) -> Option<PlaneXy>,
{
    let (w, lives) = checked_inputs(aircraft, config)?;

    let mut metrics = FusionMetrics::default();
    let mut by_track: BTreeMap<u64, Vec<&Target>> = BTreeMap::new();
    for t in targets {
        if t.validate().is_err() {
            metrics.targets_ignored += 1;
            continue;
        }
        by_track.entry(t.track_id).or_default().push(t);
    }
    let (run_start, run_end) = run_span(&by_track);
    let mut confirmed_ns: i128 = 0;
    let mut false_ns: i128 = 0;

    let mut sq_sum = 0.0;
    // aircraft → per track → intervals [from, to) where the track shows it.
    let mut shown: BTreeMap<u64, BTreeMap<u64, Vec<(i64, i64)>>> = BTreeMap::new();
    for (&track_id, updates) in &by_track {
        let confirmed_from = updates
            .iter()
            .find(|t| t.status() == Some(TargetStatus::Confirmed))
            .map(|t| t.time_utc_ns);
        let end = updates
            .iter()
            .find(|t| t.status() == Some(TargetStatus::Deleted))
            .map_or(i64::MAX, |t| t.time_utc_ns);
        if confirmed_from.is_some() {
            metrics.confirmed_tracks += 1;
        }
        let mut seen: BTreeSet<(RadarId, u64)> = BTreeSet::new();
        let mut plots: Vec<(i64, u64)> = Vec::new();
        for t in updates {
            let status = t.status();
            if status == Some(TargetStatus::Deleted) {
                continue;
            }
            if seen.insert((t.newest_plot_radar_id, t.newest_plot_sequence)) {
                plots.push((t.time_utc_ns, t.newest_plot_truth_id));
            }
            if status != Some(TargetStatus::Confirmed) {
                continue;
            }
            metrics.confirmed_updates += 1;
            let u = t.time_utc_ns;
            let mut counts: BTreeMap<u64, u32> = BTreeMap::new();
            for &(pt, a) in &plots {
                if a != 0 && pt > u.saturating_sub(w) && pt <= u {
                    *counts.entry(a).or_default() += 1;
                }
            }
            if counts.len() >= 2 {
                metrics.merged_updates += 1;
            }
            let top = counts.values().copied().max().unwrap_or(0);
            let dominant = if counts.get(&t.newest_plot_truth_id) == Some(&top) && top > 0 {
                Some(t.newest_plot_truth_id)
            } else {
                counts.iter().find(|(_, &c)| c == top).map(|(&a, _)| a)
            };
            if let Some(p) = dominant.and_then(|a| truth(a, u)) {
                sq_sum += (t.x_m - p.x_m).powi(2) + (t.y_m - p.y_m).powi(2);
                metrics.rmse_samples += 1;
            }
        }
        let Some(from) = confirmed_from else { continue };
        let mut track_shows: Vec<(i64, i64)> = Vec::new();
        for &(u, a) in &plots {
            if a == 0 {
                continue;
            }
            let (lo, hi) = (u.max(from), u.saturating_add(w).min(end));
            if lo < hi {
                shown
                    .entry(a)
                    .or_default()
                    .entry(track_id)
                    .or_default()
                    .push((lo, hi));
                track_shows.push((lo, hi));
            }
        }
        // The confirmed life, cut at the run's end (+ W) and, never deleted, at the last update + W.
        let last_update = updates
            .iter()
            .filter(|t| t.status() != Some(TargetStatus::Deleted))
            .map(|t| t.time_utc_ns)
            .max()
            .unwrap_or(from);
        let life_end = end
            .min(last_update.saturating_add(w))
            .min(run_end.saturating_add(w));
        if from < life_end {
            let life = i128::from(life_end) - i128::from(from);
            let shown_ns: i128 = union(&track_shows)
                .into_iter()
                .map(|(lo, hi)| (lo.max(from), hi.min(life_end)))
                .filter(|(lo, hi)| lo < hi)
                .map(|(lo, hi)| i128::from(hi) - i128::from(lo))
                .sum();
            confirmed_ns += life;
            false_ns += life - shown_ns;
        }
        if track_shows.is_empty() {
            metrics.false_tracks += 1;
        }
    }

    let mut aircraft_ns: i128 = 0;
    let mut covered_ns: i128 = 0;
    let mut split_ns: i128 = 0;
    for (&a, &(start, end)) in &lives {
        aircraft_ns += i128::from(end) - i128::from(start);
        let Some(per_track) = shown.get(&a) else {
            continue;
        };
        metrics.track_breaks += (per_track.len() as u64).saturating_sub(1);
        // +1/−1 events of each track's merged intervals, clipped to the aircraft's life.
        let mut events: Vec<(i64, i32)> = Vec::new();
        for intervals in per_track.values() {
            for (lo, hi) in union(intervals) {
                let (lo, hi) = (lo.max(start), hi.min(end));
                if lo < hi {
                    events.push((lo, 1));
                    events.push((hi, -1));
                }
            }
        }
        events.sort_unstable();
        let mut depth = 0i32;
        let mut last = i64::MIN;
        for (t, d) in events {
            if depth >= 1 {
                covered_ns += i128::from(t) - i128::from(last);
            }
            if depth >= 2 {
                split_ns += i128::from(t) - i128::from(last);
            }
            depth += d;
            last = t;
        }
    }
    let rate = |num: u64, den: u64| {
        if den == 0 {
            0.0
        } else {
            num as f64 / den as f64
        }
    };
    let rate_ns = |num: i128, den: i128| {
        if den == 0 {
            0.0
        } else {
            num as f64 / den as f64
        }
    };
    metrics.false_merge_rate = rate(metrics.merged_updates, metrics.confirmed_updates);
    metrics.completeness = rate_ns(covered_ns, aircraft_ns);
    metrics.split_rate = rate_ns(split_ns, aircraft_ns);
    metrics.rmse_m = if metrics.rmse_samples == 0 {
        0.0
    } else {
        (sq_sum / metrics.rmse_samples as f64).sqrt()
    };
    metrics.aircraft_time_s = aircraft_ns as f64 * 1e-9;
    metrics.covered_time_s = covered_ns as f64 * 1e-9;
    metrics.split_time_s = split_ns as f64 * 1e-9;
    metrics.confirmed_track_time_s = confirmed_ns as f64 * 1e-9;
    metrics.false_track_time_s = false_ns as f64 * 1e-9;
    metrics.false_track_time_fraction = rate_ns(false_ns, confirmed_ns);
    metrics.run_span_s = (i128::from(run_end) - i128::from(run_start)).max(0) as f64 * 1e-9;
    metrics.false_tracks_per_hour = if metrics.run_span_s > 0.0 {
        metrics.false_tracks as f64 * 3600.0 / metrics.run_span_s
    } else {
        0.0
    };
    metrics.confirmed_tracks_per_aircraft = rate(metrics.confirmed_tracks, lives.len() as u64);
    Ok(metrics)
}

/// (first, last) time of the non-`Deleted` updates (0, 0 without any).
fn run_span(by_track: &BTreeMap<u64, Vec<&Target>>) -> (i64, i64) {
    let times = by_track
        .values()
        .flatten()
        .filter(|t| t.status() != Some(TargetStatus::Deleted))
        .map(|t| t.time_utc_ns);
    let (mut lo, mut hi) = (i64::MAX, i64::MIN);
    for t in times {
        lo = lo.min(t);
        hi = hi.max(t);
    }
    if lo > hi {
        (0, 0)
    } else {
        (lo, hi)
    }
}

/// A confirmed update whose track held plots of two or more aircraft over the last scan (one
/// update counted in [`FusionMetrics::merged_updates`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MergeEvent {
    pub time_utc_ns: i64,
    pub track_id: u64,
    /// The track's position at the update, system plane.
    pub x_m: f64,
    pub y_m: f64,
    /// The aircraft the track held (ascending ids).
    pub aircraft: Vec<u64>,
}

/// A time during which one aircraft was shown by two or more tracks at once (adds up to
/// [`FusionMetrics::split_time_s`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SplitInterval {
    pub truth_id: u64,
    pub start_utc_ns: i64,
    /// Exclusive.
    pub end_utc_ns: i64,
    /// The tracks that showed the aircraft during the interval (ascending ids).
    pub tracks: Vec<u64>,
    /// The aircraft's true position at the start and at the end of the interval, when known.
    pub start: Option<PlaneXy>,
    pub end: Option<PlaneXy>,
}

/// The events behind the false-merge and split rates of [`evaluate`], with times and positions
/// (for drawing them): same definitions, same inputs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FusionEvents {
    /// In track order, then time.
    pub merges: Vec<MergeEvent>,
    /// In aircraft order, then time; adjacent intervals of one aircraft are joined.
    pub splits: Vec<SplitInterval>,
}

/// The false-merge events and split intervals of a run (the module documentation has the
/// definitions; [`evaluate`] counts the same events).
pub fn fusion_events<F>(
    targets: &[Target],
    truth: F,
    aircraft: &[TruthInterval],
    config: &EvaluationConfig,
) -> Result<FusionEvents, EvaluateError>
where
    F: Fn(u64, i64) -> Option<PlaneXy>,
{
    let (w, lives) = checked_inputs(aircraft, config)?;
    let mut by_track: BTreeMap<u64, Vec<&Target>> = BTreeMap::new();
    for t in targets.iter().filter(|t| t.validate().is_ok()) {
        by_track.entry(t.track_id).or_default().push(t);
    }
    let mut events = FusionEvents::default();
    let mut shown: BTreeMap<u64, BTreeMap<u64, Vec<(i64, i64)>>> = BTreeMap::new();
    for (&track_id, updates) in &by_track {
        let confirmed_from = updates
            .iter()
            .find(|t| t.status() == Some(TargetStatus::Confirmed))
            .map(|t| t.time_utc_ns);
        let end = updates
            .iter()
            .find(|t| t.status() == Some(TargetStatus::Deleted))
            .map_or(i64::MAX, |t| t.time_utc_ns);
        let mut seen: BTreeSet<(RadarId, u64)> = BTreeSet::new();
        let mut plots: Vec<(i64, u64)> = Vec::new();
        for t in updates {
            let status = t.status();
            if status == Some(TargetStatus::Deleted) {
                continue;
            }
            if seen.insert((t.newest_plot_radar_id, t.newest_plot_sequence)) {
                plots.push((t.time_utc_ns, t.newest_plot_truth_id));
            }
            if status != Some(TargetStatus::Confirmed) {
                continue;
            }
            let u = t.time_utc_ns;
            let held: BTreeSet<u64> = plots
                .iter()
                .filter(|&&(pt, a)| a != 0 && pt > u.saturating_sub(w) && pt <= u)
                .map(|&(_, a)| a)
                .collect();
            if held.len() >= 2 {
                events.merges.push(MergeEvent {
                    time_utc_ns: u,
                    track_id,
                    x_m: t.x_m,
                    y_m: t.y_m,
                    aircraft: held.into_iter().collect(),
                });
            }
        }
        let Some(from) = confirmed_from else { continue };
        for &(u, a) in &plots {
            if a == 0 {
                continue;
            }
            let (lo, hi) = (u.max(from), u.saturating_add(w).min(end));
            if lo < hi {
                shown
                    .entry(a)
                    .or_default()
                    .entry(track_id)
                    .or_default()
                    .push((lo, hi));
            }
        }
    }
    for (&a, &(start, end)) in &lives {
        let Some(per_track) = shown.get(&a) else {
            continue;
        };
        // (time, +1/−1, track) of each track's merged intervals, clipped to the aircraft's life.
        let mut edges: Vec<(i64, i32, u64)> = Vec::new();
        for (&track, intervals) in per_track {
            for (lo, hi) in union(intervals) {
                let (lo, hi) = (lo.max(start), hi.min(end));
                if lo < hi {
                    edges.push((lo, 1, track));
                    edges.push((hi, -1, track));
                }
            }
        }
        // At equal times the ends come first, as in `evaluate` (−1 sorts before +1).
        edges.sort_unstable();
        let mut active: BTreeSet<u64> = BTreeSet::new();
        let mut open: Option<(i64, BTreeSet<u64>)> = None;
        let mut i = 0;
        while i < edges.len() {
            let t = edges[i].0;
            while i < edges.len() && edges[i].0 == t {
                let (_, d, track) = edges[i];
                if d > 0 {
                    active.insert(track);
                } else {
                    active.remove(&track);
                }
                i += 1;
            }
            match (&mut open, active.len() >= 2) {
                (Some((_, tracks)), true) => tracks.extend(active.iter().copied()),
                (None, true) => open = Some((t, active.clone())),
                (Some(_), false) => {
                    if let Some((from, tracks)) = open.take() {
                        events.splits.push(SplitInterval {
                            truth_id: a,
                            start_utc_ns: from,
                            end_utc_ns: t,
                            tracks: tracks.into_iter().collect(),
                            start: truth(a, from),
                            end: truth(a, t),
                        });
                    }
                }
                (None, false) => {}
            }
        }
    }
    Ok(events)
}

/// Union of half-open intervals, sorted.
fn union(intervals: &[(i64, i64)]) -> Vec<(i64, i64)> {
    let mut v = intervals.to_vec();
    v.sort_unstable();
    let mut out: Vec<(i64, i64)> = Vec::with_capacity(v.len());
    for (lo, hi) in v {
        match out.last_mut() {
            Some(last) if lo <= last.1 => last.1 = last.1.max(hi),
            _ => out.push((lo, hi)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn upd(track: u64, t_s: i64, seq: u64, truth: u64, status: TargetStatus, x: f64) -> Target {
        Target {
            track_id: track,
            time_utc_ns: t_s * S,
            newest_plot_truth_id: truth,
            newest_plot_sequence: seq,
            newest_plot_radar_id: 1,
            x_m: x,
            status: status as u8,
            ..Default::default()
        }
    }

    fn truth_at_zero(_: u64, _: i64) -> Option<PlaneXy> {
        Some(PlaneXy { x_m: 0.0, y_m: 0.0 })
    }

    const W: EvaluationConfig = EvaluationConfig {
        scan_window_ns: 5 * S,
    };
    use TargetStatus::{Confirmed as C, Deleted as D, Tentative as T};

    #[test]
    fn one_aircraft_one_track_completeness_and_rmse() {
        // Aircraft 7 exists [0, 100 s). Plots every 4 s from 0 to 96; confirmed from 4 s; x error 3 m then 4 m.
        let mut targets = vec![upd(1, 0, 1, 7, T, 3.0)];
        for (k, t) in (4..=96).step_by(4).enumerate() {
            targets.push(upd(
                1,
                t,
                k as u64 + 2,
                7,
                C,
                if k % 2 == 0 { 3.0 } else { 4.0 },
            ));
        }
        let life = [TruthInterval {
            truth_id: 7,
            start_utc_ns: 0,
            end_utc_ns: 100 * S,
        }];
        let m = evaluate(&targets, truth_at_zero, &life, &W).unwrap();
        // Shown on [4, 100): the plot at 96 covers to 101, clipped to 100.
        assert!((m.completeness - 0.96).abs() < 1e-12, "{}", m.completeness);
        assert_eq!(m.split_rate, 0.0);
        assert_eq!(
            (m.confirmed_updates, m.merged_updates, m.false_merge_rate),
            (24, 0, 0.0)
        );
        assert!((m.rmse_m - (12.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(m.rmse_samples, 24);
        assert!((m.aircraft_time_s - 100.0).abs() < 1e-9);
    }

    #[test]
    fn gaps_longer_than_the_window_are_not_covered() {
        // Plots at 0, 4 (confirmed), then nothing until 20, then 24; aircraft [0, 30).
        let targets = [
            upd(1, 0, 1, 7, T, 0.0),
            upd(1, 4, 2, 7, C, 0.0),
            upd(1, 20, 3, 7, C, 0.0),
            upd(1, 24, 4, 7, C, 0.0),
        ];
        let life = [TruthInterval {
            truth_id: 7,
            start_utc_ns: 0,
            end_utc_ns: 30 * S,
        }];
        let m = evaluate(&targets, truth_at_zero, &life, &W).unwrap();
        // Covered [4, 9) and [20, 29): 14 of 30 s.
        assert!((m.covered_time_s - 14.0).abs() < 1e-9);
        assert!((m.completeness - 14.0 / 30.0).abs() < 1e-12);
    }

    #[test]
    fn a_track_holding_two_aircraft_is_a_false_merge() {
        // Track 1 alternates plots of aircraft 1 and 2 every 2 s; updates from 2 s on are confirmed.
        let mut targets = Vec::new();
        for k in 0..10u64 {
            let status = if k == 0 { T } else { C };
            targets.push(upd(1, 2 * k as i64, k + 1, 1 + k % 2, status, 0.0));
        }
        // Track 2: aircraft 3 alone, all confirmed.
        for k in 0..10u64 {
            targets.push(upd(2, 2 * k as i64, 100 + k, 3, C, 0.0));
        }
        let life = [1, 2, 3].map(|id| TruthInterval {
            truth_id: id,
            start_utc_ns: 0,
            end_utc_ns: 20 * S,
        });
        let m = evaluate(&targets, truth_at_zero, &life, &W).unwrap();
        // Track 1's 9 confirmed updates all see both aircraft within 5 s; track 2's 10 see one.
        assert_eq!((m.confirmed_updates, m.merged_updates), (19, 9));
        assert!((m.false_merge_rate - 9.0 / 19.0).abs() < 1e-12);
        assert_eq!(m.split_rate, 0.0);
    }

    #[test]
    fn two_tracks_on_one_aircraft_are_a_split_and_deletion_ends_a_track() {
        // Aircraft 5 on [0, 40). Track 1 confirmed at 0 with plots every 4 s to 36.
        // Track 2 shows the same aircraft from 10 to 20 (plots at 10, 14, 18, confirmed from 10), deleted at 21.
        let mut targets = Vec::new();
        for (k, t) in (0..40).step_by(4).enumerate() {
            targets.push(upd(1, t, k as u64 + 1, 5, C, 0.0));
        }
        targets.push(upd(2, 10, 50, 5, C, 0.0));
        targets.push(upd(2, 14, 51, 5, C, 0.0));
        targets.push(upd(2, 18, 52, 5, C, 0.0));
        targets.push(upd(2, 21, 52, 5, D, 0.0));
        let life = [TruthInterval {
            truth_id: 5,
            start_utc_ns: 0,
            end_utc_ns: 40 * S,
        }];
        let m = evaluate(&targets, truth_at_zero, &life, &W).unwrap();
        // Track 2 shows it on [10, 21) (cut by the deletion at 21): 11 s of 40.
        assert!((m.split_time_s - 11.0).abs() < 1e-9, "{}", m.split_time_s);
        assert!((m.split_rate - 11.0 / 40.0).abs() < 1e-12);
        assert!((m.completeness - 1.0).abs() < 1e-12);
        assert_eq!(m.confirmed_tracks, 2);
    }

    #[test]
    fn false_track_time_tracks_per_aircraft_and_breaks_have_known_values() {
        // Aircraft 1 on [0, 100). Track 1 shows it from 0 (plots every 4 s to 40), deleted at
        // 42; track 2 takes over from 48 (plots every 4 s to 96, never deleted: its life ends
        // at its last update + W = 101); track 3 is fed by false plots (truth 0) at 10, 14, 18
        // and deleted at 20.
        let mut targets = Vec::new();
        let mut seq = 0;
        let mut next = || {
            seq += 1;
            seq
        };
        for t in (0..=40).step_by(4) {
            targets.push(upd(1, t, next(), 1, C, 0.0));
        }
        targets.push(upd(1, 42, 11, 1, D, 0.0));
        for t in [10, 14, 18] {
            targets.push(upd(3, t, next(), 0, C, 0.0));
        }
        targets.push(upd(3, 20, 14, 0, D, 0.0));
        for t in (48..=96).step_by(4) {
            targets.push(upd(2, t, next(), 1, C, 0.0));
        }
        targets.sort_by_key(|t| t.time_utc_ns);
        let life = [TruthInterval {
            truth_id: 1,
            start_utc_ns: 0,
            end_utc_ns: 100 * S,
        }];
        let m = evaluate(&targets, truth_at_zero, &life, &W).unwrap();
        assert_eq!(m.confirmed_tracks, 3);
        assert!((m.confirmed_tracks_per_aircraft - 3.0).abs() < 1e-12);
        // Two tracks ever showed aircraft 1: one break.
        assert_eq!(m.track_breaks, 1);
        // Confirmed track-time: [0, 42) + [48, 101) + [10, 20) = 42 + 53 + 10 s; track 3's
        // 10 s show no aircraft.
        assert!((m.confirmed_track_time_s - 105.0).abs() < 1e-9, "{m:?}");
        assert!((m.false_track_time_s - 10.0).abs() < 1e-9, "{m:?}");
        assert!((m.false_track_time_fraction - 10.0 / 105.0).abs() < 1e-12);
        // One false track in a run of 96 s (first to last update).
        assert_eq!(m.false_tracks, 1);
        assert!((m.run_span_s - 96.0).abs() < 1e-9);
        assert!((m.false_tracks_per_hour - 3600.0 / 96.0).abs() < 1e-9);
        // Track 1 coasting: drop its plots after 20 s (deleted at 42 as before). Its life is cut
        // at its last update + W = 25 s (the coasting after that counts neither as confirmed
        // nor as false time), and it showed the aircraft all that time.
        let coasting: Vec<Target> = targets
            .iter()
            .copied()
            .filter(|t| t.track_id != 1 || t.time_utc_ns <= 20 * S || t.status == D as u8)
            .collect();
        let m = evaluate(&coasting, truth_at_zero, &life, &W).unwrap();
        assert!(
            (m.confirmed_track_time_s - (25.0 + 53.0 + 10.0)).abs() < 1e-9,
            "{m:?}"
        );
        assert!((m.false_track_time_s - 10.0).abs() < 1e-9, "{m:?}");
        assert_eq!(m.false_tracks, 1);
        assert_eq!(m.track_breaks, 1);
    }

    #[test]
    fn one_track_per_aircraft_and_no_aircraft() {
        // Two aircraft, one track each: 1.0 per aircraft, no breaks, no false time.
        let mut targets = Vec::new();
        for (k, t) in (0..20).step_by(4).enumerate() {
            targets.push(upd(1, t, 2 * k as u64, 1, C, 0.0));
            targets.push(upd(2, t, 2 * k as u64 + 1, 2, C, 0.0));
        }
        let life = [1, 2].map(|id| TruthInterval {
            truth_id: id,
            start_utc_ns: 0,
            end_utc_ns: 20 * S,
        });
        let m = evaluate(&targets, truth_at_zero, &life, &W).unwrap();
        assert_eq!(m.confirmed_tracks_per_aircraft, 1.0);
        assert_eq!((m.track_breaks, m.false_tracks), (0, 0));
        assert_eq!(m.false_track_time_s, 0.0);
        // No aircraft listed: the per-aircraft rate is 0, the false track counted.
        let m = evaluate(&targets[..1], truth_at_zero, &[], &W).unwrap();
        assert_eq!(m.confirmed_tracks_per_aircraft, 0.0);
        assert_eq!(m.confirmed_tracks, 1);
    }

    #[test]
    fn events_are_the_ones_evaluate_counts() {
        // The split case: track 2 shows aircraft 5 on [10, 21).
        let mut targets = Vec::new();
        for (k, t) in (0..40).step_by(4).enumerate() {
            targets.push(upd(1, t, k as u64 + 1, 5, C, 0.0));
        }
        targets.push(upd(2, 10, 50, 5, C, 0.0));
        targets.push(upd(2, 14, 51, 5, C, 0.0));
        targets.push(upd(2, 18, 52, 5, C, 0.0));
        targets.push(upd(2, 21, 52, 5, D, 0.0));
        // The merge case: track 3 alternates aircraft 6 and 7 every 2 s.
        for k in 0..10u64 {
            let status = if k == 0 { T } else { C };
            targets.push(upd(3, 2 * k as i64, 100 + k, 6 + k % 2, status, 1.0));
        }
        let life = [5, 6, 7].map(|id| TruthInterval {
            truth_id: id,
            start_utc_ns: 0,
            end_utc_ns: 40 * S,
        });
        let m = evaluate(&targets, truth_at_zero, &life, &W).unwrap();
        let e = fusion_events(&targets, truth_at_zero, &life, &W).unwrap();
        assert_eq!(e.merges.len() as u64, m.merged_updates);
        assert!(e
            .merges
            .iter()
            .all(|m| m.track_id == 3 && m.aircraft == vec![6, 7] && m.x_m == 1.0));
        let split_s: f64 = e
            .splits
            .iter()
            .map(|s| (s.end_utc_ns - s.start_utc_ns) as f64 * 1e-9)
            .sum();
        assert!((split_s - m.split_time_s).abs() < 1e-9);
        assert_eq!(e.splits.len(), 1);
        let s = &e.splits[0];
        assert_eq!(
            (s.truth_id, s.start_utc_ns, s.end_utc_ns, s.tracks.clone()),
            (5, 10 * S, 21 * S, vec![1, 2])
        );
        assert_eq!(s.start, Some(PlaneXy { x_m: 0.0, y_m: 0.0 }));
    }

    #[test]
    fn clutter_and_unknown_truth_are_ignored_and_bad_input_is_refused() {
        let targets = [upd(1, 0, 1, 0, C, 0.0), upd(1, 1, 2, 9, C, 0.0)];
        let m = evaluate(&targets, |_, _| None, &[], &W).unwrap();
        assert_eq!(
            (m.merged_updates, m.rmse_samples, m.completeness),
            (0, 0, 0.0)
        );
        assert_eq!(
            evaluate(
                &targets,
                truth_at_zero,
                &[],
                &EvaluationConfig { scan_window_ns: 0 }
            ),
            Err(EvaluateError::BadWindow(0))
        );
        let bad = [TruthInterval {
            truth_id: 1,
            start_utc_ns: 5,
            end_utc_ns: 4,
        }];
        assert_eq!(
            evaluate(&targets, truth_at_zero, &bad, &W),
            Err(EvaluateError::BadInterval(1))
        );
        let invalid = [Target {
            track_id: 0,
            ..upd(1, 0, 1, 1, C, 0.0)
        }];
        assert_eq!(
            evaluate(&invalid, truth_at_zero, &[], &W)
                .unwrap()
                .targets_ignored,
            1
        );
    }
}
