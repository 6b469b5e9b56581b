//! Campaign specs: JSON in, a validated [`CampaignSpec`] out.
//!
//! Three steps. The text is parsed as a JSON document (a syntax error
//! reports its line and column). serde reads the document into the raw spec
//! (`raw::SpecRaw` and the structs under it), which declares the keys and the
//! shape of every value; each key is read on its own (`raw::Field`), so that a
//! value of the wrong shape or an unknown key spoils nothing else. One
//! validation pass then turns the raw spec into a [`CampaignSpec`], checking
//! ranges and consistency. Every problem, of shape or of range, is reported
//! together with its JSON path and the fix.
//!
//! ```json
//! {
//!   "name": "quick",
//!   "description": "optional text",
//!   "scene": "small" | "paper" | {"box_side_mm": 120, "packing_fraction": 0.76,
//!             "intruder_start_mm": -40, "intruder_end_mm": 40, "roi_half_width_mm": 24}
//!            | {"base": "paper", "roi_half_width_mm": 160} (a named scene, changed),
//!   "travel_mm": 10,
//!   "coefficients": {"mu_gg": 1.2, ...},
//!   "model": {"static_friction": "hold" | "reset", "plate_torque": "off" | "on" | "static",
//!             "tangential_stiffness": "mindlin" | "printed",
//!             "restitution": "printed" | "linear", "coulomb": "spring" | "spring_damping"},
//!   "numerics": {"dt": 3.2e-6, "law": "cylinder", "sample_interval_mm": 0.1,
//!                "skin_mm": 0.5, "checkpoint_seconds": 60,
//!                "checkpoint_steps": 2000 (tests: by steps instead of wall time),
//!                "sleep_spin": 0, "wake_force": 0,
//!                "stiffness_scale": 1, "inertia_scale": 1, "full_travel": false},
//!   "sweep": {"velocities_mm_s": [1.0, 2.7], "seeds": [1, 2],
//!             "one_at_a_time": {"mu_gg": [0.6, 1.8]},
//!             "grid": {"mu_gi": [1.2, 2.4], "e_gi": [0.5, 0.9]},
//!             "dt": [3.2e-6, 1e-5], "laws": ["cylinder", "hooke"],
//!             "variants": {"static_friction": ["reset"], "plate_torque": ["on"]}}
//! }
//! ```

use crate::domain::AlternativeKind;
use crate::engine::contact_law::ContactLaw;
use crate::engine::scene::{coefficient_value_problem, Coefficients, Numerics, Scene, SimConfig};
use crate::engine::variants::ModelVariants;
use raw::{
    AlternativeRaw, Field, Keyed, Number, NumericsRaw, NumericsSection, SceneRaw, SpecRaw, Text,
    RUNNER_KEYS,
};
use serde::Serialize;
use serde_json::Value;

/// Everything wrong with a spec.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: {} problem(s):\n  - {}", .problems.len(), .problems.join("\n  - "))]
pub struct SpecError {
    /// The file or name the spec came from.
    pub source_name: String,
    /// One message per problem, each starting with its JSON path.
    pub problems: Vec<String>,
}

/// The scene of a spec.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneChoice {
    /// 'small', 'paper' or 'scaled NNN mm'.
    pub label: String,
    /// The resolved scene.
    pub scene: Scene,
}

/// A validated campaign spec. Lengths in m, speeds in m/s.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignSpec {
    /// Campaign name (letters, digits, '-', '_', '.').
    pub name: String,
    /// Free text.
    pub description: String,
    /// The scene.
    pub scene: SceneChoice,
    /// Travel of every job [m].
    pub travel: f64,
    /// Base coefficients.
    pub coefficients: Coefficients,
    /// Base numerics.
    pub numerics: Numerics,
    /// The model variants of every job but the `variant` ones (default: docs/model.md's readings).
    #[serde(skip_serializing_if = "ModelVariants::is_default")]
    pub model: ModelVariants,
    /// Wall time between two checkpoints of a running job [s].
    pub checkpoint_seconds: f64,
    /// Steps between two checkpoints of a running job, in place of the wall
    /// time (for tests: a checkpoint at the same steps on any machine).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint_steps: Option<u64>,
    /// The sweep.
    pub sweep: Sweep,
    /// `numerics: {"auto": ...}`: each job's numerics chosen from an
    /// accuracy study (docs/model.md, "Speed against accuracy").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub auto: Option<AutoNumerics>,
}

/// What `numerics: {"auto": {"tolerance": 0.02}}` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AutoNumerics {
    /// The largest error of ⟨F⟩ accepted, relative, at about 95 % confidence.
    pub tolerance: f64,
}

/// What varies across the jobs of a campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sweep {
    /// Intruder speeds [m/s].
    pub velocities: Vec<f64>,
    /// Packing seeds.
    pub seeds: Vec<u64>,
    /// One-at-a-time levels: (coefficient, values), in key order.
    pub one_at_a_time: Vec<(String, Vec<f64>)>,
    /// Grid axes: (coefficient, values), in key order; every combination is a job.
    pub grid: Vec<(String, Vec<f64>)>,
    /// Time steps [s] (the base Δt alone when not swept).
    pub dts: Vec<f64>,
    /// Contact laws (the base law alone when not swept).
    pub laws: Vec<ContactLaw>,
    /// Model variants one at a time against the base: (option key, option names).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub variants: Vec<(String, Vec<String>)>,
    /// Named alternatives of the numerics (or the cell), one at a time
    /// against the base numerics, in name order; each crosses the
    /// velocities and seeds only (not the dt and laws axes).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub alternatives: Vec<Alternative>,
}

/// One named alternative of the numerics: the base numerics with some
/// settings changed, or another cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alternative {
    /// Its name in the spec (the key of `sweep.alternatives`).
    pub name: String,
    /// What it changes.
    pub kind: AlternativeKind,
    /// The numerics it runs with.
    pub numerics: Numerics,
    /// Its cell, when it changes the scene.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scene: Option<SceneChoice>,
}

/// Default wall time between checkpoints [s].
pub const DEFAULT_CHECKPOINT_SECONDS: f64 = 60.0;

mod raw;

// ---------------------------------------------------------------------------
// The validation pass: the raw spec to a `CampaignSpec`, every problem with
// its path.
// ---------------------------------------------------------------------------

/// Collects problems while checking the raw spec.
struct Check {
    problems: Vec<String>,
}

/// `path` with a path inside its value ("" or ".key" or "[2]") appended.
fn at(path: &str, inside: &str) -> String {
    if path.is_empty() {
        inside.trim_start_matches('.').to_string()
    } else {
        format!("{path}{inside}")
    }
}

fn join(path: &str, key: &str) -> String {
    at(path, &format!(".{key}"))
}

impl Check {
    fn problem(&mut self, path: &str, message: impl std::fmt::Display) {
        self.problems.push(format!("{path}: {message}"));
    }

    /// The value of `f` at `path`, its shape problems and unknown keys reported.
    fn get<'a, T>(&mut self, f: &'a Field<T>, path: &str) -> Option<&'a T> {
        self.get_only(f, path, f.known)
    }

    /// As [`Check::get`], for an object that takes only the keys `allowed`
    /// of its struct's: the others are reported as unknown too.
    fn get_only<'a, T>(&mut self, f: &'a Field<T>, path: &str, allowed: &[&str]) -> Option<&'a T> {
        for key in f.keys.iter().chain(&f.unknown) {
            if !allowed.contains(&key.as_str()) {
                self.problem(
                    &join(path, key),
                    format!("unknown field (expected one of: {})", allowed.join(", ")),
                );
            }
        }
        for (inside, message) in &f.problems {
            self.problem(&at(path, inside), message);
        }
        f.value.as_ref()
    }

    /// As [`Check::get`], and a problem `missing: {what}` when not given.
    fn required<'a, T>(&mut self, f: &'a Field<T>, path: &str, what: &str) -> Option<&'a T> {
        if !f.given {
            self.problem(path, format!("missing: {what}"));
        }
        self.get(f, path)
    }

    fn positive(&mut self, x: f64, path: &str, unit: &str) -> Option<f64> {
        if x > 0.0 {
            Some(x)
        } else {
            self.problem(path, format!("{x} must be positive ({unit})"));
            None
        }
    }

    fn non_negative(&mut self, x: f64, path: &str, unit: &str) -> Option<f64> {
        if x >= 0.0 {
            Some(x)
        } else {
            self.problem(path, format!("{x} must be 0 or more ({unit})"));
            None
        }
    }

    /// The number of `f` if given, positive.
    fn positive_field(&mut self, f: &Field<Number>, path: &str, unit: &str) -> Option<f64> {
        let x = self.get(f, path)?.0;
        self.positive(x, path, unit)
    }

    /// The list of `f` if given: non-empty, each element checked by `item`,
    /// none twice.
    fn list<T, U: PartialEq + std::fmt::Debug>(
        &mut self,
        f: &Field<Vec<T>>,
        path: &str,
        what: &str,
        mut item: impl FnMut(&mut Check, &T, &str) -> Option<U>,
    ) -> Option<Vec<U>> {
        if !f.given {
            return None;
        }
        // A list without a value is wrong at its root: not a list.
        let Some(items) = &f.value else {
            let message = format!("expected a list of {what}, found {}", f.found);
            self.problem(path, message);
            return None;
        };
        // Every element of the wrong shape is reported, and the range of
        // every other checked.
        self.get(f, path);
        if items.is_empty() && f.dropped.is_empty() {
            self.problem(
                path,
                format!("the list is empty: give at least one of {what}"),
            );
            return None;
        }
        let mut out = Vec::new();
        let mut ok = f.dropped.is_empty();
        let indices = (0..).filter(|k| !f.dropped.contains(k));
        for (k, x) in indices.zip(items) {
            let p = format!("{path}[{k}]");
            match item(self, x, &p) {
                Some(t) if out.contains(&t) => {
                    self.problem(&p, format!("{t:?} appears twice"));
                    ok = false;
                }
                Some(t) => out.push(t),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// The entries of the object of `f` if given (`what` it should be);
    /// with `keys`, the other keys are reported as unknown and left out.
    fn keyed<'a, T>(
        &mut self,
        f: &'a Field<Keyed<T>>,
        path: &str,
        what: &str,
        keys: Option<&[&str]>,
    ) -> Vec<(&'a str, &'a Field<T>)> {
        let Some(map) = &f.value else {
            // An object of fields fails only when it is not an object.
            if f.given {
                self.problem(path, format!("expected {what}, found {}", f.found));
            }
            return Vec::new();
        };
        let mut out = Vec::new();
        for (key, value) in map {
            match keys {
                Some(keys) if !keys.contains(&key.as_str()) => self.problem(
                    &join(path, key),
                    format!("unknown field (expected one of: {})", keys.join(", ")),
                ),
                _ => out.push((key.as_str(), value)),
            }
        }
        out
    }
}

fn coefficient_level(c: &mut Check, key: &str, x: f64, path: &str) -> Option<f64> {
    let kind = Coefficients::kind(key)?;
    if let Some(m) = coefficient_value_problem(kind, x) {
        c.problem(path, m);
        return None;
    }
    Some(x)
}

/// Coefficient axes of `one_at_a_time` or `grid`: key → list of levels.
fn coefficient_axes(
    c: &mut Check,
    f: &Field<Keyed<Vec<Number>>>,
    path: &str,
) -> Vec<(String, Vec<f64>)> {
    let mut out = Vec::new();
    for (key, levels) in c.keyed(f, path, "an object", Some(&Coefficients::KEYS)) {
        let p = join(path, key);
        if let Some(values) = c.list(levels, &p, "coefficient values", |c, x, p| {
            coefficient_level(c, key, x.0, p)
        }) {
            out.push((key.to_string(), values));
        }
    }
    out
}

/// The `model` section: option key → option name.
fn model(c: &mut Check, f: &Field<Keyed<Text>>) -> ModelVariants {
    let mut m = ModelVariants::default();
    for (key, name) in c.keyed(f, "model", "an object", Some(&ModelVariants::KEYS)) {
        let p = join("model", key);
        if let Some(name) = c.get(name, &p) {
            if let Err(e) = m.set(key, &name.0) {
                c.problem(&p, e);
            }
        }
    }
    m
}

/// `sweep.variants`: option key → list of option names, each a variant of the base.
fn variant_axes(c: &mut Check, f: &Field<Keyed<Vec<Text>>>) -> Vec<(String, Vec<String>)> {
    let path = "sweep.variants";
    let mut out = Vec::new();
    for (key, names) in c.keyed(f, path, "an object", Some(&ModelVariants::KEYS)) {
        let p = join(path, key);
        if let Some(list) =
            c.list(
                names,
                &p,
                "option names",
                |c, name, p| match ModelVariants::default().set(key, &name.0) {
                    Ok(()) => Some(name.0.clone()),
                    Err(e) => {
                        c.problem(p, e);
                        None
                    }
                },
            )
        {
            out.push((key.to_string(), list));
        }
    }
    out
}

/// Sets the fields of `numerics` that `raw` (a numerics object at `path`) gives.
fn numerics_overrides(c: &mut Check, raw: &NumericsRaw, path: &str, numerics: &mut Numerics) {
    let at = |key: &str| join(path, key);
    if let Some(x) = c.positive_field(
        &raw.stiffness_scale,
        &at("stiffness_scale"),
        "factor on the grains' E; 1 is unscaled",
    ) {
        numerics.stiffness_scale = x;
    }
    if let Some(x) = c.positive_field(
        &raw.inertia_scale,
        &at("inertia_scale"),
        "factor on the masses, g / it; 1 is unscaled",
    ) {
        numerics.inertia_scale = x;
    }
    if let Some(x) = c.positive_field(&raw.dt, &at("dt"), "s") {
        numerics.dt = x;
    }
    if let Some(l) = c.get(&raw.law, &at("law")) {
        numerics.law = l.0;
    }
    if let Some(x) = c.positive_field(&raw.sample_interval_mm, &at("sample_interval_mm"), "mm") {
        numerics.sample_interval = x * 1e-3;
    }
    if let Some(x) = c.positive_field(&raw.skin_mm, &at("skin_mm"), "mm") {
        numerics.skin = x * 1e-3;
    }
    let p = at("sleep_spin");
    if let Some(x) = c
        .get(&raw.sleep_spin, &p)
        .and_then(|x| c.non_negative(x.0, &p, "rad/s; 0 is exact"))
    {
        numerics.sleep.spin = x;
    }
    let p = at("wake_force");
    if let Some(x) = c
        .get(&raw.wake_force, &p)
        .and_then(|x| c.non_negative(x.0, &p, "N; 0 is exact"))
    {
        numerics.sleep.wake_force = x;
    }
    if let Some(b) = c.get(&raw.full_travel, &at("full_travel")) {
        numerics.full_travel = b.0;
    }
}

/// The named alternatives of `sweep.alternatives`: each an object with
/// `numerics` (settings changed from the base numerics) and/or `scene` (a
/// whole scene, as the top-level key).
fn alternatives(
    c: &mut Check,
    f: &Field<Keyed<AlternativeRaw>>,
    base: &Numerics,
) -> Vec<Alternative> {
    let path = "sweep.alternatives";
    let mut out = Vec::new();
    for (name, alt) in c.keyed(f, path, "an object of named alternatives", None) {
        let p = join(path, name);
        if name.is_empty() {
            c.problem(&p, "an alternative needs a name");
            continue;
        }
        if name == crate::accuracy::REFERENCE {
            c.problem(
                &p,
                "'reference' names the base of a study; give the alternative another name",
            );
            continue;
        }
        let Some(alt) = c.get(alt, &p) else {
            continue;
        };
        let np = join(&p, "numerics");
        let unchanged = NumericsRaw::default();
        // An alternative changes the engine's numerics, not the runner's.
        let engine_keys: Vec<&str> = (alt.numerics.known.iter().copied())
            .filter(|k| !RUNNER_KEYS.contains(k))
            .collect();
        let n = c
            .get_only(&alt.numerics, &np, &engine_keys)
            .unwrap_or(&unchanged);
        let mut numerics = *base;
        numerics_overrides(c, n, &np, &mut numerics);
        let scene = alt
            .scene
            .given
            .then(|| scene(c, &alt.scene, &join(&p, "scene")))
            .flatten();
        let kind = if alt.scene.given {
            AlternativeKind::Cell
        } else if n.stiffness_scale.given {
            AlternativeKind::Stiffness
        } else if n.inertia_scale.given {
            AlternativeKind::Inertia
        } else if n.sleep_spin.given || n.wake_force.given {
            AlternativeKind::Sleep
        } else if n.law.given {
            AlternativeKind::Law
        } else if n.dt.given {
            AlternativeKind::TimeStep
        } else {
            AlternativeKind::Other
        };
        let keys = alt.numerics.keys.len() + alt.numerics.unknown.len();
        if keys == 0 && !alt.scene.given {
            c.problem(&p, "changes nothing: give numerics settings or a scene");
            continue;
        }
        for problem in numerics.problems() {
            c.problem(&p, problem);
        }
        if alt.scene.given && scene.is_none() {
            continue;
        }
        out.push(Alternative {
            name: name.to_string(),
            kind,
            numerics,
            scene,
        });
    }
    out
}

/// The settings `auto` chooses; a spec that asks for `auto` leaves them out.
fn auto_numerics(c: &mut Check, raw: &NumericsRaw) -> Option<AutoNumerics> {
    let path = "numerics.auto";
    let auto = c.get(&raw.auto, path)?;
    let chosen = [
        ("dt", raw.dt.given),
        ("law", raw.law.given),
        ("sleep_spin", raw.sleep_spin.given),
        ("wake_force", raw.wake_force.given),
        ("stiffness_scale", raw.stiffness_scale.given),
        ("inertia_scale", raw.inertia_scale.given),
    ];
    for (key, given) in chosen {
        if given {
            c.problem(
                &join("numerics", key),
                "auto chooses it: give either auto or the setting",
            );
        }
    }
    let p = join(path, "tolerance");
    let t = c.required(
        &auto.tolerance,
        &p,
        "the largest relative error of <F> to accept, e.g. 0.02",
    )?;
    let t = c.positive(t.0, &p, "a relative error, e.g. 0.02")?;
    Some(AutoNumerics { tolerance: t })
}

/// What stops `auto` on this spec: sweeps of the numerics it chooses, and
/// models no study holds for.
fn auto_problems(spec: &CampaignSpec, _auto: AutoNumerics) -> Vec<String> {
    let mut out = Vec::new();
    if spec.sweep.dts != [spec.numerics.dt]
        || spec.sweep.laws != [spec.numerics.law]
        || !spec.sweep.alternatives.is_empty()
    {
        out.push(
            "numerics.auto: auto chooses dt and the law; a spec with auto sweeps neither (nor alternatives)"
                .to_string(),
        );
    }
    let studies = crate::accuracy::shipped();
    let mut models = vec![spec.model];
    for (key, names) in &spec.sweep.variants {
        for name in names {
            let mut m = spec.model;
            if m.set(key, name).is_ok() {
                models.push(m);
            }
        }
    }
    for m in models {
        if let Err(e) = crate::accuracy::choose(&studies, &m, 1.0, &spec.numerics) {
            out.push(format!("numerics.auto: {e}"));
        }
    }
    out
}

/// The scene of `f` at `path` (`scene`, or an alternative's).
fn scene(c: &mut Check, f: &Field<SceneRaw>, path: &str) -> Option<SceneChoice> {
    let fields = match c.get(f, path)? {
        SceneRaw::Named(name) => {
            return Some(SceneChoice {
                label: name.label().into(),
                scene: name.scene(),
            })
        }
        SceneRaw::Object(fields) => c.get(fields, path)?,
    };
    let at = |key: &str| join(path, key);
    // A named scene with some of its settings changed keeps its grains (and
    // so its packings); a cell side builds a scaled cell.
    let (mut s, base_label) = match (fields.base.given, fields.box_side_mm.given) {
        (true, true) => {
            c.problem(
                path,
                "give either base (a named scene to change) or box_side_mm (a scaled cell), not both",
            );
            return None;
        }
        (true, false) => {
            let base = c.get(&fields.base, &at("base"));
            if fields.packing_fraction.given {
                c.problem(
                    &at("packing_fraction"),
                    "a named scene keeps its grains; use box_side_mm for a cell of another packing fraction",
                );
                return None;
            }
            let base = base?.0;
            (base.scene(), base.label().to_string())
        }
        (false, false) => {
            c.problem(
                &at("box_side_mm"),
                "missing: the side of the square cell in mm (or base: a named scene to change)",
            );
            return None;
        }
        (false, true) => {
            let side = c.positive_field(&fields.box_side_mm, &at("box_side_mm"), "mm");
            let phi = match fields.packing_fraction.given {
                true => c.positive_field(
                    &fields.packing_fraction,
                    &at("packing_fraction"),
                    "a fraction",
                ),
                false => Some(Scene::paper().packing_fraction),
            };
            let (side, phi) = (side?, phi?);
            // The cell and the number ratio are kept; the grain counts follow φ.
            (
                Scene::scaled_with_fraction(side * 1e-3, phi),
                format!("scaled {side} mm"),
            )
        }
    };
    let start = c
        .get(&fields.intruder_start_mm, &at("intruder_start_mm"))
        .map(|x| x.0);
    let end = c
        .get(&fields.intruder_end_mm, &at("intruder_end_mm"))
        .map(|x| x.0);
    let roi = c.positive_field(&fields.roi_half_width_mm, &at("roi_half_width_mm"), "mm");
    let failed = |f: &Field<Number>, x: Option<f64>| f.given && x.is_none();
    if failed(&fields.intruder_start_mm, start)
        || failed(&fields.intruder_end_mm, end)
        || failed(&fields.roi_half_width_mm, roi)
    {
        return None;
    }
    let mut changed = Vec::new();
    if let Some(x) = start {
        s.intruder_start_x = x * 1e-3;
        changed.push(format!("start {x} mm"));
    }
    if let Some(x) = end {
        s.intruder_end_x = x * 1e-3;
        changed.push(format!("end {x} mm"));
    }
    if let Some(x) = roi {
        s.roi_half_width = x * 1e-3;
        changed.push(format!("ROI ±{x} mm"));
    }
    for p in s.problems() {
        c.problem(path, p);
    }
    let label = if fields.base.given && !changed.is_empty() {
        format!("{base_label} ({})", changed.join(", "))
    } else {
        base_label
    };
    Some(SceneChoice { label, scene: s })
}

/// Parse and validate a spec; `source_name` names it in messages.
pub fn parse(text: &str, source_name: &str) -> Result<CampaignSpec, SpecError> {
    let fail = |problems: Vec<String>| SpecError {
        source_name: source_name.to_string(),
        problems,
    };
    let doc: Value = serde_json::from_str(text).map_err(|e| {
        fail(vec![format!(
            "line {}, column {}: invalid JSON: {e}",
            e.line(),
            e.column()
        )])
    })?;
    let raw = Field::<SpecRaw>::read(doc);
    let mut c = Check {
        problems: Vec::new(),
    };
    let Some(root) = c.get(&raw, "") else {
        return Err(fail(c.problems));
    };

    let name = c
        .required(&root.name, "name", "every campaign needs a name")
        .and_then(|Text(s)| {
            let ok = !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
            if !ok {
                c.problem(
                    "name",
                    format!(
                        "'{s}' must be non-empty and use only letters, digits, '-', '_' and '.'"
                    ),
                );
            }
            ok.then(|| s.clone())
        });
    let description = c
        .get(&root.description, "description")
        .map(|Text(s)| s.clone())
        .unwrap_or_default();
    let scene = match root.scene.given {
        false => {
            c.problem(
                "scene",
                "missing: \"small\", \"paper\" or {\"box_side_mm\": ...}",
            );
            None
        }
        true => scene(&mut c, &root.scene, "scene"),
    };

    let mut coefficients = Coefficients::default();
    for (key, x) in c.keyed(
        &root.coefficients,
        "coefficients",
        "an object",
        Some(&Coefficients::KEYS),
    ) {
        let p = join("coefficients", key);
        if let Some(x) = c
            .get(x, &p)
            .and_then(|x| coefficient_level(&mut c, key, x.0, &p))
        {
            *coefficients.get_mut(key).expect("known key") = x;
        }
    }

    let model = model(&mut c, &root.model);

    let mut numerics = Numerics::default();
    let mut checkpoint_seconds = DEFAULT_CHECKPOINT_SECONDS;
    let mut checkpoint_steps = None;
    let mut auto = None;
    if let Some(raw) = c
        .get(&root.numerics, "numerics")
        .and_then(|NumericsSection(n)| c.get(n, "numerics"))
    {
        if raw.auto.given {
            auto = auto_numerics(&mut c, raw);
        }
        numerics_overrides(&mut c, raw, "numerics", &mut numerics);
        if let Some(x) = c.positive_field(
            &raw.checkpoint_seconds,
            "numerics.checkpoint_seconds",
            "s of wall time",
        ) {
            checkpoint_seconds = x;
        }
        checkpoint_steps = c
            .get(&raw.checkpoint_steps, "numerics.checkpoint_steps")
            .map(|s| s.0);
    }

    let mut sweep = Sweep {
        velocities: Vec::new(),
        seeds: Vec::new(),
        one_at_a_time: Vec::new(),
        grid: Vec::new(),
        dts: vec![numerics.dt],
        laws: vec![numerics.law],
        variants: Vec::new(),
        alternatives: Vec::new(),
    };
    if let Some(raw) = c.required(&root.sweep, "sweep", "at least velocities_mm_s and seeds") {
        let p = "sweep.velocities_mm_s";
        if !raw.velocities_mm_s.given {
            c.problem(p, "missing: the intruder speeds in mm/s");
        }
        if let Some(vs) = c.list(&raw.velocities_mm_s, p, "speeds in mm/s", |c, x, p| {
            c.positive(x.0, p, "mm/s")
        }) {
            sweep.velocities = vs.into_iter().map(|v| v * 1e-3).collect();
        }
        let p = "sweep.seeds";
        if !raw.seeds.given {
            c.problem(p, "missing: the packing seeds, e.g. [1, 2, 3]");
        }
        if let Some(s) = c.list(&raw.seeds, p, "seeds", |_, x, _| Some(x.0)) {
            sweep.seeds = s;
        }
        sweep.one_at_a_time = coefficient_axes(&mut c, &raw.one_at_a_time, "sweep.one_at_a_time");
        sweep.grid = coefficient_axes(&mut c, &raw.grid, "sweep.grid");
        if sweep.grid.len() == 1 {
            c.problem(
                "sweep.grid",
                "a grid needs two coefficients or more (use one_at_a_time for one)",
            );
        }
        if let Some(d) = c.list(&raw.dt, "sweep.dt", "time steps in s", |c, x, p| {
            c.positive(x.0, p, "s")
        }) {
            sweep.dts = d;
        }
        if let Some(l) = c.list(&raw.laws, "sweep.laws", "contact laws", |_, x, _| Some(x.0)) {
            sweep.laws = l;
        }
        sweep.variants = variant_axes(&mut c, &raw.variants);
        sweep.alternatives = alternatives(&mut c, &raw.alternatives, &numerics);
    }

    let travel = match (root.travel_mm.given, &scene) {
        (true, Some(sc)) => c
            .positive_field(&root.travel_mm, "travel_mm", "mm")
            .and_then(|t| {
                let full = sc.scene.full_travel();
                if t * 1e-3 > full * (1.0 + 1e-12) {
                    c.problem(
                        "travel_mm",
                        format!(
                            "{t} mm is beyond the scene's full travel of {} mm",
                            full * 1e3
                        ),
                    );
                    None
                } else {
                    Some(t * 1e-3)
                }
            }),
        (false, Some(sc)) => Some(sc.scene.full_travel()),
        (true, None) => {
            c.positive_field(&root.travel_mm, "travel_mm", "mm");
            None
        }
        (false, None) => None,
    };

    if !c.problems.is_empty() {
        return Err(fail(c.problems));
    }
    let (Some(name), Some(scene), Some(travel)) = (name, scene, travel) else {
        return Err(fail(vec!["the spec is incomplete".into()]));
    };
    let spec = CampaignSpec {
        name,
        description,
        scene,
        travel,
        coefficients,
        numerics,
        model,
        checkpoint_seconds,
        checkpoint_steps,
        sweep,
        auto,
    };
    // A study compares each alternative with the reference seed by seed at
    // one V0 and one set of base numerics.
    if !spec.sweep.alternatives.is_empty()
        && (spec.sweep.velocities.len() > 1
            || spec.sweep.dts.len() > 1
            || spec.sweep.laws.len() > 1)
    {
        return Err(fail(vec![
            "sweep.alternatives: an accuracy study runs at one velocity and one dt and law of the base \
             (give several studies for several)"
                .to_string(),
        ]));
    }
    if let Some(a) = spec.auto {
        let p = auto_problems(&spec, a);
        if !p.is_empty() {
            return Err(fail(p));
        }
    }
    // The engine's own checks, once more on the base point.
    let base = SimConfig {
        scene: spec.scene.scene.clone(),
        coefficients: spec.coefficients,
        numerics: spec.numerics,
        v0: spec.sweep.velocities[0],
        travel: spec.travel,
        seed: spec.sweep.seeds[0],
        model: spec.model,
    };
    if let Err(crate::engine::EngineError::InvalidConfig(p)) = base.validate() {
        return Err(fail(p));
    }
    Ok(spec)
}

/// Read and parse the spec file at `path`.
pub fn load(path: &std::path::Path) -> Result<CampaignSpec, SpecError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SpecError {
        source_name: name.clone(),
        problems: vec![format!("cannot read the file: {e}")],
    })?;
    parse(&text, &name)
}

impl CampaignSpec {
    /// The canonical JSON of the validated spec (SI units), as stored.
    pub fn canonical_json(&self) -> String {
        serde_json::to_string(self).expect("a spec serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::scene::Scene;

    #[test]
    fn every_problem_is_reported_with_its_path() {
        let text = r#"{
            "name": "x y",
            "scene": "small",
            "colour": "red",
            "numerics": {"dt": -1, "law": "sphere"},
            "sweep": {"velocities_mm_s": [], "seeds": [1, 1.5],
                      "one_at_a_time": {"e_gi": [0.5, 0.9, 1.05], "mu_zz": [1]}}
        }"#;
        let e = parse(text, "t.json").unwrap_err();
        let all = e.problems.join("\n");
        for needle in [
            "name: 'x y'",
            "colour: unknown field",
            "numerics.dt: -1 must be positive",
            "numerics.law: unknown contact law 'sphere'",
            "sweep.velocities_mm_s: the list is empty",
            "sweep.seeds[1]: expected a whole number",
            "sweep.one_at_a_time.e_gi[2]: 1.05 is not a restitution coefficient (0 < e <= 1",
            "sweep.one_at_a_time.mu_zz: unknown field",
        ] {
            assert!(all.contains(needle), "missing «{needle}» in:\n{all}");
        }
    }

    #[test]
    fn every_element_of_a_list_is_checked_for_its_shape_or_its_range() {
        let e = parse(
            r#"{"name": "a", "scene": "small",
                "sweep": {"velocities_mm_s": [1, "a", -2, "b", 1], "seeds": [1],
                          "alternatives": {"c": {"numerics": {"dt": 1e-5, "colour": 1, "auto": {}}}}}}"#,
            "a.json",
        )
        .unwrap_err();
        let all = e.problems.join("\n");
        let engine_keys = "(expected one of: dt, law, sample_interval_mm, skin_mm, sleep_spin, \
                           wake_force, stiffness_scale, inertia_scale, full_travel";
        for needle in [
            "sweep.velocities_mm_s[1]: expected a number, found a string".to_string(),
            "sweep.velocities_mm_s[2]: -2 must be positive (mm/s)".to_string(),
            "sweep.velocities_mm_s[3]: expected a number, found a string".to_string(),
            "sweep.velocities_mm_s[4]: 1.0 appears twice".to_string(),
            format!("sweep.alternatives.c.numerics.colour: unknown field {engine_keys}"),
            format!("sweep.alternatives.c.numerics.auto: unknown field {engine_keys}"),
        ] {
            assert!(all.contains(&needle), "missing «{needle}» in:\n{all}");
        }
        assert_eq!(e.problems.len(), 6, "{all}");
    }

    #[test]
    fn checkpoints_by_steps_are_whole_and_left_out_of_the_stored_spec_when_unset() {
        let spec = |numerics: &str| {
            parse(
                &format!(
                    r#"{{"name": "c", "scene": "small", "numerics": {numerics},
                        "sweep": {{"velocities_mm_s": [1], "seeds": [1]}}}}"#
                ),
                "t.json",
            )
        };
        let by_steps = spec(r#"{"checkpoint_steps": 2000}"#).unwrap();
        assert_eq!(by_steps.checkpoint_steps, Some(2000));
        assert!(by_steps
            .canonical_json()
            .contains(r#""checkpoint_steps":2000"#));
        let by_time = spec("{}").unwrap();
        assert_eq!(by_time.checkpoint_steps, None);
        assert!(!by_time.canonical_json().contains("checkpoint_steps"));
        for bad in ["0", "2.5", "-3", "\"many\""] {
            let e = spec(&format!(r#"{{"checkpoint_steps": {bad}}}"#)).unwrap_err();
            assert!(
                e.problems
                    .iter()
                    .any(|p| p.starts_with("numerics.checkpoint_steps: ")
                        && p.contains("not a whole number of steps above 0")),
                "{bad}: {:?}",
                e.problems
            );
        }
    }

    #[test]
    fn alternatives_overlay_the_base_numerics_and_name_their_kind() {
        let spec = parse(
            r#"{"name": "a", "scene": {"base": "paper", "roi_half_width_mm": 160}, "travel_mm": 5,
                "numerics": {"dt": 3.2e-6, "sample_interval_mm": 0.2},
                "sweep": {"velocities_mm_s": [2.7], "seeds": [1],
                  "alternatives": {
                    "coarse": {"numerics": {"dt": 1e-5}},
                    "soft": {"numerics": {"stiffness_scale": 0.1, "dt": 1e-5}},
                    "lazy": {"numerics": {"sleep_spin": 1e-3}},
                    "small cell": {"scene": {"box_side_mm": 120, "intruder_start_mm": -20}}}}}"#,
            "a.json",
        )
        .unwrap();
        assert_eq!(spec.scene.scene.grain_count(), Scene::paper().grain_count());
        assert_eq!(spec.scene.label, "paper (ROI ±160 mm)");
        let by_name = |n: &str| {
            spec.sweep
                .alternatives
                .iter()
                .find(|a| a.name == n)
                .unwrap()
        };
        assert_eq!(by_name("coarse").kind, AlternativeKind::TimeStep);
        assert_eq!(by_name("coarse").numerics.dt, 1e-5);
        assert_eq!(
            by_name("coarse").numerics.sample_interval,
            0.2e-3,
            "the base numerics carry over"
        );
        assert_eq!(by_name("soft").kind, AlternativeKind::Stiffness);
        assert_eq!(by_name("lazy").kind, AlternativeKind::Sleep);
        let cell = by_name("small cell");
        assert_eq!(cell.kind, AlternativeKind::Cell);
        assert_eq!(cell.scene.as_ref().unwrap().label, "scaled 120 mm");
        assert_eq!(cell.numerics, spec.numerics);
    }

    #[test]
    fn bad_alternatives_are_reported_at_their_path() {
        let e = parse(
            r#"{"name": "a", "scene": "small",
                "sweep": {"velocities_mm_s": [2.7], "seeds": [1],
                  "alternatives": {
                    "none": {},
                    "neg": {"numerics": {"dt": -1}},
                    "ckpt": {"numerics": {"checkpoint_seconds": 5}},
                    "cell": {"scene": {"box_side_mm": -3}}}}}"#,
            "a.json",
        )
        .unwrap_err();
        let all = e.problems.join("\n");
        for needle in [
            "sweep.alternatives.none: changes nothing",
            "sweep.alternatives.neg.numerics.dt: -1 must be positive",
            "sweep.alternatives.ckpt.numerics.checkpoint_seconds: unknown field",
            "sweep.alternatives.cell.scene.box_side_mm: -3 must be positive",
        ] {
            assert!(all.contains(needle), "missing «{needle}» in:\n{all}");
        }
        let both = parse(
            r#"{"name": "a", "scene": {"base": "paper", "box_side_mm": 100},
                "sweep": {"velocities_mm_s": [2.7], "seeds": [1]}}"#,
            "a.json",
        )
        .unwrap_err();
        assert!(
            both.problems[0].contains("either base"),
            "{:?}",
            both.problems
        );
    }

    #[test]
    fn syntax_errors_give_line_and_column() {
        let e = parse("{\n  \"name\": \"a\",\n  oops\n}", "t.json").unwrap_err();
        assert!(
            e.problems[0].starts_with("line 3, column 3"),
            "{:?}",
            e.problems
        );
    }
}
