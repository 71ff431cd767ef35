//! boresight's benchmarks as a library, so that the `boresight bench …`
//! subcommands, tests and examples share one implementation.
//!
//! - [`accuracy`]: the calibrator's Monte-Carlo accuracy benchmark, in-process:
//!   simulator → merged plots → calibration engine.
//! - [`latency`]: end-to-end latency against raw iceoryx2 and UDP.
//! - [`throughput`]: the pipeline's zero-loss throughput and the integrator's cost per
//!   plot.
//! - [`fusion`]: the outside comparison: the same plots through boresight's tracker and
//!   Stone Soup's GNN tracker, scored by one evaluator, plots per second of both.
//! - [`peer`]: what those two share: the peer processes, placement on cores, cleanup.

pub mod accuracy;
pub mod fusion;
pub mod latency;
pub mod peer;
pub mod throughput;
