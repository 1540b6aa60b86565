//! `engram recover`: a complete, indexed copy of what a damaged session still holds.
//!
//! The file is walked record by record. A chunk is copied only when it is whole: its header is
//! consistent, it decompresses, and its CRC matches. A bad chunk is skipped and reported by its
//! offset, and the walk goes on after it — by the record's length when the record there looks
//! sound, else by scanning forward for the next chunk that checks out (its CRC makes a false
//! match practically impossible). Channels a skipped chunk defined are taken from the file's
//! summary section when it is intact, so the messages of the later chunks are kept too.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::{op, MessageHeader, Metadata, Record};
use serde::Serialize;

use crate::chunk::{ChunkDecoder, Records, CHUNK_HEADER_FIXED};
use crate::reader::MAGIC;
use crate::ReplayError;

/// Name of the metadata record `recover` adds to the copy.
pub const RECOVERED_METADATA_NAME: &str = "engram.recovered";

/// Largest uncompressed chunk accepted (as the reader's default).
const MAX_CHUNK: usize = 256 << 20;

/// A chunk that was not copied.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct BadChunk {
    /// Byte offset of the chunk record in the input.
    pub offset: u64,
    /// What is wrong with it.
    pub error: String,
}

/// What [`recover`] copied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecoverSummary {
    /// Messages copied, by topic.
    pub messages: BTreeMap<String, u64>,
    /// Whole chunks copied.
    pub chunks: u64,
    /// Chunks skipped because they are damaged, in file order.
    pub bad_chunks: Vec<BadChunk>,
    /// Messages of whole chunks whose channel is defined nowhere readable (not copied).
    pub orphaned_messages: u64,
    /// Bytes of the input skipped over (bad chunks and what a scan passed over).
    pub skipped_bytes: u64,
    /// Whether the channels a bad chunk defined came from the summary section.
    pub channels_from_summary: bool,
    /// What was wrong with the input (`None`: it was whole, the copy is the same data).
    pub damage: Option<String>,
}

impl RecoverSummary {
    /// All messages copied.
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }

    /// Whether the input was damaged in any way.
    pub fn is_damaged(&self) -> bool {
        self.damage.is_some() || !self.bad_chunks.is_empty()
    }

    /// The report `engram recover` prints.
    pub fn to_text(&self, input: &Path, output: &Path) -> String {
        let mut s = String::new();
        let total = self.chunks + self.bad_chunks.len() as u64;
        let _ = writeln!(
            s,
            "{}: copied {} messages from {} of {} chunks into {}",
            input.display(),
            self.total_messages(),
            self.chunks,
            total,
            output.display()
        );
        for b in &self.bad_chunks {
            let _ = writeln!(s, "  skipped the chunk at byte {}: {}", b.offset, b.error);
        }
        if self.orphaned_messages > 0 {
            let _ = writeln!(
                s,
                "  {} messages of whole chunks dropped: their channel was defined only in a lost part",
                self.orphaned_messages
            );
        }
        if self.channels_from_summary {
            let _ = writeln!(
                s,
                "  channels of skipped chunks taken from the summary section"
            );
        }
        for (topic, n) in &self.messages {
            let _ = writeln!(s, "  {topic:<12} {n:>9} messages");
        }
        match (&self.damage, self.bad_chunks.is_empty()) {
            (None, true) => {
                let _ = writeln!(s, "the input was whole: the copy holds all of it");
            }
            (Some(d), _) => {
                let _ = writeln!(s, "the input is damaged: {d}");
            }
            (None, false) => {
                let _ = writeln!(
                    s,
                    "the input is damaged: {} bad chunks",
                    self.bad_chunks.len()
                );
            }
        }
        s
    }
}

/// A schema or channel as read from the input.
#[derive(Clone)]
struct ChannelDef {
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
    schema: Option<(String, String, Vec<u8>)>,
}

/// Decodes the chunk record at `at` (its opcode byte): `Ok((records, end))` for a whole chunk
/// (see [`ChunkDecoder`]), `end` the offset after it. The chunk's end is found from its header,
/// not from the record length, so a chunk whose record length alone is damaged is still found
/// whole.
fn try_chunk(bytes: &[u8], at: usize) -> Result<(Records, usize), String> {
    let Some(head) = bytes.get(at..at + 9) else {
        return Err("the file ends inside the record header".into());
    };
    if head[0] != op::CHUNK {
        return Err(format!("opcode 0x{:02x} where a chunk should be", head[0]));
    }
    let body_start = at + 9;
    let rest = &bytes[body_start..];
    if rest.len() < CHUNK_HEADER_FIXED {
        return Err("the file ends inside the chunk header".into());
    }
    let compression_len = u32::from_le_bytes(rest[28..32].try_into().expect("4 bytes")) as usize;
    let header_len = CHUNK_HEADER_FIXED
        .checked_add(compression_len)
        .ok_or("chunk header length overflows")?;
    let Some(size_bytes) = rest.get(header_len - 8..header_len) else {
        return Err("the file ends inside the chunk header".into());
    };
    let compressed = u64::from_le_bytes(size_bytes.try_into().expect("8 bytes"));
    let body_len = (header_len as u64)
        .checked_add(compressed)
        .filter(|&n| n <= rest.len() as u64)
        .ok_or_else(|| {
            format!(
                "the chunk's data ({compressed} bytes) runs past the end of the file: it was cut off"
            )
        })? as usize;
    // A new decoder each time: this one may follow a bad chunk, or be a scan's guess.
    let records = ChunkDecoder::new(MAX_CHUNK).decode(&rest[..body_len])?;
    Ok((records, body_start + body_len))
}

/// Whether a top-level record plausibly starts at `at`: a known opcode with a length that fits
/// the file (or `at` is the end of the file).
fn plausible_record(bytes: &[u8], at: usize) -> bool {
    if at == bytes.len() {
        return true;
    }
    let Some(head) = bytes.get(at..at + 9) else {
        return false;
    };
    let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
    (op::HEADER..=op::DATA_END).contains(&head[0])
        && len <= (bytes.len() - at - 9) as u64
        && (head[0] != op::CHUNK || try_chunk(bytes, at).is_ok())
}

/// The next offset after `from` where a whole chunk or the data-end record starts.
fn resync(bytes: &[u8], from: usize) -> Option<usize> {
    const DATA_END_HEAD: [u8; 9] = [op::DATA_END, 4, 0, 0, 0, 0, 0, 0, 0];
    (from..bytes.len()).find(|&at| match bytes[at] {
        op::CHUNK => try_chunk(bytes, at).is_ok(),
        op::DATA_END => bytes
            .get(at..at + 13)
            .is_some_and(|r| r[..9] == DATA_END_HEAD),
        _ => false,
    })
}

/// Whether the file ends with a footer whose summary section checks out against its CRC.
fn summary_intact(bytes: &[u8]) -> bool {
    let Ok(footer) = mcap::read::footer(bytes) else {
        return false;
    };
    // Footer record: opcode, length, summary_start, summary_offset_start, summary_crc; magic.
    let footer_at = bytes.len() - MAGIC.len() - 29;
    let start = footer.summary_start as usize;
    if start == 0 || start > footer_at {
        return false;
    }
    footer.summary_crc == 0 || crc32fast::hash(&bytes[start..footer_at + 25]) == footer.summary_crc
}

/// Copies every whole record of `input` (schemas, channels with their ids, messages, metadata)
/// into a new, complete and indexed MCAP file at `output`, skipping damaged chunks and going on
/// after them, plus a metadata record [`RECOVERED_METADATA_NAME`] saying what was lost.
/// `output` must not be `input`. The input is read into memory.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverSummary, ReplayError> {
    if input == output
        || (output.exists()
            && std::fs::canonicalize(input).ok() == std::fs::canonicalize(output).ok())
    {
        return Err(ReplayError::InvalidOption {
            option: "output",
            value: output.display().to_string(),
            expected: "a path other than the input",
        });
    }
    let in_label = input.display().to_string();
    let bytes = std::fs::read(input).map_err(|source| ReplayError::Io {
        path: in_label.clone(),
        source,
    })?;
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(ReplayError::NotMcap {
            path: in_label,
            got: bytes[..bytes.len().min(8)].to_vec(),
        });
    }
    let out_label = output.display().to_string();
    let mcap_err = |what: &'static str| {
        let label = out_label.clone();
        move |source| ReplayError::Mcap {
            path: label,
            what,
            source,
        }
    };

    // The summary section (if intact: its CRC matches) knows every channel, also those of
    // lost chunks.
    let from_summary: HashMap<u16, ChannelDef> = summary_intact(&bytes)
        .then(|| mcap::Summary::read(&bytes).ok().flatten())
        .flatten()
        .map(|s| {
            s.channels
                .iter()
                .map(|(&id, c)| {
                    (
                        id,
                        ChannelDef {
                            topic: c.topic.clone(),
                            message_encoding: c.message_encoding.clone(),
                            metadata: c.metadata.clone(),
                            schema: c
                                .schema
                                .as_ref()
                                .map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec())),
                        },
                    )
                })
                .collect()
        })
        .unwrap_or_default();

    let mut profile = String::new();
    let mut at = MAGIC.len();
    // The header record comes first; the writer is made once its profile is known.
    if let Some(head) = bytes.get(at..at + 9) {
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        if head[0] == op::HEADER && len <= (bytes.len() - at - 9) as u64 {
            if let Ok(Record::Header(h)) =
                mcap::parse_record(op::HEADER, &bytes[at + 9..at + 9 + len as usize])
            {
                profile = h.profile;
                at += 9 + len as usize;
            }
        }
    }
    let file = File::create(output).map_err(|source| ReplayError::Io {
        path: out_label.clone(),
        source,
    })?;
    let mut w = mcap::WriteOptions::new()
        .profile(&profile)
        .library(concat!(
            "engram-replay ",
            env!("CARGO_PKG_VERSION"),
            " (recover)"
        ))
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(BufWriter::new(file))
        .map_err(mcap_err("start"))?;

    let mut out = Copier {
        schemas: HashMap::new(),
        channels: HashMap::new(),
        from_summary,
        added: HashSet::new(),
        schema_ids: BTreeMap::new(),
        next_schema_id: 1,
        used_summary: false,
    };
    let mut summary = RecoverSummary {
        messages: BTreeMap::new(),
        chunks: 0,
        bad_chunks: Vec::new(),
        orphaned_messages: 0,
        skipped_bytes: 0,
        channels_from_summary: false,
        damage: None,
    };
    let mut pending_meta = Vec::new();
    let mut data_end = false;
    while at < bytes.len() {
        let Some(head) = bytes.get(at..at + 9) else {
            summary.damage = Some(format!(
                "the file ends inside a record header at byte {at}: it was cut off"
            ));
            summary.skipped_bytes += (bytes.len() - at) as u64;
            break;
        };
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let fits = len <= (bytes.len() - at - 9) as u64;
        let next = at + 9 + if fits { len as usize } else { 0 };
        let mut bad: Option<String> = None;
        match opcode {
            op::CHUNK => match try_chunk(&bytes, at) {
                Ok((records, end)) => {
                    for (rec_op, data) in records {
                        out.record(&mut w, rec_op, &data, &mut summary, &mcap_err)?;
                    }
                    summary.chunks += 1;
                    at = end;
                    continue;
                }
                Err(e) => {
                    summary.bad_chunks.push(BadChunk {
                        offset: at as u64,
                        error: e.clone(),
                    });
                    bad = Some(e);
                }
            },
            op::DATA_END if fits => {
                data_end = true;
                // Its CRC covers everything before it: also the records outside the chunks
                // (message indexes), which recover rebuilds rather than copies.
                let crc = bytes
                    .get(at + 9..at + 13)
                    .map_or(0, |b| u32::from_le_bytes(b.try_into().expect("4 bytes")));
                if crc != 0 && crc32fast::hash(&bytes[..at]) != crc && summary.damage.is_none() {
                    summary.damage = Some(format!(
                        "the data section's CRC does not match (a record outside the chunks is                          damaged, e.g. an index; {} whole chunks were copied)",
                        summary.chunks
                    ));
                }
                break;
            }
            op::METADATA if fits => match mcap::parse_record(opcode, &bytes[at + 9..next]) {
                Ok(Record::Metadata(m)) => pending_meta.push(m),
                _ => bad = Some(format!("metadata record at byte {at} does not parse")),
            },
            op::SCHEMA | op::CHANNEL | op::MESSAGE if fits => {
                out.record(
                    &mut w,
                    opcode,
                    &bytes[at + 9..next],
                    &mut summary,
                    &mcap_err,
                )?;
            }
            op::HEADER..=op::SUMMARY_OFFSET if fits => {} // indexes and the like: rebuilt
            _ => {
                bad = Some(if fits {
                    format!("opcode 0x{opcode:02x} at byte {at} is no MCAP record")
                } else {
                    format!("the record at byte {at} claims {len} bytes, more than the file holds")
                })
            }
        }
        if bad.is_none() {
            at = next;
            continue;
        }
        // Go on after the damage: by the record's own length if what follows looks sound, else
        // at the next chunk that checks out.
        let resume = if fits && next > at && plausible_record(&bytes, next) {
            Some(next)
        } else {
            resync(&bytes, at + 1)
        };
        if summary.damage.is_none() {
            summary.damage = bad;
        }
        match resume {
            Some(r) => {
                summary.skipped_bytes += (r - at) as u64;
                at = r;
            }
            None => {
                summary.skipped_bytes += (bytes.len() - at) as u64;
                at = bytes.len();
            }
        }
    }
    if !data_end && summary.damage.is_none() {
        summary.damage = Some(
            "the file ends before its data-end record: it was cut off (e.g. a recorder killed \
             before it finished)"
                .into(),
        );
    } else if data_end && !summary_intact(&bytes) && summary.damage.is_none() {
        summary.damage =
            Some("every message was read, but the summary section or footer is damaged".into());
    }
    if summary.damage.is_none() && !summary.bad_chunks.is_empty() {
        summary.damage = Some(format!("{} damaged chunks", summary.bad_chunks.len()));
    }
    summary.channels_from_summary = out.used_summary;

    for m in &pending_meta {
        w.write_metadata(m).map_err(mcap_err("write metadata"))?;
    }
    let mut note = BTreeMap::new();
    note.insert("source".to_string(), input.display().to_string());
    note.insert(
        "damage".to_string(),
        summary.damage.clone().unwrap_or_else(|| "none".into()),
    );
    note.insert("messages".to_string(), summary.total_messages().to_string());
    note.insert("chunks_read".to_string(), summary.chunks.to_string());
    note.insert(
        "bad_chunks".to_string(),
        summary
            .bad_chunks
            .iter()
            .map(|b| b.offset.to_string())
            .collect::<Vec<_>>()
            .join(","),
    );
    w.write_metadata(&Metadata {
        name: RECOVERED_METADATA_NAME.into(),
        metadata: note,
    })
    .map_err(mcap_err("write metadata"))?;
    w.finish().map_err(mcap_err("finish"))?;
    Ok(summary)
}

/// Copies schemas, channels and messages into the output, adding each channel (with its
/// schema) once before its first message.
struct Copier {
    /// Schemas read from the input, by input id.
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    /// Channels read from the input, by id.
    channels: HashMap<u16, ChannelDef>,
    /// Channels of the summary section, by id.
    from_summary: HashMap<u16, ChannelDef>,
    /// Channel ids added to the output.
    added: HashSet<u16>,
    /// Output schema ids by content.
    schema_ids: BTreeMap<(String, String, Vec<u8>), u16>,
    next_schema_id: u16,
    used_summary: bool,
}

impl Copier {
    fn record<F, G>(
        &mut self,
        w: &mut mcap::Writer<BufWriter<File>>,
        opcode: u8,
        data: &[u8],
        summary: &mut RecoverSummary,
        mcap_err: &F,
    ) -> Result<(), ReplayError>
    where
        F: Fn(&'static str) -> G,
        G: FnOnce(mcap::McapError) -> ReplayError,
    {
        let Ok(record) = mcap::parse_record(opcode, data) else {
            return Ok(());
        };
        match record {
            Record::Schema { header, data } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let schema = match self.schemas.get(&c.schema_id) {
                    Some(s) => Some(s.clone()),
                    // Defined in a lost chunk: the summary may know it.
                    None if c.schema_id != 0 => {
                        self.from_summary.get(&c.id).and_then(|d| d.schema.clone())
                    }
                    None => None,
                };
                let def = ChannelDef {
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                    schema,
                };
                if let std::collections::hash_map::Entry::Vacant(e) = self.channels.entry(c.id) {
                    e.insert(def.clone());
                    self.add(w, c.id, &def, mcap_err)?;
                }
            }
            Record::Message { header, data } => {
                let id = header.channel_id;
                let def = match self.channels.get(&id) {
                    Some(d) => d.clone(),
                    None => match self.from_summary.get(&id) {
                        Some(d) => {
                            self.used_summary = true;
                            d.clone()
                        }
                        None => {
                            summary.orphaned_messages += 1;
                            return Ok(());
                        }
                    },
                };
                self.add(w, id, &def, mcap_err)?;
                w.write_to_known_channel(
                    &MessageHeader {
                        channel_id: id,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                    },
                    &data,
                )
                .map_err(mcap_err("write message"))?;
                *summary.messages.entry(def.topic.clone()).or_default() += 1;
            }
            _ => {}
        }
        Ok(())
    }

    /// Adds channel `id` (and its schema) to the output, once.
    fn add<F, G>(
        &mut self,
        w: &mut mcap::Writer<BufWriter<File>>,
        id: u16,
        def: &ChannelDef,
        mcap_err: &F,
    ) -> Result<(), ReplayError>
    where
        F: Fn(&'static str) -> G,
        G: FnOnce(mcap::McapError) -> ReplayError,
    {
        if !self.added.insert(id) {
            return Ok(());
        }
        let schema_id = match &def.schema {
            None => 0,
            Some(s) => match self.schema_ids.get(s) {
                Some(&sid) => sid,
                None => {
                    let sid = self.next_schema_id;
                    self.next_schema_id += 1;
                    self.schema_ids.insert(s.clone(), sid);
                    w.add_schema_with_id(sid, &s.0, &s.1, &s.2)
                        .map_err(mcap_err("add schema"))?;
                    sid
                }
            },
        };
        w.add_channel_with_id(
            id,
            schema_id,
            &def.topic,
            &def.message_encoding,
            &def.metadata,
        )
        .map_err(mcap_err("add channel"))?;
        Ok(())
    }
}
