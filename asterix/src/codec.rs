//! Byte-level machinery shared by the categories: a bounds-checked reader that reports
//! offsets, the FSPEC, the structural formats that let any item be skipped by its declared
//! length (fixed, extended, repetitive, compound, explicit), and the encoding helpers that
//! refuse values which do not fit their field.

use crate::error::{DecodeError, EncodeError};

/// Bounds-checked reader over `buf[pos..end]`; offsets in errors are indexes into `buf`.
#[derive(Debug, Clone)]
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    end: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(buf: &'a [u8], pos: usize, end: usize) -> Self {
        let end = end.min(buf.len());
        Reader {
            buf,
            pos: pos.min(end),
            end,
        }
    }

    pub(crate) fn pos(&self) -> usize {
        self.pos
    }

    pub(crate) fn remaining(&self) -> usize {
        self.end - self.pos
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.pos >= self.end
    }

    pub(crate) fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                offset: self.pos,
                what,
                needed: n,
                available: self.remaining(),
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    pub(crate) fn u8(&mut self, what: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take(1, what)?[0])
    }

    /// Big-endian unsigned integer of `n` (at most 8) octets.
    pub(crate) fn uint(&mut self, n: usize, what: &'static str) -> Result<u64, DecodeError> {
        Ok(be_uint(self.take(n, what)?))
    }

    /// The bytes from `start` to the current position.
    pub(crate) fn since(&self, start: usize) -> &'a [u8] {
        &self.buf[start..self.pos]
    }
}

/// Big-endian unsigned value of up to 8 octets.
pub(crate) fn be_uint(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0u64, |acc, &b| (acc << 8) | u64::from(b))
}

/// Two's complement value of the low `bits` bits of `raw`.
pub(crate) fn sign_extend(raw: u64, bits: u32) -> i64 {
    let shift = 64 - bits;
    ((raw << shift) as i64) >> shift
}

/// Appends the low `octets` octets of `value`, big-endian.
pub(crate) fn put_uint(out: &mut Vec<u8>, value: u64, octets: usize) {
    for i in (0..octets).rev() {
        out.push((value >> (8 * i)) as u8);
    }
}

/// `value` if it fits an unsigned field of `bits` bits.
pub(crate) fn check_u(what: &'static str, value: u64, bits: u32) -> Result<u64, EncodeError> {
    let max = if bits >= 64 {
        u64::MAX
    } else {
        (1u64 << bits) - 1
    };
    if value > max {
        return Err(EncodeError::OutOfRange {
            what,
            value: i64::try_from(value).unwrap_or(i64::MAX),
            min: 0,
            max: i64::try_from(max).unwrap_or(i64::MAX),
        });
    }
    Ok(value)
}

/// Two's complement bits of `value` if it fits a signed field of `bits` bits.
pub(crate) fn check_i(what: &'static str, value: i64, bits: u32) -> Result<u64, EncodeError> {
    let min = -(1i64 << (bits - 1));
    let max = (1i64 << (bits - 1)) - 1;
    if value < min || value > max {
        return Err(EncodeError::OutOfRange {
            what,
            value,
            min,
            max,
        });
    }
    Ok((value as u64) & ((1u64 << bits) - 1))
}

/// Reads an FSPEC of at most `max_octets` octets. Bit `i` of the result is FRN `i + 1`
/// (7 items per octet, the lowest bit of each octet is FX).
pub(crate) fn read_fspec(
    r: &mut Reader<'_>,
    max_octets: usize,
    what: &'static str,
) -> Result<u64, DecodeError> {
    let mut bits = 0u64;
    for n in 0..max_octets {
        let at = r.pos();
        let octet = r.u8(what)?;
        for i in 0..7 {
            if octet & (0x80 >> i) != 0 {
                bits |= 1 << (n * 7 + i);
            }
        }
        if octet & 1 == 0 {
            return Ok(bits);
        }
        if n + 1 == max_octets {
            return Err(DecodeError::FspecOverflow {
                offset: at,
                what,
                max_octets,
            });
        }
    }
    Ok(bits)
}

/// Writes the shortest FSPEC for `bits` (bit `i` = FRN `i + 1`); an empty FSPEC is one
/// zero octet.
pub(crate) fn write_fspec(out: &mut Vec<u8>, bits: u64) {
    let used = 64 - bits.leading_zeros() as usize;
    let octets = used.div_ceil(7).max(1);
    for n in 0..octets {
        let mut octet = 0u8;
        for i in 0..7 {
            if bits & (1 << (n * 7 + i)) != 0 {
                octet |= 0x80 >> i;
            }
        }
        if n + 1 < octets {
            octet |= 1;
        }
        out.push(octet);
    }
}

/// Iterates the FRNs (1-based) whose bits are set, in ascending order.
pub(crate) fn frns(bits: u64) -> impl Iterator<Item = usize> {
    (0..64)
        .filter(move |i| bits & (1u64 << i) != 0)
        .map(|i| i + 1)
}

/// How an item's length follows from its bytes (the ASTERIX item structures).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Format {
    /// A fixed number of octets.
    Fixed(usize),
    /// A primary part of `first` octets, then parts of `next` octets while the last bit
    /// (FX) of the previous part is set.
    Extended { first: usize, next: usize },
    /// A 1-octet repetition count REP, then REP elements of the given size.
    Repetitive(usize),
    /// Elements of the given size, each ending with an FX bit that announces another.
    RepetitiveFx(usize),
    /// An FSPEC of at most `max_fspec` octets, then the announced subfields in order
    /// (`None`: a spare slot, whose bit may not be set).
    Compound {
        max_fspec: usize,
        subfields: &'static [Option<Format>],
    },
}

impl Format {
    /// Advances over one item of this format, returning its bytes.
    pub(crate) fn skip<'a>(
        &self,
        r: &mut Reader<'a>,
        what: &'static str,
    ) -> Result<&'a [u8], DecodeError> {
        let start = r.pos();
        self.advance(r, what)?;
        Ok(r.since(start))
    }

    fn advance(&self, r: &mut Reader<'_>, what: &'static str) -> Result<(), DecodeError> {
        match *self {
            Format::Fixed(n) => {
                r.take(n, what)?;
            }
            Format::Extended { first, next } => {
                let mut part = r.take(first, what)?;
                while part.last().is_some_and(|b| b & 1 != 0) {
                    part = r.take(next, what)?;
                }
            }
            Format::Repetitive(size) => {
                let rep = r.u8(what)? as usize;
                r.take(rep * size, what)?;
            }
            Format::RepetitiveFx(size) => {
                let mut element = r.take(size, what)?;
                while element.last().is_some_and(|b| b & 1 != 0) {
                    element = r.take(size, what)?;
                }
            }
            Format::Compound {
                max_fspec,
                subfields,
            } => {
                let at = r.pos();
                let bits = read_fspec(r, max_fspec, what)?;
                for frn in frns(bits) {
                    match subfields.get(frn - 1).copied().flatten() {
                        Some(f) => f.advance(r, what)?,
                        None => {
                            return Err(DecodeError::UndefinedItem {
                                offset: at,
                                what,
                                frn,
                            })
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Checks that `data` is exactly one item of this format (for encoding kept raw items).
    pub(crate) fn validate(&self, data: &[u8], what: &'static str) -> Result<(), EncodeError> {
        let mut r = Reader::new(data, 0, data.len());
        match self.skip(&mut r, what) {
            Ok(_) if r.is_empty() => Ok(()),
            Ok(_) => Err(EncodeError::BadRawItem {
                what,
                reason: format!("{} bytes after the item", r.remaining()),
            }),
            Err(e) => Err(EncodeError::BadRawItem {
                what,
                reason: e.to_string(),
            }),
        }
    }
}

/// Reads an explicit-length item and returns its content (without the length octet).
pub(crate) fn read_explicit<'a>(
    r: &mut Reader<'a>,
    what: &'static str,
) -> Result<&'a [u8], DecodeError> {
    let at = r.pos();
    let len = r.u8(what)? as usize;
    if len == 0 {
        return Err(DecodeError::BadExplicitLength {
            offset: at,
            what,
            len,
        });
    }
    r.take(len - 1, what)
}

/// Writes an explicit-length item with the given content.
pub(crate) fn write_explicit(
    out: &mut Vec<u8>,
    content: &[u8],
    what: &'static str,
) -> Result<(), EncodeError> {
    if content.len() > 254 {
        return Err(EncodeError::ExplicitTooLong {
            what,
            len: content.len(),
        });
    }
    out.push(content.len() as u8 + 1);
    out.extend_from_slice(content);
    Ok(())
}

/// Reads an extended item made of 1-octet parts and returns the seven data bits of each
/// part (FX removed), primary part first.
pub(crate) fn read_extents(r: &mut Reader<'_>, what: &'static str) -> Result<Vec<u8>, DecodeError> {
    let mut parts = Vec::with_capacity(2);
    loop {
        let octet = r.u8(what)?;
        parts.push(octet >> 1);
        if octet & 1 == 0 {
            return Ok(parts);
        }
    }
}

/// Writes 1-octet parts of an extended item from their seven data bits, setting FX on
/// every part but the last.
pub(crate) fn write_extents(
    out: &mut Vec<u8>,
    parts: &[u8],
    what: &'static str,
) -> Result<(), EncodeError> {
    for (i, &p) in parts.iter().enumerate() {
        check_u(what, u64::from(p), 7)?;
        let fx = u8::from(i + 1 < parts.len());
        out.push((p << 1) | fx);
    }
    Ok(())
}

/// The repetition count of a list, if it fits the 1-octet REP.
pub(crate) fn rep_count(what: &'static str, n: usize) -> Result<u8, EncodeError> {
    u8::try_from(n).map_err(|_| EncodeError::TooManyRepetitions { what, count: n })
}

/// Writes an optional item with `f`; tells whether it was present (its FSPEC bit).
pub(crate) fn put_opt<T>(
    v: &Option<T>,
    body: &mut Vec<u8>,
    f: impl FnOnce(&T, &mut Vec<u8>) -> Result<(), EncodeError>,
) -> Result<bool, EncodeError> {
    match v {
        Some(x) => {
            f(x, body)?;
            Ok(true)
        }
        None => Ok(false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fspec_round_trip_and_overflow() {
        let mut out = Vec::new();
        write_fspec(&mut out, 0);
        assert_eq!(out, [0x00]);
        out.clear();
        // FRN 1, 8, 15: one bit in each of three octets.
        write_fspec(&mut out, 1 | 1 << 7 | 1 << 14);
        assert_eq!(out, [0x81, 0x81, 0x80]);
        let mut r = Reader::new(&out, 0, out.len());
        assert_eq!(read_fspec(&mut r, 3, "t").unwrap(), 1 | 1 << 7 | 1 << 14);
        let mut r = Reader::new(&out, 0, out.len());
        assert!(matches!(
            read_fspec(&mut r, 2, "t"),
            Err(DecodeError::FspecOverflow {
                offset: 1,
                max_octets: 2,
                ..
            })
        ));
        let cut = [0x81];
        let mut r = Reader::new(&cut, 0, 1);
        assert!(matches!(
            read_fspec(&mut r, 4, "t"),
            Err(DecodeError::Truncated { offset: 1, .. })
        ));
    }

    #[test]
    fn signed_fields() {
        assert_eq!(sign_extend(0x3FFF, 14), -1);
        assert_eq!(sign_extend(0x2000, 14), -8192);
        assert_eq!(sign_extend(0x1FFF, 14), 8191);
        assert_eq!(check_i("t", -1, 14).unwrap(), 0x3FFF);
        assert!(check_i("t", 8192, 14).is_err());
        assert!(check_i("t", -8193, 14).is_err());
        assert!(check_u("t", 4096, 12).is_err());
    }

    #[test]
    fn skip_structures() {
        // Repetitive FX of 1 octet: 0x03 (FX) 0x02 (end), then another byte not consumed.
        let d = [0x03, 0x02, 0xFF];
        let mut r = Reader::new(&d, 0, d.len());
        assert_eq!(Format::RepetitiveFx(1).skip(&mut r, "t").unwrap(), &d[..2]);
        // Compound with a spare slot announced.
        const SUBS: &[Option<Format>] = &[Some(Format::Fixed(1)), None];
        let c = Format::Compound {
            max_fspec: 1,
            subfields: SUBS,
        };
        let ok = [0x80, 0x11];
        assert!(c.validate(&ok, "t").is_ok());
        let bad = [0x40, 0x11];
        let mut r = Reader::new(&bad, 0, bad.len());
        assert!(matches!(
            c.skip(&mut r, "t"),
            Err(DecodeError::UndefinedItem { frn: 2, .. })
        ));
        // Explicit of length 0 is refused; length 1 is empty content.
        let mut r = Reader::new(&[0u8], 0, 1);
        assert!(matches!(
            read_explicit(&mut r, "t"),
            Err(DecodeError::BadExplicitLength { .. })
        ));
        let mut r = Reader::new(&[1u8], 0, 1);
        assert_eq!(read_explicit(&mut r, "t").unwrap(), &[] as &[u8]);
    }
}
