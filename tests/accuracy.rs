//! The speed–accuracy study and `numerics: "auto"` through the real binary:
//! a small accuracy campaign, its report and chart, auto's choice from the
//! shipped studies and from a study stored in the database, and the
//! problems of an auto spec.

use assert_cmd::cargo::CommandCargoExt;
use grainsweep::accuracy::{shipped, AutoChoice, Study};
use grainsweep::campaign::spec::parse;
use grainsweep::engine::scene::SimConfig;
use rusqlite::Connection;
use std::path::Path;
use std::process::Command;

fn grainsweep(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("grainsweep").unwrap();
    c.current_dir(dir).env("XDG_CACHE_HOME", dir.join("cache"));
    c
}

fn ok(c: &mut Command) -> String {
    let out = c.output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "failed: {text}");
    text
}

/// The small scene with the region of interest over the whole path, so
/// that 1 mm of travel has drag statistics.
const STUDY: &str = r#"{
  "name": "study",
  "scene": {"base": "small", "roi_half_width_mm": 40},
  "travel_mm": 1,
  "numerics": {"checkpoint_steps": 100000},
  "sweep": {"velocities_mm_s": [2.7], "seeds": [1, 2],
            "alternatives": {"dt 1e-5 s": {"numerics": {"dt": 1e-5}},
                             "hooke": {"numerics": {"law": "hooke"}}}}
}"#;

const AUTO: &str = r#"{
  "name": "auto",
  "scene": {"base": "small", "roi_half_width_mm": 40},
  "travel_mm": 1,
  "numerics": {"auto": {"tolerance": TOL}, "checkpoint_steps": 100000},
  "sweep": {"velocities_mm_s": [2.7], "seeds": [1]}
}"#;

#[test]
fn an_accuracy_campaign_reports_its_points_and_chart_and_auto_reads_it_back() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("study.json"), STUDY).unwrap();
    ok(grainsweep(d).args(["run", "--jobs", "2", "--db", "db.sqlite", "study.json"]));
    ok(grainsweep(d).args([
        "report",
        "--db",
        "db.sqlite",
        "--campaign",
        "study",
        "--out",
        "out",
    ]));
    for f in ["accuracy.svg", "accuracy.csv", "study.json", "report.md"] {
        assert!(d.join("out").join(f).is_file(), "{f} missing");
    }
    let study: Study =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/study.json")).unwrap()).unwrap();
    assert_eq!(study.reference.seeds, 2);
    assert_eq!(study.reference.numerics.dt, 3.2e-6);
    assert_eq!(study.points.len(), 2);
    for p in &study.points {
        assert_eq!(p.seeds, 2, "{}", p.name);
        let e = p.errors.drag.unwrap();
        assert!(e.relative.is_finite() && e.noise.is_some());
        assert!(p.cost.unwrap().particle_steps > 0.0);
    }
    let coarse = study.points.iter().find(|p| p.name == "dt 1e-5 s").unwrap();
    let fine = study.reference.cost.unwrap().particle_steps;
    assert!(
        coarse.cost.unwrap().particle_steps < fine / 2.0,
        "a 3× longer step integrates fewer particle-steps"
    );
    let md = std::fs::read_to_string(d.join("out/report.md")).unwrap();
    assert!(md.contains("## Speed against accuracy") && md.contains("accuracy.svg"));

    // auto in the same database chooses from the stored study: with a
    // tolerance of 1000 % every alternative passes, and the cheapest wins.
    std::fs::write(d.join("auto.json"), AUTO.replace("TOL", "10")).unwrap();
    let check = ok(grainsweep(d).args(["check", "--db", "db.sqlite", "auto.json"]));
    assert!(check.contains("study (stored)"), "{check}");
    assert!(check.contains("cost with auto"), "{check}");
    ok(grainsweep(d).args(["run", "--db", "db.sqlite", "auto.json"]));
    let c = Connection::open(d.join("db.sqlite")).unwrap();
    let (config, choice): (String, String) = c
        .query_row(
            "SELECT j.config_json, j.numerics_choice FROM jobs j
             JOIN campaign_jobs cj ON cj.job_id = j.id JOIN campaigns c ON c.id = cj.campaign_id
             WHERE c.name = 'auto'",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    let config: SimConfig = serde_json::from_str(&config).unwrap();
    let choice: AutoChoice = serde_json::from_str(&choice).unwrap();
    // The longer step integrates fewer particle-steps (asserted above); the
    // law costs about what the reference does.
    assert_eq!(choice.chosen, "dt 1e-5 s");
    assert_eq!(config.numerics.dt, 1e-5);
    assert_eq!(config.numerics.law, study.reference.numerics.law);
    assert_eq!(choice.study, "study (stored)");
}

#[test]
fn auto_records_its_choice_from_the_shipped_studies() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A tolerance no measurement meets: the reference numerics, and why.
    std::fs::write(d.join("auto.json"), AUTO.replace("TOL", "1e-9")).unwrap();
    let check = ok(grainsweep(d).args(["check", "--db", "none.sqlite", "auto.json"]));
    assert!(check.contains("(shipped)"), "{check}");
    assert!(check.contains("the reference numerics"), "{check}");
    assert!(
        !d.join("none.sqlite").exists(),
        "check never creates a database"
    );
    let spec = parse(&AUTO.replace("TOL", "1e-9"), "auto.json").unwrap();
    let jobs = grainsweep::campaign::expand::expand(&spec);
    let c = jobs[0].numerics_choice.as_ref().unwrap();
    assert_eq!(c.chosen, "reference");
    let studies = shipped();
    let hold = studies
        .iter()
        .find(|(s, _)| s.reading().name() == "hold")
        .unwrap();
    assert_eq!(jobs[0].config.numerics.dt, hold.0.reference.numerics.dt);
    assert_eq!(c.rejected.len(), hold.0.points.len(), "{:?}", c.rejected);
    // Both readings are covered by the shipped studies.
    let reset = AUTO.replace("TOL", "0.05").replace(
        "\"travel_mm\"",
        "\"model\": {\"static_friction\": \"reset\"}, \"travel_mm\"",
    );
    let spec = parse(&reset, "reset.json").unwrap();
    let jobs = grainsweep::campaign::expand::expand(&spec);
    assert_eq!(
        jobs[0].numerics_choice.as_ref().unwrap().reading.name(),
        "reset"
    );
}

#[test]
fn an_auto_spec_says_what_is_wrong_with_it() {
    let bad = |numerics: &str, sweep: &str| {
        let text = format!(
            r#"{{"name": "a", "scene": "small", "numerics": {numerics},
                "sweep": {{"velocities_mm_s": [1], "seeds": [1]{sweep}}}}}"#
        );
        parse(&text, "a.json").unwrap_err().problems.join("\n")
    };
    let e = bad(r#""auto""#, "");
    assert!(e.contains("needs a tolerance"), "{e}");
    let e = bad(r#"{"auto": {}}"#, "");
    assert!(e.contains("numerics.auto.tolerance: missing"), "{e}");
    let e = bad(r#"{"auto": {"tolerance": -1}}"#, "");
    assert!(
        e.contains("numerics.auto.tolerance: -1 must be positive"),
        "{e}"
    );
    let e = bad(r#"{"auto": {"tolerance": 0.02}, "dt": 1e-5}"#, "");
    assert!(e.contains("numerics.dt: auto chooses it"), "{e}");
    let e = bad(
        r#"{"auto": {"tolerance": 0.02}}"#,
        r#", "dt": [1e-5, 2e-5]"#,
    );
    assert!(e.contains("sweeps neither"), "{e}");
    let e = bad(r#"{"auto": {"tolerance": 0.02}}"#, r#", "laws": ["hooke"]"#);
    assert!(
        e.contains("sweeps neither"),
        "a law swept alone is not chosen: {e}"
    );
    let e = bad(
        r#"{"auto": {"tolerance": 0.02}}"#,
        r#", "variants": {"plate_torque": ["on"]}"#,
    );
    assert!(e.contains("no accuracy study holds for this model"), "{e}");
    let e = bad(
        "{}",
        r#", "alternatives": {"reference": {"numerics": {"dt": 1e-5}}}"#,
    );
    assert!(e.contains("'reference' names the base"), "{e}");
    let two = r#"{"name": "a", "scene": "small", "sweep": {"velocities_mm_s": [1, 2], "seeds": [1],
                  "alternatives": {"coarse": {"numerics": {"dt": 1e-5}}}}}"#;
    let e = parse(two, "a.json").unwrap_err().problems.join("\n");
    assert!(e.contains("one velocity"), "{e}");
}

#[test]
fn a_stored_stability_map_is_drawn_by_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("study.json"), STUDY).unwrap();
    ok(grainsweep(d).args(["run", "--db", "db.sqlite", "study.json"]));
    let args = [
        "stability",
        "--db",
        "db.sqlite",
        "--law",
        "hooke",
        "--e",
        "0.5",
        "--mu",
        "0.4",
        "--steps",
        "300",
        "--halvings",
        "2",
    ];
    ok(grainsweep(d).args(args));
    let again = ok(grainsweep(d).args(args));
    assert!(again.contains("stored 1 point(s)"), "{again}");
    let c = Connection::open(d.join("db.sqlite")).unwrap();
    let n: i64 = c
        .query_row("SELECT COUNT(*) FROM stability_map", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 1, "a point measured again replaces the old one");
    drop(c);
    ok(grainsweep(d).args(["report", "--db", "db.sqlite", "--out", "out"]));
    assert!(d.join("out/stability.svg").is_file());
    let csv = std::fs::read_to_string(d.join("out/stability.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    assert!(
        csv.lines().nth(1).unwrap().starts_with("hooke,0.5,0.4"),
        "{csv}"
    );
}
