//! Per-aircraft random effects of the joint model: each aircraft's transponder delay.
//!
//! # Why
//! A transponder replies after a fixed delay with a tolerance (ICAO Annex 10: 3 ± 0.5 µs
//! Mode A/C, 128 ± 0.25 µs Mode S; 0.25 µs is 37 m of range), so every radar measures that
//! aircraft's range long by the same d_a, for as long as it is seen. It is not noise: it is
//! the same in every sample of the aircraft, so a per-sample model averages it as if it
//! were independent and reports range offsets 4× tighter than they are (measured on
//! scenarios/realistic.toml with only the delays on, σ_d = 25 m: range offsets
//! RMSE/√CRLB 3.4–4.1, time offsets 2.7–3.1, azimuths 1.4–2.3). The mean delay over the
//! traffic is exactly a range offset common to all radars: no geometry separates them, so
//! what the range offsets can know is bounded by σ_d/√(aircraft).
//!
//! # Model
//! d_a ~ N(0, σ_d²), one per aircraft, a column of 1 in every range row of its samples.
//! After each sample's position is eliminated (W′, [`super::joint`]), the aircraft's
//! statistics are l_aa = Σ h_dᵀW′h_d, l_aβ = Σ H_βᵀW′h_d, η_a = Σ h_dᵀW′y over its samples;
//! eliminating d_a with its prior gives the information of β exactly:
//!
//!   Λ_eff = Σ_k H_βᵀW′H_β − Σ_a l_aβ l_aβᵀ/(l_aa + σ_d⁻²),
//!   η_eff = Σ_k H_βᵀW′y   − Σ_a l_aβ η_a /(l_aa + σ_d⁻²).
//!
//! [`AircraftEffects::fold`] keeps Λ_eff and η_eff current: it adds the aircraft's previous
//! term back, adds the sample, and takes the new term off (O(c²), c the parameters the
//! aircraft has touched: 14 for three radars). An aircraft silent for
//! [`FORGET_AFTER_NS`] is forgotten with its term left in Λ_eff (it cannot change any more;
//! should it come back it is treated as a new draw). With forgetting, the accumulated
//! statistics and the folded terms decay alike (each aircraft's by the decay since it was
//! last seen), so the bookkeeping stays exact for the decayed sums.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// An aircraft silent this long (sample time) is forgotten, its term kept.
pub const FORGET_AFTER_NS: i64 = 300_000_000_000;

/// One aircraft's statistics (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Aircraft {
    /// Global parameter indices touched, and l_aβ over them.
    columns: Vec<usize>,
    l_ab: Vec<f64>,
    l_aa: f64,
    eta_a: f64,
    /// The cumulative log-decay when last folded.
    log_decay: f64,
    last_t_ns: i64,
}

/// A transponder-delay σ as configured: finite and positive, or 0 (the effect not modelled).
pub fn transponder_delay_sigma_or_off(sigma_m: f64) -> f64 {
    if sigma_m.is_finite() && sigma_m > 0.0 {
        sigma_m
    } else {
        0.0
    }
}

/// Every aircraft's random effect (module documentation).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AircraftEffects {
    #[serde(with = "crate::sync::map_as_pairs")]
    aircraft: BTreeMap<u64, Aircraft>,
    /// Σ ln(decay) so far.
    log_decay: f64,
    /// Aircraft forgotten (their terms kept).
    forgotten: u64,
}

/// One sample's contribution to its aircraft's statistics: over the global parameter
/// indices `columns`, h_dᵀW′H_β; and h_dᵀW′h_d, h_dᵀW′y.
pub struct SampleEffect<'a> {
    pub columns: &'a [usize],
    pub l_ab: &'a [f64],
    pub l_aa: f64,
    pub eta_a: f64,
}

impl AircraftEffects {
    pub fn new() -> Self {
        Self::default()
    }

    /// Aircraft currently kept.
    pub fn len(&self) -> usize {
        self.aircraft.len()
    }

    pub fn is_empty(&self) -> bool {
        self.aircraft.is_empty()
    }

    /// Records a decay applied to Λ_eff and η_eff (already applied by the caller).
    pub fn decay(&mut self, decay: f64) {
        if decay != 1.0 && decay > 0.0 {
            self.log_decay += decay.ln();
        }
    }

    /// Folds one sample of aircraft `key` into Λ_eff (`p` × `p`, row-major) and η_eff, the
    /// sample's own H_βᵀW′H_β and H_βᵀW′y already added by the caller; `prior_inv` = σ_d⁻².
    #[allow(clippy::too_many_arguments)]
    pub fn fold(
        &mut self,
        lambda: &mut [f64],
        eta: &mut [f64],
        p: usize,
        key: u64,
        t_ns: i64,
        sample: &SampleEffect<'_>,
        prior_inv: f64,
    ) {
        let now = self.log_decay;
        let a = self.aircraft.entry(key).or_insert_with(|| Aircraft {
            columns: Vec::new(),
            l_ab: Vec::new(),
            l_aa: 0.0,
            eta_a: 0.0,
            log_decay: now,
            last_t_ns: t_ns,
        });
        // The previous term, decayed as the sums it was taken from: added back.
        let f = (now - a.log_decay).exp();
        if !a.columns.is_empty() {
            let denom = a.l_aa + prior_inv;
            add_term(lambda, eta, p, &a.columns, &a.l_ab, a.eta_a, f / denom);
        }
        a.l_aa = a.l_aa * f + sample.l_aa;
        a.eta_a = a.eta_a * f + sample.eta_a;
        a.l_ab.iter_mut().for_each(|v| *v *= f);
        for (&c, &v) in sample.columns.iter().zip(sample.l_ab) {
            match a.columns.iter().position(|&x| x == c) {
                Some(k) => a.l_ab[k] += v,
                None => {
                    a.columns.push(c);
                    a.l_ab.push(v);
                }
            }
        }
        a.log_decay = now;
        a.last_t_ns = a.last_t_ns.max(t_ns);
        let denom = a.l_aa + prior_inv;
        add_term(lambda, eta, p, &a.columns, &a.l_ab, a.eta_a, -1.0 / denom);
    }

    /// One sample's delay statistics folded in (the estimator's and the bound's one path):
    /// the sample of `aircraft`, or without one (`None`) its own aircraft, keyed
    /// `anonymous_key` (a key no aircraft has) and forgotten at once; σ_d = `sigma_m`.
    #[allow(clippy::too_many_arguments)]
    pub fn fold_sample(
        &mut self,
        lambda: &mut [f64],
        eta: &mut [f64],
        p: usize,
        aircraft: Option<u64>,
        anonymous_key: u64,
        t_ns: i64,
        sample: &SampleEffect<'_>,
        sigma_m: f64,
    ) {
        let key = aircraft.unwrap_or(anonymous_key);
        self.fold(lambda, eta, p, key, t_ns, sample, sigma_m.powi(-2));
        if aircraft.is_none() {
            self.forget(key);
        }
    }

    /// Forgets one aircraft now, its term kept (a sample known to be its aircraft's only one).
    pub fn forget(&mut self, key: u64) {
        if self.aircraft.remove(&key).is_some() {
            self.forgotten += 1;
        }
    }

    /// Forgets aircraft silent since before `now_ns − FORGET_AFTER_NS`.
    pub fn purge(&mut self, now_ns: i64) {
        let before = self.aircraft.len();
        self.aircraft
            .retain(|_, a| now_ns.saturating_sub(a.last_t_ns) <= FORGET_AFTER_NS);
        self.forgotten += (before - self.aircraft.len()) as u64;
    }

    /// True when every index is below `p` (a restored state is checked).
    pub fn is_consistent(&self, p: usize) -> bool {
        self.aircraft
            .values()
            .all(|a| a.columns.len() == a.l_ab.len() && a.columns.iter().all(|&c| c < p))
    }
}

/// Λ += s·l lᵀ, η += s·l·η_a over `columns`.
fn add_term(
    lambda: &mut [f64],
    eta: &mut [f64],
    p: usize,
    columns: &[usize],
    l: &[f64],
    eta_a: f64,
    s: f64,
) {
    for (i, &ci) in columns.iter().enumerate() {
        eta[ci] += s * l[i] * eta_a;
        for (j, &cj) in columns.iter().enumerate() {
            lambda[ci * p + cj] += s * l[i] * l[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Folding samples one by one gives the Schur complement of the full information
    /// with the aircraft's delays as parameters.
    #[test]
    fn folding_equals_the_schur_complement() {
        let p = 2;
        let prior_inv = 1.0 / 25.0f64.powi(2);
        // Two aircraft, three samples each: (l_ab over columns 0,1), l_aa, eta_a, and
        // the sample's own information (diagonal) and eta.
        let samples = [
            (1u64, [0.3, -0.2], 0.01, 0.5, [2.0, 1.0], [0.1, 0.2]),
            (2, [0.1, 0.4], 0.02, -0.3, [1.0, 3.0], [0.3, -0.1]),
            (1, [0.2, 0.1], 0.015, 0.2, [1.5, 0.5], [0.0, 0.1]),
            (2, [-0.1, 0.3], 0.01, 0.1, [0.5, 1.0], [0.2, 0.2]),
        ];
        let mut lambda = vec![0.0; 4];
        let mut eta = vec![0.0; 2];
        let mut fx = AircraftEffects::new();
        for (k, l, laa, ea, own, own_eta) in samples {
            lambda[0] += own[0];
            lambda[3] += own[1];
            eta[0] += own_eta[0];
            eta[1] += own_eta[1];
            let se = SampleEffect {
                columns: &[0, 1],
                l_ab: &l,
                l_aa: laa,
                eta_a: ea,
            };
            fx.fold(&mut lambda, &mut eta, p, k, 0, &se, prior_inv);
        }
        // Direct: sums per aircraft, then the complement.
        let mut want = [0.0; 4];
        let mut want_eta = [0.0; 2];
        for (_, _, _, _, own, own_eta) in samples {
            want[0] += own[0];
            want[3] += own[1];
            want_eta[0] += own_eta[0];
            want_eta[1] += own_eta[1];
        }
        for key in [1u64, 2] {
            let mut l = [0.0; 2];
            let (mut laa, mut ea) = (0.0, 0.0);
            for s in samples.iter().filter(|s| s.0 == key) {
                l[0] += s.1[0];
                l[1] += s.1[1];
                laa += s.2;
                ea += s.3;
            }
            let d = laa + prior_inv;
            for i in 0..2 {
                want_eta[i] -= l[i] * ea / d;
                for j in 0..2 {
                    want[i * 2 + j] -= l[i] * l[j] / d;
                }
            }
        }
        for k in 0..4 {
            assert!((lambda[k] - want[k]).abs() < 1e-12, "{lambda:?} {want:?}");
        }
        for k in 0..2 {
            assert!((eta[k] - want_eta[k]).abs() < 1e-12);
        }
    }
}
