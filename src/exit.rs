//! Exit codes (README, "Exit codes"; clap uses 2 for a usage error) and how an error is shown.

/// Everything worked.
pub const OK: u8 = 0;
/// An error: bad config or arguments, I/O, a node died, a live pipeline of that name, ….
pub const FAILURE: u8 = 1;
/// The session file is damaged: `inspect` described, `replay` replayed and `recover` copied
/// its whole part.
pub const DAMAGED: u8 = 3;
/// A recording lost messages (`run --record` without `--allow-drops`, `record`, or
/// `inspect` of a file whose recorder counted losses).
pub const LOST: u8 = 4;
/// `node bridge`: the peer half was lost (`engram run` restarts the half when
/// `bridge.rejoin_ms` > 0, else stops it with 1).
pub const PEER_LOST: u8 = 5;
/// Stopped by Ctrl-C (SIGINT) or SIGTERM; `run` printed its summary first.
pub const INTERRUPTED: u8 = 130;

/// The error and its causes, each cause once: many messages already quote their source
/// (`cannot open plugin P: <loader's message>`), so a cause already in the text is skipped.
pub fn render(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if !text.contains(&c) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&c);
        }
    }
    text
}
