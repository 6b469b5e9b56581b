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

use super::contacts::{pair_entry, Adjacency, ContactList, GrainForce};
use serde::{Deserialize, Serialize};

/// Steps between two searches for grains that may sleep. Sleeping later
/// than possible is always exact; searching less often keeps the lists of
/// awake work from being rebuilt at every step. A search every 200 steps
/// made a two-thread paper step about 1.5 % cheaper (a search's step runs
/// on one thread), but on a small box at 20 mm/s no grain slept in 12 000
/// steps, where one every 50 steps saved about 1 % of the grain-steps: a
/// sparser search misses the moments when enough grains are quiet
/// (`reports/throughput/README.md`).
pub const SLEEP_CHECK_STEPS: u64 = 50;

/// On a paper job the awake grains' lists cost about 2.5 times what the
/// plain loops cost per grain: the awake grains there are mostly held by
/// the plate, and their lists carry the pairs with sleeping neighbours, the
/// records those sum and a scalar kick each. Measured on 100 000 steps of
/// the 2.7 mm/s job resumed at 87.9 mm with 47 % of the grains awake
/// (`campaigns/paper-one-job.json`, one core): 15.0 s on the lists against
/// 13.1 s with everyone woken (0.2 s of each is the start and the
/// checkpoint), or 40 ns per awake grain and step against 16.3 ns per
/// grain and step; so the lists pay below about 40 % awake. With more than
/// this fraction awake, everyone is woken, and grains fall asleep again
/// only when at most [`SLEEP_BELOW`] of them would stay awake. Both are
/// exact: a matter of speed only.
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

/// Who the awake grains are, at one step: what the plate does with them
/// and where they lie along the travel. It tells a run whose awake set
/// grows because grains keep sliding from one where held grains keep
/// spinning (the plate brakes no spin under `plate_torque = off`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct AwakeCensus {
    /// Awake grains the plate let slide at the last kick.
    pub sliding: usize,
    /// Awake grains the plate held at rest, spinning (ω ≠ 0).
    pub held_spinning: usize,
    /// Awake grains held at rest and not spinning.
    pub held_still: usize,
    /// Median rim speed |ω| r of the held spinning grains [m/s] (0 if none).
    pub held_rim_speed_median: f64,
    /// The 5th and 95th percentiles of x − x_intruder over the awake
    /// grains [m] (0 if none): how far behind and ahead of the intruder the
    /// awake region reaches.
    pub reach: (f64, f64),
}

impl AwakeCensus {
    /// The census of the grains flagged `awake`, from their spin `omega`
    /// [rad/s], radius [m], x [m], whether the plate `held` them, and the
    /// intruder's x [m].
    pub fn of(
        awake: &[bool],
        (omega, radius, x, held): (&[f64], &[f64], &[f64], &[bool]),
        intruder_x: f64,
    ) -> AwakeCensus {
        let mut census = AwakeCensus::default();
        let mut rim = Vec::new();
        let mut offsets = Vec::new();
        for b in (0..awake.len()).filter(|&b| awake[b]) {
            offsets.push(x[b] - intruder_x);
            if !held[b] {
                census.sliding += 1;
            } else if omega[b] != 0.0 {
                census.held_spinning += 1;
                rim.push(omega[b].abs() * radius[b]);
            } else {
                census.held_still += 1;
            }
        }
        // Nearest rank of the sorted list: an entry, no interpolation.
        let quantile = |v: &[f64], q: f64| {
            if v.is_empty() {
                return 0.0;
            }
            v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
        };
        rim.sort_by(f64::total_cmp);
        offsets.sort_by(f64::total_cmp);
        census.held_rim_speed_median = quantile(&rim, 0.5);
        census.reach = (quantile(&offsets, 0.05), quantile(&offsets, 0.95));
        census
    }
}

/// Which grains are integrated, and the work lists that follow from that.
/// Who is awake and the grain-steps integrated are part of the run's exact
/// state; the work lists are rebuilt from them (after a restore too: they
/// are not serialised, and a restored set starts with stale lists).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ActiveSet {
    /// Whether each grain is integrated.
    pub awake: Vec<bool>,
    /// Grain-steps integrated so far.
    pub integrated: u64,
    /// The awake grains.
    #[serde(skip)]
    pub awake_list: Vec<u32>,
    /// Whether each grain sums its force this step: awake grains and their
    /// contact partners.
    #[serde(skip)]
    summed: Vec<bool>,
    /// The grains that sum their force.
    #[serde(skip)]
    pub summed_list: Vec<u32>,
    /// The grains of `summed_list` that slept when they were listed, in
    /// its order, and any grain a wake listed (see [`ActiveSet::wake`]):
    /// the only ones whose sums are compared after the awake grains' pass
    /// (`World::sum_sleeping`, which skips those awake now).
    #[serde(skip)]
    pub sleeping_summed: Vec<u32>,
    #[serde(skip)]
    pair_listed: Vec<bool>,
    /// The grain pairs with an awake grain: the pairs evaluated.
    #[serde(skip)]
    pub pair_list: Vec<u32>,
    /// The pairs of `pair_list` listed from an awake grain whose partner
    /// slept then: the pairs whose records a sleeping grain may sum between
    /// two sleep checks (those of two awake grains are read at no time but
    /// a sleep check's). Sorted like `pair_list`; a partner woken since
    /// leaves its pairs here, whose records are then cleared at each step
    /// and read by no one.
    #[serde(skip)]
    pub boundary_list: Vec<u32>,
    /// The wall contacts of awake grains.
    #[serde(skip)]
    pub wall_list: Vec<u32>,
    /// Whether the step under way left each awake grain exactly as it was
    /// (written afresh by the first half kick of every step that ends with
    /// a sleep check, so nothing of it carries over to the next step).
    #[serde(skip)]
    pub quiet: Vec<bool>,
    /// Set when grains woke since `pair_list` was last sorted.
    #[serde(skip)]
    pairs_unsorted: bool,
    /// Awake grains that the last half kick on the lists (on one thread or
    /// split) left sliding (not held by the plate); 0 until such a kick
    /// counted them. Kicks on the plain path leave it as it was (it only
    /// picks a path).
    #[serde(skip)]
    pub sliding: usize,
    /// Set when the work lists must be rebuilt from `awake`.
    #[serde(skip, default = "stale")]
    dirty: bool,
}

/// A deserialised active set has no work lists yet.
fn stale() -> bool {
    true
}

/// The share of the grains that must be awake and sliding for the half
/// kicks and the drift to mask out the sleeping grains of a loop over every
/// grain (see [`ActiveSet::awake_masks_pay`]). The plain loops' kick costs
/// about a quarter of the scalar kick of a listed grain that slides (1.4
/// against 6.1 ns per grain, `bench`'s paper-moving and paper-lists rows,
/// every grain sliding, on an AMD Zen 5, before the lists took the masks);
/// a held grain's scalar kick is cheap, and with mostly held grains awake
/// (a paper job at 70 to 80 mm of travel) the masked kick was the slower
/// (a profile of the running job: 31 % of its time in the kick against 18 %).
pub const MASKS_FROM: f64 = 0.25;

/// When the active set wakes everyone and when it lets grains sleep: the
/// fractions of awake grains above which everyone is woken, and below which
/// grains may fall asleep ([`WAKE_ALL_ABOVE`], [`SLEEP_BELOW`]). A matter
/// of speed only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crowding {
    /// See [`WAKE_ALL_ABOVE`].
    pub wake_all_above: f64,
    /// See [`SLEEP_BELOW`].
    pub sleep_below: f64,
}

impl Default for Crowding {
    fn default() -> Self {
        Crowding {
            wake_all_above: WAKE_ALL_ABOVE,
            sleep_below: SLEEP_BELOW,
        }
    }
}

impl ActiveSet {
    /// `n` grains, all awake.
    pub fn new(n: usize) -> ActiveSet {
        let mut a = ActiveSet {
            summed: vec![false; n],
            quiet: vec![false; n],
            ..ActiveSet::default()
        };
        a.wake_all(n);
        a
    }

    /// Wake everyone if more than `wake_all_above` of the grains are awake;
    /// returns whether it did.
    pub fn wake_all_if_crowded(&mut self, wake_all_above: f64) -> bool {
        let n = self.awake.len();
        let crowded = !self.dirty
            && self.awake_list.len() < n
            && self.awake_list.len() as f64 > wake_all_above * n as f64;
        if crowded {
            self.wake_all(n);
        }
        crowded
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

    /// Whether a half kick and drift of the awake grains should run the
    /// plain loops over every grain with the sleeping ones masked out, rather
    /// than grain by grain down the awake list: when the lists agree with
    /// `awake` and the last half kick left at least [`MASKS_FROM`] of the
    /// grains awake and sliding. A matter of speed only: both give the same bits.
    pub fn awake_masks_pay(&self) -> bool {
        !self.dirty && self.sliding as f64 >= MASKS_FROM * self.awake.len() as f64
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
        self.clear_lists(contacts);
        if self.awake.iter().all(|&a| a) {
            self.list_every_grain(contacts);
        } else {
            self.list_each_awake(adjacency, contacts);
        }
        self.pairs_unsorted = false;
        self.dirty = false;
    }

    /// Empty work lists for `contacts`, no grain summed, no pair listed.
    fn clear_lists(&mut self, contacts: &ContactList) {
        for &b in &self.summed_list {
            self.summed[b as usize] = false;
        }
        self.summed.resize(self.awake.len(), false);
        self.quiet.resize(self.awake.len(), false);
        self.pair_listed.clear();
        self.pair_listed.resize(contacts.pairs.len(), false);
        self.awake_list.clear();
        self.summed_list.clear();
        self.sleeping_summed.clear();
        self.pair_list.clear();
        self.boundary_list.clear();
        self.wall_list.clear();
    }

    /// The work lists when every grain is awake: every grain, pair and wall
    /// contact, in list order. What [`ActiveSet::list_each_awake`] gives
    /// then, without its walk and sorts (the lists are remade at every cut
    /// of the pair list, and late in a run every grain is awake).
    fn list_every_grain(&mut self, contacts: &ContactList) {
        let n = self.awake.len() as u32;
        self.awake_list.extend(0..n);
        self.summed.fill(true);
        self.summed_list.extend(0..n);
        self.pair_listed.fill(true);
        self.pair_list.extend(0..contacts.pairs.len() as u32);
        self.wall_list.extend(0..contacts.walls.len() as u32);
    }

    /// The work lists from each awake grain's contacts.
    fn list_each_awake(&mut self, adjacency: &Adjacency, contacts: &ContactList) {
        for b in 0..self.awake.len() {
            if self.awake[b] {
                self.list_awake(b, adjacency, contacts);
            }
        }
        self.pair_list.sort_unstable();
        self.boundary_list.sort_unstable();
        self.summed_list.sort_unstable();
        let awake = &self.awake;
        let sleeping = self.summed_list.iter().filter(|&&b| !awake[b as usize]);
        self.sleeping_summed.extend(sleeping);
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
            let (i, j) = contacts.pairs[p];
            let partner = if second { i } else { j } as usize;
            if !self.pair_listed[p] {
                self.pair_listed[p] = true;
                self.pair_list.push(p as u32);
                if !self.awake[partner] {
                    self.boundary_list.push(p as u32);
                }
            }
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
        let summed = self.summed_list.len();
        self.list_awake(b, adjacency, contacts);
        // What the wake newly summed: partners not summed before, so
        // asleep (an awake grain is always summed), and `b` itself if it
        // was not summed (awake now: skipped where the list is read).
        let (summed_list, sleeping) = (&self.summed_list, &mut self.sleeping_summed);
        sleeping.extend_from_slice(&summed_list[summed..]);
        self.pairs_unsorted = true;
    }

    /// Sort the pairs of grains woken since the last refresh into
    /// `pair_list` (and `boundary_list`), so that it is in list order again.
    /// Each wake appended a sorted run, and the stable sort merges runs in
    /// linear time.
    pub fn sort_pair_list(&mut self) {
        if self.pairs_unsorted {
            self.pair_list.sort();
            self.boundary_list.sort();
            self.pairs_unsorted = false;
        }
    }

    /// Put to sleep every awake grain that the last step left exactly as it
    /// was, that is not near the intruder and whose contacts kept their
    /// history (only the first two with a spin threshold), unless more than
    /// `sleep_below` of the grains would stay awake. Returns the grains that
    /// fell asleep, or `None` if too many would have stayed awake; the lists
    /// are rebuilt at the next refresh.
    pub fn sleep_quiet_grains(
        &mut self,
        adjacency: &Adjacency,
        contacts: &ContactList,
        thresholds: &SleepThresholds,
        sleep_below: f64,
    ) -> Option<Vec<usize>> {
        // Only quiet grains may sleep: if too many of the others would stay
        // awake whatever their contacts, the walk below would find so too.
        let quiet = self
            .awake_list
            .iter()
            .filter(|&&b| self.quiet[b as usize])
            .count();
        if (self.awake_list.len() - quiet) as f64 > sleep_below * self.awake.len() as f64 {
            return None;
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
        if staying as f64 > sleep_below * self.awake.len() as f64 {
            return None;
        }
        for &b in &sleepers {
            self.awake[b] = false;
        }
        if !sleepers.is_empty() {
            self.dirty = true;
        }
        Some(sleepers)
    }
}

#[cfg(test)]
mod tests {
    use super::{ActiveSet, AwakeCensus};
    use crate::engine::contacts::{Adjacency, ContactList};

    #[test]
    fn the_lists_of_every_grain_are_those_of_the_walk_over_each() {
        // Grain 4 has no contact, grain 0 two walls.
        let mut contacts = ContactList {
            pairs: vec![(0, 1), (0, 3), (1, 2), (2, 3), (3, 5)],
            pair_history: vec![0.0; 5],
            walls: vec![(0, 0), (0, 2), (2, 1), (5, 3)],
            wall_history: vec![0.0; 4],
            intruder: vec![1],
            intruder_history: vec![0.0],
            ..ContactList::default()
        };
        contacts.reset_records();
        let adjacency = Adjacency::build(6, &contacts);
        let lists = |every: bool| {
            let mut a = ActiveSet::new(6);
            a.clear_lists(&contacts);
            if every {
                a.list_every_grain(&contacts);
            } else {
                a.list_each_awake(&adjacency, &contacts);
            }
            (
                a.awake_list,
                (a.summed, a.summed_list),
                (a.pair_listed, a.pair_list, a.boundary_list),
                a.wall_list,
            )
        };
        assert_eq!(lists(true), lists(false));
        assert_eq!(lists(true).2 .1, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn quiet_grains_sleep_only_when_few_enough_would_stay_awake() {
        // Ten grains, all awake; a chain 0-1-2 whose pair 1-2 moved, so
        // that grains 1 and 2 are quiet and yet may not sleep.
        let mut contacts = ContactList {
            pairs: vec![(0, 1), (1, 2)],
            pair_history: vec![0.0; 2],
            ..ContactList::default()
        };
        contacts.reset_records();
        contacts.pair_moved = vec![false, true];
        let adjacency = Adjacency::build(10, &contacts);
        let exact = super::SleepThresholds {
            spin: 0.0,
            wake_force: 0.0,
        };
        let check = |quiet: &[usize]| {
            let mut a = ActiveSet::new(10);
            a.refresh(&adjacency, &contacts);
            for &b in quiet {
                a.quiet[b] = true;
            }
            a.sleep_quiet_grains(&adjacency, &contacts, &exact, 0.3)
        };
        // Seven quiet grains that may sleep leave three awake: at the limit.
        assert_eq!(
            check(&[0, 3, 4, 5, 6, 7, 8]),
            Some(vec![0, 3, 4, 5, 6, 7, 8])
        );
        // Six leave four: none sleeps.
        assert_eq!(check(&[0, 3, 4, 5, 6, 7]), None);
        // Eight quiet, but 1 and 2 touch through a moved pair: six may
        // sleep, four would stay, none sleeps.
        assert_eq!(check(&[1, 2, 3, 4, 5, 6, 7, 8]), None);
        // Nine quiet, 1 and 2 among them: seven sleep.
        assert_eq!(
            check(&[0, 1, 2, 3, 4, 5, 6, 7, 8]),
            Some(vec![0, 3, 4, 5, 6, 7, 8])
        );
    }

    #[test]
    fn the_sleeping_summed_grains_are_the_summed_list_s_sleepers_in_its_order() {
        // A chain 0-1-2-3-4-5 and a pair 6-7: grains 2 and 6 awake.
        let mut contacts = ContactList {
            pairs: vec![(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (6, 7)],
            pair_history: vec![0.0; 6],
            ..ContactList::default()
        };
        contacts.reset_records();
        let adjacency = Adjacency::build(8, &contacts);
        let mut a = ActiveSet::new(8);
        a.awake = vec![false, false, true, false, false, false, true, false];
        a.dirty = true;
        a.refresh(&adjacency, &contacts);
        let sleepers = |a: &ActiveSet| -> Vec<u32> {
            let summed = a.summed_list.iter().copied();
            summed.filter(|&b| !a.awake[b as usize]).collect()
        };
        assert_eq!(a.summed_list, vec![1, 2, 3, 6, 7]);
        assert_eq!(a.sleeping_summed, vec![1, 3, 7]);
        // Waking grain 3 sums its partner 4; the summed list grows at its
        // end, and so does the list of its sleepers.
        a.wake(3, &adjacency, &contacts);
        assert_eq!(a.summed_list, vec![1, 2, 3, 6, 7, 4]);
        assert_eq!(a.sleeping_summed, vec![1, 3, 7, 4]);
        let still_asleep: Vec<u32> = a
            .sleeping_summed
            .iter()
            .copied()
            .filter(|&b| !a.awake[b as usize])
            .collect();
        assert_eq!(still_asleep, sleepers(&a));
        // Every grain awake: no sleepers.
        a.wake_all(8);
        a.refresh(&adjacency, &contacts);
        assert!(a.sleeping_summed.is_empty());
    }

    #[test]
    fn the_census_counts_only_awake_grains_by_what_the_plate_does() {
        // Grains: 0 asleep (held, spinning: not counted), 1 sliding,
        // 2 and 3 held and spinning, 4 held still.
        let awake = [false, true, true, true, true];
        let omega = [5.0, 1.0, -2.0, 4.0, 0.0];
        let radius = [2e-3, 2e-3, 2e-3, 2.5e-3, 2e-3];
        let x = [0.5, 0.10, 0.00, 0.03, 0.25];
        let held = [true, false, true, true, true];
        let c = AwakeCensus::of(&awake, (&omega, &radius, &x, &held), 0.05);
        assert_eq!((c.sliding, c.held_spinning, c.held_still), (1, 2, 1));
        // Rim speeds 4e-3 and 1e-2 m/s: the nearest-rank median is the lower.
        assert_eq!(c.held_rim_speed_median, 4e-3);
        // Offsets −0.05, −0.02, 0.05, 0.20 m: nearest ranks 1 and 4.
        assert_eq!(c.reach, (0.0 - 0.05, 0.25 - 0.05));
        let none = AwakeCensus::of(&[false; 5], (&omega, &radius, &x, &held), 0.05);
        assert_eq!(none, AwakeCensus::default());
    }
}
