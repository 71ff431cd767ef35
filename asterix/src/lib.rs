//! boresight's own ASTERIX codec: CAT048 monoradar target reports, CAT034 service messages
//! and CAT062 system tracks, plus readers for recorded data (raw ASTERIX files, pcap and
//! pcapng captures of UDP feeds).
//!
//! Records are typed structs with an `Option` per item holding the raw integers of the
//! wire format, with accessors in SI units (metres, radians, seconds, m/s). Items this
//! codec does not decode are skipped by their declared structure and kept as bytes
//! ([`RawItem`]), so a record never desynchronises and re-encodes to the same bytes.
//!
//! ```
//! use boresight_asterix::{decode_datagram, Block, Cat048Record, MeasuredPolar, SacSic};
//! let rec = Cat048Record {
//!     data_source: Some(SacSic::new(1, 2)),
//!     polar: MeasuredPolar::from_si(92_600.0, 0.5),
//!     ..Default::default()
//! };
//! let bytes = Block::Cat048(vec![rec.clone()]).encode().unwrap();
//! let (blocks, errors) = decode_datagram(&bytes);
//! assert!(errors.is_empty());
//! assert_eq!(blocks, vec![Block::Cat048(vec![rec])]);
//! ```
//!
//! Decoding never panics: every malformed input is an [`DecodeError`] with an offset and
//! the name of the item being read.

mod block;
pub mod capture;
pub mod cat034;
pub mod cat048;
pub mod cat062;
mod codec;
mod common;
mod error;
pub mod mapping;
pub mod time;
mod uap;

pub use block::{
    decode_block, decode_datagram, encode_block, encode_cat034_block, encode_cat048_block,
    encode_cat062_block, encode_datagram, split_blocks, Block, BlockSplitter, RawBlock,
};
pub use cat034::Cat034Record;
pub use cat048::{Cat048Record, MeasuredPolar};
pub use cat062::Cat062Record;
pub use common::{
    code_from_octal, octal_code, Callsign, RawItem, RawSubfield, SacSic, TimeOfDay, DAY_S, DEG_RAD,
    FT_M, KT_MPS, NM_M, TOD_LSB_NS,
};
pub use error::{DecodeError, EncodeError};
pub use time::{resolve_near, utc_midnight_ns, TimeError, TimeOfDayResolver};
