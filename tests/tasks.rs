//! Tasks from outside engram's crates: the example task file (`examples/third-party-task/`)
//! explores, trains and runs live through the multi-process pipeline, its session and bundle
//! name it, and a malformed task file is refused naming file, line and key before any process
//! starts. These tests run the built binary.

mod common;

use common::{engram, scratch};
use std::path::Path;

fn example() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/third-party-task/task.toml")
}

#[test]
fn the_example_task_from_outside_the_crates_trains_and_runs_live() {
    let out = scratch("task-example");
    let o = engram()
        .args(["demo", "--task"])
        .arg(example())
        .args(["--iterations", "120000", "--eval-episodes", "40", "--out"])
        .arg(out.join("demo"))
        .output()
        .unwrap();
    let text = common::stdout_and_stderr(&o);
    assert!(o.status.success(), "{text}");
    // The task's own cue and goal names, from its own world.
    assert!(
        text.contains("lamp on") && text.contains("lamp off"),
        "{text}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("demo/report.json")).unwrap())
            .unwrap();
    let e = &report[0]["evaluation"];
    assert_eq!(e["episodes"], 40, "{text}");
    let rate = e["success_rate"].as_f64().unwrap();
    assert!(rate >= 0.9, "the example task was learned: {rate} ({e})");
    // The session names the task file, so `train` and `inspect` know it; so does the bundle.
    let session = out.join("demo/exploration.mcap");
    let i = common::inspect(&session);
    let task = i["task"].as_str().unwrap_or_default().to_string();
    assert!(task.ends_with("examples/third-party-task/task.toml"), "{i}");
    assert!(Path::new(&task).is_absolute(), "{task}");
    // `eval` with no config runs the bundle's task, live.
    let o = engram()
        .args(["eval", "--episodes", "10", "--json", "--policy"])
        .arg(out.join("demo/policy.bundle"))
        .output()
        .unwrap();
    let text = common::stdout_and_stderr(&o);
    assert!(o.status.success(), "{text}");
    let eval: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let names: Vec<&str> = eval["by_cue"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| c["name"].as_str())
        .collect();
    assert!(names.iter().all(|n| n.starts_with("lamp ")), "{eval}");
}

#[test]
fn a_malformed_task_file_is_refused_before_any_process_starts() {
    let dir = scratch("task-bad");
    let file = dir.join("task.toml");
    std::fs::write(
        &file,
        "[task]\nname = \"mine\"\nrobot = \"corridor\"\nworld = \"missing-world.toml\"\n",
    )
    .unwrap();
    let name = format!("task-bad-{}", std::process::id());
    let o = engram()
        .args(["run", "sim-tmaze", "--episodes", "1", "--set"])
        .arg(format!("task={}", file.display()))
        .args(["--set", &format!("pipeline.name={name}")])
        .output()
        .unwrap();
    let text = common::stdout_and_stderr(&o);
    assert_ne!(o.status.code(), Some(0), "{text}");
    assert!(text.contains("task.toml:4"), "file and line: {text}");
    assert!(text.contains("task.world"), "key: {text}");
    assert!(text.contains("missing-world.toml"), "what: {text}");
    assert!(common::leftovers(&name).is_empty(), "no process started");
}
