//! The T-maze as a world file gives the same figures as the maze the simulator built before
//! worlds were data: every frame's sensor values, true pose and odometry, and every episode's
//! end, hashed bit for bit over episodes driven by the real behaviors.
//!
//! `GOLDEN` was captured from main at 95c6eb2 (before `engram-world`), with this same test.

use engram_sim::{LightSchedule, SimConfig, World, SENSOR_LEN};
use engram_task::corridor::{Behavior, Executor, ExecutorConfig};

/// FNV-1a over 64-bit words: stable across Rust releases, unlike `DefaultHasher`.
struct Digest(u64);

impl Digest {
    fn new() -> Self {
        Digest(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f64(&mut self, v: f64) {
        self.word(v.to_bits());
    }
}

/// Runs `episodes` episodes of `config` with seed `seed`; even episodes turn right at the first
/// change of the feasibility mask, odd ones left, every third goes straight on (a timeout or a
/// wall), so both goals, both lamps and the timeout are all in the digest.
pub fn digest(config: &SimConfig, seed: u64, episodes: u32) -> (u64, [u32; 3]) {
    digest_of(World::new(config.clone(), seed), episodes)
}

fn digest_of(mut world: World, episodes: u32) -> (u64, [u32; 3]) {
    let mut d = Digest::new();
    let mut counts = [0u32; 3];
    let mut frame = [0.0f32; SENSOR_LEN];
    for episode in 0..episodes {
        let turn = match episode % 3 {
            0 => Behavior::TurnRight,
            1 => Behavior::TurnLeft,
            _ => Behavior::Forward,
        };
        let mut ex = Executor::new(ExecutorConfig::default());
        world.begin_episode(episode);
        d.word(world.light_on() as u64);
        let mut last_mask = 0;
        loop {
            world.sense(&mut frame);
            for v in frame {
                d.word(v.to_bits() as u64);
            }
            let (p, o) = (world.pose(), world.odometry());
            for v in [p.x, p.y, p.theta, o.x, o.y, o.theta, o.v, o.omega] {
                d.f64(v);
            }
            ex.observe(&frame[..4], o.x, o.y, o.theta);
            let mask = ex.feasible();
            if mask != last_mask {
                let mut values = [1.0, 0.0, 0.0];
                values[turn.index()] = 2.0;
                ex.decide(&values);
                last_mask = mask;
            }
            let c = ex.command();
            let step = world.step(c.left, c.right);
            d.word(step.collided as u64);
            if let Some((end, reward)) = step.end {
                d.word(end as u64);
                d.word(reward.to_bits() as u64);
                d.word(world.frames_in_episode() as u64);
                counts[end as usize] += 1;
                break;
            }
        }
    }
    (d.0, counts)
}

/// (seed, corridor width, random lamp, digest) of the built-in maze at main 95c6eb2, default
/// config otherwise, 12 episodes.
const GOLDEN: &[(u64, f64, bool, u64)] = &[
    (1, 0.5, false, 0x922c_f14b_c59a_bfc3),
    (7, 0.5, false, 0x9c12_e685_ebb4_e230),
    (1, 0.625, true, 0x0984_6830_15cf_80a5),
    (7, 0.625, true, 0xc633_c14c_ba68_bf07),
];

fn legacy(width: f64, random: bool) -> SimConfig {
    let mut cfg = SimConfig::default();
    cfg.maze.corridor_width = width;
    if random {
        cfg.episode.light = LightSchedule::Random;
    }
    cfg
}

#[test]
fn the_maze_from_sim_maze_keys_gives_the_digests_of_main() {
    for &(seed, width, random, want) in GOLDEN {
        let (got, counts) = digest(&legacy(width, random), seed, 12);
        assert_eq!(
            got, want,
            "seed {seed} width {width} random {random}: {counts:?}"
        );
        assert!(
            counts[0] > 0 && counts[1] > 0,
            "both goals reached: {counts:?}"
        );
    }
}

#[test]
fn the_tmaze_world_file_gives_the_same_digests_as_the_built_in_maze() {
    for &(seed, _, _, want) in GOLDEN.iter().filter(|g| g.1 == 0.5 && !g.2) {
        let cfg = SimConfig {
            world: Some("tmaze".into()),
            ..Default::default()
        };
        let (got, _) = digest_of(World::new(cfg, seed), 12);
        assert_eq!(got, want, "seed {seed}");
    }
    // The random schedule too: the file's `random` draws as `episode.light = "random"` did.
    for seed in [1u64, 7] {
        let text = engram_world::builtin_text("tmaze")
            .unwrap()
            .replace("schedule = \"alternate\"", "schedule = \"random\"");
        let layout = engram_world::parse("t", &text, &Default::default(), 0.1).unwrap();
        let file = digest_of(World::with_layout(SimConfig::default(), layout, seed), 12);
        assert_eq!(file, digest(&legacy(0.5, true), seed, 12), "seed {seed}");
    }
}

#[test]
fn a_width_set_over_the_legacy_maze_is_the_maze_of_that_width() {
    let cfg = SimConfig {
        world_width: Some(0.625),
        episode: engram_sim::EpisodeConfig {
            light: LightSchedule::Random,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(digest(&cfg, 1, 12).0, GOLDEN[2].3);
}
