//! The crate's one error: a world problem names the file, the line and the key.

/// A world file (or a generated world) that cannot be used: where, which key, what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{file}{}{}: {message}",
    line.map(|l| format!(":{l}")).unwrap_or_default(),
    if key.is_empty() { String::new() } else { format!(": key `{key}`") }
)]
pub struct WorldError {
    /// The world file, `(built-in NAME)`, or what generated the world.
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Dotted key in the world file (`goal[1].depth`), empty when the whole file is meant.
    pub key: String,
    /// What is wrong.
    pub message: String,
}
