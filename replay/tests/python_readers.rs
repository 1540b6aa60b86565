//! Independent readers open our files: the Python `mcap` + `mcap-ros2-support` and `rosbags`
//! packages decode every message of a recorded session and find what was published.
//!
//! Runs `tests/python/check_session.py` with the interpreter named by `ENGRAM_PYTHON` (a venv
//! with `pip install mcap mcap-ros2-support rosbags`); without it the test says so and passes.

mod common;
#[path = "../../tests/common/skip.rs"]
mod skip;

use common::{check_with_python, python};

use std::path::Path;
use std::process::Command;

use engram_bus::schema::Message;
use engram_replay::message_to_json;
use serde_json::json;

#[test]
fn python_readers_decode_every_message_of_a_session() {
    let Some(python) = python() else {
        skip::skip(
            "the Python MCAP readers' check",
            "ENGRAM_PYTHON is not set",
            "eval \"$(.ci/python-venv)\"",
        );
        return;
    };
    let msgs = common::messages(3, 30);
    let dir = common::temp_dir();
    let path = dir.path().join("python.mcap");
    std::fs::write(&path, common::session_bytes(&msgs, 50)).unwrap();
    check_with_python(
        &python,
        &path,
        &msgs,
        json!({"engram": {"pipeline": "fixture", "aravq.delta": "0.3", "aravq.epsilon": "0.8"}}),
    );
}

#[test]
fn the_python_checker_notices_a_wrong_value_and_a_missing_message() {
    let Some(python) = python() else {
        skip::skip(
            "the Python MCAP readers' check",
            "ENGRAM_PYTHON is not set",
            "eval \"$(.ci/python-venv)\"",
        );
        return;
    };
    let msgs = common::messages(1, 10);
    let dir = common::temp_dir();
    let path = dir.path().join("python-wrong.mcap");
    std::fs::write(&path, common::session_bytes(&msgs, 50)).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/check_session.py");
    let mut wrong = msgs.clone();
    if let Message::Sensors { values, .. } = &mut wrong[1] {
        values[0] += 0.5;
    }
    wrong.pop();
    let expected = json!({ "messages": wrong.iter().map(|m| json!({
        "topic": m.topic().mcap_topic(), "log_time": m.stamp_ns(), "msg": message_to_json(m),
    })).collect::<Vec<_>>() });
    let expected_path = path.with_extension("expected.json");
    std::fs::write(&expected_path, expected.to_string()).unwrap();
    let out = Command::new(python)
        .arg(&script)
        .arg(&path)
        .arg(&expected_path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{stdout}");
    assert!(stdout.contains("/sensors[0].values[0]"), "{stdout}");
    assert!(
        stdout.contains("expected 65 messages, read 66") || stdout.contains("messages, read"),
        "{stdout}"
    );
}
