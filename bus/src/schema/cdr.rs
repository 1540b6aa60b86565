//! CDR (XCDR1, little-endian) encoding and decoding of any [`Topic`], driven by its field list
//! ([`Fields`](crate::schema::Fields)).
//!
//! A message is the 4-byte encapsulation header `00 01 00 00`, then the fields in order; a
//! primitive of size n starts at an offset that is a multiple of n, counted from the end of the
//! encapsulation header; a sequence is a `uint32` element count followed by the elements.

use crate::schema::fields::{Slot, Visitor};
use crate::schema::{SchemaError, Topic};

/// The CDR encapsulation header: CDR, little-endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

const NS_PER_SEC: u64 = 1_000_000_000;

/// Appends the CDR encoding of `msg` (and, for a slice topic, its payload) to `out`. On an error
/// `out` is left as it was.
pub fn encode<T: Topic>(msg: &T, payload: &[f32], out: &mut Vec<u8>) -> Result<(), SchemaError> {
    let start = out.len();
    let result = encode_into(msg, payload, out);
    if result.is_err() {
        out.truncate(start);
    }
    result
}

fn encode_into<T: Topic>(msg: &T, payload: &[f32], out: &mut Vec<u8>) -> Result<(), SchemaError> {
    let topic = T::CHANNEL.name();
    let seq = msg.seq();
    if T::PAYLOAD.is_some() && msg.payload_len() as usize != payload.len() {
        return Err(SchemaError::LengthMismatch {
            topic,
            seq,
            header_len: msg.payload_len(),
            got: payload.len(),
        });
    }
    let mut w = CdrWriter::new(out, std::mem::size_of::<T>() + 4 * payload.len());
    // The visit takes `&mut`: walk a copy (at most 64 bytes) of the shared-memory sample.
    let mut copy = *msg;
    let mut encoder = Encoder {
        w: &mut w,
        topic,
        seq,
        error: None,
    };
    copy.visit(&mut encoder)?;
    if let Some(e) = encoder.error {
        return Err(e);
    }
    if T::PAYLOAD.is_some() {
        w.f32_seq(payload);
    }
    Ok(())
}

/// Decodes a CDR message of topic `T`: the bus type and its payload (empty for a fixed topic).
pub fn decode<T: Topic>(bytes: &[u8]) -> Result<(T, Vec<f32>), SchemaError> {
    let topic = T::CHANNEL.name();
    let mut r = CdrReader::new(topic, bytes)?;
    let mut msg = T::default();
    msg.visit(&mut Decoder { r: &mut r })?;
    let payload = match T::PAYLOAD {
        Some(name) => {
            let values = r.f32_seq(name)?;
            msg.set_payload_len(values.len() as u32);
            values
        }
        None => Vec::new(),
    };
    r.finish()?;
    Ok((msg, payload))
}

/// Splits a stamp into `builtin_interfaces/Time` (`sec`, `nanosec`).
#[inline]
pub fn stamp_to_time(stamp_ns: u64) -> Option<(i32, u32)> {
    let sec = i32::try_from(stamp_ns / NS_PER_SEC).ok()?;
    Some((sec, (stamp_ns % NS_PER_SEC) as u32))
}

/// Writes each field; a value the recorded type cannot carry is kept in `error` (the first
/// one) and the walk goes on, so every `?` of the walk is on a constant `Ok` and folds away.
struct Encoder<'w, 'o> {
    w: &'w mut CdrWriter<'o>,
    topic: &'static str,
    seq: u64,
    error: Option<SchemaError>,
}

impl Encoder<'_, '_> {
    #[cold]
    fn fail(&mut self, e: SchemaError) {
        self.error.get_or_insert(e);
    }
}

impl Visitor for Encoder<'_, '_> {
    // Inlined into each field of each `visit`, the match on the slot folds away: the encoding
    // is the straight-line code a hand-written encoder would be. The writer's and reader's
    // methods are `#[inline]` because `encode::<T>` is instantiated in the calling crate (the
    // recorder's), where non-generic calls into this crate would not be inlined (BENCHMARKS.md).
    #[inline(always)]
    fn field(&mut self, name: &'static str, slot: Slot<'_>) -> Result<(), SchemaError> {
        match slot {
            Slot::Time(&mut stamp_ns) => match stamp_to_time(stamp_ns) {
                Some((sec, nanosec)) => {
                    self.w.u32(sec as u32);
                    self.w.u32(nanosec);
                }
                None => self.fail(SchemaError::StampOutOfRange {
                    topic: self.topic,
                    seq: self.seq,
                    stamp_ns,
                }),
            },
            Slot::Bool(&mut v) => self.w.u8((v != 0) as u8),
            Slot::BoolU32(&mut v) => self.w.u8((v != 0) as u8),
            Slot::U8InU32(&mut v) => match u8::try_from(v) {
                Ok(v) => self.w.u8(v),
                Err(_) => self.fail(SchemaError::FieldOutOfRange {
                    topic: self.topic,
                    seq: self.seq,
                    field: name,
                    value: v as u64,
                    max: u8::MAX as u64,
                }),
            },
            Slot::I32(&mut v) => self.w.u32(v as u32),
            Slot::U32(&mut v) => self.w.u32(v),
            Slot::U64(&mut v) => self.w.u64(v),
            Slot::F32(&mut v) => self.w.u32(v.to_bits()),
            Slot::F64(&mut v) => self.w.u64(v.to_bits()),
            Slot::F32Prefix {
                values,
                len,
                len_field,
            } => {
                let n = *len as usize;
                if n <= values.len() {
                    self.w.f32_seq(&values[..n]);
                } else {
                    self.fail(SchemaError::FieldOutOfRange {
                        topic: self.topic,
                        seq: self.seq,
                        field: len_field,
                        value: n as u64,
                        max: values.len() as u64,
                    });
                }
            }
        }
        Ok(())
    }
}

struct Decoder<'r, 'b> {
    r: &'r mut CdrReader<'b>,
}

impl Visitor for Decoder<'_, '_> {
    #[inline(always)]
    fn field(&mut self, name: &'static str, slot: Slot<'_>) -> Result<(), SchemaError> {
        let r = &mut *self.r;
        match slot {
            Slot::Time(stamp_ns) => *stamp_ns = r.time()?,
            Slot::Bool(v) => *v = r.bool(name)?,
            Slot::BoolU32(v) => *v = r.bool(name)? as u32,
            Slot::U8InU32(v) => *v = r.u8(name)? as u32,
            Slot::I32(v) => *v = r.u32(name)? as i32,
            Slot::U32(v) => *v = r.u32(name)?,
            Slot::U64(v) => *v = r.u64(name)?,
            Slot::F32(v) => *v = f32::from_bits(r.u32(name)?),
            Slot::F64(v) => *v = f64::from_bits(r.u64(name)?),
            Slot::F32Prefix { values, len, .. } => {
                let list = r.f32_seq(name)?;
                if list.len() > values.len() {
                    return Err(SchemaError::TooLong {
                        topic: r.topic,
                        field: name,
                        len: list.len(),
                        max: values.len(),
                    });
                }
                values[..list.len()].copy_from_slice(&list);
                *len = list.len() as u32;
            }
        }
        Ok(())
    }
}

/// Appends CDR to a buffer; offsets for alignment count from the end of the encapsulation header.
struct CdrWriter<'a> {
    out: &'a mut Vec<u8>,
    origin: usize,
}

impl<'a> CdrWriter<'a> {
    #[inline]
    fn new(out: &'a mut Vec<u8>, size_hint: usize) -> Self {
        out.reserve(4 + size_hint);
        out.extend_from_slice(&CDR_LE_HEADER);
        let origin = out.len();
        CdrWriter { out, origin }
    }

    #[inline]
    fn align(&mut self, n: usize) {
        let pos = self.out.len() - self.origin;
        let pad = (n - pos % n) % n;
        self.out.extend(std::iter::repeat_n(0u8, pad));
    }

    #[inline]
    fn u8(&mut self, v: u8) {
        self.out.push(v);
    }
    #[inline]
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    #[inline]
    fn u64(&mut self, v: u64) {
        self.align(8);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    #[inline]
    fn f32_seq(&mut self, values: &[f32]) {
        self.u32(values.len() as u32);
        if cfg!(target_endian = "little") {
            // The in-memory bytes already are the wire bytes: one copy for the whole slice.
            let bytes: &[u8] = unsafe {
                // SAFETY: f32 has no padding and any byte pattern is a valid u8; the slice covers
                // exactly the values' memory.
                std::slice::from_raw_parts(
                    values.as_ptr().cast::<u8>(),
                    std::mem::size_of_val(values),
                )
            };
            self.out.extend_from_slice(bytes);
        } else {
            for v in values {
                self.out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// Reads CDR with bounds checks on every field; never panics on any input.
struct CdrReader<'a> {
    topic: &'static str,
    body: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    #[inline]
    fn new(topic: &'static str, bytes: &'a [u8]) -> Result<Self, SchemaError> {
        if bytes.len() < 4 || bytes[0] != 0x00 || bytes[1] != 0x01 {
            return Err(SchemaError::BadEncapsulation {
                topic,
                got: bytes[..bytes.len().min(4)].to_vec(),
            });
        }
        Ok(CdrReader {
            topic,
            body: &bytes[4..],
            pos: 0,
        })
    }

    #[inline]
    fn take(
        &mut self,
        field: &'static str,
        align: usize,
        n: usize,
    ) -> Result<&'a [u8], SchemaError> {
        let start = self.pos + (align - self.pos % align) % align;
        let end = start.checked_add(n).filter(|&e| e <= self.body.len());
        let Some(end) = end else {
            return Err(SchemaError::Truncated {
                topic: self.topic,
                field,
                offset: start + 4,
                needed: n,
                len: self.body.len() + 4,
            });
        };
        self.pos = end;
        Ok(&self.body[start..end])
    }

    #[inline]
    fn u8(&mut self, field: &'static str) -> Result<u8, SchemaError> {
        Ok(self.take(field, 1, 1)?[0])
    }
    #[inline]
    fn bool(&mut self, field: &'static str) -> Result<u8, SchemaError> {
        match self.u8(field)? {
            v @ (0 | 1) => Ok(v),
            v => Err(SchemaError::InvalidValue {
                topic: self.topic,
                field,
                value: v as u64,
            }),
        }
    }
    #[inline]
    fn u32(&mut self, field: &'static str) -> Result<u32, SchemaError> {
        let b = self.take(field, 4, 4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    #[inline]
    fn u64(&mut self, field: &'static str) -> Result<u64, SchemaError> {
        let b = self.take(field, 8, 8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    #[inline]
    fn f32_seq(&mut self, field: &'static str) -> Result<Vec<f32>, SchemaError> {
        let n = self.u32(field)? as usize;
        // Checked against the remaining bytes before allocating: a corrupt count must not
        // allocate gigabytes.
        let bytes = self.take(field, 4, n.saturating_mul(4))?;
        Ok(bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }

    /// A `builtin_interfaces/Time` as a stamp in ns.
    #[inline]
    fn time(&mut self) -> Result<u64, SchemaError> {
        let sec = self.u32("stamp.sec")?;
        let nanosec = self.u32("stamp.nanosec")?;
        if sec > i32::MAX as u32 {
            return Err(SchemaError::InvalidValue {
                topic: self.topic,
                field: "stamp.sec (negative)",
                value: sec as u64,
            });
        }
        if nanosec as u64 >= NS_PER_SEC {
            return Err(SchemaError::InvalidValue {
                topic: self.topic,
                field: "stamp.nanosec",
                value: nanosec as u64,
            });
        }
        Ok(sec as u64 * NS_PER_SEC + nanosec as u64)
    }

    #[inline]
    fn finish(self) -> Result<(), SchemaError> {
        // CDR serializers may pad the message to a multiple of 4; allow up to 3 zero bytes.
        let extra = self.body.len() - self.pos;
        if extra > 3 || self.body[self.pos..].iter().any(|&b| b != 0) {
            return Err(SchemaError::TrailingBytes {
                topic: self.topic,
                extra,
                len: self.body.len() + 4,
            });
        }
        Ok(())
    }
}
