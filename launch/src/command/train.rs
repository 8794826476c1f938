//! `predator train`: the thin front of the `predator-train` binary, which holds burn (minutes
//! to compile) so that the default build never compiles it.

use std::process::Command;

use anyhow::{bail, Context};

/// The flags of `predator train`: everything after it goes to `predator-train` as given.
#[derive(Debug, clap::Args)]
#[command(disable_help_flag = true)]
pub struct TrainArgs {
    /// `DATASET --out W.safetensors [--epochs N] [--seed S] [--resume CKPT] ...` (see
    /// `predator train --help` once `predator-train` is built).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<String>,
}

/// Runs `predator-train` (beside this binary, else on PATH) with the arguments.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join("predator-train")))
        .filter(|p| p.is_file());
    let program = beside.map_or_else(|| "predator-train".into(), |p| p.into_os_string());
    let status = Command::new(&program)
        .args(&args.args)
        .status()
        .with_context(|| {
            "cannot run predator-train: build it once with \
             `cargo build --release -p predator-train` (it compiles burn, a few minutes)"
        })?;
    if !status.success() {
        bail!("predator-train failed ({status})");
    }
    Ok(())
}
