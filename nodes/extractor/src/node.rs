//! The extractor stage's entry point: CNN outputs in, prey positions out.

use std::time::Duration;

use iceoryx2::prelude::ipc;
use predator_messages::topic;
use predator_runtime::{clock, Flow, RuntimeError, StageNode};

use crate::{Extractor, ExtractorParams};

/// CNN outputs taken per wake-up before the loop serves its timers again.
const MAX_OUTPUTS_PER_WAKE: usize = 64;
/// Upstream silence after which the CNN output input is reported stale.
const INPUT_DEADLINE: Duration = Duration::from_millis(500);

/// Runs the extractor stage the launcher started until SIGTERM.
pub fn run() -> Result<(), RuntimeError> {
    let (node, params) = StageNode::<ipc::Service>::from_launcher::<ExtractorParams>("extractor")?;
    let mut extractor = Extractor::new(&params)?;
    let outputs = node.input(topic::CNN_OUTPUT, Some(INPUT_DEADLINE))?;
    let positions = node.output(topic::PREY_POSITION)?;

    node.run(&[&outputs], None, |wake| {
        if !wake.has_data(&outputs) {
            return Ok(Flow::Continue);
        }
        // Every output in order, not only the newest: the filters run over the sequence.
        outputs.drain(MAX_OUTPUTS_PER_WAKE, |output| {
            match extractor.push(output, clock::now_host_ns()) {
                Ok(Some(position)) => {
                    positions.publish(&output.stamp, |m| *m = position)?;
                }
                // Unchanged and within the keep-alive: nothing to say.
                Ok(None) => node.counters().discarded(1),
                Err(e) => {
                    node.counters().rejected();
                    tracing::warn!(error = %e, seq = output.stamp.seq, "CNN output rejected");
                }
            }
            Ok(())
        })?;
        Ok(Flow::Continue)
    })?;
    Ok(())
}
