//! Shared helpers of the integration tests: temporary folders and the peer Python.

use std::path::{Path, PathBuf};

#[path = "../../../../tests/peers.rs"]
mod peers;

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

/// The Python with onnxruntime and numpy (see `tests/peers.rs` at the workspace root).
pub fn onnxruntime_python() -> Option<PathBuf> {
    peers::peer_python(
        &workspace(),
        "import onnxruntime, numpy",
        "onnxruntime numpy",
    )
}

/// A fresh empty folder for one test's files, removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// `<temp>/predator-inferencer-<name>-<pid>`, emptied.
    pub fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("predator-inferencer-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the temporary folder");
        Self(dir)
    }

    /// A path inside the folder.
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `n` seeded random input values in `0..1`.
pub fn frame(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = predator_inferencer::SplitMix64::new(seed);
    (0..n).map(|_| rng.unit()).collect()
}
