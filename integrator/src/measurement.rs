//! The measurement model: a plot (slant range, azimuth, reported altitude) becomes a position
//! with covariance in the stereographic system plane.

use crate::corrector::CorrectedPlot;
use boresight_geo::{
    ground_range_m, meridian_radius_m, prime_vertical_radius_m, Azimuth, Geodetic, LocalFrame,
    PlaneXy, Polar, Stereographic,
};
use boresight_wire::{RadarId, RadarSite};
use nalgebra::{Matrix2, Vector2};

/// Why a plot cannot be placed in the plane.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MeasurementError {
    /// The slant range and reported altitude admit no geometry (e.g. a range shorter than the
    /// height difference between radar and aircraft).
    #[error("slant range {slant_range_m} m and altitude {altitude_m} m fit no geometry")]
    Unreachable { slant_range_m: f64, altitude_m: f64 },
    /// A corrected range that is not positive, or a non-finite result.
    #[error("non-finite or non-positive measurement")]
    NonFinite,
}

/// What the measurement model knows of one radar (precomputed once).
#[derive(Debug, Clone)]
pub struct SiteModel {
    pub id: RadarId,
    /// Index in the sorted radar set.
    pub index: usize,
    pub geodetic: Geodetic,
    pub frame: LocalFrame,
    /// The site in the system plane.
    pub plane: PlaneXy,
    /// Grid convergence at the site, radians (grid bearing = true azimuth + convergence).
    pub convergence_rad: f64,
    pub meridian_radius_m: f64,
    pub prime_vertical_radius_m: f64,
    pub sigma_range_m: f64,
    pub sigma_azimuth_rad: f64,
    pub scan_period_ns: i64,
    pub max_range_m: f64,
}

impl SiteModel {
    pub fn new(site: &RadarSite, index: usize, plane: &Stereographic) -> Self {
        let geodetic = Geodetic::from_degrees(site.lat_deg, site.lon_deg, site.alt_m);
        Self {
            id: site.id,
            index,
            geodetic,
            frame: LocalFrame::new(geodetic),
            plane: plane.project(&geodetic),
            convergence_rad: plane.convergence_at_rad(&geodetic),
            meridian_radius_m: meridian_radius_m(geodetic.lat_rad),
            prime_vertical_radius_m: prime_vertical_radius_m(geodetic.lat_rad),
            sigma_range_m: site.sigma_range_m,
            sigma_azimuth_rad: site.sigma_azimuth_rad,
            scan_period_ns: (site.scan_period_s * 1e9).round() as i64,
            max_range_m: site.max_range_m,
        }
    }

    /// Euler's radius of curvature of the ellipsoid at the site in the direction `azimuth`:
    /// 1/R_α = cos²α / M + sin²α / N. The sphere of this radius osculates the ellipsoid along the
    /// radar's line of sight, so it gives the best spherical first guess of the elevation.
    pub fn radius_along_m(&self, azimuth: Azimuth) -> f64 {
        let (s, c) = azimuth.radians().sin_cos();
        1.0 / (c * c / self.meridian_radius_m + s * s / self.prime_vertical_radius_m)
    }
}

/// A plot placed in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneMeasurement {
    pub z: Vector2<f64>,
    pub r: Matrix2<f64>,
    /// The geodetic position the plot was placed at (altitude = the one used).
    pub geodetic: Geodetic,
}

/// The role: plot → (z, R_xy) in the system plane.
///
/// R_xy = J diag(σ_r² + σ_rb², σ_θ² + σ_b²) Jᵀ, with σ_r, σ_θ the radar's random errors,
/// σ_rb, σ_b the residual bias uncertainty left by the corrector (method rule M7;
/// docs/architecture.md, "Fusion in the integrator"), and J = ∂(x, y)/∂(ρ, θ) in the plane.
pub trait MeasurementModel {
    fn measure(
        &self,
        site: &SiteModel,
        plot: &CorrectedPlot,
        altitude_m: Option<f64>,
    ) -> Result<PlaneMeasurement, MeasurementError>;
}

/// Exact placement through WGS-84 (docs/method.md, "What the source leaves open", "Geometry"):
///
/// 1. elevation ε of the line of sight from the slant range ρ and the reported altitude h:
///    first guess on the sphere of radius R_α (Euler radius along the azimuth) with
///    a = R_α + h_site, b = R_α + h: sin ε = ((h − h_site)(2R_α + h + h_site) − ρ²) / (2aρ)
///    (the law of cosines written without cancellation), then Newton steps on the ellipsoidal
///    height of the point: ε ← ε − (h(ε) − h) / (ρ cos(ε + ψ)), ψ = ground arc / R_α;
/// 2. site ECEF + polar (ρ, θ, ε) → ECEF → geodetic → stereographic projection.
///
/// J, written with the grid bearing β = θ + γ_site (γ the plane's grid convergence at the site)
/// and the point scale factor k at the target:
///
/// J = [[k g′ sin β, k R_α sin ψ cos β], [k g′ cos β, −k R_α sin ψ sin β]],
/// g′ = ∂g/∂ρ = ρ R_α / (a b sin ψ) (from ρ² = (a − b)² + 4ab sin²(ψ/2)),
///
/// i.e. the range column is along the line of sight, the azimuth column across it, with the
/// cross-range lever arm R_α sin ψ ≈ ground range.
///
/// A plot without a flight level is placed at `assumed_altitude_m` and its radial variance is
/// widened by (k Δg)², Δg the ground-range change over `assumed_altitude_sigma_m`; if even that
/// geometry is impossible (very short range) it is placed at the site's height (ε ≈ 0). It is
/// never dropped. Once such a plot is fused into a track with an altitude, the tracker places
/// it again at that altitude h_track, widened by the same rule with σ_h = the track
/// altitude's σ ([`StereographicMeasurementModel::measure_at_height`]).
///
/// A plot with a flight level reports pressure altitude H (docs/method.md, "Mode C heights").
/// With an atmosphere estimate from the calibrator ([`CorrectedPlot::atmosphere`]: ISA
/// deviation ΔT ± σ_ΔT, height offset ± σ_N) it is placed at the geometric height of the
/// shared model, h = [`Atmosphere`](boresight_geo::Atmosphere)`{ΔT, N}.height_above_ellipsoid_m(H)`, widened by
/// σ_h = √((∂h/∂ΔT σ_ΔT)² + σ_N² + σ₀²), σ₀ = `flight_level_floor_sigma_m`
/// ([`boresight_wire::AtmosphereCorrection::height_m`]); without one, at h = H, widened by
/// σ_h = `flight_level_sigma_fraction` × (H − h_site).
#[derive(Debug, Clone, Copy)]
pub struct StereographicMeasurementModel {
    pub plane: Stereographic,
    pub assumed_altitude_m: f64,
    pub assumed_altitude_sigma_m: f64,
    /// σ of the height a flight level stands for, as a fraction of that height: Mode C reports
    /// pressure altitude, which departs from the geometric height by the air's deviation
    /// from the standard atmosphere (≈ 0.35 % per kelvin: +15 K puts FL300 530 m higher).
    pub flight_level_sigma_fraction: f64,
    /// σ₀ of a flight level converted under an estimated atmosphere, metres: what the model
    /// leaves out (the aircraft's own altimeter error, the 25–100 ft quantisation).
    pub flight_level_floor_sigma_m: f64,
}

/// The cone of silence: above this the ground range barely changes with slant range and the
/// radial derivative is capped (≈ elevation 84°).
const MAX_GROUND_PER_SLANT: f64 = 10.0;
/// Newton iterations on the elevation; converges to < 0.1 mm in one or two.
const ELEVATION_ITERATIONS: usize = 4;
const ELEVATION_TOLERANCE_M: f64 = 1e-4;

impl StereographicMeasurementModel {
    /// The elevation, and the geodetic point at exactly that elevation when the
    /// iteration evaluated it last (so `measure` need not convert it again).
    fn elevation_rad(
        &self,
        site: &SiteModel,
        rho: f64,
        azimuth: Azimuth,
        h: f64,
    ) -> Result<(f64, Option<Geodetic>), MeasurementError> {
        let r_alpha = site.radius_along_m(azimuth);
        let hs = site.geodetic.alt_m;
        let a = r_alpha + hs;
        let sin_el = ((h - hs) * (2.0 * r_alpha + h + hs) - rho * rho) / (2.0 * a * rho);
        if !sin_el.is_finite() || sin_el.abs() > 1.0 {
            return Err(MeasurementError::Unreachable {
                slant_range_m: rho,
                altitude_m: h,
            });
        }
        let mut el = sin_el.asin();
        let psi = ground_range_m(rho, hs, h, r_alpha).map_or(0.0, |g| g / r_alpha);
        let mut last = None;
        for _ in 0..ELEVATION_ITERATIONS {
            let p = site.frame.ecef_from_polar(&Polar {
                slant_range_m: rho,
                azimuth,
                elevation_rad: el,
            });
            let g = p.to_geodetic();
            let err = g.alt_m - h;
            if !err.is_finite() {
                return Err(MeasurementError::NonFinite);
            }
            if err.abs() < ELEVATION_TOLERANCE_M {
                last = Some(g);
                break;
            }
            let slope = rho * (el + psi).cos();
            if slope.abs() < 1.0 {
                last = Some(g);
                break;
            }
            el -= err / slope;
        }
        let clamped = el.clamp(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        Ok((clamped, last.filter(|_| clamped == el)))
    }
}

impl MeasurementModel for StereographicMeasurementModel {
    fn measure(
        &self,
        site: &SiteModel,
        plot: &CorrectedPlot,
        altitude_m: Option<f64>,
    ) -> Result<PlaneMeasurement, MeasurementError> {
        let height =
            altitude_m.map(|pressure_m| self.flight_level_height_m(site, plot, pressure_m));
        self.place(site, plot, height)
    }
}

impl StereographicMeasurementModel {
    /// (h, σ_h) a flight level (pressure altitude `pressure_altitude_m`) stands for (the
    /// type's documentation): converted under the plot's atmosphere estimate, or the pressure
    /// altitude itself, exactly, without one.
    pub fn flight_level_height_m(
        &self,
        site: &SiteModel,
        plot: &CorrectedPlot,
        pressure_altitude_m: f64,
    ) -> (f64, f64) {
        match &plot.atmosphere {
            Some(a) => a.height_m(pressure_altitude_m, self.flight_level_floor_sigma_m),
            None => (
                pressure_altitude_m,
                self.flight_level_sigma_fraction
                    * (pressure_altitude_m - site.geodetic.alt_m).abs(),
            ),
        }
    }

    /// A plot without a flight level placed at a known height `h_m` ± `sigma_h_m` (its track's
    /// altitude): the radial variance widened by (k Δg)² over `sigma_h_m`.
    pub fn measure_at_height(
        &self,
        site: &SiteModel,
        plot: &CorrectedPlot,
        h_m: f64,
        sigma_h_m: f64,
    ) -> Result<PlaneMeasurement, MeasurementError> {
        self.place(site, plot, Some((h_m, sigma_h_m)))
    }

    fn place(
        &self,
        site: &SiteModel,
        plot: &CorrectedPlot,
        height: Option<(f64, f64)>,
    ) -> Result<PlaneMeasurement, MeasurementError> {
        let rho = plot.slant_range_m;
        if !(rho.is_finite() && rho > 0.0) {
            return Err(MeasurementError::NonFinite);
        }
        let azimuth = plot.azimuth;
        let hs = site.geodetic.alt_m;
        let (h, (el, point), sigma_h) = match height {
            Some((h, sigma_h)) => (h, self.elevation_rad(site, rho, azimuth, h)?, sigma_h),
            None => match self.elevation_rad(site, rho, azimuth, self.assumed_altitude_m) {
                Ok(el) => (self.assumed_altitude_m, el, self.assumed_altitude_sigma_m),
                Err(_) => (
                    hs,
                    self.elevation_rad(site, rho, azimuth, hs)?,
                    self.assumed_altitude_sigma_m,
                ),
            },
        };
        let geodetic = match point {
            Some(g) => g,
            None => site
                .frame
                .ecef_from_polar(&Polar {
                    slant_range_m: rho,
                    azimuth,
                    elevation_rad: el,
                })
                .to_geodetic(),
        };
        let (xy, k) = self.plane.project_with_scale(&geodetic);
        let z = Vector2::new(xy.x_m, xy.y_m);

        // Jacobian (see the type's doc comment).
        let r_alpha = site.radius_along_m(azimuth);
        let g = ground_range_m(rho, hs, h, r_alpha).unwrap_or(rho);
        let psi = g / r_alpha;
        let (a, b) = (r_alpha + hs, r_alpha + h);
        let g_prime = if psi.sin() > 0.0 {
            (rho * r_alpha / (a * b * psi.sin())).min(MAX_GROUND_PER_SLANT)
        } else {
            MAX_GROUND_PER_SLANT
        };
        let radial = k * g_prime;
        let cross = k * r_alpha * psi.sin();
        let beta = azimuth.radians() + site.convergence_rad;
        let (sb, cb) = beta.sin_cos();
        let u = Vector2::new(sb, cb); // along the line of sight
        let t = Vector2::new(cb, -sb); // across it (direction of increasing azimuth)

        let var_range = site.sigma_range_m.powi(2) + plot.range_bias_sigma_m.powi(2);
        let mut var_radial = radial * radial * var_range;
        if sigma_h > 0.0 {
            let dg = ground_range_m(rho, hs, h + sigma_h, r_alpha)
                .map(|g2| (g2 - g).abs())
                .unwrap_or(sigma_h);
            var_radial += (k * dg).powi(2);
        }
        let var_cross =
            cross * cross * (site.sigma_azimuth_rad.powi(2) + plot.bias_sigma_rad.powi(2));
        let r = u * u.transpose() * var_radial + t * t.transpose() * var_cross;
        if !(z.iter().all(|v| v.is_finite()) && r.iter().all(|v| v.is_finite())) {
            return Err(MeasurementError::NonFinite);
        }
        Ok(PlaneMeasurement { z, r, geodetic })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::corrector::AppliedCorrection;
    use boresight_geo::Stereographic;

    fn setup() -> (StereographicMeasurementModel, SiteModel) {
        let origin = Geodetic::from_degrees(50.0, 8.0, 0.0);
        let plane = Stereographic::new(origin);
        let site = RadarSite {
            id: 1,
            name: "east".into(),
            lat_deg: 50.3,
            lon_deg: 9.4, // ≈ 100 km east of the origin: grid convergence ≈ 1°
            alt_m: 250.0,
            sigma_range_m: 50.0,
            sigma_azimuth_rad: 0.08f64.to_radians(),
            scan_period_s: 4.0,
            max_range_m: 250e3,
        };
        let model = StereographicMeasurementModel {
            plane,
            assumed_altitude_m: 6000.0,
            assumed_altitude_sigma_m: 3000.0,
            flight_level_sigma_fraction: 0.0,
            flight_level_floor_sigma_m: 30.0,
        };
        let s = SiteModel::new(&site, 0, &plane);
        (model, s)
    }

    fn corrected(rho: f64, az: f64) -> CorrectedPlot {
        CorrectedPlot {
            slant_range_m: rho,
            azimuth: Azimuth::from_radians(az),
            t_utc_ns: 1,
            bias_sigma_rad: 0.0,
            range_bias_sigma_m: 0.0,
            applied: AppliedCorrection::None,
            atmosphere: None,
        }
    }

    #[test]
    fn a_flight_level_is_placed_at_the_geometric_height_of_the_estimated_atmosphere() {
        let (mut model, site) = setup();
        model.flight_level_sigma_fraction = 0.05;
        let fl350_m = 35_000.0 * boresight_wire::plot::FT_M;
        let warm = boresight_wire::AtmosphereCorrection {
            isa_deviation_k: 10.0,
            isa_deviation_sigma_k: 0.5,
            height_offset_m: 40.0,
            height_offset_sigma_m: 5.0,
        };
        // The aircraft flies where ISA + 10 K puts FL350 (425 m higher, the calibrator's
        // figure) plus the offset; the range is measured to it.
        let truth_h = warm.atmosphere().height_above_ellipsoid_m(fl350_m);
        assert!(
            (truth_h - fl350_m - 17.9 - 425.0 - 40.0).abs() < 1.0,
            "{truth_h}"
        );
        let az = Azimuth::from_radians(0.7);
        let target = site.frame.ecef_from_polar(&Polar {
            slant_range_m: 150e3,
            azimuth: az,
            elevation_rad: 0.0,
        });
        let g = target.to_geodetic();
        let truth = Geodetic {
            alt_m: truth_h,
            ..g
        };
        let polar = site.frame.polar_of(&truth.to_ecef());
        let mut p = corrected(polar.slant_range_m, polar.azimuth.radians());
        p.atmosphere = Some(warm);
        let placed = model.measure(&site, &p, Some(fl350_m)).expect("placed");
        assert!((placed.geodetic.alt_m - truth_h).abs() < 1e-3);
        let want = model.plane.project(&truth);
        let got = placed.z - Vector2::new(want.x_m, want.y_m);
        assert!(got.norm() < 0.05, "{got}");
        // Its radial σ is the estimate's, far below the fraction rule's (≈ 530 m of height).
        let (_, sigma_h) = warm.height_m(fl350_m, 30.0);
        assert!(sigma_h < 40.0, "{sigma_h}");
        let unknown = model
            .measure(
                &site,
                &corrected(polar.slant_range_m, polar.azimuth.radians()),
                Some(fl350_m),
            )
            .expect("placed");
        // The cross-range variance is the same; the radial one loses the height's share
        // (δg ≈ tan ε δh, ε ≈ 4°: ≈ 37 m of ground range for the fraction rule's 530 m).
        let ratio = placed.r.determinant() / unknown.r.determinant();
        assert!(ratio < 0.8, "{ratio}");
        // Without the estimate: at the pressure altitude, off in ground range by ≈ δh tan ε.
        assert!((unknown.geodetic.alt_m - fl350_m).abs() < 1e-3);
        let off = (unknown.z - Vector2::new(want.x_m, want.y_m)).norm();
        assert!(off > 20.0, "{off}");
    }

    #[test]
    fn a_plot_without_a_flight_level_is_unchanged_by_the_atmosphere_estimate() {
        let (model, site) = setup();
        let plain = corrected(120e3, 1.0);
        let with = CorrectedPlot {
            atmosphere: Some(boresight_wire::AtmosphereCorrection {
                isa_deviation_k: 15.0,
                isa_deviation_sigma_k: 0.5,
                height_offset_m: 40.0,
                height_offset_sigma_m: 5.0,
            }),
            ..plain
        };
        let a = model.measure(&site, &plain, None).expect("placed");
        let b = model.measure(&site, &with, None).expect("placed");
        assert_eq!((a.z, a.r, a.geodetic), (b.z, b.r, b.geodetic));
        // Placed at a given (track) height, the estimate is not applied again.
        let a = model
            .measure_at_height(&site, &plain, 9000.0, 300.0)
            .unwrap();
        let b = model
            .measure_at_height(&site, &with, 9000.0, 300.0)
            .unwrap();
        assert_eq!((a.z, a.r, a.geodetic), (b.z, b.r, b.geodetic));
        // And without an estimate a flight level is the height, exactly.
        assert_eq!(model.flight_level_height_m(&site, &plain, 9000.0).0, 9000.0);
    }

    #[test]
    fn a_noise_free_plot_lands_on_the_projected_truth() {
        let (m, site) = setup();
        for (lat, lon, h) in [
            (50.9, 9.9, 10668.0),
            (49.6, 8.1, 3048.0),
            (50.31, 9.45, 1000.0),
            (51.5, 7.0, 12000.0),
        ] {
            let truth = Geodetic::from_degrees(lat, lon, h);
            let polar = site.frame.polar_of(&truth.to_ecef());
            let out = m
                .measure(
                    &site,
                    &corrected(polar.slant_range_m, polar.azimuth.radians()),
                    Some(h),
                )
                .unwrap();
            let want = m.plane.project(&truth);
            let err = (out.z - Vector2::new(want.x_m, want.y_m)).norm();
            assert!(err < 1e-3, "{lat} {lon}: {err} m");
            assert!((out.geodetic.alt_m - h).abs() < 1e-3);
        }
    }

    #[test]
    fn the_covariance_is_the_jacobian_of_the_exact_chain_including_convergence() {
        let (m, site) = setup();
        let h = 9000.0;
        let (rho, az) = (150e3, 0.7);
        let z = |r: f64, a: f64| m.measure(&site, &corrected(r, a), Some(h)).unwrap().z;
        // Finite differences of the exact placement.
        let (dr, da) = (1.0, 1e-6);
        let jr = (z(rho + dr, az) - z(rho - dr, az)) / (2.0 * dr);
        let ja = (z(rho, az + da) - z(rho, az - da)) / (2.0 * da);
        let sr = site.sigma_range_m;
        let sa = site.sigma_azimuth_rad;
        let want = jr * jr.transpose() * sr * sr + ja * ja.transpose() * sa * sa;
        let got = m.measure(&site, &corrected(rho, az), Some(h)).unwrap().r;
        let rel = (got - want).norm() / want.norm();
        assert!(rel < 2e-3, "relative error {rel}: got {got} want {want}");
        // The convergence matters: without it the cross-range axis would be rotated by ~1°.
        assert!(site.convergence_rad.abs() > 0.01);
        // A bias σ widens only the cross-range direction.
        let mut c = corrected(rho, az);
        c.bias_sigma_rad = 0.3f64.to_radians();
        let wide = m.measure(&site, &c, Some(h)).unwrap().r;
        let radial = jr.normalize();
        assert!(((radial.transpose() * (wide - got) * radial)[0]).abs() < 1.0);
        assert!(wide.determinant() > 10.0 * got.determinant());
    }

    #[test]
    fn impossible_geometry_is_an_error_and_missing_altitude_is_widened() {
        let (m, site) = setup();
        assert!(matches!(
            m.measure(&site, &corrected(2000.0, 1.0), Some(10000.0)),
            Err(MeasurementError::Unreachable { .. })
        ));
        let with = m
            .measure(&site, &corrected(120e3, 1.0), Some(6000.0))
            .unwrap();
        let without = m.measure(&site, &corrected(120e3, 1.0), None).unwrap();
        assert!((with.z - without.z).norm() < 1e-6);
        assert!(without.r.determinant() > with.r.determinant());
        // Very short range without altitude: placed at the site's height, not rejected.
        assert!(m.measure(&site, &corrected(2000.0, 1.0), None).is_ok());
        assert!(m.measure(&site, &corrected(-1.0, 1.0), None).is_err());
    }
}
