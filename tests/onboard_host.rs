//! No computer in the loop, with a host connected (issue 25 item 3): `engram robot-emulator
//! --onboard LIB` drives the robot with the exported policy (the C of `engram export --c`,
//! built as a shared library with the host's `cc`), and `engram run` with
//! `source.robot_drives = true` only records its frames and decisions and ends episodes for a
//! person — this test, who watches the robot's goal lines and runs `engram reward
//! --end-episode`. Then the host is SIGKILLed mid-run: the robot drives on to its goal, and a
//! new host takes it back.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use common::{engram, inspect, note, scratch, signal, stdout_and_stderr, unique, wait_for};
use engram_serial::emulator::GoalReached;

/// The host's config for a self-driving robot on a pty: the emulator runs faster than real
/// time (`--speed`), so its frames come faster than announced (passed, counted).
fn host_args(pty: &Path, pipeline: &str) -> Vec<String> {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hardware-serial.toml");
    [
        config.display().to_string(),
        "--set".into(),
        format!("source.port={}", pty.display()),
        "--set".into(),
        "source.robot_drives=true".into(),
        "--set".into(),
        "source.fast_frames=pass".into(),
        "--set".into(),
        format!("pipeline.name={pipeline}"),
    ]
    .into()
}

/// A trained rl-lstm bundle (two exploration episodes), exported to C and built as a shared
/// library: made once per test process.
fn policy_library() -> &'static PathBuf {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let dir = common::process_scratch("onboard-lib");
        let session = dir.join("exploration.mcap");
        let run = |c: &mut Command| {
            let out = c.output().unwrap();
            assert!(out.status.success(), "{}", stdout_and_stderr(&out));
            out
        };
        run(engram()
            .arg("run")
            .arg(common::config())
            .args(["--episodes", "2", "--json", "--record"])
            .arg(&session)
            .args(["--set", &format!("pipeline.name={}", unique("onboard-x"))]));
        let out = run(engram()
            .env_remove("ENGRAM_PLUGIN_PATH")
            .arg("train")
            .arg(&session)
            .args([
                "--learner",
                "rl-lstm",
                "--iterations",
                "2000",
                "--augment",
                "0",
            ])
            .args(["--json", "--out"])
            .arg(dir.join("train")));
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let bundle = PathBuf::from(j["bundle"].as_str().unwrap());
        let c_dir = dir.join("c");
        run(engram()
            .env_remove("ENGRAM_PLUGIN_PATH")
            .args(["export", "--policy"])
            .arg(&bundle)
            .arg("--c")
            .arg(&c_dir));
        let lib = dir.join("libengram_policy.so");
        run(Command::new("cc")
            .args([
                "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC",
            ])
            .arg(c_dir.join("engram_policy.c"))
            .args(["-lm", "-o"])
            .arg(&lib));
        lib
    })
}

/// What the robot said and what the person did.
#[derive(Default)]
struct Seen {
    /// Goal lines, in order: (robot episode, outcome).
    goals: Vec<(u32, String)>,
    /// When each goal line came.
    goal_times: Vec<Instant>,
    /// `engram reward` answers that ended an episode.
    ended: usize,
    report: Option<serde_json::Value>,
}

/// The emulator driving itself, and a person who ends each episode at its goal line: the
/// reward is retried until a pipeline takes it (a goal reached while no host runs is ended
/// once one is back).
struct Robot {
    child: Child,
    seen: Arc<Mutex<Seen>>,
    stop: Arc<AtomicBool>,
    /// While set, the person waits (a pipeline starting is refused while `engram reward`
    /// has it open).
    hold: Arc<AtomicBool>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Robot {
    fn start(pty: &Path, pipeline: &str, extra: &[&str]) -> Robot {
        let mut child = engram()
            .arg("robot-emulator")
            .arg("--pty")
            .arg(pty)
            .arg("--onboard")
            .arg(policy_library())
            .args(["--speed", "20", "--set", "sim.episode.timeout_frames=300"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let hold = Arc::new(AtomicBool::new(false));
        let (s, halt, held, pipeline) = (
            seen.clone(),
            stop.clone(),
            hold.clone(),
            pipeline.to_string(),
        );
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if let Some(json) = line.strip_prefix("report ") {
                    s.lock().unwrap().report = serde_json::from_str(json).ok();
                    continue;
                }
                let Some(goal) = GoalReached::parse_line(&line) else {
                    continue;
                };
                let outcome = goal.outcome_name().to_string();
                let episode = goal.episode;
                let reward = if outcome == "timeout" {
                    "0".to_string()
                } else {
                    goal.reward.to_string()
                };
                {
                    let mut s = s.lock().unwrap();
                    s.goals.push((episode, outcome.clone()));
                    s.goal_times.push(Instant::now());
                }
                let until = Instant::now() + Duration::from_secs(90);
                while !halt.load(Ordering::SeqCst) && Instant::now() < until {
                    if held.load(Ordering::SeqCst) {
                        std::thread::sleep(Duration::from_millis(50));
                        continue;
                    }
                    let out = engram()
                        .args(["reward", &reward, "--end-episode", "--outcome", &outcome])
                        .args(["--pipeline", &pipeline])
                        .output()
                        .unwrap();
                    if out.status.success() {
                        s.lock().unwrap().ended += 1;
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        });
        wait_for(Duration::from_secs(10), "the emulator's pty", || {
            pty.exists()
        });
        Robot {
            child,
            seen,
            stop,
            hold,
            reader: Some(reader),
        }
    }

    fn goals(&self) -> usize {
        self.seen.lock().unwrap().goals.len()
    }

    fn ended(&self) -> usize {
        self.seen.lock().unwrap().ended
    }

    /// Ctrl-C; what it said, its report last.
    fn stop(mut self) -> Seen {
        self.stop.store(true, Ordering::SeqCst);
        signal(self.child.id() as i32, libc::SIGINT);
        common::wait_exit(&mut self.child, Duration::from_secs(10));
        self.reader.take().unwrap().join().unwrap();
        std::mem::take(&mut *self.seen.lock().unwrap())
    }
}

impl Drop for Robot {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn run_json(args: &[String], extra: &[&str]) -> (i32, serde_json::Value, String) {
    let out = engram()
        .arg("run")
        .args(args)
        .arg("--json")
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let summary = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("run --json: {e}\nstderr: {stderr}"));
    (out.status.code().unwrap_or(-1), summary, stderr)
}

fn node_names(summary: &serde_json::Value) -> Vec<String> {
    summary["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["node"].as_str().unwrap().to_string())
        .collect()
}

/// Per episode of the session: (its first odometry (x, y), frames, motor messages).
fn per_episode(file: &Path) -> Vec<((f64, f64), u64, u64)> {
    let data = engram_replay::read_session(file).unwrap();
    let mut out: Vec<((f64, f64), u64, u64)> = Vec::new();
    for m in &data.messages {
        match m {
            engram_bus::schema::Message::Odometry(o) => {
                let e = o.episode as usize;
                if out.len() <= e {
                    out.resize(e + 1, ((f64::NAN, f64::NAN), 0, 0));
                }
                if out[e].1 == 0 {
                    out[e].0 = (o.x, o.y);
                }
                out[e].1 += 1;
            }
            engram_bus::schema::Message::Motor(c) => {
                let e = c.episode as usize;
                if out.len() <= e {
                    out.resize(e + 1, ((f64::NAN, f64::NAN), 0, 0));
                }
                out[e].2 += 1;
            }
            _ => {}
        }
    }
    out
}

#[test]
fn a_self_driving_robot_is_recorded_by_a_host_that_runs_no_policy_and_its_resets_begin_episodes() {
    let dir = scratch("onboard-host");
    let pipeline = unique("onboard-host");
    let pty = dir.join("robot");
    // Two frames of the episode before go out ahead of each acknowledgement.
    let robot = Robot::start(&pty, &pipeline, &["--stale-frames", "2"]);
    let file = dir.join("session.mcap");
    let episodes = 5;
    let (code, summary, stderr) = run_json(
        &host_args(&pty, &pipeline),
        &[
            "--episodes",
            &episodes.to_string(),
            "--record",
            file.to_str().unwrap(),
        ],
    );
    let seen = robot.stop();
    assert_eq!(code, 0, "{stderr}\n{summary}");
    // The host ran its source and recorder only: no policy, executor or ARAVQ.
    let mut nodes = node_names(&summary);
    nodes.sort();
    assert_eq!(nodes, ["recorder", "robot"], "{summary}");
    let outcomes: Vec<String> = summary["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["outcome"].as_str().unwrap().to_string())
        .collect();
    let goals: Vec<String> = seen.goals.iter().map(|g| g.1.clone()).collect();
    assert_eq!(outcomes, goals[..episodes], "{stderr}");
    assert_eq!(note(&summary, "robot", "episodes"), episodes as u64);
    let decisions = note(&summary, "robot", "decisions");
    assert!(decisions > 50, "{summary}");
    assert!(note(&summary, "robot", "no_decision") <= 1, "{summary}");
    // Each reset's two stale frames were counted, never published as the new episode's.
    assert!(
        note(&summary, "robot", "before_ack") >= 2 * (episodes as u64 - 1),
        "{summary}"
    );
    assert_eq!(note(&summary, "robot", "acks"), episodes as u64 - 1);

    // The robot drove itself: its own policy stepped, reset at each episode, no host command.
    let report = seen.report.expect("the emulator's report");
    assert_eq!(report["commands"], 0, "{report}");
    // The one command that came: the stop of `engram run`'s first look at the robot's layout.
    assert_eq!(report["ignored_commands"], 1, "{report}");
    assert_eq!(report["watchdog_stops"], 0, "{report}");
    assert_eq!(report["episodes_begun"], episodes as u64 - 1, "{report}");
    assert_eq!(report["policy_resets"], episodes as u64, "{report}");
    assert!(
        report["onboard_steps"].as_u64().unwrap() >= decisions,
        "{report}"
    );

    // The session: the person's episodes, every frame's odometry, the robot's decisions on
    // `motor`, each episode beginning at the start (no frame from before its reset).
    let i = inspect(&file);
    let eps = i["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), episodes, "{i}");
    for (e, o) in eps.iter().zip(&outcomes) {
        assert_eq!(&e["outcome"], o);
    }
    assert_eq!(common::recorded(&i, "motor"), decisions, "{i}");
    assert_eq!(common::recorded(&i, "events"), 0, "ARAVQ runs on the robot");
    let per = per_episode(&file);
    assert_eq!(per.len(), episodes, "{per:?}");
    for (k, ((x, y), frames, motors)) in per.iter().enumerate() {
        // Episode 0 was under way before the host connected (the robot drives from power-on);
        // every later one begins with the reset the host asked for.
        assert!(
            k == 0 || (x.abs() < 0.05 && y.abs() < 0.05),
            "episode {k} begins at ({x}, {y}): a frame from before its reset"
        );
        // Every frame decided but those at the goal, where it waits for the person.
        assert!(
            *motors > 10 && motors <= frames,
            "episode {k}: {motors} of {frames}"
        );
    }
    // The recorded behaviors read as a host-driven session's do.
    let data = engram_replay::read_session(&file).unwrap();
    let task = data.task().unwrap();
    let recorded = engram_replay::episodes_from_messages(&data.messages, task.behaviors());
    let with_behavior = recorded
        .iter()
        .flat_map(|e| &e.frames)
        .filter(|f| f.behavior.is_some() && f.feasible.is_some())
        .count() as u64;
    assert_eq!(with_behavior, decisions);
    assert!(common::leftovers(&pipeline).is_empty());
}

#[test]
fn a_host_killed_mid_run_leaves_the_robot_driving_and_a_new_host_takes_it_back() {
    let dir = scratch("onboard-kill");
    let pipeline = unique("onboard-kill");
    let pty = dir.join("robot");
    let robot = Robot::start(&pty, &pipeline, &[]);
    let mut host = engram()
        .arg("run")
        .args(host_args(&pty, &pipeline))
        .args(["--episodes", "0", "--record"])
        .arg(dir.join("first.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // One episode ended by the person through this host; the robot drives the next.
    wait_for(Duration::from_secs(120), "an episode ended", || {
        robot.ended() >= 1
    });
    std::thread::sleep(Duration::from_millis(300));
    let goals_before = robot.goals();
    signal(host.id() as i32, libc::SIGKILL);
    let _ = host.wait();
    let killed = Instant::now();
    wait_for(Duration::from_secs(10), "the host's nodes to stop", || {
        common::pids_of(&pipeline, None).is_empty()
    });
    wait_for(Duration::from_secs(10), "nothing left in /dev/shm", || {
        common::leftovers(&pipeline).is_empty()
    });
    // No host: the robot reaches its next goal by itself.
    wait_for(Duration::from_secs(60), "a goal with no host", || {
        robot.goals() > goals_before
    });
    let at = robot.seen.lock().unwrap().goal_times[goals_before];
    assert!(at > killed);

    // A new host connects and records; the person ends the goal reached meanwhile and the next
    // (holding back until the pipeline runs: a pipeline in use by `engram reward` is refused).
    robot.hold.store(true, Ordering::SeqCst);
    wait_for(
        Duration::from_secs(10),
        "the person's last try to end",
        || common::pids_with_arg(&pipeline).is_empty(),
    );
    let unhold = {
        let (hold, pipeline) = (robot.hold.clone(), pipeline.clone());
        std::thread::spawn(move || {
            let up = Instant::now() + Duration::from_secs(60);
            while Instant::now() < up
                && (common::pids_of(&pipeline, Some("robot")).is_empty()
                    || common::leftovers(&pipeline).is_empty())
            {
                std::thread::sleep(Duration::from_millis(20));
            }
            hold.store(false, Ordering::SeqCst);
        })
    };
    let (code, summary, stderr) = run_json(
        &host_args(&pty, &pipeline),
        &[
            "--episodes",
            "2",
            "--record",
            dir.join("second.mcap").to_str().unwrap(),
        ],
    );
    unhold.join().unwrap();
    let seen = robot.stop();
    assert_eq!(code, 0, "{stderr}\n{summary}");
    assert_eq!(note(&summary, "robot", "episodes"), 2);
    assert!(note(&summary, "robot", "decisions") > 10, "{summary}");
    let report = seen.report.expect("the emulator's report");
    // Its own policy fed its watchdog throughout, the host's death included.
    assert_eq!(report["watchdog_stops"], 0, "{report}");
    assert_eq!(report["commands"], 0, "{report}");
    assert!(seen.goals.len() >= goals_before + 2, "{:?}", seen.goals);
    let per = per_episode(&dir.join("second.mcap"));
    assert_eq!(per.len(), 2, "{per:?}");
    // The second episode of the new host began with a reset at the start.
    assert!(per[1].0 .0.abs() < 0.05, "{per:?}");
    assert!(common::leftovers(&pipeline).is_empty());
}
