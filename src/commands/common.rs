//! What the subcommands share: the errors that choose the exit code, and
//! the checks and opens of a --db.

use crate::store::Store;
use anyhow::Result;
use std::path::PathBuf;

/// A problem with what the user asked for (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// A run stopped by a signal (exit code 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// A campaign run in which jobs ended unstable (exit code 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UnstableJobs(pub String);

/// Jobs of a run that failed for another reason (exit code 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct FailedJobs(pub String);

/// Refuse a --db whose directory does not exist, with one message naming it.
pub(super) fn check_db_directory(db: &std::path::Path) -> Result<()> {
    match crate::store::missing_directory(db) {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

/// Where packings are cached when no directory is given.
pub fn default_cache_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(dir).join("grainsweep");
    }
    if let Some(home) = std::env::var_os("HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(home).join(".cache").join("grainsweep");
    }
    PathBuf::from(".grainsweep-cache")
}

/// An existing grainsweep database for a command that writes (it is
/// migrated, but never created: these commands change what is there).
pub(super) fn open_existing(db: &std::path::Path) -> Result<Store> {
    // The read-only open refuses missing, empty, foreign and newer files.
    drop(Store::open_read_only(db)?);
    Ok(Store::open(db)?)
}

/// The campaign `name` of the store, or a usage error listing the others.
pub(super) fn known_campaign(store: &Store, db: &std::path::Path, name: &str) -> Result<i64> {
    match store.campaign_id(name)? {
        Some(id) => Ok(id),
        None => {
            let names = store.campaign_names()?;
            Err(UsageError(format!(
                "no campaign '{name}' in {} (it has: {})",
                db.display(),
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ))
            .into())
        }
    }
}

/// The usage error of crowding limits (`--wake-all-above`, `--sleep-below`)
/// under which grains that fall asleep would be woken again at once.
pub(super) fn check_crowding_limits(
    wake_all_above: f64,
    sleep_below: f64,
) -> Result<(), UsageError> {
    if sleep_below > wake_all_above {
        return Err(UsageError(format!(
            "--sleep-below {sleep_below} is above --wake-all-above {wake_all_above}: grains that fall asleep would be woken again at once"
        )));
    }
    Ok(())
}
