//! Loader test fixture: an ordinary C-ABI library with no engram symbols.
#![deny(missing_docs)]

/// Some unrelated export.
#[unsafe(no_mangle)]
pub extern "C" fn not_a_learner(x: i32) -> i32 {
    x.wrapping_add(1)
}
