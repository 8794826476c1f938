//! `predator recording`: look inside a recording, or make one from the synthetic scene.

use std::io::{BufWriter, IsTerminal, Write};
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use predator_messages::DvsEvent;
use predator_sensor::aedat2::Aedat2Writer;
use predator_sensor::labels::{write_labels, Label, Target};
use predator_sensor::recording::{Recording, Truncation};
use predator_sensor::timeline::{summarize, JumpSummary};
use predator_sensor::{SyntheticParams, SyntheticSource};
use serde::Serialize;
use std::path::PathBuf;

/// `predator recording ...`.
#[derive(Debug, clap::Subcommand)]
pub enum RecordingCommand {
    /// Format, camera, duration, event/frame/IMU counts, skipped items and the event rate over
    /// time of a recording (AEDAT 2.0, 3.1 or 4.0); of an MCAP trial (`predator record`), its
    /// channels with schemas and message counts, duration, attachments and metadata, and how far
    /// a file cut short reads.
    Info {
        /// The recording.
        file: PathBuf,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the synthetic scene as an AEDAT 2.0 recording, with its ground truth as a
    /// TargetLabeler file beside it (`<stem>-targets.txt`), as PRED18 ships its data.
    Synth {
        /// The recording to write (e.g. synth.aedat).
        out: PathBuf,
        /// Seconds of recording time.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Seed of the scene.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// APS frames per second of recording time (0: events only).
        #[arg(long, value_name = "HZ", default_value_t = 0.0)]
        aps_hz: f64,
    },
}

impl RecordingCommand {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            Self::Info { file, json } => print_info(&file, json),
            Self::Synth {
                out,
                seconds,
                seed,
                aps_hz,
            } => {
                if !(seconds.is_finite() && seconds > 0.0) {
                    anyhow::bail!("--seconds must be positive");
                }
                if !(aps_hz.is_finite() && (0.0..=1000.0).contains(&aps_hz)) {
                    anyhow::bail!("--aps-hz must be in 0..=1000");
                }
                synth(&out, seconds, seed, aps_hz)
            }
        }
    }
}

/// What `predator recording info` reports.
#[derive(Debug, Serialize)]
pub struct Info {
    /// The file.
    pub path: String,
    /// Its format.
    pub format: &'static str,
    /// The camera named in the header.
    pub camera: String,
    /// Sensor width in pixels.
    pub width: u16,
    /// Sensor height in pixels.
    pub height: u16,
    /// First to last DVS event, in seconds.
    pub duration_s: f64,
    /// Time of the first event, µs.
    pub first_t_us: Option<i64>,
    /// Time of the last event, µs.
    pub last_t_us: Option<i64>,
    /// DVS events.
    pub events: u64,
    /// ON events.
    pub on_events: u64,
    /// Complete APS frames.
    pub frames: u64,
    /// IMU samples.
    pub imu_samples: u64,
    /// External-input (special) events.
    pub special_events: u64,
    /// Invalid words, events, frames or packets skipped, in total, and the partial record of a
    /// file cut short.
    pub skipped: u64,
    /// Event rate per bin of `rate_bin_us` of recording time, in events per second (at most
    /// 4096 bins: they widen as the recording's time span grows).
    pub rate_hz: Vec<f64>,
    /// Width of a bin of `rate_hz`, µs: 100 ms, doubled as often as the span needed.
    pub rate_bin_us: i64,
    /// Where the recording's time jumps: forward by more than `threshold_us`, or back.
    pub time_jumps: JumpSummary,
    /// Where the file is cut short inside a record, if it is.
    pub truncated: Option<Truncation>,
}

/// Reads the whole recording at `path` (streaming; memory bounded by its largest packet, time
/// by its size, whatever time span it claims).
pub fn info(path: &Path) -> anyhow::Result<Info> {
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let mut reader = Recording::open(path)?;
    let progress = std::io::stderr().is_terminal() && size > 50_000_000;
    let mut last_progress = Instant::now();
    let summary = summarize(&mut reader, |bytes_read| {
        if progress && last_progress.elapsed().as_millis() > 200 {
            let pct = 100.0 * bytes_read as f64 / size.max(1) as f64;
            eprint!("\rreading: {pct:5.1}%");
            last_progress = Instant::now();
        }
    })?;
    if progress {
        eprintln!("\rreading: 100.0%");
    }
    let (width, height) = reader.size();
    let s = reader.counts();
    Ok(Info {
        path: path.display().to_string(),
        format: reader.format(),
        camera: reader.camera(),
        width,
        height,
        duration_s: match (summary.first_t_us, summary.last_t_us) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 / 1e6,
            _ => 0.0,
        },
        first_t_us: summary.first_t_us,
        last_t_us: summary.last_t_us,
        events: s.events,
        on_events: summary.on_events,
        frames: s.frames,
        imu_samples: s.imu_samples,
        special_events: s.special_events,
        skipped: s.skipped,
        rate_hz: summary.rate.rates_hz(),
        rate_bin_us: summary.rate.bin_us(),
        time_jumps: summary.jumps,
        truncated: summary.truncated,
    })
}

/// A duration in µs for people: `250 ms`, `3.2 s`, `41 h`.
fn human_us(us: i64) -> String {
    let a = us.unsigned_abs() as f64;
    let sign = if us < 0 { "-" } else { "" };
    if a < 1e3 {
        format!("{sign}{a} µs")
    } else if a < 1e6 {
        format!("{sign}{:.0} ms", a / 1e3)
    } else if a < 3600e6 {
        format!("{sign}{:.1} s", a / 1e6)
    } else if a < 1e6 * 3600e6 {
        format!("{sign}{:.1} h", a / 3600e6)
    } else {
        format!("{sign}{:.2e} h", a / 3600e6)
    }
}

/// A line of block characters showing `values` relative to their maximum.
pub fn sparkline(values: &[f64], width: usize) -> String {
    const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];
    if values.is_empty() {
        return String::new();
    }
    let per = values.len().div_ceil(width.max(1));
    let cells: Vec<f64> = values
        .chunks(per)
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect();
    let max = cells.iter().copied().fold(0.0, f64::max);
    cells
        .iter()
        .map(|v| {
            let k = if max > 0.0 {
                (v / max * 7.0).round() as usize
            } else {
                0
            };
            BARS[k.min(7)]
        })
        .collect()
}

/// `predator recording info FILE [--json]`.
pub fn print_info(path: &Path, json: bool) -> anyhow::Result<()> {
    // The reader's warnings (a file cut short) go to stderr.
    predator_runtime::logging::init("recording");
    let text = if is_mcap(path) {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let i = crate::trial::info::read(&path.display().to_string(), &bytes)
            .with_context(|| format!("{}: not a readable MCAP file", path.display()))?;
        if json {
            format!("{}\n", serde_json::to_string(&i)?)
        } else {
            crate::trial::info::text(&i)
        }
    } else {
        let i = info(path)?;
        if json {
            format!("{}\n", serde_json::to_string(&i)?)
        } else {
            text(&i)
        }
    };
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        // stdout closed (`| head`): done.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        result => result.context("cannot write to stdout"),
    }
}

/// Whether the file at `path` is an MCAP trial (by its magic); a file that cannot be read is
/// left to the recording reader, which says why.
fn is_mcap(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    crate::trial::info::is_mcap(&head[..n])
}

/// Events per second for people: whole numbers, or 3 decimals below 10.
fn rate(hz: f64) -> String {
    if hz >= 10.0 {
        format!("{hz:.0}")
    } else {
        format!("{hz:.3}")
    }
}

/// What `recording info` prints without `--json`.
fn text(i: &Info) -> String {
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = write_text(&mut out, i);
    out
}

fn write_text(out: &mut String, i: &Info) -> std::fmt::Result {
    use std::fmt::Write;
    let peak = i.rate_hz.iter().copied().fold(0.0, f64::max);
    writeln!(out, "{}", i.path)?;
    writeln!(out, "  format      {}", i.format)?;
    writeln!(out, "  camera      {} ({}x{})", i.camera, i.width, i.height)?;
    writeln!(out, "  duration    {:.3} s", i.duration_s)?;
    writeln!(
        out,
        "  events      {} ({} ON, {} OFF)",
        i.events,
        i.on_events,
        i.events - i.on_events
    )?;
    writeln!(out, "  APS frames  {}", i.frames)?;
    writeln!(out, "  IMU samples {}", i.imu_samples)?;
    writeln!(out, "  special     {}", i.special_events)?;
    writeln!(
        out,
        "  skipped     {} (invalid words, events, frames or packets)",
        i.skipped
    )?;
    if let Some(t) = &i.truncated {
        writeln!(
            out,
            "  truncated   at byte {}: the record or packet there lacks {} bytes (read up to it)",
            t.offset, t.missing_bytes
        )?;
    }
    writeln!(
        out,
        "  event rate  peak {} ev/s, mean {} ev/s (per {}):",
        rate(peak),
        rate(if i.duration_s > 0.0 {
            i.events as f64 / i.duration_s
        } else {
            0.0
        }),
        human_us(i.rate_bin_us)
    )?;
    writeln!(out, "  {}", sparkline(&i.rate_hz, 72))?;
    let j = &i.time_jumps;
    if j.forward + j.backward > 0 {
        writeln!(
            out,
            "  time jumps  {} forward (over {}), {} back; the first {}:",
            j.forward,
            human_us(j.threshold_us),
            j.backward,
            j.first.len()
        )?;
        for jump in &j.first {
            writeln!(
                out,
                "    at byte {:>10}: {} -> {} µs ({})",
                jump.offset,
                jump.from_t_us,
                jump.to_t_us,
                human_us(jump.delta_us)
            )?;
        }
    }
    Ok(())
}

/// Grey levels of a synthetic APS frame, in ADC counts (10 bits).
const APS_BACKGROUND: u16 = 600;
const APS_PREY: u16 = 150;

/// The synthetic scene as an APS frame at `t_us`: a grey floor with a gentle vertical gradient and
/// the prey's box, dark (jAER coordinates, row 0 at the bottom).
fn aps_frame(source: &SyntheticSource, t_us: i64) -> Box<predator_messages::ApsFrame> {
    let (w, h) = (source.width(), source.height());
    let b = source.target_at(t_us);
    let mut f = Box::<predator_messages::ApsFrame>::default();
    f.width = w;
    f.height = h;
    // Readout and exposure times in the order a global-shutter DAVIS has them.
    f.frame_start_t_us = t_us - 8_000;
    f.exposure_start_t_us = t_us - 7_000;
    f.exposure_end_t_us = t_us - 2_000;
    f.frame_end_t_us = t_us;
    for y in 0..h {
        for x in 0..w {
            let inside = (f32::from(x) - b.x).abs() <= b.width / 2.0
                && (f32::from(y) - b.y).abs() <= b.height / 2.0;
            f.pixels[usize::from(y) * usize::from(w) + usize::from(x)] =
                if inside { APS_PREY } else { APS_BACKGROUND + y };
        }
    }
    f
}

/// `predator recording synth OUT`: the synthetic scene (with APS frames at `aps_hz`, 0 for none) as an AEDAT 2.0 recording, with its
/// ground truth as a TargetLabeler file beside it (`<stem>-targets.txt`), as PRED18 ships data.
pub fn synth(out: &Path, seconds: f64, seed: u64, aps_hz: f64) -> anyhow::Result<()> {
    let params = SyntheticParams {
        seed,
        duration_s: seconds,
        ..SyntheticParams::default()
    };
    let mut source = SyntheticSource::new(params)?;
    let file =
        std::fs::File::create(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut writer = Aedat2Writer::new(BufWriter::new(file))?;
    let mut batch: Vec<DvsEvent> = Vec::new();
    let mut labels = Vec::new();
    let mut next_label_us = 0;
    let mut events = 0u64;
    let aps_period_us = (aps_hz > 0.0).then(|| (1e6 / aps_hz).round() as i64);
    let mut next_frame_us = aps_period_us.unwrap_or(i64::MAX);
    let mut frames = 0u64;
    while let Some(info) = source.next_batch(&mut batch) {
        writer.write_events(&batch)?;
        events += batch.len() as u64;
        // An APS frame once its readout has ended, between the events around it.
        while next_frame_us <= info.last_t_us {
            writer.write_frame(&aps_frame(&source, next_frame_us))?;
            frames += 1;
            next_frame_us += aps_period_us.unwrap_or(i64::MAX);
        }
        // A label every 10 ms of recording time, as a person with jAER's TargetLabeler would.
        while next_label_us <= info.last_t_us {
            let b = source.target_at(next_label_us);
            labels.push(Label {
                frame: labels.len() as i64,
                t_us: next_label_us,
                target: Some(Target {
                    x: b.x.round() as i32,
                    y: b.y.round() as i32,
                    type_id: 0,
                    width: b.width.round() as i32,
                    height: b.height.round() as i32,
                }),
            });
            next_label_us += 10_000;
        }
    }
    writer.finish()?;
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let label_path = out.with_file_name(format!("{stem}-targets.txt"));
    let f = std::fs::File::create(&label_path)
        .with_context(|| format!("cannot create {}", label_path.display()))?;
    write_labels(f, &labels)?;
    eprintln!(
        "wrote {} ({events} events, {frames} APS frames, {seconds} s) and {} ({} labels)",
        out.display(),
        label_path.display(),
        labels.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sparkline_scales_to_the_maximum() {
        assert_eq!(sparkline(&[0.0, 1.0, 2.0], 3), "▁▅█");
        assert_eq!(sparkline(&[], 3), "");
        assert_eq!(sparkline(&[1.0; 10], 5).chars().count(), 5);
    }
}
