//! Edge cases where the methods fail, each with its stated outcome: a
//! clear error, an unstable end, or a result checked against physics.

use crate::common::{frictionless_plate, open_config, world};
use grainsweep::engine::contact_law::ContactLaw;
use grainsweep::engine::integrator::InstabilityKind;
use grainsweep::engine::{packing, EngineError, Scene, SimConfig, World};

/// Two small grains closing head-on at 2 × `speed` [m/s] on a frictionless
/// plate, run for `steps` steps at the study's Δt; the world at the end.
fn head_on(e: f64, speed: f64, steps: u64) -> Result<World, EngineError> {
    let mut config = open_config(0.1, 2, 0, ContactLaw::Hooke);
    frictionless_plate(&mut config);
    config.coefficients.e_gg = e;
    config.coefficients.mu_gg = 0.0;
    let r = config.scene.small_diameter / 2.0;
    let mut w = world(config, &[(-r - 0.1e-3, 0.03, 0), (r + 0.1e-3, 0.03, 0)]);
    w.grains_mut().vx[0] = speed;
    w.grains_mut().vx[1] = -speed;
    w.advance(steps)?;
    Ok(w)
}

/// e = 0 needs ln 0: refused with a message that names the key and why.
#[test]
fn restitution_zero_is_refused_with_a_clear_message() {
    let mut config = SimConfig::new(Scene::small(), 2.7e-3, 1);
    config.coefficients.e_gg = 0.0;
    match config.validate() {
        Err(EngineError::InvalidConfig(problems)) => {
            let all = problems.join("\n");
            assert!(all.contains("e_gg") && all.contains("ln 0"), "{all}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

/// e → 0: β → −1, so ζ = √5/2 > 1: the contact is over-damped and the
/// pair does not bounce: after the impact the grains move together (their
/// relative speed is below 1 % of the approach speed) and stay stable.
#[test]
fn restitution_near_zero_makes_the_pair_stick() {
    let w = head_on(1e-6, 0.02, 20_000).unwrap();
    let relative = w.grains().vx[1] - w.grains().vx[0];
    assert!(
        relative.abs() < 0.01 * 0.04,
        "relative speed {relative} m/s"
    );
    let gap = w.grains().x[1] - w.grains().x[0] - 4e-3;
    assert!(gap < 1e-6, "they did not bounce apart: gap {gap} m");
    assert!(w.grains().vx.iter().all(|v| v.is_finite()));
}

/// e = 1: no damping at all: the pair leaves at its approach speed.
#[test]
fn restitution_one_gives_back_the_approach_speed() {
    let w = head_on(1.0, 0.02, 20_000).unwrap();
    let after = w.grains().vx[1] - w.grains().vx[0];
    assert!((after - 0.04).abs() < 1e-3 * 0.04, "{after} m/s");
}

fn small_config(v0: f64) -> SimConfig {
    let mut config = SimConfig::new(Scene::small(), v0, 1);
    config.travel = 0.010;
    config
}

fn small_run(config: SimConfig, steps: u64) -> Result<World, EngineError> {
    let cache = tempfile::tempdir().unwrap();
    let pk = packing::load_or_build(&config.scene, config.seed, cache.path()).unwrap();
    let mut w = World::new(config, &pk)?;
    w.advance(steps)?;
    Ok(w)
}

/// μ = 0: no tangential force, so no torque: not one grain ever spins,
/// while the intruder still pushes them (drag > 0).
#[test]
fn without_friction_no_grain_spins() {
    let mut config = small_config(0.05);
    let c = &mut config.coefficients;
    (c.mu_gg, c.mu_gi, c.mu_gw) = (0.0, 0.0, 0.0);
    let w = small_run(config, 20_000).unwrap();
    assert!(w.grains().omega.iter().all(|&o| o == 0.0));
    assert!(w.grains().vx.iter().any(|&v| v != 0.0));
    assert!(w.drag() > 0.0);
}

/// μ = 10: friction only caps the tangential force, so the critical step
/// of the network is the same as at the base μ; the study's Δt runs clean
/// and no contact chatters.
#[test]
fn a_huge_friction_runs_clean_at_the_study_step() {
    let base = small_run(small_config(0.05), 0).unwrap();
    let mut config = small_config(0.05);
    let c = &mut config.coefficients;
    (c.mu_gg, c.mu_gi, c.mu_gw) = (10.0, 10.0, 10.0);
    let w = small_run(config, 20_000).unwrap();
    assert_eq!(w.network_step().dt, base.network_step().dt);
    assert_eq!(w.chatter_fraction(), 0.0);
    assert!(w.drag() > 0.0);
}

/// A lone grain launched at 0.1 m/s on the plate, with switch speed v′.
fn launched(v_threshold: f64) -> World {
    let mut config = open_config(0.1, 1, 0, ContactLaw::Cylinder);
    config.coefficients.v_threshold = v_threshold;
    let mut w = world(config, &[(0.0, 0.0, 0)]);
    w.set_grain_velocity(0, 0.1, 0.0);
    w.advance(200_000).unwrap();
    w
}

/// v′ tiny (1e-9 m/s): the grain slides the closed-form distance
/// v² / (2 μ_d g) before the plate stops it. v′ huge (10 m/s): every speed
/// is "static", so with no contact force the plate holds it at the first
/// kick and it moves by less than one step's drift.
#[test]
fn the_switch_speed_at_its_extremes() {
    let slow = launched(1e-9);
    let expected = 0.1f64.powi(2) / (2.0 * 0.4 * 9.81);
    let travelled = slow.grains().x[0];
    assert!(
        (travelled - expected).abs() < 0.01 * expected,
        "slid {travelled} m, closed form {expected} m"
    );
    assert_eq!(slow.grains().vx[0], 0.0);
    let held = launched(10.0);
    assert!(
        held.grains().x[0].abs() < 0.1 * 3.2e-6,
        "{}",
        held.grains().x[0]
    );
    assert!(held.is_held(0));
}

/// V0 large enough to be inertial: quasi-static drag does not depend on
/// V0, a viscous one grows like V0, an inertial one like V0² (momentum
/// ρ V0² d handed to the grains). Ten times the speed must then give far
/// more than ten times the drag, and the integration stays clean. The slow
/// drag is small and varies by whole factors from seed to seed, so the
/// means over three seeds are compared.
#[test]
fn an_inertial_intruder_drags_faster_than_linearly() {
    let (mut f_slow, mut f_fast) = (0.0, 0.0);
    for seed in 1..=3 {
        let mut slow = small_config(0.05);
        slow.seed = seed;
        slow.travel = 0.005;
        let mut fast = small_config(0.5);
        fast.seed = seed;
        fast.travel = 0.005;
        let steps = |c: &SimConfig| c.step_count();
        let s = small_run(slow.clone(), steps(&slow)).unwrap().summary(1.0);
        let f = small_run(fast.clone(), steps(&fast)).unwrap().summary(1.0);
        assert_eq!(f.chatter_fraction, 0.0);
        // Each seed on its own: the faster drag is the larger.
        let ratio = f.drag_mean / s.drag_mean;
        assert!(ratio > 1.0, "seed {seed}: drag ratio {ratio}");
        f_slow += s.drag_mean;
        f_fast += f.drag_mean;
    }
    // About 23 under grainsweep-model-3 (seeds 1 to 3 alone: 8, 56 and 37).
    let ratio = f_fast / f_slow;
    assert!(ratio > 10.0, "drag ratio {ratio} for 10x the speed");
}

/// V0 = 50 m/s: the grains are hit so hard that an overlap leaves the
/// fit range of f(x): the run ends unstable, and the message says that
/// the time step is not the cause.
#[test]
fn an_intruder_at_50_m_per_s_ends_unstable_on_the_overlap() {
    match small_run(small_config(50.0), 1000) {
        Err(EngineError::Unstable(info)) => {
            assert!(matches!(info.kind, InstabilityKind::Overlap { x } if x > 0.2));
            assert!(
                info.to_string().contains("not from the time step"),
                "{info}"
            );
        }
        Err(other) => panic!("expected an overlap instability, got {other}"),
        Ok(_) => panic!("expected an overlap instability, the run ended clean"),
    }
}

/// A grain placed overlapping a wall: within the law's range it is pushed
/// out and the energy balance (which counts its initial elastic energy)
/// holds; past the range (x > 0.2) the run is stopped at its first force
/// evaluation, before any step.
#[test]
fn a_grain_that_starts_in_a_wall() {
    let mut config = open_config(0.06, 0, 1, ContactLaw::Cylinder);
    frictionless_plate(&mut config);
    let half = config.scene.box_side() / 2.0;
    let r = config.scene.large_diameter / 2.0;
    // Overlap 0.5 mm: x = 0.5e-3 * r / (2 h²) = 0.061.
    let mut w = world(config.clone(), &[(-half + r - 0.5e-3, 0.02, 1)]);
    let stored = w.elastic_energy_bound();
    w.advance(1000).unwrap();
    assert!(w.grains().x[0] - r > -half, "pushed out of the wall");
    assert!(w.grains().vx[0] > 0.0);
    // It leaves with at most the elastic energy it was placed with.
    let kinetic = w.grains().kinetic_energy();
    assert!(
        kinetic > 0.0 && kinetic <= stored,
        "{kinetic} J of {stored} J"
    );
    // Overlap 1.8 mm: x = 0.22, beyond the fit.
    let mut w = world(config, &[(-half + r - 1.8e-3, 0.02, 1)]);
    match w.step() {
        Err(EngineError::Unstable(info)) => {
            assert!(matches!(info.kind, InstabilityKind::Overlap { x } if x > 0.2));
            assert_eq!(info.step, 0);
        }
        Err(other) => panic!("expected an overlap instability, got {other}"),
        Ok(_) => panic!("expected an overlap instability, the run ended clean"),
    }
}

/// Grains made 10⁵ times softer (E × 1e-5): the intruder presses
/// them past the law's validity range (x > 0.2) and the run ends unstable.
#[test]
fn grains_made_too_soft_leave_the_law_validity_range() {
    let mut config = small_config(0.05);
    config.scene.grain_material.youngs_modulus *= 1e-5;
    match small_run(config.clone(), config.step_count()) {
        Err(EngineError::Unstable(info)) => {
            assert!(
                matches!(info.kind, InstabilityKind::Overlap { x } if x > 0.2),
                "{info}"
            );
        }
        Err(other) => panic!("expected an overlap instability, got {other}"),
        Ok(w) => panic!(
            "expected an overlap instability, the run ended clean at {} m",
            w.travel()
        ),
    }
}
