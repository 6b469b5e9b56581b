//! Stability of the integration on the actual contact network (docs/model.md):
//! the critical step of the stiffest mode of the grains that touch, and a
//! guard for the bounded tangential instability ("chatter") that neither
//! NaN, escape, overlap nor energy growth reveal.
//!
//! # The network's critical step
//! Linearised about the current state, the sticking contacts form a
//! spring network on the grains' degrees of freedom (x, y, θ). A contact
//! with normal n and tangent t adds κ_n a_n a_nᵀ + κ_t a_t a_tᵀ to the
//! stiffness, with a_n = (n, 0, −n, 0) and a_t = (t, −r_i, −t, −r_j) on
//! (x_i, y_i, θ_i, x_j, y_j, θ_j): the relative normal and tangential
//! displacements of docs/model.md κ_n is the tangent stiffness
//! d(κ(δ)δ)/dδ of the normal law at the contact's overlap, κ_t = κ_t(δ),
//! with δ at least the pair estimate's reference overlap (1 % of the
//! diameter): the run's loads will press a relaxed packing's contacts.
//! Walls and the kinematic intruder are fixed. The highest frequency of the
//! network is ω² = λ_max(M^-½ K M^-½), M = diag(m, m, I). Velocity Verlet
//! is stable for ω Δt < 2(sqrt(1 + ζ²) − ζ), with ζ the mode's damping
//! ratio ζ = vᵀCv / (2ω vᵀv) (C built like K from the dashpots γ_n, γ_t).
//!
//! Two figures come out: `dt` from the largest eigenvalue found by power
//! iteration (a Rayleigh quotient, so ω is never over-estimated: a Δt
//! above this `dt` makes a mode of the current network unstable), and
//! `dt_bound` from a Gershgorin bound of λ_max with the largest damping of
//! any contact (never under-estimates ω or ζ: every mode of the current
//! network is stable below it).
//!
//! # Chatter
//! Past the limit the unstable mode is the period-two mode of the Verlet
//! map (its eigenvalue crosses −1), so the tangential displacement δ_t of
//! the contacts in it changes sign at every step; the Coulomb cap bounds
//! it, so it chatters at ±μ|F_n|/κ_t. A resolved motion cannot do this: a
//! sampled oscillation changes sign at three steps in a row only if ω Δt >
//! 2π/3, which is already beyond 0.87 of the undamped limit (ω Δt = 2).
//! The guard samples δ_t over a short window of consecutive steps every
//! [`CHATTER_CHECK_STEPS`] steps and counts the contacts whose δ_t changed
//! sign at every step of the window.

use super::contact_law::PairParams;
use super::contacts::ContactList;
use super::integrator::stable_omega_dt;
use super::neighbors::{wall_distance, WALL_NORMALS};
use super::particles::{Intruder, Particles};
use super::tables::ContactTables;
use serde::{Deserialize, Serialize};

/// Power iterations of every estimate, always from the same start vector:
/// the estimate is then a function of the state alone, so that a run
/// resumed from a checkpoint trips the guard exactly where the
/// uninterrupted run does.
const POWER_ITERATIONS: usize = 200;

/// Steps between the starts of two chatter windows.
pub const CHATTER_CHECK_STEPS: u64 = 1000;
/// Sign changes of δ_t in a row that make a contact chatter: one per step
/// of a window of `CHATTER_FLIPS + 1` steps.
pub const CHATTER_FLIPS: u8 = 8;
/// A δ_t smaller than this fraction of the Coulomb-cap displacement
/// μ δ_n κ_n/κ_t does not count (round-off around zero).
const CHATTER_FLOOR: f64 = 0.01;

/// One touching contact as the linearisation sees it.
#[derive(Debug, Clone, Copy)]
struct Touch {
    /// The grain.
    i: usize,
    /// The other grain, or None for a wall or the intruder (fixed bodies).
    j: Option<usize>,
    /// Unit normal from j to i.
    n: (f64, f64),
    /// Overlap δ_n [m].
    overlap: f64,
    /// The overlap at which the critical step of one pair takes κ: 1 % of
    /// the smaller diameter [m].
    reference_overlap: f64,
    /// Index into the contact's history list, and which list.
    history: (ListKind, usize),
}

/// Which contact list a contact belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ListKind {
    Pair,
    Wall,
    Intruder,
}

/// Every touching contact (δ_n > 0) with its law constants, in the order of
/// the contact lists.
fn touching<'a>(
    g: &'a Particles,
    contacts: &'a ContactList,
    tables: &'a ContactTables,
    half: f64,
    intruder: &'a Intruder,
) -> impl Iterator<Item = (Touch, &'a PairParams)> + 'a {
    let pairs = (0..contacts.pairs.len()).filter_map(move |p| pair_touch(g, contacts, tables, p));
    let walls =
        (0..contacts.walls.len()).filter_map(move |k| wall_touch(g, contacts, tables, half, k));
    let intruders = (0..contacts.intruder.len())
        .filter_map(move |k| intruder_touch(g, contacts, tables, intruder, k));
    pairs.chain(walls).chain(intruders)
}

/// The touching contacts among the grain pairs `pairs` and the wall
/// contacts `walls` (indices into the contact lists), and every touching
/// intruder contact.
fn touching_among<'a>(
    g: &'a Particles,
    contacts: &'a ContactList,
    tables: &'a ContactTables,
    (half, intruder): (f64, &'a Intruder),
    (pairs, walls): (&'a [u32], &'a [u32]),
) -> impl Iterator<Item = (Touch, &'a PairParams)> + 'a {
    let pairs = pairs
        .iter()
        .filter_map(move |&p| pair_touch(g, contacts, tables, p as usize));
    let walls = walls
        .iter()
        .filter_map(move |&k| wall_touch(g, contacts, tables, half, k as usize));
    let intruders = (0..contacts.intruder.len())
        .filter_map(move |k| intruder_touch(g, contacts, tables, intruder, k));
    pairs.chain(walls).chain(intruders)
}

/// Grain pair `p` of the contact list, if it touches.
#[inline(always)]
fn pair_touch<'a>(
    g: &Particles,
    contacts: &ContactList,
    tables: &'a ContactTables,
    p: usize,
) -> Option<(Touch, &'a PairParams)> {
    let (i, j) = contacts.pairs[p];
    let (i, j) = (i as usize, j as usize);
    let (dx, dy) = (g.x[i] - g.x[j], g.y[i] - g.y[j]);
    let d = (dx * dx + dy * dy).sqrt();
    let overlap = g.radius[i] + g.radius[j] - d;
    (overlap > 0.0 && d > 0.0).then(|| {
        (
            Touch {
                i,
                j: Some(j),
                n: (dx / d, dy / d),
                overlap,
                reference_overlap: 0.02 * g.radius[i].min(g.radius[j]),
                history: (ListKind::Pair, p),
            },
            &tables.grain_grain[g.species[i] as usize][g.species[j] as usize],
        )
    })
}

/// Wall contact `k` of the contact list, if it touches.
#[inline(always)]
fn wall_touch<'a>(
    g: &Particles,
    contacts: &ContactList,
    tables: &'a ContactTables,
    half: f64,
    k: usize,
) -> Option<(Touch, &'a PairParams)> {
    let (i, w) = contacts.walls[k];
    let i = i as usize;
    let overlap = g.radius[i] - wall_distance(w as usize, half, g.x[i], g.y[i]);
    (overlap > 0.0).then(|| {
        (
            Touch {
                i,
                j: None,
                n: WALL_NORMALS[w as usize],
                overlap,
                reference_overlap: 0.02 * g.radius[i],
                history: (ListKind::Wall, k),
            },
            &tables.grain_wall[g.species[i] as usize],
        )
    })
}

/// Intruder contact `k` of the contact list, if it touches.
#[inline(always)]
fn intruder_touch<'a>(
    g: &Particles,
    contacts: &ContactList,
    tables: &'a ContactTables,
    intruder: &Intruder,
    k: usize,
) -> Option<(Touch, &'a PairParams)> {
    let i = contacts.intruder[k] as usize;
    let (dx, dy) = (g.x[i] - intruder.x, g.y[i] - intruder.y);
    let d = (dx * dx + dy * dy).sqrt();
    let overlap = g.radius[i] + intruder.radius - d;
    (overlap > 0.0 && d > 0.0).then(|| {
        (
            Touch {
                i,
                j: None,
                n: (dx / d, dy / d),
                overlap,
                reference_overlap: 0.02 * g.radius[i],
                history: (ListKind::Intruder, k),
            },
            &tables.grain_intruder[g.species[i] as usize],
        )
    })
}

/// Tangent stiffness d(κ(δ) δ)/dδ [N/m] of the normal law at overlap δ > 0,
/// by a central difference (it holds for any law of [`PairParams`]).
fn normal_tangent_stiffness(p: &PairParams, overlap: f64) -> f64 {
    let h = 1e-4 * overlap;
    let force = |d: f64| p.normal_stiffness(d) * d;
    (force(overlap + h) - force(overlap - h)) / (2.0 * h)
}

/// One spring of the linearised network in mass-scaled coordinates
/// q = M^½ u: its stiffness, damping and the entries of a / sqrt(M).
#[derive(Debug, Clone, Copy)]
struct Spring {
    /// Stiffness κ [N/m].
    stiffness: f64,
    /// Dashpot γ [N s/m].
    damping: f64,
    /// Degrees of freedom (3 per grain: x, y, θ) and the entries of a/sqrt(M).
    dofs: [u32; 6],
    coefficients: [f64; 6],
    len: usize,
}

impl Spring {
    /// a · v.
    #[inline]
    fn dot(&self, v: &[f64]) -> f64 {
        (0..self.len)
            .map(|k| self.coefficients[k] * v[self.dofs[k] as usize])
            .sum()
    }

    /// out += s a.
    #[inline]
    fn add(&self, s: f64, out: &mut [f64]) {
        for k in 0..self.len {
            out[self.dofs[k] as usize] += s * self.coefficients[k];
        }
    }
}

/// The springs of every touching contact: a normal one, and a tangential
/// one when the contact has friction (μ = 0: no tangential force at all).
/// Only grains that touch something have degrees of freedom (the others
/// have none in the network): grain `touched[k]` owns dofs 3k, 3k+1, 3k+2.
/// Returns the springs, each grain's number of contacts and `touched`.
fn springs(
    g: &Particles,
    contacts: &ContactList,
    tables: &ContactTables,
    half: f64,
    intruder: &Intruder,
) -> (Vec<Spring>, Vec<u32>, Vec<u32>) {
    let mut out = Vec::new();
    let mut coordination = vec![0u32; g.len()];
    let mut compact = vec![u32::MAX; g.len()];
    let mut touched: Vec<u32> = Vec::new();
    let mut base_of = |i: usize| {
        if compact[i] == u32::MAX {
            compact[i] = touched.len() as u32;
            touched.push(i as u32);
        }
        3 * compact[i]
    };
    for (c, p) in touching(g, contacts, tables, half, intruder) {
        // A relaxed packing has next to no overlap, but the loads of the
        // run will press the contacts: κ is never taken below its value at
        // the pair estimate's reference overlap (this matters for laws
        // whose stiffness vanishes with the overlap, such as hertz).
        let overlap = c.overlap.max(c.reference_overlap);
        let kn_secant = p.normal_stiffness(overlap);
        let kn = normal_tangent_stiffness(p, overlap);
        let sqrt_kn = kn_secant.sqrt();
        let (nx, ny) = c.n;
        let (tx, ty) = (-ny, nx);
        let i = c.i;
        let (si, ri) = (1.0 / g.mass[i].sqrt(), g.radius[i] / g.inertia[i].sqrt());
        let base = base_of(i);
        coordination[i] += 1;
        let mut normal = Spring {
            stiffness: kn,
            damping: p.normal_damping * sqrt_kn,
            dofs: [base, base + 1, 0, 0, 0, 0],
            coefficients: [nx * si, ny * si, 0.0, 0.0, 0.0, 0.0],
            len: 2,
        };
        let mut tangential = Spring {
            stiffness: p.tangential_ratio * kn_secant,
            damping: p.tangential_damping * sqrt_kn,
            dofs: [base, base + 1, base + 2, 0, 0, 0],
            coefficients: [tx * si, ty * si, -ri, 0.0, 0.0, 0.0],
            len: 3,
        };
        if let Some(j) = c.j {
            coordination[j] += 1;
            let (sj, rj) = (1.0 / g.mass[j].sqrt(), g.radius[j] / g.inertia[j].sqrt());
            let b = base_of(j);
            normal.dofs[2..4].copy_from_slice(&[b, b + 1]);
            normal.coefficients[2..4].copy_from_slice(&[-nx * sj, -ny * sj]);
            normal.len = 4;
            tangential.dofs[3..6].copy_from_slice(&[b, b + 1, b + 2]);
            tangential.coefficients[3..6].copy_from_slice(&[-tx * sj, -ty * sj, -rj]);
            tangential.len = 6;
        }
        out.push(normal);
        if p.friction > 0.0 {
            out.push(tangential);
        }
    }
    (out, coordination, touched)
}

/// The critical step of the current contact network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkStep {
    /// Largest stable Δt of the stiffest mode found [s] (infinite without contacts).
    pub dt: f64,
    /// A Δt below which every mode of the network is stable (Gershgorin) [s].
    pub dt_bound: f64,
    /// Highest angular frequency found ω [rad/s].
    pub omega: f64,
    /// Its damping ratio ζ [-].
    pub zeta: f64,
    /// Touching contacts.
    pub contacts: usize,
    /// Largest number of contacts of one grain (walls and intruder included).
    pub max_coordination: u32,
    /// The grain that moves most in the stiffest mode.
    pub grain: usize,
}

/// The network estimate, with its work vector kept between calls.
#[derive(Debug, Clone, Default)]
pub struct NetworkEstimator {
    mode: Vec<f64>,
}

impl NetworkEstimator {
    /// The critical step of the network of touching contacts now, by
    /// [`POWER_ITERATIONS`] power iterations from a fixed start vector.
    pub(crate) fn estimate(
        &mut self,
        g: &Particles,
        contacts: &ContactList,
        tables: &ContactTables,
        half: f64,
        intruder: &Intruder,
    ) -> NetworkStep {
        let (springs, coordination, touched) = springs(g, contacts, tables, half, intruder);
        let dofs = 3 * touched.len();
        let max_coordination = coordination.iter().copied().max().unwrap_or(0);
        if springs.is_empty() {
            return NetworkStep {
                dt: f64::INFINITY,
                dt_bound: f64::INFINITY,
                omega: 0.0,
                zeta: 0.0,
                contacts: 0,
                max_coordination,
                grain: 0,
            };
        }
        // Gershgorin: |K_kl| <= Σ_s κ_s |a_sk| |a_sl|, so every row sum of
        // |K| is at most Σ_s κ_s |a_sk| Σ_l |a_sl|.
        let mut rows = vec![0.0; dofs];
        let mut damping_per_stiffness: f64 = 0.0;
        for s in &springs {
            let total: f64 = s.coefficients[..s.len].iter().map(|c| c.abs()).sum();
            for k in 0..s.len {
                rows[s.dofs[k] as usize] += s.stiffness * s.coefficients[k].abs() * total;
            }
            damping_per_stiffness = damping_per_stiffness.max(s.damping / s.stiffness);
        }
        let lambda_bound = rows.iter().copied().fold(0.0, f64::max);
        let omega_bound = lambda_bound.sqrt();
        let zeta_bound = 0.5 * damping_per_stiffness * omega_bound;
        let dt_bound = stable_omega_dt(zeta_bound) / omega_bound;

        // Power iteration on M^-½ K M^-½.
        self.mode.clear();
        self.mode.extend((0..dofs).map(|k| {
            // A fixed, irregular start with every kind of motion in it,
            // by the grain's id (so the same state gives the same start).
            let k = 3 * touched[k / 3] as usize + k % 3;
            let phase = (k as f64 * 0.618_033_988_749_895).fract();
            if k.is_multiple_of(2) {
                phase - 0.3
            } else {
                0.7 - phase
            }
        }));
        let apply = |v: &[f64], out: &mut Vec<f64>, stiffness: bool| {
            out.clear();
            out.resize(v.len(), 0.0);
            for s in &springs {
                let k = if stiffness { s.stiffness } else { s.damping };
                s.add(k * s.dot(v), out);
            }
        };
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut v = std::mem::take(&mut self.mode);
        let n0 = norm(&v);
        v.iter_mut().for_each(|x| *x /= n0);
        let mut w = Vec::with_capacity(dofs);
        let mut lambda = 0.0;
        for _ in 0..POWER_ITERATIONS {
            apply(&v, &mut w, true);
            lambda = v.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>();
            let nw = norm(&w);
            if nw.is_nan() || nw <= 0.0 {
                break;
            }
            for (a, b) in v.iter_mut().zip(&w) {
                *a = b / nw;
            }
        }
        apply(&v, &mut w, true);
        lambda = lambda.max(v.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>());
        apply(&v, &mut w, false);
        let damping = v.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>();
        let omega = lambda.max(0.0).sqrt();
        let zeta = if omega > 0.0 {
            damping / (2.0 * omega)
        } else {
            0.0
        };
        let grain = (0..touched.len())
            .max_by(|&a, &b| {
                let e = |k: usize| v[3 * k].powi(2) + v[3 * k + 1].powi(2) + v[3 * k + 2].powi(2);
                e(a).total_cmp(&e(b))
            })
            .map_or(0, |k| touched[k] as usize);
        self.mode = v;
        NetworkStep {
            dt: if omega > 0.0 {
                stable_omega_dt(zeta) / omega
            } else {
                f64::INFINITY
            },
            dt_bound,
            omega,
            zeta,
            contacts: springs.iter().filter(|s| s.len == 2 || s.len == 4).count(),
            max_coordination,
            grain,
        }
    }
}

/// What a chatter window found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChatterCount {
    /// Contacts whose δ_t changed sign at every step of the window.
    pub chattering: usize,
    /// Contacts touching with friction during the whole window.
    pub touching: usize,
    /// One chattering contact's grain.
    pub grain: Option<usize>,
}

/// The chatter guard: every [`CHATTER_CHECK_STEPS`] steps it follows the
/// sign of δ_t of every contact for `CHATTER_FLIPS + 1` consecutive steps.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ChatterGuard {
    /// Sign of δ_t at the previous step of the window (0: below the floor or apart).
    sign: Vec<i8>,
    /// Sign changes so far in this window.
    flips: Vec<u8>,
    /// The contact was apart or below the floor at some step of the window.
    absent: Vec<bool>,
    /// Steps of the window seen so far (0: no window open).
    seen: u8,
    /// Whether each contact was touching above the floor at the window's
    /// last step (not kept in snapshots: a restored window looks at
    /// every contact again).
    #[serde(skip)]
    present: Vec<bool>,
}

impl ChatterGuard {
    /// Forget the window (the contact lists were rebuilt).
    pub fn reset(&mut self) {
        self.seen = 0;
    }

    /// Whether grain pair `p` of the contact list holds nothing of an open
    /// window: no window is open, or the pair's δ_t has not been above the
    /// floor in it (the state of a pair that was not listed).
    pub fn pair_is_quiet(&self, p: usize) -> bool {
        self.seen == 0
            || (self.sign.get(p) == Some(&0)
                && self.flips.get(p) == Some(&0)
                && self.absent.get(p) == Some(&true))
    }

    /// Follow the grain pairs of the contact list to a new list: `matched`
    /// gives each new pair's index among the `pair_count` old ones (see
    /// `contacts::matches`); a new pair gets the state of a pair not
    /// listed (below the floor since the window opened). Only an open
    /// window is carried: a closed one is made anew when the next opens.
    pub fn carry_pairs(&mut self, pair_count: usize, matched: &[Option<usize>]) {
        if self.seen == 0 {
            return;
        }
        fn follow<T: Copy>(
            v: &mut Vec<T>,
            pair_count: usize,
            matched: &[Option<usize>],
            absent: T,
        ) {
            let mut moved = super::contacts::carried(&v[..pair_count], matched, absent);
            moved.extend_from_slice(&v[pair_count..]);
            *v = moved;
        }
        let total = self.sign.len();
        follow(&mut self.sign, pair_count, matched, 0);
        follow(&mut self.flips, pair_count, matched, 0);
        follow(&mut self.absent, pair_count, matched, true);
        if self.present.len() == total {
            follow(&mut self.present, pair_count, matched, false);
        } else {
            self.present.clear();
        }
    }

    /// Drop what a closed window left: it is read by no one (the next
    /// window starts afresh), and what it held depends on how the contact
    /// lists were cut then, not on the run alone.
    pub fn forget_closed_window(&mut self) {
        if self.seen == 0 {
            self.sign.clear();
            self.flips.clear();
            self.absent.clear();
            self.present.clear();
        }
    }

    /// Follow the window at step `step` (after its force evaluation);
    /// returns the count when a window closes. `changing`, if given, holds
    /// every grain pair and wall contact that can have changed since the
    /// last step (those of the awake grains): the others kept their
    /// overlap and δ_t, so after the window's first step only these are
    /// looked at again, with the same outcome as looking at all.
    pub(crate) fn observe(
        &mut self,
        step: u64,
        g: &Particles,
        contacts: &ContactList,
        tables: &ContactTables,
        (half, intruder): (f64, &Intruder),
        changing: Option<(&[u32], &[u32])>,
    ) -> Option<ChatterCount> {
        if self.seen == 0 && !step.is_multiple_of(CHATTER_CHECK_STEPS) {
            return None;
        }
        let total = contacts.pairs.len() + contacts.walls.len() + contacts.intruder.len();
        let first = self.seen == 0;
        if first {
            self.sign.clear();
            self.sign.resize(total, 0);
            self.flips.clear();
            self.flips.resize(total, 0);
            self.absent.clear();
            self.absent.resize(total, true);
        }
        let offsets = (
            contacts.pairs.len(),
            contacts.pairs.len() + contacts.walls.len(),
        );
        // A restored window has no presence yet: look at everything once.
        let everything = first || self.present.len() != total;
        let changing = changing.filter(|_| !everything);
        let present = &mut self.present;
        match changing {
            None => {
                present.clear();
                present.resize(total, false);
            }
            Some((pairs, walls)) => {
                for &p in pairs {
                    present[p as usize] = false;
                }
                for &k in walls {
                    present[offsets.0 + k as usize] = false;
                }
                present[offsets.1..].fill(false);
            }
        }
        let touches: Box<dyn Iterator<Item = (Touch, &PairParams)>> = match changing {
            None => Box::new(touching(g, contacts, tables, half, intruder)),
            Some(lists) => Box::new(touching_among(g, contacts, tables, (half, intruder), lists)),
        };
        for (c, p) in touches {
            if p.friction <= 0.0 || p.tangential_ratio <= 0.0 {
                continue;
            }
            let (slot, history) = match c.history {
                (ListKind::Pair, k) => (k, contacts.pair_history[k]),
                (ListKind::Wall, k) => (offsets.0 + k, contacts.wall_history[k]),
                (ListKind::Intruder, k) => (offsets.1 + k, contacts.intruder_history[k]),
            };
            let floor = CHATTER_FLOOR * p.friction * c.overlap / p.tangential_ratio;
            if history.abs() < floor {
                continue;
            }
            let sign = if history > 0.0 { 1 } else { -1 };
            present[slot] = true;
            if first {
                self.absent[slot] = false;
            } else if sign == -self.sign[slot] {
                self.flips[slot] += 1;
            }
            self.sign[slot] = sign;
        }
        for (slot, &here) in present.iter().enumerate() {
            if !here {
                self.absent[slot] = true;
            }
        }
        self.seen += 1;
        if self.seen <= CHATTER_FLIPS {
            return None;
        }
        self.seen = 0;
        let slots = (0..total).filter(|&s| !self.absent[s]);
        let touching = slots.clone().count();
        let mut chattering = slots.filter(|&s| self.flips[s] == CHATTER_FLIPS);
        let grain = chattering.next().map(|s| {
            if s < offsets.0 {
                contacts.pairs[s].0 as usize
            } else if s < offsets.1 {
                contacts.walls[s - offsets.0].0 as usize
            } else {
                contacts.intruder[s - offsets.1] as usize
            }
        });
        let count = grain.map_or(0, |_| 1 + chattering.count());
        Some(ChatterCount {
            chattering: count,
            touching,
            grain,
        })
    }
}
