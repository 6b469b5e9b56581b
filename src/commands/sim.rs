//! `grainsweep sim`: one simulation from flags or a stored job, its summary as text or JSON.

use super::common::{check_crowding_limits, check_db_directory, default_cache_dir, UsageError};
use crate::campaign::runner::newest_usable_checkpoint;
use crate::cli::{SceneName, SimArgs};
use crate::engine::packing::Packing;
use crate::engine::{packing, EngineError, Scene, SimConfig, Summary, World};
use crate::store::Store;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::time::{Duration, Instant};

/// The configuration `sim` runs, from its flags; every problem is reported together.
fn sim_config(args: &SimArgs) -> Result<SimConfig> {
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

pub(super) fn run(args: SimArgs) -> Result<()> {
    check_crowding_limits(args.wake_all_above, args.sleep_below)?;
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
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let packing = match stored_packing {
        Some(p) => p,
        None => initial_packing(&config, &cache)?,
    };
    let mut world = match &args.job {
        Some(id) if args.resume => resumed(id, &args.db, config, &packing)?,
        _ => World::new(config, &packing)?,
    };
    world.set_threads(args.threads.get())?;
    world.set_active_set(!args.integrate_all);
    world.set_crowding_limits(args.wake_all_above, args.sleep_below);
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
    let end = args
        .steps
        .map_or(u64::MAX, |n| world.step_index().saturating_add(n));
    while !world.is_finished() && world.step_index() < end {
        world.advance(chunk.min(end - world.step_index()))?;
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

/// Job `id` of `db` at its newest usable checkpoint (read only: an
/// unusable one is passed over, not removed).
fn resumed(id: &str, db: &std::path::Path, config: SimConfig, packing: &Packing) -> Result<World> {
    let store = Store::open_read_only(db)?;
    let newest = newest_usable_checkpoint(&store, id, &config, packing, |step, e| {
        eprintln!("job {id}: the checkpoint at step {step} is unusable ({e}); trying an older one");
        Ok(())
    })?;
    if let Some((world, step, _)) = newest {
        eprintln!("job {id}: from its checkpoint at step {step}");
        return Ok(world);
    }
    Err(UsageError(format!(
        "--resume: job '{id}' has no usable checkpoint in {} (only a job that was interrupted, or is running, keeps one)",
        db.display()
    ))
    .into())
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
            "{:.1} % of grain-steps integrated from the first step, {:.1} % of this run's = {:.3e} integrated particle-steps/s",
            100.0 * s.awake_fraction,
            100.0 * s.awake_fraction_timed,
            s.integrated_particle_steps_per_second
        ),
    );
    out
}
