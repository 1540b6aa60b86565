//! A pipeline's topology: which nodes `engram run` starts on this host, in which order, and how
//! many subscribers each topic must have before a source sends its first frame.

use engram_bus::schema::Channel;

use crate::{PipelineConfig, PolicyKind, SourceKind};

/// The topics `engram run` itself listens to (it prints a line per episode).
pub const LAUNCHER_SUBSCRIBES: &[Channel] = &[Channel::Episode];

/// A kind of node `engram node` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    /// The simulator source.
    Sim,
    /// The ARAVQ extractor.
    Aravq,
    /// The behavior executor.
    Executor,
    /// The exploring policy.
    Explore,
    /// A learner plugin's policy.
    Policy,
    /// The MCAP recorder.
    Recorder,
    /// A recorded session as the source.
    Replay,
    /// A robot on a serial line or TCP as the source (`source.kind = "serial" | "tcp"`).
    Robot,
    /// One half's end of a pipeline split over two hosts (Zenoh, `[bridge]`).
    Bridge,
}

impl NodeKind {
    /// Every kind.
    pub const ALL: [NodeKind; 9] = [
        NodeKind::Sim,
        NodeKind::Aravq,
        NodeKind::Executor,
        NodeKind::Explore,
        NodeKind::Policy,
        NodeKind::Recorder,
        NodeKind::Replay,
        NodeKind::Robot,
        NodeKind::Bridge,
    ];

    /// The kind's name, as given to `engram node`, and the node's name on the bus.
    pub fn name(self) -> &'static str {
        match self {
            NodeKind::Sim => "sim",
            NodeKind::Aravq => "aravq",
            NodeKind::Executor => "executor",
            NodeKind::Explore => "explore",
            NodeKind::Policy => "policy",
            NodeKind::Recorder => "recorder",
            NodeKind::Replay => "replay",
            NodeKind::Robot => "robot",
            NodeKind::Bridge => "bridge",
        }
    }

    /// The topics the node subscribes to, as each node declares them.
    pub fn subscribes(self) -> &'static [Channel] {
        match self {
            NodeKind::Sim => engram_sim::node::SUBSCRIBES,
            NodeKind::Aravq => engram_aravq::node::SUBSCRIBES,
            NodeKind::Executor => engram_executor::node::SUBSCRIBES,
            NodeKind::Explore | NodeKind::Policy => engram_policy::node::SUBSCRIBES,
            NodeKind::Recorder => &Channel::ALL,
            NodeKind::Replay => engram_replay::node::SUBSCRIBES,
            NodeKind::Robot => engram_serial::node::SUBSCRIBES,
            // Its `bridge.topics_out`, known only from the config (see `expected_subscribers`).
            NodeKind::Bridge => &[],
        }
    }
}

impl std::str::FromStr for NodeKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        NodeKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = NodeKind::ALL.iter().map(|k| k.name()).collect();
                format!("unknown node kind `{s}` (kinds: {})", names.join(", "))
            })
    }
}

impl std::fmt::Display for NodeKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The node kind that is the source of `config`.
pub fn source_kind(config: &PipelineConfig) -> NodeKind {
    match config.source.kind {
        SourceKind::Sim => NodeKind::Sim,
        SourceKind::Replay => NodeKind::Replay,
        SourceKind::Serial | SourceKind::Tcp => NodeKind::Robot,
    }
}

/// The node kind that fills the policy slot of `config`.
pub fn policy_kind(config: &PipelineConfig) -> NodeKind {
    match config.policy.kind {
        PolicyKind::Explore => NodeKind::Explore,
        PolicyKind::Learner => NodeKind::Policy,
    }
}

/// Names `pipeline.nodes` may list: the source and policy slots by role, the rest by kind.
pub const HOST_NODES: [&str; 6] = [
    "source", "aravq", "executor", "policy", "recorder", "bridge",
];

/// Checks `pipeline.nodes` (and `[bridge]` when it lists the bridge); the error is (key, message).
pub fn validate_nodes(config: &PipelineConfig) -> Result<(), (String, String)> {
    let nodes = &config.pipeline.nodes;
    for n in nodes {
        if !HOST_NODES.contains(&n.as_str()) {
            return Err((
                "pipeline.nodes".into(),
                format!("unknown node `{n}` (nodes: {})", HOST_NODES.join(", ")),
            ));
        }
        if nodes.iter().filter(|m| *m == n).count() > 1 {
            return Err(("pipeline.nodes".into(), format!("`{n}` is listed twice")));
        }
    }
    if nodes.iter().any(|n| n == "bridge") {
        config.bridge.validate().map_err(|e| match e {
            engram_bridge::BridgeError::Config { key, message } => {
                (format!("bridge.{key}"), message)
            }
            other => ("bridge".into(), other.to_string()),
        })?;
    }
    Ok(())
}

/// The nodes `engram run` starts on this host, in start order, the source last (it waits for
/// the others to listen): `pipeline.nodes`, or every node but the bridge; the recorder when
/// `recording` (or listed). A robot that drives itself (`source.robot_drives`) needs no
/// aravq, executor or policy: the source and the recorder only.
pub fn pipeline_kinds(config: &PipelineConfig, recording: bool) -> Vec<NodeKind> {
    let nodes = &config.pipeline.nodes;
    let drives_itself = config.source.robot_drives;
    let listed = |n: &str| {
        let deciding = matches!(n, "aravq" | "executor" | "policy");
        !(drives_itself && deciding) && (nodes.is_empty() || nodes.iter().any(|m| m == n))
    };
    let mut kinds = Vec::new();
    for (name, kind) in [
        ("aravq", NodeKind::Aravq),
        ("executor", NodeKind::Executor),
        ("policy", policy_kind(config)),
        ("bridge", NodeKind::Bridge),
    ] {
        if listed(name) && (kind != NodeKind::Bridge || !nodes.is_empty()) {
            kinds.push(kind);
        }
    }
    if recording || nodes.iter().any(|n| n == "recorder") {
        kinds.push(NodeKind::Recorder);
    }
    if listed("source") {
        kinds.push(source_kind(config));
    }
    kinds
}

/// Subscribers per topic the source of `config` waits for before its first frame: every
/// subscription the pipeline's nodes declare (`recording`: a recorder listens to every topic
/// too; `launched`: `engram run` listens to what [`LAUNCHER_SUBSCRIBES`] says).
pub fn expected_subscribers(
    config: &PipelineConfig,
    recording: bool,
    launched: bool,
) -> Vec<(String, usize)> {
    let mut subscriptions: Vec<Vec<Channel>> = pipeline_kinds(config, recording)
        .into_iter()
        .map(|kind| match kind {
            // The bridge reads what it sends to the other half.
            NodeKind::Bridge => config
                .bridge
                .topics_out
                .iter()
                .filter_map(|t| Channel::from_name(t).ok())
                .collect(),
            kind => kind.subscribes().to_vec(),
        })
        .collect();
    if launched {
        subscriptions.push(LAUNCHER_SUBSCRIBES.to_vec());
    }
    Channel::ALL
        .into_iter()
        .map(|ch| {
            let n = subscriptions.iter().filter(|s| s.contains(&ch)).count();
            (ch.name().to_string(), n)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(text: &str) -> PipelineConfig {
        PipelineConfig::parse("test.toml", text, &[]).unwrap()
    }

    fn wanted(config: &PipelineConfig, recording: bool, launched: bool) -> Vec<(&str, usize)> {
        let w = expected_subscribers(config, recording, launched);
        Channel::ALL
            .into_iter()
            .map(|ch| {
                let n = w.iter().find(|(t, _)| t == ch.name()).unwrap().1;
                (ch.name(), n)
            })
            .collect()
    }

    #[test]
    fn the_source_waits_for_every_subscription_the_nodes_declare() {
        let sim = config("");
        // aravq, executor, policy on sensors; executor on odometry; executor, policy on events;
        // executor on actions; source, policy on motor; policy on episode.
        assert_eq!(
            wanted(&sim, false, false),
            [
                ("sensors", 3),
                ("odometry", 1),
                ("events", 2),
                ("actions", 1),
                ("motor", 2),
                ("episode", 1),
                ("true_pose", 0)
            ]
        );
        // A recorder takes every topic; the launcher takes `episode`.
        assert_eq!(
            wanted(&sim, true, true),
            [
                ("sensors", 4),
                ("odometry", 2),
                ("events", 3),
                ("actions", 2),
                ("motor", 3),
                ("episode", 3),
                ("true_pose", 1)
            ]
        );
    }

    #[test]
    fn the_pipeline_starts_its_source_last() {
        let kinds = pipeline_kinds(&config(""), true);
        assert_eq!(
            kinds,
            [
                NodeKind::Aravq,
                NodeKind::Executor,
                NodeKind::Explore,
                NodeKind::Recorder,
                NodeKind::Sim
            ]
        );
    }

    #[test]
    fn a_robot_that_drives_itself_gets_a_source_and_a_recorder_only() {
        let drives = config(
            "[pipeline]\nclock = \"realtime\"\n[source]\nkind = \"serial\"\nrobot_drives = true\n",
        );
        assert_eq!(
            pipeline_kinds(&drives, true),
            [NodeKind::Recorder, NodeKind::Robot]
        );
        assert_eq!(pipeline_kinds(&drives, false), [NodeKind::Robot]);
        // The recorder takes every topic, the source its own motor and episode subscriptions.
        let w = wanted(&drives, true, true);
        assert_eq!(w[0], ("sensors", 1));
        assert_eq!(w[4], ("motor", 2));
        let sim = PipelineConfig::parse("t.toml", "[source]\nrobot_drives = true\n", &[]);
        assert!(
            sim.unwrap_err().to_string().contains("source.robot_drives"),
            "only a robot"
        );
    }

    #[test]
    fn node_kinds_parse_from_their_names() {
        for kind in NodeKind::ALL {
            assert_eq!(kind.name().parse::<NodeKind>(), Ok(kind));
        }
        let e = "simulator".parse::<NodeKind>().unwrap_err();
        assert!(e.contains("sim, aravq"), "{e}");
    }

    fn listing(nodes: &[&str]) -> PipelineConfig {
        let mut c = PipelineConfig::default();
        c.pipeline.nodes = nodes.iter().map(|n| n.to_string()).collect();
        c
    }

    #[test]
    fn listing_every_node_counts_the_subscribers_of_one_host() {
        let all = listing(&["source", "aravq", "executor", "policy"]);
        for recording in [false, true] {
            for launched in [false, true] {
                assert_eq!(
                    expected_subscribers(&all, recording, launched),
                    expected_subscribers(&PipelineConfig::default(), recording, launched)
                );
            }
        }
    }

    #[test]
    fn a_split_half_counts_its_own_nodes_and_the_bridge() {
        let mut robot = listing(&["source", "executor", "bridge"]);
        robot.bridge.topics_out = ["sensors", "odometry", "episode", "motor"]
            .map(String::from)
            .to_vec();
        let want: Vec<(String, usize)> = [
            ("sensors", 2),
            ("odometry", 2),
            ("events", 1),
            ("actions", 1),
            ("motor", 2),
            ("episode", 2),
            ("true_pose", 0),
        ]
        .iter()
        .map(|(t, n)| (t.to_string(), *n))
        .collect();
        assert_eq!(expected_subscribers(&robot, false, true), want);
        assert_eq!(
            pipeline_kinds(&robot, false),
            [NodeKind::Executor, NodeKind::Bridge, NodeKind::Sim]
        );
        let learner = listing(&["aravq", "policy", "recorder", "bridge"]);
        assert_eq!(
            pipeline_kinds(&learner, false),
            [
                NodeKind::Aravq,
                NodeKind::Explore,
                NodeKind::Bridge,
                NodeKind::Recorder
            ]
        );
    }

    #[test]
    fn unknown_or_repeated_nodes_are_refused() {
        assert_eq!(
            validate_nodes(&listing(&["sim"])).unwrap_err().0,
            "pipeline.nodes"
        );
        assert_eq!(
            validate_nodes(&listing(&["aravq", "aravq"])).unwrap_err().0,
            "pipeline.nodes"
        );
        // A listed bridge needs its section.
        assert!(validate_nodes(&listing(&["bridge"]))
            .unwrap_err()
            .0
            .starts_with("bridge."));
    }
}
