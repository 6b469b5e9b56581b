//! The SQLite store: opening (pragmas, migrations) and typed reads and
//! writes. It knows jobs, results and blobs, never what a contact is.
//!
//! Migrations follow cargo's use of SQLite: `schema/NNNN_*.sql` files are
//! applied in order inside one exclusive transaction and tracked with
//! `PRAGMA user_version`; pragmas are set outside it. A database written by a
//! newer grainsweep is refused.

pub mod accuracy;
pub mod merge;
pub mod stability;
pub mod views;
pub mod writer;

use crate::domain::{JobState, Role};
use crate::engine::observe::Sample;
use crate::engine::Summary;
use rusqlite::{params, Connection, OpenFlags, OptionalExtension, TransactionBehavior};
use std::path::Path;
use std::time::Duration;

/// The migrations, in order; `user_version` is the number applied.
pub const MIGRATIONS: &[(&str, &str)] = &[
    ("0001_init", include_str!("../../schema/0001_init.sql")),
    (
        "0002_core_sql_views_and_units",
        include_str!("../../schema/0002_core_sql_views_and_units.sql"),
    ),
    (
        "0003_model_variants",
        include_str!("../../schema/0003_model_variants.sql"),
    ),
    (
        "0004_numerics_alternatives",
        include_str!("../../schema/0004_numerics_alternatives.sql"),
    ),
    (
        "0005_stability_map",
        include_str!("../../schema/0005_stability_map.sql"),
    ),
];

/// How many checkpoints of a job are kept (the newest).
pub const CHECKPOINTS_KEPT: usize = 2;

/// How often `Store::open` tries when another process holds the new file.
const OPEN_ATTEMPTS: usize = 20;

/// Whether SQLite refused for a lock another connection holds.
fn is_busy(e: &rusqlite::Error) -> bool {
    matches!(
        e.sqlite_error_code(),
        Some(rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked)
    )
}

/// How long a connection waits for another process's lock [ms].
const BUSY_TIMEOUT_MS: u64 = 30_000;

/// Errors of the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite failed.
    #[error("database: {0}")]
    Sqlite(#[from] rusqlite::Error),
    /// The database was written by a newer grainsweep.
    #[error("the database has schema version {found}, newer than this grainsweep knows ({known}); use a newer grainsweep or another --db")]
    TooNew {
        /// Version in the file.
        found: i64,
        /// Latest version this build knows.
        known: i64,
    },
    /// Something in the database is not what this build expects.
    #[error("database: {0}")]
    Corrupt(String),
    /// The directory of the database file does not exist.
    #[error("--db: {db}: the directory {dir} does not exist; create it or give another --db")]
    NoDirectory {
        /// The database path.
        db: String,
        /// Its missing directory.
        dir: String,
    },
    /// A command that reads was given a file that does not exist.
    #[error("--db: {0} does not exist; `grainsweep run SPEC --db {0}` creates it")]
    Missing(String),
    /// A command that reads was given an empty file (or one with no tables).
    #[error(
        "--db: {0} is empty: it holds no campaign yet; `grainsweep run SPEC --db {0}` runs one"
    )]
    Empty(String),
    /// The file is another program's database (or not SQLite at all).
    #[error("--db: {0} is not a grainsweep database (no schema version, and tables that are not grainsweep's)")]
    Foreign(String),
    /// A command that needs the current schema was given an older database.
    #[error("--db: {db} has schema version {found}, older than this grainsweep's {known}; `grainsweep run` upgrades it (commands that read never write)")]
    TooOld {
        /// The database path.
        db: String,
        /// Version in the file.
        found: i64,
        /// Latest version this build knows.
        known: i64,
    },
}

impl StoreError {
    /// Whether the user fixes it with another --db or another grainsweep (exit code 2).
    pub fn is_usage(&self) -> bool {
        !matches!(self, StoreError::Sqlite(_) | StoreError::Corrupt(_))
    }
}

/// Whether the open file is not a grainsweep database: not SQLite, or
/// SQLite with no schema version but tables of its own.
fn foreign(conn: &Connection) -> Result<bool, StoreError> {
    let version: i64 = match conn.query_row("PRAGMA user_version", [], |r| r.get(0)) {
        Ok(v) => v,
        Err(rusqlite::Error::SqliteFailure(e, _))
            if e.code == rusqlite::ErrorCode::NotADatabase =>
        {
            return Ok(true)
        }
        Err(e) => return Err(e.into()),
    };
    if version != 0 {
        return Ok(false);
    }
    let tables: i64 = conn.query_row("SELECT COUNT(*) FROM sqlite_master", [], |r| r.get(0))?;
    Ok(tables > 0)
}

/// The missing directory of a database path, if its directory does not exist.
pub fn missing_directory(path: &Path) -> Option<StoreError> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty())?;
    (!dir.is_dir()).then(|| StoreError::NoDirectory {
        db: path.display().to_string(),
        dir: dir.display().to_string(),
    })
}

/// An open database.
#[derive(Debug)]
pub struct Store {
    conn: Connection,
}

/// Extend the lease of a running job and record its progress; false if the
/// lease is not `owner`'s (any more).
fn renew_lease(
    conn: &Connection,
    job: &str,
    owner: &str,
    step: u64,
    lease_seconds: f64,
) -> Result<bool, StoreError> {
    let n = conn.execute(
        "UPDATE jobs SET lease_expires_at = ?3, progress_step = ?4
         WHERE id = ?1 AND lease_owner = ?2 AND state = ?5",
        params![
            job,
            owner,
            now_unix() + lease_seconds,
            step as i64,
            JobState::Running
        ],
    )?;
    Ok(n == 1)
}

/// Current UTC time as ISO 8601 (RFC 3339, second precision), e.g. 2026-12-15T01:00:00Z.
pub fn now_iso() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

/// Current time in unix seconds.
pub fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// A job as the campaign expands it.
#[derive(Debug, Clone, PartialEq)]
pub struct NewJob {
    /// Stable id.
    pub id: String,
    /// The resolved configuration, canonical JSON.
    pub config_json: String,
    /// Scene label.
    pub scene: String,
    /// Grain count.
    pub grains: u64,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Travel [m].
    pub travel: f64,
    /// Packing seed.
    pub seed: u64,
    /// Time step [s].
    pub dt: f64,
    /// Contact law name.
    pub law: String,
    /// The ten coefficients, in `Coefficients::KEYS` order.
    pub coefficients: [f64; 10],
    /// Steps of the travel.
    pub total_steps: u64,
    /// JSON of the choice `numerics: "auto"` made for it, else empty.
    pub numerics_choice: String,
}

/// Why a job belongs to a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Membership {
    /// The job.
    pub job_id: String,
    /// What the job is in the campaign.
    pub role: Role,
}

/// What registering a campaign changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Registration {
    /// The campaign's row id.
    pub campaign_id: i64,
    /// Jobs new to the database.
    pub added: usize,
    /// Jobs of the spec already in the database (from any campaign).
    pub known: usize,
    /// Jobs that left the campaign because the spec changed (kept in the database).
    pub dropped: usize,
}

/// A job taken by a runner.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimedJob {
    /// Job id.
    pub id: String,
    /// Its configuration JSON.
    pub config_json: String,
    /// The state it was taken from.
    pub previous_state: JobState,
    /// Attempts so far, this one included.
    pub attempts: i64,
}

/// Job counts of a campaign by state.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StateCounts {
    /// Campaign name.
    pub campaign: String,
    /// (state, count), every state listed.
    pub counts: Vec<(JobState, i64)>,
}

/// A job as `status` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct JobStatus {
    /// Job id.
    pub id: String,
    /// State.
    pub state: JobState,
    /// Steps done (at the last heartbeat or checkpoint).
    pub progress_step: i64,
    /// Steps of the travel.
    pub total_steps: i64,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Seed.
    pub seed: i64,
    /// Owner of the lease.
    pub lease_owner: Option<String>,
    /// Lease expiry [unix s].
    pub lease_expires_at: Option<f64>,
    /// Error message of a failed or unstable job.
    pub error: Option<String>,
}

impl Store {
    /// Open (creating if needed) the database at `path`, set the pragmas and
    /// apply pending migrations.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        if let Some(e) = missing_directory(path) {
            return Err(e);
        }
        // Two processes that open a new file at once race for the switch to
        // WAL and the first migration; SQLite answers such a lock conflict
        // with "busy" at once, without its busy handler (it would deadlock),
        // so the loser opens again after a pause.
        let mut pause = Duration::from_millis(10);
        for _ in 0..OPEN_ATTEMPTS - 1 {
            match Store::open_once(path) {
                Err(StoreError::Sqlite(e)) if is_busy(&e) => {
                    std::thread::sleep(pause);
                    pause = (pause * 2).min(Duration::from_millis(500));
                }
                other => return other,
            }
        }
        Store::open_once(path)
    }

    fn open_once(path: &Path) -> Result<Store, StoreError> {
        let conn = Connection::open(path)?;
        conn.busy_timeout(Duration::from_millis(BUSY_TIMEOUT_MS))?;
        // Another program's database is refused before anything is written to it.
        if foreign(&conn)? {
            return Err(StoreError::Foreign(path.display().to_string()));
        }
        // WAL lets readers (status, report) work while a run writes; FULL
        // sync makes every committed result survive a power cut.
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "FULL")?;
        conn.pragma_update(None, "foreign_keys", true)?;
        let mut store = Store { conn };
        store.migrate()?;
        Ok(store)
    }

    /// Open an existing grainsweep database for reading only: never
    /// created, migrated or switched to WAL, so the file stays byte for byte
    /// as it was. A missing, empty, foreign or newer file is refused; an
    /// older grainsweep database is opened as it is (see
    /// [`Store::require_current`]).
    pub fn open_read_only(path: &Path) -> Result<Store, StoreError> {
        let label = path.display().to_string();
        if let Some(e) = missing_directory(path) {
            return Err(e);
        }
        if !path.is_file() {
            return Err(StoreError::Missing(label));
        }
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )?;
        conn.busy_timeout(Duration::from_millis(BUSY_TIMEOUT_MS))?;
        if foreign(&conn)? {
            return Err(StoreError::Foreign(label));
        }
        let store = Store { conn };
        let version = store.schema_version()?;
        let known = MIGRATIONS.len() as i64;
        if version > known {
            return Err(StoreError::TooNew {
                found: version,
                known,
            });
        }
        if version == 0 {
            return Err(StoreError::Empty(label));
        }
        Ok(store)
    }

    /// Refuse a database of an older schema (what needs the current views).
    pub fn require_current(&self, path: &Path) -> Result<(), StoreError> {
        let found = self.schema_version()?;
        let known = MIGRATIONS.len() as i64;
        if found < known {
            return Err(StoreError::TooOld {
                db: path.display().to_string(),
                found,
                known,
            });
        }
        Ok(())
    }

    /// The schema version of the database.
    pub fn schema_version(&self) -> Result<i64, StoreError> {
        Ok(self
            .conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))?)
    }

    fn migrate(&mut self) -> Result<(), StoreError> {
        let known = MIGRATIONS.len() as i64;
        let found = self.schema_version()?;
        if found > known {
            return Err(StoreError::TooNew { found, known });
        }
        if found == known {
            return Ok(());
        }
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Exclusive)?;
        // Another process may have migrated while this one waited for the lock.
        let found: i64 = tx.query_row("PRAGMA user_version", [], |r| r.get(0))?;
        if found > known {
            return Err(StoreError::TooNew { found, known });
        }
        for (_, sql) in &MIGRATIONS[found as usize..] {
            tx.execute_batch(sql)?;
        }
        tx.pragma_update(None, "user_version", known)?;
        tx.commit()?;
        Ok(())
    }

    /// The raw connection, for read-only queries of the views.
    pub fn connection(&self) -> &Connection {
        &self.conn
    }

    /// Record a campaign's spec and jobs: new jobs are inserted, known ones
    /// kept as they are, members no longer in the spec dropped from it.
    pub fn register_campaign(
        &mut self,
        name: &str,
        spec_json: &str,
        jobs: &[NewJob],
        members: &[Membership],
    ) -> Result<Registration, StoreError> {
        let now = now_iso();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute(
            "INSERT INTO campaigns (name, spec_json, created_at, updated_at) VALUES (?1, ?2, ?3, ?3)
             ON CONFLICT (name) DO UPDATE SET spec_json = excluded.spec_json, updated_at = excluded.updated_at",
            params![name, spec_json, now],
        )?;
        let campaign_id: i64 =
            tx.query_row("SELECT id FROM campaigns WHERE name = ?1", [name], |r| {
                r.get(0)
            })?;
        let mut added = 0;
        {
            let mut insert = tx.prepare_cached(
                "INSERT OR IGNORE INTO jobs (id, model_version, config_json, scene, grains, v0, travel, seed, dt, law,
                     mu_gg, mu_gi, mu_gw, e_gg, e_gi, e_gw, mu_base_dyn_g, mu_base_stat_g, mu_base_dyn_i, v_threshold,
                     total_steps, created_at, numerics_choice)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23)",
            )?;
            for j in jobs {
                let c = &j.coefficients;
                added += insert.execute(params![
                    j.id,
                    crate::engine::MODEL_VERSION,
                    j.config_json,
                    j.scene,
                    j.grains as i64,
                    j.v0,
                    j.travel,
                    j.seed as i64,
                    j.dt,
                    j.law,
                    c[0],
                    c[1],
                    c[2],
                    c[3],
                    c[4],
                    c[5],
                    c[6],
                    c[7],
                    c[8],
                    c[9],
                    j.total_steps as i64,
                    now,
                    j.numerics_choice
                ])?;
            }
            // A job another campaign already holds keeps its results; the
            // choice of `auto` that led here is recorded on it all the same.
            let mut choice = tx.prepare_cached(
                "UPDATE jobs SET numerics_choice = ?2 WHERE id = ?1 AND ?2 != '' AND numerics_choice != ?2",
            )?;
            for j in jobs {
                choice.execute(params![j.id, j.numerics_choice])?;
            }
        }
        tx.execute("CREATE TEMP TABLE IF NOT EXISTS spec_members (job_id TEXT, role TEXT, coefficient TEXT, grid_point TEXT)", [])?;
        tx.execute("DELETE FROM spec_members", [])?;
        {
            let mut member = tx.prepare_cached(
                "INSERT OR IGNORE INTO campaign_jobs (campaign_id, job_id, role, coefficient, level, grid_point)
                 VALUES (?1, ?2, ?3, NULLIF(?4, ''), ?5, ?6)",
            )?;
            let mut listed =
                tx.prepare_cached("INSERT INTO spec_members VALUES (?1, ?2, NULLIF(?3, ''), ?4)")?;
            for m in members {
                let (role, coefficient, level, grid_point) = m.role.columns();
                member.execute(params![
                    campaign_id,
                    m.job_id,
                    role,
                    coefficient,
                    level,
                    grid_point
                ])?;
                listed.execute(params![m.job_id, role, coefficient, grid_point])?;
            }
        }
        let dropped = tx.execute(
            "DELETE FROM campaign_jobs WHERE campaign_id = ?1 AND NOT EXISTS (
                 SELECT 1 FROM spec_members s WHERE s.job_id = campaign_jobs.job_id AND s.role = campaign_jobs.role
                   AND s.coefficient IS campaign_jobs.coefficient AND s.grid_point = campaign_jobs.grid_point)",
            [campaign_id],
        )?;
        tx.execute("DROP TABLE spec_members", [])?;
        tx.commit()?;
        Ok(Registration {
            campaign_id,
            added,
            known: jobs.len() - added,
            dropped,
        })
    }

    /// The id of campaign `name`, if any.
    pub fn campaign_id(&self, name: &str) -> Result<Option<i64>, StoreError> {
        Ok(self
            .conn
            .query_row("SELECT id FROM campaigns WHERE name = ?1", [name], |r| {
                r.get(0)
            })
            .optional()?)
    }

    /// Ids of all campaigns, oldest first.
    pub fn campaign_ids(&self) -> Result<Vec<i64>, StoreError> {
        let mut st = self
            .conn
            .prepare_cached("SELECT id FROM campaigns ORDER BY id")?;
        let ids = st
            .query_map([], |r| r.get(0))?
            .collect::<Result<Vec<i64>, _>>()?;
        Ok(ids)
    }

    /// Remove a campaign and its memberships; its jobs, results and
    /// checkpoints stay. Returns how many jobs now belong to no campaign.
    pub fn forget_campaign(&mut self, campaign_id: i64) -> Result<usize, StoreError> {
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute(
            "DELETE FROM campaign_jobs WHERE campaign_id = ?1",
            [campaign_id],
        )?;
        tx.execute("DELETE FROM campaigns WHERE id = ?1", [campaign_id])?;
        let orphans: i64 = tx.query_row(
            "SELECT COUNT(*) FROM jobs WHERE id NOT IN (SELECT job_id FROM campaign_jobs)",
            [],
            |r| r.get(0),
        )?;
        tx.commit()?;
        Ok(orphans as usize)
    }

    /// Names of all campaigns, oldest first.
    pub fn campaign_names(&self) -> Result<Vec<String>, StoreError> {
        let mut st = self
            .conn
            .prepare_cached("SELECT name FROM campaigns ORDER BY id")?;
        let names = st
            .query_map([], |r| r.get(0))?
            .collect::<Result<Vec<String>, _>>()?;
        Ok(names)
    }

    /// Take the next job of the campaign that nobody runs: pending,
    /// interrupted, or running under a lease that expired or whose owner
    /// `is_dead`. The lease lasts `lease_seconds`.
    pub fn claim_job(
        &mut self,
        campaign_id: i64,
        owner: &str,
        lease_seconds: f64,
        is_dead: &dyn Fn(&str) -> bool,
    ) -> Result<Option<ClaimedJob>, StoreError> {
        let now = now_unix();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        type Candidate = (String, String, JobState, Option<String>, Option<f64>, i64);
        let candidates: Vec<Candidate> = {
            let mut st = tx.prepare_cached(
                "SELECT j.id, j.config_json, j.state, j.lease_owner, j.lease_expires_at, j.attempts
                 FROM jobs j
                 WHERE j.state IN (?2, ?3, ?4)
                   AND j.id IN (SELECT job_id FROM campaign_jobs WHERE campaign_id = ?1)
                 ORDER BY j.rowid",
            )?;
            let takeable = (JobState::Pending, JobState::Interrupted, JobState::Running);
            let rows = st.query_map(
                params![campaign_id, takeable.0, takeable.1, takeable.2],
                |r| {
                    Ok((
                        r.get(0)?,
                        r.get(1)?,
                        r.get(2)?,
                        r.get(3)?,
                        r.get(4)?,
                        r.get(5)?,
                    ))
                },
            )?;
            rows.collect::<Result<_, _>>()?
        };
        let mut chosen = None;
        for (id, config_json, state, lease_owner, expires, attempts) in candidates {
            let free = match state {
                JobState::Running => {
                    expires.is_none_or(|e| e < now) || lease_owner.as_deref().is_none_or(is_dead)
                }
                _ => true,
            };
            if free {
                chosen = Some(ClaimedJob {
                    id,
                    config_json,
                    previous_state: state,
                    attempts: attempts + 1,
                });
                break;
            }
        }
        if let Some(job) = &chosen {
            tx.execute(
                "UPDATE jobs SET state = ?5, lease_owner = ?2, lease_expires_at = ?3,
                     attempts = attempts + 1, started_at = COALESCE(started_at, ?4)
                 WHERE id = ?1",
                params![
                    job.id,
                    owner,
                    now + lease_seconds,
                    now_iso(),
                    JobState::Running
                ],
            )?;
        }
        tx.commit()?;
        Ok(chosen)
    }

    /// Extend the lease and record progress; false if the lease is no longer ours.
    pub fn heartbeat(
        &mut self,
        job: &str,
        owner: &str,
        step: u64,
        lease_seconds: f64,
    ) -> Result<bool, StoreError> {
        renew_lease(&self.conn, job, owner, step, lease_seconds)
    }

    /// Store a checkpoint with the job's wall time of stepping so far [s]
    /// and keep only the newest [`CHECKPOINTS_KEPT`]; false (and nothing
    /// written) if the lease is no longer ours.
    pub fn write_checkpoint(
        &mut self,
        job: &str,
        owner: &str,
        step: u64,
        state: &[u8],
        wall_seconds: f64,
        lease_seconds: f64,
    ) -> Result<bool, StoreError> {
        let keep = CHECKPOINTS_KEPT;
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        if !renew_lease(&tx, job, owner, step, lease_seconds)? {
            return Ok(false);
        }
        tx.execute(
            "INSERT OR REPLACE INTO checkpoints (job_id, step, created_at, state, wall_seconds)
             VALUES (?1, ?2, ?3, ?4, ?5)",
            params![job, step as i64, now_iso(), state, wall_seconds],
        )?;
        tx.execute(
            "DELETE FROM checkpoints WHERE job_id = ?1 AND step NOT IN (
                 SELECT step FROM checkpoints WHERE job_id = ?1 ORDER BY step DESC LIMIT ?2)",
            params![job, keep as i64],
        )?;
        crate::fault::reached(crate::fault::Point::Checkpoint);
        tx.commit()?;
        Ok(true)
    }

    /// Checkpoints of a job, newest first: (step, encoded state, wall
    /// seconds of stepping up to it over every attempt).
    pub fn checkpoints(&self, job: &str) -> Result<Vec<(u64, Vec<u8>, f64)>, StoreError> {
        let mut st = self.conn.prepare_cached(
            "SELECT step, state, wall_seconds FROM checkpoints WHERE job_id = ?1 ORDER BY step DESC",
        )?;
        let rows = st.query_map([job], |r| {
            Ok((r.get::<_, i64>(0)? as u64, r.get(1)?, r.get(2)?))
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Remove one checkpoint (a damaged one).
    pub fn delete_checkpoint(&mut self, job: &str, step: u64) -> Result<(), StoreError> {
        self.conn.execute(
            "DELETE FROM checkpoints WHERE job_id = ?1 AND step = ?2",
            params![job, step as i64],
        )?;
        Ok(())
    }

    /// Commit a finished job: results, samples and state in one transaction;
    /// false (and nothing written) if the lease is no longer ours.
    pub fn finish_job(
        &mut self,
        job: &str,
        owner: &str,
        summary: &Summary,
        samples: &[Sample],
    ) -> Result<bool, StoreError> {
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let ours = tx.execute(
            "UPDATE jobs SET state = ?5, lease_owner = NULL, lease_expires_at = NULL, progress_step = ?3,
                 error = NULL, finished_at = ?4
             WHERE id = ?1 AND lease_owner = ?2 AND state = ?6",
            params![
                job,
                owner,
                summary.steps as i64,
                now_iso(),
                JobState::Done,
                JobState::Running
            ],
        )? == 1;
        if !ours {
            return Ok(false);
        }
        let s = summary;
        let json = serde_json::to_string(s).map_err(|e| StoreError::Corrupt(e.to_string()))?;
        tx.execute(
            "INSERT OR REPLACE INTO results (job_id, drag_mean, drag_std, drag_min, drag_max, lift_mean,
                 intruder_basal_friction, pull_mean, z_mean, rho_mean, nonrattlers_mean, rattlers_mean,
                 roi_z_mean, roi_rho_mean, roi_nonrattlers_mean, roi_rattlers_mean, held_fraction_mean,
                 roi_steps, series_samples, steps, dt_critical, dt_over_critical, dt_rayleigh, neighbor_rebuilds,
                 wall_seconds, particle_steps_per_second, summary_json)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20,
                 ?21, ?22, ?23, ?24, ?25, ?26, ?27)",
            params![
                job,
                s.drag_mean,
                s.drag_std,
                s.drag_min,
                s.drag_max,
                s.lift_mean,
                s.intruder_basal_friction,
                s.pull_mean,
                s.z_mean,
                s.rho_mean,
                s.nonrattlers_mean,
                s.rattlers_mean,
                s.roi_z_mean,
                s.roi_rho_mean,
                s.roi_nonrattlers_mean,
                s.roi_rattlers_mean,
                s.held_fraction_mean,
                s.samples as i64,
                s.series_samples as i64,
                s.steps as i64,
                s.dt_critical,
                s.dt_over_critical,
                s.dt_rayleigh,
                s.neighbor_rebuilds as i64,
                s.wall_seconds,
                s.particle_steps_per_second,
                json
            ],
        )?;
        tx.execute("DELETE FROM samples WHERE job_id = ?1", [job])?;
        {
            let mut st = tx.prepare_cached(
                "INSERT INTO samples (job_id, idx, time, intruder_x, drag, lift, z, rho, nonrattlers, rattlers,
                     roi_z, roi_rho, roi_nonrattlers, roi_rattlers, held_fraction)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)",
            )?;
            for (k, p) in samples.iter().enumerate() {
                st.execute(params![
                    job,
                    k as i64,
                    p.time,
                    p.intruder_x,
                    p.drag,
                    p.lift,
                    p.cell.z,
                    p.cell.rho,
                    p.cell.nonrattlers as i64,
                    p.cell.rattlers as i64,
                    p.roi.z,
                    p.roi.rho,
                    p.roi.nonrattlers as i64,
                    p.roi.rattlers as i64,
                    p.held_fraction
                ])?;
            }
        }
        tx.execute("DELETE FROM checkpoints WHERE job_id = ?1", [job])?;
        crate::fault::reached(crate::fault::Point::Commit);
        tx.commit()?;
        Ok(true)
    }

    /// Record a job that ended without a result: `state` is failed,
    /// unstable or interrupted; `error` says why (None for interrupted).
    pub fn end_job(
        &mut self,
        job: &str,
        owner: &str,
        state: JobState,
        step: u64,
        error: Option<&str>,
    ) -> Result<bool, StoreError> {
        let n = self.conn.execute(
            "UPDATE jobs SET state = ?3, lease_owner = NULL, lease_expires_at = NULL, progress_step = ?4,
                 error = ?5, finished_at = ?6
             WHERE id = ?1 AND lease_owner = ?2 AND state = ?7",
            params![
                job,
                owner,
                state,
                step as i64,
                error,
                // An interrupted job has not finished.
                (state != JobState::Interrupted).then(now_iso),
                JobState::Running
            ],
        )?;
        Ok(n == 1)
    }

    /// Put failed and unstable jobs of a campaign back to pending.
    pub fn retry_failed(&mut self, campaign_id: i64) -> Result<usize, StoreError> {
        Ok(self.conn.execute(
            "UPDATE jobs SET state = ?2, error = NULL
             WHERE state IN (?3, ?4) AND id IN (SELECT job_id FROM campaign_jobs WHERE campaign_id = ?1)",
            params![
                campaign_id,
                JobState::Pending,
                JobState::Failed,
                JobState::Unstable
            ],
        )?)
    }

    /// The configuration JSON of a job, if the database holds it.
    pub fn job_config(&self, job: &str) -> Result<Option<String>, StoreError> {
        Ok(self
            .conn
            .query_row("SELECT config_json FROM jobs WHERE id = ?1", [job], |r| {
                r.get(0)
            })
            .optional()?)
    }

    /// A stored packing.
    pub fn packing(&self, scene_key: u64, seed: u64) -> Result<Option<Vec<u8>>, StoreError> {
        Ok(self
            .conn
            .query_row(
                "SELECT data FROM packings WHERE scene_key = ?1 AND seed = ?2",
                params![format!("{scene_key:016x}"), seed as i64],
                |r| r.get(0),
            )
            .optional()?)
    }

    /// Store a packing (a concurrent identical one wins; they are equal).
    pub fn put_packing(
        &mut self,
        scene_key: u64,
        seed: u64,
        grains: usize,
        data: &[u8],
    ) -> Result<(), StoreError> {
        self.conn.execute(
            "INSERT OR IGNORE INTO packings (scene_key, seed, grains, data, created_at) VALUES (?1, ?2, ?3, ?4, ?5)",
            params![format!("{scene_key:016x}"), seed as i64, grains as i64, data, now_iso()],
        )?;
        Ok(())
    }

    /// Job counts by state for every campaign (or one).
    pub fn state_counts(&self, campaign: Option<&str>) -> Result<Vec<StateCounts>, StoreError> {
        let mut out = Vec::new();
        for name in self.campaign_names()? {
            if campaign.is_some_and(|c| c != name) {
                continue;
            }
            let mut st = self.conn.prepare_cached(
                "SELECT j.state, COUNT(DISTINCT j.id) FROM jobs j JOIN campaign_jobs cj ON cj.job_id = j.id
                 JOIN campaigns c ON c.id = cj.campaign_id WHERE c.name = ?1 GROUP BY j.state",
            )?;
            let found: Vec<(JobState, i64)> = st
                .query_map([&name], |r| Ok((r.get(0)?, r.get(1)?)))?
                .collect::<Result<_, _>>()?;
            let counts = JobState::ALL
                .into_iter()
                .map(|s| {
                    let n = found
                        .iter()
                        .find(|(k, _)| *k == s)
                        .map(|(_, n)| *n)
                        .unwrap_or(0);
                    (s, n)
                })
                .collect();
            out.push(StateCounts {
                campaign: name,
                counts,
            });
        }
        Ok(out)
    }

    /// Jobs of a campaign (or all) in the given states.
    pub fn jobs_in_states(
        &self,
        campaign: Option<&str>,
        states: &[JobState],
    ) -> Result<Vec<JobStatus>, StoreError> {
        let mut st = self.conn.prepare_cached(
            "SELECT DISTINCT j.id, j.state, j.progress_step, j.total_steps, j.v0, j.seed, j.lease_owner,
                    j.lease_expires_at, j.error
             FROM jobs j JOIN campaign_jobs cj ON cj.job_id = j.id JOIN campaigns c ON c.id = cj.campaign_id
             WHERE (?1 IS NULL OR c.name = ?1) ORDER BY j.rowid",
        )?;
        let rows = st.query_map([campaign], |r| {
            Ok(JobStatus {
                id: r.get(0)?,
                state: r.get(1)?,
                progress_step: r.get(2)?,
                total_steps: r.get(3)?,
                v0: r.get(4)?,
                seed: r.get(5)?,
                lease_owner: r.get(6)?,
                lease_expires_at: r.get(7)?,
                error: r.get(8)?,
            })
        })?;
        let all: Vec<JobStatus> = rows.collect::<Result<_, _>>()?;
        Ok(all
            .into_iter()
            .filter(|j| states.contains(&j.state))
            .collect())
    }

    /// Median particle-steps per second of the finished jobs, if any.
    pub fn measured_throughput(&self) -> Result<Option<f64>, StoreError> {
        let mut st = self.conn.prepare_cached(
            "SELECT particle_steps_per_second FROM results WHERE particle_steps_per_second IS NOT NULL
             ORDER BY particle_steps_per_second",
        )?;
        let v: Vec<f64> = st.query_map([], |r| r.get(0))?.collect::<Result<_, _>>()?;
        Ok(if v.is_empty() {
            None
        } else {
            Some(v[v.len() / 2])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_dates() {
        let day = std::time::UNIX_EPOCH + Duration::from_secs(20_800 * 86_400 + 3_723);
        let text = humantime::format_rfc3339_seconds(day).to_string();
        assert_eq!(text, "2026-12-13T01:02:03Z");
        // SQLite reads what the store writes as the same instant.
        let c = Connection::open_in_memory().unwrap();
        let back: i64 = c
            .query_row("SELECT CAST(strftime('%s', ?1) AS INTEGER)", [&text], |r| {
                r.get(0)
            })
            .unwrap();
        assert_eq!(back, 20_800 * 86_400 + 3_723);
        assert_eq!(now_iso().len(), text.len());
    }

    /// The bundled SQLite is a stock build: no math functions. Every view
    /// must then work on it, as in any SQLite client.
    #[test]
    fn every_view_runs_on_a_stock_sqlite() {
        let c = Connection::open_in_memory().unwrap();
        let err = c
            .query_row("SELECT sqrt(16.0)", [], |r| r.get::<_, f64>(0))
            .unwrap_err()
            .to_string();
        assert!(err.contains("no such function: sqrt"), "{err}");
        let mut store = Store { conn: c };
        store.migrate().unwrap();
        let views: Vec<String> = store
            .conn
            .prepare("SELECT name FROM sqlite_master WHERE type = 'view' ORDER BY name")
            .unwrap()
            .query_map([], |r| r.get(0))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(views, ["drag_by_level", "job_results", "oat_effects"]);
        for v in &views {
            let n: i64 = store
                .conn
                .query_row(
                    &format!("SELECT COUNT(*) FROM (SELECT * FROM {v})"),
                    [],
                    |r| r.get(0),
                )
                .unwrap_or_else(|e| panic!("{v}: {e}"));
            assert_eq!(n, 0, "{v}");
        }
    }
}
