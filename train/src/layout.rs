//! [`SensorLayout`]: the names and ranges of a session's sensor values, as the session recorded
//! them — a robot's announced layout (its hello, in the recorded config's `source.layout`), or
//! the simulator's for a simulator session — with each channel's role as the task gives it
//! ([`engram_task::Task::sensor_role`]). The augmentation reads which channels are noisy range
//! readings, which side they look at and which one is the cue from here, never from channel
//! numbers: on a 9-value robot whose light comes last, the cue is channel 8.

use serde::Serialize;

/// One sensor value of every frame.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SensorChannel {
    /// Its name, e.g. `ir_left_front` or `light`.
    pub name: String,
    /// The smallest value it gives.
    pub min: f32,
    /// The largest value it gives.
    pub max: f32,
}

pub use engram_task::{SensorRole as Role, Side};

/// The sensor layout of a dataset's sessions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorLayout {
    /// The channels, in frame order.
    pub sensors: Vec<SensorChannel>,
    /// Each channel's role, as the task gives it ([`SensorLayout::with_roles_of`]); empty: by
    /// the corridor tasks' naming ([`Role::by_name`]).
    #[serde(skip)]
    pub roles: Vec<Role>,
}

impl SensorLayout {
    /// The simulator's layout: 4 side IR sensors and the light, each in [0, 1].
    pub fn simulator() -> Self {
        Self::named(engram_sim::SENSOR_NAMES.iter().map(|n| n.to_string()))
    }

    /// `n` channels with no names the augmentation knows (`value0`, …), in [0, 1].
    pub fn unnamed(n: usize) -> Self {
        Self::named((0..n).map(|i| format!("value{i}")))
    }

    fn named(names: impl Iterator<Item = String>) -> Self {
        Self {
            sensors: names
                .map(|name| SensorChannel {
                    name,
                    min: 0.0,
                    max: 1.0,
                })
                .collect(),
            roles: Vec::new(),
        }
    }

    /// The layout a session recorded in its config text (`source.layout.sensors`, a robot's
    /// hello); `None` when the config holds none (a simulator session), `Err` with the reason
    /// when it holds one that does not parse.
    pub fn of_config(config_text: &str) -> Result<Option<Self>, String> {
        let table: toml::Table = config_text
            .parse()
            .map_err(|e: toml::de::Error| e.message().to_string())?;
        let Some(sensors) = table
            .get("source")
            .and_then(|s| s.get("layout"))
            .and_then(|l| l.get("sensors"))
        else {
            return Ok(None);
        };
        let sensors: Vec<SensorChannel> = sensors
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| format!("source.layout.sensors: {}", e.message()))?;
        Ok(Some(Self {
            sensors,
            roles: Vec::new(),
        }))
    }

    /// Values per frame.
    pub fn len(&self) -> usize {
        self.sensors.len()
    }

    /// True when it has no channel.
    pub fn is_empty(&self) -> bool {
        self.sensors.is_empty()
    }

    /// The layout with each channel's role as `task` gives it.
    pub fn with_roles_of(mut self, task: &dyn engram_task::Task) -> Self {
        self.roles = self
            .sensors
            .iter()
            .map(|c| task.sensor_role(&c.name))
            .collect();
        self
    }

    /// The role of channel `k`: the task's, else by its name.
    pub fn role(&self, k: usize) -> Role {
        match (self.roles.get(k), self.sensors.get(k)) {
            (Some(r), _) => *r,
            (None, Some(c)) => Role::by_name(&c.name),
            (None, None) => Role::Other,
        }
    }

    /// The noisy range channels.
    pub fn range_channels(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&k| matches!(self.role(k), Role::Range { .. }))
            .collect()
    }

    /// The cue channel (the first one whose role is the cue).
    pub fn cue_channel(&self) -> Option<usize> {
        (0..self.len()).find(|&k| self.role(k) == Role::Cue)
    }

    /// Channel `k`'s range, (0, 1) when it has no sound one.
    pub fn range(&self, k: usize) -> (f32, f32) {
        match self.sensors.get(k) {
            Some(c) if c.min.is_finite() && c.max.is_finite() && c.max > c.min => (c.min, c.max),
            _ => (0.0, 1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_simulators_layout_has_four_side_ir_sensors_and_the_light_last() {
        let l = SensorLayout::simulator();
        assert_eq!(l.range_channels(), vec![0, 1, 2, 3]);
        assert_eq!(l.cue_channel(), Some(4));
        assert_eq!(
            l.role(1),
            Role::Range {
                side: Some(Side::Left),
                rear: true
            }
        );
        assert_eq!(
            l.role(2),
            Role::Range {
                side: Some(Side::Right),
                rear: false
            }
        );
    }

    #[test]
    fn a_robots_layout_is_read_from_its_recorded_config() {
        let text = r#"
[source]
kind = "serial"
[source.layout]
rate_hz = 5.0
sensors = [
  { name = "ir_left_front", min = 0.0, max = 1.0 },
  { name = "ir_front", min = 0.0, max = 1.0 },
  { name = "ir_right_rear", min = 0.0, max = 1.0 },
  { name = "light", min = 0.0, max = 4.0 },
]
"#;
        let l = SensorLayout::of_config(text).unwrap().unwrap();
        assert_eq!(l.cue_channel(), Some(3));
        assert_eq!(l.range_channels(), vec![0, 1, 2]);
        assert_eq!(
            l.role(1),
            Role::Range {
                side: None,
                rear: false
            }
        );
        assert_eq!(l.range(3), (0.0, 4.0));
        assert_eq!(
            SensorLayout::of_config("[source]\nkind = \"sim\"").unwrap(),
            None
        );
        assert!(SensorLayout::of_config("[source.layout]\nsensors = 3").is_err());
        assert_eq!(SensorLayout::unnamed(3).cue_channel(), None);
    }
}
