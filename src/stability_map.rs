//! The stability map: for each contact law and across restitution e and
//! friction μ, the largest Δt at which the integration of a test scene
//! really holds, found by bisection, next to the estimates of
//! `engine::stability` (the network's stiffest mode and its Gershgorin
//! bound) and the isolated pair's critical step.
//!
//! The test scene is the small scene (seed 1, V0 = 2.7 mm/s) over its first
//! [`MapOptions::steps`] steps, with e and μ set on every grain contact
//! (grain–grain, grain–intruder, grain–wall). A Δt counts as stable when no
//! guard that watches the integration itself fires (chatter, overlap beyond
//! the fit, NaN, escape, energy growth); the predictive network guard is
//! off, since it is what the map checks.

use crate::engine::contact_law::ContactLaw;
use crate::engine::{packing, EngineError, Scene, SimConfig, World};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What the map shows, for its README.
pub const DESCRIPTION: &str = "The test scene is the small scene (307 grains, seed 1, V0 = 2.7 mm/s) over \
its first steps, with e and mu set on every grain contact. For each point, `dt_stable` is the largest \
time step found by bisection (in log dt) at which no guard that watches the integration fired \
(chatter, overlap beyond the fit range, NaN, escape, energy growth), `dt_unstable` the smallest at \
which one did; `dt_network` is the critical step of the stiffest mode of the contact network at the \
start (power iteration, with the mode's damping ratio), `dt_network_bound` its Gershgorin bound, \
`dt_network_in_run` the smallest estimate at the neighbor rebuilds of the run at dt_stable (what the \
predictive guard checks in a run), `dt_pair` the critical step of one isolated pair. The SVG draws dt_stable (solid) and dt_network \
(dashed) against e, one colour per mu, and the pair's step (grey), for the first stiffness scaling; the table has them all.\n";

/// What the map covers.
#[derive(Debug, Clone)]
pub struct MapOptions {
    /// Laws.
    pub laws: Vec<ContactLaw>,
    /// Restitution coefficients (0 < e ≤ 1).
    pub restitutions: Vec<f64>,
    /// Friction coefficients (μ ≥ 0).
    pub frictions: Vec<f64>,
    /// Grain stiffness scalings (E × s, see `Numerics::stiffness_scale`).
    pub stiffness_scales: Vec<f64>,
    /// Steps of each trial run.
    pub steps: u64,
    /// Bisection halvings of the bracket (in log Δt).
    pub halvings: u32,
}

impl Default for MapOptions {
    fn default() -> Self {
        MapOptions {
            laws: ContactLaw::ALL.to_vec(),
            restitutions: vec![0.05, 0.1, 0.3, 0.5, 0.7, 1.0],
            frictions: vec![0.0, 0.4, 1.2, 2.0],
            stiffness_scales: vec![1.0],
            steps: 5000,
            halvings: 6,
        }
    }
}

/// One point of the map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapPoint {
    /// Contact law.
    pub law: ContactLaw,
    /// Restitution of every grain contact.
    pub e: f64,
    /// Friction of every grain contact.
    pub mu: f64,
    /// Grain stiffness scaling.
    pub stiffness_scale: f64,
    /// Critical step of one isolated pair [s].
    pub dt_pair: f64,
    /// Critical step of the contact network at the start [s].
    pub dt_network: f64,
    /// Its Gershgorin bound [s].
    pub dt_network_bound: f64,
    /// The smallest network estimate at the neighbor rebuilds of the run at
    /// `dt_stable`, i.e. what the predictive guard checks in a run [s].
    pub dt_network_in_run: f64,
    /// Largest Δt found stable [s].
    pub dt_stable: f64,
    /// Smallest Δt found unstable [s] (infinite if none was).
    pub dt_unstable: f64,
    /// What stopped the run at `dt_unstable` (None when no trial failed).
    pub failure: Option<MapFailure>,
    /// dt_stable / dt_network.
    pub measured_over_estimate: f64,
    /// Trial runs made.
    pub trials: u32,
}

/// Where a point of the map is: law, e, μ, stiffness scale.
#[derive(Debug, Clone, Copy)]
pub struct MapCoordinates {
    /// Contact law.
    pub law: ContactLaw,
    /// Restitution of every grain contact.
    pub e: f64,
    /// Friction of every grain contact.
    pub mu: f64,
    /// Grain stiffness scaling.
    pub stiffness_scale: f64,
}

/// The test world of one point at step `dt` [s].
fn trial_world(at: MapCoordinates, dt: f64, pk: &packing::Packing) -> Result<World, EngineError> {
    let MapCoordinates { law, e, mu, .. } = at;
    let scene = Scene::small();
    let mut config = SimConfig::new(scene, 2.7e-3, 1);
    config.travel = 0.010;
    config.numerics.law = law;
    config.numerics.dt = dt;
    config.numerics.stiffness_scale = at.stiffness_scale;
    let c = &mut config.coefficients;
    (c.e_gg, c.e_gi, c.e_gw) = (e, e, e);
    (c.mu_gg, c.mu_gi, c.mu_gw) = (mu, mu, mu);
    let mut w = World::new(config, pk)?;
    w.set_network_guard(false);
    Ok(w)
}

/// Whether `steps` steps at `dt` run clean; the failure's kind if not.
fn trial(
    at: MapCoordinates,
    dt: f64,
    steps: u64,
    pk: &packing::Packing,
) -> Result<Option<MapFailure>, EngineError> {
    let mut w = trial_world(at, dt, pk)?;
    match w.advance(steps) {
        Ok(()) => Ok(None),
        Err(EngineError::Unstable(info)) => Ok(Some(MapFailure::of(&info.kind))),
        Err(other) => Err(other),
    }
}

/// What stopped a trial run of the map: the kind of its instability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MapFailure {
    /// A position, velocity or force became NaN or infinite.
    #[serde(rename = "not finite")]
    NotFinite,
    /// A grain went through a wall.
    #[serde(rename = "escape")]
    Escape,
    /// An overlap went beyond the law's fit range.
    #[serde(rename = "overlap")]
    Overlap,
    /// The predictive network guard (off in the map's trials).
    #[serde(rename = "network mode")]
    NetworkMode,
    /// Contacts chattered.
    #[serde(rename = "chatter")]
    Chatter,
    /// The energy grew.
    #[serde(rename = "energy")]
    Energy,
}

impl MapFailure {
    /// Every failure.
    pub const ALL: [MapFailure; 6] = [
        MapFailure::NotFinite,
        MapFailure::Escape,
        MapFailure::Overlap,
        MapFailure::NetworkMode,
        MapFailure::Chatter,
        MapFailure::Energy,
    ];

    /// The stored word.
    pub fn as_str(self) -> &'static str {
        match self {
            MapFailure::NotFinite => "not finite",
            MapFailure::Escape => "escape",
            MapFailure::Overlap => "overlap",
            MapFailure::NetworkMode => "network mode",
            MapFailure::Chatter => "chatter",
            MapFailure::Energy => "energy",
        }
    }

    /// The failure stored as `word`.
    pub fn parse(word: &str) -> Option<MapFailure> {
        MapFailure::ALL.into_iter().find(|f| f.as_str() == word)
    }

    fn of(kind: &crate::engine::integrator::InstabilityKind) -> MapFailure {
        use crate::engine::integrator::InstabilityKind as K;
        match kind {
            K::NotFinite => MapFailure::NotFinite,
            K::Escaped => MapFailure::Escape,
            K::Overlap { .. } => MapFailure::Overlap,
            K::NetworkMode { .. } => MapFailure::NetworkMode,
            K::Chatter { .. } => MapFailure::Chatter,
            K::EnergyGrowth { .. } => MapFailure::Energy,
        }
    }
}

impl std::fmt::Display for MapFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One point: the estimates, then a bracket [stable, unstable] around the
/// network estimate widened until it holds, then bisection in log Δt.
pub fn point(
    at: MapCoordinates,
    options: &MapOptions,
    pk: &packing::Packing,
) -> Result<MapPoint, EngineError> {
    let probe = trial_world(at, 3.2e-6, pk)?;
    let estimate = probe.network_step().clone();
    let dt_pair = probe.critical_step().dt;
    let start = estimate.dt.min(dt_pair);
    let mut trials = 0;
    let mut run = |dt: f64| {
        trials += 1;
        trial(at, dt, options.steps, pk)
    };
    let (mut lo, mut hi, mut failure) = (0.5 * start, 2.0 * start, None);
    while let Some(f) = run(lo)? {
        hi = lo;
        failure = Some(f);
        lo *= 0.5;
        if lo < 1e-3 * start {
            break;
        }
    }
    if failure.is_none() {
        loop {
            match run(hi)? {
                Some(f) => {
                    failure = Some(f);
                    break;
                }
                None if hi > 16.0 * start => {
                    hi = f64::INFINITY;
                    break;
                }
                None => {
                    lo = hi;
                    hi *= 2.0;
                }
            }
        }
    }
    if hi.is_finite() {
        for _ in 0..options.halvings {
            let mid = (lo * hi).sqrt();
            match run(mid)? {
                Some(f) => {
                    hi = mid;
                    failure = Some(f);
                }
                None => lo = mid,
            }
        }
    }
    let mut stable = trial_world(at, lo, pk)?;
    stable.advance(options.steps)?;
    let dt_network_in_run = stable.summary(0.0).dt_network;
    Ok(MapPoint {
        dt_network_in_run,
        law: at.law,
        e: at.e,
        mu: at.mu,
        stiffness_scale: at.stiffness_scale,
        dt_pair,
        dt_network: estimate.dt,
        dt_network_bound: estimate.dt_bound,
        dt_stable: lo,
        dt_unstable: hi,
        failure,
        measured_over_estimate: lo / estimate.dt,
        trials,
    })
}

/// The whole map, point by point (`progress` is told each one).
pub fn map(
    options: &MapOptions,
    cache: &Path,
    mut progress: impl FnMut(&MapPoint),
) -> Result<Vec<MapPoint>, EngineError> {
    let pk = packing::load_or_build(&Scene::small(), 1, cache)?;
    let mut out = Vec::new();
    for &stiffness_scale in &options.stiffness_scales {
        for &law in &options.laws {
            for &mu in &options.frictions {
                for &e in &options.restitutions {
                    let at = MapCoordinates {
                        law,
                        e,
                        mu,
                        stiffness_scale,
                    };
                    let p = point(at, options, &pk)?;
                    progress(&p);
                    out.push(p);
                }
            }
        }
    }
    Ok(out)
}

/// The map as CSV, one row per point.
pub fn csv(points: &[MapPoint]) -> String {
    let mut out = String::from(
        "law,e,mu,stiffness_scale,dt_pair,dt_network,dt_network_bound,dt_network_in_run,dt_stable,dt_unstable,failure,measured_over_estimate,trials\n",
    );
    for p in points {
        out.push_str(&format!(
            "{},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{},{:.4},{}\n",
            p.law,
            p.e,
            p.mu,
            p.stiffness_scale,
            p.dt_pair,
            p.dt_network,
            p.dt_network_bound,
            p.dt_network_in_run,
            p.dt_stable,
            p.dt_unstable,
            p.failure.map_or("", MapFailure::as_str),
            p.measured_over_estimate,
            p.trials
        ));
    }
    out
}

/// The map as aligned text.
pub fn text(points: &[MapPoint]) -> String {
    let mut out = format!(
        "{:<9} {:>5} {:>4} {:>6} {:>11} {:>11} {:>11} {:>11} {:>11} {:>11} {:>8}  failure\n",
        "law",
        "e",
        "mu",
        "E x",
        "pair s",
        "network s",
        "bound s",
        "in run s",
        "stable s",
        "unstable s",
        "meas/est"
    );
    for p in points {
        out.push_str(&format!(
            "{:<9} {:>5} {:>4} {:>6} {:>11.3e} {:>11.3e} {:>11.3e} {:>11.3e} {:>11.3e} {:>11.3e} {:>8.3}  {}\n",
            p.law.name(),
            p.e,
            p.mu,
            p.stiffness_scale,
            p.dt_pair,
            p.dt_network,
            p.dt_network_bound,
            p.dt_network_in_run,
            p.dt_stable,
            p.dt_unstable,
            p.measured_over_estimate,
            p.failure.map_or("", MapFailure::as_str)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_round_trip_through_their_words() {
        for f in MapFailure::ALL {
            assert_eq!(MapFailure::parse(f.as_str()), Some(f));
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(json, format!("\"{}\"", f.as_str()));
            assert_eq!(serde_json::from_str::<MapFailure>(&json).unwrap(), f);
        }
        assert_eq!(MapFailure::parse("melted"), None);
    }
}
