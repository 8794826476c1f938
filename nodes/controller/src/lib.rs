//! The robot controller stage: PRED18's chase state machine with potential-field obstacle
//! avoidance, and the ROS 2 side that drives the robot (`cmd_vel`) and reads its laser scan and
//! odometry.
pub mod field;
pub mod fsm;
pub mod node;
pub mod params;
pub mod ros;

pub use params::ControllerParams;
