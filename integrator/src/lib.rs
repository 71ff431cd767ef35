//! The fusion engine of boresight, method rules M7–M9 (docs/method.md), and the integrator role
//! that runs it as a process.
//!
//! A [`Tracker`] turns the plots of several radars into system tracks ([`Target`] updates) in
//! the stereographic system plane. The pipeline, one role per module (Stone Soup vocabulary:
//! the module is the role, the type is `<Method><Role>`, the method is the role's verb):
//!
//! ```text
//! Plot (checked) ─▶ Corrector (M7a / M7b) ─▶ MeasurementModel
//!      ─▶ Hypothesiser (spatial index ─▶ Predictor ─▶ Gate) ─▶ Associator (per batch)
//!      ─▶ IdentityAid (codes) ─▶ Updater (Kalman) ─▶ Target
//!      └─▶ Initiator (track score / M of N)   Deleter (score / missed scans) ─▶ Target (deleted)
//!                 ▲ ClutterModel (false-plot density per radar and cell)
//! ```
//!
//! - [`corrector`]: M7a, the integrator corrects each plot's azimuth with the latest converged
//!   [`Correction`](boresight_wire::Correction) of its radar; M7b, a plot flagged
//!   `CORRECTED_AT_SOURCE` is never corrected twice; a radar without a converged correction is
//!   fused uncorrected with its covariance widened by the bias uncertainty, never dropped.
//! - [`measurement`]: plot → position and covariance in the system plane (exact WGS-84 chain).
//! - [`hypothesiser`], [`predictor`], [`gate`], [`identity`], [`associator`], [`updater`],
//!   [`initiator`], [`deleter`], [`clutter`]: the tracking roles; [`score`] the sequential
//!   track score (SPRT) the initiator and deleter decide by; [`spatial_index`] keeps gating cost per plot independent
//!   of the track count, [`prefilter`] excludes most candidates before their prediction.
//! - [`config`]: the three configurations the product compares (M9): corrected + tight gate,
//!   uncorrected + tight gate, and the prior-art baseline (uncorrected + fixed wide window +
//!   nearest neighbour), named by [`FusionPreset`] and built by [`TrackerConfig::preset`].
//! - [`evaluate`]: pure metrics over a run against caller-supplied truth (false merge, split,
//!   RMSE, completeness). It is never used by the tracker.
//!
//! The integrator associates by position, with the codes as aids ([`identity`], configurable
//! off with `use_codes`): a Mode S address or Mode 3/A code that disagrees with a track's
//! forbids the pair, one that agrees adds evidence. Truth ids never take part in association
//! (they are only copied into `Target::newest_plot_truth_id`, for the evaluator).
//!
//! The plots reach the tracker checked: [`PlotCheck`](boresight_wire::PlotCheck) (validation,
//! each radar's order) runs once per process, in the role's intake; in-process callers run it
//! themselves.
//!
//! [`role`] is the process: the iceoryx2 intake, correction subscriber and target publisher
//! around the [`Tracker`] ([`run()`]), and the CAT062 output ([`cat062_out`]). It is the only part
//! of the crate that touches shared memory or sockets (the algorithms above use the wire
//! contract's types only).
//!
//! [`Target`]: boresight_wire::Target

pub mod associator;
pub mod clutter;
pub mod config;
pub mod corrector;
pub mod deleter;
pub mod evaluate;
pub mod gate;
pub(crate) mod height;
pub mod hypothesiser;
pub mod identity;
pub mod initiator;
pub mod measurement;
pub mod predictor;
pub mod prefilter;
pub mod replay;
pub mod role;
pub mod score;
pub mod spatial_index;
mod track;
pub mod tracker;
pub mod types;
pub mod updater;

pub use config::{
    AssociationConfig, ClutterConfig, ConfigError, CorrectionConfig, FusionPreset, GateConfig,
    InitiationConfig, ScoreConfig, TrackerConfig, WIDE_GATE_M,
};
pub use corrector::{CorrectionTable, CorrectionTableError, CorrectionTableStats};
pub use evaluate::{evaluate, EvaluateError, EvaluationConfig, FusionMetrics, TruthInterval};
pub use replay::{replay, Replay};
pub use tracker::{Rejection, Tracker, TrackerStats};
pub use types::{GaussianState, ImmState, Measurement, PlotOrigin, MODES};
// The role's modules at their old paths (`boresight_integrator::run::…`, `::cat062_out::…`).
pub use role::{cat062_out, run};
pub use role::{IntegratorReport, IntegratorRoleConfig, IntegratorRoleError};
