//! The input of a simulation: the cell, the grains, the intruder, the
//! materials and the ten model coefficients (docs/model.md), plus the
//! numerics. Everything is SI (m, kg, s).

use super::active::SleepThresholds;
use super::contact_law::{ContactLaw, Material};
use super::error::EngineError;
use super::variants::ModelVariants;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The ten swept model coefficients of the study (docs/model.md, Table 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Coefficients {
    /// Sliding friction grain–grain [-] (base 1.2).
    pub mu_gg: f64,
    /// Sliding friction grain–intruder [-] (base 1.8).
    pub mu_gi: f64,
    /// Sliding friction grain–wall [-] (base 0.4).
    pub mu_gw: f64,
    /// Restitution grain–grain [-] (base 0.3).
    pub e_gg: f64,
    /// Restitution grain–intruder [-] (base 0.7).
    pub e_gi: f64,
    /// Restitution grain–wall [-] (base 0.7).
    pub e_gw: f64,
    /// Dynamic friction grain–plate [-] (base 0.4).
    pub mu_base_dyn_g: f64,
    /// Static friction grain–plate [-] (base 0.7).
    pub mu_base_stat_g: f64,
    /// Dynamic friction intruder–plate [-] (base 0.7).
    pub mu_base_dyn_i: f64,
    /// Static/dynamic switch speed v′ [m/s] (base 5.0e-4).
    pub v_threshold: f64,
}

impl Default for Coefficients {
    fn default() -> Self {
        Coefficients {
            mu_gg: 1.2,
            mu_gi: 1.8,
            mu_gw: 0.4,
            e_gg: 0.3,
            e_gi: 0.7,
            e_gw: 0.7,
            mu_base_dyn_g: 0.4,
            mu_base_stat_g: 0.7,
            mu_base_dyn_i: 0.7,
            v_threshold: 5.0e-4,
        }
    }
}

/// What kind of value a coefficient is, for validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoefficientKind {
    /// A friction coefficient: μ ≥ 0.
    Friction,
    /// A restitution coefficient: 0 < e ≤ 1.
    Restitution,
    /// A speed: v′ > 0 [m/s].
    Speed,
}

impl Coefficients {
    /// The keys of the ten coefficients, in docs/model.md order.
    pub const KEYS: [&'static str; 10] = [
        "mu_gg",
        "mu_gi",
        "mu_gw",
        "e_gg",
        "e_gi",
        "e_gw",
        "mu_base_dyn_g",
        "mu_base_stat_g",
        "mu_base_dyn_i",
        "v_threshold",
    ];

    /// The kind of the coefficient `key`, or None if `key` is not one of [`Self::KEYS`].
    pub fn kind(key: &str) -> Option<CoefficientKind> {
        match key {
            "mu_gg" | "mu_gi" | "mu_gw" | "mu_base_dyn_g" | "mu_base_stat_g" | "mu_base_dyn_i" => {
                Some(CoefficientKind::Friction)
            }
            "e_gg" | "e_gi" | "e_gw" => Some(CoefficientKind::Restitution),
            "v_threshold" => Some(CoefficientKind::Speed),
            _ => None,
        }
    }

    /// A mutable reference to the coefficient named `key`.
    pub fn get_mut(&mut self, key: &str) -> Option<&mut f64> {
        Some(match key {
            "mu_gg" => &mut self.mu_gg,
            "mu_gi" => &mut self.mu_gi,
            "mu_gw" => &mut self.mu_gw,
            "e_gg" => &mut self.e_gg,
            "e_gi" => &mut self.e_gi,
            "e_gw" => &mut self.e_gw,
            "mu_base_dyn_g" => &mut self.mu_base_dyn_g,
            "mu_base_stat_g" => &mut self.mu_base_stat_g,
            "mu_base_dyn_i" => &mut self.mu_base_dyn_i,
            "v_threshold" => &mut self.v_threshold,
            _ => return None,
        })
    }

    /// The value of the coefficient named `key`.
    pub fn get(&self, key: &str) -> Option<f64> {
        let mut copy = *self;
        copy.get_mut(key).map(|v| *v)
    }

    /// Set the coefficient `key` to `value`, checking both.
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), String> {
        check_coefficient(key, value)?;
        *self.get_mut(key).expect("checked key") = value;
        Ok(())
    }

    /// Every problem with these values, as `key: message` strings.
    pub fn problems(&self) -> Vec<String> {
        Self::KEYS
            .iter()
            .filter_map(|k| check_coefficient(k, self.get(k).unwrap()).err())
            .map(|m| m.to_string())
            .collect()
    }
}

/// Check one coefficient value; the error names the key, what is wrong and what is valid.
pub fn check_coefficient(key: &str, value: f64) -> Result<(), String> {
    let kind = Coefficients::kind(key).ok_or_else(|| {
        format!(
            "'{key}' is not a model coefficient (expected one of {})",
            Coefficients::KEYS.join(", ")
        )
    })?;
    coefficient_value_problem(kind, value).map_or(Ok(()), |m| Err(format!("{key}: {m}")))
}

/// What is wrong with `value` as a coefficient of `kind`, if anything.
pub fn coefficient_value_problem(kind: CoefficientKind, value: f64) -> Option<String> {
    if !value.is_finite() {
        return Some(format!("{value} is not a finite number"));
    }
    match kind {
        CoefficientKind::Friction if value < 0.0 => {
            Some(format!("{value} is not a friction coefficient (mu >= 0)"))
        }
        CoefficientKind::Restitution if !(value > 0.0 && value <= 1.0) => Some(format!(
            "{value} is not a restitution coefficient (0 < e <= 1; e = 0 would need ln 0)"
        )),
        CoefficientKind::Speed if value <= 0.0 => Some(format!(
            "{value} is not a switch speed (v_threshold > 0, in m/s)"
        )),
        _ => None,
    }
}

/// Geometry and materials of a scene (docs/model.md). Lengths in m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Nominal side of the square cell [m]; the cell actually used is
    /// [`Scene::box_side`], which sets φ to exactly `packing_fraction`.
    pub nominal_box_side: f64,
    /// Packing fraction φ0 with the intruder's area removed (eq. P) [-].
    pub packing_fraction: f64,
    /// Number of small grains.
    pub n_small: usize,
    /// Number of large grains.
    pub n_large: usize,
    /// Diameter of the small grains d_s [m].
    pub small_diameter: f64,
    /// Diameter of the large grains d_l [m].
    pub large_diameter: f64,
    /// Thickness of every grain h_g [m].
    pub grain_thickness: f64,
    /// Diameter of the intruder d_i [m].
    pub intruder_diameter: f64,
    /// Thickness of the intruder h_i [m].
    pub intruder_thickness: f64,
    /// x of the intruder centre at the start [m] (y = 0).
    pub intruder_start_x: f64,
    /// x of the intruder centre at the end of the full travel [m].
    pub intruder_end_x: f64,
    /// Half side of the central square region of interest [m].
    pub roi_half_width: f64,
    /// Material of the grains.
    pub grain_material: Material,
    /// Material of the intruder.
    pub intruder_material: Material,
    /// Material of the walls.
    pub wall_material: Material,
    /// Gravity normal to the plate [m/s²].
    pub gravity: f64,
}

impl Scene {
    /// The study's scene: 400 mm cell, 4832 + 3092 grains, φ0 = 0.76 (docs/model.md).
    pub fn paper() -> Scene {
        Scene {
            nominal_box_side: 0.4,
            packing_fraction: 0.76,
            n_small: 4832,
            n_large: 3092,
            small_diameter: 4e-3,
            large_diameter: 5e-3,
            grain_thickness: 3.2e-3,
            intruder_diameter: 16e-3,
            intruder_thickness: 3.6e-3,
            intruder_start_x: -0.160,
            intruder_end_x: 0.160,
            roi_half_width: 0.080,
            grain_material: Material::POLYURETHANE,
            intruder_material: Material::STEEL,
            wall_material: Material::GLASS,
            gravity: 9.81,
        }
    }

    /// A reduced square cell of side `box_side` [m] with the paper's φ0, size
    /// ratio and small/large number ratio. The intruder runs between
    /// ±(box_side/2 − 1.25 d_i) (a gap of about three grains to the walls), the
    /// region of interest keeps the paper's 0.4 of the cell side.
    pub fn scaled(box_side: f64) -> Scene {
        Scene::scaled_with_fraction(box_side, Scene::paper().packing_fraction)
    }

    /// [`Scene::scaled`] at packing fraction `phi`: the grain count follows φ.
    pub fn scaled_with_fraction(box_side: f64, phi: f64) -> Scene {
        let paper = Scene::paper();
        let small_fraction = paper.n_small as f64 / (paper.n_small + paper.n_large) as f64;
        let grain_area = phi * (box_side * box_side - PI / 4.0 * paper.intruder_diameter.powi(2));
        let mean_disk_area = PI / 4.0
            * (small_fraction * paper.small_diameter.powi(2)
                + (1.0 - small_fraction) * paper.large_diameter.powi(2));
        let n = (grain_area / mean_disk_area).round().max(0.0);
        let n_small = (n * small_fraction).round() as usize;
        let n_large = n as usize - n_small;
        let end = box_side / 2.0 - 1.25 * paper.intruder_diameter;
        Scene {
            nominal_box_side: box_side,
            packing_fraction: phi,
            n_small,
            n_large,
            intruder_start_x: -end,
            intruder_end_x: end,
            roi_half_width: 0.2 * box_side,
            ..paper
        }
    }

    /// The reduced scene of tests and quick runs: an 80 mm cell (307 grains).
    pub fn small() -> Scene {
        Scene::scaled(0.080)
    }

    /// The same scene with the cell side set to `side` [m] by choosing φ0
    /// to match the grain counts (for hand-built scenes).
    pub fn with_box_side(mut self, side: f64) -> Scene {
        self.nominal_box_side = side;
        self.packing_fraction =
            self.grain_area() / (side * side - PI / 4.0 * self.intruder_diameter.powi(2));
        self
    }

    /// Total number of grains.
    pub fn grain_count(&self) -> usize {
        self.n_small + self.n_large
    }

    /// Area of all grains (π/4)(N_s d_s² + N_l d_l²) [m²].
    pub fn grain_area(&self) -> f64 {
        PI / 4.0
            * (self.n_small as f64 * self.small_diameter.powi(2)
                + self.n_large as f64 * self.large_diameter.powi(2))
    }

    /// Side of the cell actually simulated [m]: the square whose area, less
    /// the intruder's, makes φ exactly φ0 (eq. P) with the given grain counts.
    /// For the paper scene this is 399.976 mm instead of 400 mm, since the
    /// study's counts give φ = 0.75991 in a 400 mm cell.
    pub fn box_side(&self) -> f64 {
        (self.grain_area() / self.packing_fraction + PI / 4.0 * self.intruder_diameter.powi(2))
            .sqrt()
    }

    /// Packing fraction of eq. P for the simulated cell [-].
    pub fn packing_fraction_of_cell(&self) -> f64 {
        let l = self.box_side();
        self.grain_area() / (l * l - PI / 4.0 * self.intruder_diameter.powi(2))
    }

    /// The full travel of the intruder from start to end [m].
    pub fn full_travel(&self) -> f64 {
        self.intruder_end_x - self.intruder_start_x
    }

    /// Every problem with this scene, as messages naming the field.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        let positive = [
            ("nominal_box_side", self.nominal_box_side),
            ("small_diameter", self.small_diameter),
            ("large_diameter", self.large_diameter),
            ("grain_thickness", self.grain_thickness),
            ("intruder_diameter", self.intruder_diameter),
            ("intruder_thickness", self.intruder_thickness),
            ("roi_half_width", self.roi_half_width),
            ("gravity", self.gravity),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                out.push(format!(
                    "{name}: {v} must be a positive length (m) or acceleration (m/s^2)"
                ));
            }
        }
        if !(self.packing_fraction > 0.0 && self.packing_fraction < 0.83) {
            out.push(format!(
                "packing_fraction: {} must be in (0, 0.83): a stress-free packing exists only below jamming",
                self.packing_fraction
            ));
        }
        if self.grain_count() == 0 {
            out.push("n_small + n_large: a scene needs at least one grain".into());
        }
        for (name, m) in [
            ("grain_material", &self.grain_material),
            ("intruder_material", &self.intruder_material),
            ("wall_material", &self.wall_material),
        ] {
            if !(m.youngs_modulus > 0.0
                && m.density > 0.0
                && m.poisson_ratio > -1.0
                && m.poisson_ratio < 0.5 + 1e-12)
            {
                out.push(format!(
                    "{name}: E = {} Pa, nu = {}, rho = {} kg/m^3 must have E > 0, rho > 0, -1 < nu <= 0.5",
                    m.youngs_modulus, m.poisson_ratio, m.density
                ));
            }
        }
        if !out.is_empty() {
            return out;
        }
        let half = self.box_side() / 2.0;
        let ri = self.intruder_diameter / 2.0;
        for (name, x) in [
            ("intruder_start_x", self.intruder_start_x),
            ("intruder_end_x", self.intruder_end_x),
        ] {
            if x.abs() + ri >= half {
                out.push(format!(
                    "{name}: {x} m puts the intruder (radius {ri} m) on or through a wall of the cell (half side {half:.6} m); the intruder must not touch the walls"
                ));
            }
        }
        if self.intruder_end_x <= self.intruder_start_x {
            out.push(format!(
                "intruder_end_x: {} m must be beyond intruder_start_x = {} m (the intruder moves along +x)",
                self.intruder_end_x, self.intruder_start_x
            ));
        }
        if ri >= half {
            out.push("intruder_diameter: the intruder does not fit in the cell".into());
        }
        out
    }
}

/// Numerical settings of a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Numerics {
    /// Time step Δt [s] (default: the study's 3.2e-6 s).
    pub dt: f64,
    /// Contact law (default cylinder).
    pub law: ContactLaw,
    /// Verlet-list skin [m] (default 0.5 mm); the list is rebuilt once a body
    /// has moved half of it.
    pub skin: f64,
    /// Travel of the intruder between two stored samples [m] (default 0.1 mm).
    pub sample_interval: f64,
    /// Steps between two energy-balance checks (default 1000).
    pub energy_check_steps: u64,
    /// When grains may sleep (default: zero thresholds, exact).
    pub sleep: SleepThresholds,
    /// Grain stiffness scaling s: the grains' Young's modulus is E × s
    /// (default 1; s < 1 allows a longer Δt, as the study did for steel).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub stiffness_scale: f64,
    /// Inertia scaling at fixed weight s: every density × s and g / s, so
    /// that the plate's friction forces μ m g stay the same while the
    /// bodies respond s times more slowly (default 1).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub inertia_scale: f64,
    /// Run the whole travel even after the intruder has left the region of
    /// interest (default false: the run ends at the first step beyond it,
    /// when no drag statistic can change any more; its last sample is
    /// stored there).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub full_travel: bool,
}

fn one() -> f64 {
    1.0
}

/// Whether a scale is the default 1: then it is left out of the JSON, so
/// that a job without scaling keeps the identity it had before scalings existed.
fn is_one(x: &f64) -> bool {
    *x == 1.0
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            dt: 3.2e-6,
            law: ContactLaw::Cylinder,
            skin: 0.5e-3,
            sample_interval: 0.1e-3,
            energy_check_steps: 1000,
            sleep: SleepThresholds::default(),
            stiffness_scale: 1.0,
            inertia_scale: 1.0,
            full_travel: false,
        }
    }
}

impl Numerics {
    /// Every problem with these settings.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        if !(self.dt.is_finite() && self.dt > 0.0) {
            out.push(format!("dt: {} must be a positive time step in s", self.dt));
        }
        if !(self.skin.is_finite() && self.skin > 0.0) {
            out.push(format!(
                "skin: {} must be a positive length in m",
                self.skin
            ));
        }
        if !(self.sample_interval.is_finite() && self.sample_interval > 0.0) {
            out.push(format!(
                "sample_interval: {} must be a positive travel in m",
                self.sample_interval
            ));
        }
        for (name, v) in [
            ("stiffness_scale", self.stiffness_scale),
            ("inertia_scale", self.inertia_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                out.push(format!(
                    "{name}: {v} must be a positive factor (1: unscaled)"
                ));
            }
        }
        if self.energy_check_steps == 0 {
            out.push("energy_check_steps: must be at least 1".into());
        }
        out.extend(self.sleep.problems());
        out
    }
}

/// Everything one simulation needs: scene, coefficients, numerics, the
/// intruder's speed and travel, and the seed of the packing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// The cell, grains and intruder.
    pub scene: Scene,
    /// The ten model coefficients.
    pub coefficients: Coefficients,
    /// Time step, law and sampling.
    pub numerics: Numerics,
    /// Intruder speed V0 [m/s] along +x.
    pub v0: f64,
    /// Travel of the intruder [m]; at most the scene's full travel.
    pub travel: f64,
    /// Seed of the initial packing.
    pub seed: u64,
    /// The model variants; left out of the JSON while every one is the
    /// default, so that the ids of jobs of the default model never change.
    #[serde(default, skip_serializing_if = "ModelVariants::is_default")]
    pub model: ModelVariants,
}

impl SimConfig {
    /// The study's defaults on `scene` at speed `v0` [m/s] over its full travel.
    pub fn new(scene: Scene, v0: f64, seed: u64) -> SimConfig {
        let travel = scene.full_travel();
        SimConfig {
            scene,
            coefficients: Coefficients::default(),
            numerics: Numerics::default(),
            v0,
            travel,
            seed,
            model: ModelVariants::default(),
        }
    }

    /// Check everything; all problems are reported together.
    pub fn validate(&self) -> Result<(), EngineError> {
        let mut out = self.scene.problems();
        out.extend(self.coefficients.problems());
        out.extend(self.numerics.problems());
        if !(self.v0.is_finite() && self.v0 > 0.0) {
            out.push(format!("v0: {} must be a positive speed in m/s", self.v0));
        }
        let full = self.scene.full_travel();
        if !(self.travel.is_finite() && self.travel > 0.0 && self.travel <= full * (1.0 + 1e-12)) {
            out.push(format!(
                "travel: {} m must be positive and at most the scene's full travel {} m",
                self.travel, full
            ));
        }
        if out.is_empty() {
            Ok(())
        } else {
            Err(EngineError::InvalidConfig(out))
        }
    }

    /// The scene as simulated: the grains' Young's modulus × the stiffness
    /// scale, every density × the inertia scale and gravity / it (docs/model.md
    /// §2 and §5 with the numerics' scalings; the scene itself when both are 1).
    pub fn simulated_scene(&self) -> Scene {
        let mut s = self.scene.clone();
        let n = &self.numerics;
        if n.stiffness_scale != 1.0 {
            s.grain_material.youngs_modulus *= n.stiffness_scale;
        }
        if n.inertia_scale != 1.0 {
            for m in [
                &mut s.grain_material,
                &mut s.intruder_material,
                &mut s.wall_material,
            ] {
                m.density *= n.inertia_scale;
            }
            s.gravity /= n.inertia_scale;
        }
        s
    }

    /// Number of steps the travel takes at Δt.
    pub fn step_count(&self) -> u64 {
        (self.travel / self.v0 / self.numerics.dt).ceil() as u64
    }

    /// Steps the run takes: [`SimConfig::step_count`], or fewer if the
    /// intruder leaves the region of interest before the end of the travel
    /// and the whole travel was not asked for ([`Numerics::full_travel`]).
    pub fn run_steps(&self) -> u64 {
        let steps = self.step_count();
        match self.roi_exit_step() {
            Some(exit) if !self.numerics.full_travel => steps.min(exit),
            _ => steps,
        }
    }

    /// The first step at which the intruder is beyond the region of
    /// interest, having started before its far edge; the intruder's x at
    /// step s is computed as the engine does.
    pub fn roi_exit_step(&self) -> Option<u64> {
        let roi = self.scene.roi_half_width;
        let start = self.scene.intruder_start_x;
        let dt = self.numerics.dt;
        let x_at = |s: u64| start + self.v0 * (s as f64 * dt);
        if !(start <= roi && self.v0 > 0.0) {
            return None;
        }
        let mut s = ((roi - start) / (self.v0 * dt)).floor().max(0.0) as u64;
        while s > 0 && x_at(s - 1) > roi {
            s -= 1;
        }
        while x_at(s) <= roi {
            s += 1;
        }
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_cell_is_adjusted_to_phi0() {
        let s = Scene::paper();
        assert!((s.packing_fraction_of_cell() - 0.76).abs() < 1e-12);
        assert!((s.box_side() - 0.4).abs() < 1e-4);
        assert!(s.problems().is_empty());
    }

    #[test]
    fn small_scene_keeps_the_ratios() {
        let s = Scene::small();
        let paper = Scene::paper();
        let r = s.n_small as f64 / s.grain_count() as f64;
        let rp = paper.n_small as f64 / paper.grain_count() as f64;
        assert!((r - rp).abs() < 0.01, "{r} vs {rp}");
        assert!((s.box_side() - 0.08).abs() < 0.002);
        assert!(s.problems().is_empty(), "{:?}", s.problems());
    }

    #[test]
    fn coefficient_checks_name_the_key() {
        let mut c = Coefficients::default();
        assert!(c.set("e_gi", 1.05).unwrap_err().contains("e_gi"));
        assert!(c.set("e_gg", 0.0).is_err());
        assert!(c.set("mu_gg", -0.1).is_err());
        assert!(c.set("v_threshold", 0.0).is_err());
        assert!(c
            .set("nope", 1.0)
            .unwrap_err()
            .contains("not a model coefficient"));
        c.set("mu_gw", 0.0).unwrap();
        assert_eq!(c.mu_gw, 0.0);
        assert!(c.problems().is_empty());
    }
}
