//! Loading a trained run and measuring it: predicted paths against the ground truth by DTW
//! (docs/nets.md, "Evaluation"), overall and per digit.

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use dmp::Solver;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use synth::Dataset;

use crate::loss::Standardizer;
use crate::model::Net;
use crate::train::{CheckpointDoc, RunMeta, TrainConfig, is_optimizer_state};
use crate::{Combine, Error, Head, checkpoint};

/// Which checkpoint of a run folder to load.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Checkpoint {
    /// `best.safetensors`: the epoch of the lowest validation loss (what a model folder holds).
    Best,
    /// `last.safetensors`: the latest epoch (what a resumed training continues from).
    Last,
}

impl Checkpoint {
    /// Its file in a run folder.
    pub fn file_name(self) -> &'static str {
        match self {
            Checkpoint::Best => crate::train::BEST,
            Checkpoint::Last => crate::train::LAST,
        }
    }
}

/// A trained network with what it needs to turn outputs into primitives.
#[derive(Debug)]
pub struct Model {
    /// The network.
    pub net: Net,
    /// How it was trained.
    pub train: TrainConfig,
    /// Output standardization.
    pub standardizer: Standardizer,
    /// DMP constants of its training data.
    pub dmp: dmp::Config,
    /// The dataset kind it was trained on: it says which frame its paths are in
    /// ([`crate::Frame::of`]).
    pub dataset_kind: synth::DatasetKind,
    /// `dataset_hash` of its training data.
    pub dataset_hash: String,
    /// The digit verifier `trace` ranks the locator's candidates with, when the model folder
    /// has one ([`crate::VERIFIER_FILE`]).
    pub verifier: Option<crate::Verifier>,
    /// The digit reader that labels what is traced, when the model folder has one
    /// ([`crate::READER_FILE`], with its members [`crate::reader_member_file`] where there
    /// are any).
    pub reader: Option<crate::Reader>,
    /// More networks of the same head, input and DMP constants (trained from other seeds),
    /// whose raw outputs [`Model::predict`] joins with `net`'s ([`Model::combine`]): an
    /// ensemble, where a model folder holds [`member_file`]s beside its best checkpoint.
    pub members: Vec<Member>,
    /// How the ensemble's raw outputs are joined (the default: [`Combine::default`]).
    pub combine: Combine,
}

/// One more network of an ensemble ([`Model::members`]).
#[derive(Debug)]
pub struct Member {
    /// The network.
    pub net: Net,
    /// Its own output standardization (of its own run's targets).
    pub standardizer: Standardizer,
}

/// The file of the `k`-th further member of an ensemble in a model folder (k = 1, 2, …).
pub fn member_file(k: usize) -> String {
    format!("member-{k}.safetensors")
}

impl Model {
    /// Loads `which` checkpoint of a run or model folder, and the folder's verifier and reader
    /// where it has them; with the best checkpoint, also its ensemble members ([`member_file`]).
    pub fn load(run: &Path, which: Checkpoint, device: &Device) -> Result<Model, Error> {
        let file = run.join(which.file_name());
        let (tensors, doc) = checkpoint::load::<CheckpointDoc>(&file, device)?;
        let mut model = Model::assemble(tensors, doc, &file.display().to_string())?;
        let verifier = run.join(crate::VERIFIER_FILE);
        if verifier.is_file() {
            model.verifier = Some(crate::Verifier::load(&verifier, device)?);
        }
        let reader = run.join(crate::READER_FILE);
        if reader.is_file() {
            let mut first = crate::Reader::load(&reader, device)?;
            for k in 1.. {
                let file = run.join(crate::reader_member_file(k));
                if !file.is_file() {
                    break;
                }
                first.add_member(crate::Reader::load(&file, device)?, &file.display().to_string())?;
            }
            model.reader = Some(first);
        }
        if which == Checkpoint::Best {
            for k in 1.. {
                let file = run.join(member_file(k));
                if !file.is_file() {
                    break;
                }
                let (tensors, doc) = checkpoint::load::<CheckpointDoc>(&file, device)?;
                let member = Model::assemble(tensors, doc, &file.display().to_string())?;
                model.add_member(member, &file.display().to_string())?;
            }
        }
        Ok(model)
    }

    /// Adds `other`'s network (and its own members) to the ensemble (see [`Model::members`]);
    /// `name` starts the error where its output head, input size, DMP constants or frame differ.
    pub fn add_member(&mut self, other: Model, name: &str) -> Result<(), Error> {
        let (a, b) = (&self.train.net, &other.train.net);
        if a.output() != b.output() || a.input != b.input || other.dmp != self.dmp || other.dataset_kind.crop_frame() != self.dataset_kind.crop_frame() {
            return Err(Error::Checkpoint(format!(
                "{name}: an ensemble member needs the first network's output head, input size, DMP constants and frame (its raw outputs are averaged); this one differs"
            )));
        }
        self.members.push(Member { net: other.net, standardizer: other.standardizer });
        self.members.extend(other.members);
        Ok(())
    }

    /// The dataset kind `which` checkpoint of a run or model folder was trained on (so which
    /// frame its paths are in, [`crate::Frame::of`]), from the file's header alone.
    pub fn trained_on(run: &Path, which: Checkpoint) -> Result<synth::DatasetKind, Error> {
        Ok(checkpoint::read_doc::<CheckpointDoc>(&run.join(which.file_name()))?.run.dataset_kind)
    }

    /// A model from the bytes of a checkpoint file (what [`Model::export`] writes, or a run's
    /// `best.safetensors`), for a model carried inside a program; `name` starts every error.
    pub fn from_checkpoint_bytes(data: &[u8], name: &str, device: &Device) -> Result<Model, Error> {
        let (tensors, doc) = checkpoint::parse::<CheckpointDoc>(data, name, device)?;
        Model::assemble(tensors, doc, name)
    }

    fn assemble(tensors: Vec<(String, Tensor)>, doc: CheckpointDoc, name: &str) -> Result<Model, Error> {
        let bad = |m: String| Error::Checkpoint(format!("{name}: {m}"));
        let RunMeta { train, standardizer, dmp_config: dmp, dataset_kind, dataset_hash, .. } = doc.run;
        let weights = tensors.into_iter().filter(|(n, _)| !is_optimizer_state(n)).collect();
        let net = Net::from_tensors(train.net.clone(), weights).map_err(|e| bad(e.to_string()))?;
        if standardizer.mean.len() != train.net.output().outputs() {
            return Err(bad("standardization does not match the head".into()));
        }
        Ok(Model { net, train, standardizer, dmp, dataset_kind, dataset_hash, verifier: None, reader: None, members: Vec::new(), combine: Combine::default() })
    }

    /// Writes the network's weights with its run metadata (no optimizer state) to `file`:
    /// what a model folder under `models/` holds, loadable by [`Model::load`].
    pub fn export(run: &Path, file: &Path) -> Result<(), Error> {
        let (tensors, doc) = checkpoint::load::<CheckpointDoc>(&run.join(Checkpoint::Best.file_name()), &Device::Cpu)?;
        let weights: Vec<(String, Tensor)> = tensors.into_iter().filter(|(n, _)| !is_optimizer_state(n)).collect();
        checkpoint::save(file, &weights, &CheckpointDoc { run: doc.run, state: None })
    }

    /// Raw parameters (`n × P`, f64) for images `(n, 1, H, W)`, in batches. A VIMEDNet of the
    /// paper's patch frame ([`crate::Frame::Patch`]) reads an image smaller than its training
    /// size padded to that size ([`Model::padded`]).
    pub fn predict(&self, images: &Tensor, batch: usize) -> Result<Vec<f64>, Error> {
        let padded = self.padded(images)?;
        self.predict_as_is(padded.as_ref().unwrap_or(images), batch)
    }

    /// [`Model::predict`] without the padding: the network's forward on `images` as they are,
    /// an ensemble's networks joined image by image ([`Model::combine`]).
    pub fn predict_as_is(&self, images: &Tensor, batch: usize) -> Result<Vec<f64>, Error> {
        self.combine.check()?;
        let mut each = self.predict_each(images, batch)?;
        if each.len() == 1 {
            return Ok(each.remove(0));
        }
        self.join_each(&each)
    }

    /// [`Model::predict_each`]'s outputs joined image by image ([`Model::combine`]).
    pub fn join_each(&self, each: &[Vec<f64>]) -> Result<Vec<f64>, Error> {
        self.combine.check()?;
        if let [one] = each {
            return Ok(one.clone());
        }
        let head = self.train.net.output();
        let p = head.outputs();
        let solver = Solver::new(self.dmp.clone())?;
        let mut out = Vec::with_capacity(each[0].len());
        for i in 0..each[0].len() / p {
            let outputs: Vec<&[f64]> = each.iter().map(|o| &o[i * p..(i + 1) * p]).collect();
            out.extend(self.combine.join(head, &solver, &outputs)?);
        }
        Ok(out)
    }

    /// Each network's raw outputs (`n × P`) for `images` as they are, in batches: the first
    /// network's, then each member's ([`Model::members`]); what [`Model::predict_as_is`] joins.
    pub fn predict_each(&self, images: &Tensor, batch: usize) -> Result<Vec<Vec<f64>>, Error> {
        let n = images.dim(0)?;
        let p = self.train.net.output().outputs();
        let nets: Vec<(&Net, &Standardizer)> =
            std::iter::once((&self.net, &self.standardizer)).chain(self.members.iter().map(|m| (&m.net, &m.standardizer))).collect();
        let mut out: Vec<Vec<f64>> = nets.iter().map(|_| Vec::with_capacity(n * p)).collect();
        for start in (0..n).step_by(batch.max(1)) {
            let x = images.narrow(0, start, batch.min(n - start))?;
            for ((net, s), o) in nets.iter().zip(&mut out) {
                o.extend(s.raw(&net.infer(&x)?)?.flatten_all()?.to_vec1::<f32>()?.into_iter().map(f64::from));
            }
        }
        Ok(out)
    }

    /// `images` `(n, 1, H, W)` padded to the training size on each side it falls short of,
    /// centred, with each image's own median, where this is a VIMEDNet of the paper's patch
    /// frame; `None` where nothing is padded. Its paths are in the digit patch's own frame, so
    /// padding moves nothing. Why: trained at 80 px, it read 60 px images worse however far
    /// the patch lay from their border, and as well as 80 px ones once padded (measured in
    /// docs/results/table2_small.md). A crop-frame model's paths are in its input's frame, and
    /// it is always given crops of its own size. An image under the least input the network
    /// reads at all ([`crate::Arch::min_input`]) is not padded: too small to hold a digit, it is
    /// refused as before.
    pub fn padded(&self, images: &Tensor) -> Result<Option<Tensor>, Error> {
        let (n, c, h, w) = images.dims4()?;
        let side = self.train.net.input;
        let patch = crate::Frame::of(self.dataset_kind) == crate::Frame::Patch;
        let arch = self.train.net.arch;
        if arch != crate::Arch::Vimednet || !patch || (h >= side && w >= side) || h.min(w) < arch.min_input() {
            return Ok(None);
        }
        let (ph, pw) = (h.max(side), w.max(side));
        let (top, left) = ((ph - h) / 2, (pw - w) / 2);
        let values = images.flatten_all()?.to_vec1::<f32>()?;
        let mut out = Vec::with_capacity(n * c * ph * pw);
        for image in values.chunks_exact(h * w) {
            let median = locate::Gray { width: w, height: h, data: image.to_vec() }.median();
            let start = out.len();
            out.resize(start + ph * pw, median);
            for (y, row) in image.chunks_exact(w).enumerate() {
                let at = start + (top + y) * pw + left;
                out[at..at + w].copy_from_slice(row);
            }
        }
        Ok(Some(Tensor::from_vec(out, (n, c, ph, pw), images.device())?))
    }

    /// The path of one predicted output vector, about `points` samples ([`Head::path`]).
    pub fn path(&self, solver: &Solver, params: &[f64], points: usize) -> Result<DMatrix<f64>, Error> {
        self.train.net.output().path(solver, params, points)
    }
}

/// One sample's error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleError {
    /// Index in the dataset.
    pub index: usize,
    /// Its digit.
    pub digit: u8,
    /// DTW cost / (n + m), px.
    pub dtw_px: f64,
    /// Mean distance over aligned pairs, px.
    pub dtw_mean_aligned_px: f64,
}

/// The result of evaluating a model on a dataset split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Split name.
    pub split: String,
    /// Input image side.
    pub image_size: usize,
    /// Both figures over all evaluated samples.
    pub overall: metrics::DtwSummary,
    /// Both figures per digit.
    pub per_digit: BTreeMap<String, metrics::DtwSummary>,
    /// Every sample.
    pub samples: Vec<SampleError>,
}

/// Predicts the samples `indices` from `images` (rows in the same order) and measures them
/// against the dataset's ground-truth paths. Returns the report and the predicted paths.
pub fn evaluate(model: &Model, ds: &Dataset, images: &Tensor, indices: &[usize], split: &str) -> Result<(Report, Vec<DMatrix<f64>>), Error> {
    let params = predict_for(model, ds, images)?;
    score(ds, model.train.net.output(), &params, indices, split, images.dim(3)?)
}

/// The raw parameters (`n × P`) `model` predicts for `images` of `ds`, after checking that
/// the two belong together (DMP constants, input size): what [`evaluate`] scores, for callers
/// that need the parameters themselves too.
pub fn predict_for(model: &Model, ds: &Dataset, images: &Tensor) -> Result<Vec<f64>, Error> {
    model.dmp.ensure_same(&ds.manifest.dmp_config, "the dataset").map_err(|e| Error::Config(e.to_string()))?;
    let side = images.dim(3)?;
    let arch = model.train.net.arch;
    if arch != crate::Arch::Vimednet && side != model.train.net.input {
        return Err(Error::Input(format!("{} was trained on {1}×{1} images; these are {side}×{side}", arch.name(), model.train.net.input)));
    }
    // Batches hold about 256 images' worth of 40×40 pixels, so a 680×680 set does not unfold
    // into tens of gigabytes in the first convolution.
    model.predict(images, (256 * 1600 / (side * side).max(1)).clamp(1, 256))
}

/// Measures output vectors (`indices.len() × outputs`, raw, of `head`) against the dataset's
/// ground-truth paths of samples `indices`: each is integrated at its truth's point count and
/// compared by DTW (docs/nets.md, "Evaluation"). `image_size` is only recorded in the report.
pub fn score(ds: &Dataset, head: Head, params: &[f64], indices: &[usize], split: &str, image_size: usize) -> Result<(Report, Vec<DMatrix<f64>>), Error> {
    let p = head.outputs();
    if indices.is_empty() {
        return Err(Error::Data(format!("the {split} split holds no samples to evaluate")));
    }
    if params.len() != indices.len() * p {
        return Err(Error::Input(format!("{} parameters for {} samples of {p}", params.len(), indices.len())));
    }
    let solver = Solver::new(ds.manifest.dmp_config.clone())?;
    let digits = ds.u8(synth::Array::Digit)?;
    if let Some(&bad) = indices.iter().find(|&&i| i >= digits.len()) {
        return Err(Error::Data(format!("sample {bad} is out of range ({} samples)", digits.len())));
    }
    let truths: Vec<DMatrix<f64>> = indices.iter().map(|&i| ds.path(i)).collect::<Result<_, _>>()?;
    let predicted: Vec<DMatrix<f64>> =
        truths.iter().enumerate().map(|(k, truth)| head.path(&solver, &params[k * p..(k + 1) * p], truth.nrows())).collect::<Result<_, _>>()?;
    let flat = dmp::path::flat_rows;
    let (pf, tf): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (predicted.iter().map(flat).collect(), truths.iter().map(flat).collect());
    let pairs: Vec<_> =
        pf.iter().zip(&tf).map(|(a, b)| Ok((metrics::Points::new(a, 2)?, metrics::Points::new(b, 2)?))).collect::<Result<_, metrics::Error>>()?;
    let results = metrics::evaluate_pairs(&pairs, &Default::default())?;
    let samples: Vec<SampleError> = indices
        .iter()
        .zip(&results)
        .map(|(&index, r)| SampleError { index, digit: digits[index], dtw_px: r.px(), dtw_mean_aligned_px: r.mean_aligned_px() })
        .collect();
    let overall = metrics::summarize_dtw(&results)?;
    let mut per_digit = BTreeMap::new();
    for d in ds.manifest.digits.iter() {
        let of: Vec<metrics::Dtw> = samples.iter().zip(&results).filter(|(s, _)| s.digit == *d).map(|(_, r)| r.clone()).collect();
        if !of.is_empty() {
            per_digit.insert(d.to_string(), metrics::summarize_dtw(&of)?);
        }
    }
    Ok((Report { split: split.into(), image_size, overall, per_digit, samples }, predicted))
}
