//! CAT034 north markers and sector crossings: how a radar tells that its antenna swept past
//! an azimuth at a time. A consumer takes such a message as the radar's watermark (nothing
//! older than its time is still to come from the sector behind the antenna).

use crate::cat034::message_type;
use crate::{Cat034Record, SacSic, TimeOfDay};
use std::f64::consts::TAU;

/// A north marker or a sector crossing, as read from a CAT034 record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServiceMessage {
    /// I034/000 = 1: the antenna passed north.
    NorthMarker,
    /// I034/000 = 2: the antenna passed the sector boundary at this azimuth (I034/020,
    /// 360/2⁸ °; `None` when the record has no I034/020).
    SectorCrossing { sector_azimuth_rad: Option<f64> },
}

impl ServiceMessage {
    /// The message a CAT034 record carries, if it is a north marker or a sector crossing
    /// (other message types, such as jamming strobes, say nothing about the antenna's
    /// position in time).
    pub fn of(rec: &Cat034Record) -> Option<Self> {
        match rec.message_type? {
            message_type::NORTH_MARKER => Some(ServiceMessage::NorthMarker),
            message_type::SECTOR_CROSSING => Some(ServiceMessage::SectorCrossing {
                sector_azimuth_rad: rec.sector_azimuth_rad(),
            }),
            _ => None,
        }
    }
}

/// I034/020 sector number (360/2⁸ °) nearest to an azimuth (wraps; NaN gives 0).
pub fn sector_number(azimuth_rad: f64) -> u8 {
    if !azimuth_rad.is_finite() {
        return 0;
    }
    ((azimuth_rad.rem_euclid(TAU) / TAU * 256.0).round() as u32 % 256) as u8
}

/// A north marker of radar `sac`/`sic` at `time_of_day` (I034/010, 000, 030).
pub fn cat034_north_marker(sac: u8, sic: u8, time_of_day: TimeOfDay) -> Cat034Record {
    Cat034Record {
        data_source: Some(SacSic::new(sac, sic)),
        message_type: Some(message_type::NORTH_MARKER),
        time_of_day: Some(time_of_day),
        ..Cat034Record::default()
    }
}

/// A sector crossing of radar `sac`/`sic`: the antenna passed `sector_azimuth_rad` at
/// `time_of_day` (I034/010, 000, 030, 020; the azimuth rounded to 360/2⁸ °).
pub fn cat034_sector_crossing(
    sac: u8,
    sic: u8,
    time_of_day: TimeOfDay,
    sector_azimuth_rad: f64,
) -> Cat034Record {
    Cat034Record {
        data_source: Some(SacSic::new(sac, sic)),
        message_type: Some(message_type::SECTOR_CROSSING),
        time_of_day: Some(time_of_day),
        sector_number: Some(sector_number(sector_azimuth_rad)),
        ..Cat034Record::default()
    }
}

/// The message for a sector boundary at `azimuth_rad`: a north marker when the boundary is
/// north (sector number 0), a sector crossing otherwise, as radars send them.
pub fn cat034_sector_message(
    sac: u8,
    sic: u8,
    time_of_day: TimeOfDay,
    azimuth_rad: f64,
) -> Cat034Record {
    if sector_number(azimuth_rad) == 0 {
        cat034_north_marker(sac, sic, time_of_day)
    } else {
        cat034_sector_crossing(sac, sic, time_of_day, azimuth_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sector_numbers_round_and_wrap() {
        assert_eq!(sector_number(0.0), 0);
        assert_eq!(sector_number(TAU / 32.0), 8);
        assert_eq!(sector_number(TAU - 1e-9), 0);
        assert_eq!(sector_number(-TAU / 4.0), 192);
        assert_eq!(sector_number(f64::NAN), 0);
    }

    #[test]
    fn north_at_zero_and_crossings_elsewhere() {
        let t = TimeOfDay(1000);
        let n = cat034_sector_message(1, 2, t, 1e-4);
        assert_eq!(ServiceMessage::of(&n), Some(ServiceMessage::NorthMarker));
        let s = cat034_sector_message(1, 2, t, TAU / 4.0);
        assert_eq!(s.sector_number, Some(64));
        assert_eq!(
            ServiceMessage::of(&s),
            Some(ServiceMessage::SectorCrossing {
                sector_azimuth_rad: Some(TAU / 4.0)
            })
        );
        let other = Cat034Record {
            message_type: Some(message_type::SOLAR_STORM),
            ..n
        };
        assert_eq!(ServiceMessage::of(&other), None);
    }
}
