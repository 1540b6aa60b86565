//! `engram inspect`: what a session file holds.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use engram_bus::schema::Message;
use serde::Serialize;

use crate::episodes::{episodes_from_messages, task_name_of};
use crate::reader::{Ending, Item, SessionReader};
use crate::ReplayError;

/// A channel of the file and its messages.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelSummary {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema: String,
    /// Message encoding.
    pub encoding: String,
    /// Messages read.
    pub messages: u64,
    /// Messages of an engram channel that did not decode.
    pub decode_errors: u64,
}

/// An episode in brief.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeSummary {
    /// Episode number.
    pub episode: u32,
    /// Outcome name (`correct`, `wrong`, `timeout`, `aborted`), `None` if it did not end.
    pub outcome: Option<String>,
    /// Total reward.
    pub reward: f32,
    /// The episode's cue code (the task's), when known.
    pub cue: Option<u32>,
    /// The cue in the task's words (`lamp on`), when the task and the cue are known.
    pub cue_name: Option<String>,
    /// Sensor frames.
    pub frames: usize,
    /// ARAVQ events (decision points).
    pub events: usize,
}

/// ARAVQ's model vectors as the session saw them.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct ModelVectors {
    /// Model vectors ARAVQ held at the last `events` message.
    pub count: u32,
    /// The last vector seen for each winner index.
    pub vectors: BTreeMap<i32, Vec<f32>>,
}

/// Sensor values a sensor cannot have ([`engram_bus::guard`]): what the source's guard held
/// while recording (from the recorder's metadata), and non-finite values in the file itself
/// (a file written before the guard, or by another tool).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct SensorFaults {
    /// The guard's counts were recorded (`sensor_faults.*` in `engram.recording`).
    pub recorded: bool,
    /// Frames the source's guard looked at.
    pub frames: u64,
    /// Frames in which it held at least one value.
    pub held_frames: u64,
    /// Per channel (index, as in the frames), the values it held, by kind.
    pub held: BTreeMap<usize, engram_bus::guard::ChannelFaults>,
    /// Per topic (`sensors`, `events`), non-finite values in the file's messages.
    pub non_finite_in_file: BTreeMap<String, u64>,
}

impl SensorFaults {
    /// All values the guard held.
    pub fn held_values(&self) -> u64 {
        self.held.values().map(|c| c.total()).sum()
    }
}

/// What [`inspect`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inspection {
    /// The file.
    pub path: String,
    /// MCAP profile.
    pub profile: String,
    /// Library that wrote it.
    pub library: String,
    /// `complete`, `summary damaged` or `damaged`.
    pub status: String,
    /// What is wrong with the file, if anything.
    pub damage: Option<String>,
    /// Complete chunks read.
    pub chunks: u64,
    /// Channels, in file order.
    pub channels: Vec<ChannelSummary>,
    /// Messages read, all channels.
    pub messages: u64,
    /// First and last log time, ns.
    pub time_range_ns: Option<(u64, u64)>,
    /// Last minus first log time, s.
    pub duration_s: f64,
    /// Metadata records by name (the `config` text included).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The task the session ran (its metadata's, else the default task).
    pub task: String,
    /// Episodes in order.
    pub episodes: Vec<EpisodeSummary>,
    /// Mean ARAVQ events per episode that ended.
    pub events_per_episode: f64,
    /// Model vectors.
    pub model_vectors: ModelVectors,
    /// Messages the recorder counted as lost on the bus, by topic (from its metadata record
    /// `engram.recording`; empty when the file has none). Topics with no loss are listed with 0.
    pub lost: BTreeMap<String, u64>,
    /// Sensor values a sensor cannot have: held by the source's guard, or in the file.
    pub sensor_faults: SensorFaults,
}

impl Inspection {
    /// Messages lost while recording, all topics.
    pub fn lost_total(&self) -> u64 {
        self.lost.values().sum()
    }
}

/// Reads the session at `path` as far as it is whole and describes it. A damaged file is
/// described up to the damage (see [`Inspection::damage`]); a file that is not MCAP is an error.
pub fn inspect(path: &Path) -> Result<Inspection, ReplayError> {
    let mut reader = SessionReader::open(path)?;
    let mut out = Inspection {
        path: path.display().to_string(),
        profile: String::new(),
        library: String::new(),
        status: String::new(),
        damage: None,
        chunks: 0,
        channels: Vec::new(),
        messages: 0,
        time_range_ns: None,
        duration_s: 0.0,
        metadata: BTreeMap::new(),
        task: String::new(),
        episodes: Vec::new(),
        events_per_episode: 0.0,
        model_vectors: ModelVectors::default(),
        lost: BTreeMap::new(),
        sensor_faults: SensorFaults::default(),
    };
    let mut index: BTreeMap<u16, usize> = BTreeMap::new();
    let mut decoded = Vec::new();
    let mut frames: BTreeMap<u32, usize> = BTreeMap::new();
    for item in reader.by_ref() {
        match item? {
            Item::Header { profile, library } => {
                out.profile = profile;
                out.library = library;
            }
            Item::Channel(c) => {
                index.insert(c.id, out.channels.len());
                out.channels.push(ChannelSummary {
                    topic: c.topic.clone(),
                    schema: c.schema_name.clone(),
                    encoding: c.message_encoding.clone(),
                    messages: 0,
                    decode_errors: 0,
                });
            }
            Item::Message(m) => {
                out.messages += 1;
                out.time_range_ns = Some(match out.time_range_ns {
                    None => (m.log_time, m.log_time),
                    Some((a, b)) => (a.min(m.log_time), b.max(m.log_time)),
                });
                let Some(&i) = index.get(&m.channel.id) else {
                    continue;
                };
                out.channels[i].messages += 1;
                if let Some(ch) = m.channel.engram {
                    match Message::decode(ch, &m.data) {
                        Ok(msg) => {
                            if let Message::Events {
                                header,
                                model_vector,
                            } = &msg
                            {
                                out.model_vectors.count = header.model_count;
                                if header.winner >= 0 && !model_vector.is_empty() {
                                    out.model_vectors
                                        .vectors
                                        .insert(header.winner, model_vector.clone());
                                }
                            }
                            let floats = match &msg {
                                Message::Sensors { values, .. } => Some(values),
                                Message::Events { model_vector, .. } => Some(model_vector),
                                _ => None,
                            };
                            if let Some(v) = floats {
                                let bad = v.iter().filter(|x| !x.is_finite()).count() as u64;
                                if bad > 0 {
                                    *out.sensor_faults
                                        .non_finite_in_file
                                        .entry(ch.name().to_string())
                                        .or_default() += bad;
                                }
                            }
                            // Raw sensor frames are counted and kept without their values (the
                            // summary needs none; the steps need the frames' seqs).
                            if let Message::Sensors { header, .. } = &msg {
                                *frames.entry(header.episode).or_default() += 1;
                                decoded.push(Message::Sensors {
                                    header: *header,
                                    values: Vec::new(),
                                });
                            } else {
                                decoded.push(msg);
                            }
                        }
                        Err(_) => out.channels[i].decode_errors += 1,
                    }
                }
            }
            Item::Metadata { name, map } => {
                out.metadata.insert(name, map);
            }
        }
    }
    out.chunks = reader.chunks();
    let ending = reader.ending().cloned().unwrap_or(Ending::Complete);
    (out.status, out.damage) = match ending {
        Ending::Complete => ("complete".into(), None),
        Ending::SummaryDamaged { error } => ("summary damaged".into(), Some(error)),
        Ending::Damaged { error, .. } => ("damaged".into(), Some(error)),
    };
    if let Some((a, b)) = out.time_range_ns {
        out.duration_s = (b - a) as f64 / 1e9;
    }
    if let Some(rec) = out.metadata.get("engram.recording") {
        for (k, v) in rec {
            if let (Some(topic), Ok(n)) = (k.strip_suffix(".lost"), v.parse::<u64>()) {
                out.lost.insert(topic.to_string(), n);
            }
        }
        out.sensor_faults.read_metadata(rec);
    }
    out.task = task_name_of(&out.metadata);
    let task = engram_task::resolve(&out.task).ok();
    // A task this build does not know: its steps are still cut at every event.
    let behaviors = task.as_ref().map_or_else(
        || engram_task::BehaviorSet {
            behaviors: Vec::new(),
            default: 0,
        },
        |t| t.behaviors().clone(),
    );
    let episodes = episodes_from_messages(&decoded, &behaviors);
    out.episodes = episodes
        .iter()
        .map(|e| EpisodeSummary {
            episode: e.index,
            outcome: e.outcome.map(|o| o.name().to_string()),
            reward: e.reward,
            cue: e.cue,
            cue_name: match (&task, e.cue) {
                (Some(t), Some(c)) => Some(t.cue_name(c)),
                _ => None,
            },
            frames: frames.get(&e.index).copied().unwrap_or(0),
            events: e.steps.len(),
        })
        .collect();
    let ended: Vec<_> = out
        .episodes
        .iter()
        .filter(|e| e.outcome.is_some())
        .collect();
    if !ended.is_empty() {
        out.events_per_episode =
            ended.iter().map(|e| e.events as f64).sum::<f64>() / ended.len() as f64;
    }
    Ok(out)
}

impl SensorFaults {
    /// Takes the `sensor_faults.*` entries of the recorder's metadata record.
    fn read_metadata(&mut self, rec: &BTreeMap<String, String>) {
        for (k, v) in rec {
            let Some(key) = k.strip_prefix("sensor_faults.") else {
                continue;
            };
            let Ok(n) = v.parse::<u64>() else { continue };
            self.recorded = true;
            match key.split_once('.') {
                None if key == "frames" => self.frames = n,
                None if key == "held_frames" => self.held_frames = n,
                None => {}
                Some((i, kind)) => {
                    let Ok(i) = i.parse::<usize>() else { continue };
                    let c = self.held.entry(i).or_default();
                    match kind {
                        "nan" => c.nan = n,
                        "pos_inf" => c.pos_inf = n,
                        "neg_inf" => c.neg_inf = n,
                        "out_of_range" => c.out_of_range = n,
                        _ => {}
                    }
                }
            }
        }
    }
}

impl Inspection {
    /// The JSON object `engram inspect --json` prints.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("an Inspection always serializes")
    }

    /// The human-readable report `engram inspect` prints.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.path);
        if let Some(d) = &self.damage {
            let _ = writeln!(s, "  DAMAGED: {d}");
            let _ = writeln!(
                s,
                "  (everything before the damage is below; `engram recover` writes a whole copy)"
            );
        }
        let _ = writeln!(
            s,
            "  status {}, profile {:?}, library {:?}, {} chunks",
            self.status, self.profile, self.library, self.chunks
        );
        let _ = writeln!(
            s,
            "  {} messages over {:.3} s",
            self.messages, self.duration_s
        );
        if self.lost_total() > 0 {
            let per: Vec<String> = self
                .lost
                .iter()
                .filter(|(_, &n)| n > 0)
                .map(|(t, n)| format!("{t} {n}"))
                .collect();
            let _ = writeln!(
                s,
                "  LOST while recording: {} messages ({}) — the bus dropped them before the recorder took them",
                self.lost_total(),
                per.join(", ")
            );
        } else if !self.lost.is_empty() {
            let _ = writeln!(s, "  recorded without loss (the recorder counted none)");
        }
        let f = &self.sensor_faults;
        if f.recorded && f.held_values() > 0 {
            let per: Vec<String> = f
                .held
                .iter()
                .filter(|(_, c)| c.total() > 0)
                .map(|(i, c)| {
                    let kinds: Vec<String> = c
                        .kinds()
                        .iter()
                        .filter(|(_, n)| *n > 0)
                        .map(|(k, n)| format!("{k} {n}"))
                        .collect();
                    format!("channel {i}: {}", kinds.join(", "))
                })
                .collect();
            let _ = writeln!(
                s,
                "  sensor values held: {} values in {} of {} frames — a sensor cannot have them \
                 (NaN, ±inf, >10% out of range); each held its channel's last good value ({})",
                f.held_values(),
                f.held_frames,
                f.frames,
                per.join("; ")
            );
        } else if f.recorded {
            let _ = writeln!(
                s,
                "  sensor values: all {} frames as the source read them (none held)",
                f.frames
            );
        }
        for (topic, n) in &f.non_finite_in_file {
            let _ = writeln!(s, "  NON-FINITE values in the file: {topic} {n}");
        }
        if let Some(m) = self.metadata.get("engram") {
            let get = |k: &str| m.get(k).map(String::as_str).unwrap_or("?");
            let _ = writeln!(
                s,
                "  pipeline {}, task {}, engram {}",
                get("pipeline"),
                self.task,
                get("engram_version")
            );
            let aravq: Vec<String> = m
                .iter()
                .filter_map(|(k, v)| k.strip_prefix("aravq.").map(|k| format!("{k}={v}")))
                .collect();
            if !aravq.is_empty() {
                let _ = writeln!(s, "  aravq {}", aravq.join(" "));
            }
        }
        let _ = writeln!(s, "channels:");
        // Columns as wide as the longest name (`/scene/odometry_pose`, a standard type's).
        let tw = self
            .channels
            .iter()
            .map(|c| c.topic.len())
            .max()
            .unwrap_or(0)
            .max(12);
        let sw = self
            .channels
            .iter()
            .map(|c| c.schema.len())
            .max()
            .unwrap_or(0)
            .max(32);
        for c in &self.channels {
            let _ = write!(
                s,
                "  {:<tw$} {:<sw$} {:>9} messages",
                c.topic, c.schema, c.messages
            );
            if c.decode_errors > 0 {
                let _ = write!(s, " ({} undecodable)", c.decode_errors);
            }
            s.push('\n');
        }
        if !self.episodes.is_empty() {
            let _ = writeln!(
                s,
                "episodes: {} ({:.1} events per ended episode)",
                self.episodes.len(),
                self.events_per_episode
            );
            for e in &self.episodes {
                let cue = match (&e.cue_name, e.cue) {
                    (Some(n), _) => n.clone(),
                    (None, Some(c)) => format!("cue {c}"),
                    (None, None) => "cue ?".to_string(),
                };
                let _ = writeln!(
                    s,
                    "  {:>4}  {:<8} reward {:>5.2}  {:<9} {:>5} frames {:>3} events",
                    e.episode,
                    e.outcome.as_deref().unwrap_or("(open)"),
                    e.reward,
                    cue,
                    e.frames,
                    e.events
                );
            }
        }
        let _ = writeln!(s, "model vectors: {}", self.model_vectors.count);
        for (i, v) in &self.model_vectors.vectors {
            let vals: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
            let _ = writeln!(s, "  {i:>3}: [{}]", vals.join(", "));
        }
        s
    }
}
