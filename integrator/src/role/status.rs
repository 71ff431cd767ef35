//! What a live integrator says while it runs: a status line every [`STATUS_PERIOD`] (plots/s
//! per radar, the corrections in use with their σ, tracks, rejections and losses), and one
//! line for every radar that goes silent or comes back.
//!
//! **Silence.** Radar r is silent when its newest plot is older, in measurement time, than
//! the newest plot of any radar by more than [`SILENT_SCANS`] of r's scan periods (the
//! others deliver, r does not); a radar that never sent a plot counts from the first plot
//! of any radar. In live delivery it must also have sent nothing for [`SILENT_MIN_WALL`]
//! of wall time: plots then arrive as they come, and a replay run faster than real time
//! (one publisher ahead of another) is not a silence. In deterministic delivery the plots
//! come in measurement-time order, so the measurement-time lag alone says it. A radar that
//! sends again comes back; each silent period is counted, with its length, and whether the
//! run ended with the radar still silent (the launcher's exit code shows that: 3).

use boresight_wire::{CorrectionState, CorrectionTable, Plot, RadarId, RadarSite};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// How often the status line is logged.
pub const STATUS_PERIOD: Duration = Duration::from_secs(10);
/// Scan periods without a plot (while another radar delivers) that make a radar silent.
pub const SILENT_SCANS: f64 = 5.0;
/// Live delivery: wall time without a plot a radar must also have been quiet for.
pub const SILENT_MIN_WALL: Duration = Duration::from_secs(2);

/// One radar's silences over the run (the integrator's report, `radar_silences`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RadarSilence {
    pub radar_id: RadarId,
    /// Times it went silent.
    pub periods: u64,
    /// Measurement time those periods lasted, s (a period still open at the end counts up
    /// to the newest plot of the run).
    pub silent_s: f64,
    /// Silent when the run ended: it stopped and never came back.
    pub silent_at_end: bool,
    /// Plots it delivered.
    pub plots: u64,
}

struct Radar {
    id: RadarId,
    name: String,
    scan_period_ns: i64,
    newest_utc_ns: Option<i64>,
    last_arrival: Option<Instant>,
    /// Since when (measurement time: its newest plot, or the run's first) it is silent.
    silent_since_utc_ns: Option<i64>,
    periods: u64,
    silent_ns: i64,
    plots: u64,
    plots_at_last_status: u64,
}

/// Watches the plots per radar; logs the status and the silences.
pub struct RadarWatch {
    radars: Vec<Radar>,
    live: bool,
    first_utc_ns: Option<i64>,
    newest_utc_ns: Option<i64>,
    started: Instant,
    last_status: Instant,
}

impl RadarWatch {
    pub fn new(sites: &[RadarSite], live: bool) -> Self {
        let now = Instant::now();
        Self {
            radars: sites
                .iter()
                .map(|s| Radar {
                    id: s.id,
                    name: s.name.clone(),
                    scan_period_ns: (s.scan_period_s.max(0.1) * 1e9) as i64,
                    newest_utc_ns: None,
                    last_arrival: None,
                    silent_since_utc_ns: None,
                    periods: 0,
                    silent_ns: 0,
                    plots: 0,
                    plots_at_last_status: 0,
                })
                .collect(),
            live,
            first_utc_ns: None,
            newest_utc_ns: None,
            started: now,
            last_status: now,
        }
    }

    /// Takes in a batch of delivered plots.
    pub fn plots(&mut self, plots: &[Plot]) {
        let now = Instant::now();
        for p in plots {
            let t = p.measured_utc_ns;
            self.first_utc_ns = Some(self.first_utc_ns.map_or(t, |f| f.min(t)));
            self.newest_utc_ns = Some(self.newest_utc_ns.map_or(t, |n| n.max(t)));
            let Some(r) = self.radars.iter_mut().find(|r| r.id == p.radar_id) else {
                continue; // the intake admits only known radars
            };
            r.plots += 1;
            r.last_arrival = Some(now);
            r.newest_utc_ns = Some(r.newest_utc_ns.map_or(t, |n| n.max(t)));
            if let Some(since) = r.silent_since_utc_ns.take() {
                let gap_ns = (t - since).max(0);
                r.silent_ns += gap_ns;
                tracing::info!(
                    radar = r.id,
                    "radar {} ({}) is back: plots again after {:.1} s silent",
                    r.id,
                    r.name,
                    gap_ns as f64 * 1e-9
                );
            }
        }
    }

    /// Looks for radars gone silent; logs the status line when it is due.
    pub fn tick(&mut self, table: &CorrectionTable, status: impl FnOnce() -> StatusCounts) {
        let now = Instant::now();
        self.find_silences(now);
        if now.duration_since(self.last_status) >= STATUS_PERIOD {
            let dt_s = now.duration_since(self.last_status).as_secs_f64();
            self.last_status = now;
            self.log_status(dt_s, table, status());
        }
    }

    fn find_silences(&mut self, now: Instant) {
        let (Some(first), Some(newest)) = (self.first_utc_ns, self.newest_utc_ns) else {
            return;
        };
        let live = self.live;
        let mut went_silent = Vec::new();
        for (i, r) in self.radars.iter_mut().enumerate() {
            if r.silent_since_utc_ns.is_some() {
                continue;
            }
            let since = r.newest_utc_ns.unwrap_or(first);
            let lag_ns = newest - since;
            let quiet_wall = r
                .last_arrival
                .map_or(now.duration_since(self.started), |a| now.duration_since(a));
            if (lag_ns as f64) > SILENT_SCANS * r.scan_period_ns as f64
                && (!live || quiet_wall >= SILENT_MIN_WALL)
            {
                r.silent_since_utc_ns = Some(since);
                r.periods += 1;
                went_silent.push((i, lag_ns));
            }
        }
        for (i, lag_ns) in went_silent {
            let delivering: Vec<String> = self
                .radars
                .iter()
                .filter(|o| o.silent_since_utc_ns.is_none())
                .map(|o| o.id.to_string())
                .collect();
            let r = &self.radars[i];
            tracing::warn!(
                radar = r.id,
                "radar {} ({}) is silent: {} for {:.1} s ({:.0} scan periods) while radars {} deliver",
                r.id,
                r.name,
                if r.newest_utc_ns.is_some() {
                    "no plot"
                } else {
                    "no plot yet"
                },
                lag_ns as f64 * 1e-9,
                lag_ns as f64 / r.scan_period_ns as f64,
                delivering.join(", ")
            );
        }
    }

    fn log_status(&mut self, dt_s: f64, table: &CorrectionTable, counts: StatusCounts) {
        let mut per_radar = Vec::new();
        for r in &mut self.radars {
            let rate = (r.plots - r.plots_at_last_status) as f64 / dt_s.max(1e-9);
            r.plots_at_last_status = r.plots;
            let estimate = match table.get(r.id) {
                Some(c) if c.valid != 0 => format!(
                    "{:+.4}° ± {:.4}°{}",
                    -c.azimuth_correction_rad.to_degrees(),
                    c.azimuth_sigma_rad.to_degrees(),
                    match CorrectionState::from_u8(c.state) {
                        Some(CorrectionState::Converged) => "",
                        Some(CorrectionState::Unobservable) => " unobservable",
                        _ => " warming up",
                    }
                ),
                _ => "no estimate".to_string(),
            };
            let silent = if r.silent_since_utc_ns.is_some() {
                " SILENT"
            } else {
                ""
            };
            per_radar.push(format!(
                "radar {}: {rate:.1} plots/s, bias {estimate}{silent}",
                r.id
            ));
        }
        tracing::info!(
            "status: {} | {} tracks ({} confirmed so far) | {} plots rejected by the tracker, {} CAT062 updates dropped",
            per_radar.join(" | "),
            counts.tracks,
            counts.tracks_confirmed,
            counts.rejected,
            counts.cat062_dropped
        );
    }

    /// Each radar's silences, closing a period still open at the newest plot of the run.
    pub fn silences(&self) -> Vec<RadarSilence> {
        self.radars
            .iter()
            .map(|r| {
                let open_ns = match (r.silent_since_utc_ns, self.newest_utc_ns) {
                    (Some(since), Some(newest)) => (newest - since).max(0),
                    _ => 0,
                };
                RadarSilence {
                    radar_id: r.id,
                    periods: r.periods,
                    silent_s: (r.silent_ns + open_ns) as f64 * 1e-9,
                    silent_at_end: r.silent_since_utc_ns.is_some(),
                    plots: r.plots,
                }
            })
            .collect()
    }

    /// Looks once more (the streams ended) so that a radar that stopped before the end is
    /// seen, then logs a line for every radar still silent.
    pub fn finish(&mut self) {
        // At the end every quiet wall time counts: nothing more will come.
        self.live = false;
        self.find_silences(Instant::now());
        for r in self
            .radars
            .iter()
            .filter(|r| r.silent_since_utc_ns.is_some())
        {
            tracing::warn!(
                radar = r.id,
                "radar {} ({}) stopped and never came back",
                r.id,
                r.name
            );
        }
    }
}

/// The counts of the status line that the watch does not keep itself.
#[derive(Debug, Clone, Copy, Default)]
pub struct StatusCounts {
    pub tracks: usize,
    pub tracks_confirmed: u64,
    pub rejected: u64,
    /// Target updates the CAT062 output dropped (its queue was full).
    pub cat062_dropped: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_wire::RadarSet;

    fn site(id: RadarId, scan_period_s: f64) -> RadarSite {
        RadarSite {
            id,
            name: format!("R{id}"),
            lat_deg: 48.0,
            lon_deg: 11.0,
            alt_m: 0.0,
            sigma_range_m: 50.0,
            sigma_azimuth_rad: 1e-3,
            scan_period_s,
            max_range_m: 250_000.0,
        }
    }

    fn plot(radar_id: RadarId, t_s: f64) -> Plot {
        Plot {
            radar_id,
            measured_utc_ns: (t_s * 1e9) as i64,
            ..Plot::default()
        }
    }

    #[test]
    fn a_radar_that_stops_while_others_deliver_is_silent_until_it_comes_back() {
        let mut w = RadarWatch::new(&[site(1, 4.0), site(2, 4.0)], false);
        let table = CorrectionTable::new(RadarSet::new([1, 2]));
        // Both deliver for 20 s.
        for k in 0..5 {
            w.plots(&[plot(1, k as f64 * 4.0), plot(2, k as f64 * 4.0 + 1.0)]);
            w.tick(&table, StatusCounts::default);
        }
        assert!(w.silences().iter().all(|s| s.periods == 0));
        // Radar 2 stops at 17 s; radar 1 goes on: silent once 1 is more than 5 scans (20 s) ahead.
        for k in 5..11 {
            w.plots(&[plot(1, k as f64 * 4.0)]);
            w.tick(&table, StatusCounts::default);
        }
        assert_eq!(w.silences()[1].periods, 1, "{:?}", w.silences());
        assert!(w.silences()[1].silent_at_end);
        assert_eq!(w.silences()[0].periods, 0);
        // It comes back at 57 s: 40 s silent.
        w.plots(&[plot(2, 57.0)]);
        let s = &w.silences()[1];
        assert!(!s.silent_at_end);
        assert!((s.silent_s - 40.0).abs() < 1e-9, "{s:?}");
        w.finish();
        assert!(w.silences().iter().all(|s| !s.silent_at_end));
    }

    #[test]
    fn a_radar_that_never_sends_is_silent_and_a_common_end_is_not() {
        let mut w = RadarWatch::new(&[site(1, 4.0), site(2, 10.0), site(3, 4.0)], false);
        let table = CorrectionTable::new(RadarSet::new([1, 2, 3]));
        for k in 0..20 {
            w.plots(&[plot(1, k as f64 * 4.0), plot(2, k as f64 * 4.0 + 0.5)]);
            w.tick(&table, StatusCounts::default);
        }
        w.finish();
        let s = w.silences();
        assert_eq!(s[2].periods, 1);
        assert!(s[2].silent_at_end);
        assert_eq!(s[2].plots, 0);
        // Radars 1 and 2 ended together: neither is silent.
        assert!(!s[0].silent_at_end && !s[1].silent_at_end, "{s:?}");
    }

    #[test]
    fn live_delivery_wants_wall_time_too() {
        // A fast replay in live delivery: radar 2 lags in measurement time but still delivers.
        let mut w = RadarWatch::new(&[site(1, 4.0), site(2, 4.0)], true);
        let table = CorrectionTable::new(RadarSet::new([1, 2]));
        w.plots(&[plot(2, 0.0)]);
        w.plots(&[plot(1, 100.0)]);
        w.tick(&table, StatusCounts::default);
        assert_eq!(w.silences()[1].periods, 0, "delivered a moment ago");
    }
}
