//! Reading a session as far as it is whole.
//!
//! [`ReaderCore`] is sans-io: bytes go in ([`ReaderCore::insert`] / [`ReaderCore::notify_read`]),
//! records come out ([`ReaderCore::next_event`]). It walks the file with the `mcap` crate's
//! linear reader, taking each chunk as a whole record: a chunk is decompressed and its CRC
//! checked before any of its messages are handed out, so a file cut off inside a chunk (a
//! recorder killed with SIGKILL) yields every complete chunk before the cut and nothing of the
//! broken one. Reading ends at the first record that is incomplete or corrupt; what happened is
//! the [`Ending`]. No input makes it panic or allocate more than the file's size (for chunk
//! data: [`ReadOptions::max_chunk_size`]).
//!
//! [`SessionReader`] is the `std::io` adapter over a file or any reader.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Arc;

use engram_bus::schema::Channel;
use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::chunk::ChunkDecoder;
use crate::ReplayError;

/// The MCAP magic that starts (and ends) every file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Limits of a [`ReaderCore`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadOptions {
    /// Largest record the file can hold: a record claiming more is taken as a cut-off file. For a
    /// file, its length. Default: 4 GiB.
    pub max_record_len: u64,
    /// Largest uncompressed chunk accepted. Default: 256 MiB.
    pub max_chunk_size: usize,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            max_record_len: 4 << 30,
            max_chunk_size: 256 << 20,
        }
    }
}

/// A channel of the file, with its schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Channel id in the file.
    pub id: u16,
    /// Topic (`/sensors`, …).
    pub topic: String,
    /// Message encoding (`cdr`).
    pub message_encoding: String,
    /// Schema name (`engram_msgs/msg/SensorFrame`, …); empty without a schema.
    pub schema_name: String,
    /// Schema encoding (`ros2msg`).
    pub schema_encoding: String,
    /// Schema text.
    pub schema_data: Vec<u8>,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
    /// The engram channel this is, when topic and schema are engram's.
    pub engram: Option<Channel>,
}

/// One message of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMessage {
    /// Its channel.
    pub channel: Arc<ChannelInfo>,
    /// MCAP sequence number.
    pub sequence: u32,
    /// Log time, ns (engram: the message stamp).
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// The encoded message (CDR for engram channels).
    pub data: Vec<u8>,
}

/// A record of the file that a reader of sessions cares about.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// The file header.
    Header {
        /// Profile (`ros2`).
        profile: String,
        /// Library that wrote the file.
        library: String,
    },
    /// A channel, the first time it is seen.
    Channel(Arc<ChannelInfo>),
    /// A message.
    Message(RawMessage),
    /// A metadata record.
    Metadata {
        /// Record name (`engram`, `engram.recording`, …).
        name: String,
        /// Key/value pairs.
        map: BTreeMap<String, String>,
    },
}

/// How reading a file ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ending {
    /// The whole file was read: data section, summary, footer and end magic.
    Complete,
    /// Every message was read (the data section ended properly), but the summary section after it
    /// is missing or damaged.
    SummaryDamaged {
        /// What is wrong with it.
        error: String,
    },
    /// Reading stopped before the data section ended: the file is cut off (a killed recorder) or
    /// corrupt. Everything before `offset` was read.
    Damaged {
        /// Byte offset of the first record that could not be read.
        offset: u64,
        /// What is wrong there.
        error: String,
        /// Whether the file just ends there (cut off), rather than holding bad bytes.
        truncated: bool,
    },
}

impl Ending {
    /// True unless the data section is damaged.
    pub fn all_messages_read(&self) -> bool {
        !matches!(self, Ending::Damaged { .. })
    }
}

/// What [`ReaderCore::next_event`] asks for or gives.
#[derive(Debug)]
pub enum CoreEvent {
    /// Insert at most this many more bytes (or notify 0 at the end of input).
    NeedData(usize),
    /// A record.
    Item(Item),
    /// Reading has ended; every later call returns this again.
    End(Ending),
}

/// The sans-io reader core: see the module docs.
pub struct ReaderCore {
    outer: LinearReader,
    /// Reading ends at the first bad chunk, so one decoder serves the whole file.
    chunk: ChunkDecoder,
    options: ReadOptions,
    /// Offset of the next top-level record.
    offset: u64,
    queue: VecDeque<Item>,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    ending: Option<Ending>,
    data_end_seen: bool,
    /// The file was written by engram, whose data section holds only header, metadata, chunk,
    /// message index and data end records, each of its exact length: anything else is damage.
    engram_layout: bool,
    at_eof: bool,
    chunks: u64,
}

impl ReaderCore {
    /// A reader at the start of a file.
    pub fn new(options: ReadOptions) -> Self {
        let limit = usize::try_from(options.max_record_len).unwrap_or(usize::MAX);
        let outer = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_emit_chunks(true)
                .with_validate_data_section_crc(true)
                .with_validate_summary_section_crc(true)
                .with_record_length_limit(limit),
        );
        ReaderCore {
            outer,
            chunk: ChunkDecoder::new(options.max_chunk_size),
            options,
            offset: MAGIC.len() as u64,
            queue: VecDeque::new(),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            ending: None,
            data_end_seen: false,
            engram_layout: false,
            at_eof: false,
            chunks: 0,
        }
    }

    /// A buffer to copy up to `n` bytes of the file into; then call [`ReaderCore::notify_read`].
    pub fn insert(&mut self, n: usize) -> &mut [u8] {
        self.outer.insert(n)
    }

    /// Tells how many bytes were copied into the last [`ReaderCore::insert`] buffer; 0 means the
    /// input has ended.
    pub fn notify_read(&mut self, n: usize) {
        if n == 0 {
            self.at_eof = true;
        }
        self.outer.notify_read(n);
    }

    /// Complete chunks read so far.
    pub fn chunks(&self) -> u64 {
        self.chunks
    }

    /// Byte offset up to which the file has been read.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// The channels seen so far, by id.
    pub fn channels(&self) -> &HashMap<u16, Arc<ChannelInfo>> {
        &self.channels
    }

    fn end(&mut self, error: String, truncated: bool) -> CoreEvent {
        let ending = if self.data_end_seen {
            Ending::SummaryDamaged { error }
        } else {
            Ending::Damaged {
                offset: self.offset,
                error,
                truncated,
            }
        };
        self.ending = Some(ending.clone());
        CoreEvent::End(ending)
    }

    /// The next thing to do or the next record.
    pub fn next_event(&mut self) -> CoreEvent {
        loop {
            if let Some(item) = self.queue.pop_front() {
                return CoreEvent::Item(item);
            }
            if let Some(ending) = &self.ending {
                return CoreEvent::End(ending.clone());
            }
            let event = match self.outer.next_event() {
                None => {
                    self.ending = Some(Ending::Complete);
                    continue;
                }
                Some(Err(e)) => {
                    let truncated = matches!(
                        e,
                        mcap::McapError::UnexpectedEof | mcap::McapError::RecordTooLarge { .. }
                    ) && self.at_eof_or_short(&e);
                    let msg = if truncated {
                        format!("the file ends inside the record at byte {} ({e}): it was cut off, e.g. a recorder killed before it finished", self.offset)
                    } else {
                        format!("{e}")
                    };
                    let msg = if self.offset == MAGIC.len() as u64
                        && matches!(e, mcap::McapError::BadMagic)
                    {
                        "not an MCAP file (bad magic at byte 0)".to_string()
                    } else {
                        msg
                    };
                    return self.end(msg, truncated);
                }
                Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                    return CoreEvent::NeedData(n.min(16 << 20));
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => (opcode, data.to_vec()),
            };
            let (opcode, data) = event;
            let record_len = 9 + data.len() as u64;
            if let Err(error) = self.handle_top(opcode, &data) {
                return self.end(error, false);
            }
            self.offset += record_len;
        }
    }

    /// Whether an error at the current record means the file simply stops there.
    fn at_eof_or_short(&self, e: &mcap::McapError) -> bool {
        match e {
            mcap::McapError::UnexpectedEof => true,
            // A record longer than the whole file: the placeholder length of a chunk that was
            // never finished, or a cut-off file.
            mcap::McapError::RecordTooLarge { len, .. } => *len > self.options.max_record_len,
            _ => false,
        }
    }

    fn handle_top(&mut self, opcode: u8, data: &[u8]) -> Result<(), String> {
        if opcode == op::CHUNK {
            self.read_chunk(data)
                .map_err(|e| format!("chunk at byte {} is corrupt: {e}", self.offset))?;
            self.chunks += 1;
            return Ok(());
        }
        if opcode == op::DATA_END {
            self.data_end_seen = true;
            return Ok(());
        }
        if self.data_end_seen {
            // The summary section repeats what the data section said; nothing new in it.
            return Ok(());
        }
        if self.engram_layout {
            check_engram_layout(opcode, data)
                .map_err(|e| format!("record at byte {} is corrupt: {e}", self.offset))?;
        }
        self.handle_record(opcode, data).map_err(|e| {
            format!(
                "record (opcode 0x{opcode:02x}) at byte {} is corrupt: {e}",
                self.offset
            )
        })
    }

    fn read_chunk(&mut self, data: &[u8]) -> Result<(), String> {
        let records = self.chunk.decode(data)?;
        // The whole chunk checked out: now hand out its records.
        for (opcode, data) in records {
            self.handle_record(opcode, &data)?;
        }
        Ok(())
    }

    fn handle_record(&mut self, opcode: u8, data: &[u8]) -> Result<(), String> {
        let record = mcap::parse_record(opcode, data).map_err(|e| e.to_string())?;
        match record {
            Record::Header(h) => {
                self.engram_layout = h.library.starts_with("engram-");
                self.queue.push_back(Item::Header {
                    profile: h.profile,
                    library: h.library,
                });
            }
            Record::Schema { header, data } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                if self.channels.contains_key(&c.id) {
                    return Ok(());
                }
                let (schema_name, schema_encoding, schema_data) = if c.schema_id == 0 {
                    Default::default()
                } else {
                    self.schemas.get(&c.schema_id).cloned().ok_or_else(|| {
                        format!(
                            "channel {} ({}) names schema {} that was not defined before it",
                            c.id, c.topic, c.schema_id
                        )
                    })?
                };
                let engram = Channel::from_name(&c.topic)
                    .ok()
                    .filter(|ch| ch.schema_name() == schema_name && c.topic == ch.mcap_topic());
                let info = Arc::new(ChannelInfo {
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema_name,
                    schema_encoding,
                    schema_data,
                    metadata: c.metadata,
                    engram,
                });
                self.channels.insert(c.id, info.clone());
                self.queue.push_back(Item::Channel(info));
            }
            Record::Message { header, data } => {
                let channel = self
                    .channels
                    .get(&header.channel_id)
                    .cloned()
                    .ok_or_else(|| {
                        format!(
                            "message on channel {} that was not defined before it",
                            header.channel_id
                        )
                    })?;
                self.queue.push_back(Item::Message(RawMessage {
                    channel,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                }));
            }
            Record::Metadata(m) => self.queue.push_back(Item::Metadata {
                name: m.name,
                map: m.metadata,
            }),
            _ => {}
        }
        Ok(())
    }
}

fn le_u32(data: &[u8], at: usize) -> Option<u64> {
    let b = data.get(at..at + 4)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
}

/// Checks a top-level data-section record of an engram-written file: its opcode is one engram
/// writes there and its length is exactly what its fields take. Without this a flipped length
/// bit makes a reader skip whole chunks, or a flipped opcode turns an index into a message,
/// before the data section CRC at the end could tell.
fn check_engram_layout(opcode: u8, data: &[u8]) -> Result<(), String> {
    let len = data.len() as u64;
    let expected = match opcode {
        op::HEADER => le_u32(data, 0).and_then(|p| Some(8 + p + le_u32(data, 4 + p as usize)?)),
        op::METADATA => le_u32(data, 0).and_then(|n| Some(8 + n + le_u32(data, 4 + n as usize)?)),
        op::MESSAGE_INDEX => le_u32(data, 2).filter(|n| n % 16 == 0).map(|n| 6 + n),
        op::DATA_END => Some(4),
        // Checked in read_chunk.
        op::CHUNK => Some(len),
        _ => {
            return Err(format!(
                "opcode 0x{opcode:02x} does not belong in the data section of an engram session"
            ))
        }
    };
    match expected {
        Some(e) if e == len => Ok(()),
        Some(e) => Err(format!(
            "opcode 0x{opcode:02x} record is {len} bytes long but its fields take {e}"
        )),
        None => Err(format!(
            "opcode 0x{opcode:02x} record of {len} bytes is too short for its fields"
        )),
    }
}

/// Reads a session from a file (or any reader) as far as it is whole; see the module docs.
///
/// Iterating yields the [`Item`]s; an `Err` is an I/O error. When iteration ends,
/// [`SessionReader::ending`] tells whether the file was whole.
pub struct SessionReader<R: Read> {
    core: ReaderCore,
    input: R,
    label: String,
    ending: Option<Ending>,
    failed: bool,
}

impl SessionReader<BufReader<File>> {
    /// Opens `path`. Fails when it cannot be opened or does not start with the MCAP magic.
    pub fn open(path: &Path) -> Result<Self, ReplayError> {
        let label = path.display().to_string();
        let io = |source| ReplayError::Io {
            path: label.clone(),
            source,
        };
        let mut file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let mut magic = [0u8; 8];
        let n = read_full(&mut file, &mut magic).map_err(io)?;
        if n < 8 || &magic != MAGIC {
            return Err(ReplayError::NotMcap {
                path: label,
                got: magic[..n].to_vec(),
            });
        }
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        let options = ReadOptions {
            max_record_len: len,
            ..Default::default()
        };
        Ok(SessionReader::new(
            BufReader::with_capacity(1 << 20, file),
            label,
            options,
        ))
    }
}

fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

impl<R: Read> SessionReader<R> {
    /// Reads from `input`; `label` names it in errors.
    pub fn new(input: R, label: String, options: ReadOptions) -> Self {
        SessionReader {
            core: ReaderCore::new(options),
            input,
            label,
            ending: None,
            failed: false,
        }
    }

    /// How reading ended (`None` while items remain).
    pub fn ending(&self) -> Option<&Ending> {
        self.ending.as_ref()
    }

    /// Complete chunks read so far.
    pub fn chunks(&self) -> u64 {
        self.core.chunks()
    }

    /// The channels seen so far, by id.
    pub fn channels(&self) -> &HashMap<u16, Arc<ChannelInfo>> {
        self.core.channels()
    }

    /// An error when the data section was damaged (for callers that must have every message).
    pub fn check_ending(&self) -> Result<(), ReplayError> {
        match &self.ending {
            Some(Ending::Damaged {
                offset,
                error,
                truncated,
            }) => Err(ReplayError::Damaged {
                path: self.label.clone(),
                offset: *offset,
                error: error.clone(),
                truncated: *truncated,
            }),
            _ => Ok(()),
        }
    }
}

impl<R: Read> Iterator for SessionReader<R> {
    type Item = Result<Item, ReplayError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            match self.core.next_event() {
                CoreEvent::Item(item) => return Some(Ok(item)),
                CoreEvent::End(ending) => {
                    self.ending = Some(ending);
                    return None;
                }
                CoreEvent::NeedData(n) => {
                    let buf = self.core.insert(n.max(1));
                    match self.input.read(buf) {
                        Ok(k) => self.core.notify_read(k),
                        // Nothing was copied: the next `next_event` asks again.
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(source) => {
                            self.failed = true;
                            return Some(Err(ReplayError::Io {
                                path: self.label.clone(),
                                source,
                            }));
                        }
                    }
                }
            }
        }
    }
}

/// Reads a whole file into memory: its items and how reading ended.
pub fn read_all(path: &Path) -> Result<(Vec<Item>, Ending), ReplayError> {
    let mut reader = SessionReader::open(path)?;
    let mut items = Vec::new();
    for item in reader.by_ref() {
        items.push(item?);
    }
    let ending = reader.ending().cloned().unwrap_or(Ending::Complete);
    Ok((items, ending))
}

/// The metadata record `name` of the session at `path`, if it has one before its first message
/// (engram writes the session's metadata, `engram`, right after the header).
pub fn read_metadata(
    path: &Path,
    name: &str,
) -> Result<Option<BTreeMap<String, String>>, ReplayError> {
    let mut reader = SessionReader::open(path)?;
    for item in reader.by_ref() {
        match item? {
            Item::Metadata { name: n, map } if n == name => return Ok(Some(map)),
            Item::Message(_) => break,
            _ => {}
        }
    }
    Ok(None)
}
