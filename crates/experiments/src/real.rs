//! `cargo xtask eval --real`: a model on real handwriting nothing was trained on.
//!
//! The check set is built here, deterministically, from files in the repository: MNIST
//! digits (`data/mnist-check/digits.png`, 50 per class) pasted at random places onto crops of
//! real photos (`data/photos/`), as light strokes at 40, 80 and 200 px, a large digit
//! (100 px) in a 200 px photo, and as dark ink on a lit sheet of paper in a 320 px photo,
//! JPEG-compressed. Each image is read as `predict` reads it ([`im2path::Predictor::read`]:
//! polarity decided per image, every digit found; an image read as several digits gives all
//! their strokes, one read as none is lost). A real digit has no true path, so the path is measured
//! against its ink (the pasted digit's own pixels of value ≥ 0.5, in image pixels):
//! precision = mean distance from path points to the nearest ink pixel centre, coverage =
//! mean distance from ink pixel centres to the nearest path point.

use std::path::Path;

use anyhow::Context;
use locate::{Crop, Gray};
use nets::Model;
use robot::plot::{Curve, ImagePanel};
use serde::Serialize;

use crate::Part;
use crate::fsutil::write_atomic;

/// The digits the paper's networks cover: what `eval --real` measures unless told otherwise.
pub const DIGITS: [u8; 4] = [0, 6, 8, 9];
/// Examples per digit in `data/mnist-check/digits.png`.
const PER_DIGIT: usize = 50;

/// One way of showing a digit.
#[derive(Clone, Copy, Debug, Serialize)]
struct Subset {
    name: &'static str,
    /// Side of the (square) image.
    image: usize,
    /// Side the 28×28 MNIST image is resized to (its digit is about 0.7 of it).
    digit: usize,
    /// Dark ink on a light sheet (JPEG-compressed) instead of light strokes on a photo.
    sheet: bool,
}

/// The check's subsets, in the order their images are drawn (appending one keeps the images of
/// the others). `photo-*` and `sheet-320` show the digit at one size, about 28 px, as MNIST
/// has it; the two `-large` subsets check scale, and their wide strokes put the coverage floor
/// near or above the 1.5 px goal (`at_one_size` rescales them).
const SUBSETS: [Subset; 6] = [
    Subset { name: "photo-40", image: 40, digit: 40, sheet: false },
    Subset { name: "photo-80", image: 80, digit: 40, sheet: false },
    Subset { name: "photo-200", image: 200, digit: 40, sheet: false },
    Subset { name: "photo-200-large", image: 200, digit: 100, sheet: false },
    Subset { name: "sheet-320-large", image: 320, digit: 60, sheet: true },
    Subset { name: "sheet-320", image: 320, digit: 40, sheet: true },
];

#[derive(Debug, Serialize)]
struct Measured {
    subset: &'static str,
    digit: u8,
    example: usize,
    precision_px: f64,
    coverage_px: f64,
    /// The coverage of the ink's own centreline ([`locate::skeleton`]): what a perfect path would
    /// score, as wide strokes are far from any centreline.
    coverage_floor_px: f64,
    /// `nets::Traced::agreement` of the first digit read, the confidence `predict` reports.
    agreement: f64,
    /// `predict` read no digit, or warns of one it read (`nets::Traced::doubtful`).
    doubtful: bool,
    /// How many digits `predict` read in the image (one is right; none is lost).
    digits_read: usize,
}

/// A path whose precision, or coverage above its floor, is worse than this (px) missed the
/// digit (and so did an image `predict` read no digit in).
const LOST_PX: f64 = 4.0;

/// Builds the check set, reads every image with `predictor` as `predict` reads it (`snap`: see
/// `nets::TraceOptions::snap`) and writes `real_handwriting.{json,md,png}` into `results`.
pub fn run(predictor: &im2path::Predictor, model_dir: &Path, results: &Path, digits: &[u8], part: Part, snap: Option<nets::SnapOptions>) -> anyhow::Result<()> {
    anyhow::ensure!(!digits.is_empty() && digits.iter().all(|&d| d <= 9), "the digits checked: give digits 0 to 9, not {digits:?}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mnist = read_gray(&root.join("data/mnist-check/digits.png"))?;
    let split = Split::of(part);
    let photos: Vec<Gray> = split.photos.iter().map(|n| read_gray(&root.join(format!("data/photos/{n}.png")))).collect::<Result<_, _>>()?;
    let mut rng = SplitMix(split.seed);
    let mut measured = Vec::new();
    let mut examples: Vec<(Subset, f64, ImagePanel)> = Vec::new();
    for subset in SUBSETS {
        let jobs: Vec<(u8, usize, Gray, Vec<[f64; 2]>)> = digits
            .iter()
            .flat_map(|&d| split.examples.clone().map(move |k| (d, k)))
            .map(|(d, k)| {
                let digit = cell(&mnist, d as usize, k);
                let (img, ink) = scene(&digit, &photos[(d as usize + k) % photos.len()], subset, &mut rng);
                (d, k, img, ink)
            })
            .collect();
        let traced: Vec<anyhow::Result<(f64, f64, f64, Read, ImagePanel)>> = {
            use rayon::prelude::*;
            jobs.par_iter().map(|(d, k, img, ink)| measure(predictor, img, ink, &format!("{} · {d} #{k}", subset.name), snap)).collect()
        };
        for ((d, k, _, _), r) in jobs.iter().zip(traced) {
            let (precision_px, coverage_px, coverage_floor_px, read, panel) = r?;
            let Read { agreement, doubtful, digits_read, .. } = read;
            measured.push(Measured {
                subset: subset.name,
                digit: *d,
                example: *k,
                precision_px,
                coverage_px,
                coverage_floor_px,
                agreement,
                doubtful,
                digits_read,
            });
            examples.push((subset, precision_px.max(coverage_px), panel));
        }
    }
    write_results(predictor.model(), model_dir, results, &measured, examples, digits, part, snap.is_some())
}

/// The two parts of the check, apart in everything they are made of: the MNIST examples (the
/// first half of each digit's 50 or the second), the photos behind them and the seed of the
/// places and sizes. Every decision is made on the tuning part; the report part is only reported.
/// The tuning part has textured photos too (`moon`, craters on a gray ground; `ihc`, stained
/// tissue full of edges and blobs; `motorcycle`, a cluttered garage), since the report's brick
/// and gravel showed that texture taken for a digit is where `predict` fails, and a tuning
/// part of the cameraman alone could not show it (with the moon alone it lost one `sheet-320`
/// image, the report part ten). With camera, moon and ihc the tuning part lost no `sheet-320`
/// image where the report part lost 7 of 250; the motorcycle (edges, spokes, printed letters)
/// brings that failure into the tuning part (3 of 250), where it can be worked on.
struct Split {
    examples: std::ops::Range<usize>,
    photos: &'static [&'static str],
    seed: u64,
}

impl Split {
    fn of(part: Part) -> Split {
        match part {
            Part::Tuning => Split { examples: 0..PER_DIGIT / 2, photos: &["camera", "moon", "ihc", "motorcycle"], seed: 11 },
            Part::Report => Split { examples: PER_DIGIT / 2..PER_DIGIT, photos: &["brick", "gravel"], seed: 22 },
        }
    }

    /// What the results files say of the part.
    fn describe(part: Part) -> String {
        let s = Split::of(part);
        format!(
            "{} part: MNIST examples {}–{} of each digit's {PER_DIGIT}, on the photo{} {}, places drawn from seed {}{}",
            if part == Part::Tuning { "Tuning" } else { "Report" },
            s.examples.start,
            s.examples.end - 1,
            if s.photos.len() > 1 { "s" } else { "" },
            s.photos.iter().map(|p| format!("`data/photos/{p}.png`")).collect::<Vec<_>>().join(" and "),
            s.seed,
            if part == Part::Tuning { "; every decision is made here" } else { "; nothing is decided on it" }
        )
    }
}

/// What one image gave: its path (every digit `predict` read, their strokes one after
/// another), the first digit's agreement, whether `predict` warns (it read no digit, or the
/// verifier doubts one it read) and how many digits it read.
struct Read {
    path: Vec<[f64; 2]>,
    agreement: f64,
    doubtful: bool,
    digits_read: usize,
}

/// Reads one image as `predict` reads it ([`im2path::Predictor::read`]: every digit found,
/// polarity decided per image). Where it reads none, the path is the single-digit search's
/// (what `predict` would have drawn before it gave up), and [`Read::digits_read`] is 0.
fn read(predictor: &im2path::Predictor, img: &Gray, snap: Option<nets::SnapOptions>) -> anyhow::Result<Read> {
    let predict = im2path::PredictOptions { snap, ..im2path::PredictOptions::default() };
    let reading = predictor.read(img, &im2path::ReadOptions { predict: predict.clone(), ..im2path::ReadOptions::default() })?;
    let digits_read = reading.digits.len();
    let digits = if digits_read == 0 { vec![predictor.predict(img, &predict)?] } else { reading.digits };
    let path = digits.iter().flat_map(|d| robot::plot::xy_points(&d.path_px)).collect();
    let agreement = digits[0].traced.agreement.unwrap_or(f64::NAN);
    let doubtful = digits_read == 0 || digits.iter().any(|d| d.traced.doubtful());
    Ok(Read { path, agreement, doubtful, digits_read })
}

/// Reads one image ([`read`]) and measures it against `ink`.
fn measure(
    predictor: &im2path::Predictor,
    img: &Gray,
    ink: &[[f64; 2]],
    title: &str,
    snap: Option<nets::SnapOptions>,
) -> anyhow::Result<(f64, f64, f64, Read, ImagePanel)> {
    let r = read(predictor, img, snap).with_context(|| title.to_string())?;
    let (precision, coverage) = precision_coverage(&r.path, ink)?;
    let pixels = img.data.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
    let panel = ImagePanel {
        title: format!("{title}: {precision:.2} / {coverage:.2} px"),
        width: img.width,
        height: img.height,
        pixels,
        curves: vec![Curve { label: "path".into(), points: r.path.clone(), color: (214, 39, 40), mark_start: true }],
    };
    let (_, floor) = precision_coverage(&locate::skeleton(ink), ink)?;
    Ok((precision, coverage, floor, r, panel))
}

/// Mean distance from `path` to the nearest of `ink`, and from `ink` to the nearest of `path`.
pub fn precision_coverage(path: &[[f64; 2]], ink: &[[f64; 2]]) -> anyhow::Result<(f64, f64)> {
    let (p, i) = (path.as_flattened(), ink.as_flattened());
    let (p, i) = (metrics::Points::new(p, 2)?, metrics::Points::new(i, 2)?);
    Ok((metrics::mean_nearest(p, i)?, metrics::mean_nearest(i, p)?))
}

/// The 28×28 MNIST image `k` of digit `d`, values in [0, 1].
pub fn cell(digits: &Gray, d: usize, k: usize) -> Gray {
    let mut g = Gray::new(28, 28, 0.0);
    for y in 0..28 {
        for x in 0..28 {
            g.set(x, y, digits.get(k * 28 + x, d * 28 + y));
        }
    }
    g
}

/// One check image and its ink pixel centres (image pixels).
fn scene(mnist: &Gray, photo: &Gray, s: Subset, rng: &mut SplitMix) -> (Gray, Vec<[f64; 2]>) {
    let alpha = Crop { origin: [0.0, 0.0], side: 28.0 }.sample(mnist, s.digit);
    let origin = [rng.below(photo.width - s.image), rng.below(photo.height - s.image)];
    let mut img = Gray::new(s.image, s.image, 0.0);
    for y in 0..s.image {
        for x in 0..s.image {
            let v = photo.get(origin[0] + x, origin[1] + y);
            // Photos dimmed below 0.6 under light strokes, so the strokes are the brightest
            // thing, as on the paper's filtered backgrounds; full brightness around a sheet.
            img.set(x, y, if s.sheet { v } else { 0.6 * v });
        }
    }
    let at = if s.sheet {
        let (sheet_w, sheet_h) = (s.digit * 2, s.digit * 5 / 3);
        let sheet_at = [rng.below(s.image - sheet_w), rng.below(s.image - sheet_h)];
        for y in 0..sheet_h {
            for x in 0..sheet_w {
                // Paper lit unevenly: 0.95 at one corner to 0.75 at the other.
                let lit = 0.95 - 0.2 * (x + y) as f32 / (sheet_w + sheet_h) as f32;
                img.set(sheet_at[0] + x, sheet_at[1] + y, lit);
            }
        }
        [sheet_at[0] + rng.below(sheet_w - s.digit), sheet_at[1] + rng.below(sheet_h - s.digit)]
    } else {
        [rng.below(s.image - s.digit + 1), rng.below(s.image - s.digit + 1)]
    };
    let mut ink = Vec::new();
    for y in 0..s.digit {
        for x in 0..s.digit {
            let a = alpha.get(x, y);
            let (px, py) = (at[0] + x, at[1] + y);
            let v = img.get(px, py);
            // Light strokes blend over the photo; ink darkens the sheet to 15 % of its light.
            img.set(px, py, if s.sheet { v * (1.0 - 0.85 * a) } else { a + (1.0 - a) * v });
            if a >= 0.5 {
                ink.push([px as f64 + 0.5, py as f64 + 0.5]);
            }
        }
    }
    if s.sheet {
        img = jpeg_round_trip(&img, 75);
    }
    (img, ink)
}

/// `img` encoded as a JPEG at `quality` and decoded again.
pub fn jpeg_round_trip(img: &Gray, quality: u8) -> Gray {
    let pixels: Vec<u8> = img.data.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
    let mut bytes = Vec::new();
    let encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality);
    image::ImageEncoder::write_image(encoder, &pixels, img.width as u32, img.height as u32, image::ExtendedColorType::L8).expect("encoding to memory");
    let decoded = image::load_from_memory(&bytes).expect("decoding our own JPEG").to_luma32f();
    Gray { width: img.width, height: img.height, data: decoded.into_raw() }
}

/// Reads an image file as gray levels, through the one decoder (`im2path::load_image`), at
/// its own size: a file the decoder would downscale is refused (the check's data are small).
pub fn read_gray(path: &Path) -> anyhow::Result<Gray> {
    let loaded = im2path::load_image(path)?;
    anyhow::ensure!(loaded.scale == 1.0, "{}: too large to read at its own size", path.display());
    Ok(loaded.gray)
}

/// A small deterministic generator (SplitMix64): the check set must be the same bytes on
/// every machine and for every model.
struct SplitMix(u64);

impl SplitMix {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) % n.max(1) as u64) as usize
    }
}

#[derive(Serialize)]
struct Figures {
    n: usize,
    precision_px: f64,
    coverage_px: f64,
    worst_digit_px: f64,
    median_precision_px: f64,
    median_coverage_px: f64,
    /// Mean coverage of the ink's own centreline: the lowest coverage a path can have.
    coverage_floor_px: f64,
    /// Paths farther than [`LOST_PX`] from their ink.
    lost: usize,
    /// Images whose agreement is below `predict`'s warning threshold.
    flagged: usize,
    /// Of those, the lost ones.
    flagged_lost: usize,
}

fn figures(of: &[&Measured]) -> Figures {
    let mean = |f: &dyn Fn(&Measured) -> f64| of.iter().map(|m| f(m)).sum::<f64>() / of.len().max(1) as f64;
    let mut present: Vec<u8> = of.iter().map(|m| m.digit).collect();
    present.sort_unstable();
    present.dedup();
    let worst = present
        .iter()
        .map(|&d| {
            let mine: Vec<&&Measured> = of.iter().filter(|m| m.digit == d).collect();
            let n = mine.len().max(1) as f64;
            (mine.iter().map(|m| m.precision_px).sum::<f64>() / n).max(mine.iter().map(|m| m.coverage_px).sum::<f64>() / n)
        })
        .fold(0.0, f64::max);
    let median = |f: &dyn Fn(&Measured) -> f64| {
        let mut v: Vec<f64> = of.iter().map(|m| f(m)).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let lost = |m: &Measured| m.digits_read == 0 || m.precision_px > LOST_PX || m.coverage_px - m.coverage_floor_px > LOST_PX;
    let flagged = |m: &Measured| m.doubtful;
    Figures {
        n: of.len(),
        precision_px: mean(&|m| m.precision_px),
        coverage_px: mean(&|m| m.coverage_px),
        worst_digit_px: worst,
        median_precision_px: median(&|m| m.precision_px),
        median_coverage_px: median(&|m| m.coverage_px),
        coverage_floor_px: mean(&|m| m.coverage_floor_px),
        lost: of.iter().filter(|m| lost(m)).count(),
        flagged: of.iter().filter(|m| flagged(m)).count(),
        flagged_lost: of.iter().filter(|m| flagged(m) && lost(m)).count(),
    }
}

/// The subsets' figures scaled to one digit size, the 28 px of the small subsets: an error in
/// input-image pixels grows with the digit, so this tells a harder subset from a larger one.
fn at_one_size(measured: &[Measured]) -> String {
    let base = SUBSETS[0].digit as f64;
    let mut md = format!(
        "\nThe same figures at one digit size (× {} / digit px, the pixels of the 28 px digits above): an error in input-image pixels grows with the digit, so this column tells a harder subset from a larger one.\n\n\
         | subset | digit px | precision | coverage | coverage floor | coverage above floor |\n|---|---|---|---|---|---|\n",
        SUBSETS[0].digit * 7 / 10
    );
    for s in SUBSETS {
        let f = figures(&measured.iter().filter(|m| m.subset == s.name).collect::<Vec<_>>());
        let k = base / s.digit as f64;
        md += &format!(
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
            s.name,
            s.digit * 7 / 10,
            f.precision_px * k,
            f.coverage_px * k,
            f.coverage_floor_px * k,
            (f.coverage_px - f.coverage_floor_px) * k
        );
    }
    md
}

/// What the results files say of a snapped path.
pub const SNAPPED: &str =
    "Paths snapped onto the ink, as `predict` does (`nets::snap_params`, docs/nets.md \"Snapping onto the ink\"; `--no-snap` gives the network's own).";
/// What they say of an unsnapped one.
pub const UNSNAPPED: &str = "The network's own paths, not snapped onto the ink (`--no-snap`).";

/// `p` as results files show it: relative to the repository when it lies in it, so the files
/// do not depend on where the checkout is.
pub fn repo_relative(p: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let (p, r) = (p.canonicalize().unwrap_or_else(|_| p.to_path_buf()), root.canonicalize().unwrap_or(root));
    p.strip_prefix(&r).map_or_else(|_| p.display().to_string(), |q| q.display().to_string())
}

/// The command line that writes these results: the flags that differ from the defaults,
/// paths relative to the repository where they lie in it.
fn command(model_dir: &Path, results: &Path, digits: &[u8], part: Part, snapped: bool) -> String {
    let shown = repo_relative;
    let mut c = String::from("cargo xtask eval --real");
    if part == Part::Tuning {
        c += " --part tuning";
    }
    if shown(model_dir) != shown(&crate::default_model_dir()) {
        c += &format!(" --model {}", shown(model_dir));
    }
    if digits != [0, 6, 8, 9] {
        c += &format!(" --digits {}", digits.iter().map(u8::to_string).collect::<Vec<_>>().join(","));
    }
    if !snapped {
        c += " --no-snap";
    }
    if shown(results) != "docs/results" {
        c += &format!(" --results {}", shown(results));
    }
    c
}

fn write_results(
    model: &Model,
    model_dir: &Path,
    results: &Path,
    measured: &[Measured],
    mut examples: Vec<(Subset, f64, ImagePanel)>,
    digits: &[u8],
    part: Part,
    snapped: bool,
) -> anyhow::Result<()> {
    let mut md = String::from("# Real handwriting: MNIST digits on real photos\n\n");
    let command = command(model_dir, results, digits, part, snapped);
    md += &format!("Written by `{command}` (see `crates/experiments/src/real.rs` for how the images are made). {}. ", Split::describe(part));
    md += "Precision = mean distance from path points to the nearest ink pixel; coverage = mean distance from ink pixels (≥ 0.5) to the nearest path point; both in input-image pixels. Goal: both under 1.5 px on every subset.\n\n";
    md += &format!(
        "Model: `{}` ({} trained on `{}`). {}\n\n",
        repo_relative(model_dir),
        model.train.net.arch.name(),
        model.dataset_kind.name(),
        if snapped { SNAPPED } else { UNSNAPPED }
    );
    md += &format!(
        "Median: half the images do better. Coverage floor: the coverage of the ink's own centreline (Zhang–Suen thinning), the best any path can do, as wide strokes lie far from every centreline. Each image is read as `predict` reads it (`im2path::Predictor::read`): an image read as several digits is measured on all their strokes, and one read as no digit is lost (its precision and coverage are those of the single-digit search's path). Lost: paths whose precision, or coverage above its floor, is worse than {LOST_PX} px (the digit missed), and images read as no digit. Flagged: images `predict` warns about (no digit read, or a digit with `nets::Traced::doubtful`: {}), and of those how many were lost.\n\n",
        if model.verifier.is_some() { "the verifier takes no candidate for it".to_string() } else { format!("agreement under {}", nets::LOW_AGREEMENT) }
    );
    md += "| subset | image px | digit px | ink | n | precision px | coverage px | worst digit px | median precision / coverage px | coverage floor px | lost | flagged (lost) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    let mut subsets = Vec::new();
    for s in SUBSETS {
        let of: Vec<&Measured> = measured.iter().filter(|m| m.subset == s.name).collect();
        let f = figures(&of);
        md += &format!(
            "| {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} / {:.2} | {:.2} | {} | {} ({}) |\n",
            s.name,
            s.image,
            s.digit * 7 / 10,
            if s.sheet { "dark on a sheet, JPEG" } else { "light on a photo" },
            f.n,
            f.precision_px,
            f.coverage_px,
            f.worst_digit_px,
            f.median_precision_px,
            f.median_coverage_px,
            f.coverage_floor_px,
            f.lost,
            f.flagged,
            f.flagged_lost
        );
        let per_digit: std::collections::BTreeMap<String, Figures> =
            digits.iter().map(|&d| (d.to_string(), figures(&of.iter().filter(|m| m.digit == d).copied().collect::<Vec<_>>()))).collect();
        subsets.push(serde_json::json!({ "subset": s, "overall": f, "per_digit": per_digit }));
    }
    md += &at_one_size(measured);
    let names: Vec<String> = digits.iter().map(|d| d.to_string()).collect();
    md += &format!("\nPer digit (precision / coverage, px):\n\n| subset | {} |\n|---{}|\n", names.join(" | "), "|---".repeat(digits.len()));
    for s in SUBSETS {
        let cells: Vec<String> = digits
            .iter()
            .map(|&d| {
                let of: Vec<&Measured> = measured.iter().filter(|m| m.subset == s.name && m.digit == d).collect();
                let f = figures(&of);
                format!("{:.2} / {:.2}", f.precision_px, f.coverage_px)
            })
            .collect();
        md += &format!("| {} | {} |\n", s.name, cells.join(" | "));
    }
    let stem = if part == Part::Tuning { "real_handwriting_tuning" } else { "real_handwriting" };
    md += &format!("\n`{stem}.png`: per subset the best, median and worst example (by the larger of the two figures).\n");
    let doc = serde_json::json!({
        "command": command, "part": Split::describe(part), "model": repo_relative(model_dir), "trained_on": model.dataset_kind.name(), "snapped": snapped,
        "machine": crate::machine(), "subsets": subsets, "samples": measured,
    });
    std::fs::create_dir_all(results).with_context(|| format!("creating {}", results.display()))?;
    write_atomic(&results.join(format!("{stem}.json")), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    write_atomic(&results.join(format!("{stem}.md")), md.as_bytes())?;
    let mut panels = Vec::new();
    for s in SUBSETS {
        let mut of: Vec<(f64, ImagePanel)> = Vec::new();
        for (sub, score, panel) in examples.drain(..).collect::<Vec<_>>() {
            if sub.name == s.name { of.push((score, panel)) } else { examples.push((sub, score, panel)) }
        }
        of.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = of.len();
        for i in [0, n / 2, n - 1] {
            panels.push(of[i].1.clone());
        }
    }
    robot::plot::image_grid_png(&results.join(format!("{stem}.png")), &panels, 3, 300)?;
    println!("wrote {} (and .json, .png)", results.join(format!("{stem}.md")).display());
    Ok(())
}
