use super::registry::SEPARATOR;
use super::*;
use crate::messages::*;

const NS_PER_SEC: u64 = 1_000_000_000;

fn sensors(seq: u64, values: &[f32]) -> Message {
    Message::Sensors {
        header: SensorHeader {
            seq,
            stamp_ns: seq * 200_000_000 + 7,
            episode: 2,
            len: values.len() as u32,
        },
        values: values.to_vec(),
    }
}

/// Writes a distinct value into every slot, as a decoder would: a message of any topic with
/// every recorded field set.
struct Fill(u32);

impl Visitor for Fill {
    fn field(&mut self, _: &'static str, slot: Slot<'_>) -> Result<(), SchemaError> {
        self.0 += 1;
        let k = self.0;
        match slot {
            Slot::Time(v) => *v = k as u64 * NS_PER_SEC + 17,
            Slot::Bool(v) => *v = (k % 2) as u8,
            Slot::BoolU32(v) => *v = k % 2,
            Slot::U8InU32(v) => *v = k % 256,
            Slot::I32(v) => *v = -(k as i32),
            Slot::U32(v) => *v = k * 1000,
            Slot::U64(v) => *v = k as u64 * (1 << 40),
            Slot::F32(v) => *v = k as f32 + 0.25,
            Slot::F64(v) => *v = k as f64 / 3.0,
            Slot::F32Prefix { values, len, .. } => {
                *len = values.len().min(3) as u32;
                for (i, x) in values.iter_mut().take(3).enumerate() {
                    *x = i as f32 - 0.5;
                }
            }
        }
        Ok(())
    }
}

/// A message of `ch` with every field set.
fn filled(ch: Channel) -> Message {
    struct Make;
    impl TopicFn for Make {
        type Output = Message;
        fn call<T: Topic>(self) -> Message {
            let mut m = T::default();
            m.visit(&mut Fill(0)).unwrap();
            let payload = if T::PAYLOAD.is_some() {
                vec![0.5, -1.0, 2.0, 1e-3]
            } else {
                Vec::new()
            };
            m.set_payload_len(payload.len() as u32);
            m.into_message(payload)
        }
    }
    ch.dispatch(Make)
}

/// The `(type, name)` of every field line of a `.msg` text (comments, blank lines and constants
/// skipped).
fn msg_fields(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#') && !l.contains('='))
        .map(|l| {
            let mut parts = l.split_whitespace();
            let ty = parts.next().unwrap().to_string();
            let name = parts.next().expect("a type and a name").to_string();
            assert!(parts.next().is_none(), "one field per line: {l:?}");
            (ty, name)
        })
        .collect()
}

#[test]
fn every_registered_topic_links_its_bus_type_back_to_it() {
    struct ChannelOf;
    impl TopicFn for ChannelOf {
        type Output = Channel;
        fn call<T: Topic>(self) -> Channel {
            T::CHANNEL
        }
    }
    for (i, ch) in Channel::ALL.into_iter().enumerate() {
        assert_eq!(ch.dispatch(ChannelOf), ch);
        assert_eq!(ch as usize, i, "ALL is in declaration order");
        assert_eq!(crate::topics::ALL[i], ch.name());
        assert_eq!(filled(ch).topic(), ch);
    }
}

#[test]
fn the_msg_text_of_every_topic_lists_exactly_its_recorded_fields() {
    struct Declared;
    impl TopicFn for Declared {
        type Output = Vec<(String, String)>;
        fn call<T: Topic>(self) -> Self::Output {
            struct Names(Vec<(String, String)>);
            impl Visitor for Names {
                fn field(&mut self, name: &'static str, slot: Slot<'_>) -> Result<(), SchemaError> {
                    self.0.push((slot.ros_type().to_string(), name.to_string()));
                    Ok(())
                }
            }
            let mut names = Names(Vec::new());
            T::default().visit(&mut names).unwrap();
            if let Some(p) = T::PAYLOAD {
                names.0.push(("float32[]".into(), p.into()));
            }
            names.0
        }
    }
    for ch in Channel::ALL {
        let declared = ch.dispatch(Declared);
        assert_eq!(msg_fields(ch.msg_definition()), declared, "{ch}");
        assert_eq!(
            declared[..3],
            [
                ("builtin_interfaces/Time".into(), "stamp".into()),
                ("uint64".into(), "seq".into()),
                ("uint32".into(), "episode".into())
            ],
            "{ch}: every message starts with stamp, seq, episode"
        );
        // The JSON view shows the same fields, in the same order.
        let view: Vec<&str> = filled(ch).fields().iter().map(|f| f.0).collect();
        let names: Vec<&str> = declared.iter().map(|f| f.1.as_str()).collect();
        assert_eq!(view, names, "{ch}");
    }
}

#[test]
fn every_registered_topic_round_trips_with_every_field_set() {
    for ch in Channel::ALL {
        let m = filled(ch);
        let mut out = Vec::new();
        m.encode(&mut out).unwrap();
        assert_eq!(Message::decode(ch, &out).unwrap(), m, "{ch}");
        // Every field set means every field matters: a flipped byte anywhere after the
        // encapsulation header changes the message or is refused, unless it is alignment
        // padding (written as 0, skipped when read).
        for i in 4..out.len() {
            let mut bad = out.clone();
            bad[i] ^= 0x01;
            if Message::decode(ch, &bad).ok() == Some(m.clone()) {
                assert_eq!(out[i], 0, "{ch} byte {i} is ignored but not padding");
            }
        }
    }
}

#[test]
fn the_view_holds_the_values_of_the_fields() {
    let m = filled(Channel::Events);
    let Message::Events {
        header,
        model_vector,
    } = &m
    else {
        unreachable!()
    };
    let f = m.fields();
    assert_eq!(
        f[0].1,
        FieldValue::Time {
            sec: (header.stamp_ns / NS_PER_SEC) as i32,
            nanosec: 17
        }
    );
    assert_eq!(f[3], ("winner", FieldValue::Signed(header.winner as i64)));
    assert_eq!(f[5], ("is_event", FieldValue::Bool(header.is_event != 0)));
    assert_eq!(
        f.last().unwrap(),
        &("model_vector", FieldValue::F32s(model_vector.clone()))
    );
}

/// The messages whose CDR bytes `testdata/cdr-v1.txt` holds, as recorded by engram before the
/// codec was derived from the field lists: recordings stay byte-identical.
fn golden_samples() -> Vec<Message> {
    let ev = |seq, stamp_ns, episode, winner, model_count, flags: [u8; 3], mv: Vec<f32>| {
        Message::Events {
            header: EventHeader {
                seq,
                stamp_ns,
                episode,
                winner,
                model_count,
                is_event: flags[0],
                stable: flags[1],
                allocated: flags[2],
                _reserved: 0,
                len: mv.len() as u32,
                _reserved2: 0,
            },
            model_vector: mv,
        }
    };
    let sh = |seq, stamp_ns, episode, values: Vec<f32>| Message::Sensors {
        header: SensorHeader {
            seq,
            stamp_ns,
            episode,
            len: values.len() as u32,
        },
        values,
    };
    let motor = |seq, stamp_ns, behavior, feasible_mask, decision, left, right| {
        Message::Motor(MotorCommand {
            seq,
            stamp_ns,
            episode: 1,
            behavior,
            feasible_mask,
            decision,
            left,
            right,
        })
    };
    let episode = |seq, stamp_ns, episode, kind, outcome, cue, reward, frames| {
        Message::Episode(EpisodeEvent {
            seq,
            stamp_ns,
            episode,
            kind,
            outcome,
            cue,
            reward,
            frames,
        })
    };
    vec![
        sh(4, 1_200_000_007, 2, vec![0.1, 0.2, -0.3, 0.4, 1.0]),
        sh(0, 0, 0, vec![]),
        Message::Odometry(Odometry {
            seq: 4,
            stamp_ns: 5,
            episode: 1,
            _reserved: 0,
            x: 1.5,
            y: -2.0,
            theta: 3.0,
            v: 0.1,
            omega: -0.2,
        }),
        ev(4, 5, 1, -1, 3, [1, 0, 1], vec![0.5, 0.25]),
        ev(9, 3_000_000_000, 7, 2, 4, [0, 1, 0], vec![]),
        Message::Actions(ActionValues {
            seq: 4,
            stamp_ns: 5,
            episode: 1,
            action: 2,
            n_actions: 3,
            _reserved: 0,
            values: [0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0],
        }),
        Message::Actions(ActionValues {
            seq: 5,
            stamp_ns: 6,
            episode: 1,
            ..Default::default()
        }),
        motor(9, 3_000_000_001, 2, 5, 1, 0.5, -0.5),
        motor(10, 3_200_000_001, 0, 7, 0, 0.1, 0.1),
        episode(4, 5, 1, 1, 2, u32::MAX, -0.5, 40),
        episode(0, 0, 0, 0, 0, 1, 0.0, 0),
    ]
}

#[test]
fn the_cdr_bytes_are_those_engram_always_recorded() {
    let golden = include_str!("testdata/cdr-v1.txt");
    let samples = golden_samples();
    assert_eq!(golden.lines().count(), samples.len());
    for (line, m) in golden.lines().zip(samples) {
        let (topic, hex) = line
            .strip_prefix("CDR ")
            .and_then(|l| l.split_once(' '))
            .unwrap();
        let mut out = Vec::new();
        m.encode(&mut out).unwrap();
        let got: String = out.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!((m.topic().name(), got.as_str()), (topic, hex));
        assert_eq!(Message::decode(m.topic(), &out).unwrap(), m);
    }
}

#[test]
fn sensors_encode_to_the_documented_bytes() {
    let mut out = Vec::new();
    sensors(1, &[1.0, -2.0]).encode(&mut out).unwrap();
    let mut expected = vec![0, 1, 0, 0];
    expected.extend_from_slice(&0i32.to_le_bytes()); // sec
    expected.extend_from_slice(&200_000_007u32.to_le_bytes()); // nanosec
    expected.extend_from_slice(&1u64.to_le_bytes()); // seq at offset 8: aligned, no pad
    expected.extend_from_slice(&2u32.to_le_bytes()); // episode
    expected.extend_from_slice(&2u32.to_le_bytes()); // sequence length
    expected.extend_from_slice(&1.0f32.to_le_bytes());
    expected.extend_from_slice(&(-2.0f32).to_le_bytes());
    assert_eq!(out, expected);
}

#[test]
fn motor_pads_before_the_floats_after_a_bool() {
    let m = MotorCommand {
        seq: 9,
        stamp_ns: 3 * NS_PER_SEC,
        episode: 1,
        behavior: 2,
        feasible_mask: 0b101,
        decision: 1,
        left: 0.5,
        right: -0.5,
    };
    let mut out = Vec::new();
    encode(&m, &[], &mut out).unwrap();
    // body: 4+4 stamp, 8 seq, 4 episode, 4 behavior, 4 mask, 1 bool, 3 pad, 4 + 4 floats
    assert_eq!(out.len(), 4 + 40);
    assert_eq!(out[4 + 28], 1);
    assert_eq!(&out[4 + 29..4 + 32], &[0, 0, 0]);
    assert_eq!(
        Message::decode(Channel::Motor, &out).unwrap(),
        Message::Motor(m)
    );
}

#[test]
fn a_length_mismatch_is_refused_and_leaves_the_buffer_as_it_was() {
    let h = SensorHeader {
        seq: 1,
        stamp_ns: 0,
        episode: 0,
        len: 3,
    };
    let mut out = vec![9];
    let err = encode(&h, &[1.0], &mut out).unwrap_err();
    assert!(
        err.to_string()
            .contains("header says 3 values but the payload has 1"),
        "{err}"
    );
    assert_eq!(out, [9]);
}

#[test]
fn values_the_recorded_type_cannot_carry_are_refused() {
    let h = SensorHeader {
        seq: 1,
        stamp_ns: (i32::MAX as u64 + 1) * NS_PER_SEC,
        episode: 0,
        len: 0,
    };
    let mut out = Vec::new();
    assert!(matches!(
        encode(&h, &[], &mut out),
        Err(SchemaError::StampOutOfRange { .. })
    ));
    assert!(out.is_empty());
    let e = EpisodeEvent {
        kind: 256,
        ..Default::default()
    };
    let err = encode(&e, &[], &mut out).unwrap_err();
    assert!(matches!(
        err,
        SchemaError::FieldOutOfRange {
            field: "kind",
            value: 256,
            max: 255,
            ..
        }
    ));
    let a = ActionValues {
        n_actions: 9,
        ..Default::default()
    };
    let err = encode(&a, &[], &mut out).unwrap_err();
    assert!(
        err.to_string()
            .contains("field n_actions = 9 does not fit the recorded type (max 8)"),
        "{err}"
    );
}

#[test]
fn an_actions_list_longer_than_the_bus_type_is_refused() {
    // `actions` with 9 values: stamp, seq, episode, action, then a float32[9].
    let mut bytes = CDR_LE_HEADER.to_vec();
    for v in [0u32, 0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes.extend_from_slice(&0u64.to_le_bytes());
    for v in [0u32, 0, 9] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes.extend(std::iter::repeat_n(0u8, 36));
    let err = Message::decode(Channel::Actions, &bytes).unwrap_err();
    assert!(
        matches!(err, SchemaError::TooLong { len: 9, max: 8, .. }),
        "{err}"
    );
}

#[test]
fn truncated_and_garbage_input_gives_errors() {
    for ch in Channel::ALL {
        let mut out = Vec::new();
        filled(ch).encode(&mut out).unwrap();
        for cut in 0..out.len() {
            assert!(
                Message::decode(ch, &out[..cut]).is_err(),
                "{ch} cut at {cut}"
            );
        }
    }
    let mut out = Vec::new();
    sensors(1, &[1.0, 2.0, 3.0]).encode(&mut out).unwrap();
    // A huge element count must fail on the bounds check, not allocate.
    let mut huge = out.clone();
    huge[24..28].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        Message::decode(Channel::Sensors, &huge),
        Err(SchemaError::Truncated { .. })
    ));
    assert!(matches!(
        Message::decode(Channel::Sensors, &[1, 0, 0, 0, 0]),
        Err(SchemaError::BadEncapsulation { .. })
    ));
}

#[test]
fn schema_texts_carry_the_time_dependency_once() {
    for t in Channel::ALL {
        let text = t.schema_text();
        assert_eq!(text.matches(SEPARATOR).count(), 1, "{t}");
        assert!(text.starts_with(t.msg_definition()), "{t}");
        assert!(text.contains("\nMSG: builtin_interfaces/Time\n"), "{t}");
        assert!(t.msg_definition().starts_with('#'));
        assert!(!t.msg_definition().contains("MSG:"));
        assert_eq!(Channel::from_schema_name(t.schema_name()).unwrap(), t);
        assert_eq!(Channel::from_name(t.mcap_topic()).unwrap(), t);
        assert_eq!(
            Channel::from_name(&format!("engram/p1/{}", t.name())).unwrap(),
            t
        );
        assert_eq!(t.mcap_topic(), format!("/{}", t.name()));
    }
    let err = Channel::from_name("lidar").unwrap_err();
    assert_eq!(
        err.to_string(),
        "unknown topic or schema \"lidar\" (known: sensors, odometry, events, actions, motor, episode, true_pose)"
    );
}

#[test]
fn echo_lines_show_the_bus_type_and_the_payload() {
    assert_eq!(
        sensors(1, &[1.0]).debug_line(),
        "SensorHeader { seq: 1, stamp_ns: 200000007, episode: 2, len: 1 } [1.0]"
    );
    let m = Message::Motor(MotorCommand::default());
    assert_eq!(m.debug_line(), format!("{:?}", MotorCommand::default()));
}
