//! Reports of a campaign from the store alone (never re-simulating): the
//! force–velocity table, the one-at-a-time sensitivity map with its tornado
//! ranking, the grid map, and time series of chosen jobs.
//!
//! [`load`] reads the views into [`ReportData`]; [`tables`] turns it into
//! format-neutral tables; one exporter per format writes them: [`text`]
//! (terminal), [`markdown`], [`csv`], [`json`], and [`plots`] (SVG).
//!
//! Text and Markdown print numbers with a fixed number of significant
//! digits (forces with four, scientific); CSV and JSON carry the values of
//! the views exactly.

pub mod csv;
pub mod json;
pub mod load;
pub mod markdown;
pub mod plots;
pub mod tables;
pub mod text;

pub use load::{ReportData, SeriesAxis, SeriesChoice};

use crate::store::Store;
use rusqlite::Connection;
use std::path::{Path, PathBuf};

/// What `report` prints on stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Aligned tables and the compact heat map (default).
    Text,
    /// The Markdown report, without figures.
    Markdown,
    /// Every table as CSV, one after the other.
    Csv,
    /// One JSON document with every table.
    Json,
}

/// Errors of a report. [`ReportError::is_usage`] tells those the user can
/// fix with other flags.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The database cannot be read: missing, empty, foreign, newer or older.
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    /// The database holds no campaign.
    #[error(
        "--db: {0} is empty: it holds no campaign yet; `grainsweep run SPEC --db {0}` runs one"
    )]
    NoCampaigns(String),
    /// No campaign of that name.
    #[error("--campaign: no campaign '{name}' in {db} (it has: {})", .available.join(", "))]
    UnknownCampaign {
        /// The name asked for.
        name: String,
        /// The database.
        db: String,
        /// The campaigns it holds.
        available: Vec<String>,
    },
    /// No job of that id in the campaign.
    #[error("--job: no job '{id}' in campaign '{campaign}'; `grainsweep status --campaign {campaign}` lists the unfinished ones, the report's CSV files list the finished ones")]
    UnknownJob {
        /// The id asked for.
        id: String,
        /// The campaign.
        campaign: String,
    },
    /// The job has no stored series yet.
    #[error("--job: job '{id}' is {state}: only a finished (done) job has a time series")]
    JobNotDone {
        /// The id.
        id: String,
        /// Its state.
        state: String,
    },
    /// No finished base job at that speed.
    #[error("--v0-mm-s: campaign '{campaign}' has no finished base job at {v0_mm_s} mm/s (finished base jobs at: {})", if .available.is_empty() { "none yet".to_string() } else { format!("{} mm/s", .available.join(", ")) })]
    NoBaseJobAt {
        /// The speed asked for [mm/s], as printed.
        v0_mm_s: String,
        /// The campaign.
        campaign: String,
        /// Speeds with a finished base job [mm/s].
        available: Vec<String>,
    },
    /// SQLite failed.
    #[error("database: {0}")]
    Sqlite(#[from] rusqlite::Error),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
    /// A file could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

impl ReportError {
    /// Whether other flags (or another database) fix it: exit code 2.
    pub fn is_usage(&self) -> bool {
        match self {
            ReportError::Store(e) => e.is_usage(),
            ReportError::Sqlite(_) | ReportError::Plot(_) | ReportError::Write { .. } => false,
            _ => true,
        }
    }
}

/// Open the database read-only (a report never writes, and never creates a
/// file) and check that it is a grainsweep database of the current schema.
pub fn open(path: &Path) -> Result<Connection, ReportError> {
    let store = Store::open_read_only(path)?;
    store.require_current(path)?;
    Ok(store.into_connection())
}

/// Read the report of `campaign` (the most recently updated one if None)
/// from the database at `db`.
pub fn generate(
    db: &Path,
    campaign: Option<&str>,
    series: &SeriesChoice,
) -> Result<ReportData, ReportError> {
    let conn = open(db)?;
    let label = db.display().to_string();
    let db_name = db
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| label.clone());
    // One read transaction: a run that commits meanwhile is seen before or after, whole.
    conn.execute_batch("BEGIN")?;
    let (id, name) = load::choose_campaign(&conn, &label, campaign)?;
    let data = load::load(&conn, &db_name, id, &name, series)?;
    conn.execute_batch("COMMIT")?;
    Ok(data)
}

/// The report in one format, as printed on stdout.
pub fn render(data: &ReportData, format: Format) -> String {
    match format {
        Format::Text => text::render(data),
        Format::Markdown => markdown::render(data, &[], &[]),
        Format::Csv => csv::tables(&tables::all(data)),
        Format::Json => json::to_text(&json::report(data, &tables::all(data))),
    }
}

fn write(path: PathBuf, contents: &str) -> Result<PathBuf, ReportError> {
    std::fs::write(&path, contents).map_err(|source| ReportError::Write {
        path: path.display().to_string(),
        source,
    })?;
    Ok(path)
}

/// Write the report to `dir`: report.md with its SVG plots, every table as
/// CSV and JSON, and report.json; returns the files written.
pub fn write_dir(data: &ReportData, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        path: dir.display().to_string(),
        source,
    })?;
    let ts = tables::all(data);
    let plots = plots::all(data)?;
    let mut written = Vec::new();
    for t in &ts {
        written.push(write(dir.join(format!("{}.csv", t.name)), &csv::table(t))?);
        written.push(write(
            dir.join(format!("{}.json", t.name)),
            &json::to_text(&json::table(t)),
        )?);
    }
    for p in &plots {
        written.push(write(dir.join(&p.file), &p.svg)?);
    }
    if let Some(study) = &data.accuracy {
        // The study as `numerics: "auto"` reads it (docs/model.md).
        written.push(write(
            dir.join("study.json"),
            &(serde_json::to_string_pretty(study).expect("a study serialises") + "\n"),
        )?);
    }
    written.push(write(
        dir.join("report.json"),
        &json::to_text(&json::report(data, &ts)),
    )?);
    let names: Vec<String> = ts.iter().map(|t| t.name.clone()).collect();
    written.push(write(
        dir.join("report.md"),
        &markdown::render(data, &plots, &names),
    )?);
    Ok(written)
}
