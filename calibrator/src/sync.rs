//! Synchronized samples: one aircraft seen by two or three radars at one instant
//! (docs/method.md, "What the source leaves open": "Same time" and "Same target").
//!
//! # Same target
//! A plot belongs to the aircraft of its Mode S address; without one, to the
//! aircraft of its discrete Mode 3/A code (the non-discrete codes 0000, 1200, 2000
//! and 7000 are shared by many aircraft and ignored; a code seen together with a
//! Mode S address is an alias of that address); without either, to the radar's own
//! track number if it has been associated before, and otherwise by a gate: the
//! aircraft whose other radars' plots, extrapolated to the plot's time, lie within
//! [`SyncConfig::association_gate_m`]. Two aircraft inside the gate make the plot
//! ambiguous: it is counted and not used. No aircraft inside it starts a new,
//! anonymous one.
//!
//! # Same time
//! Radars rotate independently, so a *reference plot* is chosen and the other
//! radars' plots are brought to its time:
//! - the reference plots of an aircraft are those of the radar with the **longest
//!   scan period** among the radars currently seeing it (ties: the lowest radar
//!   id); the faster radars are interpolated, over their shorter gaps. Each plot of
//!   the reference radar makes at most one sample, and no plot is the reference of
//!   one sample and an interpolated member of another, so samples do not reuse the
//!   same measurement as two independent ones;
//! - another radar's plot is interpolated between its two consecutive plots of the
//!   aircraft that bracket the reference time, **linearly in that radar's own local
//!   east-north-up frame** (each plot placed there from slant range, azimuth and the
//!   reported altitude; straight flight is a straight line there, up to the earth's
//!   curvature of the path, ~2 cm over a 4 s scan at 250 m/s), then turned back into
//!   that radar's slant range and azimuth. The radar's alignment error is a rotation
//!   about its own vertical, which commutes with interpolation in its own frame, so
//!   the interpolated azimuth carries exactly the radar's bias. Range and azimuth are
//!   never interpolated separately. Across a turn the chord is moved onto the arc by the
//!   acceleration of the radar's plots on both sides of the interval
//!   ([`interpolate_on_arc`], [`track_acceleration`]; the sample waits for those plots, at
//!   most two gaps), and the joint estimator takes the member's noise as the plots it shares
//!   with the aircraft's other samples allow ([`interpolation_variance_factor`]);
//! - the two plots may be at most [`SyncConfig::max_gap_scans`] scans of that
//!   radar apart; the sample waits for the radar's next plot at most that long and
//!   then goes ahead without it;
//! - a sample holds at most three radars (the method's rules know two and three):
//!   with more, the reference and the two members with the shortest interpolation
//!   gaps.
//!
//! Each sample also carries the aircraft's **velocity** (for the joint estimator's
//! time offsets), in ECEF: the least-squares slope of the reference radar's plots of the
//! aircraft around the reference plot, **without the reference plot itself**: up to two
//! before it and up to two after it (each consecutive gap within the maximum plus a scan:
//! a missed detection does not hurt a straight-line fit as it hurts an interpolation; one
//! side only when the track has no plot on the other), so that its noise is independent of the sample's
//! measurements. The slope of the plots the sample is made of would correlate the
//! time-offset column with the measurement noise and bias the time offsets by
//! ≈ σ_ρ²/(Δt v_r²) (20 ms for 70 m over a 10 s scan at 150 m/s radial speed); independent
//! noise only dilutes them, by var(v noise)/var(v) — and that is not small: a backward
//! difference of two plots at 100 km has a cross-range velocity noise of √2·140 m/4.5 s =
//! 44 m/s, which diluted the time offsets by 3–9 % (3–7 σ, measured on
//! scenarios/realistic.toml with only the time offsets on). The centred four-plot slope has
//! a twentieth of that variance (σ²/(10T²) against 2σ²/T²) and is the velocity *at* the
//! reference time (a turn's lag cancels to first order). The sample therefore waits for the
//! reference radar's next two plots too (at most two maximum gaps).
//!
//! # Plots off the aircraft's track
//! A radar's plot that is not where the radar's own last two plots of the aircraft put it
//! (linear prediction; horizontal distance beyond [`SyncConfig::track_gate_sigmas`] times
//! √(6 σ² + σ_m²), σ the larger of σ_ρ and r·σ_θ and σ_m = [`SyncConfig::manoeuvre_m`]) is
//! not used (counted `plots_off_track`): a reflection carries the aircraft's Mode S address
//! and Mode 3/A from 5–60° away, and a velocity or an interpolation through it is off by
//! kilometres. Two such plots in a row (from different scans) restart the radar's history
//! of the aircraft (a real jump). A second plot of one radar within half a scan of its last
//! one is not used either (`plots_same_scan`): a radar sees an aircraft once per scan.
//!
//! [`SyncMode::Simultaneous`] instead takes plots measured within a tolerance of
//! each other as they are, for scenarios whose radars see each aircraft at the same
//! instants, so the error interpolation adds can be measured against it.
//!
//! Input order: plots come in global measurement-time order (the calibrator role
//! orders them behind per-radar watermarks). The synchronizer's clock is the newest
//! measurement time it has seen; [`Synchronizer::advance_to`] moves it without a plot.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, VecDeque};

use boresight_geo::{polar_from_enu, Azimuth, Ecef, Enu};
use boresight_wire::{Plot, PlotFlags};
use serde::{Deserialize, Serialize};

use crate::config::{SyncConfig, SyncMode};
use crate::earth::SiteGeometry;

/// Which aircraft a plot belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum AircraftKey {
    ModeS(u32),
    Mode3A(u16),
    /// Associated by the gate; numbered in order of creation.
    Anonymous(u64),
}

/// One radar's measurement of the aircraft at the sample's time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleMeasurement {
    /// Dense radar index.
    pub radar_index: usize,
    /// Slant range, metres (interpolated or as measured).
    pub slant_range_m: f64,
    /// Azimuth as measured (biased), radians in [0, 2π).
    pub azimuth_rad: f64,
    /// True when interpolated between two plots.
    pub interpolated: bool,
    /// Time between the two interpolated plots, seconds (0 when not interpolated).
    pub gap_s: f64,
}

impl SampleMeasurement {
    pub fn azimuth(&self) -> Azimuth {
        Azimuth::from_radians(self.azimuth_rad)
    }
}

/// A synchronized sample: 2 or 3 radars' measurements of one aircraft at `t_ns`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The reference plot's measurement time, UTC ns.
    pub t_ns: i64,
    pub key: AircraftKey,
    /// The reference plot's reported altitude, metres above the ellipsoid.
    pub altitude_m: f64,
    /// The reference plot first, then the others.
    pub members: Vec<SampleMeasurement>,
    /// The aircraft's velocity, ECEF, m/s (module documentation); `None` without a plot pair.
    #[serde(default)]
    pub velocity_ecef_mps: Option<[f64; 3]>,
    /// The velocity's noise covariance in the reference radar's horizontal east-north frame,
    /// (ee, en, nn), m²/s² (from the plots' σ; the joint estimator removes its dilution).
    #[serde(default)]
    pub velocity_covariance_enu: Option<[f64; 3]>,
}

/// One plot of an aircraft as a radar's track history keeps it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPlot {
    pub t_ns: i64,
    pub slant_range_m: f64,
    pub azimuth_rad: f64,
    pub altitude_m: f64,
    /// The measured position in the radar's own east-north-up frame, metres.
    pub enu_m: [f64; 3],
}

impl TrackPlot {
    /// Places a measurement (slant range, azimuth, reported altitude) in the
    /// radar's own frame; `None` when the range cannot reach the altitude.
    pub fn from_measurement(
        site: &SiteGeometry,
        t_ns: i64,
        slant_range_m: f64,
        azimuth: Azimuth,
        altitude_m: f64,
    ) -> Option<Self> {
        let p = site
            .position_at_altitude(slant_range_m, azimuth, altitude_m)
            .ok()?;
        let e = site.enu_of(&p);
        Some(Self {
            t_ns,
            slant_range_m,
            azimuth_rad: azimuth.radians(),
            altitude_m,
            enu_m: [e.east_m, e.north_m, e.up_m],
        })
    }

    fn enu(&self) -> Enu {
        Enu {
            east_m: self.enu_m[0],
            north_m: self.enu_m[1],
            up_m: self.enu_m[2],
        }
    }

    fn ecef(&self, site: &SiteGeometry) -> Ecef {
        site.frame.ecef_from_enu(&self.enu())
    }
}

/// The distance from `pos` to the nearest of the positions the aircraft's radars' last
/// plots (linearly extrapolated, within their maximum gap) predict at `t_ns`, radar `skip`
/// left out; ∞ if none.
fn gate_distance_m(
    sites: &[SiteGeometry],
    cfg: &SyncConfig,
    track: &AircraftTrack,
    pos: &Ecef,
    t: i64,
    skip: Option<usize>,
) -> f64 {
    let mut best = f64::INFINITY;
    for (q, plots) in track.per_radar.iter().enumerate() {
        if skip == Some(q) {
            continue;
        }
        let (Some(last), Some(site)) = (plots.back(), sites.get(q)) else {
            continue;
        };
        if t - last.t_ns > max_gap_ns(site, cfg) {
            continue;
        }
        let mut enu = last.enu_m;
        if let Some(prev) = plots.len().checked_sub(2).map(|i| plots[i]) {
            if last.t_ns > prev.t_ns {
                let f = (t - last.t_ns) as f64 / (last.t_ns - prev.t_ns) as f64;
                for (k, v) in enu.iter_mut().enumerate() {
                    *v += f * (last.enu_m[k] - prev.enu_m[k]);
                }
            }
        }
        let predicted = site.frame.ecef_from_enu(&Enu {
            east_m: enu[0],
            north_m: enu[1],
            up_m: enu[2],
        });
        best = best.min(predicted.distance_m(pos));
    }
    best
}

/// A radar's measurement brought to another time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterpolatedMeasurement {
    pub slant_range_m: f64,
    pub azimuth: Azimuth,
}

/// The radar's measurement at `t_ns`, interpolated linearly between two of its
/// plots in its own east-north-up frame (exact for straight flight in that
/// frame). `None` unless `before.t_ns ≤ t_ns ≤ after.t_ns`.
pub fn interpolate(
    before: &TrackPlot,
    after: &TrackPlot,
    t_ns: i64,
) -> Option<InterpolatedMeasurement> {
    interpolate_on_arc(before, after, t_ns, None)
}

/// As [`interpolate`], along a curved path: with the aircraft's horizontal acceleration
/// `accel_mps2` (east, north, m/s², [`track_acceleration`]) the straight chord is moved by
/// the path's deviation from it,
///
///   p(t) = p₁ + α (p₂ − p₁) − a (t − t₁)(t₂ − t)/2,
///
/// exact for a constant acceleration and, for a constant-rate turn (|a| = v ω), to within
/// a's turn over the gap: the chord of a 3°/s turn at 200 m/s misses the arc by
/// v ω Δt²/8 = 10.5 m over 4 s, the arc by 0.5 m (`a_turn_is_interpolated_along_the_arc`,
/// tests/sync.rs). Without an acceleration, the chord.
pub fn interpolate_on_arc(
    before: &TrackPlot,
    after: &TrackPlot,
    t_ns: i64,
    accel_mps2: Option<[f64; 2]>,
) -> Option<InterpolatedMeasurement> {
    if !(before.t_ns <= t_ns && t_ns <= after.t_ns) {
        return None;
    }
    let span = (after.t_ns - before.t_ns) as f64;
    let alpha = if span > 0.0 {
        (t_ns - before.t_ns) as f64 / span
    } else {
        0.0
    };
    let lerp = |k: usize| before.enu_m[k] + alpha * (after.enu_m[k] - before.enu_m[k]);
    let (mut east, mut north) = (lerp(0), lerp(1));
    if let Some(a) = accel_mps2.filter(|a| a[0].is_finite() && a[1].is_finite()) {
        let k = 0.5 * ((t_ns - before.t_ns) as f64 * 1e-9) * ((after.t_ns - t_ns) as f64 * 1e-9);
        east -= a[0] * k;
        north -= a[1] * k;
    }
    let polar = polar_from_enu(&Enu {
        east_m: east,
        north_m: north,
        up_m: lerp(2),
    });
    Some(InterpolatedMeasurement {
        slant_range_m: polar.slant_range_m,
        azimuth: polar.azimuth,
    })
}

/// Plots of the interpolated radar the arc's acceleration is fitted to: up to this many on
/// each side of the interpolated interval (its two ends included), as many on each side, at
/// least [`ARC_PLOTS_MIN_SIDE`].
pub const ARC_PLOTS_SIDE: usize = 3;
pub const ARC_PLOTS_MIN_SIDE: usize = 2;

/// The horizontal acceleration (east, north, m/s²) of the least-squares quadratic through
/// `plots` (one radar's consecutive plots of one aircraft, in its frame, oldest first), or
/// `None` with fewer than three plots or a degenerate spread of times.
///
/// Why the plots on both sides of the interval, and this many: a fit's acceleration is the
/// path's at the plots' mean time; from plots before the interval only it lags, and in a turn
/// points elsewhere by ω times the lag (0.3 rad for five 4 s plots at 3°/s: a third of the
/// chord's error left). Centred on the interval there is no lag. The noise: the acceleration
/// of a quadratic through n plots T apart has σ_a² = 720 σ² / (T⁴ n (n² − 1)(n² − 4)) per axis
/// (σ the plot's position noise), and the correction shares the interval's two plots, so the
/// interpolated value's variance at mid-gap grows from the chord's 0.5 σ² by 28 % with four
/// plots and 7.5 % with six (about 4 % averaged over the interval). The acceleration is used
/// as it is, never through products of noisy fits (a turn rate times a velocity fitted to the
/// same plots has a mean error along the track, which the time offsets absorb: measured, 5 SE).
pub fn track_acceleration(plots: &[TrackPlot]) -> Option<[f64; 2]> {
    let n = plots.len();
    if n < 3 {
        return None;
    }
    let t0 = plots[n - 1].t_ns;
    let ts: Vec<f64> = plots.iter().map(|p| (p.t_ns - t0) as f64 * 1e-9).collect();
    let tm = ts.iter().sum::<f64>() / n as f64;
    // Normal equations of e(t) = c₀ + c₁ τ + c₂ τ², τ = t − t̄ (centred for conditioning).
    let mut m = [[0.0f64; 3]; 3];
    let mut rhs = [[0.0f64; 3]; 2];
    for (p, &t) in plots.iter().zip(&ts) {
        let tau = t - tm;
        let basis = [1.0, tau, tau * tau];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += basis[i] * basis[j];
            }
            for (axis, r) in rhs.iter_mut().enumerate() {
                r[i] += basis[i] * p.enu_m[axis];
            }
        }
    }
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(&m);
    // Scale-free test: the determinant against the product of the diagonal.
    if !(d.abs() > 1e-9 * m[0][0] * m[1][1] * m[2][2]) {
        return None;
    }
    // Cramer's rule for c₂: the third column replaced by the right-hand side.
    let accel = |r: &[f64; 3]| {
        let mut a = m;
        for i in 0..3 {
            a[i][2] = r[i];
        }
        2.0 * det(&a) / d
    };
    let out = [accel(&rhs[0]), accel(&rhs[1])];
    (out[0].is_finite() && out[1].is_finite()).then_some(out)
}

/// The noise variance of an interpolated measurement relative to the radar's σ², as the
/// joint estimator and its bound take it, with d = T_ref/Δt (T_ref the sample's reference
/// radar's scan period, Δt the interpolation's gap):
///
///   f = 2/3 + (2 − d)³/3 for 1 ≤ d ≤ 2,   2/3 for d ≥ 2,   1 for d ≤ 1 (and not interpolated).
///
/// Why not each sample's own (1 − α)² + α²: consecutive samples of an aircraft share the
/// interpolated radar's plots, so their noise is correlated, and what a slowly varying
/// parameter learns from them is what the plots hold, weighted as the interpolations weigh
/// them. Each plot enters the samples within a gap of it with the hat weight 1 − |t − tⱼ|/Δt;
/// with the samples' phase uniform, the variance of the mean of K samples is f σ²/K, f the
/// mean square of a plot's total weight over its mean (the two hats of neighbouring samples
/// overlap by (2 − d)³/6 when d < 2; beyond, the samples are independent and f is the mean of
/// (1 − α)² + α², 2/3). Measured (tests/joint.rs,
/// `interpolated_noise_variance_factor_matches_a_monte_carlo`, 4000 runs): 4 s plots to 5 s
/// samples 0.825 (f 0.807), to 4.5 s 0.910 (0.890), 3 s to 5 s 0.666 (0.679), where the
/// nominal σ² said 1: the fastest radar's σ was 10 % too large (NEES 0.66–0.71).
pub fn interpolation_variance_factor(member: &SampleMeasurement, reference_scan_s: f64) -> f64 {
    if !member.interpolated || !(reference_scan_s > 0.0) || !(member.gap_s > 0.0) {
        return 1.0;
    }
    let d = reference_scan_s / member.gap_s;
    if d <= 1.0 {
        1.0
    } else if d >= 2.0 {
        2.0 / 3.0
    } else {
        2.0 / 3.0 + (2.0 - d).powi(3) / 3.0
    }
}

/// Counters of the synchronizer.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SyncStats {
    /// Valid plots without a flight level: slant range cannot be reduced, not used.
    pub plots_without_altitude: u64,
    /// Plots whose slant range cannot reach the reported altitude.
    pub plots_unreachable: u64,
    /// Plots associated by the gate (no usable identity).
    pub plots_gated: u64,
    /// Plots with two aircraft inside the gate: not used.
    pub plots_ambiguous: u64,
    /// Measurements interpolated to a reference time.
    pub interpolations: u64,
    /// Of the interpolations, those along the arc of the radar's plots on both sides
    /// ([`interpolate_on_arc`]); the others are chords.
    #[serde(default)]
    pub interpolations_on_arc: u64,
    /// Measurements taken as they are (same time as the reference).
    pub simultaneous: u64,
    /// A radar's next plot came more than the maximum gap after its previous one.
    pub gaps_too_long: u64,
    /// A radar the sample waited for sent no plot of the aircraft in time.
    pub waits_expired: u64,
    /// Reference plots no other radar could be synchronized with.
    pub references_without_partner: u64,
    pub samples_two_radars: u64,
    pub samples_three_radars: u64,
    /// Aircraft forgotten after a long silence.
    pub aircraft_purged: u64,
    /// Plots off the aircraft's track in that radar (module documentation): not used.
    #[serde(default)]
    pub plots_off_track: u64,
    /// A radar's second plot of an aircraft within half a scan: not used.
    #[serde(default)]
    pub plots_same_scan: u64,
    /// A Mode 3/A code (without Mode S) seen far from the recent aircraft of that code: two
    /// aircraft share it; not used.
    #[serde(default)]
    pub plots_code_conflict: u64,
    /// Samples without a velocity (no plot of the reference radar on one side in time).
    #[serde(default)]
    pub samples_without_velocity: u64,
}

/// A reference plot waiting for the other radars' next plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Pending {
    t_ns: i64,
    reference: SampleMeasurement,
    altitude_m: f64,
    waiting: Vec<usize>,
    collected: Vec<SampleMeasurement>,
    deadline_ns: i64,
    /// The velocity of the aircraft, ECEF: the backward slope of the reference radar's plots
    /// before the reference plot, replaced by the centred fit once a plot after it came.
    #[serde(default)]
    velocity_ecef_mps: Option<[f64; 3]>,
    #[serde(default)]
    velocity_covariance_enu: Option<[f64; 3]>,
    /// The reference radar's plots around the reference plot the velocity is fitted to
    /// (module documentation): those before it, then those after it as they come.
    #[serde(default)]
    velocity_plots: Vec<TrackPlot>,
    /// How many of `velocity_plots` are after the reference plot.
    #[serde(default)]
    velocity_after: u8,
    /// The interpolated members' arcs waiting for plots after their intervals.
    #[serde(default)]
    arcs: Vec<ArcWait>,
}

/// An interpolated member of a waiting sample whose arc ([`interpolate_on_arc`]) waits for
/// the interpolated radar's plots after the interval: its plots so far, oldest first.
///
/// The plots are a fixed array, not a `Vec`: one of these is made for every interpolated
/// member, and its allocation was a measurable part of the calibrator's CPU (callgrind,
/// docs/accuracy.md). Persisted as before (`ArcWaitRecord`: the plots as a sequence).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "ArcWaitRecord", try_from = "ArcWaitRecord")]
struct ArcWait {
    radar_index: usize,
    /// How many of `plots` are before the interval (the last of them its start).
    before_count: u8,
    /// `plots[..len]` are the arc's.
    plots: [TrackPlot; ARC_PLOTS_MAX],
    len: u8,
    /// No further plot can join (a gap, or enough of them).
    closed: bool,
}

/// Most plots an arc holds: [`PLOTS_KEPT`] before the interval, [`ARC_PLOTS_SIDE`] after.
const ARC_PLOTS_MAX: usize = PLOTS_KEPT + ARC_PLOTS_SIDE;

const NO_PLOT: TrackPlot = TrackPlot {
    t_ns: 0,
    slant_range_m: 0.0,
    azimuth_rad: 0.0,
    altitude_m: 0.0,
    enu_m: [0.0; 3],
};

/// [`ArcWait`] as it is persisted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ArcWaitRecord {
    radar_index: usize,
    before_count: u8,
    plots: Vec<TrackPlot>,
    closed: bool,
}

impl From<ArcWait> for ArcWaitRecord {
    fn from(a: ArcWait) -> Self {
        Self {
            radar_index: a.radar_index,
            before_count: a.before_count,
            plots: a.plots().to_vec(),
            closed: a.closed,
        }
    }
}

impl TryFrom<ArcWaitRecord> for ArcWait {
    type Error = String;

    fn try_from(r: ArcWaitRecord) -> Result<Self, Self::Error> {
        if r.plots.len() > ARC_PLOTS_MAX || usize::from(r.before_count) > r.plots.len() {
            return Err(format!(
                "a waiting arc holds {} plots, {} before its interval (at most {ARC_PLOTS_MAX})",
                r.plots.len(),
                r.before_count
            ));
        }
        let mut a = ArcWait {
            radar_index: r.radar_index,
            before_count: r.before_count,
            plots: [NO_PLOT; ARC_PLOTS_MAX],
            len: 0,
            closed: r.closed,
        };
        for p in r.plots {
            a.push(p);
        }
        Ok(a)
    }
}

impl ArcWait {
    fn plots(&self) -> &[TrackPlot] {
        &self.plots[..usize::from(self.len)]
    }

    /// Appends a plot; a full arc is closed instead (it cannot be: after [`ARC_PLOTS_SIDE`]
    /// plots after the interval the arc closes).
    fn push(&mut self, p: TrackPlot) {
        match self.plots.get_mut(usize::from(self.len)) {
            Some(slot) => {
                *slot = p;
                self.len += 1;
            }
            None => self.closed = true,
        }
    }

    fn after_count(&self) -> usize {
        usize::from(self.len) - usize::from(self.before_count)
    }

    /// The interval's acceleration, when enough plots on each side came: fitted to as many on
    /// each side (an unequal count puts the fit's mean time, where its acceleration is the
    /// path's, off the interval: half a scan, 0.1 rad of a 3°/s turn, a fifth of the chord's
    /// error left).
    fn acceleration(&self) -> Option<[f64; 2]> {
        let before = usize::from(self.before_count);
        let side = before.min(self.after_count());
        (side >= ARC_PLOTS_MIN_SIDE)
            .then(|| track_acceleration(&self.plots()[before - side..before + side]))
            .flatten()
    }
}

/// Plots of the reference radar after the reference plot its velocity waits for.
const VELOCITY_PLOTS_AFTER: u8 = 2;

impl Pending {
    /// Waiting neither for another radar nor for the reference radar's next plots.
    fn complete(&self) -> bool {
        self.waiting.is_empty()
            && self.velocity_after >= VELOCITY_PLOTS_AFTER
            && self.arcs.iter().all(|a| a.closed)
    }
}

/// The least-squares slope of `plots` (the reference radar's, in its frame) in ECEF, m/s;
/// `None` with fewer than two plots. Centred when there are plots on both sides of the
/// sample; one-sided (more noise, a lag in a turn) only when the track has none on one side.
///
/// Also the slope's noise covariance in the radar's horizontal (ee, en, nn), from each plot's
/// σ: Σ_v = Σᵢ (tᵢ − t̄)² Σᵢ / (Σᵢ (tᵢ − t̄)²)², Σᵢ the plot's horizontal covariance (ground
/// range σ_ρ·ρ/g, cross range g·σ_θ).
fn fitted_velocity(site: &SiteGeometry, plots: &[TrackPlot]) -> Option<([f64; 3], [f64; 3])> {
    if plots.len() < 2 {
        return None;
    }
    let t_ns = plots[0].t_ns;
    let n = plots.len() as f64;
    let tm = plots
        .iter()
        .map(|p| (p.t_ns - t_ns) as f64 * 1e-9)
        .sum::<f64>()
        / n;
    let mut sxx = 0.0;
    let mut sxy = [0.0; 3];
    let mut mean = [0.0; 3];
    for p in plots {
        for (m, e) in mean.iter_mut().zip(p.enu_m) {
            *m += e / n;
        }
    }
    for p in plots {
        let dt = (p.t_ns - t_ns) as f64 * 1e-9 - tm;
        sxx += dt * dt;
        for j in 0..3 {
            sxy[j] += dt * (p.enu_m[j] - mean[j]);
        }
    }
    if !(sxx > 0.0) {
        return None;
    }
    let mut cov = [0.0; 3];
    for p in plots {
        let dt = (p.t_ns - t_ns) as f64 * 1e-9 - tm;
        let (e, nn) = (p.enu_m[0], p.enu_m[1]);
        let g = e.hypot(nn).max(1.0);
        let s_along = site.sigma_range_m * p.slant_range_m.max(g) / g;
        let s_cross = g * site.sigma_azimuth_rad;
        let (ue, un) = (e / g, nn / g);
        let (a2, c2) = (s_along * s_along, s_cross * s_cross);
        let w = dt * dt / (sxx * sxx);
        cov[0] += w * (a2 * ue * ue + c2 * un * un);
        cov[1] += w * (a2 - c2) * ue * un;
        cov[2] += w * (a2 * un * un + c2 * ue * ue);
    }
    let r = site.frame.rotation();
    let mut v = [0.0; 3];
    for (j, row) in r.iter().enumerate() {
        let vj = sxy[j] / sxx;
        for k in 0..3 {
            v[k] += vj * row[k];
        }
    }
    (v.iter().chain(&cov).all(|x| x.is_finite())).then_some((v, cov))
}

/// What the synchronizer keeps of one aircraft.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct AircraftTrack {
    /// Per radar index, the last [`PLOTS_KEPT`] plots, oldest first (the last two predict
    /// the next; all of them begin an arc, [`ArcWait`]).
    per_radar: Vec<VecDeque<TrackPlot>>,
    pending: Vec<Pending>,
    last_seen_ns: i64,
    /// Reference points of used samples (t, ECEF), oldest first: the track history M1 predicts from.
    references: VecDeque<(i64, [f64; 3])>,
    /// Per radar index, plots in a row found off the track (module documentation).
    #[serde(default)]
    off_track: Vec<u8>,
}

impl AircraftTrack {
    fn new(radars: usize) -> Self {
        Self {
            per_radar: vec![VecDeque::new(); radars],
            pending: Vec::new(),
            last_seen_ns: 0,
            references: VecDeque::new(),
            off_track: vec![0; radars],
        }
    }
}

/// Mode 3/A codes shared by many aircraft (conspicuity / VFR / not assigned).
const NON_DISCRETE_3A: [u16; 4] = [0o0000, 0o1200, 0o2000, 0o7000];
const PLOTS_KEPT: usize = ARC_PLOTS_SIDE;
/// Plots of the reference radar before the reference plot its velocity is fitted to.
const VELOCITY_PLOTS_BEFORE: usize = 2;

/// Forms synchronized samples from plots (see the module documentation).
/// Serialisable: it is part of the calibrator's persisted state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Synchronizer {
    #[serde(with = "map_as_pairs")]
    aircraft: BTreeMap<AircraftKey, AircraftTrack>,
    /// Mode 3/A code → Mode S address seen together with it.
    mode3a_alias: BTreeMap<u16, u32>,
    #[serde(with = "map_as_pairs")]
    track_numbers: BTreeMap<(usize, u16), AircraftKey>,
    next_anonymous: u64,
    now_ns: i64,
    pub stats: SyncStats,
    /// Its `deadlines`: (deadline, aircraft) of waiting samples, earliest first: every waiting sample has an
    /// entry at or before its deadline (entries of finished samples are skipped), so
    /// `expire` visits only the aircraft with something due, not all of them at every plot
    /// (at 10,000 aircraft the full scan was most of the calibrator's 130 µs per plot).
    /// Rebuilt from `aircraft` after a restore.
    #[serde(skip)]
    index: SyncIndex,
}

/// What the synchronizer derives from its state to avoid scanning every aircraft; not part
/// of the state (never persisted, ignored by equality).
#[derive(Debug, Clone, Default)]
struct SyncIndex {
    deadlines: BinaryHeap<Reverse<(i64, AircraftKey)>>,
    deadlines_built: bool,
    /// Measurement time of the last purge: silent aircraft are looked for once a second
    /// (they are kept for at least a minute), not at every plot.
    last_purge_ns: Option<i64>,
}

impl PartialEq for SyncIndex {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// How often (measurement time) `purge` looks for silent aircraft.
const PURGE_PERIOD_NS: i64 = 1_000_000_000;

fn max_gap_ns(site: &SiteGeometry, cfg: &SyncConfig) -> i64 {
    (cfg.max_gap_scans * site.scan_period_s * 1e9).round() as i64
}

impl Synchronizer {
    pub fn new() -> Self {
        Self::default()
    }

    /// The newest measurement time seen, UTC ns.
    pub fn now_ns(&self) -> i64 {
        self.now_ns
    }

    /// True when every aircraft keeps one history per radar and every index is in
    /// range (a restored state is checked before use).
    pub fn is_consistent(&self, radars: usize) -> bool {
        self.aircraft.values().all(|t| {
            t.per_radar.len() == radars
                && t.pending.iter().all(|p| {
                    p.reference.radar_index < radars
                        && p.waiting.iter().all(|&r| r < radars)
                        && p.collected.iter().all(|c| c.radar_index < radars)
                })
        }) && self.track_numbers.keys().all(|&(r, _)| r < radars)
    }

    /// Takes one valid plot of radar `radar` (dense index into `sites`) and returns
    /// the samples that are complete now, ordered by (time, aircraft).
    pub fn push(
        &mut self,
        sites: &[SiteGeometry],
        cfg: &SyncConfig,
        radar: usize,
        plot: &Plot,
    ) -> Vec<Sample> {
        let mut out = Vec::new();
        let t = plot.measured_utc_ns;
        self.now_ns = self.now_ns.max(t);
        if let Some(site) = sites.get(radar) {
            match plot.altitude_m() {
                None => self.stats.plots_without_altitude += 1,
                Some(alt) => {
                    let az = Azimuth::from_radians(plot.azimuth_rad);
                    match TrackPlot::from_measurement(site, t, plot.slant_range_m, az, alt) {
                        None => self.stats.plots_unreachable += 1,
                        Some(tp) => {
                            if let Some(key) = self.associate(sites, cfg, radar, plot, &tp) {
                                self.add_plot(sites, cfg, key, radar, tp, &mut out);
                                self.queue_deadline(key);
                            }
                        }
                    }
                }
            }
        }
        self.expire(&mut out);
        self.purge(sites, cfg);
        out.sort_by_key(|s| (s.t_ns, s.key));
        out
    }

    /// Moves the clock to `t_ns` (a watermark: nothing older will come) and returns
    /// the samples whose wait has expired.
    pub fn advance_to(
        &mut self,
        sites: &[SiteGeometry],
        cfg: &SyncConfig,
        t_ns: i64,
    ) -> Vec<Sample> {
        let mut out = Vec::new();
        self.now_ns = self.now_ns.max(t_ns);
        self.expire(&mut out);
        self.purge(sites, cfg);
        out.sort_by_key(|s| (s.t_ns, s.key));
        out
    }

    /// Completes every waiting sample with what it has (end of stream).
    pub fn flush(&mut self) -> Vec<Sample> {
        let mut out = Vec::new();
        for (&key, track) in self.aircraft.iter_mut() {
            for p in std::mem::take(&mut track.pending) {
                self.stats.waits_expired += p.waiting.len() as u64;
                finish(&mut self.stats, key, p, &mut out);
            }
        }
        out.sort_by_key(|s| (s.t_ns, s.key));
        out
    }

    /// The position the aircraft's track history predicts at `t_ns` (M1): linear
    /// extrapolation of its last two reference points, or the last one alone; none
    /// when the newest is older than `max_age_ns`.
    pub fn predict_reference(&self, key: AircraftKey, t_ns: i64, max_age_ns: i64) -> Option<Ecef> {
        let refs = &self.aircraft.get(&key)?.references;
        let &(t1, p1) = refs.back()?;
        if t_ns - t1 > max_age_ns {
            return None;
        }
        let p = match refs.len() {
            n if n >= 2 => {
                let (t0, p0) = refs[n - 2];
                let f = if t1 > t0 {
                    (t_ns - t1) as f64 / (t1 - t0) as f64
                } else {
                    0.0
                };
                [
                    p1[0] + f * (p1[0] - p0[0]),
                    p1[1] + f * (p1[1] - p0[1]),
                    p1[2] + f * (p1[2] - p0[2]),
                ]
            }
            _ => p1,
        };
        Some(Ecef {
            x_m: p[0],
            y_m: p[1],
            z_m: p[2],
        })
    }

    /// Remembers a decided reference point of a used sample (the track history).
    pub fn record_reference(&mut self, key: AircraftKey, t_ns: i64, q: &Ecef) {
        if let Some(track) = self.aircraft.get_mut(&key) {
            track.references.push_back((t_ns, [q.x_m, q.y_m, q.z_m]));
            while track.references.len() > 2 {
                track.references.pop_front();
            }
        }
    }

    /// "Same target" (module documentation). `None`: ambiguous, not used.
    fn associate(
        &mut self,
        sites: &[SiteGeometry],
        cfg: &SyncConfig,
        radar: usize,
        plot: &Plot,
        tp: &TrackPlot,
    ) -> Option<AircraftKey> {
        let code = (plot.has(PlotFlags::MODE_3A_VALID) && !NON_DISCRETE_3A.contains(&plot.mode_3a))
            .then_some(plot.mode_3a);
        if plot.has(PlotFlags::MODE_S_VALID) {
            if let Some(code) = code {
                self.mode3a_alias.insert(code, plot.mode_s_address);
            }
            return Some(AircraftKey::ModeS(plot.mode_s_address));
        }
        if let Some(code) = code {
            // A code is not unique (reused, or set wrong): it names the aircraft only where
            // that aircraft is (within the association gate of its prediction).
            let near = |key: AircraftKey| {
                self.aircraft.get(&key).is_some_and(|track| {
                    gate_distance_m(sites, cfg, track, &tp.ecef(&sites[radar]), tp.t_ns, None)
                        <= cfg.association_gate_m
                })
            };
            if let Some(&addr) = self.mode3a_alias.get(&code) {
                if near(AircraftKey::ModeS(addr)) {
                    return Some(AircraftKey::ModeS(addr));
                }
            }
            let key = AircraftKey::Mode3A(code);
            let recent = self.aircraft.get(&key).is_some_and(|track| {
                track.per_radar.iter().enumerate().any(|(q, plots)| {
                    plots
                        .back()
                        .is_some_and(|l| tp.t_ns - l.t_ns <= max_gap_ns(&sites[q], cfg))
                })
            });
            if recent && !near(key) {
                // Two aircraft with one code: neither is used while both are seen.
                self.stats.plots_code_conflict += 1;
                return None;
            }
            return Some(key);
        }
        let track_number = plot
            .has(PlotFlags::TRACK_NUMBER_VALID)
            .then_some((radar, plot.track_number));
        if let Some(tn) = track_number {
            if let Some(&key) = self.track_numbers.get(&tn) {
                if self.aircraft.contains_key(&key) {
                    return Some(key);
                }
            }
        }
        self.stats.plots_gated += 1;
        let site = &sites[radar];
        let pos = tp.ecef(site);
        let t = tp.t_ns;
        let mut inside = Vec::new();
        for (&key, track) in &self.aircraft {
            // This radar saw that aircraft in this scan already: it is another one.
            let half_scan = (0.5 * site.scan_period_s * 1e9) as i64;
            if track.per_radar[radar]
                .back()
                .is_some_and(|last| t - last.t_ns < half_scan)
            {
                continue;
            }
            if gate_distance_m(sites, cfg, track, &pos, t, None) <= cfg.association_gate_m {
                inside.push(key);
            }
        }
        let key = match inside.as_slice() {
            [] => {
                self.next_anonymous += 1;
                AircraftKey::Anonymous(self.next_anonymous)
            }
            [key] => *key,
            _ => {
                self.stats.plots_ambiguous += 1;
                return None;
            }
        };
        if let Some(tn) = track_number {
            self.track_numbers.insert(tn, key);
        }
        Some(key)
    }

    fn add_plot(
        &mut self,
        sites: &[SiteGeometry],
        cfg: &SyncConfig,
        key: AircraftKey,
        radar: usize,
        tp: TrackPlot,
        out: &mut Vec<Sample>,
    ) {
        let n = sites.len();
        let track = self
            .aircraft
            .entry(key)
            .or_insert_with(|| AircraftTrack::new(n));
        track.last_seen_ns = track.last_seen_ns.max(tp.t_ns);
        let direct = SampleMeasurement {
            radar_index: radar,
            slant_range_m: tp.slant_range_m,
            azimuth_rad: tp.azimuth_rad,
            interpolated: false,
            gap_s: 0.0,
        };
        let stats = &mut self.stats;
        let gap = max_gap_ns(&sites[radar], cfg);
        // The velocity's plots may be a missed detection apart (a straight-line fit is not
        // hurt by it as an interpolation is).
        let velocity_gap = gap + (sites[radar].scan_period_s * 1e9).round() as i64;
        if track.off_track.len() != n {
            track.off_track = vec![0; n];
        }
        let mut check = off_track(&sites[radar], cfg, &track.per_radar[radar], &tp);
        if check == TrackCheck::Untested {
            // The radar's own plots cannot say (a new track, a gap): the other radars' can.
            // Their plots carry their alignment errors, hence the association gate.
            let d = gate_distance_m(
                sites,
                cfg,
                track,
                &tp.ecef(&sites[radar]),
                tp.t_ns,
                Some(radar),
            );
            if d.is_finite() && d > cfg.association_gate_m {
                check = TrackCheck::OffTrack;
            }
        }
        match check {
            TrackCheck::SameScan => {
                stats.plots_same_scan += 1;
                return;
            }
            TrackCheck::OffTrack if track.off_track[radar] == 0 => {
                stats.plots_off_track += 1;
                track.off_track[radar] = 1;
                return;
            }
            // The second in a row: the aircraft is there; its history restarts.
            TrackCheck::OffTrack => {
                stats.plots_off_track += 1;
                track.per_radar[radar].clear();
                track.off_track[radar] = 0;
            }
            TrackCheck::OnTrack | TrackCheck::Untested => track.off_track[radar] = 0,
        }
        // The radar's plots before this one (chained within the gap): the velocity's, should
        // this plot be a reference.
        let history = &track.per_radar[radar];
        let mut velocity_before: Vec<TrackPlot> = Vec::with_capacity(VELOCITY_PLOTS_BEFORE);
        let mut next_t = tp.t_ns;
        for p in history.iter().rev() {
            if next_t - p.t_ns > velocity_gap
                || p.t_ns >= next_t
                || velocity_before.len() >= VELOCITY_PLOTS_BEFORE
            {
                break;
            }
            velocity_before.insert(0, *p);
            next_t = p.t_ns;
        }
        let backward = backward_velocity(&sites[radar], &velocity_before);
        // This plot continues the velocity of the samples this radar is the reference of.
        for p in track.pending.iter_mut() {
            if p.reference.radar_index != radar
                || p.velocity_after >= VELOCITY_PLOTS_AFTER
                || tp.t_ns <= p.t_ns
            {
                continue;
            }
            let last_t = p
                .velocity_plots
                .last()
                .map_or(p.t_ns, |l| l.t_ns.max(p.t_ns));
            if tp.t_ns - last_t <= velocity_gap {
                p.velocity_plots.push(tp);
                p.velocity_after += 1;
                if let Some((v, c)) = fitted_velocity(&sites[radar], &p.velocity_plots) {
                    p.velocity_ecef_mps = Some(v);
                    p.velocity_covariance_enu = Some(c);
                }
            } else {
                p.velocity_after = VELOCITY_PLOTS_AFTER;
            }
        }
        // This plot continues the arcs of the samples this radar was interpolated in.
        for p in track.pending.iter_mut() {
            for arc in p
                .arcs
                .iter_mut()
                .filter(|a| a.radar_index == radar && !a.closed)
            {
                let last = arc.plots().last().map_or(i64::MIN, |l| l.t_ns);
                if tp.t_ns > last && tp.t_ns - last <= gap {
                    arc.push(tp);
                    arc.closed |= arc.after_count() >= ARC_PLOTS_SIDE;
                } else {
                    arc.closed = true;
                }
            }
        }
        match cfg.mode {
            SyncMode::Interpolate => {
                let prev = track.per_radar[radar].back().copied();
                for p in track.pending.iter_mut() {
                    let Some(pos) = p.waiting.iter().position(|&r| r == radar) else {
                        continue;
                    };
                    if tp.t_ns < p.t_ns {
                        continue;
                    }
                    p.waiting.remove(pos);
                    if tp.t_ns == p.t_ns {
                        stats.simultaneous += 1;
                        p.collected.push(direct);
                        continue;
                    }
                    match prev.filter(|q| q.t_ns <= p.t_ns && tp.t_ns - q.t_ns <= gap) {
                        Some(before) => {
                            if before.t_ns <= p.t_ns && p.t_ns <= tp.t_ns {
                                stats.interpolations += 1;
                                // The chord or the arc, once the plots after it came
                                // (`finish`): not computed here, the arc replaces the chord
                                // in most samples.
                                let mut arc = ArcWait {
                                    radar_index: radar,
                                    before_count: 0,
                                    plots: [NO_PLOT; ARC_PLOTS_MAX],
                                    len: 0,
                                    closed: false,
                                };
                                // The radar's plots before the interval, newest first, then
                                // turned oldest first.
                                let history = &track.per_radar[radar];
                                for q in history.iter().rev() {
                                    let next = arc.plots().last().map_or(tp.t_ns, |l| l.t_ns);
                                    if usize::from(arc.len) >= ARC_PLOTS_SIDE
                                        || q.t_ns >= next
                                        || next - q.t_ns > gap
                                    {
                                        break;
                                    }
                                    arc.push(*q);
                                }
                                arc.plots[..usize::from(arc.len)].reverse();
                                arc.before_count = arc.len;
                                arc.push(tp);
                                arc.closed = usize::from(arc.before_count) < ARC_PLOTS_MIN_SIDE;
                                if !arc.closed {
                                    // The arc waits for the radar's next plots, a gap each.
                                    p.deadline_ns = p
                                        .deadline_ns
                                        .max(tp.t_ns + (ARC_PLOTS_SIDE as i64 - 1) * gap);
                                }
                                p.arcs.push(arc);
                                p.collected.push(SampleMeasurement {
                                    radar_index: radar,
                                    // Filled in by `finish` from the arc's plots.
                                    slant_range_m: 0.0,
                                    azimuth_rad: 0.0,
                                    interpolated: true,
                                    gap_s: (tp.t_ns - before.t_ns) as f64 * 1e-9,
                                });
                            }
                        }
                        None => stats.gaps_too_long += 1,
                    }
                }
                push_plot(&mut track.per_radar[radar], tp);
                // The radars seeing the aircraft now, and the reference among them.
                let active: Vec<usize> = (0..n)
                    .filter(|&r| {
                        track.per_radar[r]
                            .back()
                            .is_some_and(|last| tp.t_ns - last.t_ns <= max_gap_ns(&sites[r], cfg))
                    })
                    .collect();
                let reference = active.iter().copied().fold(radar, |best, r| {
                    if sites[r].scan_period_s > sites[best].scan_period_s
                        || (sites[r].scan_period_s == sites[best].scan_period_s && r < best)
                    {
                        r
                    } else {
                        best
                    }
                });
                if reference == radar {
                    let mut waiting = Vec::new();
                    let mut collected = Vec::new();
                    let mut deadline = tp.t_ns;
                    for &r in active.iter().filter(|&&r| r != radar) {
                        let Some(last) = track.per_radar[r].back() else {
                            continue;
                        };
                        if last.t_ns == tp.t_ns {
                            stats.simultaneous += 1;
                            collected.push(SampleMeasurement {
                                radar_index: r,
                                slant_range_m: last.slant_range_m,
                                azimuth_rad: last.azimuth_rad,
                                interpolated: false,
                                gap_s: 0.0,
                            });
                        } else {
                            waiting.push(r);
                            deadline = deadline.max(tp.t_ns + max_gap_ns(&sites[r], cfg));
                        }
                    }
                    if waiting.is_empty() && collected.is_empty() {
                        stats.references_without_partner += 1;
                    } else {
                        // The reference radar's next plots, for the velocity.
                        deadline =
                            deadline.max(tp.t_ns + i64::from(VELOCITY_PLOTS_AFTER) * velocity_gap);
                        track.pending.push(Pending {
                            t_ns: tp.t_ns,
                            reference: direct,
                            altitude_m: tp.altitude_m,
                            waiting,
                            collected,
                            deadline_ns: deadline,
                            // Until a plot after it comes: the backward slope.
                            velocity_ecef_mps: backward.map(|b| b.0),
                            velocity_covariance_enu: backward.map(|b| b.1),
                            velocity_plots: velocity_before,
                            velocity_after: 0,
                            arcs: Vec::new(),
                        });
                    }
                }
            }
            SyncMode::Simultaneous { tolerance_ns } => {
                let joined = track.pending.iter_mut().find(|p| {
                    (tp.t_ns - p.t_ns).abs() <= tolerance_ns
                        && p.reference.radar_index != radar
                        && !p.collected.iter().any(|c| c.radar_index == radar)
                });
                match joined {
                    Some(p) => {
                        stats.simultaneous += 1;
                        p.collected.push(direct);
                        p.waiting.retain(|&r| r != radar);
                    }
                    None => track.pending.push(Pending {
                        t_ns: tp.t_ns,
                        reference: direct,
                        altitude_m: tp.altitude_m,
                        waiting: (0..n).filter(|&r| r != radar).collect(),
                        collected: Vec::new(),
                        deadline_ns: tp.t_ns.saturating_add(tolerance_ns),
                        // Simultaneous samples do not wait for later plots: the velocity is
                        // the backward slope.
                        velocity_ecef_mps: backward.map(|b| b.0),
                        velocity_covariance_enu: backward.map(|b| b.1),
                        velocity_plots: velocity_before,
                        velocity_after: VELOCITY_PLOTS_AFTER,
                        arcs: Vec::new(),
                    }),
                }
                push_plot(&mut track.per_radar[radar], tp);
            }
        }
        // Samples that have heard from every radar they waited for.
        let (ready, still): (Vec<Pending>, Vec<Pending>) = std::mem::take(&mut track.pending)
            .into_iter()
            .partition(Pending::complete);
        track.pending = still;
        for p in ready {
            finish(stats, key, p, out);
        }
    }

    /// Queues the earliest deadline of `key`'s waiting samples (see `deadlines`).
    fn queue_deadline(&mut self, key: AircraftKey) {
        if let Some(d) = self
            .aircraft
            .get(&key)
            .and_then(|t| t.pending.iter().map(|p| p.deadline_ns).min())
        {
            self.index.deadlines.push(Reverse((d, key)));
        }
    }

    /// Samples whose wait is over (their deadline is behind the clock).
    fn expire(&mut self, out: &mut Vec<Sample>) {
        if !self.index.deadlines_built {
            let keys: Vec<AircraftKey> = self.aircraft.keys().copied().collect();
            self.index.deadlines.clear();
            for key in keys {
                self.queue_deadline(key);
            }
            self.index.deadlines_built = true;
        }
        let now = self.now_ns;
        while let Some(&Reverse((due, key))) = self.index.deadlines.peek() {
            if due >= now {
                break;
            }
            self.index.deadlines.pop();
            let Some(track) = self.aircraft.get_mut(&key) else {
                continue;
            };
            if track.pending.iter().all(|p| p.deadline_ns >= now) {
                continue;
            }
            let (done, still): (Vec<Pending>, Vec<Pending>) = std::mem::take(&mut track.pending)
                .into_iter()
                .partition(|p| p.deadline_ns < now);
            track.pending = still;
            for p in done {
                self.stats.waits_expired += p.waiting.len() as u64;
                finish(&mut self.stats, key, p, out);
            }
            // The samples still waiting keep an entry.
            self.queue_deadline(key);
        }
    }

    /// Forgets aircraft silent for three maximum gaps (at least a minute).
    fn purge(&mut self, sites: &[SiteGeometry], cfg: &SyncConfig) {
        if self
            .index
            .last_purge_ns
            .is_some_and(|t| self.now_ns >= t && self.now_ns - t < PURGE_PERIOD_NS)
        {
            return;
        }
        self.index.last_purge_ns = Some(self.now_ns);
        let longest = sites.iter().map(|s| max_gap_ns(s, cfg)).max().unwrap_or(0);
        let after = (3 * longest).max(60_000_000_000);
        let now = self.now_ns;
        let before = self.aircraft.len();
        self.aircraft
            .retain(|_, t| !t.pending.is_empty() || now - t.last_seen_ns <= after);
        let purged = before - self.aircraft.len();
        if purged > 0 {
            self.stats.aircraft_purged += purged as u64;
            let aircraft = &self.aircraft;
            self.track_numbers.retain(|_, k| aircraft.contains_key(k));
            self.mode3a_alias
                .retain(|_, a| aircraft.contains_key(&AircraftKey::ModeS(*a)));
        }
    }
}

fn push_plot(plots: &mut VecDeque<TrackPlot>, tp: TrackPlot) {
    plots.push_back(tp);
    while plots.len() > PLOTS_KEPT {
        plots.pop_front();
    }
}

/// Turns a finished wait into a sample (reference first, at most two others).
fn finish(stats: &mut SyncStats, key: AircraftKey, mut p: Pending, out: &mut Vec<Sample>) {
    if p.collected.is_empty() {
        stats.references_without_partner += 1;
        return;
    }
    let velocity = p.velocity_ecef_mps;
    if velocity.is_none() {
        stats.samples_without_velocity += 1;
    }
    // The interpolated members: along their arcs where the plots on both sides came, else the
    // chord (a state persisted before the arcs has its chords in `collected` already).
    for arc in &p.arcs {
        let accel = arc.acceleration();
        let b = usize::from(arc.before_count);
        let plots = arc.plots();
        let (Some(before), Some(after)) =
            (b.checked_sub(1).and_then(|i| plots.get(i)), plots.get(b))
        else {
            continue;
        };
        let Some(m) = interpolate_on_arc(before, after, p.t_ns, accel) else {
            continue;
        };
        if let Some(c) = p
            .collected
            .iter_mut()
            .find(|c| c.radar_index == arc.radar_index && c.interpolated)
        {
            c.slant_range_m = m.slant_range_m;
            c.azimuth_rad = m.azimuth.radians();
            if accel.is_some() {
                stats.interpolations_on_arc += 1;
            }
        }
    }
    p.collected.sort_by(|a, b| {
        a.gap_s
            .total_cmp(&b.gap_s)
            .then(a.radar_index.cmp(&b.radar_index))
    });
    p.collected.truncate(2);
    let mut members = vec![p.reference];
    members.extend(p.collected);
    if members.len() == 2 {
        stats.samples_two_radars += 1;
    } else {
        stats.samples_three_radars += 1;
    }
    out.push(Sample {
        t_ns: p.t_ns,
        key,
        altitude_m: p.altitude_m,
        members,
        velocity_ecef_mps: velocity,
        velocity_covariance_enu: p.velocity_covariance_enu.filter(|_| velocity.is_some()),
    });
}

/// The slope of the last two of `plots` (all before the sample: no plot after it came),
/// ECEF, m/s.
fn backward_velocity(site: &SiteGeometry, plots: &[TrackPlot]) -> Option<([f64; 3], [f64; 3])> {
    let [.., a, b] = plots else { return None };
    fitted_velocity(site, &[*a, *b])
}

/// Why a plot is not on the aircraft's track in its radar (module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TrackCheck {
    SameScan,
    OffTrack,
    OnTrack,
    /// The radar's own history cannot predict the plot (fewer than two plots, or too old).
    Untested,
}

/// Checks `tp` against the radar's last plots of the aircraft.
fn off_track(
    site: &SiteGeometry,
    cfg: &SyncConfig,
    history: &VecDeque<TrackPlot>,
    tp: &TrackPlot,
) -> TrackCheck {
    let Some(last) = history.back() else {
        return TrackCheck::Untested;
    };
    let half_scan = (0.5 * site.scan_period_s * 1e9) as i64;
    if tp.t_ns - last.t_ns < half_scan {
        return TrackCheck::SameScan;
    }
    let gap = max_gap_ns(site, cfg);
    let n = history.len();
    if n < 2 {
        return TrackCheck::Untested;
    }
    let (a, b) = (history[n - 2], history[n - 1]);
    // Across a missed detection too (as the velocity's plots): a plot after a gap is where
    // a reflection most often gets in unchecked, and one in the history bends the
    // velocities and interpolations around it.
    let scan_ns = site.scan_period_s * 1e9;
    let reach = gap + scan_ns.round() as i64;
    if !(b.t_ns > a.t_ns && b.t_ns - a.t_ns <= reach && tp.t_ns - b.t_ns <= reach) {
        return TrackCheck::Untested;
    }
    let f = (tp.t_ns - b.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
    // A manoeuvre's displacement from the straight line grows with the square of the time.
    let manoeuvre_m = cfg.manoeuvre_m * ((tp.t_ns - b.t_ns) as f64 / scan_ns).max(1.0).powi(2);
    let de = b.enu_m[0] + f * (b.enu_m[0] - a.enu_m[0]) - tp.enu_m[0];
    let dn = b.enu_m[1] + f * (b.enu_m[1] - a.enu_m[1]) - tp.enu_m[1];
    let ground_m = tp.enu_m[0].hypot(tp.enu_m[1]);
    let sigma = site.sigma_range_m.max(ground_m * site.sigma_azimuth_rad);
    // Prediction from two plots at f ≈ 1: (1+f)²σ² + f²σ², plus the plot's own σ².
    let var = ((1.0 + f) * (1.0 + f) + f * f + 1.0) * sigma * sigma + manoeuvre_m * manoeuvre_m;
    let limit = cfg.track_gate_sigmas * var.sqrt();
    if de.hypot(dn) > limit {
        TrackCheck::OffTrack
    } else {
        TrackCheck::OnTrack
    }
}

/// Serialises a map whose keys are not strings (JSON object keys must be) as a
/// sequence of (key, value) pairs, in key order.
pub(crate) mod map_as_pairs {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::collections::BTreeMap;

    pub fn serialize<S: Serializer, K: Serialize, V: Serialize>(
        map: &BTreeMap<K, V>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        s.collect_seq(map.iter())
    }

    pub fn deserialize<'de, D, K, V>(d: D) -> Result<BTreeMap<K, V>, D::Error>
    where
        D: Deserializer<'de>,
        K: Deserialize<'de> + Ord,
        V: Deserialize<'de>,
    {
        Ok(Vec::<(K, V)>::deserialize(d)?.into_iter().collect())
    }
}
