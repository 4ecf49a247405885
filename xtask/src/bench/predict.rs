//! `cargo xtask bench --suite predict`: how long `im2path::Predictor::read` (what `predict`
//! runs) takes per photo, one photo at a time as a folder is read, on 2–4 kinds of photo: 200 px
//! sheet photos of one digit (`synth::scene`, all ten digits), 640 px ones, from a cold start
//! (the model loaded, then the first photo), and, where `../shared/pen-dev` is there, 480×320
//! photos of numbers (`synth::numbers`, tuning writers). Written to `docs/results/predict_speed.{json,md}`.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use experiments::fsutil::write_atomic;

#[derive(Serialize)]
struct Row {
    photos: String,
    n: usize,
    ms: metrics::Summary,
}

/// Milliseconds of `read` on each image.
fn time(predictor: &im2path::Predictor, images: &[locate::Gray]) -> anyhow::Result<Vec<f64>> {
    let opts = im2path::ReadOptions::default();
    images
        .iter()
        .map(|img| {
            let t = Instant::now();
            predictor.read(img, &opts)?;
            Ok(t.elapsed().as_secs_f64() * 1e3)
        })
        .collect()
}

fn scenes(size: usize) -> anyhow::Result<Vec<locate::Gray>> {
    let mut out = Vec::new();
    for digit in 0..10u8 {
        for k in 0..6u64 {
            let opts = synth::SceneOptions { digit, image_size: size, digit_scale: 1.0, ink: synth::Ink::DarkOnSheet, seed: 500 + k };
            out.push(synth::scene(&opts)?.image);
        }
    }
    Ok(out)
}

pub fn run(out: &Path) -> anyhow::Result<()> {
    let started = Instant::now();
    let predictor = im2path::Predictor::load(None)?;
    let load_ms = started.elapsed().as_secs_f64() * 1e3;
    let small = scenes(200)?;
    let first = time(&predictor, &small[..1])?[0];
    let mut rows =
        vec![Row { photos: "cold start: the shipped model loaded, then one 200 px photo read".into(), n: 1, ms: metrics::summarize(&[load_ms + first])? }];
    for (name, images) in [("200 px sheet photo, one digit (synth::scene, all ten digits)", small), ("640 px sheet photo, one digit", scenes(640)?)] {
        let ms = time(&predictor, &images)?;
        rows.push(Row { photos: name.into(), n: ms.len(), ms: metrics::summarize(&ms)? });
    }
    let pen = Path::new(experiments::pen::DEFAULT_DIR);
    if pen.is_dir() {
        let recordings = experiments::pen::read(pen)?;
        let strings = synth::numbers::strings(&recordings, synth::pen::WriterPart::Validation, 30, 101);
        let photos: Vec<locate::Gray> = strings
            .iter()
            .enumerate()
            .map(|(i, d)| synth::numbers::number_photo(d, &synth::numbers::NumberOptions { seed: 101_000 + i as u64, ..Default::default() }).map(|p| p.image))
            .collect::<Result<_, _>>()?;
        let ms = time(&predictor, &photos)?;
        rows.push(Row { photos: "480×320 photo of a 2–6 digit number (synth::numbers, tuning writers)".into(), n: ms.len(), ms: metrics::summarize(&ms)? });
    } else {
        eprintln!("note: {} is not here; the number photos are skipped", pen.display());
    }
    let machine = super::machine();
    let doc = serde_json::json!({ "machine": machine, "threads": rayon::current_num_threads(), "rows": rows });
    write_atomic(&out.join("predict_speed.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    let mut md = format!(
        "# predict: time per photo\n\nWritten by `cargo xtask bench --suite predict` on {machine} ({} threads). `im2path::Predictor::read` \
         (what `cargo xtask predict` runs, every digit found and traced, snapped onto the ink) on one photo at a time, decoded photos in memory \
         (no file reading, no overlay), the shipped default model.\n\n| photos | n | median ms | max ms | mean ms |\n|---|---|---|---|---|\n",
        rayon::current_num_threads()
    );
    for r in &rows {
        md += &format!("| {} | {} | {:.1} | {:.1} | {:.1} |\n", r.photos, r.n, r.ms.median, r.ms.max, r.ms.mean);
    }
    write_atomic(&out.join("predict_speed.md"), md.as_bytes())?;
    print!("{md}");
    Ok(())
}
