//! The system plane's conformal sphere, evaluated for the calibrator's per-sample path.
//!
//! [`boresight_geo::Stereographic`] is the definition of the system plane (PROJ
//! `sterea`); its inverse (`unproject`, `scale_factor` at a plane point) recovers the
//! geodetic latitude with PROJ's fixed-point iteration started 0.2° away, and costs
//! ~0.5 µs. The range-intersection stage needs that inverse up to ten times per sample
//! (starting points, the Simpson scale of every range circle), so it is repeated here
//! with the same constants and formulas, but
//! - the plane → sphere step in algebraic form (no trigonometry besides one `atan2`),
//! - the latitude by Newton's method on the logarithmic form of the Gauss map (no powers),
//!   started from a nearby point whose latitude is known, so it stops after 2–3 steps.
//!
//! Results agree with `Stereographic` to rounding (the test
//! `agrees_with_the_stereographic_plane` checks 1e-13 relative scale and 1e-6 m out to 400 km from the origin).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use boresight_geo::{Geodetic, PlaneXy, Stereographic, WGS84_A_M, WGS84_E2};

/// A Newton step in sin φ below this ends the latitude iteration: it converges
/// quadratically (error after a step of s: ~s² tan φ), so the latitude is then exact to
/// rounding.
const SIN_LAT_TOL: f64 = 1e-9;
/// Iteration cap; a start from a known nearby latitude needs 2–3 steps.
const LAT_MAX_ITER: usize = 20;

/// The constants of [`Stereographic`] (recomputed from its origin by the same formulas,
/// since the geo crate keeps them private).
#[derive(Debug, Clone, Copy)]
pub struct ConformalSphere {
    lon0_rad: f64,
    /// Gauss map exponent C.
    c: f64,
    /// Gauss map constant K, and its logarithm.
    k: f64,
    ln_k: f64,
    /// First eccentricity e.
    e: f64,
    sin_chi0: f64,
    cos_chi0: f64,
    /// Twice the conformal sphere's radius, metres.
    r2_m: f64,
    /// The conformal sphere's radius, metres.
    radius_m: f64,
}

/// ((1 − e sin φ)/(1 + e sin φ))^exp, PROJ's `srat`.
fn srat(e_sin: f64, exp: f64) -> f64 {
    ((1.0 - e_sin) / (1.0 + e_sin)).powf(exp)
}

/// Wraps an angle to [−π, π] as PROJ's `adjlon` (and the geo crate) do.
fn wrap_pi(rad: f64) -> f64 {
    if rad.abs() <= PI {
        rad
    } else {
        let w = (rad + PI).rem_euclid(TAU) - PI;
        if w >= PI {
            w - TAU
        } else {
            w
        }
    }
}

/// A plane point on the conformal sphere: sin χ, cos χ (χ the conformal latitude) and the
/// sphere longitude Λ from the origin's meridian, radians.
#[derive(Debug, Clone, Copy)]
pub struct SpherePoint {
    pub sin_chi: f64,
    pub cos_chi: f64,
    pub lam_rad: f64,
}

impl SpherePoint {
    pub fn chi_rad(&self) -> f64 {
        self.sin_chi.asin()
    }
}

impl ConformalSphere {
    pub fn new(plane: &Stereographic) -> Self {
        let origin = plane.origin();
        let e = WGS84_E2.sqrt();
        let phi0 = origin.lat_rad;
        let (sin_phi0, cos_phi0) = phi0.sin_cos();
        let cos2 = cos_phi0 * cos_phi0;
        let c = (1.0 + WGS84_E2 * cos2 * cos2 / (1.0 - WGS84_E2)).sqrt();
        let chi0 = (sin_phi0 / c).asin();
        let srat0 = srat(e * sin_phi0, 0.5 * c * e);
        let k = if 0.5 * phi0 + FRAC_PI_4 < 1e-10 {
            1.0 / srat0
        } else {
            (0.5 * chi0 + FRAC_PI_4).tan() / ((0.5 * phi0 + FRAC_PI_4).tan().powf(c) * srat0)
        };
        let (sin_chi0, cos_chi0) = chi0.sin_cos();
        let radius_m = plane.sphere_radius_m();
        Self { lon0_rad: origin.lon_rad, c, k, ln_k: k.ln(), e, sin_chi0, cos_chi0, r2_m: 2.0 * radius_m, radius_m }
    }

    /// Inverse stereographic step in algebraic form: with t = ρ/2R (ρ the plane distance
    /// from the origin), the angle c = 2 atan t has cos c = (1 − t²)/(1 + t²) and
    /// sin c / ρ = 2 / (2R (1 + t²)), so no trigonometric call is needed for χ.
    pub fn sphere_of_plane(&self, p: &PlaneXy) -> SpherePoint {
        let (u, v) = (p.x_m / self.r2_m, p.y_m / self.r2_m);
        let t2 = u * u + v * v;
        let inv = 1.0 / (1.0 + t2);
        let sin_chi = (((1.0 - t2) * self.sin_chi0 + 2.0 * v * self.cos_chi0) * inv).clamp(-1.0, 1.0);
        let cos_chi = (1.0 - sin_chi * sin_chi).max(0.0).sqrt();
        let lam_rad = (2.0 * u).atan2(self.cos_chi0 * (1.0 - t2) - 2.0 * v * self.sin_chi0);
        SpherePoint { sin_chi, cos_chi, lam_rad }
    }

    /// Conformal latitude χ of a geodetic latitude (the forward Gauss map).
    pub fn chi_of_lat(&self, lat_rad: f64) -> f64 {
        2.0 * (self.k
            * (0.5 * lat_rad + FRAC_PI_4).tan().powf(self.c)
            * srat(self.e * lat_rad.sin(), 0.5 * self.c * self.e))
        .atan()
            - FRAC_PI_2
    }

    /// Geodetic latitude of the sphere point `s`: sin φ and cos φ.
    ///
    /// The Gauss map in logarithmic form is atanh(sin χ) = ln K + C ψ(φ), with ψ the
    /// isometric latitude atanh(sin φ) − e atanh(e sin φ), whose derivative in sin φ is
    /// (1 − e²)/((1 − sin²φ)(1 − e² sin²φ)). Newton's method on sin φ solves it from
    /// `guess_lat_rad` (a nearby known latitude shifted by χ there) with two logarithms a
    /// step and no powers, where PROJ's fixed-point form costs two `powf` and an `atan` a
    /// step and 5–6 steps. The root is the same; 2 steps from a start 1e-5 rad off.
    pub fn lat_of_sphere(&self, s: &SpherePoint, guess_lat_rad: f64) -> (f64, f64) {
        let target = (s.sin_chi.atanh() - self.ln_k) / self.c;
        let e = self.e;
        let mut sin_lat = if guess_lat_rad.is_finite() { guess_lat_rad.sin() } else { s.sin_chi };
        for _ in 0..LAT_MAX_ITER {
            let (one_s2, one_e2s2) = (1.0 - sin_lat * sin_lat, 1.0 - WGS84_E2 * sin_lat * sin_lat);
            let psi = sin_lat.atanh() - e * (e * sin_lat).atanh();
            let step = (target - psi) * one_s2 * one_e2s2 / (1.0 - WGS84_E2);
            sin_lat = (sin_lat + step).clamp(-1.0, 1.0);
            if !(step.abs() >= SIN_LAT_TOL) {
                break;
            }
        }
        (sin_lat, (1.0 - sin_lat * sin_lat).max(0.0).sqrt())
    }

    /// [`ConformalSphere::lat_of_sphere`] as an angle, radians.
    pub fn lat_of_chi(&self, s: &SpherePoint, guess_lat_rad: f64) -> f64 {
        let (sin_lat, cos_lat) = self.lat_of_sphere(s, guess_lat_rad);
        sin_lat.atan2(cos_lat)
    }

    /// The geodetic point of a plane point at height `alt_m` (as [`Stereographic::unproject`]),
    /// the latitude iteration started from `guess_lat_rad − guess_chi_rad + χ`.
    pub fn unproject_near(&self, p: &PlaneXy, alt_m: f64, guess_lat_rad: f64, guess_chi_rad: f64) -> Geodetic {
        let s = self.sphere_of_plane(p);
        let lat_rad = self.lat_of_chi(&s, s.chi_rad() + (guess_lat_rad - guess_chi_rad));
        Geodetic { lat_rad, lon_rad: wrap_pi(self.lon0_rad + s.lam_rad / self.c), alt_m }
    }

    /// Point scale factor at plane point `p` whose geodetic latitude is `lat_rad` and whose
    /// sphere point is `s` (as [`Stereographic::scale_factor`]):
    /// (1 + ρ²/(2R)²) · R C cos χ / (N cos φ).
    pub fn scale_factor_with(&self, p: &PlaneXy, s: &SpherePoint, lat_rad: f64) -> f64 {
        let (sin_lat, cos_lat) = lat_rad.sin_cos();
        self.scale_factor_sin_cos(p, s, sin_lat, cos_lat)
    }

    /// [`ConformalSphere::scale_factor_with`] from sin φ and cos φ.
    pub fn scale_factor_sin_cos(&self, p: &PlaneXy, s: &SpherePoint, sin_lat: f64, cos_lat: f64) -> f64 {
        let rho2 = p.x_m * p.x_m + p.y_m * p.y_m;
        let k_stereo = 1.0 + rho2 / (self.r2_m * self.r2_m);
        let n = WGS84_A_M / (1.0 - WGS84_E2 * sin_lat * sin_lat).sqrt();
        k_stereo * (self.radius_m * self.c * s.cos_chi / (n * cos_lat))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_the_stereographic_plane() {
        for origin in [(52.0, 5.0), (35.7, 139.7), (-33.9, 18.4), (0.0, 0.0), (78.0, 15.0)] {
            let plane = Stereographic::new(Geodetic::from_degrees(origin.0, origin.1, 0.0));
            let cs = ConformalSphere::new(&plane);
            for i in -6..=6 {
                for j in -6..=6 {
                    let p = PlaneXy { x_m: i as f64 * 50e3 + 1234.5, y_m: j as f64 * 50e3 - 777.0 };
                    let exact = plane.unproject(&p, 9000.0);
                    // Guess from a point 30 km away.
                    let near = plane.unproject(&PlaneXy { x_m: p.x_m + 20e3, y_m: p.y_m - 22e3 }, 0.0);
                    let fast = cs.unproject_near(&p, 9000.0, near.lat_rad, cs.chi_of_lat(near.lat_rad));
                    let dist = fast.to_ecef().distance_m(&exact.to_ecef());
                    assert!(dist < 1e-6, "{origin:?} {p:?} {dist} dlat {} dlon {}", fast.lat_rad - exact.lat_rad, fast.lon_rad - exact.lon_rad);
                    let s = cs.sphere_of_plane(&p);
                    let k = cs.scale_factor_with(&p, &s, fast.lat_rad);
                    let k_exact = plane.scale_factor(&p);
                    assert!((k / k_exact - 1.0).abs() < 1e-13, "{origin:?} {p:?} {k} {k_exact}");
                    // The forward map agrees with the sphere point of the projection.
                    let chi = cs.chi_of_lat(exact.lat_rad);
                    assert!((chi - s.chi_rad()).abs() < 1e-13);
                }
            }
        }
    }
}
