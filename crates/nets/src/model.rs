//! The networks, built from the layer table (`layers.rs`) with candle.
//!
//! Parameters are named `layers.{i}.weight` / `layers.{i}.bias` after their row in the
//! table, so checkpoints have stable safetensors keys.

use candle_core::{DType, Device, Module, Tensor, Var};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::conv::Conv2d;
use crate::layers::{Arch, Layer, parameter_count, table};
use crate::linear::Linear;
use crate::{Error, Head};

/// What a network is: architecture, output head and input size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetConfig {
    /// The architecture.
    pub arch: Arch,
    /// The output head: AL-DMP (P = 56) or time DMP (P = 54).
    pub head: dmp::Kind,
    /// Side of the (square) training input; fixed for IMEDNet and CIMEDNet.
    pub input: usize,
    /// Basis functions per dimension of the head's primitive.
    pub n_basis: usize,
    /// Path dimension (2 for digits).
    pub dim: usize,
    /// AL-DMP segments the head predicts (1: the paper's single primitive; more: a segmented
    /// head for paths with sharp corners, [`crate::Head`]). Older checkpoints have none: 1.
    #[serde(default = "one_segment")]
    pub segments: usize,
    /// Width of the decoder's narrow layers ([`crate::table`]); `None`, the paper's sizes.
    /// Older checkpoints have none, and a paper-sized network writes none, so its header is
    /// unchanged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub code_width: Option<usize>,
}

/// The widest code layers a configuration may ask for (a 2,000-wide pair is 4 M weights).
pub const MAX_CODE_WIDTH: usize = 2000;

fn one_segment() -> usize {
    1
}

impl NetConfig {
    /// The flat parameter layout of the head's primitive (of each segment's, for a segmented
    /// head).
    pub fn layout(&self) -> dmp::Layout {
        dmp::Layout { kind: self.head, dim: self.dim, n_basis: self.n_basis }
    }

    /// What the output vector means.
    pub fn output(&self) -> Head {
        Head { layout: self.layout(), segments: self.segments }
    }

    /// The layer table.
    pub fn layers(&self) -> Vec<Layer> {
        table(self.arch, self.input, self.output().outputs(), self.code_width)
    }

    /// Checks that the input size suits the architecture.
    pub fn validate(&self) -> Result<(), Error> {
        self.output().validate()?;
        if self.arch == Arch::Imednet && self.input != 40 {
            return Err(Error::Config(format!("IMEDNet takes 40×40 inputs (its first layer is 1600 wide), not {0}×{0}", self.input)));
        }
        if let Some(w) = self.code_width
            && !(1..=MAX_CODE_WIDTH).contains(&w)
        {
            return Err(Error::Config(format!("code width {w}: must be 1…{MAX_CODE_WIDTH}")));
        }
        if self.input < self.arch.min_input() {
            return Err(Error::InputTooSmall { arch: self.arch.name(), width: self.input, height: self.input, min: self.arch.min_input() });
        }
        Ok(())
    }
}

enum Block {
    Conv(Conv2d),
    MaxPool2,
    GlobalMaxPool,
    Flatten,
    Linear(Linear),
    Tanh,
}

/// The layers of a table as candle modules with their parameters: what [`Net`] and
/// [`crate::Verifier`] run.
pub(crate) struct Stack {
    layers: Vec<Layer>,
    blocks: Vec<Block>,
    params: Vec<(String, Var)>,
    /// What [`Stack::infer`] keeps from pass to pass.
    buffers: crate::forward::Buffers,
}

impl Stack {
    /// Xavier-uniform weights drawn from `seed` and zero biases for `layers`, named
    /// `{prefix}{i}.weight` / `{prefix}{i}.bias` after their row `i`.
    pub(crate) fn init(layers: &[Layer], prefix: &str, seed: u64, device: &Device) -> Result<Vec<(String, Tensor)>, Error> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut tensors = Vec::new();
        for (i, layer) in layers.iter().enumerate() {
            let (shape, fan_in, fan_out): (Vec<usize>, usize, usize) = match *layer {
                Layer::Conv { cin, cout, k, .. } => (vec![cout, cin, k, k], cin * k * k, cout * k * k),
                Layer::Linear { fin, fout } => (vec![fout, fin], fin, fout),
                _ => continue,
            };
            let bound = (6.0 / (fan_in + fan_out) as f64).sqrt();
            let n: usize = shape.iter().product();
            let w: Vec<f32> = (0..n).map(|_| ((2.0 * rng.random::<f64>() - 1.0) * bound) as f32).collect();
            tensors.push((format!("{prefix}{i}.weight"), Tensor::from_vec(w, shape, device)?));
            tensors.push((format!("{prefix}{i}.bias"), Tensor::zeros(shape_out(layer), DType::F32, device)?));
        }
        Ok(tensors)
    }

    /// The modules of `layers` from named tensors; every name and shape must match, and no
    /// tensor may be left over (`what` names the network in that error).
    pub(crate) fn from_tensors(layers: &[Layer], prefix: &str, tensors: Vec<(String, Tensor)>, what: &str) -> Result<Stack, Error> {
        let mut map: std::collections::HashMap<String, Tensor> = tensors.into_iter().collect();
        let mut take = |name: String, shape: &[usize]| -> Result<Var, Error> {
            let t = map.remove(&name).ok_or_else(|| Error::Checkpoint(format!("missing tensor {name:?}")))?;
            if t.dims() != shape {
                return Err(Error::Checkpoint(format!("tensor {name:?} has shape {:?}, the network needs {shape:?}", t.dims())));
            }
            Ok(Var::from_tensor(&t.to_dtype(DType::F32)?)?)
        };
        let mut blocks = Vec::new();
        let mut params = Vec::new();
        for (i, layer) in layers.iter().enumerate() {
            // A layer's weight and bias, recorded as trainable parameters.
            let mut weights = |w_shape: &[usize], b_len: usize| -> Result<(Tensor, Tensor), Error> {
                let (w, b) = (take(format!("{prefix}{i}.weight"), w_shape)?, take(format!("{prefix}{i}.bias"), &[b_len])?);
                let tensors = (w.as_tensor().clone(), b.as_tensor().clone());
                params.push((format!("{prefix}{i}.weight"), w));
                params.push((format!("{prefix}{i}.bias"), b));
                Ok(tensors)
            };
            blocks.push(match *layer {
                Layer::Conv { cin, cout, k, pad } => {
                    let (w, b) = weights(&[cout, cin, k, k], cout)?;
                    Block::Conv(Conv2d::new(w, b, pad))
                }
                Layer::Linear { fin, fout } => {
                    let (w, b) = weights(&[fout, fin], fout)?;
                    Block::Linear(Linear::new(w, b))
                }
                Layer::MaxPool2 => Block::MaxPool2,
                Layer::GlobalMaxPool => Block::GlobalMaxPool,
                Layer::Flatten => Block::Flatten,
                Layer::Tanh => Block::Tanh,
            });
        }
        if let Some(extra) = map.keys().next() {
            return Err(Error::Checkpoint(format!("unexpected tensor {extra:?} for a {what}")));
        }
        Ok(Stack { layers: layers.to_vec(), blocks, params, buffers: Default::default() })
    }

    /// Trainable parameters, in table order.
    pub(crate) fn params(&self) -> &[(String, Var)] {
        &self.params
    }

    /// The layers' output on `x`, detached, for inference: on the CPU without the candle ops
    /// ([`crate::forward::infer`], the same bits), elsewhere [`Stack::forward`]'s.
    pub(crate) fn infer(&self, x: &Tensor) -> Result<Tensor, Error> {
        if x.device().is_cpu() && x.dtype() == DType::F32 {
            crate::forward::infer(&self.layers, &self.params, &self.buffers, x)
        } else {
            Ok(self.forward(x)?.detach())
        }
    }

    /// Runs the layers on `x`.
    pub(crate) fn forward(&self, x: &Tensor) -> Result<Tensor, Error> {
        let mut x = x.clone();
        for block in &self.blocks {
            x = match block {
                Block::Conv(c) => c.forward(&x)?,
                Block::MaxPool2 => crate::conv::max_pool2(&x)?,
                Block::GlobalMaxPool => crate::conv::global_max_pool(&x)?,
                Block::Flatten => x.flatten_from(1)?,
                Block::Linear(l) => l.forward(&x)?,
                Block::Tanh => crate::activation::tanh(&x)?,
            };
        }
        Ok(x)
    }
}

/// A network with its parameters.
pub struct Net {
    config: NetConfig,
    stack: Stack,
}

impl std::fmt::Debug for Net {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Net").field("config", &self.config).field("parameters", &self.parameter_count()).finish()
    }
}

/// Parameter names of a network: `layers.{i}.weight` / `layers.{i}.bias`.
const PREFIX: &str = "layers.";

impl Net {
    /// A freshly initialized network: Xavier-uniform weights drawn from `seed`, zero biases.
    pub fn new(config: NetConfig, seed: u64, device: &Device) -> Result<Net, Error> {
        config.validate()?;
        let tensors = Stack::init(&config.layers(), PREFIX, seed, device)?;
        Net::from_tensors(config, tensors)
    }

    /// A network from named tensors (a checkpoint); every name and shape must match.
    pub fn from_tensors(config: NetConfig, tensors: Vec<(String, Tensor)>) -> Result<Net, Error> {
        config.validate()?;
        let stack = Stack::from_tensors(&config.layers(), PREFIX, tensors, config.arch.name())?;
        Ok(Net { config, stack })
    }

    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        &self.config
    }

    /// Trainable parameters, in table order.
    pub fn params(&self) -> &[(String, Var)] {
        self.stack.params()
    }

    /// Total number of scalar parameters.
    pub fn parameter_count(&self) -> usize {
        parameter_count(&self.config.layers())
    }

    /// Standardized parameters `(B, P)` for images `(B, 1, H, W)` with values in [0, 1].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, Error> {
        self.check_input(x)?;
        self.stack.forward(x)
    }

    /// [`Net::forward`]'s output, detached, for inference (no gradient can flow back): on the
    /// CPU the layers run on plain buffers kept from pass to pass, without the candle ops, to
    /// the same bits (`crate::forward`).
    pub fn infer(&self, x: &Tensor) -> Result<Tensor, Error> {
        self.check_input(x)?;
        self.stack.infer(x)
    }

    /// Why `x` is not an input of this network, if it is not.
    fn check_input(&self, x: &Tensor) -> Result<(), Error> {
        let dims = x.dims();
        let &[_, 1, h, w] = dims else {
            return Err(Error::Input(format!("expected images of shape (B, 1, H, W), got {dims:?}")));
        };
        match self.config.arch {
            Arch::Vimednet if h.min(w) < Arch::Vimednet.min_input() => {
                return Err(Error::InputTooSmall { arch: "vimednet", width: w, height: h, min: Arch::Vimednet.min_input() });
            }
            Arch::Vimednet => {}
            _ if h != self.config.input || w != self.config.input => {
                return Err(Error::Input(format!("{} was built for {s}×{s} inputs, got {h}×{w}", self.config.arch.name(), s = self.config.input)));
            }
            _ => {}
        }
        Ok(())
    }
}

fn shape_out(layer: &Layer) -> usize {
    match *layer {
        Layer::Conv { cout, .. } => cout,
        Layer::Linear { fout, .. } => fout,
        _ => 0,
    }
}
