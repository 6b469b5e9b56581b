//! How many threads a running job steps on.
//!
//! A job runs on one thread while every worker has a job of its own: two
//! jobs side by side gain more from two cores than one job split over
//! both. The cores of workers that ended (no job left: the tail of a
//! campaign, a campaign of one job) are shared among the jobs still
//! running.
//!
//! A split step is faster only while its cores are free. On a machine
//! shared with other work its barriers wait for a core, and the job can
//! run several times slower than on one thread, at worst a hundred times.
//! So a job measures both ways on its own chunks of steps and keeps the
//! faster, looking at the other again now and then: every
//! [`PROBE_CHUNKS`] chunks, times how much slower the other way measured,
//! so that the looks cost at most about 1/[`PROBE_CHUNKS`] of the time.
//! The results are the same bits on any number of threads: the choice
//! moves only the wall time.

/// Chunks between two looks at the way not taken, when it measured as fast
/// as the kept one (a way r times slower is looked at every r × 32
/// chunks). The cores change hands in seconds, about as long as 32 chunks
/// of a paper job take.
pub const PROBE_CHUNKS: u32 = 32;

/// How much faster the way not taken must have measured, as a fraction of
/// the kept way's seconds per step, for a job to change to it.
pub const MARGIN: f64 = 0.1;

/// The threads of one job's chunks, chosen by what they measured.
#[derive(Debug, Clone)]
pub struct ThreadChoice {
    /// The most threads the job may take.
    limit: usize,
    /// Whether the way kept is the split step (on the threads offered)
    /// rather than one thread.
    split_kept: bool,
    /// Threads of the chunk being run (the kept way, or a look at the other).
    current: usize,
    /// Wall time per step of the newest measured chunk on one thread [s].
    one: Option<f64>,
    /// Threads, and wall time per step [s], of the newest measured chunk on
    /// more than one.
    split: Option<(usize, f64)>,
    /// Chunks since the way not taken was last looked at.
    since_probe: u32,
    /// Whether the job's first chunk ran: it measures nothing, as it holds
    /// the start's (or the restore's) neighbour build and first estimate
    /// of the contact network.
    started: bool,
}

impl ThreadChoice {
    /// A job that may take up to `limit` threads (at least one).
    pub fn new(limit: usize) -> ThreadChoice {
        ThreadChoice {
            limit: limit.max(1),
            split_kept: false,
            current: 1,
            one: None,
            split: None,
            since_probe: 0,
            started: false,
        }
    }

    /// Threads for the next chunk, when the run offers the job `offered`
    /// threads (its own and its share of the idle cores).
    pub fn next(&mut self, offered: usize) -> usize {
        let offered = offered.clamp(1, self.limit);
        let before = self.current;
        self.current = self.choose(offered);
        if self.current != before {
            tracing::debug!(
                threads = self.current,
                one_thread_us_per_step = self.one.map(|s| s * 1e6),
                split_us_per_step = self.split.map(|(_, s)| s * 1e6),
                "threads of the next chunks"
            );
        }
        self.current
    }

    fn choose(&mut self, offered: usize) -> usize {
        if offered == 1 {
            self.split_kept = false;
            return 1;
        }
        // A measure on another thread count says nothing of this one.
        if self.split.is_some_and(|(n, _)| n != offered) {
            self.split = None;
        }
        let (one, split) = match (self.one, self.split) {
            (_, None) => return offered,
            (None, Some(_)) => return 1,
            (Some(one), Some((_, split))) => (one, split),
        };
        // The kept way changes only for one that measured clearly faster:
        // two ways that cost the same (no step to split, as while few
        // grains are awake) would swap back and forth on noise, each swap
        // starting a pool of threads.
        self.split_kept = if self.split_kept {
            one >= split * (1.0 - MARGIN)
        } else {
            split < one * (1.0 - MARGIN)
        };
        let (kept, other, kept_threads, other_threads) = if self.split_kept {
            (split, one, offered, 1)
        } else {
            (one, split, 1, offered)
        };
        // A look costs the other way's excess over one chunk of the kept
        // way: looking as much less often as it is slower bounds that.
        let interval = f64::from(PROBE_CHUNKS) * (other / kept).max(1.0);
        self.since_probe += 1;
        if f64::from(self.since_probe) >= interval {
            self.since_probe = 0;
            other_threads
        } else {
            kept_threads
        }
    }

    /// The chunk asked for by the last [`ThreadChoice::next`] ran `steps`
    /// steps in `seconds` [s] of wall time.
    pub fn ran(&mut self, steps: u64, seconds: f64) {
        if !self.started {
            self.started = true;
            return;
        }
        if steps == 0 || seconds.is_nan() || seconds <= 0.0 {
            return;
        }
        let per_step = seconds / steps as f64;
        if self.current == 1 {
            self.one = Some(per_step);
        } else {
            self.split = Some((self.current, per_step));
        }
    }

    /// The system would not start the threads: one thread from now on.
    pub fn refused(&mut self) {
        self.limit = 1;
        self.split_kept = false;
        self.current = 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Run `chunks` chunks offered `offered` threads, each taking
    /// `seconds(threads)` for 500 steps; the threads of each.
    fn drive(
        choice: &mut ThreadChoice,
        offered: usize,
        chunks: usize,
        mut seconds: impl FnMut(usize) -> f64,
    ) -> Vec<usize> {
        (0..chunks)
            .map(|_| {
                let n = choice.next(offered);
                choice.ran(500, seconds(n));
                n
            })
            .collect()
    }

    #[test]
    fn a_job_offered_one_core_runs_on_one_thread() {
        let mut choice = ThreadChoice::new(4);
        assert!(drive(&mut choice, 1, 10, |_| 1.0).iter().all(|&n| n == 1));
        let mut capped = ThreadChoice::new(1);
        assert!(drive(&mut capped, 2, 10, |_| 1.0).iter().all(|&n| n == 1));
    }

    /// The chunks after the first `from` that ran on `threads` threads.
    fn chunks_on(threads: &[usize], n: usize, from: usize) -> Vec<usize> {
        (from..threads.len()).filter(|&k| threads[k] == n).collect()
    }

    /// The gaps between successive chunks of `at`.
    fn gaps(at: &[usize]) -> Vec<usize> {
        at.windows(2).map(|w| w[1] - w[0]).collect()
    }

    #[test]
    fn the_faster_way_is_kept_and_the_other_looked_at_as_rarely_as_it_is_slower() {
        let probe = PROBE_CHUNKS as usize;
        // Two free cores: the split step takes half the time. The first
        // chunk measures nothing, then each way is measured once.
        let mut choice = ThreadChoice::new(2);
        let free = |n: usize| if n == 2 { 0.5 } else { 1.0 };
        let threads = drive(&mut choice, 2, 3 + 3 * 2 * probe, free);
        assert_eq!(threads[..3], [2, 2, 1], "both measured first");
        let ones = chunks_on(&threads, 1, 3);
        assert_eq!(ones.len(), 3, "{threads:?}");
        assert!(gaps(&ones).iter().all(|&g| g == 2 * probe), "{ones:?}");
        // The other core is taken: the split step takes twice one thread's
        // time. Right after its next look the job goes to one thread.
        let taken = |n: usize| if n == 2 { 2.0 } else { 1.0 };
        let threads = drive(&mut choice, 2, 6 * probe, taken);
        let twos = chunks_on(&threads, 2, 0);
        assert_eq!(threads[0], 2, "still on the split way until measured");
        let looked = twos.iter().position(|&k| threads.get(k + 1) == Some(&1));
        let looked = twos[looked.expect("a change to one thread")];
        assert!(threads[looked + 1..].iter().filter(|&&n| n == 2).count() >= 2);
        let later: Vec<usize> = twos.into_iter().filter(|&k| k > looked).collect();
        assert!(gaps(&later).iter().all(|&g| g == 2 * probe), "{later:?}");
    }

    #[test]
    fn a_far_slower_way_costs_a_thirty_second_of_the_time_at_most() {
        // A split step a hundred times slower than one thread (barriers
        // waiting for a core that other work holds).
        let mut choice = ThreadChoice::new(2);
        let cost = |n: usize| if n == 2 { 100.0 } else { 1.0 };
        let threads = drive(&mut choice, 2, 20_000, cost);
        let looks = chunks_on(&threads, 2, 3);
        assert!(looks.len() >= 2, "{looks:?}");
        assert!(gaps(&looks)
            .iter()
            .all(|&g| g == 100 * PROBE_CHUNKS as usize));
        let spent: f64 = threads[3..].iter().map(|&n| cost(n)).sum();
        let wasted = looks.len() as f64 * 99.0;
        assert!(
            wasted / spent <= 1.0 / f64::from(PROBE_CHUNKS),
            "{wasted} of {spent}"
        );
    }

    #[test]
    fn a_way_a_little_slower_takes_only_its_looks() {
        // The split step 5 % slower: looked at, never kept, and the job
        // goes back to one thread right after each look.
        let mut choice = ThreadChoice::new(2);
        let threads = drive(&mut choice, 2, 400, |n| if n == 2 { 1.05 } else { 1.0 });
        let looks = chunks_on(&threads, 2, 3);
        assert!(looks.len() >= 5, "{threads:?}");
        assert!(looks
            .iter()
            .all(|&k| threads.get(k + 1).is_none_or(|&n| n == 1)));
        // And the other way round: kept on two threads, one thread 5 %
        // slower is looked at only.
        let mut choice = ThreadChoice::new(2);
        let threads = drive(&mut choice, 2, 400, |n| if n == 2 { 0.8 } else { 1.0 });
        assert_eq!(threads[..3], [2, 2, 1]);
        let threads = drive(&mut choice, 2, 400, |n| if n == 2 { 0.95 } else { 1.0 });
        let ones = chunks_on(&threads, 1, 0);
        assert!(
            !ones.is_empty()
                && ones
                    .iter()
                    .all(|&k| threads.get(k + 1).is_none_or(|&n| n == 2))
        );
    }

    #[test]
    fn ways_that_cost_the_same_are_not_swapped_on_noise() {
        // Nothing to split: both ways cost 1 s within ±5 % of noise.
        let mut choice = ThreadChoice::new(2);
        let mut state = 12345u64;
        let threads = drive(&mut choice, 2, 4 * PROBE_CHUNKS as usize, |_| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
            1.0 + 0.05 * ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
        });
        let swaps = threads.windows(2).filter(|w| w[0] != w[1]).count();
        // Two for the first measures, then a look away and back per probe.
        assert!(swaps <= 2 + 2 * 4, "{swaps} swaps: {threads:?}");
    }

    #[test]
    fn a_new_thread_count_is_measured_before_it_is_judged() {
        let mut choice = ThreadChoice::new(3);
        // On two threads the split was slower ...
        drive(&mut choice, 2, 5, |n| if n == 2 { 3.0 } else { 1.0 });
        assert_eq!(choice.next(2), 1);
        choice.ran(500, 1.0);
        // ... three are offered now: measured at once, kept if faster.
        assert_eq!(choice.next(3), 3);
        choice.ran(500, 0.4);
        assert_eq!(choice.next(3), 3);
        // A chunk that ran no step, or that no clock timed, measures nothing.
        choice.ran(0, 5.0);
        assert_eq!(choice.next(3), 3);
        choice.ran(500, f64::NAN);
        assert_eq!(choice.next(3), 3);
        // Threads the system would not start: one thread from then on.
        choice.refused();
        assert!(drive(&mut choice, 3, 100, |_| 1.0).iter().all(|&n| n == 1));
    }
}
