//! Every recorded session carries the robot's world as standard ROS 2 messages (`/scene/*`,
//! `/tf`; engram-scene), one per frame (the maze once per episode), which independent readers
//! decode with their own ROS 2 types: `tests/python/check_scene.py` with rosbags and
//! mcap-ros2-support when ENGRAM_PYTHON is set (CI sets it), the counts always.

mod common;

use std::process::Command;

use common::*;

/// A recorded session, in a scratch directory the caller keeps: (directory, file).
fn record(name: &str, extra: &[&str]) -> (Scratch, std::path::PathBuf) {
    let dir = scratch(name);
    let file = dir.join("session.mcap");
    let out = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}")])
        .args(["--episodes", "4", "--record", file.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        leftovers(name).is_empty(),
        "shared memory left: {:?}",
        leftovers(name)
    );
    (dir, file)
}

#[test]
fn a_recorded_session_has_a_scene_frame_by_frame_that_standard_ros2_readers_decode() {
    let name = unique("scene");
    let (_dir, file) = record(&name, &[]);
    let i = inspect(&file);
    let frames = recorded(&i, "sensors");
    assert!(frames > 100, "{i}");
    for topic in ["tf", "true_pose", "scene/robot"] {
        assert_eq!(recorded(&i, topic), frames, "{topic}: one per frame; {i}");
    }
    // The status when its text changes: at least once an episode, at most once a command.
    let status = recorded(&i, "scene/status");
    assert!(status >= 4 && status < recorded(&i, "motor"), "{i}");
    assert_eq!(recorded(&i, "scene/maze"), 4, "one per episode");

    match std::env::var_os("ENGRAM_PYTHON") {
        Some(python) => {
            let out = Command::new(python)
                .arg(concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/tests/python/check_scene.py"
                ))
                .arg(&file)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "check_scene.py failed:\n{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        None => common::skip(
            "tests/scene.rs: rosbags and mcap-ros2-support read the scene topics",
            "ENGRAM_PYTHON is not set",
            "eval \"$(.ci/python-venv)\"",
        ),
    }
}

#[test]
fn a_replayed_simulated_session_keeps_its_true_pose_and_so_its_scene() {
    let name = unique("scene-replay");
    let (_dir, file) = record(&name, &[]);
    let again = file.with_file_name("again.mcap");
    let out = engram()
        .arg("run")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/configs/replay-tmaze.toml"
        ))
        .args(["--set", &format!("pipeline.name={name}-r")])
        .args(["--set", &format!("replay.file={}", file.display())])
        .args(["--record", again.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (a, b) = (inspect(&file), inspect(&again));
    for topic in ["true_pose", "tf", "scene/maze", "scene/robot"] {
        assert!(recorded(&a, topic) > 0, "{topic}");
        assert_eq!(recorded(&a, topic), recorded(&b, topic), "{topic}");
    }
}
