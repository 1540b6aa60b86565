//! Replaying a session: onto the bus with its timing ([`run_replay`]), or frame by frame as a
//! pipeline's source ([`ReplaySource`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use engram_bus::schema::{Channel, Message};
use engram_bus::{
    shutdown, AnyPublisher, Bus, BusOptions, EpisodeEvent, Odometry, SensorHeader, TruePose,
};
use serde::Serialize;

use crate::episodes::read_messages;
use crate::reader::{Ending, Item, SessionReader};
use crate::ReplayError;

/// How fast to replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// The original timing divided by this factor (`2.0`: twice as fast).
    Rate(f64),
    /// As fast as the bus takes it (`--max`).
    Max,
}

/// Options of [`run_replay`].
#[derive(Clone)]
pub struct ReplayOptions {
    /// Session file. Required.
    pub input: PathBuf,
    /// Pipeline to publish on. Required.
    pub pipeline: String,
    /// Bus options; must match the pipeline's. Default: [`BusOptions::default`].
    pub bus: BusOptions,
    /// iceoryx2 node name. Default: `replay`.
    pub node_name: String,
    /// Timing. Default: `Rate(1.0)`, the original timing.
    pub speed: Speed,
    /// Start again at the end; each pass shifts `seq`, stamps and episode numbers past the
    /// previous pass so they keep increasing. Default: false.
    pub looping: bool,
    /// Topics to publish (`--topics`). Default: empty, meaning every engram topic in the file.
    pub channels: Vec<Channel>,
    /// Refuse a damaged file (before publishing anything) instead of replaying its whole part.
    /// Default: false.
    pub strict: bool,
    /// Stop when this flag is raised (besides SIGINT/SIGTERM). Default: none.
    pub stop: Option<Arc<AtomicBool>>,
    /// Called once the publishers exist, before the first message. Default: none.
    pub on_ready: Option<Arc<dyn Fn() + Send + Sync>>,
}

impl std::fmt::Debug for ReplayOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReplayOptions")
            .field("input", &self.input)
            .field("pipeline", &self.pipeline)
            .field("bus", &self.bus)
            .field("node_name", &self.node_name)
            .field("speed", &self.speed)
            .field("looping", &self.looping)
            .field("channels", &self.channels)
            .field("strict", &self.strict)
            .field("stop", &self.stop.is_some())
            .field("on_ready", &self.on_ready.is_some())
            .finish()
    }
}

impl ReplayOptions {
    /// Replays `input` onto `pipeline` with the original timing, the rest at defaults.
    pub fn new(input: impl Into<PathBuf>, pipeline: impl Into<String>) -> Self {
        Self {
            input: input.into(),
            pipeline: pipeline.into(),
            bus: BusOptions::default(),
            node_name: "replay".into(),
            speed: Speed::Rate(1.0),
            looping: false,
            channels: Vec::new(),
            strict: false,
            stop: None,
            on_ready: None,
        }
    }
}

/// What [`run_replay`] published.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplaySummary {
    /// Messages published, by topic.
    pub published: BTreeMap<String, u64>,
    /// Passes over the file begun.
    pub passes: u64,
    /// What was wrong with the file, if anything (its whole part was replayed).
    pub damage: Option<String>,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Whether SIGINT/SIGTERM or the stop flag ended the replay early.
    pub interrupted: bool,
}

impl ReplaySummary {
    /// All messages published.
    pub fn total(&self) -> u64 {
        self.published.values().sum()
    }
}

/// Adds `shift` to a message's seq, stamp and episode (for looping).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Shift {
    seq: u64,
    stamp: u64,
    episode: u32,
}

fn shift(m: &mut Message, s: Shift) {
    let (seq, stamp_ns, episode) = m.frame_mut();
    *seq += s.seq;
    *stamp_ns += s.stamp;
    *episode += s.episode;
}

/// A publisher per replayed topic, by [`Channel`] position.
struct Publishers([Option<AnyPublisher>; Channel::ALL.len()]);

impl Publishers {
    fn open(bus: &Bus, channels: &[Channel]) -> Result<Self, ReplayError> {
        let mut p = Publishers(Default::default());
        for &ch in channels {
            // Payloads of up to 64 values fit the first segment (the T-maze sends 5).
            p.0[ch as usize] = Some(AnyPublisher::open(bus, ch, 64)?);
        }
        Ok(p)
    }

    /// Publishes `m` if its topic is replayed; returns whether it was.
    fn send(&self, m: &Message) -> Result<bool, ReplayError> {
        Ok(match &self.0[m.topic() as usize] {
            Some(p) => p.send(m).map(|_| true)?,
            None => false,
        })
    }
}

/// Republishes the session `options.input` on the bus of `options.pipeline` with its original
/// timing (scaled by [`Speed::Rate`], or as fast as possible with [`Speed::Max`]), once or in a
/// loop, until the end, SIGINT/SIGTERM or the stop flag.
///
/// Messages go out in file order; the wait before each comes from its log time (its stamp).
/// `--max` gives the receivers no time: subscribers that fall more than the bus buffer behind
/// lose messages (a recorder reports them as gaps).
pub fn run_replay(options: ReplayOptions) -> Result<ReplaySummary, ReplayError> {
    if let Speed::Rate(r) = options.speed {
        if !(r.is_finite() && r > 0.0) {
            return Err(ReplayError::InvalidOption {
                option: "rate",
                value: r.to_string(),
                expected: "a positive, finite factor",
            });
        }
    }
    shutdown::install_handler();
    let started = Instant::now();
    if options.strict {
        let mut r = SessionReader::open(&options.input)?;
        for item in r.by_ref() {
            item?;
        }
        r.check_ending()?;
    }
    let channels = if options.channels.is_empty() {
        Channel::ALL.to_vec()
    } else {
        options.channels.clone()
    };
    let bus = Bus::with_options(&options.pipeline, &options.node_name, options.bus.clone())?;
    let publishers = Publishers::open(&bus, &channels)?;
    if let Some(ready) = &options.on_ready {
        ready();
    }
    let stop_requested = || {
        shutdown::requested()
            || options
                .stop
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
    };

    let mut summary = ReplaySummary {
        published: BTreeMap::new(),
        passes: 0,
        damage: None,
        wall_time_s: 0.0,
        interrupted: false,
    };
    let mut offset = Shift::default();
    'passes: loop {
        summary.passes += 1;
        let mut reader = SessionReader::open(&options.input)?;
        let pass_start = Instant::now();
        let mut t0: Option<u64> = None;
        let mut last = Shift::default();
        let mut sent_in_pass = 0u64;
        for item in reader.by_ref() {
            let Item::Message(raw) = item? else { continue };
            let Some(ch) = raw.channel.engram else {
                continue;
            };
            if !channels.contains(&ch) {
                continue;
            }
            let Ok(mut msg) = Message::decode(ch, &raw.data) else {
                continue;
            };
            last.seq = last.seq.max(msg.seq());
            last.stamp = last.stamp.max(msg.stamp_ns());
            last.episode = last.episode.max(msg.episode());
            if let Speed::Rate(rate) = options.speed {
                let t0 = *t0.get_or_insert(raw.log_time);
                let due =
                    Duration::from_secs_f64(raw.log_time.saturating_sub(t0) as f64 / 1e9 / rate);
                loop {
                    if stop_requested() {
                        summary.interrupted = true;
                        break 'passes;
                    }
                    let now = pass_start.elapsed();
                    if now >= due {
                        break;
                    }
                    std::thread::sleep((due - now).min(Duration::from_millis(50)));
                }
            } else if sent_in_pass % 32 == 31 {
                // Let the receivers run now and then; on two cores they share ours.
                std::thread::yield_now();
                if stop_requested() {
                    summary.interrupted = true;
                    break 'passes;
                }
            }
            shift(&mut msg, offset);
            if publishers.send(&msg)? {
                *summary.published.entry(ch.name().to_string()).or_default() += 1;
                sent_in_pass += 1;
            }
        }
        if let Some(Ending::Damaged { error, .. } | Ending::SummaryDamaged { error }) =
            reader.ending()
        {
            summary.damage = Some(error.clone());
        }
        if !options.looping || sent_in_pass == 0 || stop_requested() {
            summary.interrupted |= stop_requested();
            break;
        }
        offset = Shift {
            seq: offset.seq + last.seq + 1,
            stamp: offset.stamp + last.stamp + 1,
            episode: offset.episode + last.episode + 1,
        };
    }
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(summary)
}

/// One sensor frame of a recorded session, with what a source publishes beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceFrame {
    /// The `sensors` header.
    pub sensors: SensorHeader,
    /// The sensor values.
    pub values: Vec<f32>,
    /// The `odometry` message of the same frame, if recorded.
    pub odometry: Option<Odometry>,
    /// The `true_pose` of the same frame, if recorded (a simulated session).
    pub true_pose: Option<TruePose>,
    /// `episode` messages of the same frame, in file order (a `Start` for the first frame of an
    /// episode, an `End` for its last).
    pub episode: Vec<EpisodeEvent>,
}

/// A recorded session as a pipeline source: its frames one by one, for a source node that
/// publishes them and paces itself (lockstep or realtime, by the frames' stamps).
#[derive(Debug, Clone)]
pub struct ReplaySource {
    frames: Vec<SourceFrame>,
    pos: usize,
    looping: bool,
    offset: Shift,
    span: Shift,
    damage: Option<String>,
    skipped_frames: usize,
    closed_episodes: usize,
}

impl ReplaySource {
    /// Loads the `sensors`, `odometry`, `true_pose` and `episode` messages of the session at `path` (its whole
    /// part, if damaged). With `looping`, [`ReplaySource::next_frame`] starts again at the end,
    /// shifting seq, stamp and episode past the previous pass.
    ///
    /// A session that lost messages or was cut off still replays to its end: a frame whose
    /// `odometry` is missing (in a session that records odometry) is skipped, since a pipeline
    /// in lockstep would wait for it ([`ReplaySource::skipped_frames`]); an episode without its
    /// `End` (cut off mid-episode, or the end was lost) is ended on its last frame with outcome
    /// `aborted` and reward 0 ([`ReplaySource::closed_episodes`]).
    pub fn open(path: &Path, looping: bool) -> Result<Self, ReplayError> {
        let (messages, ending, _) = read_messages(path)?;
        let mut frames: Vec<SourceFrame> = Vec::new();
        let mut by_seq: BTreeMap<u64, usize> = BTreeMap::new();
        let mut odometry: BTreeMap<u64, Odometry> = BTreeMap::new();
        let mut true_pose: BTreeMap<u64, TruePose> = BTreeMap::new();
        let mut episode: BTreeMap<u64, Vec<EpisodeEvent>> = BTreeMap::new();
        let mut span = Shift::default();
        for m in messages {
            span.seq = span.seq.max(m.seq() + 1);
            span.stamp = span.stamp.max(m.stamp_ns() + 1);
            span.episode = span.episode.max(m.episode() + 1);
            match m {
                Message::Sensors { header, values } => {
                    by_seq.insert(header.seq, frames.len());
                    frames.push(SourceFrame {
                        sensors: header,
                        values,
                        odometry: None,
                        true_pose: None,
                        episode: Vec::new(),
                    });
                }
                Message::Odometry(o) => {
                    odometry.insert(o.seq, o);
                }
                Message::TruePose(p) => {
                    true_pose.insert(p.seq, p);
                }
                Message::Episode(e) => episode.entry(e.seq).or_default().push(e),
                _ => {}
            }
        }
        for (seq, o) in odometry {
            if let Some(&i) = by_seq.get(&seq) {
                frames[i].odometry = Some(o);
            }
        }
        for (seq, p) in true_pose {
            if let Some(&i) = by_seq.get(&seq) {
                frames[i].true_pose = Some(p);
            }
        }
        for (seq, es) in episode {
            if let Some(&i) = by_seq.get(&seq) {
                frames[i].episode = es;
            }
        }
        let before = frames.len();
        let has_odometry = frames.iter().any(|f| f.odometry.is_some());
        if has_odometry {
            // Keep an episode message of a dropped frame: a Start moves to the next frame kept,
            // an End to the last frame kept.
            let mut kept: Vec<SourceFrame> = Vec::with_capacity(frames.len());
            let mut carry: Vec<EpisodeEvent> = Vec::new();
            for mut f in frames {
                if f.odometry.is_none() {
                    for e in f.episode.drain(..) {
                        match (e.kind(), kept.last_mut()) {
                            (Some(engram_bus::EpisodeKind::Start), _) | (_, None) => carry.push(e),
                            (_, Some(last)) if last.sensors.episode == e.episode => {
                                last.episode.push(e)
                            }
                            _ => {}
                        }
                    }
                    continue;
                }
                if !carry.is_empty() {
                    let mut moved: Vec<EpisodeEvent> = carry
                        .drain(..)
                        .filter(|e| e.episode == f.sensors.episode)
                        .map(|mut e| {
                            e.seq = f.sensors.seq;
                            e.stamp_ns = f.sensors.stamp_ns;
                            e
                        })
                        .collect();
                    moved.append(&mut f.episode);
                    f.episode = moved;
                }
                kept.push(f);
            }
            frames = kept;
        }
        let skipped_frames = before - frames.len();
        // Close every episode that has no End on its last frame.
        let mut closed_episodes = 0;
        for i in 0..frames.len() {
            let last_of_episode = frames
                .get(i + 1)
                .is_none_or(|n| n.sensors.episode != frames[i].sensors.episode);
            if !last_of_episode {
                continue;
            }
            let ep = frames[i].sensors.episode;
            let ended = frames[..=i]
                .iter()
                .rev()
                .take_while(|f| f.sensors.episode == ep)
                .any(|f| {
                    f.episode
                        .iter()
                        .any(|e| e.kind() == Some(engram_bus::EpisodeKind::End))
                });
            if ended {
                continue;
            }
            let count = frames[..=i]
                .iter()
                .rev()
                .take_while(|f| f.sensors.episode == ep)
                .count();
            let cue = frames[..=i]
                .iter()
                .rev()
                .take_while(|f| f.sensors.episode == ep)
                .flat_map(|f| f.episode.iter())
                .find(|e| e.kind() == Some(engram_bus::EpisodeKind::Start))
                .map_or(0, |e| e.cue);
            let h = frames[i].sensors;
            frames[i].episode.push(EpisodeEvent {
                seq: h.seq,
                stamp_ns: h.stamp_ns,
                episode: ep,
                kind: engram_bus::EpisodeKind::End as u32,
                outcome: engram_bus::Outcome::Aborted as u32,
                cue,
                reward: 0.0,
                frames: count as u32,
            });
            closed_episodes += 1;
        }
        let damage = match ending {
            Ending::Complete => None,
            Ending::Damaged { error, .. } | Ending::SummaryDamaged { error } => Some(error),
        };
        Ok(ReplaySource {
            frames,
            pos: 0,
            looping,
            offset: Shift::default(),
            span,
            damage,
            skipped_frames,
            closed_episodes,
        })
    }

    /// Frames in one pass.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when the session has no sensor frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// What was wrong with the file, if anything.
    pub fn damage(&self) -> Option<&str> {
        self.damage.as_deref()
    }

    /// Frames left out because their `odometry` is missing.
    pub fn skipped_frames(&self) -> usize {
        self.skipped_frames
    }

    /// Episodes without an `End` in the file, ended as `aborted` on their last frame.
    pub fn closed_episodes(&self) -> usize {
        self.closed_episodes
    }

    /// The next frame (`None` at the end, unless looping).
    pub fn next_frame(&mut self) -> Option<SourceFrame> {
        if self.pos == self.frames.len() {
            if !self.looping || self.frames.is_empty() {
                return None;
            }
            self.pos = 0;
            self.offset = Shift {
                seq: self.offset.seq + self.span.seq,
                stamp: self.offset.stamp + self.span.stamp,
                episode: self.offset.episode + self.span.episode,
            };
        }
        let mut f = self.frames[self.pos].clone();
        self.pos += 1;
        let s = self.offset;
        f.sensors.seq += s.seq;
        f.sensors.stamp_ns += s.stamp;
        f.sensors.episode += s.episode;
        if let Some(o) = f.odometry.as_mut() {
            o.seq += s.seq;
            o.stamp_ns += s.stamp;
            o.episode += s.episode;
        }
        if let Some(p) = f.true_pose.as_mut() {
            p.seq += s.seq;
            p.stamp_ns += s.stamp;
            p.episode += s.episode;
        }
        for e in &mut f.episode {
            e.seq += s.seq;
            e.stamp_ns += s.stamp;
            e.episode += s.episode;
        }
        Some(f)
    }
}
