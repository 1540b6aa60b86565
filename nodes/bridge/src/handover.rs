//! [`Progress`]: how far a split pipeline's episodes got, handed from the half that survived a
//! loss to a fresh run of its peer, so `episodes = N` still means N ended episodes.
//!
//! Each bridge answers queries on `engram/<network>/bridge/<side>/progress` with its half's
//! [`Progress`] (given by `engram run` after a rejoin) or `none` (a fresh half knows nothing),
//! declared before its liveliness token. A bridge asked to ([`crate::BridgeOptions::handover`])
//! queries its peer's once it joined, writes the answer to a file, and only then subscribes to
//! what the local source publishes: `engram run` reads the file and starts the source where
//! the peer's count stopped.
//!
//! The text, on the wire and in the file: `completed=C next_episode=E next_seq=S`, or `none`.

use std::path::Path;

/// Where a split pipeline's episodes stand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Progress {
    /// Episodes ended (the aborted ones not counted).
    pub completed: u32,
    /// The next episode's number (an aborted one keeps its number: the next is after it).
    pub next_episode: u32,
    /// The next frame's seq.
    pub next_seq: u64,
}

impl Progress {
    /// `completed=C next_episode=E next_seq=S`.
    pub fn encode(&self) -> String {
        format!(
            "completed={} next_episode={} next_seq={}",
            self.completed, self.next_episode, self.next_seq
        )
    }

    /// Parses [`Progress::encode`]'s text, or `none`; the error names what is wrong.
    pub fn parse(text: &str) -> Result<Option<Progress>, String> {
        let text = text.trim();
        if text == "none" {
            return Ok(None);
        }
        let mut p = Progress::default();
        let mut seen = [false; 3];
        for word in text.split_whitespace() {
            let (k, v) = word
                .split_once('=')
                .ok_or_else(|| format!("`{word}` is not key=value"))?;
            let bad = |e: std::num::ParseIntError| format!("{k}: `{v}`: {e}");
            match k {
                "completed" => (p.completed, seen[0]) = (v.parse().map_err(bad)?, true),
                "next_episode" => (p.next_episode, seen[1]) = (v.parse().map_err(bad)?, true),
                "next_seq" => (p.next_seq, seen[2]) = (v.parse().map_err(bad)?, true),
                _ => return Err(format!("unknown key `{k}`")),
            }
        }
        if seen != [true; 3] {
            return Err(format!(
                "`{text}` lacks one of completed, next_episode, next_seq"
            ));
        }
        Ok(Some(p))
    }
}

/// Writes `progress` (or `none`) to `path` at once: a reader never sees half a file.
pub fn write_file(path: &Path, progress: Option<Progress>) -> std::io::Result<()> {
    let text = progress.map_or_else(|| "none".to_string(), |p| p.encode());
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text + "\n")?;
    std::fs::rename(&tmp, path)
}

/// Reads the file [`write_file`] wrote: `Ok(None)` while it is not there yet.
pub fn read_file(path: &Path) -> Result<Option<Option<Progress>>, String> {
    match std::fs::read_to_string(path) {
        Ok(text) => Progress::parse(&text)
            .map(Some)
            .map_err(|e| format!("{}: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_reads_back_what_it_wrote_and_bad_text_names_the_key() {
        let p = Progress {
            completed: 7,
            next_episode: 8,
            next_seq: 12345,
        };
        assert_eq!(Progress::parse(&p.encode()), Ok(Some(p)));
        assert_eq!(Progress::parse("none\n"), Ok(None));
        let e = Progress::parse("completed=7 next_episode=x next_seq=1").unwrap_err();
        assert!(e.contains("next_episode"), "{e}");
        assert!(Progress::parse("completed=7").is_err());
        assert!(Progress::parse("laps=3").unwrap_err().contains("laps"));
    }

    #[test]
    fn a_handover_file_is_absent_until_written_then_whole() {
        let dir = std::env::temp_dir().join(format!("engram-handover-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("handover");
        assert_eq!(read_file(&f), Ok(None));
        write_file(&f, None).unwrap();
        assert_eq!(read_file(&f), Ok(Some(None)));
        let p = Progress {
            completed: 1,
            next_episode: 2,
            next_seq: 3,
        };
        write_file(&f, Some(p)).unwrap();
        assert_eq!(read_file(&f), Ok(Some(Some(p))));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
