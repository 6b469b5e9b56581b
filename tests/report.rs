//! Reports: a real small campaign against direct SQL on the views, exporter
//! output pinned by snapshots of a hand-made database, and clear messages
//! for empty databases, unknown campaigns and failed jobs.
//!
//! `GRAINSWEEP_UPDATE_SNAPSHOTS=1 cargo test --release report` rewrites the
//! snapshots under tests/snapshots/ (inspect them before committing).

use assert_cmd::cargo::CommandCargoExt;
use grainsweep::domain::{Coefficient, JobState, Role};
use grainsweep::engine::observe::{NetworkStats, Sample};
use grainsweep::engine::Summary;
use grainsweep::report::tables::{display, Kind, Value};
use grainsweep::report::{self, SeriesChoice};
use grainsweep::store::{Membership, NewJob, Store};
use rusqlite::{params, Connection};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn grainsweep(args: &[&str], db: &Path) -> Output {
    Command::cargo_bin("grainsweep")
        .unwrap()
        .args(args)
        .arg("--db")
        .arg(db)
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

// ---------------------------------------------------------------- hand-made database

/// The base coefficients, in `Coefficients::KEYS` order.
const BASE: [(Coefficient, f64); 10] = [
    (Coefficient::MuGg, 1.2),
    (Coefficient::MuGi, 1.8),
    (Coefficient::MuGw, 0.4),
    (Coefficient::EGg, 0.3),
    (Coefficient::EGi, 0.7),
    (Coefficient::EGw, 0.7),
    (Coefficient::MuBaseDynG, 0.4),
    (Coefficient::MuBaseStatG, 0.7),
    (Coefficient::MuBaseDynI, 0.7),
    (Coefficient::VThreshold, 5e-4),
];

/// Plate friction on the hand-made intruder [N].
const PLATE: f64 = 0.0386;

/// The lease owner of the hand-made runs.
const OWNER: &str = "hand";

/// How far a hand-made job got.
enum End {
    Pending,
    Running,
    Failed(&'static str),
    /// Done, with its ⟨F⟩ (None: the intruder never entered the ROI) and
    /// whether it stores a time series.
    Done(Option<f64>, bool),
}

/// A job of the hand-made database.
struct HandJob {
    id: String,
    v0: f64,
    seed: u64,
    role: Role,
    changes: Vec<(Coefficient, f64)>,
    end: End,
}

impl HandJob {
    fn new(id: &str, v0: f64, seed: u64, role: Role, end: End) -> HandJob {
        let changes = match &role {
            Role::OneAtATime { coefficient, level } => vec![(*coefficient, *level)],
            Role::Grid { point } => point.clone(),
            _ => Vec::new(),
        };
        HandJob {
            id: id.to_string(),
            v0,
            seed,
            role,
            changes,
            end,
        }
    }

    fn new_job(&self) -> NewJob {
        let coefficients = BASE.map(|(k, base)| {
            self.changes
                .iter()
                .find(|(c, _)| *c == k)
                .map_or(base, |(_, v)| *v)
        });
        NewJob {
            id: self.id.clone(),
            config_json: r#"{"scene":{"roi_half_width":0.001}}"#.to_string(),
            scene: "tiny".to_string(),
            grains: 100,
            v0: self.v0,
            travel: 0.004,
            seed: self.seed,
            dt: 3.2e-6,
            law: "cylinder".to_string(),
            coefficients,
            total_steps: 1000,
            numerics_choice: String::new(),
        }
    }

    fn member(&self) -> Membership {
        Membership {
            job_id: self.id.clone(),
            role: self.role.clone(),
        }
    }
}

/// The summary a hand-made job finishes with; with no ⟨F⟩ its ROI
/// statistics are missing (NaN, stored as NULL).
fn summary(v0: f64, drag: Option<f64>) -> Summary {
    let mut s: Summary = serde_json::from_value(serde_json::json!({
        "drag_mean": 0.0, "drag_std": 0.0, "drag_min": 0.0, "drag_max": 0.3, "lift_mean": 0.001,
        "intruder_basal_friction": PLATE, "pull_mean": 0.0, "z_mean": 0.0, "rho_mean": 0.0,
        "nonrattlers_mean": 0.0, "rattlers_mean": 20.0, "roi_z_mean": 3.0, "roi_rho_mean": 0.1,
        "roi_nonrattlers_mean": 40.0, "roi_rattlers_mean": 5.0, "held_fraction_mean": 0.9,
        "samples": 500, "series_samples": 9, "steps": 1000, "grains": 100, "dt": 3.2e-6,
        "dt_critical": 1e-5, "dt_over_critical": 0.32, "dt_rayleigh": 2e-4, "law": "cylinder",
        "v0": v0, "travel": 0.004, "neighbor_rebuilds": 10, "wall_seconds": 1.5,
        "particle_steps_per_second": 6.7e7,
        "stage_seconds": {"predict": 0.0, "neighbors": 0.0, "forces": 0.0, "kick": 0.0, "observe": 0.0, "rebuilds": 10}
    }))
    .unwrap();
    let d = drag.unwrap_or(f64::NAN);
    s.drag_mean = d;
    s.drag_std = 0.2 * d;
    s.pull_mean = d + PLATE;
    s.z_mean = 3.0 + d;
    s.rho_mean = 0.05 + d / 4.0;
    s.nonrattlers_mean = 80.0 + 100.0 * d;
    s
}

/// Nine samples of a job at `v0` [m/s] through the ROI.
fn samples(v0: f64) -> Vec<Sample> {
    (0..9)
        .map(|k| Sample {
            time: 0.0005 * k as f64 / v0,
            intruder_x: -0.002 + 0.0005 * k as f64,
            drag: 0.05 + 0.01 * k as f64,
            lift: 0.0,
            cell: NetworkStats {
                z: 3.0 + 0.02 * k as f64,
                rho: 0.05 + 0.005 * k as f64,
                nonrattlers: 80 + k,
                rattlers: 20 - k,
            },
            roi: NetworkStats {
                z: 3.0,
                rho: 0.1,
                nonrattlers: 40,
                rattlers: 5,
            },
            held_fraction: 0.9,
        })
        .collect()
}

/// The jobs of campaign 'hand': base points at 1 and 2 mm/s (two seeds
/// done, a third pending or failed), two levels of mu_gi, one level of e_gg
/// with one seed done and one running, a v_threshold level that never
/// reached the ROI, a 2 × 2 grid over mu_gg and e_gi.
fn hand_jobs() -> Vec<HandJob> {
    use End::{Done, Failed, Pending, Running};
    let mut jobs = vec![
        HandJob::new("b1-1", 0.001, 1, Role::Base, Done(Some(0.100), true)),
        HandJob::new("b1-2", 0.001, 2, Role::Base, Done(Some(0.110), false)),
        HandJob::new("b2-1", 0.002, 1, Role::Base, Done(Some(0.120), true)),
        HandJob::new("b2-2", 0.002, 2, Role::Base, Done(Some(0.126), false)),
        HandJob::new("b1-3", 0.001, 3, Role::Base, Pending),
        HandJob::new(
            "b2-3",
            0.002,
            3,
            Role::Base,
            Failed("engine: grain 12 left the cell, \"x = 0.05 m\" | try a smaller dt"),
        ),
    ];
    for (level, drags) in [
        (1.2, [0.090, 0.094, 0.095, 0.097]),
        (2.4, [0.104, 0.112, 0.150, 0.160]),
    ] {
        let role = Role::OneAtATime {
            coefficient: Coefficient::MuGi,
            level,
        };
        for (k, (v, seed)) in [(1, 1), (1, 2), (2, 1), (2, 2)].into_iter().enumerate() {
            let id = format!("gi{level}-{v}-{seed}");
            let end = Done(Some(drags[k]), false);
            jobs.push(HandJob::new(&id, 0.001 * v as f64, seed, role.clone(), end));
        }
    }
    let e_gg = Role::OneAtATime {
        coefficient: Coefficient::EGg,
        level: 0.6,
    };
    jobs.push(HandJob::new(
        "gg-1-1",
        0.001,
        1,
        e_gg.clone(),
        Done(Some(0.101), false),
    ));
    jobs.push(HandJob::new("gg-1-2", 0.001, 2, e_gg.clone(), Running));
    jobs.push(HandJob::new("gg-2-1", 0.002, 1, e_gg.clone(), Pending));
    jobs.push(HandJob::new("gg-2-2", 0.002, 2, e_gg, Pending));
    let v_threshold = Role::OneAtATime {
        coefficient: Coefficient::VThreshold,
        level: 0.001,
    };
    jobs.push(HandJob::new(
        "vt-1-1",
        0.001,
        1,
        v_threshold,
        Done(None, false),
    ));
    for (mu_gg, e_gi, drag) in [
        (0.8, 0.5, 0.080),
        (0.8, 0.9, 0.085),
        (1.6, 0.5, 0.115),
        (1.6, 0.9, 0.125),
    ] {
        let point = vec![(Coefficient::EGi, e_gi), (Coefficient::MuGg, mu_gg)];
        let id = format!("grid-{mu_gg}-{e_gi}");
        jobs.push(HandJob::new(
            &id,
            0.001,
            1,
            Role::Grid { point },
            Done(Some(drag), false),
        ));
    }
    jobs
}

/// A database made through the store's own writes: campaign 'idle' whose
/// only job is pending, and campaign 'hand' ([`hand_jobs`]), whose jobs are
/// claimed, run and ended in order as a runner would.
fn hand_made_db(dir: &Path) -> PathBuf {
    let path = dir.join("hand.sqlite");
    let mut store = Store::open(&path).unwrap();
    let idle = HandJob::new("i-base-1", 0.001, 9, Role::Base, End::Pending);
    store
        .register_campaign(
            "idle",
            r#"{"name":"idle"}"#,
            &[idle.new_job()],
            &[idle.member()],
        )
        .unwrap();
    let spec = r#"{"name":"hand","description":"A hand-made campaign for the report tests."}"#;
    let jobs = hand_jobs();
    let register = |store: &mut Store, jobs: &[&HandJob]| {
        let new: Vec<NewJob> = jobs.iter().map(|j| j.new_job()).collect();
        let members: Vec<Membership> = jobs.iter().map(|j| j.member()).collect();
        store
            .register_campaign("hand", spec, &new, &members)
            .unwrap()
    };
    // The jobs that started first, so that each claim takes the next of them.
    let started: Vec<&HandJob> = jobs
        .iter()
        .filter(|j| !matches!(j.end, End::Pending))
        .collect();
    let campaign = register(&mut store, &started).campaign_id;
    for j in &started {
        let claimed = store
            .claim_job(campaign, OWNER, 3600.0, &|_| false)
            .unwrap()
            .unwrap();
        assert_eq!(claimed.id, j.id);
        let ours = match j.end {
            End::Pending | End::Running => true,
            End::Failed(error) => store
                .end_job(&j.id, OWNER, JobState::Failed, 0, Some(error))
                .unwrap(),
            End::Done(drag, with_series) => {
                let series = if with_series {
                    samples(j.v0)
                } else {
                    Vec::new()
                };
                store
                    .finish_job(&j.id, OWNER, &summary(j.v0, drag), &series)
                    .unwrap()
            }
        };
        assert!(ours, "{} ended under its lease", j.id);
    }
    register(&mut store, &jobs.iter().collect::<Vec<_>>());
    drop(store);
    path
}

/// Compare `actual` with the pinned file, or rewrite it when asked to.
fn snapshot(name: &str, actual: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/snapshots")
        .join(name);
    if std::env::var_os("GRAINSWEEP_UPDATE_SNAPSHOTS").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; GRAINSWEEP_UPDATE_SNAPSHOTS=1 writes it",
            path.display()
        )
    });
    if expected != actual {
        let line = expected
            .lines()
            .zip(actual.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(expected.lines().count().min(actual.lines().count()));
        panic!(
            "{name} differs from the snapshot at line {}:\n  pinned: {:?}\n  now:    {:?}\n(GRAINSWEEP_UPDATE_SNAPSHOTS=1 rewrites it)",
            line + 1,
            expected.lines().nth(line),
            actual.lines().nth(line)
        );
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every file of a report directory parses: SVG as XML, CSV with a
/// rectangular shape, JSON; returns (svg, csv, json) counts.
fn check_files(dir: &Path) -> (usize, usize, usize) {
    let (mut svg, mut csv, mut json) = (0, 0, 0);
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let text = read(&path);
        match path.extension().and_then(|e| e.to_str()) {
            Some("svg") => {
                let doc = roxmltree::Document::parse(&text)
                    .unwrap_or_else(|e| panic!("{}: not well-formed XML: {e}", path.display()));
                assert_eq!(doc.root_element().tag_name().name(), "svg");
                assert!(
                    doc.descendants().filter(|n| n.has_tag_name("text")).count() >= 5,
                    "{}: labels",
                    path.display()
                );
                svg += 1;
            }
            Some("csv") => {
                let mut r = csv::Reader::from_reader(text.as_bytes());
                let header = r.headers().unwrap().clone();
                assert!(!header.is_empty());
                for rec in r.records() {
                    let rec = rec.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                    assert_eq!(rec.len(), header.len());
                }
                csv += 1;
            }
            Some("json") => {
                serde_json::from_str::<serde_json::Value>(&text)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                json += 1;
            }
            Some("md") => {}
            other => panic!("unexpected file {} ({other:?})", path.display()),
        }
    }
    (svg, csv, json)
}

fn svg_texts(path: &Path) -> Vec<String> {
    let text = read(path);
    let doc = roxmltree::Document::parse(&text).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

#[test]
fn exporters_match_the_snapshots_of_a_hand_made_database() {
    let dir = tempfile::tempdir().unwrap();
    let db = hand_made_db(dir.path());
    let data = report::generate(&db, Some("hand"), &SeriesChoice::BaseAtEveryVelocity).unwrap();
    snapshot("hand.txt", &report::render(&data, report::Format::Text));
    snapshot("hand.csv.txt", &report::render(&data, report::Format::Csv));
    snapshot("hand.json", &report::render(&data, report::Format::Json));
    let out = dir.path().join("out");
    report::write_dir(&data, &out).unwrap();
    snapshot("hand.md", &read(&out.join("report.md")));
    snapshot("hand.sensitivity.csv", &read(&out.join("sensitivity.csv")));
    let job = report::generate(&db, Some("hand"), &SeriesChoice::Job("b2-1".into())).unwrap();
    snapshot(
        "hand.series.txt",
        &report::render(&job, report::Format::Text),
    );

    // Every plot is there, well-formed, with its axes and units.
    let (svg, csv, json) = check_files(&out);
    // force–velocity, sensitivity, tornado, one grid map, two series.
    assert_eq!(svg, 6);
    assert_eq!(csv, json - 1, "one JSON per CSV, and report.json");
    let fv = svg_texts(&out.join("force_velocity.svg"));
    assert!(fv.iter().any(|t| t == "intruder speed V0 [mm/s]"), "{fv:?}");
    assert!(fv.iter().any(|t| t == "force [mN]"), "{fv:?}");
    let series = svg_texts(&out.join("series_b1-1.svg"));
    for label in [
        "time t [s]",
        "drag F [mN]",
        "anisotropy ρ [-]",
        "contact number Z [-]",
        "non-rattlers N [-]",
        "ROI",
    ] {
        assert!(series.iter().any(|t| t == label), "{label} in {series:?}");
    }
    let heat = svg_texts(&out.join("sensitivity.svg"));
    assert!(heat.iter().any(|t| t == "ΔF/F [%]"), "{heat:?}");
    // The e_gg level has one seed: its noise is unknown; the mu_gi = 2.4 level at 1 mm/s is within noise.
    assert!(heat.iter().any(|t| t == "-3.8 % ?"), "{heat:?}");
    assert!(heat.iter().any(|t| t == "≈ +2.9 %"), "{heat:?}");
    let md = read(&out.join("report.md"));
    for f in [
        "force_velocity.svg",
        "sensitivity.svg",
        "tornado.svg",
        "grid_1.svg",
        "series_b1-1.svg",
        "series_b2-1.svg",
    ] {
        assert!(md.contains(&format!("]({f})")), "{f} linked from report.md");
    }
}

#[test]
fn the_hand_made_report_says_what_is_missing_and_what_failed() {
    let dir = tempfile::tempdir().unwrap();
    let db = hand_made_db(dir.path());
    let out = grainsweep(&["report", "--campaign", "hand"], &db);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    for needle in [
        "The campaign is not complete",
        "Missing: points whose seeds are not all done",
        "Failed and unstable jobs",
        "b2-3",
        "grain 12 left the cell",
        "never entered the ROI",
        "vt-1-1",
        "the database also holds: idle",
    ] {
        assert!(text.contains(needle), "missing «{needle}» in:\n{text}");
    }
    // The failed job's error, with its comma, quotes and pipe, survives CSV and Markdown.
    let files = dir.path().join("files");
    let out = grainsweep(
        &[
            "report",
            "--campaign",
            "hand",
            "--out",
            files.to_str().unwrap(),
        ],
        &db,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let mut r = csv::Reader::from_path(files.join("failures.csv")).unwrap();
    let rec = r.records().next().unwrap().unwrap();
    assert_eq!(&rec[0], "b2-3");
    assert_eq!(
        &rec[5],
        "engine: grain 12 left the cell, \"x = 0.05 m\" | try a smaller dt"
    );
    let md = read(&files.join("report.md"));
    assert!(
        md.contains("\\| try a smaller dt"),
        "the pipe is escaped in Markdown"
    );

    // A campaign with nothing finished: a clear message, empty tables, no panic.
    let out = grainsweep(
        &[
            "report",
            "--campaign",
            "idle",
            "--out",
            dir.path().join("idle").to_str().unwrap(),
        ],
        &db,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).contains("No job of this campaign has finished yet"),
        "{}",
        stdout(&out)
    );
    let (svg, _, _) = check_files(&dir.path().join("idle"));
    assert_eq!(svg, 0, "nothing to plot");
    // Without --campaign: the most recently updated one.
    let out = grainsweep(&["report"], &db);
    assert!(
        stdout(&out).starts_with("grainsweep report: campaign 'hand'"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn bad_databases_campaigns_and_jobs_give_clear_messages() {
    let dir = tempfile::tempdir().unwrap();
    let db = hand_made_db(dir.path());
    let cases: Vec<(Vec<&str>, PathBuf, &str)> = vec![
        (
            vec!["report", "--campaign", "nope"],
            db.clone(),
            "no campaign 'nope' in",
        ),
        (
            vec!["report", "--campaign", "nope"],
            db.clone(),
            "(it has: idle, hand)",
        ),
        (
            vec!["report", "--campaign", "hand", "--job", "zzz"],
            db.clone(),
            "--job: no job 'zzz' in campaign 'hand'",
        ),
        (
            vec!["report", "--campaign", "hand", "--job", "b1-3"],
            db.clone(),
            "job 'b1-3' is pending",
        ),
        (
            vec!["report", "--campaign", "hand", "--v0-mm-s", "7"],
            db.clone(),
            "no finished base job at 7 mm/s (finished base jobs at: 1, 2 mm/s)",
        ),
        (
            vec!["report", "--v0-mm-s", "-1"],
            db.clone(),
            "'--v0-mm-s <MM_PER_S>': -1 must be a positive speed in mm/s",
        ),
        (
            vec!["report"],
            dir.path().join("absent.sqlite"),
            "absent.sqlite does not exist",
        ),
    ];
    for (args, path, needle) in cases {
        let out = grainsweep(&args, &path);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).contains(needle),
            "{args:?}: missing «{needle}» in {}",
            stderr(&out)
        );
        assert!(!stderr(&out).contains("panicked"));
    }
    assert!(
        !dir.path().join("absent.sqlite").exists(),
        "a report creates no database"
    );

    // An empty file, a migrated database without campaigns, another program's database.
    let empty = dir.path().join("empty.sqlite");
    std::fs::write(&empty, b"").unwrap();
    let fresh = dir.path().join("fresh.sqlite");
    drop(grainsweep::store::Store::open(&fresh).unwrap());
    let other = dir.path().join("other.sqlite");
    Connection::open(&other)
        .unwrap()
        .execute_batch("CREATE TABLE t (x INTEGER)")
        .unwrap();
    for (path, needle) in [
        (&empty, "is empty: it holds no campaign yet"),
        (&fresh, "is empty: it holds no campaign yet"),
        (&other, "is not a grainsweep database"),
    ] {
        let before = std::fs::read(path).unwrap();
        let out = grainsweep(&["report"], path);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(
            stderr(&out).contains(needle),
            "{}: {}",
            path.display(),
            stderr(&out)
        );
        assert_eq!(
            std::fs::read(path).unwrap(),
            before,
            "the report wrote nothing"
        );
    }
}

// ---------------------------------------------------------------- a real small campaign

/// A tiny custom scene: a 60 mm cell (about 170 grains) whose whole 2 mm
/// of travel lies in the ROI, two speeds, two seeds, two levels.
const TINY: &str = r#"{
  "name": "tiny",
  "scene": {"box_side_mm": 60},
  "travel_mm": 2,
  "numerics": {"sample_interval_mm": 0.25},
  "sweep": {"velocities_mm_s": [20, 40], "seeds": [1, 2], "one_at_a_time": {"mu_gi": [1.2], "e_gg": [0.6]}}
}"#;

/// A grid over two coefficients on the same scene, one speed, one seed.
const TINY_GRID: &str = r#"{
  "name": "tiny-grid",
  "scene": {"box_side_mm": 60},
  "travel_mm": 2,
  "numerics": {"sample_interval_mm": 0.25},
  "sweep": {"velocities_mm_s": [40], "seeds": [1], "grid": {"mu_gg": [0.8, 1.6], "e_gi": [0.5, 0.9]}}
}"#;

fn run_spec(dir: &Path, db: &Path, name: &str, text: &str) -> String {
    let spec = dir.join(format!("{name}.json"));
    std::fs::write(&spec, text).unwrap();
    let out = Command::cargo_bin("grainsweep")
        .unwrap()
        .args(["run", "--jobs", "2", "--db"])
        .arg(db)
        .arg(&spec)
        .output()
        .unwrap();
    assert!(out.status.success(), "run {name}: {}", stderr(&out));
    stdout(&out)
}

fn f(kind: Kind, x: Option<f64>) -> String {
    display(kind, &x.map_or(Value::Missing, Value::Real))
}

/// Parse a CSV file into its header and rows.
fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], key: &str) -> usize {
    header
        .iter()
        .position(|h| h == key)
        .unwrap_or_else(|| panic!("no column {key} in {header:?}"))
}

fn parse(s: &str) -> Option<f64> {
    (!s.is_empty()).then(|| s.parse().unwrap())
}

#[test]
fn a_real_small_campaign_agrees_with_the_views() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("tiny.sqlite");
    let run_text = run_spec(dir.path(), &db, "tiny-grid", TINY_GRID);
    assert!(
        run_text.contains("campaign 'tiny-grid'"),
        "run prints its report:\n{run_text}"
    );
    let run_text = run_spec(dir.path(), &db, "tiny", TINY);
    let out_dir = dir.path().join("report");
    let out = grainsweep(
        &[
            "report",
            "--campaign",
            "tiny",
            "--out",
            out_dir.to_str().unwrap(),
        ],
        &db,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert_eq!(
        run_text,
        format!("{text}\n"),
        "run ends with the same text report"
    );
    let c = Connection::open(&db).unwrap();

    // Force–velocity: one row per V0, equal to drag_by_level, in CSV exactly
    // and in the text table to the digits printed.
    type FvRow = (
        f64,
        f64,
        Option<f64>,
        Option<f64>,
        Option<f64>,
        Option<f64>,
        Option<f64>,
        Option<f64>,
        Option<f64>,
        i64,
    );
    let fv: Vec<FvRow> = c
        .prepare(
            "SELECT v0_mm_s, drag_mean, drag_sem_sq, pull_mean, pull_sem_sq, drag_fluctuation, z_mean, rho_mean,
                    nonrattlers_mean, seeds
             FROM drag_by_level WHERE campaign = 'tiny' AND role = 'base' ORDER BY v0",
        )
        .unwrap()
        .query_map([], |r| {
            // The views give squared standard errors (core SQL has no sqrt).
            let root = |k| r.get::<_, Option<f64>>(k).map(|v| v.map(f64::sqrt));
            Ok((r.get(0)?, r.get(1)?, root(2)?, r.get(3)?, root(4)?, r.get(5)?, r.get(6)?, r.get(7)?, r.get(8)?, r.get(9)?))
        })
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(fv.len(), 2, "two velocities");
    // The standard error over seeds, computed here from the per-job results.
    for sql in &fv {
        let drags: Vec<f64> = c
            .prepare("SELECT drag_mean FROM job_results WHERE campaign = 'tiny' AND role = 'base' AND v0_mm_s = ?1")
            .unwrap()
            .query_map([sql.0], |r| r.get(0))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        let n = drags.len() as f64;
        let mean = drags.iter().sum::<f64>() / n;
        let var = drags.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let sem = (var / n).sqrt();
        assert!((sql.2.unwrap() - sem).abs() <= 1e-9 * sem, "{sem} {sql:?}");
    }
    let (h, rows) = csv_rows(&out_dir.join("force_velocity.csv"));
    assert_eq!(rows.len(), fv.len());
    for (row, sql) in rows.iter().zip(&fv) {
        assert_eq!(parse(&row[column(&h, "v0 [mm/s]")]), Some(sql.0));
        assert_eq!(parse(&row[column(&h, "drag_mean [N]")]), Some(sql.1));
        assert_eq!(parse(&row[column(&h, "drag_sem [N]")]), sql.2);
        assert_eq!(parse(&row[column(&h, "pull_mean [N]")]), sql.3);
        assert_eq!(parse(&row[column(&h, "pull_sem [N]")]), sql.4);
        assert_eq!(parse(&row[column(&h, "drag_fluctuation [N]")]), sql.5);
        assert_eq!(parse(&row[column(&h, "z_mean [-]")]), sql.6);
        assert_eq!(parse(&row[column(&h, "rho_mean [-]")]), sql.7);
        assert_eq!(parse(&row[column(&h, "nonrattlers_mean [-]")]), sql.8);
        assert_eq!(row[column(&h, "seeds [-]")], sql.9.to_string());
        assert_eq!(sql.9, 2);
        let expected = vec![
            f(Kind::Short, Some(sql.0)),
            f(Kind::Force, Some(sql.1)),
            f(Kind::Force, sql.2),
            f(Kind::Force, sql.3),
            f(Kind::Force, sql.4),
            f(Kind::Force, sql.5),
            f(Kind::Number, sql.6),
            f(Kind::Number, sql.7),
            f(Kind::Number, sql.8),
            "2".to_string(),
            "2".to_string(),
        ];
        assert!(
            text.lines()
                .any(|l| l.split_whitespace().collect::<Vec<_>>() == expected),
            "no text row {expected:?} in:\n{text}"
        );
        let md_row = format!("| {} |", expected.join(" | "));
        assert!(
            read(&out_dir.join("report.md")).contains(&md_row),
            "no Markdown row {md_row}"
        );
    }
    // The last line: the mean of <F> over the velocities.
    let (mean_drag, mean_pull): (f64, f64) = c
        .query_row(
            "SELECT AVG(drag_mean), AVG(pull_mean) FROM drag_by_level WHERE campaign = 'tiny' AND role = 'base'",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    let (h, rows) = csv_rows(&out_dir.join("force_velocity_mean.csv"));
    assert_eq!(
        parse(&rows[0][column(&h, "drag_mean [N]")]),
        Some(mean_drag)
    );
    assert_eq!(
        parse(&rows[0][column(&h, "pull_mean [N]")]),
        Some(mean_pull)
    );
    let mean_line = format!(
        "mean of 2  {}  {}",
        f(Kind::Force, Some(mean_drag)),
        f(Kind::Force, Some(mean_pull))
    );
    assert!(
        text.lines()
            .any(|l| l.split_whitespace().collect::<Vec<_>>().join(" ")
                == mean_line.split_whitespace().collect::<Vec<_>>().join(" ")),
        "no line «{mean_line}» in:\n{text}"
    );

    // Sensitivity: every oat_effects row, in CSV exactly and in the heat map.
    type Oat = (String, f64, f64, f64, Option<f64>, f64, Option<f64>, f64);
    let oat: Vec<Oat> = c
        .prepare(
            "SELECT coefficient, level, v0_mm_s, drag_mean, drag_sem_sq, base_drag_mean, base_drag_sem_sq, relative_change
             FROM oat_effects WHERE campaign = 'tiny' ORDER BY coefficient, level, v0",
        )
        .unwrap()
        .query_map([], |r| {
            let root = |k| r.get::<_, Option<f64>>(k).map(|v| v.map(f64::sqrt));
            Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, root(4)?, r.get(5)?, root(6)?, r.get(7)?))
        })
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(oat.len(), 4, "two coefficients at two velocities");
    let (h, rows) = csv_rows(&out_dir.join("sensitivity.csv"));
    assert_eq!(rows.len(), oat.len());
    for o in &oat {
        let row = rows
            .iter()
            .find(|r| {
                r[column(&h, "coefficient")] == o.0
                    && parse(&r[column(&h, "v0 [mm/s]")]) == Some(o.2)
            })
            .unwrap_or_else(|| panic!("no row for {o:?}"));
        assert_eq!(
            parse(&row[column(&h, "level [coefficient unit]")]),
            Some(o.1)
        );
        assert_eq!(parse(&row[column(&h, "drag_mean [N]")]), Some(o.3));
        assert_eq!(parse(&row[column(&h, "drag_sem [N]")]), o.4);
        assert_eq!(parse(&row[column(&h, "base_drag_mean [N]")]), Some(o.5));
        assert_eq!(parse(&row[column(&h, "base_drag_sem [N]")]), o.6);
        assert_eq!(parse(&row[column(&h, "relative_change [-]")]), Some(o.7));
        // The verdict follows the stated rule.
        let noise = 2.0 * (o.4.unwrap().powi(2) + o.6.unwrap().powi(2)).sqrt();
        let verdict = if (o.3 - o.5).abs() < noise {
            "within noise"
        } else {
            "effect"
        };
        assert_eq!(row[column(&h, "verdict")], verdict, "{o:?}");
    }
    for coefficient in ["mu_gi", "e_gg"] {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{coefficient} = ")))
            .unwrap_or_else(|| panic!("no heat map row for {coefficient}:\n{text}"));
        let values: Vec<String> = oat
            .iter()
            .filter(|o| o.0 == coefficient)
            .map(|o| f(Kind::Percent, Some(o.7)))
            .collect();
        let printed: Vec<&str> = line
            .split_whitespace()
            .filter(|t| {
                t.starts_with('+')
                    && t.len() > 1
                    && t[1..].starts_with(|c: char| c.is_ascii_digit())
                    || t.starts_with('-')
                        && t.len() > 1
                        && t[1..].starts_with(|c: char| c.is_ascii_digit())
            })
            .collect();
        assert_eq!(printed, values, "heat map row «{line}»");
    }
    // Tornado order: by the largest |relative change| per coefficient.
    let order: Vec<String> = c
        .prepare(
            "SELECT coefficient FROM oat_effects WHERE campaign = 'tiny'
             GROUP BY coefficient ORDER BY MAX(ABS(relative_change)) DESC",
        )
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let (h, rows) = csv_rows(&out_dir.join("tornado.csv"));
    let ranked: Vec<String> = rows
        .iter()
        .map(|r| r[column(&h, "coefficient")].clone())
        .collect();
    assert_eq!(ranked, order);

    // The time series of a base job: every stored sample.
    let (job, samples): (String, i64) = c
        .query_row(
            "SELECT j.id, COUNT(*) FROM jobs j JOIN campaign_jobs cj ON cj.job_id = j.id JOIN samples s ON s.job_id = j.id
             WHERE cj.role = 'base' AND cj.campaign_id = (SELECT id FROM campaigns WHERE name = 'tiny')
               AND j.seed = 1 AND j.v0 = 0.04 GROUP BY j.id",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert!(samples > 5, "{samples} samples");
    let (h, rows) = csv_rows(&out_dir.join(format!("series_{job}.csv")));
    assert_eq!(rows.len() as i64, samples);
    let sql: Vec<(f64, f64, f64)> = c
        .prepare("SELECT time, drag, z FROM samples WHERE job_id = ?1 ORDER BY idx")
        .unwrap()
        .query_map([&job], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    for (row, s) in rows.iter().zip(&sql) {
        assert_eq!(parse(&row[column(&h, "time [s]")]), Some(s.0));
        assert_eq!(parse(&row[column(&h, "drag [N]")]), Some(s.1));
        assert_eq!(parse(&row[column(&h, "z [-]")]), Some(s.2));
        assert_eq!(
            row[column(&h, "in_roi")],
            "yes",
            "the whole travel is in the ROI"
        );
    }
    let out = grainsweep(&["report", "--campaign", "tiny", "--v0-mm-s", "40"], &db);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).contains(&format!(
            "Time series of job {job} (base, V0 = 40 mm/s, seed 1)"
        )),
        "{}",
        stdout(&out)
    );

    // Every file parses; one series plot per base velocity.
    let (svg, csv, json) = check_files(&out_dir);
    assert_eq!(
        svg,
        3 + 2,
        "force–velocity, sensitivity, tornado and two series"
    );
    assert_eq!(csv + 1, json);
    let report: serde_json::Value =
        serde_json::from_str(&read(&out_dir.join("report.json"))).unwrap();
    let fv_json = report["tables"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "force_velocity")
        .unwrap();
    assert_eq!(fv_json["rows"][1]["drag_mean"].as_f64(), Some(fv[1].1));

    // The grid: a 2D map of <F> equal to drag_by_level.
    let grid_dir = dir.path().join("grid");
    let out = grainsweep(
        &[
            "report",
            "--campaign",
            "tiny-grid",
            "--out",
            grid_dir.to_str().unwrap(),
        ],
        &db,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let grid: Vec<(String, f64)> = c
        .prepare("SELECT grid_point, drag_mean FROM drag_by_level WHERE campaign = 'tiny-grid' AND role = 'grid'")
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(grid.len(), 4);
    assert!(text.contains("rows e_gi, columns mu_gg"), "{text}");
    for (point, drag) in &grid {
        let p: serde_json::Value = serde_json::from_str(point).unwrap();
        let row = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(&p["e_gi"].as_f64().unwrap().to_string()))
            .unwrap_or_else(|| panic!("no grid row for {point}:\n{text}"));
        assert!(
            row.contains(&f(Kind::Force, Some(*drag))),
            "{row} holds {drag}"
        );
    }
    let (h, rows) = csv_rows(&grid_dir.join("grid.csv"));
    for (point, drag) in &grid {
        let p: serde_json::Value = serde_json::from_str(point).unwrap();
        let row = rows
            .iter()
            .find(|r| {
                parse(&r[column(&h, "mu_gg [-]")]) == p["mu_gg"].as_f64()
                    && parse(&r[column(&h, "e_gi [-]")]) == p["e_gi"].as_f64()
            })
            .unwrap();
        assert_eq!(parse(&row[column(&h, "drag_mean [N]")]), Some(*drag));
    }
    let (svg, _, _) = check_files(&grid_dir);
    assert_eq!(svg, 1 + 1 + 1, "force–velocity, the grid map, one series");
}

const TINY_VARIANTS: &str = r#"{
  "name": "tiny-variants",
  "scene": {"box_side_mm": 80, "roi_half_width_mm": 20},
  "travel_mm": 0.4,
  "numerics": {"dt": 1e-5, "sample_interval_mm": 0.1},
  "sweep": {"velocities_mm_s": [20], "seeds": [1, 2, 3],
            "variants": {"static_friction": ["reset"], "plate_torque": ["on"]}}
}"#;

/// Mean and standard error s/√n of `x`.
fn mean_sem(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn a_variant_campaign_reports_each_variant_with_its_seed_noise() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("variants.sqlite");
    run_spec(dir.path(), &db, "tiny-variants", TINY_VARIANTS);
    let out_dir = dir.path().join("report");
    let out = grainsweep(&["report", "--out", out_dir.to_str().unwrap()], &db);
    assert!(out.status.success(), "{}", stderr(&out));
    let c = Connection::open(&db).unwrap();
    let (h, rows) = csv_rows(&out_dir.join("variants.csv"));
    let labels: Vec<&str> = rows
        .iter()
        .map(|r| r[column(&h, "variant")].as_str())
        .collect();
    assert_eq!(
        labels,
        ["default", "static_friction = reset", "plate_torque = on"]
    );
    let mut base_drag = None;
    for (row, (role, option, name)) in rows.iter().zip([
        ("base", "", ""),
        ("variant", "model.static_friction", "reset"),
        ("variant", "model.plate_torque", "on"),
    ]) {
        // The per-seed figures straight from job_results.
        let per_seed: Vec<(f64, f64, f64, f64)> = c
            .prepare(
                "SELECT drag_mean, drag_std, z_mean, wall_seconds FROM job_results
                 WHERE campaign = 'tiny-variants' AND role = ?1 AND coalesce(coefficient, '') = ?2 AND grid_point = ?3",
            )
            .unwrap()
            .query_map(params![role, option, name], |r| {
                Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
            })
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(per_seed.len(), 3, "{role} {option}");
        assert_eq!(row[column(&h, "seeds [-]")], "3");
        let close = |key: &str, want: f64| {
            let got = parse(&row[column(&h, key)]).unwrap();
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1e-12),
                "{option} {key}: {got} vs {want}"
            );
            got
        };
        let pick =
            |k: usize| -> Vec<f64> { per_seed.iter().map(|s| [s.0, s.1, s.2, s.3][k]).collect() };
        for (k, key) in ["drag", "drag_std", "z", "wall_seconds"].iter().enumerate() {
            let (mean, sem) = mean_sem(&pick(k));
            let mean_key = match *key {
                "drag" | "z" => format!("{key}_mean"),
                other => other.to_string(),
            };
            let unit = match *key {
                "z" => "-",
                "wall_seconds" => "s",
                _ => "N",
            };
            close(&format!("{mean_key} [{unit}]"), mean);
            close(&format!("{key}_sem [{unit}]"), sem);
        }
        let drag = parse(&row[column(&h, "drag_mean [N]")]).unwrap();
        match base_drag {
            None => {
                assert_eq!(row[column(&h, "relative_change [-]")], "");
                base_drag = Some(drag);
            }
            Some(b) => {
                close("relative_change [-]", drag / b - 1.0);
            }
        }
    }
    let md = read(&out_dir.join("report.md"));
    assert!(md.contains("## Model variants against the default model"));
    assert!(md.contains("![Model variants"));
    let texts = svg_texts(&out_dir.join("variants.svg"));
    for want in ["default", "static_friction: reset", "plate_torque: on"] {
        assert!(texts.iter().any(|t| t == want), "{want} in {texts:?}");
    }
}
