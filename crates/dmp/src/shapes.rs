//! Built-in smooth example curves in digit-patch pixel coordinates (40×40, y down), for
//! the docs, the tests and `cargo xtask demo`; not a dataset generator (that is `synth`).

use std::f64::consts::PI;

use nalgebra::DMatrix;

use crate::path;

/// A named example curve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// An ellipse written like a zero: from the top, counter-clockwise on screen.
    Zero,
    /// A figure eight (Gerono lemniscate) crossing itself at the patch centre.
    Eight,
    /// An open spiral that curls into a loop at the bottom, like a six.
    Six,
}

impl Shape {
    /// All shapes, in a fixed order.
    pub const ALL: [Shape; 3] = [Shape::Zero, Shape::Eight, Shape::Six];

    /// A short lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Zero => "zero",
            Shape::Eight => "eight",
            Shape::Six => "six",
        }
    }

    /// The curve at parameter `t ∈ [0, 1]`.
    pub fn at(self, t: f64) -> [f64; 2] {
        match self {
            Shape::Zero => {
                let a = 2.0 * PI * t;
                [20.0 - 8.0 * a.sin(), 20.0 - 14.0 * a.cos()]
            }
            Shape::Eight => {
                let a = 2.0 * PI * t;
                [20.0 + 7.0 * (2.0 * a).sin(), 20.0 - 13.0 * a.cos()]
            }
            Shape::Six => {
                // A spiral whose radius shrinks fast: on the y-down screen the pen starts
                // upper right, sweeps down the left side and closes a small loop at the bottom.
                let a = (-70.0 - 380.0 * t).to_radians();
                let r = 7.0 + 11.0 * (1.0 - t) * (1.0 - t);
                [20.0 + 0.7 * r * a.cos(), 28.0 + r * a.sin()]
            }
        }
    }

    /// The curve sampled at equal arc-length steps of about `step` px, both ends included.
    pub fn sample(self, step: f64) -> DMatrix<f64> {
        const DENSE: usize = 20_000;
        let dense: Vec<[f64; 2]> = (0..=DENSE).map(|i| self.at(i as f64 / DENSE as f64)).collect();
        path::resample_step(&path::points_from_rows(&dense), step).expect("built-in shapes are finite and non-degenerate")
    }
}
