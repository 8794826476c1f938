//! `predator launch`: start an instance's nodes and supervise them until stopped.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ipc, CallbackProgression, WaitSetBuilder};
use predator_messages::{
    fixed_text, text_of, ControlReply, NodeStats, COMMAND_RESTART, COMMAND_STATUS, COMMAND_STOP,
    NODE_RUNNING, STATS_QOS,
};
use predator_runtime::Instance;

use crate::cleanup;
use crate::config::{self, LaunchConfig};
use crate::control::{self, ControlServer, PendingRequest};
use crate::registry;
use crate::report;
use crate::supervisor::{Event, Supervisor};

/// How often the launcher looks at its children (exit detection, restart timing).
const SUPERVISE_PERIOD: Duration = Duration::from_millis(10);

/// Options of `predator launch`.
pub struct LaunchOptions {
    /// The launch config.
    pub config: PathBuf,
    /// Instance name instead of the config's.
    pub name: Option<String>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Print the final report as JSON.
    pub json: bool,
}

struct PendingRestart {
    request: PendingRequest,
    node: usize,
    generation: u64,
}

/// Runs `predator launch`.
pub fn run(opts: LaunchOptions) -> anyhow::Result<()> {
    let cfg = config::load(&opts.config)?;
    let name = opts.name.clone().unwrap_or_else(|| cfg.name.clone());
    let instance = Instance::new(&name, cfg.iceoryx2_config.as_deref())?;

    let stale = cleanup::remove_dead_nodes(&instance)?;
    if stale.removed > 0 {
        tracing::info!(
            removed = stale.removed,
            "removed resources of dead nodes of this instance"
        );
    }
    if let Some(pid) = stale.alive_launcher {
        bail!("instance `{name}` is already running (launcher pid {pid}); stop it with `predator stop --name {name}`, or launch with another --name");
    }

    let node = instance.create_node::<ipc::Service>("launcher")?;
    let control = ControlServer::create(&node, &instance)?;
    let stats = stats_subscriber(&node, &instance)?;
    let _registration = registry::register(&registry::Entry {
        name: name.clone(),
        pid: std::process::id(),
        config: cfg.path.display().to_string(),
        iceoryx2_config: cfg
            .iceoryx2_config
            .as_ref()
            .map(|p| p.display().to_string()),
    })?;

    let exe = std::env::current_exe().context("cannot find the predator binary")?;
    let mut sup = Supervisor::new(instance.clone(), exe, cfg.stop_timeout, cfg.nodes.clone());
    tracing::info!(instance = %name, config = %cfg.path.display(), nodes = cfg.nodes.len(), "launching");

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("cannot create waitset: {e:?}"))?;
    let control_guard = waitset
        .attach_notification(control.listener())
        .map_err(|e| anyhow!("cannot wait on control events: {e:?}"))?;
    let tick = waitset
        .attach_interval(SUPERVISE_PERIOD)
        .map_err(|e| anyhow!("cannot attach timer: {e:?}"))?;

    let started = Instant::now();
    let mut pending: Vec<PendingRestart> = Vec::new();
    let mut stop_replies: Vec<PendingRequest> = Vec::new();
    let mut stop_reason = "signal";
    let mut last_cleanup = Instant::now();
    let outcome = waitset.wait_and_process(|id| {
        if id.has_event_from(&control_guard) {
            while let Some(request) = control.receive() {
                match request.payload().command {
                    COMMAND_STATUS => control::answer(request, &reply(&sup, true, "")),
                    COMMAND_RESTART => {
                        let node_name = text_of(&request.payload().node);
                        match restart(&mut sup, &opts.config, &node_name) {
                            Ok(i) => pending.push(PendingRestart {
                                request,
                                node: i,
                                generation: sup.nodes()[i].generation,
                            }),
                            Err(e) => {
                                control::answer(request, &reply(&sup, false, &format!("{e:#}")))
                            }
                        }
                    }
                    COMMAND_STOP => {
                        stop_reason = "stop command";
                        stop_replies.push(request);
                    }
                    other => control::answer(
                        request,
                        &reply(&sup, false, &format!("unknown command {other}")),
                    ),
                }
            }
        }
        if id.has_event_from(&tick) {
            for event in sup.poll() {
                log_event(&event);
            }
            while let Ok(Some(sample)) = stats.receive() {
                sup.take_stats(*sample.payload());
            }
            answer_restarts(&sup, &mut pending);
            if last_cleanup.elapsed() >= Duration::from_secs(1) {
                node.try_cleanup_dead_nodes();
                last_cleanup = Instant::now();
            }
            if opts.duration.is_some_and(|d| started.elapsed() >= d) {
                stop_reason = "duration elapsed";
                return CallbackProgression::Stop;
            }
        }
        if stop_replies.is_empty() {
            CallbackProgression::Continue
        } else {
            CallbackProgression::Stop
        }
    });
    if let Err(e) = &outcome {
        tracing::error!(error = ?e, "launcher wait failed; stopping the nodes");
    }
    tracing::info!(instance = %name, reason = stop_reason, "stopping");
    for request in stop_replies.drain(..) {
        control::answer(request, &reply(&sup, true, "stopping"));
    }
    // The last counters, for the report.
    while let Ok(Some(sample)) = stats.receive() {
        sup.take_stats(*sample.payload());
    }
    let mut final_status: Vec<_> = (0..sup.nodes().len()).map(|i| sup.status(i)).collect();
    for event in sup.stop_all() {
        log_event(&event);
    }
    // Each node publishes its final counters as it exits: the report uses those.
    while let Ok(Some(sample)) = stats.receive() {
        sup.take_stats(*sample.payload());
    }
    for (i, status) in final_status.iter_mut().enumerate() {
        if let Some(s) = sup.stats(i) {
            status.stats = s;
            status.has_stats = 1;
        }
    }
    for p in pending.drain(..) {
        control::answer(p.request, &reply(&sup, false, "the instance is stopping"));
    }

    drop(tick);
    drop(control_guard);
    drop(waitset);
    drop(stats);
    drop(control);
    drop(node);
    let leftovers = cleanup::finish(&instance)?;
    if !leftovers.is_empty() {
        tracing::warn!(
            files = leftovers.len(),
            "iceoryx2 files of the instance are still in use by other processes (probes?)"
        );
    }
    report::print(&name, started.elapsed(), &final_status, opts.json);
    Ok(())
}

fn stats_subscriber(
    node: &iceoryx2::prelude::Node<ipc::Service>,
    instance: &Instance,
) -> anyhow::Result<Subscriber<ipc::Service, NodeStats, ()>> {
    predator_runtime::open_stats(node, instance)?
        .subscriber_builder()
        .buffer_size(STATS_QOS.subscriber_max_buffer)
        .create()
        .map_err(|e| anyhow!("cannot subscribe to the node counters: {e:?}"))
}

/// Rereads the config and restarts node `name` with its new section.
fn restart(sup: &mut Supervisor, config_path: &Path, name: &str) -> anyhow::Result<usize> {
    let i = sup.index_of(name).ok_or_else(|| {
        let known: Vec<_> = sup.nodes().iter().map(|n| n.spec.name.as_str()).collect();
        anyhow!(
            "no node `{name}` in this instance (nodes: {})",
            known.join(", ")
        )
    })?;
    let cfg: LaunchConfig =
        config::load(config_path).context("the config no longer checks; nothing restarted")?;
    let spec = cfg.node(name).cloned().ok_or_else(|| {
        anyhow!(
            "node `{name}` is no longer in {}; nothing restarted",
            config_path.display()
        )
    })?;
    tracing::info!(node = name, "restarting on request");
    sup.restart(i, spec);
    Ok(i)
}

fn answer_restarts(sup: &Supervisor, pending: &mut Vec<PendingRestart>) {
    let mut i = 0;
    while i < pending.len() {
        let p = &pending[i];
        let node = &sup.nodes()[p.node];
        let done = node.generation > p.generation && node.state() == NODE_RUNNING;
        let failed = node.generation > p.generation && node.pid().is_none();
        if done || failed {
            let p = pending.swap_remove(i);
            let message = if done {
                format!(
                    "restarted {} (pid {})",
                    node.spec.name,
                    node.pid().unwrap_or(0)
                )
            } else {
                format!("{} exited right after its restart", node.spec.name)
            };
            control::answer(p.request, &reply(sup, done, &message));
        } else {
            i += 1;
        }
    }
}

fn reply(sup: &Supervisor, ok: bool, message: &str) -> ControlReply {
    let mut r = ControlReply {
        ok: ok as u8,
        node_count: sup.nodes().len() as u32,
        launcher_pid: std::process::id(),
        uptime_ms: sup.uptime().as_millis() as u64,
        message: fixed_text(message),
        ..ControlReply::default()
    };
    for (i, slot) in r.nodes.iter_mut().take(sup.nodes().len()).enumerate() {
        *slot = sup.status(i);
    }
    r
}

fn log_event(event: &Event) {
    match event {
        Event::Started { node, pid } => tracing::info!(node = %node, pid, "node started"),
        Event::Exited { node, pid, exit } if exit.failed() => {
            tracing::warn!(node = %node, pid, code = exit.code, signal = exit.signal, "node exited")
        }
        Event::Exited { node, pid, .. } => tracing::info!(node = %node, pid, "node exited"),
        Event::GaveUp { node, reason } => {
            tracing::error!(node = %node, reason = %reason, "node given up; the others keep running")
        }
    }
}
