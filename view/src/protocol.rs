//! The server side of the Foxglove WebSocket protocol (`foxglove.websocket.v1`), sans-io: the
//! JSON messages engram sends (`serverInfo`, `advertise`, `status`), the client's requests it
//! understands (`subscribe`, `unsubscribe`), a client's [`Subscriptions`], and the binary
//! `messageData` frame:
//!
//! ```text
//! byte 0      opcode 0x01
//! bytes 1..5  subscription id, u32 little-endian (the client's id, not the channel's)
//! bytes 5..13 receive timestamp, ns, u64 little-endian (engram: the message's stamp)
//! bytes 13..  the message: CDR with its 4-byte encapsulation header, as in a recording
//! ```
//!
//! Channels are engram's topics with the schema a recording carries
//! ([`engram_bus::schema::Channel`]: encoding `cdr`, schema encoding `ros2msg`, schema name
//! `engram_msgs/msg/…`, topic `/sensors`, …), then the scene a recording carries
//! ([`engram_scene::SceneTopic`]: `/scene/maze`, `/tf`, …, standard ROS 2 types); channel id =
//! position in [`ViewChannel::all`] + 1.

use std::collections::HashMap;

use engram_bus::schema::{Channel, MESSAGE_ENCODING, SCHEMA_ENCODING};
use engram_scene::SceneTopic;
use serde_json::{json, Value};

/// A channel the view serves: a bus topic or a scene channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ViewChannel {
    /// One of engram's topics, as the bus carries it.
    Bus(Channel),
    /// One of the scene's channels, drawn from the bus topics.
    Scene(SceneTopic),
}

/// Number of channels the view serves.
pub const CHANNELS: usize = Channel::ALL.len() + SceneTopic::ALL.len();

impl ViewChannel {
    /// Every channel, bus topics first.
    pub fn all() -> impl Iterator<Item = ViewChannel> {
        Channel::ALL
            .into_iter()
            .map(ViewChannel::Bus)
            .chain(SceneTopic::ALL.into_iter().map(ViewChannel::Scene))
    }
    /// The topic (`/sensors`, `/scene/maze`).
    pub fn topic(self) -> &'static str {
        match self {
            ViewChannel::Bus(c) => c.mcap_topic(),
            ViewChannel::Scene(t) => t.topic(),
        }
    }
    /// The ROS 2 type.
    pub fn schema_name(self) -> &'static str {
        match self {
            ViewChannel::Bus(c) => c.schema_name(),
            ViewChannel::Scene(t) => t.schema_name(),
        }
    }
    /// The `ros2msg` schema text.
    pub fn schema_text(self) -> &'static str {
        match self {
            ViewChannel::Bus(c) => c.schema_text(),
            ViewChannel::Scene(t) => t.schema_text(),
        }
    }
}

use crate::ViewError;

/// The WebSocket subprotocol the server speaks (and requires of clients).
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Opcode of a binary `messageData` frame.
pub const MESSAGE_DATA: u8 = 0x01;
/// Bytes of a `messageData` frame before the message.
pub const MESSAGE_DATA_HEADER: usize = 1 + 4 + 8;

/// The channel id of `channel`: its position in [`ViewChannel::all`] + 1.
pub fn channel_id(channel: ViewChannel) -> u32 {
    ViewChannel::all().position(|c| c == channel).unwrap() as u32 + 1
}

/// The channel of id `id`, if there is one.
pub fn channel_of(id: u32) -> Option<ViewChannel> {
    ViewChannel::all().nth((id as usize).checked_sub(1)?)
}

/// The `serverInfo` message: no optional capabilities (engram only streams), the pipeline in
/// the metadata.
pub fn server_info(pipeline: &str, session_id: &str) -> String {
    json!({
        "op": "serverInfo",
        "name": format!("engram {} (pipeline {pipeline})", env!("CARGO_PKG_VERSION")),
        "capabilities": [],
        "metadata": { "pipeline": pipeline },
        "sessionId": session_id,
    })
    .to_string()
}

/// The `advertise` message of every engram topic and scene channel.
pub fn advertise() -> String {
    let channels: Vec<Value> = ViewChannel::all()
        .map(|c| {
            json!({
                "id": channel_id(c),
                "topic": c.topic(),
                "encoding": MESSAGE_ENCODING,
                "schemaName": c.schema_name(),
                "schema": c.schema_text(),
                "schemaEncoding": SCHEMA_ENCODING,
            })
        })
        .collect();
    json!({ "op": "advertise", "channels": channels }).to_string()
}

/// A `status` message: level 0 info, 1 warning, 2 error.
pub fn status(level: u8, message: &str) -> String {
    json!({ "op": "status", "level": level, "message": message }).to_string()
}

/// Writes the `messageData` frame of `message` for subscription `subscription` into `out`
/// (cleared first).
pub fn message_data(subscription: u32, log_time_ns: u64, message: &[u8], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(MESSAGE_DATA_HEADER + message.len());
    out.push(MESSAGE_DATA);
    out.extend_from_slice(&subscription.to_le_bytes());
    out.extend_from_slice(&log_time_ns.to_le_bytes());
    out.extend_from_slice(message);
}

/// A request of a client that the server acts on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// `subscribe`: (subscription id, channel id) pairs.
    Subscribe(Vec<(u32, u32)>),
    /// `unsubscribe`: subscription ids.
    Unsubscribe(Vec<u32>),
    /// Any other `op` (engram offers no capability that needs one): answered with a warning.
    Unsupported(String),
}

fn u32_field(v: &Value, key: &str, text: &str) -> Result<u32, ViewError> {
    v.get(key)
        .and_then(Value::as_u64)
        .and_then(|n| u32::try_from(n).ok())
        .ok_or_else(|| ViewError::BadRequest {
            request: text.chars().take(200).collect(),
            reason: format!("`{key}` must be a number 0..=4294967295"),
        })
}

/// Parses a client's text message.
pub fn parse_request(text: &str) -> Result<Request, ViewError> {
    let bad = |reason: &str| ViewError::BadRequest {
        request: text.chars().take(200).collect(),
        reason: reason.to_string(),
    };
    let v: Value = serde_json::from_str(text).map_err(|e| bad(&format!("not JSON: {e}")))?;
    let op = v
        .get("op")
        .and_then(Value::as_str)
        .ok_or_else(|| bad("no string field `op`"))?;
    match op {
        "subscribe" => {
            let subs = v
                .get("subscriptions")
                .and_then(Value::as_array)
                .ok_or_else(|| bad("`subscriptions` must be an array"))?;
            let pairs = subs
                .iter()
                .map(|s| Ok((u32_field(s, "id", text)?, u32_field(s, "channelId", text)?)))
                .collect::<Result<Vec<_>, ViewError>>()?;
            Ok(Request::Subscribe(pairs))
        }
        "unsubscribe" => {
            let ids = v
                .get("subscriptionIds")
                .and_then(Value::as_array)
                .ok_or_else(|| bad("`subscriptionIds` must be an array"))?;
            let ids = ids
                .iter()
                .map(|n| {
                    n.as_u64()
                        .and_then(|n| u32::try_from(n).ok())
                        .ok_or_else(|| bad("a subscription id must be a number 0..=4294967295"))
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Request::Unsubscribe(ids))
        }
        other => Ok(Request::Unsupported(other.to_string())),
    }
}

/// One client's subscriptions: at most one per channel, ids chosen by the client.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Subscriptions {
    by_channel: HashMap<ViewChannel, u32>,
}

impl Subscriptions {
    /// The subscription id of `channel`, if the client subscribed to it.
    pub fn id_of(&self, channel: ViewChannel) -> Option<u32> {
        self.by_channel.get(&channel).copied()
    }

    /// Whether the client subscribed to any scene channel.
    pub fn wants_scene(&self) -> bool {
        self.by_channel
            .keys()
            .any(|c| matches!(c, ViewChannel::Scene(_)))
    }

    /// Applies `request`; returns the warnings to send back (unknown channel, an id or a
    /// channel already in use, an unknown id, an unsupported op). What is valid is applied.
    pub fn apply(&mut self, request: &Request) -> Vec<String> {
        let mut warnings = Vec::new();
        match request {
            Request::Subscribe(pairs) => {
                for &(id, channel_id) in pairs {
                    let Some(channel) = channel_of(channel_id) else {
                        warnings.push(format!(
                            "subscription {id}: no channel {channel_id} (channels are 1..={})",
                            CHANNELS
                        ));
                        continue;
                    };
                    if self.by_channel.values().any(|&used| used == id) {
                        warnings.push(format!("subscription id {id} is already in use"));
                    } else if let Some(old) = self.by_channel.get(&channel) {
                        warnings.push(format!(
                            "channel {channel_id} ({}) is already subscribed as {old}",
                            channel.topic()
                        ));
                    } else {
                        self.by_channel.insert(channel, id);
                    }
                }
            }
            Request::Unsubscribe(ids) => {
                for &id in ids {
                    let before = self.by_channel.len();
                    self.by_channel.retain(|_, used| *used != id);
                    if self.by_channel.len() == before {
                        warnings.push(format!("no subscription {id}"));
                    }
                }
            }
            Request::Unsupported(op) => warnings.push(format!(
                "op `{op}` is not supported: this server only streams (subscribe, unsubscribe)"
            )),
        }
        warnings
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_advertisement_names_every_topic_with_its_ros2_schema() {
        let v: Value = serde_json::from_str(&advertise()).unwrap();
        assert_eq!(v["op"], "advertise");
        let channels = v["channels"].as_array().unwrap();
        assert_eq!(channels.len(), CHANNELS);
        for (c, ch) in channels.iter().zip(ViewChannel::all()) {
            assert_eq!(c["id"], channel_id(ch));
            assert_eq!(c["topic"], ch.topic());
            assert_eq!(c["encoding"], "cdr");
            assert_eq!(c["schemaEncoding"], "ros2msg");
            assert_eq!(c["schemaName"], ch.schema_name());
            assert_eq!(c["schema"], ch.schema_text());
            assert_eq!(channel_of(c["id"].as_u64().unwrap() as u32), Some(ch));
        }
        assert_eq!(channel_of(0), None);
        assert_eq!(channel_of(CHANNELS as u32 + 1), None);
        assert_eq!(
            channel_of(Channel::ALL.len() as u32 + 1),
            Some(ViewChannel::Scene(SceneTopic::Maze))
        );
    }

    #[test]
    fn server_info_declares_no_capabilities_and_the_pipeline() {
        let v: Value = serde_json::from_str(&server_info("tmaze", "42")).unwrap();
        assert_eq!(v["op"], "serverInfo");
        assert_eq!(v["capabilities"], json!([]));
        assert_eq!(v["metadata"]["pipeline"], "tmaze");
        assert_eq!(v["sessionId"], "42");
    }

    #[test]
    fn a_message_data_frame_is_opcode_subscription_stamp_then_the_message() {
        let mut out = vec![9, 9];
        message_data(
            0x0102_0304,
            0x1122_3344_5566_7788,
            &[0, 1, 0, 0, 7],
            &mut out,
        );
        assert_eq!(
            out,
            [1, 4, 3, 2, 1, 0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11, 0, 1, 0, 0, 7]
        );
    }

    #[test]
    fn subscribe_and_unsubscribe_keep_one_subscription_per_channel_and_id() {
        let mut s = Subscriptions::default();
        let sub = parse_request(
            r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":1},{"id":8,"channelId":2}]}"#,
        )
        .unwrap();
        assert!(s.apply(&sub).is_empty());
        assert_eq!(s.id_of(ViewChannel::Bus(Channel::Sensors)), Some(7));
        assert_eq!(s.id_of(ViewChannel::Bus(Channel::Odometry)), Some(8));
        assert_eq!(s.id_of(ViewChannel::Bus(Channel::Motor)), None);
        // The same id again, the same channel again, a channel that does not exist.
        let again = Request::Subscribe(vec![(7, 5), (9, 1), (10, 99)]);
        let w = s.apply(&again);
        assert_eq!(w.len(), 3, "{w:?}");
        assert!(w[0].contains("id 7 is already in use"));
        assert!(w[1].contains("/sensors") && w[1].contains("already subscribed as 7"));
        assert!(w[2].contains("no channel 99"));
        assert_eq!(s.id_of(ViewChannel::Bus(Channel::Motor)), None);
        let unsub = parse_request(r#"{"op":"unsubscribe","subscriptionIds":[7,3]}"#).unwrap();
        let w = s.apply(&unsub);
        assert_eq!(w, vec!["no subscription 3".to_string()]);
        assert_eq!(s.id_of(ViewChannel::Bus(Channel::Sensors)), None);
        // After unsubscribing, the id may be used again.
        assert!(s.apply(&Request::Subscribe(vec![(7, 3)])).is_empty());
        assert_eq!(s.id_of(ViewChannel::Bus(Channel::Events)), Some(7));
    }

    #[test]
    fn garbage_requests_are_errors_naming_what_is_wrong() {
        for (text, needle) in [
            ("not json", "not JSON"),
            ("{}", "`op`"),
            (r#"{"op":"subscribe"}"#, "`subscriptions`"),
            (
                r#"{"op":"subscribe","subscriptions":[{"id":-1,"channelId":1}]}"#,
                "`id`",
            ),
            (
                r#"{"op":"subscribe","subscriptions":[{"id":1}]}"#,
                "`channelId`",
            ),
            (
                r#"{"op":"unsubscribe","subscriptionIds":["a"]}"#,
                "subscription id",
            ),
            (
                r#"{"op":"subscribe","subscriptions":[{"id":4294967296,"channelId":1}]}"#,
                "`id`",
            ),
        ] {
            let e = parse_request(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
        let r = parse_request(r#"{"op":"getParameters","parameterNames":[]}"#).unwrap();
        assert_eq!(r, Request::Unsupported("getParameters".into()));
        assert!(Subscriptions::default().apply(&r)[0].contains("not supported"));
    }
}
