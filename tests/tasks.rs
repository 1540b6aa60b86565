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

/// The double T-maze's four cue states give four kinds of event sequence before the first
/// junction: with both lamps lighting the stem's end, "first on" and "both on" gave the same
/// events, and no learner could have told them apart (docs/tasks-results.md).
#[test]
fn every_cue_state_of_the_double_tmaze_has_its_own_events_before_the_first_decision() {
    let o = engram()
        .args([
            "events",
            "--set",
            "task=double-tmaze",
            "--episodes",
            "16",
            "--verbose",
        ])
        .output()
        .unwrap();
    let text = common::stdout_and_stderr(&o);
    assert!(o.status.success(), "{text}");
    let mut cue_of = std::collections::BTreeMap::new();
    let mut seq: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    let mut decided = std::collections::BTreeSet::new();
    for line in text.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            // `episode E frame F winner Some(W) behavior B mask M sensors [...]`
            ["episode", e, "frame", _, "winner", w, "behavior", b, ..] => {
                let e: u32 = e.parse().unwrap();
                let Some(w) = w.strip_prefix("Some(").and_then(|w| w.strip_suffix(')')) else {
                    continue;
                };
                if *b != "0" {
                    decided.insert(e);
                }
                if !decided.contains(&e) {
                    let s = seq.entry(e).or_default();
                    let w: u32 = w.parse().unwrap();
                    if s.last() != Some(&w) {
                        s.push(w);
                    }
                }
            }
            // `episode E <cue name> <outcome> frames F events N`
            ["episode", e, rest @ ..] if line.contains(" events ") => {
                let name = rest
                    .iter()
                    .take_while(|w| !["correct", "wrong", "timeout"].contains(w))
                    .copied()
                    .collect::<Vec<_>>()
                    .join(" ");
                cue_of.insert(e.parse::<u32>().unwrap(), name);
            }
            _ => {}
        }
    }
    assert_eq!(cue_of.len(), 16, "{text}");
    let mut owner: std::collections::BTreeMap<&Vec<u32>, &String> = Default::default();
    for (e, s) in &seq {
        let cue = &cue_of[e];
        if let Some(other) = owner.insert(s, cue) {
            assert_eq!(
                other, cue,
                "{s:?} before the first junction in `{other}` and `{cue}`"
            );
        }
    }
    let cues: std::collections::BTreeSet<_> = owner.values().collect();
    assert_eq!(cues.len(), 4, "{text}");
}
