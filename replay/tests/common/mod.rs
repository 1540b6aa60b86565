//! Sessions with known contents, shared by the replay tests.
#![allow(dead_code)]

use std::io::Cursor;

use engram_bus::schema::Message;
use engram_bus::{ActionValues, EpisodeEvent, EventHeader, MotorCommand, Odometry, SensorHeader};
use engram_recorder::{SessionMetadata, SessionOptions, SessionWriter};
use engram_replay::{Ending, Item, ReadOptions, SessionReader};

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

/// A path in the temp dir unique to this process and `name`.
pub fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("engram-test-{}-{name}", std::process::id()))
}
