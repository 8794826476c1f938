//! One stage's iceoryx2 node, its port constructors and its wait loop.

use std::cell::Cell;
use std::rc::Rc;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::{ipc, CallbackProgression, Node, WaitSetBuilder, WaitSetGuard};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::Service;
use iceoryx2::waitset::WaitSetRunResult;
use predator_messages::topic::{self, Topic};
use predator_messages::{env, fixed_text, NodeStats, Stamp};

use crate::ports::{consume_events, PortId, Wakeable};
use crate::services::{EventPubSub, EventTopic, PubSub};
use crate::stats::Counters;
use crate::{
    clock, EventInput, EventOutput, Input, Instance, Output, Payload, RuntimeError, StageParams,
};

/// How often a node publishes its counters and cleans up after dead nodes.
pub const HOUSEKEEPING_PERIOD: Duration = Duration::from_secs(1);

/// Why the stage loop woke the handler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The input with this id has samples.
    Input(PortId),
    /// The input with this id missed its deadline: upstream has been silent too long.
    Stale(PortId),
    /// The stage's own period elapsed (sources pace themselves with it).
    Tick,
}

impl Wake {
    /// True when `input` has samples.
    pub fn has_data<S: Service>(&self, input: &impl Wakeable<S>) -> bool {
        *self == Self::Input(input.id())
    }

    /// True when `input` missed its deadline.
    pub fn is_stale<S: Service>(&self, input: &impl Wakeable<S>) -> bool {
        *self == Self::Stale(input.id())
    }
}

/// What the handler wants the loop to do next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep running.
    Continue,
    /// Leave the loop (a finished source).
    Stop,
}

/// Why [`StageNode::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// SIGINT or SIGTERM.
    Signal,
    /// The handler returned [`Flow::Stop`].
    Finished,
}

/// Opens (or creates) the instance's node-counters service.
pub fn open_stats<S: Service>(
    node: &Node<S>,
    instance: &Instance,
) -> Result<PubSub<S, NodeStats, ()>, RuntimeError> {
    crate::services::open_topic(node, instance, topic::NODE_STATS)
}

/// A stage's iceoryx2 node with its counters.
pub struct StageNode<S: Service> {
    instance: Instance,
    name: String,
    node: Node<S>,
    counters: Rc<Counters>,
    stats: Publisher<S, NodeStats, ()>,
    stats_seq: Cell<u64>,
    pid: u32,
}

impl<S: Service> StageNode<S> {
    /// Creates the node `name` of `instance`.
    pub fn new(instance: Instance, name: &str) -> Result<Self, RuntimeError> {
        crate::validate_node_name(name)?;
        let node = instance.create_node::<S>(name)?;
        let stats_name = instance.service_name(topic::NODE_STATS.name)?;
        let stats_service = open_stats(&node, &instance)?;
        let stats = stats_service
            .publisher_builder()
            .create()
            .map_err(|e| RuntimeError::iox("create publisher on", stats_name.as_str(), e))?;
        Ok(Self {
            instance,
            name: name.to_string(),
            node,
            counters: Rc::default(),
            stats,
            stats_seq: Cell::new(0),
            pid: std::process::id(),
        })
    }

    /// The node the launcher started this process as (`PREDATOR_INSTANCE`, `PREDATOR_NODE`).
    pub fn from_env() -> Result<Self, RuntimeError> {
        let instance = Instance::from_env()?;
        let name =
            std::env::var(env::NODE).map_err(|_| RuntimeError::MissingEnv { name: env::NODE })?;
        Self::new(instance, &name)
    }

    /// The whole launcher contract of a stage process: its parameters from `PREDATOR_PARAMS`
    /// (JSON; `{}` when unset), resolved and validated, then the node the launcher started it as
    /// (instance and node name from the environment). Parameters are checked first, so refused
    /// ones leave no iceoryx2 file behind.
    pub fn from_launcher<P: StageParams>(stage: &'static str) -> Result<(Self, P), RuntimeError> {
        let json = std::env::var(env::PARAMS).unwrap_or_else(|_| "{}".into());
        let params = parse_params::<P>(stage, &json)?;
        Ok((Self::from_env()?, params))
    }

    /// The instance.
    pub fn instance(&self) -> &Instance {
        &self.instance
    }

    /// The node name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The node's counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The iceoryx2 node.
    pub fn iox_node(&self) -> &Node<S> {
        &self.node
    }

    fn event_service(&self, full: &str) -> Result<EventFactory<S>, RuntimeError> {
        let name = self.instance.service_name_full(full)?;
        crate::services::open_event_service(&self.node, &name)
    }

    fn notifier(&self, full: &str) -> Result<Notifier<S>, RuntimeError> {
        self.event_service(full)?
            .notifier_builder()
            .create()
            .map_err(|e| RuntimeError::iox("create notifier on", full, e))
    }

    fn listener(&self, full: &str) -> Result<Listener<S>, RuntimeError> {
        self.event_service(full)?
            .listener_builder()
            .create()
            .map_err(|e| RuntimeError::iox("create listener on", full, e))
    }

    fn fixed_service<T: Payload>(
        &self,
        topic: Topic<T>,
    ) -> Result<(String, PubSub<S, T, ()>), RuntimeError> {
        let service = crate::services::open_topic(&self.node, &self.instance, topic)?;
        Ok((
            self.instance.service_name(topic.name)?.as_str().to_string(),
            service,
        ))
    }

    fn events_service(&self, topic: EventTopic) -> Result<(String, EventPubSub<S>), RuntimeError> {
        let service = crate::services::open_event_topic(&self.node, &self.instance, topic)?;
        Ok((
            self.instance.service_name(topic.name)?.as_str().to_string(),
            service,
        ))
    }

    /// Opens (or creates) `topic` for publishing messages of type `T`.
    pub fn output<T: Payload>(&self, topic: Topic<T>) -> Result<Output<S, T>, RuntimeError> {
        let (full, service) = self.fixed_service::<T>(topic)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| RuntimeError::iox("create publisher on", &full, e))?;
        Ok(Output {
            notifier: self.notifier(&full)?,
            service: full,
            factory: service,
            publisher,
            seq: Cell::new(0),
            counters: self.counters.clone(),
        })
    }

    /// Opens (or creates) `topic` for flow-control messages (event credits): like
    /// [`Self::output`], but they are not the stage's data, so its counters do not count them.
    pub fn control_output<T: Payload>(
        &self,
        topic: Topic<T>,
    ) -> Result<Output<S, T>, RuntimeError> {
        let mut output = self.output(topic)?;
        output.counters = Rc::new(Counters::default());
        Ok(output)
    }

    /// Opens (or creates) `topic` for reading flow-control messages from any number of
    /// publishers: like [`Self::input`], but uncounted, and without sequence-gap tracking (which
    /// assumes one publisher).
    pub fn control_input<T: Payload>(&self, topic: Topic<T>) -> Result<Input<S, T>, RuntimeError> {
        let mut input = self.input(topic, None)?;
        input.counters = Rc::new(Counters::default());
        Ok(input)
    }

    /// Opens (or creates) `topic` for publishing DVS event batches.
    pub fn event_output(&self, topic: EventTopic) -> Result<EventOutput<S>, RuntimeError> {
        let (full, service) = self.events_service(topic)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(topic.qos.max_slice_len)
            .allocation_strategy(EventOutput::<S>::ALLOCATION)
            .create()
            .map_err(|e| RuntimeError::iox("create publisher on", &full, e))?;
        Ok(EventOutput {
            notifier: self.notifier(&full)?,
            service: full,
            factory: service,
            publisher,
            seq: Cell::new(0),
            counters: self.counters.clone(),
        })
    }

    /// Opens (or creates) `topic` for reading messages of type `T`; `deadline` is how long the
    /// input may stay silent before the loop reports it stale.
    pub fn input<T: Payload>(
        &self,
        topic: Topic<T>,
        deadline: Option<Duration>,
    ) -> Result<Input<S, T>, RuntimeError> {
        let (full, service) = self.fixed_service::<T>(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(topic.qos.subscriber_max_buffer)
            .create()
            .map_err(|e| RuntimeError::iox("create subscriber on", &full, e))?;
        Ok(Input {
            id: PortId::next(),
            listener: self.listener(&full)?,
            service: full,
            subscriber,
            deadline,
            seq: Cell::default(),
            counters: self.counters.clone(),
        })
    }

    /// Opens (or creates) `topic` for reading DVS event batches.
    pub fn event_input(
        &self,
        topic: EventTopic,
        deadline: Option<Duration>,
    ) -> Result<EventInput<S>, RuntimeError> {
        let (full, service) = self.events_service(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(topic.qos.subscriber_max_buffer)
            .create()
            .map_err(|e| RuntimeError::iox("create subscriber on", &full, e))?;
        Ok(EventInput {
            id: PortId::next(),
            listener: self.listener(&full)?,
            service: full,
            subscriber,
            deadline,
            seq: Cell::default(),
            counters: self.counters.clone(),
        })
    }

    /// Publishes the node's counters now.
    pub fn publish_stats(&self) {
        let mut stats = NodeStats {
            node: fixed_text(&self.name),
            pid: self.pid,
            ..NodeStats::default()
        };
        self.counters.fill(&mut stats, clock::now_host_ns());
        stats.stamp = Stamp {
            seq: self.stats_seq.get(),
            published_host_ns: clock::now_host_ns(),
            ..stats.stamp
        };
        self.stats_seq.set(self.stats_seq.get() + 1);
        if let Err(e) = self.stats.send_copy(stats) {
            tracing::warn!(error = ?e, "cannot publish node counters");
        }
    }
}

impl StageNode<ipc::Service> {
    /// The stage loop: sleeps until an input has data, an input misses its deadline, or the
    /// stage's `period` elapses, and calls `handler` for each; publishes the counters and cleans
    /// up dead nodes every [`HOUSEKEEPING_PERIOD`]. Returns on SIGINT/SIGTERM, when the handler
    /// returns [`Flow::Stop`], or with the handler's error.
    pub fn run(
        &self,
        inputs: &[&dyn Wakeable<ipc::Service>],
        period: Option<Duration>,
        mut handler: impl FnMut(Wake) -> Result<Flow, RuntimeError>,
    ) -> Result<Stop, RuntimeError> {
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| RuntimeError::iox("create waitset for", &self.name, e))?;
        let mut guards: Vec<WaitSetGuard<'_, '_, ipc::Service>> = Vec::with_capacity(inputs.len());
        for input in inputs {
            let guard = match input.deadline() {
                Some(d) => waitset.attach_deadline(input.listener(), d),
                None => waitset.attach_notification(input.listener()),
            }
            .map_err(|e| RuntimeError::iox("attach to waitset", input.service(), e))?;
            guards.push(guard);
        }
        let housekeeping = waitset
            .attach_interval(HOUSEKEEPING_PERIOD)
            .map_err(|e| RuntimeError::iox("attach timer for", &self.name, e))?;
        let tick = period
            .map(|p| waitset.attach_interval(p))
            .transpose()
            .map_err(|e| RuntimeError::iox("attach period for", &self.name, e))?;

        tracing::info!(node = %self.name, instance = %self.instance.name(), "stage running");
        let mut failure = None;
        let outcome = crate::signals::wait_and_process(&waitset, |id| {
            let mut step = || -> Result<Flow, RuntimeError> {
                for (input, guard) in inputs.iter().zip(&guards) {
                    if id.has_event_from(guard) {
                        consume_events(input.listener(), input.service());
                        if handler(Wake::Input(input.id()))? == Flow::Stop {
                            return Ok(Flow::Stop);
                        }
                    } else if id.has_missed_deadline(guard) {
                        self.counters.went_stale();
                        tracing::debug!(service = input.service(), "input is stale");
                        if handler(Wake::Stale(input.id()))? == Flow::Stop {
                            return Ok(Flow::Stop);
                        }
                    }
                }
                if let Some(t) = &tick {
                    if id.has_event_from(t) && handler(Wake::Tick)? == Flow::Stop {
                        return Ok(Flow::Stop);
                    }
                }
                if id.has_event_from(&housekeeping) {
                    self.publish_stats();
                    let cleanup = self.node.try_cleanup_dead_nodes();
                    if cleanup.cleanups > 0 {
                        tracing::info!(removed = cleanup.cleanups, "cleaned up dead nodes");
                    }
                }
                Ok(Flow::Continue)
            };
            match step() {
                Ok(Flow::Continue) => CallbackProgression::Continue,
                Ok(Flow::Stop) => CallbackProgression::Stop,
                Err(e) => {
                    failure = Some(e);
                    CallbackProgression::Stop
                }
            }
        });
        self.publish_stats();
        if let Some(e) = failure {
            return Err(e);
        }
        match outcome {
            Ok(WaitSetRunResult::TerminationRequest) => {
                tracing::info!(node = %self.name, "stopping on signal");
                Ok(Stop::Signal)
            }
            Ok(_) => Ok(Stop::Finished),
            Err(e) => Err(RuntimeError::iox("wait in", &self.name, e)),
        }
    }
}

/// `json` (the launcher's `PREDATOR_PARAMS`) as the parameters of `stage`, resolved against the
/// working folder (the launcher made paths absolute) and validated.
pub fn parse_params<P: StageParams>(stage: &'static str, json: &str) -> Result<P, RuntimeError> {
    let mut de = serde_json::Deserializer::from_str(json);
    P::checked(&mut de, std::path::Path::new(".")).map_err(|e| match e {
        crate::CheckedParamsError::Shape(source) => RuntimeError::ParamsShape { stage, source },
        crate::CheckedParamsError::Value(e) => RuntimeError::Param(e),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use predator_messages::{CnnInput, DvsEvent, EventBatchHeader, STAGE_QOS};

    const ONE: Topic<CnnInput> = Topic::new("t/one", STAGE_QOS);
    const QUIET: Topic<CnnInput> = Topic::new("t/quiet", STAGE_QOS);
    const EVENTS: EventTopic = Topic::new("t/events", predator_messages::EVENTS_QOS);

    fn instance(tag: &str) -> Instance {
        Instance::new(&format!("rt{tag}{}", std::process::id()), None).unwrap()
    }

    #[test]
    fn a_published_message_arrives_with_its_stamp_and_seq_gaps_count_as_drops() {
        let node = StageNode::<ipc::Service>::new(instance("a"), "stage").unwrap();
        let output = node.output(ONE).unwrap();
        assert_eq!(output.readers(), 0);
        let input = node.input(ONE, None).unwrap();
        assert_eq!(output.readers(), 1);
        let origin = Stamp {
            origin_t_us: 42,
            origin_host_ns: clock::now_host_ns(),
            ..Stamp::default()
        };
        for i in 0..3u32 {
            output.publish(&origin, |m| m.event_count = i).unwrap();
        }
        let mut got = Vec::new();
        input
            .drain(16, |m| {
                got.push((m.stamp.seq, m.event_count, m.stamp.origin_t_us));
                Ok(())
            })
            .unwrap();
        assert_eq!(got, [(0, 0, 42), (1, 1, 42), (2, 2, 42)]);
        assert_eq!(node.counters().samples_out(), 3);
        assert_eq!(node.counters().samples_in(), 3);

        // A reader that falls behind loses the oldest samples (newest wins) and counts them.
        for i in 0..40u32 {
            output.publish(&origin, |m| m.event_count = i).unwrap();
        }
        let newest = input.newest().unwrap().unwrap();
        assert_eq!(newest.event_count, 39);
        let mut stats = NodeStats::default();
        node.counters().fill(&mut stats, clock::now_host_ns());
        // The buffer holds the newest 32 (seq 11..=42): seq 3..=10 were overwritten (8 lost),
        // and `newest` skipped 31 of the 32 it received.
        let buffer = predator_messages::STAGE_QOS.subscriber_max_buffer as u64;
        assert_eq!(stats.samples_in, 3 + buffer, "{stats:?}");
        assert_eq!(stats.dropped, (40 - buffer) + (buffer - 1), "{stats:?}");
    }

    #[test]
    fn an_untimed_output_counts_the_sample_and_takes_no_latency() {
        let node = StageNode::<ipc::Service>::new(instance("d"), "stage").unwrap();
        let output = node.output(ONE).unwrap();
        // An origin long ago: a keep-alive repeating an old decision.
        let old = Stamp {
            origin_host_ns: 1,
            ..Stamp::default()
        };
        output.publish_untimed(&old, |m| m.event_count = 1).unwrap();
        let mut stats = NodeStats::default();
        node.counters().fill(&mut stats, clock::now_host_ns());
        assert_eq!((stats.samples_out, stats.latency_samples), (1, 0));
        output.publish(&old, |m| m.event_count = 2).unwrap();
        node.counters().fill(&mut stats, clock::now_host_ns());
        assert_eq!((stats.samples_out, stats.latency_samples), (2, 1));
        assert!(stats.p50_latency_us > 0.0);
    }

    #[test]
    fn event_batches_carry_their_header_and_events() {
        let node = StageNode::<ipc::Service>::new(instance("b"), "stage").unwrap();
        let output = node.event_output(EVENTS).unwrap();
        let input = node.event_input(EVENTS, None).unwrap();
        let events: Vec<DvsEvent> = (0..100)
            .map(|i| DvsEvent::new(i, 3, 4, i % 2 == 0))
            .collect();
        let header = EventBatchHeader {
            first_t_us: 0,
            last_t_us: 99,
            width: 240,
            height: 180,
            ..EventBatchHeader::default()
        };
        output.publish(header, &Stamp::default(), &events).unwrap();
        let mut seen = 0;
        input
            .drain(4, |h, e| {
                assert_eq!((h.width, h.height, h.last_t_us), (240, 180, 99));
                assert_eq!(e, &events[..]);
                seen += 1;
                Ok(())
            })
            .unwrap();
        assert_eq!(seen, 1);
        let too_many = vec![DvsEvent::default(); EventOutput::<ipc::Service>::MAX_EVENTS + 1];
        assert!(output
            .publish(header, &Stamp::default(), &too_many)
            .is_err());
    }

    #[test]
    fn a_silent_input_is_reported_stale_by_the_loop() {
        let node = StageNode::<ipc::Service>::new(instance("c"), "stage").unwrap();
        let input = node.input(QUIET, Some(Duration::from_millis(20))).unwrap();
        let mut stale = 0;
        let stop = node
            .run(&[&input], None, |wake| {
                if wake.is_stale(&input) {
                    stale += 1;
                }
                Ok(if stale >= 3 {
                    Flow::Stop
                } else {
                    Flow::Continue
                })
            })
            .unwrap();
        assert_eq!(stop, Stop::Finished);
        let mut stats = NodeStats::default();
        node.counters().fill(&mut stats, clock::now_host_ns());
        assert_eq!(stats.stale, 3);
    }
}
