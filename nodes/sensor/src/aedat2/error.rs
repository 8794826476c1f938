//! Why an AEDAT 2.0 file could not be read or written.

/// Why an AEDAT 2.0 file could not be read. Every variant carries the byte offset in the file
/// where the problem is ([`Aedat2Error::offset`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Aedat2Error {
    /// Reading failed.
    #[error("I/O error at byte {offset} of the AEDAT file")]
    Io {
        /// Offset of the first byte not yet read.
        offset: u64,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file does not start with `#!AER-DAT`.
    #[error(
        "not an AEDAT 2.0 file: it starts with \"{}\" instead of \"#!AER-DAT2.0\"",
        .first_bytes.escape_ascii()
    )]
    NotAedat2 {
        /// Always 0.
        offset: u64,
        /// The first bytes of the file (at most 16; empty for an empty file).
        first_bytes: Vec<u8>,
    },
    /// An AEDAT file of another version (1.0 has 16-bit addresses, 3.x and 4.0 are other
    /// formats).
    #[error("AEDAT version {version:?} is not supported (only 2.x): byte {offset}")]
    UnsupportedVersion {
        /// Always 0.
        offset: u64,
        /// The version text after `#!AER-DAT`.
        version: String,
    },
    /// The `# AEChip:` line names a chip this reader does not decode.
    #[error("unsupported chip {name:?} in the AEChip line at byte {offset}: {reason}")]
    UnsupportedChip {
        /// Offset of the AEChip line.
        offset: u64,
        /// The chip class name as the header gives it.
        name: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The header has no `# AEChip:` line, so the sensor size is unknown.
    #[error(
        "the header has no \"# AEChip:\" line (the body starts at byte {offset}), so the chip \
         and sensor size are unknown; set the chip explicitly"
    )]
    MissingChip {
        /// Offset of the body.
        offset: u64,
    },
    /// The header goes on past the limit.
    #[error("the AEDAT header is longer than {limit} bytes (still going at byte {offset})")]
    HeaderTooLong {
        /// Offset of the header line that crossed the limit.
        offset: u64,
        /// The limit in bytes ([`super::MAX_HEADER_BYTES`]).
        limit: u64,
    },
    /// A header line goes on past the limit without a line end.
    #[error("the AEDAT header line at byte {offset} is longer than {limit} bytes")]
    HeaderLineTooLong {
        /// Offset of the line.
        offset: u64,
        /// The limit in bytes ([`super::MAX_HEADER_LINE`]).
        limit: usize,
    },
    /// The file ends inside a record.
    #[error("truncated AEDAT body: the record at byte {offset} has only {len} of its 8 bytes")]
    TruncatedBody {
        /// Offset of the incomplete record.
        offset: u64,
        /// How many of its bytes are there (1..=7).
        len: usize,
    },
}

impl Aedat2Error {
    /// The byte offset in the file the error refers to.
    pub fn offset(&self) -> u64 {
        match self {
            Self::Io { offset, .. }
            | Self::NotAedat2 { offset, .. }
            | Self::UnsupportedVersion { offset, .. }
            | Self::UnsupportedChip { offset, .. }
            | Self::MissingChip { offset }
            | Self::HeaderTooLong { offset, .. }
            | Self::HeaderLineTooLong { offset, .. }
            | Self::TruncatedBody { offset, .. } => *offset,
        }
    }
}

/// Why [`super::Aedat2Writer`] refused to write something. Nothing of a refused event, frame or
/// sample is written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Aedat2WriteError {
    /// Writing failed.
    #[error("I/O error writing the AEDAT file")]
    Io(#[from] std::io::Error),
    /// A DVS event outside the sensor.
    #[error("DVS event at ({x}, {y}) outside the {width}x{height} sensor")]
    CoordinateOutOfRange {
        /// Column of the event.
        x: u16,
        /// Row of the event.
        y: u16,
        /// Sensor width.
        width: u16,
        /// Sensor height.
        height: u16,
    },
    /// An APS frame of another size than the writer's chip.
    #[error(
        "APS frame of {width}x{height} pixels for a {expected_width}x{expected_height} sensor"
    )]
    FrameSize {
        /// Width of the frame.
        width: u16,
        /// Height of the frame.
        height: u16,
        /// Sensor width.
        expected_width: u16,
        /// Sensor height.
        expected_height: u16,
    },
    /// An APS pixel value above what the 10-bit ADC can express.
    #[error("APS pixel ({x}, {y}) has value {value}, above the ADC maximum {max}")]
    PixelOutOfRange {
        /// Column of the pixel.
        x: u16,
        /// Row of the pixel.
        y: u16,
        /// Its value.
        value: u16,
        /// The largest value that can be written.
        max: u16,
    },
    /// An IMU value that the 16-bit raw word cannot hold (or not finite).
    #[error("IMU {quantity} = {value} does not fit the 16-bit raw IMU word")]
    ImuOutOfRange {
        /// Which value: `"accel_x"`, `"gyro_z"`, `"temperature"` and so on.
        quantity: &'static str,
        /// The value.
        value: f32,
    },
    /// A special event whose address is not one (bit 31 set or bit 10 clear), so it would read
    /// back as something else.
    #[error("special event address {address:#010x} must have bit 31 clear and bit 10 set")]
    SpecialAddress {
        /// The address.
        address: u32,
    },
}
