//! The integrator role: the process around [`Tracker`](crate::Tracker) (iceoryx2, the plot
//! intake, the correction table, the target publisher) and its CAT062 output. Everything
//! else in this crate is the fusion algorithm, free of processes and shared memory.

pub mod cat062_out;
pub mod run;
pub mod status;

pub use run::{run, IntegratorReport, IntegratorRoleConfig, IntegratorRoleError};
