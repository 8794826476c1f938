//! `predator codegen`: write the code and docs generated from `messages/`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use crate::codegen;

/// What to generate.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Target {
    /// The Python kit's `predator/_generated.py` (payloads, topics, settings, constants) and
    /// the layout table `docs/payload-layouts.md`.
    Python,
}

/// The flags of `predator codegen`.
#[derive(Debug, clap::Args)]
pub struct CodegenArgs {
    /// What to generate.
    pub target: Target,
    /// Write nothing; fail when a committed file differs from what would be written.
    #[arg(long)]
    pub check: bool,
    /// The repository root the files are written under.
    #[arg(long, default_value = ".")]
    pub root: PathBuf,
}

/// Runs `predator codegen`.
pub fn run(args: &CodegenArgs) -> anyhow::Result<()> {
    let Target::Python = args.target;
    let files = [
        (codegen::PYTHON_PATH, codegen::python()),
        (codegen::DOCS_PATH, codegen::docs()),
    ];
    let mut stale = Vec::new();
    for (path, text) in files {
        let full = args.root.join(path);
        if args.check {
            if std::fs::read_to_string(&full).ok().as_deref() != Some(text.as_str()) {
                stale.push(full.display().to_string());
            }
        } else {
            write(&full, &text)?;
            println!("wrote {}", full.display());
        }
    }
    if !stale.is_empty() {
        bail!(
            "stale (run `predator codegen python`): {}",
            stale.join(", ")
        );
    }
    if args.check {
        println!("generated files are up to date");
    }
    Ok(())
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}
