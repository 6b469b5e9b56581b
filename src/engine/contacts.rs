//! The persistent contact lists: every candidate pair with its tangential
//! history δ_t, carried across neighbor-list rebuilds by matching the pair's
//! grain ids. Lists are kept sorted, so the order of force evaluation, and
//! with it every result, is fixed.

use super::forces::ContactRecord;
use super::neighbors::Candidates;

/// Candidate contacts and their tangential displacement δ_t [m] (0 while apart).
#[derive(Debug, Clone, Default, PartialEq)]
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
    /// What each grain pair exerted at its last evaluation.
    pub pair_records: Vec<ContactRecord>,
    /// Whether δ_t of each grain pair changed at its last evaluation.
    pub pair_moved: Vec<bool>,
    /// What each grain–wall contact exerted at its last evaluation.
    pub wall_records: Vec<ContactRecord>,
    /// Whether δ_t of each grain–wall contact changed at its last evaluation.
    pub wall_moved: Vec<bool>,
    /// What each grain–intruder contact exerted at its last evaluation.
    pub intruder_records: Vec<ContactRecord>,
}

/// Carry the history of `old` keys over to `new` keys (both sorted): a key
/// found in both keeps its δ_t, a new key starts at 0. A key that left the
/// candidates was apart by more than the skin, so its history was 0 anyway.
fn carry_over<K: Ord + Copy>(old: &[K], old_history: &[f64], new: &[K]) -> Vec<f64> {
    let mut history = Vec::with_capacity(new.len());
    let mut k = 0;
    for key in new {
        while k < old.len() && old[k] < *key {
            k += 1;
        }
        history.push(if k < old.len() && old[k] == *key {
            old_history[k]
        } else {
            0.0
        });
    }
    history
}

impl ContactList {
    /// Replace the lists by `fresh` candidates, keeping the history of pairs in both.
    pub fn rebuild(&mut self, fresh: &Candidates) {
        self.pair_history = carry_over(&self.pairs, &self.pair_history, &fresh.pairs);
        self.pairs.clone_from(&fresh.pairs);
        self.wall_history = carry_over(&self.walls, &self.wall_history, &fresh.walls);
        self.walls.clone_from(&fresh.walls);
        self.intruder_history = carry_over(&self.intruder, &self.intruder_history, &fresh.intruder);
        self.intruder.clone_from(&fresh.intruder);
        self.reset_records();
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
}
