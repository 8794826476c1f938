//! The ROS 2 side: message types, QoS, loopback-only participants, and the two ends of the
//! robot link (the controller's and a robot's).
//!
//! ros2-client ships no message packages, so the few we need are written here. Only the type
//! *name* is compared when DDS matches a reader with a writer; field order and widths must
//! match the ROS IDL exactly or peers read garbage, so the CDR layouts are pinned by tests.

use std::cell::Cell;
use std::net::{IpAddr, Ipv4Addr};
use std::thread::JoinHandle;

use predator_runtime::{Bounds, ParamError};
use ros2_client::dds::rustdds::{mio1, DomainParticipantBuilder};
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, Message, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::{Deserialize, Serialize};

pub mod tap;

/// Message types of the ROS 2 interfaces the controller speaks, laid out as their IDL.
pub mod msg {
    use serde::{Deserialize, Serialize};
    use serde_big_array::BigArray;

    /// `builtin_interfaces/msg/Time`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Time {
        /// Seconds.
        pub sec: i32,
        /// Nanoseconds within the second.
        pub nanosec: u32,
    }

    impl Time {
        /// A time from nanoseconds since the clock's epoch.
        pub fn from_ns(ns: u64) -> Self {
            Self {
                sec: (ns / 1_000_000_000) as i32,
                nanosec: (ns % 1_000_000_000) as u32,
            }
        }
    }

    /// `std_msgs/msg/Header` (ROS 2 has no `seq`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Header {
        /// Acquisition time.
        pub stamp: Time,
        /// Coordinate frame.
        pub frame_id: String,
    }

    /// `geometry_msgs/msg/Vector3`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Vector3 {
        /// x.
        pub x: f64,
        /// y.
        pub y: f64,
        /// z.
        pub z: f64,
    }

    /// `geometry_msgs/msg/Twist`: linear velocity in m/s and angular velocity in rad/s.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Twist {
        /// Linear velocity in m/s (x forward).
        pub linear: Vector3,
        /// Angular velocity in rad/s (z counter-clockwise).
        pub angular: Vector3,
    }
    impl ros2_client::Message for Twist {}

    /// `geometry_msgs/msg/Point`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Point {
        /// x in m.
        pub x: f64,
        /// y in m.
        pub y: f64,
        /// z in m.
        pub z: f64,
    }

    /// `geometry_msgs/msg/Quaternion`.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Quaternion {
        /// x.
        pub x: f64,
        /// y.
        pub y: f64,
        /// z.
        pub z: f64,
        /// w.
        pub w: f64,
    }

    impl Default for Quaternion {
        fn default() -> Self {
            Self::from_yaw(0.0)
        }
    }

    impl Quaternion {
        /// The rotation by `yaw` radians about z.
        pub fn from_yaw(yaw: f64) -> Self {
            let (s, c) = (yaw / 2.0).sin_cos();
            Self {
                x: 0.0,
                y: 0.0,
                z: s,
                w: c,
            }
        }

        /// The rotation about z, in radians in `-pi..=pi` (roll and pitch ignored).
        pub fn yaw(&self) -> f64 {
            let siny = 2.0 * (self.w * self.z + self.x * self.y);
            let cosy = 1.0 - 2.0 * (self.y * self.y + self.z * self.z);
            siny.atan2(cosy)
        }
    }

    /// `geometry_msgs/msg/Pose`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Pose {
        /// Position in m.
        pub position: Point,
        /// Orientation.
        pub orientation: Quaternion,
    }

    /// `geometry_msgs/msg/PoseWithCovariance`.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct PoseWithCovariance {
        /// Pose.
        pub pose: Pose,
        /// Row-major 6x6 covariance (x, y, z, rotations about x, y, z).
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }

    /// `geometry_msgs/msg/TwistWithCovariance`.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct TwistWithCovariance {
        /// Twist.
        pub twist: Twist,
        /// Row-major 6x6 covariance.
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }

    impl Default for PoseWithCovariance {
        fn default() -> Self {
            Self {
                pose: Pose::default(),
                covariance: [0.0; 36],
            }
        }
    }

    impl Default for TwistWithCovariance {
        fn default() -> Self {
            Self {
                twist: Twist::default(),
                covariance: [0.0; 36],
            }
        }
    }

    /// `nav_msgs/msg/Odometry`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Odometry {
        /// Header (frame of the pose).
        pub header: Header,
        /// Frame of the twist.
        pub child_frame_id: String,
        /// Pose in the header's frame.
        pub pose: PoseWithCovariance,
        /// Twist in the child frame.
        pub twist: TwistWithCovariance,
    }
    impl ros2_client::Message for Odometry {}

    /// `sensor_msgs/msg/LaserScan`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct LaserScan {
        /// Header (time of the first ray, laser frame).
        pub header: Header,
        /// Angle of the first ray in rad.
        pub angle_min: f32,
        /// Angle of the last ray in rad.
        pub angle_max: f32,
        /// Angle between rays in rad.
        pub angle_increment: f32,
        /// Time between rays in s.
        pub time_increment: f32,
        /// Time between scans in s.
        pub scan_time: f32,
        /// Smallest valid range in m.
        pub range_min: f32,
        /// Largest valid range in m.
        pub range_max: f32,
        /// Ranges in m (outside `range_min..=range_max`: invalid).
        pub ranges: Vec<f32>,
        /// Intensities (device units; may be empty).
        pub intensities: Vec<f32>,
    }
    impl ros2_client::Message for LaserScan {}

    impl LaserScan {
        /// A full turn of `rays` rays from -pi, counter-clockwise, each returning `range_m`
        /// (valid ranges 0.05..=30 m): open space, for test robots and benchmarks.
        pub fn all_around(rays: usize, range_m: f32) -> Self {
            let step = 2.0 * std::f32::consts::PI / rays as f32;
            Self {
                angle_min: -std::f32::consts::PI,
                angle_max: std::f32::consts::PI - step,
                angle_increment: step,
                range_min: 0.05,
                range_max: 30.0,
                ranges: vec![range_m; rays],
                ..Self::default()
            }
        }

        /// The scan as the potential field reads it.
        pub fn view(&self) -> crate::field::ScanView<'_> {
            crate::field::ScanView {
                angle_min_rad: self.angle_min,
                angle_increment_rad: self.angle_increment,
                range_min_m: self.range_min,
                range_max_m: self.range_max,
                ranges_m: &self.ranges,
            }
        }
    }
}

use msg::{LaserScan, Odometry, Twist};

/// Largest domain id whose RTPS ports (7400 + 250 * domain + ...) stay below 65536.
pub const MAX_DOMAIN_ID: u16 = 232;

/// The environment variable ROS 2 reads the domain id from (ros2-client does not).
pub const ROS_DOMAIN_ID_VAR: &str = "ROS_DOMAIN_ID";

/// Where the robot is on ROS 2, and how to reach it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Params {
    /// DDS domain id, `0..=232`. Default: none, which takes `ROS_DOMAIN_ID` from the environment
    /// (as every ROS 2 node does), or 0 when that is not set.
    pub domain_id: Option<u16>,
    /// Keep DDS discovery and data on the loopback interface (127.0.0.1). Default true: the
    /// robot then has to run on this host (the simulator, a test robot). Set false on the
    /// robot's network; discovery to other hosts is multicast only.
    pub loopback_only: bool,
    /// Namespace of the controller's ROS 2 node and of the relative topic names; starts with
    /// `/`. Default `/`. Summit XL stacks often use `/robot`.
    pub namespace: String,
    /// Name of the controller's ROS 2 node. Default `predator_controller`.
    pub node_name: String,
    /// Topic of the velocity commands (`geometry_msgs/msg/Twist`, reliable, keep last 10);
    /// relative to `namespace` unless it starts with `/`. Default `cmd_vel`.
    pub cmd_vel_topic: String,
    /// Topic of the laser scan (`sensor_msgs/msg/LaserScan`, read best effort, keep last 5, so
    /// it matches reliable and best-effort lidar drivers alike). Default `scan`.
    pub scan_topic: String,
    /// Topic of the odometry (`nav_msgs/msg/Odometry`, read best effort). Default `odom`.
    pub odom_topic: String,
}

impl Default for Ros2Params {
    fn default() -> Self {
        Self {
            domain_id: None,
            loopback_only: true,
            namespace: "/".into(),
            node_name: "predator_controller".into(),
            cmd_vel_topic: "cmd_vel".into(),
            scan_topic: "scan".into(),
            odom_topic: "odom".into(),
        }
    }
}

/// Why the ROS 2 side could not be set up or used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RosError {
    /// A parameter of the ROS 2 side is refused.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// A domain id out of range, from the config or from `ROS_DOMAIN_ID`.
    #[error("{origin}: domain id {value} is not in 0..={MAX_DOMAIN_ID}")]
    DomainId {
        /// `ros2.domain_id` or `ROS_DOMAIN_ID`.
        origin: &'static str,
        /// The value given, as text.
        value: String,
    },
    /// A node or topic name ROS 2 refuses.
    #[error("ros2.{parameter} = {value:?}: {message}")]
    Name {
        /// The parameter at fault.
        parameter: &'static str,
        /// The value given.
        value: String,
        /// What is wrong.
        message: String,
    },
    /// Creating a DDS or ROS 2 entity failed.
    #[error("cannot create the ROS 2 {what}: {message}")]
    Create {
        /// The entity.
        what: String,
        /// The cause.
        message: String,
    },
    /// Sending failed.
    #[error("cannot publish on {topic}: {message}")]
    Publish {
        /// The topic.
        topic: String,
        /// The cause.
        message: String,
    },
}

impl RosError {
    /// The parameter at fault, as spelled in the config (`domain_id`), if one is.
    pub fn parameter(&self) -> Option<&'static str> {
        match self {
            Self::DomainId { .. } => Some("domain_id"),
            Self::Name { parameter, .. } => Some(parameter),
            _ => None,
        }
    }
}

fn create(what: impl Into<String>) -> impl FnOnce(ros2_client::CreateError) -> RosError {
    let what = what.into();
    move |e| RosError::Create {
        what,
        message: e.to_string(),
    }
}

impl Ros2Params {
    /// The domain id to use: the parameter, else `ROS_DOMAIN_ID` as `env` gives it, else 0.
    pub fn resolve_domain_id(&self, env: Option<&str>) -> Result<u16, RosError> {
        if let Some(d) = self.domain_id {
            if d > MAX_DOMAIN_ID {
                return Err(RosError::DomainId {
                    origin: "ros2.domain_id",
                    value: d.to_string(),
                });
            }
            return Ok(d);
        }
        match env.map(str::trim) {
            None | Some("") => Ok(0),
            Some(text) => match text.parse::<u16>() {
                Ok(d) if d <= MAX_DOMAIN_ID => Ok(d),
                _ => Err(RosError::DomainId {
                    origin: ROS_DOMAIN_ID_VAR,
                    value: text.to_string(),
                }),
            },
        }
    }

    /// The domain id from the parameter or this process's environment.
    pub fn domain_id_from_env(&self) -> Result<u16, RosError> {
        let env = std::env::var(ROS_DOMAIN_ID_VAR).ok();
        self.resolve_domain_id(env.as_deref())
    }

    /// Checks every value without touching the network (the domain id from `ROS_DOMAIN_ID` is
    /// checked when the node starts, in its own environment).
    pub fn validate(&self) -> Result<(), ParamError> {
        if let Some(d) = self.domain_id {
            ParamError::check(
                "domain_id",
                f64::from(d),
                Bounds::closed(0.0, f64::from(MAX_DOMAIN_ID)),
            )?;
        }
        let refused = |e: RosError| match e {
            RosError::Name {
                parameter,
                value,
                message,
            } => ParamError::unusable(parameter, format!("{value:?}"), message),
            other => ParamError::unusable("node_name", &self.node_name, other),
        };
        self.node_name().map_err(refused)?;
        for (parameter, topic) in self.topics() {
            topic_name(parameter, &self.namespace, topic).map_err(refused)?;
        }
        Ok(())
    }

    fn topics(&self) -> [(&'static str, &str); 3] {
        [
            ("cmd_vel_topic", &self.cmd_vel_topic),
            ("scan_topic", &self.scan_topic),
            ("odom_topic", &self.odom_topic),
        ]
    }

    fn node_name(&self) -> Result<NodeName, RosError> {
        if !self.namespace.starts_with('/') {
            return Err(RosError::Name {
                parameter: "namespace",
                value: self.namespace.clone(),
                message: "a namespace starts with `/`".into(),
            });
        }
        NodeName::new(&self.namespace, &self.node_name).map_err(|e| RosError::Name {
            parameter: "node_name",
            value: self.node_name.clone(),
            message: e.to_string(),
        })
    }
}

/// Resolves `topic` as ROS 2 does: absolute when it starts with `/`, else inside `namespace`.
/// (ros2-client would join a relative name to the root namespace as `rt//name`, which no other
/// ROS 2 node would match, so the name is made absolute here.)
pub fn resolve_topic(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("{}/{topic}", namespace.trim_end_matches('/'))
    }
}

fn topic_name(parameter: &'static str, namespace: &str, topic: &str) -> Result<Name, RosError> {
    Name::parse(&resolve_topic(namespace, topic)).map_err(|e| RosError::Name {
        parameter,
        value: topic.to_string(),
        message: e.to_string(),
    })
}

/// QoS of `cmd_vel`: reliable, volatile, keep last 10 (rclcpp's default for a publisher). A
/// reliable writer matches reliable and best-effort readers alike.
pub fn cmd_vel_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// QoS of sensor topics (scan, odometry), as rclcpp's `SensorDataQoS`: best effort, keep last
/// 5. A reliable reader would get nothing from a best-effort lidar driver, without any error.
pub fn sensor_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// A ROS 2 context on `domain_id`; with `loopback_only`, DDS uses 127.0.0.1 alone (discovery
/// included), so nothing leaves the host.
pub fn context(domain_id: u16, loopback_only: bool) -> Result<Context, RosError> {
    let mut builder = DomainParticipantBuilder::new(domain_id);
    if loopback_only {
        builder = builder.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    let participant = builder.build().map_err(|e| RosError::Create {
        what: format!("DDS participant on domain {domain_id}"),
        message: e.to_string(),
    })?;
    Context::from_domain_participant(participant).map_err(create("context"))
}

/// A ROS 2 node whose spinner (graph discovery, parameter services) runs on its own thread
/// until the node is dropped.
pub struct SpinningNode {
    node: Option<Node>,
    spinner: Option<JoinHandle<()>>,
    // Held until the spinner has ended: the DDS participant must outlive every entity, the
    // spinner's parameter services included, or RustDDS logs errors while they go.
    _context: Context,
}

impl SpinningNode {
    /// Makes the node `name` and starts its spinner.
    pub fn new(context: &Context, name: NodeName) -> Result<Self, RosError> {
        let mut node = context
            .new_node(name, NodeOptions::new().enable_rosout(true))
            .map_err(|e| RosError::Create {
                what: "node".into(),
                message: e.to_string(),
            })?;
        let spinner = node.spinner().map_err(create("node spinner"))?;
        let handle = std::thread::Builder::new()
            .name("ros2-spinner".into())
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    tracing::warn!(error = %e, "ROS 2 spinner stopped");
                }
            })
            .map_err(|e| RosError::Create {
                what: "spinner thread".into(),
                message: e.to_string(),
            })?;
        Ok(Self {
            node: Some(node),
            spinner: Some(handle),
            _context: context.clone(),
        })
    }

    /// The node.
    pub fn node(&mut self) -> &mut Node {
        self.node.as_mut().expect("the node lives until drop")
    }

    fn topic(
        &mut self,
        topic: &Name,
        type_name: (&str, &str),
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
        self.node()
            .create_topic(topic, MessageTypeName::new(type_name.0, type_name.1), qos)
            .map_err(create(format!("topic {topic}")))
    }

    fn publisher<M: Message>(
        &mut self,
        topic: &Name,
        type_name: (&str, &str),
        qos: &QosProfile,
    ) -> Result<Publisher<M>, RosError> {
        let t = self.topic(topic, type_name, qos)?;
        self.node()
            .create_publisher(&t, None)
            .map_err(create(format!("publisher on {topic}")))
    }

    fn subscription<M: Message + 'static>(
        &mut self,
        topic: &Name,
        type_name: (&str, &str),
        qos: &QosProfile,
    ) -> Result<Subscription<M>, RosError> {
        let t = self.topic(topic, type_name, qos)?;
        self.node()
            .create_subscription(&t, None)
            .map_err(create(format!("subscription to {topic}")))
    }
}

impl Drop for SpinningNode {
    fn drop(&mut self) {
        // Dropping the node tells the spinner to stop; its services go with it, and only then
        // the context (a field, dropped after this body).
        drop(self.node.take());
        if let Some(spinner) = self.spinner.take() {
            let _ = spinner.join();
        }
    }
}

const TWIST: (&str, &str) = ("geometry_msgs", "Twist");
const LASER_SCAN: (&str, &str) = ("sensor_msgs", "LaserScan");
const ODOMETRY: (&str, &str) = ("nav_msgs", "Odometry");

/// Drains the subscription of `topic` and keeps the newest message; read errors (a malformed
/// sample from a peer) are counted and skipped, and logged on the 1st, 1000th, 2000th, ... so
/// that a broken peer cannot flood the log.
fn newest<M: Message + 'static>(
    sub: &Subscription<M>,
    topic: &str,
    errors: &Cell<u64>,
) -> Option<M> {
    let mut last = None;
    // Bounded: a flood of samples cannot keep the caller here.
    for _ in 0..256 {
        match sub.take() {
            Ok(Some((m, _info))) => last = Some(m),
            Ok(None) => break,
            Err(e) => {
                let count = errors.get() + 1;
                errors.set(count);
                if count == 1 || count.is_multiple_of(1000) {
                    tracing::warn!(topic, count, error = ?e, "malformed ROS 2 sample skipped");
                }
            }
        }
    }
    last
}

/// The controller's end of the robot link: sends `cmd_vel`, reads `scan` and `odom`.
pub struct ControllerLink {
    cmd_vel: Publisher<Twist>,
    scan: Subscription<LaserScan>,
    odom: Subscription<Odometry>,
    cmd_vel_name: String,
    scan_name: String,
    odom_name: String,
    read_errors: Cell<u64>,
    // Last: the node outlives its publisher and subscriptions.
    _node: SpinningNode,
}

impl ControllerLink {
    /// Joins the ROS 2 domain and makes the publisher and subscriptions.
    pub fn connect(params: &Ros2Params) -> Result<Self, RosError> {
        params.validate()?;
        let domain = params.domain_id_from_env()?;
        let ctx = context(domain, params.loopback_only)?;
        let mut node = SpinningNode::new(&ctx, params.node_name()?)?;
        let cmd_topic = topic_name("cmd_vel_topic", &params.namespace, &params.cmd_vel_topic)?;
        let cmd_vel = node.publisher(&cmd_topic, TWIST, &cmd_vel_qos())?;
        let scan_topic = topic_name("scan_topic", &params.namespace, &params.scan_topic)?;
        let scan = node.subscription(&scan_topic, LASER_SCAN, &sensor_qos())?;
        let odom_topic = topic_name("odom_topic", &params.namespace, &params.odom_topic)?;
        let odom = node.subscription(&odom_topic, ODOMETRY, &sensor_qos())?;
        tracing::info!(
            domain,
            loopback_only = params.loopback_only,
            cmd_vel = %cmd_topic,
            "ROS 2 node up"
        );
        Ok(Self {
            cmd_vel,
            scan,
            odom,
            cmd_vel_name: cmd_topic.to_string(),
            scan_name: scan_topic.to_string(),
            odom_name: odom_topic.to_string(),
            read_errors: Cell::new(0),
            _node: node,
        })
    }

    /// Sends a velocity command: `linear_mps` forward, `angular_radps` counter-clockwise.
    pub fn send(&self, linear_mps: f64, angular_radps: f64) -> Result<(), RosError> {
        let twist = Twist {
            linear: msg::Vector3 {
                x: linear_mps,
                ..Default::default()
            },
            angular: msg::Vector3 {
                z: angular_radps,
                ..Default::default()
            },
        };
        self.cmd_vel.publish(twist).map_err(|e| RosError::Publish {
            topic: self.cmd_vel_name.clone(),
            message: e.to_string(),
        })
    }

    /// The newest scan that arrived since the last call.
    pub fn take_scan(&self) -> Option<LaserScan> {
        newest(&self.scan, &self.scan_name, &self.read_errors)
    }

    /// The newest odometry that arrived since the last call.
    pub fn take_odom(&self) -> Option<Odometry> {
        newest(&self.odom, &self.odom_name, &self.read_errors)
    }

    /// Samples that could not be read (malformed) so far.
    pub fn read_errors(&self) -> u64 {
        self.read_errors.get()
    }
}

/// A robot's end of the link: publishes `scan` and `odom`, reads `cmd_vel`. The simulator, test
/// robots and benchmarks use it.
pub struct RobotLink {
    scan: Publisher<LaserScan>,
    odom: Publisher<Odometry>,
    cmd_vel: Subscription<Twist>,
    // Wakes `wait_cmd_vel` when a Twist arrives (no polling loop).
    poll: mio1::Poll,
    events: mio1::Events,
    scan_name: String,
    odom_name: String,
    read_errors: u64,
    _node: SpinningNode,
}

impl RobotLink {
    /// Joins the domain as the robot node `node_name` with the topics of `params`.
    pub fn connect(params: &Ros2Params, domain: u16, node_name: &str) -> Result<Self, RosError> {
        params.validate()?;
        let ctx = context(domain, params.loopback_only)?;
        let name = NodeName::new(&params.namespace, node_name).map_err(|e| RosError::Name {
            parameter: "node_name",
            value: node_name.to_string(),
            message: e.to_string(),
        })?;
        let mut node = SpinningNode::new(&ctx, name)?;
        // The robot's drivers publish sensors best effort, as rclcpp's SensorDataQoS.
        let scan_topic = topic_name("scan_topic", &params.namespace, &params.scan_topic)?;
        let scan = node.publisher(&scan_topic, LASER_SCAN, &sensor_qos())?;
        let odom_topic = topic_name("odom_topic", &params.namespace, &params.odom_topic)?;
        let odom = node.publisher(&odom_topic, ODOMETRY, &sensor_qos())?;
        let mut cmd_vel = node.subscription(
            &topic_name("cmd_vel_topic", &params.namespace, &params.cmd_vel_topic)?,
            TWIST,
            &cmd_vel_qos(),
        )?;
        let io = |e: std::io::Error| RosError::Create {
            what: "cmd_vel poller".into(),
            message: e.to_string(),
        };
        let poll = mio1::Poll::new().map_err(io)?;
        poll.registry()
            .register(&mut cmd_vel, mio1::Token(0), mio1::Interest::READABLE)
            .map_err(io)?;
        Ok(Self {
            scan,
            odom,
            cmd_vel,
            poll,
            events: mio1::Events::with_capacity(4),
            scan_name: scan_topic.to_string(),
            odom_name: odom_topic.to_string(),
            read_errors: 0,
            _node: node,
        })
    }

    /// Publishes a scan.
    pub fn send_scan(&self, scan: LaserScan) -> Result<(), RosError> {
        self.scan.publish(scan).map_err(|e| RosError::Publish {
            topic: self.scan_name.clone(),
            message: e.to_string(),
        })
    }

    /// Publishes odometry.
    pub fn send_odom(&self, odom: Odometry) -> Result<(), RosError> {
        self.odom.publish(odom).map_err(|e| RosError::Publish {
            topic: self.odom_name.clone(),
            message: e.to_string(),
        })
    }

    /// The next velocity command, oldest first (every one counts for a robot's log).
    pub fn take_cmd_vel(&mut self) -> Option<Twist> {
        loop {
            match self.cmd_vel.take() {
                Ok(Some((m, _))) => return Some(m),
                Ok(None) => return None,
                Err(e) => {
                    self.read_errors += 1;
                    tracing::warn!(error = ?e, "malformed cmd_vel skipped");
                }
            }
        }
    }

    /// The next velocity command, waiting up to `timeout` for one to arrive.
    pub fn wait_cmd_vel(&mut self, timeout: std::time::Duration) -> Option<Twist> {
        if let Some(t) = self.take_cmd_vel() {
            return Some(t);
        }
        if let Err(e) = self.poll.poll(&mut self.events, Some(timeout)) {
            tracing::warn!(error = %e, "waiting for cmd_vel failed");
        }
        self.take_cmd_vel()
    }
}

#[cfg(test)]
mod tests {
    use super::msg::*;
    use super::*;

    /// Little-endian CDR, as DDS sends it from x86.
    fn cdr<T: Serialize>(value: &T) -> Vec<u8> {
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(value).unwrap()
    }

    #[test]
    fn twist_is_two_vector3_of_f64() {
        let t = Twist {
            linear: Vector3 {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            },
            angular: Vector3 {
                x: 4.0,
                y: 5.0,
                z: 6.0,
            },
        };
        let bytes = cdr(&t);
        assert_eq!(bytes.len(), 48);
        assert_eq!(&bytes[40..48], &6.0f64.to_le_bytes());
    }

    #[test]
    fn odometry_covariances_have_no_length_prefix() {
        let o = Odometry {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        // header: 4 + 4 + (4 + 5 "odom\0") = 17, pad to 20 (next is a string: align 4)
        // child_frame_id: 4 + 10 "base_link\0" = 34, pad to 40 (f64 align 8)
        // pose: 7 f64 + 36 f64 = 344 -> 384; twist: 6 + 36 f64 = 336 -> 720
        assert_eq!(cdr(&o).len(), 720);
    }

    #[test]
    fn laser_scan_layout() {
        let s = LaserScan {
            header: Header::default(),
            ranges: vec![1.5, 2.5],
            ..Default::default()
        };
        let bytes = cdr(&s);
        // header 4+4+4+1 ("" + NUL) = 13 -> pad 16; 7 f32 = 28 -> 44; ranges 4 + 8 = 56;
        // intensities 4 = 60.
        assert_eq!(bytes.len(), 60);
        assert_eq!(&bytes[48..52], &1.5f32.to_le_bytes());
    }

    #[test]
    fn quaternion_yaw_round_trips() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            assert!((Quaternion::from_yaw(yaw).yaw() - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn the_domain_id_comes_from_the_config_then_the_environment() {
        let mut p = Ros2Params::default();
        assert_eq!(p.resolve_domain_id(None).unwrap(), 0);
        assert_eq!(p.resolve_domain_id(Some("17")).unwrap(), 17);
        assert_eq!(p.resolve_domain_id(Some(" ")).unwrap(), 0);
        let e = p.resolve_domain_id(Some("300")).unwrap_err();
        assert!(e.to_string().contains("ROS_DOMAIN_ID"), "{e}");
        assert!(p.resolve_domain_id(Some("x")).is_err());
        p.domain_id = Some(5);
        assert_eq!(p.resolve_domain_id(Some("17")).unwrap(), 5);
        p.domain_id = Some(233);
        assert_eq!(p.validate().unwrap_err().parameter(), "domain_id");
    }

    #[test]
    fn relative_topics_resolve_inside_the_namespace() {
        assert_eq!(resolve_topic("/", "cmd_vel"), "/cmd_vel");
        assert_eq!(resolve_topic("/robot", "scan"), "/robot/scan");
        assert_eq!(resolve_topic("/robot/", "scan"), "/robot/scan");
        assert_eq!(resolve_topic("/robot", "/odom"), "/odom");
        let dds = |ns: &str, t: &str| {
            let node = NodeName::new(ns, "n").unwrap();
            Name::parse(&resolve_topic(ns, t))
                .unwrap()
                .to_dds_name("rt", &node, "")
        };
        assert_eq!(dds("/", "cmd_vel"), "rt/cmd_vel");
        assert_eq!(dds("/robot", "cmd_vel"), "rt/robot/cmd_vel");
    }

    #[test]
    fn bad_names_name_their_parameter() {
        let p = Ros2Params {
            namespace: "robot".into(),
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().parameter(), "namespace");
        let p = Ros2Params {
            node_name: "9lives".into(),
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().parameter(), "node_name");
        let p = Ros2Params {
            scan_topic: "".into(),
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().parameter(), "scan_topic");
    }
}
