//! The view: one bus thread (every topic, an iceoryx2 WaitSet, CDR encoding) and one thread
//! per client (the WebSocket, its subscriptions, a bounded queue between them).
//!
//! Nothing the view does can hold the pipeline back: it takes samples from the bus like any
//! subscriber and hands them to each client's queue with `try_send`; a full queue drops the
//! message for that client and counts it. A client thread writes on a non-blocking socket
//! into a bounded WebSocket buffer, so a stalled client stalls only itself.

use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{
    sync_channel, Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError,
};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use engram_bus::schema::{self as schema, Channel};
use engram_bus::{shutdown, AnySubscriber, Bus, Ipc};
use engram_scene::{Scene, SceneGeometry, SceneTopic};
use iceoryx2::prelude::{CallbackProgression, SignalHandlingMode, WaitSetBuilder};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::{HeaderValue, StatusCode};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use crate::protocol::{self, Request as ClientRequest, Subscriptions, ViewChannel};
use crate::ViewError;

/// Longest the bus thread sleeps before it looks at the shutdown flag again.
const SHUTDOWN_POLL: Duration = Duration::from_millis(100);
/// How often the bus thread looks whether the pipeline's launcher still runs.
const LAUNCHER_POLL: Duration = Duration::from_secs(1);
/// Longest an idle client thread sleeps before it reads the client's requests again.
const CLIENT_POLL: Duration = Duration::from_millis(20);
/// Bytes of WebSocket frames a client may have unsent before further messages are dropped.
const MAX_UNSENT_BYTES: usize = 256 << 10;
/// The kernel's send buffer of a client socket. Linux grows it to 4 MiB by default: a minute
/// of a 5 Hz pipeline that a stalled client would get late instead of dropped.
const SOCKET_SEND_BUFFER: libc::c_int = 256 << 10;
/// How long a client has to finish its WebSocket handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);

/// What to serve, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewOptions {
    /// The pipeline whose bus to serve. Default: `tmaze`.
    pub pipeline: String,
    /// Where to listen (port 0: any free port, see [`View::local_addr`]). Default:
    /// `127.0.0.1:8765`, Foxglove's default; `0.0.0.0` serves other hosts too.
    pub addr: SocketAddr,
    /// Messages queued per client before further ones are dropped for it. Default: 4096
    /// (about 600 lockstep frames of all seven topics).
    pub queue: usize,
    /// What the scene channels (`/scene/*`, `/tf`) are drawn from; `None` serves the topics
    /// only. Default: the simulator's default T-maze.
    pub scene: Option<SceneGeometry>,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self {
            pipeline: "tmaze".into(),
            addr: SocketAddr::from(([127, 0, 0, 1], 8765)),
            queue: 4096,
            scene: Some(SceneGeometry::simulated(&engram_sim::SimConfig::default())),
        }
    }
}

/// What a view received and passed on, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct TopicSummary {
    /// Messages taken from the bus.
    pub received: u64,
    /// Messages the bus overwrote before the view took them (its buffer was full).
    pub bus_lost: u64,
    /// Messages handed to clients' queues (one per subscribed client).
    pub queued: u64,
    /// Messages dropped because a client's queue was full (a slow client).
    pub dropped: u64,
}

/// What a [`View::serve`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct ViewSummary {
    /// Per topic and scene channel (`/sensors`, `/scene/maze`, …), sorted by name; a scene
    /// channel's `received` counts the messages the view drew.
    pub topics: BTreeMap<String, TopicSummary>,
    /// Clients that connected (and finished the handshake).
    pub clients: u64,
    /// Messages written to clients' sockets.
    pub sent: u64,
    /// Messages dropped for slow clients (queue full, or too many unsent bytes).
    pub dropped: u64,
    /// The view stopped because the pipeline's `engram run` ended (else: shutdown requested).
    pub pipeline_ended: bool,
}

/// A message from the bus, encoded once, shared by every client's queue.
#[derive(Debug, Clone)]
struct Outgoing {
    channel: ViewChannel,
    stamp_ns: u64,
    cdr: Arc<Vec<u8>>,
}

/// What the bus thread knows of a client.
struct Slot {
    subscriptions: Arc<Mutex<Subscriptions>>,
    queue: SyncSender<Outgoing>,
    gone: Arc<AtomicBool>,
}

#[derive(Default)]
struct Counters {
    clients: AtomicU64,
    sent: AtomicU64,
    /// Dropped in a client thread (its unsent bytes over the limit).
    dropped_unsent: AtomicU64,
    /// The latest message of each latched scene channel (the maze, drawn at each episode
    /// start; the status, drawn when it changes), sent to a client as it subscribes to that
    /// channel, as a ROS 2 transient-local topic is.
    latched: Mutex<Vec<Outgoing>>,
}

/// A bound Foxglove WebSocket server of one pipeline's bus.
pub struct View {
    options: ViewOptions,
    listener: TcpListener,
    local: SocketAddr,
}

impl View {
    /// Listens on `options.addr`. Joins the bus only in [`View::serve`].
    pub fn bind(options: ViewOptions) -> Result<Self, ViewError> {
        engram_bus::validate_pipeline_name(&options.pipeline)?;
        let listen = |source| ViewError::Listen {
            addr: options.addr.to_string(),
            source,
        };
        let listener = TcpListener::bind(options.addr).map_err(listen)?;
        let local = listener.local_addr().map_err(listen)?;
        Ok(Self {
            options,
            listener,
            local,
        })
    }

    /// The address clients connect to (`ws://<this>`).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Joins the pipeline's bus as node `view`, subscribes to what clients watch and serves them
    /// until shutdown is requested ([`engram_bus::shutdown`]: Ctrl-C, SIGTERM, or code) or the
    /// pipeline's launcher (`engram run`, iceoryx2 node `launcher`), seen once, is gone: while
    /// a view is attached a new run of that name is refused, so staying would only block it.
    pub fn serve(self) -> Result<ViewSummary, ViewError> {
        let bus = Bus::open(&self.options.pipeline, "view")?;
        let slots: Arc<Mutex<Vec<Slot>>> = Arc::default();
        let counters = Arc::new(Counters::default());
        let session = format!("{}-{}", std::process::id(), self.local);
        let acceptor = {
            let (slots, counters) = (slots.clone(), counters.clone());
            let (pipeline, queue) = (self.options.pipeline.clone(), self.options.queue);
            let listener = self
                .listener
                .try_clone()
                .map_err(|source| ViewError::Listen {
                    addr: self.local.to_string(),
                    source,
                })?;
            std::thread::Builder::new()
                .name("view-accept".into())
                .spawn(move || accept(listener, slots, counters, pipeline, session, queue))
                .expect("spawning the view's accept thread")
        };
        let scene = self.options.scene.clone().map(Scene::new);
        let result = pump(&self.options.pipeline, &bus, &slots, scene, &counters);
        // Wake the acceptor out of `accept` so it sees the flag, then let every client go.
        shutdown::request();
        let _ = TcpStream::connect(self.local);
        let _ = acceptor.join();
        let mut clients = std::mem::take(&mut *slots.lock().unwrap());
        for c in &mut clients {
            c.gone.store(true, Ordering::SeqCst);
        }
        drop(clients);
        let mut summary = result?;
        summary.clients = counters.clients.load(Ordering::SeqCst);
        summary.sent = counters.sent.load(Ordering::SeqCst);
        summary.dropped += counters.dropped_unsent.load(Ordering::SeqCst);
        Ok(summary)
    }
}

/// The topics the view subscribes to now: those a client watches; while a client watches the
/// scene, those it is drawn from; and `episode` always (so the latched maze is current, and the
/// wait set is never empty). A topic nobody watches costs the pipeline nothing: the view is
/// not its subscriber.
fn wanted(slots: &Mutex<Vec<Slot>>, scene: bool) -> [bool; N_TOPICS] {
    let mut w = [false; N_TOPICS];
    w[Channel::Episode as usize] = true;
    // One look at each live client's subscriptions (this runs on every pass of the bus loop).
    for slot in slots.lock().unwrap().iter() {
        if slot.gone.load(Ordering::SeqCst) {
            continue;
        }
        let subs = slot.subscriptions.lock().unwrap();
        let drawn = scene && subs.wants_scene();
        for (i, c) in Channel::ALL.into_iter().enumerate() {
            w[i] |= (drawn && c != Channel::Actions) || subs.id_of(ViewChannel::Bus(c)).is_some();
        }
    }
    w
}

const N_TOPICS: usize = Channel::ALL.len();

/// The bus thread: every sample of every topic watched to every client subscribed to its
/// channel. It subscribes to a topic only while it is [`wanted`], rebuilding its wait set when
/// that changes (noticed within [`SHUTDOWN_POLL`]).
fn pump(
    pipeline: &str,
    bus: &Bus,
    slots: &Mutex<Vec<Slot>>,
    mut scene: Option<Scene>,
    counters: &Counters,
) -> Result<ViewSummary, ViewError> {
    let wait_err = |e: &dyn std::fmt::Debug| ViewError::WaitSet(format!("{e:?}"));
    // By position in Channel::ALL; `None` while nobody watches the topic.
    let mut ports: Vec<Option<AnySubscriber>> = Channel::ALL.iter().map(|_| None).collect();
    // By channel id - 1: the bus topics as `ports`, then the scene's.
    let mut stats: Vec<TopicSummary> = vec![TopicSummary::default(); protocol::CHANNELS];
    let mut launcher = Launcher::default();
    let mut pipeline_ended = false;
    'run: loop {
        let want = wanted(slots, scene.is_some());
        for (i, c) in Channel::ALL.into_iter().enumerate() {
            match (want[i], ports[i].is_some()) {
                (true, false) => ports[i] = Some(AnySubscriber::open(bus, c)?),
                (false, true) => {
                    if let Some(p) = ports[i].take() {
                        stats[i].bus_lost += p.lost();
                    }
                }
                _ => {}
            }
        }
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| wait_err(&e))?;
        let _guards = ports
            .iter()
            .flatten()
            .map(|p| waitset.attach_notification(p.listener()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| wait_err(&e))?;
        loop {
            if shutdown::requested() {
                break 'run;
            }
            if launcher.ended(pipeline) {
                pipeline_ended = true;
                break 'run;
            }
            if wanted(slots, scene.is_some()) != want {
                continue 'run;
            }
            let mut got = drain(&ports, slots, &mut stats, &mut scene, counters)?;
            if !got {
                // Going to sleep: consume the wake-ups, then look once more for what came
                // between the last look and now (as the recorder does).
                for p in ports.iter().flatten() {
                    p.listener().try_wait(|_| {}).map_err(|e| wait_err(&e))?;
                }
                got = drain(&ports, slots, &mut stats, &mut scene, counters)?;
            }
            if !got {
                waitset
                    .wait_and_process_once_with_timeout(
                        |_| CallbackProgression::Continue,
                        SHUTDOWN_POLL,
                    )
                    .map_err(|e| wait_err(&e))?;
            }
        }
    }
    for (i, p) in ports.iter().enumerate() {
        if let Some(p) = p {
            stats[i].bus_lost += p.lost();
        }
    }
    let dropped = stats.iter().map(|t| t.dropped).sum();
    Ok(ViewSummary {
        topics: ViewChannel::all()
            .map(|c| c.topic().to_string())
            .zip(stats)
            .collect(),
        dropped,
        pipeline_ended,
        ..ViewSummary::default()
    })
}

/// Whether the pipeline's launcher, once seen, has gone.
#[derive(Default)]
struct Launcher {
    seen: bool,
    checked: Option<std::time::Instant>,
}

impl Launcher {
    fn ended(&mut self, pipeline: &str) -> bool {
        if self.checked.is_some_and(|t| t.elapsed() < LAUNCHER_POLL) {
            return false;
        }
        self.checked = Some(std::time::Instant::now());
        // A failing look (a moment of contention) decides nothing.
        let Ok(nodes) = engram_bus::runtime::live_nodes(pipeline) else {
            return false;
        };
        let running = nodes.iter().any(|n| n.name == "launcher");
        let ended = self.seen && !running;
        self.seen |= running;
        ended
    }
}

/// Takes every waiting sample; true when there was one. Draws the scene from them while a
/// client watches it (and from every `episode` message, so the latched maze is always current).
fn drain(
    ports: &[Option<AnySubscriber>],
    slots: &Mutex<Vec<Slot>>,
    stats: &mut [TopicSummary],
    scene: &mut Option<Scene>,
    counters: &Counters,
) -> Result<bool, ViewError> {
    let mut any = false;
    for (i, port) in ports.iter().enumerate() {
        let Some(port) = port else { continue };
        let topic = Channel::ALL[i];
        let channel = ViewChannel::Bus(topic);
        loop {
            // Encode only what some client wants; an unwatched pipeline costs the view no CDR.
            let (wanted, scene_wanted) = {
                let mut slots = slots.lock().unwrap();
                slots.retain(|s| !s.gone.load(Ordering::SeqCst));
                let subs = || slots.iter().map(|s| s.subscriptions.lock().unwrap());
                (
                    subs().any(|s| s.id_of(channel).is_some()),
                    subs().any(|s| s.wants_scene()),
                )
            };
            if !scene_wanted {
                // Undrawn, the status goes stale: a client that comes later gets the next one.
                counters
                    .latched
                    .lock()
                    .unwrap()
                    .retain(|l| l.channel == ViewChannel::Scene(SceneTopic::Maze));
            }
            let draw = scene.is_some() && (scene_wanted || topic == Channel::Episode);
            let mut cdr = Vec::new();
            let Some(stamp_ns) = recv_one(port, wanted || draw, &mut cdr)? else {
                break;
            };
            any = true;
            stats[i].received += 1;
            if let (true, Some(scene)) = (draw, scene.as_mut()) {
                // The bytes were encoded from the sample a moment ago; they decode.
                if let Ok(m) = schema::Message::decode(topic, &cdr) {
                    for drawn in scene.observe(&m) {
                        let out = Outgoing {
                            channel: ViewChannel::Scene(drawn.topic),
                            stamp_ns: drawn.stamp_ns,
                            cdr: Arc::new(drawn.data.clone()),
                        };
                        if drawn.topic.latched() {
                            let mut latched = counters.latched.lock().unwrap();
                            latched.retain(|l| l.channel != out.channel);
                            latched.push(out.clone());
                        }
                        let at = protocol::channel_id(out.channel) as usize - 1;
                        stats[at].received += 1;
                        offer(slots, out, &mut stats[at]);
                    }
                }
            }
            if wanted {
                let out = Outgoing {
                    channel,
                    stamp_ns,
                    cdr: Arc::new(cdr),
                };
                offer(slots, out, &mut stats[i]);
            }
        }
    }
    Ok(any)
}

/// Hands `out` to the queue of every client subscribed to its channel.
fn offer(slots: &Mutex<Vec<Slot>>, out: Outgoing, stats: &mut TopicSummary) {
    for s in slots.lock().unwrap().iter() {
        if s.subscriptions.lock().unwrap().id_of(out.channel).is_none() {
            continue;
        }
        match s.queue.try_send(out.clone()) {
            Ok(()) => stats.queued += 1,
            Err(TrySendError::Full(_)) => stats.dropped += 1,
            Err(TrySendError::Disconnected(_)) => s.gone.store(true, Ordering::SeqCst),
        }
    }
}

/// Accepts clients until shutdown; each gets its own thread.
fn accept(
    listener: TcpListener,
    slots: Arc<Mutex<Vec<Slot>>>,
    counters: Arc<Counters>,
    pipeline: String,
    session: String,
    queue: usize,
) {
    let mut threads = Vec::new();
    for stream in listener.incoming() {
        if shutdown::requested() {
            break;
        }
        threads.retain(|t: &std::thread::JoinHandle<()>| !t.is_finished());
        let Ok(stream) = stream else { continue };
        let peer = stream
            .peer_addr()
            .map(|a| a.to_string())
            .unwrap_or_else(|_| "?".into());
        let (slots, counters) = (slots.clone(), counters.clone());
        let (pipeline, session) = (pipeline.clone(), session.clone());
        let spawned = std::thread::Builder::new()
            .name(format!("view-{peer}"))
            .spawn(move || {
                if let Err(e) = client(stream, &slots, &counters, &pipeline, &session, queue) {
                    eprintln!("engram view: client {peer}: {e}");
                }
            });
        match spawned {
            Ok(t) => threads.push(t),
            Err(e) => eprintln!("engram view: cannot serve a client: {e}"),
        }
    }
    // Each sees the flag within CLIENT_POLL and says goodbye.
    for t in threads {
        let _ = t.join();
    }
}

/// The WebSocket handshake: the client must offer `foxglove.websocket.v1`, which the server
/// then selects.
fn handshake(stream: TcpStream) -> Result<WebSocket<TcpStream>, String> {
    stream
        .set_read_timeout(Some(HANDSHAKE_TIMEOUT))
        .map_err(|e| e.to_string())?;
    let config = WebSocketConfig::default().max_write_buffer_size(MAX_UNSENT_BYTES);
    let check = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all("Sec-WebSocket-Protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .any(|p| p.trim() == protocol::SUBPROTOCOL);
        if !offered {
            let mut e = ErrorResponse::new(Some(format!(
                "this server speaks only the WebSocket subprotocol {}",
                protocol::SUBPROTOCOL
            )));
            *e.status_mut() = StatusCode::BAD_REQUEST;
            return Err(e);
        }
        resp.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            HeaderValue::from_static(protocol::SUBPROTOCOL),
        );
        Ok(resp)
    };
    set_send_buffer(&stream).map_err(|e| format!("setting the socket's send buffer: {e}"))?;
    let ws = tungstenite::accept_hdr_with_config(stream, check, Some(config))
        .map_err(|e| format!("WebSocket handshake: {e}"))?;
    ws.get_ref()
        .set_nonblocking(true)
        .map_err(|e| e.to_string())?;
    Ok(ws)
}

fn set_send_buffer(stream: &TcpStream) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    // SAFETY: setsockopt on an open socket with a c_int option and its size.
    let rc = unsafe {
        libc::setsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            (&SOCKET_SEND_BUFFER as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

fn is_would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if io.kind() == ErrorKind::WouldBlock)
}

/// One client: announces the server and its channels, then streams what it subscribed to and
/// reads its requests, until it goes away or the view stops.
fn client(
    stream: TcpStream,
    slots: &Mutex<Vec<Slot>>,
    counters: &Counters,
    pipeline: &str,
    session: &str,
    queue: usize,
) -> Result<(), String> {
    let mut ws = handshake(stream)?;
    let subscriptions: Arc<Mutex<Subscriptions>> = Arc::default();
    let gone = Arc::new(AtomicBool::new(false));
    let (tx, rx): (SyncSender<Outgoing>, Receiver<Outgoing>) = sync_channel(queue);
    counters.clients.fetch_add(1, Ordering::SeqCst);
    for text in [
        protocol::server_info(pipeline, session),
        protocol::advertise(),
    ] {
        ws.write(Message::text(text))
            .or_else(|e| if is_would_block(&e) { Ok(()) } else { Err(e) })
            .map_err(|e| e.to_string())?;
    }
    slots.lock().unwrap().push(Slot {
        subscriptions: subscriptions.clone(),
        queue: tx,
        gone: gone.clone(),
    });
    let result = serve_client(&mut ws, &rx, &subscriptions, &gone, counters);
    gone.store(true, Ordering::SeqCst);
    let _ = ws.close(None);
    let _ = ws.flush();
    result
}

fn serve_client(
    ws: &mut WebSocket<TcpStream>,
    rx: &Receiver<Outgoing>,
    subscriptions: &Mutex<Subscriptions>,
    gone: &AtomicBool,
    counters: &Counters,
) -> Result<(), String> {
    while !gone.load(Ordering::SeqCst) && !shutdown::requested() {
        // The client's requests.
        loop {
            match ws.read() {
                Ok(Message::Text(text)) => {
                    let request = protocol::parse_request(&text);
                    let warnings = match &request {
                        Ok(request) => subscriptions.lock().unwrap().apply(request),
                        Err(e) => vec![e.to_string()],
                    };
                    for w in warnings {
                        let _ = ws.write(Message::text(protocol::status(1, &w)));
                    }
                    // A latched channel's last message goes to a new subscriber at once.
                    if let Ok(ClientRequest::Subscribe(pairs)) = request {
                        let latched = counters.latched.lock().unwrap().clone();
                        let asked = |&(_, c): &(u32, u32)| protocol::channel_of(c);
                        for out in latched {
                            if !pairs.iter().any(|p| asked(p) == Some(out.channel)) {
                                continue;
                            }
                            let Some(id) = subscriptions.lock().unwrap().id_of(out.channel) else {
                                continue;
                            };
                            let mut frame = Vec::new();
                            protocol::message_data(id, out.stamp_ns, &out.cdr, &mut frame);
                            if ws.write(Message::binary(frame)).is_ok() {
                                counters.sent.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                    }
                }
                Ok(Message::Close(_)) => return Ok(()),
                Ok(_) => {} // pings are answered by tungstenite; binary: no clientPublish
                Err(e) if is_would_block(&e) => break,
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                    return Ok(())
                }
                Err(e) => return Err(e.to_string()),
            }
        }
        // What the bus thread queued, while the socket takes it: wait for the first message
        // (at most CLIENT_POLL, then read requests again), take the rest as they are.
        let mut first = true;
        loop {
            let out = if first {
                match rx.recv_timeout(CLIENT_POLL) {
                    Ok(o) => o,
                    Err(RecvTimeoutError::Timeout) => break,
                    Err(RecvTimeoutError::Disconnected) => return Ok(()),
                }
            } else {
                match rx.try_recv() {
                    Ok(o) => o,
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => return Ok(()),
                }
            };
            first = false;
            // A message queued before an unsubscribe is not sent.
            let Some(id) = subscriptions.lock().unwrap().id_of(out.channel) else {
                continue;
            };
            let mut frame = Vec::new();
            protocol::message_data(id, out.stamp_ns, &out.cdr, &mut frame);
            match ws.write(Message::binary(frame)) {
                Ok(()) => {
                    counters.sent.fetch_add(1, Ordering::Relaxed);
                }
                // Buffered, not yet on the wire: the socket is full. Stop writing this round.
                Err(e) if is_would_block(&e) => {
                    counters.sent.fetch_add(1, Ordering::Relaxed);
                    break;
                }
                // Over MAX_UNSENT_BYTES: the client is not reading. Dropped, counted.
                Err(tungstenite::Error::WriteBufferFull(_)) => {
                    counters.dropped_unsent.fetch_add(1, Ordering::Relaxed);
                    break;
                }
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                    return Ok(())
                }
                Err(e) => return Err(e.to_string()),
            }
        }
        match ws.flush() {
            Ok(()) => {}
            Err(e) if is_would_block(&e) => std::thread::sleep(CLIENT_POLL / 4),
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                return Ok(())
            }
            Err(e) => return Err(e.to_string()),
        }
    }
    Ok(())
}

/// Takes one sample of `port`, if one is waiting, and returns its stamp; appends its CDR (the
/// recordings' bytes, encoded by the topic registry) to `out` when `encode`.
fn recv_one(
    port: &AnySubscriber,
    encode: bool,
    out: &mut Vec<u8>,
) -> Result<Option<u64>, ViewError> {
    if !encode {
        return Ok(port.try_recv()?.map(|m| m.stamp_ns()));
    }
    match port.try_recv_encoded(out)? {
        Some(sample) => {
            sample.cdr?;
            Ok(Some(sample.stamp_ns))
        }
        None => Ok(None),
    }
}
