//! The sensor stage's entry point: a source, paced by its own sensor clock, publishing DVS event
//! batches (and APS frames) into iceoryx2.

use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use predator_messages::{
    topic, ApsFrame, DvsEvent, EventBatchHeader, GroundTruth, Stamp, BATCH_END_OF_STREAM,
};
use predator_runtime::{clock, EventOutput, Flow, Output, RuntimeError, StageNode, Wake};

use crate::labels::{parse_labels, Label};
use crate::pacing::{batches, BatchLimits, CreditGate, Pacer};
use crate::packet::Packet;
use crate::recording::Recording;
use crate::{Pacing, ReplayParams, SensorParams, SourceParams, SyntheticParams, SyntheticSource};

/// Most batches one wake-up publishes when the stage fell behind (a loaded machine), so the loop
/// still serves its timers; the rest follows on the next wake-up.
const MAX_BATCHES_PER_WAKE: usize = 256;
/// How often a replay looks at what is due.
const REPLAY_TICK: Duration = Duration::from_millis(1);
/// With pipeline pacing: a reader that gave no credit this long is forgotten.
const CREDIT_STALE_AFTER: Duration = Duration::from_secs(1);

/// A labels file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("labels file {path}")]
struct LabelsFileError {
    path: std::path::PathBuf,
    #[source]
    source: Box<dyn std::error::Error + Send + Sync>,
}

/// Runs the sensor stage the launcher started until SIGTERM or the end of the source.
pub fn run() -> Result<(), RuntimeError> {
    let (node, params) = StageNode::<ipc::Service>::from_launcher::<SensorParams>("sensor")?;
    let events = node.event_output(topic::DVS_EVENTS)?;
    let truth = node.output(topic::GROUND_TRUTH)?;
    match params.source {
        SourceParams::Synthetic(p) => run_synthetic(&node, &events, &truth, p),
        SourceParams::Aedat(p) => {
            let frames = node.output(topic::APS_FRAMES)?;
            run_replay(&node, &events, &frames, &truth, &p)
        }
        SourceParams::DvTcp(p) => {
            let frames = node.output(topic::APS_FRAMES)?;
            run_live(&node, &events, &frames, &p)
        }
        SourceParams::Sim(p) => {
            let frames = node.output(topic::APS_FRAMES)?;
            run_sim(&node, &events, &frames, &truth, &p)
        }
    }
}

/// Silence of the world after which its input is reported stale.
const WORLD_DEADLINE: Duration = Duration::from_millis(500);
/// World states taken per wake-up.
const MAX_WORLD_STATES_PER_WAKE: usize = 64;

fn run_sim(
    node: &StageNode<ipc::Service>,
    events_out: &EventOutput<ipc::Service>,
    frames_out: &Output<ipc::Service, ApsFrame>,
    truth_out: &Output<ipc::Service, GroundTruth>,
    p: &crate::SimParams,
) -> Result<(), RuntimeError> {
    let mut camera = crate::SimCamera::new(p)?;
    let world = node.input(topic::SIM_WORLD, Some(WORLD_DEADLINE))?;
    let (width, height) = camera.size();
    let limits = BatchLimits {
        max_events: p.max_events_per_batch,
        max_span_us: i64::MAX,
    };
    let mut events: Vec<DvsEvent> = Vec::new();
    let mut skipped = 0u64;
    let mut last_warning = Instant::now();
    tracing::info!(
        render_hz = p.camera.render_hz,
        "simulated DAVIS240 waiting for sim/world"
    );
    node.run(&[&world], None, |wake| {
        if !wake.has_data(&world) {
            return Ok(Flow::Continue);
        }
        world.drain(MAX_WORLD_STATES_PER_WAKE, |state| {
            events.clear();
            let render = match camera.push_world(state, &mut events) {
                Ok(Some(r)) => r,
                Ok(None) => return Ok(()),
                Err(e) => {
                    node.counters().rejected();
                    tracing::warn!(error = %e, "world state not rendered");
                    return Ok(());
                }
            };
            let stamp = origin(state.sim_time_us);
            for batch in batches(&events, limits) {
                let (first, last) = (&batch[0], &batch[batch.len() - 1]);
                events_out.publish(header(first, last, width, height), &stamp, batch)?;
            }
            truth_out.publish(&stamp, |g| {
                *g = GroundTruth {
                    stamp: g.stamp,
                    ..render.truth
                }
            })?;
            frames_out
                .try_publish(&stamp, |f| {
                    if camera.take_aps_frame(f) {
                        Ok(())
                    } else {
                        Err(())
                    }
                })?
                .ok();
            if render.skipped_renders > 0 {
                skipped += render.skipped_renders;
                node.counters().discarded(render.skipped_renders);
            }
            if skipped > 0 && last_warning.elapsed() >= Duration::from_secs(1) {
                tracing::warn!(
                    skipped,
                    "the camera fell behind its render rate: renders skipped"
                );
                skipped = 0;
                last_warning = Instant::now();
            }
            Ok(())
        })?;
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// How long one read of a live stream may block in a tick.
const LIVE_READ: Duration = Duration::from_millis(1);
/// Packets taken from one live stream per tick.
const LIVE_PACKETS_PER_TICK: usize = 64;

/// Logs what a live connection did; true when `out` holds a packet.
fn live_status(what: &str, status: Result<crate::dvnet::Status, crate::dvnet::DvNetError>) -> bool {
    use crate::dvnet::Status;
    match status {
        Ok(Status::Packet) => true,
        Ok(Status::Connected { connects }) => {
            tracing::info!(stream = what, connects, "connected to the DV stream");
            false
        }
        Ok(Status::Disconnected {
            error,
            retry_in,
            failures,
        }) => {
            if failures <= 1 {
                tracing::warn!(
                    stream = what,
                    error = %crate::ErrorChain(&error),
                    ?retry_in,
                    "DV stream unavailable; retrying"
                );
            } else {
                tracing::debug!(
                    stream = what,
                    error = %crate::ErrorChain(&error),
                    ?retry_in,
                    failures,
                    "still unavailable"
                );
            }
            false
        }
        Err(error) => {
            // A malformed packet: skipped, the connection goes on.
            tracing::warn!(stream = what, error = %crate::ErrorChain(&error), "DV packet skipped");
            false
        }
        Ok(_) => false,
    }
}

fn run_live(
    node: &StageNode<ipc::Service>,
    events_out: &EventOutput<ipc::Service>,
    frames_out: &Output<ipc::Service, ApsFrame>,
    p: &crate::DvTcpParams,
) -> Result<(), RuntimeError> {
    use crate::dvnet::{Backoff, DvNetOptions, Reconnecting};
    let (events_addr, frames_addr) = p.addresses()?;
    // Short connection timeouts: a connection attempt blocks the loop, and SIGTERM must be
    // served well within the launcher's stop timeout.
    let options = DvNetOptions {
        connect_timeout: Duration::from_millis(p.connect_timeout_ms),
        header_timeout: Duration::from_millis(500),
        ..DvNetOptions::default()
    };
    let backoff = Backoff {
        initial: Duration::from_millis(p.reconnect_initial_ms),
        max: Duration::from_millis(p.reconnect_max_ms),
    };
    let mut events_in = Reconnecting::new(events_addr, options, backoff);
    let mut frames_in = frames_addr.map(|a| Reconnecting::new(a, options, backoff));
    tracing::info!(events = %events_addr, frames = ?frames_addr, "live DV source");
    let limits = BatchLimits {
        max_events: p.max_events_per_batch,
        max_span_us: (p.max_batch_span_ms * 1000.0).round() as i64,
    };
    let mut packet = Packet::default();
    node.run(&[], Some(REPLAY_TICK), |wake| {
        if wake != Wake::Tick {
            return Ok(Flow::Continue);
        }
        for _ in 0..LIVE_PACKETS_PER_TICK {
            if !live_status("events", events_in.next_packet(&mut packet, LIVE_READ)) {
                break;
            }
            let (width, height) = events_in
                .header()
                .and_then(|h| h.first_of(crate::aedat4::StreamKind::Events))
                .and_then(|s| s.size)
                .unwrap_or((0, 0));
            for batch in batches(&packet.events, limits) {
                let (first, last) = (&batch[0], &batch[batch.len() - 1]);
                events_out.publish(
                    header(first, last, width, height),
                    &origin(last.t_us),
                    batch,
                )?;
            }
        }
        if let Some(frames_in) = frames_in.as_mut() {
            for _ in 0..LIVE_PACKETS_PER_TICK {
                if !live_status("frames", frames_in.next_packet(&mut packet, LIVE_READ)) {
                    break;
                }
                for frame in &packet.frames {
                    frames_out.publish(&origin(frame.frame_end_t_us), |out| *out = **frame)?;
                }
            }
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// How often the synthetic source publishes its ground truth, in µs of sensor time.
const SYNTHETIC_TRUTH_PERIOD_US: i64 = 10_000;

/// Publishes one label as ground truth.
fn publish_truth(
    truth: &Output<ipc::Service, GroundTruth>,
    label: &Label,
    valid_for_us: i64,
) -> Result<(), RuntimeError> {
    truth
        .publish(&origin(label.t_us), |g| {
            *g = GroundTruth {
                stamp: g.stamp,
                label_frame: label.frame,
                has_target: label.target.is_some() as u8,
                reserved: [0; 3],
                type_id: label.target.map_or(0, |t| t.type_id),
                x_px: label.target.map_or(-1.0, |t| t.x as f32),
                y_px: label.target.map_or(-1.0, |t| t.y as f32),
                width_px: label.target.map_or(0.0, |t| t.width as f32),
                height_px: label.target.map_or(0.0, |t| t.height as f32),
                valid_for_us,
                // A label file knows the box, not the geometry.
                bearing_deg: f32::NAN,
                distance_m: f32::NAN,
            }
        })
        .map(|_| ())
}

fn header(first: &DvsEvent, last: &DvsEvent, width: u16, height: u16) -> EventBatchHeader {
    EventBatchHeader {
        first_t_us: first.t_us,
        last_t_us: last.t_us,
        width,
        height,
        ..EventBatchHeader::default()
    }
}

fn origin(t_us: i64) -> Stamp {
    Stamp {
        origin_t_us: t_us,
        origin_host_ns: clock::now_host_ns(),
        ..Stamp::default()
    }
}

/// Publishes the end of the stream: an empty batch with [`BATCH_END_OF_STREAM`].
fn end_of_stream(
    events: &EventOutput<ipc::Service>,
    t_us: i64,
    width: u16,
    height: u16,
) -> Result<(), RuntimeError> {
    let h = EventBatchHeader {
        first_t_us: t_us,
        last_t_us: t_us,
        width,
        height,
        flags: BATCH_END_OF_STREAM,
        ..EventBatchHeader::default()
    };
    events.publish(h, &origin(t_us), &[]).map(|_| ())
}

fn run_synthetic(
    node: &StageNode<ipc::Service>,
    events_out: &EventOutput<ipc::Service>,
    truth: &Output<ipc::Service, GroundTruth>,
    params: SyntheticParams,
) -> Result<(), RuntimeError> {
    let mut next_truth_us = 0;
    let mut source = SyntheticSource::new(params)?;
    let period = Duration::from_micros(source.period_us().max(50) as u64);
    let (width, height) = (source.width(), source.height());
    let mut batch: Vec<DvsEvent> = Vec::with_capacity(source.events_per_batch_max());
    let started = Instant::now();
    // Sensor time that has been published so far.
    let mut published_until_us: i64 = 0;
    let limits = BatchLimits {
        max_events: EventOutput::<ipc::Service>::MAX_EVENTS,
        max_span_us: i64::MAX,
    };

    node.run(&[], Some(period), |wake| {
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
            // The synthetic scene knows where its prey is: that is its ground truth.
            while next_truth_us <= info.last_t_us {
                let b = source.target_at(next_truth_us);
                let label = Label {
                    frame: next_truth_us / SYNTHETIC_TRUTH_PERIOD_US,
                    t_us: next_truth_us,
                    target: Some(crate::labels::Target {
                        x: b.x.round() as i32,
                        y: b.y.round() as i32,
                        type_id: 0,
                        width: b.width.round() as i32,
                        height: b.height.round() as i32,
                    }),
                };
                publish_truth(truth, &label, SYNTHETIC_TRUTH_PERIOD_US)?;
                next_truth_us += SYNTHETIC_TRUTH_PERIOD_US;
            }
            // A source may be configured with larger batches than a message holds: split them.
            for chunk in batches(&batch, limits) {
                let h = header(&chunk[0], &chunk[chunk.len() - 1], width, height);
                events_out.publish(h, &origin(info.last_t_us), chunk)?;
            }
            if info.end_of_stream {
                tracing::info!(t_us = info.last_t_us, "end of the synthetic recording");
                end_of_stream(events_out, info.last_t_us, width, height)?;
                return Ok(Flow::Stop);
            }
            if info.part + 1 == info.parts {
                published_until_us = info.period_end_us;
            }
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// What [`Replay::fill`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fill {
    /// Data waits to be published.
    Data,
    /// The end of the recording.
    End,
    /// A decode error: the replay cannot go on.
    Failed,
}

/// A recording being replayed: the reader and the decoded packet not yet published.
struct Replay {
    reader: Recording,
    packet: Packet,
    /// Events of `packet` already published.
    next_event: usize,
    /// Frames of `packet` already published.
    next_frame: usize,
    /// Events before this recording time are skipped (`start_offset_s`).
    skip_before_us: Option<i64>,
    /// Byte offset of `packet` in the file.
    packet_offset: u64,
}

impl Replay {
    fn open(p: &ReplayParams) -> Result<Self, RuntimeError> {
        let reader = Recording::open(&p.path).map_err(RuntimeError::stage)?;
        Ok(Self {
            reader,
            packet: Packet::default(),
            next_event: 0,
            next_frame: 0,
            skip_before_us: None,
            packet_offset: 0,
        })
    }

    /// Makes sure some data waits to be published: [`Fill::End`] at the end of the recording
    /// (a file cut short ends at the cut, with the reader's warning); [`Fill::Failed`] at a
    /// decode error, logged with the file and the byte: it ends the replay as its end would,
    /// but is not looped over, since the next pass would only meet it again.
    fn fill(&mut self, p: &ReplayParams) -> Fill {
        match self.try_fill(p) {
            Ok(true) => Fill::Data,
            Ok(false) => Fill::End,
            Err(error) => {
                tracing::error!(
                    path = %p.path.display(),
                    offset = self.packet_offset,
                    error = %crate::ErrorChain(&error),
                    "the recording cannot be read past byte {}: the replay ends there",
                    self.packet_offset
                );
                Fill::Failed
            }
        }
    }

    fn try_fill(&mut self, p: &ReplayParams) -> Result<bool, crate::recording::RecordingError> {
        while self.next_event >= self.packet.events.len()
            && self.next_frame >= self.packet.frames.len()
        {
            self.next_event = 0;
            self.next_frame = 0;
            self.packet_offset = self.reader.counts().bytes_read;
            let more = self.reader.next_packet(&mut self.packet)?;
            if !more {
                return Ok(false);
            }
            if let Some(first) = self.packet.events.first() {
                let skip = *self
                    .skip_before_us
                    .get_or_insert(first.t_us.saturating_add((p.start_offset_s * 1e6) as i64));
                self.packet.events.retain(|e| e.t_us >= skip);
                self.packet.frames.retain(|f| f.frame_end_t_us >= skip);
            }
        }
        Ok(true)
    }

    /// Recording time of the next thing to publish.
    fn next_t_us(&self) -> Option<i64> {
        let e = self.packet.events.get(self.next_event).map(|e| e.t_us);
        let f = self
            .packet
            .frames
            .get(self.next_frame)
            .map(|f| f.frame_end_t_us);
        match (e, f) {
            (Some(e), Some(f)) => Some(e.min(f)),
            (e, f) => e.or(f),
        }
    }
}

/// Gaps in a replay's time logged one by one; later ones are counted (a hostile file can have
/// one at every event), and the count is logged at the end.
const MAX_LOGGED_GAPS: u64 = 16;

/// Logs the `n`th gap the pacer skipped, in the packet at byte `offset`.
fn log_gap(gap: crate::pacing::Skip, offset: u64, max_gap_s: f64, n: u64) {
    if n <= MAX_LOGGED_GAPS {
        tracing::warn!(
            from_t_us = gap.from_t_us,
            to_t_us = gap.to_t_us,
            delta_us = gap.delta_us(),
            offset,
            max_gap_s,
            "the recording's time jumps by {:.3} s in the packet at byte {offset}: skipped, not \
             waited out",
            gap.delta_us() as f64 / 1e6
        );
    }
    if n == MAX_LOGGED_GAPS {
        tracing::warn!("further gaps in the recording's time are skipped without a line each");
    }
}

fn run_replay(
    node: &StageNode<ipc::Service>,
    events_out: &EventOutput<ipc::Service>,
    frames_out: &Output<ipc::Service, ApsFrame>,
    truth: &Output<ipc::Service, GroundTruth>,
    p: &ReplayParams,
) -> Result<(), RuntimeError> {
    let labels = match &p.labels {
        Some(path) => {
            let failed = |source: Box<dyn std::error::Error + Send + Sync>| {
                RuntimeError::stage(LabelsFileError {
                    path: path.clone(),
                    source,
                })
            };
            let file = std::fs::File::open(path).map_err(|e| failed(e.into()))?;
            let labels = parse_labels(file).map_err(|e| failed(e.into()))?;
            tracing::info!(path = %path.display(), labels = labels.len(), "ground truth");
            Some(labels)
        }
        None => None,
    };
    let mut next_label = 0usize;
    let mut replay = Replay::open(p)?;
    let (width, height) = replay.reader.size();
    tracing::info!(
        path = %p.path.display(),
        format = replay.reader.format(),
        width,
        height,
        speed = p.speed,
        "replaying"
    );
    let limits = BatchLimits {
        max_events: p.max_events_per_batch,
        max_span_us: (p.max_batch_span_ms * 1000.0).round() as i64,
    };
    let mut pacer = Pacer::with_max_gap(p.speed, p.max_gap_us());
    let pipeline = p.pacing == Pacing::Pipeline;
    // Credits wake the loop as soon as a stage has taken a batch.
    let credits = pipeline
        .then(|| node.control_input(topic::DVS_CREDIT))
        .transpose()?;
    let mut gate = CreditGate::new(p.max_in_flight_batches, CREDIT_STALE_AFTER);
    let mut credit_givers = 0usize;
    let mut last_t_us = 0;
    let mut skipped_reported = 0u64;
    // Gaps in the recording's time the pacer skipped.
    let mut gaps = 0u64;
    let waiting_since = Instant::now();
    let mut waiting = p.wait_for_readers > 0;
    let inputs: Vec<&dyn predator_runtime::Wakeable<ipc::Service>> = credits
        .iter()
        .map(|c| c as &dyn predator_runtime::Wakeable<ipc::Service>)
        .collect();

    node.run(&inputs, Some(REPLAY_TICK), |wake| {
        let now = Instant::now();
        if let Some(credits) = &credits {
            credits.drain(64, |c| {
                gate.credit(c.reader_pid, c.consumed_seq, now);
                Ok(())
            })?;
            if gate.readers() != credit_givers {
                tracing::info!(
                    readers = gate.readers(),
                    "stages giving credit to the replay"
                );
                credit_givers = gate.readers();
            }
        } else if wake != Wake::Tick {
            return Ok(Flow::Continue);
        }
        if waiting {
            if events_out.readers() >= p.wait_for_readers {
                tracing::info!(
                    readers = events_out.readers(),
                    "readers connected: replay starts"
                );
                waiting = false;
            } else if now.duration_since(waiting_since).as_secs_f64() >= p.wait_timeout_s {
                tracing::warn!(
                    readers = events_out.readers(),
                    wanted = p.wait_for_readers,
                    "starting the replay without all readers"
                );
                waiting = false;
            } else {
                return Ok(Flow::Continue);
            }
        }
        for _ in 0..MAX_BATCHES_PER_WAKE {
            let fill = replay.fill(p);
            if fill != Fill::Data {
                if fill == Fill::End && p.loop_playback {
                    tracing::info!("end of the recording: looping");
                    replay = Replay::open(p)?;
                    skipped_reported = 0;
                    next_label = 0;
                    pacer.reanchor();
                    continue;
                }
                tracing::info!(
                    t_us = last_t_us,
                    gaps_skipped = gaps,
                    "end of the recording"
                );
                end_of_stream(events_out, last_t_us, width, height)?;
                return Ok(Flow::Stop);
            }
            let Some(t) = replay.next_t_us() else {
                continue;
            };
            let held = if pipeline {
                !gate.allows(events_out.next_seq(), now)
            } else {
                let due = pacer.due(t, now);
                if let Some(gap) = due.skipped {
                    gaps += 1;
                    log_gap(gap, replay.packet_offset, p.max_gap_s, gaps);
                }
                due.at > now
            };
            if held {
                break;
            }
            // Frames finished by now go first, then one batch of events.
            let frame_due = replay
                .packet
                .frames
                .get(replay.next_frame)
                .is_some_and(|f| f.frame_end_t_us <= t);
            if frame_due {
                let frame = &replay.packet.frames[replay.next_frame];
                let stamp = origin(frame.frame_end_t_us);
                frames_out.publish(&stamp, |out| *out = **frame)?;
                replay.next_frame += 1;
                continue;
            }
            let rest = &replay.packet.events[replay.next_event..];
            let Some(batch) = batches(rest, limits).next() else {
                continue;
            };
            let (first, last) = (&batch[0], &batch[batch.len() - 1]);
            // Invalid words the reader skipped since the previous batch (a fresh reader after a
            // loop starts counting again).
            let skipped = replay.reader.counts().skipped;
            let new_skips = skipped.saturating_sub(skipped_reported);
            skipped_reported = skipped;
            let h = EventBatchHeader {
                skipped_events: new_skips.min(u64::from(u32::MAX)) as u32,
                ..header(first, last, width, height)
            };
            // Labels up to this batch's end go out before it: time-aligned ground truth.
            if let Some(labels) = &labels {
                let all = labels.labels();
                while next_label < all.len() && all[next_label].t_us <= last.t_us {
                    publish_truth(truth, &all[next_label], labels.validity_us())?;
                    next_label += 1;
                }
            }
            events_out.publish(h, &origin(last.t_us), batch)?;
            gate.sent(now);
            last_t_us = last.t_us;
            replay.next_event += batch.len();
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
