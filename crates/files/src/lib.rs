//! Writing files so that a reader never sees half of one, and telling whether a process runs.
//!
//! This crate owns the one atomic-write procedure of the workspace — a temporary file beside
//! the target, written, flushed to disk (`sync_all`), renamed into place; a failed write
//! removes its temporary — and the liveness test that lock files and stale temporaries use.
//! Checkpoints (`nets`), figures (`robot`), reports and locks (`xtask`) and dataset folders
//! (`synth`) all go through it. It does not own file formats or locking policy.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("im2path-files-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! files::write_atomic(&dir.join("a.txt"), b"whole or nothing")?;
//! assert_eq!(std::fs::read(dir.join("a.txt"))?, b"whole or nothing");
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(missing_docs)]

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// A file operation that failed, with the path and the operating system's error.
#[derive(Debug, thiserror::Error)]
#[error("{action} {}: {source}", path.display())]
pub struct Error {
    /// What was being done ("writing", "renaming … to", …).
    pub action: String,
    /// The file it was done to.
    pub path: PathBuf,
    /// The operating system's error.
    #[source]
    pub source: std::io::Error,
}

fn err(action: impl Into<String>, path: &Path) -> impl FnOnce(std::io::Error) -> Error {
    let (action, path) = (action.into(), path.to_path_buf());
    move |source| Error { action, path, source }
}

/// The temporary file `write_atomic*` uses for `path`: hidden, beside it, named after this
/// process (so two processes never share one, and a dead one's can be recognized).
pub fn temporary_for(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "file".into(), |n| n.to_string_lossy().to_string());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `bytes` to `path` atomically (see the crate doc).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    write_atomic_with(path, |tmp| std::fs::File::create(tmp).and_then(|mut f| f.write_all(bytes)).map_err(err("writing", tmp)))
}

/// Lets `write` create the temporary file (a plotting backend that writes by path, say), then
/// flushes it to disk and renames it to `path`; on any error the temporary is removed.
pub fn write_atomic_with<E: From<Error>>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), E> {
    let tmp = temporary_for(path);
    let done = write(&tmp).and_then(|()| {
        std::fs::File::options().append(true).open(&tmp).and_then(|f| f.sync_all()).map_err(err("flushing", &tmp))?;
        std::fs::rename(&tmp, path).map_err(err(format!("renaming {} to", tmp.display()), path))?;
        Ok(())
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Whether process `pid` runs, where the system says (`/proc`); `None` where it cannot tell.
pub fn process_alive(pid: u32) -> Option<bool> {
    Path::new("/proc/self").exists().then(|| Path::new(&format!("/proc/{pid}")).exists())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_neither_a_file_nor_a_temporary() {
        let dir = std::env::temp_dir().join(format!("im2path-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("out.bin");
        std::fs::write(&target, b"old").unwrap();
        let failed: Result<(), Error> = write_atomic_with(&target, |tmp| {
            std::fs::write(tmp, b"half").unwrap();
            Err(Error { action: "simulating".into(), path: tmp.to_path_buf(), source: std::io::Error::other("disk full") })
        });
        assert!(failed.unwrap_err().to_string().contains("disk full"));
        assert_eq!(std::fs::read(&target).unwrap(), b"old", "the old file is untouched");
        assert!(!temporary_for(&target).exists(), "the temporary is removed");
        write_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        // Writing into a folder that does not exist names the temporary it could not create.
        let e = write_atomic(&dir.join("missing/x"), b"").unwrap_err();
        assert!(e.to_string().starts_with("writing ") && e.path.to_string_lossy().contains("missing"), "{e}");
        assert_eq!(process_alive(std::process::id()), Some(true));
        assert_eq!(process_alive(4_000_000_000), Some(false));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
