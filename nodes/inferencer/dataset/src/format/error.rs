//! [`DatasetError`]: what can be wrong with a dataset, always naming the file.

use std::io;
use std::path::PathBuf;

use super::FORMAT;

/// Why a dataset cannot be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// Creating, reading or writing the file failed.
    #[error("{file}: {source}")]
    Io {
        /// The file (or folder).
        file: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// The file does not start with [`MAGIC`](super::MAGIC).
    #[error("{file}: not a predator dataset file (starts with {found:?}, not \"PRDS\")")]
    BadMagic {
        /// The file.
        file: PathBuf,
        /// Its first bytes.
        found: [u8; 4],
    },
    /// The binary header's version is not [`VERSION`](super::VERSION).
    #[error("{file}: format version {found}, this build reads version {expected}")]
    Version {
        /// The file.
        file: PathBuf,
        /// The version found.
        found: u32,
        /// [`VERSION`](super::VERSION).
        expected: u32,
    },
    /// `dataset.json`'s `format` is not [`FORMAT`].
    #[error("{file}: format {found:?}, this build reads {FORMAT:?}")]
    Format {
        /// The file.
        file: PathBuf,
        /// The format found.
        found: String,
    },
    /// A side that is not 36, 54 or 72.
    #[error("{file}: side {side} is not one of 36, 54, 72")]
    BadSide {
        /// The file.
        file: PathBuf,
        /// The side found (pixels).
        side: u32,
    },
    /// The binary header's side differs from `dataset.json`'s (or the writer's).
    #[error("{file}: side {found}, but the dataset's side is {expected}")]
    SideMismatch {
        /// The file.
        file: PathBuf,
        /// The side found (pixels).
        found: u32,
        /// The dataset's side (pixels).
        expected: u16,
    },
    /// The header's reserved word is not 0.
    #[error("{file}: reserved header word is {value}, not 0")]
    Reserved {
        /// The file.
        file: PathBuf,
        /// Its value.
        value: u32,
    },
    /// The file ends inside the header or inside record `record` (0-based).
    #[error("{file}: truncated at record {record}")]
    Truncated {
        /// The file.
        file: PathBuf,
        /// The record cut short (the header is record 0 of an empty file).
        record: u64,
    },
    /// The file holds a different number of records than `dataset.json` counts.
    #[error("{file}: holds {found} records, dataset.json counts {expected}")]
    CountMismatch {
        /// The file.
        file: PathBuf,
        /// The count in `dataset.json`.
        expected: u64,
        /// The records in the file.
        found: u64,
    },
    /// A class of 10 or more.
    #[error("{file}: record {record}: class {class} is not in 0..=9")]
    BadClass {
        /// The file.
        file: PathBuf,
        /// The record (0-based).
        record: u64,
        /// The class found.
        class: u8,
    },
    /// An origin other than 0 (DVS) or 1 (APS).
    #[error("{file}: record {record}: origin {origin} is not 0 (DVS) or 1 (APS)")]
    BadOrigin {
        /// The file.
        file: PathBuf,
        /// The record (0-based).
        record: u64,
        /// The origin found.
        origin: u8,
    },
    /// An augmentation code above 3, or a record's reserved byte that is not 0.
    #[error("{file}: record {record}: augmented {augmented} (0..=3) / reserved {reserved} (0)")]
    BadAugmented {
        /// The file.
        file: PathBuf,
        /// The record (0-based).
        record: u64,
        /// The augmentation code found.
        augmented: u8,
        /// The reserved byte found.
        reserved: u8,
    },
    /// A recording index past the end of [`DatasetMeta::recordings`](super::DatasetMeta::recordings).
    #[error("{file}: record {record}: recording {recording}, the dataset has {recordings}")]
    BadRecording {
        /// The file.
        file: PathBuf,
        /// The record (0-based).
        record: u64,
        /// The index found.
        recording: u32,
        /// How many recordings the dataset has.
        recordings: usize,
    },
    /// A value that is not a number in `0..=1`.
    #[error("{file}: record {record}: value {index} is {value}, not in 0..=1")]
    BadValue {
        /// The file.
        file: PathBuf,
        /// The record (0-based).
        record: u64,
        /// The value's index in the image.
        index: usize,
        /// The value found.
        value: f32,
    },
    /// A sample to write whose image is not `side * side` values.
    #[error("{file}: record {record}: {found} values, side {side} needs {expected}")]
    SampleLength {
        /// The file.
        file: PathBuf,
        /// The record (0-based).
        record: u64,
        /// The writer's side (pixels).
        side: u16,
        /// `side * side`.
        expected: usize,
        /// The values given.
        found: usize,
    },
    /// `dataset.json` cannot be parsed or written.
    #[error("{file}: {source}")]
    BadJson {
        /// The file.
        file: PathBuf,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
}
