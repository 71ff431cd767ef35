//! CAT034, monoradar service messages: north marker, sector crossing, system configuration
//! and processing mode, message counts, site position, collimation error (edition 1.29
//! layout).
//!
//! UAP: 010, 000, 030, 020, 041, 050, 060 | 070, 100, 110, 120, 090, RE, SP. Every item is
//! typed.

use crate::codec::{
    check_i, check_u, frns, put_opt, put_uint, read_explicit, read_fspec, rep_count, sign_extend,
    write_explicit, write_fspec, Reader,
};
use crate::common::{SacSic, TimeOfDay, DEG_RAD, NM_M};
use crate::error::{DecodeError, EncodeError};
use std::f64::consts::TAU;

/// Category number.
pub const CATEGORY: u8 = 34;

/// I034/000 message types.
pub mod message_type {
    /// North marker: the antenna passed north.
    pub const NORTH_MARKER: u8 = 1;
    /// Sector crossing: the antenna passed the sector boundary in I034/020.
    pub const SECTOR_CROSSING: u8 = 2;
    /// Geographical filtering.
    pub const GEOGRAPHICAL_FILTERING: u8 = 3;
    /// Jamming strobe.
    pub const JAMMING_STROBE: u8 = 4;
    /// Solar storm.
    pub const SOLAR_STORM: u8 = 5;
    /// SSR jamming strobe.
    pub const SSR_JAMMING_STROBE: u8 = 6;
    /// Mode S jamming strobe.
    pub const MODE_S_JAMMING_STROBE: u8 = 7;
}

/// I034/050 system configuration and status (compound item). Each subfield is kept as its
/// raw octets; accessors name the COM bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SystemConfiguration {
    /// Common part: NOGO, RDPC, RDPR, OVL RDP, OVL XMT, MSC, TSV, spare.
    pub com: Option<u8>,
    /// Specific status of the PSR sensor: ANT, CH-A/B (2), OVL, MSC, spare.
    pub psr: Option<u8>,
    /// Specific status of the SSR sensor: ANT, CH-A/B (2), OVL, MSC, spare.
    pub ssr: Option<u8>,
    /// Specific status of the Mode S sensor (16 bits).
    pub mds: Option<u16>,
}

impl SystemConfiguration {
    fn com_bit(&self, bit: u8) -> Option<bool> {
        self.com.map(|c| c & (1 << bit) != 0)
    }
    /// System inhibited (not to be used for operations).
    pub fn nogo(&self) -> Option<bool> {
        self.com_bit(7)
    }
    /// RDP chain 2 selected.
    pub fn rdpc(&self) -> Option<bool> {
        self.com_bit(6)
    }
    /// RDP reset event.
    pub fn rdpr(&self) -> Option<bool> {
        self.com_bit(5)
    }
    /// RDP overloaded.
    pub fn ovl_rdp(&self) -> Option<bool> {
        self.com_bit(4)
    }
    /// Transmission subsystem overloaded.
    pub fn ovl_xmt(&self) -> Option<bool> {
        self.com_bit(3)
    }
    /// Monitoring system disconnected.
    pub fn msc(&self) -> Option<bool> {
        self.com_bit(2)
    }
    /// Time source invalid.
    pub fn tsv(&self) -> Option<bool> {
        self.com_bit(1)
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let at = r.pos();
        let bits = read_fspec(r, 1, "I034/050")?;
        let mut s = SystemConfiguration::default();
        for i in frns(bits) {
            match i {
                1 => s.com = Some(r.u8("I034/050 COM")?),
                4 => s.psr = Some(r.u8("I034/050 PSR")?),
                5 => s.ssr = Some(r.u8("I034/050 SSR")?),
                6 => s.mds = Some(r.uint(2, "I034/050 MDS")? as u16),
                frn => {
                    return Err(DecodeError::UndefinedItem {
                        offset: at,
                        what: "I034/050",
                        frn,
                    })
                }
            }
        }
        Ok(s)
    }

    fn write(&self, out: &mut Vec<u8>) {
        let bits = u64::from(self.com.is_some())
            | u64::from(self.psr.is_some()) << 3
            | u64::from(self.ssr.is_some()) << 4
            | u64::from(self.mds.is_some()) << 5;
        write_fspec(out, bits);
        out.extend(self.com);
        out.extend(self.psr);
        out.extend(self.ssr);
        if let Some(m) = self.mds {
            out.extend_from_slice(&m.to_be_bytes());
        }
    }
}

/// I034/060 system processing mode (compound item), subfields as raw octets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ProcessingMode {
    /// Common part: spare, RED-RDP (3), RED-XMT (3), spare.
    pub com: Option<u8>,
    /// PSR: POL, RED-RAD (3), STC (2), spare.
    pub psr: Option<u8>,
    /// SSR: RED-RAD (3), spare.
    pub ssr: Option<u8>,
    /// Mode S: RED-RAD (3), CLU, spare.
    pub mds: Option<u8>,
}

impl ProcessingMode {
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let at = r.pos();
        let bits = read_fspec(r, 1, "I034/060")?;
        let mut s = ProcessingMode::default();
        for i in frns(bits) {
            let slot = match i {
                1 => &mut s.com,
                4 => &mut s.psr,
                5 => &mut s.ssr,
                6 => &mut s.mds,
                frn => {
                    return Err(DecodeError::UndefinedItem {
                        offset: at,
                        what: "I034/060",
                        frn,
                    })
                }
            };
            *slot = Some(r.u8("I034/060")?);
        }
        Ok(s)
    }

    fn write(&self, out: &mut Vec<u8>) {
        let bits = u64::from(self.com.is_some())
            | u64::from(self.psr.is_some()) << 3
            | u64::from(self.ssr.is_some()) << 4
            | u64::from(self.mds.is_some()) << 5;
        write_fspec(out, bits);
        out.extend([self.com, self.psr, self.ssr, self.mds].iter().flatten());
    }
}

/// One I034/070 message count entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MessageCount {
    /// Type of message counter (5 bits).
    pub typ: u8,
    /// Counter value (11 bits).
    pub count: u16,
}

/// I034/100 generic polar window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PolarWindow {
    /// Range start, 1/256 NM.
    pub rho_start: u16,
    /// Range end, 1/256 NM.
    pub rho_end: u16,
    /// Azimuth start, 360/2¹⁶ °.
    pub theta_start: u16,
    /// Azimuth end, 360/2¹⁶ °.
    pub theta_end: u16,
}

impl PolarWindow {
    /// Range start in metres.
    pub fn rho_start_m(&self) -> f64 {
        f64::from(self.rho_start) / 256.0 * NM_M
    }
    /// Range end in metres.
    pub fn rho_end_m(&self) -> f64 {
        f64::from(self.rho_end) / 256.0 * NM_M
    }
    /// Azimuth start in radians.
    pub fn theta_start_rad(&self) -> f64 {
        f64::from(self.theta_start) * TAU / 65536.0
    }
    /// Azimuth end in radians.
    pub fn theta_end_rad(&self) -> f64 {
        f64::from(self.theta_end) * TAU / 65536.0
    }
}

/// I034/120 3D position of the data source (WGS-84).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SitePosition {
    /// Height above WGS-84, m (signed 16 bits).
    pub height: i16,
    /// Latitude, 180/2²³ ° (24-bit two's complement).
    pub lat: i32,
    /// Longitude, 180/2²³ ° (24-bit two's complement).
    pub lon: i32,
}

const LATLON23_DEG: f64 = 180.0 / 8_388_608.0;

impl SitePosition {
    /// Height in metres.
    pub fn height_m(&self) -> f64 {
        f64::from(self.height)
    }
    /// Latitude in radians.
    pub fn lat_rad(&self) -> f64 {
        f64::from(self.lat) * LATLON23_DEG * DEG_RAD
    }
    /// Longitude in radians.
    pub fn lon_rad(&self) -> f64 {
        f64::from(self.lon) * LATLON23_DEG * DEG_RAD
    }
    /// Nearest raw values to a position in degrees and metres; `None` if out of range.
    pub fn from_deg(lat_deg: f64, lon_deg: f64, height_m: f64) -> Option<Self> {
        let lat = (lat_deg / LATLON23_DEG).round();
        let lon = (lon_deg / LATLON23_DEG).round();
        let h = height_m.round();
        let r24 = -8_388_608.0..=8_388_607.0;
        if !r24.contains(&lat) || !r24.contains(&lon) || !(-32768.0..=32767.0).contains(&h) {
            return None;
        }
        Some(SitePosition {
            height: h as i16,
            lat: lat as i32,
            lon: lon as i32,
        })
    }
}

/// I034/090 collimation error: the radar's own reported alignment correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CollimationError {
    /// Range error, 1/128 NM (signed).
    pub range: i8,
    /// Azimuth error, 360/2¹⁴ ° (signed).
    pub azimuth: i8,
}

impl CollimationError {
    /// Range error in metres.
    pub fn range_m(&self) -> f64 {
        f64::from(self.range) / 128.0 * NM_M
    }
    /// Azimuth error in radians.
    pub fn azimuth_rad(&self) -> f64 {
        f64::from(self.azimuth) * TAU / 16384.0
    }
}

/// One CAT034 record. `None` is an absent item.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct Cat034Record {
    /// I034/010 data source identifier.
    pub data_source: Option<SacSic>,
    /// I034/000 message type (see [`message_type`]).
    pub message_type: Option<u8>,
    /// I034/030 time of day.
    pub time_of_day: Option<TimeOfDay>,
    /// I034/020 sector number: azimuth of the sector boundary, 360/2⁸ °.
    pub sector_number: Option<u8>,
    /// I034/041 antenna rotation period, 1/128 s.
    pub antenna_rotation_period: Option<u16>,
    /// I034/050 system configuration and status.
    pub system_configuration: Option<SystemConfiguration>,
    /// I034/060 system processing mode.
    pub processing_mode: Option<ProcessingMode>,
    /// I034/070 message count values.
    pub message_counts: Option<Vec<MessageCount>>,
    /// I034/100 generic polar window.
    pub polar_window: Option<PolarWindow>,
    /// I034/110 data filter type.
    pub data_filter: Option<u8>,
    /// I034/120 3D position of the data source.
    pub site_position: Option<SitePosition>,
    /// I034/090 collimation error.
    pub collimation_error: Option<CollimationError>,
    /// Reserved expansion field content (without its length octet).
    pub reserved_expansion: Option<Vec<u8>>,
    /// Special purpose field content (without its length octet).
    pub special_purpose: Option<Vec<u8>>,
}

/// FSPEC octets of CAT034 (14 FRNs).
const MAX_FSPEC: usize = 2;

impl Cat034Record {
    /// Time of day in seconds since midnight, if present.
    pub fn time_of_day_s(&self) -> Option<f64> {
        self.time_of_day.map(|t| t.seconds())
    }
    /// Sector boundary azimuth in radians (I034/020), if present.
    pub fn sector_azimuth_rad(&self) -> Option<f64> {
        self.sector_number.map(|s| f64::from(s) * TAU / 256.0)
    }
    /// Antenna rotation period in seconds (I034/041), if present.
    pub fn antenna_rotation_period_s(&self) -> Option<f64> {
        self.antenna_rotation_period.map(|p| f64::from(p) / 128.0)
    }
    /// Whether this is a north marker message.
    pub fn is_north_marker(&self) -> bool {
        self.message_type == Some(message_type::NORTH_MARKER)
    }

    pub(crate) fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let bits = read_fspec(r, MAX_FSPEC, "CAT034 FSPEC")?;
        let mut rec = Cat034Record::default();
        for frn in frns(bits) {
            match frn {
                1 => rec.data_source = Some(SacSic::read(r, "I034/010")?),
                2 => rec.message_type = Some(r.u8("I034/000")?),
                3 => rec.time_of_day = Some(TimeOfDay::read(r, "I034/030")?),
                4 => rec.sector_number = Some(r.u8("I034/020")?),
                5 => rec.antenna_rotation_period = Some(r.uint(2, "I034/041")? as u16),
                6 => rec.system_configuration = Some(SystemConfiguration::read(r)?),
                7 => rec.processing_mode = Some(ProcessingMode::read(r)?),
                8 => {
                    let n = r.u8("I034/070")? as usize;
                    let data = r.take(2 * n, "I034/070")?;
                    rec.message_counts = Some(
                        data.chunks_exact(2)
                            .map(|c| MessageCount {
                                typ: c[0] >> 3,
                                count: u16::from_be_bytes([c[0], c[1]]) & 0x07FF,
                            })
                            .collect(),
                    );
                }
                9 => {
                    let b = r.take(8, "I034/100")?;
                    let w = |i: usize| u16::from_be_bytes([b[i], b[i + 1]]);
                    rec.polar_window = Some(PolarWindow {
                        rho_start: w(0),
                        rho_end: w(2),
                        theta_start: w(4),
                        theta_end: w(6),
                    });
                }
                10 => rec.data_filter = Some(r.u8("I034/110")?),
                11 => {
                    let b = r.take(8, "I034/120")?;
                    let l24 =
                        |i: usize| sign_extend(crate::codec::be_uint(&b[i..i + 3]), 24) as i32;
                    rec.site_position = Some(SitePosition {
                        height: i16::from_be_bytes([b[0], b[1]]),
                        lat: l24(2),
                        lon: l24(5),
                    });
                }
                12 => {
                    let b = r.take(2, "I034/090")?;
                    rec.collimation_error = Some(CollimationError {
                        range: b[0] as i8,
                        azimuth: b[1] as i8,
                    });
                }
                13 => rec.reserved_expansion = Some(read_explicit(r, "I034/RE")?.to_vec()),
                // FRN 14 is the last of two FSPEC octets: nothing else can be announced.
                _ => rec.special_purpose = Some(read_explicit(r, "I034/SP")?.to_vec()),
            }
        }
        Ok(rec)
    }

    /// Appends the record's bytes (FSPEC and items in UAP order) to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let mut bits = 0u64;
        let mut body = Vec::with_capacity(32);
        let b = &mut body;
        let present = [
            put_opt(&self.data_source, b, |v, b| {
                v.write(b);
                Ok(())
            })?,
            put_opt(&self.message_type, b, |v, b| {
                b.push(*v);
                Ok(())
            })?,
            put_opt(&self.time_of_day, b, |v, b| v.write(b, "I034/030"))?,
            put_opt(&self.sector_number, b, |v, b| {
                b.push(*v);
                Ok(())
            })?,
            put_opt(&self.antenna_rotation_period, b, |v, b| {
                b.extend_from_slice(&v.to_be_bytes());
                Ok(())
            })?,
            put_opt(&self.system_configuration, b, |v, b| {
                v.write(b);
                Ok(())
            })?,
            put_opt(&self.processing_mode, b, |v, b| {
                v.write(b);
                Ok(())
            })?,
            put_opt(&self.message_counts, b, |list, b| {
                b.push(rep_count("I034/070", list.len())?);
                for m in list {
                    let typ = check_u("I034/070 TYP", u64::from(m.typ), 5)?;
                    let count = check_u("I034/070 COUNT", u64::from(m.count), 11)?;
                    put_uint(b, typ << 11 | count, 2);
                }
                Ok(())
            })?,
            put_opt(&self.polar_window, b, |w, b| {
                for v in [w.rho_start, w.rho_end, w.theta_start, w.theta_end] {
                    b.extend_from_slice(&v.to_be_bytes());
                }
                Ok(())
            })?,
            put_opt(&self.data_filter, b, |v, b| {
                b.push(*v);
                Ok(())
            })?,
            put_opt(&self.site_position, b, |p, b| {
                b.extend_from_slice(&p.height.to_be_bytes());
                put_uint(b, check_i("I034/120 LAT", i64::from(p.lat), 24)?, 3);
                put_uint(b, check_i("I034/120 LON", i64::from(p.lon), 24)?, 3);
                Ok(())
            })?,
            put_opt(&self.collimation_error, b, |c, b| {
                b.extend_from_slice(&[c.range as u8, c.azimuth as u8]);
                Ok(())
            })?,
            put_opt(&self.reserved_expansion, b, |c, b| {
                write_explicit(b, c, "I034/RE")
            })?,
            put_opt(&self.special_purpose, b, |c, b| {
                write_explicit(b, c, "I034/SP")
            })?,
        ];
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
