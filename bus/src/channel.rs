//! Typed iceoryx2 channels: a [`Bus`] per process, [`Publisher`]/[`Subscriber`] for fixed-size
//! messages and [`SlicePublisher`]/[`SliceSubscriber`] for `[f32]` payloads with a header. Both
//! kinds are written once: [`TopicOf`], [`PublisherOf`] and [`SubscriberOf`] are generic over
//! the topic's [`TopicKind`] ([`Fixed`] or [`Slice`]), and the six names above are aliases of them.
//!
//! Each topic is two iceoryx2 services of the same name, `engram/<pipeline>/<topic>`: a
//! publish-subscribe service carrying the samples, and an event service a publisher notifies
//! after each send, so a subscriber can block in the kernel instead of polling. A receive first
//! can spin for a few microseconds first ([`BusOptions::spin`], off by default: on two cores a
//! spinning receiver steals the sender's core); then it blocks.

use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::ReceiveError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;

use crate::error::BusError;
use crate::shutdown;

/// The iceoryx2 service variant engram uses: inter-process, one thread per port.
pub type Ipc = ipc::Service;

/// How long opening a service waits for another process that is creating it.
pub const CREATION_TIMEOUT: Duration = Duration::from_secs(10);

/// Longest a blocking receive sleeps before it looks at the shutdown flag again.
const SHUTDOWN_POLL: Duration = Duration::from_millis(100);

/// Quality of service of every channel of a pipeline. All processes of one pipeline must use the
/// same values (they come from the pipeline config).
#[derive(Debug, Clone, PartialEq)]
pub struct BusOptions {
    /// Samples a subscriber can hold before the publisher drops the oldest undelivered for it.
    /// Default: 256 (over 50 s of sensors at 5 Hz; a recorder never falls that far behind).
    pub buffer: usize,
    /// Subscribers per topic. Default: 16.
    pub max_subscribers: usize,
    /// Publishers per topic. Default: 4.
    pub max_publishers: usize,
    /// How long a receive spins on shared memory before it blocks on the wake-up. Default: 0 —
    /// measured: with four processes on two cores a spinning receiver steals the core the
    /// sender needs (lockstep 14,000 frames/s at 0 µs, 6,800 at 20 µs; BENCHMARKS.md).
    pub spin: Duration,
    /// How long a receive then keeps looking, giving up the core between looks
    /// (`sched_yield`), before it blocks. Default: 0. A waiter that yields stays runnable, so
    /// the sender never pays a wake-up and no core halts between two hops of a frame, yet a
    /// runnable peer gets the core at once (unlike [`BusOptions::spin`]); the pipeline turns
    /// it on in lockstep (BENCHMARKS.md, "Where a lockstep frame's time goes").
    pub yield_for: Duration,
}

impl Default for BusOptions {
    fn default() -> Self {
        Self {
            buffer: 256,
            max_subscribers: 16,
            max_publishers: 4,
            spin: Duration::ZERO,
            yield_for: Duration::ZERO,
        }
    }
}

/// One process's connection to a pipeline's bus.
pub struct Bus {
    /// `None` only while the bus is dropped (see `Drop`).
    node: Option<Node<Ipc>>,
    pipeline: String,
    options: BusOptions,
    /// Let go after the node: the pipeline is ours until then.
    membership: Option<crate::runtime::Membership>,
}

impl Drop for Bus {
    /// Drops the iceoryx2 node, lets go of the pipeline, and — if this was the last process
    /// with the pipeline's bus open and no launcher owns its name — removes what is left of it
    /// ([`crate::runtime::sweep`]: iceoryx2 keeps its per-prefix management segment by design),
    /// so no user of a bus, a node, a tool or a library's test, leaves shared memory behind.
    fn drop(&mut self) {
        drop(self.node.take());
        drop(self.membership.take());
        crate::runtime::sweep_at_exit(&self.pipeline);
    }
}

impl Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("pipeline", &self.pipeline)
            .field("options", &self.options)
            .finish()
    }
}

/// Checks a pipeline name: 1–32 characters of `a-z 0-9 _ -`.
pub fn validate_pipeline_name(name: &str) -> Result<(), BusError> {
    let ok = !name.is_empty()
        && name.len() <= 32
        && name
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(BusError::InvalidName {
            name: name.to_string(),
            reason: "a pipeline name is 1-32 characters of a-z, 0-9, '_' and '-'".into(),
            source: None,
        })
    }
}

/// The iceoryx2 configuration of a pipeline: every file it creates (in `/dev/shm` and under the
/// runtime directory, iceoryx2's root; see [`crate::runtime`]) starts with [`file_prefix`], so a
/// pipeline's leftovers can be found and several pipelines (and users) never collide. Creates
/// the runtime directory if it is missing.
pub fn iceoryx2_config(pipeline: &str) -> Result<iceoryx2::config::Config, BusError> {
    validate_pipeline_name(pipeline)?;
    let root = crate::runtime::ensure_runtime_dir()?;
    let prefix = file_prefix(pipeline);
    crate::runtime::check_socket_room(&root, &prefix)?;
    let mut config = iceoryx2::config::Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| BusError::InvalidName {
        name: pipeline.to_string(),
        reason: "iceoryx2 refuses it as a file name prefix".into(),
        source: Some(e.into()),
    })?;
    let root_text = format!("{}/", root.display());
    let root_path =
        iceoryx2::prelude::Path::new(root_text.as_bytes()).map_err(|e| BusError::RuntimeDir {
            path: root_text.clone(),
            reason: format!("iceoryx2 cannot use it as its root directory: {e:?}"),
        })?;
    config.global.set_root_path(&root_path);
    // How long a process waits for another that is creating a service (or the management
    // segment) it wants to open. iceoryx2's 1 s default is too short when six processes start
    // at once on two loaded cores: the opener gave up with "DoesNotExist" while the creator was
    // descheduled.
    config.global.creation_timeout = CREATION_TIMEOUT;
    Ok(config)
}

/// The prefix of every shared-memory and iceoryx2 file of `pipeline` of this user:
/// `engram_<pipeline>_U<uid>_` (the `U` never occurs in a pipeline name, so no pipeline's
/// prefix is the start of another's).
pub fn file_prefix(pipeline: &str) -> String {
    format!("engram_{pipeline}_U{}_", crate::runtime::uid())
}

/// The per-publisher message counter engram puts in the iceoryx2 user header of every sample,
/// so a subscriber counts exactly the samples it lost (a full buffer overwrote them) on any
/// topic, also those without one message per frame.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("engram::Wire")]
#[repr(C)]
pub struct Wire {
    /// Messages this publisher sent before this one.
    pub count: u64,
}

/// [`Wire`] for slice topics: the counter, then the topic's own header.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
pub struct SliceWire<H: Debug + ZeroCopySend + Copy + Default + 'static> {
    /// Messages this publisher sent before this one.
    pub count: u64,
    /// The topic's header.
    pub header: H,
}

/// Counts a subscriber's lost samples from the publishers' counters.
#[derive(Debug, Default)]
struct LossCounter {
    /// (publisher id, next count expected), one entry per publisher seen.
    next: std::cell::RefCell<Vec<(u128, u64)>>,
    lost: std::cell::Cell<u64>,
    /// The subscriber existed before its publishers sent anything: a first sample with count
    /// n > 0 means n were lost.
    from_start: std::cell::Cell<bool>,
}

impl LossCounter {
    fn saw(&self, publisher: u128, count: u64) {
        let mut next = self.next.borrow_mut();
        match next.iter_mut().find(|(p, _)| *p == publisher) {
            Some((_, expected)) => {
                if count > *expected {
                    self.lost.set(self.lost.get() + (count - *expected));
                }
                *expected = count + 1;
            }
            // The first sample of a publisher: what it sent before counts as lost only if we
            // listened from its start; else it was before our time.
            None => {
                if self.from_start.get() {
                    self.lost.set(self.lost.get() + count);
                }
                next.push((publisher, count + 1))
            }
        }
    }
}

impl Bus {
    /// Joins the bus of `pipeline` as the node `node_name`, with default options.
    pub fn open(pipeline: &str, node_name: &str) -> Result<Self, BusError> {
        Self::with_options(pipeline, node_name, BusOptions::default())
    }

    /// Joins the bus of `pipeline` as `node_name` with `options`.
    pub fn with_options(
        pipeline: &str,
        node_name: &str,
        options: BusOptions,
    ) -> Result<Self, BusError> {
        // iceoryx2 warns on stderr that it runs without a config file: engram's config is the
        // pipeline's, so only errors are worth printing.
        set_log_level(LogLevel::Error);
        let config = iceoryx2_config(pipeline)?;
        // Before any file of ours exists: a sweep of the pipeline now either finished or waits.
        let membership = crate::runtime::join(pipeline)?;
        let name = NodeName::new(node_name).map_err(|e| BusError::InvalidName {
            name: node_name.to_string(),
            reason: "iceoryx2 refuses it as a node name".into(),
            source: Some(e.into()),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // One handler for the whole process, see `shutdown`.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| BusError::Node {
                pipeline: pipeline.to_string(),
                node: node_name.to_string(),
                source: e.into(),
            })?;
        // iceoryx2 made (or found) the management segment world-writable: make it ours alone.
        crate::runtime::harden(pipeline)?;
        // A node that was SIGKILLed leaves its ports behind; whoever joins next reclaims them.
        let _ = node.try_cleanup_dead_nodes();
        Ok(Self {
            node: Some(node),
            pipeline: pipeline.to_string(),
            options,
            membership: Some(membership),
        })
    }

    /// The pipeline this bus belongs to.
    pub fn pipeline(&self) -> &str {
        &self.pipeline
    }

    /// The options every channel of this bus uses.
    pub fn options(&self) -> &BusOptions {
        &self.options
    }

    /// The underlying iceoryx2 node, for what engram does not wrap.
    pub fn node(&self) -> &Node<Ipc> {
        self.node
            .as_ref()
            .expect("a bus has its node until it is dropped")
    }

    /// `engram/<pipeline>/<topic>`.
    pub fn service_name(&self, topic: &str) -> String {
        format!("engram/{}/{}", self.pipeline, topic)
    }

    fn name(&self, topic: &str) -> Result<(String, ServiceName), BusError> {
        let full = self.service_name(topic);
        let name = ServiceName::new(&full).map_err(|e| BusError::InvalidName {
            name: full.clone(),
            reason: "iceoryx2 refuses it as a service name".into(),
            source: Some(e.into()),
        })?;
        Ok((full, name))
    }

    /// A topic of fixed-size messages `T`.
    pub fn topic<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
    ) -> Result<Topic<'_, T>, BusError> {
        self.open_topic(topic)
    }

    /// A topic of `[f32]` payloads with the header `H`.
    pub fn slice_topic<H: Debug + ZeroCopySend + Copy + Default + 'static>(
        &self,
        topic: &str,
    ) -> Result<SliceTopic<'_, H>, BusError> {
        self.open_topic(topic)
    }

    /// Opens (or creates) the two services of a topic of either kind.
    fn open_topic<K: TopicKind>(&self, topic: &str) -> Result<TopicOf<'_, K>, BusError> {
        let (full, name) = self.name(topic)?;
        let o = &self.options;
        let builder = self
            .node()
            .service_builder(&name)
            .publish_subscribe::<K::Payload>()
            .user_header::<K::UserHeader>()
            .subscriber_max_buffer_size(o.buffer)
            .history_size(0)
            .max_subscribers(o.max_subscribers)
            .max_publishers(o.max_publishers);
        let service = K::open_or_create(builder)
            .map_err(|e| open_err(&full, "publish-subscribe service", e))?;
        let events = self.events(&full, &name)?;
        Ok(TopicOf {
            bus: self,
            full,
            service,
            events,
        })
    }

    fn events(
        &self,
        full: &str,
        name: &ServiceName,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, BusError> {
        let o = &self.options;
        self.node()
            .service_builder(name)
            .event()
            .max_notifiers(o.max_publishers)
            .max_listeners(o.max_subscribers)
            .open_or_create()
            .map_err(|e| open_err(full, "event service", e))
    }
}

type Events = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

/// The wake-up side of a publisher: notifies the topic's listeners after each send.
fn notifier(events: &Events, topic: &str) -> Result<Notifier<Ipc>, BusError> {
    events
        .notifier_builder()
        .create()
        .map_err(|e| open_err(topic, "notifier", e))
}

/// The wake-up side of a subscriber.
fn listener(events: &Events, topic: &str) -> Result<Listener<Ipc>, BusError> {
    events
        .listener_builder()
        .create()
        .map_err(|e| open_err(topic, "listener", e))
}

/// Startup barrier of a source: waits until `count(topic)` reaches the wanted number for every
/// `(topic, wanted)`, so no subscriber misses the first frame. Sleeps 2 ms between looks (a
/// bounded startup wait, not a busy loop). Errors with [`BusError::NotReady`] after `timeout`,
/// [`BusError::Shutdown`] on Ctrl-C.
pub fn wait_for_subscribers(
    wanted: &[(String, usize)],
    timeout: Duration,
    mut count: impl FnMut(&str) -> Option<usize>,
) -> Result<(), BusError> {
    let start = Instant::now();
    for (topic, want) in wanted {
        loop {
            let have = count(topic).unwrap_or(*want);
            if have >= *want {
                break;
            }
            if shutdown::requested() {
                return Err(BusError::Shutdown);
            }
            if start.elapsed() > timeout {
                return Err(BusError::NotReady {
                    topic: topic.clone(),
                    have,
                    want: *want,
                    waited_ms: start.elapsed().as_millis() as u64,
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    Ok(())
}

fn open_err(
    topic: &str,
    what: &'static str,
    e: impl std::error::Error + Send + Sync + 'static,
) -> BusError {
    BusError::Open {
        topic: topic.to_string(),
        what,
        source: e.into(),
    }
}

mod sealed {
    pub trait Sealed {}
}

/// What a topic carries, as iceoryx2 sees it: [`Fixed`] messages or a [`Slice`] of `f32` with a
/// header. The topic, publisher and subscriber types are written once, generic over it
/// ([`TopicOf`], [`PublisherOf`], [`SubscriberOf`]); [`Topic`], [`Publisher`], [`Subscriber`]
/// and their `Slice*` twins name the two kinds. Sealed: these two are all the bus carries.
pub trait TopicKind: sealed::Sealed + 'static {
    /// The iceoryx2 payload: the message itself, or `[f32]`.
    type Payload: IceoryxSend + Debug + ?Sized + 'static;
    /// The iceoryx2 user header: [`Wire`], or [`SliceWire`] with the topic's header.
    type UserHeader: Debug + ZeroCopySend + Copy + Default + 'static;
    /// What a receive yields: a copy of the message, or a [`SliceSample`] read in place.
    type Received;

    /// The publisher's counter in `header`.
    #[doc(hidden)]
    fn count(header: &Self::UserHeader) -> u64;
    /// iceoryx2's `open_or_create`, which it writes once per kind.
    #[doc(hidden)]
    fn open_or_create(
        builder: ServiceBuilder<Self>,
    ) -> Result<Service<Self>, PublishSubscribeOpenOrCreateError>;
    /// iceoryx2's `receive`, which it writes once per kind.
    #[doc(hidden)]
    fn receive(port: &IoxSubscriber<Self>) -> Result<Option<IoxSample<Self>>, ReceiveError>;
    /// What a receive hands out for `sample`.
    #[doc(hidden)]
    fn received(sample: IoxSample<Self>) -> Self::Received;
}

type ServiceBuilder<K> = iceoryx2::service::builder::publish_subscribe::Builder<
    <K as TopicKind>::Payload,
    <K as TopicKind>::UserHeader,
    Ipc,
>;
type Service<K> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    Ipc,
    <K as TopicKind>::Payload,
    <K as TopicKind>::UserHeader,
>;
type IoxPublisher<K> = iceoryx2::port::publisher::Publisher<
    Ipc,
    <K as TopicKind>::Payload,
    <K as TopicKind>::UserHeader,
>;
type PublisherBuilder<'a, K> = iceoryx2::service::port_factory::publisher::PortFactoryPublisher<
    'a,
    Ipc,
    <K as TopicKind>::Payload,
    <K as TopicKind>::UserHeader,
>;
type IoxSubscriber<K> = iceoryx2::port::subscriber::Subscriber<
    Ipc,
    <K as TopicKind>::Payload,
    <K as TopicKind>::UserHeader,
>;
type IoxSample<K> =
    iceoryx2::sample::Sample<Ipc, <K as TopicKind>::Payload, <K as TopicKind>::UserHeader>;

/// The [`TopicKind`] of a topic of fixed-size messages `T` (never made: a name for the type system).
#[derive(Debug)]
pub struct Fixed<T>(std::marker::PhantomData<T>);

/// The [`TopicKind`] of a topic of `[f32]` payloads with the header `H` (never made).
#[derive(Debug)]
pub struct Slice<H>(std::marker::PhantomData<H>);

impl<T> sealed::Sealed for Fixed<T> {}
impl<H> sealed::Sealed for Slice<H> {}

impl<T: Debug + ZeroCopySend + Copy + 'static> TopicKind for Fixed<T> {
    type Payload = T;
    type UserHeader = Wire;
    type Received = T;

    fn count(header: &Wire) -> u64 {
        header.count
    }
    fn open_or_create(
        builder: ServiceBuilder<Self>,
    ) -> Result<Service<Self>, PublishSubscribeOpenOrCreateError> {
        builder.open_or_create()
    }
    fn receive(port: &IoxSubscriber<Self>) -> Result<Option<IoxSample<Self>>, ReceiveError> {
        port.receive()
    }
    fn received(sample: IoxSample<Self>) -> T {
        *sample.payload()
    }
}

impl<H: Debug + ZeroCopySend + Copy + Default + 'static> TopicKind for Slice<H> {
    type Payload = [f32];
    type UserHeader = SliceWire<H>;
    type Received = SliceSample<H>;

    fn count(header: &SliceWire<H>) -> u64 {
        header.count
    }
    fn open_or_create(
        builder: ServiceBuilder<Self>,
    ) -> Result<Service<Self>, PublishSubscribeOpenOrCreateError> {
        builder.open_or_create()
    }
    fn receive(port: &IoxSubscriber<Self>) -> Result<Option<IoxSample<Self>>, ReceiveError> {
        port.receive()
    }
    fn received(sample: IoxSample<Self>) -> SliceSample<H> {
        SliceSample { sample }
    }
}

/// A topic, from [`Bus::topic`] or [`Bus::slice_topic`]; makes its publishers and subscribers.
pub struct TopicOf<'b, K: TopicKind> {
    bus: &'b Bus,
    full: String,
    service: Service<K>,
    events: Events,
}

/// A fixed-size topic, from [`Bus::topic`].
pub type Topic<'b, T> = TopicOf<'b, Fixed<T>>;

/// A slice topic, from [`Bus::slice_topic`].
pub type SliceTopic<'b, H> = TopicOf<'b, Slice<H>>;

impl<K: TopicKind> TopicOf<'_, K> {
    /// Subscribers connected to this topic now (all processes).
    pub fn subscriber_count(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// A publisher made by `builder`, as the kind configures it, and its wake-up side.
    fn publisher_from(&self, builder: PublisherBuilder<'_, K>) -> Result<PublisherOf<K>, BusError> {
        let port = builder
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| open_err(&self.full, "publisher", e))?;
        let notifier = notifier(&self.events, &self.full)?;
        Ok(PublisherOf {
            port,
            notifier,
            topic: self.full.clone(),
            sent: std::cell::Cell::new(0),
        })
    }

    /// A subscriber on this topic.
    pub fn subscriber(&self) -> Result<SubscriberOf<K>, BusError> {
        let port = self
            .service
            .subscriber_builder()
            .buffer_size(self.bus.options.buffer)
            .create()
            .map_err(|e| open_err(&self.full, "subscriber", e))?;
        let listener = listener(&self.events, &self.full)?;
        Ok(SubscriberOf {
            port,
            listener,
            topic: self.full.clone(),
            spin: self.bus.options.spin,
            yield_for: self.bus.options.yield_for,
            yielding: YieldState::default(),
            losses: LossCounter::default(),
        })
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Topic<'_, T> {
    /// A publisher on this topic.
    pub fn publisher(&self) -> Result<Publisher<T>, BusError> {
        self.publisher_from(self.service.publisher_builder())
    }
}

impl<H: Debug + ZeroCopySend + Copy + Default + 'static> SliceTopic<'_, H> {
    /// A publisher for payloads of up to `max_len` values at first; longer ones make it allocate
    /// a larger shared-memory segment (power-of-two growth).
    pub fn publisher(&self, max_len: usize) -> Result<SlicePublisher<H>, BusError> {
        self.publisher_from(
            self.service
                .publisher_builder()
                .initial_max_slice_len(max_len.max(1))
                .allocation_strategy(AllocationStrategy::PowerOfTwo),
        )
    }
}

/// Publishes on a topic of kind `K` and wakes the subscribers.
pub struct PublisherOf<K: TopicKind> {
    port: IoxPublisher<K>,
    notifier: Notifier<Ipc>,
    topic: String,
    sent: std::cell::Cell<u64>,
}

/// Publishes fixed-size messages `T` and wakes the subscribers.
pub type Publisher<T> = PublisherOf<Fixed<T>>;

/// Publishes `[f32]` payloads with a header `H`.
pub type SlicePublisher<H> = PublisherOf<Slice<H>>;

impl<K: TopicKind> PublisherOf<K> {
    /// Full service name of the topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The counter for the next message's [`Wire`] header; counts that message as sent.
    fn next_count(&self) -> u64 {
        let count = self.sent.get();
        self.sent.set(count + 1);
        count
    }

    /// Delivers a written sample and wakes the subscribers. Returns how many it reached.
    fn deliver(
        &self,
        sample: iceoryx2::sample_mut::SampleMut<Ipc, K::Payload, K::UserHeader>,
    ) -> Result<usize, BusError> {
        let reached = sample.send().map_err(|e| send_err(&self.topic, e))?;
        self.notifier
            .notify()
            .map_err(|e| send_err(&self.topic, e))?;
        Ok(reached)
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Publisher<T> {
    /// Writes `msg` into shared memory, delivers it and wakes the subscribers. Returns how many
    /// subscribers it reached.
    pub fn send(&self, msg: &T) -> Result<usize, BusError> {
        let mut sample = self
            .port
            .loan_uninit()
            .map_err(|e| send_err(&self.topic, e))?;
        *sample.user_header_mut() = Wire {
            count: self.next_count(),
        };
        self.deliver(sample.write_payload(*msg))
    }
}

impl<H: Debug + ZeroCopySend + Copy + Default + 'static> SlicePublisher<H> {
    /// Sends `header` with `values`, written straight into shared memory; wakes the subscribers.
    pub fn send(&self, header: &H, values: &[f32]) -> Result<usize, BusError> {
        let mut sample = self
            .port
            .loan_slice_uninit(values.len())
            .map_err(|e| match e {
                iceoryx2::port::LoanError::ExceedsMaxLoanSize => BusError::TooLarge {
                    topic: self.topic.clone(),
                    len: values.len(),
                },
                e => send_err(&self.topic, e),
            })?;
        *sample.user_header_mut() = SliceWire {
            count: self.next_count(),
            header: *header,
        };
        self.deliver(sample.write_from_slice(values))
    }
}

fn send_err(topic: &str, e: impl std::error::Error + Send + Sync + 'static) -> BusError {
    BusError::Send {
        topic: topic.to_string(),
        source: e.into(),
    }
}

fn recv_err(topic: &str, e: impl std::error::Error + Send + Sync + 'static) -> BusError {
    BusError::Receive {
        topic: topic.to_string(),
        source: e.into(),
    }
}

/// Receives on a topic of kind `K`: fixed-size messages ([`Subscriber`]) or `[f32]` payloads with
/// a header ([`SliceSubscriber`]).
pub struct SubscriberOf<K: TopicKind> {
    port: IoxSubscriber<K>,
    listener: Listener<Ipc>,
    topic: String,
    spin: Duration,
    yield_for: Duration,
    yielding: YieldState,
    losses: LossCounter,
}

/// Receives fixed-size messages `T`.
pub type Subscriber<T> = SubscriberOf<Fixed<T>>;

/// Receives `[f32]` payloads with a header `H`.
pub type SliceSubscriber<H> = SubscriberOf<Slice<H>>;

/// A yield that returns later than this was preempted by another program's time slice (a
/// scheduler slice is ≥ 0.75 ms). Shorter stalls are the pipeline's own: the recorder's
/// compression bursts take a core for 0.1–0.5 ms, and at 100 µs they sent every node to the
/// blocking wait, which halved a recorded run's frame rate (BENCHMARKS.md, issue 24).
const PREEMPTED: Duration = Duration::from_micros(1000);
/// Waits that block at once after a preempted yield.
const BLOCK_AFTER_PREEMPTION: u32 = 256;

/// Whether a subscriber's waits yield now: after a preempted yield they block at once for
/// [`BLOCK_AFTER_PREEMPTION`] waits, then try yielding again.
#[derive(Debug, Default)]
struct YieldState {
    blocking_left: std::cell::Cell<u32>,
}

impl YieldState {
    /// True while waits should skip the yield (counts one down).
    fn skip(&self) -> bool {
        let left = self.blocking_left.get();
        if left > 0 {
            self.blocking_left.set(left - 1);
        }
        left > 0
    }

    fn preempted(&self) {
        self.blocking_left.set(BLOCK_AFTER_PREEMPTION);
    }
}

/// Looks with `ready` after each `sched_yield` while `more()` holds; `Ok(None)`: nothing came
/// (or a yield was preempted, which makes the next waits of `yielding` block at once).
fn yield_phase<R, E>(
    yielding: &YieldState,
    mut more: impl FnMut() -> bool,
    mut ready: impl FnMut() -> Result<Option<R>, E>,
) -> Result<Option<R>, E> {
    if yielding.skip() {
        return Ok(None);
    }
    while more() {
        if let Some(r) = ready()? {
            return Ok(Some(r));
        }
        let before = Instant::now();
        std::thread::yield_now();
        if before.elapsed() > PREEMPTED {
            // Another program had the core for a time slice: the machine is busy with more
            // than this pipeline, where a yield waits for whole slices and a blocked waiter
            // is woken sooner. Block now, and for the next waits.
            yielding.preempted();
            break;
        }
    }
    Ok(None)
}

/// The yield phase of a subscriber's receive, for a waiter that is not one subscriber: the
/// bridge waits on several subscribers at once (a `WaitSet`) and on a thread's channel, and
/// yields before it blocks on them by the same rule as [`SubscriberOf::recv`] — look, yield,
/// look again, for up to [`BusOptions::yield_for`]; after a yield preempted by another program
/// (> 1 ms) the next 256 phases end at once, so the waiter blocks.
#[derive(Debug, Default)]
pub struct YieldPhase {
    state: YieldState,
}

impl YieldPhase {
    /// Calls `ready` until it returns `Some`, then after each `sched_yield` for up to
    /// `yield_for` or until shutdown is requested. `Ok(None)`: nothing came; block now.
    /// A zero `yield_for` looks once.
    pub fn run<R, E>(
        &self,
        yield_for: Duration,
        mut ready: impl FnMut() -> Result<Option<R>, E>,
    ) -> Result<Option<R>, E> {
        if let Some(r) = ready()? {
            return Ok(Some(r));
        }
        if yield_for.is_zero() {
            return Ok(None);
        }
        let start = Instant::now();
        yield_phase(
            &self.state,
            || start.elapsed() < yield_for && !shutdown::requested(),
            ready,
        )
    }
}

/// Blocks on `listener` until `ready()` yields, `deadline` passes, or shutdown is requested.
/// Spins for `spin` first, then looks again after each `sched_yield` for `yield_for`.
/// `timed_wait` consumes pending notifications, so a stale one (for a sample already taken)
/// costs one extra pass, never a busy loop; a sample sent between the check and the wait
/// leaves its notification pending, so the wait returns at once (no lost wake-up).
/// No separate drain call: it cost two syscalls per message (bus/BENCHMARKS.md).
fn wait_on<R>(
    topic: &str,
    listener: &Listener<Ipc>,
    (spin, yield_for): (Duration, Duration),
    yielding: &YieldState,
    deadline: Option<Duration>,
    mut ready: impl FnMut() -> Result<Option<R>, BusError>,
) -> Result<R, BusError> {
    if let Some(r) = ready()? {
        return Ok(r);
    }
    let start = Instant::now();
    let polled = |phase: Duration| {
        let bound = deadline.map_or(phase, |d| d.min(phase));
        start.elapsed() < bound && !shutdown::requested()
    };
    if !spin.is_zero() {
        while polled(spin) {
            if let Some(r) = ready()? {
                return Ok(r);
            }
            std::hint::spin_loop();
        }
    }
    if !yield_for.is_zero() {
        if let Some(r) = yield_phase(yielding, || polled(spin + yield_for), &mut ready)? {
            return Ok(r);
        }
    }
    loop {
        if shutdown::requested() {
            return Err(BusError::Shutdown);
        }
        let mut slice = SHUTDOWN_POLL;
        if let Some(d) = deadline {
            let spent = start.elapsed();
            if spent >= d {
                return Err(BusError::Timeout {
                    topic: topic.to_string(),
                    timeout_ms: d.as_millis() as u64,
                });
            }
            slice = slice.min(d - spent);
        }
        match listener.timed_wait(|_| {}, slice) {
            Ok(_) => {}
            // A signal (SIGTERM/SIGINT) woke the wait: look at the shutdown flag again.
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(recv_err(topic, e)),
        }
        if let Some(r) = ready()? {
            return Ok(r);
        }
    }
}

impl<K: TopicKind> SubscriberOf<K> {
    /// The next message (a [`SliceSample`] on a slice topic), if one is waiting. Never blocks.
    pub fn try_recv(&self) -> Result<Option<K::Received>, BusError> {
        match K::receive(&self.port) {
            Ok(Some(sample)) => {
                self.losses.saw(
                    sample.header().publisher_id().value(),
                    K::count(sample.user_header()),
                );
                Ok(Some(K::received(sample)))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(recv_err(&self.topic, e)),
        }
    }

    /// The next message, waiting for it (spin, yield, then block) at most `deadline` (`None`:
    /// until shutdown). Errors with [`BusError::Shutdown`] or [`BusError::Timeout`].
    pub fn recv(&self, deadline: Option<Duration>) -> Result<K::Received, BusError> {
        wait_on(
            &self.topic,
            &self.listener,
            (self.spin, self.yield_for),
            &self.yielding,
            deadline,
            || self.try_recv(),
        )
    }

    /// The wake-up listener, to attach this subscriber to an iceoryx2 `WaitSet`.
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Full service name of the topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Samples this subscriber lost so far: overwritten in its full buffer before it took them
    /// (counted from each publisher's first sample it took, or from the publisher's start after
    /// [`Self::count_losses_from_start`]).
    pub fn lost(&self) -> u64 {
        self.losses.lost.get()
    }

    /// Declares that this subscriber existed before any publisher of its topic sent (a startup
    /// barrier made sure of it), so samples a publisher sent before the first one taken were
    /// lost too.
    pub fn count_losses_from_start(&self) {
        self.losses.from_start.set(true);
    }
}

/// A received slice sample: the header and the values, read in place from shared memory.
pub struct SliceSample<H: Debug + ZeroCopySend + Copy + Default + 'static> {
    sample: iceoryx2::sample::Sample<Ipc, [f32], SliceWire<H>>,
}

impl<H: Debug + ZeroCopySend + Copy + Default + 'static> SliceSample<H> {
    /// The header.
    pub fn header(&self) -> &H {
        &self.sample.user_header().header
    }
    /// The values.
    pub fn values(&self) -> &[f32] {
        self.sample.payload()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{topics, EpisodeEvent};

    #[test]
    fn a_preempted_yield_blocks_the_next_waits_then_yields_again() {
        let y = YieldState::default();
        assert!(!y.skip(), "yields at first");
        y.preempted();
        for _ in 0..BLOCK_AFTER_PREEMPTION {
            assert!(y.skip());
        }
        assert!(!y.skip(), "and yields again after them");
    }

    /// A phase takes what another thread makes ready while it yields, ends with `None` after
    /// its time when nothing comes, and looks only once with a zero time.
    #[test]
    fn a_yield_phase_takes_what_comes_while_it_yields_and_ends_in_time() {
        let phase = YieldPhase::default();
        let flag = std::sync::atomic::AtomicBool::new(false);
        let look = || Ok::<_, ()>(flag.load(std::sync::atomic::Ordering::SeqCst).then_some(()));
        std::thread::scope(|s| {
            s.spawn(|| {
                std::thread::sleep(Duration::from_millis(5));
                flag.store(true, std::sync::atomic::Ordering::SeqCst);
            });
            // Preempted yields on a loaded machine end the phase early: look again then.
            let start = Instant::now();
            while phase.run(Duration::from_secs(5), look) != Ok(Some(())) {
                assert!(
                    start.elapsed() < Duration::from_secs(10),
                    "never saw the flag"
                );
            }
        });
        flag.store(false, std::sync::atomic::Ordering::SeqCst);
        let start = Instant::now();
        assert_eq!(phase.run(Duration::from_millis(20), look), Ok(None));
        assert!(start.elapsed() < Duration::from_secs(5));
        let mut looks = 0;
        let counted = phase.run(Duration::ZERO, || {
            looks += 1;
            Ok::<Option<()>, ()>(None)
        });
        assert_eq!((counted, looks), (Ok(None), 1));
    }

    /// A message sent from another thread while the receiver yields, while it blocks after
    /// the yield phase, and none at all: taken, taken, a timeout in time.
    #[test]
    fn a_yielding_receive_takes_what_comes_during_and_after_the_yield_and_times_out() {
        let options = BusOptions {
            yield_for: Duration::from_millis(20),
            ..Default::default()
        };
        let name = format!("t{}-yield", std::process::id());
        let bus = Bus::with_options(&name, "test", options).unwrap();
        let topic = bus.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
        let sub = topic.subscriber().unwrap();
        std::thread::scope(|s| {
            // The sender stays until its sample is taken: a publisher's samples go with it.
            let send = |seq, after, taken: std::sync::mpsc::Receiver<()>| {
                let bus = Bus::open(&name, &format!("sender{seq}")).unwrap();
                let p = bus.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
                let p = p.publisher().unwrap();
                std::thread::sleep(after);
                p.send(&EpisodeEvent {
                    seq,
                    ..Default::default()
                })
                .unwrap();
                let _ = taken.recv();
            };
            for (seq, after) in [(1, 5), (2, 60)] {
                let (done, taken) = std::sync::mpsc::channel();
                s.spawn(move || send(seq, Duration::from_millis(after), taken));
                assert_eq!(sub.recv(Some(Duration::from_secs(5))).unwrap().seq, seq);
                done.send(()).unwrap();
            }
        });
        let t = Instant::now();
        match sub.recv(Some(Duration::from_millis(5))) {
            Err(BusError::Timeout { .. }) => {}
            other => panic!("{other:?}"),
        }
        assert!(
            t.elapsed() < Duration::from_millis(500),
            "{:?}",
            t.elapsed()
        );
    }
}
