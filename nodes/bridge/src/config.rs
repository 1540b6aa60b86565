//! The `[bridge]` section of a pipeline config.

use serde::{Deserialize, Serialize};

use crate::envelope::is_key_chunk;
use crate::registry;
use crate::BridgeError;

/// Zenoh's role for this half.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Talks directly to the peers it listens for or connects to (default).
    #[default]
    Peer,
    /// Talks only through the router it connects to.
    Client,
    /// Routes for clients and peers.
    Router,
}

impl Mode {
    /// Zenoh's name of the mode.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// `[bridge]`: which topics cross to the other half and how the halves meet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Zenoh mode: peer (default), client or router.
    pub mode: Mode,
    /// Endpoints this half listens on, `tcp/<address>:<port>`.
    pub listen: Vec<String>,
    /// Endpoints this half connects to, `tcp/<address>:<port>`.
    pub connect: Vec<String>,
    /// Local topics sent to the other half.
    pub topics_out: Vec<String>,
    /// Topics taken from the other half and published on the local bus.
    pub topics_in: Vec<String>,
    /// The pipeline's name in key expressions (`engram/<network_name>/<topic>`); empty: the
    /// pipeline's own name. Two halves on one machine have two local names and one of these.
    pub network_name: String,
    /// This half's name (its liveliness token `engram/<network_name>/bridge/<side>`).
    pub side: String,
    /// The other half's name; its token appearing starts the run, its token going away stops it.
    pub peer: String,
    /// Zenoh link lease, ms: a link silent this long is closed and the peer counts as lost
    /// (keep-alives go out four times per lease). Default 2000.
    pub lease_ms: u64,
    /// Longest wait for the peer at start, ms; 0: the pipeline's peer timeout. Default 0.
    pub join_timeout_ms: u64,
    /// Zenoh multicast scouting (finding peers on the LAN without endpoints). Default off, so
    /// nothing leaves the configured links.
    pub multicast_scouting: bool,
    /// After the peer is lost, how long `engram run` waits for it to come back, ms, before it
    /// gives up: it stops this half's nodes, removes their shared memory, starts them again and
    /// their bridge waits this long for the peer. 0 (default): the half stops at once.
    pub rejoin_ms: u64,
    /// Zenoh express: each sample goes to the link on its own instead of into Zenoh's open
    /// batch. Default false: Zenoh's transmit task takes a lone sample's batch at once anyway
    /// (it holds a batch back only while more bytes keep coming), and a frame's samples
    /// queued while it writes go out in one write; express measured no faster, hop or
    /// pipeline (BENCHMARKS.md, "issue 24: across hosts").
    pub express: bool,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Peer,
            listen: Vec::new(),
            connect: Vec::new(),
            topics_out: Vec::new(),
            topics_in: Vec::new(),
            network_name: String::new(),
            side: String::new(),
            peer: String::new(),
            lease_ms: 2000,
            join_timeout_ms: 0,
            multicast_scouting: false,
            rejoin_ms: 0,
            express: false,
        }
    }
}

/// Shortest lease, ms (below it keep-alives crowd the link).
pub const MIN_LEASE_MS: u64 = 100;
/// Longest lease, ms.
pub const MAX_LEASE_MS: u64 = 600_000;
/// Longest wait for a lost peer to rejoin, ms (an hour, as the join timeout).
pub const MAX_REJOIN_MS: u64 = 3_600_000;

fn err(key: &'static str, message: impl Into<String>) -> BridgeError {
    BridgeError::Config {
        key,
        message: message.into(),
    }
}

impl BridgeConfig {
    /// The key-expression name of the pipeline named `pipeline` locally.
    pub fn network_name<'a>(&'a self, pipeline: &'a str) -> &'a str {
        if self.network_name.is_empty() {
            pipeline
        } else {
            &self.network_name
        }
    }

    /// Checks every value; the error names the key. Only needed for a pipeline that runs a
    /// bridge.
    pub fn validate(&self) -> Result<(), BridgeError> {
        for (key, list) in [
            ("topics_out", &self.topics_out),
            ("topics_in", &self.topics_in),
        ] {
            for t in list {
                if registry::channel(t).is_none() {
                    return Err(err(
                        key,
                        format!(
                            "unknown topic `{t}` (topics: {})",
                            registry::topic_names().join(", ")
                        ),
                    ));
                }
                if list.iter().filter(|u| *u == t).count() > 1 {
                    return Err(err(key, format!("`{t}` is listed twice")));
                }
            }
        }
        if let Some(t) = self.topics_out.iter().find(|t| self.topics_in.contains(t)) {
            return Err(err(
                "topics_in",
                format!("`{t}` is in topics_out too: a topic has its publisher on one side"),
            ));
        }
        if self.topics_out.is_empty() && self.topics_in.is_empty() {
            return Err(err(
                "topics_out",
                "no topics to bridge (topics_out and topics_in are both empty)",
            ));
        }
        for (key, list) in [("listen", &self.listen), ("connect", &self.connect)] {
            for e in list {
                let ok = e
                    .strip_prefix("tcp/")
                    .and_then(|a| a.rsplit_once(':'))
                    .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
                if !ok {
                    return Err(err(
                        key,
                        format!("endpoint `{e}` is not tcp/<address>:<port> (this build carries TCP only)"),
                    ));
                }
            }
        }
        if self.listen.is_empty() && self.connect.is_empty() && !self.multicast_scouting {
            return Err(err(
                "connect",
                "no listen or connect endpoint and no multicast scouting: the halves cannot meet",
            ));
        }
        if self.mode == Mode::Client && self.connect.is_empty() {
            return Err(err("connect", "a client needs a router to connect to"));
        }
        if !self.network_name.is_empty() && !is_key_chunk(&self.network_name) {
            return Err(err(
                "network_name",
                format!(
                    "`{}` cannot be a key-expression chunk (no / * $ # ? @ or spaces)",
                    self.network_name
                ),
            ));
        }
        for (key, v) in [("side", &self.side), ("peer", &self.peer)] {
            if !is_key_chunk(v) {
                return Err(err(
                    key,
                    format!("`{v}` must be a non-empty name without / * $ # ? @ or spaces"),
                ));
            }
        }
        if self.side == self.peer {
            return Err(err(
                "peer",
                format!("the peer is named `{}` like this side", self.peer),
            ));
        }
        if !(MIN_LEASE_MS..=MAX_LEASE_MS).contains(&self.lease_ms) {
            return Err(err(
                "lease_ms",
                format!(
                    "must be {MIN_LEASE_MS}..={MAX_LEASE_MS}, got {}",
                    self.lease_ms
                ),
            ));
        }
        if self.rejoin_ms > MAX_REJOIN_MS {
            return Err(err(
                "rejoin_ms",
                format!(
                    "must be 0..={MAX_REJOIN_MS} (0: stop when the peer is lost), got {}",
                    self.rejoin_ms
                ),
            ));
        }
        if self.join_timeout_ms > 3_600_000 {
            return Err(err(
                "join_timeout_ms",
                format!(
                    "must be 0..=3600000 (0: the peer timeout), got {}",
                    self.join_timeout_ms
                ),
            ));
        }
        Ok(())
    }

    /// The Zenoh configuration of this half.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, BridgeError> {
        let mut c = zenoh::Config::default();
        let mut set = |key: &str, value: String| {
            c.insert_json5(key, &value)
                .map_err(|e| BridgeError::zenoh(format!("config {key} = {value}"), e))
        };
        set("mode", format!("{:?}", self.mode.name()))?;
        set("listen/endpoints", json_list(&self.listen))?;
        set("connect/endpoints", json_list(&self.connect))?;
        set(
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        set("transport/link/tx/lease", self.lease_ms.to_string())?;
        set("transport/link/tx/keep_alive", "4".into())?;
        // A peer that is not there yet is retried (the other half may start later).
        set("connect/timeout_ms", "-1".into())?;
        set("connect/exit_on_failure", "false".into())?;
        Ok(c)
    }
}

/// A JSON5 list of strings (endpoints are checked to be plain `tcp/host:port` first).
fn json_list(items: &[String]) -> String {
    let items: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", items.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> BridgeConfig {
        BridgeConfig {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            topics_out: vec!["sensors".into(), "motor".into()],
            topics_in: vec!["events".into(), "actions".into()],
            side: "robot".into(),
            peer: "learner".into(),
            ..Default::default()
        }
    }

    fn key_of(c: BridgeConfig) -> &'static str {
        match c.validate() {
            Err(BridgeError::Config { key, .. }) => key,
            other => panic!("expected a config error, got {other:?}"),
        }
    }

    #[test]
    fn a_good_config_passes_and_makes_a_zenoh_config() {
        robot().validate().unwrap();
        robot().zenoh_config().unwrap();
        let mut c = robot();
        c.mode = Mode::Client;
        c.connect = vec!["tcp/10.0.0.2:7447".into()];
        c.zenoh_config().unwrap();
    }

    #[test]
    fn bad_values_name_their_key() {
        let mut c = robot();
        c.topics_out.push("recorded".into());
        assert_eq!(key_of(c), "topics_out");
        let mut c = robot();
        c.topics_in.push("sensors".into());
        assert_eq!(key_of(c), "topics_in");
        let mut c = robot();
        c.listen = vec!["udp/127.0.0.1:7447".into()];
        assert_eq!(key_of(c), "listen");
        let mut c = robot();
        c.connect = vec!["tcp/127.0.0.1:99999".into()];
        assert_eq!(key_of(c), "connect");
        let mut c = robot();
        c.listen.clear();
        assert_eq!(key_of(c), "connect");
        let mut c = robot();
        c.peer = "robot".into();
        assert_eq!(key_of(c), "peer");
        let mut c = robot();
        c.side = "a/b".into();
        assert_eq!(key_of(c), "side");
        let mut c = robot();
        c.network_name = "x*".into();
        assert_eq!(key_of(c), "network_name");
        let mut c = robot();
        c.lease_ms = 5;
        assert_eq!(key_of(c), "lease_ms");
        let mut c = robot();
        c.mode = Mode::Client;
        assert_eq!(key_of(c), "connect");
        let mut c = robot();
        c.rejoin_ms = MAX_REJOIN_MS + 1;
        assert_eq!(key_of(c), "rejoin_ms");
    }

    #[test]
    fn the_network_name_defaults_to_the_pipeline() {
        let mut c = robot();
        assert_eq!(c.network_name("tmaze"), "tmaze");
        c.network_name = "split".into();
        assert_eq!(c.network_name("tmaze"), "split");
    }
}
