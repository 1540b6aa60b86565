//! A learner's TOML configuration on top of named presets (feature `config`): the text may
//! name a preset (`preset = "paper"`; none names the first), and every other key overrides that
//! preset's value. What the built-in learners share.
//!
//! The configuration type `C` is a plain struct with `Serialize` and `Deserialize` and
//! `#[serde(deny_unknown_fields)]` (so a misspelt key is an error, named with its line and
//! column); it needs no second all-`Option` copy of its fields. Range checks stay the learner's
//! (run them on the result).
//!
//! ```
//! use engram_plugin::config::{ConfigError, Presets};
//! use serde::{Deserialize, Serialize};
//!
//! #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Config {
//!     alpha: f32,
//!     cells: usize,
//! }
//!
//! fn default_config() -> Config { Config { alpha: 0.01, cells: 4 } }
//! fn paper() -> Config { Config { alpha: 1e-4, ..default_config() } }
//!
//! const PRESETS: Presets<Config> = Presets {
//!     learner: "example",
//!     presets: &[("default", default_config), ("paper", paper)],
//! };
//!
//! assert_eq!(PRESETS.from_toml("").unwrap(), default_config());
//! assert_eq!(
//!     PRESETS.from_toml("preset = \"paper\"\ncells = 7").unwrap(),
//!     Config { alpha: 1e-4, cells: 7 },
//! );
//! let e = PRESETS.from_toml("celss = 7").unwrap_err();
//! assert!(e.to_string().starts_with("example config: TOML parse error at line 1, column 1"));
//! assert!(e.to_string().contains("unknown field `celss`"), "{e}");
//! let e = PRESETS.from_toml("preset = \"fast\"").unwrap_err();
//! assert_eq!(
//!     e.to_string(),
//!     "example config: `preset` must be \"default\" or \"paper\", got \"fast\""
//! );
//! assert!(matches!(e, ConfigError::Preset { .. }));
//! ```

use serde::{de::DeserializeOwned, Deserialize, Serialize};
use toml::de::{DeTable, Deserializer};

/// The key that names the preset.
pub const PRESET_KEY: &str = "preset";

/// A preset: its name (what `preset = NAME` matches) and the function that makes it.
pub type Preset<C> = (&'static str, fn() -> C);

/// A learner's named presets, for [`Presets::from_toml`].
#[derive(Debug, Clone, Copy)]
pub struct Presets<C: 'static> {
    /// The learner's name, for messages.
    pub learner: &'static str,
    /// Each preset's name and constructor; the first is the one a text without `preset` gets.
    /// At least one.
    pub presets: &'static [Preset<C>],
}

/// Why a configuration text is not a configuration of the learner.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not TOML, has an unknown key or a value of the wrong type.
    #[error("{learner} config: {message}")]
    Toml {
        /// The learner.
        learner: &'static str,
        /// toml's message, with the line and column.
        message: String,
    },
    /// `preset` names none of the learner's presets.
    #[error("{learner} config: `preset` must be {expected}, got {got:?}")]
    Preset {
        /// The learner.
        learner: &'static str,
        /// The preset names, quoted: `"default" or "paper"`.
        expected: String,
        /// The name given.
        got: String,
    },
}

/// Reads only `preset`: syntax errors and a `preset` of the wrong type, with their position.
#[derive(Deserialize)]
struct PresetKey {
    preset: Option<String>,
}

impl<C> Presets<C> {
    /// The preset called `name`, if there is one.
    pub fn get(&self, name: &str) -> Option<C> {
        self.presets
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, make)| make())
    }

    /// The preset names, quoted and joined: `"a"`, `"a" or "b"`, `"a", "b" or "c"`.
    pub fn names(&self) -> String {
        let quoted: Vec<String> = self.presets.iter().map(|(n, _)| format!("{n:?}")).collect();
        match quoted.split_last() {
            None => String::new(),
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        }
    }

    fn toml_error(&self, error: toml::de::Error) -> ConfigError {
        ConfigError::Toml {
            learner: self.learner,
            message: error.to_string(),
        }
    }
}

impl<C: Serialize + DeserializeOwned> Presets<C> {
    /// Parses TOML `text`: the preset it names (the first preset when it names none, so empty
    /// text gives the first preset), with the text's other keys in place of the preset's.
    ///
    /// Errors carry toml's message with the line and column of the user's text.
    ///
    /// # Panics
    /// When there is no preset, or a preset does not serialize as a TOML table (a learner's
    /// bug, not the user's).
    pub fn from_toml(&self, text: &str) -> Result<C, ConfigError> {
        let named = toml::from_str::<PresetKey>(text).map_err(|e| self.toml_error(e))?;
        let base = match named.preset {
            None => (self.presets.first().expect("Presets: no preset").1)(),
            Some(name) => self.get(&name).ok_or_else(|| ConfigError::Preset {
                learner: self.learner,
                expected: self.names(),
                got: name,
            })?,
        };
        let base_text = toml::to_string(&base)
            .unwrap_or_else(|e| panic!("{} preset does not serialize as TOML: {e}", self.learner));
        let base = DeTable::parse(&base_text)
            .unwrap_or_else(|e| panic!("{} preset's TOML does not parse: {e}", self.learner));
        let mut merged = DeTable::parse(text).map_err(|e| self.toml_error(e))?;
        merged.get_mut().remove(PRESET_KEY);
        for (key, value) in base.into_inner() {
            if !merged.get_ref().contains_key(key.get_ref().as_ref()) {
                merged.get_mut().insert(key, value);
            }
        }
        C::deserialize(Deserializer::from(merged)).map_err(|mut e| {
            // Spans point into the user's text (the preset's values come from valid TOML).
            e.set_input(Some(text));
            let mut message = e.to_string();
            if e.message().starts_with("unknown field `") {
                // `C` lists its own fields; the text may also name the preset.
                message = message.replacen(
                    ", expected one of `",
                    &format!(", expected one of `{PRESET_KEY}`, `"),
                    1,
                );
            }
            ConfigError::Toml {
                learner: self.learner,
                message,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Config {
        alpha: f32,
        cells: usize,
        name: String,
    }

    fn one() -> Config {
        Config {
            alpha: 0.5,
            cells: 1,
            name: "one".into(),
        }
    }

    fn two() -> Config {
        Config { cells: 2, ..one() }
    }

    const P: Presets<Config> = Presets {
        learner: "test",
        presets: &[("one", one), ("two", two), ("three", two)],
    };

    #[test]
    fn keys_override_the_named_preset_and_no_name_is_the_first() {
        assert_eq!(P.from_toml("").unwrap(), one());
        assert_eq!(P.from_toml("preset = \"two\"").unwrap(), two());
        let c = P
            .from_toml("name = \"x\"\npreset = \"two\"\nalpha = 1")
            .unwrap();
        assert_eq!((c.alpha, c.cells, c.name.as_str()), (1.0, 2, "x"));
        // A preset's f32 comes back exactly.
        fn tiny() -> Config {
            Config {
                alpha: 1e-4,
                ..one()
            }
        }
        let p = Presets {
            learner: "t",
            presets: &[("tiny", tiny as fn() -> Config)],
        };
        assert_eq!(p.from_toml("cells = 3").unwrap().alpha, 1e-4);
    }

    #[test]
    fn every_error_names_the_learner_and_the_place() {
        let err = |text: &str| P.from_toml(text).unwrap_err().to_string();
        let e = err("cells = ");
        assert!(
            e.starts_with("test config: TOML parse error at line 1"),
            "{e}"
        );
        let e = err("alpha = 1\ncelss = 3");
        assert!(
            e.contains("line 2, column 1") && e.contains("unknown field `celss`"),
            "{e}"
        );
        let e = err("cells = -1");
        assert!(
            e.contains("line 1, column 9") && e.contains("expected usize"),
            "{e}"
        );
        let e = err("preset = 3");
        assert!(
            e.contains("line 1") && e.contains("expected a string"),
            "{e}"
        );
        assert_eq!(
            err("preset = \"four\""),
            "test config: `preset` must be \"one\", \"two\" or \"three\", got \"four\""
        );
    }

    #[test]
    fn names_are_quoted_and_joined() {
        let p = |presets| Presets::<Config> {
            learner: "t",
            presets,
        };
        assert_eq!(p(&[]).names(), "");
        assert_eq!(p(&[("a", one)]).names(), "\"a\"");
        assert_eq!(p(&[("a", one), ("b", two)]).names(), "\"a\" or \"b\"");
        assert!(p(&[("a", one)]).get("b").is_none());
    }
}
