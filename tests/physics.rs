//! Closed-form checks of the dynamics: collisions, energy, plate friction,
//! Coulomb sliding, determinism.

use crate::common::{frictionless_plate, open_config, world};
use grainsweep::engine::contact_law::{damping_beta, ContactLaw};
use grainsweep::engine::packing;
use grainsweep::engine::variants::ModelVariants;
use grainsweep::engine::{Scene, SimConfig, World};

/// Restitution a spring–dashpot with γ = −β sqrt(5 κ m_c) gives: the damping
/// ratio is ζ = γ / (2 sqrt(κ m_c)) = −β √5 / 2 (not −β, because of the √5),
/// and a linear contact that ends when δ returns to 0 leaves with
/// e = exp(−π ζ / sqrt(1 − ζ²)).
pub(crate) fn hooke_restitution(e_input: f64) -> f64 {
    let zeta = -damping_beta(e_input) * 5f64.sqrt() / 2.0;
    (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp()
}

/// Two small grains approaching head-on along x at `speed` each [m/s],
/// with Δt = `dt_fraction` × the critical step; returns the measured
/// restitution (relative speed after / before).
fn head_on(law: ContactLaw, e: f64, speed: f64, dt_fraction: f64) -> f64 {
    head_on_with(ModelVariants::default(), law, e, speed, dt_fraction)
}

/// [`head_on`] under the model variants `model`.
pub(crate) fn head_on_with(
    model: ModelVariants,
    law: ContactLaw,
    e: f64,
    speed: f64,
    dt_fraction: f64,
) -> f64 {
    let mut config = open_config(0.1, 2, 0, law);
    frictionless_plate(&mut config);
    config.model = model;
    config.coefficients.e_gg = e;
    config.coefficients.mu_gg = 0.0;
    config.numerics.skin = 1e-3;
    let r = config.scene.small_diameter / 2.0;
    let gap = 0.2e-3;
    let centres = [(-r - gap, 0.03, 0), (r + gap, 0.03, 0)];
    config.numerics.dt = dt_fraction * world(config.clone(), &centres).critical_step().dt;
    let mut w = world(config, &centres);
    w.grains_mut().vx[0] = speed;
    w.grains_mut().vx[1] = -speed;
    let mut touched = false;
    for _ in 0..10_000_000u64 {
        w.step().unwrap();
        let d = w.grains().x[1] - w.grains().x[0];
        if d < 2.0 * r {
            touched = true;
        } else if touched {
            break;
        }
    }
    assert!(touched, "the grains never met");
    (w.grains().vx[1] - w.grains().vx[0]) / (2.0 * speed)
}

#[test]
fn head_on_restitution_of_the_linear_law_matches_its_damping() {
    let expected = hooke_restitution(0.3);
    // ζ = 0.4001 gives e = 0.2537 for an input e = 0.3.
    assert!((expected - 0.2537).abs() < 1e-3);
    let fine = head_on(ContactLaw::Hooke, 0.3, 0.02, 0.01);
    let coarse = head_on(ContactLaw::Hooke, 0.3, 0.02, 0.02);
    // Tolerance: at dt = 0.01 dt_crit a contact lasts about 500 steps; the
    // onset and the end are resolved to one step, where the damping force
    // γ v acts, so the speed error is about 2 ζ ω dt ≈ 0.4 %; allow 1 %.
    assert!(
        (fine - expected).abs() < 0.01 * expected,
        "fine {fine} vs {expected}"
    );
    // And the error shrinks with dt (first order at the contact's ends).
    assert!(
        (fine - expected).abs() < (coarse - expected).abs(),
        "fine {fine}, coarse {coarse}, exact {expected}"
    );
    assert!((fine - 0.3).abs() > 0.03, "e_law differs from the input e");
    // Elastic contacts give back all the speed.
    let elastic = head_on(ContactLaw::Hooke, 1.0, 0.02, 0.01);
    assert!((elastic - 1.0).abs() < 1e-3, "{elastic}");
}

/// Reference for the nonlinear laws: RK4 on m_c δ'' = −κ(δ) δ − γ(δ) δ' with
/// a step of 1e-5 of the contact time, from δ = 0 at closing speed `v` until
/// δ returns to 0.
fn reference_restitution(w: &World, law: ContactLaw, e: f64, v: f64) -> f64 {
    use grainsweep::engine::contact_law::{
        effective_shear_modulus, effective_youngs_modulus, PairGeometry, PairParams,
    };
    let s = &w.config().scene;
    let r = s.small_diameter / 2.0;
    let m = w.grains().mass[0];
    let mc = m / 2.0;
    let gm = s.grain_material;
    let p = PairParams::new(
        law,
        &PairGeometry {
            radius: r / 2.0,
            mass: mc,
            thickness: s.grain_thickness,
            youngs: effective_youngs_modulus(&gm, &gm),
            shear: effective_shear_modulus(&gm, &gm),
            friction: 0.0,
            restitution: e,
        },
    );
    let accel = |d: f64, dv: f64| -> f64 {
        if d <= 0.0 {
            return 0.0;
        }
        let k = p.normal_stiffness(d);
        (-k * d - p.normal_damping * k.sqrt() * dv) / mc
    };
    let omega = (p.normal_stiffness(1e-9) / mc).sqrt();
    let h = 1e-5 * std::f64::consts::PI / omega;
    let (mut d, mut dv) = (0.0f64, v);
    loop {
        let (k1d, k1v) = (dv, accel(d, dv));
        let (k2d, k2v) = (
            dv + 0.5 * h * k1v,
            accel(d + 0.5 * h * k1d, dv + 0.5 * h * k1v),
        );
        let (k3d, k3v) = (
            dv + 0.5 * h * k2v,
            accel(d + 0.5 * h * k2d, dv + 0.5 * h * k2v),
        );
        let (k4d, k4v) = (dv + h * k3v, accel(d + h * k3d, dv + h * k3v));
        let nd = d + h / 6.0 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d);
        let ndv = dv + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if nd <= 0.0 && d > 0.0 {
            return -ndv / v;
        }
        d = nd;
        dv = ndv;
    }
}

#[test]
fn head_on_restitution_of_the_nonlinear_laws_matches_the_ode() {
    for law in [ContactLaw::Cylinder, ContactLaw::Hertz] {
        let speed = 0.5;
        let measured = head_on(law, 0.3, speed, 0.01);
        let w = world(open_config(0.1, 1, 0, law), &[(0.0, 0.03, 0)]);
        let expected = reference_restitution(&w, law, 0.3, 2.0 * speed);
        assert!(
            (measured - expected).abs() < 0.01 * expected,
            "{law}: {measured} vs ODE {expected}"
        );
    }
}

#[test]
fn energy_is_conserved_without_damping_or_friction() {
    // The stirred small scene, all contacts elastic and frictionless, no plate.
    let cache = tempfile::tempdir().unwrap();
    let scene = grainsweep::engine::Scene::small();
    let pk = packing::load_or_build(&scene, 3, cache.path()).unwrap();
    let mut config = SimConfig::new(scene, 1e-9, 3);
    frictionless_plate(&mut config);
    config.numerics.law = ContactLaw::Hooke;
    for k in ["e_gg", "e_gi", "e_gw"] {
        config.coefficients.set(k, 1.0).unwrap();
    }
    for k in ["mu_gg", "mu_gi", "mu_gw"] {
        config.coefficients.set(k, 0.0).unwrap();
    }
    let probe = World::new(config.clone(), &pk).unwrap();
    config.numerics.dt = 0.05 * probe.critical_step().dt;
    let mut w = World::new(config, &pk).unwrap();
    let mut rng = packing::Rng::new(11);
    for i in 0..w.grains().len() {
        let a = 2.0 * std::f64::consts::PI * rng.uniform();
        w.grains_mut().vx[i] = 0.02 * a.cos();
        w.grains_mut().vy[i] = 0.02 * a.sin();
    }
    w.step().unwrap();
    let energy = |w: &World| w.grains().kinetic_energy() + w.elastic_energy_bound();
    let e0 = energy(&w);
    let mut worst: f64 = 0.0;
    let mut collisions_seen = 0;
    for k in 0..40_000 {
        w.step().unwrap();
        if k % 100 == 0 {
            worst = worst.max((energy(&w) - e0).abs() / e0);
            if w.elastic_energy_bound() > 0.0 {
                collisions_seen += 1;
            }
        }
    }
    assert!(
        collisions_seen > 100,
        "the test needs contacts: {collisions_seen}"
    );
    // Velocity Verlet keeps a shadow energy within about (ω dt)²/4 of the true
    // one per oscillating contact; ω dt ≤ 0.05 × 2 = 0.1 here. Allow (ω dt)² = 1 %.
    assert!(worst < 0.01, "relative energy drift {worst}");
}

fn single_grain(mu_d: f64, mu_s: f64) -> SimConfig {
    let mut config = open_config(0.1, 1, 0, ContactLaw::Hooke);
    config.coefficients.mu_base_dyn_g = mu_d;
    config.coefficients.mu_base_stat_g = mu_s;
    config
}

#[test]
fn a_launched_grain_stops_after_the_sliding_distance_and_never_reverses() {
    let config = single_grain(0.4, 0.7);
    let (v, g, mu) = (0.05, config.scene.gravity, 0.4);
    let v_switch = config.coefficients.v_threshold;
    let dt = config.numerics.dt;
    let mut w = world(config, &[(0.0, 0.02, 0)]);
    w.grains_mut().vx[0] = v;
    let mut stopped_at = None;
    for k in 0..100_000u64 {
        w.step().unwrap();
        assert!(w.grains().vx[0] >= 0.0, "reversed at step {k}");
        assert_eq!(w.grains().vy[0], 0.0);
        if w.grains().vx[0] == 0.0 && stopped_at.is_none() {
            stopped_at = Some(w.grains().x[0]);
        }
    }
    let stop = stopped_at.expect("the grain stopped");
    assert_eq!(w.grains().x[0], stop, "a held grain does not move");
    // Velocity Verlet is exact under a constant force; the grain is then held
    // once its speed is at or below v′, which happens within one step.
    let expected = (v * v - v_switch * v_switch) / (2.0 * mu * g);
    assert!(
        (stop - expected).abs() < v * dt,
        "stopped after {stop} m, expected {expected} m"
    );
}

/// κ_n of a small grain against a wall under the hooke law [N/m].
pub(crate) fn wall_stiffness(config: &SimConfig) -> f64 {
    use grainsweep::engine::contact_law::{effective_youngs_modulus, PairGeometry, PairParams};
    let s = &config.scene;
    let geometry = PairGeometry {
        radius: s.small_diameter / 2.0,
        mass: 1.0,
        thickness: s.grain_thickness,
        youngs: effective_youngs_modulus(&s.grain_material, &s.wall_material),
        shear: 1.0,
        friction: 0.0,
        restitution: 1.0,
    };
    PairParams::new(ContactLaw::Hooke, &geometry).hooke_stiffness
}

/// A grain pressed against the left wall by an overlap whose spring force is
/// `fraction` × μ_s m g.
fn pressed_against_wall(fraction: f64) -> (World, f64) {
    let config = single_grain(0.4, 0.7);
    let half = config.scene.box_side() / 2.0;
    let r = config.scene.small_diameter / 2.0;
    let m = world(config.clone(), &[(0.0, 0.02, 0)]).grains().mass[0];
    let overlap = fraction * 0.7 * m * config.scene.gravity / wall_stiffness(&config);
    let x0 = -half + r - overlap;
    (world(config, &[(x0, 0.02, 0)]), x0)
}

#[test]
fn the_plate_holds_a_grain_pushed_below_static_friction_and_releases_it_above() {
    let (mut w, x0) = pressed_against_wall(0.9);
    for _ in 0..5000 {
        w.step().unwrap();
    }
    assert_eq!(w.grains().x[0], x0, "held grains do not move at all");
    assert!(w.is_held(0));

    let (mut w, x0) = pressed_against_wall(1.1);
    w.step().unwrap();
    assert!(!w.is_held(0));
    assert!(
        w.grains().vx[0] > 0.0 && w.grains().x[0] > x0,
        "the wall pushes the grain off"
    );
}

#[test]
fn a_spinning_grain_on_a_wall_slides_at_the_coulomb_cap_against_its_spin() {
    for spin in [10.0, -10.0] {
        let mut config = single_grain(0.4, 0.7);
        config.coefficients.mu_gw = 0.4;
        let half = config.scene.box_side() / 2.0;
        let r = config.scene.small_diameter / 2.0;
        let probe = world(config.clone(), &[(0.0, 0.02, 0)]);
        let (m, inertia) = (probe.grains().mass[0], probe.grains().inertia[0]);
        // Press on the bottom wall with F_n = 0.5 μ_s m g: with friction the
        // contact force is F_n sqrt(1 + μ²) < μ_s m g, so the plate holds it.
        let fn_target = 0.5 * 0.7 * m * config.scene.gravity;
        let overlap = fn_target / wall_stiffness(&config);
        let mut w = world(config, &[(0.0, -half + r - overlap, 0)]);
        w.grains_mut().omega[0] = spin;
        let y0 = w.grains().y[0];
        let dt = w.config().numerics.dt;
        let rate = (r - overlap / 2.0) * 0.4 * fn_target / inertia;
        for n in 1..=200u64 {
            w.step().unwrap();
            let (fx, fy, torque) = (w.grains().fx[0], w.grains().fy[0], w.grains().torque[0]);
            assert!(
                (fy - fn_target).abs() < 1e-9 * fn_target,
                "F_n {fy} vs {fn_target}"
            );
            // Sliding: |F_t| = μ |F_n|, along −x for a counter-clockwise spin
            // (the contact point at the bottom moves along +x).
            assert!((fx.abs() - 0.4 * fy).abs() < 1e-9 * fy);
            assert!(fx * spin < 0.0, "friction opposes the slip");
            assert!(
                torque * spin < 0.0,
                "friction opposes the spin that made it"
            );
            let expected = spin - spin.signum() * rate * n as f64 * dt;
            assert!(
                (w.grains().omega[0] - expected).abs() < 1e-9 * spin.abs(),
                "ω {} vs {expected}",
                w.grains().omega[0]
            );
            assert_eq!(w.grains().y[0], y0);
        }
    }
}

#[test]
fn identical_inputs_give_bitwise_identical_runs() {
    let cache = tempfile::tempdir().unwrap();
    let scene = grainsweep::engine::Scene::small();
    let pk = packing::load_or_build(&scene, 5, cache.path()).unwrap();
    let mut config = SimConfig::new(scene, 0.05, 5);
    config.travel = 0.006;
    let run = || {
        let mut w = World::new(config.clone(), &pk).unwrap();
        while !w.is_finished() {
            w.advance(10_000).unwrap();
        }
        w
    };
    let (a, b) = (run(), run());
    assert!(a.observations().drag.count > 0, "the run reached the ROI");
    // The whole exact state, byte for byte (timings are not part of it).
    assert!(a.snapshot() == b.snapshot());
    // Everything but the timings, which are wall-clock measurements.
    let untimed = |w: &World| {
        let mut s = w.summary(1.0);
        s.stage_seconds = Default::default();
        s
    };
    let (sa, sb) = (untimed(&a), untimed(&b));
    assert_eq!(
        serde_json::to_string(&sa).unwrap(),
        serde_json::to_string(&sb).unwrap()
    );
}

#[test]
fn a_run_ends_when_the_intruder_leaves_the_region_of_interest_with_the_same_statistics() {
    let cache = tempfile::tempdir().unwrap();
    // The small scene's whole travel, fast: the intruder leaves the region
    // of interest 4 mm before the end of its travel.
    let mut config = SimConfig::new(Scene::small(), 0.3, 2);
    let pk = packing::load_or_build(&config.scene, config.seed, cache.path()).unwrap();
    let run = |config: &SimConfig| {
        let mut w = World::new(config.clone(), &pk).unwrap();
        w.advance(u64::MAX).unwrap();
        w
    };
    let early = run(&config);
    config.numerics.full_travel = true;
    let full = run(&config);
    let (e, f) = (early.summary(1.0), full.summary(1.0));
    let exit = config.roi_exit_step().unwrap();
    assert_eq!(e.steps, exit);
    assert_eq!(f.steps, config.step_count());
    assert!(e.steps < f.steps, "{} against {} steps", e.steps, f.steps);
    let roi = config.scene.roi_half_width;
    let last = early.observations().samples.last().unwrap();
    assert!(last.intruder_x > roi, "the last sample is past the ROI");
    assert!(e.samples > 0);
    let bits = |s: &grainsweep::engine::Summary| {
        [
            s.samples as f64,
            s.drag_mean,
            s.drag_std,
            s.drag_min,
            s.drag_max,
            s.lift_mean,
            s.pull_mean,
            s.z_mean,
            s.rho_mean,
            s.nonrattlers_mean,
            s.rattlers_mean,
            s.roi_z_mean,
            s.roi_rho_mean,
            s.roi_nonrattlers_mean,
            s.roi_rattlers_mean,
        ]
        .map(f64::to_bits)
    };
    assert_eq!(bits(&e), bits(&f));
    // Every sample of the shorter run is a sample of the whole run.
    let n = early.observations().samples.len() - 1;
    for (a, b) in early.observations().samples[..n]
        .iter()
        .zip(&full.observations().samples)
    {
        assert_eq!(a.drag.to_bits(), b.drag.to_bits());
        assert_eq!(a.time.to_bits(), b.time.to_bits());
    }
}
