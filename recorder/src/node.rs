//! The recorder node: subscribes to a pipeline's topics on the bus and writes them through a
//! [`SessionWriter`].

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use engram_bus::schema::{Channel, Message};
use engram_bus::{shutdown, AnySubscriber, Bus, BusOptions, EpisodeKind, Ipc};
use engram_scene::{Scene, SceneGeometry};
use iceoryx2::prelude::{CallbackProgression, SignalHandlingMode, WaitSetBuilder};
use serde::Serialize;

use crate::session::{SessionOptions, SessionWriter};
use crate::RecorderError;

/// Longest the loop sleeps before it looks at its stop conditions again (50 wake-ups a second
/// when idle: nothing next to a pipeline's own).
const POLL: Duration = Duration::from_millis(20);

/// In lockstep, while frames stream, the recorder sleeps this long between drains instead of
/// waking at each frame's notification: one wake-up takes a batch of frames (≈ 15 at 30k
/// frames/s), far fewer than the source may run ahead of the acknowledgement (`bus.buffer` / 2
/// − 2 frames). A source that does get that far ahead waits, as before: nothing is lost.
const PACE: Duration = Duration::from_micros(500);

/// Frames stream while the last message came at most this long ago; after that the recorder
/// waits for a notification again (a pipeline that paused costs it no wake-ups).
const STREAMING: Duration = Duration::from_millis(5);

/// Options of [`run_recorder`].
#[derive(Clone)]
pub struct RecorderOptions {
    /// Pipeline to record (`engram/<pipeline>/<topic>`). Required.
    pub pipeline: String,
    /// Output file (replaced if it exists). Required.
    pub output: PathBuf,
    /// Topics to record. Default: all of them.
    pub channels: Vec<Channel>,
    /// Bus options; must match the pipeline's. Default: [`BusOptions::default`].
    pub bus: BusOptions,
    /// iceoryx2 node name. Default: `recorder`.
    pub node_name: String,
    /// File options and metadata (its `channels` is replaced by [`RecorderOptions::channels`]).
    /// Default: [`SessionOptions::default`] (flush every 500 ms).
    pub session: SessionOptions,
    /// Messages wait this long after arrival and are written in (stamp, topic) order, so the
    /// file's order does not depend on how the wake-ups of the topics interleaved (episode
    /// `Start` first, then sensors, odometry, events, actions, motor, other episode messages).
    /// Zero writes in arrival order. Default: 20 ms.
    pub reorder_window: Duration,
    /// Stop after this much wall time. Default: none.
    pub max_duration: Option<Duration>,
    /// Stop when nothing arrived for this long (counted from the first message). Default: none.
    pub idle_timeout: Option<Duration>,
    /// Stop once this many episodes have ended (`episode` messages of kind `End`). Default: none.
    pub stop_after_episodes: Option<u32>,
    /// Stop when this flag is raised (besides SIGINT/SIGTERM through the bus's shutdown flag).
    /// Default: none.
    pub stop: Option<Arc<AtomicBool>>,
    /// Counts the samples taken from the bus as they come, for a progress display or a
    /// publisher that paces itself on the recorder. Default: none.
    pub received: Option<Arc<AtomicU64>>,
    /// Called once every subscription exists, before the first message is waited for: a launcher
    /// starts the publishers after it, so nothing is published before the recorder listens.
    /// Default: none.
    pub on_ready: Option<Arc<dyn Fn() + Send + Sync>>,
    /// The recorder subscribes before anything is published (a launcher's startup barrier waits
    /// for it): messages a publisher sent before the first one the recorder took were lost too.
    /// Default: false (a recorder attached to a running pipeline counts from what it first sees).
    pub from_start: bool,
    /// Take part in the lockstep frame protocol: acknowledge on `recorded` each frame (the seq of
    /// its `motor` command) once every message of it has been taken off the bus, so the source
    /// waits for the recorder ([`engram_bus::lockstep`]). Default: false (realtime: nobody waits,
    /// losses are counted instead).
    pub acknowledge: bool,
    /// Also write the robot's world as standard ROS 2 messages (`/scene/*`, `/tf`;
    /// [`engram_scene`]), drawn from the recorded messages and this geometry. Default: none.
    pub scene: Option<SceneGeometry>,
}

impl std::fmt::Debug for RecorderOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecorderOptions")
            .field("pipeline", &self.pipeline)
            .field("output", &self.output)
            .field("channels", &self.channels)
            .field("bus", &self.bus)
            .field("node_name", &self.node_name)
            .field("session", &self.session)
            .field("reorder_window", &self.reorder_window)
            .field("max_duration", &self.max_duration)
            .field("idle_timeout", &self.idle_timeout)
            .field("stop_after_episodes", &self.stop_after_episodes)
            .field("stop", &self.stop.is_some())
            .field("received", &self.received.is_some())
            .field("on_ready", &self.on_ready.is_some())
            .field("from_start", &self.from_start)
            .field("acknowledge", &self.acknowledge)
            .finish()
    }
}

impl RecorderOptions {
    /// Options recording every topic of `pipeline` into `output`, the rest at their defaults.
    pub fn new(pipeline: impl Into<String>, output: impl Into<PathBuf>) -> Self {
        Self {
            pipeline: pipeline.into(),
            output: output.into(),
            channels: Channel::ALL.to_vec(),
            bus: BusOptions::default(),
            node_name: "recorder".into(),
            session: SessionOptions::default(),
            reorder_window: Duration::from_millis(20),
            max_duration: None,
            idle_timeout: None,
            stop_after_episodes: None,
            stop: None,
            received: None,
            on_ready: None,
            from_start: false,
            acknowledge: false,
            scene: None,
        }
    }
}

/// Why the recorder stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// SIGINT/SIGTERM (the bus's shutdown flag).
    Shutdown,
    /// [`RecorderOptions::stop`] was raised.
    StopFlag,
    /// [`RecorderOptions::max_duration`] passed.
    MaxDuration,
    /// [`RecorderOptions::idle_timeout`] passed without a message.
    Idle,
    /// [`RecorderOptions::stop_after_episodes`] episodes ended.
    Episodes,
}

/// Per-topic counts of a recording.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct TopicStats {
    /// Samples taken from the bus.
    pub received: u64,
    /// Messages written to the file.
    pub written: u64,
    /// First `seq` seen.
    pub first_seq: Option<u64>,
    /// Last `seq` seen.
    pub last_seq: Option<u64>,
    /// Places where `seq` jumped forward by more than one (topics with one message per frame:
    /// sensors, odometry, events, motor).
    pub gaps: u64,
    /// Messages missing at those places: dropped before the recorder got them.
    pub missing: u64,
    /// Samples whose `seq` was not above the previous one (a source restarted, or a replay looped).
    pub seq_resets: u64,
    /// Messages the bus dropped before the recorder took them (its buffer was full): gaps in the
    /// publishers' message counters, exact on every topic. Always 0 in lockstep with
    /// [`RecorderOptions::acknowledge`].
    pub lost: u64,
    /// Samples that could not be encoded (and were not written); see the log for which.
    pub encode_errors: u64,
}

/// What [`run_recorder`] recorded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordSummary {
    /// The file written.
    pub path: PathBuf,
    /// Counts by topic name.
    pub topics: BTreeMap<String, TopicStats>,
    /// Scene messages written, by channel (`/scene/maze`, `/tf`, …).
    pub scene: BTreeMap<String, u64>,
    /// Chunks in the file.
    pub chunks: u64,
    /// Smallest and largest stamp recorded, ns.
    pub stamp_range: Option<(u64, u64)>,
    /// Wall time spent recording, s.
    pub wall_time_s: f64,
    /// Why recording stopped.
    pub stopped_by: StopReason,
}

impl RecordSummary {
    /// Messages written, all topics.
    pub fn total_messages(&self) -> u64 {
        self.topics.values().map(|t| t.written).sum()
    }
    /// Frames missing by their `seq` (gaps on the one-per-frame topics), all topics.
    pub fn missing(&self) -> u64 {
        self.topics.values().map(|t| t.missing).sum()
    }
    /// Messages the bus dropped before the recorder took them, all topics.
    pub fn lost(&self) -> u64 {
        self.topics.values().map(|t| t.lost).sum()
    }
    /// Messages that could not be encoded, all topics.
    pub fn encode_errors(&self) -> u64 {
        self.topics.values().map(|t| t.encode_errors).sum()
    }
}

/// Order rank of a message within its frame: a `Start` before its frame's sensors, then the
/// topics in pipeline order (sensors 1 … motor 5), then other `episode` messages (6), an `End`
/// last ([`RANK_END`], also counted for `stop_after_episodes`).
fn rank(ch: Channel, kind: Option<EpisodeKind>) -> u8 {
    match kind {
        Some(EpisodeKind::Start) => 0,
        Some(EpisodeKind::End) => RANK_END,
        _ => ch as u8 + 1,
    }
}

/// Order rank of an episode `End` (after everything else of its frame).
const RANK_END: u8 = Channel::ALL.len() as u8 + 1;

/// A message held for the reorder window.
struct Held {
    key: (u64, u8, u64),
    ch: Channel,
    bytes: Vec<u8>,
}

/// Holds messages for the reorder window and writes them in (stamp, rank, arrival) order.
///
/// Every message is written at most `window` after it arrived: when the oldest message still
/// held comes due, it and every held message ordered before it are written. Messages arrive
/// nearly in order, so the queue is a deque kept sorted by inserting from the back.
struct Reorder {
    window: Duration,
    /// Draws the scene from each message as it is written.
    scene: Option<Scene>,
    /// Held messages, sorted by key.
    queue: VecDeque<Held>,
    /// (arrival time, key) in arrival order; entries whose message was written are skipped.
    arrivals: VecDeque<(Instant, (u64, u8, u64))>,
    count: u64,
    pool: Vec<Vec<u8>>,
    pool_bytes: usize,
    /// When the latest drain of every port began. A message read in an earlier drain is
    /// written only after this one: a message another port took before it was published may
    /// have been still unread in that drain (its port was read first) but is read by now.
    pass_start: Option<Instant>,
}

impl Reorder {
    fn new(window: Duration, scene: Option<SceneGeometry>) -> Self {
        Reorder {
            window,
            scene: scene.map(Scene::new),
            queue: VecDeque::new(),
            arrivals: VecDeque::new(),
            count: 0,
            pool: Vec::new(),
            pool_bytes: 0,
            pass_start: None,
        }
    }

    /// A drain of every port begins at `now` (the arrival time of what it reads).
    fn begin_pass(&mut self, now: Instant) {
        self.pass_start = Some(now);
    }

    fn buffer(&mut self) -> Vec<u8> {
        let mut b = self.pool.pop().unwrap_or_default();
        self.pool_bytes -= b.capacity();
        b.clear();
        b
    }

    /// Keeps `b` for reuse (no allocation per message), up to 64 MiB of buffers.
    fn recycle(&mut self, b: Vec<u8>) {
        if self.pool.len() < 4096 && self.pool_bytes + b.capacity() <= 64 << 20 {
            self.pool_bytes += b.capacity();
            self.pool.push(b);
        }
    }

    fn push(&mut self, stamp: u64, rank: u8, ch: Channel, bytes: Vec<u8>, arrived: Instant) {
        self.count += 1;
        let key = (stamp, rank, self.count);
        let mut at = self.queue.len();
        while at > 0 && self.queue[at - 1].key > key {
            at -= 1;
        }
        self.queue.insert(at, Held { key, ch, bytes });
        self.arrivals.push_back((arrived, key));
    }

    /// Writes every message that is due (all of them when `all`).
    fn emit<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut SessionWriter<W>,
        stats: &mut BTreeMap<Channel, TopicStats>,
        all: bool,
    ) -> Result<(), RecorderError> {
        let now = Instant::now();
        let mut upto = None;
        while let Some(&(arrived, key)) = self.arrivals.front() {
            let read_in_latest_pass = self.pass_start.is_none_or(|p| arrived >= p);
            if !all && (now.duration_since(arrived) < self.window || read_in_latest_pass) {
                break;
            }
            self.arrivals.pop_front();
            upto = Some(upto.map_or(key, |u: (u64, u8, u64)| u.max(key)));
        }
        let Some(upto) = upto else { return Ok(()) };
        while self.queue.front().is_some_and(|p| p.key <= upto) {
            let p = self.queue.pop_front().expect("front exists");
            w.write_cdr(p.ch, p.key.0, &p.bytes)?;
            stats.entry(p.ch).or_default().written += 1;
            if let Some(scene) = self.scene.as_mut() {
                // The bytes were encoded from a message a moment ago; they decode.
                if let Ok(m) = Message::decode(p.ch, &p.bytes) {
                    for s in scene.observe(&m) {
                        w.write_scene(s)?;
                    }
                }
            }
            self.recycle(p.bytes);
        }
        // Arrival entries of messages written here ahead of their time stay until they come
        // due; they write nothing then.
        Ok(())
    }

    /// Time until the oldest held message is due.
    fn next_due(&self) -> Option<Duration> {
        self.arrivals
            .front()
            .map(|&(t, _)| (t + self.window).saturating_duration_since(Instant::now()))
    }
}

/// Records the topics of a running pipeline into one MCAP file until a stop condition (SIGINT,
/// SIGTERM, [`RecorderOptions::stop`], a deadline, idleness or an episode count), then finishes
/// the file and returns what it holds.
///
/// The recorder waits on all its subscriptions at once (an iceoryx2 WaitSet; no polling), writes
/// each sample as CDR, closes a chunk at least every `session.flush_interval`, and counts per
/// topic what it received, wrote and found missing (sequence gaps).
pub fn run_recorder(options: RecorderOptions) -> Result<RecordSummary, RecorderError> {
    if options.channels.is_empty() {
        return Err(RecorderError::InvalidOption {
            option: "channels",
            value: "[]".into(),
            expected: "at least one topic",
        });
    }
    shutdown::install_handler();
    let started = Instant::now();
    let bus = Bus::with_options(&options.pipeline, &options.node_name, options.bus.clone())?;
    let mut acks = if options.acknowledge {
        Some(engram_bus::RecorderAck::open(&bus)?)
    } else {
        None
    };
    let mut channels = options.channels.clone();
    channels.sort();
    channels.dedup();
    let ports = channels
        .iter()
        .map(|&ch| AnySubscriber::open(&bus, ch))
        .collect::<Result<Vec<_>, _>>()?;
    if options.from_start {
        for port in &ports {
            port.count_losses_from_start();
        }
    }

    // The source's sensor-guard counts (cumulative: the newest is the whole story).
    let faults = bus
        .topic::<engram_bus::guard::FaultTally>(engram_bus::topics::SENSOR_FAULTS)?
        .subscriber()?;
    let mut tally: Option<engram_bus::guard::FaultTally> = None;
    let take_tally = |tally: &mut Option<engram_bus::guard::FaultTally>| {
        while let Ok(Some(t)) = faults.try_recv() {
            *tally = Some(t);
        }
    };

    let mut session = options.session.clone();
    session.channels = channels.clone();
    if session.metadata.pipeline.is_empty() {
        session.metadata.pipeline = options.pipeline.clone();
    }
    let mut writer = SessionWriter::create(&options.output, session)?;

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| RecorderError::WaitSet(e.into()))?;
    let _guards = ports
        .iter()
        .map(|p| waitset.attach_notification(p.listener()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| RecorderError::WaitSet(e.into()))?;

    if let Some(ready) = &options.on_ready {
        ready();
    }

    let mut stats: BTreeMap<Channel, TopicStats> = channels
        .iter()
        .map(|&c| (c, TopicStats::default()))
        .collect();
    let mut reorder = Reorder::new(options.reorder_window, options.scene.clone());
    let mut last_message: Option<Instant> = None;
    let mut episodes_ended = 0u32;
    let mut stop_at: Option<(Instant, StopReason)> = None;

    let spin = options.bus.spin;
    let drain = |writer: &mut SessionWriter<_>,
                 reorder: &mut Reorder,
                 stats: &mut BTreeMap<Channel, TopicStats>,
                 episodes_ended: &mut u32|
     -> Result<bool, RecorderError> {
        let mut got = false;
        let now = Instant::now();
        reorder.begin_pass(now);
        for port in &ports {
            let ch = port.channel();
            loop {
                let mut buf = reorder.buffer();
                let Some(got_one) = port.try_recv_encoded(&mut buf)? else {
                    reorder.recycle(buf);
                    break;
                };
                let (seq, stamp) = (got_one.seq, got_one.stamp_ns);
                let rank = rank(ch, got_one.episode_kind);
                got = true;
                if let Some(counter) = &options.received {
                    counter.fetch_add(1, Ordering::Relaxed);
                }
                let st = stats.entry(ch).or_default();
                st.received += 1;
                match st.last_seq {
                    Some(last) if seq > last + 1 && ch.one_per_frame() => {
                        st.gaps += 1;
                        st.missing += seq - last - 1;
                    }
                    Some(last) if seq <= last => st.seq_resets += 1,
                    _ => {}
                }
                st.first_seq.get_or_insert(seq);
                st.last_seq = Some(seq);
                if rank == RANK_END {
                    *episodes_ended += 1;
                }
                match got_one.cdr {
                    Ok(()) => {
                        if options.reorder_window.is_zero() {
                            writer.write_cdr(ch, stamp, &buf)?;
                            st.written += 1;
                            reorder.recycle(buf);
                        } else {
                            reorder.push(stamp, rank, ch, buf, now);
                        }
                    }
                    Err(e) => {
                        st.encode_errors += 1;
                        tracing::warn!("recorder: {e}; message not recorded");
                        reorder.recycle(buf);
                    }
                }
            }
        }
        Ok(got)
    };

    // A drain that began after `motor` k was taken has taken every message of frame k (all were
    // published before `motor` k): acknowledge k then (lockstep, engram_bus::lockstep).
    let mut drain_and_ack = |writer: &mut SessionWriter<_>,
                             reorder: &mut Reorder,
                             stats: &mut BTreeMap<Channel, TopicStats>,
                             episodes_ended: &mut u32|
     -> Result<bool, RecorderError> {
        let whole = stats.get(&Channel::Motor).and_then(|s| s.last_seq);
        let got = drain(writer, reorder, stats, episodes_ended)?;
        if let (Some(acks), Some(seq)) = (acks.as_mut(), whole) {
            let taken = stats.values().map(|s| s.received).sum();
            acks.ack(seq, taken)?;
        }
        Ok(got)
    };

    let stopped_by = loop {
        let mut got = drain_and_ack(&mut writer, &mut reorder, &mut stats, &mut episodes_ended)?;
        if got && !spin.is_zero() {
            // Busy: look again for a few microseconds before paying for a wake-up.
            let until = Instant::now() + spin;
            while Instant::now() < until {
                if drain_and_ack(&mut writer, &mut reorder, &mut stats, &mut episodes_ended)? {
                    break;
                }
                std::hint::spin_loop();
            }
        }
        let mut idle = !got;
        // While frames stream in lockstep the recorder only naps (`PACE`) and never waits on
        // its listeners, so it leaves their wake-ups pending: consuming them was a system call
        // per port and nap, and a third of the recorder's CPU at 25k frames/s. A pending
        // wake-up costs a publisher nothing (iceoryx2 sends one only to a listener that took
        // the last), and the WaitSet finds it at once should the recorder block on a stale one.
        let streaming =
            options.acknowledge && last_message.is_some_and(|t| t.elapsed() < STREAMING);
        if idle && !streaming {
            // Going to sleep: consume the wake-ups only now. While the recorder is busy, a
            // publisher's notification stays pending and further ones cost it no system call.
            // Samples that came between the last look and the drain are picked up here.
            for port in &ports {
                port.listener()
                    .try_wait(|_| {})
                    .map_err(|e| RecorderError::WaitSet(e.into()))?;
            }
            if drain_and_ack(&mut writer, &mut reorder, &mut stats, &mut episodes_ended)? {
                got = true;
                idle = false;
            }
        }
        let now = Instant::now();
        if got {
            last_message = Some(now);
        }
        reorder.emit(&mut writer, &mut stats, false)?;
        writer.tick()?;
        take_tally(&mut tally);

        if stop_at.is_none() {
            let reason = if shutdown::requested() {
                Some(StopReason::Shutdown)
            } else if options
                .stop
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
            {
                Some(StopReason::StopFlag)
            } else if options.max_duration.is_some_and(|d| started.elapsed() >= d) {
                Some(StopReason::MaxDuration)
            } else if options
                .idle_timeout
                .zip(last_message)
                .is_some_and(|(d, t)| t.elapsed() >= d)
            {
                Some(StopReason::Idle)
            } else if options
                .stop_after_episodes
                .is_some_and(|n| episodes_ended >= n)
            {
                Some(StopReason::Episodes)
            } else {
                None
            };
            if let Some(reason) = reason {
                // After the last episode ends, messages of its last frame may still be on their
                // way: keep listening a little. Everything else stops at once.
                let linger = if reason == StopReason::Episodes {
                    Duration::from_millis(100)
                } else {
                    Duration::ZERO
                };
                stop_at = Some((now + linger, reason));
            }
        }
        if let Some((at, reason)) = stop_at {
            if now >= at {
                break reason;
            }
        }

        let mut timeout = POLL;
        for d in [writer.until_flush(), reorder.next_due()]
            .into_iter()
            .flatten()
        {
            timeout = timeout.min(d);
        }
        if let Some((at, _)) = stop_at {
            timeout = timeout.min(at.saturating_duration_since(now));
        }
        if !idle {
            continue;
        }
        if streaming {
            std::thread::sleep(PACE.min(timeout));
            continue;
        }
        // Wake-ups are drained above; the callback has nothing to do.
        waitset
            .wait_and_process_once_with_timeout(
                |_| CallbackProgression::Continue,
                timeout.max(Duration::from_micros(100)),
            )
            .map_err(|e| RecorderError::WaitSet(e.into()))?;
    };

    reorder.emit(&mut writer, &mut stats, true)?;
    if let Some(scene) = reorder.scene.as_mut() {
        for s in scene.finish() {
            writer.write_scene(s)?;
        }
    }
    for port in &ports {
        stats.entry(port.channel()).or_default().lost = port.lost();
    }
    let mut recording = BTreeMap::new();
    take_tally(&mut tally);
    if let Some(t) = &tally {
        recording.extend(t.to_entries());
    }
    recording.insert("stopped_by".to_string(), format!("{stopped_by:?}"));
    recording.insert(
        "lost".to_string(),
        stats.values().map(|s| s.lost).sum::<u64>().to_string(),
    );
    recording.insert(
        "lockstep_acknowledged".to_string(),
        options.acknowledge.to_string(),
    );
    for (ch, st) in &stats {
        let name = ch.name();
        recording.insert(format!("{name}.lost"), st.lost.to_string());
        recording.insert(format!("{name}.received"), st.received.to_string());
        recording.insert(format!("{name}.written"), st.written.to_string());
        recording.insert(format!("{name}.missing"), st.missing.to_string());
        recording.insert(format!("{name}.gaps"), st.gaps.to_string());
        recording.insert(
            format!("{name}.encode_errors"),
            st.encode_errors.to_string(),
        );
    }
    let summary = writer.finish(Some(recording))?;
    let out = RecordSummary {
        path: options.output.clone(),
        topics: stats
            .into_iter()
            .map(|(ch, st)| (ch.name().to_string(), st))
            .collect(),
        scene: summary
            .scene
            .iter()
            .map(|(t, n)| (t.topic().to_string(), *n))
            .collect(),
        chunks: summary.chunks,
        stamp_range: summary.stamp_range,
        wall_time_s: started.elapsed().as_secs_f64(),
        stopped_by,
    };
    for (name, st) in &out.topics {
        if st.lost > 0 {
            tracing::warn!(
                "recorder: topic {name}: {} messages lost on the bus (buffer full)",
                st.lost
            );
        }
        if st.missing > 0 {
            tracing::warn!(
                "recorder: topic {name}: {} messages missing in {} gaps (seq {}..{})",
                st.missing,
                st.gaps,
                st.first_seq.unwrap_or(0),
                st.last_seq.unwrap_or(0)
            );
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn the_reorder_window_writes_in_stamp_and_rank_order_and_only_when_due() {
        let mut w = SessionWriter::new(
            Cursor::new(Vec::new()),
            "<memory>".into(),
            SessionOptions::default(),
        )
        .unwrap();
        let mut stats = BTreeMap::new();
        let mut r = Reorder::new(Duration::from_millis(30), None);
        let t = Instant::now();
        // Arrival order: motor 1, sensors 2, sensors 1, events 1 (all within the window).
        for (stamp, rank, ch) in [
            (1, 5, Channel::Motor),
            (2, 1, Channel::Sensors),
            (1, 1, Channel::Sensors),
            (1, 3, Channel::Events),
        ] {
            r.push(stamp, rank, ch, vec![stamp as u8, rank], t);
        }
        r.begin_pass(t);
        r.emit(&mut w, &mut stats, false).unwrap();
        assert_eq!(w.total_messages(), 0, "nothing is due yet");
        assert!(r.next_due().unwrap() <= Duration::from_millis(30));
        std::thread::sleep(Duration::from_millis(35));
        r.emit(&mut w, &mut stats, false).unwrap();
        assert_eq!(
            w.total_messages(),
            0,
            "due, but read in the latest drain: a port read before may still hold older ones"
        );
        r.begin_pass(Instant::now());
        r.emit(&mut w, &mut stats, false).unwrap();
        assert_eq!(w.total_messages(), 4);
        let bytes = w.into_inner().unwrap().into_inner();
        let order: Vec<(String, Vec<u8>)> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.topic.clone(), m.data.to_vec())
            })
            .collect();
        let want = [
            ("/sensors", vec![1, 1]),
            ("/events", vec![1, 3]),
            ("/motor", vec![1, 5]),
            ("/sensors", vec![2, 1]),
        ];
        for (got, (topic, data)) in order.iter().zip(want) {
            assert_eq!((got.0.as_str(), &got.1), (topic, &data));
        }
        assert_eq!(stats[&Channel::Sensors].written, 2);
    }
}
