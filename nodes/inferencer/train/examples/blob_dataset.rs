//! Writes a synthetic predator dataset of blobs (for trying and timing `predator-train`
//! without recordings): `cargo run --release -p predator-train --example blob_dataset -- DIR N`
//! makes `N` training and `N / 5` test inputs of 36x36, a bright 6x6 blob in the left, centre
//! or right third (classes 0, 1, 2) or none (class 9, half of them), on faint noise.

use predator_dataset::{DatasetMeta, DatasetWriter, RecordingInfo, Sample, Split};
use predator_inferencer::SplitMix64;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(dir), Some(n)) = (args.next(), args.next()) else {
        eprintln!("usage: blob_dataset DIR N");
        std::process::exit(2);
    };
    let n: usize = n.parse()?;
    let side = 36usize;
    let mut rng = SplitMix64::new(1);
    let mut writer = DatasetWriter::create(&dir, side as u16)?;
    let test = n / 5;
    for i in 0..n + test {
        let pick = rng.next_u64() % 6;
        let class = if pick < 3 { pick as u8 } else { 9 };
        let mut values: Vec<f32> = (0..side * side).map(|_| 0.1 * rng.unit()).collect();
        if class < 3 {
            let x0 = usize::from(class) * 12 + 3 + (rng.next_u64() % 4) as usize;
            let y0 = (rng.next_u64() % 30) as usize;
            for y in y0..y0 + 6 {
                for x in x0..x0 + 6 {
                    values[y * side + x] = 0.8 + 0.2 * rng.unit();
                }
            }
        }
        let sample = Sample {
            class,
            origin: (i % 2) as u8,
            augmented: 0,
            recording: 0,
            t_us: i as i64,
            target_x_px: f32::NAN,
            target_width_px: f32::NAN,
            values,
        };
        writer.push(if i < n { Split::Train } else { Split::Test }, &sample)?;
    }
    let mut meta = DatasetMeta::new(side as u16, 240, 180);
    meta.recordings.push(RecordingInfo {
        path: "synthetic blobs".to_owned(),
        inputs: (n + test) as u64,
        train: n as u64,
        test: test as u64,
    });
    writer.finish(meta)?;
    Ok(())
}
