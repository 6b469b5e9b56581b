//! The command line: subcommands and their flags, nothing else.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Simulation campaigns of a disk intruder dragged through a 2D granular layer.
#[derive(Debug, Parser)]
#[command(name = "grainsweep", version, about)]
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
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Seconds a job's lease lasts without a heartbeat; a job whose lease has
    /// expired is taken over by the next run.
    #[arg(long, default_value_t = 30.0)]
    pub lease_seconds: f64,
    /// Run failed and unstable jobs again.
    #[arg(long)]
    pub retry_failed: bool,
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
}

/// Flags of `grainsweep status`.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The SQLite database.
    #[arg(long, default_value = "grainsweep.sqlite")]
    pub db: PathBuf,
    /// Only this campaign.
    #[arg(long)]
    pub campaign: Option<String>,
}

/// What `grainsweep report` prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ReportFormat {
    /// Aligned tables and a compact heat map.
    Text,
    /// The Markdown report (without figures).
    Markdown,
    /// Every table as CSV, one after the other.
    Csv,
    /// One JSON document with every table.
    Json,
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
    /// Also write report.md with SVG plots, and every table as CSV and JSON, to this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Show the time series of this job (an id of the campaign).
    #[arg(long, value_name = "ID", conflicts_with = "v0_mm_s")]
    pub job: Option<String>,
    /// Show the time series of the base job (lowest seed) at this intruder speed [mm/s]
    /// [default: with --out, the base jobs at every speed are plotted].
    #[arg(long = "v0-mm-s", value_name = "MM_PER_S")]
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
    /// Set a model coefficient, e.g. --set mu_gg=0.9 (repeatable; keys of MODEL.md §3).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Travel between two stored samples, in mm.
    #[arg(long = "sample-mm", value_name = "MM", default_value_t = 0.1)]
    pub sample_mm: f64,
    /// Where initial packings are cached [default: $XDG_CACHE_HOME/grainsweep or ~/.cache/grainsweep].
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Threads for the job's stages (the result does not depend on it).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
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
    #[arg(long, value_name = "MM", default_value_t = 0.5)]
    pub compare_mm: f64,
    /// Travel of the active-set run on the paper scene, in mm.
    #[arg(long, value_name = "MM", default_value_t = 4.0)]
    pub paper_travel_mm: f64,
    /// Stretch of travel over which the awake fraction is reported, in mm.
    #[arg(long, value_name = "MM", default_value_t = 1.0)]
    pub segment_mm: f64,
    /// Also run the paper travel with this spin threshold, in rad/s, and
    /// report its cost and drag error against the exact active set.
    #[arg(long, value_name = "RAD_PER_S", default_value_t = 0.0)]
    pub sleep_spin: f64,
    /// Also run the paper travel with this wake-force threshold, in N.
    #[arg(long, value_name = "N", default_value_t = 0.0)]
    pub wake_force: f64,
    /// Steps per repeat on the driven scene.
    #[arg(long, default_value_t = 5000)]
    pub driven_steps: u64,
    /// Steps per repeat of the paper scene with every grain moving (plain
    /// loops on one and two threads, and the awake grains' lists).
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
