//! Node counters and the launcher's control protocol.

// The derive expands to an unqualified `ZeroCopySend`.
use iceoryx2::prelude::ZeroCopySend;

use crate::qos::MAX_NODES;

/// Bytes of a node or stage name.
pub const NAME_LEN: usize = 32;
/// Bytes of a control reply's message.
pub const MESSAGE_LEN: usize = 256;

/// Counters of one node, published about once a second on [`crate::topic::NODE_STATS`].
///
/// Version 2 reports p50, p90 and p99 of the latency over the last interval (and how many
/// latencies they come from) instead of a p99 over the newest 1024.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("predator::v2::NodeStats")]
#[repr(C)]
pub struct NodeStats {
    /// Sequence (per node process) and the origin of the newest input.
    pub stamp: crate::Stamp,
    /// Node name from the launch config, NUL-padded UTF-8.
    pub node: [u8; NAME_LEN],
    /// Process id.
    pub pid: u32,
    /// Zero.
    pub reserved: u32,
    /// Samples received since the process started.
    pub samples_in: u64,
    /// Samples published since the process started.
    pub samples_out: u64,
    /// Input samples lost (gaps in the upstream `seq`: newest-wins overwrote them) or discarded
    /// by the stage.
    pub dropped: u64,
    /// Input deadlines missed (the input went stale).
    pub stale: u64,
    /// Input samples rejected as malformed.
    pub rejected: u64,
    /// Input samples per second over the last interval.
    pub in_rate_hz: f32,
    /// Output samples per second over the last interval.
    pub out_rate_hz: f32,
    /// Latency of the newest output from its origin sensor publish, in µs (a node that
    /// publishes nothing: of its newest input). The controller's is to the Twist it wrote.
    pub last_latency_us: f32,
    /// Median of that latency over the last interval, in µs (0 when `latency_samples` is 0).
    pub p50_latency_us: f32,
    /// 90th percentile of that latency over the last interval, in µs.
    pub p90_latency_us: f32,
    /// 99th percentile of that latency over the last interval, in µs.
    pub p99_latency_us: f32,
    /// Latencies the percentiles come from (the outputs of the last interval).
    pub latency_samples: u32,
    /// Zero.
    pub reserved2: u32,
}

/// [`ControlRequest::command`]: report the state of every node.
pub const COMMAND_STATUS: u8 = 0;
/// [`ControlRequest::command`]: restart one node, rereading its section of the launch config.
pub const COMMAND_RESTART: u8 = 1;
/// [`ControlRequest::command`]: stop the whole instance.
pub const COMMAND_STOP: u8 = 2;

/// A request to the launcher of an instance.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("predator::v1::ControlRequest")]
#[repr(C)]
pub struct ControlRequest {
    /// One of the `COMMAND_*` constants.
    pub command: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// Node the command is about (restart), NUL-padded UTF-8.
    pub node: [u8; NAME_LEN],
}

/// Node state: starting, not yet seen alive.
pub const NODE_STARTING: u8 = 0;
/// Node state: running.
pub const NODE_RUNNING: u8 = 1;
/// Node state: exited, waiting for its restart backoff.
pub const NODE_BACKOFF: u8 = 2;
/// Node state: exited and will not be restarted (policy, or too many restarts).
pub const NODE_EXITED: u8 = 3;
/// Node state: gave up after too many restarts in the window.
pub const NODE_FAILED: u8 = 4;
/// Node state: being stopped.
pub const NODE_STOPPING: u8 = 5;
/// Node state: its process runs, but it published no counters for
/// [`UNRESPONSIVE_AFTER_MS`] (frozen with SIGSTOP, deadlocked, or starved).
pub const NODE_UNRESPONSIVE: u8 = 6;
/// A running node that published no counters for this long, in ms, is shown as
/// [`NODE_UNRESPONSIVE`]. Stages publish theirs every second; a built-in stage's silence counts
/// from its first counters, or from 10 s after its start; an external command's only once it
/// published some.
pub const UNRESPONSIVE_AFTER_MS: u64 = 3000;

/// Names of the `NODE_*` states.
pub fn node_state_name(state: u8) -> &'static str {
    match state {
        NODE_STARTING => "starting",
        NODE_RUNNING => "running",
        NODE_BACKOFF => "backoff",
        NODE_EXITED => "exited",
        NODE_FAILED => "failed",
        NODE_STOPPING => "stopping",
        NODE_UNRESPONSIVE => "unresponsive",
        _ => "unknown",
    }
}

/// What the launcher knows about one node (version 3: it holds [`NodeStats`] version 2).
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("predator::v3::NodeStatus")]
#[repr(C)]
pub struct NodeStatus {
    /// Node name, NUL-padded UTF-8.
    pub node: [u8; NAME_LEN],
    /// Stage name (or the external command's program), NUL-padded UTF-8.
    pub stage: [u8; NAME_LEN],
    /// Process id (0 when not running).
    pub pid: u32,
    /// One of the `NODE_*` states.
    pub state: u8,
    /// 1 when `stats` holds counters the node published.
    pub has_stats: u8,
    /// Zero.
    pub reserved: [u8; 2],
    /// Time since the current process started, in ms.
    pub uptime_ms: u64,
    /// Restarts since launch.
    pub restarts: u32,
    /// Exit code of the last exit (-1: killed by a signal, or none yet).
    pub last_exit_code: i32,
    /// Signal that killed the last process (0: none).
    pub last_signal: i32,
    /// Age of the newest counters of the current process, in ms ([`u32::MAX`]: none yet, or
    /// not running).
    pub stats_age_ms: u32,
    /// Time the node was unresponsive since launch, all episodes together, in ms.
    pub unresponsive_ms: u64,
    /// The newest counters the node published (rates zero while unresponsive).
    pub stats: NodeStats,
}

/// The launcher's answer to a [`ControlRequest`] (version 3: it holds [`NodeStatus`]
/// version 3).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("predator::v3::ControlReply")]
#[repr(C)]
pub struct ControlReply {
    /// 1 when the command was carried out.
    pub ok: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// Entries of `nodes` in use.
    pub node_count: u32,
    /// Launcher process id.
    pub launcher_pid: u32,
    /// Zero.
    pub reserved2: u32,
    /// Time since launch, in ms.
    pub uptime_ms: u64,
    /// What happened, or why not, NUL-padded UTF-8.
    pub message: [u8; MESSAGE_LEN],
    /// Every node, in launch-config order.
    pub nodes: [NodeStatus; MAX_NODES],
}

impl Default for ControlReply {
    fn default() -> Self {
        Self {
            ok: 0,
            reserved: [0; 3],
            node_count: 0,
            launcher_pid: 0,
            reserved2: 0,
            uptime_ms: 0,
            message: [0; MESSAGE_LEN],
            nodes: [NodeStatus::default(); MAX_NODES],
        }
    }
}
