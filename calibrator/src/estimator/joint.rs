//! `joint`: every radar's azimuth bias, range offset, range gain and time-stamp offset,
//! estimated together from the synchronized samples.
//!
//! # Why
//! Real radars have range offsets (≤ 100 m), range gains (≤ 1 m/NM = 540 ppm), time-stamp
//! offsets (≤ 100 ms) besides the azimuth bias (EUROCONTROL's systematic limits), and a
//! Mode C altitude is a pressure altitude, not a geometric height. The azimuth-only model
//! of [`super::WeightedEstimator`] absorbs them into the azimuth: a range offset leaks as
//! δθ₁ ≈ (Δr₂ − cos γ Δr₁)/(r₁ sin γ), a time offset as the cross-range motion v τ / r. On
//! such data it ends 5–15 σ from the truth with a σ ten times too small. This estimator
//! carries those errors in its model, says which of them the geometry cannot separate,
//! and tests whether its model fits at all. Measured (tests/joint_engine.rs, three radars,
//! traffic on an airway, 30 min): the weighted estimator's azimuths end −4.9, −14.6 and
//! +11.5 σ from the truth; the joint estimator's within 2.1 σ, its range and time offsets
//! within 2.7 σ, its σ the joint Cramér–Rao bound's.
//!
//! # Model
//! Per radar i the parameters βᵢ = (b_θ, b_r, g, τ): azimuth bias (measured − true, rad),
//! range offset (m), range gain (ppm; estimated only when [`JointLayout::range_gain`] is set,
//! otherwise fixed at 0) and time offset (measured plot time = true time + τ, s); and two
//! parameters common to all samples, the atmosphere corrections of the height prior (below):
//! a height offset δH₀ (m) and an ISA-deviation correction δΔT (K). A plot stamped t was
//! measured at true time t − τᵢ, when the aircraft was at p(t) − v τᵢ, so per sample k
//! (stamped time tₖ, aircraft at pₖ = p(tₖ) with horizontal velocity vₖ):
//!
//!   ρ_ik = (1 + gᵢ·10⁻⁶) ρᵢ(pₖ − vₖτᵢ) + b_rᵢ + n_ρ,   θ_ik = θᵢ(pₖ − vₖτᵢ) + b_θᵢ + n_θ,
//!   h_prior,k = hₖ − δH₀ − (∂h/∂ΔT)ₖ δΔT + n_h,
//!
//! h_prior the reported pressure altitude converted under the configured atmosphere
//! ([`crate::atmosphere`]). Linearised at the sample's reference point moved to that height
//! plus the held corrections (the engine's `joint_sample`), with δpₖ = (δe, δn, δh) the
//! aircraft's offset from it in its tangent frame:
//!
//!   y_ik = H_p,ik δpₖ + H_β,ik β + n,
//!   range row:   H_p = (∂ρ/∂e, ∂ρ/∂n, ∂ρ/∂h),  H_β: b_r → 1, g → ρ_ik·10⁻⁶, τ → −∂ρ/∂p·vₖ,
//!   azimuth row: H_p = (∂θ/∂e, ∂θ/∂n, ∂θ/∂h),  H_β: b_θ → 1,                 τ → −∂θ/∂p·vₖ,
//!   height row:  H_p = (0, 0, 1),                 H_β: δH₀ → −1, δΔT → −(∂h/∂ΔT)ₖ,   σ_h,
//!
//! (∂/∂p the horizontal gradient; y_h = h_prior − the linearisation height). With W = R⁻¹ the
//! per-sample position and height are eliminated (Schur complement), exactly as in the
//! weighted estimator:
//!
//!   W′ = W − W H_p (H_pᵀ W H_p)⁻¹ H_pᵀ W,
//!   Λ ← λΛ + H_βᵀ W′ H_β,  η ← λη + H_βᵀ W′ y,  β̂ = Λ⁺η,  cov β̂ = Λ⁺,
//!
//! λ the forgetting decay. y does not depend on the current estimate (only the point it is
//! taken at does), so the accumulation is exact for the linearised model; the linearisation
//! error is second order in that point's offset from the truth (δ²/2ρ: 0.3 m for the 200 m
//! range offsets displace Q by at 60 km). With a height prior σ of 0 the height is not
//! eliminated but taken as the converted one, and the atmosphere columns move to the range
//! and azimuth rows (∂ρ/∂h, ∂ρ/∂h·∂h/∂ΔT). The velocity is the synchronizer's (the reference
//! radar's plots before the sample's, independent of its measurements; [`crate::sync`]). The
//! τ columns are computed here from it and the same gradients as H_p, so that the common
//! time offset is an exact null direction (below).
//!
//! # Altitude: a per-sample height nuisance and two common atmosphere corrections
//! The choice, measured (tests/joint.rs, `the_height_nuisance_costs_little`: the joint bound
//! over 600 samples of three radars 120 km apart, FL50–FL400, pairs and triples mixed, σ
//! relative to the heights known exactly; and tests/joint_engine.rs,
//! `a_wrong_atmosphere_is_estimated_not_turned_into_biases`: plots of air at ISA + 25 K over a
//! 60 m geoid, the configuration saying ISA on the ellipsoid):
//!
//! | height                                        | σ(b_θ)      | σ(b_r)      | σ(τ)        | wrong atmosphere        |
//! |-----------------------------------------------|-------------|-------------|-------------|-------------------------|
//! | known exactly                                 | 1           | 1           | 1           | —                       |
//! | nuisance + common corrections (the default)   | ×1.004–1.009| ×1.30–1.44  | ×1.010–1.011| biases ≤ 2.9 σ, ΔT 24.1 ± 0.8 K |
//! | nuisance alone, wide prior (100 m, 10 K)      | ×1.02–1.04  | ×1.09–1.11  | ×1.07–1.08  | b_r 25–30 σ, τ 12 σ, b_θ 5.9 σ, χ² blind |
//! | free (no prior)                               | ×1.09–1.24  | ×1.8–2.0    | ×1.19–1.28  | —                       |
//!
//! A per-sample nuisance alone treats every aircraft's prior error as independent, but what
//! makes a converted height wrong is mostly shared: the air's temperature deviation and the
//! sea-level pressure. Such an error is averaged as if it were noise and turned into range
//! and time offsets that the χ² cannot see (they absorb it). One common ISA deviation alone
//! cannot follow what differs from aircraft to aircraft. So both: the common part is
//! estimated, δH₀ (a sea-level pressure ≠ 1013.25 hPa moves every level alike, ≈ 8.4 m/hPa;
//! a geoid error does the same) and δΔT (scaled by ∂h/∂ΔT, which grows with altitude), and
//! what remains per aircraft is the nuisance, with the prior σ_h² = σ₀² + (σ_ΔT ∂h/∂ΔT)²
//! (defaults 50 m for altimeter and quantisation, 2 K for the local deviation: σ_h = 51 m at
//! FL50, 99 m at FL350). Against heights known exactly this costs the azimuths < 1 % and the
//! time offsets 1 %; the range offsets pay 30–44 %, the price of δH₀ (a height offset shows
//! as sin ε·δH₀ in every range, like a range offset). δH₀ and δΔT separate through the
//! spread of the traffic's altitudes; with all aircraft at one level only their sum is seen
//! and each is reported unobservable ([`JointLayout::atmosphere`] switches both off).

//! # Errors in the velocity
//! The τ columns are computed from the synchronizer's velocity v̂ = v + e, e its noise
//! (independent of the sample's measurements, [`crate::sync`]). Independent noise does not
//! bias η = Σ H_βᵀW′y, but it inflates Λ: E[h_τᵢᵀ W′ h_τⱼ] = (its value at v) +
//! Σ_{r∈i, s∈j} W′_rs g_r Σ_v g_sᵀ (g_r the row's horizontal gradient), and an inflated Λ_ττ
//! shrinks the time offsets toward zero (the regression dilution of errors in variables:
//! 1.5 % of the offsets, 2–3 standard errors over 10 runs on scenarios/realistic.toml, with
//! the centred four-plot velocity). The sample's Σ_v ([`EstimatorSample::velocity_covariance`])
//! gives that excess; it is taken off (corrected least squares), which removes the
//! dilution at the price of a σ a little optimistic by the noise in H (the bound assumes the
//! velocity known).
//!
//! # Observability (what the geometry can and cannot separate)
//! Λ is solved by [`solve_joint_information`]: its eigen-analysis is done with every
//! parameter in units of the largest σ still worth reporting ([`UNOBSERVABLE_SIGMA`]: 1°,
//! 1 km, 5000 ppm, 1 s), and a direction with less information than one such σ (or below
//! the relative `rcond`) is a null direction. A relative threshold alone is not enough:
//! the reference points wander with the noise, so a repeated geometry never gives an exactly
//! singular Λ, only one whose null directions carry ~10⁻⁶ of the information, i.e. σ of
//! kilometres. A parameter with a component in the null space is **unobservable**:
//! reported with `observable = false`, σ = ∞ and its last observable value (*held*,
//! refreshed every [`HOLD_REFRESH`] samples and at sample counts that are powers of two),
//! never inverted; with forgetting, a parameter whose information fades below the floor
//! becomes unobservable the same way.
//! - **Common time offset: never observable.** τᵢ = c for every radar shifts every
//!   aircraft along its track by −vc, which the per-sample position absorbs exactly
//!   (H_β·1_τ = H_p·(−v, 0)). The time offsets are therefore **anchored to their mean**:
//!   `time_offset_s` is τᵢ − τ̄ over the radars with time information (the constrained
//!   solution, with its exact covariance). The absolute τ̄ needs an absolute time reference
//!   (ADS-B positions with their own GNSS time, later). Radars in two groups that never
//!   share an aircraft have one such direction per group: then all time offsets are
//!   reported unobservable.
//! - **Two radars: range offsets and gains are seen through the azimuths only.** Two
//!   circles meet for any radii, so with two radars the ranges alone say nothing about b_r
//!   or g: they show only in the azimuths (through Q's displacement,
//!   ∝ (Δr₂ − cos γ Δr₁)/(r₁ sin γ)), at the cross-range precision r·σ_θ per sample (140 m
//!   at 100 km), and separate from the azimuth biases only through the variation of γ and r
//!   over the traffic. With one crossing geometry (the aircraft always at one point) they
//!   are unobservable, and so are the azimuth biases; the relative time offset is still
//!   seen if the headings vary. With varied traffic they are observable and cost the
//!   azimuths: measured (`pairs_only_…` in tests/joint.rs, 600 samples at 20–110 km, where
//!   r·σ_θ ≈ σ_ρ), pairs only against the same aircraft seen by three radars, σ(b_r)
//!   9.6 m against 6.1 m and σ(b_θ) 0.0050° against 0.0042°. A common range offset of two
//!   radars is not an exact null direction (γ and the elevations differ between samples)
//!   but the weakest one. Three radars see each aircraft on three circles that must meet:
//!   their range offsets are observable from the ranges themselves.
//! - **Range offset vs gain of one radar** separate only through the spread of that
//!   radar's ranges (b_r + g ρ): over a narrow band of ranges they are one parameter.
//! - The common azimuth rotation of all radars *is* observable (the sites are apart), and
//!   so are common range offsets and gains with three radars.
//! - **The atmosphere corrections** are seen only through sin ε of the ranges: δH₀ is the
//!   weakest parameter (σ 28 m after 30 min of 12 aircraft, against 2–3 m for the range
//!   offsets) and correlated with the range offsets; δΔT separates from it through the
//!   spread of altitudes.
//!
//! What needs an absolute reference: the mean time offset (always), in practice the range
//! offsets and gains of radars that only ever share aircraft pairwise, and the height offset
//! (ADS-B's GNSS heights would give it directly).
//!
//! # Consistency: the windowed χ²
//! Over a window of the recent samples (two blocks of half [`JointEstimator::new`]'s
//! `window_samples`: the previous full block and the current one) the estimator keeps
//! Λ_w, η_w, Σ yᵀW′y and Σ dof, so that at any time the window's residual χ² after
//! removing the current estimate is exact:
//!
//!   χ²_w = Σ_w (y − H_β β̂)ᵀ W′ (y − H_β β̂) = Σ yᵀW′y − 2β̂ᵀη_w + β̂ᵀΛ_wβ̂,
//!   E[χ²_w] = Σ_w dofₖ − tr(Λ⁺ Λ_w)   (dofₖ = rows − eliminated coordinates = 2m − 2),
//!
//! the trace taking off what the window itself contributed to β̂. χ²_w above the
//! `probability` quantile of χ² with that many degrees of freedom (Wilson–Hilferty) means
//! the data contradict the model (an unmodelled error: a drifting range, a manoeuvre the
//! interpolation cannot follow, mis-associations): the state is
//! [`JointState::ModelMismatch`] and every σ reported is multiplied by √(χ²_w/E[χ²_w]),
//! so that no σ is reported that the data contradict.
//!
//! The test is conservative: a measurement the synchronizer interpolated between two plots
//! has less noise than the radar's σ (by (1 − α)² + α² in variance), so a fitting model
//! gives χ²_w/E ≈ 0.8 on interpolated samples, and an unmodelled error must add about a
//! third of the noise variance before it is flagged. Errors the parameters can absorb
//! (a common atmosphere error without the atmosphere corrections, say) are not seen at all:
//! the χ² tests the model's form, not its completeness.
//!
//! # Cost
//! Per sample of m radars a (2m+1) × 3 elimination and a (4m+2)² outer product (three
//! radars: 7 × 7 and 14 × 14), plus an eigen-decomposition of the active part of the
//! (4N+2)² information every [`HOLD_REFRESH`] samples. Measured (release, on a shared
//! 2-core VM): three radars 5.5 µs per [`JointEstimator::update`] (the weighted
//! estimator: 0.85 µs) and 4 µs per [`JointEstimator::normalized_residual`] (the gate; it
//! recomputes the elimination); 16 radars all sharing aircraft 28–41 µs per update, most
//! of it the refresh of a 66 × 66 decomposition. An estimate costs one decomposition:
//! 35 µs for three radars, 0.4 ms for 16.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::aircraft_effect::{AircraftEffects, SampleEffect};
use super::{BiasEstimate, BiasEstimator, EstimatorSample};
use crate::earth::{SiteGeometry, SurfacePoint};
use crate::information::{solve_information_with_scale, ScaledSolution};

/// Parameters per radar: azimuth bias, range offset, range gain, time offset.
pub const PARAMETERS_PER_RADAR: usize = 4;
/// The held values and the gate's reference are refreshed every this many samples.
pub const HOLD_REFRESH: u64 = 32;
/// The window is tested only with at least this many degrees of freedom.
const MIN_WINDOW_DOF: f64 = 20.0;
/// The largest σ still reported as an estimate, per [`JointParameterKind::slot`]: 1°, 1 km,
/// 5000 ppm, 1 s, ten times the largest systematic errors a surveillance radar is allowed (EUROCONTROL limits). A direction of
/// the parameters with less information than one of these σ is unobservable.
pub const UNOBSERVABLE_SIGMA: [f64; PARAMETERS_PER_RADAR] =
    [0.017_453_292_519_943_295, 1000.0, 5000.0, 1.0];
/// The same for the common atmosphere parameters ([`AtmosphereParameter::slot`]): 2 km, 50 K.
pub const UNOBSERVABLE_ATMOSPHERE_SIGMA: [f64; ATMOSPHERE_PARAMETERS] = [2000.0, 50.0];
/// Common parameters after the radars': the atmosphere's height offset and ISA correction.
pub const ATMOSPHERE_PARAMETERS: usize = 2;

/// Length of the parameter vector for `radars` radars: 4 per radar, then the atmosphere's.
pub fn parameter_count(radars: usize) -> usize {
    radars * PARAMETERS_PER_RADAR + ATMOSPHERE_PARAMETERS
}

/// The common parameters of the height prior (module documentation, "Altitude").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AtmosphereParameter {
    /// True − converted height at every level, metres (a sea-level pressure other than the
    /// standard's shifts every pressure level by the same height, ≈ 8.4 m per hPa).
    HeightOffset = 0,
    /// True − configured ISA deviation, kelvin (moves a level by ∂h/∂ΔT per kelvin).
    IsaDeviation = 1,
}

impl AtmosphereParameter {
    pub const ALL: [Self; ATMOSPHERE_PARAMETERS] = [Self::HeightOffset, Self::IsaDeviation];

    pub fn slot(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::HeightOffset => "height_offset",
            Self::IsaDeviation => "isa_deviation",
        }
    }

    /// Index in the parameter vector of an estimator for `radars` radars.
    pub fn index(self, radars: usize) -> usize {
        radars * PARAMETERS_PER_RADAR + self.slot()
    }
}

/// Solves a joint information matrix ([`parameter_count`] parameters: 4 per radar,
/// [`JointParameterKind::index`], then [`AtmosphereParameter::index`]): the parameters `layout`
/// does not estimate are left out, the time offsets are anchored to their mean (their common
/// value is never observable), and the eigen-analysis is done in units of
/// [`UNOBSERVABLE_SIGMA`] with the floor 1 besides the relative `rcond`.
pub fn solve_joint_information(
    radars: usize,
    layout: JointLayout,
    lambda: &[f64],
    eta: &[f64],
    rcond: f64,
) -> ScaledSolution {
    let p = parameter_count(radars);
    let per_radar = radars * PARAMETERS_PER_RADAR;
    let kind =
        |i: usize| (i < per_radar).then(|| JointParameterKind::ALL[i % PARAMETERS_PER_RADAR]);
    let enabled: Vec<bool> = (0..p)
        .map(|i| kind(i).map_or(layout.atmosphere, |k| layout.estimates(k)))
        .collect();
    // A disabled parameter keeps the information gathered while it was enabled, unused.
    let lambda: Vec<f64> = (0..p * p)
        .map(|k| {
            if enabled[k / p] && enabled[k % p] {
                lambda.get(k).copied().unwrap_or(0.0)
            } else {
                0.0
            }
        })
        .collect();
    let eta: Vec<f64> = (0..p)
        .map(|i| {
            if enabled[i] {
                eta.get(i).copied().unwrap_or(0.0)
            } else {
                0.0
            }
        })
        .collect();
    let gauge: Vec<f64> = (0..p)
        .map(|i| {
            if layout.time_offset && kind(i) == Some(JointParameterKind::TimeOffset) {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let scale: Vec<f64> = (0..p)
        .map(|i| match kind(i) {
            Some(k) => UNOBSERVABLE_SIGMA[k.slot()],
            None => UNOBSERVABLE_ATMOSPHERE_SIGMA[i - per_radar],
        })
        .collect();
    solve_information_with_scale(p, &lambda, &eta, rcond, Some(&gauge), Some((&scale, 1.0)))
}

/// One of a radar's parameters, with its slot in [`PARAMETERS_PER_RADAR`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointParameterKind {
    /// Measured − true azimuth, radians.
    AzimuthBias = 0,
    /// Measured − true slant range (beyond the gain), metres.
    RangeOffset = 1,
    /// Measured range = (1 + g·10⁻⁶) true range (+ offset): g in ppm.
    RangeGain = 2,
    /// Measured plot time − true time, seconds (relative to the radars' mean).
    TimeOffset = 3,
}

impl JointParameterKind {
    pub const ALL: [Self; PARAMETERS_PER_RADAR] = [
        Self::AzimuthBias,
        Self::RangeOffset,
        Self::RangeGain,
        Self::TimeOffset,
    ];

    pub fn slot(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::AzimuthBias => "azimuth_bias",
            Self::RangeOffset => "range_offset",
            Self::RangeGain => "range_gain",
            Self::TimeOffset => "time_offset",
        }
    }

    /// Index of radar `radar`'s parameter in the estimator's parameter vector.
    pub fn index(self, radar: usize) -> usize {
        radar * PARAMETERS_PER_RADAR + self.slot()
    }
}

/// Which parameters besides the azimuth bias are estimated (the others are fixed at 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct JointLayout {
    pub range_offset: bool,
    /// On by default (real radars have gains; scenarios/realistic.toml injects 15–40 ppm,
    /// which left off biased the range offsets by 2–4 m, 5–15 standard errors); it separates
    /// from the offset only through the spread of each radar's ranges, and costs the range
    /// offsets' σ about ×3 (1.05 → 2.9 m on realistic.toml without delays).
    pub range_gain: bool,
    pub time_offset: bool,
    /// The common height offset and ISA-deviation correction of the height prior.
    pub atmosphere: bool,
}

impl Default for JointLayout {
    fn default() -> Self {
        Self {
            range_offset: true,
            range_gain: true,
            time_offset: true,
            atmosphere: true,
        }
    }
}

impl JointLayout {
    pub fn estimates(self, kind: JointParameterKind) -> bool {
        match kind {
            JointParameterKind::AzimuthBias => true,
            JointParameterKind::RangeOffset => self.range_offset,
            JointParameterKind::RangeGain => self.range_gain,
            JointParameterKind::TimeOffset => self.time_offset,
        }
    }
}

/// Samples that added nothing, by reason.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct JointSkips {
    /// Fewer than two radars.
    pub too_few_radars: u64,
    /// A NaN or infinite value, or a σ that is not positive, in a field the model uses.
    pub non_finite: u64,
    /// A radar index beyond the estimator's radars.
    pub unknown_radar: u64,
    /// The position (and height) cannot be eliminated: H_pᵀWH_p singular.
    pub degenerate: u64,
}

impl JointSkips {
    pub fn total(&self) -> u64 {
        self.too_few_radars + self.non_finite + self.unknown_radar + self.degenerate
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Skip {
    TooFewRadars,
    NonFinite,
    UnknownRadar,
    Degenerate,
}

/// One sample's information after the position and height are eliminated.
struct SampleInformation {
    /// Global parameter index of each local column (4 per radar of the sample).
    columns: Vec<usize>,
    /// H_β over the local columns, W′ and y.
    hb: DMatrix<f64>,
    w_prime: DMatrix<f64>,
    y: DVector<f64>,
    /// H_βᵀW′H_β, H_βᵀW′y, yᵀW′y.
    lambda: DMatrix<f64>,
    eta: DVector<f64>,
    yy: f64,
    dof: usize,
    /// The transponder delay's column (1 in every range row): H_βᵀW′h_d, h_dᵀW′h_d, h_dᵀW′y.
    delay_l_ab: DVector<f64>,
    delay_l_aa: f64,
    delay_eta: f64,
}

/// A sample's elimination, computed once ([`JointEstimator::prepare`]).
pub struct PreparedSample {
    info: Result<SampleInformation, Skip>,
    aircraft: Option<u64>,
    t_ns: i64,
    radars: Vec<usize>,
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn sample_information(
    sample: &EstimatorSample,
    layout: JointLayout,
    radars: usize,
) -> Result<SampleInformation, Skip> {
    let obs = &sample.observations;
    let m = obs.len();
    if m < 2 {
        return Err(Skip::TooFewRadars);
    }
    if obs.iter().any(|o| o.radar_index >= radars) {
        return Err(Skip::UnknownRadar);
    }
    let velocity = if layout.time_offset {
        sample.velocity_mps
    } else {
        None
    };
    if velocity.is_some_and(|v| !finite(&v)) {
        return Err(Skip::NonFinite);
    }
    // (nuisance σ, shift): the height is eliminated with prior σ, or moved to the prior.
    let (height_sigma, height_shift) = match sample.height {
        None => (None, 0.0),
        Some(h) if !(h.residual_m.is_finite() && h.sigma_m.is_finite() && h.sigma_m >= 0.0) => {
            return Err(Skip::NonFinite)
        }
        Some(h) if h.sigma_m == 0.0 => (None, h.residual_m),
        Some(h) => (Some(h.sigma_m), 0.0),
    };
    let uses_height = sample.height.is_some();
    for o in obs {
        let ok = finite(&o.range_gradient)
            && finite(&o.azimuth_gradient)
            && o.range_residual_m.is_finite()
            && o.azimuth_residual_rad.is_finite()
            && o.sigma_range_m.is_finite()
            && o.sigma_range_m > 0.0
            && o.sigma_azimuth_rad.is_finite()
            && o.sigma_azimuth_rad > 0.0
            && (!layout.range_gain || o.slant_range_m.is_finite())
            && (!uses_height
                || (o.range_height_gradient.is_finite() && o.azimuth_height_gradient.is_finite()));
        if !ok {
            return Err(Skip::NonFinite);
        }
    }
    let d = if height_sigma.is_some() { 3 } else { 2 };
    let rows = 2 * m + usize::from(height_sigma.is_some());
    // The radars' columns, then the atmosphere's (common to every sample).
    let per_radar = PARAMETERS_PER_RADAR * m;
    let cols = per_radar + ATMOSPHERE_PARAMETERS;
    let (offset_col, isa_col) = (
        per_radar + AtmosphereParameter::HeightOffset.slot(),
        per_radar + AtmosphereParameter::IsaDeviation.slot(),
    );
    let per_kelvin = sample.height.map_or(0.0, |h| h.per_kelvin_m);
    if !per_kelvin.is_finite() {
        return Err(Skip::NonFinite);
    }
    let atmosphere = layout.atmosphere && uses_height;
    let mut hp = DMatrix::zeros(rows, d);
    let mut w = DVector::zeros(rows);
    let mut y = DVector::zeros(rows);
    let mut hb = DMatrix::zeros(rows, cols);
    let mut columns = Vec::with_capacity(cols);
    for (i, o) in obs.iter().enumerate() {
        let (r, a) = (2 * i, 2 * i + 1);
        for k in 0..2 {
            hp[(r, k)] = o.range_gradient[k];
            hp[(a, k)] = o.azimuth_gradient[k];
        }
        if d == 3 {
            hp[(r, 2)] = o.range_height_gradient;
            hp[(a, 2)] = o.azimuth_height_gradient;
        }
        w[r] = 1.0 / (o.sigma_range_m * o.sigma_range_m);
        w[a] = 1.0 / (o.sigma_azimuth_rad * o.sigma_azimuth_rad);
        y[r] = o.range_residual_m;
        y[a] = o.azimuth_residual_rad;
        if height_sigma.is_none() && uses_height {
            // The height is the converted one (up to the atmosphere's corrections): moved there.
            y[r] -= o.range_height_gradient * height_shift;
            y[a] -= o.azimuth_height_gradient * height_shift;
            if atmosphere {
                hb[(r, offset_col)] = o.range_height_gradient;
                hb[(a, offset_col)] = o.azimuth_height_gradient;
                hb[(r, isa_col)] = o.range_height_gradient * per_kelvin;
                hb[(a, isa_col)] = o.azimuth_height_gradient * per_kelvin;
            }
        }
        let c = PARAMETERS_PER_RADAR * i;
        hb[(a, c + JointParameterKind::AzimuthBias.slot())] = 1.0;
        if layout.range_offset {
            hb[(r, c + JointParameterKind::RangeOffset.slot())] = 1.0;
        }
        if layout.range_gain {
            hb[(r, c + JointParameterKind::RangeGain.slot())] = o.slant_range_m * 1e-6;
        }
        if let Some(v) = velocity {
            let t = c + JointParameterKind::TimeOffset.slot();
            hb[(r, t)] = -(o.range_gradient[0] * v[0] + o.range_gradient[1] * v[1]);
            hb[(a, t)] = -(o.azimuth_gradient[0] * v[0] + o.azimuth_gradient[1] * v[1]);
        }
        columns.extend(
            JointParameterKind::ALL
                .iter()
                .map(|k| k.index(o.radar_index)),
        );
    }
    columns.extend(AtmosphereParameter::ALL.iter().map(|a| a.index(radars)));
    if let (Some(sigma), Some(h)) = (height_sigma, sample.height) {
        // The prior, a measurement of the height: y_h = δh − δH₀ − (∂h/∂ΔT) δΔT + n_h.
        hp[(2 * m, 2)] = 1.0;
        w[2 * m] = 1.0 / (sigma * sigma);
        y[2 * m] = h.residual_m;
        if atmosphere {
            hb[(2 * m, offset_col)] = -1.0;
            hb[(2 * m, isa_col)] = -per_kelvin;
        }
    }
    if !(finite(hp.as_slice())
        && finite(w.as_slice())
        && finite(y.as_slice())
        && finite(hb.as_slice()))
    {
        return Err(Skip::NonFinite);
    }
    let whp = DMatrix::from_fn(rows, d, |r, c| w[r] * hp[(r, c)]);
    let normal = hp.transpose() * &whp;
    let inv = normal.cholesky().ok_or(Skip::Degenerate)?.inverse();
    if !finite(inv.as_slice()) {
        return Err(Skip::Degenerate);
    }
    let w_prime = DMatrix::from_diagonal(&w) - &whp * inv * whp.transpose();
    let wb = &w_prime * &hb;
    let wy = &w_prime * &y;
    let mut lambda = hb.transpose() * &wb;
    if let (Some(c), Some(_)) = (sample.velocity_covariance.filter(|c| finite(c)), velocity) {
        // Errors in the velocity (module documentation): E[h_τᵢᵀ W′ h_τⱼ] exceeds its value at
        // the true velocity by Σ_{r∈i, s∈j} W′_rs g_r Σ_v g_sᵀ; taken off.
        let g = |r: usize| [hp[(r, 0)], hp[(r, 1)]];
        let quad = |a: [f64; 2], b: [f64; 2]| {
            a[0] * (c[0] * b[0] + c[1] * b[1]) + a[1] * (c[1] * b[0] + c[2] * b[1])
        };
        let t = JointParameterKind::TimeOffset.slot();
        for i in 0..m {
            for j in 0..m {
                let mut excess = 0.0;
                for r in [2 * i, 2 * i + 1] {
                    for q in [2 * j, 2 * j + 1] {
                        excess += w_prime[(r, q)] * quad(g(r), g(q));
                    }
                }
                lambda[(PARAMETERS_PER_RADAR * i + t, PARAMETERS_PER_RADAR * j + t)] -= excess;
            }
        }
    }
    let eta = hb.transpose() * &wy;
    let yy = y.dot(&wy);
    let wd = DVector::from_fn(rows, |r, _| {
        (0..m).map(|i| w_prime[(r, 2 * i)]).sum::<f64>()
    });
    let delay_l_ab = hb.transpose() * &wd;
    let delay_l_aa = (0..m).map(|i| wd[2 * i]).sum::<f64>();
    let delay_eta = wd.dot(&y);
    if !(finite(lambda.as_slice()) && finite(eta.as_slice()) && yy.is_finite()) {
        return Err(Skip::NonFinite);
    }
    Ok(SampleInformation {
        columns,
        hb,
        w_prime,
        y,
        lambda,
        eta,
        yy,
        dof: rows - d,
        delay_l_ab,
        delay_l_aa,
        delay_eta,
    })
}

/// ∂ρ/∂h and ∂θ/∂h of `site`'s slant range and azimuth at `q`, along q's vertical (the
/// height columns of H_p; the horizontal ones are [`SiteGeometry::gradients_at_surface`]).
pub fn height_gradients(site: &SiteGeometry, q: &SurfacePoint) -> (f64, f64) {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let up = q.axes[2];
    let d = [
        q.ecef.x_m - site.ecef.x_m,
        q.ecef.y_m - site.ecef.y_m,
        q.ecef.z_m - site.ecef.z_m,
    ];
    let rho = dot(d, d).sqrt();
    let r = site.frame.rotation();
    let (e, n) = (dot(r[0], d), dot(r[1], d));
    let h2 = e * e + n * n;
    // θ = atan2(e, n): ∂θ/∂d = (n R₀ − e R₁)/(e² + n²), as for the horizontal gradient.
    let dtheta = [
        (n * r[0][0] - e * r[1][0]) / h2,
        (n * r[0][1] - e * r[1][1]) / h2,
        (n * r[0][2] - e * r[1][2]) / h2,
    ];
    (dot(d, up) / rho, dot(dtheta, up))
}

/// The recent samples' statistics (module documentation, "Consistency").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct WindowBlock {
    lambda: Vec<f64>,
    eta: Vec<f64>,
    yy: f64,
    dof: f64,
    samples: u64,
}

impl WindowBlock {
    fn new(p: usize) -> Self {
        Self {
            lambda: vec![0.0; p * p],
            eta: vec![0.0; p],
            yy: 0.0,
            dof: 0.0,
            samples: 0,
        }
    }
}

/// The windowed χ² at the current estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Consistency {
    /// Samples in the window.
    pub samples: u64,
    /// χ²_w: the window's normalised residuals after removing the estimated biases.
    pub chi2: f64,
    /// E[χ²_w] when the model holds: Σ dof − tr(Λ⁺Λ_w).
    pub dof: f64,
    /// The χ² quantile of the configured probability for `dof`.
    pub threshold: f64,
    /// False while the window has too few degrees of freedom to be tested.
    pub tested: bool,
    /// χ²_w > threshold: the data contradict the model.
    pub model_mismatch: bool,
    /// What every σ is multiplied by: √(χ²_w/dof) on a mismatch, else 1.
    pub sigma_scale: f64,
}

impl Consistency {
    pub const UNTESTED: Consistency = Consistency {
        samples: 0,
        chi2: 0.0,
        dof: 0.0,
        threshold: f64::INFINITY,
        tested: false,
        model_mismatch: false,
        sigma_scale: 1.0,
    };
}

/// One parameter of one radar.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointParameter {
    /// The estimate in the parameter's unit (bias convention: measured − true); when not
    /// observable, the last observable estimate (held), or 0.
    pub value: f64,
    /// Its standard deviation (inflated on a model mismatch); ∞ when not observable, 0 when
    /// fixed by the configuration.
    pub sigma: f64,
    pub observable: bool,
    /// False when the configuration fixes the parameter at 0 (not estimated).
    pub estimated: bool,
}

impl JointParameter {
    pub const FIXED: JointParameter = JointParameter {
        value: 0.0,
        sigma: 0.0,
        observable: false,
        estimated: false,
    };
}

/// The joint estimate's state for one radar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointState {
    /// The radar's azimuth bias is not observable from the samples so far.
    Unobservable,
    /// Observable, and the window's χ² fits the model (or is not yet tested).
    Consistent,
    /// Observable, but the window's χ² says the model does not fit: σ inflated.
    ModelMismatch,
}

impl JointState {
    pub fn name(self) -> &'static str {
        match self {
            Self::Unobservable => "unobservable",
            Self::Consistent => "consistent",
            Self::ModelMismatch => "model_mismatch",
        }
    }
}

/// One radar's joint estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointEstimate {
    /// Measured − true azimuth, radians (the azimuth correction is its negative).
    pub azimuth_bias_rad: JointParameter,
    /// Measured − true range beyond the gain, metres (the range correction is its negative).
    pub range_offset_m: JointParameter,
    /// Range gain, ppm: measured = (1 + g·10⁻⁶) true + offset.
    pub range_gain_ppm: JointParameter,
    /// Time-stamp offset (measured − true plot time), seconds, relative to the mean over the
    /// radars with time information (the mean itself is not observable).
    pub time_offset_s: JointParameter,
    /// Samples used with this radar.
    pub samples: u64,
    pub state: JointState,
    /// The common atmosphere parameters (the same for all radars).
    pub atmosphere: AtmosphereEstimate,
    /// The window's χ² (common to all radars).
    pub consistency: Consistency,
}

/// The common atmosphere parameters of the height prior.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AtmosphereEstimate {
    /// True − converted height at every level, metres.
    pub height_offset_m: JointParameter,
    /// True − configured ISA deviation, kelvin.
    pub isa_deviation_k: JointParameter,
}

impl JointEstimate {
    /// The correction to add to measured azimuths, radians.
    pub fn azimuth_correction_rad(&self) -> f64 {
        -self.azimuth_bias_rad.value
    }

    pub fn parameter(&self, kind: JointParameterKind) -> &JointParameter {
        match kind {
            JointParameterKind::AzimuthBias => &self.azimuth_bias_rad,
            JointParameterKind::RangeOffset => &self.range_offset_m,
            JointParameterKind::RangeGain => &self.range_gain_ppm,
            JointParameterKind::TimeOffset => &self.time_offset_s,
        }
    }

    /// The azimuth part in the form the other estimators report.
    pub fn azimuth(&self) -> BiasEstimate {
        let a = &self.azimuth_bias_rad;
        BiasEstimate {
            correction_rad: -a.value,
            sigma_rad: if a.observable { a.sigma } else { f64::INFINITY },
            samples: self.samples,
            observable: a.observable,
        }
    }
}

/// The joint recursive linearised maximum-likelihood estimator (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointEstimator {
    n: usize,
    layout: JointLayout,
    rcond: f64,
    /// χ² quantile of the consistency test, in (0, 1).
    probability: f64,
    /// Λ (P × P, P = 4n, row-major) and η.
    lambda: Vec<f64>,
    eta: Vec<f64>,
    samples: Vec<u64>,
    samples_total: u64,
    /// The window: the previous full block and the one filling.
    block_samples: u64,
    previous: WindowBlock,
    current: WindowBlock,
    /// Per parameter, its estimate at the last refresh at which it was observable.
    held: Vec<Option<f64>>,
    /// The full least-squares fit at the last refresh (the residual gate's biases).
    reference: Vec<f64>,
    skips: JointSkips,
    /// σ_d of the per-aircraft transponder delay, metres (0: not modelled;
    /// [`super::aircraft_effect`]). `lambda` and `eta` are then the effective Λ and η, the
    /// delays eliminated.
    #[serde(default)]
    transponder_delay_sigma_m: f64,
    #[serde(default)]
    effects: AircraftEffects,
}

impl JointEstimator {
    /// An estimator for `radars` radars: `layout` says which parameters are estimated,
    /// `rcond` is the unobservability threshold ([`solve_information_scaled`]), the χ² window
    /// holds between `window_samples`/2 and `window_samples` samples, tested at `probability`.
    pub fn new(
        radars: usize,
        layout: JointLayout,
        rcond: f64,
        window_samples: u64,
        probability: f64,
    ) -> Self {
        let p = parameter_count(radars);
        Self {
            n: radars,
            layout,
            rcond,
            probability,
            lambda: vec![0.0; p * p],
            eta: vec![0.0; p],
            samples: vec![0; radars],
            samples_total: 0,
            block_samples: (window_samples / 2).max(1),
            previous: WindowBlock::new(p),
            current: WindowBlock::new(p),
            held: vec![None; p],
            reference: vec![0.0; p],
            skips: JointSkips::default(),
            transponder_delay_sigma_m: 0.0,
            effects: AircraftEffects::new(),
        }
    }

    /// Models each aircraft's transponder delay as a random effect with σ `sigma_m`
    /// ([`super::aircraft_effect`]); 0 (the default of [`Self::new`]) does not. Samples
    /// without [`EstimatorSample::aircraft`] are taken as the only sample of their aircraft.
    pub fn with_transponder_delay(mut self, sigma_m: f64) -> Self {
        self.set_transponder_delay(sigma_m);
        self
    }

    /// As [`Self::with_transponder_delay`], after a restore (applies to the samples to come).
    pub fn set_transponder_delay(&mut self, sigma_m: f64) {
        self.transponder_delay_sigma_m =
            super::aircraft_effect::transponder_delay_sigma_or_off(sigma_m);
    }

    /// Aircraft whose transponder delay is currently modelled.
    pub fn aircraft_tracked(&self) -> usize {
        self.effects.len()
    }

    /// Takes the thresholds of a (possibly changed) configuration after a restore; the layout
    /// may change too (a parameter switched off keeps the information gathered, unused).
    pub fn reconfigure(
        &mut self,
        layout: JointLayout,
        rcond: f64,
        window_samples: u64,
        probability: f64,
    ) {
        self.layout = layout;
        self.rcond = rcond;
        self.block_samples = (window_samples / 2).max(1);
        self.probability = probability;
    }

    /// True when the arrays match `radars` (a restored state is checked).
    pub fn is_consistent(&self, radars: usize) -> bool {
        let p = parameter_count(radars);
        self.n == radars
            && self.lambda.len() == p * p
            && self.eta.len() == p
            && self.samples.len() == radars
            && self.held.len() == p
            && self.reference.len() == p
            && self.effects.is_consistent(p)
            && [&self.previous, &self.current]
                .iter()
                .all(|b| b.lambda.len() == p * p && b.eta.len() == p)
    }

    pub fn layout(&self) -> JointLayout {
        self.layout
    }

    /// Samples used per radar.
    pub fn samples(&self, radar_index: usize) -> u64 {
        self.samples.get(radar_index).copied().unwrap_or(0)
    }

    /// Samples that added nothing, by reason.
    pub fn skips(&self) -> &JointSkips {
        &self.skips
    }

    /// The accumulated information Λ (row-major, 4N × 4N, [`JointParameterKind::index`]).
    pub fn information(&self) -> &[f64] {
        &self.lambda
    }

    /// The held estimate of one parameter (`None` until it has been observable at a refresh).
    pub fn held(&self, radar_index: usize, kind: JointParameterKind) -> Option<f64> {
        if !self.layout.estimates(kind) {
            return Some(0.0);
        }
        if radar_index >= self.n {
            return None;
        }
        self.held.get(kind.index(radar_index)).copied().flatten()
    }

    /// The held atmosphere corrections (height offset m, ISA deviation K; 0 until observed):
    /// where the engine linearises the next samples' heights.
    pub fn atmosphere_held(&self) -> [f64; ATMOSPHERE_PARAMETERS] {
        if !self.layout.atmosphere {
            return [0.0; ATMOSPHERE_PARAMETERS];
        }
        AtmosphereParameter::ALL.map(|a| {
            self.held
                .get(a.index(self.n))
                .copied()
                .flatten()
                .unwrap_or(0.0)
        })
    }

    /// The common atmosphere parameters.
    pub fn atmosphere(&self) -> AtmosphereEstimate {
        let sol = self.solution();
        let consistency = self.consistency(&sol);
        self.atmosphere_from(&sol, &consistency)
    }

    fn parameter_from(
        &self,
        sol: &ScaledSolution,
        consistency: &Consistency,
        k: usize,
        estimated: bool,
    ) -> JointParameter {
        if !estimated {
            return JointParameter::FIXED;
        }
        match sol.variance[k] {
            Some(var) => JointParameter {
                value: sol.estimate[k],
                sigma: var.sqrt() * consistency.sigma_scale,
                observable: true,
                estimated,
            },
            None => JointParameter {
                value: self.held[k].unwrap_or(0.0),
                sigma: f64::INFINITY,
                observable: false,
                estimated,
            },
        }
    }

    fn atmosphere_from(
        &self,
        sol: &ScaledSolution,
        consistency: &Consistency,
    ) -> AtmosphereEstimate {
        let param = |a: AtmosphereParameter| {
            self.parameter_from(sol, consistency, a.index(self.n), self.layout.atmosphere)
        };
        AtmosphereEstimate {
            height_offset_m: param(AtmosphereParameter::HeightOffset),
            isa_deviation_k: param(AtmosphereParameter::IsaDeviation),
        }
    }

    /// Λ⁺η ([`solve_joint_information`]).
    pub fn solution(&self) -> ScaledSolution {
        solve_joint_information(self.n, self.layout, &self.lambda, &self.eta, self.rcond)
    }

    /// The window's χ² at the solution `sol` (module documentation).
    pub fn consistency(&self, sol: &ScaledSolution) -> Consistency {
        let p = parameter_count(self.n);
        let (a, b) = (&self.previous, &self.current);
        let samples = a.samples + b.samples;
        let beta = &sol.fit;
        let mut quad = 0.0;
        let mut lin = 0.0;
        let mut trace = 0.0;
        for i in 0..p {
            lin += beta[i] * (a.eta[i] + b.eta[i]);
            for j in 0..p {
                let lw = a.lambda[i * p + j] + b.lambda[i * p + j];
                quad += beta[i] * lw * beta[j];
                trace += sol.covariance[i * p + j] * lw;
            }
        }
        let chi2 = (a.yy + b.yy - 2.0 * lin + quad).max(0.0);
        let dof = a.dof + b.dof - trace;
        if !(dof >= MIN_WINDOW_DOF && chi2.is_finite()) {
            return Consistency {
                samples,
                chi2,
                dof,
                ..Consistency::UNTESTED
            };
        }
        let threshold = chi2_quantile_wilson_hilferty(dof, self.probability);
        let model_mismatch = chi2 > threshold;
        let sigma_scale = if model_mismatch {
            (chi2 / dof).sqrt()
        } else {
            1.0
        };
        Consistency {
            samples,
            chi2,
            dof,
            threshold,
            tested: true,
            model_mismatch,
            sigma_scale,
        }
    }

    /// All radars' joint estimates, by dense index.
    pub fn joint_estimates(&self) -> Vec<JointEstimate> {
        let sol = self.solution();
        let consistency = self.consistency(&sol);
        (0..self.n)
            .map(|i| self.estimate_from(&sol, &consistency, i))
            .collect()
    }

    /// One radar's joint estimate.
    pub fn joint_estimate(&self, radar_index: usize) -> Option<JointEstimate> {
        if radar_index >= self.n {
            return None;
        }
        let sol = self.solution();
        let consistency = self.consistency(&sol);
        Some(self.estimate_from(&sol, &consistency, radar_index))
    }

    fn estimate_from(
        &self,
        sol: &ScaledSolution,
        consistency: &Consistency,
        radar: usize,
    ) -> JointEstimate {
        let param = |kind: JointParameterKind| {
            self.parameter_from(
                sol,
                consistency,
                kind.index(radar),
                self.layout.estimates(kind),
            )
        };
        let azimuth = param(JointParameterKind::AzimuthBias);
        let state = if !azimuth.observable {
            JointState::Unobservable
        } else if consistency.model_mismatch {
            JointState::ModelMismatch
        } else {
            JointState::Consistent
        };
        JointEstimate {
            azimuth_bias_rad: azimuth,
            range_offset_m: param(JointParameterKind::RangeOffset),
            range_gain_ppm: param(JointParameterKind::RangeGain),
            time_offset_s: param(JointParameterKind::TimeOffset),
            samples: self.samples(radar),
            state,
            atmosphere: self.atmosphere_from(sol, consistency),
            consistency: *consistency,
        }
    }

    /// The sample's normalised residual at the biases of the last refresh:
    /// d² = (y − H_β β)ᵀ W′ (y − H_β β), χ² with 2m − 2 degrees of freedom when the sample fits
    /// (the residual gate's statistic, as the weighted estimator's). `None` if the sample
    /// carries no information.
    pub fn normalized_residual(&self, sample: &EstimatorSample) -> Option<(f64, usize)> {
        self.prepared_residual(&self.prepare(sample))
    }

    /// The sample's elimination (W′, H_β, y and its information), done once for the residual
    /// gate ([`Self::prepared_residual`]) and the update ([`Self::update_prepared`]).
    pub fn prepare(&self, sample: &EstimatorSample) -> PreparedSample {
        PreparedSample {
            info: sample_information(sample, self.layout, self.n),
            aircraft: sample.aircraft,
            t_ns: sample.t_ns,
            radars: sample.observations.iter().map(|o| o.radar_index).collect(),
        }
    }

    /// [`Self::normalized_residual`] of a prepared sample.
    pub fn prepared_residual(&self, prepared: &PreparedSample) -> Option<(f64, usize)> {
        let info = prepared.info.as_ref().ok()?;
        let beta = DVector::from_fn(info.columns.len(), |c, _| self.reference[info.columns[c]]);
        let r = &info.y - &info.hb * beta;
        let d2 = r.dot(&(&info.w_prime * &r));
        d2.is_finite().then_some((d2.max(0.0), info.dof))
    }

    /// [`BiasEstimator::update`] with a prepared sample (its elimination not repeated).
    pub fn update_prepared(&mut self, prepared: PreparedSample, decay: f64) {
        let info = match prepared.info {
            Ok(info) => info,
            Err(skip) => {
                match skip {
                    Skip::TooFewRadars => self.skips.too_few_radars += 1,
                    Skip::NonFinite => self.skips.non_finite += 1,
                    Skip::UnknownRadar => self.skips.unknown_radar += 1,
                    Skip::Degenerate => self.skips.degenerate += 1,
                }
                return;
            }
        };
        if decay != 1.0 {
            self.lambda.iter_mut().for_each(|v| *v *= decay);
            self.eta.iter_mut().for_each(|v| *v *= decay);
            self.effects.decay(decay);
        }
        if self.current.samples >= self.block_samples {
            let p = parameter_count(self.n);
            self.previous = std::mem::replace(&mut self.current, WindowBlock::new(p));
        }
        let p = parameter_count(self.n);
        let block = &mut self.current;
        for (a, &ga) in info.columns.iter().enumerate() {
            self.eta[ga] += info.eta[a];
            block.eta[ga] += info.eta[a];
            for (b, &gb) in info.columns.iter().enumerate() {
                self.lambda[ga * p + gb] += info.lambda[(a, b)];
                block.lambda[ga * p + gb] += info.lambda[(a, b)];
            }
        }
        block.yy += info.yy;
        block.dof += info.dof as f64;
        block.samples += 1;
        if self.transponder_delay_sigma_m > 0.0 {
            let effect = SampleEffect {
                columns: &info.columns,
                l_ab: info.delay_l_ab.as_slice(),
                l_aa: info.delay_l_aa,
                eta_a: info.delay_eta,
            };
            self.effects.fold_sample(
                &mut self.lambda,
                &mut self.eta,
                p,
                prepared.aircraft,
                u64::MAX - self.samples_total,
                prepared.t_ns,
                &effect,
                self.transponder_delay_sigma_m,
            );
        }
        for &r in &prepared.radars {
            self.samples[r] += 1;
        }
        self.samples_total += 1;
        let k = self.samples_total;
        if k.is_power_of_two() || k.is_multiple_of(HOLD_REFRESH) {
            self.refresh();
            self.effects.purge(prepared.t_ns);
        }
    }

    /// Re-solves and keeps every observable parameter's value (the held values, the gate's
    /// reference).
    fn refresh(&mut self) {
        let sol = self.solution();
        for (k, v) in sol.variance.iter().enumerate() {
            if v.is_some() {
                self.held[k] = Some(sol.estimate[k]);
            }
        }
        self.reference.clone_from(&sol.fit);
    }
}

impl BiasEstimator for JointEstimator {
    fn name(&self) -> &'static str {
        "joint"
    }

    fn update(&mut self, sample: &EstimatorSample, decay: f64) {
        let prepared = self.prepare(sample);
        self.update_prepared(prepared, decay);
    }

    fn estimate(&self, radar_index: usize) -> BiasEstimate {
        self.joint_estimate(radar_index)
            .map_or(BiasEstimate::UNKNOWN, |e| e.azimuth())
    }

    fn estimates(&self) -> Vec<BiasEstimate> {
        self.joint_estimates()
            .iter()
            .map(JointEstimate::azimuth)
            .collect()
    }
}

/// The `p` quantile of χ² with `dof` (real, ≥ 1) degrees of freedom by Wilson–Hilferty:
/// dof·(1 − 2/(9 dof) + z √(2/(9 dof)))³, z the normal quantile (error < 0.5 % of the
/// quantile from 20 degrees of freedom on, the window's minimum).
pub fn chi2_quantile_wilson_hilferty(dof: f64, p: f64) -> f64 {
    let z = normal_quantile(p);
    let c = 2.0 / (9.0 * dof);
    dof * (1.0 - c + z * c.sqrt()).powi(3)
}

/// The standard normal quantile, by bisection on Φ(x) = erfc(−x/√2)/2 (erfc by the Chebyshev
/// fit `erfcc` of Numerical Recipes, fractional error < 1.2e-7).
pub fn normal_quantile(p: f64) -> f64 {
    if !(p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    let erfc = |x: f64| {
        let z = x.abs();
        let t = 1.0 / (1.0 + 0.5 * z);
        let r = t
            * (-z * z - 1.265_512_23
                + t * (1.000_023_68
                    + t * (0.374_091_96
                        + t * (0.096_784_18
                            + t * (-0.186_288_06
                                + t * (0.278_868_07
                                    + t * (-1.135_203_98
                                        + t * (1.488_515_87
                                            + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
                .exp();
        if x >= 0.0 {
            r
        } else {
            2.0 - r
        }
    };
    let cdf = |x: f64| 0.5 * erfc(-x / std::f64::consts::SQRT_2);
    let (mut lo, mut hi) = (-40.0, 40.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_tables() {
        assert!((normal_quantile(0.999) - 3.0902).abs() < 1e-3);
        assert!((normal_quantile(0.5)).abs() < 1e-6);
        // χ²(100) 0.999: 149.449; χ²(30) 0.99: 50.892.
        assert!((chi2_quantile_wilson_hilferty(100.0, 0.999) / 149.449 - 1.0).abs() < 2e-3);
        assert!((chi2_quantile_wilson_hilferty(30.0, 0.99) / 50.892 - 1.0).abs() < 3e-3);
    }
}
