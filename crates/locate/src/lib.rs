//! Finding a digit in an image and cutting the square crop a network reads.
//!
//! This crate owns the image side of "where is the digit, and how big": the polarity of an
//! image (dark ink on light paper or light strokes on dark), the ink evidence under uneven
//! lighting, the digit's bounding box among clutter ([`find`]), and the square [`Crop`] that
//! maps between input-image pixels and the `n × n` grid a network reads ([`Crop::sample`],
//! [`Crop::to_image`]). `synth` cuts its `handwriting` training images with the same
//! [`Crop`], so a network sees at training time exactly what it sees at prediction time.
//!
//! It does not own networks, paths, DMPs or files: images are [`Gray`] buffers of `f32`.
//!
//! Coordinates, everywhere: x right, y down, origin at the top-left corner of the top-left
//! pixel, so the centre of pixel (i, j) is (i + 0.5, j + 0.5) — the convention of `synth`.
//!
//! ```
//! use locate::{Crop, Gray, LocateOptions, find};
//!
//! // A 3-px-wide bright ring of radius 12 centred at (70, 40) in a 120 × 90 dark image.
//! let mut img = Gray::new(120, 90, 0.1);
//! for y in 0..90 {
//!     for x in 0..120 {
//!         let r = ((x as f64 + 0.5 - 70.0).hypot(y as f64 + 0.5 - 40.0) - 12.0).abs();
//!         if r < 1.5 { img.set(x, y, 0.9); }
//!     }
//! }
//! let found = find(&img, &LocateOptions::default())?;
//! let [x0, y0, x1, y1] = found.bbox;
//! assert!((x0 - 56.5).abs() < 1.0 && (x1 - 83.5).abs() < 1.0 && (y0 - 26.5).abs() < 1.0 && (y1 - 53.5).abs() < 1.0);
//! let crop = Crop::around(&found);
//! // The crop's centre is the ring's centre; its 40 × 40 grid maps back onto the image.
//! let c = crop.to_image([20.0, 20.0], 40);
//! assert!((c[0] - 70.0).abs() < 0.5 && (c[1] - 40.0).abs() < 0.5);
//! # Ok::<(), locate::Error>(())
//! ```

#![deny(missing_docs)]

mod crop;
mod find;
mod gray;
mod order;
mod skeleton;

pub use crop::{Crop, DIGIT_FILL};
pub use find::{Found, Grouping, LocateOptions, MAX_BACKGROUND_RADIUS, dark_ink, find, find_all, find_all_gaps};
pub use gray::{Gray, area_average};
pub use order::reading_order;
pub use skeleton::skeleton;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Nothing in the image stands out from its surroundings.
    #[error("no ink found: nothing stands out from its surroundings by more than {min_contrast} (is the image blank?)")]
    NoInk {
        /// The contrast the strongest ink had to reach.
        min_contrast: f32,
    },
    /// An image of zero width or height, or a buffer of the wrong length.
    #[error("bad image: {0}")]
    BadImage(String),
}
