//! The plugin's configuration text: which Python class to run, and the text it gets.

use serde::{Deserialize, Serialize};

/// The configuration of the `python` learner: TOML, every key documented here; unknown keys are
/// errors.
///
/// ```toml
/// class = "tmaze_q:KLastQ"      # module:Class, imported from sys.path
/// python_path = ["examples/python-learner"]   # optional: put first on sys.path
/// config = "k = 4"              # optional: the text the class's __init__ gets, verbatim
/// ```
///
/// The host writes this for `--learner python:module:Class` (and `learner.name =
/// "python:module:Class"`): `class` is `module:Class`, `config` the learner config the user
/// gave; it is what a bundle records, so `engram eval` recreates the same class.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PythonConfig {
    /// The class, as `module:Class` (`module` may be dotted: `pkg.sub:Class`).
    pub class: String,
    /// Directories put at the front of `sys.path` before the import (relative ones against the
    /// current directory). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub python_path: Vec<String>,
    /// The configuration text handed to the class's `__init__(spec, config)`; its format is
    /// the class's own. Default: empty.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub config: String,
}

impl PythonConfig {
    /// Parses the plugin's configuration text and checks `class`.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        if text.trim().is_empty() {
            return Err(
                "python learner: no class configured: use `--learner python:module:Class` (or the \
                 config key `class = \"module:Class\"`)"
                    .into(),
            );
        }
        let c: PythonConfig =
            toml::from_str(text).map_err(|e| format!("python learner config: {}", e.message()))?;
        c.module_and_class()?;
        Ok(c)
    }

    /// The TOML text [`PythonConfig::from_toml`] reads back.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("strings and lists of strings serialize")
    }

    /// `class` split at its last `:` into the module and the class name.
    pub fn module_and_class(&self) -> Result<(&str, &str), String> {
        match self.class.rsplit_once(':') {
            Some((m, c)) if !m.is_empty() && !c.is_empty() && !c.contains('.') => Ok((m, c)),
            _ => Err(format!(
                "python learner: class `{}` is not `module:Class` (for example `tmaze_q:KLastQ`)",
                self.class
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_round_trips_through_its_toml_with_any_text_inside() {
        let c = PythonConfig {
            class: "pkg.mod:Class".into(),
            python_path: vec!["a dir".into()],
            config: "k = 4\nname = \"x\"\n'''".into(),
        };
        assert_eq!(PythonConfig::from_toml(&c.to_toml()).unwrap(), c);
        assert_eq!(c.module_and_class().unwrap(), ("pkg.mod", "Class"));
    }

    #[test]
    fn a_class_that_is_not_module_colon_class_is_refused_by_name() {
        for bad in ["nocolon", ":C", "m:", "m:a.b"] {
            let e = PythonConfig::from_toml(&format!("class = {bad:?}")).unwrap_err();
            assert!(e.contains(bad) && e.contains("module:Class"), "{e}");
        }
        let e = PythonConfig::from_toml("").unwrap_err();
        assert!(e.contains("python:module:Class"), "{e}");
        let e = PythonConfig::from_toml("class = \"m:C\"\nk = 1").unwrap_err();
        assert!(e.contains("unknown field `k`"), "{e}");
    }
}
