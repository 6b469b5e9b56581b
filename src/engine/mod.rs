//! The 2D discrete-element engine (docs/model.md). It knows nothing of campaigns
//! or SQL: a [`World`] is built from a [`SimConfig`] and a [`Packing`], and
//! [`World::step`] advances it by one time step as a short list of named,
//! timed stages.
//!
//! A world keeps four kinds of data apart: the settings of the run and the
//! constants derived from them, the exact state ([`state::State`]: what a
//! snapshot holds, see [`snapshot`]), the workspace of a step (rebuilt from
//! the state) and the counters of this process (wall time per stage, wake
//! counts), which are never part of the state.

pub mod active;
pub mod basal;
pub mod codec;
pub mod contact_law;
pub mod contacts;
pub mod cpu;
pub mod error;
pub mod forces;
pub mod integrator;
mod lanes;
pub mod neighbors;
pub mod observe;
mod order;
pub mod packing;
pub mod parallel;
pub mod particles;
pub mod scene;
pub mod snapshot;
mod split;
pub mod stability;
pub mod state;
pub mod tables;
pub mod variants;

use active::{ActiveSet, AwakeCensus, Crowding, SleepThresholds, SLEEP_CHECK_STEPS};
use basal::{half_kick, BasalFriction};
use contact_law::FIT_X_MAX;
use contacts::{Adjacency, ContactList, GrainForce};
pub use error::EngineError;
use integrator::{
    critical_step, drift_every_grain, drift_listed, drift_masked, kick_every_grain, kick_listed,
    kick_masked, CriticalStep, Instability, InstabilityKind, KickArrays,
};
use neighbors::{BuildReference, Candidates, InnerList, Moving, NeighborGrid};
use observe::{NetworkStats, Observations, RunFacts, Sample, Stage};
pub use observe::{StageTimings, Summary};
use packing::Packing;
use parallel::Threads;
use particles::{Intruder, Particles};
pub use scene::{Coefficients, Numerics, Scene, SimConfig};
use split::{Crew, GrainStage, Job, SplitStage, SplitWay};
use stability::{ChatterCount, NetworkEstimator, NetworkStep};
use state::{ForceReport, StabilityState, State};
use std::time::Instant;
use tables::{contact_tables, plate_torque, ContactTables};

/// Version of the physics and numerics: part of every job's identity, so
/// that results of an older engine are never mistaken for current ones.
pub const MODEL_VERSION: &str = "grainsweep-model-3";

/// A key of a run's settings and of the model version, so that a snapshot
/// is only ever restored into the run it was taken from.
fn run_key(config: &SimConfig) -> u64 {
    let json = serde_json::to_string(config).expect("a config serialises");
    codec::fnv1a64(json.as_bytes()) ^ codec::fnv1a64(MODEL_VERSION.as_bytes())
}

/// Smallest energy [J] the energy-balance guard considers, so that round-off
/// on a system at rest is not taken for growth.
const ENERGY_FLOOR: f64 = 1e-12;

/// A simulation in progress: its settings, its exact state, the workspace
/// of a step (rebuilt from the state), the counters of a process (never
/// part of the state) and the threads it runs on.
#[derive(Debug, Clone)]
pub struct World {
    settings: Settings,
    state: State,
    workspace: Workspace,
    counters: Counters,
    threads: Threads,
}

/// What a run was started with and the constants derived from it.
#[derive(Debug, Clone)]
struct Settings {
    config: SimConfig,
    /// Half side of the cell [m].
    half: f64,
    tables: ContactTables,
    basal: [BasalFriction; 2],
    /// Plate friction on spin per species, unless `plate_torque = off`.
    spin_basal: [Option<BasalFriction>; 2],
    /// Plate friction on the intruder [N].
    intruder_basal_friction: f64,
    critical: CriticalStep,
    total_steps: u64,
    /// Whether grains may sleep at all (off: every grain is integrated).
    active_set: bool,
    crowding: Crowding,
    /// Run every step on the awake grains' lists even when every grain is
    /// awake (for benchmarks and tests of the list path).
    lists_always: bool,
    /// Whether a Δt above the network's critical step stops the run (the
    /// default); off only to measure where the integration really fails.
    network_guard: bool,
    /// Where a split step cuts the grain pair list, as the first grain of
    /// each part and the grain count (none: where the parts' times say).
    split_cuts: Option<Vec<usize>>,
}

/// What a step works with besides the state: scratch buffers, written
/// before they are read, and the adjacency and the pairs' reach², derived
/// from the contact lists (made with them, and on restore, see
/// [`World::derive_from_lists`]).
#[derive(Debug, Clone, Default)]
struct Workspace {
    grid: NeighborGrid,
    /// The candidates of the last grid build; the contact lists hold the
    /// grain pairs of `inner` among them, and every wall and intruder
    /// candidate.
    candidates: Candidates,
    inner: InnerList,
    /// Each grain's contacts, from the contact lists.
    adjacency: Adjacency,
    /// (r_i + r_j)² of each listed grain pair [m²], from the contact lists
    /// (see [`forces::pair_reach2`]).
    pair_reach2: Vec<f64>,
    woken: Vec<bool>,
    /// fx, fy and torque before a force evaluation.
    previous_force: [Vec<f64>; 3],
    estimator: NetworkEstimator,
    /// Whether the step under way ends with a sleep check (see
    /// [`World::ends_with_sleep_check`]).
    sleep_check: bool,
    /// Whether the last step's second half kick is still to do: the next
    /// step's predict does it (see [`World::close_and_predict`]). Set only
    /// within `advance`, which does it before it returns.
    closing_kick_due: bool,
}

/// What this process measured while stepping: wall-clock time per stage
/// and counts that are diagnostics, not results.
#[derive(Debug, Clone, Default)]
struct Counters {
    timings: StageTimings,
    /// Sleeping grains woken by a change of their force.
    wakes: u64,
    /// Times every grain was woken because too many were awake.
    crowded_wakes: u64,
    /// Sleep checks that put no grain to sleep because too many would
    /// have stayed awake.
    crowded_sleep_checks: u64,
    /// Steps and integrated grain-steps taken by this process (a restored
    /// run counts from its restore), for the speed figures.
    steps: u64,
    integrated: u64,
    /// Steps whose second half kick waited for the next step's predict.
    merged_kicks: u64,
    /// When the stage under way started.
    lap: Option<Instant>,
}

impl World {
    /// A world on `packing`, which must have been built for `config.scene`;
    /// its grains are numbered along a Morton curve (`order`), not in the
    /// packing's order.
    pub fn new(config: SimConfig, packing: &Packing) -> Result<World, EngineError> {
        config.validate()?;
        packing.check_scene(&config.scene)?;
        let s = &config.scene;
        let radii = [s.small_diameter / 2.0, s.large_diameter / 2.0];
        // Grains numbered along a Morton curve, so that neighbours are near
        // in memory and each thread of a split step owns a region (`order`).
        let by_curve = order::morton_order(&packing.x, &packing.y, s.box_side() / 2.0);
        let grains = Particles::at_rest(
            &order::permuted(&packing.x, &by_curve),
            &order::permuted(&packing.y, &by_curve),
            &order::permuted(&packing.species, &by_curve),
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
        grains.derive_inverse_mass();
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
        let settings = Settings {
            intruder_basal_friction: c.mu_base_dyn_i * intruder_mass * s.gravity,
            config,
            half,
            tables,
            basal,
            spin_basal,
            critical,
            total_steps,
            active_set: true,
            crowding: Crowding::default(),
            lists_always: false,
            network_guard: true,
            split_cuts: None,
        };
        let state = State {
            step: 0,
            grains,
            held: vec![false; n],
            intruder,
            contacts: ContactList::default(),
            reference: BuildReference::default(),
            sleeping_displacement: 0.0,
            rebuilds: 0,
            last_force: ForceReport::default(),
            intruder_work: 0.0,
            initial_energy: 0.0,
            observations: Observations::default(),
            next_sample: 0,
            forces_ready: false,
            active: ActiveSet::new(n),
            stability: StabilityState::default(),
        };
        let workspace = Workspace {
            grid,
            inner: InnerList::new(settings.config.numerics.skin),
            woken: vec![false; n],
            ..Workspace::default()
        };
        let mut world = World {
            settings,
            state,
            workspace,
            counters: Counters::default(),
            threads: Threads::default(),
        };
        world.check_inside()?;
        world.rebuild_neighbors();
        Ok(world)
    }

    /// The exact state of this run as a snapshot: everything the following
    /// steps depend on, so that [`World::restore`] continues bit for bit,
    /// with what they do not read cleared ([`ContactList::clear_unread`]).
    pub fn snapshot(&self) -> Vec<u8> {
        assert!(
            !self.workspace.closing_kick_due,
            "a snapshot with a half kick still to do"
        );
        let mut state = self.state_with_candidates();
        state.contacts.clear_unread(&state.active.awake);
        snapshot::encode(&state, run_key(&self.settings.config))
    }

    /// The motion of the run as bytes (see [`State::motion_bytes`]), with
    /// every candidate pair listed: equal for runs that cut their short
    /// pair lists at other steps.
    pub fn motion_bytes(&self) -> Vec<u8> {
        self.state_with_candidates().motion_bytes()
    }

    /// The state with every candidate pair of the last grid build in the
    /// contact list, as if the pairs were never cut short: a pair not in
    /// the short list is inert (see [`InnerList`]), and is listed as such.
    /// Its bytes depend on the run alone, not on where the short lists
    /// were cut.
    fn state_with_candidates(&self) -> State {
        let mut state = self.state.clone();
        let short = state.contacts.pairs.len();
        let matched = state
            .contacts
            .carry_pairs(self.workspace.candidates.pairs.clone());
        let chatter = &mut state.stability.chatter;
        chatter.carry_pairs(short, &matched);
        chatter.forget_closed_window();
        state
    }

    /// Continue the run of `config` on `packing` from a [`World::snapshot`]:
    /// the settings and workspace are built as for a new run, then the
    /// state is replaced and what the workspace derives from it rebuilt. A
    /// damaged snapshot, one of another format version or of another run
    /// is an error.
    pub fn restore(
        config: SimConfig,
        packing: &Packing,
        bytes: &[u8],
    ) -> Result<World, EngineError> {
        let mut w = World::new(config, packing)?;
        let fresh = std::mem::take(&mut w.state.grains);
        w.state = snapshot::decode(bytes, run_key(&w.settings.config), fresh)
            .map_err(EngineError::Checkpoint)?;
        // A snapshot lists every candidate of the grid build it was made
        // after; the short list is cut from them here.
        let c = &w.state.contacts;
        w.workspace.candidates = Candidates {
            pairs: c.pairs.clone(),
            walls: c.walls.clone(),
            intruder: c.intruder.clone(),
        };
        w.cut_inner();
        Ok(w)
    }

    /// The settings of this run.
    pub fn config(&self) -> &SimConfig {
        &self.settings.config
    }

    /// The critical-step estimate of docs/model.md for this run's law and materials.
    pub fn critical_step(&self) -> &CriticalStep {
        &self.settings.critical
    }

    /// Steps taken so far.
    pub fn step_index(&self) -> u64 {
        self.state.step
    }

    /// Steps the run takes: the configured travel, or up to the first step
    /// beyond the region of interest (see [`SimConfig::run_steps`]).
    pub fn total_steps(&self) -> u64 {
        self.settings.total_steps
    }

    /// Whether the configured travel is done.
    pub fn is_finished(&self) -> bool {
        self.state.step >= self.settings.total_steps
    }

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.state.step as f64 * self.settings.config.numerics.dt
    }

    /// Travel of the intruder so far [m].
    pub fn travel(&self) -> f64 {
        self.state.intruder.x - self.state.intruder.start_x
    }

    /// Drag at the last force evaluation [N].
    pub fn drag(&self) -> f64 {
        self.state.last_force.drag
    }

    /// Everything observed so far.
    pub fn observations(&self) -> &Observations {
        &self.state.observations
    }

    /// Wall time per stage spent by this process (a restored run counts
    /// from its restore; not part of the state); `rebuilds` counts the
    /// whole run's neighbor-list rebuilds.
    pub fn timings(&self) -> StageTimings {
        StageTimings {
            rebuilds: self.state.rebuilds,
            ..self.counters.timings
        }
    }

    /// The exact state of the run (what a snapshot holds).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The grains.
    pub fn grains(&self) -> &Particles {
        &self.state.grains
    }

    /// The grains, to edit by hand before the first step (for tests and
    /// special scenes): forces, the first sample, 1/m and the neighbor
    /// lists (with each listed pair's reach²) are made at the first step,
    /// so a mass or radius edited later is not taken.
    pub fn grains_mut(&mut self) -> &mut Particles {
        &mut self.state.grains
    }

    /// The intruder.
    pub fn intruder(&self) -> &Intruder {
        &self.state.intruder
    }

    /// Whether the plate held grain `i` at the last kick.
    pub fn is_held(&self, i: usize) -> bool {
        self.state.held[i]
    }

    /// Let grains sleep (the default) or integrate every grain at every step.
    pub fn set_active_set(&mut self, enabled: bool) {
        self.settings.active_set = enabled;
        if !enabled {
            self.state.active.wake_all(self.state.grains.len());
        }
    }

    /// Wake everyone when more than `wake_all_above` of the grains are
    /// awake, let grains sleep only when at most `sleep_below` would stay
    /// awake (fractions; 1 and 1: sleep whenever possible). A matter of
    /// speed only: every choice gives the same results.
    pub fn set_crowding_limits(&mut self, wake_all_above: f64, sleep_below: f64) {
        self.settings.crowding = Crowding {
            wake_all_above,
            sleep_below,
        };
    }

    /// The limits of [`World::set_crowding_limits`].
    pub fn crowding_limits(&self) -> Crowding {
        self.settings.crowding
    }

    /// Run the stages of a step on `n` threads (1: on the calling thread),
    /// keeping the split threshold of [`World::set_thread_split`]. The
    /// results do not depend on `n`.
    pub fn set_threads(&mut self, n: usize) -> Result<(), EngineError> {
        let min_items = self.threads.min_items();
        self.threads = Threads::new(n).map_err(|e| EngineError::InvalidConfig(vec![e]))?;
        // A split threshold set before (`set_thread_split`) stays; cuts
        // given for another thread count do not.
        self.threads.split_from(min_items);
        if self
            .settings
            .split_cuts
            .as_ref()
            .is_some_and(|c| c.len() != self.threads.count() + 1)
        {
            self.settings.split_cuts = None;
        }
        Ok(())
    }

    /// Split a step over the threads only when it integrates at least
    /// `min_items` grains (default 1024): every grain, or while some
    /// sleep, the awake ones. The results do not depend on it.
    pub fn set_thread_split(&mut self, min_items: usize) {
        self.threads.split_from(min_items);
    }

    /// Cut the grains of a split step's stages, and the grain pair list of
    /// its contacts stage, at these grains: the first grain of each of the
    /// threads' parts, then the grain count (`threads` + 1 entries, not
    /// decreasing); while some grains sleep, the awake list in the same
    /// shares, and the listed pairs at the same grains; `None` (the
    /// default): where the time each part took says, moved at every step.
    /// The results do not depend on it; for tests of any cut. A change of
    /// the thread count drops cuts given for another.
    pub fn set_split_cuts(&mut self, cuts: Option<Vec<usize>>) -> Result<(), EngineError> {
        if let Some(c) = &cuts {
            let n = self.state.grains.len();
            let parts = self.threads.count();
            let valid = c.len() == parts + 1
                && c[0] == 0
                && c[parts] == n
                && c.windows(2).all(|w| w[0] <= w[1]);
            if !valid {
                return Err(EngineError::InvalidConfig(vec![format!(
                    "split cuts {c:?}: {} grains from 0 to {n}, not decreasing, for {parts} threads",
                    parts + 1
                )]));
            }
        }
        self.settings.split_cuts = cuts;
        Ok(())
    }

    /// Take the awake grains' list path even when every grain is awake
    /// (default off: then plain loops run). The results do not depend on it.
    pub fn set_lists_always(&mut self, on: bool) {
        self.settings.lists_always = on;
    }

    /// Whether this step runs the plain loops over every grain.
    fn plain_path(&self) -> bool {
        !self.settings.lists_always && self.state.active.awake_list.len() == self.state.grains.len()
    }

    /// Threads a step runs on.
    pub fn thread_count(&self) -> usize {
        self.threads.count()
    }

    /// Number of grains integrated at the last step.
    pub fn awake_count(&self) -> usize {
        self.state.active.awake_count()
    }

    /// Who the awake grains are (see [`AwakeCensus`]).
    pub fn awake_census(&self) -> AwakeCensus {
        let g = &self.state.grains;
        AwakeCensus::of(
            &self.state.active.awake,
            (&g.omega, &g.radius, &g.x, &self.state.held),
            self.state.intruder.x,
        )
    }

    /// Give grain `i` the velocity (vx, vy) [m/s] by hand, e.g. to start an
    /// avalanche; a sleeping grain wakes.
    pub fn set_grain_velocity(&mut self, i: usize, vx: f64, vy: f64) {
        let g = &self.state.grains;
        // The energy balance counts the kick as energy supplied.
        self.state.initial_energy +=
            0.5 * g.mass[i] * (vx * vx + vy * vy - g.vx[i].powi(2) - g.vy[i].powi(2));
        self.state.grains.vx[i] = vx;
        self.state.grains.vy[i] = vy;
        if !self.state.active.awake[i] {
            self.state
                .active
                .refresh(&self.workspace.adjacency, &self.state.contacts);
            self.state
                .active
                .wake(i, &self.workspace.adjacency, &self.state.contacts);
        }
    }

    /// Sleeping grains woken so far by a change of their contact force
    /// (by this process: a counter, not part of the state).
    pub fn wake_count(&self) -> u64 {
        self.counters.wakes
    }

    /// Times every grain was woken because more than the crowding limit
    /// were awake (by this process: a counter, not part of the state).
    pub fn crowded_wake_count(&self) -> u64 {
        self.counters.crowded_wakes
    }

    /// Sleep checks that let no grain sleep because more than the crowding
    /// limit would have stayed awake (by this process, as above).
    pub fn crowded_sleep_check_count(&self) -> u64 {
        self.counters.crowded_sleep_checks
    }

    /// Steps (taken by this process) whose second half kick waited to run
    /// in one pass with the next step's first (see
    /// [`World::closing_kick_can_wait`]; after the last step of an
    /// `advance` that stops on an error, on its own).
    pub fn merged_kick_count(&self) -> u64 {
        self.counters.merged_kicks
    }

    /// Grain-steps integrated so far.
    pub fn integrated_grain_steps(&self) -> u64 {
        self.state.active.integrated
    }

    /// Work done by the intruder on the grains so far [J].
    pub fn intruder_work(&self) -> f64 {
        self.state.intruder_work
    }

    /// Contact forces, drag and the first sample at the current state, done
    /// once before the first step (and after a state was edited by hand).
    fn prepare(&mut self) -> Result<(), EngineError> {
        // The masses may have been edited by hand (`grains_mut`).
        self.state.grains.derive_inverse_mass();
        // The forces evaluated now are those at the end of step `step`.
        self.workspace.sleep_check = self.ends_with_sleep_check(self.state.step);
        self.rebuild_neighbors();
        self.compute_forces()?;
        if self.state.step == 0 {
            self.state.initial_energy =
                self.state.grains.kinetic_energy() + self.elastic_energy_bound();
            // Whether the plate holds each grain at t = 0: the static rule of a
            // half kick of zero length.
            let g = &self.state.grains;
            for i in 0..g.len() {
                let b = &self.settings.basal[g.species[i] as usize];
                let (ax, ay) = (g.fx[i] / g.mass[i], g.fy[i] / g.mass[i]);
                self.state.held[i] = half_kick(b, g.vx[i], g.vy[i], ax, ay, 0.0).held;
            }
            self.observe();
        }
        self.state.forces_ready = true;
        Ok(())
    }

    /// Advance by one time step: the stages of DESIGN.md, each timed; its
    /// second half kick is done before it returns.
    pub fn step(&mut self) -> Result<(), EngineError> {
        // Only `advance` leaves a kick to the next step; one that a panic
        // in it left due is done first.
        self.close_due_kick();
        self.step_of_advance(false)
    }

    /// [`World::step`], whose second half kick may wait for the next
    /// step's predict if `another_follows` (`advance` steps on).
    fn step_of_advance(&mut self, another_follows: bool) -> Result<(), EngineError> {
        if !self.state.forces_ready {
            self.prepare()?;
        }
        self.begin_step();
        self.timed(Stage::Predict, World::predict)?;
        self.timed(Stage::Neighbors, World::update_neighbors);
        self.timed(Stage::Forces, World::compute_forces)?;
        self.timed(Stage::Kick, |w| w.correct(another_follows));
        self.timed(Stage::Observe, World::observe_and_guard)
    }

    /// Whether step number `step` (counting from 1; 0 is the start) ends
    /// with a search for grains that may sleep. The one place that decides
    /// it: the steps of a sleep check note which grains they left as they
    /// were, the others need not.
    fn ends_with_sleep_check(&self, step: u64) -> bool {
        self.settings.active_set && step.is_multiple_of(SLEEP_CHECK_STEPS)
    }

    /// Start the clock of a step and note whether it ends with a sleep check.
    fn begin_step(&mut self) {
        self.workspace.sleep_check = self.ends_with_sleep_check(self.state.step + 1);
        self.counters.steps += 1;
        self.counters.lap = Some(Instant::now());
    }

    /// Run `stage` and add its wall time to the stage's counter.
    #[inline(always)]
    fn timed<T>(&mut self, stage: Stage, run: impl FnOnce(&mut World) -> T) -> T {
        let out = run(self);
        let now = Instant::now();
        if let Some(start) = self.counters.lap.replace(now) {
            *self.counters.timings.of(stage) += (now - start).as_secs_f64();
        }
        out
    }

    /// Wake everyone if too many are awake, and bring the work lists of the
    /// active set up to date.
    fn update_active_lists(&mut self) {
        let crowding = self.settings.crowding;
        if self
            .state
            .active
            .wake_all_if_crowded(crowding.wake_all_above)
        {
            self.counters.crowded_wakes += 1;
        }
        self.state
            .active
            .refresh(&self.workspace.adjacency, &self.state.contacts);
    }

    /// Predict: first half kick and drift of the awake grains, the intruder
    /// moved to its place at the new step.
    fn predict(&mut self) -> Result<(), EngineError> {
        let dt = self.settings.config.numerics.dt;
        self.update_active_lists();
        let awake = self.state.active.awake_list.len() as u64;
        self.state.active.integrated += awake;
        self.counters.integrated += awake;
        let escaped = if self.workspace.closing_kick_due && self.plain_path() {
            self.close_and_predict(dt)
        } else {
            self.close_due_kick();
            self.kick(0.5 * dt, true);
            self.drift(dt)
        };
        self.move_intruder();
        match escaped {
            Some(i) => Err(self.escape(i)),
            None => Ok(()),
        }
    }

    /// Count the step and put the intruder where the drive has it [m].
    fn move_intruder(&mut self) {
        let dt = self.settings.config.numerics.dt;
        self.state.step += 1;
        let i = &mut self.state.intruder;
        i.x = i.start_x + self.settings.config.v0 * (self.state.step as f64 * dt);
    }

    /// Rebuild the neighbor lists if some body may have closed the skin,
    /// or cut the short pair list again if some grain may have closed its.
    fn update_neighbors(&mut self) {
        let n = self.state.grains.len();
        let inner = &self.workspace.inner;
        assert_eq!(
            inner.reference.x.len(),
            n,
            "a short list cut for {n} grains"
        );
        let (x, y) = (&self.state.grains.x, &self.state.grains.y);
        let moved2 = if self.plain_path() {
            inner.reference.largest_move2(x, y, 0, n)
        } else {
            inner.reference.largest_move2_among(x, y, self.moving())
        };
        let moved = moved2.sqrt().max(inner.sleeping_displacement);
        self.update_lists(moved);
    }

    /// The grains that may have moved since the last step, on the lists.
    fn moving(&self) -> Moving<'_> {
        let active = &self.state.active;
        if active.awake_masks_pay() {
            Moving::Flagged(&active.awake)
        } else {
            Moving::Listed(&active.awake_list)
        }
    }

    /// Rebuild the neighbor lists where the skin may have been closed (the
    /// test of [`BuildReference::needs_rebuild`], or on the lists
    /// [`BuildReference::needs_rebuild_among`], whenever the grains'
    /// displacement since the last cut, `moved` [m], does not settle it,
    /// see [`InnerList::candidates_hold`]), else cut the short pair list
    /// again if some grain moved half its skin.
    fn update_lists(&mut self, moved: f64) {
        let skin = self.settings.config.numerics.skin;
        let (x, y) = (&self.state.grains.x, &self.state.grains.y);
        let reference = &self.state.reference;
        let intruder_x = self.state.intruder.x;
        let inner = &self.workspace.inner;
        let settled = inner.candidates_hold(moved, (intruder_x - reference.intruder_x).abs(), skin);
        self.counters.timings.full_checks += u64::from(!settled);
        let rebuild = reference.x.len() != x.len()
            || (!settled
                && if self.plain_path() {
                    reference.needs_rebuild(x, y, intruder_x, skin)
                } else {
                    reference.needs_rebuild_among(
                        x,
                        y,
                        self.moving(),
                        self.state.sleeping_displacement,
                        intruder_x,
                        skin,
                    )
                });
        if rebuild {
            self.rebuild_neighbors();
        } else if inner.due(moved) {
            self.workspace.inner.adapt(self.state.step, skin);
            self.cut_inner();
        }
    }

    /// Correct: plate friction and the second half kick, then, at a sleep
    /// check, quiet grains fall asleep.
    fn correct(&mut self, another_follows: bool) {
        if self.closing_kick_can_wait(another_follows) {
            self.defer_closing_kick();
            return;
        }
        self.kick(0.5 * self.settings.config.numerics.dt, false);
        if self.workspace.sleep_check {
            self.sleep_quiet_grains();
        }
    }

    /// Whether the second half kick of the step under way can wait for the
    /// next step's predict: when `another_follows` in this `advance`, on
    /// the plain path, and when nothing reads the grains' velocities or
    /// plate holds before it: neither step ends with a sleep check, and
    /// this one stores no sample and checks no energy (observe reads
    /// otherwise only the drag and the contacts, which the kick leaves).
    /// Only a sleep check puts grains to sleep, so the next step is on the
    /// plain path too, split or on this thread.
    fn closing_kick_can_wait(&self, another_follows: bool) -> bool {
        another_follows
            && self.plain_path()
            && !self.workspace.sleep_check
            && !self.ends_with_sleep_check(self.state.step + 1)
            && !self.energy_check_due()
            && !self.sample_due()
    }

    /// Leave the second half kick of the step under way to the next
    /// step's predict.
    fn defer_closing_kick(&mut self) {
        self.workspace.closing_kick_due = true;
        self.counters.merged_kicks += 1;
    }

    /// The second half kick of the last step, if it is still to do: of
    /// every grain, as that step was on the plain path.
    fn close_due_kick(&mut self) {
        if std::mem::take(&mut self.workspace.closing_kick_due) {
            let s = &self.settings;
            let h = 0.5 * s.config.numerics.dt;
            let args = (
                &s.basal,
                &s.spin_basal,
                h,
                s.config.numerics.sleep.spin,
                false,
            );
            let (g, held, quiet) = (
                &mut self.state.grains,
                &mut self.state.held,
                &mut self.state.active.quiet,
            );
            kick_every_grain::<false>(g, held, quiet, args);
        }
    }

    /// The second half kick of the last step and the first half kick and
    /// drift of this one in one pass over every grain (see
    /// [`integrator::close_and_predict`]); returns the lowest grain that
    /// left the cell, if any.
    fn close_and_predict(&mut self, dt: f64) -> Option<usize> {
        self.workspace.closing_kick_due = false;
        let (arrays, xy) = KickArrays::and_positions(
            &mut self.state.grains,
            &mut self.state.held,
            &mut self.state.active.quiet,
        );
        let s = &self.settings;
        let args = (
            &s.basal,
            &s.spin_basal,
            0.5 * dt,
            s.config.numerics.sleep.spin,
        );
        integrator::close_and_predict(arrays, xy, args, dt, s.half)
    }

    /// Observe: the intruder's work, drag statistics and samples, and the
    /// guards (energy, network step, chatter).
    fn observe_and_guard(&mut self) -> Result<(), EngineError> {
        let c = &self.settings.config;
        self.state.intruder_work += self.state.last_force.drag * c.v0 * c.numerics.dt;
        self.observe();
        self.check_energy()?;
        self.check_stability()
    }

    /// Step until the travel is done or `max_steps` more steps were taken.
    pub fn advance(&mut self, max_steps: u64) -> Result<(), EngineError> {
        let end = self
            .settings
            .total_steps
            .min(self.state.step.saturating_add(max_steps));
        let result = (|| {
            while self.state.step < end {
                if self.threads.count() > 1 && self.split_way().is_some() {
                    self.advance_split(end)?;
                } else {
                    self.step_of_advance(self.state.step + 1 < end)?;
                }
            }
            Ok(())
        })();
        self.close_due_kick();
        result
    }

    /// Steps up to `end` on this job's threads, with workers that live for
    /// this call, while enough grains are awake to split a step (those
    /// that end with a sleep check run on this thread); returns when too
    /// few are.
    fn advance_split(&mut self, end: u64) -> Result<(), EngineError> {
        let crew = Crew::new(self.threads.count(), self.settings.split_cuts.as_deref());
        std::thread::scope(|s| {
            for part in 1..crew.parts {
                let crew = &crew;
                s.spawn(move || crew.work(part));
            }
            // A panic here ends the workers too, instead of leaving them
            // waiting (and the scope with them).
            let _break = crew.break_on_unwind();
            let result = (|| {
                while self.state.step < end {
                    let follows = self.state.step + 1 < end;
                    match self.split_way() {
                        Some(SplitWay::Plain) => self.step_split(&crew, follows)?,
                        Some(SplitWay::Listed) => self.step_listed_split(&crew, follows)?,
                        // A step that ends with a sleep check.
                        None if self.worth_splitting_now() => self.step_of_advance(follows)?,
                        None => break,
                    }
                }
                Ok(())
            })();
            crew.stop();
            result
        })
    }

    /// How the next step can run split, if it can: forces ready, enough
    /// grains awake (every grain: the plain path, else the lists), and no
    /// sleep check at its end (which needs what the one-thread pass notes
    /// about each grain). Brings the active set's lists up to date.
    fn split_way(&mut self) -> Option<SplitWay> {
        let n = self.state.grains.len();
        if !self.state.forces_ready
            || self.state.reference.x.len() != n
            || self.workspace.inner.reference.x.len() != n
        {
            return None;
        }
        self.update_active_lists();
        if !self.worth_splitting_now() || self.ends_with_sleep_check(self.state.step + 1) {
            return None;
        }
        Some(if self.plain_path() {
            SplitWay::Plain
        } else {
            SplitWay::Listed
        })
    }

    /// Whether the grains the step integrates, as the lists stand, are
    /// enough to split it.
    fn worth_splitting_now(&self) -> bool {
        let integrated = if self.plain_path() {
            self.state.grains.len()
        } else {
            self.state.active.awake_list.len()
        };
        self.threads.worth_splitting(integrated)
    }

    /// The raw parts of the world for `stage` of a split step.
    fn split_job(&mut self, stage: SplitStage) -> Job {
        // The workers take each array as a pointer and the grain count.
        let n = self.state.grains.len();
        assert!(
            self.state.grain_arrays_have(n) && self.state.active.quiet.len() == n,
            "grain arrays of another length than {n} grains"
        );
        let g = &mut self.state.grains;
        let c = &mut self.state.contacts;
        let active = &mut self.state.active;
        assert!(
            active.awake.len() == n
                && c.pair_records.len() == c.pairs.len()
                && self.workspace.pair_reach2.len() == c.pairs.len(),
            "active set, records or reach² of another length"
        );
        let first_pair_grain = self.workspace.adjacency.first_pair_grains();
        assert_eq!(
            first_pair_grain.len(),
            g.len(),
            "adjacency of another grain count"
        );
        Job {
            stage,
            n: g.len(),
            x: g.x.as_mut_ptr(),
            y: g.y.as_mut_ptr(),
            vx: g.vx.as_mut_ptr(),
            vy: g.vy.as_mut_ptr(),
            omega: g.omega.as_mut_ptr(),
            fx: g.fx.as_mut_ptr(),
            fy: g.fy.as_mut_ptr(),
            torque: g.torque.as_mut_ptr(),
            radius: g.radius.as_ptr(),
            inverse_mass: g.inverse_mass.as_ptr(),
            inertia: g.inertia.as_ptr(),
            species: g.species.as_ptr(),
            held: self.state.held.as_mut_ptr(),
            quiet: active.quiet.as_mut_ptr(),
            reference_x: self.workspace.inner.reference.x.as_ptr(),
            reference_y: self.workspace.inner.reference.y.as_ptr(),
            pairs: c.pairs.as_ptr(),
            first_pair_grain: first_pair_grain.as_ptr(),
            pair_history: c.pair_history.as_mut_ptr(),
            pair_reach2: self.workspace.pair_reach2.as_ptr(),
            pair_count: c.pairs.len(),
            walls: c.walls.as_ptr(),
            wall_history: c.wall_history.as_mut_ptr(),
            wall_count: c.walls.len(),
            intruder: c.intruder.as_ptr(),
            intruder_records: c.intruder_records.as_ptr(),
            intruder_count: c.intruder_records.len(),
            awake: active.awake.as_ptr(),
            awake_list: active.awake_list.as_ptr(),
            awake_count: active.awake_list.len(),
            pair_list: active.pair_list.as_ptr(),
            pair_list_count: active.pair_list.len(),
            boundary_list: active.boundary_list.as_ptr(),
            boundary_count: active.boundary_list.len(),
            pair_records: c.pair_records.as_mut_ptr(),
            tables: &self.settings.tables,
            basal: self.settings.basal,
            spin_basal: self.settings.spin_basal,
            half: self.settings.half,
            spin: self.settings.config.numerics.sleep.spin,
        }
    }

    /// One step split over the crew: the stages of [`World::step`] on the
    /// plain path, in the same order, with the same results.
    fn step_split(&mut self, crew: &Crew, another_follows: bool) -> Result<(), EngineError> {
        self.begin_step();
        let max_move2 = self.timed(Stage::Predict, |w| w.predict_split(crew))?;
        self.timed(Stage::Neighbors, |w| w.update_neighbors_split(max_move2));
        self.timed(Stage::Forces, |w| w.compute_forces_split(crew))?;
        self.timed(Stage::Kick, |w| w.correct_split(crew, another_follows));
        self.timed(Stage::Observe, World::observe_and_guard)
    }

    /// [`World::predict`] split: returns the largest squared displacement
    /// since the last cut of the short pair list [m²].
    fn predict_split(&mut self, crew: &Crew) -> Result<f64, EngineError> {
        let dt = self.settings.config.numerics.dt;
        let n = self.state.grains.len() as u64;
        self.state.active.integrated += n;
        self.counters.integrated += n;
        let (h, closing) = (
            0.5 * dt,
            std::mem::take(&mut self.workspace.closing_kick_due),
        );
        let stage = if closing {
            SplitStage::ClosePredict { h, dt }
        } else {
            SplitStage::Predict { h, dt }
        };
        let outs = crew.run(self.split_job(stage));
        crew.balance_grains(GrainStage::Predict, self.state.grains.len(), &outs);
        self.end_predict_split(&outs)
    }

    /// The end of a split predict whose parts gave `outs`: the intruder
    /// moved, and the lowest grain that escaped, or else the largest squared
    /// displacement since the last cut of the short pair list [m²].
    fn end_predict_split(&mut self, outs: &[split::PartOutput]) -> Result<f64, EngineError> {
        let escaped = outs.iter().filter_map(|o| o.escaped).min();
        let max_move2 = outs.iter().fold(0.0f64, |m, o| m.max(o.max_move2));
        self.move_intruder();
        match escaped {
            Some(i) => Err(self.escape(i)),
            None => Ok(max_move2),
        }
    }

    /// [`World::update_neighbors`] from the largest squared displacement
    /// since the last cut that a split predict found [m²]. As on one
    /// thread, the move is at least that of any grain that fell asleep
    /// since the cut: on the plain path too, after a wake of everyone, so
    /// that both paths cut and test the lists at the same steps.
    fn update_neighbors_split(&mut self, max_move2: f64) {
        let moved = max_move2
            .sqrt()
            .max(self.workspace.inner.sleeping_displacement);
        self.update_lists(moved);
    }

    /// [`World::compute_forces`] split: the intruder's contacts on this
    /// thread, the other records and the sums over the crew.
    fn compute_forces_split(&mut self, crew: &Crew) -> Result<(), EngineError> {
        let dt = self.settings.config.numerics.dt;
        self.state
            .active
            .refresh(&self.workspace.adjacency, &self.state.contacts);
        let (drag, lift) = forces::evaluate_intruder(
            &self.state.grains,
            &mut self.state.contacts,
            &self.settings.tables,
            &self.state.intruder,
            dt,
        );
        let outs = crew.run(self.split_job(SplitStage::ContactsInOrder { dt }));
        crew.balance(&self.state.contacts.pairs, self.state.grains.len(), &outs);
        let mut best = (0.0, 0usize);
        for o in &outs {
            forces::note_overlap(&mut best, o.pairs_best.0, o.pairs_best.1);
        }
        for o in &outs {
            forces::note_overlap(&mut best, o.walls_best.0, o.walls_best.1);
        }
        let c = &self.state.contacts;
        for (k, &i) in c.intruder.iter().enumerate() {
            forces::note_overlap(&mut best, c.intruder_records[k].x, i as usize);
        }
        self.take_force_report(ForceReport {
            drag,
            lift,
            max_x: best.0,
            max_x_grain: best.1,
        })
    }

    /// [`World::correct`] split (a split step never ends with a sleep check).
    fn correct_split(&mut self, crew: &Crew, another_follows: bool) {
        if self.closing_kick_can_wait(another_follows) {
            self.defer_closing_kick();
            return;
        }
        let h = 0.5 * self.settings.config.numerics.dt;
        let outs = crew.run(self.split_job(SplitStage::Kick { h }));
        crew.balance_grains(GrainStage::Kick, self.state.grains.len(), &outs);
    }

    /// One step split over the crew while some grains sleep: the stages of
    /// [`World::step`] on the awake grains' lists, in the same order, with
    /// the same results. What runs on the leader between the parts' stages:
    /// the neighbor lists' update, the wall and intruder contacts, the
    /// sleeping grains' sums and wakes. A stage that finds every grain
    /// awake, or too few, after a build in the step runs on this thread.
    fn step_listed_split(&mut self, crew: &Crew, another_follows: bool) -> Result<(), EngineError> {
        self.begin_step();
        let moved2 = self.timed(Stage::Predict, |w| w.predict_listed_split(crew))?;
        self.timed(Stage::Neighbors, |w| w.update_neighbors_split(moved2));
        self.timed(Stage::Forces, |w| w.compute_forces_listed_split(crew))?;
        self.timed(Stage::Kick, |w| {
            w.correct_listed_split(crew, another_follows)
        });
        self.timed(Stage::Observe, World::observe_and_guard)
    }

    /// [`World::predict`] on the lists, split: returns the largest squared
    /// displacement of an awake grain since the last cut of the short pair
    /// list [m²].
    fn predict_listed_split(&mut self, crew: &Crew) -> Result<f64, EngineError> {
        self.close_due_kick();
        let dt = self.settings.config.numerics.dt;
        let awake = self.state.active.awake_list.len();
        self.state.active.integrated += awake as u64;
        self.counters.integrated += awake as u64;
        let h = 0.5 * dt;
        let outs = if self.state.active.awake_masks_pay() {
            let outs = crew.run(self.split_job(SplitStage::MaskedPredict { h, dt }));
            crew.balance_grains(GrainStage::MaskedPredict, self.state.grains.len(), &outs);
            outs
        } else {
            let outs = crew.run(self.split_job(SplitStage::ListedPredict { h, dt }));
            crew.balance_grains(GrainStage::ListedPredict, awake, &outs);
            outs
        };
        self.state.active.sliding = outs.iter().map(|o| o.sliding).sum();
        self.end_predict_split(&outs)
    }

    /// [`World::compute_forces`] on the lists, split: the awake grains'
    /// forces zeroed and the intruder's, walls' and sleeping grains' part
    /// on this thread, the listed pairs over the crew.
    fn compute_forces_listed_split(&mut self, crew: &Crew) -> Result<(), EngineError> {
        self.state
            .active
            .refresh(&self.workspace.adjacency, &self.state.contacts);
        if !self.worth_splitting_now() || self.plain_path() {
            return self.compute_forces();
        }
        let (half, dt) = (self.settings.half, self.settings.config.numerics.dt);
        self.state.active.sort_pair_list();
        let g = &mut self.state.grains;
        for &b in &self.state.active.awake_list {
            let b = b as usize;
            g.fx[b] = 0.0;
            g.fy[b] = 0.0;
            g.torque[b] = 0.0;
        }
        let outs = crew.run(self.split_job(SplitStage::ListedPairs { dt }));
        let active = &self.state.active;
        let lists = (&self.state.contacts.pairs[..], &active.pair_list[..]);
        crew.balance_listed_pairs(lists, self.state.grains.len(), &outs);
        let mut best = (0.0, 0usize);
        for o in &outs {
            forces::note_overlap(&mut best, o.pairs_best.0, o.pairs_best.1);
        }
        let (drag, lift) = forces::add_awake_walls_and_intruder(
            &mut self.state.grains,
            &mut self.state.contacts,
            &self.settings.tables,
            &self.state.intruder,
            (&active.awake, &active.wall_list),
            (half, dt),
            &mut best,
        );
        self.sum_sleeping();
        self.take_force_report(ForceReport {
            drag,
            lift,
            max_x: best.0,
            max_x_grain: best.1,
        })
    }

    /// [`World::correct`] on the lists, split (a split step never ends
    /// with a sleep check).
    fn correct_listed_split(&mut self, crew: &Crew, another_follows: bool) {
        if !self.worth_splitting_now() || self.plain_path() {
            return self.correct(another_follows);
        }
        let h = 0.5 * self.settings.config.numerics.dt;
        let outs = if self.state.active.awake_masks_pay() {
            let outs = crew.run(self.split_job(SplitStage::MaskedKick { h }));
            crew.balance_grains(GrainStage::MaskedKick, self.state.grains.len(), &outs);
            outs
        } else {
            let outs = crew.run(self.split_job(SplitStage::ListedKick { h }));
            let awake = self.state.active.awake_list.len();
            crew.balance_grains(GrainStage::ListedKick, awake, &outs);
            outs
        };
        self.state.active.sliding = outs.iter().map(|o| o.sliding).sum();
    }

    fn rebuild_neighbors(&mut self) {
        let g = &self.state.grains;
        self.workspace.grid.build(
            &g.x,
            &g.y,
            &g.radius,
            self.settings.config.numerics.skin,
            (
                self.state.intruder.x,
                self.state.intruder.y,
                self.state.intruder.radius,
            ),
            &mut self.workspace.candidates,
        );
        let pairs = self.short_pairs();
        let fresh = &self.workspace.candidates;
        self.state.contacts.rebuild(&Candidates {
            pairs,
            walls: fresh.walls.clone(),
            intruder: fresh.intruder.clone(),
        });
        self.state
            .reference
            .record(&g.x, &g.y, self.state.intruder.x);
        self.workspace
            .inner
            .record((&g.x, &g.y), self.state.step, 0.0);
        self.state.rebuilds += 1;
        self.derive_from_lists();
        let n = self.state.grains.len();
        if self.settings.active_set && self.state.active.awake_count() < n {
            self.keep_sleepers_asleep();
        } else {
            self.state.active.wake_all(n);
        }
        self.state
            .active
            .refresh(&self.workspace.adjacency, &self.state.contacts);
        self.state.sleeping_displacement = 0.0;
        self.refresh_stability();
    }

    /// What the workspace derives from the contact lists, made again each
    /// time they change (at a build and at a cut): each grain's contacts
    /// and each listed pair's reach².
    fn derive_from_lists(&mut self) {
        let (g, contacts) = (&self.state.grains, &self.state.contacts);
        self.workspace.adjacency = Adjacency::build(g.len(), contacts);
        forces::pair_reach2(&contacts.pairs, &g.radius, &mut self.workspace.pair_reach2);
    }

    /// Cut the short pair list again from the candidates, at the grains'
    /// positions now: what each pair kept carries over, the chatter window
    /// follows the pairs, and the lists that index pairs are remade. No
    /// record is evaluated again: the pairs left out are inert, and add
    /// nothing (see [`InnerList`]).
    fn cut_inner(&mut self) {
        let pairs = self.short_pairs();
        let g = &self.state.grains;
        let short = self.state.contacts.pairs.len();
        let matched = self.state.contacts.carry_pairs(pairs);
        self.state.stability.chatter.carry_pairs(short, &matched);
        let n = g.len();
        self.derive_from_lists();
        self.state.active.mark_lists_stale();
        self.state
            .active
            .refresh(&self.workspace.adjacency, &self.state.contacts);
        let g = &self.state.grains;
        // The lists' test of the build counts the displacement a grain had
        // when it fell asleep since the build, even if it woke and came
        // back since: the offset must bound that too.
        let offset = (self.state.reference.largest_move2(&g.x, &g.y, 0, n).sqrt())
            .max(self.state.sleeping_displacement);
        self.workspace
            .inner
            .record((&g.x, &g.y), self.state.step, offset);
        self.counters.timings.cuts += 1;
    }

    /// The grain pairs of the short list cut now from the candidates (see
    /// [`InnerList::select`]): those near at the grains' positions now, and
    /// those of the list now that are not inert or hold something of an
    /// open chatter window.
    fn short_pairs(&self) -> Vec<(u32, u32)> {
        let g = &self.state.grains;
        let c = &self.state.contacts;
        let chatter = &self.state.stability.chatter;
        self.workspace.inner.select(
            &self.workspace.candidates.pairs,
            (&g.x, &g.y, &g.radius),
            &c.pairs,
            |k| !(c.pair_is_inert(k) && chatter.pair_is_quiet(k)),
        )
    }

    /// The critical step of the contact network as it is now, and the
    /// chatter window restarted (the contact lists changed).
    fn refresh_stability(&mut self) {
        let started = Instant::now();
        let estimate = self.workspace.estimator.estimate(
            &self.state.grains,
            &self.state.contacts,
            &self.settings.tables,
            self.settings.half,
            &self.state.intruder,
        );
        let w = &mut self.state.stability;
        w.smallest_dt = w.smallest_dt.min(estimate.dt);
        w.smallest_bound = w.smallest_bound.min(estimate.dt_bound);
        w.max_coordination = w.max_coordination.max(estimate.max_coordination);
        if w.initial.is_none() {
            w.initial = Some(estimate.clone());
        }
        tracing::debug!(
            step = self.state.step,
            dt = estimate.dt,
            dt_bound = estimate.dt_bound,
            zeta = estimate.zeta,
            contacts = estimate.contacts,
            max_coordination = estimate.max_coordination,
            seconds = started.elapsed().as_secs_f64(),
            "network critical step"
        );
        if self.settings.config.numerics.dt > estimate.dt && w.exceeded.is_none() {
            w.exceeded = Some(estimate);
        }
        w.chatter.reset();
    }

    /// The critical step of the contact network at the start of the run
    /// (see [`stability`]).
    pub fn network_step(&self) -> &NetworkStep {
        self.state
            .stability
            .initial
            .as_ref()
            .expect("estimated when the world was built")
    }

    /// Hold the short pair list's skin at `skin` [m] (taken into the
    /// bounds of [`InnerList::skin`]; NaN is the shortest), cutting the
    /// list again now, or let it follow how long its cuts last (`None`,
    /// the default). A matter of speed only: for tests and benchmarks.
    pub fn set_short_list_skin(&mut self, skin: Option<f64>) {
        let outer = self.settings.config.numerics.skin;
        let inner = &mut self.workspace.inner;
        inner.fixed = skin.is_some();
        let shortest = outer * InnerList::SHORTEST;
        inner.skin = skin.map_or(outer * InnerList::START, |s| {
            s.max(shortest).min(outer * InnerList::LONGEST)
        });
        self.cut_inner();
    }

    /// Whether a Δt above the contact network's critical step stops the
    /// run (default: yes). Off, only the guards that watch the integration
    /// itself (chatter, overlap, NaN, escape, energy) remain: for measuring
    /// where the integration really fails, as `grainsweep stability` does.
    pub fn set_network_guard(&mut self, enabled: bool) {
        self.settings.network_guard = enabled;
    }

    /// Largest fraction of the frictional contacts that chattered in one
    /// window so far.
    pub fn chatter_fraction(&self) -> f64 {
        self.state.stability.chatter_fraction
    }

    /// The stability guards of [`stability`], at one place in the step: a
    /// Δt above the critical step of the contact network at a neighbor
    /// rebuild, and contacts that chatter in two windows in a row.
    fn check_stability(&mut self) -> Result<(), EngineError> {
        if let Some(e) = self
            .state
            .stability
            .exceeded
            .as_ref()
            .filter(|_| self.settings.network_guard)
        {
            let kind = InstabilityKind::NetworkMode {
                dt_network: e.dt,
                max_coordination: e.max_coordination,
            };
            return Err(self.instability(kind, Some(e.grain)));
        }
        // Only the contacts of awake grains can have changed since the last
        // step (on the plain path every grain is awake).
        let active = &self.state.active;
        let changing =
            (!self.plain_path()).then_some((&active.pair_list[..], &active.wall_list[..]));
        let w = &mut self.state.stability;
        let Some(count) = w.chatter.observe(
            self.state.step,
            &self.state.grains,
            &self.state.contacts,
            &self.settings.tables,
            (self.settings.half, &self.state.intruder),
            changing,
        ) else {
            return Ok(());
        };
        let ChatterCount {
            chattering,
            touching,
            grain,
        } = count;
        tracing::debug!(
            step = self.state.step,
            chattering,
            touching,
            "chatter window"
        );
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
        for &i in &self.state.contacts.intruder {
            self.state.active.mark_awake(i as usize);
        }
        forces::evaluate_sleeping(
            &self.state.grains,
            &mut self.state.contacts,
            &self.settings.tables,
            &self.state.active.awake,
            (self.settings.half, self.settings.config.numerics.dt),
        );
        self.state.active.mark_lists_stale();
    }

    /// Velocity half kick of length `h` [s] with plate friction for the awake
    /// grains; notes which of them it left exactly as they were.
    fn kick(&mut self, h: f64, first_half: bool) {
        let spin = self.settings.config.numerics.sleep.spin;
        let basal = self.settings.basal;
        let spin_basal = self.settings.spin_basal;
        let plain = self.plain_path();
        let g = &mut self.state.grains;
        let list = &self.state.active.awake_list;
        // On this thread: on several, `advance` runs the steps split (see
        // `split`).
        if plain {
            // Every grain: plain loops; whether grains are quiet is only
            // needed before a sleep check.
            let track = self.workspace.sleep_check;
            let quiet = &mut self.state.active.quiet;
            let args = (&basal, &spin_basal, h, spin, first_half);
            if track {
                kick_every_grain::<true>(g, &mut self.state.held, quiet, args);
            } else {
                kick_every_grain::<false>(g, &mut self.state.held, quiet, args);
            }
            return;
        }
        // Only a sleep check reads which grains are quiet (see above).
        let masked = self.state.active.awake_masks_pay();
        let awake = &self.state.active.awake;
        let arrays = KickArrays::of(g, &mut self.state.held, &mut self.state.active.quiet);
        let args = (&basal, &spin_basal, h, spin, first_half);
        self.state.active.sliding = match (masked, self.workspace.sleep_check) {
            (true, true) => kick_masked::<true>(arrays, awake, args),
            (true, false) => kick_masked::<false>(arrays, awake, args),
            (false, true) => kick_listed::<true>(arrays, list, args),
            (false, false) => kick_listed::<false>(arrays, list, args),
        };
    }

    /// Drift the awake grains by Δt [s]; returns the lowest grain that left
    /// the cell (or whose position is no longer a number), if any.
    fn drift(&mut self, dt: f64) -> Option<usize> {
        let half = self.settings.half;
        let plain = self.plain_path();
        let g = &mut self.state.grains;
        if plain {
            // Every grain: a plain loop on this thread (see `kick`); whether grains are
            // quiet is only needed when this step ends with a sleep check.
            let track = self.workspace.sleep_check;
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
                    self.state.active.quiet[i] = false;
                }
                // Written so that NaN fails the test too.
                if bad.is_none() && !(x1.abs() < half && y1.abs() < half) {
                    bad = Some(i);
                }
            }
            return bad;
        }
        let list = &self.state.active.awake_list;
        let masked = self.state.active.awake_masks_pay();
        let quiet = &mut self.state.active.quiet;
        if masked {
            let awake = &self.state.active.awake;
            return if self.workspace.sleep_check {
                drift_masked::<true>(g, quiet, awake, dt, half)
            } else {
                drift_masked::<false>(g, quiet, awake, dt, half)
            };
        }
        if self.workspace.sleep_check {
            drift_listed::<true>(g, quiet, list, dt, half)
        } else {
            drift_listed::<false>(g, quiet, list, dt, half)
        }
    }

    /// Put quiet grains to sleep (see [`ActiveSet::sleep_quiet_grains`]).
    fn sleep_quiet_grains(&mut self) {
        let thresholds = self.settings.config.numerics.sleep;
        let asleep = self.state.active.sleep_quiet_grains(
            &self.workspace.adjacency,
            &self.state.contacts,
            &thresholds,
            self.settings.crowding.sleep_below,
        );
        let Some(asleep) = asleep else {
            self.counters.crowded_sleep_checks += 1;
            return;
        };
        let g = &mut self.state.grains;
        let r = &self.state.reference;
        let inner = &mut self.workspace.inner;
        let ri = &inner.reference;
        for b in asleep {
            let d = ((g.x[b] - r.x[b]).powi(2) + (g.y[b] - r.y[b]).powi(2)).sqrt();
            self.state.sleeping_displacement = self.state.sleeping_displacement.max(d);
            let d = ((g.x[b] - ri.x[b]).powi(2) + (g.y[b] - ri.y[b]).powi(2)).sqrt();
            inner.sleeping_displacement = inner.sleeping_displacement.max(d);
            if thresholds.spin > 0.0 {
                g.omega[b] = 0.0;
            }
        }
    }

    /// Contact forces: the contacts of awake grains are evaluated, the grains
    /// that touch them sum their force, and a sleeping grain whose sum
    /// changed wakes. Drag on the intruder.
    fn compute_forces(&mut self) -> Result<(), EngineError> {
        self.state
            .active
            .refresh(&self.workspace.adjacency, &self.state.contacts);
        let ((drag, lift), (max_x, max_x_grain)) = if self.plain_path() {
            self.evaluate_everything_in_order()
        } else {
            self.evaluate_awake_contacts_in_order()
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
        let before_sleep_check = self.workspace.sleep_check;
        let g = &mut self.state.grains;
        if !before_sleep_check {
            return forces::evaluate_all_in_order(
                g,
                (&mut self.state.contacts, &self.workspace.pair_reach2),
                &self.settings.tables,
                &self.state.intruder,
                (self.settings.half, self.settings.config.numerics.dt),
                false,
            );
        }
        let [old_fx, old_fy, old_torque] = &mut self.workspace.previous_force;
        for (old, now) in [(old_fx, &g.fx), (old_fy, &g.fy), (old_torque, &g.torque)] {
            old.clear();
            old.extend_from_slice(now);
        }
        let out = forces::evaluate_all_in_order(
            g,
            (&mut self.state.contacts, &self.workspace.pair_reach2),
            &self.settings.tables,
            &self.state.intruder,
            (self.settings.half, self.settings.config.numerics.dt),
            true,
        );
        unquiet_changed_forces(
            &self.settings.config.numerics.sleep,
            &self.workspace.previous_force,
            g,
            &mut self.state.active.quiet,
            0..g.len(),
        );
        out
    }

    /// On one thread: the contacts of awake grains evaluated and summed by
    /// the awake grains in one pass (see [`forces::evaluate_awake_in_order`]),
    /// then the sleeping grains that touch an awake one sum theirs. The same
    /// bits as [`World::evaluate_awake_contacts`], with less memory traffic.
    fn evaluate_awake_contacts_in_order(&mut self) -> ((f64, f64), (f64, usize)) {
        // Whether an awake grain's force changed is only read at a sleep
        // check, right after this step.
        let before_sleep_check = self.workspace.sleep_check;
        let n = self.state.grains.len();
        if before_sleep_check {
            let g = &self.state.grains;
            let [old_fx, old_fy, old_torque] = &mut self.workspace.previous_force;
            for old in [&mut *old_fx, &mut *old_fy, &mut *old_torque] {
                old.resize(n, 0.0);
            }
            for &b in &self.state.active.awake_list {
                let b = b as usize;
                old_fx[b] = g.fx[b];
                old_fy[b] = g.fy[b];
                old_torque[b] = g.torque[b];
            }
        }
        self.state.active.sort_pair_list();
        let active = &self.state.active;
        let out = forces::evaluate_awake_in_order(
            &mut self.state.grains,
            (&mut self.state.contacts, &self.workspace.pair_reach2),
            &self.settings.tables,
            &self.state.intruder,
            (&active.awake, &active.awake_list),
            (&active.pair_list, &active.boundary_list, &active.wall_list),
            (
                self.settings.half,
                self.settings.config.numerics.dt,
                before_sleep_check,
            ),
        );
        if before_sleep_check {
            let thresholds = self.settings.config.numerics.sleep;
            let active = &mut self.state.active;
            unquiet_changed_forces(
                &thresholds,
                &self.workspace.previous_force,
                &self.state.grains,
                &mut active.quiet,
                active.awake_list.iter().map(|&b| b as usize),
            );
        }
        self.sum_sleeping();
        out
    }

    /// Each sleeping grain that touches an awake one sums its contact
    /// records; one whose sum changed wakes now.
    fn sum_sleeping(&mut self) {
        let thresholds = self.settings.config.numerics.sleep;
        let g = &mut self.state.grains;
        let (contacts, adjacency) = (&self.state.contacts, &self.workspace.adjacency);
        let active = &self.state.active;
        for &b in &active.sleeping_summed {
            let b = b as usize;
            if active.awake[b] {
                continue;
            }
            let new = forces::sum_grain(contacts, adjacency, b);
            let old = GrainForce {
                fx: g.fx[b],
                fy: g.fy[b],
                torque: g.torque[b],
            };
            if thresholds.force_changed(&old, &new, g.radius[b]) {
                self.workspace.woken[b] = true;
                g.fx[b] = new.fx;
                g.fy[b] = new.fy;
                g.torque[b] = new.torque;
            }
        }
        self.wake_the_woken();
    }

    /// Wake the sleeping grains whose force changed this step (marked in
    /// `woken`), in the order of the summed list (the woken are among the
    /// sleeping summed grains, which keep that order).
    fn wake_the_woken(&mut self) {
        let sleeping = self.state.active.sleeping_summed.len();
        for k in 0..sleeping {
            let b = self.state.active.sleeping_summed[k] as usize;
            if self.workspace.woken[b] {
                self.workspace.woken[b] = false;
                self.state
                    .active
                    .wake(b, &self.workspace.adjacency, &self.state.contacts);
                self.counters.wakes += 1;
            }
        }
    }

    /// An upper bound of the elastic energy stored in the contacts [J]
    /// (see [`forces::elastic_energy_bound`]).
    pub fn elastic_energy_bound(&self) -> f64 {
        let st = &self.state;
        forces::elastic_energy_bound(
            &st.grains,
            &st.contacts,
            &self.settings.tables,
            self.settings.half,
            &st.intruder,
        )
    }

    /// Energy balance: the grains can never hold more kinetic energy than
    /// they had at the start plus all the work the intruder did on them.
    fn check_energy(&mut self) -> Result<(), EngineError> {
        if !self.energy_check_due() {
            return Ok(());
        }
        let kinetic = self.state.grains.kinetic_energy();
        let supplied = self.state.initial_energy + self.state.intruder_work.max(0.0);
        if !kinetic.is_finite() {
            return Err(self.instability(InstabilityKind::NotFinite, None));
        }
        if kinetic > 1.5 * supplied + ENERGY_FLOOR {
            let g = &self.state.grains;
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

    /// Whether the step under way ends with the energy balance.
    fn energy_check_due(&self) -> bool {
        self.state
            .step
            .is_multiple_of(self.settings.config.numerics.energy_check_steps)
    }

    /// Keep the report of a force evaluation; an error if it shows the run unstable.
    fn take_force_report(&mut self, report: ForceReport) -> Result<(), EngineError> {
        self.state.last_force = report;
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
        let kind = if self.state.grains.x[i].is_finite() && self.state.grains.y[i].is_finite() {
            InstabilityKind::Escaped
        } else {
            InstabilityKind::NotFinite
        };
        self.instability(kind, Some(i))
    }

    fn instability(&self, kind: InstabilityKind, grain: Option<usize>) -> EngineError {
        let position = grain
            .filter(|&i| i < self.state.grains.len())
            .map(|i| (self.state.grains.x[i], self.state.grains.y[i]));
        EngineError::Unstable(Box::new(Instability {
            kind,
            step: self.state.step,
            time: self.time(),
            grain,
            position,
            dt: self.settings.config.numerics.dt,
            law: self.settings.config.numerics.law,
            dt_critical: self.settings.critical.dt,
            dt_network: self.state.stability.smallest_dt,
            safe_dt: self
                .settings
                .critical
                .safe_dt(self.state.stability.smallest_dt),
        }))
    }

    fn check_inside(&self) -> Result<(), EngineError> {
        let g = &self.state.grains;
        for i in 0..g.len() {
            if !(g.x[i].abs() < self.settings.half && g.y[i].abs() < self.settings.half) {
                return Err(EngineError::InvalidConfig(vec![format!(
                    "grain {i} at ({}, {}) m is outside the cell of half side {} m",
                    g.x[i], g.y[i], self.settings.half
                )]));
            }
        }
        Ok(())
    }

    /// Drag statistics at every step in the ROI, a stored sample at every
    /// sampling interval of travel.
    fn observe(&mut self) {
        let roi = self.settings.config.scene.roi_half_width;
        let in_roi = self.state.intruder.x.abs() <= roi;
        if in_roi && self.state.step > 0 {
            self.state
                .observations
                .drag
                .push(self.state.last_force.drag);
            self.state
                .observations
                .lift
                .push(self.state.last_force.lift);
        }
        if self.sample_due() {
            let interval = self.settings.config.numerics.sample_interval;
            let sample = self.sample();
            if in_roi {
                self.state.observations.push_roi_sample(&sample);
            }
            self.state
                .observations
                .held_fraction
                .push(sample.held_fraction);
            self.state.observations.samples.push(sample);
            while self.state.next_sample as f64 * interval <= self.travel() + 1e-12 * interval {
                self.state.next_sample += 1;
            }
        }
    }

    /// Whether the step under way stores a sample: at every sampling
    /// interval of travel, and at the end.
    fn sample_due(&self) -> bool {
        let interval = self.settings.config.numerics.sample_interval;
        self.travel() + 1e-12 * interval >= self.state.next_sample as f64 * interval
            || self.is_finished()
    }

    /// The grain–grain contacts (δ_n > 0) at the current positions, as
    /// (i, j, n_x, n_y).
    pub fn touching_pairs(&self) -> Vec<(u32, u32, f64, f64)> {
        observe::touching_pairs(&self.state.grains, &self.state.contacts)
    }

    /// Network statistics of the whole cell and of the region of interest now.
    pub fn network(&self) -> (NetworkStats, NetworkStats) {
        let roi = self.settings.config.scene.roi_half_width;
        observe::network(&self.state.grains, &self.state.contacts, roi)
    }

    fn sample(&self) -> Sample {
        let (cell, roi) = self.network();
        let n = self.state.grains.len().max(1);
        Sample {
            time: self.time(),
            intruder_x: self.state.intruder.x,
            drag: self.state.last_force.drag,
            lift: self.state.last_force.lift,
            cell,
            roi,
            held_fraction: self.state.held.iter().filter(|&&h| h).count() as f64 / n as f64,
        }
    }

    /// The summary of the run so far; `wall_seconds` is the time the caller
    /// spent stepping in this process (the speed figures divide the steps
    /// this process took by it).
    pub fn summary(&self, wall_seconds: f64) -> Summary {
        let (s, c) = (&self.settings, &self.state.stability);
        let run = RunFacts {
            intruder_basal_friction: s.intruder_basal_friction,
            steps: self.state.step,
            grains: self.state.grains.len() as u64,
            dt: s.config.numerics.dt,
            critical: &s.critical,
            dt_network: c.smallest_dt,
            dt_network_bound: c.smallest_bound,
            max_coordination: c.max_coordination,
            chatter_fraction: c.chatter_fraction,
            law: s.config.numerics.law,
            v0: s.config.v0,
            travel: self.travel(),
            neighbor_rebuilds: self.state.rebuilds,
            integrated: self.state.active.integrated,
            wall_seconds,
            timed_steps: self.counters.steps,
            timed_integrated: self.counters.integrated,
            stage_seconds: self.timings(),
        };
        Summary::new(&self.state.observations, &run)
    }
}

/// Grains of `grains` whose force changed from `previous` (fx, fy, torque)
/// by the sleep thresholds are not quiet.
fn unquiet_changed_forces(
    thresholds: &SleepThresholds,
    previous: &[Vec<f64>; 3],
    g: &Particles,
    quiet: &mut [bool],
    grains: impl Iterator<Item = usize>,
) {
    let [old_fx, old_fy, old_torque] = previous;
    for i in grains {
        let old = GrainForce {
            fx: old_fx[i],
            fy: old_fy[i],
            torque: old_torque[i],
        };
        let new = GrainForce {
            fx: g.fx[i],
            fy: g.fy[i],
            torque: g.torque[i],
        };
        if thresholds.force_changed(&old, &new, g.radius[i]) {
            quiet[i] = false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_split_set_before_a_change_of_threads_stays() {
        let config = SimConfig::new(Scene::small(), 1e-3, 1);
        let s = &config.scene;
        let radii = [s.small_diameter / 2.0, s.large_diameter / 2.0];
        let grains = Particles::at_rest(
            &[0.02],
            &[0.02],
            &[0],
            radii,
            s.grain_thickness,
            s.grain_material.density,
        );
        let mut w = World::with_grains(config, grains).unwrap();
        let default_split = w.threads.min_items();
        assert!(default_split > 8);
        w.set_thread_split(8);
        w.set_threads(2).unwrap();
        assert_eq!(w.threads.min_items(), 8);
        w.set_threads(1).unwrap();
        assert_eq!(w.threads.min_items(), 8);
        assert_eq!(Threads::new(2).unwrap().min_items(), default_split);
    }

    #[test]
    fn a_snapshot_whose_contact_lists_are_out_of_order_is_refused() {
        // A row of touching grains, so that there are pairs to reorder.
        let config = SimConfig::new(Scene::small(), 1e-3, 1);
        let s = &config.scene;
        let radii = [s.small_diameter / 2.0, s.large_diameter / 2.0];
        let x: Vec<f64> = (0..6)
            .map(|k| 0.01 + k as f64 * 0.9 * s.small_diameter)
            .collect();
        let grains = Particles::at_rest(
            &x,
            &[0.02; 6],
            &[0; 6],
            radii,
            s.grain_thickness,
            s.grain_material.density,
        );
        let w = World::with_grains(config, grains).unwrap();
        let key = run_key(w.config());
        let restore = |state: &State| {
            snapshot::decode(&snapshot::encode(state, key), key, w.state.grains.clone())
        };
        assert!(restore(&w.state).is_ok());
        assert!(w.state.contacts.pairs.len() >= 2, "pairs to reorder");
        let mut swapped = w.state.clone();
        swapped.contacts.pairs.swap(0, 1);
        let mut reversed = w.state.clone();
        let (i, j) = reversed.contacts.pairs[0];
        reversed.contacts.pairs[0] = (j, i);
        for bad in [swapped, reversed] {
            let err = restore(&bad).unwrap_err();
            assert!(err.contains("out of order"), "{err}");
        }
    }

    /// A grain that slid on the plate and fell asleep, two at rest, and the
    /// intruder crossing open plate toward them: the grains stay still, so
    /// the grid builds come from the intruder's travel and the sleeper's
    /// displacement at the build's test (which meets only the intruder's
    /// here), on the lists. The short list is cut only at the start (its
    /// skin longer than the slide), so the sleeper slept since that cut.
    fn a_slide_to_sleep() -> World {
        let side = 0.08;
        let scene = Scene {
            n_small: 3,
            n_large: 0,
            intruder_start_x: -side / 2.0 + 0.012,
            intruder_end_x: -side / 2.0 + 0.022,
            ..Scene::paper()
        }
        .with_box_side(side);
        let mut config = SimConfig::new(scene, 0.01, 1);
        config.travel = 0.0008;
        let s = &config.scene;
        let mut grains = Particles::at_rest(
            &[0.0, 0.02, 0.02],
            &[0.0, 0.02, -0.02],
            &[0; 3],
            [s.small_diameter / 2.0, s.large_diameter / 2.0],
            s.grain_thickness,
            s.grain_material.density,
        );
        grains.vx[0] = 0.034;
        let mut w = World::with_grains(config, grains).unwrap();
        w.set_crowding_limits(1.0, 1.0);
        w.set_short_list_skin(Some(w.settings.config.numerics.skin));
        w
    }

    /// Whether the grid build's own test on the lists, on the state as it
    /// is between steps (the largest displacement since the build of the
    /// grains that may move, or of a grain when it fell asleep, with the
    /// intruder's), calls for a build.
    fn grid_test_calls_for_a_build(w: &World) -> bool {
        let g = &w.state.grains;
        w.state.reference.needs_rebuild_among(
            &g.x,
            &g.y,
            w.moving(),
            w.state.sleeping_displacement,
            w.state.intruder.x,
            w.settings.config.numerics.skin,
        )
    }

    /// Steps `w` to the end of its travel, checking after each step that
    /// the short list's bound let no build pass that the grid's own test
    /// calls for; returns the intruder's travel at the first build [m].
    fn no_build_is_skipped(w: &mut World) -> f64 {
        let mut first_build = f64::NAN;
        while w.state.step < w.settings.total_steps {
            let builds = w.state.rebuilds;
            w.step().unwrap();
            assert!(
                !grid_test_calls_for_a_build(w),
                "a build skipped at step {}",
                w.state.step
            );
            if w.state.rebuilds > builds && first_build.is_nan() {
                first_build = w.state.intruder.x - w.state.intruder.start_x;
            }
        }
        first_build
    }

    /// Steps `w` until grain 0 has slid to rest and fallen asleep, with the
    /// others; returns its displacement then [m].
    fn slide_until_asleep(w: &mut World) -> f64 {
        w.step().unwrap();
        let builds = w.state.rebuilds;
        while w.state.active.awake_count() > 0 {
            w.step().unwrap();
        }
        assert_eq!(w.state.rebuilds, builds, "no build during the slide");
        let g = &w.state.grains;
        let r = &w.state.reference;
        ((g.x[0] - r.x[0]).powi(2) + (g.y[0] - r.y[0]).powi(2)).sqrt()
    }

    #[test]
    fn a_grain_asleep_since_the_cut_counts_in_the_bound_until_the_next() {
        let mut w = a_slide_to_sleep();
        let slide = slide_until_asleep(&mut w);
        let skin = w.settings.config.numerics.skin;
        assert!(slide > 0.1 * skin && slide < 0.5 * skin, "slide {slide}");
        assert_eq!(w.timings().cuts, 1, "cut at the start only");
        let first_build = no_build_is_skipped(&mut w);
        // The sleeper, not the intruder alone, called the build.
        assert!(
            first_build < skin - 0.5 * slide,
            "first build at {first_build}"
        );
    }

    #[test]
    fn a_grain_asleep_since_the_build_counts_in_the_bound_of_the_next_cut() {
        let mut w = a_slide_to_sleep();
        let slide = slide_until_asleep(&mut w);
        let skin = w.settings.config.numerics.skin;
        // Put the sleeper back where it was at the build, as if it had woken
        // and come back since it fell asleep: the build's test on the lists
        // still counts the displacement it had then, and the next cut's
        // bound must too.
        let r = &w.state.reference;
        w.state.grains.x[0] = r.x[0];
        w.state.grains.y[0] = r.y[0];
        w.cut_inner();
        let first_build = no_build_is_skipped(&mut w);
        assert!(
            first_build < skin - 0.5 * slide,
            "first build at {first_build}"
        );
    }
}
