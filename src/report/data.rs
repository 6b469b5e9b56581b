//! What a report shows, as typed data, and the pure functions that build it
//! from the rows the store reads ([`crate::store::views`], one read
//! transaction, so that a campaign still running gives a consistent
//! picture). No SQL here: the functions can be tested on rows made by hand.
//!
//! Nothing here computes a statistic the views already give: means, spreads
//! and relative changes are copied as SQLite returns them. What is computed
//! here is only what the views do not hold: the noise verdict of an effect,
//! the tornado ranking (a choice among the view's rows), and what is missing.

use super::error::ReportError;
use super::numbers::short;
use crate::domain::{JobState, Role, RoleColumns, RoleKind};
use crate::engine::scene::{CoefficientKind, Coefficients};
use crate::store::views::{
    CampaignOverview, CampaignRow, CampaignRows, DoneBaseJob, EffectRow, FailedJobRow,
    JobSeriesRows, LevelRow, PlannedPoint, PointStateCount, VariantLevelRow,
};
pub use crate::store::views::{
    ForceVelocityMean, JobWithoutRoi, LevelStats, MeanSem, Numerics, SeriesSample,
};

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

/// The words used in tables.
impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Effect => "effect",
            Verdict::WithinNoise => "within noise",
            Verdict::NoiseUnknown => "noise unknown",
        })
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

/// 'default' or 'static_friction = reset'.
impl std::fmt::Display for VariantRow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.option.is_empty() {
            f.write_str(&self.choice)
        } else {
            write!(f, "{} = {}", self.option, self.choice)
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

/// The labels of a job's roles in the campaign, joined with '; '.
fn roles_label(roles: &[RoleColumns]) -> String {
    let labels: Vec<String> = roles
        .iter()
        .map(|(kind, coefficient, level, grid_point)| {
            let coefficient = coefficient.as_deref().filter(|c| !c.is_empty());
            point_label(*kind, coefficient, *level, grid_point)
        })
        .collect();
    labels.join("; ")
}

/// The campaign to report on: the one named, or the most recently updated
/// (`campaigns` least recently updated first, as the store lists them).
pub fn choose_campaign(
    campaigns: &[CampaignRow],
    db_label: &str,
    name: Option<&str>,
) -> Result<CampaignRow, ReportError> {
    let Some(last) = campaigns.last() else {
        return Err(ReportError::NoCampaigns(db_label.to_string()));
    };
    match name {
        Some(n) => campaigns
            .iter()
            .find(|c| c.name == n)
            .cloned()
            .ok_or_else(|| ReportError::UnknownCampaign {
                name: n.to_string(),
                db: db_label.to_string(),
                available: campaigns.iter().map(|c| c.name.clone()).collect(),
            }),
        None => Ok(last.clone()),
    }
}

/// The job ids whose series to show, checked against the campaign:
/// `job_state` is the state of the job of a [`SeriesChoice::Job`] in the
/// campaign (None if it is not one of its jobs).
pub fn series_jobs(
    campaign: &str,
    done_base: &[DoneBaseJob],
    choice: &SeriesChoice,
    job_state: Option<JobState>,
) -> Result<Vec<String>, ReportError> {
    // Lowest seed first within each (numerics, speed).
    let mut first: Vec<&DoneBaseJob> = Vec::new();
    for j in done_base {
        if !first
            .iter()
            .any(|f| f.numerics == j.numerics && f.v0 == j.v0)
        {
            first.push(j);
        }
    }
    match choice {
        SeriesChoice::BaseAtEveryVelocity => Ok(first.iter().map(|j| j.id.clone()).collect()),
        SeriesChoice::BaseAt(v) => {
            let chosen: Vec<String> = first
                .iter()
                .filter(|j| (j.v0 - v).abs() <= 1e-9 * v.abs().max(1e-12))
                .map(|j| j.id.clone())
                .collect();
            if chosen.is_empty() {
                let mut speeds: Vec<String> = first.iter().map(|j| short(j.v0 * 1e3, 6)).collect();
                speeds.dedup();
                return Err(ReportError::NoBaseJobAt {
                    v0_mm_s: short(v * 1e3, 6),
                    campaign: campaign.to_string(),
                    available: speeds,
                });
            }
            Ok(chosen)
        }
        SeriesChoice::Job(id) => match job_state {
            None => Err(ReportError::UnknownJob {
                id: id.clone(),
                campaign: campaign.to_string(),
            }),
            Some(JobState::Done) => Ok(vec![id.clone()]),
            Some(s) => Err(ReportError::JobNotDone {
                id: id.clone(),
                state: s.to_string(),
            }),
        },
    }
}

/// A job's time series from its stored rows.
pub fn series(rows: JobSeriesRows) -> Series {
    let roi_half_width = serde_json::from_str::<serde_json::Value>(&rows.config_json)
        .ok()
        .and_then(|c| c["scene"]["roi_half_width"].as_f64());
    Series {
        point: roles_label(&rows.roles),
        job_id: rows.id,
        numerics: rows.numerics,
        v0: rows.v0,
        seed: rows.seed,
        roi_half_width,
        samples: rows.samples,
    }
}

/// Everything a report on `campaign` shows, from the store's rows.
pub fn assemble(
    db_name: &str,
    campaign: &CampaignRow,
    rows: CampaignRows,
    series: Vec<Series>,
    series_asked: bool,
) -> ReportData {
    let effects = effects(rows.effects, &rows.base_values);
    let (grid_axes, grid) = grid(rows.grid_levels);
    ReportData {
        campaign: campaign_info(db_name, &campaign.name, rows.overview),
        states: state_counts(&rows.states),
        force_velocity: force_velocity(rows.planned_base, rows.base_levels),
        force_velocity_means: rows.base_means,
        tornado: tornado(&effects),
        effects,
        grid_axes,
        grid,
        variants: variants(rows.variants),
        missing: missing(rows.point_states),
        failures: rows.failures.into_iter().map(failed_job).collect(),
        without_roi: rows.without_roi,
        series,
        series_asked,
        series_axis: SeriesAxis::default(),
        accuracy: if rows.study_jobs.is_empty() {
            None
        } else {
            crate::accuracy::study(&campaign.name, &rows.study_jobs)
        },
        stability: rows.stability_map,
    }
}

fn campaign_info(db_name: &str, name: &str, o: CampaignOverview) -> CampaignInfo {
    let description = serde_json::from_str::<serde_json::Value>(&o.spec_json)
        .ok()
        .and_then(|v| v["description"].as_str().map(str::to_string))
        .unwrap_or_default();
    CampaignInfo {
        name: name.to_string(),
        description,
        db_name: db_name.to_string(),
        scene: o.scene,
        grains: o.grains,
        travel: o.travel,
        velocities: o.velocities,
        seeds: o.seeds,
        numerics: o.numerics,
        other_campaigns: o.other_campaigns,
    }
}

/// Every state, in the order a report lists them.
fn state_counts(found: &[(JobState, i64)]) -> Vec<StateCount> {
    let order = [
        JobState::Done,
        JobState::Running,
        JobState::Interrupted,
        JobState::Pending,
        JobState::Failed,
        JobState::Unstable,
    ];
    order
        .into_iter()
        .map(|s| StateCount {
            state: s,
            jobs: found
                .iter()
                .find(|(k, _)| *k == s)
                .map(|(_, n)| *n)
                .unwrap_or(0),
        })
        .collect()
}

/// The base points the campaign plans, each with its finished seeds' statistics.
fn force_velocity(planned: Vec<PlannedPoint>, done: Vec<LevelRow>) -> Vec<ForceVelocityRow> {
    planned
        .into_iter()
        .map(|p| {
            let found = done
                .iter()
                .find(|d| d.numerics == p.numerics && d.v0 == p.v0);
            ForceVelocityRow {
                v0_mm_s: found.map(|f| f.v0_mm_s).unwrap_or(p.v0 * 1000.0),
                stats: found.map(|f| f.stats.clone()),
                numerics: p.numerics,
                v0: p.v0,
                planned_seeds: p.seeds,
            }
        })
        .collect()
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

/// The effects with their base values and verdicts, by coefficient
/// (docs/model.md order), level, numerics and speed.
fn effects(rows: Vec<EffectRow>, base_values: &[(String, f64)]) -> Vec<Effect> {
    let mut out: Vec<Effect> = rows
        .into_iter()
        .map(|r| {
            let (relative_noise, verdict) =
                noise_verdict(r.drag_mean, r.drag_sem, r.base_drag_mean, r.base_drag_sem);
            Effect {
                base_value: base_values
                    .iter()
                    .find(|(k, _)| *k == r.coefficient)
                    .map(|(_, v)| *v),
                coefficient: r.coefficient,
                level: r.level,
                numerics: r.numerics,
                v0: r.v0,
                v0_mm_s: r.v0_mm_s,
                seeds: r.seeds,
                drag_mean: r.drag_mean,
                drag_sem: r.drag_sem,
                base_seeds: r.base_seeds,
                base_drag_mean: r.base_drag_mean,
                base_drag_sem: r.base_drag_sem,
                // NULL when the base ⟨F⟩ is exactly 0 (SQLite's x / 0).
                relative_change: r.relative_change.unwrap_or(f64::NAN),
                relative_noise,
                verdict,
            }
        })
        .collect();
    out.sort_by(|a, b| {
        key_order(&a.coefficient)
            .cmp(&key_order(&b.coefficient))
            .then(a.coefficient.cmp(&b.coefficient))
            .then(cmp_f64(a.level, b.level))
            .then(cmp_numerics(&a.numerics, &b.numerics))
            .then(cmp_f64(a.v0, b.v0))
    });
    out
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

/// The grid axes (those of the first point) and the grid points, by
/// numerics, speed and point.
fn grid(levels: Vec<LevelRow>) -> (Vec<String>, Vec<GridRow>) {
    let mut rows: Vec<GridRow> = levels
        .into_iter()
        .map(|l| GridRow {
            point: parse_grid_point(&l.grid_point),
            numerics: l.numerics,
            v0: l.v0,
            v0_mm_s: l.v0_mm_s,
            stats: l.stats,
        })
        .collect();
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
    (axes, rows)
}

/// The base model and its variants with their change from the base and its
/// verdict, by numerics, speed, option (model.variants order) and choice.
fn variants(rows: Vec<VariantLevelRow>) -> Vec<VariantRow> {
    let mut out: Vec<VariantRow> = rows
        .into_iter()
        .map(|r| {
            let base = r.kind == RoleKind::Base;
            let (relative_change, verdict) = match (base, r.drag.mean, r.base_drag.mean) {
                (false, Some(m), Some(b)) => (
                    r.relative_change,
                    Some(noise_verdict(m, r.drag.sem, b, r.base_drag.sem).1),
                ),
                _ => (None, None),
            };
            let coefficient = r.coefficient.unwrap_or_default();
            VariantRow {
                option: coefficient
                    .strip_prefix("model.")
                    .unwrap_or(&coefficient)
                    .to_string(),
                choice: if base {
                    "default".to_string()
                } else {
                    r.choice
                },
                numerics: r.numerics,
                v0: r.v0,
                v0_mm_s: r.v0_mm_s,
                seeds: r.seeds,
                drag: r.drag,
                pull: r.pull,
                drag_std: r.drag_std,
                z: r.z,
                rho: r.rho,
                nonrattlers: r.nonrattlers,
                wall_seconds: r.wall_seconds,
                relative_change,
                verdict,
            }
        })
        .collect();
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
    out
}

/// The points with seeds not all done: base, one at a time, grid, variants.
fn missing(counts: Vec<PointStateCount>) -> Vec<MissingPoint> {
    type Key = (RoleColumns, Numerics, f64);
    let mut points: Vec<(Key, Vec<(JobState, i64)>)> = Vec::new();
    for c in counts {
        let key = (c.role, c.numerics, c.v0);
        match points.iter_mut().find(|(k, _)| *k == key) {
            Some((_, s)) => s.push((c.state, c.jobs)),
            None => points.push((key, vec![(c.state, c.jobs)])),
        }
    }
    points.sort_by(|((a, an, av), _), ((b, bn, bv), _)| {
        let coefficient = |r: &RoleColumns| r.1.clone().unwrap_or_default();
        a.0.cmp(&b.0)
            .then(key_order(&coefficient(a)).cmp(&key_order(&coefficient(b))))
            .then(cmp_f64(a.2.unwrap_or(0.0), b.2.unwrap_or(0.0)))
            .then(a.3.cmp(&b.3))
            .then(cmp_numerics(an, bn))
            .then(cmp_f64(*av, *bv))
    });
    let mut out = Vec::new();
    for (((role, coefficient, level, grid_point), numerics, v0), states) in points {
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
                coefficient.as_deref().filter(|c| !c.is_empty()),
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
    out
}

fn failed_job(f: FailedJobRow) -> FailedJob {
    FailedJob {
        point: roles_label(&f.roles),
        id: f.id,
        v0: f.v0,
        seed: f.seed,
        state: f.state,
        error: f.error,
    }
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

    fn cylinder() -> Numerics {
        Numerics {
            law: "cylinder".into(),
            dt: 3.2e-6,
        }
    }

    fn effect_row(coefficient: &str, level: f64, drag: f64, sem: Option<f64>) -> EffectRow {
        EffectRow {
            coefficient: coefficient.into(),
            level,
            numerics: cylinder(),
            v0: 0.001,
            v0_mm_s: 1.0,
            seeds: 2,
            drag_mean: drag,
            drag_sem: sem,
            base_seeds: 2,
            base_drag_mean: 0.1,
            base_drag_sem: Some(0.002),
            relative_change: Some(drag / 0.1 - 1.0),
        }
    }

    /// A report from rows made by hand, without SQLite: the planned points
    /// meet their statistics, effects come in docs/model.md order with their
    /// verdicts, the tornado ranks by the largest change, and what is not
    /// done is listed with its role's label.
    #[test]
    fn a_report_is_assembled_from_rows_alone() {
        let stats = LevelStats {
            seeds: 2,
            drag_mean: 0.1,
            drag_sem: Some(0.002),
            pull_mean: Some(0.14),
            pull_sem: Some(0.002),
            drag_fluctuation: Some(0.02),
            z_mean: Some(3.1),
            rho_mean: Some(0.07),
            nonrattlers_mean: Some(90.0),
        };
        let base_role: RoleColumns = (RoleKind::Base, None, None, String::new());
        let count = |state, jobs| PointStateCount {
            role: base_role.clone(),
            numerics: cylinder(),
            v0: 0.001,
            state,
            jobs,
        };
        let rows = CampaignRows {
            overview: CampaignOverview {
                spec_json: r#"{"name":"c","description":"by hand"}"#.into(),
                scene: "tiny".into(),
                grains: 100,
                travel: 0.004,
                velocities: vec![0.001, 0.002],
                seeds: vec![1, 2, 3],
                numerics: vec![cylinder()],
                other_campaigns: vec![],
            },
            base_values: vec![("mu_gg".into(), 1.2), ("e_gg".into(), 0.3)],
            states: vec![(JobState::Done, 2), (JobState::Pending, 1)],
            planned_base: vec![
                PlannedPoint {
                    numerics: cylinder(),
                    v0: 0.001,
                    seeds: 3,
                },
                PlannedPoint {
                    numerics: cylinder(),
                    v0: 0.002,
                    seeds: 3,
                },
            ],
            base_levels: vec![LevelRow {
                numerics: cylinder(),
                v0: 0.001,
                v0_mm_s: 1.0,
                grid_point: String::new(),
                stats: stats.clone(),
            }],
            base_means: vec![],
            // The view's order is not the report's.
            effects: vec![
                effect_row("e_gg", 0.6, 0.101, Some(0.002)),
                effect_row("mu_gg", 2.4, 0.130, Some(0.002)),
                effect_row("mu_gg", 0.6, 0.095, None),
            ],
            grid_levels: vec![],
            variants: vec![],
            point_states: vec![count(JobState::Done, 2), count(JobState::Pending, 1)],
            failures: vec![],
            without_roi: vec![],
            done_base: vec![],
            study_jobs: vec![],
            stability_map: vec![],
        };
        let campaign = CampaignRow {
            id: 1,
            name: "c".into(),
        };
        let data = assemble("c.sqlite", &campaign, rows, vec![], false);
        assert_eq!(data.campaign.description, "by hand");
        assert_eq!(data.force_velocity.len(), 2);
        assert_eq!(data.force_velocity[0].stats, Some(stats));
        assert_eq!(
            data.force_velocity[1].stats, None,
            "no seed finished at 2 mm/s"
        );
        assert_eq!(data.force_velocity[1].v0_mm_s, 2.0);
        let order: Vec<(&str, f64, Verdict)> = data
            .effects
            .iter()
            .map(|e| (e.coefficient.as_str(), e.level, e.verdict))
            .collect();
        assert_eq!(
            order,
            [
                ("mu_gg", 0.6, Verdict::NoiseUnknown),
                ("mu_gg", 2.4, Verdict::Effect),
                ("e_gg", 0.6, Verdict::WithinNoise),
            ]
        );
        assert_eq!(data.effects[0].base_value, Some(1.2));
        assert_eq!(data.tornado[0].coefficient, "mu_gg");
        assert_eq!(data.tornado[0].levels, [0.6, 2.4]);
        assert_eq!(data.tornado[1].rank, 2);
        assert_eq!(data.missing.len(), 1);
        assert_eq!(data.missing[0].point, "base");
        assert_eq!((data.missing[0].planned, data.missing[0].done), (3, 2));
        assert_eq!(data.missing[0].not_done, "1 pending");
        let done = data.states.iter().find(|s| s.state == JobState::Done);
        assert_eq!(done.map(|s| s.jobs), Some(2));
        assert_eq!(data.states.len(), JobState::ALL.len());
    }

    #[test]
    fn the_series_choice_is_checked_against_the_campaign() {
        let job = |id: &str, v0: f64| DoneBaseJob {
            id: id.into(),
            numerics: cylinder(),
            v0,
        };
        let done = [job("a1", 0.001), job("a2", 0.001), job("b1", 0.002)];
        let all = series_jobs("c", &done, &SeriesChoice::BaseAtEveryVelocity, None).unwrap();
        assert_eq!(all, ["a1", "b1"], "the lowest seed at each speed");
        let at = series_jobs("c", &done, &SeriesChoice::BaseAt(0.002), None).unwrap();
        assert_eq!(at, ["b1"]);
        let err = series_jobs("c", &done, &SeriesChoice::BaseAt(0.003), None).unwrap_err();
        assert!(err.to_string().contains("at: 1, 2 mm/s"), "{err}");
        let choice = SeriesChoice::Job("x".into());
        let err = series_jobs("c", &done, &choice, Some(JobState::Running)).unwrap_err();
        assert!(err.to_string().contains("'x' is running"), "{err}");
        assert!(series_jobs("c", &done, &choice, None).is_err());
        assert_eq!(
            series_jobs("c", &done, &choice, Some(JobState::Done)).unwrap(),
            ["x"]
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
