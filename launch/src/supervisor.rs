//! The launcher's nodes: start them, notice exits, restart per policy, stop them in steps.

use std::path::PathBuf;
use std::process::Child;
use std::time::{Duration, Instant};

use predator_messages::{
    fixed_text, NodeStats, NodeStatus, NODE_BACKOFF, NODE_EXITED, NODE_FAILED, NODE_RUNNING,
    NODE_STARTING, NODE_STOPPING, NODE_UNRESPONSIVE, UNRESPONSIVE_AFTER_MS,
};
use predator_runtime::Instance;
use rustix::process::Signal;

use crate::config::{NodeKind, NodeSpec};
use crate::process;
use crate::restart::{ExitDecision, RestartTracker};

/// Time a built-in stage may take from its start to its first counters before the silence
/// counts (loading weights, joining ROS 2 on a loaded machine).
pub const START_GRACE: Duration = Duration::from_secs(10);

/// How a node's last process ended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExitInfo {
    /// Exit code (-1 when killed by a signal).
    pub code: i32,
    /// The signal that killed it (0 when it exited by itself).
    pub signal: i32,
}

impl ExitInfo {
    fn of(status: std::process::ExitStatus) -> Self {
        use std::os::unix::process::ExitStatusExt;
        Self {
            code: status.code().unwrap_or(-1),
            signal: status.signal().unwrap_or(0),
        }
    }

    /// True for an exit code other than 0, or a signal.
    pub fn failed(&self) -> bool {
        self.code != 0 || self.signal != 0
    }
}

/// One supervised node.
pub struct Supervised {
    /// Its current spec (replaced by `restart` with the reread config).
    pub spec: NodeSpec,
    child: Option<Child>,
    state: u8,
    started: Instant,
    restarts: u32,
    tracker: RestartTracker,
    restart_at: Option<Instant>,
    kill_at: Option<Instant>,
    respawn_after_stop: bool,
    last_exit: Option<ExitInfo>,
    last_pid: u32,
    /// Counts every process started for this node; lets a caller wait for "the next one".
    pub generation: u64,
    stats: Option<NodeStats>,
    /// When the current process last published counters.
    stats_at: Option<Instant>,
    /// Since when (its last counters) the current process has been silent, once that is
    /// longer than [`UNRESPONSIVE_AFTER_MS`].
    unresponsive_since: Option<Instant>,
    /// Unresponsive time of the episodes that ended, since launch.
    unresponsive_total: Duration,
}

impl Supervised {
    /// The running process's pid.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// The `NODE_*` state.
    pub fn state(&self) -> u8 {
        self.state
    }

    /// Unresponsive time since launch, the episode going on included.
    pub fn unresponsive_for(&self, now: Instant) -> Duration {
        self.unresponsive_total
            + self
                .unresponsive_since
                .map_or(Duration::ZERO, |since| now.saturating_duration_since(since))
    }

    /// Ends an unresponsive episode (counters came again, or the process ended).
    fn end_unresponsive(&mut self, now: Instant) {
        if let Some(since) = self.unresponsive_since.take() {
            self.unresponsive_total += now.saturating_duration_since(since);
        }
    }
}

/// Something the supervisor did that the launcher reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A node's process started.
    Started {
        /// The node.
        node: String,
        /// Its new pid.
        pid: u32,
    },
    /// A node's process ended.
    Exited {
        /// The node.
        node: String,
        /// The pid that ended.
        pid: u32,
        /// How.
        exit: ExitInfo,
    },
    /// A running node published no counters for [`UNRESPONSIVE_AFTER_MS`].
    Unresponsive {
        /// The node.
        node: String,
        /// Its pid.
        pid: u32,
    },
    /// An unresponsive node is restarted by its `unresponsive_s` watchdog.
    Watchdog {
        /// The node.
        node: String,
        /// How long it had been silent.
        silent: Duration,
    },
    /// A node will not be started again.
    GaveUp {
        /// The node.
        node: String,
        /// Why.
        reason: String,
    },
}

/// Every node of one instance.
pub struct Supervisor {
    instance: Instance,
    exe: PathBuf,
    stop_timeout: Duration,
    nodes: Vec<Supervised>,
    launched: Instant,
}

impl Supervisor {
    /// A supervisor for `specs`; starts nothing yet.
    pub fn new(
        instance: Instance,
        exe: PathBuf,
        stop_timeout: Duration,
        specs: Vec<NodeSpec>,
    ) -> Self {
        let now = Instant::now();
        let nodes = specs
            .into_iter()
            .map(|spec| Supervised {
                tracker: RestartTracker::new(spec.restart),
                spec,
                child: None,
                state: NODE_STARTING,
                started: now,
                restarts: 0,
                restart_at: Some(now),
                kill_at: None,
                respawn_after_stop: false,
                last_exit: None,
                last_pid: 0,
                generation: 0,
                stats: None,
                stats_at: None,
                unresponsive_since: None,
                unresponsive_total: Duration::ZERO,
            })
            .collect();
        Self {
            instance,
            exe,
            stop_timeout,
            nodes,
            launched: now,
        }
    }

    /// The nodes, in config order.
    pub fn nodes(&self) -> &[Supervised] {
        &self.nodes
    }

    /// Index of the node called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.spec.name == name)
    }

    /// Time since the supervisor was made.
    pub fn uptime(&self) -> Duration {
        self.launched.elapsed()
    }

    fn start(&mut self, i: usize, events: &mut Vec<Event>) {
        let node = &mut self.nodes[i];
        node.restart_at = None;
        match process::spawn(&node.spec, &self.instance, &self.exe) {
            Ok(child) => {
                let pid = child.id();
                node.child = Some(child);
                node.state = NODE_RUNNING;
                node.started = Instant::now();
                node.generation += 1;
                node.stats = None;
                node.stats_at = None;
                node.unresponsive_since = None;
                events.push(Event::Started {
                    node: node.spec.name.clone(),
                    pid,
                });
            }
            Err(e) => {
                // A program that cannot be started counts like a crash: the policy decides.
                node.last_exit = Some(ExitInfo {
                    code: 127,
                    signal: 0,
                });
                tracing::error!(node = %node.spec.name, error = %e, "cannot start node");
                Self::apply_policy(node, Instant::now(), true, events);
            }
        }
    }

    fn apply_policy(node: &mut Supervised, now: Instant, failed: bool, events: &mut Vec<Event>) {
        match node.tracker.on_exit(now, failed) {
            ExitDecision::RestartAfter(delay) => {
                node.state = NODE_BACKOFF;
                node.restart_at = Some(now + delay);
            }
            ExitDecision::Stay => {
                node.state = NODE_EXITED;
            }
            ExitDecision::GiveUp => {
                node.state = NODE_FAILED;
                events.push(Event::GaveUp {
                    node: node.spec.name.clone(),
                    reason: format!(
                        "more than {} restarts within {} s",
                        node.spec.restart.max, node.spec.restart.window_s
                    ),
                });
            }
        }
    }

    /// Notices exits, applies restart policies, starts what is due, escalates slow stops to
    /// SIGKILL. Call it often (the launcher does, every few ms); it never blocks.
    pub fn poll(&mut self) -> Vec<Event> {
        let mut events = Vec::new();
        let now = Instant::now();
        for i in 0..self.nodes.len() {
            let node = &mut self.nodes[i];
            if let Some(child) = node.child.as_mut() {
                match child.try_wait() {
                    Ok(Some(status)) => {
                        let exit = ExitInfo::of(status);
                        let pid = child.id();
                        node.child = None;
                        node.kill_at = None;
                        node.last_exit = Some(exit);
                        node.last_pid = pid;
                        node.end_unresponsive(now);
                        events.push(Event::Exited {
                            node: node.spec.name.clone(),
                            pid,
                            exit,
                        });
                        if node.respawn_after_stop {
                            // An asked-for restart: start again at once, not counted as a crash.
                            node.respawn_after_stop = false;
                            node.restarts += 1;
                            node.restart_at = Some(now);
                            node.state = NODE_BACKOFF;
                        } else if node.state == NODE_STOPPING {
                            node.state = NODE_EXITED;
                        } else {
                            Self::apply_policy(node, now, exit.failed(), &mut events);
                            if node.state == NODE_BACKOFF {
                                node.restarts += 1;
                            }
                        }
                    }
                    Ok(None) => {
                        let silent_limit = Duration::from_millis(UNRESPONSIVE_AFTER_MS);
                        // A built-in stage publishes counters every second once its loop runs;
                        // one silent since its start (plus a grace for slow starts) is stuck
                        // too. An external command is judged only once it published some.
                        let silent_since = node.stats_at.or_else(|| {
                            matches!(node.spec.kind, NodeKind::Builtin(_))
                                .then_some(node.started + START_GRACE)
                        });
                        if let Some(at) = silent_since {
                            if node.unresponsive_since.is_none()
                                && now.saturating_duration_since(at) >= silent_limit
                            {
                                node.unresponsive_since = Some(at);
                                events.push(Event::Unresponsive {
                                    node: node.spec.name.clone(),
                                    pid: child.id(),
                                });
                            }
                        }
                        if node.kill_at.is_some_and(|t| now >= t) {
                            tracing::warn!(node = %node.spec.name, "did not stop in time: SIGKILL");
                            process::signal_group(child, Signal::KILL);
                            node.kill_at = None;
                        }
                    }
                    Err(e) => tracing::error!(node = %node.spec.name, error = %e, "cannot wait"),
                }
            }
            self.watchdog(i, now, &mut events);
            let node = &self.nodes[i];
            if node.child.is_none() && node.restart_at.is_some_and(|t| now >= t) {
                self.start(i, &mut events);
            }
        }
        events
    }

    /// Restarts node `i` when its policy has a watchdog (`unresponsive_s`) and it has been
    /// silent that long. SIGCONT goes with the SIGTERM, so a node frozen by SIGSTOP can end
    /// cleanly; one that cannot is killed after the stop timeout, as with any restart.
    fn watchdog(&mut self, i: usize, now: Instant, events: &mut Vec<Event>) {
        let node = &self.nodes[i];
        let (Some(limit_s), Some(since), Some(child)) = (
            node.spec.restart.unresponsive_s,
            node.unresponsive_since,
            node.child.as_ref(),
        ) else {
            return;
        };
        let silent = now.saturating_duration_since(since);
        if node.state == NODE_STOPPING || silent < Duration::from_secs_f64(limit_s) {
            return;
        }
        process::signal_group(child, Signal::CONT);
        events.push(Event::Watchdog {
            node: node.spec.name.clone(),
            silent,
        });
        let spec = node.spec.clone();
        self.restart(i, spec);
    }

    /// Restarts node `i` with `spec` (a reread config section): SIGTERM, SIGKILL after the stop
    /// timeout, then start at once. Other nodes are untouched.
    pub fn restart(&mut self, i: usize, spec: NodeSpec) {
        let node = &mut self.nodes[i];
        node.tracker.set_policy(spec.restart);
        node.spec = spec;
        match &node.child {
            Some(child) => {
                process::signal_group(child, Signal::TERM);
                node.respawn_after_stop = true;
                node.state = NODE_STOPPING;
                node.kill_at = Some(Instant::now() + self.stop_timeout);
            }
            None => {
                node.restarts += 1;
                node.restart_at = Some(Instant::now());
            }
        }
    }

    /// Stops every node: SIGTERM to all, wait up to the stop timeout, SIGKILL to the rest, wait
    /// for them. Returns the exits it saw.
    pub fn stop_all(&mut self) -> Vec<Event> {
        for node in &mut self.nodes {
            node.restart_at = None;
            node.respawn_after_stop = false;
            if let Some(child) = &node.child {
                process::signal_group(child, Signal::TERM);
                node.state = NODE_STOPPING;
            }
        }
        let deadline = Instant::now() + self.stop_timeout;
        let mut events = Vec::new();
        let mut killed = false;
        loop {
            events.extend(self.poll());
            if self.nodes.iter().all(|n| n.child.is_none()) {
                break;
            }
            if !killed && Instant::now() >= deadline {
                for node in &self.nodes {
                    if let Some(child) = &node.child {
                        tracing::warn!(node = %node.spec.name, "did not stop in time: SIGKILL");
                        process::signal_group(child, Signal::KILL);
                    }
                }
                killed = true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        events
    }

    /// Keeps `stats` for the node it names, when it comes from that node's current process (or
    /// its last one, which publishes its final counters as it exits).
    pub fn take_stats(&mut self, stats: NodeStats) {
        let name = predator_messages::text_of(&stats.node);
        if let Some(node) = self.nodes.iter_mut().find(|n| n.spec.name == name) {
            if node.pid() == Some(stats.pid) || (node.child.is_none() && node.last_pid == stats.pid)
            {
                node.stats = Some(stats);
                if node.child.is_some() {
                    let now = Instant::now();
                    node.stats_at = Some(now);
                    if let Some(since) = node.unresponsive_since {
                        tracing::info!(
                            node = %node.spec.name,
                            silent_s = now.saturating_duration_since(since).as_secs_f64(),
                            "node responsive again"
                        );
                    }
                    node.end_unresponsive(now);
                }
            }
        }
    }

    /// The newest counters of node `i`.
    pub fn stats(&self, i: usize) -> Option<NodeStats> {
        self.nodes[i].stats
    }

    /// What the launcher knows about node `i`.
    pub fn status(&self, i: usize) -> NodeStatus {
        let node = &self.nodes[i];
        let exit = node.last_exit.unwrap_or(ExitInfo {
            code: -1,
            signal: 0,
        });
        let now = Instant::now();
        let unresponsive = node.child.is_some() && node.unresponsive_since.is_some();
        let mut stats = node.stats.unwrap_or_default();
        if unresponsive {
            // Its last rates are old news: a frozen node moves nothing.
            stats.in_rate_hz = 0.0;
            stats.out_rate_hz = 0.0;
        }
        NodeStatus {
            node: fixed_text(&node.spec.name),
            stage: fixed_text(&node.spec.stage_label()),
            pid: node.pid().unwrap_or(0),
            state: if unresponsive && node.state == NODE_RUNNING {
                NODE_UNRESPONSIVE
            } else {
                node.state
            },
            has_stats: node.stats.is_some() as u8,
            uptime_ms: if node.child.is_some() {
                node.started.elapsed().as_millis() as u64
            } else {
                0
            },
            restarts: node.restarts,
            last_exit_code: exit.code,
            last_signal: exit.signal,
            stats_age_ms: match (node.child.is_some(), node.stats_at) {
                (true, Some(at)) => {
                    u32::try_from(now.saturating_duration_since(at).as_millis()).unwrap_or(u32::MAX)
                }
                _ => u32::MAX,
            },
            unresponsive_ms: node.unresponsive_for(now).as_millis() as u64,
            stats,
            ..NodeStatus::default()
        }
    }
}
