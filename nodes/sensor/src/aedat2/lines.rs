//! Classifies the `#` lines of an AEDAT 2.0 header: header line or first record of the body.
//!
//! The rules are in the [module documentation](super).

use std::io::Read;

use super::error::Aedat2Error;
use super::header::MAX_HEADER_LINE;
use super::input::Input;

/// How a line that starts with `#` was classified.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Line {
    /// A header line: its text is `bytes[1..text_end]`, it takes `len` bytes with its line end;
    /// the lines in the first `confirmed` bytes are confirmed header lines too.
    Header {
        text_end: usize,
        len: usize,
        confirmed: usize,
    },
    /// Not a header line: the body starts here.
    Data,
    /// Not decidable with the bytes there are.
    NeedMore,
    /// No line end within the limit.
    TooLong,
}

/// One `#` line, on its own.
#[derive(Debug, PartialEq, Eq)]
enum Scan {
    /// No control byte before its line end (or the end of the input): text `1..text_end`,
    /// `len` bytes with the line end, `lone` when that is a lone LF or CR.
    Clean {
        text_end: usize,
        len: usize,
        lone: bool,
    },
    /// A control byte before a CRLF: text `1..text_end`, `len` bytes with the CRLF.
    Dirty { text_end: usize, len: usize },
    /// A control byte, and no CRLF after it (a lone LF or CR, or none within the limit).
    Binary,
    /// Not decidable with the bytes there are.
    NeedMore,
    /// A clean line without a line end within the limit.
    TooLong,
}

/// Scans the line at the start of `bytes` (which starts with `#`); `eof`: nothing follows.
fn scan(bytes: &[u8], eof: bool) -> Scan {
    let mut dirty = false;
    for i in 1.. {
        let Some(&b) = bytes.get(i) else {
            return match (eof, dirty) {
                (false, _) => Scan::NeedMore,
                (true, false) => Scan::Clean {
                    text_end: i,
                    len: i,
                    lone: false,
                },
                (true, true) => Scan::Binary,
            };
        };
        let (end_len, lone) = match (b, bytes.get(i + 1)) {
            (b'\r', Some(b'\n')) => (2, false),
            (b'\r', None) if !eof => return Scan::NeedMore,
            (b'\r' | b'\n', _) => (1, true),
            (b'\t', _) => (0, false),
            (0..=0x1F | 0x7F, _) => {
                dirty = true;
                (0, false)
            }
            _ => (0, false),
        };
        match (end_len, dirty) {
            (0, _) if i > MAX_HEADER_LINE => {
                return if dirty { Scan::Binary } else { Scan::TooLong }
            }
            (0, _) => {}
            (_, false) => {
                return Scan::Clean {
                    text_end: i,
                    len: i + end_len,
                    lone,
                }
            }
            (_, true) if lone => return Scan::Binary,
            (_, true) => {
                return Scan::Dirty {
                    text_end: i,
                    len: i + end_len,
                }
            }
        }
    }
    Scan::Binary
}

/// Whether the lines after a dirty header line, at the start of `rest`, confirm it: more dirty
/// CRLF lines, then a clean `#` line of at least 8 bytes of text, all within
/// [`MAX_HEADER_LINE`]. `Some(Some(n))`: confirmed, the clean line starts at `n`; `Some(None)`:
/// not confirmed; `None`: more bytes are needed.
fn confirms(rest: &[u8], eof: bool) -> Option<Option<usize>> {
    let mut at = 0;
    while at <= MAX_HEADER_LINE {
        let line = rest.get(at..).unwrap_or_default();
        match line.first() {
            None if eof => return Some(None),
            None => return None,
            Some(b'#') => {}
            Some(_) => return Some(None),
        }
        match scan(line, eof) {
            Scan::Clean { text_end, .. } => return Some((text_end > 8).then_some(at)),
            Scan::Dirty { len, .. } => at += len,
            Scan::Binary | Scan::TooLong => return Some(None),
            Scan::NeedMore => return None,
        }
    }
    Some(None)
}

/// Classifies the line at the start of `bytes` (which starts with `#`); `eof` says that no
/// bytes follow `bytes`, `confirmed` that an earlier line's confirmation covers this one.
fn classify(bytes: &[u8], eof: bool, confirmed: bool) -> Line {
    let header = |text_end, len| Line::Header {
        text_end,
        len,
        confirmed: 0,
    };
    match scan(bytes, eof) {
        // `#` and a lone LF or CR: a header line only before another `#` line or the end.
        Scan::Clean {
            text_end: 1,
            len,
            lone: true,
        } => match bytes.get(len) {
            Some(b'#') => header(1, len),
            None if eof => header(1, len),
            Some(_) => Line::Data,
            None => Line::NeedMore,
        },
        Scan::Clean { text_end, len, .. } => header(text_end, len),
        Scan::Dirty { text_end, len } if confirmed => header(text_end, len),
        Scan::Dirty { text_end, len } => match confirms(&bytes[len..], eof) {
            Some(Some(at)) => Line::Header {
                text_end,
                len,
                confirmed: len + at,
            },
            Some(None) => Line::Data,
            None => Line::NeedMore,
        },
        Scan::Binary => Line::Data,
        Scan::NeedMore => Line::NeedMore,
        Scan::TooLong => Line::TooLong,
    }
}

/// How far [`scan_line`] looks ahead: a dirty line, its confirming lines, and a clean line.
const LOOK_AHEAD: usize = 4 * MAX_HEADER_LINE;

/// Reads one `#` line from `input` without consuming it: its classification (`confirmed` as
/// for [`classify`]).
pub(crate) fn scan_line<R: Read>(
    input: &mut Input<R>,
    confirmed: bool,
) -> Result<Line, Aedat2Error> {
    let mut want = 256;
    loop {
        let have = input.fill(want).map_err(|source| Aedat2Error::Io {
            offset: input.offset(),
            source,
        })?;
        match classify(input.available(), input.at_eof(), confirmed) {
            // Only an unconfirmed dirty line can get here (a clean line is too long long
            // before): it is data. The check keeps this loop finite.
            Line::NeedMore if want >= LOOK_AHEAD => return Ok(Line::Data),
            Line::NeedMore => want = (have * 2).max(have + 1).min(LOOK_AHEAD),
            line => return Ok(line),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classify_lines() {
        let h = |text_end, len| Line::Header {
            text_end,
            len,
            confirmed: 0,
        };
        let c = |bytes: &[u8], eof| classify(bytes, eof, false);
        assert_eq!(c(b"# a\r\nX", false), h(3, 5));
        assert_eq!(c(b"# a\nX", false), h(3, 4));
        assert_eq!(c(b"# a\rX", false), h(3, 4));
        assert_eq!(c(b"# a\r", false), Line::NeedMore);
        assert_eq!(c(b"# a\r", true), h(3, 4));
        assert_eq!(c(b"# a", true), h(3, 3));
        assert_eq!(c(b"# a", false), Line::NeedMore);
        assert_eq!(c(b"#\xB5s\t\r\n", false), h(4, 6));
        assert_eq!(c(b"#\r\n\x00", false), h(1, 3));
        assert_eq!(c(b"#\n#", false), h(1, 2));
        assert_eq!(c(b"#\n", true), h(1, 2));
        assert_eq!(c(b"#\n", false), Line::NeedMore);
        assert_eq!(c(b"#\n\xA8\x00", false), Line::Data);
        assert_eq!(c(b"#\r\xD8\x00", false), Line::Data);
        let long = [b'#']
            .into_iter()
            .chain(std::iter::repeat_n(b'a', MAX_HEADER_LINE + 1));
        assert_eq!(c(&long.collect::<Vec<_>>(), false), Line::TooLong);
    }

    #[test]
    fn dirty_lines_need_confirmation() {
        let c = |bytes: &[u8], eof| classify(bytes, eof, false);
        // A control byte: data, unless a CRLF and a clean line of 8+ bytes of text confirm it.
        let dirty = b"#\x32\x10\x00\r\n";
        assert_eq!(c(dirty, false), Line::NeedMore);
        assert_eq!(c(dirty, true), Line::Data);
        assert_eq!(
            c(b"#\x32\x10\x00\n# AEChip: DAVIS240C\r\n", false),
            Line::Data
        );
        assert_eq!(c(b"#\x32\x10\x00\r\nX", false), Line::Data);
        assert_eq!(c(b"#\x32\x10\x00\r\n#1234567\r\n", false), Line::Data);
        let confirmed = |confirmed| Line::Header {
            text_end: 4,
            len: 6,
            confirmed,
        };
        assert_eq!(c(b"#\x32\x10\x00\r\n#12345678\r\n", false), confirmed(6));
        let chain = b"#\x32\x10\x00\r\n#\x01\r\n#12345678";
        assert_eq!(c(chain, true), confirmed(10));
        assert_eq!(c(chain, false), Line::NeedMore);
        assert_eq!(
            c(b"#\x32\x10\x00\r\n#\x01\n#12345678\r\n", false),
            Line::Data
        );
        // Covered by an earlier confirmation: no look-ahead.
        assert_eq!(classify(dirty, false, true), confirmed(0));
    }
}
