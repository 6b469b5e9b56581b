//! Snapshots: a restored run continues bit for bit; damage is detected.

use grainsweep::engine::{packing, EngineError, Scene, SimConfig, World};

#[test]
fn a_restored_run_ends_bitwise_like_an_uninterrupted_one() {
    let cache = tempfile::tempdir().unwrap();
    let scene = Scene::small();
    let pk = packing::load_or_build(&scene, 2, cache.path()).unwrap();
    let mut config = SimConfig::new(scene, 0.05, 2);
    config.travel = 0.0065;
    let mut straight = World::new(config.clone(), &pk).unwrap();
    straight.advance(u64::MAX).unwrap();

    let mut first = World::new(config.clone(), &pk).unwrap();
    first.advance(23_456).unwrap();
    let snap = first.snapshot();
    let mut resumed = World::restore(config.clone(), &pk, &snap).unwrap();
    assert_eq!(
        resumed.snapshot(),
        snap,
        "restore then snapshot gives the same bytes"
    );
    resumed.advance(u64::MAX).unwrap();

    assert!(straight.observations().drag.count > 0);
    assert_eq!(straight.observations(), resumed.observations());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&straight.grains.x), bits(&resumed.grains.x));
    assert_eq!(bits(&straight.grains.vy), bits(&resumed.grains.vy));

    // A checkpoint taken before any step restores too.
    let fresh = World::new(config.clone(), &pk).unwrap();
    let mut from_zero = World::restore(config.clone(), &pk, &fresh.snapshot()).unwrap();
    from_zero.advance(u64::MAX).unwrap();
    assert_eq!(straight.observations(), from_zero.observations());

    // Damage and foreign checkpoints are refused.
    let mut bad = snap.clone();
    bad[snap.len() / 2] ^= 1;
    assert!(matches!(
        World::restore(config.clone(), &pk, &bad),
        Err(EngineError::Checkpoint(_))
    ));
    let mut other = config;
    other.coefficients.mu_gg = 1.1;
    assert!(matches!(
        World::restore(other, &pk, &snap),
        Err(EngineError::Checkpoint(_))
    ));
}
