//! The ASCII header of an AEDAT 2.0 file: its lines, its end, and the chip it names.
//!
//! The rules are in the [module documentation](super).

use std::io::Read;

use super::error::Aedat2Error;
use super::input::Input;
use super::lines::{scan_line, Line};

/// Longest header the reader accepts, in bytes (jAER's are about 200 kB).
pub const MAX_HEADER_BYTES: u64 = 4 * 1024 * 1024;
/// Longest header line the reader accepts, in bytes, not counting the line end (a jAER
/// preference value is at most 8192 characters, XML-escaped).
pub const MAX_HEADER_LINE: usize = 256 * 1024;

/// The magic of every AEDAT file.
const MAGIC: &[u8] = b"#!AER-DAT";
/// The line jAER writes last in its headers since November 2016 (compared without case).
const END_OF_HEADER: &str = "End Of ASCII Header";
/// Class name of the chip the writer names.
pub(crate) const DAVIS240C_CLASS: &str = "eu.seebetter.ini.chips.davis.DAVIS240C";
/// Class name of the DAVIS346 the writer names.
pub(crate) const DAVIS346B_CLASS: &str = "eu.seebetter.ini.chips.davis.Davis346B";

/// A camera whose AEDAT 2.0 address words this module decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Chip {
    /// DAVIS240 (A, B, C): 240x180 pixels.
    Davis240,
    /// DAVIS346 (all variants): 346x260 pixels.
    Davis346,
}

impl Chip {
    /// Width of the pixel array.
    pub fn width(self) -> u16 {
        match self {
            Self::Davis240 => 240,
            Self::Davis346 => 346,
        }
    }

    /// Height of the pixel array.
    pub fn height(self) -> u16 {
        match self {
            Self::Davis240 => 180,
            Self::Davis346 => 260,
        }
    }

    /// The chip named by a jAER AEChip class name (`eu.seebetter.ini.chips.davis.DAVIS240C`,
    /// or just `DAVIS240C`), or why it is not supported.
    pub fn from_class_name(name: &str) -> Result<Self, &'static str> {
        let simple = name
            .trim()
            .rsplit('.')
            .next()
            .unwrap_or_default()
            .to_ascii_lowercase();
        if simple.starts_with("davis240") {
            Ok(Self::Davis240)
        } else if simple.starts_with("davis346") {
            Ok(Self::Davis346)
        } else if simple.starts_with("dvs128") || simple.starts_with("tmpdiff128") {
            Err(
                "DVS128 recordings use another address layout (x, y and polarity in the low 15 \
                 bits), which this reader does not decode",
            )
        } else {
            Err("only DAVIS240 (240x180) and DAVIS346 (346x260) recordings are supported")
        }
    }

    /// The jAER class name the writer puts in its AEChip line.
    pub fn class_name(self) -> &'static str {
        match self {
            Self::Davis240 => DAVIS240C_CLASS,
            Self::Davis346 => DAVIS346B_CLASS,
        }
    }
}

/// How the APS exposure of a frame starts, which decides [`predator_messages::ApsFrame`]'s
/// `exposure_start_t_us`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum ShutterMode {
    /// All pixels expose together: the exposure starts at the reset read of the last pixel.
    /// The DAVIS240C default.
    #[default]
    Global,
    /// Pixels expose column by column: the exposure starts with the frame (the reset read of the
    /// first pixel).
    Rolling,
}

/// What the header of an AEDAT 2.0 file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Aedat2Header {
    /// The version after `#!AER-DAT`, e.g. `"2.0"`.
    pub version: String,
    /// The chip class name of the `# AEChip:` line (empty when there is none and the chip was
    /// set by [`super::Aedat2Options::chip`]).
    pub chip_name: String,
    /// The chip the body is decoded for.
    pub chip: Chip,
    /// Sensor width in pixels.
    pub width: u16,
    /// Sensor height in pixels.
    pub height: u16,
    /// Number of header lines, the magic line and the end line included.
    pub lines: usize,
    /// Byte offset of the body (the length of the header).
    pub body_offset: u64,
    /// True when the header ended with `#End Of ASCII Header`.
    pub has_end_line: bool,
    /// The shutter mode of an `APS.GlobalShutter` preference line, if the header has one.
    pub shutter: Option<ShutterMode>,
}

/// The value of attribute `name` in an XML element's text.
fn attribute<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let start = text.find(&format!(" {name}=\""))? + name.len() + 3;
    let len = text[start..].find('"')?;
    Some(&text[start..start + len])
}

/// The shutter mode a preference line `<entry key="DAVIS240C.APS.GlobalShutter" value="true"/>`
/// states, for the chip of simple class name `chip` (any chip when `None`: jAER's preferences
/// hold the keys of every chip of a package).
fn shutter_of(text: &[u8], chip: Option<&str>) -> Option<ShutterMode> {
    if !text.starts_with(b"<entry ") {
        return None;
    }
    let text = String::from_utf8_lossy(text);
    let key = attribute(&text, "key")?.to_ascii_lowercase();
    let ours = match chip {
        Some(chip) => key == format!("{}.aps.globalshutter", chip.to_ascii_lowercase()),
        None => key.ends_with(".aps.globalshutter"),
    };
    match attribute(&text, "value")? {
        "true" if ours => Some(ShutterMode::Global),
        "false" if ours => Some(ShutterMode::Rolling),
        _ => None,
    }
}

/// Parses the header, leaving `input` at the first byte of the body.
pub(crate) fn parse_header<R: Read>(
    input: &mut Input<R>,
    chip_override: Option<Chip>,
) -> Result<Aedat2Header, Aedat2Error> {
    let io = |offset| move |source| Aedat2Error::Io { offset, source };
    let have = input.fill(16).map_err(io(0))?;
    let start = input.available();
    if !start.starts_with(MAGIC) {
        return Err(Aedat2Error::NotAedat2 {
            offset: 0,
            first_bytes: start[..have.min(16)].to_vec(),
        });
    }
    let Line::Header { text_end, len, .. } = scan_line(input, false)? else {
        let first_bytes = input.available()[..have.min(16)].to_vec();
        return Err(Aedat2Error::NotAedat2 {
            offset: 0,
            first_bytes,
        });
    };
    let version = input
        .available()
        .get(MAGIC.len()..text_end)
        .unwrap_or_default();
    let version = String::from_utf8_lossy(version.trim_ascii()).into_owned();
    if !(version == "2" || version.starts_with("2.")) {
        return Err(Aedat2Error::UnsupportedVersion { offset: 0, version });
    }
    input.consume(len);

    let mut lines = 1;
    let mut chip_line: Option<(u64, String)> = None;
    let mut shutter = None;
    let mut has_end_line = false;
    // Dirty lines before this offset are confirmed header lines.
    let mut confirmed_until = 0;
    loop {
        let offset = input.offset();
        let have = input.fill(1).map_err(io(offset))?;
        if have == 0 || input.available()[0] != b'#' {
            break;
        }
        let (text_end, len) = match scan_line(input, offset < confirmed_until)? {
            Line::Header {
                text_end,
                len,
                confirmed,
            } => {
                confirmed_until = confirmed_until.max(offset + confirmed as u64);
                (text_end, len)
            }
            Line::Data => break,
            Line::TooLong | Line::NeedMore => {
                return Err(Aedat2Error::HeaderLineTooLong {
                    offset,
                    limit: MAX_HEADER_LINE,
                })
            }
        };
        if offset + len as u64 > MAX_HEADER_BYTES {
            return Err(Aedat2Error::HeaderTooLong {
                offset,
                limit: MAX_HEADER_BYTES,
            });
        }
        let text = input
            .available()
            .get(1..text_end)
            .unwrap_or_default()
            .trim_ascii();
        lines += 1;
        if text.eq_ignore_ascii_case(END_OF_HEADER.as_bytes()) {
            has_end_line = true;
            input.consume(len);
            break;
        }
        if chip_line.is_none() && text.len() >= 7 && text[..7].eq_ignore_ascii_case(b"AEChip:") {
            let name = String::from_utf8_lossy(text[7..].trim_ascii()).into_owned();
            chip_line = Some((offset, name));
        }
        let simple_name = chip_line
            .as_ref()
            .and_then(|(_, name)| name.rsplit('.').next());
        if let Some(mode) = shutter_of(text, simple_name) {
            shutter = Some(mode);
        }
        input.consume(len);
    }
    let body_offset = input.offset();
    let (chip_name, chip) = match (chip_override, chip_line) {
        (Some(chip), line) => (line.map(|(_, name)| name).unwrap_or_default(), chip),
        (None, Some((offset, name))) => match Chip::from_class_name(&name) {
            Ok(chip) => (name, chip),
            Err(reason) => {
                return Err(Aedat2Error::UnsupportedChip {
                    offset,
                    name,
                    reason,
                })
            }
        },
        (None, None) => {
            return Err(Aedat2Error::MissingChip {
                offset: body_offset,
            })
        }
    };
    Ok(Aedat2Header {
        version,
        chip_name,
        chip,
        width: chip.width(),
        height: chip.height(),
        lines,
        body_offset,
        has_end_line,
        shutter,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chips_from_class_names() {
        assert_eq!(
            Chip::from_class_name("eu.seebetter.ini.chips.davis.DAVIS240C"),
            Ok(Chip::Davis240)
        );
        assert_eq!(Chip::from_class_name(" DAVIS240B "), Ok(Chip::Davis240));
        assert_eq!(
            Chip::from_class_name("eu.seebetter.ini.chips.davis.Davis346cBSI"),
            Ok(Chip::Davis346)
        );
        assert_eq!(Chip::from_class_name("Davis346B"), Ok(Chip::Davis346));
        assert!(
            Chip::from_class_name("ch.unizh.ini.jaer.chip.retina.DVS128")
                .unwrap_err()
                .contains("DVS128")
        );
        assert!(Chip::from_class_name("Davis640").is_err());
        assert!(Chip::from_class_name("").is_err());
    }

    #[test]
    fn shutter_from_preference_lines() {
        let global = br#"<entry key="DAVIS240C.APS.GlobalShutter" value="true"/>"#;
        let rolling = br#"<entry key="DAVIS240C.APS.GlobalShutter" value="false"/>"#;
        let other = br#"<entry key="DAVIS240B.APS.GlobalShutter" value="false"/>"#;
        let chip = Some("DAVIS240C");
        assert_eq!(shutter_of(global, chip), Some(ShutterMode::Global));
        assert_eq!(shutter_of(rolling, chip), Some(ShutterMode::Rolling));
        assert_eq!(shutter_of(other, chip), None, "another chip's key");
        assert_eq!(shutter_of(other, None), Some(ShutterMode::Rolling));
        assert_eq!(shutter_of(br#"<entry key="x" value="true"/>"#, None), None);
        assert_eq!(
            shutter_of(br#"<entry key="A.APS.GlobalShutter" value="1"/>"#, None),
            None
        );
        assert_eq!(
            shutter_of(br#"<entry key="A.APS.GlobalShutter/>"#, None),
            None
        );
    }
}
