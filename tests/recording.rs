//! Recordings never lose a message silently: in lockstep the recorder is part of the frame
//! protocol (a stalled recorder delays the run), in realtime every drop is counted per topic,
//! written into the file, shown by `inspect`, and fails the run unless `--allow-drops`.

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;

#[test]
fn a_recorder_stalled_for_five_seconds_in_lockstep_delays_the_run_and_loses_nothing() {
    let name = unique("stall");
    let dir = scratch(&name);
    let file = dir.join("session.mcap");
    let mut run = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--json"])
        .args(["--episodes", "150", "--record", file.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_up(&name, &["recorder", "sim"]);
    wait_for_a_chunk(&file);
    let recorder = pids_of(&name, Some("recorder"))[0];
    let stopped = Instant::now();
    signal(recorder, libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(5));
    assert!(
        run.try_wait().unwrap().is_none(),
        "the run went on without its recorder (or ended too soon to test)"
    );
    signal(recorder, libc::SIGCONT);
    let status = wait_exit(&mut run, Duration::from_secs(120));
    let (out, err) = output_of(&mut run);
    assert!(status.success(), "{err}");
    assert!(stopped.elapsed() >= Duration::from_secs(5));
    let s: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(s["episodes"].as_array().unwrap().len(), 150);
    assert_eq!(s["recording"]["lost"], 0, "{}", s["recording"]);

    // Every topic's count in the file equals what was published.
    let inspection = inspect(&file);
    assert_eq!(inspection["status"], "complete");
    let published = published_per_topic(&s);
    assert_eq!(published.len(), 7, "{published:?}");
    for (topic, count) in &published {
        assert_eq!(recorded(&inspection, topic), *count, "topic {topic}");
        assert_eq!(inspection["lost"][topic], 0, "topic {topic}");
    }
    assert!(leftovers(&name).is_empty());
}

/// A realtime run at 1 kHz whose recorder is stopped for 0.6 s: its 16-sample buffers overflow.
fn lossy_realtime_run(name: &str, file: &std::path::Path, extra: &[&str]) -> (i32, String) {
    let mut run = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}")])
        .args([
            "--set",
            "pipeline.clock=realtime",
            "--set",
            "sim.rate_hz=1000",
        ])
        .args(["--set", "sim.physics_hz=2000", "--set", "bus.buffer=16"])
        .args(["--set", "sim.episode.timeout_frames=400", "--episodes", "8"])
        .args(["--record", file.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_up(name, &["recorder", "sim"]);
    wait_for_a_chunk(file);
    let recorder = pids_of(name, Some("recorder"))[0];
    signal(recorder, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(600));
    signal(recorder, libc::SIGCONT);
    let status = wait_exit(&mut run, Duration::from_secs(60));
    let (_, err) = output_of(&mut run);
    (status.code().unwrap_or(-1), err)
}

#[test]
fn realtime_drops_are_counted_per_topic_written_into_the_file_and_fail_the_run_unless_allowed() {
    let name = unique("drops");
    let dir = scratch(&name);
    let file = dir.join("lossy.mcap");
    let (code, err) = lossy_realtime_run(&name, &file, &[]);
    assert_eq!(code, 4, "a lossy recording fails the run: {err}");
    assert!(err.contains("lost") && err.contains("sensors"), "{err}");
    // The recorder node's own warning (tracing, initialised in every engram process).
    assert!(
        err.contains("WARN") && err.contains("messages lost on the bus (buffer full)"),
        "{err}"
    );

    // The file says so, and inspect shows it (and exits 4).
    let inspection = inspect(&file);
    let lost = &inspection["lost"];
    let total: u64 = lost
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert!(total > 0, "{inspection}");
    assert!(lost["sensors"].as_u64().unwrap() > 0, "{lost}");
    let text = engram().arg("inspect").arg(&file).output().unwrap();
    assert_eq!(text.status.code(), Some(4));
    assert!(String::from_utf8_lossy(&text.stdout).contains("LOST while recording"));

    // --allow-drops accepts them (still reported).
    let (code, err) = lossy_realtime_run(&name, &file, &["--allow-drops"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("--allow-drops"), "{err}");
    assert!(leftovers(&name).is_empty());
}
