//! `grainsweep reset-failed`: failed and unstable jobs back to pending.

use super::common::{known_campaign, open_existing};
use crate::cli::ResetFailedArgs;
use anyhow::Result;

pub(super) fn run(args: ResetFailedArgs) -> Result<()> {
    let mut store = open_existing(&args.db)?;
    let ids = match &args.campaign {
        Some(name) => vec![known_campaign(&store, &args.db, name)?],
        None => store.campaign_ids()?,
    };
    let mut n = 0;
    for id in ids {
        n += store.retry_failed(id)?;
    }
    println!(
        "{n} job(s) put back to pending: the next `grainsweep run` of their campaign runs them (from their last checkpoint, if any)"
    );
    Ok(())
}
