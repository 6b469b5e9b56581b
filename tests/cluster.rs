//! Campaigns beyond one machine: shard partitions, shard runs, merging shard
//! databases, status across shards, and a SLURM job array on a real
//! single-node cluster (when `sbatch` is on PATH).

use crate::campaign::fingerprint;
use assert_cmd::cargo::CommandCargoExt;
use grainsweep::campaign::expand::{expand, Job};
use grainsweep::campaign::shard::{self, Shard};
use rusqlite::Connection;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

/// Six jobs of a second or less each (two speeds, so two costs; the
/// intruder enters the region of interest after 4 mm, so 5 mm give a drag),
/// a checkpoint every 8000 steps.
const SPEC: &str = r#"{
  "name": "array-test",
  "scene": "small",
  "travel_mm": 5,
  "numerics": {"checkpoint_steps": 8000},
  "sweep": {"velocities_mm_s": [20, 40], "seeds": [1, 2, 3]}
}"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn grainsweep(args: &[&str]) -> Command {
    let mut c = Command::cargo_bin("grainsweep").unwrap();
    c.args(args);
    c
}

fn output(mut c: Command) -> (Output, String, String) {
    let out = c.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    (out, stdout, stderr)
}

fn run_shard(spec: &Path, db: &Path, shard: &str) -> (Output, String) {
    let mut c = grainsweep(&["run", "--jobs", "2", "--shard", shard, "--db"]);
    c.arg(db).arg(spec);
    let (out, _, stderr) = output(c);
    (out, stderr)
}

/// The spec run once, unsharded, into `dir/single.sqlite`.
fn one_run(dir: &Path, spec: &Path) -> PathBuf {
    let single = dir.join("single.sqlite");
    let mut c = grainsweep(&["run", "--jobs", "2", "--db"]);
    c.arg(&single).arg(spec);
    let (out, _, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    single
}

/// The fingerprint of one unsharded run of [`SPEC`]: the reference every
/// sharded run must equal (computed once for all tests).
fn reference() -> Vec<String> {
    static REFERENCE: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    REFERENCE
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let spec = write(dir.path(), "spec.json", SPEC);
            fingerprint(&one_run(dir.path(), &spec))
        })
        .clone()
}

fn ids_in(db: &Path, sql: &str) -> Vec<String> {
    let c = Connection::open(db).unwrap();
    let mut st = c.prepare(sql).unwrap();
    st.query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

fn done_ids(db: &Path) -> Vec<String> {
    ids_in(db, "SELECT id FROM jobs WHERE state = 'done' ORDER BY id")
}

/// Every row of every table, as text (equal text, equal bits).
fn dump(db: &Path) -> Vec<String> {
    let c = Connection::open(db).unwrap();
    let tables = ids_in(
        db,
        "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%' ORDER BY name",
    );
    let mut rows = Vec::new();
    for t in tables {
        let mut st = c
            .prepare(&format!("SELECT * FROM {t} ORDER BY 1, 2"))
            .unwrap();
        let n = st.column_count();
        let mut q = st.query([]).unwrap();
        while let Some(r) = q.next().unwrap() {
            let cols: Vec<String> = (0..n)
                .map(|k| format!("{:?}", r.get_ref(k).unwrap()))
                .collect();
            rows.push(format!("{t}: {}", cols.join(" ")));
        }
    }
    rows
}

#[test]
fn shard_partitions_are_deterministic_complete_and_balanced() {
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/paper.json");
    let spec = grainsweep::campaign::spec::load(&paper).unwrap();
    let jobs = expand(&spec);
    let costs: Vec<u64> = jobs.iter().map(shard::job_cost).collect();
    let total: u64 = costs.iter().sum();
    let largest_job = *costs.iter().max().unwrap();
    for n in [1, 2, 3, 8, 25, jobs.len() + 3] {
        let assigned = shard::assign(&jobs, n);
        assert!(assigned.iter().all(|&s| s < n));
        // Deterministic, and independent of the order the jobs come in.
        assert_eq!(shard::assign(&jobs, n), assigned);
        let mut reversed: Vec<Job> = jobs.clone();
        reversed.reverse();
        let again = shard::assign(&reversed, n);
        for (k, job) in reversed.iter().enumerate() {
            let original = jobs.iter().position(|j| j.id == job.id).unwrap();
            assert_eq!(again[k], assigned[original], "{n} shards: job {}", job.id);
        }
        // Every job in exactly one shard.
        let mut seen: Vec<String> = (0..n)
            .flat_map(|i| {
                shard::select(jobs.clone(), Shard { index: i, count: n })
                    .into_iter()
                    .map(|j| j.id)
            })
            .collect();
        seen.sort();
        let mut all: Vec<String> = jobs.iter().map(|j| j.id.clone()).collect();
        all.sort();
        assert_eq!(seen, all, "{n} shards");
        // Balance: the greedy bound (the last job put on the fullest shard
        // went to the emptiest one), and never worse than dealing the jobs
        // round robin in the campaign's order.
        let loads = shard::loads(&jobs, n);
        let fullest = loads.iter().map(|l| l.1).max().unwrap();
        let bound = total as f64 / n as f64 + largest_job as f64 * (1.0 - 1.0 / n as f64);
        assert!(fullest as f64 <= bound, "{n} shards: {fullest} > {bound}");
        let mut round_robin = vec![0u64; n];
        for (k, c) in costs.iter().enumerate() {
            round_robin[k % n] += c;
        }
        let rr = *round_robin.iter().max().unwrap();
        assert!(
            fullest <= rr,
            "{n} shards: {fullest} against round robin {rr}"
        );
        if n == 8 {
            eprintln!(
                "paper campaign, 8 shards: fullest {:.3} of the mean (round robin {:.3})",
                fullest as f64 * 8.0 / total as f64,
                rr as f64 * 8.0 / total as f64
            );
            assert!(fullest < rr, "cost balancing beats dealing in order here");
        }
    }
}

#[test]
fn the_shard_flag_is_validated() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(dir.path(), "spec.json", SPEC);
    for (bad, needle) in [
        ("3/3", "below N = 3"),
        ("0/0", "0 shards"),
        ("two", "not I/N"),
    ] {
        let (out, stderr) = run_shard(&spec, &dir.path().join("x.sqlite"), bad);
        assert_eq!(out.status.code(), Some(2), "{bad}: {stderr}");
        assert!(
            stderr.contains("--shard") && stderr.contains(needle),
            "{bad}: {stderr}"
        );
    }
    assert!(!dir.path().join("x.sqlite").exists());
    let mut c = grainsweep(&["check", "--shards", "0"]);
    c.arg(&spec);
    let (out, _, stderr) = output(c);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let mut c = grainsweep(&["check", "--shards", "4"]);
    c.arg(&spec);
    let (out, stdout, _) = output(c);
    assert!(out.status.success());
    assert_eq!(stdout.matches("  shard ").count(), 4, "{stdout}");
    let out_dir = dir.path().join("never");
    for (flags, needle) in [
        (
            &["--shards", "0"][..],
            "'--shards <N>': 0 shards cannot hold any job",
        ),
        (&["--shards", "2", "--time", "1:00"][..], "--time: '1:00'"),
        (
            &["--shards", "2", "--time", "00:02:00"][..],
            "--signal-seconds: 180 s is not shorter than --time 00:02:00",
        ),
        (
            &["--shards", "2", "--cpus-per-task", "0"][..],
            "'--cpus-per-task <C>': 0 CPUs",
        ),
    ] {
        let mut c = grainsweep(&["slurm"]);
        c.args(flags).arg("--out").arg(&out_dir).arg(&spec);
        let (out, _, stderr) = output(c);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(needle), "{flags:?}: {stderr}");
    }
    assert!(!out_dir.exists(), "refused flags wrote nothing");
}

/// Shard runs, then merge: idempotent, equal to one run, refusals and
/// conflicts reported; status sums the shards.
#[test]
fn shards_merge_to_the_results_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spec = write(d, "spec.json", SPEC);
    let single = one_run(d, &spec);
    let expected = fingerprint(&single);
    let with_drag = ids_in(
        &single,
        "SELECT job_id FROM results WHERE drag_mean IS NOT NULL",
    );
    assert_eq!(with_drag.len(), 6, "every job measured a drag");

    let shards: Vec<PathBuf> = (0..2)
        .map(|i| d.join(format!("shard-{i}.sqlite")))
        .collect();
    for (i, db) in shards.iter().enumerate() {
        let (out, stderr) = run_shard(&spec, db, &format!("{i}/2"));
        assert!(out.status.success(), "{stderr}");
        assert!(stderr.contains(&format!("shard {i}/2")), "{stderr}");
    }
    let (a, b) = (done_ids(&shards[0]), done_ids(&shards[1]));
    assert!(!a.is_empty() && !b.is_empty());
    assert!(
        a.iter().all(|id| !b.contains(id)),
        "a job ran in both shards"
    );
    assert_eq!(a.len() + b.len(), 6);
    // The same shard again does nothing; another shard into it is refused.
    let (out, stderr) = run_shard(&spec, &shards[0], "0/2");
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("0 job(s) done"), "{stderr}");
    let attempts = ids_in(
        &shards[0],
        "SELECT DISTINCT CAST(attempts AS TEXT) FROM jobs",
    );
    assert_eq!(attempts.len(), 1, "every job ran once");
    let before = std::fs::read(&shards[0]).unwrap();
    for wrong in ["1/2", "0/3"] {
        let (out, stderr) = run_shard(&spec, &shards[0], wrong);
        assert_eq!(out.status.code(), Some(2), "{wrong}: {stderr}");
        assert!(stderr.contains("not in shard"), "{wrong}: {stderr}");
    }
    assert_eq!(std::fs::read(&shards[0]).unwrap(), before);

    // status sums the shards, by pattern or by repeated --db, and writes nothing.
    let pattern = d.join("shard-*.sqlite");
    let mut c = grainsweep(&["status", "--db"]);
    c.arg(&pattern);
    let (out, stdout, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stdout.contains("2 database(s)")
            && stdout.contains(
                "campaign array-test: 6 jobs: pending 0, running 0, interrupted 0, done 6"
            ),
        "{stdout}"
    );
    let mut c = grainsweep(&["status", "--db"]);
    c.arg(&shards[0]).arg("--db").arg(&shards[1]);
    let (_, stdout2, _) = output(c);
    assert!(stdout2.contains("done 6"), "{stdout2}");
    assert_eq!(
        std::fs::read(&shards[0]).unwrap(),
        before,
        "status wrote a shard"
    );

    // Merge: one run's results, and merging again changes nothing.
    let merged = d.join("merged.sqlite");
    let mut c = grainsweep(&["merge"]);
    c.arg(&merged).args(&shards);
    let (out, stdout, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("merged 2 shard(s)") && stderr.contains("6 result(s)"),
        "{stderr}"
    );
    assert!(
        stdout.contains("6 jobs") && stdout.contains("done 6"),
        "{stdout}"
    );
    assert_eq!(
        fingerprint(&merged),
        expected,
        "merged shards differ from one run"
    );
    let first = dump(&merged);
    let mut c = grainsweep(&["merge"]);
    c.arg(&merged).args(&shards).arg(&shards[1]);
    let (out, _, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("0 job(s) new or advanced, 0 result(s), 0 sample(s)"),
        "{stderr}"
    );
    assert_eq!(dump(&merged), first, "a second merge changed the database");
    // The merged file reports like the single run's, value for value.
    let report = |db: &Path| {
        let mut c = grainsweep(&[
            "report",
            "--format",
            "csv",
            "--table",
            "force_velocity",
            "--db",
        ]);
        c.arg(db);
        let (out, stdout, stderr) = output(c);
        assert!(out.status.success(), "{stderr}");
        stdout
    };
    let from_merged = report(&merged);
    assert!(from_merged.contains("drag_mean"), "{from_merged}");
    assert_eq!(from_merged, report(&single));

    // Refusals: another schema version, another definition of the campaign.
    let refused = |shard: &Path, needle: &str| {
        let out_db = d.join("refused.sqlite");
        let mut c = grainsweep(&["merge"]);
        c.arg(&out_db).arg(&shards[0]).arg(shard);
        let (out, _, stderr) = output(c);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(needle) && stderr.contains("nothing written"),
            "{stderr}"
        );
        assert!(!out_db.exists(), "a refused merge created its output");
    };
    let other_version = d.join("other-version.sqlite");
    std::fs::copy(&shards[1], &other_version).unwrap();
    Connection::open(&other_version)
        .unwrap()
        .pragma_update(None, "user_version", 1)
        .unwrap();
    refused(&other_version, "schema version 1");
    let other_spec = d.join("other-spec.sqlite");
    std::fs::copy(&shards[1], &other_spec).unwrap();
    Connection::open(&other_spec)
        .unwrap()
        .execute(
            "UPDATE campaigns SET spec_json = json_set(spec_json, '$.travel', 0.004)",
            [],
        )
        .unwrap();
    refused(&other_spec, "campaign 'array-test' has another definition");

    // Conflicts: the same job with other results, named, nothing written.
    let conflicting = d.join("conflicting.sqlite");
    std::fs::copy(&shards[0], &conflicting).unwrap();
    let c = Connection::open(&conflicting).unwrap();
    let victim = a[0].clone();
    c.execute(
        "UPDATE results SET drag_mean = drag_mean * (1 + 1e-15) WHERE job_id = ?1",
        [&victim],
    )
    .unwrap();
    c.execute(
        "UPDATE samples SET drag = -drag WHERE job_id = ?1 AND idx = 3",
        [&a[1]],
    )
    .unwrap();
    drop(c);
    let before = dump(&merged);
    let mut c = grainsweep(&["merge"]);
    c.arg(&merged).arg(&conflicting);
    let (out, _, stderr) = output(c);
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    assert!(
        stderr.contains("2 conflicting job(s), nothing written"),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!("job {victim}: drag_mean = ")),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!("job {}: the samples differ", a[1])),
        "{stderr}"
    );
    assert_eq!(dump(&merged), before, "a conflicting merge wrote");
}

/// A shard interrupted mid-job merges into a database that resumes it.
#[test]
fn a_merged_database_resumes_unfinished_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spec = write(d, "spec.json", SPEC);
    let expected = reference();
    // Shard 0 complete; shard 1 killed inside its third checkpoint.
    let s0 = d.join("shard-0.sqlite");
    let s1 = d.join("shard-1.sqlite");
    assert!(run_shard(&spec, &s0, "0/2").0.status.success());
    let mut c = grainsweep(&["run", "--jobs", "1", "--shard", "1/2", "--db"]);
    c.arg(&s1)
        .arg(&spec)
        .env("GRAINSWEEP_FAULT", "kill-in-checkpoint:3");
    let (out, _, stderr) = output(c);
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&out.status),
        Some(9),
        "{stderr}"
    );
    let checkpoints = ids_in(&s1, "SELECT job_id FROM checkpoints");
    assert!(!checkpoints.is_empty(), "the killed shard left checkpoints");
    let merged = d.join("merged.sqlite");
    let mut c = grainsweep(&["merge"]);
    c.arg(&merged).arg(&s0).arg(&s1);
    let (out, _, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    assert!(
        !ids_in(&merged, "SELECT job_id FROM checkpoints").is_empty(),
        "{stderr}"
    );
    // The merged database runs to the end as the campaign's own.
    let mut c = grainsweep(&["run", "--jobs", "2", "--db"]);
    c.arg(&merged).arg(&spec);
    let (out, _, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("resuming from its checkpoint"), "{stderr}");
    assert_eq!(fingerprint(&merged), expected);
}

/// Whether a program is on PATH.
fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

fn sh(program: &str, args: &[&str]) -> String {
    let out = Command::new(program).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{program} {args:?}: {stderr}");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// Submit with `sbatch --wait --parsable`: the child ends when the job
/// array has ended; its first line is the job id.
fn submit_waiting(mut sbatch: Command) -> (std::process::Child, String) {
    let mut child = sbatch.stdout(Stdio::piped()).spawn().unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.as_mut().unwrap()),
        &mut line,
    )
    .unwrap();
    let job = line.trim().split(';').next().unwrap().to_string();
    assert!(!job.is_empty(), "sbatch printed no job id");
    (child, job)
}

/// Block until a task announces its checkpoint on the FIFO `path` (the
/// read returns when the task has written and closed it); a task that
/// never gets there fails the test after 240 s instead of hanging it.
fn announced(path: &Path) {
    let (tx, rx) = std::sync::mpsc::channel();
    let p = path.to_path_buf();
    std::thread::spawn(move || {
        let _ = tx.send(std::fs::read_to_string(p));
    });
    let line = rx
        .recv_timeout(Duration::from_secs(240))
        .unwrap_or_else(|_| panic!("no checkpoint announced on {}", path.display()))
        .unwrap();
    assert_eq!(line, "checkpointed\n");
}

/// Checkpoint rows of a shard database that may not exist yet.
fn checkpoint_rows(db: &Path) -> i64 {
    if !db.exists() {
        return 0;
    }
    let Ok(c) = Connection::open_with_flags(db, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY) else {
        return 0;
    };
    c.busy_timeout(Duration::from_secs(5)).unwrap();
    c.query_row("SELECT COUNT(*) FROM checkpoints", [], |r| r.get(0))
        .unwrap_or(0)
}

/// A task's line in `scontrol show job`: state and exit code.
fn task_state(task: &str) -> (String, String) {
    let text = sh("scontrol", &["show", "job", task]);
    let field = |key: &str| {
        text.split_whitespace()
            .find_map(|w| w.strip_prefix(key))
            .unwrap_or("")
            .to_string()
    };
    (field("JobState="), field("ExitCode="))
}

/// Cancels a SLURM job when dropped, so that a failing test leaves no
/// tasks behind (a job that has ended ignores it).
struct CancelOnDrop(String);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        let _ = Command::new("scancel")
            .arg(&self.0)
            .stderr(Stdio::null())
            .status();
    }
}

/// The issue's test on a real SLURM: an array of 3 tasks; one task gets the
/// SIGTERM of a time limit (`scancel --batch --signal=TERM`, what
/// `--signal=B:TERM@S` sends), another is cancelled outright (`scancel`),
/// both mid-job; the script is submitted again; the merged shards equal,
/// bit for bit, one `run` of the same spec.
#[test]
fn slurm_job_array_with_cancelled_tasks_merges_to_one_run() {
    if !on_path("sbatch") {
        // Straight to stderr, past the test harness's capture: a skip is
        // shown even when the test passes.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED slurm_job_array_with_cancelled_tasks_merges_to_one_run: no sbatch on PATH (.ci/slurm-up.sh starts a single-node cluster)"
        );
        return;
    }
    sh("sinfo", &[]);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spec = write(d, "spec.json", SPEC);
    let expected = reference();

    let array = d.join("array");
    let mut c = grainsweep(&["slurm", "--shards", "3", "--time", "00:10:00", "--out"]);
    c.arg(&array).arg(&spec);
    let (out, stdout, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    let script = array.join("array-test.sbatch");
    assert!(
        stdout.trim().starts_with("sbatch /")
            && stdout.trim().ends_with("/array/array-test.sbatch"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&script).unwrap();
    for line in [
        "#SBATCH --array=0-2",
        "#SBATCH --signal=B:TERM@180",
        "#SBATCH --requeue",
        "exec ",
    ] {
        assert!(text.contains(line), "{line} missing from\n{text}");
    }

    // Tasks 1 and 2 announce their first committed checkpoint on a FIFO
    // each and wait for a signal there (a named fault point): the test
    // signals a job that has a checkpoint and cannot have finished.
    let ready = |i: usize| array.join(format!("ready-{i}"));
    for i in [1, 2] {
        sh("mkfifo", &[ready(i).to_str().unwrap()]);
    }
    let mut submit = Command::new("sbatch");
    submit
        .args(["--wait", "--parsable"])
        .arg(&script)
        .env("GRAINSWEEP_FAULT", "pause-after-checkpoint:1@task=1,2")
        .env("GRAINSWEEP_FAULT_FIFO", array.join("ready-%a"));
    let (mut first, job) = submit_waiting(submit);
    eprintln!("submitted job array {job}");
    let _cancel = CancelOnDrop(job.clone());
    let shard = |i: usize| array.join(format!("shard-{i}.sqlite"));
    // Task 1: the time limit's SIGTERM to the batch shell, once a job of it
    // has written a checkpoint.
    announced(&ready(1));
    sh(
        "scancel",
        &["--batch", "--signal=TERM", &format!("{job}_1")],
    );
    // Task 2: cancelled outright, mid-job too.
    announced(&ready(2));
    sh("scancel", &[&format!("{job}_2")]);
    // `sbatch --wait` returns when the whole array has ended.
    first.wait().unwrap();
    let (state1, code1) = task_state(&format!("{job}_1"));
    let (state2, _) = task_state(&format!("{job}_2"));
    eprintln!("task 1: {state1} exit {code1}; task 2: {state2}");
    assert_eq!(code1, "130:0", "task 1 checkpointed and exited with 130");
    assert_eq!(state2, "CANCELLED");
    let log1 = std::fs::read_to_string(array.join("logs/grainsweep-array-test-1.out")).unwrap();
    assert!(
        log1.contains("interrupted: 1 running job(s) were checkpointed"),
        "{log1}"
    );
    for i in [1, 2] {
        assert!(
            done_ids(&shard(i)).len() < shard_jobs(&spec, i),
            "shard {i} was left unfinished"
        );
        assert!(
            checkpoint_rows(&shard(i)) > 0,
            "shard {i} kept its checkpoint"
        );
    }
    let log2 = std::fs::read_to_string(array.join("logs/grainsweep-array-test-2.out")).unwrap();
    eprintln!("task 2 after scancel:\n{log2}");
    let done0 = done_ids(&shard(0));
    assert_eq!(done0.len(), shard_jobs(&spec, 0));

    // Submit the script again: shards 1 and 2 resume, shard 0 does nothing.
    let mut submit = Command::new("sbatch");
    submit.args(["--wait", "--parsable"]).arg(&script);
    let (mut second, again) = submit_waiting(submit);
    eprintln!("resubmitted as {again}");
    let _cancel_again = CancelOnDrop(again.clone());
    second.wait().unwrap();
    for i in 0..3 {
        let (state, code) = task_state(&format!("{again}_{i}"));
        assert_eq!(
            (state.as_str(), code.as_str()),
            ("COMPLETED", "0:0"),
            "task {i}"
        );
    }
    for i in 0..3 {
        assert_eq!(done_ids(&shard(i)).len(), shard_jobs(&spec, i), "shard {i}");
        let attempts = ids_in(
            &shard(i),
            "SELECT DISTINCT CAST(attempts AS TEXT) FROM jobs WHERE attempts > 2",
        );
        assert!(attempts.is_empty(), "shard {i}: a job ran more than twice");
    }
    assert_eq!(
        ids_in(
            &shard(0),
            "SELECT DISTINCT CAST(attempts AS TEXT) FROM jobs"
        ),
        ["1"],
        "the finished shard ran nothing again"
    );
    for i in [1, 2] {
        let log =
            std::fs::read_to_string(array.join(format!("logs/grainsweep-array-test-{i}.out")))
                .unwrap();
        assert!(
            log.contains("resuming from its checkpoint"),
            "task {i}:\n{log}"
        );
    }
    let merged = array.join("array-test.sqlite");
    let mut c = grainsweep(&["merge"]);
    c.arg(&merged).args((0..3).map(shard).collect::<Vec<_>>());
    let (out, stdout, stderr) = output(c);
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("done 6"), "{stdout}");
    assert_eq!(
        fingerprint(&merged),
        expected,
        "the merged array differs from one run"
    );
    eprintln!("slurm: merged results of the 3-task array equal one run's, bit for bit");
}

/// Jobs of shard `i` of 3 of the spec at `spec`.
fn shard_jobs(spec: &Path, i: usize) -> usize {
    let s = grainsweep::campaign::spec::load(spec).unwrap();
    shard::select(expand(&s), Shard { index: i, count: 3 }).len()
}
