//! Instances with different names share nothing.

use crate::harness::*;

#[test]
fn two_instances_run_side_by_side_without_seeing_each_others_data() {
    let a = Scratch::new("isoa");
    let b = Scratch::new("isob");
    // Same config, told apart by the sensor size each instance's events carry.
    let base = pipeline_config(2.0, 1000);
    let cfg_a = a.write(
        "p.toml",
        &base.replace("batch_period_ms", "width = 240\nbatch_period_ms"),
    );
    let cfg_b = b.write(
        "p.toml",
        &base.replace("batch_period_ms", "width = 128\nbatch_period_ms"),
    );
    let mut la = Launch::start(&cfg_a, &a.name, &[]);
    let mut lb = Launch::start(&cfg_b, &b.name, &[]);
    la.wait_running(&["sensor", "accumulator"]);
    lb.wait_running(&["sensor", "accumulator"]);

    for (name, width) in [(&a.name, 240), (&b.name, 128)] {
        let lines = probe(name, "dvs/events", 20);
        assert!(
            lines.iter().all(|l| l["width"] == width),
            "{name}: {lines:?}"
        );
    }
    // Stopping one leaves the other untouched.
    let before = status(&b.name).unwrap();
    run_ok(&["stop", "--name", &a.name]);
    assert!(la.wait_exit().status.success());
    let after = status(&b.name).unwrap();
    assert_eq!(pid_of(&after, "sensor"), pid_of(&before, "sensor"));
    assert_eq!(probe(&b.name, "cnn/input", 1).len(), 1);
    assert!(lb.running());
}
