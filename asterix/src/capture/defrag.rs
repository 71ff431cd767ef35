//! IP reassembly for captures: fragments of one datagram (IPv4, or IPv6 with a fragment
//! header) are collected by [`FragmentKey`] until they cover the datagram, in any order,
//! duplicates allowed.
//!
//! Bounded and counted, because a capture is input: at most [`MAX_PENDING_DATAGRAMS`]
//! datagrams wait at once (the oldest gives way), a datagram waits at most
//! [`FRAGMENT_TIMEOUT_NS`] of capture time (Linux's `ipfrag_time`, 30 s) or, in a capture
//! without times, [`FRAGMENT_TIMEOUT_PACKETS`] packets; one that never completes, whose
//! fragments overlap with different bytes or whose end is contradictory is dropped and
//! reported as [`CaptureError::IncompleteDatagram`] (non-fatal), never a panic.
//!
//! Why not `etherparse`'s `IpDefragPool`: it keeps every unfinished datagram until the
//! caller removes it and says nothing about what it removes ("NOT safe against out of
//! memory", its documentation says); counting each lost fragment, bounding memory and
//! timing out by capture time is the bookkeeping this module is, so the crate would add a
//! dependency without removing code.

use super::net::{FragmentKey, FragmentView};
use super::CaptureError;
use std::collections::HashMap;

/// Datagrams in reassembly at once; one more drops the oldest (counted).
pub const MAX_PENDING_DATAGRAMS: usize = 64;
/// How long a datagram may wait for its fragments, capture time (Linux `ipfrag_time`).
pub const FRAGMENT_TIMEOUT_NS: i64 = 30_000_000_000;
/// The same for captures without times: packets read since the datagram's first fragment.
pub const FRAGMENT_TIMEOUT_PACKETS: u64 = 10_000;
/// Largest reassembled IP payload (the 16-bit length fields).
pub const MAX_REASSEMBLED_OCTETS: usize = 65_535;
/// Distinct fragments one datagram may have (65 535 octets in 64-octet pieces): more is a
/// flood, and the datagram is given up.
pub const MAX_FRAGMENTS_PER_DATAGRAM: usize = 1024;

#[derive(Debug)]
struct Pending {
    first_t_ns: Option<i64>,
    first_packet: u64,
    /// (offset, bytes), in arrival order.
    pieces: Vec<(usize, Vec<u8>)>,
    /// Payload length, once the last fragment (more = 0) arrived.
    end: Option<usize>,
    octets: usize,
}

/// Why a datagram was given up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IncompleteReason {
    /// Its fragments did not all arrive within the timeout.
    TimedOut,
    /// The capture ended first.
    CaptureEnded,
    /// Too many datagrams were in reassembly: the oldest gave way.
    Evicted,
    /// Fragments overlap with different bytes, disagree on the end, exceed 65 535 octets or
    /// [`MAX_FRAGMENTS_PER_DATAGRAM`].
    Inconsistent,
}

impl IncompleteReason {
    pub fn as_str(self) -> &'static str {
        match self {
            IncompleteReason::TimedOut => "timed out",
            IncompleteReason::CaptureEnded => "capture ended",
            IncompleteReason::Evicted => "too many datagrams in reassembly",
            IncompleteReason::Inconsistent => "inconsistent fragments",
        }
    }
}

/// A datagram reassembled from its fragments: the IP payload (IPv6: its fragmentable part)
/// with the key that names its protocol / next header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reassembled {
    pub key: FragmentKey,
    pub payload: Vec<u8>,
    pub fragments: u32,
}

/// Collects fragments into datagrams (see the module documentation).
#[derive(Debug, Default)]
pub struct Reassembler {
    pending: HashMap<FragmentKey, Pending>,
    packets: u64,
}

fn incomplete(p: &Pending, why: IncompleteReason) -> CaptureError {
    CaptureError::IncompleteDatagram {
        fragments: p.pieces.len() as u32,
        octets: p.octets as u64,
        why: why.as_str(),
    }
}

impl Reassembler {
    pub fn new() -> Self {
        Self::default()
    }

    /// Datagrams waiting for fragments.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Notes that a packet was read at `t_ns` (for the timeout) and returns the datagrams
    /// given up by then, oldest first.
    pub fn tick(&mut self, t_ns: Option<i64>) -> Vec<CaptureError> {
        self.packets += 1;
        let packets = self.packets;
        let mut expired: Vec<(i64, u64, FragmentKey)> = self
            .pending
            .iter()
            .filter(|(_, p)| match (t_ns, p.first_t_ns) {
                (Some(now), Some(first)) => now.saturating_sub(first) > FRAGMENT_TIMEOUT_NS,
                _ => packets.saturating_sub(p.first_packet) > FRAGMENT_TIMEOUT_PACKETS,
            })
            .map(|(k, p)| (p.first_t_ns.unwrap_or(0), p.first_packet, *k))
            .collect();
        expired.sort_by_key(|&(t, n, _)| (t, n));
        expired
            .into_iter()
            .filter_map(|(.., k)| self.pending.remove(&k))
            .map(|p| incomplete(&p, IncompleteReason::TimedOut))
            .collect()
    }

    /// Takes one fragment: the datagram when it is complete, what was given up meanwhile
    /// (an eviction, or this datagram when its fragments contradict each other).
    pub fn push(
        &mut self,
        t_ns: Option<i64>,
        f: &FragmentView<'_>,
    ) -> (Option<Reassembled>, Vec<CaptureError>) {
        let mut given_up = Vec::new();
        if !self.pending.contains_key(&f.key) && self.pending.len() >= MAX_PENDING_DATAGRAMS {
            let oldest = self
                .pending
                .iter()
                .min_by_key(|(_, p)| (p.first_t_ns.unwrap_or(0), p.first_packet))
                .map(|(k, _)| *k);
            if let Some(p) = oldest.and_then(|k| self.pending.remove(&k)) {
                given_up.push(incomplete(&p, IncompleteReason::Evicted));
            }
        }
        let packets = self.packets;
        let p = self.pending.entry(f.key).or_insert_with(|| Pending {
            first_t_ns: t_ns,
            first_packet: packets,
            pieces: Vec::new(),
            end: None,
            octets: 0,
        });
        let end = f.offset + f.data.len();
        // A fragment that is not the last must carry a multiple of 8 octets (RFC 791/8200).
        let mut bad = end > MAX_REASSEMBLED_OCTETS || (f.more && !f.data.len().is_multiple_of(8));
        if !f.more {
            bad |= p.end.is_some_and(|e| e != end);
            p.end = Some(end);
        }
        bad |= p.end.is_some_and(|e| end > e);
        // Overlaps must agree byte for byte (a duplicate is harmless, a rewrite is not).
        let mut duplicate = false;
        for (o, d) in &p.pieces {
            let (lo, hi) = ((*o).max(f.offset), (o + d.len()).min(end));
            if lo < hi && d[lo - o..hi - o] != f.data[lo - f.offset..hi - f.offset] {
                bad = true;
            }
            duplicate |= *o == f.offset && d.as_slice() == f.data;
        }
        if !duplicate {
            p.pieces.push((f.offset, f.data.to_vec()));
            p.octets += f.data.len();
        }
        // Overlapping copies could hold far more than the datagram: twice its largest size
        // is a flood (64 datagrams × 128 KiB bounds the memory).
        bad |= p.pieces.len() > MAX_FRAGMENTS_PER_DATAGRAM || p.octets > 2 * MAX_REASSEMBLED_OCTETS;
        if bad {
            if let Some(p) = self.pending.remove(&f.key) {
                given_up.push(incomplete(&p, IncompleteReason::Inconsistent));
            }
            return (None, given_up);
        }
        let Some(total) = p.end else {
            return (None, given_up);
        };
        let mut spans: Vec<(usize, usize)> =
            p.pieces.iter().map(|(o, d)| (*o, o + d.len())).collect();
        spans.sort_unstable();
        let mut covered = 0;
        for (lo, hi) in spans {
            if lo > covered {
                return (None, given_up);
            }
            covered = covered.max(hi);
        }
        if covered < total {
            return (None, given_up);
        }
        let Some(p) = self.pending.remove(&f.key) else {
            return (None, given_up);
        };
        let mut payload = vec![0u8; total];
        for (o, d) in &p.pieces {
            payload[*o..o + d.len()].copy_from_slice(d);
        }
        (
            Some(Reassembled {
                key: f.key,
                payload,
                fragments: p.pieces.len() as u32,
            }),
            given_up,
        )
    }

    /// Gives up every datagram still waiting (the capture ended), oldest first.
    pub fn finish(&mut self) -> Vec<CaptureError> {
        let mut rest: Vec<Pending> = self.pending.drain().map(|(_, p)| p).collect();
        rest.sort_by_key(|p| (p.first_t_ns.unwrap_or(0), p.first_packet));
        rest.iter()
            .map(|p| incomplete(p, IncompleteReason::CaptureEnded))
            .collect()
    }
}
