//! The height of a track that has no flight level (a primary-only aircraft), from the slant
//! ranges of two radars.
//!
//! Why: a plot without Mode C is placed at an assumed height (`assumed_altitude_m` ± its σ,
//! [`crate::measurement`]). The ground range then errs by Δg ≈ (h² − h_assumed²)/(2g) along
//! that radar's line of sight: at 50 km, an aircraft at 11 km placed at 6 km is 850 m off, and
//! each radar pushes it a different way. The track zig-zags between the radars' placements,
//! misses its gate and breaks (the non-cooperative aircraft of `scenarios/realistic.toml` broke
//! twice in 15 minutes). Two radars see the same aircraft from different sides: only the true
//! height makes their placements agree. So a confirmed heightless track keeps each radar's
//! latest heightless plot; each new one is paired with the other radars' recent ones, the
//! height that makes the pair agree (after moving the older plot by the track's velocity) is
//! found by Gauss–Newton, and the pairs are fused into one estimate with a random-walk
//! process noise for climbs. The tracker places the track's later heightless plots at that
//! height with its σ (`Tracker::at_track_height`), once the σ is below the assumed height's.
//!
//! The pair's fit uses the plots' own covariances without any height widening, so the
//! estimate owes nothing to the track's filter state (no feedback of a wrong height through
//! the track's position). Radars in line with the aircraft give a small derivative and a
//! large σ: they count little, automatically. A pair whose fit leaves a χ² beyond
//! [`PAIR_CHI2_MAX`] (not the same aircraft, or a manoeuvre between the two plots) is dropped.

use crate::measurement::{SiteModel, StereographicMeasurementModel};
use crate::types::{Measurement, PlotPolar};
use nalgebra::{Matrix2, Vector2};

/// Plots further apart than this are not paired: the velocity that moves the older one
/// carries the track's uncertainty, and a turn in between bends the path.
pub const PAIR_MAX_SPAN_NS: i64 = 2_000_000_000;
/// χ² (2 degrees of freedom less the fitted height: 1) above which a pair's fit is refused
/// (99.9 %).
pub const PAIR_CHI2_MAX: f64 = 10.8;
/// Heights outside this span are no aircraft's: a fit that lands there is refused.
pub const HEIGHT_SPAN_M: (f64, f64) = (-500.0, 20_000.0);
/// Vertical-rate σ of the random walk between fused pairs, m/s (a climb of 10 m/s is
/// ordinary; what is faster than the walk shows as a χ² refusal and a re-learned height).
pub const CLIMB_SIGMA_MPS: f64 = 10.0;
/// The σ the estimate is given at least, m: successive pairs share plots and the track's
/// velocity error, so their errors are not independent and the fused variance alone would
/// claim too much.
pub const SIGMA_FLOOR_M: f64 = 500.0;
/// Gauss–Newton iterations; the height enters nearly linearly (two suffice).
const ITERATIONS: usize = 3;
/// Step of the numerical derivative with respect to height, m.
const DERIVATIVE_STEP_M: f64 = 50.0;

/// One radar's latest heightless plot of the track.
#[derive(Debug, Clone, Copy)]
struct Kept {
    radar_index: usize,
    t_utc_ns: i64,
    polar: PlotPolar,
}

/// A heightless track's height learned from its radars' slant ranges.
#[derive(Debug, Clone, Default)]
pub(crate) struct HeightFromRanges {
    kept: Vec<Kept>,
    /// (height m, variance m², time of the last fused pair ns).
    estimate: Option<(f64, f64, i64)>,
    /// Pairs fused into the estimate (for the tracker's counters and tests).
    pub pairs_fused: u32,
}

impl HeightFromRanges {
    /// The height and its σ at `t_utc_ns` (the random walk grown since the last pair).
    pub fn at(&self, t_utc_ns: i64) -> Option<(f64, f64)> {
        let (h, var, t) = self.estimate?;
        let dt = crate::types::dt_s(t, t_utc_ns).abs();
        let sigma = (var + (CLIMB_SIGMA_MPS * dt).powi(2)).sqrt();
        Some((h, sigma.max(SIGMA_FLOOR_M)))
    }

    /// Learns from heightless plot `m` of the track moving at `velocity_mps` (plane, with
    /// covariance `velocity_cov`): pairs it with every other radar's kept plot within
    /// [`PAIR_MAX_SPAN_NS`], fuses each pair's height, then keeps `m` as its radar's latest.
    pub fn learn(
        &mut self,
        model: &StereographicMeasurementModel,
        sites: &[SiteModel],
        m: &Measurement,
        velocity_mps: Vector2<f64>,
        velocity_cov: Matrix2<f64>,
        assumed_altitude_m: f64,
    ) {
        let start = self.estimate.map_or(assumed_altitude_m, |(h, _, _)| h);
        let new = Kept {
            radar_index: m.origin.radar_index,
            t_utc_ns: m.t_utc_ns,
            polar: m.origin.polar,
        };
        let pairs: Vec<(f64, f64)> = self
            .kept
            .iter()
            .filter(|k| {
                k.radar_index != new.radar_index
                    && (new.t_utc_ns - k.t_utc_ns).abs() <= PAIR_MAX_SPAN_NS
            })
            .filter_map(|k| pair_height(model, sites, (k, &new), velocity_mps, velocity_cov, start))
            .collect();
        for (h, var) in pairs {
            self.fuse(h, var, m.t_utc_ns);
        }
        match self
            .kept
            .iter_mut()
            .find(|k| k.radar_index == new.radar_index)
        {
            Some(k) if k.t_utc_ns <= new.t_utc_ns => *k = new,
            Some(_) => {}
            None => self.kept.push(new),
        }
    }

    fn fuse(&mut self, h: f64, var: f64, t_utc_ns: i64) {
        self.pairs_fused += 1;
        self.estimate = Some(match self.estimate {
            None => (h, var, t_utc_ns),
            Some((h0, var0, t0)) => {
                let dt = crate::types::dt_s(t0, t_utc_ns).abs();
                let prior = var0 + (CLIMB_SIGMA_MPS * dt).powi(2);
                let k = prior / (prior + var);
                (h0 + k * (h - h0), (1.0 - k) * prior, t0.max(t_utc_ns))
            }
        });
    }
}

/// The height that makes two radars' heightless plots of one aircraft agree, and its
/// variance: minimises the Mahalanobis distance between the older plot moved to the newer
/// one's time by the track's velocity and the newer plot, both placed at the same height.
fn pair_height(
    model: &StereographicMeasurementModel,
    sites: &[SiteModel],
    (older, newer): (&Kept, &Kept),
    velocity_mps: Vector2<f64>,
    velocity_cov: Matrix2<f64>,
    start_m: f64,
) -> Option<(f64, f64)> {
    let site_a = sites.get(older.radar_index)?;
    let site_b = sites.get(newer.radar_index)?;
    let dt = crate::types::dt_s(older.t_utc_ns, newer.t_utc_ns);
    let place = |site: &SiteModel, k: &Kept, h: f64| {
        let plot = k.polar.at_given_height(k.t_utc_ns);
        model.measure_at_height(site, &plot, h, 0.0).ok()
    };
    // d(h): the newer placement less the older one carried forward.
    let residual = |h: f64| -> Option<(Vector2<f64>, Matrix2<f64>)> {
        let a = place(site_a, older, h)?;
        let b = place(site_b, newer, h)?;
        let d = b.z - (a.z + velocity_mps * dt);
        Some((d, a.r + b.r + velocity_cov * (dt * dt)))
    };
    let mut h = start_m;
    let mut var = f64::INFINITY;
    for _ in 0..ITERATIONS {
        let (d, s) = residual(h)?;
        let (d2, _) = residual(h + DERIVATIVE_STEP_M)?;
        let jac = (d2 - d) / DERIVATIVE_STEP_M;
        let w = s.try_inverse()?;
        let info = (jac.transpose() * w * jac)[(0, 0)];
        if !(info.is_finite() && info > 0.0) {
            return None;
        }
        let step = (jac.transpose() * w * d)[(0, 0)] / info;
        h -= step;
        var = 1.0 / info;
        if !h.is_finite() || h < HEIGHT_SPAN_M.0 || h > HEIGHT_SPAN_M.1 {
            return None;
        }
    }
    let (d, s) = residual(h)?;
    let chi2 = (d.transpose() * s.try_inverse()? * d)[(0, 0)];
    (chi2.is_finite() && chi2 <= PAIR_CHI2_MAX && var.is_finite()).then_some((h, var))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measurement::SiteModel;
    use crate::types::{PlotOrigin, PlotPolar};
    use boresight_geo::{Geodetic, Polar, Stereographic};
    use boresight_wire::RadarSite;

    fn model() -> StereographicMeasurementModel {
        StereographicMeasurementModel {
            plane: Stereographic::new(Geodetic::from_degrees(50.0, 8.5, 0.0)),
            assumed_altitude_m: 6000.0,
            assumed_altitude_sigma_m: 3000.0,
            flight_level_sigma_fraction: 0.0,
            flight_level_floor_sigma_m: 0.0,
        }
    }

    fn site(index: usize, lat: f64, lon: f64, plane: &Stereographic) -> SiteModel {
        SiteModel::new(
            &RadarSite {
                id: index as u16 + 1,
                name: format!("r{index}"),
                lat_deg: lat,
                lon_deg: lon,
                alt_m: 100.0,
                sigma_range_m: 50.0,
                sigma_azimuth_rad: 0.08f64.to_radians(),
                scan_period_s: 4.0,
                max_range_m: 250_000.0,
            },
            index,
            plane,
        )
    }

    /// An exact (noise-free) heightless measurement of the point `p` by `site` at `t`.
    fn seen(site: &SiteModel, p: &Geodetic, t_utc_ns: i64) -> Measurement {
        let polar: Polar = site.frame.polar_of(&p.to_ecef());
        let origin = PlotOrigin {
            radar_id: site.id,
            radar_index: site.index,
            sequence: 0,
            published_mono_ns: 0,
            truth_id: 1,
            mode_s_address: None,
            mode_3a: None,
            altitude_m: None,
            height_m: None,
            polar: PlotPolar {
                slant_range_m: polar.slant_range_m,
                azimuth_rad: polar.azimuth.radians(),
                bias_sigma_rad: 0.0,
                range_bias_sigma_m: 0.0,
            },
            report: Default::default(),
        };
        Measurement {
            z: Vector2::zeros(),
            r: Matrix2::identity(),
            t_utc_ns,
            origin,
        }
    }

    #[test]
    fn two_radars_on_either_side_find_an_aircraft_s_height_and_one_radar_learns_nothing() {
        let m = model();
        let sites = [site(0, 50.0, 8.0, &m.plane), site(1, 50.0, 9.6, &m.plane)];
        // A hovering aircraft (velocity 0) at 11 km between the two, 40–80 km from each.
        let truth = Geodetic::from_degrees(50.2, 8.6, 11_000.0);
        let mut h = HeightFromRanges::default();
        let zero = (Vector2::zeros(), Matrix2::zeros());
        for k in 0..4 {
            let t = k * 2_000_000_000;
            h.learn(
                &m,
                &sites,
                &seen(&sites[0], &truth, t),
                zero.0,
                zero.1,
                6000.0,
            );
            if k == 0 {
                assert!(h.at(t).is_none(), "one radar's plot alone says nothing");
            }
            h.learn(
                &m,
                &sites,
                &seen(&sites[1], &truth, t + 1_000_000_000),
                zero.0,
                zero.1,
                6000.0,
            );
        }
        let (est, sigma) = h.at(7_000_000_000).expect("pairs fused");
        assert!((est - 11_000.0).abs() < 5.0, "{est}");
        assert!(sigma < 3000.0, "{sigma}");
        assert!(h.pairs_fused >= 4);

        // The same radar over and over: no pair, no height.
        let mut lone = HeightFromRanges::default();
        for k in 0..5 {
            let t = k * 4_000_000_000;
            lone.learn(
                &m,
                &sites,
                &seen(&sites[0], &truth, t),
                zero.0,
                zero.1,
                6000.0,
            );
        }
        assert!(lone.at(20_000_000_000).is_none());
    }

    #[test]
    fn plots_of_two_different_aircraft_are_no_pair() {
        let m = model();
        let sites = [site(0, 50.0, 8.0, &m.plane), site(1, 50.0, 9.6, &m.plane)];
        let a = Geodetic::from_degrees(50.2, 8.6, 11_000.0);
        let b = Geodetic::from_degrees(50.25, 8.7, 4_000.0);
        let mut h = HeightFromRanges::default();
        let zero = (Vector2::zeros(), Matrix2::zeros());
        h.learn(&m, &sites, &seen(&sites[0], &a, 0), zero.0, zero.1, 6000.0);
        h.learn(
            &m,
            &sites,
            &seen(&sites[1], &b, 1_000_000_000),
            zero.0,
            zero.1,
            6000.0,
        );
        assert!(h.at(1_000_000_000).is_none());
        assert_eq!(h.pairs_fused, 0);
    }
}
