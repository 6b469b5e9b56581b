//! Throughput measurements of the engine (`grainsweep bench`). Timing lives
//! here and in reports, never in tests.

use crate::engine::active::{AwakeCensus, SleepThresholds};
use crate::engine::contact_law::ContactLaw;
use crate::engine::packing::{self, Rng};
use crate::engine::{EngineError, Scene, SimConfig, StageTimings, World};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Figures of one benchmarked scene and law.
#[derive(Debug, Clone, Serialize)]
pub struct BenchFigure {
    /// Which scene: "paper" (intruder moving through the study's packing) or "driven".
    pub scene: String,
    /// Contact law.
    pub law: ContactLaw,
    /// Number of grains.
    pub grains: usize,
    /// Threads of the job.
    pub threads: usize,
    /// Steps per repeat.
    pub steps: u64,
    /// Repeats.
    pub repeats: usize,
    /// Median over repeats of grains × steps / wall time [1/s].
    pub particle_steps_per_second: f64,
    /// Smallest and largest of the repeats [1/s].
    pub particle_steps_per_second_range: (f64, f64),
    /// Median wall time per step [s].
    pub seconds_per_step: f64,
    /// Cost per stage in the median repeat [ns per particle-step].
    pub stage_ns_per_particle_step: StageCost,
    /// Neighbor-list rebuilds in the median repeat.
    pub rebuilds: u64,
}

/// Cost of each stage [ns per particle-step].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StageCost {
    /// Half kick and drift (and, where it was merged with them, the last
    /// step's second half kick: see `World::merged_kick_count`).
    pub predict: f64,
    /// Neighbor lists.
    pub neighbors: f64,
    /// Contact forces.
    pub forces: f64,
    /// Plate friction and the second half kick, where not merged.
    pub kick: f64,
    /// Statistics, samples and guards.
    pub observe: f64,
}

impl StageCost {
    fn new(t: &StageTimings, particle_steps: f64) -> StageCost {
        let ns = |s: f64| s * 1e9 / particle_steps;
        StageCost {
            predict: ns(t.predict),
            neighbors: ns(t.neighbors),
            forces: ns(t.forces),
            kick: ns(t.kick),
            observe: ns(t.observe),
        }
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(|a, b| a.total_cmp(b));
    values[values.len() / 2]
}

/// Run `steps` steps from `start` `repeats` times; every repeat starts from the same state.
pub fn measure(
    name: &str,
    start: &World,
    steps: u64,
    repeats: usize,
) -> Result<BenchFigure, EngineError> {
    let mut figures = measure_in_turn(&[(name, start, Layout::OneJob)], steps, repeats)?;
    Ok(figures.remove(0))
}

/// How a measured world runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// One job, on the world's own threads.
    OneJob,
    /// Two jobs from the world side by side, each on one thread of its own,
    /// as a campaign runs them: the throughput of both together (the
    /// timings are the first job's). What two cores give for work that
    /// shares nothing: the most that one job split over two threads can
    /// hope for on the machine at the time.
    TwoJobsSideBySide,
}

/// [`measure`] for several worlds, their repeats taken in turn (one of
/// each, then again), so that a machine whose speed drifts over minutes
/// (shared, or virtual cores placed anew) moves them all alike, and their
/// ratios compare like with like.
pub fn measure_in_turn(
    worlds: &[(&str, &World, Layout)],
    steps: u64,
    repeats: usize,
) -> Result<Vec<BenchFigure>, EngineError> {
    let repeats = repeats.max(1);
    let mut runs = vec![Vec::with_capacity(repeats); worlds.len()];
    for _ in 0..repeats {
        for (k, &(_, start, layout)) in worlds.iter().enumerate() {
            runs[k].push(run_once(start, steps, layout)?);
        }
    }
    Ok(worlds
        .iter()
        .zip(runs)
        .map(|(&(name, start, layout), runs)| {
            let (threads, jobs) = match layout {
                Layout::OneJob => (start.thread_count(), 1),
                Layout::TwoJobsSideBySide => (2, 2),
            };
            figure_of(name, start, steps, (threads, jobs), &runs)
        })
        .collect())
}

/// One repeat: its wall time [s] and the (first) job's timings.
fn run_once(start: &World, steps: u64, layout: Layout) -> Result<(f64, StageTimings), EngineError> {
    match layout {
        Layout::OneJob => {
            let mut w = start.clone();
            let t0 = Instant::now();
            w.advance(steps)?;
            Ok((t0.elapsed().as_secs_f64(), w.timings()))
        }
        Layout::TwoJobsSideBySide => {
            let (mut a, mut b) = (start.clone(), start.clone());
            a.set_threads(1)?;
            b.set_threads(1)?;
            let t0 = Instant::now();
            let (ra, rb) = std::thread::scope(|s| {
                let other = s.spawn(|| b.advance(steps));
                (
                    a.advance(steps),
                    other.join().expect("the second job's thread"),
                )
            });
            let wall = t0.elapsed().as_secs_f64();
            ra?;
            rb?;
            Ok((wall, a.timings()))
        }
    }
}

/// The figure of `runs` (wall time and timings of each repeat) of `jobs`
/// jobs of `steps` steps from `start`, on `threads` threads in all.
fn figure_of(
    name: &str,
    start: &World,
    steps: u64,
    (threads, jobs): (usize, usize),
    runs: &[(f64, StageTimings)],
) -> BenchFigure {
    let repeats = runs.len();
    let grains = start.grains().len();
    let mut walls: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let median_wall = median(&mut walls);
    let (_, timings) = runs
        .iter()
        .find(|r| r.0 == median_wall)
        .copied()
        .expect("the median is one of the runs");
    let ps = grains as f64 * steps as f64;
    let all = ps * jobs as f64;
    BenchFigure {
        scene: name.to_string(),
        law: start.config().numerics.law,
        grains,
        threads,
        steps,
        repeats,
        particle_steps_per_second: all / median_wall,
        particle_steps_per_second_range: (all / walls[walls.len() - 1], all / walls[0]),
        seconds_per_step: median_wall / steps as f64,
        stage_ns_per_particle_step: StageCost::new(&timings, ps),
        rebuilds: timings.rebuilds,
    }
}

/// One stretch of the intruder's travel run with the active set.
#[derive(Debug, Clone, Serialize)]
pub struct TravelSegment {
    /// Travel at the start and end of the stretch [m].
    pub travel: (f64, f64),
    /// Steps of the stretch.
    pub steps: u64,
    /// Wall time [s].
    pub wall_seconds: f64,
    /// Integrated grain-steps / (grains × steps) over the stretch.
    pub awake_fraction: f64,
    /// Grains × steps / wall time [1/s].
    pub particle_steps_per_second: f64,
    /// Integrated grains × steps / wall time [1/s].
    pub integrated_particle_steps_per_second: f64,
    /// Who is awake at the end of the stretch.
    pub awake_at_end: AwakeCensus,
}

/// The active set against integrating every grain, on the same start.
#[derive(Debug, Clone, Serialize)]
pub struct ActiveSetFigures {
    /// Number of grains.
    pub grains: usize,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Time step [s].
    pub dt: f64,
    /// Travel of the comparison [m], from the start of the run.
    pub compare_travel: f64,
    /// Median wall time of the comparison, every grain integrated [s].
    pub all_seconds: f64,
    /// Median wall time of the comparison, active set [s].
    pub active_seconds: f64,
    /// all_seconds / active_seconds.
    pub speedup: f64,
    /// Whether both runs ended in the same state, bit for bit.
    pub identical: bool,
    /// The active set over a longer travel, stretch by stretch.
    pub segments: Vec<TravelSegment>,
    /// The fraction of awake grains above which the travel woke everyone.
    pub wake_all_above: f64,
    /// The fraction of awake grains at most which may stay awake for
    /// grains to fall asleep.
    pub sleep_below: f64,
    /// What the crowding limits did over the travel.
    #[serde(flatten)]
    pub crowding: CrowdingCounts,
    /// Steps of the scene's full travel.
    pub full_travel_steps: u64,
    /// Wall time of the full travel extrapolated from the last stretch's
    /// time per step [s].
    pub full_travel_seconds_estimate: f64,
    /// The same travel with non-zero sleep thresholds, if asked for.
    pub approximate: Option<ApproximateFigures>,
}

/// Cost and error of non-zero sleep thresholds against the exact active set.
#[derive(Debug, Clone, Serialize)]
pub struct ApproximateFigures {
    /// The thresholds.
    pub thresholds: SleepThresholds,
    /// The run, stretch by stretch.
    pub segments: Vec<TravelSegment>,
    /// Wall time of the exact active set over the travel [s].
    pub exact_seconds: f64,
    /// Wall time with the thresholds [s].
    pub approximate_seconds: f64,
    /// RMS over the stored samples of the drag difference, relative to the
    /// RMS drag of the exact run.
    pub drag_rms_error: f64,
    /// Largest drag difference over the samples [N].
    pub drag_max_error: f64,
    /// What the crowding limits did over this travel.
    #[serde(flatten)]
    pub crowding: CrowdingCounts,
}

/// What the crowding limits of an active-set run did.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CrowdingCounts {
    /// Times everyone was woken because too many were awake.
    pub wake_alls: u64,
    /// Sleep checks that let no grain sleep because more than the limit
    /// would have stayed awake.
    pub crowded_sleep_checks: u64,
}

impl CrowdingCounts {
    /// The counts of the run of `w` so far.
    pub fn of(w: &World) -> CrowdingCounts {
        CrowdingCounts {
            wake_alls: w.crowded_wake_count(),
            crowded_sleep_checks: w.crowded_sleep_check_count(),
        }
    }
}

/// Run `w` with the active set to `travel` [m] in stretches of `segment` [m].
fn run_segments(
    w: &mut World,
    travel: f64,
    segment: f64,
) -> Result<Vec<TravelSegment>, EngineError> {
    let config = w.config().clone();
    let steps_per_segment = ((segment / config.v0 / config.numerics.dt).ceil() as u64).max(1);
    let n = w.grains().len() as f64;
    let mut segments = Vec::new();
    while w.travel() < travel - 1e-12 && !w.is_finished() {
        let (x0, i0) = (w.travel(), w.integrated_grain_steps());
        let s0 = w.step_index();
        let t0 = Instant::now();
        w.advance(steps_per_segment)?;
        let wall = t0.elapsed().as_secs_f64();
        let steps = w.step_index() - s0;
        let integrated = (w.integrated_grain_steps() - i0) as f64;
        segments.push(TravelSegment {
            travel: (x0, w.travel()),
            steps,
            wall_seconds: wall,
            awake_fraction: integrated / (n * steps as f64),
            particle_steps_per_second: n * steps as f64 / wall,
            integrated_particle_steps_per_second: integrated / wall,
            awake_at_end: w.awake_census(),
        });
    }
    Ok(segments)
}

/// Time `start` over `steps` steps with and without the active set
/// (`repeats` times each, alternating), then run the active set on over
/// `travel` [m] in stretches of `segment` [m]; and the same from
/// `approximate_start` (non-zero thresholds), compared with the exact run.
pub fn active_set(
    start: &World,
    approximate_start: Option<&World>,
    compare_steps: u64,
    repeats: usize,
    travel: f64,
    segment: f64,
) -> Result<ActiveSetFigures, EngineError> {
    let mut all_walls = Vec::new();
    let mut active_walls = Vec::new();
    let mut identical = true;
    for _ in 0..repeats.max(1) {
        let mut ends = Vec::new();
        for (enabled, walls) in [(false, &mut all_walls), (true, &mut active_walls)] {
            let mut w = start.clone();
            w.set_active_set(enabled);
            let t0 = Instant::now();
            w.advance(compare_steps)?;
            walls.push(t0.elapsed().as_secs_f64());
            ends.push(w.motion_bytes());
        }
        identical &= ends[0] == ends[1];
    }
    let all_seconds = median(&mut all_walls);
    let active_seconds = median(&mut active_walls);

    let mut w = start.clone();
    w.set_active_set(true);
    let config = w.config().clone();
    let segments = run_segments(&mut w, travel, segment)?;
    let approximate = match approximate_start {
        None => None,
        Some(start) => {
            let mut a = start.clone();
            let approx_segments = run_segments(&mut a, travel, segment)?;
            let exact = &w.observations().samples;
            let approx = &a.observations().samples;
            let (mut d2, mut f2, mut max) = (0.0, 0.0, 0.0f64);
            for (e, p) in exact.iter().zip(approx) {
                d2 += (e.drag - p.drag).powi(2);
                f2 += e.drag.powi(2);
                max = max.max((e.drag - p.drag).abs());
            }
            let total = |v: &[TravelSegment]| v.iter().map(|s| s.wall_seconds).sum::<f64>();
            Some(ApproximateFigures {
                thresholds: a.config().numerics.sleep,
                exact_seconds: total(&segments),
                approximate_seconds: total(&approx_segments),
                segments: approx_segments,
                drag_rms_error: (d2 / f2).sqrt(),
                drag_max_error: max,
                crowding: CrowdingCounts::of(&a),
            })
        }
    };
    let full_travel_steps = config.run_steps();
    let per_step = segments
        .last()
        .map_or(f64::NAN, |s| s.wall_seconds / s.steps as f64);
    Ok(ActiveSetFigures {
        grains: start.grains().len(),
        v0: config.v0,
        dt: config.numerics.dt,
        compare_travel: compare_steps as f64 * config.numerics.dt * config.v0,
        all_seconds,
        active_seconds,
        speedup: all_seconds / active_seconds,
        identical,
        segments,
        wake_all_above: start.crowding_limits().wake_all_above,
        sleep_below: start.crowding_limits().sleep_below,
        crowding: CrowdingCounts::of(&w),
        full_travel_steps,
        full_travel_seconds_estimate: per_step * full_travel_steps as f64,
        approximate,
    })
}

/// The paper scene, seed 1, the intruder moving at 2.7 mm/s with `law`.
pub fn paper_world(
    law: ContactLaw,
    sleep: SleepThresholds,
    cache: &Path,
) -> Result<World, EngineError> {
    let scene = Scene::paper();
    let packing = packing::load_or_build(&scene, 1, cache)?;
    let mut config = SimConfig::new(scene, 2.7e-3, 1);
    config.numerics.law = law;
    config.numerics.sleep = sleep;
    World::new(config, &packing)
}

/// The small scene with every grain moving: random velocities of 5 mm/s, no
/// plate friction and a switch speed of 1e-9 m/s, so that no grain is ever
/// held and every grain is integrated and moves throughout.
pub fn driven_world(law: ContactLaw, cache: &Path) -> Result<World, EngineError> {
    let scene = Scene::small();
    let packing = packing::load_or_build(&scene, 1, cache)?;
    let mut config = SimConfig::new(scene, 2.7e-3, 1);
    config.numerics.law = law;
    moving_everywhere(config, &packing)
}

/// The paper scene (7924 grains) with every grain moving, as
/// [`driven_world`] makes the small one: the figure that counts for the
/// plain path, since its data no longer fit in the fastest cache.
pub fn paper_driven_world(law: ContactLaw, cache: &Path) -> Result<World, EngineError> {
    let scene = Scene::paper();
    let packing = packing::load_or_build(&scene, 1, cache)?;
    let mut config = SimConfig::new(scene, 2.7e-3, 1);
    config.numerics.law = law;
    moving_everywhere(config, &packing)
}

/// A world on `packing` without plate friction, every grain given 5 mm/s
/// in a random direction, so that no grain is held and every grain is
/// integrated and moves throughout.
fn moving_everywhere(
    mut config: SimConfig,
    packing: &packing::Packing,
) -> Result<World, EngineError> {
    config.coefficients.mu_base_dyn_g = 0.0;
    config.coefficients.mu_base_stat_g = 0.0;
    config.coefficients.v_threshold = 1e-9;
    let mut world = World::new(config, packing)?;
    let mut rng = Rng::new(7);
    let g = world.grains_mut();
    for i in 0..g.len() {
        let angle = 2.0 * std::f64::consts::PI * rng.uniform();
        g.vx[i] = 5e-3 * angle.cos();
        g.vy[i] = 5e-3 * angle.sin();
    }
    Ok(world)
}

/// The peer's (LAMMPS) figures from one run of its benchmark script.
#[derive(Debug, Clone, Serialize)]
pub struct PeerFigures {
    /// The script's `-var` settings of the timed runs.
    pub variables: String,
    /// Steps per repeat.
    pub steps: u64,
    /// Repeats.
    pub repeats: usize,
    /// Median particle-steps/s on one MPI rank [1/s].
    pub one_rank: Option<f64>,
    /// Median particle-steps/s on two MPI ranks [1/s].
    pub two_ranks: Option<f64>,
    /// The script's summary lines, as it printed them.
    pub summary: Vec<String>,
}

/// Run the peer's benchmark script `script` (its `bench.sh`) with its
/// output in `out`, `steps` steps, `repeats` repeats and the extra LAMMPS
/// variables `variables` (e.g. "-var V0 0.27"); reads its results file.
pub fn peer(
    script: &Path,
    out: &Path,
    steps: u64,
    repeats: usize,
    variables: &str,
) -> Result<PeerFigures, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let status = std::process::Command::new("bash")
        .arg(script)
        .env("OUT", out)
        .env("NSTEPS", steps.to_string())
        .env("REPEATS", repeats.to_string())
        .env("LMPVARS", variables)
        .stdout(std::process::Stdio::null())
        .status()
        .map_err(|e| format!("cannot run {}: {e}", script.display()))?;
    if !status.success() {
        return Err(format!("{} failed: {status}", script.display()));
    }
    let results = out.join("results.txt");
    let text =
        std::fs::read_to_string(&results).map_err(|e| format!("{}: {e}", results.display()))?;
    let median_of = |label: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{label}: median ")))
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|v| v.parse::<f64>().ok())
    };
    Ok(PeerFigures {
        variables: variables.to_string(),
        steps,
        repeats,
        one_rank: median_of("np1"),
        two_ranks: median_of("np2"),
        summary: text
            .lines()
            .filter(|l| !l.contains(" rep "))
            .map(str::to_string)
            .collect(),
    })
}

/// How far apart two threads' cores are now, as the split step feels it:
/// a split step hands the grains' arrays from core to core between its
/// stages, and the hosts this runs on place their virtual cores anywhere
/// from one shared cache to two dies, hour by hour.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CoreDistance {
    /// Round trip of one cache line between two threads [ns] (median of 5
    /// runs of 20 000 round trips).
    pub round_trip_ns: f64,
    /// One pass of a read and a write of each cache line of 400 kB (about
    /// half a paper scene's grain arrays) that the other thread wrote last
    /// [µs] (median of 150 passes each).
    pub handoff_us: f64,
    /// The same pass over data this thread wrote last [µs].
    pub own_us: f64,
}

/// A buffer two threads take turns at, the turn handed over by an atomic
/// (its release and acquire order each pass before the next).
struct TakeTurns {
    data: std::cell::UnsafeCell<Vec<f64>>,
    turn: std::sync::atomic::AtomicU64,
}

// Safety: a thread touches `data` only in its own turn (see `pass`).
unsafe impl Sync for TakeTurns {}

impl TakeTurns {
    /// Wait for turn `mine` (every other, from 0 or 1), make a pass over
    /// the data, hand the turn on; returns the pass's seconds.
    fn pass(&self, mine: u64) -> f64 {
        use std::sync::atomic::Ordering;
        while self.turn.load(Ordering::Acquire) != mine {
            std::hint::spin_loop();
        }
        let started = Instant::now();
        // Safety: the other thread waits for its turn, which only this
        // store below gives it.
        let data = unsafe { &mut *self.data.get() };
        // One word of each cache line: the time is the lines' travel.
        for v in data.iter_mut().step_by(8) {
            *v += 1.0;
        }
        let seconds = started.elapsed().as_secs_f64();
        std::hint::black_box(&data[..]);
        self.turn.store(mine + 1, Ordering::Release);
        seconds
    }
}

/// Measure [`CoreDistance`] between this thread and one more (not pinned:
/// both spin, so on two free cores they end up on both; the first 20 ms of
/// round trips are not counted, for the scheduler to spread them).
pub fn core_distance() -> CoreDistance {
    use std::sync::atomic::{AtomicU64, Ordering};
    const ROUND_TRIPS: u64 = 20_000;
    const STOP: u64 = u64::MAX;
    let flag = AtomicU64::new(0);
    let mut trips = std::thread::scope(|s| {
        // The other thread answers each odd value with the next even one.
        s.spawn(|| loop {
            let v = flag.load(Ordering::Acquire);
            if v == STOP {
                return;
            }
            if v % 2 == 1 {
                flag.store(v + 1, Ordering::Release);
            }
            std::hint::spin_loop();
        });
        let mut next = 1;
        let mut round_trips = |count: u64| {
            let started = Instant::now();
            for _ in 0..count {
                flag.store(next, Ordering::Release);
                while flag.load(Ordering::Acquire) != next + 1 {
                    std::hint::spin_loop();
                }
                next += 2;
            }
            started.elapsed().as_secs_f64()
        };
        let warm = Instant::now();
        while warm.elapsed().as_secs_f64() < 0.02 {
            round_trips(1000);
        }
        let trips: Vec<f64> = (0..5)
            .map(|_| round_trips(ROUND_TRIPS) * 1e9 / ROUND_TRIPS as f64)
            .collect();
        flag.store(STOP, Ordering::Release);
        trips
    });
    const PASSES: u64 = 200;
    let buffer = TakeTurns {
        data: std::cell::UnsafeCell::new(vec![1.0; 400 * 1024 / 8]),
        turn: AtomicU64::new(0),
    };
    let (mut handoff, mut other) = std::thread::scope(|s| {
        let other = s.spawn(|| {
            (0..PASSES)
                .map(|k| buffer.pass(2 * k + 1))
                .collect::<Vec<_>>()
        });
        let mine: Vec<f64> = (0..PASSES).map(|k| buffer.pass(2 * k)).collect();
        (mine, other.join().expect("the other thread's passes"))
    });
    // The first passes, while the scheduler spreads the threads, are not counted.
    handoff.drain(..PASSES as usize / 4);
    other.drain(..PASSES as usize / 4);
    handoff.append(&mut other);
    let mut own: Vec<f64> = (0..PASSES).map(|k| buffer.pass(2 * PASSES + k)).collect();
    CoreDistance {
        round_trip_ns: median(&mut trips),
        handoff_us: median(&mut handoff) * 1e6,
        own_us: median(&mut own) * 1e6,
    }
}
