//! Contact forces in two passes (docs/model.md): each candidate contact is
//! evaluated once into its own record, then each grain sums the records of
//! its contacts in the fixed order of the contact lists (grain pairs, then
//! walls, then the intruder). Because no two work items write the same
//! slot, the sums are the same bits whatever the thread count, and a contact
//! between two sleeping grains keeps a record that is still exact.

use super::contact_law::{contact_force, PairParams};
use super::contacts::{pair_entry, Adjacency, ContactList, ContactRecord, GrainForce};
use super::neighbors::{wall_distance, WALL_NORMALS};
use super::parallel::{Slots, Threads};
use super::particles::{Intruder, Particles};
use super::tables::ContactTables;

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
    #[inline(always)]
    fn of(g: &'a Particles) -> GrainView<'a> {
        let n = g.len();
        GrainView {
            x: &g.x[..n],
            y: &g.y[..n],
            vx: &g.vx[..n],
            vy: &g.vy[..n],
            omega: &g.omega[..n],
            radius: &g.radius[..n],
            species: &g.species[..n],
        }
    }
}

/// Evaluate the contacts `list` (indices into one contact list) with
/// `evaluate(k, δ_t)`, which returns contact k's record and advances its
/// δ_t: each contact's record, δ_t, and whether δ_t changed.
fn evaluate_listed(
    list: &[u32],
    (history, records, moved): (&mut [f64], &mut [ContactRecord], &mut [bool]),
    threads: &Threads,
    evaluate: impl Fn(usize, &mut f64) -> ContactRecord + Sync + Send,
) {
    let history = Slots::new(history);
    let records = Slots::new(records);
    let moved = Slots::new(moved);
    threads.for_ranges(list.len(), |start, end| {
        for &k in &list[start..end] {
            let k = k as usize;
            // Safety: `list` holds each contact once; only this item touches slot k.
            let before = unsafe { history.get(k) };
            let mut h = before;
            let record = evaluate(k, &mut h);
            unsafe {
                history.set(k, h);
                records.set(k, record);
                moved.set(k, h.to_bits() != before.to_bits());
            }
        }
    });
}

/// Evaluate the grain pairs `list` (indices into `contacts.pairs`).
pub(crate) fn evaluate_pairs(
    g: &Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    list: &[u32],
    dt: f64,
    threads: &Threads,
) {
    let pairs = &contacts.pairs;
    let slots = (
        &mut contacts.pair_history[..],
        &mut contacts.pair_records[..],
        &mut contacts.pair_moved[..],
    );
    let view = GrainView::of(g);
    evaluate_listed(list, slots, threads, |p, h| {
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
    let dx = g.x[i] - g.x[j];
    let dy = g.y[i] - g.y[j];
    let reach = g.radius[i] + g.radius[j];
    let d2 = dx * dx + dy * dy;
    if d2 >= reach * reach {
        *history = 0.0;
        return ContactRecord::default();
    }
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

/// Evaluate the grain–wall contacts `list` (indices into `contacts.walls`).
pub(crate) fn evaluate_walls(
    g: &Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    half: f64,
    list: &[u32],
    dt: f64,
    threads: &Threads,
) {
    let walls = &contacts.walls;
    let slots = (
        &mut contacts.wall_history[..],
        &mut contacts.wall_records[..],
        &mut contacts.wall_moved[..],
    );
    let view = GrainView::of(g);
    evaluate_listed(list, slots, threads, |k, h| {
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
    contacts: &mut ContactList,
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
        } = &mut *g;
        let view = GrainView {
            x: &x[..n],
            y: &y[..n],
            vx: &vx[..n],
            vy: &vy[..n],
            omega: &omega[..n],
            radius: &radius[..n],
            species: &species[..n],
        };
        let (fx, fy, torque) = (&mut fx[..n], &mut fy[..n], &mut torque[..n]);
        let pairs = &contacts.pairs;
        let history = &mut contacts.pair_history[..pairs.len()];
        for (p, (&(i, j), h)) in pairs.iter().zip(history.iter_mut()).enumerate() {
            let (i, j) = (i as usize, j as usize);
            let before = *h;
            let r = pair_record(&view, tables, i, j, h, dt);
            if keep_records {
                contacts.pair_moved[p] = h.to_bits() != before.to_bits();
                contacts.pair_records[p] = r;
            }
            if r.x == 0.0 {
                // Apart: the record is all zeros, and adding zeros changes nothing.
                continue;
            }
            note(r.x, i);
            fx[i] += r.fx;
            fy[i] += r.fy;
            torque[i] -= r.arm_i;
            fx[j] -= r.fx;
            fy[j] -= r.fy;
            torque[j] -= r.arm_j;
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

/// The contacts of the awake grains evaluated and summed in one pass on one
/// thread: the pairs of `pair_list`, then the wall contacts of `wall_list`,
/// then every intruder contact, each record added to the awake grains it
/// belongs to as it is made. An awake grain's contacts are all listed, and
/// `pair_list` is sorted, so each awake grain adds its records in the order
/// of the contact lists: the additions of [`sum_grain`], so the same bits.
/// The awake grains' forces are overwritten; a sleeping grain's are not
/// touched (it sums its records afterwards, see `World::sum_sleeping`).
/// Every record, δ_t and moved flag is kept, as [`evaluate_pairs`] keeps
/// them. Returns (drag, lift) [N] and the largest overlap as
/// [`largest_overlap`] finds it.
pub(crate) fn evaluate_awake_in_order(
    g: &mut Particles,
    contacts: &mut ContactList,
    tables: &ContactTables,
    intruder: &Intruder,
    (awake, awake_list): (&[bool], &[u32]),
    (pair_list, wall_list): (&[u32], &[u32]),
    (half, dt): (f64, f64),
) -> ((f64, f64), (f64, usize)) {
    debug_assert!(pair_list.windows(2).all(|w| w[0] < w[1]));
    let mut best = (0.0, 0usize);
    let mut note = |x: f64, i: usize| {
        if x.is_nan() || x > best.0 {
            best = (x, i);
        }
    };
    let n = g.len();
    let awake = &awake[..n];
    for &b in awake_list {
        let b = b as usize;
        g.fx[b] = 0.0;
        g.fy[b] = 0.0;
        g.torque[b] = 0.0;
    }
    {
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
        } = &mut *g;
        let view = GrainView {
            x: &x[..n],
            y: &y[..n],
            vx: &vx[..n],
            vy: &vy[..n],
            omega: &omega[..n],
            radius: &radius[..n],
            species: &species[..n],
        };
        let (fx, fy, torque) = (&mut fx[..n], &mut fy[..n], &mut torque[..n]);
        for &p in pair_list {
            let p = p as usize;
            let (i, j) = contacts.pairs[p];
            let (i, j) = (i as usize, j as usize);
            let before = contacts.pair_history[p];
            let mut h = before;
            let r = pair_record(&view, tables, i, j, &mut h, dt);
            contacts.pair_history[p] = h;
            contacts.pair_moved[p] = h.to_bits() != before.to_bits();
            contacts.pair_records[p] = r;
            note(r.x, i);
            if r.x == 0.0 {
                // Apart: the record is all zeros, and adding zeros changes nothing.
                continue;
            }
            if awake[i] {
                fx[i] += r.fx;
                fy[i] += r.fy;
                torque[i] -= r.arm_i;
            }
            if awake[j] {
                fx[j] -= r.fx;
                fy[j] -= r.fy;
                torque[j] -= r.arm_j;
            }
        }
        for &k in wall_list {
            let k = k as usize;
            let (i, w) = (contacts.walls[k].0 as usize, contacts.walls[k].1 as usize);
            let before = contacts.wall_history[k];
            let mut h = before;
            let r = wall_record(&view, tables, half, i, w, &mut h, dt);
            contacts.wall_history[k] = h;
            contacts.wall_moved[k] = h.to_bits() != before.to_bits();
            contacts.wall_records[k] = r;
            note(r.x, i);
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
        note(r.x, i);
        // No grain near the intruder sleeps; were one to, it would sum its
        // records with the sleeping grains, as before.
        if awake[i] {
            g.fx[i] += r.fx;
            g.fy[i] += r.fy;
            g.torque[i] -= r.arm_i;
        }
    }
    ((drag, lift), best)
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
    for &entry in adjacency.pairs_of(b) {
        let (p, second) = pair_entry(entry);
        let r = &pair_records[p];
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
/// and all intruder contacts, and its grain; a NaN wins.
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
