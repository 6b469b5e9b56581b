//! The exact state of a run: everything the following steps and the
//! summary depend on, and nothing else (no settings, scratch or wall-clock
//! time). A snapshot is this state serialised (see [`super::snapshot`]), so
//! a run restored from it continues bit for bit, and two identical runs
//! have equal states, byte for byte.

use super::active::ActiveSet;
use super::contacts::ContactList;
use super::neighbors::BuildReference;
use super::observe::Observations;
use super::particles::{Intruder, Particles};
use super::stability::{ChatterGuard, NetworkStep};
use serde::{Deserialize, Serialize};

/// What one force evaluation found besides the forces.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ForceReport {
    /// x force of the grains on the intruder, positive against +x motion [N].
    pub drag: f64,
    /// y force of the grains on the intruder [N].
    pub lift: f64,
    /// Largest dimensionless overlap x and the grain it belongs to.
    pub max_x: f64,
    /// The grain of `max_x`.
    pub max_x_grain: usize,
}

/// What the run knows about its stability on the actual contact network
/// (see [`super::stability`]): the estimates so far and the chatter window.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StabilityState {
    /// The estimate at the start of the run.
    pub initial: Option<NetworkStep>,
    /// Smallest network critical step over the run's neighbor rebuilds [s].
    pub smallest_dt: f64,
    /// Smallest Gershgorin bound of it [s].
    pub smallest_bound: f64,
    /// Largest number of contacts of one grain at a rebuild.
    pub max_coordination: u32,
    /// The chatter window under way.
    pub chatter: ChatterGuard,
    /// Largest fraction of chattering contacts in a window.
    pub chatter_fraction: f64,
    /// Windows in a row that found chattering contacts.
    pub chatter_windows: u32,
    /// The first neighbor rebuild whose network Δt cannot resolve.
    pub exceeded: Option<NetworkStep>,
}

impl Default for StabilityState {
    fn default() -> Self {
        StabilityState {
            initial: None,
            smallest_dt: f64::INFINITY,
            smallest_bound: f64::INFINITY,
            max_coordination: 0,
            chatter: ChatterGuard::default(),
            chatter_fraction: 0.0,
            chatter_windows: 0,
            exceeded: None,
        }
    }
}

/// The exact state of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct State {
    /// Steps taken.
    pub step: u64,
    /// The grains (their radius, mass, 1/m, inertia and species are kept with
    /// them, as one struct of arrays, but are not serialised: they follow
    /// from the packing and the settings).
    pub grains: Particles,
    /// Whether the plate held each grain at the last kick.
    pub held: Vec<bool>,
    /// The intruder.
    pub intruder: Intruder,
    /// Contact lists with their tangential history and last records.
    pub contacts: ContactList,
    /// Positions at the last neighbor build: they decide the next one.
    pub reference: BuildReference,
    /// Largest displacement since the last neighbor build of a grain that
    /// fell asleep [m]: sleeping grains are not checked again.
    pub sleeping_displacement: f64,
    /// Neighbor-list rebuilds so far.
    pub rebuilds: u64,
    /// The last force evaluation's drag, lift and largest overlap.
    pub last_force: ForceReport,
    /// Work done by the intruder on the grains so far [J].
    pub intruder_work: f64,
    /// Kinetic plus elastic energy at the start, plus energy given by hand [J].
    pub initial_energy: f64,
    /// Drag statistics and samples so far.
    pub observations: Observations,
    /// Index of the next stored sample.
    pub next_sample: u64,
    /// Whether the forces of the current positions were evaluated.
    pub forces_ready: bool,
    /// Who sleeps, and the grain-steps integrated.
    pub active: ActiveSet,
    /// Network estimates and the chatter guard.
    pub stability: StabilityState,
}

impl State {
    /// Whether every per-grain array of this state holds `n` grains.
    pub(crate) fn grain_arrays_have(&self, n: usize) -> bool {
        let g = &self.grains;
        [
            g.x.len(),
            g.y.len(),
            g.vx.len(),
            g.vy.len(),
            g.omega.len(),
            g.fx.len(),
            g.fy.len(),
            g.torque.len(),
            g.radius.len(),
            g.mass.len(),
            g.inverse_mass.len(),
            g.inertia.len(),
            g.species.len(),
            self.held.len(),
            self.active.awake.len(),
            self.reference.x.len(),
            self.reference.y.len(),
        ]
        .iter()
        .all(|&len| len == n)
    }

    /// Fail unless this state fits a run of `n` grains: array lengths and
    /// contact indices (a guard behind the checksum and the run's key).
    pub fn check(&self, n: usize) -> Result<(), String> {
        if !self.grain_arrays_have(n) {
            return Err(format!("grain arrays of another length than {n} grains"));
        }
        let c = &self.contacts;
        let lengths = [
            (c.pairs.len(), c.pair_history.len()),
            (c.pairs.len(), c.pair_records.len()),
            (c.pairs.len(), c.pair_moved.len()),
            (c.walls.len(), c.wall_history.len()),
            (c.walls.len(), c.wall_records.len()),
            (c.walls.len(), c.wall_moved.len()),
            (c.intruder.len(), c.intruder_history.len()),
            (c.intruder.len(), c.intruder_records.len()),
        ];
        let bad_index = c
            .pairs
            .iter()
            .any(|&(i, j)| i as usize >= n || j as usize >= n)
            || c.walls.iter().any(|&(i, w)| i as usize >= n || w > 3)
            || c.intruder.iter().any(|&i| i as usize >= n);
        if lengths.iter().any(|(a, b)| a != b) || bad_index {
            return Err("inconsistent contact lists".into());
        }
        // The split step's order of additions, and which thread may add to
        // which grain, rest on pairs (i < j) sorted by (i, j), and on wall
        // and intruder contacts sorted by grain, as the neighbor build makes
        // them.
        let pairs_sorted =
            c.pairs.iter().all(|&(i, j)| i < j) && c.pairs.windows(2).all(|p| p[0] < p[1]);
        let walls_sorted = c.walls.windows(2).all(|w| w[0] < w[1]);
        let intruder_sorted = c.intruder.windows(2).all(|w| w[0] < w[1]);
        if !(pairs_sorted && walls_sorted && intruder_sorted) {
            return Err("contact lists out of order".into());
        }
        Ok(())
    }

    /// The motion of the run as bytes: step, grains, held flags, intruder,
    /// tangential histories, observations and the intruder's work; not who
    /// sleeps nor the bookkeeping of the active set. Equal for a run with
    /// and without the active set when it is exact, once every candidate
    /// pair is listed (`World::motion_bytes`).
    pub(crate) fn motion_bytes(&self) -> Vec<u8> {
        let c = &self.contacts;
        let motion = (
            self.step,
            &self.grains,
            &self.held,
            &self.intruder,
            (&c.pairs, &c.pair_history),
            (&c.walls, &c.wall_history),
            (&c.intruder, &c.intruder_history),
            &self.observations,
            self.intruder_work,
        );
        postcard::to_allocvec(&motion).expect("engine data serialises")
    }
}
