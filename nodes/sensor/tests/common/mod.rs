//! Finding the Python peer (dv-processing) that the interop tests check the readers against.

use std::path::{Path, PathBuf};
use std::process::Command;

/// How to get the peer.
pub const INSTALL: &str = "python3 -m venv .venv && .venv/bin/pip install dv-processing numpy";

/// The workspace root (two levels above this crate).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The helper script `name` in `tests/py/`.
pub fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/py")
        .join(name)
}

/// The Python with dv-processing: `$PREDATOR_PEER_PYTHON`, else `<workspace>/.venv/bin/python`.
///
/// `None` when it is missing or cannot import `dv_processing` and `numpy`; then the test is
/// skipped with a note on stderr, unless `PREDATOR_REQUIRE_PEERS=1`, which makes it fail with
/// the install instructions.
pub fn peer_python() -> Option<PathBuf> {
    let python = std::env::var_os("PREDATOR_PEER_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join(".venv/bin/python"));
    let works = Command::new(&python)
        .args(["-c", "import dv_processing, numpy"])
        .output()
        .is_ok_and(|output| output.status.success());
    if works {
        return Some(python);
    }
    if std::env::var("PREDATOR_REQUIRE_PEERS").as_deref() == Ok("1") {
        panic!(
            "PREDATOR_REQUIRE_PEERS=1 but {} cannot import dv_processing and numpy; install them \
             in the workspace with `{INSTALL}` or set PREDATOR_PEER_PYTHON",
            python.display()
        );
    }
    eprintln!("skipped: dv-processing not installed (set PREDATOR_REQUIRE_PEERS=1 to require it)");
    None
}

/// A fresh empty folder for one test's files, removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// `<temp>/predator-<name>-<pid>`, emptied.
    pub fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("predator-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the temporary folder");
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `python script args...`, panicking with its output when it fails.
pub fn run_script(python: &Path, script: &Path, args: &[&str]) {
    let output = Command::new(python)
        .arg(script)
        .args(args)
        .output()
        .expect("run the peer script");
    assert!(
        output.status.success(),
        "{} failed: {}\n{}",
        script.display(),
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}
