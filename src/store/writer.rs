//! The single writer: one thread owns the write connection and serves the
//! workers' requests in order; each request gets its answer back.

use super::{ClaimedJob, Store, StoreError};
use crate::domain::JobState;
use crate::engine::observe::Sample;
use crate::engine::Summary;
use std::path::Path;
use std::sync::mpsc::{channel, Sender};
use std::thread::JoinHandle;

type Reply<T> = Sender<Result<T, StoreError>>;

/// Decides whether a lease owner is a process that no longer exists.
pub type OwnerCheck = fn(&str) -> bool;

enum Request {
    Claim {
        campaign_id: i64,
        owner: String,
        lease_seconds: f64,
        is_dead: OwnerCheck,
        reply: Reply<Option<ClaimedJob>>,
    },
    Heartbeat {
        job: String,
        owner: String,
        step: u64,
        lease_seconds: f64,
        reply: Reply<bool>,
    },
    Checkpoint {
        job: String,
        owner: String,
        step: u64,
        state: Vec<u8>,
        wall_seconds: f64,
        lease_seconds: f64,
        reply: Reply<bool>,
    },
    DeleteCheckpoint {
        job: String,
        step: u64,
        reply: Reply<()>,
    },
    Finish {
        job: String,
        owner: String,
        summary: Box<Summary>,
        samples: Vec<Sample>,
        reply: Reply<bool>,
    },
    End {
        job: String,
        owner: String,
        state: JobState,
        step: u64,
        error: Option<String>,
        reply: Reply<bool>,
    },
    PutPacking {
        key: u64,
        seed: u64,
        grains: usize,
        data: Vec<u8>,
        reply: Reply<()>,
    },
}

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

/// How many checkpoints of a job are kept (the newest).
pub const CHECKPOINTS_KEPT: usize = 2;

impl Writer {
    /// Open the database at `path` on a new writer thread.
    pub fn spawn(path: &Path) -> Result<Writer, StoreError> {
        let mut store = Store::open(path)?;
        let (sender, receiver) = channel::<Request>();
        let thread = std::thread::Builder::new()
            .name("grainsweep-writer".into())
            .spawn(move || {
                for request in receiver {
                    serve(&mut store, request);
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

fn serve(store: &mut Store, request: Request) {
    // A worker that gave up waiting is not an error of the writer.
    match request {
        Request::Claim {
            campaign_id,
            owner,
            lease_seconds,
            is_dead,
            reply,
        } => {
            let _ = reply.send(store.claim_job(campaign_id, &owner, lease_seconds, &is_dead));
        }
        Request::Heartbeat {
            job,
            owner,
            step,
            lease_seconds,
            reply,
        } => {
            let _ = reply.send(store.heartbeat(&job, &owner, step, lease_seconds));
        }
        Request::Checkpoint {
            job,
            owner,
            step,
            state,
            wall_seconds,
            lease_seconds,
            reply,
        } => {
            let _ = reply.send(store.write_checkpoint(
                &job,
                &owner,
                step,
                &state,
                wall_seconds,
                CHECKPOINTS_KEPT,
                lease_seconds,
            ));
        }
        Request::DeleteCheckpoint { job, step, reply } => {
            let _ = reply.send(store.delete_checkpoint(&job, step));
        }
        Request::Finish {
            job,
            owner,
            summary,
            samples,
            reply,
        } => {
            let _ = reply.send(store.finish_job(&job, &owner, &summary, &samples));
        }
        Request::End {
            job,
            owner,
            state,
            step,
            error,
            reply,
        } => {
            let _ = reply.send(store.end_job(&job, &owner, state, step, error.as_deref()));
        }
        Request::PutPacking {
            key,
            seed,
            grains,
            data,
            reply,
        } => {
            let _ = reply.send(store.put_packing(key, seed, grains, &data));
        }
    }
}

impl WriterHandle {
    fn ask<T>(&self, make: impl FnOnce(Reply<T>) -> Request) -> Result<T, StoreError> {
        let (reply, answer) = channel();
        self.sender
            .send(make(reply))
            .map_err(|_| StoreError::Corrupt("the writer thread has stopped".into()))?;
        answer
            .recv()
            .map_err(|_| StoreError::Corrupt("the writer thread has stopped".into()))?
    }

    /// See [`Store::claim_job`].
    pub fn claim(
        &self,
        campaign_id: i64,
        owner: &str,
        lease_seconds: f64,
        is_dead: OwnerCheck,
    ) -> Result<Option<ClaimedJob>, StoreError> {
        self.ask(|reply| Request::Claim {
            campaign_id,
            owner: owner.to_string(),
            lease_seconds,
            is_dead,
            reply,
        })
    }

    /// See [`Store::heartbeat`].
    pub fn heartbeat(
        &self,
        job: &str,
        owner: &str,
        step: u64,
        lease_seconds: f64,
    ) -> Result<bool, StoreError> {
        self.ask(|reply| Request::Heartbeat {
            job: job.to_string(),
            owner: owner.to_string(),
            step,
            lease_seconds,
            reply,
        })
    }

    /// See [`Store::write_checkpoint`].
    pub fn checkpoint(
        &self,
        job: &str,
        owner: &str,
        step: u64,
        state: Vec<u8>,
        wall_seconds: f64,
        lease_seconds: f64,
    ) -> Result<bool, StoreError> {
        self.ask(|reply| Request::Checkpoint {
            job: job.to_string(),
            owner: owner.to_string(),
            step,
            state,
            wall_seconds,
            lease_seconds,
            reply,
        })
    }

    /// See [`Store::delete_checkpoint`].
    pub fn delete_checkpoint(&self, job: &str, step: u64) -> Result<(), StoreError> {
        self.ask(|reply| Request::DeleteCheckpoint {
            job: job.to_string(),
            step,
            reply,
        })
    }

    /// See [`Store::finish_job`].
    pub fn finish(
        &self,
        job: &str,
        owner: &str,
        summary: Summary,
        samples: Vec<Sample>,
    ) -> Result<bool, StoreError> {
        self.ask(|reply| Request::Finish {
            job: job.to_string(),
            owner: owner.to_string(),
            summary: Box::new(summary),
            samples,
            reply,
        })
    }

    /// See [`Store::end_job`].
    pub fn end(
        &self,
        job: &str,
        owner: &str,
        state: JobState,
        step: u64,
        error: Option<String>,
    ) -> Result<bool, StoreError> {
        self.ask(|reply| Request::End {
            job: job.to_string(),
            owner: owner.to_string(),
            state,
            step,
            error,
            reply,
        })
    }

    /// See [`Store::put_packing`].
    pub fn put_packing(
        &self,
        key: u64,
        seed: u64,
        grains: usize,
        data: Vec<u8>,
    ) -> Result<(), StoreError> {
        self.ask(|reply| Request::PutPacking {
            key,
            seed,
            grains,
            data,
            reply,
        })
    }
}
