//! [`SessionWriter`]: engram messages → one MCAP file, with no bus in it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use engram_bus::schema::{self, Channel, Message, Topic};
use engram_bus::SensorHeader;
use engram_scene::{SceneMessage, SceneTopic};
use mcap::records::{MessageHeader, Metadata};

use crate::RecorderError;

/// Name of the metadata record that describes the session (written first).
pub const METADATA_NAME: &str = "engram";
/// Name of the metadata record with the recorder's own counts (written by [`SessionWriter::finish`]).
pub const RECORDING_METADATA_NAME: &str = "engram.recording";
/// Library string in the MCAP header.
pub const LIBRARY: &str = concat!("engram-recorder ", env!("CARGO_PKG_VERSION"));

/// What the session was: written as the metadata record [`METADATA_NAME`].
///
/// Keys: `pipeline`, `config` (the pipeline config text), `engram_version`, `aravq.<name>` for
/// each ARAVQ parameter, and each `extra` key as given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionMetadata {
    /// Pipeline name. Default: empty.
    pub pipeline: String,
    /// The pipeline config, as text (TOML). Default: empty.
    pub config: String,
    /// engram's version. Default: this crate's version.
    pub engram_version: String,
    /// ARAVQ parameters by name (`delta`, `epsilon`, `n`, `beta`, …), formatted by the caller.
    /// Default: none.
    pub aravq: BTreeMap<String, String>,
    /// Any other key/value pairs. Default: none.
    pub extra: BTreeMap<String, String>,
}

impl Default for SessionMetadata {
    fn default() -> Self {
        Self {
            pipeline: String::new(),
            config: String::new(),
            engram_version: env!("CARGO_PKG_VERSION").to_string(),
            aravq: BTreeMap::new(),
            extra: BTreeMap::new(),
        }
    }
}

impl SessionMetadata {
    /// The key/value map of the metadata record.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut map = self.extra.clone();
        map.insert("pipeline".into(), self.pipeline.clone());
        map.insert("config".into(), self.config.clone());
        map.insert("engram_version".into(), self.engram_version.clone());
        for (k, v) in &self.aravq {
            map.insert(format!("aravq.{k}"), v.clone());
        }
        map
    }

    /// Reads the metadata back from a record's map (unknown keys go to `extra`).
    pub fn from_map(map: &BTreeMap<String, String>) -> Self {
        let mut out = SessionMetadata {
            engram_version: String::new(),
            ..Default::default()
        };
        for (k, v) in map {
            match k.as_str() {
                "pipeline" => out.pipeline = v.clone(),
                "config" => out.config = v.clone(),
                "engram_version" => out.engram_version = v.clone(),
                _ => match k.strip_prefix("aravq.") {
                    Some(name) => {
                        out.aravq.insert(name.to_string(), v.clone());
                    }
                    None => {
                        out.extra.insert(k.clone(), v.clone());
                    }
                },
            }
        }
        out
    }
}

/// Options of a [`SessionWriter`].
#[derive(Debug, Clone, PartialEq)]
pub struct SessionOptions {
    /// Longest time a message waits in an open chunk: the writer closes the chunk (and flushes the
    /// file) when this much time has passed since the last close, so a killed recorder loses at
    /// most this much. Default: 500 ms.
    pub flush_interval: Duration,
    /// Target uncompressed chunk size; a chunk also closes when it grows past this. Default: 1 MiB.
    pub chunk_size: u64,
    /// Compress chunks with zstd. Default: true.
    pub zstd: bool,
    /// zstd level; 0 means zstd's default (3). Default: 1, zstd's fastest, which on a session
    /// also makes a smaller file than 3 (BENCHMARKS.md, issue 24).
    pub compression_level: u32,
    /// zstd worker threads; 0 compresses on the writing thread. Default: 0 (a pipeline host has
    /// few cores to spare).
    pub compression_threads: u32,
    /// Channels declared in the file up front (a message of another channel is declared when it
    /// first comes). Default: all.
    pub channels: Vec<Channel>,
    /// The session description. Default: [`SessionMetadata::default`].
    pub metadata: SessionMetadata,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self {
            flush_interval: Duration::from_millis(500),
            chunk_size: 1024 * 1024,
            zstd: true,
            compression_level: 1,
            compression_threads: 0,
            channels: Channel::ALL.to_vec(),
            metadata: SessionMetadata::default(),
        }
    }
}

impl SessionOptions {
    /// Sets [`SessionOptions::flush_interval`].
    pub fn with_flush_interval(mut self, interval: Duration) -> Self {
        self.flush_interval = interval;
        self
    }
    /// Sets [`SessionOptions::channels`].
    pub fn with_channels(mut self, channels: Vec<Channel>) -> Self {
        self.channels = channels;
        self
    }
    /// Sets [`SessionOptions::metadata`].
    pub fn with_metadata(mut self, metadata: SessionMetadata) -> Self {
        self.metadata = metadata;
        self
    }
}

/// What a finished session holds.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SessionSummary {
    /// Messages written per channel (channels declared but empty have 0).
    pub messages: BTreeMap<Channel, u64>,
    /// CDR bytes written per channel.
    pub bytes: BTreeMap<Channel, u64>,
    /// Scene messages written per scene channel (`/scene/*`, `/tf`; channels never written are
    /// absent).
    pub scene: BTreeMap<SceneTopic, u64>,
    /// Chunks in the file.
    pub chunks: u64,
    /// Smallest and largest message stamp, ns (`None` without messages).
    pub stamp_range: Option<(u64, u64)>,
}

impl SessionSummary {
    /// All messages of engram's topics written (the scene's are in [`SessionSummary::scene`]).
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }
}

const N_TOPICS: usize = Channel::ALL.len();
const N_SCENE: usize = SceneTopic::ALL.len();

/// The QoS rosbag2 records for a latched topic (reliable, transient local, keep last 1), so a
/// ROS 2 player republishes it latched; other channels record an empty string ("unknown").
const LATCHED_QOS: &str = "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  \
deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    \
nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    \
nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// Position of `ch` in per-channel arrays ([`Channel::ALL`] is in declaration order).
fn index(ch: Channel) -> usize {
    ch as usize
}

/// Writes engram messages to an MCAP file: ROS 2 profile, CDR messages, `ros2msg` schemas, zstd
/// chunks closed at least every [`SessionOptions::flush_interval`], log and publish time from the
/// message stamps.
///
/// The writer flushes on its own when a write comes after the interval; a caller that may go
/// quiet calls [`SessionWriter::tick`] now and then. [`SessionWriter::finish`] writes the index and
/// summary; dropping the writer finishes it too, ignoring errors.
pub struct SessionWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    label: String,
    channel_ids: [Option<u16>; N_TOPICS],
    counts: [u64; N_TOPICS],
    bytes: [u64; N_TOPICS],
    sequence: [u32; N_TOPICS],
    scene_ids: [Option<u16>; N_SCENE],
    scene_counts: [u64; N_SCENE],
    buf: Vec<u8>,
    flush_interval: Duration,
    last_flush: Instant,
    pending: bool,
    stamp_range: Option<(u64, u64)>,
    pipeline: String,
}

impl SessionWriter<BufWriter<File>> {
    /// Creates the file at `path` (replacing one that is there) and writes the header, schemas,
    /// channels and metadata.
    pub fn create(path: &Path, options: SessionOptions) -> Result<Self, RecorderError> {
        let file = File::create(path).map_err(|source| RecorderError::Io {
            path: path.display().to_string(),
            what: "create",
            source,
        })?;
        Self::new(
            BufWriter::with_capacity(256 * 1024, file),
            path.display().to_string(),
            options,
        )
    }
}

impl<W: Write + Seek> SessionWriter<W> {
    /// Starts a session on `w`; `label` names it in errors (a path, or `<memory>`).
    pub fn new(w: W, label: String, options: SessionOptions) -> Result<Self, RecorderError> {
        if options.flush_interval.is_zero() {
            return Err(RecorderError::InvalidOption {
                option: "flush_interval",
                value: "0 s".into(),
                expected: "a positive duration",
            });
        }
        let mut write_options = mcap::WriteOptions::new()
            .profile(schema::PROFILE)
            .library(LIBRARY)
            .chunk_size(Some(options.chunk_size))
            .compression(options.zstd.then_some(mcap::Compression::Zstd))
            .compression_threads(options.compression_threads);
        if options.compression_level != 0 {
            write_options = write_options.compression_level(options.compression_level);
        }
        let writer = write_options
            .create(w)
            .map_err(|e| RecorderError::mcap(&label, "start", e))?;
        let mut this = SessionWriter {
            writer,
            label,
            channel_ids: [None; N_TOPICS],
            counts: [0; N_TOPICS],
            bytes: [0; N_TOPICS],
            sequence: [0; N_TOPICS],
            scene_ids: [None; N_SCENE],
            scene_counts: [0; N_SCENE],
            buf: Vec::with_capacity(256),
            flush_interval: options.flush_interval,
            last_flush: Instant::now(),
            pending: false,
            stamp_range: None,
            pipeline: options.metadata.pipeline.clone(),
        };
        let metadata = Metadata {
            name: METADATA_NAME.into(),
            metadata: options.metadata.to_map(),
        };
        this.writer
            .write_metadata(&metadata)
            .map_err(|e| RecorderError::mcap(&this.label, "write metadata", e))?;
        for ch in options.channels {
            this.declare(ch)?;
        }
        Ok(this)
    }

    fn declare(&mut self, ch: Channel) -> Result<u16, RecorderError> {
        if let Some(id) = self.channel_ids[index(ch)] {
            return Ok(id);
        }
        let mut meta = BTreeMap::new();
        meta.insert("engram.topic".to_string(), ch.name().to_string());
        if !self.pipeline.is_empty() {
            meta.insert("engram.pipeline".to_string(), self.pipeline.clone());
        }
        // rosbag2 writes the QoS it offered; readers treat an empty string as "unknown".
        meta.insert("offered_qos_profiles".to_string(), String::new());
        let id = self.add_channel(ch.schema_name(), ch.schema_text(), ch.mcap_topic(), &meta)?;
        self.channel_ids[index(ch)] = Some(id);
        Ok(id)
    }

    /// Adds a `ros2msg` schema and a CDR channel of it on `topic`.
    fn add_channel(
        &mut self,
        schema_name: &str,
        schema_text: &str,
        topic: &str,
        meta: &BTreeMap<String, String>,
    ) -> Result<u16, RecorderError> {
        let label = &self.label;
        let schema_id = self
            .writer
            .add_schema(schema_name, schema::SCHEMA_ENCODING, schema_text.as_bytes())
            .map_err(|e| RecorderError::mcap(label, "add schema", e))?;
        self.writer
            .add_channel(schema_id, topic, schema::MESSAGE_ENCODING, meta)
            .map_err(|e| RecorderError::mcap(label, "add channel", e))
    }

    /// Writes one message on channel `id`, log and publish time its stamp (the caller counts it,
    /// then closes the chunk if due: [`SessionWriter::tick`]).
    fn put(
        &mut self,
        id: u16,
        sequence: u32,
        stamp_ns: u64,
        data: &[u8],
    ) -> Result<(), RecorderError> {
        let header = MessageHeader {
            channel_id: id,
            sequence,
            log_time: stamp_ns,
            publish_time: stamp_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| RecorderError::mcap(&self.label, "write message", e))?;
        self.pending = true;
        Ok(())
    }

    /// Writes one already CDR-encoded message of `ch` (as [`schema`] encodes it).
    pub fn write_cdr(
        &mut self,
        ch: Channel,
        stamp_ns: u64,
        cdr: &[u8],
    ) -> Result<(), RecorderError> {
        let id = self.declare(ch)?;
        let i = index(ch);
        // Per-channel MCAP sequence (wraps after 2^32 messages; `seq` is in the payload).
        let sequence = self.sequence[i];
        self.sequence[i] = sequence.wrapping_add(1);
        self.put(id, sequence, stamp_ns, cdr)?;
        self.counts[i] += 1;
        self.bytes[i] += cdr.len() as u64;
        self.stamp_range = Some(match self.stamp_range {
            None => (stamp_ns, stamp_ns),
            Some((a, b)) => (a.min(stamp_ns), b.max(stamp_ns)),
        });
        self.tick()?;
        Ok(())
    }

    fn declare_scene(&mut self, t: SceneTopic) -> Result<u16, RecorderError> {
        if let Some(id) = self.scene_ids[t as usize] {
            return Ok(id);
        }
        let qos = if t.latched() { LATCHED_QOS } else { "" };
        let meta = BTreeMap::from([("offered_qos_profiles".to_string(), qos.to_string())]);
        let id = self.add_channel(t.schema_name(), t.schema_text(), t.topic(), &meta)?;
        self.scene_ids[t as usize] = Some(id);
        Ok(id)
    }

    /// Writes one scene message (`engram_scene`): a standard ROS 2 message of the robot's world,
    /// on its own channel beside engram's topics.
    pub fn write_scene(&mut self, m: &SceneMessage) -> Result<(), RecorderError> {
        let id = self.declare_scene(m.topic)?;
        let i = m.topic as usize;
        self.put(id, self.scene_counts[i] as u32, m.stamp_ns, &m.data)?;
        self.scene_counts[i] += 1;
        self.tick()?;
        Ok(())
    }

    fn write_encoded(
        &mut self,
        ch: Channel,
        stamp_ns: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), schema::SchemaError>,
    ) -> Result<(), RecorderError> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let result = encode(&mut buf)
            .map_err(RecorderError::Schema)
            .and_then(|()| self.write_cdr(ch, stamp_ns, &buf));
        self.buf = buf;
        result
    }

    /// Writes one message of topic `T` (`payload`: a slice topic's values, else empty).
    pub fn write<T: Topic>(&mut self, msg: &T, payload: &[f32]) -> Result<(), RecorderError> {
        self.write_encoded(T::CHANNEL, msg.stamp_ns(), |b| {
            schema::encode(msg, payload, b)
        })
    }

    /// Writes a `sensors` frame (the one topic every source records).
    pub fn write_sensors(
        &mut self,
        header: &SensorHeader,
        values: &[f32],
    ) -> Result<(), RecorderError> {
        self.write(header, values)
    }

    /// Writes a message of any channel.
    pub fn write_message(&mut self, m: &Message) -> Result<(), RecorderError> {
        self.write_encoded(m.topic(), m.stamp_ns(), |b| m.encode(b))
    }

    /// Closes the open chunk when [`SessionOptions::flush_interval`] has passed since the last
    /// close. Returns whether it did.
    pub fn tick(&mut self) -> Result<bool, RecorderError> {
        if self.pending && self.last_flush.elapsed() >= self.flush_interval {
            self.flush()?;
            return Ok(true);
        }
        Ok(false)
    }

    /// Time until [`SessionWriter::tick`] will close the open chunk (`None`: no chunk is open).
    pub fn until_flush(&self) -> Option<Duration> {
        self.pending.then(|| {
            self.flush_interval
                .saturating_sub(self.last_flush.elapsed())
        })
    }

    /// Closes the open chunk now and flushes the file: everything written so far survives a kill.
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        self.writer
            .flush()
            .map_err(|e| RecorderError::mcap(&self.label, "flush", e))?;
        self.last_flush = Instant::now();
        self.pending = false;
        Ok(())
    }

    /// Messages written to `ch` so far.
    pub fn message_count(&self, ch: Channel) -> u64 {
        self.counts[index(ch)]
    }

    /// All messages written so far.
    pub fn total_messages(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Writes `recording` (if any) as the metadata record [`RECORDING_METADATA_NAME`], then the
    /// index and summary section; returns what the file holds.
    pub fn finish(
        mut self,
        recording: Option<BTreeMap<String, String>>,
    ) -> Result<SessionSummary, RecorderError> {
        if let Some(map) = recording {
            self.writer
                .write_metadata(&Metadata {
                    name: RECORDING_METADATA_NAME.into(),
                    metadata: map,
                })
                .map_err(|e| RecorderError::mcap(&self.label, "write metadata", e))?;
        }
        let summary = self
            .writer
            .finish()
            .map_err(|e| RecorderError::mcap(&self.label, "finish", e))?;
        let mut out = SessionSummary {
            chunks: summary.chunk_indexes.len() as u64,
            stamp_range: self.stamp_range,
            ..Default::default()
        };
        for ch in Channel::ALL {
            if self.channel_ids[index(ch)].is_some() {
                out.messages.insert(ch, self.counts[index(ch)]);
                out.bytes.insert(ch, self.bytes[index(ch)]);
            }
        }
        for t in SceneTopic::ALL {
            if self.scene_ids[t as usize].is_some() {
                out.scene.insert(t, self.scene_counts[t as usize]);
            }
        }
        Ok(out)
    }

    /// Finishes the file and hands back the underlying writer (for in-memory sessions).
    pub fn into_inner(mut self) -> Result<W, RecorderError> {
        self.writer
            .finish()
            .map_err(|e| RecorderError::mcap(&self.label, "finish", e))?;
        let SessionWriter { writer, .. } = self;
        Ok(writer.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn frame(seq: u64) -> SensorHeader {
        SensorHeader {
            seq,
            stamp_ns: seq * 200_000_000,
            episode: 0,
            len: 3,
        }
    }

    fn read_back(bytes: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
        mcap::MessageStream::new(bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.topic.clone(), m.log_time, m.data.into_owned())
            })
            .collect()
    }

    #[test]
    fn a_session_reads_back_with_the_mcap_crate() {
        let mut w = SessionWriter::new(
            Cursor::new(Vec::new()),
            "<memory>".into(),
            SessionOptions::default(),
        )
        .unwrap();
        for seq in 0..10 {
            w.write_sensors(&frame(seq), &[seq as f32, 1.0, 2.0])
                .unwrap();
        }
        let bytes = w.into_inner().unwrap().into_inner();
        let msgs = read_back(&bytes);
        assert_eq!(msgs.len(), 10);
        for (i, (topic, log_time, data)) in msgs.iter().enumerate() {
            assert_eq!(topic, "/sensors");
            assert_eq!(*log_time, i as u64 * 200_000_000);
            let m = Message::decode(Channel::Sensors, data).unwrap();
            assert_eq!(m.seq(), i as u64);
        }
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(
            summary.channels.len(),
            Channel::ALL.len(),
            "all channels declared up front"
        );
        let schema = summary
            .channels
            .values()
            .find(|c| c.topic == "/sensors")
            .unwrap()
            .schema
            .clone()
            .unwrap();
        assert_eq!(schema.name, "engram_msgs/msg/SensorFrame");
        assert_eq!(schema.encoding, "ros2msg");
    }

    #[test]
    fn flush_closes_a_chunk_each_time() {
        let mut w = SessionWriter::new(
            Cursor::new(Vec::new()),
            "<memory>".into(),
            SessionOptions::default(),
        )
        .unwrap();
        for seq in 0..6 {
            w.write_sensors(&frame(seq), &[0.0; 3]).unwrap();
            w.flush().unwrap();
        }
        let summary = w.finish(None).unwrap();
        // One chunk for the up-front channel records plus one per flushed message.
        assert!(summary.chunks >= 6, "{}", summary.chunks);
        assert_eq!(summary.messages[&Channel::Sensors], 6);
        assert_eq!(summary.stamp_range, Some((0, 1_000_000_000)));
    }

    #[test]
    fn the_timer_closes_the_chunk() {
        let mut w = SessionWriter::new(
            Cursor::new(Vec::new()),
            "<memory>".into(),
            SessionOptions::default().with_flush_interval(Duration::from_millis(5)),
        )
        .unwrap();
        w.write_sensors(&frame(0), &[0.0; 3]).unwrap();
        assert!(w.until_flush().is_some());
        std::thread::sleep(Duration::from_millis(8));
        assert!(w.tick().unwrap(), "a chunk was open past the interval");
        assert!(w.until_flush().is_none());
        assert!(!w.tick().unwrap(), "nothing to flush");
    }

    #[test]
    fn metadata_round_trips_through_the_map() {
        let mut m = SessionMetadata {
            pipeline: "p".into(),
            config: "[aravq]\ndelta = 0.3\n".into(),
            ..Default::default()
        };
        m.aravq.insert("delta".into(), "0.3".into());
        m.extra.insert("seed".into(), "7".into());
        assert_eq!(SessionMetadata::from_map(&m.to_map()), m);
    }

    #[test]
    fn a_zero_flush_interval_is_refused() {
        let err = SessionWriter::new(
            Cursor::new(Vec::new()),
            "x".into(),
            SessionOptions::default().with_flush_interval(Duration::ZERO),
        )
        .err()
        .unwrap();
        assert!(err.to_string().contains("flush_interval"), "{err}");
    }
}
