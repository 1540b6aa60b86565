//! The launcher's scratch folders (resolved config, node reports), in the per-user runtime
//! directory; whoever leaves a pipeline last removes a dead launcher's.

use std::path::PathBuf;

/// The launcher's scratch folder of `pipeline` (resolved config, node reports), in the
/// per-user runtime directory: `run-<pipeline>-<launcher pid>`.
pub fn run_dir(pipeline: &str, pid: u32) -> PathBuf {
    engram_bus::runtime::runtime_dir().join(format!("run-{pipeline}-{pid}"))
}

/// Removes the scratch folders of `pipeline`'s launchers that are dead (killed before they could
/// remove their own). Returns how many were removed.
pub fn remove_orphaned_run_dirs(pipeline: &str) -> usize {
    let prefix = format!("run-{pipeline}-");
    let Ok(entries) = std::fs::read_dir(engram_bus::runtime::runtime_dir()) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix(&prefix)
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id()
            && !engram_bus::runtime::process_alive(pid)
            && std::fs::remove_dir_all(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}
