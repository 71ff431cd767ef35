//! The Cramér–Rao lower bound of the azimuth biases for the samples used,
//! accumulated online by the recipe of references.md.
//!
//! Model for radar i at site sᵢ and sample k with the aircraft at pₖ, in the
//! ground plane (here the stereographic system plane, with the ground-plane
//! distance r and plane azimuth θ):
//!
//!   r_ik = |pₖ − sᵢ| + n_r,  θ_ik = atan2(xₖ − s_ix, yₖ − s_iy) + b_θi + n_θ,
//!   Rᵢ = diag(σ_rᵢ², σ_θᵢ²),
//!   A_ik = [uᵀ; tᵀ/r],  u = (sin θ, cos θ),  t = (cos θ, −sin θ),
//!   B_ik = (0, 1)ᵀ in radar i's column (azimuth biases only: the method's model).
//!
//! pₖ appears in one sample only and is eliminated sample by sample:
//!
//!   J_pp,k = Σᵢ Aᵀ R⁻¹ A,  J_βp,k = Σᵢ Bᵀ R⁻¹ A,  J_ββ,k = Σᵢ Bᵀ R⁻¹ B,
//!   CRLB(β) = [Σₖ (J_ββ,k − J_βp,k J_pp,k⁻¹ J_βp,kᵀ)]⁻¹.
//!
//! The weighted estimator accumulates the same information from the exact
//! measurement model on the earth; this independent flat-plane recipe is what its
//! σ is checked against. The bound is evaluated at the samples' reference points
//! (the true positions are not known) and is not discounted by a forgetting factor:
//! it is the bound of all samples used. A singular sum means a bias the samples
//! cannot observe: reported as such ([`crate::information`]), never inverted.

use boresight_geo::PlaneXy;
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::information::solve_information;

/// One radar of a sample, as the bound needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrlbRadar {
    pub radar_index: usize,
    /// The site in the plane.
    pub site: PlaneXy,
    pub sigma_range_m: f64,
    pub sigma_azimuth_rad: f64,
}

/// The per-sample information J_ββ − J_βp J_pp⁻¹ J_βpᵀ (m × m, over the sample's
/// radars in the given order, row-major), or `None` when J_pp is singular.
pub fn sample_information(target: &PlaneXy, radars: &[CrlbRadar]) -> Option<Vec<f64>> {
    let m = radars.len();
    let mut jpp = Matrix2::zeros();
    // J_βp rows (azimuth bias of radar i against p), and J_ββ diagonal.
    let mut jbp = Vec::with_capacity(m);
    let mut jbb = Vec::with_capacity(m);
    for r in radars {
        let (dx, dy) = (target.x_m - r.site.x_m, target.y_m - r.site.y_m);
        let range = dx.hypot(dy);
        if !(range > 0.0) {
            return None;
        }
        let theta = dx.atan2(dy);
        let u = Vector2::new(theta.sin(), theta.cos());
        let t = Vector2::new(theta.cos(), -theta.sin()) / range;
        let wr = 1.0 / (r.sigma_range_m * r.sigma_range_m);
        let wt = 1.0 / (r.sigma_azimuth_rad * r.sigma_azimuth_rad);
        jpp += u * u.transpose() * wr + t * t.transpose() * wt;
        jbp.push(t * wt);
        jbb.push(wt);
    }
    let inv = jpp.try_inverse()?;
    let mut out = vec![0.0; m * m];
    for a in 0..m {
        for b in 0..m {
            let schur = jbp[a].dot(&(inv * jbp[b]));
            out[a * m + b] = if a == b { jbb[a] } else { 0.0 } - schur;
        }
    }
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// The accumulated bound over all radars.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrlbAccumulator {
    n: usize,
    /// Σₖ of the per-sample information, row-major n × n.
    information: Vec<f64>,
    samples: u64,
}

impl CrlbAccumulator {
    pub fn new(radars: usize) -> Self {
        Self { n: radars, information: vec![0.0; radars * radars], samples: 0 }
    }

    /// True when the arrays match `radars` (a restored state is checked).
    pub fn is_consistent(&self, radars: usize) -> bool {
        self.n == radars && self.information.len() == radars * radars
    }

    /// Adds one sample with the aircraft at `target` (plane).
    pub fn update(&mut self, target: &PlaneXy, radars: &[CrlbRadar]) {
        if radars.iter().any(|r| r.radar_index >= self.n) {
            return;
        }
        let Some(info) = sample_information(target, radars) else { return };
        let m = radars.len();
        for a in 0..m {
            for b in 0..m {
                self.information[radars[a].radar_index * self.n + radars[b].radar_index] += info[a * m + b];
            }
        }
        self.samples += 1;
    }

    /// √CRLB per radar, radians; `None` where the bias is not observable.
    pub fn sigmas(&self, rcond: f64) -> Vec<Option<f64>> {
        solve_information(self.n, &self.information, &vec![0.0; self.n], rcond)
            .variance
            .into_iter()
            .map(|v| v.map(f64::sqrt))
            .collect()
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// references.md: two radars, one sample, azimuth biases only:
    /// var(b̂_θ1) = σ_θ1² + (σ_r2² + cos²γ σ_r1²) / (r₁² sin²γ).
    #[test]
    fn one_two_radar_sample_matches_the_closed_form() {
        let (st, sr) = (0.08_f64.to_radians(), 70.0);
        // Radar 1 at the origin, target 100 km north; radar 2 seen from the target at γ = 60°.
        let r1 = 100_000.0;
        let target = PlaneXy { x_m: 0.0, y_m: r1 };
        let gamma = 60_f64.to_radians();
        let r2 = 80_000.0;
        // Direction from the target to radar 1 is south (180°); to radar 2, 180° − γ.
        let dir = std::f64::consts::PI - gamma;
        let site2 = PlaneXy { x_m: target.x_m + r2 * dir.sin(), y_m: target.y_m + r2 * dir.cos() };
        let radars = [
            CrlbRadar { radar_index: 0, site: PlaneXy { x_m: 0.0, y_m: 0.0 }, sigma_range_m: sr, sigma_azimuth_rad: st },
            CrlbRadar { radar_index: 1, site: site2, sigma_range_m: sr, sigma_azimuth_rad: st },
        ];
        let mut acc = CrlbAccumulator::new(2);
        acc.update(&target, &radars);
        let got = acc.sigmas(1e-12)[0].unwrap();
        let want = (st * st + (sr * sr + gamma.cos().powi(2) * sr * sr) / (r1 * r1 * gamma.sin().powi(2))).sqrt();
        assert!((got / want - 1.0).abs() < 1e-9, "{} {}", got.to_degrees(), want.to_degrees());
        // The worked example of references.md: ≈ 0.095° per sample.
        assert!((want.to_degrees() - 0.095).abs() < 0.001, "{}", want.to_degrees());
    }

    #[test]
    fn a_radar_without_samples_is_unobservable() {
        let acc = CrlbAccumulator::new(3);
        assert_eq!(acc.sigmas(1e-9), vec![None, None, None]);
    }
}
