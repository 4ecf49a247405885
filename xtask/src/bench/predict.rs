//! `cargo xtask bench --suite predict`: how long `im2path::Predictor::read` (what `predict`
//! runs) takes per photo, one photo at a time as a folder is read, on 2–4 kinds of photo: 200 px
//! sheet photos of one digit (`synth::scene`, all ten digits), 640 px ones, from a cold start
//! (the model loaded, then the first photo), and, where `../shared/pen-dev` is there, 200 px
//! sheet photos of the tuning writers' own digits (`synth::pen::render`, as `eval --pen`
//! draws them) and 480×320 photos of numbers (`synth::numbers`, tuning writers); and the whole `predict` process
//! (this binary run again: start, model load, file decode, search, overlay and path.json) on a
//! 200 px PNG and on a 12 MP colour JPEG. Written to `docs/results/predict_speed.{json,md}`.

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

/// The whole `predict` process on one file, two files: a 200 px sheet photo (PNG) and a
/// 12 MP (4000×3000) colour JPEG of a 400 px sheet photo enlarged, with pixel noise.
fn whole_process() -> anyhow::Result<Vec<Row>> {
    let dir = std::env::temp_dir().join(format!("im2path-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    // The folder goes whether the runs succeed or not (a failed `predict` is still reported).
    let rows = whole_process_in(&dir);
    let removed = std::fs::remove_dir_all(&dir);
    let rows = rows?;
    removed?;
    Ok(rows)
}

/// [`whole_process`] with its files in `dir`.
fn whole_process_in(dir: &Path) -> anyhow::Result<Vec<Row>> {
    let sheet = |size: usize| synth::scene(&synth::SceneOptions { digit: 3, image_size: size, digit_scale: 1.0, ink: synth::Ink::DarkOnSheet, seed: 7 });
    let small = sheet(200)?.image;
    let png = dir.join("sheet-200.png");
    image::GrayImage::from_fn(200, 200, |x, y| image::Luma([(small.get(x as usize, y as usize).clamp(0.0, 1.0) * 255.0).round() as u8])).save(&png)?;
    let large = sheet(400)?.image;
    let (w, h) = (4000u32, 3000u32);
    let noise = |x: u32, y: u32| ((x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663)) % 9) as i32 - 4;
    let rgb = image::RgbImage::from_fn(w, h, |x, y| {
        let v = large.bilinear([x as f64 * 0.1, y as f64 * 400.0 / 3000.0], 0.5);
        let g = (v.clamp(0.0, 1.0) * 255.0) as i32 + noise(x, y);
        image::Rgb([g, g - 10, g + 5].map(|c| c.clamp(0, 255) as u8))
    });
    let jpeg = dir.join("sheet-12mp.jpg");
    image::codecs::jpeg::JpegEncoder::new_with_quality(std::fs::File::create(&jpeg)?, 90).encode_image(&rgb)?;
    drop(rgb);
    let exe = std::env::current_exe()?;
    let mut rows = Vec::new();
    for (name, file) in
        [("whole process: `predict` on a 200 px sheet photo (PNG)", &png), ("whole process: `predict` on a 12 MP colour JPEG (4000×3000)", &jpeg)]
    {
        let mut ms = Vec::new();
        for k in 0..8 {
            let t = Instant::now();
            let out = std::process::Command::new(&exe).arg("predict").arg(file).arg("--out").arg(dir.join("out")).output()?;
            anyhow::ensure!(out.status.success(), "predict {}: {}", file.display(), String::from_utf8_lossy(&out.stderr));
            if k > 0 {
                ms.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        rows.push(Row { photos: name.into(), n: ms.len(), ms: metrics::summarize(&ms)? });
    }
    Ok(rows)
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
        let (_, digits) = synth::pen::digits_by_part(&recordings, &(0..10).collect::<Vec<u8>>());
        let sheets: Vec<locate::Gray> = digits
            .iter()
            .filter(|(_, part)| *part == synth::pen::WriterPart::Validation)
            .map(|(d, _)| synth::pen::render(d, synth::pen::Rendering::Sheet200, 7).map(|r| r.image))
            .collect::<Result<_, _>>()?;
        let ms = time(&predictor, &sheets)?;
        rows.push(Row {
            photos: "200 px sheet photo of a real writer's digit (synth::pen::render sheet-200, JPEG; the tuning writers' 200 digits, all ten)".into(),
            n: ms.len(),
            ms: metrics::summarize(&ms)?,
        });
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
    rows.extend(whole_process()?);
    let machine = super::machine();
    let doc = serde_json::json!({ "machine": machine, "threads": rayon::current_num_threads(), "rows": rows });
    write_atomic(&out.join("predict_speed.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    let mut md = format!(
        "# predict: time per photo\n\nWritten by `cargo xtask bench --suite predict` on {machine} ({} threads). `im2path::Predictor::read` \
         (what `cargo xtask predict` runs, every digit found and traced, snapped onto the ink) on one photo at a time, decoded photos in memory \
         (no file reading, no overlay), the shipped default model; the last two rows are the whole \
         `predict` process on one file (this binary run again, median of 7 after one warm-up run).\n\n| photos | n | median ms | max ms | mean ms |\n|---|---|---|---|---|\n",
        rayon::current_num_threads()
    );
    for r in &rows {
        md += &format!("| {} | {} | {:.1} | {:.1} | {:.1} |\n", r.photos, r.n, r.ms.median, r.ms.max, r.ms.mean);
    }
    write_atomic(&out.join("predict_speed.md"), md.as_bytes())?;
    print!("{md}");
    Ok(())
}
