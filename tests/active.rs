//! The active set changes nothing: grains that sleep and wake (by the
//! intruder, or by an avalanche started far from it) give bitwise the run
//! that integrates every grain, whatever the thread count.

use grainsweep::engine::active::{SLEEP_BELOW, WAKE_ALL_ABOVE};
use grainsweep::engine::integrator::InstabilityKind;
use grainsweep::engine::variants::PlateTorque;
use grainsweep::engine::{packing, EngineError, Scene, SimConfig, World};

pub(crate) fn small_world(config: &SimConfig, cache: &std::path::Path) -> World {
    let pk = packing::load_or_build(&config.scene, config.seed, cache).unwrap();
    World::new(config.clone(), &pk).unwrap()
}

#[test]
fn sleeping_grains_change_nothing_over_a_long_travel() {
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 0.015, 3);
    // Into the region of interest and well past its entry.
    config.travel = 0.020;
    let mut all = small_world(&config, cache.path());
    all.set_active_set(false);
    all.advance(u64::MAX).unwrap();
    let mut active = small_world(&config, cache.path());
    active.set_threads(2).unwrap();
    // Sleep whenever possible, however many stay awake.
    active.set_crowding_limits(1.0, 1.0);
    active.advance(u64::MAX).unwrap();

    let s = active.summary(1.0);
    assert!(s.samples > 0, "the intruder reached the region of interest");
    assert!(
        s.awake_fraction < 0.95,
        "grains slept: awake fraction {}",
        s.awake_fraction
    );
    assert!(active.wake_count() > 100, "{} wakes", active.wake_count());
    assert_eq!(all.summary(1.0).awake_fraction, 1.0);
    assert!(all.motion_bytes() == active.motion_bytes());
}

#[test]
fn an_avalanche_far_from_the_intruder_wakes_the_grains_it_reaches() {
    let cache = tempfile::tempdir().unwrap();
    // The intruder barely moves: all motion comes from the kicked grain.
    let mut config = SimConfig::new(Scene::small(), 1e-7, 4);
    config.travel = 1e-7 * 0.08;
    let mut all = small_world(&config, cache.path());
    all.set_active_set(false);
    let mut active = small_world(&config, cache.path());
    active.set_crowding_limits(1.0, 1.0);
    for w in [&mut all, &mut active] {
        w.advance(3000).unwrap();
    }
    let before = active.awake_count();
    assert!(
        before < active.grains().len() / 2,
        "most grains sleep before the kick: {before} awake"
    );
    // The grain farthest right, kicked towards the bulk at 0.3 m/s.
    let g = active.grains();
    let far = (0..g.len())
        .max_by(|&a, &b| g.x[a].total_cmp(&g.x[b]))
        .unwrap();
    let wakes_before = active.wake_count();
    let mut most_awake = 0;
    for w in [&mut all, &mut active] {
        w.set_grain_velocity(far, -0.3, 0.05);
    }
    for _ in 0..20 {
        for w in [&mut all, &mut active] {
            w.advance(1000).unwrap();
        }
        most_awake = most_awake.max(active.awake_count());
        assert!(all.motion_bytes() == active.motion_bytes());
    }
    assert!(
        active.wake_count() - wakes_before > 10,
        "the avalanche woke sleeping grains ({} wakes, at most {most_awake} awake)",
        active.wake_count() - wakes_before
    );
}

#[test]
fn thread_count_changes_nothing() {
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 0.015, 5);
    config.travel = 0.0012;
    let run = |threads: usize, active: bool| {
        let mut w = small_world(&config, cache.path());
        w.set_threads(threads).unwrap();
        w.set_active_set(active);
        // Sleep whenever possible and split even short lists, so that the
        // awake grains' work really is spread over the threads.
        w.set_crowding_limits(1.0, 1.0);
        w.set_thread_split(8);
        assert_eq!(w.thread_count(), threads);
        w.advance(u64::MAX).unwrap();
        assert!(!active || w.summary(1.0).awake_fraction < 1.0);
        w.motion_bytes()
    };
    let reference = run(1, false);
    // Every grain integrated on 2 and 3 threads: the split steps of
    // persistent workers.
    for (threads, active) in [(2, false), (3, false), (1, true), (2, true), (3, true)] {
        assert!(
            run(threads, active) == reference,
            "{threads} threads, active set {active}"
        );
    }
}

#[test]
fn production_crowding_limits_and_the_list_path_change_nothing() {
    let cache = tempfile::tempdir().unwrap();
    // The study's slow drive: most grains rest, and the neighbor lists are
    // rebuilt while they sleep.
    let mut config = SimConfig::new(Scene::small(), 0.0027, 6);
    config.travel = 0.0012;
    let mut all = small_world(&config, cache.path());
    all.set_active_set(false);
    all.advance(u64::MAX).unwrap();
    // The crowding limits a campaign runs with (the defaults).
    let mut active = small_world(&config, cache.path());
    active.advance(u64::MAX).unwrap();
    // Every grain integrated, but on the awake grains' lists, split over threads.
    let mut lists = small_world(&config, cache.path());
    lists.set_active_set(false);
    lists.set_lists_always(true);
    lists.set_threads(2).unwrap();
    lists.set_thread_split(8);
    lists.advance(u64::MAX).unwrap();
    let s = active.summary(1.0);
    // In the small cell most grains move; some still sleep.
    assert!(
        s.awake_fraction < 1.0,
        "awake fraction {}",
        s.awake_fraction
    );
    // Two builds come with the start; the others happened on the way.
    assert!(s.neighbor_rebuilds > 3, "{} rebuilds", s.neighbor_rebuilds);
    assert!(all.motion_bytes() == active.motion_bytes());
    assert!(all.motion_bytes() == lists.motion_bytes());
}

/// Grains of `w` kicked at 5 cm/s in spread directions, as many as wake
/// well over the crowding limit: about one in twelve, picked by a hash of
/// their position, so that which grains are kicked does not depend on how
/// a run numbers them.
fn kick_many(w: &mut World) {
    let mut kicked = 0;
    for i in 0..w.grains().len() {
        let (x, y) = (w.grains().x[i], w.grains().y[i]);
        let hash = (x.to_bits() ^ y.to_bits().rotate_left(32)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        if (hash >> 32) % 12 == 0 {
            let a = (hash >> 40) as f64;
            w.set_grain_velocity(i, 0.05 * a.cos(), 0.05 * a.sin());
            kicked += 1;
        }
    }
    assert!(kicked > w.grains().len() / 20, "{kicked} grains kicked");
}

#[test]
fn production_crowding_limits_are_exact_through_wake_alls_sleeps_and_a_resume() {
    // Without plate torque, held grains the kick set spinning may spin on
    // to the end (docs/model.md, `plate_torque`), so that no grain sleeps
    // again; `static` gives spin an exact rest, and the grains do.
    crowding_run(PlateTorque::Off, false);
    crowding_run(PlateTorque::Static, true);
}

/// The intruder barely moves: the grains settle and fall asleep, a kick of
/// many grains wakes more than the wake-all limit, and (if `must_resleep`)
/// they settle and sleep again; the active set, a resume and two threads
/// give the bits of a run that integrates everyone.
fn crowding_run(plate_torque: PlateTorque, must_resleep: bool) {
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 1e-7, 4);
    config.travel = 1e-7 * 0.2;
    config.model.plate_torque = plate_torque;
    let pk = packing::load_or_build(&config.scene, config.seed, cache.path()).unwrap();
    const KICK_AT: u64 = 3000;
    let mut all = World::new(config.clone(), &pk).unwrap();
    all.set_active_set(false);
    all.advance(KICK_AT).unwrap();
    kick_many(&mut all);
    all.advance(u64::MAX).unwrap();

    // The limits a campaign runs with, stated so that a change of the
    // defaults keeps this test at the production values.
    let production = |w: &mut World| w.set_crowding_limits(WAKE_ALL_ABOVE, SLEEP_BELOW);
    let mut active = World::new(config.clone(), &pk).unwrap();
    production(&mut active);
    active.advance(KICK_AT).unwrap();
    let n = active.grains().len();
    let asleep_before = n - active.awake_count();
    kick_many(&mut active);
    let mut slept_after_a_wake_all = false;
    while !active.is_finished() {
        let wake_alls = active.crowded_wake_count();
        active.advance(500).unwrap();
        slept_after_a_wake_all |= wake_alls > 0 && active.awake_count() < n;
    }
    assert!(
        asleep_before > n / 2,
        "{plate_torque}: {asleep_before} of {n} asleep before the kick"
    );
    assert!(
        active.crowded_wake_count() > 0,
        "{plate_torque}: the wake-all limit was crossed"
    );
    assert!(
        active.crowded_sleep_check_count() > 0,
        "{plate_torque}: sleep checks right after the wake-all found too many to stay awake"
    );
    assert!(
        slept_after_a_wake_all || !must_resleep,
        "{plate_torque}: grains fell asleep again after a wake-all"
    );
    assert!(all.motion_bytes() == active.motion_bytes());

    // The same run checkpointed after the kick and resumed on two threads.
    let mut first = World::new(config.clone(), &pk).unwrap();
    production(&mut first);
    first.advance(KICK_AT).unwrap();
    kick_many(&mut first);
    first.advance((all.step_index() - KICK_AT) / 2).unwrap();
    let mut resumed = World::restore(config, &pk, &first.snapshot()).unwrap();
    production(&mut resumed);
    resumed.set_threads(2).unwrap();
    resumed.set_thread_split(8);
    resumed.advance(u64::MAX).unwrap();
    assert!(active.snapshot() == resumed.snapshot());
}

#[test]
fn every_grain_moving_the_split_step_gives_the_one_thread_bits() {
    // Every grain moving, no plate friction: many touching pairs, most of
    // the list's parts touching grains of other parts, neighbor lists
    // rebuilt on the way. The split steps of 2 and 3 threads must add each
    // grain's records as one thread does.
    let cache = tempfile::tempdir().unwrap();
    let start = driven_cylinder_world(cache.path());
    let run = |threads: usize| {
        let mut w = start.clone();
        w.set_active_set(false);
        w.set_threads(threads).unwrap();
        w.set_thread_split(8);
        w.advance(3000).unwrap();
        (w.snapshot(), w.timings().rebuilds)
    };
    // The whole snapshot: a checkpoint does not depend on the thread count
    // either. (With the active set off, every record and moved flag is
    // one no step reads, so the snapshot holds them cleared.)
    let (reference, rebuilds) = run(1);
    assert!(
        rebuilds >= 2,
        "the lists were rebuilt on the way ({rebuilds})"
    );
    for threads in [2, 3] {
        assert!(run(threads).0 == reference, "{threads} threads");
    }
}

#[test]
fn a_second_half_kick_merged_with_the_next_predict_gives_the_bits_of_step_by_step() {
    // `advance` runs a step's second half kick in one pass with the next
    // step's first where nothing reads the grains between them; stepping
    // one step at a time never does. On the small scene from rest, grains
    // falling asleep at the sleep checks, samples every 0.02 mm, and on the
    // driven scene, every grain moving through rebuilds; on one thread and
    // split.
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 0.015, 3);
    config.travel = 0.3e-3;
    config.numerics.sample_interval = 0.02e-3;
    let small = small_world(&config, cache.path());
    let driven = driven_cylinder_world(cache.path());
    // Grains sleep whenever they can: the sleep checks on the plain path
    // put some to sleep.
    let mut slow = config.clone();
    slow.v0 = 1e-3;
    slow.travel = 0.01e-3;
    let mut sleepy = small_world(&slow, cache.path());
    sleepy.set_crowding_limits(1.0, 1.0);
    let cases = [
        ("small", &small, &[true, false][..]),
        ("driven", &driven, &[true, false][..]),
        ("sleepy", &sleepy, &[true][..]),
    ];
    for (scene, start, active_sets) in cases {
        let steps = start.total_steps().min(3000);
        for &active_set in active_sets {
            let mut one_by_one = start.clone();
            one_by_one.set_active_set(active_set);
            for _ in 0..steps {
                one_by_one.step().unwrap();
            }
            assert_eq!(one_by_one.merged_kick_count(), 0);
            let reference = one_by_one.snapshot();
            for threads in [1, 2, 3] {
                let mut w = start.clone();
                w.set_active_set(active_set);
                w.set_threads(threads).unwrap();
                w.set_thread_split(8);
                w.advance(steps).unwrap();
                let merged = w.merged_kick_count();
                let least = if scene == "sleepy" { 20 } else { steps / 4 };
                assert!(
                    merged > least && merged < steps,
                    "{scene}: {merged} merged half kicks of {steps} steps"
                );
                if scene == "sleepy" {
                    assert!(w.awake_count() < w.grains().len(), "some grains asleep");
                }
                assert!(
                    w.snapshot() == reference,
                    "{scene}: {threads} threads, active set {active_set}"
                );
            }
        }
    }
}

#[test]
fn any_cut_of_the_grains_and_the_pair_list_between_threads_gives_the_one_thread_bits() {
    // The split step cuts the grains and the pair list where the parts'
    // times say, which changes from run to run; any cut must give the same
    // bits, down to a part with no grains or pairs or with all of them.
    let cache = tempfile::tempdir().unwrap();
    let start = driven_cylinder_world(cache.path());
    let n = start.grains().len();
    let run = |threads: usize, cuts: Option<Vec<usize>>| {
        let mut w = start.clone();
        w.set_active_set(false);
        w.set_threads(threads).unwrap();
        w.set_thread_split(8);
        w.set_split_cuts(cuts).unwrap();
        w.advance(1000).unwrap();
        w.snapshot()
    };
    let reference = run(1, None);
    let cuts = [
        vec![0, 0, n],
        vec![0, 1, n],
        vec![0, n / 3, n],
        vec![0, n - 1, n],
        vec![0, n, n],
        vec![0, 0, 0, n],
        vec![0, 0, n, n],
        vec![0, n / 4, n / 2, n],
        vec![0, n / 2, n / 2 + 1, n],
        vec![0, n, n, n],
    ];
    for c in cuts {
        let threads = c.len() - 1;
        assert!(run(threads, Some(c.clone())) == reference, "cuts {c:?}");
    }
    // Cuts that are not a partition of the grains are refused.
    let mut w = start.clone();
    w.set_threads(2).unwrap();
    for bad in [
        vec![0, n],
        vec![1, 2, n],
        vec![0, n + 1, n],
        vec![0, 3, n + 1],
    ] {
        assert!(w.set_split_cuts(Some(bad.clone())).is_err(), "{bad:?}");
    }
}

#[test]
fn any_cut_of_the_awake_lists_between_threads_gives_the_one_thread_bits() {
    // While some grains sleep, the split step cuts the awake list and the
    // listed pairs; any cut must give the one-thread bits, with sleeping
    // grains on either side of it, records kept for them, and wakes.
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 0.015, 5);
    config.travel = 0.0012;
    let start = small_world(&config, cache.path());
    let n = start.grains().len();
    let run = |threads: usize, cuts: Option<Vec<usize>>| {
        let mut w = start.clone();
        // Sleep whenever possible, and split even short lists.
        w.set_crowding_limits(1.0, 1.0);
        w.set_threads(threads).unwrap();
        w.set_thread_split(8);
        w.set_split_cuts(cuts).unwrap();
        w.advance(u64::MAX).unwrap();
        let s = w.summary(1.0);
        assert!(s.awake_fraction < 0.9, "awake {}", s.awake_fraction);
        (w.snapshot(), w.wake_count())
    };
    let (reference, wakes) = run(1, None);
    assert!(wakes > 10, "{wakes} wakes");
    for c in [
        vec![0, 0, n],
        vec![0, 1, n],
        vec![0, n / 5, n],
        vec![0, n / 2, n],
        vec![0, n - 1, n],
        vec![0, n, n],
        vec![0, n / 4, n / 2, n],
        vec![0, 0, n / 3, n],
        vec![0, n / 2, n, n],
    ] {
        let threads = c.len() - 1;
        assert!(run(threads, Some(c.clone())).0 == reference, "cuts {c:?}");
    }
    // Cuts found by timing the parts.
    for threads in [2, 3] {
        assert!(run(threads, None).0 == reference, "{threads} threads");
    }
}

#[test]
fn a_thread_count_changed_between_chunks_keeps_the_one_thread_bits() {
    // What a campaign's job does when it takes idle cores or gives them
    // back (campaign::cores): the threads change between chunks of steps,
    // with split steps, sleep checks and rebuilds in between, and grains
    // falling asleep and waking.
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 0.05, 3);
    config.travel = 0.002;
    // Every grain awake at first (the split step); from step SLEEPY on,
    // grains sleep whenever they can (the lists), in both runs.
    const CHUNK: u64 = 137;
    const SLEEPY: u64 = 40 * CHUNK;
    let mut one = small_world(&config, cache.path());
    one.advance(SLEEPY).unwrap();
    one.set_crowding_limits(1.0, 1.0);
    one.advance(u64::MAX).unwrap();
    let mut changing = small_world(&config, cache.path());
    let n = changing.grains().len();
    let (mut chunks, mut all_awake, mut some_asleep) = (0, 0, 0);
    for threads in [1, 2, 3, 1, 2].into_iter().cycle() {
        if changing.is_finished() {
            break;
        }
        if changing.step_index() == SLEEPY {
            changing.set_crowding_limits(1.0, 1.0);
        }
        changing.set_threads(threads).unwrap();
        changing.set_thread_split(8);
        changing.advance(CHUNK).unwrap();
        chunks += 1;
        if changing.awake_count() == n {
            all_awake += 1;
        } else {
            some_asleep += 1;
        }
    }
    assert!(chunks > 10, "{chunks} chunks");
    assert!(
        all_awake > 0 && some_asleep > 0,
        "{all_awake} chunks ended all awake, {some_asleep} not"
    );
    assert!(changing.wake_count() > 0, "grains woke on the way");
    assert!(
        changing.timings().rebuilds >= 1,
        "the lists were rebuilt on the way"
    );
    assert!(one.snapshot() == changing.snapshot());
}

/// The bench's driven scene (every grain moving, no plate friction) under
/// the cylinder law, its packing cached in `cache`.
fn driven_cylinder_world(cache: &std::path::Path) -> grainsweep::engine::World {
    grainsweep::bench::driven_world(grainsweep::engine::contact_law::ContactLaw::Cylinder, cache)
        .unwrap()
}

#[test]
fn grains_escaping_in_a_split_step_of_the_lists_give_the_one_thread_error() {
    // Two awake grains leave the cell in the same drift, one in the lower
    // grains and one in the upper: every thread count and cut must stop on
    // the lower of the two at the same step, as one thread does, both when
    // the step kicks and drifts grain by grain down the awake list and
    // when many slide and it runs the masked loops over every grain.
    for masked in [false, true] {
        escape_in_a_split_step(masked);
    }
}

/// See the test above; `masked`: so many grains slide that the split step
/// takes the masked stages.
fn escape_in_a_split_step(masked: bool) {
    let cache = tempfile::tempdir().unwrap();
    let mut config = SimConfig::new(Scene::small(), 1e-7, 6);
    config.travel = 1e-7 * 0.2;
    let half = config.simulated_scene().box_side() / 2.0;
    let mut start = small_world(&config, cache.path());
    // Sleep whenever possible.
    start.set_crowding_limits(1.0, 1.0);
    start.advance(3000).unwrap();
    let n = start.grains().len();
    assert!(start.awake_count() < n / 2, "{} awake", start.awake_count());
    // Wake some grains by hand, sliding at 5 cm/s: a third of all of them
    // when the masks should pay, else a handful.
    let every = if masked { 3 } else { 40 };
    for i in (0..n).step_by(every) {
        let a = i as f64;
        start.set_grain_velocity(i, 0.05 * a.cos(), 0.05 * a.sin());
    }
    // One step so that the kick counts the sliding grains.
    start.advance(1).unwrap();
    assert_eq!(
        start.state().active.awake_masks_pay(),
        masked,
        "masked {masked}"
    );
    assert!(start.awake_count() < n, "some grains sleep");
    // Two of the woken grains put just inside the wall, leaving at 1 m/s.
    let (low, high) = (every * 2, every * (n / every - 2));
    for i in [low, high] {
        start.grains_mut().x[i] = half - 1e-7;
        start.set_grain_velocity(i, 1.0, 0.0);
    }
    let step = start.step_index() + 1;
    let escape = |threads: usize, cuts: Option<Vec<usize>>| {
        let mut w = start.clone();
        w.set_threads(threads).unwrap();
        w.set_thread_split(8);
        w.set_split_cuts(cuts.clone()).unwrap();
        match w.advance(10) {
            Err(EngineError::Unstable(info)) => {
                assert_eq!(info.kind, InstabilityKind::Escaped, "cuts {cuts:?}");
                (info.step, info.grain, info.position)
            }
            other => panic!("cuts {cuts:?}: expected an escape, got {other:?}"),
        }
    };
    let reference = escape(1, None);
    assert_eq!(reference.0, step, "masked {masked}");
    assert_eq!(reference.1, Some(low), "masked {masked}");
    let mid = (low + high) / 2;
    for c in [
        vec![0, low, n],
        vec![0, low + 1, n],
        vec![0, mid, n],
        vec![0, high, n],
        vec![0, high + 1, n],
        vec![0, low + 1, high, n],
        vec![0, 0, high + 1, n],
    ] {
        let threads = c.len() - 1;
        let got = escape(threads, Some(c.clone()));
        assert!(
            got == reference,
            "masked {masked}, cuts {c:?}: {got:?} against {reference:?}"
        );
    }
}
