//! `predator frames`: the accumulator run offline over a recording, with the same code and the
//! same default parameters as the live stage, writing the CNN inputs as pictures or JSON lines.

use std::io::{IsTerminal, Write};
use std::time::Instant;

use anyhow::{bail, Context};
use predator_accumulator::{Accumulator, AccumulatorParams};
use predator_messages::{CnnInput, CNN_OUTPUT_NAMES, INPUT_ORIGIN_APS};
use predator_sensor::labels::{parse_labels, Labels};
use predator_sensor::recording::Recording;
use predator_sensor::Packet;
use serde_json::json;
use std::path::PathBuf;

use crate::config::{self, NodeKind};
use crate::images::{self, Grid};
use predator_oracle::truth::{self, SizeThresholds};

/// Inputs shown in grid.png.
const GRID_TILES: usize = 100;

/// The flags of `predator frames`.
#[derive(Debug, clap::Args)]
pub struct FramesArgs {
    /// The recording (AEDAT 2.0 as jAER writes it, 3.1 or 4.0).
    pub recording: PathBuf,
    /// Folder for the PNG images.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// One JSON object per CNN input per line on stdout.
    #[arg(long)]
    pub json: bool,
    /// Take the accumulator parameters from this launch config.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The accumulator node of that config.
    #[arg(long, default_value = "accumulator")]
    pub node: String,
    /// The TargetLabeler file (default: `<recording>-targets.txt` beside it, if present).
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// Stop after N inputs.
    #[arg(long, value_name = "N")]
    pub max: Option<u64>,
    /// With --json: run this CNN (safetensors) on each input and add its 10 `probabilities`, so
    /// any tool can compare our forward pass with another. `--weights` without a file (last, or
    /// before another flag) runs the shipped weights, models/pred18.safetensors of this checkout.
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = SHIPPED_WEIGHTS)]
    pub weights: Option<PathBuf>,
}

/// The weights `config/sim.toml` runs, where this binary was built from.
pub const SHIPPED_WEIGHTS: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/../models/pred18.safetensors");

fn params(opts: &FramesArgs) -> anyhow::Result<AccumulatorParams> {
    let Some(path) = &opts.config else {
        return Ok(AccumulatorParams::default());
    };
    let cfg = config::load(path)?;
    let node = cfg
        .node(&opts.node)
        .with_context(|| format!("no node `{}` in {}", opts.node, path.display()))?;
    if node.kind != NodeKind::Builtin("accumulator") {
        bail!(
            "node `{}` of {} is not an accumulator stage",
            opts.node,
            path.display()
        );
    }
    Ok(serde_json::from_str(&node.params_json)?)
}

struct Truth {
    labels: Labels,
    sizes: Option<SizeThresholds>,
    width: u16,
}

impl Truth {
    fn class_at(&self, t_us: i64) -> Option<usize> {
        let label = self.labels.at(t_us)?;
        let target = label
            .target
            .as_ref()
            .map(|t| (f64::from(t.x), f64::from(t.width)));
        match (target, self.sizes) {
            // No target is N, whether or not the recording has sizes to class targets by.
            (None, _) => Some(predator_messages::CNN_OUTPUT_NONE),
            (Some(t), Some(sizes)) => Some(truth::class_of(Some(t), self.width, sizes)),
            (Some(_), None) => None,
        }
    }
}

/// Runs `predator frames`.
pub fn run(opts: &FramesArgs) -> anyhow::Result<()> {
    // The reader's warnings (a file cut short) go to stderr.
    predator_runtime::logging::init("frames");
    let params = params(opts)?;
    let size = std::fs::metadata(&opts.recording)
        .map(|m| m.len())
        .unwrap_or(0);
    let mut reader = Recording::open(&opts.recording)?;
    let (width, height) = reader.size();
    let mut acc = Accumulator::new(&params, width, height)?;

    let label_file = opts
        .labels
        .clone()
        .or_else(|| predator_sensor::labels::beside(&opts.recording));
    let truth = match &label_file {
        Some(path) => {
            let f = std::fs::File::open(path)
                .with_context(|| format!("cannot open {}", path.display()))?;
            let labels = parse_labels(f).with_context(|| format!("{}", path.display()))?;
            let sizes = SizeThresholds::from_widths(
                labels
                    .labels()
                    .iter()
                    .filter_map(|l| l.target.as_ref().map(|t| f64::from(t.width))),
            );
            Some(Truth {
                labels,
                sizes,
                width,
            })
        }
        None => None,
    };

    if let Some(dir) = &opts.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let side = usize::from(params.side);
    let mut grid = Grid::new(side, 3, 10);
    let mut out = std::io::stdout().lock();
    let progress = !opts.json && std::io::stderr().is_terminal();
    let mut last_progress = Instant::now();
    let count = std::cell::Cell::new(0u64);
    let (mut dvs, mut aps) = (0u64, 0u64);
    let mut input = Box::<CnnInput>::default();
    let mut packet = Packet::default();
    let mut network = match &opts.weights {
        Some(path) => {
            let model = predator_inferencer::Model::load(path)?;
            if model.arch().input_side != side {
                bail!(
                    "{} takes {}x{} inputs; the accumulator makes {side}x{side}",
                    path.display(),
                    model.arch().input_side,
                    model.arch().input_side
                );
            }
            Some(predator_inferencer::Inferencer::new(&model))
        }
        None => None,
    };

    let mut emit = |input: &CnnInput| -> anyhow::Result<bool> {
        if opts.max.is_some_and(|m| count.get() >= m) {
            return Ok(false); // `--max 0`: nothing at all
        }
        let values = input.image().context("an input with an invalid side")?;
        let origin = if input.origin == INPUT_ORIGIN_APS {
            "aps"
        } else {
            "dvs"
        };
        if let Some(dir) = &opts.out {
            let png = dir.join(format!("{:06}-{origin}.png", count.get()));
            images::write_input(&png, side, values)?;
        }
        if grid.len() < GRID_TILES {
            grid.push(values);
        }
        if opts.json {
            let class = truth.as_ref().and_then(|t| t.class_at(input.last_t_us));
            let rows: Vec<_> = values.chunks(side).map(|r| json!(r)).collect();
            let probabilities = match network.as_mut() {
                Some(n) => {
                    let mut p = [0.0f32; predator_messages::CNN_OUTPUTS];
                    n.infer(values, &mut p)?;
                    Some(p)
                }
                None => None,
            };
            let mut line = json!({
                "index": count.get(),
                "origin": origin,
                "first_t_us": input.first_t_us,
                "last_t_us": input.last_t_us,
                "event_count": input.event_count,
                "filtered_events": input.filtered_events,
                "class": class,
                "class_name": class.map(|c| CNN_OUTPUT_NAMES[c]),
                "values": rows,
            });
            if let Some(p) = probabilities {
                line["probabilities"] = json!(p);
            }
            if writeln!(out, "{line}").is_err() {
                return Ok(false); // stdout closed (`| head`): done
            }
        }
        count.set(count.get() + 1);
        Ok(opts.max.is_none_or(|m| count.get() < m))
    };

    'read: while reader.next_packet(&mut packet)? {
        let mut failure = None;
        let mut more = true;
        acc.push_events(&packet.events, |frame| {
            if failure.is_some() || !more {
                return;
            }
            frame.write_to(&mut input);
            dvs += 1;
            match emit(&input) {
                Ok(m) => more = m,
                Err(e) => failure = Some(e),
            }
        });
        if let Some(e) = failure {
            return Err(e);
        }
        if !more {
            break 'read;
        }
        for frame in &packet.frames {
            if !acc.aps_wanted() {
                continue;
            }
            acc.push_aps(frame, &mut input)?;
            aps += 1;
            if !emit(&input)? {
                break 'read;
            }
        }
        if progress && last_progress.elapsed().as_millis() > 200 {
            let pct = 100.0 * reader.counts().bytes_read as f64 / size.max(1) as f64;
            eprint!("\rframes: {pct:5.1}%  {} inputs", count.get());
            last_progress = Instant::now();
        }
    }
    if progress {
        eprintln!("\rframes: 100.0%  {} inputs", count.get());
    }
    if let Some(dir) = &opts.out {
        if !grid.is_empty() {
            grid.write(&dir.join("grid.png"))?;
        }
    }
    let stats = reader.counts();
    eprintln!(
        "{}: {} CNN inputs ({dvs} DVS, {aps} APS) from {} events and {} frames; {} events filtered, {} skipped{}",
        opts.recording.display(),
        count.get(),
        stats.events,
        stats.frames,
        acc.events_filtered(),
        stats.skipped,
        match &label_file {
            Some(p) => format!("; labels from {}", p.display()),
            None => String::new(),
        }
    );
    Ok(())
}
