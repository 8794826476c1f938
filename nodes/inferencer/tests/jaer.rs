//! jAER network XML import against a hand-made file with known values, in both encodings.

use std::path::Path;

use predator_inferencer::jaer::{base64_encode, parse_jaer_xml, Unsupported};
use predator_inferencer::{import_jaer_xml, JaerError};

use crate::common::TempDir;

/// Side of the input, conv maps, kernel, hidden and output widths of the hand-made net.
const SIDE: usize = 36;
const MAPS: usize = 2;
const K: usize = 3;
const HIDDEN: usize = 4;
const OUT: usize = 3;
/// Side of the pooled map with padding 1: 36 -> 36 -> 18.
const S: usize = 18;

/// Known values: element `n` of array `a` is `a + n / 1024` (exact in f32 and in ASCII).
fn values(a: usize, count: usize) -> Vec<f32> {
    (0..count).map(|n| a as f32 + n as f32 / 1024.0).collect()
}

fn array(tag: &str, v: &[f32], base64: bool, attrs: &str) -> String {
    if base64 {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        format!(
            "<{tag} {attrs} dt=\"base64-single\">{}</{tag}>",
            base64_encode(&bytes)
        )
    } else {
        let text: Vec<String> = v.iter().map(|x| x.to_string()).collect();
        format!(
            "<{tag} {attrs} dt=\"ASCII-float32\">{}</{tag}>",
            text.join(" ")
        )
    }
}

/// The hand-made network: input, conv 2@3x3 ReLU, max pool 2, ip 4 ReLU, output 3.
fn xml(base64: bool, activation: &str) -> String {
    let fc1_in = MAPS * S * S;
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- hand-made test network -->
<Network>
  <name>test</name><type>caffe_net</type><notes>none</notes><dob>2016</dob><nLayers>5</nLayers>
  <Layer><index>0</index><type>i</type><dimx>{SIDE}</dimx><dimy>{SIDE}</dimy><nUnits>{}</nUnits></Layer>
  <Layer><index>1</index><type>c</type><inputMaps>1</inputMaps><outputMaps>{MAPS}</outputMaps>
    <kernelSize>{K}</kernelSize><activationFunction>{activation}</activationFunction>
    {}
    {}
  </Layer>
  <Layer><index>2</index><type>s</type><poolingType>max</poolingType><averageOver>2</averageOver></Layer>
  <Layer><index>3</index><type>ip</type><activationFunction>relu</activationFunction>
    {}
    {}
  </Layer>
  <Layer><index>4</index><type>o</type><activationFunction>none</activationFunction>
    {}
    {}
  </Layer>
</Network>"#,
        SIDE * SIDE,
        array("biases", &values(1, MAPS), base64, ""),
        array("kernels", &values(2, MAPS * K * K), base64, ""),
        array(
            "weights",
            &values(3, fc1_in * HIDDEN),
            base64,
            &format!("cols=\"{HIDDEN}\" rows=\"{fc1_in}\"")
        ),
        array("biases", &values(4, HIDDEN), base64, ""),
        array(
            "weights",
            &values(5, HIDDEN * OUT),
            base64,
            &format!("cols=\"{OUT}\" rows=\"{HIDDEN}\"")
        ),
        array("biases", &values(6, OUT), base64, ""),
    )
}

#[test]
fn a_hand_made_network_imports_with_the_documented_index_mapping_in_both_encodings() {
    let dir = TempDir::new("jaer");
    let ascii = dir.join("ascii.xml");
    let b64 = dir.join("b64.xml");
    std::fs::write(&ascii, xml(false, "relu")).expect("write");
    std::fs::write(&b64, xml(true, "relu")).expect("write");
    let model = import_jaer_xml(&ascii, 1).expect("ASCII import");
    assert_eq!(import_jaer_xml(&b64, 1).expect("base64 import"), model);

    let arch = model.arch();
    assert_eq!(
        (
            arch.input_side,
            arch.conv[0].out_channels,
            arch.conv[0].kernel,
            arch.conv[0].padding
        ),
        (SIDE, MAPS, K, 1)
    );
    assert_eq!(
        arch.fc.iter().map(|f| f.out_features).collect::<Vec<_>>(),
        [HIDDEN, OUT]
    );

    // conv: K[o][i][kh][kw] = kernels[(i*nOut + o)*K*K + K*kw + kh].
    let kernels = values(2, MAPS * K * K);
    let conv = &model.conv()[0];
    for (o, kh, kw) in [(0, 0, 0), (1, 0, 2), (1, 2, 1), (0, 1, 2)] {
        assert_eq!(
            conv.weight[(o * K + kh) * K + kw],
            kernels[o * K * K + K * kw + kh],
            "K[{o}][0][{kh}][{kw}]"
        );
    }
    assert_eq!(
        conv.weight[K * K + 2],
        2.0 + 15.0 / 1024.0,
        "K[1][0][0][2] is kernels[15]"
    );
    assert_eq!(conv.bias, values(1, MAPS));

    // first FC: W1[j][c*S*S + S*h + w] = w[(c*S*S + S*w + h)*nOut + j].
    let w1 = values(3, MAPS * S * S * HIDDEN);
    let fc1 = &model.fc()[0];
    let n_in = MAPS * S * S;
    for (j, c, h, w) in [(0, 0, 0, 0), (3, 1, 2, 7), (2, 0, 17, 1), (1, 1, 5, 16)] {
        assert_eq!(
            fc1.weight[j * n_in + c * S * S + S * h + w],
            w1[(c * S * S + S * w + h) * HIDDEN + j],
            "W1[{j}][{c},{h},{w}]"
        );
    }
    // output FC: W2[j][n] = w[n*nOut + j].
    let w2 = values(5, HIDDEN * OUT);
    let fc2 = &model.fc()[1];
    for (j, n) in [(0, 0), (2, 1), (1, 3)] {
        assert_eq!(fc2.weight[j * HIDDEN + n], w2[n * OUT + j], "W2[{j}][{n}]");
    }
    assert_eq!(fc2.weight[2 * HIDDEN + 1], 5.0 + 5.0 / 1024.0);
    assert_eq!(fc2.bias, values(6, OUT));
}

#[test]
fn a_sigmoid_conv_layer_is_refused_naming_layer_and_element() {
    let e = parse_jaer_xml(Path::new("n.xml"), &xml(false, "sigmoid"), 1).expect_err("sigmoid");
    assert!(
        matches!(&e, JaerError::Unsupported { layer, element: "activationFunction", what: Unsupported::Activation, .. } if layer == "1 (c)"),
        "{e}"
    );
    assert!(
        e.to_string()
            .starts_with("n.xml: layer 1 (c): <activationFunction>"),
        "{e}"
    );
}

#[test]
fn an_array_of_the_wrong_length_is_refused_naming_layer_and_element() {
    let text = xml(false, "relu").replacen(
        "<kernelSize>3</kernelSize>",
        "<kernelSize>4</kernelSize>",
        1,
    );
    let e = parse_jaer_xml(Path::new("n.xml"), &text, 1).expect_err("count");
    assert!(
        matches!(&e, JaerError::Count { layer, element: "kernels", expected: 32, found: 18, .. } if layer == "1 (c)"),
        "{e}"
    );
    let no_pad = parse_jaer_xml(Path::new("n.xml"), &xml(false, "relu"), 0)
        .expect_err("no padding: 17x17 map");
    assert!(
        matches!(
            &no_pad,
            JaerError::Count {
                element: "weights",
                ..
            }
        ),
        "{no_pad}"
    );
    let bad = xml(false, "relu").replacen("1.0009766", "one", 1);
    assert!(matches!(
        parse_jaer_xml(Path::new("n.xml"), &bad, 1),
        Err(JaerError::Number {
            element: "biases",
            index: 1,
            ..
        })
    ));
}
