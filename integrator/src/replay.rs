//! A recorded plot stream through a tracker in-process, as the live integrator sees it with
//! one-plot samples: each plot through the intake's [`PlotCheck`], then one `process_batch`
//! per plot, in the given order; the stream is closed with the clock an hour past its newest
//! plot, so every track ends with its `Deleted` update. The evaluator's runs, the replay
//! example, the initiation tests and the outside comparison share this one loop.

use crate::corrector::CorrectionTable;
use crate::tracker::Tracker;
use boresight_wire::{Plot, PlotCheck, Target};
use std::time::Instant;

/// How far past the newest plot the stream is closed, ns (beyond any deletion rule).
pub const CLOSE_AFTER_NS: i64 = 3_600_000_000_000;

/// What a replay gives.
pub struct Replay {
    /// Every target update, the closing deletions last.
    pub targets: Vec<Target>,
    /// The intake's check, with its rejection counts.
    pub check: PlotCheck,
    /// Plots the check accepted (fed to the tracker).
    pub plots_fed: u64,
    /// Wall time of the `process_batch` calls alone, s.
    pub process_wall_s: f64,
}

/// Replays `plots` through `tracker` with the correction table `table` (see the module
/// documentation).
pub fn replay(tracker: &mut Tracker, plots: &[Plot], table: &CorrectionTable) -> Replay {
    let mut check = PlotCheck::new(tracker.radars().clone());
    let mut targets = Vec::new();
    let mut plots_fed = 0u64;
    let mut wall_s = 0.0;
    for p in plots {
        let accepted = check.accept(std::slice::from_ref(p));
        if accepted.is_empty() {
            continue;
        }
        plots_fed += accepted.len() as u64;
        let t0 = Instant::now();
        let out = tracker.process_batch(&accepted, table);
        wall_s += t0.elapsed().as_secs_f64();
        targets.extend(out);
    }
    if let Some(clock) = tracker.clock_utc_ns() {
        targets.extend(tracker.advance_to(clock.saturating_add(CLOSE_AFTER_NS)));
    }
    Replay {
        targets,
        check,
        plots_fed,
        process_wall_s: wall_s,
    }
}
