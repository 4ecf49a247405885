//! What the verifier ([`Verifier`](crate::Verifier)) and the reader ([`Reader`](crate::Reader))
//! share: labelled square crops, a layer stack over them with its file, and the one training
//! loop (Adam, shuffled batches, cosine decay of the learning rate). Each adds only its own
//! output and loss.

use candle_core::{Device, Tensor, Var};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use serde::de::DeserializeOwned;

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
        let g = self.grid;
        match crops.dims() {
            &[_, 1, h, w] if h == g && w == g => {}
            d => return Err(Error::Input(format!("a {} reads (n, 1, {g}, {g}) crops, got {d:?}", self.what))),
        }
        Ok(self.stack.forward(crops)?)
    }

    /// The outputs for all of `crops`, 512 at a time.
    pub fn forward_all<L: Copy>(&self, crops: &Crops<L>) -> Result<Vec<Tensor>, Error> {
        let all: Vec<usize> = (0..crops.len()).collect();
        all.chunks(512).map(|rows| self.forward(&crops.tensor(rows, &Device::Cpu)?).map(|z| z.detach())).collect()
    }

    /// Trains on `train`: `loss(output, rows)` is a batch's mean loss; `observe` hears each
    /// epoch's mean.
    pub fn fit<L: Copy>(
        &mut self,
        train: &Crops<L>,
        training: &VerifierTraining,
        loss: impl Fn(&Tensor, &[usize]) -> Result<Tensor, Error>,
        observe: &mut dyn FnMut(usize, f64),
    ) -> Result<(), Error> {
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
                let z = self.forward(&train.tensor(rows, &Device::Cpu)?)?;
                let batch_loss = loss(&z, rows)?;
                sum += batch_loss.to_scalar::<f32>()? as f64 * rows.len() as f64;
                adam.step(&batch_loss.backward()?)?;
            }
            observe(epoch, sum / train.len() as f64);
        }
        Ok(())
    }
}
