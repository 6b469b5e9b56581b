//! The initial packing: exact φ0, no overlaps, deterministic per seed, cached.

use grainsweep::engine::packing::{self, Packing};
use grainsweep::engine::Scene;
use std::f64::consts::PI;

#[test]
fn packing_fraction_overlaps_and_determinism() {
    let scene = Scene::small();
    let a = packing::build(&scene, 42).unwrap();
    let b = packing::build(&scene, 42).unwrap();
    let c = packing::build(&scene, 43).unwrap();
    // φ of eq. P from the grains actually placed and the cell simulated.
    let radii = [scene.small_diameter / 2.0, scene.large_diameter / 2.0];
    let area: f64 = a
        .species
        .iter()
        .map(|&s| PI * radii[s as usize].powi(2))
        .sum();
    let side = scene.box_side();
    let phi = area / (side * side - PI / 4.0 * scene.intruder_diameter.powi(2));
    assert!((phi - 0.76).abs() < 1e-6, "phi = {phi}");
    assert_eq!(a.x.len(), scene.grain_count());
    let overlap = a.largest_overlap(&scene);
    assert!(
        overlap < 1e-3 * scene.small_diameter,
        "largest overlap {overlap} m"
    );
    assert!(a.x.iter().chain(&a.y).all(|v| v.abs() < side / 2.0));
    let bits = |p: &Packing| {
        p.x.iter()
            .chain(&p.y)
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b), "same seed, same packing bit for bit");
    assert_ne!(bits(&a), bits(&c), "another seed, another packing");
}

#[test]
fn the_paper_cell_is_sized_for_phi0_exactly() {
    let s = Scene::paper();
    assert_eq!(s.grain_count(), 7924);
    assert!((s.packing_fraction_of_cell() - 0.76).abs() < 1e-12);
    // 400 mm with the study's counts would give 0.75991.
    let nominal = s.grain_area() / (0.16 - PI / 4.0 * s.intruder_diameter.powi(2));
    assert!((nominal - 0.75991).abs() < 1e-5, "{nominal}");
}

#[test]
fn a_cached_packing_is_reused_and_a_damaged_one_rebuilt() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small();
    let first = packing::load_or_build(&scene, 7, dir.path()).unwrap();
    let path = packing::cache_path(dir.path(), &scene, 7);
    assert!(path.exists());
    let again = packing::load_or_build(&scene, 7, dir.path()).unwrap();
    assert_eq!(first, again);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[100] ^= 0xff;
    assert!(Packing::decode(&bytes).is_err(), "damage is detected");
    std::fs::write(&path, &bytes).unwrap();
    let rebuilt = packing::load_or_build(&scene, 7, dir.path()).unwrap();
    assert_eq!(first, rebuilt);
    // A packing of one scene is refused for another.
    assert!(first.check_scene(&Scene::scaled(0.1)).is_err());
}
