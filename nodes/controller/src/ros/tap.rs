//! A listener on a robot link: hears what the controller and the robot say to each other
//! (`cmd_vel`, `scan`, `odom`) without taking part, for the recorder and the live view. Every
//! reader is best effort, so the controller's reliable `cmd_vel` writer never waits for it.
//!
//! Also the messages as rosbag2 stores them: `ros2msg` schemas and CDR with its encapsulation
//! header, so a recording opens in Foxglove and rosbag2 readers.

use std::time::Duration;

use ros2_client::dds::rustdds::mio1;
use ros2_client::qos::{Durability, History};
use ros2_client::{Message, NodeName, QosProfile, Subscription};
use serde::Serialize;

use super::msg::{LaserScan, Odometry, Twist};
use super::{context, topic_name, RosError, SpinningNode, LASER_SCAN, ODOMETRY, TWIST};

/// One of the three topics of a robot link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotTopic {
    /// `geometry_msgs/msg/Twist` from the controller.
    CmdVel,
    /// `sensor_msgs/msg/LaserScan` from the robot.
    Scan,
    /// `nav_msgs/msg/Odometry` from the robot.
    Odom,
}

impl RobotTopic {
    /// All three.
    pub const ALL: [Self; 3] = [Self::CmdVel, Self::Scan, Self::Odom];

    /// The type's full name, as rosbag2 names a schema.
    pub fn schema_name(self) -> &'static str {
        match self {
            Self::CmdVel => "geometry_msgs/msg/Twist",
            Self::Scan => "sensor_msgs/msg/LaserScan",
            Self::Odom => "nav_msgs/msg/Odometry",
        }
    }

    /// The type's `ros2msg` schema: its definition, then each type it uses.
    pub fn schema(self) -> String {
        let parts: &[&str] = match self {
            Self::CmdVel => &[TWIST_MSG, VECTOR3_MSG],
            Self::Scan => &[LASER_SCAN_MSG, HEADER_MSG, TIME_MSG],
            Self::Odom => &[
                ODOMETRY_MSG,
                HEADER_MSG,
                TIME_MSG,
                POSE_WITH_COVARIANCE_MSG,
                POSE_MSG,
                POINT_MSG,
                QUATERNION_MSG,
                TWIST_WITH_COVARIANCE_MSG,
                TWIST_MSG_DEP,
                VECTOR3_MSG,
            ],
        };
        let (message, uses) = parts.split_first().expect("a message");
        let mut schema = message.to_string();
        for used in uses {
            schema.push_str(SEPARATOR);
            schema.push_str(used);
        }
        schema
    }

    fn token(self) -> mio1::Token {
        mio1::Token(self as usize)
    }
}

const SEPARATOR: &str =
    "================================================================================\n";
const TWIST_MSG: &str = "Vector3 linear\nVector3 angular\n";
const TWIST_MSG_DEP: &str = "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n";
const VECTOR3_MSG: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const LASER_SCAN_MSG: &str = "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\n\
float32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\n\
float32 range_max\nfloat32[] ranges\nfloat32[] intensities\n";
const HEADER_MSG: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const TIME_MSG: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const ODOMETRY_MSG: &str = "std_msgs/Header header\nstring child_frame_id\n\
geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";
const POSE_WITH_COVARIANCE_MSG: &str =
    "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n";
const POSE_MSG: &str = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n";
const POINT_MSG: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION_MSG: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";
const TWIST_WITH_COVARIANCE_MSG: &str =
    "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n";

/// A message heard on a robot link.
#[derive(Debug, Clone, PartialEq)]
pub enum Heard {
    /// A velocity command.
    CmdVel(Twist),
    /// A laser scan.
    Scan(LaserScan),
    /// Odometry (boxed: its covariances make it ten times a Twist).
    Odom(Box<Odometry>),
}

impl Heard {
    /// Its topic.
    pub fn topic(&self) -> RobotTopic {
        match self {
            Self::CmdVel(_) => RobotTopic::CmdVel,
            Self::Scan(_) => RobotTopic::Scan,
            Self::Odom(_) => RobotTopic::Odom,
        }
    }

    /// The message as rosbag2 stores it (see [`to_cdr`]).
    pub fn to_cdr(&self) -> Vec<u8> {
        match self {
            Self::CmdVel(m) => to_cdr(m),
            Self::Scan(m) => to_cdr(m),
            Self::Odom(m) => to_cdr(m),
        }
    }
}

/// `message` as DDS sends it and rosbag2 stores it: the 4-byte encapsulation header of
/// little-endian CDR (`00 01 00 00`), then the CDR.
pub fn to_cdr<M: Serialize>(message: &M) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    // The hand-written message types are plain structs, vectors and strings: CDR takes them all.
    match cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message) {
        Ok(body) => out.extend_from_slice(&body),
        Err(e) => tracing::error!(error = %e, "a ROS 2 message did not encode as CDR"),
    }
    out
}

/// The resolved names (`/cmd_vel`, `/robot/scan`) of a robot link's three topics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkTopics {
    /// The velocity commands.
    pub cmd_vel: String,
    /// The laser scans.
    pub scan: String,
    /// The odometry.
    pub odom: String,
}

impl LinkTopics {
    /// The name of `topic`.
    pub fn name(&self, topic: RobotTopic) -> &str {
        match topic {
            RobotTopic::CmdVel => &self.cmd_vel,
            RobotTopic::Scan => &self.scan,
            RobotTopic::Odom => &self.odom,
        }
    }
}

/// Best effort, keep last 50: never slows a writer, and holds a burst between two takes.
fn listener_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 50 })
}

/// The listener: a ROS 2 node with a best-effort reader on each topic of one robot link.
pub struct RobotTap {
    cmd_vel: Subscription<Twist>,
    scan: Subscription<LaserScan>,
    odom: Subscription<Odometry>,
    topics: LinkTopics,
    poll: mio1::Poll,
    events: mio1::Events,
    read_errors: u64,
    // Last: the node outlives its subscriptions.
    _node: SpinningNode,
}

impl RobotTap {
    /// Joins `domain` (on 127.0.0.1 alone with `loopback_only`) as the ROS 2 node `node_name`
    /// and listens to `topics`.
    pub fn connect(
        domain: u16,
        loopback_only: bool,
        topics: &LinkTopics,
        node_name: &str,
    ) -> Result<Self, RosError> {
        let ctx = context(domain, loopback_only)?;
        let name = NodeName::new("/", node_name).map_err(|e| RosError::Name {
            parameter: "node_name",
            value: node_name.to_string(),
            message: e.to_string(),
        })?;
        let mut node = SpinningNode::new(&ctx, name)?;
        let qos = listener_qos();
        let mut cmd_vel = node.subscription(
            &topic_name("cmd_vel_topic", "/", &topics.cmd_vel)?,
            TWIST,
            &qos,
        )?;
        let mut scan = node.subscription(
            &topic_name("scan_topic", "/", &topics.scan)?,
            LASER_SCAN,
            &qos,
        )?;
        let mut odom = node.subscription(
            &topic_name("odom_topic", "/", &topics.odom)?,
            ODOMETRY,
            &qos,
        )?;
        let io = |e: std::io::Error| RosError::Create {
            what: "listener poller".into(),
            message: e.to_string(),
        };
        let poll = mio1::Poll::new().map_err(io)?;
        let registry = poll.registry();
        let readable = mio1::Interest::READABLE;
        registry
            .register(&mut cmd_vel, RobotTopic::CmdVel.token(), readable)
            .map_err(io)?;
        registry
            .register(&mut scan, RobotTopic::Scan.token(), readable)
            .map_err(io)?;
        registry
            .register(&mut odom, RobotTopic::Odom.token(), readable)
            .map_err(io)?;
        Ok(Self {
            cmd_vel,
            scan,
            odom,
            topics: topics.clone(),
            poll,
            events: mio1::Events::with_capacity(8),
            read_errors: 0,
            _node: node,
        })
    }

    /// The topics it listens to.
    pub fn topics(&self) -> &LinkTopics {
        &self.topics
    }

    /// Appends to `out` every message that arrived, oldest first per topic; when none has, waits
    /// up to `timeout` for one. A wait interrupted by a signal returns early with what there is.
    pub fn wait(&mut self, timeout: Duration, out: &mut Vec<Heard>) {
        let before = out.len();
        self.take_all(out);
        if out.len() > before {
            return;
        }
        // Readiness is edge-triggered: everything is taken after each wake, so none is missed.
        if let Err(e) = self.poll.poll(&mut self.events, Some(timeout)) {
            if e.kind() != std::io::ErrorKind::Interrupted {
                tracing::warn!(error = %e, "waiting for the robot link failed");
            }
        }
        self.take_all(out);
    }

    fn take_all(&mut self, out: &mut Vec<Heard>) {
        let errors = &mut self.read_errors;
        drain(&self.cmd_vel, errors, out, Heard::CmdVel);
        drain(&self.scan, errors, out, Heard::Scan);
        drain(&self.odom, errors, out, |o| Heard::Odom(Box::new(o)));
    }

    /// Samples that could not be read (malformed) so far.
    pub fn read_errors(&self) -> u64 {
        self.read_errors
    }
}

/// Takes what `sub` holds (at most a history's worth, so one busy topic cannot starve the
/// others); malformed samples are counted and logged on the 1st, 1000th, ...
fn drain<M: Message + 'static>(
    sub: &Subscription<M>,
    errors: &mut u64,
    out: &mut Vec<Heard>,
    wrap: fn(M) -> Heard,
) {
    for _ in 0..64 {
        match sub.take() {
            Ok(Some((m, _info))) => out.push(wrap(m)),
            Ok(None) => break,
            Err(e) => {
                *errors += 1;
                if *errors == 1 || errors.is_multiple_of(1000) {
                    tracing::warn!(count = *errors, error = ?e, "malformed ROS 2 sample skipped");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schema_lists_its_message_then_each_type_it_uses_once() {
        let odom = RobotTopic::Odom.schema();
        assert!(odom.starts_with("std_msgs/Header header\n"));
        for dep in [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
        ] {
            assert_eq!(odom.matches(&format!("MSG: {dep}\n")).count(), 1, "{dep}");
        }
        assert_eq!(odom.matches(SEPARATOR).count(), 9);
        let twist = RobotTopic::CmdVel.schema();
        assert_eq!(twist.matches(SEPARATOR).count(), 1);
        assert!(RobotTopic::Scan.schema().contains("float32[] ranges\n"));
    }

    #[test]
    fn cdr_carries_the_little_endian_encapsulation_header() {
        let t = Twist {
            linear: super::super::msg::Vector3 {
                x: 1.5,
                ..Default::default()
            },
            ..Default::default()
        };
        let bytes = Heard::CmdVel(t).to_cdr();
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(bytes.len(), 4 + 48);
        assert_eq!(&bytes[4..12], &1.5f64.to_le_bytes());
    }
}
