//! `grainsweep run`: a campaign's jobs, resumed where they stopped.

use super::common::{check_db_directory, FailedJobs, Interrupted, UnstableJobs};
use crate::campaign::progress::{Bars, Lines, Observer};
use crate::campaign::runner::{self, RunOptions};
use crate::campaign::spec::{self};
use crate::cli::RunArgs;
use crate::report::{self, SeriesChoice};
use anyhow::{Context, Result};
use std::io::IsTerminal;
use std::time::Instant;

pub(super) fn run(args: RunArgs) -> Result<()> {
    let spec = spec::load(&args.spec)?;
    check_db_directory(&args.db)?;
    let workers = match args.jobs {
        Some(n) => n.get(),
        None => std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while stopping ends the process at once.
        signal_hook::flag::register_conditional_shutdown(signal, 130, stop.clone())
            .context("installing the signal handler")?;
        signal_hook::flag::register(signal, stop.clone())
            .context("installing the signal handler")?;
    }
    let options = RunOptions {
        db: args.db.clone(),
        workers,
        threads_per_job: args.threads_per_job.map_or(workers, |n| n.get()),
        lease_seconds: args.lease_seconds,
        retry_failed: args.retry_failed,
        shard: args.shard,
    };
    let t0 = Instant::now();
    // Bars on a terminal, timestamped lines in a log.
    let terminal = std::io::stderr().is_terminal();
    let observer = |name: &str, finished: u64, total: u64| -> Box<dyn Observer> {
        if terminal {
            Box::new(Bars::new(name, finished, total))
        } else {
            Box::new(Lines::new(name, args.progress_seconds))
        }
    };
    let outcome = runner::run(&spec, &options, &stop, observer).with_context(|| {
        format!(
            "running campaign '{}' into {}",
            spec.name,
            args.db.display()
        )
    })?;
    eprintln!(
        "{} job(s) done, {} failed, {} unstable in {:.1} s",
        outcome.done,
        outcome.failed,
        outcome.unstable,
        t0.elapsed().as_secs_f64()
    );
    // What is done so far, also after an interruption.
    match report::generate(
        &args.db,
        Some(&spec.name),
        &SeriesChoice::BaseAtEveryVelocity,
    ) {
        Ok(data) => println!("{}", report::render(&data, report::Format::Text)),
        Err(e) => eprintln!("no report: {e}"),
    }
    if outcome.stopped {
        let shard = args
            .shard
            .map(|s| format!(" --shard {s}"))
            .unwrap_or_default();
        return Err(Interrupted(format!(
            "interrupted: {} running job(s) were checkpointed; run the same command to resume:\n  grainsweep run {}{shard} --db {}",
            outcome.interrupted,
            args.spec.display(),
            args.db.display()
        ))
        .into());
    }
    run_exit(&outcome, &args)
}

/// How a run that was not interrupted ends: Ok when every job it ran is
/// done, exit code 3 when some ended unstable, 1 when some failed otherwise.
fn run_exit(outcome: &runner::RunOutcome, args: &RunArgs) -> Result<()> {
    if outcome.failed + outcome.unstable == 0 {
        return Ok(());
    }
    let see = format!(
        "`grainsweep status --db {}` lists them; `grainsweep reset-failed --db {}` (or `run --retry-failed`) runs them again",
        args.db.display(),
        args.db.display()
    );
    if outcome.unstable > 0 {
        return Err(UnstableJobs(format!(
            "{} job(s) ended unstable and {} failed: {see}",
            outcome.unstable, outcome.failed
        ))
        .into());
    }
    Err(FailedJobs(format!("{} job(s) failed: {see}", outcome.failed)).into())
}
