//! Local east-north-up tangent frames and the radar's view of a target from one.

use crate::azimuth::Azimuth;
use crate::polar::Polar;
use crate::wgs84::{Ecef, Geodetic};

/// A position in a local east-north-up frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Enu {
    pub east_m: f64,
    pub north_m: f64,
    pub up_m: f64,
}

impl Enu {
    /// Distance from the frame's origin, metres.
    pub fn norm_m(&self) -> f64 {
        self.east_m.hypot(self.north_m).hypot(self.up_m)
    }

    /// Distance from the origin's vertical axis (in the tangent plane), metres.
    pub fn horizontal_m(&self) -> f64 {
        self.east_m.hypot(self.north_m)
    }
}

/// Local east-north-up tangent frame at a point (a radar site or the scenario origin).
///
/// Up is the ellipsoid normal at the origin (geodetic, not geocentric, vertical); north is the
/// meridian direction at the origin. The frame is the one pymap3d's `geodetic2enu` uses.
#[derive(Debug, Clone, Copy)]
pub struct LocalFrame {
    origin: Geodetic,
    origin_ecef: Ecef,
    /// Rows: east, north, up unit vectors in ECEF.
    rot: [[f64; 3]; 3],
}

impl LocalFrame {
    pub fn new(origin: Geodetic) -> Self {
        let (sin_lat, cos_lat) = origin.lat_rad.sin_cos();
        let (sin_lon, cos_lon) = origin.lon_rad.sin_cos();
        let rot = [
            [-sin_lon, cos_lon, 0.0],
            [-sin_lat * cos_lon, -sin_lat * sin_lon, cos_lat],
            [cos_lat * cos_lon, cos_lat * sin_lon, sin_lat],
        ];
        Self {
            origin,
            origin_ecef: origin.to_ecef(),
            rot,
        }
    }

    pub fn origin(&self) -> Geodetic {
        self.origin
    }

    pub fn origin_ecef(&self) -> Ecef {
        self.origin_ecef
    }

    /// ENU = R (p − origin), R the rows of [`LocalFrame::rotation`].
    pub fn enu_from_ecef(&self, p: &Ecef) -> Enu {
        let d = [
            p.x_m - self.origin_ecef.x_m,
            p.y_m - self.origin_ecef.y_m,
            p.z_m - self.origin_ecef.z_m,
        ];
        let r = &self.rot;
        let dot = |row: &[f64; 3]| row[0] * d[0] + row[1] * d[1] + row[2] * d[2];
        Enu {
            east_m: dot(&r[0]),
            north_m: dot(&r[1]),
            up_m: dot(&r[2]),
        }
    }

    /// ECEF = origin + Rᵀ ENU.
    pub fn ecef_from_enu(&self, e: &Enu) -> Ecef {
        let r = &self.rot;
        let col = |i: usize| r[0][i] * e.east_m + r[1][i] * e.north_m + r[2][i] * e.up_m;
        Ecef {
            x_m: self.origin_ecef.x_m + col(0),
            y_m: self.origin_ecef.y_m + col(1),
            z_m: self.origin_ecef.z_m + col(2),
        }
    }

    pub fn enu_from_geodetic(&self, g: &Geodetic) -> Enu {
        self.enu_from_ecef(&g.to_ecef())
    }

    pub fn geodetic_from_enu(&self, e: &Enu) -> Geodetic {
        self.ecef_from_enu(e).to_geodetic()
    }

    /// Slant range, azimuth (clockwise from north, in this frame) and elevation of a target seen from the origin.
    ///
    /// Straight-line geometry, no refraction. At the origin itself (zero range) the azimuth and
    /// elevation are 0.
    pub fn polar_of(&self, target: &Ecef) -> Polar {
        polar_from_enu(&self.enu_from_ecef(target))
    }

    /// Inverse of [`LocalFrame::polar_of`].
    pub fn ecef_from_polar(&self, polar: &Polar) -> Ecef {
        self.ecef_from_enu(&enu_from_polar(polar))
    }

    /// Unit vectors of the frame's east/north/up axes expressed in ECEF (rows), for Jacobians.
    /// `enu = R · (ecef − origin_ecef)`, so R is ∂enu/∂ecef and Rᵀ is ∂ecef/∂enu.
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        self.rot
    }
}

/// Slant range, azimuth and elevation of an ENU offset.
pub fn polar_from_enu(e: &Enu) -> Polar {
    let horizontal = e.horizontal_m();
    Polar {
        slant_range_m: horizontal.hypot(e.up_m),
        azimuth: Azimuth::from_radians(e.east_m.atan2(e.north_m)),
        elevation_rad: e.up_m.atan2(horizontal),
    }
}

/// ENU offset of a slant range, azimuth and elevation.
pub fn enu_from_polar(p: &Polar) -> Enu {
    let (sin_el, cos_el) = p.elevation_rad.sin_cos();
    let (sin_az, cos_az) = p.azimuth.radians().sin_cos();
    let horizontal = p.slant_range_m * cos_el;
    Enu {
        east_m: horizontal * sin_az,
        north_m: horizontal * cos_az,
        up_m: p.slant_range_m * sin_el,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn origins() -> Vec<Geodetic> {
        vec![
            Geodetic::from_degrees(50.03, 8.57, 111.0),
            Geodetic::from_degrees(-33.9, 151.2, 6.0),
            Geodetic::from_degrees(64.0, -21.0, 50.0),
            Geodetic::from_degrees(-16.0, 179.9, 0.0),
            Geodetic::from_degrees(89.99, 0.0, 0.0),
            Geodetic::from_degrees(0.0, 0.0, -30.0),
        ]
    }

    #[test]
    fn origin_and_vertical() {
        for o in origins() {
            let f = LocalFrame::new(o);
            let e = f.enu_from_geodetic(&o);
            assert!(e.norm_m() < 1e-8, "{e:?}");
            let above = Geodetic {
                alt_m: o.alt_m + 1_000.0,
                ..o
            };
            let e = f.enu_from_geodetic(&above);
            assert!(
                e.east_m.abs() < 1e-8 && e.north_m.abs() < 1e-8 && (e.up_m - 1_000.0).abs() < 1e-8
            );
            assert_eq!(f.origin(), o);
            assert_eq!(f.origin_ecef(), o.to_ecef());
        }
    }

    #[test]
    fn rotation_is_orthonormal_and_right_handed() {
        for o in origins() {
            let r = LocalFrame::new(o).rotation();
            for i in 0..3 {
                for j in 0..3 {
                    let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-15);
                }
            }
            // east × north = up
            let c = [
                r[0][1] * r[1][2] - r[0][2] * r[1][1],
                r[0][2] * r[1][0] - r[0][0] * r[1][2],
                r[0][0] * r[1][1] - r[0][1] * r[1][0],
            ];
            for k in 0..3 {
                assert!((c[k] - r[2][k]).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn enu_round_trip() {
        let mut worst = 0.0_f64;
        for o in origins() {
            let f = LocalFrame::new(o);
            for i in 0..200 {
                let t = i as f64;
                let e = Enu {
                    east_m: 400_000.0 * (0.37 * t).sin(),
                    north_m: 400_000.0 * (0.23 * t).cos(),
                    up_m: -500.0 + 100.0 * t,
                };
                let back = f.enu_from_ecef(&f.ecef_from_enu(&e));
                let err = (back.east_m - e.east_m)
                    .hypot(back.north_m - e.north_m)
                    .hypot(back.up_m - e.up_m);
                let back_g = f.enu_from_geodetic(&f.geodetic_from_enu(&e));
                let err_g = (back_g.east_m - e.east_m)
                    .hypot(back_g.north_m - e.north_m)
                    .hypot(back_g.up_m - e.up_m);
                worst = worst.max(err).max(err_g);
            }
        }
        assert!(worst < 1e-6, "{worst}");
    }

    #[test]
    fn polar_directions_and_round_trip() {
        let f = LocalFrame::new(Geodetic::from_degrees(50.03, 8.57, 111.0));
        let at = |e: f64, n: f64, u: f64| {
            f.polar_of(&f.ecef_from_enu(&Enu {
                east_m: e,
                north_m: n,
                up_m: u,
            }))
        };
        let north = at(0.0, 10_000.0, 0.0);
        assert!((north.slant_range_m - 10_000.0).abs() < 1e-8);
        assert!(north.azimuth.signed_diff_rad(Azimuth::NORTH).abs() < 1e-12);
        assert!(north.elevation_rad.abs() < 1e-12);
        let east = at(10_000.0, 0.0, 0.0);
        assert!((east.azimuth.radians() - FRAC_PI_2).abs() < 1e-12);
        let south = at(0.0, -10_000.0, 0.0);
        assert!((south.azimuth.radians() - PI).abs() < 1e-12);
        let west_up = at(-10_000.0, 0.0, 10_000.0);
        assert!((west_up.azimuth.radians() - 1.5 * PI).abs() < 1e-12);
        assert!((west_up.elevation_rad - PI / 4.0).abs() < 1e-12);
        // A target on the ellipsoid 200 km away is below the tangent plane (earth curvature).
        let far = f.origin();
        let far = Geodetic {
            lat_rad: far.lat_rad + 200_000.0 / 6.37e6,
            alt_m: 0.0,
            ..far
        };
        assert!(f.polar_of(&far.to_ecef()).elevation_rad < 0.0);

        for i in 0..100 {
            let p = Polar {
                slant_range_m: 1.0 + 4_000.0 * i as f64,
                azimuth: Azimuth::from_degrees(7.3 * i as f64),
                elevation_rad: (0.01 * i as f64 - 0.3).to_radians() * 10.0,
            };
            let q = f.polar_of(&f.ecef_from_polar(&p));
            assert!((q.slant_range_m - p.slant_range_m).abs() < 1e-6);
            assert!(q.azimuth.signed_diff_rad(p.azimuth).abs() < 1e-9);
            assert!((q.elevation_rad - p.elevation_rad).abs() < 1e-9);
        }
        // At the origin itself the direction is conventionally north, level.
        let zero = f.polar_of(&f.origin_ecef());
        assert_eq!(zero.slant_range_m, 0.0);
        assert_eq!((zero.azimuth.radians(), zero.elevation_rad), (0.0, 0.0));
    }

    #[test]
    fn nan_does_not_panic() {
        let f = LocalFrame::new(Geodetic::from_degrees(50.0, 8.0, 0.0));
        let p = f.polar_of(&Ecef {
            x_m: f64::NAN,
            y_m: 0.0,
            z_m: 0.0,
        });
        assert!(p.slant_range_m.is_nan() && p.azimuth.radians().is_nan());
        let g = f.geodetic_from_enu(&Enu {
            east_m: 0.0,
            north_m: f64::NAN,
            up_m: 0.0,
        });
        assert!(g.lat_rad.is_nan());
        let nf = LocalFrame::new(Geodetic {
            lat_rad: f64::NAN,
            lon_rad: 0.0,
            alt_m: 0.0,
        });
        assert!(nf
            .enu_from_geodetic(&Geodetic::from_degrees(1.0, 1.0, 1.0))
            .up_m
            .is_nan());
    }
}
