//! One job on several threads: persistent workers that live for one call
//! of `World::advance`, and a step cut into three stages (kick and drift,
//! contacts and force sums, kick), each split into parts, with the workers
//! meeting at a barrier before and after each. No pool is woken per stage.
//! When every grain is awake the parts are ranges of grains; while some
//! sleep, they are ranges of the awake grains' lists (the `Listed` stages),
//! and what touches the few wall and intruder contacts or the sleeping
//! grains runs on the leader between the stages.
//!
//! The result is bitwise that of one thread: each grain adds its contacts
//! in the order of the contact lists (grain pairs, walls, the intruder),
//! the same additions as the one-thread pass of [`super::forces`] (see
//! [`forces_in_order`] for how the parts keep that order). Reductions (the
//! largest displacement, the largest overlap, the lowest escaped grain) are
//! combined range by range in list order, which gives what one pass gives.

use super::basal::BasalFriction;
use super::contacts::ContactRecord;
use super::forces::{note_overlap as note, touching_listed, touching_pairs, wall_record};
use super::forces::{GrainView, SCREEN_CHUNK};
use super::integrator::{close_and_predict, drift_arrays, drift_masked_arrays, kick_arrays};
use super::integrator::{kick_grain, kick_masked};
use super::integrator::{KickArgs, KickArrays};
use super::lanes::touching_records;
use super::neighbors::{largest_squared_move, largest_squared_move_flagged};
use super::tables::ContactTables;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// A barrier for a fixed number of threads that spins briefly and then
/// yields (the stages last tens of microseconds to a millisecond). It
/// breaks when a party panics (see [`BreakOnUnwind`]): then every wait,
/// at it or for a part's turn, panics too, instead of waiting for ever.
struct SpinBarrier {
    parties: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
    broken: AtomicBool,
}

/// Breaks the crew's barrier if the thread holding it unwinds from a panic.
pub(super) struct BreakOnUnwind<'a>(&'a AtomicBool);

impl Drop for BreakOnUnwind<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Release);
        }
    }
}

impl SpinBarrier {
    fn new(parties: usize) -> SpinBarrier {
        SpinBarrier {
            parties,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            broken: AtomicBool::new(false),
        }
    }

    /// Wait until every party arrived; what each wrote before is then seen
    /// by all.
    fn wait(&self) {
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.parties {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation
                .store(generation.wrapping_add(1), Ordering::Release);
            return;
        }
        self.spin_until(|| self.generation.load(Ordering::Acquire) != generation);
    }

    /// Spin briefly until `done`, then yield between looks (the waits last
    /// microseconds on free cores, and must give a busy core away); panic
    /// if the barrier broke.
    fn spin_until(&self, done: impl Fn() -> bool) {
        let mut spins = 0u32;
        while !done() {
            if self.broken.load(Ordering::Acquire) {
                panic!("another part of the split step panicked");
            }
            if spins < 1 << 8 {
                std::hint::spin_loop();
                spins += 1;
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// How a step is split: over ranges of every grain, or while some grains
/// sleep, of the awake grains' lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SplitWay {
    Plain,
    Listed,
}

/// The stages whose parts are ranges of grains, or of the awake list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum GrainStage {
    Predict,
    Kick,
    ListedPredict,
    ListedKick,
    MaskedPredict,
    MaskedKick,
}

/// What a stage does.
#[derive(Debug, Clone, Copy)]
pub(super) enum SplitStage {
    /// First half kick of length h [s], drift by dt [s], displacement since
    /// the build; then each part zeroes its grains' forces for the
    /// [`SplitStage::ContactsInOrder`] stage that follows (so after an escape
    /// in this stage the forces are zero, where one thread leaves the last
    /// step's: the state after an instability is not part of any result).
    Predict { h: f64, dt: f64 },
    /// The last step's second half kick of length h [s], then
    /// [`SplitStage::Predict`] (see [`super::integrator::close_and_predict`]).
    ClosePredict { h: f64, dt: f64 },
    /// The contacts' records and the grains' force sums, in list order
    /// (see [`forces_in_order`]), time step dt [s].
    ContactsInOrder { dt: f64 },
    /// Second half kick of length h [s].
    Kick { h: f64 },
    /// Some grains asleep: [`SplitStage::Predict`] for the part's share of
    /// the awake list, without zeroing forces (a build in the step may
    /// wake grains, whose forces must be zeroed too: the leader does it).
    ListedPredict { h: f64, dt: f64 },
    /// The listed grain pairs' records, and the awake grains' sums of
    /// them, in list order (see [`listed_pairs_in_order`]), time step dt [s].
    ListedPairs { dt: f64 },
    /// [`SplitStage::Kick`] for the part's share of the awake list.
    ListedKick { h: f64 },
    /// [`SplitStage::ListedPredict`] by the masked loops over the part's
    /// range of every grain, the sleeping ones left as they were (see
    /// [`super::integrator::kick_masked`]): the same bits, for when many
    /// awake grains slide.
    MaskedPredict { h: f64, dt: f64 },
    /// [`SplitStage::ListedKick`] by the masked loops, as `MaskedPredict`.
    MaskedKick { h: f64 },
}

/// The state a stage works on, as raw parts: each worker writes only the
/// elements of its own range (grains, its share of the awake list, or
/// contacts), except the force sums of [`forces_in_order`] and
/// [`listed_pairs_in_order`]: a part writes at once the sums of grains no
/// lower part adds to (part 0: of every grain it adds to), and the others
/// only in the turn the `pairs_summed` flags give it; the barriers order
/// the stages.
#[derive(Debug, Clone, Copy)]
pub(super) struct Job {
    pub(super) stage: SplitStage,
    pub(super) n: usize,
    pub(super) x: *mut f64,
    pub(super) y: *mut f64,
    pub(super) vx: *mut f64,
    pub(super) vy: *mut f64,
    pub(super) omega: *mut f64,
    pub(super) fx: *mut f64,
    pub(super) fy: *mut f64,
    pub(super) torque: *mut f64,
    pub(super) radius: *const f64,
    pub(super) inverse_mass: *const f64,
    pub(super) inertia: *const f64,
    pub(super) species: *const u8,
    pub(super) held: *mut bool,
    pub(super) quiet: *mut bool,
    pub(super) reference_x: *const f64,
    pub(super) reference_y: *const f64,
    pub(super) pairs: *const (u32, u32),
    /// Per grain, the first grain of its first pair (see
    /// [`super::contacts::Adjacency::first_pair_grains`]).
    pub(super) first_pair_grain: *const u32,
    pub(super) pair_history: *mut f64,
    /// (r_i + r_j)² of each grain pair [m²] (see [`super::forces::pair_reach2`]).
    pub(super) pair_reach2: *const f64,
    pub(super) pair_count: usize,
    pub(super) walls: *const (u32, u8),
    pub(super) wall_history: *mut f64,
    pub(super) wall_count: usize,
    pub(super) intruder: *const u32,
    pub(super) intruder_records: *const ContactRecord,
    pub(super) intruder_count: usize,
    /// Whether each grain is awake.
    pub(super) awake: *const bool,
    /// The awake grains, each once.
    pub(super) awake_list: *const u32,
    pub(super) awake_count: usize,
    /// The grain pairs of awake grains, in list order.
    pub(super) pair_list: *const u32,
    pub(super) pair_list_count: usize,
    /// The listed pairs with a sleeping grain, in list order.
    pub(super) boundary_list: *const u32,
    pub(super) boundary_count: usize,
    /// The grain pairs' records (kept for the sleeping grains' sums).
    pub(super) pair_records: *mut ContactRecord,
    pub(super) tables: *const ContactTables,
    pub(super) basal: [BasalFriction; 2],
    pub(super) spin_basal: [Option<BasalFriction>; 2],
    pub(super) half: f64,
    pub(super) spin: f64,
}

// Safety: a job's pointers are used only between two barriers, while the
// leader does not touch the world, each worker on its own elements or (the
// force sums of `forces_in_order`) on grains no lower part adds to, or in
// its turn.
unsafe impl Send for Job {}

/// What one worker found in its range.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PartOutput {
    /// Lowest grain that left the cell.
    pub(super) escaped: Option<usize>,
    /// Largest squared displacement since the build [m²].
    pub(super) max_move2: f64,
    /// Largest overlap x among the grain pairs and its grain.
    pub(super) pairs_best: (f64, usize),
    /// Largest overlap x among the wall contacts and its grain.
    pub(super) walls_best: (f64, usize),
    /// The part's range of the stage's items: grains in the predict and
    /// kick stages (on the lists: of the awake list), the grain pair list
    /// in the contacts stage (on the lists: of the listed pairs).
    pub(super) range: (usize, usize),
    /// Grains of the part that a half kick on the lists left sliding.
    pub(super) sliding: usize,
    /// Seconds from the start of the stage until the part was done (in the
    /// contacts stage: until it was ready to add the records it kept; part
    /// 0, until it had added all).
    pub(super) ready_seconds: f64,
}

/// A touching grain pair's record, kept by a part of [`forces_in_order`]
/// until its turn to add what it has not added yet.
#[derive(Debug, Clone, Copy)]
pub(super) struct HeldRecord {
    i: u32,
    j: u32,
    record: ContactRecord,
    /// Whether the first grain's share is still to add.
    add_i: bool,
    /// Whether the second grain's share is still to add.
    add_j: bool,
}

/// The workers of one job and what they share.
pub(super) struct Crew {
    pub(super) parts: usize,
    barrier: SpinBarrier,
    /// Per part, whether it has added its grain pairs' records this stage
    /// (see [`forces_in_order`]).
    pairs_summed: Vec<AtomicBool>,
    /// Per part, the records of its touching pairs with a share for a grain
    /// a lower part adds to, in list order, while it waits for its turn to
    /// add those shares (each part locks only its own).
    held: Vec<Mutex<Vec<HeldRecord>>>,
    job: Mutex<Option<Job>>,
    outputs: Vec<Mutex<PartOutput>>,
    /// Per part and one more, the grain at which the part's range of the
    /// grain pairs starts in the contacts stage (the last: the grain
    /// count), or [`UNSET`] before [`Crew::balance`] first set them; the
    /// leader moves them between stages (the barriers order that).
    pair_cuts: Vec<AtomicUsize>,
    /// Per part and one more, the grain at which the part's range starts
    /// in the predict stage, and in the kick stage (as `pair_cuts`): a
    /// half kick costs more for a grain that slides or breaks free of the
    /// plate, and those are where the intruder drives the packing, in one
    /// part's range more than in the other's.
    predict_cuts: Vec<AtomicUsize>,
    kick_cuts: Vec<AtomicUsize>,
    /// As `pair_cuts`, `predict_cuts` and `kick_cuts` for the awake
    /// grains' lists: grains for the listed pairs, positions in the awake
    /// list for the others (given cuts, which name grains, cut the awake
    /// list in the same shares).
    listed_pair_cuts: Vec<AtomicUsize>,
    listed_predict_cuts: Vec<AtomicUsize>,
    listed_kick_cuts: Vec<AtomicUsize>,
    /// As `predict_cuts` and `kick_cuts`, for the masked loops on the lists.
    masked_predict_cuts: Vec<AtomicUsize>,
    masked_kick_cuts: Vec<AtomicUsize>,
    /// Whether the cuts were given, and stay.
    fixed_cuts: bool,
    /// The part that panics in its next stage (for a test of the barrier).
    #[cfg(test)]
    fail_part: Option<usize>,
}

/// A cut of [`Crew::pair_cuts`] not set yet.
const UNSET: usize = usize::MAX;

/// The inner cuts (parts 1 and up), as indices into a stage's `len`
/// items, half way from where the parts of `outs` started to where, if
/// each part's items cost in the next stage what they took in this one
/// (spread evenly over its range), every part would be done at the same
/// time; `None` without a usable time.
fn balanced_cuts(outs: &[PartOutput], len: usize) -> Option<impl Iterator<Item = usize> + '_> {
    let total: f64 = outs.iter().map(|o| o.ready_seconds).sum();
    if !(total > 0.0 && total.is_finite()) {
        return None;
    }
    let parts = outs.len();
    Some((1..parts).map(move |k| {
        // Where the time spent reaches the k-th share.
        let share = total * k as f64 / parts as f64;
        let mut spent = 0.0;
        let mut balanced = len as f64;
        for o in outs {
            let (a, b) = o.range;
            if spent + o.ready_seconds >= share {
                let within = if o.ready_seconds > 0.0 {
                    (share - spent) / o.ready_seconds
                } else {
                    0.0
                };
                balanced = a as f64 + within * (b - a) as f64;
                break;
            }
            spent += o.ready_seconds;
        }
        let now = outs[k].range.0 as f64;
        (now + 0.5 * (balanced - now)).round() as usize
    }))
}

/// Store the inner cuts `inner` (grains) in `slots`, from grain 0 to `n`,
/// kept not decreasing whatever the rounding.
fn store_cuts(slots: &[AtomicUsize], inner: impl Iterator<Item = usize>, n: usize) {
    let mut last = 0;
    slots[0].store(0, Ordering::Relaxed);
    for (slot, grain) in slots[1..slots.len() - 1].iter().zip(inner) {
        last = grain.min(n).max(last);
        slot.store(last, Ordering::Relaxed);
    }
    slots[slots.len() - 1].store(n, Ordering::Relaxed);
}

impl Crew {
    /// A crew of `parts` parts; with `cuts` (`parts` + 1 grains, from 0 to
    /// the grain count, not decreasing) the grains and the pair list are
    /// always cut there instead of where [`Crew::balance`] finds (for tests
    /// of any cut).
    pub(super) fn new(parts: usize, cuts: Option<&[usize]>) -> Crew {
        if let Some(cuts) = cuts {
            assert!(
                cuts.len() == parts + 1 && cuts[0] == 0 && cuts.windows(2).all(|w| w[0] <= w[1]),
                "cuts {cuts:?} for {parts} parts"
            );
        }
        let given = || {
            (0..=parts)
                .map(|k| AtomicUsize::new(cuts.map_or(UNSET, |c| c[k])))
                .collect()
        };
        Crew {
            fixed_cuts: cuts.is_some(),
            parts,
            barrier: SpinBarrier::new(parts),
            pairs_summed: (0..parts).map(|_| AtomicBool::new(false)).collect(),
            held: (0..parts).map(|_| Mutex::new(Vec::new())).collect(),
            job: Mutex::new(None),
            outputs: (0..parts)
                .map(|_| Mutex::new(PartOutput::default()))
                .collect(),
            pair_cuts: given(),
            predict_cuts: given(),
            kick_cuts: given(),
            listed_pair_cuts: given(),
            listed_predict_cuts: given(),
            listed_kick_cuts: given(),
            masked_predict_cuts: given(),
            masked_kick_cuts: given(),
            #[cfg(test)]
            fail_part: None,
        }
    }

    /// What the leader holds while the workers run, so that they do not
    /// wait for ever if it panics.
    pub(super) fn break_on_unwind(&self) -> BreakOnUnwind<'_> {
        BreakOnUnwind(&self.barrier.broken)
    }

    /// The loop of worker `part` (1 and up; the leader is part 0).
    pub(super) fn work(&self, part: usize) {
        let _break = self.break_on_unwind();
        loop {
            self.barrier.wait();
            let Some(job) = *self.job.lock().expect("job slot") else {
                return;
            };
            // Safety: see `Job`; the leader waits at the barrier below.
            let out = unsafe { run_stage(&job, part, self) };
            *self.outputs[part].lock().expect("output slot") = out;
            self.barrier.wait();
        }
    }

    /// Run `job` on every part, the leader doing part 0; the outputs in part order.
    pub(super) fn run(&self, job: Job) -> Vec<PartOutput> {
        *self.job.lock().expect("job slot") = Some(job);
        for flag in &self.pairs_summed {
            flag.store(false, Ordering::Relaxed);
        }
        // The barrier publishes the cleared flags with the job.
        self.barrier.wait();
        // Safety: see `Job`.
        let out = unsafe { run_stage(&job, 0, self) };
        *self.outputs[0].lock().expect("output slot") = out;
        self.barrier.wait();
        self.outputs
            .iter()
            .map(|o| *o.lock().expect("output slot"))
            .collect()
    }

    /// The first grain of part `part`'s range of the grain pairs (part
    /// `parts`: the grain count), of `n` grains.
    fn first_grain(&self, pairs: &[(u32, u32)], n: usize, part: usize) -> usize {
        match self.pair_cuts[part].load(Ordering::Relaxed) {
            UNSET => first_grain_of(pairs, n, part, self.parts),
            grain => grain.min(n),
        }
    }

    /// The range of grains of part `part` in `stage` (predict or kick), of
    /// `n` grains: equal shares until [`Crew::balance_grains`] timed one.
    fn grain_range(&self, stage: GrainStage, n: usize, part: usize) -> (usize, usize) {
        let cuts = self.grain_cuts(stage);
        let at = |k: usize| match cuts[k].load(Ordering::Relaxed) {
            UNSET => n * k / self.parts,
            grain => grain.min(n),
        };
        (at(part), at(part + 1))
    }

    fn grain_cuts(&self, stage: GrainStage) -> &[AtomicUsize] {
        match stage {
            GrainStage::Predict => &self.predict_cuts,
            GrainStage::Kick => &self.kick_cuts,
            GrainStage::ListedPredict => &self.listed_predict_cuts,
            GrainStage::ListedKick => &self.listed_kick_cuts,
            GrainStage::MaskedPredict => &self.masked_predict_cuts,
            GrainStage::MaskedKick => &self.masked_kick_cuts,
        }
    }

    /// The range of the awake list (`len` grains awake of `n`) of part
    /// `part` in `stage` (listed predict or kick): equal shares until
    /// [`Crew::balance_grains`] timed one; always the whole list, as its
    /// length changes from step to step.
    fn list_range(&self, stage: GrainStage, len: usize, n: usize, part: usize) -> (usize, usize) {
        let cuts = self.grain_cuts(stage);
        let at = |k: usize| {
            if k == 0 || k == self.parts {
                return len * k / self.parts;
            }
            match cuts[k].load(Ordering::Relaxed) {
                UNSET => len * k / self.parts,
                // Given cuts name grains: the same shares of the list.
                grain if self.fixed_cuts => len * grain.min(n) / n.max(1),
                position => position.min(len),
            }
        };
        (at(part), at(part + 1))
    }

    /// The first grain of part `part`'s range of the listed grain pairs
    /// `pair_list` (into `pairs`, of `n` grains; part `parts`: the grain
    /// count): equal shares of the list until
    /// [`Crew::balance_listed_pairs`] timed one.
    fn listed_first_grain(
        &self,
        (pairs, pair_list): (&[(u32, u32)], &[u32]),
        n: usize,
        part: usize,
    ) -> usize {
        if part == 0 {
            return 0;
        }
        if part == self.parts {
            return n;
        }
        match self.listed_pair_cuts[part].load(Ordering::Relaxed) {
            UNSET => {
                let cut = pair_list.len() * part / self.parts;
                pair_list
                    .get(cut)
                    .map_or(n, |&p| pairs[p as usize].0 as usize)
            }
            grain => grain.min(n),
        }
    }

    /// [`Crew::balance`] for a stage of the listed pairs `pair_list`
    /// (into `pairs`, of `n` grains).
    pub(super) fn balance_listed_pairs(
        &self,
        (pairs, pair_list): (&[(u32, u32)], &[u32]),
        n: usize,
        outs: &[PartOutput],
    ) {
        if self.fixed_cuts || pair_list.is_empty() {
            return;
        }
        let Some(indices) = balanced_cuts(outs, pair_list.len()) else {
            return;
        };
        let grain = |index: usize| {
            pair_list
                .get(index)
                .map_or(n, |&p| pairs[p as usize].0 as usize)
        };
        store_cuts(&self.listed_pair_cuts, indices.map(grain), n);
    }

    /// After a contacts stage over `pairs` (of `n` grains) whose parts gave
    /// `outs`: move the cuts of the pair list half way to where, if each
    /// part's pairs cost in the next stage what they took in this one,
    /// the parts would be ready to add at the same time. Their cost differs
    /// because touching pairs cost much more than apart ones, and where the
    /// intruder has packed the grains together most listed pairs touch.
    /// Any cut gives the same bits; only the waiting changes.
    pub(super) fn balance(&self, pairs: &[(u32, u32)], n: usize, outs: &[PartOutput]) {
        if self.fixed_cuts || pairs.is_empty() {
            return;
        }
        let Some(indices) = balanced_cuts(outs, pairs.len()) else {
            return;
        };
        let cuts = indices.map(|index| pairs.get(index).map_or(n, |p| p.0 as usize));
        store_cuts(&self.pair_cuts, cuts, n);
    }

    /// After a predict or kick stage over `n` grains whose parts gave
    /// `outs`: move the grain cuts of that stage half way to where the
    /// parts would be done at the same time (as [`Crew::balance`]).
    pub(super) fn balance_grains(&self, stage: GrainStage, n: usize, outs: &[PartOutput]) {
        if self.fixed_cuts || n == 0 {
            return;
        }
        if let Some(cuts) = balanced_cuts(outs, n) {
            store_cuts(self.grain_cuts(stage), cuts, n);
        }
    }

    /// Let the workers end (no job: they return).
    pub(super) fn stop(&self) {
        *self.job.lock().expect("job slot") = None;
        self.barrier.wait();
    }
}

/// Run part `part` of `parts` of `job`.
///
/// # Safety
/// The pointers of `job` are valid for their counts, no thread outside the
/// crew touches them during the stage, and the parts are those of one crew.
unsafe fn run_stage(job: &Job, part: usize, crew: &Crew) -> PartOutput {
    #[cfg(test)]
    if crew.fail_part == Some(part) {
        panic!("part {part} fails on purpose");
    }
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let mut out = PartOutput::default();
    let n = job.n;
    match job.stage {
        SplitStage::Predict { h, dt } => {
            let started = std::time::Instant::now();
            let (a, b) = crew.grain_range(GrainStage::Predict, n, part);
            out.range = (a, b);
            kick_range(job, a, b, h, true);
            drift_range(job, (a, b), dt, false, &mut out);
            let m = b - a;
            // The half kick has read the forces: zero them for the sums of
            // the contacts stage, each part its own grains.
            from_raw_parts_mut(job.fx.add(a), m).fill(0.0);
            from_raw_parts_mut(job.fy.add(a), m).fill(0.0);
            from_raw_parts_mut(job.torque.add(a), m).fill(0.0);
            out.ready_seconds = started.elapsed().as_secs_f64();
        }
        SplitStage::ClosePredict { h, dt } => {
            let started = std::time::Instant::now();
            let (a, b) = crew.grain_range(GrainStage::Predict, n, part);
            out.range = (a, b);
            close_and_predict_range(job, (a, b), (h, dt), &mut out);
            let m = b - a;
            from_raw_parts_mut(job.fx.add(a), m).fill(0.0);
            from_raw_parts_mut(job.fy.add(a), m).fill(0.0);
            from_raw_parts_mut(job.torque.add(a), m).fill(0.0);
            out.ready_seconds = started.elapsed().as_secs_f64();
        }
        SplitStage::Kick { h } => {
            let started = std::time::Instant::now();
            let (a, b) = crew.grain_range(GrainStage::Kick, n, part);
            out.range = (a, b);
            kick_range(job, a, b, h, false);
            out.ready_seconds = started.elapsed().as_secs_f64();
        }
        SplitStage::ContactsInOrder { dt } => {
            let mut held = crew.held[part].lock().expect("held records");
            out = forces_in_order(job, part, crew, &mut held, dt);
        }
        SplitStage::ListedPredict { h, dt } => {
            let started = std::time::Instant::now();
            let list = from_raw_parts(job.awake_list, job.awake_count);
            let (a, b) = crew.list_range(GrainStage::ListedPredict, list.len(), n, part);
            out.range = (a, b);
            predict_listed(job, &list[a..b], (h, dt), &mut out);
            out.ready_seconds = started.elapsed().as_secs_f64();
        }
        SplitStage::ListedPairs { dt } => {
            let mut held = crew.held[part].lock().expect("held records");
            out = listed_pairs_in_order(job, part, crew, &mut held, dt);
        }
        SplitStage::ListedKick { h } => {
            let started = std::time::Instant::now();
            let list = from_raw_parts(job.awake_list, job.awake_count);
            let (a, b) = crew.list_range(GrainStage::ListedKick, list.len(), n, part);
            out.range = (a, b);
            for &i in &list[a..b] {
                out.sliding += usize::from(!kick_one(job, i as usize, h).held);
            }
            out.ready_seconds = started.elapsed().as_secs_f64();
        }
        SplitStage::MaskedPredict { h, dt } => {
            let started = std::time::Instant::now();
            let (a, b) = crew.grain_range(GrainStage::MaskedPredict, n, part);
            out.range = (a, b);
            out.sliding = kick_masked_range(job, a, b, h, true);
            drift_range(job, (a, b), dt, true, &mut out);
            out.ready_seconds = started.elapsed().as_secs_f64();
        }
        SplitStage::MaskedKick { h } => {
            let started = std::time::Instant::now();
            let (a, b) = crew.grain_range(GrainStage::MaskedKick, n, part);
            out.range = (a, b);
            out.sliding = kick_masked_range(job, a, b, h, false);
            out.ready_seconds = started.elapsed().as_secs_f64();
        }
    }
    out
}

/// The grain state the contacts of a stage read.
///
/// # Safety
/// As [`run_stage`]; no part writes these arrays during the stage.
unsafe fn grain_view(job: &Job) -> GrainView<'_> {
    use std::slice::from_raw_parts;
    let n = job.n;
    GrainView {
        x: from_raw_parts(job.x, n),
        y: from_raw_parts(job.y, n),
        vx: from_raw_parts(job.vx, n),
        vy: from_raw_parts(job.vy, n),
        omega: from_raw_parts(job.omega, n),
        radius: from_raw_parts(job.radius, n),
        species: from_raw_parts(job.species, n),
    }
}

/// Half kick of length `h` [s] of grain `i` (as [`kick_grain`], without
/// noting whether it is quiet); returns the kicked grain.
///
/// # Safety
/// As [`run_stage`]; grain `i` is this worker's alone in the stage.
#[inline(always)]
unsafe fn kick_one(job: &Job, i: usize, h: f64) -> super::integrator::KickedGrain {
    let s = *job.species.add(i) as usize;
    let k = kick_grain(
        &job.basal[s],
        job.spin_basal[s].as_ref(),
        (*job.vx.add(i), *job.vy.add(i), *job.omega.add(i)),
        (*job.fx.add(i), *job.fy.add(i), *job.torque.add(i)),
        (*job.inverse_mass.add(i), *job.inertia.add(i)),
        h,
        job.spin,
    );
    *job.vx.add(i) = k.vx;
    *job.vy.add(i) = k.vy;
    *job.omega.add(i) = k.omega;
    *job.held.add(i) = k.held;
    k
}

/// The first half kick (h [s]) and the drift (dt [s]) of the awake grains
/// `list`, grain by grain as the one-thread lists do them, with the lowest
/// grain that left the cell, the largest squared displacement since the
/// cut of the short list, and how many slide, into `out`.
///
/// # Safety
/// As [`run_stage`]; `list` is this worker's share of the awake list.
unsafe fn predict_listed(job: &Job, list: &[u32], (h, dt): (f64, f64), out: &mut PartOutput) {
    let mut max_move2: f64 = 0.0;
    for &i in list {
        let i = i as usize;
        let k = kick_one(job, i, h);
        out.sliding += usize::from(!k.held);
        let (x1, y1) = (*job.x.add(i) + k.vx * dt, *job.y.add(i) + k.vy * dt);
        *job.x.add(i) = x1;
        *job.y.add(i) = y1;
        // Written so that NaN fails the test too.
        if !(x1.abs() < job.half && y1.abs() < job.half) {
            out.escaped = Some(out.escaped.map_or(i, |e| e.min(i)));
        }
        let (dx, dy) = (x1 - *job.reference_x.add(i), y1 - *job.reference_y.add(i));
        max_move2 = max_move2.max(dx * dx + dy * dy);
    }
    out.max_move2 = max_move2;
}

/// [`forces_in_order`] on the awake grains' lists, between sleep checks:
/// the grain pairs of `pair_list` (sorted) cut by their first grain, each
/// record added to its awake grains only, in list order, and kept for a
/// sleeping grain's sum (an apart one cleared), as the one-thread pass of
/// [`super::forces::evaluate_awake_in_order`] does. The leader zeroed the
/// awake grains' forces before the stage, and adds the wall and intruder
/// contacts after it. A part's listed pairs lie in one range of the
/// contact list, apart from every other part's, so it takes that range of
/// the records and histories as its own.
///
/// # Safety
/// As [`run_stage`].
unsafe fn listed_pairs_in_order(
    job: &Job,
    part: usize,
    crew: &Crew,
    held: &mut Vec<HeldRecord>,
    dt: f64,
) -> PartOutput {
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let n = job.n;
    let view = grain_view(job);
    let tables = &*job.tables;
    let awake = from_raw_parts(job.awake, n);
    let all_pairs = from_raw_parts(job.pairs, job.pair_count);
    let pair_list = from_raw_parts(job.pair_list, job.pair_list_count);
    let started = std::time::Instant::now();
    let lists = (all_pairs, pair_list);
    let (first, end) = (
        crew.listed_first_grain(lists, n, part),
        crew.listed_first_grain(lists, n, part + 1),
    );
    let cut = |g: usize| pair_list.partition_point(|&p| (all_pairs[p as usize].0 as usize) < g);
    let (a, b) = (cut(first), cut(end));
    let listed = &pair_list[a..b];
    let mut out = PartOutput {
        range: (a, b),
        ..PartOutput::default()
    };
    let (lo, hi) = match (listed.first(), listed.last()) {
        (Some(&f), Some(&l)) => (f as usize, l as usize + 1),
        _ => (0, 0),
    };
    let pairs = &all_pairs[lo..hi];
    let history = from_raw_parts_mut(job.pair_history.add(lo), hi - lo);
    let reach2 = from_raw_parts(job.pair_reach2.add(lo), hi - lo);
    let kept = from_raw_parts_mut(job.pair_records.add(lo), hi - lo);
    let boundary = from_raw_parts(job.boundary_list, job.boundary_count);
    let from = boundary.partition_point(|&p| (p as usize) < lo);
    let mut boundary = boundary[from..].iter().map(|&p| p as usize - lo).peekable();
    let mut best = (0.0, 0usize);
    let mut local = [0u32; SCREEN_CHUNK];
    let mut touching = [0u16; SCREEN_CHUNK];
    let mut before = [0.0f64; SCREEN_CHUNK];
    let mut records = [ContactRecord::default(); SCREEN_CHUNK];
    held.clear();
    for chunk in listed.chunks(SCREEN_CHUNK) {
        let local = &mut local[..chunk.len()];
        for (l, &p) in local.iter_mut().zip(chunk) {
            *l = p - lo as u32;
        }
        let listed = (pairs, reach2, &mut history[..]);
        let count = touching_listed(&view, listed, local, &mut touching, &mut before);
        // Apart pairs leave a record of zeros; only those a sleeping grain
        // sums are kept.
        let last = local[local.len() - 1] as usize;
        while let Some(p) = boundary.next_if(|&p| p <= last) {
            kept[p] = ContactRecord::default();
        }
        let records = &mut records[..count];
        let contact = |k: usize| local[touching[k] as usize] as usize;
        touching_records(&view, tables, dt, (pairs, history), contact, records);
        for (k, &record) in records.iter().enumerate() {
            let p = contact(k);
            let (i, j) = pairs[p];
            let (awake_i, awake_j) = (awake[i as usize], awake[j as usize]);
            if !(awake_i && awake_j) {
                kept[p] = record;
            }
            note(&mut best, record.x, i as usize);
            if record.x == 0.0 {
                continue;
            }
            // A sleeping grain adds nothing (as in `forces_in_order`
            // otherwise; part 0 adds at once to every grain).
            let ours =
                |b: u32| part == 0 || *job.first_pair_grain.add(b as usize) as usize >= first;
            let now = (ours(i), ours(j));
            add_or_hold(job, held, (i, j, record), (awake_i, awake_j), now);
        }
    }
    out.ready_seconds = started.elapsed().as_secs_f64();
    add_held_in_turn(job, crew, part, held);
    out.pairs_best = best;
    out
}

/// Add the shares of `record` (of pair (i, j)) that go to a grain at all
/// (`to_i`, `to_j`): at once to those a lower part adds to nothing (`now`),
/// and keep the others in `held` for the part's turn (see
/// [`forces_in_order`]).
///
/// # Safety
/// As [`run_stage`]; no other part adds to the grains added to now.
#[inline(always)]
unsafe fn add_or_hold(
    job: &Job,
    held: &mut Vec<HeldRecord>,
    (i, j, record): (u32, u32, ContactRecord),
    (to_i, to_j): (bool, bool),
    (now_i, now_j): (bool, bool),
) {
    if to_i && now_i {
        add_share_i(job, &record, i as usize);
    }
    if to_j && now_j {
        add_share_j(job, &record, j as usize);
    }
    let (later_i, later_j) = (to_i && !now_i, to_j && !now_j);
    if later_i || later_j {
        held.push(HeldRecord {
            i,
            j,
            record,
            add_i: later_i,
            add_j: later_j,
        });
    }
}

/// Wait until part `part` − 1 has added its grain pairs (part 0 need not),
/// add the shares `held` for this turn, and let part `part` + 1 take its.
///
/// # Safety
/// As [`run_stage`].
unsafe fn add_held_in_turn(job: &Job, crew: &Crew, part: usize, held: &[HeldRecord]) {
    if part > 0 {
        crew.barrier
            .spin_until(|| crew.pairs_summed[part - 1].load(Ordering::Acquire));
        for h in held {
            if h.add_i {
                add_share_i(job, &h.record, h.i as usize);
            }
            if h.add_j {
                add_share_j(job, &h.record, h.j as usize);
            }
        }
    }
    crew.pairs_summed[part].store(true, Ordering::Release);
}

/// Add the first grain's share of a pair's record to grain `i`'s sums.
///
/// # Safety
/// As [`run_stage`]; this part may add to grain `i` now.
#[inline(always)]
unsafe fn add_share_i(job: &Job, r: &ContactRecord, i: usize) {
    *job.fx.add(i) += r.fx;
    *job.fy.add(i) += r.fy;
    *job.torque.add(i) -= r.arm_i;
}

/// Add the second grain's share of a pair's record to grain `j`'s sums.
///
/// # Safety
/// As [`add_share_i`].
#[inline(always)]
unsafe fn add_share_j(job: &Job, r: &ContactRecord, j: usize) {
    *job.fx.add(j) -= r.fx;
    *job.fy.add(j) -= r.fy;
    *job.torque.add(j) -= r.arm_j;
}

/// The grain at which part `part` of `parts` starts (the first of
/// `0..n`), cutting the pair list, sorted by its first grain, into equal
/// shares: the first cut of a crew, before [`Crew::balance`] has timed a
/// stage. Any cut gives the same bits.
fn first_grain_of(pairs: &[(u32, u32)], n: usize, part: usize, parts: usize) -> usize {
    if part == 0 {
        return 0;
    }
    if part == parts {
        return n;
    }
    let cut = pairs.len() * part / parts;
    pairs.get(cut).map_or(n, |p| p.0 as usize)
}

/// One stage of records and sums whose sums are those of the one-thread
/// pass, bit for bit. The grains are cut into ranges, and part t takes the
/// pairs whose first grain is in its range, with the wall and intruder
/// contacts of its grains. A grain adds its pairs in list order; its
/// pairs with a lower first grain come from lower parts and come first in
/// the list. So part 0 evaluates and adds its pairs at once, into forces
/// the predict stage zeroed. Part t > 0 evaluates its pairs and adds at
/// once the share of each record that goes to a grain no lower part adds
/// to (its first pair is one of part t's: most grains of its range); it
/// keeps the records with a share for the other grains, those near the
/// cut, in `held`, waits until part t − 1 has added its pairs, then adds
/// those shares in list order. So each grain adds its records in list
/// order, and no two parts add to one grain at once. Then each part adds
/// the wall and intruder contacts of its own grains, which come after every
/// pair in a grain's order.
///
/// # Safety
/// As [`run_stage`].
unsafe fn forces_in_order(
    job: &Job,
    part: usize,
    crew: &Crew,
    held: &mut Vec<HeldRecord>,
    dt: f64,
) -> PartOutput {
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let n = job.n;
    let view = grain_view(job);
    let tables = &*job.tables;
    let all_pairs = from_raw_parts(job.pairs, job.pair_count);
    let started = std::time::Instant::now();
    let (first, end) = (
        crew.first_grain(all_pairs, n, part),
        crew.first_grain(all_pairs, n, part + 1),
    );
    let cut = |g: usize| all_pairs.partition_point(|p| (p.0 as usize) < g);
    let (a, b) = (cut(first), cut(end));
    let pairs = &all_pairs[a..b];
    let mut out = PartOutput {
        range: (a, b),
        ..PartOutput::default()
    };
    let history = from_raw_parts_mut(job.pair_history.add(a), b - a);
    let reach2 = from_raw_parts(job.pair_reach2.add(a), b - a);
    let mut best = (0.0, 0usize);
    let mut touching = [0u16; SCREEN_CHUNK];
    let mut records = [ContactRecord::default(); SCREEN_CHUNK];
    // Forces as raw pointers: the predict stage zeroed them (the barrier
    // orders that before this stage). A part adds at once to the grains no
    // lower part adds to (no higher part adds to them before this part's
    // flag), and to the others only after part t − 1 is done (the flags,
    // set in part order), so no two parts touch one element at once.
    if part == 0 {
        // As on one thread: screened, the touching pairs of a chunk
        // evaluated, then added in list order.
        for ((pairs, reach2), history) in pairs
            .chunks(SCREEN_CHUNK)
            .zip(reach2.chunks(SCREEN_CHUNK))
            .zip(history.chunks_mut(SCREEN_CHUNK))
        {
            let count = touching_pairs(&view, (pairs, reach2), history, &mut touching);
            let records = &mut records[..count];
            let contact = |k: usize| touching[k] as usize;
            touching_records(&view, tables, dt, (pairs, history), contact, records);
            for (k, r) in records.iter().enumerate() {
                let (i, j) = (pairs[contact(k)].0 as usize, pairs[contact(k)].1 as usize);
                note(&mut best, r.x, i);
                if r.x != 0.0 {
                    add_share_i(job, r, i);
                    add_share_j(job, r, j);
                }
            }
        }
        out.ready_seconds = started.elapsed().as_secs_f64();
    } else {
        held.clear();
        held.reserve(b - a);
        for ((pairs, reach2), history) in pairs
            .chunks(SCREEN_CHUNK)
            .zip(reach2.chunks(SCREEN_CHUNK))
            .zip(history.chunks_mut(SCREEN_CHUNK))
        {
            let count = touching_pairs(&view, (pairs, reach2), history, &mut touching);
            let records = &mut records[..count];
            let contact = |k: usize| touching[k] as usize;
            touching_records(&view, tables, dt, (pairs, history), contact, records);
            for (k, &record) in records.iter().enumerate() {
                let (i, j) = pairs[contact(k)];
                note(&mut best, record.x, i as usize);
                if record.x == 0.0 {
                    continue;
                }
                // No lower part adds to a grain whose first pair is one of
                // this part's (its first grain is in this part's range).
                let ours = |b: u32| *job.first_pair_grain.add(b as usize) as usize >= first;
                let now = (ours(i), ours(j));
                add_or_hold(job, held, (i, j, record), (true, true), now);
            }
        }
        out.ready_seconds = started.elapsed().as_secs_f64();
    }
    add_held_in_turn(job, crew, part, held);
    out.pairs_best = best;
    // The wall and intruder contacts of this part's grains.
    let walls = from_raw_parts(job.walls, job.wall_count);
    let cut = |g: usize| walls.partition_point(|w| (w.0 as usize) < g);
    let (a, b) = (cut(first), cut(end));
    let history = from_raw_parts_mut(job.wall_history.add(a), b - a);
    let mut best = (0.0, 0usize);
    // The records are not kept, as the one-thread pass keeps them only
    // before a sleep check (which a split step never ends with).
    for (&(i, w), h) in walls[a..b].iter().zip(history) {
        let i = i as usize;
        let r = &wall_record(&view, tables, job.half, i, w as usize, h, dt);
        note(&mut best, r.x, i);
        if r.x != 0.0 {
            *job.fx.add(i) += r.fx;
            *job.fy.add(i) += r.fy;
            *job.torque.add(i) -= r.arm_i;
        }
    }
    out.walls_best = best;
    let intruder = from_raw_parts(job.intruder, job.intruder_count);
    let intruder_records = from_raw_parts(job.intruder_records, job.intruder_count);
    let cut = |g: usize| intruder.partition_point(|&i| (i as usize) < g);
    for k in cut(first)..cut(end) {
        let (i, r) = (intruder[k] as usize, &intruder_records[k]);
        *job.fx.add(i) += r.fx;
        *job.fy.add(i) += r.fy;
        *job.torque.add(i) -= r.arm_i;
    }
    out
}

/// The drift by `dt` [s] of grains `a..b` (with `masked`, of the awake
/// ones only), with the lowest grain that left the cell and the largest
/// squared displacement since the cut of the short list among the
/// grains drifted, into `out`.
///
/// # Safety
/// As [`run_stage`]; `a..b` is this worker's range.
unsafe fn drift_range(
    job: &Job,
    (a, b): (usize, usize),
    dt: f64,
    masked: bool,
    out: &mut PartOutput,
) {
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let m = b - a;
    let (x, y) = (
        from_raw_parts_mut(job.x.add(a), m),
        from_raw_parts_mut(job.y.add(a), m),
    );
    let (vx, vy) = (
        from_raw_parts(job.vx.add(a), m),
        from_raw_parts(job.vy.add(a), m),
    );
    let (rx, ry) = (
        from_raw_parts(job.reference_x.add(a), m),
        from_raw_parts(job.reference_y.add(a), m),
    );
    let escaped = if masked {
        let quiet = from_raw_parts_mut(job.quiet.add(a), m);
        let awake = from_raw_parts(job.awake.add(a), m);
        let escaped =
            drift_masked_arrays::<false>((&mut *x, &mut *y), (vx, vy), quiet, awake, dt, job.half);
        out.max_move2 = largest_squared_move_flagged((x, y), (rx, ry), awake);
        escaped
    } else {
        let escaped = drift_arrays(&mut *x, &mut *y, vx, vy, dt, job.half);
        out.max_move2 = largest_squared_move((x, y), (rx, ry));
        escaped
    };
    out.escaped = escaped.map(|i| a + i);
}

/// The second half kick (h [s]) of the last step and the first of this
/// one, and the drift (dt [s]), of grains `a..b` (see
/// [`super::integrator::close_and_predict`]), with the lowest grain that
/// left the cell and the largest squared displacement since the cut of the
/// short list into `out`.
///
/// # Safety
/// As [`run_stage`]; `a..b` is this worker's range.
unsafe fn close_and_predict_range(
    job: &Job,
    (a, b): (usize, usize),
    (h, dt): (f64, f64),
    out: &mut PartOutput,
) {
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let m = b - a;
    let (x, y) = (
        from_raw_parts_mut(job.x.add(a), m),
        from_raw_parts_mut(job.y.add(a), m),
    );
    let args = (&job.basal, &job.spin_basal, h, job.spin);
    let escaped = close_and_predict(
        range_arrays(job, a, b),
        (&mut *x, &mut *y),
        args,
        dt,
        job.half,
    );
    let (rx, ry) = (
        from_raw_parts(job.reference_x.add(a), m),
        from_raw_parts(job.reference_y.add(a), m),
    );
    out.max_move2 = largest_squared_move((x, y), (rx, ry));
    out.escaped = escaped.map(|i| a + i);
}

/// Half kick of length `h` [s] of grains `a..b`, without noting who is quiet.
///
/// # Safety
/// As [`run_stage`]; `a..b` is this worker's range.
unsafe fn kick_range(job: &Job, a: usize, b: usize, h: f64, first_half: bool) {
    kick_arrays::<false>(range_arrays(job, a, b), kick_args(job, h, first_half));
}

/// The half kick of the awake grains of range `a..b` by the masked loops
/// ([`kick_range`] otherwise); returns how many it left sliding.
///
/// # Safety
/// As [`kick_range`].
unsafe fn kick_masked_range(job: &Job, a: usize, b: usize, h: f64, first_half: bool) -> usize {
    let awake = std::slice::from_raw_parts(job.awake.add(a), b - a);
    kick_masked::<false>(
        range_arrays(job, a, b),
        awake,
        kick_args(job, h, first_half),
    )
}

/// What a half kick of length `h` [s] needs besides the grains' arrays.
fn kick_args(job: &Job, h: f64, first_half: bool) -> KickArgs<'_> {
    (&job.basal, &job.spin_basal, h, job.spin, first_half)
}

/// The kick's arrays of grains `a..b`.
///
/// # Safety
/// As [`kick_range`]: `a..b` is this worker's range for as long as the
/// arrays live.
unsafe fn range_arrays(job: &Job, a: usize, b: usize) -> KickArrays<'_> {
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let m = b - a;
    KickArrays {
        vx: from_raw_parts_mut(job.vx.add(a), m),
        vy: from_raw_parts_mut(job.vy.add(a), m),
        omega: from_raw_parts_mut(job.omega.add(a), m),
        fx: from_raw_parts(job.fx.add(a), m),
        fy: from_raw_parts(job.fy.add(a), m),
        torque: from_raw_parts(job.torque.add(a), m),
        inverse_mass: from_raw_parts(job.inverse_mass.add(a), m),
        inertia: from_raw_parts(job.inertia.add(a), m),
        species: from_raw_parts(job.species.add(a), m),
        held: from_raw_parts_mut(job.held.add(a), m),
        quiet: from_raw_parts_mut(job.quiet.add(a), m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::variants::StaticFriction;
    use std::ptr::NonNull;

    /// A second half kick of no grains.
    fn kick_of_no_grains() -> Job {
        let f = NonNull::<f64>::dangling().as_ptr();
        let plate = BasalFriction {
            dynamic_decel: 1.0,
            static_decel: 1.0,
            v_threshold: 1e-4,
            rule: StaticFriction::Hold,
        };
        Job {
            stage: SplitStage::Kick { h: 1e-6 },
            n: 0,
            x: f,
            y: f,
            vx: f,
            vy: f,
            omega: f,
            fx: f,
            fy: f,
            torque: f,
            radius: f,
            inverse_mass: f,
            inertia: f,
            species: NonNull::<u8>::dangling().as_ptr(),
            held: NonNull::<bool>::dangling().as_ptr(),
            quiet: NonNull::<bool>::dangling().as_ptr(),
            reference_x: f,
            reference_y: f,
            pairs: NonNull::<(u32, u32)>::dangling().as_ptr(),
            first_pair_grain: NonNull::<u32>::dangling().as_ptr(),
            pair_history: f,
            pair_reach2: f,
            pair_count: 0,
            walls: NonNull::<(u32, u8)>::dangling().as_ptr(),
            wall_history: f,
            wall_count: 0,
            intruder: NonNull::<u32>::dangling().as_ptr(),
            intruder_records: NonNull::<ContactRecord>::dangling().as_ptr(),
            intruder_count: 0,
            awake: NonNull::<bool>::dangling().as_ptr(),
            awake_list: NonNull::<u32>::dangling().as_ptr(),
            awake_count: 0,
            pair_list: NonNull::<u32>::dangling().as_ptr(),
            pair_list_count: 0,
            boundary_list: NonNull::<u32>::dangling().as_ptr(),
            boundary_count: 0,
            pair_records: NonNull::<ContactRecord>::dangling().as_ptr(),
            tables: NonNull::<ContactTables>::dangling().as_ptr(),
            basal: [plate; 2],
            spin_basal: [None; 2],
            half: 1.0,
            spin: 0.0,
        }
    }

    #[test]
    fn a_part_that_panics_ends_the_step_instead_of_hanging_it() {
        // Without the broken barrier the other party would wait for ever.
        for failing in [None, Some(0), Some(1)] {
            let mut crew = Crew::new(2, None);
            crew.fail_part = failing;
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                std::thread::scope(|s| {
                    let crew = &crew;
                    s.spawn(move || crew.work(1));
                    let _break = crew.break_on_unwind();
                    crew.run(kick_of_no_grains());
                    crew.stop();
                })
            }));
            assert_eq!(run.is_err(), failing.is_some(), "part {failing:?} failing");
        }
    }
}
