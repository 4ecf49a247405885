//! A training step for the layer tables on the CPU without candle's autograd: the forward
//! pass keeps every activation in buffers reused from step to step, the backward pass walks
//! the table in reverse through the same kernels as the candle ops (`conv.rs`, `linear.rs`,
//! `activation.rs`), and Adam updates each parameter in one pass.
//!
//! Why our own: candle's autograd adds every gradient it is handed into a fresh zero tensor
//! of its size (activations and parameters alike), and our kernels hand back `[∂w | ∂b | ∂x]`
//! packed in one allocation that is then cut apart. For CIMEDNet at 80×80 that is about a
//! quarter of a step spent zero-filling fresh pages and copying (`perf`: `clear_page` 14 %,
//! `memset`, `memmove` and the adds another 10 %). The tables are fixed chains (each layer
//! feeds the next), so the backward pass is a loop, not a graph.
//!
//! The parameters and Adam's moments live here while a [`Tape`] trains; [`Tape::write_back`]
//! puts them back into the [`Net`] and the [`Adam`] (checkpoints, validation and every
//! other reader use those).

use std::time::Instant;

use candle_core::Tensor;

use crate::conv::{self, Geometry};
use crate::forward;
use crate::layers::Layer;
use crate::optim::Adam;
use crate::{Error, Net, activation, linear};

/// Activations, gradients and parameters of one network's training steps (see the module
/// documentation).
pub struct Tape {
    layers: Vec<Layer>,
    /// Parameters, their gradients and Adam's moments, in [`Net::params`] order.
    params: Vec<Vec<f32>>,
    grads: Vec<Vec<f32>>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    /// For layer `i` with parameters: the index of its weight in `params` (its bias follows).
    slot: Vec<Option<usize>>,
    /// `acts[0]` is the input batch, `acts[i + 1]` layer `i`'s output (empty for `Flatten`,
    /// whose output is its input), with their `(B, C, H, W)` sizes in `dims`.
    acts: Vec<Vec<f32>>,
    dims: Vec<[usize; 4]>,
    /// Each global max pool's winning cell per `(sample, channel)`.
    argmax: Vec<Vec<usize>>,
    /// The gradient flowing back and the one being made from it.
    grad: Vec<f32>,
    spare: Vec<f32>,
    /// Seconds spent in each layer, forward and backward, since the tape was made.
    seconds: Vec<[f64; 2]>,
}

impl std::fmt::Debug for Tape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tape").field("layers", &self.layers.len()).field("batch", &self.dims[0]).finish()
    }
}

impl Tape {
    /// A tape for `net` with the moments and step count of `adam` (which must be the
    /// optimizer of `net`'s parameters). Only for networks on the CPU.
    pub fn new(net: &Net, adam: &Adam) -> Result<Tape, Error> {
        let host = |t: &Tensor| -> Result<Vec<f32>, Error> { Ok(t.flatten_all()?.to_vec1::<f32>()?) };
        let params = net.params().iter().map(|(_, v)| host(v.as_tensor())).collect::<Result<Vec<_>, _>>()?;
        let (m, v) = adam.state();
        if m.len() != params.len() || adam.vars().len() != params.len() {
            return Err(Error::Config("the optimizer does not hold this network's parameters".into()));
        }
        let (m, v) = (m.iter().map(host).collect::<Result<Vec<_>, _>>()?, v.iter().map(host).collect::<Result<Vec<_>, _>>()?);
        let layers = net.config().layers();
        let slot = forward::param_slots(&layers);
        let grads = params.iter().map(|p| vec![0f32; p.len()]).collect();
        let n = layers.len();
        Ok(Tape {
            layers,
            params,
            grads,
            m,
            v,
            slot,
            acts: vec![Vec::new(); n + 1],
            dims: vec![[0; 4]; n + 1],
            argmax: vec![Vec::new(); n],
            grad: Vec::new(),
            spare: Vec::new(),
            seconds: vec![[0.0; 2]; n],
        })
    }

    /// The input buffer for a batch of `b` images of `h × w`, to be filled before
    /// [`Tape::forward`].
    pub fn input(&mut self, b: usize, h: usize, w: usize) -> &mut [f32] {
        self.dims[0] = [b, 1, h, w];
        self.acts[0].resize(b * h * w, 0.0);
        &mut self.acts[0]
    }

    /// Runs the layers on the input: the network's output `(B, P)`.
    pub fn forward(&mut self) -> Result<&[f32], Error> {
        for i in 0..self.layers.len() {
            let start = Instant::now();
            let (out, geometry) = forward::output(i, self.layers[i], self.dims[i])?;
            self.dims[i + 1] = out;
            let src = self.source(i);
            let (before, after) = self.acts.split_at_mut(i + 1);
            // Flatten's output is its input's buffer ([`Tape::source`]).
            after[0].resize(if self.layers[i] == Layer::Flatten { 0 } else { out.iter().product() }, 0.0);
            let params = self.slot[i].map(|s| (&self.params[s][..], &self.params[s + 1][..]));
            forward::layer(self.layers[i], self.dims[i], geometry, params, &before[src], &mut after[0], Some(&mut self.argmax[i]))?;
            self.seconds[i][0] += start.elapsed().as_secs_f64();
        }
        let out = self.source(self.layers.len());
        Ok(&self.acts[out])
    }

    /// Which buffer holds activation `i` (the input of layer `i`): `Flatten` passes its own
    /// input on.
    fn source(&self, mut i: usize) -> usize {
        while i > 0 && self.layers[i - 1] == Layer::Flatten {
            i -= 1;
        }
        i
    }

    /// The gradients of every parameter from `∂L/∂output` (`(B, P)`, the output of the last
    /// [`Tape::forward`]). The input gradient is not formed: below the first layer with
    /// parameters nothing needs it.
    pub fn backward(&mut self, grad_output: &[f32]) -> Result<(), Error> {
        let n = self.layers.len();
        if grad_output.len() != self.acts[self.source(n)].len() {
            return Err(Error::Input(format!("{} output gradients for {} outputs", grad_output.len(), self.acts[self.source(n)].len())));
        }
        let first = self.slot.iter().position(Option::is_some).unwrap_or(n);
        // The two gradient buffers keep the largest size they have had, and `held` says how
        // much of `grad` is the current gradient: resizing them to each layer's size would
        // zero-fill the growth on every step (every kernel writes all of its output).
        grow(&mut self.grad, grad_output.len());
        self.grad[..grad_output.len()].copy_from_slice(grad_output);
        let mut held = grad_output.len();
        for i in (first..n).rev() {
            let start = Instant::now();
            let [b, c, h, w] = self.dims[i];
            let need_x = i > first;
            let src = self.source(i);
            let x = &self.acts[src];
            let len = if need_x { x.len() } else { 0 };
            grow(&mut self.spare, len);
            let (gy, gx) = (&self.grad[..held], &mut self.spare[..len]);
            match self.layers[i] {
                Layer::Conv { cin, cout, k, pad } => {
                    let s = self.slot[i].expect("a convolution has parameters");
                    let (gw, gb) = pair(&mut self.grads, s);
                    let g = Geometry::new(&[b, c, h, w], &[cout, cin, k, k], pad)?;
                    conv::backward(&g, x, &self.params[s], gy, gw, gb, need_x.then_some(gx))?;
                }
                Layer::Linear { fin, fout } => {
                    let s = self.slot[i].expect("a linear layer has parameters");
                    let (gw, gb) = pair(&mut self.grads, s);
                    linear::backward((b, fin, fout), x, &self.params[s], gy, gw, gb, need_x.then_some(gx))?;
                }
                Layer::MaxPool2 => conv::pool_backward((h, w), x, gy, gx),
                Layer::GlobalMaxPool => conv::global_pool_backward(h * w, self.argmax[i].iter().copied(), gy, gx),
                Layer::Flatten => continue,
                Layer::Tanh => activation::tanh_grad_into(&self.acts[i + 1], gy, gx),
            }
            std::mem::swap(&mut self.grad, &mut self.spare);
            held = len;
            self.seconds[i][1] += start.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// One Adam step with the gradients of the last [`Tape::backward`]; `adam` counts it and
    /// gives its scalars (learning rate, bias corrections).
    pub fn step(&mut self, adam: &mut Adam) {
        let update = adam.next_update();
        for (((theta, m), v), g) in self.params.iter_mut().zip(&mut self.m).zip(&mut self.v).zip(&self.grads) {
            update.apply(theta, m, v, g);
        }
    }

    /// Where the time went: per layer of the table, the seconds of its forward and backward
    /// passes summed over every step since the tape was made (the per-layer profile of
    /// `cargo xtask bench --suite train`).
    pub fn layer_seconds(&self) -> &[[f64; 2]] {
        &self.seconds
    }

    /// The layer table the tape runs.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// The gradients of the last [`Tape::backward`], in [`Net::params`] order.
    pub fn gradients(&self) -> &[Vec<f32>] {
        &self.grads
    }

    /// Puts the parameters into `net` and the moments into `adam` (with `adam`'s step count).
    pub fn write_back(&self, net: &Net, adam: &mut Adam) -> Result<(), Error> {
        for ((_, var), values) in net.params().iter().zip(&self.params) {
            var.set(&Tensor::from_slice(values, var.shape(), var.device())?)?;
        }
        let tensors = |list: &[Vec<f32>]| -> Result<Vec<Tensor>, Error> {
            net.params().iter().zip(list).map(|((_, var), values)| Ok(Tensor::from_slice(values, var.shape(), var.device())?)).collect()
        };
        let steps = adam.steps();
        adam.restore(tensors(&self.m)?, tensors(&self.v)?, steps)
    }
}

/// Makes `buf` at least `len` long (never shorter).
fn grow(buf: &mut Vec<f32>, len: usize) {
    if buf.len() < len {
        buf.resize(len, 0.0);
    }
}

/// The weight and bias gradients of the layer whose weight is at `s`.
fn pair(grads: &mut [Vec<f32>], s: usize) -> (&mut [f32], &mut [f32]) {
    let (w, b) = grads[s..].split_at_mut(1);
    (&mut w[0], &mut b[0])
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Tensor};

    use super::*;
    use crate::{AdamConfig, Arch, Head, NetConfig, PathLoss, Standardizer};

    fn path_loss(kind: dmp::Kind, points: usize) -> PathLoss {
        let solver = dmp::Solver::new(dmp::Config::default()).unwrap();
        PathLoss::new(&solver.sensitivities(kind, &dmp::path::uniform_grid(points), 2).unwrap(), &Device::Cpu).unwrap()
    }

    /// Deterministic values in `[lo, hi)`.
    fn values(n: usize, seed: usize, lo: f32, hi: f32) -> Vec<f32> {
        (0..n).map(|i| lo + (hi - lo) * (((i * 7919 + seed * 104_729) % 1009) as f32 / 1009.0)).collect()
    }

    fn standardizer(p: usize) -> Standardizer {
        Standardizer { mean: (0..p).map(|a| a as f64 * 0.3 - 4.0).collect(), std: (0..p).map(|a| 0.5 + (a % 7) as f64).collect() }
    }

    fn assert_close(what: &str, ours: &[f32], theirs: &[f32]) {
        let scale = theirs.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(scale > 0.0, "{what}: a zero gradient tests nothing");
        let worst = ours.iter().zip(theirs).fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst <= 2e-4 * scale, "{what}: differs by {worst} (largest {scale})");
    }

    /// The tape's loss gradient, chained through every layer, against candle's autograd on
    /// the same network (candle's own ops for the loss, standardization and global pooling).
    #[test]
    fn gradients_equal_autograd_for_every_architecture() {
        let dev = Device::Cpu;
        for (arch, side) in [(Arch::Imednet, 40), (Arch::Cimednet, 14), (Arch::Vimednet, 47)] {
            let cfg = NetConfig { arch, head: dmp::Kind::ArcLength, input: side, n_basis: 25, dim: 2, segments: 1, code_width: None };
            let net = Net::new(cfg.clone(), 3, &dev).unwrap();
            let adam = Adam::new(net.params().iter().map(|(_, v)| v.clone()).collect(), AdamConfig::default()).unwrap();
            let (b, points, p) = (5, 30, cfg.output().outputs());
            let (images, target) = (values(b * side * side, 1, 0.0, 1.0), values(b * points * 2, 2, 0.0, 40.0));
            let (std, pl) = (standardizer(p), path_loss(dmp::Kind::ArcLength, points));

            let x = Tensor::from_slice(&images, (b, 1, side, side), &dev).unwrap();
            let t = Tensor::from_slice(&target, (b, points * 2), &dev).unwrap();
            let loss = pl.loss(&std.raw(&net.forward(&x).unwrap()).unwrap(), &t).unwrap();
            let grads = loss.backward().unwrap();

            let mut tape = Tape::new(&net, &adam).unwrap();
            tape.input(b, side, side).copy_from_slice(&images);
            let pred = tape.forward().unwrap().to_vec();
            let mut raw = vec![0f32; pred.len()];
            std.raw_rows(&pred, &mut raw);
            let mut g = vec![0f32; pred.len()];
            let value = pl.gradient(&raw, &target, None, b, &mut g).unwrap();
            std.chain_rows(&mut g);
            tape.backward(&g).unwrap();

            let expected = loss.to_scalar::<f32>().unwrap() as f64;
            assert!((value - expected).abs() <= 1e-5 * expected, "{arch:?}: loss {value} against {expected}");
            for ((name, var), ours) in net.params().iter().zip(tape.gradients()) {
                let theirs = grads.get(var.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
                assert_close(&format!("{arch:?} {name}"), ours, &theirs);
            }
        }
    }

    /// Three steps on the tape, written back, against three steps of autograd and
    /// [`Adam::step`] from the same start.
    #[test]
    fn steps_written_back_equal_autograd_steps() {
        let dev = Device::Cpu;
        let cfg = NetConfig { arch: Arch::Vimednet, head: dmp::Kind::ArcLength, input: 24, n_basis: 25, dim: 2, segments: 1, code_width: None };
        let (b, points) = (6, 20);
        let (images, target) = (values(b * 24 * 24, 5, 0.0, 1.0), values(b * points * 2, 6, 0.0, 40.0));
        let pl = path_loss(dmp::Kind::ArcLength, points);
        let x = Tensor::from_slice(&images, (b, 1, 24, 24), &dev).unwrap();
        let t = Tensor::from_slice(&target, (b, points * 2), &dev).unwrap();
        let fresh = || {
            let net = Net::new(cfg.clone(), 9, &dev).unwrap();
            let adam = Adam::new(net.params().iter().map(|(_, v)| v.clone()).collect(), AdamConfig { lr: 1e-2, ..AdamConfig::default() }).unwrap();
            (net, adam)
        };
        let (net_a, mut adam_a) = fresh();
        for _ in 0..3 {
            adam_a.step(&pl.loss(&net_a.forward(&x).unwrap(), &t).unwrap().backward().unwrap()).unwrap();
        }
        let (net_b, mut adam_b) = fresh();
        let mut tape = Tape::new(&net_b, &adam_b).unwrap();
        for _ in 0..3 {
            tape.input(b, 24, 24).copy_from_slice(&images);
            let pred = tape.forward().unwrap().to_vec();
            let mut g = vec![0f32; pred.len()];
            pl.gradient(&pred, &target, None, b, &mut g).unwrap();
            tape.backward(&g).unwrap();
            tape.step(&mut adam_b);
        }
        tape.write_back(&net_b, &mut adam_b).unwrap();
        assert_eq!(adam_b.steps(), 3);
        let moved = net_a.params()[0].1.as_tensor().sub(&Net::new(cfg.clone(), 9, &dev).unwrap().params()[0].1).unwrap().abs().unwrap().max_all().unwrap();
        assert!(moved.to_scalar::<f32>().unwrap() > 1e-3, "the steps must move the weights");
        for (((name, a), (_, bv)), (ma, mb)) in net_a.params().iter().zip(net_b.params()).zip(adam_a.state().0.iter().zip(adam_b.state().0)) {
            let host = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            assert_close(name, &host(bv.as_tensor()), &host(a.as_tensor()));
            assert_close(&format!("Adam m of {name}"), &host(mb), &host(ma));
        }
    }

    /// The segmented loss's gradient on host slices against candle's autograd of
    /// [`PathLoss::segmented_loss`] (softmax cross-entropy and masked slots).
    #[test]
    fn segmented_gradient_equals_autograd() {
        let dev = Device::Cpu;
        let head = Head { layout: dmp::Layout { kind: dmp::Kind::ArcLength, dim: 2, n_basis: 25 }, segments: 3 };
        let (b, points, width) = (4, 15, head.outputs());
        let pl = path_loss(dmp::Kind::ArcLength, points);
        let raw = values(b * width, 7, -3.0, 3.0);
        let paths = values(b * 3 * points * 2, 8, 0.0, 40.0);
        let mask = [0.6, 0.4, 0.0, 1.0, 0.0, 0.0, 0.2, 0.3, 0.5, 0.5, 0.5, 0.0];
        let count = [0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0];
        let var = candle_core::Var::from_slice(&raw, (b, width), &dev).unwrap();
        let tensor = |v: &[f32], cols: usize| Tensor::from_slice(v, (b, cols), &dev).unwrap();
        let loss = pl.segmented_loss(head, var.as_tensor(), &tensor(&paths, 3 * points * 2), &tensor(&mask, 3), &tensor(&count, 3)).unwrap();
        let theirs = loss.backward().unwrap().get(var.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let mut ours = vec![0f32; raw.len()];
        let value = pl.segmented_gradient(head, &raw, &paths, &mask, &count, &mut ours).unwrap();
        let expected = loss.to_scalar::<f32>().unwrap() as f64;
        assert!((value - expected).abs() <= 1e-5 * expected, "loss {value} against {expected}");
        assert_close("segmented", &ours, &theirs);
        // The count logits' part alone: softmax minus the one-hot count, over the batch.
        let logits = &ours[3 * 56..width];
        assert!((logits.iter().sum::<f32>()).abs() < 1e-6, "softmax − one-hot sums to zero per row");
    }
}
