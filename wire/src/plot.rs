//! `Plot`: one radar detection as the radar measured it, and the header of a
//! batch of plots.

use crate::check::MAX_FORWARD_JUMP_NS;
use crate::correction::{
    MAX_AZIMUTH_CORRECTION_RAD, MAX_RANGE_BIAS_M, MAX_RANGE_GAIN_PPM, MAX_TIME_BIAS_S,
};
use crate::radar::{RadarId, RadarSet};
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

/// Feet to metres, exact (international foot).
pub const FT_M: f64 = 0.3048;

/// Bit flags of [`Plot::flags`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotFlags;
impl PlotFlags {
    /// `flight_level_qfl` holds a reported flight level.
    pub const FLIGHT_LEVEL_VALID: u32 = 1 << 0;
    /// `mode_s_address` holds a 24-bit ICAO address.
    pub const MODE_S_VALID: u32 = 1 << 1;
    /// `mode_3a` holds a 12-bit Mode 3/A code.
    pub const MODE_3A_VALID: u32 = 1 << 2;
    /// `track_number` holds the radar's own track number.
    pub const TRACK_NUMBER_VALID: u32 = 1 << 3;
    /// The plot was corrected at its source (method rule M7b): `azimuth_rad` and
    /// `slant_range_m` already include the correction of `correction_epoch`
    /// (`applied_correction_rad`, `applied_range_bias_m`, `applied_range_gain_ppm`); its
    /// time is fused at `measured_utc_ns − applied_time_bias_ns` (wire/src/correction.rs).
    pub const CORRECTED_AT_SOURCE: u32 = 1 << 4;
    /// Simulated plot: `truth_id` is the simulator's aircraft id (evaluator only).
    pub const SIMULATED: u32 = 1 << 5;
    /// Primary (PSR) contribution.
    pub const PSR: u32 = 1 << 6;
    /// Secondary (SSR / Mode S) contribution.
    pub const SSR: u32 = 1 << 7;
    /// `callsign` holds the aircraft identification (I048/240), ASCII. (v3)
    pub const CALLSIGN_VALID: u32 = 1 << 8;
    /// `data_source` holds the radar's SAC/SIC as received (I048/010). (v3)
    pub const DATA_SOURCE_VALID: u32 = 1 << 9;
    /// Every bit defined above; any other bit set makes the plot invalid.
    pub const ALL: u32 = (1 << 10) - 1;
}

/// One radar plot (detection), fixed size, no pointers.
///
/// Azimuth and range are as *measured* by the radar (with its registration errors), unless
/// [`PlotFlags::CORRECTED_AT_SOURCE`] is set; the time is always the radar's own stamp.
///
/// Layout version 3 (120 bytes): version 2 (104 bytes) had no aircraft identification
/// (`callsign`) and no `data_source`; version 1 (80 bytes) had no range or time correction at
/// source. The type name carries the version, so a process of another layout cannot open the
/// plots services.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::Plot::v3")]
pub struct Plot {
    /// Measurement time: the instant the beam crossed the target, UTC ns since the Unix epoch,
    /// by the radar's clock (time-stamp offset included; never corrected at source).
    pub measured_utc_ns: i64,
    /// When the plot was handed to shared memory, CLOCK_MONOTONIC ns (latency).
    pub published_mono_ns: u64,
    /// Per-radar sequence number, from 1, without gaps: a gap is a lost plot.
    pub sequence: u64,
    /// Slant range from the radar site, metres.
    pub slant_range_m: f64,
    /// Azimuth, radians clockwise from (the radar's idea of) north, in [0, 2π).
    pub azimuth_rad: f64,
    /// The azimuth correction already applied at the source (M7b), radians; 0 otherwise.
    pub applied_correction_rad: f64,
    /// Epoch of the correction applied at the source (M7b); 0 = none.
    pub correction_epoch: u64,
    /// The range offset taken out at the source (M7b), metres; 0 otherwise.
    pub applied_range_bias_m: f64,
    /// The range gain taken out at the source (M7b), ppm; 0 otherwise.
    pub applied_range_gain_ppm: f64,
    /// The source's time-stamp offset (M7b), ns: the plot was measured at
    /// `measured_utc_ns − applied_time_bias_ns`; 0 otherwise.
    pub applied_time_bias_ns: i64,
    /// Simulator truth id (evaluator only; never used by calibrator or integrator); 0 = none.
    pub truth_id: u64,
    /// Reporting radar.
    pub radar_id: RadarId,
    /// Flight level in 1/4 FL (25 ft) as ASTERIX I048/090 carries it; valid with FLIGHT_LEVEL_VALID.
    pub flight_level_qfl: i16,
    /// 24-bit Mode S address, valid with MODE_S_VALID.
    pub mode_s_address: u32,
    /// Mode 3/A code (12 bits, octal digits), valid with MODE_3A_VALID.
    pub mode_3a: u16,
    /// The radar's own track number, valid with TRACK_NUMBER_VALID.
    pub track_number: u16,
    /// [`PlotFlags`] bits.
    pub flags: u32,
    /// Aircraft identification (callsign, I048/240) as ASCII: up to eight characters of
    /// A–Z, 0–9 and space, padded with spaces; valid with CALLSIGN_VALID, all zero otherwise.
    /// Never used for association. (v3)
    pub callsign: [u8; 8],
    /// The radar's data source identifier as received, SAC × 256 + SIC (I048/010); valid
    /// with DATA_SOURCE_VALID. Sent on as the sensor of I062/340. (v3)
    pub data_source: u16,
    pub _reserved: [u8; 6],
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
// v3 (120 bytes) added `callsign` and `data_source`; v2 was 104.
const _: () = assert!(std::mem::size_of::<Plot>() == 120 && std::mem::align_of::<Plot>() == 8);
const _: () = assert!(
    std::mem::offset_of!(Plot, flags) == 100
        && std::mem::offset_of!(Plot, callsign) == 104
        && std::mem::offset_of!(Plot, data_source) == 112
);

/// The layout version in the plot's type name (`boresight::Plot::v3`).
pub const PLOT_LAYOUT_VERSION: u32 = 3;

/// Whether `callsign` is a valid aircraft identification: the ICAO 6-bit set's characters
/// (A–Z, 0–9, space) only.
pub fn is_valid_callsign(callsign: &[u8; 8]) -> bool {
    callsign
        .iter()
        .all(|&c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == b' ')
}

impl Default for Plot {
    fn default() -> Self {
        Self {
            measured_utc_ns: 0,
            published_mono_ns: 0,
            sequence: 0,
            slant_range_m: 0.0,
            azimuth_rad: 0.0,
            applied_correction_rad: 0.0,
            correction_epoch: 0,
            applied_range_bias_m: 0.0,
            applied_range_gain_ppm: 0.0,
            applied_time_bias_ns: 0,
            truth_id: 0,
            radar_id: 0,
            flight_level_qfl: 0,
            mode_s_address: 0,
            mode_3a: 0,
            track_number: 0,
            flags: 0,
            callsign: [0; 8],
            data_source: 0,
            _reserved: [0; 6],
        }
    }
}

/// Why a plot was rejected by [`Plot::validate`]. Consumers count rejections per reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum PlotRejection {
    #[error("plot from unknown radar id")]
    UnknownRadar,
    #[error("non-finite number in plot")]
    NonFinite,
    #[error("slant range outside (0, {MAX_SLANT_RANGE_M}] m")]
    RangeOutOfBounds,
    #[error("azimuth outside [0, 2π)")]
    AzimuthOutOfBounds,
    #[error("flight level outside [{MIN_FLIGHT_LEVEL_QFL}, {MAX_FLIGHT_LEVEL_QFL}] quarter-FL")]
    FlightLevelOutOfBounds,
    #[error("measurement time not positive")]
    BadTime,
    #[error("unknown flag bits or inconsistent flags")]
    BadFlags,
    #[error("Mode S address wider than 24 bits, Mode 3/A wider than 12 bits or a callsign outside A-Z, 0-9, space")]
    BadIdentity,
    #[error("applied correction beyond {MAX_AZIMUTH_CORRECTION_RAD} rad, {MAX_RANGE_BIAS_M} m, {MAX_RANGE_GAIN_PPM} ppm or {MAX_TIME_BIAS_S} s")]
    CorrectionOutOfBounds,
    #[error("measurement time earlier than the radar's previous plot (time running backwards)")]
    TimeBackwards,
    #[error("sequence number repeated (duplicate plot)")]
    Duplicate,
    #[error("measurement time more than {} s ahead of every radar's stream, not confirmed by another radar", MAX_FORWARD_JUMP_NS / 1_000_000_000)]
    TimeJump,
}

impl PlotRejection {
    /// Every reason, for counters indexed by reason.
    pub const ALL: [PlotRejection; 12] = [
        Self::UnknownRadar,
        Self::NonFinite,
        Self::RangeOutOfBounds,
        Self::AzimuthOutOfBounds,
        Self::FlightLevelOutOfBounds,
        Self::BadTime,
        Self::BadFlags,
        Self::BadIdentity,
        Self::CorrectionOutOfBounds,
        Self::TimeBackwards,
        Self::Duplicate,
        Self::TimeJump,
    ];
    /// Short stable name for reports (snake_case).
    pub fn name(self) -> &'static str {
        match self {
            Self::UnknownRadar => "unknown_radar",
            Self::NonFinite => "non_finite",
            Self::RangeOutOfBounds => "range_out_of_bounds",
            Self::AzimuthOutOfBounds => "azimuth_out_of_bounds",
            Self::FlightLevelOutOfBounds => "flight_level_out_of_bounds",
            Self::BadTime => "bad_time",
            Self::BadFlags => "bad_flags",
            Self::BadIdentity => "bad_identity",
            Self::CorrectionOutOfBounds => "correction_out_of_bounds",
            Self::TimeBackwards => "time_backwards",
            Self::Duplicate => "duplicate",
            Self::TimeJump => "time_jump",
        }
    }
    pub fn index(self) -> usize {
        Self::ALL.iter().position(|&r| r == self).unwrap_or(0)
    }
}

/// Longest slant range accepted (≈ 540 NM, beyond any surveillance radar's coverage).
pub const MAX_SLANT_RANGE_M: f64 = 1_000_000.0;
/// Flight levels accepted: −15 FL .. FL 1500 in quarter-FL, the span of I048/090 that makes physical sense.
pub const MIN_FLIGHT_LEVEL_QFL: i16 = -60;
pub const MAX_FLIGHT_LEVEL_QFL: i16 = 6000;

impl Plot {
    /// Reported altitude in metres (pressure altitude from the flight level,
    /// taken as height above the ellipsoid, as the simulator's standard atmosphere has it),
    /// or `None` without a valid flight level.
    pub fn altitude_m(&self) -> Option<f64> {
        (self.flags & PlotFlags::FLIGHT_LEVEL_VALID != 0)
            .then(|| f64::from(self.flight_level_qfl) * 25.0 * FT_M)
    }

    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag != 0
    }

    /// The aircraft identification, trailing spaces removed, if the plot has one.
    pub fn callsign_text(&self) -> Option<&str> {
        self.has(PlotFlags::CALLSIGN_VALID)
            .then(|| std::str::from_utf8(&self.callsign).ok())
            .flatten()
            .map(|s| s.trim_end_matches(' '))
    }

    /// Validates one plot on its own (stateless checks). Ordering checks
    /// (time running backwards, duplicates) need the radar's history and are
    /// done by [`crate::check::PlotOrderCheck`]; a consumer runs both as one
    /// [`crate::check::PlotCheck`].
    pub fn validate(&self, radars: &RadarSet) -> Result<(), PlotRejection> {
        if !radars.contains(self.radar_id) {
            return Err(PlotRejection::UnknownRadar);
        }
        if !(self.slant_range_m.is_finite()
            && self.azimuth_rad.is_finite()
            && self.applied_correction_rad.is_finite()
            && self.applied_range_bias_m.is_finite()
            && self.applied_range_gain_ppm.is_finite())
        {
            return Err(PlotRejection::NonFinite);
        }
        if !(self.slant_range_m > 0.0 && self.slant_range_m <= MAX_SLANT_RANGE_M) {
            return Err(PlotRejection::RangeOutOfBounds);
        }
        if !(0.0..std::f64::consts::TAU).contains(&self.azimuth_rad) {
            return Err(PlotRejection::AzimuthOutOfBounds);
        }
        if self.has(PlotFlags::FLIGHT_LEVEL_VALID)
            && !(MIN_FLIGHT_LEVEL_QFL..=MAX_FLIGHT_LEVEL_QFL).contains(&self.flight_level_qfl)
        {
            return Err(PlotRejection::FlightLevelOutOfBounds);
        }
        if self.measured_utc_ns <= 0 {
            return Err(PlotRejection::BadTime);
        }
        let corrected = self.has(PlotFlags::CORRECTED_AT_SOURCE);
        if self.flags & !PlotFlags::ALL != 0
            || corrected != (self.correction_epoch != 0)
            || (!corrected
                && (self.applied_correction_rad != 0.0
                    || self.applied_range_bias_m != 0.0
                    || self.applied_range_gain_ppm != 0.0
                    || self.applied_time_bias_ns != 0))
            || self.has(PlotFlags::SIMULATED) != (self.truth_id != 0)
        {
            return Err(PlotRejection::BadFlags);
        }
        if (self.has(PlotFlags::MODE_S_VALID) && self.mode_s_address > 0x00FF_FFFF)
            || (self.has(PlotFlags::MODE_3A_VALID) && self.mode_3a > 0o7777)
            || (self.has(PlotFlags::CALLSIGN_VALID) && !is_valid_callsign(&self.callsign))
        {
            return Err(PlotRejection::BadIdentity);
        }
        if self.applied_correction_rad.abs() > MAX_AZIMUTH_CORRECTION_RAD
            || self.applied_range_bias_m.abs() > MAX_RANGE_BIAS_M
            || self.applied_range_gain_ppm.abs() > MAX_RANGE_GAIN_PPM
            || self.applied_time_bias_ns.unsigned_abs() > (MAX_TIME_BIAS_S * 1e9) as u64
        {
            return Err(PlotRejection::CorrectionOutOfBounds);
        }
        Ok(())
    }
}

/// Header of every plot batch (iceoryx2 user header of the plots service).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::PlotBatchHeader::v1")]
pub struct PlotBatchHeader {
    /// The radar's promise: every later batch holds only plots measured at or after this
    /// time (UTC ns). Consumers order plots of all radars behind these watermarks.
    pub watermark_utc_ns: i64,
    /// CLOCK_MONOTONIC ns when the batch was sent.
    pub published_mono_ns: u64,
    /// Per-radar batch counter, from 1.
    pub batch_sequence: u64,
    /// Plots this radar has published so far, this batch included.
    pub plots_published_total: u64,
    pub radar_id: RadarId,
    /// [`PlotBatchHeader::END_OF_STREAM`] etc.
    pub flags: u16,
    /// Number of plots in the slice (must equal the slice length).
    pub plot_count: u32,
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
const _: () = assert!(
    std::mem::size_of::<PlotBatchHeader>() == 40 && std::mem::align_of::<PlotBatchHeader>() == 8
);

impl PlotBatchHeader {
    /// The radar's source is exhausted: no more plots will come from it.
    pub const END_OF_STREAM: u16 = 1 << 0;

    pub fn is_end_of_stream(&self) -> bool {
        self.flags & Self::END_OF_STREAM != 0
    }

    /// Validates a header against the slice it came with.
    pub fn validate(&self, radars: &RadarSet, slice_len: usize) -> Result<(), PlotRejection> {
        if !radars.contains(self.radar_id) {
            return Err(PlotRejection::UnknownRadar);
        }
        if self.plot_count as usize != slice_len || self.flags & !Self::END_OF_STREAM != 0 {
            return Err(PlotRejection::BadFlags);
        }
        if self.watermark_utc_ns < 0 {
            return Err(PlotRejection::BadTime);
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A plot that passes every check; the check module's tests start from it too.
    pub(crate) fn good() -> Plot {
        Plot {
            measured_utc_ns: 1_700_000_000_000_000_000,
            sequence: 1,
            slant_range_m: 100_000.0,
            azimuth_rad: 1.0,
            radar_id: 1,
            flight_level_qfl: 1400,
            flags: PlotFlags::FLIGHT_LEVEL_VALID | PlotFlags::MODE_S_VALID,
            mode_s_address: 0x3C660C,
            ..Plot::default()
        }
    }

    #[test]
    fn a_good_plot_passes_and_each_defect_is_named() {
        let radars = RadarSet::new([1, 2]);
        assert_eq!(good().validate(&radars), Ok(()));
        type Defect = (fn(&mut Plot), PlotRejection);
        let cases: [Defect; 14] = [
            (
                |p| {
                    p.flags |= PlotFlags::CALLSIGN_VALID;
                    p.callsign = *b"ab12    ";
                },
                PlotRejection::BadIdentity,
            ),
            (|p| p.radar_id = 9, PlotRejection::UnknownRadar),
            (|p| p.slant_range_m = f64::NAN, PlotRejection::NonFinite),
            (|p| p.azimuth_rad = f64::INFINITY, PlotRejection::NonFinite),
            (|p| p.slant_range_m = -1.0, PlotRejection::RangeOutOfBounds),
            (|p| p.azimuth_rad = 7.0, PlotRejection::AzimuthOutOfBounds),
            (
                |p| p.flight_level_qfl = 9000,
                PlotRejection::FlightLevelOutOfBounds,
            ),
            (|p| p.measured_utc_ns = 0, PlotRejection::BadTime),
            (|p| p.flags |= 1 << 20, PlotRejection::BadFlags),
            (
                |p| p.mode_s_address = 0x1FF_FFFF,
                PlotRejection::BadIdentity,
            ),
            (|p| p.correction_epoch = 3, PlotRejection::BadFlags),
            (|p| p.applied_time_bias_ns = 5, PlotRejection::BadFlags),
            (
                |p| p.applied_range_gain_ppm = f64::NAN,
                PlotRejection::NonFinite,
            ),
            (
                |p| {
                    p.flags |= PlotFlags::CORRECTED_AT_SOURCE;
                    p.correction_epoch = 1;
                    p.applied_range_gain_ppm = 1e6;
                },
                PlotRejection::CorrectionOutOfBounds,
            ),
        ];
        for (mutate, want) in cases {
            let mut p = good();
            mutate(&mut p);
            assert_eq!(p.validate(&radars), Err(want), "{p:?}");
        }
    }

    #[test]
    fn altitude_follows_the_flight_level() {
        let p = good();
        assert!((p.altitude_m().unwrap() - 350.0 * 100.0 * FT_M).abs() < 1e-9);
        let mut q = p;
        q.flags = 0;
        assert_eq!(q.altitude_m(), None);
    }
}

/// A consumer's answer to a radar's first batch: "my subscriber is connected".
///
/// Why: iceoryx2 0.10 connects a subscriber to a publisher lazily (on its next
/// `receive`), and a sample sent into a full queue whose receiver has not
/// connected yet is discarded, back-pressure or not. So a publisher sends one
/// empty batch, waits for this answer from every expected consumer, and only
/// then streams at full speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("boresight::PlotsReady::v1")]
pub struct PlotsReady {
    /// Distinguishes consumers (random per process).
    pub consumer_id: u64,
    pub radar_id: RadarId,
    pub _reserved: [u8; 6],
}
// Wire layout: the Pod derive proves there is no padding; size and alignment are the contract.
const _: () =
    assert!(std::mem::size_of::<PlotsReady>() == 16 && std::mem::align_of::<PlotsReady>() == 8);
