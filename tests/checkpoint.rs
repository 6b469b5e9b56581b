//! Snapshots: a restored run continues bit for bit; damage is detected.

use grainsweep::engine::snapshot::SNAPSHOT_VERSION;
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
    // The whole state, byte for byte: grains, contacts, the active set,
    // the stability watch, observations.
    assert!(straight.snapshot() == resumed.snapshot());

    // A checkpoint taken before any step restores too.
    let fresh = World::new(config.clone(), &pk).unwrap();
    let mut from_zero = World::restore(config.clone(), &pk, &fresh.snapshot()).unwrap();
    from_zero.advance(u64::MAX).unwrap();
    assert!(straight.snapshot() == from_zero.snapshot());

    // Damage and foreign checkpoints are refused.
    let mut bad = snap.clone();
    bad[snap.len() / 2] ^= 1;
    assert!(matches!(
        World::restore(config.clone(), &pk, &bad),
        Err(EngineError::Checkpoint(_))
    ));
    let mut other = config.clone();
    other.coefficients.mu_gg = 1.1;
    assert!(matches!(
        World::restore(other, &pk, &snap),
        Err(EngineError::Checkpoint(_))
    ));
    // A checkpoint of another format version is refused, and says so.
    let mut old = snap.clone();
    old[4..8].copy_from_slice(&(SNAPSHOT_VERSION - 1).to_le_bytes());
    let message = World::restore(config, &pk, &old).unwrap_err().to_string();
    assert!(
        message.contains(&format!(
            "format version {}, this build reads version {SNAPSHOT_VERSION}",
            SNAPSHOT_VERSION - 1
        )),
        "{message}"
    );
}

#[test]
fn identical_runs_give_equal_snapshots_whatever_their_thread_count() {
    let cache = tempfile::tempdir().unwrap();
    let scene = Scene::small();
    let pk = packing::load_or_build(&scene, 3, cache.path()).unwrap();
    let mut config = SimConfig::new(scene, 0.05, 3);
    config.travel = 0.001;
    let run = |threads: usize| {
        let mut w = World::new(config.clone(), &pk).unwrap();
        w.set_threads(threads).unwrap();
        w.set_thread_split(8);
        w.advance(u64::MAX).unwrap();
        w.snapshot()
    };
    let one = run(1);
    assert!(one == run(1), "two runs on one thread");
    assert!(one == run(2), "one thread and two");
}
