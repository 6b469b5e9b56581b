//! The errors of the engine.

use super::integrator::Instability;

/// Errors of the engine.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The settings are inconsistent; every problem is listed.
    #[error("invalid simulation settings:\n  - {}", .0.join("\n  - "))]
    InvalidConfig(Vec<String>),
    /// The run became unstable; see [`Instability`].
    #[error("{0}")]
    Unstable(Box<Instability>),
    /// The packing could not be built, read or written.
    #[error("packing: {0}")]
    Packing(String),
    /// A checkpoint could not be restored (damaged, or of another run).
    #[error("checkpoint: {0}")]
    Checkpoint(String),
}
