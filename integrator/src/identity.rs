//! The `IdentityAid` role: a plot's Mode S address and Mode 3/A code against a track's, beside
//! the position (EUROCONTROL ARTAS associates so). It only ever removes or favours pairs the
//! position gate admitted; the evaluator judges by position and truth alone.
//!
//! Variant: [`CodeAid`].

use crate::associator::Hypothesis;
use crate::types::PlotOrigin;

/// A track's codes: the Mode S address every plot with one agreed on, and the Mode 3/A code of
/// its newest plot with one (codes are changed in flight; the newest is the aircraft's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TrackIdentity {
    pub mode_s_address: Option<u32>,
    pub mode_3a: Option<u16>,
}

/// What the codes say of a plot–track pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IdentityEvidence {
    /// A code disagrees: the plot is not the track's aircraft.
    Forbidden,
    /// Log-likelihood ratio the codes add (0: nothing to compare).
    Llr(f64),
}

/// The role: (plot's codes, track's codes) → evidence.
pub trait IdentityAid {
    fn assess(&self, plot: &PlotOrigin, track: &TrackIdentity) -> IdentityEvidence;
}

/// Mode S address and Mode 3/A code compared where both sides have one:
///
/// - the Mode S addresses disagree → [`IdentityEvidence::Forbidden`] (an address is the
///   airframe's, it does not change in flight);
/// - ΔL_codes = [a = a_track] L_S + [c = c_track] L_A − [c ≠ c_track] L_A′, with
///   L_S = `mode_s_match_llr` ≈ ln of P(same address | same aircraft) / P(same address |
///   another aircraft or a false plot), L_A the same for a Mode 3/A code (smaller: codes
///   repeat across aircraft), L_A′ = `mode_3a_change_llr` what a different Mode 3/A code
///   costs. A Mode 3/A code is changed in flight (a new squawk from the controller), so a
///   different one is weak evidence, never a veto: a plot that fits the track well still
///   joins it, and with an agreeing Mode S address the change costs nothing (the address
///   wins).
///
/// The associator's cost is −2 ln L, so a match lowers the pair's cost by 2 ΔL_codes
/// ([`CodeAid::apply`]), and the track score gains ΔL_codes ([`crate::score`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CodeAid {
    pub mode_s_match_llr: f64,
    pub mode_3a_match_llr: f64,
    pub mode_3a_change_llr: f64,
}

impl IdentityAid for CodeAid {
    fn assess(&self, plot: &PlotOrigin, track: &TrackIdentity) -> IdentityEvidence {
        let mut llr = 0.0;
        let mut same_address = false;
        if let (Some(a), Some(b)) = (plot.mode_s_address, track.mode_s_address) {
            if a != b {
                return IdentityEvidence::Forbidden;
            }
            llr += self.mode_s_match_llr;
            same_address = true;
        }
        if let (Some(a), Some(b)) = (plot.mode_3a, track.mode_3a) {
            if a == b {
                llr += self.mode_3a_match_llr;
            } else if !same_address {
                llr -= self.mode_3a_change_llr;
            }
        }
        IdentityEvidence::Llr(llr)
    }
}

impl CodeAid {
    /// Applies the evidence to a batch's hypotheses: forbidden pairs are removed, the cost
    /// (`neg_log_likelihood`) of the others lowered by 2 ΔL_codes. `plot_of(h.plot)` and
    /// `track_of(h.track)` give each side's codes. Returns how many pairs were forbidden.
    pub fn apply<'a>(
        &self,
        hypotheses: &mut Vec<Hypothesis>,
        plot_of: impl Fn(usize) -> Option<&'a PlotOrigin>,
        track_of: impl Fn(u64) -> Option<TrackIdentity>,
    ) -> u64 {
        let before = hypotheses.len();
        hypotheses.retain_mut(|h| {
            let (Some(p), Some(t)) = (plot_of(h.plot), track_of(h.track)) else {
                return true;
            };
            match self.assess(p, &t) {
                IdentityEvidence::Forbidden => false,
                IdentityEvidence::Llr(l) => {
                    h.score.neg_log_likelihood -= 2.0 * l;
                    true
                }
            }
        });
        (before - hypotheses.len()) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plot(s: Option<u32>, a: Option<u16>) -> PlotOrigin {
        PlotOrigin {
            mode_s_address: s,
            mode_3a: a,
            ..Default::default()
        }
    }

    const AID: CodeAid = CodeAid {
        mode_s_match_llr: 9.0,
        mode_3a_match_llr: 4.0,
        mode_3a_change_llr: 3.0,
    };

    #[test]
    fn a_disagreeing_address_forbids_an_agreeing_code_adds_evidence() {
        let track = TrackIdentity {
            mode_s_address: Some(0x3C6589),
            mode_3a: Some(0o1234),
        };
        assert_eq!(
            AID.assess(&plot(Some(0x3C6589), Some(0o1234)), &track),
            IdentityEvidence::Llr(13.0)
        );
        assert_eq!(
            AID.assess(&plot(Some(0x3C658A), Some(0o1234)), &track),
            IdentityEvidence::Forbidden
        );
        // A new squawk: weak evidence against without an address, nothing against with an
        // agreeing one.
        assert_eq!(
            AID.assess(&plot(None, Some(0o7000)), &track),
            IdentityEvidence::Llr(-3.0)
        );
        assert_eq!(
            AID.assess(&plot(Some(0x3C6589), Some(0o7000)), &track),
            IdentityEvidence::Llr(9.0)
        );
        // A primary-only plot, or a track without codes: nothing to compare.
        assert_eq!(
            AID.assess(&plot(None, None), &track),
            IdentityEvidence::Llr(0.0)
        );
        assert_eq!(
            AID.assess(&plot(Some(1), Some(2)), &TrackIdentity::default()),
            IdentityEvidence::Llr(0.0)
        );
    }
}
