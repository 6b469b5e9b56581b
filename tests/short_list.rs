//! The short pair list changes nothing: cut at whatever steps, however
//! short its skin, a run gives the bits of one that screens every candidate
//! pair at every step, on every path, and a checkpoint taken between cuts
//! resumes to the same bits.

use crate::active::small_world;
use grainsweep::engine::{Scene, SimConfig, World};

/// A short skin [m] (about the shortest a run takes, 1/128 of the grid's):
/// far below a grain's motion over the run, so that the list is cut every
/// few steps, inside chatter windows and sleep checks.
const SHORT: f64 = 4e-6;

#[test]
fn a_short_pair_list_cut_at_any_step_gives_the_bits_of_every_candidate() {
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 0.015, 3);
    config.travel = 0.006;
    let every_candidate = config.numerics.skin;
    // (active set, threads): the lists with sleepers and wakes, the plain
    // path on one thread, split steps on two.
    for (active_set, threads) in [(true, 1), (false, 1), (false, 2)] {
        let run = |skin: Option<f64>| {
            let mut w = small_world(&config, cache.path());
            w.set_active_set(active_set);
            // Sleep whenever possible, however many stay awake.
            w.set_crowding_limits(1.0, 1.0);
            w.set_threads(threads).unwrap();
            w.set_thread_split(8);
            w.set_short_list_skin(skin);
            w.advance(u64::MAX).unwrap();
            w
        };
        let all = run(Some(every_candidate));
        let short = run(Some(SHORT));
        let adapting = run(None);
        let what = format!("active set {active_set}, {threads} threads");
        let steps = short.step_index();
        assert!(
            short.timings().cuts > steps / 20,
            "{what}: {} cuts in {steps} steps",
            short.timings().cuts
        );
        assert!(
            adapting.timings().cuts > 0,
            "{what}: the adapting list was cut"
        );
        if active_set {
            assert!(short.wake_count() > 0, "{what}: grains slept and woke");
        }
        assert_eq!(
            all.timings().rebuilds,
            short.timings().rebuilds,
            "{what}: the grid builds are those of every candidate"
        );
        for (name, w) in [("short", &short), ("adapting", &adapting)] {
            assert!(
                all.motion_bytes() == w.motion_bytes(),
                "{what}: {name} motion"
            );
            assert!(all.snapshot() == w.snapshot(), "{what}: {name} snapshot");
            assert_eq!(
                all.summary(1.0).drag_mean.to_bits(),
                w.summary(1.0).drag_mean.to_bits(),
                "{what}: {name} drag"
            );
        }
    }
}

#[test]
fn a_checkpoint_between_cuts_of_the_short_list_resumes_to_the_same_bits() {
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 0.015, 3);
    config.travel = 0.006;
    let pk = grainsweep::engine::packing::load_or_build(&config.scene, config.seed, cache.path())
        .unwrap();
    let mut straight = small_world(&config, cache.path());
    straight.set_crowding_limits(1.0, 1.0);
    straight.advance(u64::MAX).unwrap();
    let mut first = small_world(&config, cache.path());
    first.set_crowding_limits(1.0, 1.0);
    first.set_short_list_skin(Some(SHORT));
    // Stop in the middle of a chatter window (they open every 1000 steps).
    first.advance(2004).unwrap();
    let mut resumed = World::restore(config, &pk, &first.snapshot()).unwrap();
    resumed.set_crowding_limits(1.0, 1.0);
    resumed.advance(u64::MAX).unwrap();
    assert!(straight.snapshot() == resumed.snapshot());
    assert!(straight.motion_bytes() == resumed.motion_bytes());
}
