//! The joint estimator (azimuth bias, range offset, range gain, time offset per radar, the
//! height a per-sample nuisance) on constructed samples: noise-free truth, unobservable
//! geometries, a model mismatch, its Cramér–Rao bound against a Monte Carlo, and bad input.
//!
//! The samples are generated directly from a known geometry: sites and aircraft in a plane
//! with the earth's curvature kept as the tangent plane's drop (the model of
//! `crlb::joint_sample_information`), exact non-linear measurements, linearised at a
//! reference point off the truth, as the engine linearises at Q.

use boresight_calibrator::atmosphere::Atmosphere;
use boresight_calibrator::crlb::{
    JointCrlbAccumulator, JointCrlbRadar, JointCrlbTarget, MEAN_EARTH_RADIUS_M,
};
use boresight_calibrator::estimator::{
    parameter_count, AtmosphereParameter, BiasEstimator, EstimatorSample, HeightPrior,
    JointEstimator, JointLayout, JointParameterKind, JointState, RadarObservation,
};
use boresight_geo::PlaneXy;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const RCOND: f64 = 1e-9;

#[derive(Debug, Clone, Copy)]
struct Site {
    xyh: [f64; 3],
    sigma_range_m: f64,
    sigma_azimuth_rad: f64,
}

/// The true parameters, per radar.
#[derive(Debug, Clone)]
struct Truth {
    azimuth_rad: Vec<f64>,
    range_offset_m: Vec<f64>,
    range_gain_ppm: Vec<f64>,
    time_offset_s: Vec<f64>,
    /// The common atmosphere corrections: true − converted height at every level, and the
    /// ISA deviation the conversion misses.
    height_offset_m: f64,
    isa_deviation_k: f64,
}

impl Truth {
    fn atmosphere(&self, a: AtmosphereParameter) -> f64 {
        match a {
            AtmosphereParameter::HeightOffset => self.height_offset_m,
            AtmosphereParameter::IsaDeviation => self.isa_deviation_k,
        }
    }

    fn get(&self, kind: JointParameterKind, i: usize) -> f64 {
        match kind {
            JointParameterKind::AzimuthBias => self.azimuth_rad[i],
            JointParameterKind::RangeOffset => self.range_offset_m[i],
            JointParameterKind::RangeGain => self.range_gain_ppm[i],
            // Reported relative to the mean.
            JointParameterKind::TimeOffset => {
                self.time_offset_s[i]
                    - self.time_offset_s.iter().sum::<f64>() / self.time_offset_s.len() as f64
            }
        }
    }
}

fn three_sites() -> Vec<Site> {
    let s = |x: f64, y: f64, h: f64| Site {
        xyh: [x, y, h],
        sigma_range_m: 70.0,
        sigma_azimuth_rad: 0.08_f64.to_radians(),
    };
    vec![
        s(0.0, 0.0, 30.0),
        s(120_000.0, 0.0, 50.0),
        s(60_000.0, 100_000.0, 10.0),
    ]
}

fn truth() -> Truth {
    Truth {
        azimuth_rad: vec![
            0.05_f64.to_radians(),
            -0.08_f64.to_radians(),
            0.03_f64.to_radians(),
        ],
        range_offset_m: vec![40.0, -60.0, 25.0],
        range_gain_ppm: vec![150.0, -200.0, 80.0],
        time_offset_s: vec![0.05, -0.03, 0.08],
        height_offset_m: 80.0,
        isa_deviation_k: 6.0,
    }
}

/// ∂h/∂ΔT of the conversion (the geometric height standing in for the pressure altitude).
fn per_kelvin(h: f64) -> f64 {
    Atmosphere::default().height_per_kelvin_m(h)
}

/// Slant range and azimuth of `p` (x, y, geometric height) from `site`.
fn polar(site: &Site, p: [f64; 3]) -> (f64, f64) {
    let (dx, dy) = (p[0] - site.xyh[0], p[1] - site.xyh[1]);
    let g2 = dx * dx + dy * dy;
    let dh = p[2] - site.xyh[2] - g2 / (2.0 * MEAN_EARTH_RADIUS_M);
    ((g2 + dh * dh).sqrt(), dx.atan2(dy))
}

/// (∂ρ/∂x, ∂ρ/∂y, ∂ρ/∂h), (∂θ/∂x, ∂θ/∂y, ∂θ/∂h) at `p`.
fn gradients(site: &Site, p: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (dx, dy) = (p[0] - site.xyh[0], p[1] - site.xyh[1]);
    let g2 = dx * dx + dy * dy;
    let dh = p[2] - site.xyh[2] - g2 / (2.0 * MEAN_EARTH_RADIUS_M);
    let rho = (g2 + dh * dh).sqrt();
    let s = (1.0 - dh / MEAN_EARTH_RADIUS_M) / rho;
    ([s * dx, s * dy, dh / rho], [dy / g2, -dx / g2, 0.0])
}

/// One aircraft at one instant, and how it is seen.
#[derive(Debug, Clone, Copy)]
struct Aircraft {
    /// True position at the sample's (stamped) time: x, y, geometric height.
    p: [f64; 3],
    v: [f64; 2],
}

/// How the samples are made.
#[derive(Debug, Clone, Copy)]
struct Noise {
    measurement: bool,
    /// σ of the height prior (0: exact and known), and whether its error is drawn.
    height_sigma_m: f64,
    /// σ of the reference point's horizontal offset from the truth (the linearisation point).
    q_offset_m: f64,
}

/// A sample of `radars` seeing `ac`, with an extra range error per radar (unmodelled).
fn make_sample(
    sites: &[Site],
    truth: &Truth,
    ac: &Aircraft,
    radars: &[usize],
    noise: Noise,
    extra_range_m: &dyn Fn(usize) -> f64,
    rng: &mut ChaCha8Rng,
) -> (EstimatorSample, JointCrlbTarget, Vec<JointCrlbRadar>) {
    let n01 = Normal::new(0.0, 1.0).unwrap();
    // The converted height misses the common atmosphere corrections, and its own error.
    let k = per_kelvin(ac.p[2]);
    let h_prior = ac.p[2] - truth.height_offset_m - k * truth.isa_deviation_k
        + if noise.height_sigma_m > 0.0 {
            noise.height_sigma_m * n01.sample(rng)
        } else {
            0.0
        };
    // The reference point: off the truth horizontally, at the prior's height with the common
    // corrections (where the engine linearises once it has estimated them).
    let q = [
        ac.p[0] + noise.q_offset_m * n01.sample(rng),
        ac.p[1] + noise.q_offset_m * n01.sample(rng),
        h_prior + truth.height_offset_m + k * truth.isa_deviation_k,
    ];
    let mut observations = Vec::new();
    let mut crlb_radars = Vec::new();
    for &i in radars {
        let s = &sites[i];
        let tau = truth.time_offset_s[i];
        let seen = [ac.p[0] - ac.v[0] * tau, ac.p[1] - ac.v[1] * tau, ac.p[2]];
        let (rho, theta) = polar(s, seen);
        let (nr, nt) = if noise.measurement {
            (
                s.sigma_range_m * n01.sample(rng),
                s.sigma_azimuth_rad * n01.sample(rng),
            )
        } else {
            (0.0, 0.0)
        };
        let rho_m = rho * (1.0 + truth.range_gain_ppm[i] * 1e-6)
            + truth.range_offset_m[i]
            + extra_range_m(i)
            + nr;
        let theta_m = theta + truth.azimuth_rad[i] + nt;
        let (rq, tq) = polar(s, q);
        let (gr, ga) = gradients(s, q);
        let dtheta = (theta_m - tq + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        observations.push(RadarObservation {
            radar_index: i,
            contributes: true,
            m6_correction_rad: -dtheta,
            range_residual_m: rho_m - rq,
            azimuth_residual_rad: dtheta,
            range_gradient: [gr[0], gr[1]],
            azimuth_gradient: [ga[0], ga[1]],
            sigma_range_m: s.sigma_range_m,
            sigma_azimuth_rad: s.sigma_azimuth_rad,
            slant_range_m: rho_m,
            range_height_gradient: gr[2],
            azimuth_height_gradient: ga[2],
        });
        crlb_radars.push(JointCrlbRadar {
            radar_index: i,
            site: PlaneXy {
                x_m: s.xyh[0],
                y_m: s.xyh[1],
            },
            site_height_m: s.xyh[2],
            sigma_range_m: s.sigma_range_m,
            sigma_azimuth_rad: s.sigma_azimuth_rad,
        });
    }
    let sample = EstimatorSample {
        t_ns: 0,
        observations,
        velocity_mps: Some(ac.v),
        height: Some(HeightPrior {
            residual_m: h_prior - q[2],
            sigma_m: noise.height_sigma_m,
            per_kelvin_m: k,
        }),
        velocity_covariance: None,
        aircraft: None,
    };
    let target = JointCrlbTarget {
        position: PlaneXy {
            x_m: ac.p[0],
            y_m: ac.p[1],
        },
        height_m: ac.p[2],
        velocity_mps: Some(ac.v),
        height_sigma_m: Some(noise.height_sigma_m),
        height_per_kelvin_m: k,
        aircraft: None,
        t_ns: 0,
    };
    (sample, target, crlb_radars)
}

/// Varied traffic over the three sites: positions, heights FL50–FL400, speeds, headings;
/// two thirds of the samples see all three radars, the rest a pair.
fn traffic(seed: u64, count: usize) -> Vec<(Aircraft, Vec<usize>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|k| {
            let p = [
                rng.random_range(15_000.0..110_000.0),
                rng.random_range(-30_000.0..90_000.0),
                rng.random_range(1_500.0..12_200.0),
            ];
            let speed = rng.random_range(120.0..260.0);
            let heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let radars = match k % 3 {
                0 => vec![0, 1],
                1 => vec![0, 1, 2],
                _ => vec![2, 0, 1],
            };
            (
                Aircraft {
                    p,
                    v: [speed * heading.sin(), speed * heading.cos()],
                },
                radars,
            )
        })
        .collect()
}

fn full_layout() -> JointLayout {
    JointLayout {
        range_offset: true,
        range_gain: true,
        time_offset: true,
        atmosphere: true,
    }
}

fn estimator(layout: JointLayout) -> JointEstimator {
    JointEstimator::new(3, layout, RCOND, 400, 0.999)
}

fn no_extra(_: usize) -> f64 {
    0.0
}

#[test]
fn noise_free_samples_reproduce_every_parameter() {
    let sites = three_sites();
    let truth = truth();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let noise = Noise {
        measurement: false,
        height_sigma_m: 0.0,
        q_offset_m: 50.0,
    };
    for layout in [full_layout(), JointLayout::default()] {
        let mut t = truth.clone();
        if !layout.range_gain {
            t.range_gain_ppm = vec![0.0; 3];
        }
        let mut est = estimator(layout);
        for (ac, radars) in traffic(2, 600) {
            let (s, _, _) = make_sample(&sites, &t, &ac, &radars, noise, &no_extra, &mut rng);
            est.update(&s, 1.0);
        }
        let all = est.joint_estimates();
        for (i, e) in all.iter().enumerate() {
            println!("{layout:?} radar {i}: {e:?}");
            assert_eq!(e.state, JointState::Consistent);
            let tol = [2e-4_f64.to_radians(), 0.5, 2.0, 2e-3];
            for kind in JointParameterKind::ALL {
                let p = e.parameter(kind);
                if !layout.estimates(kind) {
                    assert!(!p.estimated && p.value == 0.0);
                    continue;
                }
                assert!(p.observable, "{kind:?}");
                let err = p.value - t.get(kind, i);
                assert!(
                    err.abs() < tol[kind.slot()],
                    "radar {i} {kind:?}: {} vs {}",
                    p.value,
                    t.get(kind, i)
                );
            }
        }
        let atm = est.atmosphere();
        println!("{layout:?} atmosphere: {atm:?}");
        for (a, p) in [
            (AtmosphereParameter::HeightOffset, atm.height_offset_m),
            (AtmosphereParameter::IsaDeviation, atm.isa_deviation_k),
        ] {
            assert!(
                p.observable && (p.value - t.atmosphere(a)).abs() < [0.5, 0.02][a.slot()],
                "{a:?}: {p:?}"
            );
        }
        assert_eq!(all[0].atmosphere, atm);
        assert_eq!(est.skips().total(), 0);
    }
}

#[test]
fn a_common_time_offset_is_absorbed_by_the_positions() {
    // Every radar late by the same 0.2 s plus its own offset: only the differences are seen
    // (to the linearisation error of the 50 m the aircraft moves in 0.2 s, 2 % of a σ).
    let sites = three_sites();
    let mut shifted = truth();
    shifted.time_offset_s.iter_mut().for_each(|t| *t += 0.2);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Noise {
        measurement: false,
        height_sigma_m: 0.0,
        q_offset_m: 50.0,
    };
    let mut a = estimator(JointLayout::default());
    let mut b = estimator(JointLayout::default());
    let mut plain = truth();
    plain.range_gain_ppm = vec![0.0; 3];
    shifted.range_gain_ppm = vec![0.0; 3];
    for (ac, radars) in traffic(4, 300) {
        let (s, _, _) = make_sample(
            &sites,
            &plain,
            &ac,
            &radars,
            noise,
            &no_extra,
            &mut rng.clone(),
        );
        a.update(&s, 1.0);
        let (s, _, _) = make_sample(&sites, &shifted, &ac, &radars, noise, &no_extra, &mut rng);
        b.update(&s, 1.0);
    }
    for (ea, eb) in a.joint_estimates().iter().zip(b.joint_estimates()) {
        for kind in JointParameterKind::ALL
            .into_iter()
            .filter(|k| JointLayout::default().estimates(*k))
        {
            let (pa, pb) = (ea.parameter(kind), eb.parameter(kind));
            assert!(pa.observable && pb.observable);
            let scale = pa.sigma.max(1e-12);
            assert!(
                (pa.value - pb.value).abs() < 0.02 * scale,
                "{kind:?}: {} {}",
                pa.value,
                pb.value
            );
        }
    }
    let mean: f64 = b
        .joint_estimates()
        .iter()
        .map(|e| e.time_offset_s.value)
        .sum();
    assert!(mean.abs() < 1e-9, "time offsets are relative to their mean");
}

#[test]
fn a_single_geometry_is_unobservable_and_never_inverted() {
    let sites = three_sites();
    let truth = truth();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let ac = Aircraft {
        p: [60_000.0, 30_000.0, 9_000.0],
        v: [200.0, 50.0],
    };
    let noise = Noise {
        measurement: true,
        height_sigma_m: 100.0,
        q_offset_m: 50.0,
    };
    for radars in [vec![0, 1], vec![0, 1, 2]] {
        let mut est = estimator(full_layout());
        let mut bound = JointCrlbAccumulator::new(3, full_layout());
        for _ in 0..200 {
            let (s, target, cr) =
                make_sample(&sites, &truth, &ac, &radars, noise, &no_extra, &mut rng);
            est.update(&s, 1.0);
            bound.update(&target, &cr);
        }
        for (i, e) in est.joint_estimates().iter().enumerate() {
            assert_eq!(e.state, JointState::Unobservable);
            for kind in JointParameterKind::ALL {
                let p = e.parameter(kind);
                assert!(!p.observable, "{radars:?} radar {i} {kind:?} {p:?}");
                assert!(
                    p.sigma.is_infinite() && p.value == 0.0,
                    "never observed: nothing held, nothing inverted"
                );
            }
            let b = est.estimate(i);
            assert!(!b.observable && b.sigma_rad.is_infinite() && b.correction_rad == 0.0);
        }
        assert!(
            bound
                .sigmas(RCOND)
                .iter()
                .all(|r| r.iter().all(Option::is_none)),
            "the bound agrees"
        );
    }
}

#[test]
fn pairs_only_leave_the_range_offsets_weak_and_one_crossing_geometry_unobservable() {
    // Two radars, varied traffic: the range offsets are seen through the azimuths only, at the
    // cross-range precision (here comparable to the range noise), and widen the azimuths.
    let sites = three_sites();
    let layout = JointLayout::default();
    let mut t = truth();
    t.range_gain_ppm = vec![0.0; 3];
    let mut pair = JointCrlbAccumulator::new(3, layout);
    let mut triple = JointCrlbAccumulator::new(3, layout);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for (ac, _) in traffic(6, 600) {
        let noise = Noise {
            measurement: false,
            height_sigma_m: 100.0,
            q_offset_m: 0.0,
        };
        let (_, target, cr) = make_sample(&sites, &t, &ac, &[0, 1], noise, &no_extra, &mut rng);
        pair.update(&target, &cr);
        let (_, target, cr) = make_sample(&sites, &t, &ac, &[0, 1, 2], noise, &no_extra, &mut rng);
        triple.update(&target, &cr);
    }
    let (p, q) = (pair.sigmas(RCOND), triple.sigmas(RCOND));
    let (r, a) = (
        JointParameterKind::RangeOffset.slot(),
        JointParameterKind::AzimuthBias.slot(),
    );
    println!(
        "radar 0: σ(b_r) pairs only {:.2} m, three radars {:.2} m; σ(b_θ) {:.5}° vs {:.5}°",
        p[0][r].unwrap(),
        q[0][r].unwrap(),
        p[0][a].unwrap().to_degrees(),
        q[0][a].unwrap().to_degrees()
    );
    assert!(p[0][r].unwrap() > 1.3 * q[0][r].unwrap());
    assert!(p[0][a].unwrap() > 1.1 * q[0][a].unwrap());
    // One crossing geometry: two radars, the aircraft always at the same point (one crossing
    // angle, one pair of ranges), on varied headings. The range offsets and azimuth biases
    // cannot be told apart; the relative time offset can (the headings vary the rates).
    let mut est = estimator(layout);
    let mut bound = JointCrlbAccumulator::new(3, layout);
    for k in 0..300 {
        let heading = 0.1 * k as f64;
        let ac = Aircraft {
            p: [60_000.0, 50_000.0, 9_000.0],
            v: [220.0 * heading.sin(), 220.0 * heading.cos()],
        };
        let noise = Noise {
            measurement: true,
            height_sigma_m: 100.0,
            q_offset_m: 50.0,
        };
        let (s, target, cr) = make_sample(&sites, &t, &ac, &[0, 1], noise, &no_extra, &mut rng);
        est.update(&s, 1.0);
        bound.update(&target, &cr);
    }
    let sig = bound.sigmas(RCOND);
    for (i, e) in est.joint_estimates().iter().take(2).enumerate() {
        println!("radar {i}: {e:?}");
        for p in [&e.range_offset_m, &e.azimuth_bias_rad] {
            assert!(!p.observable && p.sigma.is_infinite() && p.value == 0.0);
        }
        assert_eq!(e.state, JointState::Unobservable);
        assert!(e.time_offset_s.observable);
        assert!(
            (e.time_offset_s.value
                - t.get(JointParameterKind::TimeOffset, i)
                - t.get(JointParameterKind::TimeOffset, 2) / 2.0)
                .abs()
                < 4.0 * e.time_offset_s.sigma
        );
        assert_eq!((sig[i][0], sig[i][1]), (None, None));
    }
}

#[test]
fn a_parameter_that_becomes_unobservable_holds_its_last_value() {
    // Varied traffic first (everything observable, at the truth), then with forgetting only one
    // repeated geometry: the old information fades below the threshold and the parameters the
    // single geometry cannot separate keep their last observable values.
    let sites = three_sites();
    let mut t = truth();
    t.range_gain_ppm = vec![0.0; 3];
    let layout = JointLayout::default();
    let mut est = estimator(layout);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let noise = Noise {
        measurement: false,
        height_sigma_m: 100.0,
        q_offset_m: 50.0,
    };
    for (ac, radars) in traffic(9, 256) {
        let (s, _, _) = make_sample(&sites, &t, &ac, &radars, noise, &no_extra, &mut rng);
        est.update(&s, 1.0);
    }
    let before = est.joint_estimates();
    assert!(before
        .iter()
        .all(|e| e.azimuth_bias_rad.observable && e.range_offset_m.observable));
    let ac = Aircraft {
        p: [60_000.0, 30_000.0, 9_000.0],
        v: [200.0, 50.0],
    };
    for _ in 0..400 {
        let (s, _, _) = make_sample(&sites, &t, &ac, &[0, 1], noise, &no_extra, &mut rng);
        est.update(&s, 0.9);
    }
    let after = est.joint_estimates();
    for (i, e) in after.iter().take(2).enumerate() {
        println!("radar {i}: {e:?}");
        for kind in [
            JointParameterKind::AzimuthBias,
            JointParameterKind::RangeOffset,
        ] {
            let p = e.parameter(kind);
            assert!(
                !p.observable && p.sigma.is_infinite(),
                "radar {i} {kind:?}: {p:?}"
            );
            assert_eq!(Some(p.value), est.held(i, kind));
            // The last observable value: near the truth (the fading information amplifies the
            // linearisation error a little), within half the σ the varied traffic gave.
            let sigma_before = before[i].parameter(kind).sigma;
            assert!(
                (p.value - t.get(kind, i)).abs() < 0.5 * sigma_before,
                "held at the last observable value: {p:?}"
            );
        }
        assert_eq!(e.state, JointState::Unobservable);
        let b = est.estimate(i);
        assert!(!b.observable && b.correction_rad == -e.azimuth_bias_rad.value);
    }
}

/// Sample variance and mean of the estimation errors over `runs` Monte Carlo runs, next to the
/// bound and the estimator's own σ.
#[test]
fn the_joint_crlb_matches_a_monte_carlo() {
    let sites = three_sites();
    let truth = truth();
    let layout = full_layout();
    let traffic = traffic(10, 150);
    let noise = Noise {
        measurement: true,
        height_sigma_m: 100.0,
        q_offset_m: 70.0,
    };
    let runs = 500;
    let p = parameter_count(3);
    let mut bound = JointCrlbAccumulator::new(3, layout);
    let mut sum = vec![0.0; p];
    let mut sum2 = vec![0.0; p];
    let mut sigma = vec![0.0; p];
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for run in 0..runs {
        let mut est = estimator(layout);
        for (ac, radars) in &traffic {
            let (s, target, cr) =
                make_sample(&sites, &truth, ac, radars, noise, &no_extra, &mut rng);
            est.update(&s, 1.0);
            if run == 0 {
                bound.update(&target, &cr);
            }
        }
        for (i, e) in est.joint_estimates().iter().enumerate() {
            for kind in JointParameterKind::ALL {
                let k = kind.index(i);
                let err = e.parameter(kind).value - truth.get(kind, i);
                sum[k] += err;
                sum2[k] += err * err;
                sigma[k] += e.parameter(kind).sigma / runs as f64;
            }
        }
        let atm = est.atmosphere();
        for (a, q) in [
            (AtmosphereParameter::HeightOffset, atm.height_offset_m),
            (AtmosphereParameter::IsaDeviation, atm.isa_deviation_k),
        ] {
            let k = a.index(3);
            let err = q.value - truth.atmosphere(a);
            sum[k] += err;
            sum2[k] += err * err;
            sigma[k] += q.sigma / runs as f64;
        }
    }
    let crlb = bound.sigmas(RCOND);
    let crlb_atm = bound.atmosphere_sigmas(RCOND);
    let n = runs as f64;
    for a in AtmosphereParameter::ALL {
        let k = a.index(3);
        let mean = sum[k] / n;
        let var = (sum2[k] - n * mean * mean) / (n - 1.0);
        let b = crlb_atm[a.slot()].unwrap();
        println!(
            "{:>14}: MC σ {:.4e} mean {:+.2e}, CRLB {:.4e}, estimator σ {:.4e}, var/CRLB² {:.3}",
            a.name(),
            var.sqrt(),
            mean,
            b,
            sigma[k],
            var / (b * b)
        );
        assert!((var / (b * b) - 1.0).abs() < 0.2, "{a:?}");
        assert!((sigma[k] / b - 1.0).abs() < 0.02, "{a:?}");
        assert!(mean.abs() < 0.2 * b, "{a:?}");
    }
    for (i, bounds) in crlb.iter().enumerate() {
        for kind in JointParameterKind::ALL {
            let k = kind.index(i);
            let mean = sum[k] / n;
            let var = (sum2[k] - n * mean * mean) / (n - 1.0);
            let b = bounds[kind.slot()].unwrap();
            println!(
                "radar {i} {:>12}: MC σ {:.4e} mean {:+.2e}, CRLB {:.4e}, estimator σ {:.4e}, var/CRLB² {:.3}",
                kind.name(),
                var.sqrt(),
                mean,
                b,
                sigma[k],
                var / (b * b)
            );
            assert!((var / (b * b) - 1.0).abs() < 0.2, "radar {i} {kind:?}");
            // The estimator's σ is the bound (evaluated at Q rather than the truth).
            assert!((sigma[k] / b - 1.0).abs() < 0.02, "radar {i} {kind:?}");
            // Unbiased to a fraction of σ (3σ of the mean of 500 runs is 0.13 σ).
            assert!(mean.abs() < 0.2 * b, "radar {i} {kind:?}");
        }
    }
}

#[test]
fn an_unmodelled_range_drift_is_detected_and_the_sigma_inflated() {
    // Radar 0's range error grows by 0.5 m per sample (to 600 m after 1200 samples): not in the
    // model. The window's χ² says so and every σ grows by √(χ²/dof); without the drift the
    // same samples are consistent and the σ is the bound's.
    let sites = three_sites();
    let mut t = truth();
    t.range_gain_ppm = vec![0.0; 3];
    // Without the gain: its column is the measured range, which the drift changes, so the
    // two runs' information would differ a little and the σ by more than the scale.
    let layout = JointLayout {
        range_gain: false,
        ..JointLayout::default()
    };
    let noise = Noise {
        measurement: true,
        height_sigma_m: 100.0,
        q_offset_m: 70.0,
    };
    let run = |drift_m_per_sample: f64| {
        let mut est = estimator(layout);
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for (k, (ac, radars)) in traffic(13, 1200).iter().enumerate() {
            let extra = |i: usize| {
                if i == 0 {
                    drift_m_per_sample * k as f64
                } else {
                    0.0
                }
            };
            let (s, _, _) = make_sample(&sites, &t, ac, radars, noise, &extra, &mut rng);
            est.update(&s, 1.0);
        }
        est
    };
    let good = run(0.0);
    let bad = run(0.5);
    let (g, b) = (good.joint_estimates(), bad.joint_estimates());
    let (cg, cb) = (g[0].consistency, b[0].consistency);
    println!("consistent: {cg:?}\ndrifting: {cb:?}");
    assert!(cg.tested && !cg.model_mismatch && cg.sigma_scale == 1.0);
    assert!(
        (cg.chi2 / cg.dof - 1.0).abs() < 0.15,
        "a fitting model's χ²/dof is near 1"
    );
    assert!(cb.tested && cb.model_mismatch && cb.sigma_scale > 1.2);
    assert!((cb.sigma_scale - (cb.chi2 / cb.dof).sqrt()).abs() < 1e-12);
    for (eg, eb) in g.iter().zip(&b) {
        assert_eq!(eg.state, JointState::Consistent);
        assert_eq!(eb.state, JointState::ModelMismatch);
        // Same geometry, same information: the σ differ by the scale only.
        for kind in JointParameterKind::ALL
            .into_iter()
            .filter(|k| layout.estimates(*k))
        {
            let (pg, pb) = (eg.parameter(kind), eb.parameter(kind));
            assert!(
                (pb.sigma / pg.sigma / cb.sigma_scale - 1.0).abs() < 1e-6,
                "{kind:?}"
            );
        }
        let az = eb.azimuth();
        assert!((az.sigma_rad - eb.azimuth_bias_rad.sigma).abs() < 1e-15);
    }
}

#[test]
fn non_finite_inputs_are_skipped_and_counted() {
    let sites = three_sites();
    let truth = truth();
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let noise = Noise {
        measurement: true,
        height_sigma_m: 100.0,
        q_offset_m: 50.0,
    };
    let mut est = estimator(full_layout());
    let traffic = traffic(15, 40);
    for (ac, radars) in &traffic {
        let (s, _, _) = make_sample(&sites, &truth, ac, radars, noise, &no_extra, &mut rng);
        est.update(&s, 1.0);
    }
    let before = est.clone();
    let (good, _, _) = make_sample(
        &sites,
        &truth,
        &traffic[1].0,
        &traffic[1].1,
        noise,
        &no_extra,
        &mut rng,
    );
    type Spoil = fn(&mut EstimatorSample);
    let spoilers: [(Spoil, &str); 10] = [
        (
            |s| s.observations[0].range_residual_m = f64::NAN,
            "non_finite",
        ),
        (
            |s| s.observations[1].azimuth_residual_rad = f64::INFINITY,
            "non_finite",
        ),
        (
            |s| s.observations[2].range_gradient[1] = f64::NAN,
            "non_finite",
        ),
        (|s| s.observations[0].sigma_range_m = 0.0, "non_finite"),
        (
            |s| s.observations[1].slant_range_m = f64::NEG_INFINITY,
            "non_finite",
        ),
        (|s| s.velocity_mps = Some([f64::NAN, 1.0]), "non_finite"),
        (
            |s| {
                s.height = Some(HeightPrior {
                    residual_m: f64::NAN,
                    sigma_m: 100.0,
                    per_kelvin_m: 30.0,
                })
            },
            "non_finite",
        ),
        (
            |s| s.observations[2].range_height_gradient = f64::INFINITY,
            "non_finite",
        ),
        (|s| s.observations[0].radar_index = 7, "unknown_radar"),
        (|s| s.observations.truncate(1), "too_few_radars"),
    ];
    for (spoil, _) in &spoilers {
        let mut s = good.clone();
        spoil(&mut s);
        est.update(&s, 1.0);
        assert!(est.normalized_residual(&s).is_none());
    }
    let skips = est.skips();
    assert_eq!(
        (skips.non_finite, skips.unknown_radar, skips.too_few_radars),
        (8, 1, 1)
    );
    assert_eq!(
        est.information(),
        before.information(),
        "nothing of a bad sample is folded in"
    );
    for (a, b) in est.joint_estimates().iter().zip(before.joint_estimates()) {
        assert_eq!(a.azimuth_bias_rad, b.azimuth_bias_rad);
    }
    // A good sample still counts.
    est.update(&good, 1.0);
    assert_ne!(est.information(), before.information());
}

/// The measurement behind the height choice (module documentation of the joint estimator):
/// the joint bound with the heights known, with the per-sample nuisance and the common
/// atmosphere corrections at the default prior, with a wide prior and no atmosphere
/// parameters (the nuisance alone), and with the heights free.
#[test]
fn the_height_nuisance_costs_little() {
    let sites = three_sites();
    let cfg = boresight_calibrator::JointConfig::default();
    let without = JointLayout {
        atmosphere: false,
        ..JointLayout::default()
    };
    let bound = |layout: JointLayout, prior: &dyn Fn(f64) -> Option<f64>| {
        let mut b = JointCrlbAccumulator::new(3, layout);
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        for (ac, radars) in traffic(17, 600) {
            let noise = Noise {
                measurement: false,
                height_sigma_m: 0.0,
                q_offset_m: 0.0,
            };
            let (_, mut target, cr) =
                make_sample(&sites, &truth(), &ac, &radars, noise, &no_extra, &mut rng);
            target.height_sigma_m = prior(ac.p[2]);
            b.update(&target, &cr);
        }
        (b.sigmas(RCOND), b.atmosphere_sigmas(RCOND))
    };
    let (known, _) = bound(without, &|_| None);
    let (default, atm) = bound(JointLayout::default(), &|h| Some(cfg.height_sigma_at_m(h)));
    let (wide, _) = bound(without, &|h| Some(100.0_f64.hypot(10.0 * per_kelvin(h))));
    let (free, _) = bound(without, &|_| Some(1e7));
    println!(
        "default: σ(height offset) {:.1} m, σ(ISA deviation) {:.2} K",
        atm[0].unwrap(),
        atm[1].unwrap()
    );
    let kinds = [
        JointParameterKind::AzimuthBias,
        JointParameterKind::RangeOffset,
        JointParameterKind::TimeOffset,
    ];
    let mut worst_default: f64 = 0.0;
    for i in 0..3 {
        let ratio = |b: &Vec<[Option<f64>; 4]>, k: JointParameterKind| {
            b[i][k.slot()].unwrap() / known[i][k.slot()].unwrap()
        };
        let row =
            |b: &Vec<[Option<f64>; 4]>| kinds.map(|k| format!("×{:.3}", ratio(b, k))).join(" ");
        println!(
            "radar {i}: known σ(b_θ) {:.5}° σ(b_r) {:.2} m σ(τ) {:.2} ms; default {}; wide prior, no atmosphere {}; free {}",
            known[i][0].unwrap().to_degrees(),
            known[i][1].unwrap(),
            known[i][3].unwrap() * 1e3,
            row(&default),
            row(&wide),
            row(&free)
        );
        worst_default = worst_default.max(ratio(&default, kinds[0]));
    }
    assert!(
        worst_default < 1.05,
        "the nuisance costs the azimuth at most 5 %: ×{worst_default:.3}"
    );
}

/// The azimuth-only bound on the joint bound's samples (`azimuth_only_sigmas`: the azimuth
/// block of the same information) is, for one sample of two radars with the height known,
/// the closed form of docs/method.md ("What one sample is worth"): σ_θ² + (σ_r2² + cos²γ
/// σ_r1²)/(r₁² sin²γ), 0.095° for σ_θ = 0.08°, σ_r = 70 m, r₁ = 100 km, γ = 60°, while the
/// joint azimuth of that one sample (range offsets estimated too) is unobservable.
#[test]
fn the_azimuth_only_bound_of_one_two_radar_sample_is_the_closed_form() {
    let (st, sr) = (0.08_f64.to_radians(), 70.0);
    let r1 = 100_000.0;
    let gamma = 60_f64.to_radians();
    let r2 = 80_000.0;
    let target = PlaneXy { x_m: 0.0, y_m: r1 };
    let dir = std::f64::consts::PI - gamma;
    let site2 = PlaneXy {
        x_m: r2 * dir.sin(),
        y_m: r1 + r2 * dir.cos(),
    };
    let radar = |i: usize, site: PlaneXy| JointCrlbRadar {
        radar_index: i,
        site,
        site_height_m: 0.0,
        sigma_range_m: sr,
        sigma_azimuth_rad: st,
    };
    // A low aircraft (the tangent plane's drop at 100 km, so that it is level with radar 1):
    // slant and ground range agree to 10⁻⁸.
    let tgt = JointCrlbTarget {
        position: target,
        height_m: r1 * r1 / (2.0 * MEAN_EARTH_RADIUS_M),
        velocity_mps: None,
        height_sigma_m: None,
        height_per_kelvin_m: 0.0,
        aircraft: None,
        t_ns: 0,
    };
    let layout = JointLayout {
        range_offset: true,
        range_gain: false,
        time_offset: false,
        atmosphere: false,
    };
    let mut bound = JointCrlbAccumulator::new(2, layout);
    bound.update(
        &tgt,
        &[radar(0, PlaneXy { x_m: 0.0, y_m: 0.0 }), radar(1, site2)],
    );
    let got = bound.azimuth_only_sigmas(RCOND)[0].unwrap();
    let want = (st * st
        + (sr * sr + gamma.cos().powi(2) * sr * sr) / (r1 * r1 * gamma.sin().powi(2)))
    .sqrt();
    println!(
        "azimuth-only bound {:.6}°, closed form {:.6}°",
        got.to_degrees(),
        want.to_degrees()
    );
    assert!((got / want - 1.0).abs() < 1e-4, "{got} {want}");
    assert!((got.to_degrees() - 0.095).abs() < 0.0005);
    // With the range offsets unknown one sample cannot give the azimuths.
    assert!(bound.sigmas(RCOND)[0][0].is_none());
}

/// The joint bound and the azimuth-only bound against a brute-force Fisher matrix of the same
/// samples: every aircraft position and every parameter stacked in one matrix (the Jacobian by
/// central differences of the exact measurement model), inverted whole, and the azimuth-only
/// one with only the positions besides the azimuths. Three radars, 40 aircraft, azimuth and
/// range offsets estimated: the price σ_joint/σ_azimuth-only is the known ratio of the two
/// inverses, computed here independently of the accumulator's per-sample elimination.
#[test]
fn the_joint_and_azimuth_only_bounds_match_a_brute_force_fisher_matrix() {
    use nalgebra::DMatrix;
    let sites = three_sites();
    let layout = JointLayout {
        range_offset: true,
        range_gain: false,
        time_offset: false,
        atmosphere: false,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let aircraft: Vec<[f64; 3]> = (0..40)
        .map(|_| {
            [
                rng.random_range(-20_000.0..140_000.0),
                rng.random_range(-40_000.0..130_000.0),
                rng.random_range(3000.0..11000.0),
            ]
        })
        .collect();
    let mut bound = JointCrlbAccumulator::new(3, layout);
    for p in &aircraft {
        let target = JointCrlbTarget {
            position: PlaneXy {
                x_m: p[0],
                y_m: p[1],
            },
            height_m: p[2],
            velocity_mps: None,
            height_sigma_m: None,
            height_per_kelvin_m: 0.0,
            aircraft: None,
            t_ns: 0,
        };
        let radars: Vec<JointCrlbRadar> = sites
            .iter()
            .enumerate()
            .map(|(i, s)| JointCrlbRadar {
                radar_index: i,
                site: PlaneXy {
                    x_m: s.xyh[0],
                    y_m: s.xyh[1],
                },
                site_height_m: s.xyh[2],
                sigma_range_m: s.sigma_range_m,
                sigma_azimuth_rad: s.sigma_azimuth_rad,
            })
            .collect();
        bound.update(&target, &radars);
    }
    // Unknowns: (x, y) per aircraft, then per radar (azimuth bias, range offset).
    let k = aircraft.len();
    let n = 2 * k + 2 * sites.len();
    let rows = 2 * sites.len() * k;
    let mut h = DMatrix::<f64>::zeros(rows, n);
    let mut w = vec![0.0; rows];
    for (a, p) in aircraft.iter().enumerate() {
        for (i, s) in sites.iter().enumerate() {
            let (rr, ra) = (2 * (a * sites.len() + i), 2 * (a * sites.len() + i) + 1);
            let step = 1.0;
            for c in 0..2 {
                let (mut hi, mut lo) = (*p, *p);
                hi[c] += step;
                lo[c] -= step;
                let (ph, pl) = (polar(s, hi), polar(s, lo));
                h[(rr, 2 * a + c)] = (ph.0 - pl.0) / (2.0 * step);
                h[(ra, 2 * a + c)] = (ph.1 - pl.1) / (2.0 * step);
            }
            h[(ra, 2 * k + 2 * i)] = 1.0;
            h[(rr, 2 * k + 2 * i + 1)] = 1.0;
            w[rr] = 1.0 / (s.sigma_range_m * s.sigma_range_m);
            w[ra] = 1.0 / (s.sigma_azimuth_rad * s.sigma_azimuth_rad);
        }
    }
    let wh = DMatrix::from_fn(rows, n, |r, c| w[r] * h[(r, c)]);
    let fisher = h.transpose() * wh;
    let full = fisher.clone().try_inverse().expect("observable");
    // Azimuth-only: the range offsets known (their rows and columns dropped).
    let keep: Vec<usize> = (0..2 * k)
        .chain((0..sites.len()).map(|i| 2 * k + 2 * i))
        .collect();
    let reduced = DMatrix::from_fn(keep.len(), keep.len(), |r, c| fisher[(keep[r], keep[c])]);
    let reduced_inv = reduced.try_inverse().expect("observable");
    let joint = bound.sigmas(RCOND);
    let only = bound.azimuth_only_sigmas(RCOND);
    for i in 0..sites.len() {
        let want_joint = full[(2 * k + 2 * i, 2 * k + 2 * i)].sqrt();
        let want_offset = full[(2 * k + 2 * i + 1, 2 * k + 2 * i + 1)].sqrt();
        let want_only = reduced_inv[(2 * k + i, 2 * k + i)].sqrt();
        let (got_joint, got_only) = (joint[i][0].unwrap(), only[i].unwrap());
        let got_offset = joint[i][1].unwrap();
        println!(
            "radar {i}: σ az joint {:.6}° (brute force {:.6}°), az-only {:.6}° ({:.6}°), price {:.3} ({:.3}); range offset {got_offset:.3} m ({want_offset:.3} m)",
            got_joint.to_degrees(),
            want_joint.to_degrees(),
            got_only.to_degrees(),
            want_only.to_degrees(),
            got_joint / got_only,
            want_joint / want_only
        );
        assert!((got_joint / want_joint - 1.0).abs() < 1e-5, "radar {i}");
        assert!((got_only / want_only - 1.0).abs() < 1e-5, "radar {i}");
        assert!((got_offset / want_offset - 1.0).abs() < 1e-5, "radar {i}");
        // Estimating the range offsets costs the azimuths something, not everything.
        assert!(got_joint / got_only > 1.0 && got_joint / got_only < 2.0);
    }
}

/// The variance the joint estimator gives an interpolated measurement
/// (`interpolation_variance_factor`) is what a constant parameter learns from the
/// interpolations, shared plots and all: a Monte Carlo of a radar whose plots (σ = 1) are
/// interpolated to the reference times of a slower one; the variance of the mean of K
/// interpolated values against f/K (1/K the nominal model; each sample's own (1 − α)² + α²
/// taken as independent, about 0.66/K, would claim too little).
#[test]
fn interpolated_noise_variance_factor_matches_a_monte_carlo() {
    use boresight_calibrator::sync::{interpolation_variance_factor, SampleMeasurement};
    let member = |gap_s: f64| SampleMeasurement {
        radar_index: 0,
        slant_range_m: 1e5,
        azimuth_rad: 0.0,
        interpolated: true,
        gap_s,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let normal = Normal::new(0.0, 1.0).unwrap();
    for (t_int, t_ref) in [(4.0, 5.0), (4.0, 4.5), (3.0, 5.0), (5.0, 5.0), (2.0, 5.0)] {
        let factor = interpolation_variance_factor(&member(t_int), t_ref);
        let (runs, samples) = (4000, 120);
        let (mut sum2, mut own) = (0.0, 0.0);
        for run in 0..runs {
            let phase = rng.random_range(0.0..t_int);
            let plots: Vec<f64> = (0..(samples as f64 * t_ref / t_int) as usize + 3)
                .map(|_| normal.sample(&mut rng))
                .collect();
            let mut mean = 0.0;
            for s in 0..samples {
                let t = phase + t_int + s as f64 * t_ref;
                let j = (t / t_int).floor() as usize;
                let alpha = t / t_int - j as f64;
                mean += ((1.0 - alpha) * plots[j] + alpha * plots[j + 1]) / samples as f64;
                if run == 0 {
                    own += ((1.0 - alpha).powi(2) + alpha * alpha) / samples as f64;
                }
            }
            sum2 += mean * mean;
        }
        let var_k = sum2 / runs as f64 * samples as f64;
        println!(
            "plots {t_int} s to {t_ref} s: var of the mean × K = {var_k:.3}, factor {factor:.3}, per-sample (1−α)²+α² {own:.3}"
        );
        // 4000 runs: the variance's relative standard error is 2.2 %.
        assert!((var_k / factor - 1.0).abs() < 0.08, "{t_int} {t_ref}");
    }
    // A measurement as it is, and the floor of a much faster radar.
    assert_eq!(
        interpolation_variance_factor(
            &SampleMeasurement {
                interpolated: false,
                gap_s: 0.0,
                ..member(0.0)
            },
            5.0
        ),
        1.0
    );
    assert_eq!(interpolation_variance_factor(&member(1.0), 12.0), 2.0 / 3.0);
    assert!((interpolation_variance_factor(&member(4.0), 5.0) - 0.807_291_7).abs() < 1e-6);
}
