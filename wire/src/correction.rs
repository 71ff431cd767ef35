//! `Correction`: the calibrator's current alignment correction of one radar.
//!
//! Sign convention (architecture.md): bias = measured − true; the correction is
//! its negative, so corrected azimuth = measured azimuth + correction (method rule M6).

use crate::radar::{RadarId, RadarSet};
use iceoryx2::prelude::ZeroCopySend;

/// State of a radar's estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum CorrectionState {
    /// Too few samples, or σ above the convergence threshold: apply with care
    /// (the integrator widens the covariance by `azimuth_sigma_rad`).
    WarmingUp = 1,
    /// σ below threshold after the minimum sample count.
    Converged = 2,
    /// The samples seen cannot observe this radar's bias (e.g. targets on the baseline only).
    Unobservable = 3,
}

impl CorrectionState {
    pub fn from_u8(v: u8) -> Option<Self> {
        match v {
            1 => Some(Self::WarmingUp),
            2 => Some(Self::Converged),
            3 => Some(Self::Unobservable),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::WarmingUp => "warming_up",
            Self::Converged => "converged",
            Self::Unobservable => "unobservable",
        }
    }
}

/// One radar's correction. Published as a slice holding every radar's current
/// correction, so one sample (kept as history) is the whole current table.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("boresight::Correction::v1")]
pub struct Correction {
    /// Increases by one at every publication of the table; never 0 on the wire.
    pub epoch: u64,
    /// Measurement time (UTC ns) of the newest sample included.
    pub valid_from_utc_ns: i64,
    /// Azimuth correction to add to measured azimuths, radians (the configured estimator's).
    pub azimuth_correction_rad: f64,
    /// Its standard deviation, radians.
    pub azimuth_sigma_rad: f64,
    /// Cramér–Rao bound σ for the samples used, radians (NaN while unobservable).
    pub crlb_sigma_rad: f64,
    /// The method's own running mean of M6 corrections, reported beside it.
    pub running_mean_correction_rad: f64,
    pub running_mean_sigma_rad: f64,
    /// Range correction to add to measured ranges, metres (room for joint range-bias estimation; 0 when not estimated).
    pub range_correction_m: f64,
    pub range_sigma_m: f64,
    /// Samples that contributed / were rejected.
    pub samples_used: u64,
    pub samples_rejected: u64,
    pub radar_id: RadarId,
    /// [`CorrectionState`] as u8.
    pub state: u8,
    /// 1 = the range correction is estimated.
    pub range_valid: u8,
    pub _reserved: u32,
}

impl Default for Correction {
    fn default() -> Self {
        Self {
            epoch: 0,
            valid_from_utc_ns: 0,
            azimuth_correction_rad: 0.0,
            azimuth_sigma_rad: 0.0,
            crlb_sigma_rad: f64::NAN,
            running_mean_correction_rad: 0.0,
            running_mean_sigma_rad: 0.0,
            range_correction_m: 0.0,
            range_sigma_m: 0.0,
            samples_used: 0,
            samples_rejected: 0,
            radar_id: 0,
            state: CorrectionState::WarmingUp as u8,
            range_valid: 0,
            _reserved: 0,
        }
    }
}

/// Header of a correction table.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("boresight::CorrectionHeader::v1")]
pub struct CorrectionHeader {
    pub epoch: u64,
    pub published_mono_ns: u64,
    pub count: u32,
    pub _reserved: u32,
}

/// Largest correction a consumer accepts (≈ 5.7°): anything larger is not an alignment error.
pub const MAX_AZIMUTH_CORRECTION_RAD: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CorrectionRejection {
    #[error("correction for unknown radar id")]
    UnknownRadar,
    #[error("non-finite correction or σ")]
    NonFinite,
    #[error("correction larger than {MAX_AZIMUTH_CORRECTION_RAD} rad or negative σ")]
    OutOfBounds,
    #[error("unknown state")]
    BadState,
    #[error("epoch 0")]
    BadEpoch,
}

impl Correction {
    pub fn state(&self) -> Option<CorrectionState> {
        CorrectionState::from_u8(self.state)
    }

    /// Validates a received correction. NaN is allowed only for `crlb_sigma_rad`
    /// (unobservable) and the running mean's σ (fewer than two samples).
    pub fn validate(&self, radars: &RadarSet) -> Result<(), CorrectionRejection> {
        if !radars.contains(self.radar_id) {
            return Err(CorrectionRejection::UnknownRadar);
        }
        if self.epoch == 0 {
            return Err(CorrectionRejection::BadEpoch);
        }
        let Some(state) = self.state() else {
            return Err(CorrectionRejection::BadState);
        };
        if !(self.azimuth_correction_rad.is_finite()
            && self.running_mean_correction_rad.is_finite()
            && self.range_correction_m.is_finite()
            && self.range_sigma_m.is_finite())
        {
            return Err(CorrectionRejection::NonFinite);
        }
        // An unobservable radar's σ is infinite by definition.
        if !self.azimuth_sigma_rad.is_finite() && state != CorrectionState::Unobservable {
            return Err(CorrectionRejection::NonFinite);
        }
        if self.azimuth_correction_rad.abs() > MAX_AZIMUTH_CORRECTION_RAD
            || self.azimuth_sigma_rad < 0.0
            || self.range_sigma_m < 0.0
        {
            return Err(CorrectionRejection::OutOfBounds);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn validation_names_the_defect() {
        let radars = RadarSet::new([1]);
        let good = Correction { epoch: 1, radar_id: 1, azimuth_sigma_rad: 1e-4, ..Default::default() };
        assert_eq!(good.validate(&radars), Ok(()));
        assert_eq!(Correction { radar_id: 2, ..good }.validate(&radars), Err(CorrectionRejection::UnknownRadar));
        assert_eq!(Correction { epoch: 0, ..good }.validate(&radars), Err(CorrectionRejection::BadEpoch));
        assert_eq!(Correction { state: 9, ..good }.validate(&radars), Err(CorrectionRejection::BadState));
        assert_eq!(
            Correction { azimuth_correction_rad: f64::NAN, ..good }.validate(&radars),
            Err(CorrectionRejection::NonFinite)
        );
        assert_eq!(
            Correction { azimuth_correction_rad: 0.5, ..good }.validate(&radars),
            Err(CorrectionRejection::OutOfBounds)
        );
        let unobservable = Correction {
            azimuth_sigma_rad: f64::INFINITY,
            state: CorrectionState::Unobservable as u8,
            ..good
        };
        assert_eq!(unobservable.validate(&radars), Ok(()));
    }
}
