//! `predator replay`: republish the services of an MCAP trial into a running instance, paced by
//! the recorded log times, so a changed stage can be run against a recorded trial.
//!
//! Each recorded JSON message becomes the payload's bytes again through its layout
//! ([`crate::trial::json`]) and is published on the instance's service with its stored type
//! (which must be the recorded one) and the event service notified, as a stage would. The stamp
//! is the replay's own: `seq` counts from 0 per service, the host times are now (the origin as
//! old as it was when recorded), the sensor time stays.

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::{ipc, EventId};
use iceoryx2::service::marker::{CustomHeaderMarker, CustomPayloadMarker};
use iceoryx2::service::port_factory::PortFactory as _;
use predator_messages::{topic_of, EVENT_SAMPLE};
use predator_runtime::{clock, Instance};
use serde::Serialize;

use crate::trial::json::TopicJson;
use crate::trial::replay::{choose, replayable, Pacer, Replayable};

/// The flags of `predator replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The MCAP trial (from `predator record`).
    #[arg(value_parser = super::input_file)]
    pub file: std::path::PathBuf,
    /// Instance name (default: the only running instance).
    #[arg(long)]
    pub name: Option<String>,
    /// Only these services (topics), e.g. --services cnn/input (default: every recorded one).
    #[arg(long, num_args = 1.., value_name = "TOPIC")]
    pub services: Vec<String>,
    /// Playback speed: 1 is real time, 2 twice as fast.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// A gap in the recorded times longer than this (or a step back) is skipped, never slept.
    #[arg(long, value_name = "SECONDS", value_parser = super::seconds, default_value = "2")]
    pub max_gap: Duration,
    /// The summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What a replay did.
#[derive(Debug, Serialize)]
struct ReplaySummary {
    file: String,
    instance: String,
    seconds: f64,
    /// Messages published per topic.
    published: std::collections::BTreeMap<String, u64>,
    /// Gaps longer than --max-gap (or steps back) skipped.
    skipped_gaps: u64,
    /// Why it ended: `end of trial`, `signal`, or `cut short: ...` for a file without its end.
    ended_by: String,
}

struct Port {
    json: TopicJson,
    publisher: Publisher<ipc::Service, [CustomPayloadMarker], CustomHeaderMarker>,
    notifier: Option<Notifier<ipc::Service>>,
    element_size: usize,
    seq: u64,
}

/// Runs `predator replay`.
pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    predator_runtime::logging::init("replay");
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!("--speed must be a positive number, not {}", args.speed);
    }
    let instance = super::instance(args.name.as_deref())?;
    let summary = replay(&instance, args)?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        let list: Vec<String> = summary
            .published
            .iter()
            .map(|(t, n)| format!("{t} {n}"))
            .collect();
        println!(
            "replay: {:.1} s of {} into instance `{}`: {}; {} gaps skipped; ended by {}",
            summary.seconds,
            summary.file,
            summary.instance,
            list.join(", "),
            summary.skipped_gaps,
            summary.ended_by
        );
    }
    Ok(())
}

fn open_port(
    node: &iceoryx2::prelude::Node<ipc::Service>,
    instance: &Instance,
    found: &[super::probe::Found],
    r: &Replayable,
) -> anyhow::Result<Port> {
    let name = instance.service_name(&r.topic)?;
    let f = found.iter().find(|f| f.name == name).ok_or_else(|| {
        anyhow!(
            "instance `{}` has no service `{}` to replay into",
            instance.name(),
            r.topic
        )
    })?;
    let stored = f.types.payload.type_name().to_string();
    if stored != r.type_name {
        bail!(
            "`{}`: the trial holds `{}`, the instance's service carries `{stored}`",
            r.topic,
            r.type_name
        );
    }
    let header = f.types.user_header.type_name().to_string();
    let json = TopicJson::new(&r.topic, &r.type_name, Some(&header), r.slice)?;
    // SAFETY: the type details are the service's own, as its creator stored them (and the
    // trial's type is the same, checked above), so the ports agree with the memory layout in
    // the shared segment; every sample is filled with bytes laid out by that type's layout.
    let builder = unsafe {
        node.service_builder(&f.name)
            .publish_subscribe::<[CustomPayloadMarker]>()
            .user_header::<CustomHeaderMarker>()
            .__internal_set_payload_type_details(&f.types.payload)
            .__internal_set_user_header_type_details(&f.types.user_header)
    };
    let service = builder
        .open()
        .map_err(|e| anyhow!("cannot open `{}`: {e:?}", r.topic))?;
    if service.dynamic_config().number_of_publishers() > 0 {
        tracing::warn!(topic = %r.topic, "a stage of the instance also publishes it");
    }
    let mut builder = service.publisher_builder();
    if r.slice {
        builder = builder.initial_max_slice_len(predator_messages::MAX_EVENTS_PER_BATCH);
    }
    let publisher = builder
        .create()
        .map_err(|e| anyhow!("cannot publish on `{}`: {e:?}", r.topic))?;
    let notifier = node
        .service_builder(&f.name)
        .event()
        .open()
        .ok()
        .and_then(|e| e.notifier_builder().create().ok());
    Ok(Port {
        json,
        publisher,
        notifier,
        element_size: f.types.payload.size(),
        seq: 0,
    })
}

/// Publishes one sample of `header` and `payload` bytes.
fn publish(port: &mut Port, topic: &str, header: &[u8], payload: &[u8]) -> anyhow::Result<()> {
    let elements = payload.len().checked_div(port.element_size).unwrap_or(0);
    let slice_len = if matches!(port.json.shape, crate::trial::json::Shape::Slice { .. }) {
        elements
    } else {
        1
    };
    // SAFETY: `slice_len` is 1 for a fixed-size payload and the number of elements for a slice
    // service (Dynamic); the sample is `slice_len * element_size` bytes, all written below.
    let mut sample = unsafe { port.publisher.loan_custom_payload(slice_len) }
        .map_err(|e| anyhow!("cannot loan a sample on `{topic}`: {e:?}"))?;
    let slot = sample.payload_mut();
    if slot.len() != payload.len() {
        bail!(
            "`{topic}`: a sample of {} bytes, the service's is {}",
            payload.len(),
            slot.len()
        );
    }
    // SAFETY: `slot` is `payload.len()` bytes of the loaned sample (one-byte elements), and
    // `payload` does not overlap shared memory.
    unsafe {
        std::ptr::copy_nonoverlapping(
            payload.as_ptr(),
            slot.as_mut_ptr().cast::<u8>(),
            payload.len(),
        );
    }
    let h = sample.user_header_mut();
    // SAFETY: the user header's slot is `header.len()` bytes (its type's size, from the same
    // layout as the stored type details), and `header` does not overlap it.
    unsafe {
        std::ptr::copy_nonoverlapping(
            header.as_ptr(),
            (h as *mut CustomHeaderMarker).cast::<u8>(),
            header.len(),
        );
    }
    // SAFETY: every byte of the payload was written above.
    let sample = unsafe { sample.assume_init() };
    sample
        .send()
        .map_err(|e| anyhow!("cannot send on `{topic}`: {e:?}"))?;
    if let Some(n) = &port.notifier {
        let _ = n.notify_with_custom_event_id(EventId::new(EVENT_SAMPLE));
    }
    Ok(())
}

fn replay(instance: &Instance, args: &ReplayArgs) -> anyhow::Result<ReplaySummary> {
    let path = args.file.display().to_string();
    let bytes = std::fs::read(&args.file).with_context(|| format!("cannot read {path}"))?;
    let info = crate::trial::info::read(&path, &bytes)
        .with_context(|| format!("{path}: not a readable MCAP file"))?;
    let options = mcap::read::Options::IgnoreEndMagic.into();
    // The replayable channels, from the first message of each.
    let mut channels: Vec<Replayable> = Vec::new();
    for m in mcap::MessageStream::new_with_options(&bytes, options)?.map_while(Result::ok) {
        if channels.iter().any(|c| c.topic == m.channel.topic) {
            continue;
        }
        if let Some(r) = replayable(&m.channel) {
            channels.push(r);
        }
        if channels.len() >= info.channels.len() {
            break;
        }
    }
    let asked: Vec<String> = args
        .services
        .iter()
        .map(|s| topic_of(instance.name(), s).unwrap_or(s).to_string())
        .collect();
    let chosen = choose(&asked, &channels).map_err(|missing| {
        let have: Vec<&str> = channels.iter().map(|c| c.topic.as_str()).collect();
        anyhow!(
            "{path} holds no service {} (it holds: {})",
            missing.join(", "),
            have.join(", ")
        )
    })?;
    let node = instance.create_node::<ipc::Service>(&format!("replay-{}", std::process::id()))?;
    let found = super::probe::services(instance)?;
    let mut ports = std::collections::HashMap::new();
    for r in &chosen {
        ports.insert(r.topic.clone(), open_port(&node, instance, &found, r)?);
    }
    let mut pacer = Pacer::new(args.speed, args.max_gap);
    let mut published = std::collections::BTreeMap::new();
    let start = Instant::now();
    let mut ended_by = "end of trial".to_string();
    'messages: for m in mcap::MessageStream::new_with_options(&bytes, options)? {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                ended_by = format!("cut short: {e}");
                break;
            }
        };
        let Some(port) = ports.get_mut(&m.channel.topic) else {
            continue;
        };
        let due = start + Duration::from_nanos(pacer.due(m.log_time));
        while let Some(left) = due.checked_duration_since(Instant::now()) {
            if !predator_runtime::signals::node_wait(&node, left.min(Duration::from_millis(50))) {
                ended_by = "signal".to_string();
                break 'messages;
            }
        }
        let value: serde_json::Value = serde_json::from_slice(&m.data).with_context(|| {
            format!("{path}: `{}`: a message that is not JSON", m.channel.topic)
        })?;
        let (mut header, mut payload) = port
            .json
            .decode(&value)
            .with_context(|| format!("{path}: `{}` seq {}", m.channel.topic, m.sequence))?;
        let now = clock::now_host_ns();
        let age = m.log_time.saturating_sub(m.publish_time);
        port.json.restamp(
            &mut header,
            &mut payload,
            port.seq,
            now.saturating_sub(age),
            now,
        );
        port.seq += 1;
        publish(port, &m.channel.topic, &header, &payload)?;
        *published.entry(m.channel.topic.clone()).or_insert(0u64) += 1;
    }
    Ok(ReplaySummary {
        file: path,
        instance: instance.name().to_string(),
        seconds: start.elapsed().as_secs_f64(),
        published,
        skipped_gaps: pacer.skipped_gaps,
        ended_by,
    })
}
