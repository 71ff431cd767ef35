//! Raw ASTERIX recordings: data blocks back to back, nothing else. The only framing is
//! each block's LEN, so a damaged LEN (or garbage between blocks) would make everything
//! after it unreadable. The reader resynchronises instead: a block is taken when it is
//! plausible (see [`RawAsterixReader`]); otherwise the bytes up to the next plausible block
//! are skipped and reported ([`CaptureError::Resynchronised`], non-fatal), and reading
//! goes on.

use super::CaptureError;
use crate::block::decode_block;
use std::io::Read;

/// One block of a raw file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFileBlock {
    /// Offset of the block in the file.
    pub offset: u64,
    /// The whole block (CAT, LEN, records): decode it with
    /// [`decode_block`](crate::decode_block).
    pub data: Vec<u8>,
}

/// Categories whose blocks this reader can verify by decoding them.
const KNOWN_CATEGORIES: [u8; 3] = [
    crate::cat034::CATEGORY,
    crate::cat048::CATEGORY,
    crate::cat062::CATEGORY,
];

/// How much garbage is held before it is dropped (and counted) while searching.
const SEARCH_WINDOW: usize = 1 << 17;

/// Reads a raw ASTERIX file block by block, from any [`Read`] (streamed: at most one
/// search window and one block are held).
///
/// A block at the current position is taken when its LEN is at least 3 and within the
/// file, and either its category is one this crate decodes and it decodes, or what
/// follows it is itself a block header of a plausible length, or the end of the file (so
/// a block of an unknown category, or with one bad record, keeps its place in a sound
/// stream). Otherwise the reader searches, octet by octet, for the next *plausible* block:
/// a known category, LEN within the file, and the whole block decoding (valid FSPECs, all
/// records); the octets passed over are reported as one
/// [`CaptureError::Resynchronised`]. Garbage to the end of the file is reported the same
/// way, and a file cut inside its last block as [`CaptureError::Truncated`] (fatal).
#[derive(Debug)]
pub struct RawAsterixReader<R> {
    r: R,
    /// Octets read and not yet given out; `buf[0]` is at file offset `offset`.
    buf: Vec<u8>,
    offset: u64,
    eof: bool,
    done: bool,
    /// Octets skipped so far by resynchronisation.
    skipped: u64,
}

impl<R: Read> RawAsterixReader<R> {
    pub fn new(r: R) -> Self {
        RawAsterixReader {
            r,
            buf: Vec::new(),
            offset: 0,
            eof: false,
            done: false,
            skipped: 0,
        }
    }

    /// Octets skipped so far by resynchronisation.
    pub fn bytes_skipped(&self) -> u64 {
        self.skipped
    }

    /// Reads until `buf` holds `n` octets or the file ends.
    fn fill(&mut self, n: usize) -> Result<(), CaptureError> {
        while self.buf.len() < n && !self.eof {
            let start = self.buf.len();
            let want = (n - start).max(8192);
            self.buf.resize(start + want, 0);
            match self.r.read(&mut self.buf[start..]) {
                Ok(0) => {
                    self.buf.truncate(start);
                    self.eof = true;
                }
                Ok(k) => self.buf.truncate(start + k),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => self.buf.truncate(start),
                Err(e) => {
                    self.buf.truncate(start);
                    return Err(CaptureError::Io(e));
                }
            }
        }
        Ok(())
    }

    /// LEN of a block header at `i` of the buffer, if it is at least 3 and the whole
    /// block is within the file.
    fn framed_len(&mut self, i: usize) -> Result<Option<usize>, CaptureError> {
        self.fill(i + 3)?;
        if self.buf.len() < i + 3 {
            return Ok(None);
        }
        let len = usize::from(u16::from_be_bytes([self.buf[i + 1], self.buf[i + 2]]));
        if len < 3 {
            return Ok(None);
        }
        self.fill(i + len)?;
        Ok((self.buf.len() >= i + len).then_some(len))
    }

    /// A block at `i` that decodes: a known category, records, every one valid.
    fn plausible(&mut self, i: usize) -> Result<Option<usize>, CaptureError> {
        if !KNOWN_CATEGORIES.contains(&self.buf[i]) {
            return Ok(None);
        }
        let Some(len) = self.framed_len(i)? else {
            return Ok(None);
        };
        Ok((len > 3 && decode_block(&self.buf[i..i + len]).is_ok()).then_some(len))
    }

    /// The block at the start of the buffer, if it can be taken (see the type).
    fn at_start(&mut self) -> Result<Option<usize>, CaptureError> {
        if let Some(len) = self.plausible(0)? {
            return Ok(Some(len));
        }
        let Some(len) = self.framed_len(0)? else {
            return Ok(None);
        };
        // Its framing is confirmed by what follows it: the end of the file (or a header cut
        // by it), a plausible block, or a known category's block cut by the end of the
        // file. A block of an unknown category (which cannot be verified) is also confirmed
        // by a next header within the file; one of a known category that does not decode is
        // not (its LEN may be the damage: it would swallow the blocks behind it).
        self.fill(len + 3)?;
        if self.buf.len() < len + 3 || self.plausible(len)?.is_some() {
            return Ok(Some(len));
        }
        let next_len = usize::from(u16::from_be_bytes([self.buf[len + 1], self.buf[len + 2]]));
        let next_known = KNOWN_CATEGORIES.contains(&self.buf[len]);
        let cut_tail = next_known && next_len >= 3 && self.eof && len + next_len > self.buf.len();
        if cut_tail {
            return Ok(Some(len));
        }
        if KNOWN_CATEGORIES.contains(&self.buf[0]) {
            return Ok(None);
        }
        Ok(self.framed_len(len)?.map(|_| len))
    }

    fn take(&mut self, len: usize) -> RawFileBlock {
        let data: Vec<u8> = self.buf.drain(..len).collect();
        let block = RawFileBlock {
            offset: self.offset,
            data,
        };
        self.offset += len as u64;
        block
    }

    fn drop_front(&mut self, n: usize) {
        self.buf.drain(..n);
        self.offset += n as u64;
        self.skipped += n as u64;
    }

    fn read_block(&mut self) -> Result<Option<RawFileBlock>, CaptureError> {
        self.fill(3)?;
        if self.buf.is_empty() {
            return Ok(None);
        }
        if let Some(len) = self.at_start()? {
            return Ok(Some(self.take(len)));
        }
        // A header cut by the end of the file, with nothing plausible inside it.
        if self.eof && self.buf.len() < 3 {
            let at = self.offset;
            let n = self.buf.len();
            self.drop_front(n);
            return Err(CaptureError::Truncated {
                offset: at + n as u64,
                what: "ASTERIX block header",
            });
        }
        let at = self.offset;
        // A known category whose LEN runs past the end: a recording cut inside its last
        // block, unless a plausible block is found inside.
        let cut = KNOWN_CATEGORIES.contains(&self.buf[0])
            && self.buf.len() >= 3
            && usize::from(u16::from_be_bytes([self.buf[1], self.buf[2]])) > self.buf.len()
            && self.eof;
        let mut skipped = 0u64;
        let mut i = 1;
        loop {
            self.fill(i + 3)?;
            if i >= self.buf.len() {
                // Nothing plausible to the end of the file.
                let n = self.buf.len();
                self.drop_front(n);
                skipped += n as u64;
                if cut && skipped == n as u64 {
                    return Err(CaptureError::Truncated {
                        offset: at + skipped,
                        what: "ASTERIX block",
                    });
                }
                return Err(CaptureError::Resynchronised {
                    offset: at,
                    skipped,
                    to_end: true,
                });
            }
            if self.plausible(i)?.is_some() {
                self.drop_front(i);
                skipped += i as u64;
                return Err(CaptureError::Resynchronised {
                    offset: at,
                    skipped,
                    to_end: false,
                });
            }
            i += 1;
            if i >= SEARCH_WINDOW {
                self.drop_front(i);
                skipped += i as u64;
                i = 0;
            }
        }
    }
}

impl<R: Read> Iterator for RawAsterixReader<R> {
    type Item = Result<RawFileBlock, CaptureError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.read_block() {
            Ok(Some(b)) => Some(Ok(b)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = e.is_fatal();
                Some(Err(e))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Block, Cat034Record};

    /// A CAT034 north marker block (decodes), and its bytes.
    fn north_marker(sic: u8) -> Vec<u8> {
        let rec = Cat034Record {
            data_source: Some(crate::SacSic { sac: 1, sic }),
            message_type: Some(1),
            ..Default::default()
        };
        Block::Cat034(vec![rec]).encode().expect("encodes")
    }

    fn read_all(data: &[u8]) -> (Vec<RawFileBlock>, Vec<CaptureError>) {
        let mut blocks = Vec::new();
        let mut errors = Vec::new();
        for item in RawAsterixReader::new(data) {
            match item {
                Ok(b) => blocks.push(b),
                Err(e) => errors.push(e),
            }
        }
        (blocks, errors)
    }

    #[test]
    fn splits_sound_blocks_of_any_category() {
        let (a, b) = (north_marker(1), north_marker(2));
        // A known block, one of an unknown category, another known one, an empty CAT062.
        let mut data = a.clone();
        data.extend([1u8, 0, 5, 9, 9]);
        data.extend(&b);
        data.extend([62u8, 0, 3]);
        let (blocks, errors) = read_all(&data);
        assert!(errors.is_empty(), "{errors:?}");
        let n = a.len() as u64;
        assert_eq!(
            blocks.iter().map(|b| b.offset).collect::<Vec<_>>(),
            [0, n, n + 5, n + 5 + b.len() as u64]
        );
        assert_eq!(blocks[1].data, [1, 0, 5, 9, 9]);
        assert!(RawAsterixReader::new(&[][..]).next().is_none());
    }

    #[test]
    fn a_damaged_len_or_garbage_is_skipped_and_counted() {
        let (a, b) = (north_marker(1), north_marker(2));
        // A LEN of 2 (impossible), then a good block.
        let mut data = a.clone();
        data.extend([34u8, 0, 2, 0xAA, 0xBB]);
        data.extend(&b);
        let (blocks, errors) = read_all(&data);
        assert_eq!(blocks.len(), 2, "{errors:?}");
        assert_eq!(blocks[1].data, b);
        assert!(matches!(
            errors[..],
            [CaptureError::Resynchronised {
                skipped: 5,
                to_end: false,
                ..
            }]
        ));
        // 2 KB of garbage between two blocks.
        let mut data = a.clone();
        data.extend((0..2048u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8));
        data.extend(&b);
        let mut r = RawAsterixReader::new(&data[..]);
        let blocks: Vec<RawFileBlock> = r.by_ref().filter_map(Result::ok).collect();
        assert_eq!(blocks.first().map(|x| &x.data), Some(&a));
        assert_eq!(blocks.last().map(|x| &x.data), Some(&b));
        assert!(r.bytes_skipped() > 0 && r.bytes_skipped() <= 2048);
        // Garbage to the end of the file.
        let mut data = a.clone();
        data.extend([0xFFu8; 40]);
        let (blocks, errors) = read_all(&data);
        assert_eq!(blocks.len(), 1);
        assert!(matches!(
            errors[..],
            [CaptureError::Resynchronised {
                skipped: 40,
                to_end: true,
                ..
            }]
        ));
        // A file cut inside its last block.
        let cut = [48u8, 0, 9, 1];
        let (blocks, errors) = read_all(&cut);
        assert!(blocks.is_empty());
        assert_eq!(errors.len(), 1, "{errors:?}");
    }
}
