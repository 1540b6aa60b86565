//! The recorder's part of the lockstep frame protocol.
//!
//! In lockstep a frame k ends with the executor's `motor` k; every other message of frame k was
//! published before it (the executor waited for them). The recorder acknowledges k on
//! [`topics::RECORDED`] once it has taken `motor` k off the bus *and* drained every other
//! channel after that, so it holds all of frame k.
//!
//! The source may run at most a *window* of W frames ahead of the recorder: before it publishes
//! the episode end of frame k and frame k + 1 it waits ([`RecorderGate::wait`]) until the
//! recorder acknowledged frame k − W. The recorder then has at most W + 1 frames unread: one
//! message per frame on each topic, two on `episode` (an `End` and the next `Start`), so
//! 2 (W + 1) at most. W = buffer / 2 − 2 keeps that below every subscriber buffer: a slow
//! recorder slows the run, it cannot lose a message. (W = 0, waiting for every frame, costs
//! the source a wake-up per frame; the window lets acknowledgements arrive in batches.)

use std::time::{Duration, Instant};

use crate::{topics, Bus, BusError, Publisher, RecordedUpTo, Subscriber};

/// The source's side: waits for the recorder's acknowledgement of a frame.
pub struct RecorderGate {
    sub: Subscriber<RecordedUpTo>,
    acked: Option<u64>,
    window: u64,
}

/// The frames a source may run ahead of the recorder with subscriber buffers of `buffer`
/// samples: `buffer / 2 − 2` (see the module docs), 0 for buffers below 6.
pub fn window(buffer: usize) -> u64 {
    (buffer / 2).saturating_sub(2) as u64
}

impl RecorderGate {
    /// Subscribes to the recorder's acknowledgements on `bus`; the window follows from the
    /// bus's buffer ([`window`]).
    pub fn open(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            sub: bus.topic::<RecordedUpTo>(topics::RECORDED)?.subscriber()?,
            acked: None,
            window: window(bus.options().buffer),
        })
    }

    /// The frames this gate lets the source run ahead of the recorder.
    pub fn window(&self) -> u64 {
        self.window
    }

    /// Returns once the recorder acknowledged frame `seq − window` (or a later one): the source
    /// may then publish the rest of frame `seq` and frame `seq + 1`. Errors with
    /// [`BusError::RecorderStalled`] after `timeout`, [`BusError::Shutdown`] on Ctrl-C.
    pub fn wait(&mut self, seq: u64, timeout: Duration) -> Result<(), BusError> {
        // Take what has come without blocking: usually the window is not full.
        while let Some(ack) = self.sub.try_recv()? {
            self.acked = Some(self.acked.map_or(ack.seq, |a| a.max(ack.seq)));
        }
        let Some(needed) = seq.checked_sub(self.window) else {
            return Ok(());
        };
        let start = Instant::now();
        while self.acked.is_none_or(|a| a < needed) {
            let left = timeout.saturating_sub(start.elapsed());
            match self.sub.recv(Some(left)) {
                Ok(ack) => self.acked = Some(self.acked.map_or(ack.seq, |a| a.max(ack.seq))),
                Err(BusError::Timeout { .. }) => {
                    return Err(BusError::RecorderStalled {
                        seq: needed,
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
