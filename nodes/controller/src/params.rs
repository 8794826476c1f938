//! The controller stage's parameters: the FSM, the potential field, the safety deadlines, the
//! ROS 2 link, and the loop's timing. Each group is its own table in a launch config
//! (`[nodes.controller.params.fsm]` and so on).

use serde::{Deserialize, Serialize};

use predator_runtime::{Bounds, ParamError, Relation, StageParams};

use crate::field::FieldParams;
use crate::fsm::{FsmParams, SafetyParams};
use crate::ros::Ros2Params;

/// Parameters of the controller stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// How often the controller decides again without new input (deadlines, FSM timers, scans
    /// and odometry are read then), in ms; `1..=100`. Default 10: a dead perception is seen at
    /// most 10 ms after its deadline.
    pub tick_ms: f64,
    /// Longest time between two `cmd_vel` messages when nothing changes, in ms; `10..=1000`.
    /// Default 100 (10 Hz), well inside the command timeouts robot bases use (often 0.5 s).
    /// A new position or a changed command is sent at once.
    pub cmd_keepalive_ms: f64,
    /// The state machine: speeds, gains and timeouts.
    pub fsm: FsmParams,
    /// The potential field from the laser scan: radii and gains.
    pub field: FieldParams,
    /// Deadlines after which perception or the scan count as dead (the robot stops).
    pub safety: SafetyParams,
    /// The ROS 2 side: domain, namespace, topics.
    pub ros2: Ros2Params,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            tick_ms: 10.0,
            cmd_keepalive_ms: 100.0,
            fsm: FsmParams::default(),
            field: FieldParams::default(),
            safety: SafetyParams::default(),
            ros2: Ros2Params::default(),
        }
    }
}

impl ControllerParams {
    /// Checks every parameter (the ROS 2 domain from `ROS_DOMAIN_ID` is checked at start);
    /// a parameter of a group is named dotted (`field.soft_radius_m`).
    pub fn validate(&self) -> Result<(), ParamError> {
        ParamError::check("tick_ms", self.tick_ms, Bounds::closed(1.0, 100.0))?;
        ParamError::check(
            "cmd_keepalive_ms",
            self.cmd_keepalive_ms,
            Bounds::closed(10.0, 1000.0),
        )?;
        self.fsm.validate().map_err(|e| e.nested("fsm"))?;
        self.field.validate().map_err(|e| e.nested("field"))?;
        self.safety.validate().map_err(|e| e.nested("safety"))?;
        // Across the groups: a prey caught inside the hard zone would be avoided first.
        if self.fsm.analog {
            ParamError::check_order(
                "fsm.goal_distance_m",
                self.fsm.goal_distance_m,
                Relation::Above,
                "field.safety_radius_m",
                self.field.safety_radius_m,
            )?;
        }
        self.ros2.validate().map_err(|e| e.nested("ros2"))
    }
}

impl StageParams for ControllerParams {
    fn validate(&self) -> Result<(), ParamError> {
        ControllerParams::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ControllerParams, toml::de::Error> {
        toml::from_str(text)
    }

    #[test]
    fn defaults_are_valid_and_groups_are_tables() {
        ControllerParams::default().validate().unwrap();
        let p =
            parse("tick_ms = 5.0\n[field]\nsoft_radius_m = 2.0\n[ros2]\ndomain_id = 7\n").unwrap();
        assert_eq!(
            (p.tick_ms, p.field.soft_radius_m, p.ros2.domain_id),
            (5.0, 2.0, Some(7))
        );
        p.validate().unwrap();
        assert!(parse("[field]\nsoft_radius = 2.0\n").is_err());
    }

    #[test]
    fn errors_name_the_dotted_parameter() {
        let cases = [
            ("tick_ms = 0.0\n", "tick_ms"),
            ("cmd_keepalive_ms = 5000.0\n", "cmd_keepalive_ms"),
            ("[field]\nsoft_radius_m = 0.5\n", "field.soft_radius_m"),
            ("[fsm]\nmax_linear_mps = 3.0\n", "fsm.max_linear_mps"),
            (
                "[safety]\nperception_deadline_ms = -1.0\n",
                "safety.perception_deadline_ms",
            ),
            ("[ros2]\ndomain_id = 300\n", "ros2.domain_id"),
            ("[ros2]\nnamespace = \"robot\"\n", "ros2.namespace"),
            // Across the groups: the goal inside the hard zone.
            ("[fsm]\ngoal_distance_m = 0.5\n", "fsm.goal_distance_m"),
        ];
        for (text, parameter) in cases {
            let e = parse(text).unwrap().validate().unwrap_err();
            assert_eq!(e.parameter(), parameter, "{text}: {e}");
            // The message names it once, first, as the launcher's error does after its path.
            let message = e.to_string();
            assert!(message.starts_with(parameter), "{text}: {message}");
            assert_eq!(message.matches(parameter).count(), 1, "{text}: {message}");
        }
        let e = parse("[fsm]\ngoal_distance_m = 0.5\n")
            .unwrap()
            .validate()
            .unwrap_err();
        assert!(e.to_string().contains("field.safety_radius_m = 0.7"), "{e}");
        // Without the analog distance the goal distance is not used.
        parse("[fsm]\nanalog = false\ngoal_distance_m = 0.5\n")
            .unwrap()
            .validate()
            .unwrap();
    }
}
