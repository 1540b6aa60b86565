//! The recorded fields of every bus type, listed once: [`Fields::visit`] names each field, in
//! CDR order, with the place its value lives in the `#[repr(C)]` struct and the ROS 2 type it is
//! recorded as ([`Slot`]). The CDR codec, the JSON view and the check of the `.msg` texts all walk
//! these lists; none spells a field out again.
//!
//! Padding fields (`_reserved`) and a slice header's `len` are not listed: they are not recorded
//! (`len` is the length of the payload, [`crate::schema::Topic::PAYLOAD`]).

use crate::messages::{
    ActionValues, EpisodeEvent, EventHeader, MotorCommand, Odometry, SensorHeader, TruePose,
};
use crate::schema::SchemaError;

/// Where a field's value lives in its bus type, and how it is recorded.
#[derive(Debug, PartialEq)]
pub enum Slot<'a> {
    /// `builtin_interfaces/Time`, from a stamp in ns (`sec`, `nanosec`).
    Time(&'a mut u64),
    /// `bool`, held in a `u8` (any non-zero value records as true).
    Bool(&'a mut u8),
    /// `bool`, held in a `u32`.
    BoolU32(&'a mut u32),
    /// `uint8`, held in a `u32` (encoding refuses values above 255).
    U8InU32(&'a mut u32),
    /// `int32`.
    I32(&'a mut i32),
    /// `uint32`.
    U32(&'a mut u32),
    /// `uint64`.
    U64(&'a mut u64),
    /// `float32`.
    F32(&'a mut f32),
    /// `float64`.
    F64(&'a mut f64),
    /// `float32[]`: the first `len` entries of a fixed array (encoding refuses a `len` past its
    /// end; `len_field` names the count in that error).
    F32Prefix {
        /// The array.
        values: &'a mut [f32],
        /// Valid entries.
        len: &'a mut u32,
        /// Name of the count field of the bus type.
        len_field: &'static str,
    },
}

impl Slot<'_> {
    /// The ROS 2 type the field is recorded as (as written in a `.msg` file).
    pub fn ros_type(&self) -> &'static str {
        match self {
            Slot::Time(_) => "builtin_interfaces/Time",
            Slot::Bool(_) | Slot::BoolU32(_) => "bool",
            Slot::U8InU32(_) => "uint8",
            Slot::I32(_) => "int32",
            Slot::U32(_) => "uint32",
            Slot::U64(_) => "uint64",
            Slot::F32(_) => "float32",
            Slot::F64(_) => "float64",
            Slot::F32Prefix { .. } => "float32[]",
        }
    }
}

/// Something that walks the fields of a message ([`Fields::visit`]): an encoder reads the
/// slots, a decoder writes them.
pub trait Visitor {
    /// Called once per recorded field, in CDR order.
    fn field(&mut self, name: &'static str, slot: Slot<'_>) -> Result<(), SchemaError>;
}

/// A bus type whose recorded fields can be walked.
pub trait Fields {
    /// Calls `v` for every recorded field, in CDR order.
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError>;
}

/// The three fields every engram message starts with.
#[inline(always)]
fn frame<V: Visitor>(
    v: &mut V,
    stamp_ns: &mut u64,
    seq: &mut u64,
    episode: &mut u32,
) -> Result<(), SchemaError> {
    v.field("stamp", Slot::Time(stamp_ns))?;
    v.field("seq", Slot::U64(seq))?;
    v.field("episode", Slot::U32(episode))
}

impl Fields for SensorHeader {
    #[inline(always)]
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError> {
        frame(v, &mut self.stamp_ns, &mut self.seq, &mut self.episode)
    }
}

impl Fields for Odometry {
    #[inline(always)]
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError> {
        frame(v, &mut self.stamp_ns, &mut self.seq, &mut self.episode)?;
        v.field("x", Slot::F64(&mut self.x))?;
        v.field("y", Slot::F64(&mut self.y))?;
        v.field("theta", Slot::F64(&mut self.theta))?;
        v.field("v", Slot::F64(&mut self.v))?;
        v.field("omega", Slot::F64(&mut self.omega))
    }
}

impl Fields for EventHeader {
    #[inline(always)]
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError> {
        frame(v, &mut self.stamp_ns, &mut self.seq, &mut self.episode)?;
        v.field("winner", Slot::I32(&mut self.winner))?;
        v.field("model_count", Slot::U32(&mut self.model_count))?;
        v.field("is_event", Slot::Bool(&mut self.is_event))?;
        v.field("stable", Slot::Bool(&mut self.stable))?;
        v.field("allocated", Slot::Bool(&mut self.allocated))
    }
}

impl Fields for ActionValues {
    #[inline(always)]
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError> {
        frame(v, &mut self.stamp_ns, &mut self.seq, &mut self.episode)?;
        v.field("action", Slot::U32(&mut self.action))?;
        v.field(
            "values",
            Slot::F32Prefix {
                values: &mut self.values,
                len: &mut self.n_actions,
                len_field: "n_actions",
            },
        )
    }
}

impl Fields for MotorCommand {
    #[inline(always)]
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError> {
        frame(v, &mut self.stamp_ns, &mut self.seq, &mut self.episode)?;
        v.field("behavior", Slot::U32(&mut self.behavior))?;
        v.field("feasible_mask", Slot::U32(&mut self.feasible_mask))?;
        v.field("decision", Slot::BoolU32(&mut self.decision))?;
        v.field("left", Slot::F32(&mut self.left))?;
        v.field("right", Slot::F32(&mut self.right))
    }
}

impl Fields for EpisodeEvent {
    #[inline(always)]
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError> {
        frame(v, &mut self.stamp_ns, &mut self.seq, &mut self.episode)?;
        v.field("kind", Slot::U8InU32(&mut self.kind))?;
        v.field("outcome", Slot::U8InU32(&mut self.outcome))?;
        v.field("cue", Slot::U32(&mut self.cue))?;
        v.field("reward", Slot::F32(&mut self.reward))?;
        v.field("frames", Slot::U32(&mut self.frames))
    }
}

impl Fields for TruePose {
    #[inline(always)]
    fn visit<V: Visitor>(&mut self, v: &mut V) -> Result<(), SchemaError> {
        frame(v, &mut self.stamp_ns, &mut self.seq, &mut self.episode)?;
        v.field("x", Slot::F64(&mut self.x))?;
        v.field("y", Slot::F64(&mut self.y))?;
        v.field("theta", Slot::F64(&mut self.theta))
    }
}
