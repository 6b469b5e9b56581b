//! Model variants: the points where the study's description admits more than
//! one algorithm, each a named option (docs/model.md, "Variants"). The
//! defaults are the readings of docs/model.md; a configuration that keeps them
//! serialises without a `model` field, so that its job id does not change.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Declares a closed set of names: the enum, its names, parsing and display.
macro_rules! named_options {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $variant:ident => $text:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum $name {
            $($(#[$vdoc])* $variant),+
        }

        impl $name {
            /// Every option, the default first.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The option's name in specs and on the command line.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text),+
                }
            }

            /// The option called `s`, or a message listing the valid names.
            pub fn parse(s: &str) -> Result<$name, String> {
                $name::ALL
                    .iter()
                    .copied()
                    .find(|o| o.name() == s)
                    .ok_or_else(|| {
                        let names: Vec<&str> = $name::ALL.iter().map(|o| o.name()).collect();
                        format!("unknown option '{s}' (expected {})", names.join(" or "))
                    })
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

named_options! {
    /// Static plate friction (docs/model.md).
    StaticFriction {
        /// A grain at or below v′ stays at rest while |F_c| ≤ μ_s m g (default).
        #[default]
        Hold => "hold",
        /// After every half kick a grain at or below v′ is set to rest,
        /// whatever the force (the study's words read literally).
        Reset => "reset",
    }
}

named_options! {
    /// Friction torque of the plate on a spinning grain.
    PlateTorque {
        /// No torque from the plate, as in the study (default).
        #[default]
        Off => "off",
        /// A flat disk under uniform pressure: |τ| ≤ (2/3) μ m g r, with the
        /// static/dynamic rule of translation and the threshold ω′ = v′/r.
        On => "on",
        /// The static part of `on` alone: the plate holds a spin at or below
        /// ω′ = v′/r at exactly zero while the contact torque is at most
        /// (2/3) μ_s m g r, and brakes no faster spin (an exact rest state
        /// for spin, docs/model.md).
        Static => "static",
    }
}

named_options! {
    /// The effective shear modulus behind κ_t (docs/model.md).
    TangentialStiffness {
        /// Standard Mindlin G_c = [Σ 2(2 − ν)(1 + ν)/E]⁻¹ (default; κ_t = κ_n for ν = 0.5).
        #[default]
        Mindlin => "mindlin",
        /// The study's printed G_c = [Σ 2(2 + ν)(1 − ν)/E]⁻¹ (κ_t = 1.8 κ_n for ν = 0.5).
        Printed => "printed",
    }
}

named_options! {
    /// How the restitution coefficient e becomes the normal damping γ_n.
    RestitutionMapping {
        /// γ_n = −β sqrt(5 κ_n m_c), as printed (default).
        #[default]
        Printed => "printed",
        /// γ_n = −2β sqrt(κ_n m_c): a linear spring–dashpot then gives back e exactly.
        Linear => "linear",
    }
}

named_options! {
    /// What the Coulomb cap μ |F_n| is compared with (docs/model.md).
    CoulombTest {
        /// The spring force κ_t δ_t alone (default).
        #[default]
        Spring => "spring",
        /// The whole trial force κ_t δ_t + γ_t v_t.
        SpringDamping => "spring_damping",
    }
}

/// One choice for every variant of the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelVariants {
    /// Static plate friction.
    pub static_friction: StaticFriction,
    /// Plate torque on spinning grains.
    pub plate_torque: PlateTorque,
    /// Shear modulus behind κ_t.
    pub tangential_stiffness: TangentialStiffness,
    /// e → γ_n.
    pub restitution: RestitutionMapping,
    /// What the Coulomb cap tests.
    pub coulomb: CoulombTest,
}

impl ModelVariants {
    /// The option keys, as in specs (`model.KEY`) and on `sim --set model.KEY=NAME`.
    pub const KEYS: [&'static str; 5] = [
        "static_friction",
        "plate_torque",
        "tangential_stiffness",
        "restitution",
        "coulomb",
    ];

    /// Whether every option is the default (the study's reading of docs/model.md).
    pub fn is_default(&self) -> bool {
        *self == ModelVariants::default()
    }

    /// Set option `key` to the option named `value`; the error says what is valid.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), String> {
        let wrap = |e: String| format!("{e} for {key}");
        match key {
            "static_friction" => {
                self.static_friction = StaticFriction::parse(value).map_err(wrap)?
            }
            "plate_torque" => self.plate_torque = PlateTorque::parse(value).map_err(wrap)?,
            "tangential_stiffness" => {
                self.tangential_stiffness = TangentialStiffness::parse(value).map_err(wrap)?
            }
            "restitution" => self.restitution = RestitutionMapping::parse(value).map_err(wrap)?,
            "coulomb" => self.coulomb = CoulombTest::parse(value).map_err(wrap)?,
            other => {
                return Err(format!(
                    "'{other}' is not a model option (expected one of {})",
                    ModelVariants::KEYS.join(", ")
                ))
            }
        }
        Ok(())
    }

    /// The name of option `key`'s choice.
    pub fn get(&self, key: &str) -> Option<&'static str> {
        Some(match key {
            "static_friction" => self.static_friction.name(),
            "plate_torque" => self.plate_torque.name(),
            "tangential_stiffness" => self.tangential_stiffness.name(),
            "restitution" => self.restitution.name(),
            "coulomb" => self.coulomb.name(),
            _ => return None,
        })
    }

    /// Every option name of `key`, the default first.
    pub fn options(key: &str) -> Option<Vec<&'static str>> {
        fn names<T: Copy>(all: &[T], name: fn(T) -> &'static str) -> Vec<&'static str> {
            all.iter().map(|&o| name(o)).collect()
        }
        Some(match key {
            "static_friction" => names(StaticFriction::ALL, StaticFriction::name),
            "plate_torque" => names(PlateTorque::ALL, PlateTorque::name),
            "tangential_stiffness" => names(TangentialStiffness::ALL, TangentialStiffness::name),
            "restitution" => names(RestitutionMapping::ALL, RestitutionMapping::name),
            "coulomb" => names(CoulombTest::ALL, CoulombTest::name),
            _ => return None,
        })
    }

    /// The options that differ from the defaults, as `key=name` (empty: the default model).
    pub fn label(&self) -> String {
        let d = ModelVariants::default();
        ModelVariants::KEYS
            .iter()
            .filter(|k| self.get(k) != d.get(k))
            .map(|k| format!("{k}={}", self.get(k).expect("known key")))
            .collect::<Vec<_>>()
            .join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_defaults_are_the_first() {
        for key in ModelVariants::KEYS {
            let names = ModelVariants::options(key).unwrap();
            assert_eq!(ModelVariants::default().get(key), Some(names[0]));
            for name in names {
                let mut m = ModelVariants::default();
                m.set(key, name).unwrap();
                assert_eq!(m.get(key), Some(name));
                let json = serde_json::to_string(&m).unwrap();
                assert!(json.contains(&format!("\"{key}\":\"{name}\"")), "{json}");
                assert_eq!(serde_json::from_str::<ModelVariants>(&json).unwrap(), m);
            }
        }
        let mut m = ModelVariants::default();
        assert!(m
            .set("coulomb", "both")
            .unwrap_err()
            .contains("spring_damping"));
        assert!(m
            .set("colour", "red")
            .unwrap_err()
            .contains("not a model option"));
        m.set("static_friction", "reset").unwrap();
        assert_eq!(m.label(), "static_friction=reset");
        assert_eq!(ModelVariants::default().label(), "");
    }
}
