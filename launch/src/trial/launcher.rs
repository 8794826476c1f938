//! What the launcher did during a trial, as two JSON channels of the MCAP file: `launcher/nodes`
//! (every node's pid, state and restarts, a message each time one changes: a restart, a crash,
//! a node given up) and `launcher/config` (the launch config's text, a message each time it
//! changes: the parameters a `predator restart` takes). The recorder polls the launcher's
//! status about once a second; this module turns the answers into messages. No IPC here.

use predator_messages::{node_state_name, text_of, ControlReply};
use serde::Serialize;
use serde_json::{json, Value};

/// The topic of the nodes' states.
pub const NODES_TOPIC: &str = "launcher/nodes";
/// The topic of the launch config's text.
pub const CONFIG_TOPIC: &str = "launcher/config";

/// One node as the launcher reports it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct NodeLine {
    /// Its name in the launch config.
    pub node: String,
    /// Its stage (or command).
    pub stage: String,
    /// Its process id (0 while not running).
    pub pid: u32,
    /// `starting`, `running`, `backoff`, `exited`, `failed`, `stopping`, `unresponsive`.
    pub state: String,
    /// Restarts so far.
    pub restarts: u32,
    /// Exit code of the last exit (-1 when none).
    pub last_exit_code: i32,
    /// Signal of the last exit (0 when none).
    pub last_signal: i32,
}

/// The nodes of a status reply.
pub fn nodes_of(reply: &ControlReply) -> Vec<NodeLine> {
    let n = (reply.node_count as usize).min(reply.nodes.len());
    reply.nodes[..n]
        .iter()
        .map(|s| NodeLine {
            node: text_of(&s.node),
            stage: text_of(&s.stage),
            pid: s.pid,
            state: node_state_name(s.state).to_string(),
            restarts: s.restarts,
            last_exit_code: s.last_exit_code,
            last_signal: s.last_signal,
        })
        .collect()
}

/// The JSON Schema of a `launcher/nodes` message.
pub fn nodes_schema() -> Value {
    let int = json!({ "type": "integer" });
    let text = json!({ "type": "string" });
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "predator launcher nodes",
        "type": "object",
        "properties": { "nodes": { "type": "array", "items": {
            "type": "object",
            "properties": {
                "node": text, "stage": text, "pid": int, "state": text, "restarts": int,
                "last_exit_code": int, "last_signal": int,
            },
            "required": ["node", "stage", "pid", "state", "restarts", "last_exit_code", "last_signal"],
        }}},
        "required": ["nodes"],
    })
}

/// The JSON Schema of a `launcher/config` message.
pub fn config_schema() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "predator launch config",
        "type": "object",
        "properties": { "path": { "type": "string" }, "text": { "type": "string" } },
        "required": ["path", "text"],
    })
}

/// What the launcher said last, to write only what changed.
#[derive(Debug, Default)]
pub struct LauncherLog {
    nodes: Option<Vec<NodeLine>>,
    config: Option<String>,
}

impl LauncherLog {
    /// The `launcher/nodes` message for `nodes`, when they differ from the last ones.
    pub fn nodes(&mut self, nodes: Vec<NodeLine>) -> Option<Vec<u8>> {
        if self.nodes.as_ref() == Some(&nodes) {
            return None;
        }
        let message = serde_json::to_vec(&json!({ "nodes": nodes })).ok();
        self.nodes = Some(nodes);
        message
    }

    /// The `launcher/config` message for the config at `path` with `text`, when it changed.
    pub fn config(&mut self, path: &str, text: String) -> Option<Vec<u8>> {
        if self.config.as_ref() == Some(&text) {
            return None;
        }
        let message = serde_json::to_vec(&json!({ "path": path, "text": text })).ok();
        self.config = Some(text);
        message
    }
}

#[cfg(test)]
mod tests {
    use predator_messages::{fixed_text, NODE_BACKOFF, NODE_RUNNING};

    use super::*;

    fn reply(pid: u32, state: u8, restarts: u32) -> ControlReply {
        let mut r = ControlReply {
            node_count: 1,
            ..ControlReply::default()
        };
        r.nodes[0].node = fixed_text("accumulator");
        r.nodes[0].stage = fixed_text("accumulator");
        r.nodes[0].pid = pid;
        r.nodes[0].state = state;
        r.nodes[0].restarts = restarts;
        r
    }

    #[test]
    fn a_restart_is_a_message_and_an_unchanged_status_is_none() {
        let mut log = LauncherLog::default();
        let first = log.nodes(nodes_of(&reply(10, NODE_RUNNING, 0))).unwrap();
        let v: Value = serde_json::from_slice(&first).unwrap();
        assert_eq!(v["nodes"][0]["node"], "accumulator");
        assert_eq!(v["nodes"][0]["state"], "running");
        assert!(log.nodes(nodes_of(&reply(10, NODE_RUNNING, 0))).is_none());
        let crashed = log.nodes(nodes_of(&reply(0, NODE_BACKOFF, 0))).unwrap();
        let v: Value = serde_json::from_slice(&crashed).unwrap();
        assert_eq!(v["nodes"][0]["state"], "backoff");
        let again = log.nodes(nodes_of(&reply(11, NODE_RUNNING, 1))).unwrap();
        let v: Value = serde_json::from_slice(&again).unwrap();
        assert_eq!(
            (
                v["nodes"][0]["pid"].as_u64(),
                v["nodes"][0]["restarts"].as_u64()
            ),
            (Some(11), Some(1))
        );
    }

    #[test]
    fn a_changed_config_is_a_message_and_the_same_text_is_none() {
        let mut log = LauncherLog::default();
        assert!(log.config("a.toml", "x = 1\n".into()).is_some());
        assert!(log.config("a.toml", "x = 1\n".into()).is_none());
        let m = log.config("a.toml", "x = 2\n".into()).unwrap();
        let v: Value = serde_json::from_slice(&m).unwrap();
        assert_eq!(v["text"], "x = 2\n");
        assert_eq!(nodes_schema()["properties"]["nodes"]["type"], "array");
        assert_eq!(config_schema()["required"][1], "text");
    }
}
