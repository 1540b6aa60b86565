//! `recover` keeps every whole chunk of a damaged file: a bad chunk in the middle costs its own
//! messages only, each skipped chunk is reported by its offset, and no damage makes it panic.

mod common;

use common::{messages, read_bytes, session_bytes};
use engram_bus::schema::Message;
use engram_replay::{recover, Ending};
use proptest::prelude::*;

/// (chunk start, chunk end, its messages), from the complete file's index.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize, Vec<Message>)> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let msgs = summary
                .stream_chunk(bytes, c)
                .unwrap()
                .map(|m| {
                    let m = m.unwrap();
                    let ch = engram_bus::schema::Channel::from_name(&m.channel.topic).unwrap();
                    Message::decode(ch, &m.data).unwrap()
                })
                .collect();
            (
                c.chunk_start_offset as usize,
                (c.chunk_start_offset + c.chunk_length) as usize,
                msgs,
            )
        })
        .collect()
}

/// A session of 7 chunks.
fn seven_chunks() -> (Vec<Message>, Vec<u8>) {
    let msgs = messages(2, 20);
    // 2 episodes × 20 frames × ~4.6 messages = ~185 messages; a flush every 27 makes 7 chunks.
    let bytes = session_bytes(&msgs, 27);
    assert_eq!(chunks(&bytes).len(), 7);
    (msgs, bytes)
}

fn recover_bytes(tag: &str, bytes: &[u8]) -> (engram_replay::RecoverSummary, Vec<Message>) {
    let dir = common::temp_dir();
    let input = dir.path().join(format!("salvage-{tag}-in.mcap"));
    let output = dir.path().join(format!("salvage-{tag}-out.mcap"));
    std::fs::write(&input, bytes).unwrap();
    let s = recover(&input, &output).unwrap();
    let copy = std::fs::read(&output).unwrap();
    let (read, ending) = read_bytes(&copy);
    assert_eq!(ending, Some(Ending::Complete), "{tag}: the copy is whole");
    (s, read)
}

#[test]
fn one_flipped_bit_in_a_chunk_costs_only_that_chunks_messages() {
    let (msgs, bytes) = seven_chunks();
    let table = chunks(&bytes);
    for (i, (start, end, lost)) in table.iter().enumerate() {
        let mut bad = bytes.clone();
        // A bit in the compressed data, well inside the chunk.
        bad[(start + end) / 2] ^= 0x10;
        let (s, read) = recover_bytes(&format!("flip{i}"), &bad);
        let expected: Vec<Message> = table
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .flat_map(|(_, c)| c.2.clone())
            .collect();
        assert_eq!(read, expected, "chunk {i} of 7 flipped");
        assert_eq!(read.len() + lost.len(), msgs.len());
        assert_eq!(s.chunks, 6, "chunk {i}: {s:?}");
        assert_eq!(s.bad_chunks.len(), 1, "chunk {i}: {s:?}");
        assert_eq!(
            s.bad_chunks[0].offset, *start as u64,
            "reported by its offset"
        );
        assert!(s.is_damaged());
        let text = s.to_text("in.mcap".as_ref(), "out.mcap".as_ref());
        assert!(
            text.contains(&format!("skipped the chunk at byte {start}")),
            "{text}"
        );
        assert!(text.contains("from 6 of 7 chunks"), "{text}");
    }
}

#[test]
fn a_damaged_record_length_is_skipped_by_scanning_to_the_next_whole_chunk() {
    let (_, bytes) = seven_chunks();
    let table = chunks(&bytes);
    let (start, _, _) = table[2];
    let mut bad = bytes.clone();
    // The record length's high byte: the chunk claims more than the file holds.
    bad[start + 8] ^= 0x40;
    let (s, read) = recover_bytes("length", &bad);
    // The chunk's own header still says where it ends: nothing is lost.
    let all: Vec<Message> = table.iter().flat_map(|c| c.2.clone()).collect();
    assert_eq!(read, all, "{s:?}");
    // A damaged chunk header: that chunk is lost, the scan finds the next one.
    let mut bad = bytes.clone();
    bad[start + 9 + 28] ^= 0x01; // the compression string's length
    let (s, read) = recover_bytes("header", &bad);
    let expected: Vec<Message> = table
        .iter()
        .enumerate()
        .filter(|(j, _)| *j != 2)
        .flat_map(|(_, c)| c.2.clone())
        .collect();
    assert_eq!(read, expected, "{s:?}");
    assert_eq!(s.bad_chunks.len(), 1);
}

#[test]
fn a_whole_file_is_copied_and_said_to_be_whole() {
    let (msgs, bytes) = seven_chunks();
    let (s, read) = recover_bytes("whole", &bytes);
    assert_eq!(read, msgs);
    assert!(!s.is_damaged(), "{s:?}");
    assert_eq!(s.chunks, 7);
    let text = s.to_text("in.mcap".as_ref(), "out.mcap".as_ref());
    assert!(text.contains("the input was whole"), "{text}");
    assert!(
        !text.contains('{'),
        "a readable summary, not a Debug struct: {text}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn recover_never_panics_and_always_writes_a_whole_file(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in any::<prop::sample::Index>(),
        cut_it in any::<bool>(),
    ) {
        let (msgs, mut bytes) = seven_chunks();
        for (at, v) in edits {
            let i = at.index(bytes.len() - 8) + 8; // keep the magic: else it is no MCAP at all
            bytes[i] = v;
        }
        if cut_it {
            let n = cut.index(bytes.len() - 8) + 8;
            bytes.truncate(n);
        }
        let dir = common::temp_dir();
        let input = dir.path().join("salvage-prop-in.mcap");
        let output = dir.path().join("salvage-prop-out.mcap");
        std::fs::write(&input, &bytes).unwrap();
        let s = recover(&input, &output).unwrap();
        // The copy is whole and holds what the summary says (a mutation that keeps a chunk's
        // structure and zeroes its CRC can pass garbage along: then it is in the copy too).
        let (items, ending) = engram_replay::read_all(&output).unwrap();
        prop_assert_eq!(ending, Ending::Complete);
        let copied = items
            .iter()
            .filter(|i| matches!(i, engram_replay::Item::Message(_)))
            .count();
        prop_assert_eq!(s.total_messages(), copied as u64);
        prop_assert!(copied <= msgs.len());
    }
}
