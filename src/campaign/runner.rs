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

use super::cores::ThreadChoice;
use super::expand::Job;
use super::progress::{CampaignProgress, JobProgress, Observer};
use super::shard::{self, Shard};
use super::spec::CampaignSpec;
use crate::domain::JobState;
use crate::engine::packing::{self, Packing};
use crate::engine::{EngineError, SimConfig, World};
use crate::store::writer::{Lease, Writer, WriterHandle};
use crate::store::{Store, StoreError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

/// Steps between two looks at the stop flag, the clock and the observer.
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
    /// The most threads one job steps on when workers are left without a
    /// job (see [`super::cores`]); 1 keeps every job on one thread.
    pub threads_per_job: usize,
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

/// The name of this machine, as lease owners record it (the kernel's, as
/// `hostname` prints it).
pub fn host_name() -> String {
    let name = gethostname::gethostname()
        .to_string_lossy()
        .trim()
        .to_string();
    if name.is_empty() {
        "localhost".into()
    } else {
        name
    }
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
    observer: &'a dyn Observer,
    /// Jobs of the campaign (of this shard).
    total: u64,
    /// Jobs finished (done, failed, unstable), before and during this run.
    finished: AtomicU64,
    /// Jobs being run by this run's workers now.
    running: AtomicUsize,
    /// Workers that ended (no job left, a stop, an error): their cores are
    /// shared among the running jobs (see [`super::cores`]).
    idle_workers: AtomicUsize,
    /// What each job is in the campaign, by id: 'base', 'mu_gi = 1.2', ...
    labels: HashMap<String, String>,
    /// The cost model of what is left.
    progress: Progress,
}

/// The campaign's remaining cost in particle-steps (grains × steps) and the
/// throughput measured in this run; the ETA is their ratio.
struct Progress {
    /// Particle-steps left when the run started.
    remaining_at_start: f64,
    /// Particle-steps done by this run's workers (all jobs).
    done: AtomicU64,
    started: Instant,
}

impl Progress {
    fn new(remaining_at_start: f64) -> Progress {
        Progress {
            remaining_at_start,
            done: AtomicU64::new(0),
            started: Instant::now(),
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

impl Shared<'_> {
    /// Threads a running job may step on now: its own and its share of the
    /// cores of the workers that ended.
    fn offered_threads(&self) -> usize {
        // Divided among the workers still at work (running a job or about
        // to claim one), a count that does not change while one claims.
        let idle = self.idle_workers.load(Ordering::SeqCst);
        let working = self.options.workers.saturating_sub(idle).max(1);
        1 + idle / working
    }

    /// The job's label in messages: its id, what it is in the campaign, V0 and seed.
    fn label(&self, id: &str, config: Option<&SimConfig>) -> String {
        let role = self.labels.get(id).map(String::as_str).unwrap_or("?");
        match config {
            Some(c) => format!("{id} ({role}, V0 = {} mm/s, seed {})", c.v0 * 1e3, c.seed),
            None => format!("{id} ({role})"),
        }
    }

    /// Count `particle_steps` done and tell the observer where the campaign stands.
    fn progressed(&self, particle_steps: u64) {
        self.progress.add(particle_steps);
        let (left, rate, eta) = self.progress.now();
        self.observer.campaign(&CampaignProgress {
            finished: self.finished.load(Ordering::SeqCst),
            total: self.total,
            running: self.running.load(Ordering::SeqCst),
            left,
            rate,
            eta,
        });
    }

    fn say(&self, message: &str) {
        self.observer.say(message);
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
            let (seed, grains, data) = (config.seed, p.x.len(), p.encode());
            self.writer
                .call(move |s| s.put_packing(key, seed, grains, &data))
                .map_err(|e| e.to_string())?;
            Ok(p)
        })
        .clone()
    }
}

/// The studies `numerics: "auto"` chooses from: those stored in the
/// campaign's database first, then the shipped ones.
pub fn studies_for_auto(
    store: &Store,
) -> Result<Vec<(crate::accuracy::Study, &'static str)>, RunError> {
    let mut studies: Vec<_> = store
        .accuracy_studies()?
        .into_iter()
        .map(|s| (s, "stored"))
        .collect();
    studies.extend(crate::accuracy::shipped());
    Ok(studies)
}

/// Register the spec's jobs and run them until none is left or `stop` is
/// set. `observer` makes what shows the run's events, from the campaign's
/// name, its jobs finished before this run and its job count.
pub fn run<O: Observer>(
    spec: &CampaignSpec,
    options: &RunOptions,
    stop: &AtomicBool,
    observer: impl FnOnce(&str, u64, u64) -> O,
) -> Result<RunOutcome, RunError> {
    let mut store = Store::open(&options.db)?;
    let all = match spec.auto {
        None => super::expand::expand(spec),
        Some(_) => super::expand::expand_with(spec, &studies_for_auto(&store)?),
    };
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
    let rows: Vec<_> = jobs.iter().map(|j| j.row()).collect();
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
    let observer = observer(&spec.name, finished, jobs.len() as u64);
    let shared = Shared {
        spec,
        options,
        campaign_id: reg.campaign_id,
        writer: writer.handle(),
        stop,
        outcome: Mutex::new(RunOutcome::default()),
        packings: Mutex::new(HashMap::new()),
        observer: &observer,
        total: jobs.len() as u64,
        finished: AtomicU64::new(finished),
        running: AtomicUsize::new(0),
        idle_workers: AtomicUsize::new(0),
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
    observer.finish();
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
    // Whatever ends this worker, its core is free for the running jobs.
    struct Idle<'a>(&'a AtomicUsize);
    impl Drop for Idle<'_> {
        fn drop(&mut self) {
            self.0.fetch_add(1, Ordering::SeqCst);
        }
    }
    let _idle = Idle(&shared.idle_workers);
    while !shared.stop.load(Ordering::SeqCst) {
        let Some(lease) = shared.writer.claim(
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
        let result = run_job(shared, &reader, lease);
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

/// Run one claimed job: acquire its world (from its newest usable
/// checkpoint or from the start), drive it under its lease until it ends
/// or the run stops, and settle the lease with the outcome.
fn run_job(shared: &Shared, reader: &Store, lease: Lease) -> Result<(), StoreError> {
    let started = Instant::now();
    let id = lease.job.id.clone();
    let config: Option<SimConfig> = serde_json::from_str(&lease.job.config_json).ok();
    let label = shared.label(&id, config.as_ref());
    let end = match acquire(shared, reader, &lease)? {
        Ok((mut world, earlier_seconds)) => {
            let grains = world.grains().len();
            shared.observer.job_started(
                &id,
                &label,
                grains,
                (world.step_index(), world.total_steps()),
            );
            let end = drive(shared, &lease, &mut world, earlier_seconds);
            shared.observer.job_ended(&id);
            let end = end?;
            // What this job still would have cost no longer counts as left.
            if !matches!(end, JobEnd::Done | JobEnd::Interrupted) {
                let rest = world.total_steps().saturating_sub(world.step_index());
                shared.progressed(rest * grains as u64);
            }
            settle(lease, Some((&world, earlier_seconds)), end)?
        }
        Err(message) => settle(lease, None, JobEnd::Failed(message))?,
    };
    record(shared, &label, end, started.elapsed().as_secs_f64());
    Ok(())
}

/// The world of a claimed job, ready to step (on one thread, until `drive`
/// offers it more), and the wall time of its earlier attempts [s] (the
/// snapshot holds only the simulation's exact state); Err with why if it
/// cannot be built (the job fails). Damaged checkpoints are reported and
/// removed in favour of older ones or a clean start.
fn acquire(
    shared: &Shared,
    reader: &Store,
    lease: &Lease,
) -> Result<Result<(World, f64), String>, StoreError> {
    let id = &lease.job.id;
    let config: SimConfig = match serde_json::from_str(&lease.job.config_json) {
        Ok(c) => c,
        Err(e) => return Ok(Err(format!("the stored configuration does not parse: {e}"))),
    };
    let packing = match shared.packing(&config, reader) {
        Ok(p) => p,
        Err(msg) => return Ok(Err(format!("initial packing: {msg}"))),
    };
    let newest = newest_usable_checkpoint(reader, id, &config, &packing, |step, e| {
        shared.say(&format!(
            "job {id}: the checkpoint at step {step} is unusable ({e}); trying an older one"
        ));
        lease.delete_checkpoint(step)
    })?;
    let mut earlier_seconds = 0.0;
    let world = match newest {
        Some((w, step, seconds)) => {
            earlier_seconds = seconds;
            shared.say(&format!(
                "job {}: resuming from its checkpoint at step {step}",
                shared.label(id, Some(&config))
            ));
            w
        }
        None => match World::new(config, &packing) {
            Ok(w) => w,
            Err(e) => return Ok(Err(e.to_string())),
        },
    };
    Ok(Ok((world, earlier_seconds)))
}

/// Job `id` restored from its newest checkpoint in `store` that restores,
/// with that checkpoint's step and the wall time of the attempts before
/// it [s]; `unusable` hears of each newer one that does not restore (and
/// may remove it). `None`: no usable checkpoint.
pub fn newest_usable_checkpoint(
    store: &Store,
    id: &str,
    config: &SimConfig,
    packing: &Packing,
    mut unusable: impl FnMut(u64, &EngineError) -> Result<(), StoreError>,
) -> Result<Option<(World, u64, f64)>, StoreError> {
    for (step, bytes, seconds) in store.checkpoints(id)? {
        match World::restore(config.clone(), packing, &bytes) {
            Ok(w) => return Ok(Some((w, step, seconds))),
            Err(e) => unusable(step, &e)?,
        }
    }
    Ok(None)
}

/// Step the job in chunks until it is finished, fails, or the run stops;
/// checkpoint (by steps or wall time) and renew the lease between chunks.
/// Done and Interrupted leave what to write to [`settle`]; a store that
/// refuses a renewal means the lease was lost.
fn drive(
    shared: &Shared,
    lease: &Lease,
    world: &mut World,
    earlier_seconds: f64,
) -> Result<JobEnd, StoreError> {
    let id = &lease.job.id;
    let grains = world.grains().len() as u64;
    let wall = |w: &World| earlier_seconds + w.timings().total();
    let mut last_heartbeat = Instant::now();
    let mut last_checkpoint = Instant::now();
    let mut choice = ThreadChoice::new(shared.options.threads_per_job);
    loop {
        if world.is_finished() {
            return Ok(JobEnd::Done);
        }
        let before = world.step_index();
        // A checkpoint by steps falls on a chunk's end.
        let chunk = match shared.spec.checkpoint_steps {
            Some(n) => CHUNK_STEPS.min(n - before % n),
            None => CHUNK_STEPS,
        };
        let threads = choice.next(shared.offered_threads());
        if threads != world.thread_count() {
            if let Err(e) = world.set_threads(threads) {
                // Nothing of the physics: the job goes on, on one thread.
                tracing::warn!("job {id}: {e}; it goes on on one thread");
                choice.refused();
                world
                    .set_threads(1)
                    .expect("one thread needs no pool to start");
            }
        }
        let chunk_started = Instant::now();
        let advanced = world.advance(chunk);
        choice.ran(
            world.step_index() - before,
            chunk_started.elapsed().as_secs_f64(),
        );
        if let Err(e) = advanced {
            return Ok(match e {
                EngineError::Unstable(_) => JobEnd::Unstable(e.to_string()),
                other => JobEnd::Failed(other.to_string()),
            });
        }
        shared.progressed((world.step_index() - before) * grains);
        shared.observer.job(
            id,
            &JobProgress {
                step: world.step_index(),
                travel: world.travel(),
                total_travel: world.config().travel,
            },
        );
        crate::fault::stepped(before, world.step_index());
        if shared.stop.load(Ordering::SeqCst) {
            return Ok(
                if lease.checkpoint(world.step_index(), world.snapshot(), wall(world))? {
                    JobEnd::Interrupted
                } else {
                    JobEnd::Lost
                },
            );
        }
        let checkpoint_due = match shared.spec.checkpoint_steps {
            Some(n) => world.step_index().is_multiple_of(n),
            None => last_checkpoint.elapsed().as_secs_f64() >= shared.spec.checkpoint_seconds,
        };
        if checkpoint_due {
            if !lease.checkpoint(world.step_index(), world.snapshot(), wall(world))? {
                return Ok(JobEnd::Lost);
            }
            crate::fault::checkpointed();
            last_checkpoint = Instant::now();
            last_heartbeat = Instant::now();
        } else if last_heartbeat.elapsed().as_secs_f64() >= HEARTBEAT_SECONDS {
            if !lease.heartbeat(world.step_index())? {
                return Ok(JobEnd::Lost);
            }
            last_heartbeat = Instant::now();
        }
    }
}

/// Write how the job ended and release its lease: the results of a done
/// job, the state and message of one that failed, became unstable or was
/// interrupted; Lost if another process holds the lease by now.
fn settle(lease: Lease, world: Option<(&World, f64)>, end: JobEnd) -> Result<JobEnd, StoreError> {
    let step = world.map_or(0, |(w, _)| w.step_index());
    let ended = |ours: bool, end: JobEnd| if ours { end } else { JobEnd::Lost };
    Ok(match (end, world) {
        (JobEnd::Done, Some((w, earlier_seconds))) => {
            // Rates and stage times are this attempt's; the wall time sums them all.
            let mut summary = w.summary(w.timings().total());
            summary.wall_seconds += earlier_seconds;
            let samples = w.observations().samples.clone();
            ended(lease.finish(summary, samples)?, JobEnd::Done)
        }
        (JobEnd::Failed(m), _) => ended(
            lease.end(JobState::Failed, step, Some(m.clone()))?,
            JobEnd::Failed(m),
        ),
        (JobEnd::Unstable(m), _) => ended(
            lease.end(JobState::Unstable, step, Some(m.clone()))?,
            JobEnd::Unstable(m),
        ),
        (JobEnd::Interrupted, _) => ended(
            lease.end(JobState::Interrupted, step, None)?,
            JobEnd::Interrupted,
        ),
        (JobEnd::Lost, _) | (JobEnd::Done, None) => JobEnd::Lost,
    })
}

/// Count how a job ended and say so, with its wall time in this run [s].
fn record(shared: &Shared, label: &str, end: JobEnd, wall: f64) {
    let took = if wall < 120.0 {
        format!("{wall:.1} s")
    } else {
        crate::human::human_duration(wall)
    };
    {
        let mut o = shared.outcome.lock().expect("outcome");
        match &end {
            JobEnd::Done => o.done += 1,
            JobEnd::Failed(_) => o.failed += 1,
            JobEnd::Unstable(_) => o.unstable += 1,
            JobEnd::Interrupted => o.interrupted += 1,
            JobEnd::Lost => o.lost += 1,
        }
    }
    if matches!(end, JobEnd::Done | JobEnd::Failed(_) | JobEnd::Unstable(_)) {
        shared.finished.fetch_add(1, Ordering::SeqCst);
        shared.progressed(0);
    }
    match end {
        JobEnd::Done => shared.say(&format!("job {label} done in {took}")),
        JobEnd::Failed(m) => shared.say(&format!("job {label} failed after {took}: {m}")),
        JobEnd::Unstable(m) => shared.say(&format!("job {label} unstable after {took}: {m}")),
        JobEnd::Interrupted => {}
        JobEnd::Lost => shared.say(&format!(
            "job {label}: another process holds its lease now; left to it"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eta_is_the_cost_left_over_the_measured_throughput() {
        // 3e9 particle-steps done in 100 s: 3e7/s; 6e9 left take 200 s.
        assert_eq!(eta_seconds(6e9, 3e9, 100.0), Some(200.0));
        assert_eq!(eta_seconds(6e9, 0.0, 100.0), None, "nothing measured yet");
        let line = super::super::progress::progress_line(
            "2026-12-15T01:00:00Z",
            "quick",
            &CampaignProgress {
                finished: 3,
                total: 18,
                running: 2,
                left: 6e9,
                rate: Some(3e7),
                eta: Some(200.0),
            },
        );
        assert_eq!(
            line,
            "2026-12-15T01:00:00Z campaign 'quick': 3/18 jobs finished, 2 running, 6.000e9 particle-steps left, 3.00e7 particle-steps/s, ETA 3.3 min"
        );
    }

    /// The runner in-process with a silent observer: every job done once,
    /// and a second run finds nothing left to do.
    #[test]
    fn a_silent_run_does_every_job_once() {
        let spec = crate::campaign::spec::parse(
            r#"{"name": "silent", "scene": {"box_side_mm": 60}, "travel_mm": 0.2,
                "sweep": {"velocities_mm_s": [40], "seeds": [1, 2]}}"#,
            "silent",
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let options = RunOptions {
            db: dir.path().join("silent.sqlite"),
            workers: 2,
            threads_per_job: 1,
            lease_seconds: 30.0,
            retry_failed: false,
            shard: None,
        };
        let stop = AtomicBool::new(false);
        let silent = |_: &str, _: u64, _: u64| super::super::progress::Silent;
        let first = run(&spec, &options, &stop, silent).unwrap();
        assert_eq!((first.done, first.failed, first.unstable), (2, 0, 0));
        let second = run(&spec, &options, &stop, silent).unwrap();
        assert_eq!(second, RunOutcome::default());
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
