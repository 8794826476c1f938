//! The inferencer stage's entry point: CNN inputs in, CNN outputs out, the newest first.

use std::time::Duration;

use iceoryx2::prelude::ipc;
use predator_messages::topic;
use predator_runtime::{Flow, RuntimeError, StageNode};

use crate::stage::{InferencerParams, Stage};

/// Upstream silence after which the input is reported stale.
const INPUT_DEADLINE: Duration = Duration::from_millis(500);

/// Runs the inferencer stage the launcher started until SIGTERM.
pub fn run() -> Result<(), RuntimeError> {
    let (node, params) =
        StageNode::<ipc::Service>::from_launcher::<InferencerParams>("inferencer")?;
    let model = params.load()?;
    let mut stage = Stage::new(&model, params.isa()?).map_err(RuntimeError::stage)?;
    tracing::info!(isa = stage.isa().name(), model = %model.info(), "network loaded");
    let inputs = node.input(topic::CNN_INPUT, Some(INPUT_DEADLINE))?;
    let outputs = node.output(topic::CNN_OUTPUT)?;

    node.run(&[&inputs], None, |wake| {
        if !wake.has_data(&inputs) {
            return Ok(Flow::Continue);
        }
        // Every input as it arrives; when they come faster than the network runs, the newest
        // (the older ones are counted as dropped, visible in `status`).
        while let Some(sample) = inputs.newest()? {
            let input = sample.payload();
            match stage.infer(input) {
                Ok(out) => drop(outputs.publish(&input.stamp, |m| *m = out)?),
                Err(e) => {
                    node.counters().rejected();
                    tracing::warn!(error = %e, "CNN input rejected");
                }
            }
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
