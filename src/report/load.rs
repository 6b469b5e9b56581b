//! Reading a campaign's results from the store's views (job_results,
//! drag_by_level, oat_effects) and tables, inside one read transaction so
//! that a campaign still running gives a consistent picture.
//!
//! Nothing here computes a statistic the views already give: means, spreads
//! and relative changes are copied as SQLite returns them. What is computed
//! here is only what the views do not hold: the noise verdict of an effect,
//! the tornado ranking (a choice among the view's rows), and what is missing.

use super::ReportError;
use crate::domain::{JobState, Role, RoleKind};
use crate::engine::scene::{CoefficientKind, Coefficients};
use rusqlite::{params, Connection, OptionalExtension};

/// An effect is within the seed-to-seed noise when the difference of the
/// level's and the base's ⟨F⟩ is smaller than this many combined standard
/// errors √(SEM_level² + SEM_base²) (about a 95 % level).
pub const NOISE_FACTOR: f64 = 2.0;

/// Which jobs get a time series.
#[derive(Debug, Clone, PartialEq)]
pub enum SeriesChoice {
    /// The base job of the lowest finished seed at every velocity (and numerics).
    BaseAtEveryVelocity,
    /// One job, by id.
    Job(String),
    /// The base job of the lowest finished seed at this intruder speed [m/s].
    BaseAt(f64),
}

/// The time step and contact law a group of jobs shares.
#[derive(Debug, Clone, PartialEq)]
pub struct Numerics {
    /// Contact law name.
    pub law: String,
    /// Time step [s].
    pub dt: f64,
}

/// The campaign as a whole.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignInfo {
    /// Campaign name.
    pub name: String,
    /// The spec's free text.
    pub description: String,
    /// File name of the database.
    pub db_name: String,
    /// Scene label, e.g. 'small'.
    pub scene: String,
    /// Grains in the scene.
    pub grains: i64,
    /// Travel of every job [m].
    pub travel: f64,
    /// Intruder speeds of the campaign [m/s], ascending.
    pub velocities: Vec<f64>,
    /// Packing seeds, ascending.
    pub seeds: Vec<i64>,
    /// Numerics of the campaign, by law then time step.
    pub numerics: Vec<Numerics>,
    /// The other campaigns of the database.
    pub other_campaigns: Vec<String>,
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

/// A row of the force–velocity table: the base point at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceVelocityRow {
    /// Numerics of the row.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s] (the view's v0_mm_s).
    pub v0_mm_s: f64,
    /// Seeds the campaign plans at this point.
    pub planned_seeds: i64,
    /// The finished seeds' statistics, None if none has finished.
    pub stats: Option<LevelStats>,
}

/// The mean of ⟨F⟩ over the velocities of one numerics group.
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

/// Whether an effect stands out of the seed-to-seed noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// |Δ⟨F⟩| is at least the noise.
    Effect,
    /// |Δ⟨F⟩| is smaller than the noise.
    WithinNoise,
    /// A standard error is missing (one seed): the noise is unknown.
    NoiseUnknown,
}

impl Verdict {
    /// The word used in tables.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Effect => "effect",
            Verdict::WithinNoise => "within noise",
            Verdict::NoiseUnknown => "noise unknown",
        }
    }
}

/// A row of oat_effects: one level of one coefficient at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Effect {
    /// The coefficient varied (a key of docs/model.md §3).
    pub coefficient: String,
    /// Its base value (m/s for v_threshold, else dimensionless).
    pub base_value: Option<f64>,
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
    /// ⟨F⟩ of the base run [N].
    pub base_drag_mean: f64,
    /// Its standard error [N].
    pub base_drag_sem: Option<f64>,
    /// ⟨F⟩_level / ⟨F⟩_base − 1 [-], as the view gives it.
    pub relative_change: f64,
    /// The noise relative to the base ⟨F⟩, NOISE_FACTOR √(SEM_l² + SEM_b²) / |⟨F⟩_base| [-].
    pub relative_noise: Option<f64>,
    /// Whether the change stands out of the noise.
    pub verdict: Verdict,
}

/// A coefficient's place in the tornado ranking.
#[derive(Debug, Clone, PartialEq)]
pub struct TornadoRow {
    /// 1 for the coefficient with the largest effect.
    pub rank: usize,
    /// The coefficient.
    pub coefficient: String,
    /// Its base value.
    pub base_value: Option<f64>,
    /// Its levels, ascending.
    pub levels: Vec<f64>,
    /// The most negative relative change over its levels and velocities [-].
    pub lowest: f64,
    /// The most positive relative change over its levels and velocities [-].
    pub highest: f64,
    /// The effect of largest magnitude, the one that ranks the coefficient.
    pub largest: Effect,
}

/// A row of drag_by_level for a grid point.
#[derive(Debug, Clone, PartialEq)]
pub struct GridRow {
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s].
    pub v0_mm_s: f64,
    /// The coefficient values of the point, in the order of the grid axes.
    pub point: Vec<(String, f64)>,
    /// Its statistics.
    pub stats: LevelStats,
}

impl GridRow {
    /// The point's value of grid axis `axis`, None if the point has no such axis.
    pub fn value(&self, axis: &str) -> Option<f64> {
        self.point.iter().find(|(k, _)| k == axis).map(|(_, v)| *v)
    }
}

/// A point of the campaign with seeds not (yet) finished.
#[derive(Debug, Clone, PartialEq)]
pub struct MissingPoint {
    /// 'base', 'mu_gi = 1.2' or 'grid mu_gg = 0.8, e_gi = 0.5'.
    pub point: String,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Jobs (seeds) planned.
    pub planned: i64,
    /// Jobs done.
    pub done: i64,
    /// The others by state, e.g. '1 running, 1 pending'.
    pub not_done: String,
}

/// A job that ended without a result.
#[derive(Debug, Clone, PartialEq)]
pub struct FailedJob {
    /// Job id.
    pub id: String,
    /// The points it belongs to.
    pub point: String,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Seed.
    pub seed: i64,
    /// Failed or unstable.
    pub state: JobState,
    /// Why.
    pub error: String,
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

/// The stored time series of one finished job.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Job id.
    pub job_id: String,
    /// Its points in the campaign.
    pub point: String,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Seed.
    pub seed: i64,
    /// Half side of the region of interest [m], from the job's configuration.
    pub roi_half_width: Option<f64>,
    /// The samples in time order.
    pub samples: Vec<SeriesSample>,
}

impl Series {
    /// Whether the intruder centre is inside the region of interest at `x` [m]
    /// (the engine's rule |x| ≤ half width); None if the ROI is unknown.
    pub fn in_roi(&self, x: f64) -> Option<bool> {
        self.roi_half_width.map(|h| x.abs() <= h)
    }

    /// The time interval [s] of the ROI passage within the stored series:
    /// the intruder moves as x(t) = x(0) + V0 t.
    pub fn roi_passage(&self) -> Option<(f64, f64)> {
        let h = self.roi_half_width?;
        let (first, last) = (self.samples.first()?, self.samples.last()?);
        if self.v0 <= 0.0 {
            return None;
        }
        let x0 = first.intruder_x - self.v0 * first.time;
        let enter = ((-h - x0) / self.v0).max(first.time);
        let exit = ((h - x0) / self.v0).min(last.time);
        (enter < exit).then_some((enter, exit))
    }
}

/// A mean over seeds and its standard error (None with one seed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanSem {
    /// Mean over the finished seeds.
    pub mean: Option<f64>,
    /// Standard error of that mean, s / √n (None with one seed).
    pub sem: Option<f64>,
}

/// A point of a model-variant comparison: the base model or one variant,
/// at one speed and numerics, over its finished seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantRow {
    /// The option varied, e.g. 'static_friction' ('' for the base model).
    pub option: String,
    /// The option's name in this variant ('default' for the base model).
    pub choice: String,
    /// Numerics.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s].
    pub v0_mm_s: f64,
    /// Finished seeds with drag statistics.
    pub seeds: i64,
    /// Mean drag in the ROI ⟨F⟩ [N].
    pub drag: MeanSem,
    /// Mean pull [N].
    pub pull: MeanSem,
    /// Standard deviation in time of the drag [N].
    pub drag_std: MeanSem,
    /// Mean contact number of the cell [-].
    pub z: MeanSem,
    /// Mean anisotropy of the cell [-].
    pub rho: MeanSem,
    /// Mean number of non-rattlers of the cell [-].
    pub nonrattlers: MeanSem,
    /// Wall time of a job [s] (the cost; on a shared machine, noisy).
    pub wall_seconds: MeanSem,
    /// ⟨F⟩ / ⟨F⟩_base − 1 at the same speed and numerics [-] (None for the base).
    pub relative_change: Option<f64>,
    /// Whether the change stands out of the noise (see [`noise_verdict`]).
    pub verdict: Option<Verdict>,
}

impl VariantRow {
    /// 'default' or 'static_friction = reset'.
    pub fn label(&self) -> String {
        if self.option.is_empty() {
            self.choice.clone()
        } else {
            format!("{} = {}", self.option, self.choice)
        }
    }
}

/// Job counts by state.
#[derive(Debug, Clone, PartialEq)]
pub struct StateCount {
    /// State.
    pub state: JobState,
    /// Jobs in it.
    pub jobs: i64,
}

/// Everything a report shows, read from the database.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportData {
    /// The campaign.
    pub campaign: CampaignInfo,
    /// Job counts by state, every state listed.
    pub states: Vec<StateCount>,
    /// The force–velocity table, by numerics then speed.
    pub force_velocity: Vec<ForceVelocityRow>,
    /// Its last line(s): the mean over velocities, per numerics.
    pub force_velocity_means: Vec<ForceVelocityMean>,
    /// One-at-a-time effects, by coefficient (docs/model.md order), level, numerics, speed.
    pub effects: Vec<Effect>,
    /// The coefficients by the size of their largest effect.
    pub tornado: Vec<TornadoRow>,
    /// The coefficients of the grid, in grid_point order.
    pub grid_axes: Vec<String>,
    /// The grid points with results.
    pub grid: Vec<GridRow>,
    /// The base model and each model variant, when the campaign has variants.
    pub variants: Vec<VariantRow>,
    /// Points with unfinished seeds.
    pub missing: Vec<MissingPoint>,
    /// Failed and unstable jobs.
    pub failures: Vec<FailedJob>,
    /// Finished jobs without ROI statistics.
    pub without_roi: Vec<JobWithoutRoi>,
    /// The chosen time series.
    pub series: Vec<Series>,
    /// Whether the series were asked for (--job or --v0-mm-s).
    pub series_asked: bool,
    /// What the time series are plotted against.
    pub series_axis: SeriesAxis,
    /// The speed–accuracy study, when the campaign has numerics alternatives.
    pub accuracy: Option<crate::accuracy::Study>,
    /// The stability map stored in the database (`grainsweep stability --db`).
    pub stability: Vec<crate::stability_map::MapPoint>,
}

/// The abscissa of the time-series plots.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum SeriesAxis {
    /// Time t [s] (default).
    #[default]
    Time,
    /// The intruder's position x [mm]: jobs at different V0 line up.
    Position,
}

/// The unit of a coefficient's values.
pub fn coefficient_unit(key: &str) -> &'static str {
    match Coefficients::kind(key) {
        Some(CoefficientKind::Speed) => "m/s",
        _ => "-",
    }
}

/// The place of a coefficient in docs/model.md order (unknown keys last).
fn key_order(key: &str) -> usize {
    Coefficients::KEYS
        .iter()
        .position(|k| *k == key)
        .unwrap_or(Coefficients::KEYS.len())
}

/// The label of a campaign point as stored in campaign_jobs ([`Role`]'s
/// `Display`): 'base', 'mu_gi = 1.2' or 'grid mu_gg = 0.8, e_gi = 0.5'.
fn point_label(
    kind: RoleKind,
    coefficient: Option<&str>,
    level: Option<f64>,
    grid_point: &str,
) -> String {
    match Role::from_columns(kind, coefficient, level, grid_point) {
        Some(role) => role.to_string(),
        // Columns that make no role (a database written by hand): as they are.
        None => format!("{kind} {} {grid_point}", coefficient.unwrap_or("")),
    }
}

/// The (coefficient, value) pairs of a grid point's JSON, in its key order.
fn parse_grid_point(json: &str) -> Vec<(String, f64)> {
    match serde_json::from_str::<serde_json::Value>(json) {
        Ok(serde_json::Value::Object(map)) => map
            .iter()
            .filter_map(|(k, v)| v.as_f64().map(|x| (k.clone(), x)))
            .collect(),
        _ => Vec::new(),
    }
}

fn cmp_f64(a: f64, b: f64) -> std::cmp::Ordering {
    a.total_cmp(&b)
}

fn cmp_numerics(a: &Numerics, b: &Numerics) -> std::cmp::Ordering {
    a.law.cmp(&b.law).then(cmp_f64(a.dt, b.dt))
}

/// The rows a query returns, each read by `read`.
fn query_rows<T>(
    conn: &Connection,
    sql: &str,
    params: impl rusqlite::Params,
    read: impl FnMut(&rusqlite::Row) -> rusqlite::Result<T>,
) -> Result<Vec<T>, ReportError> {
    let mut st = conn.prepare(sql)?;
    let rows = st.query_map(params, read)?.collect::<Result<_, _>>()?;
    Ok(rows)
}

/// The numerics of a row: its law at column `at`, its time step at `at + 1`.
fn numerics_at(r: &rusqlite::Row, at: usize) -> rusqlite::Result<Numerics> {
    Ok(Numerics {
        law: r.get(at)?,
        dt: r.get(at + 1)?,
    })
}

/// The campaign to report on: the one named, or the most recently updated.
pub fn choose_campaign(
    conn: &Connection,
    db_label: &str,
    name: Option<&str>,
) -> Result<(i64, String), ReportError> {
    let all: Vec<(i64, String)> = query_rows(
        conn,
        "SELECT id, name FROM campaigns ORDER BY updated_at, id",
        [],
        |r| Ok((r.get(0)?, r.get(1)?)),
    )?;
    if all.is_empty() {
        return Err(ReportError::NoCampaigns(db_label.to_string()));
    }
    match name {
        Some(n) => {
            all.iter()
                .find(|(_, c)| c == n)
                .cloned()
                .ok_or_else(|| ReportError::UnknownCampaign {
                    name: n.to_string(),
                    db: db_label.to_string(),
                    available: all.iter().map(|(_, c)| c.clone()).collect(),
                })
        }
        None => Ok(all.last().cloned().expect("not empty")),
    }
}

/// Read everything a report on campaign `name` shows.
pub fn load(
    conn: &Connection,
    db_name: &str,
    campaign_id: i64,
    name: &str,
    series: &SeriesChoice,
) -> Result<ReportData, ReportError> {
    let campaign = campaign_info(conn, db_name, campaign_id, name)?;
    let base_values = base_values(conn, campaign_id)?;
    let states = state_counts(conn, campaign_id)?;
    let (force_velocity, force_velocity_means) = force_velocity(conn, campaign_id, name)?;
    let effects = effects(conn, name, &base_values)?;
    let tornado = tornado(&effects);
    let (grid_axes, grid) = grid(conn, name)?;
    let variants = variants(conn, name)?;
    let missing = missing(conn, campaign_id)?;
    let failures = failures(conn, campaign_id)?;
    let without_roi = without_roi(conn, name)?;
    let series_asked = !matches!(series, SeriesChoice::BaseAtEveryVelocity);
    let series = load_series(conn, campaign_id, series)?;
    let accuracy = if crate::store::accuracy::has_alternatives(conn, name)? {
        crate::accuracy::study(name, &crate::store::accuracy::study_jobs(conn, name)?)
    } else {
        None
    };
    Ok(ReportData {
        campaign,
        states,
        force_velocity,
        force_velocity_means,
        effects,
        tornado,
        grid_axes,
        grid,
        variants,
        missing,
        failures,
        without_roi,
        series,
        series_asked,
        series_axis: SeriesAxis::default(),
        accuracy,
        stability: crate::store::stability::stability_map(conn)?,
    })
}

fn campaign_info(
    conn: &Connection,
    db_name: &str,
    campaign_id: i64,
    name: &str,
) -> Result<CampaignInfo, ReportError> {
    let spec_json: String = conn.query_row(
        "SELECT spec_json FROM campaigns WHERE id = ?1",
        [campaign_id],
        |r| r.get(0),
    )?;
    let description = serde_json::from_str::<serde_json::Value>(&spec_json)
        .ok()
        .and_then(|v| v["description"].as_str().map(str::to_string))
        .unwrap_or_default();
    let (scene, grains, travel): (String, i64, f64) = conn
        .query_row(
            "SELECT j.scene, j.grains, j.travel FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
             WHERE cj.campaign_id = ?1 ORDER BY j.rowid LIMIT 1",
            [campaign_id],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .optional()?
        .unwrap_or_default();
    let velocities: Vec<f64> = query_rows(
        conn,
        "SELECT DISTINCT j.v0 FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
         WHERE cj.campaign_id = ?1 ORDER BY j.v0",
        [campaign_id],
        |r| r.get(0),
    )?;
    let seeds: Vec<i64> = query_rows(
        conn,
        "SELECT DISTINCT j.seed FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
         WHERE cj.campaign_id = ?1 ORDER BY j.seed",
        [campaign_id],
        |r| r.get(0),
    )?;
    let numerics = query_rows(
        conn,
        "SELECT DISTINCT j.law, j.dt FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
         WHERE cj.campaign_id = ?1 ORDER BY j.law, j.dt",
        [campaign_id],
        |r| numerics_at(r, 0),
    )?;
    let other_campaigns: Vec<String> = query_rows(
        conn,
        "SELECT name FROM campaigns WHERE id != ?1 ORDER BY id",
        [campaign_id],
        |r| r.get(0),
    )?;
    Ok(CampaignInfo {
        name: name.to_string(),
        description,
        db_name: db_name.to_string(),
        scene,
        grains,
        travel,
        velocities,
        seeds,
        numerics,
        other_campaigns,
    })
}

/// The base value of every coefficient, from a base job's row.
fn base_values(conn: &Connection, campaign_id: i64) -> Result<Vec<(String, f64)>, ReportError> {
    let columns = Coefficients::KEYS.join(", j.");
    let sql = format!(
        "SELECT j.{columns} FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
         WHERE cj.campaign_id = ?1 AND cj.role = 'base' ORDER BY j.rowid LIMIT 1"
    );
    let row = conn
        .query_row(&sql, [campaign_id], |r| {
            (0..Coefficients::KEYS.len())
                .map(|k| r.get::<_, f64>(k))
                .collect::<Result<Vec<f64>, _>>()
        })
        .optional()?;
    Ok(match row {
        Some(values) => Coefficients::KEYS
            .iter()
            .map(|k| k.to_string())
            .zip(values)
            .collect(),
        None => Vec::new(),
    })
}

fn state_counts(conn: &Connection, campaign_id: i64) -> Result<Vec<StateCount>, ReportError> {
    let found: Vec<(JobState, i64)> = query_rows(
        conn,
        "SELECT j.state, COUNT(DISTINCT j.id) FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
         WHERE cj.campaign_id = ?1 GROUP BY j.state",
        [campaign_id],
        |r| Ok((r.get(0)?, r.get(1)?)),
    )?;
    let order = [
        JobState::Done,
        JobState::Running,
        JobState::Interrupted,
        JobState::Pending,
        JobState::Failed,
        JobState::Unstable,
    ];
    Ok(order
        .into_iter()
        .map(|s| StateCount {
            state: s,
            jobs: found
                .iter()
                .find(|(k, _)| *k == s)
                .map(|(_, n)| *n)
                .unwrap_or(0),
        })
        .collect())
}

/// The statistics columns of drag_by_level, in the order `level_stats` reads them.
const STATS_COLUMNS: &str =
    "seeds, drag_mean, drag_sem_sq, pull_mean, pull_sem_sq, drag_fluctuation, \
                             z_mean, rho_mean, nonrattlers_mean";

/// The standard error from the views' squared standard error (the views
/// keep to core SQL, which has no square root).
fn standard_error(sem_sq: Option<f64>) -> Option<f64> {
    sem_sq.map(f64::sqrt)
}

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

type ForceVelocity = (Vec<ForceVelocityRow>, Vec<ForceVelocityMean>);

fn force_velocity(
    conn: &Connection,
    campaign_id: i64,
    name: &str,
) -> Result<ForceVelocity, ReportError> {
    // The base points the campaign plans, with their seed counts.
    let planned: Vec<(Numerics, f64, i64)> = query_rows(
        conn,
        "SELECT j.law, j.dt, j.v0, COUNT(*) FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
         WHERE cj.campaign_id = ?1 AND cj.role = 'base' GROUP BY j.law, j.dt, j.v0
         ORDER BY j.law, j.dt, j.v0",
        [campaign_id],
        |r| Ok((numerics_at(r, 0)?, r.get(2)?, r.get(3)?)),
    )?;
    let done: Vec<(Numerics, f64, f64, LevelStats)> = query_rows(
        conn,
        &format!(
            "SELECT law, dt, v0, v0_mm_s, {STATS_COLUMNS} FROM drag_by_level
             WHERE campaign = ?1 AND role = 'base'"
        ),
        [name],
        |r| Ok((numerics_at(r, 0)?, r.get(2)?, r.get(3)?, level_stats(r, 4)?)),
    )?;
    let rows = planned
        .into_iter()
        .map(|(numerics, v0, planned_seeds)| {
            let found = done.iter().find(|(n, v, _, _)| *n == numerics && *v == v0);
            ForceVelocityRow {
                v0_mm_s: found.map(|f| f.2).unwrap_or(v0 * 1000.0),
                stats: found.map(|f| f.3.clone()),
                numerics,
                v0,
                planned_seeds,
            }
        })
        .collect();
    let means = query_rows(
        conn,
        "SELECT law, dt, COUNT(*), AVG(drag_mean), AVG(pull_mean) FROM drag_by_level
         WHERE campaign = ?1 AND role = 'base' GROUP BY law, dt ORDER BY law, dt",
        [name],
        |r| {
            Ok(ForceVelocityMean {
                numerics: numerics_at(r, 0)?,
                velocities: r.get(2)?,
                drag_mean: r.get(3)?,
                pull_mean: r.get(4)?,
            })
        },
    )?;
    Ok((rows, means))
}

/// The noise of an effect relative to the base ⟨F⟩ and its verdict.
pub fn noise_verdict(
    drag_mean: f64,
    drag_sem: Option<f64>,
    base_drag_mean: f64,
    base_drag_sem: Option<f64>,
) -> (Option<f64>, Verdict) {
    match (drag_sem, base_drag_sem) {
        (Some(l), Some(b)) => {
            let noise = NOISE_FACTOR * (l * l + b * b).sqrt();
            let verdict = if (drag_mean - base_drag_mean).abs() < noise {
                Verdict::WithinNoise
            } else {
                Verdict::Effect
            };
            (Some(noise / base_drag_mean.abs()), verdict)
        }
        _ => (None, Verdict::NoiseUnknown),
    }
}

fn effects(
    conn: &Connection,
    name: &str,
    base_values: &[(String, f64)],
) -> Result<Vec<Effect>, ReportError> {
    let mut out: Vec<Effect> = query_rows(
        conn,
        "SELECT coefficient, level, law, dt, v0, v0_mm_s, seeds, drag_mean, drag_sem_sq,
                base_seeds, base_drag_mean, base_drag_sem_sq, relative_change
         FROM oat_effects WHERE campaign = ?1",
        [name],
        |r| {
            let coefficient: String = r.get(0)?;
            let drag_mean: f64 = r.get(7)?;
            let drag_sem = standard_error(r.get(8)?);
            let base_drag_mean: f64 = r.get(10)?;
            let base_drag_sem = standard_error(r.get(11)?);
            let (relative_noise, verdict) =
                noise_verdict(drag_mean, drag_sem, base_drag_mean, base_drag_sem);
            Ok(Effect {
                base_value: base_values
                    .iter()
                    .find(|(k, _)| *k == coefficient)
                    .map(|(_, v)| *v),
                coefficient,
                level: r.get(1)?,
                numerics: numerics_at(r, 2)?,
                v0: r.get(4)?,
                v0_mm_s: r.get(5)?,
                seeds: r.get(6)?,
                drag_mean,
                drag_sem,
                base_seeds: r.get(9)?,
                base_drag_mean,
                base_drag_sem,
                // NULL when the base ⟨F⟩ is exactly 0 (SQLite's x / 0).
                relative_change: r.get::<_, Option<f64>>(12)?.unwrap_or(f64::NAN),
                relative_noise,
                verdict,
            })
        },
    )?;
    out.sort_by(|a, b| {
        key_order(&a.coefficient)
            .cmp(&key_order(&b.coefficient))
            .then(a.coefficient.cmp(&b.coefficient))
            .then(cmp_f64(a.level, b.level))
            .then(cmp_numerics(&a.numerics, &b.numerics))
            .then(cmp_f64(a.v0, b.v0))
    });
    Ok(out)
}

/// Rank the coefficients by the largest |relative change| of any of their
/// levels at any speed (ties keep docs/model.md order).
pub fn tornado(effects: &[Effect]) -> Vec<TornadoRow> {
    let mut rows: Vec<TornadoRow> = Vec::new();
    for e in effects {
        match rows.iter_mut().find(|r| r.coefficient == e.coefficient) {
            Some(r) => {
                if !r.levels.contains(&e.level) {
                    r.levels.push(e.level);
                }
                r.lowest = r.lowest.min(e.relative_change);
                r.highest = r.highest.max(e.relative_change);
                if e.relative_change.abs() > r.largest.relative_change.abs() {
                    r.largest = e.clone();
                }
            }
            None => rows.push(TornadoRow {
                rank: 0,
                coefficient: e.coefficient.clone(),
                base_value: e.base_value,
                levels: vec![e.level],
                lowest: e.relative_change,
                highest: e.relative_change,
                largest: e.clone(),
            }),
        }
    }
    for r in &mut rows {
        r.levels.sort_by(|a, b| cmp_f64(*a, *b));
    }
    rows.sort_by(|a, b| {
        cmp_f64(
            b.largest.relative_change.abs(),
            a.largest.relative_change.abs(),
        )
    });
    for (k, r) in rows.iter_mut().enumerate() {
        r.rank = k + 1;
    }
    rows
}

fn grid(conn: &Connection, name: &str) -> Result<(Vec<String>, Vec<GridRow>), ReportError> {
    let mut rows: Vec<GridRow> = query_rows(
        conn,
        &format!(
            "SELECT law, dt, v0, v0_mm_s, grid_point, {STATS_COLUMNS} FROM drag_by_level
             WHERE campaign = ?1 AND role = 'grid'"
        ),
        [name],
        |r| {
            let point: String = r.get(4)?;
            Ok(GridRow {
                numerics: numerics_at(r, 0)?,
                v0: r.get(2)?,
                v0_mm_s: r.get(3)?,
                point: parse_grid_point(&point),
                stats: level_stats(r, 5)?,
            })
        },
    )?;
    let axes: Vec<String> = rows
        .first()
        .map(|r| r.point.iter().map(|(k, _)| k.clone()).collect())
        .unwrap_or_default();
    rows.sort_by(|a, b| {
        cmp_numerics(&a.numerics, &b.numerics)
            .then(cmp_f64(a.v0, b.v0))
            .then_with(|| {
                a.point
                    .iter()
                    .zip(&b.point)
                    .map(|((_, x), (_, y))| cmp_f64(*x, *y))
                    .find(|o| o.is_ne())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
    });
    Ok((axes, rows))
}

/// `AVG(x)` and its squared standard error over the group, as drag_by_level
/// writes them (core SQL: the root is taken by [`standard_error`]).
fn mean_and_sem(x: &str) -> String {
    format!(
        "AVG({x}), CASE WHEN COUNT({x}) > 1 THEN MAX(SUM({x} * {x}) - COUNT({x}) * AVG({x}) * AVG({x}), 0.0) \
         / (COUNT({x}) - 1) / COUNT({x}) END"
    )
}

/// The base model and its variants (roles 'base' and 'variant'), each at
/// every speed and numerics, when the campaign has variants: ⟨F⟩ and the
/// pull as drag_by_level gives them, the other figures' means and standard
/// errors over seeds from job_results (drag_by_level has no standard error
/// for them), and ⟨F⟩ against the base at the same speed and numerics.
fn variants(conn: &Connection, name: &str) -> Result<Vec<VariantRow>, ReportError> {
    let has_variants: bool = conn.query_row(
        "SELECT EXISTS (SELECT 1 FROM job_results WHERE campaign = ?1 AND role = 'variant')",
        [name],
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
    .map(mean_and_sem)
    .join(", ");
    let sql = format!(
        "WITH spread AS (
             SELECT role, coefficient, grid_point, v0, dt, law, {others}
             FROM job_results
             WHERE campaign = ?1 AND role IN ('base', 'variant') AND drag_mean IS NOT NULL
             GROUP BY role, coefficient, grid_point, v0, dt, law)
         SELECT d.role, d.coefficient, d.grid_point, d.law, d.dt, d.v0, d.v0_mm_s, d.seeds,
                d.drag_mean, d.drag_sem_sq, d.pull_mean, d.pull_sem_sq, s.*,
                b.drag_mean, b.drag_sem_sq, d.drag_mean / b.drag_mean - 1.0
         FROM drag_by_level d
         JOIN spread s ON s.role = d.role AND s.coefficient IS d.coefficient
              AND s.grid_point = d.grid_point AND s.v0 = d.v0 AND s.dt = d.dt AND s.law = d.law
         LEFT JOIN drag_by_level b ON b.campaign = d.campaign AND b.role = 'base'
              AND b.v0 = d.v0 AND b.dt = d.dt AND b.law = d.law
         WHERE d.campaign = ?1 AND d.role IN ('base', 'variant')"
    );
    let mut out: Vec<VariantRow> = query_rows(conn, &sql, [name], |r| {
        let base = r.get::<_, RoleKind>(0)? == RoleKind::Base;
        let pair = |at: usize| -> rusqlite::Result<MeanSem> {
            Ok(MeanSem {
                mean: r.get(at)?,
                sem: standard_error(r.get(at + 1)?),
            })
        };
        let coefficient: String = r.get::<_, Option<String>>(1)?.unwrap_or_default();
        let drag = pair(8)?;
        // spread's six key columns come first in s.*.
        let at = 12 + 6;
        let base_drag: Option<f64> = r.get(at + 10)?;
        let base_sem = standard_error(r.get(at + 11)?);
        let (relative_change, verdict) = match (base, drag.mean, base_drag) {
            (false, Some(m), Some(b)) => (
                r.get::<_, Option<f64>>(at + 12)?,
                Some(noise_verdict(m, drag.sem, b, base_sem).1),
            ),
            _ => (None, None),
        };
        Ok(VariantRow {
            option: coefficient
                .strip_prefix("model.")
                .unwrap_or(&coefficient)
                .to_string(),
            choice: if base {
                "default".to_string()
            } else {
                r.get(2)?
            },
            numerics: numerics_at(r, 3)?,
            v0: r.get(5)?,
            v0_mm_s: r.get(6)?,
            seeds: r.get(7)?,
            drag,
            pull: pair(10)?,
            drag_std: pair(at)?,
            z: pair(at + 2)?,
            rho: pair(at + 4)?,
            nonrattlers: pair(at + 6)?,
            wall_seconds: pair(at + 8)?,
            relative_change,
            verdict,
        })
    })?;
    let option_order = |o: &str| {
        crate::engine::variants::ModelVariants::KEYS
            .iter()
            .position(|k| *k == o)
            .map_or(0, |p| p + 1)
    };
    out.sort_by(|a, b| {
        cmp_numerics(&a.numerics, &b.numerics)
            .then(cmp_f64(a.v0, b.v0))
            .then(option_order(&a.option).cmp(&option_order(&b.option)))
            .then(a.choice.cmp(&b.choice))
    });
    Ok(out)
}

fn missing(conn: &Connection, campaign_id: i64) -> Result<Vec<MissingPoint>, ReportError> {
    type Key = (RoleKind, String, Option<f64>, String, Numerics, f64);
    let rows: Vec<(Key, JobState, i64)> = query_rows(
        conn,
        "SELECT cj.role, COALESCE(cj.coefficient, ''), cj.level, cj.grid_point, j.law, j.dt, j.v0, j.state, COUNT(*)
         FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id WHERE cj.campaign_id = ?1
         GROUP BY cj.role, cj.coefficient, cj.level, cj.grid_point, j.law, j.dt, j.v0, j.state",
        [campaign_id],
        |r| {
            let key = (
                r.get(0)?,
                r.get(1)?,
                r.get(2)?,
                r.get(3)?,
                numerics_at(r, 4)?,
                r.get(6)?,
            );
            Ok((key, r.get(7)?, r.get(8)?))
        },
    )?;
    let mut points: Vec<(Key, Vec<(JobState, i64)>)> = Vec::new();
    for (key, state, n) in rows {
        match points.iter_mut().find(|(k, _)| *k == key) {
            Some((_, s)) => s.push((state, n)),
            None => points.push((key, vec![(state, n)])),
        }
    }
    // Base, one at a time, grid, variants.
    points.sort_by(|(a, _), (b, _)| {
        a.0.cmp(&b.0)
            .then(key_order(&a.1).cmp(&key_order(&b.1)))
            .then(cmp_f64(a.2.unwrap_or(0.0), b.2.unwrap_or(0.0)))
            .then(a.3.cmp(&b.3))
            .then(cmp_numerics(&a.4, &b.4))
            .then(cmp_f64(a.5, b.5))
    });
    let mut out = Vec::new();
    for ((role, coefficient, level, grid_point, numerics, v0), states) in points {
        let planned: i64 = states.iter().map(|(_, n)| n).sum();
        let done: i64 = states
            .iter()
            .filter(|(s, _)| *s == JobState::Done)
            .map(|(_, n)| n)
            .sum();
        if done == planned {
            continue;
        }
        let not_done: Vec<String> = [
            JobState::Running,
            JobState::Interrupted,
            JobState::Pending,
            JobState::Failed,
            JobState::Unstable,
        ]
        .iter()
        .filter_map(|s| {
            states
                .iter()
                .find(|(k, _)| k == s)
                .map(|(_, n)| format!("{n} {s}"))
        })
        .collect();
        out.push(MissingPoint {
            point: point_label(
                role,
                Some(coefficient.as_str()).filter(|c| !c.is_empty()),
                level,
                &grid_point,
            ),
            numerics,
            v0,
            planned,
            done,
            not_done: not_done.join(", "),
        });
    }
    Ok(out)
}

/// The labels of a job's points in the campaign, joined with '; '.
fn job_points(conn: &Connection, campaign_id: i64, job: &str) -> Result<String, ReportError> {
    let labels: Vec<String> = query_rows(
        conn,
        "SELECT role, COALESCE(coefficient, ''), level, grid_point FROM campaign_jobs
         WHERE campaign_id = ?1 AND job_id = ?2 ORDER BY role, coefficient, level",
        params![campaign_id, job],
        |r| {
            let coefficient: String = r.get(1)?;
            Ok(point_label(
                r.get(0)?,
                Some(coefficient.as_str()).filter(|c| !c.is_empty()),
                r.get(2)?,
                &r.get::<_, String>(3)?,
            ))
        },
    )?;
    Ok(labels.join("; "))
}

fn failures(conn: &Connection, campaign_id: i64) -> Result<Vec<FailedJob>, ReportError> {
    let rows: Vec<(String, f64, i64, JobState, String)> = query_rows(
        conn,
        "SELECT DISTINCT j.id, j.v0, j.seed, j.state, COALESCE(j.error, ''), j.rowid
         FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
         WHERE cj.campaign_id = ?1 AND j.state IN ('failed', 'unstable') ORDER BY j.rowid",
        [campaign_id],
        |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
    )?;
    rows.into_iter()
        .map(|(id, v0, seed, state, error)| {
            Ok(FailedJob {
                point: job_points(conn, campaign_id, &id)?,
                id,
                v0,
                seed,
                state,
                error,
            })
        })
        .collect()
}

fn without_roi(conn: &Connection, name: &str) -> Result<Vec<JobWithoutRoi>, ReportError> {
    query_rows(
        conn,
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

/// The job ids whose series to show, checked against the campaign.
fn series_jobs(
    conn: &Connection,
    campaign_id: i64,
    choice: &SeriesChoice,
) -> Result<Vec<String>, ReportError> {
    let campaign: String = conn.query_row(
        "SELECT name FROM campaigns WHERE id = ?1",
        [campaign_id],
        |r| r.get(0),
    )?;
    // Base jobs done, lowest seed first within each (numerics, speed).
    let base_done = |conn: &Connection| -> Result<Vec<(String, f64)>, ReportError> {
        let rows: Vec<(String, f64, String, f64)> = query_rows(
            conn,
            "SELECT j.id, j.v0, j.law, j.dt FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
             WHERE cj.campaign_id = ?1 AND cj.role = 'base' AND j.state = 'done'
             ORDER BY j.law, j.dt, j.v0, j.seed",
            [campaign_id],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)),
        )?;
        let mut out: Vec<(String, f64)> = Vec::new();
        let mut seen: Vec<(String, f64, f64)> = Vec::new();
        for (id, v0, law, dt) in rows {
            if !seen.contains(&(law.clone(), dt, v0)) {
                seen.push((law, dt, v0));
                out.push((id, v0));
            }
        }
        Ok(out)
    };
    match choice {
        SeriesChoice::BaseAtEveryVelocity => {
            Ok(base_done(conn)?.into_iter().map(|(id, _)| id).collect())
        }
        SeriesChoice::BaseAt(v) => {
            let all = base_done(conn)?;
            let chosen: Vec<String> = all
                .iter()
                .filter(|(_, v0)| (v0 - v).abs() <= 1e-9 * v.abs().max(1e-12))
                .map(|(id, _)| id.clone())
                .collect();
            if chosen.is_empty() {
                let mut speeds: Vec<String> = all
                    .iter()
                    .map(|(_, v0)| super::tables::short(v0 * 1e3, 6))
                    .collect();
                speeds.dedup();
                return Err(ReportError::NoBaseJobAt {
                    v0_mm_s: super::tables::short(v * 1e3, 6),
                    campaign,
                    available: speeds,
                });
            }
            Ok(chosen)
        }
        SeriesChoice::Job(id) => {
            let state: Option<String> = conn
                .query_row(
                    "SELECT j.state FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
                     WHERE cj.campaign_id = ?1 AND j.id = ?2 LIMIT 1",
                    params![campaign_id, id],
                    |r| r.get(0),
                )
                .optional()?;
            match state.as_deref() {
                None => Err(ReportError::UnknownJob {
                    id: id.clone(),
                    campaign,
                }),
                Some("done") => Ok(vec![id.clone()]),
                Some(s) => Err(ReportError::JobNotDone {
                    id: id.clone(),
                    state: s.to_string(),
                }),
            }
        }
    }
}

fn load_series(
    conn: &Connection,
    campaign_id: i64,
    choice: &SeriesChoice,
) -> Result<Vec<Series>, ReportError> {
    let mut out = Vec::new();
    for id in series_jobs(conn, campaign_id, choice)? {
        let (v0, seed, law, dt, config_json): (f64, i64, String, f64, String) = conn.query_row(
            "SELECT v0, seed, law, dt, config_json FROM jobs WHERE id = ?1",
            [&id],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
        )?;
        let roi_half_width = serde_json::from_str::<serde_json::Value>(&config_json)
            .ok()
            .and_then(|c| c["scene"]["roi_half_width"].as_f64());
        let samples = query_rows(
            conn,
            "SELECT time, intruder_x, drag, z, rho, nonrattlers, rattlers FROM samples
             WHERE job_id = ?1 ORDER BY idx",
            [&id],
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
        out.push(Series {
            point: job_points(conn, campaign_id, &id)?,
            job_id: id,
            numerics: Numerics { law, dt },
            v0,
            seed,
            roi_half_width,
            samples,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_noise_rule() {
        // |0.108 − 0.105| = 0.003 < 2 √(0.004² + 0.005²) = 0.0128.
        let (noise, v) = noise_verdict(0.108, Some(0.004), 0.105, Some(0.005));
        assert_eq!(v, Verdict::WithinNoise);
        assert!(
            (noise.unwrap() - 2.0 * (0.004f64.powi(2) + 0.005f64.powi(2)).sqrt() / 0.105).abs()
                < 1e-15
        );
        assert_eq!(
            noise_verdict(0.092, Some(0.002), 0.105, Some(0.005)).1,
            Verdict::Effect
        );
        assert_eq!(
            noise_verdict(0.101, None, 0.105, Some(0.005)),
            (None, Verdict::NoiseUnknown)
        );
    }

    fn sample(time: f64, intruder_x: f64) -> SeriesSample {
        SeriesSample {
            time,
            intruder_x,
            drag: 0.0,
            z: 0.0,
            rho: 0.0,
            nonrattlers: 0,
            rattlers: 0,
        }
    }

    #[test]
    fn the_roi_passage_follows_the_intruder() {
        // x(t) = −20 mm + V0 t with V0 = 2 mm/s, ROI |x| ≤ 16 mm: from t = 2 s.
        let mut s = Series {
            job_id: "j".into(),
            point: "base".into(),
            numerics: Numerics {
                law: "cylinder".into(),
                dt: 1e-6,
            },
            v0: 0.002,
            seed: 1,
            roi_half_width: Some(0.016),
            samples: (0..=10)
                .map(|k| sample(k as f64, -0.020 + 0.002 * k as f64))
                .collect(),
        };
        let (a, b) = s.roi_passage().unwrap();
        assert!((a - 2.0).abs() < 1e-9 && b == 10.0, "{a} {b}");
        assert_eq!(s.in_roi(-0.0161), Some(false));
        assert_eq!(s.in_roi(0.016), Some(true));
        s.samples.truncate(2);
        assert_eq!(s.roi_passage(), None, "the series ends before the ROI");
        s.roi_half_width = None;
        assert_eq!(s.in_roi(0.0), None);
    }
}
