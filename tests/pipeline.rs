//! The pipeline as real separate processes: `engram run` spawns `engram node …` children joined
//! by iceoryx2 shared memory. These tests run the built binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn engram() -> Command {
    Command::new(env!("CARGO_BIN_EXE_engram"))
}

fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sim-tmaze.toml")
}

fn unique(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

fn leftovers(pipeline: &str) -> Vec<PathBuf> {
    // Shared memory and iceoryx2's records of this user's pipeline (engram_bus::runtime).
    engram_bus::runtime::pipeline_files(pipeline)
}

/// A fresh scratch directory for test `name`.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("engram-test-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// (count, digest) of what `node` published on `topic`, from a run's JSON summary.
fn published(s: &serde_json::Value, node: &str, topic: &str) -> Option<(u64, u64)> {
    s["nodes"].as_array()?.iter().find(|n| n["node"] == node)?["published"]
        .as_array()?
        .iter()
        .find(|t| t["topic"] == topic)
        .map(|t| (t["count"].as_u64().unwrap(), t["digest"].as_u64().unwrap()))
}

/// Runs `episodes` lockstep episodes recorded into a scratch dir: (dir, file, run summary).
fn recorded_run(name: &str, episodes: u32) -> (PathBuf, PathBuf, serde_json::Value) {
    let dir = scratch(name);
    let file = dir.join("session.mcap");
    let n = episodes.to_string();
    let s = run_json(
        name,
        &["--episodes", &n, "--record", file.to_str().unwrap()],
    );
    (dir, file, s)
}

fn run_json(pipeline: &str, extra: &[&str]) -> serde_json::Value {
    let out = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={pipeline}"), "--json"])
        .args(extra)
        .output()
        .expect("engram runs");
    assert!(
        out.status.success(),
        "engram run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

#[test]
fn twenty_lockstep_episodes_reach_both_goals_with_the_lamp_on_and_off() {
    let name = unique("twenty");
    let s = run_json(&name, &["--episodes", "20"]);
    let episodes = s["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 20);
    for e in episodes {
        assert_ne!(e["outcome"], "timeout", "{e}");
        assert!(e["frames"].as_u64().unwrap() > 20, "{e}");
    }
    for goal in ["left", "right"] {
        assert!(
            episodes.iter().any(|e| e["goal"] == goal),
            "no episode reached {goal}"
        );
    }
    for light in [true, false] {
        assert!(episodes.iter().any(|e| e["light"] == light));
    }
    // Every process did its part: the executor answered every frame the simulator sent.
    let count = |node: &str, topic: &str| {
        published(&s, node, topic)
            .unwrap_or_else(|| panic!("{node} published nothing on {topic}: {s}"))
            .0
    };
    let frames = count("sim", "sensors");
    assert_eq!(frames, s["frames"].as_u64().unwrap());
    assert_eq!(count("executor", "motor"), frames);
    assert_eq!(count("aravq", "events"), frames);
    assert!(
        count("explore", "actions") >= 20 * 3,
        "a few decisions per episode"
    );
    assert!(leftovers(&name).is_empty(), "{:?}", leftovers(&name));
}

#[test]
fn two_lockstep_runs_with_one_seed_are_identical_message_for_message() {
    let digests = |s: &serde_json::Value| -> Vec<(String, String, u64, u64)> {
        let mut d = Vec::new();
        for n in s["nodes"].as_array().unwrap() {
            for t in n["published"].as_array().unwrap() {
                d.push((
                    n["node"].as_str().unwrap().to_string(),
                    t["topic"].as_str().unwrap().to_string(),
                    t["count"].as_u64().unwrap(),
                    t["digest"].as_u64().unwrap(),
                ));
            }
        }
        d.sort();
        d
    };
    let a = run_json(&unique("same-a"), &["--episodes", "6"]);
    let b = run_json(&unique("same-b"), &["--episodes", "6"]);
    let c = run_json(
        &unique("other"),
        &["--episodes", "6", "--set", "pipeline.seed=99"],
    );
    assert_eq!(digests(&a).len(), 6, "six topics published: {a}");
    assert_eq!(digests(&a), digests(&b));
    assert_ne!(digests(&a), digests(&c), "another seed, another session");
}

fn pids_of(pipeline: &str, kind: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if args.iter().any(|a| a == "node")
            && args.iter().any(|a| a == kind)
            && args
                .iter()
                .any(|a| a.contains(&format!("/run-{pipeline}-")))
        {
            pids.push(pid);
        }
    }
    pids
}

#[test]
fn a_child_killed_with_sigkill_is_reported_and_no_shared_memory_remains() {
    let name = unique("kill");
    let mut launcher = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}")])
        // Realtime at 50 Hz, endless: the pipeline is surely running when the kill comes.
        .args([
            "--set",
            "pipeline.clock=realtime",
            "--set",
            "sim.rate_hz=50",
        ])
        .args(["--set", "sim.physics_hz=500", "--episodes", "0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let victim = loop {
        if let Some(pid) = pids_of(&name, "executor").first() {
            if !leftovers(&name).is_empty() {
                break *pid;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "pipeline never came up"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(unsafe { kill(victim, 9) }, 0);
    let watchdog = Instant::now();
    let status = loop {
        if let Some(s) = launcher.try_wait().unwrap() {
            break s;
        }
        assert!(
            watchdog.elapsed() < Duration::from_secs(30),
            "launcher did not stop"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(launcher.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!status.success());
    assert!(
        stderr.contains("executor") && stderr.contains("signal 9"),
        "{stderr}"
    );
    for kind in ["sim", "aravq", "explore"] {
        assert!(pids_of(&name, kind).is_empty(), "{kind} still running");
    }
    assert!(leftovers(&name).is_empty(), "{:?}", leftovers(&name));
}

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

fn bad_config(tag: &str, body: &str) -> (PathBuf, String) {
    let name = unique(tag);
    let dir = scratch(&name);
    let path = dir.join("bad.toml");
    std::fs::write(&path, format!("[pipeline]\nname = \"{name}\"\n{body}")).unwrap();
    (path, name)
}

#[test]
fn malformed_configs_fail_before_any_process_starts_naming_file_line_and_key() {
    let cases = [
        ("syntax", "seed = = 1\n", 3, "seed"),
        (
            "unknown",
            "\n[sim.maze]\ncorridor_widht = 0.5\n",
            5,
            "corridor_widht",
        ),
        ("type", "\n[sim]\nrate_hz = \"fast\"\n", 5, "sim.rate_hz"),
        (
            "range",
            "\n[sim.maze]\ncorridor_width = 0.1\n",
            5,
            "sim.maze.corridor_width",
        ),
    ];
    for (tag, body, line, key) in cases {
        let (path, name) = bad_config(tag, body);
        let out = engram().arg("run").arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{tag}: accepted");
        assert!(
            err.contains(&format!("{}:{line}", path.display())),
            "{tag}: no file:line in {err}"
        );
        assert!(err.contains(key), "{tag}: key {key} not named in {err}");
        assert!(leftovers(&name).is_empty(), "{tag}: the bus was touched");
    }
}

#[test]
fn a_recorded_lockstep_run_holds_every_published_message() {
    let name = unique("record");
    let (dir, file, s) = recorded_run(&name, 6);
    let out = engram()
        .arg("inspect")
        .arg(&file)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let inspection: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(inspection["status"], "complete", "{inspection}");
    let recorded = |topic: &str| {
        inspection["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == format!("/{topic}"))
            .map(|c| c["messages"].as_u64().unwrap())
            .unwrap_or(0)
    };
    let mut published = std::collections::BTreeMap::<String, u64>::new();
    for n in s["nodes"].as_array().unwrap() {
        for t in n["published"].as_array().unwrap() {
            *published
                .entry(t["topic"].as_str().unwrap().to_string())
                .or_default() += t["count"].as_u64().unwrap();
        }
    }
    assert_eq!(published.len(), 6, "{published:?}");
    for (topic, count) in &published {
        assert_eq!(recorded(topic), *count, "topic {topic}");
    }
    let episodes = inspection["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 6);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(leftovers(&name).is_empty());
}

#[test]
fn a_replayed_session_as_source_gives_the_same_events_actions_and_motor_commands() {
    let name = unique("orig");
    let (dir, file, original) = recorded_run(&name, 4);
    let replayed = run_json(
        &unique("replayed"),
        &[
            "--set",
            "source.kind=replay",
            "--set",
            &format!("replay.file={:?}", file.to_str().unwrap()),
            "--set",
            "pipeline.episodes=0",
        ],
    );
    for (node, topic) in [
        ("aravq", "events"),
        ("explore", "actions"),
        ("executor", "motor"),
    ] {
        let a = published(&original, node, topic);
        assert!(a.is_some(), "{node} {topic}");
        assert_eq!(a, published(&replayed, node, topic), "{node} on {topic}");
    }
    assert_eq!(
        published(&original, "sim", "sensors"),
        published(&replayed, "replay", "sensors")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_learner_plugin_drives_the_live_pipeline_and_learns_online() {
    // cargo builds the learner's cdylib next to this test binary (`target/<profile>/deps`).
    let deps = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let name = unique("learner");
    let dir = scratch(&name);
    let saved = dir.join("online.ckpt");
    let s = run_json(
        &name,
        &[
            "--episodes",
            "4",
            "--set",
            "policy.kind=learner",
            "--set",
            &format!("learner.plugin_path=[{:?}]", deps.to_str().unwrap()),
            "--set",
            "learner.online=true",
            "--set",
            &format!("learner.save={:?}", saved.to_str().unwrap()),
        ],
    );
    let policy = s["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node"] == "policy")
        .unwrap_or_else(|| panic!("no policy node report: {s}"));
    let note = |k: &str| {
        policy["notes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n[0] == k)
            .and_then(|n| n[1].as_str().unwrap().parse::<u64>().ok())
            .unwrap_or(0)
    };
    assert_eq!(s["episodes"].as_array().unwrap().len(), 4);
    assert!(note("decisions") >= 8, "{policy}");
    assert_eq!(
        note("updates"),
        note("decisions"),
        "every decision replayed once: {policy}"
    );
    let bytes = std::fs::read(&saved).expect("the learner saved its checkpoint");
    assert!(bytes.starts_with(b"ENGRLSTM"), "an RL-LSTM checkpoint");
    let _ = std::fs::remove_dir_all(&dir);
    assert!(leftovers(&name).is_empty());
}

#[test]
fn events_of_a_recording_match_the_in_process_view_of_the_same_run() {
    let name = unique("events");
    let (dir, file, _) = recorded_run(&name, 6);
    let json = |args: &[&str]| -> serde_json::Value {
        let out = engram()
            .arg("events")
            .args(["--config", config().to_str().unwrap(), "--json"])
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let recorded = json(&[file.to_str().unwrap()]);
    let in_process = json(&["--episodes", "6"]);
    assert!(
        recorded["model_vectors"].as_array().unwrap().len() >= 4,
        "{recorded}"
    );
    let flat = |v: &serde_json::Value| -> Vec<f64> {
        v["model_vectors"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|m| m.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect()
    };
    let (a, b) = (flat(&recorded), flat(&in_process));
    assert_eq!(a.len(), b.len());
    // Equal to f32 rounding (differences of ~1e-8 observed; their source is not yet traced).
    assert!(
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5),
        "{a:?} vs {b:?}"
    );
    assert_eq!(
        recorded["events_per_episode"],
        in_process["events_per_episode"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn engram_plugins_lists_the_rl_lstm_learner_with_its_abi() {
    let deps = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let out = engram()
        .args(["plugins", "--plugin-path", deps.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = text
        .lines()
        .find(|l| l.starts_with("rl-lstm "))
        .unwrap_or_else(|| panic!("rl-lstm not listed:\n{text}"));
    assert!(line.contains("abi 1"), "{line}");
    // A file that is not a plugin gives a clear error naming it.
    let out = engram()
        .args(["plugins", "/etc/hostname"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/etc/hostname"));
}
