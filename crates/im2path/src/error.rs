//! What can go wrong, in the library's own terms (no command-line flags).

use std::path::PathBuf;

/// An error of the pipeline, with its source kept.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An image file is unreadable, not PNG/JPEG, empty or too large.
    #[error("{}: {message}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
        /// The decoder's or the file system's error, where there is one.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// A model folder could not be loaded.
    #[error("loading the model {}: {source}", path.display())]
    Model {
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: nets::Error,
    },
    /// The network or the search for the digit failed on an image.
    #[error(transparent)]
    Trace(#[from] nets::Error),
    /// A primitive could not be built or integrated.
    #[error(transparent)]
    Dmp(#[from] dmp::Error),
    /// The robot trajectory could not be built.
    #[error(transparent)]
    Robot(#[from] robot::Error),
    /// An option is out of range.
    #[error("{0}")]
    Options(String),
    /// A model card (`model.json`) is unreadable or not one this version reads.
    #[error("{}: {message}", path.display())]
    Card {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}
