//! The digit reader: which digit a crop holds.
//!
//! A crop-frame model traces a digit without knowing which it is; a number read from a photo
//! needs its labels. The reader is a small classifier ([`reader_table`](crate::reader_table))
//! over the same 40 × 40 crops the tracer and the verifier read, trained on a crop dataset's
//! images and digit labels (`cargo xtask reader`), its training split's writers only. A model
//! folder carries it as [`READER_FILE`] beside the verifier. It does not judge whether a crop
//! is a digit at all: that is the verifier's.

use std::path::Path;

use candle_core::{D, Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::classifier::{Classifier, Crops};
use crate::layers::reader_table;
use crate::{Error, VerifierTraining};

/// The reader's file in a model folder.
pub const READER_FILE: &str = "reader.safetensors";

/// How a reader is trained: the verifier's settings (epochs, batch, learning rate with cosine
/// decay, seed).
pub type ReaderTraining = VerifierTraining;

/// How well a reader labels held-out crops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReaderScores {
    /// Crops scored.
    pub examples: usize,
    /// Share labelled right.
    pub accuracy: f64,
    /// Per digit 0–9: its crops' share labelled right (NaN without crops of it).
    pub per_digit: Vec<f64>,
}

impl ReaderScores {
    /// Scores predicted labels against the true ones.
    pub fn of(predicted: &[u8], truth: &[u8]) -> ReaderScores {
        let right = |d: Option<u8>| {
            let pairs: Vec<_> = predicted.iter().zip(truth).filter(|&(_, &t)| d.is_none_or(|d| t == d)).collect();
            if pairs.is_empty() { f64::NAN } else { pairs.iter().filter(|(p, t)| p == t).count() as f64 / pairs.len() as f64 }
        };
        ReaderScores { examples: truth.len(), accuracy: right(None), per_digit: (0..10).map(|d| right(Some(d))).collect() }
    }
}

/// What a reader's file records besides its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReaderDoc {
    /// Side of the square crops it reads.
    pub grid: usize,
    /// How it was trained.
    pub training: ReaderTraining,
    /// What it was trained on (a dataset folder and its writers, say), for the model card.
    pub source: String,
    /// Its figures on the held-out crops of its training run.
    pub validation: Option<ReaderScores>,
}

/// Crops labelled with their digit, 0–9.
pub type Labelled = Crops<u8>;

impl Crops<u8> {
    /// Adds one crop of `digit`.
    pub fn push(&mut self, image: &[f32], digit: u8) -> Result<(), Error> {
        if digit > 9 {
            return Err(Error::Input(format!("a reader example of digit {digit}; digits are 0–9")));
        }
        self.push_checked(image, digit, WHAT)
    }
}

/// The digit a reader takes a crop for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Label {
    /// The most likely digit.
    pub digit: u8,
    /// Its probability, 0–1 (the softmax of the ten logits).
    pub probability: f64,
}

/// The file of the `k`-th further member of a reader ensemble in a model folder (k = 1, 2, …),
/// beside [`READER_FILE`]: a reader trained the same way from another seed.
pub fn reader_member_file(k: usize) -> String {
    format!("reader-member-{k}.safetensors")
}

/// A trained (or fresh) reader: one network, or an ensemble whose softmax probabilities are
/// averaged ([`Reader::add_member`]).
pub struct Reader {
    doc: ReaderDoc,
    net: Classifier,
    /// More networks of the same grid (other seeds), whose probabilities [`Reader::read`]
    /// averages with `net`'s.
    members: Vec<Classifier>,
}

impl std::fmt::Debug for Reader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reader").field("doc", &self.doc).field("members", &self.members.len()).finish()
    }
}

impl Reader {
    /// A fresh reader for `grid × grid` crops, weights drawn from `training.seed`.
    pub fn new(grid: usize, training: ReaderTraining, source: String, device: &Device) -> Result<Reader, Error> {
        let net = Classifier::new(reader_table, grid, WHAT, training.seed, device)?;
        Ok(Reader { doc: ReaderDoc { grid, training, source, validation: None }, net, members: Vec::new() })
    }

    /// What its file records.
    pub fn doc(&self) -> &ReaderDoc {
        &self.doc
    }

    /// Loads a reader file ([`Reader::save`]).
    pub fn load(file: &Path, device: &Device) -> Result<Reader, Error> {
        let data = std::fs::read(file).map_err(|source| Error::Io { path: file.to_path_buf(), source })?;
        Reader::from_bytes(&data, &file.display().to_string(), device)
    }

    /// A reader from the bytes of its file; `name` starts every error.
    pub fn from_bytes(data: &[u8], name: &str, device: &Device) -> Result<Reader, Error> {
        let (net, doc) = Classifier::from_bytes(reader_table, WHAT, |d: &ReaderDoc| d.grid, data, name, device)?;
        Ok(Reader { doc, net, members: Vec::new() })
    }

    /// Writes the weights and the document to `file`, atomically (its own network: members
    /// are files of their own).
    pub fn save(&self, file: &Path) -> Result<(), Error> {
        self.net.save(file, &self.doc)
    }

    /// Adds `other`'s networks to the ensemble; `name` starts the error where it reads crops of
    /// another size.
    pub fn add_member(&mut self, other: Reader, name: &str) -> Result<(), Error> {
        if other.doc.grid != self.doc.grid {
            return Err(Error::Checkpoint(format!("{name}: a reader member reads {0}×{0} crops, the reader it joins {1}×{1}", other.doc.grid, self.doc.grid)));
        }
        self.members.push(other.net);
        self.members.extend(other.members);
        Ok(())
    }

    /// Its networks: 1 and its members.
    pub fn networks(&self) -> usize {
        1 + self.members.len()
    }

    /// The label of each crop of `crops` `(n, 1, grid, grid)`: the most likely digit under the
    /// mean of its networks' softmax probabilities, and that mean.
    pub fn read(&self, crops: &Tensor) -> Result<Vec<Label>, Error> {
        let mut sum: Vec<[f64; 10]> = Vec::new();
        for net in std::iter::once(&self.net).chain(&self.members) {
            let z = net.infer(crops)?.to_vec2::<f32>()?;
            sum.resize(z.len(), [0.0; 10]);
            for (acc, row) in sum.iter_mut().zip(&z) {
                for (a, p) in acc.iter_mut().zip(softmax(row)) {
                    *a += p;
                }
            }
        }
        let k = self.networks() as f64;
        Ok(sum.iter().map(|acc| label_of_probabilities(&acc.map(|a| a / k))).collect())
    }

    /// Trains a fresh reader on `train` and scores it on `validation`; `observe` hears each
    /// epoch's mean training loss (the cross-entropy, nats).
    pub fn train(
        train: &Labelled,
        validation: &Labelled,
        training: ReaderTraining,
        source: String,
        observe: &mut dyn FnMut(usize, f64),
    ) -> Result<Reader, Error> {
        if train.is_empty() {
            return Err(Error::Data("a reader needs labelled crops to learn from; none were given".into()));
        }
        let mut reader = Reader::new(train.grid, training.clone(), source, &Device::Cpu)?;
        let loss = |z: &Tensor, rows: &[usize]| cross_entropy(z, &rows.iter().map(|&r| train.labels[r]).collect::<Vec<u8>>());
        reader.net.fit(train, &training, loss, observe)?;
        if !validation.is_empty() {
            let mut predicted = Vec::with_capacity(validation.len());
            for z in reader.net.forward_all(validation)? {
                predicted.extend(labels(&z)?.into_iter().map(|l| l.digit));
            }
            reader.doc.validation = Some(ReaderScores::of(&predicted, &validation.labels));
        }
        Ok(reader)
    }
}

/// Its name in errors and parameter names (`reader.{i}.weight`).
const WHAT: &str = "reader";

/// The label of each row of logits `(n, 10)`.
fn labels(z: &Tensor) -> Result<Vec<Label>, Error> {
    Ok(z.to_vec2::<f32>()?.iter().map(|row| label_of_probabilities(&softmax(row))).collect())
}

/// The softmax of ten logits, the largest subtracted first so nothing overflows.
fn softmax(z: &[f32]) -> [f64; 10] {
    let top = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f64> = z.iter().map(|&v| ((v - top) as f64).exp()).collect();
    let total: f64 = e.iter().sum();
    std::array::from_fn(|i| e.get(i).map_or(0.0, |v| v / total))
}

/// The most likely digit of ten probabilities (the first of equals) and its probability.
fn label_of_probabilities(p: &[f64; 10]) -> Label {
    let best = (0..p.len()).fold(0, |b, i| if p[i] > p[b] { i } else { b });
    Label { digit: best as u8, probability: p[best] }
}

/// The mean softmax cross-entropy of logits `z` `(n, 10)` for `labels`:
/// `logsumexp(z) − z[label]` per row, the maximum subtracted first so nothing overflows.
fn cross_entropy(z: &Tensor, labels: &[u8]) -> Result<Tensor, Error> {
    let (n, k) = z.dims2()?;
    let one_hot: Vec<f32> = labels.iter().flat_map(|&l| (0..k).map(move |j| if j == l as usize { 1.0 } else { 0.0 })).collect();
    let one_hot = Tensor::from_vec(one_hot, (n, k), z.device())?;
    let top = z.max_keepdim(D::Minus1)?.detach();
    let shifted = z.broadcast_sub(&top)?;
    let lse = shifted.exp()?.sum_keepdim(D::Minus1)?.log()?;
    let picked = (shifted * one_hot)?.sum_keepdim(D::Minus1)?;
    Ok(((lse - picked)?.sum_all()? / n as f64)?)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// The loss equals `−ln softmax(z)[label]` computed in f64, for logits far apart too.
    #[test]
    fn cross_entropy_is_the_textbook_one() {
        let rows: [[f32; 10]; 3] = [[0.0; 10], [-40.0, 3.0, 0.5, 0.0, 1.0, 2.0, -1.0, 60.0, 0.0, 0.1], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]];
        let labels = [3u8, 7, 0];
        let z = Tensor::from_vec(rows.iter().flatten().copied().collect::<Vec<f32>>(), (3, 10), &Device::Cpu).unwrap();
        let got = cross_entropy(&z, &labels).unwrap().to_scalar::<f32>().unwrap() as f64;
        let want: f64 = rows
            .iter()
            .zip(labels)
            .map(|(r, l)| {
                let total: f64 = r.iter().map(|&v| (v as f64).exp()).sum();
                -((r[l as usize] as f64).exp() / total).ln()
            })
            .sum::<f64>()
            / 3.0;
        assert!((got - want).abs() < 1e-4 * want.max(1.0), "{got} vs {want}");
        let l = label_of_probabilities(&softmax(&rows[2]));
        let total: f64 = rows[2].iter().map(|&v| (v as f64).exp()).sum();
        assert_eq!(l.digit, 9);
        assert!((l.probability - 10f64.exp() / total).abs() < 1e-9);
    }

    /// A reader of two networks labels each crop by the mean of the two networks' softmax
    /// probabilities (computed here from each network's logits by the textbook formula), and
    /// refuses a member of another crop size.
    #[test]
    fn a_reader_ensemble_averages_its_networks_probabilities() {
        let grid = 20;
        let training = |seed| ReaderTraining { epochs: 1, batch: 8, lr: 1e-3, seed, warp: None };
        let mut a = Reader::new(grid, training(1), "a".into(), &Device::Cpu).unwrap();
        let b = Reader::new(grid, training(2), "b".into(), &Device::Cpu).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let crops: Vec<f32> = (0..6 * grid * grid).map(|_| rand::RngExt::random::<f32>(&mut rng)).collect();
        let crops = Tensor::from_vec(crops, (6, 1, grid, grid), &Device::Cpu).unwrap();
        let logits = |r: &Reader| r.net.infer(&crops).unwrap().to_vec2::<f32>().unwrap();
        let (za, zb) = (logits(&a), logits(&b));
        let textbook = |z: &[f32]| -> Vec<f64> {
            let e: Vec<f64> = z.iter().map(|&v| (v as f64).exp()).collect();
            let t: f64 = e.iter().sum();
            e.iter().map(|v| v / t).collect()
        };
        a.add_member(b, "b").unwrap();
        assert_eq!(a.networks(), 2);
        let read = a.read(&crops).unwrap();
        for (i, label) in read.iter().enumerate() {
            let mean: Vec<f64> = textbook(&za[i]).iter().zip(textbook(&zb[i])).map(|(p, q)| (p + q) / 2.0).collect();
            let best = (0..10).fold(0, |b, j| if mean[j] > mean[b] { j } else { b });
            assert_eq!(label.digit as usize, best, "crop {i}");
            assert!((label.probability - mean[best]).abs() < 1e-6, "crop {i}: {} vs {}", label.probability, mean[best]);
        }
        let other = Reader::new(grid + 4, training(3), "c".into(), &Device::Cpu).unwrap();
        let err = a.add_member(other, "c.safetensors").unwrap_err().to_string();
        assert!(err.contains("c.safetensors") && err.contains("24×24"), "{err}");
    }

    /// Crops whose class is where a bright bar lies (ten places, noisy): a trained reader
    /// labels held-out ones right, a fresh one near chance.
    #[test]
    fn learns_a_separable_task() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let grid = 20;
        let make = |n: usize, rng: &mut ChaCha8Rng| {
            use rand::RngExt;
            let mut set = Labelled { grid, ..Labelled::default() };
            for i in 0..n {
                let d = (i % 10) as u8;
                let mut img: Vec<f32> = (0..grid * grid).map(|_| rng.random::<f32>() * 0.3).collect();
                let row = 1 + 2 * d as usize;
                for x in 3..17 {
                    img[row * grid + x] = 1.0;
                }
                set.push(&img, d).unwrap();
            }
            set
        };
        let (train, held) = (make(600, &mut rng), make(200, &mut rng));
        let training = ReaderTraining { epochs: 6, batch: 32, lr: 3e-3, seed: 1, warp: None };
        let fresh = Reader::new(grid, training.clone(), "toy".into(), &Device::Cpu).unwrap();
        let rows: Vec<usize> = (0..held.len()).collect();
        let before: Vec<u8> = fresh.read(&held.tensor(&rows, &Device::Cpu).unwrap()).unwrap().iter().map(|l| l.digit).collect();
        let reader = Reader::train(&train, &held, training, "toy".into(), &mut |_, _| {}).unwrap();
        let after = reader.doc().validation.clone().unwrap();
        assert!(ReaderScores::of(&before, &held.labels).accuracy < 0.4);
        assert!(after.accuracy > 0.95, "{after:?}");
        assert_eq!(after.examples, 200);
    }
}
