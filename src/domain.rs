//! The closed sets of a campaign: the state of a job, the role of a job in
//! a campaign and the names of the model coefficients. Each is stored in
//! SQLite as the same words as always (`done`, `one_at_a_time`, `mu_gi`),
//! through rusqlite's [`ToSql`] and [`FromSql`], and printed by `Display`.

use crate::engine::scene::Coefficients;
use rusqlite::types::{Assign, FromSql, FromSqlError, FromSqlResult, ToSql, ValueRef};
use std::fmt;

/// `Display`, [`ToSql`] and [`FromSql`] of a closed set stored as words:
/// `$word` gives a value's word, `$parse` the value of a word.
macro_rules! stored_as_words {
    ($ty:ty, $word:ident, $parse:path, $what:literal) => {
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.$word())
            }
        }

        impl ToSql for $ty {
            fn to_sql(&self, a: Assign) -> rusqlite::Result<()> {
                self.$word().to_sql(a)
            }
        }

        impl FromSql for $ty {
            fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
                let word = value.as_str()?;
                $parse(word).ok_or_else(|| {
                    FromSqlError::Other(format!("'{word}' is not a {}", $what).into())
                })
            }
        }
    };
}

stored_as_words!(JobState, as_str, JobState::parse, "job state");
stored_as_words!(Coefficient, key, Coefficient::parse, "model coefficient");
stored_as_words!(RoleKind, as_str, RoleKind::parse, "campaign role");

/// Where a job is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum JobState {
    /// Not started.
    Pending,
    /// Held by a process under a lease.
    Running,
    /// Stopped by a signal after a checkpoint; resumes from it.
    Interrupted,
    /// Finished with results.
    Done,
    /// Ended without results (bad parameters, I/O).
    Failed,
    /// Ended by the engine's stability guard.
    Unstable,
}

impl JobState {
    /// Every state, in the order `status` shows them.
    pub const ALL: [JobState; 6] = [
        JobState::Pending,
        JobState::Running,
        JobState::Interrupted,
        JobState::Done,
        JobState::Failed,
        JobState::Unstable,
    ];

    /// The stored word.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Pending => "pending",
            JobState::Running => "running",
            JobState::Interrupted => "interrupted",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Unstable => "unstable",
        }
    }

    /// The state stored as `word`.
    pub fn parse(word: &str) -> Option<JobState> {
        JobState::ALL.into_iter().find(|s| s.as_str() == word)
    }

    /// How far a job has come, to keep the most advanced of two copies of
    /// a job (shards, merges): done, then failed or unstable, then started
    /// (running or interrupted), then pending.
    pub fn rank(self) -> u8 {
        match self {
            JobState::Done => 3,
            JobState::Failed | JobState::Unstable => 2,
            JobState::Running | JobState::Interrupted => 1,
            JobState::Pending => 0,
        }
    }

    /// Whether the job has ended for good (done, failed or unstable).
    pub fn is_final(self) -> bool {
        matches!(self, JobState::Done | JobState::Failed | JobState::Unstable)
    }
}

/// One of the ten model coefficients (MODEL.md's keys, [`Coefficients::KEYS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Coefficient {
    /// Grain–grain friction.
    MuGg,
    /// Grain–intruder friction.
    MuGi,
    /// Grain–wall friction.
    MuGw,
    /// Grain–grain restitution.
    EGg,
    /// Grain–intruder restitution.
    EGi,
    /// Grain–wall restitution.
    EGw,
    /// Dynamic plate friction of a grain.
    MuBaseDynG,
    /// Static plate friction of a grain.
    MuBaseStatG,
    /// Dynamic plate friction of the intruder.
    MuBaseDynI,
    /// Speed below which plate friction is static.
    VThreshold,
}

impl Coefficient {
    /// Every coefficient, in the order of [`Coefficients::KEYS`].
    pub const ALL: [Coefficient; 10] = [
        Coefficient::MuGg,
        Coefficient::MuGi,
        Coefficient::MuGw,
        Coefficient::EGg,
        Coefficient::EGi,
        Coefficient::EGw,
        Coefficient::MuBaseDynG,
        Coefficient::MuBaseStatG,
        Coefficient::MuBaseDynI,
        Coefficient::VThreshold,
    ];

    /// Its key, as in specs and in the store.
    pub fn key(self) -> &'static str {
        Coefficients::KEYS[self as usize]
    }

    /// The coefficient of key `key`.
    pub fn parse(key: &str) -> Option<Coefficient> {
        Coefficients::KEYS
            .iter()
            .position(|k| *k == key)
            .map(|i| Coefficient::ALL[i])
    }
}

/// The kind of a role, the word stored in `campaign_jobs.role`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RoleKind {
    /// The base point.
    Base,
    /// A level of one coefficient, the others at base.
    OneAtATime,
    /// A point of the grid.
    Grid,
    /// A model variant against the base model.
    Variant,
    /// A named alternative of the numerics (or of the cell) against the base.
    Alternative,
}

impl RoleKind {
    /// Every kind, in the order of a report.
    pub const ALL: [RoleKind; 5] = [
        RoleKind::Base,
        RoleKind::OneAtATime,
        RoleKind::Grid,
        RoleKind::Variant,
        RoleKind::Alternative,
    ];

    /// The stored word.
    pub fn as_str(self) -> &'static str {
        match self {
            RoleKind::Base => "base",
            RoleKind::OneAtATime => "one_at_a_time",
            RoleKind::Grid => "grid",
            RoleKind::Variant => "variant",
            RoleKind::Alternative => "alternative",
        }
    }

    /// The kind stored as `word`.
    pub fn parse(word: &str) -> Option<RoleKind> {
        RoleKind::ALL.into_iter().find(|k| k.as_str() == word)
    }
}

/// Why a campaign holds a job.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// The base point.
    Base,
    /// `coefficient` at `level`, the others at base.
    OneAtATime {
        /// The coefficient varied.
        coefficient: Coefficient,
        /// Its value (in the coefficient's unit).
        level: f64,
    },
    /// A point of the grid: the grid coefficients at these levels, in key
    /// order (the order of the grid axes and of the stored JSON object).
    Grid {
        /// (coefficient, level) per axis.
        point: Vec<(Coefficient, f64)>,
    },
    /// Model option `option` set to `choice`, the rest of the model at base.
    Variant {
        /// The option's key (`static_friction`).
        option: String,
        /// The option's choice (`reset`).
        choice: String,
    },
    /// The alternative of the numerics named `name`, of kind `kind`, the
    /// rest at base.
    Alternative {
        /// What it changes, for the marker family of the speed–accuracy chart.
        kind: AlternativeKind,
        /// Its name in the spec.
        name: String,
    },
}

/// What an alternative of the numerics changes (its most consequential
/// change when it makes several, e.g. a scaled stiffness with a longer Δt).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AlternativeKind {
    /// The time step.
    TimeStep,
    /// The contact law.
    Law,
    /// The sleep thresholds of the active set.
    Sleep,
    /// The grains' stiffness scaled.
    Stiffness,
    /// The inertia scaled at fixed weight.
    Inertia,
    /// A smaller (or other) cell.
    Cell,
    /// Another numerics setting (skin, sampling).
    Other,
}

impl AlternativeKind {
    /// Every kind, in the order of a report.
    pub const ALL: [AlternativeKind; 7] = [
        AlternativeKind::TimeStep,
        AlternativeKind::Law,
        AlternativeKind::Sleep,
        AlternativeKind::Stiffness,
        AlternativeKind::Inertia,
        AlternativeKind::Cell,
        AlternativeKind::Other,
    ];

    /// The stored word.
    pub fn as_str(self) -> &'static str {
        match self {
            AlternativeKind::TimeStep => "dt",
            AlternativeKind::Law => "law",
            AlternativeKind::Sleep => "sleep",
            AlternativeKind::Stiffness => "stiffness",
            AlternativeKind::Inertia => "inertia",
            AlternativeKind::Cell => "cell",
            AlternativeKind::Other => "other",
        }
    }

    /// The kind stored as `word`.
    pub fn parse(word: &str) -> Option<AlternativeKind> {
        AlternativeKind::ALL
            .into_iter()
            .find(|k| k.as_str() == word)
    }

    /// Whether it changes the scene rather than the numerics.
    pub fn changes_scene(self) -> bool {
        self == AlternativeKind::Cell
    }

    /// Whether `numerics: auto` may apply it: it sets only Δt, the law, the
    /// sleep thresholds and the scalings (a cell is the user's; other
    /// settings are the spec's).
    pub fn auto_applies(self) -> bool {
        !matches!(self, AlternativeKind::Cell | AlternativeKind::Other)
    }
}

impl serde::Serialize for AlternativeKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> serde::Deserialize<'de> for AlternativeKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<AlternativeKind, D::Error> {
        let word = String::deserialize(d)?;
        AlternativeKind::parse(&word)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown alternative kind '{word}'")))
    }
}

impl fmt::Display for AlternativeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The columns of a role in `campaign_jobs`: role, coefficient (NULL when
/// none), level and grid_point ('' when none).
pub type RoleColumns = (RoleKind, Option<String>, Option<f64>, String);

impl Role {
    /// Its kind.
    pub fn kind(&self) -> RoleKind {
        match self {
            Role::Base => RoleKind::Base,
            Role::OneAtATime { .. } => RoleKind::OneAtATime,
            Role::Grid { .. } => RoleKind::Grid,
            Role::Variant { .. } => RoleKind::Variant,
            Role::Alternative { .. } => RoleKind::Alternative,
        }
    }

    /// The grid point as the stored JSON object, axes in order.
    fn grid_json(point: &[(Coefficient, f64)]) -> String {
        let map: serde_json::Map<String, serde_json::Value> = point
            .iter()
            .map(|(c, v)| (c.key().to_string(), serde_json::json!(v)))
            .collect();
        serde_json::Value::Object(map).to_string()
    }

    /// How the role is stored: a variant's coefficient is `model.OPTION`
    /// and its grid point the choice; a grid point is a JSON object.
    pub fn columns(&self) -> RoleColumns {
        match self {
            Role::Base => (RoleKind::Base, None, None, String::new()),
            Role::OneAtATime { coefficient, level } => (
                RoleKind::OneAtATime,
                Some(coefficient.key().to_string()),
                Some(*level),
                String::new(),
            ),
            Role::Grid { point } => (RoleKind::Grid, None, None, Role::grid_json(point)),
            Role::Variant { option, choice } => (
                RoleKind::Variant,
                Some(format!("model.{option}")),
                None,
                choice.clone(),
            ),
            Role::Alternative { kind, name } => (
                RoleKind::Alternative,
                Some(format!("alternative.{kind}")),
                None,
                name.clone(),
            ),
        }
    }

    /// The role stored as these columns; None when they do not make one.
    pub fn from_columns(
        kind: RoleKind,
        coefficient: Option<&str>,
        level: Option<f64>,
        grid_point: &str,
    ) -> Option<Role> {
        Some(match kind {
            RoleKind::Base => Role::Base,
            RoleKind::OneAtATime => Role::OneAtATime {
                coefficient: Coefficient::parse(coefficient?)?,
                level: level?,
            },
            RoleKind::Grid => Role::Grid {
                point: parse_grid_point(grid_point)?,
            },
            RoleKind::Variant => Role::Variant {
                option: coefficient?.strip_prefix("model.")?.to_string(),
                choice: grid_point.to_string(),
            },
            RoleKind::Alternative => Role::Alternative {
                kind: AlternativeKind::parse(coefficient?.strip_prefix("alternative.")?)?,
                name: grid_point.to_string(),
            },
        })
    }
}

/// The stored JSON of a grid point, as (coefficient, level) in key order.
pub fn parse_grid_point(json: &str) -> Option<Vec<(Coefficient, f64)>> {
    let value: serde_json::Value = serde_json::from_str(json).ok()?;
    value
        .as_object()?
        .iter()
        .map(|(k, v)| Some((Coefficient::parse(k)?, v.as_f64()?)))
        .collect()
}

/// 'base', 'mu_gi = 1.2', 'grid mu_gg = 0.8, e_gi = 0.5' or
/// 'model.static_friction = reset'.
impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Base => f.write_str("base"),
            Role::OneAtATime { coefficient, level } => write!(f, "{coefficient} = {level}"),
            Role::Grid { point } => {
                let parts: Vec<String> = point.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                write!(f, "grid {}", parts.join(", "))
            }
            Role::Variant { option, choice } => write!(f, "model.{option} = {choice}"),
            Role::Alternative { kind, name } => write!(f, "{kind} alternative '{name}'"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_are_the_engine_keys_in_order() {
        let keys: Vec<&str> = Coefficient::ALL.iter().map(|c| c.key()).collect();
        assert_eq!(keys, Coefficients::KEYS);
        for key in Coefficients::KEYS {
            assert_eq!(Coefficient::parse(key).unwrap().to_string(), key);
        }
        assert_eq!(Coefficient::parse("mu_zz"), None);
    }

    #[test]
    fn states_and_roles_round_trip_through_sqlite() {
        let c = rusqlite::Connection::open_in_memory().unwrap();
        for s in JobState::ALL {
            let back: JobState = c.query_row("SELECT ?1", [s], |r| r.get(0)).unwrap();
            assert_eq!(back, s);
            let word: String = c.query_row("SELECT ?1", [s], |r| r.get(0)).unwrap();
            assert_eq!(word, s.to_string());
        }
        let bad: rusqlite::Result<JobState> = c.query_row("SELECT 'finished'", [], |r| r.get(0));
        assert!(bad.is_err());
        let roles = [
            Role::Base,
            Role::OneAtATime {
                coefficient: Coefficient::MuGi,
                level: 1.2,
            },
            Role::Grid {
                point: vec![(Coefficient::EGi, 0.5), (Coefficient::MuGg, 0.8)],
            },
            Role::Variant {
                option: "static_friction".into(),
                choice: "reset".into(),
            },
            Role::Alternative {
                kind: AlternativeKind::Stiffness,
                name: "E x 0.1".into(),
            },
        ];
        let labels = [
            "base",
            "mu_gi = 1.2",
            "grid e_gi = 0.5, mu_gg = 0.8",
            "model.static_friction = reset",
            "stiffness alternative 'E x 0.1'",
        ];
        for (role, label) in roles.iter().zip(labels) {
            let (kind, coefficient, level, grid_point) = role.columns();
            let kind: RoleKind = c.query_row("SELECT ?1", [kind], |r| r.get(0)).unwrap();
            assert_eq!(
                Role::from_columns(kind, coefficient.as_deref(), level, &grid_point).as_ref(),
                Some(role)
            );
            assert_eq!(role.to_string(), label);
        }
        assert_eq!(
            Role::columns(&roles[2]).3,
            r#"{"e_gi":0.5,"mu_gg":0.8}"#,
            "the stored grid point, keys in order"
        );
    }
}
