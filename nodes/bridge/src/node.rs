//! The bridge node: one half's end of a pipeline split over two hosts.
//!
//! ## Startup (the frame protocol's barrier, across the link)
//!
//! 1. Zenoh session; a liveliness subscriber for the peer's token; one Zenoh subscriber per
//!    topic bridged in (samples queue until step 5).
//! 2. Local publishers for the topics bridged in; the bridge waits until this half's nodes
//!    subscribe to them ([`BridgeOptions::wait_for`], as a source waits for its subscribers).
//! 3. Zenoh publishers for the topics bridged out, and local subscribers for those of them that
//!    answer what comes in (`events`, `actions`, `motor`: an answer may follow the peer's first
//!    sample at once).
//! 4. The bridge declares its own token `engram/<network>/bridge/<side>` and waits for the
//!    peer's. A token is declared only after its half's subscribers are, on the same session,
//!    so seeing the peer's token means the peer listens: forwarding starts. Only now does the
//!    bridge subscribe locally to what a source publishes by itself (`sensors`, `odometry`,
//!    `episode`, [`registry::from_source`]): the local source's startup barrier counts the
//!    bridge among its subscribers, so its first frame waits for the peer — in realtime too,
//!    where frames published before the peer is there would go nowhere.
//! 5. Out: the bridge waits on all its local subscribers at once (an iceoryx2 WaitSet), takes
//!    every sample until a pass finds none, sorts them in lockstep order (seq, rank in frame),
//!    and puts them in that order on one session (Zenoh batching, or express with
//!    [`BridgeConfig::express`]), so they arrive in the order they were published.
//!    In: samples are checked ([`crate::envelope::accept`]) and republished locally in arrival
//!    order by one thread; refused ones are counted and dropped with a warning. Both waits
//!    yield before they block for the bus's `yield_for` (lockstep's `bus.yield_us`, 500 µs),
//!    as a node's receive does ([`engram_bus::YieldPhase`]): a frame's next sample is then
//!    seen without a wake-up.
//!
//! In lockstep the far nodes then wait for the republished messages exactly as they wait for a
//! local publisher. When this half records, the bridge plays the source's part towards the
//! local recorder (`engram_bus::lockstep`): before it republishes anything after `motor` k it
//! waits until the recorder acknowledged k − W, so the recorder never falls a buffer behind.
//!
//! ## The end
//!
//! A bridge whose half counted its episodes' ends ([`BridgeOptions::episodes`]) puts
//! `engram/<network>/bridge/<side>/done` after the last sample it sent, lingers 200 ms and
//! stops. A half without the source ([`BridgeOptions::follows_peer`]) also ends on the peer's
//! `done`: one that joined late or rejoined does not know how many episodes remain, the source's
//! half does.
//!
//! ## A lost peer
//!
//! Each bridge puts a heartbeat on `engram/<network>/bridge/<side>/heartbeat` four times per
//! lease ([`BridgeConfig::lease_ms`], 2000 ms by default; Zenoh's link lease is set to the same).
//! The peer counts as lost when nothing (heartbeat or sample) came from it for a lease — a link
//! cut silently (cable out, veth down): reported after 2.1–2.8 s with the default lease — or at
//! once when its liveliness token goes away (its process died and its socket closed, or it
//! stopped): reported within 0.2 s. The bridge then fails with [`BridgeError::PeerLost`]
//! (`engram node bridge` exits 5), unless the pipeline's episodes are done (then the peer's
//! leaving is the normal end). `engram run` stops the half's other nodes (SIGTERM; a recorder
//! closes its file) and removes its shared memory; with [`BridgeConfig::rejoin_ms`] 0 it exits 1.
//!
//! ## Rejoining
//!
//! With `rejoin_ms` > 0 (the split configs ship 60000), `engram run` then starts the half's
//! nodes again at once; their bridge waits up to `rejoin_ms` for the peer (its join timeout),
//! the source's barrier waits for the bridge (step 4), and when the peer is back — a restarted
//! half, or the same one after its link came back — the pipeline forms again; a peer that does
//! not come back within `rejoin_ms` ends the run with exit 1 ([`BridgeError::PeerMissing`]).
//! The source's half goes on where it stopped: the episode the loss cut short is printed as
//! aborted and keeps its number, the simulator resumes with the next number and frame seq
//! (`engram_sim::SourceStage::resume`) and runs the episodes still missing, so `episodes = N`
//! means N ended episodes over all rejoins; the other half follows until the source's half
//! says `done`. When the source's half itself died, the other half keeps the count and hands it
//! over ([`crate::handover`]): a new run of the source's half asks for it once joined, before
//! its source starts, and runs the episodes still missing, numbered on. A recorder started again, or a
//! rejoining half's recorder given an existing file, writes the next free name (`s.mcap`, then
//! `s.1.mcap`, …; the run says which). The nodes of the half are new processes: ARAVQ's model vectors and
//! an online learner's state start afresh. Measured (`cargo test --test bridge -- a_killed
//! a_link_down --nocapture`, two namespaces, default lease): after a `kill -9` of the learner's
//! whole half the robot's half reports it after 0.12–0.22 s and runs its nodes again, waiting,
//! 0.25–0.56 s after the kill; a learner restarted then joins 0.9–1.2 s after its `engram run`
//! starts. After a veth down both halves report it after 2.1–2.8 s; after the link is up
//! again they join within 0.4–1.1 s (Zenoh retries the connection every 1 s, doubling up to
//! 4 s, so a longer outage can take up to ≈ 4 s more). BENCHMARKS.md has the table.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use engram_bus::{shutdown, Bus, BusError, ClockMode, NodeReport, RecorderGate, YieldPhase};
use iceoryx2::prelude::{CallbackProgression, SignalHandlingMode, WaitSetBuilder};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, SampleKind};
use zenoh::Wait;

use crate::envelope::{self, Attachment};
use crate::handover::{self, Progress};
use crate::registry::{self, Channel, Message};
use crate::{BridgeConfig, BridgeError};
use engram_bus::{AnyPublisher, AnySubscriber};

/// How the bridge fits into its half of the pipeline.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// The pipeline's clock.
    pub clock: ClockMode,
    /// Episodes of the run (`None`: until stopped); the bridge stops after the last one ends.
    /// After a [`BridgeOptions::handover`] the peer's ended episodes count among them.
    pub episodes: Option<u32>,
    /// Longest wait for a local peer (subscribers at start, the recorder's acknowledgements).
    pub peer_timeout: Duration,
    /// Subscribers each topic bridged in must have on the local bus before the bridge says it
    /// is ready: the nodes of this half that read it.
    pub wait_for: Vec<(String, usize)>,
    /// This half records in lockstep: the bridge paces what it republishes by the recorder's
    /// acknowledgements, as a local source would.
    pub recorder: bool,
    /// Most `f32` values of a `sensors` or `events` sample.
    pub max_values: usize,
    /// This half has no source: its run also ends when the peer's half says its episodes are
    /// done (a half that joined late, or after a rejoin, does not know how many remain).
    pub follows_peer: bool,
    /// What this half hands a fresh peer: its episodes' [`Progress`] (after a rejoin), or
    /// `None` (a fresh half knows nothing). Answered on `…/bridge/<side>/progress`.
    pub offer: Option<Progress>,
    /// Once joined, ask the peer for its progress and write the answer here before subscribing
    /// to the local source's topics ([`crate::handover`]); `engram run` starts the source after.
    pub handover: Option<std::path::PathBuf>,
}

/// Warnings per kind of refusal: the first few, then one per this many.
const WARN_EVERY: u64 = 1000;
/// How often the loops look at the stop conditions while idle.
const POLL: Duration = Duration::from_millis(50);
/// After the last episode's end, how long the bridge still forwards (the last frame's
/// messages may still be on their way).
const LINGER: Duration = Duration::from_millis(200);
/// Longest the bridge waits after the linger for what it received to be republished (the
/// receiving thread may wait for the recorder's acknowledgements).
const DRAIN_MAX: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Peer {
    Absent,
    Present,
    Lost,
}

/// State shared by the Zenoh callbacks and the two loops.
struct Shared {
    peer: Mutex<Peer>,
    peer_changed: Condvar,
    stop: AtomicBool,
    /// The peer said its episodes are done (`…/bridge/<peer>/done`).
    peer_done: AtomicBool,
    episodes_ended: AtomicU32,
    sent: AtomicU64,
    received: AtomicU64,
    /// Samples the receiving thread published on the local bus.
    republished: AtomicU64,
    refused: Mutex<BTreeMap<&'static str, u64>>,
    /// When the peer was last heard from: a heartbeat or any sample.
    last_heard: Mutex<Instant>,
}

impl Shared {
    fn peer(&self) -> Peer {
        *self.peer.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn heard(&self) {
        *self.last_heard.lock().unwrap_or_else(|e| e.into_inner()) = Instant::now();
    }

    fn silent_for(&self) -> Duration {
        self.last_heard
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .elapsed()
    }

    fn refuse(&self, key: &str, refusal: &envelope::Refusal) {
        let mut counts = self.refused.lock().unwrap_or_else(|e| e.into_inner());
        let n = counts.entry(refusal.kind()).or_default();
        *n += 1;
        if *n <= 3 || *n % WARN_EVERY == 0 {
            tracing::warn!(
                "bridge: dropped a sample on {key}: {refusal} ({} {} so far)",
                n,
                refusal.kind()
            );
            eprintln!(
                "engram bridge: dropped a sample on {key}: {refusal} ({n} {} so far)",
                refusal.kind()
            );
        }
    }
}

fn channels(names: &[String]) -> Result<Vec<Channel>, BridgeError> {
    names
        .iter()
        .map(|n| {
            registry::channel(n).ok_or_else(|| BridgeError::Config {
                key: "topics",
                message: format!("unknown topic `{n}`"),
            })
        })
        .collect()
}

/// Runs the bridge of `config` for the pipeline of `bus` until the episodes are done, shutdown,
/// or the peer is lost. The report counts what it republished locally (per topic, with the
/// digests a local publisher of the same messages would have) and what it refused.
pub fn run(
    bus: &Bus,
    config: &BridgeConfig,
    options: &BridgeOptions,
) -> Result<NodeReport, BridgeError> {
    config.validate()?;
    shutdown::install_handler();
    let network = config.network_name(bus.pipeline()).to_string();
    let outs = channels(&config.topics_out)?;
    let ins = channels(&config.topics_in)?;
    let join_timeout = if config.join_timeout_ms == 0 {
        options.peer_timeout
    } else {
        Duration::from_millis(config.join_timeout_ms)
    };

    let session = zenoh::open(config.zenoh_config()?)
        .wait()
        .map_err(|e| BridgeError::zenoh("opening the session", e))?;
    let shared = Arc::new(Shared {
        peer: Mutex::new(Peer::Absent),
        peer_changed: Condvar::new(),
        stop: AtomicBool::new(false),
        peer_done: AtomicBool::new(false),
        episodes_ended: AtomicU32::new(0),
        sent: AtomicU64::new(0),
        received: AtomicU64::new(0),
        republished: AtomicU64::new(0),
        refused: Mutex::new(BTreeMap::new()),
        last_heard: Mutex::new(Instant::now()),
    });
    let result = run_session(Half {
        session: &session,
        bus,
        config,
        options,
        network: &network,
        outs: &outs,
        ins: &ins,
        join_timeout,
        shared: &shared,
    });
    shared.stop.store(true, Ordering::SeqCst);
    // A clean close says goodbye to the peer at once; over a dead link it can hang on the
    // link's teardown, so the half waits for it only briefly before it reports and exits.
    let (closed_tx, closed_rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = session.close().wait();
        let _ = closed_tx.send(());
    });
    let _ = closed_rx.recv_timeout(CLOSE_WAIT);
    result
}

/// Asks the peer (`peer_key`, joined) for its [`Progress`]: a few tries, since its queryable
/// may reach this session just after its token. No answer at all is `None`, said once.
fn fetch_progress(
    session: &zenoh::Session,
    peer_key: &str,
) -> Result<Option<Progress>, BridgeError> {
    let key = format!("{peer_key}/progress");
    for _ in 0..10 {
        let replies = session
            .get(&key)
            .timeout(Duration::from_millis(300))
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("asking {key}"), e))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
                return Progress::parse(&text).map_err(|reason| BridgeError::Handover {
                    path: key.clone(),
                    reason,
                });
            }
        }
    }
    eprintln!("engram bridge: the peer answered no progress query on {key}; starting afresh");
    Ok(None)
}

/// Longest wait for Zenoh's session close at exit.
const CLOSE_WAIT: Duration = Duration::from_millis(500);

/// Subscribes to the peer's `signal` (`<peer token>/<signal>`: `heartbeat`, `done`), calling
/// `then` on each sample; a signal's content does not matter.
fn on_peer_signal(
    session: &zenoh::Session,
    peer_key: &str,
    signal: &str,
    then: impl Fn() + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, BridgeError> {
    let key = format!("{peer_key}/{signal}");
    session
        .declare_subscriber(&key)
        .callback(move |_| then())
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("subscribing to {key}"), e))
}

/// What the steps of a running half share: its Zenoh session and bus, its config and options,
/// and what [`run`] derived from them.
#[derive(Clone, Copy)]
struct Half<'a> {
    session: &'a zenoh::Session,
    bus: &'a Bus,
    config: &'a BridgeConfig,
    options: &'a BridgeOptions,
    /// The Zenoh network name.
    network: &'a str,
    /// Topics sent to the peer.
    outs: &'a [Channel],
    /// Topics received from the peer.
    ins: &'a [Channel],
    /// Longest wait for the peer to join.
    join_timeout: Duration,
    shared: &'a Arc<Shared>,
}

fn run_session(half: Half<'_>) -> Result<NodeReport, BridgeError> {
    let Half {
        session,
        bus,
        config,
        options,
        network,
        ins,
        join_timeout,
        shared,
        ..
    } = half;
    // 1. The peer's token, then the subscribers of what comes in (queued until step 5).
    let peer_key = envelope::liveliness_key(network, &config.peer);
    let watcher = Arc::clone(shared);
    let _peer_watch = session
        .liveliness()
        .declare_subscriber(&peer_key)
        .history(true)
        .callback(move |sample| {
            let mut p = watcher.peer.lock().unwrap_or_else(|e| e.into_inner());
            *p = match (sample.kind(), *p) {
                (SampleKind::Put, Peer::Absent) => Peer::Present,
                (SampleKind::Delete, Peer::Present) => Peer::Lost,
                (_, p) => p,
            };
            watcher.peer_changed.notify_all();
        })
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("watching {peer_key}"), e))?;

    // The peer's heartbeat: a link that goes silent (cable out, veth down) is noticed after
    // the lease, whatever Zenoh's own link teardown takes.
    let hearer = Arc::clone(shared);
    let _peer_beat = on_peer_signal(session, &peer_key, "heartbeat", move || hearer.heard())?;
    // The peer's end: put after its last sample on the same session, so it arrives after them.
    let finisher = Arc::clone(shared);
    let _peer_done = on_peer_signal(session, &peer_key, "done", move || {
        finisher.peer_done.store(true, Ordering::SeqCst)
    })?;
    // What this half hands a fresh peer: declared before the token, so a peer that sees the
    // token can ask.
    let offer = options
        .offer
        .map_or_else(|| "none".to_string(), |p| p.encode());
    let progress_key = format!(
        "{}/progress",
        envelope::liveliness_key(network, &config.side)
    );
    let _progress = session
        .declare_queryable(&progress_key)
        .callback(move |query| {
            let _ = query.reply(query.key_expr().clone(), offer.clone()).wait();
        })
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("declaring {progress_key}"), e))?;
    let own_beat = format!(
        "{}/heartbeat",
        envelope::liveliness_key(network, &config.side)
    );
    let _beat = {
        let session = session.clone();
        let shared = Arc::clone(shared);
        let every = Duration::from_millis(config.lease_ms / 4);
        std::thread::Builder::new()
            .name("bridge-heartbeat".into())
            .spawn(move || {
                while !shared.stop.load(Ordering::SeqCst) {
                    // Never blocks: a heartbeat that cannot go out now is not worth queueing.
                    let _ = session
                        .put(&own_beat, Vec::<u8>::new())
                        .congestion_control(CongestionControl::Drop)
                        .wait();
                    let until = Instant::now() + every;
                    while Instant::now() < until && !shared.stop.load(Ordering::SeqCst) {
                        std::thread::sleep(Duration::from_millis(10).min(every));
                    }
                }
            })
            .map_err(|_| BridgeError::Thread("heartbeat"))?
    };

    let (tx, rx) = mpsc::channel::<Message>();
    let mut _subscribers = Vec::new();
    for &ch in ins {
        let key = envelope::key_expr(network, ch.name());
        let tx = tx.clone();
        let counts = Arc::clone(shared);
        let k = key.clone();
        let sub = session
            .declare_subscriber(&key)
            .callback(move |sample| {
                counts.heard();
                let attachment = sample.attachment().map(|a| a.to_bytes());
                let payload = sample.payload().to_bytes();
                match envelope::accept(ch, attachment.as_deref(), &payload) {
                    Ok(msg) => {
                        counts.received.fetch_add(1, Ordering::Relaxed);
                        // The receiving loop is gone only when the bridge is stopping.
                        let _ = tx.send(msg);
                    }
                    Err(refusal) => counts.refuse(&k, &refusal),
                }
            })
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("subscribing to {key}"), e))?;
        _subscribers.push(sub);
    }
    drop(tx);

    // 2. The receiving half: its own bus handle in its own thread (iceoryx2 ports stay in the
    // thread that made them).
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), BridgeError>>();
    let receiver = {
        let shared = Arc::clone(shared);
        let options = options.clone();
        let pipeline = bus.pipeline().to_string();
        let bus_options = bus.options().clone();
        let ins = ins.to_vec();
        std::thread::Builder::new()
            .name("bridge-in".into())
            .spawn(move || {
                receive(
                    &pipeline,
                    bus_options,
                    &ins,
                    &options,
                    join_timeout,
                    rx,
                    &shared,
                    ready_tx,
                )
            })
            .map_err(|_| BridgeError::Thread("receiving"))?
    };
    let ready = ready_rx
        .recv()
        .unwrap_or(Err(BridgeError::Thread("receiving")));
    if let Err(e) = ready {
        shared.stop.store(true, Ordering::SeqCst);
        let _ = receiver.join();
        return Err(e);
    }

    // 3. The sending half's ports.
    let result = send_loop(half);
    shared.stop.store(true, Ordering::SeqCst);
    let received = receiver
        .join()
        .map_err(|_| BridgeError::Thread("receiving"))?;
    let (sent_lost, peer_lost) = result?;
    let mut report = received?;
    report.note("side", &config.side);
    report.note("peer", &config.peer);
    report.note("network_name", network);
    report.note("sent", shared.sent.load(Ordering::Relaxed));
    report.note("received", shared.received.load(Ordering::Relaxed));
    report.note("local_lost", sent_lost);
    let refused = shared
        .refused
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone();
    for (kind, n) in &refused {
        report.note(&format!("refused_{kind}"), n);
    }
    report.rejected = refused.values().sum();
    if peer_lost {
        report.note("peer_left_after_the_end", true);
    }
    Ok(report)
}

/// Outcome of the sending loop: (samples lost on the local bus, the peer left after the end).
type Sent = (u64, bool);

fn send_loop(half: Half<'_>) -> Result<Sent, BridgeError> {
    let Half {
        session,
        bus,
        config,
        options,
        network,
        outs,
        join_timeout,
        shared,
        ..
    } = half;
    // What this half's nodes publish in answer to what comes in is taken from the start (an
    // answer may follow the peer's first sample at once); what a local source publishes by
    // itself only once the peer is there (below), so the source waits for the peer.
    let mut locals = outs
        .iter()
        .filter(|&&ch| !registry::from_source(ch))
        .map(|&ch| AnySubscriber::open(bus, ch))
        .collect::<Result<Vec<_>, _>>()?;
    let mut publishers = BTreeMap::new();
    for &ch in outs {
        let key = envelope::key_expr(network, ch.name());
        let p = session
            .declare_publisher(key.clone())
            // Lossless like the local bus: a slow link slows the run, it drops nothing.
            .congestion_control(CongestionControl::Block)
            .express(config.express)
            .allowed_destination(Locality::Remote)
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("declaring a publisher on {key}"), e))?;
        publishers.insert(ch, (p, Attachment::of(ch).encode()));
    }

    // 4. Our token, then the peer's.
    let own_key = envelope::liveliness_key(network, &config.side);
    let _token = session
        .liveliness()
        .declare_token(&own_key)
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("declaring {own_key}"), e))?;
    let started = Instant::now();
    {
        let mut p = shared.peer.lock().unwrap_or_else(|e| e.into_inner());
        while *p == Peer::Absent {
            if shutdown::requested() || shared.stop.load(Ordering::SeqCst) {
                return Ok((0, false));
            }
            if started.elapsed() >= join_timeout {
                return Err(BridgeError::PeerMissing {
                    peer: config.peer.clone(),
                    key: envelope::liveliness_key(network, &config.peer),
                    waited_ms: started.elapsed().as_millis() as u64,
                });
            }
            p = shared
                .peer_changed
                .wait_timeout(p, POLL)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
    shared.heard();
    // The peer declared its subscribers before its token; make sure they reached us.
    for (ch, (p, _)) in &publishers {
        while !p
            .matching_status()
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("matching status of {ch}"), e))?
            .matching()
        {
            if started.elapsed() >= join_timeout || shutdown::requested() {
                return Err(BridgeError::PeerMissing {
                    peer: config.peer.clone(),
                    key: envelope::key_expr(network, ch.name()),
                    waited_ms: started.elapsed().as_millis() as u64,
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    if let Some(path) = &options.handover {
        // Before the source's topics: the source is started once this file is there.
        let peer_key = envelope::liveliness_key(network, &config.peer);
        let got = fetch_progress(session, &peer_key)?;
        handover::write_file(path, got).map_err(|e| BridgeError::Handover {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        if let Some(p) = got {
            // The run's episodes count from the peer's: this half runs only the missing ones.
            shared
                .episodes_ended
                .fetch_add(p.completed, Ordering::SeqCst);
            eprintln!(
                "engram bridge: the peer `{}` handed over its progress: {} episodes ended, the \
                 next is episode {} at frame {}",
                config.peer, p.completed, p.next_episode, p.next_seq
            );
        }
    }
    for &ch in outs.iter().filter(|&&ch| registry::from_source(ch)) {
        locals.push(AnySubscriber::open(bus, ch)?);
    }
    eprintln!(
        "engram bridge: {} joined {} as `{}` (peer `{}`); out: {}; in: {}",
        bus.pipeline(),
        envelope::key_expr(network, "*"),
        config.side,
        config.peer,
        config.topics_out.join(", "),
        config.topics_in.join(", ")
    );

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<engram_bus::Ipc>()
        .map_err(|e| BridgeError::Bus(waitset_err(e)))?;
    let _guards = locals
        .iter()
        .map(|l| waitset.attach_notification(l.listener()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| BridgeError::Bus(waitset_err(e)))?;

    let mut batch: Vec<Message> = Vec::new();
    let mut buf = Vec::new();
    let mut done_at: Option<Instant> = None;
    let yielding = YieldPhase::default();
    let yield_for = bus.options().yield_for;
    loop {
        // Take until a pass finds nothing: then every message published before any taken one
        // is taken too, and sorting restores the order they were published in.
        while take_pass(&locals, &mut batch)? {}
        let took = !batch.is_empty();
        batch.sort_by_key(registry::order_key);
        for msg in batch.drain(..) {
            let ch = msg.topic();
            if let Err(e) = registry::encode(&msg, &mut buf) {
                tracing::warn!("bridge: {e}; not sent");
                continue;
            }
            let (p, att) = &publishers[&ch];
            p.put(buf.clone())
                .attachment(att.clone())
                .wait()
                .map_err(|e| BridgeError::zenoh(format!("sending on {}", p.key_expr()), e))?;
            shared.sent.fetch_add(1, Ordering::Relaxed);
            if registry::is_episode_end(&msg) {
                shared.episodes_ended.fetch_add(1, Ordering::SeqCst);
            }
        }

        let counted = options
            .episodes
            .is_some_and(|n| shared.episodes_ended.load(Ordering::SeqCst) >= n);
        let finished = counted || (options.follows_peer && shared.peer_done.load(Ordering::SeqCst));
        if finished && done_at.is_none() {
            done_at = Some(Instant::now());
            if counted {
                // After every sample this half sent: the peer ends when it has them all.
                let key = format!("{}/done", envelope::liveliness_key(network, &config.side));
                session
                    .put(&key, Vec::<u8>::new())
                    .congestion_control(CongestionControl::Block)
                    .wait()
                    .map_err(|e| BridgeError::zenoh(format!("sending on {key}"), e))?;
            }
        }
        // The end: after the linger, once everything received is on the local bus too (a
        // half that ends on the peer's `done` may still hold the last frame's samples).
        let drained =
            shared.republished.load(Ordering::SeqCst) >= shared.received.load(Ordering::SeqCst);
        if done_at.is_some_and(|t| {
            t.elapsed() >= LINGER && (drained || t.elapsed() >= LINGER + DRAIN_MAX)
        }) || shutdown::requested()
        {
            break;
        }
        let silent = shared.silent_for();
        let lost = shared.peer() == Peer::Lost || silent > Duration::from_millis(config.lease_ms);
        if lost && finished {
            // The peer left after the end: nothing more comes; stop once what came is
            // republished (or the drain's time is up, above).
            if drained {
                break;
            }
        } else if lost {
            let how = if shared.peer() == Peer::Lost {
                "its liveliness token is gone: its session closed".to_string()
            } else {
                format!(
                    "nothing heard for {} ms, over the {} ms lease",
                    silent.as_millis(),
                    config.lease_ms
                )
            };
            return Err(BridgeError::PeerLost {
                peer: config.peer.clone(),
                how,
                forwarded: shared.sent.load(Ordering::Relaxed),
                received: shared.received.load(Ordering::Relaxed),
            });
        }
        if shared.stop.load(Ordering::SeqCst) {
            // The receiving thread stopped (an error it reports itself).
            break;
        }
        if took {
            // More may have come while this batch went out: look again before waiting.
            continue;
        }
        if locals.is_empty() {
            // A half that only receives (a remote recorder): nothing to wait on but the clock.
            std::thread::sleep(POLL);
            continue;
        }
        // The wait: in lockstep first yield (`bus.yield_us`) as the nodes' receives do — the
        // next sample usually comes within a frame, seen without a wake-up — then block.
        if yielding
            .run(yield_for, || {
                take_pass(&locals, &mut batch).map(|t| t.then_some(()))
            })?
            .is_some()
        {
            continue;
        }
        // Wake-ups first, then the samples: one sent after this look leaves its wake-up pending.
        for l in &locals {
            l.listener()
                .try_wait(|_| {})
                .map_err(|e| BridgeError::Bus(waitset_err(e)))?;
        }
        if !take_pass(&locals, &mut batch)? {
            waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, POLL)
                .map_err(|e| BridgeError::Bus(waitset_err(e)))?;
        }
    }
    let lost = locals.iter().map(|l| l.lost()).sum();
    Ok((lost, shared.peer() == Peer::Lost))
}

/// Takes every sample waiting on `locals` into `batch`; whether there was any.
fn take_pass(locals: &[AnySubscriber], batch: &mut Vec<Message>) -> Result<bool, BusError> {
    let before = batch.len();
    for l in locals {
        while let Some(m) = l.try_recv()? {
            batch.push(m);
        }
    }
    Ok(batch.len() > before)
}

fn waitset_err(e: impl std::error::Error + Send + Sync + 'static) -> BusError {
    BusError::Receive {
        topic: "bridge waitset".into(),
        source: Box::new(e),
    }
}

/// The receiving loop: republishes what the peer sent on the local bus, in arrival order.
#[allow(clippy::too_many_arguments)]
fn receive(
    pipeline: &str,
    bus_options: engram_bus::BusOptions,
    ins: &[Channel],
    options: &BridgeOptions,
    join_timeout: Duration,
    rx: mpsc::Receiver<Message>,
    shared: &Shared,
    ready: mpsc::Sender<Result<(), BridgeError>>,
) -> Result<NodeReport, BridgeError> {
    let mut report = NodeReport::new("bridge");
    let setup = (|| -> Result<_, BridgeError> {
        let bus = Bus::with_options(pipeline, "bridge-in", bus_options)?;
        let publishers = ins
            .iter()
            .map(|&ch| Ok((ch, AnyPublisher::open(&bus, ch, options.max_values)?)))
            .collect::<Result<BTreeMap<_, _>, BusError>>()?;
        let gate = (options.recorder && options.clock == ClockMode::Lockstep)
            .then(|| RecorderGate::open(&bus))
            .transpose()?;
        engram_bus::wait_for_subscribers(&options.wait_for, join_timeout, |topic| {
            let ch = registry::channel(topic)?;
            ins.contains(&ch)
                .then(|| engram_bus::subscriber_count(&bus, ch).ok())
                .flatten()
        })?;
        Ok((bus, publishers, gate))
    })();
    let (bus, publishers, mut gate) = match setup {
        Ok(s) => {
            let _ = ready.send(Ok(()));
            s
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return Ok(report);
        }
    };
    // The frame last ended by a `motor` republished, and the one the gate last waited for.
    let mut motor_seq: Option<u64> = None;
    let mut waited: Option<u64> = None;
    let yielding = YieldPhase::default();
    let yield_for = bus.options().yield_for;
    loop {
        if shared.stop.load(Ordering::SeqCst) {
            break;
        }
        // In lockstep yield first (`bus.yield_us`), as the nodes' receives do: the Zenoh
        // thread's next sample is then seen without a wake-up.
        let looked = yielding.run(yield_for, || match rx.try_recv() {
            Ok(m) => Ok(Some(m)),
            Err(mpsc::TryRecvError::Empty) => Ok(None),
            Err(mpsc::TryRecvError::Disconnected) => Err(()),
        });
        let msg = match looked {
            Ok(Some(m)) => m,
            Err(()) => break,
            Ok(None) => match rx.recv_timeout(POLL) {
                Ok(m) => m,
                Err(mpsc::RecvTimeoutError::Timeout) => continue,
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            },
        };
        if let Some(gate) = gate.as_mut() {
            // What follows `motor` k (the episode's end, frame k + 1) waits for the recorder,
            // as the source itself would (engram_bus::lockstep).
            if let Some(k) = motor_seq.filter(|_| !registry::is_motor(&msg)) {
                if waited != Some(k) {
                    match gate.wait(k, options.peer_timeout) {
                        Err(BusError::Shutdown) => break,
                        r => r?,
                    }
                    waited = Some(k);
                }
            }
        }
        if registry::is_motor(&msg) {
            motor_seq = Some(msg.seq());
        }
        publishers[&msg.topic()].send(&msg)?;
        registry::count(&mut report, &msg);
        shared.republished.fetch_add(1, Ordering::SeqCst);
        if registry::is_episode_end(&msg) {
            shared.episodes_ended.fetch_add(1, Ordering::SeqCst);
        }
    }
    drop(publishers);
    drop(bus);
    Ok(report)
}
