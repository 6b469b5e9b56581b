//! The real binary: `sim` and `bench` flags, output and exit codes.

use assert_cmd::Command;

fn grainsweep() -> Command {
    Command::cargo_bin("grainsweep").unwrap()
}

/// `grainsweep sim ARGS --json` with its packings cached in `cache`: the
/// summary and what it printed on stderr (the test fails if `sim` did).
fn sim_json(args: &[&str], cache: &std::path::Path) -> (serde_json::Value, String) {
    let out = grainsweep()
        .arg("sim")
        .args(args)
        .args(["--json", "--cache-dir"])
        .arg(cache)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    (serde_json::from_slice(&out.stdout).unwrap(), stderr)
}

#[test]
fn sim_json_has_the_summary_keys() {
    let cache = tempfile::tempdir().unwrap();
    let args = ["--scene", "small", "--v0-mm-s", "20", "--travel-mm", "6"];
    let (v, stderr) = sim_json(&args, cache.path());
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
    assert!(
        stderr.contains("dt/dt_crit"),
        "the critical step is printed: {stderr}"
    );
}

#[test]
fn sim_crowding_limits_change_who_is_awake_and_no_result() {
    let cache = tempfile::tempdir().unwrap();
    let run = |limits: &[&str]| {
        let mut args = vec!["--scene", "small", "--v0-mm-s", "20", "--travel-mm", "3"];
        args.extend_from_slice(limits);
        let (mut v, _) = sim_json(&args, cache.path());
        let fraction = v["awake_fraction"].as_f64().unwrap();
        let summary = v.as_object_mut().unwrap();
        for timing_or_census in [
            "wall_seconds",
            "stage_seconds",
            "particle_steps_per_second",
            "integrated_particle_steps_per_second",
            "awake_fraction",
            "awake_fraction_timed",
        ] {
            assert!(
                summary.remove(timing_or_census).is_some(),
                "{timing_or_census}"
            );
        }
        (fraction, v)
    };
    let (campaign_limits, summary) = run(&[]);
    // Sleep whenever possible, never wake everyone.
    let (sleepy, sleepy_summary) = run(&["--wake-all-above", "1", "--sleep-below", "1"]);
    assert!(
        sleepy < campaign_limits,
        "awake {sleepy} against {campaign_limits}"
    );
    assert_eq!(sleepy_summary, summary);
}

#[test]
fn sim_takes_model_variants_by_name() {
    let cache = tempfile::tempdir().unwrap();
    let variants = ["model.static_friction=reset", "model.plate_torque=on"];
    let args = [
        "--travel-mm",
        "0.02",
        "--set",
        variants[0],
        "--set",
        variants[1],
    ];
    let (v, _) = sim_json(&args, cache.path());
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
        (vec!["sim", "--sleep-below", "1.5"], "--sleep-below"),
        (
            vec!["sim", "--wake-all-above", "0.2", "--sleep-below", "0.5"],
            "is above --wake-all-above",
        ),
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
