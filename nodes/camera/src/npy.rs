//! A tiny `.npy` writer (format version 1.0, little-endian `float32` and `int64`), whole
//! arrays at once or streamed frame by frame with the leading dimension filled in at the end.

use std::io::{self, Seek, SeekFrom, Write};

/// Total header size of a streamed file, bytes: room for any shape, a multiple of 64.
const STREAM_HEADER_LEN: usize = 128;

/// Why writing an `.npy` failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NpyError {
    /// The writer failed.
    #[error("writing the .npy failed")]
    Io(#[from] io::Error),
    /// The data's length is not the shape's product.
    #[error("{len} values do not fill the shape {shape:?} ({expected} values)")]
    Shape {
        /// The shape given.
        shape: Vec<usize>,
        /// Values the shape holds.
        expected: usize,
        /// Values given.
        len: usize,
    },
}

/// A NumPy dtype this writer knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    /// `<f4`.
    F32,
    /// `<i8`.
    I64,
}

impl Dtype {
    fn descr(self) -> &'static str {
        match self {
            Self::F32 => "<f4",
            Self::I64 => "<i8",
        }
    }
}

/// The header (magic, version, length, dict padded with spaces to `total` bytes or to the next
/// multiple of 64, newline-terminated).
fn header(dtype: Dtype, shape: &[usize], total: Option<usize>) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
        dtype.descr(),
        tuple
    );
    let unpadded = 10 + dict.len() + 1;
    let len = total.unwrap_or(unpadded.div_ceil(64) * 64).max(unpadded);
    let mut out = Vec::with_capacity(len);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&((len - 10) as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(len - 1, b' ');
    out.push(b'\n');
    out
}

fn check_shape(shape: &[usize], len: usize) -> Result<(), NpyError> {
    let expected: usize = shape.iter().product();
    if expected == len {
        Ok(())
    } else {
        Err(NpyError::Shape {
            shape: shape.to_vec(),
            expected,
            len,
        })
    }
}

/// Writes a whole `float32` array of `shape`.
pub fn write_f32<W: Write>(mut w: W, shape: &[usize], data: &[f32]) -> Result<(), NpyError> {
    check_shape(shape, data.len())?;
    w.write_all(&header(Dtype::F32, shape, None))?;
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    w.write_all(&bytes)?;
    Ok(())
}

/// Writes a whole `int64` array of `shape`.
pub fn write_i64<W: Write>(mut w: W, shape: &[usize], data: &[i64]) -> Result<(), NpyError> {
    check_shape(shape, data.len())?;
    w.write_all(&header(Dtype::I64, shape, None))?;
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    w.write_all(&bytes)?;
    Ok(())
}

/// A `float32` array written one frame (of `frame_shape`) at a time: `T x frame_shape`, with
/// `T` written into the header by [`NpyStream::finish`].
#[derive(Debug)]
pub struct NpyStream<W: Write + Seek> {
    w: W,
    frame_shape: Vec<usize>,
    frames: usize,
    bytes: Vec<u8>,
}

impl<W: Write + Seek> NpyStream<W> {
    /// Starts the file (header for zero frames, rewritten at the end).
    pub fn new(mut w: W, frame_shape: &[usize]) -> Result<Self, NpyError> {
        let mut shape = vec![0];
        shape.extend_from_slice(frame_shape);
        w.write_all(&header(Dtype::F32, &shape, Some(STREAM_HEADER_LEN)))?;
        Ok(Self {
            w,
            frame_shape: frame_shape.to_vec(),
            frames: 0,
            bytes: Vec::new(),
        })
    }

    /// Appends one frame.
    pub fn push(&mut self, frame: &[f32]) -> Result<(), NpyError> {
        check_shape(&self.frame_shape, frame.len())?;
        self.bytes.clear();
        self.bytes
            .extend(frame.iter().flat_map(|v| v.to_le_bytes()));
        self.w.write_all(&self.bytes)?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the frame count into the header; returns the writer.
    pub fn finish(mut self) -> Result<W, NpyError> {
        let mut shape = vec![self.frames];
        shape.extend_from_slice(&self.frame_shape);
        self.w.seek(SeekFrom::Start(0))?;
        self.w
            .write_all(&header(Dtype::F32, &shape, Some(STREAM_HEADER_LEN)))?;
        self.w.seek(SeekFrom::End(0))?;
        self.w.flush()?;
        Ok(self.w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(bytes: &[u8]) -> (String, &[u8]) {
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0, "header aligned to 64");
        let dict = String::from_utf8(bytes[10..10 + len].to_vec()).unwrap();
        assert!(dict.ends_with('\n'));
        (dict, &bytes[10 + len..])
    }

    #[test]
    fn an_int64_vector_has_a_one_tuple_shape_and_little_endian_data() {
        let mut out = Vec::new();
        write_i64(&mut out, &[3], &[1, -2, 300]).unwrap();
        let (dict, data) = parse(&out);
        assert!(dict.starts_with("{'descr': '<i8', 'fortran_order': False, 'shape': (3,), }"));
        assert_eq!(data.len(), 24);
        assert_eq!(i64::from_le_bytes(data[8..16].try_into().unwrap()), -2);
    }

    #[test]
    fn a_streamed_array_gets_its_frame_count_at_the_end() {
        let mut s = NpyStream::new(io::Cursor::new(Vec::new()), &[2, 3]).unwrap();
        s.push(&[0.0; 6]).unwrap();
        s.push(&[1.5; 6]).unwrap();
        assert!(s.push(&[0.0; 5]).is_err());
        let out = s.finish().unwrap().into_inner();
        let (dict, data) = parse(&out);
        assert!(dict.contains("'descr': '<f4'") && dict.contains("'shape': (2, 2, 3)"));
        assert_eq!(data.len(), 48);
        assert_eq!(f32::from_le_bytes(data[24..28].try_into().unwrap()), 1.5);
    }

    #[test]
    fn a_shape_that_does_not_match_the_data_is_refused() {
        let err = write_f32(Vec::new(), &[2, 2], &[0.0; 3]).unwrap_err();
        assert!(matches!(
            err,
            NpyError::Shape {
                expected: 4,
                len: 3,
                ..
            }
        ));
    }
}
