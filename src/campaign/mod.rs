//! Campaigns: a JSON spec expanded into jobs that run in parallel, survive
//! interruptions and write their results to the store.

pub mod auto;
pub mod cores;
pub mod expand;
pub mod progress;
pub mod runner;
pub mod shard;
pub mod spec;
