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
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use iceoryx2::service::Service as _;
use predator_messages::{
    topic_of, ApsFrame, CnnInput, CnnOutput, ControllerState, DvsEvent, EventBatchHeader,
    EventCredit, GroundTruth, NodeStats, PreyPosition,
};
use predator_runtime::{clock, Instance, Payload};

use crate::probe::{json_line, render_image, text_line, Describe, EventBatchView, Line, RateMeter};

/// Buffer the probe asks for (at most the service's).
const PROBE_BUFFER: usize = 16;

/// Options of `predator probe SERVICE`.
pub struct EchoOptions {
    /// The topic (`cnn/input`) or full service name.
    pub service: String,
    /// One JSON object per sample per line.
    pub json: bool,
    /// Stop after this many samples.
    pub count: Option<u64>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Draw images in the terminal.
    pub show: bool,
    /// How long to wait for the service to appear.
    pub wait: Duration,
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

fn services(instance: &Instance) -> anyhow::Result<Vec<(ServiceName, String, usize)>> {
    let mut found = Vec::new();
    ipc::Service::list(instance.iox_config(), |details| {
        if let MessagingPattern::PublishSubscribe(ps) = details.static_details.messaging_pattern() {
            let name = *details.static_details.name();
            let payload = &ps.message_type_details().payload;
            found.push((name, payload.type_name().to_string(), payload.size()));
        }
        CallbackProgression::Continue
    })
    .map_err(|e| {
        anyhow!(
            "cannot list the services of instance {}: {e:?}",
            instance.name()
        )
    })?;
    found.sort_by(|a, b| a.0.as_str().cmp(b.0.as_str()));
    Ok(found)
}

/// `predator probe`: the services with their types and rates (measured over `window`).
pub fn list(instance: &Instance, window: Duration, json: bool) -> anyhow::Result<()> {
    let node = instance.create_node::<ipc::Service>(&format!("probe-{}", std::process::id()))?;
    let found = services(instance)?;
    let mut counters: Vec<(ServiceInfo, Option<Counter>)> = Vec::new();
    for (name, type_name, size) in found {
        let Some(topic) = topic_of(instance.name(), name.as_str()) else {
            continue;
        };
        let counter = counter_for(&node, &name, &type_name);
        counters.push((
            ServiceInfo {
                topic: topic.to_string(),
                type_name,
                payload_bytes: size,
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
        if node.wait(Duration::from_millis(10)).is_err() {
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
    if json {
        for i in &infos {
            println!("{}", serde_json::to_string(i)?);
        }
        return Ok(());
    }
    if infos.is_empty() {
        println!(
            "instance `{}` has no services (is it running?)",
            instance.name()
        );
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

fn counter_for(node: &Node<ipc::Service>, name: &ServiceName, type_name: &str) -> Option<Counter> {
    fn fixed<T: Payload>(node: &Node<ipc::Service>, name: &ServiceName) -> Option<Counter> {
        let sub = node
            .service_builder(name)
            .publish_subscribe::<T>()
            .open()
            .ok()?
            .subscriber_builder()
            .create()
            .ok()?;
        Some(counting(move || matches!(sub.receive(), Ok(Some(_)))))
    }
    match type_name {
        "predator::v1::DvsEvent" => {
            let sub = node
                .service_builder(name)
                .publish_subscribe::<[DvsEvent]>()
                .user_header::<EventBatchHeader>()
                .open()
                .ok()?
                .subscriber_builder()
                .create()
                .ok()?;
            Some(counting(move || matches!(sub.receive(), Ok(Some(_)))))
        }
        "predator::v1::CnnInput" => fixed::<CnnInput>(node, name),
        "predator::v1::CnnOutput" => fixed::<CnnOutput>(node, name),
        "predator::v1::ApsFrame" => fixed::<ApsFrame>(node, name),
        "predator::v1::PreyPosition" => fixed::<PreyPosition>(node, name),
        "predator::v1::ControllerState" => fixed::<ControllerState>(node, name),
        "predator::v1::NodeStats" => fixed::<NodeStats>(node, name),
        "predator::v1::GroundTruth" => fixed::<GroundTruth>(node, name),
        "predator::v1::EventCredit" => fixed::<EventCredit>(node, name),
        _ => None,
    }
}

/// `predator probe SERVICE`.
pub fn echo(instance: &Instance, opts: &EchoOptions) -> anyhow::Result<()> {
    let topic = topic_of(instance.name(), &opts.service)
        .unwrap_or(&opts.service)
        .to_string();
    let name = instance.service_name(&topic)?;
    let node = instance.create_node::<ipc::Service>(&format!("probe-{}", std::process::id()))?;
    let deadline = Instant::now() + opts.wait;
    let type_name = loop {
        if let Some((_, t, _)) = services(instance)?.into_iter().find(|(n, _, _)| *n == name) {
            break t;
        }
        if Instant::now() >= deadline {
            let known: Vec<String> = services(instance)?
                .iter()
                .filter_map(|(n, _, _)| topic_of(instance.name(), n.as_str()).map(str::to_string))
                .collect();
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
        if node.wait(Duration::from_millis(20)).is_err() {
            return Ok(());
        }
    };
    let mut printer = Printer::new(&topic, &type_name, opts);
    match type_name.as_str() {
        "predator::v1::DvsEvent" => echo_events(&node, &name, opts, &mut printer),
        "predator::v1::CnnInput" => echo_fixed::<CnnInput>(&node, &name, opts, &mut printer),
        "predator::v1::CnnOutput" => echo_fixed::<CnnOutput>(&node, &name, opts, &mut printer),
        "predator::v1::ApsFrame" => echo_fixed::<ApsFrame>(&node, &name, opts, &mut printer),
        "predator::v1::PreyPosition" => {
            echo_fixed::<PreyPosition>(&node, &name, opts, &mut printer)
        }
        "predator::v1::ControllerState" => {
            echo_fixed::<ControllerState>(&node, &name, opts, &mut printer)
        }
        "predator::v1::NodeStats" => echo_fixed::<NodeStats>(&node, &name, opts, &mut printer),
        "predator::v1::GroundTruth" => echo_fixed::<GroundTruth>(&node, &name, opts, &mut printer),
        "predator::v1::EventCredit" => echo_fixed::<EventCredit>(&node, &name, opts, &mut printer),
        other => bail!("the probe does not know the type `{other}` of `{topic}`"),
    }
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
    fn new(topic: &'a str, type_name: &'a str, opts: &EchoOptions) -> Self {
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
    opts: &EchoOptions,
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
    waitset
        .wait_and_process(|_| {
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
    opts: &EchoOptions,
    printer: &mut Printer<'_>,
) -> anyhow::Result<()> {
    let service = node
        .service_builder(name)
        .publish_subscribe::<T>()
        .open()
        .map_err(|e| anyhow!("cannot open {name}: {e:?}"))?;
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
    opts: &EchoOptions,
    printer: &mut Printer<'_>,
) -> anyhow::Result<()> {
    let service = node
        .service_builder(name)
        .publish_subscribe::<[DvsEvent]>()
        .user_header::<EventBatchHeader>()
        .open()
        .map_err(|e| anyhow!("cannot open {name}: {e:?}"))?;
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
