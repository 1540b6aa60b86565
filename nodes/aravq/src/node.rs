//! The extractor node: `sensors` → ARAVQ → one `events` entry per frame.
//!
//! Every frame gets an answer (in lockstep the executor waits for it), also a rejected one
//! (NaN, infinity, wrong length), which is counted and answered with "no winner". At an episode
//! start the input buffer is emptied (the robot was carried back to the start), so the first
//! stable winner of each episode is an event.

use std::path::PathBuf;

use engram_bus::{topics, Bus, BusError, EventHeader, NodeReport, SensorHeader};
use serde::{Deserialize, Serialize};

use crate::{Aravq, AravqConfig, AravqError, ModelSet};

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

/// Runs the extractor on `bus` until shutdown; `dim` is the sensor frame length.
pub fn run(
    bus: &Bus,
    config: &AravqConfig,
    options: &ExtractorOptions,
    dim: usize,
) -> Result<NodeReport, AravqError> {
    let mut aravq = match &options.models {
        Some(path) => Aravq::with_models(config.clone(), ModelSet::load(path)?)?,
        None => Aravq::new(config.clone(), dim)?,
    };
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)?
        .subscriber()?;
    let events = bus
        .slice_topic::<EventHeader>(topics::EVENTS)?
        .publisher(dim)?;
    let mut report = NodeReport::new("aravq");
    let mut episode = u32::MAX;
    let mut n_events = 0u64;
    loop {
        let frame = match sensors.recv(None) {
            Ok(f) => f,
            Err(BusError::Shutdown) => break,
            Err(e) => return Err(e.into()),
        };
        let h = *frame.header();
        if h.episode != episode {
            if episode != u32::MAX {
                aravq.reset_episode();
            }
            episode = h.episode;
        }
        let step = aravq.step(frame.values());
        drop(frame);
        let mut header = EventHeader {
            seq: h.seq,
            stamp_ns: h.stamp_ns,
            episode: h.episode,
            winner: EventHeader::NO_WINNER,
            model_count: aravq.model_count() as u32,
            ..Default::default()
        };
        let mut vector: &[f32] = &[];
        if let Ok(step) = step {
            header.is_event = step.is_event as u8;
            header.stable = step.stable as u8;
            header.allocated = step.allocated as u8;
            if let Some(w) = step.winner {
                header.winner = w as i32;
                vector = aravq.models().get(w).unwrap_or(&[]);
            }
            n_events += step.is_event as u64;
        }
        header.len = vector.len() as u32;
        events.send(&header, vector)?;
        report.count(topics::EVENTS, &header, vector);
    }
    if let Some(path) = &options.save_models {
        aravq.models().save(path)?;
    }
    report.rejected = aravq.rejected();
    report.note("model_vectors", aravq.model_count());
    report.note("events", n_events);
    Ok(report)
}
