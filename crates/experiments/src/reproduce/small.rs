//! `cargo xtask reproduce --scale full --small-images`: why VIMEDNet, trained once on Table
//! II's 80 px images, read its 60 px test images about twice as badly as the paper's figure.
//! Measured on the finished row [`ROW`]: its test DTW by how far the digit patch lies from the
//! image's border (0 px: touching it), on
//! - the 80 px test images as generated;
//! - the same images cut to 60 px around their patch (at most 10 px from it on each side):
//!   the same digits and backgrounds, only a smaller image;
//! - the 60 px test images read as they are (`nets::Model::predict_as_is`);
//! - the same padded to 80 px with each image's median, centred (what `nets::Model::predict`
//!   does now, `nets::Model::padded`), and padded by repeating the edge pixels instead.
//!
//! Writes `table2_small.{json,md}`.

use std::path::Path;

use anyhow::{Context, bail};
use candle_core::{Device, Tensor};
use nets::{Checkpoint, Model};
use serde::Serialize;
use synth::{Array, Dataset, PATCH};

use super::Scale;
use crate::fsutil::write_atomic;

/// The row measured: VIMEDNet, TS AL-DMP path loss, trained at 80 px.
pub const ROW: &str = "t2-vimednet-80-aldmp-path-ts";

/// Border distances grouped, px (inclusive).
const BUCKETS: [(i32, i32); 5] = [(0, 0), (1, 2), (3, 5), (6, 10), (11, i32::MAX)];

/// One way of showing the test digits to the network.
#[derive(Debug, Serialize)]
struct Variant {
    name: &'static str,
    side: usize,
    n: usize,
    dtw_px: f64,
    /// Per [`BUCKETS`]: (samples, mean DTW).
    by_border: Vec<(usize, f64)>,
}

#[derive(Debug, Serialize)]
struct Report {
    command: String,
    row: &'static str,
    buckets_px: Vec<(i32, i32)>,
    variants: Vec<Variant>,
}

/// Test images as network input: `n` images of `side` × `side` values in [0, 1], each with the
/// patch's offset in it and the dataset index of its sample.
struct Set {
    side: usize,
    values: Vec<f32>,
    offsets: Vec<[i32; 2]>,
    indices: Vec<usize>,
}

impl Set {
    /// The patch's distance to the nearest border of each image, px.
    fn border(&self) -> Vec<i32> {
        self.offsets.iter().map(|&o| border_distance(o, self.side)).collect()
    }

    fn image(&self, k: usize) -> &[f32] {
        &self.values[k * self.side * self.side..(k + 1) * self.side * self.side]
    }
}

/// How far a [`PATCH`]-sided patch at `offset` lies from the nearest border of a `side` ×
/// `side` image, px.
pub fn border_distance(offset: [i32; 2], side: usize) -> i32 {
    let far = side as i32 - PATCH as i32;
    offset[0].min(offset[1]).min(far - offset[0]).min(far - offset[1])
}

/// The `to` × `to` window of a `side` × `side` image that holds its patch at `offset` with
/// the margin around it as even as the image allows: its top-left corner.
pub fn window_around(offset: [i32; 2], side: usize, to: usize) -> [usize; 2] {
    let margin = (to as i32 - PATCH as i32) / 2;
    offset.map(|o| (o - margin).clamp(0, (side - to) as i32) as usize)
}

/// `image` (`side` × `side`) centred in a `to` × `to` image, the rest `outside(x, y)` with
/// `x, y` in `image`'s own pixels.
fn padded(image: &[f32], side: usize, to: usize, outside: &dyn Fn(i32, i32) -> f32) -> Vec<f32> {
    let at = ((to - side) / 2) as i32;
    (0..to * to)
        .map(|j| {
            let (x, y) = ((j % to) as i32 - at, (j / to) as i32 - at);
            if (0..side as i32).contains(&x) && (0..side as i32).contains(&y) { image[y as usize * side + x as usize] } else { outside(x, y) }
        })
        .collect()
}

/// Measures [`ROW`] of `scale` under `root` (trained first by `reproduce --only ROW`) and
/// writes `results/table2_small.{json,md}`.
pub fn run(root: &Path, results: &Path, scale: &Scale) -> anyhow::Result<()> {
    let dir = root.join(scale.name.name());
    let run = dir.join(ROW);
    if !run.join(Checkpoint::Best.file_name()).is_file() {
        bail!("{} holds no trained row {ROW}: train it first (`cargo xtask reproduce --scale {} --only {ROW}`)", run.display(), scale.name);
    }
    let model = Model::load(&run, Checkpoint::Best, &Device::Cpu)?;
    let all = super::rows::all();
    let row = all.iter().find(|r| r.id == ROW).expect("ROW is a row");
    let ds_dir = super::dataset_dir(&dir, row);
    let ds = Dataset::read(&ds_dir).with_context(|| format!("reading {}", ds_dir.display()))?;
    let trained = set(&ds, row.train_size)?;
    let small = set(&ds, SMALL)?;
    let cut = cut_around(&trained, SMALL);
    let median = pad(&small, row.train_size, Fill::Median);
    let edge = pad(&small, row.train_size, Fill::Edge);
    let variants = vec![
        measure(&model, &ds, "80 px as generated", &trained, &trained.border(), Read::AsIs)?,
        measure(&model, &ds, "80 px cut to 60 px around the patch", &cut, &cut.border(), Read::AsIs)?,
        measure(&model, &ds, "60 px as generated, read as they are", &small, &small.border(), Read::AsIs)?,
        measure(&model, &ds, "60 px padded to 80 px with the image's median, by hand", &median, &small.border(), Read::AsIs)?,
        measure(&model, &ds, "60 px padded to 80 px by repeating the edge", &edge, &small.border(), Read::AsIs)?,
        measure(&model, &ds, "60 px as generated, read by `nets::Model::predict`", &small, &small.border(), Read::Predict)?,
    ];
    let report = Report { command: std::env::args().skip(1).collect::<Vec<_>>().join(" "), row: ROW, buckets_px: BUCKETS.to_vec(), variants };
    write_atomic(&results.join("table2_small.json"), serde_json::to_string_pretty(&report)?.as_bytes())?;
    write_atomic(&results.join("table2_small.md"), markdown(&report, &run).as_bytes())
}

/// The small test size measured.
const SMALL: usize = 60;

/// How a set is handed to the network.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Read {
    /// Forward as it is (`Model::predict_as_is`).
    AsIs,
    /// As `Model::predict` reads it (padded where small).
    Predict,
}

/// What fills a padded image's new pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fill {
    /// The image's median.
    Median,
    /// The nearest edge pixel.
    Edge,
}

/// The dataset's test images of `side` (the training size: its test split; another size:
/// `nets::sized_images`), as network input.
fn set(ds: &Dataset, side: usize) -> anyhow::Result<Set> {
    if side != ds.manifest.image_size {
        let (images, indices) = nets::sized_images(ds, side, &Device::Cpu)?;
        let o = ds.i32(Array::SizedOffsets(side))?;
        let offsets = (0..indices.len()).map(|k| [o[2 * k], o[2 * k + 1]]).collect();
        return Ok(Set { side, values: images.flatten_all()?.to_vec1()?, offsets, indices });
    }
    let scale = 1.0 / ds.manifest.pixel_max as f32;
    let test = ds.manifest.splits.test.clone();
    let (all, o) = (ds.u8(Array::Images)?, ds.i32(Array::Offsets)?);
    let values = test.iter().flat_map(|&i| all[i * side * side..(i + 1) * side * side].iter().map(|&v| v as f32 * scale)).collect();
    Ok(Set { side, values, offsets: test.iter().map(|&i| [o[2 * i], o[2 * i + 1]]).collect(), indices: test })
}

/// Each image of `set` cut to `to` × `to` around its patch ([`window_around`]).
fn cut_around(set: &Set, to: usize) -> Set {
    let windows: Vec<[usize; 2]> = set.offsets.iter().map(|&o| window_around(o, set.side, to)).collect();
    let values = windows
        .iter()
        .enumerate()
        .flat_map(|(k, &[x0, y0])| {
            let image = set.image(k);
            (0..to * to).map(move |j| image[(y0 + j / to) * set.side + x0 + j % to])
        })
        .collect();
    let offsets = set.offsets.iter().zip(&windows).map(|(o, w)| [o[0] - w[0] as i32, o[1] - w[1] as i32]).collect();
    Set { side: to, values, offsets, indices: set.indices.clone() }
}

/// Each image of `set` padded to `to` × `to`, centred, with `fill`.
fn pad(set: &Set, to: usize, fill: Fill) -> Set {
    let s = set.side as i32;
    let values = (0..set.indices.len())
        .flat_map(|k| {
            let image = set.image(k);
            let median = locate::Gray { width: set.side, height: set.side, data: image.to_vec() }.median();
            let edge = |x: i32, y: i32| image[(y.clamp(0, s - 1) * s + x.clamp(0, s - 1)) as usize];
            padded(image, set.side, to, &|x, y| if fill == Fill::Median { median } else { edge(x, y) })
        })
        .collect();
    let at = ((to - set.side) / 2) as i32;
    Set { side: to, values, offsets: set.offsets.iter().map(|o| o.map(|v| v + at)).collect(), indices: set.indices.clone() }
}

/// The test DTW of `set` read by `model` the way `read` says, overall and by `border` (each
/// sample's patch-to-border distance, px) in [`BUCKETS`].
fn measure(model: &Model, ds: &Dataset, name: &'static str, set: &Set, border: &[i32], read: Read) -> anyhow::Result<Variant> {
    let n = set.indices.len();
    let images = Tensor::from_vec(set.values.clone(), (n, 1, set.side, set.side), &Device::Cpu)?;
    let batch = (256 * 1600 / (set.side * set.side)).clamp(1, 256);
    let params = match read {
        Read::AsIs => model.predict_as_is(&images, batch)?,
        Read::Predict => model.predict(&images, batch)?,
    };
    let (report, _) = nets::score(ds, model.train.net.output(), &params, &set.indices, "test", set.side)?;
    let dtw: Vec<f64> = report.samples.iter().map(|s| s.dtw_px).collect();
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let by_border = BUCKETS
        .iter()
        .map(|&(lo, hi)| {
            let v: Vec<f64> = dtw.iter().zip(border).filter(|(_, b)| (lo..=hi).contains(*b)).map(|(&d, _)| d).collect();
            (v.len(), mean(&v))
        })
        .collect();
    Ok(Variant { name, side: set.side, n, dtw_px: mean(&dtw), by_border })
}

fn markdown(r: &Report, run: &Path) -> String {
    use std::fmt::Write;
    let mut md = String::from("# VIMEDNet trained at 80 px, read at 60 px: why it cost twice as much\n\n");
    let _ = writeln!(
        md,
        "Written by `cargo xtask {}` on 2 cores, AMD EPYC, no GPU, from the finished row `{}` (`{}`: Table II's VIMEDNet, the TS AL-DMP path loss, \
         trained on 80×80 images under the paper's protocol). Test DTW (px, the paper's `dtw_px`) over the row's test digits, by the distance from the \
         40 px digit patch to the image's nearest border (px; the padded rows by the 60 px image's own distance, so each column compares the same digits).\n",
        r.command,
        r.row,
        crate::real::repo_relative(run)
    );
    md += "| images | n | DTW px |";
    for &(lo, hi) in &r.buckets_px {
        md += &if hi == i32::MAX {
            format!(" ≥ {lo} px |")
        } else if lo == hi {
            format!(" {lo} px |")
        } else {
            format!(" {lo}–{hi} px |")
        };
    }
    md += "\n|---|---|---|";
    md += &"---|".repeat(r.buckets_px.len());
    md.push('\n');
    for v in &r.variants {
        let _ = write!(md, "| {} | {} | {:.3} |", v.name, v.n, v.dtw_px);
        for &(n, m) in &v.by_border {
            md += &if n == 0 { " — |".to_string() } else { format!(" {m:.3} ({n}) |") };
        }
        md.push('\n');
    }
    md
}
