//! Dataset build throughput: a synthetic DAVIS240 recording (300k events/s, APS at 20 Hz,
//! labels every 10 ms) built with the default options. Prints one table row per length.
//!
//! `cargo bench -p predator-dataset --bench build`

use std::io::BufWriter;
use std::path::Path;
use std::time::Instant;

use predator_dataset::{build_dataset, BuildOptions};
use predator_messages::ApsFrame;
use predator_sensor::aedat2::Aedat2Writer;
use predator_sensor::labels::{write_labels, Label, Target};
use predator_sensor::{SyntheticParams, SyntheticSource};

fn write(path: &Path, seconds: f64) -> Result<(), Box<dyn std::error::Error>> {
    let mut source = SyntheticSource::new(SyntheticParams {
        duration_s: seconds,
        ..SyntheticParams::default()
    })?;
    let mut w = Aedat2Writer::new(BufWriter::new(std::fs::File::create(path)?))?;
    let (mut batch, mut labels) = (Vec::new(), Vec::new());
    let (mut next_frame, mut next_label) = (50_000i64, 0i64);
    while let Some(info) = source.next_batch(&mut batch) {
        w.write_events(&batch)?;
        while next_frame <= info.last_t_us {
            let mut f = Box::<ApsFrame>::default();
            (f.width, f.height) = (240, 180);
            f.exposure_start_t_us = next_frame - 7_000;
            f.exposure_end_t_us = next_frame - 2_000;
            f.frame_start_t_us = next_frame - 8_000;
            f.frame_end_t_us = next_frame;
            for (i, p) in f.pixels[..240 * 180].iter_mut().enumerate() {
                *p = (i % 1000) as u16;
            }
            w.write_frame(&f)?;
            next_frame += 50_000;
        }
        while next_label <= info.last_t_us {
            let b = source.target_at(next_label);
            labels.push(Label {
                frame: labels.len() as i64,
                t_us: next_label,
                target: Some(Target {
                    x: b.x.round() as i32,
                    y: b.y.round() as i32,
                    type_id: 0,
                    width: 20 + (labels.len() % 30) as i32,
                    height: 20,
                }),
            });
            next_label += 10_000;
        }
    }
    w.finish()?;
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    let labels_path = path.with_file_name(format!("{}-targets.txt", stem.unwrap_or_default()));
    write_labels(std::fs::File::create(labels_path)?, &labels)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::temp_dir().join(format!("predator-dataset-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    println!("| recording s | MB | inputs | train | test | build s | MB/s | inputs/s |");
    println!("|---|---|---|---|---|---|---|---|");
    for seconds in [2.0, 10.0] {
        let rec = dir.join(format!("synth-{seconds}.aedat"));
        write(&rec, seconds)?;
        let mb = std::fs::metadata(&rec)?.len() as f64 / 1e6;
        let start = Instant::now();
        let meta = build_dataset(
            &[rec],
            &dir.join("ds"),
            &BuildOptions::default(),
            &mut |_| {},
        )?;
        let s = start.elapsed().as_secs_f64();
        let inputs = meta.recordings[0].inputs;
        println!(
            "| {seconds} | {mb:.1} | {inputs} | {} | {} | {s:.2} | {:.1} | {:.0} |",
            meta.train.total,
            meta.test.total,
            mb / s,
            inputs as f64 / s
        );
    }
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}
