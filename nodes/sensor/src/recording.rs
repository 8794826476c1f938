//! Any recording, whatever its format: AEDAT 2.0 (jAER), 3.1 (cAER) or 4.0 (DV), told apart by
//! the first line of the file, read packet by packet into the same [`Packet`].

use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use crate::aedat2::{Aedat2Error, Aedat2Options, Aedat2Reader};
use crate::aedat3::{Aedat3Error, Aedat3Reader};
use crate::aedat4::{Aedat4Error, Aedat4Reader, ParallelOptions, StreamKind};
use crate::io::read_full;
use crate::packet::Packet;

/// Events per packet asked of the AEDAT 2.0 reader (the other formats have packets of their own).
const PACKET_EVENTS: usize = 8192;
/// The AEDAT 2.0 reader's options: a packet starts where the time jumps, so the byte offset
/// of a packet names the record of a jump ([`crate::timeline`], a replay's gap log).
const AEDAT2_OPTIONS: Aedat2Options = Aedat2Options {
    chip: None,
    shutter: None,
    split_at_jump_us: Some(crate::timeline::DEFAULT_JUMP_US),
};

/// A recording that cannot be read. Its message names the file; the cause (the decoder's
/// error, with the byte offset) is its [`source`](std::error::Error::source), printed after it
/// by `{:#}` (anyhow) or [`ErrorChain`](crate::ErrorChain).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file cannot be opened or read.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The first line names no AEDAT version predator reads.
    #[error("{path}: not an AEDAT 2.0, 3.1 or 4.0 recording (it starts with {start:?})")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// Its first bytes.
        start: String,
    },
    /// AEDAT 2.0 decoding failed.
    #[error("{path}")]
    Aedat2 {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Aedat2Error,
    },
    /// AEDAT 3.1 decoding failed.
    #[error("{path}")]
    Aedat3 {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Aedat3Error,
    },
    /// AEDAT 4.0 decoding failed.
    #[error("{path}")]
    Aedat4 {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Aedat4Error,
    },
}

// Boxed: the readers differ a lot in size, and a recording is opened once.
enum Reader {
    // Not wrapped: the readers buffer their input themselves, and a second buffer costs a copy.
    V2(Box<Aedat2Reader<File>>),
    V3(Box<Aedat3Reader<File>>),
    V4(Box<Aedat4Reader<File>>),
}

/// Counts of what a recording held so far, in any format.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordingCounts {
    /// Bytes read, header included.
    pub bytes_read: u64,
    /// DVS events.
    pub events: u64,
    /// APS frames.
    pub frames: u64,
    /// IMU samples.
    pub imu_samples: u64,
    /// Special events (external input, triggers).
    pub special_events: u64,
    /// Invalid words, events, frames or packets skipped (counted, not fatal), and the partial
    /// record of a file cut short.
    pub skipped: u64,
}

/// Where a recording was cut short: inside a record (AEDAT 2.0) or a packet (3.1, 4.0), or
/// before the data table its header announces (4.0). Everything before `offset` was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Truncation {
    /// Byte offset of the incomplete record or packet (the end of the whole ones).
    pub offset: u64,
    /// Bytes the record or packet lacks (for a 4.0 file cut between packets: the bytes up to
    /// where its header says the data table starts).
    pub missing_bytes: u64,
}

impl Truncation {
    /// The truncation a reader's error reports, if it is one: the file ends inside a record or
    /// packet (a file cut inside its header is no recording at all, and stays an error).
    fn of(error: &RecordingError) -> Option<Self> {
        let (offset, needed, available) = match error {
            RecordingError::Aedat2 {
                source: Aedat2Error::TruncatedBody { offset, len },
                ..
            } => (*offset, 8, *len as u64),
            RecordingError::Aedat3 {
                source:
                    Aedat3Error::Truncated {
                        offset,
                        packet: Some(_),
                        needed,
                        available,
                        ..
                    },
                ..
            }
            | RecordingError::Aedat4 {
                source:
                    Aedat4Error::Truncated {
                        offset,
                        packet: Some(_),
                        needed,
                        available,
                        ..
                    },
                ..
            } => (*offset, *needed, *available),
            _ => return None,
        };
        Some(Self {
            offset,
            missing_bytes: needed.saturating_sub(available),
        })
    }
}

/// An open recording.
///
/// A recording cut short (a camera unplugged, a disk full, a recorder killed) reads up to the
/// cut, as jAER reads it: every whole record or packet, then the end, with one warning about
/// the partial one ([`Self::truncated`], counted in [`RecordingCounts::skipped`]).
pub struct Recording {
    path: PathBuf,
    reader: Reader,
    truncated: Option<Truncation>,
}

impl Recording {
    /// Opens `path`, telling the format by its first line, and reads its header.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut start = [0u8; 13];
        let mut file = File::open(path).map_err(io)?;
        let n = read_full(&mut file, &mut start)
            .and_then(|n| file.seek(SeekFrom::Start(0)).map(|_| n))
            .map_err(io)?;
        let p = path.to_path_buf();
        let reader = match &start[..n] {
            s if s.starts_with(b"#!AER-DAT2.0") => Reader::V2(Box::new(
                Aedat2Reader::with_options(file, AEDAT2_OPTIONS)
                    .map_err(|source| RecordingError::Aedat2 { path: p, source })?,
            )),
            s if s.starts_with(b"#!AER-DAT3.1") => Reader::V3(Box::new(
                Aedat3Reader::new(file)
                    .map_err(|source| RecordingError::Aedat3 { path: p, source })?,
            )),
            s if s.starts_with(b"#!AER-DAT4.0") => Reader::V4(Box::new(
                Aedat4Reader::new(file)
                    .map_err(|source| RecordingError::Aedat4 { path: p, source })?,
            )),
            s => {
                return Err(RecordingError::UnknownFormat {
                    path: p,
                    start: String::from_utf8_lossy(s).into_owned(),
                })
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            truncated: None,
        })
    }

    /// Where the file was cut short, once the reading has got there.
    pub fn truncated(&self) -> Option<Truncation> {
        self.truncated
    }

    /// An error of the reader as this recording reports it: a truncation is the end (warned
    /// about once, and recorded), anything else is the error.
    fn end_or_error(&mut self, error: RecordingError) -> Result<(), RecordingError> {
        let Some(cut) = Truncation::of(&error) else {
            return Err(error);
        };
        if self.truncated.is_none() {
            tracing::warn!(
                path = %self.path.display(),
                offset = cut.offset,
                missing_bytes = cut.missing_bytes,
                "the recording is cut short: read up to the partial record at byte {}, which \
                 lacks {} bytes",
                cut.offset,
                cut.missing_bytes
            );
        }
        self.truncated = Some(cut);
        Ok(())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The format, for people.
    pub fn format(&self) -> &'static str {
        match self.reader {
            Reader::V2(_) => "AEDAT 2.0 (jAER)",
            Reader::V3(_) => "AEDAT 3.1 (cAER)",
            Reader::V4(_) => "AEDAT 4.0 (DV)",
        }
    }

    /// The camera, as the header names it.
    pub fn camera(&self) -> String {
        match &self.reader {
            Reader::V2(r) => r.header().chip_name.clone(),
            Reader::V3(r) => r
                .header()
                .sources
                .first()
                .map_or_else(String::new, |(_, name)| name.clone()),
            Reader::V4(r) => r
                .header()
                .first_of(StreamKind::Events)
                .map_or_else(String::new, |s| s.source.clone()),
        }
    }

    /// Sensor width and height in pixels.
    pub fn size(&self) -> (u16, u16) {
        match &self.reader {
            Reader::V2(r) => (r.header().width, r.header().height),
            Reader::V3(r) => (r.header().width, r.header().height),
            Reader::V4(r) => r
                .header()
                .first_of(StreamKind::Events)
                .or_else(|| r.header().first_of(StreamKind::Frames))
                .and_then(|s| s.size)
                .unwrap_or((0, 0)),
        }
    }

    /// Decodes the next packet into `out` (cleared first); false at the end, which is also
    /// where a file cut short ends ([`Self::truncated`]).
    pub fn next_packet(&mut self, out: &mut Packet) -> Result<bool, RecordingError> {
        match self.next_packet_strict(out) {
            Ok(more) => Ok(more),
            Err(error) => self.end_or_error(error).map(|()| false),
        }
    }

    fn next_packet_strict(&mut self, out: &mut Packet) -> Result<bool, RecordingError> {
        let path = || self.path.clone();
        match &mut self.reader {
            Reader::V2(r) => {
                r.next_packet(PACKET_EVENTS, out)
                    .map_err(|source| RecordingError::Aedat2 {
                        path: path(),
                        source,
                    })
            }
            Reader::V3(r) => r.next_packet(out).map_err(|source| RecordingError::Aedat3 {
                path: path(),
                source,
            }),
            Reader::V4(r) => r.next_packet(out).map_err(|source| RecordingError::Aedat4 {
                path: path(),
                source,
            }),
        }
    }

    /// Decodes the rest of the recording, handing `f` each packet in file order with the bytes
    /// read up to its end, until `f` breaks or the recording ends (`Ok`; a file cut short ends
    /// at the cut, [`Self::truncated`]), or the first error.
    ///
    /// AEDAT 4.0 packets are decoded on every core while the order is kept
    /// ([`Aedat4Reader::for_each_parallel`]); the other formats, on the calling thread. The
    /// recording is at its end afterwards.
    pub fn for_each_packet<F>(&mut self, mut f: F) -> Result<(), RecordingError>
    where
        F: FnMut(&Packet, u64) -> ControlFlow<()>,
    {
        if let Reader::V4(r) = &mut self.reader {
            let result = r.for_each_parallel(ParallelOptions::default(), |info, packet| {
                f(packet, info.offset + 8 + u64::from(info.size))
            });
            return match result {
                Ok(()) => Ok(()),
                Err(source) => {
                    let path = self.path.clone();
                    self.end_or_error(RecordingError::Aedat4 { path, source })
                }
            };
        }
        let mut packet = Packet::default();
        while self.next_packet(&mut packet)? {
            if f(&packet, self.counts().bytes_read).is_break() {
                break;
            }
        }
        Ok(())
    }

    /// What was read so far; a partial record at a cut counts as one skipped.
    pub fn counts(&self) -> RecordingCounts {
        let mut counts = self.reader_counts();
        counts.skipped += u64::from(self.truncated.is_some());
        counts
    }

    fn reader_counts(&self) -> RecordingCounts {
        match &self.reader {
            Reader::V2(r) => {
                let s = r.stats();
                RecordingCounts {
                    bytes_read: s.bytes_read,
                    events: s.dvs_events,
                    frames: s.frames,
                    imu_samples: s.imu_samples,
                    special_events: s.special_events,
                    skipped: s.skipped.total(),
                }
            }
            Reader::V3(r) => {
                let s = r.stats();
                RecordingCounts {
                    bytes_read: s.bytes_read,
                    events: s.dvs_events,
                    frames: s.frames,
                    imu_samples: s.imu_samples,
                    special_events: s.special_events,
                    skipped: s.skipped_total(),
                }
            }
            Reader::V4(r) => {
                let s = r.stats();
                RecordingCounts {
                    bytes_read: s.bytes_read,
                    events: s.dvs_events,
                    frames: s.frames,
                    imu_samples: s.imu_samples,
                    special_events: s.triggers,
                    skipped: s.skipped_total(),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use predator_messages::DvsEvent;

    #[test]
    fn the_format_is_told_by_the_first_line() {
        let dir = std::env::temp_dir().join(format!("predator-recording-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let v2 = dir.join("a.aedat");
        let mut w = crate::aedat2::Aedat2Writer::new(File::create(&v2).unwrap()).unwrap();
        w.write_events(&[DvsEvent::new(5, 1, 2, true), DvsEvent::new(9, 3, 4, false)])
            .unwrap();
        w.finish().unwrap();
        let mut r = Recording::open(&v2).unwrap();
        assert_eq!((r.format(), r.size()), ("AEDAT 2.0 (jAER)", (240, 180)));
        let mut p = Packet::default();
        let mut n = 0;
        while r.next_packet(&mut p).unwrap() {
            n += p.events.len();
        }
        assert_eq!((n, r.counts().events), (2, 2));

        let junk = dir.join("b.aedat");
        std::fs::write(&junk, b"hello world, not a recording").unwrap();
        let e = Recording::open(&junk).err().unwrap();
        assert!(matches!(e, RecordingError::UnknownFormat { .. }), "{e}");
        assert!(e.to_string().contains("b.aedat"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
