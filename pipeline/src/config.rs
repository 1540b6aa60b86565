//! The pipeline configuration file: one TOML document, sections per node, every value checked
//! before any process starts. Errors name the file, the line and the key.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use engram_aravq::node::ExtractorOptions;
use engram_aravq::AravqConfig;
use engram_bus::ClockMode;
use engram_policy::{ExploreConfig, LearnerConfig};
use engram_sim::SimConfig;
use engram_task::ExecutorConfig;

use crate::overrides::{from_toml_error, line_of_key, MAX_TOML_INTEGER};
use crate::{ConfigError, PipelineError};

/// `[pipeline]`: name, clock, seed, episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineSection {
    /// Names the bus: services are `engram/<name>/<topic>`. Default "tmaze".
    pub name: String,
    /// lockstep (deterministic) or realtime. Default lockstep.
    pub clock: ClockMode,
    /// Seed of every random choice in the pipeline. Default 1.
    pub seed: u64,
    /// Episodes to run; 0 runs until stopped. Default 20.
    pub episodes: u32,
    /// Longest a node waits for a peer before it reports it gone. Default 10000 ms.
    pub peer_timeout_ms: u64,
    /// The nodes `engram run` starts on this host (`source`, `aravq`, `executor`, `policy`,
    /// `recorder`, `bridge`); empty: all but the bridge (one host). A split pipeline lists each
    /// half's own.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub nodes: Vec<String>,
    /// Recordings and `engram view` carry the scene: the robot's world as standard ROS 2
    /// messages (`/scene/*`, `/tf`; engram-scene). Default true.
    pub scene: bool,
}

impl Default for PipelineSection {
    fn default() -> Self {
        Self {
            name: "tmaze".into(),
            clock: ClockMode::Lockstep,
            seed: 1,
            episodes: 20,
            peer_timeout_ms: 10_000,
            nodes: Vec::new(),
            scene: true,
        }
    }
}

/// `[bus]`: channel quality of service, shared by every process of the pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusSection {
    /// Samples a subscriber can hold, 4..=65536. Default 256. In lockstep a recorded source runs
    /// at most buffer / 2 − 2 frames ahead of the recorder (engram_bus::lockstep).
    pub buffer: usize,
    /// Spin before blocking on a receive, 0..=1000 µs. Default 0 (spinning loses on 2 cores).
    pub spin_us: u64,
    /// Then look again after each `sched_yield` for this long before blocking, 0..=100000 µs.
    /// Default: [`DEFAULT_LOCKSTEP_YIELD_US`] in lockstep (a waiter stays runnable, so no hop
    /// of a frame pays a wake-up), 0 in realtime (a wait there is a frame period long).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub yield_us: Option<u64>,
}

impl Default for BusSection {
    fn default() -> Self {
        Self {
            buffer: 256,
            spin_us: 0,
            yield_us: None,
        }
    }
}

/// `bus.yield_us` when it is not set and the clock is lockstep (BENCHMARKS.md, "Where a
/// lockstep frame's time goes").
pub const DEFAULT_LOCKSTEP_YIELD_US: u64 = 500;
/// The largest `bus.yield_us`.
pub const MAX_YIELD_US: u64 = 100_000;

/// Where sensor frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    /// The built-in T-maze simulator (`[sim]`).
    Sim,
    /// A recorded session (`[replay]`).
    Replay,
    /// A robot on a serial port (`source.port`, `source.baud`), speaking nodes/serial/PROTOCOL.md.
    Serial,
    /// A robot on a TCP socket (`source.address`), speaking the same protocol.
    Tcp,
}

impl SourceKind {
    /// A robot (serial or TCP), paced by its own frame rate.
    pub fn is_hardware(self) -> bool {
        matches!(self, SourceKind::Serial | SourceKind::Tcp)
    }
}

fn weights_error(e: engram_aravq::AravqError) -> (String, String) {
    match e {
        engram_aravq::AravqError::InvalidConfig { field, reason, .. } => {
            (format!("aravq.{field}"), reason)
        }
        other => ("aravq.weights".to_string(), other.to_string()),
    }
}

/// `[replay]`: a recorded session as the source (`source.kind = "replay"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplaySection {
    /// The session (MCAP) to replay. Required with `source.kind = "replay"`.
    pub file: Option<PathBuf>,
    /// Speed over the recorded timing in realtime (2.0 = twice as fast). Default 1.0.
    pub rate: f64,
    /// Start again at the end. Default false.
    pub looping: bool,
}

impl Default for ReplaySection {
    fn default() -> Self {
        Self {
            file: None,
            rate: 1.0,
            looping: false,
        }
    }
}

/// `[source]`: where frames come from; the link settings of a robot (`serial`, `tcp`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SourceSection {
    /// Source kind. Default sim.
    pub kind: SourceKind,
    /// `serial`: the robot's serial port. Default "/dev/ttyUSB0".
    pub port: PathBuf,
    /// `serial`: bits per second, 1..=4000000. Default 115200.
    pub baud: u32,
    /// `tcp`: the robot's `host:port`. Default "192.168.4.1:5760".
    pub address: String,
    /// Longest wait for the robot's hello after a connect, 1..=60000 ms. Default 3000.
    pub hello_timeout_ms: u64,
    /// Longest wait between reconnect attempts (the backoff doubles from 100 ms up to this),
    /// 100..=60000 ms. Default 2000.
    pub reconnect_max_ms: u64,
    /// No byte from the robot for this long means the link is dead, 100..=60000 ms.
    /// Default 2000.
    pub silence_timeout_ms: u64,
    /// Longest wait for the executor's answer to a frame, 1..=10000 ms. Default 100.
    pub motor_wait_ms: u64,
    /// Frames faster than the rate the robot's hello announces: `drop` (the pipeline keeps to
    /// the announced rate) or `pass` (an emulator running faster than real time, `--speed` or
    /// `--lockstep`); counted and warned about either way (engram_serial::rate). Default drop.
    pub fast_frames: engram_serial::FastFrames,
    /// The robot's announced layout. `engram run` writes it from the robot's hello into the
    /// config every node reads; leave it unset.
    pub layout: Option<engram_serial::Hello>,
    /// `serial`/`tcp`: the robot drives itself (its policy on board, `engram export --c`): the
    /// host records its frames and its decisions (on `motor`) and begins episodes, and sends
    /// no motor command; `engram run` starts no aravq, executor or policy node. Default false.
    pub robot_drives: bool,
}

impl Default for SourceSection {
    fn default() -> Self {
        Self {
            kind: SourceKind::Sim,
            port: "/dev/ttyUSB0".into(),
            baud: 115_200,
            address: "192.168.4.1:5760".into(),
            hello_timeout_ms: 3000,
            reconnect_max_ms: 2000,
            silence_timeout_ms: 2000,
            motor_wait_ms: 100,
            fast_frames: engram_serial::FastFrames::Drop,
            layout: None,
            robot_drives: false,
        }
    }
}

/// What fills the policy slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// The exploration policy (`[explore]`).
    Explore,
    /// A learner plugin (`[learner]`).
    Learner,
}

/// `[policy]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicySection {
    /// Policy kind. Default explore.
    pub kind: PolicyKind,
}

impl Default for PolicySection {
    fn default() -> Self {
        Self {
            kind: PolicyKind::Explore,
        }
    }
}

/// The whole pipeline configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// `task`: the task the pipeline runs (a built-in task's name, [`engram_task::BUILTIN_TASKS`],
    /// or a task file's path, [`engram_task::file`]):
    /// its behaviors, feasibility and cue. Default `tmaze`.
    #[serde(default = "default_task")]
    pub task: String,
    /// `[pipeline]`.
    pub pipeline: PipelineSection,
    /// `[bus]`.
    pub bus: BusSection,
    /// `[source]`.
    pub source: SourceSection,
    /// `[sim]`: the simulated world.
    pub sim: SimConfig,
    /// `[replay]`: the recorded session, when it is the source.
    pub replay: ReplaySection,
    /// `[aravq]`: the event extractor's parameters.
    pub aravq: AravqConfig,
    /// `[extractor]`: the extractor node's model-vector files.
    pub extractor: ExtractorOptions,
    /// `[executor]`: the behaviors.
    pub executor: ExecutorConfig,
    /// `[policy]`.
    pub policy: PolicySection,
    /// `[explore]`: the exploration policy.
    pub explore: ExploreConfig,
    /// `[learner]`: the learner plugin in the policy slot.
    pub learner: LearnerConfig,
    /// `[bridge]`: the topics that cross to the other half of a split pipeline.
    pub bridge: engram_bridge::BridgeConfig,
}

fn default_task() -> String {
    engram_task::DEFAULT_TASK.to_string()
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            task: default_task(),
            pipeline: Default::default(),
            bus: Default::default(),
            source: Default::default(),
            sim: Default::default(),
            replay: Default::default(),
            aravq: Default::default(),
            extractor: Default::default(),
            executor: Default::default(),
            policy: Default::default(),
            explore: Default::default(),
            learner: Default::default(),
            bridge: Default::default(),
        }
    }
}

/// Most episodes a run can be asked for (0 runs until stopped).
pub const MAX_EPISODES: u32 = 100_000_000;
/// Longest peer timeout, ms (1 h).
pub const MAX_PEER_TIMEOUT_MS: u64 = 3_600_000;
/// Smallest subscriber buffer, samples.
pub const MIN_BUFFER: usize = 4;
/// Longest receive spin, µs.
pub const MAX_SPIN_US: u64 = 1000;
/// Most event categories a learner's input can have.
pub const MAX_CATEGORIES: usize = 65_536;

/// Largest config file read, bytes: a pipeline config is a few KiB; this keeps `run /dev/zero`
/// or a huge file from filling memory.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// The configs engram ships, by name (`configs/NAME.toml` in the checkout): a command given a
/// CONFIG that is no file but one of these names takes the built-in one, so an installed
/// `engram` needs no checkout; `engram config show NAME` prints one to edit.
pub const BUILTIN_CONFIGS: &[(&str, &str)] = &[
    ("sim-tmaze", include_str!("../../configs/sim-tmaze.toml")),
    (
        "hardware-serial",
        include_str!("../../configs/hardware-serial.toml"),
    ),
    (
        "hardware-tcp",
        include_str!("../../configs/hardware-tcp.toml"),
    ),
    (
        "replay-tmaze",
        include_str!("../../configs/replay-tmaze.toml"),
    ),
    (
        "split-learner",
        include_str!("../../configs/split-learner.toml"),
    ),
    (
        "split-robot",
        include_str!("../../configs/split-robot.toml"),
    ),
];

/// The built-in config a command takes when it is given none: the simulated T-maze.
pub const DEFAULT_CONFIG: &str = "sim-tmaze";

/// The built-in config called `name` (with or without `configs/` and `.toml`).
pub fn builtin_config(name: &str) -> Option<&'static str> {
    let name = name.strip_prefix("configs/").unwrap_or(name);
    let name = name.strip_suffix(".toml").unwrap_or(name);
    BUILTIN_CONFIGS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

impl PipelineConfig {
    /// The built-in config `name` ([`BUILTIN_CONFIGS`]) with `overrides`; never a file, whatever
    /// the current directory holds.
    pub fn builtin(name: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        let text = builtin_config(name).unwrap_or_else(|| panic!("no built-in config {name}"));
        Self::parse(&format!("(built-in {name})"), text, overrides)
    }

    /// The config file (or built-in name) `path`, else the built-in `builtin`, with
    /// `overrides`: what every command given an optional CONFIG takes.
    pub fn load_or_builtin(
        path: Option<&Path>,
        builtin: &str,
        overrides: &[String],
    ) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::load(p, overrides),
            None => Self::builtin(builtin, overrides),
        }
    }

    /// Reads `path`, applies `overrides` (`key=value`), checks every value. A `path` that is no
    /// file but names a built-in config ([`BUILTIN_CONFIGS`]) is that one.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let origin = path.display().to_string();
        if !path.exists() {
            if let Some(text) = path.to_str().and_then(builtin_config) {
                return Self::parse(&format!("(built-in {origin})"), text, overrides);
            }
        }
        let fail = |message: String| ConfigError {
            origin: origin.clone(),
            line: None,
            key: String::new(),
            message,
        };
        let file = std::fs::File::open(path).map_err(|e| {
            let names: Vec<&str> = BUILTIN_CONFIGS.iter().map(|(n, _)| *n).collect();
            fail(match e.kind() {
                std::io::ErrorKind::NotFound => format!(
                    "no such config file, and no built-in config of that name (the built-in \
                     configs: {})",
                    names.join(", ")
                ),
                _ => format!("cannot read the config file: {e}"),
            })
        })?;
        // Read at most one byte past the limit: an endless or huge file fails fast.
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(
            &mut std::io::Read::take(file, MAX_CONFIG_BYTES + 1),
            &mut bytes,
        )
        .map_err(|e| fail(format!("cannot read the config file: {e}")))?;
        if bytes.len() as u64 > MAX_CONFIG_BYTES {
            return Err(fail(format!(
                "the config file is larger than {} KiB; a pipeline config is a few KiB of TOML",
                MAX_CONFIG_BYTES / 1024
            )));
        }
        let text = String::from_utf8(bytes)
            .map_err(|e| fail(format!("the config file is not UTF-8 text: {e}")))?;
        Self::parse(&origin, &text, overrides)
    }

    /// The config a session was recorded with (its `engram` metadata record), with
    /// `overrides`; the built-in defaults when the file holds none.
    pub fn of_session(path: &Path, overrides: &[String]) -> Result<Self, PipelineError> {
        let text = engram_replay::read_metadata(path, "engram")
            .map_err(|source| PipelineError::Session {
                file: path.to_path_buf(),
                source,
            })?
            .and_then(|m| m.get("config").cloned())
            .unwrap_or_default();
        let origin = format!("{} (its recorded config)", path.display());
        // Resolved by the engram that recorded it: a frame period an older one left beside
        // another sim.rate_hz is taken from the rate, not refused.
        Ok(Self::parse_as(&origin, &text, overrides, false)?)
    }

    /// As [`PipelineConfig::load`], from text; `origin` names it in errors.
    pub fn parse(origin: &str, text: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        Self::parse_as(origin, text, overrides, true)
    }

    /// [`PipelineConfig::parse`]; `strict`: a written `executor.frame_period` that is not the
    /// simulator's (1 / `sim.rate_hz`) is refused (a user's config) rather than replaced (a
    /// recorded one).
    fn parse_as(
        origin: &str,
        text: &str,
        overrides: &[String],
        strict: bool,
    ) -> Result<Self, ConfigError> {
        let mut config: PipelineConfig =
            toml::from_str(text).map_err(|e| from_toml_error(origin, text, e))?;
        let mut overridden = Vec::new();
        if !overrides.is_empty() {
            let (table, keys) = crate::overrides::apply(origin, text, overrides)?;
            overridden = keys;
            let merged = toml::to_string(&table).expect("a table always serializes");
            config = toml::from_str(&merged).map_err(|e| {
                let mut err = from_toml_error("--set", &merged, e);
                err.line = None;
                err.origin = format!("--set {}", err.key);
                err
            })?;
        }
        // The simulator's frame period is 1 / sim.rate_hz, in either clock: the executor's turn
        // controller takes it from the source, as from a robot's announced rate. A different
        // value written by hand is refused, not replaced silently.
        if config.source.kind == SourceKind::Sim && config.sim.rate_hz > 0.0 {
            let period = 1.0 / config.sim.rate_hz;
            let key = "executor.frame_period".to_string();
            let by_set = overridden.contains(&key);
            let written = by_set || line_of_key(text, &key).is_some();
            if strict && written && (config.executor.frame_period - period).abs() > 1e-9 * period {
                let message = format!(
                    "with the simulator as the source the frame period is 1 / sim.rate_hz = \
                     {period} s, got {}: leave it unset",
                    config.executor.frame_period
                );
                return Err(ConfigError {
                    origin: if by_set {
                        format!("--set {key}")
                    } else {
                        origin.to_string()
                    },
                    line: if by_set {
                        None
                    } else {
                        line_of_key(text, &key)
                    },
                    key,
                    message,
                });
            }
            config.executor.frame_period = period;
        }
        // A task file's path as every node, the recording and the bundle will hold it: absolute
        // (relative to the current directory, as `sim.world`'s).
        if engram_task::file::is_task_file(&config.task) {
            if let Ok(p) = std::path::absolute(&config.task) {
                config.task = p.to_string_lossy().into_owned();
            }
        }
        // A world file's path too, so that sessions and bundles record where it is.
        if let Some(w) = &config.sim.world {
            if engram_sim::engram_world::builtin_text(w).is_none() {
                if let Ok(p) = std::path::absolute(w) {
                    config.sim.world = Some(p.to_string_lossy().into_owned());
                }
            }
        }
        // The simulator runs the task's world unless the config names one (the T-maze's is the
        // legacy `[sim.maze]`, which generates the same world).
        if config.sim.world.is_none() {
            if let Ok(task) = config.task_impl() {
                if task.world() != engram_task::DEFAULT_TASK {
                    config.sim.world = Some(task.world().to_string());
                }
            }
        }
        // ARAVQ's weights by sensor name, where the names are known: the simulator's, or a
        // layout given in the config. A robot's come with its hello, a replayed session's with
        // the session (`engram run` folds them in then).
        let weighted = match config.sensor_names() {
            Some(names) => config.aravq.apply_weights(&names).map_err(weights_error),
            None => Ok(()),
        };
        weighted
            .and_then(|()| config.validate())
            .map_err(|(key, message)| {
                if overridden.contains(&key) {
                    ConfigError {
                        origin: format!("--set {key}"),
                        line: None,
                        key,
                        message,
                    }
                } else {
                    ConfigError {
                        origin: origin.to_string(),
                        line: line_of_key(text, &key),
                        key,
                        message,
                    }
                }
            })?;
        Ok(config)
    }

    /// Checks ranges across sections; the error is (dotted key, message).
    pub fn validate(&self) -> Result<(), (String, String)> {
        engram_bus::validate_pipeline_name(&self.pipeline.name)
            .map_err(|e| ("pipeline.name".to_string(), e.to_string()))?;
        let p = &self.pipeline;
        if p.seed > i64::MAX as u64 {
            return Err((
                "pipeline.seed".into(),
                format!("must be 0..={MAX_TOML_INTEGER}, got {}", p.seed),
            ));
        }
        if p.episodes > MAX_EPISODES {
            return Err((
                "pipeline.episodes".into(),
                format!(
                    "must be 0..={MAX_EPISODES} (0: until stopped), got {}",
                    p.episodes
                ),
            ));
        }
        if !(1..=MAX_PEER_TIMEOUT_MS).contains(&p.peer_timeout_ms) {
            return Err((
                "pipeline.peer_timeout_ms".into(),
                format!(
                    "must be 1..={MAX_PEER_TIMEOUT_MS} (1 h), got {}",
                    p.peer_timeout_ms
                ),
            ));
        }
        if !(MIN_BUFFER..=1 << 16).contains(&self.bus.buffer) {
            return Err((
                "bus.buffer".into(),
                format!(
                    "must be {MIN_BUFFER}..=65536 (a frame can put an episode end and the next \
                     start on one topic), got {}",
                    self.bus.buffer
                ),
            ));
        }
        if self.bus.spin_us > MAX_SPIN_US {
            return Err((
                "bus.spin_us".into(),
                format!(
                    "must be 0..={MAX_SPIN_US} µs (a spin is a few µs before blocking), got {}",
                    self.bus.spin_us
                ),
            ));
        }
        if self.bus.yield_us.is_some_and(|y| y > MAX_YIELD_US) {
            return Err((
                "bus.yield_us".into(),
                format!(
                    "must be 0..={MAX_YIELD_US} µs, got {}",
                    self.bus.yield_us.unwrap_or_default()
                ),
            ));
        }
        if !(self.replay.rate.is_finite() && self.replay.rate > 0.0 && self.replay.rate <= 1e6) {
            return Err((
                "replay.rate".into(),
                format!("must be a number in (0, 1e6], got {}", self.replay.rate),
            ));
        }
        if !(1..=MAX_CATEGORIES).contains(&self.learner.categories) {
            return Err((
                "learner.categories".into(),
                format!(
                    "must be 1..={MAX_CATEGORIES}, got {}",
                    self.learner.categories
                ),
            ));
        }
        if self.source.kind == SourceKind::Replay {
            match &self.replay.file {
                None => {
                    return Err((
                        "replay.file".into(),
                        "source.kind = \"replay\" needs a session file".into(),
                    ))
                }
                Some(f) if !f.exists() => {
                    return Err((
                        "replay.file".into(),
                        format!("no such file: {}", f.display()),
                    ))
                }
                _ => {}
            }
        }
        self.sim.validate().map_err(|e| match e {
            engram_sim::SimError::InvalidConfig { key, reason } => (format!("sim.{key}"), reason),
            // The world file's own file, line and key are in the message.
            engram_sim::SimError::World(e) if self.sim.world.is_some() => {
                ("sim.world".to_string(), e.to_string())
            }
            other => ("sim".to_string(), other.to_string()),
        })?;
        if self.source.kind.is_hardware() {
            self.validate_robot_link()?;
        } else if self.source.robot_drives {
            return Err((
                "source.robot_drives".into(),
                "only a robot drives itself: needs source.kind = \"serial\" or \"tcp\"".into(),
            ));
        }
        // A robot's length is known once it has announced itself (`engram run` asks first);
        // until then only the declared scale's own consistency can be checked.
        let dim = self
            .sensor_len()
            .unwrap_or_else(|| self.aravq.scale.min.len().max(1));
        let mut aravq = self.aravq.clone();
        if self.sensor_names().is_none() {
            // Checked when they are folded in, once the names are known.
            aravq.weights.clear();
        }
        aravq.validate(dim).map_err(|e| match e {
            engram_aravq::AravqError::InvalidConfig {
                field,
                reason,
                value,
            } => (format!("aravq.{field}"), format!("{reason} (got {value})")),
            other => ("aravq".to_string(), other.to_string()),
        })?;
        self.task_impl()
            .map_err(|e| ("task".to_string(), e.to_string()))?;
        self.executor.validate().map_err(|e| match e {
            engram_task::TaskError::InvalidConfig { key, reason } => {
                (format!("executor.{key}"), reason)
            }
            other => ("executor".to_string(), other.to_string()),
        })?;
        crate::topology::validate_nodes(self)?;
        Ok(())
    }

    /// The task the pipeline runs (`task`).
    pub fn task_impl(
        &self,
    ) -> Result<std::sync::Arc<dyn engram_task::Task>, engram_task::TaskError> {
        engram_task::resolve(&self.task)
    }

    /// The sensors' names: the simulator's, or a layout in the config (a robot's announced one,
    /// a replayed robot session's); `None` while a robot or a replayed session has not told.
    pub fn sensor_names(&self) -> Option<Vec<String>> {
        match (self.source.kind, &self.source.layout) {
            (SourceKind::Sim, _) => Some(engram_sim::SENSOR_NAMES.map(String::from).to_vec()),
            (_, Some(layout)) => Some(layout.sensors.iter().map(|s| s.name.clone()).collect()),
            (_, None) => None,
        }
    }

    /// Values per sensor frame: the simulator's, or the robot's announced layout (`None` before
    /// `engram run` asked the robot). A replayed session has the layout it was recorded with
    /// (`engram run` reads it from the session's config), else the simulator's.
    pub fn sensor_len(&self) -> Option<usize> {
        match (self.source.kind, &self.source.layout) {
            (SourceKind::Sim, _) | (SourceKind::Replay, None) => Some(engram_sim::SENSOR_LEN),
            (_, layout) => layout.as_ref().map(|h| h.len()),
        }
    }

    fn validate_robot_link(&self) -> Result<(), (String, String)> {
        let s = &self.source;
        let bad = |k: &str, m: String| Err((format!("source.{k}"), m));
        if self.pipeline.clock != ClockMode::Realtime {
            return Err((
                "pipeline.clock".into(),
                "a robot runs at its own frame rate: source.kind = \"serial\" or \"tcp\" \
                 needs clock = \"realtime\""
                    .into(),
            ));
        }
        if s.kind == SourceKind::Serial && s.port.as_os_str().is_empty() {
            return bad("port", "must name the robot's serial port".into());
        }
        if !(1..=4_000_000).contains(&s.baud) {
            return bad("baud", format!("must be 1..=4000000, got {}", s.baud));
        }
        if s.kind == SourceKind::Tcp && !s.address.contains(':') {
            return bad("address", format!("must be host:port, got `{}`", s.address));
        }
        for (k, v, lo, hi) in [
            ("hello_timeout_ms", s.hello_timeout_ms, 1, 60_000),
            ("reconnect_max_ms", s.reconnect_max_ms, 100, 60_000),
            ("silence_timeout_ms", s.silence_timeout_ms, 100, 60_000),
            ("motor_wait_ms", s.motor_wait_ms, 1, 10_000),
        ] {
            if !(lo..=hi).contains(&v) {
                return bad(k, format!("must be {lo}..={hi} ms, got {v}"));
            }
        }
        if let Some(h) = &s.layout {
            h.validate().map_err(|m| ("source.layout".to_string(), m))?;
        }
        Ok(())
    }

    /// Folds `aravq.weights` into the scale for the sensors `names`, a layout learned after
    /// parsing (a robot's hello, a replayed session's), and checks the config again; an error
    /// names `origin`.
    pub fn resolve_layout(&mut self, names: &[String], origin: &str) -> Result<(), ConfigError> {
        self.aravq
            .apply_weights(names)
            .map_err(weights_error)
            .and_then(|()| self.validate())
            .map_err(|(key, message)| ConfigError {
                origin: origin.to_string(),
                line: None,
                key,
                message,
            })
    }

    /// Bus options from `[bus]`.
    pub fn bus_options(&self) -> engram_bus::BusOptions {
        engram_bus::BusOptions {
            buffer: self.bus.buffer,
            spin: std::time::Duration::from_micros(self.bus.spin_us),
            yield_for: std::time::Duration::from_micros(self.bus.yield_us.unwrap_or(
                match self.pipeline.clock {
                    ClockMode::Lockstep => DEFAULT_LOCKSTEP_YIELD_US,
                    ClockMode::Realtime => 0,
                },
            )),
            ..Default::default()
        }
    }

    /// Writes the resolved config (what every child process reads).
    pub fn write(&self, path: &Path) -> Result<PathBuf, PipelineError> {
        let text = toml::to_string(self).expect("a config always serializes");
        std::fs::write(path, text).map_err(|source| PipelineError::Write {
            file: path.to_path_buf(),
            source,
        })?;
        Ok(path.to_path_buf())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> ConfigError {
        PipelineConfig::parse("test.toml", text, &[]).unwrap_err()
    }

    #[test]
    fn a_malformed_world_is_refused_at_load_naming_both_files() {
        let dir = tempfile_dir();
        let world = dir.join("open.toml");
        let text = engram_sim::engram_world::builtin_text("tmaze")
            .unwrap()
            .replace(
                "[[goal]]\nname = \"right\"\ncorridor = \"bar\"\nend = \"to\"\ndepth = 0.3",
                "[[goal]]\nname = \"right\"\nbox = [[5.0, 5.0], [6.0, 6.0]]",
            );
        std::fs::write(&world, &text).unwrap();
        let config = format!(
            "[pipeline]\nseed = 1\n\n[sim]\nworld = \"{}\"\n",
            world.display()
        );
        let e = PipelineConfig::parse("c.toml", &config, &[]).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(
            (e.origin.as_str(), e.line, e.key.as_str()),
            ("c.toml", Some(5), "sim.world")
        );
        let goal_line = text.lines().position(|l| l == "name = \"right\"").unwrap();
        assert!(
            e.message
                .contains(&format!("{}:{goal_line}: key `goal[1]`", world.display()))
                && e.message.contains("cannot be reached"),
            "{e}"
        );
        // A shipped world by name, with the width varied from the command line.
        let c = PipelineConfig::parse(
            "t",
            "",
            &[
                "sim.world=double-tmaze".into(),
                "sim.world_width=0.625".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.sim.world().unwrap().width, 0.625);
    }

    fn tempfile_dir() -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("engram-pipeline-world-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_shipped_config_is_valid() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sim-tmaze.toml");
        PipelineConfig::load(&path, &[]).unwrap();
    }

    #[test]
    fn the_shipped_weights_become_the_scale_and_an_unknown_sensor_is_named_with_its_line() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sim-tmaze.toml");
        let c = PipelineConfig::load(&path, &[]).unwrap();
        assert!(c.aravq.weights.is_empty(), "folded into the scale");
        assert_eq!(c.aravq.scale.max, vec![1.0, 1.0, 1.0, 1.0, 0.5]);
        let e = err("[aravq.weights]\nlamp = 2.0\n");
        assert_eq!(e.key, "aravq.weights.lamp", "{e}");
        assert_eq!(e.line, Some(2), "{e}");
        assert!(e.to_string().contains("\"light\""), "{e}");
    }

    #[test]
    fn the_hardware_configs_differ_from_the_sim_one_only_in_source_and_clock() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let table = |name: &str| -> toml::Table {
            let text = std::fs::read_to_string(root.join("configs").join(name)).unwrap();
            toml::from_str(&text).unwrap()
        };
        let strip = |mut t: toml::Table| {
            t.remove("source");
            t["pipeline"].as_table_mut().unwrap().remove("clock");
            t
        };
        let sim = table("sim-tmaze.toml");
        for (name, kind) in [
            ("hardware-serial.toml", "serial"),
            ("hardware-tcp.toml", "tcp"),
        ] {
            let hw = table(name);
            assert_eq!(hw["source"]["kind"].as_str(), Some(kind), "{name}");
            assert_eq!(hw["pipeline"]["clock"].as_str(), Some("realtime"), "{name}");
            assert_eq!(
                strip(hw),
                strip(sim.clone()),
                "{name}: more than [source] and the clock differ"
            );
            let c = PipelineConfig::load(&root.join("configs").join(name), &[]).unwrap();
            assert!(c.source.kind.is_hardware() && c.source.layout.is_none());
        }
    }

    #[test]
    fn bad_toml_names_file_and_line() {
        let e = err("[pipeline]\nname = \"x\"\nseed = = 3\n");
        assert_eq!(e.origin, "test.toml");
        assert_eq!(e.line, Some(3));
    }

    #[test]
    fn an_unknown_key_is_named_with_its_line() {
        let e = err("[pipeline]\nname = \"x\"\n\n[sim.maze]\ncorridor_widht = 0.5\n");
        assert_eq!(e.line, Some(5), "{e}");
        assert!(e.to_string().contains("corridor_widht"), "{e}");
    }

    #[test]
    fn a_wrong_type_is_named_with_its_line_and_key() {
        let e = err("[sim]\nrate_hz = \"fast\"\n");
        assert_eq!(e.line, Some(2));
        assert_eq!(e.key, "sim.rate_hz", "{e}");
    }

    #[test]
    fn an_out_of_range_value_is_named_with_its_line_and_key() {
        let e = err("[pipeline]\nseed = 4\n\n[sim.maze]\ncorridor_width = -1.0\n");
        assert_eq!(e.key, "sim.maze.corridor_width");
        assert_eq!(e.line, Some(5), "{e}");
        let e = err("[aravq]\nepsilon = 0.0\n");
        assert_eq!(e.key, "aravq.epsilon");
        assert_eq!(e.line, Some(2), "{e}");
    }

    #[test]
    fn a_malformed_bridge_express_names_file_line_and_key() {
        let e = err("[bridge]\nside = \"robot\"\nexpress = \"yes\"\n");
        assert_eq!((e.key.as_str(), e.line), ("bridge.express", Some(3)), "{e}");
        assert_eq!(e.origin, "test.toml", "{e}");
    }

    #[test]
    fn a_syntax_error_names_the_key_of_its_line() {
        let e = err("[pipeline]\nname = \"x\"\nseed = = 3\n");
        assert_eq!((e.key.as_str(), e.line), ("pipeline.seed", Some(3)), "{e}");
    }

    #[test]
    fn keys_are_found_by_toml_spans_in_every_way_toml_writes_them() {
        // A dotted key, an inline table, a quoted key and a `=` inside a string before the key:
        // none has a `[section]` line a line scan could go by.
        for (text, line) in [
            ("sim.maze.corridor_width = -1.0\n", 1),
            ("[sim]\nmaze = { corridor_width = -1.0 }\n", 2),
            (
                "[learner]\nconfig = \"a = 1\"\n[sim.maze]\n\"corridor_width\" = -1.0\n",
                4,
            ),
            ("[sim]\n\n  maze . corridor_width = -1.0\n", 3),
        ] {
            let e = err(text);
            assert_eq!(e.key, "sim.maze.corridor_width", "{text:?}: {e}");
            assert_eq!(e.line, Some(line), "{text:?}: {e}");
        }
        let e = err("[sim]\nmaze = { corridor_width = \"wide\" }\n");
        assert_eq!(
            (e.key.as_str(), e.line),
            ("sim.maze.corridor_width", Some(2)),
            "{e}"
        );
    }

    #[test]
    fn overrides_apply_and_their_errors_name_the_override() {
        let c = PipelineConfig::parse("t", "", &["sim.maze.corridor_width=0.6".into()]).unwrap();
        assert_eq!(c.sim.maze.corridor_width, 0.6);
        let e =
            PipelineConfig::parse("t", "", &["sim.maze.corridor_width=0.1".into()]).unwrap_err();
        assert!(e.origin.starts_with("--set"), "{e}");
        let e = PipelineConfig::parse("t", "", &["sim.nope=1".into()]).unwrap_err();
        assert!(e.to_string().contains("nope"), "{e}");
    }

    #[test]
    fn every_pipeline_bus_replay_and_learner_value_has_a_bound() {
        for (set, key) in [
            ("bus.spin_us=1001", "bus.spin_us"),
            ("bus.yield_us=100001", "bus.yield_us"),
            ("bus.buffer=0", "bus.buffer"),
            ("pipeline.episodes=100000001", "pipeline.episodes"),
            ("pipeline.peer_timeout_ms=0", "pipeline.peer_timeout_ms"),
            (
                "pipeline.peer_timeout_ms=3600001",
                "pipeline.peer_timeout_ms",
            ),
            ("replay.rate=0", "replay.rate"),
            ("replay.rate=nan", "replay.rate"),
            ("learner.categories=70000", "learner.categories"),
        ] {
            let e = PipelineConfig::parse("t", "", &[set.into()]).unwrap_err();
            assert_eq!(e.key, key, "{set}: {e}");
            assert!(e.message.contains("must be"), "{set}: {e}");
        }
        PipelineConfig::parse("t", "", &["bus.spin_us=1000".into()]).unwrap();
    }

    #[test]
    fn lockstep_yields_before_it_blocks_and_realtime_does_not_unless_told() {
        let at = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            PipelineConfig::parse("t", "", &sets)
                .unwrap()
                .bus_options()
                .yield_for
        };
        let us = std::time::Duration::from_micros;
        assert_eq!(at(&[]), us(DEFAULT_LOCKSTEP_YIELD_US));
        assert_eq!(at(&["pipeline.clock=\"realtime\""]), us(0));
        assert_eq!(at(&["bus.yield_us=0"]), us(0));
        assert_eq!(
            at(&["pipeline.clock=\"realtime\"", "bus.yield_us=50"]),
            us(50)
        );
    }

    #[test]
    fn a_set_value_must_be_one_value_on_one_line() {
        for bad in [
            "sim.rate_hz=5\nsim.physics_hz=1e9",
            "sim.rate_hz=5\r\nx",
            "sim.rate_hz=5, x = 1",
        ] {
            assert!(
                PipelineConfig::parse("t", "", &[bad.into()]).is_err(),
                "{bad:?} accepted"
            );
        }
        // A comment after the value is still one value.
        let c = PipelineConfig::parse("t", "", &["sim.rate_hz=4 # slower".into()]).unwrap();
        assert_eq!(c.sim.rate_hz, 4.0);
    }

    #[test]
    fn integers_beyond_toml_are_out_of_range_not_strings() {
        let e = PipelineConfig::parse("t", "", &["pipeline.seed=9223372036854775808".into()])
            .unwrap_err();
        assert!(e.message.contains("out of range"), "{e}");
        let c =
            PipelineConfig::parse("t", "", &["pipeline.seed=9223372036854775807".into()]).unwrap();
        assert_eq!(c.pipeline.seed, i64::MAX as u64);
    }

    #[test]
    fn the_simulators_frame_period_follows_its_rate_and_a_different_one_is_refused() {
        let c = PipelineConfig::parse("t", "[sim]\nrate_hz = 50.0\n", &[]).unwrap();
        assert_eq!(c.executor.frame_period, 0.02);
        let sets = ["sim.rate_hz=25".into()];
        assert_eq!(
            PipelineConfig::parse("t", "", &sets)
                .unwrap()
                .executor
                .frame_period,
            0.04
        );
        // The default: 5 Hz, 0.2 s, as before.
        assert_eq!(
            PipelineConfig::parse("t", "", &[])
                .unwrap()
                .executor
                .frame_period,
            0.2
        );
        // Written and equal is fine; written and different is named with its line.
        let ok = "[sim]\nrate_hz = 10.0\n[executor]\nframe_period = 0.1\n";
        assert!(PipelineConfig::parse("t", ok, &[]).is_ok());
        let bad = "[sim]\nrate_hz = 10.0\n[executor]\nframe_period = 0.2\n";
        let e = PipelineConfig::parse("t", bad, &[]).unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.line),
            ("executor.frame_period", Some(4)),
            "{e}"
        );
        let sets = ["executor.frame_period=0.5".into()];
        let e = PipelineConfig::parse("t", "", &sets).unwrap_err();
        assert_eq!(e.origin, "--set executor.frame_period", "{e}");
        // A recorded config of an older engram is taken from the rate.
        let c = PipelineConfig::parse_as("s", bad, &[], false).unwrap();
        assert_eq!(c.executor.frame_period, 0.1);
        // What the launcher writes for every node reads back.
        let c = PipelineConfig::parse("t", "[sim]\nrate_hz = 50.0\n", &[]).unwrap();
        let back = PipelineConfig::parse("resolved", &toml::to_string(&c).unwrap(), &[]).unwrap();
        assert_eq!(back, c);
        // A robot's comes with its hello.
        let robot = "[pipeline]\nclock = \"realtime\"\n[source]\nkind = \"tcp\"\n\
                     address = \"h:1\"\n[executor]\nframe_period = 0.5\n";
        let c = PipelineConfig::parse("t", robot, &[]).unwrap();
        assert_eq!(c.executor.frame_period, 0.5);
    }

    #[test]
    fn a_config_that_is_neither_a_file_nor_a_built_in_lists_the_built_ins() {
        let e = PipelineConfig::load(Path::new("sim-tmaz"), &[]).unwrap_err();
        assert_eq!(e.origin, "sim-tmaz");
        assert!(e.message.contains("sim-tmaze, hardware-serial"), "{e}");
    }

    #[test]
    fn a_config_file_over_the_size_limit_is_refused_before_it_is_parsed() {
        let path = std::env::temp_dir().join(format!("engram-big-{}.toml", std::process::id()));
        std::fs::write(&path, vec![b'#'; MAX_CONFIG_BYTES as usize + 1]).unwrap();
        let e = PipelineConfig::load(&path, &[]).unwrap_err();
        assert!(e.message.contains("larger than"), "{e}");
        std::fs::remove_file(&path).ok();
    }
}
