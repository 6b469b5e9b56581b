//! The numerics' scalings: grain stiffness E × s and inertia at fixed
//! weight (masses × s, g / s): what they change, and that without them
//! nothing changes.

use crate::common::{open_config, world};
use grainsweep::campaign::expand::job_id;
use grainsweep::engine::contact_law::ContactLaw;
use grainsweep::engine::{Scene, SimConfig, World};

fn pair(config: &SimConfig) -> World {
    let d = 4e-3 - 0.04e-3;
    world(config.clone(), &[(0.0, 0.0, 0), (d, 0.0, 0)])
}

#[test]
fn unscaled_configs_keep_their_identity() {
    let config = SimConfig::new(Scene::small(), 2.7e-3, 1);
    let json = serde_json::to_string(&config).unwrap();
    assert!(!json.contains("stiffness_scale") && !json.contains("inertia_scale"));
    let mut scaled = config.clone();
    scaled.numerics.stiffness_scale = 0.1;
    let scaled_json = serde_json::to_string(&scaled).unwrap();
    assert!(scaled_json.contains("\"stiffness_scale\":0.1"));
    assert_ne!(job_id(&json), job_id(&scaled_json));
    let back: SimConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, config);
    assert_eq!(config.simulated_scene(), config.scene);
}

/// κ ∝ E for every law (x does not depend on E) and ζ does not depend on
/// κ, so a quarter of the stiffness doubles every critical step; four
/// times the mass does the same.
#[test]
fn a_quarter_of_the_stiffness_or_four_times_the_mass_doubles_the_critical_step() {
    for law in ContactLaw::ALL {
        let base = open_config(0.06, 2, 0, law);
        let reference = pair(&base);
        for scale in ["stiffness", "inertia"] {
            let mut config = base.clone();
            match scale {
                "stiffness" => config.numerics.stiffness_scale = 0.25,
                _ => config.numerics.inertia_scale = 4.0,
            }
            let w = pair(&config);
            for (a, b) in [
                (w.critical_step().dt, reference.critical_step().dt),
                (w.network_step().dt, reference.network_step().dt),
            ] {
                assert!((a / b - 2.0).abs() < 1e-9, "{law} {scale}: {a} vs {b}");
            }
        }
    }
}

/// At fixed weight the plate's friction force μ m g is the same, the
/// deceleration μ g / s is s times smaller: a launched grain slides s
/// times as far.
#[test]
fn inertia_scaling_keeps_the_plate_force_and_lengthens_the_slide() {
    let slide = |scale: f64| {
        let mut config = open_config(0.1, 1, 0, ContactLaw::Cylinder);
        config.coefficients.v_threshold = 1e-9;
        config.numerics.inertia_scale = scale;
        let mut w = world(config, &[(0.0, 0.0, 0)]);
        w.set_grain_velocity(0, 0.05, 0.0);
        w.advance(400_000).unwrap();
        assert_eq!(w.grains().vx[0], 0.0, "stopped");
        (w.grains().x[0], w.grains().mass[0])
    };
    let (d1, m1) = slide(1.0);
    let (d4, m4) = slide(4.0);
    assert!((m4 / m1 - 4.0).abs() < 1e-12);
    assert!((d4 / d1 - 4.0).abs() < 0.01, "{d1} m and {d4} m");
    let config = {
        let mut c = open_config(0.1, 1, 0, ContactLaw::Cylinder);
        c.numerics.inertia_scale = 4.0;
        c
    };
    let s = config.simulated_scene();
    let weight = |s: &Scene| s.grain_material.density * s.gravity;
    assert!((weight(&s) / weight(&config.scene) - 1.0).abs() < 1e-12);
}

#[test]
fn a_zero_scale_is_refused_naming_the_flag() {
    let out = assert_cmd::Command::cargo_bin("grainsweep")
        .unwrap()
        .args(["sim", "--stiffness-scale", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--stiffness-scale"));
}

#[test]
fn specs_name_the_scalings_and_check_them() {
    use grainsweep::campaign::{expand::expand, spec::parse};
    let text = |numerics: &str| {
        format!(
            r#"{{"name": "scaled", "scene": "small", "travel_mm": 1,
                "numerics": {numerics},
                "sweep": {{"velocities_mm_s": [2.7], "seeds": [1]}}}}"#
        )
    };
    let spec = parse(
        &text(r#"{"stiffness_scale": 0.1, "inertia_scale": 100}"#),
        "t",
    )
    .unwrap();
    assert_eq!(spec.numerics.stiffness_scale, 0.1);
    assert_eq!(spec.numerics.inertia_scale, 100.0);
    let plain = parse(&text("{}"), "t").unwrap();
    assert_ne!(expand(&spec)[0].id, expand(&plain)[0].id);
    let err = parse(&text(r#"{"inertia_scale": -1}"#), "t").unwrap_err();
    assert!(err.to_string().contains("numerics.inertia_scale"), "{err}");
}
