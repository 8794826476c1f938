//! The world's behaviour through its public API, one test per behaviour.

mod behaviours;
mod capture;
mod collisions;
mod determinism;
mod kinematics;
mod laser;
mod params;

use predator_world::{Pose, PreyBehaviour, Twist, World, WorldParams};

/// The default arena with the predator and the prey placed by hand; the prey holds its place
/// (`waypoints` with a single waypoint where it starts), so only what a test does moves.
pub fn placed(predator: Pose, prey: Pose) -> WorldParams {
    WorldParams {
        predator_start: Some(predator),
        prey_start: Some(prey),
        prey_behaviour: PreyBehaviour::Waypoints,
        prey: predator_world::PreyParams {
            waypoints: vec![[prey.x_m, prey.y_m]],
            ..Default::default()
        },
        ..WorldParams::default()
    }
}

/// Steps `world` for `seconds` at 1 ms, the predator commanded `cmd` at every step.
pub fn drive(world: &mut World, cmd: Twist, seconds: f64) {
    for _ in 0..(seconds * 1000.0).round() as usize {
        world.set_predator_cmd(cmd, world.time_us());
        world.step(0.001).expect("valid step");
    }
}

/// Steps `world` for `seconds` at 1 ms without commanding the predator.
pub fn run(world: &mut World, seconds: f64) {
    for _ in 0..(seconds * 1000.0).round() as usize {
        world.step(0.001).expect("valid step");
    }
}
