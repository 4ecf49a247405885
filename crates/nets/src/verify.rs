//! The digit verifier: is a locator candidate's crop a digit, framed as a crop-frame model's
//! training crops were, or clutter?
//!
//! `nets::trace` cuts a crop around each of the locator's candidates and traces them all; a
//! network trained on digit crops traces *something* in every crop, so the traced path alone
//! tells a digit from a face or a fence post only roughly (`Traced::agreement`). The verifier
//! is a small classifier ([`verifier_table`](crate::verifier_table)) trained on the very crops
//! `trace` cuts — candidates in scenes with a digit, labelled by whether they frame it, and
//! candidates in digit-free photos (`cargo xtask verifier`) — and `trace` prefers candidates it
//! accepts. A model folder carries it as [`VERIFIER_FILE`] next to the network's weights.

use std::path::Path;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::classifier::{Classifier, Crops};
use crate::layers::{parameter_count, verifier_table};

/// The verifier's file in a model folder.
pub const VERIFIER_FILE: &str = "verifier.safetensors";

/// How a verifier is trained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VerifierTraining {
    /// Passes over the training examples.
    pub epochs: usize,
    /// Examples per step.
    pub batch: usize,
    /// Adam's learning rate (cosine decay to zero over the epochs).
    pub lr: f64,
    /// Seed of the initial weights, of the example order and of the warps.
    pub seed: u64,
    /// Each training crop bent by a fresh elastic warp every epoch, or read as it is (`None`;
    /// the verifier's setting). Held-out crops are never warped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warp: Option<synth::warp::Warp>,
}

impl Default for VerifierTraining {
    fn default() -> Self {
        VerifierTraining { epochs: 12, batch: 64, lr: 2e-3, seed: 1, warp: None }
    }
}

/// How well a verifier separates held-out examples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VerifierScores {
    /// Examples scored.
    pub examples: usize,
    /// Of them digits.
    pub digits: usize,
    /// Share of digits accepted (probability ≥ 0.5).
    pub digits_accepted: f64,
    /// Share of clutter rejected (probability < 0.5).
    pub clutter_rejected: f64,
    /// Probability that a random digit scores above a random clutter crop (ROC area).
    pub auc: f64,
}

impl VerifierScores {
    /// Scores `logits` against `labels` (true: a digit).
    pub fn of(logits: &[f64], labels: &[bool]) -> VerifierScores {
        let digits = labels.iter().filter(|&&l| l).count();
        let clutter = labels.len() - digits;
        let share = |n: usize, of: usize| if of == 0 { f64::NAN } else { n as f64 / of as f64 };
        let accepted = logits.iter().zip(labels).filter(|&(&z, &l)| l && z >= 0.0).count();
        let rejected = logits.iter().zip(labels).filter(|&(&z, &l)| !l && z < 0.0).count();
        // ROC area by ranks (Mann–Whitney U), ties counted half.
        let mut order: Vec<usize> = (0..logits.len()).collect();
        order.sort_by(|&a, &b| logits[a].total_cmp(&logits[b]));
        let mut rank_sum = 0.0;
        let mut i = 0;
        while i < order.len() {
            let mut j = i;
            while j + 1 < order.len() && logits[order[j + 1]] == logits[order[i]] {
                j += 1;
            }
            let mid = (i + j) as f64 / 2.0 + 1.0;
            rank_sum += (i..=j).filter(|&k| labels[order[k]]).count() as f64 * mid;
            i = j + 1;
        }
        let auc = if digits == 0 || clutter == 0 { f64::NAN } else { (rank_sum - (digits * (digits + 1)) as f64 / 2.0) / (digits * clutter) as f64 };
        VerifierScores { examples: labels.len(), digits, digits_accepted: share(accepted, digits), clutter_rejected: share(rejected, clutter), auc }
    }
}

/// What a verifier's file records besides its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VerifierDoc {
    /// Side of the square crops it reads.
    pub grid: usize,
    /// How it was trained.
    pub training: VerifierTraining,
    /// Its figures on the held-out examples of its training run.
    pub validation: Option<VerifierScores>,
}

/// Crops labelled digit (true) or clutter.
pub type Examples = Crops<bool>;

impl Crops<bool> {
    /// Adds one crop: a digit (true) or clutter.
    pub fn push(&mut self, image: &[f32], digit: bool) -> Result<(), Error> {
        self.push_checked(image, digit, "verifier")
    }
}

/// A trained (or fresh) verifier.
pub struct Verifier {
    doc: VerifierDoc,
    net: Classifier,
}

impl std::fmt::Debug for Verifier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Verifier").field("doc", &self.doc).field("parameters", &parameter_count(&verifier_table(self.doc.grid))).finish()
    }
}

impl Verifier {
    /// A fresh verifier for `grid × grid` crops, weights drawn from `training.seed`.
    pub fn new(grid: usize, training: VerifierTraining, device: &Device) -> Result<Verifier, Error> {
        let net = Classifier::new(verifier_table, grid, WHAT, training.seed, device)?;
        Ok(Verifier { doc: VerifierDoc { grid, training, validation: None }, net })
    }

    /// What its file records.
    pub fn doc(&self) -> &VerifierDoc {
        &self.doc
    }

    /// Loads a verifier file ([`Verifier::save`]).
    pub fn load(file: &Path, device: &Device) -> Result<Verifier, Error> {
        let data = std::fs::read(file).map_err(|source| Error::Io { path: file.to_path_buf(), source })?;
        Verifier::from_bytes(&data, &file.display().to_string(), device)
    }

    /// A verifier from the bytes of its file; `name` starts every error.
    pub fn from_bytes(data: &[u8], name: &str, device: &Device) -> Result<Verifier, Error> {
        let (net, doc) = Classifier::from_bytes(verifier_table, WHAT, |d: &VerifierDoc| d.grid, data, name, device)?;
        Ok(Verifier { doc, net })
    }

    /// Writes the weights and the document to `file`, atomically.
    pub fn save(&self, file: &Path) -> Result<(), Error> {
        self.net.save(file, &self.doc)
    }

    /// One logit per crop of `crops` `(n, 1, grid, grid)`: above 0 it takes the crop for a
    /// digit.
    pub fn logits(&self, crops: &Tensor) -> Result<Vec<f64>, Error> {
        flat(&self.net.infer(crops)?)
    }

    /// Trains a fresh verifier on `train` (digits weighted to balance the two classes) and
    /// scores it on `validation`; `observe` hears each epoch's mean training loss.
    pub fn train(train: &Examples, validation: &Examples, training: VerifierTraining, observe: &mut dyn FnMut(usize, f64)) -> Result<Verifier, Error> {
        let device = Device::Cpu;
        let digits = train.labels.iter().filter(|&&l| l).count();
        if digits == 0 || digits == train.len() {
            return Err(Error::Data(format!("a verifier needs digits and clutter to learn from; {digits} of {} examples are digits", train.len())));
        }
        let mut verifier = Verifier::new(train.grid, training.clone(), &device)?;
        let digit_weight = (train.len() - digits) as f32 / digits as f32;
        let loss = |z: &Tensor, rows: &[usize]| {
            let y: Vec<f32> = rows.iter().map(|&r| if train.labels[r] { 1.0 } else { 0.0 }).collect();
            let w: Vec<f32> = y.iter().map(|&y| if y > 0.5 { digit_weight } else { 1.0 }).collect();
            let (y, w) = (Tensor::from_vec(y, (rows.len(), 1), &device)?, Tensor::from_vec(w, (rows.len(), 1), &device)?);
            logistic_loss(z, &y, &w)
        };
        verifier.net.fit(train, &training, loss, observe)?;
        if !validation.is_empty() {
            let logits = verifier.net.forward_all(validation)?.iter().map(flat).collect::<Result<Vec<_>, _>>()?.concat();
            verifier.doc.validation = Some(VerifierScores::of(&logits, &validation.labels));
        }
        Ok(verifier)
    }
}

/// Its name in errors and parameter names (`verifier.{i}.weight`).
const WHAT: &str = "verifier";

/// A `(n, 1)` tensor of logits as numbers.
fn flat(z: &Tensor) -> Result<Vec<f64>, Error> {
    Ok(z.flatten_all()?.to_vec1::<f32>()?.into_iter().map(f64::from).collect())
}

/// The weighted mean of the logistic loss of logits `z` for labels `y` (0 or 1): per example
/// `max(z, 0) − z·y + ln(1 + e^−|z|)`, which is `−y ln σ(z) − (1 − y) ln(1 − σ(z))` without
/// overflow.
fn logistic_loss(z: &Tensor, y: &Tensor, w: &Tensor) -> Result<Tensor, Error> {
    let soft = z.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?;
    let per = ((z.relu()? - (z * y)?)? + soft)?;
    let total = w.sum_all()?.to_scalar::<f32>()? as f64;
    Ok(((per * w)?.sum_all()? / total)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loss equals the textbook cross-entropy `−y ln σ(z) − (1 − y) ln(1 − σ(z))`,
    /// computed in f64, including for logits far from zero.
    #[test]
    fn logistic_loss_is_the_cross_entropy() {
        let zs = [-30.0f32, -2.0, -0.1, 0.0, 0.7, 3.0, 25.0];
        let ys = [0.0f32, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
        let ws = [1.0f32, 2.0, 1.0, 0.5, 1.0, 3.0, 1.0];
        let t = |v: &[f32]| Tensor::from_vec(v.to_vec(), (v.len(), 1), &Device::Cpu).unwrap();
        let got = logistic_loss(&t(&zs), &t(&ys), &t(&ws)).unwrap().to_scalar::<f32>().unwrap() as f64;
        let mut want = 0.0;
        for i in 0..zs.len() {
            let (z, y) = (zs[i] as f64, ys[i] as f64);
            let ln_sig = |z: f64| if z >= 0.0 { -(1.0 + (-z).exp()).ln() } else { z - (1.0 + z.exp()).ln() };
            want += ws[i] as f64 * (-y * ln_sig(z) - (1.0 - y) * ln_sig(-z));
        }
        want /= ws.iter().sum::<f32>() as f64;
        assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
    }

    /// The ROC area by ranks against counting every digit–clutter pair.
    #[test]
    fn auc_equals_the_pair_count() {
        let logits = [0.3, -1.0, 2.0, 0.3, -0.5, 1.5, 0.3, -2.0];
        let labels = [true, false, true, false, true, false, true, false];
        let mut pairs = 0.0;
        let mut n = 0;
        for i in 0..8 {
            for j in 0..8 {
                if labels[i] && !labels[j] {
                    n += 1;
                    pairs += if logits[i] > logits[j] {
                        1.0
                    } else if logits[i] == logits[j] {
                        0.5
                    } else {
                        0.0
                    };
                }
            }
        }
        let s = VerifierScores::of(&logits, &labels);
        assert!((s.auc - pairs / n as f64).abs() < 1e-12, "{} vs {}", s.auc, pairs / n as f64);
        assert_eq!((s.digits, s.digits_accepted, s.clutter_rejected), (4, 0.75, 0.5));
    }
}
