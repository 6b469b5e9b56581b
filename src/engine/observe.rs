//! Observables (docs/model.md): online statistics of the drag, and the
//! contact-network statistics (fabric tensor, Z, ρ, rattlers), and the
//! summary of a run.

use super::contact_law::ContactLaw;
use super::contacts::ContactList;
use super::integrator::CriticalStep;
use super::particles::Particles;
use serde::{Deserialize, Serialize};

/// Running mean, standard deviation, minimum and maximum (Welford's update,
/// so that long runs lose no precision).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OnlineStats {
    /// Number of values seen.
    pub count: u64,
    /// Running mean.
    pub mean: f64,
    /// Sum of squared deviations from the mean.
    pub m2: f64,
    /// Smallest value (+∞ before the first).
    pub min: f64,
    /// Largest value (−∞ before the first).
    pub max: f64,
}

impl Default for OnlineStats {
    fn default() -> Self {
        OnlineStats {
            count: 0,
            mean: 0.0,
            m2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl OnlineStats {
    /// Add one value.
    #[inline]
    pub fn push(&mut self, v: f64) {
        self.count += 1;
        let d = v - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (v - self.mean);
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// Population standard deviation (0 with fewer than two values).
    pub fn std(&self) -> f64 {
        if self.count < 2 {
            0.0
        } else {
            (self.m2 / self.count as f64).sqrt()
        }
    }

    /// The mean, or NaN when nothing was seen (so that a missing value is never a 0).
    pub fn mean_or_nan(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.mean
        }
    }
}

/// Contact-network statistics of a set of grains (docs/model.md).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct NetworkStats {
    /// Mean contact number Z = R1 + R2 over non-rattlers [-].
    pub z: f64,
    /// Anisotropy ρ = R1 − R2 [-].
    pub rho: f64,
    /// Number of non-rattlers (grains with two contacts or more).
    pub nonrattlers: usize,
    /// Number of rattlers (grains with fewer than two contacts).
    pub rattlers: usize,
}

/// Eigenvalues (R1 ≥ R2) of the symmetric tensor [[a, b], [b, c]].
pub fn symmetric_eigenvalues(a: f64, b: f64, c: f64) -> (f64, f64) {
    let mean = 0.5 * (a + c);
    let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    (mean + radius, mean - radius)
}

/// Network statistics from grain–grain contacts `(i, j, n_x, n_y)` (n the
/// unit vector between the centres; its sign does not matter), over the
/// grains `i < n_grains` for which `in_region(i)` holds.
///
/// The fabric tensor is R = (1/N) Σ over non-rattlers i, over all contacts of
/// i (including contacts with rattlers), of n ⊗ n; so Z is the mean number of
/// contacts of a non-rattler.
pub fn network_stats(
    n_grains: usize,
    contacts: &[(u32, u32, f64, f64)],
    in_region: impl Fn(usize) -> bool,
) -> NetworkStats {
    let mut count = vec![0u32; n_grains];
    let mut fabric = vec![[0.0f64; 3]; n_grains];
    for &(i, j, nx, ny) in contacts {
        for k in [i as usize, j as usize] {
            count[k] += 1;
            fabric[k][0] += nx * nx;
            fabric[k][1] += nx * ny;
            fabric[k][2] += ny * ny;
        }
    }
    let mut sum = [0.0f64; 3];
    let (mut nonrattlers, mut rattlers) = (0usize, 0usize);
    for i in (0..n_grains).filter(|&i| in_region(i)) {
        if count[i] >= 2 {
            nonrattlers += 1;
            for k in 0..3 {
                sum[k] += fabric[i][k];
            }
        } else {
            rattlers += 1;
        }
    }
    if nonrattlers == 0 {
        return NetworkStats {
            z: 0.0,
            rho: 0.0,
            nonrattlers,
            rattlers,
        };
    }
    let n = nonrattlers as f64;
    let (r1, r2) = symmetric_eigenvalues(sum[0] / n, sum[1] / n, sum[2] / n);
    NetworkStats {
        z: r1 + r2,
        rho: r1 - r2,
        nonrattlers,
        rattlers,
    }
}

/// One stored sample of the decimated time series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time [s].
    pub time: f64,
    /// Intruder centre x [m].
    pub intruder_x: f64,
    /// Drag [N]: x force of the grains on the intruder, positive against the motion.
    pub drag: f64,
    /// y force of the grains on the intruder [N].
    pub lift: f64,
    /// Network of the whole cell.
    pub cell: NetworkStats,
    /// Network of the grains inside the region of interest.
    pub roi: NetworkStats,
    /// Fraction of grains the plate holds at rest [-].
    pub held_fraction: f64,
}

/// Everything accumulated over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Observations {
    /// Drag at every step with the intruder in the region of interest [N].
    pub drag: OnlineStats,
    /// y force at every step in the region of interest [N].
    pub lift: OnlineStats,
    /// Network statistics of the whole cell, at the samples in the region of interest.
    pub cell_z: OnlineStats,
    /// See [`Observations::cell_z`].
    pub cell_rho: OnlineStats,
    /// See [`Observations::cell_z`].
    pub cell_nonrattlers: OnlineStats,
    /// See [`Observations::cell_z`].
    pub cell_rattlers: OnlineStats,
    /// Network statistics of the region of interest, at the samples in it.
    pub roi_z: OnlineStats,
    /// See [`Observations::roi_z`].
    pub roi_rho: OnlineStats,
    /// See [`Observations::roi_z`].
    pub roi_nonrattlers: OnlineStats,
    /// See [`Observations::roi_z`].
    pub roi_rattlers: OnlineStats,
    /// Fraction of grains held by the plate, at every sample.
    pub held_fraction: OnlineStats,
    /// The decimated time series.
    pub samples: Vec<Sample>,
}

impl Observations {
    /// Fold a sample taken with the intruder inside the region of interest.
    pub fn push_roi_sample(&mut self, s: &Sample) {
        self.cell_z.push(s.cell.z);
        self.cell_rho.push(s.cell.rho);
        self.cell_nonrattlers.push(s.cell.nonrattlers as f64);
        self.cell_rattlers.push(s.cell.rattlers as f64);
        self.roi_z.push(s.roi.z);
        self.roi_rho.push(s.roi.rho);
        self.roi_nonrattlers.push(s.roi.nonrattlers as f64);
        self.roi_rattlers.push(s.roi.rattlers as f64);
    }
}

/// The grain–grain contacts (δ_n > 0) of `contacts` at the positions of
/// `g`, as (i, j, n_x, n_y).
pub fn touching_pairs(g: &Particles, contacts: &ContactList) -> Vec<(u32, u32, f64, f64)> {
    let mut out = Vec::new();
    for &(i, j) in &contacts.pairs {
        let (a, b) = (i as usize, j as usize);
        let (dx, dy) = (g.x[a] - g.x[b], g.y[a] - g.y[b]);
        let d = (dx * dx + dy * dy).sqrt();
        if d < g.radius[a] + g.radius[b] && d > 0.0 {
            out.push((i, j, dx / d, dy / d));
        }
    }
    out
}

/// Network statistics of the whole cell and of the region of interest of
/// half width `roi` [m].
pub fn network(g: &Particles, contacts: &ContactList, roi: f64) -> (NetworkStats, NetworkStats) {
    let touching = touching_pairs(g, contacts);
    let n = g.len();
    let cell = network_stats(n, &touching, |_| true);
    let inside = network_stats(n, &touching, |i| g.x[i].abs() <= roi && g.y[i].abs() <= roi);
    (cell, inside)
}

/// Wall time spent in each stage of [`World::step`] [s].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// First half kick and drift of the grains, move of the intruder (and
    /// the last step's second half kick where it waited for them).
    pub predict: f64,
    /// Checking and rebuilding the neighbor lists.
    pub neighbors: f64,
    /// Contact forces.
    pub forces: f64,
    /// Plate friction and the second half kick, where it did not wait for
    /// the next step's predict.
    pub kick: f64,
    /// Drag statistics, samples and guards.
    pub observe: f64,
    /// Number of neighbor-list rebuilds.
    pub rebuilds: u64,
    /// Cuts of the short pair list by this process, besides those of its
    /// grid builds (at a restore too; 0 in summaries stored before the
    /// short list).
    #[serde(default)]
    pub cuts: u64,
    /// Steps of this process at which the displacement since the grid
    /// build was sought grain by grain (the bound from the short list's
    /// did not settle whether to rebuild).
    #[serde(default)]
    pub full_checks: u64,
}

/// The stages of a step, as [`StageTimings`] counts them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stage {
    Predict,
    Neighbors,
    Forces,
    Kick,
    Observe,
}

impl StageTimings {
    /// The counter of `stage` [s].
    pub(crate) fn of(&mut self, stage: Stage) -> &mut f64 {
        match stage {
            Stage::Predict => &mut self.predict,
            Stage::Neighbors => &mut self.neighbors,
            Stage::Forces => &mut self.forces,
            Stage::Kick => &mut self.kick,
            Stage::Observe => &mut self.observe,
        }
    }

    /// Sum of the stage times [s].
    pub fn total(&self) -> f64 {
        self.predict + self.neighbors + self.forces + self.kick + self.observe
    }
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
    pub law: ContactLaw,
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
    /// Fraction of the grain-steps that were integrated (the rest slept),
    /// from the run's first step.
    #[serde(default)]
    pub awake_fraction: f64,
    /// The same over the steps this process took (those `wall_seconds`
    /// timed): a resumed run's own share.
    #[serde(default)]
    pub awake_fraction_timed: f64,
    /// Integrated grains × steps / wall time [1/s].
    #[serde(default)]
    pub integrated_particle_steps_per_second: f64,
    /// Wall time per stage [s].
    pub stage_seconds: StageTimings,
}

/// What a [`Summary`] reads besides the observations.
pub(crate) struct RunFacts<'a> {
    pub intruder_basal_friction: f64,
    pub steps: u64,
    pub grains: u64,
    pub dt: f64,
    pub critical: &'a CriticalStep,
    pub dt_network: f64,
    pub dt_network_bound: f64,
    pub max_coordination: u32,
    pub chatter_fraction: f64,
    pub law: ContactLaw,
    pub v0: f64,
    pub travel: f64,
    pub neighbor_rebuilds: u64,
    /// Grain-steps integrated over the run.
    pub integrated: u64,
    /// Wall time of the stepping of this process [s].
    pub wall_seconds: f64,
    /// Steps and integrated grain-steps of this process.
    pub timed_steps: u64,
    pub timed_integrated: u64,
    pub stage_seconds: StageTimings,
}

impl Summary {
    /// The summary of observations `o` of the run `r`.
    pub(crate) fn new(o: &Observations, r: &RunFacts) -> Summary {
        let drag_mean = o.drag.mean_or_nan();
        let per_second = |v: f64| {
            if r.wall_seconds > 0.0 {
                v / r.wall_seconds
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
            intruder_basal_friction: r.intruder_basal_friction,
            pull_mean: drag_mean + r.intruder_basal_friction,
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
            steps: r.steps,
            grains: r.grains,
            dt: r.dt,
            dt_critical: r.critical.dt,
            dt_over_critical: r.dt / r.critical.dt,
            dt_rayleigh: r.critical.rayleigh_time,
            dt_network: r.dt_network,
            dt_network_bound: r.dt_network_bound,
            max_coordination: r.max_coordination,
            chatter_fraction: r.chatter_fraction,
            law: r.law,
            v0: r.v0,
            travel: r.travel,
            neighbor_rebuilds: r.neighbor_rebuilds,
            wall_seconds: r.wall_seconds,
            particle_steps_per_second: per_second(r.grains as f64 * r.timed_steps as f64),
            awake_fraction: if r.steps > 0 {
                r.integrated as f64 / (r.grains as f64 * r.steps as f64)
            } else {
                f64::NAN
            },
            awake_fraction_timed: if r.timed_steps > 0 {
                r.timed_integrated as f64 / (r.grains as f64 * r.timed_steps as f64)
            } else {
                f64::NAN
            },
            integrated_particle_steps_per_second: per_second(r.timed_integrated as f64),
            stage_seconds: r.stage_seconds,
        }
    }
}
