//! The order in which a run numbers its grains: along a Morton (Z-order)
//! curve through the cell, so that grains near in space are near in the
//! arrays. The packing draws its grains at random, so in the packing's own
//! order a grain's neighbours are anywhere in memory, and about half of all
//! contacts cross the two ranges of grains the split step gives its two
//! threads; along the curve, each range is a region of the cell.
//!
//! The numbering is fixed at the start of a run, and a restore numbers the
//! same packing the same way, so that every run of one configuration sums
//! its forces in one order.

/// Bits per coordinate of the curve: 2^16 cells a side, far finer than a
/// grain (the paper cell is 0.4 m, a cell of the curve 6 µm).
const BITS: u32 = 16;

/// The permutation that numbers grains at (`x`, `y`) [m], inside the square
/// |x|, |y| < `half` [m], along the Morton curve: `order[k]` is the old index
/// of the grain that becomes grain `k`. Ties (two grains in one cell of the
/// curve) keep their old order, so the permutation is fixed by the
/// positions and, for ties, the packing's order.
pub fn morton_order(x: &[f64], y: &[f64], half: f64) -> Vec<usize> {
    let cells = f64::from(1u32 << BITS);
    let cell = |c: f64| -> u32 {
        let t = ((c + half) / (2.0 * half) * cells).floor();
        t.clamp(0.0, cells - 1.0) as u32
    };
    let keys: Vec<u64> = x
        .iter()
        .zip(y)
        .map(|(&xi, &yi)| interleave(cell(xi)) | (interleave(cell(yi)) << 1))
        .collect();
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by_key(|&i| (keys[i], i));
    order
}

/// The bits of `v` spread to the even bit positions of a u64.
fn interleave(v: u32) -> u64 {
    let mut v = u64::from(v);
    v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
    v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
    v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
    v = (v | (v << 2)) & 0x3333_3333_3333_3333;
    v = (v | (v << 1)) & 0x5555_5555_5555_5555;
    v
}

/// `values` in the order `order` (see [`morton_order`]).
pub fn permuted<T: Copy>(values: &[T], order: &[usize]) -> Vec<T> {
    order.iter().map(|&i| values[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interleave_spreads_bits_to_even_positions() {
        assert_eq!(interleave(0b1011), 0b100_0101);
        assert_eq!(interleave(0xffff), 0x5555_5555);
    }

    #[test]
    fn the_curve_visits_the_four_quadrants_in_z_order() {
        // Lower left, lower right, upper left, upper right, given shuffled.
        let x = [0.5, -0.5, 0.5, -0.5];
        let y = [0.5, 0.5, -0.5, -0.5];
        assert_eq!(morton_order(&x, &y, 1.0), vec![3, 2, 1, 0]);
        // A grain on the edge of the square is clamped into the last cell,
        // so it ties with one just inside and keeps its place before it.
        let inside = 1.0 - 1e-9;
        let order = morton_order(&[1.0, inside], &[-1.0, -1.0], 1.0);
        assert_eq!(order, vec![0, 1]);
    }

    #[test]
    fn grains_in_one_cell_of_the_curve_keep_their_order() {
        let x = [0.25, 0.25, -0.75];
        let y = [0.25, 0.25, -0.75];
        assert_eq!(morton_order(&x, &y, 1.0), vec![2, 0, 1]);
        assert_eq!(permuted(&['a', 'b', 'c'], &[2, 0, 1]), vec!['c', 'a', 'b']);
    }
}
