//! The stages built into `predator`: one row each, its name, its parameters and its entry point.
//!
//! A stage is absent from this table until it is really built; a config naming it gets an
//! "unknown stage" error, never a stand-in. Adding a stage is one row: its parameter type (a
//! [`StageParams`]) and its `node::run`.

use std::path::Path;

use predator_runtime::{CheckedParamsError, ParamError, StageParams};

/// Why a stage's `params` table was refused.
#[derive(Debug)]
pub enum ParamsError {
    /// Not the shape of the stage's parameter type (unknown key, wrong type).
    Toml(toml::de::Error),
    /// The right shape, but a value is refused.
    Invalid(ParamError),
    /// Checked, but not representable as JSON for the node process.
    Encode(serde_json::Error),
}

/// A stage built into `predator`.
pub struct BuiltinStage {
    /// The name a launch config uses (`stage = "sensor"`).
    pub name: &'static str,
    /// One line for `--help` and errors.
    pub about: &'static str,
    /// The topics it publishes (besides `runtime/stats`, which every node publishes).
    pub publishes: &'static [&'static str],
    /// Checks a `params` table and returns it as JSON for the node process; file paths in it
    /// are resolved against the launch config's folder (the second argument).
    pub check_params: fn(toml::de::Deserializer<'_>, &Path) -> Result<String, ParamsError>,
    /// Runs the stage in this process (`predator node STAGE`); it reads its parameters and its
    /// node from the launcher's environment.
    pub run: fn() -> Result<(), predator_runtime::RuntimeError>,
}

/// [`BuiltinStage::check_params`] for the parameter type `P`.
fn check<P: StageParams>(
    de: toml::de::Deserializer<'_>,
    base: &Path,
) -> Result<String, ParamsError> {
    let params = P::checked(de, base).map_err(|e| match e {
        CheckedParamsError::Shape(e) => ParamsError::Toml(e),
        CheckedParamsError::Value(e) => ParamsError::Invalid(e),
    })?;
    serde_json::to_string(&params).map_err(ParamsError::Encode)
}

/// [`BuiltinStage::check_params`] of the sensor: its parameters, and a replayed recording's
/// header (the format, the camera), so a file that is not a recording is refused by
/// `predator check` and before `launch` starts anything, not by the node after its start.
fn check_sensor(de: toml::de::Deserializer<'_>, base: &Path) -> Result<String, ParamsError> {
    let params = predator_sensor::SensorParams::checked(de, base).map_err(|e| match e {
        CheckedParamsError::Shape(e) => ParamsError::Toml(e),
        CheckedParamsError::Value(e) => ParamsError::Invalid(e),
    })?;
    if let predator_sensor::SourceParams::Aedat(replay) = &params.source {
        predator_sensor::recording::Recording::open(&replay.path).map_err(|e| {
            ParamsError::Invalid(ParamError::unusable(
                "path",
                replay.path.display(),
                HeaderError(e),
            ))
        })?;
    }
    serde_json::to_string(&params).map_err(ParamsError::Encode)
}

/// A recording whose header does not read. Its message leaves out the path, which the
/// parameter error that holds it names already.
#[derive(Debug, thiserror::Error)]
#[error("{}", reason(.0))]
struct HeaderError(#[source] predator_sensor::recording::RecordingError);

/// The cause of a recording error without its leading path.
fn reason(e: &predator_sensor::recording::RecordingError) -> String {
    use std::error::Error as _;
    match e.source() {
        Some(cause) => cause.to_string(),
        None => {
            let text = e.to_string();
            text.split_once(": ")
                .map_or(text.clone(), |(_, rest)| rest.to_string())
        }
    }
}

/// Every built-in stage, in pipeline order.
pub const STAGES: &[BuiltinStage] = &[
    BuiltinStage {
        name: "world",
        about: "the simulated arena: two Summit XL bodies, laser and odometry over ROS 2 as a real base, the prey's behaviour, captures",
        publishes: &["sim/world", "sim/chase"],
        check_params: check::<predator_world::WorldParams>,
        run: predator_world::node::run,
    },
    BuiltinStage {
        name: "sensor",
        about: "produces DVS event batches and APS frames (source = \"synthetic\", \"aedat\", \"dv_tcp\" or \"sim\")",
        publishes: &["dvs/events", "aps/frames", "truth/labels"],
        check_params: check_sensor,
        run: predator_sensor::node::run,
    },
    BuiltinStage {
        name: "accumulator",
        about: "turns DVS events into CNN inputs (5k-event histograms as PRED18)",
        publishes: &["cnn/input", "dvs/credit"],
        check_params: check::<predator_accumulator::AccumulatorParams>,
        run: predator_accumulator::node::run,
    },
    BuiltinStage {
        name: "inferencer",
        about: "PRED18's CNN on hand-written SIMD kernels: CNN inputs to the 10 class probabilities (weights in safetensors)",
        publishes: &["cnn/output"],
        check_params: check::<predator_inferencer::InferencerParams>,
        run: predator_inferencer::node::run,
    },
    BuiltinStage {
        name: "oracle",
        about: "perfect perception: CNN outputs from the ground truth (the controller's upper bound)",
        publishes: &["cnn/output"],
        check_params: check::<predator_oracle::OracleParams>,
        run: predator_oracle::node::run,
    },
    BuiltinStage {
        name: "extractor",
        about: "turns CNN outputs into the prey's angle and distance (PRED18's analog and digital decisions)",
        publishes: &["prey/position"],
        check_params: check::<predator_extractor::ExtractorParams>,
        run: predator_extractor::node::run,
    },
    BuiltinStage {
        name: "controller",
        about: "chases the prey: FSM with potential-field avoidance, cmd_vel over ROS 2 (stops on dead perception)",
        publishes: &["controller/state"],
        check_params: check::<predator_controller::ControllerParams>,
        run: predator_controller::node::run,
    },
];

/// The built-in stage called `name`.
pub fn find(name: &str) -> Option<&'static BuiltinStage> {
    STAGES.iter().find(|s| s.name == name)
}

/// The built-in stages that publish `topic`.
pub fn publishers_of(topic: &str) -> Vec<&'static str> {
    STAGES
        .iter()
        .filter(|s| s.publishes.contains(&topic))
        .map(|s| s.name)
        .collect()
}

/// The names of the built-in stages.
pub fn names() -> Vec<&'static str> {
    STAGES.iter().map(|s| s.name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_published_topic_is_a_predator_topic_and_each_stage_output_has_a_publisher() {
        for stage in STAGES {
            for topic in stage.publishes {
                assert!(
                    predator_messages::topic::info(topic).is_some(),
                    "{}: {topic}",
                    stage.name
                );
            }
        }
        for topic in predator_messages::topic::ALL {
            if topic.name != predator_messages::topic::NODE_STATS.name {
                assert!(!publishers_of(topic.name).is_empty(), "{}", topic.name);
            }
        }
        assert_eq!(publishers_of("cnn/output"), ["inferencer", "oracle"]);
    }
}
