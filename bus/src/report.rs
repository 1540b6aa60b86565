//! What a node published: message counts and an order-sensitive digest per topic, so two runs
//! can be compared message for message without recording them.

use bytemuck::NoUninit;
use serde::{Deserialize, Serialize};

/// Count and FNV-1a digest of the messages one node published on one topic.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicCount {
    /// Topic name (`sensors`, …).
    pub topic: String,
    /// Messages published.
    pub count: u64,
    /// FNV-1a 64 over every message's bytes, in order.
    pub digest: u64,
}

/// What a recorder took off one topic.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RecordedCount {
    /// Topic name.
    pub topic: String,
    /// Messages written to the file.
    pub written: u64,
    /// Messages the bus dropped before the recorder took them.
    pub lost: u64,
}

/// A node's report at exit.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NodeReport {
    /// Node kind (`sim`, `aravq`, …).
    pub node: String,
    /// Per topic published.
    pub published: Vec<TopicCount>,
    /// Inputs refused (bad frames, …), with what they were.
    pub rejected: u64,
    /// Free-form facts worth printing (`model_vectors = 6`, …).
    pub notes: Vec<(String, String)>,
    /// A recorder's counts per topic (empty for other nodes).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub recorded: Vec<RecordedCount>,
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

impl NodeReport {
    /// An empty report for `node`.
    pub fn new(node: &str) -> Self {
        Self {
            node: node.to_string(),
            ..Default::default()
        }
    }

    /// Counts one published message given as bytes.
    pub fn count_bytes(&mut self, topic: &str, bytes: &[u8]) {
        let entry = match self.published.iter_mut().position(|t| t.topic == topic) {
            Some(i) => &mut self.published[i],
            None => {
                self.published.push(TopicCount {
                    topic: topic.to_string(),
                    count: 0,
                    digest: FNV_OFFSET,
                });
                self.published.last_mut().expect("just pushed")
            }
        };
        entry.count += 1;
        let mut h = entry.digest;
        for b in bytes {
            h ^= *b as u64;
            h = h.wrapping_mul(FNV_PRIME);
        }
        entry.digest = h;
    }

    /// Counts one published message `msg` (and an optional `[f32]` payload): its bytes as they
    /// are in memory, then the payload's little-endian bytes.
    ///
    /// `T` must be [`NoUninit`] (every byte initialised; its derive refuses a type with
    /// padding), so reading it as bytes is sound for any caller's type:
    ///
    /// ```compile_fail
    /// #[derive(Clone, Copy)]
    /// #[repr(C)]
    /// struct Padded { flag: u8, value: u32 } // three padding bytes after `flag`
    /// let mut report = engram_bus::NodeReport::new("x");
    /// report.count("t", &Padded { flag: 1, value: 2 }, &[]);
    /// ```
    pub fn count<T: NoUninit>(&mut self, topic: &str, msg: &T, values: &[f32]) {
        let head = bytemuck::bytes_of(msg);
        let mut bytes = Vec::with_capacity(head.len() + 4 * values.len());
        bytes.extend_from_slice(head);
        for v in values {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        self.count_bytes(topic, &bytes);
    }

    /// Adds a note.
    pub fn note(&mut self, key: &str, value: impl ToString) {
        self.notes.push((key.to_string(), value.to_string()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_depends_on_content_and_order() {
        let mut a = NodeReport::new("x");
        a.count_bytes("t", b"one");
        a.count_bytes("t", b"two");
        let mut b = NodeReport::new("x");
        b.count_bytes("t", b"two");
        b.count_bytes("t", b"one");
        assert_eq!(a.published[0].count, 2);
        assert_ne!(a.published[0].digest, b.published[0].digest);
    }

    #[test]
    fn a_message_counts_as_its_fields_bytes_in_order_then_its_payload() {
        let h = crate::SensorHeader {
            seq: 7,
            stamp_ns: 1_400_000_000,
            episode: 2,
            len: 2,
        };
        let mut counted = NodeReport::new("x");
        counted.count("sensors", &h, &[0.5, -1.0]);
        // The bytes of the struct as the fields lay them out (repr(C), no padding), by hand.
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&h.seq.to_ne_bytes());
        bytes.extend_from_slice(&h.stamp_ns.to_ne_bytes());
        bytes.extend_from_slice(&h.episode.to_ne_bytes());
        bytes.extend_from_slice(&h.len.to_ne_bytes());
        bytes.extend_from_slice(&0.5f32.to_le_bytes());
        bytes.extend_from_slice(&(-1.0f32).to_le_bytes());
        let mut by_hand = NodeReport::new("x");
        by_hand.count_bytes("sensors", &bytes);
        assert_eq!(counted.published, by_hand.published);
    }
}
