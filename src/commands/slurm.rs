//! `grainsweep slurm`: a SLURM job-array script that runs a campaign in shards.

use super::common::UsageError;
use crate::campaign::spec::{self};
use crate::cli::SlurmArgs;
use anyhow::{Context, Result};

/// The shards' jobs and cost, as `check --shards N` prints them.
pub(super) fn shard_table(jobs: &[crate::campaign::expand::Job], n: usize) -> String {
    use crate::campaign::shard;
    let loads = shard::loads(jobs, n);
    let largest = loads.iter().map(|l| l.1).max().unwrap_or(0);
    let total: u64 = loads.iter().map(|l| l.1).sum();
    let mut text = format!(
        "{n} shard(s) (`run --shard I/{n}`): largest {:.3e} particle-steps, {:.3} of the mean\n",
        largest as f64,
        if total > 0 {
            largest as f64 * n as f64 / total as f64
        } else {
            1.0
        }
    );
    for (i, (count, cost)) in loads.iter().enumerate() {
        text.push_str(&format!(
            "  shard {i}/{n}: {count} job(s), {:.3e} particle-steps\n",
            *cost as f64
        ));
    }
    text
}

pub(super) fn run(args: SlurmArgs) -> Result<()> {
    let spec = spec::load(&args.spec)?;
    let mut problems = Vec::new();
    if let Some(t) = &args.time {
        match crate::cluster::parse_time_limit(t) {
            Ok(limit) if limit <= args.signal_seconds => problems.push(format!(
                "--signal-seconds: {} s is not shorter than --time {t}: the task would be told to stop before it starts",
                args.signal_seconds
            )),
            Ok(_) => {}
            Err(m) => problems.push(format!("--time: {m}")),
        }
    }
    if let Some(p) = &args.partition {
        if p.is_empty() || p.contains(|c: char| c.is_whitespace()) {
            problems.push(format!("--partition: '{p}' is not a partition name"));
        }
    }
    if !problems.is_empty() {
        return Err(UsageError(format!("invalid flags:\n  - {}", problems.join("\n  - "))).into());
    }
    let jobs = crate::campaign::expand::expand(&spec);
    std::fs::create_dir_all(args.out.join("logs"))
        .with_context(|| format!("creating {}", args.out.join("logs").display()))?;
    let dir = args
        .out
        .canonicalize()
        .with_context(|| format!("resolving {}", args.out.display()))?;
    // The tasks run a copy: editing the spec later cannot split one array
    // over two definitions of the campaign.
    let spec_copy = dir.join(format!("{}.json", spec.name));
    let text =
        std::fs::read(&args.spec).with_context(|| format!("reading {}", args.spec.display()))?;
    if spec_copy.canonicalize().ok() != args.spec.canonicalize().ok() {
        std::fs::write(&spec_copy, text)
            .with_context(|| format!("writing {}", spec_copy.display()))?;
    }
    let script = crate::cluster::ArrayScript {
        campaign: spec.name.clone(),
        binary: std::env::current_exe().context("locating the grainsweep binary")?,
        spec: spec_copy,
        dir: dir.clone(),
        shards: args.shards.get(),
        time: args.time.clone(),
        partition: args.partition.clone(),
        cpus_per_task: args.cpus_per_task.get(),
        signal_seconds: args.signal_seconds,
    };
    let path = script.path();
    std::fs::write(&path, script.render())
        .with_context(|| format!("writing {}", path.display()))?;
    let shards = args.shards.get();
    eprintln!(
        "campaign '{}': {} jobs in {} shard(s); wrote {}",
        spec.name,
        jobs.len(),
        shards,
        path.display()
    );
    if shards > jobs.len() {
        eprintln!(
            "note: {} shard(s) will have no job ({} jobs for {shards} shards)",
            shards - jobs.len(),
            jobs.len(),
        );
    }
    eprint!("{}", shard_table(&jobs, shards));
    eprintln!(
        "follow with `grainsweep status --db '{}/shard-*.sqlite'`, then `grainsweep merge {}/{}.sqlite {}/shard-*.sqlite`",
        dir.display(),
        dir.display(),
        spec.name,
        dir.display()
    );
    println!("sbatch {}", path.display());
    Ok(())
}
