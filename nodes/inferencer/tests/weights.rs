//! safetensors: the round trip, and one clear error for each kind of bad file.

use std::path::Path;

use predator_inferencer::safetensors::parse;
use predator_inferencer::{Arch, ArchError, LoadError, Model};
use serde_json::Value;

use crate::common::TempDir;

fn model() -> Model {
    Model::random(&Arch::pred18(36), 11).expect("model")
}

/// The file's header as JSON, and its data section.
fn split(bytes: &[u8]) -> (serde_json::Map<String, Value>, Vec<u8>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header: Value = serde_json::from_slice(&bytes[8..8 + n]).expect("json");
    (
        header.as_object().expect("object").clone(),
        bytes[8 + n..].to_vec(),
    )
}

fn join(header: &serde_json::Map<String, Value>, data: &[u8]) -> Vec<u8> {
    let text = Value::Object(header.clone()).to_string().into_bytes();
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend(text);
    out.extend(data);
    out
}

fn load(bytes: &[u8]) -> LoadError {
    parse(Path::new("w.safetensors"), bytes).expect_err("a bad file")
}

#[test]
fn a_saved_model_loads_back_identical() {
    let dir = TempDir::new("roundtrip");
    let path = dir.join("w.safetensors");
    let m = model();
    m.save(&path).expect("save");
    assert_eq!(Model::load(&path).expect("load"), m);
    let info = m.info();
    assert_eq!(info.parameters, 168_390);
    assert_eq!(info.macs_per_frame, 2_107_000);
    assert!(info.architecture.contains("conv2 20@5x5 pad 2"), "{info}");
}

#[test]
fn a_missing_file_names_the_file() {
    let e = Model::load("/nonexistent/w.safetensors").expect_err("missing");
    assert!(matches!(e, LoadError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/w.safetensors"), "{e}");
}

#[test]
fn a_missing_tensor_is_named() {
    let (mut header, data) = split(&model().to_safetensors());
    header.remove("fc1.bias");
    let e = load(&join(&header, &data));
    assert!(
        matches!(&e, LoadError::MissingTensor { tensor, .. } if tensor == "fc1.bias"),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("w.safetensors: tensor fc1.bias is missing"),
        "{e}"
    );
}

#[test]
fn a_wrong_shape_is_named_with_both_shapes() {
    let (mut header, data) = split(&model().to_safetensors());
    header["conv2.weight"]["shape"] = serde_json::json!([20, 10, 25]);
    let e = load(&join(&header, &data));
    assert!(
        matches!(&e, LoadError::Shape { tensor, expected, .. } if tensor == "conv2.weight" && expected == &[20, 10, 5, 5]),
        "{e}"
    );
}

#[test]
fn a_truncated_file_is_an_error_naming_the_tensor_cut() {
    let bytes = model().to_safetensors();
    let e = load(&bytes[..bytes.len() - 100]);
    assert!(
        matches!(&e, LoadError::TensorData { tensor, .. } if tensor == "fc2.weight"),
        "{e}"
    );
    let e = load(&bytes[..20]);
    assert!(matches!(e, LoadError::TruncatedHeader { .. }), "{e}");
    let e = load(&bytes[..3]);
    assert!(
        matches!(e, LoadError::TruncatedHeader { needed: 8, .. }),
        "{e}"
    );
}

#[test]
fn nan_and_infinite_values_are_named_with_their_index() {
    let (header, data) = split(&model().to_safetensors());
    let begin = header["conv1.bias"]["data_offsets"][0]
        .as_u64()
        .expect("offset") as usize;
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut d = data.clone();
        d[begin + 12..begin + 16].copy_from_slice(&bad.to_le_bytes());
        let e = load(&join(&header, &d));
        assert!(
            matches!(&e, LoadError::NonFinite { tensor, index: 3, .. } if tensor == "conv1.bias"),
            "{e}"
        );
    }
}

#[test]
fn an_input_side_of_40_is_refused() {
    let (mut header, data) = split(&model().to_safetensors());
    let mut arch = Arch::pred18(36);
    arch.input_side = 40;
    header["__metadata__"]["predator.arch"] =
        Value::String(serde_json::to_string(&arch).expect("json"));
    let e = load(&join(&header, &data));
    assert!(
        matches!(
            e,
            LoadError::Arch {
                source: ArchError::InputSide { side: 40 },
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_file_without_architecture_or_with_other_dtypes_or_tensors_is_refused() {
    let (header, data) = split(&model().to_safetensors());
    let mut h = header.clone();
    h.remove("__metadata__");
    assert!(matches!(
        load(&join(&h, &data)),
        LoadError::MissingArch { .. }
    ));
    let mut h = header.clone();
    h["fc2.weight"]["dtype"] = Value::String("F16".into());
    assert!(matches!(load(&join(&h, &data)), LoadError::Dtype { .. }));
    let mut h = header.clone();
    h.insert("fc3.weight".into(), header["fc2.bias"].clone());
    let e = load(&join(&h, &data));
    assert!(
        matches!(&e, LoadError::UnexpectedTensor { tensor, .. } if tensor == "fc3.weight"),
        "{e}"
    );
    assert!(matches!(
        load(b"\x04\0\0\0\0\0\0\0{{{{"),
        LoadError::Header { .. }
    ));
}

#[test]
fn read_arch_takes_the_architecture_from_the_header_alone() {
    let dir = TempDir::new("readarch");
    let path = dir.join("w.safetensors");
    let mut arch = Arch::pred18(54);
    arch.fc[0].out_features = 50;
    let bytes = Model::random(&arch, 2).expect("model").to_safetensors();
    // Tensor data cut short: the model does not load, the header still gives the arch.
    std::fs::write(&path, &bytes[..bytes.len() - 100]).expect("write");
    assert!(Model::load(&path).is_err());
    assert_eq!(predator_inferencer::read_arch(&path).expect("arch"), arch);
    // A file that ends inside the header, and one with no file at all, are errors naming it.
    std::fs::write(&path, &bytes[..40]).expect("write");
    let e = predator_inferencer::read_arch(&path).expect_err("truncated");
    assert!(
        matches!(e, LoadError::TruncatedHeader { len: 40, .. }),
        "{e}"
    );
    std::fs::write(&path, &bytes[..5]).expect("write");
    let e = predator_inferencer::read_arch(&path).expect_err("truncated");
    assert!(
        matches!(e, LoadError::TruncatedHeader { needed: 8, .. }),
        "{e}"
    );
    let missing = dir.join("none.safetensors");
    let e = predator_inferencer::read_arch(&missing).expect_err("missing");
    assert!(e.to_string().contains("none.safetensors"), "{e}");
}
