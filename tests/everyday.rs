//! Everyday use through the real binary: commands that read never write,
//! clear messages for unusable databases, the migration of an older store,
//! the documented columns, exit codes, one CSV table, `sim --job`, --version.

use assert_cmd::cargo::CommandCargoExt;
use grainsweep::store::{Store, MIGRATIONS};
use rusqlite::Connection;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn grainsweep(args: &[&str]) -> Output {
    Command::cargo_bin("grainsweep")
        .unwrap()
        .args(args)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A campaign of one tiny job (a 60 mm cell, 2 mm of travel): about a second.
const ONE_JOB: &str = r#"{
  "name": "one",
  "scene": {"box_side_mm": 60},
  "travel_mm": 2,
  "numerics": {"sample_interval_mm": 0.25},
  "sweep": {"velocities_mm_s": [20], "seeds": [1]}
}"#;

fn run_spec(dir: &Path, text_: &str) -> (PathBuf, Output) {
    let spec = dir.join("spec.json");
    std::fs::write(&spec, text_).unwrap();
    let db = dir.join("db.sqlite");
    let out = grainsweep(&["run", s(&spec), "--db", s(&db), "--jobs", "1"]);
    (db, out)
}

/// Files of a directory, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

#[test]
fn reading_commands_leave_foreign_and_empty_files_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.json");
    std::fs::write(&spec, ONE_JOB).unwrap();
    let foreign = dir.path().join("foreign.sqlite");
    Connection::open(&foreign)
        .unwrap()
        .execute_batch("CREATE TABLE birds (name TEXT); INSERT INTO birds VALUES ('wren');")
        .unwrap();
    let empty = dir.path().join("empty.sqlite");
    std::fs::write(&empty, b"").unwrap();
    let text_file = dir.path().join("notes.sqlite");
    std::fs::write(
        &text_file,
        b"not a database at all, just some words\n".repeat(50),
    )
    .unwrap();
    let files = listing(dir.path());
    for (db, needle) in [
        (&foreign, "is not a grainsweep database"),
        (&empty, "is empty"),
        (&text_file, "is not a grainsweep database"),
    ] {
        let before = std::fs::read(db).unwrap();
        for args in [
            vec!["status", "--db", s(db)],
            vec!["report", "--db", s(db)],
            vec!["sim", "--job", "0123456789abcdef", "--db", s(db)],
        ] {
            let out = grainsweep(&args);
            assert_eq!(
                out.status.code(),
                Some(2),
                "{args:?}: {}",
                text(&out.stderr)
            );
            assert!(
                text(&out.stderr).contains(needle),
                "{args:?}: {}",
                text(&out.stderr)
            );
        }
        // `run` refuses another program's database before writing anything.
        if db != &empty {
            let out = grainsweep(&["run", s(&spec), "--db", s(db)]);
            assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
            assert!(text(&out.stderr).contains(needle), "{}", text(&out.stderr));
        }
        // `check` only reads the database for its throughput: it still checks the spec.
        let out = grainsweep(&["check", s(&spec), "--db", s(db)]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        assert!(text(&out.stderr).contains(needle), "{}", text(&out.stderr));
        assert_eq!(
            std::fs::read(db).unwrap(),
            before,
            "{} changed",
            db.display()
        );
    }
    assert_eq!(listing(dir.path()), files, "no file was created");
    let version: i64 = Connection::open(&foreign)
        .unwrap()
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap();
    assert_eq!(version, 0);
}

#[test]
fn reading_commands_leave_a_grainsweep_database_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let (db, out) = run_spec(dir.path(), ONE_JOB);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let files = listing(dir.path());
    let before = std::fs::read(&db).unwrap();
    let spec = dir.path().join("spec.json");
    for args in [
        vec!["status", "--db", s(&db)],
        vec!["check", s(&spec), "--db", s(&db)],
        vec!["report", "--db", s(&db)],
    ] {
        let out = grainsweep(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    }
    assert_eq!(std::fs::read(&db).unwrap(), before);
    assert_eq!(listing(dir.path()), files);
}

#[test]
fn a_db_in_a_missing_directory_gives_one_message_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.json");
    std::fs::write(&spec, ONE_JOB).unwrap();
    let missing = dir.path().join("nowhere");
    let db = missing.join("db.sqlite");
    for args in [
        vec!["run", s(&spec), "--db", s(&db)],
        vec!["status", "--db", s(&db)],
        vec!["check", s(&spec), "--db", s(&db)],
        vec!["report", "--db", s(&db)],
    ] {
        let out = grainsweep(&args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(&format!(
                "the directory {} does not exist",
                missing.display()
            )),
            "{args:?}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "one message: {err}");
        assert!(!err.contains("unable to open"), "{err}");
    }
    assert!(!missing.exists());
}

/// A pid that is certainly not running: a child that has exited and been reaped.
fn dead_pid() -> u32 {
    let mut child = Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

#[test]
fn status_tells_a_dead_owner_on_this_host() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db.sqlite");
    let spec = grainsweep::campaign::spec::parse(ONE_JOB, "spec.json").unwrap();
    let jobs = grainsweep::campaign::expand::expand(&spec);
    let rows: Vec<_> = jobs.iter().map(|j| j.row()).collect();
    let members: Vec<_> = jobs.iter().flat_map(|j| j.roles.iter().cloned()).collect();
    let mut store = Store::open(&db).unwrap();
    let reg = store
        .register_campaign(&spec.name, &spec.canonical_json(), &rows, &members)
        .unwrap();
    let host = grainsweep::campaign::runner::host_name();
    let dead = format!("{host}:{}:1", dead_pid());
    let job = store
        .claim_job(reg.campaign_id, &dead, 600.0, &|_| false)
        .unwrap()
        .unwrap();
    drop(store);
    let out = grainsweep(&["status", "--db", s(&db)]);
    let shown = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        shown.contains(&job.id) && shown.contains("owner gone") && shown.contains("will resume"),
        "{shown}"
    );
    // A live owner on this host (this test process) holds its lease.
    let live = format!("{host}:{}:1", std::process::id());
    Connection::open(&db)
        .unwrap()
        .execute("UPDATE jobs SET lease_owner = ?1", [&live])
        .unwrap();
    let shown = text(&grainsweep(&["status", "--db", s(&db)]).stdout);
    assert!(
        shown.contains("lease held by") && !shown.contains("owner gone"),
        "{shown}"
    );
}

#[test]
fn a_version_1_database_migrates_to_the_current_schema() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("v1.sqlite");
    let c = Connection::open(&db).unwrap();
    c.execute_batch(MIGRATIONS[0].1).unwrap();
    c.execute_batch(
        "PRAGMA user_version = 1;
         INSERT INTO campaigns VALUES (1, 'old', '{}', 't', 't');
         INSERT INTO jobs (id, model_version, config_json, scene, grains, v0, travel, seed, dt, law,
             mu_gg, mu_gi, mu_gw, e_gg, e_gi, e_gw, mu_base_dyn_g, mu_base_stat_g, mu_base_dyn_i, v_threshold,
             total_steps, state, created_at)
         VALUES ('a', 'm', '{}', 's', 10, 0.001, 0.002, 1, 1e-6, 'cylinder', 1, 1, 1, 0.5, 0.5, 0.5, 0.4, 0.7, 0.7, 5e-4, 9, 'done', 't'),
                ('b', 'm', '{}', 's', 10, 0.001, 0.002, 1, 1e-6, 'cylinder', 1, 2, 1, 0.5, 0.5, 0.5, 0.4, 0.7, 0.7, 5e-4, 9, 'done', 't');
         INSERT INTO campaign_jobs VALUES (1, 'a', 'base', '', NULL, ''), (1, 'b', 'one_at_a_time', 'mu_gi', 2.0, '');
         INSERT INTO results (job_id, drag_mean, samples, series_samples, steps, dt_critical, dt_over_critical,
             dt_rayleigh, neighbor_rebuilds, wall_seconds, summary_json)
         VALUES ('a', 0.1, 77, 3, 9, 1e-5, 0.1, 1e-4, 1, 1.0, '{}'), ('b', 0.15, 78, 3, 9, 1e-5, 0.1, 1e-4, 1, 1.0, '{}');",
    )
    .unwrap();
    drop(c);
    // Commands that read work on it as it is, or say how to upgrade it.
    let out = grainsweep(&["status", "--db", s(&db)]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = grainsweep(&["report", "--db", s(&db)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("older than this grainsweep's"),
        "{}",
        text(&out.stderr)
    );
    let store = Store::open(&db).unwrap();
    assert_eq!(store.schema_version().unwrap(), MIGRATIONS.len() as i64);
    let c = store.connection();
    let members: Vec<(String, Option<String>, Option<f64>)> = c
        .prepare("SELECT role, coefficient, level FROM campaign_jobs ORDER BY job_id")
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(
        members,
        [
            ("base".to_string(), None, None),
            (
                "one_at_a_time".to_string(),
                Some("mu_gi".to_string()),
                Some(2.0)
            )
        ]
    );
    let steps: Vec<i64> = c
        .prepare("SELECT roi_steps FROM job_results ORDER BY job_id")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(steps, [77, 78]);
    let change: f64 = c
        .query_row("SELECT relative_change FROM oat_effects", [], |r| r.get(0))
        .unwrap();
    assert!((change - 0.5).abs() < 1e-12, "{change}");
    // A membership is still unique with its NULL coefficient.
    let again = c
        .execute(
            "INSERT OR IGNORE INTO campaign_jobs (campaign_id, job_id, role) VALUES (1, 'a', 'base')",
            [],
        )
        .unwrap();
    assert_eq!(again, 0);
}

#[test]
fn every_column_of_every_table_and_view_is_documented() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("db.sqlite")).unwrap();
    let c = store.connection();
    let relations: Vec<String> = c
        .prepare(
            "SELECT name FROM sqlite_master WHERE type IN ('table', 'view') AND name NOT LIKE 'sqlite_%' ORDER BY name",
        )
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(relations.len() >= 10, "{relations:?}");
    let mut documented = 0;
    for rel in &relations {
        let columns: Vec<String> = c
            .prepare(&format!("SELECT name FROM pragma_table_info('{rel}')"))
            .unwrap()
            .query_map([], |r| r.get(0))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        for col in columns {
            let meaning: Option<String> = c
                .query_row(
                    "SELECT meaning FROM columns WHERE relation = ?1 AND name = ?2",
                    [rel, &col],
                    |r| r.get(0),
                )
                .ok();
            assert!(
                meaning.is_some_and(|m| !m.is_empty()),
                "{rel}.{col} is not in the columns table"
            );
            documented += 1;
        }
    }
    let rows: i64 = c
        .query_row("SELECT COUNT(*) FROM columns", [], |r| r.get(0))
        .unwrap();
    assert_eq!(
        rows, documented,
        "the columns table lists no column that does not exist"
    );
}

#[test]
fn a_run_with_unstable_jobs_exits_3_with_the_count() {
    let dir = tempfile::tempdir().unwrap();
    let spec = ONE_JOB.replace(
        r#""numerics": {"sample_interval_mm": 0.25}"#,
        r#""numerics": {"sample_interval_mm": 0.25, "dt": 3e-4}"#,
    );
    let (db, out) = run_spec(dir.path(), &spec);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("1 job(s) ended unstable"), "{err}");
    // Reset puts it back to pending; running again ends unstable again.
    let out = grainsweep(&["reset-failed", "--db", s(&db)]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("1 job(s)"),
        "{}",
        text(&out.stdout)
    );
    let state: String = Connection::open(&db)
        .unwrap()
        .query_row("SELECT state FROM jobs", [], |r| r.get(0))
        .unwrap();
    assert_eq!(state, "pending");
}

#[test]
fn sim_resume_takes_an_interrupted_job_on_from_its_checkpoint_and_only_reads() {
    let finished = tempfile::tempdir().unwrap();
    let (finished_db, out) = run_spec(finished.path(), ONE_JOB);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let stored: String = Connection::open(&finished_db)
        .unwrap()
        .query_row("SELECT summary_json FROM results", [], |r| r.get(0))
        .unwrap();
    let stored: serde_json::Value = serde_json::from_str(&stored).unwrap();

    // The same job, interrupted (its own SIGINT at step 12000 of 31250).
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.json");
    std::fs::write(&spec, ONE_JOB).unwrap();
    let db = dir.path().join("db.sqlite");
    let out = Command::cargo_bin("grainsweep")
        .unwrap()
        .args(["run", s(&spec), "--db", s(&db), "--jobs", "1"])
        .env("GRAINSWEEP_FAULT", "interrupt-at-step:12000")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(130), "{}", text(&out.stderr));
    let (id, step): (String, u64) = Connection::open(&db)
        .unwrap()
        .query_row(
            "SELECT job_id, MAX(step) FROM checkpoints GROUP BY job_id",
            [],
            |r| Ok((r.get(0)?, r.get::<_, i64>(1)? as u64)),
        )
        .unwrap();
    assert!((12000..31250).contains(&step), "checkpoint at step {step}");
    let before = std::fs::read(&db).unwrap();
    // `sim --resume --json` of the interrupted job with the options `extra`.
    let summary = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["sim", "--job", &id, "--db", s(&db), "--resume", "--json"];
        args.extend_from_slice(extra);
        let out = grainsweep(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        assert!(
            text(&out.stderr).contains(&format!("from its checkpoint at step {step}")),
            "{}",
            text(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };

    // To the end: the results of the run that was never interrupted.
    let resumed = summary(&[]);
    assert_same_results(&resumed, &stored);
    // --steps: that many steps on from the checkpoint, then the summary.
    let part = summary(&["--steps", "100"]);
    assert_eq!(part["steps"], step + 100);
    // The share awake over the run's own steps, against the shares from
    // the first step: what steps 2 to 100 integrated, two ways.
    let first = summary(&["--steps", "1"]);
    let share = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    let own = share(&part, "awake_fraction_timed") * 100.0 - share(&first, "awake_fraction_timed");
    let from_start = share(&part, "awake_fraction") * (step + 100) as f64
        - share(&first, "awake_fraction") * (step + 1) as f64;
    assert!(
        (own - from_start).abs() < 1e-6 * from_start.abs().max(1.0),
        "{own} against {from_start}"
    );
    assert!(share(&part, "awake_fraction_timed") != share(&part, "awake_fraction"));
    // Other crowding limits (sleep whenever possible, never wake everyone)
    // change who is awake on the way, and no result.
    let sleepy = summary(&["--wake-all-above", "1", "--sleep-below", "1"]);
    let awake = |v: &serde_json::Value| v["awake_fraction"].as_f64().unwrap();
    assert!(
        awake(&sleepy) < awake(&resumed),
        "awake {} against {}",
        awake(&sleepy),
        awake(&resumed)
    );
    let without_awake = |v: &serde_json::Value| {
        let mut v = v.clone();
        v.as_object_mut().unwrap().remove("awake_fraction").unwrap();
        v
    };
    assert_same_results(&without_awake(&sleepy), &without_awake(&stored));
    assert_eq!(
        std::fs::read(&db).unwrap(),
        before,
        "sim --resume only reads"
    );

    // A finished job keeps no checkpoint.
    let out = grainsweep(&["sim", "--job", &id, "--db", s(&finished_db), "--resume"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("no usable checkpoint"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn a_finished_run_exits_0_and_sim_job_reruns_it_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let (db, out) = run_spec(dir.path(), ONE_JOB);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let c = Connection::open(&db).unwrap();
    let (id, summary): (String, String) = c
        .query_row("SELECT job_id, summary_json FROM results", [], |r| {
            Ok((r.get(0)?, r.get(1)?))
        })
        .unwrap();
    drop(c);
    let before = std::fs::read(&db).unwrap();
    let out = grainsweep(&["sim", "--job", &id, "--db", s(&db), "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rerun: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let stored: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert_same_results(&rerun, &stored);
    assert_eq!(std::fs::read(&db).unwrap(), before, "sim --job only reads");
    let out = grainsweep(&["sim", "--job", "nope", "--db", s(&db)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("no job 'nope'"),
        "{}",
        text(&out.stderr)
    );

    // CSV on stdout: one table, chosen by name.
    let out = grainsweep(&["report", "--db", s(&db), "--format", "csv"]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(
        err.contains("--table") && err.contains("force_velocity"),
        "{err}"
    );
    let out = grainsweep(&[
        "report",
        "--db",
        s(&db),
        "--format",
        "csv",
        "--table",
        "force_velocity",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut reader = csv::Reader::from_reader(out.stdout.as_slice());
    let header = reader.headers().unwrap().clone();
    assert!(header.iter().any(|h| h == "drag_mean [N]"), "{header:?}");
    assert_eq!(reader.records().count(), 1, "one velocity");
    let out = grainsweep(&[
        "report",
        "--db",
        s(&db),
        "--format",
        "csv",
        "--table",
        "nope",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("no table 'nope'"));

    // Time series against the intruder's position.
    let out_dir = dir.path().join("out");
    let out = grainsweep(&[
        "report",
        "--db",
        s(&db),
        "--out",
        s(&out_dir),
        "--series-x",
        "position",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let svg = std::fs::read_to_string(out_dir.join(format!("series_{id}.svg"))).unwrap();
    assert!(
        svg.contains("intruder position x [mm]"),
        "the position axis"
    );
    assert!(!svg.contains("time t [s]"));

    // Forgetting the campaign leaves its jobs and results, but not the campaign.
    let out = grainsweep(&["forget", "one", "--db", s(&db)]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let c = Connection::open(&db).unwrap();
    let n: (i64, i64, i64) = c
        .query_row(
            "SELECT (SELECT COUNT(*) FROM campaigns), (SELECT COUNT(*) FROM campaign_jobs), (SELECT COUNT(*) FROM results)",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .unwrap();
    assert_eq!(n, (0, 0, 1));
    let out = grainsweep(&["forget", "one", "--db", s(&db)]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn without_a_terminal_a_run_prints_timestamped_progress_and_labelled_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.json");
    std::fs::write(
        &spec,
        ONE_JOB.replace(
            r#""seeds": [1]"#,
            r#""seeds": [1], "one_at_a_time": {"mu_gi": [1.2]}"#,
        ),
    )
    .unwrap();
    let db = dir.path().join("db.sqlite");
    // stderr is a pipe here, not a terminal; 0 s: a line at every look.
    let out = grainsweep(&[
        "run",
        s(&spec),
        "--db",
        s(&db),
        "--jobs",
        "1",
        "--progress-seconds",
        "0",
    ]);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    let progress: Vec<&str> = err
        .lines()
        .filter(|l| l.contains(" campaign 'one': "))
        .collect();
    assert!(progress.len() >= 2, "{err}");
    for l in &progress {
        let (time, rest) = l.split_once(' ').unwrap();
        let b = time.as_bytes();
        assert!(
            time.len() == 20 && b[4] == b'-' && b[10] == b'T' && b[19] == b'Z',
            "a UTC timestamp first: {l}"
        );
        assert!(
            rest.contains("/2 jobs finished") && rest.contains("particle-steps left"),
            "{l}"
        );
    }
    assert!(
        progress
            .iter()
            .any(|l| l.contains("ETA ") && !l.contains("not yet")),
        "{err}"
    );
    for label in [
        "(base, V0 = 20 mm/s, seed 1) done in ",
        "(mu_gi = 1.2, V0 = 20 mm/s, seed 1) done in ",
    ] {
        assert!(
            err.lines()
                .any(|l| l.starts_with("job ") && l.contains(label)),
            "{label}: {err}"
        );
    }
}

#[test]
fn version_names_the_model_and_the_commit() {
    let out = grainsweep(&["--version"]);
    let v = text(&out.stdout);
    assert!(out.status.success());
    assert!(v.contains(grainsweep::engine::MODEL_VERSION), "{v}");
    assert!(v.contains("commit "), "{v}");
    // --help points to the model description, which the repository holds.
    let help = text(&grainsweep(&["--help"]).stdout);
    assert!(help.contains("docs/model.md"), "{help}");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/model.md");
    assert!(std::fs::read_to_string(model)
        .unwrap()
        .contains("## Contact law"));
}

/// Every field of a stored job summary (more than 20) is the same in `got`,
/// except those that time the run.
fn assert_same_results(got: &serde_json::Value, stored: &serde_json::Value) {
    // What this process took and timed, not results.
    let clock = |k: &str| {
        k == "wall_seconds"
            || k.ends_with("_per_second")
            || k == "stage_seconds"
            || k == "awake_fraction_timed"
    };
    let keys: Vec<&String> = stored.as_object().unwrap().keys().collect();
    assert!(keys.len() > 20);
    for k in keys {
        if !clock(k) {
            assert_eq!(got[k], stored[k], "{k}");
        }
    }
}
