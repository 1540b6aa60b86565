//! The hardware path end to end without a robot: `engram robot-emulator` on a pty (and TCP),
//! `engram run configs/hardware-serial.toml`, and a person — this test — who watches the robot
//! (the emulator's goal lines) and ends each episode with `engram reward … --end-episode`.
//! Then the faults: the robot unplugged mid-run, line noise and damaged frames.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::{engram, inspect, note, scratch, signal, unique, wait_exit, wait_for};
use engram_serial::emulator::GoalReached;

/// The emulator here runs 20× faster than real time (`--speed 20`) but announces its
/// robot-time rate: the host passes frames faster than announced (it still counts them).
const FAST_EMULATOR: [&str; 2] = ["--set", "source.fast_frames=pass"];

fn hardware_config(kind: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/hardware-{kind}.toml"))
}

/// What the emulator said: goal lines, and its report at the end.
#[derive(Default)]
struct Seen {
    /// `hostile cycle=N` lines (`--hostile`).
    hostile_cycles: u64,
    goals: Vec<String>,
    rewards_given: Vec<String>,
    report: Option<serde_json::Value>,
}

/// The robot emulator, with a person watching it: each goal line is answered with
/// `engram reward` (the simulator's reward for it; 0 for a timeout) on `pipeline`.
struct Robot {
    child: Child,
    seen: Arc<Mutex<Seen>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Robot {
    fn start(serve: &[&str], extra: &[&str], pipeline: &str) -> Robot {
        Self::start_watched(serve, extra, Some(pipeline))
    }

    /// `pipeline: None`: nobody watches (nobody gives rewards).
    fn start_watched(serve: &[&str], extra: &[&str], pipeline: Option<&str>) -> Robot {
        // 20× real time unless the test says otherwise.
        let speed: &[&str] = if extra.contains(&"--speed") {
            &[]
        } else {
            &["--speed", "20"]
        };
        let mut child = engram()
            .arg("robot-emulator")
            .args(serve)
            .args(speed)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let s = seen.clone();
        let pipeline = pipeline.map(str::to_string);
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if let Some(json) = line.strip_prefix("report ") {
                    s.lock().unwrap().report = serde_json::from_str(json).ok();
                } else if let Some(n) = line.strip_prefix("hostile cycle=") {
                    s.lock().unwrap().hostile_cycles = n.trim().parse().unwrap_or(0);
                } else if let (Some(goal), Some(pipeline)) =
                    (GoalReached::parse_line(&line), pipeline.as_deref())
                {
                    let outcome = goal.outcome_name().to_string();
                    let reward = if outcome == "timeout" {
                        "0".to_string()
                    } else {
                        goal.reward.to_string()
                    };
                    s.lock().unwrap().goals.push(outcome.clone());
                    let out = engram()
                        .args(["reward", &reward, "--end-episode", "--outcome", &outcome])
                        .args(["--pipeline", pipeline])
                        .output()
                        .unwrap();
                    let said = String::from_utf8_lossy(&out.stdout).trim().to_string();
                    s.lock()
                        .unwrap()
                        .rewards_given
                        .push(if out.status.success() {
                            said
                        } else {
                            format!("FAILED: {}", String::from_utf8_lossy(&out.stderr))
                        });
                }
            }
        });
        Robot {
            child,
            seen,
            reader: Some(reader),
        }
    }

    /// Stops the emulator (Ctrl-C) and returns what it said.
    fn hostile_cycles(&self) -> u64 {
        self.seen.lock().unwrap().hostile_cycles
    }

    fn stop(mut self) -> Seen {
        signal(self.child.id() as i32, libc::SIGINT);
        wait_exit(&mut self.child, Duration::from_secs(10));
        self.reader.take().unwrap().join().unwrap();
        std::mem::take(&mut *self.seen.lock().unwrap())
    }
}

impl Drop for Robot {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn run_json(config: &Path, pipeline: &str, extra: &[&str]) -> (i32, serde_json::Value, String) {
    let out = engram()
        .arg("run")
        .arg(config)
        .args(FAST_EMULATOR)
        .args(["--set", &format!("pipeline.name={pipeline}"), "--json"])
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let summary = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("run --json: {e}\nstderr: {stderr}"));
    (out.status.code().unwrap_or(-1), summary, stderr)
}

fn wait_for_link(path: &Path) {
    wait_for(Duration::from_secs(10), "the emulator's pty", || {
        path.exists()
    });
}

#[test]
fn the_paper_pipeline_runs_on_the_emulator_over_a_pty_and_a_person_ends_its_episodes() {
    let dir = scratch("hw-pty");
    let pipeline = unique("hw-pty");
    let pty = dir.join("robot");
    let robot = Robot::start(&["--pty", pty.to_str().unwrap()], &[], &pipeline);
    wait_for_link(&pty);
    let file = dir.join("session.mcap");
    let (code, summary, stderr) = run_json(
        &hardware_config("serial"),
        &pipeline,
        &[
            "--set",
            &format!("source.port={}", pty.display()),
            "--episodes",
            "20",
            "--record",
            file.to_str().unwrap(),
        ],
    );
    let seen = robot.stop();
    assert_eq!(code, 0, "{stderr}\n{summary}");
    assert!(
        seen.rewards_given
            .iter()
            .all(|r| r.starts_with("ended episode")),
        "{:?}",
        seen.rewards_given
    );
    // The run's episodes are the person's judgements of what the robot did, in order.
    let outcomes: Vec<String> = summary["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["outcome"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(outcomes, seen.goals[..20], "{stderr}");
    assert_eq!(note(&summary, "robot", "episodes"), 20);
    assert_eq!(note(&summary, "robot", "connects"), 1);
    assert!(note(&summary, "aravq", "events") >= 40, "{summary}");
    // The robot drove the exploration policy's behaviors: turns at the junction.
    let report = seen.report.unwrap();
    assert!(report["commands"].as_u64().unwrap() > 100, "{report}");
    assert_eq!(report["episodes_begun"], 19, "{report}");
    assert_eq!(report["decode"]["bad_crc"], 0);

    // The recording: every episode with the person's reward, and the robot's layout.
    let i = inspect(&file);
    let eps = i["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 20, "{i}");
    for (e, o) in eps.iter().zip(&outcomes) {
        assert_eq!(&e["outcome"], o);
        let want = match o.as_str() {
            "correct" => 1.0,
            "wrong" => -0.5,
            _ => 0.0,
        };
        assert_eq!(e["reward"].as_f64().unwrap(), want);
        assert!(e["frames"].as_u64().unwrap() > 20);
    }
    let meta = &i["metadata"]["engram"];
    assert_eq!(
        meta["sensors"],
        "ir_left_front,ir_left_rear,ir_right_front,ir_right_rear,light"
    );
    // A robot's scene: its odometry as /tf; no true pose and no maze (its world is not known).
    let odometry = common::recorded(&i, "odometry");
    assert!(odometry > 100);
    assert_eq!(common::recorded(&i, "tf"), odometry, "{i}");
    assert_eq!(
        common::recorded(&i, "scene/robot"),
        common::recorded(&i, "sensors")
    );
    assert_eq!(common::recorded(&i, "true_pose"), 0);
    assert_eq!(common::recorded(&i, "scene/maze"), 0);
    assert!(common::leftovers(&pipeline).is_empty());
    assert!(!pty.exists(), "the emulator removed its link");

    // The hardware session trains like a simulated one.
    let out = engram()
        .arg("train")
        .arg(&file)
        .arg("--plugin-path")
        .arg(std::env::current_exe().unwrap().parent().unwrap())
        .args([
            "--learner",
            "rl-lstm",
            "--iterations",
            "2000",
            "--json",
            "--out",
        ])
        .arg(dir.join("train"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trained: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        trained["dataset"]["episodes"].as_u64().unwrap() >= 15,
        "episodes usable for training: {trained}"
    );
    assert_eq!(trained["iterations"], 2000);
    assert!(dir.join("train/policy.bundle").exists());
}

#[test]
fn a_robot_with_eight_ir_sensors_runs_the_same_pipeline_and_records_nine_values() {
    let dir = scratch("hw-ir8");
    let pipeline = unique("hw-ir8");
    let pty = dir.join("robot");
    let robot = Robot::start(
        &["--pty", pty.to_str().unwrap()],
        &["--ir-sensors", "8"],
        &pipeline,
    );
    wait_for_link(&pty);
    let file = dir.join("session.mcap");
    let (code, summary, stderr) = run_json(
        &hardware_config("serial"),
        &pipeline,
        &[
            "--set",
            &format!("source.port={}", pty.display()),
            "--episodes",
            "2",
            "--record",
            file.to_str().unwrap(),
        ],
    );
    robot.stop();
    assert_eq!(code, 0, "{stderr}\n{summary}");
    let i = inspect(&file);
    assert_eq!(i["episodes"].as_array().unwrap().len(), 2, "{i}");
    let vectors = i["model_vectors"]["vectors"].as_object().unwrap();
    assert!(!vectors.is_empty());
    for v in vectors.values() {
        assert_eq!(v.as_array().unwrap().len(), 9, "ARAVQ ran on 9 values");
    }
    let meta = &i["metadata"]["engram"];
    assert!(
        meta["sensors"]
            .as_str()
            .unwrap()
            .ends_with("ir_front,ir_rear,light"),
        "the light last: {meta}"
    );
    assert!(meta["config"].as_str().unwrap().contains("ir_front_left"));

    // Replayed, the session keeps its layout: ARAVQ takes every one of its 9-value frames.
    let replay = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/replay-tmaze.toml");
    let (code, summary, stderr) = run_json(
        &replay,
        &unique("hw-ir8-replay"),
        &["--set", &format!("replay.file={}", file.display())],
    );
    assert_eq!(code, 0, "{stderr}");
    let aravq = summary["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node"] == "aravq")
        .unwrap();
    assert_eq!(aravq["rejected"], 0, "{aravq}");
    assert!(note(&summary, "aravq", "events") > 0);
}

#[test]
fn the_robot_unplugged_mid_run_is_reported_and_reconnected_with_backoff() {
    let dir = scratch("hw-unplug");
    let pipeline = unique("hw-unplug");
    let pty = dir.join("robot");
    // Nobody ends an episode before the unplugging; the second robot's watcher ends them.
    let mut first = Robot::start_watched(&["--pty", pty.to_str().unwrap()], &[], None);
    wait_for_link(&pty);
    let file = dir.join("session.mcap");
    let mut run = engram()
        .arg("run")
        .arg(hardware_config("serial"))
        .args(FAST_EMULATOR)
        .args(["--set", &format!("pipeline.name={pipeline}")])
        .args(["--set", &format!("source.port={}", pty.display())])
        .args(["--episodes", "2", "--json", "--record"])
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    common::wait_for_recorded_frames(&file);
    // Unplugged, as udev does it: the link goes, then the device. A link left dangling would
    // name the next test's emulator once it gets the freed `/dev/pts/N` (CI, 2026-12-24: this
    // pipeline connected to that robot and counted 2 disconnects).
    std::fs::remove_file(&pty).unwrap();
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let second = Robot::start(&["--pty", pty.to_str().unwrap()], &[], &pipeline);
    let status = wait_exit(&mut run, Duration::from_secs(120));
    let (stdout, stderr) = common::output_of(&mut run);
    second.stop();
    assert!(status.success(), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(stderr.contains("link lost"), "{stderr}");
    assert!(
        stderr.contains("next attempt in"),
        "reconnect attempts: {stderr}"
    );
    assert_eq!(note(&summary, "robot", "disconnects"), 1);
    assert_eq!(note(&summary, "robot", "connects"), 2);
    assert!(note(&summary, "robot", "failed_attempts") >= 1);
    assert_eq!(summary["episodes"].as_array().unwrap().len(), 2);
}

#[test]
fn line_noise_damaged_frames_other_versions_and_a_changed_sensor_count_are_counted_in_the_report() {
    let dir = scratch("hw-faults");
    let pipeline = unique("hw-faults");
    let pty = dir.join("robot");
    let robot = Robot::start(
        &["--pty", pty.to_str().unwrap()],
        &["--faults-every", "25"],
        &pipeline,
    );
    wait_for_link(&pty);
    let (code, summary, stderr) = run_json(
        &hardware_config("serial"),
        &pipeline,
        &[
            "--set",
            &format!("source.port={}", pty.display()),
            "--episodes",
            "1",
        ],
    );
    robot.stop();
    assert_eq!(code, 0, "{stderr}");
    let bursts = note(&summary, "robot", "frames") / 25;
    assert!(bursts >= 2, "{summary}");
    for key in ["bad_crc", "short", "wrong_version", "layout_mismatch"] {
        assert!(
            note(&summary, "robot", key) >= bursts - 1,
            "{key}: {summary}"
        );
    }
    assert!(note(&summary, "robot", "garbage_bytes") > 0);
    assert_eq!(summary["episodes"].as_array().unwrap().len(), 1);
}

/// Resident memory of the `engram node robot` child of the launcher `run`, kB.
fn robot_node_rss_kb(run: u32) -> Option<u64> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // Field 4, after the `(comm)` that may hold spaces.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok());
        if ppid != Some(run) {
            continue;
        }
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        if args.len() > 2 && args[1] == b"node" && args[2] == b"robot" {
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
            return status
                .lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.split_whitespace().next()?.parse().ok());
        }
    }
    None
}

/// A hostile robot (`robot-emulator --hostile`, at real time: it announces 5 Hz) on `serve`,
/// the pipeline of `config` with `link` (where the robot is) recording, for 3 hostile cycles:
/// each has frames of NaN, +inf, −inf and out-of-range values, a burst of 2,000 frames back to
/// back, and 5 periods of silence. Then a person ends the episode.
fn hostile_robot_holds(kind: &str, serve: &[&str], link: &str) {
    let dir = scratch(&format!("hw-hostile-{kind}"));
    let pipeline = unique(&format!("hw-hostile-{kind}"));
    const CYCLES: u64 = 3;
    let robot = Robot::start_watched(
        serve,
        &["--hostile", "--hostile-cycles", "3", "--speed", "1"],
        None,
    );
    if kind == "serial" {
        wait_for_link(Path::new(serve[1]));
    } else {
        wait_for(Duration::from_secs(10), "the emulator listens", || {
            std::net::TcpStream::connect(serve[1]).is_ok()
        });
    }
    let file = dir.join("session.mcap");
    let mut run = engram()
        .arg("run")
        .arg(hardware_config(kind))
        .args(["--set", &format!("pipeline.name={pipeline}")])
        .args(["--set", link])
        .args(["--episodes", "1", "--json", "--record"])
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(Duration::from_secs(30), "the first hostile cycle", || {
        robot.hostile_cycles() >= 1
    });
    let rss_first = robot_node_rss_kb(run.id()).expect("the robot node runs");
    wait_for(Duration::from_secs(40), "three hostile cycles", || {
        robot.hostile_cycles() >= CYCLES
    });
    let rss_last = robot_node_rss_kb(run.id()).expect("the robot node still runs");
    // Then only plain frames: a person ends the episode.
    let out = engram()
        .args(["reward", "0", "--end-episode", "--outcome", "aborted"])
        .args(["--pipeline", &pipeline])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let status = wait_exit(&mut run, Duration::from_secs(30));
    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let seen = robot.stop();
    assert!(status.success(), "the run kept going to its end: {stderr}");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let report = seen.report.expect("the emulator's report");
    let sent = &report["hostile"];
    let count = |k: &str| sent[k].as_u64().unwrap();
    assert_eq!(count("cycles"), CYCLES, "{sent}");
    let note_or_0 = |key: &str| {
        summary["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == "robot")
            .and_then(|n| {
                n["notes"]
                    .as_array()?
                    .iter()
                    .find(|kv| kv[0] == key)
                    .and_then(|kv| kv[1].as_str()?.parse::<u64>().ok())
            })
            .unwrap_or(0)
    };

    // Values: every bad value of every channel counted by kind and held, exactly as sent (the
    // emulator's cycles count from the pipeline's connect: all of them reached it).
    let layout = [
        "ir_left_front",
        "ir_left_rear",
        "ir_right_front",
        "ir_right_rear",
        "light",
    ];
    for name in layout {
        for (kind, frames) in [
            ("nan", "nan_frames"),
            ("pos_inf", "pos_inf_frames"),
            ("neg_inf", "neg_inf_frames"),
            ("out_of_range", "out_of_range_frames"),
        ] {
            assert_eq!(count(frames), CYCLES, "{sent}");
            assert_eq!(
                note_or_0(&format!("faults.{name}.{kind}")),
                count(frames),
                "{name} {kind}: {summary}"
            );
        }
    }
    assert_eq!(note(&summary, "robot", "held_frames"), 4 * CYCLES);
    assert_eq!(note(&summary, "robot", "held_values"), 4 * 5 * CYCLES);

    // Rate: each burst but the few frames the bucket holds is dropped; every frame that came
    // was published or dropped; each silence is one gap.
    let dropped = note(&summary, "robot", "dropped_fast");
    assert_eq!(note(&summary, "robot", "fast_frames"), dropped);
    let bursts = count("burst_frames");
    assert!(
        dropped <= bursts && dropped + 5 * CYCLES >= bursts,
        "dropped {dropped} of {bursts} burst frames: {summary}"
    );
    let published = summary["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node"] == "robot")
        .and_then(|n| {
            n["published"]
                .as_array()?
                .iter()
                .find(|t| t["topic"] == "sensors")?["count"]
                .as_u64()
        })
        .unwrap();
    // A frame read while the last end came is the run's, not an episode's (CI rehearsal
    // 2026-12-24: frames = published + dropped + 1 when the end came during that read).
    let after_end = note(&summary, "robot", "after_end");
    assert!(after_end <= 1, "{summary}");
    assert_eq!(
        note(&summary, "robot", "frames"),
        published + dropped + after_end
    );
    assert_eq!(count("silences"), CYCLES, "{sent}");
    assert_eq!(note(&summary, "robot", "gaps"), CYCLES, "{summary}");
    let longest = note(&summary, "robot", "longest_gap_ms");
    assert!((1000..2000).contains(&longest), "{longest} ms");
    assert_eq!(
        note(&summary, "robot", "disconnects"),
        0,
        "the silence is no link loss"
    );
    assert_eq!(
        stderr.matches("faster than its announced").count(),
        1,
        "warned once: {stderr}"
    );

    // Nothing non-finite reached ARAVQ, the events, the policy or the file.
    assert_eq!(
        summary["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == "aravq")
            .unwrap()["rejected"],
        0,
        "{summary}"
    );
    let policy_inputs: Vec<u64> = summary["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|n| {
            n["notes"]
                .as_array()?
                .iter()
                .find(|kv| kv[0] == "non_finite_inputs")
                .and_then(|kv| kv[1].as_str()?.parse().ok())
        })
        .collect();
    assert_eq!(policy_inputs, [0], "{summary}");
    let i = inspect(&file);
    let f = &i["sensor_faults"];
    assert_eq!(f["non_finite_in_file"], serde_json::json!({}), "{f}");
    assert_eq!(f["recorded"], true, "{f}");
    assert_eq!(f["held_frames"], 4 * CYCLES, "{f}");
    for ch in 0..5 {
        assert_eq!(f["held"][ch.to_string()]["nan"], CYCLES, "{f}");
        assert_eq!(f["held"][ch.to_string()]["out_of_range"], CYCLES, "{f}");
    }
    assert_eq!(summary["episodes"].as_array().unwrap().len(), 1);

    // Flat memory over the cycles: 2 of them, 4,000 burst frames between the looks.
    assert!(
        rss_last <= rss_first + 2048,
        "the robot node grew from {rss_first} kB to {rss_last} kB"
    );
    eprintln!(
        "hostile {kind}: {bursts} burst frames at up to {:.0} frames/s ({}× the announced 5 Hz), \
         {dropped} dropped; RSS {rss_first} → {rss_last} kB",
        sent["burst_rate_hz"].as_f64().unwrap(),
        (sent["burst_rate_hz"].as_f64().unwrap() / 5.0) as u64
    );
    if kind == "tcp" {
        assert!(
            sent["burst_rate_hz"].as_f64().unwrap() >= 4000.0 * 5.0,
            "the burst reached 4,000× the announced rate: {sent}"
        );
    }
}

#[test]
fn a_hostile_robot_over_tcp_is_counted_exactly_and_the_run_keeps_going() {
    let addr = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().to_string()
    };
    hostile_robot_holds("tcp", &["--tcp", &addr], &format!("source.address={addr}"));
}

#[test]
fn a_hostile_robot_over_a_pty_is_counted_exactly_and_the_run_keeps_going() {
    let dir = scratch("hw-hostile-pty");
    let pty = dir.join("robot");
    let path = pty.to_str().unwrap().to_string();
    hostile_robot_holds("serial", &["--pty", &path], &format!("source.port={path}"));
}

#[test]
fn the_tcp_variant_runs_on_the_emulator_over_tcp() {
    let pipeline = unique("hw-tcp");
    let addr = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().to_string()
    };
    let robot = Robot::start(&["--tcp", &addr], &[], &pipeline);
    wait_for(Duration::from_secs(10), "the emulator listens", || {
        std::net::TcpStream::connect(&addr).is_ok()
    });
    let (code, summary, stderr) = run_json(
        &hardware_config("tcp"),
        &pipeline,
        &[
            "--set",
            &format!("source.address={addr}"),
            "--episodes",
            "1",
        ],
    );
    robot.stop();
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(summary["episodes"].as_array().unwrap().len(), 1);
}

#[test]
fn no_robot_at_the_port_is_a_clear_error_before_any_node_starts() {
    let pipeline = unique("hw-none");
    let out = engram()
        .arg("run")
        .arg(hardware_config("serial"))
        .args(FAST_EMULATOR)
        .args(["--set", &format!("pipeline.name={pipeline}")])
        .args(["--set", "source.port=/nonexistent/ttyACM7"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/ttyACM7"), "{err}");
    assert!(common::leftovers(&pipeline).is_empty());
}

#[test]
fn a_reward_without_a_running_pipeline_says_so() {
    let out = engram()
        .args([
            "reward",
            "1",
            "--pipeline",
            &unique("nobody"),
            "--timeout-ms",
            "300",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is it running"), "{err}");
    let out = engram()
        .args(["reward", "1", "--end-episode", "--outcome", "great"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown outcome `great`"));
}

#[test]
fn a_person_at_the_terminal_of_engram_run_ends_an_episode_with_a_key() {
    use std::io::Write;
    use std::os::fd::{FromRawFd, OwnedFd};
    let dir = scratch("hw-keys");
    let pipeline = unique("hw-keys");
    let pty = dir.join("robot");
    let robot = Robot::start_watched(&["--pty", pty.to_str().unwrap()], &[], None);
    wait_for_link(&pty);
    // `engram run`'s standard input is a terminal: the person's.
    let (mut m, mut s) = (-1, -1);
    // SAFETY: openpty fills two fds; the rest may be null.
    let rc = unsafe {
        libc::openpty(
            &mut m,
            &mut s,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(rc, 0);
    // SAFETY: both fds are fresh from openpty and owned here only.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
    let mut run = engram()
        .arg("run")
        .arg(hardware_config("serial"))
        .args(FAST_EMULATOR)
        .args(["--set", &format!("pipeline.name={pipeline}")])
        .args(["--set", &format!("source.port={}", pty.display())])
        .args(["--episodes", "1"])
        .stdin(Stdio::from(slave))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Frames flow for a while (an episode of the emulator at 20× takes longer), then: `+`,
    // again every half second until the run ends (a key before the first frame means nothing).
    std::thread::sleep(Duration::from_millis(2000));
    let mut keyboard = std::fs::File::from(master);
    keyboard.write_all(b"x").unwrap();
    let t = std::time::Instant::now();
    while run.try_wait().unwrap().is_none() {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the key ended nothing"
        );
        keyboard.write_all(b"+").unwrap();
        std::thread::sleep(Duration::from_millis(500));
    }
    let status = wait_exit(&mut run, Duration::from_secs(1));
    let (stdout, stderr) = common::output_of(&mut run);
    robot.stop();
    assert!(status.success(), "{stderr}");
    assert!(stderr.contains("keys: + correct"), "{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("episode"))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        line.contains("correct") && line.contains("reward +1.00"),
        "{line}"
    );
    let frames: u64 = line.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(frames > 10, "{line}");
    // The person's ports were the launcher's last: they left no shared memory either.
    assert!(common::leftovers(&pipeline).is_empty());
}

#[test]
fn a_robot_that_hangs_is_declared_lost_after_its_silence_and_taken_back_when_it_answers() {
    let dir = scratch("hw-hang");
    let pipeline = unique("hw-hang");
    let pty = dir.join("robot");
    // Nobody watches: the episode ends only when this test says so, after the hang.
    let robot = Robot::start_watched(&["--pty", pty.to_str().unwrap()], &[], None);
    wait_for_link(&pty);
    let file = dir.join("session.mcap");
    let mut run = engram()
        .arg("run")
        .arg(hardware_config("serial"))
        .args(FAST_EMULATOR)
        .args(["--set", &format!("pipeline.name={pipeline}")])
        .args(["--set", &format!("source.port={}", pty.display())])
        .args(["--set", "source.silence_timeout_ms=500"])
        .args(["--set", "source.hello_timeout_ms=500"])
        .args(["--episodes", "1", "--json", "--record"])
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    common::wait_for_recorded_frames(&file);
    // The robot's firmware hangs for 2 s: no byte, no answer to a connect.
    signal(robot.child.id() as i32, libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(2));
    signal(robot.child.id() as i32, libc::SIGCONT);
    // Taken back: frames flow again, and the person ends the episode.
    let out = engram()
        .args(["reward", "1", "--end-episode", "--pipeline", &pipeline])
        .args(["--timeout-ms", "20000"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let status = wait_exit(&mut run, Duration::from_secs(60));
    let (stdout, stderr) = common::output_of(&mut run);
    robot.stop();
    assert!(status.success(), "{stderr}");
    assert!(
        stderr.contains("no byte from the robot for 500 ms"),
        "{stderr}"
    );
    assert!(stderr.contains("no hello from the robot"), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(note(&summary, "robot", "disconnects"), 1, "{summary}");
    assert!(note(&summary, "robot", "connects") >= 2);
    assert_eq!(summary["episodes"].as_array().unwrap().len(), 1);
}

#[test]
fn a_second_pipeline_on_a_robot_in_use_is_refused_naming_the_port() {
    let dir = scratch("hw-two");
    let first = unique("hw-two-a");
    let pty = dir.join("robot");
    let robot = Robot::start_watched(&["--pty", pty.to_str().unwrap()], &[], None);
    wait_for_link(&pty);
    let file = dir.join("session.mcap");
    let mut run = engram()
        .arg("run")
        .arg(hardware_config("serial"))
        .args(FAST_EMULATOR)
        .args(["--set", &format!("pipeline.name={first}")])
        .args(["--set", &format!("source.port={}", pty.display())])
        .args(["--episodes", "1", "--record"])
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    common::wait_for_recorded_frames(&file);
    let second = unique("hw-two-b");
    let out = engram()
        .arg("run")
        .arg(hardware_config("serial"))
        .args(FAST_EMULATOR)
        .args(["--set", &format!("pipeline.name={second}")])
        .args(["--set", &format!("source.port={}", pty.display())])
        .output()
        .unwrap();
    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(20));
    robot.stop();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(pty.to_str().unwrap()), "{err}");
    assert!(common::leftovers(&second).is_empty());
}

#[test]
fn a_node_started_by_hand_without_the_robots_layout_says_how_to_get_it() {
    let dir = scratch("hw-bynode");
    let pipeline = unique("hw-bynode");
    let text = std::fs::read_to_string(hardware_config("serial"))
        .unwrap()
        .replace("name = \"tmaze\"", &format!("name = \"{pipeline}\""));
    let config = dir.join("pipeline.toml");
    std::fs::write(&config, text).unwrap();
    let out = engram()
        .args(["node", "aravq", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("sensor layout is unknown") && err.contains("engram run"),
        "{err}"
    );
    assert!(common::leftovers(&pipeline).is_empty());
}

#[test]
fn demo_robot_emulator_runs_the_robot_workflow_end_to_end_and_learns() {
    // The paper's workflow on the robot path: the emulator on a pty, exploration and evaluation
    // over the wire protocol, every episode ended by the scripted person, training with the
    // defaults (fewer iterations: seed 1 reaches the optimum well before 100,000).
    let out = scratch("robot-demo");
    let plugins = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let o = engram()
        .args([
            "demo",
            "--robot-emulator",
            "--seed",
            "1",
            "--iterations",
            "100000",
        ])
        .args(["--eval-episodes", "60", "--out"])
        .arg(&out)
        .arg("--plugin-path")
        .arg(&plugins)
        .output()
        .unwrap();
    let text = common::stdout_and_stderr(&o);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("scripted person"), "{text}");
    // Every episode the person ended, once, with its frames (CI, 2026-12-20: `frames 0`).
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("episode ") && l.contains(" frames "))
        .collect();
    assert!(lines.len() >= 12, "{text}");
    assert!(lines.iter().all(|l| !l.ends_with(" frames 0")), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let e = &report[0]["evaluation"];
    assert_eq!(e["episodes"], 60, "{e}");
    let rate = e["success_rate"].as_f64().unwrap();
    assert!(rate >= 0.9, "the robot learned: {rate} ({e})");
    // The host never knew the lamp: not in the session, not in the evaluation's split.
    let i = inspect(&out.join("exploration.mcap"));
    let episodes = i["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 12, "{i}");
    assert!(episodes.iter().all(|e| e["cue"].is_null()), "{i}");
    assert_eq!(e["by_cue"].as_array().map(Vec::len), Some(0));
    assert!(i["metadata"]["engram"]["config"]
        .as_str()
        .unwrap()
        .contains("kind = \"serial\""));
    // The emulators are gone, and their ptys with them.
    let ptys: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|f| {
            let n = f.file_name().to_string_lossy().into_owned();
            n.starts_with("engram-demo-") && n.ends_with(".pty")
        })
        .collect();
    assert!(ptys.is_empty(), "{ptys:?}");
}

#[test]
fn a_robot_demo_killed_with_sigkill_leaves_no_emulator_no_pty_and_no_nodes() {
    let out = scratch("robot-demo-kill");
    let mut demo = engram()
        .args(["demo", "--robot-emulator", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let marker = format!("engram-demo-{}-", demo.id());
    wait_for(Duration::from_secs(120), "the emulator to start", || {
        !common::pids_with_arg(&marker).is_empty()
    });
    std::thread::sleep(Duration::from_millis(500));
    signal(demo.id() as i32, libc::SIGKILL);
    let _ = demo.wait();
    wait_for(Duration::from_secs(10), "the emulator to stop", || {
        common::pids_with_arg(&marker).is_empty()
    });
    let pipeline = format!("demo{}", demo.id());
    wait_for(Duration::from_secs(10), "the nodes to stop", || {
        common::pids_with_arg(&format!("run-{pipeline}")).is_empty()
    });
    let ptys: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|f| f.file_name().to_string_lossy().starts_with(&marker))
        .collect();
    assert!(ptys.is_empty(), "{ptys:?}");
}

/// Pipeline 1 runs on the emulator; the emulator is killed (pipeline 1 reconnects with
/// backoff) and started again. Pipeline 2 is started `reps` times while the robot is gone and
/// `reps` times once it is back, racing pipeline 1's reconnect, two threads spinning
/// meanwhile: it is refused every time naming the port and pipeline 1, and pipeline 1 gets
/// its robot back and finishes its episode.
fn second_pipeline_refused_while_the_first_reconnects(
    kind: &str,
    serve: &[&str],
    set: &str,
    ready: &dyn Fn(),
    reps: usize,
) {
    let dir = scratch(&format!("hw-race-{kind}"));
    let first = unique(&format!("hw-race-{kind}-a"));
    // 5× real time, not 20×: the episode (~25 s real) must outlast the first chunk under
    // load, or pipeline 1 is done before its robot is killed (CI, 2026-12-20: 1 connect).
    let mut robot = Robot::start_watched(serve, &["--speed", "5"], None);
    ready();
    let file = dir.join("session.mcap");
    let mut run = engram()
        .arg("run")
        .arg(hardware_config(kind))
        .args(["--set", &format!("pipeline.name={first}"), "--set", set])
        .args(["--episodes", "1", "--json", "--record"])
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    common::wait_for_recorded_frames(&file);
    assert!(
        run.try_wait().unwrap().is_none(),
        "pipeline 1 ended its episode before its robot was killed: the test proves nothing"
    );
    // Unplugged as udev does it, link first (see the unplug test).
    if let ["--pty", link, ..] = serve {
        std::fs::remove_file(link).unwrap();
    }
    robot.child.kill().unwrap();
    robot.child.wait().unwrap();
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let load: Vec<_> = (0..2)
        .map(|_| {
            let s = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !s.load(std::sync::atomic::Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let second = unique(&format!("hw-race-{kind}-b"));
    let try_second = |when: &str| {
        let out = engram()
            .arg("run")
            .arg(hardware_config(kind))
            .args(["--set", &format!("pipeline.name={second}"), "--set", set])
            .args(["--episodes", "1"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{when}: {err}");
        assert!(
            err.contains("in use by pid") && err.contains(&format!("pipeline {first}")),
            "{when}: {err}"
        );
        assert!(common::leftovers(&second).is_empty(), "{when}");
    };
    for rep in 0..reps {
        try_second(&format!("robot gone, try {rep}"));
    }
    let robot = Robot::start(serve, &[], &first);
    for rep in 0..reps {
        try_second(&format!("robot back, try {rep}"));
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for l in load {
        l.join().unwrap();
    }
    let status = wait_exit(&mut run, Duration::from_secs(120));
    let (stdout, stderr) = common::output_of(&mut run);
    robot.stop();
    assert!(status.success(), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(note(&summary, "robot", "connects"), 2, "{stderr}");
    assert_eq!(summary["episodes"].as_array().unwrap().len(), 1);
}

#[test]
fn a_second_pipeline_is_refused_while_the_first_reconnects_over_a_pty() {
    let dir = scratch("hw-race-pty-link");
    let pty = dir.join("robot");
    let p = pty.clone();
    second_pipeline_refused_while_the_first_reconnects(
        "serial",
        &["--pty", pty.to_str().unwrap()],
        &format!("source.port={}", pty.display()),
        &move || wait_for_link(&p),
        6,
    );
}

#[test]
fn a_second_pipeline_is_refused_while_the_first_reconnects_over_tcp() {
    let addr = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().to_string()
    };
    let a = addr.clone();
    second_pipeline_refused_while_the_first_reconnects(
        "tcp",
        &["--tcp", &addr],
        &format!("source.address={addr}"),
        &move || {
            wait_for(Duration::from_secs(10), "the emulator listens", || {
                std::net::TcpStream::connect(&a).is_ok()
            })
        },
        6,
    );
}
