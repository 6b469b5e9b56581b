//! Wires the subcommands to the engine; errors get their context here.

use crate::bench;
use crate::campaign::runner::{self, RunOptions};
use crate::campaign::spec::{self, SpecError};
use crate::cli::{
    BenchArgs, CheckArgs, Cli, Command, LawName, MovingPath, ReportArgs, ReportFormat, RunArgs,
    SceneName, SimArgs, StatusArgs,
};
use crate::engine::active::SleepThresholds;
use crate::engine::contact_law::ContactLaw;
use crate::engine::{packing, EngineError, Scene, SimConfig, Summary, World};
use crate::report::{self, ReportError, SeriesChoice};
use crate::store::Store;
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
    }
}

/// A run stopped by a signal (exit code 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// The process exit code for an error: 2 for bad input, 3 for an unstable
/// simulation, 1 otherwise.
pub fn exit_code(err: &anyhow::Error) -> i32 {
    for cause in err.chain() {
        if cause.downcast_ref::<UsageError>().is_some()
            || cause.downcast_ref::<SpecError>().is_some()
        {
            return 2;
        }
        if cause.downcast_ref::<Interrupted>().is_some() {
            return 130;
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
    config.numerics.full_travel = args.full_travel;
    let mut problems = Vec::new();
    for kv in &args.set {
        let Some((key, value)) = kv.split_once('=') else {
            problems.push(format!(
                "--set {kv}: expected KEY=VALUE, e.g. --set mu_gg=0.9"
            ));
            continue;
        };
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
            Some(("v0", rest)) => format!("--v0-mm-s:{rest}"),
            Some(("travel", rest)) => format!("--travel-mm:{rest}"),
            Some(("dt", rest)) => format!("--dt:{rest}"),
            Some(("sleep.spin", rest)) => format!("--sleep-spin:{rest}"),
            Some(("sleep.wake_force", rest)) => format!("--wake-force:{rest}"),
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

fn sim(args: SimArgs) -> Result<()> {
    let config = sim_config(&args)?;
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let scene = &config.scene;
    let cached = packing::cache_path(&cache, scene, config.seed).exists();
    if !cached {
        eprintln!(
            "building the initial packing of {} grains (seed {}), cached in {}",
            scene.grain_count(),
            config.seed,
            cache.display()
        );
    }
    let t_pack = Instant::now();
    let packing = packing::load_or_build(scene, config.seed, &cache).context("initial packing")?;
    if !cached {
        eprintln!(
            "packing done in {:.1} s ({} FIRE iterations, largest overlap {:.2e} m)",
            t_pack.elapsed().as_secs_f64(),
            packing.iterations,
            packing.max_overlap
        );
    }
    let mut world = World::new(config, &packing)?;
    world.set_threads(args.threads)?;
    world.set_active_set(!args.integrate_all);
    let crit = world.critical_step();
    let cfg = world.config();
    eprintln!(
        "{} grains, V0 = {} mm/s, travel {} mm, {} law: dt = {:.3e} s, critical step {:.3e} s ({}), dt/dt_crit = {:.3}, {} steps",
        world.grains.len(),
        cfg.v0 * 1e3,
        cfg.travel * 1e3,
        cfg.numerics.law,
        cfg.numerics.dt,
        crit.dt,
        crit.limited_by,
        cfg.numerics.dt / crit.dt,
        world.total_steps()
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
    if !(args.lease_seconds.is_finite() && args.lease_seconds > 0.0) {
        return Err(UsageError(format!(
            "--lease-seconds: {} must be a positive number of seconds",
            args.lease_seconds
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
        return Err(Interrupted(format!(
            "interrupted: {} running job(s) were checkpointed; run the same command to resume:\n  grainsweep run {} --db {}",
            outcome.interrupted,
            args.spec.display(),
            args.db.display()
        ))
        .into());
    }
    if outcome.failed + outcome.unstable > 0 {
        eprintln!(
            "see `grainsweep status --db {}` for the failures",
            args.db.display()
        );
    }
    Ok(())
}

fn check_command(args: CheckArgs) -> Result<()> {
    let spec = spec::load(&args.spec)?;
    let jobs = crate::campaign::expand::expand(&spec);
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
            let label = match r.role {
                "base" => "base".to_string(),
                "one_at_a_time" => format!("{}={}", r.coefficient, r.level.unwrap_or(f64::NAN)),
                _ => format!("grid {}", r.grid_point),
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
    println!("cost: {particle_steps:.3e} particle-steps");
    if whole_travel > particle_steps {
        println!(
            "  jobs end when the intruder leaves the region of interest: {:.1} % fewer than the whole travel's {whole_travel:.3e} (numerics.full_travel: true runs it all)",
            100.0 * (1.0 - particle_steps / whole_travel)
        );
    }
    let from_db = if args.db.exists() {
        Store::open(&args.db)
            .ok()
            .and_then(|s| s.measured_throughput().ok().flatten())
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

fn report_command(args: ReportArgs) -> Result<()> {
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
    let data =
        report::generate(&args.db, args.campaign.as_deref(), &series).map_err(report_error)?;
    let format = match args.format {
        ReportFormat::Text => report::Format::Text,
        ReportFormat::Markdown => report::Format::Markdown,
        ReportFormat::Csv => report::Format::Csv,
        ReportFormat::Json => report::Format::Json,
    };
    print!("{}", report::render(&data, format));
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
    if !args.db.exists() {
        return Err(UsageError(format!(
            "--db: {} does not exist; `grainsweep run SPEC --db {}` creates it",
            args.db.display(),
            args.db.display()
        ))
        .into());
    }
    let store = Store::open(&args.db).with_context(|| format!("opening {}", args.db.display()))?;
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
    let running = store.jobs_in_states(campaign, &["running", "interrupted"])?;
    if !running.is_empty() {
        println!("running or interrupted:");
        for j in running {
            let lease = match (j.state.as_str(), j.lease_expires_at) {
                ("running", Some(t)) if t >= now => format!(
                    "lease held by {} for {:.0} s more",
                    j.lease_owner.unwrap_or_default(),
                    t - now
                ),
                ("running", Some(t)) => format!(
                    "lease expired {:.0} s ago: the next run takes it over",
                    now - t
                ),
                _ => "resumes from its checkpoint on the next run".to_string(),
            };
            println!(
                "  {} V0 = {} mm/s seed {}: {} at {:.1} % ({lease})",
                j.id,
                j.v0 * 1e3,
                j.seed,
                j.state,
                100.0 * j.progress_step as f64 / j.total_steps.max(1) as f64
            );
        }
    }
    let failures = store.jobs_in_states(campaign, &["failed", "unstable"])?;
    if !failures.is_empty() {
        println!("failures (`grainsweep run SPEC --retry-failed` runs them again):");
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
