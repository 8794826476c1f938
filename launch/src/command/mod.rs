//! One module per subcommand, each with its flags (`...Args`) and its `run`.

use std::time::Duration;

use predator_runtime::Instance;

pub mod chase_feed;
pub mod check;
pub mod codegen;
pub mod control;
pub mod dataset;
pub mod eval;
pub mod frames;
pub mod launch;
pub mod model;
pub mod node;
pub mod probe;
pub mod recording;
pub mod sim;
pub mod stages;
pub mod train;

/// A flag's number of seconds (clap value parser): finite and not negative.
pub fn seconds(text: &str) -> Result<Duration, String> {
    let s: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    if !(s.is_finite() && s >= 0.0) {
        return Err(format!("{s} is not a number of seconds"));
    }
    Ok(Duration::from_secs_f64(s))
}

/// The running instance called `name`, or the only one running.
pub fn instance(name: Option<&str>) -> anyhow::Result<Instance> {
    // The launcher may have started from an iceoryx2 config file; the registry knows which.
    let (name, iceoryx2_config) = crate::registry::resolve(name)?;
    Ok(Instance::new(&name, iceoryx2_config.as_deref())?)
}
