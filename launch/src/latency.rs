//! Latency from the sensor along the chain: each stage's p50, p90 and p99 of (its output's
//! publish time - the sensor's publish of the data it came from) over its last counters
//! interval, as `predator status --latency` and the launch report show them.
//!
//! The stages are put in the order the data flows (sensor, accumulator, inferencer or oracle,
//! extractor, controller); nodes of other stages (the world, external programs) follow in their
//! launch-config order, as the chain cannot say where they sit.

use predator_messages::{text_of, NodeStatus};
use serde::Serialize;

use crate::report::format_us;

/// The built-in stages of the chain, in data-flow order, with where each one's latency is
/// taken.
const CHAIN: &[(&str, &str)] = &[
    ("sensor", "dvs/events published"),
    ("accumulator", "cnn/input published"),
    ("inferencer", "cnn/output published"),
    ("oracle", "cnn/output published"),
    ("extractor", "prey/position published"),
    ("controller", "Twist written on cmd_vel"),
];

/// One node's latency from the sensor over its last interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageLatency {
    /// Node name.
    pub node: String,
    /// Stage (or program).
    pub stage: String,
    /// Where the latency is taken (`cnn/input published`, `Twist written on cmd_vel`).
    pub at: &'static str,
    /// Whether the stage is one of the chain's built-in stages (otherwise it follows them).
    pub in_chain: bool,
    /// Latencies in the interval (0: none, and the percentiles are `null`).
    pub samples: u32,
    /// Median, µs.
    pub p50_us: Option<f32>,
    /// 90th percentile, µs.
    pub p90_us: Option<f32>,
    /// 99th percentile, µs.
    pub p99_us: Option<f32>,
    /// The newest latency, µs (`null` before the first).
    pub last_us: Option<f32>,
}

impl StageLatency {
    fn of(s: &NodeStatus) -> Self {
        let stage = text_of(&s.stage);
        let chain = CHAIN.iter().find(|(name, _)| *name == stage);
        let st = &s.stats;
        let has = s.has_stats == 1 && st.latency_samples > 0;
        let value = |v: f32| (has && v.is_finite()).then_some(v);
        Self {
            node: text_of(&s.node),
            in_chain: chain.is_some(),
            at: chain.map_or("output published", |(_, at)| at),
            stage,
            samples: if s.has_stats == 1 {
                st.latency_samples
            } else {
                0
            },
            p50_us: value(st.p50_latency_us),
            p90_us: value(st.p90_latency_us),
            p99_us: value(st.p99_latency_us),
            last_us: (s.has_stats == 1
                && (st.samples_out > 0 || st.samples_in > 0)
                && st.last_latency_us.is_finite())
            .then_some(st.last_latency_us),
        }
    }
}

/// The latency of every node, the chain's stages first in data-flow order.
pub fn chain(nodes: &[NodeStatus]) -> Vec<StageLatency> {
    let rank = |stage: &str| {
        CHAIN
            .iter()
            .position(|(name, _)| *name == stage)
            .unwrap_or(CHAIN.len())
    };
    let mut lines: Vec<StageLatency> = nodes.iter().map(StageLatency::of).collect();
    // A stable sort: nodes of one rank (two inferencers, the others) keep their config order.
    lines.sort_by_key(|l| rank(&l.stage));
    lines
}

/// The chain as a table for people.
pub fn table(lines: &[StageLatency]) -> String {
    let mut out = format!(
        "latency from the sensor's publish, last interval:\n  {:<14} {:<12} {:<26} {:>7} {:>10} {:>10} {:>10}\n",
        "NODE", "STAGE", "TAKEN AT", "SAMPLES", "P50", "P90", "P99"
    );
    let us = |v: Option<f32>| v.map_or_else(|| "-".to_string(), format_us);
    for l in lines {
        out += &format!(
            "  {:<14} {:<12} {:<26} {:>7} {:>10} {:>10} {:>10}\n",
            l.node,
            l.stage,
            l.at,
            l.samples,
            us(l.p50_us),
            us(l.p90_us),
            us(l.p99_us),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use predator_messages::{fixed_text, NodeStats};

    use super::*;

    fn node(name: &str, stage: &str, samples: u32, p: [f32; 3]) -> NodeStatus {
        NodeStatus {
            node: fixed_text(name),
            stage: fixed_text(stage),
            has_stats: 1,
            stats: NodeStats {
                samples_out: 10,
                latency_samples: samples,
                p50_latency_us: p[0],
                p90_latency_us: p[1],
                p99_latency_us: p[2],
                last_latency_us: p[0],
                ..NodeStats::default()
            },
            ..NodeStatus::default()
        }
    }

    #[test]
    fn the_chain_runs_in_data_flow_order_and_other_nodes_follow_in_config_order() {
        let nodes = [
            node("world", "world", 5, [1.0, 2.0, 3.0]),
            node("ctl", "controller", 5, [900.0, 950.0, 990.0]),
            node("sensor", "sensor", 5, [2.0, 3.0, 4.0]),
            node("py", "python3", 5, [400.0, 500.0, 600.0]),
            node("extractor", "extractor", 5, [800.0, 850.0, 890.0]),
            node("acc", "accumulator", 5, [20.0, 30.0, 40.0]),
            node("oracle", "oracle", 5, [300.0, 350.0, 390.0]),
        ];
        let names: Vec<String> = chain(&nodes).into_iter().map(|l| l.node).collect();
        assert_eq!(
            names,
            ["sensor", "acc", "oracle", "extractor", "ctl", "world", "py"]
        );
        let l = chain(&nodes);
        assert_eq!(l[4].at, "Twist written on cmd_vel");
        assert!(l[4].in_chain && !l[5].in_chain);
    }

    #[test]
    fn a_node_without_latencies_in_its_interval_has_null_percentiles() {
        let quiet = node("extractor", "extractor", 0, [0.0, 0.0, 0.0]);
        let l = &chain(&[quiet])[0];
        assert_eq!(
            (l.samples, l.p50_us, l.p90_us, l.p99_us),
            (0, None, None, None)
        );
        let mut silent = node("x", "extractor", 3, [1.0, 2.0, 3.0]);
        silent.has_stats = 0;
        let l = &chain(&[silent])[0];
        assert_eq!((l.samples, l.p50_us, l.last_us), (0, None, None));
        let json = serde_json::to_value(l).unwrap_or_default();
        assert!(json["p99_us"].is_null(), "{json}");
    }

    #[test]
    fn the_table_shows_each_percentile() {
        let t = table(&chain(&[node("acc", "accumulator", 7, [12.0, 34.0, 56.0])]));
        assert!(t.contains("cnn/input published"), "{t}");
        for v in ["12 µs", "34 µs", "56 µs"] {
            assert!(t.contains(v), "{v}: {t}");
        }
    }
}
