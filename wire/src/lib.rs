//! The wire contract of boresight, defined once.
//!
//! Every process (publisher, calibrator, integrator, launcher, benchmarks)
//! depends on this crate and on nothing of each other. It holds:
//! - the payloads [`Plot`], [`Correction`], [`Target`] and the batch headers
//!   that travel in iceoryx2 shared memory (`#[repr(C)]`, [`ZeroCopySend`],
//!   pinned type names, units in field names);
//! - the service names and QoS constants ([`services`]);
//! - helpers that open each service the same way in every process;
//! - one validation function per payload, which every consumer calls: a
//!   process never trusts what another wrote into shared memory; for plots,
//!   [`PlotCheck`] (validation, each radar's order, rejections counted by
//!   reason), run once per process by its intake ([`consumer`]);
//! - the correction table and the correction arithmetic ([`correction`]: M6,
//!   M7a, M7b applied and undone, with the sign convention), used alike by the
//!   radar, the calibrator and the integrator;
//! - [`Percentiles`], the one latency summary the roles report.
//!
//! Every payload derives `bytemuck::Pod`, so the compiler refuses padding in it,
//! and its size and alignment are asserted at compile time beside its definition.
//!
//! Batching: every plot service carries *slices* of plots (`[Plot]`) under a
//! [`PlotBatchHeader`]. A one-plot sample is a slice of length 1 (lowest
//! latency); a per-sector slice carries all plots of one antenna sector
//! (highest throughput); an empty slice is a watermark (the radar's
//! antenna swept past that time: there is nothing older still to come), the
//! shared-memory counterpart of an ASTERIX CAT034 sector crossing message.
//!
//! [`ZeroCopySend`]: iceoryx2::prelude::ZeroCopySend

pub mod check;
pub mod consumer;
pub mod correction;
pub mod order;
pub mod percentiles;
pub mod plot;
pub mod radar;
pub mod services;
pub mod signals;
pub mod target;
pub mod time;

pub use check::{PlotCheck, PlotOrderCheck};
pub use correction::{
    Correction, CorrectionHeader, CorrectionLimits, CorrectionParameters, CorrectionRejection,
    CorrectionState, CorrectionTable, CorrectionTableError, CorrectionTableStats,
    CORRECTION_LAYOUT_VERSION,
};
pub use percentiles::Percentiles;
pub use plot::{Plot, PlotBatchHeader, PlotFlags, PlotRejection};
pub use radar::{RadarId, RadarSet, RadarSite, SystemOrigin, MAX_RADARS};
pub use services::{ServiceError, Services};
pub use target::{Target, TargetHeader, TargetRejection, TargetStatus, TargetsReady};
pub use time::monotonic_ns;
