//! The `ClutterModel` role: the false-plot density β_FT (per m², per scan) of each radar at each
//! place, which the track score weighs every plot against ([`crate::score`]).
//!
//! Variants: [`FixedClutter`] (one configured density) and [`CellClutterEstimator`] (estimated
//! per radar and per cell from the data).

use crate::measurement::SiteModel;
use nalgebra::Vector2;

/// The role: β_FT(r, z), and what the model learns from a plot that no confirmed track took.
pub trait ClutterModel {
    /// False plots per m² per scan of radar `radar_index` at `z` (system plane), at time
    /// `t_utc_ns`; always positive and finite.
    fn density_per_m2(&self, radar_index: usize, z: &Vector2<f64>, t_utc_ns: i64) -> f64;
    /// A plot of radar `radar_index` at `z`, `t_utc_ns` that no confirmed track took.
    fn observe_unclaimed(&mut self, radar_index: usize, z: &Vector2<f64>, t_utc_ns: i64);
}

/// β_FT = a configured constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedClutter {
    pub density_per_m2: f64,
}

impl ClutterModel for FixedClutter {
    fn density_per_m2(&self, _: usize, _: &Vector2<f64>, _: i64) -> f64 {
        self.density_per_m2
    }
    fn observe_unclaimed(&mut self, _: usize, _: &Vector2<f64>, _: i64) {}
}

/// One cell of one radar.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cell {
    /// Exponentially weighted count of unclaimed plots, as of `t_utc_ns`.
    weight: f64,
    t_utc_ns: i64,
    /// Area of the cell inside the radar's coverage, m² (0: outside).
    covered_m2: f64,
}

/// One radar's grid.
#[derive(Debug, Clone)]
struct RadarGrid {
    /// Centre of the grid: the site in the system plane.
    centre: Vector2<f64>,
    /// Cells per side; cell (i, j) covers [centre + (i − n/2) c, … + c) × the same in y.
    side: usize,
    cell_m: f64,
    scan_s: f64,
    /// First plot seen of the radar (start of its exposure), UTC ns.
    start_utc_ns: Option<i64>,
    cells: Vec<Cell>,
}

/// The recursive average of the plots no confirmed track took, per radar and per cell of
/// side c in the system plane (a grid centred on the radar, as far as its `max_range_m`):
///
/// w ← w e^(−Δt/τ) + 1 at each such plot (w the cell's weighted count, τ = `time_constant_s`),
///
/// E(t) = τ (1 − e^(−(t − t₀)/τ)) the radar's weighted exposure since its first plot t₀, and
///
/// λ = (w e^(−(t − t_w)/τ) + λ₀ A T₀ / T) / (E + T₀) plots per second in the cell,
/// β_FT = λ T / A,
///
/// A the cell's area inside the coverage circle (plots fall only there), T the radar's scan
/// period, λ₀ = `prior_density_per_m2` per scan, T₀ = `prior_weight_s`: the prior pulls an
/// unobserved cell's density to λ₀ and is outweighed by τ of data. Plots of aircraft whose
/// tracks are still tentative count too (a slight overestimate where aircraft appear; they
/// cost the track a little score, never a plot).
#[derive(Debug, Clone)]
pub struct CellClutterEstimator {
    grids: Vec<RadarGrid>,
    time_constant_s: f64,
    prior_density_per_m2: f64,
    prior_weight_s: f64,
}

/// The grid's side is capped (a very long range with a small cell gets larger cells).
const MAX_CELLS_PER_SIDE: usize = 256;
/// Points per cell side when measuring the covered area.
const AREA_SAMPLES: usize = 8;

impl CellClutterEstimator {
    pub fn new(
        sites: &[SiteModel],
        cell_m: f64,
        time_constant_s: f64,
        prior_density_per_m2: f64,
        prior_weight_s: f64,
    ) -> Self {
        let grids = sites
            .iter()
            .map(|s| {
                let range = s.max_range_m.clamp(1.0, 5.0e6);
                let mut side = (2.0 * range / cell_m).ceil().max(1.0) as usize;
                let mut c = cell_m;
                if side > MAX_CELLS_PER_SIDE {
                    side = MAX_CELLS_PER_SIDE;
                    c = 2.0 * range / side as f64;
                }
                let half = side as f64 * c / 2.0;
                let mut cells = Vec::with_capacity(side * side);
                for j in 0..side {
                    for i in 0..side {
                        let mut inside = 0usize;
                        for a in 0..AREA_SAMPLES {
                            for b in 0..AREA_SAMPLES {
                                let x =
                                    -half + (i as f64 + (a as f64 + 0.5) / AREA_SAMPLES as f64) * c;
                                let y =
                                    -half + (j as f64 + (b as f64 + 0.5) / AREA_SAMPLES as f64) * c;
                                inside += usize::from(x.hypot(y) <= range);
                            }
                        }
                        cells.push(Cell {
                            weight: 0.0,
                            t_utc_ns: i64::MIN,
                            covered_m2: c * c * inside as f64
                                / (AREA_SAMPLES * AREA_SAMPLES) as f64,
                        });
                    }
                }
                RadarGrid {
                    centre: Vector2::new(s.plane.x_m, s.plane.y_m),
                    side,
                    cell_m: c,
                    scan_s: s.scan_period_ns as f64 * 1e-9,
                    start_utc_ns: None,
                    cells,
                }
            })
            .collect();
        Self {
            grids,
            time_constant_s,
            prior_density_per_m2,
            prior_weight_s,
        }
    }

    fn cell_index(g: &RadarGrid, z: &Vector2<f64>) -> usize {
        let half = g.side as f64 * g.cell_m / 2.0;
        let at = |v: f64| (((v + half) / g.cell_m).floor().max(0.0) as usize).min(g.side - 1);
        let d = z - g.centre;
        at(d[1]) * g.side + at(d[0])
    }

    fn decay(&self, from_utc_ns: i64, to_utc_ns: i64) -> f64 {
        if from_utc_ns == i64::MIN || to_utc_ns <= from_utc_ns {
            return 1.0;
        }
        (-((to_utc_ns - from_utc_ns) as f64 * 1e-9) / self.time_constant_s).exp()
    }
}

impl ClutterModel for CellClutterEstimator {
    fn density_per_m2(&self, radar_index: usize, z: &Vector2<f64>, t_utc_ns: i64) -> f64 {
        let Some(g) = self.grids.get(radar_index) else {
            return self.prior_density_per_m2;
        };
        let cell = &g.cells[Self::cell_index(g, z)];
        // A plot outside the coverage circle (a cell with no covered area): the prior.
        if cell.covered_m2 <= 0.0 {
            return self.prior_density_per_m2;
        }
        let exposure_s = g.start_utc_ns.map_or(0.0, |t0| {
            self.time_constant_s * (1.0 - self.decay(t0, t_utc_ns))
        });
        let w = cell.weight * self.decay(cell.t_utc_ns, t_utc_ns);
        let prior_count =
            self.prior_density_per_m2 * cell.covered_m2 / g.scan_s * self.prior_weight_s;
        let rate_per_s = (w + prior_count) / (exposure_s + self.prior_weight_s);
        let density = rate_per_s * g.scan_s / cell.covered_m2;
        if density.is_finite() && density > 0.0 {
            density
        } else {
            self.prior_density_per_m2
        }
    }

    fn observe_unclaimed(&mut self, radar_index: usize, z: &Vector2<f64>, t_utc_ns: i64) {
        let tau = self.time_constant_s;
        let Some(g) = self.grids.get_mut(radar_index) else {
            return;
        };
        g.start_utc_ns = Some(g.start_utc_ns.map_or(t_utc_ns, |t0| t0.min(t_utc_ns)));
        let k = Self::cell_index(g, z);
        let cell = &mut g.cells[k];
        let t = t_utc_ns.max(cell.t_utc_ns);
        let decay = if cell.t_utc_ns == i64::MIN {
            1.0
        } else {
            (-((t - cell.t_utc_ns) as f64 * 1e-9) / tau).exp()
        };
        cell.weight = cell.weight * decay + 1.0;
        cell.t_utc_ns = t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boresight_geo::{Geodetic, Stereographic};
    use boresight_wire::RadarSite;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn site() -> SiteModel {
        let plane = Stereographic::new(Geodetic::from_degrees(50.0, 8.0, 0.0));
        let s = RadarSite {
            id: 1,
            name: "a".into(),
            lat_deg: 50.0,
            lon_deg: 8.0,
            alt_m: 100.0,
            sigma_range_m: 50.0,
            sigma_azimuth_rad: 0.001,
            scan_period_s: 4.0,
            max_range_m: 100e3,
        };
        SiteModel::new(&s, 0, &plane)
    }

    #[test]
    fn the_estimate_converges_to_the_true_density_and_starts_at_the_prior() {
        let prior = 1e-12;
        let mut e = CellClutterEstimator::new(&[site()], 20e3, 120.0, prior, 6.0);
        let z0 = Vector2::new(30e3, -10e3);
        let first = e.density_per_m2(0, &z0, 1);
        assert!((first / prior - 1.0).abs() < 0.05, "{first}");
        // 50 false plots per scan over the coverage disc, 200 scans.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let area = std::f64::consts::PI * 100e3f64.powi(2);
        let truth = 50.0 / area;
        let scan_ns = 4_000_000_000i64;
        for k in 0..200i64 {
            for _ in 0..50 {
                let (r, a): (f64, f64) = (
                    rng.random::<f64>().sqrt() * 100e3,
                    rng.random::<f64>() * std::f64::consts::TAU,
                );
                let z = Vector2::new(r * a.sin(), r * a.cos());
                e.observe_unclaimed(0, &z, 1 + k * scan_ns + rng.random_range(0..scan_ns));
            }
        }
        let now = 200 * scan_ns;
        // Averaged over cells, within 15 % (each cell's count is Poisson-noisy).
        let mut sum = 0.0;
        let mut n = 0.0;
        for x in (-80..=80).step_by(20) {
            for y in (-80..=80).step_by(20) {
                let z = Vector2::new(x as f64 * 1e3, y as f64 * 1e3);
                if z.norm() < 90e3 {
                    sum += e.density_per_m2(0, &z, now);
                    n += 1.0;
                }
            }
        }
        let mean = sum / n;
        assert!((mean / truth - 1.0).abs() < 0.15, "{mean} vs {truth}");
        // Unknown radar, and outside the coverage: the prior.
        assert_eq!(e.density_per_m2(5, &z0, now), prior);
        assert_eq!(e.density_per_m2(0, &Vector2::new(99e3, 99e3), now), prior);
    }
}
