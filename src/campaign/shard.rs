//! Shards: a deterministic partition of a campaign's jobs into N parts of
//! about equal cost, one per task of a SLURM job array, each task writing
//! its own database.
//!
//! The cost of a job is the estimate `check` prints: grains × steps
//! (particle-steps). Jobs are dealt longest first (cost descending, then
//! id) to the shard with the least cost so far, the lowest index on a tie
//! (longest-processing-time greedy): the partition depends on the spec
//! alone, and the largest shard costs at most 4/3 of the optimum.

use super::expand::Job;
use std::fmt;
use std::str::FromStr;

/// One shard of N: `index` in 0..count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which shard, from 0.
    pub index: usize,
    /// How many shards.
    pub count: usize,
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// `I/N`, e.g. `0/4` (the form `$SLURM_ARRAY_TASK_ID/N` gives).
    fn from_str(s: &str) -> Result<Shard, String> {
        let Some((i, n)) = s.split_once('/') else {
            return Err(format!(
                "'{s}' is not I/N (shard I of N, counted from 0, e.g. 0/4)"
            ));
        };
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("'{i}' in '{s}' is not a shard index (0, 1, ...)"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("'{n}' in '{s}' is not a number of shards (1 or more)"))?;
        if count == 0 {
            return Err(format!(
                "'{s}': 0 shards cannot hold any job; N must be 1 or more"
            ));
        }
        if index >= count {
            return Err(format!(
                "'{s}': shards are counted from 0, so I must be below N = {count} (0..={})",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }
}

/// The cost estimate of a job [particle-steps].
pub fn job_cost(job: &Job) -> u64 {
    job.config.scene.grain_count() as u64 * job.config.step_count()
}

/// The shard of every job (in the order given), for `count` shards.
pub fn assign(jobs: &[Job], count: usize) -> Vec<usize> {
    assert!(count >= 1, "at least one shard");
    let mut order: Vec<(u64, &str, usize)> = jobs
        .iter()
        .enumerate()
        .map(|(k, j)| (job_cost(j), j.id.as_str(), k))
        .collect();
    order.sort_by(|a, b| b.0.cmp(&a.0).then_with(|| a.1.cmp(b.1)));
    let mut load = vec![0u64; count];
    let mut shard_of = vec![0; jobs.len()];
    for (cost, _, k) in order {
        let lightest = (0..count)
            .min_by_key(|&s| (load[s], s))
            .expect("at least one shard");
        load[lightest] += cost;
        shard_of[k] = lightest;
    }
    shard_of
}

/// The jobs of one shard, in the campaign's order.
pub fn select(jobs: Vec<Job>, shard: Shard) -> Vec<Job> {
    let shard_of = assign(&jobs, shard.count);
    jobs.into_iter()
        .zip(shard_of)
        .filter(|(_, s)| *s == shard.index)
        .map(|(j, _)| j)
        .collect()
}

/// Jobs and cost of each of `count` shards.
pub fn loads(jobs: &[Job], count: usize) -> Vec<(usize, u64)> {
    let mut out = vec![(0usize, 0u64); count];
    for (job, s) in jobs.iter().zip(assign(jobs, count)) {
        out[s].0 += 1;
        out[s].1 += job_cost(job);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_i_of_n_and_refuses_the_rest() {
        assert_eq!("2/5".parse::<Shard>(), Ok(Shard { index: 2, count: 5 }));
        assert_eq!("0/1".parse::<Shard>().unwrap().to_string(), "0/1");
        for (bad, needle) in [
            ("3/3", "below N = 3"),
            ("0/0", "0 shards"),
            ("1", "not I/N"),
            ("-1/2", "not a shard index"),
            ("1/x", "not a number of shards"),
        ] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains(needle), "{bad}: {e}");
        }
    }
}
