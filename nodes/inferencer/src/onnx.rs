//! ONNX export (opset 13), the protobuf encoded by hand: `input` `1x1xSxS` float ->
//! (Conv, Relu, MaxPool with `ceil_mode = 1`) per conv block -> Flatten -> (Gemm, Relu)... ->
//! Gemm -> Softmax -> `probabilities` `1xN`.

use std::path::{Path, PathBuf};

use crate::arch::{conv_name, fc_name};
use crate::model::Model;

/// Why the ONNX file cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OnnxError {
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

/// Writes `model` as an ONNX file.
pub fn export_onnx(model: &Model, path: impl AsRef<Path>) -> Result<(), OnnxError> {
    let path = path.as_ref();
    std::fs::write(path, onnx_bytes(model)).map_err(|source| OnnxError::Io {
        path: path.to_owned(),
        source,
    })
}

/// The ONNX `ModelProto` of `model`.
pub fn onnx_bytes(model: &Model) -> Vec<u8> {
    let arch = model.arch();
    let mut graph = Vec::new();
    let mut prev = "input".to_string();
    for (n, s) in arch.conv_shapes().iter().enumerate() {
        let name = conv_name(n);
        let (w, b) = (format!("{name}.weight"), format!("{name}.bias"));
        let k = s.kernel as i64;
        let p = s.padding as i64;
        let conv_out = format!("{name}.out");
        let attrs = [
            ints_attr("kernel_shape", &[k, k]),
            ints_attr("pads", &[p, p, p, p]),
            ints_attr("strides", &[1, 1]),
            ints_attr("dilations", &[1, 1]),
            int_attr("group", 1),
        ];
        node(
            &mut graph,
            "Conv",
            &name,
            &[&prev, &w, &b],
            &conv_out,
            &attrs,
        );
        let relu_out = format!("{name}.relu");
        node(
            &mut graph,
            "Relu",
            &format!("{name}_relu"),
            &[&conv_out],
            &relu_out,
            &[],
        );
        let pool_out = format!("{name}.pool");
        let attrs = [
            ints_attr("kernel_shape", &[2, 2]),
            ints_attr("strides", &[2, 2]),
            ints_attr("pads", &[0, 0, 0, 0]),
            int_attr("ceil_mode", 1),
        ];
        node(
            &mut graph,
            "MaxPool",
            &format!("{name}_pool"),
            &[&relu_out],
            &pool_out,
            &attrs,
        );
        prev = pool_out;
    }
    node(
        &mut graph,
        "Flatten",
        "flatten",
        &[&prev],
        "flat",
        &[int_attr("axis", 1)],
    );
    prev = "flat".into();
    let fcs = arch.fc_shapes();
    for n in 0..fcs.len() {
        let name = fc_name(n);
        let (w, b) = (format!("{name}.weight"), format!("{name}.bias"));
        let out = format!("{name}.out");
        let attrs = [
            int_attr("transB", 1),
            float_attr("alpha", 1.0),
            float_attr("beta", 1.0),
        ];
        node(&mut graph, "Gemm", &name, &[&prev, &w, &b], &out, &attrs);
        prev = out;
        if n + 1 < fcs.len() {
            let relu = format!("{name}.relu");
            node(
                &mut graph,
                "Relu",
                &format!("{name}_relu"),
                &[&prev],
                &relu,
                &[],
            );
            prev = relu;
        }
    }
    node(
        &mut graph,
        "Softmax",
        "softmax",
        &[&prev],
        "probabilities",
        &[int_attr("axis", 1)],
    );
    bytes_field(&mut graph, 2, b"predator");
    for (name, shape, values) in model.tensors() {
        let mut t = Vec::new();
        for &d in &shape {
            varint_field(&mut t, 1, d as u64);
        }
        varint_field(&mut t, 2, 1); // FLOAT
        bytes_field(&mut t, 8, name.as_bytes());
        let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        bytes_field(&mut t, 9, &raw);
        bytes_field(&mut graph, 5, &t);
    }
    let side = arch.input_side as u64;
    bytes_field(&mut graph, 11, &value_info("input", &[1, 1, side, side]));
    bytes_field(
        &mut graph,
        12,
        &value_info("probabilities", &[1, arch.outputs() as u64]),
    );

    let mut out = Vec::new();
    varint_field(&mut out, 1, 7); // ir_version 7 (opset 13)
    bytes_field(&mut out, 2, b"predator-inferencer");
    bytes_field(&mut out, 3, env!("CARGO_PKG_VERSION").as_bytes());
    bytes_field(&mut out, 7, &graph);
    let mut opset = Vec::new();
    bytes_field(&mut opset, 1, b"");
    varint_field(&mut opset, 2, 13);
    bytes_field(&mut out, 8, &opset);
    out
}

/// Appends a `NodeProto` (graph field 1).
fn node(
    graph: &mut Vec<u8>,
    op: &str,
    name: &str,
    inputs: &[&str],
    output: &str,
    attrs: &[Vec<u8>],
) {
    let mut n = Vec::new();
    for i in inputs {
        bytes_field(&mut n, 1, i.as_bytes());
    }
    bytes_field(&mut n, 2, output.as_bytes());
    bytes_field(&mut n, 3, name.as_bytes());
    bytes_field(&mut n, 4, op.as_bytes());
    for a in attrs {
        bytes_field(&mut n, 5, a);
    }
    bytes_field(graph, 1, &n);
}

/// An `AttributeProto` of type INTS (7).
fn ints_attr(name: &str, values: &[i64]) -> Vec<u8> {
    let mut a = Vec::new();
    bytes_field(&mut a, 1, name.as_bytes());
    for &v in values {
        varint_field(&mut a, 8, v as u64);
    }
    varint_field(&mut a, 20, 7);
    a
}

/// An `AttributeProto` of type INT (2).
fn int_attr(name: &str, value: i64) -> Vec<u8> {
    let mut a = Vec::new();
    bytes_field(&mut a, 1, name.as_bytes());
    varint_field(&mut a, 3, value as u64);
    varint_field(&mut a, 20, 2);
    a
}

/// An `AttributeProto` of type FLOAT (1).
fn float_attr(name: &str, value: f32) -> Vec<u8> {
    let mut a = Vec::new();
    bytes_field(&mut a, 1, name.as_bytes());
    key(&mut a, 2, 5);
    a.extend(value.to_le_bytes());
    varint_field(&mut a, 20, 1);
    a
}

/// A `ValueInfoProto` of a float tensor of fixed shape.
fn value_info(name: &str, dims: &[u64]) -> Vec<u8> {
    let mut shape = Vec::new();
    for &d in dims {
        let mut dim = Vec::new();
        varint_field(&mut dim, 1, d);
        bytes_field(&mut shape, 1, &dim);
    }
    let mut tensor = Vec::new();
    varint_field(&mut tensor, 1, 1); // FLOAT
    bytes_field(&mut tensor, 2, &shape);
    let mut ty = Vec::new();
    bytes_field(&mut ty, 1, &tensor);
    let mut v = Vec::new();
    bytes_field(&mut v, 1, name.as_bytes());
    bytes_field(&mut v, 2, &ty);
    v
}

/// A field key: number and wire type.
fn key(out: &mut Vec<u8>, field: u32, wire: u8) {
    varint(out, (u64::from(field) << 3) | u64::from(wire));
}

/// A base-128 varint.
fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A varint field (wire type 0).
fn varint_field(out: &mut Vec<u8>, field: u32, v: u64) {
    key(out, field, 0);
    varint(out, v);
}

/// A length-delimited field (wire type 2).
fn bytes_field(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    key(out, field, 2);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_encode_as_protobuf_does() {
        let mut out = Vec::new();
        varint(&mut out, 300);
        assert_eq!(out, [0xAC, 0x02]);
        let mut out = Vec::new();
        varint(&mut out, 1);
        assert_eq!(out, [1]);
    }
}
