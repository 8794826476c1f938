//! The command line.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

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

/// `predator recording ...`.
#[derive(Debug, Subcommand)]
pub enum RecordingCommand {
    /// Format, camera, duration, event/frame/IMU counts, skipped items and the event rate over
    /// time of a recording (AEDAT 2.0, 3.1 or 4.0).
    Info {
        /// The recording.
        file: PathBuf,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the synthetic scene as an AEDAT 2.0 recording, with its ground truth as a
    /// TargetLabeler file beside it (`<stem>-targets.txt`), as PRED18 ships its data.
    Synth {
        /// The recording to write (e.g. synth.aedat).
        out: PathBuf,
        /// Seconds of recording time.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Seed of the scene.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// APS frames per second of recording time (0: events only).
        #[arg(long, value_name = "HZ", default_value_t = 0.0)]
        aps_hz: f64,
    },
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Start the nodes of a launch config and supervise them until Ctrl-C, `predator stop` or
    /// --duration. Prints a report of the run at the end.
    Launch {
        /// The launch config (TOML), e.g. config/sim.toml.
        config: PathBuf,
        /// Instance name (default: the config's `name`). Instances with different names run
        /// side by side without seeing each other's data.
        #[arg(long)]
        name: Option<String>,
        /// Stop cleanly after this many seconds.
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// Print the final report as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Check a launch config (keys, types, stages, parameters, files) without starting anything.
    Check {
        /// The launch config (TOML).
        config: PathBuf,
    },
    /// Show every node of a running instance: stage, pid, state, uptime, restarts, rates, drops,
    /// latency.
    Status {
        /// Instance name (default: the only running instance).
        #[arg(long)]
        name: Option<String>,
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Restart one node, rereading its section of the launch config (a changed parameter takes
    /// effect); the other nodes keep running untouched.
    Restart {
        /// The node (its name in the launch config).
        node: String,
        /// Instance name (default: the only running instance).
        #[arg(long)]
        name: Option<String>,
    },
    /// Stop a running instance cleanly (every node, then its iceoryx2 files).
    Stop {
        /// Instance name (default: the only running instance).
        #[arg(long)]
        name: Option<String>,
    },
    /// Without SERVICE: list the instance's services with type and rate. With SERVICE (e.g.
    /// cnn/input): attach to it as a late joiner that can never slow the stage, and print each
    /// sample with its rate and latency from the origin sensor timestamp.
    Probe {
        /// The service, by topic (dvs/events, cnn/input, runtime/stats, ...).
        service: Option<String>,
        /// Instance name (default: the only running instance).
        #[arg(long)]
        name: Option<String>,
        /// Exactly one JSON object per sample per line (or per service when listing).
        #[arg(long)]
        json: bool,
        /// Stop after N samples.
        #[arg(long, value_name = "N")]
        count: Option<u64>,
        /// Stop after this many seconds.
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// Draw images (CNN inputs) in the terminal.
        #[arg(long)]
        show: bool,
        /// Wait this long for the service to appear.
        #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
        wait: f64,
        /// When listing: measure rates over this many seconds.
        #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
        window: f64,
    },
    /// Run the accumulator offline over a recording (same code, same default parameters as the
    /// live stage) and write the CNN inputs as PNG images (one each, and grid.png), or with
    /// --json one JSON object per input per line (with the ground-truth class when a
    /// TargetLabeler file lies beside the recording).
    Frames(FramesArgs),
    /// Recordings: look inside one, or make one.
    Recording {
        /// What to do with recordings.
        #[command(subcommand)]
        command: RecordingCommand,
    },
    /// List the built-in stages.
    Stages,
    /// Run one built-in stage in this process (the launcher starts nodes this way; it reads
    /// PREDATOR_INSTANCE, PREDATOR_NODE and PREDATOR_PARAMS).
    Node {
        /// The stage.
        stage: String,
    },
}

/// The flags of `predator frames`.
#[derive(Debug, Args)]
pub struct FramesArgs {
    /// The recording (AEDAT 2.0 as jAER writes it, 3.1 or 4.0).
    pub recording: PathBuf,
    /// Folder for the PNG images.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// One JSON object per CNN input per line on stdout.
    #[arg(long)]
    pub json: bool,
    /// Take the accumulator parameters from this launch config.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The accumulator node of that config.
    #[arg(long, default_value = "accumulator")]
    pub node: String,
    /// The TargetLabeler file (default: `<recording>-targets.txt` beside it, if present).
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// Stop after N inputs.
    #[arg(long, value_name = "N")]
    pub max: Option<u64>,
}
