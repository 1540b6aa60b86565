//! A recorder killed with SIGKILL mid-session: every chunk it completed reads back, and
//! `recover` makes a complete file that the Python readers accept.
//!
//! The child is this test binary itself, re-run on `kill9_child_writer` with `ENGRAM_KILL9_OUT`
//! set: it writes a session slowly through `SessionWriter` and prints each chunk it completes.

mod common;
#[path = "../../tests/common/skip.rs"]
mod skip;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use engram_recorder::{SessionOptions, SessionWriter};
use engram_replay::{recover, Ending, SessionReader};

const CHILD_ENV: &str = "ENGRAM_KILL9_OUT";

#[test]
fn kill9_child_writer() {
    let Some(out) = std::env::var_os(CHILD_ENV) else {
        return; // Only does something as the child of the test below.
    };
    let msgs = common::messages(40, 50);
    let mut w = SessionWriter::create(
        std::path::Path::new(&out),
        SessionOptions::default().with_flush_interval(Duration::from_millis(40)),
    )
    .unwrap();
    let stdout = std::io::stdout();
    for (i, m) in msgs.iter().enumerate() {
        w.write_message(m).unwrap();
        if w.until_flush().is_none() {
            // A chunk was just closed and flushed: messages 0..=i are on disk.
            let mut lock = stdout.lock();
            writeln!(lock, "flushed {}", i + 1).unwrap();
            lock.flush().unwrap();
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    panic!("the parent should have killed this process by now");
}

#[test]
fn a_killed_recorder_leaves_its_complete_chunks_and_recover_makes_a_whole_file() {
    let dir = common::temp_dir();
    let path = dir.path().join("kill9.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "kill9_child_writer",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if let Some(n) = line.strip_prefix("flushed ") {
                let _ = tx.send(n.trim().parse::<usize>().unwrap());
            }
        }
    });
    // Let it write for a while (several chunks), then kill it without warning.
    let start = Instant::now();
    let mut flushed = 0;
    let mut flushes = 0;
    while start.elapsed() < Duration::from_secs(30)
        && (flushes < 8 || start.elapsed() < Duration::from_millis(700))
    {
        if let Ok(n) = rx.recv_timeout(Duration::from_millis(50)) {
            flushed = n;
            flushes += 1;
        }
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success(), "the child was killed");
    // Flush reports that raced with the kill are still on disk.
    while let Ok(n) = rx.try_recv() {
        flushed = n;
    }
    assert!(flushes >= 8, "the child flushed {flushes} chunks");

    let msgs = common::messages(40, 50);
    let mut reader = SessionReader::open(&path).unwrap();
    let mut read = Vec::new();
    for item in reader.by_ref() {
        if let engram_replay::Item::Message(m) = item.unwrap() {
            read.push(
                engram_bus::schema::Message::decode(m.channel.engram.unwrap(), &m.data).unwrap(),
            );
        }
    }
    match reader.ending() {
        Some(Ending::Damaged {
            truncated: true, ..
        }) => {}
        other => panic!("a killed recording ends truncated, got {other:?}"),
    }
    assert!(
        read.len() >= flushed,
        "read {} messages, {flushed} were flushed",
        read.len()
    );
    assert!(read.len() < msgs.len());
    assert_eq!(
        &read[..],
        &msgs[..read.len()],
        "what reads back is exactly the start of the session"
    );

    let inspection = engram_replay::inspect(&path).unwrap();
    assert_eq!(inspection.status, "damaged");
    assert_eq!(inspection.messages, read.len() as u64);

    let fixed = dir.path().join("kill9.recovered.mcap");
    let summary = recover(&path, &fixed).unwrap();
    assert_eq!(summary.total_messages(), read.len() as u64);
    assert!(summary.damage.is_some());
    let (items, ending) = engram_replay::read_all(&fixed).unwrap();
    assert_eq!(ending, Ending::Complete);
    let recovered: Vec<_> = items
        .iter()
        .filter_map(|i| match i {
            engram_replay::Item::Message(m) => Some(
                engram_bus::schema::Message::decode(m.channel.engram.unwrap(), &m.data).unwrap(),
            ),
            _ => None,
        })
        .collect();
    assert_eq!(recovered, read);
    // The mcap crate's indexed reader accepts it too.
    let bytes = std::fs::read(&fixed).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "the copy has a summary"
    );

    if let Some(python) = common::python() {
        common::check_with_python(&python, &fixed, &read, serde_json::json!({}));
    } else {
        skip::skip(
            "the Python readers' check of a recovered file",
            "ENGRAM_PYTHON is not set",
            "eval \"$(.ci/python-venv)\"",
        );
    }
}
