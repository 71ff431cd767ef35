//! CAT062, system track data (edition 1.21 layout).
//!
//! UAP: 010, spare, 015, 070, 105, 100, 185 | 210, 060, 245, 380, 040, 080, 290 |
//! 200, 295, 136, 130, 135, 220, 390 | 270, 300, 110, 120, 510, 500, 340 |
//! spare × 5, RE, SP.
//! Typed: 010, 015, 070, 105, 100, 185, 060, 245, 380 (common subfields), 040, 080, 290,
//! 136, 130, 135, 220, 340, RE, SP. The others are skipped by their structure and kept as
//! [`RawItem`]s (I062/380 subfields without typed fields as [`RawSubfield`]s).

use crate::codec::{
    be_uint, check_i, check_u, frns, put_opt, put_uint, read_explicit, read_extents, read_fspec,
    sign_extend, write_explicit, write_extents, write_fspec, Format, Reader,
};
use crate::common::{
    octal_code, Callsign, RawItem, RawSubfield, SacSic, TimeOfDay, DEG_RAD, FT_M, KT_MPS, NM_M,
};
use crate::error::{DecodeError, EncodeError};
use crate::uap::{Slot, Uap};
use std::f64::consts::TAU;

/// Category number.
pub const CATEGORY: u8 = 62;

const LATLON25_DEG: f64 = 180.0 / 33_554_432.0;

/// I062/105 calculated position in WGS-84 co-ordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct WgsPosition {
    /// Latitude, 180/2²⁵ ° (signed).
    pub lat: i32,
    /// Longitude, 180/2²⁵ ° (signed).
    pub lon: i32,
}

impl WgsPosition {
    /// Latitude in degrees.
    pub fn lat_deg(&self) -> f64 {
        f64::from(self.lat) * LATLON25_DEG
    }
    /// Longitude in degrees.
    pub fn lon_deg(&self) -> f64 {
        f64::from(self.lon) * LATLON25_DEG
    }
    /// Latitude in radians.
    pub fn lat_rad(&self) -> f64 {
        self.lat_deg() * DEG_RAD
    }
    /// Longitude in radians.
    pub fn lon_rad(&self) -> f64 {
        self.lon_deg() * DEG_RAD
    }
    /// Nearest raw values; `None` for NaN or values outside ±180°.
    pub fn from_deg(lat_deg: f64, lon_deg: f64) -> Option<Self> {
        let lat = (lat_deg / LATLON25_DEG).round();
        let lon = (lon_deg / LATLON25_DEG).round();
        let r = f64::from(i32::MIN)..=f64::from(i32::MAX);
        if !r.contains(&lat) || !r.contains(&lon) {
            return None;
        }
        Some(WgsPosition {
            lat: lat as i32,
            lon: lon as i32,
        })
    }
}

/// I062/100 calculated track position in the system plane (Cartesian).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TrackPosition {
    /// X (east), 0.5 m, 24-bit two's complement.
    pub x: i32,
    /// Y (north), 0.5 m, 24-bit two's complement.
    pub y: i32,
}

impl TrackPosition {
    /// X in metres.
    pub fn x_m(&self) -> f64 {
        f64::from(self.x) * 0.5
    }
    /// Y in metres.
    pub fn y_m(&self) -> f64 {
        f64::from(self.y) * 0.5
    }
    /// Nearest raw values; `None` outside ±4194 km or NaN.
    pub fn from_m(x_m: f64, y_m: f64) -> Option<Self> {
        let (x, y) = ((x_m * 2.0).round(), (y_m * 2.0).round());
        let r = -8_388_608.0..=8_388_607.0;
        if !r.contains(&x) || !r.contains(&y) {
            return None;
        }
        Some(TrackPosition {
            x: x as i32,
            y: y as i32,
        })
    }
}

/// I062/185 calculated track velocity (Cartesian).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TrackVelocity {
    /// Vx (east), 0.25 m/s (signed).
    pub vx: i16,
    /// Vy (north), 0.25 m/s (signed).
    pub vy: i16,
}

impl TrackVelocity {
    /// Vx in m/s.
    pub fn vx_mps(&self) -> f64 {
        f64::from(self.vx) * 0.25
    }
    /// Vy in m/s.
    pub fn vy_mps(&self) -> f64 {
        f64::from(self.vy) * 0.25
    }
    /// Nearest raw values; `None` outside ±8192 m/s or NaN.
    pub fn from_mps(vx_mps: f64, vy_mps: f64) -> Option<Self> {
        let (x, y) = ((vx_mps * 4.0).round(), (vy_mps * 4.0).round());
        let r = -32768.0..=32767.0;
        if !r.contains(&x) || !r.contains(&y) {
            return None;
        }
        Some(TrackVelocity {
            vx: x as i16,
            vy: y as i16,
        })
    }
}

/// I062/060 track Mode 3/A code. (Editions before 1.19 leave V and G spare, i.e. zero.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TrackMode3A {
    /// Code not validated.
    pub v: bool,
    /// Garbled code.
    pub g: bool,
    /// Change in Mode 3/A.
    pub ch: bool,
    /// 12-bit code (its octal digits are the squawk).
    pub code: u16,
}

impl TrackMode3A {
    /// The squawk as four octal digits.
    pub fn code_octal(&self) -> String {
        octal_code(self.code)
    }
}

/// I062/245 target identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TargetIdentification {
    /// Source of the identification (2 bits): 0 downlinked, 1 not downlinked, 2 from flight
    /// plan, 3 reserved.
    pub sti: u8,
    /// Characters, ICAO 6-bit set.
    pub callsign: Callsign,
}

/// I062/380 IAS subfield: indicated airspeed or Mach number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct AirSpeed {
    /// Set: Mach (LSB 0.001); clear: IAS (LSB 2⁻¹⁴ NM/s).
    pub im: bool,
    /// 15-bit value.
    pub value: u16,
}

impl AirSpeed {
    /// Indicated airspeed in m/s (when not a Mach number).
    pub fn ias_mps(&self) -> Option<f64> {
        (!self.im).then(|| f64::from(self.value) / 16384.0 * NM_M)
    }
    /// Mach number (when a Mach number).
    pub fn mach(&self) -> Option<f64> {
        self.im.then(|| f64::from(self.value) * 0.001)
    }
}

/// I062/380 SAL subfield: selected altitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SelectedAltitude {
    /// Source information provided.
    pub sas: bool,
    /// Source (2 bits).
    pub src: u8,
    /// Altitude, 25 ft, 13-bit two's complement.
    pub alt: i16,
}

impl SelectedAltitude {
    /// Altitude in metres.
    pub fn alt_m(&self) -> f64 {
        f64::from(self.alt) * 25.0 * FT_M
    }
}

/// I062/380 FSS subfield: final state selected altitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FinalSelectedAltitude {
    /// Manage vertical mode.
    pub mv: bool,
    /// Altitude hold.
    pub ah: bool,
    /// Approach mode.
    pub am: bool,
    /// Altitude, 25 ft, 13-bit two's complement.
    pub alt: i16,
}

impl FinalSelectedAltitude {
    /// Altitude in metres.
    pub fn alt_m(&self) -> f64 {
        f64::from(self.alt) * 25.0 * FT_M
    }
}

/// I062/380 TAR subfield: track angle rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TrackAngleRate {
    /// Turn indicator (2 bits).
    pub ti: u8,
    /// Rate of turn, 1/4 °/s, 7-bit two's complement (negative: left).
    pub rot: i8,
}

impl TrackAngleRate {
    /// Rate of turn in rad/s.
    pub fn rot_rad_per_s(&self) -> f64 {
        f64::from(self.rot) * 0.25 * DEG_RAD
    }
}

/// I062/380 aircraft derived data (compound item). The common subfields are typed; the
/// others (TIS, TID, COM, SAB, ACS, VUN, MET, EMC, POS, GAL, PUN, BDS) are kept as bytes.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct AircraftDerivedData {
    /// #1 ADR: target address (24 bits).
    pub adr: Option<u32>,
    /// #2 ID: target identification.
    pub id: Option<Callsign>,
    /// #3 MHG: magnetic heading, 360/2¹⁶ °.
    pub mhg: Option<u16>,
    /// #4 IAS: indicated airspeed / Mach.
    pub ias: Option<AirSpeed>,
    /// #5 TAS: true airspeed, kt.
    pub tas: Option<u16>,
    /// #6 SAL: selected altitude.
    pub sal: Option<SelectedAltitude>,
    /// #7 FSS: final state selected altitude.
    pub fss: Option<FinalSelectedAltitude>,
    /// #13 BVR: barometric vertical rate, 6.25 ft/min (signed).
    pub bvr: Option<i16>,
    /// #14 GVR: geometric vertical rate, 6.25 ft/min (signed).
    pub gvr: Option<i16>,
    /// #15 RAN: roll angle, 0.01 ° (signed).
    pub ran: Option<i16>,
    /// #16 TAR: track angle rate.
    pub tar: Option<TrackAngleRate>,
    /// #17 TAN: track angle, 360/2¹⁶ °.
    pub tan: Option<u16>,
    /// #18 GS: ground speed, 2⁻¹⁴ NM/s (signed).
    pub gs: Option<i16>,
    /// #26 IAR: indicated airspeed, kt.
    pub iar: Option<u16>,
    /// #27 MAC: Mach number, 0.008.
    pub mac: Option<u16>,
    /// #28 BPS: barometric pressure setting, 0.1 mb (12 bits, raw as on the wire).
    pub bps: Option<u16>,
    /// Subfields without typed fields, by index, in order.
    pub other: Vec<RawSubfield>,
}

const FT_PER_MIN_MPS: f64 = FT_M / 60.0;

impl AircraftDerivedData {
    /// Magnetic heading in radians.
    pub fn mhg_rad(&self) -> Option<f64> {
        self.mhg.map(|v| f64::from(v) * TAU / 65536.0)
    }
    /// True airspeed in m/s.
    pub fn tas_mps(&self) -> Option<f64> {
        self.tas.map(|v| f64::from(v) * KT_MPS)
    }
    /// Barometric vertical rate in m/s.
    pub fn bvr_mps(&self) -> Option<f64> {
        self.bvr.map(|v| f64::from(v) * 6.25 * FT_PER_MIN_MPS)
    }
    /// Geometric vertical rate in m/s.
    pub fn gvr_mps(&self) -> Option<f64> {
        self.gvr.map(|v| f64::from(v) * 6.25 * FT_PER_MIN_MPS)
    }
    /// Roll angle in radians.
    pub fn ran_rad(&self) -> Option<f64> {
        self.ran.map(|v| f64::from(v) * 0.01 * DEG_RAD)
    }
    /// Track angle in radians.
    pub fn tan_rad(&self) -> Option<f64> {
        self.tan.map(|v| f64::from(v) * TAU / 65536.0)
    }
    /// Ground speed in m/s.
    pub fn gs_mps(&self) -> Option<f64> {
        self.gs.map(|v| f64::from(v) / 16384.0 * NM_M)
    }
    /// Indicated airspeed (IAR) in m/s.
    pub fn iar_mps(&self) -> Option<f64> {
        self.iar.map(|v| f64::from(v) * KT_MPS)
    }
    /// Mach number (MAC).
    pub fn mach(&self) -> Option<f64> {
        self.mac.map(|v| f64::from(v) * 0.008)
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        const W: &str = "I062/380";
        let at = r.pos();
        let bits = read_fspec(r, 4, W)?;
        let mut d = AircraftDerivedData::default();
        for i in frns(bits) {
            let u16v =
                |r: &mut Reader<'_>| -> Result<u16, DecodeError> { Ok(r.uint(2, W)? as u16) };
            match i {
                1 => d.adr = Some(r.uint(3, W)? as u32),
                2 => d.id = Some(Callsign(r.uint(6, W)?)),
                3 => d.mhg = Some(u16v(r)?),
                4 => {
                    let v = u16v(r)?;
                    d.ias = Some(AirSpeed {
                        im: v & 0x8000 != 0,
                        value: v & 0x7FFF,
                    })
                }
                5 => d.tas = Some(u16v(r)?),
                6 => {
                    let v = u16v(r)?;
                    d.sal = Some(SelectedAltitude {
                        sas: v & 0x8000 != 0,
                        src: (v >> 13) as u8 & 0b11,
                        alt: sign_extend(u64::from(v & 0x1FFF), 13) as i16,
                    })
                }
                7 => {
                    let v = u16v(r)?;
                    d.fss = Some(FinalSelectedAltitude {
                        mv: v & 0x8000 != 0,
                        ah: v & 0x4000 != 0,
                        am: v & 0x2000 != 0,
                        alt: sign_extend(u64::from(v & 0x1FFF), 13) as i16,
                    })
                }
                13 => d.bvr = Some(u16v(r)? as i16),
                14 => d.gvr = Some(u16v(r)? as i16),
                15 => d.ran = Some(u16v(r)? as i16),
                16 => {
                    let v = u16v(r)?;
                    d.tar = Some(TrackAngleRate {
                        ti: (v >> 14) as u8,
                        rot: sign_extend(u64::from((v >> 1) & 0x7F), 7) as i8,
                    })
                }
                17 => d.tan = Some(u16v(r)?),
                18 => d.gs = Some(u16v(r)? as i16),
                26 => d.iar = Some(u16v(r)?),
                27 => d.mac = Some(u16v(r)?),
                28 => d.bps = Some(u16v(r)? & 0x0FFF),
                _ => match I380_SUBFIELDS.get(i - 1).copied().flatten() {
                    Some(f) => d.other.push(RawSubfield {
                        index: i as u8,
                        data: f.skip(r, W)?.to_vec(),
                    }),
                    None => {
                        return Err(DecodeError::UndefinedItem {
                            offset: at,
                            what: W,
                            frn: i,
                        })
                    }
                },
            }
        }
        Ok(d)
    }

    fn write(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        const W: &str = "I062/380";
        let mut raw: [Option<&RawSubfield>; 28] = [None; 28];
        for s in &self.other {
            let i = s.index as usize;
            let typed = matches!(i, 1..=7 | 13..=18 | 26..=28);
            let f = match (typed, i.checked_sub(1).and_then(|j| I380_SUBFIELDS.get(j))) {
                (false, Some(Some(f))) => f,
                _ => {
                    return Err(EncodeError::BadRawItem {
                        what: W,
                        reason: format!("subfield {i} cannot be kept raw"),
                    })
                }
            };
            f.validate(&s.data, "I062/380 raw subfield")?;
            if raw[i - 1].replace(s).is_some() {
                return Err(EncodeError::BadRawItem {
                    what: W,
                    reason: format!("subfield {i} given twice"),
                });
            }
        }
        let mut bits = 0u64;
        let mut body = Vec::with_capacity(32);
        for i in 1..=28usize {
            let b = &mut body;
            let u16o = |v: &Option<u16>, b: &mut Vec<u8>| {
                put_opt(v, b, |v, b| {
                    b.extend_from_slice(&v.to_be_bytes());
                    Ok(())
                })
            };
            let i16o = |v: &Option<i16>, b: &mut Vec<u8>| {
                put_opt(v, b, |v, b| {
                    b.extend_from_slice(&v.to_be_bytes());
                    Ok(())
                })
            };
            let present = match i {
                1 => put_opt(&self.adr, b, |v, b| {
                    put_uint(b, check_u("I062/380 ADR", u64::from(*v), 24)?, 3);
                    Ok(())
                })?,
                2 => put_opt(&self.id, b, |v, b| {
                    put_uint(b, check_u("I062/380 ID", v.0, 48)?, 6);
                    Ok(())
                })?,
                3 => u16o(&self.mhg, b)?,
                4 => put_opt(&self.ias, b, |v, b| {
                    let x = check_u("I062/380 IAS", u64::from(v.value), 15)?;
                    put_uint(b, u64::from(v.im) << 15 | x, 2);
                    Ok(())
                })?,
                5 => u16o(&self.tas, b)?,
                6 => put_opt(&self.sal, b, |v, b| {
                    let src = check_u("I062/380 SAL SRC", u64::from(v.src), 2)?;
                    let alt = check_i("I062/380 SAL ALT", i64::from(v.alt), 13)?;
                    put_uint(b, u64::from(v.sas) << 15 | src << 13 | alt, 2);
                    Ok(())
                })?,
                7 => put_opt(&self.fss, b, |v, b| {
                    let alt = check_i("I062/380 FSS ALT", i64::from(v.alt), 13)?;
                    let flags =
                        u64::from(v.mv) << 15 | u64::from(v.ah) << 14 | u64::from(v.am) << 13;
                    put_uint(b, flags | alt, 2);
                    Ok(())
                })?,
                13 => i16o(&self.bvr, b)?,
                14 => i16o(&self.gvr, b)?,
                15 => i16o(&self.ran, b)?,
                16 => put_opt(&self.tar, b, |v, b| {
                    let ti = check_u("I062/380 TAR TI", u64::from(v.ti), 2)?;
                    let rot = check_i("I062/380 TAR ROT", i64::from(v.rot), 7)?;
                    put_uint(b, ti << 14 | rot << 1, 2);
                    Ok(())
                })?,
                17 => u16o(&self.tan, b)?,
                18 => i16o(&self.gs, b)?,
                26 => u16o(&self.iar, b)?,
                27 => u16o(&self.mac, b)?,
                28 => put_opt(&self.bps, b, |v, b| {
                    put_uint(b, check_u("I062/380 BPS", u64::from(*v), 12)?, 2);
                    Ok(())
                })?,
                _ => match raw[i - 1] {
                    Some(s) => {
                        b.extend_from_slice(&s.data);
                        true
                    }
                    None => false,
                },
            };
            if present {
                bits |= 1 << (i - 1);
            }
        }
        write_fspec(out, bits);
        out.extend_from_slice(&body);
        Ok(())
    }
}

const F1: Option<Format> = Some(Format::Fixed(1));
const F2: Option<Format> = Some(Format::Fixed(2));
const F3: Option<Format> = Some(Format::Fixed(3));
const F4: Option<Format> = Some(Format::Fixed(4));
const F6: Option<Format> = Some(Format::Fixed(6));
const F7: Option<Format> = Some(Format::Fixed(7));
const F8: Option<Format> = Some(Format::Fixed(8));

/// Structure of the 28 I062/380 subfields.
static I380_SUBFIELDS: [Option<Format>; 28] = [
    F3,                                           // ADR
    F6,                                           // ID
    F2,                                           // MHG
    F2,                                           // IAS
    F2,                                           // TAS
    F2,                                           // SAL
    F2,                                           // FSS
    Some(Format::Extended { first: 1, next: 1 }), // TIS
    Some(Format::Repetitive(15)),                 // TID
    F2,                                           // COM
    F2,                                           // SAB
    F7,                                           // ACS
    F2,                                           // BVR
    F2,                                           // GVR
    F2,                                           // RAN
    F2,                                           // TAR
    F2,                                           // TAN
    F2,                                           // GS
    F1,                                           // VUN
    F8,                                           // MET
    F1,                                           // EMC
    F6,                                           // POS
    F2,                                           // GAL
    F1,                                           // PUN
    Some(Format::Repetitive(8)),                  // BDS
    F2,                                           // IAR
    F2,                                           // MAC
    F2,                                           // BPS
];

/// I062/080 track status (extended item): primary part in fields, extensions as seven data
/// bits each, read through the accessors (`None` when the part is absent).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct TrackStatus {
    /// Monosensor track (clear: multisensor).
    pub mon: bool,
    /// SPI present in the last report.
    pub spi: bool,
    /// Most reliable height: geometric (clear: barometric).
    pub mrh: bool,
    /// Source of calculated track altitude (3 bits).
    pub src: u8,
    /// Tentative track (clear: confirmed).
    pub cnf: bool,
    /// Extension parts, seven data bits each.
    pub extensions: Vec<u8>,
}

impl TrackStatus {
    fn field(&self, part: usize, shift: u8, bits: u8) -> Option<u8> {
        self.extensions
            .get(part)
            .map(|e| (e >> shift) & ((1 << bits) - 1))
    }
    fn flag(&self, part: usize, bit: u8) -> Option<bool> {
        self.field(part, bit, 1).map(|v| v != 0)
    }
    /// Simulated track.
    pub fn sim(&self) -> Option<bool> {
        self.flag(0, 6)
    }
    /// Last message transmitted for this track.
    pub fn tse(&self) -> Option<bool> {
        self.flag(0, 5)
    }
    /// First message transmitted for this track.
    pub fn tsb(&self) -> Option<bool> {
        self.flag(0, 4)
    }
    /// Flight plan correlated.
    pub fn fpc(&self) -> Option<bool> {
        self.flag(0, 3)
    }
    /// ADS-B data inconsistent with other surveillance.
    pub fn aff(&self) -> Option<bool> {
        self.flag(0, 2)
    }
    /// Slave track promotion.
    pub fn stp(&self) -> Option<bool> {
        self.flag(0, 1)
    }
    /// Background service used (clear: complementary service).
    pub fn kos(&self) -> Option<bool> {
        self.flag(0, 0)
    }
    /// Track resulting from amalgamation.
    pub fn ama(&self) -> Option<bool> {
        self.flag(1, 6)
    }
    /// Mode 4 interrogation (2 bits).
    pub fn md4(&self) -> Option<u8> {
        self.field(1, 4, 2)
    }
    /// Military emergency.
    pub fn me(&self) -> Option<bool> {
        self.flag(1, 3)
    }
    /// Military identification.
    pub fn mi(&self) -> Option<bool> {
        self.flag(1, 2)
    }
    /// Mode 5 interrogation (2 bits).
    pub fn md5(&self) -> Option<u8> {
        self.field(1, 0, 2)
    }
    /// Coasted track (age of the last update above the threshold).
    pub fn cst(&self) -> Option<bool> {
        self.flag(2, 6)
    }
    /// PSR age above threshold.
    pub fn psr(&self) -> Option<bool> {
        self.flag(2, 5)
    }
    /// SSR age above threshold.
    pub fn ssr(&self) -> Option<bool> {
        self.flag(2, 4)
    }
    /// Mode S age above threshold.
    pub fn mds(&self) -> Option<bool> {
        self.flag(2, 3)
    }
    /// ADS age above threshold.
    pub fn ads(&self) -> Option<bool> {
        self.flag(2, 2)
    }
    /// Special used code.
    pub fn suc(&self) -> Option<bool> {
        self.flag(2, 1)
    }
    /// Assigned code conflict.
    pub fn aac(&self) -> Option<bool> {
        self.flag(2, 0)
    }
    /// Surveillance data status (2 bits).
    pub fn sds(&self) -> Option<u8> {
        self.field(3, 5, 2)
    }
    /// Emergency status indication (3 bits).
    pub fn ems(&self) -> Option<u8> {
        self.field(3, 2, 3)
    }
    /// Potential false track.
    pub fn pft(&self) -> Option<bool> {
        self.flag(3, 1)
    }
    /// Track created / updated with FPL data.
    pub fn fplt(&self) -> Option<bool> {
        self.flag(3, 0)
    }
    /// Duplicate Mode 3/A code.
    pub fn dupt(&self) -> Option<bool> {
        self.flag(4, 6)
    }
    /// Duplicate flight plan.
    pub fn dupf(&self) -> Option<bool> {
        self.flag(4, 5)
    }
    /// Duplicate flight plan due to manual correlation.
    pub fn dupm(&self) -> Option<bool> {
        self.flag(4, 4)
    }
    /// Surface target.
    pub fn sfc(&self) -> Option<bool> {
        self.flag(4, 3)
    }
    /// Duplicate flight-ID.
    pub fn idd(&self) -> Option<bool> {
        self.flag(4, 2)
    }
    /// Inconsistent emergency code.
    pub fn iec(&self) -> Option<bool> {
        self.flag(4, 1)
    }
    /// Multilateration age above threshold.
    pub fn mlat(&self) -> Option<bool> {
        self.flag(4, 0)
    }
    /// Mode 5 age above threshold.
    pub fn m5i(&self) -> Option<bool> {
        self.flag(5, 6)
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let mut parts = read_extents(r, "I062/080")?;
        let p = parts.remove(0);
        Ok(TrackStatus {
            mon: p & 0x40 != 0,
            spi: p & 0x20 != 0,
            mrh: p & 0x10 != 0,
            src: (p >> 1) & 0b111,
            cnf: p & 1 != 0,
            extensions: parts,
        })
    }

    fn write(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let src = check_u("I062/080 SRC", u64::from(self.src), 3)? as u8;
        let primary = u8::from(self.mon) << 6
            | u8::from(self.spi) << 5
            | u8::from(self.mrh) << 4
            | src << 1
            | u8::from(self.cnf);
        let mut parts = Vec::with_capacity(1 + self.extensions.len());
        parts.push(primary);
        parts.extend_from_slice(&self.extensions);
        write_extents(out, &parts, "I062/080 extension")
    }
}

/// I062/290 system track update ages: for each kind of sensor, the time since it last
/// updated the track, 1/4 s (ADS: 16 bits; the others 8 bits, so at most 63.75 s). TRK is
/// the track's age since its first occurrence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct UpdateAges {
    /// #1 TRK: track age.
    pub trk: Option<u8>,
    /// #2 PSR: age of the last primary detection.
    pub psr: Option<u8>,
    /// #3 SSR: age of the last secondary detection.
    pub ssr: Option<u8>,
    /// #4 MDS: age of the last Mode S detection.
    pub mds: Option<u8>,
    /// #5 ADS: age of the last ADS-C report (16 bits).
    pub ads: Option<u16>,
    /// #6 ES: age of the last ADS-B extended squitter report.
    pub es: Option<u8>,
    /// #7 VDL: age of the last ADS-B VDL Mode 4 report.
    pub vdl: Option<u8>,
    /// #8 UAT: age of the last ADS-B UAT report.
    pub uat: Option<u8>,
    /// #9 LOP: age of the last magnetic loop detection.
    pub lop: Option<u8>,
    /// #10 MLT: age of the last multilateration detection.
    pub mlt: Option<u8>,
}

impl UpdateAges {
    /// LSB of every age, seconds.
    pub const LSB_S: f64 = 0.25;

    /// The 8-bit age of `age_s` seconds, saturating at 63.75 s; `None` for a negative or
    /// non-finite age.
    pub fn age8(age_s: f64) -> Option<u8> {
        (age_s.is_finite() && age_s >= 0.0).then(|| (age_s / Self::LSB_S).round().min(255.0) as u8)
    }

    /// Age in seconds of an 8-bit subfield value.
    pub fn seconds(v: u8) -> f64 {
        f64::from(v) * Self::LSB_S
    }

    fn slots(&self) -> [Option<u16>; 10] {
        let w = |v: Option<u8>| v.map(u16::from);
        [
            w(self.trk),
            w(self.psr),
            w(self.ssr),
            w(self.mds),
            self.ads,
            w(self.es),
            w(self.vdl),
            w(self.uat),
            w(self.lop),
            w(self.mlt),
        ]
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        const W: &str = "I062/290";
        let at = r.pos();
        let bits = read_fspec(r, 2, W)?;
        let mut a = UpdateAges::default();
        for i in frns(bits) {
            let one =
                |r: &mut Reader<'_>| -> Result<Option<u8>, DecodeError> { Ok(Some(r.u8(W)?)) };
            match i {
                1 => a.trk = one(r)?,
                2 => a.psr = one(r)?,
                3 => a.ssr = one(r)?,
                4 => a.mds = one(r)?,
                5 => a.ads = Some(r.uint(2, W)? as u16),
                6 => a.es = one(r)?,
                7 => a.vdl = one(r)?,
                8 => a.uat = one(r)?,
                9 => a.lop = one(r)?,
                10 => a.mlt = one(r)?,
                _ => {
                    return Err(DecodeError::UndefinedItem {
                        offset: at,
                        what: W,
                        frn: i,
                    })
                }
            }
        }
        Ok(a)
    }

    fn write(&self, out: &mut Vec<u8>) {
        let mut bits = 0u64;
        let mut body = Vec::with_capacity(11);
        for (i, v) in self.slots().iter().enumerate() {
            if let Some(v) = v {
                bits |= 1 << i;
                if i == 4 {
                    body.extend_from_slice(&v.to_be_bytes());
                } else {
                    body.push(*v as u8);
                }
            }
        }
        write_fspec(out, bits);
        out.extend_from_slice(&body);
    }
}

/// I062/340 MDC subfield: last measured Mode C code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MeasuredModeC {
    /// Code not validated.
    pub v: bool,
    /// Garbled code.
    pub g: bool,
    /// Last measured Mode C code, 1/4 FL, 14-bit two's complement.
    pub quarter_fl: i16,
}

/// I062/340 MDA subfield: last measured Mode 3/A code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MeasuredMode3A {
    /// Code not validated.
    pub v: bool,
    /// Garbled code.
    pub g: bool,
    /// Code from a sensor's local tracker (not the transponder's reply).
    pub l: bool,
    /// 12-bit code (octal digits).
    pub code: u16,
}

/// I062/340 TYP subfield: report type of the last measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MeasuredReportType {
    /// 0 no detection, 1 single PSR, 2 single SSR, 3 SSR + PSR, 4 Mode S all-call, 5 Mode S
    /// roll-call, 6 all-call + PSR, 7 roll-call + PSR (3 bits).
    pub typ: u8,
    /// Simulated target report.
    pub sim: bool,
    /// Report from a field monitor.
    pub rab: bool,
    /// Test target report.
    pub tst: bool,
}

/// I062/340 measured information: the last measurement of the sensor that last updated
/// the track (compound item).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MeasuredInformation {
    /// #1 SID: the sensor.
    pub sid: Option<SacSic>,
    /// #2 POS: measured slant range (1/256 NM) and azimuth (360/2¹⁶ °), as I048/040.
    pub pos: Option<crate::MeasuredPolar>,
    /// #3 HEIGHT: measured 3-D height, 25 ft (signed).
    pub height: Option<i16>,
    /// #4 MDC: last measured Mode C code.
    pub mdc: Option<MeasuredModeC>,
    /// #5 MDA: last measured Mode 3/A code.
    pub mda: Option<MeasuredMode3A>,
    /// #6 TYP: report type.
    pub typ: Option<MeasuredReportType>,
}

impl MeasuredInformation {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        const W: &str = "I062/340";
        let at = r.pos();
        let bits = read_fspec(r, 1, W)?;
        let mut m = MeasuredInformation::default();
        for i in frns(bits) {
            match i {
                1 => m.sid = Some(SacSic::read(r, W)?),
                2 => {
                    let v = r.uint(4, W)?;
                    m.pos = Some(crate::MeasuredPolar {
                        rho: (v >> 16) as u16,
                        theta: v as u16,
                    })
                }
                3 => m.height = Some(r.uint(2, W)? as u16 as i16),
                4 => {
                    let v = r.uint(2, W)?;
                    m.mdc = Some(MeasuredModeC {
                        v: v & 0x8000 != 0,
                        g: v & 0x4000 != 0,
                        quarter_fl: sign_extend(v & 0x3FFF, 14) as i16,
                    })
                }
                5 => {
                    let v = r.uint(2, W)? as u16;
                    m.mda = Some(MeasuredMode3A {
                        v: v & 0x8000 != 0,
                        g: v & 0x4000 != 0,
                        l: v & 0x2000 != 0,
                        code: v & 0x0FFF,
                    })
                }
                6 => {
                    let v = r.u8(W)?;
                    m.typ = Some(MeasuredReportType {
                        typ: v >> 5,
                        sim: v & 0x10 != 0,
                        rab: v & 0x08 != 0,
                        tst: v & 0x04 != 0,
                    })
                }
                _ => {
                    return Err(DecodeError::UndefinedItem {
                        offset: at,
                        what: W,
                        frn: i,
                    })
                }
            }
        }
        Ok(m)
    }

    fn write(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let mut bits = 0u64;
        let mut body = Vec::with_capacity(13);
        let b = &mut body;
        let mut present = [false; 6];
        present[0] = put_opt(&self.sid, b, |v, b| {
            v.write(b);
            Ok(())
        })?;
        present[1] = put_opt(&self.pos, b, |p, b| {
            b.extend_from_slice(&p.rho.to_be_bytes());
            b.extend_from_slice(&p.theta.to_be_bytes());
            Ok(())
        })?;
        present[2] = put_opt(&self.height, b, |h, b| {
            b.extend_from_slice(&h.to_be_bytes());
            Ok(())
        })?;
        present[3] = put_opt(&self.mdc, b, |m, b| {
            let q = check_i("I062/340 MDC", i64::from(m.quarter_fl), 14)?;
            put_uint(b, u64::from(m.v) << 15 | u64::from(m.g) << 14 | q, 2);
            Ok(())
        })?;
        present[4] = put_opt(&self.mda, b, |m, b| {
            let code = check_u("I062/340 MDA", u64::from(m.code), 12)?;
            let flags = u64::from(m.v) << 15 | u64::from(m.g) << 14 | u64::from(m.l) << 13;
            put_uint(b, flags | code, 2);
            Ok(())
        })?;
        present[5] = put_opt(&self.typ, b, |t, b| {
            let typ = check_u("I062/340 TYP", u64::from(t.typ), 3)? as u8;
            b.push(typ << 5 | u8::from(t.sim) << 4 | u8::from(t.rab) << 3 | u8::from(t.tst) << 2);
            Ok(())
        })?;
        for (i, p) in present.iter().enumerate() {
            if *p {
                bits |= 1 << i;
            }
        }
        write_fspec(out, bits);
        out.extend_from_slice(&body);
        Ok(())
    }
}

/// I062/135 calculated track barometric altitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct BarometricAltitude {
    /// QNH correction applied.
    pub qnh: bool,
    /// Altitude, 1/4 FL, 15-bit two's complement.
    pub quarter_fl: i16,
}

impl BarometricAltitude {
    /// Altitude in metres (1 FL = 100 ft).
    pub fn altitude_m(&self) -> f64 {
        f64::from(self.quarter_fl) * 25.0 * FT_M
    }
}

/// One CAT062 record. `None` is an absent item.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct Cat062Record {
    /// I062/010 data source identifier.
    pub data_source: Option<SacSic>,
    /// I062/015 service identification.
    pub service_id: Option<u8>,
    /// I062/070 time of track information.
    pub time_of_track: Option<TimeOfDay>,
    /// I062/105 calculated position in WGS-84.
    pub wgs84: Option<WgsPosition>,
    /// I062/100 calculated position in the system plane.
    pub cartesian: Option<TrackPosition>,
    /// I062/185 calculated velocity.
    pub velocity: Option<TrackVelocity>,
    /// I062/060 track Mode 3/A code.
    pub mode_3a: Option<TrackMode3A>,
    /// I062/245 target identification.
    pub target_id: Option<TargetIdentification>,
    /// I062/380 aircraft derived data.
    pub aircraft_derived: Option<AircraftDerivedData>,
    /// I062/040 track number.
    pub track_number: Option<u16>,
    /// I062/080 track status.
    pub track_status: Option<TrackStatus>,
    /// I062/290 system track update ages.
    pub update_ages: Option<UpdateAges>,
    /// I062/136 measured flight level, 1/4 FL (signed).
    pub measured_flight_level: Option<i16>,
    /// I062/130 calculated track geometric altitude, 6.25 ft (signed).
    pub geometric_altitude: Option<i16>,
    /// I062/135 calculated track barometric altitude.
    pub barometric_altitude: Option<BarometricAltitude>,
    /// I062/220 calculated rate of climb/descent, 6.25 ft/min (signed).
    pub rate_of_climb: Option<i16>,
    /// I062/340 measured information.
    pub measured_information: Option<MeasuredInformation>,
    /// Reserved expansion field content (without its length octet).
    pub reserved_expansion: Option<Vec<u8>>,
    /// Special purpose field content (without its length octet).
    pub special_purpose: Option<Vec<u8>>,
    /// Items not decoded here (210, 200, 295, 390, 270, 300, 110, 120, 510, 500), as
    /// their bytes, in FRN order.
    pub other: Vec<RawItem>,
}

pub(crate) static UAP: Uap = Uap {
    category: "CAT062",
    fspec_what: "CAT062 FSPEC",
    slots: &[
        Slot::Typed,
        Slot::Spare,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Raw("I062/210", Format::Fixed(2)),
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Raw("I062/200", Format::Fixed(1)),
        Slot::Raw(
            "I062/295",
            Format::Compound {
                max_fspec: 5,
                subfields: &[F1; 31],
            },
        ),
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Raw(
            "I062/390",
            Format::Compound {
                max_fspec: 3,
                subfields: &[
                    F2,
                    F7,
                    F4,
                    F1,
                    F4,
                    F1,
                    F4,
                    F4,
                    F3,
                    F2,
                    F2,
                    Some(Format::Repetitive(4)),
                    F6,
                    F1,
                    F7,
                    F7,
                    F2,
                    F7,
                ],
            },
        ),
        Slot::Raw("I062/270", Format::Extended { first: 1, next: 1 }),
        Slot::Raw("I062/300", Format::Fixed(1)),
        Slot::Raw(
            "I062/110",
            Format::Compound {
                max_fspec: 1,
                subfields: &[F1, F4, F6, F2, F2, F1, F1],
            },
        ),
        Slot::Raw("I062/120", Format::Fixed(2)),
        Slot::Raw("I062/510", Format::RepetitiveFx(3)),
        Slot::Raw(
            "I062/500",
            Format::Compound {
                max_fspec: 2,
                subfields: &[F4, F2, F4, F1, F1, F2, F2, F1],
            },
        ),
        Slot::Typed,
        Slot::Spare,
        Slot::Spare,
        Slot::Spare,
        Slot::Spare,
        Slot::Spare,
        Slot::Typed,
        Slot::Typed,
    ],
};

impl Cat062Record {
    /// Time of track information in seconds since midnight, if present.
    pub fn time_of_track_s(&self) -> Option<f64> {
        self.time_of_track.map(|t| t.seconds())
    }

    /// Measured flight level (I062/136) in FL, if present.
    pub fn measured_flight_level_fl(&self) -> Option<f64> {
        self.measured_flight_level.map(|v| f64::from(v) / 4.0)
    }

    /// Geometric altitude (I062/130) in metres, if present.
    pub fn geometric_altitude_m(&self) -> Option<f64> {
        self.geometric_altitude.map(|v| f64::from(v) * 6.25 * FT_M)
    }

    /// Rate of climb/descent (I062/220) in m/s, if present.
    pub fn rate_of_climb_mps(&self) -> Option<f64> {
        self.rate_of_climb
            .map(|v| f64::from(v) * 6.25 * FT_PER_MIN_MPS)
    }

    /// A raw item kept for `frn`, if any.
    pub fn raw_item(&self, frn: u8) -> Option<&RawItem> {
        self.other.iter().find(|i| i.frn == frn)
    }

    pub(crate) fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let at = r.pos();
        let bits = read_fspec(r, UAP.max_fspec(), UAP.fspec_what)?;
        let mut rec = Cat062Record::default();
        for frn in frns(bits) {
            match frn {
                1 => rec.data_source = Some(SacSic::read(r, "I062/010")?),
                3 => rec.service_id = Some(r.u8("I062/015")?),
                4 => rec.time_of_track = Some(TimeOfDay::read(r, "I062/070")?),
                5 => {
                    let b = r.take(8, "I062/105")?;
                    rec.wgs84 = Some(WgsPosition {
                        lat: i32::from_be_bytes([b[0], b[1], b[2], b[3]]),
                        lon: i32::from_be_bytes([b[4], b[5], b[6], b[7]]),
                    })
                }
                6 => {
                    let b = r.take(6, "I062/100")?;
                    rec.cartesian = Some(TrackPosition {
                        x: sign_extend(be_uint(&b[..3]), 24) as i32,
                        y: sign_extend(be_uint(&b[3..]), 24) as i32,
                    })
                }
                7 => {
                    let b = r.take(4, "I062/185")?;
                    rec.velocity = Some(TrackVelocity {
                        vx: i16::from_be_bytes([b[0], b[1]]),
                        vy: i16::from_be_bytes([b[2], b[3]]),
                    })
                }
                9 => {
                    let v = r.uint(2, "I062/060")? as u16;
                    rec.mode_3a = Some(TrackMode3A {
                        v: v & 0x8000 != 0,
                        g: v & 0x4000 != 0,
                        ch: v & 0x2000 != 0,
                        code: v & 0x0FFF,
                    })
                }
                10 => {
                    let b = r.take(7, "I062/245")?;
                    rec.target_id = Some(TargetIdentification {
                        sti: b[0] >> 6,
                        callsign: Callsign(be_uint(&b[1..])),
                    })
                }
                11 => rec.aircraft_derived = Some(AircraftDerivedData::read(r)?),
                12 => rec.track_number = Some(r.uint(2, "I062/040")? as u16),
                13 => rec.track_status = Some(TrackStatus::read(r)?),
                14 => rec.update_ages = Some(UpdateAges::read(r)?),
                17 => rec.measured_flight_level = Some(r.uint(2, "I062/136")? as i16),
                18 => rec.geometric_altitude = Some(r.uint(2, "I062/130")? as i16),
                19 => {
                    let v = r.uint(2, "I062/135")?;
                    rec.barometric_altitude = Some(BarometricAltitude {
                        qnh: v & 0x8000 != 0,
                        quarter_fl: sign_extend(v & 0x7FFF, 15) as i16,
                    })
                }
                20 => rec.rate_of_climb = Some(r.uint(2, "I062/220")? as i16),
                28 => rec.measured_information = Some(MeasuredInformation::read(r)?),
                34 => rec.reserved_expansion = Some(read_explicit(r, "I062/RE")?.to_vec()),
                35 => rec.special_purpose = Some(read_explicit(r, "I062/SP")?.to_vec()),
                _ => rec.other.push(UAP.read_raw(frn, r, at)?),
            }
        }
        Ok(rec)
    }

    /// Appends the record's bytes (FSPEC and items in UAP order) to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let raw = UAP.raw_by_frn(&self.other)?;
        let mut bits = 0u64;
        let mut body = Vec::with_capacity(64);
        for frn in 1..=UAP.slots.len() {
            let b = &mut body;
            let i16o = |v: &Option<i16>, b: &mut Vec<u8>| {
                put_opt(v, b, |v, b| {
                    b.extend_from_slice(&v.to_be_bytes());
                    Ok(())
                })
            };
            let present = match frn {
                1 => put_opt(&self.data_source, b, |v, b| {
                    v.write(b);
                    Ok(())
                })?,
                3 => put_opt(&self.service_id, b, |v, b| {
                    b.push(*v);
                    Ok(())
                })?,
                4 => put_opt(&self.time_of_track, b, |v, b| v.write(b, "I062/070"))?,
                5 => put_opt(&self.wgs84, b, |p, b| {
                    b.extend_from_slice(&p.lat.to_be_bytes());
                    b.extend_from_slice(&p.lon.to_be_bytes());
                    Ok(())
                })?,
                6 => put_opt(&self.cartesian, b, |p, b| {
                    put_uint(b, check_i("I062/100 X", i64::from(p.x), 24)?, 3);
                    put_uint(b, check_i("I062/100 Y", i64::from(p.y), 24)?, 3);
                    Ok(())
                })?,
                7 => put_opt(&self.velocity, b, |v, b| {
                    b.extend_from_slice(&v.vx.to_be_bytes());
                    b.extend_from_slice(&v.vy.to_be_bytes());
                    Ok(())
                })?,
                9 => put_opt(&self.mode_3a, b, |m, b| {
                    let code = check_u("I062/060 code", u64::from(m.code), 12)?;
                    let flags = u64::from(m.v) << 15 | u64::from(m.g) << 14 | u64::from(m.ch) << 13;
                    put_uint(b, flags | code, 2);
                    Ok(())
                })?,
                10 => put_opt(&self.target_id, b, |t, b| {
                    let sti = check_u("I062/245 STI", u64::from(t.sti), 2)? as u8;
                    b.push(sti << 6);
                    put_uint(b, check_u("I062/245 CHR", t.callsign.0, 48)?, 6);
                    Ok(())
                })?,
                11 => put_opt(&self.aircraft_derived, b, |d, b| d.write(b))?,
                12 => put_opt(&self.track_number, b, |v, b| {
                    b.extend_from_slice(&v.to_be_bytes());
                    Ok(())
                })?,
                13 => put_opt(&self.track_status, b, |v, b| v.write(b))?,
                14 => put_opt(&self.update_ages, b, |v, b| {
                    v.write(b);
                    Ok(())
                })?,
                17 => i16o(&self.measured_flight_level, b)?,
                18 => i16o(&self.geometric_altitude, b)?,
                19 => put_opt(&self.barometric_altitude, b, |v, b| {
                    let alt = check_i("I062/135 altitude", i64::from(v.quarter_fl), 15)?;
                    put_uint(b, u64::from(v.qnh) << 15 | alt, 2);
                    Ok(())
                })?,
                20 => i16o(&self.rate_of_climb, b)?,
                28 => put_opt(&self.measured_information, b, |v, b| v.write(b))?,
                34 => put_opt(&self.reserved_expansion, b, |c, b| {
                    write_explicit(b, c, "I062/RE")
                })?,
                35 => put_opt(&self.special_purpose, b, |c, b| {
                    write_explicit(b, c, "I062/SP")
                })?,
                _ => match raw[frn - 1] {
                    Some(item) => {
                        b.extend_from_slice(&item.data);
                        true
                    }
                    None => false,
                },
            };
            if present {
                bits |= 1 << (frn - 1);
            }
        }
        write_fspec(out, bits);
        out.extend_from_slice(&body);
        Ok(())
    }
}
