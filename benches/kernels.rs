//! Criterion benchmarks of boresight's kernels, so that regressions show:
//! range intersection (M1–M5, the calibrator's `intersection` module, on the WGS-84 earth
//! and as plane constructions), one update of each bias estimator, one IMM predict + gate +
//! update in the integrator, the wire validation every consumer runs on every plot, and the
//! whole calibrator engine per synchronized sample on the default scenario's simulated stream.

use boresight_calibrator::earth::SiteGeometry;
use boresight_calibrator::estimator::{
    BiasEstimator, EstimatorSample, RadarObservation, RunningMeanEstimator, WeightedEstimator,
};
use boresight_calibrator::intersection::{
    intersect_circles, m2_extend, m3_midpoint, m4_incenter, m5_midpoint_of_incenters,
    reference_point, Circle,
};
use boresight_calibrator::sync::SampleMeasurement;
use boresight_calibrator::{Calibrator, CalibratorConfig, IntersectionConfig};
use boresight_geo::{Ecef, PlaneXy, Stereographic};
use boresight_integrator::gate::{ChiSquareGate, Gate};
use boresight_integrator::predictor::{ImmPredictor, MotionModel, Predictor};
use boresight_integrator::updater::{ImmKalmanUpdater, Updater};
use boresight_integrator::{GaussianState, ImmState, Measurement, PlotOrigin};
use boresight_scenario::Scenario;
use boresight_simulator::SimulatedRun;
use boresight_wire::PlotCheck;
use boresight_wire::{Plot, PlotBatchHeader, PlotFlags, RadarSet};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use std::hint::black_box;
use std::time::{Duration, Instant};

struct Earth {
    plane: Stereographic,
    sites: Vec<SiteGeometry>,
    truth: Ecef,
    altitude_m: f64,
}

/// The default scenario's three radars and an aircraft at FL330 seen by all of them.
fn earth() -> Earth {
    let s = Scenario::embedded_default();
    let plane = s.system_plane();
    let sites = s
        .sites()
        .iter()
        .enumerate()
        .map(|(i, site)| {
            SiteGeometry::new(i, site, &plane).expect("default scenario sites are valid")
        })
        .collect();
    let altitude_m = 10_058.4;
    let truth = plane
        .unproject(
            &PlaneXy {
                x_m: 60_000.0,
                y_m: 40_000.0,
            },
            altitude_m,
        )
        .to_ecef();
    Earth {
        plane,
        sites,
        truth,
        altitude_m,
    }
}

fn measure(e: &Earth, radars: &[usize], range_offset_m: f64) -> Vec<SampleMeasurement> {
    radars
        .iter()
        .map(|&i| {
            let p = e.sites[i].polar_of(&e.truth);
            SampleMeasurement {
                radar_index: i,
                slant_range_m: p.slant_range_m + range_offset_m,
                azimuth_rad: p.azimuth.radians(),
                interpolated: false,
                gap_s: 0.0,
            }
        })
        .collect()
}

fn range_intersection(c: &mut Criterion) {
    let e = earth();
    let cfg = IntersectionConfig::default();
    let mut g = c.benchmark_group("range_intersection");
    let two = measure(&e, &[0, 1], 0.0);
    g.bench_function("M1 two radars on the earth", |b| {
        b.iter(|| {
            reference_point(
                black_box(&two),
                e.altitude_m,
                &e.sites,
                &e.plane,
                None,
                &cfg,
            )
        })
    });
    let apart = measure(&e, &[0, 1], -75.0);
    g.bench_function("M2 apart circles on the earth", |b| {
        b.iter(|| {
            reference_point(
                black_box(&apart),
                e.altitude_m,
                &e.sites,
                &e.plane,
                None,
                &cfg,
            )
        })
    });
    let three = measure(&e, &[0, 1, 2], 0.0);
    g.bench_function("M4 three radars on the earth", |b| {
        b.iter(|| {
            reference_point(
                black_box(&three),
                e.altitude_m,
                &e.sites,
                &e.plane,
                None,
                &cfg,
            )
        })
    });
    let xy = |x: f64, y: f64| PlaneXy { x_m: x, y_m: y };
    let c1 = Circle {
        centre: xy(0.0, 0.0),
        radius_m: 100_000.0,
        sigma_m: 50.0,
    };
    let c2 = Circle {
        centre: xy(120_000.0, 0.0),
        radius_m: 90_000.0,
        sigma_m: 60.0,
    };
    let c3 = Circle {
        centre: xy(120_000.0, 0.0),
        radius_m: 19_900.0,
        sigma_m: 60.0,
    };
    g.bench_function("M1 plane circle intersection", |b| {
        b.iter(|| intersect_circles(black_box(&c1), black_box(&c2)))
    });
    g.bench_function("M2 plane extension", |b| {
        b.iter(|| m2_extend(black_box(&c1), black_box(&c3), 3.0))
    });
    let (a, a2, bb, cc) = (xy(0.0, 0.0), xy(10.0, 5.0), xy(3.0, 4.0), xy(4.0, 0.0));
    g.bench_function("M3 midpoint", |b| {
        b.iter(|| m3_midpoint(black_box(&a), black_box(&a2)))
    });
    g.bench_function("M4 incenter", |b| {
        b.iter(|| m4_incenter(black_box(&a), black_box(&bb), black_box(&cc)))
    });
    g.bench_function("M5 midpoint of incenters", |b| {
        b.iter(|| {
            m5_midpoint_of_incenters(
                black_box(&a),
                black_box(&a2),
                black_box(&bb),
                black_box(&cc),
            )
        })
    });
    g.finish();
}

fn estimator_sample() -> EstimatorSample {
    let obs = |i: usize, g: [f64; 2]| RadarObservation {
        radar_index: i,
        contributes: true,
        m6_correction_rad: -0.004,
        range_residual_m: 12.0,
        azimuth_residual_rad: 0.004,
        range_gradient: [g[0], g[1]],
        azimuth_gradient: [g[1] * 1e-5, -g[0] * 1e-5],
        sigma_range_m: 50.0,
        sigma_azimuth_rad: 0.08f64.to_radians(),
        ..RadarObservation::default()
    };
    EstimatorSample {
        t_ns: 1,
        observations: vec![
            obs(0, [0.8, 0.6]),
            obs(1, [-0.7, 0.7]),
            obs(2, [0.1, -0.99]),
        ],
        ..EstimatorSample::default()
    }
}

fn estimators(c: &mut Criterion) {
    let sample = estimator_sample();
    let mut g = c.benchmark_group("estimator_update");
    let mut weighted = WeightedEstimator::new(3, 1e-12);
    g.bench_function("weighted", |b| {
        b.iter(|| weighted.update(black_box(&sample), 1.0))
    });
    let mut mean = RunningMeanEstimator::new(3);
    g.bench_function("running mean", |b| {
        b.iter(|| mean.update(black_box(&sample), 1.0))
    });
    g.finish();
}

fn gate_and_update(c: &mut Criterion) {
    let turn = |w: f64| MotionModel::CoordinatedTurn {
        turn_rate_rad_s: w,
        accel_psd_m2_per_s3: 50.0,
    };
    let rate = 2.5f64.to_radians();
    let predictor = ImmPredictor {
        models: [
            MotionModel::ConstantVelocity {
                accel_psd_m2_per_s3: 1.0,
            },
            turn(rate),
            turn(-rate),
        ],
        quiet_mean_s: 60.0,
        turn_mean_s: 30.0,
    };
    let g0 = GaussianState {
        x: Vector4::new(60_000.0, 40_000.0, 150.0, 180.0),
        p: Matrix4::from_diagonal(&Vector4::new(400.0, 400.0, 25.0, 25.0)),
        t_utc_ns: 1_000_000_000,
    };
    let prior = ImmState::uniform(g0, predictor.stationary());
    let t = 5_000_000_000;
    let m = Measurement {
        z: Vector2::new(60_610.0, 40_715.0),
        r: Matrix2::new(2_500.0, 300.0, 300.0, 9_000.0),
        t_utc_ns: t,
        origin: PlotOrigin {
            radar_id: 1,
            radar_index: 0,
            sequence: 1,
            published_mono_ns: 0,
            truth_id: 0,
            mode_s_address: None,
            altitude_m: Some(10_000.0),
            ..Default::default()
        },
    };
    let gate = ChiSquareGate::from_probability(0.99).expect("valid probability");
    let mut g = c.benchmark_group("integrator");
    g.bench_function("IMM predict", |b| {
        b.iter(|| predictor.predict(black_box(&prior), t))
    });
    let predicted = predictor.predict(&prior, t);
    g.bench_function("gate + update", |b| {
        b.iter(|| {
            let mps = ImmKalmanUpdater.predict_measurement(black_box(&predicted), &m)?;
            mps.iter()
                .any(|mp| gate.gate(mp).is_some())
                .then(|| ImmKalmanUpdater.update(&predicted, &m))
                .flatten()
        })
    });
    g.finish();
}

fn wire_validation(c: &mut Criterion) {
    let radars = RadarSet::new([1, 2, 3]);
    let plot = Plot {
        measured_utc_ns: 1_780_315_080_000_000_000,
        sequence: 1,
        slant_range_m: 92_600.0,
        azimuth_rad: 0.75,
        radar_id: 2,
        flight_level_qfl: 1400,
        mode_s_address: 0x3C_660C,
        mode_3a: 0o1234,
        truth_id: 1,
        flags: PlotFlags::SSR
            | PlotFlags::MODE_S_VALID
            | PlotFlags::MODE_3A_VALID
            | PlotFlags::FLIGHT_LEVEL_VALID
            | PlotFlags::SIMULATED,
        ..Plot::default()
    };
    let header = PlotBatchHeader {
        watermark_utc_ns: plot.measured_utc_ns,
        radar_id: 2,
        plot_count: 1,
        ..Default::default()
    };
    let mut g = c.benchmark_group("wire_validation");
    g.bench_function("plot", |b| b.iter(|| black_box(&plot).validate(&radars)));
    g.bench_function("batch header", |b| {
        b.iter(|| black_box(&header).validate(&radars, 1))
    });
    let mut check = PlotCheck::new(radars.clone());
    let mut p = plot;
    g.bench_function("plot + order check", |b| {
        b.iter(|| {
            p.sequence += 1;
            p.measured_utc_ns += 1;
            check.check(black_box(&p))
        })
    });
    g.finish();
}

/// The calibrator engine (validation, synchronization, M1–M6, gates, both estimators and the
/// CRLB) on the default scenario's first 300 s of simulated plots, all radars merged in
/// measurement-time order as the role feeds them: the time per synchronized sample formed
/// (plots that complete no sample are included in it).
fn calibrator_engine(c: &mut Criterion) {
    let mut s = Scenario::embedded_default();
    s.duration_s = s.duration_s.min(300.0);
    let plots = SimulatedRun::of(&s).plots;
    let run = || {
        let mut cal = Calibrator::new(s.sites(), s.origin, CalibratorConfig::default())
            .expect("default configuration");
        let mut check = cal.plot_check().expect("a new engine's check");
        for p in plots.iter().filter(|p| check.check(black_box(p)).is_ok()) {
            let _ = cal.process_plot(p);
        }
        cal.flush();
        cal
    };
    let samples = run().stats().samples_formed.max(1);
    let mut g = c.benchmark_group("calibrator_engine");
    g.sample_size(10);
    g.bench_function(
        format!(
            "calibrator engine per sample ({samples} samples, {} plots)",
            plots.len()
        ),
        |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let start = Instant::now();
                    black_box(run());
                    total += start.elapsed();
                }
                total / samples as u32
            })
        },
    );
    g.finish();
}

criterion_group!(
    kernels,
    range_intersection,
    estimators,
    gate_and_update,
    wire_validation,
    calibrator_engine
);
criterion_main!(kernels);
