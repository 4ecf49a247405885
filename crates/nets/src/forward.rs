//! The layer tables' forward pass on plain slices: one layer at a time ([`layer`]), what the
//! training [`crate::Tape`] runs, and a whole stack for inference ([`infer`]), what
//! [`crate::Net::infer`], the verifier and the reader run.
//!
//! Why inference does not go through the candle ops: at batch 1 on small images most of a
//! pass was not arithmetic. Each op allocated its output afresh and each of its parallel
//! loops was handed from the calling thread to the pool and back. For VIMEDNet at 60 px,
//! batch 1, on 2 threads, the candle ops took 0.15 ms and this pass, run on the pool with
//! its two buffers kept, 0.10 ms. The arithmetic is the same kernels in the same order,
//! so the outputs are the same bits (tested against the candle ops).

use std::sync::Mutex;

use candle_core::{Storage, Tensor, Var};

use crate::conv::{self, Geometry};
use crate::layers::Layer;
use crate::{Error, activation, linear};

/// For each layer of `layers`, the index of its weight among the stack's parameters (its bias
/// follows), in table order: `None` for a layer without parameters.
pub(crate) fn param_slots(layers: &[Layer]) -> Vec<Option<usize>> {
    let mut next = 0;
    layers
        .iter()
        .map(|layer| {
            matches!(layer, Layer::Conv { .. } | Layer::Linear { .. }).then(|| {
                next += 2;
                next - 2
            })
        })
        .collect()
}

/// Layer `i`'s output size `(B, C, H, W)` for an input of `dims`, with its convolution's
/// geometry where it is one.
pub(crate) fn output(i: usize, layer: Layer, dims: [usize; 4]) -> Result<([usize; 4], Option<Geometry>), Error> {
    let [b, c, h, w] = dims;
    Ok(match layer {
        Layer::Conv { cin, cout, k, pad } => {
            let g = Geometry::new(&dims, &[cout, cin, k, k], pad)?;
            ([b, cout, g.ho, g.wo], Some(g))
        }
        Layer::MaxPool2 => ([b, c, h / 2, w / 2], None),
        Layer::GlobalMaxPool => ([b, c, 1, 1], None),
        Layer::Flatten => ([b, c * h * w, 1, 1], None),
        Layer::Linear { fin, fout } if fin == c * h * w => ([b, fout, 1, 1], None),
        Layer::Linear { fin, .. } => return Err(Error::Input(format!("layer {i} takes {fin} inputs, got {}", c * h * w))),
        Layer::Tanh => (dims, None),
    })
}

/// Runs `layer` on `x` (of size `dims`) into `y`, sized to its output; `params` are its
/// weight and bias where it has them. A global max pool records each plane's winning cell
/// (the first maximum, as the pooling ops pick ties) in `cells` where given. `Flatten` does
/// nothing: its output is its input.
pub(crate) fn layer(
    layer: Layer,
    dims: [usize; 4],
    geometry: Option<Geometry>,
    params: Option<(&[f32], &[f32])>,
    x: &[f32],
    y: &mut [f32],
    cells: Option<&mut Vec<usize>>,
) -> Result<(), Error> {
    let [b, c, h, w] = dims;
    let missing = || Error::Config(format!("a {layer:?} layer without its parameters"));
    match layer {
        Layer::Conv { .. } => {
            let ((wt, bias), g) = (params.ok_or_else(missing)?, geometry.ok_or_else(missing)?);
            conv::forward(&g, x, wt, bias, y)?;
        }
        Layer::MaxPool2 => conv::pool_forward((h, w), x, y),
        Layer::GlobalMaxPool => match cells {
            Some(cells) => {
                cells.resize(b * c, 0);
                for (((best, value), y), cell) in conv::plane_maxima(x, h * w).zip(y.iter_mut()).zip(cells.iter_mut()) {
                    (*y, *cell) = (value, best);
                }
            }
            None => conv::plane_maxima(x, h * w).zip(y.iter_mut()).for_each(|((_, value), y)| *y = value),
        },
        Layer::Flatten => {}
        Layer::Linear { fin, fout } => {
            let (wt, bias) = params.ok_or_else(missing)?;
            linear::forward((b, fin, fout), x, wt, bias, y)?;
        }
        Layer::Tanh => activation::tanh_into(x, y),
    }
    Ok(())
}

/// The two activation buffers an inference pass alternates between, kept from pass to pass.
#[derive(Default)]
pub(crate) struct Buffers(Mutex<(Vec<f32>, Vec<f32>)>);

/// The output `(B, outputs)` of `layers` with `params` (each layer's weight and bias in table
/// order, as [`crate::model`]'s stack holds them) on CPU images `x` `(B, 1, H, W)`, detached.
/// It runs on the rayon pool, so the layers' parallel loops start there, and reuses
/// `buffers` where no other pass holds them.
pub(crate) fn infer(layers: &[Layer], params: &[(String, Var)], buffers: &Buffers, x: &Tensor) -> Result<Tensor, Error> {
    let &[b, 1, h, w] = x.dims() else {
        return Err(Error::Input(format!("expected images of shape (B, 1, H, W), got {:?}", x.dims())));
    };
    let x = x.contiguous()?;
    // The parameters' and the input's own storage, read in place: the guards hold it for the
    // pass.
    let tensors: Vec<(&str, &Tensor)> = params.iter().map(|(name, v)| (name.as_str(), v.as_tensor())).chain([("the input", &x)]).collect();
    let guards: Vec<_> = tensors.iter().map(|(_, t)| t.storage_and_layout()).collect();
    let mut host = Vec::with_capacity(guards.len());
    for (guard, (name, _)) in guards.iter().zip(&tensors) {
        let Storage::Cpu(s) = &*guard.0 else { return Err(Error::Config(format!("{name} is not on the CPU"))) };
        host.push(crate::cpu::slice("inference", s, guard.1)?);
    }
    let input = host.pop().expect("the input was pushed last");
    let mut fresh = Default::default();
    let mut held = buffers.0.try_lock();
    let (a, z) = match held.as_deref_mut() {
        Ok(kept) => (&mut kept.0, &mut kept.1),
        Err(_) => (&mut fresh, &mut Vec::new()),
    };
    let dims = rayon::scope(|_| run(layers, &host, input, [b, 1, h, w], a, z))?;
    Ok(Tensor::from_slice(&a[..dims.iter().product()], (b, dims[1] * dims[2] * dims[3]), &candle_core::Device::Cpu)?)
}

/// Runs every layer, the first that computes on `input`, each next one on the one before,
/// each output written into `z` and swapped into `a`: the last output is left in `a`; its
/// size is returned. A convolution followed by a 2×2 max pool runs as one
/// ([`conv::forward_pooled`], the same bits): its full output is never written.
fn run(layers: &[Layer], host: &[&[f32]], input: &[f32], mut dims: [usize; 4], a: &mut Vec<f32>, z: &mut Vec<f32>) -> Result<[usize; 4], Error> {
    let mut computed = false;
    let slots = param_slots(layers);
    let mut i = 0;
    while i < layers.len() {
        let (l, slot) = (layers[i], slots[i]);
        let (mut out, g) = output(i, l, dims)?;
        let pooled = matches!(l, Layer::Conv { .. }) && layers.get(i + 1) == Some(&Layer::MaxPool2);
        if pooled {
            out = output(i + 1, Layer::MaxPool2, out)?.0;
        }
        if l != Layer::Flatten {
            z.resize(out.iter().product(), 0.0);
            let x = if computed { &a[..] } else { input };
            match (pooled, g, slot) {
                (true, Some(g), Some(s)) => conv::forward_pooled(&g, x, host[s], host[s + 1], z)?,
                (true, ..) => return Err(Error::Config(format!("layer {i}, a convolution, without its parameters"))),
                (false, ..) => layer(l, dims, g, slot.map(|s| (host[s], host[s + 1])), x, z, None)?,
            }
            std::mem::swap(a, z);
            computed = true;
        }
        dims = out;
        i += if pooled { 2 } else { 1 };
    }
    if !computed {
        // A table of nothing but `Flatten`: its output is its input.
        a.clear();
        a.extend_from_slice(input);
    }
    Ok(dims)
}
