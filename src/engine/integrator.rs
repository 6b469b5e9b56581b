//! Velocity Verlet (kick–drift–kick) and the stability estimates and guards
//! of docs/model.md

use super::basal::{half_kick, BasalFriction};
use super::contact_law::{ContactLaw, PairParams};
use super::particles::Particles;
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
    if inside {
        return None;
    }
    (0..n).find(|&i| !(x[i].abs() < half && y[i].abs() < half))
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
    pub(crate) mass: &'a [f64],
    pub(crate) inertia: &'a [f64],
    pub(crate) species: &'a [u8],
    pub(crate) held: &'a mut [bool],
    pub(crate) quiet: &'a mut [bool],
}

/// What a half kick of a run of grains needs besides their arrays: the
/// plate's friction on translation and (with `plate_torque = on`) on spin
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
    let arrays = KickArrays {
        vx: &mut g.vx,
        vy: &mut g.vy,
        omega: &mut g.omega,
        fx: &g.fx,
        fy: &g.fy,
        torque: &g.torque,
        mass: &g.mass,
        inertia: &g.inertia,
        species: &g.species,
        held,
        quiet,
    };
    kick_arrays::<TRACK>(arrays, args);
}

/// Half kick of length `h` [s] of a run of grains, in a loop whose slices
/// all have one length (so that indexing needs no checks); with `TRACK`,
/// notes in `quiet` which grains the step left exactly as they were.
#[inline(always)]
pub(crate) fn kick_arrays<const TRACK: bool>(
    a: KickArrays,
    (basal, spin_basal, h, spin, first_half): KickArgs,
) {
    let n = a.vx.len();
    let (vx, vy, omega) = (&mut a.vx[..n], &mut a.vy[..n], &mut a.omega[..n]);
    let (fx, fy, torque) = (&a.fx[..n], &a.fy[..n], &a.torque[..n]);
    let (mass, inertia, species) = (&a.mass[..n], &a.inertia[..n], &a.species[..n]);
    let held = &mut a.held[..n];
    let quiet = &mut a.quiet[..n];
    for i in 0..n {
        let k = kick_grain(
            &basal[species[i] as usize],
            spin_basal[species[i] as usize].as_ref(),
            (vx[i], vy[i], omega[i]),
            (fx[i], fy[i], torque[i]),
            (mass[i], inertia[i]),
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

/// Half kick of length `h` [s] of the grains of `list` (each once), in list
/// order on this thread: [`kick_arrays`] for a list of grains. With
/// `TRACK`, notes in `quiet` which grains the step left exactly as they were.
#[inline(always)]
pub(crate) fn kick_listed<const TRACK: bool>(
    a: KickArrays,
    list: &[u32],
    (basal, spin_basal, h, spin, first_half): KickArgs,
) {
    let n = a.vx.len();
    let (vx, vy, omega) = (&mut a.vx[..n], &mut a.vy[..n], &mut a.omega[..n]);
    let (fx, fy, torque) = (&a.fx[..n], &a.fy[..n], &a.torque[..n]);
    let (mass, inertia, species) = (&a.mass[..n], &a.inertia[..n], &a.species[..n]);
    let held = &mut a.held[..n];
    let quiet = &mut a.quiet[..n];
    for &i in list {
        let i = i as usize;
        let k = kick_grain(
            &basal[species[i] as usize],
            spin_basal[species[i] as usize].as_ref(),
            (vx[i], vy[i], omega[i]),
            (fx[i], fy[i], torque[i]),
            (mass[i], inertia[i]),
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
/// contact force and torque, (mass, moment of inertia), plate friction `b`.
#[inline(always)]
pub(crate) fn kick_grain(
    b: &BasalFriction,
    spin_b: Option<&BasalFriction>,
    (vx, vy, omega): (f64, f64, f64),
    (fx, fy, torque): (f64, f64, f64),
    (mass, inertia): (f64, f64),
    h: f64,
    spin: f64,
) -> KickedGrain {
    let inv_m = 1.0 / mass;
    let k = half_kick(b, vx, vy, fx * inv_m, fy * inv_m, h);
    let omega1 = match spin_b {
        None => omega + torque / inertia * h,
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
    fn plate_torque_holds_a_spin_below_its_static_bound_and_not_above() {
        let mut config = SimConfig::new(Scene::small(), 1e-3, 1);
        config.model.plate_torque = variants::PlateTorque::On;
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
                (m, inertia),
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
}
