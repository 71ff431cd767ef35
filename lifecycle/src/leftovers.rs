//! The sweep of what iceoryx2 left behind under a run's prefix.
//!
//! iceoryx2 names every shared-memory segment and every file of its nodes and services
//! after the configured prefix, under /dev/shm and /tmp/iceoryx2. A process that ends
//! cleanly removes its own; one killed (SIGKILL, a crash) leaves them. Once every process
//! of a run was reaped, whatever still carries the run's prefix is stale and can go.

use std::path::{Path, PathBuf};

/// Where iceoryx2 keeps its files with the default configuration.
pub const ICEORYX2_DIRS: [&str; 2] = ["/dev/shm", "/tmp/iceoryx2"];

fn iceoryx2_dirs() -> [&'static Path; 2] {
    ICEORYX2_DIRS.map(Path::new)
}

/// Whether an iceoryx2 file name belongs to `prefix`: the prefix, then what iceoryx2 puts
/// after it (a hash in lower-case hex or a decimal id, then `_`, hex digits, `.` and a
/// suffix), and not to a live run whose prefix is longer (`others`, see
/// [`crate::live_longer_prefixes`]). So `zzA` does not own `zzAX…` (`X` is no hex digit),
/// nor the files of a running `zzA1`. A bare `starts_with` would take both.
pub fn owned_by(name: &str, prefix: &str, others: &[String]) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else {
        return false;
    };
    if prefix.is_empty() || others.iter().any(|o| name.starts_with(o.as_str())) {
        return false;
    }
    if is_node_management_file(rest) {
        return true;
    }
    let (stem, suffix) = rest.split_once('.').unwrap_or((rest, ""));
    stem.chars()
        .next()
        .is_some_and(|c| c.is_ascii_digit() || ('a'..='f').contains(&c))
        && stem
            .chars()
            .all(|c| c.is_ascii_digit() || ('a'..='f').contains(&c) || c == '_')
        && suffix
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
}

/// iceoryx2's per-prefix node management file, `<prefix>[_]<40 hex digits>_node.<version>.global_mgmt`
/// (16 bytes in /dev/shm, left by every process of the prefix; seen with iceoryx2 0.10):
/// `rest` is what follows the prefix.
fn is_node_management_file(rest: &str) -> bool {
    // The prefix may end with the separator itself (`pfx_`) or not (`pfx`).
    let hash_and_tail = rest.strip_prefix('_').unwrap_or(rest);
    let Some((hash, tail)) = hash_and_tail.split_once("_node.") else {
        return false;
    };
    hash.len() == 40
        && hash
            .chars()
            .all(|c| c.is_ascii_digit() || ('a'..='f').contains(&c))
        && tail.ends_with(".global_mgmt")
        && tail
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
}

/// The entries under [`ICEORYX2_DIRS`] that belong to `prefix` ([`owned_by`], see
/// [`find_leftovers_in`]).
pub fn find_leftovers(prefix: &str) -> Vec<PathBuf> {
    let others = crate::live_longer_prefixes(prefix);
    find_leftovers_in(&iceoryx2_dirs(), |name| owned_by(name, prefix, &others))
}

/// Removes what iceoryx2 left under `prefix` (call only after every process of the run
/// ended); returns how many entries were removed. Only names [`owned_by`] the prefix
/// match; an empty prefix matches nothing.
pub fn remove_leftovers(prefix: &str) -> usize {
    remove_leftovers_in(&iceoryx2_dirs(), prefix)
}

/// The entries under `dirs` whose name `matches`: a directory whose name does not match is
/// searched in turn, one that matches is taken whole (not searched). Unreadable or missing
/// directories are skipped, and so is every symbolic link (iceoryx2 makes none: a link is
/// never followed, searched or removed).
pub fn find_leftovers_in(dirs: &[&Path], matches: impl Fn(&str) -> bool) -> Vec<PathBuf> {
    fn search(dir: &Path, matches: &dyn Fn(&str) -> bool, found: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            // The entry's own type (lstat): a symlink is not a directory here.
            let Ok(kind) = e.file_type() else { continue };
            if kind.is_symlink() {
                continue;
            }
            let path = e.path();
            let hit = matches(&e.file_name().to_string_lossy());
            if kind.is_dir() && !hit {
                search(&path, matches, found);
            } else if hit {
                found.push(path);
            }
        }
    }
    let mut found = Vec::new();
    for dir in dirs {
        search(dir, &matches, &mut found);
    }
    found
}

/// Removes the entries of [`find_leftovers_in`]`(dirs, owned by prefix)`, directories
/// with their contents; returns how many were removed.
pub fn remove_leftovers_in(dirs: &[&Path], prefix: &str) -> usize {
    let others = crate::live_longer_prefixes(prefix);
    find_leftovers_in(dirs, |name| owned_by(name, prefix, &others))
        .into_iter()
        .filter(|path| {
            let is_dir = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_dir());
            if is_dir {
                std::fs::remove_dir_all(path)
            } else {
                std::fs::remove_file(path)
            }
            .is_ok()
        })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RunDir;

    #[test]
    fn only_the_prefixs_own_entries_are_removed_and_no_symlink_is_followed() {
        let root = RunDir::in_temp(&format!(
            "boresight-lifecycle-sweep-{}",
            crate::unique_prefix("t")
        ))
        .expect("root");
        let shm = root.path().join("shm");
        let iox = root.path().join("iceoryx2");
        let outside = root.path().join("outside");
        let files = [
            "shm/pfx_0a1b_3.data",
            "shm/other_b",
            "shm/xpfx_0a.data",
            // Another prefix that starts with ours: `pfx_X`.
            "shm/pfx_X0a1b.data",
            "iceoryx2/nodes/pfx_123/details",
            "iceoryx2/nodes/other_node/details",
            "iceoryx2/services/deeper/pfx_ab12.dynamic",
            "iceoryx2/services/other.static",
            "outside/pfx_0c.data",
            "outside/target",
        ];
        for f in files {
            let p = root.path().join(f);
            std::fs::create_dir_all(p.parent().expect("parent")).expect("dirs");
            std::fs::write(&p, "x").expect("file");
        }
        // Planted links: a folder link into `outside`, and a link named like our files.
        std::os::unix::fs::symlink(&outside, iox.join("services/link")).expect("symlink");
        std::os::unix::fs::symlink(outside.join("target"), shm.join("pfx_0b.data"))
            .expect("symlink");
        let dirs = [
            shm.as_path(),
            iox.as_path(),
            Path::new("/nonexistent/boresight-sweep"),
        ];
        let mut found = find_leftovers_in(&dirs, |n| owned_by(n, "pfx_", &[]));
        found.sort();
        let expected = [
            iox.join("nodes/pfx_123"),
            iox.join("services/deeper/pfx_ab12.dynamic"),
            shm.join("pfx_0a1b_3.data"),
        ];
        assert_eq!(found, expected);

        assert_eq!(remove_leftovers_in(&dirs, "pfx_"), 3);
        for p in &expected {
            assert!(!p.exists(), "{} survived", p.display());
        }
        for kept in [
            "shm/other_b",
            "shm/xpfx_0a.data",
            "shm/pfx_X0a1b.data",
            "iceoryx2/nodes/other_node/details",
            "iceoryx2/services/other.static",
            "outside/pfx_0c.data",
            "outside/target",
        ] {
            assert!(root.path().join(kept).exists(), "{kept} was removed");
        }
        assert!(
            shm.join("pfx_0b.data").symlink_metadata().is_ok(),
            "link kept"
        );
        assert_eq!(
            remove_leftovers_in(&dirs, "pfx_"),
            0,
            "nothing left to remove"
        );
    }

    #[test]
    fn the_node_management_file_of_a_prefix_is_its_own_and_not_a_longer_ones() {
        let hash = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
        let file = format!("zzA_{hash}_node.0_10_0.global_mgmt");
        assert!(owned_by(&file, "zzA", &[]));
        assert!(!owned_by(
            &format!("zzAX_{hash}_node.0_10_0.global_mgmt"),
            "zzA",
            &[]
        ));
        assert!(!owned_by(
            &format!("zzA_1_{hash}_node.0_10_0.global_mgmt"),
            "zzA",
            &[]
        ));
        assert!(!owned_by(
            &format!("zzA_{}_node.0_10_0.global_mgmt", &hash[1..]),
            "zzA",
            &[]
        ));
        assert!(!owned_by(
            &format!("zzA_{hash}_node.0_10_0.other"),
            "zzA",
            &[]
        ));
    }

    #[test]
    fn a_live_longer_prefix_keeps_its_files() {
        assert!(owned_by("zzA0354a2_1.data", "zzA", &[]));
        assert!(!owned_by("zzAX0354a2_1.data", "zzA", &[]));
        assert!(owned_by("zzA1f00.service", "zzA", &[]));
        assert!(!owned_by("zzA1f00.service", "zzA", &["zzA1".to_string()]));
        assert!(!owned_by("anything", "", &[]));
        assert!(!owned_by("zzA", "zzA", &[]));
    }
}
