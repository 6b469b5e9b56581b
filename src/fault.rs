//! Faults on purpose, for tests only: the process kills or interrupts
//! itself at a named point, so that a test of resumption depends on where
//! the run was stopped and never on how fast the machine is.
//!
//! `GRAINSWEEP_FAULT=ACTION:N` (read once, here) selects one fault:
//!
//! - `kill-in-checkpoint:N`: SIGKILL inside the N-th checkpoint write of the
//!   process, after its rows are written and before the transaction commits;
//! - `kill-in-commit:N`: the same inside the N-th result commit;
//! - `kill-at-step:N`: SIGKILL as soon as a job has stepped to step N (at
//!   the end of the chunk of steps that reaches it);
//! - `interrupt-at-step:N`: SIGINT to itself there instead, what Ctrl-C
//!   sends: the run checkpoints, marks its jobs interrupted and exits 130;
//! - `pause-after-checkpoint:N`: once the N-th checkpoint of the process has
//!   committed, write a line to the FIFO that `GRAINSWEEP_FAULT_FIFO` names
//!   (`%a` in it stands for `SLURM_ARRAY_TASK_ID`), which a test blocks on,
//!   then wait for SIGTERM or SIGINT before going on: the test signals a
//!   job that is known to have a checkpoint and cannot have finished.
//!
//! A fault followed by `@task=I,J` happens only in those SLURM array tasks
//! (`SLURM_ARRAY_TASK_ID`); the other tasks of the array run as usual.
//!
//! Each fault happens once and first prints `fault: ACTION:N` to stderr.
//! Without the variable nothing here does anything. Production runs never
//! set it; a bad value is reported once and ignored.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::OnceLock;

/// The environment variable that selects a fault.
pub const VARIABLE: &str = "GRAINSWEEP_FAULT";

/// The FIFO that `pause-after-checkpoint` announces itself on.
pub const FIFO_VARIABLE: &str = "GRAINSWEEP_FAULT_FIFO";

/// A place inside a store write transaction where a test can kill the process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Point {
    /// Writing a checkpoint.
    Checkpoint,
    /// Committing a job's results.
    Commit,
}

/// What a test asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    /// SIGKILL at the n-th time the process reaches the point.
    KillIn(Point, u64),
    /// SIGKILL once a job reaches the step.
    KillAtStep(u64),
    /// SIGINT once a job reaches the step.
    InterruptAtStep(u64),
    /// Announce the n-th committed checkpoint and wait for a signal.
    PauseAfterCheckpoint(u64),
}

/// The fault of `text`, and the array tasks it is limited to (None: every process).
fn parse_scoped(text: &str) -> Option<(Fault, Option<Vec<u64>>)> {
    match text.split_once("@task=") {
        None => Some((parse(text)?, None)),
        Some((fault, tasks)) => {
            let tasks: Option<Vec<u64>> = tasks.split(',').map(|t| t.trim().parse().ok()).collect();
            Some((parse(fault)?, Some(tasks?)))
        }
    }
}

fn parse(text: &str) -> Option<Fault> {
    let (action, n) = text.split_once(':')?;
    let n: u64 = n.trim().parse().ok()?;
    match action.trim() {
        "kill-in-checkpoint" if n > 0 => Some(Fault::KillIn(Point::Checkpoint, n)),
        "kill-in-commit" if n > 0 => Some(Fault::KillIn(Point::Commit, n)),
        "kill-at-step" => Some(Fault::KillAtStep(n)),
        "interrupt-at-step" => Some(Fault::InterruptAtStep(n)),
        "pause-after-checkpoint" if n > 0 => Some(Fault::PauseAfterCheckpoint(n)),
        _ => None,
    }
}

fn configured() -> Option<Fault> {
    static FAULT: OnceLock<Option<Fault>> = OnceLock::new();
    *FAULT.get_or_init(|| {
        let text = std::env::var(VARIABLE).ok()?;
        let Some((fault, tasks)) = parse_scoped(&text) else {
            eprintln!("{VARIABLE}={text} is not a fault (see src/fault.rs); ignored");
            return None;
        };
        match tasks {
            Some(tasks) => {
                let task = std::env::var("SLURM_ARRAY_TASK_ID").ok()?.parse().ok()?;
                tasks.contains(&task).then_some(fault)
            }
            None => Some(fault),
        }
    })
}

/// Whether the fault has happened (each happens once).
static FIRED: AtomicBool = AtomicBool::new(false);

fn fire(signal: std::ffi::c_int, what: &str) {
    if FIRED.swap(true, Ordering::SeqCst) {
        return;
    }
    eprintln!("fault: {what}");
    // A signal to this process, as from outside: SIGKILL ends it here, in
    // the middle of whatever it is doing; SIGINT goes to its handler.
    if let Err(e) = signal_hook::low_level::raise(signal) {
        eprintln!("fault: raising the signal failed ({e})");
    }
}

/// Called inside a store write transaction, just before it commits.
pub fn reached(point: Point) {
    static COUNTS: [AtomicU64; 2] = [AtomicU64::new(0), AtomicU64::new(0)];
    let Some(Fault::KillIn(at, n)) = configured() else {
        return;
    };
    if at != point {
        return;
    }
    let seen = COUNTS[point as usize].fetch_add(1, Ordering::SeqCst) + 1;
    if seen == n {
        let name = match point {
            Point::Checkpoint => "kill-in-checkpoint",
            Point::Commit => "kill-in-commit",
        };
        fire(signal_hook::consts::SIGKILL, &format!("{name}:{n}"));
    }
}

/// Called by a job whose checkpoint has just committed.
pub fn checkpointed() {
    static COUNT: AtomicU64 = AtomicU64::new(0);
    let Some(Fault::PauseAfterCheckpoint(n)) = configured() else {
        return;
    };
    if COUNT.fetch_add(1, Ordering::SeqCst) + 1 != n || FIRED.swap(true, Ordering::SeqCst) {
        return;
    }
    use signal_hook::consts::{SIGINT, SIGTERM};
    // Listening before announcing: a signal sent on the announcement is not missed.
    let mut signals = match signal_hook::iterator::Signals::new([SIGTERM, SIGINT]) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("fault: pause-after-checkpoint:{n}: no signal listener ({e})");
            return;
        }
    };
    eprintln!("fault: pause-after-checkpoint:{n}");
    if let Ok(path) = std::env::var(FIFO_VARIABLE) {
        let task = std::env::var("SLURM_ARRAY_TASK_ID").unwrap_or_default();
        let path = path.replace("%a", &task);
        // Opening a FIFO for writing blocks until the test opens it to read.
        match std::fs::OpenOptions::new().write(true).open(&path) {
            Ok(mut f) => {
                let _ = std::io::Write::write_all(&mut f, b"checkpointed\n");
            }
            Err(e) => eprintln!("fault: {path}: {e}"),
        }
    }
    let _ = signals.forever().next();
}

/// Called by a job that has just stepped from `before` to `after`.
pub fn stepped(before: u64, after: u64) {
    match configured() {
        Some(Fault::KillAtStep(n)) if before < n && n <= after => {
            fire(signal_hook::consts::SIGKILL, &format!("kill-at-step:{n}"))
        }
        Some(Fault::InterruptAtStep(n)) if before < n && n <= after => fire(
            signal_hook::consts::SIGINT,
            &format!("interrupt-at-step:{n}"),
        ),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse() {
        assert_eq!(
            parse("kill-in-checkpoint:3"),
            Some(Fault::KillIn(Point::Checkpoint, 3))
        );
        assert_eq!(
            parse("kill-in-commit:1"),
            Some(Fault::KillIn(Point::Commit, 1))
        );
        assert_eq!(parse("kill-at-step:2000"), Some(Fault::KillAtStep(2000)));
        assert_eq!(
            parse("interrupt-at-step:500"),
            Some(Fault::InterruptAtStep(500))
        );
        assert_eq!(parse("kill-in-commit:0"), None);
        assert_eq!(parse("explode:1"), None);
        assert_eq!(parse("kill-at-step"), None);
        assert_eq!(
            parse_scoped("pause-after-checkpoint:1@task=1,2"),
            Some((Fault::PauseAfterCheckpoint(1), Some(vec![1, 2])))
        );
        assert_eq!(
            parse_scoped("kill-at-step:9"),
            Some((Fault::KillAtStep(9), None))
        );
        assert_eq!(parse_scoped("pause-after-checkpoint:1@task=x"), None);
    }
}
