//! `grainsweep stability`: the map of the largest stable time step.

use super::common::{default_cache_dir, UsageError};
use crate::cli::StabilityArgs;
use crate::engine::contact_law::ContactLaw;
use anyhow::{Context, Result};
use std::time::Instant;

pub(super) fn run(args: StabilityArgs) -> Result<()> {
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
        steps: args.steps.get(),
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
        let mut store = crate::store::Store::open(db)?;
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
