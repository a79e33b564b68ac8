//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong loading or running the estimator.
#[derive(Debug, thiserror::Error)]
pub enum StableNormalError {
    /// A model folder, a component folder or a file in it is missing or
    /// unreadable.
    #[error("{}: {what}", path.display())]
    Folder {
        /// The path that is missing or unreadable.
        path: PathBuf,
        /// What was expected there.
        what: String,
    },
    /// A component's `config.json` asks for something this port does not
    /// implement, or cannot be parsed.
    #[error("{}: {what}", path.display())]
    Config {
        /// The config file.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
    },
    /// The weights do not fit the model: a missing tensor, a wrong shape, a
    /// truncated or malformed safetensors file (the message names the file
    /// and the tensor).
    #[error("{0}")]
    Weights(String),
    /// Bad input: an empty image, a tensor of the wrong shape, NaN pixels.
    #[error("{0}")]
    Input(String),
    /// An error from candle while running the model.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
}
