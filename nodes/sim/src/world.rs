//! The simulated robot in a world ([`engram_world::World`]): differential-drive kinematics,
//! collisions, sensors, episodes. The world gives the walls, the start, the goal and lamps of
//! each episode, and the light model; the robot model (4 IR, 1 light sensor, their noise) is
//! this crate's.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::{SimConfig, SimError};

/// Number of sensor values per frame: 4 IR proximities and the light reading.
pub const SENSOR_LEN: usize = 5;
/// Names of the sensor values, in frame order.
pub const SENSOR_NAMES: [&str; SENSOR_LEN] = [
    "ir_left_front",
    "ir_left_rear",
    "ir_right_front",
    "ir_right_rear",
    "light",
];

/// The robot's true pose in the maze frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// x, m (0 = stem centre line).
    pub x: f64,
    /// y, m (0 = start wall).
    pub y: f64,
    /// Heading, rad (π/2 = up the stem).
    pub theta: f64,
}

/// The odometry estimate, integrated from (noisy) wheel encoders since the episode start.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdometryEstimate {
    /// x in the start frame (forward at start = +x), m.
    pub x: f64,
    /// y in the start frame (left at start = +y), m.
    pub y: f64,
    /// Heading change since start, rad.
    pub theta: f64,
    /// Measured forward speed, m/s.
    pub v: f64,
    /// Measured turn rate, rad/s.
    pub omega: f64,
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeEnd {
    /// The goal the lamp pointed at.
    Correct,
    /// The other goal.
    Wrong,
    /// No goal within the timeout.
    Timeout,
}

/// What a frame step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// Set when the episode ended in this step, with its reward.
    pub end: Option<(EpisodeEnd, f32)>,
    /// The robot touched a wall during this step (it stays where the contact happened).
    pub collided: bool,
    /// The goal reached (its index in the world's goals), when the step ended at one.
    pub goal: Option<usize>,
}

/// The world's draws come from the simulator's one seeded generator, in the simulator's order.
struct Rng<'a>(&'a mut ChaCha8Rng);

impl engram_world::Draw for Rng<'_> {
    fn coin(&mut self) -> bool {
        self.0.random_bool(0.5)
    }
    fn below(&mut self, n: usize) -> usize {
        self.0.random_range(0..n)
    }
}

/// The simulated world with its robot. Pure: no bus, no clock; time advances by
/// [`World::step`], randomness comes from the seed.
#[derive(Debug, Clone)]
pub struct World {
    config: SimConfig,
    layout: engram_world::World,
    draw: engram_world::EpisodeDraw,
    rng: ChaCha8Rng,
    pose: Pose,
    odometry: OdometryEstimate,
    episode: u32,
    frame_in_episode: u32,
    collisions: u64,
    /// Per IR sensor: frames left of a reflection burst and the value it reads meanwhile.
    bursts: [(u32, f64); 4],
}

impl World {
    /// A world from a validated config ([`SimConfig::validate`]) and a seed; call
    /// [`World::begin_episode`] first.
    ///
    /// # Panics
    /// When `config`'s world cannot be loaded — a world file that was not validated, or that
    /// changed since. [`World::try_new`] gives the error instead.
    pub fn new(config: SimConfig, seed: u64) -> Self {
        Self::try_new(config, seed).unwrap_or_else(|e| panic!("{e} (validate the config first)"))
    }

    /// A world from `config` and a seed, or why `config`'s world cannot be used.
    pub fn try_new(config: SimConfig, seed: u64) -> Result<Self, SimError> {
        let layout = config.world()?;
        Ok(Self::with_layout(config, layout, seed))
    }

    /// The robot of `config` in `layout` (taken as it is: validate it first), with `seed`.
    pub fn with_layout(config: SimConfig, layout: engram_world::World, seed: u64) -> Self {
        let s = &layout.start;
        let start = Pose {
            x: s.position.0,
            y: s.position.1,
            theta: s.heading,
        };
        Self {
            config,
            layout,
            draw: engram_world::EpisodeDraw { goal: 0, lamps: 1 },
            rng: ChaCha8Rng::seed_from_u64(seed),
            pose: start,
            odometry: OdometryEstimate::default(),
            episode: 0,
            frame_in_episode: 0,
            collisions: 0,
            bursts: [(0, 0.0); 4],
        }
    }

    /// The world: walls, goals, lamps.
    pub fn layout(&self) -> &engram_world::World {
        &self.layout
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Puts the robot at the start (with its random offset), resets odometry, draws the goal
    /// and the lamps.
    pub fn begin_episode(&mut self, episode: u32) {
        let s = &self.layout.start;
        let (o, ho) = (s.offset, s.heading_offset);
        let (sx, sy, heading) = (s.position.0, s.position.1, s.heading);
        let dx = if o > 0.0 {
            self.rng.random_range(-o..=o)
        } else {
            0.0
        };
        let dy = if o > 0.0 {
            self.rng.random_range(-o..=o)
        } else {
            0.0
        };
        let dt = if ho > 0.0 {
            self.rng.random_range(-ho..=ho)
        } else {
            0.0
        };
        self.pose = Pose {
            x: sx + dx,
            y: sy + dy,
            theta: heading + dt,
        };
        self.odometry = OdometryEstimate::default();
        self.bursts = [(0, 0.0); 4];
        self.episode = episode;
        self.frame_in_episode = 0;
        self.draw = self.layout.begin(episode, &mut Rng(&mut self.rng));
    }

    /// The current episode number.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// Frames sensed so far in this episode.
    pub fn frames_in_episode(&self) -> u32 {
        self.frame_in_episode
    }

    /// Whether lamp 0 is on in this episode (in the T-maze: the goal is right).
    pub fn light_on(&self) -> bool {
        self.draw.lamps & 1 != 0
    }

    /// This episode's cue code: bit k set when lamp k is on (the bus's `EpisodeEvent.cue`).
    pub fn cue(&self) -> u32 {
        self.draw.lamps
    }

    /// This episode's goal (its index in the world's goals).
    pub fn goal(&self) -> usize {
        self.draw.goal
    }

    /// The true pose.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Places the robot (tests, tools).
    pub fn set_pose(&mut self, pose: Pose) {
        self.pose = pose;
    }

    /// The odometry estimate.
    pub fn odometry(&self) -> OdometryEstimate {
        self.odometry
    }

    /// Wall contacts since creation.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Reads the sensors at the current pose into `out` (`SENSOR_LEN` values) and counts the frame.
    pub fn sense(&mut self, out: &mut [f32; SENSOR_LEN]) {
        let s = self.config.sensors.clone();
        let p = self.pose;
        let (c, si) = (p.theta.cos(), p.theta.sin());
        // Sensor mounts: (forward, left) offsets and the side they look to (+1 left, −1 right).
        let mounts = [
            (s.ir_forward_offset, s.ir_side_offset, 1.0),
            (-s.ir_forward_offset, s.ir_side_offset, 1.0),
            (s.ir_forward_offset, -s.ir_side_offset, -1.0),
            (-s.ir_forward_offset, -s.ir_side_offset, -1.0),
        ];
        for (i, (f, l, side)) in mounts.into_iter().enumerate() {
            let origin = (p.x + f * c - l * si, p.y + f * si + l * c);
            let dir = (-si * side, c * side);
            let d = self.ray_distance(origin, dir);
            out[i] = self.ir_reading(i, d) as f32;
        }
        out[4] = self.light_reading() as f32;
        self.frame_in_episode += 1;
    }

    fn ir_reading(&mut self, sensor: usize, distance: f64) -> f64 {
        let (p_burst, max_burst) = (
            self.config.sensors.ir_burst_probability,
            self.config.sensors.ir_burst_frames,
        );
        if self.bursts[sensor].0 == 0 && p_burst > 0.0 && self.rng.random_bool(p_burst) {
            let len = self.rng.random_range(2..=max_burst.max(2));
            self.bursts[sensor] = (len, self.rng.random());
        }
        if self.bursts[sensor].0 > 0 {
            self.bursts[sensor].0 -= 1;
            return self.bursts[sensor].1;
        }
        let s = &self.config.sensors;
        let (lo, hi) = (s.ir_min_range, s.ir_max_range);
        let d = distance.clamp(lo, hi);
        let clean = (1.0 / d - 1.0 / hi) / (1.0 / lo - 1.0 / hi);
        let (spike, dropout, sigma) =
            (s.ir_spike_probability, s.ir_dropout_probability, s.ir_noise);
        let u: f64 = self.rng.random();
        if u < spike {
            return self.rng.random();
        }
        if u < spike + dropout {
            return 0.0;
        }
        (clean + sigma * self.gaussian()).clamp(0.0, 1.0)
    }

    fn light_reading(&mut self) -> f64 {
        let s = &self.config.sensors;
        let v = self.layout.light(
            self.draw.lamps,
            (self.pose.x, self.pose.y),
            s.light_ambient,
            s.light_falloff,
        );
        let sigma = s.light_noise;
        (v + sigma * self.gaussian()).clamp(0.0, 1.0)
    }

    fn gaussian(&mut self) -> f64 {
        // Box-Muller; one value per call keeps the draw sequence simple to reason about.
        let u1: f64 = self.rng.random::<f64>().max(1e-12);
        let u2: f64 = self.rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Distance along the ray from `o` in unit direction `d` to the nearest wall.
    pub fn ray_distance_from(&self, o: (f64, f64), d: (f64, f64)) -> f64 {
        self.ray_distance(o, d)
    }

    fn ray_distance(&self, o: (f64, f64), d: (f64, f64)) -> f64 {
        self.layout.ray_distance(o, d)
    }

    /// True when the robot's body at (x, y) is inside the maze and touches no wall.
    pub fn fits(&self, x: f64, y: f64) -> bool {
        self.layout.fits(self.config.robot.radius, x, y)
    }

    /// Advances one sensor frame with wheel speeds `left`, `right` (m/s), then checks goals and
    /// the timeout.
    pub fn step(&mut self, left: f64, right: f64) -> StepResult {
        let r = self.config.robot.clone();
        let clamp = |v: f64| {
            if v.is_finite() {
                v.clamp(-r.max_wheel_speed, r.max_wheel_speed)
            } else {
                0.0
            }
        };
        let (mut l, mut rr) = (clamp(left), clamp(right));
        l *= 1.0 + r.wheel_slip * self.gaussian();
        rr *= 1.0 + r.wheel_slip * self.gaussian();
        let el = l * (1.0 + r.encoder_noise * self.gaussian());
        let er = rr * (1.0 + r.encoder_noise * self.gaussian());
        let substeps = (self.config.physics_hz / self.config.rate_hz)
            .round()
            .max(1.0) as usize;
        let dt = 1.0 / self.config.rate_hz / substeps as f64;
        let (v, w) = ((l + rr) / 2.0, (rr - l) / r.wheel_base);
        let (ev, ew) = ((el + er) / 2.0, (er - el) / r.wheel_base);
        let mut collided = false;
        for _ in 0..substeps {
            let p = self.pose;
            let theta = p.theta + w * dt;
            let mid = p.theta + w * dt / 2.0;
            let (nx, ny) = (p.x + v * dt * mid.cos(), p.y + v * dt * mid.sin());
            if self.fits(nx, ny) {
                self.pose = Pose {
                    x: nx,
                    y: ny,
                    theta,
                };
            } else {
                // Contact: the wheels spin, the body only turns (if it can).
                collided = true;
                self.pose.theta = theta;
            }
            let o = &mut self.odometry;
            let omid = o.theta + ew * dt / 2.0;
            o.x += ev * dt * omid.cos();
            o.y += ev * dt * omid.sin();
            o.theta += ew * dt;
        }
        self.odometry.v = ev;
        self.odometry.omega = ew;
        if collided {
            self.collisions += 1;
        }
        let (end, goal) = self.check_end();
        StepResult {
            end,
            collided,
            goal,
        }
    }

    fn check_end(&self) -> (Option<(EpisodeEnd, f32)>, Option<usize>) {
        let w = &self.layout;
        if let Some(g) = w.goal_at((self.pose.x, self.pose.y)) {
            let end = if g == self.draw.goal {
                (EpisodeEnd::Correct, w.reward_correct)
            } else {
                (EpisodeEnd::Wrong, w.reward_wrong)
            };
            return (Some(end), Some(g));
        }
        if self.frame_in_episode >= w.timeout_frames {
            return (Some((EpisodeEnd::Timeout, 0.0)), None);
        }
        (None, None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_across_the_stem_meets_the_wall_at_half_the_width() {
        let w = World::new(SimConfig::default(), 1);
        let d = w.ray_distance_from((0.0, 1.0), (-1.0, 0.0));
        assert!((d - 0.25).abs() < 1e-9, "{d}");
        // From the junction's middle, straight up to the bar's far wall.
        let d = w.ray_distance_from((0.0, 2.75), (0.0, 1.0));
        assert!((d - 0.25).abs() < 1e-9, "{d}");
    }

    #[test]
    fn the_body_fits_in_the_corridor_but_not_through_a_wall() {
        let w = World::new(SimConfig::default(), 1);
        assert!(w.fits(0.0, 1.0));
        assert!(!w.fits(0.2, 1.0), "0.1 m radius at 0.05 m from the wall");
        assert!(!w.fits(1.0, 1.0), "outside the maze");
        assert!(w.fits(1.0, 2.75), "in the right arm");
    }

    #[test]
    fn reaching_the_goal_the_lamp_points_at_gives_the_correct_reward() {
        let mut w = World::new(SimConfig::default(), 1);
        w.begin_episode(0); // alternate schedule: lamp on in episode 0 → goal right
        assert!(w.light_on());
        w.set_pose(Pose {
            x: 1.0,
            y: 2.75,
            theta: 0.0,
        });
        let step = w.step(0.0, 0.0);
        assert_eq!(step.end, Some((EpisodeEnd::Correct, 1.0)));
        assert_eq!(step.goal, Some(1));
        assert_eq!(w.layout().goals[1].name, "right");
        w.begin_episode(1); // lamp off → right is wrong
        w.set_pose(Pose {
            x: 1.0,
            y: 2.75,
            theta: 0.0,
        });
        assert_eq!(w.step(0.0, 0.0).end, Some((EpisodeEnd::Wrong, -0.5)));
    }

    #[test]
    fn each_goal_of_the_double_tmaze_ends_the_episode_naming_it() {
        let cfg = SimConfig {
            world: Some("double-tmaze".into()),
            ..Default::default()
        };
        let mut w = World::new(cfg, 1);
        for episode in 0..4 {
            w.begin_episode(episode);
            assert_eq!((w.goal(), w.cue()), (episode as usize, episode));
            for g in 0..4 {
                let c = w.layout().goals[g].zone.centre();
                w.set_pose(Pose {
                    x: c.0,
                    y: c.1,
                    theta: 0.0,
                });
                let step = w.step(0.0, 0.0);
                assert_eq!(step.goal, Some(g));
                let want = if g == episode as usize {
                    EpisodeEnd::Correct
                } else {
                    EpisodeEnd::Wrong
                };
                assert_eq!(step.end.unwrap().0, want);
            }
        }
    }

    #[test]
    fn a_stuck_episode_ends_by_timeout() {
        let mut cfg = SimConfig::default();
        cfg.episode.timeout_frames = 3;
        let mut w = World::new(cfg, 1);
        w.begin_episode(0);
        let mut f = [0.0; SENSOR_LEN];
        let mut end = None;
        for _ in 0..3 {
            w.sense(&mut f);
            end = w.step(0.0, 0.0).end;
        }
        assert_eq!(end, Some((EpisodeEnd::Timeout, 0.0)));
    }

    #[test]
    fn the_lamp_is_seen_in_the_stem_only_when_on() {
        let mut cfg = SimConfig::default();
        cfg.sensors.light_noise = 0.0;
        let mut w = World::new(cfg, 1);
        w.begin_episode(0);
        w.set_pose(Pose {
            x: 0.0,
            y: 1.0,
            theta: 1.57,
        });
        let mut f = [0.0; SENSOR_LEN];
        w.sense(&mut f);
        assert!(f[4] > 0.5, "next to the lit lamp: {}", f[4]);
        w.set_pose(Pose {
            x: 0.0,
            y: 2.75,
            theta: 1.57,
        });
        w.sense(&mut f);
        assert!(
            f[4] < 0.1,
            "from the junction the lamp is out of sight: {}",
            f[4]
        );
        w.begin_episode(1);
        w.set_pose(Pose {
            x: 0.0,
            y: 1.0,
            theta: 1.57,
        });
        w.sense(&mut f);
        assert!(f[4] < 0.1, "lamp off: {}", f[4]);
    }
}
