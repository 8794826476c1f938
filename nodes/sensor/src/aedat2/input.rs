//! Buffered byte input with a bounded look-ahead, counting the offset of what it hands out.

use std::io::{self, ErrorKind, Read};

/// Bytes asked of the underlying reader at a time.
pub(crate) const CHUNK: usize = 64 * 1024;

/// A read buffer that can look ahead `n` bytes without consuming them.
///
/// The buffer is [`CHUNK`] bytes and grows only when a look-ahead asks for more (the header
/// parser asks for at most one header line), so memory stays bounded.
pub(crate) struct Input<R> {
    inner: R,
    buf: Vec<u8>,
    start: usize,
    end: usize,
    offset: u64,
    eof: bool,
}

impl<R: Read> Input<R> {
    /// Wraps `inner`.
    pub(crate) fn new(inner: R) -> Self {
        Self {
            inner,
            buf: vec![0; CHUNK],
            start: 0,
            end: 0,
            offset: 0,
            eof: false,
        }
    }

    /// Offset in the stream of the first byte not consumed.
    pub(crate) fn offset(&self) -> u64 {
        self.offset
    }

    /// The bytes read but not consumed.
    pub(crate) fn available(&self) -> &[u8] {
        &self.buf[self.start..self.end]
    }

    /// True once the underlying reader has reported its end: [`Self::available`] is all there is.
    pub(crate) fn at_eof(&self) -> bool {
        self.eof
    }

    /// Reads until at least `n` bytes are available or the input ends; returns how many are.
    pub(crate) fn fill(&mut self, n: usize) -> io::Result<usize> {
        while self.end - self.start < n && !self.eof {
            if self.start + n > self.buf.len() {
                self.buf.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
                if n > self.buf.len() {
                    self.buf.resize(n, 0);
                }
            }
            match self.inner.read(&mut self.buf[self.end..]) {
                Ok(0) => self.eof = true,
                // `min` keeps a reader that claims more than it was given from breaking the buffer.
                Ok(k) => self.end = (self.end + k).min(self.buf.len()),
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(self.end - self.start)
    }

    /// Consumes `n` available bytes (at most all of them).
    pub(crate) fn consume(&mut self, n: usize) {
        let n = n.min(self.end - self.start);
        self.start += n;
        self.offset += n as u64;
    }

    /// Consumes and returns the next 8 bytes; `None` (consuming nothing) when fewer are
    /// available.
    pub(crate) fn take_record(&mut self) -> Option<[u8; 8]> {
        let bytes: [u8; 8] = self.available().get(..8)?.try_into().ok()?;
        self.consume(8);
        Some(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::Dribble;

    #[test]
    fn look_ahead_grows_and_records_follow() {
        let data: Vec<u8> = (0..=255u8).cycle().take(CHUNK * 2 + 5).collect();
        let mut input = Input::new(Dribble {
            data: &data,
            interrupt: false,
        });
        assert_eq!(input.fill(CHUNK + 10).unwrap(), CHUNK + 10);
        assert_eq!(&input.available()[..3], &[0, 1, 2]);
        input.consume(3);
        assert_eq!(input.take_record(), Some([3, 4, 5, 6, 7, 8, 9, 10]));
        assert_eq!(input.offset(), 11);
        let mut total = 11;
        while input.fill(8).unwrap() >= 8 {
            input.take_record().unwrap();
            total += 8;
        }
        assert!(input.at_eof());
        assert_eq!(total + input.available().len(), data.len());
        assert_eq!(input.take_record(), None);
    }
}
