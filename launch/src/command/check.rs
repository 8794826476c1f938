//! `predator check`: validate a launch config whole, start nothing.

use std::path::PathBuf;

use crate::config;
use crate::ros_domain::{self, RosDomain};

/// The flags of `predator check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The launch config (TOML).
    pub config: PathBuf,
    /// Check it as this instance (default: the config's `name`): the name decides a
    /// `ros_domain_id = "per-instance"` domain.
    #[arg(long)]
    pub name: Option<String>,
}

/// Runs `predator check`.
pub fn run(args: &CheckArgs) -> anyhow::Result<()> {
    let cfg = config::load(&args.config)?;
    let name = args.name.clone().unwrap_or_else(|| cfg.name.clone());
    predator_runtime::validate_instance_name(&name)?;
    let nodes: Vec<String> = cfg
        .nodes
        .iter()
        .map(|n| format!("{} ({})", n.name, n.stage_label()))
        .collect();
    println!(
        "{}: ok: instance `{name}`, {} nodes: {}",
        args.config.display(),
        cfg.nodes.len(),
        nodes.join(", ")
    );
    let env = std::env::var(ros_domain::ROS_DOMAIN_ID_VAR).ok();
    let links = ros_domain::robot_links(&cfg, &name, env.as_deref())?;
    let how = match cfg.ros_domain {
        RosDomain::PerNode => "the node's own",
        RosDomain::Fixed(_) => "ros_domain_id",
        RosDomain::PerInstance => "per instance",
    };
    for link in &links {
        println!(
            "  controller `{}` drives {} in ROS 2 domain {} ({how})",
            link.node, link.cmd_vel, link.domain
        );
    }
    // What the launcher would refuse now, while these instances run (not a fault of the file).
    let running = crate::registry::running();
    let others = crate::registry::Entry::links_of(&running);
    if let Err(e) = ros_domain::check_shared_robots(
        &name,
        &args.config.display().to_string(),
        &links,
        cfg.share_ros_domain,
        &others,
    ) {
        eprintln!("predator: warning: a launch now would be refused: {e}");
    }
    Ok(())
}
