//! A private directory for what a role keeps between its publications and its runs (the
//! calibrator's state): only its owner can enter it, nothing in it is reached through a
//! symlink, and a file in it is replaced atomically and durably.
//!
//! - The directory is created with mode 0700 by `mkdir` (which never follows a symlink and
//!   fails on anything already there); an existing one is accepted only when it is a real
//!   directory (not a symlink), owned by this process's user, with no group or other access.
//! - Every file operation is relative to the directory's descriptor (`openat`, `renameat`),
//!   so the checked directory is the one written, whatever its path is changed to later.
//! - [`PrivateDir::write_atomic`]: a new temporary file (`O_CREAT | O_EXCL | O_NOFOLLOW`,
//!   0600) is written and `fsync`ed, renamed over the old file, and the directory `fsync`ed:
//!   after a crash the file is the old one or the new one, never a mix or empty.

use std::ffi::CString;
use std::fs::File;
use std::io::Write;
use std::os::fd::{AsRawFd, FromRawFd};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Why a private directory or a file in it could not be used.
#[derive(Debug, thiserror::Error)]
pub enum PrivateDirError {
    /// The directory (or the file) exists but is not private to this user.
    #[error("{} {why}", path.display())]
    NotPrivate { path: PathBuf, why: String },
    /// A system call failed.
    #[error("{op} {}: {source}", path.display())]
    Io {
        op: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// A directory only its owner can use (see the module's documentation).
#[derive(Debug)]
pub struct PrivateDir {
    path: PathBuf,
    dir: File,
}

fn euid() -> u32 {
    // SAFETY: geteuid(2) cannot fail.
    unsafe { libc::geteuid() }
}

fn c_name(path: &Path, name: &str) -> Result<CString, PrivateDirError> {
    let bad = || PrivateDirError::NotPrivate {
        path: path.join(name),
        why: "is not a plain file name".into(),
    };
    if name.is_empty() || name.contains('/') || name == "." || name == ".." {
        return Err(bad());
    }
    CString::new(name.as_bytes()).map_err(|_| bad())
}

fn last_error(op: &'static str, path: PathBuf) -> PrivateDirError {
    PrivateDirError::Io {
        op,
        path,
        source: std::io::Error::last_os_error(),
    }
}

/// Owner and mode of an open descriptor: ours and without group/other access.
fn check_private(path: &Path, meta: &std::fs::Metadata, kind: &str) -> Result<(), PrivateDirError> {
    let not = |why: String| PrivateDirError::NotPrivate {
        path: path.to_path_buf(),
        why,
    };
    if meta.uid() != euid() {
        return Err(not(format!(
            "belongs to uid {}, not to this user (uid {}): the {kind} must be this user's own",
            meta.uid(),
            euid()
        )));
    }
    if meta.mode() & 0o077 != 0 {
        return Err(not(format!(
            "has mode {:04o}: others may read or replace it; make it private (chmod 700 for a directory, 600 for a file)",
            meta.mode() & 0o7777
        )));
    }
    Ok(())
}

impl PrivateDir {
    /// Opens the private directory at `path`, creating it (and not its parents) with mode
    /// 0700 when it is missing. Refused: a symlink, anything but a directory, a directory of
    /// another user or with group/other access.
    pub fn open_or_create(path: &Path) -> Result<Self, PrivateDirError> {
        match std::fs::DirBuilder::new().mode(0o700).create(path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(source) => {
                return Err(PrivateDirError::Io {
                    op: "creating the directory",
                    path: path.to_path_buf(),
                    source,
                })
            }
        }
        let c =
            CString::new(path.as_os_str().as_bytes()).map_err(|_| PrivateDirError::NotPrivate {
                path: path.to_path_buf(),
                why: "holds a NUL byte".into(),
            })?;
        // SAFETY: open(2) with a valid C string; the descriptor is owned by the File below.
        let fd = unsafe {
            libc::open(
                c.as_ptr(),
                libc::O_RDONLY | libc::O_DIRECTORY | libc::O_NOFOLLOW | libc::O_CLOEXEC,
            )
        };
        if fd < 0 {
            let source = std::io::Error::last_os_error();
            // O_DIRECTORY | O_NOFOLLOW on a symlink fails with ENOTDIR or ELOOP.
            let is_link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
            if is_link || source.raw_os_error() == Some(libc::ELOOP) {
                return Err(PrivateDirError::NotPrivate {
                    path: path.to_path_buf(),
                    why: "is a symlink: a state directory is never reached through one".into(),
                });
            }
            if source.raw_os_error() == Some(libc::ENOTDIR) {
                return Err(PrivateDirError::NotPrivate {
                    path: path.to_path_buf(),
                    why: "is not a directory".into(),
                });
            }
            return Err(PrivateDirError::Io {
                op: "opening the directory",
                path: path.to_path_buf(),
                source,
            });
        }
        // SAFETY: fd was just opened and is owned by nothing else.
        let dir = unsafe { File::from_raw_fd(fd) };
        let meta = dir.metadata().map_err(|source| PrivateDirError::Io {
            op: "inspecting the directory",
            path: path.to_path_buf(),
            source,
        })?;
        check_private(path, &meta, "directory")?;
        Ok(Self {
            path: path.to_path_buf(),
            dir,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The contents of `name`, `None` when it does not exist. Refused: a symlink, anything
    /// but a regular file, a file of another user or readable by others.
    pub fn read(&self, name: &str) -> Result<Option<Vec<u8>>, PrivateDirError> {
        let c = c_name(&self.path, name)?;
        let path = self.path.join(name);
        // SAFETY: openat(2) relative to our directory descriptor.
        let fd = unsafe {
            libc::openat(
                self.dir.as_raw_fd(),
                c.as_ptr(),
                libc::O_RDONLY | libc::O_NOFOLLOW | libc::O_CLOEXEC | libc::O_NONBLOCK,
            )
        };
        if fd < 0 {
            let source = std::io::Error::last_os_error();
            return match source.raw_os_error() {
                Some(libc::ENOENT) => Ok(None),
                Some(libc::ELOOP) => Err(PrivateDirError::NotPrivate {
                    path,
                    why: "is a symlink: state is never read through one".into(),
                }),
                _ => Err(PrivateDirError::Io {
                    op: "opening",
                    path,
                    source,
                }),
            };
        }
        // SAFETY: fd was just opened and is owned by nothing else.
        let mut file = unsafe { File::from_raw_fd(fd) };
        let meta = file.metadata().map_err(|source| PrivateDirError::Io {
            op: "inspecting",
            path: path.clone(),
            source,
        })?;
        if !meta.file_type().is_file() {
            return Err(PrivateDirError::NotPrivate {
                path,
                why: "is not a regular file".into(),
            });
        }
        check_private(&path, &meta, "file")?;
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut file, &mut bytes).map_err(|source| {
            PrivateDirError::Io {
                op: "reading",
                path,
                source,
            }
        })?;
        Ok(Some(bytes))
    }

    /// Replaces `name` with `bytes` atomically and durably (see the module's documentation).
    pub fn write_atomic(&self, name: &str, bytes: &[u8]) -> Result<(), PrivateDirError> {
        let c = c_name(&self.path, name)?;
        let tmp_name = format!(".{name}.tmp-{}", std::process::id());
        let c_tmp = c_name(&self.path, &tmp_name)?;
        let tmp_path = self.path.join(&tmp_name);
        let dirfd = self.dir.as_raw_fd();
        // A temporary file of an earlier attempt of this pid (a failed write): ours to replace.
        // SAFETY: unlinkat(2) relative to our directory descriptor.
        unsafe { libc::unlinkat(dirfd, c_tmp.as_ptr(), 0) };
        // SAFETY: openat(2) relative to our directory descriptor; owned by the File below.
        let fd = unsafe {
            libc::openat(
                dirfd,
                c_tmp.as_ptr(),
                libc::O_WRONLY | libc::O_CREAT | libc::O_EXCL | libc::O_NOFOLLOW | libc::O_CLOEXEC,
                0o600 as libc::c_uint,
            )
        };
        if fd < 0 {
            return Err(last_error("creating", tmp_path));
        }
        // SAFETY: fd was just opened and is owned by nothing else.
        let mut file = unsafe { File::from_raw_fd(fd) };
        let written = file
            .write_all(bytes)
            .and_then(|()| file.sync_all())
            .map_err(|source| PrivateDirError::Io {
                op: "writing",
                path: tmp_path.clone(),
                source,
            });
        drop(file);
        let unlink_tmp = || {
            // SAFETY: as above.
            unsafe { libc::unlinkat(dirfd, c_tmp.as_ptr(), 0) };
        };
        if let Err(e) = written {
            unlink_tmp();
            return Err(e);
        }
        // SAFETY: renameat(2) within our directory descriptor (never follows a symlink at
        // the destination: it replaces the entry itself).
        if unsafe { libc::renameat(dirfd, c_tmp.as_ptr(), dirfd, c.as_ptr()) } != 0 {
            let e = last_error("renaming into place", self.path.join(name));
            unlink_tmp();
            return Err(e);
        }
        // The rename is durable once the directory is.
        self.dir.sync_all().map_err(|source| PrivateDirError::Io {
            op: "syncing the directory",
            path: self.path.clone(),
            source,
        })
    }

    /// Removes `name` (a missing file is not an error).
    pub fn remove(&self, name: &str) -> Result<(), PrivateDirError> {
        let c = c_name(&self.path, name)?;
        // SAFETY: unlinkat(2) relative to our directory descriptor.
        if unsafe { libc::unlinkat(self.dir.as_raw_fd(), c.as_ptr(), 0) } != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::ENOENT) {
                return Err(PrivateDirError::Io {
                    op: "removing",
                    path: self.path.join(name),
                    source: e,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn scratch(tag: &str) -> crate::RunDir {
        crate::RunDir::in_temp(&format!(
            "boresight-lifecycle-test-{}",
            crate::unique_prefix(tag)
        ))
        .expect("scratch")
    }

    #[test]
    fn a_new_directory_is_0700_and_a_file_is_replaced_atomically_as_0600() {
        let base = scratch("pd");
        let path = base.path().join("state");
        let dir = PrivateDir::open_or_create(&path).expect("create");
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o7777;
        assert_eq!(mode, 0o700);
        assert_eq!(dir.read("s.json").unwrap(), None);
        dir.write_atomic("s.json", b"one").unwrap();
        dir.write_atomic("s.json", b"two").unwrap();
        assert_eq!(dir.read("s.json").unwrap().as_deref(), Some(&b"two"[..]));
        let fmode = std::fs::metadata(path.join("s.json"))
            .unwrap()
            .permissions()
            .mode()
            & 0o7777;
        assert_eq!(fmode, 0o600);
        // No temporary file is left.
        let names: Vec<_> = std::fs::read_dir(&path)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("s.json")]);
        // Opened again (a restart), it is accepted.
        let again = PrivateDir::open_or_create(&path).expect("reopen");
        assert_eq!(again.read("s.json").unwrap().as_deref(), Some(&b"two"[..]));
    }

    #[test]
    fn symlinks_open_directories_and_non_directories_are_refused() {
        let base = scratch("px");
        let real = base.path().join("real");
        PrivateDir::open_or_create(&real).expect("real");
        let link = base.path().join("link");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let e = PrivateDir::open_or_create(&link).unwrap_err();
        assert!(e.to_string().contains("symlink"), "{e}");

        let open = base.path().join("open");
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o755)).unwrap();
        let e = PrivateDir::open_or_create(&open).unwrap_err();
        assert!(e.to_string().contains("mode 0755"), "{e}");

        let file = base.path().join("file");
        std::fs::write(&file, "x").unwrap();
        let e = PrivateDir::open_or_create(&file).unwrap_err();
        assert!(e.to_string().contains("not a directory"), "{e}");
        let e = PrivateDir::open_or_create(&file.join("below")).unwrap_err();
        assert!(matches!(e, PrivateDirError::Io { .. }), "{e}");
    }

    #[test]
    fn a_symlink_planted_in_the_directory_is_neither_read_nor_written_through() {
        let base = scratch("pl");
        let dir = PrivateDir::open_or_create(&base.path().join("state")).expect("dir");
        let victim = base.path().join("victim");
        std::fs::write(&victim, "keep").unwrap();
        std::os::unix::fs::symlink(&victim, dir.path().join("s.json")).unwrap();
        let e = dir.read("s.json").unwrap_err();
        assert!(e.to_string().contains("symlink"), "{e}");
        // The write replaces the link itself, never its target.
        dir.write_atomic("s.json", b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        assert_eq!(dir.read("s.json").unwrap().as_deref(), Some(&b"new"[..]));
        // A planted link at the temporary name is not followed either.
        let tmp = dir
            .path()
            .join(format!(".s.json.tmp-{}", std::process::id()));
        std::os::unix::fs::symlink(&victim, &tmp).unwrap();
        dir.write_atomic("s.json", b"newer").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        assert!(dir.read("../victim").is_err());
    }

    #[test]
    fn a_write_into_a_directory_that_was_removed_fails_and_a_reopen_recovers() {
        let base = scratch("pr");
        let path = base.path().join("state");
        let dir = PrivateDir::open_or_create(&path).expect("dir");
        std::fs::remove_dir_all(&path).unwrap();
        std::fs::write(&path, "not a directory now").unwrap();
        assert!(dir.write_atomic("s.json", b"x").is_err());
        assert!(PrivateDir::open_or_create(&path).is_err());
        std::fs::remove_file(&path).unwrap();
        let dir = PrivateDir::open_or_create(&path).expect("recreated");
        dir.write_atomic("s.json", b"x").unwrap();
    }
}
