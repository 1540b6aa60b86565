//! Process-wide shutdown flag, raised by SIGINT / SIGTERM (and by code).
//!
//! iceoryx2's own signal handling is disabled on engram nodes: one handler, installed here, so the
//! launcher and every node react to Ctrl-C the same way: finish the current message, drop their
//! ports (which removes their shared memory), exit 0.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

static REQUESTED: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();

/// Installs the SIGINT/SIGTERM handler once per process. Safe to call many times.
pub fn install_handler() {
    INSTALL.call_once(|| {
        // A failing install (another handler already set by the embedding program) leaves the
        // flag to be raised by `request()`; nodes still stop on their own deadlines.
        let _ = ctrlc::set_handler(|| REQUESTED.store(true, Ordering::SeqCst));
    });
}

/// True once shutdown was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Requests shutdown from code (e.g. a node that finished its episodes).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}
