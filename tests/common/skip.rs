//! The one way a test skips a check: `skip(what, why, how)`. Depends on std alone, so the tests
//! of any crate can include it (`#[path = "../../tests/common/skip.rs"] mod skip;`).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The variable that turns every skip into a failure (`.ci/run` sets it).
pub const REQUIRE_ALL: &str = "ENGRAM_REQUIRE_ALL";

/// Where the skips of the latest `cargo test` run that skipped anything are listed:
/// `target/skipped-checks.txt`.
pub fn skipped_checks_file() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("CARGO_TARGET_TMPDIR is <target>/tmp")
        .join("skipped-checks.txt")
}

/// Skips check `what`, which cannot run here because `why`; `how` says how to enable it.
///
/// Prints the one line `skipped: <what> (<why>; <how>)` straight to stderr (libtest captures
/// `println!`/`eprintln!` of a passing test, not writes to the handle, so the line shows in
/// `cargo test`'s output) and appends it to [`skipped_checks_file`], which a new `cargo test`
/// run (another parent process) starts afresh. With `ENGRAM_REQUIRE_ALL=1` it panics with that
/// line instead: the test fails. The caller returns (or carries on without the check) after it.
pub fn skip(what: &str, why: &str, how: &str) {
    use std::io::Write;
    let line = format!("skipped: {what} ({why}; {how})");
    if std::env::var_os(REQUIRE_ALL).is_some_and(|v| v == "1") {
        panic!("{line} [{REQUIRE_ALL}=1: every check must run]");
    }
    let _ = writeln!(std::io::stderr().lock(), "{line}");
    record_skip(&line);
}

/// Appends `line` to the skipped-checks file, starting it afresh when another `cargo test`
/// run (parent pid: cargo runs every test binary of one invocation itself) wrote it.
fn record_skip(line: &str) {
    use std::io::{Read, Seek, Write};
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let path = skipped_checks_file();
    let Ok(mut f) = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
    else {
        return;
    };
    // No file lock (std's is newer than the MSRV): cargo runs one test binary at a time, and
    // the mutex keeps this one's threads apart.
    let header = format!(
        "# skipped checks of the cargo test run by process {}\n",
        std::os::unix::process::parent_id()
    );
    let mut text = String::new();
    let _ = f.read_to_string(&mut text);
    if !text.starts_with(&header) {
        let _ = f.set_len(0);
        let _ = f.seek(std::io::SeekFrom::Start(0));
        let _ = f.write_all(header.as_bytes());
    }
    let _ = f.seek(std::io::SeekFrom::End(0));
    let _ = writeln!(f, "{line}");
}
