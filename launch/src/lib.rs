//! The `predator` command: launch a node set from a config, supervise it, control it from
//! another terminal, and probe any stage's output while it runs.
//!
//! - [`config`]: launch configs, checked whole before anything starts.
//! - [`supervisor`], [`restart`], [`process`]: the node processes and their restart policies.
//! - [`control`]: the launcher's request-response channel (status, restart, stop).
//! - [`latency`]: each stage's latency from the sensor, along the chain.
//! - [`probe`]: how samples are shown (text, JSON, terminal images).
//! - [`stages`]: the stages built into the binary.
//! - [`view`]: what `predator view` draws, a pure function of its state.
//! - [`codegen`]: the Python kit's generated module and the layout table, from `messages/`.
//! - [`trial`]: MCAP trials (`predator record`, `recording info`).
//! - [`command`]: one module per subcommand, each with its flags; [`cli`]: the list of them.
#![warn(missing_docs)]

pub mod chase;
pub mod cleanup;
pub mod cli;
pub mod codegen;
pub mod command;
pub mod config;
pub mod control;
pub mod images;
pub mod latency;
pub mod probe;
pub mod process;
pub mod progress;
pub mod registry;
pub mod report;
pub mod restart;
pub mod ros_domain;
pub mod stages;
pub mod supervisor;
pub mod trial;
pub mod view;

/// Runs one parsed command line.
pub fn run(cli: cli::Cli) -> anyhow::Result<()> {
    cli.command.run()
}
