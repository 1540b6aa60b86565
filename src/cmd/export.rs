//! `engram export --policy BUNDLE --c DIR`: the policy as C99 for the robot's microcontroller
//! (the work is engram-export's; this only reads flags and prints what was written).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use engram_bus::guard::SensorRange;
use engram_export::{ExportOptions, SensorLayout};
use engram_train::Bundle;

/// `engram export`.
#[derive(Debug, Clone, clap::Args)]
pub struct ExportArgs {
    /// The policy bundle (`engram train`'s output).
    #[arg(long)]
    pub policy: PathBuf,
    /// Write the policy as C99 into this directory: `engram_policy.h`,
    /// `engram_policy_weights.h`, `engram_policy.c`.
    #[arg(long = "c", value_name = "DIR")]
    pub c: PathBuf,
    /// Pipeline config whose `[executor]` tunes the behaviors: a file or a built-in's name;
    /// default: the built-in T-maze's.
    pub config: Option<PathBuf>,
    /// Override a config value: `--set executor.stall_frames=20`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The robot's sensor channels in frame order, `NAME:MIN:MAX` each (its hello's); default:
    /// the simulator's and the emulator's, all in [0, 1].
    #[arg(long = "sensor", value_name = "NAME:MIN:MAX")]
    pub sensors: Vec<String>,
    /// Extra directories to search for the bundle's learner plugin.
    #[arg(long = "plugin-path")]
    pub plugin_path: Vec<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

fn layout(specs: &[String]) -> Result<SensorLayout> {
    if specs.is_empty() {
        return Ok(SensorLayout::simulator());
    }
    let mut names = Vec::new();
    let mut ranges = Vec::new();
    for s in specs {
        let parts: Vec<&str> = s.split(':').collect();
        let [name, min, max] = parts[..] else {
            bail!("--sensor {s:?}: expected NAME:MIN:MAX, e.g. ir_left_front:0:1");
        };
        let num = |v: &str, what: &str| -> Result<f32> {
            v.parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| format!("--sensor {s:?}: {what} {v:?} is not a finite number"))
        };
        let (lo, hi) = (num(min, "MIN")?, num(max, "MAX")?);
        if lo >= hi {
            bail!("--sensor {s:?}: MIN must be below MAX");
        }
        names.push(name.to_string());
        ranges.push(SensorRange::new(lo, hi));
    }
    Ok(SensorLayout { names, ranges })
}

impl ExportArgs {
    /// Exports, then writes (nothing is written when the export fails).
    pub fn run(&self) -> Result<u8> {
        let bundle = Bundle::load(&self.policy)?;
        let mut set = self.set.clone();
        if self.config.is_none() {
            set.insert(0, format!("task={:?}", bundle.manifest.task));
        }
        let config = engram_pipeline::PipelineConfig::load_or_builtin(
            self.config.as_deref(),
            engram_pipeline::DEFAULT_CONFIG,
            &set,
        )?;
        let options = ExportOptions {
            executor: config.executor.clone(),
            layout: layout(&self.sensors)?,
            plugin_path: config
                .learner
                .plugin_path
                .iter()
                .chain(&self.plugin_path)
                .cloned()
                .collect(),
        };
        let policy = engram_export::export_bundle(&self.policy, &options)?;
        let files = policy.write(&self.c)?;
        if self.json {
            let report = serde_json::json!({
                "policy": self.policy,
                "files": files,
                "libm": policy.libm,
                "notes": policy.notes,
            });
            println!("{report}");
        } else {
            for f in &files {
                println!("wrote {}", f.display());
            }
            println!(
                "build: cc -std=c99 -O2 -c {}  (link with -lm: {})",
                self.c.join("engram_policy.c").display(),
                policy.libm.join(", ")
            );
        }
        Ok(crate::exit::OK)
    }
}
