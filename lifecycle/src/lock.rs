//! One run per prefix: a run holds an exclusive `flock` on its prefix's lock file for its
//! whole life, so a second run with the same prefix is refused at once (instead of
//! waiting, then sweeping the first run's shared memory), and the sweep can tell which
//! other prefixes are alive.

use crate::LifecycleError;
use std::fs::File;
use std::io::Write;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The lock files' folder: the system's temporary directory.
fn lock_dir() -> PathBuf {
    std::env::temp_dir()
}

const LOCK_PREFIX: &str = "boresight-prefix-";
const LOCK_SUFFIX: &str = ".lock";

/// The lock file of `prefix`.
pub fn lock_path(prefix: &str) -> PathBuf {
    lock_dir().join(format!("{LOCK_PREFIX}{prefix}{LOCK_SUFFIX}"))
}

/// The exclusive lock of one prefix, held until dropped (the lock file is removed then).
#[derive(Debug)]
pub struct PrefixLock {
    file: File,
    path: PathBuf,
}

fn open_nofollow(path: &Path, create: bool) -> std::io::Result<File> {
    std::fs::OpenOptions::new()
        .read(true)
        .write(create)
        .create(create)
        .mode(0o600)
        // A planted symlink is never followed.
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

fn flock(file: &File, op: libc::c_int) -> bool {
    use std::os::fd::AsRawFd;
    // SAFETY: flock(2) on a descriptor we own.
    unsafe { libc::flock(file.as_raw_fd(), op | libc::LOCK_NB) == 0 }
}

impl PrefixLock {
    /// Takes the lock of `prefix`, or fails at once when another run holds it.
    pub fn acquire(prefix: &str) -> Result<Self, LifecycleError> {
        let path = lock_path(prefix);
        let io = |source| LifecycleError::Lock {
            path: path.clone(),
            source,
        };
        loop {
            let file = open_nofollow(&path, true).map_err(io)?;
            if !flock(&file, libc::LOCK_EX) {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                return Err(LifecycleError::PrefixInUse {
                    prefix: prefix.to_string(),
                    holder: holder.trim().to_string(),
                });
            }
            // The holder before us may have removed the file between our open and our
            // lock: then we locked a file nobody else can see; take the lock again.
            let ours = file.metadata().map_err(io)?;
            match std::fs::symlink_metadata(&path) {
                Ok(m) if m.ino() == ours.ino() && m.dev() == ours.dev() => {
                    let mut f = &file;
                    let _ = f.set_len(0);
                    let _ = writeln!(f, "pid {}", std::process::id());
                    return Ok(Self { file, path });
                }
                _ => continue,
            }
        }
    }
}

impl Drop for PrefixLock {
    fn drop(&mut self) {
        // Removed while still locked, so a run waiting on this file retries on a new one.
        let _ = std::fs::remove_file(&self.path);
        let _ = &self.file;
    }
}

/// Prefixes other than `prefix` that start with it and whose run is alive (its lock is
/// held): their files also start with `prefix`, and the sweep must leave them alone.
pub fn live_longer_prefixes(prefix: &str) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(lock_dir()) else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let other = name.strip_prefix(LOCK_PREFIX)?.strip_suffix(LOCK_SUFFIX)?;
            (other != prefix && other.starts_with(prefix)).then(|| other.to_string())
        })
        .filter(|other| {
            // Alive when its lock cannot be shared.
            open_nofollow(&lock_path(other), false)
                .map(|f| {
                    let free = flock(&f, libc::LOCK_SH);
                    if free {
                        flock(&f, libc::LOCK_UN);
                    }
                    !free
                })
                .unwrap_or(false)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_of_a_prefix_is_refused_and_the_lock_is_freed_on_drop() {
        let prefix = crate::unique_prefix("lk");
        let first = PrefixLock::acquire(&prefix).expect("first");
        match PrefixLock::acquire(&prefix) {
            Err(LifecycleError::PrefixInUse { holder, .. }) => {
                assert_eq!(holder, format!("pid {}", std::process::id()))
            }
            other => panic!("second lock: {other:?}"),
        }
        // A longer live prefix is seen by the sweep of the shorter one.
        let longer = format!("{prefix}X");
        let held = PrefixLock::acquire(&longer).expect("longer");
        assert_eq!(live_longer_prefixes(&prefix), vec![longer.clone()]);
        drop(held);
        assert!(live_longer_prefixes(&prefix).is_empty());
        drop(first);
        assert!(!lock_path(&prefix).exists());
        let again = PrefixLock::acquire(&prefix).expect("free again");
        drop(again);
    }

    #[test]
    fn a_planted_symlink_at_the_lock_path_is_not_followed() {
        let prefix = crate::unique_prefix("ls");
        let target = std::env::temp_dir().join(format!("boresight-lock-target-{prefix}"));
        std::fs::write(&target, "keep").expect("target");
        std::os::unix::fs::symlink(&target, lock_path(&prefix)).expect("symlink");
        assert!(matches!(
            PrefixLock::acquire(&prefix),
            Err(LifecycleError::Lock { .. })
        ));
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        let _ = std::fs::remove_file(lock_path(&prefix));
        let _ = std::fs::remove_file(&target);
    }
}
