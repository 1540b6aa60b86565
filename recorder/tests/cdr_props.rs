//! Property tests of the CDR encoding in `engram_bus::schema` (kept here: the recorder is what
//! depends on them, and the bus crate has no proptest).

use engram_bus::schema::{Channel, Message};
use engram_bus::{
    ActionValues, EpisodeEvent, EventHeader, MotorCommand, Odometry, SensorHeader, MAX_ACTIONS,
};
use proptest::prelude::*;

// Stamps up to i32::MAX seconds: what builtin_interfaces/Time carries.
fn stamp() -> impl Strategy<Value = u64> {
    0..=(i32::MAX as u64 * 1_000_000_000 + 999_999_999)
}

fn message() -> impl Strategy<Value = Message> {
    let sensors = (
        any::<u64>(),
        stamp(),
        any::<u32>(),
        prop::collection::vec(any::<f32>(), 0..40),
    )
        .prop_map(|(seq, stamp_ns, episode, values)| Message::Sensors {
            header: SensorHeader {
                seq,
                stamp_ns,
                episode,
                len: values.len() as u32,
            },
            values,
        });
    let odometry = (any::<u64>(), stamp(), any::<u32>(), any::<[f64; 5]>()).prop_map(
        |(seq, stamp_ns, episode, [x, y, theta, v, omega])| {
            Message::Odometry(Odometry {
                seq,
                stamp_ns,
                episode,
                _reserved: 0,
                x,
                y,
                theta,
                v,
                omega,
            })
        },
    );
    let events = (
        any::<u64>(),
        stamp(),
        any::<u32>(),
        any::<i32>(),
        any::<u32>(),
        any::<[bool; 3]>(),
        prop::collection::vec(any::<f32>(), 0..12),
    )
        .prop_map(
            |(seq, stamp_ns, episode, winner, model_count, [e, s, a], model_vector)| {
                Message::Events {
                    header: EventHeader {
                        seq,
                        stamp_ns,
                        episode,
                        winner,
                        model_count,
                        is_event: e as u8,
                        stable: s as u8,
                        allocated: a as u8,
                        _reserved: 0,
                        len: model_vector.len() as u32,
                        _reserved2: 0,
                    },
                    model_vector,
                }
            },
        );
    let actions = (
        any::<u64>(),
        stamp(),
        any::<u32>(),
        any::<u32>(),
        prop::collection::vec(any::<f32>(), 0..=MAX_ACTIONS),
    )
        .prop_map(|(seq, stamp_ns, episode, action, list)| {
            let mut values = [0.0; MAX_ACTIONS];
            values[..list.len()].copy_from_slice(&list);
            Message::Actions(ActionValues {
                seq,
                stamp_ns,
                episode,
                action,
                n_actions: list.len() as u32,
                _reserved: 0,
                values,
            })
        });
    let motor = (
        any::<u64>(),
        stamp(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<bool>(),
        any::<f32>(),
        any::<f32>(),
    )
        .prop_map(
            |(seq, stamp_ns, episode, behavior, feasible_mask, d, left, right)| {
                Message::Motor(MotorCommand {
                    seq,
                    stamp_ns,
                    episode,
                    behavior,
                    feasible_mask,
                    decision: d as u32,
                    left,
                    right,
                })
            },
        );
    let episode = (
        any::<u64>(),
        stamp(),
        any::<u32>(),
        any::<u8>(),
        any::<u8>(),
        any::<u32>(),
        any::<f32>(),
        any::<u32>(),
    )
        .prop_map(
            |(seq, stamp_ns, episode, kind, outcome, cue, reward, frames)| {
                Message::Episode(EpisodeEvent {
                    seq,
                    stamp_ns,
                    episode,
                    kind: kind as u32,
                    outcome: outcome as u32,
                    cue,
                    reward,
                    frames,
                })
            },
        );
    prop_oneof![sensors, odometry, events, actions, motor, episode]
}

/// Bitwise equality, so NaN payloads count as equal to themselves.
fn same(a: &Message, b: &Message) -> bool {
    format!("{a:?}") == format!("{b:?}") && {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        a.encode(&mut x).unwrap();
        b.encode(&mut y).unwrap();
        x == y
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_message_round_trips(m in message()) {
        let mut bytes = Vec::new();
        m.encode(&mut bytes).unwrap();
        prop_assert_eq!(&bytes[..4], &[0u8, 1, 0, 0][..]);
        let back = Message::decode(m.topic(), &bytes).unwrap();
        prop_assert!(same(&m, &back), "{:?} != {:?}", m, back);
    }

    #[test]
    fn decoding_garbage_never_panics(topic in 0usize..6, bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let _ = Message::decode(Channel::ALL[topic], &bytes);
    }

    #[test]
    fn decoding_a_mutated_message_never_panics(m in message(), at in any::<prop::sample::Index>(), bit in 0u8..8, cut in any::<prop::sample::Index>()) {
        let mut bytes = Vec::new();
        m.encode(&mut bytes).unwrap();
        // A truncated message is refused. (Checked before the bit flip: a flip in a sequence
        // length can turn the bytes into a shorter, valid message, which a cut then leaves whole;
        // CI found one: `values` length 9 → 1.)
        let n = cut.index(bytes.len());
        prop_assert!(Message::decode(m.topic(), &bytes[..n]).is_err());
        let i = at.index(bytes.len());
        bytes[i] ^= 1 << bit;
        let _ = Message::decode(m.topic(), &bytes);
        let _ = Message::decode(m.topic(), &bytes[..n]);
    }
}
