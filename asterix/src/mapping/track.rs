//! [`Target`] (a fused system track of the integrator) → CAT062 system track record.
//!
//! | Target | CAT062 |
//! |---|---|
//! | (caller) SAC/SIC, service id | I062/010, I062/015 |
//! | (caller) time of track information | I062/070 (see [`time_of_day_from_utc_ns`](super::time_of_day_from_utc_ns) for `time_utc_ns`) |
//! | `x_m`, `y_m` unprojected from the system plane | I062/105 WGS-84 latitude / longitude (180/2²⁵ °) |
//! | `x_m`, `y_m` | I062/100 system-plane x / y (0.5 m) |
//! | `vx_mps`, `vy_mps` | I062/185 (0.25 m/s) |
//! | `track_id` mod 2¹⁶ | I062/040 track number ([`TRACK_NUMBER_MODULUS`]) |
//! | `status`, `radar_mask`, `recent_detections`, `newest_plot_truth_id` | I062/080 (below) |
//! | `altitude_m` back to flight level | I062/136 measured flight level (1/4 FL), when known and credible |
//! | `mode_s_address` | I062/380 subfield ADR, when known |
//! | `mode_3a` (newest plot's code) | I062/060 Mode 3/A, when known |
//! | `callsign` | I062/245 target identification, STI 0 (downlinked), when known |
//! | `started_utc_ns`, `last_psr_utc_ns`, `last_ssr_utc_ns`, `last_mode_s_utc_ns` | I062/290 TRK, PSR, SSR, MDS ages (time of track − time, 1/4 s, at most 63.75 s), each when known |
//! | `measured_*` (the newest plot as the radar reported it) | I062/340 SID, POS, MDC, MDA, TYP (below) |
//!
//! I062/340 measured information is the newest plot's: SID its SAC/SIC as received, POS its
//! slant range and azimuth before any correction (1/256 NM, 360/2¹⁶ °; left out beyond
//! 256 NM), MDC its flight level (V = 0, G = 0), MDA its Mode 3/A code (V, G, L = 0), TYP its
//! detection type (1 PSR, 2 SSR, 3 SSR + PSR, 5 Mode S roll-call, 7 roll-call + PSR; left out
//! when unknown) with SIM for simulated plots. HEIGHT is never sent (no 3-D radar feeds
//! boresight). Each subfield only when the plot had it; the item only when one is there.
//!
//! I062/080 track status says which sensors and kinds of detection contributed: MON
//! (mono-sensor track) is set when at most one radar contributed within the track's scan
//! period (`radar_mask`; the standard's meaning: 1 = monosensor, 0 = multisensor); the third
//! extension's PSR, SSR and MDS ("age of the last update higher than threshold") are set for
//! each kind of detection that did not update the track within that period
//! (`recent_detections`), ADS always (boresight fuses no ADS-B), CST, SUC and AAC never.
//! CNF (tentative) is set for [`TargetStatus::Tentative`], clear for confirmed and deleted; a
//! [`TargetStatus::Deleted`] update also sets TSE (last message for this track) in the first
//! extension, SIM there when the track is made of simulated plots. The second extension
//! (AMA, Mode 4/5, military) is all clear. SRC (source of calculated altitude) is 0 (no
//! source): boresight sends no calculated altitude (I062/130, I062/135), only the measured
//! flight level. Which radar sent the newest plot is I062/340 SID.
//!
//! I062/060 Mode 3/A carries the track's newest plot's code (V = 0, G = 0, CH = 0).

use super::plot::callsign_icao;
use super::MappingError;
use crate::cat062::{
    AircraftDerivedData, MeasuredInformation, MeasuredMode3A, MeasuredModeC, MeasuredReportType,
    TargetIdentification, TrackMode3A, TrackPosition, TrackStatus, TrackVelocity, UpdateAges,
    WgsPosition,
};
use crate::{Cat062Record, MeasuredPolar, SacSic, TimeOfDay, FT_M};
use boresight_geo::{PlaneXy, Stereographic};
use boresight_wire::{Target, TargetStatus};

/// I062/040 carries 16 bits: the track number is `track_id % TRACK_NUMBER_MODULUS`, so
/// track numbers repeat after 65 536 tracks (a receiver tells tracks apart by number while
/// they are alive, as with any CAT062 source).
pub const TRACK_NUMBER_MODULUS: u64 = 1 << 16;

/// The credible span of I062/136 (−15 FL to FL 1500), in 1/4 FL.
const MEASURED_FL_QFL: std::ops::RangeInclusive<f64> = -60.0..=6000.0;

/// The target as a CAT062 record of system `sac`/`sic`, service `service_id` (I062/015), at
/// `time_of_track` (I062/070), with the WGS-84 position unprojected from the system
/// `plane`. See the module documentation for each item.
///
/// Errors: a status that is not a [`TargetStatus`], a position outside the ±4194 km of
/// I062/100 or a velocity outside the ±8192 m/s of I062/185 (or not finite).
pub fn cat062_from_target(
    target: &Target,
    sac: u8,
    sic: u8,
    service_id: u8,
    plane: &Stereographic,
    time_of_track: TimeOfDay,
) -> Result<Cat062Record, MappingError> {
    let status = target.status().ok_or(MappingError::NotRepresentable {
        what: "status",
        value: f64::from(target.status),
        valid: "1 tentative, 2 confirmed, 3 deleted",
    })?;
    let cartesian =
        TrackPosition::from_m(target.x_m, target.y_m).ok_or(MappingError::NotRepresentable {
            what: "x_m/y_m",
            value: target.x_m.abs().max(target.y_m.abs()),
            valid: "finite, within ±4194 km",
        })?;
    let velocity = TrackVelocity::from_mps(target.vx_mps, target.vy_mps).ok_or(
        MappingError::NotRepresentable {
            what: "vx_mps/vy_mps",
            value: target.vx_mps.abs().max(target.vy_mps.abs()),
            valid: "finite, within ±8192 m/s",
        },
    )?;
    let g = plane.unproject(
        &PlaneXy {
            x_m: target.x_m,
            y_m: target.y_m,
        },
        0.0,
    );
    let wgs84 =
        WgsPosition::from_deg(g.lat_deg(), g.lon_deg()).ok_or(MappingError::NotRepresentable {
            what: "latitude/longitude",
            value: g.lat_deg(),
            valid: "finite",
        })?;

    let sim = target.newest_plot_truth_id != 0;
    let deleted = status == TargetStatus::Deleted;
    // Third extension: a kind of detection that did not update the track within its scan
    // period is "age higher than threshold" (PSR, SSR, MDS); boresight fuses no ADS-B, so
    // ADS is always set. CST, SUC, AAC clear.
    let stale = |bit: u8| target.recent_detections & bit == 0;
    let extensions = vec![
        u8::from(sim) << 6 | u8::from(deleted) << 5,
        0,
        u8::from(stale(Target::RECENT_PSR)) << 5
            | u8::from(stale(Target::RECENT_SSR)) << 4
            | u8::from(stale(Target::RECENT_MODE_S)) << 3
            | 1 << 2,
    ];
    // MON = 1: a mono-sensor track (one radar over the last scan), 0: multi-sensor.
    let track_status = TrackStatus {
        mon: target.radar_mask.count_ones() <= 1,
        spi: false,
        mrh: false,
        src: 0,
        cnf: status == TargetStatus::Tentative,
        extensions,
    };
    // Target.altitude_m comes from the plots' flight levels (1/4 FL = 25 ft): back to them.
    let measured_flight_level = Some((target.altitude_m / (25.0 * FT_M)).round())
        .filter(|q| MEASURED_FL_QFL.contains(q))
        .map(|q| q as i16);
    let aircraft_derived = (target.mode_s_address != 0 && target.mode_s_address <= 0x00FF_FFFF)
        .then(|| AircraftDerivedData {
            adr: Some(target.mode_s_address),
            ..AircraftDerivedData::default()
        });
    Ok(Cat062Record {
        data_source: Some(SacSic::new(sac, sic)),
        service_id: Some(service_id),
        time_of_track: Some(time_of_track),
        wgs84: Some(wgs84),
        cartesian: Some(cartesian),
        velocity: Some(velocity),
        track_number: Some((target.track_id % TRACK_NUMBER_MODULUS) as u16),
        track_status: Some(track_status),
        measured_flight_level,
        aircraft_derived,
        // I062/060: V = 0 (code validated), G = 0, CH = 0 (no change seen: the track keeps
        // the newest plot's code).
        mode_3a: target.mode_3a_code().map(|code| TrackMode3A {
            v: false,
            g: false,
            ch: false,
            code,
        }),
        target_id: target_callsign(target),
        update_ages: update_ages(target),
        measured_information: measured_information(target),
        ..Cat062Record::default()
    })
}

/// I062/245 from the target's callsign (STI 0: downlinked by the transponder, I048/240).
fn target_callsign(target: &Target) -> Option<TargetIdentification> {
    (target.callsign != [0; 8])
        .then(|| callsign_icao(&target.callsign))
        .flatten()
        .map(|callsign| TargetIdentification { sti: 0, callsign })
}

/// I062/290: each age from the time of track (`time_utc_ns`), when the time is known.
fn update_ages(target: &Target) -> Option<UpdateAges> {
    let age = |t_utc_ns: i64| {
        (t_utc_ns != 0)
            .then(|| {
                // A plot newer than the state (never, but input is input) is age 0.
                let age_ns = target.time_utc_ns.saturating_sub(t_utc_ns).max(0);
                UpdateAges::age8(age_ns as f64 * 1e-9)
            })
            .flatten()
    };
    let ages = UpdateAges {
        trk: age(target.started_utc_ns),
        psr: age(target.last_psr_utc_ns),
        ssr: age(target.last_ssr_utc_ns),
        mds: age(target.last_mode_s_utc_ns),
        ..UpdateAges::default()
    };
    (ages != UpdateAges::default()).then_some(ages)
}

/// I062/340 from the newest plot's report (see the module documentation).
fn measured_information(target: &Target) -> Option<MeasuredInformation> {
    let f = target.measured_flags;
    let sid = (f & Target::MEASURED_DATA_SOURCE != 0).then(|| {
        let [sac, sic] = target.measured_data_source.to_be_bytes();
        SacSic::new(sac, sic)
    });
    let pos = (f & Target::MEASURED_POSITION != 0)
        .then(|| MeasuredPolar::from_si(target.measured_slant_range_m, target.measured_azimuth_rad))
        .flatten();
    let mdc = (f & Target::MEASURED_FLIGHT_LEVEL != 0
        && (-8192..=8191).contains(&target.measured_flight_level_qfl))
    .then_some(MeasuredModeC {
        v: false,
        g: false,
        quarter_fl: target.measured_flight_level_qfl,
    });
    let mda = (target.measured_mode_3a & Target::MODE_3A_PRESENT != 0).then_some(MeasuredMode3A {
        v: false,
        g: false,
        l: false,
        code: target.measured_mode_3a & 0x0FFF,
    });
    let typ = match f & Target::MEASURED_TYP_MASK {
        0 => None,
        typ => Some(MeasuredReportType {
            typ,
            sim: f & Target::MEASURED_SIMULATED != 0,
            rab: false,
            tst: false,
        }),
    };
    let m = MeasuredInformation {
        sid,
        pos,
        height: None,
        mdc,
        mda,
        typ,
    };
    (m != MeasuredInformation::default()).then_some(m)
}
