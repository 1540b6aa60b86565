//! Messages as JSON objects with the field names of their ROS 2 definitions.

use engram_bus::schema::{FieldValue, Message};
use serde_json::{json, Map, Value};

/// `m` as the JSON object a ROS 2 reader decodes from its CDR (`stamp` as `{sec, nanosec}`,
/// booleans as `true`/`false`, arrays as lists): its recorded fields
/// ([`Message::fields`]), named as in its `.msg` definition.
pub fn message_to_json(m: &Message) -> Value {
    let mut object = Map::new();
    for (name, value) in m.fields() {
        let value = match value {
            FieldValue::Time { sec, nanosec } => json!({ "sec": sec, "nanosec": nanosec }),
            FieldValue::Bool(b) => json!(b),
            FieldValue::Unsigned(u) => json!(u),
            FieldValue::Signed(i) => json!(i),
            FieldValue::F32(x) => json!(x),
            FieldValue::F64(x) => json!(x),
            FieldValue::F32s(xs) => json!(xs),
        };
        object.insert(name.to_string(), value);
    }
    Value::Object(object)
}
