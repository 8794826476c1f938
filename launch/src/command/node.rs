//! `predator node STAGE`: one built-in stage in this process, as the launcher starts it.

use anyhow::Context;

use crate::stages;

/// The flags of `predator node`.
#[derive(Debug, clap::Args)]
pub struct NodeArgs {
    /// The stage.
    pub stage: String,
}

/// Runs the stage until it stops; its parameters and node come from the launcher's environment.
pub fn run(args: &NodeArgs) -> anyhow::Result<()> {
    let stage = &args.stage;
    let node = std::env::var(predator_messages::env::NODE).unwrap_or_else(|_| stage.clone());
    predator_runtime::logging::init(&node);
    // Every line of this process names the node: the launcher's terminal shows all nodes.
    let _span = tracing::info_span!("node", name = %node).entered();
    let found = stages::find(stage).with_context(|| {
        format!(
            "unknown stage `{stage}` (built-in: {})",
            stages::names().join(", ")
        )
    })?;
    (found.run)().with_context(|| format!("node `{node}` (stage {stage})"))
}
