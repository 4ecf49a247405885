//! The layer tables of IMEDNet, CIMEDNet and VIMEDNet: the one place their sizes live.
//!
//! Sizes of the original implementation (docs/nets.md, tanh hidden layers, linear
//! output, Xavier-uniform weights):
//! - IMEDNet: fully connected 1600-1500-1300-1000-600-200-**20**-35-P.
//! - CIMEDNet: conv 1→10 (5×5), conv 10→20 (5×5), flatten (20·32·32 = 20480 at 40×40),
//!   FC 600-200-**20**-35-P. The original pre-trained the convolutions on MNIST and froze
//!   them, with no nonlinearity between them; we train end to end with tanh after each.
//! - VIMEDNet: CIMEDNet's two convolutions, two more conv + max-pool stages, global max
//!   pooling to a bottleneck of **35**, and a decoder one layer deeper than CIMEDNet's
//!   (35-200-35-P against 20-35-P). Our choice for speed (the paper leaves it open; the
//!   issue asks that a full 80×80 training fit in about an hour on 2 cores): a 2×2 max pool
//!   also follows each of CIMEDNet's convolutions, and the two extra convolutions are 3×3
//!   with padding 1 (20→35, 35→35). Any input of at least 20×20 works.
//!
//! P = 56 for an AL-DMP head and 54 for a time-DMP head (N = 25, d = 2).
//!
//! A *code width* W ([`crate::NetConfig::code_width`]) widens the narrow decoder layers after
//! the 200-wide one, the paper's bottleneck: IMEDNet's and CIMEDNet's 200-20-35-P become
//! 200-W-W-P, VIMEDNet's 35-200-35-P becomes 35-200-W-P. Nothing before them changes, so the
//! cost of a step barely moves (`docs/results/recipe.md` measures what it buys).

use serde::{Deserialize, Serialize};

/// Which network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arch {
    /// Fully connected (fixed 40×40 input).
    Imednet,
    /// Convolutional encoder + FC decoder (input size fixed at construction).
    Cimednet,
    /// Convolutions + global max pooling (any input ≥ 20×20).
    Vimednet,
}

impl Arch {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Arch::Imednet => "imednet",
            Arch::Cimednet => "cimednet",
            Arch::Vimednet => "vimednet",
        }
    }

    /// Parses [`Arch::name`].
    pub fn from_name(s: &str) -> Option<Arch> {
        [Arch::Imednet, Arch::Cimednet, Arch::Vimednet].into_iter().find(|a| a.name() == s)
    }

    /// Smallest input side the network accepts.
    pub fn min_input(self) -> usize {
        match self {
            Arch::Imednet | Arch::Cimednet => 9,
            Arch::Vimednet => 20,
        }
    }
}

/// One layer of a table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Layer {
    /// Convolution `in → out` channels, `k × k`, zero padding, stride 1.
    Conv {
        /// Input channels.
        cin: usize,
        /// Output channels.
        cout: usize,
        /// Kernel size.
        k: usize,
        /// Zero padding.
        pad: usize,
    },
    /// 2×2 max pooling, stride 2.
    MaxPool2,
    /// Maximum over the spatial dimensions.
    GlobalMaxPool,
    /// `(B, C, H, W)` → `(B, C·H·W)`.
    Flatten,
    /// Fully connected `in → out`.
    Linear {
        /// Inputs.
        fin: usize,
        /// Outputs.
        fout: usize,
    },
    /// Elementwise tanh.
    Tanh,
}

/// The layer table of `arch` for square inputs of side `input` and `outputs` parameters;
/// `code_width` widens the decoder's narrow layers (the module doc), `None` keeps the paper's.
pub fn table(arch: Arch, input: usize, outputs: usize, code_width: Option<usize>) -> Vec<Layer> {
    use Layer::*;
    let fc = |sizes: &[usize]| -> Vec<Layer> {
        let mut v = Vec::new();
        for (i, w) in sizes.windows(2).enumerate() {
            v.push(Linear { fin: w[0], fout: w[1] });
            if i + 2 < sizes.len() {
                v.push(Tanh);
            }
        }
        v
    };
    // IMEDNet's and CIMEDNet's code layers after the 200-wide one: the paper's 20-35, or W-W.
    let (a, b) = code_width.map_or((20, 35), |w| (w, w));
    match arch {
        Arch::Imednet => {
            let mut v = vec![Flatten];
            v.extend(fc(&[input * input, 1500, 1300, 1000, 600, 200, a, b, outputs]));
            v
        }
        Arch::Cimednet => {
            let side = input - 8;
            let mut v = vec![Conv { cin: 1, cout: 10, k: 5, pad: 0 }, Tanh, Conv { cin: 10, cout: 20, k: 5, pad: 0 }, Tanh, Flatten];
            v.extend(fc(&[20 * side * side, 600, 200, a, b, outputs]));
            v
        }
        Arch::Vimednet => {
            // Pooling before tanh is the same function as after it (tanh is increasing, so
            // max∘tanh = tanh∘max) and applies tanh to a quarter of the values.
            let mut v = vec![
                Conv { cin: 1, cout: 10, k: 5, pad: 0 },
                MaxPool2,
                Tanh,
                Conv { cin: 10, cout: 20, k: 5, pad: 0 },
                MaxPool2,
                Tanh,
                Conv { cin: 20, cout: 35, k: 3, pad: 1 },
                MaxPool2,
                Tanh,
                Conv { cin: 35, cout: 35, k: 3, pad: 1 },
                GlobalMaxPool,
                Tanh,
            ];
            v.extend(fc(&[35, 200, code_width.unwrap_or(35), outputs]));
            v
        }
    }
}

/// The layer table of the digit verifier ([`crate::Verifier`]) for `n × n` crops: two
/// convolutions with pooling, then a small fully connected classifier to one logit. Unlike
/// VIMEDNet it keeps where things are in the crop (no global pooling): a digit the locator
/// framed fills the crop's middle, clutter does not.
pub fn verifier_table(n: usize) -> Vec<Layer> {
    classifier_table(n, 8, 1)
}

/// The layer table of the digit reader ([`crate::Reader`]) for `n × n` crops: the verifier's
/// shape, twice as wide, to ten logits (one per digit).
pub fn reader_table(n: usize) -> Vec<Layer> {
    classifier_table(n, 16, 10)
}

/// Two 5 × 5 convolutions of `width` and `2 width` channels, each pooled and squashed, then a
/// hidden layer of `4 width` to `outputs` logits.
fn classifier_table(n: usize, width: usize, outputs: usize) -> Vec<Layer> {
    use Layer::*;
    let side = ((n - 4) / 2 - 4) / 2;
    vec![
        Conv { cin: 1, cout: width, k: 5, pad: 0 },
        MaxPool2,
        Tanh,
        Conv { cin: width, cout: 2 * width, k: 5, pad: 0 },
        MaxPool2,
        Tanh,
        Flatten,
        Linear { fin: 2 * width * side * side, fout: 4 * width },
        Tanh,
        Linear { fin: 4 * width, fout: outputs },
    ]
}

/// Parameter count of a table (weights and biases).
pub fn parameter_count(layers: &[Layer]) -> usize {
    layers
        .iter()
        .map(|l| match *l {
            Layer::Conv { cin, cout, k, .. } => cout * cin * k * k + cout,
            Layer::Linear { fin, fout } => fin * fout + fout,
            _ => 0,
        })
        .sum()
}
