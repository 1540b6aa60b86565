//! `engram config list|show NAME`: the configs built into engram.

use anyhow::Result;
use engram_pipeline::{builtin_config, BUILTIN_CONFIGS};

/// `engram config`.
#[derive(Debug, Clone, clap::Args)]
pub struct ConfigArgs {
    #[command(subcommand)]
    action: ConfigAction,
}

#[derive(Debug, Clone, clap::Subcommand)]
enum ConfigAction {
    /// List the built-in configs.
    List,
    /// Print a built-in config, to save and edit: `engram config show sim-tmaze > my.toml`.
    Show {
        /// Its name (`engram config list`).
        name: String,
    },
}

impl ConfigArgs {
    /// Lists or prints.
    pub fn run(&self) -> Result<u8> {
        match &self.action {
            ConfigAction::List => {
                for (name, _) in BUILTIN_CONFIGS {
                    println!("{name}");
                }
            }
            ConfigAction::Show { name } => match builtin_config(name) {
                Some(text) => print!("{text}"),
                None => anyhow::bail!(
                    "no built-in config named `{name}`; the built-in configs: {}",
                    BUILTIN_CONFIGS
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            },
        }
        Ok(crate::exit::OK)
    }
}
