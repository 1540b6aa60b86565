//! The pipeline clock: lockstep (deterministic, as fast as the machine allows) or realtime.

use std::time::{Duration, Instant};

/// How a pipeline advances time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClockMode {
    /// The source publishes frame k and advances only when the executor's `motor` for seq k
    /// arrives; every stage waits for its inputs of seq k. Same seed and config, same session.
    Lockstep,
    /// The source samples at its rate; nobody waits.
    Realtime,
}

/// Paces a realtime loop at a fixed period without drift: sleeps until the next tick.
#[derive(Debug)]
pub struct Ticker {
    period: Duration,
    next: Instant,
    /// Ticks that came late by more than one period (the loop could not keep up).
    pub overruns: u64,
}

impl Ticker {
    /// A ticker firing every `period`, first tick now.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            next: Instant::now(),
            overruns: 0,
        }
    }

    /// Sleeps until the next tick (returns at once when late), then schedules the one after.
    pub fn wait(&mut self) {
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        } else if now - self.next > self.period {
            self.overruns += 1;
            self.next = now;
        }
        self.next += self.period;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticker_paces_at_its_period() {
        let mut t = Ticker::new(Duration::from_millis(5));
        let start = Instant::now();
        for _ in 0..5 {
            t.wait();
        }
        // 5 waits = first immediate + 4 periods.
        assert!(start.elapsed() >= Duration::from_millis(20));
    }
}
