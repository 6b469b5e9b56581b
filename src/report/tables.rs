//! The report's tables as plain data, shared by every exporter: a column
//! knows its key and unit (for CSV and JSON, which carry the database's
//! values exactly) and its header and number format (for text and
//! Markdown, which print a fixed number of significant digits).

use super::data::{coefficient_unit, Numerics, ReportData, Series, Verdict};
pub use super::numbers::{exact, scientific, short, significant};
use crate::domain::JobState;

/// How a column's numbers are printed in text and Markdown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Text as it is.
    Text,
    /// A whole number.
    Int,
    /// A force: four significant digits, scientific (1.234e-3).
    Force,
    /// Four significant digits, fixed notation where it reads well (3.412, 0.05123).
    Number,
    /// A fraction printed in percent with one decimal and its sign (+12.3).
    Percent,
    /// A fraction ≥ 0 printed in percent with one decimal (12.3).
    Share,
    /// Six significant digits, trailing zeros dropped (2.7, 0.5).
    Short,
    /// The shortest text that reads back as the same value (1.2, 3.2e-6).
    Exact,
    /// A length in m printed in mm with four significant digits.
    Millimetre,
}

/// One value of a table.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// No value: not finished, or not defined (a standard error of one seed).
    Missing,
    /// Nothing to say (a footer's empty cell).
    Blank,
    /// Text.
    Text(String),
    /// A whole number.
    Int(i64),
    /// A real number as the database holds it.
    Real(f64),
}

impl Value {
    fn real(x: Option<f64>) -> Value {
        x.map_or(Value::Missing, Value::Real)
    }
}

/// A column: `key [raw_unit]` in CSV and JSON, `header` in text and Markdown.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Machine name (CSV header, JSON key).
    pub key: String,
    /// Unit of the stored value ('' for text, '-' for dimensionless).
    pub raw_unit: String,
    /// Header for people, with the unit of the printed value.
    pub header: String,
    /// How text and Markdown print it.
    pub kind: Kind,
    /// Text and Markdown leave the column out when all rows hold the same value.
    pub only_if_varies: bool,
}

fn col(key: &str, raw_unit: &str, header: &str, kind: Kind) -> Column {
    Column {
        key: key.to_string(),
        raw_unit: raw_unit.to_string(),
        header: header.to_string(),
        kind,
        only_if_varies: false,
    }
}

fn varying(mut c: Column) -> Column {
    c.only_if_varies = true;
    c
}

/// A table of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// File stem and JSON name, e.g. 'force_velocity'.
    pub name: String,
    /// Title for people.
    pub title: String,
    /// Lines that say what the columns mean.
    pub notes: Vec<String>,
    /// Columns.
    pub columns: Vec<Column>,
    /// Rows, one value per column.
    pub rows: Vec<Vec<Value>>,
    /// Last lines shown under a rule in text and Markdown (CSV and JSON
    /// carry them as a table of their own).
    pub footer: Vec<Vec<Value>>,
}

impl Table {
    /// The columns text and Markdown show: those that vary, or must be shown.
    pub fn shown_columns(&self) -> Vec<usize> {
        (0..self.columns.len())
            .filter(|&c| {
                !self.columns[c].only_if_varies || self.rows.iter().any(|r| r[c] != self.rows[0][c])
            })
            .collect()
    }

    /// The CSV header of column `c`: key and unit of the stored value.
    pub fn raw_header(&self, c: usize) -> String {
        let col = &self.columns[c];
        if col.raw_unit.is_empty() {
            col.key.clone()
        } else {
            format!("{} [{}]", col.key, col.raw_unit)
        }
    }
}

/// How text and Markdown print `v` in a column of kind `kind`.
pub fn display(kind: Kind, v: &Value) -> String {
    match v {
        Value::Missing => "—".to_string(),
        Value::Blank => String::new(),
        Value::Text(s) => s.clone(),
        Value::Int(i) => i.to_string(),
        Value::Real(x) => match kind {
            Kind::Force => scientific(*x, 4),
            Kind::Number => significant(*x, 4),
            Kind::Percent => format!("{:+.1}", x * 100.0),
            Kind::Share => format!("{:.1}", x * 100.0),
            Kind::Short => short(*x, 6),
            Kind::Millimetre => significant(x * 1000.0, 4),
            Kind::Exact | Kind::Text | Kind::Int => exact(*x),
        },
    }
}

/// The numerics columns (law, dt), shown only when a campaign sweeps them.
fn numerics_columns() -> Vec<Column> {
    vec![
        varying(col("law", "", "law", Kind::Text)),
        varying(col("dt", "s", "dt [s]", Kind::Exact)),
    ]
}

fn numerics_values(n: &Numerics) -> Vec<Value> {
    vec![Value::Text(n.law.clone()), Value::Real(n.dt)]
}

/// A table of one title line: the numerics, when the campaign has one set of them.
fn numerics_note(data: &ReportData) -> Option<String> {
    match data.campaign.numerics.as_slice() {
        [n] => Some(format!("{} contact law, dt = {} s", n.law, exact(n.dt))),
        _ => None,
    }
}

/// Job counts by state.
pub fn states(data: &ReportData) -> Table {
    Table {
        name: "jobs".into(),
        title: "Jobs by state".into(),
        notes: Vec::new(),
        columns: vec![
            col("state", "", "state", Kind::Text),
            col("jobs", "-", "jobs", Kind::Int),
        ],
        rows: data
            .states
            .iter()
            .map(|s| vec![Value::Text(s.state.to_string()), Value::Int(s.jobs)])
            .collect(),
        footer: Vec::new(),
    }
}

/// The force–velocity table: one row per V0 at the base coefficients.
pub fn force_velocity(data: &ReportData) -> Table {
    let mut columns = numerics_columns();
    columns.extend([
        col("v0", "mm/s", "V0 [mm/s]", Kind::Short),
        col("drag_mean", "N", "<F> [N]", Kind::Force),
        col("drag_sem", "N", "± SEM [N]", Kind::Force),
        col("pull_mean", "N", "pull [N]", Kind::Force),
        col("pull_sem", "N", "± SEM [N]", Kind::Force),
        col("drag_fluctuation", "N", "fluct. [N]", Kind::Force),
        col("z_mean", "-", "<Z> [-]", Kind::Number),
        col("rho_mean", "-", "<ρ> [-]", Kind::Number),
        col("nonrattlers_mean", "-", "non-rattlers [-]", Kind::Number),
        col("seeds", "-", "seeds", Kind::Int),
        col("seeds_planned", "-", "planned", Kind::Int),
    ]);
    let rows = data
        .force_velocity
        .iter()
        .map(|r| {
            let mut row = numerics_values(&r.numerics);
            row.push(Value::Real(r.v0_mm_s));
            match &r.stats {
                Some(s) => row.extend([
                    Value::Real(s.drag_mean),
                    Value::real(s.drag_sem),
                    Value::real(s.pull_mean),
                    Value::real(s.pull_sem),
                    Value::real(s.drag_fluctuation),
                    Value::real(s.z_mean),
                    Value::real(s.rho_mean),
                    Value::real(s.nonrattlers_mean),
                    Value::Int(s.seeds),
                ]),
                None => {
                    row.extend(std::iter::repeat_n(Value::Missing, 8));
                    row.push(Value::Int(0));
                }
            }
            row.push(Value::Int(r.planned_seeds));
            row
        })
        .collect();
    let footer = data
        .force_velocity_means
        .iter()
        .map(|m| {
            let mut row = numerics_values(&m.numerics);
            row.extend([
                Value::Text(format!("mean of {}", m.velocities)),
                Value::Real(m.drag_mean),
                Value::Blank,
                Value::real(m.pull_mean),
            ]);
            row.extend(std::iter::repeat_n(Value::Blank, 7));
            row
        })
        .collect();
    let mut notes = vec![
        "<F>: drag from the grains, mean in the ROI; pull: <F> + the intruder's plate friction; \
         mean ± standard error (SEM) over seeds"
            .to_string(),
        "fluct.: standard deviation in time of the drag, mean over seeds; <Z>, <ρ>, non-rattlers: \
         whole cell, mean over the ROI passage and over seeds"
            .to_string(),
        "last line: the mean of <F> (and of the pull) over the velocities".to_string(),
    ];
    if let Some(n) = numerics_note(data) {
        notes.insert(0, n);
    }
    Table {
        name: "force_velocity".into(),
        title: "Force–velocity table at the base coefficients".into(),
        notes,
        columns,
        rows,
        footer,
    }
}

/// The force–velocity table's last line as a table of its own (CSV, JSON).
pub fn force_velocity_mean(data: &ReportData) -> Table {
    let mut columns = numerics_columns();
    columns.extend([
        col("velocities", "-", "velocities", Kind::Int),
        col("drag_mean", "N", "mean <F> [N]", Kind::Force),
        col("pull_mean", "N", "mean pull [N]", Kind::Force),
    ]);
    Table {
        name: "force_velocity_mean".into(),
        title: "Mean of <F> over the velocities".into(),
        notes: Vec::new(),
        columns,
        rows: data
            .force_velocity_means
            .iter()
            .map(|m| {
                let mut row = numerics_values(&m.numerics);
                row.extend([
                    Value::Int(m.velocities),
                    Value::Real(m.drag_mean),
                    Value::real(m.pull_mean),
                ]);
                row
            })
            .collect(),
        footer: Vec::new(),
    }
}

/// The rule that marks an effect as smaller than the noise, in words.
pub fn noise_rule() -> String {
    format!(
        "within noise: |<F>_level − <F>_base| < {} √(SEM_level² + SEM_base²); \
         noise unknown: a point with one seed has no SEM",
        super::data::NOISE_FACTOR
    )
}

/// The one-at-a-time sensitivity map as a list: one row per coefficient, level and V0.
pub fn sensitivity(data: &ReportData) -> Table {
    let mut columns = vec![
        col("coefficient", "", "coefficient", Kind::Text),
        col("unit", "", "unit", Kind::Text),
        col("base_value", "coefficient unit", "base", Kind::Exact),
        col("level", "coefficient unit", "level", Kind::Exact),
    ];
    columns.extend(numerics_columns());
    columns.extend([
        col("v0", "mm/s", "V0 [mm/s]", Kind::Short),
        col("seeds", "-", "seeds", Kind::Int),
        col("drag_mean", "N", "<F> [N]", Kind::Force),
        col("drag_sem", "N", "± SEM [N]", Kind::Force),
        col("base_drag_mean", "N", "base <F> [N]", Kind::Force),
        col("base_drag_sem", "N", "± SEM [N]", Kind::Force),
        col("relative_change", "-", "ΔF/F [%]", Kind::Percent),
        col("relative_noise", "-", "noise [%]", Kind::Share),
        col("verdict", "", "verdict", Kind::Text),
    ]);
    let rows = data
        .effects
        .iter()
        .map(|e| {
            let mut row = vec![
                Value::Text(e.coefficient.clone()),
                Value::Text(coefficient_unit(&e.coefficient).to_string()),
                Value::real(e.base_value),
                Value::Real(e.level),
            ];
            row.extend(numerics_values(&e.numerics));
            row.extend([
                Value::Real(e.v0_mm_s),
                Value::Int(e.seeds),
                Value::Real(e.drag_mean),
                Value::real(e.drag_sem),
                Value::Real(e.base_drag_mean),
                Value::real(e.base_drag_sem),
                Value::Real(e.relative_change),
                Value::real(e.relative_noise),
                Value::Text(e.verdict.to_string()),
            ]);
            row
        })
        .collect();
    Table {
        name: "sensitivity".into(),
        title: "Sensitivity map (one at a time): change of <F> from the base run".into(),
        notes: vec![
            "ΔF/F = <F>_level / <F>_base − 1 at the same V0 and numerics".into(),
            format!(
                "noise = {} √(SEM_level² + SEM_base²) / <F>_base",
                super::data::NOISE_FACTOR
            ),
            noise_rule(),
        ],
        columns,
        rows,
        footer: Vec::new(),
    }
}

/// The base model and each model variant: ⟨F⟩, pull, std(F), ⟨Z⟩, ⟨ρ⟩, N
/// and the cost per job, each ± its standard error over seeds.
pub fn variants(data: &ReportData) -> Table {
    let mut columns = numerics_columns();
    columns.extend([
        col("v0", "mm/s", "V0 [mm/s]", Kind::Short),
        col("variant", "", "variant", Kind::Text),
        col("seeds", "-", "seeds", Kind::Int),
        col("drag_mean", "N", "<F> [N]", Kind::Force),
        col("drag_sem", "N", "± SEM [N]", Kind::Force),
        col("relative_change", "-", "ΔF/F [%]", Kind::Percent),
        col("verdict", "", "verdict", Kind::Text),
        col("pull_mean", "N", "pull [N]", Kind::Force),
        col("pull_sem", "N", "± SEM [N]", Kind::Force),
        col("drag_std", "N", "std(F) [N]", Kind::Force),
        col("drag_std_sem", "N", "± SEM [N]", Kind::Force),
        col("z_mean", "-", "<Z> [-]", Kind::Number),
        col("z_sem", "-", "± SEM [-]", Kind::Number),
        col("rho_mean", "-", "<ρ> [-]", Kind::Number),
        col("rho_sem", "-", "± SEM [-]", Kind::Number),
        col("nonrattlers_mean", "-", "N [-]", Kind::Number),
        col("nonrattlers_sem", "-", "± SEM [-]", Kind::Number),
        col("wall_seconds", "s", "cost [s/job]", Kind::Number),
        col("wall_seconds_sem", "s", "± SEM [s]", Kind::Number),
    ]);
    let rows = data
        .variants
        .iter()
        .map(|v| {
            let mut row = numerics_values(&v.numerics);
            row.extend([
                Value::Real(v.v0_mm_s),
                Value::Text(v.to_string()),
                Value::Int(v.seeds),
            ]);
            row.extend([Value::real(v.drag.mean), Value::real(v.drag.sem)]);
            row.push(Value::real(v.relative_change));
            row.push(match v.verdict {
                Some(verdict) => Value::Text(verdict.to_string()),
                None => Value::Blank,
            });
            for m in [
                &v.pull,
                &v.drag_std,
                &v.z,
                &v.rho,
                &v.nonrattlers,
                &v.wall_seconds,
            ] {
                row.extend([Value::real(m.mean), Value::real(m.sem)]);
            }
            row
        })
        .collect();
    let mut notes = vec![
        "each variant changes one model option from the default (docs/model.md, Variants)".into(),
        "<F>: drag from the grains, mean in the ROI; pull: <F> + the intruder's plate friction; \
         std(F): standard deviation in time of the drag; <Z>, <ρ>, N (non-rattlers): whole cell \
         over the ROI passage; each the mean over seeds ± its standard error (SEM)"
            .into(),
        "ΔF/F = <F>_variant / <F>_default − 1 at the same V0 and numerics".into(),
        noise_rule(),
        "cost: wall time of one job (mean over seeds ± SEM); the machine is shared, so it \
         moves by tens of percent from run to run"
            .into(),
    ];
    if let Some(n) = numerics_note(data) {
        notes.insert(0, n);
    }
    Table {
        name: "variants".into(),
        title: "Model variants against the default model".into(),
        notes,
        columns,
        rows,
        footer: Vec::new(),
    }
}

/// The coefficients ranked by the size of their effect (tornado order).
pub fn tornado(data: &ReportData) -> Table {
    let columns = vec![
        col("rank", "-", "rank", Kind::Int),
        col("coefficient", "", "coefficient", Kind::Text),
        col("unit", "", "unit", Kind::Text),
        col("base_value", "coefficient unit", "base", Kind::Exact),
        col("levels", "coefficient unit", "levels", Kind::Text),
        col("lowest_change", "-", "lowest ΔF/F [%]", Kind::Percent),
        col("highest_change", "-", "highest ΔF/F [%]", Kind::Percent),
        col("largest_change", "-", "largest |ΔF/F| [%]", Kind::Percent),
        col(
            "largest_at_level",
            "coefficient unit",
            "at level",
            Kind::Exact,
        ),
        col("largest_at_v0", "mm/s", "at V0 [mm/s]", Kind::Short),
        col("largest_verdict", "", "verdict", Kind::Text),
    ];
    let rows = data
        .tornado
        .iter()
        .map(|t| {
            let levels: Vec<String> = t.levels.iter().map(|l| exact(*l)).collect();
            vec![
                Value::Int(t.rank as i64),
                Value::Text(t.coefficient.clone()),
                Value::Text(coefficient_unit(&t.coefficient).to_string()),
                Value::real(t.base_value),
                Value::Text(levels.join(" ")),
                Value::Real(t.lowest),
                Value::Real(t.highest),
                Value::Real(t.largest.relative_change),
                Value::Real(t.largest.level),
                Value::Real(t.largest.v0_mm_s),
                Value::Text(t.largest.verdict.to_string()),
            ]
        })
        .collect();
    Table {
        name: "tornado".into(),
        title: "Ranking of the coefficients by the size of their effect (tornado order)".into(),
        notes: vec![
            "ranked by the largest |ΔF/F| over the coefficient's levels and velocities; \
             lowest and highest ΔF/F over the same"
                .into(),
        ],
        columns,
        rows,
        footer: Vec::new(),
    }
}

/// The grid sweep: ⟨F⟩ at every grid point.
pub fn grid(data: &ReportData) -> Table {
    let mut columns = numerics_columns();
    columns.push(col("v0", "mm/s", "V0 [mm/s]", Kind::Short));
    for axis in &data.grid_axes {
        let unit = coefficient_unit(axis);
        columns.push(col(axis, unit, &format!("{axis} [{unit}]"), Kind::Exact));
    }
    columns.extend([
        col("seeds", "-", "seeds", Kind::Int),
        col("drag_mean", "N", "<F> [N]", Kind::Force),
        col("drag_sem", "N", "± SEM [N]", Kind::Force),
        col("pull_mean", "N", "pull [N]", Kind::Force),
    ]);
    let rows = data
        .grid
        .iter()
        .map(|g| {
            let mut row = numerics_values(&g.numerics);
            row.push(Value::Real(g.v0_mm_s));
            for axis in &data.grid_axes {
                row.push(Value::real(g.value(axis)));
            }
            row.extend([
                Value::Int(g.stats.seeds),
                Value::Real(g.stats.drag_mean),
                Value::real(g.stats.drag_sem),
                Value::real(g.stats.pull_mean),
            ]);
            row
        })
        .collect();
    Table {
        name: "grid".into(),
        title: format!(
            "Grid sweep over {}: <F> at every point",
            data.grid_axes.join(" × ")
        ),
        notes: Vec::new(),
        columns,
        rows,
        footer: Vec::new(),
    }
}

/// What is not (yet) in the tables, in words; empty when everything is done.
pub fn progress_lines(data: &ReportData) -> String {
    let mut out = String::new();
    let done = data
        .states
        .iter()
        .find(|s| s.state == JobState::Done)
        .map(|s| s.jobs)
        .unwrap_or(0);
    if done == 0 {
        out.push_str("No job of this campaign has finished yet: the tables below are empty.\n");
    }
    if !data.missing.is_empty() {
        out.push_str(
            "The campaign is not complete: the tables show the finished seeds only; \
             the missing ones are listed at the end.\n",
        );
    }
    if !data.without_roi.is_empty() {
        let jobs: Vec<String> = data
            .without_roi
            .iter()
            .map(|j| {
                format!(
                    "{} (V0 = {} mm/s, seed {})",
                    j.id,
                    short(j.v0 * 1e3, 6),
                    j.seed
                )
            })
            .collect();
        out.push_str(&format!(
            "Finished without drag statistics (the intruder never entered the ROI; a longer travel fixes it): {}\n",
            jobs.join(", ")
        ));
    }
    out
}

/// The points of the campaign with seeds not finished.
pub fn missing(data: &ReportData) -> Table {
    let mut columns = vec![col("point", "", "point", Kind::Text)];
    columns.extend(numerics_columns());
    columns.extend([
        col("v0", "mm/s", "V0 [mm/s]", Kind::Short),
        col("planned", "-", "seeds", Kind::Int),
        col("done", "-", "done", Kind::Int),
        col("not_done", "", "not done", Kind::Text),
    ]);
    Table {
        name: "missing".into(),
        title: "Missing: points whose seeds are not all done".into(),
        notes: Vec::new(),
        columns,
        rows: data
            .missing
            .iter()
            .map(|m| {
                let mut row = vec![Value::Text(m.point.clone())];
                row.extend(numerics_values(&m.numerics));
                row.extend([
                    Value::Real(m.v0 * 1000.0),
                    Value::Int(m.planned),
                    Value::Int(m.done),
                    Value::Text(m.not_done.clone()),
                ]);
                row
            })
            .collect(),
        footer: Vec::new(),
    }
}

/// Failed and unstable jobs.
pub fn failures(data: &ReportData) -> Table {
    Table {
        name: "failures".into(),
        title: "Failed and unstable jobs (`grainsweep run SPEC --retry-failed` runs them again)"
            .into(),
        notes: Vec::new(),
        columns: vec![
            col("job", "", "job", Kind::Text),
            col("point", "", "point", Kind::Text),
            col("v0", "mm/s", "V0 [mm/s]", Kind::Short),
            col("seed", "-", "seed", Kind::Int),
            col("state", "", "state", Kind::Text),
            col("error", "", "error", Kind::Text),
        ],
        rows: data
            .failures
            .iter()
            .map(|f| {
                vec![
                    Value::Text(f.id.clone()),
                    Value::Text(f.point.clone()),
                    Value::Real(f.v0 * 1000.0),
                    Value::Int(f.seed),
                    Value::Text(f.state.to_string()),
                    Value::Text(f.error.clone()),
                ]
            })
            .collect(),
        footer: Vec::new(),
    }
}

/// The file stem of a job's time series.
pub fn series_name(s: &Series) -> String {
    format!("series_{}", s.job_id)
}

/// The title of a job's time series.
pub fn series_title(s: &Series) -> String {
    format!(
        "Time series of job {} ({}, V0 = {} mm/s, seed {})",
        s.job_id,
        s.point,
        short(s.v0 * 1000.0, 6),
        s.seed
    )
}

/// A job's stored time series, every sample.
pub fn series(s: &Series) -> Table {
    let mut notes = vec![format!(
        "{} contact law, dt = {} s; Z, ρ, N: whole cell",
        s.numerics.law,
        exact(s.numerics.dt)
    )];
    if let Some(h) = s.roi_half_width {
        notes.push(format!(
            "ROI: intruder centre within |x| ≤ {} mm",
            short(h * 1000.0, 6)
        ));
    }
    Table {
        name: series_name(s),
        title: series_title(s),
        notes,
        columns: vec![
            col("time", "s", "t [s]", Kind::Number),
            col("intruder_x", "m", "x [mm]", Kind::Millimetre),
            col("drag", "N", "F [N]", Kind::Force),
            col("z", "-", "Z [-]", Kind::Number),
            col("rho", "-", "ρ [-]", Kind::Number),
            col("nonrattlers", "-", "N [-]", Kind::Int),
            col("rattlers", "-", "rattlers [-]", Kind::Int),
            col("in_roi", "", "in ROI", Kind::Text),
        ],
        rows: s
            .samples
            .iter()
            .map(|p| {
                vec![
                    Value::Real(p.time),
                    Value::Real(p.intruder_x),
                    Value::Real(p.drag),
                    Value::Real(p.z),
                    Value::Real(p.rho),
                    Value::Int(p.nonrattlers),
                    Value::Int(p.rattlers),
                    match s.in_roi(p.intruder_x) {
                        Some(true) => Value::Text("yes".into()),
                        Some(false) => Value::Text("no".into()),
                        None => Value::Missing,
                    },
                ]
            })
            .collect(),
        footer: Vec::new(),
    }
}

/// Every table of the report that has rows, in report order (the series last).
pub fn all(data: &ReportData) -> Vec<Table> {
    let mut out = vec![
        states(data),
        force_velocity(data),
        force_velocity_mean(data),
    ];
    if !data.effects.is_empty() {
        out.push(sensitivity(data));
        out.push(tornado(data));
    }
    if !data.grid.is_empty() {
        out.push(grid(data));
    }
    if !data.variants.is_empty() {
        out.push(variants(data));
    }
    if data.accuracy.is_some() {
        out.push(accuracy(data));
    }
    if !data.stability.is_empty() {
        out.push(stability(data));
    }
    if !data.missing.is_empty() {
        out.push(missing(data));
    }
    if !data.failures.is_empty() {
        out.push(failures(data));
    }
    out.extend(data.series.iter().map(series));
    out
}

/// The stored stability map: the largest stable Δt found by bisection next
/// to the estimates, per law, e, μ and stiffness scaling.
pub fn stability(data: &ReportData) -> Table {
    let columns = vec![
        col("law", "", "law", Kind::Text),
        col("e", "-", "e", Kind::Short),
        col("mu", "-", "μ", Kind::Short),
        varying(col("stiffness_scale", "-", "E x", Kind::Short)),
        col("dt_pair", "s", "pair [s]", Kind::Number),
        col("dt_network", "s", "network [s]", Kind::Number),
        col("dt_network_bound", "s", "bound [s]", Kind::Number),
        col("dt_network_in_run", "s", "in run [s]", Kind::Number),
        col("dt_stable", "s", "stable [s]", Kind::Number),
        col("dt_unstable", "s", "unstable [s]", Kind::Number),
        col(
            "measured_over_estimate",
            "-",
            "stable/network",
            Kind::Number,
        ),
        col("failure", "", "failure", Kind::Text),
        col("trials", "-", "trials", Kind::Int),
    ];
    let rows = data
        .stability
        .iter()
        .map(|p| {
            vec![
                Value::Text(p.law.name().to_string()),
                Value::Real(p.e),
                Value::Real(p.mu),
                Value::Real(p.stiffness_scale),
                Value::Real(p.dt_pair),
                Value::Real(p.dt_network),
                Value::Real(p.dt_network_bound),
                Value::Real(p.dt_network_in_run),
                Value::Real(p.dt_stable),
                Value::real(p.dt_unstable.is_finite().then_some(p.dt_unstable)),
                Value::Real(p.measured_over_estimate),
                Value::Text(p.failure.map_or("", |f| f.as_str()).to_string()),
                Value::Int(i64::from(p.trials)),
            ]
        })
        .collect();
    Table {
        name: "stability".into(),
        title: "Stability map".into(),
        notes: vec![crate::stability_map::DESCRIPTION.trim().to_string()],
        columns,
        rows,
        footer: Vec::new(),
    }
}

/// The speed–accuracy study: the reference, then every alternative with its
/// cost and its errors against the reference.
pub fn accuracy(data: &ReportData) -> Table {
    use crate::accuracy::RelativeError;
    let mut columns = vec![
        col("alternative", "", "alternative", Kind::Text),
        col("kind", "", "kind", Kind::Text),
        col("law", "", "law", Kind::Text),
        col("dt", "s", "dt [s]", Kind::Exact),
        col("dt_over_network", "-", "dt/dt_net", Kind::Number),
        varying(col("stiffness_scale", "-", "E x", Kind::Short)),
        varying(col("inertia_scale", "-", "m x", Kind::Short)),
        varying(col("sleep_spin", "rad/s", "sleep ω [rad/s]", Kind::Exact)),
        varying(col("wake_force", "N", "wake F [N]", Kind::Exact)),
        varying(col("scene", "", "cell", Kind::Text)),
        col("seeds", "-", "seeds", Kind::Int),
        col("unstable_seeds", "-", "unstable", Kind::Int),
        col("wall_seconds_per_mm", "s/mm", "cost [s/mm]", Kind::Number),
        col("particle_steps", "-", "particle-steps", Kind::Number),
        col("particle_steps_per_mm", "1/mm", "p-steps/mm", Kind::Number),
        col("drag_mean", "N", "<F> [N]", Kind::Force),
    ];
    for (key, label) in [
        ("drag", "<F>"),
        ("drag_std", "std(F)"),
        ("z", "<Z>"),
        ("rho", "<ρ>"),
        ("n", "N"),
    ] {
        columns.push(col(
            &format!("{key}_error"),
            "-",
            &format!("Δ{label} [%]"),
            Kind::Percent,
        ));
        columns.push(col(&format!("{key}_noise"), "-", "± [%]", Kind::Share));
    }
    columns.push(col("drag_verdict", "", "<F> verdict", Kind::Text));
    columns.push(col("pareto", "", "Pareto", Kind::Text));
    let Some(study) = &data.accuracy else {
        return Table {
            name: "accuracy".into(),
            title: "Speed against accuracy".into(),
            notes: Vec::new(),
            columns,
            rows: Vec::new(),
            footer: Vec::new(),
        };
    };
    let numerics = |n: &crate::engine::scene::Numerics, dt_over: Option<f64>| {
        vec![
            Value::Text(n.law.name().to_string()),
            Value::Real(n.dt),
            Value::real(dt_over),
            Value::Real(n.stiffness_scale),
            Value::Real(n.inertia_scale),
            Value::Real(n.sleep.spin),
            Value::Real(n.sleep.wake_force),
        ]
    };
    let errors = |e: [Option<RelativeError>; 5]| -> Vec<Value> {
        e.iter()
            .flat_map(|x| {
                [
                    Value::real(x.map(|x| x.relative)),
                    Value::real(x.and_then(|x| x.noise)),
                ]
            })
            .collect()
    };
    let r = &study.reference;
    let mut rows = Vec::new();
    let mut row = vec![
        Value::Text("reference".into()),
        Value::Text("reference".into()),
    ];
    row.extend(numerics(
        &r.numerics,
        r.dt_network.map(|d| r.numerics.dt / d),
    ));
    row.extend([
        Value::Text(study.scene.clone()),
        Value::Int(r.seeds as i64),
        Value::Int(0),
        Value::real(r.cost.map(|c| c.wall_seconds_per_mm)),
        Value::real(r.cost.map(|c| c.particle_steps)),
        Value::real(r.cost.map(|c| c.particle_steps_per_mm)),
        Value::real(r.drag.map(|d| d.mean)),
    ]);
    // The reference's own seed noise in the error columns: what an error
    // must exceed to be seen.
    let own = |m: Option<crate::accuracy::MeanSem>| {
        [
            Value::Blank,
            Value::real(m.and_then(|m| Some(m.sem? / m.mean.abs()))),
        ]
    };
    for m in [r.drag, r.drag_std, r.z, r.rho, r.n] {
        row.extend(own(m));
    }
    row.extend([Value::Blank, Value::Blank]);
    rows.push(row);
    for p in &study.points {
        let mut row = vec![Value::Text(p.name.clone()), Value::Text(p.kind.to_string())];
        row.extend(numerics(&p.numerics, p.dt_over_network));
        row.extend([
            Value::Text(p.scene.clone()),
            Value::Int(p.seeds as i64),
            Value::Int(p.unstable_seeds as i64),
            Value::real(p.cost.map(|c| c.wall_seconds_per_mm)),
            Value::real(p.cost.map(|c| c.particle_steps)),
            Value::real(p.cost.map(|c| c.particle_steps_per_mm)),
            Value::real(p.errors.drag.map(|d| d.value)),
        ]);
        let e = &p.errors;
        row.extend(errors([e.drag, e.drag_std, e.z, e.rho, e.n]));
        row.push(match p.errors.drag.and_then(|d| d.within_noise()) {
            Some(true) => Value::Text("within noise".into()),
            Some(false) => Value::Text("differs".into()),
            None if p.unstable_seeds > 0 => Value::Text("unstable".into()),
            None => Value::Text("noise unknown".into()),
        });
        row.push(Value::Text(if p.pareto { "yes" } else { "" }.into()));
        rows.push(row);
    }
    let notes = vec![
        format!(
            "scene {}, {} grains, V0 = {} mm/s, {} mm of travel; model: static_friction = {} (docs/model.md)",
            study.scene,
            study.grains,
            short(study.v0 * 1e3, 6),
            short(study.travel * 1e3, 6),
            study.reading()
        ),
        "the reference is the campaign's base (the study's numerics); its error columns hold its own \
         seed noise, SEM / mean"
            .into(),
        "ΔX = (X_alternative − X_reference) / X_reference, each X the mean over seeds; ± its standard \
         error, from the per-seed differences on the same packings (the cell alternatives run other \
         packings: from both SEMs); within noise: |Δ<F>| < 2 ±"
            .into(),
        "cost: particle-steps integrated per job and per mm of travel (grains × steps × awake \
         fraction; the chart, the Pareto front and auto compare this one, which does not depend on \
         the machine) and wall seconds per mm (mean over seeds; on a shared machine it moves by \
         whole factors with the load); dt/dt_net: dt over the contact network's smallest critical \
         step in the run"
            .into(),
        "<Z>, <ρ>, N: whole cell over the run; N is not compared across cells".into(),
        "Pareto: no other point (nor the reference, error 0) is both cheaper and closer".into(),
    ];
    Table {
        name: "accuracy".into(),
        title: "Speed against accuracy".into(),
        notes,
        columns,
        rows,
        footer: Vec::new(),
    }
}

/// The mark of an effect in the compact heat map: its sign repeated by size
/// (one below 5 %, two below 20 %, three from 20 %), '~' within noise.
pub fn heat_mark(relative_change: f64, verdict: Verdict) -> String {
    if verdict == Verdict::WithinNoise {
        return "~".to_string();
    }
    let size = relative_change.abs();
    let n = if size < 0.05 {
        1
    } else if size < 0.20 {
        2
    } else {
        3
    };
    let sign = if relative_change < 0.0 { "-" } else { "+" };
    let mut mark = sign.repeat(n);
    if verdict == Verdict::NoiseUnknown {
        mark.push('?');
    }
    mark
}

/// The legend of [`heat_mark`].
pub fn heat_legend() -> String {
    "+/-: sign of ΔF/F, one mark below 5 %, two below 20 %, three from 20 %; \
     ~: within noise; ?: noise unknown (one seed)"
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(significant(1.23456, 4), "1.235");
        assert_eq!(significant(0.0525, 4), "0.05250");
        assert_eq!(significant(2.5e-5, 4), "2.500e-5");
        assert_eq!(significant(123456.0, 4), "1.235e5");
        assert_eq!(significant(-90.5, 4), "-90.50");
        assert_eq!(scientific(0.1, 4), "1.000e-1");
        assert_eq!(short(0.1 + 0.2, 6), "0.3");
        assert_eq!(short(40.0, 6), "40");
        assert_eq!(exact(3.2e-6), "3.2e-6");
        assert_eq!(exact(0.1), "0.1");
        assert_eq!(exact(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(display(Kind::Percent, &Value::Real(-0.0381)), "-3.8");
        assert_eq!(display(Kind::Share, &Value::Real(0.1026)), "10.3");
        assert_eq!(display(Kind::Millimetre, &Value::Real(-0.0005)), "-0.5000");
        assert_eq!(display(Kind::Force, &Value::Missing), "—");
    }

    #[test]
    fn heat_marks_grow_with_the_effect() {
        assert_eq!(heat_mark(0.01, Verdict::Effect), "+");
        assert_eq!(heat_mark(-0.12, Verdict::Effect), "--");
        assert_eq!(heat_mark(0.26, Verdict::Effect), "+++");
        assert_eq!(heat_mark(0.26, Verdict::WithinNoise), "~");
        assert_eq!(heat_mark(-0.04, Verdict::NoiseUnknown), "-?");
    }
}
