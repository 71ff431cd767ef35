//! Between the codec's records and boresight's wire types (`boresight-wire`): CAT048 target
//! reports ⇄ [`Plot`](boresight_wire::Plot), CAT034 north markers and sector crossings for a
//! radar's watermarks, and [`Target`](boresight_wire::Target) → CAT062 system tracks.
//!
//! The codec itself ([`crate::cat048`] etc.) knows nothing of boresight; this module is the
//! one place where ASTERIX items meet the wire contract, so each choice (which bits make a
//! flight level valid, how a track status maps, which items are left out) is written down
//! once, here, with its reason.
//!
//! Times: ASTERIX carries a time of day (1/128 s); the wire carries UTC nanoseconds.
//! [`time_of_day_from_utc_ns`] rounds to the nearest LSB (±3.9 ms), and a
//! [`TimeOfDayResolver`](crate::TimeOfDayResolver) turns times of day back into UTC across
//! midnight. Rounding is monotonic, so a watermark that precedes a plot still precedes it
//! after both went through ASTERIX.

mod clock;
mod plot;
mod service;
mod track;

pub use clock::time_of_day_from_utc_ns;
pub use plot::{cat048_from_plot, plot_from_cat048, plot_from_cat048_at};
pub use service::{
    cat034_north_marker, cat034_sector_crossing, cat034_sector_message, sector_number,
    ServiceMessage,
};
pub use track::{cat062_from_target, TRACK_NUMBER_MODULUS};

use crate::TimeError;
use boresight_wire::PlotRejection;

/// Why a record could not become a wire type, or a wire type an ASTERIX record.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MappingError {
    /// The record has no I048/010 data source identifier: its radar is unknown.
    #[error("CAT048 record without I048/010 (data source)")]
    MissingDataSource,
    /// The record has no I048/040 measured position: there is nothing to measure with.
    #[error("CAT048 record without I048/040 (measured polar position)")]
    MissingPosition,
    /// The record has no I048/140 time of day.
    #[error("CAT048 record without I048/140 (time of day)")]
    MissingTime,
    /// I048/020 TYP = 0, "no detection": a track-only report (coasted, predicted position),
    /// not a measurement, so it must not reach the calibrator or the fusion as a plot.
    #[error("I048/020 TYP 0: no detection in this report (track only)")]
    NoDetection,
    /// The time of day is not a valid time (24 h or more), or out of range.
    #[error("time of day: {0}")]
    Time(#[from] TimeError),
    /// The plot built from the record fails the wire contract's own check
    /// ([`Plot::validate`](boresight_wire::Plot::validate)), e.g. a zero range.
    #[error("plot from the record is invalid: {0}")]
    InvalidPlot(PlotRejection),
    /// A value that the ASTERIX field cannot carry (too large, negative, not finite).
    #[error("{what} = {value} cannot be encoded ({valid})")]
    NotRepresentable {
        what: &'static str,
        value: f64,
        valid: &'static str,
    },
}

impl MappingError {
    /// A short, stable name of the reason, for counters and logs.
    pub fn kind(&self) -> &'static str {
        match self {
            MappingError::MissingDataSource => "missing_i048_010",
            MappingError::MissingPosition => "missing_i048_040",
            MappingError::MissingTime => "missing_i048_140",
            MappingError::NoDetection => "no_detection",
            MappingError::Time(TimeError::InvalidTimeOfDay { .. }) => "invalid_time_of_day",
            MappingError::Time(TimeError::OutOfRange) => "time_out_of_range",
            MappingError::InvalidPlot(r) => r.name(),
            MappingError::NotRepresentable { .. } => "not_representable",
        }
    }
}
