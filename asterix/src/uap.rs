//! The User Application Profile of a category: which item each FRN is, and how the items
//! this codec does not decode are skipped (and written back) by their structure.

use crate::codec::{Format, Reader};
use crate::common::RawItem;
use crate::error::{DecodeError, EncodeError};

/// What an FRN holds.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Slot {
    /// Decoded into a typed field of the record.
    Typed,
    /// Skipped by its structure and kept as a [`RawItem`].
    Raw(&'static str, Format),
    /// Spare: an FSPEC bit set here cannot be followed.
    Spare,
}

/// A category's UAP.
#[derive(Debug)]
pub(crate) struct Uap {
    pub(crate) category: &'static str,
    pub(crate) fspec_what: &'static str,
    pub(crate) slots: &'static [Slot],
}

impl Uap {
    /// FSPEC octets the UAP needs (7 FRNs per octet).
    pub(crate) fn max_fspec(&self) -> usize {
        self.slots.len().div_ceil(7)
    }

    /// Reads the item at `frn` that is not typed: a raw item, or an error for a spare or
    /// undefined FRN.
    pub(crate) fn read_raw(
        &self,
        frn: usize,
        r: &mut Reader<'_>,
        fspec_at: usize,
    ) -> Result<RawItem, DecodeError> {
        match self.slots.get(frn - 1) {
            Some(Slot::Raw(what, format)) => Ok(RawItem {
                frn: frn as u8,
                data: format.skip(r, what)?.to_vec(),
            }),
            _ => Err(DecodeError::UndefinedItem {
                offset: fspec_at,
                what: self.fspec_what,
                frn,
            }),
        }
    }

    /// Checks the kept raw items (FRN of a raw slot, bytes matching its structure, each FRN
    /// once) and returns them indexed by FRN - 1.
    pub(crate) fn raw_by_frn<'a>(
        &self,
        other: &'a [RawItem],
    ) -> Result<Vec<Option<&'a RawItem>>, EncodeError> {
        let mut by = vec![None; self.slots.len()];
        for item in other {
            let frn = item.frn as usize;
            let slot = frn.checked_sub(1).and_then(|i| self.slots.get(i));
            match slot {
                Some(Slot::Raw(what, format)) => {
                    format.validate(&item.data, what)?;
                    if by[frn - 1].is_some() {
                        return Err(EncodeError::BadRawItem {
                            what,
                            reason: "FRN given twice".into(),
                        });
                    }
                    by[frn - 1] = Some(item);
                }
                _ => {
                    return Err(EncodeError::RawItemFrn {
                        category: self.category,
                        frn,
                    })
                }
            }
        }
        Ok(by)
    }
}
