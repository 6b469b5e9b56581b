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
use crate::domain::JobState;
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
    /// Wall time between two progress lines when stderr is not a terminal [s]
    /// (0: at every look, for tests).
    pub progress_seconds: f64,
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

/// The name of this machine, as lease owners record it.
pub fn host_name() -> String {
    std::fs::read_to_string("/etc/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".into())
}

/// Whether a lease owner is a process of this machine that no longer runs.
/// Owners on other machines are never declared dead: their leases expire.
pub fn owner_is_dead(owner: &str) -> bool {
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
    /// What each job is in the campaign, by id: 'base', 'mu_gi = 1.2', ...
    labels: HashMap<String, String>,
    /// The cost model of what is left, and when the last progress line was printed.
    progress: Progress,
}

/// The campaign's remaining cost in particle-steps (grains × steps) and the
/// throughput measured in this run; the ETA is their ratio.
struct Progress {
    /// Particle-steps left when the run started.
    remaining_at_start: f64,
    /// Particle-steps done by this run's workers (all jobs).
    done: std::sync::atomic::AtomicU64,
    started: Instant,
    last_line: Mutex<Option<Instant>>,
}

impl Progress {
    fn new(remaining_at_start: f64) -> Progress {
        Progress {
            remaining_at_start,
            done: std::sync::atomic::AtomicU64::new(0),
            started: Instant::now(),
            last_line: Mutex::new(None),
        }
    }

    fn add(&self, particle_steps: u64) {
        self.done.fetch_add(particle_steps, Ordering::Relaxed);
    }

    /// (particle-steps left, measured particle-steps/s, ETA [s]) now.
    fn now(&self) -> (f64, Option<f64>, Option<f64>) {
        let done = self.done.load(Ordering::Relaxed) as f64;
        let left = (self.remaining_at_start - done).max(0.0);
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = (elapsed > 0.0 && done > 0.0).then(|| done / elapsed);
        (left, rate, eta_seconds(left, done, elapsed))
    }
}

/// The campaign's ETA [s]: the particle-steps left over the throughput
/// measured so far (particle-steps done in `elapsed` seconds of wall time);
/// None before anything was measured. Jobs of one campaign differ in cost
/// (speed, travel, grains), so counting jobs would mislead; particle-steps
/// are what `check` estimates the cost with.
pub fn eta_seconds(left: f64, done: f64, elapsed: f64) -> Option<f64> {
    (done > 0.0 && elapsed > 0.0).then(|| left / (done / elapsed))
}

/// The progress line printed when stderr is not a terminal.
/// `jobs` = (finished, in the campaign, running now).
pub fn progress_line(
    time: &str,
    campaign: &str,
    jobs: (u64, u64, usize),
    left: f64,
    rate: Option<f64>,
    eta: Option<f64>,
) -> String {
    let (finished, total, running) = jobs;
    let pace = match (rate, eta) {
        (Some(r), Some(e)) => format!(
            "{r:.2e} particle-steps/s, ETA {}",
            crate::human::human_duration(e)
        ),
        _ => "ETA not yet measured".to_string(),
    };
    format!(
        "{time} campaign '{campaign}': {finished}/{total} jobs finished, {running} running, {left:.3e} particle-steps left, {pace}"
    )
}

impl Shared<'_> {
    /// The job's label in messages: its id, what it is in the campaign, V0 and seed.
    fn label(&self, id: &str, config: Option<&SimConfig>) -> String {
        let role = self.labels.get(id).map(String::as_str).unwrap_or("?");
        match config {
            Some(c) => format!("{id} ({role}, V0 = {} mm/s, seed {})", c.v0 * 1e3, c.seed),
            None => format!("{id} ({role})"),
        }
    }

    /// Count `particle_steps` done, refresh the campaign bar's ETA and, when
    /// stderr is not a terminal, print a progress line every
    /// `progress_seconds`.
    fn progressed(&self, particle_steps: u64) {
        self.progress.add(particle_steps);
        let (left, rate, eta) = self.progress.now();
        if !self.bars.is_hidden() {
            self.campaign_bar.set_message(match (rate, eta) {
                (Some(r), Some(e)) => format!(
                    "{left:.2e} particle-steps left at {r:.2e}/s: ETA {}",
                    crate::human::human_duration(e)
                ),
                _ => format!("{left:.2e} particle-steps left"),
            });
            return;
        }
        let mut last = self.progress.last_line.lock().expect("progress clock");
        let due = last.is_none_or(|t| t.elapsed().as_secs_f64() >= self.options.progress_seconds);
        if due {
            *last = Some(Instant::now());
            eprintln!(
                "{}",
                progress_line(
                    &crate::store::now_iso(),
                    &self.spec.name,
                    (
                        self.campaign_bar.position(),
                        self.campaign_bar.length().unwrap_or(0),
                        self.running.load(Ordering::SeqCst),
                    ),
                    left,
                    rate,
                    eta
                )
            );
        }
    }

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
    let finished: u64 = counts
        .first()
        .map(|c| {
            c.counts
                .iter()
                .filter(|(s, _)| s.is_final())
                .map(|(_, n)| *n as u64)
                .sum()
        })
        .unwrap_or(0);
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

    // The cost of what is left: grains × steps still to do of every unfinished job.
    let grains: HashMap<&str, f64> = jobs
        .iter()
        .map(|j| (j.id.as_str(), j.config.scene.grain_count() as f64))
        .collect();
    let remaining: f64 = store
        .jobs_in_states(
            Some(&spec.name),
            &[JobState::Pending, JobState::Running, JobState::Interrupted],
        )?
        .iter()
        .map(|j| {
            grains.get(j.id.as_str()).copied().unwrap_or(0.0)
                * (j.total_steps - j.progress_step).max(0) as f64
        })
        .sum();
    let mut labels: HashMap<String, String> = HashMap::new();
    for j in &jobs {
        let roles: Vec<String> = j.roles.iter().map(|r| r.role.to_string()).collect();
        labels.insert(j.id.clone(), roles.join("; "));
    }

    let writer = Writer::spawn(&options.db)?;
    let bars = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
    let campaign_bar = bars.add(ProgressBar::new(jobs.len() as u64));
    campaign_bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30.green/white}] {pos}/{len} jobs  {msg}")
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
        labels,
        progress: Progress::new(remaining),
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
                .end(&job.id, owner, JobState::Failed, 0, Some(msg.clone()))?;
            return record(shared, job, JobEnd::Failed(msg), 0.0);
        }
    };
    let packing = match shared.packing(&config, reader) {
        Ok(p) => p,
        Err(msg) => {
            shared.writer.end(
                &job.id,
                owner,
                JobState::Failed,
                0,
                Some(format!("initial packing: {msg}")),
            )?;
            return record(shared, job, JobEnd::Failed(msg), 0.0);
        }
    };
    let mut world = None;
    for (step, bytes) in reader.checkpoints(&job.id)? {
        match World::restore(config.clone(), &packing, &bytes) {
            Ok(w) => {
                shared.say(&format!(
                    "job {}: resuming from its checkpoint at step {step}",
                    shared.label(&job.id, Some(&config))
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
                    .end(&job.id, owner, JobState::Failed, 0, Some(msg.clone()))?;
                return record(shared, job, JobEnd::Failed(msg), 0.0);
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
    bar.set_prefix(shared.label(&job.id, Some(&config)));
    let grains = world.grains.len() as f64;
    let started = Instant::now();
    let mut last_heartbeat = Instant::now();
    let mut last_checkpoint = Instant::now();
    let mut rate_clock = (Instant::now(), world.step_index());
    let end = loop {
        if world.is_finished() {
            break JobEnd::Done;
        }
        let before = world.step_index();
        // A checkpoint by steps falls on a chunk's end.
        let chunk = match shared.spec.checkpoint_steps {
            Some(n) => CHUNK_STEPS.min(n - before % n),
            None => CHUNK_STEPS,
        };
        if let Err(e) = world.advance(chunk) {
            break match e {
                EngineError::Unstable(_) => JobEnd::Unstable(e.to_string()),
                other => JobEnd::Failed(other.to_string()),
            };
        }
        shared.progressed((world.step_index() - before) * grains as u64);
        crate::fault::stepped(before, world.step_index());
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
        let checkpoint_due = match shared.spec.checkpoint_steps {
            Some(n) => world.step_index() % n == 0,
            None => last_checkpoint.elapsed().as_secs_f64() >= shared.spec.checkpoint_seconds,
        };
        if checkpoint_due {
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
    // What this job still would have cost no longer counts as left.
    if !matches!(end, JobEnd::Done | JobEnd::Interrupted) {
        shared.progressed(world.total_steps().saturating_sub(step) * grains as u64);
    }
    let wall = started.elapsed().as_secs_f64();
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
        JobEnd::Failed(m) => ended(shared, job, JobState::Failed, step, m, JobEnd::Failed)?,
        JobEnd::Unstable(m) => ended(shared, job, JobState::Unstable, step, m, JobEnd::Unstable)?,
        JobEnd::Interrupted => {
            if shared
                .writer
                .end(&job.id, owner, JobState::Interrupted, step, None)?
            {
                JobEnd::Interrupted
            } else {
                JobEnd::Lost
            }
        }
        JobEnd::Lost => JobEnd::Lost,
    };
    record(shared, job, end, wall)
}

fn ended(
    shared: &Shared,
    job: &ClaimedJob,
    state: JobState,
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

/// Count how a job ended and say so, with its wall time in this run [s].
fn record(shared: &Shared, job: &ClaimedJob, end: JobEnd, wall: f64) -> Result<(), StoreError> {
    let mut o = shared.outcome.lock().expect("outcome");
    let label = shared.label(
        &job.id,
        serde_json::from_str(&job.config_json).ok().as_ref(),
    );
    let took = if wall < 120.0 {
        format!("{wall:.1} s")
    } else {
        crate::human::human_duration(wall)
    };
    match end {
        JobEnd::Done => {
            o.done += 1;
            shared.campaign_bar.inc(1);
            shared.say(&format!("job {label} done in {took}"));
        }
        JobEnd::Failed(m) => {
            o.failed += 1;
            shared.campaign_bar.inc(1);
            shared.say(&format!("job {label} failed after {took}: {m}"));
        }
        JobEnd::Unstable(m) => {
            o.unstable += 1;
            shared.campaign_bar.inc(1);
            shared.say(&format!("job {label} unstable after {took}: {m}"));
        }
        JobEnd::Interrupted => o.interrupted += 1,
        JobEnd::Lost => {
            o.lost += 1;
            shared.say(&format!(
                "job {label}: another process holds its lease now; left to it"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eta_is_the_cost_left_over_the_measured_throughput() {
        // 3e9 particle-steps done in 100 s: 3e7/s; 6e9 left take 200 s.
        assert_eq!(eta_seconds(6e9, 3e9, 100.0), Some(200.0));
        assert_eq!(eta_seconds(6e9, 0.0, 100.0), None, "nothing measured yet");
        let line = progress_line(
            "2026-12-15T01:00:00Z",
            "quick",
            (3, 18, 2),
            6e9,
            Some(3e7),
            Some(200.0),
        );
        assert_eq!(
            line,
            "2026-12-15T01:00:00Z campaign 'quick': 3/18 jobs finished, 2 running, 6.000e9 particle-steps left, 3.00e7 particle-steps/s, ETA 3.3 min"
        );
    }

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
