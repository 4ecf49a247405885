//! `cargo xtask bench --suite gen-data`: how fast training data is made, as `cargo xtask
//! gen-data` makes it (generated in memory, then written), best of three runs: the paper's
//! full-size s-MNIST, and, where `../shared/pen-dev` is there, the default model's data (the
//! pen writers' digits rendered as 40 px crops with their targets, blends among them).
//! Written to `docs/results/gen_data.{json,md}`.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use experiments::fsutil::write_atomic;

#[derive(Serialize)]
struct Row {
    dataset: String,
    samples: usize,
    runs_seconds: Vec<[f64; 2]>,
    best_generate_seconds: f64,
    best_total_seconds: f64,
    samples_per_second: f64,
}

/// Best of three runs of `generate`, each written into a temporary folder.
fn best_of_three(dataset: &str, generate: &dyn Fn() -> anyhow::Result<synth::Dataset>) -> anyhow::Result<Row> {
    let tmp = std::env::temp_dir().join(format!("im2path-bench-gen-{}", std::process::id()));
    let mut runs = Vec::new();
    let mut samples = 0;
    for _ in 0..3 {
        let start = Instant::now();
        let ds = generate()?;
        let generated = start.elapsed().as_secs_f64();
        samples = ds.manifest.samples;
        ds.write(&tmp, synth::IfExists::Replace)?;
        runs.push([generated, start.elapsed().as_secs_f64()]);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let best = runs.iter().copied().fold([f64::INFINITY; 2], |a, b| if b[1] < a[1] { b } else { a });
    Ok(Row {
        dataset: dataset.into(),
        samples,
        runs_seconds: runs,
        best_generate_seconds: best[0],
        best_total_seconds: best[1],
        samples_per_second: samples as f64 / best[0],
    })
}

/// The rows, then the files.
pub fn run(out: &Path) -> anyhow::Result<()> {
    let smnist = synth::GenOptions::new(synth::DatasetKind::Smnist);
    let mut rows = vec![best_of_three("s-MNIST (0, 6, 8, 9 × 5000, seed 1, all targets)", &|| Ok(synth::generate(&smnist, &|_| {})?))?];
    let pen = Path::new(experiments::pen::DEFAULT_DIR);
    if pen.is_dir() {
        let recordings = experiments::pen::read(pen)?;
        let opts =
            synth::pen::PenGenOptions { renders_train: 48, blend: synth::pen::BlendOptions { fraction: 0.5, ..Default::default() }, ..Default::default() };
        let name = "pen: the default model's data (`gen-data --dataset pen --digits 0,…,9 --renders 48 --blend 0.5`, models/vimednet-pen/README.md), 40 px crops with their targets";
        rows.push(best_of_three(name, &|| Ok(synth::pen::generate(&recordings, &opts, &|_| {})?))?);
    } else {
        eprintln!("note: {} is not here; the pen dataset is skipped", pen.display());
    }
    let machine = super::machine();
    let threads = rayon::current_num_threads();
    let doc = serde_json::json!({ "command": "cargo xtask bench --suite gen-data", "machine": machine, "threads": threads, "rows": rows });
    write_atomic(&out.join("gen_data.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    let mut md = format!(
        "# Dataset generation speed\n\nProduced by `cargo xtask bench --suite gen-data` on {machine} ({threads} threads), as `cargo xtask gen-data` \
         makes each set (generated in memory, then written); best of three runs.\n\n\
         | dataset | samples | generate | generate + write | samples/s |\n|---|---|---|---|---|\n"
    );
    for r in &rows {
        md += &format!("| {} | {} | {:.2} s | {:.2} s | {:.0} |\n", r.dataset, r.samples, r.best_generate_seconds, r.best_total_seconds, r.samples_per_second);
    }
    write_atomic(&out.join("gen_data.md"), md.as_bytes())?;
    println!("{md}");
    Ok(())
}
