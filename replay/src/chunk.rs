//! Decoding one MCAP chunk record, checked whole before any record of it is handed out: the
//! one decoder of the reader ([`crate::ReaderCore`]) and of `recover`.
//!
//! A chunk is taken when its header is consistent (the record is exactly header + compressed
//! data, a known compression, start time ≤ end time, at most the size limit uncompressed), it
//! decompresses, its CRC matches, and its records fill exactly the uncompressed size the header
//! states. Anything else is an error naming what is wrong; no input makes it panic, and it never
//! allocates more than the size limit for the uncompressed data.

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The records of a chunk, in order: (opcode, body).
pub(crate) type Records = Vec<(u8, Vec<u8>)>;

/// Length of a chunk header without its compression name: start and end time, uncompressed
/// size, uncompressed CRC, compression name length, compressed size.
pub(crate) const CHUNK_HEADER_FIXED: usize = 8 + 8 + 8 + 4 + 4 + 8;

/// Compressions a chunk of an MCAP file can name (the empty name: none).
const COMPRESSIONS: [&str; 3] = ["", "zstd", "lz4"];

/// Decodes chunk records one after another. One decoder for all chunks of a file keeps its zstd
/// context from chunk to chunk; after an error, make a new one.
pub(crate) struct ChunkDecoder {
    inner: LinearReader,
    max_size: usize,
}

impl ChunkDecoder {
    /// A decoder that takes chunks of up to `max_size` bytes uncompressed.
    pub(crate) fn new(max_size: usize) -> Self {
        let inner = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_prevalidate_chunk_crcs(true)
                .with_record_length_limit(max_size),
        );
        ChunkDecoder { inner, max_size }
    }

    /// The records of the chunk record whose body (what follows the opcode and the record
    /// length) is `body`, when the chunk is whole (see the module docs).
    pub(crate) fn decode(&mut self, body: &[u8]) -> Result<Records, String> {
        let header = match mcap::parse_record(op::CHUNK, body).map_err(|e| e.to_string())? {
            Record::Chunk { header, .. } => header,
            _ => return Err("not a chunk record".into()),
        };
        // The record must be exactly header + compressed data: a length that says more would
        // make the reader skip the records that follow as "padding" before any CRC noticed.
        // (parse_record cuts the data to compressed_size, so compute the layout here.)
        let header_len = (CHUNK_HEADER_FIXED + header.compression.len()) as u64;
        if header_len.checked_add(header.compressed_size) != Some(body.len() as u64) {
            return Err(format!(
                "chunk record is {} bytes long but its header ({header_len} bytes) says {} bytes of data follow",
                body.len(),
                header.compressed_size
            ));
        }
        if !COMPRESSIONS.contains(&header.compression.as_str())
            || header.message_start_time > header.message_end_time
        {
            return Err(format!(
                "the chunk header is corrupt (compression {:?}, times {}..{})",
                header.compression, header.message_start_time, header.message_end_time
            ));
        }
        if header.uncompressed_size > self.max_size as u64 {
            return Err(format!(
                "the chunk claims {} uncompressed bytes, more than {}",
                header.uncompressed_size, self.max_size
            ));
        }
        // The inner reader gets the chunk record whole; when it asks for more, it has read every
        // record of the chunk.
        let inner = &mut self.inner;
        let buf = inner.insert(9 + body.len());
        buf[0] = op::CHUNK;
        buf[1..9].copy_from_slice(&(body.len() as u64).to_le_bytes());
        buf[9..].copy_from_slice(body);
        inner.notify_read(9 + body.len());
        let mut records = Vec::new();
        let mut taken = 0u64;
        loop {
            match inner.next_event() {
                // It ended (a footer inside the chunk) instead of asking for the next record.
                None => return Err("chunk reader ended early".into()),
                Some(Err(e)) => return Err(e.to_string()),
                Some(Ok(LinearReadEvent::ReadRequest(_))) => break,
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    taken += 9 + data.len() as u64;
                    records.push((opcode, data.to_vec()));
                }
            }
        }
        if taken != header.uncompressed_size {
            return Err(format!(
                "the chunk's records take {taken} bytes but its header says {}",
                header.uncompressed_size
            ));
        }
        Ok(records)
    }
}
