//! The real binary: `sim` and `bench` flags, output and exit codes.

use assert_cmd::Command;

fn grainsweep() -> Command {
    Command::cargo_bin("grainsweep").unwrap()
}

#[test]
fn sim_json_has_the_summary_keys() {
    let cache = tempfile::tempdir().unwrap();
    let out = grainsweep()
        .args([
            "sim",
            "--scene",
            "small",
            "--v0-mm-s",
            "20",
            "--travel-mm",
            "6",
            "--json",
            "--cache-dir",
        ])
        .arg(cache.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "drag_mean",
        "drag_std",
        "drag_min",
        "drag_max",
        "pull_mean",
        "z_mean",
        "rho_mean",
        "nonrattlers_mean",
        "rattlers_mean",
        "samples",
        "steps",
        "dt",
        "dt_critical",
        "wall_seconds",
        "particle_steps_per_second",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert!(
        v["drag_mean"].as_f64().unwrap() > 0.0,
        "the grains resist the motion"
    );
    assert!(v["samples"].as_u64().unwrap() > 0);
    let pull = v["pull_mean"].as_f64().unwrap();
    let drag = v["drag_mean"].as_f64().unwrap();
    assert!(pull > drag);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("dt/dt_crit"),
        "the critical step is printed: {stderr}"
    );
}

#[test]
fn sim_takes_model_variants_by_name() {
    let cache = tempfile::tempdir().unwrap();
    let out = grainsweep()
        .args([
            "sim",
            "--travel-mm",
            "0.02",
            "--set",
            "model.static_friction=reset",
            "--set",
            "model.plate_torque=on",
            "--json",
            "--cache-dir",
        ])
        .arg(cache.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["steps"].as_u64().unwrap() > 0);
}

#[test]
fn bad_values_exit_with_code_2_and_name_the_flag() {
    for (args, needle) in [
        (vec!["sim", "--set", "e_gi=1.5"], "e_gi"),
        (vec!["sim", "--set", "mu_gg"], "KEY=VALUE"),
        (vec!["sim", "--set", "nope=1"], "not a model coefficient"),
        (vec!["sim", "--set", "model.coulomb=both"], "spring_damping"),
        (
            vec!["sim", "--set", "model.colour=red"],
            "not a model option",
        ),
        (vec!["sim", "--v0-mm-s", "-1"], "--v0-mm-s"),
        (
            vec!["sim", "--v0-mm-s", "0"],
            "--v0-mm-s: 0 must be a positive speed in mm/s",
        ),
        (
            vec!["sim", "--travel-mm", "1000"],
            "1000 mm must be positive",
        ),
        (vec!["sim", "--dt", "0"], "--dt"),
        (vec!["sim", "--travel-mm", "1000"], "--travel-mm"),
        (vec!["sim", "--law", "sphere"], "sphere"),
        (vec!["sim", "--scene", "huge"], "huge"),
        (vec!["sim", "--threads", "0"], "--threads"),
        (vec!["sim", "--sleep-spin", "-1"], "--sleep-spin"),
        (vec!["sim", "--wake-force", "nan"], "--wake-force"),
        (vec!["bench", "--segment-mm", "0"], "--segment-mm"),
        (
            vec!["bench", "--wake-all-above", "0"],
            "0 must be a fraction of the grains in (0, 1]",
        ),
        (vec!["bench", "--sleep-below", "1.5"], "--sleep-below"),
        (
            vec!["bench", "--wake-all-above", "0.2", "--sleep-below", "0.5"],
            "is above --wake-all-above",
        ),
    ] {
        let out = grainsweep().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

#[test]
fn an_unstable_sim_exits_with_code_3_and_prints_no_result() {
    let cache = tempfile::tempdir().unwrap();
    let out = grainsweep()
        .args([
            "sim",
            "--v0-mm-s",
            "20",
            "--travel-mm",
            "5",
            "--dt",
            "3e-4",
            "--json",
            "--cache-dir",
        ])
        .arg(cache.path())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unstable"));
}
