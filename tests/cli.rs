//! The command line as an adversarial user meets it: bounded config values, huge files, odd
//! `--set` values, damaged sessions (documented exit codes), Ctrl-C, and commands run outside
//! the checkout.

mod common;

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;
use engram_bus::schema::Message;

fn run_set(name: &str, sets: &[&str]) -> std::process::Output {
    let mut cmd = engram();
    cmd.arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}")])
        .args(["--set", "pipeline.episodes=1"]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    cmd.output().unwrap()
}

#[test]
fn every_unbounded_value_is_refused_with_its_range_naming_the_key() {
    let name = unique("bounds");
    for (set, key) in [
        ("bus.spin_us=1000000000", "bus.spin_us"),
        ("sim.physics_hz=1e9", "sim.physics_hz"),
        ("sim.rate_hz=1e12", "sim.rate_hz"),
        (
            "sim.episode.reward_correct=nan",
            "sim.episode.reward_correct",
        ),
        ("sim.episode.reward_wrong=1e39", "sim.episode.reward_wrong"),
        (
            "sim.episode.timeout_frames=4000000000",
            "sim.episode.timeout_frames",
        ),
        ("pipeline.episodes=4000000000", "pipeline.episodes"),
        (
            "pipeline.peer_timeout_ms=99999999999",
            "pipeline.peer_timeout_ms",
        ),
        ("bus.buffer=1000000", "bus.buffer"),
        ("aravq.buffer_len=100000000", "aravq.buffer_len"),
        ("aravq.epsilon=1e30", "aravq.epsilon"),
        ("executor.stall_frames=0", "executor.stall_frames"),
        ("executor.centering_gain=inf", "executor.centering_gain"),
        ("replay.rate=1e300", "replay.rate"),
        ("learner.categories=0", "learner.categories"),
    ] {
        let started = Instant::now();
        let out = run_set(&name, &[set]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{set}: accepted");
        assert!(err.contains(key), "{set}: key not named: {err}");
        assert!(err.contains("must"), "{set}: no range stated: {err}");
        assert!(started.elapsed() < Duration::from_secs(5), "{set}: slow");
    }
    // In a file, the error names file:line:key as for every other bad value.
    let dir = scratch(&name);
    let path = dir.join("spin.toml");
    std::fs::write(
        &path,
        "[pipeline]\nseed = 2\n\n[bus]\nspin_us = 1000000000\n",
    )
    .unwrap();
    let out = engram().arg("run").arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{}:5: key `bus.spin_us`", path.display())),
        "{err}"
    );
    assert!(leftovers(&name).is_empty());
}

#[test]
fn a_huge_or_endless_config_file_fails_fast_with_a_size_limit() {
    let dir = scratch(&unique("huge"));
    for path in [Path::new("/dev/zero").to_path_buf(), {
        let p = dir.join("huge.toml");
        std::fs::write(&p, "# x\n".repeat(600_000)).unwrap();
        p
    }] {
        let started = Instant::now();
        let out = engram().arg("run").arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(err.contains("larger than 1024 KiB"), "{err}");
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(started.elapsed() < Duration::from_secs(5));
    }
}

#[test]
fn a_set_value_is_one_value_on_one_line() {
    let name = unique("setline");
    let out = run_set(&name, &["sim.rate_hz=5\nsim.physics_hz=1e9"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("line break"), "{err}");
    let out = run_set(&name, &["sim.rate_hz=5, physics_hz = 7"]);
    assert!(!out.status.success());
}

#[test]
fn a_seed_above_the_largest_toml_integer_is_called_out_of_range() {
    let name = unique("seed");
    let out = run_set(&name, &["pipeline.seed=18446744073709551615"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("out of range"), "{err}");
    assert!(err.contains("9223372036854775807"), "{err}");
    assert!(!err.contains("string"), "{err}");
    // The largest one works.
    let out = run_set(&name, &["pipeline.seed=9223372036854775807"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn events_of_a_recorded_session_work_outside_the_checkout() {
    let name = unique("events-cwd");
    let dir = scratch(&name);
    let file = dir.join("s.mcap");
    let out = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--episodes", "3"])
        .args(["--set", "aravq.delta=0.25"])
        .args(["--record", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let out = engram()
        .args(["events", "s.mcap", "--json"])
        .current_dir(&dir) // no configs/ here
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["episodes"].as_array().unwrap().len(), 3);
    // Without a session: the built-in shipped config, no file needed either.
    let out = engram()
        .args(["events", "--episodes", "1", "--json"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success());
}

#[test]
fn ctrl_c_prints_the_summary_of_what_ran_and_exits_130() {
    let name = unique("ctrlc");
    let dir = scratch(&name);
    let file = dir.join("s.mcap");
    let mut run = endless_run(&name, &["--record", file.to_str().unwrap()]);
    wait_up(&name, &["sim", "recorder"]);
    // Frames flow once the recorder writes its first chunk.
    wait_for_a_chunk(&file);
    signal(run.id() as i32, libc::SIGINT);
    let status = wait_exit(&mut run, Duration::from_secs(20));
    let (out, err) = output_of(&mut run);
    assert_eq!(status.code(), Some(130), "{err}");
    let summary = out
        .lines()
        .find(|l| l.contains("episodes:") && l.contains("frames in"))
        .unwrap_or_else(|| panic!("no summary: {out}"));
    let frames: u64 = summary
        .split("timeout; ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(frames > 0, "the frames that ran are counted: {summary}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(leftovers(&name).is_empty());
}

/// A recorded lockstep session of `episodes` episodes.
fn session(name: &str, episodes: u32) -> (common::Scratch, std::path::PathBuf) {
    let dir = scratch(name);
    let file = dir.join("s.mcap");
    let out = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}")])
        .args(["--episodes", &episodes.to_string()])
        .args(["--record", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (dir, file)
}

#[test]
fn inspect_replay_and_recover_exit_3_on_a_damaged_file() {
    let name = unique("damaged");
    let (dir, file) = session(&name, 4);
    let mut bytes = std::fs::read(&file).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x08;
    let bad = dir.join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();

    let code = |args: &[&str]| {
        let out = engram().args(args).output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    let bad_s = bad.to_str().unwrap();
    let (c, text) = code(&["inspect", bad_s]);
    assert_eq!(c, Some(3), "{text}");
    assert!(text.contains("DAMAGED"), "{text}");
    let (c, _) = code(&["replay", bad_s, "--max", "--pipeline", &name]);
    assert_eq!(c, Some(3));
    let fixed = dir.join("fixed.mcap");
    let (c, text) = code(&["recover", bad_s, fixed.to_str().unwrap()]);
    assert_eq!(c, Some(3), "{text}");
    assert!(text.contains("the input is damaged"), "{text}");
    assert!(!text.contains("RecoverSummary"), "no Debug struct: {text}");
    // The whole file: 0 everywhere.
    let good = file.to_str().unwrap();
    assert_eq!(code(&["inspect", good]).0, Some(0));
    assert_eq!(code(&["recover", good, fixed.to_str().unwrap()]).0, Some(0));
    assert_eq!(
        code(&["replay", good, "--max", "--pipeline", &name]).0,
        Some(0)
    );
    assert!(leftovers(&name).is_empty());
}

#[test]
fn a_session_cut_mid_episode_replays_to_its_end_and_ends_the_open_episode() {
    let name = unique("cut");
    let (dir, file) = session(&name, 3);
    let (messages, _, _) = engram_replay::read_messages(&file).unwrap();
    // Cut inside episode 2, right after a frame's sensors (its odometry and motor are lost).
    let start2 = messages.iter().position(|m| m.episode() == 2).unwrap();
    let cut = (start2 + 150..messages.len())
        .find(|&i| matches!(messages[i], Message::Sensors { .. }))
        .unwrap();
    let cut_file = dir.join("cut.mcap");
    let mut w = engram_recorder::SessionWriter::create(&cut_file, Default::default()).unwrap();
    for m in &messages[..=cut] {
        w.write_message(m).unwrap();
    }
    w.finish(None).unwrap();

    let started = Instant::now();
    let out = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--json"])
        .args([
            "--set",
            "source.kind=replay",
            "--set",
            "pipeline.episodes=0",
        ])
        .args([
            "--set",
            &format!("replay.file={:?}", cut_file.to_str().unwrap()),
        ])
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(8),
        "ends, no peer timeout"
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let eps = s["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 3, "{s}");
    assert_eq!(eps[2]["outcome"], "aborted", "{}", eps[2]);
    assert!(err.contains("end as aborted"), "{err}");
    assert!(leftovers(&name).is_empty());
}

#[test]
fn engram_alone_in_an_empty_directory_runs_the_demo_with_its_built_in_learners() {
    // What `cargo install` gives: the binary without the checkout, the plugin files or a
    // plugin path. The learners are linked in and the config is built in.
    let dir = scratch("lone-engram");
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let lone = bin.join("engram");
    std::fs::copy(env!("CARGO_BIN_EXE_engram"), &lone).unwrap();
    let work = dir.join("work");
    std::fs::create_dir_all(&work).unwrap();
    let plugins = std::process::Command::new(&lone)
        .arg("plugins")
        .current_dir(&work)
        .env_remove("ENGRAM_PLUGIN_PATH")
        .output()
        .unwrap();
    let listed = String::from_utf8_lossy(&plugins.stdout);
    assert!(plugins.status.success(), "{listed}");
    for name in ["rl-lstm", "memoryless"] {
        assert!(
            listed
                .lines()
                .any(|l| l.starts_with(name) && l.contains("abi 1")),
            "{listed}"
        );
    }
    assert_eq!(
        listed.lines().filter(|l| l.trim() == "built-in").count(),
        2,
        "{listed}"
    );
    let o = std::process::Command::new(&lone)
        .args(["demo", "--iterations", "60000", "--eval-episodes", "100"])
        .current_dir(&work)
        .env_remove("ENGRAM_PLUGIN_PATH")
        .output()
        .unwrap();
    let text = common::stdout_and_stderr(&o);
    assert!(o.status.success(), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(work.join("out/demo/report.json")).unwrap())
            .unwrap();
    let e = &report[0]["evaluation"];
    assert_eq!(e["episodes"], 100, "{text}");
    assert!(e["success_rate"].as_f64().unwrap() >= 0.95, "{text}");
}

#[test]
fn the_built_in_configs_are_shown_listed_and_taken_by_name_where_no_file_has_it() {
    let list = engram().args(["config", "list"]).output().unwrap();
    let names = String::from_utf8_lossy(&list.stdout).into_owned();
    for n in [
        "sim-tmaze",
        "hardware-serial",
        "hardware-tcp",
        "replay-tmaze",
    ] {
        assert!(names.lines().any(|l| l == n), "{names}");
    }
    let shown = engram()
        .args(["config", "show", "sim-tmaze"])
        .output()
        .unwrap();
    assert!(shown.status.success());
    assert_eq!(
        String::from_utf8_lossy(&shown.stdout),
        std::fs::read_to_string(config()).unwrap(),
        "the built-in is the checkout's configs/sim-tmaze.toml"
    );
    let none = engram().args(["config", "show", "nope"]).output().unwrap();
    assert!(!none.status.success());
    let err = String::from_utf8_lossy(&none.stderr);
    assert!(err.contains("nope") && err.contains("sim-tmaze"), "{err}");

    // Outside the checkout a built-in's name runs it; a file of that name there is a file.
    let dir = scratch("builtin-config");
    let name = unique("builtin-config");
    let run = |cwd: &Path| {
        engram()
            .args(["run", "sim-tmaze", "--episodes", "1", "--json"])
            .args(["--set", &format!("pipeline.name={name}")])
            .current_dir(cwd)
            .output()
            .unwrap()
    };
    let o = run(&dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(dir.join("sim-tmaze"), "[pipeline\nname = 3").unwrap();
    let o = run(&dir);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("sim-tmaze") && err.contains("line"), "{err}");
    assert!(leftovers(&name).is_empty());
}
