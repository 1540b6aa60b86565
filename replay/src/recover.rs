//! `engram recover`: a complete, indexed copy of what a damaged session still holds.

use std::collections::{BTreeMap, HashSet};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;

use crate::reader::{Ending, Item, SessionReader};
use crate::ReplayError;

/// Name of the metadata record `recover` adds to the copy.
pub const RECOVERED_METADATA_NAME: &str = "engram.recovered";

/// What [`recover`] copied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecoverSummary {
    /// Messages copied, by topic.
    pub messages: BTreeMap<String, u64>,
    /// Complete chunks read from the input.
    pub chunks: u64,
    /// What was wrong with the input (`None`: it was whole, the copy is the same data).
    pub damage: Option<String>,
}

impl RecoverSummary {
    /// All messages copied.
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }
}

/// Copies every whole record of `input` (schemas, channels with their ids, messages, metadata)
/// into a new, complete and indexed MCAP file at `output`, plus a metadata record
/// [`RECOVERED_METADATA_NAME`] saying what was lost. `output` must not be `input`.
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
    let mut reader = SessionReader::open(input)?;
    let out_label = output.display().to_string();
    let mcap_err = |what: &'static str| {
        let label = out_label.clone();
        move |source| ReplayError::Mcap {
            path: label,
            what,
            source,
        }
    };
    let file = File::create(output).map_err(|source| ReplayError::Io {
        path: out_label.clone(),
        source,
    })?;
    let mut profile = String::new();
    let mut writer: Option<mcap::Writer<BufWriter<File>>> = None;
    let mut file = Some(file);
    let mut schemas_added: HashSet<u16> = HashSet::new();
    let mut channel_ids: HashSet<u16> = HashSet::new();
    let mut next_schema_id: u16 = 1;
    let mut schema_ids: BTreeMap<(String, String, Vec<u8>), u16> = BTreeMap::new();
    let mut summary = RecoverSummary {
        messages: BTreeMap::new(),
        chunks: 0,
        damage: None,
    };
    // The header comes first in the file; the writer is made once its profile is known.
    let make = |profile: &str, file: File| {
        mcap::WriteOptions::new()
            .profile(profile)
            .library(concat!(
                "engram-replay ",
                env!("CARGO_PKG_VERSION"),
                " (recover)"
            ))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .create(BufWriter::new(file))
    };
    let mut pending_meta = Vec::new();
    for item in reader.by_ref() {
        let item = item?;
        if writer.is_none() {
            if let Item::Header { profile: p, .. } = &item {
                profile = p.clone();
            }
            writer = Some(
                make(&profile, file.take().expect("file is taken once"))
                    .map_err(mcap_err("start"))?,
            );
        }
        let w = writer.as_mut().expect("made above");
        match item {
            Item::Header { .. } => {}
            Item::Channel(c) => {
                let schema_id = if c.schema_name.is_empty() && c.schema_data.is_empty() {
                    0
                } else {
                    let key = (
                        c.schema_name.clone(),
                        c.schema_encoding.clone(),
                        c.schema_data.clone(),
                    );
                    match schema_ids.get(&key) {
                        Some(&id) => id,
                        None => {
                            let id = next_schema_id;
                            next_schema_id += 1;
                            schema_ids.insert(key, id);
                            id
                        }
                    }
                };
                if schema_id != 0 && schemas_added.insert(schema_id) {
                    w.add_schema_with_id(
                        schema_id,
                        &c.schema_name,
                        &c.schema_encoding,
                        &c.schema_data,
                    )
                    .map_err(mcap_err("add schema"))?;
                }
                w.add_channel_with_id(c.id, schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(mcap_err("add channel"))?;
                channel_ids.insert(c.id);
            }
            Item::Message(m) => {
                w.write_to_known_channel(
                    &MessageHeader {
                        channel_id: m.channel.id,
                        sequence: m.sequence,
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                    },
                    &m.data,
                )
                .map_err(mcap_err("write message"))?;
                *summary.messages.entry(m.channel.topic.clone()).or_default() += 1;
            }
            Item::Metadata { name, map } => pending_meta.push(Metadata {
                name,
                metadata: map,
            }),
        }
    }
    summary.chunks = reader.chunks();
    let ending = reader.ending().cloned().unwrap_or(Ending::Complete);
    summary.damage = match &ending {
        Ending::Complete => None,
        Ending::SummaryDamaged { error } | Ending::Damaged { error, .. } => Some(error.clone()),
    };
    let mut w = match writer {
        Some(w) => w,
        None => {
            make(&profile, file.take().expect("file not taken yet")).map_err(mcap_err("start"))?
        }
    };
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
    w.write_metadata(&Metadata {
        name: RECOVERED_METADATA_NAME.into(),
        metadata: note,
    })
    .map_err(mcap_err("write metadata"))?;
    w.finish().map_err(mcap_err("finish"))?;
    Ok(summary)
}
