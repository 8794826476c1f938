//! The stages built into `predator`: their names, parameter checks and entry points.
//!
//! A stage is absent from this table until it is really built; a config naming it gets an
//! "unknown stage" error, never a stand-in.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Why a stage's `params` table was refused.
#[derive(Debug)]
pub enum ParamsError {
    /// Not the shape of the stage's parameter type (unknown key, wrong type).
    Toml(toml::de::Error),
    /// The right shape, but a value out of range.
    Invalid {
        /// The parameter, as spelled in the config.
        parameter: String,
        /// What is wrong.
        message: String,
    },
}

/// A stage built into `predator`.
pub struct BuiltinStage {
    /// The name a launch config uses (`stage = "sensor"`).
    pub name: &'static str,
    /// One line for `--help` and errors.
    pub about: &'static str,
    /// Checks a `params` table and returns it as JSON for the node process; file paths in it
    /// are resolved against the launch config's folder (the second argument).
    pub check_params: fn(toml::de::Deserializer<'_>, &Path) -> Result<String, ParamsError>,
    /// Runs the stage in this process (`predator node STAGE`), with its params as JSON.
    pub run: fn(&str) -> anyhow::Result<()>,
}

fn check<P: DeserializeOwned + Serialize>(
    de: toml::de::Deserializer<'_>,
    validate: impl FnOnce(&mut P) -> Result<(), (String, String)>,
) -> Result<String, ParamsError> {
    let mut params = P::deserialize(de).map_err(ParamsError::Toml)?;
    validate(&mut params)
        .map_err(|(parameter, message)| ParamsError::Invalid { parameter, message })?;
    serde_json::to_string(&params).map_err(|e| ParamsError::Invalid {
        parameter: String::new(),
        message: e.to_string(),
    })
}

fn check_sensor(de: toml::de::Deserializer<'_>, base: &Path) -> Result<String, ParamsError> {
    check::<predator_sensor::SensorParams>(de, |p| {
        p.resolve(base)
            .map_err(|e| (e.parameter().to_string(), e.to_string()))
    })
}

fn check_accumulator(de: toml::de::Deserializer<'_>, _base: &Path) -> Result<String, ParamsError> {
    check::<predator_accumulator::AccumulatorParams>(de, |p| {
        p.validate()
            .map_err(|e| (e.parameter().to_string(), e.to_string()))
    })
}

fn check_extractor(de: toml::de::Deserializer<'_>, _base: &Path) -> Result<String, ParamsError> {
    check::<predator_extractor::ExtractorParams>(de, |p| {
        p.validate()
            .map_err(|e| (e.parameter().to_string(), e.to_string()))
    })
}

fn check_controller(de: toml::de::Deserializer<'_>, _base: &Path) -> Result<String, ParamsError> {
    check::<predator_controller::ControllerParams>(de, |p| {
        p.validate()
            .map_err(|e| (e.parameter().to_string(), e.to_string()))
    })
}

/// Every built-in stage, in pipeline order.
pub const STAGES: &[BuiltinStage] = &[
    BuiltinStage {
        name: "sensor",
        about: "produces DVS event batches and APS frames (source = \"synthetic\", \"aedat\" or \"dv_tcp\")",
        check_params: check_sensor,
        run: |params| Ok(predator_sensor::node::run(params)?),
    },
    BuiltinStage {
        name: "accumulator",
        about: "turns DVS events into CNN inputs (5k-event histograms as PRED18)",
        check_params: check_accumulator,
        run: |params| Ok(predator_accumulator::node::run(params)?),
    },
    BuiltinStage {
        name: "extractor",
        about: "turns CNN outputs into the prey's angle and distance (PRED18's analog and digital decisions)",
        check_params: check_extractor,
        run: |params| Ok(predator_extractor::node::run(params)?),
    },
    BuiltinStage {
        name: "controller",
        about: "chases the prey: FSM with potential-field avoidance, cmd_vel over ROS 2 (stops on dead perception)",
        check_params: check_controller,
        run: |params| Ok(predator_controller::node::run(params)?),
    },
];

/// The built-in stage called `name`.
pub fn find(name: &str) -> Option<&'static BuiltinStage> {
    STAGES.iter().find(|s| s.name == name)
}

/// The names of the built-in stages.
pub fn names() -> Vec<&'static str> {
    STAGES.iter().map(|s| s.name).collect()
}
