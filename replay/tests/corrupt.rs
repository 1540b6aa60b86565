//! Damaged input: truncated, bit-flipped, random and mutated files give a clear ending or error,
//! never a panic, and whatever is read is exactly the original's prefix of whole chunks.

mod common;

use common::{messages, read_bytes, session_bytes};
use engram_replay::{Ending, SessionReader};
use proptest::prelude::*;

fn fixture() -> (Vec<engram_bus::schema::Message>, Vec<u8>) {
    let msgs = messages(2, 25);
    let bytes = session_bytes(&msgs, 7);
    (msgs, bytes)
}

/// (chunk start, chunk end, messages in the chunk), from the complete file's index.
fn chunk_table(bytes: &[u8]) -> Vec<(u64, u64, usize)> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let n = summary.stream_chunk(bytes, c).unwrap().count();
            (
                c.chunk_start_offset,
                c.chunk_start_offset + c.chunk_length,
                n,
            )
        })
        .collect()
}

#[test]
fn a_complete_file_reads_back_every_message() {
    let (msgs, bytes) = fixture();
    let (read, ending) = read_bytes(&bytes);
    assert_eq!(ending, Some(Ending::Complete));
    assert_eq!(read, msgs);
}

#[test]
fn a_file_cut_anywhere_yields_exactly_its_whole_chunks() {
    let (msgs, bytes) = fixture();
    let chunks = chunk_table(&bytes);
    assert!(chunks.len() > 20, "{} chunks", chunks.len());
    let mut cuts: Vec<u64> = chunks
        .iter()
        .flat_map(|&(a, b, _)| [a, b, (a + b) / 2, b - 1, a + 1])
        .collect();
    cuts.extend((0..bytes.len() as u64).step_by(31));
    let summary_start = mcap::read::footer(&bytes).unwrap().summary_start;
    for cut in cuts {
        let cut = cut.min(bytes.len() as u64 - 1);
        let expected: usize = chunks.iter().filter(|c| c.1 <= cut).map(|c| c.2).sum();
        if cut < 8 {
            let mut r = SessionReader::new(
                std::io::Cursor::new(&bytes[..cut as usize]),
                "x".into(),
                Default::default(),
            );
            assert!(r.by_ref().all(|i| i.is_ok()));
            assert!(
                matches!(r.ending(), Some(Ending::Damaged { .. })),
                "cut {cut}"
            );
            continue;
        }
        let (read, ending) = read_bytes(&bytes[..cut as usize]);
        assert_eq!(read.len(), expected, "cut at {cut}");
        assert_eq!(&read[..], &msgs[..expected], "cut at {cut}");
        match ending {
            Some(Ending::Damaged {
                truncated,
                offset,
                error,
            }) => {
                assert!(
                    cut < summary_start,
                    "cut {cut}: damaged in the summary? {error}"
                );
                assert!(truncated, "cut at {cut} is a truncation: {error}");
                assert!(offset <= cut, "cut {cut}, offset {offset}");
            }
            Some(Ending::SummaryDamaged { .. }) => assert!(cut >= summary_start, "cut {cut}"),
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
}

#[test]
fn every_single_bit_flip_is_detected() {
    // Small, so that flipping a bit of every byte stays quick in a debug build.
    let msgs = messages(1, 12);
    let bytes = session_bytes(&msgs, 5);
    let mut undetected = Vec::new();
    // One bit of every byte of the file's head (header, metadata, first chunk) and tail (indexes,
    // summary, footer), and of every 7th byte between: all record kinds, and quick in a debug build.
    let n = bytes.len();
    let positions = (0..n).filter(|&i| i < 3000 || i + 1200 >= n || i % 7 == 0);
    for i in positions {
        let mut b = bytes.clone();
        b[i] ^= 1 << (i % 8);
        let mut r = SessionReader::new(
            std::io::Cursor::new(&b[..]),
            "x".into(),
            engram_replay::ReadOptions {
                max_record_len: b.len() as u64,
                ..Default::default()
            },
        );
        let mut read = Vec::new();
        for item in r.by_ref() {
            if let engram_replay::Item::Message(m) = item.unwrap() {
                read.push(m);
            }
        }
        if r.ending() == Some(&Ending::Complete) {
            undetected.push(i);
        }
        // Whatever was read before the damage must be the original messages.
        for (k, m) in read.iter().enumerate() {
            let decoded =
                engram_bus::schema::Message::decode(m.channel.engram.unwrap(), &m.data).unwrap();
            assert_eq!(decoded, msgs[k], "flip at byte {i}, message {k}");
        }
    }
    assert!(
        undetected.is_empty(),
        "undetected flips at {undetected:?} of {}",
        bytes.len()
    );
}

#[test]
fn random_bytes_and_non_mcap_files_give_a_clear_error() {
    let dir = common::temp_dir();
    let path = dir.path().join("random.mcap");
    std::fs::write(&path, b"this is not a recording at all, just text\n").unwrap();
    let err = engram_replay::inspect(&path).unwrap_err();
    assert!(err.to_string().contains("is not an MCAP file"), "{err}");
    std::fs::write(&path, b"").unwrap();
    assert!(engram_replay::inspect(&path).is_err());
}

fn read_never_panics(bytes: &[u8]) {
    let (limit_ok, _) = (bytes.len() as u64, ());
    let mut r = SessionReader::new(
        std::io::Cursor::new(bytes),
        "x".into(),
        engram_replay::ReadOptions {
            max_record_len: limit_ok,
            ..Default::default()
        },
    );
    for item in r.by_ref() {
        if let Ok(engram_replay::Item::Message(m)) = item {
            if let Some(ch) = m.channel.engram {
                let _ = engram_bus::schema::Message::decode(ch, &m.data);
            }
        }
    }
    assert!(r.ending().is_some());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_files_never_panic(mut bytes in prop::collection::vec(any::<u8>(), 0..4096), magic in any::<bool>()) {
        if magic {
            bytes.splice(0..0, engram_replay::reader::MAGIC.iter().copied());
        }
        read_never_panics(&bytes);
    }

    #[test]
    fn mutated_files_never_panic(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
        cut_it in any::<bool>(),
    ) {
        let (_, mut bytes) = fixture_cached();
        for (at, v) in edits {
            let i = at.index(bytes.len());
            bytes[i] = v;
        }
        if cut_it {
            let n = cut.index(bytes.len());
            bytes.truncate(n);
        }
        read_never_panics(&bytes);
    }
}

fn fixture_cached() -> (Vec<engram_bus::schema::Message>, Vec<u8>) {
    use std::sync::OnceLock;
    static F: OnceLock<(Vec<engram_bus::schema::Message>, Vec<u8>)> = OnceLock::new();
    F.get_or_init(fixture).clone()
}

#[test]
fn recover_copies_whole_files_unchanged_and_cut_files_up_to_their_last_whole_chunk() {
    let (msgs, bytes) = fixture();
    let chunks = chunk_table(&bytes);
    let dir = common::temp_dir();
    let input = dir.path().join("recover-in.mcap");
    let output = dir.path().join("recover-out.mcap");
    // Whole file, a cut in the summary, a cut mid-chunk, a cut right after a chunk.
    let summary_start = mcap::read::footer(&bytes).unwrap().summary_start as usize;
    let mid = chunks[chunks.len() / 2];
    for cut in [
        bytes.len(),
        summary_start + 10,
        ((mid.0 + mid.1) / 2) as usize,
        mid.1 as usize,
    ] {
        std::fs::write(&input, &bytes[..cut]).unwrap();
        let s = engram_replay::recover(&input, &output).unwrap();
        assert_eq!(
            s.damage.is_none(),
            cut == bytes.len(),
            "cut {cut}: {:?}",
            s.damage
        );
        let copy = std::fs::read(&output).unwrap();
        let (read, ending) = read_bytes(&copy);
        assert_eq!(ending, Some(Ending::Complete), "cut {cut}");
        let expected: usize = if cut >= summary_start {
            msgs.len()
        } else {
            chunks
                .iter()
                .filter(|c| c.1 as usize <= cut)
                .map(|c| c.2)
                .sum()
        };
        assert_eq!(read, msgs[..expected], "cut {cut}");
        assert_eq!(s.total_messages(), expected as u64);
        // The session metadata survives, and the copy says what happened.
        let meta = engram_replay::inspect(&output).unwrap().metadata;
        assert_eq!(meta["engram"]["pipeline"], "fixture");
        assert!(meta.contains_key(engram_replay::RECOVERED_METADATA_NAME));
    }
    assert!(
        engram_replay::recover(&input, &input).is_err(),
        "output must differ from input"
    );
}
