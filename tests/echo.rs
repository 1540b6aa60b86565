//! `engram echo` on a live pipeline speaks like `ros2 topic echo`: YAML `field: value` lines in
//! the ROS 2 names with `---` after each message, one JSON object per line with `--json`, only
//! the chosen fields with `--field`, at most HZ messages a second with `--rate`.
//!
//! `engram run` refuses a name someone already has on the bus, so echo joins a pipeline that
//! runs without end (and is stopped by Ctrl-C) and sees it from then on.

mod common;

use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::*;
use serde_json::Value;

/// `engram run` of the shipped config as pipeline `name`, lockstep, without end; its stdout
/// (a line per episode) is dropped so a full pipe never stalls it.
fn endless_lockstep(name: &str) -> Child {
    engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--episodes", "0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn spawn_echo(args: &[&str]) -> Child {
    engram()
        .arg("echo")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// What `echo` printed once it exited by itself (`--count`), within 30 s.
fn finished(mut echo: Child, what: &str) -> String {
    let status = wait_exit(&mut echo, Duration::from_secs(30));
    let (out, err) = output_of(&mut echo);
    assert!(status.success(), "{what}: {status:?}\n{out}\n{err}");
    out
}

/// Stops `run` with Ctrl-C; nothing of pipeline `name` is left.
fn stop(mut run: Child, name: &str) {
    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(30));
    assert!(leftovers(name).is_empty(), "{:?}", leftovers(name));
}

/// The YAML documents of an echo: each message's lines, `---` cut off.
fn documents(out: &str) -> Vec<Vec<&str>> {
    assert!(out.ends_with("---\n"), "{out}");
    out.split_terminator("---\n")
        .map(|d| d.lines().collect())
        .collect()
}

/// The value of `key: value` line `line`.
fn value_of<'a>(line: &'a str, key: &str) -> &'a str {
    line.strip_prefix(key)
        .and_then(|l| l.strip_prefix(": "))
        .unwrap_or_else(|| panic!("`{line}` is not `{key}: …`"))
}

fn json_lines(out: &str) -> Vec<Value> {
    out.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn keys(v: &Value) -> Vec<&str> {
    v.as_object().unwrap().keys().map(|k| k.as_str()).collect()
}

#[test]
fn yaml_json_and_chosen_fields_of_a_live_pipeline() {
    let name = unique("echo");
    let run = endless_lockstep(&name);
    wait_up(&name, &["sim", "aravq", "executor"]);
    // In parallel, each on its own subscription.
    let yaml = spawn_echo(&["sensors", "--pipeline", &name, "--count", "3"]);
    let json = spawn_echo(&["events", "--pipeline", &name, "--count", "3", "--json"]);
    let some_yaml = spawn_echo(&[
        "sensors",
        "--pipeline",
        &name,
        "--count",
        "2",
        "--field",
        "seq",
        "--field",
        "stamp.sec",
    ]);
    let some_json = spawn_echo(&[
        "episode",
        "--pipeline",
        &name,
        "--count",
        "2",
        "--json",
        "--field",
        "reward,seq",
        "stamp",
    ]);

    // YAML: the SensorFrame fields in order, a nested stamp, a `- value` line per sensor.
    let out = finished(yaml, "echo sensors");
    let docs = documents(&out);
    assert_eq!(docs.len(), 3, "{out}");
    let mut seqs = Vec::new();
    for d in &docs {
        assert_eq!(d[0], "stamp:", "{out}");
        value_of(d[1], "  sec").parse::<i32>().unwrap();
        value_of(d[2], "  nanosec").parse::<u32>().unwrap();
        seqs.push(value_of(d[3], "seq").parse::<u64>().unwrap());
        value_of(d[4], "episode").parse::<u32>().unwrap();
        assert_eq!(d[5], "values:", "{out}");
        assert_eq!(d.len(), 6 + 5, "five sensor values: {out}");
        for v in &d[6..] {
            let x: f32 = v.strip_prefix("- ").unwrap().parse().unwrap();
            assert!(x.is_finite(), "{out}");
        }
    }
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{out}");

    // JSON: one object per line, the Event fields, the stamp as {sec, nanosec}.
    let out = finished(json, "echo events --json");
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 3, "{out}");
    for v in &lines {
        assert_eq!(
            keys(v),
            [
                "allocated",
                "episode",
                "is_event",
                "model_count",
                "model_vector",
                "seq",
                "stable",
                "stamp",
                "winner"
            ],
            "{out}"
        );
        assert_eq!(keys(&v["stamp"]), ["nanosec", "sec"], "{out}");
        assert!(v["is_event"].is_boolean() && v["model_vector"].is_array());
    }

    // Only the chosen fields, in message order whatever the order asked.
    let out = finished(some_yaml, "echo sensors --field");
    let docs = documents(&out);
    assert_eq!(docs.len(), 2, "{out}");
    for d in &docs {
        assert_eq!(d.len(), 3, "{out}");
        assert_eq!(d[0], "stamp:");
        value_of(d[1], "  sec").parse::<i32>().unwrap();
        value_of(d[2], "seq").parse::<u64>().unwrap();
    }
    let out = finished(some_json, "echo episode --json --field");
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 2, "{out}");
    for v in &lines {
        assert_eq!(keys(v), ["reward", "seq", "stamp"], "{out}");
        assert!(v["reward"].is_number() && v["seq"].is_u64(), "{out}");
    }
    stop(run, &name);
}

#[test]
fn an_unknown_field_or_topic_or_rate_is_refused_before_joining_the_bus() {
    let name = unique("echo-refused");
    let out = engram()
        .args(["echo", "sensors", "--pipeline", &name, "--field", "light"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(
            "`light` is not a field of `sensors` (engram_msgs/msg/SensorFrame); its fields: \
             stamp, stamp.sec, stamp.nanosec, seq, episode, values"
        ),
        "{err}"
    );
    let out = engram()
        .args(["echo", "sensor", "--pipeline", &name])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("unknown topic `sensor`; topics: sensors,"),
        "{}",
        stdout_and_stderr(&out)
    );
    for rate in ["0", "-2", "inf", "nan", "x"] {
        let out = engram()
            .args(["echo", "sensors", "--pipeline", &name, "--rate", rate])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--rate {rate}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--rate <HZ>"),
            "{}",
            stdout_and_stderr(&out)
        );
    }
    assert!(leftovers(&name).is_empty(), "{:?}", leftovers(&name));
}

#[test]
fn a_rate_prints_at_most_hz_messages_a_second_of_a_realtime_pipeline() {
    let name = unique("echo-rate");
    // Realtime, 50 frames a second.
    let run = endless_run(&name, &[]);
    wait_up(&name, &["sim", "aravq", "executor"]);
    // Frames flow.
    finished(
        spawn_echo(&["sensors", "--pipeline", &name, "--count", "1"]),
        "echo sensors --count 1",
    );
    let started = Instant::now();
    let mut rated = spawn_echo(&[
        "sensors",
        "--pipeline",
        &name,
        "--json",
        "--field",
        "seq",
        "--rate",
        "5",
    ]);
    let mut every = spawn_echo(&["sensors", "--pipeline", &name, "--json", "--field", "seq"]);
    std::thread::sleep(Duration::from_secs(2));
    for echo in [&rated, &every] {
        signal(echo.id() as i32, libc::SIGINT);
    }
    let seqs = |echo: &mut Child| -> Vec<u64> {
        let status = wait_exit(echo, Duration::from_secs(10));
        let (out, err) = output_of(echo);
        assert!(status.success(), "{status:?}\n{out}\n{err}");
        json_lines(&out)
            .iter()
            .map(|v| v["seq"].as_u64().unwrap())
            .collect()
    };
    let (rated, every) = (seqs(&mut rated), seqs(&mut every));
    let seconds = started.elapsed().as_secs_f64();
    stop(run, &name);
    println!(
        "--rate 5: {} messages in {seconds:.2} s ({rated:?}); without: {}",
        rated.len(),
        every.len()
    );

    // At most 5 a second (about 10 in 2 s, not the ~100 frames sent).
    assert!(
        rated.len() as f64 <= 5.0 * seconds + 1.0,
        "{} in {seconds:.2} s: {rated:?}",
        rated.len()
    );
    assert!(rated.len() >= 3, "{rated:?}");
    assert!(every.len() > 2 * rated.len(), "{every:?} vs {rated:?}");
    // Each the newest of a 200 ms interval: about 10 frames apart.
    assert!(rated.windows(2).all(|w| w[0] < w[1]), "{rated:?}");
    let mean_gap = (rated[rated.len() - 1] - rated[0]) as f64 / (rated.len() - 1) as f64;
    assert!(mean_gap >= 3.0, "{rated:?}");
}
