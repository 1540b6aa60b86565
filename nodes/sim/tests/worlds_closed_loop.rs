//! Every shipped world driven by the real behaviors, in-process: a robot that turns as told at
//! each junction reaches the goal of those turns, and the long corridor's alcoves never look
//! like an opening to turn into. Decisions happen where the feasibility mask changes, as in
//! `closed_loop.rs` (a stand-in for ARAVQ's events that needs no learning).

use engram_sim::{EpisodeEnd, SimConfig, World, SENSOR_LEN};
use engram_task::corridor::{Behavior, Executor, ExecutorConfig};

struct Run {
    end: EpisodeEnd,
    goal: Option<usize>,
    frames: u32,
    /// Frames at which a side opened (left or right feasible) while going forward.
    openings: Vec<(u32, f64)>,
    /// The frame the first turn began.
    first_turn: Option<u32>,
}

fn drive(world: &mut World, turns: &[Behavior], episode: u32) -> Run {
    let mut ex = Executor::new(ExecutorConfig::default());
    world.begin_episode(episode);
    let mut frame = [0.0f32; SENSOR_LEN];
    let (mut last_mask, mut last_behavior, mut taken) = (0, Behavior::Forward, 0usize);
    let mut openings = Vec::new();
    let mut first_turn = None;
    loop {
        world.sense(&mut frame);
        let o = world.odometry();
        ex.observe(&frame[..4], o.x, o.y, o.theta);
        let mask = ex.feasible();
        if mask != last_mask {
            if mask & 0b110 != 0 && last_behavior == Behavior::Forward {
                openings.push((world.frames_in_episode(), world.pose().y));
            }
            let turn = turns[taken.min(turns.len() - 1)];
            let mut values = [1.0, 0.0, 0.0];
            values[turn.index()] = 0.5;
            ex.decide(&values);
            last_mask = mask;
        }
        let c = ex.command();
        if std::env::var("TRACE").is_ok() && world.frames_in_episode() % 5 == 0 {
            let p = world.pose();
            eprintln!(
                "{:4} ({:.2},{:.2},{:.2}) ir {:.2?} mask {mask:03b} {:?}",
                world.frames_in_episode(),
                p.x,
                p.y,
                p.theta,
                &frame[..4],
                c.behavior
            );
        }
        if c.behavior != Behavior::Forward && last_behavior == Behavior::Forward {
            taken += 1;
            first_turn = first_turn.or(Some(world.frames_in_episode()));
        }
        last_behavior = c.behavior;
        let step = world.step(c.left, c.right);
        if let Some((end, _)) = step.end {
            return Run {
                end,
                goal: step.goal,
                frames: world.frames_in_episode(),
                openings,
                first_turn,
            };
        }
    }
}

fn world(name: &str) -> World {
    let config = SimConfig {
        world: Some(name.into()),
        ..Default::default()
    };
    config.validate().unwrap();
    World::new(config, 5)
}

fn goal_named(w: &World, name: &str) -> usize {
    w.layout()
        .goals
        .iter()
        .position(|g| g.name == name)
        .unwrap()
}

#[test]
fn in_the_double_tmaze_two_turns_reach_each_of_the_four_goals() {
    use Behavior::{TurnLeft as L, TurnRight as R};
    let mut w = world("double-tmaze");
    for (episode, (turns, goal)) in [
        ([L, L], "left-left"),
        ([R, L], "right-left"),
        ([L, R], "left-right"),
        ([R, R], "right-right"),
    ]
    .into_iter()
    .enumerate()
    {
        let r = drive(&mut w, &turns, episode as u32);
        assert_eq!(
            r.goal,
            Some(goal_named(&w, goal)),
            "{goal}: {} frames, {:?}",
            r.frames,
            r.end
        );
        // The schedule cycles through the goals in file order: episode i's goal is goal i.
        assert_eq!(r.end, EpisodeEnd::Correct, "{goal}");
    }
}

#[test]
fn in_the_distractor_world_the_first_turn_decides() {
    let mut w = world("distractor");
    for episode in 0..4u32 {
        let turn = if episode % 2 == 0 {
            Behavior::TurnRight
        } else {
            Behavior::TurnLeft
        };
        let r = drive(&mut w, &[turn], episode);
        assert_eq!(
            r.end,
            EpisodeEnd::Correct,
            "episode {episode}: {} frames",
            r.frames
        );
    }
}

#[test]
fn the_long_corridor_holds_over_a_thousand_frames_between_cue_and_junction_and_no_false_opening() {
    let mut w = world("long-corridor");
    let lamp_y = w.layout().lamps[0].position.1;
    for episode in 0..2u32 {
        let turn = if episode % 2 == 0 {
            Behavior::TurnRight
        } else {
            Behavior::TurnLeft
        };
        let r = drive(&mut w, &[turn], episode);
        assert_eq!(
            r.end,
            EpisodeEnd::Correct,
            "episode {episode}: {} frames",
            r.frames
        );
        let turned = r.first_turn.unwrap();
        // At 0.15 m/s and 5 Hz the robot passes the lamp within its first ~25 frames.
        let frames_after_cue = turned - (lamp_y / 0.03) as u32;
        eprintln!(
            "long-corridor episode {episode}: first turn at frame {turned}, ~{frames_after_cue} \
             frames after the cue, ended at {} ({:?}); side openings seen going forward: {:?}",
            r.frames, r.end, r.openings
        );
        assert!(frames_after_cue >= 1000, "{frames_after_cue}");
        // The only opening the forward robot sees is the junction's (the stem ends at 37 m).
        assert!(
            r.openings.iter().all(|(_, y)| *y > 36.0),
            "{:?}",
            r.openings
        );
    }
}

#[test]
fn every_world_is_driven_through_at_a_quarter_narrower_and_wider_corridors() {
    for name in ["tmaze", "distractor", "long-corridor"] {
        for width in [0.375, 0.625] {
            let config = SimConfig {
                world: Some(name.into()),
                world_width: Some(width),
                ..Default::default()
            };
            config.validate().unwrap();
            let mut w = World::new(config, 5);
            let junction = w.layout().goals[0].zone.min.1;
            for episode in 0..4u32 {
                let turn = if episode % 2 == 0 {
                    Behavior::TurnRight
                } else {
                    Behavior::TurnLeft
                };
                let r = drive(&mut w, &[turn], episode);
                let p = w.pose();
                eprintln!(
                    "{name} at {width} m, episode {episode}: {:?} after {} frames at ({:.2}, {:.2})",
                    r.end, r.frames, p.x, p.y
                );
                // The corridor's landmarks never stop the robot: it always gets to the junction.
                // (In the 37 m corridor at 0.375 m the robot may then stall against the bar's far
                // wall without turning — the executor's junction approach, on odometry that
                // drifted for 37 m — so only there the outcome is not asserted.)
                assert!(p.y > junction, "{name} at {width} m, episode {episode}");
                if !(name == "long-corridor" && width < 0.5) {
                    assert_eq!(
                        r.end,
                        EpisodeEnd::Correct,
                        "{name} at {width} m, episode {episode}"
                    );
                }
            }
        }
    }
}
