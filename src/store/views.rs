//! Typed reads for reports: the rows of the views (job_results,
//! drag_by_level, oat_effects) and of the campaign tables, as SQLite returns
//! them. No statistic is computed here beyond the square root the views
//! leave to their reader (they keep to core SQL, which has none): each
//! `*_sem` is the root of the view's `*_sem_sq`.

use super::{Store, StoreError};
use crate::domain::{JobState, RoleColumns, RoleKind};
use crate::engine::scene::Coefficients;
use rusqlite::{params, Connection, OptionalExtension};

/// The time step and contact law a group of jobs shares.
#[derive(Debug, Clone, PartialEq)]
pub struct Numerics {
    /// Contact law name.
    pub law: String,
    /// Time step [s].
    pub dt: f64,
}

/// One row of drag_by_level: a point of the campaign over its finished seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelStats {
    /// Finished seeds with drag statistics.
    pub seeds: i64,
    /// Mean over seeds of the mean drag in the ROI ⟨F⟩ [N].
    pub drag_mean: f64,
    /// Standard error of ⟨F⟩ over seeds [N] (None with one seed).
    pub drag_sem: Option<f64>,
    /// Mean pulling force (drag + intruder plate friction) [N].
    pub pull_mean: Option<f64>,
    /// Standard error of the pull over seeds [N].
    pub pull_sem: Option<f64>,
    /// Standard deviation in time of the drag, mean over seeds [N].
    pub drag_fluctuation: Option<f64>,
    /// Mean contact number of the cell over the ROI passage [-].
    pub z_mean: Option<f64>,
    /// Mean fabric anisotropy of the cell over the ROI passage [-].
    pub rho_mean: Option<f64>,
    /// Mean number of non-rattlers of the cell [-].
    pub nonrattlers_mean: Option<f64>,
}

/// A mean over seeds and its standard error (None with one seed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanSem {
    /// Mean over the finished seeds.
    pub mean: Option<f64>,
    /// Standard error of that mean, s / √n (None with one seed).
    pub sem: Option<f64>,
}

/// The mean of ⟨F⟩ over the velocities of one numerics group (base points).
#[derive(Debug, Clone, PartialEq)]
pub struct ForceVelocityMean {
    /// Numerics of the group.
    pub numerics: Numerics,
    /// Velocities with a result.
    pub velocities: i64,
    /// Mean over velocities of ⟨F⟩ [N].
    pub drag_mean: f64,
    /// Mean over velocities of the pull [N].
    pub pull_mean: Option<f64>,
}

/// A finished job whose intruder never entered the region of interest.
#[derive(Debug, Clone, PartialEq)]
pub struct JobWithoutRoi {
    /// Job id.
    pub id: String,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Seed.
    pub seed: i64,
}

/// One stored sample of a time series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesSample {
    /// Time [s].
    pub time: f64,
    /// Intruder centre x [m].
    pub intruder_x: f64,
    /// Drag from the grains [N].
    pub drag: f64,
    /// Contact number Z of the cell [-].
    pub z: f64,
    /// Fabric anisotropy ρ of the cell [-].
    pub rho: f64,
    /// Non-rattlers N of the cell [-].
    pub nonrattlers: i64,
    /// Rattlers of the cell [-].
    pub rattlers: i64,
}

/// A campaign of the database.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignRow {
    /// Row id.
    pub id: i64,
    /// Name.
    pub name: String,
}

/// What a campaign's jobs share, from its jobs table rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CampaignOverview {
    /// The stored spec (canonical JSON).
    pub spec_json: String,
    /// Scene label of its first job ('' without jobs).
    pub scene: String,
    /// Grains of its first job.
    pub grains: i64,
    /// Travel of its first job [m].
    pub travel: f64,
    /// Intruder speeds [m/s], ascending.
    pub velocities: Vec<f64>,
    /// Seeds, ascending.
    pub seeds: Vec<i64>,
    /// Numerics, by law then time step.
    pub numerics: Vec<Numerics>,
    /// The other campaigns' names, oldest first.
    pub other_campaigns: Vec<String>,
}

/// A base point the campaign plans: its numerics, speed and seed count.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPoint {
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Seeds planned.
    pub seeds: i64,
}

/// A row of drag_by_level for the base or a grid point.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelRow {
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s] (the view's v0_mm_s).
    pub v0_mm_s: f64,
    /// The grid point's JSON ('' for the base).
    pub grid_point: String,
    /// Statistics over the finished seeds.
    pub stats: LevelStats,
}

/// A row of oat_effects: one level of one coefficient at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectRow {
    /// The coefficient varied.
    pub coefficient: String,
    /// Its level.
    pub level: f64,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s].
    pub v0_mm_s: f64,
    /// Seeds of the level.
    pub seeds: i64,
    /// ⟨F⟩ of the level [N].
    pub drag_mean: f64,
    /// Its standard error [N].
    pub drag_sem: Option<f64>,
    /// Seeds of the base.
    pub base_seeds: i64,
    /// ⟨F⟩ of the base [N].
    pub base_drag_mean: f64,
    /// Its standard error [N].
    pub base_drag_sem: Option<f64>,
    /// ⟨F⟩_level / ⟨F⟩_base − 1 [-] (None when the base ⟨F⟩ is exactly 0).
    pub relative_change: Option<f64>,
}

/// The base model or one model variant at one speed and numerics.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantLevelRow {
    /// Base or Variant.
    pub kind: RoleKind,
    /// 'model.OPTION' for a variant, None for the base.
    pub coefficient: Option<String>,
    /// The variant's choice ('' for the base).
    pub choice: String,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s].
    pub v0_mm_s: f64,
    /// Finished seeds with drag statistics.
    pub seeds: i64,
    /// Mean drag in the ROI ⟨F⟩ [N] (drag_by_level).
    pub drag: MeanSem,
    /// Mean pull [N] (drag_by_level).
    pub pull: MeanSem,
    /// Standard deviation in time of the drag [N] (job_results).
    pub drag_std: MeanSem,
    /// Mean contact number of the cell [-].
    pub z: MeanSem,
    /// Mean anisotropy of the cell [-].
    pub rho: MeanSem,
    /// Mean number of non-rattlers of the cell [-].
    pub nonrattlers: MeanSem,
    /// Wall time of a job [s].
    pub wall_seconds: MeanSem,
    /// ⟨F⟩ of the base at the same speed and numerics [N].
    pub base_drag: MeanSem,
    /// ⟨F⟩ / ⟨F⟩_base − 1 [-].
    pub relative_change: Option<f64>,
}

/// Jobs of one campaign point (role, numerics, speed) in one state.
#[derive(Debug, Clone, PartialEq)]
pub struct PointStateCount {
    /// The point's role columns.
    pub role: RoleColumns,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// The state.
    pub state: JobState,
    /// Jobs in it.
    pub jobs: i64,
}

/// A failed or unstable job of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct FailedJobRow {
    /// Job id.
    pub id: String,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Seed.
    pub seed: i64,
    /// Failed or unstable.
    pub state: JobState,
    /// Why ('' if unknown).
    pub error: String,
    /// Its memberships of the campaign.
    pub roles: Vec<RoleColumns>,
}

/// A finished base job.
#[derive(Debug, Clone, PartialEq)]
pub struct DoneBaseJob {
    /// Job id.
    pub id: String,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
}

/// Everything of a campaign a report shows but the time series.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignRows {
    /// The campaign.
    pub overview: CampaignOverview,
    /// The coefficients of its first base job, in `Coefficients::KEYS` order (empty without one).
    pub base_values: Vec<(String, f64)>,
    /// Jobs by state, every state listed.
    pub states: Vec<(JobState, i64)>,
    /// The base points planned, by numerics then speed.
    pub planned_base: Vec<PlannedPoint>,
    /// drag_by_level rows of the base.
    pub base_levels: Vec<LevelRow>,
    /// Mean over speeds of the base ⟨F⟩, per numerics.
    pub base_means: Vec<ForceVelocityMean>,
    /// oat_effects rows.
    pub effects: Vec<EffectRow>,
    /// drag_by_level rows of the grid points.
    pub grid_levels: Vec<LevelRow>,
    /// The base and the variants, if the campaign has variants (else empty).
    pub variants: Vec<VariantLevelRow>,
    /// Jobs by point and state.
    pub point_states: Vec<PointStateCount>,
    /// Failed and unstable jobs, in insertion order.
    pub failures: Vec<FailedJobRow>,
    /// Finished jobs without ROI statistics.
    pub without_roi: Vec<JobWithoutRoi>,
    /// The finished base jobs, by law, time step, speed and seed.
    pub done_base: Vec<DoneBaseJob>,
    /// The base and alternative jobs, if the campaign has numerics
    /// alternatives (else empty): its accuracy study.
    pub study_jobs: Vec<crate::accuracy::StudyJob>,
    /// The stability map of the database (`grainsweep stability --db`).
    pub stability_map: Vec<crate::stability_map::MapPoint>,
}

/// A finished job's stored series.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSeriesRows {
    /// Job id.
    pub id: String,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Seed.
    pub seed: i64,
    /// Its configuration JSON.
    pub config_json: String,
    /// Its memberships of the campaign.
    pub roles: Vec<RoleColumns>,
    /// The samples in time order.
    pub samples: Vec<SeriesSample>,
}

/// The rows a query returns, each read by `read`.
fn rows<T>(
    conn: &Connection,
    sql: &str,
    params: impl rusqlite::Params,
    read: impl FnMut(&rusqlite::Row) -> rusqlite::Result<T>,
) -> Result<Vec<T>, StoreError> {
    let mut st = conn.prepare_cached(sql)?;
    let out = st.query_map(params, read)?.collect::<Result<_, _>>()?;
    Ok(out)
}

/// The numerics of a row: its law at column `at`, its time step at `at + 1`.
fn numerics_at(r: &rusqlite::Row, at: usize) -> rusqlite::Result<Numerics> {
    Ok(Numerics {
        law: r.get(at)?,
        dt: r.get(at + 1)?,
    })
}

/// The standard error from a view's squared standard error.
fn standard_error(sem_sq: Option<f64>) -> Option<f64> {
    sem_sq.map(f64::sqrt)
}

/// A mean at column `at` and its squared standard error at `at + 1`.
fn mean_sem_at(r: &rusqlite::Row, at: usize) -> rusqlite::Result<MeanSem> {
    Ok(MeanSem {
        mean: r.get(at)?,
        sem: standard_error(r.get(at + 1)?),
    })
}

/// The role columns of a row, from column `at` on.
fn role_at(r: &rusqlite::Row, at: usize) -> rusqlite::Result<RoleColumns> {
    Ok((r.get(at)?, r.get(at + 1)?, r.get(at + 2)?, r.get(at + 3)?))
}

/// The statistics columns of drag_by_level, in the order [`level_stats`] reads them.
const STATS_COLUMNS: &str = "seeds, drag_mean, drag_sem_sq, pull_mean, pull_sem_sq, \
                             drag_fluctuation, z_mean, rho_mean, nonrattlers_mean";

fn level_stats(r: &rusqlite::Row, at: usize) -> rusqlite::Result<LevelStats> {
    Ok(LevelStats {
        seeds: r.get(at)?,
        drag_mean: r.get(at + 1)?,
        drag_sem: standard_error(r.get(at + 2)?),
        pull_mean: r.get(at + 3)?,
        pull_sem: standard_error(r.get(at + 4)?),
        drag_fluctuation: r.get(at + 5)?,
        z_mean: r.get(at + 6)?,
        rho_mean: r.get(at + 7)?,
        nonrattlers_mean: r.get(at + 8)?,
    })
}

/// `AVG(x)` and its squared standard error over the group, as drag_by_level
/// writes them.
fn mean_and_sem_sq(x: &str) -> String {
    format!(
        "AVG({x}), CASE WHEN COUNT({x}) > 1 THEN MAX(SUM({x} * {x}) - COUNT({x}) * AVG({x}) * AVG({x}), 0.0) \
         / (COUNT({x}) - 1) / COUNT({x}) END"
    )
}

impl Store {
    /// Run `read` inside one read transaction: a run that commits meanwhile
    /// is seen before or after, whole.
    pub fn read<T, E: From<StoreError>>(
        &self,
        read: impl FnOnce(&Store) -> Result<T, E>,
    ) -> Result<T, E> {
        self.conn.execute_batch("BEGIN").map_err(StoreError::from)?;
        let out = read(self);
        // A read transaction has nothing to keep or undo.
        self.conn
            .execute_batch("COMMIT")
            .map_err(StoreError::from)?;
        out
    }

    /// Every campaign, least recently updated first.
    pub fn campaigns_by_update(&self) -> Result<Vec<CampaignRow>, StoreError> {
        rows(
            &self.conn,
            "SELECT id, name FROM campaigns ORDER BY updated_at, id",
            [],
            |r| {
                Ok(CampaignRow {
                    id: r.get(0)?,
                    name: r.get(1)?,
                })
            },
        )
    }

    /// The rows of campaign `campaign` a report shows.
    pub fn campaign_rows(&self, campaign: &CampaignRow) -> Result<CampaignRows, StoreError> {
        let (id, name) = (campaign.id, campaign.name.as_str());
        Ok(CampaignRows {
            overview: self.overview(id)?,
            base_values: self.base_values(id)?,
            states: self
                .state_counts(Some(name))?
                .into_iter()
                .next()
                .map(|c| c.counts)
                .unwrap_or_default(),
            planned_base: self.planned_base(id)?,
            base_levels: self.levels(name, RoleKind::Base)?,
            base_means: self.base_means(name)?,
            effects: self.effects(name)?,
            grid_levels: self.levels(name, RoleKind::Grid)?,
            variants: self.variants(name)?,
            point_states: self.point_states(id)?,
            failures: self.failures(id)?,
            without_roi: self.without_roi(name)?,
            done_base: self.done_base(id)?,
            study_jobs: if super::accuracy::has_alternatives(&self.conn, name)? {
                super::accuracy::study_jobs(&self.conn, name)?
            } else {
                Vec::new()
            },
            stability_map: super::stability::stability_map(&self.conn)?,
        })
    }

    fn overview(&self, id: i64) -> Result<CampaignOverview, StoreError> {
        let c = &self.conn;
        let spec_json: String =
            c.query_row("SELECT spec_json FROM campaigns WHERE id = ?1", [id], |r| {
                r.get(0)
            })?;
        let (scene, grains, travel): (String, i64, f64) = c
            .query_row(
                "SELECT j.scene, j.grains, j.travel FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
                 WHERE cj.campaign_id = ?1 ORDER BY j.rowid LIMIT 1",
                [id],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
            )
            .optional()?
            .unwrap_or_default();
        Ok(CampaignOverview {
            spec_json,
            scene,
            grains,
            travel,
            velocities: rows(
                c,
                "SELECT DISTINCT j.v0 FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
                 WHERE cj.campaign_id = ?1 ORDER BY j.v0",
                [id],
                |r| r.get(0),
            )?,
            seeds: rows(
                c,
                "SELECT DISTINCT j.seed FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
                 WHERE cj.campaign_id = ?1 ORDER BY j.seed",
                [id],
                |r| r.get(0),
            )?,
            numerics: rows(
                c,
                "SELECT DISTINCT j.law, j.dt FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
                 WHERE cj.campaign_id = ?1 ORDER BY j.law, j.dt",
                [id],
                |r| numerics_at(r, 0),
            )?,
            other_campaigns: rows(
                c,
                "SELECT name FROM campaigns WHERE id != ?1 ORDER BY id",
                [id],
                |r| r.get(0),
            )?,
        })
    }

    fn base_values(&self, id: i64) -> Result<Vec<(String, f64)>, StoreError> {
        let columns = Coefficients::KEYS.join(", j.");
        let sql = format!(
            "SELECT j.{columns} FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
             WHERE cj.campaign_id = ?1 AND cj.role = ?2 ORDER BY j.rowid LIMIT 1"
        );
        let row = self
            .conn
            .query_row(&sql, params![id, RoleKind::Base], |r| {
                (0..Coefficients::KEYS.len())
                    .map(|k| r.get::<_, f64>(k))
                    .collect::<Result<Vec<f64>, _>>()
            })
            .optional()?;
        Ok(row
            .map(|values| {
                Coefficients::KEYS
                    .iter()
                    .map(|k| k.to_string())
                    .zip(values)
                    .collect()
            })
            .unwrap_or_default())
    }

    fn planned_base(&self, id: i64) -> Result<Vec<PlannedPoint>, StoreError> {
        rows(
            &self.conn,
            "SELECT j.law, j.dt, j.v0, COUNT(*) FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
             WHERE cj.campaign_id = ?1 AND cj.role = ?2 GROUP BY j.law, j.dt, j.v0
             ORDER BY j.law, j.dt, j.v0",
            params![id, RoleKind::Base],
            |r| {
                Ok(PlannedPoint {
                    numerics: numerics_at(r, 0)?,
                    v0: r.get(2)?,
                    seeds: r.get(3)?,
                })
            },
        )
    }

    fn levels(&self, name: &str, kind: RoleKind) -> Result<Vec<LevelRow>, StoreError> {
        rows(
            &self.conn,
            &format!(
                "SELECT law, dt, v0, v0_mm_s, grid_point, {STATS_COLUMNS} FROM drag_by_level
                 WHERE campaign = ?1 AND role = ?2"
            ),
            params![name, kind],
            |r| {
                Ok(LevelRow {
                    numerics: numerics_at(r, 0)?,
                    v0: r.get(2)?,
                    v0_mm_s: r.get(3)?,
                    grid_point: r.get(4)?,
                    stats: level_stats(r, 5)?,
                })
            },
        )
    }

    fn base_means(&self, name: &str) -> Result<Vec<ForceVelocityMean>, StoreError> {
        rows(
            &self.conn,
            "SELECT law, dt, COUNT(*), AVG(drag_mean), AVG(pull_mean) FROM drag_by_level
             WHERE campaign = ?1 AND role = ?2 GROUP BY law, dt ORDER BY law, dt",
            params![name, RoleKind::Base],
            |r| {
                Ok(ForceVelocityMean {
                    numerics: numerics_at(r, 0)?,
                    velocities: r.get(2)?,
                    drag_mean: r.get(3)?,
                    pull_mean: r.get(4)?,
                })
            },
        )
    }

    fn effects(&self, name: &str) -> Result<Vec<EffectRow>, StoreError> {
        rows(
            &self.conn,
            "SELECT coefficient, level, law, dt, v0, v0_mm_s, seeds, drag_mean, drag_sem_sq,
                    base_seeds, base_drag_mean, base_drag_sem_sq, relative_change
             FROM oat_effects WHERE campaign = ?1",
            [name],
            |r| {
                Ok(EffectRow {
                    coefficient: r.get(0)?,
                    level: r.get(1)?,
                    numerics: numerics_at(r, 2)?,
                    v0: r.get(4)?,
                    v0_mm_s: r.get(5)?,
                    seeds: r.get(6)?,
                    drag_mean: r.get(7)?,
                    drag_sem: standard_error(r.get(8)?),
                    base_seeds: r.get(9)?,
                    base_drag_mean: r.get(10)?,
                    base_drag_sem: standard_error(r.get(11)?),
                    relative_change: r.get(12)?,
                })
            },
        )
    }

    /// The base model and its variants (roles base and variant), each at
    /// every speed and numerics, when the campaign has variants: ⟨F⟩ and the
    /// pull as drag_by_level gives them, the other figures' means and squared
    /// standard errors over seeds from job_results (drag_by_level has none
    /// for them), and the base ⟨F⟩ at the same speed and numerics.
    fn variants(&self, name: &str) -> Result<Vec<VariantLevelRow>, StoreError> {
        let (base, variant) = (RoleKind::Base, RoleKind::Variant);
        let has_variants: bool = self.conn.query_row(
            "SELECT EXISTS (SELECT 1 FROM job_results WHERE campaign = ?1 AND role = ?2)",
            params![name, variant],
            |r| r.get(0),
        )?;
        if !has_variants {
            return Ok(Vec::new());
        }
        let others = [
            "drag_std",
            "z_mean",
            "rho_mean",
            "nonrattlers_mean",
            "wall_seconds",
        ]
        .map(mean_and_sem_sq)
        .join(", ");
        let sql = format!(
            "WITH spread AS (
                 SELECT role, coefficient, grid_point, v0, dt, law, {others}
                 FROM job_results
                 WHERE campaign = ?1 AND role IN (?2, ?3) AND drag_mean IS NOT NULL
                 GROUP BY role, coefficient, grid_point, v0, dt, law)
             SELECT d.role, d.coefficient, d.grid_point, d.law, d.dt, d.v0, d.v0_mm_s, d.seeds,
                    d.drag_mean, d.drag_sem_sq, d.pull_mean, d.pull_sem_sq, s.*,
                    b.drag_mean, b.drag_sem_sq, d.drag_mean / b.drag_mean - 1.0
             FROM drag_by_level d
             JOIN spread s ON s.role = d.role AND s.coefficient IS d.coefficient
                  AND s.grid_point = d.grid_point AND s.v0 = d.v0 AND s.dt = d.dt AND s.law = d.law
             LEFT JOIN drag_by_level b ON b.campaign = d.campaign AND b.role = ?2
                  AND b.v0 = d.v0 AND b.dt = d.dt AND b.law = d.law
             WHERE d.campaign = ?1 AND d.role IN (?2, ?3)"
        );
        rows(&self.conn, &sql, params![name, base, variant], |r| {
            // spread's six key columns come first in s.*.
            let at = 12 + 6;
            Ok(VariantLevelRow {
                kind: r.get(0)?,
                coefficient: r.get(1)?,
                choice: r.get(2)?,
                numerics: numerics_at(r, 3)?,
                v0: r.get(5)?,
                v0_mm_s: r.get(6)?,
                seeds: r.get(7)?,
                drag: mean_sem_at(r, 8)?,
                pull: mean_sem_at(r, 10)?,
                drag_std: mean_sem_at(r, at)?,
                z: mean_sem_at(r, at + 2)?,
                rho: mean_sem_at(r, at + 4)?,
                nonrattlers: mean_sem_at(r, at + 6)?,
                wall_seconds: mean_sem_at(r, at + 8)?,
                base_drag: mean_sem_at(r, at + 10)?,
                relative_change: r.get(at + 12)?,
            })
        })
    }

    fn point_states(&self, id: i64) -> Result<Vec<PointStateCount>, StoreError> {
        rows(
            &self.conn,
            "SELECT cj.role, cj.coefficient, cj.level, cj.grid_point, j.law, j.dt, j.v0, j.state, COUNT(*)
             FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ?1
             GROUP BY cj.role, cj.coefficient, cj.level, cj.grid_point, j.law, j.dt, j.v0, j.state",
            [id],
            |r| {
                Ok(PointStateCount {
                    role: role_at(r, 0)?,
                    numerics: numerics_at(r, 4)?,
                    v0: r.get(6)?,
                    state: r.get(7)?,
                    jobs: r.get(8)?,
                })
            },
        )
    }

    /// A job's memberships of a campaign.
    fn roles(&self, id: i64, job: &str) -> Result<Vec<RoleColumns>, StoreError> {
        rows(
            &self.conn,
            "SELECT role, coefficient, level, grid_point FROM campaign_jobs
             WHERE campaign_id = ?1 AND job_id = ?2 ORDER BY role, coefficient, level",
            params![id, job],
            |r| role_at(r, 0),
        )
    }

    fn failures(&self, id: i64) -> Result<Vec<FailedJobRow>, StoreError> {
        let found: Vec<(String, f64, i64, JobState, String)> = rows(
            &self.conn,
            "SELECT DISTINCT j.id, j.v0, j.seed, j.state, COALESCE(j.error, ''), j.rowid
             FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
             WHERE cj.campaign_id = ?1 AND j.state IN (?2, ?3) ORDER BY j.rowid",
            params![id, JobState::Failed, JobState::Unstable],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
        )?;
        found
            .into_iter()
            .map(|(job, v0, seed, state, error)| {
                Ok(FailedJobRow {
                    roles: self.roles(id, &job)?,
                    id: job,
                    v0,
                    seed,
                    state,
                    error,
                })
            })
            .collect()
    }

    fn without_roi(&self, name: &str) -> Result<Vec<JobWithoutRoi>, StoreError> {
        rows(
            &self.conn,
            "SELECT DISTINCT job_id, v0, seed FROM job_results
             WHERE campaign = ?1 AND drag_mean IS NULL ORDER BY v0, seed, job_id",
            [name],
            |r| {
                Ok(JobWithoutRoi {
                    id: r.get(0)?,
                    v0: r.get(1)?,
                    seed: r.get(2)?,
                })
            },
        )
    }

    fn done_base(&self, id: i64) -> Result<Vec<DoneBaseJob>, StoreError> {
        rows(
            &self.conn,
            "SELECT j.id, j.law, j.dt, j.v0 FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
             WHERE cj.campaign_id = ?1 AND cj.role = ?2 AND j.state = ?3
             ORDER BY j.law, j.dt, j.v0, j.seed",
            params![id, RoleKind::Base, JobState::Done],
            |r| {
                Ok(DoneBaseJob {
                    id: r.get(0)?,
                    numerics: numerics_at(r, 1)?,
                    v0: r.get(3)?,
                })
            },
        )
    }

    /// The state of job `job` if it belongs to the campaign.
    pub fn campaign_job_state(
        &self,
        campaign: &CampaignRow,
        job: &str,
    ) -> Result<Option<JobState>, StoreError> {
        Ok(self
            .conn
            .query_row(
                "SELECT j.state FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
                 WHERE cj.campaign_id = ?1 AND j.id = ?2 LIMIT 1",
                params![campaign.id, job],
                |r| r.get(0),
            )
            .optional()?)
    }

    /// The stored series of job `job` and its roles in the campaign.
    pub fn job_series(
        &self,
        campaign: &CampaignRow,
        job: &str,
    ) -> Result<JobSeriesRows, StoreError> {
        let (v0, seed, numerics, config_json) = self.conn.query_row(
            "SELECT v0, seed, law, dt, config_json FROM jobs WHERE id = ?1",
            [job],
            |r| Ok((r.get(0)?, r.get(1)?, numerics_at(r, 2)?, r.get(4)?)),
        )?;
        let samples = rows(
            &self.conn,
            "SELECT time, intruder_x, drag, z, rho, nonrattlers, rattlers FROM samples
             WHERE job_id = ?1 ORDER BY idx",
            [job],
            |r| {
                Ok(SeriesSample {
                    time: r.get(0)?,
                    intruder_x: r.get(1)?,
                    drag: r.get(2)?,
                    z: r.get(3)?,
                    rho: r.get(4)?,
                    nonrattlers: r.get(5)?,
                    rattlers: r.get(6)?,
                })
            },
        )?;
        Ok(JobSeriesRows {
            id: job.to_string(),
            numerics,
            v0,
            seed,
            config_json,
            roles: self.roles(campaign.id, job)?,
            samples,
        })
    }
}
