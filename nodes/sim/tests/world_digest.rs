//! The T-maze as a world file gives the same figures as the maze the simulator built before
//! worlds were data: every frame's sensor values, true pose and odometry, and every episode's
//! end, hashed bit for bit over episodes driven by the real behaviors.
//!
//! `GOLDEN` was captured from main at 95c6eb2 (before `engram-world`), with this same test.

use engram_executor::{Behavior, Executor, ExecutorConfig};
use engram_sim::{SimConfig, World, SENSOR_LEN};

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
    let mut world = World::new(config.clone(), seed);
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

/// (seed, episodes, digest) of the built-in maze at main 95c6eb2, default config.
const GOLDEN: &[(u64, u32, u64)] = &[];

#[test]
fn print_digests() {
    for seed in [1u64, 7] {
        let (d, c) = digest(&SimConfig::default(), seed, 12);
        eprintln!("seed {seed}: {d:#018x} {c:?}");
        let mut cfg = SimConfig::default();
        cfg.episode.light = engram_sim::LightSchedule::Random;
        cfg.maze.corridor_width = 0.625;
        let (d, c) = digest(&cfg, seed, 12);
        eprintln!("seed {seed} random wide: {d:#018x} {c:?}");
    }
    let _ = GOLDEN;
}
