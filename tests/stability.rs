//! The guards: a safe Δt runs clean, an unsafe one stops with the
//! instability error instead of writing garbage.

use grainsweep::bench::driven_world;
use grainsweep::engine::contact_law::ContactLaw;
use grainsweep::engine::{EngineError, World};

fn driven(dt_fraction: f64, cache: &std::path::Path) -> World {
    let w = driven_world(ContactLaw::Cylinder, cache).unwrap();
    let mut config = w.config().clone();
    config.numerics.dt = dt_fraction * w.critical_step().dt;
    let mut fresh = World::with_grains(config, w.grains.clone()).unwrap();
    fresh.grains.vx.clone_from(&w.grains.vx);
    fresh.grains.vy.clone_from(&w.grains.vy);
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
    assert!(w.grains.x.iter().all(|x| x.is_finite()));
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
