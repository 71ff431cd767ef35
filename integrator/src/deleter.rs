//! The `Deleter` role: when a track has gone unseen long enough to be dropped.
//!
//! Variants: [`MissedScansDeleter`] (scans without a plot) and [`ScoreDeleter`] (the sequential
//! track score).

use crate::score::{ScoreThresholds, TrackScore};

/// What a deleter looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrackActivity {
    /// Measurement time of the newest plot, UTC ns.
    pub last_update_utc_ns: i64,
    /// The longest scan period among the radars that fed the track recently, ns (the interval
    /// within which a plot is expected).
    pub scan_period_ns: i64,
}

/// The role: the time from which the track is deleted unless a plot comes first.
pub trait Deleter {
    fn deletion_due_utc_ns(&self, track: &TrackActivity) -> i64;
}

/// Deleted after `missed_scans` scans without a plot:
/// t_delete = t_last + (n_missed + ½) T_scan. The half scan absorbs the jitter of the plot
/// times (the antenna meets a moving aircraft a little earlier or later each turn), so n_missed
/// scans really were missed when the track goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissedScansDeleter {
    pub missed_scans: u32,
}

impl Deleter for MissedScansDeleter {
    fn deletion_due_utc_ns(&self, track: &TrackActivity) -> i64 {
        let scans_ns = track
            .scan_period_ns
            .saturating_mul(2 * i64::from(self.missed_scans) + 1)
            / 2;
        track.last_update_utc_ns.saturating_add(scans_ns)
    }
}

/// Deletion by the track score ([`crate::score`]): a tentative track when L ≤ T₁, a
/// confirmed one when L ≤ L_max − Δ_drop, L counting each radar's missed scans as time
/// passes (for a confirmed track only those after its newest plot,
/// [`TrackScore::due_below_after_newest_utc_ns`]) (`timing(r)` = radar r's scan period and lag behind the clock, ns). The time is exact: the k-th miss needed, in the merged order of the radars' miss
/// times (`None` when the capped misses cannot get there; the tracker's
/// [`MissedScansDeleter`] backstop then applies).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreDeleter {
    pub thresholds: ScoreThresholds,
}

impl ScoreDeleter {
    pub fn deletion_due_utc_ns(
        &self,
        score: &TrackScore,
        confirmed: bool,
        timing: impl Fn(usize) -> (i64, i64),
    ) -> Option<i64> {
        let th = &self.thresholds;
        if confirmed {
            score.due_below_after_newest_utc_ns(score.max_llr() - th.confirmed_drop, timing, th)
        } else {
            score.due_below_utc_ns(th.delete_tentative, timing, th)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deleted_after_the_configured_scans_and_a_half() {
        let d = MissedScansDeleter { missed_scans: 3 };
        let a = TrackActivity {
            last_update_utc_ns: 1_000,
            scan_period_ns: 4_000,
        };
        assert_eq!(d.deletion_due_utc_ns(&a), 1_000 + 14_000);
    }
}
