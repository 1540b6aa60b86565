//! engram-world: worlds as data. A world is a TOML file — corridors (or raw wall segments),
//! the start and its randomisation, cue lamps with their rule, goal zones with their rewards,
//! and a timeout — parsed, validated and resolved to the plane geometry a simulator, a scene
//! or a plot needs. No bus, no randomness of its own: the simulator draws through [`Draw`].
//!
//! - [`World`] — walls, [`Start`], [`Goal`]s, the goal [`Schedule`], [`Lamp`]s with their
//!   [`LampRule`] and light model; [`World::begin`] draws an episode's goal and lamps (the
//!   bitmask of lamps on is the cue code), [`World::light`] the light at a point,
//!   [`World::goal_at`] the goal a point is in.
//! - [`load`], [`builtin`], [`parse`] — from a file, a shipped world ([`BUILTIN_WORLDS`]:
//!   `tmaze`, `double-tmaze`, `distractor`, `long-corridor`) or text, with [`Overrides`]
//!   (corridor width, start distance, heading noise) applied before the checks.
//! - [`WorldError`] — the file, the line and the key of what is wrong: walls that overlap or
//!   do not close, a start in or too near a wall, a goal a robot of the given radius cannot
//!   reach ([`validate`]).
//!
//! The format, the light model and the checks are described in `docs/worlds.md`.
//!
//! ```
//! let world = engram_world::builtin("tmaze", &Default::default(), 0.1).unwrap();
//! assert_eq!(world.goals.len(), 2);
//! // The robot starts 0.3 m up the stem, facing up it.
//! assert_eq!(world.start.position, (0.0, 0.3));
//! // The lamp is on for the right goal: cue code 1.
//! struct Even;
//! impl engram_world::Draw for Even {
//!     fn coin(&mut self) -> bool { true }
//!     fn below(&mut self, _: usize) -> usize { 0 }
//! }
//! let draw = world.begin(0, &mut Even);
//! assert_eq!((world.goals[draw.goal].name.as_str(), draw.lamps), ("right", 1));
//! ```
#![deny(missing_docs)]

mod error;
pub mod geometry;
mod spec;
pub mod validate;
mod world;

use std::path::Path;

pub use error::WorldError;
pub use geometry::{Aabb, Point, Segment};
pub use spec::{parse, Overrides, MAX_LAMPS, MAX_WORLD_BYTES};
pub use world::{Corridor, Draw, EpisodeDraw, Goal, Lamp, LampRule, Schedule, Start, View, World};

/// The shipped worlds: (name, TOML text).
pub const BUILTIN_WORLDS: &[(&str, &str)] = &[
    ("tmaze", include_str!("../../worlds/tmaze.toml")),
    (
        "double-tmaze",
        include_str!("../../worlds/double-tmaze.toml"),
    ),
    ("distractor", include_str!("../../worlds/distractor.toml")),
    (
        "long-corridor",
        include_str!("../../worlds/long-corridor.toml"),
    ),
];

/// The text of the shipped world `name`.
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTIN_WORLDS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
}

/// The shipped world `name` ([`BUILTIN_WORLDS`]) for a robot of `radius`.
pub fn builtin(name: &str, overrides: &Overrides, radius: f64) -> Result<World, WorldError> {
    let text = builtin_text(name).ok_or_else(|| WorldError {
        file: name.to_string(),
        line: None,
        key: String::new(),
        message: format!(
            "no built-in world of that name (the built-in worlds: {})",
            names()
        ),
    })?;
    parse(&format!("(built-in {name})"), text, overrides, radius)
}

fn names() -> String {
    BUILTIN_WORLDS
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// A shipped world's name, else a path to a world file: what `sim.world` holds.
pub fn load(name_or_path: &str, overrides: &Overrides, radius: f64) -> Result<World, WorldError> {
    if builtin_text(name_or_path).is_some() {
        return builtin(name_or_path, overrides, radius);
    }
    let path = Path::new(name_or_path);
    let fail = |message: String| WorldError {
        file: name_or_path.to_string(),
        line: None,
        key: String::new(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| {
        fail(match e.kind() {
            std::io::ErrorKind::NotFound => format!(
                "no such world file, and no built-in world of that name (the built-in worlds: {})",
                names()
            ),
            _ => format!("cannot read the world file: {e}"),
        })
    })?;
    if meta.len() > MAX_WORLD_BYTES {
        return Err(fail(format!(
            "the world file is larger than {} KiB; a world is a few KiB of TOML",
            MAX_WORLD_BYTES / 1024
        )));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| fail(format!("cannot read the world file as UTF-8 text: {e}")))?;
    parse(name_or_path, &text, overrides, radius)
}
