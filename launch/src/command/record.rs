//! `predator record`: record services of a running instance into an MCAP trial.
//!
//! A late joiner like the probe, so it can never slow a stage: it opens each service as its
//! creator stored it (any payload, no QoS asked), with the service's own buffer; a publisher
//! overwrites the oldest sample of a reader that falls behind, and what the recorder lost that
//! way shows as gaps in the publisher's `seq`, counted per channel. The main thread only takes
//! samples and queues copies; a writer thread encodes and compresses them, and a third asks the
//! launcher for its nodes' states, so neither slows the draining. One more thread per controller
//! listens to its robot link on ROS 2 (`cmd_vel`, `scan`, `odom`, best effort, so no writer
//! waits for it) and queues what it hears in CDR. The file's contents are [`crate::trial`]'s.

use std::collections::BTreeMap;
use std::io::{BufWriter, IsTerminal};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;
use iceoryx2::service::marker::{CustomHeaderMarker, CustomPayloadMarker};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::static_config::message_type_details::TypeVariant;
use predator_controller::ros::tap::{LinkTopics, RobotTap, RobotTopic};
use predator_messages::{topic_of, ControlRequest, COMMAND_STATUS};
use predator_runtime::{clock, Instance};

use crate::ros_domain::RobotLink;
use crate::trial::json::TopicJson;
use crate::trial::launcher::{
    config_schema, nodes_of, nodes_schema, LauncherLog, CONFIG_TOPIC, NODES_TOPIC,
};
use crate::trial::summary::{select, NotRecorded, RecordSummary};
use crate::trial::writer::{
    ChannelSummary, LogChannel, Sample, TrialOptions, TrialWriter, METADATA_NAME,
};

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
    /// Do not listen to the ROS 2 topics of the instance's controllers (`cmd_vel`, `scan`,
    /// `odom`), which are recorded by default.
    #[arg(long)]
    pub no_ros: bool,
    /// Niceness of the threads that encode, compress and listen to ROS 2 (0..=19): the
    /// scheduler gives the stages the CPU first, and the recorder works in what is left (what
    /// it then cannot keep up with is counted as drops). 0 competes with the stages as equals.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(i32).range(0..=19))]
    pub nice: i32,
}

/// Lowers the calling thread's priority to `nice` (Linux schedules threads one by one, so the
/// thread that takes the samples keeps the process's priority). A refusal only costs the
/// stages some CPU: it is logged, not fatal.
fn background(nice: i32) {
    if nice == 0 {
        return;
    }
    let tid = rustix::thread::gettid();
    if let Err(e) = rustix::process::setpriority_process(Some(tid), nice) {
        tracing::warn!(nice, error = %e, "cannot lower the recorder thread's priority");
    }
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
    let mut ros_links = Vec::new();
    let mut not_recorded = Vec::new();
    if !args.no_ros {
        for (link, topics) in robot_links(instance) {
            let mut channels = Vec::new();
            for t in RobotTopic::ALL {
                let c = writer
                    .add_ros(topics.name(t), t.schema_name(), &t.schema())
                    .with_context(|| format!("{out}: cannot add channel {}", topics.name(t)))?;
                channels.push((t, c));
            }
            ros_links.push((link, topics, channels));
        }
    }
    let (jobs, queue) = mpsc::sync_channel::<Job>(QUEUE);
    let watcher = Watcher::start(instance, jobs.clone(), logs);

    let mut recorded = Vec::new();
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
    // The robot links once the services are subscribed (that takes a while), so that the
    // ROS 2 channels start with the others.
    let mut listeners = Vec::new();
    for (link, topics, channels) in ros_links {
        match RosListener::start(&link, &topics, channels, jobs.clone(), args.nice) {
            Ok(l) => listeners.push(l),
            Err(e) => not_recorded.push(NotRecorded {
                topic: format!("{} {} {}", topics.cmd_vel, topics.scan, topics.odom),
                why: format!("cannot listen on DDS domain {}: {e:#}", link.domain),
            }),
        }
    }
    let names: Vec<&str> = recorded.iter().map(|r| r.topic.as_str()).collect();
    let heard: Vec<String> = listeners
        .iter()
        .map(|l| format!(" and ROS 2 {} on domain {}", l.names.join(" "), l.domain))
        .collect();
    eprintln!(
        "record: recording {} services of instance `{}` into {out}: {}{}",
        recorded.len(),
        instance.name(),
        names.join(", "),
        heard.concat()
    );
    let progress = !args.json && std::io::stderr().is_terminal();
    let writing = {
        let out = out.clone();
        let nice = args.nice;
        std::thread::spawn(move || {
            background(nice);
            write_jobs(writer, &queue, &out)
        })
    };
    let start = Instant::now();
    let mut last_look = Instant::now();
    let mut taken = 0u64;
    let ended_by = loop {
        if !drain(&recorded, &jobs, &mut taken)? {
            break "the writer failed";
        }
        if args.duration.is_some_and(|d| start.elapsed() >= d) {
            break "duration";
        }
        if last_look.elapsed() >= Duration::from_secs(1) {
            last_look = Instant::now();
            if !running(instance) {
                break "instance stopped";
            }
            if progress {
                eprint!(
                    "\rrecording {:.0} s: {taken} samples ",
                    start.elapsed().as_secs_f64()
                );
            }
        }
        if !predator_runtime::signals::node_wait(&node, Duration::from_millis(2)) {
            break "signal";
        }
    };
    // The robot links first: what a controller reported with a Twist heard is then still
    // taken from its service below.
    for l in listeners {
        l.stop();
    }
    // What arrived during the last wait.
    drain(&recorded, &jobs, &mut taken)?;
    watcher.stop();
    drop(jobs);
    if progress {
        eprintln!();
    }
    let seconds = start.elapsed().as_secs_f64();
    drop(recorded);
    let (channels, stream) = writing
        .join()
        .map_err(|_| anyhow!("{out}: the writer thread panicked"))??;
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

/// Samples waiting for the writer thread, at most: a writer that falls further behind loses the
/// newest, which show as gaps in their publisher's `seq` (counted drops), as a full reader buffer
/// would.
const QUEUE: usize = 8192;

/// What the writer thread writes.
enum Job {
    /// A sample of the recorded service `index`.
    Sample {
        index: usize,
        publisher: u128,
        received_ns: u64,
        header: Vec<u8>,
        payload: Vec<u8>,
    },
    /// A message of a channel of the recorder's own (the launcher's log, a ROS 2 topic).
    Log {
        channel: LogChannel,
        now_ns: u64,
        data: Vec<u8>,
    },
    /// Messages of a ROS 2 channel heard but not queued: the writer was behind.
    Drops { channel: LogChannel, count: u64 },
}

/// The writer thread: encodes and writes every job until the senders are gone, then finishes the
/// file. Encoding and compressing apart from the thread that takes the samples keeps the
/// recorder's buffers drained while a chunk is compressed.
fn write_jobs(
    mut writer: TrialWriter<BufWriter<std::fs::File>>,
    queue: &mpsc::Receiver<Job>,
    out: &str,
) -> anyhow::Result<(Vec<ChannelSummary>, BufWriter<std::fs::File>)> {
    loop {
        match queue.recv_timeout(Duration::from_millis(100)) {
            Ok(Job::Sample {
                index,
                publisher,
                received_ns,
                header,
                payload,
            }) => {
                let s = Sample {
                    publisher,
                    received_ns,
                    header: &header,
                    payload: &payload,
                };
                writer
                    .record(index, s)
                    .with_context(|| format!("{out}: cannot write a sample"))?;
            }
            Ok(Job::Log {
                channel,
                now_ns,
                data,
            }) => writer
                .log(channel, now_ns, &data)
                .with_context(|| format!("{out}: cannot write the launcher's state"))?,
            Ok(Job::Drops { channel, count }) => writer.count_drops(channel, count),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        writer
            .tick(clock::now_host_ns())
            .with_context(|| format!("{out}: cannot flush"))?;
    }
    writer
        .finish()
        .with_context(|| format!("{out}: cannot finish the MCAP file"))
}

/// Takes every sample waiting on each service (at most a buffer's worth per service, so one busy
/// service cannot starve the others) and queues a copy for the writer thread. False when the
/// writer thread is gone (it failed: joining it says why).
fn drain(
    recorded: &[Recorded],
    jobs: &mpsc::SyncSender<Job>,
    taken: &mut u64,
) -> anyhow::Result<bool> {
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
            let job = Job::Sample {
                index: r.index,
                publisher: sample.origin().value(),
                received_ns: clock::now_host_ns(),
                header: header.to_vec(),
                payload: payload.to_vec(),
            };
            *taken += 1;
            match jobs.try_send(job) {
                Ok(()) | Err(mpsc::TrySendError::Full(_)) => {}
                Err(mpsc::TrySendError::Disconnected(_)) => return Ok(false),
            }
        }
    }
    Ok(true)
}

/// A thread that asks the launcher for its nodes' states and reads the launch config about once
/// a second, so that a launcher slow to answer never keeps the recorder from its buffers.
struct Watcher {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Watcher {
    fn start(
        instance: &Instance,
        jobs: mpsc::SyncSender<Job>,
        (nodes, config): (LogChannel, LogChannel),
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let name = instance.name().to_string();
        let base = instance.base_config().map(PathBuf::from);
        let stopped = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let Ok(instance) = Instance::new(&name, base.as_deref()) else {
                return;
            };
            let mut log = LauncherLog::default();
            let request = ControlRequest {
                command: COMMAND_STATUS,
                ..ControlRequest::default()
            };
            while !stopped.load(Ordering::Relaxed) {
                let now = clock::now_host_ns();
                // A launcher that does not answer is asked again a second later.
                if let Ok(reply) = crate::control::call(&instance, request, Duration::from_secs(2))
                {
                    if let Some(m) = (reply.ok == 1)
                        .then(|| log.nodes(nodes_of(&reply)))
                        .flatten()
                    {
                        let job = Job::Log {
                            channel: nodes,
                            now_ns: now,
                            data: m,
                        };
                        if jobs.send(job).is_err() {
                            return;
                        }
                    }
                }
                if let Some((_, path, bytes)) = launch_config(&instance) {
                    let text = String::from_utf8_lossy(&bytes).into_owned();
                    if let Some(m) = log.config(&path, text) {
                        let job = Job::Log {
                            channel: config,
                            now_ns: now,
                            data: m,
                        };
                        if jobs.send(job).is_err() {
                            return;
                        }
                    }
                }
                for _ in 0..10 {
                    if stopped.load(Ordering::Relaxed) {
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }

    /// Stops the thread and waits for it (at most one status request).
    fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The robot links of the running instance's controllers that a listener can join (records of
/// older launchers lack the scan and odometry topics).
fn robot_links(instance: &Instance) -> Vec<(RobotLink, LinkTopics)> {
    crate::registry::running()
        .into_iter()
        .find(|e| e.name == instance.name())
        .map(|e| e.robot_links)
        .unwrap_or_default()
        .into_iter()
        .filter_map(|l| l.topics().map(|t| (l, t)))
        .collect()
}

/// A thread listening to one robot link: each message it hears is queued for the writer in
/// CDR, with its receive time on the recorder's clock, so that it lines up with the iceoryx2
/// channels. A message the queue has no room for is counted as a drop of its channel.
struct RosListener {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    domain: u16,
    names: Vec<String>,
}

impl RosListener {
    /// Joins the link's domain on a thread of its own (a ROS 2 node is not `Send`) and returns
    /// once it listens, or with why it cannot.
    fn start(
        link: &RobotLink,
        topics: &LinkTopics,
        channels: Vec<(RobotTopic, LogChannel)>,
        jobs: mpsc::SyncSender<Job>,
        nice: i32,
    ) -> anyhow::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = Arc::clone(&stop);
        let (domain, loopback_only) = (link.domain, link.loopback_only);
        let node_name = format!("predator_record_{}", std::process::id());
        let (ready, up) = mpsc::channel::<Result<(), String>>();
        let link_topics = topics.clone();
        let thread = std::thread::spawn(move || {
            background(nice);
            let mut tap = match RobotTap::connect(domain, loopback_only, &link_topics, &node_name) {
                Ok(t) => t,
                Err(e) => {
                    let _ = ready.send(Err(e.to_string()));
                    return;
                }
            };
            let _ = ready.send(Ok(()));
            let channel_of = |t: RobotTopic| {
                channels
                    .iter()
                    .find(|(topic, _)| *topic == t)
                    .map(|(_, c)| *c)
            };
            let mut drops: Vec<(LogChannel, u64)> = Vec::new();
            let mut heard = Vec::new();
            while !stopped.load(Ordering::Relaxed) {
                heard.clear();
                tap.wait(Duration::from_millis(100), &mut heard);
                let now_ns = clock::now_host_ns();
                for h in heard.drain(..) {
                    let Some(channel) = channel_of(h.topic()) else {
                        continue;
                    };
                    let job = Job::Log {
                        channel,
                        now_ns,
                        data: h.to_cdr(),
                    };
                    match jobs.try_send(job) {
                        Ok(()) => {}
                        Err(mpsc::TrySendError::Full(_)) => {
                            match drops.iter_mut().find(|(c, _)| *c == channel) {
                                Some((_, n)) => *n += 1,
                                None => drops.push((channel, 1)),
                            }
                        }
                        Err(mpsc::TrySendError::Disconnected(_)) => return,
                    }
                }
            }
            for (channel, count) in drops {
                let _ = jobs.send(Job::Drops { channel, count });
            }
        });
        match up.recv() {
            Ok(Ok(())) => Ok(Self {
                stop,
                thread: Some(thread),
                domain,
                names: RobotTopic::ALL
                    .iter()
                    .map(|t| topics.name(*t).to_string())
                    .collect(),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(anyhow!(e))
            }
            Err(_) => {
                let _ = thread.join();
                bail!("the listener thread ended before it listened")
            }
        }
    }

    /// Stops the thread (within one wait) and waits for it.
    fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `CLOCK_REALTIME` minus `CLOCK_MONOTONIC` now (ns), to turn the file's times into dates.
fn realtime_minus_monotonic_ns(monotonic_ns: u64) -> i128 {
    let realtime = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    realtime - i128::from(monotonic_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_background_thread_runs_at_the_niceness_asked_and_the_others_keep_theirs() {
        let own = rustix::process::getpriority_process(Some(rustix::thread::gettid())).unwrap();
        let nice = std::thread::spawn(|| {
            background(12);
            rustix::process::getpriority_process(Some(rustix::thread::gettid())).unwrap()
        })
        .join()
        .unwrap();
        // Raising one's niceness is always allowed (lowering it needs root: a test run already
        // nicer than 12 may keep its own).
        assert!(nice == 12 || (own > 12 && nice == own), "{own} -> {nice}");
        let after = rustix::process::getpriority_process(Some(rustix::thread::gettid())).unwrap();
        assert_eq!(after, own);
    }
}
