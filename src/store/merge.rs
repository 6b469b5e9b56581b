//! Shard databases: reading them without writing, and merging them into one.
//!
//! A campaign run as a SLURM job array writes one SQLite file per task
//! (one database per shard). `merge` copies what the shards hold into one
//! database by job id, in one transaction: campaigns (by name), jobs,
//! campaign memberships, results, samples, packings, and the checkpoints
//! of unfinished jobs, so that the merged file reports like a single run's
//! and can itself be resumed. Copies are insert-or-ignore, so merging again
//! changes nothing; a job present in several files keeps its most advanced
//! row (done before failed before started before pending, then the most
//! steps).
//!
//! Before anything is written every shard is checked: its schema version
//! must be this build's, a campaign of the same name must have the same
//! spec everywhere, and a job finished in two places must have the same
//! results (every column but the wall-clock ones) and the same samples. A
//! refusal or a conflict writes nothing.
//!
//! The merge reads each shard through its own read-only connection rather
//! than ATTACH: SQLite attaches at most 10 files to a connection and cannot
//! detach one inside the transaction that read it, and an array has more
//! shards than that.

use super::{Store, StoreError, MIGRATIONS};
use crate::domain::JobState;
use rusqlite::types::{Value, ValueRef};
use rusqlite::{params_from_iter, Connection, TransactionBehavior};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Result columns that measure the machine, not the job: they differ
/// between two runs of the same job and are no conflict.
const WALL_CLOCK_COLUMNS: [&str; 3] = ["wall_seconds", "particle_steps_per_second", "summary_json"];

/// The tables a merge copies; every table of the schema is here or in
/// [`NOT_MERGED`] (a test checks it).
pub const MERGED: [&str; 8] = [
    "campaigns",
    "jobs",
    "campaign_jobs",
    "results",
    "samples",
    "checkpoints",
    "packings",
    "stability_map",
];

/// Tables of the schema a merge leaves alone: `columns` (units and meanings)
/// is written by the migrations, so every database of one schema version
/// holds the same rows.
pub const NOT_MERGED: [&str; 1] = ["columns"];

/// Why a merge was refused before writing anything.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// SQLite failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The files cannot be merged: other schema versions, other campaign
    /// definitions, missing files.
    #[error("merge refused, nothing written:\n  - {}", .0.join("\n  - "))]
    Refused(Vec<String>),
    /// The same job has different results in two files.
    #[error("{} conflicting job(s), nothing written (the same job id with different results):\n  - {}",
        .0.len(), .0.iter().map(|c| c.to_string()).collect::<Vec<_>>().join("\n  - "))]
    Conflicts(Vec<Conflict>),
}

impl From<rusqlite::Error> for MergeError {
    fn from(e: rusqlite::Error) -> MergeError {
        MergeError::Store(StoreError::Sqlite(e))
    }
}

/// One job whose results differ between two files.
#[derive(Debug, Clone, PartialEq)]
pub struct Conflict {
    /// The job.
    pub job_id: String,
    /// The file that had it first (the output, or an earlier shard).
    pub first: String,
    /// The file that disagrees.
    pub second: String,
    /// What differs, e.g. `drag_mean: 0.1822 against 0.1823`.
    pub difference: String,
}

impl std::fmt::Display for Conflict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "job {}: {} in {} against {}",
            self.job_id, self.difference, self.first, self.second
        )
    }
}

/// What a merge copied (rows new to the output).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MergeReport {
    /// Shard files read.
    pub shards: usize,
    /// Campaigns new to the output.
    pub campaigns: usize,
    /// Jobs new to the output or more advanced than its copy.
    pub jobs: usize,
    /// Results new to the output.
    pub results: usize,
    /// Samples new to the output.
    pub samples: usize,
    /// Checkpoints of unfinished jobs copied.
    pub checkpoints: usize,
}

/// Open a database read-only: nothing is created, migrated or written.
/// Refused if it is missing, empty, another program's or newer than this build.
fn open_read_only(path: &Path) -> Result<Connection, StoreError> {
    Ok(Store::open_read_only(path)?.conn)
}

impl Store {
    /// Ids of the jobs of campaign `name` (none if there is no such campaign).
    pub fn campaign_job_ids(&self, name: &str) -> Result<Vec<String>, StoreError> {
        let mut st = self.conn.prepare_cached(
            "SELECT DISTINCT cj.job_id FROM campaign_jobs cj JOIN campaigns c ON c.id = cj.campaign_id
             WHERE c.name = ?1 ORDER BY cj.job_id",
        )?;
        let ids = st
            .query_map([name], |r| r.get(0))?
            .collect::<Result<Vec<String>, _>>()?;
        Ok(ids)
    }
}

/// The column names of `table`, in order.
fn columns(conn: &Connection, table: &str) -> Result<Vec<String>, rusqlite::Error> {
    let mut st = conn.prepare(&format!("PRAGMA table_info({table})"))?;
    let names = st
        .query_map([], |r| r.get::<_, String>(1))?
        .collect::<Result<Vec<_>, _>>()?;
    Ok(names)
}

/// What must agree between two copies of a finished job: its results but
/// the wall-clock ones, and a digest of its samples.
#[derive(Debug, Clone, PartialEq)]
struct Fingerprint {
    /// (column, value) of the results row.
    results: Vec<(String, Value)>,
    /// Number of samples and a digest of their bits.
    samples: (u64, u64),
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Null => "NULL".into(),
        Value::Integer(i) => i.to_string(),
        Value::Real(x) => format!("{x:e}"),
        Value::Text(t) => format!("'{t}'"),
        Value::Blob(b) => format!("a blob of {} bytes", b.len()),
    }
}

impl Fingerprint {
    /// The first difference between two fingerprints of one job, if any.
    fn difference(&self, other: &Fingerprint) -> Option<String> {
        for ((name, a), (_, b)) in self.results.iter().zip(&other.results) {
            let same = match (a, b) {
                (Value::Real(x), Value::Real(y)) => x.to_bits() == y.to_bits(),
                _ => a == b,
            };
            if !same {
                return Some(format!(
                    "{name} = {} against {}",
                    value_text(a),
                    value_text(b)
                ));
            }
        }
        if self.samples != other.samples {
            return Some(format!(
                "the samples differ ({} against {} rows, digests {:016x} and {:016x})",
                self.samples.0, other.samples.0, self.samples.1, other.samples.1
            ));
        }
        None
    }
}

/// Bytes of a value in which equal bytes mean equal bits.
fn push_value(buf: &mut Vec<u8>, v: ValueRef<'_>) {
    match v {
        ValueRef::Null => buf.push(0),
        ValueRef::Integer(i) => {
            buf.push(1);
            buf.extend_from_slice(&i.to_le_bytes());
        }
        ValueRef::Real(x) => {
            buf.push(2);
            buf.extend_from_slice(&x.to_bits().to_le_bytes());
        }
        ValueRef::Text(t) | ValueRef::Blob(t) => {
            buf.push(3);
            buf.extend_from_slice(&(t.len() as u64).to_le_bytes());
            buf.extend_from_slice(t);
        }
    }
}

/// The fingerprint of every finished job of a database.
fn fingerprints(conn: &Connection) -> Result<HashMap<String, Fingerprint>, rusqlite::Error> {
    let compared: Vec<String> = columns(conn, "results")?
        .into_iter()
        .filter(|c| c != "job_id" && !WALL_CLOCK_COLUMNS.contains(&c.as_str()))
        .collect();
    let mut out = HashMap::new();
    let mut st = conn.prepare(&format!(
        "SELECT job_id, {} FROM results ORDER BY job_id",
        compared.join(", ")
    ))?;
    let mut rows = st.query([])?;
    while let Some(r) = rows.next()? {
        let id: String = r.get(0)?;
        let results = compared
            .iter()
            .enumerate()
            .map(|(k, name)| Ok((name.clone(), r.get::<_, Value>(k + 1)?)))
            .collect::<Result<Vec<_>, rusqlite::Error>>()?;
        out.insert(
            id,
            Fingerprint {
                results,
                samples: (0, 0),
            },
        );
    }
    let mut st = conn.prepare("SELECT * FROM samples ORDER BY job_id, idx")?;
    let n = st.column_count();
    let mut rows = st.query([])?;
    let mut current: Option<(String, u64, Vec<u8>)> = None;
    let finish = |c: Option<(String, u64, Vec<u8>)>, out: &mut HashMap<String, Fingerprint>| {
        if let Some((id, count, bytes)) = c {
            if let Some(f) = out.get_mut(&id) {
                let mut fnv = fnv::FnvHasher::default();
                std::hash::Hasher::write(&mut fnv, &bytes);
                f.samples = (count, std::hash::Hasher::finish(&fnv));
            }
        }
    };
    while let Some(r) = rows.next()? {
        let id: String = r.get(0)?;
        if current.as_ref().is_none_or(|(c, _, _)| *c != id) {
            finish(current.take(), &mut out);
            current = Some((id, 0, Vec::new()));
        }
        let (_, count, bytes) = current.as_mut().expect("a current job");
        *count += 1;
        for k in 1..n {
            push_value(bytes, r.get_ref(k)?);
        }
    }
    finish(current.take(), &mut out);
    Ok(out)
}

/// The campaigns of a database: name -> canonical spec JSON.
fn campaign_specs(conn: &Connection) -> Result<Vec<(String, String)>, rusqlite::Error> {
    let mut st = conn.prepare("SELECT name, spec_json FROM campaigns ORDER BY id")?;
    let rows = st
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
        .collect::<Result<Vec<_>, _>>()?;
    Ok(rows)
}

/// How far the job in `column` has come ([`JobState::rank`]), as SQL, for
/// choosing between two copies of a job.
fn rank_of(column: &str) -> String {
    let cases: String = JobState::ALL
        .iter()
        .map(|s| format!(" WHEN '{s}' THEN {}", s.rank()))
        .collect();
    format!("CASE {column}{cases} END")
}

/// Copy every row of `select` on `from` through the prepared `insert`;
/// returns the rows the insert changed.
fn copy_rows(
    from: &Connection,
    select: &str,
    select_params: &[&dyn rusqlite::ToSql],
    insert: &mut rusqlite::CachedStatement<'_>,
    map: &dyn Fn(&mut Vec<Value>),
) -> Result<usize, rusqlite::Error> {
    let mut st = from.prepare(select)?;
    let n = st.column_count();
    let mut rows = st.query(select_params)?;
    let mut changed = 0;
    while let Some(r) = rows.next()? {
        let mut values = (0..n)
            .map(|k| r.get::<_, Value>(k))
            .collect::<Result<Vec<_>, _>>()?;
        map(&mut values);
        changed += insert.execute(params_from_iter(values.iter()))?;
    }
    Ok(changed)
}

/// A file as messages name it.
fn label(path: &Path) -> String {
    path.display().to_string()
}

/// Merge `shards` into the database at `out` (created if needed). Nothing
/// is written unless every shard can be merged without conflict.
pub fn merge(out: &Path, shards: &[PathBuf]) -> Result<MergeReport, MergeError> {
    let known = MIGRATIONS.len() as i64;
    let mut problems = Vec::new();
    let out_canonical = out.canonicalize().ok();
    let mut sources: Vec<(PathBuf, Connection)> = Vec::new();
    for path in shards {
        let canonical = path.canonicalize().ok();
        if canonical.is_some() && canonical == out_canonical {
            problems.push(format!(
                "{}: is the output itself; name the output first and the shards after it",
                label(path)
            ));
            continue;
        }
        if sources
            .iter()
            .any(|(p, _)| canonical.is_some() && p.canonicalize().ok() == canonical)
        {
            continue; // the same shard twice: once is enough
        }
        match open_read_only(path) {
            Ok(conn) => {
                let found: i64 = conn.query_row("PRAGMA user_version", [], |r| r.get(0))?;
                if found != known {
                    problems.push(format!(
                        "{}: schema version {found}, but this grainsweep writes version {known}: \
                         merge only shards written by the same grainsweep",
                        label(path)
                    ));
                } else {
                    sources.push((path.clone(), conn));
                }
            }
            Err(e) => problems.push(format!("{}: {e}", label(path))),
        }
    }
    if sources.is_empty() && problems.is_empty() {
        problems.push("no shard databases given".into());
    }
    // The output as it is now, if it exists: its campaigns and results count.
    let existing = if out.is_file() {
        match open_read_only(out) {
            Ok(c) => Some(c),
            Err(e) => {
                problems.push(format!("{}: {e}", label(out)));
                None
            }
        }
    } else {
        None
    };
    let mut specs: HashMap<String, (String, String)> = HashMap::new();
    let mut seen: HashMap<String, (Fingerprint, String)> = HashMap::new();
    let mut conflicts = Vec::new();
    let inputs = existing
        .iter()
        .map(|c| (out.to_path_buf(), c))
        .chain(sources.iter().map(|(p, c)| (p.clone(), c)));
    for (path, conn) in inputs {
        let here = label(&path);
        for (name, spec) in campaign_specs(conn)? {
            match specs.get(&name) {
                Some((other, there)) if *other != spec => problems.push(format!(
                    "campaign '{name}' has another definition in {here} than in {there}: \
                     shards of one campaign come from one spec"
                )),
                Some(_) => {}
                None => {
                    specs.insert(name, (spec, here.clone()));
                }
            }
        }
        let mut found: Vec<(String, Fingerprint)> = fingerprints(conn)?.into_iter().collect();
        found.sort_by(|a, b| a.0.cmp(&b.0));
        for (id, fp) in found {
            match seen.get(&id) {
                Some((first, there)) => {
                    if let Some(difference) = first.difference(&fp) {
                        conflicts.push(Conflict {
                            job_id: id,
                            first: there.clone(),
                            second: here.clone(),
                            difference,
                        });
                    }
                }
                None => {
                    seen.insert(id, (fp, here.clone()));
                }
            }
        }
    }
    if !problems.is_empty() {
        return Err(MergeError::Refused(problems));
    }
    if !conflicts.is_empty() {
        return Err(MergeError::Conflicts(conflicts));
    }
    drop(existing);

    let mut store = Store::open(out)?;
    let tx = store
        .conn
        .transaction_with_behavior(TransactionBehavior::Immediate)?;
    let mut report = MergeReport {
        shards: sources.len(),
        ..MergeReport::default()
    };
    let campaign_columns: Vec<String> = columns(&tx, "campaigns")?
        .into_iter()
        .filter(|c| c != "id")
        .collect();
    let job_columns = columns(&tx, "jobs")?;
    let member_columns = columns(&tx, "campaign_jobs")?;
    let marks = |n: usize| vec!["?"; n].join(", ");
    let count_checkpoints = |tx: &Connection| -> Result<i64, rusqlite::Error> {
        tx.query_row("SELECT COUNT(*) FROM checkpoints", [], |r| r.get(0))
    };
    let checkpoints_before = count_checkpoints(&tx)?;
    for (_, conn) in &sources {
        // Campaigns by name; the output numbers them its own way.
        {
            let mut insert = tx.prepare_cached(&format!(
                "INSERT OR IGNORE INTO campaigns ({}) VALUES ({})",
                campaign_columns.join(", "),
                marks(campaign_columns.len())
            ))?;
            report.campaigns += copy_rows(
                conn,
                &format!(
                    "SELECT {} FROM campaigns ORDER BY id",
                    campaign_columns.join(", ")
                ),
                &[],
                &mut insert,
                &|_| {},
            )?;
        }
        let mut ids: HashMap<i64, i64> = HashMap::new();
        {
            let mut st = conn.prepare("SELECT id, name FROM campaigns")?;
            let rows = st
                .query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?)))?
                .collect::<Result<Vec<_>, _>>()?;
            for (id, name) in rows {
                let mine: i64 =
                    tx.query_row("SELECT id FROM campaigns WHERE name = ?1", [&name], |r| {
                        r.get(0)
                    })?;
                ids.insert(id, mine);
            }
        }
        // Jobs: new ones inserted, known ones replaced by a more advanced copy.
        {
            let updates: Vec<String> = job_columns
                .iter()
                .filter(|c| *c != "id")
                .map(|c| format!("{c} = excluded.{c}"))
                .collect();
            let mut upsert = tx.prepare_cached(&format!(
                "INSERT INTO jobs ({cols}) VALUES ({marks}) ON CONFLICT (id) DO UPDATE SET {updates}
                 WHERE {new} > {old} OR ({new} = {old} AND excluded.progress_step > jobs.progress_step)",
                cols = job_columns.join(", "),
                marks = marks(job_columns.len()),
                updates = updates.join(", "),
                new = rank_of("excluded.state"),
                old = rank_of("jobs.state"),
            ))?;
            report.jobs += copy_rows(
                conn,
                &format!("SELECT {} FROM jobs ORDER BY rowid", job_columns.join(", ")),
                &[],
                &mut upsert,
                &|_| {},
            )?;
        }
        {
            let position = member_columns
                .iter()
                .position(|c| c == "campaign_id")
                .expect("campaign_jobs has campaign_id");
            let mut insert = tx.prepare_cached(&format!(
                "INSERT OR IGNORE INTO campaign_jobs ({}) VALUES ({})",
                member_columns.join(", "),
                marks(member_columns.len())
            ))?;
            copy_rows(
                conn,
                &format!(
                    "SELECT {} FROM campaign_jobs ORDER BY rowid",
                    member_columns.join(", ")
                ),
                &[],
                &mut insert,
                &|row| {
                    if let Value::Integer(id) = row[position] {
                        row[position] = Value::Integer(ids[&id]);
                    }
                },
            )?;
        }
        for (table, filter, count) in [
            ("results", "", Some(&mut report.results)),
            ("samples", "", Some(&mut report.samples)),
            ("packings", "", None),
            // A point of the map the output already holds is kept.
            ("stability_map", "", None),
            // Checkpoints only of the jobs this shard has not finished.
            (
                "checkpoints",
                "WHERE job_id IN (SELECT id FROM jobs WHERE state <> ?1)",
                None,
            ),
        ] {
            let cols = columns(&tx, table)?;
            let mut insert = tx.prepare_cached(&format!(
                "INSERT OR IGNORE INTO {table} ({}) VALUES ({})",
                cols.join(", "),
                marks(cols.len())
            ))?;
            let done: &[&dyn rusqlite::ToSql] = if filter.is_empty() {
                &[]
            } else {
                &[&JobState::Done]
            };
            let n = copy_rows(
                conn,
                &format!("SELECT {} FROM {table} {filter}", cols.join(", ")),
                done,
                &mut insert,
                &|_| {},
            )?;
            if let Some(c) = count {
                *c += n;
            }
        }
    }
    // A job done in one shard needs no checkpoint from another.
    tx.execute(
        "DELETE FROM checkpoints WHERE job_id IN (SELECT id FROM jobs WHERE state = ?1)",
        [JobState::Done],
    )?;
    report.checkpoints = (count_checkpoints(&tx)? - checkpoints_before).max(0) as usize;
    tx.commit()?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_of_the_schema_has_a_merge_rule() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("s.sqlite")).unwrap();
        let mut st = store
            .connection()
            .prepare(
                "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%'",
            )
            .unwrap();
        let tables: Vec<String> = st
            .query_map([], |r| r.get(0))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert!(tables.len() >= MERGED.len());
        for t in tables {
            assert!(
                MERGED.contains(&t.as_str()) || NOT_MERGED.contains(&t.as_str()),
                "table {t} is neither merged nor listed as left alone: decide in store/merge.rs"
            );
        }
    }
}
