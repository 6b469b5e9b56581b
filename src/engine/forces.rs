//! Contact forces in two passes (docs/model.md): each candidate contact is
//! evaluated once into its own record, then each grain sums the records of
//! its contacts in the fixed order of the contact lists (grain pairs, then
//! walls, then the intruder). Because no two work items write the same
//! slot, the sums are the same bits whatever the thread count, and a contact
//! between two sleeping grains keeps a record that is still exact.

use super::contact_law::{contact_force, PairParams};
use super::contacts::{pair_entry, Adjacency, ContactList, ContactRecord, GrainForce};
use super::lanes;
use super::neighbors::{wall_distance, WALL_NORMALS};
use super::particles::{Intruder, Particles};
use super::tables::ContactTables;
pub(crate) use screen::{touching_listed, touching_pairs};

/// Note overlap `x` of grain `i` into the largest so far, `best`, as every
/// pass notes them: the first largest wins, and a NaN always wins.
#[inline(always)]
pub(crate) fn note_overlap(best: &mut (f64, usize), x: f64, i: usize) {
    if x.is_nan() || x > best.0 {
        *best = (x, i);
    }
}

/// The grain state a contact reads, as slices of one length (the grain
/// count), so that one check of a grain index covers every array.
#[derive(Clone, Copy)]
pub(crate) struct GrainView<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub vx: &'a [f64],
    pub vy: &'a [f64],
    pub omega: &'a [f64],
    pub radius: &'a [f64],
    pub species: &'a [u8],
}

impl<'a> GrainView<'a> {
    /// The view of `g` beside its force sums (fx, fy, torque), all of the
    /// grain count's length, for a pass that reads the one and adds to the other.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn with_forces(
        g: &'a mut Particles,
    ) -> (GrainView<'a>, (&'a mut [f64], &'a mut [f64], &'a mut [f64])) {
        let n = g.len();
        let Particles {
            x,
            y,
            vx,
            vy,
            omega,
            radius,
            species,
            fx,
            fy,
            torque,
            ..
        } = g;
        let view = GrainView {
            x,
            y,
            vx,
            vy,
            omega,
            radius,
            species,
        }
        .cut(n);
        (view, (&mut fx[..n], &mut fy[..n], &mut torque[..n]))
    }

    #[inline(always)]
    fn of(g: &'a Particles) -> GrainView<'a> {
        GrainView {
            x: &g.x,
            y: &g.y,
            vx: &g.vx,
            vy: &g.vy,
            omega: &g.omega,
            radius: &g.radius,
            species: &g.species,
        }
        .cut(g.len())
    }

    /// This view with every field cut to its first `n` grains: a grain
    /// checked once against `n` is then in range of each field, with no
    /// check per field.
    #[inline(always)]
    pub(crate) fn cut(&self, n: usize) -> GrainView<'a> {
        GrainView {
            x: &self.x[..n],
            y: &self.y[..n],
            vx: &self.vx[..n],
            vy: &self.vy[..n],
            omega: &self.omega[..n],
            radius: &self.radius[..n],
            species: &self.species[..n],
        }
    }
}

/// Evaluate the contacts `list` (indices into one contact list) with
/// `evaluate(k, δ_t)`, which returns contact k's record and advances its
/// δ_t: each contact's record, δ_t, and whether δ_t changed.
#[cfg(test)]
fn evaluate_listed(
    list: &[u32],
    (history, records, moved): (&mut [f64], &mut [ContactRecord], &mut [bool]),
    evaluate: impl Fn(usize, &mut f64) -> ContactRecord,
) {
    for &k in list {
        let k = k as usize;
        let before = history[k];
        let mut h = before;
        records[k] = evaluate(k, &mut h);
        history[k] = h;
        moved[k] = h.to_bits() != before.to_bits();
    }
}

/// Evaluate the grain pairs `list` (indices into `contacts.pairs`): the
/// first pass of the two-pass sums the one-pass ones are tested against.
#[cfg(test)]
pub(crate) fn evaluate_pairs(
    g: &Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    list: &[u32],
    dt: f64,
) {
    let pairs = &contacts.pairs;
    let slots = (
        &mut contacts.pair_history[..],
        &mut contacts.pair_records[..],
        &mut contacts.pair_moved[..],
    );
    let view = GrainView::of(g);
    evaluate_listed(list, slots, |p, h| {
        pair_record(
            &view,
            tables,
            pairs[p].0 as usize,
            pairs[p].1 as usize,
            h,
            dt,
        )
    });
}

/// Where grain i lies from grain j: (dx, dy) [m], its square d² [m²] and
/// the sum of the radii [m].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Separation {
    pub(crate) dx: f64,
    pub(crate) dy: f64,
    pub(crate) d2: f64,
    pub(crate) reach: f64,
}

impl Separation {
    #[inline(always)]
    pub(crate) fn of(g: &GrainView, i: usize, j: usize) -> Separation {
        Separation::in_arrays((g.x, g.y, g.radius), i, j)
    }

    /// From the centres (x, y) [m] and the radii [m].
    #[inline(always)]
    pub(crate) fn in_arrays(
        (x, y, radius): (&[f64], &[f64], &[f64]),
        i: usize,
        j: usize,
    ) -> Separation {
        let dx = x[i] - x[j];
        let dy = y[i] - y[j];
        Separation {
            dx,
            dy,
            d2: dx * dx + dy * dy,
            reach: radius[i] + radius[j],
        }
    }

    /// d² [m²] of [`Separation::in_arrays`] alone, for the screens' test
    /// against a pair's reach² from [`pair_reach2`] (the same bits and the
    /// same answer as [`Separation::apart`]).
    #[inline(always)]
    pub(crate) fn distance2((x, y): (&[f64], &[f64]), i: usize, j: usize) -> f64 {
        let dx = x[i] - x[j];
        let dy = y[i] - y[j];
        dx * dx + dy * dy
    }

    /// The test of every path (the screens make it with a reach² from
    /// [`pair_reach2`], the same product, so that all find the same pairs
    /// touching): apart when d² ≥ reach²; a NaN distance is not apart.
    #[inline(always)]
    pub(crate) fn apart(&self) -> bool {
        self.d2 >= self.reach * self.reach
    }
}

/// (r_i + r_j)² of each grain pair of `pairs` [m²], into `out`: the reach²
/// of [`Separation::apart`], the same product, so that a screen compares a
/// pair's d² with it and loads no radius. Radii change only by hand before
/// the first step, which builds the lists again, so it is made with them.
pub(crate) fn pair_reach2(pairs: &[(u32, u32)], radius: &[f64], out: &mut Vec<f64>) {
    out.clear();
    out.extend(pairs.iter().map(|&(i, j)| {
        let reach = radius[i as usize] + radius[j as usize];
        reach * reach
    }));
}

#[inline(always)]
pub(crate) fn pair_record(
    g: &GrainView,
    tables: &ContactTables,
    i: usize,
    j: usize,
    history: &mut f64,
    dt: f64,
) -> ContactRecord {
    let n = g.x.len();
    assert!(i < n && j < n, "grain pair ({i}, {j}) of {n} grains");
    let s = Separation::of(g, i, j);
    if s.apart() {
        *history = 0.0;
        return ContactRecord::default();
    }
    let Separation { dx, dy, d2, reach } = s;
    let d = d2.sqrt();
    let (nx, ny) = (dx / d, dy / d);
    let (tx, ty) = (-ny, nx);
    let overlap = reach - d;
    let params = &tables.grain_grain[g.species[i] as usize][g.species[j] as usize];
    let (dvx, dvy) = (g.vx[i] - g.vx[j], g.vy[i] - g.vy[j]);
    let vn = dvx * nx + dvy * ny;
    let vt = dvx * tx + dvy * ty - (g.omega[i] * g.radius[i] + g.omega[j] * g.radius[j]);
    let f = contact_force(params, overlap, vn, vt, history, dt);
    ContactRecord {
        fx: f.normal * nx + f.tangential * tx,
        fy: f.normal * ny + f.tangential * ty,
        arm_i: (g.radius[i] - 0.5 * overlap) * f.tangential,
        arm_j: (g.radius[j] - 0.5 * overlap) * f.tangential,
        x: overlap * params.x_per_overlap,
    }
}

/// Evaluate the grain–wall contacts `list` (indices into `contacts.walls`),
/// as [`evaluate_pairs`].
#[cfg(test)]
pub(crate) fn evaluate_walls(
    g: &Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    half: f64,
    list: &[u32],
    dt: f64,
) {
    let walls = &contacts.walls;
    let slots = (
        &mut contacts.wall_history[..],
        &mut contacts.wall_records[..],
        &mut contacts.wall_moved[..],
    );
    let view = GrainView::of(g);
    evaluate_listed(list, slots, |k, h| {
        wall_record(
            &view,
            tables,
            half,
            walls[k].0 as usize,
            walls[k].1 as usize,
            h,
            dt,
        )
    });
}

#[inline(always)]
pub(crate) fn wall_record(
    g: &GrainView,
    tables: &ContactTables,
    half: f64,
    i: usize,
    w: usize,
    history: &mut f64,
    dt: f64,
) -> ContactRecord {
    let overlap = g.radius[i] - wall_distance(w, half, g.x[i], g.y[i]);
    if overlap <= 0.0 {
        *history = 0.0;
        return ContactRecord::default();
    }
    let (nx, ny) = WALL_NORMALS[w];
    let (tx, ty) = (-ny, nx);
    let params = &tables.grain_wall[g.species[i] as usize];
    let vn = g.vx[i] * nx + g.vy[i] * ny;
    let vt = g.vx[i] * tx + g.vy[i] * ty - g.omega[i] * g.radius[i];
    let f = contact_force(params, overlap, vn, vt, history, dt);
    ContactRecord {
        fx: f.normal * nx + f.tangential * tx,
        fy: f.normal * ny + f.tangential * ty,
        arm_i: (g.radius[i] - 0.5 * overlap) * f.tangential,
        arm_j: 0.0,
        x: overlap * params.x_per_overlap,
    }
}

/// Evaluate every grain–intruder contact; returns (drag, lift) [N]: the x
/// force of the grains on the intruder against its +x motion, and its y force.
pub(crate) fn evaluate_intruder(
    g: &Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    intruder: &Intruder,
    dt: f64,
) -> (f64, f64) {
    let (mut drag, mut lift) = (0.0, 0.0);
    for k in 0..contacts.intruder.len() {
        let i = contacts.intruder[k] as usize;
        let history = &mut contacts.intruder_history[k];
        let dx = g.x[i] - intruder.x;
        let dy = g.y[i] - intruder.y;
        let reach = g.radius[i] + intruder.radius;
        let d2 = dx * dx + dy * dy;
        if d2 >= reach * reach {
            *history = 0.0;
            contacts.intruder_records[k] = ContactRecord::default();
            continue;
        }
        let d = d2.sqrt();
        let (nx, ny) = (dx / d, dy / d);
        let (tx, ty) = (-ny, nx);
        let overlap = reach - d;
        let params = &tables.grain_intruder[g.species[i] as usize];
        let (dvx, dvy) = (g.vx[i] - intruder.v0, g.vy[i]);
        let vn = dvx * nx + dvy * ny;
        let vt = dvx * tx + dvy * ty - g.omega[i] * g.radius[i];
        let f = contact_force(params, overlap, vn, vt, history, dt);
        let record = ContactRecord {
            fx: f.normal * nx + f.tangential * tx,
            fy: f.normal * ny + f.tangential * ty,
            arm_i: (g.radius[i] - 0.5 * overlap) * f.tangential,
            arm_j: 0.0,
            x: overlap * params.x_per_overlap,
        };
        contacts.intruder_records[k] = record;
        // The intruder feels −(fx, fy); the drag is its x part against +x motion.
        drag += record.fx;
        lift -= record.fy;
    }
    (drag, lift)
}

/// Every contact evaluated and summed in one pass on one thread, for when
/// every grain is awake: the same additions in the same order as
/// [`evaluate_pairs`], [`evaluate_walls`], [`evaluate_intruder`] and
/// [`sum_grain`] for each grain, so the same bits, with less memory traffic.
/// Returns (drag, lift) [N] and the largest overlap as [`largest_overlap`] does.
/// Records and the moved flags are only kept with `keep_records` (they are
/// read only when grains fall asleep, after this evaluation).
pub(crate) fn evaluate_all_in_order(
    g: &mut Particles,
    (contacts, reach2): (&mut ContactList, &[f64]),
    tables: &ContactTables,
    intruder: &Intruder,
    (half, dt): (f64, f64),
    keep_records: bool,
) -> ((f64, f64), (f64, usize)) {
    let mut best = (0.0, 0usize);
    let mut note = |x: f64, i: usize| {
        if x.is_nan() || x > best.0 {
            best = (x, i);
        }
    };
    g.fx.fill(0.0);
    g.fy.fill(0.0);
    g.torque.fill(0.0);
    {
        let (view, (fx, fy, torque)) = GrainView::with_forces(g);
        let pairs = &contacts.pairs;
        let history = &mut contacts.pair_history[..pairs.len()];
        assert_eq!(reach2.len(), pairs.len(), "reach² of other pairs");
        let mut add = |r: &ContactRecord, i: usize, j: usize| {
            if r.x == 0.0 {
                // Apart: the record is all zeros, and adding zeros changes nothing.
                return;
            }
            note(r.x, i);
            fx[i] += r.fx;
            fy[i] += r.fy;
            torque[i] -= r.arm_i;
            fx[j] -= r.fx;
            fy[j] -= r.fy;
            torque[j] -= r.arm_j;
        };
        // Most candidate pairs are apart, and which are is no pattern a
        // branch predictor learns: a pass without branches over a chunk
        // finds the touching pairs (and zeroes the δ_t of the others, as
        // `pair_record` does), then only those are evaluated and summed,
        // still in list order. Apart pairs add nothing, so the sums are the
        // same additions in the same order. With `keep_records`, an apart
        // pair keeps the zeros `pair_record` gives it, and a pair moved if
        // its δ_t changed.
        let (kept, moved) = (&mut contacts.pair_records, &mut contacts.pair_moved);
        let mut touching = [0u16; SCREEN_CHUNK];
        let mut records = [ContactRecord::default(); SCREEN_CHUNK];
        let mut before = [0.0f64; SCREEN_CHUNK];
        for (chunk, ((pairs, reach2), history)) in pairs
            .chunks(SCREEN_CHUNK)
            .zip(reach2.chunks(SCREEN_CHUNK))
            .zip(history.chunks_mut(SCREEN_CHUNK))
            .enumerate()
        {
            let before = &mut before[..pairs.len()];
            if keep_records {
                before.copy_from_slice(history);
            }
            let count = screen::touching_pairs(&view, (pairs, reach2), history, &mut touching);
            let records = &mut records[..count];
            let contact = |k: usize| touching[k] as usize;
            lanes::touching_records(&view, tables, dt, (pairs, history), contact, records);
            if keep_records {
                let first = chunk * SCREEN_CHUNK;
                let kept = &mut kept[first..first + pairs.len()];
                kept.fill(ContactRecord::default());
                for (k, r) in records.iter().enumerate() {
                    kept[contact(k)] = *r;
                }
                for ((m, h), b) in moved[first..first + pairs.len()]
                    .iter_mut()
                    .zip(history.iter())
                    .zip(before.iter())
                {
                    *m = h.to_bits() != b.to_bits();
                }
            }
            for (k, r) in records.iter().enumerate() {
                let c = contact(k);
                add(r, pairs[c].0 as usize, pairs[c].1 as usize);
            }
        }
    }
    for k in 0..contacts.walls.len() {
        let (i, w) = (contacts.walls[k].0 as usize, contacts.walls[k].1 as usize);
        let before = contacts.wall_history[k];
        let mut h = before;
        let r = wall_record(&GrainView::of(g), tables, half, i, w, &mut h, dt);
        contacts.wall_history[k] = h;
        if keep_records {
            contacts.wall_moved[k] = h.to_bits() != before.to_bits();
            contacts.wall_records[k] = r;
        }
        if r.x == 0.0 {
            continue;
        }
        note(r.x, i);
        g.fx[i] += r.fx;
        g.fy[i] += r.fy;
        g.torque[i] -= r.arm_i;
    }
    let (drag, lift) = evaluate_intruder(g, contacts, tables, intruder, dt);
    for (k, &i) in contacts.intruder.iter().enumerate() {
        let (i, r) = (i as usize, &contacts.intruder_records[k]);
        note(r.x, i);
        g.fx[i] += r.fx;
        g.fy[i] += r.fy;
        g.torque[i] -= r.arm_i;
    }
    ((drag, lift), best)
}

/// Pairs per chunk of the screening pass of [`evaluate_all_in_order`].
pub(crate) const SCREEN_CHUNK: usize = 512;

/// Which candidate pairs touch, without a branch per pair: a loop the
/// compiler may vectorise, and for AVX2 the same loop written out with
/// intrinsics, chosen at run time where the CPU has AVX2. The test is
/// `pair_record`'s own, with each pair's reach² from [`pair_reach2`] (the
/// same operations, so the same bits and the same answer, NaN included).
mod screen {
    use super::GrainView;

    /// Fill `touching` with the indices into `pairs` (at most
    /// [`super::SCREEN_CHUNK`]) of the pairs that touch, in order, and set
    /// the δ_t of the others to 0; returns how many touch. `reach2` holds
    /// each pair's (r_i + r_j)² (see [`super::pair_reach2`]).
    pub(crate) fn touching_pairs(
        g: &GrainView,
        (pairs, reach2): (&[(u32, u32)], &[f64]),
        history: &mut [f64],
        touching: &mut [u16; super::SCREEN_CHUNK],
    ) -> usize {
        let mut apart = [false; super::SCREEN_CHUNK];
        #[cfg(target_arch = "x86_64")]
        {
            // Not the loop compiled for AVX-512 where the CPU has it: its
            // loads become gathers, slower than the plain loads of the AVX2
            // version on the CPUs measured, AMD's and Intel's alike (see
            // `apart_avx2`).
            if std::arch::is_x86_feature_detected!("avx2") {
                // Safety: the CPU has the features the version is built for.
                unsafe { apart_avx2(g, (pairs, reach2), history, &mut apart) };
                return compact(&apart[..pairs.len()], touching);
            }
        }
        apart_pairs(g, (pairs, reach2), history, &mut apart);
        compact(&apart[..pairs.len()], touching)
    }

    /// [`touching_pairs`] for the pairs `chunk` indexes into `pairs` (at
    /// most [`super::SCREEN_CHUNK`], sorted): fills `touching` with the
    /// positions in `chunk` of the pairs that touch, in order, sets the δ_t
    /// of the others to 0 and `before` to each pair's δ_t before that;
    /// returns how many touch. Runs of consecutive pairs (most of the list
    /// where the awake grains lie together, all of it when every grain is
    /// awake) go through [`touching_pairs`]; the pairs between them are
    /// screened one by one, with the same test.
    pub(crate) fn touching_listed(
        g: &GrainView,
        (pairs, reach2, history): (&[(u32, u32)], &[f64], &mut [f64]),
        chunk: &[u32],
        touching: &mut [u16; super::SCREEN_CHUNK],
        before: &mut [f64; super::SCREEN_CHUNK],
    ) -> usize {
        /// Shorter runs are screened pair by pair.
        const RUN: usize = 16;
        let mut count = 0;
        let mut run_touching = [0u16; super::SCREEN_CHUNK];
        let mut start = 0;
        while start < chunk.len() {
            let first = chunk[start] as usize;
            let mut end = start + 1;
            while end < chunk.len() && chunk[end] as usize == first + (end - start) {
                end += 1;
            }
            let len = end - start;
            if len >= RUN {
                let run = first..first + len;
                let (run_pairs, run_history) = (&pairs[run.clone()], &mut history[run.clone()]);
                before[start..end].copy_from_slice(run_history);
                let listed = (run_pairs, &reach2[run]);
                let found = touching_pairs(g, listed, run_history, &mut run_touching);
                for &k in &run_touching[..found] {
                    touching[count] = (start + k as usize) as u16;
                    count += 1;
                }
            } else {
                for k in start..end {
                    let p = chunk[k] as usize;
                    let (i, j) = (pairs[p].0 as usize, pairs[p].1 as usize);
                    let apart = super::Separation::distance2((g.x, g.y), i, j) >= reach2[p];
                    let h = history[p];
                    history[p] = if apart { 0.0 } else { h };
                    before[k] = h;
                    touching[count] = k as u16;
                    count += usize::from(!apart);
                }
            }
            start = end;
        }
        count
    }

    /// The indices of the pairs not apart, without a branch per pair.
    #[inline(always)]
    fn compact(apart: &[bool], touching: &mut [u16; super::SCREEN_CHUNK]) -> usize {
        let mut count = 0;
        for (k, &a) in apart.iter().enumerate() {
            touching[count] = k as u16;
            count += usize::from(!a);
        }
        count
    }

    /// [`apart_pairs`] four pairs at a time, written out: compiled from the
    /// plain loop, the zeroing of δ_t becomes a masked store, which is
    /// microcoded and slow on some CPUs (AMD Zen), and with AVX-512 the
    /// loads become gathers, slower than plain loads on AMD Zen 5 (the
    /// screen 10 % slower, `bench --only plain`) and on an Intel Xeon of
    /// the Ice Lake kind (the contacts stage 1.3× as long); here the lanes
    /// are filled by plain loads, and δ_t is stored whole with the apart
    /// lanes cleared (+0.0, as the loop writes). The same operations on
    /// each pair (no FMA), so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apart_avx2(
        g: &GrainView,
        (pairs, reach2): (&[(u32, u32)], &[f64]),
        history: &mut [f64],
        apart: &mut [bool; super::SCREEN_CHUNK],
    ) {
        use std::arch::x86_64::{
            _mm256_add_pd, _mm256_andnot_pd, _mm256_cmp_pd, _mm256_loadu_pd, _mm256_movemask_pd,
            _mm256_mul_pd, _mm256_set_pd, _mm256_storeu_pd, _mm256_sub_pd, _CMP_GE_OQ,
        };
        let n = g.x.len();
        let m = pairs.len().min(super::SCREEN_CHUNK);
        let whole = m - m % 4;
        if n == 0 || whole == 0 {
            return apart_pairs(g, (pairs, reach2), history, apart);
        }
        let (x, y) = (&g.x[..n], &g.y[..n]);
        let (quads, history_quads) = (&pairs[..whole], &mut history[..whole]);
        let reach2_quads = &reach2[..whole];
        let mut in_range = true;
        for (k, ((four, h), r2)) in quads
            .chunks_exact(4)
            .zip(history_quads.chunks_exact_mut(4))
            .zip(reach2_quads.chunks_exact(4))
            .enumerate()
        {
            let mut i = [0usize; 4];
            let mut j = [0usize; 4];
            for l in 0..4 {
                let (a, b) = (four[l].0 as usize, four[l].1 as usize);
                in_range &= (a < n) & (b < n);
                // Clamped as in `apart_pairs`.
                (i[l], j[l]) = (a.min(n - 1), b.min(n - 1));
            }
            let lanes =
                |v: &[f64], at: [usize; 4]| _mm256_set_pd(v[at[3]], v[at[2]], v[at[1]], v[at[0]]);
            let dx = _mm256_sub_pd(lanes(x, i), lanes(x, j));
            let dy = _mm256_sub_pd(lanes(y, i), lanes(y, j));
            let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            // Safety: `r2` holds four f64.
            let reach2 = unsafe { _mm256_loadu_pd(r2.as_ptr()) };
            // Ordered: a NaN distance is not apart, as `d2 >= reach * reach`.
            let is_apart = _mm256_cmp_pd::<_CMP_GE_OQ>(d2, reach2);
            // Safety: `h` holds four f64.
            unsafe {
                let before = _mm256_loadu_pd(h.as_ptr());
                _mm256_storeu_pd(h.as_mut_ptr(), _mm256_andnot_pd(is_apart, before));
            }
            let bits = _mm256_movemask_pd(is_apart);
            for l in 0..4 {
                apart[4 * k + l] = bits & (1 << l) != 0;
            }
        }
        assert!(in_range, "a grain pair out of {n} grains");
        let mut rest = [false; super::SCREEN_CHUNK];
        let rest_pairs = (&pairs[whole..m], &reach2[whole..m]);
        apart_pairs(g, rest_pairs, &mut history[whole..m], &mut rest);
        apart[whole..m].copy_from_slice(&rest[..m - whole]);
    }

    /// The versions of the screen this CPU can run, by name (for tests:
    /// [`touching_pairs`] runs only the AVX2 one where it can); false if it
    /// cannot.
    #[cfg(test)]
    pub(super) fn apart_version(
        version: &str,
        g: &GrainView,
        listed: (&[(u32, u32)], &[f64]),
        history: &mut [f64],
        apart: &mut [bool; super::SCREEN_CHUNK],
    ) -> bool {
        match version {
            "baseline" => apart_pairs(g, listed, history, apart),
            #[cfg(target_arch = "x86_64")]
            "avx2" if std::arch::is_x86_feature_detected!("avx2") => {
                // Safety: the CPU has AVX2.
                unsafe { apart_avx2(g, listed, history, apart) }
            }
            _ => return false,
        }
        true
    }

    #[inline(always)]
    fn apart_pairs(
        g: &GrainView,
        (pairs, reach2): (&[(u32, u32)], &[f64]),
        history: &mut [f64],
        apart: &mut [bool; super::SCREEN_CHUNK],
    ) {
        let n = g.x.len();
        if n == 0 {
            assert!(pairs.is_empty(), "grain pairs without grains");
            return;
        }
        let m = pairs.len().min(super::SCREEN_CHUNK);
        let (pairs, history, apart) = (&pairs[..m], &mut history[..m], &mut apart[..m]);
        let (x, y, reach2) = (&g.x[..n], &g.y[..n], &reach2[..m]);
        let mut in_range = true;
        for k in 0..m {
            let (i, j) = (pairs[k].0 as usize, pairs[k].1 as usize);
            in_range &= (i < n) & (j < n);
            // Clamped so that the loads need no check (and no branch); a
            // pair out of range fails the assert below.
            let (i, j) = (i.min(n - 1), j.min(n - 1));
            let a = super::Separation::distance2((x, y), i, j) >= reach2[k];
            apart[k] = a;
            let h = history[k];
            history[k] = if a { 0.0 } else { h };
        }
        assert!(in_range, "a grain pair out of {n} grains");
    }
}

/// The contacts of the awake grains evaluated and summed in one pass on one
/// thread: the pairs of `pair_list`, then the wall contacts of `wall_list`,
/// then every intruder contact, each record added to the awake grains it
/// belongs to in list order (the touching pairs of a chunk are evaluated
/// first, four at a time, then added). An awake grain's contacts are all listed, and
/// `pair_list` is sorted, so each awake grain adds its records in the order
/// of the contact lists: the additions of [`sum_grain`], so the same bits.
/// The awake grains' forces are overwritten; a sleeping grain's are not
/// touched (it sums its records afterwards, see `World::sum_sleeping`).
/// Every δ_t is kept. With `keep_all` (a step that ends with a sleep
/// check, which reads them) so is every record and moved flag, as
/// [`evaluate_pairs`] keeps them; otherwise only the records of touching
/// pairs with a sleeping grain, and zeros for the other pairs of
/// `boundary_list` (which covers every listed pair with a sleeping
/// grain): the other records are read by no one before the next sleep
/// check rewrites them, and the moved flags by no one but a sleep check.
/// Returns (drag, lift) [N] and the largest overlap as
/// [`largest_overlap`] finds it.
pub(crate) fn evaluate_awake_in_order(
    g: &mut Particles,
    (contacts, reach2): (&mut ContactList, &[f64]),
    tables: &ContactTables,
    intruder: &Intruder,
    (awake, awake_list): (&[bool], &[u32]),
    (pair_list, boundary_list, wall_list): (&[u32], &[u32], &[u32]),
    (half, dt, keep_all): (f64, f64, bool),
) -> ((f64, f64), (f64, usize)) {
    debug_assert!(pair_list.windows(2).all(|w| w[0] < w[1]));
    debug_assert!(boundary_list.windows(2).all(|w| w[0] < w[1]));
    let mut best = (0.0, 0usize);
    let n = g.len();
    let awake = &awake[..n];
    for &b in awake_list {
        let b = b as usize;
        g.fx[b] = 0.0;
        g.fy[b] = 0.0;
        g.torque[b] = 0.0;
    }
    {
        let (view, (fx, fy, torque)) = GrainView::with_forces(g);
        // As in `evaluate_all_in_order`: a screen settles the apart pairs
        // (their δ_t 0), and only the touching ones are evaluated, several
        // at a time, then summed in list order.
        let pairs = &contacts.pairs[..];
        let history = &mut contacts.pair_history[..pairs.len()];
        assert_eq!(reach2.len(), pairs.len(), "reach² of other pairs");
        let moved = &mut contacts.pair_moved[..pairs.len()];
        let kept = &mut contacts.pair_records[..pairs.len()];
        let mut touching = [0u16; SCREEN_CHUNK];
        let mut before = [0.0f64; SCREEN_CHUNK];
        let mut records = [ContactRecord::default(); SCREEN_CHUNK];
        let mut boundary = boundary_list.iter().map(|&p| p as usize).peekable();
        for chunk in pair_list.chunks(SCREEN_CHUNK) {
            let listed = (pairs, reach2, &mut history[..]);
            let count = screen::touching_listed(&view, listed, chunk, &mut touching, &mut before);
            // Apart pairs leave a record of zeros. Between sleep checks only
            // the records a sleeping grain sums are kept (see `keep_all`).
            if keep_all {
                for &p in chunk {
                    kept[p as usize] = ContactRecord::default();
                }
            } else {
                let last = chunk[chunk.len() - 1] as usize;
                while let Some(p) = boundary.next_if(|&p| p <= last) {
                    kept[p] = ContactRecord::default();
                }
            }
            let records = &mut records[..count];
            let contact = |k: usize| chunk[touching[k] as usize] as usize;
            lanes::touching_records(&view, tables, dt, (pairs, history), contact, records);
            for (k, r) in records.iter().enumerate() {
                let p = contact(k);
                let (i, j) = (pairs[p].0 as usize, pairs[p].1 as usize);
                let (awake_i, awake_j) = (awake[i], awake[j]);
                if keep_all || !(awake_i && awake_j) {
                    kept[p] = *r;
                }
                note_overlap(&mut best, r.x, i);
                if r.x == 0.0 {
                    // Touching with an overlap that rounds to zero: left out
                    // on every path alike.
                    continue;
                }
                if awake_i {
                    fx[i] += r.fx;
                    fy[i] += r.fy;
                    torque[i] -= r.arm_i;
                }
                if awake_j {
                    fx[j] -= r.fx;
                    fy[j] -= r.fy;
                    torque[j] -= r.arm_j;
                }
            }
            if keep_all {
                // An apart pair moved if its δ_t was not +0.0 (now it is).
                for (k, &p) in chunk.iter().enumerate() {
                    let p = p as usize;
                    moved[p] = history[p].to_bits() != before[k].to_bits();
                }
            }
        }
    }
    let drag_lift = add_awake_walls_and_intruder(
        g,
        contacts,
        tables,
        intruder,
        (awake, wall_list),
        (half, dt),
        &mut best,
    );
    (drag_lift, best)
}

/// The wall contacts of `wall_list` and the intruder's contacts evaluated,
/// after the listed grain pairs, and added to the awake grains' (`awake`)
/// sums, their overlaps noted into `best`: the end of
/// [`evaluate_awake_in_order`], also that of the split steps on the lists.
/// Returns (drag, lift) [N].
pub(crate) fn add_awake_walls_and_intruder(
    g: &mut Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    intruder: &Intruder,
    (awake, wall_list): (&[bool], &[u32]),
    (half, dt): (f64, f64),
    best: &mut (f64, usize),
) -> (f64, f64) {
    {
        let (view, (fx, fy, torque)) = GrainView::with_forces(g);
        for &k in wall_list {
            let k = k as usize;
            let (i, w) = (contacts.walls[k].0 as usize, contacts.walls[k].1 as usize);
            let before = contacts.wall_history[k];
            let mut h = before;
            let r = wall_record(&view, tables, half, i, w, &mut h, dt);
            contacts.wall_history[k] = h;
            contacts.wall_moved[k] = h.to_bits() != before.to_bits();
            contacts.wall_records[k] = r;
            note_overlap(best, r.x, i);
            if r.x == 0.0 {
                continue;
            }
            fx[i] += r.fx;
            fy[i] += r.fy;
            torque[i] -= r.arm_i;
        }
    }
    let (drag, lift) = evaluate_intruder(g, contacts, tables, intruder, dt);
    for (k, &i) in contacts.intruder.iter().enumerate() {
        let (i, r) = (i as usize, &contacts.intruder_records[k]);
        note_overlap(best, r.x, i);
        // No grain near the intruder sleeps; were one to, it would sum its
        // records with the sleeping grains, as before.
        if awake[i] {
            g.fx[i] += r.fx;
            g.fy[i] += r.fy;
            g.torque[i] -= r.arm_i;
        }
    }
    (drag, lift)
}

/// The force sums of grain `b` from the current records, added in the
/// order of the contact lists.
#[inline(always)]
pub fn sum_grain(contacts: &ContactList, adjacency: &Adjacency, b: usize) -> GrainForce {
    let records = (
        &contacts.pair_records[..],
        &contacts.wall_records[..],
        &contacts.intruder_records[..],
    );
    sum_records(records, adjacency, b)
}

/// [`sum_grain`] from the records of the grain pairs, the wall contacts and
/// the intruder contacts.
#[inline(always)]
pub(crate) fn sum_records(
    (pair_records, wall_records, intruder_records): (
        &[ContactRecord],
        &[ContactRecord],
        &[ContactRecord],
    ),
    adjacency: &Adjacency,
    b: usize,
) -> GrainForce {
    let (mut fx, mut fy, mut torque) = (0.0, 0.0, 0.0);
    // A grain pair or wall contact whose overlap is zero adds nothing, as in
    // the one-pass sums ([`evaluate_all_in_order`]): apart, its record is
    // all zeros; touching with an overlap that rounds to zero, its force is
    // left out on every path alike.
    for &entry in adjacency.pairs_of(b) {
        let (p, second) = pair_entry(entry);
        let r = &pair_records[p];
        if r.x == 0.0 {
            continue;
        }
        if second {
            fx -= r.fx;
            fy -= r.fy;
            torque -= r.arm_j;
        } else {
            fx += r.fx;
            fy += r.fy;
            torque -= r.arm_i;
        }
    }
    for &k in adjacency.walls_of(b) {
        let r = &wall_records[k as usize];
        if r.x == 0.0 {
            continue;
        }
        fx += r.fx;
        fy += r.fy;
        torque -= r.arm_i;
    }
    if let Some(k) = adjacency.intruder_contact_of(b) {
        let r = &intruder_records[k];
        fx += r.fx;
        fy += r.fy;
        torque -= r.arm_i;
    }
    GrainForce { fx, fy, torque }
}

/// The largest dimensionless overlap among the records of `pairs`, `walls`
/// and all intruder contacts, and its grain; a NaN wins (the reference of
/// the one-pass sums' largest).
#[cfg(test)]
pub fn largest_overlap(contacts: &ContactList, pairs: &[u32], walls: &[u32]) -> (f64, usize) {
    let mut best = (0.0, 0usize);
    let mut note = |x: f64, i: u32| {
        if x.is_nan() || x > best.0 {
            best = (x, i as usize);
        }
    };
    for &p in pairs {
        note(
            contacts.pair_records[p as usize].x,
            contacts.pairs[p as usize].0,
        );
    }
    for &k in walls {
        note(
            contacts.wall_records[k as usize].x,
            contacts.walls[k as usize].0,
        );
    }
    for (k, &i) in contacts.intruder.iter().enumerate() {
        note(contacts.intruder_records[k].x, i);
    }
    best
}

/// After a neighbor-list rebuild: the records of the contacts between two
/// sleeping grains (`awake` false for both), and of sleeping grains with a
/// wall, evaluated from the state the grains sleep in. Their δ_t is left as
/// it is: a sleeping grain's contacts kept their history when it fell
/// asleep, so these records are the ones it summed then.
pub(crate) fn evaluate_sleeping(
    g: &Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    awake: &[bool],
    (half, dt): (f64, f64),
) {
    for (p, &(i, j)) in contacts.pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        if awake[i] || awake[j] {
            continue;
        }
        let mut h = contacts.pair_history[p];
        contacts.pair_records[p] = pair_record(&GrainView::of(g), tables, i, j, &mut h, dt);
        contacts.pair_moved[p] = h.to_bits() != contacts.pair_history[p].to_bits();
    }
    for (k, &(i, w)) in contacts.walls.iter().enumerate() {
        let i = i as usize;
        if awake[i] {
            continue;
        }
        let mut h = contacts.wall_history[k];
        contacts.wall_records[k] =
            wall_record(&GrainView::of(g), tables, half, i, w as usize, &mut h, dt);
        contacts.wall_moved[k] = h.to_bits() != contacts.wall_history[k].to_bits();
    }
}

/// An upper bound of the elastic energy stored in `contacts` [J]: ½ κ(δ) δ²
/// per normal spring and ½ κ_t δ_t² per tangential one. For the cylinder
/// and hertz laws κ grows with δ, so this bounds ∫ F dδ.
pub(crate) fn elastic_energy_bound(
    g: &Particles,
    contacts: &ContactList,
    tables: &ContactTables,
    half: f64,
    intruder: &Intruder,
) -> f64 {
    let spring = |params: &PairParams, overlap: f64, history: f64| {
        let kn = params.normal_stiffness(overlap);
        0.5 * kn * overlap * overlap + 0.5 * params.tangential_ratio * kn * history.powi(2)
    };
    let mut e = 0.0;
    for (p, &(i, j)) in contacts.pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let d = ((g.x[i] - g.x[j]).powi(2) + (g.y[i] - g.y[j]).powi(2)).sqrt();
        let overlap = g.radius[i] + g.radius[j] - d;
        if overlap > 0.0 {
            let params = &tables.grain_grain[g.species[i] as usize][g.species[j] as usize];
            e += spring(params, overlap, contacts.pair_history[p]);
        }
    }
    for (p, &(i, w)) in contacts.walls.iter().enumerate() {
        let i = i as usize;
        let overlap = g.radius[i] - wall_distance(w as usize, half, g.x[i], g.y[i]);
        if overlap > 0.0 {
            let params = &tables.grain_wall[g.species[i] as usize];
            e += spring(params, overlap, contacts.wall_history[p]);
        }
    }
    for (p, &i) in contacts.intruder.iter().enumerate() {
        let i = i as usize;
        let d = ((g.x[i] - intruder.x).powi(2) + (g.y[i] - intruder.y).powi(2)).sqrt();
        let overlap = g.radius[i] + intruder.radius - d;
        if overlap > 0.0 {
            let params = &tables.grain_intruder[g.species[i] as usize];
            e += spring(params, overlap, contacts.intruder_history[p]);
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::packing::Rng;
    use crate::engine::scene::{Scene, SimConfig};
    use crate::engine::tables::contact_tables;

    /// Grains on a jittered lattice of about one diameter, some touching and
    /// most candidate pairs apart, with δ_t of every pair non-zero, walls
    /// and an intruder in reach; one grain's position is not a number.
    fn crowd() -> (Particles, ContactList, ContactTables, Intruder, f64) {
        let config = SimConfig::new(Scene::small(), 1e-3, 1);
        let (tables, _) = contact_tables(&config);
        let s = &config.scene;
        let radii = [s.small_diameter / 2.0, s.large_diameter / 2.0];
        let spacing = 1.02 * s.large_diameter;
        let side = 40;
        let half = 0.5 * side as f64 * spacing;
        let mut rng = Rng::new(3);
        let (mut x, mut y, mut species) = (vec![], vec![], vec![]);
        for k in 0..side * side {
            let jitter = |r: &mut Rng| 0.15 * spacing * (r.uniform() - 0.5);
            x.push(-half + (0.5 + (k % side) as f64) * spacing + jitter(&mut rng));
            y.push(-half + (0.5 + (k / side) as f64) * spacing + jitter(&mut rng));
            species.push((rng.uniform() < 0.5) as u8);
        }
        x[777] = f64::NAN;
        let mut g = Particles::at_rest(
            &x,
            &y,
            &species,
            radii,
            s.grain_thickness,
            s.grain_material.density,
        );
        for i in 0..g.len() {
            g.vx[i] = 1e-2 * (rng.uniform() - 0.5);
            g.vy[i] = 1e-2 * (rng.uniform() - 0.5);
            g.omega[i] = 3.0 * (rng.uniform() - 0.5);
        }
        let mut c = ContactList::default();
        for i in 0..g.len() {
            for j in i + 1..g.len() {
                let (dx, dy) = (x[i] - x[j], y[i] - y[j]);
                if (dx * dx + dy * dy).sqrt() < 2.5 * spacing || i == 777 && j < 790 {
                    c.pairs.push((i as u32, j as u32));
                }
            }
            for w in 0..4u8 {
                if wall_distance(w as usize, half, x[i], y[i]) < spacing {
                    c.walls.push((i as u32, w));
                }
            }
        }
        let intruder = Intruder {
            x: 0.0,
            y: 0.0,
            start_x: 0.0,
            v0: 2.7e-3,
            radius: 3.0 * spacing,
            mass: 1.0,
        };
        for i in 0..g.len() {
            if (x[i] * x[i] + y[i] * y[i]).sqrt() < 5.0 * spacing {
                c.intruder.push(i as u32);
            }
        }
        let history = |n: usize, rng: &mut Rng| -> Vec<f64> {
            (0..n).map(|_| 1e-6 * (rng.uniform() - 0.5)).collect()
        };
        c.pair_history = history(c.pairs.len(), &mut rng);
        c.wall_history = history(c.walls.len(), &mut rng);
        c.intruder_history = history(c.intruder.len(), &mut rng);
        c.pair_records = vec![ContactRecord::default(); c.pairs.len()];
        c.pair_moved = vec![false; c.pairs.len()];
        c.wall_records = vec![ContactRecord::default(); c.walls.len()];
        c.wall_moved = vec![false; c.walls.len()];
        c.intruder_records = vec![ContactRecord::default(); c.intruder.len()];
        (g, c, tables, intruder, half)
    }

    #[test]
    fn every_screen_answers_as_the_contact_test_at_contact() {
        // Pairs at their reach, a few ulps either side and a little more:
        // a reach² rounded otherwise than `Separation::apart` rounds it
        // would answer otherwise here. dx = −d and dy = 0 exactly.
        let radii: [f64; 2] = [1.5e-3, 2.0e-3];
        let (mut x, mut y, mut species, mut pairs) = (vec![], vec![], vec![], vec![]);
        for (row, (si, sj)) in [(0u8, 0u8), (0, 1), (1, 1)].into_iter().enumerate() {
            let reach = radii[si as usize] + radii[sj as usize];
            let near = [reach.next_down().next_down(), reach.next_down(), reach];
            let beyond = [reach.next_up(), reach.next_up().next_up()];
            let off = [reach * (1.0 - 1e-9), reach * (1.0 + 1e-9)];
            for d in near.into_iter().chain(beyond).chain(off) {
                let i = x.len() as u32;
                x.extend([0.0, d]);
                y.extend([0.1 * row as f64; 2]);
                species.extend([si, sj]);
                pairs.push((i, i + 1));
            }
        }
        let g = Particles::at_rest(&x, &y, &species, radii, 1e-3, 2500.0);
        let view = GrainView::of(&g);
        let mut reach2 = Vec::new();
        pair_reach2(&pairs, &g.radius, &mut reach2);
        let expected: Vec<bool> = pairs
            .iter()
            .map(|&(i, j)| Separation::of(&view, i as usize, j as usize).apart())
            .collect();
        assert!(expected.iter().any(|&a| a) && expected.iter().any(|&a| !a));
        // δ_t 0 for the apart pairs, kept for the others.
        let kept: Vec<f64> = expected
            .iter()
            .map(|&a| if a { 0.0 } else { 1.0 })
            .collect();
        for version in ["baseline", "avx2"] {
            let mut h = vec![1.0; pairs.len()];
            let mut apart = [false; SCREEN_CHUNK];
            if screen::apart_version(version, &view, (&pairs, &reach2), &mut h, &mut apart) {
                assert_eq!(&apart[..pairs.len()], &expected[..], "{version}");
                assert_eq!(h, kept, "{version}");
            }
        }
        // The listed screen: a run too short for the vector screen (pair
        // by pair) and a long one, pair 3 left out between them.
        let chunk: Vec<u32> = (0..pairs.len() as u32).filter(|&p| p != 3).collect();
        let mut h = vec![1.0; pairs.len()];
        let (mut touching, mut before) = ([0u16; SCREEN_CHUNK], [0.0; SCREEN_CHUNK]);
        let listed = (&pairs[..], &reach2[..], &mut h[..]);
        let count = screen::touching_listed(&view, listed, &chunk, &mut touching, &mut before);
        let found: Vec<u32> = touching[..count]
            .iter()
            .map(|&k| chunk[k as usize])
            .collect();
        let touching_expected: Vec<u32> = chunk
            .iter()
            .copied()
            .filter(|&p| !expected[p as usize])
            .collect();
        assert_eq!(found, touching_expected);
        for &p in &chunk {
            assert_eq!(h[p as usize], kept[p as usize], "pair {p}");
        }
        assert_eq!(h[3], 1.0, "a pair not listed is not screened");
    }

    #[test]
    fn every_version_of_the_screen_gives_the_same_bits() {
        let (g, c0, ..) = crowd();
        let view = GrainView::of(&g);
        // Every δ_t non-zero, or −0.0 (every ninth pair, so among apart
        // pairs, which must get +0.0, and touching ones, which keep it), so
        // that zeroing shows; chunk lengths that are and are not multiples
        // of four.
        let negative_zero = |k: usize| k % 9 == 4;
        let history: Vec<f64> = (0..c0.pairs.len())
            .map(|k| {
                if negative_zero(k) {
                    -0.0
                } else {
                    1e-7 * (k as f64 + 1.0)
                }
            })
            .collect();
        // Windows that start just before the first pair of the NaN grain.
        let nan_pair = c0.pairs.iter().position(|&(i, j)| i == 777 || j == 777);
        let start = nan_pair.expect("the NaN grain has pairs").saturating_sub(2);
        assert!(start + SCREEN_CHUNK <= c0.pairs.len());
        let mut reach2 = Vec::new();
        pair_reach2(&c0.pairs, &g.radius, &mut reach2);
        let run = |version: &str, len: usize| {
            let window = start..start + len;
            let (pairs, mut h) = (&c0.pairs[window.clone()], history[window.clone()].to_vec());
            let listed = (pairs, &reach2[window]);
            let mut apart = [false; SCREEN_CHUNK];
            let ran = screen::apart_version(version, &view, listed, &mut h, &mut apart);
            let bits: Vec<u64> = h.iter().map(|x| x.to_bits()).collect();
            ran.then_some((apart, bits))
        };
        let mut compared = 0;
        for len in [SCREEN_CHUNK, SCREEN_CHUNK - 1, 7, 3, 0] {
            let reference = run("baseline", len).expect("the baseline runs everywhere");
            let apart = reference.0[..len].iter().filter(|&&a| a).count();
            if len == SCREEN_CHUNK {
                assert!(apart > 0 && apart < len, "{apart} of {len} apart");
                let zero_apart =
                    |a: bool| (0..len).any(|k| negative_zero(start + k) && reference.0[k] == a);
                assert!(
                    zero_apart(true) && zero_apart(false),
                    "−0.0 apart and touching"
                );
            }
            if let Some(out) = run("avx2", len) {
                assert!(out == reference, "avx2, {len} pairs");
                compared += 1;
            }
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            assert!(compared >= 5, "{compared} comparisons");
        }
    }

    #[test]
    fn screening_the_pairs_gives_the_bits_of_evaluating_each() {
        let (g0, mut c0, tables, intruder, half) = crowd();
        // Some δ_t +0.0 and some −0.0, so that apart pairs both keep their
        // δ_t's bits (not moved) and change them (−0.0 becomes +0.0: moved).
        for (p, h) in c0.pair_history.iter_mut().enumerate() {
            match p % 5 {
                0 => *h = 0.0,
                1 => *h = -0.0,
                _ => {}
            }
        }
        // Stale records and flags, so that one left unwritten shows.
        let stale = ContactRecord {
            fx: 1.0,
            fy: 2.0,
            arm_i: 3.0,
            arm_j: 4.0,
            x: 5.0,
        };
        c0.pair_records.fill(stale);
        c0.wall_records.fill(stale);
        for (k, m) in c0.pair_moved.iter_mut().enumerate() {
            *m = k % 2 == 0;
        }
        // Several chunks, the last of them short.
        assert!(
            c0.pairs.len() > 4 * SCREEN_CHUNK && c0.pairs.len() % SCREEN_CHUNK != 0,
            "{} pairs",
            c0.pairs.len()
        );
        let dt = 3.2e-6;
        // The reference: each contact evaluated into its record, one at a
        // time, then each grain summing its records in list order.
        let mut r = c0.clone();
        let every = |n: usize| (0..n as u32).collect::<Vec<_>>();
        evaluate_pairs(&g0, &mut r, &tables, &every(c0.pairs.len()), dt);
        evaluate_walls(&g0, &mut r, &tables, half, &every(c0.walls.len()), dt);
        let drag_lift = evaluate_intruder(&g0, &mut r, &tables, &intruder, dt);
        let adjacency = Adjacency::build(g0.len(), &r);
        let sums: Vec<GrainForce> = (0..g0.len())
            .map(|i| sum_grain(&r, &adjacency, i))
            .collect();
        // A real mix: some pairs touch, most are apart; some moved, some not.
        let touching = r.pair_records.iter().filter(|p| p.x > 0.0).count();
        assert!(
            touching > 100 && touching < c0.pairs.len() / 2,
            "{touching} touching"
        );
        assert!(r.pair_moved.iter().any(|&m| m) && r.pair_moved.iter().any(|&m| !m));
        // The same bits, but any NaN for any NaN (grain 777's products).
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || a.is_nan() && b.is_nan();
        let record = |x: &ContactRecord| [x.fx, x.fy, x.arm_i, x.arm_j, x.x];
        let mut reach2 = Vec::new();
        pair_reach2(&c0.pairs, &g0.radius, &mut reach2);
        for keep_records in [true, false] {
            let (mut g, mut c) = (g0.clone(), c0.clone());
            let listed = (&mut c, &reach2[..]);
            let out =
                evaluate_all_in_order(&mut g, listed, &tables, &intruder, (half, dt), keep_records);
            assert_eq!(format!("{:?}", out.0), format!("{drag_lift:?}"));
            let all_pairs = every(c0.pairs.len());
            let all_walls = every(c0.walls.len());
            assert_eq!(
                format!("{:?}", out.1),
                format!("{:?}", largest_overlap(&r, &all_pairs, &all_walls))
            );
            for (i, f) in sums.iter().enumerate() {
                let at = format!("grain {i}, keep_records {keep_records}");
                assert!(same(g.fx[i], f.fx), "x force of {at}");
                assert!(same(g.fy[i], f.fy), "y force of {at}");
                assert!(same(g.torque[i], f.torque), "torque of {at}");
            }
            // Each slot of one kind of contact: its δ_t, and with records
            // kept its record and moved flag, against the reference's.
            type Slots<'a> = (&'a [f64], &'a [ContactRecord], &'a [bool]);
            let compare = |kind: &str, ours: Slots, theirs: Slots| {
                for k in 0..theirs.0.len() {
                    let at = format!("{kind} {k}, keep_records {keep_records}");
                    assert!(same(ours.0[k], theirs.0[k]), "δ_t of {at}");
                    if keep_records {
                        let (a, b) = (record(&ours.1[k]), record(&theirs.1[k]));
                        assert!(
                            a.iter().zip(&b).all(|(&x, &y)| same(x, y)),
                            "record of {at}"
                        );
                        assert_eq!(ours.2[k], theirs.2[k], "moved flag of {at}");
                    }
                }
            };
            fn pairs(l: &ContactList) -> Slots<'_> {
                (&l.pair_history, &l.pair_records, &l.pair_moved)
            }
            fn walls(l: &ContactList) -> Slots<'_> {
                (&l.wall_history, &l.wall_records, &l.wall_moved)
            }
            compare("pair", pairs(&c), pairs(&r));
            compare("wall", walls(&c), walls(&r));
        }
    }

    #[test]
    fn the_contact_law_four_pairs_at_a_time_gives_the_bits_of_one_at_a_time() {
        use crate::engine::contact_law::{contact_force, ContactLaw};
        use crate::engine::variants::CoulombTest;
        use std::cmp::Ordering::Less;
        let (mut g, c0, ..) = crowd();
        // Species drawn apart from the radii (the law takes its radii from
        // the grains and only its constants by species), so that pairs of
        // each species pair touch: the crowd's grains are 1.02 large
        // diameters apart, so only two large grains touch, and every
        // touching pair would be (1, 1).
        for (i, s) in g.species.iter_mut().enumerate() {
            *s = (((i as u64 * 2_654_435_761) >> 7) & 1) as u8;
        }
        let view = GrainView::of(&g);
        // The touching pairs, the NaN grain's among them (NaN is not apart).
        let touching: Vec<usize> = (0..c0.pairs.len())
            .filter(|&p| {
                let (i, j) = (c0.pairs[p].0 as usize, c0.pairs[p].1 as usize);
                let (dx, dy) = (g.x[i] - g.x[j], g.y[i] - g.y[j]);
                let reach = g.radius[i] + g.radius[j];
                let d2 = dx * dx + dy * dy;
                matches!(d2.partial_cmp(&(reach * reach)), Some(Less) | None)
            })
            .collect();
        assert!(touching.len() > 100, "{} touching", touching.len());
        assert!(touching
            .iter()
            .any(|&p| c0.pairs[p].0 == 777 || c0.pairs[p].1 == 777));
        // Every species pair, in both orders, among them.
        for species in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert!(
                touching.iter().any(|&p| {
                    let (i, j) = c0.pairs[p];
                    (g.species[i as usize], g.species[j as usize]) == species
                }),
                "no touching pair of species {species:?}"
            );
        }
        // Every third δ_t far beyond any Coulomb cap, the others far below
        // it, some of those −0.0.
        let history: Vec<f64> = (0..c0.pairs.len())
            .map(|p| match p % 3 {
                0 => 1e-2 * (1.0 + p as f64 * 1e-3) * if p % 2 == 0 { 1.0 } else { -1.0 },
                _ if p % 7 == 0 => -0.0,
                _ => 1e-10 * (p as f64 - 5000.0),
            })
            .collect();
        let dt = 3.2e-6;
        // Whether pair p slides, by `contact_force` itself.
        let slides = |tables: &ContactTables, p: usize| {
            let (i, j) = (c0.pairs[p].0 as usize, c0.pairs[p].1 as usize);
            let (dx, dy) = (g.x[i] - g.x[j], g.y[i] - g.y[j]);
            let d = (dx * dx + dy * dy).sqrt();
            let (nx, ny) = (dx / d, dy / d);
            let (dvx, dvy) = (g.vx[i] - g.vx[j], g.vy[i] - g.vy[j]);
            let vn = dvx * nx + dvy * ny;
            let vt = -dvx * ny + dvy * nx - (g.omega[i] * g.radius[i] + g.omega[j] * g.radius[j]);
            let params = &tables.grain_grain[g.species[i] as usize][g.species[j] as usize];
            let overlap = g.radius[i] + g.radius[j] - d;
            contact_force(params, overlap, vn, vt, &mut history[p].clone(), dt).sliding
        };
        // The same bits, but any NaN for any NaN (Rust does not fix a NaN's
        // sign or payload, and the NaN grain's products have two NaNs).
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| x.to_bits() == y.to_bits() || x.is_nan() && y.is_nan())
        };
        for law in ContactLaw::ALL {
            for &coulomb in CoulombTest::ALL {
                let mut config = SimConfig::new(Scene::small(), 1e-3, 1);
                config.numerics.law = law;
                config.model.coulomb = coulomb;
                let (mut tables, _) = contact_tables(&config);
                // Each species pair's constants told apart from the others',
                // (0, 1) from (1, 0) too, so that a lane that took another
                // pair's constants would not give the same bits.
                for (k, p) in tables.grain_grain.iter_mut().flatten().enumerate() {
                    let by = 1.0 + 0.125 * k as f64;
                    p.x_per_overlap *= by;
                    p.cylinder_prefactor *= by;
                    p.hooke_stiffness *= by;
                    p.hertz_prefactor *= by;
                    p.normal_damping *= by;
                    p.tangential_ratio *= by;
                    p.friction *= by;
                    p.tangential_damping *= by;
                }
                // Groups of four with both a sliding and a sticking pair:
                // the blend, not only the shortcut when no lane slides.
                let mixed = touching.chunks_exact(4).any(|four| {
                    let sliding = four.iter().filter(|&&p| slides(&tables, p)).count();
                    sliding > 0 && sliding < 4
                });
                assert!(
                    mixed,
                    "{law}, {coulomb:?}: no group mixes sliding and sticking"
                );
                for len in [touching.len(), 13, 8, 3, 0] {
                    let run = |vectors: bool| {
                        let mut h = history.clone();
                        let mut records = vec![ContactRecord::default(); len];
                        let contact = |k: usize| touching[k];
                        let slots = (&c0.pairs[..], &mut h[..]);
                        let out = &mut records[..];
                        let (v, t) = (&view, &tables);
                        let in_fours = if vectors {
                            lanes::touching_records(v, t, dt, slots, contact, out)
                        } else {
                            lanes::one_at_a_time(v, t, dt, slots, contact, out, 0);
                            0
                        };
                        let fields: Vec<f64> = records
                            .iter()
                            .flat_map(|r| [r.fx, r.fy, r.arm_i, r.arm_j, r.x])
                            .collect();
                        (fields, h, in_fours)
                    };
                    let (reference, out) = (run(false), run(true));
                    assert!(
                        same(&out.0, &reference.0),
                        "records, {law}, {coulomb:?}, {len}"
                    );
                    assert!(same(&out.1, &reference.1), "δ_t, {law}, {coulomb:?}, {len}");
                    // Where the CPU has AVX2, the lanes made every whole four.
                    #[cfg(target_arch = "x86_64")]
                    if std::arch::is_x86_feature_detected!("avx2") {
                        assert_eq!(out.2, len - len % 4, "{law}, {coulomb:?}, {len}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_awake_grains_pass_keeps_what_evaluating_each_listed_contact_keeps() {
        let n = crowd().0.len();
        // Awake in small patches, so that pairs join awake and sleeping
        // grains and the listed pairs break into short runs; in two large
        // patches (long runs of consecutive pairs); and everyone awake.
        let patches: Vec<bool> = (0..n).map(|i| (i / 40 / 5 + i % 40 / 5) % 3 != 0).collect();
        let halves: Vec<bool> = (0..n).map(|i| i < n / 3 || i >= 2 * n / 3).collect();
        for awake in [patches, halves, vec![true; n]] {
            for keep_all in [true, false] {
                awake_pass_against_each_contact(&awake, keep_all);
            }
        }
    }

    /// [`evaluate_awake_in_order`] with `awake` grains against evaluating
    /// each listed contact and summing each awake grain's records.
    fn awake_pass_against_each_contact(awake: &[bool], keep_all: bool) {
        let (g0, mut c0, tables, intruder, half) = crowd();
        let dt = 3.2e-6;
        // −0.0 among apart and touching pairs: an apart one must get +0.0
        // and count as moved.
        for (p, h) in c0.pair_history.iter_mut().enumerate() {
            if p % 9 == 4 {
                *h = -0.0;
            }
        }
        // Records and moved flags left from an earlier step, which an apart
        // pair must clear where they are kept.
        let stale = ContactRecord {
            fx: 1.0,
            fy: 2.0,
            arm_i: 3.0,
            arm_j: 4.0,
            x: 0.5,
        };
        c0.pair_records.fill(stale);
        c0.pair_moved.fill(false);
        let n = g0.len();
        let awake_list: Vec<u32> = (0..n as u32).filter(|&i| awake[i as usize]).collect();
        let pair_list: Vec<u32> = (0..c0.pairs.len() as u32)
            .filter(|&p| {
                let (i, j) = c0.pairs[p as usize];
                awake[i as usize] || awake[j as usize]
            })
            .collect();
        let sleeping_side = |p: usize| {
            let (i, j) = c0.pairs[p];
            !(awake[i as usize] && awake[j as usize])
        };
        // Every listed pair with a sleeping grain, and some of two awake
        // grains, as a partner woken since its listing leaves them.
        let woken_since = |p: usize| p % 5 == 1;
        let boundary_list: Vec<u32> = pair_list
            .iter()
            .copied()
            .filter(|&p| sleeping_side(p as usize) || woken_since(p as usize))
            .collect();
        let wall_list: Vec<u32> = (0..c0.walls.len() as u32)
            .filter(|&k| awake[c0.walls[k as usize].0 as usize])
            .collect();
        assert!(pair_list.len() > 2 * SCREEN_CHUNK);
        // The runs of consecutive listed pairs, long and short, that the
        // screen takes in two ways.
        let runs = pair_list.chunk_by(|a, b| b == &(a + 1)).map(<[u32]>::len);
        let all_awake = awake.iter().all(|&a| a);
        if !all_awake {
            assert!(pair_list.len() < c0.pairs.len());
            assert!(runs.clone().any(|l| l < 16) && runs.clone().any(|l| l >= 16));
        }

        let (mut g, mut c) = (g0.clone(), c0.clone());
        for i in (0..n).filter(|&i| !awake[i]) {
            (g.fx[i], g.fy[i], g.torque[i]) = (7.0, 8.0, 9.0);
        }
        let mut reach2 = Vec::new();
        pair_reach2(&c.pairs, &g.radius, &mut reach2);
        let out = evaluate_awake_in_order(
            &mut g,
            (&mut c, &reach2),
            &tables,
            &intruder,
            (awake, &awake_list[..]),
            (&pair_list[..], &boundary_list[..], &wall_list[..]),
            (half, dt, keep_all),
        );

        // Each listed contact evaluated into its record, then each awake
        // grain summing its records in list order.
        let mut r = c0.clone();
        evaluate_pairs(&g0, &mut r, &tables, &pair_list, dt);
        evaluate_walls(&g0, &mut r, &tables, half, &wall_list, dt);
        let drag_lift = evaluate_intruder(&g0, &mut r, &tables, &intruder, dt);
        assert_eq!(format!("{:?}", out.0), format!("{drag_lift:?}"));
        assert_eq!(
            format!("{:?}", out.1),
            format!("{:?}", largest_overlap(&r, &pair_list, &wall_list))
        );
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || a.is_nan() && b.is_nan();
        let record = |x: &ContactRecord| [x.fx, x.fy, x.arm_i, x.arm_j, x.x];
        let mut written_on_both_awake = false;
        for &p in &pair_list {
            let p = p as usize;
            let at = format!("pair {p}, keep_all {keep_all}, all awake {all_awake}");
            assert!(same(c.pair_history[p], r.pair_history[p]), "δ_t of {at}");
            let (a, b) = (record(&c.pair_records[p]), record(&r.pair_records[p]));
            let same_record = a.iter().zip(&b).all(|(&x, &y)| same(x, y));
            if keep_all || sleeping_side(p) {
                assert!(same_record, "record of {at}");
            } else {
                // Between sleep checks no one reads the record of two awake
                // grains: left as it was, or cleared if the pair is in the
                // boundary list.
                let zero = record(&ContactRecord::default());
                let cleared = woken_since(p) && a == zero;
                written_on_both_awake |= a != record(&stale) && !cleared;
            }
            if keep_all {
                assert_eq!(c.pair_moved[p], r.pair_moved[p], "moved flag of {at}");
            } else {
                assert!(!c.pair_moved[p], "moved flag of {at} written");
            }
        }
        assert!(!written_on_both_awake, "records kept that no one reads");
        if keep_all {
            assert!(pair_list
                .iter()
                .any(
                    |&p| c0.pair_history[p as usize].to_bits() == (-0.0f64).to_bits()
                        && c.pair_moved[p as usize]
                ));
        }
        let adjacency = Adjacency::build(n, &r);
        for (i, &is_awake) in awake.iter().enumerate() {
            let f = if is_awake {
                sum_grain(&r, &adjacency, i)
            } else {
                GrainForce {
                    fx: 7.0,
                    fy: 8.0,
                    torque: 9.0,
                }
            };
            assert!(
                same(g.fx[i], f.fx) && same(g.fy[i], f.fy),
                "force on grain {i}"
            );
            assert!(same(g.torque[i], f.torque), "torque on grain {i}");
        }
    }
}
