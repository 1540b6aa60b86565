//! A message as a list of named field values, in the names and types of its ROS 2 definition:
//! what a ROS 2 reader decodes from the CDR. `engram_replay`'s JSON view is this list as an
//! object.

use crate::schema::cdr::stamp_to_time;
use crate::schema::fields::{Slot, Visitor};
use crate::schema::{Message, MessageFn, SchemaError, Topic};

/// The value of one recorded field.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldValue {
    /// `builtin_interfaces/Time` (a stamp past `int32` seconds shows as `i32::MAX`, 0).
    Time {
        /// Seconds.
        sec: i32,
        /// Nanoseconds.
        nanosec: u32,
    },
    /// `bool`.
    Bool(bool),
    /// Any unsigned integer type.
    Unsigned(u64),
    /// Any signed integer type.
    Signed(i64),
    /// `float32`.
    F32(f32),
    /// `float64`.
    F64(f64),
    /// `float32[]`.
    F32s(Vec<f32>),
}

impl Message {
    /// The recorded fields of this message, in order, the payload of a slice topic last.
    pub fn fields(&self) -> Vec<(&'static str, FieldValue)> {
        struct Collect;
        impl MessageFn for Collect {
            type Output = Vec<(&'static str, FieldValue)>;
            fn call<T: Topic>(self, msg: &T, payload: &[f32]) -> Self::Output {
                let mut out = Values(Vec::new());
                let mut copy = *msg;
                copy.visit(&mut out).expect("collecting never fails");
                if let Some(name) = T::PAYLOAD {
                    out.0.push((name, FieldValue::F32s(payload.to_vec())));
                }
                out.0
            }
        }
        self.with(Collect)
    }
}

struct Values(Vec<(&'static str, FieldValue)>);

impl Visitor for Values {
    fn field(&mut self, name: &'static str, slot: Slot<'_>) -> Result<(), SchemaError> {
        let value = match slot {
            Slot::Time(&mut ns) => {
                let (sec, nanosec) = stamp_to_time(ns).unwrap_or((i32::MAX, 0));
                FieldValue::Time { sec, nanosec }
            }
            Slot::Bool(&mut v) => FieldValue::Bool(v != 0),
            Slot::BoolU32(&mut v) => FieldValue::Bool(v != 0),
            // The view shows what the bus type holds, as the JSON view always did (a kind past
            // uint8 is an encoding error, not a value to hide).
            Slot::U8InU32(&mut v) | Slot::U32(&mut v) => FieldValue::Unsigned(v as u64),
            Slot::U64(&mut v) => FieldValue::Unsigned(v),
            Slot::I32(&mut v) => FieldValue::Signed(v as i64),
            Slot::F32(&mut v) => FieldValue::F32(v),
            Slot::F64(&mut v) => FieldValue::F64(v),
            Slot::F32Prefix { values, len, .. } => {
                FieldValue::F32s(values[..(*len as usize).min(values.len())].to_vec())
            }
        };
        self.0.push((name, value));
        Ok(())
    }
}
