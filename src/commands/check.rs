//! `grainsweep check`: a spec validated, its jobs and estimated cost shown, nothing run.

use super::common::{check_db_directory, default_cache_dir};
use crate::campaign::spec::{self};
use crate::cli::CheckArgs;
use crate::domain::Role;
use crate::store::Store;
use anyhow::Result;

pub(super) fn run(args: CheckArgs) -> Result<()> {
    let spec = spec::load(&args.spec)?;
    check_db_directory(&args.db)?;
    // `auto` prefers the studies of the database (read only), as `run` does.
    let studies = match (spec.auto, args.db.exists()) {
        (Some(_), true) => {
            let store = crate::store::Store::open_read_only(&args.db)?;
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
        print!("{}", super::slurm::shard_table(&jobs, n.get()));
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
    let from_bench = std::fs::read_to_string(super::bench::throughput_file(&cache))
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
                crate::human::human_duration(one),
                crate::human::human_duration(one / workers.min(jobs.len()).max(1) as f64)
            );
        }
        None => {
            println!("time: no throughput measured yet; run `grainsweep bench` for an estimate")
        }
    }
    println!("no problems found");
    Ok(())
}
