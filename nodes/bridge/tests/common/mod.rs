//! Two bridges in one process, shared by the tests and the `bridge_hop` bench: pipelines A and
//! B, each with its own bus; A's bridge sends `sensors` and `episode` over Zenoh (TCP on
//! loopback), B's bridge receives them.
#![allow(dead_code)]

use std::thread::JoinHandle;
use std::time::Duration;

use engram_bridge::{BridgeConfig, BridgeError, BridgeOptions};
use engram_bus::{
    topics, Bus, ClockMode, EpisodeEvent, NodeReport, Publisher, SensorHeader, SlicePublisher,
    SliceSubscriber,
};

/// What a test or bench holds of the pair: A's bus with a `sensors` (5 values) and an `episode`
/// publisher, B's bus with a `sensors` subscriber. Fields drop in order: ports, then buses.
pub struct Ends {
    /// `sensors` on A.
    pub sensors: SlicePublisher<SensorHeader>,
    /// `episode` on A.
    pub episodes: Publisher<EpisodeEvent>,
    /// `sensors` on B: what came across.
    pub far: SliceSubscriber<SensorHeader>,
    /// A's bus.
    pub bus_a: Bus,
    /// B's bus.
    pub bus_b: Bus,
}

/// The names of a pair of pipelines joined by two bridges.
pub struct Pair {
    /// Pipeline A, whose bridge sends.
    pub a: String,
    /// Pipeline B, whose bridge receives.
    pub b: String,
    network: String,
    endpoint: String,
}

impl Pair {
    /// Names unique to this process: pipelines `<tag>a<pid>` and `<tag>b<pid>`, network
    /// `<tag><pid>`, A's bridge listening on a loopback port from `base_port` up.
    pub fn new(tag: &str, base_port: u32) -> Self {
        let pid = std::process::id();
        Pair {
            a: format!("{tag}a{pid}"),
            b: format!("{tag}b{pid}"),
            network: format!("{tag}{pid}"),
            endpoint: format!("tcp/127.0.0.1:{}", base_port + pid % 20_000),
        }
    }

    /// Joins both buses as `<node>-a` and `<node>-b` and opens the [`Ends`] ports.
    pub fn ends(&self, node: &str) -> Ends {
        let bus_a = Bus::open(&self.a, &format!("{node}-a")).unwrap();
        let bus_b = Bus::open(&self.b, &format!("{node}-b")).unwrap();
        let sensors = bus_a
            .slice_topic::<SensorHeader>(topics::SENSORS)
            .unwrap()
            .publisher(5)
            .unwrap();
        let episodes = bus_a
            .topic::<EpisodeEvent>(topics::EPISODE)
            .unwrap()
            .publisher()
            .unwrap();
        let far = bus_b
            .slice_topic::<SensorHeader>(topics::SENSORS)
            .unwrap()
            .subscriber()
            .unwrap();
        Ends {
            sensors,
            episodes,
            far,
            bus_a,
            bus_b,
        }
    }

    /// The config of one half: `sends` the two topics (and listens) or receives them (and
    /// connects).
    fn half(&self, side: &str, peer: &str, sends: bool) -> BridgeConfig {
        let topics = vec!["sensors".to_string(), "episode".to_string()];
        BridgeConfig {
            listen: if sends {
                vec![self.endpoint.clone()]
            } else {
                vec![]
            },
            connect: if sends {
                vec![]
            } else {
                vec![self.endpoint.clone()]
            },
            topics_out: if sends { topics.clone() } else { vec![] },
            topics_in: if sends { vec![] } else { topics },
            network_name: self.network.clone(),
            side: side.into(),
            peer: peer.into(),
            ..Default::default()
        }
    }

    /// Starts A's sending bridge and B's receiving bridge, each in its own thread with its own
    /// bus handle and Zenoh session, in lockstep, for one episode; B's bridge first waits until
    /// its topics have the subscribers `receiver_waits_for` names.
    pub fn start(
        &self,
        receiver_waits_for: Vec<(String, usize)>,
    ) -> [JoinHandle<Result<NodeReport, BridgeError>>; 2] {
        self.start_handing_over(receiver_waits_for, None, None)
    }

    /// [`Pair::start`], B's bridge offering `b_offers` and A's writing what B offered to
    /// `a_handover` ([`engram_bridge::handover`]).
    pub fn start_handing_over(
        &self,
        receiver_waits_for: Vec<(String, usize)>,
        b_offers: Option<engram_bridge::Progress>,
        a_handover: Option<std::path::PathBuf>,
    ) -> [JoinHandle<Result<NodeReport, BridgeError>>; 2] {
        let options = |wait_for: Vec<(String, usize)>| BridgeOptions {
            clock: ClockMode::Lockstep,
            episodes: Some(1),
            peer_timeout: Duration::from_secs(30),
            wait_for,
            recorder: false,
            max_values: 5,
            follows_peer: false,
            offer: None,
            handover: None,
        };
        let spawn = |pipeline: &str, config: BridgeConfig, options: BridgeOptions| {
            let pipeline = pipeline.to_string();
            std::thread::spawn(move || {
                engram_bridge::run(&Bus::open(&pipeline, "bridge").unwrap(), &config, &options)
            })
        };
        [
            spawn(
                &self.a,
                self.half("a", "b", true),
                BridgeOptions {
                    handover: a_handover,
                    ..options(vec![])
                },
            ),
            spawn(
                &self.b,
                self.half("b", "a", false),
                BridgeOptions {
                    offer: b_offers,
                    ..options(receiver_waits_for)
                },
            ),
        ]
    }

    /// Removes what is left of both pipelines and checks that nothing was (call it after every
    /// bus handle is dropped).
    pub fn assert_nothing_left(&self) {
        for p in [&self.a, &self.b] {
            let _ = engram_bus::runtime::sweep(p, None);
            assert!(
                engram_bus::runtime::pipeline_files(p).is_empty(),
                "{p} left files"
            );
        }
    }
}

/// Waits (at most 30 s) until `sensors` on `bus` has `n` subscribers, as a source does.
pub fn wait_for_sensors_subscribers(bus: &Bus, n: usize) {
    engram_bus::wait_for_subscribers(&[("sensors".into(), n)], Duration::from_secs(30), |_| {
        Some(
            bus.slice_topic::<SensorHeader>(topics::SENSORS)
                .unwrap()
                .subscriber_count(),
        )
    })
    .unwrap();
}
