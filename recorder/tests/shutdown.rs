//! SIGTERM and SIGINT stop a recorder process cleanly: the file it leaves is complete.
//!
//! The recorder process is this test binary, re-run on `recorder_child` with `ENGRAM_REC_CHILD`
//! set to `<pipeline> <path>`.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::Duration;

use engram_bus::{topics, Bus, SensorHeader};
use engram_recorder::{run_recorder, RecorderOptions, StopReason};

const CHILD_ENV: &str = "ENGRAM_REC_CHILD";

#[test]
fn recorder_child() {
    let Ok(args) = std::env::var(CHILD_ENV) else {
        return; // Only does something as the child of the tests below.
    };
    let (pipeline, path) = args.split_once(' ').unwrap();
    let mut options = RecorderOptions::new(pipeline, path);
    options.on_ready = Some(Arc::new(|| println!("ready")));
    // A watchdog: the child never outlives a failed parent by long.
    options.max_duration = Some(Duration::from_secs(60));
    let summary = run_recorder(options).unwrap();
    assert_eq!(summary.stopped_by, StopReason::Shutdown);
    println!("recorded {}", summary.total_messages());
}

fn stops_cleanly_on(signal: &str) {
    let pipeline = format!("sig{}{}", signal.to_lowercase(), std::process::id());
    let dir = tempfile::TempDir::with_prefix("engram-test-").unwrap();
    let path = dir.path().join(format!("{pipeline}.mcap"));
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "recorder_child",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, format!("{pipeline} {}", path.display()))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    loop {
        let line = lines.next().expect("child output").unwrap();
        // libtest prints "test recorder_child ... " first, on the same line.
        if line.trim_end().ends_with("ready") {
            break;
        }
    }
    let bus = Bus::open(&pipeline, "publisher").unwrap();
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .publisher(5)
        .unwrap();
    for seq in 0..50 {
        sensors
            .send(
                &SensorHeader {
                    seq,
                    stamp_ns: seq,
                    episode: 0,
                    len: 2,
                },
                &[1.0, 2.0],
            )
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(200));
    let status = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(status.success());
    let status = child.wait().unwrap();
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    assert!(status.success(), "child exit {status:?}: {rest:?}");
    assert!(
        rest.iter().any(|l| l.trim_end().ends_with("recorded 50")),
        "{rest:?}"
    );
    // The file is complete: the mcap crate finds its summary and every message.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    assert_eq!(summary.stats.unwrap().message_count, 50);
}

#[test]
fn sigterm_finishes_the_file() {
    stops_cleanly_on("TERM");
}

#[test]
fn sigint_finishes_the_file() {
    stops_cleanly_on("INT");
}
