//! `cargo xtask bench`: runs the criterion benchmarks and writes their estimates, with
//! the machine they ran on, to `docs/results/bench.json` and `bench.md`.

mod gen_data;
mod predict;

use std::path::Path;
use std::process::Command;

use experiments::bench::speed;

use crate::flags::Suite;

use anyhow::{Context, bail};
use serde_json::json;

use experiments::fsutil::write_atomic;

/// (package, bench target, criterion group, functions).
const BENCHES: &[(&str, &str, &str, &[&str])] = &[
    ("metrics", "dtw", "dtw_500x500_2d", &["cost_only", "with_path", "band_50"]),
    ("dmp", "path_loss", "path_loss_batch128_grid200", &["phi_matmul", "per_sample_sensitivity_odes"]),
];

/// Which peer a suite compares against (`experiments::bench::peer::Peer`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Peer {
    /// PyTorch on the CPU, for the train and infer suites.
    Pytorch,
    /// dtaidistance's C kernel, for the dtw suite.
    Dtaidistance,
}

/// Runs `suite`, comparing with `peers` where the suite has one.
pub fn run(out: &Path, suite: Suite, peers: &[Peer]) -> anyhow::Result<()> {
    use experiments::bench::peer::Peer as P;
    let peers: Vec<P> = peers
        .iter()
        .map(|p| match p {
            Peer::Pytorch => P::Pytorch,
            Peer::Dtaidistance => P::Dtaidistance,
        })
        .collect();
    let peers = &peers[..];
    match suite {
        Suite::Micro => micro(out),
        Suite::GenData => gen_data::run(out),
        Suite::Train => speed::train(out, peers),
        Suite::Infer => speed::infer(out, peers),
        Suite::Dtw => speed::dtw(out, peers),
        Suite::Predict => predict::run(out),
        Suite::All => {
            micro(out)?;
            gen_data::run(out)?;
            speed::train(out, peers)?;
            speed::infer(out, peers)?;
            speed::dtw(out, peers)?;
            predict::run(out)
        }
    }
}

fn micro(out: &Path) -> anyhow::Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    for (package, bench, _, _) in BENCHES {
        let status = Command::new(&cargo)
            .args(["bench", "--package", package, "--bench", bench, "--features", "bench"])
            .status()
            .with_context(|| format!("running cargo bench for {package}"))?;
        if !status.success() {
            bail!("cargo bench --package {package} --bench {bench} --features bench failed");
        }
    }
    let target = std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| "target".into());
    let mut rows = Vec::new();
    for (package, bench, group, functions) in BENCHES {
        for function in *functions {
            let file = Path::new(&target).join("criterion").join(group).join(function).join("new/estimates.json");
            let text = std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("parsing {}", file.display()))?;
            let mean_ns = v["mean"]["point_estimate"].as_f64().with_context(|| format!("{}: no mean", file.display()))?;
            let ci = [&v["mean"]["confidence_interval"]["lower_bound"], &v["mean"]["confidence_interval"]["upper_bound"]];
            rows.push(json!({
                "package": package, "bench": bench, "group": group, "function": function,
                "mean_ns": mean_ns, "ci95_ns": [ci[0], ci[1]],
            }));
        }
    }
    let ratio = |a: &str, b: &str| -> Option<f64> {
        let find = |f: &str| rows.iter().find(|r| r["function"] == f).and_then(|r| r["mean_ns"].as_f64());
        Some(find(b)? / find(a)?)
    };
    let speedup = ratio("phi_matmul", "per_sample_sensitivity_odes");
    let machine = machine();
    let doc = json!({
        "command": "cargo xtask bench",
        "machine": machine,
        "results": rows,
        "path_loss_speedup_phi_vs_per_sample_odes": speedup,
    });
    write_atomic(&out.join("bench.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    let mut md = String::from("# Micro-benchmarks\n\nProduced by `cargo xtask bench` (criterion, release profile) on ");
    md += &format!("{}.\n\n| benchmark | mean | 95% CI |\n|---|---|---|\n", machine);
    for r in &rows {
        let ci = &r["ci95_ns"];
        md += &format!(
            "| {}/{} | {} | {} – {} |\n",
            r["group"].as_str().unwrap_or(""),
            r["function"].as_str().unwrap_or(""),
            human(r["mean_ns"].as_f64().unwrap_or(f64::NAN)),
            human(ci[0].as_f64().unwrap_or(f64::NAN)),
            human(ci[1].as_f64().unwrap_or(f64::NAN)),
        );
    }
    if let Some(s) = speedup {
        md += &format!(
            "\nPath loss + gradient, batch 128, 200-point grid: `Φ·p` is **{s:.0}×** faster than integrating \
             each sample's sensitivity ODEs (the paper's method).\n"
        );
    }
    write_atomic(&out.join("bench.md"), md.as_bytes())?;
    println!("{md}");
    println!("wrote {} and {}", out.join("bench.json").display(), out.join("bench.md").display());
    Ok(())
}

fn human(ns: f64) -> String {
    match ns {
        n if n >= 1e9 => format!("{:.3} s", n / 1e9),
        n if n >= 1e6 => format!("{:.3} ms", n / 1e6),
        n if n >= 1e3 => format!("{:.3} µs", n / 1e3),
        n => format!("{n:.1} ns"),
    }
}

pub use experiments::machine;
