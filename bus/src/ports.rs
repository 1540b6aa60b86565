//! Publishers and subscribers of a topic chosen at run time ([`Channel`]), for tools that handle
//! any topic (the recorder, replay, `engram echo`): written once, generic over
//! [`Topic`], so none of them lists the topics.
//!
//! ```no_run
//! use engram_bus::schema::Channel;
//! use engram_bus::{AnySubscriber, Bus};
//! # fn main() -> Result<(), engram_bus::BusError> {
//! let bus = Bus::open("demo", "echo")?;
//! let sub = AnySubscriber::open(&bus, Channel::Motor)?;
//! let m = sub.recv(None)?;
//! println!("{}", m.debug_line());
//! # Ok(())
//! # }
//! ```

use std::time::Duration;

use iceoryx2::port::listener::Listener;

use crate::channel::{Bus, Ipc, Publisher, SlicePublisher, SliceSubscriber, Subscriber};
use crate::messages::EpisodeKind;
use crate::schema::{self, Channel, Message, SchemaError, Topic, TopicFn};
use crate::BusError;

/// One sample taken by [`AnySubscriber::try_recv_encoded`].
#[derive(Debug)]
pub struct Encoded {
    /// Frame number of the message.
    pub seq: u64,
    /// Its stamp, ns.
    pub stamp_ns: u64,
    /// The kind of an `episode` message (`None` on other topics).
    pub episode_kind: Option<EpisodeKind>,
    /// Whether the CDR encoding succeeded (the bytes are in the caller's buffer).
    pub cdr: Result<(), SchemaError>,
}

/// A subscriber on a topic chosen at run time.
pub struct AnySubscriber {
    channel: Channel,
    port: Box<dyn ErasedSubscriber>,
}

impl AnySubscriber {
    /// Subscribes to `channel` on `bus`.
    pub fn open(bus: &Bus, channel: Channel) -> Result<Self, BusError> {
        struct Open<'a>(&'a Bus);
        impl TopicFn for Open<'_> {
            type Output = Result<Box<dyn ErasedSubscriber>, BusError>;
            fn call<T: Topic>(self) -> Self::Output {
                let name = T::CHANNEL.name();
                Ok(if T::PAYLOAD.is_some() {
                    Box::new(self.0.slice_topic::<T>(name)?.subscriber()?)
                } else {
                    Box::new(self.0.topic::<T>(name)?.subscriber()?)
                })
            }
        }
        Ok(AnySubscriber {
            channel,
            port: channel.dispatch(Open(bus))?,
        })
    }

    /// The topic.
    pub fn channel(&self) -> Channel {
        self.channel
    }

    /// Takes one waiting sample, if any, and appends its CDR encoding to `buf` straight from
    /// shared memory (no decoded copy).
    pub fn try_recv_encoded(&self, buf: &mut Vec<u8>) -> Result<Option<Encoded>, BusError> {
        self.port.try_recv_encoded(buf)
    }

    /// Takes one waiting sample, if any.
    pub fn try_recv(&self) -> Result<Option<Message>, BusError> {
        self.port.try_recv()
    }

    /// Waits for the next sample (until `deadline`, or forever).
    pub fn recv(&self, deadline: Option<Duration>) -> Result<Message, BusError> {
        self.port.recv(deadline)
    }

    /// The wake-up listener, to wait on several subscribers at once.
    pub fn listener(&self) -> &Listener<Ipc> {
        self.port.listener()
    }

    /// Messages the bus dropped before this subscriber took them.
    pub fn lost(&self) -> u64 {
        self.port.lost()
    }

    /// See [`Subscriber::count_losses_from_start`].
    pub fn count_losses_from_start(&self) {
        self.port.count_losses_from_start()
    }
}

/// Subscribers `channel` has on `bus` now (a topic chosen at run time, as a startup barrier
/// counts them).
pub fn subscriber_count(bus: &Bus, channel: Channel) -> Result<usize, BusError> {
    struct Count<'a>(&'a Bus);
    impl TopicFn for Count<'_> {
        type Output = Result<usize, BusError>;
        fn call<T: Topic>(self) -> Self::Output {
            let name = T::CHANNEL.name();
            Ok(if T::PAYLOAD.is_some() {
                self.0.slice_topic::<T>(name)?.subscriber_count()
            } else {
                self.0.topic::<T>(name)?.subscriber_count()
            })
        }
    }
    channel.dispatch(Count(bus))
}

trait ErasedSubscriber {
    fn try_recv_encoded(&self, buf: &mut Vec<u8>) -> Result<Option<Encoded>, BusError>;
    fn try_recv(&self) -> Result<Option<Message>, BusError>;
    fn recv(&self, deadline: Option<Duration>) -> Result<Message, BusError>;
    fn listener(&self) -> &Listener<Ipc>;
    fn lost(&self) -> u64;
    fn count_losses_from_start(&self);
}

fn encoded<T: Topic>(msg: &T, payload: &[f32], buf: &mut Vec<u8>) -> Encoded {
    Encoded {
        seq: msg.seq(),
        stamp_ns: msg.stamp_ns(),
        episode_kind: msg.episode_kind(),
        cdr: schema::encode(msg, payload, buf),
    }
}

impl<T: Topic> ErasedSubscriber for Subscriber<T> {
    fn try_recv_encoded(&self, buf: &mut Vec<u8>) -> Result<Option<Encoded>, BusError> {
        Ok(Subscriber::try_recv(self)?.map(|m| encoded(&m, &[], buf)))
    }
    fn try_recv(&self) -> Result<Option<Message>, BusError> {
        Ok(Subscriber::try_recv(self)?.map(|m| m.into_message(Vec::new())))
    }
    fn recv(&self, deadline: Option<Duration>) -> Result<Message, BusError> {
        Ok(Subscriber::recv(self, deadline)?.into_message(Vec::new()))
    }
    fn listener(&self) -> &Listener<Ipc> {
        Subscriber::listener(self)
    }
    fn lost(&self) -> u64 {
        Subscriber::lost(self)
    }
    fn count_losses_from_start(&self) {
        Subscriber::count_losses_from_start(self)
    }
}

impl<T: Topic> ErasedSubscriber for SliceSubscriber<T> {
    fn try_recv_encoded(&self, buf: &mut Vec<u8>) -> Result<Option<Encoded>, BusError> {
        Ok(SliceSubscriber::try_recv(self)?.map(|s| encoded(s.header(), s.values(), buf)))
    }
    fn try_recv(&self) -> Result<Option<Message>, BusError> {
        Ok(SliceSubscriber::try_recv(self)?.map(|s| s.header().into_message(s.values().to_vec())))
    }
    fn recv(&self, deadline: Option<Duration>) -> Result<Message, BusError> {
        let s = SliceSubscriber::recv(self, deadline)?;
        Ok(s.header().into_message(s.values().to_vec()))
    }
    fn listener(&self) -> &Listener<Ipc> {
        SliceSubscriber::listener(self)
    }
    fn lost(&self) -> u64 {
        SliceSubscriber::lost(self)
    }
    fn count_losses_from_start(&self) {
        SliceSubscriber::count_losses_from_start(self)
    }
}

/// A publisher on a topic chosen at run time.
pub struct AnyPublisher {
    channel: Channel,
    port: Box<dyn ErasedPublisher>,
}

impl AnyPublisher {
    /// A publisher on `channel`; a slice topic's first shared-memory segment holds payloads of
    /// `max_len` values (longer ones grow it).
    pub fn open(bus: &Bus, channel: Channel, max_len: usize) -> Result<Self, BusError> {
        struct Open<'a>(&'a Bus, usize);
        impl TopicFn for Open<'_> {
            type Output = Result<Box<dyn ErasedPublisher>, BusError>;
            fn call<T: Topic>(self) -> Self::Output {
                let name = T::CHANNEL.name();
                Ok(if T::PAYLOAD.is_some() {
                    Box::new(self.0.slice_topic::<T>(name)?.publisher(self.1)?)
                } else {
                    Box::new(self.0.topic::<T>(name)?.publisher()?)
                })
            }
        }
        Ok(AnyPublisher {
            channel,
            port: channel.dispatch(Open(bus, max_len))?,
        })
    }

    /// The topic.
    pub fn channel(&self) -> Channel {
        self.channel
    }

    /// Publishes `m`; returns how many subscribers it reached. A message of another topic is
    /// refused ([`BusError::WrongTopic`]).
    pub fn send(&self, m: &Message) -> Result<usize, BusError> {
        self.port.send(m).unwrap_or_else(|| {
            Err(BusError::WrongTopic {
                topic: self.channel.name(),
                got: m.topic().name(),
            })
        })
    }
}

trait ErasedPublisher {
    /// `None` when `m` is not of this topic.
    fn send(&self, m: &Message) -> Option<Result<usize, BusError>>;
}

impl<T: Topic> ErasedPublisher for Publisher<T> {
    fn send(&self, m: &Message) -> Option<Result<usize, BusError>> {
        T::view(m).map(|(msg, _)| Publisher::send(self, msg))
    }
}

impl<T: Topic> ErasedPublisher for SlicePublisher<T> {
    fn send(&self, m: &Message) -> Option<Result<usize, BusError>> {
        T::view(m).map(|(header, values)| SlicePublisher::send(self, header, values))
    }
}
