//! Ground-truth prey locations: jAER TargetLabeler files.
//!
//! A v2.0 file starts with `#!TargetLocations-2.0`, has `#` comment lines, and one label per
//! line: `frameNumber timestamp x y targetTypeID width height` (integers, separated by blanks).
//! Older files have 5 columns (no width and height) or 4 (no target type either); jAER reads any
//! of 4 to 7 columns, taking the missing ones as type 0 and sizes of `2 * targetRadius`, and so
//! does [`parse_labels_with`] (the radius is [`LabelOptions::target_radius`], jAER's default
//! 10). `x`, `y` is the target centre in jAER pixels (origin lower-left); `x = -1` or `y = -1`
//! means "labelled: no target" (jAER writes `-1` in all five columns then). Timestamps are the
//! recording's µs, taken as written (no unwrapping).
//!
//! Unlike jAER, which reads `#` lines only at the start and reads the `-1` of a no-target line's
//! other columns as `1` (its pattern has no sign), this parser accepts comment and blank lines
//! anywhere and reads signed numbers.
//!
//! A label stays valid for [`LabelOptions::validity_us`] after its time (jAER's
//! `maxTimeLastTargetLocationValidUs`, default 50 ms): [`Labels::at`] gives the newest label at
//! or before a time if it is still valid, by binary search.
//!
//! ```
//! use predator_sensor::labels::{parse_labels, write_labels};
//!
//! let text = "#!TargetLocations-2.0\n# comment\n3 1000 120 90 0 30 20\n4 2000 -1 -1 -1 -1 -1\n";
//! let labels = parse_labels(text.as_bytes()).unwrap();
//! assert_eq!(labels.at(1500).unwrap().target.unwrap().x, 120);
//! assert!(labels.at(2500).unwrap().target.is_none()); // labelled: no target
//! assert!(labels.at(60_000).is_none()); // more than 50 ms after the last label
//!
//! let mut out = Vec::new();
//! write_labels(&mut out, labels.labels()).unwrap();
//! assert_eq!(parse_labels(&out[..]).unwrap().labels(), labels.labels());
//! ```

use std::io::{self, BufReader, Read, Write};

use crate::io::{read_bounded_line, BoundedLine};

/// jAER's default `targetRadius`: missing sizes are twice this.
pub const DEFAULT_TARGET_RADIUS: i32 = 10;
/// jAER's default `maxTimeLastTargetLocationValidUs`.
pub const DEFAULT_VALIDITY_US: i64 = 50_000;
/// Longest line accepted, in bytes.
pub const MAX_LABEL_LINE: usize = 64 * 1024;

/// The magic of a v2.0 file, before its version.
const MAGIC: &str = "#!TargetLocations-";
/// The columns of a v2.0 line.
const COLUMNS: [&str; 7] = [
    "frameNumber",
    "timestamp",
    "x",
    "y",
    "targetTypeID",
    "width",
    "height",
];

/// A labelled target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Target {
    /// Centre column in jAER pixels.
    pub x: i32,
    /// Centre row in jAER pixels (0 at the bottom).
    pub y: i32,
    /// The `targetTypeID` column (0 when absent).
    pub type_id: i32,
    /// Width of the target box in pixels.
    pub width: i32,
    /// Height of the target box in pixels.
    pub height: i32,
}

/// One line of a labels file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Label {
    /// The `frameNumber` column.
    pub frame: i64,
    /// The recording's timestamp in µs.
    pub t_us: i64,
    /// The target, or `None` for "labelled: no target".
    pub target: Option<Target>,
}

/// Settings of the parser.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LabelOptions {
    /// Missing widths and heights are `2 * target_radius`.
    pub target_radius: i32,
    /// How long a label stays valid after its time, in µs.
    pub validity_us: i64,
}

impl Default for LabelOptions {
    fn default() -> Self {
        Self {
            target_radius: DEFAULT_TARGET_RADIUS,
            validity_us: DEFAULT_VALIDITY_US,
        }
    }
}

/// Why a labels file could not be read. Line numbers start at 1.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LabelError {
    /// Reading failed.
    #[error("I/O error reading line {line} of the labels file")]
    Io {
        /// The line being read.
        line: usize,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// A label line without 4 to 7 columns.
    #[error("line {line} of the labels file has {found} columns, not 4 to 7")]
    Columns {
        /// The line.
        line: usize,
        /// How many it has.
        found: usize,
    },
    /// A column that is not an integer in range.
    #[error("line {line} of the labels file: {column} {token:?} is not an integer in range")]
    BadNumber {
        /// The line.
        line: usize,
        /// The column's name (`"timestamp"`, `"x"`, ...).
        column: &'static str,
        /// The text found.
        token: String,
    },
    /// A line longer than [`MAX_LABEL_LINE`].
    #[error("line {line} of the labels file is longer than {limit} bytes")]
    LineTooLong {
        /// The line.
        line: usize,
        /// The limit.
        limit: usize,
    },
}

impl LabelError {
    /// The line the error refers to.
    pub fn line(&self) -> usize {
        match self {
            Self::Io { line, .. }
            | Self::Columns { line, .. }
            | Self::BadNumber { line, .. }
            | Self::LineTooLong { line, .. } => *line,
        }
    }
}

/// The labels of a file, in time order, with their validity window.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Labels {
    labels: Vec<Label>,
    validity_us: i64,
    version: Option<String>,
}

impl Labels {
    /// Labels from a list (sorted by time here, keeping the order of equal times), valid for
    /// `validity_us` after their time.
    pub fn new(mut labels: Vec<Label>, validity_us: i64) -> Self {
        labels.sort_by_key(|label| label.t_us);
        Self {
            labels,
            validity_us,
            version: None,
        }
    }

    /// All labels, in time order (file order among equal times).
    pub fn labels(&self) -> &[Label] {
        &self.labels
    }

    /// Number of labels.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The version of the `#!TargetLocations-` line (`"2.0"`), if the file has one.
    pub fn version(&self) -> Option<&str> {
        self.version.as_deref()
    }

    /// How long a label stays valid after its time, in µs.
    pub fn validity_us(&self) -> i64 {
        self.validity_us
    }

    /// Changes how long a label stays valid.
    pub fn set_validity_us(&mut self, validity_us: i64) {
        self.validity_us = validity_us;
    }

    /// Index past the newest label at or before `t_us` that is still valid at `t_us`.
    fn valid_end(&self, t_us: i64) -> Option<usize> {
        let end = self.labels.partition_point(|label| label.t_us <= t_us);
        let newest = self.labels.get(end.checked_sub(1)?)?;
        (i128::from(t_us) - i128::from(newest.t_us) <= i128::from(self.validity_us)).then_some(end)
    }

    /// The label valid at `t_us`: the newest at or before it (the last in the file among equal
    /// times), if `t_us` is at most [`Self::validity_us`] after it. `Some` with `target: None`
    /// means "labelled: no target"; `None` means "not labelled here".
    pub fn at(&self, t_us: i64) -> Option<&Label> {
        self.labels.get(self.valid_end(t_us)? - 1)
    }

    /// All labels sharing the time of [`Self::at`] (jAER allows several targets at one time).
    pub fn simultaneous_at(&self, t_us: i64) -> &[Label] {
        let Some(end) = self.valid_end(t_us) else {
            return &[];
        };
        let newest = self.labels[end - 1].t_us;
        let start = self.labels.partition_point(|label| label.t_us < newest);
        &self.labels[start..end]
    }
}

/// Parses a labels file with the default options (radius 10, validity 50 ms).
pub fn parse_labels<R: Read>(reader: R) -> Result<Labels, LabelError> {
    parse_labels_with(reader, &LabelOptions::default())
}

/// Parses one column.
fn number<T: std::str::FromStr>(token: &[u8], line: usize, column: usize) -> Result<T, LabelError> {
    std::str::from_utf8(token)
        .ok()
        .and_then(|text| text.parse().ok())
        .ok_or_else(|| LabelError::BadNumber {
            line,
            column: COLUMNS[column],
            token: String::from_utf8_lossy(token).into_owned(),
        })
}

/// Parses one label line of `tokens`.
fn parse_line(tokens: &[&[u8]], line: usize, default_size: i32) -> Result<Label, LabelError> {
    if !(4..=7).contains(&tokens.len()) {
        return Err(LabelError::Columns {
            line,
            found: tokens.len(),
        });
    }
    let int = |column: usize, default: i32| match tokens.get(column) {
        Some(token) => number::<i32>(token, line, column),
        None => Ok(default),
    };
    let frame = number::<i64>(tokens[0], line, 0)?;
    let t_us = number::<i64>(tokens[1], line, 1)?;
    let (x, y) = (int(2, 0)?, int(3, 0)?);
    let (type_id, width, height) = (int(4, 0)?, int(5, default_size)?, int(6, default_size)?);
    let target = (x != -1 && y != -1).then_some(Target {
        x,
        y,
        type_id,
        width,
        height,
    });
    Ok(Label {
        frame,
        t_us,
        target,
    })
}

/// Parses a labels file (any of the formats above); errors name the line.
pub fn parse_labels_with<R: Read>(reader: R, options: &LabelOptions) -> Result<Labels, LabelError> {
    let mut reader = BufReader::new(reader);
    let default_size = options.target_radius.saturating_mul(2);
    let mut labels = Vec::new();
    let mut version = None;
    let mut buf = Vec::new();
    for line in 1.. {
        match read_bounded_line(&mut reader, &mut buf, MAX_LABEL_LINE)
            .map_err(|source| LabelError::Io { line, source })?
        {
            BoundedLine::End => break,
            BoundedLine::TooLong => {
                return Err(LabelError::LineTooLong {
                    line,
                    limit: MAX_LABEL_LINE,
                })
            }
            BoundedLine::Text => {}
        }
        let text = buf.trim_ascii();
        if text.is_empty() {
            continue;
        }
        if text.starts_with(b"#") {
            if let (None, Some(rest)) = (&version, text.strip_prefix(MAGIC.as_bytes())) {
                version = Some(String::from_utf8_lossy(rest).trim().to_owned());
            }
            continue;
        }
        let tokens: Vec<&[u8]> = text
            .split(u8::is_ascii_whitespace)
            .filter(|t| !t.is_empty())
            .collect();
        labels.push(parse_line(&tokens, line, default_size)?);
    }
    let mut labels = Labels::new(labels, options.validity_us);
    labels.version = version;
    Ok(labels)
}

/// Writes `labels` as a v2.0 file, one line each in the order given, `\n` line ends, as jAER
/// does. A no-target label is written as `-1` in the last five columns. (A target with `x` or
/// `y` of -1 reads back as no target.)
pub fn write_labels<W: Write>(writer: W, labels: &[Label]) -> io::Result<()> {
    let mut out = io::BufWriter::new(writer);
    writeln!(out, "{MAGIC}2.0")?;
    writeln!(out, "# target locations")?;
    writeln!(out, "# {}", COLUMNS.join(" "))?;
    for label in labels {
        match label.target {
            Some(Target {
                x,
                y,
                type_id,
                width,
                height,
            }) => writeln!(
                out,
                "{} {} {x} {y} {type_id} {width} {height}",
                label.frame, label.t_us
            )?,
            None => writeln!(out, "{} {} -1 -1 -1 -1 -1", label.frame, label.t_us)?,
        }
    }
    out.flush()
}

/// The TargetLabeler file PRED18 ships beside `recording`: `<stem>-targets.txt`, or
/// `<stem>-targets-resized-targets.txt`, when one exists.
pub fn beside(recording: &std::path::Path) -> Option<std::path::PathBuf> {
    let stem = recording.file_stem()?.to_string_lossy().into_owned();
    let dir = recording.parent().unwrap_or(std::path::Path::new("."));
    [
        format!("{stem}-targets.txt"),
        format!("{stem}-targets-resized-targets.txt"),
    ]
    .into_iter()
    .map(|name| dir.join(name))
    .find(|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label(frame: i64, t_us: i64, target: Option<[i32; 5]>) -> Label {
        let target = target.map(|[x, y, type_id, width, height]| Target {
            x,
            y,
            type_id,
            width,
            height,
        });
        Label {
            frame,
            t_us,
            target,
        }
    }

    fn error_of(text: &[u8]) -> (usize, String) {
        let err = parse_labels(text).unwrap_err();
        (err.line(), format!("{err:?}"))
    }

    #[test]
    fn seven_column_v2_file_with_comments() {
        let text = "#!TargetLocations-2.0\r\n# target locations\r\n# written today\r\n\
                    # frameNumber timestamp x y targetTypeID width height\r\n\
                    10 1000 120 90 0 30 20\r\n\r\n# a comment in the middle\r\n\
                    11 2000 -1 -1 -1 -1 -1\r\n12\t3000  5 6 2 7 8";
        let labels = parse_labels(text.as_bytes()).unwrap();
        assert_eq!(labels.version(), Some("2.0"));
        let expected = [
            label(10, 1000, Some([120, 90, 0, 30, 20])),
            label(11, 2000, None),
            label(12, 3000, Some([5, 6, 2, 7, 8])),
        ];
        assert_eq!(labels.labels(), expected);
    }

    #[test]
    fn older_formats_default_sizes_to_twice_the_radius() {
        let text = "1 100 10 20 3\n2 200 30 40\n3 300 50 60 1 9\n";
        let labels = parse_labels(text.as_bytes()).unwrap();
        assert_eq!(labels.version(), None);
        let expected = [
            label(1, 100, Some([10, 20, 3, 20, 20])),
            label(2, 200, Some([30, 40, 0, 20, 20])),
            label(3, 300, Some([50, 60, 1, 9, 20])),
        ];
        assert_eq!(labels.labels(), expected);
        let options = LabelOptions {
            target_radius: 4,
            ..LabelOptions::default()
        };
        let labels = parse_labels_with("1 100 10 20\n".as_bytes(), &options).unwrap();
        assert_eq!(labels.labels(), [label(1, 100, Some([10, 20, 0, 8, 8]))]);
        // A single -1 coordinate already means no target, as in jAER.
        let labels = parse_labels("1 100 -1 20\n".as_bytes()).unwrap();
        assert_eq!(labels.labels(), [label(1, 100, None)]);
    }

    #[test]
    fn bad_lines_name_their_line_number() {
        let (line, err) = error_of(b"# ok\n1 100 10 20\n1 2 3\n");
        assert_eq!((line, err.as_str()), (3, "Columns { line: 3, found: 3 }"));
        let (line, err) = error_of(b"1 100 10 20 0 1 2 3\n");
        assert_eq!((line, err.as_str()), (1, "Columns { line: 1, found: 8 }"));
        let (line, err) = error_of(b"\n\n1 1e3 10 20\n");
        assert_eq!(
            (line, err.as_str()),
            (
                3,
                r#"BadNumber { line: 3, column: "timestamp", token: "1e3" }"#
            )
        );
        let (_, err) = error_of(b"1 100 10 99999999999\n");
        assert!(err.contains(r#"column: "y""#), "{err}");
        let (_, err) = error_of(b"1 100 \xff 2\n");
        assert!(err.contains(r#"column: "x""#), "{err}");
        let (line, err) = error_of(&[b'1'; MAX_LABEL_LINE + 10]);
        assert_eq!(
            (line, err.as_str()),
            (1, "LineTooLong { line: 1, limit: 65536 }")
        );
        let err = parse_labels("\n\n1 1e3 10 20\n".as_bytes()).unwrap_err();
        assert!(err.to_string().contains("line 3"), "{err}");
    }

    #[test]
    fn at_gives_the_newest_label_within_its_validity() {
        let text = "1 1000 10 10 0 5 5\n2 2000 20 20 0 5 5\n3 2000 30 30 0 5 5\n\
                    4 100000 -1 -1 -1 -1 -1\n";
        let mut labels = parse_labels(text.as_bytes()).unwrap();
        let frame_at = |labels: &Labels, t| labels.at(t).map(|l| l.frame);
        assert_eq!(frame_at(&labels, 999), None);
        assert_eq!(frame_at(&labels, 1000), Some(1));
        assert_eq!(frame_at(&labels, 1999), Some(1));
        assert_eq!(frame_at(&labels, 2000), Some(3), "the last of equal times");
        assert_eq!(labels.simultaneous_at(2500).len(), 2);
        assert_eq!(
            frame_at(&labels, 52_000),
            Some(3),
            "valid for 50 ms inclusive"
        );
        assert_eq!(frame_at(&labels, 52_001), None);
        assert!(labels.simultaneous_at(52_001).is_empty());
        assert_eq!(
            labels.at(100_000).unwrap().target,
            None,
            "labelled: no target"
        );
        assert_eq!(frame_at(&labels, i64::MAX), None);
        labels.set_validity_us(1_000_000);
        assert_eq!(frame_at(&labels, 52_001), Some(3));
        assert_eq!((labels.validity_us(), labels.len()), (1_000_000, 4));
    }

    #[test]
    fn unsorted_labels_are_sorted_by_time() {
        let labels = parse_labels("2 300 1 1\n1 100 1 1\n3 200 1 1\n".as_bytes()).unwrap();
        let frames: Vec<_> = labels.labels().iter().map(|l| l.frame).collect();
        assert_eq!(frames, [1, 3, 2]);
        assert_eq!(labels.at(250).unwrap().frame, 3);
    }

    #[test]
    fn writer_round_trips() {
        let list = vec![
            label(-1, -5, Some([0, 0, 0, 0, 0])),
            label(7, 10, None),
            label(8, 10, Some([239, 179, 2, 40, 30])),
            label(9, i64::from(i32::MAX) + 1, Some([-7, 3, 1, 1, 1])),
        ];
        let mut out = Vec::new();
        write_labels(&mut out, &list).unwrap();
        let text = String::from_utf8(out.clone()).unwrap();
        assert!(text.starts_with("#!TargetLocations-2.0\n"), "{text}");
        assert!(text.contains("\n7 10 -1 -1 -1 -1 -1\n"), "{text}");
        let back = parse_labels(&out[..]).unwrap();
        assert_eq!(back.labels(), list);
        assert_eq!(back.version(), Some("2.0"));
    }
}
