//! Output directories that several processes may share: one writer at a time, and no
//! half-written file.
//!
//! - [`DirLock`]: an advisory lock on `DIR/.rampguard.lock` (`File::try_lock`, an exclusive
//!   `flock` on Unix). A second writer is refused at once ([`LockError::Held`]), never made to
//!   wait; the lock ends with the process, so a killed run leaves no stale lock. The lock file is
//!   left in place (deleting it would let a third process lock a new file while the second still
//!   holds the old one).
//! - [`write_atomic`]: a file is written under a temporary name in its directory, then renamed
//!   over its final name, so a reader sees the old file or the new one, never a truncated one,
//!   and a failed write (a full disk) leaves the old file as it was.
//! - [`Staging`]: a run's files are written into `DIR/.rampguard-staging-<pid>/` and moved into
//!   `DIR` only once all of them were written; a failed run removes its staging directory and
//!   leaves `DIR` as it was.

use std::fs::{self, File, TryLockError};
use std::io;
use std::path::{Path, PathBuf};

/// The lock file of an output directory.
pub const LOCK_FILE: &str = ".rampguard.lock";

/// The prefix of staging directories (`.rampguard-staging-<pid>`).
pub const STAGING_PREFIX: &str = ".rampguard-staging-";

/// Why an output directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the lock (exit 2: the directory is in use).
    #[error(
        "{dir} is being written by another rampguard process (it holds {dir}/{LOCK_FILE}); \
         wait for it to finish, or choose another --out"
    )]
    Held {
        /// The directory.
        dir: String,
    },
    /// The directory or its lock file cannot be created or opened.
    #[error("cannot {what} {path}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The path.
        path: String,
        /// The cause.
        source: io::Error,
    },
}

/// An exclusive advisory lock on an output directory, held until dropped.
#[derive(Debug)]
pub struct DirLock {
    dir: PathBuf,
    _file: File,
}

impl DirLock {
    /// Creates `dir` if needed and locks it; refused at once when another process holds it.
    pub fn acquire(dir: &Path) -> Result<DirLock, LockError> {
        let io = |what, path: &Path, source| LockError::Io {
            what,
            path: path.display().to_string(),
            source,
        };
        fs::create_dir_all(dir).map_err(|e| io("create", dir, e))?;
        let path = dir.join(LOCK_FILE);
        let file = fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| io("open", &path, e))?;
        match file.try_lock() {
            Ok(()) => Ok(DirLock {
                dir: dir.to_path_buf(),
                _file: file,
            }),
            Err(TryLockError::WouldBlock) => Err(LockError::Held {
                dir: dir.display().to_string(),
            }),
            Err(TryLockError::Error(e)) => Err(io("lock", &path, e)),
        }
    }

    /// The locked directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// True for the entries of an output directory that belong to this module (the lock file, a
/// staging directory, a temporary file of [`write_atomic`]), not to any output.
pub fn is_bookkeeping(name: &str) -> bool {
    name == LOCK_FILE || name.starts_with(STAGING_PREFIX) || name.starts_with(".rampguard-tmp-")
}

/// The temporary name [`write_atomic`] writes `path` under: a hidden file next to it.
fn temporary(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".rampguard-tmp-{}-{name}", std::process::id()))
}

/// Writes `bytes` to `path` atomically: under a temporary name in the same directory, then
/// renamed over `path`. On failure the temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    let tmp = temporary(path);
    let result = fs::write(&tmp, bytes).and_then(|()| fs::rename(&tmp, path));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Removes `path`, a file or a directory tree; nothing when it does not exist.
pub fn remove_entry(path: &Path) -> io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => fs::remove_dir_all(path),
        Ok(_) => fs::remove_file(path),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// A staging directory inside a locked output directory (see the module doc).
#[derive(Debug)]
pub struct Staging {
    /// the directory's lock, held until the staging is dropped
    _lock: DirLock,
    dir: PathBuf,
    path: PathBuf,
    committed: bool,
}

impl Staging {
    /// Creates `DIR/.rampguard-staging-<pid>` (after removing the staging directories that
    /// killed processes left: the lock says nobody else uses them). Failing here is the
    /// directory's write check.
    pub fn new(lock: DirLock) -> io::Result<Staging> {
        if let Ok(entries) = fs::read_dir(lock.dir()) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(STAGING_PREFIX) {
                    remove_entry(&e.path())?;
                }
            }
        }
        let dir = lock.dir().to_path_buf();
        let path = dir.join(format!("{STAGING_PREFIX}{}", std::process::id()));
        fs::create_dir(&path)?;
        Ok(Staging {
            _lock: lock,
            dir,
            path,
            committed: false,
        })
    }

    /// Where the files are written before [`Staging::commit`].
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The output directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Moves the staged files into the directory: first removes each entry of `clear` there
    /// (what an earlier run wrote, so no stale file stays beside the new ones), then renames
    /// every staged entry into place, `last` last (the file whose presence marks a complete
    /// directory). The lock is held until `self` is dropped.
    pub fn commit(&mut self, clear: &[&str], last: &str) -> io::Result<()> {
        let dir = self.dir.clone();
        for name in clear {
            remove_entry(&dir.join(name))?;
        }
        let mut names: Vec<String> = fs::read_dir(&self.path)?
            .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
            .collect::<io::Result<_>>()?;
        names.sort_by_key(|n| (n == last, n.clone()));
        for name in names {
            let to = dir.join(&name);
            remove_entry(&to)?;
            fs::rename(self.path.join(&name), to)?;
        }
        fs::remove_dir(&self.path)?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rampguard-fsio-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_second_writer_is_refused_until_the_first_is_done() {
        let d = tmp("lock");
        let first = DirLock::acquire(&d).unwrap();
        assert!(matches!(DirLock::acquire(&d), Err(LockError::Held { .. })));
        drop(first);
        let again = DirLock::acquire(&d).unwrap();
        assert!(d.join(LOCK_FILE).is_file());
        drop(again);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_staged_run_replaces_the_old_files_only_when_committed() {
        let d = tmp("staging");
        fs::create_dir_all(d.join("plots")).unwrap();
        fs::write(d.join("summary.json"), "old").unwrap();
        fs::write(d.join("plots/a.svg"), "old").unwrap();
        fs::write(d.join("notes.txt"), "mine").unwrap();
        // a failed run: dropped without commit, the directory is as it was
        let s = Staging::new(DirLock::acquire(&d).unwrap()).unwrap();
        fs::write(s.path().join("summary.json"), "new").unwrap();
        let staged = s.path().to_path_buf();
        drop(s);
        assert!(!staged.exists());
        assert_eq!(fs::read_to_string(d.join("summary.json")).unwrap(), "old");
        // a committed run: the new files, no stale plot, other files untouched
        let mut s = Staging::new(DirLock::acquire(&d).unwrap()).unwrap();
        fs::write(s.path().join("summary.json"), "new").unwrap();
        fs::write(s.path().join("fields.csv"), "t\n").unwrap();
        s.commit(&["plots", "summary.json"], "summary.json")
            .unwrap();
        assert_eq!(fs::read_to_string(d.join("summary.json")).unwrap(), "new");
        assert!(d.join("fields.csv").is_file() && !d.join("plots").exists());
        assert_eq!(fs::read_to_string(d.join("notes.txt")).unwrap(), "mine");
        assert!(matches!(DirLock::acquire(&d), Err(LockError::Held { .. })));
        drop(s);
        let names: Vec<String> = fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| is_bookkeeping(n))
            .collect();
        assert_eq!(names, [LOCK_FILE]);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn an_atomic_write_leaves_no_temporary_file() {
        let d = tmp("atomic");
        fs::create_dir_all(&d).unwrap();
        let p = d.join("campaign.json");
        write_atomic(&p, "{}\n").unwrap();
        write_atomic(&p, "{\"a\": 1}\n").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "{\"a\": 1}\n");
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1);
        // a directory where the file should be: the write fails, nothing is left behind
        assert!(write_atomic(&d.join("sub/x.json"), "1").is_err());
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1);
        let _ = fs::remove_dir_all(&d);
    }
}
