//! [`World`]: a world resolved to plane geometry — walls, the start, goal boxes, lamps with
//! their rules — and what a simulator asks of it per episode and frame: which goal and which
//! lamps this episode, the light a sensor at a point reads, the goal a point is in.

use crate::geometry::{self, Aabb, Point, Segment};

/// Randomness the world draws from (the simulator's seeded generator). Draw order per episode:
/// the start offsets (the simulator's), then the goal (a `random` schedule: one
/// [`Draw::coin`] for two goals, else one [`Draw::below`]), then each `random` lamp's
/// [`Draw::coin`], in lamp order.
pub trait Draw {
    /// A fair coin.
    fn coin(&mut self) -> bool;
    /// Uniform in `0..n` (`n` ≥ 1).
    fn below(&mut self, n: usize) -> usize;
}

/// Where episodes start, and how much the start varies.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    /// Nominal position, m.
    pub position: Point,
    /// Nominal heading, rad (0 = +x).
    pub heading: f64,
    /// Uniform ± on each axis, m.
    pub offset: f64,
    /// Uniform ± on the heading, rad.
    pub heading_offset: f64,
}

/// A goal zone: reaching it ends the episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Its name (`left`, `right`, …).
    pub name: String,
    /// The zone: the robot's centre strictly inside it.
    pub zone: Aabb,
}

/// How an episode's goal is chosen among [`World::goals`].
#[derive(Debug, Clone, PartialEq)]
pub enum Schedule {
    /// Episode `e` has goal `order[e % order.len()]`.
    Cycle(Vec<usize>),
    /// Uniform among `order`, from the seed.
    Random(Vec<usize>),
}

/// When a lamp is on.
#[derive(Debug, Clone, PartialEq)]
pub enum LampRule {
    /// Always on.
    On,
    /// Always off.
    Off,
    /// On in even episodes.
    Alternate,
    /// On with probability ½, from the seed, independent of the goal.
    Random,
    /// On when the episode's goal is one of these (goal indices): a cue.
    Goal(Vec<usize>),
}

/// A cue lamp and its light model. A light sensor at point `p` sees the lamp while `p` is in
/// the lamp's view (along the view's axis within `[from, until)` of its origin, and within
/// `half_width` of the axis); it then reads `ambient + (1 − ambient) / (1 + (d / falloff)²)`
/// with `d = sqrt(((p − position) · axis)² + offset²)`: the distance to a lamp `offset` to the
/// side of the corridor's axis, measured along the axis. Lamps on together add up.
#[derive(Debug, Clone, PartialEq)]
pub struct Lamp {
    /// Its name.
    pub name: String,
    /// The point on the corridor's axis level with the lamp, m.
    pub position: Point,
    /// Unit axis the light is measured along.
    pub axis: Point,
    /// Distance of the lamp from that axis (on the wall: half the corridor width), m.
    pub offset: f64,
    /// Where it is seen from.
    pub view: View,
    /// When it is on.
    pub rule: LampRule,
    /// Which side of the axis it hangs on (+1 left of `axis`, −1 right), for drawing.
    pub side: f64,
}

/// A lamp's view: a band along a unit `axis` from `origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Start of the band (the corridor's end wall), m.
    pub origin: Point,
    /// Unit direction of the band.
    pub axis: Point,
    /// Where the band begins along the axis, m (0: at the origin).
    pub from: f64,
    /// Where it ends: seen while the distance along the axis is in `[from, until)`.
    pub until: f64,
    /// Half the band's width.
    pub half_width: f64,
}

impl View {
    /// Is `p` in the band?
    pub fn sees(&self, p: Point) -> bool {
        let q = (p.0 - self.origin.0, p.1 - self.origin.1);
        let along = q.0 * self.axis.0 + q.1 * self.axis.1;
        let across = q.0 * -self.axis.1 + q.1 * self.axis.0;
        (self.from..self.until).contains(&along) && across.abs() <= self.half_width
    }
}

/// An axis-aligned corridor as drawn: its centre line and width (the walls are its union).
#[derive(Debug, Clone, PartialEq)]
pub struct Corridor {
    /// Its name.
    pub name: String,
    /// Centre line start, m.
    pub from: Point,
    /// Centre line end, m.
    pub to: Point,
}

/// A world resolved to geometry, validated. Build one with [`crate::load`],
/// [`crate::builtin`] or [`crate::parse`]; [`World::begin`] draws an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Its name.
    pub name: String,
    /// What it is, in a line (empty when the file gives none).
    pub description: String,
    /// Where it came from (a path, `(built-in NAME)`), for messages.
    pub origin: String,
    /// Corridor width, m (0 for a world of raw walls only).
    pub width: f64,
    /// The corridors, for drawing and naming (empty for raw walls).
    pub corridors: Vec<Corridor>,
    /// Every wall.
    pub walls: Vec<Segment>,
    /// The start.
    pub start: Start,
    /// The goals, in file order; a goal's index is its number on the bus.
    pub goals: Vec<Goal>,
    /// How an episode's goal is chosen.
    pub schedule: Schedule,
    /// The lamps, in file order; lamp k is bit k of the cue code.
    pub lamps: Vec<Lamp>,
    /// Reward at the episode's goal.
    pub reward_correct: f32,
    /// Reward at any other goal.
    pub reward_wrong: f32,
    /// Frames after which an episode ends with reward 0.
    pub timeout_frames: u32,
}

/// An episode's draw: its goal and the lamps on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeDraw {
    /// Index of the goal in [`World::goals`].
    pub goal: usize,
    /// Bit k set: lamp k is on. This is the cue code of the bus's `EpisodeEvent`.
    pub lamps: u32,
}

impl World {
    /// Draws episode `episode`'s goal and lamps (after the start offsets were drawn).
    pub fn begin(&self, episode: u32, draw: &mut impl Draw) -> EpisodeDraw {
        let goal = match &self.schedule {
            Schedule::Cycle(order) => order[episode as usize % order.len()],
            Schedule::Random(order) => match order.len() {
                1 => order[0],
                // One coin for two goals: the simulator's lamp schedule before worlds.
                2 => order[if draw.coin() { 0 } else { 1 }],
                n => order[draw.below(n)],
            },
        };
        let mut lamps = 0u32;
        for (k, lamp) in self.lamps.iter().enumerate() {
            let on = match &lamp.rule {
                LampRule::On => true,
                LampRule::Off => false,
                LampRule::Alternate => episode % 2 == 0,
                LampRule::Random => draw.coin(),
                LampRule::Goal(goals) => goals.contains(&goal),
            };
            lamps |= (on as u32) << k;
        }
        EpisodeDraw { goal, lamps }
    }

    /// The noise-free light reading at `p` with the lamps of `lamps` (a bitmask) on.
    pub fn light(&self, lamps: u32, p: Point, ambient: f64, falloff: f64) -> f64 {
        let mut v = ambient;
        for (k, lamp) in self.lamps.iter().enumerate() {
            if lamps & (1 << k) == 0 || !lamp.view.sees(p) {
                continue;
            }
            let q = (p.0 - lamp.position.0, p.1 - lamp.position.1);
            let along = q.0 * lamp.axis.0 + q.1 * lamp.axis.1;
            let d = (along.powi(2) + lamp.offset.powi(2)).sqrt();
            let k = d / falloff;
            v += (1.0 - ambient) / (1.0 + k * k);
        }
        v
    }

    /// The goal whose zone holds `p`, if any.
    pub fn goal_at(&self, p: Point) -> Option<usize> {
        self.goals.iter().position(|g| g.zone.contains(p))
    }

    /// The goal a cue code stands for: the one goal whose goal-tied lamps match the code's
    /// (other lamps ignored); `None` when the code names none or several.
    pub fn goal_of_cue(&self, cue: u32) -> Option<usize> {
        let tied: u32 = self
            .lamps
            .iter()
            .enumerate()
            .filter(|(_, l)| matches!(l.rule, LampRule::Goal(_)))
            .map(|(k, _)| 1u32 << k)
            .sum();
        let pattern = |g: usize| -> u32 {
            self.lamps
                .iter()
                .enumerate()
                .filter(|(_, l)| matches!(&l.rule, LampRule::Goal(gs) if gs.contains(&g)))
                .map(|(k, _)| 1u32 << k)
                .sum()
        };
        let mut found = (0..self.goals.len()).filter(|&g| pattern(g) == cue & tied);
        match (found.next(), found.next()) {
            (Some(g), None) => Some(g),
            _ => None,
        }
    }

    /// Distance along the ray from `o` in unit direction `d` to the nearest wall.
    pub fn ray_distance(&self, o: Point, d: Point) -> f64 {
        geometry::ray_distance(&self.walls, o, d)
    }

    /// True when a disc of `radius` at (x, y) is on the floor and touches no wall.
    pub fn fits(&self, radius: f64, x: f64, y: f64) -> bool {
        geometry::fits(&self.walls, radius, x, y)
    }

    /// The walls' bounding box, m.
    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb {
            min: (f64::INFINITY, f64::INFINITY),
            max: (f64::NEG_INFINITY, f64::NEG_INFINITY),
        };
        for w in &self.walls {
            for p in [w.a, w.b] {
                b.min = (b.min.0.min(p.0), b.min.1.min(p.1));
                b.max = (b.max.0.max(p.0), b.max.1.max(p.1));
            }
        }
        b
    }
}
