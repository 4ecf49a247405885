//! `cargo xtask eval --numbers [DIR]`: photos of numbers (`synth::numbers`: 2–6 digits by one
//! held-out pen-dev writer on a sheet inside a cluttered 480×320 photo, JPEG), read by
//! `im2path::Predictor::read` as `predict` reads them. Reported: digits found (recall and
//! precision; found = its box overlaps the true box by IoU ≥ [`MATCH_IOU`]), strings whose
//! digits were all found in the right order and nothing else, strings read exactly, per-digit
//! DTW to the writer's pen path (as `eval --pen`), time per photo.

use std::path::Path;

use anyhow::Context;
use robot::plot::{Curve, ImagePanel};
use serde::Serialize;
use synth::numbers::{NumberOptions, NumberPhoto, number_photo, strings};
use synth::pen::WriterPart;

use crate::fsutil::write_atomic;

/// A found digit matches a true one when their boxes' IoU reaches this.
pub const MATCH_IOU: f64 = 0.3;
/// Photos per part, by default (`eval --numbers --photos`).
pub const PHOTOS: usize = 120;
/// Seeds of the strings and photos: the tuning part and the report part draw from their own.
const SEED: [u64; 2] = [101, 202];
/// The height of `eval --pen`'s `sheet-200` digits, px: a number's digits are drawn 22–44 px
/// tall, and a DTW in pixels grows with the digit.
const SHEET_HEIGHT: f64 = synth::pen::Rendering::Sheet200.size().1;

#[derive(Debug, Serialize)]
struct Photo {
    writer: String,
    truth: String,
    read: String,
    found: usize,
    matched: usize,
    spurious: usize,
    in_order: bool,
    exact: bool,
    dtw_px: Vec<f64>,
    /// `dtw_px` of each digit scaled to the single-digit check's height (× [`SHEET_HEIGHT`] /
    /// its own height): what `eval --pen`'s `sheet-200` figure compares with.
    dtw_at_sheet_height_px: Vec<f64>,
    ms: f64,
}

#[derive(Debug, Serialize)]
struct Report {
    command: String,
    source: String,
    part: WriterPart,
    photos: usize,
    digits: usize,
    recall: f64,
    precision: f64,
    order_right: f64,
    exact: f64,
    dtw_px: metrics::Summary,
    dtw_at_sheet_height_px: metrics::Summary,
    ms_per_photo: metrics::Summary,
    rows: Vec<Photo>,
}

/// `photos` number photos by the training writers of the pen recordings in `dir` (the strings
/// drawn from `seed`, photo i from `seed · 1000 + i`), each handed to `each` on every core; its
/// results in photo order. What the reader and the verifier learn from (`run` draws its own,
/// by held-out writers, with other seeds).
pub(crate) fn training_photos<T: Send>(
    dir: &Path,
    photos: usize,
    seed: u64,
    each: impl Fn(&NumberPhoto) -> anyhow::Result<T> + Sync,
) -> anyhow::Result<Vec<T>> {
    use rayon::prelude::*;
    let recordings = crate::pen::read(dir)?;
    strings(&recordings, WriterPart::Train, photos, seed)
        .par_iter()
        .enumerate()
        .map(|(i, digits)| each(&number_photo(digits, &NumberOptions { seed: seed * 1000 + i as u64, ..NumberOptions::default() })?))
        .collect()
}

/// Intersection over union of two boxes.
pub(crate) fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let area = |b: &[f64; 4]| (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0);
    let inter = area(&[a[0].max(b[0]), a[1].max(b[1]), a[2].min(b[2]), a[3].min(b[3])]);
    inter / (area(a) + area(b) - inter).max(1e-12)
}

/// Reads one photo and scores it against its truth.
fn measure(predictor: &im2path::Predictor, photo: &NumberPhoto, writer: &str) -> anyhow::Result<(Photo, im2path::Reading)> {
    let opts = im2path::ReadOptions::default();
    let started = std::time::Instant::now();
    let reading = predictor.read(&photo.image, &opts)?;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    let boxes: Vec<[f64; 4]> = reading.digits.iter().map(|d| d.traced.found.as_ref().map_or([0.0; 4], |f| f.bbox)).collect();
    // Each true digit takes the found box it overlaps most (IoU ≥ MATCH_IOU), each found box once.
    let mut taken = vec![false; boxes.len()];
    let mut matched_to: Vec<Option<usize>> = Vec::new();
    for t in &photo.digits {
        let best = (0..boxes.len()).filter(|&j| !taken[j]).max_by(|&a, &b| iou(&boxes[a], &t.bbox).total_cmp(&iou(&boxes[b], &t.bbox)));
        let m = best.filter(|&j| iou(&boxes[j], &t.bbox) >= MATCH_IOU);
        if let Some(j) = m {
            taken[j] = true;
        }
        matched_to.push(m);
    }
    let matched = matched_to.iter().flatten().count();
    let in_order = matched == photo.digits.len() && boxes.len() == matched && matched_to.iter().flatten().enumerate().all(|(k, &j)| k == j);
    let (mut dtw_px, mut dtw_at_sheet_height_px) = (Vec::new(), Vec::new());
    for (t, m) in photo.digits.iter().zip(&matched_to) {
        if let Some(&j) = m.as_ref() {
            let ours: Vec<nalgebra::DMatrix<f64>> = reading.digits[j].strokes.iter().map(|s| s.path_px.clone()).collect();
            let dtw = crate::pen::compare(&ours, &t.strokes)?[0];
            dtw_px.push(dtw);
            dtw_at_sheet_height_px.push(dtw * SHEET_HEIGHT / t.height_px);
        }
    }
    let truth: String = photo.digits.iter().map(|d| char::from(b'0' + d.label)).collect();
    let read = reading.text(opts.min_label_probability);
    let row = Photo {
        writer: writer.into(),
        exact: read == truth,
        truth,
        read,
        found: boxes.len(),
        matched,
        spurious: boxes.len() - matched,
        in_order,
        dtw_px,
        dtw_at_sheet_height_px,
        ms,
    };
    Ok((row, reading))
}

/// Reads `photos` photos of numbers by the writers of `part` of the recordings in `dir` with
/// `predictor`, and writes `results/numbers{,_tuning}.{json,md,png}`.
pub fn run(predictor: &im2path::Predictor, dir: &Path, part: WriterPart, photos: usize, results: &Path) -> anyhow::Result<()> {
    anyhow::ensure!((1..1000).contains(&photos), "--photos: give 1 to 999 photos, not {photos}");
    let recordings = crate::pen::read(dir)?;
    let seed = SEED[(part == WriterPart::Test) as usize];
    let numbers = strings(&recordings, part, photos, seed);
    anyhow::ensure!(!numbers.is_empty(), "{}: no writer of the {part:?} part has digits recorded", dir.display());
    let mut rows = Vec::new();
    let mut shown = Vec::new();
    for (i, digits) in numbers.iter().enumerate() {
        let photo = number_photo(digits, &NumberOptions { seed: seed * 1000 + i as u64, ..NumberOptions::default() })?;
        // One photo at a time (as a user's folder is read): the time is one photo's.
        let (row, reading) = measure(predictor, &photo, &digits[0].writer).with_context(|| format!("photo {i}"))?;
        if shown.len() < 8 && (i % 15 == 0 || !row.exact) {
            shown.push((photo, reading, format!("{}: {} read {}", i, row.truth, row.read)));
        }
        rows.push(row);
    }
    let digits: usize = numbers.iter().map(Vec::len).sum();
    let found: usize = rows.iter().map(|r| r.found).sum();
    let matched: usize = rows.iter().map(|r| r.matched).sum();
    let share = |f: &dyn Fn(&Photo) -> bool| rows.iter().filter(|r| f(r)).count() as f64 / rows.len() as f64;
    let all_dtw: Vec<f64> = rows.iter().flat_map(|r| r.dtw_px.iter().copied()).collect();
    let all_scaled: Vec<f64> = rows.iter().flat_map(|r| r.dtw_at_sheet_height_px.iter().copied()).collect();
    let report = Report {
        command: std::env::args().skip(1).collect::<Vec<_>>().join(" "),
        source: synth::pen::SOURCE.into(),
        part,
        photos: rows.len(),
        digits,
        recall: matched as f64 / digits as f64,
        precision: if found == 0 { f64::NAN } else { matched as f64 / found as f64 },
        order_right: share(&|r| r.in_order),
        exact: share(&|r| r.exact),
        dtw_px: metrics::summarize(&all_dtw)?,
        dtw_at_sheet_height_px: metrics::summarize(&all_scaled)?,
        ms_per_photo: metrics::summarize(&rows.iter().map(|r| r.ms).collect::<Vec<_>>())?,
        rows,
    };
    std::fs::create_dir_all(results)?;
    let stem = if part == WriterPart::Test { "numbers" } else { "numbers_tuning" };
    write_atomic(&results.join(format!("{stem}.json")), serde_json::to_string_pretty(&report)?.as_bytes())?;
    write_atomic(&results.join(format!("{stem}.md")), markdown(&report).as_bytes())?;
    draw(&shown, &results.join(format!("{stem}.png")))?;
    println!("{}", markdown(&report));
    Ok(())
}

fn markdown(r: &Report) -> String {
    let writers: std::collections::BTreeSet<&str> = r.rows.iter().map(|p| p.writer.as_str()).collect();
    let mut s = format!(
        "# Numbers: every digit of a photo, in reading order\n\nProduced by `cargo xtask {}` on the development machine (2 cores, AMD EPYC, no GPU), \
         one photo at a time. Data: {} photos of 480×320 px (`synth::numbers`: 2–6 digits by one writer on a baseline with jitter, dark ink on a sheet \
         inside clutter: a page of small text, edges, texture; JPEG q85), {} digits, from the tablet recordings of {} ({:?} part: writers {}).\n\n\
         | digits found (recall) | precision | strings in the right order | strings read exactly | DTW to the writer's pen path, px (mean / median) | the same at {SHEET_HEIGHT} px digit height | ms per photo (median / max) |\n|---|---|---|---|---|---|---|\n",
        r.command,
        r.photos,
        r.digits,
        r.source,
        r.part,
        writers.into_iter().collect::<Vec<_>>().join(", ")
    );
    s += &format!(
        "| {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.2} / {:.2} | {:.2} / {:.2} | {:.0} / {:.0} |\n\n",
        100.0 * r.recall,
        100.0 * r.precision,
        100.0 * r.order_right,
        100.0 * r.exact,
        r.dtw_px.mean,
        r.dtw_px.median,
        r.dtw_at_sheet_height_px.mean,
        r.dtw_at_sheet_height_px.median,
        r.ms_per_photo.median,
        r.ms_per_photo.max
    );
    s += &format!(
        "A found digit is one whose box overlaps the true box by IoU ≥ {MATCH_IOU}; a string is in the right order when all its digits and nothing else were found, left to right. \
         A number's digits are drawn 22–44 px tall, and a DTW in pixels grows with the digit: the column at {SHEET_HEIGHT} px scales each digit's DTW by \
         {SHEET_HEIGHT} over its own height, the height of `eval --pen`'s `sheet-200` digits, so that it compares with that figure (pen.md, pen_tuning.md). Misread strings:\n\n| truth | read | found | spurious |\n|---|---|---|---|\n"
    );
    for p in r.rows.iter().filter(|p| !p.exact).take(30) {
        s += &format!("| {} | {} | {} | {} |\n", p.truth, p.read, p.found, p.spurious);
    }
    s
}

fn draw(shown: &[(NumberPhoto, im2path::Reading, String)], out: &Path) -> anyhow::Result<()> {
    let colours = [(214, 39, 40), (31, 119, 180), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75)];
    let panels: Vec<ImagePanel> = shown
        .iter()
        .map(|(photo, reading, title)| {
            let curves = reading
                .digits
                .iter()
                .enumerate()
                .flat_map(|(d, digit)| {
                    digit.strokes.iter().map(move |s| Curve {
                        label: format!("{}", d + 1),
                        points: robot::plot::xy_points(&s.path_px),
                        color: colours[d % colours.len()],
                        mark_start: true,
                    })
                })
                .collect();
            ImagePanel {
                title: title.clone(),
                width: photo.image.width,
                height: photo.image.height,
                pixels: photo.image.data.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect(),
                curves,
            }
        })
        .collect();
    robot::plot::image_grid_png(out, &panels, 2, 480)?;
    Ok(())
}
