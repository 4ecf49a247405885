//! Writing files so that a reader never sees half of one, and locking output folders so that
//! two processes never write into the same one.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

/// Writes `bytes` to `path` atomically (`files::write_atomic`), creating its folder first.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(files::write_atomic(path, bytes)?)
}

/// An exclusive claim on an output folder: the file `.NAME.lock` beside it holds the
/// owner's process id, and is removed when the lock is dropped. A lock left by a process
/// that no longer runs is taken over with a message.
#[derive(Debug)]
pub struct DirLock {
    file: PathBuf,
}

impl DirLock {
    /// Claims `dir` (which need not exist yet; its parent is created).
    pub fn acquire(dir: &Path) -> anyhow::Result<DirLock> {
        let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let name = dir.file_name().with_context(|| format!("{} has no folder name", dir.display()))?;
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
        let file = parent.join(format!(".{}.lock", name.to_string_lossy()));
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&file) {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id()).with_context(|| format!("writing {}", file.display()))?;
                    return Ok(DirLock { file });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let owner = std::fs::read_to_string(&file).ok().and_then(|t| t.trim().parse::<u32>().ok());
                    match owner {
                        Some(pid) if process_alive(pid) => {
                            bail!("{} is in use by process {pid} (lock {}); wait for it to finish or stop it", dir.display(), file.display())
                        }
                        _ => {
                            eprintln!(
                                "note: taking over the lock of {} left by process {} that no longer runs",
                                dir.display(),
                                owner.map_or("?".to_string(), |p| p.to_string())
                            );
                            std::fs::remove_file(&file).with_context(|| format!("removing the stale lock {}", file.display()))?;
                        }
                    }
                }
                Err(e) => return Err(e).with_context(|| format!("creating the lock {}", file.display())),
            }
        }
        bail!("{}: could not take the lock {}", dir.display(), file.display())
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.file);
    }
}

/// Whether process `pid` runs; where the system cannot tell (no `/proc`), it is taken to run,
/// so a lock is never taken from a live owner (a stale one is then removed by hand).
fn process_alive(pid: u32) -> bool {
    files::process_alive(pid).unwrap_or(true)
}
