//! Real pen recordings for `gen-data --dataset pen` and `eval --pen`: reading the folder
//! (not part of the repository) with one clear line when it is absent, and each bad instance
//! reported on one line while the rest is read.

use std::path::Path;

use anyhow::bail;

/// Where the development checkout keeps the tablet recordings.
pub const DEFAULT_DIR: &str = "../shared/pen-dev";

/// Reads every recording of `dir`, printing each skipped instance on stderr.
pub fn read(dir: &Path) -> anyhow::Result<Vec<synth::pen::Recording>> {
    if !dir.is_dir() {
        bail!(
            "{}: no such folder of pen recordings (it is not part of the repository: pass the folder of DigiLeTs raw recordings with --pen-dir)",
            dir.display()
        );
    }
    let recordings = synth::pen::read_folder(dir)?;
    let (mut taps, mut tapped) = (0, 0);
    for p in recordings.iter().flat_map(|r| &r.problems) {
        match p.kind {
            synth::pen::ProblemKind::Skipped => eprintln!("warning: {p} (skipped)"),
            synth::pen::ProblemKind::StrokesDropped(k) => (taps, tapped) = (taps + k, tapped + 1),
        }
    }
    if taps > 0 {
        eprintln!("note: {taps} one-point strokes (taps of the pen) dropped from {tapped} instances of {}", dir.display());
    }
    Ok(recordings)
}

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context;
use nalgebra::DMatrix;
use rayon::prelude::*;
use robot::plot::{Curve, ImagePanel};
use serde::{Deserialize, Serialize};
use synth::pen::{Rendering, WriterPart};

use crate::fsutil::write_atomic;

/// Seed of the renderings `eval --pen` measures on (place, pen width, lighting).
pub const CHECK_SEED: u64 = 1;
/// Both paths are resampled every this many pixels before they are compared.
pub const STEP_PX: f64 = 0.25;

/// One digit of one writer, traced from one rendering.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Row {
    /// The writer.
    pub writer: String,
    /// The instance of the writer's recording.
    pub instance: usize,
    /// The digit written.
    pub digit: u8,
    /// How the strokes were drawn into the image.
    pub rendering: Rendering,
    /// DTW to the writer's pen path, cost / (n + m), px.
    pub dtw_px: f64,
    /// The same with our path reversed where that is closer.
    pub dtw_undirected_px: f64,
    /// Mean closest-point distance, both ways, averaged, px.
    pub shape_px: f64,
    /// Distance between the first points, px.
    pub start_px: f64,
    /// Strokes the writer drew.
    pub strokes_writer: usize,
    /// Strokes of the traced path.
    pub strokes_ours: usize,
    /// How many digits `predict` read in the image (one is right).
    pub digits_read: usize,
}

/// Summary of a set of rows.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Samples.
    pub n: usize,
    /// Mean DTW to the writer's path, px.
    pub dtw_px: f64,
    /// Mean DTW to the writer's path in either direction, px.
    pub dtw_undirected_px: f64,
    /// Mean shape distance, px.
    pub shape_px: f64,
    /// Median distance between the starts, px.
    pub start_px_median: f64,
    /// Share of samples with as many strokes as the writer's.
    pub strokes_equal: f64,
    /// Share of images read as exactly one digit.
    pub one_digit: f64,
}

fn summarize(rows: &[&Row]) -> Summary {
    let n = rows.len().max(1) as f64;
    let mean = |f: fn(&Row) -> f64| rows.iter().map(|r| f(r)).sum::<f64>() / n;
    let mut starts: Vec<f64> = rows.iter().map(|r| r.start_px).collect();
    starts.sort_by(f64::total_cmp);
    Summary {
        n: rows.len(),
        dtw_px: mean(|r| r.dtw_px),
        dtw_undirected_px: mean(|r| r.dtw_undirected_px),
        shape_px: mean(|r| r.shape_px),
        start_px_median: starts.get(starts.len() / 2).copied().unwrap_or(f64::NAN),
        strokes_equal: rows.iter().filter(|r| r.strokes_ours == r.strokes_writer).count() as f64 / n,
        one_digit: rows.iter().filter(|r| r.digits_read == 1).count() as f64 / n,
    }
}

/// Strokes resampled every [`STEP_PX`] and joined in writing order (no points on the pen-up
/// jumps).
fn joined(strokes: &[DMatrix<f64>]) -> Vec<f64> {
    let mut out = Vec::new();
    for s in strokes {
        let m = match dmp::path::dedup_consecutive(s).and_then(|c| dmp::path::resample_step(&c, STEP_PX)) {
            Ok(m) => m,
            Err(_) => s.clone(),
        };
        out.extend(dmp::path::flat_rows(&m));
    }
    out
}

/// The figures of one traced digit against the writer's strokes.
pub fn compare(ours: &[DMatrix<f64>], writer: &[DMatrix<f64>]) -> anyhow::Result<[f64; 4]> {
    let (a, b) = (joined(ours), joined(writer));
    let pa = metrics::Points::new(&a, 2)?;
    let pb = metrics::Points::new(&b, 2)?;
    let opts = metrics::DtwOptions::default();
    let dtw = metrics::dtw(pa, pb, &opts)?.px();
    let reversed: Vec<f64> = a.chunks(2).rev().flatten().copied().collect();
    let undirected = dtw.min(metrics::dtw(metrics::Points::new(&reversed, 2)?, pb, &opts)?.px());
    let shape = (metrics::mean_nearest(pa, pb)? + metrics::mean_nearest(pb, pa)?) / 2.0;
    let start = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    Ok([dtw, undirected, shape, start])
}

/// Every digit of the writers of `part`, in both renderings, traced by `predictor` as
/// `predict` traces (`im2path::Predictor`, default options but `snap`).
pub fn measure(
    predictor: &im2path::Predictor,
    recordings: &[synth::pen::Recording],
    part: WriterPart,
    snap: Option<nets::SnapOptions>,
) -> anyhow::Result<Vec<(Row, locate::Gray, Vec<DMatrix<f64>>, Vec<DMatrix<f64>>)>> {
    let (_, digits) = synth::pen::digits_by_part(recordings, &(0..10).collect::<Vec<u8>>());
    let jobs: Vec<(&synth::pen::PenDigit, Rendering)> = digits.iter().filter(|(_, p)| *p == part).flat_map(|(d, _)| Rendering::ALL.map(|r| (*d, r))).collect();
    jobs.par_iter()
        .map(|(d, rendering)| {
            let shown = synth::pen::render(d, *rendering, CHECK_SEED)?;
            // As `predict` reads it: every digit found (one is right), their strokes in reading
            // order; where none is found, the single-digit search's (and `digits_read` says 0).
            let predict = im2path::PredictOptions { snap, ..im2path::PredictOptions::default() };
            let read = im2path::ReadOptions { predict: predict.clone(), ..im2path::ReadOptions::default() };
            let context = || format!("writer {} instance {}", d.writer, d.instance);
            let reading = predictor.read(&shown.image, &read).with_context(context)?;
            let digits_read = reading.digits.len();
            let ours: Vec<DMatrix<f64>> = if digits_read == 0 {
                predictor.predict(&shown.image, &predict).with_context(context)?.strokes.into_iter().map(|s| s.path_px).collect()
            } else {
                reading.digits.into_iter().flat_map(|p| p.strokes).map(|s| s.path_px).collect()
            };
            let [dtw_px, dtw_undirected_px, shape_px, start_px] = compare(&ours, &shown.strokes)?;
            let row = Row {
                writer: d.writer.clone(),
                instance: d.instance,
                digit: d.label as u8,
                rendering: *rendering,
                dtw_px,
                dtw_undirected_px,
                shape_px,
                start_px,
                strokes_writer: shown.strokes.len(),
                strokes_ours: ours.len(),
                digits_read,
            };
            Ok((row, shown.image, shown.strokes, ours))
        })
        .collect()
}

/// What `eval --pen` writes.
#[derive(Debug, Serialize, Deserialize)]
pub struct Report {
    /// The command that wrote it.
    pub command: String,
    /// Where the recordings came from.
    pub source: String,
    /// The writers' part measured.
    pub part: WriterPart,
    /// The writers of that part.
    pub writers: Vec<String>,
    /// Per model folder: per rendering, all digits and per digit.
    pub models: BTreeMap<String, BTreeMap<String, ModelSummary>>,
    /// Each model's rows.
    pub rows: BTreeMap<String, Vec<Row>>,
}

/// One model on one rendering.
#[derive(Debug, Serialize, Deserialize)]
pub struct ModelSummary {
    /// Over all digits.
    pub all: Summary,
    /// Per digit.
    pub per_digit: BTreeMap<u8, Summary>,
}

/// `eval --pen`: `models` (the first is the one drawn) on the writers of `part`.
pub fn run(models: &[(PathBuf, im2path::Predictor)], dir: &Path, part: WriterPart, results: &Path, snap: Option<nets::SnapOptions>) -> anyhow::Result<()> {
    let recordings = read(dir)?;
    let split = synth::pen::WriterSplit::of(&recordings.iter().map(|r| r.writer.clone()).collect::<Vec<_>>());
    let writers = match part {
        WriterPart::Train => split.train.clone(),
        WriterPart::Validation => split.validation.clone(),
        WriterPart::Test => split.test.clone(),
    };
    let mut report = Report {
        command: std::env::args().skip(1).collect::<Vec<_>>().join(" "),
        source: synth::pen::SOURCE.into(),
        part,
        writers,
        models: BTreeMap::new(),
        rows: BTreeMap::new(),
    };
    let mut figure = None;
    for (k, (path, predictor)) in models.iter().enumerate() {
        let measured = measure(predictor, &recordings, part, snap)?;
        let name = if *path == crate::default_model_dir() { format!("models/{} (the default)", im2path::DEFAULT_MODEL) } else { path.display().to_string() };
        let mut per = BTreeMap::new();
        for r in Rendering::ALL {
            let rows: Vec<&Row> = measured.iter().map(|m| &m.0).filter(|row| row.rendering == r).collect();
            let per_digit = (0..10u8).map(|d| (d, summarize(&rows.iter().copied().filter(|row| row.digit == d).collect::<Vec<_>>()))).collect();
            per.insert(r.name().to_string(), ModelSummary { all: summarize(&rows), per_digit });
        }
        report.models.insert(name.clone(), per);
        report.rows.insert(name.clone(), measured.iter().map(|m| m.0.clone()).collect());
        if k == 0 {
            figure = Some(measured);
        }
    }
    std::fs::create_dir_all(results)?;
    let stem = if part == WriterPart::Test { "pen" } else { "pen_tuning" };
    write_atomic(&results.join(format!("{stem}.json")), serde_json::to_string_pretty(&report)?.as_bytes())?;
    write_atomic(&results.join(format!("{stem}.md")), markdown(&report).as_bytes())?;
    if let Some(m) = figure {
        draw(&m, &results.join(format!("{stem}.png")))?;
    }
    println!("{}", markdown(&report));
    Ok(())
}

fn markdown(r: &Report) -> String {
    let mut s = format!(
        "# The writer's own motion: DTW to the pen path on held-out writers\n\nProduced by `cargo xtask {}` on the development machine (2 cores, AMD EPYC, no GPU).\n\
         Data: tablet recordings of {} ({} part: writers {}; the split is `synth::pen::WriterSplit::of`, by writer).\n\n\
         Each digit is drawn from the writer's strokes (`synth::pen::render`): `plain-40` about 24 px tall, white on black in a 40 px image; \
         `sheet-200` about 28 px tall, dark ink on a lit sheet in a 200 px JPEG. It is read as `predict` reads it (every digit found, defaults, snapped; an image read as more than one digit gives all their strokes, in reading order), and our strokes \
         and the writer's, each resampled every {STEP_PX} px and joined in writing order, are compared: DTW (cost / (n + m), the paper's), the same with \
         our direction reversed where closer, the order-free shape distance (mean closest-point distance both ways), the start-point error and whether \
         the stroke counts agree.\n\n",
        r.command,
        r.source,
        match r.part {
            WriterPart::Test => "report",
            _ => "tuning",
        },
        r.writers.join(", ")
    );
    s += "| model | rendering | n | DTW px | DTW, direction forgiven | shape px | start error, median px | strokes equal | read as one digit |\n|---|---|---|---|---|---|---|---|---|\n";
    for (m, per) in &r.models {
        for (rendering, sum) in per {
            let a = &sum.all;
            s += &format!(
                "| `{m}` | {rendering} | {} | {:.2} | {:.2} | {:.2} | {:.1} | {:.0} % | {:.1} % |\n",
                a.n,
                a.dtw_px,
                a.dtw_undirected_px,
                a.shape_px,
                a.start_px_median,
                100.0 * a.strokes_equal,
                100.0 * a.one_digit
            );
        }
    }
    s += "\nPer digit, DTW / shape / start median (px) / strokes equal:\n\n| model | rendering |";
    for d in 0..10 {
        s += &format!(" {d} |");
    }
    s += "\n|---|---|";
    s += &"---|".repeat(10);
    s += "\n";
    for (m, per) in &r.models {
        for (rendering, sum) in per {
            s += &format!("| `{m}` | {rendering} |");
            for d in 0..10u8 {
                let x = &sum.per_digit[&d];
                s += &format!(" {:.2} / {:.2} / {:.1} / {:.0} % |", x.dtw_px, x.shape_px, x.start_px_median, 100.0 * x.strokes_equal);
            }
            s += "\n";
        }
    }
    s
}

/// Best, median and worst of each digit on `plain-40`: the writer's path (blue) and ours
/// (red), each start marked.
fn draw(measured: &[(Row, locate::Gray, Vec<DMatrix<f64>>, Vec<DMatrix<f64>>)], out: &Path) -> anyhow::Result<()> {
    let mut panels = Vec::new();
    for d in 0..10u8 {
        let mut of: Vec<&(Row, locate::Gray, Vec<DMatrix<f64>>, Vec<DMatrix<f64>>)> =
            measured.iter().filter(|m| m.0.digit == d && m.0.rendering == Rendering::Plain40).collect();
        of.sort_by(|a, b| a.0.dtw_px.total_cmp(&b.0.dtw_px));
        if of.is_empty() {
            continue;
        }
        for (tag, m) in [("best", of[0]), ("median", of[of.len() / 2]), ("worst", of[of.len() - 1])] {
            let curves = |strokes: &[DMatrix<f64>], label: &str, color| {
                strokes
                    .iter()
                    .enumerate()
                    .map(move |(k, s)| Curve { label: format!("{label} {}", k + 1), points: robot::plot::xy_points(s), color, mark_start: true })
                    .collect::<Vec<_>>()
            };
            let mut cs = curves(&m.2, "writer", (31, 119, 180));
            cs.extend(curves(&m.3, "ours", (214, 39, 40)));
            panels.push(ImagePanel {
                title: format!("{d} {tag}: {:.2} px, {}/{} strokes", m.0.dtw_px, m.0.strokes_ours, m.0.strokes_writer),
                width: m.1.width,
                height: m.1.height,
                pixels: m.1.data.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0 * 0.6).round() as u8).collect(),
                curves: cs,
            });
        }
    }
    robot::plot::image_grid_png(out, &panels, 6, 220)?;
    Ok(())
}
