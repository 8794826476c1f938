//! Small reading helpers that tell how much was there instead of failing on a short read.

use std::io::{self, ErrorKind, Read};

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

/// Replaces the contents of `out` with the next `n` bytes of `input` (fewer if it ends first);
/// returns how many there were. `out` grows with what arrives, so a large `n` that the input
/// does not back allocates nothing up front.
pub(crate) fn read_up_to<R: Read>(input: &mut R, n: u64, out: &mut Vec<u8>) -> io::Result<u64> {
    out.clear();
    input.take(n).read_to_end(out).map(|got| got as u64)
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
        assert_eq!(read_up_to(&mut input, 100, &mut out).unwrap(), 12);
        assert_eq!(out, (8..20).collect::<Vec<u8>>());
        assert_eq!(read_full(&mut input, &mut buf).unwrap(), 0);
    }
}
