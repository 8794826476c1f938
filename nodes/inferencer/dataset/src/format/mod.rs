//! The dataset on disk (format version 1): `dataset.json` beside `train.bin` and `test.bin`.
//!
//! Each `.bin` file is little-endian: a 16-byte header ([`MAGIC`], `u32` version 1, `u32`
//! side, `u32` reserved 0), then records of `24 + 4 * side * side` bytes: `u8` class, `u8`
//! origin, `u8` augmented, `u8` reserved (0), `u32` recording, `i64` t_us, `f32` target_x_px,
//! `f32` target_width_px, then `side * side` `f32` values, row 0 at the top.
//!
//! [`DatasetWriter`] writes one, [`Dataset`] opens one and checks it: the JSON, both headers,
//! that each file holds whole records, as many as `dataset.json` counts; [`SampleReader`] checks
//! every record as it reads it (class, origin, augmentation code, recording index, values finite
//! in `0..=1`). Every error names the file, and the record where there is one.

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use predator_messages::CNN_OUTPUTS;
use serde::{Deserialize, Serialize};

mod error;
pub use error::DatasetError;

/// The `format` of `dataset.json`.
pub const FORMAT: &str = "predator-dataset-1";
/// The first four bytes of `train.bin` and `test.bin`.
pub const MAGIC: [u8; 4] = *b"PRDS";
/// The version in the binary headers.
pub const VERSION: u32 = 1;
/// Bytes of a binary header.
pub const HEADER_BYTES: usize = 16;
/// Bytes of a record before its values.
pub const RECORD_HEADER_BYTES: usize = 24;
/// The CNN input sides a dataset may have (pixels), as the accumulator makes them.
pub const SIDES: [u16; 3] = [36, 54, 72];
/// The name of the JSON file.
pub const META_FILE: &str = "dataset.json";

/// [`Sample::origin`]: a DVS histogram (as `predator_messages::INPUT_ORIGIN_DVS`).
pub const ORIGIN_DVS: u8 = predator_messages::INPUT_ORIGIN_DVS;
/// [`Sample::origin`]: an APS frame (as `predator_messages::INPUT_ORIGIN_APS`).
pub const ORIGIN_APS: u8 = predator_messages::INPUT_ORIGIN_APS;
/// [`Sample::augmented`]: the input as the accumulator made it.
pub const AUGMENTED_NONE: u8 = 0;
/// [`Sample::augmented`] bit: mirrored left to right, label L/R swapped.
pub const AUGMENTED_MIRROR: u8 = 1;
/// [`Sample::augmented`] bit: exposure-shifted.
pub const AUGMENTED_EXPOSURE: u8 = 2;

/// Bytes of one record of side `side`.
pub fn record_bytes(side: u16) -> usize {
    RECORD_HEADER_BYTES + 4 * usize::from(side) * usize::from(side)
}

/// Which part of the dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// `train.bin`: the first part of every recording, with the augmented copies.
    Train,
    /// `test.bin`: the last part of every recording, never augmented.
    Test,
}

impl Split {
    /// Both splits, train first.
    pub const ALL: [Split; 2] = [Split::Train, Split::Test];

    /// `train.bin` or `test.bin`.
    pub fn file_name(self) -> &'static str {
        match self {
            Split::Train => "train.bin",
            Split::Test => "test.bin",
        }
    }

    fn index(self) -> usize {
        match self {
            Split::Train => 0,
            Split::Test => 1,
        }
    }
}

/// One CNN input with its label.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The class, `0..=9` in `CNN_OUTPUT_NAMES` order (L:S .. R:XL, 9 = N).
    pub class: u8,
    /// [`ORIGIN_DVS`] (0) or [`ORIGIN_APS`] (1).
    pub origin: u8,
    /// 0 original, 1 mirrored, 2 exposure-shifted, 3 both.
    pub augmented: u8,
    /// Index into [`DatasetMeta::recordings`].
    pub recording: u32,
    /// Time of the input in µs of the recording's clock (newest event, or APS exposure end).
    pub t_us: i64,
    /// The labelled target's centre column in jAER pixels (x grows to the right; mirrored as
    /// `sensor_width - 1 - x`); NaN when there is no target.
    pub target_x_px: f32,
    /// The labelled box width in pixels; NaN when there is no target.
    pub target_width_px: f32,
    /// `side * side` values in `0..=1`, row-major, row 0 at the top (the `CnnInput` layout).
    pub values: Vec<f32>,
}

impl Sample {
    /// Whether the sample has a labelled target (`target_x_px` is a number).
    pub fn has_target(&self) -> bool {
        self.target_x_px.is_finite()
    }
}

/// One recording of the dataset.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingInfo {
    /// The recording's path as given to the builder.
    pub path: String,
    /// Labelled CNN inputs made from it (before augmentation; inputs at times without a valid
    /// label are left out and not counted).
    pub inputs: u64,
    /// Samples of it in `train.bin`, augmented copies included.
    pub train: u64,
    /// Samples of it in `test.bin`.
    pub test: u64,
}

/// The counts of one split.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitCounts {
    /// Samples in the file.
    pub total: u64,
    /// Samples per class, in `CNN_OUTPUT_NAMES` order.
    pub per_class: [u64; CNN_OUTPUTS],
    /// Samples of DVS origin.
    pub dvs: u64,
    /// Samples of APS origin.
    pub aps: u64,
}

impl SplitCounts {
    /// Counts `sample` (its class and origin must be valid, as [`DatasetWriter::push`] checks).
    pub fn add(&mut self, sample: &Sample) {
        self.total += 1;
        if let Some(c) = self.per_class.get_mut(usize::from(sample.class)) {
            *c += 1;
        }
        if sample.origin == ORIGIN_APS {
            self.aps += 1;
        } else {
            self.dvs += 1;
        }
    }
}

/// The augmentation applied to the train split.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Augmentation {
    /// Every train sample also mirrored left to right, label L/R swapped.
    pub mirror: bool,
    /// Exposure shifts added to every APS train sample (values clipped to `0..=1`), one copy
    /// each (and each mirrored too when `mirror`).
    pub exposure_shifts: Vec<f32>,
}

/// `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    /// [`FORMAT`].
    pub format: String,
    /// Side of the inputs in pixels: 36, 54 or 72.
    pub side: u16,
    /// Sensor width in pixels (the recordings').
    pub sensor_width: u16,
    /// Sensor height in pixels.
    pub sensor_height: u16,
    /// A box narrower than this (pixels) is S: mean - one standard deviation of all labelled
    /// box widths (0 when there were none).
    pub small_below_px: f64,
    /// A box wider than this (pixels) is XL: mean + one standard deviation (0 when none).
    pub xl_above_px: f64,
    /// The classes were sized by the prey's true distance, not by these widths (which are then
    /// 0): `[xl_within_m, small_beyond_m]` (XL within the first, S beyond the second, metres
    /// from the camera). Absent: sized by width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_distances_m: Option<[f64; 2]>,
    /// The recordings, in [`Sample::recording`] order.
    pub recordings: Vec<RecordingInfo>,
    /// Counts of `train.bin`.
    pub train: SplitCounts,
    /// Counts of `test.bin`.
    pub test: SplitCounts,
    /// The augmentation of the train split.
    pub augmentation: Augmentation,
    /// The `AccumulatorParams` the inputs were made with, as JSON.
    pub accumulator: serde_json::Value,
}

impl DatasetMeta {
    /// The metadata of an empty dataset of `side` from a sensor of `sensor_width` x
    /// `sensor_height`: no recordings, zero counts, no augmentation, thresholds 0, accumulator
    /// `null`.
    pub fn new(side: u16, sensor_width: u16, sensor_height: u16) -> Self {
        Self {
            format: FORMAT.to_owned(),
            side,
            sensor_width,
            sensor_height,
            small_below_px: 0.0,
            xl_above_px: 0.0,
            size_distances_m: None,
            recordings: Vec::new(),
            train: SplitCounts::default(),
            test: SplitCounts::default(),
            augmentation: Augmentation::default(),
            accumulator: serde_json::Value::Null,
        }
    }

    /// The counts of `split`.
    pub fn counts(&self, split: Split) -> &SplitCounts {
        match split {
            Split::Train => &self.train,
            Split::Test => &self.test,
        }
    }
}

fn io_error(file: &Path) -> impl FnOnce(io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        file: file.to_path_buf(),
        source,
    }
}

/// The checks every record gets, writing or reading.
fn check_record(
    file: &Path,
    record: u64,
    sample: &Sample,
    reserved: u8,
    recordings: Option<usize>,
) -> Result<(), DatasetError> {
    let file = || file.to_path_buf();
    if usize::from(sample.class) >= CNN_OUTPUTS {
        return Err(DatasetError::BadClass {
            file: file(),
            record,
            class: sample.class,
        });
    }
    if sample.origin > ORIGIN_APS {
        return Err(DatasetError::BadOrigin {
            file: file(),
            record,
            origin: sample.origin,
        });
    }
    if sample.augmented > (AUGMENTED_MIRROR | AUGMENTED_EXPOSURE) || reserved != 0 {
        return Err(DatasetError::BadAugmented {
            file: file(),
            record,
            augmented: sample.augmented,
            reserved,
        });
    }
    if let Some(n) = recordings {
        if sample.recording as usize >= n {
            return Err(DatasetError::BadRecording {
                file: file(),
                record,
                recording: sample.recording,
                recordings: n,
            });
        }
    }
    if let Some((index, &value)) = sample
        .values
        .iter()
        .enumerate()
        .find(|(_, v)| !(0.0..=1.0).contains(*v))
    {
        return Err(DatasetError::BadValue {
            file: file(),
            record,
            index,
            value,
        });
    }
    Ok(())
}

fn header(side: u16) -> [u8; HEADER_BYTES] {
    let mut h = [0u8; HEADER_BYTES];
    h[..4].copy_from_slice(&MAGIC);
    h[4..8].copy_from_slice(&VERSION.to_le_bytes());
    h[8..12].copy_from_slice(&u32::from(side).to_le_bytes());
    h
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

/// Encodes `sample` (values already checked to be `side * side`) into `out`.
fn encode(sample: &Sample, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[sample.class, sample.origin, sample.augmented, 0]);
    out.extend_from_slice(&sample.recording.to_le_bytes());
    out.extend_from_slice(&sample.t_us.to_le_bytes());
    out.extend_from_slice(&sample.target_x_px.to_le_bytes());
    out.extend_from_slice(&sample.target_width_px.to_le_bytes());
    for v in &sample.values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Decodes one record of `bytes.len()` = [`record_bytes`] bytes; returns it with its reserved
/// byte.
fn decode(bytes: &[u8]) -> (Sample, u8) {
    let f32_at = |at: usize| f32::from_bits(u32_at(bytes, at));
    let mut t = [0u8; 8];
    t.copy_from_slice(&bytes[8..16]);
    let values = bytes[RECORD_HEADER_BYTES..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let sample = Sample {
        class: bytes[0],
        origin: bytes[1],
        augmented: bytes[2],
        recording: u32_at(bytes, 4),
        t_us: i64::from_le_bytes(t),
        target_x_px: f32_at(16),
        target_width_px: f32_at(20),
        values,
    };
    (sample, bytes[3])
}

/// One open `.bin` file being written.
struct SplitFile {
    path: PathBuf,
    out: BufWriter<File>,
    counts: SplitCounts,
}

/// Writes a dataset: [`create`](Self::create) the folder, [`push`](Self::push) the samples,
/// [`finish`](Self::finish) with the metadata.
///
/// ```
/// use predator_dataset::{Dataset, DatasetMeta, DatasetWriter, Sample, Split};
///
/// let dir = std::env::temp_dir().join(format!("predator-dataset-doc-{}", std::process::id()));
/// let mut writer = DatasetWriter::create(&dir, 36)?;
/// let sample = Sample {
///     class: 4, origin: 0, augmented: 0, recording: 0, t_us: 1_000,
///     target_x_px: 120.0, target_width_px: 30.0, values: vec![0.5; 36 * 36],
/// };
/// writer.push(Split::Train, &sample)?;
/// let mut meta = DatasetMeta::new(36, 240, 180);
/// meta.recordings.push(Default::default());
/// writer.finish(meta)?;
///
/// let dataset = Dataset::open(&dir)?;
/// assert_eq!(dataset.meta().train.per_class[4], 1);
/// assert_eq!(dataset.load(Split::Train)?, vec![sample]);
/// assert!(dataset.load(Split::Test)?.is_empty());
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok::<(), predator_dataset::DatasetError>(())
/// ```
pub struct DatasetWriter {
    dir: PathBuf,
    side: u16,
    files: [SplitFile; 2],
    buf: Vec<u8>,
}

impl std::fmt::Debug for DatasetWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DatasetWriter")
            .field("dir", &self.dir)
            .field("side", &self.side)
            .field("train", &self.files[0].counts.total)
            .field("test", &self.files[1].counts.total)
            .finish()
    }
}

impl DatasetWriter {
    /// Creates `dir` (and its parents) if needed, removes a `dataset.json` left there, and
    /// starts `train.bin` and `test.bin` for inputs of `side` (36, 54 or 72) pixels.
    pub fn create(dir: impl AsRef<Path>, side: u16) -> Result<Self, DatasetError> {
        let dir = dir.as_ref().to_path_buf();
        if !SIDES.contains(&side) {
            return Err(DatasetError::BadSide {
                file: dir,
                side: u32::from(side),
            });
        }
        std::fs::create_dir_all(&dir).map_err(io_error(&dir))?;
        let meta = dir.join(META_FILE);
        match std::fs::remove_file(&meta) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(io_error(&meta)(e)),
            _ => {}
        }
        let open = |split: Split| -> Result<SplitFile, DatasetError> {
            let path = dir.join(split.file_name());
            let file = File::create(&path).map_err(io_error(&path))?;
            let mut out = BufWriter::with_capacity(1 << 20, file);
            out.write_all(&header(side)).map_err(io_error(&path))?;
            Ok(SplitFile {
                path,
                out,
                counts: SplitCounts::default(),
            })
        };
        Ok(Self {
            files: [open(Split::Train)?, open(Split::Test)?],
            dir,
            side,
            buf: Vec::with_capacity(record_bytes(side)),
        })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Side of the inputs in pixels.
    pub fn side(&self) -> u16 {
        self.side
    }

    /// What was written to `split` so far.
    pub fn counts(&self, split: Split) -> &SplitCounts {
        &self.files[split.index()].counts
    }

    /// Appends `sample` to `split`, after checking it as a reader would (except the recording
    /// index, which [`finish`](Self::finish) cannot know yet: the reader checks it).
    pub fn push(&mut self, split: Split, sample: &Sample) -> Result<(), DatasetError> {
        let side = self.side;
        let f = &mut self.files[split.index()];
        let record = f.counts.total;
        let expected = usize::from(side) * usize::from(side);
        if sample.values.len() != expected {
            return Err(DatasetError::SampleLength {
                file: f.path.clone(),
                record,
                side,
                expected,
                found: sample.values.len(),
            });
        }
        check_record(&f.path, record, sample, 0, None)?;
        encode(sample, &mut self.buf);
        f.out.write_all(&self.buf).map_err(io_error(&f.path))?;
        f.counts.add(sample);
        Ok(())
    }

    /// Flushes both files and writes `dataset.json` from `meta`, with `format`, `train` and
    /// `test` set to what was written (whatever `meta` held there). `meta.side` must be the
    /// writer's.
    pub fn finish(self, mut meta: DatasetMeta) -> Result<(), DatasetError> {
        let json = self.dir.join(META_FILE);
        if meta.side != self.side {
            return Err(DatasetError::SideMismatch {
                file: json,
                found: u32::from(meta.side),
                expected: self.side,
            });
        }
        let [train, test] = self.files;
        let close = |mut f: SplitFile| -> Result<SplitCounts, DatasetError> {
            f.out.flush().map_err(io_error(&f.path))?;
            f.out.get_ref().sync_all().map_err(io_error(&f.path))?;
            Ok(f.counts)
        };
        meta.train = close(train)?;
        meta.test = close(test)?;
        meta.format = FORMAT.to_owned();
        let text = serde_json::to_string_pretty(&meta).map_err(|source| DatasetError::BadJson {
            file: json.clone(),
            source,
        })?;
        std::fs::write(&json, text + "\n").map_err(io_error(&json))
    }
}

/// An open dataset, checked: its JSON, both binary headers, and that each file holds exactly the
/// records `dataset.json` counts.
#[derive(Debug, Clone)]
pub struct Dataset {
    dir: PathBuf,
    meta: DatasetMeta,
}

impl Dataset {
    /// Opens the dataset in `dir`.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, DatasetError> {
        let dir = dir.as_ref().to_path_buf();
        let json = dir.join(META_FILE);
        let text = std::fs::read_to_string(&json).map_err(io_error(&json))?;
        let meta: DatasetMeta =
            serde_json::from_str(&text).map_err(|source| DatasetError::BadJson {
                file: json.clone(),
                source,
            })?;
        if meta.format != FORMAT {
            return Err(DatasetError::Format {
                file: json,
                found: meta.format,
            });
        }
        if !SIDES.contains(&meta.side) {
            return Err(DatasetError::BadSide {
                file: json,
                side: u32::from(meta.side),
            });
        }
        let dataset = Self { dir, meta };
        for split in Split::ALL {
            dataset.open_split(split)?;
        }
        Ok(dataset)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path of `split`'s file.
    pub fn path(&self, split: Split) -> PathBuf {
        self.dir.join(split.file_name())
    }

    /// `dataset.json`.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// Opens `split`'s file, checks its header and length, and leaves it after the header.
    fn open_split(&self, split: Split) -> Result<(BufReader<File>, u64), DatasetError> {
        let path = self.path(split);
        let file = File::open(&path).map_err(io_error(&path))?;
        let len = file.metadata().map_err(io_error(&path))?.len();
        let mut input = BufReader::with_capacity(1 << 20, file);
        let mut h = [0u8; HEADER_BYTES];
        match input.read_exact(&mut h) {
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
                return Err(DatasetError::Truncated {
                    file: path,
                    record: 0,
                })
            }
            other => other.map_err(io_error(&path))?,
        }
        let mut magic = [0u8; 4];
        magic.copy_from_slice(&h[..4]);
        if magic != MAGIC {
            return Err(DatasetError::BadMagic {
                file: path,
                found: magic,
            });
        }
        let version = u32_at(&h, 4);
        if version != VERSION {
            return Err(DatasetError::Version {
                file: path,
                found: version,
                expected: VERSION,
            });
        }
        let side = u32_at(&h, 8);
        if side != u32::from(self.meta.side) {
            return Err(DatasetError::SideMismatch {
                file: path,
                found: side,
                expected: self.meta.side,
            });
        }
        let reserved = u32_at(&h, 12);
        if reserved != 0 {
            return Err(DatasetError::Reserved {
                file: path,
                value: reserved,
            });
        }
        let body = len - HEADER_BYTES as u64;
        let per = record_bytes(self.meta.side) as u64;
        let (records, rest) = (body / per, body % per);
        if rest != 0 {
            return Err(DatasetError::Truncated {
                file: path,
                record: records,
            });
        }
        let expected = self.meta.counts(split).total;
        if records != expected {
            return Err(DatasetError::CountMismatch {
                file: path,
                expected,
                found: records,
            });
        }
        Ok((input, records))
    }

    /// The samples of `split`, read and checked one at a time.
    pub fn samples(&self, split: Split) -> Result<SampleReader, DatasetError> {
        let (input, records) = self.open_split(split)?;
        Ok(SampleReader {
            path: self.path(split),
            input,
            records,
            next: 0,
            recordings: self.meta.recordings.len(),
            buf: vec![0; record_bytes(self.meta.side)],
            failed: false,
        })
    }

    /// All samples of `split`.
    pub fn load(&self, split: Split) -> Result<Vec<Sample>, DatasetError> {
        self.samples(split)?.collect()
    }
}

/// The samples of one split, in file order: an iterator of `Result<Sample, DatasetError>` that
/// ends after the first error.
#[derive(Debug)]
pub struct SampleReader {
    path: PathBuf,
    input: BufReader<File>,
    records: u64,
    next: u64,
    recordings: usize,
    buf: Vec<u8>,
    failed: bool,
}

impl SampleReader {
    /// Records in the file.
    pub fn records(&self) -> u64 {
        self.records
    }

    fn read_one(&mut self) -> Result<Sample, DatasetError> {
        let record = self.next;
        match self.input.read_exact(&mut self.buf) {
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
                return Err(DatasetError::Truncated {
                    file: self.path.clone(),
                    record,
                })
            }
            other => other.map_err(io_error(&self.path))?,
        }
        let (sample, reserved) = decode(&self.buf);
        check_record(&self.path, record, &sample, reserved, Some(self.recordings))?;
        Ok(sample)
    }
}

impl Iterator for SampleReader {
    type Item = Result<Sample, DatasetError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.next >= self.records {
            return None;
        }
        let item = self.read_one();
        self.next += 1;
        self.failed = item.is_err();
        Some(item)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = if self.failed {
            0
        } else {
            (self.records - self.next) as usize
        };
        (left.min(1), Some(left))
    }
}

/// A plain encoder and decoder of records, for a builder's scratch files.
pub(crate) mod scratch {
    use super::*;

    /// Writes records without checks or header.
    pub(crate) fn write(
        out: &mut impl Write,
        sample: &Sample,
        buf: &mut Vec<u8>,
    ) -> io::Result<()> {
        encode(sample, buf);
        out.write_all(buf)
    }

    /// Reads the next record of `side`, `None` at the end.
    pub(crate) fn read(input: &mut impl Read, side: u16) -> io::Result<Option<Sample>> {
        let mut buf = vec![0u8; record_bytes(side)];
        match input.read_exact(&mut buf) {
            Ok(()) => Ok(Some(decode(&buf).0)),
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => Ok(None),
            Err(e) => Err(e),
        }
    }
}
