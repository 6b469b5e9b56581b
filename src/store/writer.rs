//! The single writer: one thread owns the write connection and runs the
//! workers' requests in order; each request gets its answer back. A
//! request is a call of one of [`Store`]'s writes, and a job's writes go
//! through the [`Lease`] that holds it.

use super::{ClaimedJob, Store, StoreError};
use crate::domain::JobState;
use crate::engine::observe::Sample;
use crate::engine::Summary;
use std::path::Path;
use std::sync::mpsc::{channel, Sender};
use std::thread::JoinHandle;

/// Decides whether a lease owner is a process that no longer exists.
pub type OwnerCheck = fn(&str) -> bool;

/// A write to run on the writer thread; it sends its own answer.
type Request = Box<dyn FnOnce(&mut Store) + Send>;

/// The writer thread.
pub struct Writer {
    sender: Option<Sender<Request>>,
    thread: Option<JoinHandle<()>>,
}

/// A cheap handle for workers to send requests to the writer.
#[derive(Clone)]
pub struct WriterHandle {
    sender: Sender<Request>,
}

impl Writer {
    /// Open the database at `path` on a new writer thread.
    pub fn spawn(path: &Path) -> Result<Writer, StoreError> {
        let mut store = Store::open(path)?;
        let (sender, receiver) = channel::<Request>();
        let thread = std::thread::Builder::new()
            .name("grainsweep-writer".into())
            .spawn(move || {
                for request in receiver {
                    request(&mut store);
                }
            })
            .expect("spawn the writer thread");
        Ok(Writer {
            sender: Some(sender),
            thread: Some(thread),
        })
    }

    /// A handle for a worker.
    pub fn handle(&self) -> WriterHandle {
        WriterHandle {
            sender: self.sender.clone().expect("writer open"),
        }
    }

    /// Serve what is queued, then stop.
    pub fn close(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.sender.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl WriterHandle {
    /// Run `write` on the writer thread and wait for its answer.
    pub fn call<T: Send + 'static>(
        &self,
        write: impl FnOnce(&mut Store) -> Result<T, StoreError> + Send + 'static,
    ) -> Result<T, StoreError> {
        let stopped = || StoreError::Corrupt("the writer thread has stopped".into());
        let (reply, answer) = channel();
        self.sender
            .send(Box::new(move |store: &mut Store| {
                // A worker that gave up waiting is not an error of the writer.
                let _ = reply.send(write(store));
            }))
            .map_err(|_| stopped())?;
        answer.recv().map_err(|_| stopped())?
    }

    /// Take the next free job of the campaign under a lease of
    /// `lease_seconds` for `owner` (see [`Store::claim_job`]).
    pub fn claim(
        &self,
        campaign_id: i64,
        owner: &str,
        lease_seconds: f64,
        is_dead: OwnerCheck,
    ) -> Result<Option<Lease>, StoreError> {
        let who = owner.to_string();
        let job = self.call(move |s| s.claim_job(campaign_id, &who, lease_seconds, &is_dead))?;
        Ok(job.map(|job| Lease {
            job,
            owner: owner.to_string(),
            seconds: lease_seconds,
            writer: self.clone(),
        }))
    }
}

/// A job this process holds: every write of the job renews or ends the
/// lease, and answers false (writing nothing) once another process holds it.
pub struct Lease {
    /// The job as claimed.
    pub job: ClaimedJob,
    owner: String,
    seconds: f64,
    writer: WriterHandle,
}

impl Lease {
    /// Run `write` on the writer with the job's id and owner.
    fn call<T: Send + 'static>(
        &self,
        write: impl FnOnce(&mut Store, &str, &str) -> Result<T, StoreError> + Send + 'static,
    ) -> Result<T, StoreError> {
        let (job, owner) = (self.job.id.clone(), self.owner.clone());
        self.writer.call(move |s| write(s, &job, &owner))
    }

    /// Renew the lease and record progress (see [`Store::heartbeat`]).
    pub fn heartbeat(&self, step: u64) -> Result<bool, StoreError> {
        let seconds = self.seconds;
        self.call(move |s, job, owner| s.heartbeat(job, owner, step, seconds))
    }

    /// Store a checkpoint, with the job's wall time of stepping so far over
    /// every attempt [s], and renew the lease (see [`Store::write_checkpoint`]).
    pub fn checkpoint(
        &self,
        step: u64,
        state: Vec<u8>,
        wall_seconds: f64,
    ) -> Result<bool, StoreError> {
        let seconds = self.seconds;
        self.call(move |s, job, owner| {
            s.write_checkpoint(job, owner, step, &state, wall_seconds, seconds)
        })
    }

    /// Remove a damaged checkpoint of the job.
    pub fn delete_checkpoint(&self, step: u64) -> Result<(), StoreError> {
        self.call(move |s, job, _| s.delete_checkpoint(job, step))
    }

    /// Commit the job's results and release it (see [`Store::finish_job`]).
    pub fn finish(self, summary: Summary, samples: Vec<Sample>) -> Result<bool, StoreError> {
        self.call(move |s, job, owner| s.finish_job(job, owner, &summary, &samples))
    }

    /// Release the job in `state` (failed, unstable or interrupted) at
    /// `step`, with why (see [`Store::end_job`]).
    pub fn end(
        self,
        state: JobState,
        step: u64,
        error: Option<String>,
    ) -> Result<bool, StoreError> {
        self.call(move |s, job, owner| s.end_job(job, owner, state, step, error.as_deref()))
    }
}
