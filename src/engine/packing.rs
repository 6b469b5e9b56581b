//! The initial packing (docs/model.md): grains placed at random, then relaxed
//! by soft-disk energy minimisation (FIRE) until no overlap is left.
//!
//! Method. With the intruder at its start position, every grain centre is
//! drawn uniformly in the cell (away from the walls by its radius, outside
//! the intruder); the grains overlap heavily then. The cell already has its
//! final size, so φ0 holds exactly (see [`Scene::box_side`]); this is the
//! limit of compressing a larger random placement affinely to the cell. The
//! harmonic overlap energy U = Σ ½ δ² over grain pairs, grain–wall and
//! grain–intruder overlaps is then minimised with FIRE (Bitzek et al. 2006)
//! until the largest overlap is below [`OVERLAP_TOLERANCE`] of a small grain's
//! diameter. Since φ0 = 0.76 is below jamming, the minimum is U = 0: the
//! packing is stress-free and every grain starts at rest. Everything is
//! serial and seeded, so a seed gives the same packing bit for bit.

use super::codec::{fnv1a64, Decoder, Encoder};
use super::error::EngineError;
use super::neighbors::{wall_distance, BuildReference, Candidates, NeighborGrid, WALL_NORMALS};
use super::scene::Scene;
use std::path::{Path, PathBuf};

/// Version of the packing method; part of the cache key.
pub const PACKING_VERSION: u32 = 1;

/// Largest overlap left in a packing, as a fraction of the small diameter.
pub const OVERLAP_TOLERANCE: f64 = 1e-6;

/// Iterations after which FIRE gives up.
const MAX_ITERATIONS: u64 = 2_000_000;

const MAGIC: &[u8; 4] = b"GSPK";

/// A relaxed initial packing.
#[derive(Debug, Clone, PartialEq)]
pub struct Packing {
    /// Grain centres x [m], in the packing's order (a run numbers its
    /// grains along a Morton curve instead, see `order`).
    pub x: Vec<f64>,
    /// Grain centres y [m].
    pub y: Vec<f64>,
    /// Species of each grain (small ids first).
    pub species: Vec<u8>,
    /// Seed it was built from.
    pub seed: u64,
    /// [`scene_key`] of the scene it was built for.
    pub scene_key: u64,
    /// Largest remaining overlap [m].
    pub max_overlap: f64,
    /// FIRE iterations it took.
    pub iterations: u64,
}

/// xoshiro256** (Blackman & Vigna), seeded by SplitMix64: small, fast and
/// fixed forever, so that packings do not change with a dependency's version.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            x ^ (x >> 31)
        };
        Rng {
            s: [next(), next(), next(), next()],
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// A key of everything the packing depends on: cell, grains, intruder start, method.
pub fn scene_key(scene: &Scene) -> u64 {
    let fields = [
        scene.box_side(),
        scene.small_diameter,
        scene.large_diameter,
        scene.intruder_diameter,
        scene.intruder_start_x,
    ];
    let mut bytes = Vec::new();
    bytes.extend_from_slice(&PACKING_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(scene.n_small as u64).to_le_bytes());
    bytes.extend_from_slice(&(scene.n_large as u64).to_le_bytes());
    for f in fields {
        bytes.extend_from_slice(&f.to_bits().to_le_bytes());
    }
    fnv1a64(&bytes)
}

impl Packing {
    /// Fail unless this packing was built for `scene`.
    pub fn check_scene(&self, scene: &Scene) -> Result<(), EngineError> {
        if self.scene_key != scene_key(scene) || self.x.len() != scene.grain_count() {
            return Err(EngineError::Packing(format!(
                "the packing (seed {}, {} grains) was built for another scene",
                self.seed,
                self.x.len()
            )));
        }
        Ok(())
    }

    /// Exact binary encoding (versioned, checksummed).
    pub fn encode(&self) -> Vec<u8> {
        let mut e = Encoder::new(MAGIC, PACKING_VERSION);
        e.u64(self.seed);
        e.u64(self.scene_key);
        e.bytes(&self.species);
        e.f64s(&self.x);
        e.f64s(&self.y);
        e.f64(self.max_overlap);
        e.u64(self.iterations);
        e.finish()
    }

    /// Decode [`Packing::encode`]'s output; damage is an error.
    pub fn decode(bytes: &[u8]) -> Result<Packing, EngineError> {
        let inner = || -> Result<Packing, String> {
            let mut d = Decoder::new(bytes, MAGIC, PACKING_VERSION)?;
            let p = Packing {
                seed: d.u64()?,
                scene_key: d.u64()?,
                species: d.bytes()?,
                x: d.f64s()?,
                y: d.f64s()?,
                max_overlap: d.f64()?,
                iterations: d.u64()?,
            };
            d.end()?;
            if p.x.len() != p.y.len() || p.x.len() != p.species.len() {
                return Err("field lengths disagree".into());
            }
            Ok(p)
        };
        inner().map_err(|m| EngineError::Packing(format!("cannot read a stored packing: {m}")))
    }

    /// Largest overlap of this packing in `scene` [m] (pairs, walls, intruder).
    pub fn largest_overlap(&self, scene: &Scene) -> f64 {
        let radii = [scene.small_diameter / 2.0, scene.large_diameter / 2.0];
        let r: Vec<f64> = self.species.iter().map(|&s| radii[s as usize]).collect();
        let mut relax = Relaxation::new(scene, self.x.clone(), self.y.clone(), r);
        relax.energy_and_forces();
        relax.max_overlap
    }
}

/// Build the packing of `scene` for `seed` (deterministic).
pub fn build(scene: &Scene, seed: u64) -> Result<Packing, EngineError> {
    let problems = scene.problems();
    if !problems.is_empty() {
        return Err(EngineError::InvalidConfig(problems));
    }
    let half = scene.box_side() / 2.0;
    let radii = [scene.small_diameter / 2.0, scene.large_diameter / 2.0];
    let ri = scene.intruder_diameter / 2.0;
    let mut rng = Rng::new(seed);
    let n = scene.grain_count();
    let species: Vec<u8> = (0..n).map(|i| u8::from(i >= scene.n_small)).collect();
    let (mut x, mut y, mut r) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for &s in &species {
        let rad = radii[s as usize];
        let span = half - rad;
        loop {
            let px = (2.0 * rng.uniform() - 1.0) * span;
            let py = (2.0 * rng.uniform() - 1.0) * span;
            let (dx, dy) = (px - scene.intruder_start_x, py);
            if dx * dx + dy * dy > (rad + ri) * (rad + ri) {
                x.push(px);
                y.push(py);
                r.push(rad);
                break;
            }
        }
    }
    let mut relax = Relaxation::new(scene, x, y, r);
    let iterations = relax.minimise(OVERLAP_TOLERANCE * scene.small_diameter)?;
    Ok(Packing {
        x: relax.x,
        y: relax.y,
        species,
        seed,
        scene_key: scene_key(scene),
        max_overlap: relax.max_overlap,
        iterations,
    })
}

/// The cache file of (scene, seed) in `dir`.
pub fn cache_path(dir: &Path, scene: &Scene, seed: u64) -> PathBuf {
    dir.join(format!("packing-{:016x}-seed{seed}.bin", scene_key(scene)))
}

/// Load the packing of (scene, seed) from `dir`, or build and store it there.
/// A damaged cache file is reported through `tracing` and rebuilt.
pub fn load_or_build(scene: &Scene, seed: u64, dir: &Path) -> Result<Packing, EngineError> {
    let path = cache_path(dir, scene, seed);
    if let Ok(bytes) = std::fs::read(&path) {
        match Packing::decode(&bytes).and_then(|p| p.check_scene(scene).map(|_| p)) {
            Ok(p) if p.seed == seed => return Ok(p),
            Ok(_) => tracing::warn!("{}: packing of another seed, rebuilding", path.display()),
            Err(e) => tracing::warn!("{}: {e}; rebuilding", path.display()),
        }
    }
    let packing = build(scene, seed)?;
    let io =
        |e: std::io::Error| EngineError::Packing(format!("cannot write {}: {e}", path.display()));
    std::fs::create_dir_all(dir).map_err(io)?;
    // Write then rename, so a crash never leaves half a packing under the final name.
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, packing.encode()).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(io)?;
    Ok(packing)
}

/// FIRE minimisation of the harmonic overlap energy (unit stiffness and mass).
struct Relaxation {
    x: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    half: f64,
    intruder: (f64, f64, f64),
    skin: f64,
    grid: NeighborGrid,
    candidates: Candidates,
    reference: BuildReference,
    max_overlap: f64,
}

impl Relaxation {
    fn new(scene: &Scene, x: Vec<f64>, y: Vec<f64>, r: Vec<f64>) -> Relaxation {
        let half = scene.box_side() / 2.0;
        let rmax = scene.small_diameter.max(scene.large_diameter) / 2.0;
        let skin = 0.5 * scene.small_diameter;
        let n = x.len();
        Relaxation {
            x,
            y,
            r,
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            half,
            intruder: (scene.intruder_start_x, 0.0, scene.intruder_diameter / 2.0),
            skin,
            grid: NeighborGrid::new(half, 2.0 * rmax + skin),
            candidates: Candidates::default(),
            reference: BuildReference::default(),
            max_overlap: 0.0,
        }
    }

    /// Forces −∇U at the current positions; returns U and sets the largest overlap.
    fn energy_and_forces(&mut self) -> f64 {
        if self
            .reference
            .needs_rebuild(&self.x, &self.y, self.intruder.0, self.skin)
        {
            self.grid.build(
                &self.x,
                &self.y,
                &self.r,
                self.skin,
                self.intruder,
                &mut self.candidates,
            );
            self.reference.record(&self.x, &self.y, self.intruder.0);
        }
        self.fx.fill(0.0);
        self.fy.fill(0.0);
        let mut energy = 0.0;
        let mut max_overlap: f64 = 0.0;
        for &(i, j) in &self.candidates.pairs {
            let (i, j) = (i as usize, j as usize);
            let (dx, dy) = (self.x[i] - self.x[j], self.y[i] - self.y[j]);
            let reach = self.r[i] + self.r[j];
            let d2 = dx * dx + dy * dy;
            if d2 >= reach * reach {
                continue;
            }
            let d = d2.sqrt().max(1e-12 * reach);
            let overlap = reach - d;
            max_overlap = max_overlap.max(overlap);
            energy += 0.5 * overlap * overlap;
            let (fx, fy) = (overlap * dx / d, overlap * dy / d);
            self.fx[i] += fx;
            self.fy[i] += fy;
            self.fx[j] -= fx;
            self.fy[j] -= fy;
        }
        for &(i, w) in &self.candidates.walls {
            let i = i as usize;
            let overlap = self.r[i] - wall_distance(w as usize, self.half, self.x[i], self.y[i]);
            if overlap > 0.0 {
                let (nx, ny) = WALL_NORMALS[w as usize];
                max_overlap = max_overlap.max(overlap);
                energy += 0.5 * overlap * overlap;
                self.fx[i] += overlap * nx;
                self.fy[i] += overlap * ny;
            }
        }
        let (ix, iy, ir) = self.intruder;
        for &i in &self.candidates.intruder {
            let i = i as usize;
            let (dx, dy) = (self.x[i] - ix, self.y[i] - iy);
            let reach = self.r[i] + ir;
            let d2 = dx * dx + dy * dy;
            if d2 < reach * reach {
                let d = d2.sqrt().max(1e-12 * reach);
                let overlap = reach - d;
                max_overlap = max_overlap.max(overlap);
                energy += 0.5 * overlap * overlap;
                self.fx[i] += overlap * dx / d;
                self.fy[i] += overlap * dy / d;
            }
        }
        self.max_overlap = max_overlap;
        energy
    }

    /// FIRE until the largest overlap is below `tolerance` [m]; returns the iterations.
    fn minimise(&mut self, tolerance: f64) -> Result<u64, EngineError> {
        // Standard FIRE constants; times in units of sqrt(mass/stiffness) = 1.
        const DT_MAX: f64 = 0.3;
        const N_MIN: u32 = 5;
        const F_INC: f64 = 1.1;
        const F_DEC: f64 = 0.5;
        const ALPHA_START: f64 = 0.1;
        const F_ALPHA: f64 = 0.99;
        let n = self.x.len();
        let (mut vx, mut vy) = (vec![0.0; n], vec![0.0; n]);
        let (mut dt, mut alpha, mut positive) = (0.05, ALPHA_START, 0u32);
        self.energy_and_forces();
        for iteration in 0..MAX_ITERATIONS {
            if self.max_overlap < tolerance {
                return Ok(iteration);
            }
            let (mut power, mut v2, mut f2) = (0.0, 0.0, 0.0);
            for i in 0..n {
                power += self.fx[i] * vx[i] + self.fy[i] * vy[i];
                v2 += vx[i] * vx[i] + vy[i] * vy[i];
                f2 += self.fx[i] * self.fx[i] + self.fy[i] * self.fy[i];
            }
            if power > 0.0 {
                let mix = if f2 > 0.0 {
                    alpha * (v2 / f2).sqrt()
                } else {
                    0.0
                };
                for i in 0..n {
                    vx[i] = (1.0 - alpha) * vx[i] + mix * self.fx[i];
                    vy[i] = (1.0 - alpha) * vy[i] + mix * self.fy[i];
                }
                positive += 1;
                if positive > N_MIN {
                    dt = (dt * F_INC).min(DT_MAX);
                    alpha *= F_ALPHA;
                }
            } else {
                positive = 0;
                dt *= F_DEC;
                alpha = ALPHA_START;
                vx.fill(0.0);
                vy.fill(0.0);
            }
            // Semi-implicit Euler step, as in FIRE 2.0.
            for i in 0..n {
                vx[i] += self.fx[i] * dt;
                vy[i] += self.fy[i] * dt;
                self.x[i] += vx[i] * dt;
                self.y[i] += vy[i] * dt;
            }
            self.energy_and_forces();
        }
        Err(EngineError::Packing(format!(
            "FIRE did not remove the overlaps in {MAX_ITERATIONS} iterations (largest {:.3e} m)",
            self.max_overlap
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_uniform_enough_and_seeded() {
        let mut a = Rng::new(1);
        let mut b = Rng::new(1);
        let mut c = Rng::new(2);
        let xs: Vec<f64> = (0..10000).map(|_| a.uniform()).collect();
        assert!(xs.iter().all(|&v| (0.0..1.0).contains(&v)));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        let _ = (0..10000).map(|_| b.uniform()).count();
        assert_eq!(a.next_u64(), b.next_u64());
        assert_ne!(a.next_u64(), c.next_u64());
    }
}
