//! One error type for the whole engine. Every failure a user can cause (bad scene,
//! bad volume, no adapter) becomes a variant with a one-line message; nothing panics.

use std::path::PathBuf;

/// Errors of voxframe. `Display` is always one line, fit for a CLI.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scene file is malformed or has a bad value; `key` is the dotted path.
    #[error("{file}:{line}: {key}: {msg}")]
    Scene {
        file: String,
        line: usize,
        key: String,
        msg: String,
    },
    /// A volume (voxel map, MetaImage, mesh) is unusable.
    #[error("volume: {0}")]
    Volume(String),
    /// A file could not be read or written.
    #[error("{}: {msg}", path.display())]
    Io { path: PathBuf, msg: String },
    /// No usable GPU adapter, or a device/pipeline failure.
    #[error("gpu: {0}")]
    Gpu(String),
    /// A model or solver input is invalid (frames outside material, ...).
    #[error("model: {0}")]
    Model(String),
}

impl Error {
    pub fn io(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        Error::Io {
            path: path.into(),
            msg: e.to_string().lines().next().unwrap_or("").to_string(),
        }
    }
}

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
