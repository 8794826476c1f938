//! The ASCII header of an AEDAT 3.1 file: its lines, its end, and the camera it names.
//!
//! The rules are in the [module documentation](super).

use std::io::{BufRead, Read};

use super::error::Aedat3Error;

/// Longest header the reader accepts, in bytes.
pub const MAX_HEADER_BYTES: u64 = 4 * 1024 * 1024;

/// The magic of every AEDAT file.
const MAGIC: &[u8] = b"#!AER-DAT";
/// The line that ends the header (compared without its line end).
const END_OF_HEADER: &[u8] = b"#!END-HEADER";

/// What the header of an AEDAT 3.1 file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Aedat3Header {
    /// The version after `#!AER-DAT`, e.g. `"3.1"`.
    pub version: String,
    /// The `#Format:` text (`"RAW"`; empty when there is no such line).
    pub format: String,
    /// The `#Source ID: NAME` lines, in order.
    pub sources: Vec<(i16, String)>,
    /// The `#Start-Time:` text, if there is one.
    pub start_time: Option<String>,
    /// Sensor width in pixels, of the size override or the first source of known size.
    pub width: u16,
    /// Sensor height in pixels.
    pub height: u16,
    /// Byte offset of the first packet (the length of the header).
    pub body_offset: u64,
}

/// The DVS size of a cAER camera name (`DAVIS240C`, `DAVIS346B`, ...), when known.
pub fn camera_size(name: &str) -> Option<(u16, u16)> {
    let name = name.trim().to_ascii_uppercase();
    const SIZES: [(&str, (u16, u16)); 6] = [
        ("DAVIS240", (240, 180)),
        ("DAVIS346", (346, 260)),
        ("DAVIS640", (640, 480)),
        ("DAVIS208", (208, 192)),
        ("DAVIS128", (128, 128)),
        ("DVS128", (128, 128)),
    ];
    SIZES
        .iter()
        .find(|(prefix, _)| name.starts_with(prefix))
        .map(|&(_, size)| size)
}

/// Reads one line (through its `\n`) into `line`, reading at most `room` bytes; false at the
/// end of the input.
fn read_line<R: BufRead>(
    input: &mut R,
    room: u64,
    line: &mut Vec<u8>,
    offset: u64,
) -> Result<bool, Aedat3Error> {
    line.clear();
    input
        .by_ref()
        .take(room)
        .read_until(b'\n', line)
        .map(|n| n > 0)
        .map_err(|source| Aedat3Error::Io { offset, source })
}

/// `line` without its line end.
fn text(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    line.strip_suffix(b"\r").unwrap_or(line)
}

/// Parses the header, leaving `input` at the first packet; `size` overrides the sensor size.
pub(crate) fn parse_header<R: BufRead>(
    input: &mut R,
    size: Option<(u16, u16)>,
) -> Result<Aedat3Header, Aedat3Error> {
    let mut line = Vec::new();
    read_line(input, 64, &mut line, 0)?;
    let magic_line = b"#!AER-DAT3.1\r\n";
    if !line.starts_with(MAGIC) || !line.ends_with(b"\n") {
        if magic_line.starts_with(&line) {
            return Err(Aedat3Error::Truncated {
                offset: 0,
                packet: None,
                what: "magic line",
                needed: magic_line.len() as u64,
                available: line.len() as u64,
            });
        }
        line.truncate(16);
        return Err(Aedat3Error::NotAedat3 {
            offset: 0,
            first_bytes: line,
        });
    }
    let version = String::from_utf8_lossy(text(&line[MAGIC.len()..]))
        .trim()
        .to_owned();
    if !version.starts_with("3.") {
        return Err(Aedat3Error::UnsupportedVersion { offset: 0, version });
    }
    let mut header = Aedat3Header {
        version,
        format: String::new(),
        sources: Vec::new(),
        start_time: None,
        width: 0,
        height: 0,
        body_offset: 0,
    };
    let mut offset = line.len() as u64;
    loop {
        let room = MAX_HEADER_BYTES.saturating_sub(offset);
        let more = read_line(input, room + 1, &mut line, offset)?;
        if !more || !line.ends_with(b"\n") {
            if offset + line.len() as u64 > MAX_HEADER_BYTES {
                return Err(Aedat3Error::HeaderTooLong {
                    offset,
                    limit: MAX_HEADER_BYTES,
                });
            }
            return Err(Aedat3Error::Truncated {
                offset,
                packet: None,
                what: "header (no #!END-HEADER line)",
                needed: line.len() as u64 + 1,
                available: line.len() as u64,
            });
        }
        let line_offset = offset;
        offset += line.len() as u64;
        let text = text(&line);
        if text == END_OF_HEADER {
            break;
        }
        if !text.starts_with(b"#") {
            return Err(Aedat3Error::InvalidHeaderLine {
                offset: line_offset,
            });
        }
        let text = String::from_utf8_lossy(&text[1..]);
        if let Some(format) = text.strip_prefix("Format:") {
            let format = format.trim().to_owned();
            if format != "RAW" {
                return Err(Aedat3Error::UnsupportedFormat {
                    offset: line_offset,
                    format,
                });
            }
            header.format = format;
        } else if let Some(time) = text.strip_prefix("Start-Time:") {
            header.start_time = Some(time.trim().to_owned());
        } else if let Some((id, name)) = text
            .strip_prefix("Source ")
            .and_then(|rest| rest.split_once(':'))
        {
            if let Ok(id) = id.trim().parse() {
                header.sources.push((id, name.trim().to_owned()));
            }
        }
    }
    header.body_offset = offset;
    let (width, height) = size
        .or_else(|| {
            header
                .sources
                .iter()
                .find_map(|(_, name)| camera_size(name))
        })
        .ok_or(Aedat3Error::MissingSize { offset })?;
    header.width = width;
    header.height = height;
    Ok(header)
}
