//! `grainsweep bench`: the engine's throughput and cost per stage, on the paper scene.

use super::common::{check_crowding_limits, default_cache_dir, UsageError};
use crate::bench;
use crate::cli::{BenchArgs, MovingPath};
use crate::engine::active::SleepThresholds;
use crate::engine::contact_law::ContactLaw;
use crate::engine::World;
use anyhow::{Context, Result};
use std::path::PathBuf;

pub(super) fn run(args: BenchArgs) -> Result<()> {
    check_crowding_limits(args.wake_all_above, args.sleep_below)?;
    let cache = args.cache_dir.clone().unwrap_or_else(default_cache_dir);
    let mut figures = Vec::new();
    let mut active = None;
    let cores_before = args.only.is_none().then(bench::core_distance);
    if let Some(only) = args.only {
        let moving =
            bench::paper_driven_world(ContactLaw::Cylinder, &cache).context("paper scene")?;
        let cores = bench::core_distance();
        let f = measure_moving(&moving, &[only], &args)?.remove(0);
        println!("{}", cores_line("before", &cores));
        let c = &f.stage_ns_per_particle_step;
        println!(
            "paper scene, every grain moving, {}: {:.3e} p-steps/s (median of {}, {} steps), {} rebuilds; ns per particle-step: predict {:.2} / neighbors {:.2} / forces {:.2} / kick {:.2} / observe {:.2}",
            moving_path_name(only), f.particle_steps_per_second, f.repeats, f.steps, f.rebuilds, c.predict, c.neighbors, c.forces, c.kick, c.observe
        );
        return Ok(());
    }
    if !args.skip_paper {
        // Both runs of the travel under the crowding limits asked for.
        let paper = |thresholds| -> Result<World> {
            let mut w = bench::paper_world(ContactLaw::Cylinder, thresholds, &cache)
                .context("paper scene")?;
            w.set_crowding_limits(args.wake_all_above, args.sleep_below);
            Ok(w)
        };
        let world = paper(SleepThresholds::default())?;
        let thresholds = SleepThresholds {
            spin: args.sleep_spin,
            wake_force: args.wake_force,
        };
        let problems = thresholds.problems();
        if !problems.is_empty() {
            return Err(UsageError(problems.join("; ")).into());
        }
        let approximate = if thresholds.is_exact() {
            None
        } else {
            Some(paper(thresholds)?)
        };
        let dt = world.config().numerics.dt;
        let v0 = world.config().v0;
        let compare_steps = (args.compare_mm * 1e-3 / v0 / dt).ceil() as u64;
        eprintln!(
            "paper scene (7924 grains, V0 = 2.7 mm/s, cylinder law): active set against every grain over {} mm ({} steps) x {} repeats, then {} mm of travel (everyone woken above {} % awake, sleep below {} %)",
            args.compare_mm, compare_steps, args.repeats, args.paper_travel_mm, args.wake_all_above * 100.0, args.sleep_below * 100.0
        );
        active = Some(bench::active_set(
            &world,
            approximate.as_ref(),
            compare_steps,
            args.repeats,
            args.paper_travel_mm * 1e-3,
            args.segment_mm * 1e-3,
        )?);
        eprintln!(
            "paper scene, every grain integrated: {} steps x {} repeats",
            args.paper_steps, args.repeats
        );
        let mut w = world.clone();
        w.set_active_set(false);
        figures.push(bench::measure(
            "paper-all",
            &w,
            args.paper_steps,
            args.repeats,
        )?);
        let moving =
            bench::paper_driven_world(ContactLaw::Cylinder, &cache).context("paper scene")?;
        figures.extend(measure_moving(
            &moving,
            &[
                MovingPath::Plain,
                MovingPath::Two,
                MovingPath::Lists,
                MovingPath::ListsTwo,
                MovingPath::SideBySide,
            ],
            &args,
        )?);
    }
    for law in ContactLaw::ALL {
        eprintln!(
            "driven scene (small, every grain moving, {law} law): {} steps x {} repeats",
            args.driven_steps, args.repeats
        );
        let world = bench::driven_world(law, &cache).context("driven scene")?;
        figures.push(bench::measure(
            "driven",
            &world,
            args.driven_steps,
            args.repeats,
        )?);
    }
    if let Some(driven) = figures
        .iter()
        .find(|f| f.scene == "driven" && f.law == ContactLaw::Cylinder)
    {
        let record = serde_json::json!({
            "particle_steps_per_second": driven.particle_steps_per_second,
            "scene": "driven",
            "law": "cylinder",
        });
        if std::fs::create_dir_all(&cache).is_ok() {
            let _ = std::fs::write(throughput_file(&cache), record.to_string());
        }
    }
    let peer = match &args.peer {
        Some(script) if lammps_installed() => {
            let out = args.peer_out.clone().unwrap_or_else(|| cache.join("peer"));
            eprintln!(
                "peer (LAMMPS): {} {} steps x {} repeats on 1 and 2 ranks, output in {}",
                args.peer_vars,
                args.peer_steps,
                args.repeats,
                out.display()
            );
            Some(
                bench::peer(script, &out, args.peer_steps, args.repeats, &args.peer_vars)
                    .map_err(anyhow::Error::msg)?,
            )
        }
        Some(_) => {
            eprintln!("peer: LAMMPS (lmp) is not installed; skipped");
            None
        }
        None => None,
    };
    let cores_after = bench::core_distance();
    let cores = serde_json::json!({"before": cores_before, "after": cores_after});
    if args.json {
        let all = serde_json::json!({
            "throughput": figures,
            "active_set": active,
            "peer": peer,
            "cores": cores,
        });
        println!("{}", serde_json::to_string_pretty(&all)?);
        return Ok(());
    }
    if let Some(a) = &active {
        println!(
            "active set, paper scene, V0 = {} mm/s, dt = {:.2e} s, first {:.2} mm (median of {}):",
            a.v0 * 1e3,
            a.dt,
            a.compare_travel * 1e3,
            args.repeats
        );
        println!(
            "  every grain {:.3} s, active set {:.3} s: speed-up {:.1}x, same final state bit for bit: {}",
            a.all_seconds,
            a.active_seconds,
            a.speedup,
            if a.identical { "yes" } else { "NO" }
        );
        println!(
            "  {:>15} {:>8} {:>9} {:>14} {:>20}   awake at the end: sliding / held spinning \
             (median rim speed) / held still, from behind to ahead of the intruder (5-95 %)",
            "travel mm", "awake %", "wall s", "p-steps/s", "integrated p-steps/s"
        );
        print_segments(&a.segments);
        println!(
            "  {:.1} s over the travel; everyone woken {} times (above {} % awake); {} sleep checks let no grain sleep (more than {} % would have stayed awake)",
            a.segments.iter().map(|s| s.wall_seconds).sum::<f64>(),
            a.crowding.wake_alls,
            a.wake_all_above * 100.0,
            a.crowding.crowded_sleep_checks,
            a.sleep_below * 100.0
        );
        println!(
            "  full travel: {} steps, about {} at the last stretch's pace",
            a.full_travel_steps,
            crate::human::human_duration(a.full_travel_seconds_estimate)
        );
        if let Some(p) = &a.approximate {
            println!(
                "  with sleep thresholds spin {} rad/s, wake force {} N: {:.2} s against {:.2} s exact ({:.2}x); drag error over the samples: rms {:.2e} of the rms drag, max {:.2e} N; everyone woken {} times, {} sleep checks refused",
                p.thresholds.spin,
                p.thresholds.wake_force,
                p.approximate_seconds,
                p.exact_seconds,
                p.exact_seconds / p.approximate_seconds,
                p.drag_rms_error,
                p.drag_max_error,
                p.crowding.wake_alls,
                p.crowding.crowded_sleep_checks
            );
            print_segments(&p.segments);
        }
        println!();
    }
    println!(
        "{:<12} {:<9} {:>6} {:>7} {:>7} {:>14} {:>23}  ns per particle-step: predict / neighbors / forces / kick / observe",
        "scene", "law", "grains", "threads", "steps", "p-steps/s", "range"
    );
    for f in &figures {
        let c = f.stage_ns_per_particle_step;
        println!(
            "{:<12} {:<9} {:>6} {:>7} {:>7} {:>14.3e} {:>11.3e}-{:<11.3e}  {:.1} / {:.1} / {:.1} / {:.1} / {:.1}",
            f.scene,
            f.law.name(),
            f.grains,
            f.threads,
            f.steps,
            f.particle_steps_per_second,
            f.particle_steps_per_second_range.0,
            f.particle_steps_per_second_range.1,
            c.predict,
            c.neighbors,
            c.forces,
            c.kick,
            c.observe
        );
    }
    println!("(medians of {} repeats)", args.repeats);
    for (when, c) in [("before", cores_before), ("after", Some(cores_after))] {
        if let Some(c) = c {
            println!("  {}", cores_line(when, &c));
        }
    }
    let paper = |name: &str, threads: usize| {
        figures
            .iter()
            .find(|f| f.scene == name && f.threads == threads)
            .map(|f| f.particle_steps_per_second)
    };
    if let (Some(one), Some(two)) = (paper("paper-moving", 1), paper("paper-moving", 2)) {
        println!(
            "  paper-moving on 2 threads / on 1 thread: {:.2}x",
            two / one
        );
        if let Some(jobs) = paper("paper-2-jobs", 2) {
            println!(
                "  two 1-thread jobs side by side / one job on 1 thread: {:.2}x (what two cores give here now for work that shares nothing)",
                jobs / one
            );
        }
    }
    if let (Some(plain), Some(lists)) = (paper("paper-moving", 1), paper("paper-lists", 1)) {
        println!(
            "  cost per integrated grain, awake grains' lists / plain loops: {:.2}x",
            plain / lists
        );
        if let Some(two) = paper("paper-lists", 2) {
            println!(
                "  paper-lists on 2 threads / on 1 thread: {:.2}x",
                two / lists
            );
        }
    }
    if let Some(p) = &peer {
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
        println!(
            "peer (LAMMPS, {}, {} steps, median of {}): 1 rank {} p-steps/s, 2 ranks {} p-steps/s",
            p.variables,
            p.steps,
            p.repeats,
            show(p.one_rank),
            show(p.two_ranks)
        );
        if let Some(ours) = figures.iter().find(|f| f.scene == "paper-moving") {
            if let Some(one) = p.one_rank {
                println!(
                    "  paper-moving on one thread / peer on one rank: {:.2}x",
                    ours.particle_steps_per_second / one
                );
            }
        }
    }
    Ok(())
}

/// What each way of stepping the moving paper scene is called in the output.
fn moving_path_name(path: MovingPath) -> &'static str {
    match path {
        MovingPath::Plain => "1 thread",
        MovingPath::Two => "2 threads",
        MovingPath::Lists => "1 thread, awake grains' lists",
        MovingPath::ListsTwo => "2 threads, awake grains' lists",
        MovingPath::SideBySide => "two 1-thread jobs side by side",
    }
}

/// The paper scene with every grain moving, on each of `paths`, their
/// repeats taken in turn (see [`bench::measure_in_turn`]).
fn measure_moving(
    moving: &World,
    paths: &[MovingPath],
    args: &BenchArgs,
) -> Result<Vec<bench::BenchFigure>> {
    let names: Vec<&str> = paths.iter().map(|&p| moving_path_name(p)).collect();
    eprintln!(
        "paper scene, every grain moving ({}): {} steps x {} repeats, taken in turn",
        names.join("; "),
        args.paper_driven_steps,
        args.repeats
    );
    let mut worlds = Vec::with_capacity(paths.len());
    for &path in paths {
        let (threads, lists) = match path {
            MovingPath::Two => (2, false),
            MovingPath::Lists => (1, true),
            MovingPath::ListsTwo => (2, true),
            MovingPath::Plain | MovingPath::SideBySide => (1, false),
        };
        let mut w = moving.clone();
        w.set_active_set(false);
        w.set_threads(threads)?;
        w.set_lists_always(lists);
        let (name, layout) = match path {
            MovingPath::Lists | MovingPath::ListsTwo => ("paper-lists", bench::Layout::OneJob),
            MovingPath::SideBySide => ("paper-2-jobs", bench::Layout::TwoJobsSideBySide),
            MovingPath::Plain | MovingPath::Two => ("paper-moving", bench::Layout::OneJob),
        };
        worlds.push((name, w, layout));
    }
    let refs: Vec<(&str, &World, bench::Layout)> =
        worlds.iter().map(|(n, w, l)| (*n, w, *l)).collect();
    Ok(bench::measure_in_turn(
        &refs,
        args.paper_driven_steps,
        args.repeats,
    )?)
}

/// Whether the peer's code (LAMMPS, `lmp`) is on the PATH.
fn lammps_installed() -> bool {
    std::process::Command::new("lmp")
        .arg("-h")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// One line per stretch of travel of an active-set run.
fn print_segments(segments: &[bench::TravelSegment]) {
    for s in segments {
        let c = &s.awake_at_end;
        println!(
            "  {:>6.2} - {:<6.2} {:>8.2} {:>9.2} {:>14.3e} {:>20.3e}   {} / {} ({:.1e} m/s) / {}, {:+.0} to {:+.0} mm",
            s.travel.0 * 1e3,
            s.travel.1 * 1e3,
            100.0 * s.awake_fraction,
            s.wall_seconds,
            s.particle_steps_per_second,
            s.integrated_particle_steps_per_second,
            c.sliding,
            c.held_spinning,
            c.held_rim_speed_median,
            c.held_still,
            c.reach.0 * 1e3,
            c.reach.1 * 1e3
        );
    }
}

/// Where `bench` leaves its last throughput figure for `check`.
pub(super) fn throughput_file(cache: &std::path::Path) -> PathBuf {
    cache.join("throughput.json")
}

/// One line on how far apart the cores were `when` (before or after the figures).
fn cores_line(when: &str, c: &bench::CoreDistance) -> String {
    format!(
        "cores {when}: a cache line's round trip {:.0} ns; each line of 400 kB last written by the other core read and written in {:.1} us, by this one {:.1} us (two threads' figures depend on it)",
        c.round_trip_ns, c.handoff_us, c.own_us
    )
}
