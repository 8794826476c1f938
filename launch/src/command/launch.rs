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
use predator_runtime::{Instance, TopicServices};

use super::chase_feed::ChaseFeed;
use crate::cleanup;
use crate::config::{self, LaunchConfig};
use crate::control::{self, ControlServer, PendingRequest};
use crate::registry;
use crate::report;
use crate::ros_domain;
use crate::supervisor::{Event, Supervisor};

/// How often the launcher looks at its children (exit detection, restart timing).
const SUPERVISE_PERIOD: Duration = Duration::from_millis(10);

/// The flags of `predator launch`.
#[derive(Debug, clap::Args)]
pub struct LaunchArgs {
    /// The launch config (TOML), e.g. config/sim.toml.
    pub config: PathBuf,
    /// Instance name (default: the config's `name`). Instances with different names run
    /// side by side without seeing each other's data.
    #[arg(long)]
    pub name: Option<String>,
    /// Stop cleanly after this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = super::seconds)]
    pub duration: Option<Duration>,
    /// Print the final report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Fix every random choice of the run: sets every node parameter called `seed` that the
    /// config sets, nested ones too (the world's scene, start poses and prey path, the
    /// camera's noise and textures).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Override a key of the launch config for this run, e.g.
    /// `--set nodes.world.params.prey_speed_mps=2`; checked like the file (an unknown key is an
    /// error naming it). Repeatable; a restarted node gets the same overrides.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = config::Overrides::parse_set)]
    pub sets: Vec<(String, String)>,
    /// Write a top-down picture of the chase (both trajectories, captures, collisions) as SVG to
    /// this file (a config with a `world` stage).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

impl LaunchArgs {
    fn overrides(&self) -> config::Overrides {
        config::Overrides {
            seed: self.seed,
            sets: self.sets.clone(),
        }
    }
}

struct PendingRestart {
    request: PendingRequest,
    node: usize,
    generation: u64,
}

/// Runs `predator launch`.
pub fn run(opts: &LaunchArgs) -> anyhow::Result<()> {
    predator_runtime::logging::init("launcher");
    let _span = tracing::info_span!("launcher").entered();
    let overrides = opts.overrides();
    let mut cfg = config::load_with(&opts.config, &overrides)?;
    let name = opts.name.clone().unwrap_or_else(|| cfg.name.clone());
    cfg.apply_ros_domain(&name);
    let instance = Instance::new(&name, cfg.iceoryx2_config.as_deref())?;
    let result = supervise(opts, overrides, cfg, &name, &instance);
    if result.is_err() {
        // A launch that failed before its nodes ran removes the iceoryx2 files it made (none
        // of a live instance of the same name: `finish` leaves files that live nodes hold).
        if let Err(e) = cleanup::finish(&instance) {
            tracing::warn!(error = %e, "cannot remove the instance's iceoryx2 files");
        }
    }
    result
}

/// Starts the nodes of `cfg` as instance `name` and supervises them until the instance stops.
fn supervise(
    opts: &LaunchArgs,
    overrides: config::Overrides,
    mut cfg: LaunchConfig,
    name: &str,
    instance: &Instance,
) -> anyhow::Result<()> {
    let name = name.to_string();

    let stale = cleanup::remove_dead_nodes(instance)?;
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
    // Every topic's services exist, with their settings, before the first node starts: a node
    // in any language that opens one with other settings cannot create it with them.
    let services = TopicServices::create_all(&node, instance)?;
    let control = ControlServer::create(&node, instance)?;
    let stats = stats_subscriber(&node, instance)?;
    // A simulated run is scored: the launcher reads the world and the pipeline's outputs.
    let simulated = cfg
        .nodes
        .iter()
        .any(|n| matches!(&n.kind, config::NodeKind::Builtin(s) if *s == "world"));
    if opts.plot.is_some() && !simulated {
        bail!(
            "--plot draws a simulated chase: {} has no `world` stage",
            opts.config.display()
        );
    }
    let chase = simulated
        .then(|| ChaseFeed::new(&node, instance))
        .transpose()?;
    let launcher_domain = std::env::var(ros_domain::ROS_DOMAIN_ID_VAR).ok();
    let config_path = std::fs::canonicalize(&cfg.path)
        .unwrap_or_else(|_| cfg.path.clone())
        .display()
        .to_string();
    // Chosen, checked and recorded under the registry's lock: of two launches at once, one is
    // refused, or (per-instance domains) each gets a domain of its own.
    let mut ros_domain = cfg.ros_domain.domain_of(&name);
    let (_registration, entry) = registry::register_checked(&name, |running| {
        let others = registry::Entry::links_of(running);
        if cfg.ros_domain == ros_domain::RosDomain::PerInstance && !cfg.share_ros_domain {
            let wanted = ros_domain::robot_links(&cfg, &name, launcher_domain.as_deref())?;
            let topics: Vec<&str> = wanted.iter().map(|l| l.cmd_vel.as_str()).collect();
            let domain = ros_domain::free_domain(&name, &topics, &others);
            if domain != ros_domain::per_instance_domain(&name) {
                tracing::info!(
                    domain,
                    "the instance's own DDS domain is taken: the next free one"
                );
            }
            cfg.set_ros_domain(domain);
            ros_domain = Some(domain);
        }
        let robot_links = ros_domain::robot_links(&cfg, &name, launcher_domain.as_deref())?;
        ros_domain::check_shared_robots(
            &name,
            &opts.config.display().to_string(),
            &robot_links,
            cfg.share_ros_domain,
            &others,
        )?;
        Ok(registry::Entry {
            name: name.clone(),
            pid: std::process::id(),
            // Absolute, so that a probe from another folder finds the same file.
            config: config_path.clone(),
            iceoryx2_config: cfg
                .iceoryx2_config
                .as_ref()
                .map(|p| p.display().to_string()),
            robot_links,
        })
    })?;

    let exe = std::env::current_exe().context("cannot find the predator binary")?;
    let sup = Supervisor::new(instance.clone(), exe, cfg.stop_timeout, cfg.nodes.clone());
    tracing::info!(instance = %name, config = %cfg.path.display(), nodes = cfg.nodes.len(), "launching");
    for link in &entry.robot_links {
        tracing::info!(node = %link.node, domain = link.domain, cmd_vel = %link.cmd_vel, "controller's ROS 2 domain");
    }

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("cannot create waitset: {e:?}"))?;
    let control_guard = waitset
        .attach_notification(control.listener())
        .map_err(|e| anyhow!("cannot wait on control events: {e:?}"))?;
    let tick = waitset
        .attach_interval(SUPERVISE_PERIOD)
        .map_err(|e| anyhow!("cannot attach timer: {e:?}"))?;

    let mut launcher = Launcher {
        sup,
        stats,
        ros_domain,
        config: opts.config.clone(),
        overrides,
        duration: opts.duration,
        started: Instant::now(),
        pending: Vec::new(),
        stop_replies: Vec::new(),
        stop_reason: "signal",
        last_cleanup: Instant::now(),
        chase,
    };
    let outcome = predator_runtime::signals::wait_and_process(&waitset, |id| {
        if id.has_event_from(&control_guard) {
            launcher.on_control(&control);
        }
        let due = id.has_event_from(&tick) && launcher.on_tick(&node) == Step::Stop;
        if due || !launcher.stop_replies.is_empty() {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    if let Err(e) = &outcome {
        tracing::error!(error = ?e, "launcher wait failed; stopping the nodes");
    }
    tracing::info!(instance = %name, reason = launcher.stop_reason, "stopping");
    let elapsed = launcher.started.elapsed();
    let final_status = launcher.stop_all();
    let chase = launcher.chase.take().map(|mut c| {
        c.poll(); // what the nodes said as they stopped
        c.recorder
    });
    if let (Some(path), Some(chase)) = (&opts.plot, &chase) {
        std::fs::write(path, chase.svg())
            .with_context(|| format!("cannot write the plot {}", path.display()))?;
        tracing::info!(plot = %path.display(), "chase plot written");
    }

    drop(tick);
    drop(control_guard);
    drop(waitset);
    drop(launcher);
    drop(control);
    drop(services);
    drop(node);
    let leftovers = cleanup::finish(instance)?;
    if !leftovers.is_empty() {
        tracing::warn!(
            files = leftovers.len(),
            "iceoryx2 files of the instance are still in use by other processes (probes?)"
        );
    }
    report::print(&name, elapsed, &final_status, chase.as_ref(), opts.json);
    Ok(())
}

/// What the launch loop does after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Continue,
    Stop,
}

/// The launch loop's state: the supervised nodes, their counters, and the requests in flight.
struct Launcher {
    sup: Supervisor,
    stats: Subscriber<ipc::Service, NodeStats, ()>,
    /// The DDS domain chosen at launch for every node (`ros_domain_id`), kept for restarts.
    ros_domain: Option<u16>,
    config: PathBuf,
    overrides: config::Overrides,
    duration: Option<Duration>,
    started: Instant,
    pending: Vec<PendingRestart>,
    stop_replies: Vec<PendingRequest>,
    stop_reason: &'static str,
    last_cleanup: Instant,
    chase: Option<ChaseFeed>,
}

impl Launcher {
    /// Answers (or queues) every waiting control request.
    fn on_control(&mut self, control: &ControlServer) {
        while let Some(request) = control.receive() {
            let sup = &mut self.sup;
            match request.payload().command {
                COMMAND_STATUS => control::answer(request, &reply(sup, true, "")),
                COMMAND_RESTART => {
                    let node_name = text_of(&request.payload().node);
                    match restart(
                        sup,
                        self.ros_domain,
                        &self.config,
                        &self.overrides,
                        &node_name,
                    ) {
                        Ok(i) => self.pending.push(PendingRestart {
                            request,
                            node: i,
                            generation: sup.nodes()[i].generation,
                        }),
                        Err(e) => control::answer(request, &reply(sup, false, &format!("{e:#}"))),
                    }
                }
                COMMAND_STOP => {
                    self.stop_reason = "stop command";
                    self.stop_replies.push(request);
                }
                other => control::answer(
                    request,
                    &reply(sup, false, &format!("unknown command {other}")),
                ),
            }
        }
    }

    /// Supervises: node exits and restarts, counters, answered restarts, dead-node cleanup,
    /// and --duration.
    fn on_tick(&mut self, node: &iceoryx2::prelude::Node<ipc::Service>) -> Step {
        for event in self.sup.poll() {
            log_event(&event);
        }
        self.drain_stats();
        if let Some(chase) = &mut self.chase {
            chase.poll();
        }
        answer_restarts(&self.sup, &mut self.pending);
        if self.last_cleanup.elapsed() >= Duration::from_secs(1) {
            node.try_cleanup_dead_nodes();
            self.last_cleanup = Instant::now();
        }
        if self.duration.is_some_and(|d| self.started.elapsed() >= d) {
            self.stop_reason = "duration elapsed";
            return Step::Stop;
        }
        Step::Continue
    }

    /// Takes every node counter sample that arrived.
    fn drain_stats(&mut self) {
        while let Ok(Some(sample)) = self.stats.receive() {
            self.sup.take_stats(*sample.payload());
        }
    }

    /// Answers the stop requests, stops every node and returns each node's final status with
    /// the counters it published as it exited.
    fn stop_all(&mut self) -> Vec<predator_messages::NodeStatus> {
        for request in self.stop_replies.drain(..) {
            control::answer(request, &reply(&self.sup, true, "stopping"));
        }
        // Exits that happened since the last tick: a node that ended by itself is shown exited.
        for event in self.sup.poll() {
            log_event(&event);
        }
        self.drain_stats();
        let mut final_status: Vec<_> = (0..self.sup.nodes().len())
            .map(|i| self.sup.status(i))
            .collect();
        for event in self.sup.stop_all() {
            log_event(&event);
        }
        // Each node publishes its final counters as it exits: the report uses those.
        self.drain_stats();
        for (i, status) in final_status.iter_mut().enumerate() {
            if let Some(s) = self.sup.stats(i) {
                status.stats = s;
                status.has_stats = 1;
            }
        }
        for p in self.pending.drain(..) {
            control::answer(
                p.request,
                &reply(&self.sup, false, "the instance is stopping"),
            );
        }
        final_status
    }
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

/// Rereads the config (with the run's overrides) and restarts node `name` with its new section.
fn restart(
    sup: &mut Supervisor,
    ros_domain: Option<u16>,
    config_path: &Path,
    overrides: &config::Overrides,
    name: &str,
) -> anyhow::Result<usize> {
    let i = sup.index_of(name).ok_or_else(|| {
        let known: Vec<_> = sup.nodes().iter().map(|n| n.spec.name.as_str()).collect();
        anyhow!(
            "no node `{name}` in this instance (nodes: {})",
            known.join(", ")
        )
    })?;
    let mut cfg: LaunchConfig = config::load_with(config_path, overrides)
        .context("the config no longer checks; nothing restarted")?;
    // The domain chosen at launch: a per-instance one may have moved off its hash.
    if let Some(domain) = ros_domain {
        cfg.set_ros_domain(domain);
    }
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
        Event::Unresponsive { node, pid } => tracing::warn!(
            node = %node,
            pid,
            silent_s = predator_messages::UNRESPONSIVE_AFTER_MS as f64 / 1000.0,
            "node unresponsive: no counters (frozen, deadlocked or starved?)"
        ),
        Event::Watchdog { node, silent } => tracing::warn!(
            node = %node,
            silent_s = silent.as_secs_f64(),
            "watchdog: restarting the unresponsive node"
        ),
        Event::GaveUp { node, reason } => {
            tracing::error!(node = %node, reason = %reason, "node given up; the others keep running")
        }
    }
}
