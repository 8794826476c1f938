//! The world stage's entry point: `cmd_vel` in over ROS 2; the world state (`sim/world`) and
//! the chase score (`sim/chase`) out over iceoryx2; `scan` and `odom` out over ROS 2, as the
//! robot side of the same topics the controller uses with a real base.

use std::time::Duration;

use iceoryx2::prelude::ipc;
use predator_controller::ros::RobotLink;
use predator_messages::{topic, Stamp};
use predator_runtime::{clock, Flow, RuntimeError, StageNode, Wake};

use crate::stage::{self, Pacer, RateLimit, SummaryGate};
use crate::{Snapshot, World, WorldError, WorldParams};

/// How often a repeated warning (behind wall time, refused `cmd_vel`, ROS 2 send failures)
/// reaches the log.
const WARN_PERIOD: Duration = Duration::from_secs(1);

fn world_error(e: WorldError) -> RuntimeError {
    match e {
        WorldError::Params(p) => RuntimeError::Param(p),
        other => RuntimeError::stage(other),
    }
}

/// Runs the world stage the launcher started until SIGTERM; the last message on `sim/chase`
/// is the whole chase.
pub fn run() -> Result<(), RuntimeError> {
    let (node, params) = StageNode::<ipc::Service>::from_launcher::<WorldParams>("world")?;
    let mut world = World::new(&params).map_err(world_error)?;
    let states = node.output(topic::SIM_WORLD)?;
    let chase = node.output(topic::SIM_CHASE)?;
    let domain = params
        .ros2
        .domain_id_from_env()
        .map_err(RuntimeError::stage)?;
    let mut link = RobotLink::connect(&params.ros2, domain, &params.ros2.node_name)
        .map_err(RuntimeError::stage)?;
    tracing::info!(
        domain,
        node_name = %params.ros2.node_name,
        step_ms = params.step_ms,
        realtime_factor = params.realtime_factor,
        prey = params.prey_behaviour.name(),
        "world up"
    );

    let dt_s = params.step_us() as f64 * 1e-6;
    let mut pacer = Pacer::new(&params, clock::now_host_ns(), world.time_us());
    let mut gate = SummaryGate::default();
    let mut snapshot = Snapshot::default();
    let (mut behind_log, mut cmd_log, mut send_log) = (
        RateLimit::new(WARN_PERIOD),
        RateLimit::new(WARN_PERIOD),
        RateLimit::new(WARN_PERIOD),
    );
    let origin = |t_us: i64| Stamp {
        origin_t_us: t_us,
        origin_host_ns: clock::now_host_ns(),
        ..Stamp::default()
    };

    node.run(&[], Some(stage::tick_period(&params)), |wake| {
        if wake != Wake::Tick {
            return Ok(Flow::Continue);
        }
        let now = clock::now_host_ns();
        let plan = pacer.plan(now, world.time_us());
        for _ in 0..plan.steps {
            while let Some(cmd) = link.take_cmd_vel() {
                match stage::twist_from_ros(&cmd) {
                    Ok(twist) => world.set_predator_cmd(twist, world.time_us()),
                    // Malformed input is counted and ignored; the base keeps its last command.
                    Err(e) => {
                        node.counters().rejected();
                        if cmd_log.ready(now) {
                            tracing::warn!(error = %e, "cmd_vel rejected");
                        }
                    }
                }
            }
            let out = world.step(dt_s).map_err(RuntimeError::stage)?;
            let t_us = world.time_us();
            world.snapshot_into(&mut snapshot);
            states.publish(&origin(t_us), |m| {
                stage::fill_world_state(m, &snapshot, world.scene())
            })?;
            let sent = [
                out.scan.map(|s| link.send_scan(stage::laser_scan(s))),
                out.odom.map(|o| link.send_odom(stage::odometry(&o))),
            ];
            for e in sent.into_iter().flatten().filter_map(Result::err) {
                if send_log.ready(now) {
                    tracing::warn!(error = %e, "ROS 2 send failed");
                }
            }
            if let Some(c) = out.capture {
                tracing::info!(
                    t_s = c.t_s,
                    time_to_capture_s = c.time_to_capture_s,
                    captures = world.stats().captures,
                    "prey captured"
                );
            }
            if gate.due(world.stats(), t_us) {
                chase.publish(&origin(t_us), |m| {
                    stage::fill_chase_summary(m, world.stats(), t_us)
                })?;
            }
        }
        if plan.behind() && behind_log.ready(now) {
            tracing::warn!(
                lag_sim_ms = plan.lag_us as f64 / 1000.0,
                given_up_sim_s = pacer.slipped_us() as f64 * 1e-6,
                sim_time_s = world.time_s(),
                "world behind wall time: running slower than realtime_factor"
            );
        }
        Ok(Flow::Continue)
    })?;

    // The final score, so the newest summary is the whole chase.
    let t_us = world.time_us();
    chase.publish(&origin(t_us), |m| {
        stage::fill_chase_summary(m, world.stats(), t_us)
    })?;
    let stats = world.stats();
    tracing::info!(
        sim_time_s = stats.sim_time_s,
        captures = stats.captures,
        collisions = stats.collisions.total,
        distance_m = stats.distance_m,
        given_up_sim_s = pacer.slipped_us() as f64 * 1e-6,
        "world stopped"
    );
    Ok(())
}
