//! The raw spec: the shape of a spec's JSON, declared by serde.

use crate::engine::contact_law::ContactLaw;
use crate::engine::scene::Scene;
use serde::de::{DeserializeOwned, Deserializer, Visitor};
use serde::Deserialize;
use serde_json::Value;
use serde_path_to_error::Segment;
use std::collections::BTreeMap;

// Every key of every section is a `Field`, read on its own: a value of the
// wrong shape spoils its own field only, so that the validation pass
// (spec.rs) reports it together with every other problem.
//
// To add a key: add a `Field` to its raw struct (the struct's field names are
// the spec's keys, and the list that unknown keys are reported against),
// then read it in the validation pass, e.g. for a flag of `numerics`:
// `full_run: Field<Flag>` here and
// `if let Some(b) = c.get(&raw.full_run, &at("full_run")) { ... }` there.

/// One key of the raw spec as read: absent, or given with the parts of its
/// value that have the right shape, and what is wrong with the others.
///
/// serde stops at the first error of a document; a spec's author wants every
/// problem at once. So a field keeps its problems for the validation pass to
/// report under the field's path:
/// - an object read into a raw struct first loses the keys the struct does
///   not declare, kept in `unknown` and reported with the struct's own field
///   names as the fix. (`deny_unknown_fields` alone would stop the whole
///   section at the first unknown key, hiding the problems of the others;
///   it stays on the raw structs, which are closed, for any other reader.)
/// - a shape error of the value keeps its path inside the value, from
///   `serde_path_to_error` (e.g. `[2]` for the third element of a list).
///   Of a list, every element of the wrong shape is dropped and reported,
///   and the others are kept, so that their ranges are checked too.
pub(super) struct Field<T> {
    /// Whether the key was given.
    pub(super) given: bool,
    /// The kind of JSON value given ("a list", "a string", ...).
    pub(super) found: &'static str,
    /// The value, or what of it has the right shape (the elements of a list
    /// but `dropped`); None when its shape is wrong at its root.
    pub(super) value: Option<T>,
    /// Shape problems: (path inside the value, e.g. "" or "[2]", message).
    pub(super) problems: Vec<(String, String)>,
    /// The indices in the spec of the elements left out of a list's value.
    pub(super) dropped: Vec<usize>,
    /// The keys of an object read into a raw struct: those it declares and
    /// were given, those it does not declare, and all it declares.
    pub(super) keys: Vec<String>,
    pub(super) unknown: Vec<String>,
    pub(super) known: &'static [&'static str],
}

impl<T> Default for Field<T> {
    fn default() -> Self {
        Field {
            given: false,
            found: "nothing",
            value: None,
            problems: Vec::new(),
            dropped: Vec::new(),
            keys: Vec::new(),
            unknown: Vec::new(),
            known: &[],
        }
    }
}

impl<T: DeserializeOwned> Field<T> {
    pub(super) fn read(mut doc: Value) -> Field<T> {
        let mut field = Field {
            given: true,
            found: kind(&doc),
            ..Field::default()
        };
        if let Some(known) = struct_fields::<T>() {
            let Value::Object(map) = &mut doc else {
                let message = format!("expected an object, found {}", field.found);
                field.problems.push((String::new(), message));
                return field;
            };
            field.known = known;
            let (keys, unknown) = map
                .keys()
                .cloned()
                .partition(|k| known.contains(&k.as_str()));
            (field.keys, field.unknown) = (keys, unknown);
            map.retain(|key, _| known.contains(&key.as_str()));
        }
        // serde stops at the first error inside a value. Of a list, the
        // element at fault is dropped and the rest read again: the elements
        // before it were read, so its index in the spec is its index now
        // plus the number dropped.
        loop {
            match serde_path_to_error::deserialize::<_, T>(&doc) {
                Ok(v) => {
                    field.value = Some(v);
                    break;
                }
                Err(e) => {
                    let mut element = None;
                    let mut inside = String::new();
                    for (k, segment) in e.path().iter().enumerate() {
                        inside += &match segment {
                            Segment::Seq { index } if k == 0 => {
                                element = Some(*index);
                                format!("[{}]", index + field.dropped.len())
                            }
                            Segment::Seq { index } => format!("[{index}]"),
                            Segment::Map { key } => format!(".{key}"),
                            Segment::Enum { variant } => format!(".{variant}"),
                            Segment::Unknown => ".?".to_string(),
                        };
                    }
                    field.problems.push((inside, e.into_inner().to_string()));
                    match (element, &mut doc) {
                        (Some(k), Value::Array(items)) => {
                            items.remove(k);
                            field.dropped.push(k + field.dropped.len());
                        }
                        _ => break,
                    }
                }
            }
        }
        field
    }
}

impl<'de, T: DeserializeOwned> Deserialize<'de> for Field<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(Field::read(Value::deserialize(d)?))
    }
}

/// The field names of `T` if it is a struct deriving `Deserialize` (its
/// keys in a spec), else None: serde hands them to `deserialize_struct`,
/// which this deserializer only records.
fn struct_fields<T: DeserializeOwned>() -> Option<&'static [&'static str]> {
    struct Probe<'a>(&'a mut Option<&'static [&'static str]>);
    impl<'de> Deserializer<'de> for Probe<'_> {
        type Error = serde::de::value::Error;
        fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(serde::de::Error::custom("not a struct"))
        }
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _name: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> Result<V::Value, Self::Error> {
            *self.0 = Some(fields);
            Err(serde::de::Error::custom("a struct"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
            bytes byte_buf option unit unit_struct newtype_struct seq tuple
            tuple_struct map enum identifier ignored_any
        }
    }
    let mut fields = None;
    let _ = T::deserialize(Probe(&mut fields));
    fields
}

/// Reads a leaf value through `read`, whose error is the message.
pub(super) fn leaf<'de, D: Deserializer<'de>, T>(
    d: D,
    read: impl FnOnce(&Value) -> Result<T, String>,
) -> Result<T, D::Error> {
    read(&Value::deserialize(d)?).map_err(serde::de::Error::custom)
}

/// A number.
pub(super) struct Number(pub(super) f64);

impl<'de> Deserialize<'de> for Number {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        leaf(d, |v| match v.as_f64() {
            Some(x) if x.is_finite() => Ok(Number(x)),
            _ => Err(format!("expected a number, found {}", kind(v))),
        })
    }
}

/// A whole number >= 0 (a seed).
pub(super) struct Whole(pub(super) u64);

impl<'de> Deserialize<'de> for Whole {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        leaf(d, |v| {
            v.as_u64()
                .map(Whole)
                .ok_or_else(|| format!("expected a whole number >= 0, found {v}"))
        })
    }
}

/// A whole number of steps above 0.
pub(super) struct Steps(pub(super) u64);

impl<'de> Deserialize<'de> for Steps {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        leaf(d, |v| match v.as_u64() {
            Some(n) if n > 0 => Ok(Steps(n)),
            _ => Err(format!("{v} is not a whole number of steps above 0")),
        })
    }
}

/// A string.
pub(super) struct Text(pub(super) String);

impl<'de> Deserialize<'de> for Text {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        leaf(d, |v| match v {
            Value::String(s) => Ok(Text(s.clone())),
            _ => Err(format!("expected a string, found {}", kind(v))),
        })
    }
}

/// true or false.
pub(super) struct Flag(pub(super) bool);

impl<'de> Deserialize<'de> for Flag {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        leaf(d, |v| {
            v.as_bool()
                .map(Flag)
                .ok_or_else(|| format!("expected true or false, found {}", kind(v)))
        })
    }
}

/// A closed set of names, each read from a string.
pub(super) trait Name: Sized {
    /// The member called `s`, or a message that lists the valid names.
    fn from_name(s: &str) -> Result<Self, String>;
}

impl Name for ContactLaw {
    fn from_name(s: &str) -> Result<Self, String> {
        s.parse()
    }
}

/// A named scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum SceneName {
    Small,
    Paper,
}

impl SceneName {
    pub(super) fn label(self) -> &'static str {
        match self {
            SceneName::Small => "small",
            SceneName::Paper => "paper",
        }
    }

    pub(super) fn scene(self) -> Scene {
        match self {
            SceneName::Small => Scene::small(),
            SceneName::Paper => Scene::paper(),
        }
    }
}

impl Name for SceneName {
    fn from_name(s: &str) -> Result<Self, String> {
        match s {
            "small" => Ok(SceneName::Small),
            "paper" => Ok(SceneName::Paper),
            other => Err(format!(
                "unknown scene '{other}' (expected \"small\" or \"paper\")"
            )),
        }
    }
}

/// A member of the closed set `T`, by its name.
pub(super) struct Named<T>(pub(super) T);

impl<'de, T: Name> Deserialize<'de> for Named<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        leaf(d, |v| match v {
            Value::String(s) => T::from_name(s).map(Named),
            _ => Err(format!("expected a string, found {}", kind(v))),
        })
    }
}

/// An object keyed by free names (coefficients, model options, alternatives),
/// in name order (which orders the sweep's axes, and so its jobs).
pub(super) type Keyed<T> = BTreeMap<String, Field<T>>;

/// The whole spec.
#[derive(Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct SpecRaw {
    pub(super) name: Field<Text>,
    pub(super) description: Field<Text>,
    pub(super) scene: Field<SceneRaw>,
    pub(super) travel_mm: Field<Number>,
    /// Keyed by `Coefficients::KEYS`: the engine names its coefficients.
    pub(super) coefficients: Field<Keyed<Number>>,
    /// Keyed by `ModelVariants::KEYS`, each an option name the engine reads.
    pub(super) model: Field<Keyed<Text>>,
    pub(super) numerics: Field<NumericsSection>,
    pub(super) sweep: Field<SweepRaw>,
}

/// `scene`: a named scene, or an object (a cell, or a named scene changed).
pub(super) enum SceneRaw {
    Named(SceneName),
    Object(Box<Field<SceneFields>>),
}

impl<'de> Deserialize<'de> for SceneRaw {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match Value::deserialize(d)? {
            Value::String(s) => SceneName::from_name(&s).map(SceneRaw::Named).map_err(|_| {
                serde::de::Error::custom(format!(
                    "unknown scene '{s}' (expected \"small\", \"paper\" or an object with box_side_mm)"
                ))
            }),
            other => Ok(SceneRaw::Object(Box::new(Field::read(other)))),
        }
    }
}

/// `scene` as an object.
#[derive(Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct SceneFields {
    pub(super) base: Field<Named<SceneName>>,
    pub(super) box_side_mm: Field<Number>,
    pub(super) packing_fraction: Field<Number>,
    pub(super) intruder_start_mm: Field<Number>,
    pub(super) intruder_end_mm: Field<Number>,
    pub(super) roi_half_width_mm: Field<Number>,
}

/// `numerics`: an object; the word "auto" alone gets its own fix.
pub(super) struct NumericsSection(pub(super) Field<NumericsRaw>);

impl<'de> Deserialize<'de> for NumericsSection {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match Value::deserialize(d)? {
            Value::String(s) if s == "auto" => Err(serde::de::Error::custom(
                "\"auto\" needs a tolerance on <F>: {\"auto\": {\"tolerance\": 0.02}} (a relative error)",
            )),
            other => Ok(NumericsSection(Field::read(other))),
        }
    }
}

/// `numerics`, at the top level or in an alternative (which takes the
/// engine's settings only, not those of [`RUNNER_KEYS`]).
#[derive(Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct NumericsRaw {
    pub(super) dt: Field<Number>,
    pub(super) law: Field<Named<ContactLaw>>,
    pub(super) sample_interval_mm: Field<Number>,
    pub(super) skin_mm: Field<Number>,
    pub(super) sleep_spin: Field<Number>,
    pub(super) wake_force: Field<Number>,
    pub(super) stiffness_scale: Field<Number>,
    pub(super) inertia_scale: Field<Number>,
    pub(super) full_travel: Field<Flag>,
    pub(super) checkpoint_seconds: Field<Number>,
    pub(super) checkpoint_steps: Field<Steps>,
    pub(super) auto: Field<AutoRaw>,
}

/// The keys of [`NumericsRaw`] that set the runner, not the engine.
pub(super) const RUNNER_KEYS: [&str; 3] = ["checkpoint_seconds", "checkpoint_steps", "auto"];

/// `numerics.auto`.
#[derive(Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct AutoRaw {
    pub(super) tolerance: Field<Number>,
}

/// `sweep`.
#[derive(Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct SweepRaw {
    pub(super) velocities_mm_s: Field<Vec<Number>>,
    pub(super) seeds: Field<Vec<Whole>>,
    /// Keyed by `Coefficients::KEYS`.
    pub(super) one_at_a_time: Field<Keyed<Vec<Number>>>,
    /// Keyed by `Coefficients::KEYS`.
    pub(super) grid: Field<Keyed<Vec<Number>>>,
    pub(super) dt: Field<Vec<Number>>,
    pub(super) laws: Field<Vec<Named<ContactLaw>>>,
    /// Keyed by `ModelVariants::KEYS`.
    pub(super) variants: Field<Keyed<Vec<Text>>>,
    pub(super) alternatives: Field<Keyed<AlternativeRaw>>,
}

/// One of `sweep.alternatives`.
#[derive(Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct AlternativeRaw {
    pub(super) numerics: Field<NumericsRaw>,
    pub(super) scene: Field<SceneRaw>,
}

/// The kind of a JSON value, as messages name it.
pub(super) fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "an object",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_keys_of_a_raw_struct_are_its_field_names_and_leaves_have_none() {
        assert_eq!(
            struct_fields::<AutoRaw>(),
            Some(&["tolerance"][..]),
            "the list unknown keys are reported against"
        );
        assert_eq!(
            struct_fields::<AlternativeRaw>(),
            Some(&["numerics", "scene"][..])
        );
        assert_eq!(struct_fields::<Number>(), None);
        assert_eq!(struct_fields::<Vec<Number>>(), None);
        assert_eq!(struct_fields::<Keyed<Number>>(), None);
        assert_eq!(struct_fields::<SceneRaw>(), None);
    }

    #[test]
    fn a_field_keeps_its_value_or_its_problems_with_their_path_inside() {
        let seeds = Field::<Vec<Whole>>::read(json!([1, 1.5, 2, "a", 3]));
        let problem = |at: &str, m: &str| (at.to_string(), m.to_string());
        assert_eq!(
            seeds.problems,
            [
                problem("[1]", "expected a whole number >= 0, found 1.5"),
                problem("[3]", "expected a whole number >= 0, found \"a\""),
            ]
        );
        assert_eq!(seeds.dropped, [1, 3]);
        let kept: Vec<u64> = seeds.value.unwrap().iter().map(|s| s.0).collect();
        assert_eq!(
            kept,
            [1, 2, 3],
            "the others are kept for their range checks"
        );
        let seeds = Field::<Vec<Whole>>::read(json!({"1": 1}));
        assert!(seeds.value.is_none());
        assert_eq!(seeds.problems.len(), 1);
        assert_eq!(seeds.problems[0].0, "", "not a list: wrong at its root");
        let auto = Field::<AutoRaw>::read(json!({"tolerance": "tight", "colour": 1}));
        assert_eq!(auto.keys, ["tolerance"]);
        assert_eq!(auto.unknown, ["colour"]);
        assert_eq!(auto.known, ["tolerance"]);
        assert!(auto.problems.is_empty(), "the object has the right shape");
        let tolerance = &auto.value.as_ref().expect("a struct of fields").tolerance;
        assert!(tolerance.given && tolerance.value.is_none());
        assert_eq!(
            tolerance.problems,
            [(
                String::new(),
                "expected a number, found a string".to_string()
            )]
        );
        let not_an_object = Field::<AutoRaw>::read(json!([0.02]));
        assert_eq!(not_an_object.found, "a list");
        assert_eq!(
            not_an_object.problems,
            [(
                String::new(),
                "expected an object, found a list".to_string()
            )]
        );
        assert!(!Field::<Number>::default().given);
    }
}
