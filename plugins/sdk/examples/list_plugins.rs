//! Lists the learner plugins found on the search path (what `engram plugins` shows).
//!
//! `cargo run -p engram-plugin --example list_plugins -- [DIR]...`: the DIRs act as
//! `--plugin-path`, then `ENGRAM_PLUGIN_PATH` and the executable's directory follow.

use std::path::PathBuf;

fn main() {
    let cli: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let search = engram_plugin::search_path(&cli);
    let found = engram_plugin::discover(&search);
    for plugin in &found.plugins {
        let info = plugin.info();
        println!(
            "{} {} (ABI {}, up to {} actions) {}\n    {}",
            info.name,
            info.version,
            info.abi_version,
            info.max_actions,
            info.path.display(),
            info.description
        );
    }
    for rejected in &found.rejected {
        println!("rejected {}: {}", rejected.path.display(), rejected.error);
    }
    if found.plugins.is_empty() {
        println!("no learner plugins in {search:?}");
    }
}
