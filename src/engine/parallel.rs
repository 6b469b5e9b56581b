//! Threads inside one job: how many a job's steps run on, and from which
//! length of work a step is split over them (see `split`, whose persistent
//! workers run the split steps). The result does not depend on either:
//! the same bits with 1, 2 or 16 threads.

/// Fewer grains (or, while some sleep, awake grains) than this run on the
/// calling thread: a split step meets at a barrier six times, which costs
/// about as much as a few hundred grains' step.
const PARALLEL_MIN: usize = 1024;

/// How a job spreads its steps over threads.
#[derive(Debug, Clone)]
pub struct Threads {
    count: usize,
    /// Lists shorter than this run on the calling thread (default [`PARALLEL_MIN`]).
    min_items: usize,
}

impl Default for Threads {
    /// The calling thread only.
    fn default() -> Threads {
        Threads {
            count: 1,
            min_items: PARALLEL_MIN,
        }
    }
}

impl Threads {
    /// `n` threads (1 means the calling thread only); the workers start
    /// with each call of `World::advance` that splits steps.
    pub fn new(n: usize) -> Result<Threads, String> {
        if n == 0 {
            return Err("a job needs at least one thread".into());
        }
        Ok(Threads {
            count: n,
            min_items: PARALLEL_MIN,
        })
    }

    /// The least length of a list that is spread over the threads.
    pub fn min_items(&self) -> usize {
        self.min_items
    }

    /// Spread lists of at least `min_items` items over the threads.
    pub fn split_from(&mut self, min_items: usize) {
        self.min_items = min_items.max(1);
    }

    /// Whether `len` items are worth splitting over the threads.
    pub fn worth_splitting(&self, len: usize) -> bool {
        self.count > 1 && len >= self.min_items
    }

    /// Number of threads.
    pub fn count(&self) -> usize {
        self.count
    }
}
