//! The command line: subcommands and their flags, nothing else.

use crate::campaign::shard::Shard;
use crate::engine::contact_law::ContactLaw;
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::num::{NonZeroU64, NonZeroUsize};
use std::path::PathBuf;

/// A number parsed from a flag that must pass `ok`; `what` ends the message otherwise.
fn number(s: &str, ok: fn(f64) -> bool, what: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if ok(v) {
        Ok(v)
    } else {
        Err(format!("{v} must be {what}"))
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// A travel in mm, above 0.
fn positive_mm(s: &str) -> Result<f64, String> {
    number(s, positive, "a positive travel in mm")
}

/// A speed in mm/s, above 0.
fn positive_mm_s(s: &str) -> Result<f64, String> {
    number(s, positive, "a positive speed in mm/s")
}

/// A duration in s, above 0.
fn positive_seconds(s: &str) -> Result<f64, String> {
    number(s, positive, "a positive number of seconds")
}

/// A fraction of the grains, above 0 and at most 1.
fn grain_fraction(s: &str) -> Result<f64, String> {
    number(
        s,
        |v| v > 0.0 && v <= 1.0,
        "a fraction of the grains in (0, 1]",
    )
}

/// A whole number of 1 or more; `zero` says why 0 is refused.
fn nonzero(s: &str, zero: &str) -> Result<NonZeroU64, String> {
    let n: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    NonZeroU64::new(n).ok_or_else(|| zero.to_string())
}

/// [`nonzero`] as a `NonZeroUsize`.
fn nonzero_usize(s: &str, zero: &str) -> Result<NonZeroUsize, String> {
    let n = nonzero(s, zero)?;
    usize::try_from(n.get())
        .ok()
        .and_then(NonZeroUsize::new)
        .ok_or_else(|| format!("'{s}' is too large"))
}

fn threads(s: &str) -> Result<NonZeroUsize, String> {
    nonzero_usize(s, "0 threads cannot run anything; give 1 or more")
}

fn workers(s: &str) -> Result<NonZeroUsize, String> {
    nonzero_usize(s, "0 workers cannot run anything; give 1 or more")
}

fn shards(s: &str) -> Result<NonZeroUsize, String> {
    nonzero_usize(s, "0 shards cannot hold any job; give 1 or more")
}

fn cpus(s: &str) -> Result<NonZeroUsize, String> {
    nonzero_usize(s, "0 CPUs cannot run anything; give 1 or more")
}

fn trial_steps(s: &str) -> Result<NonZeroU64, String> {
    nonzero(s, "a trial needs at least one step")
}

/// A duration in s, 0 or more.
fn seconds(s: &str) -> Result<f64, String> {
    number(
        s,
        |v| v.is_finite() && v >= 0.0,
        "a number of seconds, 0 or more",
    )
}

/// The version `--version` prints: the package, the model version that job
/// ids hash, and the git commit it was built from.
pub fn version() -> &'static str {
    static VERSION: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    VERSION.get_or_init(|| {
        format!(
            "{} (model {}, commit {})",
            env!("CARGO_PKG_VERSION"),
            crate::engine::MODEL_VERSION,
            env!("GRAINSWEEP_GIT_COMMIT")
        )
    })
}

/// Simulation campaigns of a disk intruder dragged through a 2D granular layer.
///
/// The model it implements (scene, materials, contact law, plate friction,
/// integration, observables, units) is described in docs/model.md.
#[derive(Debug, Parser)]
#[command(name = "grainsweep", version = version())]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one simulation without a database and print its summary.
    Sim(SimArgs),
    /// Measure the engine's throughput (particle-steps per second, cost per stage).
    Bench(BenchArgs),
    /// Run a campaign spec into the database (the same command resumes it).
    Run(RunArgs),
    /// Validate a spec and show its jobs and estimated cost, without running anything.
    Check(CheckArgs),
    /// Show the jobs of the database by state, the running ones and the failures.
    Status(StatusArgs),
    /// Report a campaign from the database: the force–velocity table, the
    /// sensitivity map, time series; --out also writes Markdown, SVG plots, CSV and JSON.
    Report(ReportArgs),
    /// Remove a campaign from the database (its jobs and results stay, for
    /// reuse by any spec that asks for them).
    Forget(ForgetArgs),
    /// Put failed and unstable jobs back to pending, for the next run.
    ResetFailed(ResetFailedArgs),
    /// Write a SLURM job-array script that runs a campaign in shards, one database each.
    Slurm(SlurmArgs),
    /// Merge shard databases into one (by job id; idempotent; conflicts refused).
    Merge(MergeArgs),
    /// The stability map: for each contact law, restitution and friction,
    /// the largest stable time step found by bisection next to its estimate.
    Stability(StabilityArgs),
}

/// Flags of `grainsweep forget`.
#[derive(Debug, Args)]
pub struct ForgetArgs {
    /// The campaign's name.
    pub campaign: String,
    /// The SQLite database.
    #[arg(long, default_value = "grainsweep.sqlite")]
    pub db: PathBuf,
}

/// Flags of `grainsweep reset-failed`.
#[derive(Debug, Args)]
pub struct ResetFailedArgs {
    /// The SQLite database.
    #[arg(long, default_value = "grainsweep.sqlite")]
    pub db: PathBuf,
    /// Only the jobs of this campaign [default: every campaign].
    #[arg(long)]
    pub campaign: Option<String>,
}

/// Flags of `grainsweep stability`.
#[derive(Debug, Args)]
pub struct StabilityArgs {
    /// Also write stability.csv, stability.json, stability.svg and README.md here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the map as JSON on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also store the map in this database (a point replaces the one of the
    /// same law, e, mu and scaling); `grainsweep report` draws it.
    #[arg(long, value_name = "DB")]
    pub db: Option<PathBuf>,
    /// Steps of each trial run on the test scene.
    #[arg(long, default_value = "5000", value_parser = trial_steps)]
    pub steps: NonZeroU64,
    /// Bisection halvings per point (each one halves the bracket in log dt).
    #[arg(long, default_value_t = 6)]
    pub halvings: u32,
    /// Restitution coefficients (comma separated, 0 < e <= 1).
    #[arg(long, value_delimiter = ',', default_value = "0.05,0.1,0.3,0.5,0.7,1")]
    pub e: Vec<f64>,
    /// Friction coefficients (comma separated, mu >= 0).
    #[arg(long, value_delimiter = ',', default_value = "0,0.4,1.2,2")]
    pub mu: Vec<f64>,
    /// Laws (comma separated) [default: all].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub law: Vec<LawName>,
    /// Grain stiffness scalings E x s (comma separated, s > 0).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub stiffness_scale: Vec<f64>,
    /// Where initial packings are cached.
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
}

/// Flags of `grainsweep run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The campaign spec (JSON).
    pub spec: PathBuf,
    /// The SQLite database.
    #[arg(long, default_value = "grainsweep.sqlite")]
    pub db: PathBuf,
    /// Jobs run side by side [default: the number of cores].
    #[arg(long, value_parser = workers)]
    pub jobs: Option<NonZeroUsize>,
    /// The most threads one job steps on once workers are left without a
    /// job (a campaign's tail, a campaign of one job): the running jobs
    /// share their cores, and each keeps a split step only while it
    /// measures faster than one thread (a core that other work holds, in
    /// this process or another, makes it slower) [default: --jobs, no cap
    /// beyond the run's workers]. 1 keeps every job on one thread. The
    /// results are the same bits either way.
    #[arg(long, value_name = "N", value_parser = threads)]
    pub threads_per_job: Option<NonZeroUsize>,
    /// Seconds a job's lease lasts without a heartbeat; a job whose lease has
    /// expired is taken over by the next run.
    #[arg(long, default_value_t = 30.0, value_parser = positive_seconds)]
    pub lease_seconds: f64,
    /// Run failed and unstable jobs again.
    #[arg(long)]
    pub retry_failed: bool,
    /// Seconds between two timestamped progress lines on stderr when it is
    /// not a terminal (batch logs, nohup); a terminal shows progress bars.
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0, value_parser = seconds)]
    pub progress_seconds: f64,
    /// Run only shard I of N of the campaign's jobs (counted from 0; the
    /// partition balances the estimated cost), e.g. `--shard
    /// $SLURM_ARRAY_TASK_ID/8`; give each shard its own --db.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
}

/// Flags of `grainsweep check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The campaign spec (JSON).
    pub spec: PathBuf,
    /// A database whose finished jobs give the throughput for the time estimate.
    #[arg(long, default_value = "grainsweep.sqlite")]
    pub db: PathBuf,
    /// Where `grainsweep bench` leaves its last figures.
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Also show how `run --shard I/N` splits the jobs into N shards.
    #[arg(long, value_name = "N", value_parser = shards)]
    pub shards: Option<NonZeroUsize>,
}

/// Flags of `grainsweep status`.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The SQLite database; repeat it, or give a pattern such as
    /// 'shard-*.sqlite' (quoted), to sum the states of shard databases.
    #[arg(long, default_value = "grainsweep.sqlite")]
    pub db: Vec<PathBuf>,
    /// Only this campaign.
    #[arg(long)]
    pub campaign: Option<String>,
}

/// Flags of `grainsweep slurm`.
#[derive(Debug, Args)]
pub struct SlurmArgs {
    /// The campaign spec (JSON); a copy goes next to the script.
    pub spec: PathBuf,
    /// Tasks of the job array, one shard and one database each.
    #[arg(long, value_name = "N", value_parser = shards)]
    pub shards: NonZeroUsize,
    /// Time limit of each task, [D-]HH:MM:SS [default: the partition's].
    #[arg(long, value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// The SLURM partition [default: the cluster's default].
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// CPUs of each task; its jobs run side by side on them.
    #[arg(long, value_name = "C", default_value = "1", value_parser = cpus)]
    pub cpus_per_task: NonZeroUsize,
    /// Seconds before the time limit at which SLURM sends SIGTERM, on which
    /// a task checkpoints and exits (SLURM may send it up to 60 s earlier).
    #[arg(long, value_name = "S", default_value_t = 180)]
    pub signal_seconds: u64,
    /// Where the script, the spec's copy, the shard databases and the logs go.
    #[arg(long, value_name = "DIR", default_value = "slurm")]
    pub out: PathBuf,
}

/// Flags of `grainsweep merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The merged database (created if needed; merging again adds only what is new).
    pub out: PathBuf,
    /// The shard databases.
    #[arg(required = true, value_name = "SHARD")]
    pub shards: Vec<PathBuf>,
}

/// What `grainsweep report` prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ReportFormat {
    /// Aligned tables and a compact heat map.
    Text,
    /// The Markdown report (without figures).
    Markdown,
    /// One table as CSV (chosen with --table).
    Csv,
    /// One JSON document with every table.
    Json,
}

/// The abscissa of the time-series plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SeriesX {
    /// Time t [s].
    Time,
    /// The intruder's position x [mm].
    Position,
}

/// Flags of `grainsweep report`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ReportArgs {
    /// The SQLite database (read only; never created).
    #[arg(long, default_value = "grainsweep.sqlite")]
    pub db: PathBuf,
    /// The campaign [default: the most recently updated one].
    #[arg(long)]
    pub campaign: Option<String>,
    /// What to print on stdout.
    #[arg(long, value_enum, default_value = "text")]
    pub format: ReportFormat,
    /// The table that `--format csv` prints (CSV holds one table; without
    /// it the names are listed).
    #[arg(long, value_name = "NAME")]
    pub table: Option<String>,
    /// Also write report.md with SVG plots, and every table as CSV and JSON, to this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Plot the time series against time or against the intruder's position
    /// (jobs at different V0 line up).
    #[arg(long, value_enum, default_value = "time")]
    pub series_x: SeriesX,
    /// Show the time series of this job (an id of the campaign).
    #[arg(long, value_name = "ID", conflicts_with = "v0_mm_s")]
    pub job: Option<String>,
    /// Show the time series of the base job (lowest seed) at this intruder speed [mm/s]
    /// [default: with --out, the base jobs at every speed are plotted].
    #[arg(long = "v0-mm-s", value_name = "MM_PER_S", value_parser = positive_mm_s)]
    pub v0_mm_s: Option<f64>,
}

/// A built-in scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SceneName {
    /// An 80 mm cell with the study's packing fraction and size ratio (307 grains).
    Small,
    /// The study's 400 mm cell with 7924 grains.
    Paper,
}

/// Flags of `grainsweep sim`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct SimArgs {
    /// Run exactly the configuration of this stored job of --db (read only)
    /// instead of one built from the flags.
    #[arg(long, value_name = "ID", conflicts_with_all = ["scene", "v0_mm_s", "travel_mm", "dt", "law", "seed", "set", "sample_mm", "sleep_spin", "wake_force"])]
    pub job: Option<String>,
    /// The database holding --job.
    #[arg(long, default_value = "grainsweep.sqlite", requires = "job")]
    pub db: PathBuf,
    /// Start --job from its newest checkpoint in --db (read only), where
    /// `run` would resume it, instead of from the start: to look at, or
    /// time, a job where an interrupted run left it.
    #[arg(long, requires = "job")]
    pub resume: bool,
    /// Stop after this many steps (the summary is of the run up to there).
    #[arg(long, value_name = "STEPS")]
    pub steps: Option<u64>,
    /// Scene to simulate.
    #[arg(long, value_enum, default_value = "small")]
    pub scene: SceneName,
    /// Intruder speed V0 in mm/s [default: 2.7].
    #[arg(long = "v0-mm-s", value_name = "MM_PER_S")]
    pub v0_mm_s: Option<f64>,
    /// Travel of the intruder in mm [default: small 10, paper 320 (the full travel)].
    #[arg(long = "travel-mm", value_name = "MM")]
    pub travel_mm: Option<f64>,
    /// Time step in s [default: the study's 3.2e-6].
    #[arg(long, value_name = "SECONDS")]
    pub dt: Option<f64>,
    /// Contact law.
    #[arg(long, value_enum, default_value = "cylinder")]
    pub law: LawName,
    /// Seed of the initial packing.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Set a model coefficient, e.g. --set mu_gg=0.9 (repeatable; keys of docs/model.md),
    /// or a model variant, e.g. --set model.static_friction=reset (docs/model.md).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Travel between two stored samples, in mm.
    #[arg(long = "sample-mm", value_name = "MM", default_value_t = 0.1)]
    pub sample_mm: f64,
    /// Where initial packings are cached [default: $XDG_CACHE_HOME/grainsweep or ~/.cache/grainsweep].
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Threads for the job's stages (the result does not depend on it).
    #[arg(long, default_value = "1", value_parser = threads)]
    pub threads: NonZeroUsize,
    /// Integrate every grain at every step instead of only the awake ones
    /// (the same result, slower: for comparisons).
    #[arg(long)]
    pub integrate_all: bool,
    /// Run the whole travel, even after the intruder has left the region of
    /// interest (by default the run ends there: nothing can change any more).
    #[arg(long)]
    pub full_travel: bool,
    /// Let held grains spinning slower than this sleep, in rad/s (0: exact).
    #[arg(long, value_name = "RAD_PER_S", default_value_t = 0.0)]
    pub sleep_spin: f64,
    /// Wake a sleeping grain only when its force changed by more than this, in N (0: exact).
    #[arg(long, value_name = "N", default_value_t = 0.0)]
    pub wake_force: f64,
    /// Wake every grain when more than this fraction is awake (a
    /// campaign's limit by default; 1: never). With exact sleep thresholds
    /// the result is the same either way: for timing where the rule pays.
    #[arg(long, value_name = "FRACTION", default_value_t = crate::engine::active::WAKE_ALL_ABOVE, value_parser = grain_fraction)]
    pub wake_all_above: f64,
    /// Let grains sleep only when at most this fraction would stay awake
    /// (a campaign's limit by default; 1: whenever they can); at most
    /// --wake-all-above.
    #[arg(long, value_name = "FRACTION", default_value_t = crate::engine::active::SLEEP_BELOW, value_parser = grain_fraction)]
    pub sleep_below: f64,
    /// Scale the grains' Young's modulus by this factor (1: unscaled).
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0)]
    pub stiffness_scale: f64,
    /// Scale every mass by this factor and gravity by its inverse (1: unscaled).
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0)]
    pub inertia_scale: f64,
    /// Print one JSON object with the summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// A contact law, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LawName {
    /// DESIgn cylinder law (default).
    Cylinder,
    /// Linear law at the cylinder law's small-overlap stiffness.
    Hooke,
    /// Hertz sphere law.
    Hertz,
}

/// One way of stepping the paper scene with every grain moving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MovingPath {
    /// Plain loops, one thread.
    Plain,
    /// Two threads.
    Two,
    /// The awake grains' lists, one thread.
    Lists,
    /// The awake grains' lists, two threads.
    ListsTwo,
    /// Two one-thread jobs side by side (what two cores give for work that
    /// shares nothing).
    SideBySide,
}

/// Flags of `grainsweep bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Repeats of each measurement; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Steps per repeat of the paper scene with every grain integrated.
    #[arg(long, default_value_t = 200)]
    pub paper_steps: u64,
    /// Travel of the active set against integrating every grain, in mm.
    #[arg(long, value_name = "MM", default_value_t = 0.5, value_parser = positive_mm)]
    pub compare_mm: f64,
    /// Travel of the active-set run on the paper scene, in mm.
    #[arg(long, value_name = "MM", default_value_t = 4.0, value_parser = positive_mm)]
    pub paper_travel_mm: f64,
    /// Stretch of travel over which the awake fraction is reported, in mm.
    #[arg(long, value_name = "MM", default_value_t = 1.0, value_parser = positive_mm)]
    pub segment_mm: f64,
    /// Also run the paper travel with this spin threshold, in rad/s, and
    /// report its cost and drag error against the exact active set.
    #[arg(long, value_name = "RAD_PER_S", default_value_t = 0.0)]
    pub sleep_spin: f64,
    /// Also run the paper travel with this wake-force threshold, in N.
    #[arg(long, value_name = "N", default_value_t = 0.0)]
    pub wake_force: f64,
    /// The paper scene's active-set runs (the comparison and the travel)
    /// wake every grain when more than this fraction is awake (a
    /// campaign's limit by default; 1: never). With exact sleep thresholds
    /// (the default) the results are the same either way: for timing
    /// where the rule pays.
    #[arg(long, value_name = "FRACTION", default_value_t = crate::engine::active::WAKE_ALL_ABOVE, value_parser = grain_fraction)]
    pub wake_all_above: f64,
    /// Those runs let grains sleep only when at most this fraction would
    /// stay awake (a campaign's limit by default; 1: whenever they can); at
    /// most --wake-all-above.
    #[arg(long, value_name = "FRACTION", default_value_t = crate::engine::active::SLEEP_BELOW, value_parser = grain_fraction)]
    pub sleep_below: f64,
    /// Steps per repeat on the driven scene.
    #[arg(long, default_value_t = 5000)]
    pub driven_steps: u64,
    /// Steps per repeat of the paper scene with every grain moving (plain
    /// loops on one and two threads, the awake grains' lists, and two
    /// one-thread jobs side by side).
    #[arg(long, default_value_t = 400)]
    pub paper_driven_steps: u64,
    /// Skip the paper scene (its packing takes a while the first time).
    #[arg(long)]
    pub skip_paper: bool,
    /// Only the paper scene with every grain moving, on this path (for
    /// profiles and A/B timing of one path).
    #[arg(long, value_enum, value_name = "PATH")]
    pub only: Option<MovingPath>,
    /// The peer's benchmark script (LAMMPS, `bench.sh`), run after our
    /// figures, side by side on the same machine, if `lmp` is installed.
    #[arg(long, value_name = "SCRIPT")]
    pub peer: Option<PathBuf>,
    /// Steps per repeat of the peer's runs.
    #[arg(long, default_value_t = 20000)]
    pub peer_steps: u64,
    /// LAMMPS variables of the peer's timed runs (default: its dynamic
    /// variant, V0 x 100, in which every grain moves).
    #[arg(long, value_name = "VARS", default_value = "-var V0 0.27")]
    pub peer_vars: String,
    /// Writable folder for the peer's packing, logs and results [default:
    /// `peer` in the cache folder].
    #[arg(long, value_name = "DIR")]
    pub peer_out: Option<PathBuf>,
    /// Where initial packings are cached.
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Print the figures as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

impl From<LawName> for ContactLaw {
    fn from(l: LawName) -> ContactLaw {
        match l {
            LawName::Cylinder => ContactLaw::Cylinder,
            LawName::Hooke => ContactLaw::Hooke,
            LawName::Hertz => ContactLaw::Hertz,
        }
    }
}
