//! grainsweep: simulation campaigns of a disk intruder dragged through a 2D
//! granular layer.
//!
//! - [`engine`]: the discrete-element engine (docs/model.md), one simulation at a time.
//! - [`report`]: tables, sensitivity maps and plots of a campaign, from the store.
//! - [`stability_map`]: the largest stable time step by law, e and μ, against its estimate.
//! - [`commands`]: the command-line subcommands, one file each, wired to the engine, store and report.
//! - [`domain`]: job states, campaign roles and coefficient names, typed.
//! - [`fault`]: faults on purpose for the resumption tests (`GRAINSWEEP_FAULT`).
//! - [`cluster`]: SLURM job arrays of a campaign's shards, one database each.

pub mod accuracy;
pub mod bench;
pub mod campaign;
pub mod cli;
pub mod cluster;
pub mod commands;
pub mod domain;
pub mod engine;
pub mod fault;
pub mod human;
pub mod report;
pub mod stability_map;
pub mod store;
