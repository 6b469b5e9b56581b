//! `grainsweep status`: the jobs of a database (or of shards) by state, the running ones and the failures.

use super::common::UsageError;
use crate::campaign::runner::{self};
use crate::cli::StatusArgs;
use crate::domain::JobState;
use crate::store::{JobStatus, Store};
use anyhow::Result;
use std::path::PathBuf;

pub(super) fn run(args: StatusArgs) -> Result<()> {
    let mut dbs = Vec::new();
    for pattern in &args.db {
        dbs.extend(
            crate::cluster::expand_pattern(pattern)
                .map_err(|m| UsageError(format!("--db: {m}")))?,
        );
    }
    if dbs.len() != 1 || dbs[0] != args.db[0] {
        return status_across_shards(&dbs, args.campaign.as_deref());
    }
    status_one(StatusOne {
        db: dbs.remove(0),
        campaign: args.campaign,
    })
}

/// `status` of a single database.
pub(super) struct StatusOne {
    pub(super) db: PathBuf,
    pub(super) campaign: Option<String>,
}

pub(super) fn status_one(args: StatusOne) -> Result<()> {
    // Read only: `status` never creates, migrates or writes a database.
    let store = Store::open_read_only(&args.db)?;
    let campaign = args.campaign.as_deref();
    if let Some(name) = campaign {
        if store.campaign_id(name)?.is_none() {
            let names = store.campaign_names()?;
            return Err(UsageError(format!(
                "--campaign: no campaign '{name}' in {} (it has: {})",
                args.db.display(),
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ))
            .into());
        }
    }
    let counts = store.state_counts(campaign)?;
    if counts.is_empty() {
        println!("{}: no campaigns yet", args.db.display());
        return Ok(());
    }
    for c in &counts {
        let total: i64 = c.counts.iter().map(|(_, n)| n).sum();
        let parts: Vec<String> = c.counts.iter().map(|(s, n)| format!("{s} {n}")).collect();
        println!(
            "campaign {}: {total} jobs: {}",
            c.campaign,
            parts.join(", ")
        );
    }
    let now = crate::store::now_unix();
    let running = store.jobs_in_states(campaign, &[JobState::Running, JobState::Interrupted])?;
    if !running.is_empty() {
        println!("running or interrupted:");
        for j in &running {
            println!(
                "  {} V0 = {} mm/s seed {}: {} at {:.1} % ({})",
                j.id,
                j.v0 * 1e3,
                j.seed,
                j.state,
                100.0 * j.progress_step as f64 / j.total_steps.max(1) as f64,
                lease_status(j, now, runner::owner_is_dead)
            );
        }
    }
    let failures = store.jobs_in_states(campaign, &[JobState::Failed, JobState::Unstable])?;
    if !failures.is_empty() {
        println!("failures (`grainsweep reset-failed` or `grainsweep run SPEC --retry-failed` runs them again):");
        for j in failures {
            println!(
                "  {} V0 = {} mm/s seed {}: {}: {}",
                j.id,
                j.v0 * 1e3,
                j.seed,
                j.state,
                j.error.unwrap_or_default()
            );
        }
    }
    Ok(())
}

/// What becomes of a running or interrupted job: its lease is held, has
/// expired, or its owner (a process of this machine) is gone; `now` in unix
/// seconds.
pub fn lease_status(job: &JobStatus, now: f64, owner_is_dead: fn(&str) -> bool) -> String {
    if job.state != JobState::Running {
        return "resumes from its checkpoint on the next run".to_string();
    }
    let owner = job.lease_owner.as_deref().unwrap_or_default();
    match job.lease_expires_at {
        _ if owner_is_dead(owner) => format!(
            "owner gone: process {owner} no longer runs; will resume from its checkpoint on the next run"
        ),
        Some(t) if t >= now => format!("lease held by {owner} for {:.0} s more", t - now),
        Some(t) => format!(
            "lease expired {:.0} s ago: the next run takes it over",
            now - t
        ),
        None => "no lease: the next run takes it over".to_string(),
    }
}

/// `status` over several databases (the shards of a campaign run as a job
/// array): the states summed, each job counted once at its most advanced
/// state. Every database is opened read-only.
fn status_across_shards(dbs: &[PathBuf], campaign: Option<&str>) -> Result<()> {
    let mut stores = Vec::new();
    for db in dbs {
        let store = Store::open_read_only(db)?;
        stores.push((db, store));
    }
    let mut names: Vec<String> = Vec::new();
    for (_, store) in &stores {
        for n in store.campaign_names()? {
            if !names.contains(&n) && campaign.is_none_or(|c| c == n) {
                names.push(n);
            }
        }
    }
    if let Some(c) = campaign {
        if names.is_empty() {
            return Err(UsageError(format!(
                "--campaign: no campaign '{c}' in any of the {} database(s)",
                dbs.len()
            ))
            .into());
        }
    }
    println!(
        "{} database(s): {}",
        dbs.len(),
        dbs.iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if names.is_empty() {
        println!("no campaigns yet");
        return Ok(());
    }
    for name in &names {
        // job id -> (database, job), the most advanced copy.
        let mut jobs: std::collections::BTreeMap<String, (&PathBuf, crate::store::JobStatus)> =
            std::collections::BTreeMap::new();
        let mut per_db = Vec::new();
        for (db, store) in &stores {
            let found = store.jobs_in_states(Some(name), &JobState::ALL)?;
            per_db.push((db, found.len()));
            for j in found {
                let better = jobs.get(&j.id).is_none_or(|(_, k)| {
                    // Each job counted once, at its most advanced copy.
                    (j.state.rank(), j.progress_step) > (k.state.rank(), k.progress_step)
                });
                if better {
                    jobs.insert(j.id.clone(), (db, j));
                }
            }
        }
        let parts: Vec<String> = JobState::ALL
            .iter()
            .map(|s| {
                format!(
                    "{s} {}",
                    jobs.values().filter(|(_, j)| j.state == *s).count()
                )
            })
            .collect();
        println!("campaign {name}: {} jobs: {}", jobs.len(), parts.join(", "));
        let spread: Vec<String> = per_db
            .iter()
            .map(|(db, n)| {
                let done = jobs
                    .values()
                    .filter(|(d, j)| *d == **db && j.state == JobState::Done)
                    .count();
                format!(
                    "{} {done}/{n}",
                    db.file_name()
                        .map(|f| f.to_string_lossy().to_string())
                        .unwrap_or_default()
                )
            })
            .collect();
        println!("  done per database: {}", spread.join(", "));
        let now = crate::store::now_unix();
        let unfinished: Vec<_> = jobs
            .values()
            .filter(|(_, j)| matches!(j.state, JobState::Running | JobState::Interrupted))
            .collect();
        if !unfinished.is_empty() {
            println!("  running or interrupted:");
            for (db, j) in unfinished {
                let lease = match (j.state, j.lease_expires_at) {
                    (JobState::Running, Some(t)) if t >= now => {
                        format!("lease for {:.0} s more", t - now)
                    }
                    (JobState::Running, _) => "lease expired".to_string(),
                    _ => "resumes from its checkpoint".to_string(),
                };
                println!(
                    "    {} V0 = {} mm/s seed {}: {} at {:.1} % in {} ({lease})",
                    j.id,
                    j.v0 * 1e3,
                    j.seed,
                    j.state,
                    100.0 * j.progress_step as f64 / j.total_steps.max(1) as f64,
                    db.display()
                );
            }
        }
        let failures: Vec<_> = jobs
            .values()
            .filter(|(_, j)| matches!(j.state, JobState::Failed | JobState::Unstable))
            .collect();
        if !failures.is_empty() {
            println!("  failures:");
            for (db, j) in failures {
                println!(
                    "    {} V0 = {} mm/s seed {}: {} in {}: {}",
                    j.id,
                    j.v0 * 1e3,
                    j.seed,
                    j.state,
                    db.display(),
                    j.error.clone().unwrap_or_default()
                );
            }
        }
    }
    Ok(())
}
