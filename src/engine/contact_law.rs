//! Contact laws between disks (docs/model.md): the DESIgn cylinder law and its
//! `hooke` and `hertz` variants, plus the per-pair constants they need.
//!
//! A contact law is split as in LAMMPS GRANULAR: a normal stiffness chosen by
//! name, a damping form and a tangential spring with a Coulomb cap, all shared
//! by grain–grain, grain–intruder and grain–wall contacts. Everything that
//! does not depend on the overlap is folded into [`PairParams`] once, so that
//! the hot loop only evaluates the overlap-dependent part.

use super::variants::{CoulombTest, ModelVariants, RestitutionMapping, TangentialStiffness};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// Coefficients of the rational fit f(x) of the cylinder law (docs/model.md).
pub(crate) const P1: f64 = 0.9117;
pub(crate) const P2: f64 = 0.2722;
pub(crate) const P3: f64 = 0.003324;
pub(crate) const Q1: f64 = 1.524;
pub(crate) const Q2: f64 = 0.03159;

/// Upper end of the dimensionless overlap x = δ r_c / (2 h_m²) for which the
/// fit f(x) is valid. A larger overlap is unphysical and is treated as an
/// instability for every law.
pub const FIT_X_MAX: f64 = 0.2;

/// The rational fit f(x) of the cylinder contact law (dimensionless).
#[inline(always)]
pub fn cylinder_f(x: f64) -> f64 {
    (P1 * x * x + P2 * x + P3) / (x * x + Q1 * x + Q2)
}

/// Which normal/tangential stiffness law a simulation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "lowercase")]
pub enum ContactLaw {
    /// DESIgn cylinder law: κ_n = π E_c h_m f(x) (default, the right one for disks).
    Cylinder,
    /// Linear law: κ_n, κ_t fixed at the cylinder law's x → 0 values.
    Hooke,
    /// Sphere law: κ_n = (4/3) E_c sqrt(r_c δ_n), κ_t = 8 G_c sqrt(r_c δ_n).
    Hertz,
}

impl ContactLaw {
    /// All laws, in a fixed order (for benchmarks and listings).
    pub const ALL: [ContactLaw; 3] = [ContactLaw::Cylinder, ContactLaw::Hooke, ContactLaw::Hertz];

    /// The law's name as used on the command line and in specs.
    pub fn name(self) -> &'static str {
        match self {
            ContactLaw::Cylinder => "cylinder",
            ContactLaw::Hooke => "hooke",
            ContactLaw::Hertz => "hertz",
        }
    }
}

impl fmt::Display for ContactLaw {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ContactLaw {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cylinder" => Ok(ContactLaw::Cylinder),
            "hooke" => Ok(ContactLaw::Hooke),
            "hertz" => Ok(ContactLaw::Hertz),
            other => Err(format!(
                "unknown contact law '{other}' (expected cylinder, hooke or hertz)"
            )),
        }
    }
}

/// Elastic constants of a material.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus E [Pa].
    pub youngs_modulus: f64,
    /// Poisson's ratio ν [-].
    pub poisson_ratio: f64,
    /// Density ρ [kg/m³].
    pub density: f64,
}

impl Material {
    /// Steel of the intruder, E reduced to 1.96e9 Pa as in the study (docs/model.md).
    pub const STEEL: Material = Material {
        youngs_modulus: 1.96e9,
        poisson_ratio: 0.29,
        density: 7800.0,
    };
    /// Photoelastic polyurethane of the grains (docs/model.md).
    pub const POLYURETHANE: Material = Material {
        youngs_modulus: 4.14e6,
        poisson_ratio: 0.50,
        density: 1280.0,
    };
    /// Glass of the walls and the plate (docs/model.md).
    pub const GLASS: Material = Material {
        youngs_modulus: 0.64e11,
        poisson_ratio: 0.23,
        density: 2500.0,
    };
}

/// Effective Young's modulus E_c = [(1 − ν_i²)/E_i + (1 − ν_j²)/E_j]⁻¹ [Pa].
pub fn effective_youngs_modulus(a: &Material, b: &Material) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio.powi(2)) / a.youngs_modulus
        + (1.0 - b.poisson_ratio.powi(2)) / b.youngs_modulus)
}

/// Effective shear modulus in the standard Mindlin form used by DESIgn:
/// G_c = [2(2 − ν_i)(1 + ν_i)/E_i + 2(2 − ν_j)(1 + ν_j)/E_j]⁻¹ [Pa].
pub fn effective_shear_modulus(a: &Material, b: &Material) -> f64 {
    let term =
        |m: &Material| 2.0 * (2.0 - m.poisson_ratio) * (1.0 + m.poisson_ratio) / m.youngs_modulus;
    1.0 / (term(a) + term(b))
}

/// Effective shear modulus as the study prints it, with the signs of ν
/// swapped inside the products: G_c = [2(2 + ν_i)(1 − ν_i)/E_i + 2(2 + ν_j)(1 − ν_j)/E_j]⁻¹ [Pa]
/// (the `tangential_stiffness = printed` variant; κ_t/κ_n = 1.8 for two ν = 0.5 grains).
pub fn printed_shear_modulus(a: &Material, b: &Material) -> f64 {
    let term =
        |m: &Material| 2.0 * (2.0 + m.poisson_ratio) * (1.0 - m.poisson_ratio) / m.youngs_modulus;
    1.0 / (term(a) + term(b))
}

/// The effective shear modulus of the chosen tangential-stiffness variant [Pa].
pub fn shear_modulus_of(variant: TangentialStiffness, a: &Material, b: &Material) -> f64 {
    match variant {
        TangentialStiffness::Mindlin => effective_shear_modulus(a, b),
        TangentialStiffness::Printed => printed_shear_modulus(a, b),
    }
}

/// β = ln e / sqrt(ln² e + π²) (β ≤ 0) for a restitution coefficient 0 < e ≤ 1.
pub fn damping_beta(restitution: f64) -> f64 {
    let ln_e = restitution.ln();
    ln_e / (ln_e * ln_e + PI * PI).sqrt()
}

/// Geometry and materials of one kind of contact, as the law needs them.
#[derive(Debug, Clone, Copy)]
pub struct PairGeometry {
    /// Effective radius r_c [m] (the grain's radius against a wall).
    pub radius: f64,
    /// Effective mass m_c [kg] (the grain's mass against a wall or the kinematic intruder).
    pub mass: f64,
    /// Smaller thickness h_m of the two bodies [m].
    pub thickness: f64,
    /// Effective Young's modulus E_c [Pa].
    pub youngs: f64,
    /// Effective shear modulus G_c [Pa].
    pub shear: f64,
    /// Sliding friction coefficient μ of the pair [-].
    pub friction: f64,
    /// Restitution coefficient e of the pair [-], 0 < e ≤ 1.
    pub restitution: f64,
}

/// The overlap-independent constants of one kind of contact under one law.
#[derive(Debug, Clone, Copy)]
pub struct PairParams {
    /// The law in force.
    pub law: ContactLaw,
    /// x per unit overlap: r_c / (2 h_m²) [1/m].
    pub x_per_overlap: f64,
    /// π E_c h_m [N/m]: κ_n = this × f(x) for the cylinder law.
    pub cylinder_prefactor: f64,
    /// κ_n of the hooke law: π E_c h_m f(0) [N/m].
    pub hooke_stiffness: f64,
    /// (4/3) E_c sqrt(r_c) [N/m^1.5]: κ_n = this × sqrt(δ_n) for the hertz law.
    pub hertz_prefactor: f64,
    /// κ_t / κ_n = 6 G_c / E_c [-].
    pub tangential_ratio: f64,
    /// γ_n / sqrt(κ_n) [sqrt(kg)]: −β sqrt(5 m_c) as printed, or −2β sqrt(m_c)
    /// with the `restitution = linear` variant.
    pub normal_damping: f64,
    /// γ_t / sqrt(κ_n) = −2β sqrt(5 (G_c/E_c) m_c) [sqrt(kg)].
    pub tangential_damping: f64,
    /// Sliding friction μ [-].
    pub friction: f64,
    /// What the Coulomb cap is compared with.
    pub coulomb: CoulombTest,
}

impl PairParams {
    /// Fold a contact's geometry into the constants of `law` (default model).
    pub fn new(law: ContactLaw, g: &PairGeometry) -> PairParams {
        PairParams::with_variants(law, g, &ModelVariants::default())
    }

    /// Fold a contact's geometry into the constants of `law` under the model
    /// variants `model` (the restitution mapping and the Coulomb test; the
    /// tangential-stiffness variant is already in `g.shear`).
    pub fn with_variants(law: ContactLaw, g: &PairGeometry, model: &ModelVariants) -> PairParams {
        let beta = damping_beta(g.restitution);
        let shear_ratio = g.shear / g.youngs;
        let cylinder_prefactor = PI * g.youngs * g.thickness;
        PairParams {
            law,
            x_per_overlap: g.radius / (2.0 * g.thickness * g.thickness),
            cylinder_prefactor,
            hooke_stiffness: cylinder_prefactor * cylinder_f(0.0),
            hertz_prefactor: 4.0 / 3.0 * g.youngs * g.radius.sqrt(),
            tangential_ratio: 6.0 * shear_ratio,
            normal_damping: match model.restitution {
                RestitutionMapping::Printed => -beta * (5.0 * g.mass).sqrt(),
                // ζ = γ_n / (2 sqrt(κ_n m_c)) = −β, and a linear spring–dashpot
                // that ends at δ = 0 leaves with e = exp(−π ζ / sqrt(1 − ζ²)) = e.
                RestitutionMapping::Linear => -2.0 * beta * g.mass.sqrt(),
            },
            tangential_damping: -2.0 * beta * (5.0 * shear_ratio * g.mass).sqrt(),
            friction: g.friction,
            coulomb: model.coulomb,
        }
    }

    /// Normal stiffness κ_n [N/m] at overlap δ_n [m] (δ_n > 0).
    #[inline(always)]
    pub fn normal_stiffness(&self, overlap: f64) -> f64 {
        match self.law {
            ContactLaw::Cylinder => {
                self.cylinder_prefactor * cylinder_f(overlap * self.x_per_overlap)
            }
            ContactLaw::Hooke => self.hooke_stiffness,
            ContactLaw::Hertz => self.hertz_prefactor * overlap.sqrt(),
        }
    }
}

/// The result of one contact evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// Normal force F_n [N] along n (positive pushes the bodies apart).
    pub normal: f64,
    /// Tangential force F_t [N] along t on body i (−F_t t on body j).
    pub tangential: f64,
    /// Whether the Coulomb cap was reached (the contact slides).
    pub sliding: bool,
}

/// Evaluate a contact (docs/model.md) and advance its tangential history.
///
/// `overlap` δ_n > 0 [m], `normal_velocity` v_n [m/s] (negative while
/// approaching), `tangential_velocity` v_t [m/s], `history` δ_t [m], `dt` [s].
/// A net attractive normal force (possible while separating) is not clipped,
/// as in the DESIgn default; the Coulomb cap uses |F_n|.
#[inline(always)]
pub fn contact_force(
    p: &PairParams,
    overlap: f64,
    normal_velocity: f64,
    tangential_velocity: f64,
    history: &mut f64,
    dt: f64,
) -> ContactForce {
    let kn = p.normal_stiffness(overlap);
    let sqrt_kn = kn.sqrt();
    let normal = kn * overlap - p.normal_damping * sqrt_kn * normal_velocity;

    let kt = p.tangential_ratio * kn;
    let mut delta_t = *history + tangential_velocity * dt;
    let cap = p.friction * normal.abs();
    let spring = kt * delta_t;
    if p.coulomb == CoulombTest::SpringDamping {
        let damping = p.tangential_damping * sqrt_kn * tangential_velocity;
        let (tangential, sliding) =
            cap_trial_force(-spring - damping, damping, cap, kt, &mut delta_t);
        *history = delta_t;
        return ContactForce {
            normal,
            tangential,
            sliding,
        };
    }
    let (tangential, sliding) = if spring.abs() > cap {
        let s = delta_t.signum();
        delta_t = if kt > 0.0 { cap * s / kt } else { 0.0 };
        (-cap * s, true)
    } else {
        (
            -spring - p.tangential_damping * sqrt_kn * tangential_velocity,
            false,
        )
    };
    *history = delta_t;
    ContactForce {
        normal,
        tangential,
        sliding,
    }
}

/// The `coulomb = spring_damping` test: the whole trial force −κ_t δ_t − γ_t v_t
/// against the cap μ |F_n|. A sliding contact exerts the cap along the trial
/// force and keeps the δ_t whose spring plus damping give it,
/// δ_t = −(F_t + γ_t v_t)/κ_t (as LAMMPS gran/hooke/history rescales its
/// shear history). `damping` is γ_t v_t [N]; returns (F_t, sliding).
#[inline(always)]
fn cap_trial_force(trial: f64, damping: f64, cap: f64, kt: f64, delta_t: &mut f64) -> (f64, bool) {
    if trial.abs() <= cap {
        return (trial, false);
    }
    let capped = cap * trial.signum();
    *delta_t = if kt > 0.0 {
        -(capped + damping) / kt
    } else {
        0.0
    };
    (capped, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_matches_the_tabulated_form() {
        // f(0) = p3/q2; f(0.2) by hand from the coefficients of docs/model.md
        assert!((cylinder_f(0.0) - 0.003324 / 0.03159).abs() < 1e-15);
        let x: f64 = 0.2;
        let by_hand = (0.9117 * 0.04 + 0.2722 * 0.2 + 0.003324) / (0.04 + 1.524 * 0.2 + 0.03159);
        assert!((cylinder_f(x) - by_hand).abs() < 1e-15);
    }

    #[test]
    fn law_names_round_trip() {
        for law in ContactLaw::ALL {
            assert_eq!(law.name().parse::<ContactLaw>().unwrap(), law);
        }
        assert!("sphere".parse::<ContactLaw>().is_err());
    }
}
