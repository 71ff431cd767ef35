//! The sequential track score: the log-likelihood ratio of "this track is an aircraft" against
//! "this track is made of false plots", accumulated plot by plot and miss by miss (Blackman &
//! Popoli, *Design and Analysis of Modern Tracking Systems*, 1999, §6.2; docs/architecture.md,
//! "Track initiation and deletion"). The initiator confirms by it ([`crate::initiator::SprtConfirmer`]),
//! the deleter deletes by it ([`crate::deleter::ScoreDeleter`]).
//!
//! A track starts at L₁ = ln(β_NT / β_FT) = 0 (a new aircraft and a false plot taken as equally
//! likely at the first plot: no prior odds). Then, per radar r:
//!
//! - a plot z of r fused with innovation ν, covariance S (the hypothesiser's; for a track
//!   with several motion models, the mixture likelihood):
//!   ΔL = ln P_D − ln β_FT(r, z) + ln N(ν; 0, S) + ΔL_codes
//!   = ln P_D − ln β_FT − ln 2π − ½ (d² + ln |S|) + ΔL_codes,
//!   β_FT(r, z) the false-plot density of radar r at z per m² per scan ([`crate::clutter`]),
//!   ΔL_codes the codes' evidence ([`crate::identity`]);
//! - a scan of r that passed without a plot: ΔL = ln(1 − P_D). The k-th scan after r's last
//!   plot t_r counts as missed from t_r + (k + ½) T_r (the half scan absorbs the antenna's
//!   timing jitter); at most `max_misses` per radar are counted (beyond that the radar is taken
//!   not to see the track: out of its coverage), and radars that never gave the track a plot
//!   are not counted.
//!
//! Wald's sequential probability ratio test on L, with α the probability that a false track
//! confirms and β that a real one is deleted before confirming:
//!
//! T₂ = ln((1 − β) / α): confirm when L ≥ T₂;  T₁ = ln(β / (1 − α)): delete a tentative track
//! when L ≤ T₁;
//!
//! a confirmed track is deleted when L ≤ L_max − Δ_drop (its score fell Δ_drop from its best:
//! the aircraft is gone, or the track lives on false plots whose likelihood no longer pays for
//! the misses).

use boresight_wire::MAX_RADARS;

/// ln 2π.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// The SPRT's constants, from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreThresholds {
    /// ln P_D, ln(1 − P_D).
    pub ln_detect: f64,
    pub ln_miss: f64,
    /// T₂, T₁.
    pub confirm: f64,
    pub delete_tentative: f64,
    /// Δ_drop.
    pub confirmed_drop: f64,
    /// Misses counted per radar at most.
    pub max_misses: u32,
}

impl ScoreThresholds {
    /// From P_D, α, β and Δ_drop (probabilities in (0, 1), checked by the configuration).
    pub fn new(p_detect: f64, alpha: f64, beta: f64, confirmed_drop: f64, max_misses: u32) -> Self {
        Self {
            ln_detect: p_detect.ln(),
            ln_miss: (-p_detect).ln_1p(),
            confirm: ((1.0 - beta) / alpha).ln(),
            delete_tentative: (beta / (1.0 - alpha)).ln(),
            confirmed_drop,
            max_misses,
        }
    }

    /// ΔL of one fused plot: `neg_log_likelihood` = d² + ln |S| (the gate's score, the codes'
    /// evidence already subtracted as −2 ΔL_codes), `false_density_per_m2` = β_FT.
    pub fn plot_llr(&self, neg_log_likelihood: f64, false_density_per_m2: f64) -> f64 {
        self.ln_detect - false_density_per_m2.ln() - LN_2PI - 0.5 * neg_log_likelihood
    }
}

/// One track's score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackScore {
    /// L with the misses counted up to each radar's last plot.
    llr: f64,
    /// The largest L reached (after a plot).
    max_llr: f64,
    /// Per radar index: time of its newest plot in the track (`i64::MIN`: none).
    last_plot_utc_ns: [i64; MAX_RADARS],
}

impl TrackScore {
    /// L₁ = 0, the first plot from radar `radar_index` at `t_utc_ns`.
    pub fn new(radar_index: usize, t_utc_ns: i64) -> Self {
        let mut last_plot_utc_ns = [i64::MIN; MAX_RADARS];
        if let Some(t) = last_plot_utc_ns.get_mut(radar_index) {
            *t = t_utc_ns;
        }
        Self {
            llr: 0.0,
            max_llr: 0.0,
            last_plot_utc_ns,
        }
    }

    pub fn llr(&self) -> f64 {
        self.llr
    }
    pub fn max_llr(&self) -> f64 {
        self.max_llr
    }

    /// Scans of a radar missed between its plot at `last` and a plot at `t`: round((t − last)/T) − 1.
    fn misses_between(last: i64, t: i64, scan_ns: i64, cap: u32) -> u32 {
        if last == i64::MIN || t <= last || scan_ns <= 0 {
            return 0;
        }
        let scans = ((t - last) as f64 / scan_ns as f64).round() as i64 - 1;
        scans.clamp(0, i64::from(cap)) as u32
    }

    /// Fuses one plot of radar `radar_index` at `t_utc_ns` with ΔL = `plot_llr`: the misses of
    /// that radar since its previous plot are counted first. An out-of-sequence plot (older
    /// than the radar's newest) adds its ΔL only.
    pub fn record_plot(
        &mut self,
        radar_index: usize,
        t_utc_ns: i64,
        scan_ns: i64,
        plot_llr: f64,
        th: &ScoreThresholds,
    ) {
        if let Some(last) = self.last_plot_utc_ns.get_mut(radar_index) {
            let misses = Self::misses_between(*last, t_utc_ns, scan_ns, th.max_misses);
            self.llr += f64::from(misses) * th.ln_miss;
            if t_utc_ns > *last {
                *last = t_utc_ns;
            }
        }
        if plot_llr.is_finite() {
            self.llr += plot_llr;
        }
        self.max_llr = self.max_llr.max(self.llr);
    }

    /// Forgets the radars that, by `t_utc_ns` (a newer plot of another radar), have missed
    /// `max_misses` scans in a row: they are taken not to see the track (out of coverage, the
    /// beam blocked), so their misses are no evidence against it. Without this, a radar that
    /// stopped seeing the aircraft long ago would count its capped misses at once in
    /// [`Self::due_below_utc_ns`], leaving the other radars a budget of a miss or two before
    /// a healthy track is deleted. Its next plot, if any, starts its count afresh.
    pub fn retire_lost_radars(
        &mut self,
        t_utc_ns: i64,
        scan_ns_of: impl Fn(usize) -> i64,
        th: &ScoreThresholds,
    ) {
        for (r, last) in self.last_plot_utc_ns.iter_mut().enumerate() {
            if *last == i64::MIN || t_utc_ns <= *last {
                continue;
            }
            let scan = scan_ns_of(r);
            if scan <= 0 {
                continue;
            }
            let k = ((t_utc_ns - *last) as f64 / scan as f64 - 0.5).floor() as i64;
            if k >= i64::from(th.max_misses) {
                *last = i64::MIN;
            }
        }
    }

    /// L at `t_utc_ns`: the stored score with every radar's misses since its last plot.
    pub fn llr_at(
        &self,
        t_utc_ns: i64,
        scan_ns_of: impl Fn(usize) -> i64,
        th: &ScoreThresholds,
    ) -> f64 {
        let mut misses = 0u32;
        for (r, &last) in self.last_plot_utc_ns.iter().enumerate() {
            if last == i64::MIN {
                continue;
            }
            let scan = scan_ns_of(r);
            if scan <= 0 || t_utc_ns <= last {
                continue;
            }
            let k = ((t_utc_ns - last) as f64 / scan as f64 - 0.5).floor() as i64;
            misses += k.clamp(0, i64::from(th.max_misses)) as u32;
        }
        self.llr + f64::from(misses) * th.ln_miss
    }

    /// The first time (on the tracker's clock) at which L, with the misses counted as time
    /// passes, is at or below `threshold`, if misses alone can bring it there (`None`: they
    /// cannot, every radar's count being capped). `timing(r)` = (T_r, lag_r): radar r's scan
    /// period and how far its plots lag behind the tracker's clock (a miss of r is known only
    /// once r has reported past it). A track already at or below: its newest plot's time.
    pub fn due_below_utc_ns(
        &self,
        threshold: f64,
        timing: impl Fn(usize) -> (i64, i64),
        th: &ScoreThresholds,
    ) -> Option<i64> {
        self.due_below(threshold, timing, th, false)
    }

    /// [`Self::due_below_utc_ns`] counting only the misses that fall after the track's newest
    /// plot (of any radar): the rule for a confirmed track. The scans a radar missed while
    /// other radars kept the track fed say that radar does not see it now (its beam, its
    /// coverage, a residual error of its own), not that the aircraft is gone; they are counted
    /// in L when that radar's next plot comes ([`Self::record_plot`]). Counting them at once
    /// left a track fed by two of three radars, the third just silent, a budget of one miss:
    /// on `scenarios/realistic.toml` such tracks were deleted 5 s after their last plot and
    /// their aircraft came back as a second track.
    pub fn due_below_after_newest_utc_ns(
        &self,
        threshold: f64,
        timing: impl Fn(usize) -> (i64, i64),
        th: &ScoreThresholds,
    ) -> Option<i64> {
        self.due_below(threshold, timing, th, true)
    }

    fn due_below(
        &self,
        threshold: f64,
        timing: impl Fn(usize) -> (i64, i64),
        th: &ScoreThresholds,
        only_after_newest: bool,
    ) -> Option<i64> {
        let newest = self
            .last_plot_utc_ns
            .iter()
            .copied()
            .max()
            .unwrap_or(i64::MIN);
        if self.llr <= threshold {
            return Some(newest);
        }
        if th.ln_miss >= 0.0 {
            return None;
        }
        // Misses needed: the smallest k with L + k ln(1 − P_D) ≤ threshold.
        let needed = ((self.llr - threshold) / -th.ln_miss).ceil().max(1.0);
        if needed > (MAX_RADARS as f64) * f64::from(th.max_misses) {
            return None;
        }
        let needed = needed as usize;
        let mut events: Vec<i64> = Vec::with_capacity(MAX_RADARS * th.max_misses as usize);
        for (r, &last) in self.last_plot_utc_ns.iter().enumerate() {
            if last == i64::MIN {
                continue;
            }
            let (scan, lag) = timing(r);
            if scan <= 0 {
                continue;
            }
            for k in 1..=i64::from(th.max_misses) {
                // The k-th miss counts from last + (k + ½) T.
                let due = last.saturating_add(scan.saturating_mul(2 * k + 1) / 2);
                if only_after_newest && due <= newest {
                    continue;
                }
                events.push(due.saturating_add(lag.max(0)));
            }
        }
        if events.len() < needed {
            return None;
        }
        events.sort_unstable();
        Some(events[needed - 1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn th() -> ScoreThresholds {
        ScoreThresholds::new(0.9, 1e-6, 0.01, 3.0 * 10f64.ln(), 3)
    }

    #[test]
    fn the_thresholds_are_walds() {
        let t = th();
        assert!((t.confirm - (0.99f64 / 1e-6).ln()).abs() < 1e-12);
        assert!((t.delete_tentative - (0.01f64 / (1.0 - 1e-6)).ln()).abs() < 1e-12);
        assert!((t.ln_miss - 0.1f64.ln()).abs() < 1e-12);
        // A plot at the track's predicted position, S = (100 m)² I, β_FT = 1e-10 /m².
        let nll = 2.0 * (1e4f64).ln();
        let want = 0.9f64.ln() - 1e-10f64.ln() - (2.0 * std::f64::consts::PI).ln() - 0.5 * nll;
        assert!((t.plot_llr(nll, 1e-10) - want).abs() < 1e-9);
    }

    #[test]
    fn misses_count_per_radar_from_half_a_scan_late_and_are_capped() {
        let t = th();
        let mut s = TrackScore::new(0, 0);
        let scan = |_: usize| 4 * S;
        assert_eq!(s.llr_at(5 * S, scan, &t), 0.0);
        assert!((s.llr_at(6 * S, scan, &t) - t.ln_miss).abs() < 1e-12);
        assert!((s.llr_at(1000 * S, scan, &t) - 3.0 * t.ln_miss).abs() < 1e-12);
        // Two misses deliver L₁ + 2 ln 0.1 = −4.6 ≤ T₁ = −4.6: due at the second miss, 10 s.
        let timing = |_: usize| (4 * S, 0);
        assert_eq!(
            s.due_below_utc_ns(t.delete_tentative, timing, &t),
            Some(10 * S)
        );
        // A radar lagging 3 s behind the clock: its misses are known 3 s later.
        assert_eq!(
            s.due_below_utc_ns(t.delete_tentative, |_| (4 * S, 3 * S), &t),
            Some(13 * S)
        );
        // A plot 12 s later (two scans missed) counts them, then its ΔL.
        s.record_plot(0, 12 * S, 4 * S, 5.0, &t);
        assert!((s.llr() - (2.0 * t.ln_miss + 5.0)).abs() < 1e-12);
        assert_eq!(s.max_llr(), s.llr());
        // A second radar's plot: no misses of its own yet.
        s.record_plot(1, 13 * S, 5 * S, 10.0, &t);
        assert!((s.max_llr() - (2.0 * t.ln_miss + 15.0)).abs() < 1e-12);
    }

    #[test]
    fn a_confirmed_tracks_deletion_counts_only_the_misses_after_its_newest_plot() {
        let t = th();
        // Radars 0 and 1 feed the track every 4 s up to 20 s; radar 2 (5 s scan) gave its
        // last plot at 6 s and has missed the scans of 13.5 and 18.5 s since.
        let mut s = TrackScore::new(2, 6 * S);
        for k in 0..=5 {
            s.record_plot(0, k * 4 * S, 4 * S, 20.0, &t);
            s.record_plot(1, k * 4 * S + S / 2, 4 * S, 20.0, &t);
        }
        let timing = |r: usize| (if r == 2 { 5 * S } else { 4 * S }, 0);
        let drop4 = s.max_llr() + 4.0 * t.ln_miss + 1e-9;
        // Counting radar 2's past misses at once: its third (23.5 s) and radar 0's first
        // (26 s) would make four, 6 s after the newest plot (20.5 s).
        assert_eq!(s.due_below_utc_ns(drop4, timing, &t), Some(26 * S));
        // After the newest plot: radar 2's 23.5 s, radar 0's 26 s, radar 1's 26.5 s, radar
        // 0's 30 s: four misses after 20.5 s.
        assert_eq!(
            s.due_below_after_newest_utc_ns(drop4, timing, &t),
            Some(30 * S)
        );
    }

    #[test]
    fn a_radar_that_lost_the_track_long_ago_costs_no_misses() {
        let t = th();
        let scan = |_: usize| 4 * S;
        let mut s = TrackScore::new(0, 0);
        s.record_plot(1, S, 4 * S, 20.0, &t);
        // Radar 0 fell silent at 0; radar 1 keeps plotting to 100 s.
        for k in 1..=25 {
            s.record_plot(1, S + k * 4 * S, 4 * S, 20.0, &t);
            s.retire_lost_radars(S + k * 4 * S, scan, &t);
        }
        // Radar 0's three capped misses are long past: without retiring it, a drop of four
        // misses would be due at radar 1's first miss.
        let timing = |_: usize| (4 * S, 0);
        let drop4 = s.max_llr() + 4.0 * t.ln_miss + 1e-9;
        assert_eq!(
            s.due_below_utc_ns(drop4, timing, &t),
            None,
            "one radar's capped misses alone cannot reach four"
        );
        let drop3 = s.max_llr() + 3.0 * t.ln_miss + 1e-9;
        assert_eq!(
            s.due_below_utc_ns(drop3, timing, &t),
            Some(101 * S + 14 * S)
        );
        // A radar within its cap is kept.
        let mut s = TrackScore::new(0, 0);
        s.record_plot(1, 9 * S, 4 * S, 20.0, &t);
        s.retire_lost_radars(9 * S, scan, &t);
        assert!((s.llr_at(11 * S, scan, &t) - (20.0 + 2.0 * t.ln_miss)).abs() < 1e-9);
    }
}
