//! `predator status`, `restart` and `stop`: requests to a running launcher.

use std::time::Duration;

use predator_messages::{
    fixed_text, text_of, ControlRequest, COMMAND_RESTART, COMMAND_STATUS, COMMAND_STOP,
};
use predator_runtime::Instance;

use super::instance;
use crate::control;
use crate::report::{self, NodeLine};

/// How long a status or stop request may take.
const QUICK: Duration = Duration::from_secs(5);
/// How long a restart may take: the node gets its stop timeout, then a new process starts.
const RESTART: Duration = Duration::from_secs(75);

/// The flags of `predator status`.
#[derive(Debug, clap::Args)]
pub struct StatusArgs {
    /// Instance name (default: the only running instance).
    #[arg(long)]
    pub name: Option<String>,
    /// One JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Only the latency from the sensor's publish to each stage's output (to the Twist written
    /// for the controller): p50, p90 and p99 over each node's last interval, in the order the
    /// data flows.
    #[arg(long)]
    pub latency: bool,
}

/// The flags of `predator restart`.
#[derive(Debug, clap::Args)]
pub struct RestartArgs {
    /// The node (its name in the launch config).
    pub node: String,
    /// Instance name (default: the only running instance).
    #[arg(long)]
    pub name: Option<String>,
}

/// The flags of `predator stop`.
#[derive(Debug, clap::Args)]
pub struct StopArgs {
    /// Instance name (default: the only running instance).
    #[arg(long)]
    pub name: Option<String>,
}

/// `predator status`.
pub fn status(args: &StatusArgs) -> anyhow::Result<()> {
    let instance: &Instance = &instance(args.name.as_deref())?;
    let json = args.json;
    let reply = control::call(
        instance,
        ControlRequest {
            command: COMMAND_STATUS,
            ..ControlRequest::default()
        },
        QUICK,
    )?;
    control::check(&reply)?;
    let nodes = &reply.nodes[..(reply.node_count as usize).min(reply.nodes.len())];
    if args.latency {
        let chain = crate::latency::chain(nodes);
        if json {
            let v = serde_json::json!({ "instance": instance.name(), "latency": chain });
            println!("{v}");
        } else {
            print!("{}", crate::latency::table(&chain));
        }
        return Ok(());
    }
    if json {
        let lines: Vec<_> = nodes.iter().map(NodeLine::of).collect();
        let v = serde_json::json!({
            "instance": instance.name(),
            "launcher_pid": reply.launcher_pid,
            "uptime_s": reply.uptime_ms as f64 / 1000.0,
            "nodes": lines,
        });
        println!("{v}");
    } else {
        println!(
            "instance `{}` (launcher pid {}, up {:.1} s)",
            instance.name(),
            reply.launcher_pid,
            reply.uptime_ms as f64 / 1000.0
        );
        print!("{}", report::table(nodes));
    }
    Ok(())
}

/// `predator restart NODE`.
pub fn restart(args: &RestartArgs) -> anyhow::Result<()> {
    let instance: &Instance = &instance(args.name.as_deref())?;
    let node: &str = &args.node;
    let reply = control::call(
        instance,
        ControlRequest {
            command: COMMAND_RESTART,
            node: fixed_text(node),
            ..ControlRequest::default()
        },
        RESTART,
    )?;
    control::check(&reply)?;
    println!("{}", text_of(&reply.message));
    Ok(())
}

/// `predator stop`.
pub fn stop(args: &StopArgs) -> anyhow::Result<()> {
    let instance: &Instance = &instance(args.name.as_deref())?;
    let reply = control::call(
        instance,
        ControlRequest {
            command: COMMAND_STOP,
            ..ControlRequest::default()
        },
        QUICK,
    )?;
    control::check(&reply)?;
    // The launcher answers before it stops the nodes; wait until it is gone.
    let deadline = std::time::Instant::now() + Duration::from_secs(70);
    while crate::registry::running()
        .iter()
        .any(|e| e.name == instance.name())
    {
        if std::time::Instant::now() >= deadline {
            anyhow::bail!("instance `{}` is still stopping", instance.name());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // The launcher removes the instance's files when it ends, but leaves them while another
    // node of the instance is alive, and this command's own node may still have been going
    // away then (a loaded machine): with the launcher gone, whoever is last cleans up. Files a
    // live probe holds stay.
    if let Err(e) = crate::cleanup::finish(instance) {
        tracing::warn!(error = %e, "cannot clean up the instance's iceoryx2 files");
    }
    println!("stopped instance `{}`", instance.name());
    Ok(())
}
