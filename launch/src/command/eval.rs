//! `predator eval`: a model's accuracy and bearing error on a dataset's test split or on
//! labelled recordings.

use std::path::PathBuf;

use anyhow::Context;
use predator_dataset::{collect_samples, evaluate, evaluate_dataset, Dataset, Sizes, Split};
use predator_inferencer::Model;
use predator_oracle::truth::SizeThresholds;

use crate::progress::ProgressBar;

/// The flags of `predator eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// The weights (safetensors).
    #[arg(value_parser = super::input_file)]
    pub weights: PathBuf,
    /// A dataset folder (its test split), or labelled recordings.
    #[arg(required = true)]
    pub data: Vec<PathBuf>,
    /// One JSON object: accuracy, accuracy_dvs, accuracy_aps, confusion (10 rows of 10),
    /// bearing_mae_deg, bearing_mae_pct_fov, bearing_correlation, inputs.
    #[arg(long)]
    pub json: bool,
    /// Write confusion.png and bearing.png (estimated against true angle) to this folder.
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// With recordings: label sizes as this dataset did (those the model was trained on: the
    /// widths `small_below_px` and `xl_above_px` of its dataset.json, or its
    /// `size_distances_m`, which need each recording's distances file), not by the mean -+ one
    /// standard deviation of the given recordings' own labelled widths (the default).
    #[arg(long, value_name = "DATASET")]
    pub sizes_from: Option<PathBuf>,
}

/// The sizes stored with the dataset at `dir`.
fn sizes_of(dir: &std::path::Path) -> anyhow::Result<Sizes> {
    let dataset = Dataset::open(dir)?;
    let meta = dataset.meta();
    Ok(match meta.size_distances_m {
        Some([xl_within_m, small_beyond_m]) => Sizes::Distances {
            xl_within_m,
            small_beyond_m,
        },
        None => Sizes::Widths(SizeThresholds {
            small_below: meta.small_below_px,
            xl_above: meta.xl_above_px,
        }),
    })
}

/// Runs `predator eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let model = Model::load(&args.weights)?;
    let is_dataset = args.data.len() == 1 && args.data[0].join("dataset.json").is_file();
    if is_dataset && args.sizes_from.is_some() {
        anyhow::bail!("--sizes-from is for recordings: a dataset's classes are already made");
    }
    let sizes = args.sizes_from.as_deref().map(sizes_of).transpose()?;
    let evaluation = if is_dataset {
        let dataset = Dataset::open(&args.data[0])?;
        evaluate_dataset(&model, &dataset, Split::Test)?
    } else {
        let mut bar = ProgressBar::new("eval");
        let collected = collect_samples(
            &args.data,
            &predator_accumulator::AccumulatorParams {
                side: model.arch().input_side as u16,
                ..Default::default()
            },
            sizes,
            &mut |p| {
                let done = p.recording as f64 + p.bytes_read as f64 / p.bytes_total.max(1) as f64;
                bar.set(done, p.recordings as f64, &format!("{} inputs", p.inputs));
            },
        )?;
        bar.finish();
        evaluate(
            &model,
            collected.samples.into_iter(),
            collected.sensor_width,
        )?
    };
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        evaluation.write_confusion_png(&dir.join("confusion.png"))?;
        evaluation.write_bearing_scatter_png(&dir.join("bearing.png"))?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&evaluation)?);
        return Ok(());
    }
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |f| format!("{:.1}%", 100.0 * f));
    println!(
        "{} inputs: accuracy {} (DVS {} of {}, APS {} of {})",
        evaluation.inputs,
        pct(evaluation.accuracy),
        pct(evaluation.accuracy_dvs),
        evaluation.inputs_dvs,
        pct(evaluation.accuracy_aps),
        evaluation.inputs_aps
    );
    println!(
        "bearing over {} inputs with a target: error {} deg = {} of the 81 degree field of view, correlation {}",
        evaluation.bearing_inputs,
        evaluation.bearing_mae_deg.map_or("-".into(), |v| format!("{v:.2}")),
        evaluation.bearing_mae_pct_fov.map_or("-".into(), |v| format!("{v:.1}%")),
        evaluation.bearing_correlation.map_or("-".into(), |v| format!("{v:.3}")),
    );
    println!("confusion (rows: true class, columns: predicted, % of the row):");
    print!("{:>6}", "");
    for name in predator_messages::CNN_OUTPUT_NAMES {
        print!("{name:>6}");
    }
    println!();
    for (name, row) in predator_messages::CNN_OUTPUT_NAMES
        .iter()
        .zip(&evaluation.confusion)
    {
        print!("{name:>6}");
        for v in row {
            print!("{:>6.0}", 100.0 * v);
        }
        println!();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use predator_dataset::{DatasetMeta, DatasetWriter};

    #[test]
    fn sizes_come_from_the_datasets_metadata_and_only_for_recordings() {
        let dir = std::env::temp_dir().join(format!("predator-eval-sizes-{}", std::process::id()));
        let writer = DatasetWriter::create(&dir, 36).unwrap();
        let mut meta = DatasetMeta::new(36, 240, 180);
        meta.small_below_px = 48.5;
        meta.xl_above_px = 115.25;
        writer.finish(meta).unwrap();
        let sizes = sizes_of(&dir).unwrap();
        let widths = SizeThresholds {
            small_below: 48.5,
            xl_above: 115.25,
        };
        assert_eq!(sizes, Sizes::Widths(widths));
        // A dataset sized by distance hands its distances on.
        let by_distance = dir.join("by-distance");
        let writer = DatasetWriter::create(&by_distance, 36).unwrap();
        let mut meta = DatasetMeta::new(36, 240, 180);
        meta.size_distances_m = Some([0.8, 2.5]);
        writer.finish(meta).unwrap();
        assert_eq!(
            sizes_of(&by_distance).unwrap(),
            Sizes::Distances {
                xl_within_m: 0.8,
                small_beyond_m: 2.5
            }
        );
        let weights = dir.join("w.safetensors");
        Model::random(&predator_inferencer::Arch::pred18(36), 1)
            .unwrap()
            .save(&weights)
            .unwrap();
        let e = run(&EvalArgs {
            weights,
            data: vec![dir.clone()],
            json: true,
            plots: None,
            sizes_from: Some(dir.clone()),
        })
        .unwrap_err();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            e.to_string().contains("--sizes-from is for recordings"),
            "{e}"
        );
    }
}
