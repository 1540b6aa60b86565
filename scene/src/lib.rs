//! engram-scene: the robot's world as standard ROS 2 messages, for the 3D panel of Foxglove (or
//! RViz): the maze, the lamp and the goals, the robot's true pose and its odometry, its IR beams
//! and what it is doing. The recorder writes these channels into every session beside engram's
//! own topics; `engram view` serves them live.
//!
//! A [`Scene`] is fed a pipeline's messages in frame order ([`Scene::observe`]) and answers with
//! the scene messages they make, CDR-encoded with the standard schemas of [`SceneTopic`]:
//!
//! | channel | type | when |
//! |---|---|---|
//! | `/scene/maze` | `visualization_msgs/msg/MarkerArray` | each episode start (latched): walls, goals, lamp on/off, a label, and the robot's body and heading |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | each frame: `map` → `base_link` (the true pose, else the odometry placed at the nominal start; [`Scene::finish`] gives the last frame's) |
//! | `/scene/robot` | `visualization_msgs/msg/MarkerArray` | each `sensors` frame: the IR beams (one line list), light; body and heading too when no world is known (else they are the maze's) |
//! | `/scene/status` | `visualization_msgs/msg/MarkerArray` | each `motor` command whose text differs from the last: the current event and behavior |
//!
//! The robot's markers (the maze's body and heading too) and the status's are frame-locked to `base_link` and stamped 0 (the
//! latest transform, as ROS has it): only `/tf` carries a frame's time. Values are on a grid
//! finer than a viewer shows ([`ros`]), so that a recording compresses them.
//!
//! Frames: `map` is the world's frame (m; in the T-maze x = 0 is the stem's centre line, y = 0
//! the start wall); `base_link` the robot (x forward, y left). The walls, goals and lamps drawn
//! are the world's ([`engram_world::World`]), any world. No bus, no file: pure.
//!
//! ```
//! use engram_bus::schema::Message;
//! use engram_bus::{EpisodeEvent, EpisodeKind, TruePose};
//! use engram_scene::{Scene, SceneGeometry, SceneTopic};
//!
//! let mut scene = Scene::new(SceneGeometry::simulated(&engram_sim::SimConfig::default()));
//! let start = EpisodeEvent { kind: EpisodeKind::Start as u32, cue: 1, ..Default::default() };
//! assert_eq!(scene.observe(&Message::Episode(start))[0].topic, SceneTopic::Maze);
//! let pose = TruePose { seq: 0, x: 0.0, y: 0.3, theta: 1.57, ..Default::default() };
//! let topics: Vec<SceneTopic> =
//!     scene.observe(&Message::TruePose(pose)).iter().map(|m| m.topic).collect();
//! assert_eq!(topics, [SceneTopic::Tf]);
//! ```
#![deny(missing_docs)]

mod cdr;
pub mod ros;

use engram_bus::schema::Message;
use engram_bus::{EpisodeEvent, EpisodeKind, EventHeader, MotorCommand, Odometry, TruePose};
use ros::{Color, Header, Marker, Point, Pose2, Shape, Transform};

/// The scene's channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SceneTopic {
    /// `/scene/maze`: walls, goals, lamp and a label, at each episode start.
    Maze,
    /// `/tf`: `map` → `base_link`.
    Tf,
    /// `/scene/robot`: body, heading, IR beams, light reading.
    Robot,
    /// `/scene/status`: the current event and behavior, as text above the robot (written when
    /// it changes).
    Status,
}

const MARKER_ARRAY: &str = include_str!("msg/MarkerArray.msg");
const TF_MESSAGE: &str = include_str!("msg/TFMessage.msg");

impl SceneTopic {
    /// Every scene channel.
    pub const ALL: [SceneTopic; 4] = [
        SceneTopic::Maze,
        SceneTopic::Tf,
        SceneTopic::Robot,
        SceneTopic::Status,
    ];

    /// The MCAP / ROS 2 topic name.
    pub const fn topic(self) -> &'static str {
        match self {
            SceneTopic::Maze => "/scene/maze",
            SceneTopic::Tf => "/tf",
            SceneTopic::Robot => "/scene/robot",
            SceneTopic::Status => "/scene/status",
        }
    }

    /// The ROS 2 type of its messages.
    pub const fn schema_name(self) -> &'static str {
        match self {
            SceneTopic::Maze | SceneTopic::Robot | SceneTopic::Status => {
                "visualization_msgs/msg/MarkerArray"
            }
            SceneTopic::Tf => "tf2_msgs/msg/TFMessage",
        }
    }

    /// The `ros2msg` schema text: the definition, then its dependencies (ROS 2 Humble's).
    pub const fn schema_text(self) -> &'static str {
        match self {
            SceneTopic::Maze | SceneTopic::Robot | SceneTopic::Status => MARKER_ARRAY,
            SceneTopic::Tf => TF_MESSAGE,
        }
    }

    /// Published only when it changes and meant to be kept until the next one (ROS 2
    /// `transient_local` durability): the maze (once an episode) and the status text (when its
    /// text changes), so a viewer that joins late is sent the latest of each.
    pub const fn latched(self) -> bool {
        matches!(self, SceneTopic::Maze | SceneTopic::Status)
    }

    /// The channel named `topic` (`/scene/maze`), if it is one.
    pub fn from_topic(topic: &str) -> Option<SceneTopic> {
        SceneTopic::ALL.into_iter().find(|t| t.topic() == topic)
    }
}

/// One IR sensor: where it sits on the robot and how its reading maps to a distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IrBeam {
    /// Index of its value in a `sensors` frame.
    pub index: usize,
    /// Mount, m ahead of the robot's centre (negative: behind).
    pub forward: f64,
    /// Mount, m left of the centre (negative: right).
    pub left: f64,
    /// It looks left (+1) or right (−1).
    pub side: f64,
    /// Nearest distance it resolves (reading 1), m.
    pub min_range: f64,
    /// Farthest it sees (reading 0), m.
    pub max_range: f64,
}

impl IrBeam {
    /// The distance a reading stands for: the simulator's proximity model
    /// `(1/d − 1/max) / (1/min − 1/max)` inverted (0 or less: nothing within range).
    pub fn distance(&self, reading: f32) -> f64 {
        let r = (reading as f64).clamp(0.0, 1.0);
        let inv = r * (1.0 / self.min_range - 1.0 / self.max_range) + 1.0 / self.max_range;
        1.0 / inv
    }
}

/// Where the robot's `base_link` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseFrom {
    /// `true_pose` (a simulator knows it); a frame without one (a session recorded before the
    /// topic existed) falls back on its odometry.
    TruePose,
    /// `odometry`, placed at the nominal start (a robot without a tracker).
    Odometry,
}

/// What a scene is drawn from: the world, the robot and its behaviors.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneGeometry {
    /// The world (walls, goals, lamps, in the `map` frame), when it is known (the
    /// simulator's).
    pub world: Option<engram_world::World>,
    /// The robot's body radius, m.
    pub robot_radius: f64,
    /// Its IR sensors.
    pub ir: Vec<IrBeam>,
    /// Index of the light reading in a `sensors` frame.
    pub light_index: Option<usize>,
    /// The nominal start pose: odometry (reset at each episode start) is placed there.
    pub start: Pose2,
    /// Names of the behaviors, by action index (the task's, [`SceneGeometry::with_behaviors`]).
    pub behaviors: Vec<String>,
    /// Where `base_link` comes from.
    pub pose_from: PoseFrom,
}

impl SceneGeometry {
    /// The simulated world and robot of `config` (no world drawn when `config`'s world does
    /// not load: the config was not validated).
    pub fn simulated(config: &engram_sim::SimConfig) -> Self {
        let world = config.world().ok();
        let s = &config.sensors;
        let (f, l) = (s.ir_forward_offset, s.ir_side_offset);
        // The simulator's mounts, in its order of the sensor values.
        let ir = [(f, l, 1.0), (-f, l, 1.0), (f, -l, -1.0), (-f, -l, -1.0)]
            .into_iter()
            .enumerate()
            .map(|(index, (forward, left, side))| IrBeam {
                index,
                forward,
                left,
                side,
                min_range: s.ir_min_range,
                max_range: s.ir_max_range,
            })
            .collect();
        let start = world
            .as_ref()
            .map(|w| Pose2::new(w.start.position.0, w.start.position.1, 0.0, w.start.heading))
            .unwrap_or_default();
        SceneGeometry {
            world,
            robot_radius: config.robot.radius,
            ir,
            light_index: Some(engram_sim::SENSOR_LEN - 1),
            start,
            behaviors: Vec::new(),
            pose_from: PoseFrom::TruePose,
        }
    }

    /// A robot whose world is unknown: its odometry from the origin, its body, what it does.
    pub fn robot(radius: f64) -> Self {
        SceneGeometry {
            world: None,
            robot_radius: radius,
            ir: Vec::new(),
            light_index: None,
            start: Pose2::default(),
            behaviors: Vec::new(),
            pose_from: PoseFrom::Odometry,
        }
    }
}

impl SceneGeometry {
    /// The same geometry, the behaviors named `names` by action index (the task's).
    pub fn with_behaviors(mut self, names: Vec<String>) -> Self {
        self.behaviors = names;
        self
    }
}

/// One scene message: its channel, its stamp (ns, the frame's) and its CDR bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMessage {
    /// Channel.
    pub topic: SceneTopic,
    /// Stamp of the frame it shows, ns (log and publish time).
    pub stamp_ns: u64,
    /// CDR bytes, encapsulation header first.
    pub data: Vec<u8>,
}

/// Turns a pipeline's messages into scene messages ([`Scene::observe`]).
#[derive(Debug, Clone)]
pub struct Scene {
    geometry: SceneGeometry,
    /// The latest event: (winner, model vectors, was it an event at its frame).
    event: Option<(i32, u32, bool)>,
    /// The episode drawn (its maze sent), once one is.
    episode: Option<u32>,
    /// With [`PoseFrom::TruePose`]: each frame's odometry pose, held until its true pose comes
    /// (then dropped) or a message two frames later does (then it is the frame's transform: a
    /// session recorded before `true_pose` existed still gets its robot drawn). Two frames,
    /// since a recorder under load may write a true pose after the next frame's first message.
    pending_tf: std::collections::VecDeque<(u64, Header, Pose2)>,
    /// A true pose came: the session has them, so a held odometry pose is never used (a true
    /// pose written late, after the next frame's first message, still comes).
    true_poses: bool,
    out: Vec<SceneMessage>,
    used: usize,
    markers: Vec<Marker>,
    /// The status text last written (a status is written when it differs).
    status: String,
}

const MAP: &str = "map";
const BASE: &str = "base_link";
/// The header of a marker frame-locked to `base_link`: stamp 0, the latest transform (the
/// frame's time is in `/tf`; a constant header lets the compressor skip it).
const LATEST: Header = Header {
    stamp_ns: 0,
    frame_id: BASE,
};
const WALL: Color = Color::rgba(0.55, 0.57, 0.62, 1.0);
const RIGHT_GOAL: Color = Color::rgba(0.20, 0.75, 0.30, 0.6);
const WRONG_GOAL: Color = Color::rgba(0.85, 0.25, 0.20, 0.35);
const UNKNOWN_GOAL: Color = Color::rgba(0.60, 0.60, 0.60, 0.35);

impl Scene {
    /// A scene of `geometry`, before any message.
    pub fn new(geometry: SceneGeometry) -> Self {
        Scene {
            geometry,
            event: None,
            episode: None,
            pending_tf: Default::default(),
            true_poses: false,
            out: Vec::new(),
            used: 0,
            markers: Vec::new(),
            status: String::new(),
        }
    }

    /// What it is drawn from.
    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    /// The scene messages `msg` makes (none for most topics; see the crate doc's table). Feed
    /// the messages in the order of the file or the bus; the returned slice lives until the
    /// next call. A scene that joins an episode after its start (a live view attached late)
    /// draws the maze at the first message of it, its lamp unknown.
    pub fn observe(&mut self, msg: &Message) -> &[SceneMessage] {
        self.used = 0;
        while let Some(&(seq, header, pose)) = self.pending_tf.front() {
            if msg.seq() < seq + 2 {
                break;
            }
            self.pending_tf.pop_front();
            if !self.true_poses {
                self.tf(header, pose);
            }
        }
        let start = matches!(msg, Message::Episode(e) if e.kind() == Some(EpisodeKind::Start));
        if !start && self.episode.is_none_or(|e| msg.episode() > e) {
            // Joined mid-episode (a live view attached late): the maze now, lamp unknown. Only
            // for a newer episode: live, a late message of the last one is no new episode.
            self.start(&EpisodeEvent {
                seq: msg.seq(),
                stamp_ns: msg.stamp_ns(),
                episode: msg.episode(),
                kind: EpisodeKind::Start as u32,
                cue: u32::MAX,
                ..Default::default()
            });
        }
        match msg {
            Message::Episode(e) if e.kind() == Some(EpisodeKind::Start) => self.start(e),
            Message::Odometry(o) => self.odometry(o),
            Message::TruePose(p) => self.true_pose(p),
            Message::Sensors { header, values } => self.robot(header.stamp_ns, values),
            Message::Events { header, .. } => self.event(header),
            Message::Motor(m) => self.status(m),
            _ => {}
        }
        &self.out[..self.used]
    }

    /// What is still held at the end of a session: the last frames' transforms from odometry,
    /// when no true pose came in the session. Call once after the last message.
    pub fn finish(&mut self) -> &[SceneMessage] {
        self.used = 0;
        while let Some((_, header, pose)) = self.pending_tf.pop_front() {
            if !self.true_poses {
                self.tf(header, pose);
            }
        }
        &self.out[..self.used]
    }

    /// A fresh output buffer for `topic`.
    fn push(&mut self, topic: SceneTopic, stamp_ns: u64) -> &mut Vec<u8> {
        if self.used == self.out.len() {
            self.out.push(SceneMessage {
                topic,
                stamp_ns,
                data: Vec::new(),
            });
        }
        let m = &mut self.out[self.used];
        self.used += 1;
        m.topic = topic;
        m.stamp_ns = stamp_ns;
        m.data.clear();
        &mut m.data
    }

    fn marker_array(&mut self, topic: SceneTopic, stamp_ns: u64) {
        let markers = std::mem::take(&mut self.markers);
        ros::marker_array(&markers, self.push(topic, stamp_ns));
        self.markers = markers;
        self.markers.clear();
    }

    fn start(&mut self, e: &EpisodeEvent) {
        self.episode = Some(e.episode);
        self.event = None;
        let Some(world) = self.geometry.world.clone() else {
            return;
        };
        let header = Header {
            stamp_ns: e.stamp_ns,
            frame_id: MAP,
        };
        self.markers.clear();
        for (i, w) in world.walls.iter().enumerate() {
            let (a, b) = (w.a, w.b);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let mid = Pose2::new((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0, 0.075, dy.atan2(dx));
            let mut wall = Marker::new(header, "walls", i as i32, Shape::Cube, mid);
            wall.scale = Point::new(dx.hypot(dy), 0.02, 0.15);
            wall.color = WALL;
            self.markers.push(wall);
        }
        // The cue code is the bitmask of lamps on; a code naming lamps the world lacks (a
        // scene that joined mid-episode: u32::MAX) is unknown.
        let n = world.lamps.len() as u32;
        let known = n < 32 && e.cue < (1u32 << n);
        let goal = if known {
            world.goal_of_cue(e.cue)
        } else {
            None
        };
        for (id, g) in world.goals.iter().enumerate() {
            let (c, z) = (g.zone.centre(), g.zone);
            let pose = Pose2::new(c.0, c.1, 0.005, 0.0);
            let mut marker = Marker::new(header, "goals", id as i32, Shape::Cube, pose);
            marker.scale = Point::new(z.max.0 - z.min.0, z.max.1 - z.min.1, 0.01);
            marker.color = match goal {
                Some(want) if want == id => RIGHT_GOAL,
                Some(_) => WRONG_GOAL,
                None => UNKNOWN_GOAL,
            };
            self.markers.push(marker);
        }
        // Each lamp hangs `offset` to its side of the corridor's axis (where the simulator
        // measures its light from), a little into the wall.
        for (k, l) in world.lamps.iter().enumerate() {
            let left = (-l.axis.1, l.axis.0);
            let out = l.side * (l.offset + 0.03);
            let at = (l.position.0 + out * left.0, l.position.1 + out * left.1);
            let mut lamp = Marker::new(
                header,
                "lamp",
                k as i32,
                Shape::Sphere,
                Pose2::new(at.0, at.1, 0.2, 0.0),
            );
            lamp.scale = Point::new(0.08, 0.08, 0.08);
            lamp.color = if known && e.cue & (1 << k) != 0 {
                Color::rgba(1.0, 0.9, 0.2, 1.0)
            } else {
                Color::rgba(0.25, 0.25, 0.25, 1.0)
            };
            self.markers.push(lamp);
        }
        let b = world.bounds();
        let label_pose = Pose2::new((b.min.0 + b.max.0) / 2.0, b.max.1 + 0.25, 0.3, 0.0);
        let mut label = Marker::new(header, "label", 0, Shape::Text, label_pose);
        label.scale = Point::new(0.0, 0.0, 0.12);
        let state = |k: usize| if e.cue & (1 << k) != 0 { "on" } else { "off" };
        label.text = match (known, goal) {
            (true, goal) => {
                let lamps = match world.lamps.len() {
                    1 => format!("lamp {}", state(0)),
                    _ => format!(
                        "lamps {}",
                        world
                            .lamps
                            .iter()
                            .enumerate()
                            .map(|(k, l)| format!("{} {}", l.name, state(k)))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                };
                let goal = goal.map(|g| format!(", goal {}", world.goals[g].name));
                format!("episode {}: {lamps}{}", e.episode, goal.unwrap_or_default())
            }
            (false, _) => format!("episode {}", e.episode),
        };
        self.markers.push(label);
        // The robot's shape does not change: drawn with the world, frame-locked to base_link.
        self.body();
        self.marker_array(SceneTopic::Maze, e.stamp_ns);
    }

    /// The robot's body and heading (frame-locked to `base_link`).
    fn body(&mut self) {
        let r = self.geometry.robot_radius;
        let mut body = Marker::new(
            LATEST,
            "body",
            0,
            Shape::Cylinder,
            Pose2::new(0.0, 0.0, 0.05, 0.0),
        );
        body.scale = Point::new(2.0 * r, 2.0 * r, 0.1);
        body.color = Color::rgba(0.20, 0.45, 0.90, 0.9);
        body.frame_locked = true;
        let mut heading = Marker::new(
            LATEST,
            "body",
            1,
            Shape::Arrow,
            Pose2::new(0.0, 0.0, 0.11, 0.0),
        );
        heading.scale = Point::new(1.3 * r, 0.03, 0.03);
        heading.color = Color::rgba(1.0, 1.0, 1.0, 1.0);
        heading.frame_locked = true;
        self.markers.push(body);
        self.markers.push(heading);
    }

    fn odometry(&mut self, o: &Odometry) {
        let s = self.geometry.start;
        let (sin, cos) = s.yaw.sin_cos();
        let placed = Pose2::new(
            s.x + cos * o.x - sin * o.y,
            s.y + sin * o.x + cos * o.y,
            0.0,
            s.yaw + o.theta,
        );
        let header = Header {
            stamp_ns: o.stamp_ns,
            frame_id: MAP,
        };
        match self.geometry.pose_from {
            PoseFrom::Odometry => self.tf(header, placed),
            PoseFrom::TruePose => self.pending_tf.push_back((o.seq, header, placed)),
        }
    }

    fn true_pose(&mut self, p: &TruePose) {
        let header = Header {
            stamp_ns: p.stamp_ns,
            frame_id: MAP,
        };
        let pose = Pose2::new(p.x, p.y, 0.0, p.theta);
        if self.geometry.pose_from == PoseFrom::TruePose {
            self.true_poses = true;
            self.pending_tf.retain(|&(seq, ..)| seq != p.seq);
            self.tf(header, pose);
        }
    }

    fn tf(&mut self, header: Header, pose: Pose2) {
        let t = Transform {
            header,
            child: BASE,
            pose,
        };
        ros::tf_message(&[t], self.push(SceneTopic::Tf, header.stamp_ns));
    }

    fn robot(&mut self, stamp_ns: u64, values: &[f32]) {
        if self.geometry.world.is_none() {
            // No maze to draw it with (a robot's world is not known): with each frame.
            self.body();
        }
        // The beams: one line list, a segment and its colour per sensor.
        let mut beams = Marker::new(LATEST, "ir", 0, Shape::LineList, Pose2::default());
        beams.scale = Point::new(0.01, 0.0, 0.0);
        beams.frame_locked = true;
        for b in &self.geometry.ir {
            let Some(&reading) = values.get(b.index) else {
                continue;
            };
            // To the millimetre; red as the reading rises (a wall near), faint when nothing is
            // seen, in 16 shades.
            let d = (b.distance(reading) * 1024.0).round() / 1024.0;
            beams.points.push(Point::new(b.forward, b.left, 0.08));
            beams
                .points
                .push(Point::new(b.forward, b.left + b.side * d, 0.08));
            let v = shade(reading);
            let color = Color::rgba(1.0, 0.2 + 0.6 * (1.0 - v), 0.1, 0.35 + 0.65 * v);
            beams.colors.extend([color, color]);
        }
        if !beams.points.is_empty() {
            self.markers.push(beams);
        }
        if let Some(&light) = self.geometry.light_index.and_then(|i| values.get(i)) {
            let v = shade(light);
            let mut bulb = Marker::new(
                LATEST,
                "light",
                0,
                Shape::Sphere,
                Pose2::new(0.0, 0.0, 0.15, 0.0),
            );
            bulb.scale = Point::new(0.05, 0.05, 0.05);
            bulb.color = Color::rgba(0.3 + 0.7 * v, 0.3 + 0.6 * v, 0.2, 1.0);
            bulb.frame_locked = true;
            self.markers.push(bulb);
        }
        self.marker_array(SceneTopic::Robot, stamp_ns);
    }

    fn event(&mut self, h: &EventHeader) {
        if h.winner != EventHeader::NO_WINNER {
            self.event = Some((h.winner, h.model_count, h.is_event != 0));
        }
    }

    fn status(&mut self, m: &MotorCommand) {
        let behavior = self
            .geometry
            .behaviors
            .get(m.behavior as usize)
            .map_or("?", String::as_str);
        let event = match self.event {
            Some((w, n, true)) => format!("event {w} of {n} (new)"),
            Some((w, n, false)) => format!("event {w} of {n}"),
            None => "no event yet".to_string(),
        };
        let text = format!(
            "episode {} · {event} · {behavior}{}",
            m.episode,
            if m.decision != 0 { " (chosen)" } else { "" }
        );
        // The text stays drawn until replaced: an unchanged one is not written again.
        if text == self.status {
            return;
        }
        let mut marker = Marker::new(
            LATEST,
            "status",
            0,
            Shape::Text,
            Pose2::new(0.0, 0.0, 0.35, 0.0),
        );
        marker.scale = Point::new(0.0, 0.0, 0.08);
        marker.text.clone_from(&text);
        marker.frame_locked = true;
        self.status = text;
        self.markers.push(marker);
        self.marker_array(SceneTopic::Status, m.stamp_ns);
    }
}

/// A reading in 0..=1 in 16 shades (for a colour).
fn shade(reading: f32) -> f32 {
    (reading.clamp(0.0, 1.0) * 15.0).round() / 15.0
}

#[cfg(test)]
mod tests;
