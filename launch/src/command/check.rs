//! `predator check`: validate a launch config whole, start nothing.

use std::path::PathBuf;

use crate::config;

/// The flags of `predator check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The launch config (TOML).
    pub config: PathBuf,
}

/// Runs `predator check`.
pub fn run(args: &CheckArgs) -> anyhow::Result<()> {
    let cfg = config::load(&args.config)?;
    let nodes: Vec<String> = cfg
        .nodes
        .iter()
        .map(|n| format!("{} ({})", n.name, n.stage_label()))
        .collect();
    println!(
        "{}: ok: instance `{}`, {} nodes: {}",
        args.config.display(),
        cfg.name,
        cfg.nodes.len(),
        nodes.join(", ")
    );
    Ok(())
}
