//! The life of a child process, from spawn to reap, defined once for everything in
//! boresight that starts processes: the launcher (`boresight demo` / `run`), the
//! benchmarks and the multi-process tests.
//!
//! - [`ManagedProcess`]: a child started with a parent-death signal, its standard output
//!   collected on a thread, stopped by the ladder SIGTERM → grace → SIGKILL ([`stop_all`]),
//!   reaped with `wait4` (exit status and CPU time, [`Exit`]); dropping it stops and reaps it.
//! - [`last_json_line`]: how a role's result is found in its output.
//! - [`unique_prefix`] and [`RunDir`]: the identity and the scratch directory of one run.
//! - [`PrivateDir`]: a role's private state directory (0700, no symlinks, atomic writes).
//! - [`remove_leftovers`]: the sweep of what iceoryx2 left under a run's prefix.
//!
//! Linux only (`PR_SET_PDEATHSIG`, `wait4`).

mod leftovers;
mod lock;
mod private_dir;
mod process;
mod run_dir;

pub use leftovers::owned_by;
pub use leftovers::{
    find_leftovers, find_leftovers_in, remove_leftovers, remove_leftovers_in, ICEORYX2_DIRS,
};
pub use lock::{live_longer_prefixes, lock_path, PrefixLock};
pub use private_dir::{PrivateDir, PrivateDirError};
pub use process::{stop_all, CpuTimes, Exit, ManagedProcess, PARENT_GONE_EXIT_CODE, STOP_GRACE};
pub use run_dir::{unique_prefix, RunDir};

use std::path::PathBuf;

/// What can go wrong in a process's or a run's life.
#[derive(Debug, thiserror::Error)]
pub enum LifecycleError {
    /// The program could not be started (not found, not executable, or the pre-exec
    /// step failed in the child).
    #[error("starting {name}")]
    Spawn {
        name: String,
        #[source]
        source: std::io::Error,
    },
    /// Another run holds the prefix.
    #[error("another run is using prefix {prefix:?} ({holder}); choose another --prefix, or wait for it to end")]
    PrefixInUse { prefix: String, holder: String },
    /// The prefix's lock file could not be opened.
    #[error("the lock file {} of the run's prefix", path.display())]
    Lock {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A run directory could not be created.
    #[error("creating {}", path.display())]
    CreateRunDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The last line of a child's output that is a JSON object: every role prints its result
/// as one JSON line at the end, after whatever else it printed.
pub fn last_json_line(output: &str) -> Option<&str> {
    output
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('{'))
}

#[cfg(test)]
mod tests {
    use super::last_json_line;

    #[test]
    fn the_last_json_object_line_is_the_result() {
        let out = "starting\n{\"a\":1}\nnoise\n  {\"b\":2}\ntrailer\n";
        assert_eq!(last_json_line(out), Some("  {\"b\":2}"));
        assert_eq!(last_json_line("{\"only\":true}"), Some("{\"only\":true}"));
    }

    #[test]
    fn output_without_a_json_object_has_no_result() {
        assert_eq!(last_json_line(""), None);
        assert_eq!(last_json_line("[1,2]\nplain text\n"), None);
    }
}
