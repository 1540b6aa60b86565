//! What travels on a Zenoh key expression besides the CDR payload, and the checks a received
//! sample passes before it reaches the local bus. Pure: no Zenoh, no bus.
//!
//! - Key expression: `engram/<network name>/<topic>` ([`key_expr`], [`topic_of`]).
//! - Attachment: the UTF-8 text `<ROS 2 type name>;sha256=<64 hex digits>`, the SHA-256 of the
//!   type's `ros2msg` schema text (dependencies included), so a subscriber built from another
//!   schema version is refused rather than misread ([`Attachment`]).
//! - Payload: the message as CDR, exactly as recordings hold it ([`crate::registry::encode`]).

use std::sync::OnceLock;

use sha2::{Digest, Sha256};

use crate::registry::{self, Channel, Message};

/// First chunk of every engram key expression.
pub const KEY_ROOT: &str = "engram";

/// The key expression of `topic` of the pipeline known on the network as `network`.
pub fn key_expr(network: &str, topic: &str) -> String {
    format!("{KEY_ROOT}/{network}/{topic}")
}

/// The liveliness key of the bridge of side `side` of `network`.
pub fn liveliness_key(network: &str, side: &str) -> String {
    format!("{KEY_ROOT}/{network}/bridge/{side}")
}

/// The topic named by `key`, when it is `engram/<network>/<topic>`.
pub fn topic_of<'k>(network: &str, key: &'k str) -> Option<&'k str> {
    let rest = key.strip_prefix(KEY_ROOT)?.strip_prefix('/')?;
    let rest = rest.strip_prefix(network)?.strip_prefix('/')?;
    (!rest.is_empty() && !rest.contains('/')).then_some(rest)
}

/// True when `name` can stand as one chunk of a key expression: non-empty, and none of Zenoh's
/// separators or wildcards (`/ * $ # ? @`) nor whitespace.
pub fn is_key_chunk(name: &str) -> bool {
    !name.is_empty()
        && !name
            .chars()
            .any(|c| "/*$#?@".contains(c) || c.is_whitespace() || c.is_control())
}

/// SHA-256 of `channel`'s `ros2msg` schema text.
pub fn schema_hash(channel: Channel) -> [u8; 32] {
    Sha256::digest(registry::schema_text(channel).as_bytes()).into()
}

/// The attachment of a sample: type name and schema hash.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attachment {
    /// ROS 2 type name (`engram_msgs/msg/SensorFrame`).
    pub type_name: String,
    /// SHA-256 of the type's `ros2msg` schema text.
    pub schema_sha256: [u8; 32],
}

impl Attachment {
    /// The attachment engram sends with `channel`'s samples.
    pub fn of(channel: Channel) -> Self {
        Self {
            type_name: registry::type_name(channel).to_string(),
            schema_sha256: schema_hash(channel),
        }
    }

    /// `<type name>;sha256=<hex>`.
    pub fn encode(&self) -> Vec<u8> {
        let mut s = String::with_capacity(self.type_name.len() + 72);
        s.push_str(&self.type_name);
        s.push_str(";sha256=");
        for b in self.schema_sha256 {
            s.push_str(&format!("{b:02x}"));
        }
        s.into_bytes()
    }

    /// Parses what [`Self::encode`] writes.
    pub fn parse(bytes: &[u8]) -> Result<Self, Refusal> {
        let bad = |why: &str| Refusal::BadAttachment(why.to_string());
        let text = std::str::from_utf8(bytes).map_err(|_| bad("not UTF-8"))?;
        let (type_name, hash) = text
            .split_once(";sha256=")
            .ok_or_else(|| bad("no `;sha256=` after the type name"))?;
        if type_name.is_empty() {
            return Err(bad("empty type name"));
        }
        if hash.len() != 64 {
            return Err(bad("the hash is not 64 hex digits"));
        }
        let mut schema_sha256 = [0u8; 32];
        for (i, b) in schema_sha256.iter_mut().enumerate() {
            *b = u8::from_str_radix(&hash[2 * i..2 * i + 2], 16)
                .map_err(|_| bad("the hash is not 64 hex digits"))?;
        }
        Ok(Self {
            type_name: type_name.to_string(),
            schema_sha256,
        })
    }
}

/// Why a received sample was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// No attachment at all.
    #[error("no attachment (an engram sample carries `<type>;sha256=<hash>`)")]
    NoAttachment,
    /// An attachment that is not `<type>;sha256=<hash>`.
    #[error("attachment not understood: {0}")]
    BadAttachment(String),
    /// Another message type than the topic's.
    #[error("message type `{got}` on a topic that carries `{expected}`")]
    ForeignType {
        /// Type named by the sample.
        got: String,
        /// The topic's type.
        expected: &'static str,
    },
    /// The right type name with another schema (another engram version).
    #[error("schema hash {got} of `{type_name}` differs from ours ({expected}): another version of the message")]
    SchemaMismatch {
        /// The type.
        type_name: &'static str,
        /// First 8 hex digits of the sample's hash.
        got: String,
        /// First 8 hex digits of ours.
        expected: String,
    },
    /// The payload is not a CDR message of the type.
    #[error("payload is not CDR of its type: {0}")]
    Garbage(String),
}

impl Refusal {
    /// Short name of the kind of refusal, as counted in the report.
    pub fn kind(&self) -> &'static str {
        match self {
            Refusal::NoAttachment | Refusal::BadAttachment(_) => "bad_attachment",
            Refusal::ForeignType { .. } => "foreign_type",
            Refusal::SchemaMismatch { .. } => "schema_mismatch",
            Refusal::Garbage(_) => "garbage",
        }
    }
}

/// The attachment engram sends with `channel`'s samples ([`Attachment::of`], encoded),
/// computed once per process: a received sample's is compared with it, instead of hashing the
/// schema text again for every sample.
fn sent_attachment(channel: Channel) -> &'static [u8] {
    static SENT: OnceLock<Vec<(Channel, Vec<u8>)>> = OnceLock::new();
    SENT.get_or_init(|| {
        Channel::ALL
            .iter()
            .map(|&c| (c, Attachment::of(c).encode()))
            .collect()
    })
    .iter()
    .find(|(c, _)| *c == channel)
    .map_or(&[], |(_, a)| a.as_slice())
}

fn short_hex(h: &[u8; 32]) -> String {
    h[..4].iter().map(|b| format!("{b:02x}")).collect()
}

/// Checks a sample received for `channel`: its attachment must name the channel's type with our
/// schema hash, and its payload must decode as CDR of that type.
pub fn accept(
    channel: Channel,
    attachment: Option<&[u8]>,
    payload: &[u8],
) -> Result<Message, Refusal> {
    let attachment = attachment.ok_or(Refusal::NoAttachment)?;
    // Our own attachment, byte for byte, passes without a parse or a hash; anything else is
    // parsed and checked, to say what is wrong with it.
    if attachment != sent_attachment(channel) {
        let att = Attachment::parse(attachment)?;
        let expected = registry::type_name(channel);
        if att.type_name != expected {
            return Err(Refusal::ForeignType {
                got: att.type_name,
                expected,
            });
        }
        let ours = schema_hash(channel);
        if att.schema_sha256 != ours {
            return Err(Refusal::SchemaMismatch {
                type_name: expected,
                got: short_hex(&att.schema_sha256),
                expected: short_hex(&ours),
            });
        }
    }
    registry::decode(channel, payload).map_err(|e| Refusal::Garbage(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use engram_bus::{EpisodeEvent, EventHeader, MotorCommand, SensorHeader};
    use proptest::prelude::*;

    fn sensors(seq: u64, values: Vec<f32>) -> Message {
        Message::Sensors {
            header: SensorHeader {
                seq,
                stamp_ns: seq * 200_000_000,
                episode: 0,
                len: values.len() as u32,
            },
            values,
        }
    }

    fn wire(msg: &Message) -> (Vec<u8>, Vec<u8>) {
        let mut payload = Vec::new();
        registry::encode(msg, &mut payload).unwrap();
        (Attachment::of(msg.topic()).encode(), payload)
    }

    #[test]
    fn a_sample_goes_through_unchanged() {
        let msg = sensors(7, vec![0.1, 0.2, 0.3, 0.4, 1.0]);
        let (att, payload) = wire(&msg);
        assert_eq!(accept(Channel::Sensors, Some(&att), &payload), Ok(msg));
    }

    /// Ours byte for byte passes without a parse; the same type and hash written otherwise
    /// (upper-case hex) still passes the parsing path: both paths accept the same samples.
    #[test]
    fn an_attachment_equal_to_ours_and_one_written_otherwise_both_pass() {
        let msg = sensors(3, vec![0.5; 5]);
        let mut payload = Vec::new();
        registry::encode(&msg, &mut payload).unwrap();
        let ours = Attachment::of(Channel::Sensors).encode();
        assert_eq!(sent_attachment(Channel::Sensors), &ours[..]);
        assert_eq!(
            accept(Channel::Sensors, Some(&ours), &payload),
            Ok(msg.clone())
        );
        let text = String::from_utf8(ours).unwrap();
        let (name, hash) = text.split_once(";sha256=").unwrap();
        let upper = format!("{name};sha256={}", hash.to_uppercase());
        assert_eq!(
            accept(Channel::Sensors, Some(upper.as_bytes()), &payload),
            Ok(msg)
        );
    }

    #[test]
    fn the_attachment_is_readable_text() {
        let att = String::from_utf8(Attachment::of(Channel::Motor).encode()).unwrap();
        let (ty, hash) = att.split_once(";sha256=").unwrap();
        assert_eq!(ty, "engram_msgs/msg/MotorCommand");
        assert_eq!(hash.len(), 64);
        assert!(hash
            .chars()
            .all(|c| c.is_ascii_hexdigit() && !c.is_uppercase()));
    }

    #[test]
    fn every_topic_has_its_own_schema_hash() {
        let mut hashes: Vec<_> = Channel::ALL.iter().map(|&c| schema_hash(c)).collect();
        hashes.sort();
        hashes.dedup();
        assert_eq!(hashes.len(), Channel::ALL.len());
    }

    #[test]
    fn a_foreign_type_is_refused() {
        let motor = Message::Motor(MotorCommand::default());
        let (att, payload) = wire(&motor);
        let err = accept(Channel::Sensors, Some(&att), &payload).unwrap_err();
        assert_eq!(err.kind(), "foreign_type");
        assert!(
            err.to_string().contains("engram_msgs/msg/MotorCommand"),
            "{err}"
        );
    }

    #[test]
    fn another_schema_version_is_refused() {
        let msg = sensors(1, vec![0.5]);
        let (_, payload) = wire(&msg);
        let mut att = Attachment::of(Channel::Sensors);
        att.schema_sha256[0] ^= 1;
        let err = accept(Channel::Sensors, Some(&att.encode()), &payload).unwrap_err();
        assert_eq!(err.kind(), "schema_mismatch");
    }

    #[test]
    fn missing_or_malformed_attachments_are_refused() {
        let (_, payload) = wire(&sensors(1, vec![]));
        assert_eq!(
            accept(Channel::Sensors, None, &payload),
            Err(Refusal::NoAttachment)
        );
        for bad in [
            &b"engram_msgs/msg/SensorFrame"[..],
            b";sha256=00",
            b"\xff\xfe",
            b"engram_msgs/msg/SensorFrame;sha256=zz",
        ] {
            let err = accept(Channel::Sensors, Some(bad), &payload).unwrap_err();
            assert_eq!(err.kind(), "bad_attachment", "{bad:?}: {err}");
        }
    }

    #[test]
    fn garbage_payloads_are_refused() {
        let att = Attachment::of(Channel::Episode).encode();
        for bad in [
            &b""[..],
            b"\x00\x01\x00\x00",
            b"hello world, not CDR at all",
        ] {
            let err = accept(Channel::Episode, Some(&att), bad).unwrap_err();
            assert_eq!(err.kind(), "garbage", "{bad:?}");
        }
    }

    #[test]
    fn key_expressions_round_trip() {
        let k = key_expr("split", "sensors");
        assert_eq!(k, "engram/split/sensors");
        assert_eq!(topic_of("split", &k), Some("sensors"));
        assert_eq!(topic_of("spli", &k), None);
        assert_eq!(topic_of("split", "engram/split/bridge/robot"), None);
        assert_eq!(topic_of("split", "engram/split/"), None);
        assert!(is_key_chunk("robot-1"));
        for bad in ["", "a/b", "a*", "$x", "a b", "@x", "q?"] {
            assert!(!is_key_chunk(bad), "{bad:?}");
        }
    }

    #[test]
    fn lockstep_order_puts_a_frame_between_its_start_and_end() {
        let start = Message::Episode(EpisodeEvent {
            seq: 5,
            kind: 0,
            ..Default::default()
        });
        let end = Message::Episode(EpisodeEvent {
            seq: 5,
            kind: 1,
            ..Default::default()
        });
        let events = Message::Events {
            header: EventHeader {
                seq: 5,
                ..Default::default()
            },
            model_vector: vec![],
        };
        let motor = Message::Motor(MotorCommand {
            seq: 5,
            ..Default::default()
        });
        let next = sensors(6, vec![]);
        let mut v = vec![
            next.clone(),
            end.clone(),
            motor.clone(),
            sensors(5, vec![]),
            events.clone(),
            start.clone(),
        ];
        v.sort_by_key(registry::order_key);
        assert_eq!(v, vec![start, sensors(5, vec![]), events, motor, end, next]);
    }

    proptest! {
        #[test]
        fn any_attachment_round_trips(name in "[a-z_/A-Z0-9]{1,40}", hash in any::<[u8; 32]>()) {
            let att = Attachment { type_name: name, schema_sha256: hash };
            prop_assert_eq!(Attachment::parse(&att.encode()), Ok(att));
        }

        #[test]
        fn any_sensor_frame_round_trips(
            seq in 0u64..1 << 30, // stamps fit builtin_interfaces/Time (int32 s)
            values in proptest::collection::vec(-1e6f32..1e6, 0..16),
        ) {
            let msg = sensors(seq, values);
            let (att, payload) = wire(&msg);
            prop_assert_eq!(accept(Channel::Sensors, Some(&att), &payload), Ok(msg));
        }

        #[test]
        fn arbitrary_bytes_never_panic(
            att in proptest::collection::vec(any::<u8>(), 0..100),
            payload in proptest::collection::vec(any::<u8>(), 0..100),
            which in 0usize..6,
        ) {
            // Refused or accepted, never a panic; accepted only with our exact attachment.
            let ch = Channel::ALL[which];
            if accept(ch, Some(&att), &payload).is_ok() {
                prop_assert_eq!(att, Attachment::of(ch).encode());
            }
        }

        #[test]
        fn a_corrupted_payload_is_refused_or_decodes_to_a_message(
            seq in 0u64..1000,
            values in proptest::collection::vec(0f32..1.0, 0..8),
            cut in 0usize..64,
        ) {
            // Truncation is always caught (CDR has no optional tail).
            let msg = sensors(seq, values);
            let (att, payload) = wire(&msg);
            let cut = cut.min(payload.len());
            if cut < payload.len() {
                prop_assert!(accept(Channel::Sensors, Some(&att), &payload[..cut]).is_err());
            }
        }
    }
}
