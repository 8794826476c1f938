//! Any recording, whatever its format: AEDAT 2.0 (jAER), 3.1 (cAER) or 4.0 (DV), told apart by
//! the first line of the file, read packet by packet into the same [`Packet`].

use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use crate::aedat2::{Aedat2Error, Aedat2Reader};
use crate::aedat3::{Aedat3Error, Aedat3Reader};
use crate::aedat4::{Aedat4Error, Aedat4Reader, ParallelOptions, StreamKind};
use crate::io::read_full;
use crate::packet::Packet;

/// Events per packet asked of the AEDAT 2.0 reader (the other formats have packets of their own).
const PACKET_EVENTS: usize = 8192;

/// A recording that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file cannot be opened or read.
    #[error("{path}: {source}")]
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
    #[error("{path}: {source}")]
    Aedat2 {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Aedat2Error,
    },
    /// AEDAT 3.1 decoding failed.
    #[error("{path}: {source}")]
    Aedat3 {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Aedat3Error,
    },
    /// AEDAT 4.0 decoding failed.
    #[error("{path}: {source}")]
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
    /// Invalid words, events, frames or packets skipped (counted, not fatal).
    pub skipped: u64,
}

/// An open recording.
pub struct Recording {
    path: PathBuf,
    reader: Reader,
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
                Aedat2Reader::new(file)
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
        })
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

    /// Decodes the next packet into `out` (cleared first); false at the end.
    pub fn next_packet(&mut self, out: &mut Packet) -> Result<bool, RecordingError> {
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
    /// read up to its end, until `f` breaks or the recording ends (`Ok`), or the first error.
    ///
    /// AEDAT 4.0 packets are decoded on every core while the order is kept
    /// ([`Aedat4Reader::for_each_parallel`]); the other formats, on the calling thread. The
    /// recording is at its end afterwards.
    pub fn for_each_packet<F>(&mut self, mut f: F) -> Result<(), RecordingError>
    where
        F: FnMut(&Packet, u64) -> ControlFlow<()>,
    {
        if let Reader::V4(r) = &mut self.reader {
            let path = &self.path;
            return r
                .for_each_parallel(ParallelOptions::default(), |info, packet| {
                    f(packet, info.offset + 8 + u64::from(info.size))
                })
                .map_err(|source| RecordingError::Aedat4 {
                    path: path.clone(),
                    source,
                });
        }
        let mut packet = Packet::default();
        while self.next_packet(&mut packet)? {
            if f(&packet, self.counts().bytes_read).is_break() {
                break;
            }
        }
        Ok(())
    }

    /// What was read so far.
    pub fn counts(&self) -> RecordingCounts {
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
