//! The table `launch` prints when it stops, and `status` prints on request.

use std::time::Duration;

use predator_messages::{node_state_name, text_of, NodeStatus};
use serde::Serialize;

/// One node's line, as `--json` prints it.
#[derive(Debug, Serialize)]
pub struct NodeLine {
    /// Node name.
    pub node: String,
    /// Stage (or program).
    pub stage: String,
    /// Pid (0 when not running).
    pub pid: u32,
    /// State name.
    pub state: &'static str,
    /// Uptime of the current process in seconds.
    pub uptime_s: f64,
    /// Restarts since launch.
    pub restarts: u32,
    /// Whether the node published counters (external programs may not).
    pub has_stats: bool,
    /// Samples received.
    pub samples_in: u64,
    /// Samples published.
    pub samples_out: u64,
    /// Input rate in Hz.
    pub in_rate_hz: f32,
    /// Output rate in Hz.
    pub out_rate_hz: f32,
    /// Input samples lost or discarded.
    pub dropped: u64,
    /// Input deadline misses.
    pub stale: u64,
    /// Malformed inputs skipped.
    pub rejected: u64,
    /// Newest latency from the origin, µs.
    pub last_latency_us: f32,
    /// Latencies from the origin in the node's last counters interval.
    pub latency_samples: u32,
    /// p50 latency from the origin over that interval, µs (0 without samples).
    pub p50_latency_us: f32,
    /// p90 latency from the origin over that interval, µs.
    pub p90_latency_us: f32,
    /// p99 latency from the origin over that interval, µs.
    pub p99_latency_us: f32,
    /// Age of the newest counters of the running process, in seconds (none: no counters yet,
    /// or not running).
    pub stats_age_s: Option<f64>,
    /// Time without counters since launch (frozen, deadlocked or starved), in seconds.
    pub unresponsive_s: f64,
}

impl NodeLine {
    /// The line of `s`.
    pub fn of(s: &NodeStatus) -> Self {
        Self {
            node: text_of(&s.node),
            stage: text_of(&s.stage),
            pid: s.pid,
            state: node_state_name(s.state),
            uptime_s: s.uptime_ms as f64 / 1000.0,
            restarts: s.restarts,
            has_stats: s.has_stats == 1,
            samples_in: s.stats.samples_in,
            samples_out: s.stats.samples_out,
            in_rate_hz: s.stats.in_rate_hz,
            out_rate_hz: s.stats.out_rate_hz,
            dropped: s.stats.dropped,
            stale: s.stats.stale,
            rejected: s.stats.rejected,
            last_latency_us: s.stats.last_latency_us,
            latency_samples: s.stats.latency_samples,
            p50_latency_us: s.stats.p50_latency_us,
            p90_latency_us: s.stats.p90_latency_us,
            p99_latency_us: s.stats.p99_latency_us,
            stats_age_s: (s.stats_age_ms != u32::MAX).then(|| f64::from(s.stats_age_ms) / 1000.0),
            unresponsive_s: s.unresponsive_ms as f64 / 1000.0,
        }
    }
}

/// A table of `nodes` for people.
pub fn table(nodes: &[NodeStatus]) -> String {
    let mut out = format!(
        "{:<14} {:<12} {:>8} {:<12} {:>9} {:>4} {:>9} {:>9} {:>8} {:>8} {:>7} {:>6} {:>10}\n",
        "NODE",
        "STAGE",
        "PID",
        "STATE",
        "UPTIME",
        "RST",
        "IN",
        "OUT",
        "IN/s",
        "OUT/s",
        "DROPS",
        "STALE",
        "P99 LAT"
    );
    for s in nodes {
        let l = NodeLine::of(s);
        let (inn, out_, ir, or, drops, stale, lat) = if l.has_stats {
            (
                l.samples_in.to_string(),
                l.samples_out.to_string(),
                format!("{:.0}", l.in_rate_hz),
                format!("{:.0}", l.out_rate_hz),
                l.dropped.to_string(),
                l.stale.to_string(),
                format_us(l.p99_latency_us),
            )
        } else {
            let d = || "-".to_string();
            (d(), d(), d(), d(), d(), d(), d())
        };
        out +=
            &format!(
            "{:<14} {:<12} {:>8} {:<12} {:>8.1}s {:>4} {:>9} {:>9} {:>8} {:>8} {:>7} {:>6} {:>10}\n",
            l.node,
            l.stage,
            if l.pid == 0 { "-".to_string() } else { l.pid.to_string() },
            l.state,
            l.uptime_s,
            l.restarts,
            inn,
            out_,
            ir,
            or,
            drops,
            stale,
            lat
        );
    }
    for s in nodes {
        let l = NodeLine::of(s);
        if s.state == predator_messages::NODE_UNRESPONSIVE {
            out += &format!(
                "{}: unresponsive, no counters for {:.1} s\n",
                l.node,
                l.stats_age_s.unwrap_or(0.0)
            );
        } else if l.unresponsive_s > 0.0 {
            out += &format!(
                "{}: was unresponsive for {:.1} s in all\n",
                l.node, l.unresponsive_s
            );
        }
    }
    out
}

/// `us` in µs or ms, for tables.
pub fn format_us(us: f32) -> String {
    if us >= 10_000.0 {
        format!("{:.1} ms", us / 1000.0)
    } else {
        format!("{us:.0} µs")
    }
}

/// Whether the simulated camera kept up: a sensor node that lost world states (its input
/// buffer overflowed) or skipped renders counts them as dropped.
fn camera_json(nodes: &[NodeStatus]) -> serde_json::Value {
    let dropped: u64 = nodes
        .iter()
        .filter(|s| text_of(&s.stage) == "sensor" && s.has_stats == 1)
        .map(|s| s.stats.dropped)
        .sum();
    serde_json::json!({ "dropped": dropped, "fell_behind": dropped > 0 })
}

/// Prints the final report of a launch; a simulated run adds its chase, perception and
/// latency sections.
pub fn print(
    instance: &str,
    ran: Duration,
    nodes: &[NodeStatus],
    chase: Option<&crate::chase::ChaseRecorder>,
    json: bool,
) {
    if json {
        let lines: Vec<_> = nodes.iter().map(NodeLine::of).collect();
        let mut v = serde_json::json!({
            "instance": instance,
            "ran_s": ran.as_secs_f64(),
            "nodes": lines,
            "latency_chain": crate::latency::chain(nodes),
        });
        if let (Some(chase), Some(map)) = (chase, v.as_object_mut()) {
            if let serde_json::Value::Object(sections) = chase.json() {
                map.extend(sections);
            }
            map.insert("camera".into(), camera_json(nodes));
        }
        println!("{v}");
    } else {
        println!(
            "predator: instance `{instance}` ran {:.1} s",
            ran.as_secs_f64()
        );
        print!("{}", table(nodes));
        print!("{}", crate::latency::table(&crate::latency::chain(nodes)));
        if let Some(chase) = chase {
            print!("{}", chase.table());
            let camera = camera_json(nodes);
            if camera["fell_behind"] == true {
                println!(
                    "camera: fell behind its render rate ({} world states or renders lost)",
                    camera["dropped"]
                );
            } else {
                println!("camera: kept up with its render rate");
            }
        }
    }
}
