//! Sessions with known contents, shared by the replay tests.
#![allow(dead_code)]

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::process::Command;

use engram_bus::schema::Message;
use engram_bus::{ActionValues, EpisodeEvent, EventHeader, MotorCommand, Odometry, SensorHeader};
use engram_recorder::{SessionMetadata, SessionOptions, SessionWriter};
use engram_replay::{message_to_json, Ending, Item, ReadOptions, SessionReader};
use serde_json::json;

/// The messages of a small T-maze-like session: `episodes` episodes of `frames` frames, an ARAVQ
/// event every 5 frames, each episode ending with a reward.
pub fn messages(episodes: u32, frames: u64) -> Vec<Message> {
    let mut out = Vec::new();
    let mut seq = 0u64;
    for ep in 0..episodes {
        let cue = ep % 2;
        for k in 0..frames {
            let stamp_ns = seq * 200_000_000 + 12_345;
            if k == 0 {
                out.push(Message::Episode(EpisodeEvent {
                    seq,
                    stamp_ns,
                    episode: ep,
                    kind: 0,
                    outcome: 0,
                    cue,
                    reward: 0.0,
                    frames: 0,
                }));
            }
            let values = vec![0.1 * k as f32, 0.25, 0.5 + ep as f32, 0.75, cue as f32];
            out.push(Message::Sensors {
                header: SensorHeader {
                    seq,
                    stamp_ns,
                    episode: ep,
                    len: 5,
                },
                values,
            });
            out.push(Message::Odometry(Odometry {
                seq,
                stamp_ns,
                episode: ep,
                _reserved: 0,
                x: k as f64 * 0.01,
                y: -(k as f64) * 0.001,
                theta: 0.1,
                v: 0.2,
                omega: -0.05,
            }));
            let is_event = (k % 5 == 0) as u8;
            let winner = ((k / 5) % 3) as i32;
            out.push(Message::Events {
                header: EventHeader {
                    seq,
                    stamp_ns,
                    episode: ep,
                    winner,
                    model_count: 3,
                    is_event,
                    stable: 1,
                    allocated: (seq == 0) as u8,
                    _reserved: 0,
                    len: 2,
                    _reserved2: 0,
                },
                model_vector: vec![winner as f32 * 0.5, 1.0 - winner as f32 * 0.25],
            });
            if is_event == 1 {
                out.push(Message::Actions(ActionValues {
                    seq,
                    stamp_ns,
                    episode: ep,
                    action: (k / 5 % 3) as u32,
                    n_actions: 3,
                    _reserved: 0,
                    values: [0.5, -0.25, 0.125, 0.0, 0.0, 0.0, 0.0, 0.0],
                }));
            }
            out.push(Message::Motor(MotorCommand {
                seq,
                stamp_ns,
                episode: ep,
                behavior: (k / 5 % 3) as u32,
                feasible_mask: 0b101,
                decision: is_event as u32,
                left: 0.3,
                right: -0.3,
            }));
            if k == frames - 1 {
                let correct = ep % 3 != 2;
                out.push(Message::Episode(EpisodeEvent {
                    seq,
                    stamp_ns,
                    episode: ep,
                    kind: 1,
                    outcome: if correct { 1 } else { 2 },
                    cue,
                    reward: if correct { 1.0 } else { -0.5 },
                    frames: frames as u32,
                }));
            }
            seq += 1;
        }
    }
    out
}

/// Writes `msgs` into an in-memory session, closing a chunk after every `flush_every` messages.
pub fn session_bytes(msgs: &[Message], flush_every: usize) -> Vec<u8> {
    let mut meta = SessionMetadata {
        pipeline: "fixture".into(),
        config: "[pipeline]\nname = \"fixture\"\n".into(),
        ..Default::default()
    };
    meta.aravq.insert("delta".into(), "0.3".into());
    meta.aravq.insert("epsilon".into(), "0.8".into());
    let mut w = SessionWriter::new(
        Cursor::new(Vec::new()),
        "<memory>".into(),
        SessionOptions::default().with_metadata(meta),
    )
    .unwrap();
    for (i, m) in msgs.iter().enumerate() {
        w.write_message(m).unwrap();
        if (i + 1) % flush_every == 0 {
            w.flush().unwrap();
        }
    }
    w.into_inner().unwrap().into_inner()
}

/// Reads `bytes` with the engram reader: decoded messages and how reading ended.
pub fn read_bytes(bytes: &[u8]) -> (Vec<Message>, Option<Ending>) {
    let mut r = SessionReader::new(
        Cursor::new(bytes),
        "<memory>".into(),
        ReadOptions {
            max_record_len: bytes.len() as u64,
            ..Default::default()
        },
    );
    let mut out = Vec::new();
    for item in r.by_ref() {
        if let Item::Message(m) = item.unwrap() {
            out.push(Message::decode(m.channel.engram.unwrap(), &m.data).unwrap());
        }
    }
    (out, r.ending().cloned())
}

/// A new temporary directory for a test's files, removed with everything in it when the test
/// ends, also when it fails.
pub fn temp_dir() -> tempfile::TempDir {
    tempfile::TempDir::with_prefix("engram-test-").expect("create a temporary directory")
}

/// The interpreter to use, if configured.
pub fn python() -> Option<PathBuf> {
    std::env::var_os("ENGRAM_PYTHON").map(PathBuf::from)
}

/// Writes EXPECTED.json for `msgs` beside `session` and runs the checker on it.
pub fn check_with_python(
    python: &Path,
    session: &Path,
    msgs: &[Message],
    metadata: serde_json::Value,
) {
    let expected = json!({
        "messages": msgs.iter().map(|m| json!({
            "topic": m.topic().mcap_topic(),
            "log_time": m.stamp_ns(),
            "msg": message_to_json(m),
        })).collect::<Vec<_>>(),
        "metadata": metadata,
    });
    let expected_path = session.with_extension("expected.json");
    std::fs::write(
        &expected_path,
        serde_json::to_vec_pretty(&expected).unwrap(),
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/check_session.py");
    let out = Command::new(python)
        .arg(&script)
        .arg(session)
        .arg(&expected_path)
        .output()
        .expect("run the Python checker");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}{stderr}");
    assert!(
        out.status.success(),
        "Python readers disagree:\n{stdout}\n{stderr}"
    );
    assert_eq!(
        stdout.matches("all equal to what was published").count(),
        3,
        "{stdout}"
    );
    std::fs::remove_file(&expected_path).ok();
}
