//! The bus of a running pipeline: `clean`, `topics`, `iox2-config`, `view`, `echo`.

use std::path::PathBuf;

use anyhow::Result;
use engram_pipeline::PipelineConfig;

use crate::exit;

/// The topic called `name`, or an error listing the topics.
pub fn channel(name: &str) -> Result<engram_bus::schema::Channel> {
    engram_bus::schema::Channel::from_name(name).map_err(|_| {
        anyhow::anyhow!(
            "unknown topic `{name}`; topics: {}",
            engram_bus::topics::ALL.join(", ")
        )
    })
}

/// `engram clean`.
#[derive(Debug, Clone, clap::Args)]
pub struct CleanArgs {
    /// Pipeline name.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
}

impl CleanArgs {
    /// Removes the pipeline's files, if none of its processes runs.
    pub fn run(&self) -> Result<u8> {
        let removed = crate::launcher::clean(&self.pipeline)?;
        println!("removed {removed} files of pipeline {}", self.pipeline);
        Ok(exit::OK)
    }
}

/// `engram topics`.
#[derive(Debug, Clone, clap::Args)]
pub struct TopicsArgs {
    /// Pipeline name.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
}

impl TopicsArgs {
    /// Lists the pipeline's services.
    pub fn run(&self) -> Result<u8> {
        for t in engram_bus::topics::list(&self.pipeline)? {
            println!("{:<32} {}", t.service, t.pattern);
        }
        Ok(exit::OK)
    }
}

/// `engram iox2-config`.
#[derive(Debug, Clone, clap::Args)]
pub struct Iox2ConfigArgs {
    /// Pipeline name.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
}

impl Iox2ConfigArgs {
    /// Prints the `iceoryx2.toml`.
    pub fn run(&self) -> Result<u8> {
        print!("{}", engram_bus::iceoryx2_toml(&self.pipeline)?);
        Ok(exit::OK)
    }
}

/// `engram view`.
#[derive(Debug, Clone, clap::Args)]
pub struct ViewArgs {
    /// Pipeline name.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
    /// Port to listen on (0: any free port; the address is printed).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Address to listen on (0.0.0.0: other hosts too).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: std::net::IpAddr,
    /// The pipeline's config, for the scene's maze and robot (`/scene/*`, `/tf`): a file or a
    /// built-in's name; default: the built-in T-maze (sim-tmaze).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl ViewArgs {
    /// Serves the pipeline until its run ends or Ctrl-C.
    pub fn run(&self) -> Result<u8> {
        let config = PipelineConfig::load_or_builtin(
            self.config.as_deref(),
            engram_pipeline::DEFAULT_CONFIG,
            &[],
        )?;
        let scene = config
            .pipeline
            .scene
            .then(|| engram_pipeline::resolve::scene_geometry(&config));
        view(
            self.pipeline.clone(),
            std::net::SocketAddr::new(self.host, self.port),
            scene,
        )?;
        Ok(exit::OK)
    }
}

fn view(
    pipeline: String,
    addr: std::net::SocketAddr,
    scene: Option<engram_scene::SceneGeometry>,
) -> Result<()> {
    use std::io::Write;
    engram_bus::shutdown::install_handler();
    let view = engram_view::View::bind(engram_view::ViewOptions {
        pipeline: pipeline.clone(),
        addr,
        scene,
        ..Default::default()
    })?;
    println!(
        "engram view: pipeline {pipeline} on ws://{} (Foxglove: Open connection → Foxglove WebSocket)",
        view.local_addr()
    );
    std::io::stdout().flush()?;
    let s = view.serve()?;
    if s.pipeline_ended {
        println!("engram view: pipeline {pipeline} stopped");
    }
    println!(
        "{} clients; {} messages sent, {} dropped for slow clients",
        s.clients, s.sent, s.dropped
    );
    for (topic, t) in &s.topics {
        println!(
            "  {topic:<20} {} received, {} lost on the bus, {} queued, {} dropped",
            t.received, t.bus_lost, t.queued, t.dropped
        );
    }
    Ok(())
}
