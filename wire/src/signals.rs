//! Termination requests versus other interruptions, for every role's waits.
//!
//! iceoryx2 0.10 reports any interrupted wait as an interruption: `Node::wait` gives
//! `NodeWaitFailure::Interrupt` when `nanosleep` fails with EINTR, a `WaitSet` gives
//! `WaitSetRunResult::Interrupt` when `epoll_wait` does. On Linux a process that was
//! stopped (SIGSTOP, Ctrl-Z's SIGTSTP) and continued (SIGCONT) sees exactly that, with no
//! handler of its own. Only SIGINT and SIGTERM are termination requests; a paused process
//! must resume where it was. iceoryx2's own flag (`SignalHandler::termination_requested`)
//! is consumed by the first look, so this module keeps the answer: once a termination
//! request was seen, every later look says so.

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use iceoryx2_bb_posix::signal::SignalHandler;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Set once SIGINT or SIGTERM was seen by any look of this process.
static TERMINATION_REQUESTED: AtomicBool = AtomicBool::new(false);

/// Records a termination request seen elsewhere (e.g. a `WaitSet`'s result).
pub fn note_termination() {
    TERMINATION_REQUESTED.store(true, Ordering::Relaxed);
}

/// True once SIGINT or SIGTERM arrived (looks without sleeping; the answer is kept). The
/// process must have a node or `WaitSet` with `SignalHandlingMode::HandleTerminationRequests`
/// (every role's), which installs the handlers.
pub fn termination_requested() -> bool {
    if TERMINATION_REQUESTED.load(Ordering::Relaxed) {
        return true;
    }
    if SignalHandler::termination_requested() {
        note_termination();
        return true;
    }
    false
}

/// Sleeps `period`; an interruption that is not a termination request (a stop and
/// continue) resumes the sleep for what is left of it. Returns `true` when a termination
/// request came (at once, or during the sleep).
pub fn pause(node: &Node<ipc::Service>, period: Duration) -> bool {
    // ~31 years at most: `Instant` arithmetic must not overflow on an absurd period.
    let period = period.min(Duration::from_secs(1_000_000_000));
    let deadline = Instant::now() + period;
    loop {
        if TERMINATION_REQUESTED.load(Ordering::Relaxed) {
            return true;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        match node.wait(left) {
            Ok(()) => return false,
            Err(NodeWaitFailure::TerminationRequest) => {
                note_termination();
                return true;
            }
            Err(NodeWaitFailure::Interrupt) => {
                if termination_requested() {
                    return true;
                }
                if Instant::now() >= deadline {
                    return false;
                }
            }
        }
    }
}

/// What a `WaitSet` wake-up means for a role's loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// SIGINT or SIGTERM: end the loop.
    Terminate,
    /// Anything else (events, a timeout, an interruption by a stop and continue): go on.
    Continue,
}

/// Classifies a `WaitSet` result: an `Interrupt` is a termination only when SIGINT or
/// SIGTERM is behind it.
pub fn classify(result: &WaitSetRunResult) -> Wake {
    match result {
        WaitSetRunResult::TerminationRequest => {
            note_termination();
            Wake::Terminate
        }
        WaitSetRunResult::Interrupt if termination_requested() => Wake::Terminate,
        _ if TERMINATION_REQUESTED.load(Ordering::Relaxed) => Wake::Terminate,
        _ => Wake::Continue,
    }
}
