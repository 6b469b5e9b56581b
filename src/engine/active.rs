//! The active set (DESIGN.md, Engine): with static plate friction most grains
//! are held at rest most of the time, and a grain that the last step left
//! exactly as it was, whose contacts all kept their tangential history, is
//! left out of the next steps: not kicked, not drifted, its contacts with
//! other sleeping grains not evaluated. Its contacts with awake grains are
//! still evaluated and it still sums its force; the moment that sum differs
//! from the one it fell asleep with, it wakes in the same step.
//!
//! With the thresholds at zero every test is a comparison of bits, so that
//! what a sleeping grain would have done is exactly nothing and the run is
//! bitwise the run that integrates every grain. Non-zero thresholds
//! ([`SleepThresholds`]) let slowly spinning grains sleep and ignore small
//! force changes: an approximation whose error the benchmark measures.

use super::contacts::ContactList;
use super::forces::GrainForce;
use serde::{Deserialize, Serialize};

/// Steps between two searches for grains that may sleep. Sleeping later
/// than possible is always exact; searching less often keeps the lists of
/// awake work from being rebuilt at every step.
pub const SLEEP_CHECK_STEPS: u64 = 50;

/// Integrating every grain in plain loops costs about 0.4 of what the awake
/// grains' lists cost per grain (callgrind on `grainsweep bench --only
/// plain` and `--only lists`, the paper scene with every grain moving: 312
/// and 765 instructions per particle-step): with more than this fraction of
/// the grains awake, everyone is woken, and grains fall asleep again only
/// when at most [`SLEEP_BELOW`] of them would stay awake. Both are exact.
pub const WAKE_ALL_ABOVE: f64 = 0.4;

/// See [`WAKE_ALL_ABOVE`].
pub const SLEEP_BELOW: f64 = 0.3;

/// When a grain may sleep and when a sleeping one wakes. Zero (the
/// default) means exact: no approximation at all.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SleepThresholds {
    /// A held grain spinning slower than this may sleep, its spin set to
    /// zero [rad/s]; 0: only a grain whose spin the step left unchanged.
    pub spin: f64,
    /// A sleeping grain wakes when a component of its contact force changed
    /// by more than this since it fell asleep (its torque is compared as
    /// torque / radius) [N]; 0: at any change.
    pub wake_force: f64,
}

impl SleepThresholds {
    /// Whether these thresholds make the active set exact.
    pub fn is_exact(&self) -> bool {
        self.spin == 0.0 && self.wake_force == 0.0
    }

    /// Every problem with these thresholds.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        if !(self.spin.is_finite() && self.spin >= 0.0) {
            out.push(format!(
                "sleep.spin: {} must be a spin rate >= 0 in rad/s",
                self.spin
            ));
        }
        if !(self.wake_force.is_finite() && self.wake_force >= 0.0) {
            out.push(format!(
                "sleep.wake_force: {} must be a force >= 0 in N",
                self.wake_force
            ));
        }
        out
    }

    /// Whether a sleeping grain of radius `r` [m] whose force went from
    /// `old` to `new` must wake.
    #[inline(always)]
    pub fn force_changed(&self, old: &GrainForce, new: &GrainForce, r: f64) -> bool {
        if self.wake_force == 0.0 {
            old.fx.to_bits() != new.fx.to_bits()
                || old.fy.to_bits() != new.fy.to_bits()
                || old.torque.to_bits() != new.torque.to_bits()
        } else {
            (old.fx - new.fx).abs() > self.wake_force
                || (old.fy - new.fy).abs() > self.wake_force
                || (old.torque - new.torque).abs() > self.wake_force * r
                || new.fx.is_nan()
        }
    }
}

/// For each grain, the contacts it takes part in, in list order: the order
/// in which it sums their forces.
#[derive(Debug, Clone, Default)]
pub struct Adjacency {
    pair_start: Vec<u32>,
    pair_items: Vec<u32>,
    wall_start: Vec<u32>,
    wall_items: Vec<u32>,
    intruder_slot: Vec<u32>,
}

const NO_CONTACT: u32 = u32::MAX;

/// (pair index, whether the grain is the pair's second) of an entry of
/// [`Adjacency::pairs_of`].
#[inline(always)]
pub fn pair_entry(entry: u32) -> (usize, bool) {
    ((entry >> 1) as usize, entry & 1 == 1)
}

impl Adjacency {
    /// The adjacency of `n` grains for the lists of `contacts`.
    pub fn build(n: usize, contacts: &ContactList) -> Adjacency {
        let mut pair_start = vec![0u32; n + 1];
        for &(i, j) in &contacts.pairs {
            pair_start[i as usize + 1] += 1;
            pair_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            pair_start[k + 1] += pair_start[k];
        }
        let mut fill = pair_start.clone();
        let mut pair_items = vec![0u32; 2 * contacts.pairs.len()];
        // Pair indices are visited in increasing order, so each grain's
        // entries come out sorted: the order of the pair list. The low bit
        // says which side of the pair the grain is (1: the second).
        for (p, &(i, j)) in contacts.pairs.iter().enumerate() {
            for (b, side) in [(i as usize, 0), (j as usize, 1)] {
                pair_items[fill[b] as usize] = (p as u32) << 1 | side;
                fill[b] += 1;
            }
        }
        let mut wall_start = vec![0u32; n + 1];
        for &(i, _) in &contacts.walls {
            wall_start[i as usize + 1] += 1;
        }
        for k in 0..n {
            wall_start[k + 1] += wall_start[k];
        }
        // The wall list is sorted by grain, so its indices already group.
        let wall_items = (0..contacts.walls.len() as u32).collect();
        let mut intruder_slot = vec![NO_CONTACT; n];
        for (k, &i) in contacts.intruder.iter().enumerate() {
            intruder_slot[i as usize] = k as u32;
        }
        Adjacency {
            pair_start,
            pair_items,
            wall_start,
            wall_items,
            intruder_slot,
        }
    }

    /// The grain pairs of grain `b`, increasing: pair index × 2, plus 1
    /// where `b` is the second grain of the pair (see [`pair_entry`]).
    #[inline(always)]
    pub fn pairs_of(&self, b: usize) -> &[u32] {
        &self.pair_items[self.pair_start[b] as usize..self.pair_start[b + 1] as usize]
    }

    /// Indices of the wall contacts of grain `b`, increasing.
    #[inline(always)]
    pub fn walls_of(&self, b: usize) -> &[u32] {
        &self.wall_items[self.wall_start[b] as usize..self.wall_start[b + 1] as usize]
    }

    /// Index of the intruder contact of grain `b`, if it is near the intruder.
    #[inline(always)]
    pub fn intruder_contact_of(&self, b: usize) -> Option<usize> {
        let k = self.intruder_slot[b];
        (k != NO_CONTACT).then_some(k as usize)
    }
}

/// Which grains are integrated, and the work lists that follow from that.
#[derive(Debug, Clone, Default)]
pub struct ActiveSet {
    /// Whether grains may sleep at all (off: every grain is integrated).
    pub enabled: bool,
    /// Whether each grain is integrated.
    pub awake: Vec<bool>,
    /// The awake grains.
    pub awake_list: Vec<u32>,
    /// Whether each grain sums its force this step: awake grains and their
    /// contact partners.
    summed: Vec<bool>,
    /// The grains that sum their force.
    pub summed_list: Vec<u32>,
    pair_listed: Vec<bool>,
    /// The grain pairs with an awake grain: the pairs evaluated.
    pub pair_list: Vec<u32>,
    /// The wall contacts of awake grains.
    pub wall_list: Vec<u32>,
    /// Whether the last step left each awake grain exactly as it was.
    pub quiet: Vec<bool>,
    /// Set when the work lists must be rebuilt from `awake`.
    dirty: bool,
    /// Grain-steps integrated so far.
    pub integrated: u64,
    /// Sleeping grains woken by a change of their force (a diagnostic).
    pub wakes: u64,
    /// Fractions of awake grains above which everyone is woken, and below
    /// which grains may fall asleep ([`WAKE_ALL_ABOVE`], [`SLEEP_BELOW`]).
    pub crowding: (f64, f64),
}

impl ActiveSet {
    /// `n` grains, all awake.
    pub fn new(n: usize, enabled: bool) -> ActiveSet {
        let mut a = ActiveSet {
            enabled,
            summed: vec![false; n],
            quiet: vec![false; n],
            crowding: (WAKE_ALL_ABOVE, SLEEP_BELOW),
            ..ActiveSet::default()
        };
        a.wake_all(n);
        a
    }

    /// Wake everyone if more than [`WAKE_ALL_ABOVE`] of the grains are awake.
    pub fn wake_all_if_crowded(&mut self) {
        let n = self.awake.len();
        if !self.dirty
            && self.awake_list.len() < n
            && self.awake_list.len() as f64 > self.crowding.0 * n as f64
        {
            self.wake_all(n);
        }
    }

    /// Wake every grain (when disabled, or when too many are awake).
    pub fn wake_all(&mut self, n: usize) {
        self.awake.clear();
        self.awake.resize(n, true);
        self.dirty = true;
    }

    /// Wake grain `b` before the next refresh of the lists.
    pub fn mark_awake(&mut self, b: usize) {
        if !self.awake[b] {
            self.awake[b] = true;
            self.quiet[b] = false;
            self.dirty = true;
        }
    }

    /// The work lists must be rebuilt (the contact lists changed).
    pub fn mark_lists_stale(&mut self) {
        self.dirty = true;
    }

    /// Set who is awake (restoring a snapshot).
    pub fn set_awake(&mut self, awake: Vec<bool>) {
        self.awake = awake;
        self.dirty = true;
    }

    /// Number of awake grains.
    pub fn awake_count(&self) -> usize {
        if self.dirty {
            self.awake.iter().filter(|&&a| a).count()
        } else {
            self.awake_list.len()
        }
    }

    /// Rebuild the work lists if who is awake changed wholesale.
    pub fn refresh(&mut self, adjacency: &Adjacency, contacts: &ContactList) {
        if !self.dirty {
            return;
        }
        for &b in &self.summed_list {
            self.summed[b as usize] = false;
        }
        self.summed.resize(self.awake.len(), false);
        self.quiet.resize(self.awake.len(), false);
        self.pair_listed.clear();
        self.pair_listed.resize(contacts.pairs.len(), false);
        self.awake_list.clear();
        self.summed_list.clear();
        self.pair_list.clear();
        self.wall_list.clear();
        for b in 0..self.awake.len() {
            if self.awake[b] {
                self.list_awake(b, adjacency, contacts);
            }
        }
        self.pair_list.sort_unstable();
        self.summed_list.sort_unstable();
        self.dirty = false;
    }

    /// Add awake grain `b`'s work to the lists.
    fn list_awake(&mut self, b: usize, adjacency: &Adjacency, contacts: &ContactList) {
        self.awake_list.push(b as u32);
        if !self.summed[b] {
            self.summed[b] = true;
            self.summed_list.push(b as u32);
        }
        for &entry in adjacency.pairs_of(b) {
            let (p, second) = pair_entry(entry);
            if !self.pair_listed[p] {
                self.pair_listed[p] = true;
                self.pair_list.push(p as u32);
            }
            let (i, j) = contacts.pairs[p];
            let partner = if second { i } else { j } as usize;
            if !self.summed[partner] {
                self.summed[partner] = true;
                self.summed_list.push(partner as u32);
            }
        }
        self.wall_list.extend_from_slice(adjacency.walls_of(b));
    }

    /// Wake sleeping grain `b` now: it is integrated from this step's
    /// second half kick on.
    pub fn wake(&mut self, b: usize, adjacency: &Adjacency, contacts: &ContactList) {
        debug_assert!(!self.awake[b] && !self.dirty);
        self.awake[b] = true;
        self.quiet[b] = false;
        self.list_awake(b, adjacency, contacts);
    }

    /// Put to sleep every awake grain that the last step left exactly as it
    /// was, that is not near the intruder and whose contacts kept their
    /// history (only the first two with a spin threshold). Returns the grains
    /// that fell asleep; the lists are rebuilt at the next refresh.
    pub fn sleep_quiet_grains(
        &mut self,
        adjacency: &Adjacency,
        contacts: &ContactList,
        thresholds: &SleepThresholds,
    ) -> Vec<usize> {
        if !self.enabled {
            return Vec::new();
        }
        let may_sleep = |b: usize| {
            self.quiet[b]
                && adjacency.intruder_contact_of(b).is_none()
                && (thresholds.spin > 0.0
                    || (adjacency
                        .pairs_of(b)
                        .iter()
                        .all(|&e| !contacts.pair_moved[pair_entry(e).0])
                        && adjacency
                            .walls_of(b)
                            .iter()
                            .all(|&w| !contacts.wall_moved[w as usize])))
        };
        let sleepers: Vec<usize> = self
            .awake_list
            .iter()
            .map(|&b| b as usize)
            .filter(|&b| may_sleep(b))
            .collect();
        let staying = self.awake_list.len() - sleepers.len();
        if staying as f64 > self.crowding.1 * self.awake.len() as f64 {
            return Vec::new();
        }
        for &b in &sleepers {
            self.awake[b] = false;
        }
        if !sleepers.is_empty() {
            self.dirty = true;
        }
        sleepers
    }
}
