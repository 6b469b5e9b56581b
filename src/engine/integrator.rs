//! Velocity Verlet (kick–drift–kick) and the stability estimates and guards
//! of docs/model.md

use super::basal::{half_kick, BasalFriction};
use super::contact_law::{ContactLaw, PairParams};
use super::particles::Particles;
use super::variants::StaticFriction;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Largest stable ω Δt of velocity Verlet for a spring–dashpot with damping
/// ratio ζ: 2(sqrt(1 + ζ²) − ζ).
pub fn stable_omega_dt(zeta: f64) -> f64 {
    2.0 * ((1.0 + zeta * zeta).sqrt() - zeta)
}

/// One kind of contact for the critical-step estimate.
#[derive(Debug, Clone, Copy)]
pub struct ContactMode {
    /// What the contact is, e.g. "small-large grain pair".
    pub name: &'static str,
    /// The contact's constants.
    pub params: PairParams,
    /// 1/m_i + 1/m_j [1/kg] (1/m_j = 0 for a wall or the kinematic intruder).
    pub inverse_mass: f64,
    /// 1/m_i + 1/m_j + r_i²/I_i + r_j²/I_j [1/kg]: the tangential mode with rotation.
    pub inverse_tangential_mass: f64,
    /// m_c as the damping uses it [kg].
    pub damping_mass: f64,
    /// Overlap at which κ_n is taken [m].
    pub reference_overlap: f64,
}

/// The critical time step and the mode that sets it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriticalStep {
    /// Largest stable Δt of the stiffest mode [s].
    pub dt: f64,
    /// The contact and mode that limit it.
    pub limited_by: String,
    /// Rayleigh time of the smallest grain Δt_R = π r sqrt(ρ/G) / (0.163 ν + 0.8766) [s].
    pub rayleigh_time: f64,
}

impl CriticalStep {
    /// A Δt [s] well inside the stable range given the smallest critical
    /// step of the contact network `dt_network` [s]: half of it (and of
    /// the pair's). The network's estimate moves by about ±10 % over a run
    /// as contacts come and go; half leaves room for a mode about 1.5 times
    /// faster (its damping ratio grows with ω too).
    pub fn safe_dt(&self, dt_network: f64) -> f64 {
        0.5 * self.dt.min(dt_network)
    }
}

/// The critical step over all modes: for each contact kind, the normal mode
/// ω_n² = κ_n (1/m_i + 1/m_j) and the coupled tangential–rotational mode
/// ω_t² = κ_t (1/m_i + 1/m_j + r_i²/I_i + r_j²/I_j), with κ taken at the
/// reference overlap (for the cylinder and hertz laws κ grows with overlap).
pub fn critical_step(modes: &[ContactMode], rayleigh_time: f64) -> CriticalStep {
    let mut best = (f64::INFINITY, String::new());
    for m in modes {
        let kn = m.params.normal_stiffness(m.reference_overlap);
        let kt = m.params.tangential_ratio * kn;
        let gn = m.params.normal_damping * kn.sqrt();
        let gt = m.params.tangential_damping * kn.sqrt();
        // m_eff = 1/inverse mass; ζ = γ / (2 sqrt(κ m_eff)).
        let candidates = [
            (kn, gn, m.inverse_mass, "normal"),
            (kt, gt, m.inverse_tangential_mass, "tangential-rotational"),
        ];
        for (k, g, inv_mass, mode) in candidates {
            if k <= 0.0 {
                continue;
            }
            let omega = (k * inv_mass).sqrt();
            let zeta = g / (2.0 * (k / inv_mass).sqrt());
            let dt = stable_omega_dt(zeta) / omega;
            if dt < best.0 {
                best = (dt, format!("{} {} mode", m.name, mode));
            }
        }
    }
    CriticalStep {
        dt: best.0,
        limited_by: best.1,
        rayleigh_time,
    }
}

/// Rayleigh time Δt_R = π r sqrt(ρ/G) / (0.163 ν + 0.8766) [s] of a grain of
/// radius `r` [m], with G = E / (2(1 + ν)).
pub fn rayleigh_time(radius: f64, youngs: f64, poisson: f64, density: f64) -> f64 {
    let g = youngs / (2.0 * (1.0 + poisson));
    std::f64::consts::PI * radius * (density / g).sqrt() / (0.163 * poisson + 0.8766)
}

/// What went wrong in an unstable run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum InstabilityKind {
    /// A position, velocity or force became NaN or infinite.
    NotFinite,
    /// A grain centre left the cell (it went through a wall).
    Escaped,
    /// The dimensionless overlap x went beyond the fit range of f(x).
    Overlap {
        /// The overlap x = δ r_c / (2 h_m²) [-].
        x: f64,
    },
    /// The contact network has a mode that Δt cannot resolve: Δt is above
    /// the network's critical step (see `engine::stability`).
    NetworkMode {
        /// The network's critical step at the neighbor rebuild [s].
        dt_network: f64,
        /// Largest number of contacts of one grain then.
        max_coordination: u32,
    },
    /// Contacts chatter: their tangential displacement changed sign at
    /// every step of two chatter windows in a row.
    Chatter {
        /// Contacts that chattered in the last window.
        chattering: usize,
        /// Frictional contacts touching during that window.
        touching: usize,
    },
    /// The grains hold more kinetic energy than they were ever given.
    EnergyGrowth {
        /// Kinetic energy of the grains [J].
        kinetic: f64,
        /// Initial energy plus all work done by the intruder [J].
        supplied: f64,
    },
}

/// Where and when a run became unstable, and what Δt would be safe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Instability {
    /// What went wrong.
    pub kind: InstabilityKind,
    /// Step at which it was detected.
    pub step: u64,
    /// Time [s].
    pub time: f64,
    /// The grain concerned (its id), when one is.
    pub grain: Option<usize>,
    /// Its position [m], when known.
    pub position: Option<(f64, f64)>,
    /// The Δt in use [s].
    pub dt: f64,
    /// The law in use.
    pub law: ContactLaw,
    /// The critical-step estimate of one isolated pair [s].
    pub dt_critical: f64,
    /// The smallest critical step of the contact network so far [s].
    #[serde(default)]
    pub dt_network: f64,
    /// A Δt that the estimates say is safe [s].
    pub safe_dt: f64,
}

impl fmt::Display for Instability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match &self.kind {
            InstabilityKind::NotFinite => "a position or velocity became NaN or infinite".to_string(),
            InstabilityKind::Escaped => "a grain went through a wall of the cell".to_string(),
            InstabilityKind::Overlap { x } => format!(
                "an overlap reached x = {x:.3}, beyond the fit range of f(x) (x <= {})",
                super::contact_law::FIT_X_MAX
            ),
            InstabilityKind::NetworkMode {
                dt_network,
                max_coordination,
            } => format!(
                "the contact network (up to {max_coordination} contacts on one grain) has a mode whose critical step is {dt_network:.3e} s, below dt"
            ),
            InstabilityKind::Chatter {
                chattering,
                touching,
            } => format!(
                "{chattering} of {touching} frictional contacts chatter (their tangential displacement changes sign at every step: an unresolved mode, bounded by the Coulomb cap)"
            ),
            InstabilityKind::EnergyGrowth { kinetic, supplied } => format!(
                "the grains' kinetic energy {kinetic:.3e} J exceeds all energy ever supplied {supplied:.3e} J"
            ),
        };
        write!(
            f,
            "unstable at step {} (t = {:.6e} s): {what}",
            self.step, self.time
        )?;
        if let Some(g) = self.grain {
            write!(f, "; grain {g}")?;
            if let Some((x, y)) = self.position {
                write!(f, " at ({:.3} mm, {:.3} mm)", x * 1e3, y * 1e3)?;
            }
        }
        write!(
            f,
            "; dt = {:.3e} s is {:.2} x the critical step {:.3e} s of the contact network ({:.3e} s for one pair) of the {} law",
            self.dt,
            self.dt / self.dt_network,
            self.dt_network,
            self.dt_critical,
            self.law,
        )?;
        if matches!(self.kind, InstabilityKind::Overlap { .. }) && self.dt <= self.safe_dt {
            // The step is already safe: the load pressed the contact past the law.
            write!(
                f,
                "; dt is already within the safe range, so the overlap comes from the load (intruder speed, or grains made too soft), not from the time step"
            )
        } else {
            write!(f, "; use dt <= {:.3e} s", self.safe_dt)
        }
    }
}

/// Drift every grain by Δt [s] (see [`drift_arrays`]).
pub(crate) fn drift_every_grain(g: &mut Particles, dt: f64, half: f64) -> Option<usize> {
    let n = g.len();
    drift_arrays(
        &mut g.x[..n],
        &mut g.y[..n],
        &g.vx[..n],
        &g.vy[..n],
        dt,
        half,
    )
}

/// Drift the grains of (x, y) by Δt [s] in a loop without branches (one
/// the compiler can vectorise); returns the lowest index outside the cell
/// of half side `half` [m] (or whose position is not a number), if any.
pub(crate) fn drift_arrays(
    x: &mut [f64],
    y: &mut [f64],
    vx: &[f64],
    vy: &[f64],
    dt: f64,
    half: f64,
) -> Option<usize> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // Safety: the CPU has AVX2.
        return unsafe { drift_arrays_avx2(x, y, vx, vy, dt, half) };
    }
    drift_arrays_any(x, y, vx, vy, dt, half)
}

/// [`drift_arrays`] compiled for AVX2: the same operations (a product and
/// a sum, never fused), so the same bits, four grains a vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn drift_arrays_avx2(
    x: &mut [f64],
    y: &mut [f64],
    vx: &[f64],
    vy: &[f64],
    dt: f64,
    half: f64,
) -> Option<usize> {
    drift_arrays_any(x, y, vx, vy, dt, half)
}

#[inline(always)]
fn drift_arrays_any(
    x: &mut [f64],
    y: &mut [f64],
    vx: &[f64],
    vy: &[f64],
    dt: f64,
    half: f64,
) -> Option<usize> {
    if drift_block(x, y, vx, vy, dt, half) {
        return None;
    }
    first_outside(x, y, half)
}

/// Drift the grains of (x, y) by Δt [s] in a loop without branches;
/// whether every one stayed inside the cell of half side `half` [m] (and
/// is a number).
#[inline(always)]
fn drift_block(x: &mut [f64], y: &mut [f64], vx: &[f64], vy: &[f64], dt: f64, half: f64) -> bool {
    let n = x.len();
    let (x, y, vx, vy) = (&mut x[..n], &mut y[..n], &vx[..n], &vy[..n]);
    let mut inside = true;
    for i in 0..n {
        let (x1, y1) = (x[i] + vx[i] * dt, y[i] + vy[i] * dt);
        x[i] = x1;
        y[i] = y1;
        // Written so that NaN fails the test too.
        inside &= (x1.abs() < half) & (y1.abs() < half);
    }
    inside
}

/// The lowest grain of (x, y) outside the cell of half side `half` [m]
/// (or whose position is not a number).
fn first_outside(x: &[f64], y: &[f64], half: f64) -> Option<usize> {
    (0..x.len()).find(|&i| !(x[i].abs() < half && y[i].abs() < half))
}

/// What a half kick reads and writes for a run of grains: every slice
/// has the same length.
pub(crate) struct KickArrays<'a> {
    pub(crate) vx: &'a mut [f64],
    pub(crate) vy: &'a mut [f64],
    pub(crate) omega: &'a mut [f64],
    pub(crate) fx: &'a [f64],
    pub(crate) fy: &'a [f64],
    pub(crate) torque: &'a [f64],
    pub(crate) inverse_mass: &'a [f64],
    pub(crate) inertia: &'a [f64],
    pub(crate) species: &'a [u8],
    pub(crate) held: &'a mut [bool],
    pub(crate) quiet: &'a mut [bool],
}

impl<'a> KickArrays<'a> {
    /// The grains `r` of these arrays.
    #[inline(always)]
    pub(crate) fn part(&mut self, r: std::ops::Range<usize>) -> KickArrays<'_> {
        KickArrays {
            vx: &mut self.vx[r.clone()],
            vy: &mut self.vy[r.clone()],
            omega: &mut self.omega[r.clone()],
            fx: &self.fx[r.clone()],
            fy: &self.fy[r.clone()],
            torque: &self.torque[r.clone()],
            inverse_mass: &self.inverse_mass[r.clone()],
            inertia: &self.inertia[r.clone()],
            species: &self.species[r.clone()],
            held: &mut self.held[r.clone()],
            quiet: &mut self.quiet[r],
        }
    }

    /// The arrays of every grain of `g`, with the held and quiet flags.
    #[inline(always)]
    pub(crate) fn of(
        g: &'a mut Particles,
        held: &'a mut [bool],
        quiet: &'a mut [bool],
    ) -> KickArrays<'a> {
        KickArrays::and_positions(g, held, quiet).0
    }

    /// [`KickArrays::of`], and the positions (x, y) of the grains [m] (for
    /// a drift after the kick).
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    pub(crate) fn and_positions(
        g: &'a mut Particles,
        held: &'a mut [bool],
        quiet: &'a mut [bool],
    ) -> (KickArrays<'a>, (&'a mut [f64], &'a mut [f64])) {
        let arrays = KickArrays {
            vx: &mut g.vx,
            vy: &mut g.vy,
            omega: &mut g.omega,
            fx: &g.fx,
            fy: &g.fy,
            torque: &g.torque,
            inverse_mass: &g.inverse_mass,
            inertia: &g.inertia,
            species: &g.species,
            held,
            quiet,
        };
        (arrays, (&mut g.x, &mut g.y))
    }
}

/// What a half kick of a run of grains needs besides their arrays: the
/// plate's friction on translation and (unless `plate_torque = off`) on spin
/// of each species, the half step h [s], the sleep threshold on spin
/// [rad/s], and whether it is the first half kick of a step.
pub(crate) type KickArgs<'a> = (
    &'a [BasalFriction; 2],
    &'a [Option<BasalFriction>; 2],
    f64,
    f64,
    bool,
);

/// Half kick of every grain (see [`kick_arrays`]).
#[inline(always)]
pub(crate) fn kick_every_grain<const TRACK: bool>(
    g: &mut Particles,
    held: &mut [bool],
    quiet: &mut [bool],
    args: KickArgs,
) {
    let arrays = KickArrays::of(g, held, quiet);
    kick_arrays::<TRACK>(arrays, args);
}

/// Half kick of length `h` [s] of a run of grains, in a loop whose slices
/// all have one length (so that indexing needs no checks); with `TRACK`,
/// notes in `quiet` which grains the step left exactly as they were.
///
/// The same results, bit for bit, as [`kick_grain`] on each grain, from a
/// loop without branches (see [`plate_block`]); the static rule and whether
/// the plate brakes spin are chosen here, once, instead of per grain.
#[inline(always)]
pub(crate) fn kick_arrays<const TRACK: bool>(a: KickArrays, args: KickArgs) {
    match KickLanes::of(args) {
        Some((lanes, reset)) => kernels::kick::<TRACK>(a, &lanes, reset),
        None => kick_arrays_scalar::<TRACK>(a, args),
    }
}

/// The second half kick (h [s]) of one step, then the first half kick and
/// the drift (dt [s]) of the next, of every grain of `a` and (x, y). No
/// contact is evaluated between the two half kicks, so both read the same
/// forces, and the three passes over every grain of [`kick_arrays`],
/// [`kick_arrays`] and [`drift_arrays`] become one, block by block, each
/// block's arrays read from memory once: the same operations in the same
/// order for each grain, so the same bits. Notes no grain quiet, so
/// neither step may end with a sleep check. Returns the lowest grain
/// outside the cell of half side `half` [m] (or not a number), if any.
pub(crate) fn close_and_predict(
    mut a: KickArrays,
    (x, y): (&mut [f64], &mut [f64]),
    (basal, spin_basal, h, spin): (&[BasalFriction; 2], &[Option<BasalFriction>; 2], f64, f64),
    dt: f64,
    half: f64,
) -> Option<usize> {
    let n = a.vx.len();
    let (x, y) = (&mut x[..n], &mut y[..n]);
    let closing = (basal, spin_basal, h, spin, false);
    let Some((lanes, reset)) = KickLanes::of(closing) else {
        // A mix of rules: the grain-by-grain kick, pass by pass.
        kick_arrays_scalar::<false>(a.part(0..n), closing);
        kick_arrays_scalar::<false>(a.part(0..n), (basal, spin_basal, h, spin, true));
        return drift_arrays(x, y, &a.vx[..n], &a.vy[..n], dt, half);
    };
    if kernels::close_and_predict(a, (&mut *x, &mut *y), &lanes, reset, (dt, half)) {
        None
    } else {
        first_outside(x, y, half)
    }
}

/// [`kick_arrays`] grain by grain through [`kick_grain`] (the reference the
/// branch-free kernel is tested against).
pub(crate) fn kick_arrays_scalar<const TRACK: bool>(
    a: KickArrays,
    (basal, spin_basal, h, spin, first_half): KickArgs,
) {
    let n = a.vx.len();
    let (vx, vy, omega) = (&mut a.vx[..n], &mut a.vy[..n], &mut a.omega[..n]);
    let (fx, fy, torque) = (&a.fx[..n], &a.fy[..n], &a.torque[..n]);
    let (inverse_mass, inertia, species) = (&a.inverse_mass[..n], &a.inertia[..n], &a.species[..n]);
    let held = &mut a.held[..n];
    let quiet = &mut a.quiet[..n];
    for i in 0..n {
        let k = kick_grain(
            &basal[species[i] as usize],
            spin_basal[species[i] as usize].as_ref(),
            (vx[i], vy[i], omega[i]),
            (fx[i], fy[i], torque[i]),
            (inverse_mass[i], inertia[i]),
            h,
            spin,
        );
        vx[i] = k.vx;
        vy[i] = k.vy;
        omega[i] = k.omega;
        held[i] = k.held;
        if TRACK {
            quiet[i] = k.same && (first_half || quiet[i]);
        }
    }
}

/// The constants of [`half_kick`] for one grain species and one half step,
/// computed once per kick by the same operations `half_kick` does per call
/// (so the same bits).
#[derive(Debug, Clone, Copy)]
struct PlateLane {
    /// v′² [m²/s²].
    v2: f64,
    /// μ_d g h [m/s].
    slow_by: f64,
    /// μ_s g [m/s²].
    static_decel: f64,
    /// (μ_s g)² [m²/s⁴].
    static2: f64,
}

impl PlateLane {
    fn new(b: &BasalFriction, h: f64) -> PlateLane {
        PlateLane {
            v2: b.v_threshold * b.v_threshold,
            slow_by: b.dynamic_decel * h,
            static_decel: b.static_decel,
            static2: b.static_decel * b.static_decel,
        }
    }

    /// Whether `other` has the same constants, bit for bit.
    fn same_bits(&self, other: &PlateLane) -> bool {
        let bits = |c: &PlateLane| [c.v2, c.slow_by, c.static_decel, c.static2].map(f64::to_bits);
        bits(self) == bits(other)
    }

    /// The constants of species `s` (0 or 1) of `pair`, chosen by a select
    /// rather than an index so that the loop stays free of branches and gathers.
    #[inline(always)]
    fn of(pair: &[PlateLane; 2], s: u8) -> PlateLane {
        let second = s != 0;
        let pick = |a: f64, b: f64| if second { b } else { a };
        PlateLane {
            v2: pick(pair[0].v2, pair[1].v2),
            slow_by: pick(pair[0].slow_by, pair[1].slow_by),
            static_decel: pick(pair[0].static_decel, pair[1].static_decel),
            static2: pick(pair[0].static2, pair[1].static2),
        }
    }
}

/// What the branch-free kick needs besides the grains' arrays.
struct KickLanes {
    /// Plate friction on translation, per species.
    translation: [PlateLane; 2],
    /// Plate friction on spin (`plate_torque` `on` or `static`), per species.
    rotation: Option<[PlateLane; 2]>,
    /// Half step [s].
    h: f64,
    /// Sleep threshold on spin [rad/s].
    spin: f64,
    /// Whether this is the first half kick of a step.
    first_half: bool,
}

impl KickLanes {
    /// The constants of a half kick, and whether its static rule is
    /// `reset`; `None` for a mix the branch-free kick does not take: the
    /// model gives both species one static rule, and plate torque to both
    /// or neither, any other mix takes the grain-by-grain kick.
    fn of((basal, spin_basal, h, spin, first_half): KickArgs) -> Option<(KickLanes, bool)> {
        let rule = basal[0].rule;
        let rotation = match spin_basal {
            [None, None] => Some(None),
            [Some(s0), Some(s1)] if s0.rule == rule && s1.rule == rule => Some(Some([*s0, *s1])),
            _ => None,
        };
        let rotation = rotation.filter(|_| basal[1].rule == rule)?;
        let lanes = KickLanes {
            translation: [PlateLane::new(&basal[0], h), PlateLane::new(&basal[1], h)],
            rotation: rotation.map(|[s0, s1]| [PlateLane::new(&s0, h), PlateLane::new(&s1, h)]),
            h,
            spin,
            first_half,
        };
        Some((lanes, rule == StaticFriction::Reset))
    }

    /// Whether the plate brakes no spin above ω′ (`static`: μ_d g h is 0
    /// for both species).
    fn rotation_static_only(&self) -> bool {
        self.rotation
            .is_some_and(|[s0, s1]| s0.slow_by == 0.0 && s1.slow_by == 0.0)
    }
}

/// Grains per block of the branch-free kick: the work of a friction regime
/// is skipped for a block none of whose grains takes it.
const BLOCK: usize = 64;

/// The intermediate values of a block of the branch-free kick, kept for
/// all the blocks of a kick so that no block pays for clearing them: a
/// block writes each entry whose value it uses first (a stale entry may be
/// the unselected side of a select, and is dropped), and reads none past
/// its length.
#[derive(Clone)]
struct BlockScratch {
    /// Acceleration from the contacts [m/s²].
    ax: [f64; BLOCK],
    ay: [f64; BLOCK],
    /// Angular acceleration from the contacts [rad/s²].
    alpha: [f64; BLOCK],
    /// New velocity [m/s].
    ux: [f64; BLOCK],
    uy: [f64; BLOCK],
    /// New spin [rad/s].
    omega1: [f64; BLOCK],
    /// Whether the plate holds the grain on translation.
    held1: [bool; BLOCK],
    /// The spin rule's second component (always 0) [rad/s].
    spin_vy: [f64; BLOCK],
    /// Whether the plate holds the spin; for `plate_torque = static`,
    /// whether a spin at rest breaks free.
    spin_held: [bool; BLOCK],
    plate: PlateScratch,
}

/// The intermediate values of [`plate_block`] (see [`BlockScratch`]), for
/// translation or spin in turn.
#[derive(Clone)]
struct PlateScratch {
    /// Speed squared [m²/s²] (or spin squared [rad²/s²]).
    speed2: [f64; BLOCK],
    /// Above v′.
    sliding: [bool; BLOCK],
    /// Sliding, and not brought to rest by friction in this half kick.
    keeps_sliding: [bool; BLOCK],
    /// Acceleration squared [m²/s⁴] (or [rad²/s⁴]).
    a2: [f64; BLOCK],
    /// Within what the plate holds: |a| ≤ μ_s g.
    holds: [bool; BLOCK],
}

impl Default for PlateScratch {
    fn default() -> Self {
        PlateScratch {
            speed2: [0.0; BLOCK],
            sliding: [false; BLOCK],
            keeps_sliding: [false; BLOCK],
            a2: [0.0; BLOCK],
            holds: [false; BLOCK],
        }
    }
}

impl Default for BlockScratch {
    fn default() -> Self {
        BlockScratch {
            ax: [0.0; BLOCK],
            ay: [0.0; BLOCK],
            alpha: [0.0; BLOCK],
            ux: [0.0; BLOCK],
            uy: [0.0; BLOCK],
            omega1: [0.0; BLOCK],
            held1: [false; BLOCK],
            spin_vy: [0.0; BLOCK],
            spin_held: [false; BLOCK],
            plate: PlateScratch::default(),
        }
    }
}

/// `if pick { yes } else { no }`, bit for bit, as a mask of bits. Written
/// as a select, a lane that keeps the value already in its place becomes a
/// store of the other value under a mask (`vmaskmovpd`), which AMD's Zen
/// runs slowly; as bits, the whole vector is stored.
#[inline(always)]
fn chosen(pick: bool, yes: f64, no: f64) -> f64 {
    let mask = u64::from(pick).wrapping_neg();
    f64::from_bits((yes.to_bits() & mask) | (no.to_bits() & !mask))
}

/// [`half_kick`] for a block of grains (at most [`BLOCK`]) without a branch
/// per grain: both regimes are computed and the one `half_kick` would take
/// is selected. Each result is made by the same operations in the same
/// order as in `half_kick`, so it has the same bits; the unselected one may
/// be inf or NaN (e.g. 0/0 at rest) and is dropped. A regime no grain of the
/// block takes is not computed at all (its results would not be selected).
/// `plate(l)` gives grain l's constants. Writes the new velocity to (ux, uy)
/// and whether the plate holds the grain to `held`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn plate_block<const RESET: bool>(
    plate: impl Fn(usize) -> PlateLane,
    (vx, vy): (&[f64], &[f64]),
    (ax, ay): (&[f64], &[f64]),
    h: f64,
    (ux, uy): (&mut [f64; BLOCK], &mut [f64; BLOCK]),
    held: &mut [bool; BLOCK],
    scratch: &mut PlateScratch,
) {
    let m = vx.len().min(BLOCK);
    let (vx, vy, ax, ay) = (&vx[..m], &vy[..m], &ax[..m], &ay[..m]);
    let PlateScratch {
        speed2,
        sliding,
        keeps_sliding,
        a2,
        holds,
    } = scratch;
    let mut any_sliding = false;
    for l in 0..m {
        speed2[l] = vx[l] * vx[l] + vy[l] * vy[l];
        sliding[l] = speed2[l] > plate(l).v2;
        any_sliding |= sliding[l];
    }
    if RESET {
        // The velocity is updated first (sliding: μ_d g against u, never
        // reversing it; else the contact force alone), then a grain at or
        // below v′ rests.
        for l in 0..m {
            ux[l] = vx[l] + ax[l] * h;
            uy[l] = vy[l] + ay[l] * h;
        }
        if any_sliding {
            for l in 0..m {
                let speed = speed2[l].sqrt();
                let slowed = (speed - plate(l).slow_by).max(0.0);
                let scale = slowed / speed;
                let s = sliding[l];
                ux[l] = chosen(s, vx[l] * scale + ax[l] * h, ux[l]);
                uy[l] = chosen(s, vy[l] * scale + ay[l] * h, uy[l]);
            }
        }
        for l in 0..m {
            held[l] = ux[l] * ux[l] + uy[l] * uy[l] <= plate(l).v2;
        }
        // A loop of its own: in the loop that computes `held`, the
        // compiler makes the zeroing a masked store again (whatever the
        // order of `chosen`'s arguments).
        for l in 0..m {
            ux[l] = chosen(!held[l], ux[l], 0.0);
            uy[l] = chosen(!held[l], uy[l], 0.0);
        }
        return;
    }
    // The `hold` rule. Sliding: friction against u first, and the contact
    // force after, unless friction brought the grain to rest.
    let mut all_keep_sliding = any_sliding;
    if !any_sliding {
        keeps_sliding[..m].fill(false);
    } else {
        for l in 0..m {
            let speed = speed2[l].sqrt();
            let slowed = speed - plate(l).slow_by;
            let scale = slowed / speed;
            keeps_sliding[l] = sliding[l] & (slowed > 0.0);
            all_keep_sliding &= keeps_sliding[l];
            ux[l] = vx[l] * scale + ax[l] * h;
            uy[l] = vy[l] * scale + ay[l] * h;
        }
    }
    if all_keep_sliding {
        held[..m].fill(false);
        return;
    }
    // The static regime, from (vx, vy), or from rest when the friction
    // stopped a sliding grain: held if |F_c| ≤ μ_s m g.
    let mut all_settled = true;
    for l in 0..m {
        a2[l] = ax[l] * ax[l] + ay[l] * ay[l];
        holds[l] = a2[l] <= plate(l).static2;
        all_settled &= holds[l] | keeps_sliding[l];
    }
    if all_settled {
        // Every grain of the block is held or keeps sliding, the common
        // case on a resting packing: a held grain's velocity is zero
        // whatever the rest of the rule gives, so its square root and
        // division are not needed (the loop below gives the same bits).
        for l in 0..m {
            let k = keeps_sliding[l];
            ux[l] = chosen(k, ux[l], 0.0);
            uy[l] = chosen(k, uy[l], 0.0);
            held[l] = !k & holds[l];
        }
        return;
    }
    for l in 0..m {
        let c = plate(l);
        let (bx, by) = if sliding[l] {
            (0.0, 0.0)
        } else {
            (vx[l], vy[l])
        };
        let keep = 1.0 - c.static_decel / a2[l].sqrt();
        let (sx, sy) = if holds[l] {
            (0.0, 0.0)
        } else {
            (bx + ax[l] * keep * h, by + ay[l] * keep * h)
        };
        let k = keeps_sliding[l];
        ux[l] = chosen(k, ux[l], sx);
        uy[l] = chosen(k, uy[l], sy);
        held[l] = !k & holds[l];
    }
}

/// [`plate_block`] on spin (ω, 0) under the angular acceleration (α, 0)
/// for a plate that brakes no spin above ω′ (`plate_torque = static`, μ_d
/// g h = 0) under the `hold` rule, by the same operations on the lanes
/// that matter, so the same bits: above ω′ the scale (|ω| − 0)/|ω| is
/// exactly 1 (for any ω whose square is finite; a larger one ends the run
/// on the energy guard), so the spin becomes ω + α h; at or below ω′ the
/// plate holds it at 0 while α² ≤ ((4/3) μ_s g / r)², and only a block
/// with a spin breaking free pays for the square root and the division.
#[inline(always)]
fn static_spin_block(
    plate: impl Fn(usize) -> PlateLane,
    (omega, alpha): (&[f64], &[f64]),
    h: f64,
    omega1: &mut [f64; BLOCK],
    breaks_free: &mut [bool; BLOCK],
) {
    let m = omega.len().min(BLOCK);
    let (omega, alpha) = (&omega[..m], &alpha[..m]);
    let mut any_breaks_free = false;
    for l in 0..m {
        let c = plate(l);
        let fast = omega[l] * omega[l] > c.v2;
        let holds = alpha[l] * alpha[l] <= c.static2;
        omega1[l] = if fast { omega[l] + alpha[l] * h } else { 0.0 };
        breaks_free[l] = !fast & !holds;
        any_breaks_free |= breaks_free[l];
    }
    if any_breaks_free {
        for l in 0..m {
            let c = plate(l);
            let keep = 1.0 - c.static_decel / (alpha[l] * alpha[l]).sqrt();
            let free = omega[l] + alpha[l] * keep * h;
            omega1[l] = chosen(breaks_free[l], free, omega1[l]);
        }
    }
}

/// The accelerations of a block of grains into `scratch`, from its forces:
/// what [`kick_block`] reads. A step's second half kick and the next
/// step's first, merged, read the same forces: one call serves both.
#[inline(always)]
fn block_accelerations(a: &KickArrays, scratch: &mut BlockScratch) {
    let m = a.vx.len().min(BLOCK);
    let (fx, fy, torque) = (&a.fx[..m], &a.fy[..m], &a.torque[..m]);
    let (inverse_mass, inertia) = (&a.inverse_mass[..m], &a.inertia[..m]);
    let (ax, ay, alpha) = (&mut scratch.ax, &mut scratch.ay, &mut scratch.alpha);
    for l in 0..m {
        let inv_m = inverse_mass[l];
        ax[l] = fx[l] * inv_m;
        ay[l] = fy[l] * inv_m;
        alpha[l] = torque[l] / inertia[l];
    }
}

/// A block of grains of the branch-free kick: [`kick_grain`] on each, with
/// the rule `RESET` and plate torque `SPIN` fixed, and with `UNIFORM` one
/// plate on translation for both species; `scratch` holds the block's
/// accelerations ([`block_accelerations`]).
#[inline(always)]
fn kick_block<const TRACK: bool, const RESET: bool, const SPIN: bool, const UNIFORM: bool>(
    k: &KickLanes,
    a: KickArrays,
    scratch: &mut BlockScratch,
) {
    let h = k.h;
    let BlockScratch {
        ax,
        ay,
        alpha,
        ux,
        uy,
        omega1,
        held1,
        spin_vy,
        spin_held,
        plate: plate_scratch,
    } = scratch;
    let m = a.vx.len().min(BLOCK);
    let (vx, vy, omega) = (&mut a.vx[..m], &mut a.vy[..m], &mut a.omega[..m]);
    let species = &a.species[..m];
    let (held, quiet) = (&mut a.held[..m], &mut a.quiet[..m]);
    // The species' constants by a select rather than an index, so that
    // the loops stay free of branches and gathers.
    let translation = |l: usize| {
        if UNIFORM {
            k.translation[0]
        } else {
            PlateLane::of(&k.translation, species[l])
        }
    };
    plate_block::<RESET>(
        translation,
        (vx, vy),
        (&ax[..m], &ay[..m]),
        h,
        (ux, uy),
        held1,
        plate_scratch,
    );
    match (SPIN, &k.rotation) {
        (true, Some(rotation)) if !RESET && k.rotation_static_only() => {
            static_spin_block(
                |l| PlateLane::of(rotation, species[l]),
                (omega, &alpha[..m]),
                h,
                omega1,
                spin_held,
            );
        }
        // Plate torque: the translation rule in one dimension (vy = 0).
        (true, Some(rotation)) => {
            const ZERO: [f64; BLOCK] = [0.0; BLOCK];
            plate_block::<RESET>(
                |l| PlateLane::of(rotation, species[l]),
                (omega, &ZERO[..m]),
                (&alpha[..m], &ZERO[..m]),
                h,
                (omega1, spin_vy),
                spin_held,
                plate_scratch,
            );
        }
        _ => {
            for l in 0..m {
                omega1[l] = omega[l] + alpha[l] * h;
            }
        }
    }
    for l in 0..m {
        if TRACK {
            // `&` and `|` rather than `&&` and `||`: no branch, the same truth.
            let same = (ux[l].to_bits() == vx[l].to_bits())
                & (uy[l].to_bits() == vy[l].to_bits())
                & ((omega1[l].to_bits() == omega[l].to_bits())
                    | ((k.spin > 0.0) & held1[l] & (omega1[l].abs() <= k.spin)));
            quiet[l] = same & (k.first_half | quiet[l]);
        }
        vx[l] = ux[l];
        vy[l] = uy[l];
        omega[l] = omega1[l];
        held[l] = held1[l];
    }
}

/// The branch-free kick loops, one per (rule, plate torque, whether both
/// species feel the same plate on translation), each compiled for the
/// baseline CPU and, where the CPU has them, for AVX2 and AVX-512. IEEE add,
/// multiply, divide and square root round the same at any vector width, and
/// Rust never fuses a multiply and an add, so every version gives the same
/// bits.
mod kernels {
    use super::{
        block_accelerations, drift_block, kick_block, BlockScratch, KickArrays, KickLanes, BLOCK,
    };

    /// Half kick of the grains of `a` (see [`super::kick_arrays`]).
    pub(super) fn kick<const TRACK: bool>(a: KickArrays, k: &KickLanes, reset: bool) {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::engine::cpu::has_avx512() {
                // Safety: the CPU has the features the version is built for.
                return unsafe { kick_avx512::<TRACK>(a, k, reset) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // Safety: as above.
                return unsafe { kick_avx2::<TRACK>(a, k, reset) };
            }
        }
        kick_any::<TRACK>(a, k, reset)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw")]
    unsafe fn kick_avx512<const TRACK: bool>(a: KickArrays, k: &KickLanes, reset: bool) {
        kick_any::<TRACK>(a, k, reset)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn kick_avx2<const TRACK: bool>(a: KickArrays, k: &KickLanes, reset: bool) {
        kick_any::<TRACK>(a, k, reset)
    }

    /// The versions of [`kick`] this CPU can run, by name (for tests:
    /// [`kick`] runs only the widest).
    #[cfg(test)]
    pub(super) fn kick_version<const TRACK: bool>(
        version: &str,
        a: KickArrays,
        k: &KickLanes,
        reset: bool,
    ) -> bool {
        match version {
            "baseline" => kick_any::<TRACK>(a, k, reset),
            #[cfg(target_arch = "x86_64")]
            "avx2" if std::arch::is_x86_feature_detected!("avx2") => {
                // Safety: the CPU has AVX2.
                unsafe { kick_avx2::<TRACK>(a, k, reset) }
            }
            #[cfg(target_arch = "x86_64")]
            "avx512" if crate::engine::cpu::has_avx512() => {
                // Safety: the CPU has AVX-512.
                unsafe { kick_avx512::<TRACK>(a, k, reset) }
            }
            _ => return false,
        }
        true
    }

    /// The loop for the rule and plate torque of `k`, chosen once. With one
    /// plate for both species on translation (as the model has it) the
    /// loop does not select constants by species, which lets the compiler
    /// vectorise it for AVX2 too.
    #[inline(always)]
    fn kick_any<const TRACK: bool>(a: KickArrays, k: &KickLanes, reset: bool) {
        let uniform = k.translation[0].same_bits(&k.translation[1]);
        match (reset, k.rotation.is_some(), uniform) {
            (false, false, false) => kick_loop::<TRACK, false, false, false>(a, k),
            (false, false, true) => kick_loop::<TRACK, false, false, true>(a, k),
            (false, true, false) => kick_loop::<TRACK, false, true, false>(a, k),
            (false, true, true) => kick_loop::<TRACK, false, true, true>(a, k),
            (true, false, false) => kick_loop::<TRACK, true, false, false>(a, k),
            (true, false, true) => kick_loop::<TRACK, true, false, true>(a, k),
            (true, true, false) => kick_loop::<TRACK, true, true, false>(a, k),
            (true, true, true) => kick_loop::<TRACK, true, true, true>(a, k),
        }
    }

    /// The second half kick of a step, the first of the next and its
    /// drift by dt [s] (see [`super::close_and_predict`]), with `k` for
    /// both half kicks (they differ only in `first_half`, which only a
    /// kick that notes quiet grains reads); whether every grain stayed
    /// inside the cell of half side `half` [m].
    pub(super) fn close_and_predict(
        a: KickArrays,
        xy: (&mut [f64], &mut [f64]),
        k: &KickLanes,
        reset: bool,
        dt_half: (f64, f64),
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::engine::cpu::has_avx512() {
                // Safety: the CPU has the features the version is built for.
                return unsafe { close_and_predict_avx512(a, xy, k, reset, dt_half) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // Safety: as above.
                return unsafe { close_and_predict_avx2(a, xy, k, reset, dt_half) };
            }
        }
        close_and_predict_any(a, xy, k, reset, dt_half)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw")]
    unsafe fn close_and_predict_avx512(
        a: KickArrays,
        xy: (&mut [f64], &mut [f64]),
        k: &KickLanes,
        reset: bool,
        dt_half: (f64, f64),
    ) -> bool {
        close_and_predict_any(a, xy, k, reset, dt_half)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn close_and_predict_avx2(
        a: KickArrays,
        xy: (&mut [f64], &mut [f64]),
        k: &KickLanes,
        reset: bool,
        dt_half: (f64, f64),
    ) -> bool {
        close_and_predict_any(a, xy, k, reset, dt_half)
    }

    /// [`close_and_predict`]'s loop for the rule and plate torque of `k`
    /// (see [`kick_any`]).
    #[inline(always)]
    fn close_and_predict_any(
        a: KickArrays,
        xy: (&mut [f64], &mut [f64]),
        k: &KickLanes,
        reset: bool,
        dt_half: (f64, f64),
    ) -> bool {
        let uniform = k.translation[0].same_bits(&k.translation[1]);
        match (reset, k.rotation.is_some(), uniform) {
            (false, false, false) => {
                close_and_predict_loop::<false, false, false>(a, xy, k, dt_half)
            }
            (false, false, true) => close_and_predict_loop::<false, false, true>(a, xy, k, dt_half),
            (false, true, false) => close_and_predict_loop::<false, true, false>(a, xy, k, dt_half),
            (false, true, true) => close_and_predict_loop::<false, true, true>(a, xy, k, dt_half),
            (true, false, false) => close_and_predict_loop::<true, false, false>(a, xy, k, dt_half),
            (true, false, true) => close_and_predict_loop::<true, false, true>(a, xy, k, dt_half),
            (true, true, false) => close_and_predict_loop::<true, true, false>(a, xy, k, dt_half),
            (true, true, true) => close_and_predict_loop::<true, true, true>(a, xy, k, dt_half),
        }
    }

    #[inline(always)]
    fn close_and_predict_loop<const RESET: bool, const SPIN: bool, const UNIFORM: bool>(
        mut a: KickArrays,
        (x, y): (&mut [f64], &mut [f64]),
        k: &KickLanes,
        (dt, half): (f64, f64),
    ) -> bool {
        let n = a.vx.len();
        let (x, y) = (&mut x[..n], &mut y[..n]);
        let mut scratch = BlockScratch::default();
        let mut inside = true;
        let mut start = 0;
        while start < n {
            let end = (start + BLOCK).min(n);
            block_accelerations(&a.part(start..end), &mut scratch);
            kick_block::<false, RESET, SPIN, UNIFORM>(k, a.part(start..end), &mut scratch);
            kick_block::<false, RESET, SPIN, UNIFORM>(k, a.part(start..end), &mut scratch);
            let (vx, vy) = (&a.vx[start..end], &a.vy[start..end]);
            inside &= drift_block(&mut x[start..end], &mut y[start..end], vx, vy, dt, half);
            start = end;
        }
        inside
    }

    #[inline(always)]
    fn kick_loop<const TRACK: bool, const RESET: bool, const SPIN: bool, const UNIFORM: bool>(
        mut a: KickArrays,
        k: &KickLanes,
    ) {
        let n = a.vx.len();
        let mut scratch = BlockScratch::default();
        let mut start = 0;
        while start < n {
            let end = (start + BLOCK).min(n);
            let block = a.part(start..end);
            block_accelerations(&block, &mut scratch);
            kick_block::<TRACK, RESET, SPIN, UNIFORM>(k, block, &mut scratch);
            start = end;
        }
    }
}

/// Half kick of length `h` [s] of the grains of `list` (each once), in list
/// order on this thread: [`kick_arrays`] for a list of grains. With
/// `TRACK`, notes in `quiet` which grains the step left exactly as they
/// were. Returns how many of them the kick left sliding (not held).
#[inline(always)]
pub(crate) fn kick_listed<const TRACK: bool>(
    a: KickArrays,
    list: &[u32],
    (basal, spin_basal, h, spin, first_half): KickArgs,
) -> usize {
    let mut sliding = 0;
    let n = a.vx.len();
    let (vx, vy, omega) = (&mut a.vx[..n], &mut a.vy[..n], &mut a.omega[..n]);
    let (fx, fy, torque) = (&a.fx[..n], &a.fy[..n], &a.torque[..n]);
    let (inverse_mass, inertia, species) = (&a.inverse_mass[..n], &a.inertia[..n], &a.species[..n]);
    let held = &mut a.held[..n];
    let quiet = &mut a.quiet[..n];
    for &i in list {
        let i = i as usize;
        let k = kick_grain(
            &basal[species[i] as usize],
            spin_basal[species[i] as usize].as_ref(),
            (vx[i], vy[i], omega[i]),
            (fx[i], fy[i], torque[i]),
            (inverse_mass[i], inertia[i]),
            h,
            spin,
        );
        vx[i] = k.vx;
        vy[i] = k.vy;
        omega[i] = k.omega;
        held[i] = k.held;
        sliding += usize::from(!k.held);
        if TRACK {
            quiet[i] = k.same && (first_half || quiet[i]);
        }
    }
    sliding
}

/// Half kick of the awake grains of `a` (`awake`, of the same length): the
/// branch-free kernel of [`kick_arrays`] run over every grain, a chunk at a
/// time, with the velocity, spin and flags of the sleeping grains put back
/// after it. The bits of [`kick_listed`] on the awake grains (the kernel is
/// the scalar kick's, bit for bit), at the cost of the plain loops over
/// every grain: cheaper than the scalar kick of the awake grains that
/// slide once they are about a quarter of all (see `World::kick`).
/// Returns how many awake grains the kick left sliding (not held).
pub(crate) fn kick_masked<const TRACK: bool>(
    mut a: KickArrays,
    awake: &[bool],
    args: KickArgs,
) -> usize {
    const CHUNK: usize = 512;
    let mut sliding = 0;
    let n = a.vx.len();
    let awake = &awake[..n];
    let mut start = 0;
    while start < n {
        let end = (start + CHUNK).min(n);
        let r = start..end;
        // A fold and a sum of small counts, not `all` and a `usize` sum:
        // loops over bytes without an early exit, which vectorise.
        if awake[r.clone()].iter().fold(true, |all, &w| all & w) {
            // Every grain of the chunk awake (common where the awake grains
            // lie together): nothing to put back.
            kick_arrays::<TRACK>(a.part(r), args);
        } else {
            // The sleeping grains of the chunk, and what they were.
            let mut sleeping = [0usize; CHUNK];
            let mut count = 0;
            for (l, &w) in awake[r.clone()].iter().enumerate() {
                sleeping[count] = start + l;
                count += usize::from(!w);
            }
            let mut before = [([0.0f64; 3], [false; 2]); CHUNK];
            for (b, &i) in before.iter_mut().zip(&sleeping[..count]) {
                *b = ([a.vx[i], a.vy[i], a.omega[i]], [a.held[i], a.quiet[i]]);
            }
            kick_arrays::<TRACK>(a.part(r), args);
            for (b, &i) in before.iter().zip(&sleeping[..count]) {
                [a.vx[i], a.vy[i], a.omega[i]] = b.0;
                [a.held[i], a.quiet[i]] = b.1;
            }
        }
        let chunk_sliding: u32 = awake[start..end]
            .iter()
            .zip(&a.held[start..end])
            .map(|(&w, &held)| u32::from(w & !held))
            .sum();
        sliding += chunk_sliding as usize;
        start = end;
    }
    sliding
}

/// [`drift_listed`] for the awake grains (`awake`, one flag per grain),
/// by a loop over every grain that leaves the sleeping ones where they are:
/// the same positions, flags and answer.
pub(crate) fn drift_masked<const TRACK: bool>(
    g: &mut Particles,
    quiet: &mut [bool],
    awake: &[bool],
    dt: f64,
    half: f64,
) -> Option<usize> {
    let (x, y, vx, vy) = (&mut g.x[..], &mut g.y[..], &g.vx[..], &g.vy[..]);
    drift_masked_arrays::<TRACK>((x, y), (vx, vy), quiet, awake, dt, half)
}

/// [`drift_masked`] for a run of grains (`x`'s length; the other slices
/// at least as long); the answer indexes the run.
pub(crate) fn drift_masked_arrays<const TRACK: bool>(
    (x, y): (&mut [f64], &mut [f64]),
    (vx, vy): (&[f64], &[f64]),
    quiet: &mut [bool],
    awake: &[bool],
    dt: f64,
    half: f64,
) -> Option<usize> {
    let n = x.len();
    let (y, vx, vy) = (&mut y[..n], &vx[..n], &vy[..n]);
    let (quiet, awake) = (&mut quiet[..n], &awake[..n]);
    let mut bad = usize::MAX;
    for i in 0..n {
        let w = awake[i];
        let (x0, y0) = (x[i], y[i]);
        let (x1, y1) = (x0 + vx[i] * dt, y0 + vy[i] * dt);
        x[i] = if w { x1 } else { x0 };
        y[i] = if w { y1 } else { y0 };
        if TRACK {
            let moved = (x1.to_bits() != x0.to_bits()) | (y1.to_bits() != y0.to_bits());
            quiet[i] &= !(w & moved);
        }
        // Written so that NaN fails the test too.
        let outside = !(x1.abs() < half && y1.abs() < half);
        if w & outside {
            bad = bad.min(i);
        }
    }
    (bad != usize::MAX).then_some(bad)
}

/// Drift the grains of `list` by Δt [s] on this thread; with `TRACK`, a
/// grain that moved is not quiet. Returns the lowest grain outside the cell
/// of half side `half` [m] (or whose position is not a number), if any.
pub(crate) fn drift_listed<const TRACK: bool>(
    g: &mut Particles,
    quiet: &mut [bool],
    list: &[u32],
    dt: f64,
    half: f64,
) -> Option<usize> {
    let n = g.len();
    let (x, y, vx, vy) = (&mut g.x[..n], &mut g.y[..n], &g.vx[..n], &g.vy[..n]);
    let quiet = &mut quiet[..n];
    let mut bad = usize::MAX;
    for &i in list {
        let i = i as usize;
        let (x0, y0) = (x[i], y[i]);
        let (x1, y1) = (x0 + vx[i] * dt, y0 + vy[i] * dt);
        x[i] = x1;
        y[i] = y1;
        if TRACK && (x1.to_bits() != x0.to_bits() || y1.to_bits() != y0.to_bits()) {
            quiet[i] = false;
        }
        // Written so that NaN fails the test too.
        if !(x1.abs() < half && y1.abs() < half) {
            bad = bad.min(i);
        }
    }
    (bad != usize::MAX).then_some(bad)
}

/// A grain's state after a half kick.
pub(crate) struct KickedGrain {
    pub(crate) vx: f64,
    pub(crate) vy: f64,
    pub(crate) omega: f64,
    pub(crate) held: bool,
    /// The kick left velocity and spin as they were, bit for bit (or, with a
    /// spin threshold, the grain is held and spins slower than it).
    pub(crate) same: bool,
}

/// Half kick of length `h` [s] of one grain: velocity and spin (vx, vy, ω),
/// contact force and torque, (1/mass, moment of inertia), plate friction `b`.
#[inline(always)]
pub(crate) fn kick_grain(
    b: &BasalFriction,
    spin_b: Option<&BasalFriction>,
    (vx, vy, omega): (f64, f64, f64),
    (fx, fy, torque): (f64, f64, f64),
    (inv_m, inertia): (f64, f64),
    h: f64,
    spin: f64,
) -> KickedGrain {
    let k = half_kick(b, vx, vy, fx * inv_m, fy * inv_m, h);
    let omega1 = match spin_b {
        None => omega + torque / inertia * h,
        // A spin above ω′ on a plate that does not brake it (`static`):
        // `half_kick` would scale it by (|ω| − 0)/|ω|, exactly 1 while ω²
        // is finite (see `static_spin_block`).
        Some(sb)
            if sb.rule == StaticFriction::Hold
                && sb.dynamic_decel * h == 0.0
                && omega * omega > sb.v_threshold * sb.v_threshold =>
        {
            omega + torque / inertia * h
        }
        // Plate torque: the translation rule in one dimension (vy = 0).
        Some(sb) => half_kick(sb, omega, 0.0, torque / inertia, 0.0, h).vx,
    };
    let same = k.vx.to_bits() == vx.to_bits()
        && k.vy.to_bits() == vy.to_bits()
        && (omega1.to_bits() == omega.to_bits() || (spin > 0.0 && k.held && omega1.abs() <= spin));
    KickedGrain {
        vx: k.vx,
        vy: k.vy,
        omega: omega1,
        held: k.held,
        same,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::scene::{Scene, SimConfig};
    use crate::engine::tables::{grain_mass, plate_torque};
    use crate::engine::variants;

    #[test]
    fn the_vector_version_of_the_drift_gives_the_same_bits_and_escape() {
        let half = 1e-3;
        for n in [0usize, 1, 3, 4, 5, 13, 64] {
            for escape_at in [None, Some(n / 3), Some(n.saturating_sub(1))] {
                let x0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() * 9e-4).collect();
                let y0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos() * 9e-4).collect();
                let vx: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).cos() * 3e-3).collect();
                let mut vy: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin() * 3e-3).collect();
                if let Some(k) = escape_at.filter(|&k| k < n) {
                    vy[k] = 1e3;
                }
                let dt = 3.2e-6;
                let (mut xa, mut ya) = (x0.clone(), y0.clone());
                let any = drift_arrays_any(&mut xa, &mut ya, &vx, &vy, dt, half);
                let (mut xb, mut yb) = (x0.clone(), y0.clone());
                let dispatched = drift_arrays(&mut xb, &mut yb, &vx, &vy, dt, half);
                assert_eq!(dispatched, any);
                assert_eq!(any, escape_at.filter(|&k| k < n), "{n} grains");
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!((bits(&xb), bits(&yb)), (bits(&xa), bits(&ya)));
                assert!(n == 0 || xa != x0, "the grains drifted");
            }
        }
    }

    #[test]
    fn plate_torque_holds_a_spin_below_its_static_bound_and_not_above() {
        for option in [variants::PlateTorque::On, variants::PlateTorque::Static] {
            plate_torque_holds_below_its_static_bound(option);
        }
    }

    fn plate_torque_holds_below_its_static_bound(option: variants::PlateTorque) {
        let mut config = SimConfig::new(Scene::small(), 1e-3, 1);
        config.model.plate_torque = option;
        let spin = plate_torque(&config);
        let (s, c) = (&config.scene, &config.coefficients);
        let r = s.small_diameter / 2.0;
        let m = grain_mass(s, r);
        let inertia = 0.5 * m * r * r;
        // A flat disk under uniform pressure: |τ| ≤ (2/3) μ_s m g r at rest.
        let bound = 2.0 / 3.0 * c.mu_base_stat_g * m * s.gravity * r;
        let basal = BasalFriction {
            dynamic_decel: c.mu_base_dyn_g * s.gravity,
            static_decel: c.mu_base_stat_g * s.gravity,
            v_threshold: c.v_threshold,
            rule: variants::StaticFriction::Hold,
        };
        let h = 5e-6;
        let kick = |spin_b: Option<&BasalFriction>, torque: f64| {
            kick_grain(
                &basal,
                spin_b,
                (0.0, 0.0, 0.0),
                (0.0, 0.0, torque),
                (1.0 / m, inertia),
                h,
                0.0,
            )
        };
        let below = kick(spin[0].as_ref(), 0.98 * bound);
        assert_eq!(below.omega, 0.0);
        assert!(below.same && below.held);
        let above = kick(spin[0].as_ref(), 1.02 * bound);
        let expected = 0.02 * bound / inertia * h;
        assert!((above.omega - expected).abs() < 1e-9 * expected);
        // Without plate torque any torque spins the grain.
        let free = kick(None, 0.5 * bound);
        assert_eq!(free.omega, 0.5 * bound / inertia * h);
    }

    /// The grains of the branch-free kick test: every combination of
    /// velocities, forces and spins around the edges of the regimes (at
    /// rest, at and next to v′, speeds that friction stops exactly or
    /// nearly in one half kick (sliding ones where the plate's μ_d g h
    /// exceeds v′), a force at and next to μ_s m g), both species, and a length that is
    /// no multiple of any vector width.
    struct Grid {
        vx: Vec<f64>,
        vy: Vec<f64>,
        omega: Vec<f64>,
        fx: Vec<f64>,
        fy: Vec<f64>,
        torque: Vec<f64>,
        mass: Vec<f64>,
        inertia: Vec<f64>,
        species: Vec<u8>,
        quiet: Vec<bool>,
    }

    fn around(x: f64) -> [f64; 5] {
        [x.next_down(), x, x.next_up(), -x, 0.5 * x]
    }

    fn grid(b: &BasalFriction, spin_b: &BasalFriction, h: f64) -> Grid {
        let mut speeds = vec![0.0, -0.0, 1e-3, -2e-2, 0.3, 1e-12];
        speeds.extend(around(b.v_threshold));
        // Speeds that friction brings exactly or nearly to rest in one half
        // kick (below v′, so at rest, unless μ_d g h exceeds v′).
        speeds.extend(around(b.dynamic_decel * h));
        let mut accels = vec![0.0, -0.0, 1e3, -40.0, 1e-9];
        accels.extend(around(b.static_decel));
        let mut spins = vec![0.0, 3.0, -1e-13];
        spins.extend(around(spin_b.v_threshold));
        spins.extend(around(spin_b.dynamic_decel * h));
        let mut alphas = vec![0.0, -5e4, 1e-6];
        alphas.extend(around(spin_b.static_decel));
        let mut g = Grid {
            vx: vec![],
            vy: vec![],
            omega: vec![],
            fx: vec![],
            fy: vec![],
            torque: vec![],
            mass: vec![],
            inertia: vec![],
            species: vec![],
            quiet: vec![],
        };
        let mut k = 0usize;
        for &vx in &speeds {
            for &vy in &[0.0, 2e-4, -0.05] {
                for &ax in &accels {
                    for &ay in &[0.0, -3.0] {
                        // Spins and torques cycle through their lists so that
                        // each meets every translation state at some grain.
                        let omega = spins[k % spins.len()];
                        let alpha = alphas[(k / spins.len()) % alphas.len()];
                        // Mass 1 kg keeps a = F exactly at the edges; mass 3
                        // kg tests an inexact 1/m.
                        let mass = if k.is_multiple_of(3) { 3.0 } else { 1.0 };
                        let inertia = if k.is_multiple_of(2) { 1.0 } else { 0.7 };
                        g.vx.push(vx);
                        g.vy.push(vy);
                        g.omega.push(omega);
                        g.fx.push(ax * mass);
                        g.fy.push(ay * mass);
                        g.torque.push(alpha * inertia);
                        g.mass.push(mass);
                        g.inertia.push(inertia);
                        g.species.push((k % 5 % 2) as u8);
                        g.quiet.push(!k.is_multiple_of(7));
                        k += 1;
                    }
                }
            }
        }
        // Grains whose force is NaN take the static regime and stay NaN.
        for v in [&mut g.vx, &mut g.fx, &mut g.fy, &mut g.torque] {
            v.push(f64::NAN);
        }
        for v in [&mut g.vy, &mut g.omega] {
            v.push(0.0);
        }
        g.mass.push(1.0);
        g.inertia.push(1.0);
        g.species.push(1);
        g.quiet.push(true);
        g
    }

    /// `g` with its grains sorted by speed, so that whole blocks of the
    /// kick are at rest, or all slide, or mix only at their edges.
    fn sorted_by_speed(g: &Grid) -> Grid {
        let mut order: Vec<usize> = (0..g.vx.len()).collect();
        let speed = |i: usize| g.vx[i].hypot(g.vy[i]);
        order.sort_by(|&i, &j| speed(i).total_cmp(&speed(j)));
        picked(g, &order)
    }

    /// `g` after whole blocks built to take, or to refuse, the shortcut of
    /// the `hold` rule's static regime on translation (a block whose grains
    /// are all held or keep sliding skips the square root). Held: grains
    /// at rest under a force below 0.45 g per unit mass (every test plate
    /// has μ_s of 0.5 or 0.7); breaking free: above 0.75 g. In turn:
    /// 1. two blocks of held grains (the shortcut);
    /// 2. one block of held grains but one that breaks free (not taken);
    /// 3. held grains every other one keeps sliding (taken: the sliding ones
    ///    keep their velocity, and are not held whatever their force);
    /// 4. where the grid has one, held grains but one that slides at a speed
    ///    friction stops in the half kick, under a force the plate does not
    ///    hold (not taken: stopped is not settled).
    fn with_held_blocks(g: &Grid, plate: &BasalFriction, h: f64) -> Grid {
        let speed = |i: usize| g.vx[i].hypot(g.vy[i]);
        let accel = |i: usize| g.fx[i].hypot(g.fy[i]) / g.mass[i];
        let held: Vec<usize> = (0..g.vx.len())
            .filter(|&i| speed(i) == 0.0 && accel(i) <= 0.45 * 9.81)
            .collect();
        let breaks_free = (0..g.vx.len())
            .find(|&i| speed(i) == 0.0 && accel(i) > 0.75 * 9.81)
            .expect("a grain at rest under a large force");
        let keeps_sliding = (0..g.vx.len())
            .find(|&i| g.vx[i].abs() >= 1e-2 && g.vy[i] != 0.0)
            .expect("a fast grain, moving in both directions");
        let stopped = (0..g.vx.len()).find(|&i| {
            let v = speed(i);
            v > plate.v_threshold && v <= plate.dynamic_decel * h && accel(i) > 0.75 * 9.81
        });
        assert!(!held.is_empty());
        let blocks = if stopped.is_some() { 5 } else { 4 };
        let mut order: Vec<usize> = held.iter().copied().cycle().take(blocks * BLOCK).collect();
        order[2 * BLOCK + 1] = breaks_free;
        for l in (0..BLOCK).step_by(2) {
            order[3 * BLOCK + l] = keeps_sliding;
        }
        if let Some(stopped) = stopped {
            order[4 * BLOCK + 1] = stopped;
        }
        order.extend(0..g.vx.len());
        picked(g, &order)
    }

    /// The grains `order` of `g` (an index may come more than once).
    fn picked(g: &Grid, order: &[usize]) -> Grid {
        let pick = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
        Grid {
            vx: pick(&g.vx),
            vy: pick(&g.vy),
            omega: pick(&g.omega),
            fx: pick(&g.fx),
            fy: pick(&g.fy),
            torque: pick(&g.torque),
            mass: pick(&g.mass),
            inertia: pick(&g.inertia),
            species: order.iter().map(|&i| g.species[i]).collect(),
            quiet: order.iter().map(|&i| g.quiet[i]).collect(),
        }
    }

    type KickOut = (Vec<u64>, Vec<u64>, Vec<u64>, Vec<bool>, Vec<bool>);

    /// Kick the grid with `kick` and return the bits of what it wrote.
    fn kicked(g: &Grid, kick: impl FnOnce(KickArrays)) -> KickOut {
        let (mut vx, mut vy, mut omega) = (g.vx.clone(), g.vy.clone(), g.omega.clone());
        // Held or not in a pattern, so that a kick that leaves a grain's
        // flag alone shows.
        let mut held: Vec<bool> = (0..g.vx.len()).map(|i| i % 5 < 2).collect();
        let mut quiet = g.quiet.clone();
        let inverse_mass: Vec<f64> = g.mass.iter().map(|m| 1.0 / m).collect();
        kick(KickArrays {
            vx: &mut vx,
            vy: &mut vy,
            omega: &mut omega,
            fx: &g.fx,
            fy: &g.fy,
            torque: &g.torque,
            inverse_mass: &inverse_mass,
            inertia: &g.inertia,
            species: &g.species,
            held: &mut held,
            quiet: &mut quiet,
        });
        let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect();
        (bits(vx), bits(vy), bits(omega), held, quiet)
    }

    #[test]
    fn branch_free_kick_gives_the_bits_of_the_grain_by_grain_kick() {
        let h = 1.6e-6;
        let hold = BasalFriction {
            dynamic_decel: 0.4 * 9.81,
            static_decel: 0.7 * 9.81,
            v_threshold: 5e-4,
            rule: variants::StaticFriction::Hold,
        };
        let spin_of = |r: f64, rule| BasalFriction {
            dynamic_decel: 4.0 / 3.0 * 0.4 * 9.81 / r,
            static_decel: 4.0 / 3.0 * 0.7 * 9.81 / r,
            v_threshold: 5e-4 / r,
            rule,
        };
        let mut cases = 0;
        for rule in [
            variants::StaticFriction::Hold,
            variants::StaticFriction::Reset,
        ] {
            let b = BasalFriction { rule, ..hold };
            // The second species on another plate exercises the per-grain select.
            let other = BasalFriction {
                dynamic_decel: 0.3 * 9.81,
                static_decel: 0.5 * 9.81,
                v_threshold: 2e-4,
                rule,
            };
            let spin = [spin_of(2e-3, rule), spin_of(3e-3, rule)];
            // `plate_torque = static`: no deceleration above ω′.
            let static_spin = spin.map(|s| BasalFriction {
                dynamic_decel: 0.0,
                ..s
            });
            // A plate whose friction stops a grain sliding just above v′
            // within one half kick (μ_d g h > v′).
            let stopping = BasalFriction {
                v_threshold: 2e-6,
                ..b
            };
            assert!(stopping.dynamic_decel * h > stopping.v_threshold);
            for translation in [[b, b], [b, other], [stopping, stopping]] {
                for rotation in [[None, None], spin.map(Some), static_spin.map(Some)] {
                    let mixed = grid(&translation[0], &spin[0], h);
                    let sorted = sorted_by_speed(&mixed);
                    let held_blocks = with_held_blocks(&mixed, &translation[0], h);
                    for (g, (sleep_spin, first_half)) in [
                        (&mixed, (0.0, true)),
                        (&sorted, (1e-3, false)),
                        (&held_blocks, (0.0, false)),
                    ] {
                        let args = (&translation, &rotation, h, sleep_spin, first_half);
                        let reference = kicked(g, |a| kick_arrays_scalar::<true>(a, args));
                        let dispatched = kicked(g, |a| kick_arrays::<true>(a, args));
                        assert!(
                            reference == dispatched,
                            "rule {rule:?}, {translation:?}, {rotation:?}"
                        );
                        let untracked = kicked(g, |a| kick_arrays::<false>(a, args));
                        let reference_untracked =
                            kicked(g, |a| kick_arrays_scalar::<false>(a, args));
                        assert!(untracked == reference_untracked);
                        // The baseline version, whatever this CPU runs.
                        let lanes = KickLanes {
                            translation: translation.map(|t| PlateLane::new(&t, h)),
                            rotation: rotation[0]
                                .map(|_| rotation.map(|s| PlateLane::new(&s.unwrap(), h))),
                            h,
                            spin: sleep_spin,
                            first_half,
                        };
                        let reset = rule == variants::StaticFriction::Reset;
                        for version in ["baseline", "avx2", "avx512"] {
                            let mut ran = false;
                            let out = kicked(g, |a| {
                                ran = kernels::kick_version::<true>(version, a, &lanes, reset)
                            });
                            assert!(!ran || reference == out, "{version}, rule {rule:?}");
                        }
                        cases += 1;
                    }
                }
            }
        }
        assert_eq!(cases, 54);
    }

    #[test]
    fn the_closing_and_opening_half_kicks_and_the_drift_in_one_pass_give_the_bits_of_three() {
        let (h, dt, half) = (1.6e-6, 3.2e-6, 0.1);
        let hold = BasalFriction {
            dynamic_decel: 0.4 * 9.81,
            static_decel: 0.7 * 9.81,
            v_threshold: 5e-4,
            rule: variants::StaticFriction::Hold,
        };
        let spin_of = |rule| BasalFriction {
            dynamic_decel: 4.0 / 3.0 * 0.4 * 9.81 / 2e-3,
            static_decel: 4.0 / 3.0 * 0.7 * 9.81 / 2e-3,
            v_threshold: 5e-4 / 2e-3,
            rule,
        };
        let mut cases = 0;
        for rule in [
            variants::StaticFriction::Hold,
            variants::StaticFriction::Reset,
        ] {
            let b = BasalFriction { rule, ..hold };
            let other = BasalFriction {
                dynamic_decel: 0.3 * 9.81,
                static_decel: 0.5 * 9.81,
                v_threshold: 2e-4,
                rule,
            };
            let spin = spin_of(rule);
            // A mix of rules takes the grain-by-grain kick, pass by pass.
            let mixed_rules = [
                Some(spin_of(variants::StaticFriction::Hold)),
                Some(spin_of(variants::StaticFriction::Reset)),
            ];
            for translation in [[b, b], [b, other]] {
                for rotation in [[None, None], [Some(spin), Some(spin)], mixed_rules] {
                    let g = with_held_blocks(&grid(&translation[0], &spin, h), &translation[0], h);
                    let n = g.vx.len();
                    // Positions across the cell, one grain put just inside
                    // its edge and one that a drift takes out (and the
                    // grid's last grain, whose velocity is NaN).
                    let mut x0: Vec<f64> = (0..n)
                        .map(|i| -half + 2.0 * half * (i as f64 + 0.5) / n as f64)
                        .collect();
                    let mut y0: Vec<f64> = (0..n)
                        .map(|i| 0.3 * half * ((i % 7) as f64 - 3.0) / 3.0)
                        .collect();
                    x0[5] = half.next_down();
                    y0[n / 2] = -half.next_down();
                    let closing = (&translation, &rotation, h, 0.0, false);
                    let opening = (&translation, &rotation, h, 0.0, true);
                    let (mut x, mut y) = (x0.clone(), y0.clone());
                    let mut escaped = None;
                    let reference = kicked(&g, |mut a| {
                        kick_arrays_scalar::<false>(a.part(0..n), closing);
                        kick_arrays_scalar::<false>(a.part(0..n), opening);
                        escaped = drift_arrays(&mut x, &mut y, a.vx, a.vy, dt, half);
                    });
                    let (mut x1, mut y1) = (x0.clone(), y0.clone());
                    let mut escaped1 = Some(usize::MAX);
                    let merged = kicked(&g, |a| {
                        let args = (&translation, &rotation, h, 0.0);
                        escaped1 = close_and_predict(a, (&mut x1, &mut y1), args, dt, half);
                    });
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert!(
                        reference == merged,
                        "rule {rule:?}, {translation:?}, {rotation:?}"
                    );
                    assert_eq!((bits(&x), bits(&y)), (bits(&x1), bits(&y1)));
                    assert!(escaped.is_some() && escaped < Some(n - 1), "{escaped:?}");
                    assert_eq!(escaped, escaped1);
                    // Every grain inside (the grid without its NaN grain,
                    // none at the edge): none escapes, either way.
                    let m = n - 1;
                    let inside = picked(&g, &(0..m).collect::<Vec<_>>());
                    let (mut x, mut y) = (x0[..m].to_vec(), y0[..m].to_vec());
                    x[5] = 0.0;
                    y[n / 2] = 0.0;
                    let (mut x1, mut y1) = (x.clone(), y.clone());
                    let mut escaped = Some(0);
                    let reference = kicked(&inside, |mut a| {
                        kick_arrays_scalar::<false>(a.part(0..m), closing);
                        kick_arrays_scalar::<false>(a.part(0..m), opening);
                        escaped = drift_arrays(&mut x, &mut y, a.vx, a.vy, dt, half);
                    });
                    let mut escaped1 = Some(0);
                    let merged = kicked(&inside, |a| {
                        let args = (&translation, &rotation, h, 0.0);
                        escaped1 = close_and_predict(a, (&mut x1, &mut y1), args, dt, half);
                    });
                    assert!(reference == merged);
                    assert_eq!((bits(&x), bits(&y)), (bits(&x1), bits(&y1)));
                    assert_eq!((escaped, escaped1), (None, None));
                    cases += 1;
                }
            }
        }
        assert_eq!(cases, 12);
    }

    #[test]
    fn a_spin_on_a_plate_that_brakes_no_fast_spin_takes_the_bits_of_the_general_rule() {
        // `kick_grain` and the branch-free kick skip the general rule's
        // division for such a plate; the general rule must give the same bits.
        let h = 1.6e-6;
        let r = 2e-3;
        let sb = BasalFriction {
            dynamic_decel: 0.0,
            static_decel: 4.0 / 3.0 * 0.7 * 9.81 / r,
            v_threshold: 5e-4 / r,
            rule: variants::StaticFriction::Hold,
        };
        let translation = BasalFriction {
            dynamic_decel: 0.4 * 9.81,
            static_decel: 0.7 * 9.81,
            v_threshold: 5e-4,
            rule: variants::StaticFriction::Hold,
        };
        let mut spins = vec![0.0, -0.0, 3.0, -1e-13, 1e-300, 7.5e4];
        spins.extend(around(sb.v_threshold));
        let mut alphas = vec![0.0, -5e4, 1e-6, 1e-200];
        alphas.extend(around(sb.static_decel));
        let mut fast = 0;
        for &omega in &spins {
            for &alpha in &alphas {
                let general = half_kick(&sb, omega, 0.0, alpha, 0.0, h).vx;
                // Unit inertia: the torque is the angular acceleration, bit for bit.
                let k = kick_grain(
                    &translation,
                    Some(&sb),
                    (0.0, 0.0, omega),
                    (0.0, 0.0, alpha),
                    (1.0, 1.0),
                    h,
                    0.0,
                );
                assert_eq!(k.omega.to_bits(), general.to_bits(), "ω {omega}, α {alpha}");
                fast += usize::from(omega * omega > sb.v_threshold * sb.v_threshold);
            }
        }
        assert!(fast > 0 && fast < spins.len() * alphas.len());
    }

    /// A grid many times over (more grains than a chunk of the masked kick).
    fn tiled(g: &Grid, times: usize) -> Grid {
        let n = g.vx.len();
        let order: Vec<usize> = (0..n * times).map(|k| k % n).collect();
        picked(g, &order)
    }

    #[test]
    fn masked_kick_and_drift_give_the_bits_of_the_listed_ones() {
        let h = 1.6e-6;
        let b = BasalFriction {
            dynamic_decel: 0.4 * 9.81,
            static_decel: 0.7 * 9.81,
            v_threshold: 5e-4,
            rule: variants::StaticFriction::Hold,
        };
        let spin_b = BasalFriction {
            dynamic_decel: 4.0 / 3.0 * 0.4 * 9.81 / 2e-3,
            static_decel: 4.0 / 3.0 * 0.7 * 9.81 / 2e-3,
            v_threshold: 5e-4 / 2e-3,
            ..b
        };
        let base = grid(&b, &spin_b, h);
        let times = 1300 / base.vx.len() + 2;
        let g = tiled(&base, times);
        let n = g.vx.len();
        assert!(n > 1024, "{n} grains span several chunks");
        // Asleep: every third grain, and a run across the first chunk's end.
        let awake: Vec<bool> = (0..n)
            .map(|i| i % 3 != 1 && !(500..530).contains(&i))
            .collect();
        let list: Vec<u32> = (0..n as u32).filter(|&i| awake[i as usize]).collect();
        for rotation in [[None, None], [Some(spin_b), Some(spin_b)]] {
            for (sleep_spin, first_half) in [(0.0, true), (1e-3, false)] {
                let args = (&[b, b], &rotation, h, sleep_spin, first_half);
                let (mut sliding_listed, mut sliding_masked) = (0, 0);
                let listed = kicked(&g, |a| sliding_listed = kick_listed::<true>(a, &list, args));
                let masked = kicked(&g, |a| {
                    sliding_masked = kick_masked::<true>(a, &awake, args)
                });
                assert!(listed == masked, "{rotation:?}, spin {sleep_spin}");
                // Both count the awake grains left sliding, and some are.
                assert_eq!(sliding_listed, sliding_masked);
                let left_sliding = list.iter().filter(|&&i| !listed.3[i as usize]).count();
                assert!(sliding_listed == left_sliding && left_sliding > 0);
                let listed = kicked(&g, |a| {
                    kick_listed::<false>(a, &list, args);
                });
                let masked = kicked(&g, |a| {
                    kick_masked::<false>(a, &awake, args);
                });
                assert!(listed == masked, "untracked, {rotation:?}");
            }
        }
        // The drift, with a grain that leaves the cell, asleep and awake.
        let x: Vec<f64> = (0..n).map(|i| 1e-3 * (i as f64).sin()).collect();
        let y: Vec<f64> = x.iter().map(|x| -x).collect();
        let mut grains = Particles::at_rest(&x, &y, &vec![0; n], [1e-3; 2], 1e-3, 1e3);
        for i in 0..n {
            grains.vx[i] = g.vx[i];
            grains.vy[i] = if i % 7 == 0 { 0.0 } else { g.vy[i] };
        }
        let half = 2e-3;
        let mut leaving = awake.clone();
        for (i, speed) in [(1, 1e3), (4, 1e3), (n - 1, f64::NAN)] {
            grains.vx[i] = speed;
            leaving[i] = i != 1;
        }
        for flags in [&awake, &leaving] {
            let list: Vec<u32> = (0..n as u32).filter(|&i| flags[i as usize]).collect();
            let (mut a, mut b) = (grains.clone(), grains.clone());
            let (mut qa, mut qb) = (g.quiet.clone(), g.quiet.clone());
            let out_a = drift_listed::<true>(&mut a, &mut qa, &list, 1e-3, half);
            let out_b = drift_masked::<true>(&mut b, &mut qb, flags, 1e-3, half);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(out_a, out_b);
            assert!(bits(&a.x) == bits(&b.x) && bits(&a.y) == bits(&b.y) && qa == qb);
        }
    }
}
