//! The errors of a report, and which of them the user fixes with other flags.

use plotters::drawing::DrawingAreaErrorKind;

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
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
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
            ReportError::Plot(_) | ReportError::Write { .. } => false,
            _ => true,
        }
    }
}

/// A drawing failed.
#[derive(Debug, Clone, thiserror::Error)]
#[error("plot: {0}")]
pub struct PlotError(pub String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> PlotError {
        PlotError(e.to_string())
    }
}
