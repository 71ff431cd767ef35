//! `Target`: one system-track update of the integrator, in the system plane
//! (stereographic, tangent at the scenario origin).

use crate::radar::MAX_RADARS;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum TargetStatus {
    Tentative = 1,
    Confirmed = 2,
    /// Last update of a track that is being deleted.
    Deleted = 3,
}

impl TargetStatus {
    pub fn from_u8(v: u8) -> Option<Self> {
        match v {
            1 => Some(Self::Tentative),
            2 => Some(Self::Confirmed),
            3 => Some(Self::Deleted),
            _ => None,
        }
    }
}

/// One track update.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::Target::v3")]
pub struct Target {
    /// System track number, unique for the run; never 0.
    pub track_id: u64,
    /// Time of the state (the newest plot's measurement time), UTC ns.
    pub time_utc_ns: i64,
    /// `published_mono_ns` of the newest plot this update contains (end-to-end latency).
    pub newest_plot_published_mono_ns: u64,
    /// Truth id of the newest plot (simulations only, for the evaluator; 0 = none).
    pub newest_plot_truth_id: u64,
    /// Sequence number of the newest plot, with its radar id: identifies the plot.
    pub newest_plot_sequence: u64,
    /// Position in the system plane, metres.
    pub x_m: f64,
    pub y_m: f64,
    /// Velocity in the system plane, m/s.
    pub vx_mps: f64,
    pub vy_mps: f64,
    /// Upper triangle of the 4×4 state covariance of (x, y, vx, vy), row-major:
    /// xx, xy, xvx, xvy, yy, yvx, yvy, vxvx, vxvy, vyvy (m², m²/s, m²/s²).
    pub covariance: [f64; 10],
    /// Altitude from the plots' flight levels, metres; NaN when none reported.
    pub altitude_m: f64,
    /// Plots fused into this track so far.
    pub plot_count: u32,
    /// Bit i set: the radar with index i (in the sorted radar set) contributed over the last scan.
    pub radar_mask: u32,
    /// Mode S address reported by the plots, when all agree (0 = none). Never used for association.
    pub mode_s_address: u32,
    pub newest_plot_radar_id: u16,
    /// [`TargetStatus`] as u8.
    pub status: u8,
    pub _reserved: u8,
    /// Mode 3/A code of the track's newest plot with one (12 bits, octal digits ABCD), with
    /// [`Target::MODE_3A_PRESENT`] set; 0 = none. (v2)
    pub mode_3a: u16,
    // --- v3: what the newest plot measured (I062/340), identification, update ages. ---
    /// Flight level of the newest plot (the last measurement), 1/4 FL; valid with
    /// [`Target::MEASURED_FLIGHT_LEVEL`] in `measured_flags`.
    pub measured_flight_level_qfl: i16,
    /// Mode 3/A code of the newest plot (not of the newest plot with a code, as `mode_3a`),
    /// with [`Target::MODE_3A_PRESENT`] set; 0 = the newest plot had none.
    pub measured_mode_3a: u16,
    /// The newest plot's detection type, I048/020 TYP (0 none known, 1 PSR, 2 SSR, 3 SSR +
    /// PSR, 5 Mode S roll-call, 7 Mode S roll-call + PSR) in bits 0-2, and the
    /// `MEASURED_*` bits.
    pub measured_flags: u8,
    /// The detection kinds ([`Target::RECENT_PSR`], [`Target::RECENT_SSR`],
    /// [`Target::RECENT_MODE_S`]) that updated the track within its scan period, the window
    /// of `radar_mask` (I062/080 PSR, SSR, MDS).
    pub recent_detections: u8,
    /// Time of the track's first plot, UTC ns (track age, I062/290 TRK).
    pub started_utc_ns: i64,
    /// Measurement time of the newest plot with a primary (PSR), a secondary (SSR or Mode S)
    /// and a Mode S detection, UTC ns; 0 = never (I062/290 PSR, SSR, MDS ages).
    pub last_psr_utc_ns: i64,
    pub last_ssr_utc_ns: i64,
    pub last_mode_s_utc_ns: i64,
    /// The newest plot's slant range and azimuth as the radar reported them (before any
    /// correction; I062/340 POS), m and rad; valid with [`Target::MEASURED_POSITION`].
    pub measured_slant_range_m: f64,
    pub measured_azimuth_rad: f64,
    /// Aircraft identification of the newest plot with one (I048/240 → I062/245), ASCII,
    /// space padded; all zero = none. Never used for association.
    pub callsign: [u8; 8],
    /// SAC × 256 + SIC of the radar of the newest plot as it sent it (I062/340 SID); valid
    /// with [`Target::MEASURED_DATA_SOURCE`].
    pub measured_data_source: u16,
    pub _reserved3: [u8; 6],
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
// v3 (248 bytes) added the measured information, callsign and update times; v2 (184 bytes)
// added `mode_3a`; v1 was 176.
const _: () = assert!(std::mem::size_of::<Target>() == 248 && std::mem::align_of::<Target>() == 8);
const _: () = assert!(
    std::mem::offset_of!(Target, mode_3a) == 176
        && std::mem::offset_of!(Target, measured_flight_level_qfl) == 178
        && std::mem::offset_of!(Target, measured_mode_3a) == 180
        && std::mem::offset_of!(Target, measured_flags) == 182
        && std::mem::offset_of!(Target, recent_detections) == 183
        && std::mem::offset_of!(Target, started_utc_ns) == 184
        && std::mem::offset_of!(Target, last_psr_utc_ns) == 192
        && std::mem::offset_of!(Target, last_ssr_utc_ns) == 200
        && std::mem::offset_of!(Target, last_mode_s_utc_ns) == 208
        && std::mem::offset_of!(Target, measured_slant_range_m) == 216
        && std::mem::offset_of!(Target, measured_azimuth_rad) == 224
        && std::mem::offset_of!(Target, callsign) == 232
        && std::mem::offset_of!(Target, measured_data_source) == 240
);

/// The layout version in the target's type name (`boresight::Target::v3`).
pub const TARGET_LAYOUT_VERSION: u32 = 3;

const _: () = assert!(MAX_RADARS <= 32, "radar_mask is 32 bits");

impl Default for Target {
    fn default() -> Self {
        Self {
            track_id: 0,
            time_utc_ns: 0,
            newest_plot_published_mono_ns: 0,
            newest_plot_truth_id: 0,
            newest_plot_sequence: 0,
            x_m: 0.0,
            y_m: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
            covariance: [0.0; 10],
            altitude_m: f64::NAN,
            plot_count: 0,
            radar_mask: 0,
            mode_s_address: 0,
            newest_plot_radar_id: 0,
            status: TargetStatus::Tentative as u8,
            _reserved: 0,
            mode_3a: 0,
            measured_flight_level_qfl: 0,
            measured_mode_3a: 0,
            measured_flags: 0,
            recent_detections: 0,
            started_utc_ns: 0,
            last_psr_utc_ns: 0,
            last_ssr_utc_ns: 0,
            last_mode_s_utc_ns: 0,
            measured_slant_range_m: 0.0,
            measured_azimuth_rad: 0.0,
            callsign: [0; 8],
            measured_data_source: 0,
            _reserved3: [0; 6],
        }
    }
}

/// Header of a batch of target updates.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::TargetHeader::v1")]
pub struct TargetHeader {
    pub batch_sequence: u64,
    pub published_mono_ns: u64,
    pub count: u32,
    /// [`TargetHeader::END_OF_STREAM`]: the integrator has processed every radar's last plot.
    pub flags: u32,
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
const _: () =
    assert!(std::mem::size_of::<TargetHeader>() == 24 && std::mem::align_of::<TargetHeader>() == 8);

impl TargetHeader {
    pub const END_OF_STREAM: u32 = 1;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TargetRejection {
    #[error("non-finite state")]
    NonFinite,
    #[error("track id 0 or unknown status")]
    BadIdentity,
    /// v3 report fields: unknown `measured_flags` / `recent_detections` bits, a callsign
    /// outside A-Z, 0-9, space, or a measured position that is not finite.
    #[error("unknown report flag bits, a bad callsign or a non-finite measured position")]
    BadReport,
}

impl Target {
    /// Set in [`Target::mode_3a`] when the track has a Mode 3/A code.
    pub const MODE_3A_PRESENT: u16 = 0x8000;
    /// `measured_flags`: bits 0-2 are the newest plot's detection type (I048/020 TYP).
    pub const MEASURED_TYP_MASK: u8 = 0b111;
    /// `measured_flags`: `measured_slant_range_m` / `measured_azimuth_rad` hold the newest plot.
    pub const MEASURED_POSITION: u8 = 1 << 3;
    /// `measured_flags`: `measured_flight_level_qfl` holds the newest plot's flight level.
    pub const MEASURED_FLIGHT_LEVEL: u8 = 1 << 4;
    /// `measured_flags`: `measured_data_source` holds the newest plot's SAC/SIC.
    pub const MEASURED_DATA_SOURCE: u8 = 1 << 5;
    /// `measured_flags`: the newest plot was simulated.
    pub const MEASURED_SIMULATED: u8 = 1 << 6;
    /// `recent_detections`: a primary (PSR) plot updated the track within its scan period.
    pub const RECENT_PSR: u8 = 1 << 0;
    /// `recent_detections`: a secondary (SSR or Mode S) plot did.
    pub const RECENT_SSR: u8 = 1 << 1;
    /// `recent_detections`: a Mode S plot did.
    pub const RECENT_MODE_S: u8 = 1 << 2;

    /// The track's aircraft identification, trailing spaces removed, if it has one.
    pub fn callsign_text(&self) -> Option<&str> {
        (self.callsign != [0; 8])
            .then(|| std::str::from_utf8(&self.callsign).ok())
            .flatten()
            .map(|s| s.trim_end_matches(' '))
    }

    /// The track's Mode 3/A code (12 bits), if it has one.
    pub fn mode_3a_code(&self) -> Option<u16> {
        (self.mode_3a & Self::MODE_3A_PRESENT != 0).then_some(self.mode_3a & 0x0FFF)
    }

    pub fn status(&self) -> Option<TargetStatus> {
        TargetStatus::from_u8(self.status)
    }
    pub fn validate(&self) -> Result<(), TargetRejection> {
        if self.track_id == 0 || self.status().is_none() {
            return Err(TargetRejection::BadIdentity);
        }
        let finite = [self.x_m, self.y_m, self.vx_mps, self.vy_mps]
            .iter()
            .chain(self.covariance.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(TargetRejection::NonFinite);
        }
        let known_measured = Self::MEASURED_TYP_MASK
            | Self::MEASURED_POSITION
            | Self::MEASURED_FLIGHT_LEVEL
            | Self::MEASURED_DATA_SOURCE
            | Self::MEASURED_SIMULATED;
        let known_recent = Self::RECENT_PSR | Self::RECENT_SSR | Self::RECENT_MODE_S;
        let position_ok = self.measured_flags & Self::MEASURED_POSITION == 0
            || (self.measured_slant_range_m.is_finite() && self.measured_azimuth_rad.is_finite());
        if self.measured_flags & !known_measured != 0
            || self.recent_detections & !known_recent != 0
            || (self.callsign != [0; 8] && !crate::plot::is_valid_callsign(&self.callsign))
            || !position_ok
        {
            return Err(TargetRejection::BadReport);
        }
        Ok(())
    }
}

/// A target consumer's answer to the integrator's first (empty) target slice: "my
/// subscriber is connected".
///
/// Why: as with the plots ([`crate::plot::PlotsReady`]), iceoryx2 0.10 connects a
/// subscriber lazily and discards a sample sent into the full queue of a subscriber that
/// has not connected yet, even with back-pressure. An integrator told to wait for N target
/// consumers (`--wait-target-subscribers`) repeats an empty slice until N distinct
/// consumers answered, and only then takes plots in; before this, a run under load lost
/// 1,178 of 23,921 target updates once.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::TargetsReady::v1")]
pub struct TargetsReady {
    /// Distinguishes consumers (random per process).
    pub consumer_id: u64,
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
const _: () =
    assert!(std::mem::size_of::<TargetsReady>() == 8 && std::mem::align_of::<TargetsReady>() == 8);

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> Target {
        Target {
            track_id: 7,
            status: TargetStatus::Confirmed as u8,
            callsign: *b"DLH4AB  ",
            measured_flags: 5 | Target::MEASURED_POSITION | Target::MEASURED_FLIGHT_LEVEL,
            recent_detections: Target::RECENT_SSR | Target::RECENT_MODE_S,
            measured_slant_range_m: 40_000.0,
            measured_azimuth_rad: 1.0,
            ..Target::default()
        }
    }

    #[test]
    fn v3_report_fields_are_validated() {
        assert_eq!(good().validate(), Ok(()));
        type Defect = fn(&mut Target);
        let defects: [(Defect, TargetRejection); 6] = [
            (|t| t.track_id = 0, TargetRejection::BadIdentity),
            (|t| t.vx_mps = f64::NAN, TargetRejection::NonFinite),
            (|t| t.callsign = *b"dlh4ab  ", TargetRejection::BadReport),
            (|t| t.measured_flags |= 0x80, TargetRejection::BadReport),
            (|t| t.recent_detections |= 0x08, TargetRejection::BadReport),
            (
                |t| t.measured_azimuth_rad = f64::INFINITY,
                TargetRejection::BadReport,
            ),
        ];
        for (defect, why) in defects {
            let mut t = good();
            defect(&mut t);
            assert_eq!(t.validate(), Err(why), "{t:?}");
        }
        // Without MEASURED_POSITION the measured position is not looked at.
        let mut t = good();
        t.measured_flags &= !Target::MEASURED_POSITION;
        t.measured_slant_range_m = f64::NAN;
        assert_eq!(t.validate(), Ok(()));
    }
}
