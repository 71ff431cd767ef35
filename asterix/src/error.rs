//! Errors of the codec. Every decode error names where it happened (byte offset from the
//! start of the buffer handed to the decoder) and what was being read (an item name such as
//! `I048/020`, `CAT062 FSPEC` or `block header`), so a rejected record can be logged and
//! counted with its reason.

/// Why bytes could not be decoded. Offsets count from the start of the buffer given to
/// [`decode_block`](crate::decode_block) or [`decode_datagram`](crate::decode_datagram).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The data ended inside `what`.
    #[error("truncated {what} at offset {offset}: needs {needed} bytes, {available} left")]
    Truncated {
        offset: usize,
        what: &'static str,
        needed: usize,
        available: usize,
    },
    /// A block's LEN field is smaller than its own 3-octet header.
    #[error("block at offset {offset}: LEN {len} is smaller than the 3-octet header")]
    LengthTooSmall { offset: usize, len: usize },
    /// A block's LEN field claims more bytes than the buffer holds.
    #[error("block at offset {offset}: LEN {len} but only {available} bytes are left")]
    LengthExceedsData {
        offset: usize,
        len: usize,
        available: usize,
    },
    /// An FSPEC (of a record or of a compound item) still has FX set after the
    /// largest number of octets the category defines.
    #[error("{what} at offset {offset}: FSPEC runs past {max_octets} octets")]
    FspecOverflow {
        offset: usize,
        what: &'static str,
        max_octets: usize,
    },
    /// The FSPEC announces an item whose slot the standard leaves spare, so its
    /// length is unknown and the record cannot be read further.
    #[error("{what} at offset {offset}: FSPEC bit {frn} announces an undefined item")]
    UndefinedItem {
        offset: usize,
        what: &'static str,
        frn: usize,
    },
    /// An explicit-length item (SP, RE) whose length octet is 0, which cannot be:
    /// the length counts itself.
    #[error("{what} at offset {offset}: explicit length {len} is invalid (must be >= 1)")]
    BadExplicitLength {
        offset: usize,
        what: &'static str,
        len: usize,
    },
    /// A block of a category this codec does not decode (skipped whole by its LEN).
    #[error("block at offset {offset}: category {category} is not decoded (only 34, 48, 62)")]
    UnknownCategory { offset: usize, category: u8 },
    /// Bytes after the end of the block that [`decode_block`](crate::decode_block) was given.
    #[error("{count} trailing bytes at offset {offset} after the block")]
    TrailingBytes { offset: usize, count: usize },
}

impl DecodeError {
    /// Byte offset the error refers to.
    pub fn offset(&self) -> usize {
        match *self {
            DecodeError::Truncated { offset, .. }
            | DecodeError::LengthTooSmall { offset, .. }
            | DecodeError::LengthExceedsData { offset, .. }
            | DecodeError::FspecOverflow { offset, .. }
            | DecodeError::UndefinedItem { offset, .. }
            | DecodeError::BadExplicitLength { offset, .. }
            | DecodeError::UnknownCategory { offset, .. }
            | DecodeError::TrailingBytes { offset, .. } => offset,
        }
    }

    /// A short, stable name of the kind of error, for counters and logs.
    pub fn kind(&self) -> &'static str {
        match self {
            DecodeError::Truncated { .. } => "truncated",
            DecodeError::LengthTooSmall { .. } => "length_too_small",
            DecodeError::LengthExceedsData { .. } => "length_exceeds_data",
            DecodeError::FspecOverflow { .. } => "fspec_overflow",
            DecodeError::UndefinedItem { .. } => "undefined_item",
            DecodeError::BadExplicitLength { .. } => "bad_explicit_length",
            DecodeError::UnknownCategory { .. } => "unknown_category",
            DecodeError::TrailingBytes { .. } => "trailing_bytes",
        }
    }
}

/// Why a record or block could not be encoded. The structs hold raw integers wider than
/// their ASTERIX fields, so a value that does not fit is refused rather than truncated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// A raw value does not fit its field.
    #[error("{what}: value {value} outside {min}..={max}")]
    OutOfRange {
        what: &'static str,
        value: i64,
        min: i64,
        max: i64,
    },
    /// More repetitions than the 1-octet REP counter holds.
    #[error("{what}: {count} repetitions, at most 255 fit")]
    TooManyRepetitions { what: &'static str, count: usize },
    /// An explicit item (SP, RE) longer than its 1-octet length allows.
    #[error("{what}: {len} content bytes, at most 254 fit")]
    ExplicitTooLong { what: &'static str, len: usize },
    /// A kept undecoded item ([`RawItem`](crate::RawItem)) whose bytes do not match
    /// the structure its FRN declares, or whose FRN is not a skippable item.
    #[error("{what}: raw item bytes do not match its structure ({reason})")]
    BadRawItem { what: &'static str, reason: String },
    /// A raw item with an FRN that is decoded into a typed field (or is spare).
    #[error("raw item FRN {frn} is not allowed in a raw slot of {category}")]
    RawItemFrn { category: &'static str, frn: usize },
    /// The block would be longer than the 16-bit LEN field allows.
    #[error("block of {len} bytes exceeds the 65535 LEN allows")]
    BlockTooLong { len: usize },
}
