//! Wires the subcommands to the engine; errors get their context here.

use crate::bench;
use crate::cli::{BenchArgs, Cli, Command, LawName, SceneName, SimArgs};
use crate::engine::contact_law::ContactLaw;
use crate::engine::{packing, EngineError, Scene, SimConfig, Summary, World};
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
    }
}

/// The process exit code for an error: 2 for bad input, 3 for an unstable
/// simulation, 1 otherwise.
pub fn exit_code(err: &anyhow::Error) -> i32 {
    for cause in err.chain() {
        if cause.downcast_ref::<UsageError>().is_some() {
            return 2;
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
            _ => m,
        }));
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
    out
}

fn bench_command(args: BenchArgs) -> Result<()> {
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let mut figures = Vec::new();
    if !args.skip_paper {
        eprintln!(
            "paper scene (7924 grains, V0 = 2.7 mm/s, cylinder law): {} steps x {} repeats",
            args.paper_steps, args.repeats
        );
        let world = bench::paper_world(ContactLaw::Cylinder, &cache).context("paper scene")?;
        figures.push(bench::measure(
            "paper",
            &world,
            args.paper_steps,
            args.repeats,
        )?);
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
    if args.json {
        println!("{}", serde_json::to_string_pretty(&figures)?);
        return Ok(());
    }
    println!(
        "{:<8} {:<9} {:>6} {:>7} {:>14} {:>23}  ns per particle-step: predict / neighbors / forces / kick / observe",
        "scene", "law", "grains", "steps", "p-steps/s", "range"
    );
    for f in &figures {
        let c = f.stage_ns_per_particle_step;
        println!(
            "{:<8} {:<9} {:>6} {:>7} {:>14.3e} {:>11.3e}-{:<11.3e}  {:.1} / {:.1} / {:.1} / {:.1} / {:.1}",
            f.scene,
            f.law.name(),
            f.grains,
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
    println!("(median of {} repeats, one thread)", args.repeats);
    Ok(())
}
