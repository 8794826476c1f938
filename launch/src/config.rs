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

use crate::stages::{self, BuiltinStage};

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
}

impl LaunchConfig {
    /// The node called `name`.
    pub fn node(&self, name: &str) -> Option<&NodeSpec> {
        self.nodes.iter().find(|n| n.name == name)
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
            let resolved = base.join(file.get_ref());
            if !resolved.is_file() {
                return Err(ctx.at(
                    file.span(),
                    "iceoryx2_config",
                    format!("file {} does not exist", resolved.display()),
                ));
            }
            check_iceoryx2_file(&resolved)?;
            // Absolute, so that control commands from another folder find the same file.
            Some(std::fs::canonicalize(&resolved).unwrap_or(resolved))
        }
        None => None,
    };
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
        let params_json = match &kind {
            NodeKind::Builtin(stage) => {
                let stage = stages::find(stage).expect("node_kind checked the stage");
                check_params(&ctx, &key_path, stage, params_value, base)?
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
        nodes.push(NodeSpec {
            name: node_name.to_string(),
            kind,
            params_json,
            restart,
            env: raw_node.env.clone(),
        });
    }

    Ok(LaunchConfig {
        path: path.to_path_buf(),
        name,
        iceoryx2_config,
        stop_timeout: Duration::from_millis(stop_ms),
        nodes,
    })
}

/// iceoryx2 ignores keys it does not know; a typo there would silently keep a default. Every key
/// of the file must exist in iceoryx2's own default config, with a value of the same kind.
fn check_iceoryx2_file(path: &Path) -> Result<(), ConfigError> {
    let text = read(path)?;
    let ctx = Ctx { path, text: &text };
    let doc = DeTable::parse(&text).map_err(|e| ctx.toml_error(None, e))?;
    let defaults = toml::Table::try_from(iceoryx2::config::Config::default()).map_err(|e| {
        ctx.at(
            0..0,
            "(file)",
            format!("cannot list iceoryx2's settings: {e}"),
        )
    })?;
    fn walk(
        ctx: &Ctx<'_>,
        prefix: &str,
        table: &DeTable<'_>,
        known: &toml::Table,
    ) -> Result<(), ConfigError> {
        for (k, v) in table.iter() {
            let key = format!("{prefix}{}", k.get_ref());
            let Some(default) = known.get(k.get_ref().as_ref()) else {
                let mut names: Vec<&str> = known.keys().map(String::as_str).collect();
                names.sort_unstable();
                return Err(ctx.at(
                    k.span(),
                    &key,
                    format!("iceoryx2 has no such setting (here: {})", names.join(", ")),
                ));
            };
            match (v.get_ref().as_table(), default.as_table()) {
                (Some(t), Some(d)) => walk(ctx, &format!("{key}."), t, d)?,
                (None, None) => {}
                _ => {
                    return Err(ctx.at(v.span(), &key, format!("expected {}", default.type_str())))
                }
            }
        }
        Ok(())
    }
    walk(&ctx, "", doc.get_ref(), &defaults)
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
        None => (0..0, DeTable::new()),
    };
    let de = toml::de::Deserializer::from(Spanned::new(span.clone(), table));
    (stage.check_params)(de, base).map_err(|e| match e {
        stages::ParamsError::Toml(e) => {
            let inner = e.span().unwrap_or(span.clone());
            let mut err = ctx.at(inner.clone(), &key, e.message().to_string());
            let table = params.and_then(|p| p.get_ref().as_table());
            if let Some(found) = key_at(table, inner.start) {
                err.key = format!("{key}.{found}");
            } else if let Some((name, at)) = unknown_field(e.message(), table) {
                // Buffered (tagged) parameter types lose the spans: find the key by name.
                err = ctx.at(at, &format!("{key}.{name}"), e.message().to_string());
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

/// The key named by serde's "unknown field `x`" message, with its span in `table`.
fn unknown_field(message: &str, table: Option<&DeTable<'_>>) -> Option<(String, Range<usize>)> {
    let rest = message.split("unknown field `").nth(1)?;
    let name = rest.split('`').next()?;
    let span = table?.get(name)?.span();
    Some((name.to_string(), span))
}

/// The dotted key inside `table` whose key or value holds byte `pos`. Tables are searched
/// whatever their own span: a `[header]` table's span does not cover its keys.
fn key_at(table: Option<&DeTable<'_>>, pos: usize) -> Option<String> {
    let table = table?;
    for (k, v) in table.iter() {
        if k.span().contains(&pos) {
            return Some(k.get_ref().to_string());
        }
        if let Some(inner) = key_at(v.get_ref().as_table(), pos) {
            return Some(format!("{}.{inner}", k.get_ref()));
        }
        if v.get_ref().as_table().is_none() && v.span().contains(&pos) {
            return Some(k.get_ref().to_string());
        }
    }
    None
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
        let key = key_at(doc, span.start).unwrap_or_else(|| "(document)".into());
        self.at(span, &key, e.message().trim().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(text: &str) -> Result<LaunchConfig, ConfigError> {
        parse(Path::new("test.toml"), text)
    }

    const GOOD: &str = r#"
name = "t1"
[nodes.sensor]
stage = "sensor"
restart = { policy = "always", max = 3, window_s = 10, backoff_ms = 50 }
[nodes.sensor.params]
source = "synthetic"
event_rate_hz = 1000.0

[nodes.accumulator]
stage = "accumulator"
"#;

    #[test]
    fn overrides_change_keys_and_seeds_and_refuse_unknown_keys_by_name() {
        let dir = std::env::temp_dir().join(format!("predator-overrides-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("o.toml");
        std::fs::write(
            &path,
            "name = \"o1\"\n[nodes.sensor]\nstage = \"sensor\"\n[nodes.sensor.params]\n\
             source = \"synthetic\"\nseed = 1\n[nodes.accumulator]\nstage = \"accumulator\"\n",
        )
        .unwrap();
        let sets = |pairs: &[&str]| Overrides {
            seed: Some(7),
            sets: pairs
                .iter()
                .map(|p| Overrides::parse_set(p).unwrap())
                .collect(),
        };
        let cfg = load_with(
            &path,
            &sets(&["nodes.accumulator.params.side=54", "name=o2"]),
        )
        .unwrap();
        assert_eq!(cfg.name, "o2");
        assert_eq!(cfg.path, path);
        let params = |n: &str| cfg.node(n).unwrap().params_json.clone();
        assert!(
            params("sensor").contains("\"seed\":7"),
            "{}",
            params("sensor")
        );
        assert!(
            params("accumulator").contains("\"side\":54"),
            "{}",
            params("accumulator")
        );
        let e = load_with(&path, &sets(&["nodes.accumulator.params.sides=54"])).unwrap_err();
        assert_eq!(e.key, "nodes.accumulator.params.sides", "{e}");
        assert!(e.path.contains("--set"), "{e}");
        let e = load_with(&path, &sets(&["nodes.accumulator.params.side=40"])).unwrap_err();
        assert_eq!(e.key, "nodes.accumulator.params.side", "{e}");
        assert!(Overrides::parse_set("no-equals").is_err());
        assert!(Overrides::parse_set("a..b=1").is_err());
        std::fs::write(
            &path,
            "name = \"o3\"\n[nodes.accumulator]\nstage = \"accumulator\"\n",
        )
        .unwrap();
        let e = load_with(
            &path,
            &Overrides {
                seed: Some(1),
                sets: vec![],
            },
        )
        .unwrap_err();
        assert_eq!(e.key, "--seed");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_good_config_keeps_file_order_and_defaults() {
        let c = parse_str(GOOD).unwrap();
        assert_eq!(c.name, "t1");
        let names: Vec<_> = c.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, ["sensor", "accumulator"]);
        assert_eq!(c.nodes[0].restart.policy, Policy::Always);
        assert_eq!(c.nodes[1].restart, RestartPolicy::default());
        assert!(c.nodes[0].params_json.contains("\"event_rate_hz\":1000.0"));
        assert_eq!(c.stop_timeout, Duration::from_secs(3));
    }

    #[test]
    fn an_unknown_top_level_key_names_line_and_key() {
        let e = parse_str("name = \"a\"\nbogus = 1\n[nodes.s]\nstage = \"sensor\"\n").unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (2, "bogus"), "{e}");
        assert!(e.message.contains("unknown field"), "{e}");
    }

    #[test]
    fn an_unknown_node_key_names_line_and_key() {
        let e =
            parse_str("name = \"a\"\n[nodes.s]\nstage = \"sensor\"\nrestrat = 1\n").unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (4, "nodes.s.restrat"), "{e}");
    }

    #[test]
    fn an_unknown_stage_parameter_names_line_and_key() {
        let text = "name = \"a\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s.params]\nsource = \"synthetic\"\nevent_rat_hz = 5.0\n";
        let e = parse_str(text).unwrap_err();
        assert_eq!(e.line, 6, "{e}");
        assert_eq!(e.key, "nodes.s.params.event_rat_hz", "{e}");
    }

    #[test]
    fn a_wrong_type_names_line_and_key() {
        let e =
            parse_str("name = \"a\"\nstop_timeout_ms = \"soon\"\n[nodes.s]\nstage = \"sensor\"\n")
                .unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (2, "stop_timeout_ms"), "{e}");
        let text = "name = \"a\"\n[nodes.s]\nstage = \"accumulator\"\n[nodes.s.params]\nevents_per_frame = \"many\"\n";
        let e = parse_str(text).unwrap_err();
        assert_eq!(
            (e.line, e.key.as_str()),
            (5, "nodes.s.params.events_per_frame"),
            "{e}"
        );
    }

    #[test]
    fn an_unknown_stage_lists_the_known_ones() {
        let e = parse_str("name = \"a\"\n[nodes.x]\nstage = \"teleporter\"\n").unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (3, "nodes.x.stage"), "{e}");
        assert!(e.message.contains("sensor"), "{e}");
    }

    #[test]
    fn a_missing_program_or_file_is_an_error() {
        let e =
            parse_str("name = \"a\"\n[nodes.x]\ncommand = [\"./no-such-program\"]\n").unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (3, "nodes.x.command"), "{e}");
        let e = parse_str(
            "name = \"a\"\niceoryx2_config = \"nope.toml\"\n[nodes.x]\nstage = \"sensor\"\n",
        )
        .unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (2, "iceoryx2_config"), "{e}");
    }

    #[test]
    fn the_shipped_iceoryx2_config_checks_and_typos_in_one_are_found() {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/iceoryx2.toml");
        check_iceoryx2_file(&shipped).unwrap();
        let dir = std::env::temp_dir().join(format!("predator-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("iox.toml");
        std::fs::write(&bad, "[global]\nroot-path = \"/tmp/x/\"\n[global.node]\ncleanup-dead-nodes-on-creaton = true\n").unwrap();
        let e = check_iceoryx2_file(&bad).unwrap_err();
        assert_eq!(
            (e.line, e.key.as_str()),
            (4, "global.node.cleanup-dead-nodes-on-creaton"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn semantic_parameter_errors_point_at_the_parameter() {
        let text =
            "name = \"a\"\n[nodes.s]\nstage = \"accumulator\"\n[nodes.s.params]\nside = 40\n";
        let e = parse_str(text).unwrap_err();
        assert_eq!(e.key, "nodes.s.params.side", "{e}");
        assert_eq!(e.line, 5, "{e}");
    }

    #[test]
    fn errors_in_nested_parameter_tables_point_at_the_nested_key() {
        let text = "name = \"a\"\n[nodes.c]\nstage = \"controller\"\n[nodes.c.params.field]\n\
                    safety_radius_m = 0.7\nsoft_radius_m = 0.5\n";
        let e = parse_str(text).unwrap_err();
        assert_eq!(e.key, "nodes.c.params.field.soft_radius_m", "{e}");
        assert_eq!(e.line, 6, "{e}");
        let text = "name = \"a\"\n[nodes.c]\nstage = \"controller\"\n\
                    [nodes.c.params.ros2]\nnamespace = \"robot\"\n";
        let e = parse_str(text).unwrap_err();
        assert_eq!(e.key, "nodes.c.params.ros2.namespace", "{e}");
        assert_eq!(e.line, 5, "{e}");
    }

    #[test]
    fn external_commands_take_any_params() {
        let text = "name = \"a\"\n[nodes.x]\ncommand = [\"sh\", \"-c\", \"true\"]\nparams = { gain = 2 }\n";
        let c = parse_str(text).unwrap();
        assert!(matches!(c.nodes[0].kind, NodeKind::Command { .. }));
        assert_eq!(c.nodes[0].params_json, r#"{"gain":2}"#);
    }

    #[test]
    fn bad_names_and_empty_node_sets_are_refused() {
        assert!(parse_str("name = \"a b\"\n[nodes.s]\nstage = \"sensor\"\n").is_err());
        assert!(parse_str("name = \"a\"\n[nodes]\n").is_err());
        let e = parse_str("name = \"a\"\n[nodes.s]\nstage = \"sensor\"\ncommand = [\"sh\"]\n")
            .unwrap_err();
        assert!(e.message.contains("not both"), "{e}");
    }
}
