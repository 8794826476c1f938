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
pub mod record;
pub mod recording;
pub mod replay;
pub mod sim;
pub mod sim_chase;
pub mod stages;
pub mod train;
pub mod view;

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

/// A flag's input file (clap value parser): a path to a regular file, so that a directory or a
/// missing file is refused by name before the command starts (every input-file argument uses
/// it).
pub fn input_file(text: &str) -> Result<std::path::PathBuf, String> {
    let path = std::path::PathBuf::from(text);
    match predator_runtime::FileProblem::of(&path) {
        None => Ok(path),
        Some(problem) => Err(problem.to_string()),
    }
}

/// The running instance called `name`, or the only one running.
pub fn instance(name: Option<&str>) -> anyhow::Result<Instance> {
    // The launcher may have started from an iceoryx2 config file; the registry knows which.
    let (name, iceoryx2_config) = crate::registry::resolve(name)?;
    Ok(Instance::new(&name, iceoryx2_config.as_deref())?)
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_input_file_argument_refuses_a_directory_and_a_missing_file_by_name() {
        let dir = std::env::temp_dir();
        assert_eq!(
            super::input_file(dir.to_str().unwrap()).unwrap_err(),
            "is a directory, not a file"
        );
        assert_eq!(
            super::input_file("/nonexistent/predator-file").unwrap_err(),
            "no such file"
        );
        let file = dir.join(format!("predator-input-{}", std::process::id()));
        std::fs::write(&file, b"x").unwrap();
        assert_eq!(super::input_file(file.to_str().unwrap()).unwrap(), file);
        std::fs::remove_file(&file).unwrap();
    }
}
