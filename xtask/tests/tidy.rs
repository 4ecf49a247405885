//! Repository rules as tests (rust-analyzer's "tidy"): every `.rs` file opens with a `//!`
//! doc, library crates deny missing docs, no test is ignored or expected to panic, no
//! trailing whitespace, the workspace is `cargo fmt`-clean (settings in `rustfmt.toml`), and
//! xtask stays a thin front end.

use std::path::{Path, PathBuf};

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask sits in the workspace root").to_path_buf()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if path.is_dir() {
            if name != "target" && !name.to_string_lossy().starts_with('.') {
                rust_files(&path, out);
            }
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn all_rust_files() -> Vec<PathBuf> {
    let root = workspace_root();
    let mut files = Vec::new();
    for dir in ["crates", "xtask"] {
        rust_files(&root.join(dir), &mut files);
    }
    assert!(files.len() > 10, "found only {} .rs files", files.len());
    files
}

#[test]
fn every_file_starts_with_a_module_doc() {
    for file in all_rust_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(text.starts_with("//!"), "{} must start with a `//!` module doc", file.display());
    }
}

#[test]
fn library_crates_deny_missing_docs() {
    for entry in std::fs::read_dir(workspace_root().join("crates")).unwrap().flatten() {
        let lib = entry.path().join("src/lib.rs");
        let text = std::fs::read_to_string(&lib).unwrap();
        assert!(text.contains("#![deny(missing_docs)]"), "{} must `#![deny(missing_docs)]`", lib.display());
    }
}

#[test]
fn no_ignored_or_should_panic_tests_and_no_trailing_whitespace() {
    // Spelled in two pieces so this file does not trip its own rule.
    let banned = [concat!("#[", "ignore"), concat!("#[", "should_panic")];
    for file in all_rust_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        for (i, line) in text.lines().enumerate() {
            for b in banned {
                assert!(!line.trim_start().starts_with(b), "{}:{}: {b} is not allowed", file.display(), i + 1);
            }
            assert!(!line.ends_with(' ') && !line.ends_with('\t'), "{}:{}: trailing whitespace", file.display(), i + 1);
        }
    }
}

#[test]
fn the_workspace_is_formatted() {
    // rustfmt.toml at the root holds the settings; `cargo fmt --all` fixes what this finds.
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["fmt", "--all", "--", "--check"])
        .current_dir(workspace_root())
        .output()
        .expect("running cargo fmt (install it with `rustup component add rustfmt`)");
    let diff = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "not formatted; run `cargo fmt --all`:\n{}{}", &diff[..diff.len().min(4000)], String::from_utf8_lossy(&out.stderr));
}

#[test]
fn the_math_crates_use_neither_candle_nor_files() {
    // dmp, metrics and locate are pure computation on values in memory: no network library
    // and no file I/O, so they can be reused anywhere (and the Python module wraps them as is).
    let root = workspace_root();
    for krate in ["dmp", "metrics", "locate"] {
        let manifest = std::fs::read_to_string(root.join(format!("crates/{krate}/Cargo.toml"))).unwrap();
        let deps = manifest.split("[dependencies]").nth(1).unwrap_or("").split("\n[").next().unwrap_or("");
        for banned in ["candle", "image", "files", "safetensors"] {
            assert!(!deps.contains(banned), "crates/{krate} depends on {banned}");
        }
        let mut sources = Vec::new();
        rust_files(&root.join(format!("crates/{krate}/src")), &mut sources);
        for file in sources {
            let text = std::fs::read_to_string(&file).unwrap();
            for banned in ["std::fs", "File::", "std::io::Write"] {
                assert!(!text.contains(banned), "{} uses {banned}", file.display());
            }
        }
    }
}

#[test]
fn docs_and_comments_cite_only_what_the_repository_holds() {
    // The design notes and reference material the project started from are not in the
    // repository; what a reader needs from them lives in docs/.
    let root = workspace_root();
    let mut files = all_rust_files();
    for dir in ["docs", "models", "data"] {
        collect(&root.join(dir), "md", &mut files);
    }
    files.push(root.join("README.md"));
    let (design, style, shared) = (["DESIGN", ".md"].concat(), ["STYLE", ".md"].concat(), ["shared", "/"].concat());
    // One folder outside the repository may be named: the pen recordings' default place
    // (`gen-data --dataset pen`, `eval --pen`), a data folder a user points elsewhere, not a
    // document cited. Rationale: the commands need a default, and the data may not be copied in.
    let pen_dir = ["shared", "/pen-dev"].concat();
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap().replace(&pen_dir, "PEN-DIR");
        for banned in [&design, &style, &shared] {
            assert!(!text.contains(banned.as_str()), "{} cites {banned}, which is not in the repository", file.display());
        }
    }
}

fn collect(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect(&path, ext, out);
        } else if path.extension().is_some_and(|e| e == ext) {
            out.push(path);
        }
    }
}

#[test]
fn xtask_is_a_thin_front_end() {
    // xtask parses flags, calls the library crates and prints; numerics and networks live in
    // the crates (the experiments in `crates/experiments`), so xtask names none of their
    // numeric dependencies and no file of it grows long.
    let root = workspace_root();
    let manifest = std::fs::read_to_string(root.join("xtask/Cargo.toml")).unwrap();
    let deps = manifest.split("[dependencies]").nth(1).unwrap_or("").split("\n[").next().unwrap_or("");
    for banned in ["candle-core", "nalgebra", "faer"] {
        let named = deps.lines().any(|l| l.trim_start().starts_with(banned) || l.contains(&format!("package = \"{banned}\"")));
        assert!(!named, "xtask/Cargo.toml names {banned}: that work belongs in a library crate");
    }
    let mut sources = Vec::new();
    rust_files(&root.join("xtask/src"), &mut sources);
    assert!(!sources.is_empty());
    for file in sources {
        let lines = std::fs::read_to_string(&file).unwrap().lines().count();
        assert!(lines <= 250, "{} has {lines} lines (at most 250: move logic into a library crate)", file.display());
    }
}

#[test]
fn xtask_and_experiments_have_no_unit_tests() {
    // Both set `test = false` (their tests are integration tests, so `cargo test` compiles
    // each once): a unit test in their sources would never run.
    let root = workspace_root();
    for dir in ["xtask/src", "crates/experiments/src"] {
        let mut sources = Vec::new();
        rust_files(&root.join(dir), &mut sources);
        for file in sources {
            let text = std::fs::read_to_string(&file).unwrap();
            for banned in ["#[cfg(test)]", "#[test]"] {
                assert!(!text.contains(banned), "{} holds {banned}: put the test under tests/ (it would not run here)", file.display());
            }
        }
    }
}
