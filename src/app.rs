//! Wires the subcommands to the engine; errors get their context here.

use crate::bench;
use crate::campaign::runner::{self, RunError, RunOptions};
use crate::campaign::spec::{self, SpecError};
use crate::cli::{
    BenchArgs, CheckArgs, Cli, Command, ForgetArgs, LawName, MergeArgs, MovingPath, ReportArgs,
    ReportFormat, ResetFailedArgs, RunArgs, SceneName, SeriesX, SimArgs, SlurmArgs, StabilityArgs,
    StatusArgs,
};
use crate::domain::{JobState, Role};
use crate::engine::active::SleepThresholds;
use crate::engine::contact_law::ContactLaw;
use crate::engine::packing::Packing;
use crate::engine::{packing, EngineError, Scene, SimConfig, Summary, World};
use crate::report::{self, ReportError, SeriesChoice};
use crate::store::merge::MergeError;
use crate::store::{JobStatus, Store, StoreError};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A problem with what the user asked for (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    init_logging();
    match cli.command {
        Command::Sim(args) => sim(args),
        Command::Bench(args) => bench_command(args),
        Command::Run(args) => run_command(args),
        Command::Check(args) => check_command(args),
        Command::Status(args) => status_command(args),
        Command::Report(args) => report_command(args),
        Command::Forget(args) => forget_command(args),
        Command::ResetFailed(args) => reset_failed_command(args),
        Command::Slurm(args) => slurm_command(args),
        Command::Merge(args) => merge_command(args),
        Command::Stability(args) => stability_command(args),
    }
}

/// A run stopped by a signal (exit code 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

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

/// A campaign run in which jobs ended unstable (exit code 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UnstableJobs(pub String);

/// Jobs of a run that failed for another reason (exit code 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct FailedJobs(pub String);

/// Refuse a --db whose directory does not exist, with one message naming it.
fn check_db_directory(db: &std::path::Path) -> Result<()> {
    match crate::store::missing_directory(db) {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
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

impl From<LawName> for ContactLaw {
    fn from(l: LawName) -> ContactLaw {
        match l {
            LawName::Cylinder => ContactLaw::Cylinder,
            LawName::Hooke => ContactLaw::Hooke,
            LawName::Hertz => ContactLaw::Hertz,
        }
    }
}

/// Where packings are cached when no directory is given.
pub fn default_cache_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(dir).join("grainsweep");
    }
    if let Some(home) = std::env::var_os("HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(home).join(".cache").join("grainsweep");
    }
    PathBuf::from(".grainsweep-cache")
}

/// The configuration `sim` runs, from its flags; every problem is reported together.
pub fn sim_config(args: &SimArgs) -> Result<SimConfig> {
    let scene = match args.scene {
        SceneName::Small => Scene::small(),
        SceneName::Paper => Scene::paper(),
    };
    let default_travel = match args.scene {
        SceneName::Small => 0.010,
        SceneName::Paper => scene.full_travel(),
    };
    let v0 = args.v0_mm_s.unwrap_or(2.7) * 1e-3;
    let mut config = SimConfig::new(scene, v0, args.seed);
    config.travel = args.travel_mm.map(|t| t * 1e-3).unwrap_or(default_travel);
    if let Some(dt) = args.dt {
        config.numerics.dt = dt;
    }
    config.numerics.law = args.law.into();
    config.numerics.sample_interval = args.sample_mm * 1e-3;
    config.numerics.sleep.spin = args.sleep_spin;
    config.numerics.sleep.wake_force = args.wake_force;
    config.numerics.stiffness_scale = args.stiffness_scale;
    config.numerics.inertia_scale = args.inertia_scale;
    config.numerics.full_travel = args.full_travel;
    let mut problems = Vec::new();
    for kv in &args.set {
        let Some((key, value)) = kv.split_once('=') else {
            problems.push(format!(
                "--set {kv}: expected KEY=VALUE, e.g. --set mu_gg=0.9"
            ));
            continue;
        };
        if let Some(option) = key.trim().strip_prefix("model.") {
            if let Err(m) = config.model.set(option, value.trim()) {
                problems.push(format!("--set {kv}: {m}"));
            }
            continue;
        }
        match value.trim().parse::<f64>() {
            Ok(v) => {
                if let Err(m) = config.coefficients.set(key.trim(), v) {
                    problems.push(format!("--set {kv}: {m}"));
                }
            }
            Err(_) => problems.push(format!("--set {kv}: '{value}' is not a number")),
        }
    }
    if let Err(EngineError::InvalidConfig(p)) = config.validate() {
        problems.extend(p.into_iter().map(|m| match m.split_once(':') {
            // The flags speak in mm and mm/s, the engine in SI.
            Some(("v0", _)) => format!(
                "--v0-mm-s: {} must be a positive speed in mm/s",
                config.v0 * 1e3
            ),
            Some(("travel", _)) => format!(
                "--travel-mm: {} mm must be positive and at most the scene's full travel {} mm",
                config.travel * 1e3,
                config.scene.full_travel() * 1e3
            ),
            Some(("dt", rest)) => format!("--dt:{rest}"),
            Some(("sleep.spin", rest)) => format!("--sleep-spin:{rest}"),
            Some(("sleep.wake_force", rest)) => format!("--wake-force:{rest}"),
            Some(("stiffness_scale", rest)) => format!("--stiffness-scale:{rest}"),
            Some(("inertia_scale", rest)) => format!("--inertia-scale:{rest}"),
            _ => m,
        }));
    }
    if args.threads == 0 {
        problems.push("--threads: 0 threads cannot run anything; give 1 or more".into());
    }
    if !problems.is_empty() {
        return Err(UsageError(format!("invalid flags:\n  - {}", problems.join("\n  - "))).into());
    }
    Ok(config)
}

/// The configuration of stored job `id` and, when the database holds it,
/// its initial packing (read only).
fn stored_job(id: &str, db: &std::path::Path) -> Result<(SimConfig, Option<Packing>)> {
    check_db_directory(db)?;
    let store = Store::open_read_only(db)?;
    let Some(config_json) = store.job_config(id)? else {
        return Err(UsageError(format!(
            "--job: no job '{id}' in {}; the report's jobs table lists them",
            db.display()
        ))
        .into());
    };
    let config: SimConfig = serde_json::from_str(&config_json)
        .with_context(|| format!("the stored configuration of job {id} does not parse"))?;
    let key = packing::scene_key(&config.scene);
    let stored = match store.packing(key, config.seed)? {
        Some(bytes) => Packing::decode(&bytes).ok(),
        None => None,
    };
    Ok((config, stored))
}

fn sim(args: SimArgs) -> Result<()> {
    let (config, stored_packing) = match &args.job {
        Some(id) => {
            let (config, packing) = stored_job(id, &args.db)?;
            eprintln!(
                "job {id} of {}: its stored configuration",
                args.db.display()
            );
            (config, packing)
        }
        None => (sim_config(&args)?, None),
    };
    if args.threads == 0 {
        return Err(
            UsageError("--threads: 0 threads cannot run anything; give 1 or more".into()).into(),
        );
    }
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let packing = match stored_packing {
        Some(p) => p,
        None => initial_packing(&config, &cache)?,
    };
    let mut world = World::new(config, &packing)?;
    world.set_threads(args.threads)?;
    world.set_active_set(!args.integrate_all);
    let crit = world.critical_step();
    let cfg = world.config();
    let network = world.network_step();
    eprintln!(
        "{} grains, V0 = {} mm/s, travel {} mm, {} law: dt = {:.3e} s, critical step {:.3e} s ({}), dt/dt_crit = {:.3}, {} steps",
        world.grains().len(),
        cfg.v0 * 1e3,
        cfg.travel * 1e3,
        cfg.numerics.law,
        cfg.numerics.dt,
        crit.dt,
        crit.limited_by,
        cfg.numerics.dt / crit.dt,
        world.total_steps()
    );
    eprintln!(
        "contact network at the start: critical step {:.3e} s (stiffest mode, zeta = {:.2}), bound {:.3e} s; {} contacts, up to {} on one grain",
        network.dt,
        network.zeta,
        network.dt_bound,
        network.contacts,
        network.max_coordination
    );

    let bar = ProgressBar::new(world.total_steps());
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} {percent:>3}% {msg} ETA {eta}")
            .expect("valid template"),
    );
    let t0 = Instant::now();
    let mut last_draw = Instant::now();
    let chunk = 1000;
    while !world.is_finished() {
        world.advance(chunk)?;
        if last_draw.elapsed() > Duration::from_millis(200) {
            bar.set_position(world.step_index());
            bar.set_message(format!(
                "{:.2}/{:.2} mm",
                world.travel() * 1e3,
                world.config().travel * 1e3
            ));
            last_draw = Instant::now();
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let summary = world.summary(wall);
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", summary_text(&summary));
    }
    Ok(())
}

/// The initial packing of a configuration, from the cache or built (and cached).
fn initial_packing(config: &SimConfig, cache: &std::path::Path) -> Result<Packing> {
    let scene = &config.scene;
    let cached = packing::cache_path(cache, scene, config.seed).exists();
    if !cached {
        eprintln!(
            "building the initial packing of {} grains (seed {}), cached in {}",
            scene.grain_count(),
            config.seed,
            cache.display()
        );
    }
    let t_pack = Instant::now();
    let packing = packing::load_or_build(scene, config.seed, cache).context("initial packing")?;
    if !cached {
        eprintln!(
            "packing done in {:.1} s ({} FIRE iterations, largest overlap {:.2e} m)",
            t_pack.elapsed().as_secs_f64(),
            packing.iterations,
            packing.max_overlap
        );
    }
    Ok(packing)
}

/// The summary as aligned lines for the terminal.
pub fn summary_text(s: &Summary) -> String {
    let mut out = String::new();
    let mut line = |k: &str, v: String| out.push_str(&format!("{k:<28} {v}\n"));
    line(
        "drag <F> in ROI",
        format!(
            "{:.6e} N  (std {:.3e}, min {:.3e}, max {:.3e}; {} steps)",
            s.drag_mean, s.drag_std, s.drag_min, s.drag_max, s.samples
        ),
    );
    line(
        "intruder plate friction",
        format!("{:.6e} N", s.intruder_basal_friction),
    );
    line("pull (drag + plate)", format!("{:.6e} N", s.pull_mean));
    line("lift <F_y> in ROI", format!("{:.3e} N", s.lift_mean));
    line(
        "cell: Z, rho",
        format!(
            "{:.4}, {:.4}  (non-rattlers {:.1}, rattlers {:.1})",
            s.z_mean, s.rho_mean, s.nonrattlers_mean, s.rattlers_mean
        ),
    );
    line(
        "ROI: Z, rho",
        format!(
            "{:.4}, {:.4}  (non-rattlers {:.1}, rattlers {:.1})",
            s.roi_z_mean, s.roi_rho_mean, s.roi_nonrattlers_mean, s.roi_rattlers_mean
        ),
    );
    line(
        "held by the plate",
        format!(
            "{:.1} % of grains (mean over samples)",
            100.0 * s.held_fraction_mean
        ),
    );
    line(
        "time step",
        format!(
            "{:.3e} s = {:.4} dt_crit ({:.3e} s), {:.4} Rayleigh time",
            s.dt,
            s.dt_over_critical,
            s.dt_critical,
            s.dt / s.dt_rayleigh
        ),
    );
    line(
        "contact network",
        format!(
            "critical step {:.3e} s (smallest at the rebuilds; bound {:.3e} s), up to {} contacts on a grain, {:.2} % chattering at most",
            s.dt_network,
            s.dt_network_bound,
            s.max_coordination,
            100.0 * s.chatter_fraction
        ),
    );
    line(
        "cost",
        format!(
            "{} steps x {} grains in {:.2} s = {:.3e} particle-steps/s ({} neighbor rebuilds)",
            s.steps, s.grains, s.wall_seconds, s.particle_steps_per_second, s.neighbor_rebuilds
        ),
    );
    line(
        "active set",
        format!(
            "{:.1} % of grain-steps integrated = {:.3e} integrated particle-steps/s",
            100.0 * s.awake_fraction,
            s.integrated_particle_steps_per_second
        ),
    );
    out
}

fn bench_command(args: BenchArgs) -> Result<()> {
    for (name, v) in [
        ("--compare-mm", args.compare_mm),
        ("--paper-travel-mm", args.paper_travel_mm),
        ("--segment-mm", args.segment_mm),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(UsageError(format!("{name}: {v} must be a positive travel in mm")).into());
        }
    }
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let mut figures = Vec::new();
    let mut active = None;
    let paths = [
        (MovingPath::Plain, 1, false),
        (MovingPath::Two, 2, false),
        (MovingPath::Lists, 1, true),
    ];
    if let Some(only) = args.only {
        let moving =
            bench::paper_driven_world(ContactLaw::Cylinder, &cache).context("paper scene")?;
        let (_, threads, lists) = paths.into_iter().find(|p| p.0 == only).expect("listed");
        let f = measure_moving(&moving, threads, lists, &args)?;
        println!(
            "paper scene, every grain moving, {threads} thread(s), lists {lists}: {:.3e} p-steps/s (median of {}, {} steps)",
            f.particle_steps_per_second, f.repeats, f.steps
        );
        return Ok(());
    }
    if !args.skip_paper {
        let world = bench::paper_world(ContactLaw::Cylinder, SleepThresholds::default(), &cache)
            .context("paper scene")?;
        let thresholds = SleepThresholds {
            spin: args.sleep_spin,
            wake_force: args.wake_force,
        };
        let problems = thresholds.problems();
        if !problems.is_empty() {
            return Err(UsageError(problems.join("; ")).into());
        }
        let approximate = if thresholds.is_exact() {
            None
        } else {
            Some(bench::paper_world(
                ContactLaw::Cylinder,
                thresholds,
                &cache,
            )?)
        };
        let dt = world.config().numerics.dt;
        let v0 = world.config().v0;
        let compare_steps = (args.compare_mm * 1e-3 / v0 / dt).ceil() as u64;
        eprintln!(
            "paper scene (7924 grains, V0 = 2.7 mm/s, cylinder law): active set against every grain over {} mm ({} steps) x {} repeats, then {} mm of travel",
            args.compare_mm, compare_steps, args.repeats, args.paper_travel_mm
        );
        active = Some(bench::active_set(
            &world,
            approximate.as_ref(),
            compare_steps,
            args.repeats,
            args.paper_travel_mm * 1e-3,
            args.segment_mm * 1e-3,
        )?);
        eprintln!(
            "paper scene, every grain integrated: {} steps x {} repeats",
            args.paper_steps, args.repeats
        );
        let mut w = world.clone();
        w.set_active_set(false);
        figures.push(bench::measure(
            "paper-all",
            &w,
            args.paper_steps,
            args.repeats,
        )?);
        let moving =
            bench::paper_driven_world(ContactLaw::Cylinder, &cache).context("paper scene")?;
        for (_, threads, lists) in paths {
            figures.push(measure_moving(&moving, threads, lists, &args)?);
        }
    }
    for law in ContactLaw::ALL {
        eprintln!(
            "driven scene (small, every grain moving, {law} law): {} steps x {} repeats",
            args.driven_steps, args.repeats
        );
        let world = bench::driven_world(law, &cache).context("driven scene")?;
        figures.push(bench::measure(
            "driven",
            &world,
            args.driven_steps,
            args.repeats,
        )?);
    }
    if let Some(driven) = figures
        .iter()
        .find(|f| f.scene == "driven" && f.law == ContactLaw::Cylinder)
    {
        let record = serde_json::json!({
            "particle_steps_per_second": driven.particle_steps_per_second,
            "scene": "driven",
            "law": "cylinder",
        });
        if std::fs::create_dir_all(&cache).is_ok() {
            let _ = std::fs::write(throughput_file(&cache), record.to_string());
        }
    }
    let peer = match &args.peer {
        Some(script) if lammps_installed() => {
            let out = args.peer_out.clone().unwrap_or_else(|| cache.join("peer"));
            eprintln!(
                "peer (LAMMPS): {} {} steps x {} repeats on 1 and 2 ranks, output in {}",
                args.peer_vars,
                args.peer_steps,
                args.repeats,
                out.display()
            );
            Some(
                bench::peer(script, &out, args.peer_steps, args.repeats, &args.peer_vars)
                    .map_err(anyhow::Error::msg)?,
            )
        }
        Some(_) => {
            eprintln!("peer: LAMMPS (lmp) is not installed; skipped");
            None
        }
        None => None,
    };
    if args.json {
        let all = serde_json::json!({"throughput": figures, "active_set": active, "peer": peer});
        println!("{}", serde_json::to_string_pretty(&all)?);
        return Ok(());
    }
    if let Some(a) = &active {
        println!(
            "active set, paper scene, V0 = {} mm/s, dt = {:.2e} s, first {:.2} mm (median of {}):",
            a.v0 * 1e3,
            a.dt,
            a.compare_travel * 1e3,
            args.repeats
        );
        println!(
            "  every grain {:.3} s, active set {:.3} s: speed-up {:.1}x, same final state bit for bit: {}",
            a.all_seconds,
            a.active_seconds,
            a.speedup,
            if a.identical { "yes" } else { "NO" }
        );
        println!(
            "  {:>15} {:>8} {:>9} {:>14} {:>20}",
            "travel mm", "awake %", "wall s", "p-steps/s", "integrated p-steps/s"
        );
        print_segments(&a.segments);
        println!(
            "  full travel: {} steps, about {} at the last stretch's pace",
            a.full_travel_steps,
            human_duration(a.full_travel_seconds_estimate)
        );
        if let Some(p) = &a.approximate {
            println!(
                "  with sleep thresholds spin {} rad/s, wake force {} N: {:.2} s against {:.2} s exact ({:.2}x); drag error over the samples: rms {:.2e} of the rms drag, max {:.2e} N",
                p.thresholds.spin,
                p.thresholds.wake_force,
                p.approximate_seconds,
                p.exact_seconds,
                p.exact_seconds / p.approximate_seconds,
                p.drag_rms_error,
                p.drag_max_error
            );
            print_segments(&p.segments);
        }
        println!();
    }
    println!(
        "{:<12} {:<9} {:>6} {:>7} {:>7} {:>14} {:>23}  ns per particle-step: predict / neighbors / forces / kick / observe",
        "scene", "law", "grains", "threads", "steps", "p-steps/s", "range"
    );
    for f in &figures {
        let c = f.stage_ns_per_particle_step;
        println!(
            "{:<12} {:<9} {:>6} {:>7} {:>7} {:>14.3e} {:>11.3e}-{:<11.3e}  {:.1} / {:.1} / {:.1} / {:.1} / {:.1}",
            f.scene,
            f.law.name(),
            f.grains,
            f.threads,
            f.steps,
            f.particle_steps_per_second,
            f.particle_steps_per_second_range.0,
            f.particle_steps_per_second_range.1,
            c.predict,
            c.neighbors,
            c.forces,
            c.kick,
            c.observe
        );
    }
    println!("(medians of {} repeats)", args.repeats);
    if let Some(p) = &peer {
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
        println!(
            "peer (LAMMPS, {}, {} steps, median of {}): 1 rank {} p-steps/s, 2 ranks {} p-steps/s",
            p.variables,
            p.steps,
            p.repeats,
            show(p.one_rank),
            show(p.two_ranks)
        );
        if let Some(ours) = figures.iter().find(|f| f.scene == "paper-moving") {
            if let Some(one) = p.one_rank {
                println!(
                    "  paper-moving on one thread / peer on one rank: {:.2}x",
                    ours.particle_steps_per_second / one
                );
            }
        }
    }
    Ok(())
}

/// The paper scene with every grain moving on `threads` threads, on the
/// awake grains' lists or not.
fn measure_moving(
    moving: &World,
    threads: usize,
    lists: bool,
    args: &BenchArgs,
) -> Result<bench::BenchFigure> {
    eprintln!(
        "paper scene, every grain moving, {threads} thread(s){}: {} steps x {} repeats",
        if lists { ", awake grains' lists" } else { "" },
        args.paper_driven_steps,
        args.repeats
    );
    let mut w = moving.clone();
    w.set_active_set(false);
    w.set_threads(threads)?;
    w.set_lists_always(lists);
    let name = if lists { "paper-lists" } else { "paper-moving" };
    Ok(bench::measure(
        name,
        &w,
        args.paper_driven_steps,
        args.repeats,
    )?)
}

/// Whether the peer's code (LAMMPS, `lmp`) is on the PATH.
fn lammps_installed() -> bool {
    std::process::Command::new("lmp")
        .arg("-h")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// One line per stretch of travel of an active-set run.
fn print_segments(segments: &[bench::TravelSegment]) {
    for s in segments {
        println!(
            "  {:>6.2} - {:<6.2} {:>8.2} {:>9.2} {:>14.3e} {:>20.3e}",
            s.travel.0 * 1e3,
            s.travel.1 * 1e3,
            100.0 * s.awake_fraction,
            s.wall_seconds,
            s.particle_steps_per_second,
            s.integrated_particle_steps_per_second
        );
    }
}

/// Where `bench` leaves its last throughput figure for `check`.
fn throughput_file(cache: &std::path::Path) -> PathBuf {
    cache.join("throughput.json")
}

fn run_command(args: RunArgs) -> Result<()> {
    let spec = spec::load(&args.spec)?;
    check_db_directory(&args.db)?;
    if !(args.lease_seconds.is_finite() && args.lease_seconds > 0.0) {
        return Err(UsageError(format!(
            "--lease-seconds: {} must be a positive number of seconds",
            args.lease_seconds
        ))
        .into());
    }
    if !(args.progress_seconds.is_finite() && args.progress_seconds >= 0.0) {
        return Err(UsageError(format!(
            "--progress-seconds: {} must be a number of seconds, 0 or more",
            args.progress_seconds
        ))
        .into());
    }
    let workers = match args.jobs {
        Some(0) => {
            return Err(
                UsageError("--jobs: 0 workers cannot run anything; give 1 or more".into()).into(),
            )
        }
        Some(n) => n,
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
        lease_seconds: args.lease_seconds,
        retry_failed: args.retry_failed,
        progress_seconds: args.progress_seconds,
        shard: args.shard,
    };
    let t0 = Instant::now();
    let outcome = runner::run(&spec, &options, &stop).with_context(|| {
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

fn check_command(args: CheckArgs) -> Result<()> {
    let spec = spec::load(&args.spec)?;
    check_db_directory(&args.db)?;
    // `auto` prefers the studies of the database (read only), as `run` does.
    let studies = match (spec.auto, args.db.exists()) {
        (Some(_), true) => {
            let store = Store::open_read_only(&args.db)?;
            crate::campaign::runner::studies_for_auto(&store)?
        }
        _ => crate::accuracy::shipped(),
    };
    let jobs = crate::campaign::expand::expand_with(&spec, &studies);
    let scene = &spec.scene.scene;
    println!(
        "campaign '{}': scene {} ({} grains, cell {:.3} mm, phi = {}), travel {} mm",
        spec.name,
        spec.scene.label,
        scene.grain_count(),
        scene.box_side() * 1e3,
        scene.packing_fraction,
        spec.travel * 1e3
    );
    println!("{} jobs", jobs.len());
    let mut by_velocity: Vec<(f64, usize)> = Vec::new();
    for j in &jobs {
        match by_velocity.iter_mut().find(|(v, _)| *v == j.config.v0) {
            Some((_, n)) => *n += 1,
            None => by_velocity.push((j.config.v0, 1)),
        }
    }
    let list: Vec<String> = by_velocity
        .iter()
        .map(|(v, n)| format!("{} mm/s: {n}", v * 1e3))
        .collect();
    println!("  by velocity:    {}", list.join(", "));
    let mut by_role: Vec<(String, usize)> = Vec::new();
    for j in &jobs {
        for r in &j.roles {
            let label = match &r.role {
                Role::Base => "base".to_string(),
                Role::OneAtATime { coefficient, level } => format!("{coefficient}={level}"),
                Role::Variant { option, choice } => format!("model.{option}={choice}"),
                grid @ Role::Grid { .. } => format!("grid {}", grid.columns().3),
                Role::Alternative { name, .. } => format!("alternative '{name}'"),
            };
            match by_role.iter_mut().find(|(l, _)| *l == label) {
                Some((_, n)) => *n += 1,
                None => by_role.push((label, 1)),
            }
        }
    }
    let list: Vec<String> = by_role.iter().map(|(l, n)| format!("{l}: {n}")).collect();
    println!("  by variation:   {}", list.join(", "));
    let seeds: Vec<String> = spec.sweep.seeds.iter().map(|s| s.to_string()).collect();
    println!(
        "  seeds:          {} ({} per point)",
        seeds.join(", "),
        seeds.len()
    );
    if spec.sweep.dts.len() > 1 || spec.sweep.laws.len() > 1 {
        let dts: Vec<String> = spec.sweep.dts.iter().map(|d| format!("{d:e}")).collect();
        let laws: Vec<&str> = spec.sweep.laws.iter().map(|l| l.name()).collect();
        println!(
            "  numerics:       dt {} s; laws {}",
            dts.join(", "),
            laws.join(", ")
        );
    }
    let particle_steps: f64 = jobs
        .iter()
        .map(|j| j.config.scene.grain_count() as f64 * j.config.run_steps() as f64)
        .sum();
    let whole_travel: f64 = jobs
        .iter()
        .map(|j| j.config.scene.grain_count() as f64 * j.config.step_count() as f64)
        .sum();
    for line in crate::campaign::auto::check_lines(&spec, &jobs, &studies) {
        println!("{line}");
    }
    println!("cost: {particle_steps:.3e} particle-steps");
    if whole_travel > particle_steps {
        println!(
            "  jobs end when the intruder leaves the region of interest: {:.1} % fewer than the whole travel's {whole_travel:.3e} (numerics.full_travel: true runs it all)",
            100.0 * (1.0 - particle_steps / whole_travel)
        );
    }
    if let Some(n) = args.shards {
        if n == 0 {
            return Err(UsageError(
                "--shards: 0 shards cannot hold any job; give 1 or more".into(),
            )
            .into());
        }
        print!("{}", shard_table(&jobs, n));
    }
    // Read only: `check` never creates, migrates or writes a database.
    let from_db = if args.db.exists() {
        match Store::open_read_only(&args.db) {
            Ok(store) => store.measured_throughput().ok().flatten(),
            Err(e) => {
                eprintln!("note: no throughput from the database: {e}");
                None
            }
        }
    } else {
        None
    };
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let from_bench = std::fs::read_to_string(throughput_file(&cache))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["particle_steps_per_second"].as_f64());
    let workers = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    match from_db
        .map(|t| (t, "median of the finished jobs in the database"))
        .or(from_bench.map(|t| (t, "last `grainsweep bench`")))
    {
        Some((rate, source)) => {
            let one = particle_steps / rate;
            println!(
                "time: about {} on one core, {} with {workers} jobs side by side ({rate:.2e} particle-steps/s, {source})",
                human_duration(one),
                human_duration(one / workers.min(jobs.len()).max(1) as f64)
            );
        }
        None => {
            println!("time: no throughput measured yet; run `grainsweep bench` for an estimate")
        }
    }
    println!("no problems found");
    Ok(())
}

/// Seconds as a short human duration.
pub fn human_duration(seconds: f64) -> String {
    if seconds < 120.0 {
        format!("{seconds:.0} s")
    } else if seconds < 7200.0 {
        format!("{:.1} min", seconds / 60.0)
    } else if seconds < 172_800.0 {
        format!("{:.1} h", seconds / 3600.0)
    } else {
        format!("{:.1} days", seconds / 86_400.0)
    }
}

/// A report error as the CLI reports it: usage errors exit with 2.
fn report_error(e: ReportError) -> anyhow::Error {
    if e.is_usage() {
        UsageError(e.to_string()).into()
    } else {
        e.into()
    }
}

/// The one table `report --format csv --table NAME` prints.
fn csv_table(data: &report::ReportData, name: Option<&str>) -> Result<String> {
    let tables = report::tables::all(data);
    let names: Vec<&str> = tables.iter().map(|t| t.name.as_str()).collect();
    let Some(name) = name else {
        return Err(UsageError(format!(
            "--format csv: a CSV file holds one table; choose it with --table NAME (this report has: {}), or write them all with --out DIR",
            names.join(", ")
        ))
        .into());
    };
    match tables.iter().find(|t| t.name == name) {
        Some(t) => Ok(report::csv::table(t)),
        None => Err(UsageError(format!(
            "--table: no table '{name}' in this report (it has: {})",
            names.join(", ")
        ))
        .into()),
    }
}

fn report_command(args: ReportArgs) -> Result<()> {
    check_db_directory(&args.db)?;
    let series = match (&args.job, args.v0_mm_s) {
        (Some(id), _) => SeriesChoice::Job(id.clone()),
        (None, Some(v)) if v.is_finite() && v > 0.0 => SeriesChoice::BaseAt(v * 1e-3),
        (None, Some(v)) => {
            return Err(
                UsageError(format!("--v0-mm-s: {v} must be a positive speed in mm/s")).into(),
            )
        }
        (None, None) => SeriesChoice::BaseAtEveryVelocity,
    };
    let mut data =
        report::generate(&args.db, args.campaign.as_deref(), &series).map_err(report_error)?;
    data.series_axis = match args.series_x {
        SeriesX::Time => report::SeriesAxis::Time,
        SeriesX::Position => report::SeriesAxis::Position,
    };
    if args.table.is_some() && args.format != ReportFormat::Csv {
        return Err(UsageError("--table: only with --format csv".into()).into());
    }
    match args.format {
        ReportFormat::Text => print!("{}", report::render(&data, report::Format::Text)),
        ReportFormat::Markdown => print!("{}", report::render(&data, report::Format::Markdown)),
        ReportFormat::Json => print!("{}", report::render(&data, report::Format::Json)),
        ReportFormat::Csv => print!("{}", csv_table(&data, args.table.as_deref())?),
    }
    if let Some(dir) = &args.out {
        let files = report::write_dir(&data, dir).map_err(report_error)?;
        eprintln!(
            "wrote {} files to {}: open {}",
            files.len(),
            dir.display(),
            dir.join("report.md").display()
        );
    }
    Ok(())
}

fn status_command(args: StatusArgs) -> Result<()> {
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
struct StatusOne {
    db: PathBuf,
    campaign: Option<String>,
}

fn status_one(args: StatusOne) -> Result<()> {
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

/// An existing grainsweep database for a command that writes (it is
/// migrated, but never created: these commands change what is there).
fn open_existing(db: &std::path::Path) -> Result<Store> {
    // The read-only open refuses missing, empty, foreign and newer files.
    drop(Store::open_read_only(db)?);
    Ok(Store::open(db)?)
}

/// The campaign `name` of the store, or a usage error listing the others.
fn known_campaign(store: &Store, db: &std::path::Path, name: &str) -> Result<i64> {
    match store.campaign_id(name)? {
        Some(id) => Ok(id),
        None => {
            let names = store.campaign_names()?;
            Err(UsageError(format!(
                "no campaign '{name}' in {} (it has: {})",
                db.display(),
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ))
            .into())
        }
    }
}

fn forget_command(args: ForgetArgs) -> Result<()> {
    let mut store = open_existing(&args.db)?;
    let id = known_campaign(&store, &args.db, &args.campaign)?;
    let orphans = store.forget_campaign(id)?;
    println!(
        "campaign '{}' forgotten; its jobs and results stay in {} ({orphans} now in no campaign; a spec that asks for them again reuses them)",
        args.campaign,
        args.db.display()
    );
    Ok(())
}

fn reset_failed_command(args: ResetFailedArgs) -> Result<()> {
    let mut store = open_existing(&args.db)?;
    let ids = match &args.campaign {
        Some(name) => vec![known_campaign(&store, &args.db, name)?],
        None => store.campaign_ids()?,
    };
    let mut n = 0;
    for id in ids {
        n += store.retry_failed(id)?;
    }
    println!(
        "{n} job(s) put back to pending: the next `grainsweep run` of their campaign runs them (from their last checkpoint, if any)"
    );
    Ok(())
}

/// The shards' jobs and cost, as `check --shards N` prints them.
fn shard_table(jobs: &[crate::campaign::expand::Job], n: usize) -> String {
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

fn slurm_command(args: SlurmArgs) -> Result<()> {
    let spec = spec::load(&args.spec)?;
    let mut problems = Vec::new();
    if args.shards == 0 {
        problems.push("--shards: 0 shards cannot hold any job; give 1 or more".to_string());
    }
    if args.cpus_per_task == 0 {
        problems.push("--cpus-per-task: 0 CPUs cannot run anything; give 1 or more".to_string());
    }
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
        shards: args.shards,
        time: args.time.clone(),
        partition: args.partition.clone(),
        cpus_per_task: args.cpus_per_task,
        signal_seconds: args.signal_seconds,
    };
    let path = script.path();
    std::fs::write(&path, script.render())
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "campaign '{}': {} jobs in {} shard(s); wrote {}",
        spec.name,
        jobs.len(),
        args.shards,
        path.display()
    );
    if args.shards > jobs.len() {
        eprintln!(
            "note: {} shard(s) will have no job ({} jobs for {} shards)",
            args.shards - jobs.len(),
            jobs.len(),
            args.shards
        );
    }
    eprint!("{}", shard_table(&jobs, args.shards));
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

fn merge_command(args: MergeArgs) -> Result<()> {
    let report = crate::store::merge::merge(&args.out, &args.shards)?;
    eprintln!(
        "merged {} shard(s) into {}: {} new campaign(s), {} job(s) new or advanced, {} result(s), {} sample(s), {} checkpoint(s) of unfinished jobs",
        report.shards,
        args.out.display(),
        report.campaigns,
        report.jobs,
        report.results,
        report.samples,
        report.checkpoints
    );
    status_one(StatusOne {
        db: args.out,
        campaign: None,
    })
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

fn stability_command(args: StabilityArgs) -> Result<()> {
    use crate::engine::scene::{coefficient_value_problem, CoefficientKind};
    use crate::stability_map::{self, MapOptions};
    let mut problems = Vec::new();
    for &e in &args.e {
        if let Some(m) = coefficient_value_problem(CoefficientKind::Restitution, e) {
            problems.push(format!("--e: {m}"));
        }
    }
    for &mu in &args.mu {
        if let Some(m) = coefficient_value_problem(CoefficientKind::Friction, mu) {
            problems.push(format!("--mu: {m}"));
        }
    }
    for &scale in &args.stiffness_scale {
        if !(scale.is_finite() && scale > 0.0) {
            problems.push(format!(
                "--stiffness-scale: {scale} must be a positive factor"
            ));
        }
    }
    if args.steps == 0 {
        problems.push("--steps: a trial needs at least one step".into());
    }
    if !problems.is_empty() {
        return Err(UsageError(format!("invalid flags:\n  - {}", problems.join("\n  - "))).into());
    }
    let options = MapOptions {
        laws: if args.law.is_empty() {
            ContactLaw::ALL.to_vec()
        } else {
            args.law.iter().map(|&l| l.into()).collect()
        },
        restitutions: args.e.clone(),
        frictions: args.mu.clone(),
        stiffness_scales: args.stiffness_scale.clone(),
        steps: args.steps,
        halvings: args.halvings,
    };
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let total = options.laws.len()
        * options.restitutions.len()
        * options.frictions.len()
        * options.stiffness_scales.len();
    let mut done = 0;
    let t0 = Instant::now();
    let points = stability_map::map(&options, &cache, |p| {
        done += 1;
        eprintln!(
            "[{done}/{total}] {} e = {} mu = {} E x {}: stable up to {:.3e} s (estimate {:.3e} s), {} trials",
            p.law, p.e, p.mu, p.stiffness_scale, p.dt_stable, p.dt_network, p.trials
        );
    })?;
    eprintln!("map done in {:.0} s", t0.elapsed().as_secs_f64());
    if let Some(db) = &args.db {
        let mut store = Store::open(db)?;
        store.save_stability_map(&points)?;
        eprintln!(
            "stored {} point(s) in {}: `grainsweep report --db` draws them",
            points.len(),
            db.display()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&points)?);
    } else {
        print!("{}", stability_map::text(&points));
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let svg = crate::report::plots::stability_map(&points).map_err(anyhow::Error::msg)?;
        let command = std::iter::once("grainsweep".to_string())
            .chain(std::env::args().skip(1))
            .collect::<Vec<_>>()
            .join(" ");
        let readme = format!(
            "# Stability map\n\nRegenerate with:\n\n    {command}\n\n{}\n![largest stable dt](stability.svg)\n\n```\n{}```\n",
            stability_map::DESCRIPTION,
            stability_map::text(&points)
        );
        for (name, body) in [
            ("stability.csv", stability_map::csv(&points)),
            ("stability.json", serde_json::to_string_pretty(&points)?),
            ("stability.svg", svg),
            ("README.md", readme),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, body).with_context(|| format!("writing {}", path.display()))?;
        }
        eprintln!("wrote the map to {}", dir.display());
    }
    Ok(())
}
