//! The subcommands, one file each, wired to the campaign, the engine, the
//! store and the report; errors get their context here, and the exit code
//! is chosen from them.

mod bench;
mod check;
mod common;
mod forget;
mod merge;
mod report;
mod reset_failed;
mod run;
mod sim;
mod slurm;
mod stability;
mod status;

use crate::campaign::runner::{self, RunError};
use crate::campaign::spec::SpecError;
use crate::cli::{Cli, Command};
use crate::engine::EngineError;
use crate::store::merge::MergeError;
use crate::store::StoreError;
use anyhow::Result;
use common::{Interrupted, UnstableJobs, UsageError};

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    init_logging();
    match cli.command {
        Command::Sim(args) => sim::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Run(args) => run::run(args),
        Command::Check(args) => check::run(args),
        Command::Status(args) => status::run(args),
        Command::Report(args) => report::run(args),
        Command::Forget(args) => forget::run(args),
        Command::ResetFailed(args) => reset_failed::run(args),
        Command::Slurm(args) => slurm::run(args),
        Command::Merge(args) => merge::run(args),
        Command::Stability(args) => stability::run(args),
    }
}

/// The process exit code for an error: 2 for bad input (flags, spec, a
/// database that cannot be used), 3 for an unstable simulation or a run in
/// which jobs ended unstable, 4 for conflicting results of a merge, 130 when
/// interrupted, 1 otherwise.
pub fn exit_code(err: &anyhow::Error) -> i32 {
    for cause in err.chain() {
        if cause.downcast_ref::<UsageError>().is_some()
            || cause.downcast_ref::<SpecError>().is_some()
        {
            return 2;
        }
        match cause.downcast_ref::<MergeError>() {
            Some(MergeError::Refused(_)) => return 2,
            Some(MergeError::Conflicts(_)) => return 4,
            _ => {}
        }
        if let Some(runner::RunError::OtherShard(_)) = cause.downcast_ref::<runner::RunError>() {
            return 2;
        }
        if cause.downcast_ref::<Interrupted>().is_some() {
            return 130;
        }
        if cause.downcast_ref::<UnstableJobs>().is_some() {
            return 3;
        }
        if let Some(e) = cause.downcast_ref::<StoreError>() {
            if e.is_usage() {
                return 2;
            }
        }
        if let Some(RunError::Store(e)) = cause.downcast_ref::<RunError>() {
            if e.is_usage() {
                return 2;
            }
        }
        match cause.downcast_ref::<EngineError>() {
            Some(EngineError::InvalidConfig(_)) => return 2,
            Some(EngineError::Unstable(_)) => return 3,
            _ => {}
        }
    }
    1
}

fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("GRAINSWEEP_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .without_time()
        .try_init();
}
