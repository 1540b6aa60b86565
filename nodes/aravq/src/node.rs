//! The extractor node: `sensors` → ARAVQ → one `events` entry per frame.
//!
//! Every frame gets an answer (in lockstep the executor waits for it), also a rejected one
//! (NaN, infinity, wrong length), which is counted and answered with "no winner". At an episode
//! start the input buffer is emptied (the robot was carried back to the start), so the first
//! stable winner of each episode is an event. The frame's work is [`ExtractorStage`]; this loop
//! only receives and sends.

use std::path::PathBuf;

use engram_bus::{topics, Bus, BusError, EventHeader, NodeReport, SensorHeader};
use serde::{Deserialize, Serialize};

pub use crate::stage::ExtractorStage;
use crate::{AravqConfig, AravqError, ModelSet};

/// How the extractor node runs (the `[extractor]` config section).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExtractorOptions {
    /// Start from the model vectors saved in this JSON file (frozen or adapting per
    /// `aravq.adapt`). Default: start empty.
    pub models: Option<PathBuf>,
    /// Save the model vectors here when the node stops. Default: don't.
    pub save_models: Option<PathBuf>,
}

/// The topics the extractor node subscribes to (a source waits for these subscribers).
pub const SUBSCRIBES: &[engram_bus::schema::Channel] = &[engram_bus::schema::Channel::Sensors];

/// Runs the extractor on `bus` until shutdown; `dim` is the sensor frame length.
pub fn run(
    bus: &Bus,
    config: &AravqConfig,
    options: &ExtractorOptions,
    dim: usize,
) -> Result<NodeReport, AravqError> {
    let models = options.models.as_deref().map(ModelSet::load).transpose()?;
    run_with_models(bus, config, models, options.save_models.as_deref(), dim)
}

/// [`run`] starting from `models` (e.g. a policy bundle's frozen set); `save_models` as
/// [`ExtractorOptions::save_models`].
pub fn run_with_models(
    bus: &Bus,
    config: &AravqConfig,
    models: Option<ModelSet>,
    save_models: Option<&std::path::Path>,
    dim: usize,
) -> Result<NodeReport, AravqError> {
    let mut stage = ExtractorStage::new(config, models, dim)?;
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)?
        .subscriber()?;
    let events = bus
        .slice_topic::<EventHeader>(topics::EVENTS)?
        .publisher(dim)?;
    loop {
        let frame = match sensors.recv(None) {
            Ok(f) => f,
            Err(BusError::Shutdown) => break,
            Err(e) => return Err(e.into()),
        };
        let (header, vector) = stage.step(frame.header(), frame.values());
        events.send(&header, vector)?;
    }
    let (report, models) = stage.finish();
    if let Some(path) = save_models {
        models.save(path)?;
    }
    Ok(report)
}
