//! [`SourceStage`]: the simulator source's per-frame work, from bus messages to bus messages,
//! with no transport in it. The live source node and the in-process runner both drive this
//! type, so the world they simulate cannot differ. It also injects the sensor faults of
//! `sensors.fault_probability` and guards every frame with the bus's one rule
//! ([`engram_bus::guard`]), so the in-process runner and the live node are guarded alike.

use engram_bus::guard::{SensorGuard, SensorRange};
use engram_bus::{
    topics, EpisodeEvent, EpisodeKind, MotorCommand, NodeReport, Odometry, Outcome, SensorHeader,
    TruePose,
};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{EpisodeEnd, SimConfig, World, SENSOR_LEN};

/// The simulator's announced ranges: every IR proximity and the light reading lie in `[0, 1]`
/// (the world clamps them there).
pub fn sensor_ranges() -> Vec<SensorRange> {
    vec![SensorRange::new(0.0, 1.0); SENSOR_LEN]
}

/// `sensors.fault_probability`: corrupts whole frames, each value NaN, ±inf or far out of
/// range. Its own random stream, so the world's draws do not change with it.
#[derive(Debug, Clone)]
struct FaultInjector {
    probability: f64,
    rng: ChaCha8Rng,
    frames: u64,
}

impl FaultInjector {
    fn new(probability: f64, seed: u64) -> Option<Self> {
        (probability > 0.0).then(|| Self {
            probability,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5e45_0f4a_u64.rotate_left(32)),
            frames: 0,
        })
    }

    fn corrupt(&mut self, values: &mut [f32]) {
        if !self.rng.random_bool(self.probability) {
            return;
        }
        self.frames += 1;
        for v in values {
            *v = match self.rng.random_range(0..4u32) {
                0 => f32::NAN,
                1 => f32::INFINITY,
                2 => f32::NEG_INFINITY,
                // Beyond the 10 % margin of [0, 1] on either side.
                _ if self.rng.random_bool(0.5) => self.rng.random_range(1.5..100.0),
                _ => -self.rng.random_range(0.5..100.0),
            };
        }
    }
}

/// One sensed frame, as the source publishes it: `odometry`, `true_pose`, then `sensors`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceFrame {
    /// The odometry estimate of the frame.
    pub odometry: Odometry,
    /// Where the robot really was when it sensed the frame.
    pub true_pose: TruePose,
    /// The `sensors` header.
    pub header: SensorHeader,
    /// The sensor values (4 IR proximities, the light reading).
    pub values: [f32; SENSOR_LEN],
}

/// The simulated world with the source's bookkeeping: frame seq (over the whole session),
/// episode number and limit, frame period (stamps are simulated time, `seq × period`), the
/// results so far. Per episode: [`SourceStage::begin_episode`], then per frame
/// [`SourceStage::sense`] and [`SourceStage::step`] until the step ends the episode. Counts
/// every message it makes into its report.
#[derive(Debug, Clone)]
pub struct SourceStage {
    world: World,
    frame_ns: u64,
    limit: Option<u32>,
    /// The first episode's number (0, or where a rejoined run resumes).
    first: u32,
    seq: u64,
    episode: u32,
    cue: u32,
    /// Correct, wrong, timeout.
    results: (u32, u32, u32),
    /// Episodes ended at each of the world's goals.
    reached: Vec<u32>,
    /// The goal the last ended episode reached.
    last_goal: Option<usize>,
    report: NodeReport,
    faults: Option<FaultInjector>,
    guard: SensorGuard,
}

fn outcome(end: EpisodeEnd) -> Outcome {
    match end {
        EpisodeEnd::Correct => Outcome::Correct,
        EpisodeEnd::Wrong => Outcome::Wrong,
        EpisodeEnd::Timeout => Outcome::Timeout,
    }
}

impl SourceStage {
    /// A world from `config` and `seed` that runs `episodes` episodes (`None`: without end).
    pub fn new(config: &SimConfig, seed: u64, episodes: Option<u32>) -> Self {
        let world = World::new(config.clone(), seed);
        Self {
            reached: vec![0; world.layout().goals.len()],
            last_goal: None,
            world,
            frame_ns: (1e9 / config.rate_hz) as u64,
            limit: episodes,
            first: 0,
            seq: 0,
            episode: 0,
            cue: 0,
            results: (0, 0, 0),
            report: NodeReport::new("sim"),
            faults: FaultInjector::new(config.sensors.fault_probability, seed),
            guard: SensorGuard::new(sensor_ranges()),
        }
    }

    /// The same stage resuming a session that stopped before frame `seq`, its next episode
    /// numbered `episode`: a half of a split pipeline that lost its peer and rejoined goes on
    /// from there. `episodes` counts from `episode`; the world's randomness is seeded from the
    /// seed and the episode, so the resumed part does not repeat the first one's noise.
    pub fn resume(
        config: &SimConfig,
        seed: u64,
        episodes: Option<u32>,
        episode: u32,
        seq: u64,
    ) -> Self {
        let mut stage = Self::new(
            config,
            seed ^ (episode as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            episodes,
        );
        stage.first = episode;
        stage.episode = episode;
        stage.seq = seq;
        stage
    }

    /// The frame period, ns (the realtime source paces at it).
    pub fn frame_ns(&self) -> u64 {
        self.frame_ns
    }

    /// The episode running, or the next to begin.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// The seq of the next frame.
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// The world (pose, lamp, collisions).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Starts the next episode and gives its `episode` Start message; `None` once the episodes
    /// asked for are done.
    pub fn begin_episode(&mut self) -> Option<EpisodeEvent> {
        if self.limit.is_some_and(|n| self.episode - self.first >= n) {
            return None;
        }
        self.world.begin_episode(self.episode);
        self.cue = self.world.cue();
        let msg = EpisodeEvent {
            seq: self.seq,
            stamp_ns: self.seq * self.frame_ns,
            episode: self.episode,
            kind: EpisodeKind::Start as u32,
            outcome: Outcome::None as u32,
            cue: self.cue,
            reward: 0.0,
            frames: 0,
        };
        self.report.count(topics::EPISODE, &msg, &[]);
        Some(msg)
    }

    /// The sensor guard every frame passed, with its counts.
    pub fn guard(&self) -> &SensorGuard {
        &self.guard
    }

    /// Reads the sensors and odometry of the current frame (sensor values guarded).
    pub fn sense(&mut self) -> SourceFrame {
        let stamp_ns = self.seq * self.frame_ns;
        let mut values = [0.0f32; SENSOR_LEN];
        self.world.sense(&mut values);
        if let Some(f) = self.faults.as_mut() {
            f.corrupt(&mut values);
        }
        self.guard.apply(&mut values);
        let o = self.world.odometry();
        let odometry = Odometry {
            seq: self.seq,
            stamp_ns,
            episode: self.episode,
            _reserved: 0,
            x: o.x,
            y: o.y,
            theta: o.theta,
            v: o.v,
            omega: o.omega,
        };
        self.report.count(topics::ODOMETRY, &odometry, &[]);
        let p = self.world.pose();
        let true_pose = TruePose {
            seq: self.seq,
            stamp_ns,
            episode: self.episode,
            _reserved: 0,
            x: p.x,
            y: p.y,
            theta: p.theta,
        };
        self.report.count(topics::TRUE_POSE, &true_pose, &[]);
        let header = SensorHeader {
            seq: self.seq,
            stamp_ns,
            episode: self.episode,
            len: SENSOR_LEN as u32,
        };
        self.report.count(topics::SENSORS, &header, &values);
        SourceFrame {
            odometry,
            true_pose,
            header,
            values,
        }
    }

    /// Steps the world one frame with the wheel speeds of `motor` (as the bus carries them, f32)
    /// and goes on to the next frame; gives the `episode` End message when the episode ended.
    pub fn step(&mut self, motor: &MotorCommand) -> Option<EpisodeEvent> {
        let step = self.world.step(motor.left as f64, motor.right as f64);
        let stamp_ns = self.seq * self.frame_ns;
        self.seq += 1;
        let (end, reward) = step.end?;
        self.last_goal = step.goal;
        if let Some(g) = step.goal {
            self.reached[g] += 1;
        }
        match end {
            EpisodeEnd::Correct => self.results.0 += 1,
            EpisodeEnd::Wrong => self.results.1 += 1,
            EpisodeEnd::Timeout => self.results.2 += 1,
        }
        let msg = EpisodeEvent {
            seq: self.seq - 1,
            stamp_ns,
            episode: self.episode,
            kind: EpisodeKind::End as u32,
            outcome: outcome(end) as u32,
            cue: self.cue,
            reward,
            frames: self.world.frames_in_episode(),
        };
        self.report.count(topics::EPISODE, &msg, &[]);
        self.episode += 1;
        Some(msg)
    }

    /// The goal (index into the world's goals) the last ended episode reached; `None` before
    /// any ended, or when it timed out.
    pub fn last_goal(&self) -> Option<usize> {
        self.last_goal
    }

    /// The report: messages made, episodes begun or done, results, episodes per goal
    /// (`goals`: `name count` for each goal), collisions.
    pub fn finish(self) -> NodeReport {
        let goals = self
            .world
            .layout()
            .goals
            .iter()
            .zip(&self.reached)
            .map(|(g, n)| format!("{} {n}", g.name))
            .collect::<Vec<_>>()
            .join(", ");
        let mut report = self.report;
        report.note("episodes", self.episode - self.first);
        report.note("correct", self.results.0);
        report.note("wrong", self.results.1);
        report.note("timeout", self.results.2);
        report.note("goals", goals);
        report.note("collisions", self.world.collisions());
        if let Some(f) = &self.faults {
            report.note("corrupted_frames", f.frames);
        }
        let names = crate::SENSOR_NAMES.map(String::from);
        self.guard.note(&mut report, &names);
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn forward() -> MotorCommand {
        MotorCommand {
            left: 0.15,
            right: 0.15,
            ..Default::default()
        }
    }

    /// Runs an episode driving straight on until it ends; returns (frames sensed, End).
    fn drive_episode(stage: &mut SourceStage) -> (u32, EpisodeEvent) {
        let mut frames = 0;
        loop {
            stage.sense();
            frames += 1;
            if let Some(end) = stage.step(&forward()) {
                return (frames, end);
            }
        }
    }

    fn short() -> SimConfig {
        let mut c = SimConfig::default();
        c.episode.timeout_frames = 5;
        c
    }

    #[test]
    fn an_episode_begins_with_a_start_at_the_next_frame() {
        let mut stage = SourceStage::new(&SimConfig::default(), 1, None);
        let start = stage.begin_episode().unwrap();
        assert_eq!(start.kind(), Some(EpisodeKind::Start));
        assert_eq!((start.seq, start.episode, start.cue), (0, 0, 1));
        let f = stage.sense();
        assert_eq!((f.header.seq, f.odometry.seq), (0, 0));
        assert_eq!(f.header.len as usize, SENSOR_LEN);
    }

    #[test]
    fn frames_are_stamped_with_simulated_time_and_numbered_over_the_session() {
        let mut stage = SourceStage::new(&short(), 1, None);
        stage.begin_episode();
        let (frames, end) = drive_episode(&mut stage);
        assert_eq!(frames, 5);
        assert_eq!(end.outcome(), Some(Outcome::Timeout));
        assert_eq!((end.seq, end.frames, end.episode), (4, 5, 0));
        assert_eq!(end.stamp_ns, 4 * stage.frame_ns());
        let start = stage.begin_episode().unwrap();
        assert_eq!((start.seq, start.episode, start.cue), (5, 1, 0));
        let f = stage.sense();
        assert_eq!((f.header.seq, f.header.episode), (5, 1));
        assert_eq!(f.header.stamp_ns, 5 * 200_000_000);
    }

    #[test]
    fn no_episode_begins_past_the_limit() {
        let mut stage = SourceStage::new(&short(), 1, Some(2));
        for _ in 0..2 {
            assert!(stage.begin_episode().is_some());
            drive_episode(&mut stage);
        }
        assert!(stage.begin_episode().is_none());
        let report = stage.finish();
        assert!(report.notes.contains(&("episodes".into(), "2".into())));
        assert!(report.notes.contains(&("timeout".into(), "2".into())));
    }

    #[test]
    fn a_resumed_stage_numbers_on_and_counts_its_own_episodes() {
        let mut stage = SourceStage::resume(&short(), 1, Some(2), 7, 1000);
        let start = stage.begin_episode().unwrap();
        assert_eq!((start.seq, start.episode, start.cue), (1000, 7, 0));
        let (_, end) = drive_episode(&mut stage);
        assert_eq!((end.seq, end.episode, end.frames), (1004, 7, 5));
        assert_eq!(end.stamp_ns, 1004 * stage.frame_ns());
        assert_eq!(stage.begin_episode().unwrap().episode, 8);
        drive_episode(&mut stage);
        assert!(stage.begin_episode().is_none());
        assert!(stage
            .finish()
            .notes
            .contains(&("episodes".into(), "2".into())));
        // Episode 0 of a fresh stage is the stage of `new`.
        let (mut a, mut b) = (
            SourceStage::new(&short(), 3, None),
            SourceStage::resume(&short(), 3, None, 0, 0),
        );
        a.begin_episode();
        b.begin_episode();
        assert_eq!(a.sense(), b.sense());
    }

    #[test]
    fn the_same_seed_and_commands_give_the_same_messages() {
        let run = || {
            let mut stage = SourceStage::new(&short(), 3, Some(3));
            let mut frames = Vec::new();
            while stage.begin_episode().is_some() {
                loop {
                    frames.push(stage.sense());
                    if stage.step(&forward()).is_some() {
                        break;
                    }
                }
            }
            (frames, stage.finish().published)
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn injected_faults_are_held_counted_and_leave_the_world_unchanged() {
        let mut faulty = short();
        faulty.sensors.fault_probability = 0.3;
        faulty.episode.timeout_frames = 200;
        let mut clean = faulty.clone();
        clean.sensors.fault_probability = 0.0;
        let (mut a, mut b) = (
            SourceStage::new(&faulty, 5, None),
            SourceStage::new(&clean, 5, None),
        );
        a.begin_episode();
        b.begin_episode();
        // Before a good value: the midpoint of [0, 1].
        let (mut corrupted, mut last) = (0, [0.5f32; SENSOR_LEN]);
        for _ in 0..200 {
            let (fa, fb) = (a.sense(), b.sense());
            assert!(
                fa.values.iter().all(|v| (0.0..=1.0).contains(v)),
                "{:?}",
                fa.values
            );
            if fa.values != fb.values {
                // A corrupted frame: every value is the last good one.
                assert_eq!(fa.values, last);
                corrupted += 1;
            }
            last = fa.values;
            // The same world: the poses do not depend on the faults.
            assert_eq!(fa.true_pose, fb.true_pose);
            if a.step(&forward()).is_some() {
                break;
            }
            b.step(&forward());
        }
        let held = a.guard().held_frames();
        assert!(
            held >= corrupted && held > 20,
            "held {held}, corrupted {corrupted}"
        );
        assert_eq!(a.guard().held_values(), held * SENSOR_LEN as u64);
        assert_eq!(b.guard().held_frames(), 0);
        let report = a.finish();
        assert!(report
            .notes
            .contains(&("corrupted_frames".into(), held.to_string())));
        assert!(report
            .notes
            .contains(&("held_frames".into(), held.to_string())));
    }

    #[test]
    fn the_report_counts_what_the_stage_made() {
        let mut stage = SourceStage::new(&short(), 1, Some(1));
        let mut expected = NodeReport::new("sim");
        let start = stage.begin_episode().unwrap();
        expected.count(topics::EPISODE, &start, &[]);
        loop {
            let f = stage.sense();
            expected.count(topics::ODOMETRY, &f.odometry, &[]);
            expected.count(topics::TRUE_POSE, &f.true_pose, &[]);
            expected.count(topics::SENSORS, &f.header, &f.values);
            if let Some(end) = stage.step(&forward()) {
                expected.count(topics::EPISODE, &end, &[]);
                break;
            }
        }
        assert_eq!(stage.finish().published, expected.published);
    }
}
