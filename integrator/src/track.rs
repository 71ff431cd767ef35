//! One system track: its filter state, the plots it holds over the out-of-sequence window, and
//! its bookkeeping (confirmation, identity, altitude).

use crate::height::HeightFromRanges;
use crate::identity::TrackIdentity;
use crate::initiator::{Confirmation, Initiator, MofN};
use crate::predictor::Predictor;
use crate::prefilter::{GateBounds, MotionBound};
use crate::score::TrackScore;
use crate::types::{dt_s, ImmState, Measurement, PlotOrigin, MODES};
use crate::updater::{h, inverse_spd, Updater};
use std::collections::VecDeque;

/// The filters a track is run with.
pub(crate) struct Filters<'a> {
    pub predictor: &'a dyn Predictor,
    pub updater: &'a dyn Updater,
    pub initiator: &'a dyn Initiator,
    pub mofn: MofN,
    /// Plots kept for exact re-runs, ns.
    pub window_ns: i64,
}

/// How a plot entered the track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sequencing {
    /// Newer than the track's state: an ordinary predict + update.
    InSequence,
    /// Older than the track's state, within the window: the track was re-run from the state
    /// before the plot, with the plot in its place (exactly as if it had come in order).
    OosmRerun,
    /// Older than every plot the track still holds: one-step retrodicted update.
    OosmRetrodicted,
}

#[derive(Debug, Clone, Copy)]
struct HistoryEntry {
    meas: Measurement,
    posterior: ImmState,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ModeS {
    Unknown,
    Known(u32),
    Conflict,
}

#[derive(Debug, Clone)]
pub(crate) struct Track {
    pub id: u64,
    pub state: ImmState,
    pub confirmed: bool,
    pub confirmation: Confirmation,
    /// The sequential score ([`crate::score`]; kept whichever rule confirms).
    pub score: TrackScore,
    /// Plots in measurement-time order with the posterior after each; the last posterior is
    /// `state` (except after a retrodicted update, which has no place in the list).
    history: VecDeque<HistoryEntry>,
    /// (measurement time, radar index) of each entry of `history`, in the same order: the
    /// scan period and radar mask read this compact copy, not the 600-byte entries.
    history_radars: VecDeque<(i64, usize)>,
    /// Nothing has been trimmed: the first entry is the plot that started the track.
    history_complete: bool,
    pub plot_count: u32,
    /// The plot of the latest update (the most recently received one).
    pub newest: PlotOrigin,
    /// Measurement time and altitude of the latest plot with a flight level.
    altitude: Option<(i64, f64)>,
    /// The newest flight-level plot's geometric height (time, metres): where a plot without
    /// a flight level is placed.
    height: Option<(i64, f64)>,
    mode_s: ModeS,
    /// Measurement time and code of the newest plot with a Mode 3/A code.
    mode_3a: Option<(i64, u16)>,
    /// What the target repeats for CAT062 (I062/245, 290): the first plot's time, the
    /// newest PSR / SSR / Mode S plot's times, the newest callsign with its time.
    reports: ReportTimes,
    /// Without a flight level: the height its radars' slant ranges agree on.
    pub height_from_ranges: HeightFromRanges,
    /// The cheap gating bound of `state` ([`crate::prefilter`]); the tracker refreshes it
    /// at every change of state.
    pub bound: GateBounds,
    /// The tracker's queues (see `tracker::Due`): when the track is due for re-indexing, and
    /// the due times of its live entries in the re-index and deletion queues (`i64::MAX`:
    /// none).
    pub reindex_due_utc_ns: i64,
    pub queued_reindex_utc_ns: i64,
    pub queued_delete_utc_ns: i64,
}

impl Track {
    pub fn new(id: u64, m: Measurement, state: ImmState, slot_ns: i64, mofn: MofN) -> Self {
        let confirmation = Confirmation::new(m.t_utc_ns, slot_ns);
        let mut t = Self {
            id,
            state,
            confirmed: confirmation.is_confirmed(mofn),
            confirmation,
            score: TrackScore::new(m.origin.radar_index, m.t_utc_ns),
            history: VecDeque::from([HistoryEntry {
                meas: m,
                posterior: state,
            }]),
            history_radars: VecDeque::from([(m.t_utc_ns, m.origin.radar_index)]),
            history_complete: true,
            plot_count: 1,
            newest: m.origin,
            altitude: None,
            height: None,
            mode_s: ModeS::Unknown,
            mode_3a: None,
            reports: ReportTimes {
                started_utc_ns: m.t_utc_ns,
                ..ReportTimes::default()
            },
            height_from_ranges: HeightFromRanges::default(),
            bound: GateBounds {
                current: MotionBound::of(&state),
                previous: None,
            },
            reindex_due_utc_ns: i64::MAX,
            queued_reindex_utc_ns: i64::MAX,
            queued_delete_utc_ns: i64::MAX,
        };
        t.note_identity(&m);
        t
    }

    /// The state a plot measured at `t_utc_ns` is compared with: the current state predicted
    /// forward; for an older plot, the posterior of the last plot before it predicted forward
    /// (what the track looked like then), or the oldest state held predicted backwards.
    pub fn state_at(&self, t_utc_ns: i64, predictor: &dyn Predictor) -> ImmState {
        if t_utc_ns >= self.state.t_utc_ns() {
            return predictor.predict(&self.state, t_utc_ns);
        }
        let k = self.history_radars.partition_point(|&(t, _)| t <= t_utc_ns);
        let base = if k >= 1 {
            &self.history[k - 1].posterior
        } else if self.history_complete {
            self.history.front().map_or(&self.state, |e| &e.posterior)
        } else {
            &self.state
        };
        predictor.predict(base, t_utc_ns)
    }

    /// The gating bounds of the current state and of the posterior before the latest update
    /// (the base [`Track::state_at`] uses for plots between the last two updates).
    pub fn gate_bounds(&self) -> GateBounds {
        let n = self.history.len();
        let previous = (n >= 2).then(|| MotionBound::of(&self.history[n - 2].posterior));
        GateBounds {
            current: MotionBound::of(&self.state),
            previous,
        }
    }

    /// Fuses one plot. `None` (track unchanged) if the filter refuses it or diverges.
    pub fn apply(&mut self, m: Measurement, f: &Filters) -> Option<Sequencing> {
        let seq = if m.t_utc_ns >= self.state.t_utc_ns() {
            let post = f
                .updater
                .update(&f.predictor.predict(&self.state, m.t_utc_ns), &m)?;
            if !post.is_finite() {
                return None;
            }
            self.history.push_back(HistoryEntry {
                meas: m,
                posterior: post,
            });
            self.history_radars
                .push_back((m.t_utc_ns, m.origin.radar_index));
            self.state = post;
            Sequencing::InSequence
        } else {
            let k = self
                .history_radars
                .partition_point(|&(t, _)| t <= m.t_utc_ns);
            if k >= 1 || self.history_complete {
                // Re-run from the state before the plot; built aside so a failure changes nothing.
                let mut base = if k >= 1 {
                    Some(self.history[k - 1].posterior)
                } else {
                    None
                };
                let mut rerun: Vec<HistoryEntry> = Vec::with_capacity(self.history.len() - k + 1);
                for meas in std::iter::once(m).chain(self.history.iter().skip(k).map(|e| e.meas)) {
                    let post = match base {
                        Some(b) => f
                            .updater
                            .update(&f.predictor.predict(&b, meas.t_utc_ns), &meas)?,
                        None => f.initiator.initiate(&meas),
                    };
                    if !post.is_finite() {
                        return None;
                    }
                    rerun.push(HistoryEntry {
                        meas,
                        posterior: post,
                    });
                    base = Some(post);
                }
                self.history.truncate(k);
                self.history_radars.truncate(k);
                self.history_radars.extend(
                    rerun
                        .iter()
                        .map(|e| (e.meas.t_utc_ns, e.meas.origin.radar_index)),
                );
                self.history.extend(rerun);
                self.state = self.history.back()?.posterior;
                Sequencing::OosmRerun
            } else {
                self.state = self.retrodicted_update(&m, f)?;
                Sequencing::OosmRetrodicted
            }
        };
        self.trim(f.window_ns);
        self.confirmation.record(m.t_utc_ns, f.mofn);
        self.plot_count = self.plot_count.saturating_add(1);
        self.newest = m.origin;
        self.note_identity(&m);
        Some(seq)
    }

    /// A plot older than anything held (Bar-Shalom's one-step out-of-sequence update, with the
    /// process-noise correlation between the plot's time and now neglected), per motion model,
    /// model probabilities unchanged:
    /// x_b = F(−Δ) x, P_b = F(−Δ) P F(−Δ)ᵀ + Q(Δ), S = H P_b Hᵀ + R,
    /// P_xz = P F(−Δ)ᵀ Hᵀ, K = P_xz S⁻¹, x ← x + K (z − H x_b), P ← P − K S Kᵀ.
    fn retrodicted_update(&self, m: &Measurement, f: &Filters) -> Option<ImmState> {
        let h = h();
        let dt = dt_s(m.t_utc_ns, self.state.t_utc_ns());
        let mut out = self.state;
        for j in 0..MODES {
            let fb = f.predictor.transition_matrix(j, dt);
            let now = &self.state.modes[j];
            let back = f.predictor.predict_mode(j, now, m.t_utc_ns);
            let s = h * back.p * h.transpose() + m.r;
            let s = (s + s.transpose()) * 0.5;
            let s_inv = inverse_spd(&s)?;
            let k = now.p * fb.transpose() * h.transpose() * s_inv;
            out.modes[j].x = now.x + k * (m.z - back.position());
            let p = now.p - k * s * k.transpose();
            out.modes[j].p = (p + p.transpose()) * 0.5;
        }
        out.is_finite().then_some(out)
    }

    fn trim(&mut self, window_ns: i64) {
        let oldest = self.state.t_utc_ns().saturating_sub(window_ns);
        while self.history.len() > 1
            && self
                .history
                .front()
                .is_some_and(|e| e.meas.t_utc_ns < oldest)
        {
            self.history.pop_front();
            self.history_radars.pop_front();
            self.history_complete = false;
        }
    }

    fn note_identity(&mut self, m: &Measurement) {
        self.reports.note(m);
        if let Some(h) = m.origin.altitude_m {
            if self.altitude.is_none_or(|(t, _)| m.t_utc_ns >= t) {
                self.altitude = Some((m.t_utc_ns, h));
            }
        }
        if let Some(h) = m.origin.height_m {
            if self.height.is_none_or(|(t, _)| m.t_utc_ns >= t) {
                self.height = Some((m.t_utc_ns, h));
            }
        }
        if let Some(c) = m.origin.mode_3a {
            if self.mode_3a.is_none_or(|(t, _)| m.t_utc_ns >= t) {
                self.mode_3a = Some((m.t_utc_ns, c));
            }
        }
        if let Some(a) = m.origin.mode_s_address {
            self.mode_s = match self.mode_s {
                ModeS::Unknown => ModeS::Known(a),
                ModeS::Known(b) if b == a => ModeS::Known(a),
                _ => ModeS::Conflict,
            };
        }
    }

    /// `target` with what the track reports besides its state (the newest plot's measured
    /// information, callsign, update times, the detection kinds within `scan_ns` of the
    /// track's time, the window of [`Track::radar_mask`]: CAT062 I062/245, 290, 340, 080).
    pub fn reported(&self, target: boresight_wire::Target, scan_ns: i64) -> boresight_wire::Target {
        use boresight_wire::Target as T;
        let r = &self.newest.report;
        let typ = match (r.psr, r.ssr, r.mode_s) {
            (false, false, _) => 0,
            (true, false, _) => 1,
            (false, true, false) => 2,
            (true, true, false) => 3,
            (false, true, true) => 5,
            (true, true, true) => 7,
        };
        let position = r.measured_slant_range_m.is_finite() && r.measured_slant_range_m > 0.0;
        let flags = typ
            | if position { T::MEASURED_POSITION } else { 0 }
            | if r.flight_level_qfl.is_some() {
                T::MEASURED_FLIGHT_LEVEL
            } else {
                0
            }
            | if r.data_source.is_some() {
                T::MEASURED_DATA_SOURCE
            } else {
                0
            }
            | if r.simulated {
                T::MEASURED_SIMULATED
            } else {
                0
            };
        let t = &self.reports;
        let from = self.state.t_utc_ns().saturating_sub(scan_ns);
        let recent = |last_utc_ns: i64, bit: u8| if last_utc_ns > from { bit } else { 0 };
        T {
            recent_detections: recent(t.last_psr_utc_ns, T::RECENT_PSR)
                | recent(t.last_ssr_utc_ns, T::RECENT_SSR)
                | recent(t.last_mode_s_utc_ns, T::RECENT_MODE_S),
            measured_flight_level_qfl: r.flight_level_qfl.unwrap_or(0),
            measured_mode_3a: self
                .newest
                .mode_3a
                .map_or(0, |c| T::MODE_3A_PRESENT | (c & 0x0FFF)),
            measured_flags: flags,
            started_utc_ns: t.started_utc_ns,
            last_psr_utc_ns: t.last_psr_utc_ns,
            last_ssr_utc_ns: t.last_ssr_utc_ns,
            last_mode_s_utc_ns: t.last_mode_s_utc_ns,
            measured_slant_range_m: if position {
                r.measured_slant_range_m
            } else {
                0.0
            },
            measured_azimuth_rad: if position {
                r.measured_azimuth_rad
            } else {
                0.0
            },
            callsign: t.callsign.map_or([0; 8], |(_, c)| c),
            measured_data_source: r.data_source.unwrap_or(0),
            ..target
        }
    }

    pub fn altitude_m(&self) -> f64 {
        self.altitude.map_or(f64::NAN, |(_, h)| h)
    }

    /// The newest flight-level plot's geometric height above the ellipsoid, metres.
    pub fn known_height_m(&self) -> Option<f64> {
        self.height.map(|(_, h)| h)
    }

    /// The codes the association aids compare ([`crate::identity`]): the Mode S address when
    /// every plot that had one agreed (none after a conflict), the newest Mode 3/A code.
    pub fn identity(&self) -> TrackIdentity {
        TrackIdentity {
            mode_s_address: match self.mode_s {
                ModeS::Known(a) => Some(a),
                _ => None,
            },
            mode_3a: self.mode_3a.map(|(_, c)| c),
        }
    }

    /// The Mode S address when every plot that had one agreed (0 otherwise).
    pub fn mode_s_address(&self) -> u32 {
        match self.mode_s {
            ModeS::Known(a) => a,
            _ => 0,
        }
    }

    /// The longest scan period among the radars whose plots the track holds.
    pub fn scan_period_ns(&self, scan_ns_of: impl Fn(usize) -> i64) -> i64 {
        let mut seen = 0u32;
        let mut longest = 0;
        for &(_, r) in &self.history_radars {
            let bit = 1u32.checked_shl(r as u32).unwrap_or(0);
            if bit == 0 || seen & bit == 0 {
                seen |= bit;
                longest = longest.max(scan_ns_of(r));
            }
        }
        longest
    }

    /// Radars (bit = index) that contributed within `scan_ns` of the track's time.
    pub fn radar_mask(&self, scan_ns: i64) -> u32 {
        let from = self.state.t_utc_ns().saturating_sub(scan_ns);
        self.history_radars
            .iter()
            .filter(|(t, _)| *t > from)
            .fold(0u32, |m, &(_, r)| {
                m | 1u32.checked_shl(r as u32).unwrap_or(0)
            })
    }
}

/// The times and identification a track reports (see [`Track::reported`]); 0 = never.
#[derive(Debug, Clone, Copy, Default)]
struct ReportTimes {
    started_utc_ns: i64,
    last_psr_utc_ns: i64,
    last_ssr_utc_ns: i64,
    last_mode_s_utc_ns: i64,
    callsign: Option<(i64, [u8; 8])>,
}

impl ReportTimes {
    fn note(&mut self, m: &Measurement) {
        let (t, r) = (m.t_utc_ns, &m.origin.report);
        self.started_utc_ns = self.started_utc_ns.min(t);
        let newest = |last: &mut i64, seen: bool| {
            if seen {
                *last = (*last).max(t);
            }
        };
        newest(&mut self.last_psr_utc_ns, r.psr);
        newest(&mut self.last_ssr_utc_ns, r.ssr);
        newest(&mut self.last_mode_s_utc_ns, r.mode_s);
        if let Some(c) = r.callsign {
            if self.callsign.is_none_or(|(tc, _)| t >= tc) {
                self.callsign = Some((t, c));
            }
        }
    }
}
