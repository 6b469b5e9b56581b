//! Reports of a campaign from the store alone (never re-simulating): the
//! force–velocity table, the one-at-a-time sensitivity map with its tornado
//! ranking, the grid map, and time series of chosen jobs.
//!
//! The store reads the views into typed rows ([`crate::store::views`]);
//! [`data`] turns them into [`ReportData`] (pure functions, no SQL);
//! [`tables`] turns that into format-neutral tables and [`layout`] into the
//! heat map and grid maps; one exporter per format writes them: [`text`]
//! (terminal), [`markdown`], [`csv`], [`json`], and [`plots`] (SVG).
//!
//! Text and Markdown print numbers with a fixed number of significant
//! digits (forces with four, scientific); CSV and JSON carry the values of
//! the views exactly.

pub mod csv;
pub mod data;
mod error;
pub use error::PlotError;
pub mod json;
pub mod layout;
pub mod markdown;
pub mod numbers;
pub mod plots;
pub mod tables;
pub mod text;

pub use data::{ReportData, SeriesAxis, SeriesChoice};
pub use error::ReportError;

use crate::store::Store;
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

/// Read the report of `campaign` (the most recently updated one if None)
/// from the database at `db`, opened read-only (a report never writes, and
/// never creates a file); the database must have the current schema.
pub fn generate(
    db: &Path,
    campaign: Option<&str>,
    series: &SeriesChoice,
) -> Result<ReportData, ReportError> {
    let store = Store::open_read_only(db)?;
    store.require_current(db)?;
    let label = db.display().to_string();
    let db_name = db
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| label.clone());
    store.read(|s| {
        let chosen = data::choose_campaign(&s.campaigns_by_update()?, &label, campaign)?;
        let rows = s.campaign_rows(&chosen)?;
        let job_state = match series {
            SeriesChoice::Job(id) => s.campaign_job_state(&chosen, id)?,
            _ => None,
        };
        let mut picked = Vec::new();
        for id in data::series_jobs(&chosen.name, &rows.done_base, series, job_state)? {
            picked.push(data::series(s.job_series(&chosen, &id)?));
        }
        let asked = !matches!(series, SeriesChoice::BaseAtEveryVelocity);
        Ok(data::assemble(&db_name, &chosen, rows, picked, asked))
    })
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
