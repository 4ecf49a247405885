//! The command line as a user meets it: bad arguments fail with one clear line and write nothing.

use std::process::Command;

fn xtask(args: &[&str], dir: &std::path::Path) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask")).args(args).current_dir(dir).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn gen_data_rejects_bad_arguments_without_writing() {
    let dir = std::env::temp_dir().join(format!("im2path-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    let cases: [(&[&str], &str); 5] = [
        (&["gen-data", "--digits", "0,12"], "unknown digit 12"),
        (&["gen-data", "--per-digit", "0"], "--per-digit"),
        (&["gen-data", "--dataset", "mnist"], "unknown dataset"),
        (&["gen-data", "--dataset", "smnist-bg", "--backgrounds", "empty"], "at least 2 are needed"),
        (&["gen-data", "--dataset", "smnist-bg", "--backgrounds", "missing"], "missing"),
    ];
    for (args, needle) in cases {
        let (ok, _, stderr) = xtask(args, &dir);
        assert!(!ok, "{args:?} must fail");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: one error line, got {stderr:?}");
        assert!(lines[0].contains(needle), "{args:?}: {stderr:?}");
    }
    assert!(!dir.join("datasets").exists(), "nothing may be written");

    // A small real run, then the same again without --force is refused.
    let (ok, stdout, stderr) = xtask(&["gen-data", "--per-digit", "2", "--out", "ds"], &dir);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("wrote ds (8 samples)"), "{stdout}");
    let (ok, _, stderr) = xtask(&["gen-data", "--per-digit", "2", "--out", "ds"], &dir);
    assert!(!ok && stderr.contains("--force"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unbuilt_commands_say_so_and_fail() {
    let dir = std::env::temp_dir();
    for cmd in ["reproduce"] {
        let (ok, _, stderr) = xtask(&[cmd], &dir);
        assert!(!ok && stderr.contains("not implemented yet"), "{cmd}: {stderr}");
    }
}
