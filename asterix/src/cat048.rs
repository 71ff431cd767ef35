//! CAT048, monoradar target reports (edition 1.32 layout; the items decoded here have the
//! same layout in the editions in service).
//!
//! UAP: 010, 140, 020, 040, 070, 090, 130 | 220, 240, 250, 161, 042, 200, 170 |
//! 210, 030, 080, 100, 110, 120, 230 | 260, 055, 050, 065, 060, SP, RE.
//! Typed: 010, 140, 020, 040, 070, 090, 130, 220, 240, 250, 161, 042, 200, 170, 230, SP, RE.
//! The others are skipped by their structure and kept as [`RawItem`]s.

use crate::codec::{
    be_uint, check_i, check_u, frns, put_opt, put_uint, read_explicit, read_extents, read_fspec,
    rep_count, sign_extend, write_explicit, write_extents, write_fspec, Format, Reader,
};
use crate::common::{octal_code, Callsign, RawItem, SacSic, TimeOfDay, FT_M, NM_M};
use crate::error::{DecodeError, EncodeError};
use crate::uap::{Slot, Uap};
use std::f64::consts::TAU;

/// Category number.
pub const CATEGORY: u8 = 48;

/// I048/020 target report descriptor (extended item).
///
/// The primary part is in fields; the extensions after it are kept as their seven data bits
/// each (FX removed), in order, and read through the accessors (`None` when the part is
/// absent). Encoding sets FX on every part but the last.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct ReportDescriptor {
    /// 0 no detection, 1 PSR, 2 SSR, 3 SSR + PSR, 4 Mode S all-call, 5 Mode S roll-call,
    /// 6 Mode S all-call + PSR, 7 Mode S roll-call + PSR (3 bits).
    pub typ: u8,
    /// Simulated target report.
    pub sim: bool,
    /// Report from RDP chain 2.
    pub rdp: bool,
    /// Special position identification.
    pub spi: bool,
    /// Report from a field monitor (fixed transponder).
    pub rab: bool,
    /// Extension parts, seven data bits each (bit 6 = first bit of the octet).
    pub extensions: Vec<u8>,
}

impl ReportDescriptor {
    fn ext(&self, n: usize) -> Option<u8> {
        self.extensions.get(n).copied()
    }
    fn bit(&self, n: usize, bit: u8) -> Option<bool> {
        self.ext(n).map(|e| e & (1 << bit) != 0)
    }
    /// Test target report.
    pub fn tst(&self) -> Option<bool> {
        self.bit(0, 6)
    }
    /// Extended range present.
    pub fn err(&self) -> Option<bool> {
        self.bit(0, 5)
    }
    /// X-pulse present.
    pub fn xpp(&self) -> Option<bool> {
        self.bit(0, 4)
    }
    /// Military emergency.
    pub fn me(&self) -> Option<bool> {
        self.bit(0, 3)
    }
    /// Military identification.
    pub fn mi(&self) -> Option<bool> {
        self.bit(0, 2)
    }
    /// Foe/friend (2 bits).
    pub fn foe_fri(&self) -> Option<u8> {
        self.ext(0).map(|e| e & 0b11)
    }
    /// ADS-B element populated and value, as the 2-bit group EP|VAL.
    pub fn adsb(&self) -> Option<u8> {
        self.ext(1).map(|e| (e >> 5) & 0b11)
    }
    /// SCN element populated and value (EP|VAL).
    pub fn scn(&self) -> Option<u8> {
        self.ext(1).map(|e| (e >> 3) & 0b11)
    }
    /// PAI element populated and value (EP|VAL).
    pub fn pai(&self) -> Option<u8> {
        self.ext(1).map(|e| (e >> 1) & 0b11)
    }
    /// ACAS extended capability: EP (1 bit) and VAL (4 bits) as a 5-bit group.
    pub fn acasxv(&self) -> Option<u8> {
        self.ext(2).map(|e| (e >> 2) & 0x1F)
    }
    /// POXPR EP|VAL.
    pub fn poxpr(&self) -> Option<u8> {
        self.ext(2).map(|e| e & 0b11)
    }
    /// POACT EP|VAL.
    pub fn poact(&self) -> Option<u8> {
        self.ext(3).map(|e| (e >> 5) & 0b11)
    }
    /// DTFXPR EP|VAL.
    pub fn dtfxpr(&self) -> Option<u8> {
        self.ext(3).map(|e| (e >> 3) & 0b11)
    }
    /// DTFACT EP|VAL.
    pub fn dtfact(&self) -> Option<u8> {
        self.ext(3).map(|e| (e >> 1) & 0b11)
    }
    /// IRMXPR EP|VAL.
    pub fn irmxpr(&self) -> Option<u8> {
        self.ext(4).map(|e| (e >> 5) & 0b11)
    }
    /// IRMACT EP|VAL.
    pub fn irmact(&self) -> Option<u8> {
        self.ext(4).map(|e| (e >> 3) & 0b11)
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let mut parts = read_extents(r, "I048/020")?;
        let p = parts.remove(0);
        Ok(ReportDescriptor {
            typ: p >> 4,
            sim: p & 0b1000 != 0,
            rdp: p & 0b100 != 0,
            spi: p & 0b10 != 0,
            rab: p & 0b1 != 0,
            extensions: parts,
        })
    }

    fn write(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let typ = check_u("I048/020 TYP", u64::from(self.typ), 3)? as u8;
        let primary = typ << 4
            | u8::from(self.sim) << 3
            | u8::from(self.rdp) << 2
            | u8::from(self.spi) << 1
            | u8::from(self.rab);
        let mut parts = Vec::with_capacity(1 + self.extensions.len());
        parts.push(primary);
        parts.extend_from_slice(&self.extensions);
        write_extents(out, &parts, "I048/020 extension")
    }
}

/// I048/040 measured position in polar coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MeasuredPolar {
    /// Slant range, 1/256 NM.
    pub rho: u16,
    /// Azimuth clockwise from north, 360/2¹⁶ °.
    pub theta: u16,
}

impl MeasuredPolar {
    /// Slant range in metres.
    pub fn rho_m(&self) -> f64 {
        f64::from(self.rho) / 256.0 * NM_M
    }
    /// Azimuth in radians, in [0, 2π).
    pub fn theta_rad(&self) -> f64 {
        f64::from(self.theta) * TAU / 65536.0
    }
    /// Nearest raw values; the azimuth wraps, a range outside [0, 256 NM) gives `None`.
    pub fn from_si(rho_m: f64, theta_rad: f64) -> Option<Self> {
        let rho = (rho_m / NM_M * 256.0).round();
        if !(0.0..=65535.0).contains(&rho) || !theta_rad.is_finite() {
            return None;
        }
        let theta = (theta_rad.rem_euclid(TAU) / TAU * 65536.0).round() as u32 % 65536;
        Some(MeasuredPolar {
            rho: rho as u16,
            theta: theta as u16,
        })
    }
}

/// I048/070 Mode 3/A code in octal representation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Mode3A {
    /// Code not validated.
    pub v: bool,
    /// Garbled code.
    pub g: bool,
    /// Code not extracted during the last scan (smoothed).
    pub l: bool,
    /// 12-bit code, A4A2A1 B4B2B1 C4C2C1 D4D2D1 (its octal digits are the squawk).
    pub code: u16,
}

impl Mode3A {
    /// The squawk as four octal digits.
    pub fn code_octal(&self) -> String {
        octal_code(self.code)
    }
    fn read(r: &mut Reader<'_>, what: &'static str) -> Result<Self, DecodeError> {
        let v = r.uint(2, what)? as u16;
        Ok(Mode3A {
            v: v & 0x8000 != 0,
            g: v & 0x4000 != 0,
            l: v & 0x2000 != 0,
            code: v & 0x0FFF,
        })
    }
    fn write(&self, out: &mut Vec<u8>, what: &'static str) -> Result<(), EncodeError> {
        let code = check_u(what, u64::from(self.code), 12)?;
        let v = u64::from(self.v) << 15 | u64::from(self.g) << 14 | u64::from(self.l) << 13 | code;
        put_uint(out, v, 2);
        Ok(())
    }
}

/// I048/090 flight level in binary representation (Mode C).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FlightLevel {
    /// Code not validated.
    pub v: bool,
    /// Garbled code.
    pub g: bool,
    /// Flight level in 1/4 FL, 14-bit two's complement (−2048 FL to +2047.75 FL).
    pub quarter_fl: i16,
}

impl FlightLevel {
    /// Flight level (hundreds of feet).
    pub fn flight_level(&self) -> f64 {
        f64::from(self.quarter_fl) / 4.0
    }
    /// Pressure altitude in metres (1 FL = 100 ft).
    pub fn altitude_m(&self) -> f64 {
        f64::from(self.quarter_fl) * 25.0 * FT_M
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let v = r.uint(2, "I048/090")?;
        Ok(FlightLevel {
            v: v & 0x8000 != 0,
            g: v & 0x4000 != 0,
            quarter_fl: sign_extend(v & 0x3FFF, 14) as i16,
        })
    }
    fn write(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let fl = check_i("I048/090 FL", i64::from(self.quarter_fl), 14)?;
        put_uint(
            out,
            u64::from(self.v) << 15 | u64::from(self.g) << 14 | fl,
            2,
        );
        Ok(())
    }
}

/// I048/130 radar plot characteristics (compound item; each subfield optional).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PlotCharacteristics {
    /// SSR plot runlength, 360/2¹³ °.
    pub srl: Option<u8>,
    /// Number of received replies for M(SSR).
    pub srr: Option<u8>,
    /// Amplitude of M(SSR) reply, dBm (signed).
    pub sam: Option<i8>,
    /// Primary plot runlength, 360/2¹³ °.
    pub prl: Option<u8>,
    /// Amplitude of primary plot, dBm (signed).
    pub pam: Option<i8>,
    /// Range difference PSR − SSR, 1/256 NM (signed).
    pub rpd: Option<i8>,
    /// Azimuth difference PSR − SSR, 360/2¹⁴ ° (signed).
    pub apd: Option<i8>,
}

const RUNLENGTH_RAD: f64 = TAU / 8192.0;

impl PlotCharacteristics {
    /// SSR plot runlength in radians.
    pub fn srl_rad(&self) -> Option<f64> {
        self.srl.map(|v| f64::from(v) * RUNLENGTH_RAD)
    }
    /// Primary plot runlength in radians.
    pub fn prl_rad(&self) -> Option<f64> {
        self.prl.map(|v| f64::from(v) * RUNLENGTH_RAD)
    }
    /// Range difference PSR − SSR in metres.
    pub fn rpd_m(&self) -> Option<f64> {
        self.rpd.map(|v| f64::from(v) / 256.0 * NM_M)
    }
    /// Azimuth difference PSR − SSR in radians.
    pub fn apd_rad(&self) -> Option<f64> {
        self.apd.map(|v| f64::from(v) * TAU / 16384.0)
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let at = r.pos();
        let bits = read_fspec(r, 1, "I048/130")?;
        let mut p = PlotCharacteristics::default();
        for i in frns(bits) {
            let v = r.u8("I048/130")?;
            match i {
                1 => p.srl = Some(v),
                2 => p.srr = Some(v),
                3 => p.sam = Some(v as i8),
                4 => p.prl = Some(v),
                5 => p.pam = Some(v as i8),
                6 => p.rpd = Some(v as i8),
                7 => p.apd = Some(v as i8),
                frn => {
                    return Err(DecodeError::UndefinedItem {
                        offset: at,
                        what: "I048/130",
                        frn,
                    })
                }
            }
        }
        Ok(p)
    }
    fn write(&self, out: &mut Vec<u8>) {
        let subs = [
            self.srl,
            self.srr,
            self.sam.map(|v| v as u8),
            self.prl,
            self.pam.map(|v| v as u8),
            self.rpd.map(|v| v as u8),
            self.apd.map(|v| v as u8),
        ];
        let mut bits = 0u64;
        for (i, s) in subs.iter().enumerate() {
            if s.is_some() {
                bits |= 1 << i;
            }
        }
        write_fspec(out, bits);
        out.extend(subs.iter().flatten());
    }
}

/// One I048/250 Mode S MB data entry (the item is a repetitive list of these).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ModeSMb {
    /// 56-bit MB data.
    pub mb_data: u64,
    /// Comm B data buffer store 1 address (4 bits).
    pub bds1: u8,
    /// Comm B data buffer store 2 address (4 bits).
    pub bds2: u8,
}

/// I048/042 calculated position in Cartesian coordinates (radar-centred).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CartesianPosition {
    /// East, 1/128 NM (signed).
    pub x: i16,
    /// North, 1/128 NM (signed).
    pub y: i16,
}

impl CartesianPosition {
    /// East in metres.
    pub fn x_m(&self) -> f64 {
        f64::from(self.x) / 128.0 * NM_M
    }
    /// North in metres.
    pub fn y_m(&self) -> f64 {
        f64::from(self.y) / 128.0 * NM_M
    }
}

/// I048/200 calculated track velocity in polar coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PolarVelocity {
    /// Ground speed, 2⁻¹⁴ NM/s.
    pub groundspeed: u16,
    /// Heading clockwise from north, 360/2¹⁶ °.
    pub heading: u16,
}

impl PolarVelocity {
    /// Ground speed in m/s.
    pub fn groundspeed_mps(&self) -> f64 {
        f64::from(self.groundspeed) / 16384.0 * NM_M
    }
    /// Heading in radians, in [0, 2π).
    pub fn heading_rad(&self) -> f64 {
        f64::from(self.heading) * TAU / 65536.0
    }
}

/// I048/170 track status (extended item), primary part in fields, extensions as seven data
/// bits each.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct TrackStatus {
    /// Tentative track.
    pub cnf: bool,
    /// Type of sensor(s) maintaining the track (2 bits).
    pub rad: u8,
    /// Low confidence in plot to track association.
    pub dou: bool,
    /// Horizontal manoeuvre sensed.
    pub mah: bool,
    /// Climbing / descending mode (2 bits).
    pub cdm: u8,
    /// Extension parts, seven data bits each.
    pub extensions: Vec<u8>,
}

impl TrackStatus {
    fn bit(&self, bit: u8) -> Option<bool> {
        self.extensions.first().map(|e| e & (1 << bit) != 0)
    }
    /// End of track lifetime.
    pub fn tre(&self) -> Option<bool> {
        self.bit(6)
    }
    /// Ghost target track.
    pub fn gho(&self) -> Option<bool> {
        self.bit(5)
    }
    /// Track maintained with information from a neighbour node.
    pub fn sup(&self) -> Option<bool> {
        self.bit(4)
    }
    /// Slant range correction applied (track in the ground plane).
    pub fn tcc(&self) -> Option<bool> {
        self.bit(3)
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let mut parts = read_extents(r, "I048/170")?;
        let p = parts.remove(0);
        Ok(TrackStatus {
            cnf: p & 0x40 != 0,
            rad: (p >> 4) & 0b11,
            dou: p & 0x08 != 0,
            mah: p & 0x04 != 0,
            cdm: p & 0b11,
            extensions: parts,
        })
    }
    fn write(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let rad = check_u("I048/170 RAD", u64::from(self.rad), 2)? as u8;
        let cdm = check_u("I048/170 CDM", u64::from(self.cdm), 2)? as u8;
        let primary = u8::from(self.cnf) << 6
            | rad << 4
            | u8::from(self.dou) << 3
            | u8::from(self.mah) << 2
            | cdm;
        let mut parts = Vec::with_capacity(1 + self.extensions.len());
        parts.push(primary);
        parts.extend_from_slice(&self.extensions);
        write_extents(out, &parts, "I048/170 extension")
    }
}

/// I048/230 communications / ACAS capability and flight status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CommsCapability {
    /// Communications capability of the transponder (3 bits).
    pub com: u8,
    /// Flight status (3 bits).
    pub stat: u8,
    /// SI/II transponder capability.
    pub si: bool,
    /// Mode S specific service capability.
    pub mssc: bool,
    /// Altitude reporting capability (25 ft when set, else 100 ft).
    pub arc: bool,
    /// Aircraft identification capability.
    pub aic: bool,
    /// BDS 1,0 bit 16.
    pub b1a: bool,
    /// BDS 1,0 bits 37/40 (4 bits).
    pub b1b: u8,
}

impl CommsCapability {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let v = r.uint(2, "I048/230")? as u16;
        Ok(CommsCapability {
            com: (v >> 13) as u8 & 0b111,
            stat: (v >> 10) as u8 & 0b111,
            si: v & 0x0200 != 0,
            mssc: v & 0x0080 != 0,
            arc: v & 0x0040 != 0,
            aic: v & 0x0020 != 0,
            b1a: v & 0x0010 != 0,
            b1b: v as u8 & 0x0F,
        })
    }
    fn write(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let com = check_u("I048/230 COM", u64::from(self.com), 3)?;
        let stat = check_u("I048/230 STAT", u64::from(self.stat), 3)?;
        let b1b = check_u("I048/230 B1B", u64::from(self.b1b), 4)?;
        let v = com << 13
            | stat << 10
            | u64::from(self.si) << 9
            | u64::from(self.mssc) << 7
            | u64::from(self.arc) << 6
            | u64::from(self.aic) << 5
            | u64::from(self.b1a) << 4
            | b1b;
        put_uint(out, v, 2);
        Ok(())
    }
}

/// One CAT048 record. `None` is an absent item.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct Cat048Record {
    /// I048/010 data source identifier.
    pub data_source: Option<SacSic>,
    /// I048/140 time of day.
    pub time_of_day: Option<TimeOfDay>,
    /// I048/020 target report descriptor.
    pub report_descriptor: Option<ReportDescriptor>,
    /// I048/040 measured position (polar).
    pub polar: Option<MeasuredPolar>,
    /// I048/070 Mode 3/A code.
    pub mode_3a: Option<Mode3A>,
    /// I048/090 flight level.
    pub flight_level: Option<FlightLevel>,
    /// I048/130 radar plot characteristics.
    pub plot_characteristics: Option<PlotCharacteristics>,
    /// I048/220 aircraft address (24 bits).
    pub aircraft_address: Option<u32>,
    /// I048/240 aircraft identification.
    pub aircraft_id: Option<Callsign>,
    /// I048/250 Mode S MB data.
    pub mode_s_mb: Option<Vec<ModeSMb>>,
    /// I048/161 track number (12 bits).
    pub track_number: Option<u16>,
    /// I048/042 calculated position (Cartesian).
    pub cartesian: Option<CartesianPosition>,
    /// I048/200 calculated track velocity (polar).
    pub velocity: Option<PolarVelocity>,
    /// I048/170 track status.
    pub track_status: Option<TrackStatus>,
    /// I048/230 communications / ACAS capability and flight status.
    pub comms: Option<CommsCapability>,
    /// Special purpose field content (without its length octet).
    pub special_purpose: Option<Vec<u8>>,
    /// Reserved expansion field content (without its length octet).
    pub reserved_expansion: Option<Vec<u8>>,
    /// Items not decoded here (210, 030, 080, 100, 110, 120, 260, 055, 050, 065, 060), as
    /// their bytes, in FRN order.
    pub other: Vec<RawItem>,
}

const F1: Format = Format::Fixed(1);

pub(crate) static UAP: Uap = Uap {
    category: "CAT048",
    fspec_what: "CAT048 FSPEC",
    slots: &[
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Typed,
        Slot::Raw("I048/210", Format::Fixed(4)),
        Slot::Raw("I048/030", Format::RepetitiveFx(1)),
        Slot::Raw("I048/080", Format::Fixed(2)),
        Slot::Raw("I048/100", Format::Fixed(4)),
        Slot::Raw("I048/110", Format::Fixed(2)),
        Slot::Raw(
            "I048/120",
            Format::Compound {
                max_fspec: 1,
                subfields: &[Some(Format::Fixed(2)), Some(Format::Repetitive(6))],
            },
        ),
        Slot::Typed,
        Slot::Raw("I048/260", Format::Fixed(7)),
        Slot::Raw("I048/055", F1),
        Slot::Raw("I048/050", Format::Fixed(2)),
        Slot::Raw("I048/065", F1),
        Slot::Raw("I048/060", Format::Fixed(2)),
        Slot::Typed,
        Slot::Typed,
    ],
};

impl Cat048Record {
    /// Time of day in seconds since midnight, if present.
    pub fn time_of_day_s(&self) -> Option<f64> {
        self.time_of_day.map(|t| t.seconds())
    }

    /// A raw item kept for `frn`, if any.
    pub fn raw_item(&self, frn: u8) -> Option<&RawItem> {
        self.other.iter().find(|i| i.frn == frn)
    }

    pub(crate) fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let at = r.pos();
        let bits = read_fspec(r, UAP.max_fspec(), UAP.fspec_what)?;
        let mut rec = Cat048Record::default();
        for frn in frns(bits) {
            match frn {
                1 => rec.data_source = Some(SacSic::read(r, "I048/010")?),
                2 => rec.time_of_day = Some(TimeOfDay::read(r, "I048/140")?),
                3 => rec.report_descriptor = Some(ReportDescriptor::read(r)?),
                4 => {
                    let b = r.take(4, "I048/040")?;
                    rec.polar = Some(MeasuredPolar {
                        rho: u16::from_be_bytes([b[0], b[1]]),
                        theta: u16::from_be_bytes([b[2], b[3]]),
                    })
                }
                5 => rec.mode_3a = Some(Mode3A::read(r, "I048/070")?),
                6 => rec.flight_level = Some(FlightLevel::read(r)?),
                7 => rec.plot_characteristics = Some(PlotCharacteristics::read(r)?),
                8 => rec.aircraft_address = Some(r.uint(3, "I048/220")? as u32),
                9 => rec.aircraft_id = Some(Callsign(r.uint(6, "I048/240")?)),
                10 => {
                    let n = r.u8("I048/250")? as usize;
                    let data = r.take(8 * n, "I048/250")?;
                    rec.mode_s_mb = Some(
                        data.chunks_exact(8)
                            .map(|c| ModeSMb {
                                mb_data: be_uint(&c[..7]),
                                bds1: c[7] >> 4,
                                bds2: c[7] & 0x0F,
                            })
                            .collect(),
                    );
                }
                11 => rec.track_number = Some(r.uint(2, "I048/161")? as u16 & 0x0FFF),
                12 => {
                    let b = r.take(4, "I048/042")?;
                    rec.cartesian = Some(CartesianPosition {
                        x: i16::from_be_bytes([b[0], b[1]]),
                        y: i16::from_be_bytes([b[2], b[3]]),
                    })
                }
                13 => {
                    let b = r.take(4, "I048/200")?;
                    rec.velocity = Some(PolarVelocity {
                        groundspeed: u16::from_be_bytes([b[0], b[1]]),
                        heading: u16::from_be_bytes([b[2], b[3]]),
                    })
                }
                14 => rec.track_status = Some(TrackStatus::read(r)?),
                21 => rec.comms = Some(CommsCapability::read(r)?),
                27 => rec.special_purpose = Some(read_explicit(r, "I048/SP")?.to_vec()),
                28 => rec.reserved_expansion = Some(read_explicit(r, "I048/RE")?.to_vec()),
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
            let present = match frn {
                1 => put_opt(&self.data_source, b, |v, b| {
                    v.write(b);
                    Ok(())
                })?,
                2 => put_opt(&self.time_of_day, b, |t, b| t.write(b, "I048/140"))?,
                3 => put_opt(&self.report_descriptor, b, |v, b| v.write(b))?,
                4 => put_opt(&self.polar, b, |p, b| {
                    b.extend_from_slice(&p.rho.to_be_bytes());
                    b.extend_from_slice(&p.theta.to_be_bytes());
                    Ok(())
                })?,
                5 => put_opt(&self.mode_3a, b, |v, b| v.write(b, "I048/070 code"))?,
                6 => put_opt(&self.flight_level, b, |v, b| v.write(b))?,
                7 => put_opt(&self.plot_characteristics, b, |v, b| {
                    v.write(b);
                    Ok(())
                })?,
                8 => put_opt(&self.aircraft_address, b, |a, b| {
                    put_uint(b, check_u("I048/220", u64::from(*a), 24)?, 3);
                    Ok(())
                })?,
                9 => put_opt(&self.aircraft_id, b, |c, b| {
                    put_uint(b, check_u("I048/240", c.0, 48)?, 6);
                    Ok(())
                })?,
                10 => put_opt(&self.mode_s_mb, b, |list, b| {
                    b.push(rep_count("I048/250", list.len())?);
                    for m in list {
                        put_uint(b, check_u("I048/250 MB data", m.mb_data, 56)?, 7);
                        let b1 = check_u("I048/250 BDS1", u64::from(m.bds1), 4)? as u8;
                        let b2 = check_u("I048/250 BDS2", u64::from(m.bds2), 4)? as u8;
                        b.push(b1 << 4 | b2);
                    }
                    Ok(())
                })?,
                11 => put_opt(&self.track_number, b, |t, b| {
                    put_uint(b, check_u("I048/161", u64::from(*t), 12)?, 2);
                    Ok(())
                })?,
                12 => put_opt(&self.cartesian, b, |p, b| {
                    b.extend_from_slice(&p.x.to_be_bytes());
                    b.extend_from_slice(&p.y.to_be_bytes());
                    Ok(())
                })?,
                13 => put_opt(&self.velocity, b, |v, b| {
                    b.extend_from_slice(&v.groundspeed.to_be_bytes());
                    b.extend_from_slice(&v.heading.to_be_bytes());
                    Ok(())
                })?,
                14 => put_opt(&self.track_status, b, |v, b| v.write(b))?,
                21 => put_opt(&self.comms, b, |v, b| v.write(b))?,
                27 => put_opt(&self.special_purpose, b, |c, b| {
                    write_explicit(b, c, "I048/SP")
                })?,
                28 => put_opt(&self.reserved_expansion, b, |c, b| {
                    write_explicit(b, c, "I048/RE")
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
