//! How many threads a running job steps on.
//!
//! A job runs on one thread while other jobs wait for cores: two jobs side
//! by side gain more from two cores than one job split over both. The
//! cores of workers that found no job left (the tail of a campaign, a
//! campaign of one job) are shared among the jobs still running.
//!
//! A split step is faster only while its cores are free. On a machine
//! shared with other work its barriers wait for a core, and the job can
//! run several times slower than on one thread. So a job measures both
//! ways on its own chunks of steps and keeps the faster, looking at the
//! other again every [`PROBE_CHUNKS`] chunks. The results are the same bits
//! on any number of threads: the choice moves only the wall time.

/// Chunks between two looks at the way not taken. A look at the slower
/// way costs at most its excess over one chunk (a split step that waits
/// for a taken core, about 2.5× one thread's: 1.5 chunks in 32, 5 %); the
/// cores change hands in seconds, about as long as 32 chunks take.
pub const PROBE_CHUNKS: u32 = 32;

/// How much faster per step the way not taken must have measured for a
/// job to change to it.
pub const MARGIN: f64 = 0.1;

/// The threads of one job's chunks, chosen by what they measured.
#[derive(Debug, Clone)]
pub struct ThreadChoice {
    /// The most threads the job may take.
    limit: usize,
    /// Threads of the chunk being run.
    current: usize,
    /// Seconds per step of the newest chunk on one thread.
    one: Option<f64>,
    /// Threads and seconds per step of the newest chunk on more than one.
    split: Option<(usize, f64)>,
    /// Chunks since the way not taken was last measured.
    since_probe: u32,
}

impl ThreadChoice {
    /// A job that may take up to `limit` threads (at least one).
    pub fn new(limit: usize) -> ThreadChoice {
        ThreadChoice {
            limit: limit.max(1),
            current: 1,
            one: None,
            split: None,
            since_probe: 0,
        }
    }

    /// Threads for the next chunk, when the run offers the job `offered`
    /// threads (its own and its share of the idle cores).
    pub fn next(&mut self, offered: usize) -> usize {
        let offered = offered.clamp(1, self.limit);
        if offered == 1 {
            self.current = 1;
            return 1;
        }
        // A measure on another thread count says nothing of this one.
        if self.split.is_some_and(|(n, _)| n != offered) {
            self.split = None;
        }
        self.since_probe += 1;
        let before = self.current;
        self.current = match (self.one, self.split) {
            (_, None) => offered,
            (None, Some(_)) => 1,
            (Some(one), Some((_, split))) => {
                // The other way must win clearly: two ways that cost the
                // same (no step to split, as while few grains are awake)
                // would swap back and forth on noise, each swap starting
                // a pool of threads.
                let faster = match self.current {
                    1 if split < one * (1.0 - MARGIN) => offered,
                    1 => 1,
                    _ if one < split * (1.0 - MARGIN) => 1,
                    _ => offered,
                };
                let slower = if faster == 1 { offered } else { 1 };
                if self.since_probe >= PROBE_CHUNKS {
                    self.since_probe = 0;
                    slower
                } else {
                    faster
                }
            }
        };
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

    /// The chunk asked for by the last [`ThreadChoice::next`] ran `steps`
    /// steps in `seconds` of wall time.
    pub fn ran(&mut self, steps: u64, seconds: f64) {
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

    #[test]
    fn the_faster_way_is_kept_and_the_other_looked_at_every_probe() {
        // Two free cores: the split step is faster.
        let mut choice = ThreadChoice::new(2);
        let free = |n: usize| if n == 2 { 0.6 } else { 1.0 };
        let threads = drive(&mut choice, 2, 2 + 3 * PROBE_CHUNKS as usize, free);
        assert_eq!(threads[..2], [2, 1], "both measured first");
        let ones: Vec<usize> = (2..threads.len()).filter(|&k| threads[k] == 1).collect();
        assert_eq!(
            ones.len(),
            3,
            "one look at one thread per probe: {threads:?}"
        );
        for pair in ones.windows(2) {
            assert_eq!(pair[1] - pair[0], PROBE_CHUNKS as usize);
        }
        // The other core is taken: one thread is faster from the next probe on.
        let taken = |n: usize| if n == 2 { 2.5 } else { 1.0 };
        let threads = drive(&mut choice, 2, 3 * PROBE_CHUNKS as usize, taken);
        let split_at = threads.iter().position(|&n| n == 2).expect("a look at two");
        assert!(split_at < PROBE_CHUNKS as usize, "{threads:?}");
        assert_eq!(
            threads[split_at + 1],
            1,
            "one thread right after the slow look"
        );
        let twos: Vec<usize> = (split_at + 1..threads.len())
            .filter(|&k| threads[k] == 2)
            .collect();
        assert!(twos.len() >= 2, "{threads:?}");
        for pair in twos.windows(2) {
            assert_eq!(pair[1] - pair[0], PROBE_CHUNKS as usize, "{threads:?}");
        }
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
        // The first two chunks measure both; then only the looks away and back.
        assert!(swaps <= 1 + 2 * 4, "{swaps} swaps: {threads:?}");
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
        // A chunk that ran no step measures nothing.
        choice.ran(0, 5.0);
        assert_eq!(choice.next(3), 3);
    }
}
