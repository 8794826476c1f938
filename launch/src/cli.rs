//! The command line: the top-level parser and the list of subcommands. Each subcommand's flags
//! live beside its code in [`crate::command`].

use clap::{Parser, Subcommand};

use crate::command::{
    check, codegen, control, dataset, eval, frames, launch, model, node, probe, record, recording,
    replay, sim, stages, train, view,
};

/// predator: a robot that chases another robot with an event camera.
///
/// The pipeline runs as independent processes passing data through iceoryx2 shared memory
/// (sensor -> accumulator -> ...). `launch` starts a node set from a config and supervises it;
/// from another terminal, `status`, `restart`, `stop` and `probe` act on the running instance
/// (named by --name, or the only one running).
#[derive(Debug, Parser)]
#[command(name = "predator", version, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Start the nodes of a launch config and supervise them until Ctrl-C, `predator stop` or
    /// --duration. Prints a report of the run at the end.
    Launch(launch::LaunchArgs),
    /// Check a launch config (keys, types, stages, parameters, files) without starting anything.
    Check(check::CheckArgs),
    /// Show every node of a running instance: stage, pid, state, uptime, restarts, rates, drops,
    /// latency.
    Status(control::StatusArgs),
    /// Restart one node, rereading its section of the launch config (a changed parameter takes
    /// effect); the other nodes keep running untouched.
    Restart(control::RestartArgs),
    /// Stop a running instance cleanly (every node, then its iceoryx2 files).
    Stop(control::StopArgs),
    /// Without SERVICE: list the instance's services with type and rate. With SERVICE (e.g.
    /// cnn/input): attach to it as a late joiner that can never slow the stage, and print each
    /// sample with its rate and latency from the origin sensor timestamp.
    Probe(probe::ProbeArgs),
    /// Record services of a running instance (default: every predator topic it has) into one
    /// MCAP file that Foxglove and the `mcap` tools read: each service a JSON channel with a
    /// JSON Schema from its layout, CNN inputs and APS frames also as sensor_msgs/msg/Image, the
    /// controllers' ROS 2 topics (cmd_vel, scan, odom) as rosbag2 writes them, the launch
    /// config attached. A late joiner like the probe: it never slows a stage; samples it
    /// missed are counted per channel. Ends on Ctrl-C, SIGTERM, --duration or when the instance
    /// stops, with a summary (--json for scripts). A recorder killed with `kill -9` leaves a file
    /// readable up to its last chunk (chunks close every second).
    Record(record::RecordArgs),
    /// Republish the services of an MCAP trial (from `record`) into a running instance, paced by
    /// the recorded times (--speed; gaps over --max-gap skipped), so a changed stage can be run
    /// against a recorded trial: e.g. `replay trial.mcap --services cnn/input` into an instance
    /// with a new inferencer. Each sample gets the replay's own stamp (seq from 0, host times
    /// now, the sensor time kept); node counters and credits only when named.
    Replay(replay::ReplayArgs),
    /// A live picture of a running instance in the terminal (works over SSH): the CNN input,
    /// the ten CNN outputs, the prey's angle and distance, the controller's state, stop reason
    /// and command, and every node's state, rates, drops and latency. It attaches as the probe
    /// does, so it never slows a stage; q, Esc or Ctrl-C quits and restores the terminal.
    View(view::ViewArgs),
    /// Run the accumulator offline over a recording (same code, same default parameters as the
    /// live stage) and write the CNN inputs as PNG images (one each, and grid.png), or with
    /// --json one JSON object per input per line (with the ground-truth class when a
    /// TargetLabeler file lies beside the recording).
    Frames(frames::FramesArgs),
    /// Recordings: look inside one, or make one.
    Recording {
        /// What to do with recordings.
        #[command(subcommand)]
        command: recording::RecordingCommand,
    },
    /// The simulator alone: chases recorded as PRED18's data ships (AEDAT 2.0 + labels), and
    /// what the simulated camera rendered.
    Sim {
        /// What to do.
        #[command(subcommand)]
        command: sim::SimCommand,
    },
    /// The CNN's weights: look inside, export to ONNX, import jAER's XML.
    Model {
        /// What to do with weights.
        #[command(subcommand)]
        command: model::ModelCommand,
    },
    /// CNN datasets from labelled recordings (the accumulator's own code).
    Dataset {
        /// What to do.
        #[command(subcommand)]
        command: dataset::DatasetCommand,
    },
    /// Train the CNN on a dataset (runs `predator-train`, built apart because it holds burn:
    /// `cargo build --release -p predator-train`).
    Train(train::TrainArgs),
    /// A model's 10-class accuracy (overall, DVS, APS), confusion matrix and bearing error on a
    /// dataset's test split or on labelled recordings.
    Eval(eval::EvalArgs),
    /// List the built-in stages.
    Stages,
    /// Write what is generated from the messages crate: `python` writes the Python kit's
    /// payloads, topics, settings and constants (bindings/python/predator/_generated.py) and the
    /// layout table (docs/payload-layouts.md); --check only compares.
    Codegen(codegen::CodegenArgs),
    /// Run one built-in stage in this process: how the launcher starts its nodes (hidden from
    /// --help; it reads PREDATOR_INSTANCE, PREDATOR_NODE and PREDATOR_PARAMS).
    #[command(hide = true)]
    Node(node::NodeArgs),
}

impl Command {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            Self::Launch(args) => launch::run(&args),
            Self::Check(args) => check::run(&args),
            Self::Status(args) => control::status(&args),
            Self::Restart(args) => control::restart(&args),
            Self::Stop(args) => control::stop(&args),
            Self::Probe(args) => probe::run(&args),
            Self::Record(args) => record::run(&args),
            Self::Replay(args) => replay::run(&args),
            Self::View(args) => view::run(&args),
            Self::Frames(args) => frames::run(&args),
            Self::Recording { command } => command.run(),
            Self::Sim { command } => command.run(),
            Self::Model { command } => command.run(),
            Self::Dataset { command } => command.run(),
            Self::Train(args) => train::run(&args),
            Self::Eval(args) => eval::run(&args),
            Self::Stages => stages::run(),
            Self::Codegen(args) => codegen::run(&args),
            Self::Node(args) => node::run(&args),
        }
    }
}

/// The text of a failed command's error: its chain of causes joined by `: `, each cause once. An
/// error whose own message already ends with its cause's (`path: {source}` and a `#[source]`)
/// would otherwise print the cause twice (`X: msg: msg`), as `{:#}` does.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.ends_with(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::error_text;

    /// An error that repeats its cause in its message, as `#[error("{path}: {source}")]` does.
    #[derive(Debug, thiserror::Error)]
    #[error("scene.aedat: {source}")]
    struct Repeats {
        #[source]
        source: std::io::Error,
    }

    #[test]
    fn each_cause_of_an_error_is_printed_once() {
        let io = std::io::Error::other("Is a directory (os error 21)");
        let e = anyhow::Error::new(Repeats { source: io }).context("cannot read the recording");
        assert_eq!(
            error_text(&e),
            "cannot read the recording: scene.aedat: Is a directory (os error 21)"
        );
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_text(&plain), "outer: inner");
    }
}
