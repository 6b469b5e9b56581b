//! Struct-of-arrays state of the grains, and the kinematic intruder.

use serde::{Deserialize, Serialize};

/// Grain species of the bidisperse mixture.
pub const SMALL: u8 = 0;
/// Grain species of the bidisperse mixture.
pub const LARGE: u8 = 1;

/// The grains, one `Vec` per field, indexed by a dense grain index that is
/// also the grain's stable id (grains are never reordered). Only the
/// kinematics and forces are serialised: radius, mass, 1/m, inertia and
/// species follow from the packing and the settings and are given back on
/// restore (see [`Particles::take_properties`]).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Particles {
    /// Centre x [m].
    pub x: Vec<f64>,
    /// Centre y [m].
    pub y: Vec<f64>,
    /// Velocity x [m/s].
    pub vx: Vec<f64>,
    /// Velocity y [m/s].
    pub vy: Vec<f64>,
    /// Angular velocity ω [rad/s], counter-clockwise positive.
    pub omega: Vec<f64>,
    /// Net contact force x [N] at the current positions.
    pub fx: Vec<f64>,
    /// Net contact force y [N].
    pub fy: Vec<f64>,
    /// Net contact torque [N m].
    pub torque: Vec<f64>,
    /// Radius [m].
    #[serde(skip)]
    pub radius: Vec<f64>,
    /// Mass m = ρ h π r² [kg].
    #[serde(skip)]
    pub mass: Vec<f64>,
    /// 1/m [1/kg], what the kicks multiply a force by: derived from
    /// `mass` (see [`Particles::derive_inverse_mass`]), so that a half kick
    /// divides only once per grain.
    #[serde(skip)]
    pub inverse_mass: Vec<f64>,
    /// Moment of inertia I = ½ m r² [kg m²].
    #[serde(skip)]
    pub inertia: Vec<f64>,
    /// Species ([`SMALL`] or [`LARGE`]).
    #[serde(skip)]
    pub species: Vec<u8>,
}

impl Particles {
    /// Take radius, mass, 1/m, inertia and species from `from` (the same grains
    /// built afresh), which a serialised state leaves out.
    pub fn take_properties(&mut self, from: Particles) {
        self.radius = from.radius;
        self.mass = from.mass;
        self.inverse_mass = from.inverse_mass;
        self.inertia = from.inertia;
        self.species = from.species;
    }

    /// Grains at rest at the given centres [m] with the given species, radii
    /// `radii[species]` [m], thickness `thickness` [m] and density `density` [kg/m³].
    pub fn at_rest(
        x: &[f64],
        y: &[f64],
        species: &[u8],
        radii: [f64; 2],
        thickness: f64,
        density: f64,
    ) -> Particles {
        let n = x.len();
        assert_eq!(y.len(), n);
        assert_eq!(species.len(), n);
        let radius: Vec<f64> = species.iter().map(|&s| radii[s as usize]).collect();
        let mass: Vec<f64> = radius
            .iter()
            .map(|r| density * thickness * std::f64::consts::PI * r * r)
            .collect();
        let inertia = mass
            .iter()
            .zip(&radius)
            .map(|(m, r)| 0.5 * m * r * r)
            .collect();
        let mut grains = Particles {
            x: x.to_vec(),
            y: y.to_vec(),
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            omega: vec![0.0; n],
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            torque: vec![0.0; n],
            radius,
            mass,
            inverse_mass: vec![],
            inertia,
            species: species.to_vec(),
        };
        grains.derive_inverse_mass();
        grains
    }

    /// Set `inverse_mass` from `mass`, after the masses were made or changed.
    pub fn derive_inverse_mass(&mut self) {
        self.inverse_mass = self.mass.iter().map(|m| 1.0 / m).collect();
    }

    /// Number of grains.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no grains.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Kinetic energy of translation and rotation [J].
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                0.5 * self.mass[i] * (self.vx[i] * self.vx[i] + self.vy[i] * self.vy[i])
                    + 0.5 * self.inertia[i] * self.omega[i] * self.omega[i]
            })
            .sum()
    }
}

/// The steel disk pulled at constant velocity along +x; it does not rotate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intruder {
    /// Centre x [m].
    pub x: f64,
    /// Centre y [m].
    pub y: f64,
    /// Start x [m]: x(t) = start_x + v0 t exactly.
    pub start_x: f64,
    /// Speed V0 [m/s].
    pub v0: f64,
    /// Radius [m].
    pub radius: f64,
    /// Mass [kg] (for the plate friction μ_d,i m g only: the motion is prescribed).
    pub mass: f64,
}
