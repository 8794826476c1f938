//! The accumulator stage's entry point: DVS event batches and APS frames in, CNN inputs out.

use std::time::Duration;

use iceoryx2::prelude::ipc;
use predator_messages::{topic, Stamp, BATCH_END_OF_STREAM};
use predator_runtime::{Flow, RuntimeError, StageNode};

use crate::{Accumulator, AccumulatorParams, SetupError};

/// Batches taken per wake-up before the loop serves its timers again.
const MAX_BATCHES_PER_WAKE: usize = 64;
/// Upstream silence after which the event input is reported stale.
const INPUT_DEADLINE: Duration = Duration::from_millis(500);

/// The accumulator, made for the sensor size the data comes with (and remade if it changes).
struct Sized {
    params: AccumulatorParams,
    acc: Option<Accumulator>,
}

impl Sized {
    fn get(&mut self, width: u16, height: u16) -> Result<&mut Accumulator, SetupError> {
        let fits = self
            .acc
            .as_ref()
            .is_some_and(|a| a.width() == width && a.height() == height);
        if !fits {
            self.acc = Some(Accumulator::new(&self.params, width, height)?);
            tracing::info!(width, height, "sensor size");
        }
        Ok(self.acc.as_mut().expect("just made"))
    }
}

/// Runs the accumulator stage the launcher started until SIGTERM.
pub fn run() -> Result<(), RuntimeError> {
    let (node, params) =
        StageNode::<ipc::Service>::from_launcher::<AccumulatorParams>("accumulator")?;
    let events = node.event_input(topic::DVS_EVENTS, Some(INPUT_DEADLINE))?;
    // APS frames come rarely (or never, from an event-only source): no deadline.
    let aps = node.input(topic::APS_FRAMES, None)?;
    let cnn_input = node.output(topic::CNN_INPUT)?;
    // How far this reader has got, for replays paced by the pipeline.
    let credit = node.control_output(topic::DVS_CREDIT)?;
    let pid = std::process::id();
    let mut sized = Sized { params, acc: None };

    node.run(&[&events, &aps], None, |wake| {
        if wake.has_data(&events) {
            let mut newest: Option<Stamp> = None;
            events.drain(MAX_BATCHES_PER_WAKE, |header, batch| {
                newest = Some(header.stamp);
                let acc = match sized.get(header.width, header.height) {
                    Ok(a) => a,
                    Err(e) => {
                        // A malformed header: skip the batch, keep going.
                        node.counters().rejected();
                        tracing::warn!(error = %e, seq = header.stamp.seq, "event batch rejected");
                        return Ok(());
                    }
                };
                let mut sent = Ok(());
                acc.push_events(batch, |frame| {
                    if sent.is_ok() {
                        sent = cnn_input
                            .publish(&header.stamp, |out| frame.write_to(out))
                            .map(drop);
                    }
                });
                if header.flags & BATCH_END_OF_STREAM != 0 {
                    tracing::info!("end of stream: the partial histogram is dropped");
                    acc.reset();
                }
                sent
            })?;
            // Credits matter only to a replay paced by the pipeline, which subscribes.
            if let Some(stamp) = newest.filter(|_| credit.readers() > 0) {
                credit.publish(&stamp, |c| {
                    c.consumed_seq = stamp.seq;
                    c.reader_pid = pid;
                    c.reserved = 0;
                })?;
            }
        } else if wake.has_data(&aps) {
            aps.drain(4, |frame| {
                let acc = match sized.get(frame.width, frame.height) {
                    Ok(a) => a,
                    Err(e) => {
                        node.counters().rejected();
                        tracing::warn!(error = %e, seq = frame.stamp.seq, "APS frame rejected");
                        return Ok(());
                    }
                };
                if !acc.aps_wanted() {
                    node.counters().discarded(1);
                    return Ok(());
                }
                if let Err(e) =
                    cnn_input.try_publish(&frame.stamp, |out| acc.push_aps(frame, out))?
                {
                    // A malformed frame (e.g. larger than a message holds): nothing sent.
                    node.counters().rejected();
                    tracing::warn!(error = %e, seq = frame.stamp.seq, "APS frame rejected");
                }
                Ok(())
            })?;
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
