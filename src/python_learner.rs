//! Learner names of the form `python:module:Class`: a Python class run by the Python-embedding
//! learner plugin (`plugins/python-learner`, learner name `python`), so this binary never links
//! libpython. The name becomes that plugin and the configuration text it reads (its
//! `PythonConfig`: `class = "module:Class"` and the user's learner config as `config`).

use serde::Serialize;

/// The learner name prefix that selects the Python plugin.
pub const PREFIX: &str = "python:";

/// The Python plugin's learner name.
pub const PLUGIN: &str = "python";

/// The plugin's configuration keys this binary writes (`engram_python_learner::PythonConfig`).
#[derive(Serialize)]
struct PluginConfig<'a> {
    class: &'a str,
    #[serde(skip_serializing_if = "str::is_empty")]
    config: &'a str,
}

/// `(learner name, config text)` to resolve and create: `python:module:Class` with `config`
/// gives the plugin `python` and its TOML; any other name is returned as it is.
pub fn map(name: &str, config: &str) -> (String, String) {
    match name.strip_prefix(PREFIX) {
        Some(class) => {
            let text = toml::to_string(&PluginConfig { class, config })
                .expect("two strings serialize as TOML");
            (PLUGIN.to_owned(), text)
        }
        None => (name.to_owned(), config.to_owned()),
    }
}

/// What to add to a "learner not found" message for the Python plugin.
pub const NOT_FOUND_HINT: &str = "\n(`python:module:Class` runs in the Python learner plugin \
    libengram_python_learner.so: build it with `cargo build -p engram-python-learner` and add \
    its directory (target/debug) with --plugin-path or ENGRAM_PLUGIN_PATH)";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_python_name_becomes_the_plugin_and_its_config_and_others_pass_through() {
        let (name, text) = map("python:pkg.mod:Class", "k = 4\nname = \"a\"");
        assert_eq!(name, "python");
        let back: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(back["class"].as_str(), Some("pkg.mod:Class"));
        assert_eq!(back["config"].as_str(), Some("k = 4\nname = \"a\""));
        let (_, text) = map("python:m:C", "");
        assert_eq!(text.trim(), "class = \"m:C\"");
        assert_eq!(
            map("rl-lstm", "alpha = 1"),
            ("rl-lstm".into(), "alpha = 1".into())
        );
    }
}
