//! The command line's exit codes (README, "Exit codes"), and which termination signal came.
//!
//! | code | meaning |
//! |------|---------|
//! | 0    | done |
//! | 1    | runtime failure (a process failed, a file could not be written, ...) |
//! | 2    | usage: bad arguments, or a scenario/deployment file that is not valid |
//! | 3    | done, but data was lost on the way (the report says where) |
//! | 130  | stopped by SIGINT (128 + 2), every process stopped and reaped |
//! | 143  | stopped by SIGTERM (128 + 15), after the processes persisted their state |

use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

pub const FAILURE: u8 = 1;
pub const USAGE: u8 = 2;
pub const DATA_LOST: u8 = 3;
pub const SIGINT: u8 = 130;
pub const SIGTERM: u8 = 143;

/// An error in what the user gave (arguments, files): exit code [`USAGE`].
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// The exit code of an error that ended a command: [`USAGE`] for what the user asked that
/// cannot be done as asked, refused before any work starts (bad arguments, invalid scenario or
/// deployment files, a source that is no recording, a prefix another run holds, a calibrator
/// state path that is not private or holds a state not asked to be resumed), else [`FAILURE`].
pub fn code_of(e: &anyhow::Error) -> u8 {
    use boresight_calibrator::role::CalibratorRoleError;
    let usage = e.chain().any(|c| {
        c.is::<UsageError>()
            || c.is::<boresight_scenario::ScenarioError>()
            || matches!(
                c.downcast_ref::<boresight_lifecycle::LifecycleError>(),
                Some(boresight_lifecycle::LifecycleError::PrefixInUse { .. })
            )
            || matches!(
                c.downcast_ref::<CalibratorRoleError>(),
                Some(CalibratorRoleError::StateDir { .. } | CalibratorRoleError::StaleState { .. })
            )
    });
    if usage {
        USAGE
    } else {
        FAILURE
    }
}

/// The termination signal seen (0: none yet).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// The handler that was installed before ours (iceoryx2's), called after ours.
static PREVIOUS: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];

extern "C" fn record(signal: libc::c_int) {
    // Only async-signal-safe work: an atomic store and a call of the previous handler.
    let _ = SIGNAL.compare_exchange(0, signal, Ordering::Relaxed, Ordering::Relaxed);
    let slot = if signal == libc::SIGTERM { 1 } else { 0 };
    let previous = PREVIOUS[slot].load(Ordering::Relaxed);
    if previous != 0 && previous != libc::SIG_IGN && previous != libc::SIG_DFL {
        // SAFETY: `previous` is the sa_handler that was installed for this signal.
        let f: extern "C" fn(libc::c_int) = unsafe { std::mem::transmute(previous) };
        f(signal);
    }
}

/// Records which of SIGINT/SIGTERM comes, in front of the handlers already installed
/// (iceoryx2's, which wake its waits): call after the process's `WaitSet` waited once
/// (iceoryx2 installs its handlers lazily); calling again is harmless.
pub fn watch_termination_signals() {
    for (slot, signal) in [libc::SIGINT, libc::SIGTERM].into_iter().enumerate() {
        // SAFETY: plain sigaction calls on zeroed, then filled, structs.
        unsafe {
            let mut old: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(signal, std::ptr::null(), &mut old) != 0 {
                continue;
            }
            if old.sa_sigaction == record as extern "C" fn(libc::c_int) as usize {
                continue; // already ours
            }
            if old.sa_flags & libc::SA_SIGINFO != 0 {
                // A three-argument handler cannot be chained through `record`: leave it.
                continue;
            }
            PREVIOUS[slot].store(old.sa_sigaction, Ordering::Relaxed);
            let mut new: libc::sigaction = std::mem::zeroed();
            new.sa_sigaction = record as extern "C" fn(libc::c_int) as usize;
            new.sa_mask = old.sa_mask;
            new.sa_flags = old.sa_flags;
            libc::sigaction(signal, &new, std::ptr::null_mut());
        }
    }
}

/// For a role started by hand (`publisher`, `calibrator`, `integrator`): installs iceoryx2's
/// handlers at once (they come lazily, with the first use of its signal handler) and ours in
/// front of them, so that which termination signal ends the role sets its exit code
/// ([`termination_signal_code`]).
pub fn watch_termination_signals_from_start() {
    // The first look creates iceoryx2's handler (and consumes nothing: no signal came yet).
    let _ = iceoryx2_bb_posix::signal::SignalHandler::last_signal();
    watch_termination_signals();
}

/// [`SIGTERM`] or [`SIGINT`] when one of them came (the role ended its loop on it), else `None`.
pub fn termination_signal_code() -> Option<u8> {
    match SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        _ => Some(termination_code()),
    }
}

/// The exit code for a run ended by a termination signal: [`SIGTERM`] or [`SIGINT`].
pub fn termination_code() -> u8 {
    if SIGNAL.load(Ordering::Relaxed) == libc::SIGTERM {
        SIGTERM
    } else {
        SIGINT
    }
}
