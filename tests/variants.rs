//! The model variants against their closed forms on one- and two-grain
//! scenes, the active set exact under each, snapshots that carry them, and
//! their place in specs and job ids.

use crate::active::small_world;
use crate::common::{open_config, world};
use crate::physics::{head_on_with, hooke_restitution, wall_stiffness};
use grainsweep::campaign::{expand::expand, spec::parse};
use grainsweep::domain::Role;
use grainsweep::engine::contact_law::{
    contact_force, effective_shear_modulus, effective_youngs_modulus, printed_shear_modulus,
    ContactLaw, Material, PairGeometry, PairParams,
};
use grainsweep::engine::variants::ModelVariants;
use grainsweep::engine::{packing, EngineError, Scene, SimConfig, World};

/// The default model with option `key` set to `name`.
fn variant(key: &str, name: &str) -> ModelVariants {
    let mut m = ModelVariants::default();
    m.set(key, name).unwrap();
    m
}

/// Every non-default variant, one at a time.
fn each_variant() -> Vec<(String, ModelVariants)> {
    let mut out = Vec::new();
    for key in ModelVariants::KEYS {
        for name in ModelVariants::options(key).unwrap().into_iter().skip(1) {
            out.push((format!("{key}={name}"), variant(key, name)));
        }
    }
    assert_eq!(out.len(), 6);
    out
}

/// A small grain at rest pressed against the left wall by a spring force
/// `force` [N], under `model` at Δt = 1e-5 s; returns the world, the grain's
/// x and its mass.
fn pressed(model: ModelVariants, force: f64) -> (World, f64) {
    let mut config = open_config(0.1, 1, 0, ContactLaw::Hooke);
    config.numerics.dt = 1e-5;
    config.model = model;
    let half = config.scene.box_side() / 2.0;
    let r = config.scene.small_diameter / 2.0;
    let x0 = -half + r - force / wall_stiffness(&config);
    (world(config, &[(x0, 0.02, 0)]), x0)
}

fn small_grain_mass() -> f64 {
    let config = open_config(0.1, 1, 0, ContactLaw::Hooke);
    world(config, &[(0.0, 0.02, 0)]).grains().mass[0]
}

/// Whether the grain pushed by `force` [N] is still exactly where it was after 2000 steps.
fn stays(model: ModelVariants, force: f64) -> bool {
    let (mut w, x0) = pressed(model, force);
    w.advance(2000).unwrap();
    w.grains().x[0] == x0
}

#[test]
fn reset_holds_a_grain_until_one_half_kick_carries_it_past_v_threshold() {
    let c = SimConfig::new(Scene::small(), 1e-3, 1).coefficients;
    let (m, g, dt) = (small_grain_mass(), 9.81, 1e-5);
    // With `reset` a grain at rest leaves it only if F h / m > v′ with h = Δt/2.
    let reset_threshold = 2.0 * m * c.v_threshold / dt;
    let hold_threshold = c.mu_base_stat_g * m * g;
    assert!(reset_threshold > 10.0 * hold_threshold);
    let reset = variant("static_friction", "reset");
    let hold = ModelVariants::default();
    assert!(stays(reset, 0.98 * reset_threshold));
    assert!(!stays(reset, 1.02 * reset_threshold));
    // Between the two thresholds the readings disagree.
    assert!(stays(reset, 3.0 * hold_threshold));
    assert!(!stays(hold, 3.0 * hold_threshold));
    // And `hold` keeps its own threshold μ_s m g.
    assert!(stays(hold, 0.98 * hold_threshold));
    assert!(!stays(hold, 1.02 * hold_threshold));
}

/// A lone small grain spinning at `omega0` [rad/s] on the plate: its spin
/// after each of `steps` steps.
fn spin_down(model: ModelVariants, omega0: f64, steps: usize) -> (Vec<f64>, f64, f64) {
    let mut config = open_config(0.1, 1, 0, ContactLaw::Hooke);
    config.numerics.dt = 1e-5;
    config.model = model;
    let mut w = world(config, &[(0.0, 0.02, 0)]);
    w.grains_mut().omega[0] = omega0;
    let (m, inertia) = (w.grains().mass[0], w.grains().inertia[0]);
    let mut out = Vec::new();
    for _ in 0..steps {
        w.step().unwrap();
        out.push(w.grains().omega[0]);
        assert_eq!((w.grains().vx[0], w.grains().vy[0]), (0.0, 0.0));
    }
    (out, m, inertia)
}

#[test]
fn plate_torque_stops_a_spinning_grain_after_omega0_i_over_tau() {
    let c = SimConfig::new(Scene::small(), 1e-3, 1).coefficients;
    let (omega0, dt, g) = (10.0, 1e-5, 9.81);
    let r = Scene::small().small_diameter / 2.0;
    // Without plate torque nothing slows the spin.
    let (free, _, _) = spin_down(ModelVariants::default(), omega0, 1000);
    assert!(free.iter().all(|&w| w == omega0));

    let (spin, m, inertia) = spin_down(variant("plate_torque", "on"), omega0, 1000);
    let torque = 2.0 / 3.0 * c.mu_base_dyn_g * m * g * r;
    let stop_time = omega0 * inertia / torque;
    let stopped = spin.iter().position(|&w| w == 0.0).expect("the spin stops") + 1;
    assert!(
        spin[stopped..].iter().all(|&w| w == 0.0),
        "and stays at rest"
    );
    // Linear decay at τ/I while sliding ...
    let rate = torque / inertia;
    for (k, &w) in spin[..stopped - 1].iter().enumerate() {
        let expected = omega0 - rate * dt * (k + 1) as f64;
        assert!(
            (w - expected).abs() < 1e-9 * omega0,
            "step {k}: {w} vs {expected}"
        );
    }
    // ... until the spin is at or below ω′ = v′/r, at t* = (ω0 − ω′) I/τ,
    // ω′ I/τ before ω0 I/τ. The first half kick that starts after t* (within
    // h = Δt/2 of it) applies the static rule and stops the spin, which the
    // end of its step shows: between t* + h and t* + Δt + h.
    let crossing = stop_time - c.v_threshold / r / rate;
    let t = stopped as f64 * dt;
    assert!(
        (t - (crossing + dt)).abs() <= 0.5 * dt + 1e-12,
        "stopped by {t} s, expected {crossing} s + (0.5 to 1.5) dt"
    );
    assert!(stop_time > 300.0 * dt, "the test resolves the stop");
}

#[test]
fn static_plate_torque_stops_a_slow_spin_at_once_and_leaves_a_fast_one_alone() {
    let c = SimConfig::new(Scene::small(), 1e-3, 1).coefficients;
    let r = Scene::small().small_diameter / 2.0;
    let static_torque = variant("plate_torque", "static");
    // Above ω′ = v′/r nothing slows the spin, bit for bit as without plate torque.
    let (fast, _, _) = spin_down(static_torque, 10.0, 1000);
    let (free, _, _) = spin_down(ModelVariants::default(), 10.0, 1000);
    assert_eq!(fast, free);
    assert!(fast.iter().all(|&w| w == 10.0));
    // At or below ω′ the plate holds the spin at exactly zero from the first
    // half kick on (no contact torque here), where without plate torque it
    // spins on for ever.
    let slow = c.v_threshold / r;
    for omega0 in [slow, 0.5 * slow, -0.9 * slow] {
        let (held, _, _) = spin_down(static_torque, omega0, 50);
        assert!(held.iter().all(|&w| w == 0.0), "{omega0} rad/s: {held:?}");
        let (free, _, _) = spin_down(ModelVariants::default(), omega0, 50);
        assert!(free.iter().all(|&w| w == omega0));
    }
    // Just above ω′ the spin is left alone.
    let above = (slow * 1.001, spin_down(static_torque, slow * 1.001, 50).0);
    assert!(above.1.iter().all(|&w| w == above.0));
}

#[test]
fn the_linear_restitution_mapping_gives_back_e_and_the_printed_one_its_closed_form() {
    for e in [0.3, 0.7] {
        // printed: ζ = −β √5 / 2, e_eff = exp(−π ζ / sqrt(1 − ζ²)).
        let printed_closed = hooke_restitution(e);
        let head_on = |model| head_on_with(model, ContactLaw::Hooke, e, 0.02, 0.01);
        let printed = head_on(ModelVariants::default());
        let linear = head_on(variant("restitution", "linear"));
        // At 0.01 of the critical step the contact's ends are resolved to one
        // step, about 0.4 % of the speed; allow 1 %.
        assert!(
            (printed - printed_closed).abs() < 0.01 * printed_closed,
            "e = {e}: printed {printed} vs {printed_closed}"
        );
        assert!(
            (linear - e).abs() < 0.01 * e,
            "e = {e}: linear {linear} vs {e}"
        );
        assert!(
            (printed - e).abs() > 0.02,
            "the printed mapping differs from e"
        );
    }
}

/// Grain–grain constants of the small grains under the hooke law.
fn grain_pair(model: &ModelVariants, friction: f64) -> PairParams {
    let s = Scene::small();
    let m = Material::POLYURETHANE;
    let shear = match model.tangential_stiffness {
        grainsweep::engine::variants::TangentialStiffness::Mindlin => {
            effective_shear_modulus(&m, &m)
        }
        grainsweep::engine::variants::TangentialStiffness::Printed => printed_shear_modulus(&m, &m),
    };
    let geometry = PairGeometry {
        radius: s.small_diameter / 4.0,
        mass: 2.5e-5,
        thickness: s.grain_thickness,
        youngs: effective_youngs_modulus(&m, &m),
        shear,
        friction,
        restitution: 0.3,
    };
    PairParams::with_variants(ContactLaw::Hooke, &geometry, model)
}

#[test]
fn tangential_stiffness_ratios_of_both_variants() {
    // ν = 0.5: Mindlin 6 G_c/E_c = 6 (1.5/9) = 1; printed 6 (1.5/5) = 1.8.
    let mindlin = grain_pair(&ModelVariants::default(), 1.0);
    let printed = grain_pair(&variant("tangential_stiffness", "printed"), 1.0);
    assert!((mindlin.tangential_ratio - 1.0).abs() < 1e-12);
    assert!((printed.tangential_ratio - 1.8).abs() < 1e-12);
    // Against glass and steel the ratio follows the same formulas.
    let (g, w, st) = (Material::POLYURETHANE, Material::GLASS, Material::STEEL);
    for other in [w, st] {
        let e = effective_youngs_modulus(&g, &other);
        let standard = 6.0 * effective_shear_modulus(&g, &other) / e;
        let swapped = 6.0 * printed_shear_modulus(&g, &other) / e;
        // Both are near the grain's own value: the stiff body barely counts.
        assert!((standard - 1.0).abs() < 1e-3, "{standard}");
        assert!((swapped - 1.8).abs() < 1e-3, "{swapped}");
    }
}

#[test]
fn the_coulomb_test_on_spring_or_on_spring_and_damping() {
    let (overlap, dt) = (1e-5, 1e-6);
    let (history, vt) = (2e-6, 0.01);
    let probe = grain_pair(&ModelVariants::default(), 1.0);
    let kn = probe.normal_stiffness(overlap);
    let normal = kn * overlap;
    let kt = probe.tangential_ratio * kn;
    let spring = kt * (history + vt * dt);
    let damping = probe.tangential_damping * kn.sqrt() * vt;
    assert!(
        damping > 0.1 * spring,
        "the damping matters: {damping} vs {spring}"
    );
    // A cap between the spring force and spring plus damping.
    let cap = spring + 0.5 * damping;
    let mu = cap / normal;
    for (name, model) in [
        ("spring", ModelVariants::default()),
        ("spring_damping", variant("coulomb", "spring_damping")),
    ] {
        let p = grain_pair(&model, mu);
        let mut h = history;
        let f = contact_force(&p, overlap, 0.0, vt, &mut h, dt);
        assert_eq!(f.normal, normal);
        if name == "spring" {
            // The spring is below the cap: no sliding, and the total exceeds it.
            assert!(!f.sliding);
            assert!((f.tangential - (-spring - damping)).abs() < 1e-12 * cap);
            assert!(f.tangential.abs() > cap);
            assert_eq!(h, history + vt * dt);
        } else {
            // The trial force is above the cap: the contact slides at the cap
            // and keeps the δ_t whose spring plus damping give it.
            assert!(f.sliding);
            assert!((f.tangential + cap).abs() < 1e-12 * cap);
            assert!((kt * h + damping - cap).abs() < 1e-9 * cap, "{h}");
        }
    }
    // Damping against the spring: the spring alone slides, the sum does not.
    let cap = spring - 0.5 * damping;
    let mu = cap / normal;
    let mut h = history;
    let f = contact_force(
        &grain_pair(&ModelVariants::default(), mu),
        overlap,
        0.0,
        -vt,
        &mut h,
        dt,
    );
    let spring_back = kt * (history - vt * dt);
    assert!(spring_back > cap && f.sliding);
    let mut h = history;
    let f = contact_force(
        &grain_pair(&variant("coulomb", "spring_damping"), mu),
        overlap,
        0.0,
        -vt,
        &mut h,
        dt,
    );
    assert!(
        !f.sliding,
        "spring {spring_back}, damping {damping}, cap {cap}"
    );
    assert!((f.tangential - (-spring_back + damping)).abs() < 1e-12 * cap);
}

#[test]
fn the_active_set_is_exact_under_every_variant() {
    let cache = tempfile::tempdir().unwrap();
    for (name, model) in each_variant() {
        let mut config = SimConfig::new(Scene::small(), 0.015, 3);
        config.numerics.dt = 1e-5;
        // Into the region of interest (from 4 mm of travel on).
        config.travel = 0.006;
        config.model = model;
        let mut all = small_world(&config, cache.path());
        all.set_active_set(false);
        all.advance(u64::MAX).unwrap();
        let mut active = small_world(&config, cache.path());
        active.set_crowding_limits(1.0, 1.0);
        active.advance(u64::MAX).unwrap();
        let s = active.summary(1.0);
        assert!(s.samples > 0, "{name}: the intruder reached the ROI");
        assert!(
            s.awake_fraction < 0.95,
            "{name}: grains slept ({})",
            s.awake_fraction
        );
        assert!(
            active.wake_count() > 10,
            "{name}: {} wakes",
            active.wake_count()
        );
        assert!(all.motion_bytes() == active.motion_bytes(), "{name}");
    }
}

#[test]
fn threads_change_nothing_under_every_variant() {
    // The split steps of persistent workers run their own stage loop: each
    // variant must act there as on one thread.
    let cache = tempfile::tempdir().unwrap();
    for (name, model) in each_variant() {
        let mut config = SimConfig::new(Scene::small(), 0.015, 4);
        config.numerics.dt = 1e-5;
        config.travel = 0.002;
        config.model = model;
        let run = |threads: usize| {
            let mut w = small_world(&config, cache.path());
            w.set_active_set(false);
            w.set_threads(threads).unwrap();
            w.set_thread_split(8);
            assert_eq!(w.thread_count(), threads);
            w.advance(u64::MAX).unwrap();
            w.motion_bytes()
        };
        let one = run(1);
        assert!(run(2) == one, "{name}: 2 threads");
    }
}

#[test]
fn snapshots_carry_the_variants() {
    let cache = tempfile::tempdir().unwrap();
    let scene = Scene::small();
    let pk = packing::load_or_build(&scene, 2, cache.path()).unwrap();
    // Every key off its default: its second option, then its last (the
    // same but for `plate_torque`, which has three).
    for last in [false, true] {
        let mut config = SimConfig::new(scene.clone(), 0.05, 2);
        config.numerics.dt = 1e-5;
        config.travel = 0.005;
        for key in ModelVariants::KEYS {
            let options = ModelVariants::options(key).unwrap();
            let name = if last {
                options[options.len() - 1]
            } else {
                options[1]
            };
            config.model.set(key, name).unwrap();
        }
        let mut straight = World::new(config.clone(), &pk).unwrap();
        straight.advance(u64::MAX).unwrap();
        let mut first = World::new(config.clone(), &pk).unwrap();
        first.advance(4321).unwrap();
        let snap = first.snapshot();
        let mut resumed = World::restore(config.clone(), &pk, &snap).unwrap();
        resumed.advance(u64::MAX).unwrap();
        assert!(straight.observations().drag.count > 0);
        assert!(straight.snapshot() == resumed.snapshot());
        // A checkpoint of one model is refused by another.
        let mut other = config;
        other.model.static_friction = Default::default();
        assert!(matches!(
            World::restore(other, &pk, &snap),
            Err(EngineError::Checkpoint(_))
        ));
    }
}

#[test]
fn variants_are_named_in_specs_and_part_of_job_identity() {
    let spec = |extra: &str| {
        parse(
            &format!(
                r#"{{"name": "t", "scene": "small", "travel_mm": 2{extra},
                    "sweep": {{"velocities_mm_s": [1], "seeds": [1, 2]}}}}"#
            ),
            "t",
        )
        .unwrap()
    };
    let plain = expand(&spec(""));
    // The default model leaves the configuration, and so the job ids, as they were.
    assert!(plain.iter().all(|j| !j.config_json.contains("model")));
    let explicit = expand(&spec(
        r#", "model": {"static_friction": "hold", "coulomb": "spring"}"#,
    ));
    let ids = |jobs: &[grainsweep::campaign::expand::Job]| {
        jobs.iter().map(|j| j.id.clone()).collect::<Vec<_>>()
    };
    assert_eq!(ids(&plain), ids(&explicit));
    let reset = expand(&spec(r#", "model": {"static_friction": "reset"}"#));
    assert!(reset[0]
        .config_json
        .contains(r#""model":{"static_friction":"reset""#));
    assert!(ids(&reset).iter().all(|id| !ids(&plain).contains(id)));

    // A sweep of variants: each one at a time against the base model.
    let swept = parse(
        r#"{"name": "t", "scene": "small", "travel_mm": 2,
            "sweep": {"velocities_mm_s": [1], "seeds": [1, 2],
                      "variants": {"plate_torque": ["on"], "static_friction": ["hold", "reset"]}}}"#,
        "t",
    )
    .unwrap();
    let jobs = expand(&swept);
    assert_eq!(jobs.len(), 2 * 3, "hold is the base model");
    let roles: Vec<(String, String)> = jobs
        .iter()
        .flat_map(|j| j.roles.iter())
        .filter_map(|r| match &r.role {
            Role::Variant { option, choice } => Some((format!("model.{option}"), choice.clone())),
            _ => None,
        })
        .collect();
    for want in [
        "plate_torque:on",
        "static_friction:hold",
        "static_friction:reset",
    ] {
        let (k, v) = want.split_once(':').unwrap();
        let n = roles
            .iter()
            .filter(|(c, g)| *c == format!("model.{k}") && g == v)
            .count();
        assert_eq!(n, 2, "{want}");
    }
    assert!(jobs
        .iter()
        .filter(|j| j.config.model.is_default())
        .all(|j| j.roles.iter().any(|r| r.role == Role::Base)));

    // Every problem with its path.
    let e = parse(
        r#"{"name": "t", "scene": "small", "model": {"coulomb": "both", "colour": "red"},
            "sweep": {"velocities_mm_s": [1], "seeds": [1],
                      "variants": {"plate_torque": ["sideways"], "restitution": "linear"}}}"#,
        "t",
    )
    .unwrap_err();
    let all = e.problems.join("\n");
    for needle in [
        "model.coulomb: unknown option 'both' (expected spring or spring_damping) for coulomb",
        "model.colour: unknown field",
        "sweep.variants.plate_torque[0]: unknown option 'sideways' (expected off or on or static)",
        "sweep.variants.restitution: expected a list of option names",
    ] {
        assert!(all.contains(needle), "missing «{needle}» in:\n{all}");
    }
}
