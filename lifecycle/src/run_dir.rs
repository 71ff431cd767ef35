//! The identity and the scratch directory of one run.

use crate::LifecycleError;
use std::path::{Path, PathBuf};

/// A prefix no other run on this host uses: `tag`, this process's pid, `x`, the clock's
/// nanoseconds in hex, `_` (e.g. `bsd4242x1a2b3c_`). The pid tells runs of different
/// processes apart, the nanoseconds runs of one process; a short tag keeps it within
/// iceoryx2's 32 bytes.
pub fn unique_prefix(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("{tag}{}x{:x}_", std::process::id(), nanos)
}

/// A directory that lives as long as its run: created (with its parents) by
/// [`create`](Self::create), removed with everything in it when dropped, however the run
/// ends. Drop it only once every process that writes into it was reaped.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// Creates `path` (its parents as needed) as a private directory (0700, by `mkdir`, which
    /// never follows a symlink). Something already at `path` (a killed earlier run's
    /// directory) is removed first when it is this user's own real directory, and refused
    /// otherwise (a symlink, a file, another user's directory).
    pub fn create(path: impl Into<PathBuf>) -> Result<Self, LifecycleError> {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt};
        let path = path.into();
        let err = |source| LifecycleError::CreateRunDir {
            path: path.clone(),
            source,
        };
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(err)?;
        }
        if let Ok(meta) = std::fs::symlink_metadata(&path) {
            // SAFETY: geteuid(2) cannot fail.
            let ours = meta.uid() == unsafe { libc::geteuid() };
            if !meta.file_type().is_dir() || !ours {
                return Err(err(std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "something else (a symlink, a file or another user's directory) is there; not removed",
                )));
            }
            std::fs::remove_dir_all(&path).map_err(err)?;
        }
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&path)
            .map_err(err)?;
        Ok(Self { path })
    }

    /// `name` in the system's temporary directory.
    pub fn in_temp(name: &str) -> Result<Self, LifecycleError> {
        Self::create(std::env::temp_dir().join(name))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_dir_and_its_contents_are_removed_on_drop() {
        let name = format!("boresight-lifecycle-test-{}", unique_prefix("rd"));
        let dir = RunDir::in_temp(&name).expect("run dir");
        let path = dir.path().to_path_buf();
        std::fs::create_dir_all(path.join("sub")).expect("sub dir");
        std::fs::write(path.join("sub/state.json"), "{}").expect("file");
        assert!(path.is_dir());
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o7777;
        assert_eq!(mode, 0o700, "a run directory is private");
        drop(dir);
        assert!(!path.exists(), "{} is still there", path.display());
    }

    #[test]
    fn unique_prefixes_carry_the_tag_and_the_pid() {
        let p = unique_prefix("bsd");
        assert!(p.starts_with(&format!("bsd{}x", std::process::id())), "{p}");
        assert!(p.ends_with('_'));
        assert!(p.len() <= 32, "{p}");
        assert!(
            p.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_'),
            "{p}"
        );
    }
}
