//! What the verifier ([`Verifier`](crate::Verifier)) and the reader ([`Reader`](crate::Reader))
//! share: labelled square crops, a layer stack over them with its file, and the one training
//! loop (Adam, shuffled batches, cosine decay of the learning rate). Each adds only its own
//! output and loss.

use candle_core::{Device, Tensor, Var};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use synth::warp::Warp;

use crate::layers::Layer;
use crate::model::Stack;
use crate::optim::{Adam, AdamConfig};
use crate::{Error, VerifierTraining, checkpoint};

/// Labelled crops: `n` images of `grid × grid` values in [0, 1], row after row, and a label
/// each ([`Examples`](crate::Examples): digit or clutter; [`Labelled`](crate::Labelled): which digit).
#[derive(Clone, Debug, Default)]
pub struct Crops<L> {
    /// Side of each crop.
    pub grid: usize,
    /// The crops, `n · grid²` values.
    pub images: Vec<f32>,
    /// Per crop, its label.
    pub labels: Vec<L>,
}

impl<L: Copy> Crops<L> {
    /// Adds one crop, refused (naming `what`) unless it has `grid²` values.
    pub(crate) fn push_checked(&mut self, image: &[f32], label: L, what: &str) -> Result<(), Error> {
        if image.len() != self.grid * self.grid {
            return Err(Error::Input(format!("a {what} example of {} values, not {}²", image.len(), self.grid)));
        }
        self.images.extend_from_slice(image);
        self.labels.push(label);
        Ok(())
    }

    /// Number of crops.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The crops of `rows` as one `(rows, 1, grid, grid)` tensor.
    pub(crate) fn tensor(&self, rows: &[usize], device: &Device) -> Result<Tensor, Error> {
        let g2 = self.grid * self.grid;
        let data: Vec<f32> = rows.iter().flat_map(|&r| self.images[r * g2..(r + 1) * g2].iter().copied()).collect();
        Ok(Tensor::from_vec(data, (rows.len(), 1, self.grid, self.grid), device)?)
    }
}

impl<L: Copy + Sync> Crops<L> {
    /// [`Crops::tensor`] with each crop bent by `warp`: the `i`th row by the field of stream
    /// `stream + i` of `seed`, so a batch is the same whatever the threads.
    fn warped_tensor(&self, rows: &[usize], warp: &Warp, seed: u64, stream: u64) -> Result<Tensor, Error> {
        let (g, g2) = (self.grid, self.grid * self.grid);
        let bent: Vec<Vec<f32>> = rows
            .par_iter()
            .enumerate()
            .map(|(i, &r)| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(stream + i as u64);
                warp.apply(&self.images[r * g2..(r + 1) * g2], g, &mut rng)
            })
            .collect();
        Ok(Tensor::from_vec(bent.concat(), (rows.len(), 1, g, g), &Device::Cpu)?)
    }
}

/// The first ChaCha stream of the training seed that the warps draw from ([`Classifier::fit`]:
/// the crop at place `i` of step `t` takes stream `WARP_STREAMS + t · batch + i`), far from
/// stream 0, which orders the examples, so no warp shares the order's draws.
const WARP_STREAMS: u64 = 1 << 32;

/// A layer stack reading `grid × grid` crops; `what` ("verifier", "reader") names it in
/// errors and its parameters (`{what}.{i}.weight`).
pub(crate) struct Classifier {
    pub grid: usize,
    what: &'static str,
    stack: Stack,
}

impl Classifier {
    /// Fresh weights drawn from `seed`.
    pub fn new(table: fn(usize) -> Vec<Layer>, grid: usize, what: &'static str, seed: u64, device: &Device) -> Result<Classifier, Error> {
        if grid < 16 {
            return Err(Error::Config(format!("a {what} reads crops of at least 16×16, not {grid}×{grid}")));
        }
        let layers = table(grid);
        let prefix = format!("{what}.");
        let tensors = Stack::init(&layers, &prefix, seed, device)?;
        Ok(Classifier { grid, what, stack: Stack::from_tensors(&layers, &prefix, tensors, what)? })
    }

    /// The weights and document of a file's bytes; `grid` says which table the document
    /// asks for, `name` starts every error.
    pub fn from_bytes<D: DeserializeOwned>(
        table: fn(usize) -> Vec<Layer>,
        what: &'static str,
        grid: impl Fn(&D) -> usize,
        data: &[u8],
        name: &str,
        device: &Device,
    ) -> Result<(Classifier, D), Error> {
        let (tensors, doc): (_, D) = checkpoint::parse(data, name, device)?;
        let g = grid(&doc);
        if g < 16 {
            return Err(Error::Checkpoint(format!("{name}: a {what} for {g}×{g} crops")));
        }
        let stack = Stack::from_tensors(&table(g), &format!("{what}."), tensors, what).map_err(|e| Error::Checkpoint(format!("{name}: {e}")))?;
        Ok((Classifier { grid: g, what, stack }, doc))
    }

    /// Writes the weights and `doc` to `file`, atomically.
    pub fn save(&self, file: &std::path::Path, doc: &impl Serialize) -> Result<(), Error> {
        let tensors: Vec<(String, Tensor)> = self.stack.params().iter().map(|(n, v)| (n.clone(), v.as_tensor().clone())).collect();
        checkpoint::save(file, &tensors, doc)
    }

    /// The stack's output for `crops` `(n, 1, grid, grid)`.
    pub fn forward(&self, crops: &Tensor) -> Result<Tensor, Error> {
        self.check(crops)?;
        self.stack.forward(crops)
    }

    /// [`Classifier::forward`]'s output, detached, for inference (`crate::forward`).
    pub fn infer(&self, crops: &Tensor) -> Result<Tensor, Error> {
        self.check(crops)?;
        self.stack.infer(crops)
    }

    /// Why `crops` are not this classifier's input, if they are not.
    fn check(&self, crops: &Tensor) -> Result<(), Error> {
        let g = self.grid;
        match crops.dims() {
            &[_, 1, h, w] if h == g && w == g => Ok(()),
            d => Err(Error::Input(format!("a {} reads (n, 1, {g}, {g}) crops, got {d:?}", self.what))),
        }
    }

    /// The outputs for all of `crops`, 512 at a time.
    pub fn forward_all<L: Copy>(&self, crops: &Crops<L>) -> Result<Vec<Tensor>, Error> {
        let all: Vec<usize> = (0..crops.len()).collect();
        all.chunks(512).map(|rows| self.infer(&crops.tensor(rows, &Device::Cpu)?)).collect()
    }

    /// Trains on `train` (each crop bent afresh every epoch where `training.warp` says so):
    /// `loss(output, rows)` is a batch's mean loss; `observe` hears each epoch's mean.
    pub fn fit<L: Copy + Sync>(
        &mut self,
        train: &Crops<L>,
        training: &VerifierTraining,
        loss: impl Fn(&Tensor, &[usize]) -> Result<Tensor, Error>,
        observe: &mut dyn FnMut(usize, f64),
    ) -> Result<(), Error> {
        if let Some(w) = &training.warp {
            w.check().map_err(Error::Config)?;
        }
        let vars: Vec<Var> = self.stack.params().iter().map(|(_, v)| v.clone()).collect();
        let mut adam = Adam::new(vars, AdamConfig { lr: training.lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 })?;
        let mut rng = ChaCha8Rng::seed_from_u64(training.seed);
        let mut order: Vec<usize> = (0..train.len()).collect();
        let batch = training.batch.max(1);
        let steps_per_epoch = train.len().div_ceil(batch);
        let total = (training.epochs * steps_per_epoch).max(1);
        for epoch in 0..training.epochs {
            order.shuffle(&mut rng);
            let mut sum = 0.0;
            for (s, rows) in order.chunks(batch).enumerate() {
                let step = epoch * steps_per_epoch + s;
                adam.set_lr(training.lr * 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / total as f64).cos()));
                let crops = match &training.warp {
                    Some(w) => train.warped_tensor(rows, w, training.seed, WARP_STREAMS + (step * batch) as u64)?,
                    None => train.tensor(rows, &Device::Cpu)?,
                };
                let z = self.forward(&crops)?;
                let batch_loss = loss(&z, rows)?;
                sum += batch_loss.to_scalar::<f32>()? as f64 * rows.len() as f64;
                adam.step(&batch_loss.backward()?)?;
            }
            observe(epoch, sum / train.len() as f64);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use rand::RngExt;

    use super::*;

    /// A warped batch is each crop read through its own stream's field (`Warp::apply` on that
    /// stream, done here one crop at a time), whatever the threads, and held-out reading is
    /// untouched.
    #[test]
    fn a_warped_batch_is_each_crops_own_stream_whatever_the_threads() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut crops = Crops::<u8> { grid: 20, ..Crops::default() };
        for k in 0..9u8 {
            let image: Vec<f32> = (0..400).map(|_| rng.random::<f32>()).collect();
            crops.push_checked(&image, k, "test").unwrap();
        }
        let warp = Warp { amplitude_px: 2.0, cells: 3 };
        let rows = [4, 0, 7, 7, 2];
        let (seed, stream) = (17, 1_000);
        let want: Vec<f32> = rows
            .iter()
            .enumerate()
            .flat_map(|(i, &r)| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(stream + i as u64);
                warp.apply(&crops.images[r * 400..(r + 1) * 400], 20, &mut rng)
            })
            .collect();
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let got = pool.install(|| crops.warped_tensor(&rows, &warp, seed, stream)).unwrap();
            assert_eq!(got.dims(), &[5, 1, 20, 20]);
            assert_eq!(got.flatten_all().unwrap().to_vec1::<f32>().unwrap(), want, "{threads} threads");
        }
        // The two copies of crop 7 got different fields; the plain batch is the crops as they are.
        assert_ne!(want[1200..1600], want[1600..2000]);
        let plain = crops.tensor(&rows, &Device::Cpu).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(plain[..400], crops.images[1600..2000]);
    }
}
