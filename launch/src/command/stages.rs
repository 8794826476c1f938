//! `predator stages`: the built-in stages.

/// Runs `predator stages`.
pub fn run() -> anyhow::Result<()> {
    for s in crate::stages::STAGES {
        println!("{:<14} {}", s.name, s.about);
    }
    Ok(())
}
