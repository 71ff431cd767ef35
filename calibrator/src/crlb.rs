//! The Cramér–Rao lower bound of the azimuth biases for the samples used,
//! accumulated online as docs/accuracy.md, "The Cramér–Rao bound as computed here", describes.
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
//!
//! # The joint bound ([`JointCrlbAccumulator`])
//! The same recipe for the joint estimator's model ([`crate::estimator::JointEstimator`]):
//! per radar β_i = (b_θ, b_r, g, τ), per sample the nuisance pₖ = (x, y, h), the aircraft in
//! the plane and its geometric height. In the plane, with the earth's curvature kept as the
//! drop of the tangent plane (d the ground distance, R the mean earth radius):
//!
//!   Δh = h − h_site − d²/(2R),  ρ = √(d² + Δh²),  θ = atan2(x − s_x, y − s_y),
//!   ∂ρ/∂(x, y) = (1 − Δh/R)(x − s_x, y − s_y)/ρ,  ∂ρ/∂h = Δh/ρ,  ∂θ/∂(x, y) = (y − s_y, −(x − s_x))/d²,
//!   range row: b_r → 1, g → ρ·10⁻⁶, τ → −∂ρ/∂p·v;  azimuth row: b_θ → 1, τ → −∂θ/∂p·v,
//!
//! and the height prior as a measurement of h with σ_h (none: h known, p = (x, y)), with the
//! common atmosphere columns (height offset → −1, ISA correction → −∂h/∂ΔT; with h known
//! they move to the range rows as ∂ρ/∂h and ∂ρ/∂h·∂h/∂ΔT). With
//! J = Hᵀ R⁻¹ H over (p, β) the per-sample information is the Schur complement
//! J_ββ − J_βp J_pp⁻¹ J_pβ, summed over the samples and solved as the estimator solves
//! its information ([`solve_joint_information`]: time offsets anchored to their mean, the
//! same observability floor). The estimator takes its gradients from the exact earth; this
//! independent plane model is what its σ is checked against.

use boresight_geo::PlaneXy;
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::estimator::aircraft_effect::{AircraftEffects, SampleEffect};
use crate::estimator::{
    parameter_count, solve_joint_information, AtmosphereParameter, JointLayout, JointParameterKind,
    ATMOSPHERE_PARAMETERS, PARAMETERS_PER_RADAR,
};
use crate::information::solve_information;

/// Mean earth radius of the joint bound's curvature drop, metres.
pub const MEAN_EARTH_RADIUS_M: f64 = 6_371_000.0;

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
        Self {
            n: radars,
            information: vec![0.0; radars * radars],
            samples: 0,
        }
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
        let Some(info) = sample_information(target, radars) else {
            return;
        };
        let m = radars.len();
        for a in 0..m {
            for b in 0..m {
                self.information[radars[a].radar_index * self.n + radars[b].radar_index] +=
                    info[a * m + b];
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

/// One radar of a sample, as the joint bound needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCrlbRadar {
    pub radar_index: usize,
    /// The site in the plane and its height (the same datum as the aircraft's).
    pub site: PlaneXy,
    pub site_height_m: f64,
    pub sigma_range_m: f64,
    pub sigma_azimuth_rad: f64,
}

/// The aircraft of a sample, as the joint bound needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCrlbTarget {
    pub position: PlaneXy,
    /// Geometric height, metres.
    pub height_m: f64,
    /// Horizontal velocity in the plane, m/s; `None`: the sample carries no time information.
    pub velocity_mps: Option<[f64; 2]>,
    /// σ of the height prior, metres; `None` or 0: the height is known.
    pub height_sigma_m: Option<f64>,
    /// ∂h/∂ΔT of the pressure-altitude conversion, metres per kelvin.
    pub height_per_kelvin_m: f64,
    /// The aircraft (a stable key), for its transponder delay; `None`: its only sample.
    pub aircraft: Option<u64>,
    /// The sample's time, UTC ns (when an aircraft's delay is forgotten).
    pub t_ns: i64,
}

/// The per-sample joint information J_ββ − J_βp J_pp⁻¹ J_pβ over the sample's radars in the
/// given order (4 columns per radar, [`JointParameterKind::slot`], then the 2 atmosphere
/// columns, [`AtmosphereParameter::slot`]; row-major), or `None` when J_pp is singular or an
/// input is not finite.
pub fn joint_sample_information(
    target: &JointCrlbTarget,
    radars: &[JointCrlbRadar],
    layout: JointLayout,
) -> Option<Vec<f64>> {
    joint_sample_information_with_delay(target, radars, layout).map(|(info, _, _)| info)
}

/// Most radars a sample holds ([`crate::sync`]): the per-sample matrices of up to this many
/// live on the stack.
const STACK_RADARS: usize = 3;
/// Columns of H (position and height, the radars' parameters, the atmosphere, the delay) and
/// rows (range and azimuth per radar, the height prior) for [`STACK_RADARS`].
const STACK_COLUMNS: usize = 3 + PARAMETERS_PER_RADAR * STACK_RADARS + ATMOSPHERE_PARAMETERS + 1;
const STACK_ROWS: usize = 2 * STACK_RADARS + 1;

/// As [`joint_sample_information`], and the transponder delay's column (1 in every range
/// row, [`crate::estimator::aircraft_effect`]) after the position is eliminated: J_βd, J_dd.
///
/// Why by hand and not with nalgebra's dynamic matrices: this runs once per sample used and
/// H is 7 × 18 with at most 8 non-zero entries a row; the dense product and its allocations
/// were a fifth of the calibrator's instructions (callgrind, docs/accuracy.md). Up to
/// [`STACK_RADARS`] radars every matrix is on the stack; J = Hᵀ W H sums only the non-zero
/// entries of each row.
pub fn joint_sample_information_with_delay(
    target: &JointCrlbTarget,
    radars: &[JointCrlbRadar],
    layout: JointLayout,
) -> Option<(Vec<f64>, Vec<f64>, f64)> {
    let m = radars.len();
    let height_sigma = target.height_sigma_m.filter(|s| *s > 0.0);
    let d = if height_sigma.is_some() { 3 } else { 2 };
    let per_radar = PARAMETERS_PER_RADAR * m;
    let cols = per_radar + ATMOSPHERE_PARAMETERS;
    let rows = 2 * m + usize::from(height_sigma.is_some());
    let width = d + cols + 1;
    let mut h_stack = [0.0; STACK_ROWS * STACK_COLUMNS];
    let mut j_stack = [0.0; STACK_COLUMNS * STACK_COLUMNS];
    let (mut h_heap, mut j_heap);
    let (h, j): (&mut [f64], &mut [f64]) = if m <= STACK_RADARS {
        (&mut h_stack[..rows * width], &mut j_stack[..width * width])
    } else {
        h_heap = vec![0.0; rows * width];
        j_heap = vec![0.0; width * width];
        (&mut h_heap, &mut j_heap)
    };
    let mut w_stack = [0.0; STACK_ROWS];
    let mut w_heap;
    let w: &mut [f64] = if m <= STACK_RADARS {
        &mut w_stack[..rows]
    } else {
        w_heap = vec![0.0; rows];
        &mut w_heap
    };
    let atmosphere = layout.atmosphere;
    let (offset_col, isa_col) = (
        d + per_radar + AtmosphereParameter::HeightOffset.slot(),
        d + per_radar + AtmosphereParameter::IsaDeviation.slot(),
    );
    let per_kelvin = target.height_per_kelvin_m;
    // H over (p, β, d), and the weights.
    let delay_col = d + cols;
    let (tx, ty) = (target.position.x_m, target.position.y_m);
    for (i, r) in radars.iter().enumerate() {
        let (dx, dy) = (tx - r.site.x_m, ty - r.site.y_m);
        let ground2 = dx * dx + dy * dy;
        if !(ground2 > 0.0) {
            return None;
        }
        let dh = target.height_m - r.site_height_m - ground2 / (2.0 * MEAN_EARTH_RADIUS_M);
        let rho = (ground2 + dh * dh).sqrt();
        let scale = (1.0 - dh / MEAN_EARTH_RADIUS_M) / rho;
        let grad_range = [scale * dx, scale * dy];
        let grad_az = [dy / ground2, -dx / ground2];
        let (rr, ra) = (2 * i * width, (2 * i + 1) * width);
        h[rr + delay_col] = 1.0;
        h[rr] = grad_range[0];
        h[rr + 1] = grad_range[1];
        h[ra] = grad_az[0];
        h[ra + 1] = grad_az[1];
        if d == 3 {
            h[rr + 2] = dh / rho;
        } else if atmosphere {
            h[rr + offset_col] = dh / rho;
            h[rr + isa_col] = dh / rho * per_kelvin;
        }
        let c = d + PARAMETERS_PER_RADAR * i;
        h[ra + c + JointParameterKind::AzimuthBias.slot()] = 1.0;
        if layout.range_offset {
            h[rr + c + JointParameterKind::RangeOffset.slot()] = 1.0;
        }
        if layout.range_gain {
            h[rr + c + JointParameterKind::RangeGain.slot()] = rho * 1e-6;
        }
        if let Some(v) = target.velocity_mps.filter(|_| layout.time_offset) {
            let t = c + JointParameterKind::TimeOffset.slot();
            h[rr + t] = -(grad_range[0] * v[0] + grad_range[1] * v[1]);
            h[ra + t] = -(grad_az[0] * v[0] + grad_az[1] * v[1]);
        }
        w[2 * i] = 1.0 / (r.sigma_range_m * r.sigma_range_m);
        w[2 * i + 1] = 1.0 / (r.sigma_azimuth_rad * r.sigma_azimuth_rad);
    }
    if let Some(sigma) = height_sigma {
        let rh = 2 * m * width;
        h[rh + 2] = 1.0;
        w[2 * m] = 1.0 / (sigma * sigma);
        if atmosphere {
            h[rh + offset_col] = -1.0;
            h[rh + isa_col] = -per_kelvin;
        }
    }
    if !(h.iter().all(|v| v.is_finite()) && w.iter().all(|v| v.is_finite() && *v > 0.0)) {
        return None;
    }
    // J = Hᵀ W H over each row's non-zero entries (the upper triangle, then mirrored).
    let mut nz = [0usize; STACK_COLUMNS];
    for (row, &wr) in h.chunks_exact(width).zip(w.iter()) {
        let mut count = 0;
        for (c, &v) in row.iter().enumerate() {
            if v != 0.0 {
                if count < nz.len() {
                    nz[count] = c;
                }
                count += 1;
            }
        }
        if count > nz.len() {
            // More non-zero entries than the stack list holds (many radars): all of them.
            for a in 0..width {
                let wa = wr * row[a];
                for b in a..width {
                    j[a * width + b] += wa * row[b];
                }
            }
            continue;
        }
        for (k, &a) in nz[..count].iter().enumerate() {
            let wa = wr * row[a];
            for &b in &nz[k..count] {
                j[a * width + b] += wa * row[b];
            }
        }
    }
    for a in 0..width {
        for b in 0..a {
            j[a * width + b] = j[b * width + a];
        }
    }
    // J_pp⁻¹ (2 × 2 or 3 × 3), then info = J_ββ − J_βp J_pp⁻¹ J_pβ over the columns after p.
    let mut inv = [[0.0; 3]; 3];
    if d == 3 {
        let jpp = nalgebra::Matrix3::from_fn(|a, b| j[a * width + b]);
        let i3 = jpp.try_inverse()?;
        for (a, row) in inv.iter_mut().enumerate() {
            for (b, v) in row.iter_mut().enumerate() {
                *v = i3[(a, b)];
            }
        }
    } else {
        let jpp = Matrix2::from_fn(|a, b| j[a * width + b]);
        let i2 = jpp.try_inverse()?;
        for a in 0..2 {
            for b in 0..2 {
                inv[a][b] = i2[(a, b)];
            }
        }
    }
    let n = cols + 1;
    // T = J_βp J_pp⁻¹, row by row.
    let mut t_stack = [[0.0; 3]; STACK_COLUMNS];
    let mut t_heap;
    let t: &mut [[f64; 3]] = if n <= STACK_COLUMNS {
        &mut t_stack[..n]
    } else {
        t_heap = vec![[0.0; 3]; n];
        &mut t_heap
    };
    for (a, ta) in t.iter_mut().enumerate() {
        let jb = &j[(d + a) * width..(d + a) * width + d];
        for (k, tk) in ta.iter_mut().enumerate().take(d) {
            *tk = (0..d).map(|l| jb[l] * inv[l][k]).sum();
        }
    }
    let info = |a: usize, b: usize| {
        let jb = &j[(d + b) * width..(d + b) * width + d];
        j[(d + a) * width + d + b] - (0..d).map(|k| t[a][k] * jb[k]).sum::<f64>()
    };
    let mut out = Vec::with_capacity(cols * cols);
    for a in 0..cols {
        for b in 0..cols {
            out.push(info(a, b));
        }
    }
    let l_ab: Vec<f64> = (0..cols).map(|k| info(k, cols)).collect();
    let l_aa = info(cols, cols);
    (out.iter().chain(&l_ab).all(|v| v.is_finite()) && l_aa.is_finite())
        .then_some((out, l_ab, l_aa))
}

/// The accumulated joint bound over all radars.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointCrlbAccumulator {
    n: usize,
    layout: JointLayout,
    /// Σₖ of the per-sample information, row-major ([`parameter_count`], [`JointParameterKind::index`],
    /// [`AtmosphereParameter::index`]).
    information: Vec<f64>,
    samples: u64,
    /// σ_d of the transponder delays, metres (0: not modelled); `information` is then the
    /// effective one, the delays eliminated ([`crate::estimator::aircraft_effect`]).
    #[serde(default)]
    transponder_delay_sigma_m: f64,
    #[serde(default)]
    effects: AircraftEffects,
    /// η is not needed for a bound: the effects fold into this scratch vector.
    #[serde(skip)]
    scratch_eta: Vec<f64>,
}

impl JointCrlbAccumulator {
    pub fn new(radars: usize, layout: JointLayout) -> Self {
        let p = parameter_count(radars);
        Self {
            n: radars,
            layout,
            information: vec![0.0; p * p],
            samples: 0,
            transponder_delay_sigma_m: 0.0,
            effects: AircraftEffects::new(),
            scratch_eta: Vec::new(),
        }
    }

    /// The bound with each aircraft's transponder delay a random effect of σ `sigma_m`
    /// (0: not modelled, the default), as [`crate::estimator::JointEstimator::with_transponder_delay`].
    pub fn with_transponder_delay(mut self, sigma_m: f64) -> Self {
        self.set_transponder_delay(sigma_m);
        self
    }

    pub fn set_transponder_delay(&mut self, sigma_m: f64) {
        self.transponder_delay_sigma_m =
            crate::estimator::aircraft_effect::transponder_delay_sigma_or_off(sigma_m);
    }

    /// True when the arrays match `radars` (a restored state is checked).
    pub fn is_consistent(&self, radars: usize) -> bool {
        let p = parameter_count(radars);
        self.n == radars && self.information.len() == p * p && self.effects.is_consistent(p)
    }

    /// Takes a (possibly changed) configuration's layout after a restore: a parameter switched
    /// off keeps the information gathered, unused.
    pub fn set_layout(&mut self, layout: JointLayout) {
        self.layout = layout;
    }

    /// Adds one sample.
    pub fn update(&mut self, target: &JointCrlbTarget, radars: &[JointCrlbRadar]) {
        if radars.iter().any(|r| r.radar_index >= self.n) {
            return;
        }
        let Some((info, l_ab, l_aa)) =
            joint_sample_information_with_delay(target, radars, self.layout)
        else {
            return;
        };
        let p = parameter_count(self.n);
        let per_radar = PARAMETERS_PER_RADAR * radars.len();
        let cols = per_radar + ATMOSPHERE_PARAMETERS;
        let index = |c: usize| {
            if c < per_radar {
                JointParameterKind::ALL[c % PARAMETERS_PER_RADAR]
                    .index(radars[c / PARAMETERS_PER_RADAR].radar_index)
            } else {
                AtmosphereParameter::ALL[c - per_radar].index(self.n)
            }
        };
        for a in 0..cols {
            for b in 0..cols {
                self.information[index(a) * p + index(b)] += info[a * cols + b];
            }
        }
        self.samples += 1;
        if self.transponder_delay_sigma_m > 0.0 {
            let columns: Vec<usize> = (0..cols).map(index).collect();
            let effect = SampleEffect {
                columns: &columns,
                l_ab: &l_ab,
                l_aa,
                eta_a: 0.0,
            };
            self.scratch_eta.resize(p, 0.0);
            // The estimator's own fold (one home for the delays' elimination).
            self.effects.fold_sample(
                &mut self.information,
                &mut self.scratch_eta,
                p,
                target.aircraft,
                u64::MAX - self.samples,
                target.t_ns,
                &effect,
                self.transponder_delay_sigma_m,
            );
            if self.samples.is_multiple_of(crate::estimator::HOLD_REFRESH) {
                self.effects.purge(target.t_ns);
            }
        }
    }

    /// √CRLB per radar and parameter ([`JointParameterKind::slot`] order; units of the
    /// parameters, time offsets relative to their mean); `None` where not observable or not
    /// estimated.
    pub fn sigmas(&self, rcond: f64) -> Vec<[Option<f64>; PARAMETERS_PER_RADAR]> {
        let sol = self.solve(rcond);
        (0..self.n)
            .map(|i| {
                let mut out = [None; PARAMETERS_PER_RADAR];
                for kind in JointParameterKind::ALL {
                    if self.layout.estimates(kind) {
                        out[kind.slot()] = sol.variance[kind.index(i)].map(f64::sqrt);
                    }
                }
                out
            })
            .collect()
    }

    /// √CRLB of each radar's azimuth bias were it the only unknown (the range offsets and
    /// gains, time offsets and atmosphere corrections known; the positions, heights and
    /// transponder delays still eliminated, as in the joint bound): the inverse of the
    /// azimuth block of the same accumulated information, samples and noise model as
    /// [`Self::sigmas`]. σ_azimuth(joint)/this is the price of estimating the rest; `None`
    /// where the block is singular for that radar.
    pub fn azimuth_only_sigmas(&self, rcond: f64) -> Vec<Option<f64>> {
        let p = parameter_count(self.n);
        let index: Vec<usize> = (0..self.n)
            .map(|i| JointParameterKind::AzimuthBias.index(i))
            .collect();
        let block: Vec<f64> = index
            .iter()
            .flat_map(|&a| index.iter().map(move |&b| (a, b)))
            .map(|(a, b)| self.information.get(a * p + b).copied().unwrap_or(0.0))
            .collect();
        crate::information::solve_information(self.n, &block, &vec![0.0; self.n], rcond)
            .variance
            .into_iter()
            .map(|v| v.map(f64::sqrt))
            .collect()
    }

    /// √CRLB of the atmosphere parameters ([`AtmosphereParameter::slot`] order).
    pub fn atmosphere_sigmas(&self, rcond: f64) -> [Option<f64>; ATMOSPHERE_PARAMETERS] {
        let sol = self.solve(rcond);
        let mut out = [None; ATMOSPHERE_PARAMETERS];
        if self.layout.atmosphere {
            for a in AtmosphereParameter::ALL {
                out[a.slot()] = sol.variance[a.index(self.n)].map(f64::sqrt);
            }
        }
        out
    }

    fn solve(&self, rcond: f64) -> crate::information::ScaledSolution {
        let p = parameter_count(self.n);
        solve_joint_information(self.n, self.layout, &self.information, &vec![0.0; p], rcond)
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use nalgebra::DMatrix;

    /// The product with nalgebra's dense dynamic matrices, as it was before the hand-written
    /// one: the oracle the hand-written product is checked against.
    fn dense_joint_sample_information_with_delay(
        target: &JointCrlbTarget,
        radars: &[JointCrlbRadar],
        layout: JointLayout,
    ) -> Option<(Vec<f64>, Vec<f64>, f64)> {
        let m = radars.len();
        let height_sigma = target.height_sigma_m.filter(|s| *s > 0.0);
        let d = if height_sigma.is_some() { 3 } else { 2 };
        let per_radar = PARAMETERS_PER_RADAR * m;
        let cols = per_radar + ATMOSPHERE_PARAMETERS;
        let rows = 2 * m + usize::from(height_sigma.is_some());
        let atmosphere = layout.atmosphere;
        let (offset_col, isa_col) = (
            d + per_radar + AtmosphereParameter::HeightOffset.slot(),
            d + per_radar + AtmosphereParameter::IsaDeviation.slot(),
        );
        let per_kelvin = target.height_per_kelvin_m;
        // H over (p, β, d), and the weights.
        let delay_col = d + cols;
        let mut h = DMatrix::zeros(rows, d + cols + 1);
        let mut w = vec![0.0; rows];
        let (tx, ty) = (target.position.x_m, target.position.y_m);
        for (i, r) in radars.iter().enumerate() {
            let (dx, dy) = (tx - r.site.x_m, ty - r.site.y_m);
            let ground2 = dx * dx + dy * dy;
            if !(ground2 > 0.0) {
                return None;
            }
            let dh = target.height_m - r.site_height_m - ground2 / (2.0 * MEAN_EARTH_RADIUS_M);
            let rho = (ground2 + dh * dh).sqrt();
            let scale = (1.0 - dh / MEAN_EARTH_RADIUS_M) / rho;
            let grad_range = [scale * dx, scale * dy];
            let grad_az = [dy / ground2, -dx / ground2];
            let (rr, ra) = (2 * i, 2 * i + 1);
            h[(rr, delay_col)] = 1.0;
            h[(rr, 0)] = grad_range[0];
            h[(rr, 1)] = grad_range[1];
            h[(ra, 0)] = grad_az[0];
            h[(ra, 1)] = grad_az[1];
            if d == 3 {
                h[(rr, 2)] = dh / rho;
            } else if atmosphere {
                h[(rr, offset_col)] = dh / rho;
                h[(rr, isa_col)] = dh / rho * per_kelvin;
            }
            let c = d + PARAMETERS_PER_RADAR * i;
            h[(ra, c + JointParameterKind::AzimuthBias.slot())] = 1.0;
            if layout.range_offset {
                h[(rr, c + JointParameterKind::RangeOffset.slot())] = 1.0;
            }
            if layout.range_gain {
                h[(rr, c + JointParameterKind::RangeGain.slot())] = rho * 1e-6;
            }
            if let Some(v) = target.velocity_mps.filter(|_| layout.time_offset) {
                let t = c + JointParameterKind::TimeOffset.slot();
                h[(rr, t)] = -(grad_range[0] * v[0] + grad_range[1] * v[1]);
                h[(ra, t)] = -(grad_az[0] * v[0] + grad_az[1] * v[1]);
            }
            w[rr] = 1.0 / (r.sigma_range_m * r.sigma_range_m);
            w[ra] = 1.0 / (r.sigma_azimuth_rad * r.sigma_azimuth_rad);
        }
        if let Some(sigma) = height_sigma {
            h[(2 * m, 2)] = 1.0;
            w[2 * m] = 1.0 / (sigma * sigma);
            if atmosphere {
                h[(2 * m, offset_col)] = -1.0;
                h[(2 * m, isa_col)] = -per_kelvin;
            }
        }
        if !(h.iter().all(|v| v.is_finite()) && w.iter().all(|v| v.is_finite() && *v > 0.0)) {
            return None;
        }
        let wh = DMatrix::from_fn(rows, d + cols + 1, |r, c| w[r] * h[(r, c)]);
        let j = h.transpose() * wh;
        let jpp = j.view((0, 0), (d, d)).into_owned();
        let jbp = j.view((d, 0), (cols + 1, d)).into_owned();
        let jbb = j.view((d, d), (cols + 1, cols + 1)).into_owned();
        let inv = jpp.try_inverse()?;
        let info = jbb - &jbp * inv * jbp.transpose();
        let out: Vec<f64> = (0..cols * cols)
            .map(|k| info[(k / cols, k % cols)])
            .collect();
        let l_ab: Vec<f64> = (0..cols).map(|k| info[(k, cols)]).collect();
        let l_aa = info[(cols, cols)];
        (out.iter().chain(&l_ab).all(|v| v.is_finite()) && l_aa.is_finite())
            .then_some((out, l_ab, l_aa))
    }

    /// The hand-written per-sample information equals the dense product it replaced, on
    /// pairs, triples and four radars (the heap path), with and without a height prior,
    /// velocity, gain and atmosphere.
    #[test]
    fn the_hand_written_sample_information_matches_the_dense_product() {
        let sites = [
            (PlaneXy { x_m: 0.0, y_m: 0.0 }, 120.0),
            (
                PlaneXy {
                    x_m: 120_000.0,
                    y_m: 0.0,
                },
                250.0,
            ),
            (
                PlaneXy {
                    x_m: 50_000.0,
                    y_m: 100_000.0,
                },
                480.0,
            ),
            (
                PlaneXy {
                    x_m: -30_000.0,
                    y_m: 60_000.0,
                },
                90.0,
            ),
        ];
        let mut checked = 0;
        for (k, &(x, y, height_m)) in [
            (60_000.0, 40_000.0, 9_000.0),
            (-20_000.0, 150_000.0, 3_500.0),
            (140_000.0, 90_000.0, 11_000.0),
        ]
        .iter()
        .enumerate()
        {
            for m in 2..=4 {
                for variant in 0..8u32 {
                    let layout = JointLayout {
                        range_offset: true,
                        range_gain: variant & 1 == 0,
                        time_offset: true,
                        atmosphere: variant & 2 == 0,
                    };
                    let target = JointCrlbTarget {
                        position: PlaneXy { x_m: x, y_m: y },
                        height_m,
                        velocity_mps: (variant & 4 == 0)
                            .then_some([150.0 - 40.0 * k as f64, -90.0]),
                        height_sigma_m: (k != 1).then_some(60.0),
                        height_per_kelvin_m: 3.1,
                        aircraft: Some(7),
                        t_ns: 0,
                    };
                    let radars: Vec<JointCrlbRadar> = (0..m)
                        .map(|i| JointCrlbRadar {
                            radar_index: i,
                            site: sites[i].0,
                            site_height_m: sites[i].1,
                            sigma_range_m: 50.0 + 10.0 * i as f64,
                            sigma_azimuth_rad: (0.08 + 0.01 * i as f64).to_radians(),
                        })
                        .collect();
                    let fast = joint_sample_information_with_delay(&target, &radars, layout)
                        .expect("observable sample");
                    let dense = dense_joint_sample_information_with_delay(&target, &radars, layout)
                        .expect("observable sample");
                    let scale = dense.0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    for (a, b) in fast
                        .0
                        .iter()
                        .zip(&dense.0)
                        .chain(fast.1.iter().zip(&dense.1))
                    {
                        assert!(
                            (a - b).abs() <= 1e-12 * scale,
                            "{a} vs {b} (m {m}, variant {variant})"
                        );
                    }
                    assert!((fast.2 - dense.2).abs() <= 1e-12 * dense.2.abs().max(1e-300));
                    assert_eq!(fast.0.len(), dense.0.len());
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 72);
    }

    /// docs/method.md, "What one sample is worth": two radars, one sample, azimuth biases only:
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
        let site2 = PlaneXy {
            x_m: target.x_m + r2 * dir.sin(),
            y_m: target.y_m + r2 * dir.cos(),
        };
        let radars = [
            CrlbRadar {
                radar_index: 0,
                site: PlaneXy { x_m: 0.0, y_m: 0.0 },
                sigma_range_m: sr,
                sigma_azimuth_rad: st,
            },
            CrlbRadar {
                radar_index: 1,
                site: site2,
                sigma_range_m: sr,
                sigma_azimuth_rad: st,
            },
        ];
        let mut acc = CrlbAccumulator::new(2);
        acc.update(&target, &radars);
        let got = acc.sigmas(1e-12)[0].unwrap();
        let want = (st * st
            + (sr * sr + gamma.cos().powi(2) * sr * sr) / (r1 * r1 * gamma.sin().powi(2)))
        .sqrt();
        assert!(
            (got / want - 1.0).abs() < 1e-9,
            "{} {}",
            got.to_degrees(),
            want.to_degrees()
        );
        // The worked example of docs/method.md ("What one sample is worth"): ≈ 0.095° per sample.
        assert!(
            (want.to_degrees() - 0.095).abs() < 0.001,
            "{}",
            want.to_degrees()
        );
    }

    #[test]
    fn a_radar_without_samples_is_unobservable() {
        let acc = CrlbAccumulator::new(3);
        assert_eq!(acc.sigmas(1e-9), vec![None, None, None]);
    }

    /// With only azimuth biases estimated and the height known at the sites' height on a flat
    /// earth scale, the joint bound is the azimuth-only bound.
    #[test]
    fn the_joint_bound_reduces_to_the_azimuth_only_one() {
        let (st, sr) = (0.08_f64.to_radians(), 70.0);
        let site = |x: f64, y: f64| PlaneXy { x_m: x, y_m: y };
        let sites = [
            site(0.0, 0.0),
            site(100_000.0, 0.0),
            site(40_000.0, 90_000.0),
        ];
        let layout = JointLayout {
            range_offset: false,
            range_gain: false,
            time_offset: false,
            atmosphere: false,
        };
        let mut joint = JointCrlbAccumulator::new(3, layout);
        let mut plain = CrlbAccumulator::new(3);
        for k in 0..40 {
            let target = site(
                10_000.0 + 2_000.0 * k as f64,
                30_000.0 + 1_000.0 * (k % 7) as f64,
            );
            let radars: Vec<usize> = if k % 3 == 0 {
                vec![0, 1]
            } else {
                vec![0, 1, 2]
            };
            let jr: Vec<JointCrlbRadar> = radars
                .iter()
                .map(|&i| JointCrlbRadar {
                    radar_index: i,
                    site: sites[i],
                    site_height_m: 0.0,
                    sigma_range_m: sr,
                    sigma_azimuth_rad: st,
                })
                .collect();
            let pr: Vec<CrlbRadar> = radars
                .iter()
                .map(|&i| CrlbRadar {
                    radar_index: i,
                    site: sites[i],
                    sigma_range_m: sr,
                    sigma_azimuth_rad: st,
                })
                .collect();
            // Height at the curvature drop: Δh = 0, ρ = ground range, as in the plane recipe.
            let j = JointCrlbTarget {
                position: target,
                height_m: 0.0,
                velocity_mps: None,
                height_sigma_m: None,
                height_per_kelvin_m: 0.0,
                aircraft: None,
                t_ns: 0,
            };
            let mut jr_flat = jr.clone();
            for r in &mut jr_flat {
                let g2 = (target.x_m - r.site.x_m).powi(2) + (target.y_m - r.site.y_m).powi(2);
                r.site_height_m = -g2 / (2.0 * MEAN_EARTH_RADIUS_M);
            }
            joint.update(&j, &jr_flat);
            plain.update(&target, &pr);
        }
        let a = joint.sigmas(1e-12);
        let b = plain.sigmas(1e-12);
        for i in 0..3 {
            let (x, y) = (a[i][0].unwrap(), b[i].unwrap());
            assert!((x / y - 1.0).abs() < 1e-9, "{x} {y}");
            assert_eq!(&a[i][1..], &[None, None, None]);
        }
    }
}
