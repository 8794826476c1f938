//! The `predator` command: launch a node set from a config, supervise it, control it from
//! another terminal, and probe any stage's output while it runs.
//!
//! - [`config`]: launch configs, checked whole before anything starts.
//! - [`supervisor`], [`restart`], [`process`]: the node processes and their restart policies.
//! - [`control`]: the launcher's request-response channel (status, restart, stop).
//! - [`probe`]: how samples are shown (text, JSON, terminal images).
//! - [`stages`]: the stages built into the binary.
//! - [`command`]: one module per subcommand; [`cli`]: the flags.
#![warn(missing_docs)]

pub mod cleanup;
pub mod cli;
pub mod command;
pub mod config;
pub mod control;
pub mod images;
pub mod probe;
pub mod process;
pub mod registry;
pub mod report;
pub mod restart;
pub mod stages;
pub mod supervisor;
pub mod truth;

use std::time::Duration;

use anyhow::{bail, Context};
use cli::Command;
use predator_runtime::Instance;

/// Runs one parsed command line.
pub fn run(cli: cli::Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Launch {
            config,
            name,
            duration,
            json,
        } => {
            predator_runtime::logging::init("launcher");
            let _span = tracing::info_span!("launcher").entered();
            command::launch::run(command::launch::LaunchOptions {
                config,
                name,
                duration: duration.map(seconds).transpose()?,
                json,
            })
        }
        Command::Check { config } => {
            let cfg = config::load(&config)?;
            println!(
                "{}: ok: instance `{}`, {} nodes: {}",
                config.display(),
                cfg.name,
                cfg.nodes.len(),
                cfg.nodes
                    .iter()
                    .map(|n| format!("{} ({})", n.name, n.stage_label()))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            Ok(())
        }
        Command::Status { name, json } => {
            command::control::status(&instance(name.as_deref())?, json)
        }
        Command::Restart { node, name } => {
            command::control::restart(&instance(name.as_deref())?, &node)
        }
        Command::Stop { name } => command::control::stop(&instance(name.as_deref())?),
        Command::Probe {
            service,
            name,
            json,
            count,
            duration,
            show,
            wait,
            window,
        } => {
            predator_runtime::logging::init("probe");
            let instance = instance(name.as_deref())?;
            let result = match service {
                None => command::probe::list(&instance, seconds(window)?, json),
                Some(service) => command::probe::echo(
                    &instance,
                    &command::probe::EchoOptions {
                        service,
                        json,
                        count,
                        duration: duration.map(seconds).transpose()?,
                        show,
                        wait: seconds(wait)?,
                    },
                ),
            };
            // A probe of an instance that is not running must not leave its files behind.
            if !registry::running()
                .iter()
                .any(|e| e.name == instance.name())
            {
                cleanup::finish(&instance)?;
            }
            result
        }
        Command::Frames(args) => command::frames::run(&args),
        Command::Recording { command } => match command {
            cli::RecordingCommand::Info { file, json } => {
                command::recording::print_info(&file, json)
            }
            cli::RecordingCommand::Synth {
                out,
                seconds,
                seed,
                aps_hz,
            } => {
                if !(seconds.is_finite() && seconds > 0.0) {
                    bail!("--seconds must be positive");
                }
                if !(aps_hz.is_finite() && (0.0..=1000.0).contains(&aps_hz)) {
                    bail!("--aps-hz must be in 0..=1000");
                }
                command::recording::synth(&out, seconds, seed, aps_hz)
            }
        },
        Command::Stages => {
            for s in stages::STAGES {
                println!("{:<14} {}", s.name, s.about);
            }
            Ok(())
        }
        Command::Node { stage } => {
            let node =
                std::env::var(predator_messages::env::NODE).unwrap_or_else(|_| stage.clone());
            predator_runtime::logging::init(&node);
            // Every line of this process names the node: the launcher's terminal shows all nodes.
            let _span = tracing::info_span!("node", name = %node).entered();
            let found = stages::find(&stage).with_context(|| {
                format!(
                    "unknown stage `{stage}` (built-in: {})",
                    stages::names().join(", ")
                )
            })?;
            let params =
                std::env::var(predator_messages::env::PARAMS).unwrap_or_else(|_| "{}".into());
            (found.run)(&params).with_context(|| format!("node `{node}` (stage {stage})"))
        }
    }
}

fn seconds(s: f64) -> anyhow::Result<Duration> {
    if !(s.is_finite() && s >= 0.0) {
        bail!("{s} is not a number of seconds");
    }
    Ok(Duration::from_secs_f64(s))
}

fn instance(name: Option<&str>) -> anyhow::Result<Instance> {
    // The launcher may have started from an iceoryx2 config file; the registry knows which.
    let (name, iceoryx2_config) = registry::resolve(name)?;
    Ok(Instance::new(&name, iceoryx2_config.as_deref())?)
}
