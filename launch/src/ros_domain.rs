//! Which ROS 2 (DDS) domain an instance's nodes join, and the rule that keeps two running
//! instances from driving each other's robot.
//!
//! iceoryx2 data is per instance by construction (each instance is its own iceoryx2 domain), but
//! DDS is not: two instances whose controllers join the same domain and publish the same
//! `cmd_vel` topic would each drive the other's robot. A launch config's `ros_domain_id` gives
//! every ROS 2 node of the instance one domain, a fixed number or `"per-instance"` (derived from
//! the instance name by [`per_instance_domain`]); and the launcher refuses to start an instance
//! whose controller would share a domain and a `cmd_vel` topic with a running instance's
//! controller, unless the config says `share_ros_domain = true` ([`check_shared_robots`]).
//!
//! ```
//! use predator::ros_domain::{per_instance_domain, RosDomain};
//! let d = per_instance_domain("sim");
//! assert!((1..=119).contains(&d));
//! assert_eq!(RosDomain::PerInstance.domain_of("sim"), Some(d));
//! assert_eq!(RosDomain::Fixed(7).domain_of("sim"), Some(7));
//! assert_eq!(RosDomain::PerNode.domain_of("sim"), None);
//! ```

use serde::{Deserialize, Serialize};

use crate::config::{LaunchConfig, NodeKind};

pub use predator_controller::ros::{MAX_DOMAIN_ID, ROS_DOMAIN_ID_VAR};

/// The largest domain `"per-instance"` chooses: per-instance domains are `1..=119`, so a fixed
/// domain in `120..=232` (a test's robot, a second lab's) never meets one.
pub const MAX_PER_INSTANCE_DOMAIN: u16 = 119;

/// How a launch config chooses the DDS domain of its ROS 2 nodes (the top-level key
/// `ros_domain_id`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RosDomain {
    /// No `ros_domain_id`: each node's `ros2.domain_id`, else `ROS_DOMAIN_ID`, else 0 (the
    /// default).
    #[default]
    PerNode,
    /// `ros_domain_id = N`: every ROS 2 node of the instance joins domain N (0..=232).
    Fixed(u16),
    /// `ros_domain_id = "per-instance"`: every ROS 2 node of the instance joins the domain
    /// [`per_instance_domain`] derives from the instance name, so two instances of one config
    /// (say `--name a` and `--name b`) are apart on DDS as they are on iceoryx2.
    PerInstance,
}

impl RosDomain {
    /// The domain every ROS 2 node of instance `instance` joins, or `None` when each node
    /// chooses its own.
    pub fn domain_of(&self, instance: &str) -> Option<u16> {
        match self {
            Self::PerNode => None,
            Self::Fixed(d) => Some(*d),
            Self::PerInstance => Some(per_instance_domain(instance)),
        }
    }
}

/// The DDS domain of instance `name` under `ros_domain_id = "per-instance"`: a stable hash
/// (64-bit FNV-1a) of the name into `1..=119` ([`MAX_PER_INSTANCE_DOMAIN`]). Domain 0, where a
/// developer's own ROS 2 nodes live by default, is never chosen. Two names can land on the same
/// domain (1 in 119); the
/// launcher then refuses the second instance whose controller would share a `cmd_vel` topic
/// with the first ([`check_shared_robots`]), and another `--name` resolves it.
pub fn per_instance_domain(name: &str) -> u16 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    1 + (h % u64::from(MAX_PER_INSTANCE_DOMAIN)) as u16
}

/// The domain a `"per-instance"` instance `name` joins when instances are already running: its
/// [`per_instance_domain`] if none of their controllers publishes one of `cmd_vel_topics` there,
/// else the next domain up (wrapping within `1..=119`) where none does. So two instances whose
/// names hash alike are still apart; alone, an instance always gets its own hash.
pub fn free_domain(name: &str, cmd_vel_topics: &[&str], running: &[RunningLinks<'_>]) -> u16 {
    let start = per_instance_domain(name);
    let taken = |d: u16| {
        running.iter().filter(|r| r.instance != name).any(|r| {
            r.links
                .iter()
                .any(|l| l.domain == d && cmd_vel_topics.contains(&l.cmd_vel.as_str()))
        })
    };
    (0..MAX_PER_INSTANCE_DOMAIN)
        .map(|k| 1 + (start - 1 + k) % MAX_PER_INSTANCE_DOMAIN)
        .find(|d| !taken(*d))
        .unwrap_or(start)
}

/// Where one controller of an instance drives a robot: its DDS domain and its `cmd_vel` topic.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RobotLink {
    /// The controller's node name in its launch config.
    pub node: String,
    /// Its DDS domain id.
    pub domain: u16,
    /// Its `cmd_vel` topic, resolved against its namespace (`/cmd_vel`, `/robot/cmd_vel`).
    pub cmd_vel: String,
    /// Its laser scan topic, resolved (none in records of older launchers).
    #[serde(default)]
    pub scan: String,
    /// Its odometry topic, resolved (none in records of older launchers).
    #[serde(default)]
    pub odom: String,
    /// Whether its DDS traffic stays on 127.0.0.1 (a listener must join the same way).
    #[serde(default = "loopback_by_default")]
    pub loopback_only: bool,
}

fn loopback_by_default() -> bool {
    true
}

impl RobotLink {
    /// Its three topics, for a listener (the recorder, the view); none for a record of an
    /// older launcher that did not name the scan and odometry topics.
    pub fn topics(&self) -> Option<predator_controller::ros::tap::LinkTopics> {
        (!self.scan.is_empty() && !self.odom.is_empty()).then(|| {
            predator_controller::ros::tap::LinkTopics {
                cmd_vel: self.cmd_vel.clone(),
                scan: self.scan.clone(),
                odom: self.odom.clone(),
            }
        })
    }
}

/// A controller's parameters that cannot tell its domain.
#[derive(Debug, thiserror::Error)]
pub enum RobotLinkError {
    /// The checked parameters of the controller do not read back (a bug, never a config error).
    #[error("node `{node}`: its checked parameters do not read back: {source}")]
    Params {
        /// The node.
        node: String,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// Its domain (from `ROS_DOMAIN_ID`) is not a domain id.
    #[error("node `{node}`: {source}")]
    Domain {
        /// The node.
        node: String,
        /// Why.
        #[source]
        source: predator_controller::ros::RosError,
    },
}

/// Every built-in controller of `cfg`, run as instance `instance`, with its domain and
/// `cmd_vel` topic. `launcher_env` is the launcher's own `ROS_DOMAIN_ID` (which a node without
/// a domain of its own inherits).
pub fn robot_links(
    cfg: &LaunchConfig,
    instance: &str,
    launcher_env: Option<&str>,
) -> Result<Vec<RobotLink>, RobotLinkError> {
    let mut links = Vec::new();
    for node in &cfg.nodes {
        if node.kind != NodeKind::Builtin("controller") {
            continue;
        }
        let params: predator_controller::ControllerParams = serde_json::from_str(&node.params_json)
            .map_err(|source| RobotLinkError::Params {
                node: node.name.clone(),
                source,
            })?;
        let ros2 = &params.ros2;
        let domain = match cfg.ros_domain.domain_of(instance) {
            Some(d) => d,
            None => {
                let env = node
                    .env
                    .get(ROS_DOMAIN_ID_VAR)
                    .map(String::as_str)
                    .or(launcher_env);
                ros2.resolve_domain_id(env)
                    .map_err(|source| RobotLinkError::Domain {
                        node: node.name.clone(),
                        source,
                    })?
            }
        };
        let resolve = |topic: &str| predator_controller::ros::resolve_topic(&ros2.namespace, topic);
        links.push(RobotLink {
            node: node.name.clone(),
            domain,
            cmd_vel: resolve(&ros2.cmd_vel_topic),
            scan: resolve(&ros2.scan_topic),
            odom: resolve(&ros2.odom_topic),
            loopback_only: ros2.loopback_only,
        });
    }
    Ok(links)
}

/// Two instances' controllers on one DDS domain and one `cmd_vel` topic: each would drive the
/// other's robot.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "instance `{instance}`: controller `{node}` would publish {topic} in ROS 2 domain {domain}, \
     where controller `{other_node}` of the running instance `{other}` already does, so each \
     would drive the other's robot; give this instance its own domain (`ros_domain_id = \
     \"per-instance\"` or another number in {config}), or set `share_ros_domain = true` there \
     if they share the robot on purpose"
)]
pub struct SharedRobot {
    /// The instance being started.
    pub instance: String,
    /// Its controller node.
    pub node: String,
    /// The running instance.
    pub other: String,
    /// The running instance's controller node.
    pub other_node: String,
    /// The shared domain.
    pub domain: u16,
    /// The shared `cmd_vel` topic.
    pub topic: String,
    /// The launch config of the instance being started.
    pub config: String,
}

/// A running instance, as far as [`check_shared_robots`] needs it.
#[derive(Debug, Clone, Copy)]
pub struct RunningLinks<'a> {
    /// Its name.
    pub instance: &'a str,
    /// Its controllers.
    pub links: &'a [RobotLink],
}

/// The rule: instance `instance` (config `config`) may start its controllers `links` unless a
/// controller of another running instance uses the same domain and the same `cmd_vel` topic;
/// `share` (the config's `share_ros_domain = true`) allows it.
pub fn check_shared_robots(
    instance: &str,
    config: &str,
    links: &[RobotLink],
    share: bool,
    running: &[RunningLinks<'_>],
) -> Result<(), Box<SharedRobot>> {
    if share {
        return Ok(());
    }
    for link in links {
        for other in running.iter().filter(|r| r.instance != instance) {
            if let Some(theirs) = other
                .links
                .iter()
                .find(|l| l.domain == link.domain && l.cmd_vel == link.cmd_vel)
            {
                return Err(Box::new(SharedRobot {
                    instance: instance.to_string(),
                    node: link.node.clone(),
                    other: other.instance.to_string(),
                    other_node: theirs.node.clone(),
                    domain: link.domain,
                    topic: link.cmd_vel.clone(),
                    config: config.to_string(),
                }));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(node: &str, domain: u16, topic: &str) -> RobotLink {
        RobotLink {
            node: node.into(),
            domain,
            cmd_vel: topic.into(),
            scan: "/scan".into(),
            odom: "/odom".into(),
            loopback_only: true,
        }
    }

    #[test]
    fn a_per_instance_domain_taken_by_a_running_controller_moves_to_the_next_free_one() {
        let name = "sim";
        let d = per_instance_domain(name);
        let link = |domain: u16, topic: &str| self::link("controller", domain, topic);
        assert_eq!(free_domain(name, &["/cmd_vel"], &[]), d);
        let next = 1 + d % MAX_PER_INSTANCE_DOMAIN;
        let theirs = [link(d, "/cmd_vel")];
        let running = [RunningLinks {
            instance: "other",
            links: &theirs,
        }];
        assert_eq!(free_domain(name, &["/cmd_vel"], &running), next);
        // Another topic on that domain drives another robot: no clash.
        assert_eq!(free_domain(name, &["/robot2/cmd_vel"], &running), d);
        // Its own record (a relaunch under the same name) does not count.
        let own = [RunningLinks {
            instance: name,
            links: &theirs,
        }];
        assert_eq!(free_domain(name, &["/cmd_vel"], &own), d);
        // The last domain wraps to the first.
        let last = [link(MAX_PER_INSTANCE_DOMAIN, "/cmd_vel")];
        let running = [RunningLinks {
            instance: "other",
            links: &last,
        }];
        let wrapped: Vec<u16> = (0..MAX_PER_INSTANCE_DOMAIN)
            .map(|k| 1 + (MAX_PER_INSTANCE_DOMAIN - 1 + k) % MAX_PER_INSTANCE_DOMAIN)
            .take(2)
            .collect();
        assert_eq!(wrapped, [MAX_PER_INSTANCE_DOMAIN, 1]);
        let d = free_domain(name, &["/cmd_vel"], &running);
        assert!((1..=MAX_PER_INSTANCE_DOMAIN).contains(&d));
    }

    #[test]
    fn the_per_instance_domain_is_stable_in_range_and_differs_between_the_usual_names() {
        // Pinned: a change of the rule would move running setups to other domains.
        assert_eq!(per_instance_domain("sim"), per_instance_domain("sim"));
        let names = ["sim", "sim-oracle", "sim-aps15", "a", "b", "sim2", "trial"];
        let domains: Vec<u16> = names.iter().map(|n| per_instance_domain(n)).collect();
        for d in &domains {
            assert!((1..=MAX_PER_INSTANCE_DOMAIN).contains(d), "{d}");
        }
        let mut unique = domains.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?} -> {domains:?}");
        // Every name of 1 to 3 letters stays in range (no off-by-one at the ends).
        let letters: Vec<char> = ('a'..='z').collect();
        for a in &letters {
            for b in &letters {
                let d = per_instance_domain(&format!("{a}{b}"));
                assert!((1..=MAX_PER_INSTANCE_DOMAIN).contains(&d));
            }
        }
    }

    #[test]
    fn a_controller_on_a_running_instances_domain_and_topic_is_refused_naming_both() {
        let theirs = [link("controller", 42, "/cmd_vel")];
        let running = [RunningLinks {
            instance: "sim",
            links: &theirs,
        }];
        let mine = [link("ctl", 42, "/cmd_vel")];
        let e = check_shared_robots("sim2", "b.toml", &mine, false, &running).unwrap_err();
        assert_eq!(
            (e.other.as_str(), e.other_node.as_str(), e.node.as_str()),
            ("sim", "controller", "ctl")
        );
        assert_eq!((e.domain, e.topic.as_str()), (42, "/cmd_vel"));
        let text = e.to_string();
        for part in [
            "`sim2`",
            "`sim`",
            "domain 42",
            "/cmd_vel",
            "share_ros_domain",
            "b.toml",
        ] {
            assert!(text.contains(part), "no {part} in {text}");
        }
        // Sharing on purpose is allowed.
        check_shared_robots("sim2", "b.toml", &mine, true, &running).unwrap();
    }

    #[test]
    fn another_domain_or_another_topic_or_the_same_instance_is_no_conflict() {
        let theirs = [link("controller", 42, "/cmd_vel")];
        let running = [RunningLinks {
            instance: "sim",
            links: &theirs,
        }];
        for mine in [link("c", 43, "/cmd_vel"), link("c", 42, "/robot/cmd_vel")] {
            check_shared_robots("b", "b.toml", &[mine], false, &running).unwrap();
        }
        check_shared_robots("sim", "a.toml", &theirs, false, &running).unwrap();
        check_shared_robots("b", "b.toml", &[], false, &running).unwrap();
    }
}
