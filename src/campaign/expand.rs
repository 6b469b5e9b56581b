//! Expansion of a spec into jobs with stable ids.
//!
//! A job's id is a hash of the canonical JSON of its fully resolved
//! [`SimConfig`] and the engine's model version: the same parameters give the
//! same id in every spec and every run, and any change of a parameter (or of
//! the engine's physics) gives a new one, so results are never reused for
//! parameters they were not computed with.

use super::spec::CampaignSpec;
use crate::accuracy::{self, AutoChoice, Study};
use crate::domain::{Coefficient, Role};
use crate::engine::scene::{Coefficients, Numerics, Scene, SimConfig};
use crate::engine::variants::ModelVariants;
use crate::engine::MODEL_VERSION;
use crate::store::{Membership, NewJob};

/// One job of a campaign and the roles it plays there.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Stable id (16 hex digits).
    pub id: String,
    /// The resolved configuration.
    pub config: SimConfig,
    /// Its canonical JSON.
    pub config_json: String,
    /// The label of its scene ('small', 'paper', 'scaled 200 mm').
    pub scene_label: String,
    /// Why the campaign holds it (a base point may also be a level of a coefficient).
    pub roles: Vec<Membership>,
    /// What `numerics: "auto"` chose for it, and on what evidence.
    pub numerics_choice: Option<AutoChoice>,
}

/// The stable id of a configuration under this engine's model version.
pub fn job_id(config_json: &str) -> String {
    id_of(MODEL_VERSION, config_json)
}

/// The id of `config_json` under `model_version`: 64-bit FNV-1a of
/// "MODEL_VERSION\nCONFIG_JSON" through the SplitMix64 finaliser, in 16 hex
/// digits. Every user's database stores these ids: not a bit may change.
fn id_of(model_version: &str, config_json: &str) -> String {
    use std::hash::Hasher;
    let mut fnv = fnv::FnvHasher::default();
    fnv.write(model_version.as_bytes());
    fnv.write(b"\n");
    fnv.write(config_json.as_bytes());
    // FNV-1a mixes the last bytes poorly; the SplitMix64 finaliser spreads
    // them over the whole id, so that neighbouring jobs get unlike ids.
    let mut z = fnv.finish();
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    format!("{:016x}", z ^ (z >> 31))
}

/// A variation of the base point: its role, the coefficients changed, the
/// model, and for an alternative its own numerics and scene.
struct Variation {
    role: Role,
    changes: Vec<(Coefficient, f64)>,
    model: ModelVariants,
    numerics: Option<Numerics>,
    scene: Option<(String, Scene)>,
}

fn variations(spec: &CampaignSpec) -> Vec<Variation> {
    let coefficient = |key: &str| Coefficient::parse(key).expect("validated key");
    let mut out = vec![Variation {
        role: Role::Base,
        changes: Vec::new(),
        model: spec.model,
        numerics: None,
        scene: None,
    }];
    for (key, levels) in &spec.sweep.one_at_a_time {
        for &level in levels {
            out.push(Variation {
                role: Role::OneAtATime {
                    coefficient: coefficient(key),
                    level,
                },
                changes: vec![(coefficient(key), level)],
                model: spec.model,
                numerics: None,
                scene: None,
            });
        }
    }
    // Cartesian product of the grid axes, the last axis varying fastest.
    let mut points: Vec<Vec<(Coefficient, f64)>> = vec![Vec::new()];
    for (key, levels) in &spec.sweep.grid {
        let axis = coefficient(key);
        points = points
            .into_iter()
            .flat_map(|p| {
                levels.iter().map(move |&l| {
                    let mut q = p.clone();
                    q.push((axis, l));
                    q
                })
            })
            .collect();
    }
    if !spec.sweep.grid.is_empty() {
        for p in points {
            out.push(Variation {
                role: Role::Grid { point: p.clone() },
                changes: p,
                model: spec.model,
                numerics: None,
                scene: None,
            });
        }
    }
    // Each model variant one at a time against the base model.
    for (key, names) in &spec.sweep.variants {
        for name in names {
            let mut model = spec.model;
            model.set(key, name).expect("validated option");
            out.push(Variation {
                role: Role::Variant {
                    option: key.clone(),
                    choice: name.clone(),
                },
                changes: Vec::new(),
                model,
                numerics: None,
                scene: None,
            });
        }
    }
    for alt in &spec.sweep.alternatives {
        out.push(Variation {
            role: Role::Alternative {
                kind: alt.kind,
                name: alt.name.clone(),
            },
            changes: Vec::new(),
            model: spec.model,
            numerics: Some(alt.numerics),
            scene: alt
                .scene
                .as_ref()
                .map(|c| (c.label.clone(), c.scene.clone())),
        });
    }
    out
}

/// Every job of the spec, base points first; jobs with equal parameters are
/// merged. `numerics: "auto"` chooses from the studies shipped with grainsweep.
pub fn expand(spec: &CampaignSpec) -> Vec<Job> {
    expand_with(spec, &crate::accuracy::shipped())
}

/// [`expand`], with `numerics: "auto"` choosing from `studies` (the first
/// that holds for a job's model counts: put a campaign's stored studies
/// before the shipped ones).
pub fn expand_with(spec: &CampaignSpec, studies: &[(Study, &str)]) -> Vec<Job> {
    let mut jobs: Vec<Job> = Vec::new();
    for variation in variations(spec) {
        let mut coefficients = spec.coefficients;
        for (k, v) in &variation.changes {
            *coefficients.get_mut(k.key()).expect("a coefficient") = *v;
        }
        // The base and its coefficient and model variations cross the dt and
        // law axes; an alternative brings its own numerics.
        let numerics_list: Vec<Numerics> = match variation.numerics {
            Some(n) => vec![n],
            None => spec
                .sweep
                .laws
                .iter()
                .flat_map(|&law| {
                    spec.sweep.dts.iter().map(move |&dt| Numerics {
                        dt,
                        law,
                        ..spec.numerics
                    })
                })
                .collect(),
        };
        let (scene_label, scene) = variation
            .scene
            .clone()
            .unwrap_or_else(|| (spec.scene.label.clone(), spec.scene.scene.clone()));
        for &numerics in &numerics_list {
            let (numerics, numerics_choice) = match spec.auto {
                None => (numerics, None),
                Some(auto) => {
                    let (n, c) =
                        accuracy::choose(studies, &variation.model, auto.tolerance, &numerics)
                            .expect("the spec's validation found a study for every model");
                    (n, Some(c))
                }
            };
            for &v0 in &spec.sweep.velocities {
                for &seed in &spec.sweep.seeds {
                    let config = SimConfig {
                        scene: scene.clone(),
                        coefficients,
                        numerics,
                        v0,
                        travel: spec.travel,
                        seed,
                        model: variation.model,
                    };
                    let config_json = serde_json::to_string(&config).expect("a config serialises");
                    let id = job_id(&config_json);
                    let role = Membership {
                        job_id: id.clone(),
                        role: variation.role.clone(),
                    };
                    match jobs.iter_mut().find(|j| j.id == id) {
                        Some(j) => {
                            if !j.roles.contains(&role) {
                                j.roles.push(role);
                            }
                        }
                        None => jobs.push(Job {
                            id,
                            config,
                            config_json,
                            scene_label: scene_label.clone(),
                            roles: vec![role],
                            numerics_choice: numerics_choice.clone(),
                        }),
                    }
                }
            }
        }
    }
    jobs
}

impl Job {
    /// The row the store keeps for this job.
    pub fn row(&self) -> NewJob {
        let c = &self.config;
        let mut coefficients = [0.0; 10];
        for (slot, key) in coefficients.iter_mut().zip(Coefficients::KEYS) {
            *slot = c.coefficients.get(key).expect("known key");
        }
        NewJob {
            id: self.id.clone(),
            config_json: self.config_json.clone(),
            scene: self.scene_label.clone(),
            grains: c.scene.grain_count() as u64,
            v0: c.v0,
            travel: c.travel,
            seed: c.seed,
            dt: c.numerics.dt,
            law: c.numerics.law.name().to_string(),
            coefficients,
            total_steps: c.run_steps(),
            numerics_choice: self
                .numerics_choice
                .as_ref()
                .map(|c| serde_json::to_string(c).expect("a choice serialises"))
                .unwrap_or_default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::spec::parse;
    use crate::engine::contact_law::ContactLaw;

    fn spec(sweep: &str) -> CampaignSpec {
        parse(
            &format!(r#"{{"name": "t", "scene": "small", "travel_mm": 2, "sweep": {sweep}}}"#),
            "t",
        )
        .unwrap()
    }

    /// Ids are stored in every database: this one was computed by the
    /// hand-written FNV-1a that the fnv crate replaced.
    #[test]
    fn a_known_id_is_pinned() {
        assert_eq!(
            id_of("grainsweep-model-test", r#"{"v0":0.0027}"#),
            "8709036ed6b74272"
        );
    }

    #[test]
    fn counts_and_stable_ids() {
        let s = spec(
            r#"{"velocities_mm_s": [1, 2], "seeds": [1, 2, 3], "one_at_a_time": {"mu_gg": [0.6, 1.2, 1.8]}}"#,
        );
        let jobs = expand(&s);
        // base (2 v × 3 seeds) + 3 levels × 6, but mu_gg = 1.2 is the base point.
        assert_eq!(jobs.len(), 6 + 2 * 6);
        let base_level = jobs.iter().filter(|j| j.roles.len() == 2).count();
        assert_eq!(
            base_level, 6,
            "the base jobs are also the 1.2 level of mu_gg"
        );
        let again = expand(&s);
        assert_eq!(
            jobs.iter().map(|j| &j.id).collect::<Vec<_>>(),
            again.iter().map(|j| &j.id).collect::<Vec<_>>()
        );
        let other = spec(r#"{"velocities_mm_s": [1, 2.5], "seeds": [1, 2, 3]}"#);
        let ids: Vec<_> = expand(&other).into_iter().map(|j| j.id).collect();
        assert_eq!(
            ids.iter()
                .filter(|id| jobs.iter().any(|j| &&j.id == id))
                .count(),
            3,
            "only V0 = 1 mm/s is shared"
        );
    }

    #[test]
    fn alternatives_cross_the_seeds_and_keep_the_base_ids() {
        let plain = spec(r#"{"velocities_mm_s": [1], "seeds": [1, 2, 3, 4]}"#);
        let with = spec(
            r#"{"velocities_mm_s": [1], "seeds": [1, 2, 3, 4],
                "alternatives": {"hooke": {"numerics": {"law": "hooke"}},
                                 "cell": {"scene": {"box_side_mm": 100}}}}"#,
        );
        let base: Vec<_> = expand(&plain).into_iter().map(|j| j.id).collect();
        let jobs = expand(&with);
        assert_eq!(
            jobs.len(),
            base.len() + 2 * 4,
            "each alternative: 2 V0 x 2 seeds"
        );
        assert_eq!(
            jobs.iter()
                .take(base.len())
                .map(|j| &j.id)
                .collect::<Vec<_>>(),
            base.iter().collect::<Vec<_>>(),
            "the base jobs keep their ids"
        );
        let hooke: Vec<_> = jobs
            .iter()
            .filter(
                |j| matches!(&j.roles[0].role, Role::Alternative { name, .. } if name == "hooke"),
            )
            .collect();
        assert_eq!(hooke.len(), 4);
        assert!(hooke
            .iter()
            .all(|j| j.config.numerics.law == ContactLaw::Hooke && j.config.numerics.dt == 3.2e-6));
        let cell: Vec<_> = jobs
            .iter()
            .filter(|j| j.scene_label == "scaled 100 mm")
            .collect();
        assert_eq!(cell.len(), 4);
        assert!(cell.iter().all(|j| j.row().scene == "scaled 100 mm"));
    }

    #[test]
    fn a_grid_is_a_cartesian_product() {
        let s = spec(
            r#"{"velocities_mm_s": [1], "seeds": [1], "grid": {"mu_gi": [1, 2, 3], "e_gi": [0.5, 0.9]}}"#,
        );
        let jobs = expand(&s);
        assert_eq!(jobs.len(), 1 + 6);
        assert!(jobs
            .iter()
            .skip(1)
            .all(|j| matches!(&j.roles[0].role, Role::Grid { point } if point.len() == 2)));
    }
}
