//! Throughput measurements of the engine (`grainsweep bench`). Timing lives
//! here and in reports, never in tests.

use crate::engine::contact_law::ContactLaw;
use crate::engine::packing::{self, Rng};
use crate::engine::{EngineError, Scene, SimConfig, StageTimings, World};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Figures of one benchmarked scene and law.
#[derive(Debug, Clone, Serialize)]
pub struct BenchFigure {
    /// Which scene: "paper" (intruder moving through the study's packing) or "driven".
    pub scene: String,
    /// Contact law.
    pub law: ContactLaw,
    /// Number of grains.
    pub grains: usize,
    /// Steps per repeat.
    pub steps: u64,
    /// Repeats.
    pub repeats: usize,
    /// Median over repeats of grains × steps / wall time [1/s].
    pub particle_steps_per_second: f64,
    /// Smallest and largest of the repeats [1/s].
    pub particle_steps_per_second_range: (f64, f64),
    /// Median wall time per step [s].
    pub seconds_per_step: f64,
    /// Cost per stage in the median repeat [ns per particle-step].
    pub stage_ns_per_particle_step: StageCost,
    /// Neighbor-list rebuilds in the median repeat.
    pub rebuilds: u64,
}

/// Cost of each stage [ns per particle-step].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StageCost {
    /// Half kick and drift.
    pub predict: f64,
    /// Neighbor lists.
    pub neighbors: f64,
    /// Contact forces.
    pub forces: f64,
    /// Plate friction and half kick.
    pub kick: f64,
    /// Statistics, samples and guards.
    pub observe: f64,
}

impl StageCost {
    fn new(t: &StageTimings, particle_steps: f64) -> StageCost {
        let ns = |s: f64| s * 1e9 / particle_steps;
        StageCost {
            predict: ns(t.predict),
            neighbors: ns(t.neighbors),
            forces: ns(t.forces),
            kick: ns(t.kick),
            observe: ns(t.observe),
        }
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(|a, b| a.total_cmp(b));
    values[values.len() / 2]
}

/// Run `steps` steps from `start` `repeats` times; every repeat starts from the same state.
pub fn measure(
    name: &str,
    start: &World,
    steps: u64,
    repeats: usize,
) -> Result<BenchFigure, EngineError> {
    let repeats = repeats.max(1);
    let grains = start.grains.len();
    let mut runs = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let mut w = start.clone();
        let t0 = Instant::now();
        for _ in 0..steps {
            w.step()?;
        }
        let wall = t0.elapsed().as_secs_f64();
        runs.push((wall, *w.timings()));
    }
    let mut walls: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let median_wall = median(&mut walls);
    let (_, timings) = runs
        .iter()
        .find(|r| r.0 == median_wall)
        .copied()
        .expect("the median is one of the runs");
    let ps = grains as f64 * steps as f64;
    Ok(BenchFigure {
        scene: name.to_string(),
        law: start.config().numerics.law,
        grains,
        steps,
        repeats,
        particle_steps_per_second: ps / median_wall,
        particle_steps_per_second_range: (ps / walls[walls.len() - 1], ps / walls[0]),
        seconds_per_step: median_wall / steps as f64,
        stage_ns_per_particle_step: StageCost::new(&timings, ps),
        rebuilds: timings.rebuilds,
    })
}

/// The paper scene, seed 1, the intruder moving at 2.7 mm/s with `law`.
pub fn paper_world(law: ContactLaw, cache: &Path) -> Result<World, EngineError> {
    let scene = Scene::paper();
    let packing = packing::load_or_build(&scene, 1, cache)?;
    let mut config = SimConfig::new(scene, 2.7e-3, 1);
    config.numerics.law = law;
    World::new(config, &packing)
}

/// The small scene with every grain moving: random velocities of 5 mm/s, no
/// plate friction and a switch speed of 1e-9 m/s, so that no grain is ever
/// held and every grain is integrated and moves throughout.
pub fn driven_world(law: ContactLaw, cache: &Path) -> Result<World, EngineError> {
    let scene = Scene::small();
    let packing = packing::load_or_build(&scene, 1, cache)?;
    let mut config = SimConfig::new(scene, 2.7e-3, 1);
    config.numerics.law = law;
    config.coefficients.mu_base_dyn_g = 0.0;
    config.coefficients.mu_base_stat_g = 0.0;
    config.coefficients.v_threshold = 1e-9;
    let mut world = World::new(config, &packing)?;
    let mut rng = Rng::new(7);
    let g = &mut world.grains;
    for i in 0..g.len() {
        let angle = 2.0 * std::f64::consts::PI * rng.uniform();
        g.vx[i] = 5e-3 * angle.cos();
        g.vy[i] = 5e-3 * angle.sin();
    }
    Ok(world)
}
