//! grainsweep: simulation campaigns of a disk intruder dragged through a 2D
//! granular layer.
//!
//! - [`engine`]: the discrete-element engine (MODEL.md), one simulation at a time.
//! - [`app`]: the command-line subcommands wired to the engine.

pub mod app;
pub mod bench;
pub mod campaign;
pub mod cli;
pub mod engine;
pub mod store;
