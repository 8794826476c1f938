//! Finding the Python peers (dv-processing, Cyclone DDS) for the tests of every crate, which
//! include this file by path.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The peer Python if it runs `import`: `$PREDATOR_PEER_PYTHON`, else `.venv/bin/python` in
/// `workspace`. `None` (the test is skipped, with a note on stderr) when it does not, unless
/// `PREDATOR_REQUIRE_PEERS=1`, which fails the test with how to install `packages`.
pub fn peer_python(workspace: &Path, import: &str, packages: &str) -> Option<PathBuf> {
    let python = std::env::var_os("PREDATOR_PEER_PYTHON")
        .map_or_else(|| workspace.join(".venv/bin/python"), PathBuf::from);
    let works = Command::new(&python)
        .args(["-c", import])
        .output()
        .is_ok_and(|o| o.status.success());
    if works {
        return Some(python);
    }
    assert!(
        std::env::var("PREDATOR_REQUIRE_PEERS").as_deref() != Ok("1"),
        "PREDATOR_REQUIRE_PEERS=1 but {} cannot run `{import}`: cd {} && python3 -m venv .venv && \
         .venv/bin/pip install {packages} (or set PREDATOR_PEER_PYTHON)",
        python.display(),
        workspace.display()
    );
    eprintln!(
        "skipped: `{import}` fails (pip install {packages}; set PREDATOR_REQUIRE_PEERS=1 to require it)"
    );
    None
}
