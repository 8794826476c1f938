//! Finding the Python peer (dv-processing) that the interop tests check the readers against.

use std::path::{Path, PathBuf};
use std::process::Command;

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

/// The Python with dv-processing and numpy (see `tests/peers.rs` at the workspace root).
pub fn peer_python() -> Option<PathBuf> {
    peers::peer_python(
        &workspace(),
        "import dv_processing, numpy",
        "dv-processing numpy",
    )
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

/// Frame times (start of frame, start of exposure, end of exposure, end of frame), size and
/// pixels in jAER's conventions, as a test expects to read them.
pub type FrameData = ([i64; 4], u16, u16, Vec<u16>);

/// An integer of the scripts' JSON.
pub fn int(v: &serde_json::Value) -> i64 {
    v.as_i64().expect("an integer")
}

/// The scripts' events (DV's conventions: `[t, x, y, on]`, origin top-left) as predator reads
/// them (jAER's: origin lower-left) on a sensor `height` rows high.
pub fn dv_events(json: &serde_json::Value, height: u16) -> Vec<predator_messages::DvsEvent> {
    json.as_array()
        .expect("an array of events")
        .iter()
        .map(|e| {
            let (t, x, y, on) = (int(&e[0]), int(&e[1]), int(&e[2]), int(&e[3]));
            predator_messages::DvsEvent::new(t, x as u16, height - 1 - y as u16, on != 0)
        })
        .collect()
}

/// The scripts' 8-bit frames (rows from the top) as predator reads them: rows from the bottom,
/// values << 2, times from the timestamp and exposure.
pub fn dv_frames(json: &serde_json::Value) -> Vec<FrameData> {
    json.as_array()
        .expect("an array of frames")
        .iter()
        .map(|f| {
            let (w, h) = (int(&f["width"]) as usize, int(&f["height"]) as usize);
            let dv: Vec<u16> = f["pixels"]
                .as_array()
                .expect("pixels")
                .iter()
                .map(|p| int(p) as u16)
                .collect();
            let mut jaer = vec![0; w * h];
            for row in 0..h {
                for x in 0..w {
                    jaer[row * w + x] = dv[(h - 1 - row) * w + x] << 2;
                }
            }
            let start = int(&f["timestamp"]);
            let end = start + int(&f["exposure"]);
            ([start, start, end, end], w as u16, h as u16, jaer)
        })
        .collect()
}

/// What a test compares of a frame predator read: times, size and the `width * height` pixels.
pub fn frame_data(f: &predator_messages::ApsFrame) -> FrameData {
    let times = [
        f.frame_start_t_us,
        f.exposure_start_t_us,
        f.exposure_end_t_us,
        f.frame_end_t_us,
    ];
    let n = usize::from(f.width) * usize::from(f.height);
    (times, f.width, f.height, f.pixels[..n].to_vec())
}

/// Asserts that `got` is `want`, naming the first event that differs.
pub fn check_events(
    name: &str,
    got: &[predator_messages::DvsEvent],
    want: &[predator_messages::DvsEvent],
) {
    assert_eq!(got.len(), want.len(), "{name}: event count");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g, w, "{name}: event {i}");
    }
}

/// Asserts that `got` is `want`, naming the first frame that differs (without printing pixels).
pub fn check_frames(name: &str, got: &[FrameData], want: &[FrameData]) {
    assert_eq!(got.len(), want.len(), "{name}: frame count");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(
            (g.0, g.1, g.2),
            (w.0, w.1, w.2),
            "{name}: frame {i} times and size"
        );
        assert!(g.3 == w.3, "{name}: frame {i} pixels differ");
    }
}
