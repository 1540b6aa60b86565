//! `engram plugins`: the learners this `engram` finds, with their origin, version and ABI.

use std::path::PathBuf;

use anyhow::Result;

/// `engram plugins [PATH]`.
#[derive(Debug, Clone, clap::Args)]
pub struct PluginsArgs {
    /// A plugin file to check, or a directory to search, instead of the search path.
    pub path: Option<PathBuf>,
    /// Extra directories to search.
    #[arg(long = "plugin-path")]
    pub plugin_path: Vec<PathBuf>,
}

impl PluginsArgs {
    /// Lists them.
    pub fn run(&self) -> Result<u8> {
        plugins(self.path.clone(), self.plugin_path.clone())?;
        Ok(crate::exit::OK)
    }
}

fn plugins(path: Option<PathBuf>, plugin_path: Vec<PathBuf>) -> Result<()> {
    let print = |i: &engram_plugin::PluginInfo| {
        println!(
            "{:<14} {:<8} abi {}  actions ≤{:<3} {}\n               {}",
            i.name,
            i.version,
            i.abi_version,
            i.max_actions,
            i.description,
            i.path.display()
        );
    };
    if let Some(p) = &path {
        if p.is_file() {
            let plugin = engram_plugin::LearnerPlugin::load(p)?;
            print(plugin.info());
            return Ok(());
        }
    }
    let dirs = match path {
        Some(p) => vec![p],
        None => engram_plugin::search_path(&plugin_path),
    };
    let found = engram_plugin::discover(&dirs);
    println!(
        "engram hosts learner ABI {}; built-ins first, then the files found",
        engram_plugin::abi::ABI_VERSION
    );
    for p in &found.plugins {
        print(p.info());
    }
    for r in &found.rejected {
        println!("rejected {}: {}", r.path.display(), r.error);
    }
    if found.plugins.is_empty() {
        println!(
            "no learner plugins in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}
