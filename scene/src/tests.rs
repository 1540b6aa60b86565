use super::*;
use engram_bus::SensorHeader;
use proptest::prelude::*;

fn sim() -> SceneGeometry {
    SceneGeometry::simulated(&engram_sim::SimConfig::default())
}

/// One frame as a simulated pipeline publishes it (in the recorder's order).
fn frame(seq: u64, episode: u32) -> Vec<Message> {
    let stamp_ns = seq * 200_000_000;
    vec![
        Message::Sensors {
            header: SensorHeader {
                seq,
                stamp_ns,
                episode,
                len: 5,
            },
            values: vec![0.5, 0.4, 0.0, 1.0, 0.7],
        },
        Message::Odometry(Odometry {
            seq,
            stamp_ns,
            episode,
            x: 0.1 * seq as f64,
            ..Default::default()
        }),
        Message::Events {
            header: EventHeader {
                seq,
                stamp_ns,
                episode,
                winner: 2,
                model_count: 4,
                is_event: (seq % 3 == 0) as u8,
                ..Default::default()
            },
            model_vector: vec![0.1; 5],
        },
        Message::Motor(MotorCommand {
            seq,
            stamp_ns,
            episode,
            behavior: 1,
            ..Default::default()
        }),
        Message::TruePose(TruePose {
            seq,
            stamp_ns,
            episode,
            x: 0.0,
            y: 0.3,
            theta: 1.0,
            ..Default::default()
        }),
    ]
}

fn start(seq: u64, episode: u32, cue: u32) -> Message {
    Message::Episode(EpisodeEvent {
        seq,
        episode,
        kind: EpisodeKind::Start as u32,
        cue,
        ..Default::default()
    })
}

fn counts(
    scene: &mut Scene,
    messages: &[Message],
) -> std::collections::BTreeMap<SceneTopic, usize> {
    let mut counts = std::collections::BTreeMap::new();
    for m in messages {
        for s in scene.observe(m) {
            assert_eq!(
                &s.data[..4],
                &[0, 1, 0, 0],
                "{:?} lacks the CDR header",
                s.topic
            );
            // A transform held for its frame comes out with a later frame's message.
            assert!(
                s.stamp_ns == m.stamp_ns() || s.topic == SceneTopic::Tf,
                "{:?}",
                s.topic
            );
            *counts.entry(s.topic).or_default() += 1;
        }
    }
    counts
}

#[test]
fn a_simulated_session_has_every_channel_at_its_rate() {
    let mut messages = vec![start(0, 0, 1)];
    for seq in 0..10 {
        messages.extend(frame(seq, 0));
    }
    messages.push(start(10, 1, 0));
    for seq in 10..15 {
        messages.extend(frame(seq, 1));
    }
    let c = counts(&mut Scene::new(sim()), &messages);
    assert_eq!(c[&SceneTopic::Maze], 2, "once per episode");
    for t in [SceneTopic::Tf, SceneTopic::Robot] {
        assert_eq!(c[&t], 15, "{t:?}: one per frame");
    }
    // The status text changes when a frame's event does (`is_event` every third frame) and at
    // the new episode.
    assert_eq!(c[&SceneTopic::Status], 10, "one per change");
}

#[test]
fn a_status_is_written_when_its_text_changes() {
    let mut scene = Scene::new(sim().with_behaviors(vec!["forward".into(), "turn".into()]));
    scene.observe(&start(0, 0, 1));
    let motor = |seq: u64, behavior: u32, episode: u32| {
        Message::Motor(MotorCommand {
            seq,
            episode,
            behavior,
            ..Default::default()
        })
    };
    assert_eq!(scene.observe(&motor(0, 1, 0)).len(), 1, "the first");
    assert!(scene.observe(&motor(1, 1, 0)).is_empty(), "the same text");
    assert_eq!(scene.observe(&motor(2, 0, 0)).len(), 1, "another behavior");
    scene.observe(&start(3, 1, 0));
    assert_eq!(scene.observe(&motor(3, 0, 1)).len(), 1, "another episode");
}

#[test]
fn the_robot_is_one_line_list_of_beams_and_its_light_its_body_is_drawn_with_the_maze() {
    let header = [
        &0i32.to_le_bytes()[..],
        &0u32.to_le_bytes(),
        &10u32.to_le_bytes(),
        b"base_link\0",
    ]
    .concat();
    let count = |data: &[u8], s: &[u8]| data.windows(s.len()).filter(|w| *w == s).count();
    let mut scene = Scene::new(sim());
    let maze = scene.observe(&start(0, 0, 1))[0].data.clone();
    assert_eq!(
        count(&maze, b"body\0"),
        2,
        "body and heading, once an episode"
    );
    let out = scene.observe(&frame(0, 0)[0]);
    assert_eq!(out.len(), 1);
    let data = &out[0].data;
    assert_eq!(&data[4..8], &2u32.to_le_bytes(), "two markers");
    assert_eq!(count(data, b"ir\0"), 1, "the beams in one marker");
    assert_eq!((count(data, b"body\0"), count(data, b"light\0")), (0, 1));
    // Each marker's header: stamp 0 (the latest transform) in base_link.
    assert_eq!(count(data, &header), 2);
    // Without a world there is no maze: the body comes with each frame.
    let mut robot = Scene::new(SceneGeometry::robot(0.1));
    let out = robot.observe(&frame(0, 0)[0]);
    assert_eq!(count(&out[0].data, b"body\0"), 2);
}

#[test]
fn a_robot_without_a_maze_gets_its_odometry_as_tf_and_no_maze() {
    let mut messages = vec![start(0, 0, u32::MAX)];
    for seq in 0..4 {
        // A robot publishes no true pose.
        messages.extend(
            frame(seq, 0)
                .into_iter()
                .filter(|m| !matches!(m, Message::TruePose(_))),
        );
    }
    let c = counts(&mut Scene::new(SceneGeometry::robot(0.1)), &messages);
    assert_eq!(c.get(&SceneTopic::Maze), None);
    assert_eq!(c[&SceneTopic::Tf], 4);
    assert_eq!(c[&SceneTopic::Robot], 4);
}

#[test]
fn the_transform_carries_the_true_pose() {
    let mut scene = Scene::new(sim());
    let p = TruePose {
        stamp_ns: 1_500_000_000,
        x: 0.25,
        y: 1.5,
        theta: std::f64::consts::FRAC_PI_2,
        ..Default::default()
    };
    let out = scene.observe(&Message::TruePose(p));
    let tf = &out.iter().find(|m| m.topic == SceneTopic::Tf).unwrap().data;
    // count 1; header: sec 1, nanosec 5e8, "map"; child "base_link"; then the translation.
    let b = &tf[4..];
    assert_eq!(&b[0..4], &1u32.to_le_bytes());
    assert_eq!(&b[4..8], &1i32.to_le_bytes());
    assert_eq!(&b[8..12], &500_000_000u32.to_le_bytes());
    assert_eq!(&b[12..16], &4u32.to_le_bytes());
    assert_eq!(&b[16..20], b"map\0");
    assert_eq!(&b[20..24], &10u32.to_le_bytes());
    assert_eq!(&b[24..34], b"base_link\0");
    // padding to 8, then x, y, z, qx, qy, qz, qw.
    let f = |i: usize| f64::from_le_bytes(b[i..i + 8].try_into().unwrap());
    assert_eq!((f(40), f(48), f(56)), (0.25, 1.5, 0.0));
    // The quaternion on its grid (2^-16): within half a step of sin, cos of yaw / 2.
    let half = std::f64::consts::FRAC_PI_4;
    let step = ros::ROTATION_STEP;
    assert!((f(80) - half.sin()).abs() <= step / 2.0 && (f(88) - half.cos()).abs() <= step / 2.0);
    assert_eq!(f(80) / step, (f(80) / step).round(), "on the grid");
    assert!((f(80).powi(2) + f(88).powi(2) - 1.0).abs() < 2.0 * step);
    assert_eq!(b.len(), 96);
}

#[test]
fn the_schemas_are_the_standard_ones() {
    for t in SceneTopic::ALL {
        let first = t.schema_text().lines().next().unwrap();
        let expected = match t.schema_name() {
            "visualization_msgs/msg/MarkerArray" => "visualization_msgs/Marker[] markers",
            "tf2_msgs/msg/TFMessage" => "geometry_msgs/TransformStamped[] transforms",
            other => panic!("unexpected schema {other}"),
        };
        assert_eq!(first, expected);
        assert_eq!(SceneTopic::from_topic(t.topic()), Some(t));
    }
    assert!(MARKER_ARRAY.contains("MSG: visualization_msgs/MeshFile"));
}

#[test]
fn the_maze_shows_which_goal_the_lamp_points_at() {
    let mut scene = Scene::new(sim());
    let on = scene.observe(&start(0, 0, 1))[0].data.clone();
    let off = scene.observe(&start(0, 0, 0))[0].data.clone();
    assert_ne!(on, off);
    let text = |b: &[u8], s: &str| b.windows(s.len()).any(|w| w == s.as_bytes());
    assert!(text(&on, "lamp on, goal right") && text(&off, "lamp off, goal left"));
}

#[test]
fn a_simulated_session_without_true_pose_gets_its_transforms_from_odometry() {
    // As recorded before the `true_pose` topic existed.
    let mut messages = vec![start(0, 0, 1)];
    for seq in 0..6 {
        messages.extend(
            frame(seq, 0)
                .into_iter()
                .filter(|m| !matches!(m, Message::TruePose(_))),
        );
    }
    let mut scene = Scene::new(sim());
    let c = counts(&mut scene, &messages);
    assert_eq!(
        c[&SceneTopic::Tf],
        4,
        "each frame's, once two later show no true pose came"
    );
    let last = scene.finish();
    assert_eq!(last.len(), 2);
    assert_eq!(
        (last[1].topic, last[1].stamp_ns),
        (SceneTopic::Tf, 5 * 200_000_000)
    );
    assert!(scene.finish().is_empty());
}

#[test]
fn a_true_pose_written_after_the_next_frames_first_message_gives_one_transform() {
    // Under load the recorder's reorder window can be too short: frame 1's sensors ahead of
    // frame 0's true pose. Each frame still has exactly one transform, its true pose.
    let (f0, f1) = (frame(0, 0), frame(1, 0));
    let pose = |f: &[Message]| {
        f.iter()
            .find(|m| matches!(m, Message::TruePose(_)))
            .cloned()
    };
    let mut late = vec![start(0, 0, 1), pose(&f0).unwrap()];
    late.extend(
        f0.iter()
            .filter(|m| !matches!(m, Message::TruePose(_)))
            .cloned(),
    );
    late.extend(f1.iter().cloned());
    let mut messages = vec![start(0, 0, 1)];
    messages.extend(frame(0, 0));
    let (sensors1, rest1): (Vec<_>, Vec<_>) = f1
        .iter()
        .cloned()
        .partition(|m| matches!(m, Message::Sensors { .. }));
    let (pose0, rest0): (Vec<_>, Vec<_>) = messages
        .drain(..)
        .partition(|m| matches!(m, Message::TruePose(_)));
    let mut out_of_order = rest0;
    out_of_order.extend(sensors1);
    out_of_order.extend(pose0);
    out_of_order.extend(rest1);
    for order in [late, out_of_order] {
        let mut scene = Scene::new(sim());
        let c = counts(&mut scene, &order);
        assert_eq!(c[&SceneTopic::Tf], 2, "{order:?}");
        assert!(scene.finish().is_empty());
    }
}

#[test]
fn with_a_true_pose_in_every_frame_nothing_is_left_to_finish() {
    let mut scene = Scene::new(sim());
    let c = counts(&mut scene, &frame(0, 0));
    assert_eq!(c[&SceneTopic::Tf], 1);
    assert!(scene.finish().is_empty());
}

#[test]
fn a_scene_joining_mid_episode_draws_the_maze_at_once_with_the_lamp_unknown() {
    let mut scene = Scene::new(sim());
    let topics: Vec<SceneTopic> = scene
        .observe(&frame(40, 3)[0])
        .iter()
        .map(|m| m.topic)
        .collect();
    assert_eq!(topics, [SceneTopic::Maze, SceneTopic::Robot]);
    // The same episode goes on without another maze; the next starts with its own.
    assert_eq!(scene.observe(&frame(41, 3)[0]).len(), 1);
    assert_eq!(scene.observe(&start(42, 4, 1))[0].topic, SceneTopic::Maze);
    assert_eq!(scene.observe(&frame(42, 4)[0]).len(), 1);
    // Live, the last episode's end may come after the next one's first frame: no maze for it.
    let end = Message::Episode(EpisodeEvent {
        seq: 41,
        episode: 3,
        kind: EpisodeKind::End as u32,
        ..Default::default()
    });
    assert!(scene.observe(&end).is_empty());
}

proptest! {
    /// The beam's length is the distance the simulator's IR model saw.
    #[test]
    fn a_beam_is_as_long_as_the_distance_the_reading_stands_for(d in 0.1f64..0.8) {
        let b = sim().ir[0];
        let reading = (1.0 / d - 1.0 / b.max_range) / (1.0 / b.min_range - 1.0 / b.max_range);
        prop_assert!((b.distance(reading as f32) - d).abs() < 1e-5 * d.max(1.0) * 10.0);
    }

    /// No message, however odd its values, makes the scene panic or write a malformed string.
    #[test]
    fn any_message_is_drawn_without_panic(
        values in proptest::collection::vec(proptest::num::f32::ANY, 0..12),
        behavior in any::<u32>(),
        winner in any::<i32>(),
        stamp in any::<u64>(),
        cue in any::<u32>(),
    ) {
        let mut scene = Scene::new(sim());
        let header = SensorHeader { stamp_ns: stamp, len: values.len() as u32, ..Default::default() };
        scene.observe(&start(0, 0, cue));
        scene.observe(&Message::Sensors { header, values });
        scene.observe(&Message::Events {
            header: EventHeader { winner, stamp_ns: stamp, ..Default::default() },
            model_vector: vec![],
        });
        let out = scene.observe(&Message::Motor(MotorCommand { behavior, stamp_ns: stamp, ..Default::default() }));
        prop_assert_eq!(out.len(), 1);
    }
}

#[test]
fn any_world_is_drawn_from_its_data_with_the_cues_goal_marked() {
    let config = engram_sim::SimConfig {
        world: Some("double-tmaze".into()),
        ..Default::default()
    };
    let world = config.world().unwrap();
    let mut scene = Scene::new(SceneGeometry::simulated(&config));
    // Cue 0b10: the second lamp on, the goal `left-right` (index 2).
    let msg = scene.observe(&start(0, 0, 0b10))[0].data.clone();
    let text = |s: &str| msg.windows(s.len()).any(|w| w == s.as_bytes());
    assert!(
        text("lamps first-turn off, second-turn on, goal left-right"),
        "the label names the lamps and the goal"
    );
    for ns in ["walls", "goals", "lamp"] {
        assert!(text(ns), "{ns}");
    }
    assert_eq!(world.goal_of_cue(0b10), Some(2));
    // A code with bits of lamps the world lacks is unknown: no goal named.
    let msg = scene.observe(&start(1, 1, 0b100))[0].data.clone();
    assert!(!msg.windows(5).any(|w| w == b"goal "), "unknown cue");
}
