//! boresight's benchmarks as a library, so that the `boresight bench …`
//! subcommands, tests and examples share one implementation.
//!
//! - [`accuracy`]: the calibrator's Monte-Carlo accuracy benchmark (issue 3,
//!   item 5), in-process: simulator → merged plots → calibration engine.

pub mod accuracy;
