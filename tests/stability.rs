//! The guards: a safe Δt runs clean, an unsafe one stops with the
//! instability error instead of writing garbage.

use grainsweep::bench::driven_world;
use grainsweep::engine::contact_law::ContactLaw;
use grainsweep::engine::{EngineError, World};

fn driven(dt_fraction: f64, cache: &std::path::Path) -> World {
    let w = driven_world(ContactLaw::Cylinder, cache).unwrap();
    let mut config = w.config().clone();
    config.numerics.dt = dt_fraction * w.critical_step().dt;
    let mut fresh = World::with_grains(config, w.grains().clone()).unwrap();
    fresh.grains_mut().vx.clone_from(&w.grains().vx);
    fresh.grains_mut().vy.clone_from(&w.grains().vy);
    fresh
}

#[test]
fn a_small_time_step_runs_clean() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = driven(0.05, dir.path());
    for _ in 0..20_000 {
        w.step().unwrap();
    }
    let s = w.summary(1.0);
    assert!(s.dt_over_critical < 0.051);
    assert!(w.grains().x.iter().all(|x| x.is_finite()));
}

#[test]
fn a_large_time_step_stops_with_the_instability_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = driven(3.0, dir.path());
    let mut outcome = Ok(());
    for _ in 0..200_000 {
        outcome = w.step();
        if outcome.is_err() {
            break;
        }
    }
    match outcome {
        Err(EngineError::Unstable(info)) => {
            let message = info.to_string();
            assert!(message.contains("unstable at step"), "{message}");
            assert!(message.contains("use dt <="), "{message}");
            assert!(info.safe_dt < info.dt_critical && info.dt > info.dt_critical);
            assert!(info.step > 0);
        }
        other => panic!("expected an instability, got {other:?}"),
    }
}

use crate::common::{frictionless_plate, open_config, world};
use grainsweep::engine::integrator::InstabilityKind;
use grainsweep::engine::{packing, Scene, SimConfig};

/// Two small grains touching at overlap `overlap` [m] in an open cell.
fn touching_pair(law: ContactLaw, overlap: f64) -> World {
    let mut config = open_config(0.06, 2, 0, law);
    frictionless_plate(&mut config);
    let d = 4e-3 - overlap;
    world(config, &[(0.0, 0.0, 0), (d, 0.0, 0)])
}

#[test]
fn the_network_estimate_of_one_pair_is_the_pair_formula() {
    for law in ContactLaw::ALL {
        // The pair formula takes κ at 1 % of the diameter.
        let w = touching_pair(law, 0.04e-3);
        let network = w.network_step();
        let pair = w.critical_step();
        assert_eq!(network.contacts, 1);
        assert_eq!(network.max_coordination, 1);
        let ratio = network.dt / pair.dt;
        assert!(
            (ratio - 1.0).abs() < 0.01,
            "{law}: network {} s against pair {} s",
            network.dt,
            pair.dt
        );
        assert!(network.dt_bound <= network.dt, "{law}: the bound is below");
    }
}

/// A small grain with six small neighbours at overlap 0.04 mm (a hexagon).
fn hexagon(law: ContactLaw) -> World {
    let mut config = open_config(0.06, 7, 0, law);
    frictionless_plate(&mut config);
    let d = 4e-3 - 0.04e-3;
    let mut centres = vec![(0.01, 0.0, 0)];
    for k in 0..6 {
        let a = std::f64::consts::PI / 3.0 * k as f64;
        centres.push((0.01 + d * a.cos(), d * a.sin(), 0));
    }
    world(config, &centres)
}

#[test]
fn more_contacts_on_a_grain_lower_the_critical_step() {
    let w = hexagon(ContactLaw::Cylinder);
    let n = w.network_step();
    assert_eq!(n.max_coordination, 6);
    // Neighbour contacts too: the ring touches itself.
    assert_eq!(n.contacts, 12);
    let pair = w.critical_step().dt;
    assert!(n.dt < 0.8 * pair, "network {} s, pair {pair} s", n.dt);
    assert!(n.dt_bound <= n.dt);
    assert!(n.zeta > 0.0);
}

fn small_world(dt: f64, cache: &std::path::Path) -> World {
    let scene = Scene::small();
    let pk = packing::load_or_build(&scene, 1, cache).unwrap();
    let mut config = SimConfig::new(scene, 2.7e-3, 1);
    config.travel = 0.010;
    config.numerics.dt = dt;
    World::new(config, &pk).unwrap()
}

#[test]
fn a_step_above_the_network_limit_is_stopped_at_once_with_a_safe_step() {
    let cache = tempfile::tempdir().unwrap();
    let mut w = small_world(4e-5, cache.path());
    assert!(w.network_step().dt < 4e-5 && w.critical_step().dt > 4e-5);
    match w.step() {
        Err(EngineError::Unstable(info)) => {
            assert!(matches!(info.kind, InstabilityKind::NetworkMode { .. }));
            assert_eq!(info.step, 1);
            assert!(info.safe_dt < info.dt_network && info.dt_network < info.dt);
            assert!(info.to_string().contains("use dt <="));
        }
        other => panic!("expected an instability, got {other:?}"),
    }
}

/// Without the predictive guard, the chatter guard alone stops the run
/// whose drag would otherwise come out too low without any other sign.
#[test]
fn the_chatter_guard_catches_the_bounded_instability() {
    let cache = tempfile::tempdir().unwrap();
    let mut w = small_world(4e-5, cache.path());
    w.set_network_guard(false);
    let out = w.advance(20_000);
    match out {
        Err(EngineError::Unstable(info)) => {
            assert!(
                matches!(info.kind, InstabilityKind::Chatter { chattering, .. } if chattering > 0),
                "{info}"
            );
            assert!(info.to_string().contains("chatter"));
        }
        other => panic!("expected chatter, got {other:?}"),
    }
}

/// The chatter guard looks again only at the contacts of awake grains
/// within a window: it trips at the same step with the same counts as when
/// every grain is integrated, with grains asleep meanwhile.
#[test]
fn the_chatter_guard_sees_the_same_with_grains_asleep() {
    let cache = tempfile::tempdir().unwrap();
    let run = |active: bool| {
        let mut w = small_world(4e-5, cache.path());
        w.set_network_guard(false);
        w.set_active_set(active);
        // Sleep whenever possible, however many stay awake.
        w.set_crowding_limits(1.0, 1.0);
        let out = w.advance(20_000);
        let integrated = w.integrated_grain_steps();
        let all = w.step_index() * w.grains().len() as u64;
        match out {
            Err(EngineError::Unstable(info)) => (format!("{info:?}"), integrated < all),
            other => panic!("expected chatter, got {other:?}"),
        }
    };
    let (all, _) = run(false);
    let (active, slept) = run(true);
    assert!(slept, "some grains slept");
    assert!(all.contains("Chatter"), "{all}");
    assert_eq!(active, all);
}

/// The study's step and a moderate one run clean, and no contact chatters.
#[test]
fn stable_steps_do_not_trip_the_guards() {
    let cache = tempfile::tempdir().unwrap();
    for dt in [3.2e-6, 2e-5] {
        let mut w = small_world(dt, cache.path());
        w.advance(10_000).unwrap();
        assert_eq!(w.chatter_fraction(), 0.0, "dt = {dt}");
        let s = w.summary(1.0);
        assert!(s.dt_network > dt && s.dt_network_bound < s.dt_network);
    }
}

/// The estimate against the measured limit on the small scene: with the
/// predictive guard off, a step 10 % below the start's estimate runs
/// clean for 10 000 steps and one 10 % above it chatters.
#[test]
fn the_small_scene_fails_just_above_its_estimate_and_not_below() {
    let cache = tempfile::tempdir().unwrap();
    let limit = small_world(3.2e-6, cache.path()).network_step().dt;
    let run = |fraction: f64| {
        let mut w = small_world(fraction * limit, cache.path());
        w.set_network_guard(false);
        w.advance(10_000)
    };
    assert!(run(0.9).is_ok());
    match run(1.1) {
        Err(EngineError::Unstable(info)) => {
            assert!(
                matches!(info.kind, InstabilityKind::Chatter { .. }),
                "{info}"
            )
        }
        other => panic!("expected an instability, got {other:?}"),
    }
}

/// One point of the stability map: the bisection brackets the measured
/// limit, and on the cylinder law with friction the network estimate
/// lies within 10 % of it (the map in reports/stability has them all).
#[test]
fn the_map_brackets_the_limit_next_to_its_estimate() {
    use grainsweep::stability_map::{point, MapCoordinates, MapOptions};
    let cache = tempfile::tempdir().unwrap();
    let pk = packing::load_or_build(&Scene::small(), 1, cache.path()).unwrap();
    let options = MapOptions {
        steps: 5000,
        halvings: 4,
        ..MapOptions::default()
    };
    let at = MapCoordinates {
        law: ContactLaw::Cylinder,
        e: 0.3,
        mu: 1.2,
        stiffness_scale: 1.0,
    };
    let p = point(at, &options, &pk).unwrap();
    assert!(p.dt_stable < p.dt_unstable && p.dt_unstable.is_finite());
    assert!(p.dt_unstable / p.dt_stable < 1.1);
    assert!(
        (0.9..1.1).contains(&p.measured_over_estimate),
        "measured {} s, estimate {} s",
        p.dt_stable,
        p.dt_network
    );
    assert_eq!(
        p.failure,
        Some(grainsweep::stability_map::MapFailure::Chatter)
    );
    assert!(p.dt_network_bound < p.dt_network && p.dt_network < p.dt_pair);
}

#[test]
fn the_stability_command_refuses_e_zero() {
    let out = assert_cmd::Command::cargo_bin("grainsweep")
        .unwrap()
        .args(["stability", "--e", "0", "--mu", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--e"));
}

/// The network estimate depends on the state alone: a run resumed from a
/// checkpoint stops at the very step where the uninterrupted one does
/// (3e-5 s on the small scene passes the start's estimate and trips at a
/// rebuild some 87 000 steps later).
#[test]
fn a_resumed_run_trips_the_guard_at_the_same_step() {
    let cache = tempfile::tempdir().unwrap();
    let trip = |w: &mut World| match w.advance(200_000) {
        Err(EngineError::Unstable(info)) => (info.step, info.kind.clone()),
        other => panic!("expected an instability, got {:?}", other.err()),
    };
    let mut straight = small_world(3e-5, cache.path());
    let (step, kind) = trip(&mut straight);
    assert!(step > 20_000, "tripped at {step}");
    let mut first = small_world(3e-5, cache.path());
    first.advance(20_000).unwrap();
    let pk = packing::load_or_build(&Scene::small(), 1, cache.path()).unwrap();
    let mut resumed = World::restore(first.config().clone(), &pk, &first.snapshot()).unwrap();
    assert_eq!(trip(&mut resumed), (step, kind));
}
