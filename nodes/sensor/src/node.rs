//! The sensor stage's entry point: the source, paced by its own sensor clock, publishing DVS
//! event batches into iceoryx2.

use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use predator_messages::{topic, DvsEvent, EventBatchHeader, Stamp};
use predator_runtime::{clock, Flow, RuntimeError, StageNode, Stop, Wake};

use crate::{SensorParams, SourceParams, SyntheticSource};

/// Most batches one wake-up publishes when the stage fell behind (a loaded machine), so the loop
/// still serves its timers; the rest follows on the next wake-up.
const MAX_BATCHES_PER_WAKE: usize = 256;

/// Runs the sensor stage with `params_json` (the launcher's `PREDATOR_PARAMS`) until SIGTERM or
/// the end of the source.
pub fn run(params_json: &str) -> Result<(), RuntimeError> {
    let params: SensorParams = serde_json::from_str(params_json)
        .map_err(|e| RuntimeError::Stage(format!("sensor params: {e}")))?;
    params
        .validate()
        .map_err(|e| RuntimeError::Stage(e.to_string()))?;
    let node = StageNode::<ipc::Service>::from_env()?;
    let SourceParams::Synthetic(synthetic) = params.source;
    let mut source =
        SyntheticSource::new(synthetic).map_err(|e| RuntimeError::Stage(e.to_string()))?;
    let events_out = node.event_output(topic::DVS_EVENTS)?;
    let period = Duration::from_micros(source.period_us().max(50) as u64);
    let mut batch: Vec<DvsEvent> = Vec::with_capacity(source.events_per_batch_max());
    let started = Instant::now();
    // Sensor time that has been published so far.
    let mut published_until_us: i64 = 0;

    let stop = node.run(&[], Some(period), |wake| {
        if wake != Wake::Tick {
            return Ok(Flow::Continue);
        }
        let due_us = started.elapsed().as_micros() as i64;
        for _ in 0..MAX_BATCHES_PER_WAKE {
            if published_until_us > due_us {
                break;
            }
            let Some(info) = source.next_batch(&mut batch) else {
                return Ok(Flow::Stop);
            };
            let header = EventBatchHeader {
                first_t_us: info.first_t_us,
                last_t_us: info.last_t_us,
                width: source.width(),
                height: source.height(),
                flags: info.header_flags(),
                ..EventBatchHeader::default()
            };
            let origin = Stamp {
                origin_t_us: info.last_t_us,
                origin_host_ns: clock::now_host_ns(),
                ..Stamp::default()
            };
            if batch.is_empty() && info.end_of_stream {
                events_out.publish(header, &origin, &[])?;
            }
            // A source may be configured with larger batches than a message holds: split them.
            for chunk in batch.chunks(predator_runtime::EventOutput::<ipc::Service>::MAX_EVENTS) {
                let header = EventBatchHeader {
                    first_t_us: chunk[0].t_us,
                    last_t_us: chunk[chunk.len() - 1].t_us,
                    ..header
                };
                events_out.publish(header, &origin, chunk)?;
            }
            if info.end_of_stream {
                tracing::info!(t_us = info.last_t_us, "end of the synthetic recording");
                return Ok(Flow::Stop);
            }
            if info.part + 1 == info.parts {
                published_until_us = info.period_end_us;
            }
        }
        Ok(Flow::Continue)
    })?;
    if stop == Stop::Finished {
        tracing::info!("sensor source finished");
    }
    Ok(())
}
