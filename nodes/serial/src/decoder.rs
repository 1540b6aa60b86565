//! [`Decoder`]: bytes in, [`Message`]s out, with a count of everything it skipped. Sans-io: it
//! never reads, so the serial port, the TCP socket, the emulator and the tests all feed it the
//! same way, and no byte stream can make it panic or grow without bound (property-tested).

use serde::{Deserialize, Serialize};

use crate::cobs;
use crate::protocol::{FrameFault, Message, MAX_FRAME};

/// What a decoder took and skipped. Every skipped frame is counted once, under its first fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DecodeCounters {
    /// Whole, valid messages decoded.
    pub messages: u64,
    /// Bytes of skipped frames (garbage, damaged or foreign frames).
    pub garbage_bytes: u64,
    /// Frames that were not valid COBS.
    pub bad_cobs: u64,
    /// Frames whose CRC did not match.
    pub bad_crc: u64,
    /// Frames shorter than their type needs.
    pub short: u64,
    /// Frames of another protocol version.
    pub wrong_version: u64,
    /// The version of the last such frame (0: none seen).
    pub last_wrong_version: u8,
    /// Frames of an unknown type.
    pub unknown_type: u64,
    /// Frames with fields out of range.
    pub invalid: u64,
    /// Frames longer than the protocol allows (cut at [`MAX_FRAME`] bytes).
    pub oversized: u64,
}

impl DecodeCounters {
    /// Frames skipped for any reason.
    pub fn skipped(&self) -> u64 {
        self.bad_cobs
            + self.bad_crc
            + self.short
            + self.wrong_version
            + self.unknown_type
            + self.invalid
            + self.oversized
    }

    fn fault(&mut self, f: FrameFault, bytes: usize) {
        self.garbage_bytes += bytes as u64;
        match f {
            FrameFault::Cobs => self.bad_cobs += 1,
            FrameFault::Short => self.short += 1,
            FrameFault::Crc => self.bad_crc += 1,
            FrameFault::Version(v) => {
                self.wrong_version += 1;
                self.last_wrong_version = v;
            }
            FrameFault::UnknownType(_) => self.unknown_type += 1,
            FrameFault::Invalid => self.invalid += 1,
            FrameFault::Oversized => self.oversized += 1,
        }
    }
}

/// The streaming decoder: holds at most [`MAX_FRAME`] bytes of a frame in progress.
#[derive(Debug, Default)]
pub struct Decoder {
    frame: Vec<u8>,
    /// Bytes dropped from the frame in progress after it outgrew [`MAX_FRAME`].
    overflow: usize,
    payload: Vec<u8>,
    counters: DecodeCounters,
}

impl Decoder {
    /// A decoder at the start of a stream.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes `bytes`, appends the messages they complete to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<Message>) {
        for &b in bytes {
            if b != 0 {
                if self.frame.len() < MAX_FRAME {
                    self.frame.push(b);
                } else {
                    self.overflow += 1;
                }
                continue;
            }
            // A delimiter: an empty frame is a sender's resync marker, not a fault.
            if self.overflow > 0 {
                self.counters
                    .fault(FrameFault::Oversized, self.frame.len() + self.overflow);
            } else if !self.frame.is_empty() {
                match self.decode_frame() {
                    Ok(m) => {
                        self.counters.messages += 1;
                        out.push(m);
                    }
                    Err(f) => self.counters.fault(f, self.frame.len()),
                }
            }
            self.frame.clear();
            self.overflow = 0;
        }
    }

    fn decode_frame(&mut self) -> Result<Message, FrameFault> {
        cobs::decode(&self.frame, &mut self.payload).ok_or(FrameFault::Cobs)?;
        Message::from_payload(&self.payload)
    }

    /// Forgets a frame in progress (the link was reopened: its bytes belong to a dead stream).
    pub fn reset(&mut self) {
        self.frame.clear();
        self.overflow = 0;
    }

    /// What was taken and skipped so far.
    pub fn counters(&self) -> &DecodeCounters {
        &self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::tests::hello;
    use crate::protocol::{MotorCommand, SensorFrame, WireOdometry, PROTOCOL_VERSION};
    use proptest::prelude::*;

    fn frame(seq: u32, n: usize) -> Message {
        Message::Sensors(SensorFrame {
            seq,
            stamp_us: seq as u64 * 200_000,
            values: (0..n).map(|i| i as f32 * 0.25).collect(),
            odometry: WireOdometry {
                x: 1.0,
                theta: -0.5,
                ..Default::default()
            },
        })
    }

    fn decode_all(bytes: &[u8]) -> (Vec<Message>, DecodeCounters) {
        let mut d = Decoder::new();
        let mut out = Vec::new();
        d.push(bytes, &mut out);
        (out, *d.counters())
    }

    #[test]
    fn garbage_between_frames_is_counted_and_skipped() {
        let mut wire = b"\x13\x37garbage\x00".to_vec();
        frame(1, 5).encode(&mut wire);
        wire.extend_from_slice(&[0xff; 40]);
        wire.push(0);
        Message::Stop.encode(&mut wire);
        let (msgs, c) = decode_all(&wire);
        assert_eq!(msgs, vec![frame(1, 5), Message::Stop]);
        assert_eq!(c.messages, 2);
        assert_eq!(c.skipped(), 2);
        assert_eq!(c.garbage_bytes, 9 + 40);
    }

    #[test]
    fn a_flipped_bit_is_a_bad_crc() {
        let mut wire = frame(3, 5).to_wire();
        wire[10] ^= 0x01;
        if wire[10] == 0 {
            wire[10] = 0x80;
        }
        let (msgs, c) = decode_all(&wire);
        assert!(msgs.is_empty());
        assert_eq!((c.bad_crc + c.bad_cobs, c.messages), (1, 0));
    }

    #[test]
    fn a_cut_frame_is_short() {
        // A frame cut before its end by a delimiter (the link dropped bytes).
        let mut p = Message::Motor(MotorCommand::default()).payload();
        p.truncate(8);
        let crc = crc32fast::hash(&p);
        p.extend_from_slice(&crc.to_le_bytes());
        let mut wire = Vec::new();
        cobs::encode(&p, &mut wire);
        wire.push(0);
        let (msgs, c) = decode_all(&wire);
        assert!(msgs.is_empty());
        assert_eq!(c.short, 1);
    }

    #[test]
    fn another_version_is_counted_with_its_number() {
        let mut p = Message::Connect.payload();
        p[0] = PROTOCOL_VERSION + 1;
        let n = p.len();
        let crc = crc32fast::hash(&p[..n - 4]);
        p[n - 4..].copy_from_slice(&crc.to_le_bytes());
        let mut wire = Vec::new();
        cobs::encode(&p, &mut wire);
        wire.push(0);
        let (_, c) = decode_all(&wire);
        assert_eq!(
            (c.wrong_version, c.last_wrong_version),
            (1, PROTOCOL_VERSION + 1)
        );
    }

    #[test]
    fn an_endless_frame_is_cut_and_the_next_one_decodes() {
        let mut wire = vec![0x42; MAX_FRAME * 3];
        wire.push(0);
        Message::Hello(hello(5)).encode(&mut wire);
        let (msgs, c) = decode_all(&wire);
        assert_eq!(msgs, vec![Message::Hello(hello(5))]);
        assert_eq!(c.oversized, 1);
        assert_eq!(c.garbage_bytes, (MAX_FRAME * 3) as u64);
    }

    fn any_message() -> impl Strategy<Value = Message> {
        let f = any::<f32>();
        prop_oneof![
            Just(Message::Connect),
            Just(Message::Stop),
            any::<u32>().prop_map(|episode| Message::Episode { episode }),
            any::<u32>().prop_map(|episode| Message::EpisodeAck { episode }),
            (any::<u32>(), any::<u8>(), any::<bool>(), any::<u32>(), f, f).prop_map(
                |(seq, behavior, decision, feasible, left, right)| {
                    Message::Decision(crate::protocol::RobotDecision {
                        seq,
                        behavior,
                        decision,
                        feasible,
                        left,
                        right,
                    })
                }
            ),
            (any::<u32>(), any::<u8>(), f, f).prop_map(|(seq, behavior, left, right)| {
                Message::Motor(MotorCommand {
                    seq,
                    behavior,
                    left,
                    right,
                })
            }),
            (
                any::<u32>(),
                any::<u64>(),
                proptest::collection::vec(-1e3f32..1e3, 1..=64)
            )
                .prop_map(|(seq, stamp_us, values)| Message::Sensors(SensorFrame {
                    seq,
                    stamp_us,
                    values,
                    odometry: WireOdometry::default(),
                })),
            (1usize..=64).prop_map(|n| Message::Hello(hello(n))),
        ]
    }

    fn same(a: &Message, b: &Message) -> bool {
        // NaN != NaN: compare motor commands by their bits.
        match (a, b) {
            (Message::Motor(x), Message::Motor(y)) => {
                (x.seq, x.behavior, x.left.to_bits(), x.right.to_bits())
                    == (y.seq, y.behavior, y.left.to_bits(), y.right.to_bits())
            }
            (Message::Decision(x), Message::Decision(y)) => {
                (x.seq, x.behavior, x.decision, x.feasible)
                    == (y.seq, y.behavior, y.decision, y.feasible)
                    && (x.left.to_bits(), x.right.to_bits())
                        == (y.left.to_bits(), y.right.to_bits())
            }
            _ => a == b,
        }
    }

    proptest! {
        #[test]
        fn messages_round_trip_whatever_the_chunking(
            msgs in proptest::collection::vec(any_message(), 1..20),
            chunk in 1usize..64,
        ) {
            let mut wire = Vec::new();
            for m in &msgs {
                m.encode(&mut wire);
            }
            let mut d = Decoder::new();
            let mut out = Vec::new();
            for c in wire.chunks(chunk) {
                d.push(c, &mut out);
            }
            prop_assert_eq!(out.len(), msgs.len());
            for (a, b) in out.iter().zip(&msgs) {
                prop_assert!(same(a, b), "{:?} != {:?}", a, b);
            }
            prop_assert_eq!(d.counters().skipped(), 0);
        }

        #[test]
        fn no_byte_stream_panics_the_decoder_or_grows_it(
            bytes in proptest::collection::vec(any::<u8>(), 0..8000),
        ) {
            let mut d = Decoder::new();
            let mut out = Vec::new();
            d.push(&bytes, &mut out);
            prop_assert!(d.frame.len() <= MAX_FRAME);
        }

        #[test]
        fn a_valid_frame_after_any_garbage_and_a_delimiter_decodes(
            garbage in proptest::collection::vec(any::<u8>(), 0..3000),
            seq in any::<u32>(),
        ) {
            let mut wire = garbage;
            wire.push(0);
            frame(seq, 5).encode(&mut wire);
            let (msgs, _) = decode_all(&wire);
            prop_assert_eq!(msgs.last(), Some(&frame(seq, 5)));
        }

        #[test]
        fn corrupted_streams_never_yield_a_message_that_was_not_sent(
            msgs in proptest::collection::vec(any_message(), 1..8),
            flips in proptest::collection::vec((any::<usize>(), 1u8..=255), 1..4),
        ) {
            let mut wire = Vec::new();
            for m in &msgs {
                m.encode(&mut wire);
            }
            for (at, x) in flips {
                let i = at % wire.len();
                wire[i] ^= x;
            }
            let (out, _) = decode_all(&wire);
            // CRC-32 catches every 1–3 byte corruption of these short frames in practice; a
            // decoded message must be one that was sent.
            for m in &out {
                prop_assert!(msgs.iter().any(|s| same(s, m)), "{:?} was never sent", m);
            }
        }
    }
}
