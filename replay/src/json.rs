//! Messages as JSON objects with the field names of their ROS 2 definitions.

use engram_bus::schema::{stamp_to_time, Message};
use serde_json::{json, Value};

fn stamp(ns: u64) -> Value {
    let (sec, nanosec) = stamp_to_time(ns).unwrap_or((i32::MAX, 0));
    json!({ "sec": sec, "nanosec": nanosec })
}

/// `m` as the JSON object a ROS 2 reader decodes from its CDR (`stamp` as `{sec, nanosec}`,
/// booleans as `true`/`false`, arrays as lists).
pub fn message_to_json(m: &Message) -> Value {
    match m {
        Message::Sensors { header: h, values } => json!({
            "stamp": stamp(h.stamp_ns), "seq": h.seq, "episode": h.episode, "values": values,
        }),
        Message::Odometry(o) => json!({
            "stamp": stamp(o.stamp_ns), "seq": o.seq, "episode": o.episode,
            "x": o.x, "y": o.y, "theta": o.theta, "v": o.v, "omega": o.omega,
        }),
        Message::Events {
            header: h,
            model_vector,
        } => json!({
            "stamp": stamp(h.stamp_ns), "seq": h.seq, "episode": h.episode,
            "winner": h.winner, "model_count": h.model_count,
            "is_event": h.is_event != 0, "stable": h.stable != 0, "allocated": h.allocated != 0,
            "model_vector": model_vector,
        }),
        Message::Actions(a) => json!({
            "stamp": stamp(a.stamp_ns), "seq": a.seq, "episode": a.episode,
            "action": a.action, "values": &a.values[..(a.n_actions as usize).min(a.values.len())],
        }),
        Message::Motor(m) => json!({
            "stamp": stamp(m.stamp_ns), "seq": m.seq, "episode": m.episode,
            "behavior": m.behavior, "feasible_mask": m.feasible_mask, "decision": m.decision != 0,
            "left": m.left, "right": m.right,
        }),
        Message::Episode(e) => json!({
            "stamp": stamp(e.stamp_ns), "seq": e.seq, "episode": e.episode,
            "kind": e.kind, "outcome": e.outcome, "cue": e.cue, "reward": e.reward,
            "frames": e.frames,
        }),
    }
}
