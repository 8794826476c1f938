//! The launcher's readers of a simulated run: the world's state and score, the ground truth, the
//! CNN outputs, the positions and the controller's decisions, fed to a [`ChaseRecorder`].

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ipc, Node};
use predator_messages::topic::{self, Topic};
use predator_messages::{
    ChaseSummary, CnnOutput, ControllerState, GroundTruth, PreyPosition, WorldState,
};
use predator_runtime::{Instance, Payload};

use crate::chase::ChaseRecorder;

type Reader<T> = Subscriber<ipc::Service, T, ()>;

/// Opens (or creates, with the topic's own settings) `topic` for reading.
fn reader<T: Payload>(
    node: &Node<ipc::Service>,
    instance: &Instance,
    topic: Topic<T>,
) -> anyhow::Result<Reader<T>> {
    let name = instance.service_name(topic.name)?;
    let builder = node.service_builder(&name).publish_subscribe::<T>();
    predator_runtime::with_qos(builder, &topic.qos)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("cannot open {name}: {e:?}"))?
        .subscriber_builder()
        .buffer_size(topic.qos.subscriber_max_buffer)
        .create()
        .map_err(|e| anyhow::anyhow!("cannot subscribe to {name}: {e:?}"))
}

/// Hands every waiting sample of `reader` to `f`.
fn drain<T: Payload>(reader: &Reader<T>, mut f: impl FnMut(&T)) {
    while let Ok(Some(sample)) = reader.receive() {
        f(sample.payload());
    }
}

/// The readers and the recorder.
pub struct ChaseFeed {
    world: Reader<WorldState>,
    summary: Reader<ChaseSummary>,
    truth: Reader<GroundTruth>,
    outputs: Reader<CnnOutput>,
    positions: Reader<PreyPosition>,
    states: Reader<ControllerState>,
    /// What was read so far.
    pub recorder: ChaseRecorder,
}

impl ChaseFeed {
    /// Subscribes to every topic the chase report reads.
    pub fn new(node: &Node<ipc::Service>, instance: &Instance) -> anyhow::Result<Self> {
        Ok(Self {
            world: reader(node, instance, topic::SIM_WORLD)?,
            summary: reader(node, instance, topic::SIM_CHASE)?,
            truth: reader(node, instance, topic::GROUND_TRUTH)?,
            outputs: reader(node, instance, topic::CNN_OUTPUT)?,
            positions: reader(node, instance, topic::PREY_POSITION)?,
            states: reader(node, instance, topic::CONTROLLER_STATE)?,
            recorder: ChaseRecorder::new(),
        })
    }

    /// Takes what arrived: the truth before the outputs scored against it.
    pub fn poll(&mut self) {
        let r = &mut self.recorder;
        drain(&self.world, |w| r.world(w));
        drain(&self.summary, |s| r.summary(s));
        drain(&self.truth, |g| r.truth(g));
        drain(&self.outputs, |o| r.cnn_output(o));
        drain(&self.positions, |p| r.position(p));
        drain(&self.states, |s| r.controller(s));
    }
}
