//! CAT048 target report ⇄ [`Plot`].
//!
//! | CAT048 | Plot |
//! |---|---|
//! | I048/010 SAC/SIC | required; selects the radar (the caller gives `radar_id`) |
//! | I048/140 time of day | `measured_utc_ns` (through a [`TimeOfDayResolver`] or given) |
//! | I048/020 TYP | `PSR` / `SSR` flags; TYP 0 (no detection) is rejected |
//! | I048/040 ρ, θ | `slant_range_m`, `azimuth_rad` (required) |
//! | I048/070 Mode 3/A | `mode_3a` + `MODE_3A_VALID` when V and G are clear |
//! | I048/090 flight level | `flight_level_qfl` + `FLIGHT_LEVEL_VALID` when V and G are clear and the level is credible (−15 FL to FL 1500) |
//! | I048/220 aircraft address | `mode_s_address` + `MODE_S_VALID` |
//! | I048/161 track number | `track_number` + `TRACK_NUMBER_VALID` |
//! | I048/240 aircraft identification | `callsign` (ASCII) + `CALLSIGN_VALID`, when every character is in the ICAO set |
//! | I048/010 SAC/SIC (again) | `data_source` (SAC × 256 + SIC) + `DATA_SOURCE_VALID` |
//!
//! Everything else in the record is not part of the wire contract and is ignored. What the
//! wire has and CAT048 has not (the simulator's truth id, a correction applied at the
//! source, the publish time) is not sent: a plot that went through CAT048 is a plain
//! measurement again.

use super::{time_of_day_from_utc_ns, MappingError};
use crate::cat048::{FlightLevel, Mode3A, ReportDescriptor};
use crate::{Callsign, Cat048Record, MeasuredPolar, SacSic, TimeOfDayResolver};
use boresight_wire::plot::{is_valid_callsign, MAX_FLIGHT_LEVEL_QFL, MIN_FLIGHT_LEVEL_QFL};
use boresight_wire::{Plot, PlotFlags, RadarId, RadarSet};

/// The checks that do not need the time, and the time of day to resolve.
fn checked(rec: &Cat048Record) -> Result<crate::TimeOfDay, MappingError> {
    rec.data_source.ok_or(MappingError::MissingDataSource)?;
    rec.polar.ok_or(MappingError::MissingPosition)?;
    if rec.report_descriptor.as_ref().is_some_and(|d| d.typ == 0) {
        return Err(MappingError::NoDetection);
    }
    let tod = rec.time_of_day.ok_or(MappingError::MissingTime)?;
    if !tod.is_valid() {
        return Err(MappingError::Time(crate::TimeError::InvalidTimeOfDay {
            raw: tod.0,
        }));
    }
    Ok(tod)
}

/// The CAT048 record as a [`Plot`] of radar `radar_id`, with its time of day resolved to UTC
/// by `clock` (which follows the radar's data across midnight) and sequence number
/// `sequence`.
///
/// Rejected (with the reason): no I048/010, no I048/040, no I048/140, a time of day of 24 h or
/// more, I048/020 TYP 0 (no detection), and a plot that fails
/// [`Plot::validate`] (e.g. ρ = 0). A rejected record leaves `clock` as it was.
///
/// Flight level and Mode 3/A count as known only when their V (not validated) and G
/// (garbled) bits are clear; the L bit of Mode 3/A (code smoothed from the track) does not
/// make the code invalid. I048/020 TYP 1 is PSR; 2, 4, 5 are SSR / Mode S; 3, 6, 7 are both.
pub fn plot_from_cat048(
    rec: &Cat048Record,
    radar_id: RadarId,
    clock: &mut TimeOfDayResolver,
    sequence: u64,
) -> Result<Plot, MappingError> {
    let tod = checked(rec)?;
    // The resolver is a small Copy value: resolve on a copy and keep it only on success.
    let mut trial = *clock;
    let t = trial.resolve(tod)?;
    let plot = build(rec, radar_id, t, sequence)?;
    *clock = trial;
    Ok(plot)
}

/// [`plot_from_cat048`] with the measurement time given (UTC ns) instead of resolved from
/// I048/140 (which must still be present and valid).
pub fn plot_from_cat048_at(
    rec: &Cat048Record,
    radar_id: RadarId,
    measured_utc_ns: i64,
    sequence: u64,
) -> Result<Plot, MappingError> {
    checked(rec)?;
    build(rec, radar_id, measured_utc_ns, sequence)
}

fn build(
    rec: &Cat048Record,
    radar_id: RadarId,
    measured_utc_ns: i64,
    sequence: u64,
) -> Result<Plot, MappingError> {
    let polar = rec.polar.ok_or(MappingError::MissingPosition)?;
    let mut plot = Plot {
        measured_utc_ns,
        sequence,
        slant_range_m: polar.rho_m(),
        azimuth_rad: polar.theta_rad(),
        radar_id,
        ..Plot::default()
    };
    if let Some(d) = rec.data_source {
        plot.data_source = u16::from(d.sac) << 8 | u16::from(d.sic);
        plot.flags |= PlotFlags::DATA_SOURCE_VALID;
    }
    // A callsign with a code outside the ICAO set (damaged or a foreign encoder) is dropped;
    // the plot keeps everything else.
    if let Some(c) = rec.aircraft_id.and_then(|c| callsign_ascii(&c)) {
        plot.callsign = c;
        plot.flags |= PlotFlags::CALLSIGN_VALID;
    }
    if let Some(d) = &rec.report_descriptor {
        plot.flags |= match d.typ {
            1 => PlotFlags::PSR,
            2 | 4 | 5 => PlotFlags::SSR,
            _ => PlotFlags::SSR | PlotFlags::PSR,
        };
    }
    if let Some(m) = rec.mode_3a.filter(|m| !m.v && !m.g) {
        plot.mode_3a = m.code;
        plot.flags |= PlotFlags::MODE_3A_VALID;
    }
    // A flight level outside the wire's physical span (−15 FL to FL 1500) is not credible:
    // the plot keeps its position and loses only the flight level.
    let credible = MIN_FLIGHT_LEVEL_QFL..=MAX_FLIGHT_LEVEL_QFL;
    if let Some(f) = rec
        .flight_level
        .filter(|f| !f.v && !f.g && credible.contains(&f.quarter_fl))
    {
        plot.flight_level_qfl = f.quarter_fl;
        plot.flags |= PlotFlags::FLIGHT_LEVEL_VALID;
    }
    if let Some(a) = rec.aircraft_address {
        plot.mode_s_address = a;
        plot.flags |= PlotFlags::MODE_S_VALID;
    }
    if let Some(n) = rec.track_number {
        plot.track_number = n;
        plot.flags |= PlotFlags::TRACK_NUMBER_VALID;
    }
    plot.validate(&RadarSet::new([radar_id]))
        .map_err(MappingError::InvalidPlot)?;
    Ok(plot)
}

/// The 6-bit ICAO characters as ASCII, if every one is in the set (A–Z, 0–9, space).
pub(crate) fn callsign_ascii(c: &Callsign) -> Option<[u8; 8]> {
    let text = c.text();
    let bytes: [u8; 8] = text.as_bytes().try_into().ok()?;
    is_valid_callsign(&bytes).then_some(bytes)
}

/// ASCII (as [`Plot::callsign`] and [`boresight_wire::Target::callsign`] hold it) as 6-bit
/// ICAO characters; `None` for a character outside the set.
pub(crate) fn callsign_icao(ascii: &[u8; 8]) -> Option<Callsign> {
    if !is_valid_callsign(ascii) {
        return None;
    }
    Callsign::from_text(std::str::from_utf8(ascii).ok()?).ok()
}

fn not_representable(what: &'static str, value: f64, valid: &'static str) -> MappingError {
    MappingError::NotRepresentable { what, value, valid }
}

/// The [`Plot`] as a CAT048 target report of radar `sac`/`sic`, the inverse of
/// [`plot_from_cat048`] to the LSB: ρ to 1/256 NM, θ to 360/2¹⁶ °, time to 1/128 s (each
/// rounded to the nearest value), the other items exact.
///
/// Items: I048/010, I048/140, I048/020 (TYP 1 PSR, 2 SSR, 3 SSR + PSR, 5 or 7 when a Mode S
/// address is known; SIM set for simulated plots; absent when the plot claims neither PSR
/// nor SSR, so the round trip keeps that), I048/040, I048/070 (V, G, L clear), I048/090 (V,
/// G clear) and I048/220 / I048/161 / I048/240 when the plot has them. I048/010 is `sac`/`sic`
/// (not the plot's `data_source`: the caller sends as its radar).
///
/// Errors: a slant range outside [0, 256 NM), a non-finite azimuth, a flight level outside
/// the 14 bits of I048/090, a Mode 3/A code above 7777 octal, a Mode S address above 24 bits,
/// a track number above 12 bits, a callsign outside A–Z, 0–9 and space.
pub fn cat048_from_plot(plot: &Plot, sac: u8, sic: u8) -> Result<Cat048Record, MappingError> {
    let polar = MeasuredPolar::from_si(plot.slant_range_m, plot.azimuth_rad).ok_or_else(|| {
        if plot.azimuth_rad.is_finite() {
            not_representable("slant_range_m", plot.slant_range_m, "0 to 256 NM")
        } else {
            not_representable("azimuth_rad", plot.azimuth_rad, "finite")
        }
    })?;
    let psr = plot.has(PlotFlags::PSR);
    let ssr = plot.has(PlotFlags::SSR);
    let mode_s = plot.has(PlotFlags::MODE_S_VALID);
    let typ = match (psr, ssr, mode_s) {
        (false, false, _) => None,
        (true, false, _) => Some(1),
        (false, true, false) => Some(2),
        (true, true, false) => Some(3),
        (false, true, true) => Some(5),
        (true, true, true) => Some(7),
    };
    let mut rec = Cat048Record {
        data_source: Some(SacSic::new(sac, sic)),
        time_of_day: Some(time_of_day_from_utc_ns(plot.measured_utc_ns)),
        report_descriptor: typ.map(|typ| ReportDescriptor {
            typ,
            sim: plot.has(PlotFlags::SIMULATED),
            ..ReportDescriptor::default()
        }),
        polar: Some(polar),
        ..Cat048Record::default()
    };
    if plot.has(PlotFlags::MODE_3A_VALID) {
        if plot.mode_3a > 0o7777 {
            return Err(not_representable(
                "mode_3a",
                f64::from(plot.mode_3a),
                "12 bits",
            ));
        }
        rec.mode_3a = Some(Mode3A {
            code: plot.mode_3a,
            ..Mode3A::default()
        });
    }
    if plot.has(PlotFlags::FLIGHT_LEVEL_VALID) {
        if !(-8192..=8191).contains(&plot.flight_level_qfl) {
            return Err(not_representable(
                "flight_level_qfl",
                f64::from(plot.flight_level_qfl),
                "14-bit two's complement, -2048 to 2047.75 FL",
            ));
        }
        rec.flight_level = Some(FlightLevel {
            v: false,
            g: false,
            quarter_fl: plot.flight_level_qfl,
        });
    }
    if mode_s {
        if plot.mode_s_address > 0x00FF_FFFF {
            return Err(not_representable(
                "mode_s_address",
                f64::from(plot.mode_s_address),
                "24 bits",
            ));
        }
        rec.aircraft_address = Some(plot.mode_s_address);
    }
    if plot.has(PlotFlags::TRACK_NUMBER_VALID) {
        if plot.track_number > 0x0FFF {
            return Err(not_representable(
                "track_number",
                f64::from(plot.track_number),
                "12 bits",
            ));
        }
        rec.track_number = Some(plot.track_number);
    }
    if plot.has(PlotFlags::CALLSIGN_VALID) {
        rec.aircraft_id = Some(callsign_icao(&plot.callsign).ok_or(not_representable(
            "callsign",
            0.0,
            "A-Z, 0-9 and space",
        ))?);
    }
    Ok(rec)
}
