//! `grainsweep report`: a campaign's report from the database, printed or written to files.

use super::common::{check_db_directory, UsageError};
use crate::cli::{ReportArgs, ReportFormat, SeriesX};
use crate::report::{self, ReportError, SeriesChoice};
use anyhow::Result;

/// A report error as the CLI reports it: usage errors exit with 2.
fn report_error(e: ReportError) -> anyhow::Error {
    if e.is_usage() {
        UsageError(e.to_string()).into()
    } else {
        e.into()
    }
}

/// The one table `report --format csv --table NAME` prints.
fn csv_table(data: &report::ReportData, name: Option<&str>) -> Result<String> {
    let tables = report::tables::all(data);
    let names: Vec<&str> = tables.iter().map(|t| t.name.as_str()).collect();
    let Some(name) = name else {
        return Err(UsageError(format!(
            "--format csv: a CSV file holds one table; choose it with --table NAME (this report has: {}), or write them all with --out DIR",
            names.join(", ")
        ))
        .into());
    };
    match tables.iter().find(|t| t.name == name) {
        Some(t) => Ok(report::csv::table(t)),
        None => Err(UsageError(format!(
            "--table: no table '{name}' in this report (it has: {})",
            names.join(", ")
        ))
        .into()),
    }
}

pub(super) fn run(args: ReportArgs) -> Result<()> {
    check_db_directory(&args.db)?;
    let series = match (&args.job, args.v0_mm_s) {
        (Some(id), _) => SeriesChoice::Job(id.clone()),
        (None, Some(v)) => SeriesChoice::BaseAt(v * 1e-3),
        (None, None) => SeriesChoice::BaseAtEveryVelocity,
    };
    let mut data =
        report::generate(&args.db, args.campaign.as_deref(), &series).map_err(report_error)?;
    data.series_axis = match args.series_x {
        SeriesX::Time => report::SeriesAxis::Time,
        SeriesX::Position => report::SeriesAxis::Position,
    };
    if args.table.is_some() && args.format != ReportFormat::Csv {
        return Err(UsageError("--table: only with --format csv".into()).into());
    }
    match args.format {
        ReportFormat::Text => print!("{}", report::render(&data, report::Format::Text)),
        ReportFormat::Markdown => print!("{}", report::render(&data, report::Format::Markdown)),
        ReportFormat::Json => print!("{}", report::render(&data, report::Format::Json)),
        ReportFormat::Csv => print!("{}", csv_table(&data, args.table.as_deref())?),
    }
    if let Some(dir) = &args.out {
        let files = report::write_dir(&data, dir).map_err(report_error)?;
        eprintln!(
            "wrote {} files to {}: open {}",
            files.len(),
            dir.display(),
            dir.join("report.md").display()
        );
    }
    Ok(())
}
