//! The WGS-84 ellipsoid: geodetic ⇄ earth-centred earth-fixed (ECEF) coordinates and the
//! ellipsoid's radii of curvature.

/// Semi-major (equatorial) axis of WGS-84, metres.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// Flattening of WGS-84.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// Semi-minor (polar) axis of WGS-84, metres: a (1 − f).
pub const WGS84_B_M: f64 = WGS84_A_M * (1.0 - WGS84_F);
/// First eccentricity squared of WGS-84: f (2 − f).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// 1 − e² = (1 − f)², computed without the cancellation of `1.0 - WGS84_E2`.
pub const WGS84_ONE_MINUS_E2: f64 = (1.0 - WGS84_F) * (1.0 - WGS84_F);
/// [`WGS84_ONE_MINUS_E2`], short for the formulas below.
const E2M: f64 = WGS84_ONE_MINUS_E2;
/// e⁴.
const E4: f64 = WGS84_E2 * WGS84_E2;
/// Beyond this distance from the centre the earth is a point (GeographicLib's bound, 2a/ε);
/// it keeps the cubic of the reverse transform from overflowing.
const MAX_RADIUS_M: f64 = 2.0 * WGS84_A_M / f64::EPSILON;

/// A position on or near the WGS-84 ellipsoid: geodetic latitude, longitude (east positive) and
/// height above the ellipsoid (not above the geoid / mean sea level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Height above the ellipsoid, metres.
    pub alt_m: f64,
}

impl Geodetic {
    /// From degrees of latitude and longitude and height above the ellipsoid in metres.
    pub fn from_degrees(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self {
            lat_rad: lat_deg.to_radians(),
            lon_rad: lon_deg.to_radians(),
            alt_m,
        }
    }

    pub fn lat_deg(&self) -> f64 {
        self.lat_rad.to_degrees()
    }

    pub fn lon_deg(&self) -> f64 {
        self.lon_rad.to_degrees()
    }

    /// True when all three fields are finite.
    pub fn is_finite(&self) -> bool {
        self.lat_rad.is_finite() && self.lon_rad.is_finite() && self.alt_m.is_finite()
    }

    /// Closed-form forward transform: X = (N + h) cos φ cos λ, Y = (N + h) cos φ sin λ,
    /// Z = (N (1 − e²) + h) sin φ, with N the prime-vertical radius of curvature.
    pub fn to_ecef(&self) -> Ecef {
        let (sin_lat, cos_lat) = self.lat_rad.sin_cos();
        let (sin_lon, cos_lon) = self.lon_rad.sin_cos();
        let n = prime_vertical_radius_m(self.lat_rad);
        let xy = (n + self.alt_m) * cos_lat;
        Ecef {
            x_m: xy * cos_lon,
            y_m: xy * sin_lon,
            z_m: (E2M * n + self.alt_m) * sin_lat,
        }
    }
}

/// Earth-centred, earth-fixed Cartesian coordinates (WGS-84), metres: +x through (0°N, 0°E),
/// +z through the north pole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ecef {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
}

impl Ecef {
    /// Exact (closed-form, no iteration) reverse transform of Vermeille (2002), "Direct
    /// transformation from geocentric coordinates to geodetic coordinates", J. Geodesy 76, with
    /// the cancellation-avoiding rearrangements and the inside-the-evolute cases of Karney's
    /// GeographicLib `Geocentric`. Errors are a few nanometres anywhere outside the earth's
    /// centre region, so round trips are far below the 1e-6 m this crate promises.
    ///
    /// Longitude is in [−π, π]; on the polar axis it is 0. NaN in any field gives NaN out.
    pub fn to_geodetic(&self) -> Geodetic {
        let (x, y, z) = (self.x_m, self.y_m, self.z_m);
        let mut r = x.hypot(y);
        let (mut sin_lon, mut cos_lon) = if r != 0.0 { (y / r, x / r) } else { (0.0, 1.0) };
        let mut alt_m = r.hypot(z); // distance to the centre for now
        let (sin_lat, cos_lat);
        if alt_m > MAX_RADIUS_M {
            // So far away that the earth is a point; halve to keep hypot finite.
            r = (x / 2.0).hypot(y / 2.0);
            if r != 0.0 {
                sin_lon = (y / 2.0) / r;
                cos_lon = (x / 2.0) / r;
            }
            let h = (z / 2.0).hypot(r);
            sin_lat = (z / 2.0) / h;
            cos_lat = r / h;
        } else {
            let p = (r / WGS84_A_M).powi(2);
            let q = E2M * (z / WGS84_A_M).powi(2);
            let rr = (p + q - E4) / 6.0;
            if !(E4 * q == 0.0 && rr <= 0.0) {
                // S = r³ s and T = r t of Vermeille, multiplied out so r = 0 cannot divide.
                let s = E4 * p * q / 4.0;
                let r2 = rr * rr;
                let r3 = rr * r2;
                let disc = s * (2.0 * r3 + s);
                let mut u = rr;
                if disc >= 0.0 {
                    let mut t3 = s + r3;
                    // The sign of the root that maximises |T³| avoids cancellation; u is unchanged.
                    t3 += if t3 < 0.0 { -disc.sqrt() } else { disc.sqrt() };
                    let t = t3.cbrt();
                    u += t + if t != 0.0 { r2 / t } else { 0.0 };
                } else {
                    // Complex T; the real u comes from the trigonometric form of the cubic.
                    let ang = (-disc).sqrt().atan2(-(s + r3));
                    u += 2.0 * rr * (ang / 3.0).cos();
                }
                let v = (u * u + E4 * q).sqrt();
                // u + v without cancellation when u < 0.
                let uv = if u < 0.0 { E4 * q / (v - u) } else { u + v };
                // Round-off in uv − q must not make w negative.
                let w = (WGS84_E2 * (uv - q) / (2.0 * v)).max(0.0);
                let k = uv / ((uv + w * w).sqrt() + w);
                let k2 = k + WGS84_E2;
                let d = k * r / k2;
                let h = (z / k).hypot(r / k2);
                sin_lat = (z / k) / h;
                cos_lat = (r / k2) / h;
                alt_m = (1.0 - E2M / k) * d.hypot(z);
            } else {
                // On the equatorial plane inside the evolute (within ~43 km of the centre):
                // the general formulas give 0/0, so take their limit.
                let zz = ((E4 - p) / E2M).sqrt();
                let xx = p.sqrt();
                let h = zz.hypot(xx);
                sin_lat = if z < 0.0 { -zz / h } else { zz / h };
                cos_lat = xx / h;
                alt_m = -WGS84_A_M * E2M * h / WGS84_E2;
            }
        }
        Geodetic {
            lat_rad: sin_lat.atan2(cos_lat),
            lon_rad: sin_lon.atan2(cos_lon),
            alt_m,
        }
    }

    /// Straight-line (chord) distance, metres.
    pub fn distance_m(&self, other: &Ecef) -> f64 {
        let dx = self.x_m - other.x_m;
        let dy = self.y_m - other.y_m;
        let dz = self.z_m - other.z_m;
        (dx * dx + dy * dy + dz * dz).sqrt()
    }

    /// Distance from the earth's centre, metres.
    pub fn norm_m(&self) -> f64 {
        self.x_m.hypot(self.y_m).hypot(self.z_m)
    }

    /// True when all three fields are finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.z_m.is_finite()
    }
}

/// Prime-vertical radius of curvature N = a / √(1 − e² sin² φ), metres.
pub fn prime_vertical_radius_m(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    WGS84_A_M / (1.0 - WGS84_E2 * s * s).sqrt()
}

/// Meridional radius of curvature M = a (1 − e²) / (1 − e² sin² φ)^{3/2}, metres.
pub fn meridian_radius_m(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    let w2 = 1.0 - WGS84_E2 * s * s;
    WGS84_A_M * E2M / (w2 * w2.sqrt())
}

/// Mean radius of curvature sqrt(M N) of the ellipsoid at a latitude:
/// a √(1 − e²) / (1 − e² sin² φ), metres. This is the radius of the Gaussian conformal sphere
/// of the system plane, and the earth radius to use for slant ⇄ ground range at a site.
pub fn gaussian_radius_m(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    WGS84_A_M * E2M.sqrt() / (1.0 - WGS84_E2 * s * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Position difference of two geodetic points in metres along the ellipsoid's local axes
    /// (lat error · M, lon error · N cos φ, height error), without going through ECEF.
    fn geodetic_error_m(a: &Geodetic, b: &Geodetic) -> f64 {
        let dlat = (a.lat_rad - b.lat_rad) * (meridian_radius_m(a.lat_rad) + a.alt_m);
        let mut dl = a.lon_rad - b.lon_rad;
        dl = (dl + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        let dlon = dl * (prime_vertical_radius_m(a.lat_rad) + a.alt_m) * a.lat_rad.cos();
        let dalt = a.alt_m - b.alt_m;
        (dlat * dlat + dlon * dlon + dalt * dalt).sqrt()
    }

    #[test]
    fn known_points() {
        let eq = Geodetic::from_degrees(0.0, 0.0, 0.0).to_ecef();
        assert_eq!(
            eq,
            Ecef {
                x_m: WGS84_A_M,
                y_m: 0.0,
                z_m: 0.0
            }
        );
        let east = Geodetic::from_degrees(0.0, 90.0, 100.0).to_ecef();
        assert!(east.x_m.abs() < 1e-9 && (east.y_m - (WGS84_A_M + 100.0)).abs() < 1e-9);
        let pole = Geodetic::from_degrees(90.0, 0.0, 0.0).to_ecef();
        assert!(pole.x_m.abs() < 1e-9 && (pole.z_m - WGS84_B_M).abs() < 1e-9);
        let g = Ecef {
            x_m: 0.0,
            y_m: 0.0,
            z_m: -WGS84_B_M - 20.0,
        }
        .to_geodetic();
        assert_eq!((g.lat_deg(), g.lon_rad), (-90.0, 0.0));
        assert!((g.alt_m - 20.0).abs() < 1e-9);
        // Frankfurt: pymap3d 3.2.0 geodetic2ecef(50.03, 8.57, 111.0).
        let fra = Geodetic::from_degrees(50.03, 8.57, 111.0).to_ecef();
        let expected = Ecef {
            x_m: 4_059_540.203_234_777,
            y_m: 611_773.717_955_530_5,
            z_m: 4_865_018.342_176_225,
        };
        assert!(fra.distance_m(&expected) < 1e-8, "{fra:?}");
    }

    #[test]
    fn geodetic_ecef_round_trip_grid_including_poles_and_antimeridian() {
        let lats = [
            -90.0,
            -89.999_999,
            -64.0,
            -33.9,
            -1e-9,
            0.0,
            1e-9,
            45.0,
            50.03,
            89.999_999,
            90.0,
        ];
        let lons = [
            -180.0,
            -179.999_999,
            -21.0,
            0.0,
            8.57,
            151.2,
            179.999_999,
            180.0,
        ];
        let alts = [-500.0, 0.0, 30.0, 13_000.0, 20_000.0];
        let mut worst = 0.0_f64;
        for &lat in &lats {
            for &lon in &lons {
                for &alt in &alts {
                    let g = Geodetic::from_degrees(lat, lon, alt);
                    let back = g.to_ecef().to_geodetic();
                    let err = geodetic_error_m(&g, &back);
                    worst = worst.max(err);
                    assert!(err < 1e-6, "{g:?} -> {back:?}: {err} m");
                    // Away from the poles longitude itself survives (±180° may flip sign).
                    if lat.abs() < 89.0 {
                        let dl = (g.lon_rad - back.lon_rad).abs();
                        assert!(dl < 1e-14 || (dl - std::f64::consts::TAU).abs() < 1e-14);
                    }
                }
            }
        }
        assert!(worst < 1e-7, "worst {worst}");
    }

    #[test]
    fn reverse_is_exact_far_from_and_near_the_surface() {
        // Deep below (inside the evolute), high above, and at the centre: ECEF → geodetic → ECEF
        // must give back the point even where the geodetic height is not unique.
        let points = [
            Ecef {
                x_m: 0.0,
                y_m: 0.0,
                z_m: 0.0,
            },
            Ecef {
                x_m: 10_000.0,
                y_m: 0.0,
                z_m: 0.0,
            },
            Ecef {
                x_m: 10_000.0,
                y_m: 5_000.0,
                z_m: 1.0,
            },
            Ecef {
                x_m: 30_000.0,
                y_m: -2_000.0,
                z_m: -10_000.0,
            },
            Ecef {
                x_m: 1_000_000.0,
                y_m: 2_000_000.0,
                z_m: 3_000_000.0,
            },
            Ecef {
                x_m: 42_164_000.0,
                y_m: 0.0,
                z_m: 0.0,
            },
            Ecef {
                x_m: -4e8,
                y_m: 2e8,
                z_m: 1e8,
            },
        ];
        for p in points {
            let g = p.to_geodetic();
            assert!(g.is_finite(), "{p:?} -> {g:?}");
            let back = g.to_ecef();
            assert!(
                back.distance_m(&p) < 1e-6 * (1.0 + p.norm_m() / 1e7),
                "{p:?} -> {g:?} -> {back:?}"
            );
        }
        // Too far for the cubic: still finite, height ≈ distance.
        let g = Ecef {
            x_m: 1e300,
            y_m: 1e300,
            z_m: 0.0,
        }
        .to_geodetic();
        assert!(g.lat_rad.abs() < 1e-12 && (g.lon_deg() - 45.0).abs() < 1e-12);
        assert!(g.alt_m > 1e300);
    }

    #[test]
    fn nan_in_nan_out() {
        let g = Ecef {
            x_m: f64::NAN,
            y_m: 1.0,
            z_m: 2.0,
        }
        .to_geodetic();
        assert!(g.lat_rad.is_nan() && g.alt_m.is_nan());
        let g = Ecef {
            x_m: 1.0,
            y_m: 1.0,
            z_m: f64::NAN,
        }
        .to_geodetic();
        assert!(g.lat_rad.is_nan() && g.alt_m.is_nan());
        let e = Geodetic {
            lat_rad: f64::NAN,
            lon_rad: 0.0,
            alt_m: 0.0,
        }
        .to_ecef();
        assert!(e.x_m.is_nan() && e.z_m.is_nan());
        let inf = Ecef {
            x_m: f64::INFINITY,
            y_m: 0.0,
            z_m: 0.0,
        }
        .to_geodetic();
        assert!(!inf.is_finite());
        assert!(gaussian_radius_m(f64::NAN).is_nan());
    }

    #[test]
    fn radii_of_curvature() {
        // Equator: M = a(1−e²), N = a, √(MN) = a√(1−e²) = b. Pole: M = N = a²/b.
        assert!((gaussian_radius_m(0.0) - WGS84_B_M).abs() < 1e-6);
        let polar = WGS84_A_M * WGS84_A_M / WGS84_B_M;
        assert!((gaussian_radius_m(std::f64::consts::FRAC_PI_2) - polar).abs() < 1e-6);
        for lat_deg in [-70.0, -33.9, 0.0, 12.0, 50.03, 64.0] {
            let lat = f64::to_radians(lat_deg);
            let mn = (meridian_radius_m(lat) * prime_vertical_radius_m(lat)).sqrt();
            assert!((gaussian_radius_m(lat) - mn).abs() < 1e-6, "{lat_deg}");
        }
    }
}
