//! Import of jAER's network XML (`DeepLearnCnnNetwork`, written by pyCaffejAER's
//! `cnn_to_xml.py`), the format PRED18 shipped its network in.
//!
//! The layers must be: one input `i` (square `dimx = dimy`), then pairs of a convolution `c`
//! (ReLU) and a max pooling `s`/`p` of window 2, then hidden fully connected `ip` layers (ReLU),
//! then the output `o` (softmax here, whatever its `activationFunction`). Arrays are
//! `ASCII-float32` (space separated; the default when `dt` is absent) or `base64-single`
//! (little-endian f32). Index mapping to Caffe order, as `davis-formats.md` gives it:
//! conv `K[o][i][kh][kw] = kernels[(i*nOut + o)*K*K + K*kw + kh]`; first FC
//! `W1[j][c*S*S + S*h + w] = w[(c*S*S + S*w + h)*nOut + j]` (`S` the side of the last map);
//! later FC `W[j][n] = w[n*nOut + j]`. jAER's nets have no zero padding; `padding` is applied
//! to every conv layer (PRED18's network pads by 2).

mod xml;

use std::path::{Path, PathBuf};

use crate::arch::{Arch, ConvSpec, FcSpec};
use crate::model::{Layer, Model, ModelError};
use xml::Element;
pub use xml::XmlProblem;

/// What in a layer is not supported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Unsupported {
    /// An activation other than ReLU on a conv or hidden layer.
    #[error("activation other than relu")]
    Activation,
    /// Average pooling.
    #[error("pooling other than max")]
    AveragePooling,
    /// A pooling window other than 2.
    #[error("pooling window other than 2")]
    PoolWindow,
    /// A non-square input.
    #[error("non-square input")]
    NonSquareInput,
    /// A layer type or order outside `i (c p)+ ip* o`.
    #[error("layer type or order outside `i (c s)+ ip* o`")]
    Order,
    /// An array encoding other than `ASCII-float32` and `base64-single`.
    #[error("dt encoding other than ASCII-float32 and base64-single")]
    Encoding,
}

/// Why a jAER network does not import.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JaerError {
    /// The file cannot be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file is not well-formed XML.
    #[error("{}: XML at byte {offset}: {problem}", path.display())]
    Xml {
        /// The file.
        path: PathBuf,
        /// Byte offset.
        offset: usize,
        /// What is wrong.
        problem: XmlProblem,
    },
    /// The root is not `<Network>`.
    #[error("{}: root element <{found}> is not <Network>", path.display())]
    Root {
        /// The file.
        path: PathBuf,
        /// The root's name.
        found: String,
    },
    /// A layer lacks an element.
    #[error("{}: layer {layer}: element <{element}> is missing", path.display())]
    Missing {
        /// The file.
        path: PathBuf,
        /// The layer (`index` and `type`, e.g. `1 (c)`).
        layer: String,
        /// The element.
        element: &'static str,
    },
    /// An element does not hold a number, or an array value is not one.
    #[error("{}: layer {layer}: <{element}> value {index} is not a number", path.display())]
    Number {
        /// The file.
        path: PathBuf,
        /// The layer.
        layer: String,
        /// The element.
        element: &'static str,
        /// Index of the bad value in the element.
        index: usize,
    },
    /// A `base64-single` array is not base64 of whole f32.
    #[error("{}: layer {layer}: <{element}> is not base64 of little-endian f32", path.display())]
    Base64 {
        /// The file.
        path: PathBuf,
        /// The layer.
        layer: String,
        /// The element.
        element: &'static str,
    },
    /// An array has the wrong number of values.
    #[error("{}: layer {layer}: <{element}> has {found} values, expected {expected}", path.display())]
    Count {
        /// The file.
        path: PathBuf,
        /// The layer.
        layer: String,
        /// The element.
        element: &'static str,
        /// Values expected from the layer's sizes.
        expected: usize,
        /// Values found.
        found: usize,
    },
    /// Something this crate does not run.
    #[error("{}: layer {layer}: <{element}>: {what}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// The layer.
        layer: String,
        /// The element.
        element: &'static str,
        /// What.
        what: Unsupported,
    },
    /// The imported weights do not make a model (e.g. an input side not in 36, 54, 72).
    #[error("{}: {source}", path.display())]
    Model {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: ModelError,
    },
}

/// Imports a jAER network XML file, with `padding` pixels of zero padding on every conv layer.
pub fn import_jaer_xml(path: impl AsRef<Path>, padding: usize) -> Result<Model, JaerError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| JaerError::Io {
        path: path.to_owned(),
        source,
    })?;
    Importer { path }.import(&text, padding)
}

/// Parses jAER network XML text; `path` only names the source in errors.
pub fn parse_jaer_xml(path: &Path, text: &str, padding: usize) -> Result<Model, JaerError> {
    Importer { path }.import(text, padding)
}

struct Importer<'a> {
    path: &'a Path,
}

/// One `<Layer>` with its name for errors.
struct L<'e> {
    e: &'e Element,
    name: String,
    kind: String,
}

impl Importer<'_> {
    fn p(&self) -> PathBuf {
        self.path.to_owned()
    }

    fn import(&self, text: &str, padding: usize) -> Result<Model, JaerError> {
        let root = xml::parse(text).map_err(|e| JaerError::Xml {
            path: self.p(),
            offset: e.offset,
            problem: e.problem,
        })?;
        if root.name != "Network" {
            return Err(JaerError::Root {
                path: self.p(),
                found: root.name,
            });
        }
        let mut layers = Vec::new();
        for (n, e) in root
            .children
            .iter()
            .filter(|c| c.name == "Layer")
            .enumerate()
        {
            let index = e
                .child("index")
                .map_or(n.to_string(), |i| i.text.trim().to_owned());
            let kind = e
                .child("type")
                .map(|t| t.text.trim().to_owned())
                .unwrap_or_default();
            let name = format!("{index} ({kind})");
            let order: usize = index.parse().unwrap_or(n);
            layers.push((order, L { e, name, kind }));
        }
        layers.sort_by_key(|(i, _)| *i);
        let layers: Vec<L<'_>> = layers.into_iter().map(|(_, l)| l).collect();
        let order_err = |l: &L<'_>| JaerError::Unsupported {
            path: self.p(),
            layer: l.name.clone(),
            element: "type",
            what: Unsupported::Order,
        };
        let Some(input) = layers.first() else {
            return Err(JaerError::Missing {
                path: self.p(),
                layer: "0".into(),
                element: "Layer",
            });
        };
        if input.kind != "i" {
            return Err(order_err(input));
        }
        let side = self.int(input, "dimx")?;
        if self.int(input, "dimy")? != side {
            return Err(self.unsupported(input, "dimy", Unsupported::NonSquareInput));
        }
        let mut arch = Arch {
            input_side: side,
            conv: Vec::new(),
            fc: Vec::new(),
        };
        let (mut conv, mut fc) = (Vec::new(), Vec::new());
        let (mut channels, mut map_side) = (1, side);
        let mut rest = layers[1..].iter().peekable();
        while let Some(l) = rest.next_if(|l| l.kind == "c") {
            let (layer, spec) = self.conv(l, channels, padding)?;
            let pool = rest.next().filter(|p| p.kind == "s" || p.kind == "p");
            let pool = pool.ok_or_else(|| order_err(l))?;
            self.pool(pool)?;
            channels = spec.out_channels;
            map_side = (map_side + 2 * padding + 1)
                .saturating_sub(spec.kernel)
                .div_ceil(2);
            arch.conv.push(spec);
            conv.push(layer);
        }
        let mut inputs = channels * map_side * map_side;
        for l in rest {
            if l.kind != "ip" && l.kind != "o" {
                return Err(order_err(l));
            }
            if l.kind == "ip" {
                self.relu(l)?;
            }
            let first = fc.is_empty();
            let layer = self.fc(l, inputs, first.then_some((channels, map_side)))?;
            inputs = layer.bias.len();
            arch.fc.push(FcSpec {
                out_features: inputs,
            });
            fc.push(layer);
        }
        Model::new(arch, conv, fc).map_err(|source| JaerError::Model {
            path: self.p(),
            source,
        })
    }

    fn conv(
        &self,
        l: &L<'_>,
        channels: usize,
        padding: usize,
    ) -> Result<(Layer, ConvSpec), JaerError> {
        self.relu(l)?;
        let cin = self.int(l, "inputMaps")?;
        if cin != channels {
            return Err(self.count(l, "inputMaps", channels, cin));
        }
        let cout = self.int(l, "outputMaps")?;
        let k = self.int(l, "kernelSize")?;
        let bias = self.array(l, "biases", cout)?;
        let raw = self.array(l, "kernels", cin * cout * k * k)?;
        let mut weight = vec![0.0; cin * cout * k * k];
        for o in 0..cout {
            for i in 0..cin {
                for kh in 0..k {
                    for kw in 0..k {
                        weight[((o * cin + i) * k + kh) * k + kw] =
                            raw[(i * cout + o) * k * k + k * kw + kh];
                    }
                }
            }
        }
        Ok((
            Layer { weight, bias },
            ConvSpec {
                out_channels: cout,
                kernel: k,
                padding,
            },
        ))
    }

    fn pool(&self, l: &L<'_>) -> Result<(), JaerError> {
        let kind = self.text(l, "poolingType")?;
        if !kind.eq_ignore_ascii_case("max") {
            return Err(self.unsupported(l, "poolingType", Unsupported::AveragePooling));
        }
        if self.int(l, "averageOver")? != 2 {
            return Err(self.unsupported(l, "averageOver", Unsupported::PoolWindow));
        }
        Ok(())
    }

    /// A fully connected layer; `first` holds (channels, side) of the last map for the first.
    fn fc(
        &self,
        l: &L<'_>,
        inputs: usize,
        first: Option<(usize, usize)>,
    ) -> Result<Layer, JaerError> {
        let bias = self.array_any(l, "biases")?;
        let n_out = bias.len();
        let raw = self.array(l, "weights", inputs * n_out)?;
        let mut weight = vec![0.0; inputs * n_out];
        for j in 0..n_out {
            match first {
                Some((channels, s)) => {
                    for c in 0..channels {
                        for h in 0..s {
                            for w in 0..s {
                                weight[j * inputs + c * s * s + s * h + w] =
                                    raw[(c * s * s + s * w + h) * n_out + j];
                            }
                        }
                    }
                }
                None => {
                    for n in 0..inputs {
                        weight[j * inputs + n] = raw[n * n_out + j];
                    }
                }
            }
        }
        Ok(Layer { weight, bias })
    }

    fn relu(&self, l: &L<'_>) -> Result<(), JaerError> {
        let act = self.text(l, "activationFunction")?;
        if act.eq_ignore_ascii_case("relu") {
            Ok(())
        } else {
            Err(self.unsupported(l, "activationFunction", Unsupported::Activation))
        }
    }

    fn element<'e>(&self, l: &L<'e>, element: &'static str) -> Result<&'e Element, JaerError> {
        l.e.child(element).ok_or_else(|| JaerError::Missing {
            path: self.p(),
            layer: l.name.clone(),
            element,
        })
    }

    fn text<'e>(&self, l: &L<'e>, element: &'static str) -> Result<&'e str, JaerError> {
        Ok(self.element(l, element)?.text.trim())
    }

    fn int(&self, l: &L<'_>, element: &'static str) -> Result<usize, JaerError> {
        self.text(l, element)?
            .parse()
            .map_err(|_| JaerError::Number {
                path: self.p(),
                layer: l.name.clone(),
                element,
                index: 0,
            })
    }

    fn array(
        &self,
        l: &L<'_>,
        element: &'static str,
        expected: usize,
    ) -> Result<Vec<f32>, JaerError> {
        let values = self.array_any(l, element)?;
        if values.len() != expected {
            return Err(self.count(l, element, expected, values.len()));
        }
        Ok(values)
    }

    fn array_any(&self, l: &L<'_>, element: &'static str) -> Result<Vec<f32>, JaerError> {
        let e = self.element(l, element)?;
        match e.attrs.get("dt").map(String::as_str) {
            None | Some("ASCII-float32") => e
                .text
                .split_whitespace()
                .enumerate()
                .map(|(index, v)| {
                    v.parse::<f32>().map_err(|_| JaerError::Number {
                        path: self.p(),
                        layer: l.name.clone(),
                        element,
                        index,
                    })
                })
                .collect(),
            Some("base64-single") => {
                let bytes = base64(&e.text).filter(|b| b.len() % 4 == 0);
                let bytes = bytes.ok_or_else(|| JaerError::Base64 {
                    path: self.p(),
                    layer: l.name.clone(),
                    element,
                })?;
                Ok(bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect())
            }
            Some(_) => Err(self.unsupported(l, element, Unsupported::Encoding)),
        }
    }

    fn count(&self, l: &L<'_>, element: &'static str, expected: usize, found: usize) -> JaerError {
        JaerError::Count {
            path: self.p(),
            layer: l.name.clone(),
            element,
            expected,
            found,
        }
    }

    fn unsupported(&self, l: &L<'_>, element: &'static str, what: Unsupported) -> JaerError {
        JaerError::Unsupported {
            path: self.p(),
            layer: l.name.clone(),
            element,
            what,
        }
    }
}

/// Decodes standard base64 (whitespace ignored, `=` padding optional); `None` if malformed.
pub fn base64(text: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0);
    let mut ended = false;
    for c in text.bytes().filter(|c| !c.is_ascii_whitespace()) {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' => {
                ended = true;
                continue;
            }
            _ => return None,
        };
        if ended {
            return None;
        }
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    Some(out)
}

/// Encodes standard base64 with padding (for tests and tools writing jAER files).
pub fn base64_encode(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_every_tail_length() {
        for n in 0..10u8 {
            let bytes: Vec<u8> = (0..n).map(|i| i.wrapping_mul(37)).collect();
            assert_eq!(
                base64(&base64_encode(&bytes)).as_deref(),
                Some(bytes.as_slice())
            );
        }
        assert_eq!(base64("TWFu").as_deref(), Some(b"Man".as_slice()));
        assert_eq!(base64("T!Fu"), None);
    }
}
