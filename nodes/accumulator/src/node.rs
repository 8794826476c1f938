//! The accumulator stage's entry point: DVS event batches in, CNN inputs out.

use std::time::Duration;

use iceoryx2::prelude::ipc;
use predator_messages::{topic, CnnInput, BATCH_END_OF_STREAM};
use predator_runtime::{Flow, RuntimeError, StageNode, Wake};

use crate::{Accumulator, AccumulatorParams};

/// Batches taken per wake-up before the loop serves its timers again.
const MAX_BATCHES_PER_WAKE: usize = 64;
/// Upstream silence after which the input is reported stale.
const INPUT_DEADLINE: Duration = Duration::from_millis(500);

/// Runs the accumulator stage with `params_json` (the launcher's `PREDATOR_PARAMS`) until
/// SIGTERM.
pub fn run(params_json: &str) -> Result<(), RuntimeError> {
    let params: AccumulatorParams = serde_json::from_str(params_json)
        .map_err(|e| RuntimeError::Stage(format!("accumulator params: {e}")))?;
    params
        .validate()
        .map_err(|e| RuntimeError::Stage(e.to_string()))?;
    let node = StageNode::<ipc::Service>::from_env()?;
    let events = node.event_input(topic::DVS_EVENTS, Some(INPUT_DEADLINE))?;
    let cnn_input = node.output::<CnnInput>(topic::CNN_INPUT)?;
    // Made on the first batch: the sensor's size comes with the events.
    let mut acc: Option<Accumulator> = None;

    node.run(&[&events], None, |wake| {
        if wake != Wake::Input(0) {
            return Ok(Flow::Continue);
        }
        let mut failure = None;
        events.drain(MAX_BATCHES_PER_WAKE, |header, batch| {
            let sized = acc
                .as_ref()
                .is_some_and(|a| a.width() == header.width && a.height() == header.height);
            if !sized {
                match Accumulator::new(&params, header.width, header.height) {
                    Ok(a) => {
                        tracing::info!(width = header.width, height = header.height, "sensor size");
                        acc = Some(a);
                    }
                    Err(e) => {
                        // A malformed header (or an unsupported sensor): skip the batch, keep going.
                        node.counters().rejected();
                        tracing::warn!(error = %e, seq = header.stamp.seq, "event batch rejected");
                        return;
                    }
                }
            }
            let Some(acc) = acc.as_mut() else { return };
            acc.push_events(batch, |frame| {
                if failure.is_some() {
                    return;
                }
                if let Err(e) = cnn_input.publish(&header.stamp, |out| frame.write_to(out)) {
                    failure = Some(e);
                }
            });
            if header.flags & BATCH_END_OF_STREAM != 0 {
                tracing::info!("end of stream: the partial histogram is dropped");
                acc.reset();
            }
        })?;
        match failure {
            Some(e) => Err(e),
            None => Ok(Flow::Continue),
        }
    })?;
    Ok(())
}
