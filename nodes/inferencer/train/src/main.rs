//! `predator-train`: trains the inferencer's CNN on a predator dataset (burn, CPU).

use clap::Parser;
use predator_dataset::{Dataset, Split};
use predator_inferencer::{Arch, ConvSpec, FcSpec};
use predator_train::{load_split, StderrBar, TrainParams, Trainer};
use std::path::PathBuf;
use std::process::ExitCode;

/// Train PRED18's CNN (or another conv-ReLU-pool-FC net) on a dataset made by
/// `predator dataset build`, on the CPU with burn's ndarray backend.
///
/// Optimiser: Adam (β 0.9/0.999, ε 1e-8) on the softmax cross-entropy. Learning rate: cosine
/// decay per step from --lr to --lr × --final-lr-fraction over all epochs. Class balancing:
/// each input's loss is weighted by n / (K · n_class) (K classes present), so the frequent N
/// class counts as much as any other (--no-balance turns it off). Initial weights: He-uniform
/// from --seed; each epoch's order is a shuffle seeded by --seed and the epoch, so the same
/// seed and dataset give the same weights, resumed or not.
///
/// After every epoch: the test split's accuracy, and a checkpoint beside OUT
/// (OUT.ckpt-E.safetensors, a weights file the inferencer loads, with OUT.ckpt-E.adam.bin
/// holding Adam's state and OUT.ckpt-E.json the run's parameters and history). At the end:
/// OUT, and one JSON summary line on stdout. The progress bar goes to stderr.
#[derive(Debug, Parser)]
#[command(name = "predator-train", version)]
struct Cli {
    /// The dataset folder (dataset.json, train.bin, test.bin).
    dataset: PathBuf,
    /// The trained weights (safetensors, the architecture in its metadata).
    #[arg(long)]
    out: PathBuf,
    /// Epochs in all (with --resume: the total, counting those done; default the
    /// checkpoint's).
    #[arg(long)]
    epochs: Option<usize>,
    /// Seed of the initial weights and of the epochs' order (ignored with --resume, which
    /// keeps the checkpoint's).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Continue from a checkpoint: its OUT.ckpt-E.safetensors (its parameters hold).
    #[arg(long, value_name = "CKPT")]
    resume: Option<PathBuf>,
    /// Inputs per optimiser step.
    #[arg(long, default_value_t = TrainParams::default().batch)]
    batch: usize,
    /// Peak learning rate.
    #[arg(long, default_value_t = TrainParams::default().lr)]
    lr: f64,
    /// Learning rate at the last step as a fraction of --lr.
    #[arg(long, default_value_t = TrainParams::default().final_lr_fraction)]
    final_lr_fraction: f64,
    /// Do not weight the loss by inverse class frequency.
    #[arg(long)]
    no_balance: bool,
    /// Soft side targets with this margin (0..=0.5): a target's mass is shared between its
    /// side and the neighbouring one so that eq. 1-5 reads its labelled bearing, its class
    /// keeping at least 0.5 + MARGIN. Without it: one-hot targets.
    #[arg(long, value_name = "MARGIN")]
    soft_sides: Option<f64>,
    /// CPU threads for burn's kernels (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Channels of each conv layer (5x5, padding 2), e.g. 10,20 for PRED18.
    #[arg(long, value_delimiter = ',', default_values_t = [10, 20])]
    conv: Vec<usize>,
    /// Width of each hidden FC layer, e.g. 100 for PRED18 (the last layer has 10 outputs).
    #[arg(long, value_delimiter = ',', default_values_t = [100])]
    hidden: Vec<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("predator-train: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: &Cli) -> Result<(), Box<dyn std::error::Error>> {
    if let Some(threads) = cli.threads {
        // Read once by rayon's global pool and by matrixmultiply, both started later; this
        // process has no other thread yet.
        std::env::set_var("RAYON_NUM_THREADS", threads.to_string());
        std::env::set_var("MATMUL_NUM_THREADS", threads.to_string());
    }
    let dataset = Dataset::open(&cli.dataset)?;
    let train = load_split(&dataset, Split::Train)?;
    let test = load_split(&dataset, Split::Test)?;
    eprintln!(
        "predator-train: {} train and {} test inputs of {}x{} from {}",
        train.len(),
        test.len(),
        train.side,
        train.side,
        cli.dataset.display()
    );
    let mut trainer = match &cli.resume {
        Some(ckpt) => Trainer::resume(ckpt, cli.epochs)?,
        None => {
            let arch = Arch {
                input_side: train.side,
                conv: cli
                    .conv
                    .iter()
                    .map(|&out_channels| ConvSpec {
                        out_channels,
                        kernel: 5,
                        padding: 2,
                    })
                    .collect(),
                fc: cli
                    .hidden
                    .iter()
                    .map(|&out_features| FcSpec { out_features })
                    .chain([FcSpec { out_features: 10 }])
                    .collect(),
            };
            let params = TrainParams {
                epochs: cli.epochs.unwrap_or(TrainParams::default().epochs),
                batch: cli.batch,
                lr: cli.lr,
                final_lr_fraction: cli.final_lr_fraction,
                seed: cli.seed,
                balance: !cli.no_balance,
                soft_sides: cli.soft_sides,
            };
            Trainer::new(&arch, params)?
        }
    };
    let test = (!test.is_empty()).then_some(&test);
    let summary = if cli.quiet {
        trainer.run(&train, test, Some(&cli.out), &mut predator_train::Silent)?
    } else {
        trainer.run(&train, test, Some(&cli.out), &mut StderrBar::new())?
    };
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}
