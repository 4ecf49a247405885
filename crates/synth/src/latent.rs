//! The generator's random numbers behind an s-MNIST digit's path, and the path made again
//! from them.
//!
//! A digit's shape (lengths, radii and angles, `digits.rs`) and then its affine jitter
//! (`geometry.rs`) are drawn as uniform numbers in [0, 1), a fixed count per digit, from the
//! sample's own stream. Those numbers are the digit's latent: replaying them makes the same
//! path bit for bit, and changing them moves through the paths the generator could have drawn
//! with the same (uniform) probability. `cargo xtask reproduce --floor --floor-prior generator`
//! walks them to measure how well any predictor can do on Table I's images.

use std::convert::Infallible;

use rand::{SeedableRng, TryRng};

use crate::geometry::{Affine, DigitPath, Jitter, digit_path};
use crate::{Error, digits};

/// Uniforms in [0, 1) from `next_u64` as `rand` makes them: the top 53 bits times 2⁻⁵³.
const SCALE: f64 = 1.0 / (1u64 << 53) as f64;

/// A digit's random draws from `rng`: the shape's, then the jitter's, in the order the golden
/// hashes pin. The one place that order lives; [`draw`] and the latent functions use it.
fn shape(digit: u8, jitter: &Jitter, rng: &mut impl rand::Rng) -> (digits::Layout, Affine) {
    let layout = digits::layout(digit, rng);
    (layout, Affine::random(rng, jitter))
}

/// A digit's path from `rng` ([`shape`], then the pixel path); [`crate::sample`] uses it.
pub(crate) fn draw(digit: u8, jitter: &Jitter, rng: &mut impl rand::Rng) -> DigitPath {
    let (layout, affine) = shape(digit, jitter, rng);
    digit_path(&layout, &affine)
}

/// Records the words a generator stream gives out.
struct Recording<R> {
    inner: R,
    words: Vec<u64>,
}

impl<R: rand::Rng> TryRng for Recording<R> {
    type Error = Infallible;
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        // Nothing in the digit's drawing asks for 32 bits; a word keeps the replay exact.
        Ok(self.try_next_u64()? as u32)
    }
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        let w = self.inner.next_u64();
        self.words.push(w);
        Ok(w)
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        rand::rand_core::utils::fill_bytes_via_next_word(dst, || self.try_next_u64())
    }
}

/// Gives out the words of a latent; past its end, zeros, and `overrun` is set.
struct Replay<'a> {
    words: std::slice::Iter<'a, u64>,
    overrun: bool,
}

impl TryRng for Replay<'_> {
    type Error = Infallible;
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.try_next_u64()? as u32)
    }
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(self.words.next().copied().unwrap_or_else(|| {
            self.overrun = true;
            0
        }))
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        rand::rand_core::utils::fill_bytes_via_next_word(dst, || self.try_next_u64())
    }
}

fn check_digit(digit: u8) -> Result<(), Error> {
    if digit > 9 {
        return Err(Error::Options(format!("digit {digit} is not 0–9")));
    }
    Ok(())
}

/// How many uniforms make one `digit` (its shape's and its jitter's).
pub fn smnist_latent_len(digit: u8) -> Result<usize, Error> {
    check_digit(digit)?;
    let mut rng = Recording { inner: rand_chacha::ChaCha8Rng::seed_from_u64(0), words: Vec::new() };
    shape(digit, &Jitter::PAPER, &mut rng);
    Ok(rng.words.len())
}

/// The latent of sample `index` of an s-MNIST dataset made with `seed` (its manifest's), whose
/// digit is `digit`: the uniforms its path was drawn from, in [0, 1).
pub fn smnist_latent(seed: u64, index: usize, digit: u8) -> Result<Vec<f64>, Error> {
    check_digit(digit)?;
    let mut rng = Recording { inner: crate::sample::rng_for(seed, 1, index as u64), words: Vec::new() };
    shape(digit, &Jitter::PAPER, &mut rng);
    Ok(rng.words.iter().map(|&w| (w >> 11) as f64 * SCALE).collect())
}

/// The path s-MNIST draws for `digit` from `latent` (as [`smnist_latent`] gives it). Each
/// number is used to 2⁻⁵³, as the generator's own draws are; one outside [0, 1) or a count
/// other than [`smnist_latent_len`] is an error.
pub fn smnist_path(digit: u8, latent: &[f64]) -> Result<DigitPath, Error> {
    check_digit(digit)?;
    if let Some(u) = latent.iter().find(|u| !(0.0..1.0).contains(*u)) {
        return Err(Error::Options(format!("latent number {u} is outside [0, 1)")));
    }
    let words: Vec<u64> = latent.iter().map(|&u| ((u / SCALE) as u64) << 11).collect();
    let mut rng = Replay { words: words.iter(), overrun: false };
    // The draws alone are cheap; the count is checked before the pixel path is made.
    let (layout, affine) = shape(digit, &Jitter::PAPER, &mut rng);
    if rng.overrun || rng.words.len() != 0 {
        let want = smnist_latent_len(digit)?;
        return Err(Error::Options(format!("digit {digit} is drawn from {want} numbers, not {}", latent.len())));
    }
    Ok(digit_path(&layout, &affine))
}
