//! [`SensorRole`]: what a task does with each channel of the source's sensor layout — which
//! values steer the behaviors, which are noisy range readings (and so may be perturbed to
//! augment recorded episodes), and which carry the cue. Roles are read from channel names, never
//! from channel numbers, so they hold for any robot's layout.

/// Which wall a side-looking range sensor faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// It looks left.
    Left,
    /// It looks right.
    Right,
}

/// What a channel is to the task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorRole {
    /// A noisy range (IR proximity) reading: it may steer the behaviors and gets fresh noise,
    /// and on a side wall the pose and width perturbation, in augmented copies.
    Range {
        /// The wall it looks at, when known.
        side: Option<Side>,
        /// Behind the axle.
        rear: bool,
    },
    /// A cue reading (a light sensor): kept as recorded but for a per-copy gain.
    Cue,
    /// Anything else: kept as recorded.
    Other,
}

impl SensorRole {
    /// The role the corridor tasks give a channel named `name`: `ir…` is a range reading
    /// (`left`/`right` in the name: its side; `rear`/`back`: behind the axle), `light…` a cue.
    pub fn by_name(name: &str) -> Self {
        let n = name.to_ascii_lowercase();
        if n.starts_with("ir") {
            let side = if n.contains("left") {
                Some(Side::Left)
            } else if n.contains("right") {
                Some(Side::Right)
            } else {
                None
            };
            SensorRole::Range {
                side,
                rear: n.contains("rear") || n.contains("back"),
            }
        } else if n.starts_with("light") {
            SensorRole::Cue
        } else {
            SensorRole::Other
        }
    }
}
