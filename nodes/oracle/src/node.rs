//! The oracle stage's entry point: ground truth in, CNN outputs out.

use iceoryx2::prelude::ipc;
use predator_messages::topic;
use predator_runtime::{Flow, RuntimeError, StageNode};

use crate::{Oracle, OracleParams};

/// Truths taken per wake-up before the loop serves its timers again.
const MAX_TRUTHS_PER_WAKE: usize = 64;

/// Runs the oracle stage the launcher started until SIGTERM.
pub fn run() -> Result<(), RuntimeError> {
    let (node, params) = StageNode::<ipc::Service>::from_launcher::<OracleParams>("oracle")?;
    let mut oracle = Oracle::new(&params)?;
    let truths = node.input(topic::GROUND_TRUTH, None)?;
    let outputs = node.output(topic::CNN_OUTPUT)?;

    node.run(&[&truths], None, |wake| {
        if wake.has_data(&truths) {
            truths.drain(MAX_TRUTHS_PER_WAKE, |truth| {
                match oracle.push(truth) {
                    Ok(Some(out)) => drop(outputs.publish(&truth.stamp, |m| *m = out)?),
                    Ok(None) => node.counters().discarded(1),
                    Err(e) => {
                        node.counters().rejected();
                        tracing::warn!(error = %e, "ground truth rejected");
                    }
                }
                Ok(())
            })?;
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
