//! `grainsweep merge`: shard databases merged into one.

use crate::cli::MergeArgs;
use anyhow::Result;

pub(super) fn run(args: MergeArgs) -> Result<()> {
    let report = crate::store::merge::merge(&args.out, &args.shards)?;
    eprintln!(
        "merged {} shard(s) into {}: {} new campaign(s), {} job(s) new or advanced, {} result(s), {} sample(s), {} checkpoint(s) of unfinished jobs",
        report.shards,
        args.out.display(),
        report.campaigns,
        report.jobs,
        report.results,
        report.samples,
        report.checkpoints
    );
    super::status::status_one(super::status::StatusOne {
        db: args.out,
        campaign: None,
    })
}
