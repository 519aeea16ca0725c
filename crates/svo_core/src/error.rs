//! One error type for the crate. Each variant maps to one Python exception class.

use std::path::PathBuf;

/// Everything that can go wrong in svo, with a message that says what to change.
#[derive(Debug, thiserror::Error)]
pub enum SvoError {
    /// The mesh cannot be voxelized as given (non-finite vertices, bad indices, no triangles).
    #[error("{0}")]
    InvalidMesh(String),
    /// An argument is out of range (resolution, grid, mode).
    #[error("{0}")]
    InvalidArgument(String),
    /// No usable GPU adapter, or the adapter lacks a feature or limit svo needs.
    #[error("{0}")]
    Device(String),
    /// The work does not fit in device memory or in one of its binding limits.
    #[error("{0}")]
    OutOfMemory(String),
    /// A GPU validation or internal error reported by wgpu.
    #[error("GPU error: {0}")]
    Gpu(String),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    /// A file was read but its contents are malformed.
    #[error("{0}")]
    Format(String),
}

pub type Result<T> = std::result::Result<T, SvoError>;

impl SvoError {
    pub fn io(path: impl Into<PathBuf>, err: impl std::fmt::Display) -> Self {
        SvoError::Io {
            path: path.into(),
            message: err.to_string(),
        }
    }
}
