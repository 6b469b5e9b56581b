//! The reads of an accuracy study: the base and alternative jobs of a
//! campaign with the figures [`crate::accuracy`] compares.

use crate::accuracy::{study, JobFigures, Study, StudyJob};
use crate::domain::{JobState, Role, RoleKind};
use crate::engine::scene::SimConfig;
use rusqlite::{params, Connection};

/// Whether campaign `name` holds alternatives of the numerics.
pub fn has_alternatives(conn: &Connection, name: &str) -> rusqlite::Result<bool> {
    conn.query_row(
        "SELECT EXISTS (SELECT 1 FROM campaign_jobs cj JOIN campaigns c ON c.id = cj.campaign_id
                        WHERE c.name = ?1 AND cj.role = ?2)",
        params![name, RoleKind::Alternative],
        |r| r.get(0),
    )
}

/// Every base and alternative job of campaign `name`, in the order they
/// were added, with their figures when done.
pub fn study_jobs(conn: &Connection, name: &str) -> rusqlite::Result<Vec<StudyJob>> {
    let mut stmt = conn.prepare(
        "SELECT cj.role, cj.coefficient, cj.level, cj.grid_point, j.state, j.config_json, j.scene,
                j.error, r.drag_mean, r.drag_std, r.z_mean, r.rho_mean, r.nonrattlers_mean,
                r.wall_seconds, r.summary_json
         FROM campaign_jobs cj
         JOIN campaigns c ON c.id = cj.campaign_id
         JOIN jobs j ON j.id = cj.job_id
         LEFT JOIN results r ON r.job_id = j.id AND j.state = ?2
         WHERE c.name = ?1 AND cj.role IN (?3, ?4)
         ORDER BY cj.rowid",
    )?;
    let rows = stmt.query_map(
        params![name, JobState::Done, RoleKind::Base, RoleKind::Alternative],
        |r| {
            let kind: RoleKind = r.get(0)?;
            let coefficient: Option<String> = r.get(1)?;
            let level: Option<f64> = r.get(2)?;
            let grid_point: String = r.get(3)?;
            let config_json: String = r.get(5)?;
            let summary: Option<String> = r.get(14)?;
            let bad = |what: String| {
                rusqlite::Error::FromSqlConversionFailure(
                    0,
                    rusqlite::types::Type::Text,
                    what.into(),
                )
            };
            let role = Role::from_columns(kind, coefficient.as_deref(), level, &grid_point)
                .ok_or_else(|| bad(format!("a role of kind {kind} without its columns")))?;
            let config: SimConfig = serde_json::from_str(&config_json)
                .map_err(|e| bad(format!("a job's configuration: {e}")))?;
            let figures = match summary {
                None => None,
                Some(text) => {
                    let s: serde_json::Value =
                        serde_json::from_str(&text).map_err(|e| bad(format!("a summary: {e}")))?;
                    let num = |k: &str| s.get(k).and_then(serde_json::Value::as_f64);
                    let steps = num("steps").unwrap_or(0.0);
                    let grains = num("grains").unwrap_or(0.0);
                    Some(JobFigures {
                        drag_mean: r.get(8)?,
                        drag_std: r.get(9)?,
                        z_mean: r.get(10)?,
                        rho_mean: r.get(11)?,
                        nonrattlers_mean: r.get(12)?,
                        wall_seconds: r.get(13)?,
                        integrated_particle_steps: steps
                            * grains
                            * num("awake_fraction").unwrap_or(1.0),
                        travel: num("travel").unwrap_or(config.travel),
                        dt_network: num("dt_network"),
                    })
                }
            };
            Ok(StudyJob {
                role,
                state: r.get(4)?,
                config,
                scene_label: r.get(6)?,
                figures,
                error: r.get(7)?,
            })
        },
    )?;
    rows.collect()
}

/// The accuracy study of every campaign of the database with numerics
/// alternatives and finished reference jobs, most recently updated first.
pub fn stored_studies(conn: &Connection) -> rusqlite::Result<Vec<Study>> {
    let mut stmt = conn.prepare(
        "SELECT c.name FROM campaigns c
         WHERE EXISTS (SELECT 1 FROM campaign_jobs cj WHERE cj.campaign_id = c.id AND cj.role = ?1)
         ORDER BY c.updated_at DESC, c.id DESC",
    )?;
    let names: Vec<String> = stmt
        .query_map(params![RoleKind::Alternative], |r| r.get(0))?
        .collect::<rusqlite::Result<_>>()?;
    let mut out = Vec::new();
    for name in names {
        if let Some(s) = study(&name, &study_jobs(conn, &name)?) {
            if s.reference.seeds > 0 {
                out.push(s);
            }
        }
    }
    Ok(out)
}

impl super::Store {
    /// [`stored_studies`] of this database.
    pub fn accuracy_studies(&self) -> Result<Vec<Study>, super::StoreError> {
        Ok(stored_studies(&self.conn)?)
    }
}
