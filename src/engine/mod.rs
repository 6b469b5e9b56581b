//! The 2D discrete-element engine (docs/model.md). It knows nothing of campaigns
//! or SQL: a [`World`] is built from a [`SimConfig`] and a [`Packing`], and
//! [`World::step`] advances it by one time step as a short list of named,
//! timed stages.

pub mod active;
pub mod basal;
pub mod contact_law;
pub mod contacts;
pub mod forces;
pub mod integrator;
pub mod neighbors;
pub mod observe;
pub mod packing;
pub mod parallel;
pub mod particles;
pub mod scene;
pub mod snapshot;
mod split;
pub mod stability;
pub mod variants;

use active::{ActiveSet, Adjacency, SLEEP_CHECK_STEPS};
use basal::{half_kick, BasalFriction};
use contact_law::{
    effective_youngs_modulus, shear_modulus_of, Material, PairGeometry, PairParams, FIT_X_MAX,
};
use contacts::ContactList;
use forces::GrainForce;
use integrator::{critical_step, ContactMode, CriticalStep, Instability, InstabilityKind};
use neighbors::{wall_distance, BuildReference, Candidates, NeighborGrid};
use observe::{network_stats, NetworkStats, Observations, Sample};
use packing::Packing;
use parallel::{Slots, Threads};
use particles::{Intruder, Particles};
pub use scene::{Coefficients, Numerics, Scene, SimConfig};
use serde::{Deserialize, Serialize};
use stability::{ChatterCount, ChatterGuard, NetworkEstimator, NetworkStep};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Version of the physics and numerics: part of every job's identity, so
/// that results of an older engine are never mistaken for current ones.
pub const MODEL_VERSION: &str = "grainsweep-model-2";

/// Smallest energy [J] the energy-balance guard considers, so that round-off
/// on a system at rest is not taken for growth.
const ENERGY_FLOOR: f64 = 1e-12;

/// Errors of the engine.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The settings are inconsistent; every problem is listed.
    #[error("invalid simulation settings:\n  - {}", .0.join("\n  - "))]
    InvalidConfig(Vec<String>),
    /// The run became unstable; see [`Instability`].
    #[error("{0}")]
    Unstable(Box<Instability>),
    /// The packing could not be built, read or written.
    #[error("packing: {0}")]
    Packing(String),
    /// A checkpoint could not be restored (damaged, or of another run).
    #[error("checkpoint: {0}")]
    Checkpoint(String),
}

/// Wall time spent in each stage of [`World::step`] [s].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// First half kick and drift of the grains, move of the intruder.
    pub predict: f64,
    /// Checking and rebuilding the neighbor lists.
    pub neighbors: f64,
    /// Contact forces.
    pub forces: f64,
    /// Plate friction and the second half kick.
    pub kick: f64,
    /// Drag statistics, samples and guards.
    pub observe: f64,
    /// Number of neighbor-list rebuilds.
    pub rebuilds: u64,
}

impl StageTimings {
    /// Sum of the stage times [s].
    pub fn total(&self) -> f64 {
        self.predict + self.neighbors + self.forces + self.kick + self.observe
    }
}

/// The contact constants of every kind of contact, by grain species.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactTables {
    grain_grain: [[PairParams; 2]; 2],
    grain_wall: [PairParams; 2],
    grain_intruder: [PairParams; 2],
}

/// What one force evaluation found besides the forces.
#[derive(Debug, Clone, Copy, Default)]
struct ForceReport {
    /// x force of the grains on the intruder, positive against +x motion [N].
    drag: f64,
    /// y force of the grains on the intruder [N].
    lift: f64,
    /// Largest dimensionless overlap x and the grain it belongs to.
    max_x: f64,
    max_x_grain: usize,
}

/// The summary of a run (all SI): what `sim --json` prints and a campaign stores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Mean drag in the region of interest [N] (null if no step was in it).
    pub drag_mean: f64,
    /// Standard deviation in time of the drag [N].
    pub drag_std: f64,
    /// Smallest drag [N].
    pub drag_min: f64,
    /// Largest drag [N].
    pub drag_max: f64,
    /// Mean y force on the intruder [N].
    pub lift_mean: f64,
    /// Plate friction on the intruder μ_d,i m_i g [N].
    pub intruder_basal_friction: f64,
    /// Mean pulling force: drag + intruder plate friction [N].
    pub pull_mean: f64,
    /// Mean contact number of the whole cell over the ROI passage.
    pub z_mean: f64,
    /// Mean anisotropy of the whole cell over the ROI passage.
    pub rho_mean: f64,
    /// Mean number of non-rattlers of the whole cell.
    pub nonrattlers_mean: f64,
    /// Mean number of rattlers of the whole cell.
    pub rattlers_mean: f64,
    /// Mean contact number of the grains inside the region of interest.
    pub roi_z_mean: f64,
    /// Mean anisotropy inside the region of interest.
    pub roi_rho_mean: f64,
    /// Mean number of non-rattlers inside the region of interest.
    pub roi_nonrattlers_mean: f64,
    /// Mean number of rattlers inside the region of interest.
    pub roi_rattlers_mean: f64,
    /// Mean fraction of grains held at rest by the plate, over all samples.
    pub held_fraction_mean: f64,
    /// Number of drag values in the ROI statistics (one per step).
    pub samples: u64,
    /// Number of samples of the stored time series.
    pub series_samples: u64,
    /// Steps taken.
    pub steps: u64,
    /// Number of grains.
    pub grains: u64,
    /// Time step [s].
    pub dt: f64,
    /// Critical-step estimate [s].
    pub dt_critical: f64,
    /// dt / dt_critical.
    pub dt_over_critical: f64,
    /// Rayleigh time of the small grains [s].
    pub dt_rayleigh: f64,
    /// Critical step of the stiffest mode of the contact network, smallest
    /// over the neighbor rebuilds of the run [s] (see `engine::stability`).
    #[serde(default)]
    pub dt_network: f64,
    /// Gershgorin bound of the network's critical step, smallest over the run [s].
    #[serde(default)]
    pub dt_network_bound: f64,
    /// Largest number of contacts of one grain at a neighbor rebuild.
    #[serde(default)]
    pub max_coordination: u32,
    /// Largest fraction of the frictional contacts that chattered in one window.
    #[serde(default)]
    pub chatter_fraction: f64,
    /// Contact law.
    pub law: contact_law::ContactLaw,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Travel [m].
    pub travel: f64,
    /// Neighbor-list rebuilds.
    pub neighbor_rebuilds: u64,
    /// Wall time of the stepping [s].
    pub wall_seconds: f64,
    /// grains × steps / wall time [1/s].
    pub particle_steps_per_second: f64,
    /// Fraction of the grain-steps that were integrated (the rest slept).
    #[serde(default)]
    pub awake_fraction: f64,
    /// Integrated grains × steps / wall time [1/s].
    #[serde(default)]
    pub integrated_particle_steps_per_second: f64,
    /// Wall time per stage [s].
    pub stage_seconds: StageTimings,
}

/// A simulation in progress.
#[derive(Debug, Clone)]
pub struct World {
    config: SimConfig,
    /// The grains.
    pub grains: Particles,
    /// The intruder.
    pub intruder: Intruder,
    half: f64,
    tables: ContactTables,
    basal: [BasalFriction; 2],
    /// Plate friction on spin per species, with `plate_torque = on`.
    spin_basal: [Option<BasalFriction>; 2],
    intruder_basal_friction: f64,
    contacts: ContactList,
    grid: NeighborGrid,
    candidates: Candidates,
    reference: BuildReference,
    held: Vec<bool>,
    step: u64,
    total_steps: u64,
    last_force: ForceReport,
    work: f64,
    initial_energy: f64,
    critical: CriticalStep,
    observations: Observations,
    next_sample: u64,
    timings: StageTimings,
    forces_ready: bool,
    adjacency: Adjacency,
    active: ActiveSet,
    /// Largest displacement since the last neighbor build of a grain that
    /// fell asleep [m]: sleeping grains are not checked again.
    sleeping_displacement: f64,
    woken: Vec<bool>,
    /// Scratch: fx, fy and torque before a force evaluation.
    previous_force: [Vec<f64>; 3],
    threads: Threads,
    /// Critical step of the contact network, refreshed at neighbor rebuilds.
    stability: StabilityWatch,
    /// Run every step on the awake grains' lists even when every grain is
    /// awake (for benchmarks and tests of the list path).
    lists_always: bool,
}

/// What the run knows about its stability on the actual contact network.
#[derive(Debug, Clone, Default)]
struct StabilityWatch {
    estimator: NetworkEstimator,
    /// The estimate at the start of the run.
    initial: Option<NetworkStep>,
    /// The estimate at the last neighbor rebuild.
    last: Option<NetworkStep>,
    /// Smallest `dt` and `dt_bound` over the run [s], largest coordination.
    smallest_dt: f64,
    smallest_bound: f64,
    max_coordination: u32,
    chatter: ChatterGuard,
    /// Largest fraction of chattering contacts in a window.
    chatter_fraction: f64,
    /// Windows in a row that found chattering contacts.
    chatter_windows: u32,
    /// Whether a Δt above the network's critical step stops the run (the
    /// default); off only to measure where the integration really fails.
    predictive_off: bool,
    /// The first neighbor rebuild whose network Δt cannot resolve.
    exceeded: Option<NetworkStep>,
}

impl World {
    /// A world on `packing`, which must have been built for `config.scene`.
    pub fn new(config: SimConfig, packing: &Packing) -> Result<World, EngineError> {
        config.validate()?;
        packing.check_scene(&config.scene)?;
        let s = &config.scene;
        let radii = [s.small_diameter / 2.0, s.large_diameter / 2.0];
        let grains = Particles::at_rest(
            &packing.x,
            &packing.y,
            &packing.species,
            radii,
            s.grain_thickness,
            s.grain_material.density,
        );
        World::with_grains(config, grains)
    }

    /// A world with hand-placed grains (velocities included), for tests and
    /// special scenes; the scene's grain counts are not checked.
    pub fn with_grains(config: SimConfig, mut grains: Particles) -> Result<World, EngineError> {
        config.validate()?;
        let s = config.simulated_scene();
        let inertia_scale = config.numerics.inertia_scale;
        if inertia_scale != 1.0 {
            // The grains were made with the scene's density.
            grains.mass.iter_mut().for_each(|m| *m *= inertia_scale);
            grains.inertia.iter_mut().for_each(|i| *i *= inertia_scale);
        }
        let half = s.box_side() / 2.0;
        let ri = s.intruder_diameter / 2.0;
        let intruder_mass =
            s.intruder_material.density * s.intruder_thickness * std::f64::consts::PI * ri * ri;
        let intruder = Intruder {
            x: s.intruder_start_x,
            y: 0.0,
            start_x: s.intruder_start_x,
            v0: config.v0,
            radius: ri,
            mass: intruder_mass,
        };
        let c = &config.coefficients;
        let basal = [BasalFriction {
            dynamic_decel: c.mu_base_dyn_g * s.gravity,
            static_decel: c.mu_base_stat_g * s.gravity,
            v_threshold: c.v_threshold,
            rule: config.model.static_friction,
        }; 2];
        let spin_basal = plate_torque(&config);
        let (tables, modes) = contact_tables(&config);
        let small_r = s.small_diameter / 2.0;
        let rayleigh = integrator::rayleigh_time(
            small_r,
            s.grain_material.youngs_modulus,
            s.grain_material.poisson_ratio,
            s.grain_material.density,
        );
        let critical = critical_step(&modes, rayleigh);
        let max_r = s.small_diameter.max(s.large_diameter) / 2.0;
        let grid = NeighborGrid::new(half, 2.0 * max_r + config.numerics.skin);
        let n = grains.len();
        let total_steps = config.run_steps();
        let mut world = World {
            intruder_basal_friction: c.mu_base_dyn_i * intruder_mass * s.gravity,
            config,
            grains,
            intruder,
            half,
            tables,
            basal,
            spin_basal,
            contacts: ContactList::default(),
            grid,
            candidates: Candidates::default(),
            reference: BuildReference::default(),
            held: vec![false; n],
            step: 0,
            total_steps,
            last_force: ForceReport::default(),
            work: 0.0,
            initial_energy: 0.0,
            critical,
            observations: Observations::default(),
            next_sample: 0,
            timings: StageTimings::default(),
            forces_ready: false,
            adjacency: Adjacency::default(),
            active: ActiveSet::new(n, true),
            sleeping_displacement: 0.0,
            woken: vec![false; n],
            previous_force: Default::default(),
            threads: Threads::default(),
            stability: StabilityWatch {
                smallest_dt: f64::INFINITY,
                smallest_bound: f64::INFINITY,
                ..StabilityWatch::default()
            },
            lists_always: false,
        };
        world.check_inside()?;
        world.rebuild_neighbors();
        Ok(world)
    }

    /// The settings of this run.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The critical-step estimate of docs/model.md for this run's law and materials.
    pub fn critical_step(&self) -> &CriticalStep {
        &self.critical
    }

    /// Steps taken so far.
    pub fn step_index(&self) -> u64 {
        self.step
    }

    /// Steps the run takes: the configured travel, or up to the first step
    /// beyond the region of interest (see [`SimConfig::run_steps`]).
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Whether the configured travel is done.
    pub fn is_finished(&self) -> bool {
        self.step >= self.total_steps
    }

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.step as f64 * self.config.numerics.dt
    }

    /// Travel of the intruder so far [m].
    pub fn travel(&self) -> f64 {
        self.intruder.x - self.intruder.start_x
    }

    /// Drag at the last force evaluation [N].
    pub fn drag(&self) -> f64 {
        self.last_force.drag
    }

    /// Everything observed so far.
    pub fn observations(&self) -> &Observations {
        &self.observations
    }

    /// Time per stage so far.
    pub fn timings(&self) -> &StageTimings {
        &self.timings
    }

    /// Whether the plate held grain `i` at the last kick.
    pub fn is_held(&self, i: usize) -> bool {
        self.held[i]
    }

    /// Let grains sleep (the default) or integrate every grain at every step.
    pub fn set_active_set(&mut self, enabled: bool) {
        self.active.enabled = enabled;
        if !enabled {
            self.active.wake_all(self.grains.len());
        }
    }

    /// Wake everyone when more than `wake_all_above` of the grains are
    /// awake, let grains sleep only when at most `sleep_below` would stay
    /// awake (fractions; 1 and 1: sleep whenever possible). A matter of
    /// speed only: every choice gives the same results.
    pub fn set_crowding_limits(&mut self, wake_all_above: f64, sleep_below: f64) {
        self.active.crowding = (wake_all_above, sleep_below);
    }

    /// Run the stages of a step on `n` threads (1: on the calling thread).
    /// The results do not depend on `n`.
    pub fn set_threads(&mut self, n: usize) -> Result<(), EngineError> {
        self.threads = Threads::new(n).map_err(|e| EngineError::InvalidConfig(vec![e]))?;
        Ok(())
    }

    /// Spread the work over the threads only for lists of at least
    /// `min_items` items (default 4096), and steps with every grain awake
    /// only for at least as many grains. The results do not depend on it.
    pub fn set_thread_split(&mut self, min_items: usize) {
        self.threads.split_from(min_items);
    }

    /// Take the awake grains' list path even when every grain is awake
    /// (default off: then plain loops run). The results do not depend on it.
    pub fn set_lists_always(&mut self, on: bool) {
        self.lists_always = on;
    }

    /// Whether this step runs the plain loops over every grain.
    fn plain_path(&self) -> bool {
        !self.lists_always && self.active.awake_list.len() == self.grains.len()
    }

    /// Threads a step runs on.
    pub fn thread_count(&self) -> usize {
        self.threads.count()
    }

    /// Number of grains integrated at the last step.
    pub fn awake_count(&self) -> usize {
        self.active.awake_count()
    }

    /// Give grain `i` the velocity (vx, vy) [m/s] by hand, e.g. to start an
    /// avalanche; a sleeping grain wakes.
    pub fn set_grain_velocity(&mut self, i: usize, vx: f64, vy: f64) {
        let g = &self.grains;
        // The energy balance counts the kick as energy supplied.
        self.initial_energy +=
            0.5 * g.mass[i] * (vx * vx + vy * vy - g.vx[i].powi(2) - g.vy[i].powi(2));
        self.grains.vx[i] = vx;
        self.grains.vy[i] = vy;
        if !self.active.awake[i] {
            self.active.refresh(&self.adjacency, &self.contacts);
            self.active.wake(i, &self.adjacency, &self.contacts);
        }
    }

    /// Sleeping grains woken so far by a change of their contact force.
    pub fn wake_count(&self) -> u64 {
        self.active.wakes
    }

    /// Grain-steps integrated so far.
    pub fn integrated_grain_steps(&self) -> u64 {
        self.active.integrated
    }

    /// Work done by the intruder on the grains so far [J].
    pub fn intruder_work(&self) -> f64 {
        self.work
    }

    /// Contact forces, drag and the first sample at the current state, done
    /// once before the first step (and after a state was edited by hand).
    fn prepare(&mut self) -> Result<(), EngineError> {
        self.rebuild_neighbors();
        self.compute_forces()?;
        if self.step == 0 {
            self.initial_energy = self.grains.kinetic_energy() + self.elastic_energy_bound();
            // Whether the plate holds each grain at t = 0: the static rule of a
            // half kick of zero length.
            let g = &self.grains;
            for i in 0..g.len() {
                let b = &self.basal[g.species[i] as usize];
                let (ax, ay) = (g.fx[i] / g.mass[i], g.fy[i] / g.mass[i]);
                self.held[i] = half_kick(b, g.vx[i], g.vy[i], ax, ay, 0.0).held;
            }
            self.observe();
        }
        self.forces_ready = true;
        Ok(())
    }

    /// Advance by one time step.
    pub fn step(&mut self) -> Result<(), EngineError> {
        if !self.forces_ready {
            self.prepare()?;
        }
        let dt = self.config.numerics.dt;

        let t0 = Instant::now();
        self.active.wake_all_if_crowded();
        self.active.refresh(&self.adjacency, &self.contacts);
        self.active.integrated += self.active.awake_list.len() as u64;
        self.kick(0.5 * dt, true);
        let escaped = self.drift(dt);
        self.step += 1;
        self.intruder.x = self.intruder.start_x + self.config.v0 * (self.step as f64 * dt);
        if let Some(i) = escaped {
            return Err(self.escape(i));
        }
        let t1 = Instant::now();
        let everyone = self.plain_path();
        let (x, y) = (&self.grains.x, &self.grains.y);
        let skin = self.config.numerics.skin;
        let rebuild = if everyone {
            self.reference.needs_rebuild(x, y, self.intruder.x, skin)
        } else {
            self.reference.needs_rebuild_among(
                x,
                y,
                &self.active.awake_list,
                self.sleeping_displacement,
                self.intruder.x,
                skin,
            )
        };
        if rebuild {
            self.rebuild_neighbors();
        }
        let t2 = Instant::now();
        self.compute_forces()?;
        let t3 = Instant::now();
        self.kick(0.5 * dt, false);
        self.end_step([t0, t1, t2, t3])
    }

    /// What follows the second half kick, the same whether the step ran on
    /// one thread or split (see `split`): quiet grains fall asleep, the
    /// intruder's work, observation, the guards, and the stage times (from
    /// the start of the step, the drift, the rebuild check and the forces).
    fn end_step(&mut self, [t0, t1, t2, t3]: [Instant; 4]) -> Result<(), EngineError> {
        if self.step.is_multiple_of(SLEEP_CHECK_STEPS) {
            self.sleep_quiet_grains();
        }
        let t4 = Instant::now();
        self.work += self.last_force.drag * self.config.v0 * self.config.numerics.dt;
        self.observe();
        self.check_energy()?;
        self.check_stability()?;
        let t5 = Instant::now();
        self.add_stage_times([t0, t1, t2, t3, t4, t5]);
        Ok(())
    }

    /// Step until the travel is done or `max_steps` more steps were taken.
    pub fn advance(&mut self, max_steps: u64) -> Result<(), EngineError> {
        let end = self.total_steps.min(self.step.saturating_add(max_steps));
        while self.step < end {
            if self.threads.worth_splitting(self.grains.len()) && self.split_step_possible() {
                self.advance_split(end)?;
            } else {
                self.step()?;
            }
        }
        Ok(())
    }

    fn rebuild_neighbors(&mut self) {
        let g = &self.grains;
        self.grid.build(
            &g.x,
            &g.y,
            &g.radius,
            self.config.numerics.skin,
            (self.intruder.x, self.intruder.y, self.intruder.radius),
            &mut self.candidates,
        );
        self.contacts.rebuild(&self.candidates);
        self.reference.record(&g.x, &g.y, self.intruder.x);
        self.timings.rebuilds += 1;
        self.adjacency = Adjacency::build(g.len(), &self.contacts);
        if self.active.enabled && self.active.awake_count() < g.len() {
            self.keep_sleepers_asleep();
        } else {
            self.active.wake_all(g.len());
        }
        self.active.refresh(&self.adjacency, &self.contacts);
        self.sleeping_displacement = 0.0;
        self.refresh_stability();
    }

    /// The critical step of the contact network as it is now, and the
    /// chatter window restarted (the contact lists changed).
    fn refresh_stability(&mut self) {
        let started = Instant::now();
        let w = &mut self.stability;
        let estimate = w.estimator.estimate(
            &self.grains,
            &self.contacts,
            &self.tables,
            self.half,
            &self.intruder,
        );
        w.smallest_dt = w.smallest_dt.min(estimate.dt);
        w.smallest_bound = w.smallest_bound.min(estimate.dt_bound);
        w.max_coordination = w.max_coordination.max(estimate.max_coordination);
        if w.initial.is_none() {
            w.initial = Some(estimate.clone());
        }
        tracing::debug!(
            step = self.step,
            dt = estimate.dt,
            dt_bound = estimate.dt_bound,
            zeta = estimate.zeta,
            contacts = estimate.contacts,
            max_coordination = estimate.max_coordination,
            seconds = started.elapsed().as_secs_f64(),
            "network critical step"
        );
        if self.config.numerics.dt > estimate.dt && w.exceeded.is_none() {
            w.exceeded = Some(estimate.clone());
        }
        w.last = Some(estimate);
        w.chatter.reset();
    }

    /// The critical step of the contact network at the start of the run
    /// (see [`stability`]).
    pub fn network_step(&self) -> &NetworkStep {
        self.stability
            .initial
            .as_ref()
            .expect("estimated when the world was built")
    }

    /// Whether a Δt above the contact network's critical step stops the
    /// run (default: yes). Off, only the guards that watch the integration
    /// itself (chatter, overlap, NaN, escape, energy) remain: for measuring
    /// where the integration really fails, as `grainsweep stability` does.
    pub fn set_network_guard(&mut self, enabled: bool) {
        self.stability.predictive_off = !enabled;
    }

    /// Largest fraction of the frictional contacts that chattered in one
    /// window so far.
    pub fn chatter_fraction(&self) -> f64 {
        self.stability.chatter_fraction
    }

    /// The stability guards of [`stability`], at one place in the step: a
    /// Δt above the critical step of the contact network at a neighbor
    /// rebuild, and contacts that chatter in two windows in a row.
    fn check_stability(&mut self) -> Result<(), EngineError> {
        if let Some(e) = self
            .stability
            .exceeded
            .as_ref()
            .filter(|_| !self.stability.predictive_off)
        {
            let kind = InstabilityKind::NetworkMode {
                dt_network: e.dt,
                max_coordination: e.max_coordination,
            };
            return Err(self.instability(kind, Some(e.grain)));
        }
        let w = &mut self.stability;
        let Some(count) = w.chatter.observe(
            self.step,
            &self.grains,
            &self.contacts,
            &self.tables,
            self.half,
            &self.intruder,
        ) else {
            return Ok(());
        };
        let ChatterCount {
            chattering,
            touching,
            grain,
        } = count;
        tracing::debug!(step = self.step, chattering, touching, "chatter window");
        if touching > 0 {
            w.chatter_fraction = w.chatter_fraction.max(chattering as f64 / touching as f64);
        }
        w.chatter_windows = if chattering > 0 {
            w.chatter_windows + 1
        } else {
            0
        };
        if w.chatter_windows >= 2 {
            let kind = InstabilityKind::Chatter {
                chattering,
                touching,
            };
            return Err(self.instability(kind, grain));
        }
        Ok(())
    }

    /// After a rebuild, the sleeping grains (which have not moved) sleep on:
    /// the records of their contacts with each other are evaluated again,
    /// so that each sums what it fell asleep with and wakes, as always, only
    /// when that sum changes; the new records of contacts with an awake
    /// grain are evaluated by the step. A sleeping grain the intruder now
    /// reaches wakes (no grain near the intruder sleeps).
    fn keep_sleepers_asleep(&mut self) {
        for &i in &self.contacts.intruder {
            self.active.mark_awake(i as usize);
        }
        forces::evaluate_sleeping(
            &self.grains,
            &mut self.contacts,
            &self.tables,
            &self.active.awake,
            (self.half, self.config.numerics.dt),
        );
        self.active.mark_lists_stale();
    }

    /// Velocity half kick of length `h` [s] with plate friction for the awake
    /// grains; notes which of them it left exactly as they were.
    fn kick(&mut self, h: f64, first_half: bool) {
        let spin = self.config.numerics.sleep.spin;
        let basal = self.basal;
        let spin_basal = self.spin_basal;
        let plain = self.plain_path();
        let g = &mut self.grains;
        let list = &self.active.awake_list;
        if plain {
            // Every grain: plain loops on this thread (on several threads,
            // `advance` runs such steps split, see `split`); whether grains
            // are quiet is only needed before a sleep check.
            let ending = self.step + u64::from(first_half);
            let track = self.active.enabled && ending.is_multiple_of(SLEEP_CHECK_STEPS);
            let quiet = &mut self.active.quiet;
            let args = (&basal, &spin_basal, h, spin, first_half);
            if track {
                kick_every_grain::<true>(g, &mut self.held, quiet, args);
            } else {
                kick_every_grain::<false>(g, &mut self.held, quiet, args);
            }
            return;
        }
        let (fx, fy, torque) = (&g.fx, &g.fy, &g.torque);
        let (mass, inertia, species) = (&g.mass, &g.inertia, &g.species);
        let vx = Slots::new(&mut g.vx);
        let vy = Slots::new(&mut g.vy);
        let omega = Slots::new(&mut g.omega);
        let held = Slots::new(&mut self.held);
        let quiet = Slots::new(&mut self.active.quiet);
        self.threads.for_each_grain(list, |i| {
            // Safety: the awake list holds each grain once.
            unsafe {
                let k = kick_grain(
                    &basal[species[i] as usize],
                    spin_basal[species[i] as usize].as_ref(),
                    (vx.get(i), vy.get(i), omega.get(i)),
                    (fx[i], fy[i], torque[i]),
                    (mass[i], inertia[i]),
                    h,
                    spin,
                );
                vx.set(i, k.vx);
                vy.set(i, k.vy);
                omega.set(i, k.omega);
                held.set(i, k.held);
                quiet.set(i, k.same && (first_half || quiet.get(i)));
            }
        });
    }

    /// Drift the awake grains by Δt [s]; returns the lowest grain that left
    /// the cell (or whose position is no longer a number), if any.
    fn drift(&mut self, dt: f64) -> Option<usize> {
        let half = self.half;
        let plain = self.plain_path();
        let g = &mut self.grains;
        if plain {
            // Every grain: a plain loop on this thread (see `kick`); whether grains are
            // quiet is only needed when this step ends with a sleep check.
            let track = self.active.enabled && (self.step + 1).is_multiple_of(SLEEP_CHECK_STEPS);
            if !track {
                return drift_every_grain(g, dt, half);
            }
            let mut bad = None;
            for i in 0..g.len() {
                let (x0, y0) = (g.x[i], g.y[i]);
                let (x1, y1) = (x0 + g.vx[i] * dt, y0 + g.vy[i] * dt);
                g.x[i] = x1;
                g.y[i] = y1;
                if track && (x1.to_bits() != x0.to_bits() || y1.to_bits() != y0.to_bits()) {
                    self.active.quiet[i] = false;
                }
                // Written so that NaN fails the test too.
                if bad.is_none() && !(x1.abs() < half && y1.abs() < half) {
                    bad = Some(i);
                }
            }
            return bad;
        }
        let (vx, vy) = (&g.vx, &g.vy);
        let x = Slots::new(&mut g.x);
        let y = Slots::new(&mut g.y);
        let quiet = Slots::new(&mut self.active.quiet);
        let list = &self.active.awake_list;
        let bad = AtomicUsize::new(usize::MAX);
        self.threads.for_each_grain(list, |i| {
            // Safety: the awake list holds each grain once.
            let (x0, y0) = unsafe { (x.get(i), y.get(i)) };
            let (x1, y1) = (x0 + vx[i] * dt, y0 + vy[i] * dt);
            unsafe {
                x.set(i, x1);
                y.set(i, y1);
                if x1.to_bits() != x0.to_bits() || y1.to_bits() != y0.to_bits() {
                    quiet.set(i, false);
                }
            }
            // Written so that NaN fails the test too.
            if !(x1.abs() < half && y1.abs() < half) {
                bad.fetch_min(i, Ordering::Relaxed);
            }
        });
        let bad = bad.into_inner();
        (bad != usize::MAX).then_some(bad)
    }

    /// Put quiet grains to sleep (see [`ActiveSet::sleep_quiet_grains`]).
    fn sleep_quiet_grains(&mut self) {
        let thresholds = self.config.numerics.sleep;
        let asleep = self
            .active
            .sleep_quiet_grains(&self.adjacency, &self.contacts, &thresholds);
        let g = &mut self.grains;
        let r = &self.reference;
        for b in asleep {
            let d = ((g.x[b] - r.x[b]).powi(2) + (g.y[b] - r.y[b]).powi(2)).sqrt();
            self.sleeping_displacement = self.sleeping_displacement.max(d);
            if thresholds.spin > 0.0 {
                g.omega[b] = 0.0;
            }
        }
    }

    /// Contact forces: the contacts of awake grains are evaluated, the grains
    /// that touch them sum their force, and a sleeping grain whose sum
    /// changed wakes. Drag on the intruder.
    fn compute_forces(&mut self) -> Result<(), EngineError> {
        self.active.refresh(&self.adjacency, &self.contacts);
        let ((drag, lift), (max_x, max_x_grain)) = if self.plain_path() {
            self.evaluate_everything_in_order()
        } else {
            let forces = self.evaluate_awake_contacts();
            let overlap = forces::largest_overlap(
                &self.contacts,
                &self.active.pair_list,
                &self.active.wall_list,
            );
            (forces, overlap)
        };
        let report = ForceReport {
            drag,
            lift,
            max_x,
            max_x_grain,
        };
        self.take_force_report(report)?;
        Ok(())
    }

    /// Every grain awake: contacts evaluated and summed in one pass on this
    /// thread (see [`forces::evaluate_all_in_order`]), which is cheaper than
    /// the two passes spread over two cores; a grain whose force changed is
    /// not quiet.
    fn evaluate_everything_in_order(&mut self) -> ((f64, f64), (f64, usize)) {
        // What grains fall asleep on is only read at a sleep check, right
        // after this step.
        let before_sleep_check = self.active.enabled && self.step.is_multiple_of(SLEEP_CHECK_STEPS);
        let g = &mut self.grains;
        if !before_sleep_check {
            return forces::evaluate_all_in_order(
                g,
                &mut self.contacts,
                &self.tables,
                &self.intruder,
                (self.half, self.config.numerics.dt),
                false,
            );
        }
        let [old_fx, old_fy, old_torque] = &mut self.previous_force;
        for (old, now) in [(old_fx, &g.fx), (old_fy, &g.fy), (old_torque, &g.torque)] {
            old.clear();
            old.extend_from_slice(now);
        }
        let out = forces::evaluate_all_in_order(
            g,
            &mut self.contacts,
            &self.tables,
            &self.intruder,
            (self.half, self.config.numerics.dt),
            true,
        );
        let thresholds = self.config.numerics.sleep;
        let [old_fx, old_fy, old_torque] = &self.previous_force;
        for i in 0..g.len() {
            let old = &GrainForce {
                fx: old_fx[i],
                fy: old_fy[i],
                torque: old_torque[i],
            };
            let new = GrainForce {
                fx: g.fx[i],
                fy: g.fy[i],
                torque: g.torque[i],
            };
            if thresholds.force_changed(old, &new, g.radius[i]) {
                self.active.quiet[i] = false;
            }
        }
        out
    }

    /// The contacts of awake grains evaluated (on the job's threads), then
    /// summed by every grain that touches an awake one.
    fn evaluate_awake_contacts(&mut self) -> (f64, f64) {
        let dt = self.config.numerics.dt;
        forces::evaluate_pairs(
            &self.grains,
            &mut self.contacts,
            &self.tables,
            &self.active.pair_list,
            dt,
            &self.threads,
        );
        forces::evaluate_walls(
            &self.grains,
            &mut self.contacts,
            &self.tables,
            self.half,
            &self.active.wall_list,
            dt,
            &self.threads,
        );
        let (drag, lift) = forces::evaluate_intruder(
            &self.grains,
            &mut self.contacts,
            &self.tables,
            &self.intruder,
            dt,
        );
        self.sum_forces();
        (drag, lift)
    }

    /// Each grain that touches an awake grain sums its contact records; a
    /// sleeping one whose sum changed wakes now.
    fn sum_forces(&mut self) {
        let thresholds = self.config.numerics.sleep;
        let g = &mut self.grains;
        let radius = &g.radius;
        let fx = Slots::new(&mut g.fx);
        let fy = Slots::new(&mut g.fy);
        let torque = Slots::new(&mut g.torque);
        let woken = Slots::new(&mut self.woken);
        let quiet = Slots::new(&mut self.active.quiet);
        let (contacts, adjacency) = (&self.contacts, &self.adjacency);
        let (list, awake) = (&self.active.summed_list, &self.active.awake);
        self.threads.for_ranges(list.len(), |start, end| {
            for &b in &list[start..end] {
                let b = b as usize;
                let new = forces::sum_grain(contacts, adjacency, b);
                // Safety: the summed list holds each grain once.
                unsafe {
                    let old = GrainForce {
                        fx: fx.get(b),
                        fy: fy.get(b),
                        torque: torque.get(b),
                    };
                    let changed = thresholds.force_changed(&old, &new, radius[b]);
                    if awake[b] {
                        if changed {
                            quiet.set(b, false);
                        }
                    } else if changed {
                        woken.set(b, true);
                    } else {
                        continue;
                    }
                    fx.set(b, new.fx);
                    fy.set(b, new.fy);
                    torque.set(b, new.torque);
                }
            }
        });
        let summed = self.active.summed_list.len();
        for k in 0..summed {
            let b = self.active.summed_list[k] as usize;
            if self.woken[b] {
                self.woken[b] = false;
                self.active.wake(b, &self.adjacency, &self.contacts);
                self.active.wakes += 1;
            }
        }
    }

    /// An upper bound of the elastic energy stored in the contacts [J]:
    /// ½ κ(δ) δ² per normal spring and ½ κ_t δ_t² per tangential one. For
    /// the cylinder and hertz laws κ grows with δ, so this bounds ∫ F dδ.
    pub fn elastic_energy_bound(&self) -> f64 {
        let g = &self.grains;
        let mut e = 0.0;
        for (p, &(i, j)) in self.contacts.pairs.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            let d = ((g.x[i] - g.x[j]).powi(2) + (g.y[i] - g.y[j]).powi(2)).sqrt();
            let overlap = g.radius[i] + g.radius[j] - d;
            if overlap > 0.0 {
                let params = &self.tables.grain_grain[g.species[i] as usize][g.species[j] as usize];
                let kn = params.normal_stiffness(overlap);
                e += 0.5 * kn * overlap * overlap
                    + 0.5 * params.tangential_ratio * kn * self.contacts.pair_history[p].powi(2);
            }
        }
        for (p, &(i, w)) in self.contacts.walls.iter().enumerate() {
            let i = i as usize;
            let overlap = g.radius[i] - wall_distance(w as usize, self.half, g.x[i], g.y[i]);
            if overlap > 0.0 {
                let params = &self.tables.grain_wall[g.species[i] as usize];
                let kn = params.normal_stiffness(overlap);
                e += 0.5 * kn * overlap * overlap
                    + 0.5 * params.tangential_ratio * kn * self.contacts.wall_history[p].powi(2);
            }
        }
        for (p, &i) in self.contacts.intruder.iter().enumerate() {
            let i = i as usize;
            let d =
                ((g.x[i] - self.intruder.x).powi(2) + (g.y[i] - self.intruder.y).powi(2)).sqrt();
            let overlap = g.radius[i] + self.intruder.radius - d;
            if overlap > 0.0 {
                let params = &self.tables.grain_intruder[g.species[i] as usize];
                let kn = params.normal_stiffness(overlap);
                e += 0.5 * kn * overlap * overlap
                    + 0.5
                        * params.tangential_ratio
                        * kn
                        * self.contacts.intruder_history[p].powi(2);
            }
        }
        e
    }

    /// Energy balance: the grains can never hold more kinetic energy than
    /// they had at the start plus all the work the intruder did on them.
    fn check_energy(&mut self) -> Result<(), EngineError> {
        if !self
            .step
            .is_multiple_of(self.config.numerics.energy_check_steps)
        {
            return Ok(());
        }
        let kinetic = self.grains.kinetic_energy();
        let supplied = self.initial_energy + self.work.max(0.0);
        if !kinetic.is_finite() {
            return Err(self.instability(InstabilityKind::NotFinite, None));
        }
        if kinetic > 1.5 * supplied + ENERGY_FLOOR {
            let g = &self.grains;
            let fastest = (0..g.len()).max_by(|&a, &b| {
                let ea = g.mass[a] * (g.vx[a].powi(2) + g.vy[a].powi(2));
                let eb = g.mass[b] * (g.vx[b].powi(2) + g.vy[b].powi(2));
                ea.total_cmp(&eb)
            });
            return Err(
                self.instability(InstabilityKind::EnergyGrowth { kinetic, supplied }, fastest)
            );
        }
        Ok(())
    }

    /// Keep the report of a force evaluation; an error if it shows the run unstable.
    fn take_force_report(&mut self, report: ForceReport) -> Result<(), EngineError> {
        self.last_force = report;
        if !report.drag.is_finite() || !report.max_x.is_finite() {
            return Err(self.instability(InstabilityKind::NotFinite, Some(report.max_x_grain)));
        }
        if report.max_x > FIT_X_MAX {
            return Err(self.instability(
                InstabilityKind::Overlap { x: report.max_x },
                Some(report.max_x_grain),
            ));
        }
        Ok(())
    }

    /// The error of grain `i` having left the cell (or become NaN).
    fn escape(&self, i: usize) -> EngineError {
        let kind = if self.grains.x[i].is_finite() && self.grains.y[i].is_finite() {
            InstabilityKind::Escaped
        } else {
            InstabilityKind::NotFinite
        };
        self.instability(kind, Some(i))
    }

    /// Add the stage times between the instants `t` (stage starts, then the end).
    fn add_stage_times(&mut self, t: [Instant; 6]) {
        let tm = &mut self.timings;
        tm.predict += (t[1] - t[0]).as_secs_f64();
        tm.neighbors += (t[2] - t[1]).as_secs_f64();
        tm.forces += (t[3] - t[2]).as_secs_f64();
        tm.kick += (t[4] - t[3]).as_secs_f64();
        tm.observe += (t[5] - t[4]).as_secs_f64();
    }

    fn instability(&self, kind: InstabilityKind, grain: Option<usize>) -> EngineError {
        let position = grain
            .filter(|&i| i < self.grains.len())
            .map(|i| (self.grains.x[i], self.grains.y[i]));
        EngineError::Unstable(Box::new(Instability {
            kind,
            step: self.step,
            time: self.time(),
            grain,
            position,
            dt: self.config.numerics.dt,
            law: self.config.numerics.law,
            dt_critical: self.critical.dt,
            dt_network: self.stability.smallest_dt,
            safe_dt: self.critical.safe_dt(self.stability.smallest_dt),
        }))
    }

    fn check_inside(&self) -> Result<(), EngineError> {
        let g = &self.grains;
        for i in 0..g.len() {
            if !(g.x[i].abs() < self.half && g.y[i].abs() < self.half) {
                return Err(EngineError::InvalidConfig(vec![format!(
                    "grain {i} at ({}, {}) m is outside the cell of half side {} m",
                    g.x[i], g.y[i], self.half
                )]));
            }
        }
        Ok(())
    }

    /// Drag statistics at every step in the ROI, a stored sample at every
    /// sampling interval of travel.
    fn observe(&mut self) {
        let roi = self.config.scene.roi_half_width;
        let in_roi = self.intruder.x.abs() <= roi;
        if in_roi && self.step > 0 {
            self.observations.drag.push(self.last_force.drag);
            self.observations.lift.push(self.last_force.lift);
        }
        let interval = self.config.numerics.sample_interval;
        if self.travel() + 1e-12 * interval >= self.next_sample as f64 * interval
            || self.is_finished()
        {
            let sample = self.sample();
            if in_roi {
                self.observations.push_roi_sample(&sample);
            }
            self.observations.held_fraction.push(sample.held_fraction);
            self.observations.samples.push(sample);
            while self.next_sample as f64 * interval <= self.travel() + 1e-12 * interval {
                self.next_sample += 1;
            }
        }
    }

    /// The grain–grain contacts (δ_n > 0) at the current positions, as
    /// (i, j, n_x, n_y).
    pub fn touching_pairs(&self) -> Vec<(u32, u32, f64, f64)> {
        let g = &self.grains;
        let mut out = Vec::new();
        for &(i, j) in &self.contacts.pairs {
            let (a, b) = (i as usize, j as usize);
            let (dx, dy) = (g.x[a] - g.x[b], g.y[a] - g.y[b]);
            let d = (dx * dx + dy * dy).sqrt();
            if d < g.radius[a] + g.radius[b] && d > 0.0 {
                out.push((i, j, dx / d, dy / d));
            }
        }
        out
    }

    /// Network statistics of the whole cell and of the region of interest now.
    pub fn network(&self) -> (NetworkStats, NetworkStats) {
        let touching = self.touching_pairs();
        let n = self.grains.len();
        let roi = self.config.scene.roi_half_width;
        let cell = network_stats(n, &touching, |_| true);
        let g = &self.grains;
        let inside = network_stats(n, &touching, |i| g.x[i].abs() <= roi && g.y[i].abs() <= roi);
        (cell, inside)
    }

    fn sample(&self) -> Sample {
        let (cell, roi) = self.network();
        let n = self.grains.len().max(1);
        Sample {
            time: self.time(),
            intruder_x: self.intruder.x,
            drag: self.last_force.drag,
            lift: self.last_force.lift,
            cell,
            roi,
            held_fraction: self.held.iter().filter(|&&h| h).count() as f64 / n as f64,
        }
    }

    /// The summary of the run so far; `wall_seconds` is the time the caller
    /// spent stepping.
    pub fn summary(&self, wall_seconds: f64) -> Summary {
        let o = &self.observations;
        let drag_mean = o.drag.mean_or_nan();
        let dt = self.config.numerics.dt;
        let per_second = |v: f64| {
            if wall_seconds > 0.0 {
                v / wall_seconds
            } else {
                f64::NAN
            }
        };
        let (min, max) = if o.drag.count > 0 {
            (o.drag.min, o.drag.max)
        } else {
            (f64::NAN, f64::NAN)
        };
        Summary {
            drag_mean,
            drag_std: if o.drag.count > 0 {
                o.drag.std()
            } else {
                f64::NAN
            },
            drag_min: min,
            drag_max: max,
            lift_mean: o.lift.mean_or_nan(),
            intruder_basal_friction: self.intruder_basal_friction,
            pull_mean: drag_mean + self.intruder_basal_friction,
            z_mean: o.cell_z.mean_or_nan(),
            rho_mean: o.cell_rho.mean_or_nan(),
            nonrattlers_mean: o.cell_nonrattlers.mean_or_nan(),
            rattlers_mean: o.cell_rattlers.mean_or_nan(),
            roi_z_mean: o.roi_z.mean_or_nan(),
            roi_rho_mean: o.roi_rho.mean_or_nan(),
            roi_nonrattlers_mean: o.roi_nonrattlers.mean_or_nan(),
            roi_rattlers_mean: o.roi_rattlers.mean_or_nan(),
            held_fraction_mean: o.held_fraction.mean_or_nan(),
            samples: o.drag.count,
            series_samples: o.samples.len() as u64,
            steps: self.step,
            grains: self.grains.len() as u64,
            dt,
            dt_critical: self.critical.dt,
            dt_over_critical: dt / self.critical.dt,
            dt_rayleigh: self.critical.rayleigh_time,
            dt_network: self.stability.smallest_dt,
            dt_network_bound: self.stability.smallest_bound,
            max_coordination: self.stability.max_coordination,
            chatter_fraction: self.stability.chatter_fraction,
            law: self.config.numerics.law,
            v0: self.config.v0,
            travel: self.travel(),
            neighbor_rebuilds: self.timings.rebuilds,
            wall_seconds,
            particle_steps_per_second: per_second(self.grains.len() as f64 * self.step as f64),
            awake_fraction: if self.step > 0 {
                self.active.integrated as f64 / (self.grains.len() as f64 * self.step as f64)
            } else {
                f64::NAN
            },
            integrated_particle_steps_per_second: per_second(self.active.integrated as f64),
            stage_seconds: self.timings,
        }
    }
}

/// Grain mass ρ h π r² [kg] of a species radius `r` [m].
fn grain_mass(s: &Scene, r: f64) -> f64 {
    s.grain_material.density * s.grain_thickness * std::f64::consts::PI * r * r
}

/// The constants of every contact kind, and the modes for the critical step.
fn contact_tables(config: &SimConfig) -> (ContactTables, Vec<ContactMode>) {
    let s = &config.simulated_scene();
    let c = &config.coefficients;
    let law = config.numerics.law;
    let radii = [s.small_diameter / 2.0, s.large_diameter / 2.0];
    let masses = [grain_mass(s, radii[0]), grain_mass(s, radii[1])];
    let names_gg = [
        ["small-small grain pair", "small-large grain pair"],
        ["small-large grain pair", "large-large grain pair"],
    ];
    let names_w = ["small grain-wall", "large grain-wall"];
    let names_i = ["small grain-intruder", "large grain-intruder"];
    let model = &config.model;
    let stiffness = model.tangential_stiffness;
    let geometry =
        |r: f64, m: f64, h: f64, a: &Material, b: &Material, mu: f64, e: f64| PairGeometry {
            radius: r,
            mass: m,
            thickness: h,
            youngs: effective_youngs_modulus(a, b),
            shear: shear_modulus_of(stiffness, a, b),
            friction: mu,
            restitution: e,
        };
    let gm = &s.grain_material;
    let mut modes = Vec::new();
    let mut grain_grain =
        [[PairParams::with_variants(law, &geometry(1.0, 1.0, 1.0, gm, gm, 0.0, 1.0), model); 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            let rc = radii[a] * radii[b] / (radii[a] + radii[b]);
            let mc = masses[a] * masses[b] / (masses[a] + masses[b]);
            let p = PairParams::with_variants(
                law,
                &geometry(rc, mc, s.grain_thickness, gm, gm, c.mu_gg, c.e_gg),
                model,
            );
            grain_grain[a][b] = p;
            if a <= b {
                let inv = 1.0 / masses[a] + 1.0 / masses[b];
                modes.push(ContactMode {
                    name: names_gg[a][b],
                    params: p,
                    inverse_mass: inv,
                    inverse_tangential_mass: 3.0 * inv,
                    damping_mass: mc,
                    reference_overlap: 0.01 * 2.0 * radii[a].min(radii[b]),
                });
            }
        }
    }
    let hi = s.grain_thickness.min(s.intruder_thickness);
    let mut grain_wall = [grain_grain[0][0]; 2];
    let mut grain_intruder = [grain_grain[0][0]; 2];
    for a in 0..2 {
        let w = PairParams::with_variants(
            law,
            &geometry(
                radii[a],
                masses[a],
                s.grain_thickness,
                gm,
                &s.wall_material,
                c.mu_gw,
                c.e_gw,
            ),
            model,
        );
        let ri = s.intruder_diameter / 2.0;
        let rc = radii[a] * ri / (radii[a] + ri);
        let i = PairParams::with_variants(
            law,
            &geometry(rc, masses[a], hi, gm, &s.intruder_material, c.mu_gi, c.e_gi),
            model,
        );
        grain_wall[a] = w;
        grain_intruder[a] = i;
        for (name, p) in [(names_w[a], w), (names_i[a], i)] {
            modes.push(ContactMode {
                name,
                params: p,
                inverse_mass: 1.0 / masses[a],
                inverse_tangential_mass: 3.0 / masses[a],
                damping_mass: masses[a],
                reference_overlap: 0.01 * 2.0 * radii[a],
            });
        }
    }
    (
        ContactTables {
            grain_grain,
            grain_wall,
            grain_intruder,
        },
        modes,
    )
}

/// The plate's friction on spin of each species, with `plate_torque = on`:
/// a flat disk of radius r under the uniform pressure m g / (π r²) feels at
/// most τ = ∫ μ p r' dA = (2/3) μ m g r, i.e. an angular deceleration
/// τ / I = (4/3) μ g / r with I = ½ m r²; the spin threshold is ω′ = v′/r,
/// the spin whose rim speed is v′. Same static/dynamic rule as translation.
fn plate_torque(config: &SimConfig) -> [Option<BasalFriction>; 2] {
    if config.model.plate_torque == variants::PlateTorque::Off {
        return [None; 2];
    }
    let s = &config.scene;
    let c = &config.coefficients;
    let spin = |r: f64| BasalFriction {
        dynamic_decel: 4.0 / 3.0 * c.mu_base_dyn_g * s.gravity / r,
        static_decel: 4.0 / 3.0 * c.mu_base_stat_g * s.gravity / r,
        v_threshold: c.v_threshold / r,
        rule: config.model.static_friction,
    };
    [
        Some(spin(s.small_diameter / 2.0)),
        Some(spin(s.large_diameter / 2.0)),
    ]
}

/// Drift every grain by Δt [s] (see [`drift_arrays`]).
fn drift_every_grain(g: &mut Particles, dt: f64, half: f64) -> Option<usize> {
    let n = g.len();
    drift_arrays(
        &mut g.x[..n],
        &mut g.y[..n],
        &g.vx[..n],
        &g.vy[..n],
        dt,
        half,
    )
}

/// Drift the grains of (x, y) by Δt [s] in a loop without branches (one
/// the compiler can vectorise); returns the lowest index outside the cell
/// of half side `half` [m] (or whose position is not a number), if any.
fn drift_arrays(
    x: &mut [f64],
    y: &mut [f64],
    vx: &[f64],
    vy: &[f64],
    dt: f64,
    half: f64,
) -> Option<usize> {
    let n = x.len();
    let (x, y, vx, vy) = (&mut x[..n], &mut y[..n], &vx[..n], &vy[..n]);
    let mut inside = true;
    for i in 0..n {
        let (x1, y1) = (x[i] + vx[i] * dt, y[i] + vy[i] * dt);
        x[i] = x1;
        y[i] = y1;
        // Written so that NaN fails the test too.
        inside &= (x1.abs() < half) & (y1.abs() < half);
    }
    if inside {
        return None;
    }
    (0..n).find(|&i| !(x[i].abs() < half && y[i].abs() < half))
}

/// What a half kick reads and writes for a run of grains: every slice
/// has the same length.
struct KickArrays<'a> {
    vx: &'a mut [f64],
    vy: &'a mut [f64],
    omega: &'a mut [f64],
    fx: &'a [f64],
    fy: &'a [f64],
    torque: &'a [f64],
    mass: &'a [f64],
    inertia: &'a [f64],
    species: &'a [u8],
    held: &'a mut [bool],
    quiet: &'a mut [bool],
}

/// What a half kick of a run of grains needs besides their arrays: the
/// plate's friction on translation and (with `plate_torque = on`) on spin
/// of each species, the half step h [s], the sleep threshold on spin
/// [rad/s], and whether it is the first half kick of a step.
type KickArgs<'a> = (
    &'a [BasalFriction; 2],
    &'a [Option<BasalFriction>; 2],
    f64,
    f64,
    bool,
);

/// Half kick of every grain (see [`kick_arrays`]).
#[inline(always)]
fn kick_every_grain<const TRACK: bool>(
    g: &mut Particles,
    held: &mut [bool],
    quiet: &mut [bool],
    args: KickArgs,
) {
    let arrays = KickArrays {
        vx: &mut g.vx,
        vy: &mut g.vy,
        omega: &mut g.omega,
        fx: &g.fx,
        fy: &g.fy,
        torque: &g.torque,
        mass: &g.mass,
        inertia: &g.inertia,
        species: &g.species,
        held,
        quiet,
    };
    kick_arrays::<TRACK>(arrays, args);
}

/// Half kick of length `h` [s] of a run of grains, in a loop whose slices
/// all have one length (so that indexing needs no checks); with `TRACK`,
/// notes in `quiet` which grains the step left exactly as they were.
#[inline(always)]
fn kick_arrays<const TRACK: bool>(
    a: KickArrays,
    (basal, spin_basal, h, spin, first_half): KickArgs,
) {
    let n = a.vx.len();
    let (vx, vy, omega) = (&mut a.vx[..n], &mut a.vy[..n], &mut a.omega[..n]);
    let (fx, fy, torque) = (&a.fx[..n], &a.fy[..n], &a.torque[..n]);
    let (mass, inertia, species) = (&a.mass[..n], &a.inertia[..n], &a.species[..n]);
    let held = &mut a.held[..n];
    let quiet = &mut a.quiet[..n];
    for i in 0..n {
        let k = kick_grain(
            &basal[species[i] as usize],
            spin_basal[species[i] as usize].as_ref(),
            (vx[i], vy[i], omega[i]),
            (fx[i], fy[i], torque[i]),
            (mass[i], inertia[i]),
            h,
            spin,
        );
        vx[i] = k.vx;
        vy[i] = k.vy;
        omega[i] = k.omega;
        held[i] = k.held;
        if TRACK {
            quiet[i] = k.same && (first_half || quiet[i]);
        }
    }
}

/// A grain's state after a half kick.
struct KickedGrain {
    vx: f64,
    vy: f64,
    omega: f64,
    held: bool,
    /// The kick left velocity and spin as they were, bit for bit (or, with a
    /// spin threshold, the grain is held and spins slower than it).
    same: bool,
}

/// Half kick of length `h` [s] of one grain: velocity and spin (vx, vy, ω),
/// contact force and torque, (mass, moment of inertia), plate friction `b`.
#[inline(always)]
fn kick_grain(
    b: &BasalFriction,
    spin_b: Option<&BasalFriction>,
    (vx, vy, omega): (f64, f64, f64),
    (fx, fy, torque): (f64, f64, f64),
    (mass, inertia): (f64, f64),
    h: f64,
    spin: f64,
) -> KickedGrain {
    let inv_m = 1.0 / mass;
    let k = half_kick(b, vx, vy, fx * inv_m, fy * inv_m, h);
    let omega1 = match spin_b {
        None => omega + torque / inertia * h,
        // Plate torque: the translation rule in one dimension (vy = 0).
        Some(sb) => half_kick(sb, omega, 0.0, torque / inertia, 0.0, h).vx,
    };
    let same = k.vx.to_bits() == vx.to_bits()
        && k.vy.to_bits() == vy.to_bits()
        && (omega1.to_bits() == omega.to_bits() || (spin > 0.0 && k.held && omega1.abs() <= spin));
    KickedGrain {
        vx: k.vx,
        vy: k.vy,
        omega: omega1,
        held: k.held,
        same,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plate_torque_holds_a_spin_below_its_static_bound_and_not_above() {
        let mut config = SimConfig::new(Scene::small(), 1e-3, 1);
        config.model.plate_torque = variants::PlateTorque::On;
        let spin = plate_torque(&config);
        let (s, c) = (&config.scene, &config.coefficients);
        let r = s.small_diameter / 2.0;
        let m = grain_mass(s, r);
        let inertia = 0.5 * m * r * r;
        // A flat disk under uniform pressure: |τ| ≤ (2/3) μ_s m g r at rest.
        let bound = 2.0 / 3.0 * c.mu_base_stat_g * m * s.gravity * r;
        let basal = BasalFriction {
            dynamic_decel: c.mu_base_dyn_g * s.gravity,
            static_decel: c.mu_base_stat_g * s.gravity,
            v_threshold: c.v_threshold,
            rule: variants::StaticFriction::Hold,
        };
        let h = 5e-6;
        let kick = |spin_b: Option<&BasalFriction>, torque: f64| {
            kick_grain(
                &basal,
                spin_b,
                (0.0, 0.0, 0.0),
                (0.0, 0.0, torque),
                (m, inertia),
                h,
                0.0,
            )
        };
        let below = kick(spin[0].as_ref(), 0.98 * bound);
        assert_eq!(below.omega, 0.0);
        assert!(below.same && below.held);
        let above = kick(spin[0].as_ref(), 1.02 * bound);
        let expected = 0.02 * bound / inertia * h;
        assert!((above.omega - expected).abs() < 1e-9 * expected);
        // Without plate torque any torque spins the grain.
        let free = kick(None, 0.5 * bound);
        assert_eq!(free.omega, 0.5 * bound / inertia * h);
    }
}
