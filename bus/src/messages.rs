//! The message types of an engram pipeline: one `#[repr(C)]` [`ZeroCopySend`] struct per topic.
//!
//! Fixed-size messages travel as they are. Messages whose length depends on the robot
//! (`sensors`, `events`) travel as an `[f32]` slice with one of these structs as the iceoryx2
//! *user header*, so nothing is serialized on the bus and the sensor dimension is a run-time
//! value.
//!
//! Every message carries `seq`, the sequence number of the sensor frame it answers, and
//! `stamp_ns`, the source's time of that frame in nanoseconds (simulated time in the simulator,
//! the host's monotonic clock at the frame's arrival for a robot, so a robot that restarts never
//! sends time back). Algorithms take time from stamps only.
//!
//! Layouts are checked at compile time (`const _: () = assert!(…)`): a plugin or a third-party
//! node built against another engram version must see the same bytes. Every type derives
//! [`NoUninit`], which refuses to compile a type with padding: every byte of a message is
//! initialised, so a message can be read as bytes ([`crate::NodeReport::count`]).

use bytemuck::NoUninit;
use iceoryx2::prelude::ZeroCopySend;

/// Largest number of actions (behaviors) a pipeline can have; `ActionValues::values` is this long.
pub const MAX_ACTIONS: usize = 8;

/// Header of a `sensors` sample; the payload is the `[f32]` of sensor values.
///
/// In the T-maze the values are `[ir_left_front, ir_left_rear, ir_right_front, ir_right_rear,
/// light]`, each in sensor units (see `engram_sim::SensorConfig`); any other robot chooses its own
/// length, fixed for a session.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::SensorHeader")]
#[repr(C)]
pub struct SensorHeader {
    /// Frame number, counting from 0 over the whole session.
    pub seq: u64,
    /// Time of the frame, ns.
    pub stamp_ns: u64,
    /// Episode this frame belongs to, counting from 0.
    pub episode: u32,
    /// Number of `f32` values in the payload.
    pub len: u32,
}
const _: () = assert!(core::mem::size_of::<SensorHeader>() == 24);

/// A pose estimate from wheel encoders (`odometry`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::Odometry")]
#[repr(C)]
pub struct Odometry {
    /// Frame number the estimate belongs to.
    pub seq: u64,
    /// Time of the estimate, ns.
    pub stamp_ns: u64,
    /// Episode, counting from 0.
    pub episode: u32,
    /// Padding, always 0.
    pub _reserved: u32,
    /// Position x in the odometry frame, m (reset to 0 at each episode start).
    pub x: f64,
    /// Position y in the odometry frame, m.
    pub y: f64,
    /// Heading, rad, counter-clockwise from the start heading.
    pub theta: f64,
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub omega: f64,
}
const _: () = assert!(core::mem::size_of::<Odometry>() == 64);

/// The robot's true pose in the maze frame (`true_pose`), published by a source that knows it:
/// the simulator (a robot without an external tracker publishes none). Scenes and evaluation
/// read it; no learning node does.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::TruePose")]
#[repr(C)]
pub struct TruePose {
    /// Frame number the pose belongs to.
    pub seq: u64,
    /// Time of the frame, ns.
    pub stamp_ns: u64,
    /// Episode, counting from 0.
    pub episode: u32,
    /// Padding, always 0.
    pub _reserved: u32,
    /// Position x in the maze frame, m (the stem's centre line is x = 0).
    pub x: f64,
    /// Position y in the maze frame, m (the start wall is y = 0).
    pub y: f64,
    /// Heading, rad, counter-clockwise from +x (π/2 faces up the stem).
    pub theta: f64,
}
const _: () = assert!(core::mem::size_of::<TruePose>() == 48);

/// Header of an `events` sample (one per sensor frame, from ARAVQ); the payload is the winning
/// model vector (empty when there is no winner).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::EventHeader")]
#[repr(C)]
pub struct EventHeader {
    /// Frame number this entry answers.
    pub seq: u64,
    /// Stamp of that frame, ns.
    pub stamp_ns: u64,
    /// Episode of that frame.
    pub episode: u32,
    /// Index of the winning model vector, or [`EventHeader::NO_WINNER`].
    pub winner: i32,
    /// Number of model vectors ARAVQ holds after this frame.
    pub model_count: u32,
    /// 1 when the winner changed at this frame (an *event*), else 0.
    pub is_event: u8,
    /// 1 when the input buffer was stable (d_x ≤ ε) at this frame, else 0.
    pub stable: u8,
    /// 1 when a model vector was allocated at this frame, else 0.
    pub allocated: u8,
    /// Padding, always 0.
    pub _reserved: u8,
    /// Number of `f32` values in the payload (the model-vector dimension, or 0).
    pub len: u32,
    /// Padding, always 0.
    pub _reserved2: u32,
}
const _: () = assert!(core::mem::size_of::<EventHeader>() == 40);

impl EventHeader {
    /// `winner` when ARAVQ has no winner yet (buffer not full, or no model vector).
    pub const NO_WINNER: i32 = -1;
}

/// The policy's answer to an event (`actions`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::ActionValues")]
#[repr(C)]
pub struct ActionValues {
    /// Frame number of the event answered.
    pub seq: u64,
    /// Stamp of that frame, ns.
    pub stamp_ns: u64,
    /// Episode of that frame.
    pub episode: u32,
    /// The chosen behavior (index into the executor's behaviors).
    pub action: u32,
    /// Number of valid entries in `values`.
    pub n_actions: u32,
    /// Padding, always 0.
    pub _reserved: u32,
    /// Advantage value per behavior; the executor falls back to the next best by these values when
    /// the chosen behavior is not feasible.
    pub values: [f32; MAX_ACTIONS],
}
const _: () = assert!(core::mem::size_of::<ActionValues>() == 64);

/// A wheel command from the executor to the source (`motor`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::MotorCommand")]
#[repr(C)]
pub struct MotorCommand {
    /// Frame number this command answers.
    pub seq: u64,
    /// Stamp of that frame, ns.
    pub stamp_ns: u64,
    /// Episode of that frame.
    pub episode: u32,
    /// Behavior running (index), the one actually executed after the feasibility fallback.
    pub behavior: u32,
    /// Bit k set when behavior k was feasible at this frame.
    pub feasible_mask: u32,
    /// 1 when this frame was an event at which a behavior was (re)chosen, else 0.
    pub decision: u32,
    /// Left wheel speed, m/s.
    pub left: f32,
    /// Right wheel speed, m/s.
    pub right: f32,
}
const _: () = assert!(core::mem::size_of::<MotorCommand>() == 40);

/// What kind of `episode` message this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EpisodeKind {
    /// An episode starts with this frame.
    Start = 0,
    /// The episode ended at this frame.
    End = 1,
    /// A reward given inside an episode (e.g. by a person with `engram reward`).
    Reward = 2,
}

/// How an episode ended. Serializes (and prints) as its lower-case [`Outcome::name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[repr(u32)]
pub enum Outcome {
    /// Not ended (Start / Reward messages).
    None = 0,
    /// Reached the goal the cue pointed at.
    Correct = 1,
    /// Reached the other goal.
    Wrong = 2,
    /// Ran out of time.
    Timeout = 3,
    /// Ended by a person or a shutdown.
    Aborted = 4,
}

impl Outcome {
    /// The outcome encoded as `value`, if it is one.
    pub fn from_u32(value: u32) -> Option<Self> {
        Some(match value {
            0 => Self::None,
            1 => Self::Correct,
            2 => Self::Wrong,
            3 => Self::Timeout,
            4 => Self::Aborted,
            _ => return None,
        })
    }
    /// Lower-case name, as printed and recorded.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Correct => "correct",
            Self::Wrong => "wrong",
            Self::Timeout => "timeout",
            Self::Aborted => "aborted",
        }
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // `pad`: widths and alignment (`{:<7}`) apply.
        f.pad(self.name())
    }
}

/// Episode boundaries and rewards (`episode`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::EpisodeEvent")]
#[repr(C)]
pub struct EpisodeEvent {
    /// Frame at which this happened (for `Start`, the first frame of the episode).
    pub seq: u64,
    /// Stamp of that frame, ns.
    pub stamp_ns: u64,
    /// Episode number, counting from 0.
    pub episode: u32,
    /// [`EpisodeKind`] as `u32`.
    pub kind: u32,
    /// [`Outcome`] as `u32` (`End` only).
    pub outcome: u32,
    /// The episode's cue code, the task's (for the simulator's worlds: the bitmask of the cue
    /// lamps on, so 1 or 0 in the T-maze); `u32::MAX` when unknown (a robot's episode).
    pub cue: u32,
    /// Reward given at this message (`End`, `Reward`), else 0.
    pub reward: f32,
    /// Frames in the episode so far (including this one for `End`).
    pub frames: u32,
}
const _: () = assert!(core::mem::size_of::<EpisodeEvent>() == 40);

impl EpisodeEvent {
    /// The kind, if `kind` holds a valid one.
    pub fn kind(&self) -> Option<EpisodeKind> {
        match self.kind {
            0 => Some(EpisodeKind::Start),
            1 => Some(EpisodeKind::End),
            2 => Some(EpisodeKind::Reward),
            _ => None,
        }
    }
    /// The outcome, if `outcome` holds a valid one.
    pub fn outcome(&self) -> Option<Outcome> {
        Outcome::from_u32(self.outcome)
    }
}

/// The recorder's acknowledgement on `recorded` (lockstep): it has taken every message of the
/// frames up to `seq` off every channel it records. The source waits for it before it publishes
/// the next frame, so a slow recorder slows the run and never loses a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, NoUninit)]
#[type_name("engram::RecordedUpTo")]
#[repr(C)]
pub struct RecordedUpTo {
    /// Last frame taken off the bus whole.
    pub seq: u64,
    /// Messages taken off the bus so far, all topics.
    pub messages: u64,
}
const _: () = assert!(core::mem::size_of::<RecordedUpTo>() == 16);
