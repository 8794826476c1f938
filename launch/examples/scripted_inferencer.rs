//! A stand-in for the CNN inferencer: publishes a scripted sequence of CNN outputs on
//! `cnn/output`, so the extractor and controller can be run (and tested) before a network is.
//!
//! It is an example of a swapped-in stage: any program that speaks the services can take a
//! node's place in a launch config. Run it as an external command:
//!
//! ```toml
//! [nodes.inferencer]
//! command = ["target/release/examples/scripted_inferencer"]
//! [nodes.inferencer.params]
//! rate_hz = 100.0
//! steps = [{ class = "L:M", ms = 500 }, { class = "C:XL", ms = 500 }]
//! ```
//!
//! The launcher passes `params` as JSON in `PREDATOR_PARAMS`. Each step holds one class (one of
//! `L:S` .. `R:XL` and `N`) with probability `confidence` (the rest shared by the other nine)
//! for `ms` milliseconds; the script then starts again (`repeat = true`) or holds its last step.

use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use predator_messages::{topic, Stamp, CNN_OUTPUTS, CNN_OUTPUT_NAMES};
use predator_runtime::{
    clock, Bounds, Flow, ParamError, RuntimeError, StageNode, StageParams, Wake,
};
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Step {
    class: String,
    ms: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct Script {
    rate_hz: f64,
    confidence: f32,
    repeat: bool,
    steps: Vec<Step>,
}

impl Default for Script {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            confidence: 0.91,
            repeat: true,
            steps: vec![Step {
                class: "C:M".into(),
                ms: 1000.0,
            }],
        }
    }
}

impl StageParams for Script {
    fn validate(&self) -> Result<(), ParamError> {
        ParamError::check("rate_hz", self.rate_hz, Bounds::positive(10_000.0))?;
        ParamError::check(
            "confidence",
            f64::from(self.confidence),
            Bounds::closed(0.0, 1.0),
        )?;
        ParamError::check("steps", self.steps.len() as f64, Bounds::at_least(1.0))?;
        for (i, step) in self.steps.iter().enumerate() {
            ParamError::check_one_of(&format!("steps.{i}.class"), &*step.class, &CNN_OUTPUT_NAMES)?;
            ParamError::check(
                &format!("steps.{i}.ms"),
                step.ms,
                Bounds::positive(f64::MAX),
            )?;
        }
        Ok(())
    }
}

fn main() -> Result<(), RuntimeError> {
    predator_runtime::logging::init("scripted_inferencer");
    let (node, script) = StageNode::<ipc::Service>::from_launcher::<Script>("scripted_inferencer")?;
    let steps: Vec<(usize, Duration)> = script
        .steps
        .iter()
        .map(|s| {
            let class = CNN_OUTPUT_NAMES.iter().position(|n| *n == s.class);
            (
                class.unwrap_or(CNN_OUTPUT_NAMES.len() - 1),
                Duration::from_secs_f64(s.ms / 1000.0),
            )
        })
        .collect();
    let total: Duration = steps.iter().map(|s| s.1).sum();

    let output = node.output(topic::CNN_OUTPUT)?;
    let start = Instant::now();
    let rest = (1.0 - script.confidence) / (CNN_OUTPUTS - 1) as f32;
    node.run(
        &[],
        Some(Duration::from_secs_f64(1.0 / script.rate_hz)),
        |wake| -> Result<Flow, RuntimeError> {
            if wake != Wake::Tick {
                return Ok(Flow::Continue);
            }
            let elapsed = start.elapsed();
            let mut t = if script.repeat {
                Duration::from_nanos((elapsed.as_nanos() % total.as_nanos().max(1)) as u64)
            } else {
                elapsed
            };
            let mut class = steps[steps.len() - 1].0;
            for &(c, d) in &steps {
                if t < d {
                    class = c;
                    break;
                }
                t -= d;
            }
            let origin = Stamp {
                origin_t_us: elapsed.as_micros() as i64,
                origin_host_ns: clock::now_host_ns(),
                ..Stamp::default()
            };
            output.publish(&origin, |m| {
                m.input_seq = 0;
                m.inference_us = 0;
                m.input_origin = 0;
                m.reserved = [0; 3];
                m.probabilities = [rest; CNN_OUTPUTS];
                m.probabilities[class] = script.confidence;
            })?;
            Ok(Flow::Continue)
        },
    )?;
    Ok(())
}
