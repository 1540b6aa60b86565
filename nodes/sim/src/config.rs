//! The simulator's configuration: every rate and noise figure of the robot, and the world it
//! runs in — a world file (`world`), or the built-in T-maze generated from `maze`.

use serde::{Deserialize, Serialize};

/// Geometry of the T-maze, in metres. The stem runs along +y from the start wall at y = 0 to the
/// junction at y = `stem_length`; the bar (the two arms) spans y ∈ [stem_length,
/// stem_length + corridor_width] and x ∈ [−arm_length − w/2, arm_length + w/2].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MazeConfig {
    /// Length of the stem corridor from the start wall to the junction. Default 2.5 m.
    pub stem_length: f64,
    /// Width of every corridor. Default 0.5 m (the robot is 0.2 m across).
    pub corridor_width: f64,
    /// Length of each arm beyond the stem's side wall. Default 1.0 m.
    pub arm_length: f64,
    /// Depth of the goal zone at each arm's end. Default 0.3 m.
    pub goal_depth: f64,
    /// Distance of the lamp from the start wall, along the stem. Default 1.0 m.
    pub lamp_position: f64,
}

impl Default for MazeConfig {
    fn default() -> Self {
        Self {
            stem_length: 2.5,
            corridor_width: 0.5,
            arm_length: 1.0,
            goal_depth: 0.3,
            lamp_position: 1.0,
        }
    }
}

impl MazeConfig {
    /// The maze's floor outline (a closed polygon, m, in the maze frame of [`crate::Pose`]):
    /// from the start wall's left corner, counter-clockwise. Its edges are the walls.
    pub fn outline(&self) -> Vec<(f64, f64)> {
        let (w, l, a) = (self.corridor_width, self.stem_length, self.arm_length);
        let h = w / 2.0;
        vec![
            (-h, 0.0),
            (h, 0.0),
            (h, l),
            (a + h, l),
            (a + h, l + w),
            (-a - h, l + w),
            (-a - h, l),
            (-h, l),
        ]
    }

    /// The goals: in the bar (y > `stem_length`), |x| beyond this edge is the right (x > 0) or
    /// the left goal zone, `goal_depth` deep at each arm's end.
    pub fn goal_edge(&self) -> f64 {
        self.arm_length + self.corridor_width / 2.0 - self.goal_depth
    }

    /// This maze as a world (not yet validated): the outline's edges as walls, goals `left`
    /// (0) and `right` (1), the lamp on for the right goal and seen from the stem, the start
    /// and the episode's rules from `robot` and `episode`. The numbers are the ones the
    /// simulator computed from `MazeConfig` before worlds were data, so the sensor readings
    /// are the same to the bit.
    pub fn world(&self, robot: &RobotConfig, episode: &EpisodeConfig) -> engram_world::World {
        use engram_world::{Aabb, Goal, Lamp, LampRule, Schedule, Segment, Start, View};
        let outline = self.outline();
        let walls = (0..outline.len())
            .map(|i| Segment {
                a: outline[i],
                b: outline[(i + 1) % outline.len()],
            })
            .collect();
        let (w, l) = (self.corridor_width, self.stem_length);
        let (edge, half) = (self.goal_edge(), self.arm_length + w / 2.0);
        let goals = vec![
            Goal {
                name: "left".into(),
                zone: Aabb {
                    min: (-half, l),
                    max: (-edge, l + w),
                },
            },
            Goal {
                name: "right".into(),
                zone: Aabb {
                    min: (edge, l),
                    max: (half, l + w),
                },
            },
        ];
        let schedule = match episode.light {
            LightSchedule::Alternate => Schedule::Cycle(vec![1, 0]),
            LightSchedule::Random => Schedule::Random(vec![1, 0]),
            LightSchedule::On => Schedule::Cycle(vec![1]),
            LightSchedule::Off => Schedule::Cycle(vec![0]),
        };
        engram_world::World {
            name: "tmaze".into(),
            description: "the T-maze of sim.maze".into(),
            origin: "(sim.maze)".into(),
            width: w,
            corridors: vec![
                engram_world::Corridor {
                    name: "stem".into(),
                    from: (0.0, w / 2.0),
                    to: (0.0, l + w / 2.0),
                },
                engram_world::Corridor {
                    name: "bar".into(),
                    from: (-self.arm_length, l + w / 2.0),
                    to: (self.arm_length, l + w / 2.0),
                },
            ],
            walls,
            start: Start {
                position: (0.0, robot.start_position),
                heading: std::f64::consts::FRAC_PI_2,
                offset: robot.start_offset,
                heading_offset: robot.start_heading_offset,
            },
            goals,
            schedule,
            lamps: vec![Lamp {
                name: "cue".into(),
                position: (0.0, self.lamp_position),
                axis: (0.0, 1.0),
                offset: w / 2.0,
                view: View {
                    origin: (0.0, 0.0),
                    axis: (0.0, 1.0),
                    from: 0.0,
                    until: l,
                    half_width: w / 2.0,
                },
                rule: LampRule::Goal(vec![1]),
                side: -1.0,
            }],
            reward_correct: episode.reward_correct,
            reward_wrong: episode.reward_wrong,
            timeout_frames: episode.timeout_frames,
        }
    }
}

/// The robot's body and drive, modelled on the CSEM Pele (differential drive, ~0.2 m across).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Body radius. Default 0.1 m.
    pub radius: f64,
    /// Distance between the wheels. Default 0.15 m.
    pub wheel_base: f64,
    /// Largest wheel speed the motors reach; commands are clamped to it. Default 0.3 m/s.
    pub max_wheel_speed: f64,
    /// Relative wheel slip: each wheel runs at command × (1 + N(0, σ)) per frame. Default 0.03.
    pub wheel_slip: f64,
    /// Relative noise of the wheel encoders that odometry integrates. Default 0.01.
    pub encoder_noise: f64,
    /// Start position noise (uniform ±, each axis). Default 0.03 m.
    pub start_offset: f64,
    /// Start heading noise (uniform ±). Default 0.05 rad.
    pub start_heading_offset: f64,
    /// Distance of the start position from the start wall. Default 0.3 m.
    pub start_position: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            radius: 0.1,
            wheel_base: 0.15,
            max_wheel_speed: 0.3,
            wheel_slip: 0.03,
            encoder_noise: 0.01,
            start_offset: 0.03,
            start_heading_offset: 0.05,
            start_position: 0.3,
        }
    }
}

/// The 4 side-looking IR distance sensors (Sharp GP2D02-like) and the light sensor.
///
/// IR readings are *proximity* in [0, 1]: `(1/d − 1/max) / (1/min − 1/max)`, so 1 at the minimum
/// range, 0 at or beyond the maximum (nothing seen) — the sensor's response is roughly inverse to
/// distance. The noise is larger and more irregular than Gaussian, as on the real robot: Gaussian
/// jitter plus spikes (a random reading) and dropouts (reads 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Nearest distance the IR sensors resolve. Default 0.1 m.
    pub ir_min_range: f64,
    /// Farthest distance the IR sensors see. Default 0.8 m.
    pub ir_max_range: f64,
    /// Sensor positions: distance ahead of (front pair) / behind (rear pair) the centre. Default 0.06 m.
    pub ir_forward_offset: f64,
    /// Sensor positions: distance to the side of the centre. Default 0.08 m.
    pub ir_side_offset: f64,
    /// Gaussian noise σ on IR proximity. Default 0.03.
    pub ir_noise: f64,
    /// Probability per reading of a spike (uniform random proximity). Default 0.02.
    pub ir_spike_probability: f64,
    /// Probability per reading of a dropout (reads 0). Default 0.01.
    pub ir_dropout_probability: f64,
    /// Probability per sensor and frame that a reflection burst starts: the sensor reads one
    /// wrong value for `ir_burst_frames` frames (specular walls, crosstalk — the irregular noise
    /// of the real robot). Default 0.02.
    pub ir_burst_probability: f64,
    /// Longest reflection burst, frames (a burst lasts 2..=this). Default 8.
    pub ir_burst_frames: u32,
    /// Light reading with the lamp off (ambient). Default 0.05.
    pub light_ambient: f64,
    /// Distance at which the lamp's reading falls to half. Default 0.35 m.
    pub light_falloff: f64,
    /// Gaussian noise σ on the light reading. Default 0.03.
    pub light_noise: f64,
    /// Fault injection: probability per frame that the frame is corrupted the way a glitching
    /// driver or a loose connector corrupts one — every value becomes NaN, +inf, −inf or a value
    /// far outside `[0, 1]` (each value's kind drawn at random). The source's sensor guard
    /// (`engram_bus::guard`) then holds each channel's last good value, so this measures what
    /// that rule costs a policy. Drawn from its own random stream: 0 leaves the session
    /// unchanged. Default 0.
    pub fault_probability: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            ir_min_range: 0.1,
            ir_max_range: 0.8,
            ir_forward_offset: 0.06,
            ir_side_offset: 0.08,
            ir_noise: 0.03,
            ir_spike_probability: 0.02,
            ir_dropout_probability: 0.01,
            ir_burst_probability: 0.02,
            ir_burst_frames: 8,
            light_ambient: 0.05,
            light_falloff: 0.35,
            light_noise: 0.03,
            fault_probability: 0.0,
        }
    }
}

/// Which episodes have the lamp on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LightSchedule {
    /// On in even episodes, off in odd ones.
    Alternate,
    /// On or off with probability ½, from the seed.
    Random,
    /// Always on.
    On,
    /// Always off.
    Off,
}

/// Episodes: rewards, timeout, the lamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    /// Reward at the goal the lamp pointed at (paper: 1). Default 1.0.
    pub reward_correct: f32,
    /// Reward at the other goal (paper: −0.5). Default −0.5.
    pub reward_wrong: f32,
    /// Frames after which a stuck episode ends with reward 0. Default 600 (2 min at 5 Hz).
    pub timeout_frames: u32,
    /// Lamp schedule. Default alternate.
    pub light: LightSchedule,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            reward_correct: 1.0,
            reward_wrong: -0.5,
            timeout_frames: 600,
            light: LightSchedule::Alternate,
        }
    }
}

/// Everything the simulated world needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Sensor frame rate (paper: ~5 Hz). Default 5.0 Hz.
    pub rate_hz: f64,
    /// Physics integration rate; a multiple of `rate_hz` is best. Default 50.0 Hz.
    pub physics_hz: f64,
    /// The world: a shipped world's name (`tmaze`, `double-tmaze`, `distractor`,
    /// `long-corridor`; `engram_world::BUILTIN_WORLDS`) or the path of a world file
    /// (`docs/worlds.md`). Unset: the T-maze generated from `maze`, `robot.start_*` and
    /// `episode` (configs and sessions from before worlds were data). Default unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world: Option<String>,
    /// Corridor width over the world's (or `maze.corridor_width`), m: the robustness checks
    /// vary it. Default unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world_width: Option<f64>,
    /// Start distance from the start corridor's end wall over the world's (or
    /// `robot.start_position`), m. Default unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world_start_distance: Option<f64>,
    /// Start heading noise, uniform ± rad, over the world's (or
    /// `robot.start_heading_offset`). Default unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world_heading_offset: Option<f64>,
    /// Maze geometry of the built-in T-maze (only without `world`).
    pub maze: MazeConfig,
    /// Robot body and drive.
    pub robot: RobotConfig,
    /// Sensors and their noise.
    pub sensors: SensorConfig,
    /// Episodes and rewards.
    pub episode: EpisodeConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            rate_hz: 5.0,
            physics_hz: 50.0,
            world: None,
            world_width: None,
            world_start_distance: None,
            world_heading_offset: None,
            maze: MazeConfig::default(),
            robot: RobotConfig::default(),
            sensors: SensorConfig::default(),
            episode: EpisodeConfig::default(),
        }
    }
}

/// The simulator's one error type.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A config value out of its range: the key (dotted, below `sim`) and why.
    #[error("invalid simulator config: `{key}`: {reason}")]
    InvalidConfig {
        /// Dotted key, e.g. `maze.corridor_width`.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The world (its file, or the T-maze `maze` generates) cannot be used: the world file's
    /// line and key.
    #[error("invalid world: {0}")]
    World(#[from] engram_world::WorldError),
    /// A bus operation of the source node failed (also: the pipeline did not come up).
    #[cfg(feature = "node")]
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
}

impl SimConfig {
    /// Checks every range; the first bad value comes back with its key.
    pub fn validate(&self) -> Result<(), SimError> {
        // Every value has a stated range, so no figure can stall or overflow the simulation.
        fn err(key: &str, reason: String) -> SimError {
            SimError::InvalidConfig {
                key: key.into(),
                reason,
            }
        }
        fn positive(key: &str, v: f64, hi: f64) -> Result<(), SimError> {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(())
            } else {
                Err(err(key, format!("must be a number in (0, {hi}], got {v}")))
            }
        }
        fn probability(key: &str, v: f64) -> Result<(), SimError> {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(err(
                    key,
                    format!("must be a probability in [0, 1], got {v}"),
                ))
            }
        }
        fn non_negative(key: &str, v: f64, hi: f64) -> Result<(), SimError> {
            if v.is_finite() && (0.0..=hi).contains(&v) {
                Ok(())
            } else {
                Err(err(key, format!("must be a number in [0, {hi}], got {v}")))
            }
        }
        fn reward(key: &str, v: f32) -> Result<(), SimError> {
            if v.is_finite() && v.abs() <= MAX_REWARD {
                Ok(())
            } else {
                Err(err(
                    key,
                    format!("must be a finite number in [-{MAX_REWARD}, {MAX_REWARD}], got {v}"),
                ))
            }
        }
        positive("rate_hz", self.rate_hz, MAX_RATE_HZ)?;
        positive("physics_hz", self.physics_hz, MAX_PHYSICS_HZ)?;
        if self.physics_hz < self.rate_hz {
            return Err(err(
                "physics_hz",
                format!(
                    "must be at least rate_hz ({}), got {}",
                    self.rate_hz, self.physics_hz
                ),
            ));
        }
        if self.physics_hz / self.rate_hz > MAX_SUBSTEPS as f64 {
            return Err(err(
                "physics_hz",
                format!(
                    "must be at most {MAX_SUBSTEPS} × rate_hz ({} Hz: {MAX_SUBSTEPS} physics steps                      per frame), got {}",
                    MAX_SUBSTEPS as f64 * self.rate_hz,
                    self.physics_hz
                ),
            ));
        }
        let mut m = self.maze.clone();
        if self.world.is_none() {
            m.corridor_width = self.world_width.unwrap_or(m.corridor_width);
        }
        let m = &m;
        let mut r = self.robot.clone();
        if self.world.is_none() {
            r.start_position = self.world_start_distance.unwrap_or(r.start_position);
            r.start_heading_offset = self.world_heading_offset.unwrap_or(r.start_heading_offset);
        }
        let r = &r;
        if self.world.is_some() {
            // A world file gives its own geometry, start, rewards and timeout: a value written
            // for the built-in maze beside it would be silently ignored, so it is refused.
            let (d, dr) = (MazeConfig::default(), RobotConfig::default());
            let refused = [
                ("maze", *m != d),
                ("episode", self.episode != EpisodeConfig::default()),
                (
                    "robot.start_position",
                    r.start_position != dr.start_position,
                ),
                ("robot.start_offset", r.start_offset != dr.start_offset),
                (
                    "robot.start_heading_offset",
                    r.start_heading_offset != dr.start_heading_offset,
                ),
            ];
            if let Some((key, _)) = refused.iter().find(|(_, set)| *set) {
                return Err(err(
                    key,
                    "applies to the built-in maze only; with `world` set, the world file gives \
                     it (or use world_width, world_start_distance, world_heading_offset)"
                        .into(),
                ));
            }
        }
        for (key, v) in [
            ("world_width", self.world_width),
            ("world_start_distance", self.world_start_distance),
            ("world_heading_offset", self.world_heading_offset),
        ] {
            if let Some(v) = v {
                non_negative(key, v, MAX_LENGTH)?;
            }
        }
        positive("maze.stem_length", m.stem_length, MAX_LENGTH)?;
        positive("maze.corridor_width", m.corridor_width, MAX_LENGTH)?;
        positive("maze.arm_length", m.arm_length, MAX_LENGTH)?;
        positive("maze.goal_depth", m.goal_depth, MAX_LENGTH)?;
        if m.goal_depth >= m.arm_length {
            return Err(err(
                "maze.goal_depth",
                format!(
                    "must be shorter than maze.arm_length ({}), got {}",
                    m.arm_length, m.goal_depth
                ),
            ));
        }
        if !(0.0..=m.stem_length).contains(&m.lamp_position) {
            return Err(err(
                "maze.lamp_position",
                format!(
                    "must lie in the stem, 0..={}, got {}",
                    m.stem_length, m.lamp_position
                ),
            ));
        }
        positive("robot.radius", r.radius, 10.0)?;
        if 2.0 * r.radius >= m.corridor_width {
            return Err(err(
                "maze.corridor_width",
                format!(
                    "must be wider than the robot (robot.radius {} m: {} m across), got {}",
                    r.radius,
                    2.0 * r.radius,
                    m.corridor_width
                ),
            ));
        }
        positive("robot.wheel_base", r.wheel_base, 10.0)?;
        positive("robot.max_wheel_speed", r.max_wheel_speed, 100.0)?;
        non_negative("robot.wheel_slip", r.wheel_slip, 1.0)?;
        non_negative("robot.encoder_noise", r.encoder_noise, 1.0)?;
        non_negative("robot.start_offset", r.start_offset, MAX_LENGTH)?;
        non_negative(
            "robot.start_heading_offset",
            r.start_heading_offset,
            std::f64::consts::PI,
        )?;
        if !(r.start_position >= r.radius && r.start_position < m.stem_length) {
            return Err(err(
                "robot.start_position",
                format!(
                    "must leave the robot inside the stem ({}..{}), got {}",
                    r.radius, m.stem_length, r.start_position
                ),
            ));
        }
        let s = &self.sensors;
        positive("sensors.ir_min_range", s.ir_min_range, MAX_LENGTH)?;
        positive("sensors.ir_max_range", s.ir_max_range, MAX_LENGTH)?;
        if s.ir_max_range <= s.ir_min_range {
            return Err(err(
                "sensors.ir_max_range",
                format!(
                    "must exceed sensors.ir_min_range ({}), got {}",
                    s.ir_min_range, s.ir_max_range
                ),
            ));
        }
        non_negative("sensors.ir_forward_offset", s.ir_forward_offset, 10.0)?;
        non_negative("sensors.ir_side_offset", s.ir_side_offset, 10.0)?;
        non_negative("sensors.ir_noise", s.ir_noise, 10.0)?;
        probability("sensors.ir_spike_probability", s.ir_spike_probability)?;
        probability("sensors.ir_dropout_probability", s.ir_dropout_probability)?;
        probability("sensors.ir_burst_probability", s.ir_burst_probability)?;
        if !(2..=MAX_BURST_FRAMES).contains(&s.ir_burst_frames) {
            return Err(err(
                "sensors.ir_burst_frames",
                format!("must be 2..={MAX_BURST_FRAMES}, got {}", s.ir_burst_frames),
            ));
        }
        non_negative("sensors.light_ambient", s.light_ambient, 1000.0)?;
        positive("sensors.light_falloff", s.light_falloff, MAX_LENGTH)?;
        non_negative("sensors.light_noise", s.light_noise, 1000.0)?;
        probability("sensors.fault_probability", s.fault_probability)?;
        let e = &self.episode;
        reward("episode.reward_correct", e.reward_correct)?;
        reward("episode.reward_wrong", e.reward_wrong)?;
        if !(1..=MAX_TIMEOUT_FRAMES).contains(&e.timeout_frames) {
            return Err(err(
                "episode.timeout_frames",
                format!("must be 1..={MAX_TIMEOUT_FRAMES}, got {}", e.timeout_frames),
            ));
        }
        self.world()?;
        Ok(())
    }

    /// The world this config runs: the world file or shipped world `world` with the
    /// `world_*` overrides, else the T-maze generated from `maze`, `robot.start_*` and
    /// `episode` — validated for the robot's radius either way.
    pub fn world(&self) -> Result<engram_world::World, SimError> {
        let radius = self.robot.radius;
        match &self.world {
            Some(name) => {
                let overrides = engram_world::Overrides {
                    width: self.world_width,
                    start_distance: self.world_start_distance,
                    heading_offset: self.world_heading_offset,
                };
                Ok(engram_world::load(name, &overrides, radius)?)
            }
            None => {
                let mut maze = self.maze.clone();
                let mut robot = self.robot.clone();
                maze.corridor_width = self.world_width.unwrap_or(maze.corridor_width);
                robot.start_position = self.world_start_distance.unwrap_or(robot.start_position);
                robot.start_heading_offset = self
                    .world_heading_offset
                    .unwrap_or(robot.start_heading_offset);
                let world = maze.world(&robot, &self.episode);
                let loc = engram_world::validate::Locations {
                    walls: vec![("maze".into(), None); world.walls.len()],
                    start: ("robot.start_position".into(), None),
                    goals: vec![("maze.goal_depth".into(), None); world.goals.len()],
                };
                engram_world::validate::check(&world, radius, &loc)
                    .map_err(|(key, _, reason)| SimError::InvalidConfig { key, reason })?;
                Ok(world)
            }
        }
    }
}

/// Highest sensor frame rate, Hz.
pub const MAX_RATE_HZ: f64 = 100_000.0;
/// Highest physics rate, Hz.
pub const MAX_PHYSICS_HZ: f64 = 1_000_000.0;
/// Most physics steps per sensor frame (`physics_hz / rate_hz`).
pub const MAX_SUBSTEPS: u32 = 1000;
/// Longest length of the maze (and sensor ranges), m.
pub const MAX_LENGTH: f64 = 1000.0;
/// Largest reward magnitude.
pub const MAX_REWARD: f32 = 1_000_000.0;
/// Longest reflection burst, frames.
pub const MAX_BURST_FRAMES: u32 = 1000;
/// Longest episode timeout, frames.
pub const MAX_TIMEOUT_FRAMES: u32 = 10_000_000;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid() {
        SimConfig::default().validate().unwrap();
    }

    #[test]
    fn a_corridor_narrower_than_the_robot_is_refused_naming_the_key() {
        let mut c = SimConfig::default();
        c.maze.corridor_width = 0.15;
        match c.validate() {
            Err(SimError::InvalidConfig { key, .. }) => assert_eq!(key, "maze.corridor_width"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unbounded_rates_and_rewards_are_refused_naming_the_key() {
        type Edit = fn(&mut SimConfig);
        let cases: [(&str, Edit); 6] = [
            ("physics_hz", |c| c.physics_hz = 1e9),
            ("physics_hz", |c| c.physics_hz = 1e5),
            ("rate_hz", |c| c.rate_hz = f64::INFINITY),
            ("episode.reward_correct", |c| {
                c.episode.reward_correct = f32::NAN
            }),
            ("episode.reward_wrong", |c| {
                c.episode.reward_wrong = f32::INFINITY
            }),
            ("episode.timeout_frames", |c| {
                c.episode.timeout_frames = u32::MAX
            }),
        ];
        for (key, set) in cases {
            let mut c = SimConfig::default();
            set(&mut c);
            match c.validate() {
                Err(SimError::InvalidConfig { key: k, .. }) => assert_eq!(k, key),
                other => panic!("{key}: {other:?}"),
            }
        }
    }

    #[test]
    fn every_shipped_world_is_a_valid_config() {
        for (name, _) in engram_world::BUILTIN_WORLDS {
            let c = SimConfig {
                world: Some(name.to_string()),
                ..Default::default()
            };
            c.validate().unwrap();
            assert_eq!(c.world().unwrap().name, *name);
        }
    }

    #[test]
    fn maze_keys_beside_a_world_are_refused_naming_the_key() {
        let mut c = SimConfig {
            world: Some("distractor".into()),
            ..Default::default()
        };
        c.episode.timeout_frames = 9;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`episode`") && e.contains("world file"), "{e}");
        c.episode = EpisodeConfig::default();
        c.robot.start_position = 0.5;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("robot.start_position"), "{e}");
        c.robot.start_position = RobotConfig::default().start_position;
        c.world_start_distance = Some(0.5);
        c.validate().unwrap();
    }

    #[test]
    fn a_bad_world_file_is_refused_naming_its_file_line_and_key() {
        let dir = std::env::temp_dir().join(format!("engram-sim-world-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("w.toml");
        let text = engram_world::builtin_text("tmaze")
            .unwrap()
            .replace("distance = 0.3", "distance = 0.02");
        std::fs::write(&path, &text).unwrap();
        let c = SimConfig {
            world: Some(path.display().to_string()),
            ..Default::default()
        };
        let e = c.validate().unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        let line = text.lines().position(|l| l == "[start]").unwrap() + 1;
        let want = format!("{}:{line}: key `start`", path.display());
        assert!(e.to_string().contains(&want), "{e}");
    }

    #[test]
    fn a_start_near_the_start_wall_of_the_legacy_maze_is_refused() {
        let c = SimConfig {
            world_start_distance: Some(0.05),
            ..Default::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("robot.start_position"), "{e}");
    }

    #[test]
    fn probabilities_outside_zero_one_are_refused() {
        let mut c = SimConfig::default();
        c.sensors.ir_spike_probability = 1.5;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("sensors.ir_spike_probability"), "{e}");
    }
}
