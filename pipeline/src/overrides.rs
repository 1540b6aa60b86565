//! The one `--set KEY=VALUE` engine, for a pipeline config and for a learner's TOML settings
//! alike, and the TOML locations (line, dotted key) every config error names.

use crate::ConfigError;

/// Line (1-based) of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Every dotted key of `text` with the byte range from its key to the end of its value, from
/// toml's own parser (its spans); a text with syntax errors gives what toml recovered of it.
fn key_spans(text: &str) -> Vec<(String, std::ops::Range<usize>)> {
    fn walk(
        prefix: &str,
        table: &toml::de::DeTable<'_>,
        out: &mut Vec<(String, std::ops::Range<usize>)>,
    ) {
        for (key, value) in table {
            let dotted = if prefix.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{prefix}.{}", key.get_ref())
            };
            let span = key.span().start..value.span().end.max(key.span().end);
            out.push((dotted.clone(), span));
            if let toml::de::DeValue::Table(inner) = value.get_ref() {
                walk(&dotted, inner, out);
            }
        }
    }
    let (root, _errors) = toml::de::DeTable::parse_recoverable(text);
    let mut out = Vec::new();
    walk("", root.get_ref(), &mut out);
    out
}

/// The dotted key a byte offset sits on: the innermost key whose key or value holds it. A
/// syntax error can leave no key-value pair at all (`seed = = 1`); then the key is read off the
/// error's line, under the last `[section]` header above it.
fn key_at(text: &str, offset: usize) -> String {
    key_spans(text)
        .into_iter()
        .filter(|(_, span)| span.contains(&offset) || span.end == offset)
        .max_by_key(|(key, span)| (key.matches('.').count(), std::cmp::Reverse(span.len())))
        .map(|(key, _)| key)
        .unwrap_or_else(|| key_on_line(text, offset))
}

/// The `key` of the `key = …` line holding `offset`, under the last `[section]` above it.
fn key_on_line(text: &str, offset: usize) -> String {
    let line_no = line_of(text, offset);
    let mut section = String::new();
    let mut key = String::new();
    for (i, line) in text.lines().enumerate().take(line_no) {
        let t = line.trim();
        if t.starts_with('[') && !t.starts_with("[[") {
            section = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
        }
        if i + 1 == line_no {
            if let Some((k, _)) = t.split_once('=') {
                key = k.trim().trim_matches('"').to_string();
            }
        }
    }
    match (section.is_empty(), key.is_empty()) {
        (true, _) => key,
        (false, true) => section,
        (false, false) => format!("{section}.{key}"),
    }
}

/// Line of dotted `key` (`sim.maze.corridor_width`) in `text`.
pub(crate) fn line_of_key(text: &str, key: &str) -> Option<usize> {
    key_spans(text)
        .into_iter()
        .find(|(k, _)| k == key)
        .map(|(_, span)| line_of(text, span.start))
}

pub(crate) fn from_toml_error(origin: &str, text: &str, e: toml::de::Error) -> ConfigError {
    let (line, key) = match e.span() {
        Some(span) => (Some(line_of(text, span.start)), key_at(text, span.start)),
        None => (None, String::new()),
    };
    let mut message = e.message().trim().to_string();
    // serde names the unknown field in the message; make it the key when the span missed it.
    if let Some(rest) = message.strip_prefix("unknown field `") {
        if let Some((field, _)) = rest.split_once('`') {
            if !key.ends_with(field) {
                message = format!("unknown key `{field}`: {message}");
            }
        }
    }
    ConfigError {
        origin: origin.to_string(),
        line,
        key,
        message,
    }
}

/// TOML integers are 64-bit signed: the largest value a config can hold.
pub(crate) const MAX_TOML_INTEGER: &str = "9223372036854775807";

/// Sets dotted `key` to `value` (parsed as one TOML value, else taken as a string) in `table`.
fn set_key(table: &mut toml::Table, key: &str, value: &str) -> Result<(), String> {
    if value.contains(['\n', '\r']) {
        return Err("a --set value is one line; it contains a line break".into());
    }
    let digits = value.strip_prefix(['+', '-']).unwrap_or(value);
    if !digits.is_empty()
        && digits.bytes().all(|b| b.is_ascii_digit() || b == b'_')
        && value.replace('_', "").parse::<i64>().is_err()
    {
        return Err(format!(
            "integer {value} is out of range: config integers are at most {MAX_TOML_INTEGER} \
             (TOML's 64-bit signed integers)"
        ));
    }
    let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        // Exactly one value: `1 # x` is 1, but `1, w = 2` or anything that adds keys is no value.
        Ok(mut t) if t.len() == 1 => t.remove("v").expect("just parsed"),
        Ok(_) => return Err(format!("`{value}` is more than one value")),
        Err(_) => toml::Value::String(value.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("empty part in a dotted key".into());
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            _ => return Err(format!("`{p}` is a value, not a section")),
        };
    }
    t.insert(parts[parts.len() - 1].to_string(), parsed);
    Ok(())
}

/// `text` (a TOML document) as a table with every `KEY=VALUE` of `overrides` set in it, and the
/// keys set; a bad override is named (`--set KEY=VALUE`), a bad `text` by `origin` and line.
pub fn apply(
    origin: &str,
    text: &str,
    overrides: &[String],
) -> Result<(toml::Table, Vec<String>), ConfigError> {
    let mut table: toml::Table =
        toml::from_str(text).map_err(|e| from_toml_error(origin, text, e))?;
    let mut keys = Vec::new();
    for o in overrides {
        let (k, v) = split(o)?;
        set_key(&mut table, k, v).map_err(|m| override_error(o, k, m))?;
        keys.push(k.to_string());
    }
    Ok((table, keys))
}

/// A learner's settings text with `overrides` that each start with `section.` (`--set
/// learner.alpha=0.001`) set in it, without the prefix. With no override the text is returned
/// as it is (a third-party learner's settings need not be TOML); with one, it must be TOML.
pub fn apply_section(
    origin: &str,
    text: &str,
    section: &str,
    overrides: &[String],
) -> Result<String, ConfigError> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut table: toml::Table =
        toml::from_str(text).map_err(|e| from_toml_error(origin, text, e))?;
    for o in overrides {
        let (k, v) = split(o)?;
        let Some(key) = k.strip_prefix(section).and_then(|k| k.strip_prefix('.')) else {
            return Err(override_error(
                o,
                k,
                format!("only {section} settings are taken here ({section}.KEY=VALUE)"),
            ));
        };
        set_key(&mut table, key, v).map_err(|m| override_error(o, k, m))?;
    }
    Ok(toml::to_string(&table).expect("a table always serializes"))
}

fn split(o: &str) -> Result<(&str, &str), ConfigError> {
    let (k, v) = o.split_once('=').ok_or_else(|| {
        override_error(
            o,
            o.split('=').next().unwrap_or(""),
            "expected key=value".into(),
        )
    })?;
    Ok((k.trim(), v.trim()))
}

fn override_error(o: &str, key: &str, message: String) -> ConfigError {
    ConfigError {
        origin: format!("--set {o}"),
        line: None,
        key: key.to_string(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_section_override_sets_its_key_without_the_prefix() {
        let text = apply_section(
            "f",
            "alpha = 0.1\n",
            "learner",
            &["learner.alpha=0.5".into()],
        )
        .unwrap();
        assert_eq!(text.trim(), "alpha = 0.5");
        let text = apply_section("f", "", "learner", &["learner.encoding=vector".into()]).unwrap();
        assert_eq!(text.trim(), "encoding = \"vector\"");
    }

    #[test]
    fn a_section_override_of_another_section_or_without_a_value_is_named() {
        let e = apply_section("f", "", "learner", &["sim.seed=1".into()]).unwrap_err();
        assert_eq!(e.origin, "--set sim.seed=1");
        assert!(e.message.contains("learner.KEY=VALUE"), "{e}");
        let e = apply_section("f", "", "learner", &["learner.alpha".into()]).unwrap_err();
        assert!(e.message.contains("key=value"), "{e}");
    }

    #[test]
    fn without_overrides_a_learners_text_is_kept_as_it_is() {
        let text = "not toml at all: {";
        assert_eq!(apply_section("f", text, "learner", &[]).unwrap(), text);
    }
}
