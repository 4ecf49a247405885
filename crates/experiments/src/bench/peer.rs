//! The side-by-side peers of `cargo xtask bench --peer …`: PyTorch (training, inference) and
//! dtaidistance (DTW), run by `bench/pytorch/peer.py` in a Python that has them.
//!
//! The job xtask sends is built from our own layer tables, so both sides do identical work.
//! A missing Python, torch or dtaidistance is not an error: the bench still runs and its
//! tables say why the peer column is empty.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::Value;

/// Which peer a suite compares against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Peer {
    /// PyTorch on the CPU, for the train and infer suites.
    Pytorch,
    /// dtaidistance's C kernel, for the dtw suite.
    Dtaidistance,
}

/// The script, beside the workspace root.
fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bench/pytorch/peer.py")
}

/// The Python to run: `$IM2PATH_PYTHON`, else `python3`.
pub fn python() -> PathBuf {
    std::env::var_os("IM2PATH_PYTHON").map(PathBuf::from).unwrap_or_else(|| "python3".into())
}

/// Runs one job; `Err` is the one-line reason the peer's figures are missing.
pub fn run(job: &Value) -> Result<Value, String> {
    let python = python();
    let mut child = Command::new(&python)
        .arg(script())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {}: {e} (set IM2PATH_PYTHON to a Python with torch and dtaidistance)", python.display()))?;
    let input = serde_json::to_vec(job).map_err(|e| e.to_string())?;
    // A Python that fails at once (no torch) closes its stdin before reading the job: its own
    // error, below, says why, so a failed write is reported only if it then succeeds.
    let written = child.stdin.take().ok_or("no stdin")?.write_all(&input);
    let out = child.wait_with_output().map_err(|e| format!("waiting for {}: {e}", python.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("no message");
        return Err(format!("{} {} failed: {last}", python.display(), script().display()));
    }
    written.map_err(|e| format!("writing the job to {}: {e}", python.display()))?;
    serde_json::from_slice(&out.stdout).map_err(|e| format!("the peer's output is not JSON: {e}"))
}

/// Peak resident memory of this process, in MiB (Linux).
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}
