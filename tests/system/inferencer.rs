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
