//! Solving an accumulated information matrix without ever inverting a singular one.
//!
//! Both the weighted estimator and the Cramér–Rao bound accumulate a symmetric
//! positive semi-definite information matrix Λ over the radars' azimuth biases
//! (references.md). Λ is decomposed into eigenpairs (λⱼ, vⱼ). Eigenvalues at or below
//! `rcond · λ_max` span directions the samples do not observe (targets on the
//! baseline, a radar that never shares an aircraft, …). A radar's bias is
//! **observable** when its unit vector eᵢ has (numerically) no component in that null
//! space; only then is it reported, with
//! β̂ᵢ = Σⱼ vⱼᵢ (vⱼ·η)/λⱼ and var β̂ᵢ = Σⱼ vⱼᵢ²/λⱼ over the non-null eigenpairs (the
//! pseudo-inverse, which is the exact inverse on the observable combinations).
//! Otherwise the radar is unobservable and nothing is inverted for it.

use nalgebra::{DMatrix, SymmetricEigen};

/// Largest squared component of eᵢ in the null space for radar i still to count as observable.
const NULL_COMPONENT_TOL: f64 = 1e-6;

/// The solution of Λ β = η, radar by radar.
#[derive(Debug, Clone, PartialEq)]
pub struct InformationSolution {
    /// β̂ per radar (0 where unobservable).
    pub estimate: Vec<f64>,
    /// var β̂ per radar, `None` where unobservable.
    pub variance: Vec<Option<f64>>,
}

/// Solves the `n × n` row-major information matrix `lambda` against `eta`.
pub fn solve_information(n: usize, lambda: &[f64], eta: &[f64], rcond: f64) -> InformationSolution {
    let mut out = InformationSolution { estimate: vec![0.0; n], variance: vec![None; n] };
    if lambda.len() != n * n || eta.len() != n {
        return out;
    }
    // Radars without any information are unobservable outright; the rest are solved together.
    let active: Vec<usize> = (0..n).filter(|&i| lambda[i * n + i] > 0.0 && lambda[i * n + i].is_finite()).collect();
    let m = active.len();
    if m == 0 {
        return out;
    }
    let sub = DMatrix::from_fn(m, m, |r, c| {
        let (i, j) = (active[r], active[c]);
        // Symmetrise against rounding in the accumulation.
        0.5 * (lambda[i * n + j] + lambda[j * n + i])
    });
    if sub.iter().any(|v| !v.is_finite()) {
        return out;
    }
    let eig = SymmetricEigen::new(sub);
    let max = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    if !(max > 0.0) {
        return out;
    }
    let threshold = rcond * max;
    let kept: Vec<usize> = (0..m).filter(|&j| eig.eigenvalues[j] > threshold).collect();
    let null: Vec<usize> = (0..m).filter(|&j| eig.eigenvalues[j] <= threshold).collect();
    let v = &eig.eigenvectors;
    // vⱼ·η for the kept eigenvectors.
    let proj: Vec<f64> = kept
        .iter()
        .map(|&j| (0..m).map(|r| v[(r, j)] * eta[active[r]]).sum::<f64>() / eig.eigenvalues[j])
        .collect();
    for (r, &i) in active.iter().enumerate() {
        let null_component: f64 = null.iter().map(|&j| v[(r, j)] * v[(r, j)]).sum();
        if null_component > NULL_COMPONENT_TOL {
            continue;
        }
        let mut est = 0.0;
        let mut var = 0.0;
        for (k, &j) in kept.iter().enumerate() {
            est += v[(r, j)] * proj[k];
            var += v[(r, j)] * v[(r, j)] / eig.eigenvalues[j];
        }
        if est.is_finite() && var.is_finite() && var > 0.0 {
            out.estimate[i] = est;
            out.variance[i] = Some(var);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_matrix_is_inverted() {
        // Λ = [[2,1],[1,2]], η = [3,3] → β = [1,1]; Λ⁻¹ = [[2,−1],[−1,2]]/3.
        let s = solve_information(2, &[2.0, 1.0, 1.0, 2.0], &[3.0, 3.0], 1e-9);
        assert!((s.estimate[0] - 1.0).abs() < 1e-12 && (s.estimate[1] - 1.0).abs() < 1e-12);
        assert!((s.variance[0].unwrap() - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_singular_block_is_unobservable_and_the_rest_is_solved() {
        // Radars 0 and 1 only seen in the combination β₀ + β₁; radar 2 alone; radar 3 never.
        let lambda = [1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let s = solve_information(4, &lambda, &[2.0, 2.0, 8.0, 0.0], 1e-9);
        assert_eq!(s.variance[0], None);
        assert_eq!(s.variance[1], None);
        assert_eq!(s.variance[3], None);
        assert!((s.estimate[2] - 2.0).abs() < 1e-12);
        assert!((s.variance[2].unwrap() - 0.25).abs() < 1e-12);
    }
}
