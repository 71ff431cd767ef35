//! A tiny deterministic plot generator for the calibrator's tests (the real
//! simulator lives elsewhere). Radars stand on the WGS-84 earth, aircraft fly at
//! constant geodetic height on straight lines (optionally turning) of the origin's
//! tangent plane, radars rotate independently (or, in the simultaneous mode, all
//! measure at the same instants), and measurements follow the calibrator's model:
//! slant range and azimuth in the site's ENU frame, plus the injected azimuth bias
//! and Gaussian noise.
//!
//! Deliberately not the product's simulator (`boresight-simulator`): these tests
//! need constructed cases it does not make, and the calibrator depends on no
//! simulator. Noise can be switched off (the engine must then reproduce the
//! injected biases exactly), all radars can measure at the same instants (the
//! synchronization is then trivially exact), a bias can drift, the altitude is
//! exactly the reported flight level, and every radar sees down to its horizon
//! (no cone of silence) with `p_detect` 1 by default.
#![allow(dead_code)]

use boresight_calibrator::CalibratorConfig;
use boresight_geo::{Ecef, Enu, Geodetic, LocalFrame};
use boresight_wire::plot::FT_M;
use boresight_wire::{Plot, PlotFlags, RadarSite, SystemOrigin};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const T0_NS: i64 = 1_700_000_000_000_000_000;
pub const ORIGIN: SystemOrigin = SystemOrigin {
    lat_deg: 52.0,
    lon_deg: 5.0,
    alt_m: 0.0,
};

#[derive(Debug, Clone)]
pub struct RadarSpec {
    pub id: u16,
    /// East, north of the origin, metres; height above the ellipsoid.
    pub position_m: [f64; 3],
    pub scan_period_s: f64,
    pub start_azimuth_rad: f64,
    pub sigma_range_m: f64,
    pub sigma_azimuth_rad: f64,
    /// measured − true, radians; `drift_rad_per_s` added per second.
    pub bias_rad: f64,
    pub drift_rad_per_s: f64,
    pub max_range_m: f64,
}

#[derive(Debug, Clone)]
pub struct AircraftSpec {
    /// East, north in the origin's tangent plane at t = 0, metres.
    pub start_m: [f64; 2],
    pub velocity_mps: [f64; 2],
    /// Turn rate (rad/s, positive clockwise), 0 for straight flight.
    pub turn_rate_rad_s: f64,
    /// Flight level in quarter FL (the altitude is exactly that).
    pub flight_level_qfl: i16,
    pub mode_s: Option<u32>,
    pub mode_3a: Option<u16>,
}

#[derive(Debug, Clone)]
pub struct Scenario {
    pub radars: Vec<RadarSpec>,
    pub aircraft: Vec<AircraftSpec>,
    pub duration_s: f64,
    /// Some(period): every radar measures every aircraft at the same instants.
    pub simultaneous_period_s: Option<f64>,
    pub noise: bool,
    pub p_detect: f64,
}

pub fn radar(id: u16, e_km: f64, n_km: f64, period: f64, bias_deg: f64) -> RadarSpec {
    RadarSpec {
        id,
        position_m: [e_km * 1e3, n_km * 1e3, 30.0],
        scan_period_s: period,
        start_azimuth_rad: f64::from(id) * 1.3,
        sigma_range_m: 50.0,
        sigma_azimuth_rad: 0.08_f64.to_radians(),
        bias_rad: bias_deg.to_radians(),
        drift_rad_per_s: 0.0,
        max_range_m: 250e3,
    }
}

impl Scenario {
    /// Three radars in a triangle (120 km baseline), random straight traffic.
    pub fn triangle(seed: u64, aircraft: usize, duration_s: f64) -> Self {
        let radars = vec![
            radar(1, 0.0, 0.0, 4.0, 0.30),
            radar(2, 120.0, 0.0, 5.0, -0.20),
            radar(3, 60.0, 100.0, 4.5, 0.15),
        ];
        Self {
            radars,
            aircraft: random_traffic(seed, aircraft, [60e3, 35e3], 70e3),
            duration_s,
            simultaneous_period_s: None,
            noise: true,
            p_detect: 1.0,
        }
    }

    /// Two radars 100 km apart.
    pub fn pair(seed: u64, aircraft: usize, duration_s: f64) -> Self {
        let radars = vec![
            radar(1, 0.0, 0.0, 4.0, 0.30),
            radar(2, 100.0, 0.0, 5.0, -0.20),
        ];
        Self {
            radars,
            aircraft: random_traffic(seed, aircraft, [50e3, 40e3], 60e3),
            duration_s,
            simultaneous_period_s: None,
            noise: true,
            p_detect: 1.0,
        }
    }

    /// Two radars 150 km apart, aircraft crossing the baseline north–south.
    pub fn baseline_crossing(seed: u64, aircraft: usize, duration_s: f64) -> Self {
        let radars = vec![
            radar(1, 0.0, 0.0, 4.0, 0.30),
            radar(2, 150.0, 0.0, 5.0, -0.20),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let aircraft = (0..aircraft)
            .map(|i| {
                let e = 20e3 + 110e3 * rng.random::<f64>();
                let speed = 150.0 + 100.0 * rng.random::<f64>();
                let south = rng.random::<bool>();
                let n0 = if south { 40e3 } else { -40e3 } * (0.5 + rng.random::<f64>());
                let heading = if south { std::f64::consts::PI } else { 0.0 }
                    + 0.3 * (rng.random::<f64>() - 0.5);
                AircraftSpec {
                    start_m: [e, n0],
                    velocity_mps: [speed * heading.sin(), speed * heading.cos()],
                    turn_rate_rad_s: 0.0,
                    flight_level_qfl: 4 * rng.random_range(150..400),
                    mode_s: Some(0x500000 + i as u32),
                    mode_3a: None,
                }
            })
            .collect();
        Self {
            radars,
            aircraft,
            duration_s,
            simultaneous_period_s: None,
            noise: true,
            p_detect: 1.0,
        }
    }

    pub fn sites(&self) -> Vec<RadarSite> {
        let frame = origin_frame();
        self.radars
            .iter()
            .map(|r| {
                let g = site_geodetic(&frame, r);
                RadarSite {
                    id: r.id,
                    name: format!("R{}", r.id),
                    lat_deg: g.lat_deg(),
                    lon_deg: g.lon_deg(),
                    alt_m: g.alt_m,
                    sigma_range_m: r.sigma_range_m,
                    sigma_azimuth_rad: r.sigma_azimuth_rad,
                    scan_period_s: r.scan_period_s,
                    max_range_m: r.max_range_m,
                }
            })
            .collect()
    }

    /// The true corrections (−bias) at time `t_s`, by radar in id order.
    pub fn true_corrections(&self, t_s: f64) -> Vec<f64> {
        let mut r: Vec<&RadarSpec> = self.radars.iter().collect();
        r.sort_by_key(|r| r.id);
        r.iter()
            .map(|r| -(r.bias_rad + r.drift_rad_per_s * t_s))
            .collect()
    }

    /// All plots, in global measurement-time order (ties by radar id).
    pub fn plots(&self, seed: u64) -> Vec<Plot> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x005e_ed0f_b0e5);
        let frame = origin_frame();
        let mut all: Vec<Plot> = Vec::new();
        for r in &self.radars {
            let site_g = site_geodetic(&frame, r);
            let site = LocalFrame::new(site_g);
            let mut plots: Vec<Plot> = Vec::new();
            for (ai, ac) in self.aircraft.iter().enumerate() {
                for t_ns in self.measurement_times(r, &site, ac) {
                    let t_s = (t_ns - T0_NS) as f64 * 1e-9;
                    let p = position(ac, t_s);
                    let polar = site.polar_of(&p);
                    if polar.slant_range_m > r.max_range_m || polar.elevation_rad < 0.0 {
                        continue;
                    }
                    if self.p_detect < 1.0 && rng.random::<f64>() > self.p_detect {
                        continue;
                    }
                    let (nr, na) = if self.noise {
                        (
                            Normal::new(0.0, r.sigma_range_m).unwrap().sample(&mut rng),
                            Normal::new(0.0, r.sigma_azimuth_rad)
                                .unwrap()
                                .sample(&mut rng),
                        )
                    } else {
                        (0.0, 0.0)
                    };
                    let bias = r.bias_rad + r.drift_rad_per_s * t_s;
                    let az =
                        boresight_geo::Azimuth::from_radians(polar.azimuth.radians() + bias + na);
                    let mut flags =
                        PlotFlags::FLIGHT_LEVEL_VALID | PlotFlags::SIMULATED | PlotFlags::SSR;
                    if ac.mode_s.is_some() {
                        flags |= PlotFlags::MODE_S_VALID;
                    }
                    if ac.mode_3a.is_some() {
                        flags |= PlotFlags::MODE_3A_VALID;
                    }
                    plots.push(Plot {
                        measured_utc_ns: t_ns,
                        slant_range_m: polar.slant_range_m + nr,
                        azimuth_rad: az.radians(),
                        radar_id: r.id,
                        flight_level_qfl: ac.flight_level_qfl,
                        mode_s_address: ac.mode_s.unwrap_or(0),
                        mode_3a: ac.mode_3a.unwrap_or(0),
                        truth_id: ai as u64 + 1,
                        flags,
                        ..Plot::default()
                    });
                }
            }
            plots.sort_by_key(|p| p.measured_utc_ns);
            for (k, p) in plots.iter_mut().enumerate() {
                p.sequence = k as u64 + 1;
            }
            all.extend(plots);
        }
        all.sort_by_key(|p| (p.measured_utc_ns, p.radar_id));
        all
    }

    fn measurement_times(&self, r: &RadarSpec, site: &LocalFrame, ac: &AircraftSpec) -> Vec<i64> {
        let mut out = Vec::new();
        if let Some(period) = self.simultaneous_period_s {
            let mut k = 0;
            loop {
                let t = 0.5 + k as f64 * period;
                if t > self.duration_s {
                    break;
                }
                out.push(T0_NS + (t * 1e9).round() as i64);
                k += 1;
            }
            return out;
        }
        let tau = std::f64::consts::TAU;
        let scans = (self.duration_s / r.scan_period_s).floor() as i64;
        for k in 0..scans {
            // The beam sweeps φ(t) = φ₀ + 2π t / T; find when it crosses the target.
            let mut t = k as f64 * r.scan_period_s;
            for _ in 0..5 {
                let az = site.polar_of(&position(ac, t)).azimuth.radians();
                let frac = (az - r.start_azimuth_rad).rem_euclid(tau) / tau;
                t = (k as f64 + frac) * r.scan_period_s;
            }
            if t <= self.duration_s {
                out.push(T0_NS + (t * 1e9).round() as i64);
            }
        }
        out.sort();
        out.dedup();
        out
    }
}

pub fn origin_frame() -> LocalFrame {
    LocalFrame::new(Geodetic::from_degrees(
        ORIGIN.lat_deg,
        ORIGIN.lon_deg,
        ORIGIN.alt_m,
    ))
}

fn site_geodetic(frame: &LocalFrame, r: &RadarSpec) -> Geodetic {
    let mut g = frame.geodetic_from_enu(&Enu {
        east_m: r.position_m[0],
        north_m: r.position_m[1],
        up_m: 0.0,
    });
    g.alt_m = r.position_m[2];
    g
}

pub fn altitude_m(qfl: i16) -> f64 {
    f64::from(qfl) * 25.0 * FT_M
}

/// The aircraft's true position at `t_s`.
pub fn position(ac: &AircraftSpec, t_s: f64) -> Ecef {
    let (e, n) = if ac.turn_rate_rad_s == 0.0 {
        (
            ac.start_m[0] + ac.velocity_mps[0] * t_s,
            ac.start_m[1] + ac.velocity_mps[1] * t_s,
        )
    } else {
        // Constant-rate turn: heading ψ(t) = ψ₀ + ω t (clockwise), speed constant.
        let v = ac.velocity_mps[0].hypot(ac.velocity_mps[1]);
        let psi0 = ac.velocity_mps[0].atan2(ac.velocity_mps[1]);
        let w = ac.turn_rate_rad_s;
        let psi = psi0 + w * t_s;
        (
            ac.start_m[0] + v / w * (psi0.cos() - psi.cos()),
            ac.start_m[1] + v / w * (psi.sin() - psi0.sin()),
        )
    };
    let g = origin_frame().geodetic_from_enu(&Enu {
        east_m: e,
        north_m: n,
        up_m: 0.0,
    });
    Geodetic {
        alt_m: altitude_m(ac.flight_level_qfl),
        ..g
    }
    .to_ecef()
}

/// Straight-line traffic through a disc, seeded.
pub fn random_traffic(
    seed: u64,
    count: usize,
    centre: [f64; 2],
    radius_m: f64,
) -> Vec<AircraftSpec> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|i| {
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            let d = radius_m * rng.random::<f64>().sqrt();
            let heading = rng.random::<f64>() * std::f64::consts::TAU;
            let speed = 150.0 + 100.0 * rng.random::<f64>();
            AircraftSpec {
                start_m: [centre[0] + d * a.sin(), centre[1] + d * a.cos()],
                velocity_mps: [speed * heading.sin(), speed * heading.cos()],
                turn_rate_rad_s: 0.0,
                flight_level_qfl: 4 * rng.random_range(150..400),
                mode_s: Some(0x400000 + i as u32),
                mode_3a: Some(0o1000 + i as u16),
            }
        })
        .collect()
}

/// The product's configuration with the weighted estimator selected: these tests are of the
/// azimuth-only estimators (the product's default is `joint`; tests/joint*.rs test that).
pub fn config() -> CalibratorConfig {
    CalibratorConfig {
        estimator: boresight_calibrator::EstimatorKind::Weighted,
        ..CalibratorConfig::default()
    }
}
