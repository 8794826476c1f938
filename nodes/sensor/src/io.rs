//! Small reading helpers that tell how much was there instead of failing on a short read.

use std::io::{self, BufRead, ErrorKind, Read};

/// Reads until `buf` is full or the input ends; returns how many bytes were read.
pub(crate) fn read_full<R: Read + ?Sized>(input: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match input.read(&mut buf[filled..]) {
            Ok(0) => break,
            // `min` keeps a reader that claims more than it was given from breaking the count.
            Ok(n) => filled = (filled + n).min(buf.len()),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// What [`read_bounded_line`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BoundedLine {
    /// The input ended: no more lines.
    End,
    /// A line (in the buffer, with its `\n` if it had one).
    Text,
    /// A line longer than the limit (its first `limit + 1` bytes in the buffer).
    TooLong,
}

/// Reads the next line of a text file into `buf` (cleared first), never more than `limit`
/// bytes before its `\n`, so a file without line ends cannot take all memory.
pub(crate) fn read_bounded_line<R: BufRead>(
    input: &mut R,
    buf: &mut Vec<u8>,
    limit: usize,
) -> io::Result<BoundedLine> {
    buf.clear();
    let n = input.take(limit as u64 + 1).read_until(b'\n', buf)?;
    Ok(if n == 0 {
        BoundedLine::End
    } else if n > limit && buf.last() != Some(&b'\n') {
        BoundedLine::TooLong
    } else {
        BoundedLine::Text
    })
}

/// Bytes [`read_reusing`] reads before it trusts a claimed size further than memory it holds.
const GROW: usize = 64 * 1024;

/// Replaces the contents of `out` with the next `n` bytes of `input` (fewer if it ends first);
/// returns how many there were. `out`'s memory is kept from call to call: only bytes beyond its
/// earlier length are zeroed first, and beyond its capacity it grows (doubling) only as the
/// input delivers, so a large `n` that the input does not back allocates little.
pub(crate) fn read_reusing<R: Read>(
    input: &mut R,
    n: usize,
    out: &mut Vec<u8>,
) -> io::Result<usize> {
    let mut filled = 0;
    let mut end = n.min(out.capacity().max(GROW));
    loop {
        out.resize(end, 0);
        filled += read_full(input, &mut out[filled..end])?;
        if filled < end || end == n {
            break;
        }
        end = n.min(end.saturating_mul(2));
    }
    out.truncate(filled);
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::Dribble;

    #[test]
    fn short_reads_and_interruptions_are_retried() {
        let data: Vec<u8> = (0..20).collect();
        let mut input = Dribble {
            data: &data,
            interrupt: false,
        };
        let mut buf = [0u8; 8];
        assert_eq!(read_full(&mut input, &mut buf).unwrap(), 8);
        assert_eq!(buf, [0, 1, 2, 3, 4, 5, 6, 7]);
        let mut out = vec![99];
        assert_eq!(read_reusing(&mut input, 100, &mut out).unwrap(), 12);
        assert_eq!(out, (8..20).collect::<Vec<u8>>());
        assert_eq!(read_full(&mut input, &mut buf).unwrap(), 0);
    }

    #[test]
    fn reading_into_a_reused_buffer_gives_exactly_what_arrived() {
        let data: Vec<u8> = (0..=255).cycle().take(3 * GROW + 5).collect();
        let mut out = Vec::new();
        // Longer than the buffer held, then shorter, then a claim the input cannot back.
        assert_eq!(
            read_reusing(&mut &data[..], 2 * GROW + 1, &mut out).unwrap(),
            2 * GROW + 1
        );
        assert_eq!(out, data[..2 * GROW + 1]);
        assert_eq!(read_reusing(&mut &data[7..], 10, &mut out).unwrap(), 10);
        assert_eq!(out, data[7..17]);
        let mut input = Dribble {
            data: &data,
            interrupt: true,
        };
        assert_eq!(
            read_reusing(&mut input, usize::MAX / 2, &mut out).unwrap(),
            data.len()
        );
        assert_eq!(out, data);
        assert!(out.capacity() < 16 * data.len());
    }
}
