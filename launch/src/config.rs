//! Launch configs: read, check the whole file, and only then hand out a [`LaunchConfig`].
//!
//! Parsing runs in two passes over the same text. The first deserialises the launch keys
//! (unknown keys and wrong types are errors with the line and the key). The second hands each
//! node's `params` table, with its spans, to the parameter type of its built-in stage, so a typo
//! in a stage parameter is reported at its line too. Every check runs before anything starts.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

use crate::ros_domain::RosDomain;
use crate::stages::{self, BuiltinStage};

mod iox;
mod locate;

use locate::{key_at, key_from_text, unknown_field};

/// A config that cannot be used, with the place that makes it so.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}:{line}:{column}: {key}: {message}")]
pub struct ConfigError {
    /// The config file.
    pub path: String,
    /// 1-based line of the offending key or value (1 when the file could not be read).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// Dotted key of the offending entry (`nodes.sensor.params.rate`), or `(file)`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

/// When the launcher restarts a node that exited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Never: an exited node stays down.
    Never,
    /// When it exits with an error or is killed by a signal.
    OnFailure,
    /// Whenever it exits.
    Always,
}

/// A node's restart policy as written in the config.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RestartPolicy {
    /// `never`, `on-failure` (default) or `always`.
    pub policy: Policy,
    /// Most restarts within `window_s`; one more exit in the window and the node is given up
    /// (default 5).
    pub max: u32,
    /// The window for `max`, in seconds (default 60).
    pub window_s: f64,
    /// Wait before the first restart in a window, in ms (default 200); doubles for each further
    /// restart in the window, up to `backoff_max_ms`.
    pub backoff_ms: u64,
    /// Longest wait before a restart, in ms (default: `backoff_ms`, so no growth).
    pub backoff_max_ms: Option<u64>,
    /// Watchdog: restart the node when it has published no counters for this long, in seconds
    /// (at least 3, the time after which `status` shows it `unresponsive`). Default: none, an
    /// unresponsive node is shown and reported but left alone.
    pub unresponsive_s: Option<f64>,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self {
            policy: Policy::OnFailure,
            max: 5,
            window_s: 60.0,
            backoff_ms: 200,
            backoff_max_ms: None,
            unresponsive_s: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    name: Spanned<String>,
    #[serde(default)]
    #[allow(dead_code)] // documentation for people; read so that it is checked as a string
    description: Option<String>,
    iceoryx2_config: Option<Spanned<String>>,
    #[serde(default = "default_stop_timeout_ms")]
    stop_timeout_ms: Spanned<u64>,
    nodes: BTreeMap<String, RawNode>,
    ros_domain_id: Option<Spanned<toml::Value>>,
    #[serde(default)]
    share_ros_domain: bool,
}

fn default_stop_timeout_ms() -> Spanned<u64> {
    Spanned::new(0..0, 3000)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNode {
    stage: Option<Spanned<String>>,
    command: Option<Spanned<Vec<String>>>,
    restart: Option<Spanned<RestartPolicy>>,
    #[serde(default)]
    env: BTreeMap<String, String>,
    #[serde(default)]
    #[allow(dead_code)] // checked in the second pass, with the stage's own type
    params: Option<toml::Value>,
}

/// What a node runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NodeKind {
    /// A stage built into `predator` (run as `predator node STAGE`).
    Builtin(&'static str),
    /// Any program that speaks the services: a swapped-in stage.
    Command {
        /// The program (resolved: it exists and is executable, or is found on PATH).
        program: String,
        /// Its arguments.
        args: Vec<String>,
    },
}

/// One node of a checked config.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSpec {
    /// Its name in the config.
    pub name: String,
    /// What it runs.
    pub kind: NodeKind,
    /// Its `params` table as JSON, checked against the stage's parameter type when built-in.
    pub params_json: String,
    /// When to restart it.
    pub restart: RestartPolicy,
    /// Extra environment.
    pub env: BTreeMap<String, String>,
}

impl NodeSpec {
    /// The stage name, or the program of an external command.
    pub fn stage_label(&self) -> String {
        match &self.kind {
            NodeKind::Builtin(stage) => stage.to_string(),
            NodeKind::Command { program, .. } => Path::new(program)
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| program.clone()),
        }
    }
}

/// A launch config that passed every check.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchConfig {
    /// The file it came from.
    pub path: PathBuf,
    /// The instance name (`--name` overrides it).
    pub name: String,
    /// iceoryx2 config file every process starts from (resolved against the config's folder).
    pub iceoryx2_config: Option<PathBuf>,
    /// How long a node gets between SIGTERM and SIGKILL.
    pub stop_timeout: Duration,
    /// The nodes, in file order (the start order).
    pub nodes: Vec<NodeSpec>,
    /// The DDS domain of the instance's ROS 2 nodes (`ros_domain_id`; default: each node's own).
    pub ros_domain: RosDomain,
    /// `share_ros_domain = true`: this instance's controllers may share a DDS domain and a
    /// `cmd_vel` topic with a running instance's (default false: the launcher refuses).
    pub share_ros_domain: bool,
}

impl LaunchConfig {
    /// The node called `name`.
    pub fn node(&self, name: &str) -> Option<&NodeSpec> {
        self.nodes.iter().find(|n| n.name == name)
    }

    /// Gives every node the instance's DDS domain when the config sets `ros_domain_id` (as
    /// `ROS_DOMAIN_ID` in its environment, which the ROS 2 stages read when their `ros2` table
    /// names no domain; the check refuses a config that sets both). `instance` is the name the
    /// instance runs as (`--name` or the config's).
    pub fn apply_ros_domain(&mut self, instance: &str) {
        if let Some(domain) = self.ros_domain.domain_of(instance) {
            self.set_ros_domain(domain);
        }
    }

    /// Gives every node DDS domain `domain` (as `ROS_DOMAIN_ID`): the one the launcher chose.
    pub fn set_ros_domain(&mut self, domain: u16) {
        for node in &mut self.nodes {
            node.env.insert(
                crate::ros_domain::ROS_DOMAIN_ID_VAR.to_string(),
                domain.to_string(),
            );
        }
    }
}

/// Reads and checks the launch config at `path`.
pub fn load(path: &Path) -> Result<LaunchConfig, ConfigError> {
    parse(path, &read(path)?)
}

/// Changes to a launch config for one run (`launch --seed N --set key=value`), applied to the
/// file's keys before the whole config is checked as usual, so an unknown key is refused by name
/// exactly as in the file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Overrides {
    /// Every node parameter called `seed` that the config sets, in nested tables too (a
    /// camera's), is set to this.
    pub seed: Option<u64>,
    /// Dotted keys and their values (TOML values; text that is not one is taken as a string).
    pub sets: Vec<(String, String)>,
}

impl Overrides {
    /// Parses one `--set` argument, `dotted.key=value`.
    pub fn parse_set(arg: &str) -> Result<(String, String), String> {
        let (key, value) = arg
            .split_once('=')
            .ok_or_else(|| format!("`{arg}` is not KEY=VALUE (e.g. nodes.world.params.seed=3)"))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(format!("`{key}` is not a dotted key"));
        }
        Ok((key.to_string(), value.trim().to_string()))
    }

    fn is_empty(&self) -> bool {
        self.seed.is_none() && self.sets.is_empty()
    }
}

/// Reads the launch config at `path`, applies `overrides`, and checks the result. With
/// overrides, errors name the file as `PATH (with --set or --seed)`: their lines are those of
/// the changed config.
pub fn load_with(path: &Path, overrides: &Overrides) -> Result<LaunchConfig, ConfigError> {
    let text = read(path)?;
    if overrides.is_empty() {
        return parse(path, &text);
    }
    let refuse = |key: &str, message: String| ConfigError {
        path: path.display().to_string(),
        line: 1,
        column: 1,
        key: key.to_string(),
        message,
    };
    let mut doc: toml::Table =
        toml::from_str(&text).map_err(|e| refuse("(document)", e.message().to_string()))?;
    if let Some(seed) = overrides.seed {
        /// Sets every `seed` key of `table` and its nested tables; returns how many.
        fn set_seeds(table: &mut toml::Table, seed: u64) -> usize {
            let mut n = 0;
            for (key, value) in table.iter_mut() {
                if key == "seed" {
                    *value = toml::Value::Integer(seed as i64);
                    n += 1;
                } else if let Some(inner) = value.as_table_mut() {
                    n += set_seeds(inner, seed);
                }
            }
            n
        }
        let mut seeded = 0;
        if let Some(nodes) = doc.get_mut("nodes").and_then(|n| n.as_table_mut()) {
            for (_, node) in nodes.iter_mut() {
                if let Some(params) = node.get_mut("params").and_then(|p| p.as_table_mut()) {
                    seeded += set_seeds(params, seed);
                }
            }
        }
        if seeded == 0 {
            return Err(refuse(
                "--seed",
                "no node of this config sets a `seed` parameter".into(),
            ));
        }
    }
    for (key, value) in &overrides.sets {
        let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.clone()));
        let parts: Vec<&str> = key.split('.').collect();
        let (last, parents) = parts
            .split_last()
            .ok_or_else(|| refuse(key, "empty key".into()))?;
        let mut table = &mut doc;
        for (i, part) in parents.iter().enumerate() {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| {
                refuse(
                    &parts[..=i].join("."),
                    format!("--set {key}: `{}` is not a table", parts[..=i].join(".")),
                )
            })?;
        }
        table.insert(last.to_string(), value);
    }
    let changed = toml::to_string(&doc).map_err(|e| refuse("(document)", e.to_string()))?;
    // Relative paths in the config still resolve against the file's folder.
    let file = path.file_name().unwrap_or_default().to_string_lossy();
    let label = path
        .parent()
        .unwrap_or(Path::new("."))
        .join(format!("{file} (with --set or --seed)"));
    let mut cfg = parse(&label, &changed)?;
    cfg.path = path.to_path_buf();
    Ok(cfg)
}

/// The text of the file at `path`, or an error at its line 1.
fn read(path: &Path) -> Result<String, ConfigError> {
    if let Some(problem) = predator_runtime::FileProblem::of(path) {
        return Err(ConfigError {
            path: path.display().to_string(),
            line: 1,
            column: 1,
            key: "(file)".into(),
            message: problem.to_string(),
        });
    }
    std::fs::read_to_string(path).map_err(|e| ConfigError {
        path: path.display().to_string(),
        line: 1,
        column: 1,
        key: "(file)".into(),
        message: format!("cannot read: {e}"),
    })
}

/// Checks the launch config `text`, read from `path` (used for messages and relative paths).
pub fn parse(path: &Path, text: &str) -> Result<LaunchConfig, ConfigError> {
    let ctx = Ctx { path, text };
    let doc = DeTable::parse(text).map_err(|e| ctx.toml_error(None, e))?;
    let raw: RawConfig =
        toml::from_str(text).map_err(|e| ctx.toml_error(Some(doc.get_ref()), e))?;

    let name = raw.name.get_ref().clone();
    predator_runtime::validate_instance_name(&name)
        .map_err(|e| ctx.at(raw.name.span(), "name", e.to_string()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let iceoryx2_config = match &raw.iceoryx2_config {
        Some(file) => {
            // Absolute, so that control commands from another folder find the same file.
            let resolved =
                predator_runtime::resolve_file("iceoryx2_config", base, Path::new(file.get_ref()))
                    .map_err(|e| ctx.at(file.span(), "iceoryx2_config", e.to_string()))?;
            iox::check_file(&resolved)?;
            Some(resolved)
        }
        None => {
            iox::check_root(&iox::default_root()).map_err(|e| {
                ctx.at(
                    0..0,
                    "iceoryx2_config",
                    format!("{e}; name an iceoryx2 config with another `global.root-path`"),
                )
            })?;
            None
        }
    };
    let ros_domain = ros_domain(&ctx, raw.ros_domain_id.as_ref())?;
    let stop_ms = *raw.stop_timeout_ms.get_ref();
    if !(100..=60_000).contains(&stop_ms) {
        return Err(ctx.at(
            raw.stop_timeout_ms.span(),
            "stop_timeout_ms",
            format!("{stop_ms} is outside 100..=60000"),
        ));
    }

    let nodes_table = doc
        .get_ref()
        .get("nodes")
        .and_then(|v| v.get_ref().as_table().map(|t| (v.span(), t)));
    let Some((nodes_span, nodes_table)) = nodes_table else {
        return Err(ctx.at(0..0, "nodes", "expected a table of nodes".into()));
    };
    if raw.nodes.is_empty() {
        return Err(ctx.at(nodes_span, "nodes", "no nodes to launch".into()));
    }
    if raw.nodes.len() > predator_messages::MAX_NODES {
        return Err(ctx.at(
            nodes_span,
            "nodes",
            format!(
                "{} nodes; at most {}",
                raw.nodes.len(),
                predator_messages::MAX_NODES
            ),
        ));
    }

    let mut nodes = Vec::with_capacity(raw.nodes.len());
    // Where each accumulator's `side` and each inferencer's `weights` is, for the check below.
    let mut cnn_sides = Vec::new();
    // The parsed document keeps file order (serde's map does not): it gives the start order.
    for (key, value) in nodes_table.iter() {
        let node_name: &str = key.get_ref();
        let raw_node = &raw.nodes[node_name];
        let key_path = format!("nodes.{node_name}");
        predator_runtime::validate_node_name(node_name)
            .map_err(|e| ctx.at(key.span(), &key_path, e.to_string()))?;
        let node_table = value.get_ref().as_table();
        let kind = node_kind(&ctx, &key_path, key.span(), raw_node)?;
        let params_value = node_table.and_then(|t| t.get("params"));
        if let Some(setting) = &raw.ros_domain_id {
            node_keeps_the_ros_domain(
                &ctx,
                &key_path,
                key.span(),
                raw_node,
                params_value,
                setting,
            )?;
        }
        let params_json = match &kind {
            NodeKind::Builtin(stage) => {
                let Some(stage) = stages::find(stage) else {
                    return Err(ctx.at(key.span(), &key_path, format!("no stage `{stage}`")));
                };
                check_params(&ctx, &key_path, key.span(), stage, params_value, base)?
            }
            NodeKind::Command { .. } => external_params(&ctx, &key_path, params_value)?,
        };
        let restart = match &raw_node.restart {
            Some(r) => {
                check_restart(&ctx, &key_path, r)?;
                *r.get_ref()
            }
            None => RestartPolicy::default(),
        };
        for var in raw_node.env.keys() {
            if var.is_empty() || var.contains('=') || var.contains('\0') {
                return Err(ctx.at(
                    key.span(),
                    &format!("{key_path}.env"),
                    format!("`{var}` is not a valid environment variable name"),
                ));
            }
        }
        if let NodeKind::Builtin(stage @ ("accumulator" | "inferencer")) = kind {
            let param = if stage == "accumulator" {
                "side"
            } else {
                "weights"
            };
            let at = params_value
                .and_then(|p| p.get_ref().as_table())
                .and_then(|t| t.get(param))
                .map_or(key.span(), |v| v.span());
            cnn_sides.push((nodes.len(), at, format!("{key_path}.params.{param}")));
        }
        nodes.push(NodeSpec {
            name: node_name.to_string(),
            kind,
            params_json,
            restart,
            env: raw_node.env.clone(),
        });
    }

    cnn_sides_agree(&ctx, &nodes, &cnn_sides)?;

    Ok(LaunchConfig {
        path: path.to_path_buf(),
        name,
        iceoryx2_config,
        stop_timeout: Duration::from_millis(stop_ms),
        nodes,
        ros_domain,
        share_ros_domain: raw.share_ros_domain,
    })
}

/// Every inferencer's weights take the side the (first) accumulator makes: otherwise the stage
/// would refuse each input of the trial. `at` holds, per node, where its `side` or `weights` is.
fn cnn_sides_agree(
    ctx: &Ctx<'_>,
    nodes: &[NodeSpec],
    at: &[(usize, Range<usize>, String)],
) -> Result<(), ConfigError> {
    let param = |index: usize| -> Option<serde_json::Value> {
        serde_json::from_str::<serde_json::Value>(&nodes[index].params_json).ok()
    };
    let mut made = None;
    for (index, _, key) in at {
        if nodes[*index].kind != NodeKind::Builtin("accumulator") {
            continue;
        }
        let side = param(*index).and_then(|p| p["side"].as_u64());
        if let (Some(side), None) = (side, &made) {
            made = Some((side, key, &nodes[*index].name));
        }
    }
    let Some((side, side_key, accumulator)) = made else {
        return Ok(());
    };
    for (index, span, key) in at {
        if nodes[*index].kind != NodeKind::Builtin("inferencer") {
            continue;
        }
        let Some(weights) = param(*index).and_then(|p| p["weights"].as_str().map(PathBuf::from))
        else {
            continue;
        };
        // The file was checked whole with the node's parameters: its header is enough here.
        let Ok(arch) = predator_inferencer::read_arch(&weights) else {
            continue;
        };
        let takes = arch.input_side;
        if takes as u64 != side {
            return Err(ctx.at(
                span.clone(),
                key,
                format!(
                    "{} takes {takes}x{takes} inputs; the accumulator `{accumulator}` makes \
                     {side}x{side} (`{side_key}`)",
                    weights.display()
                ),
            ));
        }
    }
    Ok(())
}

/// The top-level `ros_domain_id`: a domain id, or `"per-instance"`.
fn ros_domain(
    ctx: &Ctx<'_>,
    setting: Option<&Spanned<toml::Value>>,
) -> Result<RosDomain, ConfigError> {
    let Some(setting) = setting else {
        return Ok(RosDomain::PerNode);
    };
    let max = crate::ros_domain::MAX_DOMAIN_ID;
    match setting.get_ref() {
        toml::Value::Integer(d) if (0..=i64::from(max)).contains(d) => {
            Ok(RosDomain::Fixed(*d as u16))
        }
        toml::Value::String(s) if s == "per-instance" => Ok(RosDomain::PerInstance),
        other => Err(ctx.at(
            setting.span(),
            "ros_domain_id",
            format!("{other} is neither a domain id in 0..={max} nor \"per-instance\""),
        )),
    }
}

/// With a top-level `ros_domain_id`, no node sets a domain of its own (`params.ros2.domain_id`
/// or `env.ROS_DOMAIN_ID`): one of the two would silently win.
fn node_keeps_the_ros_domain(
    ctx: &Ctx<'_>,
    key_path: &str,
    key_span: Range<usize>,
    node: &RawNode,
    params: Option<&Spanned<DeValue<'_>>>,
    setting: &Spanned<toml::Value>,
) -> Result<(), ConfigError> {
    let (line, _) = ctx.line_col(setting.span().start);
    let message = format!(
        "the config's `ros_domain_id` (line {line}) sets the domain of every node; remove this key"
    );
    let own = params
        .and_then(|p| p.get_ref().as_table())
        .and_then(|t| t.get("ros2"))
        .and_then(|r| r.get_ref().as_table())
        .and_then(|r| r.get("domain_id"));
    if let Some(own) = own {
        return Err(ctx.at(
            own.span(),
            &format!("{key_path}.params.ros2.domain_id"),
            message,
        ));
    }
    if node.env.contains_key(crate::ros_domain::ROS_DOMAIN_ID_VAR) {
        return Err(ctx.at(
            key_span,
            &format!("{key_path}.env.{}", crate::ros_domain::ROS_DOMAIN_ID_VAR),
            message,
        ));
    }
    Ok(())
}

fn node_kind(
    ctx: &Ctx<'_>,
    key_path: &str,
    key_span: Range<usize>,
    node: &RawNode,
) -> Result<NodeKind, ConfigError> {
    match (&node.stage, &node.command) {
        (Some(_), Some(command)) => Err(ctx.at(
            command.span(),
            &format!("{key_path}.command"),
            "a node has either `stage` or `command`, not both".into(),
        )),
        (None, None) => Err(ctx.at(
            key_span,
            key_path,
            format!(
                "a node needs `stage` (one of: {}) or `command`",
                stages::names().join(", ")
            ),
        )),
        (Some(stage), None) => match stages::find(stage.get_ref()) {
            Some(found) => Ok(NodeKind::Builtin(found.name)),
            None => Err(ctx.at(
                stage.span(),
                &format!("{key_path}.stage"),
                format!(
                    "unknown stage `{}`; built-in stages: {} (or use `command` to run another program)",
                    stage.get_ref(),
                    stages::names().join(", ")
                ),
            )),
        },
        (None, Some(command)) => {
            let argv = command.get_ref();
            let Some(program) = argv.first() else {
                return Err(ctx.at(
                    command.span(),
                    &format!("{key_path}.command"),
                    "the command is empty".into(),
                ));
            };
            let resolved = resolve_program(program, ctx.path).ok_or_else(|| {
                ctx.at(
                    command.span(),
                    &format!("{key_path}.command"),
                    format!("program `{program}` not found (nor executable)"),
                )
            })?;
            Ok(NodeKind::Command {
                program: resolved,
                args: argv[1..].to_vec(),
            })
        }
    }
}

/// A program given with a slash is taken relative to the config's folder; a bare name is looked
/// up on PATH.
fn resolve_program(program: &str, config_path: &Path) -> Option<String> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |p: &Path| {
        p.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    if program.contains('/') {
        let base = config_path.parent().unwrap_or(Path::new("."));
        let p = base.join(program);
        return executable(&p).then(|| p.to_string_lossy().into_owned());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(program))
        .find(|p| executable(p))
        .map(|p| p.to_string_lossy().into_owned())
}

fn check_restart(
    ctx: &Ctx<'_>,
    key_path: &str,
    restart: &Spanned<RestartPolicy>,
) -> Result<(), ConfigError> {
    let r = restart.get_ref();
    let key = format!("{key_path}.restart");
    if !(r.window_s.is_finite() && r.window_s > 0.0) {
        return Err(ctx.at(
            restart.span(),
            &format!("{key}.window_s"),
            "must be > 0".into(),
        ));
    }
    if r.backoff_ms > 600_000 {
        return Err(ctx.at(
            restart.span(),
            &format!("{key}.backoff_ms"),
            "at most 600000".into(),
        ));
    }
    if r.backoff_max_ms.is_some_and(|m| m < r.backoff_ms) {
        return Err(ctx.at(
            restart.span(),
            &format!("{key}.backoff_max_ms"),
            "must be at least backoff_ms".into(),
        ));
    }
    let least_s = predator_messages::UNRESPONSIVE_AFTER_MS as f64 / 1000.0;
    if r.unresponsive_s
        .is_some_and(|s| !(s.is_finite() && (least_s..=3600.0).contains(&s)))
    {
        return Err(ctx.at(
            restart.span(),
            &format!("{key}.unresponsive_s"),
            format!("must be in {least_s}..=3600 seconds"),
        ));
    }
    Ok(())
}

fn check_params(
    ctx: &Ctx<'_>,
    key_path: &str,
    node_span: Range<usize>,
    stage: &BuiltinStage,
    params: Option<&Spanned<DeValue<'_>>>,
    base: &Path,
) -> Result<String, ConfigError> {
    let key = format!("{key_path}.params");
    let (span, table) = match params {
        Some(v) => match v.get_ref().as_table() {
            Some(t) => (v.span(), t.clone()),
            None => return Err(ctx.at(v.span(), &key, "expected a table".into())),
        },
        // No table: an error (a required `source`) is about the node itself.
        None => (node_span, DeTable::new()),
    };
    let de = toml::de::Deserializer::from(Spanned::new(span.clone(), table.clone()));
    (stage.check_params)(de, base).map_err(|e| match e {
        stages::ParamsError::Toml(e) => {
            let inner = e.span().unwrap_or(span.clone());
            let mut err = ctx.at(inner.clone(), &key, e.message().to_string());
            let table = params.and_then(|p| p.get_ref().as_table());
            let found = key_at(table, inner.start);
            // A key whose value is a table or an array is where the error is, not what it is.
            let scalar = found.as_deref().is_some_and(|f| {
                locate::value_at(table, f)
                    .is_some_and(|v| !matches!(v, DeValue::Table(_) | DeValue::Array(_)))
            });
            if let (true, Some(found)) = (scalar, &found) {
                err.key = format!("{key}.{found}");
            } else if let Some((name, at)) = unknown_field(e.message(), table) {
                // Buffered (tagged) parameter types lose the spans: find the key by name.
                err = ctx.at(at, &format!("{key}.{name}"), e.message().to_string());
            } else if let Some((path, at)) = table.and_then(|t| {
                let path = culprit(stage, base, &span, t)?;
                Some((locate::dotted(&path), locate::span_of(t, &path)?))
            }) {
                // ... and a wrong value in them has no name either: find the entry by removal.
                err = ctx.at(at, &format!("{key}.{path}"), e.message().to_string());
            } else if let Some(found) = found {
                err.key = format!("{key}.{found}");
            }
            err
        }
        stages::ParamsError::Encode(e) => ctx.at(span.clone(), &key, e.to_string()),
        stages::ParamsError::Invalid(e) => {
            let (parameter, message) = (e.parameter(), e.to_string());
            // A dotted parameter (`field.safety_radius_m`) is in a nested table.
            let mut at = None;
            let mut table = params.and_then(|p| p.get_ref().as_table());
            for part in parameter.split('.') {
                let Some(value) = table.and_then(|t| t.get(part)) else {
                    break;
                };
                at = Some(value.span());
                table = value.get_ref().as_table();
            }
            let at = at.unwrap_or(span.clone());
            ctx.at(at, &format!("{key}.{parameter}"), message)
        }
    })
}

/// The entry of the params table `table` that makes its stage's shape check fail (see
/// [`locate::culprit_by_removal`]).
fn culprit(
    stage: &BuiltinStage,
    base: &Path,
    span: &Range<usize>,
    table: &DeTable<'_>,
) -> Option<Vec<locate::Step>> {
    let de = toml::de::Deserializer::from(Spanned::new(span.clone(), table.clone()));
    let value = toml::Value::deserialize(de).ok()?;
    locate::culprit_by_removal(&value, |candidate| {
        let Ok(text) = toml::to_string(candidate) else {
            return true;
        };
        let Ok(de) = toml::de::Deserializer::parse(&text) else {
            return true;
        };
        matches!(
            (stage.check_params)(de, base),
            Err(stages::ParamsError::Toml(_))
        )
    })
}

fn external_params(
    ctx: &Ctx<'_>,
    key_path: &str,
    params: Option<&Spanned<DeValue<'_>>>,
) -> Result<String, ConfigError> {
    let Some(v) = params else {
        return Ok("{}".into());
    };
    let Some(table) = v.get_ref().as_table() else {
        return Err(ctx.at(
            v.span(),
            &format!("{key_path}.params"),
            "expected a table".into(),
        ));
    };
    let de = toml::de::Deserializer::from(Spanned::new(v.span(), table.clone()));
    let value = serde_json::Value::deserialize(de).map_err(|e| {
        ctx.at(
            v.span(),
            &format!("{key_path}.params"),
            e.message().to_string(),
        )
    })?;
    Ok(value.to_string())
}

struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Ctx<'_> {
    fn line_col(&self, pos: usize) -> (usize, usize) {
        let pos = pos.min(self.text.len());
        let before = &self.text[..pos];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, column)
    }

    fn at(&self, span: Range<usize>, key: &str, message: String) -> ConfigError {
        let (line, column) = self.line_col(span.start);
        ConfigError {
            path: self.path.display().to_string(),
            line,
            column,
            key: key.to_string(),
            message,
        }
    }

    fn toml_error(&self, doc: Option<&DeTable<'_>>, e: toml::de::Error) -> ConfigError {
        let span = e.span().unwrap_or(0..0);
        let key = match doc {
            Some(doc) => key_at(Some(doc), span.start),
            // Not even parsed (a duplicate key or table): read the key off the text.
            None => key_from_text(self.text, span.start),
        }
        .unwrap_or_else(|| "(document)".into());
        self.at(span, &key, e.message().trim().to_string())
    }
}

#[cfg(test)]
mod tests;
