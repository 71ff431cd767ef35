//! The engine with `estimator = joint` on plots of radars with range offsets, range gains and
//! time-stamp offsets, aircraft at pressure altitudes in a non-standard atmosphere: the joint
//! estimator recovers every parameter where the azimuth-only estimator is many σ off.

mod common;

use boresight_calibrator::atmosphere::Atmosphere;
use boresight_calibrator::{Calibrator, CalibratorConfig, EstimatorKind, JointState};
use boresight_geo::{Azimuth, Geodetic, LocalFrame};
use boresight_wire::{Plot, PlotFlags, RadarSite};
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A radar with the errors real radars have besides the azimuth bias.
#[derive(Debug, Clone)]
struct RealRadar {
    spec: RadarSpec,
    range_offset_m: f64,
    range_gain_ppm: f64,
    /// Plot time stamp − true measurement time, seconds.
    time_offset_s: f64,
}

struct World {
    radars: Vec<RealRadar>,
    aircraft: Vec<AircraftSpec>,
    duration_s: f64,
    /// The true atmosphere (the aircraft fly at their flight level's pressure level in it).
    atmosphere: Atmosphere,
    noise: bool,
}

impl World {
    fn triangle(
        seed: u64,
        aircraft: usize,
        duration_s: f64,
        atmosphere: Atmosphere,
        noise: bool,
    ) -> Self {
        let real = |spec: RadarSpec, off: f64, tau: f64| RealRadar {
            spec,
            range_offset_m: off,
            range_gain_ppm: 0.0,
            time_offset_s: tau,
        };
        let radars = vec![
            real(radar(1, 0.0, 0.0, 4.0, 0.10), 60.0, 0.06),
            real(radar(2, 120.0, 0.0, 5.0, -0.08), -45.0, -0.04),
            real(radar(3, 60.0, 100.0, 4.5, 0.05), 30.0, 0.09),
        ];
        Self {
            radars,
            aircraft: random_traffic(seed, aircraft, [60e3, 35e3], 70e3),
            duration_s,
            atmosphere,
            noise,
        }
    }

    /// The same radars, the traffic on an airway: headings 75°–105° (real traffic has a few
    /// dominant directions, so the cross-range motion a time offset turns into an azimuth
    /// error does not average out as it does over random headings).
    fn airway(
        seed: u64,
        aircraft: usize,
        duration_s: f64,
        atmosphere: Atmosphere,
        noise: bool,
    ) -> Self {
        let mut w = Self::triangle(seed, aircraft, duration_s, atmosphere, noise);
        for (k, ac) in w.aircraft.iter_mut().enumerate() {
            let speed = ac.velocity_mps[0].hypot(ac.velocity_mps[1]);
            let heading = (75.0 + 30.0 * (k as f64 + 0.5) / aircraft as f64).to_radians();
            ac.velocity_mps = [speed * heading.sin(), speed * heading.cos()];
            // Enter from the west so that the aircraft cross the coverage.
            ac.start_m[0] -= 0.5 * speed * duration_s * heading.sin() * 0.5;
        }
        w
    }

    fn sites(&self) -> Vec<RadarSite> {
        Scenario {
            radars: self.radars.iter().map(|r| r.spec.clone()).collect(),
            aircraft: vec![],
            duration_s: 0.0,
            simultaneous_period_s: None,
            noise: false,
            p_detect: 1.0,
        }
        .sites()
    }

    /// The aircraft's true position: on its track at its pressure level's geometric height.
    fn position(&self, ac: &AircraftSpec, t_s: f64) -> boresight_geo::Ecef {
        let g = position(ac, t_s).to_geodetic();
        Geodetic {
            alt_m: self
                .atmosphere
                .height_above_ellipsoid_m(altitude_m(ac.flight_level_qfl)),
            ..g
        }
        .to_ecef()
    }

    /// All plots in global time-stamp order.
    fn plots(&self, seed: u64) -> Vec<Plot> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sites = self.sites();
        let mut all = Vec::new();
        for (r, site) in self.radars.iter().zip(&sites) {
            let s = &r.spec;
            let local = LocalFrame::new(Geodetic::from_degrees(
                site.lat_deg,
                site.lon_deg,
                site.alt_m,
            ));
            let mut plots = Vec::new();
            for (ai, ac) in self.aircraft.iter().enumerate() {
                let tau = std::f64::consts::TAU;
                let scans = (self.duration_s / s.scan_period_s).floor() as i64;
                for k in 0..scans {
                    let mut t = k as f64 * s.scan_period_s;
                    for _ in 0..5 {
                        let az = local.polar_of(&self.position(ac, t)).azimuth.radians();
                        t = (k as f64 + (az - s.start_azimuth_rad).rem_euclid(tau) / tau)
                            * s.scan_period_s;
                    }
                    if t > self.duration_s {
                        continue;
                    }
                    let polar = local.polar_of(&self.position(ac, t));
                    if polar.slant_range_m > s.max_range_m || polar.elevation_rad < 0.0 {
                        continue;
                    }
                    let (nr, na) = if self.noise {
                        (
                            Normal::new(0.0, s.sigma_range_m).unwrap().sample(&mut rng),
                            Normal::new(0.0, s.sigma_azimuth_rad)
                                .unwrap()
                                .sample(&mut rng),
                        )
                    } else {
                        (0.0, 0.0)
                    };
                    let range = polar.slant_range_m * (1.0 + r.range_gain_ppm * 1e-6)
                        + r.range_offset_m
                        + nr;
                    plots.push(Plot {
                        measured_utc_ns: T0_NS + ((t + r.time_offset_s) * 1e9).round() as i64,
                        slant_range_m: range,
                        azimuth_rad: Azimuth::from_radians(
                            polar.azimuth.radians() + s.bias_rad + na,
                        )
                        .radians(),
                        radar_id: s.id,
                        flight_level_qfl: ac.flight_level_qfl,
                        mode_s_address: ac.mode_s.unwrap_or(0),
                        truth_id: ai as u64 + 1,
                        flags: PlotFlags::FLIGHT_LEVEL_VALID
                            | PlotFlags::SIMULATED
                            | PlotFlags::SSR
                            | PlotFlags::MODE_S_VALID,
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

    /// Per radar (id order): azimuth bias rad, range offset m, time offset relative to the mean s.
    fn truth(&self) -> Vec<[f64; 3]> {
        let mean =
            self.radars.iter().map(|r| r.time_offset_s).sum::<f64>() / self.radars.len() as f64;
        self.radars
            .iter()
            .map(|r| [r.spec.bias_rad, r.range_offset_m, r.time_offset_s - mean])
            .collect()
    }
}

fn joint_config(atmosphere: Atmosphere) -> CalibratorConfig {
    let mut cfg = CalibratorConfig {
        estimator: EstimatorKind::Joint,
        ..CalibratorConfig::default()
    };
    cfg.joint.isa_deviation_k = atmosphere.isa_deviation_k;
    cfg.joint.geoid_height_m = atmosphere.geoid_height_m;
    cfg
}

fn run(world: &World, seed: u64, cfg: CalibratorConfig) -> Calibrator {
    let mut cal = Calibrator::new(world.sites(), ORIGIN, cfg).unwrap();
    for p in world.plots(seed) {
        cal.process_plot(&p).unwrap();
    }
    cal.flush();
    cal
}

const WARM: Atmosphere = Atmosphere {
    isa_deviation_k: 12.0,
    geoid_height_m: 45.0,
};

#[test]
fn noise_free_plots_give_every_parameter_through_the_engine() {
    let world = World::triangle(21, 12, 900.0, WARM, false);
    let cal = run(&world, 1, joint_config(WARM));
    let stats = cal.stats();
    assert!(stats.samples_used > 1000, "{stats:?}");
    for (e, t) in cal.estimates().iter().zip(world.truth()) {
        let j = e.joint.expect("the joint estimator runs when selected");
        println!(
            "radar {}: b_θ {:+.5}° (truth {:+.5}°, weighted {:+.5}°) b_r {:+.2} m (truth {:+.1}) τ {:+.4} s (truth {:+.4}) {:?}",
            e.radar_id,
            j.azimuth_bias_rad.value.to_degrees(),
            t[0].to_degrees(),
            -e.weighted.correction_rad.to_degrees(),
            j.range_offset_m.value,
            t[1],
            j.time_offset_s.value,
            t[2],
            j.state
        );
        assert_eq!(e.selected, EstimatorKind::Joint);
        assert_eq!(e.selected_estimate(), &j.azimuth());
        assert_eq!(j.state, JointState::Consistent);
        assert!((j.azimuth_bias_rad.value - t[0]).abs() < 2e-4_f64.to_radians());
        // Q is off the aircraft by the range offsets' displacement (~200 m): the linearisation's
        // second-order error there is δ²/2ρ ≈ 0.3 m (the estimator alone, linearised closer,
        // is held to 0.5 m in tests/joint.rs).
        assert!((j.range_offset_m.value - t[1]).abs() < 1.0);
        assert!((j.time_offset_s.value - t[2]).abs() < 2e-3);
        // The gain is estimated by default; none is injected.
        // (noise-free: 3.8 ppm against σ 41 ppm, the linearisation's second-order error)
        let g = j.range_gain_ppm;
        assert!(g.estimated && g.value.abs() < 0.2 * g.sigma, "{g:?}");
        // The azimuth-only model absorbs the range and time offsets. (It was off by more than
        // 0.005° while M1–M5 reduced the ranges at the pressure altitude, 400 m below the
        // aircraft here; with the joint estimator selected they use its converted height, and
        // the weighted estimator's Q is that much better too.)
        let weighted_error = (-e.weighted.correction_rad - t[0]).abs();
        let joint_error = (j.azimuth_bias_rad.value - t[0]).abs();
        assert!(
            weighted_error > 3.0 * joint_error,
            "{weighted_error} vs {joint_error}"
        );
        // The published correction is the joint azimuth's.
        let c = e.to_correction(1, 0);
        assert_eq!(c.azimuth_correction_rad, -j.azimuth_bias_rad.value);
    }
}

#[test]
fn with_noise_the_joint_estimate_is_within_its_sigma_where_the_weighted_one_is_not() {
    let world = World::airway(22, 12, 1800.0, WARM, true);
    let cal = run(&world, 2, joint_config(WARM));
    let mut weighted_worst: f64 = 0.0;
    for (e, t) in cal.estimates().iter().zip(world.truth()) {
        let j = e.joint.unwrap();
        let bound = e.joint_crlb.unwrap();
        let z = |v: f64, truth: f64, s: f64| (v - truth) / s;
        let zw = z(-e.weighted.correction_rad, t[0], e.weighted.sigma_rad);
        println!(
            "radar {}: joint b_θ {:+.2}σ (σ {:.4}°, CRLB {:.4}°) b_r {:+.2}σ (σ {:.1} m) τ {:+.2}σ (σ {:.1} ms) {:?} χ²/dof {:.3}; weighted b_θ {:+.1}σ (σ {:.4}°)",
            e.radar_id,
            z(j.azimuth_bias_rad.value, t[0], j.azimuth_bias_rad.sigma),
            j.azimuth_bias_rad.sigma.to_degrees(),
            bound[0].unwrap().to_degrees(),
            z(j.range_offset_m.value, t[1], j.range_offset_m.sigma),
            j.range_offset_m.sigma,
            z(j.time_offset_s.value, t[2], j.time_offset_s.sigma),
            j.time_offset_s.sigma * 1e3,
            j.state,
            j.consistency.chi2 / j.consistency.dof,
            zw,
            e.weighted.sigma_rad.to_degrees(),
        );
        assert_eq!(j.state, JointState::Consistent);
        for (p, truth) in [
            (j.azimuth_bias_rad, t[0]),
            (j.range_offset_m, t[1]),
            (j.time_offset_s, t[2]),
        ] {
            assert!(
                p.observable && z(p.value, truth, p.sigma).abs() < 3.5,
                "{p:?} truth {truth}"
            );
        }
        // The estimator's σ is the joint bound's (evaluated on the plane, at Q).
        assert!((j.azimuth_bias_rad.sigma / bound[0].unwrap() - 1.0).abs() < 0.1);
        assert_eq!(e.crlb_sigma_rad, bound[0]);
        weighted_worst = weighted_worst.max(zw.abs());
    }
    assert!(
        weighted_worst > 5.0,
        "the azimuth-only estimator is many σ off: {weighted_worst:.1}σ"
    );
}

#[test]
fn a_wrong_atmosphere_is_estimated_not_turned_into_biases() {
    // The air is ISA + 25 K over a geoid 60 m above the ellipsoid; the configuration says ISA
    // on the ellipsoid. The common atmosphere corrections take both up (and the biases stay
    // within their σ); the per-sample nuisance alone, even with a prior wide enough for the
    // error (σ₀ 100 m, σ_ΔT 10 K), turns it into biases of many σ, and its χ² does not see it:
    // every aircraft's prior is wrong the same way.
    let world = World::triangle(
        23,
        12,
        1200.0,
        Atmosphere {
            isa_deviation_k: 25.0,
            geoid_height_m: 60.0,
        },
        true,
    );
    let default = run(&world, 3, joint_config(Atmosphere::default()));
    let mut nuisance_only = joint_config(Atmosphere::default());
    nuisance_only.joint.layout.atmosphere = false;
    nuisance_only.joint.height_sigma_m = 100.0;
    nuisance_only.joint.isa_deviation_sigma_k = 10.0;
    let nuisance_only = run(&world, 3, nuisance_only);
    let z = |p: boresight_calibrator::estimator::JointParameter, truth: f64| {
        (p.value - truth) / p.sigma
    };
    let mut worst = [0.0_f64; 2];
    for (k, cal) in [&default, &nuisance_only].iter().enumerate() {
        for (e, t) in cal.estimates().iter().zip(world.truth()) {
            let j = e.joint.unwrap();
            let zs = [
                z(j.azimuth_bias_rad, t[0]),
                z(j.range_offset_m, t[1]),
                z(j.time_offset_s, t[2]),
            ];
            println!(
                "{}: radar {} b_θ {:+.2}σ b_r {:+.2}σ τ {:+.2}σ; atmosphere {:+.1} ± {:.1} m, {:+.2} ± {:.2} K; χ²/dof {:.3} {:?}",
                ["atmosphere estimated", "nuisance only"][k],
                e.radar_id,
                zs[0],
                zs[1],
                zs[2],
                j.atmosphere.height_offset_m.value,
                j.atmosphere.height_offset_m.sigma,
                j.atmosphere.isa_deviation_k.value,
                j.atmosphere.isa_deviation_k.sigma,
                j.consistency.chi2 / j.consistency.dof,
                j.state,
            );
            worst[k] = zs.iter().fold(worst[k], |w, v| w.max(v.abs()));
        }
    }
    assert!(
        worst[0] < 3.5,
        "with the atmosphere estimated the biases are within their σ: {:.1}σ",
        worst[0]
    );
    assert!(
        worst[1] > 5.0,
        "the nuisance alone is biased: {:.1}σ",
        worst[1]
    );
    let atm = default.estimates()[0].joint.unwrap().atmosphere;
    assert!(
        (atm.isa_deviation_k.value - 25.0).abs() < 3.5 * atm.isa_deviation_k.sigma,
        "{atm:?}"
    );
    assert!(
        (atm.height_offset_m.value - 60.0).abs() < 3.5 * atm.height_offset_m.sigma,
        "{atm:?}"
    );
}

#[test]
fn the_joint_state_round_trips_and_continues_identically() {
    let world = World::triangle(24, 8, 900.0, WARM, true);
    let plots = world.plots(4);
    let cfg = joint_config(WARM);
    let mut whole = Calibrator::new(world.sites(), ORIGIN, cfg.clone()).unwrap();
    let mut first = Calibrator::new(world.sites(), ORIGIN, cfg.clone()).unwrap();
    let half = plots.len() / 2;
    for p in &plots[..half] {
        whole.process_plot(p).unwrap();
        first.process_plot(p).unwrap();
    }
    let json = first.to_state_json().unwrap();
    assert!(json.contains("\"joint_crlb\""));
    let mut resumed = Calibrator::resume(world.sites(), ORIGIN, cfg.clone(), &json).unwrap();
    for p in &plots[half..] {
        whole.process_plot(p).unwrap();
        resumed.process_plot(p).unwrap();
    }
    whole.flush();
    resumed.flush();
    for (a, b) in whole.estimates().iter().zip(resumed.estimates()) {
        assert_eq!(a.joint, b.joint);
        assert_eq!(a.joint_crlb, b.joint_crlb);
    }
    // Resumed under another estimator, the joint one stops (and is absent from the state).
    let weighted_config = CalibratorConfig {
        estimator: boresight_calibrator::EstimatorKind::Weighted,
        ..CalibratorConfig::default()
    };
    let weighted = Calibrator::resume(world.sites(), ORIGIN, weighted_config, &json).unwrap();
    assert!(weighted
        .estimates()
        .iter()
        .all(|e| e.joint.is_none() && e.joint_crlb.is_none()));
    assert!(!weighted.to_state_json().unwrap().contains("\"joint_crlb\""));
}
