//! What a node published: message counts and an order-sensitive digest per topic, so two runs
//! can be compared message for message without recording them.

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

    /// Counts one published message `msg` (and an optional `[f32]` payload).
    pub fn count<T: Copy + iceoryx2::prelude::ZeroCopySend>(
        &mut self,
        topic: &str,
        msg: &T,
        values: &[f32],
    ) {
        // SAFETY: engram's message types are `#[repr(C)]` with explicit padding fields (sizes are
        // asserted in `messages`), so every byte is initialised.
        let head = unsafe {
            std::slice::from_raw_parts(msg as *const T as *const u8, std::mem::size_of::<T>())
        };
        let mut bytes = head.to_vec();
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
}
