//! The correction amount (method rule M6), and the published correction of a radar
//! ([`published_correction`]). How a correction is applied (and undone) is the wire contract's
//! ([`boresight_wire::correction`]), the same for every process.

use boresight_geo::{Azimuth, Ecef};
use boresight_wire::correction::{
    MAX_AZIMUTH_CORRECTION_RAD, MAX_RANGE_BIAS_M, MAX_RANGE_GAIN_PPM, MAX_TIME_BIAS_S,
};
use boresight_wire::{Correction, CorrectionParameters, CorrectionState};

use crate::config::EstimatorKind;
use crate::earth::SiteGeometry;
use crate::engine::RadarEstimate;
use crate::estimator::{JointEstimate, JointParameterKind};

/// M6: for every radar that contributed to Q, the correction
/// θ = azimuth of Q seen from that radar's site − azimuth that radar measured in
/// the plot used, wrapped to (−π, π]. The azimuth of Q is taken in the site's own
/// east-north-up frame, the frame the radar measures in.
///
/// Sign convention (docs/architecture.md, "Sign convention"): bias = measured − true, so
/// θ = −bias and the corrected azimuth of any later plot is measured + θ
/// ([`boresight_wire::correction::corrected_azimuth`]).
pub fn m6_correction_rad(site: &SiteGeometry, q: &Ecef, measured: Azimuth) -> f64 {
    site.polar_of(q).azimuth.signed_diff_rad(measured)
}

/// The range and time parameters published, with their wire bit and bound.
const PUBLISHED: [(JointParameterKind, u8, f64); 3] = [
    (
        JointParameterKind::RangeOffset,
        CorrectionParameters::RANGE_BIAS,
        MAX_RANGE_BIAS_M,
    ),
    (
        JointParameterKind::RangeGain,
        CorrectionParameters::RANGE_GAIN,
        MAX_RANGE_GAIN_PPM,
    ),
    (
        JointParameterKind::TimeOffset,
        CorrectionParameters::TIME_BIAS,
        MAX_TIME_BIAS_S,
    ),
];

/// The published form of one radar's estimate (M6's correction, applied by M7a and M7b).
///
/// Azimuth: the selected estimator's correction and σ. A correction beyond the wire
/// contract's bound ([`MAX_AZIMUTH_CORRECTION_RAD`]) is not an alignment error: it is
/// published as unobservable (correction 0, σ ∞) rather than clamped. NaN marks the missing
/// CRLB and running-mean σ, as the wire contract specifies.
///
/// Range offset, range gain, time offset: the joint estimator's (only when it is selected),
/// in its bias convention (measured − true; the wire's). A parameter is marked `estimated` when
/// the configuration estimates it, and `valid` (applied by M7a/M7b) only when it is also
/// observable, has a finite σ, lies within the wire contract's bound and the radar's azimuth
/// is observable; otherwise it is published as 0 with σ 0 (not estimated) or ∞ (held,
/// unobservable or implausible), so no consumer ever applies a parameter the data do not
/// determine. The time offset is the joint estimator's, relative to the radars' mean
/// (the mean needs an absolute time reference; applying the relative offsets puts every
/// radar on one common clock).
pub fn published_correction(e: &RadarEstimate, epoch: u64, valid_from_utc_ns: i64) -> Correction {
    let sel = e.selected_estimate();
    let plausible = sel.correction_rad.abs() <= MAX_AZIMUTH_CORRECTION_RAD;
    let (state, correction, sigma) = if e.state == CorrectionState::Unobservable || !plausible {
        (CorrectionState::Unobservable, 0.0, f64::INFINITY)
    } else {
        (e.state, sel.correction_rad, sel.sigma_rad)
    };
    let mut c = Correction {
        epoch,
        valid_from_utc_ns,
        azimuth_correction_rad: correction,
        azimuth_sigma_rad: sigma,
        crlb_sigma_rad: e.crlb_sigma_rad.unwrap_or(f64::NAN),
        running_mean_correction_rad: e.running_mean.correction_rad,
        running_mean_sigma_rad: if e.running_mean.sigma_rad.is_finite() {
            e.running_mean.sigma_rad
        } else {
            f64::NAN
        },
        samples_used: e.samples_used,
        samples_rejected: e.samples_rejected,
        radar_id: e.radar_id,
        state: state as u8,
        ..Correction::default()
    };
    if let (EstimatorKind::Joint, Some(j)) = (e.selected, e.joint.as_ref()) {
        set_range_and_time(&mut c, j, state != CorrectionState::Unobservable);
    }
    c
}

fn set_range_and_time(c: &mut Correction, j: &JointEstimate, azimuth_observable: bool) {
    for (kind, bit, max) in PUBLISHED {
        let p = j.parameter(kind);
        if !p.estimated {
            continue;
        }
        c.estimated |= bit;
        let valid = azimuth_observable
            && p.observable
            && p.value.is_finite()
            && p.sigma.is_finite()
            && p.sigma >= 0.0
            && p.value.abs() <= max;
        let (value, sigma) = if valid {
            c.valid |= bit;
            (p.value, p.sigma)
        } else {
            (0.0, f64::INFINITY)
        };
        match kind {
            JointParameterKind::RangeOffset => {
                (c.range_bias_m, c.range_bias_sigma_m) = (value, sigma)
            }
            JointParameterKind::RangeGain => {
                (c.range_gain_ppm, c.range_gain_sigma_ppm) = (value, sigma)
            }
            JointParameterKind::TimeOffset => (c.time_bias_s, c.time_bias_sigma_s) = (value, sigma),
            JointParameterKind::AzimuthBias => {}
        }
    }
}
