//! The CNN inferencer stage under the launcher, flooded: a recorded trial's CNN inputs replayed
//! as fast as the replay can publish them, faster than any forward pass.

use std::path::Path;

use crate::harness::*;

/// Every input is either answered or counted: the stage takes the newest input each time it is
/// free, and what it skipped shows in `status` as dropped, so outputs + dropped = inputs sent.
#[test]
fn a_flooded_inferencer_answers_the_newest_inputs_and_counts_every_one_it_skipped() {
    let a = Scratch::new("infrec");
    let trial = a.dir.join("inputs.mcap");
    {
        // 100k events/s in frames of 500 events: 200 CNN inputs a second.
        let cfg = a.write("a.toml", &pipeline_config(1.0, 500));
        let mut launch = Launch::start(&cfg, &a.name, &[]);
        launch.wait_running(&["sensor", "accumulator"]);
        probe(&a.name, "cnn/input", 1);
        run_ok(&[
            "record",
            "--json",
            "--name",
            &a.name,
            "--out",
            trial.to_str().unwrap(),
            "--duration",
            "2",
            "cnn/input",
        ]);
    }

    let b = Scratch::new("infer");
    let weights = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pred18.safetensors");
    let cfg = b.write(
        "b.toml",
        &format!(
            "name = \"unused\"\n[nodes.inferencer]\nstage = \"inferencer\"\n\
             [nodes.inferencer.params]\nweights = {:?}\n",
            weights.display().to_string()
        ),
    );
    let mut launch = Launch::start(&cfg, &b.name, &[]);
    launch.wait_running(&["inferencer"]);
    let summary = replay(
        &b.name,
        &trial,
        &["--services", "cnn/input", "--speed", "1000"],
    );
    let sent = summary["published"]["cnn/input"].as_u64().unwrap();
    assert!(sent >= 100, "{sent} inputs replayed");
    let n = wait_for("the inferencer to account for every input", || {
        let s = status(&b.name)?;
        let n = node(&s, "inferencer")?.clone();
        let counted =
            n["samples_out"].as_u64()? + n["dropped"].as_u64()? + n["rejected"].as_u64()?;
        (counted == sent).then_some(n)
    });
    eprintln!("inferencer after {sent} inputs: {n}");
    assert!(n["samples_out"].as_u64().unwrap() > 0, "{n}");
    assert!(
        n["dropped"].as_u64().unwrap() > 0,
        "a flood with nothing skipped: {n}"
    );
    assert_eq!(n["rejected"], 0, "{n}");
    assert_eq!(n["restarts"], 0, "{n}");
}

/// A jAER network XML in PRED18's layout, ASCII-encoded: input 36x36, conv 1@1x1 (weight 1, bias
/// 0) with ReLU, max pool 2, ip 2 with ReLU, output 10; every FC weight `w`, every bias 0.
fn jaer_xml(w: f32) -> String {
    let ascii = |tag: &str, n: usize, v: f32, attrs: &str| {
        let values = vec![v.to_string(); n].join(" ");
        format!("<{tag} {attrs} dt=\"ASCII-float32\">{values}</{tag}>")
    };
    let pooled = 18 * 18;
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<Network>
  <name>t</name><type>caffe_net</type><notes>n</notes><dob>2016</dob><nLayers>5</nLayers>
  <Layer><index>0</index><type>i</type><dimx>36</dimx><dimy>36</dimy><nUnits>1296</nUnits></Layer>
  <Layer><index>1</index><type>c</type><inputMaps>1</inputMaps><outputMaps>1</outputMaps>
    <kernelSize>1</kernelSize><activationFunction>relu</activationFunction>{}{}</Layer>
  <Layer><index>2</index><type>s</type><poolingType>max</poolingType><averageOver>2</averageOver></Layer>
  <Layer><index>3</index><type>ip</type><activationFunction>relu</activationFunction>{}{}</Layer>
  <Layer><index>4</index><type>o</type><activationFunction>none</activationFunction>{}{}</Layer>
</Network>"#,
        ascii("biases", 1, 0.0, ""),
        ascii("kernels", 1, 1.0, ""),
        ascii(
            "weights",
            pooled * 2,
            w,
            &format!("cols=\"2\" rows=\"{pooled}\"")
        ),
        ascii("biases", 2, 0.0, ""),
        ascii("weights", 2 * 10, w, "cols=\"10\" rows=\"2\""),
        ascii("biases", 10, 0.0, ""),
    )
}

/// The model tools as a user runs them: `model info` (text and JSON), `model export-onnx`,
/// `model import-jaer` and `eval --json --plots` on a labelled recording, with the documented
/// keys and pictures.
#[test]
fn the_model_tools_run_as_commands() {
    let s = Scratch::new("mtools");
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pred18.safetensors");
    let shipped = shipped.to_str().unwrap();
    let text = run_ok(&["model", "info", shipped]).stdout;
    let text = String::from_utf8_lossy(&text);
    assert!(text.contains("conv2 20@5x5 pad 2"), "{text}");
    assert!(text.contains("parameters: 168390"), "{text}");
    assert!(text.contains("multiply-adds per frame: 2107000"), "{text}");
    let info: serde_json::Value =
        serde_json::from_slice(&run_ok(&["model", "info", shipped, "--json"]).stdout).unwrap();
    assert_eq!(info["input_side"], 36);
    assert_eq!(info["parameters"], 168390);

    // ONNX: the file holds every weight (168390 f32) and names the graph's ends.
    let onnx = s.dir.join("w.onnx");
    run_ok(&[
        "model",
        "export-onnx",
        shipped,
        "--out",
        onnx.to_str().unwrap(),
    ]);
    let bytes = std::fs::read(&onnx).unwrap();
    assert!(bytes.len() > 168_390 * 4, "{} bytes", bytes.len());
    let has = |needle: &[u8]| bytes.windows(needle.len()).any(|w| w == needle);
    assert!(has(b"input") && has(b"probabilities") && has(b"fc2.weight"));

    // jAER's XML: imported with its shapes, then described by `model info`.
    let xml = s.write("net.xml", &jaer_xml(0.25));
    let imported = s.dir.join("net.safetensors");
    run_ok(&[
        "model",
        "import-jaer",
        xml.to_str().unwrap(),
        "--out",
        imported.to_str().unwrap(),
    ]);
    let info: serde_json::Value = serde_json::from_slice(
        &run_ok(&["model", "info", imported.to_str().unwrap(), "--json"]).stdout,
    )
    .unwrap();
    assert_eq!(info["input_side"], 36);
    // conv 1 + 1, fc1 324 * 2 + 2, fc2 2 * 10 + 10.
    assert_eq!(info["parameters"], 2 + 650 + 30, "{info}");
    let arch = info["architecture"].as_str().unwrap();
    assert!(
        arch.contains("fc1 324 -> 2") && arch.contains("fc2 2 -> 10"),
        "{arch}"
    );

    // eval on a labelled recording (the synthetic scene with APS frames and its labels).
    let rec = crate::recordings::synth_with(&s, "2", "20");
    let plots = s.dir.join("plots");
    let out = run_ok(&[
        "eval",
        shipped,
        rec.to_str().unwrap(),
        "--json",
        "--plots",
        plots.to_str().unwrap(),
    ]);
    let eval: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "accuracy",
        "accuracy_dvs",
        "accuracy_aps",
        "confusion",
        "bearing_mae_deg",
        "bearing_mae_pct_fov",
        "inputs",
    ] {
        assert!(eval.get(key).is_some(), "no `{key}` in {eval}");
    }
    assert!(eval["inputs"].as_u64().unwrap() > 20, "{eval}");
    let accuracy = eval["accuracy"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&accuracy), "{eval}");
    let confusion = eval["confusion"].as_array().unwrap();
    assert_eq!(confusion.len(), 10);
    for row in confusion {
        let row = row.as_array().unwrap();
        assert_eq!(row.len(), 10);
        let sum: f64 = row.iter().map(|v| v.as_f64().unwrap()).sum();
        // A true class with inputs sums to one; one without them is all zeros.
        assert!(sum.abs() < 1e-9 || (sum - 1.0).abs() < 1e-6, "{row:?}");
    }
    for png in ["confusion.png", "bearing.png"] {
        let bytes = std::fs::read(plots.join(png)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{png}");
    }
}
