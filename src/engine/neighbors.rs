//! Candidate pairs from a cell grid: every pair of grains, every grain and
//! wall, and every grain and the intruder, closer than contact plus a skin.
//! The lists stay valid until some body has moved far enough to close the
//! skin (see [`NeighborGrid::needs_rebuild`]).

use serde::{Deserialize, Serialize};

/// The four walls of the square cell, with their inward normals.
pub const WALL_NORMALS: [(f64, f64); 4] = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)];

/// Distance from (x, y) to wall `w` of a cell of half side `half` [m]
/// (positive inside the cell).
#[inline(always)]
pub fn wall_distance(w: usize, half: f64, x: f64, y: f64) -> f64 {
    match w {
        0 => x + half,
        1 => half - x,
        2 => y + half,
        _ => half - y,
    }
}

/// A uniform grid of square cells over the cell [−half, half]², reused
/// between rebuilds to avoid allocation.
#[derive(Debug, Clone, Default)]
pub struct NeighborGrid {
    cells_per_side: usize,
    cell_size: f64,
    half: f64,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    cell_of: Vec<u32>,
}

/// Positions, radii and intruder at the time the candidate lists were made.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct BuildReference {
    /// Grain x at build [m].
    pub x: Vec<f64>,
    /// Grain y at build [m].
    pub y: Vec<f64>,
    /// Intruder x at build [m].
    pub intruder_x: f64,
}

/// Candidate lists produced by one build, each sorted.
#[derive(Debug, Clone, Default)]
pub struct Candidates {
    /// Grain pairs (i < j), sorted by (i, j).
    pub pairs: Vec<(u32, u32)>,
    /// (grain, wall) pairs, sorted.
    pub walls: Vec<(u32, u8)>,
    /// Grains near the intruder, sorted.
    pub intruder: Vec<u32>,
}

impl NeighborGrid {
    /// A grid for a cell of half side `half` [m] whose cells are at least
    /// `min_cell` [m] wide (the largest contact distance plus the skin).
    pub fn new(half: f64, min_cell: f64) -> NeighborGrid {
        let cells_per_side = ((2.0 * half / min_cell).floor() as usize).max(1);
        NeighborGrid {
            cells_per_side,
            cell_size: 2.0 * half / cells_per_side as f64,
            half,
            ..Default::default()
        }
    }

    #[inline]
    fn cell_coord(&self, v: f64) -> usize {
        let c = ((v + self.half) / self.cell_size).floor();
        if c.is_nan() || c < 0.0 {
            0
        } else {
            (c as usize).min(self.cells_per_side - 1)
        }
    }

    /// Fill `out` with every candidate closer than contact plus `skin` [m].
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        x: &[f64],
        y: &[f64],
        radius: &[f64],
        skin: f64,
        intruder: (f64, f64, f64),
        out: &mut Candidates,
    ) {
        let n = x.len();
        let side = self.cells_per_side;
        let ncell = side * side;
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        self.cell_of.clear();
        for i in 0..n {
            let c = self.cell_coord(y[i]) * side + self.cell_coord(x[i]);
            self.cell_of.push(c as u32);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        let mut fill: Vec<u32> = self.cell_start[..ncell].to_vec();
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            self.cell_items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }

        out.pairs.clear();
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            let (cx, cy) = (c % side, c / side);
            for dy in -1i64..=1 {
                let ny = cy as i64 + dy;
                if ny < 0 || ny >= side as i64 {
                    continue;
                }
                for dx in -1i64..=1 {
                    let nx = cx as i64 + dx;
                    if nx < 0 || nx >= side as i64 {
                        continue;
                    }
                    let nc = ny as usize * side + nx as usize;
                    for k in self.cell_start[nc]..self.cell_start[nc + 1] {
                        let j = self.cell_items[k as usize] as usize;
                        if j <= i {
                            continue;
                        }
                        let (ddx, ddy) = (x[i] - x[j], y[i] - y[j]);
                        let reach = radius[i] + radius[j] + skin;
                        if ddx * ddx + ddy * ddy < reach * reach {
                            out.pairs.push((i as u32, j as u32));
                        }
                    }
                }
            }
        }
        out.pairs.sort_unstable();

        out.walls.clear();
        out.intruder.clear();
        let (ix, iy, ir) = intruder;
        for i in 0..n {
            for w in 0..4 {
                if wall_distance(w, self.half, x[i], y[i]) < radius[i] + skin {
                    out.walls.push((i as u32, w as u8));
                }
            }
            let (ddx, ddy) = (x[i] - ix, y[i] - iy);
            let reach = radius[i] + ir + skin;
            if ddx * ddx + ddy * ddy < reach * reach {
                out.intruder.push(i as u32);
            }
        }
    }
}

/// The short list of grain pairs the steps screen, cut from the candidates
/// of the last grid build: the pairs closer than contact plus a skin much
/// shorter than the candidates' (and those of the list before that may
/// still matter, see [`InnerList::select`]). Late in a run most candidate
/// pairs are apart by more than a few tens of µm, and screening them each
/// step is most of the contact stage; the short list is rebuilt from the
/// candidates, without the grid, when some grain has moved half its skin.
/// Which pairs it holds is a matter of speed only: a pair it leaves out is
/// apart at every step until it is listed again, and adds nothing.
#[derive(Debug, Clone, Default)]
pub struct InnerList {
    /// Positions at the last cut (`intruder_x` unused: the intruder's
    /// contacts are those of the candidates) [m].
    pub reference: BuildReference,
    /// Skin of the short list [m], between [`InnerList::SHORTEST`] and
    /// [`InnerList::LONGEST`] times the candidates' skin.
    pub skin: f64,
    /// Largest displacement since the grid build at the last cut [m] (of
    /// a grain, or as the list path's test of the build counts it, see
    /// `World::cut_inner`): with the displacement since the cut, it bounds
    /// what that test measures.
    pub offset_from_build: f64,
    /// Largest displacement since the last cut [m] of the grains that fell
    /// asleep since, at the time they fell asleep (they do not move while
    /// asleep; one that woke since is counted among the moving grains too).
    pub sleeping_displacement: f64,
    /// Step of the last cut.
    pub cut_at: u64,
    /// Whether the skin stays as set instead of following the grains.
    pub fixed: bool,
}

impl InnerList {
    /// The skin a run starts with, as a share of the candidates' skin.
    pub const START: f64 = 1.0 / 16.0;
    /// The shortest skin, as a share of the candidates' skin.
    pub const SHORTEST: f64 = 1.0 / 128.0;
    /// The longest skin, as a share of the candidates' skin (every candidate).
    pub const LONGEST: f64 = 1.0;
    /// A cut that lasted fewer steps than this doubles the skin, one that
    /// lasted more than [`InnerList::HALVE_AFTER`] halves it: cuts cost
    /// about as much as a few hundred steps' screening of the pairs they
    /// leave out.
    pub const DOUBLE_BELOW: u64 = 64;
    /// See [`InnerList::DOUBLE_BELOW`].
    pub const HALVE_AFTER: u64 = 512;

    /// A short list for candidates of skin `outer_skin` [m], not cut yet.
    pub fn new(outer_skin: f64) -> InnerList {
        InnerList {
            skin: outer_skin * InnerList::START,
            ..InnerList::default()
        }
    }

    /// The sorted candidate pairs (`outer`, sorted) the short list must
    /// hold until some grain has moved half its skin from (`x`, `y`): those
    /// closer than contact plus the skin, and those of the list it replaces
    /// (`current`, sorted) for which `matters(index in current)`: a pair that
    /// is not inert may still add to a sum or be read at the next step.
    pub fn select(
        &self,
        outer: &[(u32, u32)],
        (x, y, radius): (&[f64], &[f64], &[f64]),
        current: &[(u32, u32)],
        matters: impl Fn(usize) -> bool,
    ) -> Vec<(u32, u32)> {
        // A margin far above round-off and far below any grain's step.
        let skin = self.skin * (1.0 + 1e-9);
        let mut k = 0;
        let mut out = Vec::with_capacity(outer.len() / 2);
        for &(i, j) in outer {
            while k < current.len() && current[k] < (i, j) {
                k += 1;
            }
            let listed = k < current.len() && current[k] == (i, j);
            let (a, b) = (i as usize, j as usize);
            let (dx, dy) = (x[a] - x[b], y[a] - y[b]);
            let reach = radius[a] + radius[b] + skin;
            // A NaN distance is near (the guards report it).
            let d2 = dx * dx + dy * dy;
            let near = d2 < reach * reach || d2.is_nan();
            if near || (listed && matters(k)) {
                out.push((i, j));
            }
        }
        out
    }

    /// Record a cut at step `step` from positions (`x`, `y`),
    /// `offset_from_build` [m] from the grid build.
    pub fn record(&mut self, (x, y): (&[f64], &[f64]), step: u64, offset_from_build: f64) {
        self.reference.record(x, y, 0.0);
        self.offset_from_build = offset_from_build;
        self.sleeping_displacement = 0.0;
        self.cut_at = step;
    }

    /// Whether the list must be cut again when the grains moved at most
    /// `moved` [m] since the last cut (a NaN forces a cut).
    pub fn due(&self, moved: f64) -> bool {
        2.0 * moved > self.skin || moved.is_nan()
    }

    /// Whether the candidates are surely still valid, when the grains moved
    /// at most `moved` [m] since the last cut and the intruder
    /// `intruder_moved` [m] since the grid build: what the build's test
    /// measures is at most `offset_from_build + moved` (with a margin for
    /// round-off), and that passes the test (of
    /// [`BuildReference::rebuild_due`]). If not, the test itself decides.
    pub fn candidates_hold(&self, moved: f64, intruder_moved: f64, outer_skin: f64) -> bool {
        let bound = (self.offset_from_build + moved) * (1.0 + 1e-9);
        2.0 * bound <= outer_skin && bound + intruder_moved <= outer_skin
    }

    /// After a cut at step `step` that the grains' motion made due: a skin
    /// that lasted too few steps doubles, one that lasted many halves.
    pub fn adapt(&mut self, step: u64, outer_skin: f64) {
        if self.fixed {
            return;
        }
        let lasted = step.saturating_sub(self.cut_at);
        if lasted < InnerList::DOUBLE_BELOW {
            self.skin = (2.0 * self.skin).min(outer_skin * InnerList::LONGEST);
        } else if lasted > InnerList::HALVE_AFTER {
            self.skin = (0.5 * self.skin).max(outer_skin * InnerList::SHORTEST);
        }
    }
}

/// The largest squared displacement [m²] of grains at (`x`, `y`) from
/// (`rx`, `ry`) (slices of one length), NaN displacements ignored as
/// `f64::max` ignores them. The squares are never −0.0, so the largest is
/// the same whatever the order it is sought in: here in eight lanes, which
/// the compiler keeps in vector registers.
pub fn largest_squared_move(at: (&[f64], &[f64]), reference: (&[f64], &[f64])) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // Safety: the CPU has AVX2.
        return unsafe { largest_squared_move_avx2(at, reference) };
    }
    largest_squared_move_where(at, reference, |_| true)
}

/// [`largest_squared_move`] compiled for AVX2: four grains a lane instead
/// of two, and the same largest (a maximum is exact).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn largest_squared_move_avx2(at: (&[f64], &[f64]), reference: (&[f64], &[f64])) -> f64 {
    largest_squared_move_where(at, reference, |_| true)
}

/// [`largest_squared_move`] among the grains whose flag is set (`flags`
/// at least as long as `at`).
pub fn largest_squared_move_flagged(
    at: (&[f64], &[f64]),
    reference: (&[f64], &[f64]),
    flags: &[bool],
) -> f64 {
    let flags = &flags[..at.0.len()];
    largest_squared_move_where(at, reference, |i| flags[i])
}

/// [`largest_squared_move`] among the grains `i` for which `counts(i)`.
#[inline(always)]
fn largest_squared_move_where(
    (x, y): (&[f64], &[f64]),
    (rx, ry): (&[f64], &[f64]),
    counts: impl Fn(usize) -> bool,
) -> f64 {
    const LANES: usize = 8;
    let n = x.len();
    let (y, rx, ry) = (&y[..n], &rx[..n], &ry[..n]);
    let larger = |m: f64, v: f64| if v > m { v } else { m };
    let square = |i: usize| {
        let (dx, dy) = (x[i] - rx[i], y[i] - ry[i]);
        if counts(i) {
            dx * dx + dy * dy
        } else {
            0.0
        }
    };
    let mut lanes = [0.0f64; LANES];
    let whole = n - n % LANES;
    // Fixed-size windows: one bounds check a window, so the lanes vectorise.
    let window = |v: &[f64], start: usize| -> [f64; LANES] {
        v[start..start + LANES]
            .try_into()
            .expect("a window of LANES")
    };
    for start in (0..whole).step_by(LANES) {
        let (wx, wy, wrx, wry) = (
            window(x, start),
            window(y, start),
            window(rx, start),
            window(ry, start),
        );
        for (l, lane) in lanes.iter_mut().enumerate() {
            let (dx, dy) = (wx[l] - wrx[l], wy[l] - wry[l]);
            let square = if counts(start + l) {
                dx * dx + dy * dy
            } else {
                0.0
            };
            *lane = larger(*lane, square);
        }
    }
    let mut max2 = lanes.into_iter().fold(0.0, larger);
    for i in whole..n {
        max2 = larger(max2, square(i));
    }
    max2
}

/// The grains that may have moved since they were last checked.
#[derive(Debug, Clone, Copy)]
pub enum Moving<'a> {
    /// These grains (each once).
    Listed(&'a [u32]),
    /// The grains whose flag is set (one per grain).
    Flagged(&'a [bool]),
}

impl BuildReference {
    /// Record the state at a build.
    pub fn record(&mut self, x: &[f64], y: &[f64], intruder_x: f64) {
        self.x.clear();
        self.x.extend_from_slice(x);
        self.y.clear();
        self.y.extend_from_slice(y);
        self.intruder_x = intruder_x;
    }

    /// Whether some pair may have closed the skin [m] since the build: a grain
    /// moved more than skin/2, or a grain and the intruder together more than the skin.
    pub fn needs_rebuild(&self, x: &[f64], y: &[f64], intruder_x: f64, skin: f64) -> bool {
        if self.x.len() != x.len() {
            return true;
        }
        let max2 = self.largest_move2(x, y, 0, x.len());
        self.rebuild_due(max2, intruder_x, skin)
    }

    /// The largest squared displacement [m²] since the build among grains
    /// `start..end` (the largest of several ranges is that of their union).
    pub fn largest_move2(&self, x: &[f64], y: &[f64], start: usize, end: usize) -> f64 {
        largest_squared_move(
            (&x[start..end], &y[start..end]),
            (&self.x[start..end], &self.y[start..end]),
        )
    }

    /// Whether the lists must be rebuilt when the grains moved at most
    /// sqrt(`max2`) [m] and the intruder is at `intruder_x` [m].
    pub fn rebuild_due(&self, max2: f64, intruder_x: f64, skin: f64) -> bool {
        let grain = max2.sqrt();
        let intruder = (intruder_x - self.intruder_x).abs();
        // NaN compares false: a NaN intruder position forces a rebuild (a NaN
        // grain displacement is skipped by the largest; the guards report it).
        !(2.0 * grain <= skin && grain + intruder <= skin)
    }

    /// [`BuildReference::needs_rebuild`] when only the grains of `moving`
    /// can have moved since the others were last checked, the largest
    /// displacement of those others being `still` [m].
    pub fn needs_rebuild_among(
        &self,
        x: &[f64],
        y: &[f64],
        moving: Moving,
        still: f64,
        intruder_x: f64,
        skin: f64,
    ) -> bool {
        if self.x.len() != x.len() {
            return true;
        }
        let max2 = self.largest_move2_among(x, y, moving);
        let grain = max2.sqrt().max(still);
        let intruder = (intruder_x - self.intruder_x).abs();
        !(2.0 * grain <= skin && grain + intruder <= skin)
    }

    /// The largest squared displacement [m²] since the build among the
    /// grains of `moving`.
    pub fn largest_move2_among(&self, x: &[f64], y: &[f64], moving: Moving) -> f64 {
        match moving {
            Moving::Listed(list) => {
                let mut max2: f64 = 0.0;
                for &i in list {
                    let i = i as usize;
                    let (dx, dy) = (x[i] - self.x[i], y[i] - self.y[i]);
                    max2 = max2.max(dx * dx + dy * dy);
                }
                max2
            }
            // The same largest: the others' zeros never exceed it.
            Moving::Flagged(flags) => {
                largest_squared_move_flagged((x, y), (&self.x, &self.y), flags)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vector_version_of_the_largest_move_finds_the_same_square() {
        // Lengths that are and are not whole windows, with the largest
        // move at each end and a NaN among the grains.
        for n in [0usize, 1, 7, 8, 9, 17, 100] {
            for nan_at in [None, Some(n / 2)] {
                let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() * 1e-3).collect();
                let mut y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos() * 1e-3).collect();
                let (rx, ry) = (vec![0.0; n], vec![0.0; n]);
                if let Some(k) = nan_at.filter(|&k| k < n) {
                    y[k] = f64::NAN;
                }
                let plain = largest_squared_move_where((&x, &y), (&rx, &ry), |_| true);
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") {
                    // Safety: the CPU has AVX2.
                    let vector = unsafe { largest_squared_move_avx2((&x, &y), (&rx, &ry)) };
                    assert_eq!(
                        vector.to_bits(),
                        plain.to_bits(),
                        "{n} grains, NaN at {nan_at:?}"
                    );
                }
                assert_eq!(
                    largest_squared_move((&x, &y), (&rx, &ry)).to_bits(),
                    plain.to_bits()
                );
                if n > 0 && nan_at.is_none() {
                    assert!(plain > 0.0, "the largest of non-zero moves is not zero");
                }
            }
        }
    }

    #[test]
    fn the_short_list_holds_the_near_pairs_and_the_listed_ones_that_matter() {
        let inner = InnerList {
            skin: 1e-4,
            ..InnerList::default()
        };
        // Grains of radius 1 mm on a line: gaps 0.05 mm (0–1), 0.5 mm
        // (1–2), 0.15 mm (2–3).
        let x = [0.0, 2.05e-3, 4.55e-3, 6.7e-3];
        let (y, radius) = ([0.0; 4], [1e-3; 4]);
        let outer = [(0, 1), (1, 2), (2, 3)];
        let select = |current: &[(u32, u32)], matters: &dyn Fn(usize) -> bool| {
            inner.select(&outer, (&x, &y, &radius), current, matters)
        };
        assert_eq!(select(&[], &|_| true), vec![(0, 1)]);
        // (2, 3) is listed and matters: it stays although it is far.
        let current = [(0, 1), (2, 3)];
        assert_eq!(select(&current, &|k| k == 1), vec![(0, 1), (2, 3)]);
        assert_eq!(select(&current, &|_| false), vec![(0, 1)]);
    }

    #[test]
    fn the_candidates_hold_only_while_the_bound_passes_the_grid_builds_test() {
        let mut inner = InnerList {
            skin: 1e-4,
            offset_from_build: 1e-4,
            ..InnerList::default()
        };
        let skin = 5e-4;
        // 0.1 + 0.1 mm of 0.25 mm alone, and of 0.5 mm with the intruder's 0.3 mm.
        assert!(inner.candidates_hold(1e-4, 0.0, skin));
        assert!(inner.candidates_hold(1e-4, 2.99e-4, skin));
        assert!(!inner.candidates_hold(1e-4, 3.01e-4, skin));
        assert!(!inner.candidates_hold(1.51e-4, 0.0, skin));
        assert!(!inner.candidates_hold(f64::NAN, 0.0, skin));
        assert!(!inner.due(5e-5) && inner.due(5.01e-5) && inner.due(f64::NAN));
        // Cuts that last few steps lengthen the skin, long ones shorten it,
        // within its bounds; a fixed skin stays.
        inner.cut_at = 100;
        inner.adapt(100 + InnerList::DOUBLE_BELOW - 1, skin);
        assert_eq!(inner.skin, 2e-4);
        inner.adapt(100 + InnerList::HALVE_AFTER + 1, skin);
        assert_eq!(inner.skin, 1e-4);
        for _ in 0..4 {
            inner.adapt(100, skin);
        }
        assert_eq!(inner.skin, skin * InnerList::LONGEST);
        inner.fixed = true;
        inner.adapt(u64::MAX, skin);
        assert_eq!(inner.skin, skin);
    }
}
