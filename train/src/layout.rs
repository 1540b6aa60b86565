//! [`SensorLayout`]: the names and ranges of a session's sensor values, as the session recorded
//! them — a robot's announced layout (its hello, in the recorded config's `source.layout`), or
//! the simulator's for a simulator session. The augmentation reads which channels are IR
//! distances, which side they look at and which one is the light from here, never from T-maze
//! index constants: on a 9-value robot whose light comes last, the light is channel 8.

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

/// Which wall an IR distance sensor looks at, by its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The name says `left`.
    Left,
    /// The name says `right`.
    Right,
}

/// What the augmentation does with a channel, read from its name (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// An IR distance sensor (name starting `ir`): fresh noise; on a side wall, the pose and
    /// width perturbation through the IR model. `rear` says it sits behind the axle.
    Ir {
        /// The wall it looks at, when its name says.
        side: Option<Side>,
        /// Behind the axle (`rear` or `back` in its name).
        rear: bool,
    },
    /// The light sensor (name starting `light`).
    Light,
    /// Anything else: kept as recorded.
    Other,
}

/// The sensor layout of a dataset's sessions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorLayout {
    /// The channels, in frame order.
    pub sensors: Vec<SensorChannel>,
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
        Ok(Some(Self { sensors }))
    }

    /// Values per frame.
    pub fn len(&self) -> usize {
        self.sensors.len()
    }

    /// True when it has no channel.
    pub fn is_empty(&self) -> bool {
        self.sensors.is_empty()
    }

    /// The role of channel `k` (module docs).
    pub fn role(&self, k: usize) -> Role {
        let Some(c) = self.sensors.get(k) else {
            return Role::Other;
        };
        let name = c.name.to_ascii_lowercase();
        if name.starts_with("ir") {
            let side = if name.contains("left") {
                Some(Side::Left)
            } else if name.contains("right") {
                Some(Side::Right)
            } else {
                None
            };
            Role::Ir {
                side,
                rear: name.contains("rear") || name.contains("back"),
            }
        } else if name.starts_with("light") {
            Role::Light
        } else {
            Role::Other
        }
    }

    /// The IR channels.
    pub fn ir_channels(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&k| matches!(self.role(k), Role::Ir { .. }))
            .collect()
    }

    /// The light channel (the first one named `light…`).
    pub fn light_channel(&self) -> Option<usize> {
        (0..self.len()).find(|&k| self.role(k) == Role::Light)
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
        assert_eq!(l.ir_channels(), vec![0, 1, 2, 3]);
        assert_eq!(l.light_channel(), Some(4));
        assert_eq!(
            l.role(1),
            Role::Ir {
                side: Some(Side::Left),
                rear: true
            }
        );
        assert_eq!(
            l.role(2),
            Role::Ir {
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
        assert_eq!(l.light_channel(), Some(3));
        assert_eq!(l.ir_channels(), vec![0, 1, 2]);
        assert_eq!(
            l.role(1),
            Role::Ir {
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
        assert_eq!(SensorLayout::unnamed(3).light_channel(), None);
    }
}
