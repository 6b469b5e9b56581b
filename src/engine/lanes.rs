//! The grain–grain contact law on several touching pairs at once.
//!
//! A touching pair's record is one long chain of dependent operations, two
//! square roots and three divisions among them (the distance, the normal,
//! the cylinder fit's quotient, √κ_n), so one scalar pair after another
//! leaves the CPU waiting on that chain for most of the force pass. Here
//! four pairs (AVX2) go through the chain side by side, each operation one
//! vector instruction, each branch of the law a blend.
//! Each lane does the operations of [`pair_record`] on its pair in the same
//! order (IEEE division and square root are correctly rounded in every
//! lane, and no multiply–add is fused), so a record and its δ_t are the
//! same bits as one pair at a time; a test in `forces.rs` holds the lanes
//! to that.

use super::contacts::ContactRecord;
use super::forces::{pair_record, GrainView};
use super::tables::ContactTables;

/// Evaluate the touching pairs `pairs[c]` for c = `contact(k)`, k in
/// `0..records.len()`, into `records[k]`, advancing their δ_t `history[c]`
/// as [`pair_record`] does. The pairs must touch (an apart pair's record
/// would not be zeros) and the contacts must be distinct. Returns how many
/// of the records were made four at a time (none on a CPU without AVX2).
#[inline(always)]
pub(crate) fn touching_records(
    g: &GrainView,
    tables: &ContactTables,
    dt: f64,
    (pairs, history): (&[(u32, u32)], &mut [f64]),
    contact: impl Fn(usize) -> usize,
    records: &mut [ContactRecord],
) -> usize {
    #[cfg(target_arch = "x86_64")]
    let whole = vector::touching_records(g, tables, dt, (pairs, history), &contact, records);
    #[cfg(not(target_arch = "x86_64"))]
    let whole = 0;
    one_at_a_time(g, tables, dt, (pairs, history), contact, records, whole);
    whole
}

/// [`touching_records`] one pair at a time from record `from` on (the
/// version every CPU runs, and the reference of the test).
#[inline(always)]
pub(crate) fn one_at_a_time(
    g: &GrainView,
    tables: &ContactTables,
    dt: f64,
    (pairs, history): (&[(u32, u32)], &mut [f64]),
    contact: impl Fn(usize) -> usize,
    records: &mut [ContactRecord],
    from: usize,
) {
    for (k, record) in records.iter_mut().enumerate().skip(from) {
        let c = contact(k);
        let (i, j) = (pairs[c].0 as usize, pairs[c].1 as usize);
        *record = pair_record(g, tables, i, j, &mut history[c], dt);
    }
}

#[cfg(target_arch = "x86_64")]
mod vector {
    use super::super::contact_law::{ContactLaw, PairParams, P1, P2, P3, Q1, Q2};
    use super::super::contacts::ContactRecord;
    use super::super::forces::GrainView;
    use super::super::tables::ContactTables;
    use super::super::variants::CoulombTest;
    use std::arch::x86_64::*;

    /// The AVX2 version on the leading whole groups of `records`, if the
    /// CPU has AVX2; returns how many records it made (the rest are left).
    #[inline(always)]
    pub(super) fn touching_records(
        g: &GrainView,
        tables: &ContactTables,
        dt: f64,
        slots: (&[(u32, u32)], &mut [f64]),
        contact: &impl Fn(usize) -> usize,
        records: &mut [ContactRecord],
    ) -> usize {
        if std::arch::is_x86_feature_detected!("avx2") {
            let whole = records.len() - records.len() % LANES;
            // Safety: the CPU has AVX2.
            unsafe { groups_avx2(g, tables, dt, slots, contact, &mut records[..whole]) };
            whole
        } else {
            0
        }
    }

    #[target_feature(enable = "avx2")]
    unsafe fn groups_avx2(
        g: &GrainView,
        tables: &ContactTables,
        dt: f64,
        slots: (&[(u32, u32)], &mut [f64]),
        contact: &impl Fn(usize) -> usize,
        records: &mut [ContactRecord],
    ) {
        // Safety: the CPU has AVX2 (this function's contract).
        unsafe { groups::<Avx2>(g, tables, dt, slots, contact, records) }
    }

    /// Pairs side by side: four f64 fill an AVX2 register. (Eight lanes of
    /// AVX-512 measured no faster on Zen 5: filling the lanes from the
    /// grains' fields, one load at a time, costs as much as the chain. On
    /// Zen 4, eight lanes as one AVX-512 register or as two AVX2 ones were
    /// slower still, by 7 to 30 % on the contacts of a packed paper state:
    /// the loop is bound by its instructions, not by the chain's latency.)
    const LANES: usize = 4;

    /// The operations the law needs, on a vector of f64 lanes. Every
    /// function is unsafe: the CPU must have the vector's features, and
    /// the functions are only inlined where they are enabled.
    trait Lanes: Copy {
        type Mask: Copy;
        unsafe fn splat(v: f64) -> Self;
        /// The lanes of `v` at the indices `at` (`LANES` of them).
        unsafe fn at(v: &[f64], at: &[usize; LANES]) -> Self;
        unsafe fn load(v: &[f64; LANES]) -> Self;
        unsafe fn store(self, v: &mut [f64; LANES]);
        unsafe fn add(self, b: Self) -> Self;
        unsafe fn sub(self, b: Self) -> Self;
        unsafe fn mul(self, b: Self) -> Self;
        unsafe fn div(self, b: Self) -> Self;
        unsafe fn sqrt(self) -> Self;
        /// −v (the sign bit flipped, as `-x` does).
        unsafe fn neg(self) -> Self;
        unsafe fn abs(self) -> Self;
        /// 1 with the sign bit of v (`1f64.copysign(v)`).
        unsafe fn one_with_sign(self) -> Self;
        /// `self > b` (false if either is NaN).
        unsafe fn gt(self, b: Self) -> Self::Mask;
        /// `!(self <= b)` (true if either is NaN).
        unsafe fn not_le(self, b: Self) -> Self::Mask;
        unsafe fn is_nan(self) -> Self::Mask;
        /// Which entry of a [`BySpecies`] table each lane takes: entry
        /// 2 s_i + s_j for the species (0 or 1) of the lane's two grains.
        type Pick: Copy;
        unsafe fn species_pick(si: [u8; LANES], sj: [u8; LANES]) -> Self::Pick;
        /// Each lane's entry of `table`.
        unsafe fn pick(table: &BySpecies, at: Self::Pick) -> Self;
        /// `if mask { yes } else { no }` lane by lane.
        unsafe fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;
        unsafe fn any(mask: Self::Mask) -> bool;
    }

    /// [`LANES`] lanes of AVX2.
    #[derive(Clone, Copy)]
    struct Avx2(__m256d);

    /// The lane-by-lane binary operations of a vector type, by intrinsic.
    macro_rules! arithmetic {
        ($vector:ident: $($name:ident $intrinsic:ident),+) => {$(
            #[inline(always)]
            unsafe fn $name(self, b: Self) -> Self {
                unsafe { $vector($intrinsic(self.0, b.0)) }
            }
        )+};
    }

    // Safety of the unsafe blocks in these impls: each function's contract
    // (the CPU has the features, so the intrinsics may run).
    #[allow(unused_unsafe)]
    impl Lanes for Avx2 {
        type Mask = __m256d;
        #[inline(always)]
        unsafe fn splat(v: f64) -> Self {
            unsafe { Avx2(_mm256_set1_pd(v)) }
        }
        #[inline(always)]
        unsafe fn at(v: &[f64], at: &[usize; LANES]) -> Self {
            unsafe { Avx2(_mm256_set_pd(v[at[3]], v[at[2]], v[at[1]], v[at[0]])) }
        }
        #[inline(always)]
        unsafe fn load(v: &[f64; LANES]) -> Self {
            unsafe { Avx2(_mm256_loadu_pd(v.as_ptr())) }
        }
        #[inline(always)]
        unsafe fn store(self, v: &mut [f64; LANES]) {
            unsafe { _mm256_storeu_pd(v.as_mut_ptr(), self.0) }
        }
        arithmetic!(Avx2: add _mm256_add_pd, sub _mm256_sub_pd, mul _mm256_mul_pd, div _mm256_div_pd);
        #[inline(always)]
        unsafe fn sqrt(self) -> Self {
            unsafe { Avx2(_mm256_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        unsafe fn neg(self) -> Self {
            unsafe { Avx2(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
        #[inline(always)]
        unsafe fn abs(self) -> Self {
            unsafe { Avx2(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
        }
        #[inline(always)]
        unsafe fn one_with_sign(self) -> Self {
            unsafe {
                let sign = _mm256_and_pd(self.0, _mm256_set1_pd(-0.0));
                Avx2(_mm256_or_pd(sign, _mm256_set1_pd(1.0)))
            }
        }
        #[inline(always)]
        unsafe fn gt(self, b: Self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, b.0) }
        }
        #[inline(always)]
        unsafe fn not_le(self, b: Self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_NLE_UQ>(self.0, b.0) }
        }
        #[inline(always)]
        unsafe fn is_nan(self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0) }
        }
        /// The two 32-bit halves of each lane's entry, for
        /// `_mm256_permutevar8x32_epi32`.
        type Pick = __m256i;
        #[inline(always)]
        unsafe fn species_pick(si: [u8; LANES], sj: [u8; LANES]) -> __m256i {
            let k = |l: usize| 2 * (2 * i32::from(si[l]) + i32::from(sj[l]));
            let (a, b, c, d) = (k(0), k(1), k(2), k(3));
            unsafe { _mm256_setr_epi32(a, a + 1, b, b + 1, c, c + 1, d, d + 1) }
        }
        #[inline(always)]
        unsafe fn pick(table: &BySpecies, at: __m256i) -> Self {
            unsafe {
                let t = _mm256_loadu_si256(table.as_ptr().cast());
                Avx2(_mm256_castsi256_pd(_mm256_permutevar8x32_epi32(t, at)))
            }
        }
        #[inline(always)]
        unsafe fn select(mask: __m256d, yes: Self, no: Self) -> Self {
            unsafe { Avx2(_mm256_blendv_pd(no.0, yes.0, mask)) }
        }
        #[inline(always)]
        unsafe fn any(mask: __m256d) -> bool {
            unsafe { _mm256_movemask_pd(mask) != 0 }
        }
    }

    /// A constant of the law for each species pair: entry 2 s_i + s_j
    /// holds that constant of `tables.grain_grain[s_i][s_j]`.
    type BySpecies = [f64; 4];

    /// The constants of the law a group needs, by species pair, so that a
    /// group picks its pairs' by one permutation of a table each, instead
    /// of four loads per constant (every f64 constant of [`PairParams`]:
    /// one added there belongs here too, and in the test of the lanes,
    /// which sets each pair's apart).
    struct LawConstants {
        x_per_overlap: BySpecies,
        cylinder_prefactor: BySpecies,
        hooke_stiffness: BySpecies,
        hertz_prefactor: BySpecies,
        normal_damping: BySpecies,
        tangential_ratio: BySpecies,
        friction: BySpecies,
        tangential_damping: BySpecies,
    }

    impl LawConstants {
        #[inline(always)]
        fn of(tables: &ContactTables) -> LawConstants {
            let t = &tables.grain_grain;
            let lanes =
                |f: fn(&PairParams) -> f64| [t[0][0], t[0][1], t[1][0], t[1][1]].map(|p| f(&p));
            LawConstants {
                x_per_overlap: lanes(|p| p.x_per_overlap),
                cylinder_prefactor: lanes(|p| p.cylinder_prefactor),
                hooke_stiffness: lanes(|p| p.hooke_stiffness),
                hertz_prefactor: lanes(|p| p.hertz_prefactor),
                normal_damping: lanes(|p| p.normal_damping),
                tangential_ratio: lanes(|p| p.tangential_ratio),
                friction: lanes(|p| p.friction),
                tangential_damping: lanes(|p| p.tangential_damping),
            }
        }
    }

    /// The records of `records.len()` (a multiple of [`LANES`]) pairs,
    /// [`LANES`] at a time.
    #[inline(always)]
    unsafe fn groups<V: Lanes>(
        g: &GrainView,
        tables: &ContactTables,
        dt: f64,
        (pairs, history): (&[(u32, u32)], &mut [f64]),
        contact: &impl Fn(usize) -> usize,
        records: &mut [ContactRecord],
    ) {
        debug_assert_eq!(records.len() % LANES, 0);
        let n = g.x.len();
        let g = &g.cut(n);
        let history = &mut history[..pairs.len()];
        // One law and one Coulomb test for every pair, as `contact_tables`
        // builds them, so a group needs no branch on either.
        let first = &tables.grain_grain[0][0];
        let (law, coulomb) = (first.law, first.coulomb);
        assert!(
            tables
                .grain_grain
                .iter()
                .flatten()
                .all(|p| p.law == law && p.coulomb == coulomb),
            "grain pairs under more than one law"
        );
        let constants = LawConstants::of(tables);
        for (group, out) in records.chunks_exact_mut(LANES).enumerate() {
            let mut c = [0usize; LANES];
            let (mut i, mut j) = ([0usize; LANES], [0usize; LANES]);
            let mut h = [0.0; LANES];
            for l in 0..LANES {
                c[l] = contact(LANES * group + l);
                (i[l], j[l]) = (pairs[c[l]].0 as usize, pairs[c[l]].1 as usize);
                assert!(
                    i[l] < n && j[l] < n,
                    "grain pair ({}, {}) of {n} grains",
                    i[l],
                    j[l]
                );
                h[l] = history[c[l]];
            }
            let (si, sj) = (i.map(|k| g.species[k]), j.map(|k| g.species[k]));
            // The species index the tables (two of them); one check per group.
            let every = si.iter().chain(&sj).fold(0u8, |a, &s| a | s);
            assert!(every < 2, "a species beyond the tables' two");
            // Safety: the CPU has V's features (this function's contract).
            unsafe {
                let species = V::species_pick(si, sj);
                group_of::<V>(
                    g,
                    &constants,
                    species,
                    (law, coulomb),
                    (&i, &j),
                    &mut h,
                    dt,
                    out,
                )
            };
            for l in 0..LANES {
                history[c[l]] = h[l];
            }
        }
    }

    /// One group's records into `out` and their δ_t advanced in `history`:
    /// `pair_record` and `contact_force`, each branch a blend. `species`
    /// gives each lane's entry of the tables of constants.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn group_of<V: Lanes>(
        g: &GrainView,
        constants: &LawConstants,
        species: V::Pick,
        (law, coulomb): (ContactLaw, CoulombTest),
        (i, j): (&[usize; LANES], &[usize; LANES]),
        history: &mut [f64; LANES],
        dt: f64,
        out: &mut [ContactRecord],
    ) {
        // Safety, for the whole body: the CPU has V's features.
        unsafe {
            // tables.grain_grain[s_i][s_j] of each lane's pair.
            let field = |f: &BySpecies| V::pick(f, species);
            let at = |v: &[f64], at: &[usize; LANES]| V::at(v, at);
            let splat = |v: f64| V::splat(v);

            let (ri, rj) = (at(g.radius, i), at(g.radius, j));
            let dx = at(g.x, i).sub(at(g.x, j));
            let dy = at(g.y, i).sub(at(g.y, j));
            let reach = ri.add(rj);
            let d = dx.mul(dx).add(dy.mul(dy)).sqrt();
            let (nx, ny) = (dx.div(d), dy.div(d));
            let (tx, ty) = (ny.neg(), nx);
            let overlap = reach.sub(d);
            let x_per_overlap = field(&constants.x_per_overlap);
            let dvx = at(g.vx, i).sub(at(g.vx, j));
            let dvy = at(g.vy, i).sub(at(g.vy, j));
            let vn = dvx.mul(nx).add(dvy.mul(ny));
            let spin = at(g.omega, i).mul(ri).add(at(g.omega, j).mul(rj));
            let vt = dvx.mul(tx).add(dvy.mul(ty)).sub(spin);

            let kn = match law {
                ContactLaw::Cylinder => {
                    let x = overlap.mul(x_per_overlap);
                    let numerator = splat(P1).mul(x).mul(x).add(splat(P2).mul(x)).add(splat(P3));
                    let denominator = x.mul(x).add(splat(Q1).mul(x)).add(splat(Q2));
                    field(&constants.cylinder_prefactor).mul(numerator.div(denominator))
                }
                ContactLaw::Hooke => field(&constants.hooke_stiffness),
                ContactLaw::Hertz => field(&constants.hertz_prefactor).mul(overlap.sqrt()),
            };
            let sqrt_kn = kn.sqrt();
            let normal = kn
                .mul(overlap)
                .sub(field(&constants.normal_damping).mul(sqrt_kn).mul(vn));
            let kt = field(&constants.tangential_ratio).mul(kn);
            let delta_t = V::load(history).add(vt.mul(splat(dt)));
            let cap = field(&constants.friction).mul(normal.abs());
            let spring = kt.mul(delta_t);
            let damping = field(&constants.tangential_damping).mul(sqrt_kn).mul(vt);
            // f64::signum: 1 with the sign of v, NaN where v is NaN.
            let signum = |v: V| V::select(v.is_nan(), splat(f64::NAN), v.one_with_sign());
            let kt_positive = kt.gt(splat(0.0));
            let (tangential, kept) = match coulomb {
                CoulombTest::Spring => {
                    let stick = spring.neg().sub(damping);
                    let sliding = spring.abs().gt(cap);
                    if !V::any(sliding) {
                        (stick, delta_t)
                    } else {
                        let s = signum(delta_t);
                        let slid = V::select(kt_positive, cap.mul(s).div(kt), splat(0.0));
                        (
                            V::select(sliding, cap.neg().mul(s), stick),
                            V::select(sliding, slid, delta_t),
                        )
                    }
                }
                CoulombTest::SpringDamping => {
                    let trial = spring.neg().sub(damping);
                    let sliding = trial.abs().not_le(cap);
                    if !V::any(sliding) {
                        (trial, delta_t)
                    } else {
                        let capped = cap.mul(signum(trial));
                        let slid =
                            V::select(kt_positive, capped.add(damping).neg().div(kt), splat(0.0));
                        (
                            V::select(sliding, capped, trial),
                            V::select(sliding, slid, delta_t),
                        )
                    }
                }
            };
            kept.store(history);
            let lanes = |v: V| {
                let mut a = [0.0; LANES];
                v.store(&mut a);
                a
            };
            let half_overlap = splat(0.5).mul(overlap);
            let fx = lanes(normal.mul(nx).add(tangential.mul(tx)));
            let fy = lanes(normal.mul(ny).add(tangential.mul(ty)));
            let arm_i = lanes(ri.sub(half_overlap).mul(tangential));
            let arm_j = lanes(rj.sub(half_overlap).mul(tangential));
            let x = lanes(overlap.mul(x_per_overlap));
            for (l, record) in out.iter_mut().enumerate() {
                *record = ContactRecord {
                    fx: fx[l],
                    fy: fy[l],
                    arm_i: arm_i[l],
                    arm_j: arm_j[l],
                    x: x[l],
                };
            }
        }
    }
}
