//! Campaigns through the real binary on real SQLite files: resume after
//! SIGKILL at any moment, concurrent runs, damaged checkpoints, bad specs,
//! migrations.

use assert_cmd::cargo::CommandCargoExt;
use rusqlite::Connection;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// A small campaign: 8 jobs of about a second each (39 063 or 78 125
/// steps), a checkpoint every 8000 steps.
const SPEC: &str = r#"{
  "name": "kill-test",
  "scene": "small",
  "travel_mm": 5,
  "numerics": {"checkpoint_steps": 8000},
  "sweep": {"velocities_mm_s": [20, 40], "seeds": [1, 2], "one_at_a_time": {"mu_gi": [1.2]}}
}"#;

fn write_spec(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("spec.json");
    std::fs::write(&path, text).unwrap();
    path
}

fn run_cmd(dir: &Path, spec: &Path, jobs: usize) -> Command {
    let mut c = Command::cargo_bin("grainsweep").unwrap();
    c.current_dir(dir)
        .args(["run", "--jobs", &jobs.to_string(), "--db"])
        .arg(dir.join("db.sqlite"))
        .arg(spec)
        // The end-of-run report goes to stdout; these tests read stderr.
        .stdout(Stdio::null());
    c
}

fn run_to_end(dir: &Path, spec: &Path) -> String {
    let out = run_cmd(dir, spec, 2).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "run failed: {stderr}");
    stderr
}

/// Every result figure but the wall-clock ones, and every sample, as text
/// in which equal strings mean equal bits.
pub(crate) fn fingerprint(db: &Path) -> Vec<String> {
    let c = Connection::open(db).unwrap();
    let mut rows = Vec::new();
    let mut st = c
        .prepare(
            "SELECT job_id, drag_mean, drag_std, drag_min, drag_max, lift_mean, pull_mean, z_mean, rho_mean,
                    nonrattlers_mean, rattlers_mean, roi_z_mean, roi_rho_mean, held_fraction_mean,
                    roi_steps, series_samples, steps, neighbor_rebuilds FROM results ORDER BY job_id",
        )
        .unwrap();
    let n = st.column_count();
    let mut q = st.query([]).unwrap();
    while let Some(r) = q.next().unwrap() {
        let cols: Vec<String> = (0..n)
            .map(|k| format!("{:?}", r.get_ref(k).unwrap()))
            .collect();
        rows.push(cols.join(" "));
    }
    let mut st = c
        .prepare("SELECT * FROM samples ORDER BY job_id, idx")
        .unwrap();
    let n = st.column_count();
    let mut q = st.query([]).unwrap();
    while let Some(r) = q.next().unwrap() {
        let cols: Vec<String> = (0..n)
            .map(|k| format!("{:?}", r.get_ref(k).unwrap()))
            .collect();
        rows.push(cols.join(" "));
    }
    rows
}

fn job_states(db: &Path) -> Vec<(String, String, i64)> {
    let c = Connection::open(db).unwrap();
    let mut st = c
        .prepare("SELECT id, state, attempts FROM jobs ORDER BY id")
        .unwrap();
    st.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

/// Run the spec with the test-only fault `fault` (src/fault.rs) and check
/// that the process killed itself there with SIGKILL. One worker: which
/// job reaches the fault first then depends on the steps alone.
fn killed_by_fault(dir: &Path, spec: &Path, fault: &str) {
    let out = run_cmd(dir, spec, 1)
        .env("GRAINSWEEP_FAULT", fault)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.signal(),
        Some(9),
        "the run did not die of {fault}: {stderr}"
    );
    assert!(stderr.contains(&format!("fault: {fault}")), "{stderr}");
}

fn reference(spec_text: &str) -> (tempfile::TempDir, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let spec = write_spec(dir.path(), spec_text);
    run_to_end(dir.path(), &spec);
    let fp = fingerprint(&dir.path().join("db.sqlite"));
    (dir, fp)
}

#[test]
fn killed_runs_resume_to_the_uninterrupted_results() {
    let (_ref_dir, expected) = reference(SPEC);
    assert!(expected.len() > 8, "results and samples to compare");

    let dir = tempfile::tempdir().unwrap();
    let spec = write_spec(dir.path(), SPEC);
    let db = dir.path().join("db.sqlite");
    // Ctrl-C (the process's own SIGINT once a job reaches step 12000):
    // checkpoints, jobs marked interrupted, exit 130 with how to resume.
    let out = run_cmd(dir.path(), &spec, 2)
        .env("GRAINSWEEP_FAULT", "interrupt-at-step:12000")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("fault: interrupt-at-step:12000"),
        "{stderr}"
    );
    assert!(
        stderr.contains("run the same command to resume"),
        "{stderr}"
    );
    let states = job_states(&db);
    assert!(
        states.iter().all(|(_, s, _)| s != "running"),
        "no job is left running: {states:?}"
    );
    assert!(
        states.iter().any(|(_, s, _)| s == "interrupted"),
        "{states:?}"
    );
    // Each checkpoint carries the job's wall time so far, which the
    // finished job's wall time then includes.
    let carried: Vec<(String, f64)> = {
        let c = Connection::open(&db).unwrap();
        let mut st = c
            .prepare("SELECT job_id, MAX(wall_seconds) FROM checkpoints GROUP BY job_id")
            .unwrap();
        let rows = st
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .unwrap()
            .collect::<Result<Vec<_>, _>>()
            .unwrap();
        rows
    };
    assert!(
        !carried.is_empty() && carried.iter().all(|(_, w)| *w > 0.0),
        "{carried:?}"
    );
    // SIGKILL inside a checkpoint transaction, inside a result commit, then
    // between checkpoints at several steps of a job.
    killed_by_fault(dir.path(), &spec, "kill-in-checkpoint:3");
    killed_by_fault(dir.path(), &spec, "kill-in-commit:1");
    // Any job not yet at the step reaches it (the shortest has 39 063).
    for step in [30_500, 4_000, 20_500] {
        killed_by_fault(dir.path(), &spec, &format!("kill-at-step:{step}"));
    }
    let states = job_states(&db);
    assert!(
        states.iter().any(|(_, s, _)| s != "done"),
        "the kills left work to resume: {states:?}"
    );
    let stderr = run_to_end(dir.path(), &spec);
    assert!(stderr.contains("resuming from its checkpoint"), "{stderr}");
    assert_eq!(
        fingerprint(&db),
        expected,
        "resumed results differ from the uninterrupted run"
    );
    let states = job_states(&db);
    assert_eq!(states.len(), 8);
    assert!(states.iter().all(|(_, s, _)| s == "done"), "{states:?}");
    // A finished job's wall time is its last attempt's stage times plus
    // what its checkpoint carried, which is at least what it carried at the
    // interrupt.
    let c = Connection::open(&db).unwrap();
    for (job, before) in &carried {
        let (wall, summary): (f64, String) = c
            .query_row(
                "SELECT wall_seconds, summary_json FROM results WHERE job_id = ?1",
                [job],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .unwrap();
        let s: serde_json::Value = serde_json::from_str(&summary).unwrap();
        let last: f64 = ["predict", "neighbors", "forces", "kick", "observe"]
            .iter()
            .map(|k| s["stage_seconds"][k].as_f64().unwrap())
            .sum();
        assert!(
            wall - last >= *before * (1.0 - 1e-9),
            "job {job}: {wall} s in all, {last} s in its last attempt, {before} s carried at the interrupt"
        );
    }
    // Running the spec again adds nothing and runs nothing.
    let again = run_to_end(dir.path(), &spec);
    assert!(
        again.contains("0 new") && again.contains("0 job(s) done"),
        "{again}"
    );
    assert_eq!(fingerprint(&db), expected);
}

#[test]
fn two_concurrent_runs_do_every_job_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write_spec(dir.path(), SPEC);
    let a = run_cmd(dir.path(), &spec, 1)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let b = run_cmd(dir.path(), &spec, 1)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let (ea, eb) = (
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr),
    );
    assert!(a.status.success() && b.status.success(), "{ea}\n{eb}");
    let done = |e: &str| -> Vec<String> {
        e.lines()
            .filter(|l| l.starts_with("job ") && l.contains(" done in "))
            .map(|l| l.split(" done in ").next().unwrap().to_string())
            .collect()
    };
    let (da, db_) = (done(&ea), done(&eb));
    assert_eq!(da.len() + db_.len(), 8, "{ea}\n{eb}");
    // Both processes were alive together from start to end of one of them:
    // each doing some of the jobs shows that they shared the campaign.
    assert!(
        !da.is_empty() && !db_.is_empty(),
        "one run did every job: {ea}\n{eb}"
    );
    assert!(
        da.iter().all(|l| !db_.contains(l)),
        "a job ran in both processes"
    );
    let states = job_states(&dir.path().join("db.sqlite"));
    assert!(
        states.iter().all(|(_, s, n)| s == "done" && *n == 1),
        "{states:?}"
    );
}

#[test]
fn a_damaged_checkpoint_is_reported_and_skipped() {
    let (_ref_dir, expected) = reference(SPEC);
    let dir = tempfile::tempdir().unwrap();
    let spec = write_spec(dir.path(), SPEC);
    let db = dir.path().join("db.sqlite");
    killed_by_fault(dir.path(), &spec, "kill-in-checkpoint:4");
    let c = Connection::open(&db).unwrap();
    let newest: Vec<(String, i64, Vec<u8>)> = c
        .prepare(
            "SELECT job_id, step, state FROM checkpoints c WHERE step = (SELECT MAX(step) FROM checkpoints WHERE job_id = c.job_id)",
        )
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(!newest.is_empty(), "the run left checkpoints");
    for (job, step, mut state) in newest {
        let k = state.len() / 3;
        state[k] ^= 0x5a;
        c.execute(
            "UPDATE checkpoints SET state = ?3 WHERE job_id = ?1 AND step = ?2",
            rusqlite::params![job, step, state],
        )
        .unwrap();
    }
    drop(c);
    let stderr = run_to_end(dir.path(), &spec);
    assert!(
        stderr.contains("is unusable (checkpoint: checksum mismatch"),
        "{stderr}"
    );
    assert_eq!(fingerprint(&db), expected);
}

#[test]
fn bad_specs_exit_2_and_leave_the_database_alone() {
    let dir = tempfile::tempdir().unwrap();
    let good = write_spec(dir.path(), SPEC);
    let db = dir.path().join("db.sqlite");
    run_to_end(dir.path(), &good);
    let before = std::fs::read(&db).unwrap();
    let cases = [
        ("{\"name\": \"x\",", "line 1, column 13"),
        (
            r#"{"name": "x", "scene": "small", "sweep": {"velocities_mm_s": [1], "seeds": [1]}, "extra": 1}"#,
            "extra: unknown field",
        ),
        (
            r#"{"name": "x", "scene": "small", "sweep": {"velocities_mm_s": "fast", "seeds": [1]}}"#,
            "sweep.velocities_mm_s: expected a list",
        ),
        (
            r#"{"name": "x", "scene": "small", "sweep": {"velocities_mm_s": [1], "seeds": [1], "one_at_a_time": {"e_gi": [0.5, 0.9, 1.05]}}}"#,
            "sweep.one_at_a_time.e_gi[2]: 1.05 is not a restitution coefficient (0 < e <= 1",
        ),
        (
            r#"{"name": "x", "scene": "small", "sweep": {"velocities_mm_s": [], "seeds": [1]}}"#,
            "sweep.velocities_mm_s: the list is empty",
        ),
        (
            r#"{"name": "x", "scene": "small", "travel_mm": 500, "sweep": {"velocities_mm_s": [1], "seeds": [1]}}"#,
            "travel_mm: 500 mm is beyond",
        ),
    ];
    for (text, needle) in cases {
        let spec = dir.path().join("bad.json");
        std::fs::write(&spec, text).unwrap();
        for sub in ["run", "check"] {
            let mut c = Command::cargo_bin("grainsweep").unwrap();
            c.args([sub, "--db"]).arg(&db).arg(&spec);
            let out = c.output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{sub} {text}: {stderr}");
            assert!(
                stderr.contains(needle),
                "{sub}: missing «{needle}» in {stderr}"
            );
        }
    }
    assert_eq!(
        std::fs::read(&db).unwrap(),
        before,
        "the database is untouched"
    );
    // And with no database yet, none is created.
    let fresh = dir.path().join("fresh.sqlite");
    let spec = dir.path().join("bad.json");
    let out = Command::cargo_bin("grainsweep")
        .unwrap()
        .args(["run", "--db"])
        .arg(&fresh)
        .arg(&spec)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!fresh.exists());
}

#[test]
fn migrations_create_reopen_and_refuse_newer() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("m.sqlite");
    let store = grainsweep::store::Store::open(&db).unwrap();
    assert_eq!(
        store.schema_version().unwrap(),
        grainsweep::store::MIGRATIONS.len() as i64
    );
    for view in ["job_results", "drag_by_level", "oat_effects"] {
        let n: i64 = store
            .connection()
            .query_row(
                "SELECT COUNT(*) FROM sqlite_master WHERE type = 'view' AND name = ?1",
                [view],
                |r| r.get(0),
            )
            .unwrap();
        assert_eq!(n, 1, "{view}");
    }
    drop(store);
    let again = grainsweep::store::Store::open(&db).unwrap();
    assert_eq!(
        again.schema_version().unwrap(),
        grainsweep::store::MIGRATIONS.len() as i64
    );
    again
        .connection()
        .pragma_update(None, "user_version", 99)
        .unwrap();
    drop(again);
    let err = grainsweep::store::Store::open(&db).unwrap_err().to_string();
    assert!(
        err.contains("schema version 99, newer than this grainsweep"),
        "{err}"
    );
    let spec = write_spec(dir.path(), SPEC);
    let out = Command::cargo_bin("grainsweep")
        .unwrap()
        .args(["run", "--db"])
        .arg(&db)
        .arg(&spec)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("newer than this grainsweep"));
}

#[test]
fn every_shipped_spec_is_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let spec = grainsweep::campaign::spec::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(!grainsweep::campaign::expand::expand(&spec).is_empty());
            n += 1;
        }
    }
    assert!(n >= 3, "quick, paper and accuracy");
}
