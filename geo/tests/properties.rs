//! Property tests of the round trips and invariants. Proptest runs from a fixed seed with a
//! fixed case count, so every run checks the same inputs and a failure reproduces as is.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use boresight_geo::{
    gaussian_radius_m, ground_range_m, meridian_radius_m, prime_vertical_radius_m, slant_range_m,
    Azimuth, Ecef, Enu, Geodetic, LocalFrame, Polar, Stereographic,
};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// Metres between two geodetic points along the local axes (no ECEF involved).
fn geodetic_error_m(a: &Geodetic, b: &Geodetic) -> f64 {
    let dlat = (a.lat_rad - b.lat_rad) * (meridian_radius_m(a.lat_rad) + a.alt_m);
    let dl = (a.lon_rad - b.lon_rad + PI).rem_euclid(TAU) - PI;
    let dlon = dl * (prime_vertical_radius_m(a.lat_rad) + a.alt_m) * a.lat_rad.cos();
    dlat.hypot(dlon).hypot(a.alt_m - b.alt_m)
}

fn enu_error_m(a: &Enu, b: &Enu) -> f64 {
    (a.east_m - b.east_m)
        .hypot(a.north_m - b.north_m)
        .hypot(a.up_m - b.up_m)
}

fn geodetic() -> impl Strategy<Value = Geodetic> {
    (-FRAC_PI_2..=FRAC_PI_2, -PI..=PI, -500.0..20_000.0f64).prop_map(|(lat_rad, lon_rad, alt_m)| {
        Geodetic {
            lat_rad,
            lon_rad,
            alt_m,
        }
    })
}

/// An origin and an ENU offset of up to 400 km horizontally, −500 m .. 20 km up.
fn origin_and_offset() -> impl Strategy<Value = (Geodetic, Enu)> {
    (
        -85.0..85.0f64,
        -180.0..180.0f64,
        0.0..3_000.0f64,
        0.0..400_000.0f64,
        0.0..TAU,
        -500.0..20_000.0f64,
    )
        .prop_map(|(lat, lon, alt, d, b, up)| {
            (
                Geodetic::from_degrees(lat, lon, alt),
                Enu {
                    east_m: d * b.sin(),
                    north_m: d * b.cos(),
                    up_m: up,
                },
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2_000,
        rng_seed: RngSeed::Fixed(0x0b0e_5167),
        // The seed is fixed, so nothing needs to be remembered between runs.
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn geodetic_ecef_geodetic(g in geodetic()) {
        let back = g.to_ecef().to_geodetic();
        prop_assert!(geodetic_error_m(&g, &back) < 1e-6, "{:?} -> {:?}", g, back);
    }

    #[test]
    fn ecef_geodetic_ecef(x in -7e6..7e6f64, y in -7e6..7e6f64, z in -7e6..7e6f64) {
        // Anywhere, including deep inside the earth: the reverse transform must invert the forward.
        let p = Ecef { x_m: x, y_m: y, z_m: z };
        let back = p.to_geodetic().to_ecef();
        prop_assert!(back.distance_m(&p) < 1e-6, "{:?} -> {:?}", p, back);
    }

    #[test]
    fn enu_round_trips((o, e) in origin_and_offset()) {
        let f = LocalFrame::new(o);
        prop_assert!(enu_error_m(&f.enu_from_ecef(&f.ecef_from_enu(&e)), &e) < 1e-6);
        prop_assert!(enu_error_m(&f.enu_from_geodetic(&f.geodetic_from_enu(&e)), &e) < 1e-6);
        // Distances are frame-independent.
        let d = f.ecef_from_enu(&e).distance_m(&f.origin_ecef());
        prop_assert!((d - e.norm_m()).abs() < 1e-6);
    }

    #[test]
    fn polar_round_trips((o, e) in origin_and_offset()) {
        let f = LocalFrame::new(o);
        let target = f.ecef_from_enu(&e);
        let p = f.polar_of(&target);
        prop_assert!(p.azimuth.radians() >= 0.0 && p.azimuth.radians() < TAU);
        prop_assert!(f.ecef_from_polar(&p).distance_m(&target) < 1e-6);
        // Built by hand from the parts, the same polar gives the same point.
        let q = Polar { slant_range_m: p.slant_range_m, azimuth: Azimuth::from_degrees(p.azimuth.degrees()), elevation_rad: p.elevation_rad };
        prop_assert!(f.ecef_from_polar(&q).distance_m(&target) < 1e-6);
    }

    #[test]
    fn stereographic_round_trip((o, e) in origin_and_offset()) {
        let s = Stereographic::new(o);
        let f = LocalFrame::new(o);
        let g = f.geodetic_from_enu(&e);
        let back = s.unproject(&s.project(&g), g.alt_m);
        prop_assert!(geodetic_error_m(&g, &back) < 1e-3, "{:?} -> {:?}", g, back);
        prop_assert!(geodetic_error_m(&g, &back) < 1e-6, "{:?} -> {:?}", g, back);
    }

    #[test]
    fn stereographic_scale_grows_like_d2_over_4r2((o, e) in origin_and_offset()) {
        let s = Stereographic::new(o);
        let p = s.project(&LocalFrame::new(o).geodetic_from_enu(&e));
        let r = gaussian_radius_m(o.lat_rad);
        let rho2 = p.x_m * p.x_m + p.y_m * p.y_m;
        let k = s.scale_factor(&p);
        prop_assert!(k >= 1.0 - 1e-12);
        prop_assert!((k - (1.0 + rho2 / (4.0 * r * r))).abs() < 2e-6, "k {}", k);
    }

    #[test]
    fn ground_slant_round_trip(ground in 1_000.0..600_000.0f64, site in -100.0..3_000.0f64,
                               target in 0.0..20_000.0f64, lat in -1.5..1.5f64) {
        let r = gaussian_radius_m(lat);
        let slant = slant_range_m(ground, site, target, r).unwrap();
        let back = ground_range_m(slant, site, target, r).unwrap();
        prop_assert!((back - ground).abs() < 1e-6, "{} -> {} -> {}", ground, slant, back);
    }

    /// The reduction is exact on a sphere: place site and target in 3-D and compare.
    #[test]
    fn ground_range_is_the_arc_on_a_sphere(angle in 0.0..0.1f64, site in -100.0..3_000.0f64,
                                           target in 0.0..20_000.0f64) {
        let r = 6_371_000.0;
        let (a, b) = (r + site, r + target);
        let slant = (a - b * angle.cos()).hypot(b * angle.sin());
        let ground = ground_range_m(slant, site, target, r).unwrap();
        prop_assert!((ground - r * angle).abs() < 1e-5 + 1e-9 * r * angle, "{} vs {}", ground, r * angle);
    }

    #[test]
    fn azimuth_wraps(x in -1e4..1e4f64, y in -1e4..1e4f64) {
        let a = Azimuth::from_radians(x);
        prop_assert!(a.radians() >= 0.0 && a.radians() < TAU);
        prop_assert!(a.degrees() >= 0.0 && a.degrees() < 360.0);
        let b = Azimuth::from_radians(y);
        let d = a.signed_diff_rad(b);
        prop_assert!(d > -PI && d <= PI);
        prop_assert!((d + b.signed_diff_rad(a)).abs() < 1e-12 || (d - PI).abs() < 1e-12);
        // Turning b by (a − b) lands on a.
        prop_assert!(b.offset_rad(d).signed_diff_rad(a).abs() < 1e-12);
        prop_assert!(Azimuth::from_degrees(x).signed_diff_rad(Azimuth::from_radians(x.to_radians())).abs() < 1e-9);
    }

    #[test]
    fn nan_never_panics(x in proptest::num::f64::ANY, y in proptest::num::f64::ANY, z in proptest::num::f64::ANY) {
        let g = Geodetic { lat_rad: x, lon_rad: y, alt_m: z };
        let e = Ecef { x_m: x, y_m: y, z_m: z };
        let _ = g.to_ecef();
        let _ = e.to_geodetic();
        let f = LocalFrame::new(g);
        let _ = f.polar_of(&e);
        let _ = f.geodetic_from_enu(&Enu { east_m: x, north_m: y, up_m: z });
        let s = Stereographic::new(g);
        let p = s.project(&Geodetic { lat_rad: y, lon_rad: x, alt_m: 0.0 });
        let _ = s.unproject(&p, z);
        let _ = s.scale_factor(&p);
        let _ = s.convergence_rad(&p);
        let _ = ground_range_m(x, y, z, 6.4e6);
        let _ = slant_range_m(x, y, z, 6.4e6);
        let _ = Azimuth::from_radians(x).signed_diff_rad(Azimuth::from_degrees(y)).to_string();
    }
}
