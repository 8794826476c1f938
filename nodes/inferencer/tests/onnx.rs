//! The exported ONNX runs in onnxruntime (the peer) and agrees with the reference.

use predator_inferencer::{export_onnx, reference, Arch, ConvSpec, FcSpec, Model};

use crate::common::{frame, onnxruntime_python, script, TempDir};

#[test]
fn onnxruntime_runs_the_exported_network_as_the_reference_does() {
    let Some(python) = onnxruntime_python() else {
        return;
    };
    let dir = TempDir::new("onnx");
    let odd = Arch {
        input_side: 54,
        conv: vec![
            ConvSpec {
                out_channels: 6,
                kernel: 4,
                padding: 0,
            },
            ConvSpec {
                out_channels: 9,
                kernel: 3,
                padding: 1,
            },
        ],
        fc: vec![FcSpec { out_features: 12 }, FcSpec { out_features: 10 }],
    };
    for (n, arch) in [Arch::pred18(36), Arch::pred18(54), Arch::pred18(72), odd]
        .iter()
        .enumerate()
    {
        let model = Model::random(arch, 21 + n as u64).expect("model");
        let onnx = dir.join(&format!("m{n}.onnx"));
        export_onnx(&model, &onnx).expect("export");
        let input = frame(arch.inputs(), 5 + n as u64);
        let input_path = dir.join(&format!("x{n}.f32"));
        std::fs::write(
            &input_path,
            input
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>(),
        )
        .expect("write input");
        let output = std::process::Command::new(&python)
            .arg(script("ort_run.py"))
            .args([&onnx, &input_path])
            .output()
            .expect("run the peer");
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let got: Vec<f32> = serde_json::from_slice(&output.stdout).expect("json list");
        let want = reference::forward(&model, &input).expect("reference");
        assert_eq!(got.len(), want.len());
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-5,
                "net {n} output {k}: onnxruntime {g}, reference {w}"
            );
        }
    }
}
