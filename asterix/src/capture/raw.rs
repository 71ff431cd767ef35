//! Raw ASTERIX recordings: data blocks back to back, nothing else. The only framing is
//! each block's LEN, so a bad LEN ends the file (nothing after it can be trusted).

use super::{read_full, read_or_eof, CaptureError};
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

/// Reads a raw ASTERIX file block by block.
#[derive(Debug)]
pub struct RawAsterixReader<R> {
    r: R,
    offset: u64,
    done: bool,
}

impl<R: Read> RawAsterixReader<R> {
    pub fn new(r: R) -> Self {
        RawAsterixReader {
            r,
            offset: 0,
            done: false,
        }
    }

    fn read_block(&mut self) -> Result<Option<RawFileBlock>, CaptureError> {
        let at = self.offset;
        let mut h = [0u8; 3];
        if !read_or_eof(&mut self.r, &mut h, at, "ASTERIX block header")? {
            return Ok(None);
        }
        let len = usize::from(u16::from_be_bytes([h[1], h[2]]));
        if len < 3 {
            return Err(CaptureError::Corrupt {
                offset: at,
                what: "ASTERIX block header",
                reason: format!("LEN {len} is smaller than the header"),
            });
        }
        let mut data = vec![0u8; len];
        data[..3].copy_from_slice(&h);
        read_full(&mut self.r, &mut data[3..], at + 3, "ASTERIX block")?;
        self.offset = at + len as u64;
        Ok(Some(RawFileBlock { offset: at, data }))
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
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_blocks_and_stops_at_bad_len() {
        let data = [48u8, 0, 4, 0, 34, 0, 3, 62, 0, 1, 9];
        let mut r = RawAsterixReader::new(&data[..]);
        assert_eq!(
            r.next().unwrap().unwrap(),
            RawFileBlock {
                offset: 0,
                data: vec![48, 0, 4, 0]
            }
        );
        assert_eq!(r.next().unwrap().unwrap().offset, 4);
        assert!(matches!(
            r.next(),
            Some(Err(CaptureError::Corrupt { offset: 7, .. }))
        ));
        assert!(r.next().is_none());
        let cut = [48u8, 0, 9, 1];
        let mut r = RawAsterixReader::new(&cut[..]);
        assert!(matches!(
            r.next(),
            Some(Err(CaptureError::Truncated { .. }))
        ));
        assert!(RawAsterixReader::new(&[][..]).next().is_none());
    }
}
