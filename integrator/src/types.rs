//! Data types shared by the tracking roles (kept apart from the algorithms, as in Stone Soup's
//! `types/`).

use boresight_wire::RadarId;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};

/// Nanoseconds to seconds, as the filters use them.
pub(crate) fn dt_s(to_utc_ns: i64, from_utc_ns: i64) -> f64 {
    // Both times are validated positive, so the difference cannot overflow; saturate anyway.
    to_utc_ns.saturating_sub(from_utc_ns) as f64 * 1e-9
}

/// A Gaussian estimate of the constant-velocity state x = (x, y, vx, vy) in the system plane
/// (metres, metres per second) at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianState {
    /// Mean (x_m, y_m, vx_mps, vy_mps).
    pub x: Vector4<f64>,
    /// Covariance (m², m²/s, m²/s²).
    pub p: Matrix4<f64>,
    /// Time of validity, UTC ns.
    pub t_utc_ns: i64,
}

impl GaussianState {
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x[0], self.x[1])
    }
    pub fn velocity(&self) -> Vector2<f64> {
        Vector2::new(self.x[2], self.x[3])
    }
    pub fn speed_mps(&self) -> f64 {
        self.x[2].hypot(self.x[3])
    }
    /// True when mean and covariance are finite (a filter that diverged is dropped, not published).
    pub fn is_finite(&self) -> bool {
        self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite())
    }
}

/// Number of motion models of the interacting multiple model filter ([`crate::predictor::ImmPredictor`]):
/// 0 = quiet (straight flight), 1 = turning left, 2 = turning right.
pub const MODES: usize = 3;

/// A track's state for the interacting multiple model filter: one Gaussian per motion model
/// (all valid at the same instant) and the probability of each model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImmState {
    pub modes: [GaussianState; MODES],
    /// Model probabilities μ, summing to 1.
    pub probabilities: [f64; MODES],
}

impl ImmState {
    /// Every model starts from the same Gaussian.
    pub fn uniform(g: GaussianState, probabilities: [f64; MODES]) -> Self {
        Self {
            modes: [g; MODES],
            probabilities,
        }
    }

    pub fn t_utc_ns(&self) -> i64 {
        self.modes[0].t_utc_ns
    }

    /// The moment-matched single Gaussian of the mixture:
    /// x = Σ μⱼ xⱼ, P = Σ μⱼ (Pⱼ + (xⱼ − x)(xⱼ − x)ᵀ).
    pub fn combined(&self) -> GaussianState {
        let mut x = Vector4::zeros();
        for (g, mu) in self.modes.iter().zip(self.probabilities) {
            x += g.x * mu;
        }
        let mut p = Matrix4::zeros();
        for (g, mu) in self.modes.iter().zip(self.probabilities) {
            let d = g.x - x;
            p += (g.p + d * d.transpose()) * mu;
        }
        GaussianState {
            x,
            p: (p + p.transpose()) * 0.5,
            t_utc_ns: self.t_utc_ns(),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.modes.iter().all(|g| g.is_finite()) && self.probabilities.iter().all(|p| p.is_finite())
    }

    /// The largest speed of any model: the combined predicted position cannot move faster
    /// (mixing keeps the combined position, and each model moves at its mixed speed, a convex
    /// combination of the models' velocities). The spatial index relies on this bound.
    pub fn max_speed_mps(&self) -> f64 {
        self.modes.iter().map(|g| g.speed_mps()).fold(0.0, f64::max)
    }
}

/// A plot's polar measurement after the corrector: what the measurement model needs to place
/// it again at another height ([`crate::measurement`], a plot without a flight level placed at
/// its track's altitude).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlotPolar {
    pub slant_range_m: f64,
    pub azimuth_rad: f64,
    pub bias_sigma_rad: f64,
    pub range_bias_sigma_m: f64,
}

impl PlotPolar {
    /// The plot as the measurement model takes it, measured at `t_utc_ns`, to be placed at a
    /// given geometric height: nothing more to correct or convert.
    pub fn at_given_height(&self, t_utc_ns: i64) -> crate::corrector::CorrectedPlot {
        crate::corrector::CorrectedPlot {
            slant_range_m: self.slant_range_m,
            azimuth: boresight_geo::Azimuth::from_radians(self.azimuth_rad),
            t_utc_ns,
            bias_sigma_rad: self.bias_sigma_rad,
            range_bias_sigma_m: self.range_bias_sigma_m,
            applied: crate::corrector::AppliedCorrection::None,
            atmosphere: None,
        }
    }
}

/// Where a measurement came from: what the published [`Target`](boresight_wire::Target)
/// repeats about its newest plot, and its codes (association aids, [`crate::identity`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlotOrigin {
    pub radar_id: RadarId,
    /// Dense index of the radar in the sorted radar set (bit of `Target::radar_mask`).
    pub radar_index: usize,
    pub sequence: u64,
    pub published_mono_ns: u64,
    /// Simulator truth id, copied to `Target::newest_plot_truth_id` for the evaluator only.
    pub truth_id: u64,
    /// Mode S address and Mode 3/A code when the plot carried them.
    pub mode_s_address: Option<u32>,
    pub mode_3a: Option<u16>,
    /// Reported altitude (from the flight level: pressure altitude), metres.
    pub altitude_m: Option<f64>,
    /// The geometric height above the ellipsoid the plot was placed at, when it had a flight
    /// level (its pressure altitude converted, [`crate::measurement`]), metres.
    pub height_m: Option<f64>,
    /// The corrected polar measurement.
    pub polar: PlotPolar,
    /// What the plot reported, passed on in the target's CAT062 I062/245, 290 and 340 only.
    pub report: PlotReport,
}

/// A plot's report as the radar sent it (the published target's measured information,
/// identification and update ages); never used for association or fusion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlotReport {
    /// Slant range and azimuth before any correction, m and rad.
    pub measured_slant_range_m: f64,
    pub measured_azimuth_rad: f64,
    /// Flight level, 1/4 FL.
    pub flight_level_qfl: Option<i16>,
    /// Aircraft identification, ASCII (I048/240).
    pub callsign: Option<[u8; 8]>,
    /// SAC × 256 + SIC as received.
    pub data_source: Option<u16>,
    /// Primary, secondary (SSR or Mode S) and Mode S detection.
    pub psr: bool,
    pub ssr: bool,
    pub mode_s: bool,
    pub simulated: bool,
}

impl PlotReport {
    /// The plot's report ([`boresight_wire::Plot`] → what its target repeats).
    pub fn of(plot: &boresight_wire::Plot) -> Self {
        use boresight_wire::PlotFlags as F;
        let ssr = plot.has(F::SSR);
        Self {
            measured_slant_range_m: boresight_wire::correction::measured_slant_range_m(plot),
            measured_azimuth_rad: boresight_wire::correction::measured_azimuth_rad(plot),
            flight_level_qfl: plot
                .has(F::FLIGHT_LEVEL_VALID)
                .then_some(plot.flight_level_qfl),
            callsign: plot.has(F::CALLSIGN_VALID).then_some(plot.callsign),
            data_source: plot.has(F::DATA_SOURCE_VALID).then_some(plot.data_source),
            psr: plot.has(F::PSR),
            ssr,
            // A Mode S detection: a secondary one that carried the aircraft address.
            mode_s: ssr && plot.has(F::MODE_S_VALID),
            simulated: plot.has(F::SIMULATED),
        }
    }
}

/// One plot as a position measurement in the system plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Position (x_m, y_m) in the system plane.
    pub z: Vector2<f64>,
    /// Its covariance R_xy, m² (see [`crate::measurement`]).
    pub r: Matrix2<f64>,
    /// Measurement time, UTC ns.
    pub t_utc_ns: i64,
    pub origin: PlotOrigin,
}
