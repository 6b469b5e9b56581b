//! The persistent contact lists: the grain pairs a step screens (the short
//! list cut from the neighbor build's candidates, `neighbors::InnerList`),
//! every wall and intruder candidate, each with its tangential history δ_t,
//! carried across rebuilds and cuts by matching the pair's grain ids.
//! Lists are kept sorted, so the order of force evaluation, and with it
//! every result, is fixed. Also what a contact exerted (its record) and,
//! per grain, the contacts it takes part in (the adjacency). A leaf: the
//! force, active-set and stability code build on it.

use super::neighbors::Candidates;
use serde::{Deserialize, Serialize};

/// The contacts a step screens and their tangential displacement δ_t [m]
/// (0 while apart).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactList {
    /// Grain pairs (i < j), sorted.
    pub pairs: Vec<(u32, u32)>,
    /// δ_t of each grain pair [m].
    pub pair_history: Vec<f64>,
    /// (grain, wall) pairs, sorted.
    pub walls: Vec<(u32, u8)>,
    /// δ_t of each grain–wall pair [m].
    pub wall_history: Vec<f64>,
    /// Grains near the intruder, sorted.
    pub intruder: Vec<u32>,
    /// δ_t of each grain–intruder pair [m].
    pub intruder_history: Vec<f64>,
    /// What each grain pair exerted at its last evaluation, where a step
    /// reads it (see [`ContactList::clear_unread`] for where none does).
    pub pair_records: Vec<ContactRecord>,
    /// Whether δ_t of each grain pair changed at its last evaluation (read
    /// only by a sleep check, of the pairs its step evaluated).
    pub pair_moved: Vec<bool>,
    /// What each grain–wall contact exerted at its last evaluation.
    pub wall_records: Vec<ContactRecord>,
    /// Whether δ_t of each grain–wall contact changed at its last evaluation.
    pub wall_moved: Vec<bool>,
    /// What each grain–intruder contact exerted at its last evaluation.
    pub intruder_records: Vec<ContactRecord>,
}

/// What one contact exerts, as the grains sum it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactRecord {
    /// Force x on the first body of the contact [N] (the second gets −fx).
    pub fx: f64,
    /// Force y on the first body [N].
    pub fy: f64,
    /// (r_i − δ/2) F_t: subtracted from the first grain's torque [N m].
    pub arm_i: f64,
    /// (r_j − δ/2) F_t: subtracted from the second grain's torque [N m].
    pub arm_j: f64,
    /// Dimensionless overlap x = δ / (2 R_c) (0 while apart).
    pub x: f64,
}

impl ContactRecord {
    /// Whether every field is +0.0 (the record of a pair apart).
    pub fn is_zero(&self) -> bool {
        [self.fx, self.fy, self.arm_i, self.arm_j, self.x]
            .iter()
            .all(|v| v.to_bits() == 0)
    }
}

/// Force sums of one grain [N, N, N m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrainForce {
    /// Net force x [N].
    pub fx: f64,
    /// Net force y [N].
    pub fy: f64,
    /// Net torque [N m].
    pub torque: f64,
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
    /// Per grain, the first grain of the first pair it takes part in, in
    /// list order (the grain itself when it has no pair, or is the first
    /// grain of its first pair): no pair of a lower first grain than this
    /// adds to the grain's force.
    first_pair_grain: Vec<u32>,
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
        let first_pair_grain = (0..n)
            .map(|b| {
                let entries = &pair_items[pair_start[b] as usize..pair_start[b + 1] as usize];
                entries
                    .first()
                    .map_or(b as u32, |&e| contacts.pairs[pair_entry(e).0].0)
            })
            .collect();
        Adjacency {
            pair_start,
            pair_items,
            wall_start,
            wall_items,
            intruder_slot,
            first_pair_grain,
        }
    }

    /// Per grain, the first grain of the first pair it takes part in (see
    /// the field).
    pub fn first_pair_grains(&self) -> &[u32] {
        &self.first_pair_grain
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

/// For each of the sorted `new` keys, the index of the same key among the
/// sorted `old` keys, if it is there.
pub(crate) fn matches<K: Ord + Copy>(old: &[K], new: &[K]) -> Vec<Option<usize>> {
    let mut found = Vec::with_capacity(new.len());
    let mut k = 0;
    for key in new {
        while k < old.len() && old[k] < *key {
            k += 1;
        }
        found.push((k < old.len() && old[k] == *key).then_some(k));
    }
    found
}

/// The values of `old` for the keys `matched` found (see [`matches`]), and
/// `absent` for the others.
pub(crate) fn carried<T: Copy>(old: &[T], matched: &[Option<usize>], absent: T) -> Vec<T> {
    matched
        .iter()
        .map(|m| m.map_or(absent, |k| old[k]))
        .collect()
}

/// Carry the history of `old` keys over to `new` keys (both sorted): a key
/// found in both keeps its δ_t, a new key starts at 0. A key that left the
/// candidates was apart by more than the skin, so its history was 0 anyway.
fn carry_over<K: Ord + Copy>(old: &[K], old_history: &[f64], new: &[K]) -> Vec<f64> {
    carried(old_history, &matches(old, new), 0.0)
}

impl ContactList {
    /// Replace the lists by `fresh` ones (the grain pairs of the short list
    /// cut from a build's candidates, its wall and intruder candidates),
    /// keeping the history of contacts in both; every record is reset.
    pub fn rebuild(&mut self, fresh: &Candidates) {
        self.pair_history = carry_over(&self.pairs, &self.pair_history, &fresh.pairs);
        self.pairs.clone_from(&fresh.pairs);
        self.wall_history = carry_over(&self.walls, &self.wall_history, &fresh.walls);
        self.walls.clone_from(&fresh.walls);
        self.intruder_history = carry_over(&self.intruder, &self.intruder_history, &fresh.intruder);
        self.intruder.clone_from(&fresh.intruder);
        self.reset_records();
    }

    /// Clear what no step reads before it is written again: the records of
    /// contacts whose grains are all `awake` (only a sleeping grain sums
    /// records from one step to the next; a sleep check evaluates every
    /// contact of the grains it may put to sleep) and every moved flag
    /// (read only by a sleep check, of the contacts that step evaluated).
    /// What those held depends on which paths the steps took (between
    /// sleep checks one thread keeps fewer records than several), so a
    /// snapshot holds them cleared: its bytes depend on the run alone.
    pub fn clear_unread(&mut self, awake: &[bool]) {
        for (r, &(i, j)) in self.pair_records.iter_mut().zip(&self.pairs) {
            if awake[i as usize] && awake[j as usize] {
                *r = ContactRecord::default();
            }
        }
        for (r, &(i, _)) in self.wall_records.iter_mut().zip(&self.walls) {
            if awake[i as usize] {
                *r = ContactRecord::default();
            }
        }
        self.pair_moved.fill(false);
        self.wall_moved.fill(false);
    }

    /// Whether grain pair `p` is as a pair apart since its last evaluation
    /// leaves it: δ_t and its record all zero bits. Such a pair adds
    /// nothing to any sum, and evaluated apart again it stays so. (On the
    /// plain path the records of pairs of two awake grains are written only
    /// at sleep checks: a stale record keeps a pair listed a little longer,
    /// which costs time, not bits.)
    pub fn pair_is_inert(&self, p: usize) -> bool {
        self.pair_history[p].to_bits() == 0 && self.pair_records[p].is_zero()
    }

    /// Replace the grain pairs by `pairs` (sorted): a pair in both keeps
    /// its δ_t, record and moved flag; a new pair starts inert (δ_t and
    /// record zero, not moved), as a pair apart since it was last listed
    /// is. Returns, for each new pair, its index among the old ones.
    pub fn carry_pairs(&mut self, pairs: Vec<(u32, u32)>) -> Vec<Option<usize>> {
        let matched = matches(&self.pairs, &pairs);
        self.pair_history = carried(&self.pair_history, &matched, 0.0);
        self.pair_records = carried(&self.pair_records, &matched, ContactRecord::default());
        self.pair_moved = carried(&self.pair_moved, &matched, false);
        self.pairs = pairs;
        matched
    }

    /// Forget what the contacts exerted: every record must be evaluated again.
    pub fn reset_records(&mut self) {
        self.pair_records.clear();
        self.pair_records
            .resize(self.pairs.len(), ContactRecord::default());
        self.pair_moved.clear();
        self.pair_moved.resize(self.pairs.len(), true);
        self.wall_records.clear();
        self.wall_records
            .resize(self.walls.len(), ContactRecord::default());
        self.wall_moved.clear();
        self.wall_moved.resize(self.walls.len(), true);
        self.intruder_records.clear();
        self.intruder_records
            .resize(self.intruder.len(), ContactRecord::default());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_follows_the_pair() {
        let old = [(0u32, 1u32), (0, 3), (2, 5)];
        let hist = [0.1, 0.2, 0.3];
        let new = [(0u32, 2u32), (0, 3), (1, 4), (2, 5)];
        assert_eq!(carry_over(&old, &hist, &new), vec![0.0, 0.2, 0.0, 0.3]);
    }

    #[test]
    fn only_records_a_sleeping_grain_sums_are_kept_when_cleared() {
        let record = ContactRecord {
            fx: 1.0,
            fy: 2.0,
            arm_i: 3.0,
            arm_j: 4.0,
            x: 0.1,
        };
        let mut c = ContactList {
            pairs: vec![(0, 1), (0, 2), (1, 2), (2, 3)],
            pair_history: vec![0.5; 4],
            walls: vec![(0, 1), (2, 0), (3, 2)],
            wall_history: vec![0.25; 3],
            ..ContactList::default()
        };
        c.reset_records();
        c.pair_records.fill(record);
        c.wall_records.fill(record);
        // Grain 2 sleeps.
        c.clear_unread(&[true, true, false, true]);
        let zero = ContactRecord::default();
        assert_eq!(c.pair_records, [zero, record, record, record]);
        assert_eq!(c.wall_records, [zero, record, zero]);
        assert!(c.pair_moved.iter().chain(&c.wall_moved).all(|&m| !m));
        // The history is the run's and stays.
        assert_eq!(
            (c.pair_history, c.wall_history),
            (vec![0.5; 4], vec![0.25; 3])
        );
    }
}
