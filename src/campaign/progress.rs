//! What a run shows while it works, through an [`Observer`]: indicatif bars
//! on a terminal ([`Bars`]), plain timestamped lines otherwise ([`Lines`]),
//! nothing at all ([`Silent`], for tests). The runner only reports events;
//! how often and how they are drawn is the observer's business.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The campaign at a moment of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampaignProgress {
    /// Jobs finished (done, failed or unstable), before and during this run.
    pub finished: u64,
    /// Jobs of the campaign (of this shard).
    pub total: u64,
    /// Jobs running now.
    pub running: usize,
    /// Particle-steps (grains × steps) left.
    pub left: f64,
    /// Particle-steps per second measured in this run.
    pub rate: Option<f64>,
    /// Time left at that rate [s].
    pub eta: Option<f64>,
}

/// One running job at a moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JobProgress {
    /// Steps done.
    pub step: u64,
    /// Travel of the intruder so far [m].
    pub travel: f64,
    /// Travel of the whole job [m].
    pub total_travel: f64,
}

/// Receives the events of a run, from every worker thread.
pub trait Observer: Sync {
    /// The campaign's state changed (after every chunk of steps and every job's end).
    fn campaign(&self, progress: &CampaignProgress);
    /// Job `id` (`label` in messages) of `grains` grains starts (or resumes)
    /// at `step` of its `total_steps`.
    fn job_started(&self, id: &str, label: &str, grains: usize, steps: (u64, u64));
    /// Job `id` advanced.
    fn job(&self, id: &str, progress: &JobProgress);
    /// Job `id` stopped running here.
    fn job_ended(&self, id: &str);
    /// A message for the user (a job's end, a resumption).
    fn say(&self, message: &str);
    /// The run is over.
    fn finish(&self) {}
}

impl<O: Observer + ?Sized> Observer for Box<O> {
    fn campaign(&self, progress: &CampaignProgress) {
        (**self).campaign(progress)
    }
    fn job_started(&self, id: &str, label: &str, grains: usize, steps: (u64, u64)) {
        (**self).job_started(id, label, grains, steps)
    }
    fn job(&self, id: &str, progress: &JobProgress) {
        (**self).job(id, progress)
    }
    fn job_ended(&self, id: &str) {
        (**self).job_ended(id)
    }
    fn say(&self, message: &str) {
        (**self).say(message)
    }
    fn finish(&self) {
        (**self).finish()
    }
}

/// Nothing shown: for tests that drive the runner in-process.
pub struct Silent;

impl Observer for Silent {
    fn campaign(&self, _: &CampaignProgress) {}
    fn job_started(&self, _: &str, _: &str, _: usize, _: (u64, u64)) {}
    fn job(&self, _: &str, _: &JobProgress) {}
    fn job_ended(&self, _: &str) {}
    fn say(&self, _: &str) {}
}

/// The progress line printed when stderr is not a terminal.
pub fn progress_line(time: &str, campaign: &str, p: &CampaignProgress) -> String {
    let pace = match (p.rate, p.eta) {
        (Some(r), Some(e)) => format!(
            "{r:.2e} particle-steps/s, ETA {}",
            crate::human::human_duration(e)
        ),
        _ => "ETA not yet measured".to_string(),
    };
    format!(
        "{time} campaign '{campaign}': {}/{} jobs finished, {} running, {:.3e} particle-steps left, {pace}",
        p.finished, p.total, p.running, p.left
    )
}

/// Messages and a timestamped progress line at most every `every` (at
/// every event with zero), on stderr: for logs of batch runs.
pub struct Lines {
    campaign: String,
    every: Duration,
    last: Mutex<Option<Instant>>,
}

impl Lines {
    /// Lines for `campaign`, a progress line at most every `every_seconds`.
    pub fn new(campaign: &str, every_seconds: f64) -> Lines {
        Lines {
            campaign: campaign.to_string(),
            every: Duration::from_secs_f64(every_seconds.max(0.0)),
            last: Mutex::new(None),
        }
    }
}

impl Observer for Lines {
    fn campaign(&self, progress: &CampaignProgress) {
        let mut last = self.last.lock().expect("progress clock");
        if last.is_none_or(|t| t.elapsed() >= self.every) {
            *last = Some(Instant::now());
            eprintln!(
                "{}",
                progress_line(&crate::store::now_iso(), &self.campaign, progress)
            );
        }
    }
    fn job_started(&self, _: &str, _: &str, _: usize, _: (u64, u64)) {}
    fn job(&self, _: &str, _: &JobProgress) {}
    fn job_ended(&self, _: &str) {}
    fn say(&self, message: &str) {
        eprintln!("{message}");
    }
}

/// A running job's bar and the last point of its throughput measurement.
struct JobBar {
    bar: ProgressBar,
    grains: f64,
    since: (Instant, u64),
}

/// Bars on a terminal: the campaign's (jobs, particle-steps left, ETA) and
/// one per running job (travel, particle-steps/s).
pub struct Bars {
    bars: MultiProgress,
    campaign: ProgressBar,
    jobs: Mutex<HashMap<String, JobBar>>,
}

/// How often a job's bar shows a new throughput.
const RATE_INTERVAL: Duration = Duration::from_millis(500);

impl Bars {
    /// Bars on stderr for `campaign` of `total` jobs, `finished` of them already.
    pub fn new(campaign: &str, finished: u64, total: u64) -> Bars {
        let bars = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
        let bar = bars.add(ProgressBar::new(total));
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30.green/white}] {pos}/{len} jobs  {msg}")
                .expect("valid template"),
        );
        bar.set_prefix(campaign.to_string());
        bar.set_position(finished);
        Bars {
            bars,
            campaign: bar,
            jobs: Mutex::new(HashMap::new()),
        }
    }
}

impl Observer for Bars {
    fn campaign(&self, p: &CampaignProgress) {
        self.campaign.set_position(p.finished);
        self.campaign.set_message(match (p.rate, p.eta) {
            (Some(r), Some(e)) => format!(
                "{:.2e} particle-steps left at {r:.2e}/s: ETA {}",
                p.left,
                crate::human::human_duration(e)
            ),
            _ => format!("{:.2e} particle-steps left", p.left),
        });
    }

    fn job_started(&self, id: &str, label: &str, grains: usize, (step, total_steps): (u64, u64)) {
        let bar = self.bars.add(ProgressBar::new(total_steps));
        bar.set_position(step);
        bar.set_style(
            ProgressStyle::with_template("  {prefix} [{bar:25.cyan/blue}] {percent:>3}% {msg}")
                .expect("valid template"),
        );
        bar.set_prefix(label.to_string());
        let job = JobBar {
            bar,
            grains: grains as f64,
            since: (Instant::now(), step),
        };
        self.jobs
            .lock()
            .expect("job bars")
            .insert(id.to_string(), job);
    }

    fn job(&self, id: &str, p: &JobProgress) {
        let mut jobs = self.jobs.lock().expect("job bars");
        let Some(j) = jobs.get_mut(id) else {
            return;
        };
        let (since, from) = j.since;
        let elapsed = since.elapsed();
        if elapsed > RATE_INTERVAL {
            let rate = p.step.saturating_sub(from) as f64 * j.grains / elapsed.as_secs_f64();
            j.bar.set_position(p.step);
            j.bar.set_message(format!(
                "{:.2}/{:.2} mm, {rate:.2e} particle-steps/s",
                p.travel * 1e3,
                p.total_travel * 1e3,
            ));
            j.since = (Instant::now(), p.step);
        }
    }

    fn job_ended(&self, id: &str) {
        if let Some(j) = self.jobs.lock().expect("job bars").remove(id) {
            j.bar.finish_and_clear();
            self.bars.remove(&j.bar);
        }
    }

    fn say(&self, message: &str) {
        let _ = self.bars.println(message);
    }

    fn finish(&self) {
        self.campaign.finish_and_clear();
    }
}
