//! Campaign specs: JSON in, a validated [`CampaignSpec`] out.
//!
//! The JSON is first parsed as a document (a syntax error reports its line
//! and column), then walked field by field so that every problem, unknown
//! fields included, is reported together with its JSON path and the fix.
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
//!   "model": {"static_friction": "hold" | "reset", "plate_torque": "off" | "on",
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
use serde::Serialize;
use serde_json::{Map, Value};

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
    /// against the base numerics, in the spec's order; each crosses the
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

/// Collects problems while walking the document.
struct Walk {
    problems: Vec<String>,
}

impl Walk {
    fn problem(&mut self, path: &str, message: impl std::fmt::Display) {
        self.problems.push(format!("{path}: {message}"));
    }

    /// `v` as an object whose keys are all in `allowed`.
    fn object<'a>(
        &mut self,
        v: &'a Value,
        path: &str,
        allowed: &[&str],
    ) -> Option<&'a Map<String, Value>> {
        let Some(map) = v.as_object() else {
            self.problem(path, format!("expected an object, found {}", kind(v)));
            return None;
        };
        for key in map.keys() {
            if !allowed.contains(&key.as_str()) {
                self.problem(
                    &join(path, key),
                    format!("unknown field (expected one of: {})", allowed.join(", ")),
                );
            }
        }
        Some(map)
    }

    fn number(&mut self, v: &Value, path: &str) -> Option<f64> {
        match v.as_f64() {
            Some(x) if x.is_finite() => Some(x),
            _ => {
                self.problem(path, format!("expected a number, found {}", kind(v)));
                None
            }
        }
    }

    fn positive(&mut self, v: &Value, path: &str, unit: &str) -> Option<f64> {
        let x = self.number(v, path)?;
        if x > 0.0 {
            Some(x)
        } else {
            self.problem(path, format!("{x} must be positive ({unit})"));
            None
        }
    }

    fn non_negative(&mut self, v: &Value, path: &str, unit: &str) -> Option<f64> {
        let x = self.number(v, path)?;
        if x >= 0.0 {
            Some(x)
        } else {
            self.problem(path, format!("{x} must be 0 or more ({unit})"));
            None
        }
    }

    fn string<'a>(&mut self, v: &'a Value, path: &str) -> Option<&'a str> {
        let s = v.as_str();
        if s.is_none() {
            self.problem(path, format!("expected a string, found {}", kind(v)));
        }
        s
    }

    /// A non-empty array, each element read by `item`; duplicates are problems.
    fn list<T: PartialEq + std::fmt::Debug>(
        &mut self,
        v: &Value,
        path: &str,
        what: &str,
        mut item: impl FnMut(&mut Walk, &Value, &str) -> Option<T>,
    ) -> Option<Vec<T>> {
        let Some(arr) = v.as_array() else {
            self.problem(
                path,
                format!("expected a list of {what}, found {}", kind(v)),
            );
            return None;
        };
        if arr.is_empty() {
            self.problem(
                path,
                format!("the list is empty: give at least one of {what}"),
            );
            return None;
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (k, x) in arr.iter().enumerate() {
            let p = format!("{path}[{k}]");
            match item(self, x, &p) {
                Some(t) => {
                    if out.contains(&t) {
                        self.problem(&p, format!("{t:?} appears twice"));
                        ok = false;
                    } else {
                        out.push(t);
                    }
                }
                None => ok = false,
            }
        }
        ok.then_some(out)
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "an object",
    }
}

fn coefficient_level(w: &mut Walk, key: &str, v: &Value, path: &str) -> Option<f64> {
    let x = w.number(v, path)?;
    let kind = Coefficients::kind(key)?;
    if let Some(m) = coefficient_value_problem(kind, x) {
        w.problem(path, m);
        return None;
    }
    Some(x)
}

/// Coefficient axes of `one_at_a_time` or `grid`: key → list of levels.
fn coefficient_axes(w: &mut Walk, v: &Value, path: &str) -> Vec<(String, Vec<f64>)> {
    let Some(map) = w.object(v, path, &Coefficients::KEYS) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (key, levels) in map {
        if Coefficients::kind(key).is_none() {
            continue; // reported as an unknown field
        }
        let p = join(path, key);
        if let Some(values) = w.list(levels, &p, "coefficient values", |w, x, p| {
            coefficient_level(w, key, x, p)
        }) {
            out.push((key.clone(), values));
        }
    }
    out
}

fn law(w: &mut Walk, v: &Value, path: &str) -> Option<ContactLaw> {
    let s = w.string(v, path)?;
    match s.parse::<ContactLaw>() {
        Ok(l) => Some(l),
        Err(m) => {
            w.problem(path, m);
            None
        }
    }
}

/// The `model` section: option key → option name.
fn model(w: &mut Walk, v: &Value) -> ModelVariants {
    let mut m = ModelVariants::default();
    if let Some(map) = w.object(v, "model", &ModelVariants::KEYS) {
        for (key, x) in map {
            if ModelVariants::options(key).is_none() {
                continue; // reported as an unknown field
            }
            let p = join("model", key);
            if let Some(name) = w.string(x, &p) {
                if let Err(e) = m.set(key, name) {
                    w.problem(&p, e);
                }
            }
        }
    }
    m
}

/// `sweep.variants`: option key → list of option names, each a variant of the base.
fn variant_axes(w: &mut Walk, v: &Value, path: &str) -> Vec<(String, Vec<String>)> {
    let Some(map) = w.object(v, path, &ModelVariants::KEYS) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (key, names) in map {
        if ModelVariants::options(key).is_none() {
            continue; // reported as an unknown field
        }
        let p = join(path, key);
        if let Some(list) = w.list(names, &p, "option names", |w, x, p| {
            let name = w.string(x, p)?;
            match ModelVariants::default().set(key, name) {
                Ok(()) => Some(name.to_string()),
                Err(e) => {
                    w.problem(p, e);
                    None
                }
            }
        }) {
            out.push((key.clone(), list));
        }
    }
    out
}

/// The keys of a numerics object that set the engine's [`Numerics`].
const NUMERICS_KEYS: [&str; 9] = [
    "dt",
    "law",
    "sample_interval_mm",
    "skin_mm",
    "sleep_spin",
    "wake_force",
    "stiffness_scale",
    "inertia_scale",
    "full_travel",
];

/// Sets the fields of `numerics` that `map` (a numerics object at `path`) names.
fn numerics_overrides(w: &mut Walk, map: &Map<String, Value>, path: &str, numerics: &mut Numerics) {
    let at = |key: &str| join(path, key);
    if let Some(x) = map.get("stiffness_scale").and_then(|x| {
        w.positive(
            x,
            &at("stiffness_scale"),
            "factor on the grains' E; 1 is unscaled",
        )
    }) {
        numerics.stiffness_scale = x;
    }
    if let Some(x) = map.get("inertia_scale").and_then(|x| {
        w.positive(
            x,
            &at("inertia_scale"),
            "factor on the masses, g / it; 1 is unscaled",
        )
    }) {
        numerics.inertia_scale = x;
    }
    if let Some(x) = map.get("dt").and_then(|x| w.positive(x, &at("dt"), "s")) {
        numerics.dt = x;
    }
    if let Some(l) = map.get("law").and_then(|x| law(w, x, &at("law"))) {
        numerics.law = l;
    }
    if let Some(x) = map
        .get("sample_interval_mm")
        .and_then(|x| w.positive(x, &at("sample_interval_mm"), "mm"))
    {
        numerics.sample_interval = x * 1e-3;
    }
    if let Some(x) = map
        .get("skin_mm")
        .and_then(|x| w.positive(x, &at("skin_mm"), "mm"))
    {
        numerics.skin = x * 1e-3;
    }
    if let Some(x) = map
        .get("sleep_spin")
        .and_then(|x| w.non_negative(x, &at("sleep_spin"), "rad/s; 0 is exact"))
    {
        numerics.sleep.spin = x;
    }
    if let Some(x) = map
        .get("wake_force")
        .and_then(|x| w.non_negative(x, &at("wake_force"), "N; 0 is exact"))
    {
        numerics.sleep.wake_force = x;
    }
    if let Some(v) = map.get("full_travel") {
        match v.as_bool() {
            Some(b) => numerics.full_travel = b,
            None => w.problem(
                &at("full_travel"),
                format!("expected true or false, found {}", kind(v)),
            ),
        }
    }
}

/// The named alternatives of `sweep.alternatives`: each an object with
/// `numerics` (settings changed from the base numerics) and/or `scene` (a
/// whole scene, as the top-level key).
fn alternatives(w: &mut Walk, v: &Value, base: &Numerics) -> Vec<Alternative> {
    let path = "sweep.alternatives";
    let Some(map) = v.as_object() else {
        w.problem(
            path,
            format!(
                "expected an object of named alternatives, found {}",
                kind(v)
            ),
        );
        return Vec::new();
    };
    let mut out = Vec::new();
    for (name, alt) in map {
        let p = join(path, name);
        if name.is_empty() {
            w.problem(&p, "an alternative needs a name");
            continue;
        }
        if name == crate::accuracy::REFERENCE {
            w.problem(
                &p,
                "'reference' names the base of a study; give the alternative another name",
            );
            continue;
        }
        let Some(fields) = w.object(alt, &p, &["numerics", "scene"]) else {
            continue;
        };
        let mut numerics = *base;
        let mut changed: Vec<&str> = Vec::new();
        if let Some(n) = fields.get("numerics") {
            let np = join(&p, "numerics");
            if let Some(nmap) = w.object(n, &np, &NUMERICS_KEYS) {
                numerics_overrides(w, nmap, &np, &mut numerics);
                changed.extend(nmap.keys().map(String::as_str));
            }
        }
        let scene = fields.get("scene").and_then(|sv| {
            // The scene walk names its fields from `scene`; here they sit deeper.
            let mut inner = Walk {
                problems: Vec::new(),
            };
            let choice = scene(&mut inner, sv);
            let prefix = join(&p, "");
            for problem in inner.problems {
                w.problems.push(format!("{prefix}{problem}"));
            }
            choice
        });
        let has = |key: &str| changed.contains(&key);
        let kind = if fields.contains_key("scene") {
            AlternativeKind::Cell
        } else if has("stiffness_scale") {
            AlternativeKind::Stiffness
        } else if has("inertia_scale") {
            AlternativeKind::Inertia
        } else if has("sleep_spin") || has("wake_force") {
            AlternativeKind::Sleep
        } else if has("law") {
            AlternativeKind::Law
        } else if has("dt") {
            AlternativeKind::TimeStep
        } else {
            AlternativeKind::Other
        };
        if changed.is_empty() && !fields.contains_key("scene") {
            w.problem(&p, "changes nothing: give numerics settings or a scene");
            continue;
        }
        for problem in numerics.problems() {
            w.problem(&p, problem);
        }
        if fields.contains_key("scene") && scene.is_none() {
            continue;
        }
        out.push(Alternative {
            name: name.clone(),
            kind,
            numerics,
            scene,
        });
    }
    out
}

/// The settings `auto` chooses; a spec that asks for `auto` leaves them out.
const AUTO_CHOOSES: [&str; 6] = [
    "dt",
    "law",
    "sleep_spin",
    "wake_force",
    "stiffness_scale",
    "inertia_scale",
];

fn auto_numerics(w: &mut Walk, v: &Value, numerics: &Map<String, Value>) -> Option<AutoNumerics> {
    let path = "numerics.auto";
    let map = w.object(v, path, &["tolerance"])?;
    for key in AUTO_CHOOSES {
        if numerics.contains_key(key) {
            w.problem(
                &join("numerics", key),
                "auto chooses it: give either auto or the setting",
            );
        }
    }
    let Some(t) = map.get("tolerance") else {
        w.problem(
            &join(path, "tolerance"),
            "missing: the largest relative error of <F> to accept, e.g. 0.02",
        );
        return None;
    };
    let t = w.positive(t, &join(path, "tolerance"), "a relative error, e.g. 0.02")?;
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

fn scene(w: &mut Walk, v: &Value) -> Option<SceneChoice> {
    if let Some(name) = v.as_str() {
        return match name {
            "small" => Some(SceneChoice {
                label: "small".into(),
                scene: Scene::small(),
            }),
            "paper" => Some(SceneChoice {
                label: "paper".into(),
                scene: Scene::paper(),
            }),
            other => {
                w.problem(
                    "scene",
                    format!("unknown scene '{other}' (expected \"small\", \"paper\" or an object with box_side_mm)"),
                );
                None
            }
        };
    }
    let allowed = [
        "base",
        "box_side_mm",
        "packing_fraction",
        "intruder_start_mm",
        "intruder_end_mm",
        "roi_half_width_mm",
    ];
    let map = w.object(v, "scene", &allowed)?;
    // A named scene with some of its settings changed keeps its grains (and
    // so its packings); a cell side builds a scaled cell.
    let (mut s, base_label) = match (map.get("base"), map.get("box_side_mm")) {
        (Some(_), Some(_)) => {
            w.problem(
                "scene",
                "give either base (a named scene to change) or box_side_mm (a scaled cell), not both",
            );
            return None;
        }
        (Some(base), None) => {
            let base = w.string(base, "scene.base")?;
            if map.contains_key("packing_fraction") {
                w.problem(
                    "scene.packing_fraction",
                    "a named scene keeps its grains; use box_side_mm for a cell of another packing fraction",
                );
                return None;
            }
            match base {
                "small" => (Scene::small(), "small".to_string()),
                "paper" => (Scene::paper(), "paper".to_string()),
                other => {
                    w.problem(
                        "scene.base",
                        format!("unknown scene '{other}' (expected \"small\" or \"paper\")"),
                    );
                    return None;
                }
            }
        }
        (None, None) => {
            w.problem(
                "scene.box_side_mm",
                "missing: the side of the square cell in mm (or base: a named scene to change)",
            );
            return None;
        }
        (None, Some(side)) => {
            let side = w.positive(side, "scene.box_side_mm", "mm")?;
            let phi = match map.get("packing_fraction") {
                Some(phi) => w.positive(phi, "scene.packing_fraction", "a fraction")?,
                None => Scene::paper().packing_fraction,
            };
            // The cell and the number ratio are kept; the grain counts follow φ.
            (
                Scene::scaled_with_fraction(side * 1e-3, phi),
                format!("scaled {side} mm"),
            )
        }
    };
    let mut changed = Vec::new();
    if let Some(x) = map.get("intruder_start_mm") {
        let x = w.number(x, "scene.intruder_start_mm")?;
        s.intruder_start_x = x * 1e-3;
        changed.push(format!("start {x} mm"));
    }
    if let Some(x) = map.get("intruder_end_mm") {
        let x = w.number(x, "scene.intruder_end_mm")?;
        s.intruder_end_x = x * 1e-3;
        changed.push(format!("end {x} mm"));
    }
    if let Some(x) = map.get("roi_half_width_mm") {
        let x = w.positive(x, "scene.roi_half_width_mm", "mm")?;
        s.roi_half_width = x * 1e-3;
        changed.push(format!("ROI ±{x} mm"));
    }
    for p in s.problems() {
        w.problem("scene", p);
    }
    let label = if map.contains_key("base") && !changed.is_empty() {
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
    let mut w = Walk {
        problems: Vec::new(),
    };
    let top = [
        "name",
        "description",
        "scene",
        "travel_mm",
        "coefficients",
        "model",
        "numerics",
        "sweep",
    ];
    let Some(root) = w.object(&doc, "", &top) else {
        return Err(fail(w.problems));
    };

    let name = match root.get("name") {
        None => {
            w.problem("name", "missing: every campaign needs a name");
            None
        }
        Some(v) => w.string(v, "name").and_then(|s| {
            let ok = !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
            if !ok {
                w.problem(
                    "name",
                    format!(
                        "'{s}' must be non-empty and use only letters, digits, '-', '_' and '.'"
                    ),
                );
            }
            ok.then(|| s.to_string())
        }),
    };
    let description = root
        .get("description")
        .and_then(|v| w.string(v, "description"))
        .unwrap_or("")
        .to_string();
    let scene = match root.get("scene") {
        None => {
            w.problem(
                "scene",
                "missing: \"small\", \"paper\" or {\"box_side_mm\": ...}",
            );
            None
        }
        Some(v) => scene(&mut w, v),
    };

    let mut coefficients = Coefficients::default();
    if let Some(v) = root.get("coefficients") {
        if let Some(map) = w.object(v, "coefficients", &Coefficients::KEYS) {
            for (key, x) in map {
                if Coefficients::kind(key).is_some() {
                    if let Some(x) = coefficient_level(&mut w, key, x, &join("coefficients", key)) {
                        *coefficients.get_mut(key).expect("known key") = x;
                    }
                }
            }
        }
    }

    let model = root
        .get("model")
        .map(|v| model(&mut w, v))
        .unwrap_or_default();

    let mut numerics = Numerics::default();
    let mut checkpoint_seconds = DEFAULT_CHECKPOINT_SECONDS;
    let mut checkpoint_steps = None;
    let mut auto = None;
    if root.get("numerics").and_then(Value::as_str) == Some("auto") {
        w.problem(
            "numerics",
            "\"auto\" needs a tolerance on <F>: {\"auto\": {\"tolerance\": 0.02}} (a relative error)",
        );
    } else if let Some(v) = root.get("numerics") {
        let mut allowed = NUMERICS_KEYS.to_vec();
        allowed.extend(["checkpoint_seconds", "checkpoint_steps", "auto"]);
        if let Some(map) = w.object(v, "numerics", &allowed) {
            if let Some(a) = map.get("auto") {
                auto = auto_numerics(&mut w, a, map);
            }
            numerics_overrides(&mut w, map, "numerics", &mut numerics);
            if let Some(x) = map
                .get("checkpoint_seconds")
                .and_then(|x| w.positive(x, "numerics.checkpoint_seconds", "s of wall time"))
            {
                checkpoint_seconds = x;
            }
            if let Some(x) = map.get("checkpoint_steps") {
                match x.as_u64() {
                    Some(n) if n > 0 => checkpoint_steps = Some(n),
                    _ => w.problem(
                        "numerics.checkpoint_steps",
                        format!("{x} is not a whole number of steps above 0"),
                    ),
                }
            }
        }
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
    match root.get("sweep") {
        None => w.problem("sweep", "missing: at least velocities_mm_s and seeds"),
        Some(v) => {
            let allowed = [
                "velocities_mm_s",
                "seeds",
                "one_at_a_time",
                "grid",
                "dt",
                "laws",
                "variants",
                "alternatives",
            ];
            if let Some(map) = w.object(v, "sweep", &allowed) {
                match map.get("velocities_mm_s") {
                    None => w.problem(
                        "sweep.velocities_mm_s",
                        "missing: the intruder speeds in mm/s",
                    ),
                    Some(v) => {
                        if let Some(vs) =
                            w.list(v, "sweep.velocities_mm_s", "speeds in mm/s", |w, x, p| {
                                w.positive(x, p, "mm/s")
                            })
                        {
                            sweep.velocities = vs.into_iter().map(|v| v * 1e-3).collect();
                        }
                    }
                }
                match map.get("seeds") {
                    None => w.problem("sweep.seeds", "missing: the packing seeds, e.g. [1, 2, 3]"),
                    Some(v) => {
                        if let Some(s) =
                            w.list(v, "sweep.seeds", "seeds", |w, x, p| match x.as_u64() {
                                Some(s) => Some(s),
                                None => {
                                    w.problem(
                                        p,
                                        format!("expected a whole number >= 0, found {x}"),
                                    );
                                    None
                                }
                            })
                        {
                            sweep.seeds = s;
                        }
                    }
                }
                if let Some(v) = map.get("one_at_a_time") {
                    sweep.one_at_a_time = coefficient_axes(&mut w, v, "sweep.one_at_a_time");
                }
                if let Some(v) = map.get("grid") {
                    sweep.grid = coefficient_axes(&mut w, v, "sweep.grid");
                    if sweep.grid.len() == 1 {
                        w.problem(
                            "sweep.grid",
                            "a grid needs two coefficients or more (use one_at_a_time for one)",
                        );
                    }
                }
                if let Some(v) = map.get("dt") {
                    if let Some(d) = w.list(v, "sweep.dt", "time steps in s", |w, x, p| {
                        w.positive(x, p, "s")
                    }) {
                        sweep.dts = d;
                    }
                }
                if let Some(v) = map.get("laws") {
                    if let Some(l) = w.list(v, "sweep.laws", "contact laws", law) {
                        sweep.laws = l;
                    }
                }
                if let Some(v) = map.get("variants") {
                    sweep.variants = variant_axes(&mut w, v, "sweep.variants");
                }
                if let Some(v) = map.get("alternatives") {
                    sweep.alternatives = alternatives(&mut w, v, &numerics);
                }
            }
        }
    }

    let travel = match (root.get("travel_mm"), &scene) {
        (Some(v), Some(sc)) => w.positive(v, "travel_mm", "mm").and_then(|t| {
            let full = sc.scene.full_travel();
            if t * 1e-3 > full * (1.0 + 1e-12) {
                w.problem(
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
        (None, Some(sc)) => Some(sc.scene.full_travel()),
        (Some(v), None) => {
            w.positive(v, "travel_mm", "mm");
            None
        }
        (None, None) => None,
    };

    if !w.problems.is_empty() {
        return Err(fail(w.problems));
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
