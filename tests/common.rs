//! Scenes and worlds shared by the tests.

use grainsweep::engine::contact_law::ContactLaw;
use grainsweep::engine::particles::Particles;
use grainsweep::engine::{Scene, SimConfig, World};

/// An empty-ish cell of side `side` [m] for hand-placed grains: the paper's
/// materials and grains, the intruder parked at the left and nearly at rest.
pub fn open_config(side: f64, n_small: usize, n_large: usize, law: ContactLaw) -> SimConfig {
    let scene = Scene {
        n_small,
        n_large,
        intruder_start_x: -side / 2.0 + 0.012,
        intruder_end_x: -side / 2.0 + 0.0121,
        ..Scene::paper()
    }
    .with_box_side(side);
    let mut config = SimConfig::new(scene, 1e-9, 1);
    config.numerics.law = law;
    config
}

/// No plate friction at all: no grain is ever held.
pub fn frictionless_plate(config: &mut SimConfig) {
    config.coefficients.mu_base_dyn_g = 0.0;
    config.coefficients.mu_base_stat_g = 0.0;
    config.coefficients.v_threshold = 1e-12;
}

/// Grains of the scene's species at the given centres [m], at rest.
pub fn grains(config: &SimConfig, centres: &[(f64, f64, u8)]) -> Particles {
    let s = &config.scene;
    let x: Vec<f64> = centres.iter().map(|c| c.0).collect();
    let y: Vec<f64> = centres.iter().map(|c| c.1).collect();
    let sp: Vec<u8> = centres.iter().map(|c| c.2).collect();
    Particles::at_rest(
        &x,
        &y,
        &sp,
        [s.small_diameter / 2.0, s.large_diameter / 2.0],
        s.grain_thickness,
        s.grain_material.density,
    )
}

/// A world of hand-placed grains.
pub fn world(config: SimConfig, centres: &[(f64, f64, u8)]) -> World {
    let g = grains(&config, centres);
    World::with_grains(config, g).expect("valid test world")
}
