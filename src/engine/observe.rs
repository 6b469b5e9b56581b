//! Observables (docs/model.md): online statistics of the drag, and the
//! contact-network statistics (fabric tensor, Z, ρ, rattlers).

use serde::{Deserialize, Serialize};

/// Running mean, standard deviation, minimum and maximum (Welford's update,
/// so that long runs lose no precision).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OnlineStats {
    /// Number of values seen.
    pub count: u64,
    /// Running mean.
    pub mean: f64,
    /// Sum of squared deviations from the mean.
    pub m2: f64,
    /// Smallest value (+∞ before the first).
    pub min: f64,
    /// Largest value (−∞ before the first).
    pub max: f64,
}

impl Default for OnlineStats {
    fn default() -> Self {
        OnlineStats {
            count: 0,
            mean: 0.0,
            m2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl OnlineStats {
    /// Add one value.
    #[inline]
    pub fn push(&mut self, v: f64) {
        self.count += 1;
        let d = v - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (v - self.mean);
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// Population standard deviation (0 with fewer than two values).
    pub fn std(&self) -> f64 {
        if self.count < 2 {
            0.0
        } else {
            (self.m2 / self.count as f64).sqrt()
        }
    }

    /// The mean, or NaN when nothing was seen (so that a missing value is never a 0).
    pub fn mean_or_nan(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.mean
        }
    }
}

/// Contact-network statistics of a set of grains (docs/model.md).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct NetworkStats {
    /// Mean contact number Z = R1 + R2 over non-rattlers [-].
    pub z: f64,
    /// Anisotropy ρ = R1 − R2 [-].
    pub rho: f64,
    /// Number of non-rattlers (grains with two contacts or more).
    pub nonrattlers: usize,
    /// Number of rattlers (grains with fewer than two contacts).
    pub rattlers: usize,
}

/// Eigenvalues (R1 ≥ R2) of the symmetric tensor [[a, b], [b, c]].
pub fn symmetric_eigenvalues(a: f64, b: f64, c: f64) -> (f64, f64) {
    let mean = 0.5 * (a + c);
    let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    (mean + radius, mean - radius)
}

/// Network statistics from grain–grain contacts `(i, j, n_x, n_y)` (n the
/// unit vector between the centres; its sign does not matter), over the
/// grains `i < n_grains` for which `in_region(i)` holds.
///
/// The fabric tensor is R = (1/N) Σ over non-rattlers i, over all contacts of
/// i (including contacts with rattlers), of n ⊗ n; so Z is the mean number of
/// contacts of a non-rattler.
pub fn network_stats(
    n_grains: usize,
    contacts: &[(u32, u32, f64, f64)],
    in_region: impl Fn(usize) -> bool,
) -> NetworkStats {
    let mut count = vec![0u32; n_grains];
    let mut fabric = vec![[0.0f64; 3]; n_grains];
    for &(i, j, nx, ny) in contacts {
        for k in [i as usize, j as usize] {
            count[k] += 1;
            fabric[k][0] += nx * nx;
            fabric[k][1] += nx * ny;
            fabric[k][2] += ny * ny;
        }
    }
    let mut sum = [0.0f64; 3];
    let (mut nonrattlers, mut rattlers) = (0usize, 0usize);
    for i in (0..n_grains).filter(|&i| in_region(i)) {
        if count[i] >= 2 {
            nonrattlers += 1;
            for k in 0..3 {
                sum[k] += fabric[i][k];
            }
        } else {
            rattlers += 1;
        }
    }
    if nonrattlers == 0 {
        return NetworkStats {
            z: 0.0,
            rho: 0.0,
            nonrattlers,
            rattlers,
        };
    }
    let n = nonrattlers as f64;
    let (r1, r2) = symmetric_eigenvalues(sum[0] / n, sum[1] / n, sum[2] / n);
    NetworkStats {
        z: r1 + r2,
        rho: r1 - r2,
        nonrattlers,
        rattlers,
    }
}

/// One stored sample of the decimated time series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time [s].
    pub time: f64,
    /// Intruder centre x [m].
    pub intruder_x: f64,
    /// Drag [N]: x force of the grains on the intruder, positive against the motion.
    pub drag: f64,
    /// y force of the grains on the intruder [N].
    pub lift: f64,
    /// Network of the whole cell.
    pub cell: NetworkStats,
    /// Network of the grains inside the region of interest.
    pub roi: NetworkStats,
    /// Fraction of grains the plate holds at rest [-].
    pub held_fraction: f64,
}

/// Everything accumulated over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Observations {
    /// Drag at every step with the intruder in the region of interest [N].
    pub drag: OnlineStats,
    /// y force at every step in the region of interest [N].
    pub lift: OnlineStats,
    /// Network statistics of the whole cell, at the samples in the region of interest.
    pub cell_z: OnlineStats,
    /// See [`Observations::cell_z`].
    pub cell_rho: OnlineStats,
    /// See [`Observations::cell_z`].
    pub cell_nonrattlers: OnlineStats,
    /// See [`Observations::cell_z`].
    pub cell_rattlers: OnlineStats,
    /// Network statistics of the region of interest, at the samples in it.
    pub roi_z: OnlineStats,
    /// See [`Observations::roi_z`].
    pub roi_rho: OnlineStats,
    /// See [`Observations::roi_z`].
    pub roi_nonrattlers: OnlineStats,
    /// See [`Observations::roi_z`].
    pub roi_rattlers: OnlineStats,
    /// Fraction of grains held by the plate, at every sample.
    pub held_fraction: OnlineStats,
    /// The decimated time series.
    pub samples: Vec<Sample>,
}

impl Observations {
    /// Fold a sample taken with the intruder inside the region of interest.
    pub fn push_roi_sample(&mut self, s: &Sample) {
        self.cell_z.push(s.cell.z);
        self.cell_rho.push(s.cell.rho);
        self.cell_nonrattlers.push(s.cell.nonrattlers as f64);
        self.cell_rattlers.push(s.cell.rattlers as f64);
        self.roi_z.push(s.roi.z);
        self.roi_rho.push(s.roi.rho);
        self.roi_nonrattlers.push(s.roi.nonrattlers as f64);
        self.roi_rattlers.push(s.roi.rattlers as f64);
    }
}
