//! Integration tests: one binary, one module per area.

mod active;
mod campaign;
mod checkpoint;
mod cli;
mod common;
mod contact_law;
mod edge_cases;
mod network;
mod packing;
mod physics;
mod report;
mod scaling;
mod stability;
