//! `grainsweep forget`: a campaign removed from the database (its jobs and results stay).

use super::common::{known_campaign, open_existing};
use crate::cli::ForgetArgs;
use anyhow::Result;

pub(super) fn run(args: ForgetArgs) -> Result<()> {
    let mut store = open_existing(&args.db)?;
    let id = known_campaign(&store, &args.db, &args.campaign)?;
    let orphans = store.forget_campaign(id)?;
    println!(
        "campaign '{}' forgotten; its jobs and results stay in {} ({orphans} now in no campaign; a spec that asks for them again reuses them)",
        args.campaign,
        args.db.display()
    );
    Ok(())
}
