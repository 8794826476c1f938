//! The extractor stage's entry point: CNN outputs in, prey positions out.

use std::time::Duration;

use iceoryx2::prelude::ipc;
use predator_messages::{topic, CnnOutput, PreyPosition};
use predator_runtime::{clock, Flow, RuntimeError, StageNode, Wake};

use crate::{Extractor, ExtractorParams};

/// CNN outputs taken per wake-up before the loop serves its timers again.
const MAX_OUTPUTS_PER_WAKE: usize = 64;
/// Upstream silence after which the CNN output input is reported stale.
const INPUT_DEADLINE: Duration = Duration::from_millis(500);

/// Runs the extractor stage with `params_json` (the launcher's `PREDATOR_PARAMS`) until
/// SIGTERM.
pub fn run(params_json: &str) -> Result<(), RuntimeError> {
    let params: ExtractorParams = serde_json::from_str(params_json)
        .map_err(|e| RuntimeError::Stage(format!("extractor params: {e}")))?;
    let mut extractor = Extractor::new(&params).map_err(|e| RuntimeError::Stage(e.to_string()))?;
    let node = StageNode::<ipc::Service>::from_env()?;
    let outputs = node.input::<CnnOutput>(topic::CNN_OUTPUT, Some(INPUT_DEADLINE))?;
    let positions = node.output::<PreyPosition>(topic::PREY_POSITION)?;
    let mut last_origin_t_us: Option<i64> = None;

    node.run(&[&outputs], None, |wake| {
        if wake != Wake::Input(0) {
            return Ok(Flow::Continue);
        }
        let mut failure = None;
        // Every output in order, not only the newest: the filters run over the sequence.
        outputs.drain(MAX_OUTPUTS_PER_WAKE, |output| {
            // Sensor time going backwards is a new recording (a loop, a restarted source):
            // the decision history of the old one must not constrain the new one.
            if last_origin_t_us.is_some_and(|t| output.stamp.origin_t_us < t) {
                tracing::info!("sensor time went backwards: extractor state reset");
                extractor.reset();
            }
            last_origin_t_us = Some(output.stamp.origin_t_us);
            match extractor.push(output, clock::now_host_ns()) {
                Ok(Some(position)) => {
                    if failure.is_none() {
                        failure = positions.publish(&output.stamp, |m| *m = position).err();
                    }
                }
                // Unchanged and within the keep-alive: nothing to say.
                Ok(None) => node.counters().discarded(1),
                Err(e) => {
                    node.counters().rejected();
                    tracing::warn!(error = %e, seq = output.stamp.seq, "CNN output rejected");
                }
            }
        })?;
        match failure {
            Some(e) => Err(e),
            None => Ok(Flow::Continue),
        }
    })?;
    Ok(())
}
