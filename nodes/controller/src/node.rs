//! The controller stage's entry point: prey positions in over iceoryx2, scans and odometry in
//! over ROS 2, velocity commands out over ROS 2, and the FSM state out over iceoryx2.

use std::time::Duration;

use iceoryx2::prelude::ipc;
use predator_messages::{topic, ControllerState, Stamp};
use predator_runtime::{clock, Flow, RuntimeError, StageNode};

use crate::fsm::{Command, Controller, Inputs, Prey, StopReason};
use crate::params::ControllerParams;
use crate::ros::{msg::LaserScan, ControllerLink};

/// Positions taken per wake-up (only the newest is used).
const MAX_POSITIONS_PER_WAKE: usize = 64;

/// Sends zero velocity when dropped: on SIGTERM, on an error, on a panic that unwinds.
struct ZeroOnExit<'a>(&'a ControllerLink);

impl Drop for ZeroOnExit<'_> {
    fn drop(&mut self) {
        match self.0.send(0.0, 0.0) {
            Ok(()) => tracing::info!("sent zero velocity on exit"),
            Err(e) => tracing::error!(error = %e, "cannot send zero velocity on exit"),
        }
        // A reliable writer delivers (and repeats) after the call returns: give it the time
        // a loopback or LAN round trip needs before the participant goes.
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// What the loop knows of the world between wake-ups.
#[derive(Default)]
struct World {
    /// Newest prey position and the stamp it came with.
    prey: Option<(Prey, Stamp)>,
    /// Newest scan and the host time it arrived.
    scan: Option<(LaserScan, u64)>,
    odom_yaw_rad: Option<f64>,
    /// Last command sent and when.
    sent: Option<(f64, f64, u64)>,
}

fn age(now_ns: u64, then_ns: u64) -> Duration {
    Duration::from_nanos(now_ns.saturating_sub(then_ns))
}

fn stop_code(reason: StopReason) -> u8 {
    match reason {
        StopReason::None => predator_messages::STOP_NONE,
        StopReason::PerceptionDead => predator_messages::STOP_PERCEPTION_DEAD,
        StopReason::ScanDead => predator_messages::STOP_SCAN_DEAD,
    }
}

/// Runs the controller stage the launcher started until SIGTERM; the last command it sends is
/// zero velocity.
pub fn run() -> Result<(), RuntimeError> {
    let (node, params) =
        StageNode::<ipc::Service>::from_launcher::<ControllerParams>("controller")?;
    let mut controller = Controller::new(&params.fsm, &params.field, &params.safety)?;
    // No deadline here: the controller judges freshness itself, by the data's origin time.
    let positions = node.input(topic::PREY_POSITION, None)?;
    let state_out = node.output(topic::CONTROLLER_STATE)?;
    let link = ControllerLink::connect(&params.ros2).map_err(RuntimeError::stage)?;
    let keepalive_ns = (params.cmd_keepalive_ms * 1e6) as u64;
    let mut world = World::default();

    let _zero = ZeroOnExit(&link);
    node.run(
        &[&positions],
        Some(Duration::from_secs_f64(params.tick_ms / 1000.0)),
        |wake| {
            let mut fresh = false;
            if wake.has_data(&positions) {
                positions.drain(MAX_POSITIONS_PER_WAKE, |p| {
                    world.prey = Some((Prey::from_position(p), p.stamp));
                    fresh = true;
                    Ok(())
                })?;
            }
            let now = clock::now_host_ns();
            let read_errors = link.read_errors();
            let cmd = decide(&mut controller, &mut world, &link, now);
            // Malformed scans or odometry count as the stage's rejected input.
            for _ in read_errors..link.read_errors() {
                node.counters().rejected();
            }
            let changed = world
                .sent
                .is_none_or(|(v, w, _)| v != cmd.linear_mps || w != cmd.angular_radps);
            let due = world
                .sent
                .is_none_or(|(_, _, t)| now.saturating_sub(t) >= keepalive_ns);
            // A new position is answered at once (that is the chase's latency); otherwise a
            // changed command (a deadline passed, an obstacle came close) or the keep-alive.
            if fresh || changed || due {
                let sent = link.send(cmd.linear_mps, cmd.angular_radps);
                let written_ns = clock::now_host_ns();
                match (sent, world.prey) {
                    (Err(e), _) => {
                        node.counters().rejected();
                        tracing::warn!(error = %e, "cmd_vel not sent");
                    }
                    // The answer to a new position: the latency from the sensor to the Twist
                    // on the DDS wire. Repeats of an older decision are no latency.
                    (Ok(()), Some((_, stamp))) if fresh => node
                        .counters()
                        .output_latency(stamp.origin_host_ns, written_ns),
                    (Ok(()), _) => {}
                }
                if cmd.stop_reason != StopReason::None
                    && world.sent.is_some_and(|(v, w, _)| v != 0.0 || w != 0.0)
                {
                    tracing::warn!(reason = ?cmd.stop_reason, "safety stop");
                }
                world.sent = Some((cmd.linear_mps, cmd.angular_radps, now));
                // The origin of the newest position used; with none, the decision is its own
                // origin (latency from a sensor that never spoke would be meaningless).
                let origin = world.prey.map_or(
                    Stamp {
                        origin_host_ns: now,
                        ..Stamp::default()
                    },
                    |(_, s)| s,
                );
                state_out.publish_untimed(&origin, |m| fill_state(m, &cmd, &world, now))?;
            }
            Ok(Flow::Continue)
        },
    )?;
    Ok(())
}

/// Takes what arrived on the ROS 2 side and lets the controller decide.
fn decide(
    controller: &mut Controller,
    world: &mut World,
    link: &ControllerLink,
    now: u64,
) -> Command {
    if let Some(scan) = link.take_scan() {
        world.scan = Some((scan, now));
    }
    if let Some(odom) = link.take_odom() {
        world.odom_yaw_rad = Some(odom.pose.pose.orientation.yaw());
    }
    let scan = world.scan.as_ref().map(|(s, at)| (s.view(), age(now, *at)));
    let inputs = Inputs {
        now: Duration::from_nanos(now),
        prey: world
            .prey
            .map(|(p, stamp)| (p, age(now, stamp.origin_host_ns))),
        scan,
        odom_yaw_rad: world.odom_yaw_rad,
    };
    controller.step(&inputs)
}

fn fill_state(m: &mut ControllerState, cmd: &Command, world: &World, now: u64) {
    m.linear_mps = cmd.linear_mps as f32;
    m.angular_radps = cmd.angular_radps as f32;
    m.nearest_obstacle_m = cmd.nearest_obstacle_m;
    m.prey_age_ms = world.prey.map_or(f32::INFINITY, |(_, s)| {
        age(now, s.origin_host_ns).as_secs_f32() * 1000.0
    });
    m.scan_age_ms = world.scan.as_ref().map_or(f32::INFINITY, |(_, at)| {
        age(now, *at).as_secs_f32() * 1000.0
    });
    m.fsm_state = cmd.state;
    m.stop_reason = stop_code(cmd.stop_reason);
    m.reserved = [0; 2];
}
