//! The native weights format: safetensors (an 8-byte little-endian header length, a JSON
//! header, then the raw little-endian data), with the architecture as JSON under the metadata
//! key [`ARCH_METADATA_KEY`] and one `F32` tensor per weight
//! and bias (`conv1.weight` `[out, in, k, k]`, `conv1.bias` `[out]`, ..., `fc1.weight`
//! `[out, in]`, ...).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::arch::{Arch, ArchError, ARCH_METADATA_KEY};
use crate::model::{Layer, Model, ModelError};

/// Largest header accepted (bytes), well above any network of the family.
pub const MAX_HEADER_BYTES: u64 = 16 << 20;

/// Why a weights file does not load.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The file cannot be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file ends inside the header.
    #[error("{}: truncated: {len} bytes, the header needs {needed}", path.display())]
    TruncatedHeader {
        /// The file.
        path: PathBuf,
        /// The file's length (bytes).
        len: u64,
        /// Bytes the header needs.
        needed: u64,
    },
    /// The header is not the JSON safetensors writes.
    #[error("{}: the header is not safetensors JSON: {source}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: serde_json::Error,
    },
    /// A tensor's header entry lacks a field or has one of the wrong kind.
    #[error("{}: tensor {tensor}: header field `{field}` is missing or malformed", path.display())]
    TensorEntry {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
        /// The field (`dtype`, `shape`, `data_offsets`).
        field: &'static str,
    },
    /// The metadata has no architecture.
    #[error("{}: no `{key}` in the metadata (not a predator weights file?)", path.display())]
    MissingArch {
        /// The file.
        path: PathBuf,
        /// The metadata key looked for.
        key: &'static str,
    },
    /// The architecture JSON does not parse.
    #[error("{}: metadata `{key}` is not an architecture: {source}", path.display())]
    ArchJson {
        /// The file.
        path: PathBuf,
        /// The metadata key.
        key: &'static str,
        /// The cause.
        #[source]
        source: serde_json::Error,
    },
    /// The architecture is not one this crate runs (e.g. an input side of 40).
    #[error("{}: {source}", path.display())]
    Arch {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: ArchError,
    },
    /// A tensor the architecture needs is absent.
    #[error("{}: tensor {tensor} is missing", path.display())]
    MissingTensor {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
    },
    /// A tensor the architecture does not have.
    #[error("{}: tensor {tensor} is not in the architecture", path.display())]
    UnexpectedTensor {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
    },
    /// A tensor is not `F32`.
    #[error("{}: tensor {tensor} has dtype {dtype}, not F32", path.display())]
    Dtype {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
        /// The dtype found.
        dtype: String,
    },
    /// A tensor's shape differs from the architecture's.
    #[error("{}: tensor {tensor} has shape {found:?}, the architecture needs {expected:?}", path.display())]
    Shape {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
        /// The architecture's shape.
        expected: Vec<usize>,
        /// The shape found.
        found: Vec<usize>,
    },
    /// A tensor's byte range does not hold its shape or lies past the end of the file.
    #[error("{}: tensor {tensor}: bytes {begin}..{end} of a {data_len}-byte data section for {values} values (truncated?)", path.display())]
    TensorData {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
        /// Start of its bytes in the data section.
        begin: u64,
        /// End of its bytes.
        end: u64,
        /// Length of the data section.
        data_len: u64,
        /// Values its shape holds.
        values: usize,
    },
    /// A tensor holds NaN or an infinity.
    #[error("{}: tensor {tensor}: value {value} at index {index} is not finite", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
        /// Flat index of the first bad value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// The tensors do not make a model (any check [`Model::new`] makes that the above miss).
    #[error("{}: {source}", path.display())]
    Model {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: ModelError,
    },
}

/// Why a weights file cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SaveError {
    /// The file cannot be written.
    #[error("{}: cannot write: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

impl Model {
    /// Reads a safetensors weights file, checking everything (see [`LoadError`]).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, LoadError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
            path: path.to_owned(),
            source,
        })?;
        parse(path, &bytes)
    }

    /// Writes the model as safetensors, the architecture in the metadata.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), SaveError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_safetensors()).map_err(|source| SaveError::Io {
            path: path.to_owned(),
            source,
        })
    }

    /// The model as safetensors bytes.
    pub fn to_safetensors(&self) -> Vec<u8> {
        let mut header = Map::new();
        let mut metadata = Map::new();
        let arch = serde_json::to_string(self.arch()).unwrap_or_default();
        metadata.insert(ARCH_METADATA_KEY.into(), Value::String(arch));
        header.insert("__metadata__".into(), Value::Object(metadata));
        let mut data = Vec::new();
        for (name, shape, values) in self.tensors() {
            let begin = data.len();
            data.extend(values.iter().flat_map(|v| v.to_le_bytes()));
            let entry = serde_json::json!({
                "dtype": "F32",
                "shape": shape,
                "data_offsets": [begin, data.len()],
            });
            header.insert(name, entry);
        }
        let mut text = Value::Object(header).to_string().into_bytes();
        while !text.len().is_multiple_of(8) {
            text.push(b' ');
        }
        let mut out = Vec::with_capacity(8 + text.len() + data.len());
        out.extend((text.len() as u64).to_le_bytes());
        out.extend(text);
        out.extend(data);
        out
    }
}

/// The architecture in a weights file's metadata, from its header alone: the tensors are
/// neither read nor checked ([`Model::load`] does that).
pub fn read_arch(path: impl AsRef<Path>) -> Result<Arch, LoadError> {
    use std::io::Read;
    let path = path.as_ref();
    let io = |source| LoadError::Io {
        path: path.to_owned(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut bytes = Vec::new();
    let mut size = file.take(8);
    size.read_to_end(&mut bytes).map_err(io)?;
    let header_len = match bytes.get(..8) {
        Some(b) => u64::from_le_bytes(b.try_into().unwrap_or_default()),
        None => 0,
    };
    size.into_inner()
        .take(header_len.min(MAX_HEADER_BYTES))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    header(path, &bytes, len).map(|(_, arch, _)| arch)
}

/// The header at the start of `bytes`, of a file of `len` bytes at `path` (named in the
/// errors): its entries, the architecture it holds, and where the tensor data begins.
fn header(
    path: &Path,
    bytes: &[u8],
    len: u64,
) -> Result<(BTreeMap<String, Value>, Arch, usize), LoadError> {
    let p = || path.to_owned();
    let Some(size) = bytes.get(..8) else {
        return Err(LoadError::TruncatedHeader {
            path: p(),
            len,
            needed: 8,
        });
    };
    let mut size_bytes = [0u8; 8];
    size_bytes.copy_from_slice(size);
    let header_len = u64::from_le_bytes(size_bytes);
    if header_len > MAX_HEADER_BYTES || 8 + header_len > len.min(bytes.len() as u64) {
        return Err(LoadError::TruncatedHeader {
            path: p(),
            len,
            needed: 8 + header_len,
        });
    }
    let header_end = 8 + header_len as usize;
    let header: BTreeMap<String, Value> = serde_json::from_slice(&bytes[8..header_end])
        .map_err(|source| LoadError::Header { path: p(), source })?;
    let key = ARCH_METADATA_KEY;
    let arch_text = header
        .get("__metadata__")
        .and_then(|m| m.get(key))
        .and_then(Value::as_str)
        .ok_or_else(|| LoadError::MissingArch { path: p(), key })?;
    let arch: Arch = serde_json::from_str(arch_text).map_err(|source| LoadError::ArchJson {
        path: p(),
        key,
        source,
    })?;
    arch.validate()
        .map_err(|source| LoadError::Arch { path: p(), source })?;
    Ok((header, arch, header_end))
}

/// Parses safetensors bytes read from `path` (named in the errors).
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Model, LoadError> {
    let p = || path.to_owned();
    let (header, arch, header_end) = self::header(path, bytes, bytes.len() as u64)?;
    let data = &bytes[header_end..];
    let expected = arch.tensors();
    if let Some(extra) = header
        .keys()
        .find(|k| *k != "__metadata__" && !expected.iter().any(|(n, _)| n == *k))
    {
        return Err(LoadError::UnexpectedTensor {
            path: p(),
            tensor: extra.clone(),
        });
    }
    let mut values = Vec::with_capacity(expected.len());
    for (name, shape) in &expected {
        values.push(read_tensor(path, &header, data, name, shape)?);
    }
    let mut values = values.into_iter();
    let mut layer = || Layer {
        weight: values.next().unwrap_or_default(),
        bias: values.next().unwrap_or_default(),
    };
    let conv: Vec<Layer> = (0..arch.conv.len()).map(|_| layer()).collect();
    let fc: Vec<Layer> = (0..arch.fc.len()).map(|_| layer()).collect();
    Model::new(arch, conv, fc).map_err(|source| LoadError::Model { path: p(), source })
}

/// Reads and checks one tensor.
fn read_tensor(
    path: &Path,
    header: &BTreeMap<String, Value>,
    data: &[u8],
    name: &str,
    shape: &[usize],
) -> Result<Vec<f32>, LoadError> {
    let p = || path.to_owned();
    let t = || name.to_owned();
    let entry = header.get(name).ok_or_else(|| LoadError::MissingTensor {
        path: p(),
        tensor: t(),
    })?;
    let field = |field: &'static str| LoadError::TensorEntry {
        path: p(),
        tensor: t(),
        field,
    };
    let dtype = entry
        .get("dtype")
        .and_then(Value::as_str)
        .ok_or_else(|| field("dtype"))?;
    let found: Vec<usize> = entry
        .get("shape")
        .and_then(Value::as_array)
        .and_then(|a| a.iter().map(|d| d.as_u64().map(|d| d as usize)).collect())
        .ok_or_else(|| field("shape"))?;
    let offsets: Vec<u64> = entry
        .get("data_offsets")
        .and_then(Value::as_array)
        .and_then(|a| a.iter().map(Value::as_u64).collect())
        .filter(|o: &Vec<u64>| o.len() == 2)
        .ok_or_else(|| field("data_offsets"))?;
    if dtype != "F32" {
        return Err(LoadError::Dtype {
            path: p(),
            tensor: t(),
            dtype: dtype.to_owned(),
        });
    }
    if found != shape {
        return Err(LoadError::Shape {
            path: p(),
            tensor: t(),
            expected: shape.to_vec(),
            found,
        });
    }
    let count: usize = shape.iter().product();
    let (begin, end) = (offsets[0], offsets[1]);
    let data_len = data.len() as u64;
    if begin > end || end - begin != 4 * count as u64 || end > data_len {
        return Err(LoadError::TensorData {
            path: p(),
            tensor: t(),
            begin,
            end,
            data_len,
            values: count,
        });
    }
    let raw = &data[begin as usize..end as usize];
    let values: Vec<f32> = raw
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(LoadError::NonFinite {
            path: p(),
            tensor: t(),
            index,
            value,
        });
    }
    Ok(values)
}
