//! `predator model ...`: look inside a weights file, export it to ONNX, import jAER's XML.

use std::path::PathBuf;

use anyhow::Context;
use predator_inferencer::{export_onnx, import_jaer_xml, Model};

/// `predator model ...`.
#[derive(Debug, clap::Subcommand)]
pub enum ModelCommand {
    /// The architecture, parameter count and multiply-adds per frame of a weights file.
    Info {
        /// The weights (safetensors).
        #[arg(value_parser = super::input_file)]
        weights: PathBuf,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the network as ONNX (opset 13; input `input` 1x1xSxS, output `probabilities`), so
    /// the same weights run in other tools.
    ExportOnnx {
        /// The weights (safetensors).
        #[arg(value_parser = super::input_file)]
        weights: PathBuf,
        /// The ONNX file to write.
        #[arg(long, value_name = "FILE.onnx")]
        out: PathBuf,
    },
    /// Convert jAER's network XML (as PRED18 shipped it) to safetensors.
    ImportJaer {
        /// jAER's network XML.
        #[arg(value_parser = super::input_file)]
        xml: PathBuf,
        /// The safetensors file to write.
        #[arg(long, value_name = "FILE.safetensors")]
        out: PathBuf,
        /// Zero padding of every conv layer (jAER's own nets have none; PRED18's pads by 2).
        #[arg(long, default_value_t = 0)]
        padding: usize,
    },
}

impl ModelCommand {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            Self::Info { weights, json } => {
                let model = Model::load(&weights)?;
                let info = model.info();
                if json {
                    let v = serde_json::json!({
                        "weights": weights.display().to_string(),
                        "architecture": info.architecture,
                        "input_side": model.arch().input_side,
                        "parameters": info.parameters,
                        "macs_per_frame": info.macs_per_frame,
                    });
                    println!("{v}");
                } else {
                    println!("{}: {info}", weights.display());
                }
                Ok(())
            }
            Self::ExportOnnx { weights, out } => {
                let model = Model::load(&weights)?;
                export_onnx(&model, &out)
                    .with_context(|| format!("cannot export {}", weights.display()))?;
                println!("{} -> {}", weights.display(), out.display());
                Ok(())
            }
            Self::ImportJaer { xml, out, padding } => {
                let model = import_jaer_xml(&xml, padding)?;
                model.save(&out)?;
                println!("{} -> {}: {}", xml.display(), out.display(), model.info());
                Ok(())
            }
        }
    }
}
