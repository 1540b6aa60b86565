//! A pipeline split over two hosts through the Zenoh bridge: the robot's half (sim, executor,
//! bridge) and the learner's half (aravq, explore, recorder, bridge), each its own `engram run`
//! with its own pipeline name (so its own iceoryx2 files).
//!
//! As root with `ip netns` working, each half runs in its own network namespace and the two
//! are joined by a veth pair (two hosts, no traffic leaves the machine); otherwise both run on
//! loopback. Every test prints which it ran.

mod common;

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{engram, leftovers, scratch, unique};

fn split_config(half: &str) -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/split-{half}.toml"))
}

/// Where the two halves run.
enum Hosts {
    /// Two network namespaces joined by a veth pair: (robot ns, learner ns, robot address).
    Namespaces {
        robot: String,
        learner: String,
        robot_ip: String,
    },
    Loopback,
}

impl Hosts {
    /// Two namespaces when this process may make them, else loopback. `n` keeps the addresses
    /// of tests running at once apart.
    fn make(tag: &str, n: u8) -> Hosts {
        // ENGRAM_TEST_LOOPBACK=1 runs the loopback variant where namespaces would work too.
        let loopback_asked = std::env::var_os("ENGRAM_TEST_LOOPBACK").is_some();
        let is_root = unsafe { libc::geteuid() } == 0;
        let ip = |args: &[&str]| {
            Command::new("ip")
                .args(args)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        };
        let pid = std::process::id();
        let (robot, learner) = (format!("eg{pid}{tag}r"), format!("eg{pid}{tag}l"));
        let (va, vb) = (
            format!("ve{}{tag}r", pid % 100000),
            format!("ve{}{tag}l", pid % 100000),
        );
        let robot_ip = format!("10.231.{n}.1");
        let learner_ip = format!("10.231.{n}.2");
        if is_root
            && !loopback_asked
            && ip(&["netns", "add", &robot])
            && ip(&["netns", "add", &learner])
            && ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])
            && ip(&["link", "set", &va, "netns", &robot])
            && ip(&["link", "set", &vb, "netns", &learner])
            && ip(&[
                "-n",
                &robot,
                "addr",
                "add",
                &format!("{robot_ip}/24"),
                "dev",
                &va,
            ])
            && ip(&[
                "-n",
                &learner,
                "addr",
                "add",
                &format!("{learner_ip}/24"),
                "dev",
                &vb,
            ])
            && ip(&["-n", &robot, "link", "set", &va, "up"])
            && ip(&["-n", &learner, "link", "set", &vb, "up"])
            && ip(&["-n", &robot, "link", "set", "lo", "up"])
            && ip(&["-n", &learner, "link", "set", "lo", "up"])
        {
            println!("bridge test {tag}: two network namespaces joined by a veth pair ({robot_ip} ↔ {learner_ip})");
            Hosts::Namespaces {
                robot,
                learner,
                robot_ip,
            }
        } else {
            let _ = ip(&["netns", "del", &robot]);
            let _ = ip(&["netns", "del", &learner]);
            let _ = ip(&["link", "del", &va]);
            println!("bridge test {tag}: loopback, two pipeline names");
            if !loopback_asked {
                // Each test runs on loopback all the same; the two-host variant is what is
                // skipped (said once per test binary, a failure in each test under
                // ENGRAM_REQUIRE_ALL=1).
                static SAID: std::sync::atomic::AtomicBool =
                    std::sync::atomic::AtomicBool::new(false);
                let require_all = std::env::var_os(common::REQUIRE_ALL).is_some_and(|v| v == "1");
                if require_all || !SAID.swap(true, std::sync::atomic::Ordering::SeqCst) {
                    common::skip(
                        "tests/bridge.rs: the two halves on two hosts (network namespaces joined \
                         by a veth pair); the tests ran on loopback",
                        if is_root {
                            "`ip netns add` or the veth pair failed"
                        } else {
                            "not root"
                        },
                        "run as root with iproute2 installed, or set ENGRAM_TEST_LOOPBACK=1 to \
                         choose loopback",
                    );
                }
            }
            Hosts::Loopback
        }
    }

    fn robot_ip(&self) -> &str {
        match self {
            Hosts::Namespaces { robot_ip, .. } => robot_ip,
            Hosts::Loopback => "127.0.0.1",
        }
    }

    /// A command running `engram` in the namespace of `half`.
    fn engram(&self, half: &str) -> Command {
        match self {
            Hosts::Namespaces { robot, learner, .. } => {
                let mut c = Command::new("ip");
                c.args([
                    "netns",
                    "exec",
                    if half == "robot" { robot } else { learner },
                ])
                .arg(env!("CARGO_BIN_EXE_engram"));
                c
            }
            Hosts::Loopback => engram(),
        }
    }

    /// The robot's end of the veth pair (namespaces only).
    fn robot_dev(&self) -> Option<(String, String)> {
        let Hosts::Namespaces { robot, .. } = self else {
            return None;
        };
        let out = Command::new("ip")
            .args(["-n", robot, "-o", "link", "show", "type", "veth"])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let dev = text
            .split(':')
            .nth(1)?
            .trim()
            .split('@')
            .next()?
            .to_string();
        Some((robot.clone(), dev))
    }

    /// Sets the robot's end of the veth pair up or down (namespaces only).
    fn link(&self, up: bool) {
        let (ns, dev) = self.robot_dev().expect("a veth pair");
        assert!(Command::new("ip")
            .args([
                "-n",
                &ns,
                "link",
                "set",
                &dev,
                if up { "up" } else { "down" }
            ])
            .status()
            .unwrap()
            .success());
    }

    /// Cuts the link: the robot's end of the veth pair goes down. On loopback there is no link
    /// to cut: kills the robot's bridge with SIGKILL instead. Says which.
    fn cut(&self, robot_pipeline: &str) -> &'static str {
        match self {
            Hosts::Namespaces { .. } => {
                self.link(false);
                "veth down"
            }
            Hosts::Loopback => {
                let pids = common::pids_of(robot_pipeline, Some("bridge"));
                assert!(!pids.is_empty(), "the robot's bridge runs");
                for p in pids {
                    unsafe { libc::kill(p, libc::SIGKILL) };
                }
                "kill -9 of the robot's bridge"
            }
        }
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Hosts::Namespaces { robot, learner, .. } = self {
            for ns in [robot, learner] {
                let _ = Command::new("ip").args(["netns", "del", ns]).status();
            }
        }
    }
}

struct Half {
    name: String,
    child: Child,
    stdout: PathBuf,
    stderr: PathBuf,
}

impl Drop for Half {
    fn drop(&mut self) {
        // A failed test leaves no half running: SIGTERM lets it clean up like Ctrl-C.
        if let Ok(None) = self.child.try_wait() {
            unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
            let _ = self.child.wait();
        }
    }
}

impl Half {
    fn wait(mut self, limit: Duration) -> (std::process::ExitStatus, String, String) {
        let start = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                panic!(
                    "half {} still runs after {limit:?}: {}",
                    self.name,
                    std::fs::read_to_string(&self.stderr).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        (
            status,
            std::fs::read_to_string(&self.stdout).unwrap(),
            std::fs::read_to_string(&self.stderr).unwrap(),
        )
    }
}

/// Starts one half with `engram run … --json`.
fn start(
    hosts: &Hosts,
    half: &str,
    pipeline: &str,
    port: u16,
    dir: &std::path::Path,
    extra: &[&str],
) -> Half {
    let endpoint = format!("[\"tcp/{}:{port}\"]", hosts.robot_ip());
    let key = if half == "robot" {
        "bridge.listen"
    } else {
        "bridge.connect"
    };
    let stdout = dir.join(format!("{half}.out"));
    let stderr = dir.join(format!("{half}.err"));
    let child = hosts
        .engram(half)
        .arg("run")
        .arg(split_config(half))
        .args(["--set", &format!("pipeline.name={pipeline}")])
        .args(["--set", &format!("{key}={endpoint}")])
        .args(["--set", &format!("bridge.network_name={}", unique("net"))])
        .arg("--json")
        .args(extra)
        .stdout(std::fs::File::create(&stdout).unwrap())
        .stderr(std::fs::File::create(&stderr).unwrap())
        .spawn()
        .unwrap();
    Half {
        name: half.to_string(),
        child,
        stdout,
        stderr,
    }
}

/// The tests here run one at a time: each runs two pipelines and Zenoh sessions, and the
/// fault tests time their detection, which eight at once on two cores would stretch.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn port(n: u16) -> u16 {
    20_000 + (std::process::id() % 10_000) as u16 * 4 + n
}

/// (node, topic, count, digest) of every non-bridge node in `summaries`.
fn digests(summaries: &[&serde_json::Value]) -> Vec<(String, String, u64, u64)> {
    let mut d = Vec::new();
    for s in summaries {
        for n in s["nodes"].as_array().unwrap() {
            if n["node"] == "bridge" || n["node"] == "recorder" {
                continue;
            }
            for t in n["published"].as_array().unwrap() {
                d.push((
                    n["node"].as_str().unwrap().to_string(),
                    t["topic"].as_str().unwrap().to_string(),
                    t["count"].as_u64().unwrap(),
                    t["digest"].as_u64().unwrap(),
                ));
            }
        }
    }
    d.sort();
    d
}

fn note(s: &serde_json::Value, node: &str, key: &str) -> Option<String> {
    s["nodes"].as_array()?.iter().find(|n| n["node"] == node)?["notes"]
        .as_array()?
        .iter()
        .find(|kv| kv[0] == key)
        .map(|kv| kv[1].as_str().unwrap().to_string())
}

/// The injector: a third Zenoh session that connects to the robot's endpoint and puts junk on
/// the robot's `events` key: no attachment, garbage CDR, a foreign type, another schema hash,
/// three of each. Run by the test below in the robot's namespace (as this test binary).
#[test]
#[ignore = "helper run by split_lockstep_… in the robot's namespace"]
fn inject_junk_helper() {
    use zenoh::Wait;
    let (Ok(endpoint), Ok(network)) = (
        std::env::var("ENGRAM_INJECT_ENDPOINT"),
        std::env::var("ENGRAM_INJECT_NETWORK"),
    ) else {
        return;
    };
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let session = zenoh::open(c).wait().unwrap();
    // Wait until the robot's bridge is up (its token), so the junk reaches it.
    let token = format!("engram/{network}/bridge/robot");
    let start = Instant::now();
    while session
        .liveliness()
        .get(&token)
        .wait()
        .unwrap()
        .recv_timeout(Duration::from_secs(1))
        .ok()
        .flatten()
        .is_none()
    {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the robot's bridge never came up"
        );
    }
    let key = format!("engram/{network}/events");
    let motor = engram_bridge::registry::Message::Motor(engram_bus::MotorCommand::default());
    let mut motor_cdr = Vec::new();
    engram_bridge::registry::encode(&motor, &mut motor_cdr).unwrap();
    let ours = engram_bridge::envelope::Attachment::of(engram_bridge::registry::Channel::Events);
    let mut other = ours.clone();
    other.schema_sha256[31] ^= 0xff;
    let motor_att =
        engram_bridge::envelope::Attachment::of(engram_bridge::registry::Channel::Motor).encode();
    for _ in 0..3 {
        session
            .put(&key, b"\xde\xad\xbe\xef".to_vec())
            .wait()
            .unwrap();
        session
            .put(&key, b"not CDR at all".to_vec())
            .attachment(ours.encode())
            .wait()
            .unwrap();
        session
            .put(&key, motor_cdr.clone())
            .attachment(motor_att.clone())
            .wait()
            .unwrap();
        session
            .put(&key, motor_cdr.clone())
            .attachment(other.encode())
            .wait()
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(500));
    session.close().wait().unwrap();
    println!("injected 12 junk samples on {key}");
}

#[test]
fn split_lockstep_episodes_match_the_single_host_run_and_junk_is_dropped() {
    let _serial = serial();
    let single_name = unique("single");
    let single = {
        let out = engram()
            .arg("run")
            .arg(common::config())
            .args(["--set", &format!("pipeline.name={single_name}"), "--json"])
            .args(["--episodes", "20"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };

    let hosts = Hosts::make("d", 1);
    let dir = scratch(&unique("bridge-digests"));
    let (robot_name, learner_name) = (unique("robot"), unique("learner"));
    let p = port(0);
    let file = dir.join("learner.mcap");
    let robot_file = dir.join("robot.mcap");
    // Both halves record: the robot's recorder takes `events` and `actions` from its bridge.
    let robot = start(
        &hosts,
        "robot",
        &robot_name,
        p,
        &dir,
        &["--episodes", "20", "--record", robot_file.to_str().unwrap()],
    );
    let learner = start(
        &hosts,
        "learner",
        &learner_name,
        p,
        &dir,
        &["--episodes", "20", "--record", file.to_str().unwrap()],
    );
    // Junk from a third session beside the robot.
    let injector = {
        let mut c = match &hosts {
            Hosts::Namespaces { robot, .. } => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", robot])
                    .arg(std::env::current_exe().unwrap());
                c
            }
            Hosts::Loopback => Command::new(std::env::current_exe().unwrap()),
        };
        c.args(["--ignored", "--exact", "inject_junk_helper", "--nocapture"])
            .env(
                "ENGRAM_INJECT_ENDPOINT",
                format!("tcp/{}:{p}", hosts.robot_ip()),
            )
            .env("ENGRAM_INJECT_NETWORK", unique("net"))
            .output()
            .unwrap()
    };
    assert!(
        injector.status.success()
            && String::from_utf8_lossy(&injector.stdout).contains("injected 12"),
        "injector: {}{}",
        String::from_utf8_lossy(&injector.stdout),
        String::from_utf8_lossy(&injector.stderr)
    );
    let (rs, rout, rerr) = robot.wait(Duration::from_secs(600));
    let (ls, lout, lerr) = learner.wait(Duration::from_secs(600));
    assert!(rs.success(), "robot half: {rerr}");
    assert!(ls.success(), "learner half: {lerr}");
    let r: serde_json::Value = serde_json::from_str(&rout).unwrap();
    let l: serde_json::Value = serde_json::from_str(&lout).unwrap();

    // The same session message for message: every node's per-topic digests.
    let split = digests(&[&r, &l]);
    assert_eq!(split.len(), 7, "seven topics published: {split:?}");
    assert_eq!(split, digests(&[&single]));
    assert_eq!(l["episodes"], single["episodes"]);
    // Each bridge republished exactly what the far node published.
    let published = |s: &serde_json::Value, node: &str, topic: &str| -> (u64, u64) {
        let t = s["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == node)
            .unwrap()["published"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["topic"] == topic)
            .unwrap()
            .clone();
        (t["count"].as_u64().unwrap(), t["digest"].as_u64().unwrap())
    };
    for (far, topic) in [
        ("sim", "sensors"),
        ("sim", "odometry"),
        ("sim", "episode"),
        ("executor", "motor"),
    ] {
        assert_eq!(
            published(&l, "bridge", topic),
            published(&r, far, topic),
            "{topic}"
        );
    }
    for (far, topic) in [("aravq", "events"), ("explore", "actions")] {
        assert_eq!(
            published(&r, "bridge", topic),
            published(&l, far, topic),
            "{topic}"
        );
    }
    // Each half recorded every message of both halves: the same messages in both files.
    assert_eq!(l["recording"]["lost"], 0, "{}", l["recording"]);
    assert_eq!(r["recording"]["lost"], 0, "{}", r["recording"]);
    let (li, ri) = (common::inspect(&file), common::inspect(&robot_file));
    for topic in [
        "sensors", "odometry", "events", "actions", "motor", "episode",
    ] {
        let n = common::recorded(&li, topic);
        assert!(n > 0, "{topic} recorded on the learner's half");
        assert_eq!(
            common::recorded(&ri, topic),
            n,
            "{topic} on the robot's half"
        );
    }
    let frames = single["frames"].as_u64().unwrap();
    assert_eq!(l["frames"].as_u64().unwrap(), frames);

    // The junk: three of each kind, counted and dropped by the robot's bridge.
    for kind in [
        "bad_attachment",
        "garbage",
        "foreign_type",
        "schema_mismatch",
    ] {
        assert_eq!(
            note(&r, "bridge", &format!("refused_{kind}")).as_deref(),
            Some("3"),
            "{kind}: {rerr}"
        );
    }
    assert!(
        rerr.contains("message type `engram_msgs/msg/MotorCommand`"),
        "{rerr}"
    );
    println!(
        "frames/s: single host {:.0}, split {:.0} (robot half)",
        single["frames_per_second"].as_f64().unwrap(),
        r["frames_per_second"].as_f64().unwrap()
    );
    for name in [&single_name, &robot_name, &learner_name] {
        assert!(leftovers(name).is_empty(), "{name}: {:?}", leftovers(name));
    }
}

#[test]
fn a_cut_link_stops_both_halves_within_the_lease_leaving_no_shared_memory() {
    let _serial = serial();
    let hosts = Hosts::make("c", 2);
    let dir = scratch(&unique("bridge-cut"));
    let (robot_name, learner_name) = (unique("cut-robot"), unique("cut-learner"));
    let p = port(1);
    let file = dir.join("learner.mcap");
    // Until stopped: the cut ends the run (rejoin off: the halves stop at once).
    let no_rejoin = ["--set", "bridge.rejoin_ms=0"];
    let robot = start(
        &hosts,
        "robot",
        &robot_name,
        p,
        &dir,
        &[&["--episodes", "0"][..], &no_rejoin].concat(),
    );
    let learner = start(
        &hosts,
        "learner",
        &learner_name,
        p,
        &dir,
        &[
            &["--episodes", "0", "--record", file.to_str().unwrap()][..],
            &no_rejoin,
        ]
        .concat(),
    );
    // Frames flow: both bridges joined and the learner's recorder holds a chunk.
    let start_wait = Instant::now();
    while !(std::fs::read_to_string(&learner.stderr)
        .unwrap_or_default()
        .contains("joined")
        && std::fs::read_to_string(&robot.stderr)
            .unwrap_or_default()
            .contains("joined"))
    {
        assert!(
            start_wait.elapsed() < Duration::from_secs(120),
            "the halves never joined"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(2));
    let cut_at = Instant::now();
    let how = hosts.cut(&robot_name);
    println!("cut the link: {how}");
    // The lease is 2000 ms (configs/split-*.toml): the learner's bridge reports the loss
    // within it (plus its 50 ms look and a margin for a loaded machine); each half then stops
    // its nodes (SIGTERM, the recorder finishes its file) within a few seconds.
    let lease = Duration::from_millis(2000);
    let reported = loop {
        if std::fs::read_to_string(&learner.stderr)
            .unwrap_or_default()
            .contains("peer `robot` lost")
        {
            break cut_at.elapsed();
        }
        assert!(
            cut_at.elapsed() < lease * 3,
            "no report of the lost peer within {:?}",
            lease * 3
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let limit = reported + Duration::from_secs(8);
    let (ls, _, lerr) = learner.wait(limit + Duration::from_secs(5));
    let learner_stopped = cut_at.elapsed();
    let (rs, _, rerr) = robot.wait(limit + Duration::from_secs(5));
    let robot_stopped = cut_at.elapsed();
    println!(
        "after the cut: learner reported it after {reported:?}; stopped: learner {learner_stopped:?}, robot {robot_stopped:?}"
    );
    assert!(
        reported < lease + Duration::from_millis(1500),
        "reported after {reported:?}"
    );
    assert!(
        !ls.success(),
        "the learner's half reports the failure: {lerr}"
    );
    assert!(lerr.contains("peer `robot` lost"), "{lerr}");
    assert!(
        learner_stopped < limit,
        "learner took {learner_stopped:?}: {lerr}"
    );
    assert!(
        !rs.success(),
        "the robot's half reports the failure: {rerr}"
    );
    if matches!(hosts, Hosts::Namespaces { .. }) {
        assert!(rerr.contains("peer `learner` lost"), "{rerr}");
    } else {
        assert!(rerr.contains("node bridge"), "{rerr}");
    }
    assert!(
        robot_stopped < limit,
        "robot took {robot_stopped:?}: {rerr}"
    );
    for name in [&robot_name, &learner_name] {
        assert!(leftovers(name).is_empty(), "{name}: {:?}", leftovers(name));
    }
}

/// Waits until both halves said they joined; fails at once, with what it said, when one ends.
/// Both halves of one run of `episodes`, the learner's recording to `file`, joined and three
/// episodes in: a run to break (the fault tests).
fn start_running(
    hosts: &Hosts,
    (robot_name, learner_name): (&str, &str),
    port: u16,
    dir: &std::path::Path,
    episodes: &str,
    file: &std::path::Path,
) -> (Half, Half) {
    let robot = start(
        hosts,
        "robot",
        robot_name,
        port,
        dir,
        &["--episodes", episodes],
    );
    let learner = start(
        hosts,
        "learner",
        learner_name,
        port,
        dir,
        &["--episodes", episodes, "--record", file.to_str().unwrap()],
    );
    wait_joined(&robot, &learner);
    wait_episodes(robot_name, 3);
    (robot, learner)
}

fn wait_joined(robot: &Half, learner: &Half) {
    common::wait_for(Duration::from_secs(120), "both halves join", || {
        [robot, learner].iter().all(|h| {
            let err = std::fs::read_to_string(&h.stderr).unwrap_or_default();
            // `engram: …` is the launcher's error line; the bridge's own say `engram bridge:`.
            assert!(
                !err.lines().any(|l| l.starts_with("engram: ")),
                "half {} failed: {err}",
                h.name
            );
            err.contains("joined")
        })
    });
}

/// `engram topics` of `pipeline`: its service names.
fn topics(pipeline: &str) -> String {
    let out = engram()
        .args(["topics", "--pipeline", pipeline])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// `engram echo TOPIC --pipeline PIPELINE --count 3`: its lines, or the test fails after 30 s.
fn echo3(pipeline: &str, topic: &str) -> String {
    let mut echo = engram()
        .args([
            "echo",
            topic,
            "--pipeline",
            pipeline,
            "--count",
            "3",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    common::wait_exit(&mut echo, Duration::from_secs(30));
    let (out, err) = common::output_of(&mut echo);
    assert_eq!(
        out.lines().count(),
        3,
        "echo {topic} on {pipeline}: {out}{err}"
    );
    out
}

#[test]
fn topics_and_echo_see_the_bridged_topics_on_the_half_that_receives_them() {
    let _serial = serial();
    let hosts = Hosts::make("e", 3);
    let dir = scratch(&unique("bridge-echo"));
    let (robot_name, learner_name) = (unique("echo-robot"), unique("echo-learner"));
    let p = port(2);
    let robot = start(&hosts, "robot", &robot_name, p, &dir, &["--episodes", "0"]);
    let file = dir.join("learner.mcap");
    let learner = start(
        &hosts,
        "learner",
        &learner_name,
        p,
        &dir,
        &["--episodes", "0", "--record", file.to_str().unwrap()],
    );
    wait_joined(&robot, &learner);
    // The shared memory of a host is not in its network namespace: the tools run here.
    let (rt, lt) = (topics(&robot_name), topics(&learner_name));
    for t in ["events", "actions"] {
        assert!(
            rt.contains(&format!("engram/{robot_name}/{t} ")),
            "{t}: {rt}"
        );
    }
    for t in ["sensors", "odometry", "episode", "motor"] {
        assert!(
            lt.contains(&format!("engram/{learner_name}/{t} ")),
            "{t}: {lt}"
        );
    }
    // Events come to the robot's half over the bridge, sensors to the learner's.
    let events = echo3(&robot_name, "events");
    assert!(events.contains("seq"), "{events}");
    let sensors = echo3(&learner_name, "sensors");
    assert!(sensors.contains("seq"), "{sensors}");
    // Both stopped at once, as by Ctrl-C on each host: neither sees its peer lost first.
    for h in [&robot, &learner] {
        common::signal(h.child.id() as i32, libc::SIGINT);
    }
    let (rs, _, rerr) = robot.wait(Duration::from_secs(30));
    let (ls, _, lerr) = learner.wait(Duration::from_secs(30));
    assert_eq!(rs.code(), Some(130), "robot: {rerr}");
    assert_eq!(ls.code(), Some(130), "learner: {lerr}");
    for name in [&robot_name, &learner_name] {
        assert!(leftovers(name).is_empty(), "{name}: {:?}", leftovers(name));
    }
}

/// The lines of `engram run --json`'s episodes of `s`: (episode, outcome).
fn episode_list(s: &serde_json::Value) -> Vec<(u64, String)> {
    s["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["episode"].as_u64().unwrap(),
                e["outcome"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Checks the robot's episodes of a run of `n` that rejoined: `n` completed ones, the ones a
/// loss cut short aborted, every number once, in order. Returns how many were aborted.
fn check_rejoined_episodes(r: &serde_json::Value, n: usize) -> usize {
    let list = episode_list(r);
    let aborted = list.iter().filter(|(_, o)| o == "aborted").count();
    assert_eq!(list.len() - aborted, n, "{list:?}");
    assert!(
        aborted <= r["rejoins"].as_u64().unwrap() as usize,
        "{list:?}"
    );
    let numbers: Vec<u64> = list.iter().map(|(e, _)| *e).collect();
    assert_eq!(
        numbers,
        (0..list.len() as u64).collect::<Vec<_>>(),
        "{list:?}"
    );
    aborted
}

/// Waits until `half`'s stderr holds `text` `n` times; fails after `limit`. Returns the time
/// since `since` then.
fn wait_said(half: &Half, text: &str, n: usize, since: Instant, limit: Duration) -> Duration {
    let start = Instant::now();
    loop {
        if std::fs::read_to_string(&half.stderr)
            .unwrap_or_default()
            .matches(text)
            .count()
            >= n
        {
            return since.elapsed();
        }
        assert!(
            start.elapsed() < limit,
            "half {} did not say `{text}` within {limit:?}: {}",
            half.name,
            std::fs::read_to_string(&half.stderr).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits until pipeline `name` ended `n` episodes (via `engram echo episode`): mid-run.
fn wait_episodes(name: &str, n: u64) {
    let mut echo = engram()
        .args(["echo", "episode", "--pipeline", name])
        .args(["--count", &(2 * n).to_string()])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    common::wait_exit(&mut echo, Duration::from_secs(60));
}

#[test]
fn realtime_across_the_bridge_keeps_the_rate_and_waits_for_the_peer() {
    let _serial = serial();
    let hosts = Hosts::make("t", 4);
    let dir = scratch(&unique("bridge-realtime"));
    let (robot_name, learner_name) = (unique("rt-robot"), unique("rt-learner"));
    let p = port(3);
    let file = dir.join("learner.mcap");
    // 100 Hz, episodes of at most 1.5 s (a timeout ends them): 2 episodes, ≤ 300 frames.
    let rt = [
        "--set",
        "pipeline.clock=realtime",
        "--set",
        "sim.rate_hz=100",
        "--set",
        "sim.physics_hz=1000",
        "--set",
        "sim.episode.timeout_frames=150",
        "--episodes",
        "2",
    ];
    let robot = start(&hosts, "robot", &robot_name, p, &dir, &rt);
    // The learner comes 3 s later, longer than the robot's bridge buffers (256 frames, 2.56 s):
    // the robot's source must wait for it, not run into the void.
    std::thread::sleep(Duration::from_secs(3));
    let learner = start(
        &hosts,
        "learner",
        &learner_name,
        p,
        &dir,
        &[&rt[..], &["--record", file.to_str().unwrap()]].concat(),
    );
    let (rs, rout, rerr) = robot.wait(Duration::from_secs(120));
    let (ls, lout, lerr) = learner.wait(Duration::from_secs(60));
    assert!(rs.success(), "robot half: {rerr}");
    assert!(ls.success(), "learner half: {lerr}");
    let r: serde_json::Value = serde_json::from_str(&rout).unwrap();
    let l: serde_json::Value = serde_json::from_str(&lout).unwrap();
    assert_eq!(episode_list(&r).len(), 2, "{}", r["episodes"]);
    assert_eq!(l["episodes"], r["episodes"]);
    // Every frame crossed, none was dropped waiting for the learner.
    let (sent, _) = common::published(&r, "sim", "sensors").unwrap();
    let (came, _) = common::published(&l, "bridge", "sensors").unwrap();
    assert_eq!(came, sent, "frames the learner got of the robot's");
    assert_eq!(note(&r, "bridge", "local_lost").as_deref(), Some("0"));
    assert_eq!(l["recording"]["lost"], 0, "{}", l["recording"]);
    let fps = r["frames_per_second"].as_f64().unwrap();
    println!("realtime across the bridge: {sent} frames at {fps:.1} frames/s (rate_hz 100)");
    assert!(
        (90.0..=110.0).contains(&fps),
        "{fps} frames/s for rate_hz 100"
    );
    for name in [&robot_name, &learner_name] {
        assert!(leftovers(name).is_empty(), "{name}: {:?}", leftovers(name));
    }
}

#[test]
fn a_killed_learner_half_restarted_rejoins_and_the_episodes_go_on() {
    let _serial = serial();
    let hosts = Hosts::make("j", 5);
    let dir = scratch(&unique("bridge-rejoin"));
    let (robot_name, learner_name) = (unique("rj-robot"), unique("rj-learner"));
    let p = port(4);
    let n = 60;
    let episodes = n.to_string();
    // The restarted learner is given the same file: it keeps the first and writes the next.
    let (first, second) = (dir.join("learner.mcap"), dir.join("learner.1.mcap"));
    // The shipped configs rejoin (bridge.rejoin_ms = 60000).
    let (robot, learner) = start_running(
        &hosts,
        (&robot_name, &learner_name),
        p,
        &dir,
        &episodes,
        &first,
    );
    // The whole learner's half dies at once: its launcher and every node, by SIGKILL.
    let mut doomed = common::pids_of(&learner_name, None);
    doomed.push(learner.child.id() as i32);
    let killed = Instant::now();
    for pid in doomed {
        unsafe { libc::kill(pid, libc::SIGKILL) };
    }
    let lost = wait_said(
        &robot,
        "peer `learner` lost",
        1,
        killed,
        Duration::from_secs(6),
    );
    let waiting = wait_said(
        &robot,
        "waiting up to 60000 ms",
        1,
        killed,
        Duration::from_secs(15),
    );
    drop(learner);
    // The robot's half stays up, its nodes started again and waiting for the peer.
    std::thread::sleep(Duration::from_secs(1));
    for kind in ["executor", "bridge", "sim"] {
        assert!(
            !common::pids_of(&robot_name, Some(kind)).is_empty(),
            "{kind} runs again"
        );
    }
    let learner = start(
        &hosts,
        "learner",
        &learner_name,
        p,
        &dir,
        &["--episodes", &episodes, "--record", first.to_str().unwrap()],
    );
    let restarted = Instant::now();
    let rejoined = wait_said(&learner, "joined", 1, restarted, Duration::from_secs(60));
    let robot_rejoined = wait_said(&robot, "joined", 2, restarted, Duration::from_secs(60));
    let (rs, rout, rerr) = robot.wait(Duration::from_secs(300));
    let (ls, lout, lerr) = learner.wait(Duration::from_secs(30));
    println!(
        "killed the learner's half: the robot reported it after {lost:?}, its nodes were up \
         again and waiting after {waiting:?}; after the learner's restart, the halves joined \
         after {rejoined:?} (learner), {robot_rejoined:?} (robot)"
    );
    assert!(rs.success(), "robot half: {rerr}");
    assert!(ls.success(), "learner half: {lerr}");
    assert!(
        lost < Duration::from_millis(3500),
        "reported after {lost:?}"
    );
    let r: serde_json::Value = serde_json::from_str(&rout).unwrap();
    let l: serde_json::Value = serde_json::from_str(&lout).unwrap();
    assert_eq!(r["rejoins"], 1, "{rerr}");
    let aborted = check_rejoined_episodes(&r, n);
    // The restarted learner saw the rest: what the robot's second start ran.
    let rest = episode_list(&l);
    let all = episode_list(&r);
    assert!(!rest.is_empty() && rest.len() < n, "{rest:?}");
    assert_eq!(rest, all[all.len() - rest.len()..].to_vec());
    assert_eq!(l["recording"]["lost"], 0, "{}", l["recording"]);
    assert!(
        lerr.contains(&format!("recording to {}", second.display())),
        "{lerr}"
    );
    assert_eq!(
        common::recorded(&common::inspect(&second), "episode") as usize,
        2 * rest.len()
    );
    // The first run's file, cut off by the kill, is still there.
    assert!(std::fs::metadata(&first).unwrap().len() > 0);
    println!(
        "{} episodes before the kill, {aborted} aborted, {} after",
        n - rest.len(),
        rest.len()
    );
    for name in [&robot_name, &learner_name] {
        assert!(leftovers(name).is_empty(), "{name}: {:?}", leftovers(name));
    }
}

#[test]
fn a_link_down_then_up_within_rejoin_ms_reforms_the_pipeline() {
    let _serial = serial();
    let hosts = Hosts::make("u", 6);
    if !matches!(hosts, Hosts::Namespaces { .. }) {
        common::skip(
            "tests/bridge.rs: a link down then up within rejoin_ms reforms the pipeline",
            "no link to take down on loopback",
            "run as root with `ip netns` (iproute2), without ENGRAM_TEST_LOOPBACK",
        );
        return;
    }
    let dir = scratch(&unique("bridge-relink"));
    let (robot_name, learner_name) = (unique("ru-robot"), unique("ru-learner"));
    let p = port(5);
    let n = 60;
    let episodes = n.to_string();
    let file = dir.join("session.mcap");
    let (robot, learner) = start_running(
        &hosts,
        (&robot_name, &learner_name),
        p,
        &dir,
        &episodes,
        &file,
    );
    let cut = Instant::now();
    hosts.link(false);
    let lease = Duration::from_millis(2000);
    let robot_lost = wait_said(&robot, "peer `learner` lost", 1, cut, lease * 3);
    let learner_lost = wait_said(&learner, "peer `robot` lost", 1, cut, lease * 3);
    wait_said(&robot, "waiting up to", 1, cut, Duration::from_secs(15));
    wait_said(&learner, "waiting up to", 1, cut, Duration::from_secs(15));
    std::thread::sleep(Duration::from_secs(1));
    let up = Instant::now();
    hosts.link(true);
    let robot_back = wait_said(&robot, "joined", 2, up, Duration::from_secs(30));
    let learner_back = wait_said(&learner, "joined", 2, up, Duration::from_secs(30));
    let (rs, rout, rerr) = robot.wait(Duration::from_secs(300));
    let (ls, lout, lerr) = learner.wait(Duration::from_secs(30));
    println!(
        "veth down: the robot reported it after {robot_lost:?}, the learner after \
         {learner_lost:?}; up again {:?} after the cut; joined again after {robot_back:?} \
         (robot), {learner_back:?} (learner); both done {:?} after it came up",
        up - cut,
        up.elapsed()
    );
    assert!(robot_lost.max(learner_lost) < lease + Duration::from_millis(1500));
    assert!(rs.success(), "robot half: {rerr}");
    assert!(ls.success(), "learner half: {lerr}");
    let r: serde_json::Value = serde_json::from_str(&rout).unwrap();
    let l: serde_json::Value = serde_json::from_str(&lout).unwrap();
    assert_eq!(
        (r["rejoins"].as_u64(), l["rejoins"].as_u64()),
        (Some(1), Some(1))
    );
    check_rejoined_episodes(&r, n);
    // The learner's recorder started again into a second file; the first one stays.
    let again = dir.join("session.1.mcap");
    assert_eq!(
        l["recordings"],
        serde_json::json!([file.to_str().unwrap(), again.to_str().unwrap()])
    );
    assert!(
        lerr.contains(&format!("recording to {}", again.display())),
        "{lerr}"
    );
    let (a, b) = (common::inspect(&file), common::inspect(&again));
    let ends = |i: &serde_json::Value| common::recorded(i, "episode");
    assert!(
        ends(&a) >= 6 && ends(&b) >= 2,
        "{} then {}",
        ends(&a),
        ends(&b)
    );
    assert_eq!(l["recording"]["lost"], 0, "{}", l["recording"]);
    for name in [&robot_name, &learner_name] {
        assert!(leftovers(name).is_empty(), "{name}: {:?}", leftovers(name));
    }
}

#[test]
fn a_killed_robot_half_restarted_resumes_the_episodes_the_learner_half_hands_over() {
    let _serial = serial();
    let hosts = Hosts::make("k", 7);
    let dir = scratch(&unique("bridge-rejoin-robot"));
    let (robot_name, learner_name) = (unique("rk-robot"), unique("rk-learner"));
    let p = port(6);
    let (n, episodes) = (30, "30");
    let file = dir.join("learner.mcap");
    let (robot, learner) = start_running(
        &hosts,
        (&robot_name, &learner_name),
        p,
        &dir,
        episodes,
        &file,
    );
    let mut doomed = common::pids_of(&robot_name, None);
    doomed.push(robot.child.id() as i32);
    let killed = Instant::now();
    for pid in doomed {
        unsafe { libc::kill(pid, libc::SIGKILL) };
    }
    wait_said(
        &learner,
        "peer `robot` lost",
        1,
        killed,
        Duration::from_secs(6),
    );
    wait_said(
        &learner,
        "waiting up to",
        1,
        killed,
        Duration::from_secs(15),
    );
    drop(robot);
    // A new run of the robot's half: the learner's half hands it the episodes' progress, so it
    // runs only the episodes still missing, numbered on from the one the kill cut short.
    let robot = start(
        &hosts,
        "robot",
        &robot_name,
        p,
        &dir,
        &["--episodes", episodes],
    );
    let (rs, rout, rerr) = robot.wait(Duration::from_secs(300));
    let (ls, lout, lerr) = learner.wait(Duration::from_secs(30));
    assert!(rs.success(), "robot half: {rerr}");
    assert!(ls.success(), "learner half: {lerr}");
    let r: serde_json::Value = serde_json::from_str(&rout).unwrap();
    let l: serde_json::Value = serde_json::from_str(&lout).unwrap();
    assert_eq!(l["rejoins"], 1, "{lerr}");
    // N ended episodes over the restart, each number once, in order (no second episode 0).
    // (The kill cuts one episode short, or none if it fell between an end and a start.)
    let aborted = check_rejoined_episodes(&l, n);
    let seen = episode_list(&l);
    let ran = episode_list(&r);
    let first = seen.len() - ran.len();
    let before = first - aborted;
    assert!(before >= 3, "killed after 3 episodes: {seen:?}");
    assert_eq!(ran.len(), n - before, "only the missing ones: {ran:?}");
    assert_eq!(ran[0].0, first as u64, "numbered on: {ran:?}");
    assert_eq!(
        seen[first..].to_vec(),
        ran,
        "the learner saw the new run whole"
    );
    assert!(
        rerr.contains(&format!("ended {before} of {n} episodes")),
        "{rerr}"
    );
    assert_eq!(l["recording"]["lost"], 0, "{}", l["recording"]);
    assert!(lerr.contains("recording to"), "{lerr}");
    for name in [&robot_name, &learner_name] {
        assert!(leftovers(name).is_empty(), "{name}: {:?}", leftovers(name));
    }
}
