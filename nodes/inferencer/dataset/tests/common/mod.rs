//! Shared helpers: temporary folders, samples, and small labelled recordings written here.

use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use predator_dataset::Sample;
use predator_messages::{ApsFrame, DvsEvent};
use predator_sensor::aedat2::Aedat2Writer;
use predator_sensor::labels::{write_labels, Label, Target};
use predator_sensor::{SyntheticParams, SyntheticSource};

/// A folder of its own for one test, removed when dropped.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!(
            "predator-dataset-test-{}-{n}-{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// SplitMix64, for deterministic test data (the inferencer's own).
pub use predator_inferencer::SplitMix64 as Rng;

/// A sample of `side` with seeded values; a target unless `class` is 9.
pub fn sample(class: u8, origin: u8, side: u16, seed: u64) -> Sample {
    let mut rng = Rng::new(seed);
    let n = usize::from(side) * usize::from(side);
    let target = class != 9;
    Sample {
        class,
        origin,
        augmented: 0,
        recording: 0,
        t_us: seed as i64 * 1000 - 5000,
        target_x_px: if target { 10.0 + seed as f32 } else { f32::NAN },
        target_width_px: if target { 25.0 } else { f32::NAN },
        values: (0..n).map(|_| rng.unit()).collect(),
    }
}

/// Equality with NaN targets equal to each other.
pub fn same(a: &Sample, b: &Sample) -> bool {
    let f = |x: f32, y: f32| x.to_bits() == y.to_bits();
    a.class == b.class
        && a.origin == b.origin
        && a.augmented == b.augmented
        && a.recording == b.recording
        && a.t_us == b.t_us
        && f(a.target_x_px, b.target_x_px)
        && f(a.target_width_px, b.target_width_px)
        && a.values.len() == b.values.len()
        && a.values.iter().zip(&b.values).all(|(x, y)| f(*x, *y))
}

/// What [`write_recording`] wrote.
pub struct Written {
    pub path: PathBuf,
    pub labels_path: PathBuf,
    pub events: Vec<DvsEvent>,
    pub frames: Vec<Box<ApsFrame>>,
    pub labels: Vec<Label>,
}

/// How the recording's labels go.
pub struct Script {
    pub seed: u64,
    pub seconds: f64,
    pub aps_hz: f64,
    /// Labelled "no target" in this span of seconds.
    pub no_target: (f64, f64),
    /// No labels at all in this span of seconds.
    pub unlabelled: (f64, f64),
    /// Box widths cycling in thirds of the duration.
    pub widths: [i32; 3],
}

impl Default for Script {
    fn default() -> Self {
        Self {
            seed: 3,
            seconds: 1.0,
            aps_hz: 20.0,
            no_target: (0.5, 0.6),
            unlabelled: (0.7, 0.8),
            widths: [20, 30, 40],
        }
    }
}

/// The synthetic scene as a DAVIS240 AEDAT 2.0 recording `dir/name.aedat` with APS frames (a
/// dark box on a gradient) and a TargetLabeler file beside it, a label every 10 ms.
pub fn write_recording(dir: &Path, name: &str, script: &Script) -> Written {
    let mut source = SyntheticSource::new(SyntheticParams {
        seed: script.seed,
        duration_s: script.seconds,
        ..SyntheticParams::default()
    })
    .unwrap();
    let path = dir.join(format!("{name}.aedat"));
    let file = std::fs::File::create(&path).unwrap();
    let mut writer = Aedat2Writer::new(BufWriter::new(file)).unwrap();
    let mut batch = Vec::new();
    let (mut events, mut frames, mut labels) = (Vec::new(), Vec::new(), Vec::new());
    let period = (1e6 / script.aps_hz).round() as i64;
    let mut next_frame = period;
    let mut next_label = 0i64;
    let in_span = |t: i64, (a, b): (f64, f64)| t as f64 >= a * 1e6 && (t as f64) < b * 1e6;
    while let Some(info) = source.next_batch(&mut batch) {
        writer.write_events(&batch).unwrap();
        events.extend_from_slice(&batch);
        while next_frame <= info.last_t_us {
            let f = aps_frame(&source, next_frame);
            writer.write_frame(&f).unwrap();
            frames.push(f);
            next_frame += period;
        }
        while next_label <= info.last_t_us {
            if !in_span(next_label, script.unlabelled) {
                let b = source.target_at(next_label);
                let third = ((next_label as f64 / (script.seconds * 1e6)) * 3.0) as usize;
                let target = (!in_span(next_label, script.no_target)).then(|| Target {
                    x: b.x.round() as i32,
                    y: b.y.round() as i32,
                    type_id: 0,
                    width: script.widths[third.min(2)],
                    height: 20,
                });
                labels.push(Label {
                    frame: labels.len() as i64,
                    t_us: next_label,
                    target,
                });
            }
            next_label += 10_000;
        }
    }
    writer.finish().unwrap();
    let labels_path = dir.join(format!("{name}-targets.txt"));
    write_labels(std::fs::File::create(&labels_path).unwrap(), &labels).unwrap();
    Written {
        path,
        labels_path,
        events,
        frames,
        labels,
    }
}

fn aps_frame(source: &SyntheticSource, t_us: i64) -> Box<ApsFrame> {
    let (w, h) = (source.width(), source.height());
    let b = source.target_at(t_us);
    let mut f = Box::<ApsFrame>::default();
    f.width = w;
    f.height = h;
    f.frame_start_t_us = t_us - 8_000;
    f.exposure_start_t_us = t_us - 7_000;
    f.exposure_end_t_us = t_us - 2_000;
    f.frame_end_t_us = t_us;
    for y in 0..h {
        for x in 0..w {
            let inside = (f32::from(x) - b.x).abs() <= b.width / 2.0
                && (f32::from(y) - b.y).abs() <= b.height / 2.0;
            f.pixels[usize::from(y) * usize::from(w) + usize::from(x)] =
                if inside { 150 } else { 600 + y };
        }
    }
    f
}

/// Writes `events` and `frames` (DAVIS240, times below 2^31 µs) as an AEDAT 3.1 file, as cAER
/// lays it out: a polarity packet per 1000 events, each frame in its own packet once the events
/// before its end are written.
pub fn write_aedat31(path: &Path, events: &[DvsEvent], frames: &[Box<ApsFrame>]) {
    use std::io::Write;
    let mut out = BufWriter::new(std::fs::File::create(path).unwrap());
    out.write_all(b"#!AER-DAT3.1\r\n#Format: RAW\r\n#Source 1: DAVIS240C\r\n#!END-HEADER\r\n")
        .unwrap();
    let packet_header = |out: &mut BufWriter<std::fs::File>, kind: i16, size: i32, n: i32| {
        for v in [kind, 1] {
            out.write_all(&v.to_le_bytes()).unwrap();
        }
        for v in [size, 4, 0, n, n, n] {
            out.write_all(&v.to_le_bytes()).unwrap();
        }
    };
    let mut frames = frames.iter().peekable();
    for chunk in events.chunks(1000) {
        packet_header(&mut out, 1, 8, chunk.len() as i32);
        for e in chunk {
            let y = 179 - u32::from(e.y);
            let data = 1 | (u32::from(e.is_on()) << 1) | (y << 2) | (u32::from(e.x) << 17);
            out.write_all(&data.to_le_bytes()).unwrap();
            out.write_all(&(e.t_us as i32).to_le_bytes()).unwrap();
        }
        let last = chunk[chunk.len() - 1].t_us;
        while let Some(f) = frames.next_if(|f| f.frame_end_t_us <= last) {
            let (w, h) = (usize::from(f.width), usize::from(f.height));
            packet_header(&mut out, 2, (36 + 2 * w * h) as i32, 1);
            out.write_all(&3u32.to_le_bytes()).unwrap(); // valid, 1 channel
            for t in [
                f.frame_start_t_us,
                f.frame_end_t_us,
                f.exposure_start_t_us,
                f.exposure_end_t_us,
            ] {
                out.write_all(&(t as i32).to_le_bytes()).unwrap();
            }
            for v in [w as i32, h as i32, 0, 0] {
                out.write_all(&v.to_le_bytes()).unwrap();
            }
            for row in (0..h).rev() {
                for x in 0..w {
                    out.write_all(&(f.pixels[row * w + x] << 6).to_le_bytes())
                        .unwrap();
                }
            }
        }
    }
    out.flush().unwrap();
}
