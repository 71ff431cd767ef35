//! Items and units that several categories share: SAC/SIC, time of day, the ICAO 6-bit
//! character set, Mode 3/A codes, and items kept undecoded.

use crate::codec::{check_u, Reader};
use crate::error::{DecodeError, EncodeError};

/// Metres in one nautical mile (exact, by definition).
pub const NM_M: f64 = 1852.0;
/// Metres in one foot (exact, by definition).
pub const FT_M: f64 = 0.3048;
/// Metres per second in one knot.
pub const KT_MPS: f64 = 1852.0 / 3600.0;
/// Radians in one degree.
pub const DEG_RAD: f64 = std::f64::consts::PI / 180.0;
/// Nanoseconds in one LSB (1/128 s) of an ASTERIX time of day: exact.
pub const TOD_LSB_NS: u64 = 7_812_500;
/// Seconds in a day; a time of day must be below this.
pub const DAY_S: u32 = 86_400;

/// Data source identifier (I0xx/010): system area code and system identification code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct SacSic {
    pub sac: u8,
    pub sic: u8,
}

impl SacSic {
    pub fn new(sac: u8, sic: u8) -> Self {
        SacSic { sac, sic }
    }

    pub(crate) fn read(r: &mut Reader<'_>, what: &'static str) -> Result<Self, DecodeError> {
        let b = r.take(2, what)?;
        Ok(SacSic {
            sac: b[0],
            sic: b[1],
        })
    }

    pub(crate) fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&[self.sac, self.sic]);
    }
}

/// Time of day in 1/128 s since midnight UTC (I048/140, I034/030, I062/070): a 24-bit
/// raw count. Values of a day or more (raw ≥ 86400 × 128) are representable on the wire
/// but not valid; [`TimeOfDay::is_valid`] tells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct TimeOfDay(pub u32);

impl TimeOfDay {
    /// Largest raw value that is a valid time of day (just under 24 h).
    pub const MAX_VALID_RAW: u32 = DAY_S * 128 - 1;

    /// Seconds since midnight.
    pub fn seconds(&self) -> f64 {
        f64::from(self.0) / 128.0
    }

    /// Nanoseconds since midnight (exact: one LSB is 7 812 500 ns).
    pub fn nanos(&self) -> u64 {
        u64::from(self.0) * TOD_LSB_NS
    }

    /// Whether the value is below 24 h.
    pub fn is_valid(&self) -> bool {
        self.0 <= Self::MAX_VALID_RAW
    }

    /// Nearest raw value to `seconds` since midnight; `None` outside [0, 86400) or NaN.
    pub fn from_seconds(seconds: f64) -> Option<Self> {
        let raw = (seconds * 128.0).round();
        if raw >= 0.0 && raw <= f64::from(Self::MAX_VALID_RAW) {
            Some(TimeOfDay(raw as u32))
        } else {
            None
        }
    }

    pub(crate) fn read(r: &mut Reader<'_>, what: &'static str) -> Result<Self, DecodeError> {
        Ok(TimeOfDay(r.uint(3, what)? as u32))
    }

    pub(crate) fn write(&self, out: &mut Vec<u8>, what: &'static str) -> Result<(), EncodeError> {
        let v = check_u(what, u64::from(self.0), 24)?;
        crate::codec::put_uint(out, v, 3);
        Ok(())
    }
}

/// Eight characters of the ICAO 6-bit set (I048/240, I062/245, I062/380 ID): a 48-bit raw
/// value, first character in the most significant bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Callsign(pub u64);

impl Callsign {
    /// The eight 6-bit character codes, first character first.
    pub fn codes(&self) -> [u8; 8] {
        let mut c = [0u8; 8];
        for (i, slot) in c.iter_mut().enumerate() {
            *slot = ((self.0 >> (42 - 6 * i)) & 0x3F) as u8;
        }
        c
    }

    /// The text, trailing spaces kept. A code outside the ICAO set (A–Z = 1–26, space =
    /// 32, 0–9 = 48–57) shows as `?`.
    pub fn text(&self) -> String {
        self.codes()
            .iter()
            .map(|&c| match c {
                1..=26 => char::from(b'A' + c - 1),
                32 => ' ',
                48..=57 => char::from(b'0' + c - 48),
                _ => '?',
            })
            .collect()
    }

    /// Encodes up to eight characters of A–Z, 0–9 and space, padding with spaces.
    pub fn from_text(text: &str) -> Result<Self, EncodeError> {
        let mut raw = 0u64;
        let chars: Vec<char> = text.chars().collect();
        if chars.len() > 8 {
            return Err(EncodeError::OutOfRange {
                what: "callsign length",
                value: chars.len() as i64,
                min: 0,
                max: 8,
            });
        }
        for i in 0..8 {
            let ch = chars.get(i).copied().unwrap_or(' ');
            let code = match ch {
                'A'..='Z' => ch as u64 - 'A' as u64 + 1,
                ' ' => 32,
                '0'..='9' => ch as u64 - '0' as u64 + 48,
                _ => {
                    return Err(EncodeError::OutOfRange {
                        what: "callsign character (A-Z, 0-9, space)",
                        value: ch as i64,
                        min: 0,
                        max: 0,
                    })
                }
            };
            raw = (raw << 6) | code;
        }
        Ok(Callsign(raw))
    }
}

/// The four octal digits of a 12-bit Mode 3/A (or Mode 2) code, e.g. `"7700"`.
pub fn octal_code(code: u16) -> String {
    format!("{:04o}", code & 0x0FFF)
}

/// The 12-bit raw value of a code given as four octal digits.
pub fn code_from_octal(text: &str) -> Option<u16> {
    if text.len() != 4 || !text.bytes().all(|b| (b'0'..=b'7').contains(&b)) {
        return None;
    }
    u16::from_str_radix(text, 8).ok()
}

/// An item kept as its exact bytes because this codec does not decode it: it was skipped
/// by its declared structure and is written back unchanged when the record is encoded.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RawItem {
    /// Field reference number (position in the category's UAP, from 1).
    pub frn: u8,
    /// The item's bytes as on the wire.
    pub data: Vec<u8>,
}

/// A compound subfield kept as its exact bytes (e.g. I062/380 subfields without typed
/// fields).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RawSubfield {
    /// Position in the compound item's FSPEC, from 1.
    pub index: u8,
    /// The subfield's bytes as on the wire.
    pub data: Vec<u8>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn callsign_text() {
        let c = Callsign::from_text("KLM123").unwrap();
        assert_eq!(c.text(), "KLM123  ");
        assert_eq!(Callsign::from_text(&c.text()).unwrap(), c);
        assert!(Callsign::from_text("klm").is_err());
        assert!(Callsign::from_text("ABCDEFGHI").is_err());
        assert_eq!(Callsign(0).text(), "????????");
    }

    #[test]
    fn octal_codes() {
        assert_eq!(octal_code(0o7700), "7700");
        assert_eq!(code_from_octal("7700"), Some(0o7700));
        assert_eq!(code_from_octal("7800"), None);
        assert_eq!(code_from_octal("770"), None);
    }

    #[test]
    fn time_of_day() {
        assert_eq!(TimeOfDay(128).nanos(), 1_000_000_000);
        assert_eq!(
            TimeOfDay::from_seconds(86_399.99),
            Some(TimeOfDay(86_400 * 128 - 1))
        );
        assert_eq!(TimeOfDay::from_seconds(86_400.0), None);
        assert_eq!(TimeOfDay::from_seconds(f64::NAN), None);
        assert!(!TimeOfDay(86_400 * 128).is_valid());
    }
}
