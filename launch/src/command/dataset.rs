//! `predator dataset build`: CNN inputs made by the accumulator's own code from labelled
//! recordings, split by time and augmented, in predator's dataset format.

use std::path::PathBuf;

use predator_dataset::{build_dataset, BuildOptions};

use crate::progress::ProgressBar;

/// `predator dataset ...`.
#[derive(Debug, clap::Subcommand)]
pub enum DatasetCommand {
    /// Build a dataset from recordings (AEDAT 2.0, 3.1 or 4.0), each with its TargetLabeler
    /// file beside it (`<stem>-targets.txt`): DVS histograms and APS frames as the live
    /// accumulator makes them, labelled L/C/R by the third of the width that holds the target
    /// and S/M/XL by thresholds at the mean -+ one standard deviation of the labelled widths (N
    /// without a target; or by fixed widths, or by the true distances `predator sim record`
    /// writes beside its labels, see `--options`); each recording's first 80% of time is the
    /// train split, the rest the test split; the train split is augmented (mirror with L and R
    /// swapped, exposure shifts of the APS inputs).
    Build {
        /// The recordings.
        #[arg(required = true, value_parser = super::input_file)]
        recordings: Vec<PathBuf>,
        /// The dataset folder to write (dataset.json, train.bin, test.bin).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Accumulator parameters and options as a TOML file (keys: `train_fraction`,
        /// `mirror`, `exposure_shifts`, `size_thresholds_px` or `size_distances_m`, and an
        /// `[accumulator]` table; config/dataset.toml documents each, as the shipped weights'
        /// dataset used them); default: the defaults.
        #[arg(long, value_name = "FILE", value_parser = super::input_file)]
        options: Option<PathBuf>,
        /// No augmentation.
        #[arg(long)]
        no_augment: bool,
    },
}

impl DatasetCommand {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let Self::Build {
            recordings,
            out,
            options,
            no_augment,
        } = self;
        let mut opts: BuildOptions = match &options {
            Some(path) => read_options(path)?,
            None => BuildOptions::default(),
        };
        if no_augment {
            opts.mirror = false;
            opts.exposure_shifts.clear();
        }
        let mut bar = ProgressBar::new("dataset");
        let meta = build_dataset(&recordings, &out, &opts, &mut |p| {
            let note = format!(
                "recording {}/{}, {} inputs",
                p.recording + 1,
                p.recordings,
                p.inputs
            );
            let done = p.recording as f64 + p.bytes_read as f64 / p.bytes_total.max(1) as f64;
            bar.set(done, p.recordings as f64, &note);
        })?;
        bar.finish();
        let sizes = match meta.size_distances_m {
            Some([xl, small]) => format!("sizes by distance: XL within {xl} m, S beyond {small} m"),
            None => format!(
                "size thresholds S < {:.1} px, XL > {:.1} px",
                meta.small_below_px, meta.xl_above_px
            ),
        };
        println!(
            "{}: {} train and {} test inputs ({}x{}), {sizes}",
            out.display(),
            meta.train.total,
            meta.test.total,
            meta.side,
            meta.side,
        );
        Ok(())
    }
}

/// The build options in the TOML file at `path`.
fn read_options(path: &std::path::Path) -> anyhow::Result<BuildOptions> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let opts: BuildOptions =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    opts.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_dataset_options_parse_with_their_size_thresholds_and_live_defaults() {
        let path = std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/dataset.toml"
        ));
        let opts = read_options(path).unwrap();
        assert_eq!(opts.size_thresholds_px, Some([55.0, 152.0]));
        assert_eq!(opts.size_distances_m, None);
        let defaults = BuildOptions::default();
        assert_eq!(
            (opts.train_fraction, opts.mirror, &opts.exposure_shifts),
            (
                defaults.train_fraction,
                defaults.mirror,
                &defaults.exposure_shifts
            )
        );
        assert_eq!(opts.accumulator, defaults.accumulator);
    }
}
