//! The contact tables: the constants of the contact law (MODEL.md §4) for
//! every kind of contact of a run, by grain species, built from its
//! settings, and the contact modes the critical-step estimate reads; and
//! the plate's friction on spin, another constant of the run.

use super::basal::BasalFriction;
use super::contact_law::{
    effective_youngs_modulus, shear_modulus_of, Material, PairGeometry, PairParams,
};
use super::integrator::ContactMode;
use super::scene::{Scene, SimConfig};
use super::variants::PlateTorque;

/// The contact constants of every kind of contact, by grain species.
#[derive(Debug, Clone, Copy)]
pub struct ContactTables {
    /// Grain pairs by the species of the two grains.
    pub grain_grain: [[PairParams; 2]; 2],
    /// Grain and wall, by the grain's species.
    pub grain_wall: [PairParams; 2],
    /// Grain and intruder, by the grain's species.
    pub grain_intruder: [PairParams; 2],
}

/// Grain mass ρ h π r² [kg] of a species radius `r` [m].
pub(crate) fn grain_mass(s: &Scene, r: f64) -> f64 {
    s.grain_material.density * s.grain_thickness * std::f64::consts::PI * r * r
}

/// The constants of every contact kind, and the modes for the critical step.
pub(crate) fn contact_tables(config: &SimConfig) -> (ContactTables, Vec<ContactMode>) {
    let s = &config.simulated_scene();
    let c = &config.coefficients;
    let law = config.numerics.law;
    let radii = [s.small_diameter / 2.0, s.large_diameter / 2.0];
    let masses = [grain_mass(s, radii[0]), grain_mass(s, radii[1])];
    let names_gg = [
        ["small-small grain pair", "small-large grain pair"],
        ["small-large grain pair", "large-large grain pair"],
    ];
    let names_w = ["small grain-wall", "large grain-wall"];
    let names_i = ["small grain-intruder", "large grain-intruder"];
    let model = &config.model;
    let stiffness = model.tangential_stiffness;
    let geometry =
        |r: f64, m: f64, h: f64, a: &Material, b: &Material, mu: f64, e: f64| PairGeometry {
            radius: r,
            mass: m,
            thickness: h,
            youngs: effective_youngs_modulus(a, b),
            shear: shear_modulus_of(stiffness, a, b),
            friction: mu,
            restitution: e,
        };
    let gm = &s.grain_material;
    let mut modes = Vec::new();
    let mut grain_grain =
        [[PairParams::with_variants(law, &geometry(1.0, 1.0, 1.0, gm, gm, 0.0, 1.0), model); 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            let rc = radii[a] * radii[b] / (radii[a] + radii[b]);
            let mc = masses[a] * masses[b] / (masses[a] + masses[b]);
            let p = PairParams::with_variants(
                law,
                &geometry(rc, mc, s.grain_thickness, gm, gm, c.mu_gg, c.e_gg),
                model,
            );
            grain_grain[a][b] = p;
            if a <= b {
                let inv = 1.0 / masses[a] + 1.0 / masses[b];
                modes.push(ContactMode {
                    name: names_gg[a][b],
                    params: p,
                    inverse_mass: inv,
                    inverse_tangential_mass: 3.0 * inv,
                    damping_mass: mc,
                    reference_overlap: 0.01 * 2.0 * radii[a].min(radii[b]),
                });
            }
        }
    }
    let hi = s.grain_thickness.min(s.intruder_thickness);
    let mut grain_wall = [grain_grain[0][0]; 2];
    let mut grain_intruder = [grain_grain[0][0]; 2];
    for a in 0..2 {
        let w = PairParams::with_variants(
            law,
            &geometry(
                radii[a],
                masses[a],
                s.grain_thickness,
                gm,
                &s.wall_material,
                c.mu_gw,
                c.e_gw,
            ),
            model,
        );
        let ri = s.intruder_diameter / 2.0;
        let rc = radii[a] * ri / (radii[a] + ri);
        let i = PairParams::with_variants(
            law,
            &geometry(rc, masses[a], hi, gm, &s.intruder_material, c.mu_gi, c.e_gi),
            model,
        );
        grain_wall[a] = w;
        grain_intruder[a] = i;
        for (name, p) in [(names_w[a], w), (names_i[a], i)] {
            modes.push(ContactMode {
                name,
                params: p,
                inverse_mass: 1.0 / masses[a],
                inverse_tangential_mass: 3.0 / masses[a],
                damping_mass: masses[a],
                reference_overlap: 0.01 * 2.0 * radii[a],
            });
        }
    }
    (
        ContactTables {
            grain_grain,
            grain_wall,
            grain_intruder,
        },
        modes,
    )
}

/// The plate's friction on spin of each species, unless `plate_torque = off`:
/// a flat disk of radius r under the uniform pressure m g / (π r²) feels at
/// most τ = ∫ μ p r' dA = (2/3) μ m g r, i.e. an angular deceleration
/// τ / I = (4/3) μ g / r with I = ½ m r²; the spin threshold is ω′ = v′/r,
/// the spin whose rim speed is v′. Same static/dynamic rule as translation
/// (`on`), or its static part alone (`static`: no deceleration above ω′,
/// which leaves such a spin the bits it has without plate torque, since
/// the kick's scale |ω|/|ω| is exactly 1 while ω² is finite).
pub fn plate_torque(config: &SimConfig) -> [Option<BasalFriction>; 2] {
    let brakes_fast_spin = match config.model.plate_torque {
        PlateTorque::Off => return [None; 2],
        PlateTorque::Static => false,
        PlateTorque::On => true,
    };
    let s = &config.scene;
    let c = &config.coefficients;
    let spin = |r: f64| BasalFriction {
        dynamic_decel: if brakes_fast_spin {
            4.0 / 3.0 * c.mu_base_dyn_g * s.gravity / r
        } else {
            0.0
        },
        static_decel: 4.0 / 3.0 * c.mu_base_stat_g * s.gravity / r,
        v_threshold: c.v_threshold / r,
        rule: config.model.static_friction,
    };
    [
        Some(spin(s.small_diameter / 2.0)),
        Some(spin(s.large_diameter / 2.0)),
    ]
}
