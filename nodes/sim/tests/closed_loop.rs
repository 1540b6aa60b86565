//! The world driven by the real behaviors, in-process: the robot reaches the goal it turns to.
//! Decisions happen where the feasibility mask changes (a stand-in for ARAVQ's events that needs
//! no learning), so this checks geometry, sensors and behaviors together.

use engram_sim::{EpisodeEnd, SimConfig, World, SENSOR_LEN};
use engram_task::corridor::{Behavior, Executor, ExecutorConfig};

fn drive(world: &mut World, turn: Behavior, episode: u32) -> (EpisodeEnd, u32) {
    let mut ex = Executor::new(ExecutorConfig::default());
    world.begin_episode(episode);
    let mut frame = [0.0f32; SENSOR_LEN];
    let mut last_mask = 0;
    loop {
        world.sense(&mut frame);
        let o = world.odometry();
        ex.observe(&frame[..4], o.x, o.y, o.theta);
        let mask = ex.feasible();
        if mask != last_mask {
            let mut values = [1.0, 0.0, 0.0];
            values[turn.index()] = 0.5;
            ex.decide(&values);
            last_mask = mask;
        }
        let c = ex.command();
        if std::env::var("TRACE").is_ok() {
            let p = world.pose();
            eprintln!(
                "{:3} pose ({:.2},{:.2},{:.2}) ir {:.2?} mask {mask:03b} {:?} l {:.2} r {:.2}",
                world.frames_in_episode(),
                p.x,
                p.y,
                p.theta,
                &frame,
                c.behavior,
                c.left,
                c.right
            );
        }
        if let Some((end, _)) = world.step(c.left, c.right).end {
            return (end, world.frames_in_episode());
        }
    }
}

#[test]
fn the_robot_reaches_the_goal_it_turns_to_with_the_light_on_and_off() {
    let mut world = World::new(SimConfig::default(), 3);
    for episode in 0..8u32 {
        let turn = if episode / 2 % 2 == 0 {
            Behavior::TurnRight
        } else {
            Behavior::TurnLeft
        };
        let (end, frames) = drive(&mut world, turn, episode);
        let light_on = episode % 2 == 0;
        let expected = if (turn == Behavior::TurnRight) == light_on {
            EpisodeEnd::Correct
        } else {
            EpisodeEnd::Wrong
        };
        assert_eq!(end, expected, "episode {episode} ({frames} frames)");
        assert!(frames < 200, "episode {episode} took {frames} frames");
    }
}

#[test]
fn the_same_seed_gives_the_same_frames() {
    let run = |seed| {
        let mut w = World::new(SimConfig::default(), seed);
        w.begin_episode(0);
        let mut out = Vec::new();
        let mut f = [0.0f32; SENSOR_LEN];
        for _ in 0..50 {
            w.sense(&mut f);
            out.extend_from_slice(&f);
            w.step(0.15, 0.14);
        }
        out
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}
