//! The `Initiator` role: new tentative tracks from plots no track took, and their
//! confirmation: by M of N ([`MofN`]), or by the sequential track score ([`SprtConfirmer`]).

use crate::score::{ScoreThresholds, TrackScore};
use crate::types::{GaussianState, ImmState, Measurement, MODES};
use nalgebra::{Matrix4, Vector4};

/// The role: the first state of a track started from one unassociated plot.
pub trait Initiator {
    fn initiate(&self, m: &Measurement) -> ImmState;
}

/// Single-point initiation: x₀ = (z, 0, 0), P₀ = diag(R, σ_v² I₂). The velocity is unknown, so
/// its prior σ_v spans the speeds of aircraft (≈ 200 m/s); the second plot fixes it. With the
/// associator's ln |S| term such a vague track never outbids an established one. Every motion
/// model starts from this Gaussian, with the given model probabilities (the stationary ones of
/// the IMM's switching chain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinglePointInitiator {
    pub initial_velocity_sigma_mps: f64,
    pub probabilities: [f64; MODES],
}

impl SinglePointInitiator {
    pub fn initiate_gaussian(&self, m: &Measurement) -> GaussianState {
        let mut p = Matrix4::zeros();
        p.fixed_view_mut::<2, 2>(0, 0).copy_from(&m.r);
        let vv = self.initial_velocity_sigma_mps.powi(2);
        p[(2, 2)] = vv;
        p[(3, 3)] = vv;
        GaussianState {
            x: Vector4::new(m.z[0], m.z[1], 0.0, 0.0),
            p,
            t_utc_ns: m.t_utc_ns,
        }
    }
}

impl Initiator for SinglePointInitiator {
    fn initiate(&self, m: &Measurement) -> ImmState {
        ImmState::uniform(self.initiate_gaussian(m), self.probabilities)
    }
}

/// M-of-N confirmation: a tentative track's life is cut into N slots of one scan period (of the
/// radar whose plot started it, so a track seen by a single slow radar can still confirm); it
/// is confirmed once M slots hold at least one associated plot, and fails (is deleted) if
/// that has not happened by the end of slot N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MofN {
    pub m: u32,
    pub n: u32,
}

/// The M-of-N bookkeeping of one track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Confirmation {
    start_utc_ns: i64,
    slot_ns: i64,
    /// Bit k: slot k holds a plot (N ≤ 64).
    hits: u64,
}

impl Confirmation {
    /// Starts with the initiating plot in slot 0.
    pub fn new(start_utc_ns: i64, slot_ns: i64) -> Self {
        Self {
            start_utc_ns,
            slot_ns: slot_ns.max(1),
            hits: 1,
        }
    }

    /// Records an associated plot's time.
    pub fn record(&mut self, t_utc_ns: i64, rule: MofN) {
        let slot = (t_utc_ns.saturating_sub(self.start_utc_ns)).max(0) / self.slot_ns;
        if slot < i64::from(rule.n) {
            self.hits |= 1 << slot;
        }
    }

    pub fn slots_hit(&self) -> u32 {
        self.hits.count_ones()
    }

    pub fn is_confirmed(&self, rule: MofN) -> bool {
        self.slots_hit() >= rule.m
    }

    /// After this time an unconfirmed track has failed.
    /// When the track started, and the slot length.
    pub fn start_utc_ns(&self) -> i64 {
        self.start_utc_ns
    }
    pub fn slot_ns(&self) -> i64 {
        self.slot_ns
    }

    pub fn deadline_utc_ns(&self, rule: MofN) -> i64 {
        self.start_utc_ns
            .saturating_add(self.slot_ns.saturating_mul(i64::from(rule.n)))
    }
}

/// Confirmation by the sequential score (Wald's SPRT, [`crate::score`]): a tentative track is
/// confirmed when L ≥ T₂ = ln((1 − β)/α), fails when L ≤ T₁ = ln(β/(1 − α)) (the deleter's
/// part, [`crate::deleter::ScoreDeleter`]), and is dropped when it has done neither by
/// `max_tentative_scans` scans of the radar that started it (a track hovering between the
/// thresholds on plots of little evidence).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SprtConfirmer {
    pub thresholds: ScoreThresholds,
    pub max_tentative_scans: u32,
}

impl SprtConfirmer {
    pub fn is_confirmed(&self, score: &TrackScore) -> bool {
        score.llr() >= self.thresholds.confirm
    }

    /// When a tentative track started at `start_utc_ns` by a radar of scan `slot_ns` is dropped.
    pub fn deadline_utc_ns(&self, start_utc_ns: i64, slot_ns: i64) -> i64 {
        start_utc_ns.saturating_add(slot_ns.saturating_mul(i64::from(self.max_tentative_scans)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::PlotOrigin;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn a_single_plot_starts_a_track_at_rest_with_a_wide_velocity_prior() {
        let m = Measurement {
            z: Vector2::new(1.0, 2.0),
            r: Matrix2::new(100.0, 10.0, 10.0, 400.0),
            t_utc_ns: 42,
            origin: PlotOrigin {
                radar_id: 1,
                radar_index: 0,
                sequence: 1,
                published_mono_ns: 0,
                truth_id: 0,
                mode_s_address: None,
                altitude_m: None,
                ..Default::default()
            },
        };
        let imm = SinglePointInitiator {
            initial_velocity_sigma_mps: 200.0,
            probabilities: [0.75, 0.125, 0.125],
        }
        .initiate(&m);
        assert_eq!(imm.probabilities, [0.75, 0.125, 0.125]);
        let s = imm.modes[1];
        assert_eq!(imm.modes[0], s);
        assert_eq!(s.x, Vector4::new(1.0, 2.0, 0.0, 0.0));
        assert_eq!(s.p[(0, 1)], 10.0);
        assert_eq!(s.p[(2, 2)], 40000.0);
        assert_eq!(s.p[(0, 2)], 0.0);
        assert_eq!(s.t_utc_ns, 42);
    }

    #[test]
    fn two_of_three_slots_confirm_and_several_plots_in_one_slot_count_once() {
        let rule = MofN { m: 2, n: 3 };
        let mut c = Confirmation::new(0, 4_000);
        c.record(1_000, rule);
        c.record(3_999, rule);
        assert!(!c.is_confirmed(rule), "three plots, one slot");
        c.record(8_500, rule);
        assert!(c.is_confirmed(rule));
        let mut late = Confirmation::new(0, 4_000);
        late.record(12_000, rule); // slot 3 is beyond N
        assert!(!late.is_confirmed(rule));
        assert_eq!(late.deadline_utc_ns(rule), 12_000);
    }
}
