//! The simulator's true prey distances beside a TargetLabeler file: `<stem>-distances.txt`.
//!
//! A TargetLabeler box says where the prey is in the image, not how far away it is, and a box
//! clipped by the image border (a prey close and to one side) looks smaller than the prey is.
//! `predator sim record` knows the distance, so it writes it beside the labels, one line per
//! label at the label's timestamp: `timestamp distance_m` (µs, metres from the camera to the
//! prey's centre; `nan` when the label has no target). `predator dataset build` can then size
//! the classes by distance, as the oracle does. Real recordings have no such file.
//!
//! ```
//! use predator_sensor::distances::{parse_distances, write_distances};
//!
//! let mut out = Vec::new();
//! write_distances(&mut out, &[(1000, 1.25), (2000, f32::NAN)]).unwrap();
//! let d = parse_distances(&out[..]).unwrap();
//! assert_eq!(d.at(1000), Some(1.25));
//! assert!(d.at(2000).unwrap().is_nan()); // a label without a target
//! assert_eq!(d.at(1500), None); // no label at that time
//! ```

use std::io::{self, BufReader, Read, Write};

use crate::io::{read_bounded_line, BoundedLine};

/// First line of a distances file.
pub const MAGIC: &str = "#!PredatorDistances-1";
/// Longest line accepted, in bytes.
pub const MAX_LINE: usize = 1024;

/// Why a distances file could not be read. Line numbers start at 1.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DistanceError {
    /// Reading failed.
    #[error("I/O error reading line {line} of the distances file")]
    Io {
        /// The line being read.
        line: usize,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// A line that is not `timestamp distance_m`.
    #[error(
        "line {line} of the distances file is {text:?}, not `timestamp distance_m` (an integer \
         and a distance in metres, >= 0, or nan)"
    )]
    BadLine {
        /// The line.
        line: usize,
        /// What it holds (up to 80 bytes).
        text: String,
    },
    /// A line longer than [`MAX_LINE`].
    #[error("line {line} of the distances file is longer than {MAX_LINE} bytes")]
    LineTooLong {
        /// The line.
        line: usize,
    },
}

/// The distances of a file, by timestamp.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Distances {
    /// `(timestamp µs, distance m)`, sorted by time (file order among equal times).
    rows: Vec<(i64, f32)>,
}

impl Distances {
    /// The distance written for the label at exactly `t_us` (the last one of the file among
    /// equal times; NaN: no target), or `None` when no line has that timestamp.
    pub fn at(&self, t_us: i64) -> Option<f32> {
        let end = self.rows.partition_point(|&(t, _)| t <= t_us);
        let &(t, d) = self.rows.get(end.checked_sub(1)?)?;
        (t == t_us).then_some(d)
    }

    /// Every `(timestamp µs, distance m)`, in time order.
    pub fn rows(&self) -> &[(i64, f32)] {
        &self.rows
    }

    /// Number of lines.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

/// Parses a distances file (`#` lines and blank lines are skipped anywhere).
pub fn parse_distances<R: Read>(reader: R) -> Result<Distances, DistanceError> {
    let mut reader = BufReader::new(reader);
    let mut rows = Vec::new();
    let mut buf = Vec::new();
    for line in 1.. {
        match read_bounded_line(&mut reader, &mut buf, MAX_LINE)
            .map_err(|source| DistanceError::Io { line, source })?
        {
            BoundedLine::End => break,
            BoundedLine::TooLong => return Err(DistanceError::LineTooLong { line }),
            BoundedLine::Text => {}
        }
        let text = buf.trim_ascii();
        if text.is_empty() || text.starts_with(b"#") {
            continue;
        }
        rows.push(parse_row(text).ok_or_else(|| DistanceError::BadLine {
            line,
            text: String::from_utf8_lossy(&text[..text.len().min(80)]).into_owned(),
        })?);
    }
    rows.sort_by_key(|&(t, _)| t);
    Ok(Distances { rows })
}

/// `timestamp distance_m`, or `None`.
fn parse_row(text: &[u8]) -> Option<(i64, f32)> {
    let text = std::str::from_utf8(text).ok()?;
    let mut tokens = text.split_ascii_whitespace();
    let t = tokens.next()?.parse().ok()?;
    let d: f32 = tokens.next()?.parse().ok()?;
    let valid = d.is_nan() || (d.is_finite() && d >= 0.0);
    (tokens.next().is_none() && valid).then_some((t, d))
}

/// Writes `rows` (`(timestamp µs, distance m)`, NaN for no target) as a distances file, in the
/// order given, millimetre precision.
pub fn write_distances<W: Write>(writer: W, rows: &[(i64, f32)]) -> io::Result<()> {
    let mut out = io::BufWriter::new(writer);
    writeln!(out, "{MAGIC}")?;
    writeln!(
        out,
        "# true distance from the camera to the prey's centre at each label of the targets file"
    )?;
    writeln!(out, "# timestamp distance_m (nan: no target)")?;
    for &(t, d) in rows {
        if d.is_nan() {
            writeln!(out, "{t} nan")?;
        } else {
            writeln!(out, "{t} {d:.3}")?;
        }
    }
    out.flush()
}

/// The distances file beside `recording`, `<stem>-distances.txt` (whether or not it exists).
pub fn path_beside(recording: &std::path::Path) -> std::path::PathBuf {
    let stem = recording
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    recording.with_file_name(format!("{stem}-distances.txt"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_every_row_and_the_nan_of_no_target() {
        let rows = [(10, 0.5), (20, f32::NAN), (30, 12.345)];
        let mut out = Vec::new();
        write_distances(&mut out, &rows).unwrap();
        let d = parse_distances(&out[..]).unwrap();
        assert_eq!(d.len(), 3);
        assert_eq!(d.at(10), Some(0.5));
        assert!(d.at(20).unwrap().is_nan());
        assert_eq!(d.at(30), Some(12.345));
        assert_eq!(d.at(25), None);
        assert_eq!(d.at(5), None);
        assert_eq!(d.at(40), None);
    }

    #[test]
    fn out_of_order_lines_are_sorted_and_the_last_equal_time_wins() {
        let d = parse_distances(&b"# c\n\n30 3\n10 1\n30 4\n"[..]).unwrap();
        assert_eq!((d.at(10), d.at(30)), (Some(1.0), Some(4.0)));
    }

    #[test]
    fn bad_lines_name_their_line() {
        for (text, line) in [
            (&b"#!PredatorDistances-1\n10 1\n20\n"[..], 3),
            (b"10 -1\n", 1),
            (b"10 inf\n", 1),
            (b"x 1\n", 1),
            (b"10 1 2\n", 1),
        ] {
            match parse_distances(text) {
                Err(DistanceError::BadLine { line: l, .. }) => assert_eq!(l, line, "{text:?}"),
                other => panic!("{text:?}: {other:?}"),
            }
        }
        let long = format!("1 {}\n", "0".repeat(MAX_LINE + 5));
        assert!(matches!(
            parse_distances(long.as_bytes()),
            Err(DistanceError::LineTooLong { line: 1 })
        ));
    }

    #[test]
    fn the_file_sits_beside_the_recording() {
        assert_eq!(
            path_beside(std::path::Path::new("rec/sim-seed1.aedat")),
            std::path::Path::new("rec/sim-seed1-distances.txt")
        );
    }
}
