//! One-hop latency of an engram channel against bare iceoryx2, between two real processes: the
//! machinery of `cargo bench -p engram-bus --bench hop` and of `engram bench`.
//!
//! Process A sends an [`EpisodeEvent`] (40 bytes) carrying a sequence number on a `ping` topic,
//! the echo process B ([`echo`], started by [`spawn`] with a command the caller gives) sends it
//! back on `pong`, A measures the round trip; one hop = RTT / 2 ([`block`], [`stats`]). Bare
//! iceoryx2 uses the same QoS as engram (buffers, port counts, discard backpressure) and a
//! config whose prefix is [`bare_prefix`], so every file of a run can be found ([`leftovers`]).
//!
//! ```no_run
//! use engram_bus::hop::{self, Variant};
//! # fn main() -> hop::Res<()> {
//! let exe = std::env::current_exe().unwrap(); // a program that calls hop::echo on ECHO_FLAG
//! let pid = std::process::id();
//! let mut run = hop::spawn(pid, Variant::EngramBlock, std::process::Command::new(exe))?;
//! hop::block(&mut run, 1000, true)?;
//! hop::stop(&mut run)?;
//! println!("median hop {:.2} µs", hop::stats(&run.hops_ns).median);
//! # Ok(())
//! # }
//! ```

use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use crate::{Bus, BusOptions, EpisodeEvent, Ipc, Publisher, Subscriber};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

/// The flag before `VARIANT PID` on the echo process's command line.
pub const ECHO_FLAG: &str = "--hop-echo";
/// How long the yielding variant looks before it blocks: lockstep's default `bus.yield_us`.
pub const YIELD: Duration = Duration::from_micros(500);
/// Sequence number that tells an echo process to answer once more and exit.
pub const STOP: u64 = u64::MAX;
/// Longest a side waits for one message before it declares the other side lost.
pub const LOST: Duration = Duration::from_secs(3);
/// Spin of the spinning variants: engram's default.
pub const SPIN: Duration = Duration::from_micros(20);
/// A hop under this was caught while spinning: no blocking wake-up is that fast here.
pub const FAST: Duration = Duration::from_micros(3);
/// Round trips per variant before measuring.
pub const WARMUP: usize = 2_000;

/// A way to wait for the next message, on engram's channels or on bare iceoryx2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variant {
    /// [`Bus`] channels spinning [`SPIN`] before they block.
    EngramSpin,
    /// [`Bus`] channels that block at once (`spin = 0`, `yield_for = 0`).
    EngramBlock,
    /// [`Bus`] channels that yield for [`YIELD`] before they block (lockstep's default).
    EngramYield,
    /// Bare iceoryx2, blocking in `Listener::timed_wait`.
    BareBlock,
    /// Bare iceoryx2 spinning [`SPIN`] first.
    BareSpin,
    /// Bare iceoryx2 with a `try_wait` drain before every look.
    BareDrain,
}

/// Every variant, in the order the bench prints them.
pub const VARIANTS: [Variant; 6] = [
    Variant::EngramSpin,
    Variant::EngramBlock,
    Variant::EngramYield,
    Variant::BareBlock,
    Variant::BareSpin,
    Variant::BareDrain,
];

impl Variant {
    /// Its name on the echo process's command line.
    pub fn key(self) -> &'static str {
        match self {
            Variant::EngramSpin => "engram_spin",
            Variant::EngramBlock => "engram_block",
            Variant::EngramYield => "engram_yield",
            Variant::BareBlock => "bare_block",
            Variant::BareSpin => "bare_spin",
            Variant::BareDrain => "bare_drain",
        }
    }
    /// Its name in a table.
    pub fn label(self) -> &'static str {
        match self {
            Variant::EngramSpin => "engram, spin 20 µs",
            Variant::EngramBlock => "engram, spin 0 (blocking)",
            Variant::EngramYield => "engram, yield 500 µs then block",
            Variant::BareBlock => "bare iceoryx2, blocking",
            Variant::BareSpin => "bare iceoryx2, spin 20 µs",
            Variant::BareDrain => "bare iceoryx2, blocking, engram's drain loop",
        }
    }
    /// The variant of [`Variant::key`] `key`.
    pub fn from_key(key: &str) -> Option<Self> {
        VARIANTS.into_iter().find(|v| v.key() == key)
    }
    fn spin(self) -> Duration {
        match self {
            Variant::EngramSpin | Variant::BareSpin => SPIN,
            _ => Duration::ZERO,
        }
    }
    fn is_engram(self) -> bool {
        matches!(
            self,
            Variant::EngramSpin | Variant::EngramBlock | Variant::EngramYield
        )
    }
}

/// Errors are messages: this is a measurement, not an API with cases to match.
pub type Res<T> = Result<T, String>;

fn err(what: &str, e: impl std::fmt::Debug) -> String {
    format!("{what}: {e:?}")
}

/// Engram pipeline of run `pid` (one per run, so runs never collide).
pub fn pipeline(pid: u32) -> String {
    format!("hop{pid}")
}

/// File prefix of the bare iceoryx2 config of run `pid`.
pub fn bare_prefix(pid: u32) -> String {
    format!("iox2_hop{pid}_")
}

/// One side of a ping-pong: sends on one topic, receives on the other.
trait Side {
    fn send(&self, msg: &EpisodeEvent) -> Res<()>;
    /// The next message, waiting at most [`LOST`]; `None` when it did not come.
    fn recv(&self) -> Res<Option<EpisodeEvent>>;
    /// Whether the peer subscribes to the topic this side sends on.
    fn peer_connected(&self) -> bool;
}

/// Engram channels. Ports do not borrow the bus; fields drop in order, the bus last.
struct EngramSide {
    tx: Publisher<EpisodeEvent>,
    rx: Subscriber<EpisodeEvent>,
    out: String,
    bus: Bus,
}

impl EngramSide {
    fn open(pid: u32, variant: Variant, echo: bool) -> Res<Self> {
        let node = format!("{}_{}", variant.key(), if echo { "b" } else { "a" });
        let options = BusOptions {
            spin: variant.spin(),
            yield_for: if variant == Variant::EngramYield {
                YIELD
            } else {
                Duration::ZERO
            },
            ..Default::default()
        };
        let bus = Bus::with_options(&pipeline(pid), &node, options).map_err(|e| err("bus", e))?;
        let ping = format!("{}_ping", variant.key());
        let pong = format!("{}_pong", variant.key());
        let (out, inn) = if echo { (pong, ping) } else { (ping, pong) };
        // Subscriber first, so a peer that looks for it finds it before any sample is sent.
        let rx = bus
            .topic::<EpisodeEvent>(&inn)
            .and_then(|t| t.subscriber())
            .map_err(|e| err("subscriber", e))?;
        let tx = bus
            .topic::<EpisodeEvent>(&out)
            .and_then(|t| t.publisher())
            .map_err(|e| err("publisher", e))?;
        Ok(Self { tx, rx, out, bus })
    }
}

impl Side for EngramSide {
    fn send(&self, msg: &EpisodeEvent) -> Res<()> {
        self.tx
            .send(msg)
            .map(|_| ())
            .map_err(|e| err("engram send", e))
    }
    fn recv(&self) -> Res<Option<EpisodeEvent>> {
        match self.rx.recv(Some(LOST)) {
            Ok(m) => Ok(Some(m)),
            Err(crate::BusError::Timeout { .. }) => Ok(None),
            Err(e) => Err(err("engram recv", e)),
        }
    }
    fn peer_connected(&self) -> bool {
        self.bus
            .topic::<EpisodeEvent>(&self.out)
            .map(|t| t.subscriber_count() >= 1)
            .unwrap_or(false)
    }
}

type PubSub =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, EpisodeEvent, ()>;
type Events = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

/// Bare iceoryx2: the same two services per topic engram makes, used by hand.
struct BareSide {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, EpisodeEvent, ()>,
    notifier: Notifier<Ipc>,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, EpisodeEvent, ()>,
    listener: Listener<Ipc>,
    out: (PubSub, Events),
    _inn: (PubSub, Events),
    spin: Duration,
    /// Drain the listener (`try_wait`) before every look, also right after a wake-up, as
    /// engram's `wait_on` does.
    drain: bool,
    // Dropped last (fields drop in declaration order).
    _node: Node<Ipc>,
}

fn bare_services(node: &Node<Ipc>, name: &str) -> Res<(PubSub, Events)> {
    let o = BusOptions::default();
    let name = ServiceName::new(name).map_err(|e| err("service name", e))?;
    let ps = node
        .service_builder(&name)
        .publish_subscribe::<EpisodeEvent>()
        .subscriber_max_buffer_size(o.buffer)
        .history_size(0)
        .max_subscribers(o.max_subscribers)
        .max_publishers(o.max_publishers)
        .open_or_create()
        .map_err(|e| err("bare pub-sub service", e))?;
    let ev = node
        .service_builder(&name)
        .event()
        .max_notifiers(o.max_publishers)
        .max_listeners(o.max_subscribers)
        .open_or_create()
        .map_err(|e| err("bare event service", e))?;
    Ok((ps, ev))
}

impl BareSide {
    fn open(pid: u32, variant: Variant, echo: bool) -> Res<Self> {
        let mut config = iceoryx2::config::Config::default();
        config.global.prefix =
            FileName::new(bare_prefix(pid).as_bytes()).map_err(|e| err("prefix", e))?;
        let node_name = format!("{}_{}", variant.key(), if echo { "b" } else { "a" });
        let node = NodeBuilder::new()
            .name(&NodeName::new(&node_name).map_err(|e| err("node name", e))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| err("bare node", e))?;
        let ping = format!("hop{pid}/{}/ping", variant.key());
        let pong = format!("hop{pid}/{}/pong", variant.key());
        let (out, inn) = if echo { (pong, ping) } else { (ping, pong) };
        let inn = bare_services(&node, &inn)?;
        let out = bare_services(&node, &out)?;
        let subscriber = inn
            .0
            .subscriber_builder()
            .buffer_size(BusOptions::default().buffer)
            .create()
            .map_err(|e| err("bare subscriber", e))?;
        let listener = inn
            .1
            .listener_builder()
            .create()
            .map_err(|e| err("bare listener", e))?;
        let publisher = out
            .0
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err("bare publisher", e))?;
        let notifier = out
            .1
            .notifier_builder()
            .create()
            .map_err(|e| err("bare notifier", e))?;
        Ok(Self {
            publisher,
            notifier,
            subscriber,
            listener,
            out,
            _inn: inn,
            spin: variant.spin(),
            drain: variant == Variant::BareDrain,
            _node: node,
        })
    }

    fn take(&self) -> Res<Option<EpisodeEvent>> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(err("bare receive", e)),
        }
    }
}

impl Side for BareSide {
    fn send(&self, msg: &EpisodeEvent) -> Res<()> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| err("bare loan", e))?;
        sample
            .write_payload(*msg)
            .send()
            .map_err(|e| err("bare send", e))?;
        self.notifier.notify().map_err(|e| err("bare notify", e))?;
        Ok(())
    }

    // The plain iceoryx2 pattern: look, (spin,) then block on the listener and look again.
    // With `drain`, engram's `wait_on` loop instead: drain, look, block, and round again.
    fn recv(&self) -> Res<Option<EpisodeEvent>> {
        if let Some(m) = self.take()? {
            return Ok(Some(m));
        }
        let start = Instant::now();
        if !self.spin.is_zero() {
            while start.elapsed() < self.spin {
                if let Some(m) = self.take()? {
                    return Ok(Some(m));
                }
                std::hint::spin_loop();
            }
        }
        loop {
            if self.drain {
                self.listener
                    .try_wait(|_| {})
                    .map_err(|e| err("bare try_wait", e))?;
                if let Some(m) = self.take()? {
                    return Ok(Some(m));
                }
            }
            let spent = start.elapsed();
            if spent >= LOST {
                return Ok(None);
            }
            self.listener
                .timed_wait(|_| {}, LOST - spent)
                .map_err(|e| err("bare timed_wait", e))?;
            // engram's loop goes back to its drain before it looks again.
            if !self.drain {
                if let Some(m) = self.take()? {
                    return Ok(Some(m));
                }
            }
        }
    }

    fn peer_connected(&self) -> bool {
        self.out.0.dynamic_config().number_of_subscribers() >= 1
    }
}

fn open_side(pid: u32, variant: Variant, echo: bool) -> Res<Box<dyn Side>> {
    Ok(if variant.is_engram() {
        Box::new(EngramSide::open(pid, variant, echo)?)
    } else {
        Box::new(BareSide::open(pid, variant, echo)?)
    })
}

/// Process B: echo every message until [`STOP`], or until A is gone.
pub fn echo(variant: Variant, pid: u32) -> Res<()> {
    let side = open_side(pid, variant, true)?;
    loop {
        match side.recv()? {
            Some(m) => {
                side.send(&m)?;
                if m.seq == STOP {
                    return Ok(());
                }
            }
            // Nothing for a while: normal while the other variants run, unless A died.
            None if std::os::unix::process::parent_id() != pid => {
                return Err("parent process is gone".into())
            }
            None => {}
        }
    }
}

fn msg(seq: u64) -> EpisodeEvent {
    EpisodeEvent {
        seq,
        ..Default::default()
    }
}

/// One round trip of `seq`; replies to older sequence numbers (left over from the handshake)
/// are skipped. Returns the RTT, or `None` when the reply did not come.
fn round_trip(side: &dyn Side, seq: u64) -> Res<Option<Duration>> {
    let t0 = Instant::now();
    side.send(&msg(seq))?;
    loop {
        match side.recv()? {
            Some(m) if m.seq == seq => return Ok(Some(t0.elapsed())),
            Some(_) => continue,
            None => return Ok(None),
        }
    }
}

/// A's side of one variant: its ports, its echo process, and the hops measured so far.
pub struct Run {
    /// What it measures.
    pub variant: Variant,
    side: Box<dyn Side>,
    child: Child,
    seq: u64,
    /// One hop (RTT / 2) per measured round trip, ns.
    pub hops_ns: Vec<u64>,
}

/// Starts the echo process of `variant` with `cmd` (the program that runs [`echo`] when given
/// `ECHO_FLAG VARIANT PID`, which are appended), and waits until one message came back.
pub fn spawn(pid: u32, variant: Variant, mut cmd: Command) -> Res<Run> {
    let side = open_side(pid, variant, false)?;
    let child = cmd
        .args([ECHO_FLAG, variant.key(), &pid.to_string()])
        .spawn()
        .map_err(|e| err("spawn echo process", e))?;
    let deadline = Instant::now() + Duration::from_secs(10);
    while !side.peer_connected() {
        if Instant::now() > deadline {
            return Err(format!("{}: echo process never connected", variant.key()));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut run = Run {
        variant,
        side,
        child,
        seq: 0,
        hops_ns: Vec::new(),
    };
    // The first samples can precede the connection of the ports: retry until one comes back.
    loop {
        run.seq += 1;
        let t0 = Instant::now();
        run.side.send(&msg(run.seq))?;
        if let Some(m) = run.side.recv()? {
            if m.seq == run.seq {
                break;
            }
        }
        if t0.elapsed() > Duration::from_secs(10) {
            return Err(format!("{}: no echo", variant.key()));
        }
    }
    Ok(run)
}

/// `trips` round trips of `run`; with `keep`, each hop goes into [`Run::hops_ns`].
pub fn block(run: &mut Run, trips: usize, keep: bool) -> Res<()> {
    for _ in 0..trips {
        run.seq += 1;
        let rtt = round_trip(run.side.as_ref(), run.seq)?
            .ok_or_else(|| format!("{}: reply {} lost", run.variant.key(), run.seq))?;
        if keep {
            run.hops_ns.push(rtt.as_nanos() as u64 / 2);
        }
    }
    Ok(())
}

/// `warmup` unkept round trips of each run, then `trips` kept ones each, in blocks of
/// `per_block` that rotate which run goes first, so that every run shares the machine's noise.
pub fn interleaved(runs: &mut [Run], warmup: usize, trips: usize, per_block: usize) -> Res<()> {
    let per_block = per_block.max(1);
    for run in runs.iter_mut() {
        block(run, warmup, false)?;
    }
    for b in 0..trips.div_ceil(per_block) {
        let n = per_block.min(trips - b * per_block);
        for k in 0..runs.len() {
            let i = (b + k) % runs.len();
            block(&mut runs[i], n, true)?;
        }
    }
    Ok(())
}

/// Tells the echo process to exit and waits for it (5 s, then kills it).
pub fn stop(run: &mut Run) -> Res<()> {
    run.side.send(&msg(STOP))?;
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        match run.child.try_wait().map_err(|e| err("wait", e))? {
            Some(status) if status.success() => return Ok(()),
            Some(status) => return Err(format!("{}: echo exited {status}", run.variant.key())),
            None if Instant::now() > deadline => {
                let _ = run.child.kill();
                let _ = run.child.wait();
                return Err(format!("{}: echo did not exit, killed", run.variant.key()));
            }
            None => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

fn pct(sorted: &[u64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i] as f64 / 1000.0
}

/// Percentiles of hops.
pub struct Stats {
    /// Hops measured.
    pub n: usize,
    /// Share of hops under [`FAST`].
    pub fast: f64,
    /// The 10th … 90th percentiles, µs.
    pub deciles: Vec<f64>,
    /// 10th percentile, µs.
    pub p10: f64,
    /// Median, µs.
    pub median: f64,
    /// 90th percentile, µs.
    pub p90: f64,
    /// 99th percentile, µs.
    pub p99: f64,
}

/// The percentiles of `hops` (ns), in µs.
pub fn stats(hops: &[u64]) -> Stats {
    let mut s = hops.to_vec();
    s.sort_unstable();
    Stats {
        n: s.len(),
        fast: s.iter().filter(|&&h| h < FAST.as_nanos() as u64).count() as f64 / s.len() as f64,
        deciles: (1..10).map(|d| pct(&s, d as f64 / 10.0)).collect(),
        p10: pct(&s, 0.1),
        median: pct(&s, 0.5),
        p90: pct(&s, 0.9),
        p99: pct(&s, 0.99),
    }
}

/// Removes what run `pid` leaves by design once its ports and echo processes are gone (bare
/// iceoryx2's per-prefix `*.global_mgmt` segment; engram's bus sweeps its own) and returns
/// what else is left of it in `/dev/shm`, `/tmp/iceoryx2` and the runtime directory: nothing,
/// unless something leaked.
pub fn clean_up(pid: u32) -> Vec<std::path::PathBuf> {
    let prefixes = vec![crate::file_prefix(&pipeline(pid)), bare_prefix(pid)];
    let runtime = crate::runtime::runtime_dir();
    let mut left = Vec::new();
    // Bare iceoryx2 keeps its default root (/tmp/iceoryx2); engram's is the runtime directory.
    for dir in [
        Path::new(crate::runtime::SHM_DIR),
        Path::new("/tmp/iceoryx2"),
        runtime.as_path(),
    ] {
        for path in leftovers(dir, &prefixes) {
            let global = path.to_string_lossy().ends_with(".global_mgmt");
            if global && std::fs::remove_file(&path).is_ok() {
                continue;
            }
            left.push(path);
        }
    }
    left
}

/// Entries of `dir` whose names start with one of `prefixes`.
pub fn leftovers(dir: &Path, prefixes: &[String]) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if prefixes.iter().any(|p| name.starts_with(p.as_str())) {
            out.push(e.path());
        }
        if e.path().is_dir() {
            out.extend(leftovers(&e.path(), prefixes));
        }
    }
    out
}
