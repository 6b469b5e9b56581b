//! Running a campaign: workers on a rayon pool take jobs from the store
//! under a lease, step them with periodic checkpoints and heartbeats, and
//! hand every outcome to the single writer thread.
//!
//! Any interruption is survivable. Ctrl-C (SIGINT/SIGTERM) sets a flag: each
//! worker finishes its current chunk of steps, writes a checkpoint and marks
//! its job interrupted. A process that dies outright leaves its jobs
//! 'running' under a lease that stops being renewed; the next run takes such
//! a job over as soon as the lease expires (or at once when the owner is a
//! process of this machine that no longer exists) and continues it from its
//! newest checkpoint that decodes. Engine state and checkpoints are exact,
//! so a resumed job ends with bitwise the results of an uninterrupted one.

use super::expand::Job;
use super::shard::{self, Shard};
use super::spec::CampaignSpec;
use crate::engine::packing::{self, Packing};
use crate::engine::{EngineError, SimConfig, World};
use crate::store::writer::{Writer, WriterHandle};
use crate::store::{ClaimedJob, Store, StoreError};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Steps between two looks at the stop flag, the clock and the progress bar.
const CHUNK_STEPS: u64 = 500;

/// Wall time between two heartbeats of a running job [s].
const HEARTBEAT_SECONDS: f64 = 2.0;

/// Settings of one `run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The database.
    pub db: PathBuf,
    /// Jobs run side by side.
    pub workers: usize,
    /// How long a lease lasts without a heartbeat [s].
    pub lease_seconds: f64,
    /// Put failed and unstable jobs back to pending first.
    pub retry_failed: bool,
    /// Run only this shard of the campaign's jobs (its database holds no other).
    pub shard: Option<Shard>,
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunOutcome {
    /// Jobs finished by this run.
    pub done: usize,
    /// Jobs that failed (bad parameters, I/O).
    pub failed: usize,
    /// Jobs that became unstable.
    pub unstable: usize,
    /// Jobs checkpointed and left for a later run because of a stop request.
    pub interrupted: usize,
    /// Jobs given up because another process took their lease.
    pub lost: usize,
    /// Whether the run was asked to stop.
    pub stopped: bool,
}

/// Errors of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The database holds jobs of another shard of the campaign.
    #[error("{0}")]
    OtherShard(String),
}

/// The identity of this process as a lease owner: host, pid and a nonce.
fn owner_id() -> &'static str {
    static OWNER: OnceLock<String> = OnceLock::new();
    OWNER.get_or_init(|| {
        let nonce = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        format!("{}:{}:{nonce:x}", host_name(), std::process::id())
    })
}

fn host_name() -> String {
    std::fs::read_to_string("/etc/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".into())
}

/// Whether a lease owner is a process of this machine that no longer runs.
/// Owners on other machines are never declared dead: their leases expire.
fn owner_is_dead(owner: &str) -> bool {
    let mut parts = owner.split(':');
    let (Some(host), Some(pid), Some(nonce)) = (parts.next(), parts.next(), parts.next()) else {
        return false;
    };
    if host != host_name() {
        return false;
    }
    let me = owner_id();
    if pid == std::process::id().to_string() {
        return !me.ends_with(&format!(":{nonce}"));
    }
    let proc_dir = Path::new("/proc");
    proc_dir.is_dir() && !proc_dir.join(pid).exists()
}

/// [`owner_is_dead`] for a shard's database, which one array task writes
/// at a time: an owner on another host is a task that SLURM has ended (a
/// requeued task may land on another node), so its jobs are taken over at
/// once rather than after the lease.
fn shard_owner_is_dead(owner: &str) -> bool {
    owner
        .split(':')
        .next()
        .is_some_and(|host| host != host_name())
        || owner_is_dead(owner)
}

/// Packings by (scene key, seed), each built at most once per process.
type PackingCache = Mutex<HashMap<(u64, u64), Arc<OnceLock<Result<Packing, String>>>>>;

/// Shared state of the workers of one run.
struct Shared<'a> {
    spec: &'a CampaignSpec,
    options: &'a RunOptions,
    campaign_id: i64,
    writer: WriterHandle,
    stop: &'a AtomicBool,
    outcome: Mutex<RunOutcome>,
    packings: PackingCache,
    bars: MultiProgress,
    campaign_bar: ProgressBar,
    running: AtomicUsize,
}

impl Shared<'_> {
    fn say(&self, message: &str) {
        if self.bars.is_hidden() {
            eprintln!("{message}");
        } else {
            let _ = self.bars.println(message);
        }
    }

    /// The packing of (scene, seed), from the store or built once per process.
    fn packing(&self, config: &SimConfig, reader: &Store) -> Result<Packing, String> {
        let key = packing::scene_key(&config.scene);
        let cell = {
            let mut map = self.packings.lock().expect("packing map");
            map.entry((key, config.seed)).or_default().clone()
        };
        cell.get_or_init(|| {
            if let Some(bytes) = reader
                .packing(key, config.seed)
                .map_err(|e| e.to_string())?
            {
                match Packing::decode(&bytes) {
                    Ok(p) => return Ok(p),
                    Err(e) => tracing::warn!(
                        "stored packing for seed {} is damaged ({e}); rebuilding",
                        config.seed
                    ),
                }
            }
            let p = packing::build(&config.scene, config.seed).map_err(|e| e.to_string())?;
            self.writer
                .put_packing(key, config.seed, p.x.len(), p.encode())
                .map_err(|e| e.to_string())?;
            Ok(p)
        })
        .clone()
    }
}

/// Register the spec's jobs and run them until none is left or `stop` is set.
pub fn run(
    spec: &CampaignSpec,
    options: &RunOptions,
    stop: &AtomicBool,
) -> Result<RunOutcome, RunError> {
    let all = super::expand::expand(spec);
    let mut store = Store::open(&options.db)?;
    let jobs = match options.shard {
        None => all,
        Some(s) => {
            let mine = shard::select(all.clone(), s);
            refuse_other_shards(&store, &spec.name, &all, &mine, s)?;
            eprintln!(
                "shard {s} of campaign '{}': {} of its {} jobs",
                spec.name,
                mine.len(),
                all.len()
            );
            mine
        }
    };
    let rows: Vec<_> = jobs.iter().map(|j| j.row(&spec.scene.label)).collect();
    let members: Vec<_> = jobs.iter().flat_map(|j| j.roles.iter().cloned()).collect();
    let reg = store.register_campaign(&spec.name, &spec.canonical_json(), &rows, &members)?;
    if options.retry_failed {
        let n = store.retry_failed(reg.campaign_id)?;
        if n > 0 {
            eprintln!("{n} failed or unstable job(s) put back to pending");
        }
    }
    let counts = store.state_counts(Some(&spec.name))?;
    let count = |s: &str| {
        counts
            .first()
            .and_then(|c| c.counts.iter().find(|(k, _)| k == s))
            .map(|(_, n)| *n as u64)
            .unwrap_or(0)
    };
    let finished = count("done") + count("failed") + count("unstable");
    eprintln!(
        "campaign '{}': {} jobs ({} new, {} already known{}), {} finished before this run",
        spec.name,
        jobs.len(),
        reg.added,
        reg.known,
        if reg.dropped > 0 {
            format!(
                ", {} dropped from the campaign by a changed spec",
                reg.dropped
            )
        } else {
            String::new()
        },
        finished
    );

    let writer = Writer::spawn(&options.db)?;
    let bars = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
    let campaign_bar = bars.add(ProgressBar::new(jobs.len() as u64));
    campaign_bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30.green/white}] {pos}/{len} jobs  {msg}  ETA {eta}",
        )
        .expect("valid template"),
    );
    campaign_bar.set_prefix(spec.name.clone());
    campaign_bar.set_position(finished);
    let shared = Shared {
        spec,
        options,
        campaign_id: reg.campaign_id,
        writer: writer.handle(),
        stop,
        outcome: Mutex::new(RunOutcome::default()),
        packings: Mutex::new(HashMap::new()),
        bars,
        campaign_bar,
        running: AtomicUsize::new(0),
    };
    let workers = options.workers.max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers)
        .thread_name(|i| format!("grainsweep-job-{i}"))
        .build()
        .expect("a thread pool");
    let first_error: Mutex<Option<StoreError>> = Mutex::new(None);
    pool.scope(|s| {
        for _ in 0..workers {
            s.spawn(|_| {
                if let Err(e) = worker(&shared) {
                    shared.stop.store(true, Ordering::SeqCst);
                    first_error.lock().expect("error slot").get_or_insert(e);
                }
            });
        }
    });
    shared.campaign_bar.finish_and_clear();
    drop(shared.writer);
    writer.close();
    if let Some(e) = first_error.into_inner().expect("error slot") {
        return Err(e.into());
    }
    let mut outcome = shared.outcome.into_inner().expect("outcome");
    outcome.stopped = stop.load(Ordering::SeqCst);
    Ok(outcome)
}

/// A shard's database holds that shard's jobs of the campaign and no
/// other: members of the campaign that belong to another shard of the same
/// spec mean the database is another shard's, or the shard count changed.
fn refuse_other_shards(
    store: &Store,
    campaign: &str,
    all: &[Job],
    mine: &[Job],
    shard: Shard,
) -> Result<(), RunError> {
    let held = store.campaign_job_ids(campaign)?;
    let foreign: Vec<&String> = held
        .iter()
        .filter(|id| all.iter().any(|j| &j.id == *id) && !mine.iter().any(|j| &j.id == *id))
        .collect();
    match foreign.first() {
        None => Ok(()),
        Some(id) => Err(RunError::OtherShard(format!(
            "--db: this database holds {} job(s) of campaign '{}' that are not in shard {shard} (e.g. {id}): \
             it belongs to another shard, or to a run with another shard count or none. \
             Give each shard its own --db; a new shard count needs new shard databases",
            foreign.len(),
            campaign
        ))),
    }
}

fn worker(shared: &Shared) -> Result<(), StoreError> {
    let reader = Store::open(&shared.options.db)?;
    while !shared.stop.load(Ordering::SeqCst) {
        let Some(job) = shared.writer.claim(
            shared.campaign_id,
            owner_id(),
            shared.options.lease_seconds,
            if shared.options.shard.is_some() {
                shard_owner_is_dead
            } else {
                owner_is_dead
            },
        )?
        else {
            break;
        };
        shared.running.fetch_add(1, Ordering::SeqCst);
        let result = run_job(shared, &reader, &job);
        shared.running.fetch_sub(1, Ordering::SeqCst);
        result?;
    }
    Ok(())
}

/// How one job ended.
enum JobEnd {
    Done,
    Failed(String),
    Unstable(String),
    Interrupted,
    Lost,
}

fn run_job(shared: &Shared, reader: &Store, job: &ClaimedJob) -> Result<(), StoreError> {
    let owner = owner_id();
    let lease = shared.options.lease_seconds;
    let config: SimConfig = match serde_json::from_str(&job.config_json) {
        Ok(c) => c,
        Err(e) => {
            let msg = format!("the stored configuration does not parse: {e}");
            shared
                .writer
                .end(&job.id, owner, "failed", 0, Some(msg.clone()))?;
            return record(shared, job, JobEnd::Failed(msg));
        }
    };
    let packing = match shared.packing(&config, reader) {
        Ok(p) => p,
        Err(msg) => {
            shared.writer.end(
                &job.id,
                owner,
                "failed",
                0,
                Some(format!("initial packing: {msg}")),
            )?;
            return record(shared, job, JobEnd::Failed(msg));
        }
    };
    let mut world = None;
    for (step, bytes) in reader.checkpoints(&job.id)? {
        match World::restore(config.clone(), &packing, &bytes) {
            Ok(w) => {
                shared.say(&format!(
                    "job {}: resuming from its checkpoint at step {step}",
                    job.id
                ));
                world = Some(w);
                break;
            }
            Err(e) => {
                shared.say(&format!(
                    "job {}: the checkpoint at step {step} is unusable ({e}); trying an older one",
                    job.id
                ));
                shared.writer.delete_checkpoint(&job.id, step)?;
            }
        }
    }
    let mut world = match world {
        Some(w) => w,
        None => match World::new(config.clone(), &packing) {
            Ok(w) => w,
            Err(e) => {
                let msg = e.to_string();
                shared
                    .writer
                    .end(&job.id, owner, "failed", 0, Some(msg.clone()))?;
                return record(shared, job, JobEnd::Failed(msg));
            }
        },
    };

    // With fewer jobs left than workers, a job takes the idle cores; the
    // result does not depend on its thread count.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let left = shared
        .campaign_bar
        .length()
        .unwrap_or(1)
        .saturating_sub(shared.campaign_bar.position())
        .max(1) as usize;
    let threads = (cores / shared.options.workers.min(left).max(1)).max(1);
    if let Err(e) = world.set_threads(threads) {
        shared.say(&format!("job {}: running on one thread ({e})", job.id));
    }
    let bar = shared.bars.add(ProgressBar::new(world.total_steps()));
    bar.set_style(
        ProgressStyle::with_template("  {prefix} [{bar:25.cyan/blue}] {percent:>3}% {msg}")
            .expect("valid template"),
    );
    bar.set_prefix(format!(
        "{} V0={:.2} mm/s seed {}",
        job.id,
        config.v0 * 1e3,
        config.seed
    ));
    let grains = world.grains.len() as f64;
    let mut last_heartbeat = Instant::now();
    let mut last_checkpoint = Instant::now();
    let mut rate_clock = (Instant::now(), world.step_index());
    let end = loop {
        if world.is_finished() {
            break JobEnd::Done;
        }
        if let Err(e) = world.advance(CHUNK_STEPS) {
            break match e {
                EngineError::Unstable(_) => JobEnd::Unstable(e.to_string()),
                other => JobEnd::Failed(other.to_string()),
            };
        }
        // A checkpoint that the store refuses means the lease was lost.
        let checkpoint = || {
            shared
                .writer
                .checkpoint(&job.id, owner, world.step_index(), world.snapshot(), lease)
        };
        if shared.stop.load(Ordering::SeqCst) {
            break if checkpoint()? {
                JobEnd::Interrupted
            } else {
                JobEnd::Lost
            };
        }
        if last_checkpoint.elapsed().as_secs_f64() >= shared.spec.checkpoint_seconds {
            if !checkpoint()? {
                break JobEnd::Lost;
            }
            last_checkpoint = Instant::now();
            last_heartbeat = Instant::now();
        } else if last_heartbeat.elapsed().as_secs_f64() >= HEARTBEAT_SECONDS {
            if !shared
                .writer
                .heartbeat(&job.id, owner, world.step_index(), lease)?
            {
                break JobEnd::Lost;
            }
            last_heartbeat = Instant::now();
        }
        let elapsed = rate_clock.0.elapsed();
        if elapsed > Duration::from_millis(500) {
            let rate = (world.step_index() - rate_clock.1) as f64 * grains / elapsed.as_secs_f64();
            bar.set_position(world.step_index());
            bar.set_message(format!(
                "{:.2}/{:.2} mm, {:.2e} particle-steps/s",
                world.travel() * 1e3,
                world.config().travel * 1e3,
                rate
            ));
            rate_clock = (Instant::now(), world.step_index());
        }
    };
    bar.finish_and_clear();
    shared.bars.remove(&bar);
    let step = world.step_index();
    let end = match end {
        JobEnd::Done => {
            let summary = world.summary(world.timings().total());
            let samples = world.observations().samples.clone();
            if shared.writer.finish(&job.id, owner, summary, samples)? {
                JobEnd::Done
            } else {
                JobEnd::Lost
            }
        }
        JobEnd::Failed(m) => ended(shared, job, "failed", step, m, JobEnd::Failed)?,
        JobEnd::Unstable(m) => ended(shared, job, "unstable", step, m, JobEnd::Unstable)?,
        JobEnd::Interrupted => {
            if shared
                .writer
                .end(&job.id, owner, "interrupted", step, None)?
            {
                JobEnd::Interrupted
            } else {
                JobEnd::Lost
            }
        }
        JobEnd::Lost => JobEnd::Lost,
    };
    record(shared, job, end)
}

fn ended(
    shared: &Shared,
    job: &ClaimedJob,
    state: &'static str,
    step: u64,
    message: String,
    make: fn(String) -> JobEnd,
) -> Result<JobEnd, StoreError> {
    Ok(
        if shared
            .writer
            .end(&job.id, owner_id(), state, step, Some(message.clone()))?
        {
            make(message)
        } else {
            JobEnd::Lost
        },
    )
}

fn record(shared: &Shared, job: &ClaimedJob, end: JobEnd) -> Result<(), StoreError> {
    let mut o = shared.outcome.lock().expect("outcome");
    match end {
        JobEnd::Done => {
            o.done += 1;
            shared.campaign_bar.inc(1);
            shared.say(&format!("job {} done", job.id));
        }
        JobEnd::Failed(m) => {
            o.failed += 1;
            shared.campaign_bar.inc(1);
            shared.say(&format!("job {} failed: {m}", job.id));
        }
        JobEnd::Unstable(m) => {
            o.unstable += 1;
            shared.campaign_bar.inc(1);
            shared.say(&format!("job {} unstable: {m}", job.id));
        }
        JobEnd::Interrupted => o.interrupted += 1,
        JobEnd::Lost => {
            o.lost += 1;
            shared.say(&format!(
                "job {}: another process holds its lease now; left to it",
                job.id
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leases_of_other_hosts_expire_except_in_a_shard() {
        let elsewhere = "another-host-of-the-cluster:1:abc";
        assert!(!owner_is_dead(elsewhere));
        assert!(shard_owner_is_dead(elsewhere));
        // This process is alive in both.
        assert!(!owner_is_dead(owner_id()));
        assert!(!shard_owner_is_dead(owner_id()));
    }
}
