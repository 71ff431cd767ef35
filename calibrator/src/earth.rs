//! Exact geometry on the WGS-84 earth: where a radar site stands, where a
//! measurement puts the aircraft, and the point at the aircraft's reported
//! altitude that has given slant ranges from given sites.
//!
//! Measurement model (the one every part of the calibrator assumes, and the one a
//! simulator must use): a radar at geodetic site S measures the straight-line
//! *slant* range |P − S| between ECEF points and the azimuth of P in its own
//! geodetic east-north-up frame (clockwise from north) plus its alignment error;
//! the aircraft reports its altitude as height above the ellipsoid
//! ([`boresight_wire::Plot::altitude_m`]). Refraction is not modelled.

use boresight_geo::{
    gaussian_radius_m, Azimuth, Ecef, Enu, Geodetic, LocalFrame, PlaneXy, Polar, Stereographic,
};
use boresight_wire::{RadarId, RadarSite};

use crate::config::ConfigError;

/// Why a geometric construction has no answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EarthError {
    /// The slant range cannot reach the reported altitude from this site.
    #[error("slant range does not reach the reported altitude")]
    Unreachable,
    /// An iteration did not settle (degenerate geometry).
    #[error("iteration did not converge")]
    NoConvergence,
    /// A non-finite number came in or out.
    #[error("non-finite value")]
    NonFinite,
}

/// Everything about one radar site that the engine computes once.
#[derive(Debug, Clone)]
pub struct SiteGeometry {
    pub id: RadarId,
    /// Dense index (position of `id` in [`boresight_wire::RadarSet`]).
    pub index: usize,
    pub geodetic: Geodetic,
    pub ecef: Ecef,
    /// The site's own east-north-up frame: the frame its azimuths are measured in.
    pub frame: LocalFrame,
    /// The site in the stereographic system plane.
    pub plane: PlaneXy,
    /// Radius of the sphere used for slant → ground range at this site (Gaussian radius √(MN)).
    pub earth_radius_m: f64,
    pub sigma_range_m: f64,
    pub sigma_azimuth_rad: f64,
    pub scan_period_s: f64,
    pub max_range_m: f64,
}

impl SiteGeometry {
    /// Validates a site and derives its geometry.
    pub fn new(index: usize, site: &RadarSite, plane: &Stereographic) -> Result<Self, ConfigError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let bad = |what| ConfigError::BadSite { id: site.id, what };
        if !(site.lat_deg.is_finite()
            && site.lon_deg.is_finite()
            && site.alt_m.is_finite()
            && site.lat_deg.abs() < 90.0)
        {
            return Err(bad("position"));
        }
        if !pos(site.sigma_range_m) {
            return Err(bad("sigma_range_m"));
        }
        if !pos(site.sigma_azimuth_rad) {
            return Err(bad("sigma_azimuth_rad"));
        }
        if !pos(site.scan_period_s) {
            return Err(bad("scan_period_s"));
        }
        if !pos(site.max_range_m) {
            return Err(bad("max_range_m"));
        }
        let geodetic = Geodetic::from_degrees(site.lat_deg, site.lon_deg, site.alt_m);
        Ok(Self {
            id: site.id,
            index,
            geodetic,
            ecef: geodetic.to_ecef(),
            frame: LocalFrame::new(geodetic),
            plane: plane.project(&geodetic),
            earth_radius_m: gaussian_radius_m(geodetic.lat_rad),
            sigma_range_m: site.sigma_range_m,
            sigma_azimuth_rad: site.sigma_azimuth_rad,
            scan_period_s: site.scan_period_s,
            max_range_m: site.max_range_m,
        })
    }

    /// Slant range and azimuth of a point as this radar would measure it without errors.
    pub fn polar_of(&self, p: &Ecef) -> Polar {
        self.frame.polar_of(p)
    }

    /// Exact inverse of the measurement model: the point at geodetic height
    /// `alt_m` that this radar sees at `slant_range_m` and `azimuth`.
    ///
    /// The elevation starts from the spherical-earth triangle and is refined by
    /// Newton's method on the ellipsoidal height of `ecef_from_polar` (3–4 steps
    /// to 1e-7 m).
    pub fn position_at_altitude(
        &self,
        slant_range_m: f64,
        azimuth: Azimuth,
        alt_m: f64,
    ) -> Result<Ecef, EarthError> {
        if !(slant_range_m.is_finite() && slant_range_m > 0.0 && alt_m.is_finite() && azimuth.is_finite()) {
            return Err(EarthError::NonFinite);
        }
        let a = self.earth_radius_m + self.geodetic.alt_m;
        let b = self.earth_radius_m + alt_m;
        let sin_el = (b * b - a * a - slant_range_m * slant_range_m) / (2.0 * a * slant_range_m);
        if !(-1.0..=1.0).contains(&sin_el) {
            return Err(EarthError::Unreachable);
        }
        let mut el = sin_el.asin();
        for _ in 0..12 {
            let p = self.frame.ecef_from_polar(&Polar { slant_range_m, azimuth, elevation_rad: el });
            let h = p.to_geodetic().alt_m;
            let err = alt_m - h;
            if err.abs() < 1e-7 {
                return Ok(p);
            }
            // Height grows with elevation at ρ cos(el + ψ), ψ the earth angle between
            // the site's and the target's verticals.
            let psi = slant_range_m * el.cos() / self.earth_radius_m;
            let dh_del = slant_range_m * (el + psi).cos();
            if !(dh_del.abs() > 1e-6) {
                return Err(EarthError::NoConvergence);
            }
            el = (el + err / dh_del).clamp(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        }
        Err(EarthError::NoConvergence)
    }

    /// The point in this site's local ENU frame, metres.
    pub fn enu_of(&self, p: &Ecef) -> Enu {
        self.frame.enu_from_ecef(p)
    }

    /// ∂(slant range)/∂(east, north) and ∂(azimuth)/∂(east, north) at `p`, for a
    /// displacement of `p` along the surface of constant geodetic height
    /// (east/north measured in the tangent frame *at p*), per metre.
    pub fn gradients_at(&self, p: &Ecef) -> ([f64; 2], [f64; 2]) {
        let axes = horizontal_axes(p);
        let d = [p.x_m - self.ecef.x_m, p.y_m - self.ecef.y_m, p.z_m - self.ecef.z_m];
        let rho = norm(d);
        let r = self.frame.rotation();
        let e = dot(r[0], d);
        let n = dot(r[1], d);
        let h2 = e * e + n * n;
        // θ = atan2(e, n): ∂θ/∂d = (n R₀ − e R₁) / (e² + n²).
        let dtheta = [
            (n * r[0][0] - e * r[1][0]) / h2,
            (n * r[0][1] - e * r[1][1]) / h2,
            (n * r[0][2] - e * r[1][2]) / h2,
        ];
        let mut grad_range = [0.0; 2];
        let mut grad_az = [0.0; 2];
        for k in 0..2 {
            grad_range[k] = dot(d, axes[k]) / rho;
            grad_az[k] = dot(dtheta, axes[k]);
        }
        (grad_range, grad_az)
    }
}

/// The point `p` moved along its ellipsoid normal to geodetic height `alt_m`.
pub fn with_altitude(p: &Ecef, alt_m: f64) -> Ecef {
    let mut g = p.to_geodetic();
    g.alt_m = alt_m;
    g.to_ecef()
}

/// East and north unit vectors (ECEF components) of the tangent frame at `p`.
pub fn horizontal_axes(p: &Ecef) -> [[f64; 3]; 2] {
    let g = p.to_geodetic();
    let (sin_lat, cos_lat) = g.lat_rad.sin_cos();
    let (sin_lon, cos_lon) = g.lon_rad.sin_cos();
    [[-sin_lon, cos_lon, 0.0], [-sin_lat * cos_lon, -sin_lat * sin_lon, cos_lat]]
}

/// A local tangent plane (east, north) at a point, for the method's decisions and
/// constructions (M1 distances, M3 midpoints, M4/M5 incenters) between points a few
/// kilometres apart: over 10 km the tangent plane departs from the surface by 8 m
/// vertically, which moves horizontal distances by less than a millimetre, and every
/// point it gives back is put back onto the aircraft's altitude.
#[derive(Debug, Clone, Copy)]
pub struct TangentPlane {
    frame: LocalFrame,
}

impl TangentPlane {
    pub fn at(p: &Ecef) -> Self {
        Self { frame: LocalFrame::new(p.to_geodetic()) }
    }
    pub fn xy(&self, p: &Ecef) -> PlaneXy {
        let e = self.frame.enu_from_ecef(p);
        PlaneXy { x_m: e.east_m, y_m: e.north_m }
    }
    /// The point above/below `xy` at geodetic height `alt_m`.
    pub fn point(&self, xy: &PlaneXy, alt_m: f64) -> Ecef {
        let p = self.frame.ecef_from_enu(&Enu { east_m: xy.x_m, north_m: xy.y_m, up_m: 0.0 });
        with_altitude(&p, alt_m)
    }
}

/// The point at geodetic height `alt_m` whose slant ranges from `sites` best fit
/// `slant_ranges_m`: it minimises Σᵢ wᵢ² (ρᵢ(P) − ρᵢ)² over the surface of constant
/// height, by Newton's method with back-tracking, from `start`.
///
/// - Where two range loci intersect, this is Newton's method on the range
///   equations and ends on the exact intersection nearest `start` (residuals
///   ~1e-9 m); the weights do not matter.
/// - Where they miss (M2), with wᵢ = 1/√σᵢ the minimum has
///   (ρᵢ(P) − ρᵢ)/σᵢ of equal magnitude x for both sites, same sign for circles too
///   far apart and opposite signs for nested ones: exactly the point where the loci
///   extended by x·σ touch, on the earth. The Hessian keeps the second-order term
///   Σ wᵢ² fᵢ (I − ∇ρᵢ∇ρᵢᵀ)/ρᵢ, which is what pins that point to the baseline
///   (Gauss–Newton alone would leave it wherever it started along the tangent).
///
/// Returns the point and the largest absolute range residual, metres.
pub fn solve_ranges_at_altitude(
    sites: &[&SiteGeometry],
    slant_ranges_m: &[f64],
    weights: &[f64],
    alt_m: f64,
    start: &Ecef,
) -> Result<(Ecef, f64), EarthError> {
    let n = sites.len();
    if slant_ranges_m.len() != n || weights.len() != n || n < 2 {
        return Err(EarthError::NoConvergence);
    }
    let cost = |p: &Ecef| -> f64 {
        (0..n)
            .map(|i| {
                let f = weights[i] * (p.distance_m(&sites[i].ecef) - slant_ranges_m[i]);
                f * f
            })
            .sum()
    };
    let mut p = with_altitude(start, alt_m);
    if !p.is_finite() {
        return Err(EarthError::NonFinite);
    }
    let mut c = cost(&p);
    for _ in 0..60 {
        let axes = horizontal_axes(&p);
        // Gradient and Hessian of ½ cost in (east, north).
        let (mut g1, mut g2) = (0.0, 0.0);
        let (mut gn11, mut gn12, mut gn22) = (0.0, 0.0, 0.0);
        let (mut h11, mut h12, mut h22) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let s = sites[i];
            let d = [p.x_m - s.ecef.x_m, p.y_m - s.ecef.y_m, p.z_m - s.ecef.z_m];
            let rho = norm(d);
            let (j1, j2) = (dot(d, axes[0]) / rho, dot(d, axes[1]) / rho);
            let w2 = weights[i] * weights[i];
            let f = rho - slant_ranges_m[i];
            g1 += w2 * f * j1;
            g2 += w2 * f * j2;
            gn11 += w2 * j1 * j1;
            gn12 += w2 * j1 * j2;
            gn22 += w2 * j2 * j2;
            h11 += w2 * f * (1.0 - j1 * j1) / rho;
            h12 += w2 * f * (-j1 * j2) / rho;
            h22 += w2 * f * (1.0 - j2 * j2) / rho;
        }
        let (mut a11, mut a12, mut a22) = (gn11 + h11, gn12 + h12, gn22 + h22);
        if !(a11 > 0.0 && a11 * a22 - a12 * a12 > 1e-12 * (a11 + a22).powi(2)) {
            // Not convex here: Gauss–Newton, with a tiny ridge where the loci touch.
            let ridge = 1e-12 * (gn11 + gn22);
            (a11, a12, a22) = (gn11 + ridge, gn12, gn22 + ridge);
        }
        let det = a11 * a22 - a12 * a12;
        if !(det.is_finite() && det > 0.0) {
            return Err(EarthError::NoConvergence);
        }
        let mut de = -(a22 * g1 - a12 * g2) / det;
        let mut dn = -(a11 * g2 - a12 * g1) / det;
        // No single step beyond 20 km: Q is always near the plane's starting point.
        let len = de.hypot(dn);
        if len > 20_000.0 {
            de *= 20_000.0 / len;
            dn *= 20_000.0 / len;
        }
        let mut accepted = false;
        for _ in 0..40 {
            let q = Ecef {
                x_m: p.x_m + de * axes[0][0] + dn * axes[1][0],
                y_m: p.y_m + de * axes[0][1] + dn * axes[1][1],
                z_m: p.z_m + de * axes[0][2] + dn * axes[1][2],
            };
            let q = with_altitude(&q, alt_m);
            let cq = cost(&q);
            if cq.is_finite() && cq <= c {
                p = q;
                c = cq;
                accepted = true;
                break;
            }
            de *= 0.5;
            dn *= 0.5;
        }
        if !accepted || de.hypot(dn) < 1e-9 {
            break;
        }
    }
    if !p.is_finite() {
        return Err(EarthError::NonFinite);
    }
    let max_residual_m =
        (0..n).map(|i| (p.distance_m(&sites[i].ecef) - slant_ranges_m[i]).abs()).fold(0.0, f64::max);
    Ok((p, max_residual_m))
}

/// Angle between the horizontal lines of sight from `p` to two sites, folded into
/// [0, π/2]: 0 on the baseline (circles cross at a grazing angle), π/2 when the
/// circles cross at right angles.
pub fn crossing_angle_rad(p: &Ecef, a: &SiteGeometry, b: &SiteGeometry) -> f64 {
    let axes = horizontal_axes(p);
    let horiz = |s: &SiteGeometry| {
        let d = [s.ecef.x_m - p.x_m, s.ecef.y_m - p.y_m, s.ecef.z_m - p.z_m];
        (dot(d, axes[0]), dot(d, axes[1]))
    };
    let (ax, ay) = horiz(a);
    let (bx, by) = horiz(b);
    let gamma = (ax * by - ay * bx).abs().atan2(ax * bx + ay * by);
    gamma.min(std::f64::consts::PI - gamma)
}

pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn site(lat: f64, lon: f64) -> SiteGeometry {
        let plane = Stereographic::new(Geodetic::from_degrees(52.0, 5.0, 0.0));
        let s = RadarSite {
            id: 1,
            name: "A".into(),
            lat_deg: lat,
            lon_deg: lon,
            alt_m: 40.0,
            sigma_range_m: 50.0,
            sigma_azimuth_rad: 0.08_f64.to_radians(),
            scan_period_s: 4.0,
            max_range_m: 250e3,
        };
        SiteGeometry::new(0, &s, &plane).unwrap()
    }

    #[test]
    fn measurement_inverts_exactly() {
        let s = site(52.0, 5.0);
        let target = Geodetic::from_degrees(52.7, 6.1, 9144.0).to_ecef();
        let polar = s.polar_of(&target);
        let p = s.position_at_altitude(polar.slant_range_m, polar.azimuth, 9144.0).unwrap();
        assert!(p.distance_m(&target) < 1e-6, "{}", p.distance_m(&target));
        assert_eq!(
            s.position_at_altitude(100.0, polar.azimuth, 9144.0),
            Err(EarthError::Unreachable)
        );
    }

    #[test]
    fn two_range_loci_intersect_exactly_at_altitude() {
        let a = site(52.0, 5.0);
        let b = site(52.3, 6.2);
        let target = Geodetic::from_degrees(52.9, 5.6, 7000.0).to_ecef();
        let ranges = [target.distance_m(&a.ecef), target.distance_m(&b.ecef)];
        // Start 3 km off: Newton lands on the intersection.
        let start = Geodetic::from_degrees(52.92, 5.63, 7000.0).to_ecef();
        let (p, res) = solve_ranges_at_altitude(&[&a, &b], &ranges, &[0.02, 0.02], 7000.0, &start).unwrap();
        assert!(res < 1e-6 && p.distance_m(&target) < 1e-6, "{res} {}", p.distance_m(&target));
    }

    #[test]
    fn gradients_match_finite_differences() {
        let s = site(52.0, 5.0);
        let p = Geodetic::from_degrees(52.6, 5.9, 8000.0).to_ecef();
        let (gr, ga) = s.gradients_at(&p);
        let axes = horizontal_axes(&p);
        for k in 0..2 {
            let h = 1.0;
            let step = |sgn: f64| {
                with_altitude(
                    &Ecef {
                        x_m: p.x_m + sgn * h * axes[k][0],
                        y_m: p.y_m + sgn * h * axes[k][1],
                        z_m: p.z_m + sgn * h * axes[k][2],
                    },
                    8000.0,
                )
            };
            let (pp, pm) = (s.polar_of(&step(1.0)), s.polar_of(&step(-1.0)));
            let dr = (pp.slant_range_m - pm.slant_range_m) / (2.0 * h);
            let da = pp.azimuth.signed_diff_rad(pm.azimuth) / (2.0 * h);
            assert!((dr - gr[k]).abs() < 1e-7, "{dr} {}", gr[k]);
            assert!((da - ga[k]).abs() < 1e-11, "{da} {}", ga[k]);
        }
    }
}
