//! The recorder's part of the lockstep frame protocol.
//!
//! In lockstep a frame k ends with the executor's `motor` k; every other message of frame k was
//! published before it (the executor waited for them). The recorder acknowledges k on
//! [`topics::RECORDED`] once it has taken `motor` k off the bus *and* drained every other
//! channel after that, so it holds all of frame k. The source waits for that acknowledgement
//! ([`RecorderGate::wait`]) before it publishes the episode end of frame k and frame k + 1.
//! No channel can then hold more than two unread messages for the recorder (an episode's `End`
//! and the next `Start`), far below any buffer: a slow recorder slows the run, it cannot lose a
//! message.

use std::time::{Duration, Instant};

use crate::{topics, Bus, BusError, Publisher, RecordedUpTo, Subscriber};

/// The source's side: waits for the recorder's acknowledgement of a frame.
pub struct RecorderGate {
    sub: Subscriber<RecordedUpTo>,
    acked: Option<u64>,
}

impl RecorderGate {
    /// Subscribes to the recorder's acknowledgements on `bus`.
    pub fn open(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            sub: bus.topic::<RecordedUpTo>(topics::RECORDED)?.subscriber()?,
            acked: None,
        })
    }

    /// Returns once the recorder acknowledged frame `seq` (or a later one). Errors with
    /// [`BusError::RecorderStalled`] after `timeout`, [`BusError::Shutdown`] on Ctrl-C.
    pub fn wait(&mut self, seq: u64, timeout: Duration) -> Result<(), BusError> {
        let start = Instant::now();
        while self.acked.is_none_or(|a| a < seq) {
            let left = timeout.saturating_sub(start.elapsed());
            match self.sub.recv(Some(left)) {
                Ok(ack) => self.acked = Some(self.acked.map_or(ack.seq, |a| a.max(ack.seq))),
                Err(BusError::Timeout { .. }) => {
                    return Err(BusError::RecorderStalled {
                        seq,
                        timeout_ms: timeout.as_millis() as u64,
                    })
                }
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

/// The recorder's side: publishes acknowledgements, each only once and in increasing order.
pub struct RecorderAck {
    publisher: Publisher<RecordedUpTo>,
    last: Option<u64>,
}

impl RecorderAck {
    /// A publisher of acknowledgements on `bus`.
    pub fn open(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            publisher: bus.topic::<RecordedUpTo>(topics::RECORDED)?.publisher()?,
            last: None,
        })
    }

    /// Acknowledges every frame up to `seq`; `messages` is the count taken off the bus so far.
    /// Does nothing when `seq` was acknowledged already.
    pub fn ack(&mut self, seq: u64, messages: u64) -> Result<(), BusError> {
        if self.last.is_some_and(|l| l >= seq) {
            return Ok(());
        }
        self.publisher.send(&RecordedUpTo { seq, messages })?;
        self.last = Some(seq);
        Ok(())
    }
}
