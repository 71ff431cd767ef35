//! The `Associator` role: which admitted plot–track pairs become updates, for one batch
//! (the plots of one radar's sector, or a single plot).
//!
//! Variants: [`GlobalNearestNeighbourAssociator`] (optimal one-to-one assignment, the tight-gate
//! integrator) and [`NearestNeighbourAssociator`] (the prior-art baseline).

mod gnn;
mod hungarian;
mod nearest_neighbour;

pub use gnn::GlobalNearestNeighbourAssociator;
pub use hungarian::solve_assignment;
pub use nearest_neighbour::NearestNeighbourAssociator;

use crate::gate::GateScore;

/// One admitted pair: plot index in the batch, track id, and the gate's score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    pub plot: usize,
    pub track: u64,
    pub score: GateScore,
}

/// One decided update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Assignment {
    pub plot: usize,
    pub track: u64,
}

/// The role: hypotheses (only pairs inside the gate) → assignments, sorted by plot index.
/// Plots without an assignment are left for the initiator.
pub trait Associator {
    fn associate(&self, hypotheses: &[Hypothesis]) -> Vec<Assignment>;
}
