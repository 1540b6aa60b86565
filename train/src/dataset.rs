//! [`Dataset`]: recorded sessions → episodes of event steps, events re-extracted with a
//! frozen model-vector set (paper §IV).
//!
//! Online, ARAVQ's model-vector set grows while the robot explores, so early episodes were cut
//! by a set that was still incomplete. Offline, every episode is seen again through one
//! *frozen* set — the sessions' final set, or one given — which is the set the policy will see
//! when it drives the robot. The steps are cut by [`engram_replay::build_steps`], the same
//! function that cuts the online events, so there is one [`Step`] type and one definition of
//! its action (the behavior on the step's last frame; see [`engram_replay::Step`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use engram_aravq::node::ExtractorStage;
use engram_aravq::{AravqConfig, ModelSet};
use engram_bus::Outcome;
use engram_policy::Support;
use engram_replay::{EventAt, Step};
use engram_task::{BehaviorSet, Task};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::sync::Arc;

use crate::TrainError;

/// How a [`Dataset`] is built.
#[derive(Debug, Clone, Default)]
pub struct DatasetOptions {
    /// ARAVQ parameters. Default: the first session's own (the `[aravq]` section of the config
    /// it recorded), else the paper's (δ=.3, ε=.8, n=10, β=.001).
    pub aravq: Option<AravqConfig>,
    /// The frozen model vectors. Default: the sessions' final set — ARAVQ run over their sensor
    /// frames in order, buffer emptied at each episode start, exactly as the extractor node
    /// learned it online.
    pub models: Option<ModelSet>,
}

/// Where a dataset's episodes came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SessionSource {
    /// The file's name (without its directory, so bundles do not depend on where they were
    /// trained).
    pub name: String,
    /// SHA-256 of the whole file, lower-case hex.
    pub sha256: String,
    /// Complete episodes taken from it.
    pub episodes: usize,
    /// Episodes left out (no end recorded, or frames without a motor command).
    pub skipped: usize,
}

/// One training episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    /// Index of its session in [`Dataset::sessions`].
    pub session: usize,
    /// Episode number in that session.
    pub index: u32,
    /// How it ended.
    #[serde(serialize_with = "ser_outcome")]
    pub outcome: Outcome,
    /// Sum of its rewards.
    pub reward: f32,
    /// Its event steps; the last one is terminal.
    pub steps: Vec<Step>,
}

fn ser_outcome<S: serde::Serializer>(o: &Outcome, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(o.name())
}

/// Episodes of event steps from one or more recorded sessions.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// ARAVQ parameters used for re-extraction (`adapt = false`: frozen).
    pub aravq: AravqConfig,
    /// The frozen model vectors the events were re-extracted with.
    pub models: ModelSet,
    /// Sensor values per frame.
    pub sensor_len: usize,
    /// The sessions' sensor layout (names and ranges), which the augmentation reads.
    pub layout: crate::SensorLayout,
    /// Complete episodes, in session order.
    pub episodes: Vec<Episode>,
    /// The recorded frames of each of `episodes` (same order), for [`crate::Augmentation`].
    pub recorded: Vec<engram_replay::Episode>,
    /// The sessions, in the order given.
    pub sessions: Vec<SessionSource>,
    /// Which actions the robot took in which situation (the greedy policy's constraint, see
    /// [`Support`]).
    pub support: Support,
    /// After how many earlier switches of an episode the recorded robot started a switch (the
    /// T-maze's balanced explorer: only after 0), see
    /// `engram_policy::LearnerPolicy::with_new_switches_at`.
    pub new_switches_at: Vec<u32>,
    /// The task the sessions ran (they all name the same one).
    pub task: Arc<dyn Task>,
    /// The world the first session's simulator ran when its config named one (`sim.world`);
    /// `None`: the task's own (or a robot's).
    pub world: Option<String>,
}

/// After how many earlier switches the recorded robot started a switch, over `recorded`: a
/// change of the running behavior to one other than the task's default (`behaviors`) starts one.
pub fn new_switches_at(recorded: &[engram_replay::Episode], behaviors: &BehaviorSet) -> Vec<u32> {
    let mut at = std::collections::BTreeSet::new();
    for e in recorded {
        let (mut running, mut switches) = (behaviors.default, 0u32);
        for f in &e.frames {
            let b = f.behavior.unwrap_or(behaviors.default);
            if behaviors.is_switch(running, b) {
                at.insert(switches);
                switches += 1;
            }
            running = b;
        }
    }
    at.into_iter().collect()
}

/// The support of `episodes`: per step the executor acted on, the behavior started at its event
/// and, when a fallback changed it, the executed action, in the situation (previous category,
/// category). Events in the middle of a turn were no choice and are not recorded.
pub fn support_of(episodes: &[Episode]) -> Support {
    let mut support = Support::default();
    for e in episodes {
        let mut previous = None;
        for step in &e.steps {
            if step.decided {
                support.record(previous, step.category, step.started);
            }
            if step.decided && step.action != step.started {
                support.record(previous, step.category, step.action);
            }
            previous = Some(step.category);
        }
    }
    support
}

struct Loaded {
    path: PathBuf,
    sha256: String,
    episodes: Vec<engram_replay::Episode>,
    config_text: Option<String>,
    task: Arc<dyn Task>,
}

fn load(path: &Path) -> Result<Loaded, TrainError> {
    let session = |source| TrainError::Session {
        path: path.to_owned(),
        source,
    };
    let data = engram_replay::read_session(path).map_err(session)?;
    let present = data.topics.join(", ");
    for topic in ["/sensors", "/motor", "/episode"] {
        if !data.topics.iter().any(|t| t == topic) {
            return Err(TrainError::MissingTopic {
                path: path.to_owned(),
                missing: topic.into(),
                present: if present.is_empty() {
                    "none".into()
                } else {
                    present
                },
            });
        }
    }
    let bytes = std::fs::read(path).map_err(|source| TrainError::Io {
        what: "read",
        path: path.to_owned(),
        source,
    })?;
    let sha256 = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let config_text = data
        .metadata
        .get(engram_recorder_metadata::NAME)
        .and_then(|m| m.get("config"))
        .filter(|c| !c.trim().is_empty())
        .cloned();
    let task = data.task().map_err(session)?;
    Ok(Loaded {
        path: path.to_owned(),
        sha256,
        episodes: engram_replay::episodes_from_messages(&data.messages, task.behaviors()),
        config_text,
        task,
    })
}

/// Names of the recorder's metadata (kept here so the trainer needs no recorder dependency).
mod engram_recorder_metadata {
    /// The metadata record describing a session (`engram_recorder::METADATA_NAME`).
    pub const NAME: &str = "engram";
}

/// The `sim.world` of a recorded pipeline config, if it names one.
fn world_of(config_text: &str) -> Option<String> {
    let table: toml::Table = config_text.parse().ok()?;
    let world = table.get("sim")?.get("world")?.as_str()?;
    Some(world.to_string())
}

/// The `[aravq]` section of a recorded pipeline config, if it has one.
fn aravq_of(path: &Path, config_text: &str) -> Result<Option<AravqConfig>, TrainError> {
    let bad = |reason: String| TrainError::SessionConfig {
        path: path.to_owned(),
        reason,
    };
    let table: toml::Table = config_text
        .parse()
        .map_err(|e: toml::de::Error| bad(e.message().to_string()))?;
    match table.get("aravq") {
        None => Ok(None),
        Some(v) => v
            .clone()
            .try_into::<AravqConfig>()
            .map(Some)
            .map_err(|e| bad(e.message().to_string())),
    }
}

/// The sessions' sensor layout: the first one's recorded robot layout, else the simulator's
/// (a simulator session, or one recorded before layouts were), else unnamed channels; every
/// session that records one must record the same names.
fn layout_of(loaded: &[Loaded], dim: usize) -> Result<crate::SensorLayout, TrainError> {
    let mut found: Option<(crate::SensorLayout, &Path)> = None;
    for l in loaded {
        let Some(text) = &l.config_text else { continue };
        let Some(layout) =
            crate::SensorLayout::of_config(text).map_err(|reason| TrainError::SessionConfig {
                path: l.path.clone(),
                reason,
            })?
        else {
            continue;
        };
        if layout.len() != dim {
            return Err(TrainError::Layout {
                what: format!("the layout recorded in {}", l.path.display()),
                got: layout.len(),
                expected: dim,
                why: "its sensor frames".into(),
            });
        }
        match &found {
            Some((first, path)) if first.sensors != layout.sensors => {
                return Err(TrainError::SessionConfig {
                    path: l.path.clone(),
                    reason: format!(
                        "its sensor layout differs from the one of {}: {} against {}",
                        path.display(),
                        names(&layout),
                        names(first)
                    ),
                })
            }
            Some(_) => {}
            None => found = Some((layout, &l.path)),
        }
    }
    Ok(match found {
        Some((layout, _)) => layout,
        None if dim == engram_sim::SENSOR_LEN => crate::SensorLayout::simulator(),
        None => crate::SensorLayout::unnamed(dim),
    })
}

fn names(layout: &crate::SensorLayout) -> String {
    let n: Vec<&str> = layout.sensors.iter().map(|s| s.name.as_str()).collect();
    format!("[{}]", n.join(", "))
}

/// `episode` cut into steps by the events `extractor` (frozen; the extractor node's own stage,
/// its buffer emptied first) finds.
fn steps_with(
    extractor: &mut ExtractorStage,
    models: &ModelSet,
    episode: &engram_replay::Episode,
    behaviors: &BehaviorSet,
) -> Vec<Step> {
    extractor.begin_episode();
    let mut events = Vec::new();
    for (i, f) in episode.frames.iter().enumerate() {
        if let (Some(w), true) = extractor.classify(&f.values) {
            events.push(EventAt {
                frame: i,
                category: w as u32,
                vector: models.get(w).unwrap_or(&[]).to_vec(),
            });
        }
    }
    engram_replay::build_steps(episode, &events, &BTreeMap::new(), behaviors)
}

impl Dataset {
    /// Perturbed copies of every episode (`copies` each, drawn from `rng`), their events
    /// re-extracted with the frozen model vectors ([`crate::Augmentation`]).
    pub fn augmented(
        &self,
        augmentation: &crate::Augmentation,
        copies: usize,
        rng: &mut rand_chacha::ChaCha8Rng,
    ) -> Vec<Episode> {
        let mut extractor =
            ExtractorStage::new(&self.aravq, Some(self.models.clone()), self.models.dim())
                .expect("the dataset's own frozen set");
        let mut out = Vec::with_capacity(copies * self.episodes.len());
        for _ in 0..copies {
            for (e, r) in self.episodes.iter().zip(&self.recorded) {
                let copy = augmentation.perturb(r, &self.layout, rng);
                let steps = steps_with(&mut extractor, &self.models, &copy, self.task.behaviors());
                if !steps.is_empty() {
                    out.push(Episode { steps, ..e.clone() });
                }
            }
        }
        out
    }

    /// Reads `paths` (MCAP sessions, as `engram run --record` writes them) and builds the
    /// dataset. A damaged file is used as far as it is whole; an episode without its end or
    /// with frames that lack a motor command is left out (counted in
    /// [`SessionSource::skipped`]).
    pub fn from_sessions(paths: &[PathBuf], options: &DatasetOptions) -> Result<Self, TrainError> {
        if paths.is_empty() {
            return Err(TrainError::InvalidOption {
                option: "sessions",
                value: "none".into(),
                expected: "at least one session file",
            });
        }
        let loaded = paths
            .iter()
            .map(|p| load(p))
            .collect::<Result<Vec<_>, _>>()?;
        let mut sensor_len: Option<(usize, String)> = None;
        for l in &loaded {
            for e in &l.episodes {
                for f in &e.frames {
                    match &sensor_len {
                        None => sensor_len = Some((f.values.len(), l.path.display().to_string())),
                        Some((n, first)) if *n != f.values.len() => {
                            return Err(TrainError::Layout {
                                what: format!("session {}", l.path.display()),
                                got: f.values.len(),
                                expected: *n,
                                why: format!("the sensor frames of {first}"),
                            })
                        }
                        Some(_) => {}
                    }
                }
            }
        }
        let list = || {
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let Some((dim, _)) = sensor_len else {
            return Err(TrainError::NoEpisodes {
                paths: list(),
                detail: "no sensor frames at all".into(),
            });
        };
        let task = loaded[0].task.clone();
        if let Some(other) = loaded.iter().find(|l| l.task.spec() != task.spec()) {
            return Err(TrainError::SessionConfig {
                path: other.path.clone(),
                reason: format!(
                    "it ran task `{}`, and {} ran `{}`: one dataset is one task",
                    other.task.name(),
                    loaded[0].path.display(),
                    task.name()
                ),
            });
        }
        let layout = layout_of(&loaded, dim)?.with_roles_of(task.as_ref());
        let aravq = match &options.aravq {
            Some(c) => c.clone(),
            None => match &loaded[0].config_text {
                Some(text) => aravq_of(&loaded[0].path, text)?.unwrap_or_default(),
                None => AravqConfig::default(),
            },
        };
        let models = match &options.models {
            Some(m) => {
                if m.dim() != dim {
                    return Err(TrainError::Layout {
                        what: "the given model vectors".into(),
                        got: m.dim(),
                        expected: dim,
                        why: "the sessions' sensor frames".into(),
                    });
                }
                m.clone()
            }
            None => {
                // As the extractor node learned it: one ARAVQ over everything, in order.
                let learning = AravqConfig {
                    adapt: true,
                    ..aravq.clone()
                };
                let mut online = ExtractorStage::new(&learning, None, dim)?;
                for l in &loaded {
                    for e in &l.episodes {
                        online.begin_episode();
                        for f in &e.frames {
                            online.classify(&f.values);
                        }
                    }
                }
                online.finish().1
            }
        };
        let frozen = AravqConfig {
            adapt: false,
            ..aravq.clone()
        };
        let mut extractor = ExtractorStage::new(&frozen, Some(models.clone()), models.dim())?;
        let mut episodes = Vec::new();
        let mut recorded = Vec::new();
        let mut sessions = Vec::new();
        let mut found = (0usize, 0usize, 0usize); // episodes, without end, without motor
        for (si, l) in loaded.iter().enumerate() {
            let mut source = SessionSource {
                name: l
                    .path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                sha256: l.sha256.clone(),
                episodes: 0,
                skipped: 0,
            };
            for e in &l.episodes {
                found.0 += 1;
                let usable = e.is_complete() && e.has_motor() && !e.frames.is_empty();
                if !usable {
                    found.1 += !e.is_complete() as usize;
                    found.2 += (e.is_complete() && !e.has_motor()) as usize;
                    source.skipped += 1;
                    continue;
                }
                let steps = steps_with(&mut extractor, &models, e, task.behaviors());
                if steps.is_empty() {
                    source.skipped += 1;
                    continue;
                }
                source.episodes += 1;
                episodes.push(Episode {
                    session: si,
                    index: e.index,
                    outcome: e.outcome.unwrap_or(Outcome::None),
                    reward: e.reward,
                    steps,
                });
                // What a robot cannot know stays out: the training data has no cue.
                recorded.push(engram_replay::Episode {
                    cue: None,
                    ..e.clone()
                });
            }
            sessions.push(source);
        }
        if episodes.is_empty() {
            return Err(TrainError::NoEpisodes {
                paths: list(),
                detail: format!(
                    "{} episodes found, {} without an end, {} with frames lacking a motor command",
                    found.0, found.1, found.2
                ),
            });
        }
        let first = episodes[0].reward;
        if episodes.iter().all(|e| e.reward == first) {
            return Err(TrainError::SameReward {
                paths: list(),
                episodes: episodes.len(),
                reward: first,
            });
        }
        let world = loaded[0].config_text.as_deref().and_then(world_of);
        Ok(Dataset {
            aravq: frozen,
            models,
            sensor_len: dim,
            layout,
            support: support_of(&episodes),
            new_switches_at: new_switches_at(&recorded, task.behaviors()),
            task,
            world,
            episodes,
            recorded,
            sessions,
        })
    }

    /// Event steps over all episodes (one offline iteration is one step).
    pub fn steps(&self) -> usize {
        self.episodes.iter().map(|e| e.steps.len()).sum()
    }

    /// Mean events (steps) per episode.
    pub fn events_per_episode(&self) -> f64 {
        self.steps() as f64 / self.episodes.len().max(1) as f64
    }

    /// The learner's problem shape for this data: `n_actions` actions, one category per model
    /// vector, observations of the model-vector length.
    pub fn spec(&self, n_actions: usize, seed: u64) -> engram_plugin::LearnerSpec {
        engram_plugin::LearnerSpec {
            n_actions,
            n_categories: self.models.len().max(1),
            vector_len: self.models.dim(),
            seed,
        }
    }
}
