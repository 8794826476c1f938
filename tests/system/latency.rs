//! Latency from the sensor along the chain, as `predator status --latency` and the launch
//! report show it.

use std::path::Path;

use serde_json::Value;

use crate::harness::*;

/// The chain's stages are the pipeline's, in data-flow order.
fn assert_chain_order(chain: &[Value], context: &str) {
    let stages: Vec<&str> = chain
        .iter()
        .filter(|l| l["in_chain"] == true)
        .map(|l| l["stage"].as_str().unwrap_or("?"))
        .collect();
    let want = [
        "sensor",
        "accumulator",
        "inferencer",
        "extractor",
        "controller",
    ];
    assert_eq!(stages, want, "{context}");
}

/// The chain's stages in data-flow order, each with samples and finite, ordered percentiles.
fn assert_ordered_chain(chain: &[Value], context: &str) {
    assert_chain_order(chain, context);
    for l in chain.iter().filter(|l| l["in_chain"] == true) {
        assert!(l["samples"].as_u64().unwrap_or(0) > 0, "{l}: {context}");
        let p: Vec<f64> = ["p50_us", "p90_us", "p99_us"]
            .iter()
            .map(|k| l[*k].as_f64().unwrap_or(f64::NAN))
            .collect();
        assert!(p.iter().all(|v| v.is_finite() && *v >= 0.0), "{l}");
        assert!(p[0] <= p[1] && p[1] <= p[2], "{l}");
    }
    let controller = chain.iter().find(|l| l["stage"] == "controller");
    assert_eq!(
        controller.map(|l| &l["at"]),
        Some(&Value::from("Twist written on cmd_vel"))
    );
}

/// The shipped simulation (every stage of the chain, DDS on loopback in its own domain):
/// `status --latency --json` lists the chain in data-flow order, each stage with finite,
/// ordered percentiles over its last interval, and the launch report carries the same.
#[test]
fn a_running_chain_reports_ordered_finite_latency_percentiles_per_stage() {
    let s = Scratch::new("latency");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sim.toml");
    let mut launch = Launch::start(&config, &s.name, &["--json"]);
    launch.wait_running(&[
        "sensor",
        "accumulator",
        "inferencer",
        "extractor",
        "controller",
    ]);
    let chain = wait_for("latencies from every stage of the chain", || {
        let out = run(&["status", "--latency", "--json", "--name", &s.name]);
        let v: Value = serde_json::from_slice(&out.stdout).ok()?;
        let chain = v["latency"].as_array()?.clone();
        chain
            .iter()
            .filter(|l| l["in_chain"] == true)
            .all(|l| l["samples"].as_u64().is_some_and(|n| n > 0))
            .then_some(chain)
    });
    assert_ordered_chain(&chain, "status --latency --json");
    let text = run_ok(&["status", "--latency", "--name", &s.name]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("Twist written on cmd_vel"), "{text}");

    run_ok(&["stop", "--name", &s.name]);
    let out = launch.wait_exit();
    let report: Value = serde_json::from_slice(&out.stdout).expect("the report is JSON");
    let chain = report["latency_chain"].as_array().expect("latency_chain");
    // The report is the last interval before the stop: every stage is there, in order; the
    // percentiles of a stage that published nothing in that interval are null.
    assert_chain_order(chain, &report.to_string());
    for l in chain {
        if l["samples"].as_u64().unwrap_or(0) > 0 {
            let (p50, p99) = (l["p50_us"].as_f64(), l["p99_us"].as_f64());
            assert!(p50.is_some_and(|a| p99.is_some_and(|b| a <= b)), "{l}");
        } else {
            assert!(l["p50_us"].is_null(), "{l}");
        }
    }
}
