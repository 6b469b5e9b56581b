//! Integration tests: one binary, one module per area.

mod accuracy;
mod active;
mod campaign;
mod checkpoint;
mod cli;
mod cluster;
mod common;
mod contact_law;
mod edge_cases;
mod everyday;
mod network;
mod packing;
mod physics;
mod report;
mod scaling;
mod short_list;
mod stability;
mod variants;
