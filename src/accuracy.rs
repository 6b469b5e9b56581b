//! Speed against accuracy: a campaign of numerics alternatives measured
//! against its reference, and the choice `numerics: "auto"` makes from such
//! a study (docs/model.md, "Speed against accuracy").
//!
//! The reference is the campaign's base (the study's numerics); each
//! alternative is one point, with its cost and its error in ⟨F⟩, std(F),
//! ⟨Z⟩, ⟨ρ⟩ and N against the reference. An error counts as measured only
//! with its seed noise: the standard error of the difference, from the
//! per-seed differences when both ran on the same packings (the same scene),
//! else from both standard errors.
//!
//! Everything here is a pure function of typed rows, so that it can be
//! tested without a database.

use crate::domain::{AlternativeKind, JobState, Role};
use crate::engine::scene::{Numerics, SimConfig};
use crate::engine::variants::{ModelVariants, StaticFriction};
use serde::{Deserialize, Serialize};

/// One job of an accuracy campaign, as the store reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyJob {
    /// Its role: the base (the reference) or an alternative.
    pub role: Role,
    /// Its state.
    pub state: JobState,
    /// Its configuration.
    pub config: SimConfig,
    /// The label of its scene.
    pub scene_label: String,
    /// Its figures, once done.
    pub figures: Option<JobFigures>,
    /// Why it failed or was unstable.
    pub error: Option<String>,
}

/// The figures of one finished job that the study compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JobFigures {
    /// ⟨F⟩ [N] (None without ROI samples).
    pub drag_mean: Option<f64>,
    /// std(F) in time [N].
    pub drag_std: Option<f64>,
    /// ⟨Z⟩ of the cell.
    pub z_mean: Option<f64>,
    /// ⟨ρ⟩ of the cell.
    pub rho_mean: Option<f64>,
    /// ⟨N⟩, the non-rattlers of the cell.
    pub nonrattlers_mean: Option<f64>,
    /// Wall time over all attempts [s].
    pub wall_seconds: f64,
    /// Particle-steps integrated (grains × steps × awake fraction).
    pub integrated_particle_steps: f64,
    /// Travel run [m].
    pub travel: f64,
    /// The contact network's smallest critical step over the run [s].
    pub dt_network: Option<f64>,
}

/// A mean over seeds and its standard error (None with one seed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSem {
    /// The mean.
    pub mean: f64,
    /// √(s²/n).
    pub sem: Option<f64>,
}

impl MeanSem {
    /// The mean and standard error of `xs` (None when empty).
    pub fn of(xs: &[f64]) -> Option<MeanSem> {
        let n = xs.len();
        if n == 0 {
            return None;
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let sem = (n > 1).then(|| {
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            (var / n as f64).sqrt()
        });
        Some(MeanSem { mean, sem })
    }
}

/// What a point costs, as the mean over its finished seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// Wall seconds per mm of travel (on a shared machine it moves by
    /// whole factors with the load).
    pub wall_seconds_per_mm: f64,
    /// Particle-steps integrated per job.
    pub particle_steps: f64,
    /// Particle-steps integrated per mm of travel: the cost the chart, the
    /// Pareto front and `auto` compare, since it does not depend on the
    /// machine or its load.
    pub particle_steps_per_mm: f64,
}

/// The error of one figure against the reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelativeError {
    /// The alternative's mean over seeds.
    pub value: f64,
    /// (alternative − reference) / reference.
    pub relative: f64,
    /// The standard error of `relative` from the seeds (None with one seed).
    pub noise: Option<f64>,
}

impl RelativeError {
    /// Whether |error| is below twice its noise (the report's noise rule).
    pub fn within_noise(&self) -> Option<bool> {
        self.noise.map(|n| self.relative.abs() < 2.0 * n)
    }

    /// |error| + 2 × noise: what the error may be at about 95 % confidence.
    pub fn bound(&self) -> Option<f64> {
        self.noise.map(|n| self.relative.abs() + 2.0 * n)
    }
}

/// The errors of a point in the five figures.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Errors {
    /// ⟨F⟩.
    pub drag: Option<RelativeError>,
    /// std(F).
    pub drag_std: Option<RelativeError>,
    /// ⟨Z⟩.
    pub z: Option<RelativeError>,
    /// ⟨ρ⟩.
    pub rho: Option<RelativeError>,
    /// N (not compared across cells: it scales with the cell).
    pub n: Option<RelativeError>,
}

/// The reference of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// Its numerics.
    pub numerics: Numerics,
    /// Seeds finished.
    pub seeds: usize,
    /// Seeds the campaign plans.
    pub planned_seeds: usize,
    /// ⟨F⟩ [N] over seeds.
    pub drag: Option<MeanSem>,
    /// std(F) [N].
    pub drag_std: Option<MeanSem>,
    /// ⟨Z⟩.
    pub z: Option<MeanSem>,
    /// ⟨ρ⟩.
    pub rho: Option<MeanSem>,
    /// ⟨N⟩.
    pub n: Option<MeanSem>,
    /// Its cost.
    pub cost: Option<Cost>,
    /// The contact network's smallest critical step over the run [s],
    /// mean over seeds.
    pub dt_network: Option<f64>,
}

impl Reference {
    /// The relative seed noise of ⟨F⟩: SEM / mean.
    pub fn drag_noise(&self) -> Option<f64> {
        let d = self.drag?;
        Some(d.sem? / d.mean.abs())
    }
}

/// One alternative of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyPoint {
    /// Its name in the spec.
    pub name: String,
    /// What it changes.
    pub kind: AlternativeKind,
    /// Its numerics.
    pub numerics: Numerics,
    /// Its scene's label.
    pub scene: String,
    /// Seeds finished.
    pub seeds: usize,
    /// Seeds the campaign plans.
    pub planned_seeds: usize,
    /// Seeds that ended unstable (their message is `unstable`).
    pub unstable_seeds: usize,
    /// The first unstable seed's message.
    pub unstable: Option<String>,
    /// Its cost.
    pub cost: Option<Cost>,
    /// Its errors.
    pub errors: Errors,
    /// Δt over the network's smallest critical step over the run.
    pub dt_over_network: Option<f64>,
    /// Whether it is on the Pareto front of cost against |error of ⟨F⟩|.
    pub pareto: bool,
}

/// An accuracy study: a reference and its alternatives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Study {
    /// The campaign it comes from.
    pub campaign: String,
    /// The model it holds for (its static-friction reading above all).
    pub model: ModelVariants,
    /// The reference scene's label.
    pub scene: String,
    /// Grains of the reference scene.
    pub grains: usize,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Travel [m].
    pub travel: f64,
    /// The reference.
    pub reference: Reference,
    /// The alternatives, in the campaign's order.
    pub points: Vec<StudyPoint>,
}

impl Study {
    /// The static-friction reading it holds for.
    pub fn reading(&self) -> StaticFriction {
        self.model.static_friction
    }
}

fn per_seed(jobs: &[&StudyJob], f: impl Fn(&JobFigures) -> Option<f64>) -> Vec<(u64, f64)> {
    jobs.iter()
        .filter_map(|j| Some((j.config.seed, f(j.figures.as_ref()?)?)))
        .collect()
}

fn values(xs: &[(u64, f64)]) -> Vec<f64> {
    xs.iter().map(|&(_, x)| x).collect()
}

/// The error of `alt` against `reference`. Paired by seed (`paired`: both
/// ran on the same packings), it compares the seeds both have finished, so
/// that a point with fewer seeds done is not set against other packings;
/// else every finished seed of each.
fn relative_error(
    alt: &[(u64, f64)],
    reference: &[(u64, f64)],
    paired: bool,
) -> Option<RelativeError> {
    if paired {
        let pairs: Vec<(f64, f64)> = alt
            .iter()
            .filter_map(|&(s, x)| {
                reference
                    .iter()
                    .find(|&&(t, _)| t == s)
                    .map(|&(_, y)| (x, y))
            })
            .collect();
        let a = MeanSem::of(&pairs.iter().map(|p| p.0).collect::<Vec<_>>())?;
        let r = MeanSem::of(&pairs.iter().map(|p| p.1).collect::<Vec<_>>())?;
        if r.mean == 0.0 {
            return None;
        }
        let diffs: Vec<f64> = pairs.iter().map(|(x, y)| x - y).collect();
        let noise = MeanSem::of(&diffs).and_then(|d| d.sem);
        return Some(RelativeError {
            value: a.mean,
            relative: (a.mean - r.mean) / r.mean.abs(),
            noise: noise.map(|n| n / r.mean.abs()),
        });
    }
    let a = MeanSem::of(&values(alt))?;
    let r = MeanSem::of(&values(reference))?;
    if r.mean == 0.0 {
        return None;
    }
    Some(RelativeError {
        value: a.mean,
        relative: (a.mean - r.mean) / r.mean.abs(),
        noise: a.sem.zip(r.sem).map(|(x, y)| x.hypot(y) / r.mean.abs()),
    })
}

fn cost(jobs: &[&StudyJob]) -> Option<Cost> {
    let done: Vec<&JobFigures> = jobs.iter().filter_map(|j| j.figures.as_ref()).collect();
    if done.is_empty() {
        return None;
    }
    let n = done.len() as f64;
    Some(Cost {
        wall_seconds_per_mm: done
            .iter()
            .map(|f| f.wall_seconds / (f.travel * 1e3))
            .sum::<f64>()
            / n,
        particle_steps: done
            .iter()
            .map(|f| f.integrated_particle_steps)
            .sum::<f64>()
            / n,
        particle_steps_per_mm: done
            .iter()
            .map(|f| f.integrated_particle_steps / (f.travel * 1e3))
            .sum::<f64>()
            / n,
    })
}

fn mean_of(jobs: &[&StudyJob], f: impl Fn(&JobFigures) -> Option<f64>) -> Option<f64> {
    MeanSem::of(&values(&per_seed(jobs, f))).map(|m| m.mean)
}

/// The study of the campaign `campaign` from its jobs: the base jobs are
/// the reference, each alternative a point. None without base jobs.
pub fn study(campaign: &str, jobs: &[StudyJob]) -> Option<Study> {
    let reference: Vec<&StudyJob> = jobs
        .iter()
        .filter(|j| j.role == Role::Base && j.state == JobState::Done)
        .collect();
    let any_base = jobs.iter().find(|j| j.role == Role::Base)?;
    let drag = |f: &JobFigures| f.drag_mean;
    let drag_std = |f: &JobFigures| f.drag_std;
    let z = |f: &JobFigures| f.z_mean;
    let rho = |f: &JobFigures| f.rho_mean;
    let n = |f: &JobFigures| f.nonrattlers_mean;
    let ref_drag = per_seed(&reference, drag);
    let reference_summary = Reference {
        numerics: any_base.config.numerics,
        seeds: reference.len(),
        planned_seeds: jobs.iter().filter(|j| j.role == Role::Base).count(),
        drag: MeanSem::of(&values(&ref_drag)),
        drag_std: MeanSem::of(&values(&per_seed(&reference, drag_std))),
        z: MeanSem::of(&values(&per_seed(&reference, z))),
        rho: MeanSem::of(&values(&per_seed(&reference, rho))),
        n: MeanSem::of(&values(&per_seed(&reference, n))),
        cost: cost(&reference),
        dt_network: mean_of(&reference, |f| f.dt_network),
    };

    let mut names: Vec<(AlternativeKind, String)> = Vec::new();
    for j in jobs {
        if let Role::Alternative { kind, name } = &j.role {
            if !names.iter().any(|(_, n)| n == name) {
                names.push((*kind, name.clone()));
            }
        }
    }
    let mut points: Vec<StudyPoint> = names
        .into_iter()
        .map(|(kind, name)| {
            let all: Vec<&StudyJob> = jobs
                .iter()
                .filter(|j| matches!(&j.role, Role::Alternative { name: n, .. } if *n == name))
                .collect();
            let done: Vec<&StudyJob> = all
                .iter()
                .copied()
                .filter(|j| j.state == JobState::Done)
                .collect();
            let unstable: Vec<&StudyJob> = all
                .iter()
                .copied()
                .filter(|j| j.state == JobState::Unstable)
                .collect();
            let paired = !kind.changes_scene();
            let err = |f: fn(&JobFigures) -> Option<f64>| {
                relative_error(&per_seed(&done, f), &per_seed(&reference, f), paired)
            };
            let sample = all[0];
            let dt_network = mean_of(&done, |f| f.dt_network);
            StudyPoint {
                name,
                kind,
                numerics: sample.config.numerics,
                scene: sample.scene_label.clone(),
                seeds: done.len(),
                planned_seeds: all.len(),
                unstable_seeds: unstable.len(),
                unstable: unstable.first().and_then(|j| j.error.clone()),
                cost: cost(&done),
                errors: Errors {
                    drag: err(drag),
                    drag_std: err(drag_std),
                    z: err(z),
                    rho: err(rho),
                    n: if kind.changes_scene() { None } else { err(n) },
                },
                dt_over_network: dt_network.map(|d| sample.config.numerics.dt / d),
                pareto: false,
            }
        })
        .collect();
    mark_pareto(&mut points, reference_summary.cost);
    Some(Study {
        campaign: campaign.to_string(),
        model: any_base.config.model,
        scene: any_base.scene_label.clone(),
        grains: any_base.config.scene.grain_count(),
        v0: any_base.config.v0,
        travel: any_base.config.travel,
        reference: reference_summary,
        points,
    })
}

/// Marks the points that no other point (nor the reference, whose error is
/// zero) beats in both cost (particle-steps per mm) and |error of ⟨F⟩|.
fn mark_pareto(points: &mut [StudyPoint], reference: Option<Cost>) {
    let key = |p: &StudyPoint| -> Option<(f64, f64)> {
        Some((p.cost?.particle_steps_per_mm, p.errors.drag?.relative.abs()))
    };
    let keys: Vec<Option<(f64, f64)>> = points.iter().map(key).collect();
    let mut others: Vec<(f64, f64)> = keys.iter().flatten().copied().collect();
    if let Some(c) = reference {
        others.push((c.particle_steps_per_mm, 0.0));
    }
    for (p, k) in points.iter_mut().zip(&keys) {
        p.pareto = match *k {
            Some((c, e)) => !others
                .iter()
                .any(|&(oc, oe)| oc <= c && oe <= e && (oc < c || oe < e)),
            None => false,
        };
    }
}

/// The studies shipped with grainsweep: `reports/accuracy/*/study.json`,
/// written by `grainsweep report --out` on the campaigns
/// `campaigns/accuracy-hold.json` and `campaigns/accuracy-reset.json`.
pub fn shipped() -> Vec<(Study, &'static str)> {
    static SHIPPED: std::sync::OnceLock<Vec<Study>> = std::sync::OnceLock::new();
    SHIPPED
        .get_or_init(|| {
            [
                include_str!("../reports/accuracy/hold/study.json"),
                include_str!("../reports/accuracy/reset/study.json"),
            ]
            .iter()
            .map(|text| serde_json::from_str(text).expect("a shipped study reads back"))
            .collect()
        })
        .iter()
        .map(|s| (s.clone(), "shipped"))
        .collect()
}

/// What [`AutoChoice::chosen`] says when no alternative was chosen.
pub const REFERENCE: &str = "reference";

/// What `numerics: "auto"` chose for a job, and the evidence: stored in the
/// job's row (`jobs.numerics_choice`) and shown by `check`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AutoChoice {
    /// The tolerance asked for on |error of ⟨F⟩|, relative.
    pub tolerance: f64,
    /// The static-friction reading the study holds for (the job's).
    pub reading: StaticFriction,
    /// The study's campaign and where it came from ("shipped" or "stored").
    pub study: String,
    /// Where the study was measured: scene, V0, travel.
    pub measured_on: String,
    /// The alternative chosen, or [`REFERENCE`] (a name a spec may not give
    /// an alternative).
    pub chosen: String,
    /// Its error of ⟨F⟩ against the reference (0 for the reference).
    pub drag_error: f64,
    /// The seed noise of that error (0 for the reference).
    pub drag_noise: f64,
    /// Its cost over the reference's, in particle-steps integrated per mm.
    pub cost_ratio: f64,
    /// Why the cheaper alternatives were not chosen, one line each.
    pub rejected: Vec<String>,
}

impl AutoChoice {
    /// One line for `check`.
    pub fn summary(&self) -> String {
        if self.chosen == REFERENCE {
            format!(
                "the reference numerics of {} (no alternative is both within {} % at 95 % confidence and cheaper)",
                self.study,
                self.tolerance * 100.0
            )
        } else {
            format!(
                "'{}' from {}: error of ⟨F⟩ {:+.1} % ± {:.1} % (seed noise), {:.2}× the reference's particle-steps per mm",
                self.chosen,
                self.study,
                self.drag_error * 100.0,
                self.drag_noise * 100.0,
                self.cost_ratio
            )
        }
    }
}

/// The cheapest numerics of `studies` for a job of model `model` whose
/// error of ⟨F⟩ stays within `tolerance` (relative) at about 95 %
/// confidence: |error| + 2 × noise ≤ tolerance, every seed finished and
/// none unstable, and not a change of the cell (the scene is the user's).
/// The first study whose model is the job's counts (the caller puts a
/// campaign's own stored study before the shipped ones). Applied to
/// `numerics`, it keeps their sampling, skin and travel settings.
pub fn choose(
    studies: &[(Study, &str)],
    model: &ModelVariants,
    tolerance: f64,
    numerics: &Numerics,
) -> Result<(Numerics, AutoChoice), String> {
    let Some((study, source)) = studies.iter().find(|(s, _)| s.model == *model) else {
        let have: Vec<String> = studies
            .iter()
            .map(|(s, src)| format!("{} ({src}, static_friction = {})", s.campaign, s.reading()))
            .collect();
        return Err(format!(
            "numerics auto: no accuracy study holds for this model ({}); the studies at hand are {}",
            serde_json::to_string(model).unwrap_or_default(),
            if have.is_empty() { "none".to_string() } else { have.join(", ") }
        ));
    };
    let reference_cost = study.reference.cost.map(|c| c.particle_steps_per_mm);
    if study.reference.seeds < study.reference.planned_seeds {
        return Err(format!(
            "numerics auto: the reference of {} has {} of its {} seeds finished",
            study.campaign, study.reference.seeds, study.reference.planned_seeds
        ));
    }
    let mut rejected = Vec::new();
    let mut candidates: Vec<(&StudyPoint, RelativeError, f64)> = Vec::new();
    for p in &study.points {
        let why = if !p.kind.auto_applies() {
            Some(format!(
                "a {} alternative, which auto does not apply",
                p.kind
            ))
        } else if p.unstable_seeds > 0 {
            Some(format!("unstable in {} seed(s)", p.unstable_seeds))
        } else if p.seeds < p.planned_seeds || p.seeds < 2 {
            Some(format!(
                "{} of {} seed(s) finished",
                p.seeds, p.planned_seeds
            ))
        } else {
            match (p.errors.drag, p.cost) {
                (Some(e), Some(c)) => match e.bound() {
                    Some(b) if b <= tolerance => {
                        candidates.push((p, e, c.particle_steps_per_mm));
                        None
                    }
                    Some(b) => Some(format!(
                        "error {:+.1} % ± {:.1} %: up to {:.1} %",
                        e.relative * 100.0,
                        e.noise.unwrap_or(0.0) * 100.0,
                        b * 100.0
                    )),
                    None => Some("no seed noise".to_string()),
                },
                _ => Some("no ⟨F⟩".to_string()),
            }
        };
        if let Some(why) = why {
            rejected.push(format!("'{}': {why}", p.name));
        }
    }
    candidates.sort_by(|a, b| a.2.total_cmp(&b.2));
    let measured_on = format!(
        "{}, V0 = {} mm/s, {} mm of travel",
        study.scene,
        study.v0 * 1e3,
        (study.travel * 1e3).round()
    );
    let mut base = AutoChoice {
        tolerance,
        reading: study.reading(),
        study: format!("{} ({source})", study.campaign),
        measured_on,
        chosen: REFERENCE.into(),
        drag_error: 0.0,
        drag_noise: 0.0,
        cost_ratio: 1.0,
        rejected,
    };
    let chosen = candidates
        .iter()
        .copied()
        .find(|&(_, _, c)| reference_cost.is_none_or(|r| c < r));
    for &(p, e, c) in &candidates {
        if chosen.is_some_and(|(q, _, _)| std::ptr::eq(p, q)) {
            continue;
        }
        let ratio = reference_cost.map_or(String::new(), |r| {
            format!(", {:.2}× the reference's cost", c / r)
        });
        base.rejected.push(format!(
            "'{}': within the tolerance (up to {:.1} %) but dearer{ratio}",
            p.name,
            e.bound().unwrap_or(0.0) * 100.0
        ));
    }
    let (alt, choice) = match chosen {
        None => (study.reference.numerics, base),
        Some((p, e, c)) => (
            p.numerics,
            AutoChoice {
                chosen: p.name.clone(),
                drag_error: e.relative,
                drag_noise: e.noise.unwrap_or(0.0),
                cost_ratio: reference_cost.map_or(1.0, |r| c / r),
                ..base
            },
        ),
    };
    let applied = Numerics {
        dt: alt.dt,
        law: alt.law,
        sleep: alt.sleep,
        stiffness_scale: alt.stiffness_scale,
        inertia_scale: alt.inertia_scale,
        ..*numerics
    };
    Ok((applied, choice))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::scene::Scene;

    fn config(seed: u64, dt: f64) -> SimConfig {
        SimConfig {
            scene: Scene::small(),
            coefficients: Default::default(),
            numerics: Numerics {
                dt,
                ..Numerics::default()
            },
            v0: 2.7e-3,
            travel: 10e-3,
            seed,
            model: ModelVariants::default(),
        }
    }

    fn job(role: Role, seed: u64, dt: f64, drag: f64, wall: f64) -> StudyJob {
        StudyJob {
            role,
            state: JobState::Done,
            config: config(seed, dt),
            scene_label: "small".into(),
            figures: Some(JobFigures {
                drag_mean: Some(drag),
                drag_std: Some(drag / 2.0),
                z_mean: Some(3.0),
                rho_mean: Some(0.05),
                nonrattlers_mean: Some(200.0),
                wall_seconds: wall,
                integrated_particle_steps: wall * 1e7,
                travel: 10e-3,
                dt_network: Some(3e-5),
            }),
            error: None,
        }
    }

    fn alt(kind: AlternativeKind, name: &str) -> Role {
        Role::Alternative {
            kind,
            name: name.into(),
        }
    }

    /// A reference of three seeds and three alternatives: one that follows
    /// the reference seed by seed at a third of its cost, one 30 % off,
    /// one unstable.
    fn jobs() -> Vec<StudyJob> {
        let reference = [0.10, 0.14, 0.12];
        let mut out = Vec::new();
        for (s, &f) in reference.iter().enumerate() {
            out.push(job(Role::Base, s as u64 + 1, 3.2e-6, f, 100.0));
        }
        let close = alt(AlternativeKind::TimeStep, "dt 1e-5");
        for (s, &f) in reference.iter().enumerate() {
            let shift = [1.004, 0.998, 1.001][s];
            out.push(job(close.clone(), s as u64 + 1, 1e-5, f * shift, 30.0));
        }
        let far = alt(AlternativeKind::Stiffness, "soft");
        for (s, &f) in reference.iter().enumerate() {
            out.push(job(far.clone(), s as u64 + 1, 3e-5, f * 0.7, 10.0));
        }
        let broken = alt(AlternativeKind::TimeStep, "dt 4e-5");
        for s in 1..=3 {
            out.push(StudyJob {
                state: JobState::Unstable,
                figures: None,
                error: Some("chatter: use dt <= 1.6e-5 s".into()),
                ..job(broken.clone(), s, 4e-5, 0.0, 0.0)
            });
        }
        out
    }

    #[test]
    fn errors_are_paired_by_seed_and_the_front_is_marked() {
        let s = study("t", &jobs()).unwrap();
        assert_eq!(s.reference.seeds, 3);
        let r = s.reference.drag.unwrap();
        assert!((r.mean - 0.12).abs() < 1e-12);
        assert!((r.sem.unwrap() - (0.0004f64 * 2.0 / 2.0 / 3.0).sqrt()).abs() < 1e-12);
        let close = &s.points[0];
        let e = close.errors.drag.unwrap();
        // Paired: the seed-to-seed scatter of 17 % cancels; what is left is
        // the scatter of the per-seed shifts.
        let diffs = [0.10 * 0.004, 0.14 * -0.002, 0.12 * 0.001];
        let d = MeanSem::of(&diffs).unwrap();
        assert!((e.relative - d.mean / 0.12).abs() < 1e-12);
        assert!((e.noise.unwrap() - d.sem.unwrap() / 0.12).abs() < 1e-12);
        assert!(e.noise.unwrap() < 0.01 && r.sem.unwrap() / r.mean > 0.09);
        assert_eq!(e.within_noise(), Some(true));
        let far = &s.points[1];
        assert!((far.errors.drag.unwrap().relative + 0.3).abs() < 1e-12);
        assert_eq!(far.errors.drag.unwrap().within_noise(), Some(false));
        let broken = &s.points[2];
        assert_eq!((broken.seeds, broken.unstable_seeds), (0, 3));
        assert!(broken.errors.drag.is_none());
        assert!(close.pareto && far.pareto && !broken.pareto);
        assert_eq!(close.cost.unwrap().wall_seconds_per_mm, 3.0);
        assert_eq!(close.cost.unwrap().particle_steps_per_mm, 3.0e7);
        assert!((close.dt_over_network.unwrap() - 1e-5 / 3e-5).abs() < 1e-15);
    }

    #[test]
    fn a_point_with_fewer_seeds_is_compared_on_the_seeds_it_has() {
        let mut all = jobs();
        let partial = alt(AlternativeKind::Law, "one seed");
        all.push(job(partial, 2, 3.2e-6, 0.14 * 1.1, 60.0));
        let s = study("t", &all).unwrap();
        let p = s.points.iter().find(|p| p.name == "one seed").unwrap();
        let e = p.errors.drag.unwrap();
        assert!(
            (e.relative - 0.1).abs() < 1e-12,
            "against seed 2's 0.14, not the mean 0.12"
        );
        assert_eq!(e.noise, None, "one pair: no noise");
    }

    #[test]
    fn a_dearer_and_farther_point_is_off_the_front() {
        let mut all = jobs();
        let worse = alt(AlternativeKind::Law, "worse");
        for s in 1..=3 {
            all.push(job(worse.clone(), s, 3.2e-6, 0.09, 60.0));
        }
        let s = study("t", &all).unwrap();
        let p = s.points.iter().find(|p| p.name == "worse").unwrap();
        assert!(!p.pareto, "'dt 1e-5' is cheaper and closer");
    }

    #[test]
    fn auto_takes_the_cheapest_point_whose_error_bound_is_within_the_tolerance() {
        let s = study("t", &jobs()).unwrap();
        let studies = [(s, "shipped")];
        let model = ModelVariants::default();
        let asked = Numerics {
            sample_interval: 0.2e-3,
            ..Numerics::default()
        };
        let (n, c) = choose(&studies, &model, 0.02, &asked).unwrap();
        assert_eq!(c.chosen, "dt 1e-5");
        assert_eq!(n.dt, 1e-5);
        assert_eq!(n.sample_interval, 0.2e-3, "the spec's sampling is kept");
        assert!((c.cost_ratio - 0.3).abs() < 1e-12);
        assert!(c
            .rejected
            .iter()
            .any(|r| r.starts_with("'soft': error -30.0 %")));
        assert!(c
            .rejected
            .iter()
            .any(|r| r.starts_with("'dt 4e-5': unstable")));
        // 30 % off is within a tolerance of 0.5: the cheaper one wins.
        let (n, c) = choose(&studies, &model, 0.5, &asked).unwrap();
        assert_eq!((c.chosen.as_str(), n.dt), ("soft", 3e-5));
        // Nothing is within 0.01 % at 95 %: the reference.
        let (n, c) = choose(&studies, &model, 1e-4, &asked).unwrap();
        assert_eq!((c.chosen.as_str(), n.dt), ("reference", 3.2e-6));
        assert!(c.summary().contains("no alternative"));
        // No study for the other reading: an error that says which exist.
        let mut reset = model;
        reset.static_friction = StaticFriction::Reset;
        let e = choose(&studies, &reset, 0.02, &asked).unwrap_err();
        assert!(e.contains("static_friction = hold"), "{e}");
    }

    #[test]
    fn a_study_round_trips_through_json() {
        let s = study("t", &jobs()).unwrap();
        let text = serde_json::to_string(&s).unwrap();
        let back: Study = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
    }
}
