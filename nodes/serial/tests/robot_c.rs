//! The C reference robot side (`robot-c/`, compiled by build.rs with the `cc` crate's compiler)
//! against this crate: its self-test, then a C robot on stdin/stdout that decodes what the Rust
//! side encodes and encodes what the Rust side decodes.

use std::io::Write;
use std::process::{Command, Stdio};

use engram_serial::{Decoder, Message, MotorCommand, SensorFrame};

#[test]
fn the_c_selftest_passes() {
    let out = Command::new(env!("ROBOT_C_SELFTEST")).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn frames(msgs: &[Message]) -> Vec<SensorFrame> {
    msgs.iter()
        .filter_map(|m| match m {
            Message::Sensors(f) => Some(f.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn rust_and_c_understand_each_other_both_ways() {
    let mut input = Vec::new();
    input.extend_from_slice(b"\x01\x02garbage\x00");
    Message::Connect.encode(&mut input);
    for i in 0..3u32 {
        Message::Motor(MotorCommand {
            seq: 10 + i,
            behavior: i as u8,
            left: 0.1 * i as f32,
            right: -0.05,
        })
        .encode(&mut input);
    }
    // A damaged command (bad CRC): the C side must skip it.
    let mut bad = Message::Motor(MotorCommand::default()).to_wire();
    bad[4] ^= 0x10;
    if bad[4] == 0 {
        bad[4] = 1;
    }
    input.extend_from_slice(&bad);
    // A message of the previous version.
    let mut v2 = Message::Stop.payload();
    v2[0] = engram_serial::protocol::PREVIOUS_VERSION;
    let n = v2.len();
    let crc = crc32fast_hash(&v2[..n - 4]);
    v2[n - 4..].copy_from_slice(&crc.to_le_bytes());
    engram_serial::cobs::encode(&v2, &mut input);
    input.push(0);
    Message::Episode { episode: 3 }.encode(&mut input);
    // Repeated (the host's ack never came): acknowledged again, no second reset.
    Message::Episode { episode: 3 }.encode(&mut input);
    Message::Stop.encode(&mut input);

    let mut child = Command::new(env!("ROBOT_C_STDIO"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(&input).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());

    let mut d = Decoder::new();
    let mut msgs = Vec::new();
    d.push(&out.stdout, &mut msgs);
    assert_eq!(d.counters().skipped(), 0, "every C frame is valid");
    let Message::Hello(h) = &msgs[0] else {
        panic!("first a hello: {msgs:?}")
    };
    assert_eq!(h.rate_hz, 5.0);
    let names: Vec<_> = h.sensors.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["a", "b", "c", "d", "e"]);
    assert_eq!((h.sensors[2].min, h.sensors[2].max), (2.0, 3.0));

    let acks: Vec<usize> = msgs
        .iter()
        .enumerate()
        .filter(|(_, m)| **m == Message::EpisodeAck { episode: 3 })
        .map(|(i, _)| i)
        .collect();
    assert_eq!(acks.len(), 2, "{msgs:?}");
    for i in acks {
        // Each ack comes before the frame that answers its request.
        assert!(
            matches!(&msgs[i + 1], Message::Sensors(f) if f.seq == 3),
            "{msgs:?}"
        );
    }
    let f = frames(&msgs);
    assert_eq!(f.len(), 3 + 2 + 1 + 1, "{f:?}");
    // Each motor-answering frame is followed by the C robot's decision at it.
    let decisions: Vec<(usize, engram_serial::RobotDecision)> = msgs
        .iter()
        .enumerate()
        .filter_map(|(i, m)| match m {
            Message::Decision(d) => Some((i, *d)),
            _ => None,
        })
        .collect();
    assert_eq!(decisions.len(), 3, "{msgs:?}");
    for (k, (i, d)) in decisions.iter().enumerate() {
        assert!(matches!(&msgs[i - 1], Message::Sensors(fr) if fr.seq == d.seq));
        assert_eq!(d.seq, 11 + k as u32);
        assert_eq!(
            (d.behavior, d.decision, d.feasible),
            (k as u8, k % 2 == 1, 5)
        );
        assert_eq!((d.left, d.right), (0.1 * k as f32, -0.05));
    }
    for (i, fr) in f[..3].iter().enumerate() {
        assert_eq!(fr.seq, 11 + i as u32);
        assert_eq!(fr.stamp_us, 1000 * fr.seq as u64);
        assert_eq!(fr.values[0], 0.1 * i as f32);
        assert_eq!(fr.values[1], -0.05);
        assert_eq!(fr.values[2], i as f32);
        assert_eq!(fr.odometry.x, fr.values[0]);
    }
    assert_eq!(
        (f[3].seq, f[3].values[0], f[3].values[4]),
        (3, 3.0, 1.0),
        "reset"
    );
    assert_eq!((f[4].seq, f[4].values[4]), (3, 0.0), "a repeat: no reset");
    assert_eq!(f[5].seq, u32::MAX, "stop");
    // Garbage, the damaged command and the version-1 stop: three skipped; 7 decoded.
    assert_eq!(f[6].seq, u32::MAX - 1);
    assert_eq!((f[6].values[0], f[6].values[1]), (7.0, 3.0));
}

fn crc32fast_hash(b: &[u8]) -> u32 {
    // The IEEE CRC-32 the protocol uses, bitwise (the same as the C side's).
    let mut crc = 0xFFFF_FFFFu32;
    for &x in b {
        crc ^= x as u32;
        for _ in 0..8 {
            crc = (crc >> 1) ^ (0xEDB8_8320 & (0u32.wrapping_sub(crc & 1)));
        }
    }
    !crc
}
