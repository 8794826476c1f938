//! `predator dataset build`: recordings and their TargetLabeler files into a dataset.
//!
//! For each recording (AEDAT 2.0, 3.1 or 4.0) the accumulator's own code makes the CNN inputs,
//! exactly as the live stage does ([`Accumulator::push_events`] for the DVS histograms,
//! [`Accumulator::push_aps`] behind [`Accumulator::aps_wanted`] for the APS frames, events of a
//! packet before its frames, as `predator frames`). Each input is labelled with the label valid
//! at its time ([`Labels::at`] at the input's `last_t_us`: the newest event, or the APS exposure
//! end); an input at a time no label covers is left out. The class is
//! [`predator_oracle::truth::class_of`]: the side from the target's x in thirds of the sensor
//! width, the size from thresholds at the mean -+ one standard deviation of all labelled box
//! widths of all the recordings' label files, N for "labelled: no target". The sizes can
//! instead come from fixed widths ([`BuildOptions::size_thresholds_px`]) or, for the
//! simulator's recordings, from the true distance written beside the labels
//! ([`BuildOptions::size_distances_m`], [`predator_sensor::distances`]).
//!
//! The split is by time within each recording: inputs in the first
//! [`BuildOptions::train_fraction`] of its duration (first to last event or frame) go to the
//! train split, the rest to the test split; nothing is shuffled across. Only the train split is
//! augmented: a mirrored copy of every sample (label L/R swapped, target x mirrored to
//! `sensor_width - 1 - x`), and for APS samples one copy per exposure shift (mirrored too when
//! mirroring is on). The originals of one recording are staged in a scratch file in the output
//! folder until its duration is known, so memory stays constant.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use predator_accumulator::{
    exposure_shift, mirror_horizontal, mirror_label, Accumulator, AccumulatorParams, ApsError,
    SetupError,
};
use predator_messages::{CnnInput, CNN_OUTPUT_NONE};
use predator_oracle::truth::{class_of, side_of, size_of_distance, SizeThresholds};
use predator_runtime::{Bounds, ParamError, Relation};
use predator_sensor::distances::{self, parse_distances, DistanceError, Distances};
use predator_sensor::labels::{beside, parse_labels, LabelError, Labels};
use predator_sensor::recording::{Recording, RecordingError};
use serde::{Deserialize, Serialize};

use crate::format::{
    scratch, Augmentation, DatasetError, DatasetMeta, DatasetWriter, RecordingInfo, Sample, Split,
    AUGMENTED_EXPOSURE, AUGMENTED_MIRROR, AUGMENTED_NONE, ORIGIN_APS, ORIGIN_DVS,
};

/// Largest exposure shift either way (values are in `0..=1`).
pub const MAX_EXPOSURE_SHIFT: f32 = 1.0;

/// How a dataset is built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BuildOptions {
    /// The accumulator's parameters (side, events per frame, filter, APS, ...). Default
    /// `AccumulatorParams::default()`, the live stage's defaults.
    pub accumulator: AccumulatorParams,
    /// Share of each recording's duration, from its start, whose inputs go to the train split;
    /// `0..=1` (0: everything to test, for held-out recordings; 1: everything to train).
    /// Default 0.8.
    pub train_fraction: f64,
    /// Add a mirrored copy (left to right, L/R swapped) of every train sample. Default true.
    pub mirror: bool,
    /// Exposure shifts added to the values of every APS train sample, one copy each (clipped
    /// to `0..=1`); each in `-1..=1`. Default `[-0.1, 0.1]`.
    pub exposure_shifts: Vec<f32>,
    /// The size classes' box widths in pixels, `[s_below, xl_above]`: S below the first, XL
    /// above the second. Default none: the mean -+ one standard deviation of the recordings'
    /// labelled widths, as PRED18 labelled. Fixed thresholds give the classes a meaning in
    /// metres that does not move with the data, e.g. `[40, 110]`, the oracle's: XL where the
    /// world counts a capture, so a network and the controller tuned on the oracle agree on it.
    pub size_thresholds_px: Option<[f64; 2]>,
    /// Size by the prey's true distance instead of its box, `[xl_within_m, small_beyond_m]`:
    /// XL within the first, S beyond the second, in metres from the camera, e.g. `[0.9, 2.4]`,
    /// the oracle's. Each recording then needs the distances file `predator sim record`
    /// writes beside its labels (`<stem>-distances.txt`); real recordings have none. A box
    /// clipped by the image border (a prey close and to one side) is narrower than the prey,
    /// so widths call it M where the oracle, which the controller is tuned on, says XL.
    /// Default none: by box width. Not together with `size_thresholds_px`.
    pub size_distances_m: Option<[f64; 2]>,
}

/// What makes the size classes of labelled inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sizes {
    /// The label box's width against these thresholds.
    Widths(SizeThresholds),
    /// The prey's true distance at the label (`<stem>-distances.txt`): XL within
    /// `xl_within_m`, S beyond `small_beyond_m`, metres.
    Distances {
        /// XL within this distance.
        xl_within_m: f64,
        /// S beyond this distance.
        small_beyond_m: f64,
    },
}

impl Sizes {
    /// The class of a target centred at column `x` with box width `width` (`None`: no
    /// target) whose prey is `distance_m` from the camera (used only by distance).
    fn class(&self, target: Option<(f64, f64)>, distance_m: f64, sensor_width: u16) -> usize {
        match (*self, target) {
            (
                Self::Distances {
                    xl_within_m,
                    small_beyond_m,
                },
                Some((x, _)),
            ) => {
                3 * side_of(x, sensor_width)
                    + size_of_distance(distance_m, xl_within_m, small_beyond_m)
            }
            (Self::Widths(t), _) => class_of(target, sensor_width, t),
            (Self::Distances { .. }, None) => CNN_OUTPUT_NONE,
        }
    }
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            accumulator: AccumulatorParams::default(),
            train_fraction: 0.8,
            mirror: true,
            exposure_shifts: vec![-0.1, 0.1],
            size_thresholds_px: None,
            size_distances_m: None,
        }
    }
}

impl BuildOptions {
    /// Checks every option; the accumulator's errors are named `accumulator.<parameter>`,
    /// an exposure shift `exposure_shifts[<index>]`.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.accumulator
            .validate()
            .map_err(|e| e.nested("accumulator"))?;
        ParamError::check(
            "train_fraction",
            self.train_fraction,
            Bounds::closed(0.0, 1.0),
        )?;
        let max = f64::from(MAX_EXPOSURE_SHIFT);
        for (i, shift) in self.exposure_shifts.iter().enumerate() {
            ParamError::check(
                &format!("exposure_shifts[{i}]"),
                f64::from(*shift),
                Bounds::closed(-max, max),
            )?;
        }
        if let Some(pair) = self.size_thresholds_px {
            check_rising("size_thresholds_px", pair, Bounds::closed(1.0, 4096.0))?;
        }
        if let Some([xl, small]) = self.size_distances_m {
            check_rising("size_distances_m", [xl, small], Bounds::closed(0.05, 100.0))?;
            if self.size_thresholds_px.is_some() {
                return Err(ParamError::Unusable {
                    parameter: "size_distances_m".into(),
                    value: format!("[{xl}, {small}]"),
                    source: "sizes come from distances or from size_thresholds_px, not both".into(),
                });
            }
        }
        Ok(())
    }

    /// The sizes of `recordings` under these options: the distances, else the fixed widths,
    /// else the labels' mean -+ one standard deviation.
    pub fn sizes_of(&self, recordings: &[LabelledRecording]) -> Option<Sizes> {
        if let Some([xl_within_m, small_beyond_m]) = self.size_distances_m {
            return Some(Sizes::Distances {
                xl_within_m,
                small_beyond_m,
            });
        }
        match self.size_thresholds_px {
            Some([small_below, xl_above]) => Some(SizeThresholds {
                small_below,
                xl_above,
            }),
            None => size_thresholds(recordings),
        }
        .map(Sizes::Widths)
    }
}

/// Checks both values of the option `name` against `bounds`, the second above the first.
fn check_rising(name: &str, [first, second]: [f64; 2], bounds: Bounds) -> Result<(), ParamError> {
    let (first_name, second_name) = (format!("{name}[0]"), format!("{name}[1]"));
    ParamError::check(&first_name, first, bounds)?;
    ParamError::check(&second_name, second, bounds)?;
    ParamError::check_order(&second_name, second, Relation::Above, &first_name, first)
}

/// Where a build is: sent after every packet read, and once at the end of each recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Index of the recording being read.
    pub recording: usize,
    /// How many recordings there are.
    pub recordings: usize,
    /// Bytes of this recording read so far.
    pub bytes_read: u64,
    /// Size of this recording in bytes.
    pub bytes_total: u64,
    /// Labelled CNN inputs made from this recording so far (before augmentation).
    pub inputs: u64,
    /// True for the last report of this recording (everything read and written).
    pub done: bool,
}

/// Why a dataset cannot be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// An option is out of range.
    #[error("dataset build options: {0}")]
    Options(#[from] ParamError),
    /// No recording was given.
    #[error("no recordings given")]
    NoRecordings,
    /// A recording without a TargetLabeler file beside it.
    #[error("{recording}: no labels beside it (expected <stem>-targets.txt)")]
    NoLabels {
        /// The recording.
        recording: PathBuf,
    },
    /// A labels file that cannot be opened.
    #[error("{file}: {source}")]
    LabelsIo {
        /// The labels file.
        file: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A labels file that cannot be parsed.
    #[error("{file}: {source}")]
    Labels {
        /// The labels file.
        file: PathBuf,
        /// Why (with the line).
        #[source]
        source: LabelError,
    },
    /// Sizes by distance, and a recording without its distances file.
    #[error("{file}: cannot open it ({source}); sizes by distance need the distances file `predator sim record` writes beside each recording's labels")]
    DistancesIo {
        /// The distances file.
        file: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A distances file that cannot be parsed.
    #[error("{file}: {source}")]
    Distances {
        /// The distances file.
        file: PathBuf,
        /// Why (with the line).
        #[source]
        source: DistanceError,
    },
    /// A label with a target whose time has no distance (or NaN) in the distances file.
    #[error("{file}: no distance for the label at {t_us} µs, which has a target")]
    NoDistance {
        /// The distances file.
        file: PathBuf,
        /// The label's time, µs.
        t_us: i64,
    },
    /// A recording that cannot be read (the error names it).
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The accumulator refuses the recording's sensor size.
    #[error("{recording}: {source}")]
    Accumulator {
        /// The recording.
        recording: PathBuf,
        /// Why.
        #[source]
        source: SetupError,
    },
    /// A recording whose sensor differs from the first one's.
    #[error("{recording}: sensor {width}x{height}, the first recording's is {expected_width}x{expected_height}")]
    SensorSize {
        /// The recording.
        recording: PathBuf,
        /// Its width in pixels.
        width: u16,
        /// Its height in pixels.
        height: u16,
        /// The first recording's width.
        expected_width: u16,
        /// The first recording's height.
        expected_height: u16,
    },
    /// An APS frame the accumulator cannot use.
    #[error("{recording}: APS frame ending at {t_us} µs: {source}")]
    Aps {
        /// The recording.
        recording: PathBuf,
        /// Exposure end of the frame, µs.
        t_us: i64,
        /// Why.
        #[source]
        source: ApsError,
    },
    /// The scratch file of a recording cannot be written or read.
    #[error("{file}: {source}")]
    Scratch {
        /// The scratch file.
        file: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Writing the dataset failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
}

/// A recording's labels and where they came from.
#[derive(Debug, Clone)]
pub struct LabelledRecording {
    /// The recording.
    pub path: PathBuf,
    /// Its TargetLabeler file.
    pub labels_path: PathBuf,
    /// The labels.
    pub labels: Labels,
}

/// Finds and parses the TargetLabeler file beside `recording`
/// ([`predator_sensor::labels::beside`]).
pub fn load_labels(recording: &Path) -> Result<LabelledRecording, BuildError> {
    let labels_path = beside(recording).ok_or_else(|| BuildError::NoLabels {
        recording: recording.to_path_buf(),
    })?;
    let file = File::open(&labels_path).map_err(|source| BuildError::LabelsIo {
        file: labels_path.clone(),
        source,
    })?;
    let labels = parse_labels(file).map_err(|source| BuildError::Labels {
        file: labels_path.clone(),
        source,
    })?;
    Ok(LabelledRecording {
        path: recording.to_path_buf(),
        labels_path,
        labels,
    })
}

/// The distances file beside `recording`'s labels, checked to hold a finite distance for every
/// label with a target.
fn load_distances(recording: &LabelledRecording) -> Result<Distances, BuildError> {
    let file = distances::path_beside(&recording.path);
    let opened = File::open(&file).map_err(|source| BuildError::DistancesIo {
        file: file.clone(),
        source,
    })?;
    let parsed = parse_distances(opened).map_err(|source| BuildError::Distances {
        file: file.clone(),
        source,
    })?;
    for label in recording.labels.labels() {
        let known = parsed.at(label.t_us).is_some_and(f32::is_finite);
        if label.target.is_some() && !known {
            return Err(BuildError::NoDistance {
                file,
                t_us: label.t_us,
            });
        }
    }
    Ok(parsed)
}

/// The size thresholds of a set of labelled recordings: mean -+ one standard deviation of every
/// labelled box width; `None` when no label has a box of positive width.
pub fn size_thresholds(recordings: &[LabelledRecording]) -> Option<SizeThresholds> {
    SizeThresholds::from_widths(recordings.iter().flat_map(|r| {
        r.labels
            .labels()
            .iter()
            .filter_map(|l| l.target.map(|t| f64::from(t.width)))
    }))
}

/// What [`scan_recording`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scan {
    /// Sensor width in pixels.
    pub width: u16,
    /// Sensor height in pixels.
    pub height: u16,
    /// Earliest event or APS frame time in µs (`None` for a recording without data).
    pub first_t_us: Option<i64>,
    /// Latest event or APS frame time in µs.
    pub last_t_us: Option<i64>,
    /// CNN inputs made (labelled or not).
    pub made: u64,
    /// Labelled inputs handed to the sink.
    pub labelled: u64,
}

/// Runs the accumulator over one recording and hands every labelled input to `sink` as an
/// original [`Sample`] of recording index `index` (class from `sizes`; width thresholds of 0
/// when `None`; by distance, the recording's distances file is read first). `progress` gets
/// the bytes read after each packet (`done` stays false: the caller reports the end).
pub fn scan_recording(
    recording: &LabelledRecording,
    index: u32,
    params: &AccumulatorParams,
    sizes: Option<Sizes>,
    progress: &mut dyn FnMut(u64, u64),
    sink: &mut dyn FnMut(Sample) -> Result<(), BuildError>,
) -> Result<Scan, BuildError> {
    let path = recording.path.as_path();
    let total = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let mut reader = Recording::open(path)?;
    let (width, height) = reader.size();
    let mut acc =
        Accumulator::new(params, width, height).map_err(|source| BuildError::Accumulator {
            recording: path.to_path_buf(),
            source,
        })?;
    let sizes = sizes.unwrap_or(Sizes::Widths(SizeThresholds {
        small_below: 0.0,
        xl_above: 0.0,
    }));
    let distances = match sizes {
        Sizes::Distances { .. } => load_distances(recording)?,
        Sizes::Widths(_) => Distances::default(),
    };
    let label = |origin: u8, t_us: i64, values: &[f32]| -> Option<Sample> {
        let label = recording.labels.at(t_us)?;
        let target = label.target;
        // `load_distances` checked that every label with a target has one.
        let distance = distances.at(label.t_us).map_or(f64::NAN, f64::from);
        let class = sizes.class(
            target.map(|t| (f64::from(t.x), f64::from(t.width))),
            distance,
            width,
        );
        Some(Sample {
            class: class as u8,
            origin,
            augmented: AUGMENTED_NONE,
            recording: index,
            t_us,
            target_x_px: target.map_or(f32::NAN, |t| t.x as f32),
            target_width_px: target.map_or(f32::NAN, |t| t.width as f32),
            values: values.to_vec(),
        })
    };
    let mut scan = Scan {
        width,
        height,
        first_t_us: None,
        last_t_us: None,
        made: 0,
        labelled: 0,
    };
    let mut input = Box::<CnnInput>::default();
    let mut pending: Vec<Sample> = Vec::new();
    let mut failure = None;
    // `for_each_packet` decodes AEDAT 4.0 on every core, in order; the others on this thread.
    reader.for_each_packet(|packet, bytes_read| {
        if let (Some(a), Some(b)) = (packet.events.first(), packet.events.last()) {
            seen(a.t_us, &mut scan);
            seen(b.t_us, &mut scan);
        }
        acc.push_events(&packet.events, |frame| {
            scan.made += 1;
            pending.extend(label(ORIGIN_DVS, frame.last_t_us(), frame.values()));
        });
        let mut step = || -> Result<(), BuildError> {
            for frame in &packet.frames {
                seen(frame.exposure_end_t_us, &mut scan);
                if !acc.aps_wanted() {
                    continue;
                }
                acc.push_aps(frame, &mut input)
                    .map_err(|source| BuildError::Aps {
                        recording: path.to_path_buf(),
                        t_us: frame.exposure_end_t_us,
                        source,
                    })?;
                scan.made += 1;
                let values = &input.values[..usize::from(params.side) * usize::from(params.side)];
                pending.extend(label(ORIGIN_APS, input.last_t_us, values));
            }
            for sample in pending.drain(..) {
                scan.labelled += 1;
                sink(sample)?;
            }
            Ok(())
        };
        match step() {
            Ok(()) => {
                progress(bytes_read, total);
                ControlFlow::Continue(())
            }
            Err(e) => {
                failure = Some(e);
                ControlFlow::Break(())
            }
        }
    })?;
    match failure {
        Some(e) => Err(e),
        None => Ok(scan),
    }
}

/// The mirrored copy of `sample` (image left to right, L/R swapped, target x mirrored).
pub fn mirrored(sample: &Sample, side: u16, sensor_width: u16) -> Sample {
    let mut m = sample.clone();
    mirror_horizontal(&mut m.values, usize::from(side));
    m.class = mirror_label(usize::from(sample.class)).map_or(sample.class, |c| c as u8);
    if m.target_x_px.is_finite() {
        m.target_x_px = f32::from(sensor_width) - 1.0 - m.target_x_px;
    }
    m.augmented |= AUGMENTED_MIRROR;
    m
}

/// The copy of `sample` with `shift` added to every value (clipped to `0..=1`).
pub fn exposure_shifted(sample: &Sample, shift: f32) -> Sample {
    let mut s = sample.clone();
    exposure_shift(&mut s.values, shift);
    s.augmented |= AUGMENTED_EXPOSURE;
    s
}

/// `sample` and its augmented copies per `opts`, in this order: the original, mirrored, then
/// for an APS sample each exposure shift (and its mirrored copy).
pub fn augment(sample: Sample, opts: &BuildOptions, sensor_width: u16) -> Vec<Sample> {
    let side = opts.accumulator.side;
    let mut out = Vec::with_capacity(2 + 2 * opts.exposure_shifts.len());
    if opts.mirror {
        out.push(mirrored(&sample, side, sensor_width));
    }
    if sample.origin == ORIGIN_APS {
        for &shift in &opts.exposure_shifts {
            let s = exposure_shifted(&sample, shift);
            if opts.mirror {
                out.push(mirrored(&s, side, sensor_width));
            }
            out.push(s);
        }
    }
    out.insert(0, sample);
    out
}

/// Whether an input at `t_us` of a recording spanning `first..=last` µs belongs to the train
/// split: within the first `fraction` of the duration (everything when `fraction` is 1).
pub fn is_train(t_us: i64, first: i64, last: i64, fraction: f64) -> bool {
    if fraction >= 1.0 {
        return true;
    }
    ((t_us - first) as f64) < fraction * (last - first) as f64
}

/// Builds the dataset of `recordings` into the folder `out` (created if needed; the files of a
/// dataset there are replaced), with `progress` told after every packet. Returns the metadata
/// written to `dataset.json`.
pub fn build_dataset(
    recordings: &[PathBuf],
    out: &Path,
    opts: &BuildOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<DatasetMeta, BuildError> {
    opts.validate()?;
    if recordings.is_empty() {
        return Err(BuildError::NoRecordings);
    }
    let labelled = recordings
        .iter()
        .map(|p| load_labels(p))
        .collect::<Result<Vec<_>, _>>()?;
    let sizes = opts.sizes_of(&labelled);
    let side = opts.accumulator.side;
    let mut writer = DatasetWriter::create(out, side)?;
    let mut infos = Vec::with_capacity(labelled.len());
    let mut sensor: Option<(u16, u16)> = None;
    let n = labelled.len();
    for (i, rec) in labelled.iter().enumerate() {
        let scratch_path = out.join(format!(".scratch-{i}.bin"));
        let scratch_err = |source| BuildError::Scratch {
            file: scratch_path.clone(),
            source,
        };
        let file = File::create(&scratch_path).map_err(scratch_err)?;
        let mut spill = BufWriter::new(file);
        let mut buf = Vec::new();
        let inputs = std::cell::Cell::new(0u64);
        let scan = scan_recording(
            rec,
            i as u32,
            &opts.accumulator,
            sizes,
            &mut |bytes_read, bytes_total| {
                progress(Progress {
                    recording: i,
                    recordings: n,
                    bytes_read,
                    bytes_total,
                    inputs: inputs.get(),
                    done: false,
                })
            },
            &mut |sample| {
                inputs.set(inputs.get() + 1);
                scratch::write(&mut spill, &sample, &mut buf).map_err(scratch_err)
            },
        )?;
        spill.flush().map_err(scratch_err)?;
        drop(spill);
        check_sensor(&mut sensor, &scan, &rec.path)?;
        let mut info = RecordingInfo {
            path: rec.path.display().to_string(),
            inputs: scan.labelled,
            train: 0,
            test: 0,
        };
        let (first, last) = (scan.first_t_us.unwrap_or(0), scan.last_t_us.unwrap_or(0));
        let mut input = BufReader::new(File::open(&scratch_path).map_err(scratch_err)?);
        while let Some(sample) = scratch::read(&mut input, side).map_err(scratch_err)? {
            if is_train(sample.t_us, first, last, opts.train_fraction) {
                for s in augment(sample, opts, scan.width) {
                    writer.push(Split::Train, &s)?;
                    info.train += 1;
                }
            } else {
                writer.push(Split::Test, &sample)?;
                info.test += 1;
            }
        }
        drop(input);
        std::fs::remove_file(&scratch_path).map_err(scratch_err)?;
        infos.push(info);
        let bytes_total = std::fs::metadata(&rec.path).map_or(0, |m| m.len());
        progress(Progress {
            recording: i,
            recordings: n,
            bytes_read: bytes_total,
            bytes_total,
            inputs: scan.labelled,
            done: true,
        });
    }
    let (sensor_width, sensor_height) = sensor.unwrap_or((0, 0));
    let mut meta = DatasetMeta::new(side, sensor_width, sensor_height);
    match sizes {
        Some(Sizes::Widths(s)) => {
            meta.small_below_px = s.small_below;
            meta.xl_above_px = s.xl_above;
        }
        Some(Sizes::Distances {
            xl_within_m,
            small_beyond_m,
        }) => meta.size_distances_m = Some([xl_within_m, small_beyond_m]),
        None => {}
    }
    meta.recordings = infos;
    meta.augmentation = Augmentation {
        mirror: opts.mirror,
        exposure_shifts: opts.exposure_shifts.clone(),
    };
    meta.accumulator = serde_json::to_value(&opts.accumulator).unwrap_or(serde_json::Value::Null);
    meta.train = writer.counts(Split::Train).clone();
    meta.test = writer.counts(Split::Test).clone();
    writer.finish(meta.clone())?;
    Ok(meta)
}

/// Widens `scan`'s time span to hold `t_us`.
fn seen(t_us: i64, scan: &mut Scan) {
    scan.first_t_us = Some(scan.first_t_us.map_or(t_us, |f| f.min(t_us)));
    scan.last_t_us = Some(scan.last_t_us.map_or(t_us, |l| l.max(t_us)));
}

/// Records the first recording's sensor size in `sensor`; refuses a different one.
fn check_sensor(
    sensor: &mut Option<(u16, u16)>,
    scan: &Scan,
    recording: &Path,
) -> Result<(), BuildError> {
    let expected = *sensor.get_or_insert((scan.width, scan.height));
    if expected != (scan.width, scan.height) {
        return Err(BuildError::SensorSize {
            recording: recording.to_path_buf(),
            width: scan.width,
            height: scan.height,
            expected_width: expected.0,
            expected_height: expected.1,
        });
    }
    Ok(())
}

/// What [`collect_samples`] made.
#[derive(Debug, Clone)]
pub struct Collected {
    /// Every labelled input of every recording, in recording then file order (originals
    /// only: no split, no augmentation).
    pub samples: Vec<Sample>,
    /// Sensor width in pixels.
    pub sensor_width: u16,
    /// Sensor height in pixels.
    pub sensor_height: u16,
    /// The sizes the classes were made with.
    pub sizes: Option<Sizes>,
}

/// The labelled inputs of `recordings` in memory, for evaluating a model on recordings
/// directly: the same inputs and labels as [`build_dataset`], with the sizes `sizes` (those of
/// the training dataset, say) or, when `None`, the width thresholds of these recordings'
/// labels.
pub fn collect_samples(
    recordings: &[PathBuf],
    params: &AccumulatorParams,
    sizes: Option<Sizes>,
    progress: &mut dyn FnMut(Progress),
) -> Result<Collected, BuildError> {
    params
        .validate()
        .map_err(|e| BuildError::Options(e.nested("accumulator")))?;
    if recordings.is_empty() {
        return Err(BuildError::NoRecordings);
    }
    let labelled = recordings
        .iter()
        .map(|p| load_labels(p))
        .collect::<Result<Vec<_>, _>>()?;
    let sizes = sizes.or_else(|| size_thresholds(&labelled).map(Sizes::Widths));
    let (mut samples, mut sensor) = (Vec::new(), None);
    let n = labelled.len();
    for (i, rec) in labelled.iter().enumerate() {
        let inputs = std::cell::Cell::new(0u64);
        let scan = scan_recording(
            rec,
            i as u32,
            params,
            sizes,
            &mut |bytes_read, bytes_total| {
                progress(Progress {
                    recording: i,
                    recordings: n,
                    bytes_read,
                    bytes_total,
                    inputs: inputs.get(),
                    done: false,
                })
            },
            &mut |sample| {
                inputs.set(inputs.get() + 1);
                samples.push(sample);
                Ok(())
            },
        )?;
        check_sensor(&mut sensor, &scan, &rec.path)?;
        let bytes_total = std::fs::metadata(&rec.path).map_or(0, |m| m.len());
        progress(Progress {
            recording: i,
            recordings: n,
            bytes_read: bytes_total,
            bytes_total,
            inputs: inputs.get(),
            done: true,
        });
    }
    let (sensor_width, sensor_height) = sensor.unwrap_or((0, 0));
    Ok(Collected {
        samples,
        sensor_width,
        sensor_height,
        sizes,
    })
}
