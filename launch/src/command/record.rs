//! `predator record`: record services of a running instance into an MCAP trial.
//!
//! A late joiner like the probe, so it can never slow a stage: it opens each service as its
//! creator stored it (any payload, no QoS asked), with the service's own buffer; a publisher
//! overwrites the oldest sample of a reader that falls behind, and what the recorder lost that
//! way shows as gaps in the publisher's `seq`, counted per channel. The file's contents are
//! [`crate::trial`]'s.

use std::collections::BTreeMap;
use std::io::{BufWriter, IsTerminal};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;
use iceoryx2::service::marker::{CustomHeaderMarker, CustomPayloadMarker};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::static_config::message_type_details::TypeVariant;
use predator_messages::{topic_of, ControlRequest, COMMAND_STATUS};
use predator_runtime::{clock, Instance};

use crate::trial::json::TopicJson;
use crate::trial::launcher::{
    config_schema, nodes_of, nodes_schema, LauncherLog, CONFIG_TOPIC, NODES_TOPIC,
};
use crate::trial::summary::{select, NotRecorded, RecordSummary};
use crate::trial::writer::{LogChannel, Sample, TrialOptions, TrialWriter, METADATA_NAME};

/// The flags of `predator record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// Services to record, by topic (dvs/events, cnn/input, ...); default: every predator topic
    /// the instance has.
    pub services: Vec<String>,
    /// The MCAP file to write (replaced if it exists).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Instance name (default: the only running instance).
    #[arg(long)]
    pub name: Option<String>,
    /// Stop after this many seconds (default: on Ctrl-C, SIGTERM, or when the instance stops).
    #[arg(long, value_name = "SECONDS", value_parser = super::seconds)]
    pub duration: Option<Duration>,
    /// The summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `predator record`.
pub fn run(args: &RecordArgs) -> anyhow::Result<()> {
    predator_runtime::logging::init("record");
    let instance = super::instance(args.name.as_deref())?;
    let result = record(&instance, args);
    if !running(&instance) {
        crate::cleanup::finish(&instance)?;
    }
    let summary = result?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", summary.text());
    }
    Ok(())
}

fn running(instance: &Instance) -> bool {
    crate::registry::running()
        .iter()
        .any(|e| e.name == instance.name())
}

/// A subscriber to any service, reading its samples as bytes.
type RawSubscriber = Subscriber<ipc::Service, [CustomPayloadMarker], CustomHeaderMarker>;

/// One recorded service.
struct Recorded {
    topic: String,
    index: usize,
    header_size: usize,
    subscriber: RawSubscriber,
    buffer: usize,
}

/// Opens the service `found` as its creator stored it, for any payload.
fn subscribe(
    node: &iceoryx2::prelude::Node<ipc::Service>,
    found: &super::probe::Found,
) -> anyhow::Result<(RawSubscriber, usize)> {
    // SAFETY: the type details are the service's own, as its creator stored them, so the ports
    // agree with the memory layout in the shared segment; the recorder only reads the samples'
    // bytes (see `bytes_of`), never as a Rust type.
    let builder = unsafe {
        node.service_builder(&found.name)
            .publish_subscribe::<[CustomPayloadMarker]>()
            .user_header::<CustomHeaderMarker>()
            .__internal_set_payload_type_details(&found.types.payload)
            .__internal_set_user_header_type_details(&found.types.user_header)
    };
    let service = builder.open().map_err(|e| anyhow!("cannot open: {e:?}"))?;
    let buffer = service.static_config().subscriber_max_buffer_size();
    let subscriber = service
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| anyhow!("cannot subscribe: {e:?}"))?;
    Ok((subscriber, buffer))
}

/// The launch config of the running instance, to attach: its file name and text.
fn launch_config(instance: &Instance) -> Option<(String, String, Vec<u8>)> {
    let entry = crate::registry::running()
        .into_iter()
        .find(|e| e.name == instance.name())?;
    let path = PathBuf::from(&entry.config);
    let bytes = std::fs::read(&path).ok()?;
    let name = path.file_name()?.to_string_lossy().into_owned();
    Some((name, entry.config, bytes))
}

fn record(instance: &Instance, args: &RecordArgs) -> anyhow::Result<RecordSummary> {
    let found = super::probe::services(instance)?;
    let topics: Vec<String> = found
        .iter()
        .filter_map(|f| topic_of(instance.name(), f.name.as_str()).map(str::to_string))
        .collect();
    let asked: Vec<String> = args
        .services
        .iter()
        .map(|s| topic_of(instance.name(), s).unwrap_or(s).to_string())
        .collect();
    let known: Vec<&str> = predator_messages::topic::ALL
        .iter()
        .map(|t| t.name)
        .collect();
    let wanted = select(&asked, &topics, &known).map_err(|missing| {
        anyhow!(
            "instance `{}` has no service {} (its services: {})",
            instance.name(),
            missing.join(", "),
            if topics.is_empty() {
                "none".to_string()
            } else {
                topics.join(", ")
            }
        )
    })?;
    if wanted.is_empty() {
        bail!(
            "instance `{}` has none of predator's services to record",
            instance.name()
        );
    }
    let node = instance.create_node::<ipc::Service>(&format!("record-{}", std::process::id()))?;
    let out = args.out.display().to_string();
    let file = std::fs::File::create(&args.out).with_context(|| format!("cannot create {out}"))?;
    let mut writer = TrialWriter::new(
        BufWriter::with_capacity(1 << 20, file),
        TrialOptions::default(),
    )
    .with_context(|| format!("{out}: cannot start the MCAP file"))?;
    let started_ns = clock::now_host_ns();
    let mut metadata = BTreeMap::from([
        ("instance".to_string(), instance.name().to_string()),
        ("clock".to_string(), "CLOCK_MONOTONIC".to_string()),
        (
            "realtime_minus_monotonic_ns".to_string(),
            realtime_minus_monotonic_ns(started_ns).to_string(),
        ),
        ("services".to_string(), wanted.join(",")),
    ]);
    if let Some((name, path, bytes)) = launch_config(instance) {
        metadata.insert("launch_config".to_string(), path);
        writer
            .attach(&name, "application/toml", &bytes, started_ns)
            .with_context(|| format!("{out}: cannot attach the launch config"))?;
    }
    writer
        .metadata(METADATA_NAME, metadata)
        .with_context(|| format!("{out}: cannot write the metadata"))?;
    let logs = (
        writer.add_log(NODES_TOPIC, &nodes_schema())?,
        writer.add_log(CONFIG_TOPIC, &config_schema())?,
    );
    let mut launcher = LauncherLog::default();
    poll_launcher(instance, &mut writer, &mut launcher, logs)
        .with_context(|| format!("{out}: cannot write the launcher's state"))?;

    let mut recorded = Vec::new();
    let mut not_recorded = Vec::new();
    for topic in &wanted {
        let Some(f) = found
            .iter()
            .find(|f| topic_of(instance.name(), f.name.as_str()) == Some(topic.as_str()))
        else {
            continue;
        };
        let slice = f.types.payload.variant() == TypeVariant::Dynamic;
        let payload_type = f.types.payload.type_name().to_string();
        let header_type = f.types.user_header.type_name().to_string();
        let json = TopicJson::new(topic, &payload_type, Some(&header_type), slice);
        let opened = json
            .map_err(anyhow::Error::from)
            .and_then(|json| Ok((json, subscribe(&node, f)?)));
        match opened {
            Ok((json, (subscriber, buffer))) => {
                let index = writer
                    .add_topic(topic, json)
                    .with_context(|| format!("{out}: cannot add channel {topic}"))?;
                recorded.push(Recorded {
                    topic: topic.clone(),
                    index,
                    header_size: f.types.user_header.size(),
                    subscriber,
                    buffer,
                });
            }
            // A service asked for by name must be recorded; one of the default set is skipped
            // with the reason in the summary.
            Err(e) if !asked.is_empty() => bail!("cannot record `{topic}`: {e}"),
            Err(e) => not_recorded.push(NotRecorded {
                topic: topic.clone(),
                why: e.to_string(),
            }),
        }
    }
    let names: Vec<&str> = recorded.iter().map(|r| r.topic.as_str()).collect();
    eprintln!(
        "record: recording {} services of instance `{}` into {out}: {}",
        recorded.len(),
        instance.name(),
        names.join(", ")
    );
    let progress = !args.json && std::io::stderr().is_terminal();
    let start = Instant::now();
    let mut last_look = Instant::now();
    let ended_by = loop {
        drain(&recorded, &mut writer, &out)?;
        writer
            .tick(clock::now_host_ns())
            .with_context(|| format!("{out}: cannot flush"))?;
        if args.duration.is_some_and(|d| start.elapsed() >= d) {
            break "duration";
        }
        if last_look.elapsed() >= Duration::from_secs(1) {
            last_look = Instant::now();
            if !running(instance) {
                break "instance stopped";
            }
            poll_launcher(instance, &mut writer, &mut launcher, logs)
                .with_context(|| format!("{out}: cannot write the launcher's state"))?;
            if progress {
                let c = writer.channels();
                let messages: u64 = c.iter().map(|c| c.counts.messages).sum();
                let drops: u64 = c
                    .iter()
                    .filter(|c| c.encoding == "json")
                    .map(|c| c.counts.drops)
                    .sum();
                eprint!(
                    "\rrecording {:.0} s: {messages} messages, {drops} dropped ",
                    start.elapsed().as_secs_f64()
                );
            }
        }
        if !predator_runtime::signals::node_wait(&node, Duration::from_millis(2)) {
            break "signal";
        }
    };
    // What arrived during the last wait.
    drain(&recorded, &mut writer, &out)?;
    if progress {
        eprintln!();
    }
    let seconds = start.elapsed().as_secs_f64();
    drop(recorded);
    let (channels, stream) = writer
        .finish()
        .with_context(|| format!("{out}: cannot finish the MCAP file"))?;
    let file = stream
        .into_inner()
        .map_err(|e| anyhow!("{out}: cannot write: {}", e.error()))?;
    file.sync_all()
        .with_context(|| format!("{out}: cannot sync"))?;
    let file_bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
    Ok(RecordSummary::new(
        &out,
        instance.name(),
        seconds,
        file_bytes,
        ended_by,
        channels,
        not_recorded,
    ))
}

/// Writes every sample waiting on each service (at most a buffer's worth per service, so one busy
/// service cannot starve the others).
fn drain<W: std::io::Write + std::io::Seek>(
    recorded: &[Recorded],
    writer: &mut TrialWriter<W>,
    out: &str,
) -> anyhow::Result<()> {
    for r in recorded {
        for _ in 0..r.buffer {
            let Some(sample) = r
                .subscriber
                .receive()
                .map_err(|e| anyhow!("receive on {}: {e:?}", r.topic))?
            else {
                break;
            };
            let payload = sample.payload();
            // SAFETY: `CustomPayloadMarker` is a one-byte `#[repr(C)]` wrapper of `u8`
            // (iceoryx2 asserts its size), so the slice is `len` bytes of the sample, which
            // lives in shared memory as long as `sample`.
            let payload =
                unsafe { std::slice::from_raw_parts(payload.as_ptr().cast::<u8>(), payload.len()) };
            // SAFETY: the user header's slot is `header_size` bytes, laid out by the service's
            // stored type details, and lives as long as `sample`.
            let header = unsafe {
                std::slice::from_raw_parts(
                    (sample.user_header() as *const CustomHeaderMarker).cast::<u8>(),
                    r.header_size,
                )
            };
            let s = Sample {
                publisher: sample.origin().value(),
                received_ns: clock::now_host_ns(),
                header,
                payload,
            };
            writer
                .record(r.index, s)
                .with_context(|| format!("{out}: cannot write {}", r.topic))?;
        }
    }
    Ok(())
}

/// Writes the launcher's node states and the launch config's text when they changed.
fn poll_launcher<W: std::io::Write + std::io::Seek>(
    instance: &Instance,
    writer: &mut TrialWriter<W>,
    log: &mut LauncherLog,
    (nodes, config): (LogChannel, LogChannel),
) -> anyhow::Result<()> {
    let now = clock::now_host_ns();
    let request = ControlRequest {
        command: COMMAND_STATUS,
        ..ControlRequest::default()
    };
    // A launcher busy for longer than this is asked again in a second.
    if let Ok(reply) = crate::control::call(instance, request, Duration::from_millis(250)) {
        if reply.ok == 1 {
            if let Some(m) = log.nodes(nodes_of(&reply)) {
                writer.log(nodes, now, &m)?;
            }
        }
    }
    if let Some((_, path, bytes)) = launch_config(instance) {
        if let Some(m) = log.config(&path, String::from_utf8_lossy(&bytes).into_owned()) {
            writer.log(config, now, &m)?;
        }
    }
    Ok(())
}

/// `CLOCK_REALTIME` minus `CLOCK_MONOTONIC` now (ns), to turn the file's times into dates.
fn realtime_minus_monotonic_ns(monotonic_ns: u64) -> i128 {
    let realtime = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    realtime - i128::from(monotonic_ns)
}
