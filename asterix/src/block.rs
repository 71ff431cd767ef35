//! Data blocks: CAT (1 octet), LEN (2 octets, the whole block), then records. A datagram
//! (or a raw file) is a sequence of blocks; a bad block is reported and the decoder moves
//! on to the next one as long as the LEN framing can be trusted.

use crate::cat034::Cat034Record;
use crate::cat048::Cat048Record;
use crate::cat062::Cat062Record;
use crate::codec::Reader;
use crate::error::{DecodeError, EncodeError};

/// A decoded data block: its records, by category.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Block {
    /// CAT034 service messages.
    Cat034(Vec<Cat034Record>),
    /// CAT048 target reports.
    Cat048(Vec<Cat048Record>),
    /// CAT062 system tracks.
    Cat062(Vec<Cat062Record>),
}

impl Block {
    /// The ASTERIX category number.
    pub fn category(&self) -> u8 {
        match self {
            Block::Cat034(_) => crate::cat034::CATEGORY,
            Block::Cat048(_) => crate::cat048::CATEGORY,
            Block::Cat062(_) => crate::cat062::CATEGORY,
        }
    }

    /// Number of records.
    pub fn len(&self) -> usize {
        match self {
            Block::Cat034(r) => r.len(),
            Block::Cat048(r) => r.len(),
            Block::Cat062(r) => r.len(),
        }
    }

    /// Whether the block has no record.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The block's bytes.
    pub fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut out = Vec::new();
        self.encode_into(&mut out)?;
        Ok(out)
    }

    /// Appends the block's bytes to `out` (on error, `out` is left as it was).
    pub fn encode_into(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let start = out.len();
        out.extend_from_slice(&[self.category(), 0, 0]);
        let res = match self {
            Block::Cat034(recs) => recs.iter().try_for_each(|r| r.encode(out)),
            Block::Cat048(recs) => recs.iter().try_for_each(|r| r.encode(out)),
            Block::Cat062(recs) => recs.iter().try_for_each(|r| r.encode(out)),
        };
        let len = out.len() - start;
        let res =
            res.and_then(|()| u16::try_from(len).map_err(|_| EncodeError::BlockTooLong { len }));
        match res {
            Ok(n) => {
                out[start + 1..start + 3].copy_from_slice(&n.to_be_bytes());
                Ok(())
            }
            Err(e) => {
                out.truncate(start);
                Err(e)
            }
        }
    }
}

/// Encodes one block; see [`Block::encode`].
pub fn encode_block(block: &Block) -> Result<Vec<u8>, EncodeError> {
    block.encode()
}

/// Encodes CAT048 records as one block.
pub fn encode_cat048_block(records: &[Cat048Record]) -> Result<Vec<u8>, EncodeError> {
    Block::Cat048(records.to_vec()).encode()
}

/// Encodes CAT034 records as one block.
pub fn encode_cat034_block(records: &[Cat034Record]) -> Result<Vec<u8>, EncodeError> {
    Block::Cat034(records.to_vec()).encode()
}

/// Encodes CAT062 records as one block.
pub fn encode_cat062_block(records: &[Cat062Record]) -> Result<Vec<u8>, EncodeError> {
    Block::Cat062(records.to_vec()).encode()
}

/// Encodes several blocks back to back, as one datagram.
pub fn encode_datagram(blocks: &[Block]) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::new();
    for b in blocks {
        b.encode_into(&mut out)?;
    }
    Ok(out)
}

/// One framed block, not yet decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawBlock<'a> {
    /// Offset of the block's first octet in the buffer that was split.
    pub offset: usize,
    /// The CAT octet.
    pub category: u8,
    /// The whole block, header included (its length is the LEN field).
    pub data: &'a [u8],
}

impl RawBlock<'_> {
    /// Decodes the block's records (offsets in errors relative to the split buffer).
    pub fn decode(&self) -> Result<Block, DecodeError> {
        decode_framed(self.data, self.offset)
    }
}

/// Splits a buffer into blocks by their LEN fields. After a framing error (a header cut
/// off, a LEN below 3 or beyond the data) nothing further can be trusted, so the iterator
/// yields that error and ends.
#[derive(Debug, Clone)]
pub struct BlockSplitter<'a> {
    buf: &'a [u8],
    pos: usize,
    done: bool,
}

impl<'a> Iterator for BlockSplitter<'a> {
    type Item = Result<RawBlock<'a>, DecodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done || self.pos >= self.buf.len() {
            return None;
        }
        let res = frame(self.buf, self.pos);
        match &res {
            Ok(b) => self.pos += b.data.len(),
            Err(_) => self.done = true,
        }
        Some(res)
    }
}

/// Splits `buf` into blocks; see [`BlockSplitter`].
pub fn split_blocks(buf: &[u8]) -> BlockSplitter<'_> {
    BlockSplitter {
        buf,
        pos: 0,
        done: false,
    }
}

fn frame(buf: &[u8], offset: usize) -> Result<RawBlock<'_>, DecodeError> {
    let rest = &buf[offset..];
    if rest.len() < 3 {
        return Err(DecodeError::Truncated {
            offset,
            what: "block header",
            needed: 3,
            available: rest.len(),
        });
    }
    let len = usize::from(u16::from_be_bytes([rest[1], rest[2]]));
    if len < 3 {
        return Err(DecodeError::LengthTooSmall { offset, len });
    }
    if len > rest.len() {
        return Err(DecodeError::LengthExceedsData {
            offset,
            len,
            available: rest.len(),
        });
    }
    Ok(RawBlock {
        offset,
        category: rest[0],
        data: &rest[..len],
    })
}

/// Decodes the records of a block whose framing was checked; `data` is the whole block.
fn decode_framed(data: &[u8], base: usize) -> Result<Block, DecodeError> {
    // Offsets are reported relative to the outer buffer: a reader over `data` plus `base`.
    let shift = |e: DecodeError| shift_offset(e, base);
    let mut r = Reader::new(data, 3, data.len());
    match data[0] {
        crate::cat048::CATEGORY => {
            let mut recs = Vec::new();
            while !r.is_empty() {
                recs.push(Cat048Record::decode(&mut r).map_err(shift)?);
            }
            Ok(Block::Cat048(recs))
        }
        crate::cat034::CATEGORY => {
            let mut recs = Vec::new();
            while !r.is_empty() {
                recs.push(Cat034Record::decode(&mut r).map_err(shift)?);
            }
            Ok(Block::Cat034(recs))
        }
        crate::cat062::CATEGORY => {
            let mut recs = Vec::new();
            while !r.is_empty() {
                recs.push(Cat062Record::decode(&mut r).map_err(shift)?);
            }
            Ok(Block::Cat062(recs))
        }
        category => Err(DecodeError::UnknownCategory {
            offset: base,
            category,
        }),
    }
}

fn shift_offset(mut e: DecodeError, base: usize) -> DecodeError {
    match &mut e {
        DecodeError::Truncated { offset, .. }
        | DecodeError::LengthTooSmall { offset, .. }
        | DecodeError::LengthExceedsData { offset, .. }
        | DecodeError::FspecOverflow { offset, .. }
        | DecodeError::UndefinedItem { offset, .. }
        | DecodeError::BadExplicitLength { offset, .. }
        | DecodeError::UnknownCategory { offset, .. }
        | DecodeError::TrailingBytes { offset, .. } => *offset += base,
    }
    e
}

/// Decodes exactly one block: `buf` must be the block and nothing else.
///
/// Errors: a header cut off, LEN below 3 or beyond `buf`, any record that does not decode
/// (the whole block is rejected, since records cannot be resynchronised), a category other
/// than 34, 48, 62, or bytes after LEN.
pub fn decode_block(buf: &[u8]) -> Result<Block, DecodeError> {
    let raw = frame(buf, 0)?;
    let block = raw.decode()?;
    if buf.len() > raw.data.len() {
        return Err(DecodeError::TrailingBytes {
            offset: raw.data.len(),
            count: buf.len() - raw.data.len(),
        });
    }
    Ok(block)
}

/// Decodes every block of a datagram (or any buffer of concatenated blocks). Good blocks
/// are kept when another one is bad; each bad block gives one error. A framing error ends
/// the datagram (what follows cannot be trusted).
pub fn decode_datagram(buf: &[u8]) -> (Vec<Block>, Vec<DecodeError>) {
    let mut blocks = Vec::new();
    let mut errors = Vec::new();
    for raw in split_blocks(buf) {
        match raw.and_then(|b| b.decode()) {
            Ok(b) => blocks.push(b),
            Err(e) => errors.push(e),
        }
    }
    (blocks, errors)
}
