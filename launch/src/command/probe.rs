//! `predator probe`: list an instance's services, or attach to one and print its samples.
//!
//! The probe is a late joiner that can never slow a stage: it opens services without asking for
//! any QoS, with a bounded buffer, on services whose publishers overwrite the oldest sample when a
//! reader falls behind.

use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{ipc, CallbackProgression, Node, ServiceName, WaitSetBuilder};
use iceoryx2::service::marker::{CustomHeaderMarker, CustomPayloadMarker};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::static_config::message_type_details::{
    MessageTypeDetails, TypeDetail, TypeVariant,
};
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use iceoryx2::service::Service as _;
use predator_messages::{
    topic_of, ApsFrame, ChaseSummary, CnnInput, CnnOutput, ControllerState, DvsEvent,
    EventBatchHeader, EventCredit, GroundTruth, NodeStats, PreyPosition, WorldState,
};
use predator_runtime::{clock, Instance, Payload};

use crate::probe::target::{self, ProbeError, Publisher, Silence};
use crate::probe::{json_line, render_image, text_line, Describe, EventBatchView, Line, RateMeter};

/// Buffer the probe asks for (at most the service's).
const PROBE_BUFFER: usize = 16;

/// The flags of `predator probe`.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    /// The service, by topic (dvs/events, cnn/input, runtime/stats, ...) or full name.
    pub service: Option<String>,
    /// Instance name (default: the only running instance).
    #[arg(long)]
    pub name: Option<String>,
    /// Exactly one JSON object per sample per line (or per service when listing).
    #[arg(long)]
    pub json: bool,
    /// Stop after N samples.
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = super::seconds)]
    pub duration: Option<Duration>,
    /// Draw images (CNN inputs) in the terminal.
    #[arg(long)]
    pub show: bool,
    /// Wait this long for a publisher of the topic (a known topic: an unknown one is an error at
    /// once); then it is an error. While it waits, the probe says so once on stderr, and for
    /// whom.
    #[arg(long, value_name = "SECONDS", value_parser = super::seconds, default_value = "10")]
    pub wait: Duration,
    /// When listing: measure rates over this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = super::seconds, default_value = "1")]
    pub window: Duration,
}

/// Runs `predator probe`: lists the services, or prints one's samples.
pub fn run(args: &ProbeArgs) -> anyhow::Result<()> {
    predator_runtime::logging::init("probe");
    let instance = super::instance(args.name.as_deref())?;
    let result = match &args.service {
        None => list(&instance, args.window, args.json),
        Some(service) => echo(&instance, service, args),
    };
    // A probe of an instance that is not running must not leave its files behind.
    if !crate::registry::running()
        .iter()
        .any(|e| e.name == instance.name())
    {
        crate::cleanup::finish(&instance)?;
    }
    result
}

/// One publish-subscribe service of the instance.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ServiceInfo {
    /// The topic within the instance.
    pub topic: String,
    /// The payload's type name.
    pub type_name: String,
    /// Payload size in bytes (per element for event batches).
    pub payload_bytes: usize,
    /// Measured rate in Hz (None when the probe does not know the type).
    pub rate_hz: Option<f64>,
}

/// A publish-subscribe service of the instance: its name and its stored type details.
pub(crate) struct Found {
    /// The service's name.
    pub(crate) name: ServiceName,
    /// Its payload and user header, as its creator stored them.
    pub(crate) types: MessageTypeDetails,
}

impl Found {
    fn type_name(&self) -> String {
        self.types.payload.type_name().to_string()
    }
}

/// Every publish-subscribe service of the instance, by name.
pub(crate) fn services(instance: &Instance) -> anyhow::Result<Vec<Found>> {
    let mut found = Vec::new();
    ipc::Service::list(instance.iox_config(), |details| {
        if let MessagingPattern::PublishSubscribe(ps) = details.static_details.messaging_pattern() {
            found.push(Found {
                name: *details.static_details.name(),
                types: *ps.message_type_details(),
            });
        }
        CallbackProgression::Continue
    })
    .map_err(|e| {
        anyhow!(
            "cannot list the services of instance {}: {e:?}",
            instance.name()
        )
    })?;
    found.sort_by(|a, b| a.name.as_str().cmp(b.name.as_str()));
    Ok(found)
}

/// `predator probe`: the services with their types and rates (measured over `window`).
pub fn list(instance: &Instance, window: Duration, json: bool) -> anyhow::Result<()> {
    let node = instance.create_node::<ipc::Service>(&format!("probe-{}", std::process::id()))?;
    let found = services(instance)?;
    let mut counters: Vec<(ServiceInfo, Option<Counter>)> = Vec::new();
    for service in found {
        let Some(topic) = topic_of(instance.name(), service.name.as_str()) else {
            continue;
        };
        let counter = counter_for(&node, &service);
        counters.push((
            ServiceInfo {
                topic: topic.to_string(),
                type_name: service.type_name(),
                payload_bytes: service.types.payload.size(),
                rate_hz: None,
            },
            counter,
        ));
    }
    let start = Instant::now();
    let mut counts = vec![0usize; counters.len()];
    while start.elapsed() < window {
        for (k, (_, c)) in counters.iter().enumerate() {
            if let Some(c) = c {
                counts[k] += c();
            }
        }
        if !predator_runtime::signals::node_wait(&node, Duration::from_millis(10)) {
            break;
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let infos: Vec<ServiceInfo> = counters
        .into_iter()
        .zip(counts)
        .map(|((mut info, c), n)| {
            info.rate_hz = c.map(|_| n as f64 / secs);
            info
        })
        .collect();
    if infos.is_empty() {
        return Err(ProbeError::NoServices {
            instance: instance.name().to_string(),
            running: is_running(instance),
        }
        .into());
    }
    if json {
        for i in &infos {
            println!("{}", serde_json::to_string(i)?);
        }
        return Ok(());
    }
    println!(
        "{:<20} {:<32} {:>8} {:>10}",
        "SERVICE", "TYPE", "BYTES", "RATE"
    );
    for i in &infos {
        let rate = i.rate_hz.map_or("?".to_string(), |r| format!("{r:.1} Hz"));
        println!(
            "{:<20} {:<32} {:>8} {:>10}",
            i.topic, i.type_name, i.payload_bytes, rate
        );
    }
    Ok(())
}

/// Takes what waits on one service and returns how many samples that was.
type Counter = Box<dyn Fn() -> usize>;

/// A counter from `take_one`, which takes one waiting sample and says whether there was one.
fn counting(take_one: impl Fn() -> bool + 'static) -> Counter {
    Box::new(move || {
        let mut n = 0;
        while take_one() {
            n += 1;
        }
        n
    })
}

/// A counter of any service, whatever its types: it opens the service with the type details its
/// creator stored (as `iox2 service hz` does) and only counts samples, never reading them.
fn counter_for(node: &Node<ipc::Service>, service: &Found) -> Option<Counter> {
    // SAFETY: the type details are the service's own, as its creator stored them, so the opened
    // ports agree with the memory layout in the shared segment; the counter receives samples and
    // drops them without reading a byte of their payload or header.
    let builder = unsafe {
        node.service_builder(&service.name)
            .publish_subscribe::<[CustomPayloadMarker]>()
            .user_header::<CustomHeaderMarker>()
            .__internal_set_payload_type_details(&service.types.payload)
            .__internal_set_user_header_type_details(&service.types.user_header)
    };
    let sub = builder.open().ok()?.subscriber_builder().create().ok()?;
    Some(counting(move || matches!(sub.receive(), Ok(Some(_)))))
}

/// The type name iceoryx2 records for `T`.
fn type_name_of<T: iceoryx2::prelude::ZeroCopySend>() -> String {
    TypeDetail::new::<T>(TypeVariant::FixedSize)
        .type_name()
        .to_string()
}

/// Whether the launcher of `instance` runs.
fn is_running(instance: &Instance) -> bool {
    crate::registry::running()
        .iter()
        .any(|e| e.name == instance.name())
}

/// The topics of the instance's services.
fn topics(instance: &Instance, found: &[Found]) -> Vec<String> {
    found
        .iter()
        .filter_map(|f| topic_of(instance.name(), f.name.as_str()).map(str::to_string))
        .collect()
}

/// Says once on stderr what the probe waits for, and for whom.
struct Waiting<'a> {
    topic: &'a str,
    instance: &'a Instance,
    said: bool,
    /// When `--wait` runs out.
    deadline: Instant,
    wait: Duration,
}

impl Waiting<'_> {
    /// Waits until `publishers()` is above 0: the launcher creates every service before its
    /// nodes start, so a service is no sign that anybody publishes. An error once `--wait` ran
    /// out; `Ok(false)` on SIGINT/SIGTERM.
    fn for_publisher(
        &mut self,
        node: &Node<ipc::Service>,
        publishers: impl Fn() -> usize,
    ) -> anyhow::Result<bool> {
        while publishers() == 0 {
            self.say(Silence::NoPublisher);
            if Instant::now() >= self.deadline {
                bail!(
                    "nothing publishes `{}` in instance `{}` after {:.1} s",
                    self.topic,
                    self.instance.name(),
                    self.wait.as_secs_f64()
                );
            }
            if !predator_runtime::signals::node_wait(node, Duration::from_millis(20)) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    fn say(&mut self, why: Silence) {
        if self.said {
            return;
        }
        self.said = true;
        let why = if is_running(self.instance) {
            why
        } else {
            Silence::NotRunning
        };
        let stages = crate::stages::publishers_of(self.topic);
        let nodes = publishing_nodes(self.instance, &stages);
        let note = target::waiting_note(
            self.topic,
            self.instance.name(),
            why,
            nodes.as_deref(),
            &stages,
        );
        eprintln!("{note}");
    }
}

/// The nodes of the running instance's launch config that run one of `stages` (`None` when
/// the instance or its config is not known).
fn publishing_nodes(instance: &Instance, stages: &[&str]) -> Option<Vec<Publisher>> {
    let entry = crate::registry::running()
        .into_iter()
        .find(|e| e.name == instance.name())?;
    // The file may have changed since the launch; then the stages alone are named.
    let cfg = crate::config::load(std::path::Path::new(&entry.config)).ok()?;
    let nodes = cfg
        .nodes
        .iter()
        .filter_map(|n| match n.kind {
            crate::config::NodeKind::Builtin(stage) if stages.contains(&stage) => Some(Publisher {
                node: n.name.clone(),
                stage: stage.to_string(),
            }),
            _ => None,
        })
        .collect();
    Some(nodes)
}

/// `predator probe SERVICE`.
pub fn echo(instance: &Instance, service: &str, opts: &ProbeArgs) -> anyhow::Result<()> {
    let topic = topic_of(instance.name(), service)
        .unwrap_or(service)
        .to_string();
    let name = instance.service_name(&topic)?;
    target::check_topic(
        &topic,
        instance.name(),
        &topics(instance, &services(instance)?),
    )?;
    let node = instance.create_node::<ipc::Service>(&format!("probe-{}", std::process::id()))?;
    let deadline = Instant::now() + opts.wait;
    let mut waiting = Waiting {
        topic: &topic,
        instance,
        said: false,
        deadline,
        wait: opts.wait,
    };
    let type_name = loop {
        if let Some(found) = services(instance)?.into_iter().find(|f| f.name == name) {
            break found.type_name();
        }
        waiting.say(Silence::NoService);
        if Instant::now() >= deadline {
            let known = topics(instance, &services(instance)?);
            bail!(
                "no service `{topic}` in instance `{}` after {:.1} s (services: {})",
                instance.name(),
                opts.wait.as_secs_f64(),
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            );
        }
        if !predator_runtime::signals::node_wait(&node, Duration::from_millis(20)) {
            return Ok(());
        }
    };
    let mut printer = Printer::new(&topic, &type_name, opts);
    if type_name == type_name_of::<DvsEvent>() {
        return echo_events(&node, &name, opts, &mut printer, &mut waiting);
    }
    // Each fixed-size payload the probe can print, named by its type (no hand-typed names).
    macro_rules! echo_as {
        ($($t:ty),*) => {$(
            if type_name == type_name_of::<$t>() {
                return echo_fixed::<$t>(&node, &name, opts, &mut printer, &mut waiting);
            }
        )*};
    }
    echo_as!(
        CnnInput,
        CnnOutput,
        ApsFrame,
        PreyPosition,
        ControllerState,
        NodeStats,
        GroundTruth,
        EventCredit,
        WorldState,
        ChaseSummary
    );
    bail!("the probe does not know the type `{type_name}` of `{topic}`")
}

struct Printer<'a> {
    topic: &'a str,
    type_name: &'a str,
    json: bool,
    show: bool,
    count: Option<u64>,
    printed: u64,
    rate: RateMeter,
    out: std::io::StdoutLock<'static>,
}

impl<'a> Printer<'a> {
    fn new(topic: &'a str, type_name: &'a str, opts: &ProbeArgs) -> Self {
        Self {
            topic,
            type_name,
            json: opts.json,
            show: opts.show,
            count: opts.count,
            printed: 0,
            rate: RateMeter::default(),
            out: std::io::stdout().lock(),
        }
    }

    /// Prints one sample; false when the probe is done (count reached, or stdout closed).
    fn print(&mut self, msg: &dyn Describe) -> bool {
        let now_ns = clock::now_host_ns();
        let line = Line {
            topic: self.topic,
            type_name: self.type_name,
            rate_hz: self.rate.arrive(now_ns),
            now_ns,
        };
        let text = if self.json {
            json_line(&line, msg)
        } else {
            text_line(&line, msg)
        };
        let mut ok = writeln!(self.out, "{text}").is_ok();
        if self.show && !self.json {
            if let Some((side, values)) = msg.image() {
                ok &= write!(self.out, "{}", render_image(side, values)).is_ok();
            }
        }
        ok &= self.out.flush().is_ok();
        self.printed += 1;
        ok && self.count.is_none_or(|c| self.printed < c)
    }
}

fn event_listener(node: &Node<ipc::Service>, name: &ServiceName) -> Option<Listener<ipc::Service>> {
    node.service_builder(name)
        .event()
        .open()
        .ok()?
        .listener_builder()
        .create()
        .ok()
}

/// Waits for samples: on the service's event when there is one, else on a short timer (an
/// external publisher may not notify). `drain` returns false to stop.
fn wait_loop(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    opts: &ProbeArgs,
    mut drain: impl FnMut() -> anyhow::Result<bool>,
) -> anyhow::Result<()> {
    let listener = event_listener(node, name);
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("cannot create waitset: {e:?}"))?;
    let _data = listener
        .as_ref()
        .map(|l| waitset.attach_notification(l))
        .transpose()
        .map_err(|e| anyhow!("cannot wait on {name}: {e:?}"))?;
    let _poll = match listener {
        Some(_) => None,
        None => Some(
            waitset
                .attach_interval(Duration::from_millis(5))
                .map_err(|e| anyhow!("cannot attach timer: {e:?}"))?,
        ),
    };
    // Also a slow timer: samples that were waiting before the probe joined, and --duration.
    let _timer = waitset
        .attach_interval(Duration::from_millis(100))
        .map_err(|e| anyhow!("cannot attach timer: {e:?}"))?;
    let start = Instant::now();
    let mut failure = None;
    predator_runtime::signals::wait_and_process(&waitset, |_| {
        if let Some(l) = &listener {
            let _ = l.try_wait(|_| {});
        }
        match drain() {
            Ok(true) if opts.duration.is_none_or(|d| start.elapsed() < d) => {
                CallbackProgression::Continue
            }
            Ok(_) => CallbackProgression::Stop,
            Err(e) => {
                failure = Some(e);
                CallbackProgression::Stop
            }
        }
    })
    .map_err(|e| anyhow!("probe wait failed: {e:?}"))?;
    failure.map_or(Ok(()), Err)
}

fn echo_fixed<T: Payload + Describe>(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    opts: &ProbeArgs,
    printer: &mut Printer<'_>,
    waiting: &mut Waiting<'_>,
) -> anyhow::Result<()> {
    let service = node
        .service_builder(name)
        .publish_subscribe::<T>()
        .open()
        .map_err(|e| anyhow!("cannot open {name}: {e:?}"))?;
    if !waiting.for_publisher(node, || service.dynamic_config().number_of_publishers())? {
        return Ok(());
    }
    let buffer = service
        .static_config()
        .subscriber_max_buffer_size()
        .min(PROBE_BUFFER);
    let sub = service
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| anyhow!("cannot subscribe to {name}: {e:?}"))?;
    wait_loop(node, name, opts, || {
        while let Some(sample) = sub
            .receive()
            .map_err(|e| anyhow!("receive on {name}: {e:?}"))?
        {
            if !printer.print(sample.payload()) {
                return Ok(false);
            }
        }
        Ok(true)
    })
}

fn echo_events(
    node: &Node<ipc::Service>,
    name: &ServiceName,
    opts: &ProbeArgs,
    printer: &mut Printer<'_>,
    waiting: &mut Waiting<'_>,
) -> anyhow::Result<()> {
    let service = node
        .service_builder(name)
        .publish_subscribe::<[DvsEvent]>()
        .user_header::<EventBatchHeader>()
        .open()
        .map_err(|e| anyhow!("cannot open {name}: {e:?}"))?;
    if !waiting.for_publisher(node, || service.dynamic_config().number_of_publishers())? {
        return Ok(());
    }
    let buffer = service
        .static_config()
        .subscriber_max_buffer_size()
        .min(PROBE_BUFFER * 2);
    let sub = service
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| anyhow!("cannot subscribe to {name}: {e:?}"))?;
    wait_loop(node, name, opts, || {
        while let Some(sample) = sub
            .receive()
            .map_err(|e| anyhow!("receive on {name}: {e:?}"))?
        {
            let view = EventBatchView {
                header: *sample.user_header(),
                events: sample.payload(),
            };
            if !printer.print(&view) {
                return Ok(false);
            }
        }
        Ok(true)
    })
}
