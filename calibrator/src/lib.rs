//! boresight's calibration engine: radar antenna alignment (azimuth bias)
//! estimation by range intersection, the method of `docs/method.md`, as an
//! in-process library, and the calibrator role (iceoryx2, watermark ordering,
//! publishing, persistence to file) that wraps [`Calibrator`] ([`role`]).
//!
//! The pipeline, one module per role:
//! - [`sync`]: synchronized samples: the same aircraft seen by 2–3 radars at one
//!   instant (identity or gate association, interpolation in each radar's frame);
//! - [`intersection`]: the reference point Q by range intersection, rules M1–M5
//!   (plane decisions, exact refinement on the WGS-84 earth; [`earth`]);
//! - [`correction`]: the correction amount, rule M6;
//! - [`estimator`]: the [`estimator::BiasEstimator`] role and its variants,
//!   `running-mean` (the method's recursive average), `weighted` (inverse
//!   covariance, reaches the Cramér–Rao bound) and `joint` (azimuth bias, range
//!   offset and gain, time offset, with the height a per-sample nuisance;
//!   [`atmosphere`] converts the pressure altitudes);
//! - [`crlb`]: the Cramér–Rao bound of the samples used, online;
//! - [`engine`]: [`Calibrator`], which runs them, counts every rejection and
//!   serialises its whole state;
//! - [`role`]: the process ([`run()`]) and its in-process replay: the only part of the crate
//!   that touches shared memory or files.
//!
//! The plots reach the engine checked: the wire contract's `PlotCheck` (validation, each
//! radar's order) runs once per process, in the role's intake; in-process callers run it
//! themselves ([`Calibrator::plot_check`]).
//!
//! Sign convention: bias = measured − true azimuth; a correction is its negative,
//! and corrected azimuth = measured + correction.

// `!(x > 0.0)` is how this crate says "not a positive number": it is true for NaN,
// which `x <= 0.0` is not. Every such test guards against non-finite input.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// The pressure-altitude model is the geo crate's (one definition for calibrator and integrator).
pub use boresight_geo::atmosphere;
pub mod config;
pub mod correction;
pub mod crlb;
pub mod earth;
pub mod engine;
pub mod estimator;
pub mod information;
pub mod intersection;
pub mod sync;

pub use config::{
    CalibratorConfig, ConfigError, ConvergenceConfig, EstimatorKind, Forgetting,
    IntersectionConfig, JointConfig, ResidualGateConfig, SyncConfig, SyncMode,
};
pub use engine::{
    Calibrator, CalibratorStats, ProcessOutcome, RadarEstimate, SampleRejection, StateError,
};
pub use estimator::{BiasEstimate, BiasEstimator, JointEstimate, JointState};
pub mod role;
// The role's module at its old path (`boresight_calibrator::run::…`).
pub use role::run;
pub use role::{
    CalibratorReport, CalibratorRoleConfig, CalibratorRoleError, EstimateReport,
    JointParametersReport,
};
