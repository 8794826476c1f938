//! What `predator sim render` writes beside its `events.aedat`: `intensity.npy` (float32,
//! `T x 180 x 240`, linear intensity, row 0 at the bottom as jAER), `t_us.npy` (int64, the `T`
//! render times) and `params.json` (every model parameter in use, [`crate::ModelParams`]).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::npy::{self, NpyError, NpyStream};
use crate::params::{HEIGHT, WIDTH};
use crate::sim::DavisSim;

/// Why writing the render files failed; each variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderWriteError {
    /// A file could not be created or written.
    #[error("cannot write {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// An `.npy` could not be written.
    #[error("cannot write {path}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: NpyError,
    },
    /// The model parameters did not serialise.
    #[error("cannot serialise the model parameters for {path}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: serde_json::Error,
    },
    /// [`RenderWriter::push`] before the camera rendered anything.
    #[error("no render to write yet")]
    NoRender,
}

/// Streams each render's intensity into `intensity.npy` and keeps its time for `t_us.npy`.
#[derive(Debug)]
pub struct RenderWriter {
    dir: PathBuf,
    intensity: NpyStream<BufWriter<File>>,
    t_us: Vec<i64>,
}

impl RenderWriter {
    /// Creates `dir/intensity.npy` and writes `dir/params.json` from `sim` (the directory must
    /// exist).
    pub fn create(dir: &Path, sim: &DavisSim) -> Result<Self, RenderWriteError> {
        let params_path = dir.join("params.json");
        let json = sim
            .model_params_json()
            .map_err(|source| RenderWriteError::Json {
                path: params_path.clone(),
                source,
            })?;
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| RenderWriteError::Io { path, source }
        };
        std::fs::write(&params_path, json + "\n").map_err(io(&params_path))?;
        let path = dir.join("intensity.npy");
        let file = File::create(&path).map_err(io(&path))?;
        let intensity = NpyStream::new(BufWriter::new(file), &[HEIGHT, WIDTH])
            .map_err(|source| RenderWriteError::Npy { path, source })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            intensity,
            t_us: Vec::new(),
        })
    }

    /// Appends `sim`'s last render (call once after each [`DavisSim::step`]).
    pub fn push(&mut self, sim: &mut DavisSim) -> Result<(), RenderWriteError> {
        let t = sim.last_render_us().ok_or(RenderWriteError::NoRender)?;
        self.intensity
            .push(sim.last_intensity())
            .map_err(|source| RenderWriteError::Npy {
                path: self.dir.join("intensity.npy"),
                source,
            })?;
        self.t_us.push(t);
        Ok(())
    }

    /// Renders written so far.
    pub fn frames(&self) -> usize {
        self.t_us.len()
    }

    /// Completes `intensity.npy` and writes `t_us.npy`.
    pub fn finish(self) -> Result<(), RenderWriteError> {
        let path = self.dir.join("intensity.npy");
        let mut w = self
            .intensity
            .finish()
            .map_err(|source| RenderWriteError::Npy { path, source })?;
        w.flush().map_err(|source| RenderWriteError::Io {
            path: self.dir.join("intensity.npy"),
            source,
        })?;
        let path = self.dir.join("t_us.npy");
        let file = File::create(&path).map_err(|source| RenderWriteError::Io {
            path: path.clone(),
            source,
        })?;
        let mut out = BufWriter::new(file);
        npy::write_i64(&mut out, &[self.t_us.len()], &self.t_us)
            .and_then(|()| out.flush().map_err(NpyError::from))
            .map_err(|source| RenderWriteError::Npy { path, source })
    }
}
