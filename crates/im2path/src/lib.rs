//! im2path as a library: one image of handwriting → strokes in writing order, each one or
//! more AL-DMP segments with the pen lifted between strokes → a robot trajectory.
//!
//! This crate is the one implementation of that pipeline: `cargo xtask predict`, the demo,
//! the evaluations and the Python module all call it, so they give the same answer for the
//! same image. It owns
//! - [`Predictor`]: a model folder (shipped or a training run) loaded once; [`Predictor::read`]
//!   finds every digit (`locate`, `nets::trace_every`) in reading order and labels each;
//!   [`Predictor::predict`] the single most digit-like one (`nets::trace`); each is run through
//!   the network, snapped onto the ink and split into strokes at its pen lifts
//!   ([`nets::Head::strokes`]);
//! - [`Prediction::trajectory`], [`Reading::trajectory`]: every segment on its own quintic,
//!   composed on a writing plane with pen-up moves between strokes and digits (`robot`);
//! - [`PathDocument`]: `NAME.path.json`, the typed, versioned artifact users keep;
//! - [`ModelCard`]: a model folder's `model.json`, typed and versioned;
//! - [`load_image`]: the one image decoder (PNG, JPEG; bounded in memory).
//!
//! It does not own the math (`dmp`), the networks (`nets`), finding ink (`locate`) or the
//! robot's schedules (`robot`); it knows nothing of command-line flags.
//!
//! ```no_run
//! use im2path::{Predictor, ReadOptions, TrajectoryOptions};
//!
//! let predictor = Predictor::load(None)?; // the shipped default model
//! let image = im2path::load_image(std::path::Path::new("photo.jpg"))?;
//! let reading = predictor.read_loaded(&image, &ReadOptions::default())?; // every digit, in reading order
//! println!("read {:?}: {} digit(s), the first in {} stroke(s)", reading.text(0.6), reading.digits.len(), reading.digits[0].strokes.len());
//! let (trajectory, _shortest) = reading.trajectory(&TrajectoryOptions::default())?; // pen up between strokes and digits
//! println!("{} samples over {:.2} s", trajectory.len(), trajectory.duration());
//! # Ok::<(), im2path::Error>(())
//! ```
#![deny(missing_docs)]

mod card;
mod document;
mod error;
mod image_io;
mod predictor;
mod trajectory;

pub use card::{Check, MODEL_CARD_FILE, MODEL_CARD_FORMAT, MODEL_CARD_VERSION, MemberRecord, ModelCard, PartRecord, TestSplit, TrainingData};
pub use document::{DigitDoc, PATH_DOCUMENT_VERSION, PathDocument, StrokeDoc};
pub use error::Error;
pub use image_io::{Loaded, MAX_DECODE_PIXELS, MAX_FILE_BYTES, load_image, load_image_within};
pub use predictor::{
    DEFAULT_MODEL, MIN_LABEL_PROBABILITY, MIN_SEARCH_PIXELS, PredictOptions, Prediction, Predictor, ReadOptions, Reading, SEARCH_PIXELS, Stroke,
    default_model_dir,
};
pub use trajectory::TrajectoryOptions;
