//! `engram echo`: the messages of one topic of a running pipeline, printed as `ros2 topic echo`
//! prints them.
//!
//! - YAML (the default): `field: value` lines in the names and order of the topic's ROS 2
//!   definition, `stamp` as a nested `sec`/`nanosec` mapping, arrays as `- value` lines, `---`
//!   after each message ([`engram_bus::schema::text`]). Floats print as the shortest decimal that
//!   parses back to the same value; NaN and the infinities as `.nan`, `.inf`, `-.inf`.
//! - `--json`: one JSON object per line, exactly what `engram_replay`'s JSON view
//!   ([`engram_replay::message_to_json`]) makes of the message, so a live echo and a replayed
//!   recording agree (keys sorted; NaN and the infinities as `null`, JSON having neither).
//! - `--field NAME…`: only those fields (a stamp's member as `stamp.sec`), in message order.
//! - `--rate HZ`: at most HZ messages a second, each the newest of its `1/HZ` interval.
//!
//! echo is a subscriber the pipeline does not wait for: it sees what is published from the time
//! it joins, and a lockstep pipeline running faster than echo prints overwrites what echo has not
//! taken yet.

use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Result};
use engram_bus::schema::text::{self, Selection};
use engram_bus::schema::Message;
use engram_bus::{AnySubscriber, Bus, BusError};

/// Print the messages of a topic until Ctrl-C, as `ros2 topic echo` does: YAML `field: value`
/// lines with the ROS 2 field names and `---` after each message, or one JSON object per line.
#[derive(Debug, Clone, clap::Args)]
pub struct EchoArgs {
    /// sensors | odometry | events | actions | motor | episode | true_pose
    pub topic: String,
    /// Pipeline name.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
    /// Stop after this many messages (printed ones, with --rate).
    #[arg(long)]
    pub count: Option<u64>,
    /// One JSON object per line instead of YAML: the same field names, NaN and infinities as
    /// null (the JSON view of `engram_replay`, as for a recorded message).
    #[arg(long)]
    pub json: bool,
    /// Only these fields, in message order (repeat the flag, or list them: `--field seq,stamp`);
    /// `stamp.sec` and `stamp.nanosec` pick a member of the stamp.
    #[arg(long = "field", value_name = "NAME", num_args = 1.., value_delimiter = ',')]
    pub fields: Vec<String>,
    /// At most HZ messages a second: at the end of each 1/HZ interval, the newest message that
    /// came in it (the others are skipped).
    #[arg(long, value_name = "HZ", value_parser = parse_rate, allow_negative_numbers = true)]
    pub rate: Option<f64>,
}

/// How [`format`] writes a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// YAML `field: value` lines, then `---`.
    Yaml,
    /// One JSON object on one line.
    Json,
}

impl EchoArgs {
    /// Subscribes to the topic and prints its messages until `--count` or Ctrl-C.
    pub fn run(&self) -> Result<u8> {
        let channel = super::bus::channel(&self.topic)?;
        let selection = Selection::new(channel, &self.fields)?;
        let format = if self.json {
            Format::Json
        } else {
            Format::Yaml
        };
        let period = self.rate.map(period_of).transpose()?;
        engram_bus::shutdown::install_handler();
        let bus = Bus::open(&self.pipeline, "echo")?;
        let sub = AnySubscriber::open(&bus, channel)?;
        let mut next = Next::new(&sub, period);
        let mut out = std::io::stdout().lock();
        let mut printed = 0u64;
        while self.count.is_none_or(|c| printed < c) {
            let Some(m) = next.message()? else { break };
            match out.write_all(self::format(&m, format, &selection).as_bytes()) {
                Ok(()) => {}
                // The reader went away (`engram echo … | head`): done.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => break,
                Err(e) => return Err(e.into()),
            }
            printed += 1;
        }
        Ok(crate::exit::OK)
    }
}

/// `m` as `engram echo` prints it in `format`, the fields `selection` shows, ending in `\n`.
pub fn format(m: &Message, format: Format, selection: &Selection) -> String {
    match format {
        Format::Yaml => text::yaml(m, selection) + "---\n",
        Format::Json => {
            let mut value = engram_replay::message_to_json(m);
            if let serde_json::Value::Object(fields) = &mut value {
                fields.retain(|name, v| match selection.pick(name) {
                    None => false,
                    Some(pick) => {
                        if let serde_json::Value::Object(members) = v {
                            members.retain(|member, _| pick.shows(member));
                        }
                        true
                    }
                });
            }
            value.to_string() + "\n"
        }
    }
}

/// `--rate`: a finite rate above 0.
fn parse_rate(s: &str) -> Result<f64, String> {
    let hz: f64 = s.parse().map_err(|e| format!("`{s}`: {e}"))?;
    if hz.is_finite() && hz > 0.0 {
        Ok(hz)
    } else {
        Err(format!(
            "`{s}`: the rate must be a finite number above 0 (Hz)"
        ))
    }
}

/// The interval of a rate (one too long for a `Duration` is refused).
fn period_of(hz: f64) -> Result<Duration> {
    Duration::try_from_secs_f64(1.0 / hz)
        .map_err(|_| anyhow!("--rate {hz}: an interval of 1/{hz} s is too long"))
}

/// Where the messages come from: a subscriber (a test's queue in the unit tests).
trait Source {
    fn recv(&self, deadline: Option<Duration>) -> Result<Message, BusError>;
    fn try_recv(&self) -> Result<Option<Message>, BusError>;
}

impl Source for AnySubscriber {
    fn recv(&self, deadline: Option<Duration>) -> Result<Message, BusError> {
        AnySubscriber::recv(self, deadline)
    }
    fn try_recv(&self) -> Result<Option<Message>, BusError> {
        AnySubscriber::try_recv(self)
    }
}

/// The messages to print: every one, or with a period, the newest of each interval.
struct Next<'a, S: Source> {
    source: &'a S,
    period: Option<Duration>,
    /// End of the current interval.
    due: Instant,
}

impl<'a, S: Source> Next<'a, S> {
    fn new(source: &'a S, period: Option<Duration>) -> Self {
        Next {
            source,
            period,
            due: Instant::now() + period.unwrap_or_default(),
        }
    }

    /// The next message to print; `None` once shutdown is asked for (with a period, the newest
    /// message of an interval cut short is not printed: that would be one too many).
    fn message(&mut self) -> Result<Option<Message>> {
        let Some(period) = self.period else {
            return match self.source.recv(None) {
                Ok(m) => Ok(Some(m)),
                Err(BusError::Shutdown) => Ok(None),
                Err(e) => Err(e.into()),
            };
        };
        loop {
            let mut newest = None;
            // Until the interval ends: keep the newest.
            loop {
                let left = self.due.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                match self.source.recv(Some(left)) {
                    Ok(m) => newest = Some(m),
                    Err(BusError::Timeout { .. }) => break,
                    Err(BusError::Shutdown) => return Ok(None),
                    Err(e) => return Err(e.into()),
                }
            }
            // What came meanwhile (a message the wait has not seen yet).
            while let Some(m) = self.source.try_recv()? {
                newest = Some(m);
            }
            // The next interval; after a slow print, from now on (no burst to catch up).
            self.due += period;
            let now = Instant::now();
            if self.due <= now {
                self.due = now + period;
            }
            if newest.is_some() {
                return Ok(newest);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use engram_bus::{EpisodeEvent, SensorHeader};
    use std::cell::RefCell;
    use std::collections::VecDeque;

    fn sensors(seq: u64, values: &[f32]) -> Message {
        Message::Sensors {
            header: SensorHeader {
                seq,
                stamp_ns: 2_400_000_000 + seq,
                episode: 0,
                len: values.len() as u32,
            },
            values: values.to_vec(),
        }
    }

    #[test]
    fn yaml_ends_each_message_with_the_ros2_separator() {
        let text = format(&sensors(48, &[0.547, 1.0]), Format::Yaml, &Selection::all());
        assert_eq!(
            text,
            "stamp:\n  sec: 2\n  nanosec: 400000048\nseq: 48\nepisode: 0\nvalues:\n- 0.547\n- 1.0\n---\n"
        );
    }

    #[test]
    fn json_is_the_replay_json_view_on_one_line() {
        let m = sensors(48, &[0.547, f32::NAN]);
        let line = format(&m, Format::Json, &Selection::all());
        assert_eq!(
            line,
            serde_json::to_string(&engram_replay::message_to_json(&m)).unwrap() + "\n"
        );
        assert_eq!(line.lines().count(), 1);
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(
            v["stamp"],
            serde_json::json!({"sec": 2, "nanosec": 400000048})
        );
        assert_eq!(v["seq"], 48);
        assert_eq!(v["values"][0].as_f64().unwrap() as f32, 0.547);
        assert!(v["values"][1].is_null(), "{line}");
    }

    #[test]
    fn json_shows_only_the_selected_fields_and_members() {
        let m = Message::Episode(EpisodeEvent {
            seq: 7,
            reward: 4.0,
            ..Default::default()
        });
        let s = Selection::new(
            engram_bus::schema::Channel::Episode,
            ["reward", "stamp.sec", "seq"],
        )
        .unwrap();
        assert_eq!(
            format(&m, Format::Json, &s),
            "{\"reward\":4.0,\"seq\":7,\"stamp\":{\"sec\":0}}\n"
        );
        assert_eq!(
            format(&m, Format::Yaml, &s),
            "stamp:\n  sec: 0\nseq: 7\nreward: 4.0\n---\n"
        );
    }

    #[test]
    fn the_rate_is_finite_and_positive() {
        assert_eq!(parse_rate("5"), Ok(5.0));
        assert_eq!(parse_rate("0.5"), Ok(0.5));
        for bad in ["0", "-1", "inf", "NaN", "fast"] {
            assert!(parse_rate(bad).is_err(), "{bad}");
        }
        assert!(period_of(1e-300).is_err());
        assert_eq!(period_of(4.0).unwrap(), Duration::from_millis(250));
    }

    /// Messages waiting in a queue; empty, a wait times out (and, once `stop`, is a shutdown).
    struct Queue {
        waiting: RefCell<VecDeque<Message>>,
        stop: bool,
    }

    impl Source for Queue {
        fn recv(&self, deadline: Option<Duration>) -> Result<Message, BusError> {
            if let Some(m) = self.waiting.borrow_mut().pop_front() {
                return Ok(m);
            }
            if self.stop {
                return Err(BusError::Shutdown);
            }
            std::thread::sleep(deadline.unwrap());
            Err(BusError::Timeout {
                topic: "sensors".into(),
                timeout_ms: 0,
            })
        }
        fn try_recv(&self) -> Result<Option<Message>, BusError> {
            Ok(self.waiting.borrow_mut().pop_front())
        }
    }

    fn queue(seqs: std::ops::Range<u64>, stop: bool) -> Queue {
        Queue {
            waiting: RefCell::new(seqs.map(|s| sensors(s, &[])).collect()),
            stop,
        }
    }

    fn seq(m: Option<Message>) -> Option<u64> {
        m.map(|m| m.seq())
    }

    #[test]
    fn a_rate_prints_the_newest_message_of_the_interval() {
        let q = queue(0..5, false);
        let mut next = Next::new(&q, Some(Duration::from_millis(20)));
        let started = Instant::now();
        assert_eq!(seq(next.message().unwrap()), Some(4));
        assert!(started.elapsed() >= Duration::from_millis(20));
        q.waiting
            .borrow_mut()
            .extend([sensors(5, &[]), sensors(6, &[])]);
        assert_eq!(seq(next.message().unwrap()), Some(6));
    }

    #[test]
    fn shutdown_ends_the_messages() {
        // With a rate, the interval cut short prints nothing.
        let q = queue(0..3, true);
        let mut next = Next::new(&q, Some(Duration::from_secs(3600)));
        assert_eq!(seq(next.message().unwrap()), None);
        let q = queue(0..2, true);
        let mut next = Next::new(&q, None);
        assert_eq!(seq(next.message().unwrap()), Some(0));
        assert_eq!(seq(next.message().unwrap()), Some(1));
        assert_eq!(seq(next.message().unwrap()), None);
    }
}
