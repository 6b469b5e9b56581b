//! What `check` says about a spec with `numerics: {"auto": ...}`: the
//! choices, their evidence, and the cost against the study's own numerics.

use super::expand::{expand_with, Job};
use super::spec::CampaignSpec;
use crate::accuracy::Study;

/// Particle-steps of `jobs` with every grain moving (the estimate of `check`).
fn particle_steps(jobs: &[Job]) -> f64 {
    jobs.iter()
        .map(|j| j.config.scene.grain_count() as f64 * j.config.run_steps() as f64)
        .sum()
}

/// The lines `check` prints for an auto spec whose jobs are `jobs`: one per
/// choice with its evidence, then both cost estimates. Empty without auto.
pub fn check_lines(spec: &CampaignSpec, jobs: &[Job], studies: &[(Study, &str)]) -> Vec<String> {
    let Some(auto) = spec.auto else {
        return Vec::new();
    };
    let mut out = vec![format!(
        "numerics auto: the cheapest measured setting whose error of <F> stays within {} % at 95 % confidence",
        auto.tolerance * 100.0
    )];
    let mut seen: Vec<String> = Vec::new();
    for j in jobs {
        let Some(c) = &j.numerics_choice else {
            continue;
        };
        let key = format!("{}|{}", c.study, c.chosen);
        if seen.contains(&key) {
            continue;
        }
        seen.push(key);
        let n = jobs
            .iter()
            .filter(|k| {
                k.numerics_choice
                    .as_ref()
                    .is_some_and(|d| d.study == c.study && d.chosen == c.chosen)
            })
            .count();
        out.push(format!(
            "  static_friction = {}: {} job(s) run {}",
            c.reading,
            n,
            c.summary()
        ));
        out.push(format!("    measured on {}", c.measured_on));
        for r in &c.rejected {
            out.push(format!("    not chosen: {r}"));
        }
    }
    // The same jobs at the default numerics (the study's, and the shipped
    // studies' reference): the spec without auto, whose numerics keep the
    // defaults, since auto forbids setting them.
    let mut plain = spec.clone();
    plain.auto = None;
    let reference = expand_with(&plain, studies);
    let (a, r) = (particle_steps(jobs), particle_steps(&reference));
    out.push(format!(
        "  cost with auto: {a:.3e} particle-steps, against {r:.3e} at the default numerics (the study's) ({:.2}× fewer steps)",
        r / a
    ));
    out
}
