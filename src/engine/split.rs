//! One job on several threads when every grain is awake: persistent
//! workers that live for one call of `World::advance`, and a step cut into
//! four stages (kick and drift, contact evaluation, force sums, kick), each
//! split into ranges of grains or of contacts, with one barrier between
//! stages. No pool is woken per stage.
//!
//! The result is bitwise that of one thread: each contact is evaluated into
//! its own record by one worker, and each grain sums its records in the
//! order of the contact lists (grain pairs, walls, the intruder), the same
//! additions as the one-thread pass of [`super::forces`]. Reductions (the
//! largest displacement, the largest overlap, the lowest escaped grain) are
//! combined range by range in list order, which gives what one pass gives.

use super::basal::BasalFriction;
use super::contacts::{Adjacency, ContactRecord};
use super::forces::{
    pair_record, sum_records, touching_pairs, wall_record, GrainView, SCREEN_CHUNK,
};
use super::integrator::{drift_arrays, kick_arrays, KickArrays};
use super::tables::ContactTables;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// A barrier for a fixed number of threads that spins briefly and then
/// yields (the stages last tens of microseconds to a millisecond).
struct SpinBarrier {
    parties: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
}

impl SpinBarrier {
    fn new(parties: usize) -> SpinBarrier {
        SpinBarrier {
            parties,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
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
        let mut spins = 0u32;
        while self.generation.load(Ordering::Acquire) == generation {
            if spins < 1 << 8 {
                std::hint::spin_loop();
                spins += 1;
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// What a stage does.
#[derive(Debug, Clone, Copy)]
pub(super) enum SplitStage {
    /// First half kick of length h [s], drift by dt [s], displacement since the build.
    Predict { h: f64, dt: f64 },
    /// Records of the grain pairs and wall contacts, time step dt [s].
    Contacts { dt: f64 },
    /// Force sums of the grains.
    Sum,
    /// Second half kick of length h [s].
    Kick { h: f64 },
}

/// The state a stage works on, as raw parts: each worker writes only the
/// elements of its own range (grains, or contacts), and the barriers order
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
    pub(super) mass: *const f64,
    pub(super) inertia: *const f64,
    pub(super) species: *const u8,
    pub(super) held: *mut bool,
    pub(super) quiet: *mut bool,
    pub(super) reference_x: *const f64,
    pub(super) reference_y: *const f64,
    pub(super) pairs: *const (u32, u32),
    pub(super) pair_history: *mut f64,
    pub(super) pair_records: *mut ContactRecord,
    pub(super) pair_count: usize,
    pub(super) walls: *const (u32, u8),
    pub(super) wall_history: *mut f64,
    pub(super) wall_records: *mut ContactRecord,
    pub(super) wall_count: usize,
    pub(super) intruder_records: *const ContactRecord,
    pub(super) intruder_count: usize,
    pub(super) adjacency: *const Adjacency,
    pub(super) tables: *const ContactTables,
    pub(super) basal: [BasalFriction; 2],
    pub(super) spin_basal: [Option<BasalFriction>; 2],
    pub(super) half: f64,
    pub(super) spin: f64,
}

// Safety: a job's pointers are used only between two barriers, while the
// leader does not touch the world, each worker on its own elements.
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
}

/// The workers of one job and what they share.
pub(super) struct Crew {
    pub(super) parts: usize,
    barrier: SpinBarrier,
    job: Mutex<Option<Job>>,
    outputs: Vec<Mutex<PartOutput>>,
}

/// `start..end` of part `part` of `parts` of `len` items.
fn range(len: usize, part: usize, parts: usize) -> (usize, usize) {
    (len * part / parts, len * (part + 1) / parts)
}

/// Note overlap `x` of grain `i` as the one-thread pass does: the first
/// largest wins, and a NaN always wins.
#[inline(always)]
pub(super) fn note(best: &mut (f64, usize), x: f64, i: usize) {
    if x.is_nan() || x > best.0 {
        *best = (x, i);
    }
}

impl Crew {
    pub(super) fn new(parts: usize) -> Crew {
        Crew {
            parts,
            barrier: SpinBarrier::new(parts),
            job: Mutex::new(None),
            outputs: (0..parts)
                .map(|_| Mutex::new(PartOutput::default()))
                .collect(),
        }
    }

    /// The loop of worker `part` (1 and up; the leader is part 0).
    pub(super) fn work(&self, part: usize) {
        loop {
            self.barrier.wait();
            let Some(job) = *self.job.lock().expect("job slot") else {
                return;
            };
            // Safety: see `Job`; the leader waits at the barrier below.
            let out = unsafe { run_stage(&job, part, self.parts) };
            *self.outputs[part].lock().expect("output slot") = out;
            self.barrier.wait();
        }
    }

    /// Run `job` on every part, the leader doing part 0; the outputs in part order.
    pub(super) fn run(&self, job: Job) -> Vec<PartOutput> {
        *self.job.lock().expect("job slot") = Some(job);
        self.barrier.wait();
        // Safety: see `Job`.
        let out = unsafe { run_stage(&job, 0, self.parts) };
        *self.outputs[0].lock().expect("output slot") = out;
        self.barrier.wait();
        self.outputs
            .iter()
            .map(|o| *o.lock().expect("output slot"))
            .collect()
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
unsafe fn run_stage(job: &Job, part: usize, parts: usize) -> PartOutput {
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let mut out = PartOutput::default();
    let n = job.n;
    match job.stage {
        SplitStage::Predict { h, dt } => {
            let (a, b) = range(n, part, parts);
            kick_range(job, a, b, h, true);
            let m = b - a;
            let (x, y) = (
                from_raw_parts_mut(job.x.add(a), m),
                from_raw_parts_mut(job.y.add(a), m),
            );
            let (vx, vy) = (
                from_raw_parts(job.vx.add(a), m),
                from_raw_parts(job.vy.add(a), m),
            );
            out.escaped = drift_arrays(x, y, vx, vy, dt, job.half).map(|i| a + i);
            let (rx, ry) = (
                from_raw_parts(job.reference_x.add(a), m),
                from_raw_parts(job.reference_y.add(a), m),
            );
            let mut max2: f64 = 0.0;
            for i in 0..m {
                let (dx, dy) = (x[i] - rx[i], y[i] - ry[i]);
                max2 = max2.max(dx * dx + dy * dy);
            }
            out.max_move2 = max2;
        }
        SplitStage::Contacts { dt } => {
            let view = GrainView {
                x: from_raw_parts(job.x, n),
                y: from_raw_parts(job.y, n),
                vx: from_raw_parts(job.vx, n),
                vy: from_raw_parts(job.vy, n),
                omega: from_raw_parts(job.omega, n),
                radius: from_raw_parts(job.radius, n),
                species: from_raw_parts(job.species, n),
            };
            let tables = &*job.tables;
            let (a, b) = range(job.pair_count, part, parts);
            let pairs = from_raw_parts(job.pairs.add(a), b - a);
            let history = from_raw_parts_mut(job.pair_history.add(a), b - a);
            let records = from_raw_parts_mut(job.pair_records.add(a), b - a);
            let mut best = (0.0, 0usize);
            // As on one thread: a pass without branches finds the touching
            // pairs (and zeroes the others' δ_t), only those are evaluated;
            // an apart pair's record is all zeros, as `pair_record` makes
            // it, and noting an overlap of 0 changes nothing.
            let mut touching = [0u16; SCREEN_CHUNK];
            for ((pairs, history), records) in pairs
                .chunks(SCREEN_CHUNK)
                .zip(history.chunks_mut(SCREEN_CHUNK))
                .zip(records.chunks_mut(SCREEN_CHUNK))
            {
                let count = touching_pairs(&view, pairs, history, &mut touching);
                records.fill(ContactRecord::default());
                for &k in &touching[..count] {
                    let k = k as usize;
                    let (i, j) = (pairs[k].0 as usize, pairs[k].1 as usize);
                    records[k] = pair_record(&view, tables, i, j, &mut history[k], dt);
                    note(&mut best, records[k].x, i);
                }
            }
            out.pairs_best = best;
            let (a, b) = range(job.wall_count, part, parts);
            let walls = from_raw_parts(job.walls.add(a), b - a);
            let history = from_raw_parts_mut(job.wall_history.add(a), b - a);
            let records = from_raw_parts_mut(job.wall_records.add(a), b - a);
            let mut best = (0.0, 0usize);
            for ((&(i, w), h), r) in walls.iter().zip(history).zip(records) {
                *r = wall_record(&view, tables, job.half, i as usize, w as usize, h, dt);
                note(&mut best, r.x, i as usize);
            }
            out.walls_best = best;
        }
        SplitStage::Sum => {
            let records = (
                from_raw_parts(job.pair_records as *const ContactRecord, job.pair_count),
                from_raw_parts(job.wall_records as *const ContactRecord, job.wall_count),
                from_raw_parts(job.intruder_records, job.intruder_count),
            );
            let adjacency = &*job.adjacency;
            let (a, b) = range(n, part, parts);
            let m = b - a;
            let fx = from_raw_parts_mut(job.fx.add(a), m);
            let fy = from_raw_parts_mut(job.fy.add(a), m);
            let torque = from_raw_parts_mut(job.torque.add(a), m);
            for k in 0..m {
                let f = sum_records(records, adjacency, a + k);
                fx[k] = f.fx;
                fy[k] = f.fy;
                torque[k] = f.torque;
            }
        }
        SplitStage::Kick { h } => {
            let (a, b) = range(n, part, parts);
            kick_range(job, a, b, h, false);
        }
    }
    out
}

/// Half kick of length `h` [s] of grains `a..b`, without noting who is quiet.
///
/// # Safety
/// As [`run_stage`]; `a..b` is this worker's range.
unsafe fn kick_range(job: &Job, a: usize, b: usize, h: f64, first_half: bool) {
    use std::slice::{from_raw_parts, from_raw_parts_mut};
    let m = b - a;
    let arrays = KickArrays {
        vx: from_raw_parts_mut(job.vx.add(a), m),
        vy: from_raw_parts_mut(job.vy.add(a), m),
        omega: from_raw_parts_mut(job.omega.add(a), m),
        fx: from_raw_parts(job.fx.add(a), m),
        fy: from_raw_parts(job.fy.add(a), m),
        torque: from_raw_parts(job.torque.add(a), m),
        mass: from_raw_parts(job.mass.add(a), m),
        inertia: from_raw_parts(job.inertia.add(a), m),
        species: from_raw_parts(job.species.add(a), m),
        held: from_raw_parts_mut(job.held.add(a), m),
        quiet: from_raw_parts_mut(job.quiet.add(a), m),
    };
    kick_arrays::<false>(
        arrays,
        (&job.basal, &job.spin_basal, h, job.spin, first_half),
    );
}
