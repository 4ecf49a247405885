//! The bench's FLOP count of a training step (`experiments::bench::speed::multiply_adds`),
//! against the layer sizes multiplied out by hand.

use experiments::bench::speed::{loss_params, multiply_adds};
use nets::{Arch, Layer};

#[test]
fn multiply_adds_are_the_layer_sizes_products() {
    // IMEDNet at 40 px, by hand from its layer sizes (the paper's 1600-1500-1300-1000-600-200-20-35, then the 56 AL-DMP
    // parameters): 12.75 MFLOP forward, and 20.7 backward without the first layer's input gradient.
    let sizes = [1600, 1500, 1300, 1000, 600, 200, 20, 35, loss_params()];
    let forward: usize = sizes.windows(2).map(|p| p[0] * p[1]).sum();
    let [f, b] = multiply_adds(&nets::table(Arch::Imednet, 40, loss_params(), None), 40);
    assert_eq!(f, forward as f64);
    assert_eq!(b, (2 * forward - 1600 * 1500) as f64);
    assert!((2.0 * f / 1e6 - 12.75).abs() < 0.01, "{}", 2.0 * f / 1e6);
    // A convolution's output shrinks by k − 1 − 2·pad; pooling halves it; flatten hands C·H·W on.
    let layers = [
        Layer::Conv { cin: 1, cout: 10, k: 5, pad: 0 },
        Layer::MaxPool2,
        Layer::Conv { cin: 10, cout: 20, k: 3, pad: 1 },
        Layer::Flatten,
        Layer::Linear { fin: 20 * 18 * 18, fout: 7 },
    ];
    let (c1, c2, l) = (10 * 25 * 36 * 36, 10 * 20 * 9 * 18 * 18, 20 * 18 * 18 * 7);
    assert_eq!(multiply_adds(&layers, 40), [(c1 + c2 + l) as f64, (c1 + 2 * c2 + 2 * l) as f64]);
}
