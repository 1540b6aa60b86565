//! [`Robot`]: the host side of the protocol over a [`Link`] — connect, hello, frames in,
//! commands out — that survives the link: when the port closes or the socket resets, it says so
//! and reconnects with exponential backoff, checking that the robot that answers announces the
//! same sensor layout.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::decoder::{DecodeCounters, Decoder};
use crate::link::{Endpoint, Link, ReadOutcome};
use crate::lock::PortLock;
use crate::protocol::{Hello, Message, MotorCommand, RobotDecision, SensorFrame};
use crate::SerialError;

/// How the host side talks to the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotOptions {
    /// Longest wait for the hello after a connect; the connect is repeated every 250 ms
    /// meanwhile. Default 3 s.
    pub hello_timeout: Duration,
    /// First wait before a reconnect; it doubles per failed attempt. Default 100 ms.
    pub backoff_min: Duration,
    /// Longest wait between reconnect attempts. Default 2 s.
    pub backoff_max: Duration,
    /// No byte for this long means the link is dead, even if the OS has not noticed (a robot
    /// on Wi-Fi out of range). Default 2 s.
    pub silence_timeout: Duration,
}

impl Default for RobotOptions {
    fn default() -> Self {
        Self {
            hello_timeout: Duration::from_secs(3),
            backoff_min: Duration::from_millis(100),
            backoff_max: Duration::from_secs(2),
            silence_timeout: Duration::from_secs(2),
        }
    }
}

/// What happened on the link, for the node's report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkCounters {
    /// Successful connects (hello received), the first included.
    pub connects: u64,
    /// Times the link was lost after a connect.
    pub disconnects: u64,
    /// Connect attempts that failed (port absent, refused, no hello).
    pub failed_attempts: u64,
    /// Sensor frames passed on.
    pub frames: u64,
    /// Frames skipped because their value count differs from the announced layout, or
    /// because the robot announced another layout (a sensor count changing mid-run).
    pub layout_mismatch: u64,
    /// Hellos with another layout than the pipeline's.
    pub layout_changes: u64,
    /// Frames that came before the hello of their connection (left over from before).
    pub before_hello: u64,
    /// Messages a robot must not send (connect, motor, stop, episode), and acknowledgements
    /// of an episode not asked for.
    pub unexpected: u64,
    /// Frames that came between an episode reset's request and its acknowledgement: of the
    /// episode before, never passed on as the new one's.
    pub before_ack: u64,
    /// Episode resets acknowledged.
    pub acks: u64,
    /// A self-driving robot's decisions taken with their frame ([`Robot::decision_for`]).
    pub decisions: u64,
    /// Decisions not taken with their frame: of a frame before an episode's ack, out of
    /// order, or read by a host that drives the robot itself.
    pub decisions_skipped: u64,
}

/// A link event the caller may want to say out loud.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// Connected; the robot's hello.
    Connected(Hello),
    /// The link was lost; the reason.
    Lost(String),
    /// A connect attempt failed; the reason and the wait before the next.
    RetryIn(String, Duration),
    /// The robot announced another layout than the pipeline's: its frames are skipped.
    LayoutChanged(String),
}

/// The host end of a robot connection.
#[derive(Debug)]
pub struct Robot {
    endpoint: Endpoint,
    options: RobotOptions,
    link: Option<Link>,
    decoder: Decoder,
    pending: std::collections::VecDeque<Message>,
    expected: Option<Hello>,
    /// The hello of this connection matches `expected`: its frames pass.
    layout_ok: bool,
    next_attempt: Instant,
    backoff: Duration,
    last_byte: Instant,
    counters: LinkCounters,
    events: Vec<LinkEvent>,
    /// The claim on the port, from the first connect (or [`Robot::claim`]) to the drop: held
    /// across reconnects, so no other pipeline takes the robot meanwhile.
    lock: Option<PortLock>,
    /// The episode reset asked for and not yet acknowledged, and when it was last sent.
    reset: Option<(u32, Option<Instant>)>,
    /// The robot drives itself: frames before an ack get no motors-off answer.
    drives_itself: bool,
}

/// How often an unacknowledged episode reset is sent again (as the connect is).
const RESEND: Duration = Duration::from_millis(250);

impl Robot {
    /// A robot at `endpoint`, not yet connected. With `expected` set, a hello with another
    /// layout is refused (its frames are counted and skipped); without, the first hello sets it.
    pub fn new(endpoint: Endpoint, options: RobotOptions, expected: Option<Hello>) -> Self {
        let now = Instant::now();
        Self {
            backoff: options.backoff_min,
            endpoint,
            options,
            link: None,
            decoder: Decoder::new(),
            pending: Default::default(),
            expected,
            layout_ok: false,
            next_attempt: now,
            last_byte: now,
            counters: LinkCounters::default(),
            events: Vec::new(),
            lock: None,
            reset: None,
            drives_itself: false,
        }
    }

    /// The robot drives itself (its policy on board): no motor command is ever sent to it,
    /// not even the motors-off answer to a frame before an episode's ack.
    pub fn drives_itself(&mut self) {
        self.drives_itself = true;
    }

    /// Claims the robot for `owner` (e.g. `pipeline tmaze`) until this `Robot` is dropped
    /// ([`PortLock`]); a robot another owner holds is [`SerialError::InUse`]. Without a claim,
    /// the first connect claims it for `pid <pid>`, and a robot in use is then a failed
    /// attempt, retried: a source node claims first, so a second pipeline is refused at once.
    pub fn claim(&mut self, owner: &str) -> Result<(), SerialError> {
        if self.lock.is_none() {
            self.lock = Some(PortLock::acquire(&self.endpoint, owner)?);
        }
        Ok(())
    }

    /// Connects once and returns the hello, or the reason it failed (for `engram run`, which
    /// asks the robot for its layout before it starts the pipeline).
    pub fn probe(endpoint: &Endpoint, options: &RobotOptions) -> Result<Hello, SerialError> {
        let mut r = Robot::new(endpoint.clone(), options.clone(), None);
        // A pipeline that holds the robot, even mid-reconnect, keeps it.
        r.claim("engram asking for the robot's layout")?;
        r.connect()?;
        if let Some(mut link) = r.link.take() {
            let _ = link.write_all(&Message::Stop.to_wire());
        }
        Ok(r.expected.expect("a connect sets the layout"))
    }

    /// The layout of the pipeline (the first hello's, or the expected one).
    pub fn layout(&self) -> Option<&Hello> {
        self.expected.as_ref()
    }

    /// Connected now.
    pub fn is_connected(&self) -> bool {
        self.link.is_some()
    }

    /// The endpoint.
    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }

    /// Link and decoder counters.
    pub fn counters(&self) -> (LinkCounters, DecodeCounters) {
        (self.counters, *self.decoder.counters())
    }

    /// Link events since the last call (connects, losses, retries).
    pub fn take_events(&mut self) -> Vec<LinkEvent> {
        std::mem::take(&mut self.events)
    }

    fn connect(&mut self) -> Result<(), SerialError> {
        self.claim(&format!("pid {}", std::process::id()))?;
        if let Some(lock) = &mut self.lock {
            // The device the port named before may be another robot's by now.
            lock.refresh(&self.endpoint)?;
        }
        let mut link = Link::open(&self.endpoint, self.options.hello_timeout)?;
        self.decoder.reset();
        self.pending.clear();
        let start = Instant::now();
        let before = *self.decoder.counters();
        let mut last_connect: Option<Instant> = None;
        let mut buf = [0u8; 4096];
        let mut msgs = Vec::new();
        loop {
            if last_connect.is_none_or(|t| t.elapsed() >= RESEND) {
                link.write_all(&Message::Connect.to_wire())?;
                // An old robot answers this one with its hello: refused by name, not silence.
                link.write_all(&Message::previous_version_connect())?;
                last_connect = Some(Instant::now());
            }
            let left = self.options.hello_timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                let c = self.decoder.counters();
                return Err(SerialError::NoHello {
                    endpoint: self.endpoint.to_string(),
                    timeout_ms: self.options.hello_timeout.as_millis() as u64,
                    wrong_version: c.wrong_version - before.wrong_version,
                    last_version: c.last_wrong_version,
                    garbage_bytes: c.garbage_bytes - before.garbage_bytes,
                });
            }
            if let ReadOutcome::Data(n) =
                link.read(&mut buf, left.min(Duration::from_millis(50)))?
            {
                self.decoder.push(&buf[..n], &mut msgs);
            }
            let mut hello = None;
            for m in msgs.drain(..) {
                match (m, hello.is_some()) {
                    (Message::Hello(h), false) => hello = Some(h),
                    (Message::Sensors(_), false) => self.counters.before_hello += 1,
                    (m, true) => self.pending.push_back(m),
                    (_, false) => self.counters.unexpected += 1,
                }
            }
            if let Some(h) = hello {
                self.accept_hello(h);
                self.link = Some(link);
                self.last_byte = Instant::now();
                self.counters.connects += 1;
                self.backoff = self.options.backoff_min;
                // A reset the lost link may have swallowed goes out again at once.
                if let Some((_, sent)) = &mut self.reset {
                    *sent = None;
                }
                return Ok(());
            }
        }
    }

    fn accept_hello(&mut self, h: Hello) {
        match &self.expected {
            None => {
                self.expected = Some(h.clone());
                self.layout_ok = true;
            }
            Some(e) if e.sensors == h.sensors => self.layout_ok = true,
            Some(e) => {
                self.layout_ok = false;
                self.counters.layout_changes += 1;
                let err = SerialError::LayoutChanged {
                    endpoint: self.endpoint.to_string(),
                    expected: e.len(),
                    expected_names: names(e),
                    got: h.len(),
                    got_names: names(&h),
                };
                self.events.push(LinkEvent::LayoutChanged(err.to_string()));
            }
        }
        self.events.push(LinkEvent::Connected(h));
    }

    fn lose(&mut self, reason: String) {
        if self.link.take().is_some() {
            if let Some(lock) = &mut self.lock {
                lock.let_go_of_devices();
            }
            self.counters.disconnects += 1;
            self.events.push(LinkEvent::Lost(reason));
        }
        self.next_attempt = Instant::now() + self.backoff;
    }

    /// The next sensor frame of the announced layout, waiting at most `wait`; `None` when none
    /// came (or the link is down and being reconnected: see [`Robot::take_events`]).
    pub fn next_frame(&mut self, wait: Duration) -> Option<SensorFrame> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 4096];
        let mut msgs = Vec::new();
        loop {
            while let Some(m) = self.pending.pop_front() {
                match m {
                    // Sent before the robot took the reset: the episode before's. Answered with
                    // the motors off, so a robot that waits for each answer goes on at once.
                    Message::Sensors(f) if self.reset.is_some() => {
                        self.counters.before_ack += 1;
                        if !self.drives_itself {
                            self.command(MotorCommand::off(f.seq));
                        }
                    }
                    Message::EpisodeAck { episode }
                        if self.reset.is_some_and(|(e, _)| e == episode) =>
                    {
                        self.reset = None;
                        self.counters.acks += 1;
                    }
                    Message::Sensors(f)
                        if self.layout_ok
                            && self
                                .expected
                                .as_ref()
                                .is_some_and(|e| e.len() == f.values.len()) =>
                    {
                        self.counters.frames += 1;
                        return Some(f);
                    }
                    Message::Sensors(_) => self.counters.layout_mismatch += 1,
                    Message::Decision(_) => self.counters.decisions_skipped += 1,
                    // A robot that restarted announces itself again.
                    Message::Hello(h) => self.accept_hello(h),
                    _ => self.counters.unexpected += 1,
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            if self.link.is_none() {
                if now < self.next_attempt {
                    std::thread::sleep((self.next_attempt - now).min(deadline - now));
                    continue;
                }
                match self.connect() {
                    Ok(()) => continue,
                    Err(e) => {
                        self.counters.failed_attempts += 1;
                        self.backoff = (self.backoff * 2).min(self.options.backoff_max);
                        self.next_attempt = Instant::now() + self.backoff;
                        self.events
                            .push(LinkEvent::RetryIn(e.to_string(), self.backoff));
                        continue;
                    }
                }
            }
            if let Some((episode, sent)) = self.reset {
                if sent.is_none_or(|t| t.elapsed() >= RESEND) {
                    self.reset = Some((episode, Some(Instant::now())));
                    if !self.send(&Message::Episode { episode }) {
                        continue;
                    }
                }
            }
            let link = self.link.as_mut().expect("connected");
            let wait = match self.reset {
                Some(_) => (deadline - now).min(RESEND),
                None => deadline - now,
            };
            match link.read(&mut buf, wait) {
                Ok(ReadOutcome::Data(n)) => {
                    self.last_byte = Instant::now();
                    self.decoder.push(&buf[..n], &mut msgs);
                    self.pending.extend(msgs.drain(..));
                }
                Ok(ReadOutcome::Timeout) => {
                    if self.last_byte.elapsed() > self.options.silence_timeout {
                        let ms = self.options.silence_timeout.as_millis();
                        self.lose(format!("no byte from the robot for {ms} ms"));
                    }
                }
                Err(e) => self.lose(e.to_string()),
            }
        }
    }

    /// The decision a self-driving robot sent right after its frame `seq` (the frame
    /// [`Robot::next_frame`] just gave), waiting at most `wait` for it; `None` when the next
    /// message is something else (the robot sent none) or none came in time.
    pub fn decision_for(&mut self, seq: u32, wait: Duration) -> Option<RobotDecision> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 4096];
        let mut msgs = Vec::new();
        loop {
            match self.pending.front() {
                Some(Message::Decision(d)) if d.seq == seq => {
                    let d = *d;
                    self.pending.pop_front();
                    self.counters.decisions += 1;
                    return Some(d);
                }
                // Another message first: the robot sent no decision for it.
                Some(_) => return None,
                None => {}
            }
            let now = Instant::now();
            let link = self.link.as_mut()?;
            if now >= deadline {
                return None;
            }
            match link.read(&mut buf, deadline - now) {
                Ok(ReadOutcome::Data(n)) => {
                    self.last_byte = Instant::now();
                    self.decoder.push(&buf[..n], &mut msgs);
                    self.pending.extend(msgs.drain(..));
                }
                Ok(ReadOutcome::Timeout) => return None,
                Err(e) => {
                    self.lose(e.to_string());
                    return None;
                }
            }
        }
    }

    /// Sends `msg` if connected; a failed write drops the link (it reconnects on the next
    /// [`Robot::next_frame`]). Returns whether it went out.
    pub fn send(&mut self, msg: &Message) -> bool {
        let Some(link) = self.link.as_mut() else {
            return false;
        };
        match link.write_all(&msg.to_wire()) {
            Ok(()) => true,
            Err(e) => {
                self.lose(e.to_string());
                false
            }
        }
    }

    /// Asks the robot to begin `episode` (it was put back at the start): the request goes out
    /// now and every 250 ms until the robot acknowledges it, also across a reconnect; until
    /// then [`Robot::next_frame`] passes no frame (they are the episode before's: counted as
    /// [`LinkCounters::before_ack`]).
    pub fn begin_episode(&mut self, episode: u32) {
        self.reset = Some((episode, None));
    }

    /// An episode reset is asked for and not yet acknowledged.
    pub fn resetting(&self) -> bool {
        self.reset.is_some()
    }

    /// Sends wheel speeds answering robot frame `seq`.
    pub fn command(&mut self, command: MotorCommand) -> bool {
        self.send(&Message::Motor(command))
    }
}

fn names(h: &Hello) -> String {
    h.sensors
        .iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}
