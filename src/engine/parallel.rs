//! Threads inside one job. Every stage is written as independent work items
//! (a pair, a grain) that each write only their own slots, so the result
//! does not depend on how items are split between threads: the same bits
//! with 1, 2 or 16 threads.

use rayon::prelude::*;
use rayon::ThreadPool;
use std::marker::PhantomData;
use std::sync::Arc;

/// Work items per task handed to a thread: large enough that scheduling
/// costs little next to the physics, small enough to balance two cores.
const CHUNK: usize = 512;

/// Fewer items than this run on the calling thread: waking the pool costs
/// microseconds, as much as a few thousand grains' kick.
const PARALLEL_MIN: usize = 4096;

/// How a job spreads its stages over threads.
#[derive(Debug, Clone)]
pub struct Threads {
    pool: Option<Arc<ThreadPool>>,
    /// Lists shorter than this run on the calling thread (default [`PARALLEL_MIN`]).
    min_items: usize,
}

impl Default for Threads {
    /// The calling thread only.
    fn default() -> Threads {
        Threads {
            pool: None,
            min_items: PARALLEL_MIN,
        }
    }
}

impl Threads {
    /// `n` threads (1 means the calling thread only, without a pool).
    pub fn new(n: usize) -> Result<Threads, String> {
        if n <= 1 {
            return Ok(Threads::default());
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|k| format!("grainsweep-step-{k}"))
            .build()
            .map_err(|e| format!("cannot start {n} threads: {e}"))?;
        Ok(Threads {
            pool: Some(Arc::new(pool)),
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
        self.count() > 1 && len >= self.min_items
    }

    /// Number of threads.
    pub fn count(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// Run `work(start, end)` over `0..len` in chunks, on the pool if there is
    /// one and the work is worth splitting. `work` must only write state that
    /// belongs to items of its own range.
    pub fn for_ranges(&self, len: usize, work: impl Fn(usize, usize) + Sync + Send) {
        match &self.pool {
            Some(pool) if len >= self.min_items => pool.install(|| {
                let chunk = CHUNK.min(self.min_items);
                (0..len.div_ceil(chunk))
                    .into_par_iter()
                    .for_each(|c| work(c * chunk, ((c + 1) * chunk).min(len)))
            }),
            _ => work(0, len),
        }
    }

    /// Run `body(i)` for every grain `i` of `list`.
    #[inline(always)]
    pub fn for_each_grain(&self, list: &[u32], body: impl Fn(usize) + Sync + Send) {
        self.for_ranges(list.len(), |start, end| {
            for &i in &list[start..end] {
                body(i as usize);
            }
        });
    }
}

/// A slice shared by workers that each write distinct elements.
#[derive(Debug)]
pub struct Slots<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: PhantomData<&'a mut [T]>,
}

// Safety: a `Slots` only hands out element access through `unsafe` methods
// whose callers promise that no two threads touch the same element.
unsafe impl<T: Send> Send for Slots<'_, T> {}
unsafe impl<T: Send> Sync for Slots<'_, T> {}

impl<'a, T: Copy> Slots<'a, T> {
    /// Share `slice` for the duration of one stage.
    pub fn new(slice: &'a mut [T]) -> Slots<'a, T> {
        Slots {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _borrow: PhantomData,
        }
    }

    /// Read element `k`.
    ///
    /// # Safety
    /// `k` is in bounds, and no other thread writes element `k` during the stage.
    #[inline(always)]
    pub unsafe fn get(&self, k: usize) -> T {
        debug_assert!(k < self.len);
        *self.ptr.add(k)
    }

    /// Write element `k`.
    ///
    /// # Safety
    /// `k` is in bounds, and no other thread reads or writes element `k`
    /// during the stage.
    #[inline(always)]
    pub unsafe fn set(&self, k: usize, v: T) {
        debug_assert!(k < self.len);
        *self.ptr.add(k) = v;
    }
}
