//! The pipeline as real separate processes: `engram run` spawns `engram node …` children joined
//! by iceoryx2 shared memory. These tests run the built binary.

mod common;

use common::scratch;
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

/// (count, digest) of what `node` published on `topic`, from a run's JSON summary.
fn published(s: &serde_json::Value, node: &str, topic: &str) -> Option<(u64, u64)> {
    s["nodes"].as_array()?.iter().find(|n| n["node"] == node)?["published"]
        .as_array()?
        .iter()
        .find(|t| t["topic"] == topic)
        .map(|t| (t["count"].as_u64().unwrap(), t["digest"].as_u64().unwrap()))
}

/// Recorded runs and long runs take turns. In lockstep the recorder is not (yet) part of the
/// frame protocol: on a loaded machine (debug build, tests in parallel, 2 cores) it falls more
/// than a buffer behind and drops messages, and the recording is incomplete.
static TAKE_TURNS: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn take_turns() -> std::sync::MutexGuard<'static, ()> {
    TAKE_TURNS.lock().unwrap_or_else(|e| e.into_inner())
}

/// Messages the recorder of `file` found missing (sequence gaps), all topics.
fn recording_losses(file: &Path) -> u64 {
    let out = engram()
        .arg("inspect")
        .arg(file)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let i: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    i["metadata"]["engram.recording"]
        .as_object()
        .map(|m| {
            m.iter()
                .filter(|(k, _)| k.ends_with(".missing"))
                .map(|(_, v)| v.as_str().and_then(|v| v.parse::<u64>().ok()).unwrap_or(0))
                .sum()
        })
        .unwrap_or(0)
}

/// Runs `episodes` lockstep episodes recorded into a scratch dir: (dir, file, run summary).
fn recorded_run(name: &str, episodes: u32) -> (common::Scratch, PathBuf, serde_json::Value) {
    let dir = scratch(name);
    let file = dir.join("session.mcap");
    let n = episodes.to_string();
    let _turn = take_turns();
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
    for cue in [1, 0] {
        assert!(episodes.iter().any(|e| e["cue"] == cue));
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
    assert_eq!(digests(&a).len(), 7, "seven topics published: {a}");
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

fn bad_config(tag: &str, body: &str) -> (common::Scratch, PathBuf, String) {
    let name = unique(tag);
    let dir = scratch(&name);
    let path = dir.join("bad.toml");
    std::fs::write(&path, format!("[pipeline]\nname = \"{name}\"\n{body}")).unwrap();
    (dir, path, name)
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
        let (_dir, path, name) = bad_config(tag, body);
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
    let (_dir, file, s) = recorded_run(&name, 6);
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
    assert_eq!(published.len(), 7, "{published:?}");
    for (topic, count) in &published {
        assert_eq!(recorded(topic), *count, "topic {topic}");
    }
    let episodes = inspection["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 6);
    assert!(leftovers(&name).is_empty());
}

#[test]
fn a_replayed_session_as_source_gives_the_same_events_actions_and_motor_commands() {
    let name = unique("orig");
    let (_dir, file, original) = recorded_run(&name, 4);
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
    assert!(leftovers(&name).is_empty());
}

#[test]
fn events_of_a_recording_match_the_in_process_view_of_the_same_run() {
    let name = unique("events");
    let (_dir, file, _) = recorded_run(&name, 6);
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
    assert_eq!(
        recording_losses(&file),
        0,
        "the recorder dropped messages: the recording is not the run"
    );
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
    // Exactly equal: the in-process run is the live pipeline's stages, down to the f32 wheel
    // speeds the `motor` message carries (the old in-process session stepped the world with
    // the executor's f64 speeds and drifted by ~1e-8).
    assert_eq!(flat(&recorded), flat(&in_process));
    assert_eq!(
        recorded["events_per_episode"],
        in_process["events_per_episode"]
    );
    assert_eq!(recorded["episodes"], in_process["episodes"]);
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
    // The loader's fixture plugins are a workspace of their own: a build of this workspace
    // leaves none where a user's `engram plugins` looks (its own directory, `deps`).
    for dir in [deps.clone(), deps.parent().unwrap().to_path_buf()] {
        let out = engram()
            .args(["plugins", "--plugin-path", dir.to_str().unwrap()])
            .output()
            .unwrap();
        let all = String::from_utf8_lossy(&out.stdout).to_string()
            + &String::from_utf8_lossy(&out.stderr);
        assert!(
            !all.contains("test_plugin") && !all.contains("test fixture"),
            "{all}"
        );
    }
    // A file that is not a plugin gives a clear error naming it.
    let out = engram()
        .args(["plugins", "/etc/hostname"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/etc/hostname"));
}

/// The in-process config of `configs/sim-tmaze.toml`: its `[sim]`, `[aravq]` and `[executor]`
/// sections and the pipeline seed, read from the same file the live run reads.
fn in_process_config(episodes: u32) -> engram_train::in_process::InProcessConfig {
    let text = std::fs::read_to_string(config()).unwrap();
    let table: toml::Table = text.parse().unwrap();
    let section = |key: &str| table.get(key).cloned().unwrap();
    // As `engram run` resolves it: the weights by the simulator's sensor names.
    let mut aravq: engram_aravq::AravqConfig = section("aravq").try_into().unwrap();
    aravq.apply_weights(&engram_sim::SENSOR_NAMES).unwrap();
    engram_train::in_process::InProcessConfig {
        task: engram_task::builtin("tmaze").unwrap(),
        sim: section("sim").try_into().unwrap(),
        aravq,
        models: None,
        executor: section("executor").try_into().unwrap(),
        seed: table["pipeline"]["seed"].as_integer().unwrap() as u64,
        episodes,
    }
}

/// The live lockstep run `live` and the in-process run `local` are the same session: per
/// episode the same lamp, outcome, reward and frames; per node and topic the same message count
/// and digest.
fn assert_same_session(
    live: &serde_json::Value,
    local: &engram_train::in_process::InProcessRun,
    policy_node: &str,
) {
    let live_episodes: Vec<(u64, u64, String, f64, u64)> = live["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["episode"].as_u64().unwrap(),
                e["cue"].as_u64().unwrap(),
                e["outcome"].as_str().unwrap().to_string(),
                e["reward"].as_f64().unwrap(),
                e["frames"].as_u64().unwrap(),
            )
        })
        .collect();
    let local_episodes: Vec<(u64, u64, String, f64, u64)> = local
        .episodes
        .iter()
        .map(|e| {
            (
                e.index as u64,
                e.cue as u64,
                e.outcome.name().to_string(),
                e.reward as f64,
                e.frames as u64,
            )
        })
        .collect();
    assert_eq!(live_episodes, local_episodes);
    for (node, topic) in [
        ("sim", "episode"),
        ("sim", "odometry"),
        ("sim", "sensors"),
        ("aravq", "events"),
        (policy_node, "actions"),
        ("executor", "motor"),
    ] {
        let local_report = local
            .reports
            .iter()
            .find(|r| r.node == node)
            .unwrap_or_else(|| panic!("no in-process report of {node}"));
        let mine = local_report
            .published
            .iter()
            .find(|t| t.topic == topic)
            .map(|t| (t.count, t.digest));
        let theirs = published(live, node, topic);
        assert!(
            theirs.is_some(),
            "{node} published nothing on {topic}: {live}"
        );
        assert_eq!(theirs, mine, "{node} on {topic}");
    }
}

#[test]
fn the_in_process_runner_gives_the_live_lockstep_session_with_the_random_explorer() {
    let episodes = 60;
    let name = unique("inproc-explore");
    let turn = take_turns();
    let live = run_json(
        &name,
        &[
            "--episodes",
            &episodes.to_string(),
            "--set",
            "explore.mode=random",
        ],
    );
    drop(turn);
    let seed = in_process_config(episodes).seed;
    let mut explorer = engram_policy::Explorer::new(
        engram_policy::ExploreConfig {
            mode: engram_policy::ExploreMode::Random,
        },
        seed,
        engram_task::corridor::behavior_set(),
        engram_task::builtin("tmaze").unwrap().explore_plan(),
    );
    let local =
        engram_train::in_process::run(&in_process_config(episodes), &mut explorer, &mut |_| {})
            .unwrap();
    assert_eq!(local.episodes.len(), episodes as usize);
    assert!(
        local
            .episodes
            .iter()
            .any(|e| e.outcome == engram_bus::Outcome::Correct)
            && local
                .episodes
                .iter()
                .any(|e| e.outcome == engram_bus::Outcome::Wrong),
        "random turns reach both goals"
    );
    assert_same_session(&live, &local, "explore");
    assert!(leftovers(&name).is_empty());
}

#[test]
fn the_in_process_runner_gives_the_live_lockstep_session_with_an_rl_lstm_learner_online() {
    // cargo builds the learner's cdylib next to this test binary (`target/<profile>/deps`).
    let deps = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let episodes = 60;
    let name = unique("inproc-learner");
    // Untrained and seeded, learning online from every episode: each episode's actions depend
    // on every earlier episode's rewards, masks and actions, so any difference compounds.
    let turn = take_turns();
    let live = run_json(
        &name,
        &[
            "--episodes",
            &episodes.to_string(),
            "--set",
            "policy.kind=learner",
            "--set",
            &format!("learner.plugin_path=[{:?}]", deps.to_str().unwrap()),
            "--set",
            "learner.online=true",
            // The learner's input has `learner.categories` (8) categories: ARAVQ must not
            // allocate more (the policy node fails on a category out of range).
            "--set",
            "aravq.max_models=8",
        ],
    );
    drop(turn);
    let mut setup = in_process_config(episodes);
    setup.aravq.max_models = 8;
    // The learner as the live policy node creates it (`src/node.rs`): the default categories,
    // the sensor length, the pipeline seed, the learner's default config.
    let learner_config = engram_policy::LearnerConfig {
        online: true,
        ..Default::default()
    };
    let plugin = engram_plugin::resolve(&learner_config.name, &[deps]).unwrap();
    let spec = engram_plugin::LearnerSpec {
        n_actions: engram_task::corridor::N_BEHAVIORS,
        n_categories: learner_config.categories,
        vector_len: engram_sim::SENSOR_LEN,
        seed: setup.seed,
    };
    let learner = plugin.create(&spec, &learner_config.config).unwrap();
    let mut policy = engram_policy::LearnerPolicy::new(learner, &learner_config);
    let local = engram_train::in_process::run(&setup, &mut policy, &mut |_| {}).unwrap();
    assert_eq!(local.episodes.len(), episodes as usize);
    assert_same_session(&live, &local, "policy");
    let note = |report: &engram_bus::NodeReport, key: &str| {
        report
            .notes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
    };
    let local_policy = local.reports.iter().find(|r| r.node == "policy").unwrap();
    let live_policy: engram_bus::NodeReport = serde_json::from_value(
        live["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == "policy")
            .unwrap()
            .clone(),
    )
    .unwrap();
    for key in ["decisions", "updates"] {
        assert!(note(local_policy, key).is_some(), "{key}");
        assert_eq!(note(local_policy, key), note(&live_policy, key), "{key}");
    }
    assert!(leftovers(&name).is_empty());
}

#[test]
fn the_action_a_live_policy_chose_at_an_event_is_the_best_under_the_executors_mask_there() {
    let name = unique("mask");
    let (_dir, file, _) = recorded_run(&name, 12);
    let (messages, _, _) = engram_replay::read_messages(&file).unwrap();
    let motor: std::collections::HashMap<u64, engram_bus::MotorCommand> = messages
        .iter()
        .filter_map(|m| match m {
            engram_bus::schema::Message::Motor(c) => Some((c.seq, *c)),
            _ => None,
        })
        .collect();
    let (mut events, mut turns) = (0, 0);
    for m in &messages {
        let engram_bus::schema::Message::Actions(a) = m else {
            continue;
        };
        // A loaded recorder can drop messages (see `TAKE_TURNS`): check the pairs it kept.
        let Some(mask) = motor.get(&a.seq).map(|m| m.feasible_mask) else {
            continue;
        };
        let values = &a.values[..a.n_actions as usize];
        // The explorer picks the best feasible action under the mask it was given: the same
        // action under the executor's mask of that seq means it was given that mask.
        assert!(
            mask & (1 << a.action) != 0,
            "seq {}: {a:?} under {mask:03b}",
            a.seq
        );
        assert_eq!(
            a.action,
            engram_policy::best_feasible(values, mask),
            "seq {}: {a:?} under {mask:03b}",
            a.seq
        );
        events += 1;
        turns += (a.action != 0) as u32;
    }
    // Nearly every episode turns at the junction's event (the mask's change is where a stale
    // one failed); one whose junction makes no event turns by the stall fallback instead.
    assert!(
        events > 12 * 3 && turns >= 10,
        "{events} events, {turns} turns"
    );
    assert!(leftovers(&name).is_empty());
}
