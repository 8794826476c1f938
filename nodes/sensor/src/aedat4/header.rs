//! The start of an AEDAT 4.0 file: magic line, IOHeader FlatBuffer and its stream XML.
//!
//! The layouts are in the [module documentation](super).

use std::io::Read;

use super::error::Aedat4Error;
use super::fb::{self, IoHeader};
use crate::io::{read_full, read_reusing};

/// The magic line of an AEDAT 4.0 file.
pub(crate) const MAGIC_LINE: &[u8] = b"#!AER-DAT4.0\r\n";
/// The part of the magic that every AEDAT version shares.
const MAGIC: &[u8] = b"#!AER-DAT";

/// How the packets of a file are compressed (the IOHeader's `compression`, one for all).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Compression {
    /// Stored as they are (0).
    None = 0,
    /// An LZ4 frame per packet (1).
    Lz4 = 1,
    /// An LZ4 frame per packet, compressed harder (2; decodes as [`Self::Lz4`]).
    Lz4High = 2,
    /// A Zstandard frame per packet (3).
    Zstd = 3,
    /// A Zstandard frame per packet, compressed harder (4; decodes as [`Self::Zstd`]).
    ZstdHigh = 4,
}

impl Compression {
    /// The compression of IOHeader value `value`, if it is one.
    pub fn from_value(value: i32) -> Option<Self> {
        Some(match value {
            0 => Self::None,
            1 => Self::Lz4,
            2 => Self::Lz4High,
            3 => Self::Zstd,
            4 => Self::ZstdHigh,
            _ => return None,
        })
    }
}

/// What a stream carries, from its `typeIdentifier`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum StreamKind {
    /// `EVTS`: DVS events.
    Events,
    /// `FRME`: APS (or other) frames, one per packet.
    Frames,
    /// `IMUS`: IMU samples.
    Imu,
    /// `TRIG`: triggers (external input and APS markers).
    Triggers,
    /// Anything else (`POSE`, `BBOX`, ...): its packets are counted and skipped.
    Other,
}

impl StreamKind {
    /// The kind of type identifier `id`.
    pub fn from_type_id(id: &str) -> Self {
        match id {
            "EVTS" => Self::Events,
            "FRME" => Self::Frames,
            "IMUS" => Self::Imu,
            "TRIG" => Self::Triggers,
            _ => Self::Other,
        }
    }
}

/// One stream the IOHeader's XML lists.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Aedat4Stream {
    /// The id its packets carry.
    pub id: i32,
    /// Its `typeIdentifier` (`EVTS`, `FRME`, `IMUS`, `TRIG`, ...; empty when missing).
    pub type_id: String,
    /// What the type identifier means.
    pub kind: StreamKind,
    /// Its `originalOutputName` (`events`, `frames`, ...; empty when missing).
    pub name: String,
    /// Its `info/source`: the camera (empty when missing).
    pub source: String,
    /// Its `info/sizeX` and `info/sizeY` in pixels, when both are there and in `1..=32767`.
    pub size: Option<(u16, u16)>,
}

/// What the start of an AEDAT 4.0 file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Aedat4Header {
    /// How the packets are compressed.
    pub compression: Compression,
    /// Byte offset of the file data table, which ends the packets; `None` when the writer did
    /// not finish the file (the packets go on to its end).
    pub data_table_position: Option<u64>,
    /// The streams, in the XML's order.
    pub streams: Vec<Aedat4Stream>,
    /// Byte offset of the first packet.
    pub body_offset: u64,
    /// The IOHeader's stream description XML as it is.
    pub info_xml: String,
}

impl Aedat4Header {
    /// The stream with id `id`.
    pub fn stream(&self, id: i32) -> Option<&Aedat4Stream> {
        self.streams.iter().find(|stream| stream.id == id)
    }

    /// The first stream of kind `kind`.
    pub fn first_of(&self, kind: StreamKind) -> Option<&Aedat4Stream> {
        self.streams.iter().find(|stream| stream.kind == kind)
    }
}

/// Reads the magic line, the IOHeader and its XML, leaving `input` at the first packet.
pub(crate) fn parse_header<R: Read>(
    input: &mut R,
    max_header_bytes: u64,
) -> Result<Aedat4Header, Aedat4Error> {
    let io = |offset| move |source| Aedat4Error::Io { offset, source };
    let mut magic = [0u8; MAGIC_LINE.len()];
    let got = read_full(input, &mut magic).map_err(io(0))?;
    let magic = &magic[..got];
    if magic != MAGIC_LINE {
        return Err(magic_error(magic));
    }
    parse_io_header(input, MAGIC_LINE.len() as u64, max_header_bytes)
}

/// Reads the size-prefixed IOHeader FlatBuffer and its XML that start at byte `offset` of the
/// input (after the magic line in a file; at 0 in a DV network stream, which has no magic
/// line), leaving `input` at the first packet.
pub(crate) fn parse_io_header<R: Read>(
    input: &mut R,
    offset: u64,
    max_header_bytes: u64,
) -> Result<Aedat4Header, Aedat4Error> {
    let io = |offset| move |source| Aedat4Error::Io { offset, source };
    let mut size = [0u8; 4];
    let got = read_full(input, &mut size).map_err(io(offset))?;
    if got < 4 {
        return Err(truncated(offset, "IOHeader size", 4, got));
    }
    let prefix = size;
    let size = u64::from(u32::from_le_bytes(size));
    let offset = offset + 4;
    if size > max_header_bytes {
        return Err(Aedat4Error::HeaderTooLarge {
            offset,
            size,
            limit: max_header_bytes,
        });
    }
    let mut bytes = Vec::new();
    // `size` is at most the limit, which is a u64 only for the config's sake.
    let want = usize::try_from(size).unwrap_or(usize::MAX);
    let got = read_reusing(input, want, &mut bytes).map_err(io(offset))? as u64;
    if got < size {
        return Err(truncated(offset, "IOHeader", size, got as usize));
    }
    // The size is the FlatBuffer's size prefix: its alignment counts from there.
    bytes.splice(0..0, prefix);
    let invalid = |reason: String| Aedat4Error::InvalidHeader { offset, reason };
    let table = fb::root::<IoHeader>(&bytes, b"IOHE")
        .map_err(|error| invalid(format!("not an IOHeader FlatBuffer: {error}")))?;
    let value = table.compression();
    let compression =
        Compression::from_value(value).ok_or(Aedat4Error::UnknownCompression { offset, value })?;
    let data_table_position = u64::try_from(table.data_table_position()).ok();
    let info_xml = table.info_node().to_owned();
    let streams = parse_streams(&info_xml).map_err(|reason| invalid(reason.to_owned()))?;
    for stream in &streams {
        if stream.kind == StreamKind::Events && stream.size.is_none() {
            return Err(Aedat4Error::MissingStreamSize {
                offset,
                stream_id: stream.id,
            });
        }
    }
    Ok(Aedat4Header {
        compression,
        data_table_position,
        streams,
        body_offset: offset + size,
        info_xml,
    })
}

/// The error for a first line `magic` that is not [`MAGIC_LINE`].
fn magic_error(magic: &[u8]) -> Aedat4Error {
    if MAGIC_LINE.starts_with(magic) {
        return truncated(0, "magic line", MAGIC_LINE.len() as u64, magic.len());
    }
    match magic.strip_prefix(MAGIC) {
        Some(rest) => {
            let end = rest
                .iter()
                .position(|&b| b == b'\r' || b == b'\n')
                .unwrap_or(rest.len());
            Aedat4Error::UnsupportedVersion {
                offset: 0,
                version: String::from_utf8_lossy(&rest[..end]).into_owned(),
            }
        }
        None => Aedat4Error::NotAedat4 {
            offset: 0,
            first_bytes: magic.to_vec(),
        },
    }
}

/// A [`Aedat4Error::Truncated`] outside any packet.
fn truncated(offset: u64, what: &'static str, needed: u64, available: usize) -> Aedat4Error {
    Aedat4Error::Truncated {
        offset,
        packet: None,
        what,
        needed,
        available: available as u64,
    }
}

/// The value of attribute `name` in the text of a start tag.
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let mut rest = tag;
    while let Some(at) = rest.find(name) {
        let before = rest[..at].chars().next_back();
        let after = &rest[at + name.len()..];
        if before.is_some_and(char::is_whitespace) {
            if let Some(value) = after.trim_start().strip_prefix('=') {
                let value = value.trim_start().strip_prefix('"')?;
                return value.find('"').map(|end| &value[..end]);
            }
        }
        rest = after;
    }
    None
}

/// `text` with XML's five predefined entities replaced.
fn unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// The streams of DV's `<dv><node name="outInfo"><node name="ID">...` XML.
///
/// Attributes of `/outInfo/ID/` give `typeIdentifier` and `originalOutputName`; those of
/// `/outInfo/ID/info/` give `sizeX`, `sizeY` and `source`. Everything else is ignored.
pub(crate) fn parse_streams(xml: &str) -> Result<Vec<Aedat4Stream>, &'static str> {
    let mut path: Vec<&str> = Vec::new();
    let mut streams: Vec<Aedat4Stream> = Vec::new();
    let mut sizes: Vec<(i32, Option<i64>, Option<i64>)> = Vec::new();
    let mut rest = xml;
    while let Some(start) = rest.find('<') {
        rest = &rest[start + 1..];
        let end = rest
            .find('>')
            .ok_or("the stream XML has an unterminated tag")?;
        let tag = &rest[..end];
        rest = &rest[end + 1..];
        if let Some(closing) = tag.strip_prefix('/') {
            if closing.trim() == "node" && path.pop().is_none() {
                return Err("the stream XML closes a node it never opened");
            }
        } else if tag.starts_with("node") && !tag.ends_with('/') {
            path.push(attribute(tag, "name").unwrap_or_default());
        } else if tag.starts_with("attr") && !tag.ends_with('/') {
            let close = rest
                .find("</attr>")
                .ok_or("the stream XML has an <attr> without </attr>")?;
            let value = unescape(rest[..close].trim());
            rest = &rest[close + "</attr>".len()..];
            let (Some(key), ["outInfo", id, inner @ ..]) = (attribute(tag, "key"), &path[..])
            else {
                continue;
            };
            let Ok(id) = id.parse::<i32>() else {
                continue;
            };
            let index = match streams.iter().position(|stream| stream.id == id) {
                Some(index) => index,
                None => {
                    streams.push(Aedat4Stream {
                        id,
                        type_id: String::new(),
                        kind: StreamKind::Other,
                        name: String::new(),
                        source: String::new(),
                        size: None,
                    });
                    sizes.push((id, None, None));
                    streams.len() - 1
                }
            };
            let stream = &mut streams[index];
            match (inner, key) {
                ([], "typeIdentifier") => {
                    stream.kind = StreamKind::from_type_id(&value);
                    stream.type_id = value;
                }
                ([], "originalOutputName") => stream.name = value,
                (["info"], "source") => stream.source = value,
                (["info"], "sizeX") => sizes[index].1 = value.parse().ok(),
                (["info"], "sizeY") => sizes[index].2 = value.parse().ok(),
                _ => {}
            }
        }
    }
    let side = |v: Option<i64>| {
        v.and_then(|v| u16::try_from(v).ok())
            .filter(|v| (1..=0x7FFF).contains(v))
    };
    for (stream, (_, x, y)) in streams.iter_mut().zip(sizes) {
        stream.size = side(x).zip(side(y));
    }
    Ok(streams)
}
