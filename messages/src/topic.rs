//! Every topic of the pipeline, each with its name, its payload type and its settings in one
//! typed constant, and [`ALL`], the same as a table for tools that handle any topic (the probe,
//! the launcher, code generators for other languages).
//!
//! A topic is the part of a service name after the instance (`cnn/input` in
//! `predator/sim/cnn/input`). A stage never writes a topic's name, type or QoS itself: it passes
//! the constant, and the runtime opens the service with the constant's settings, so a creator and
//! an opener can never disagree.
//!
//! Adding a payload: define it in [`crate::payload`], add its constant here and its row to
//! [`ALL`] (a test checks that every constant is in the table).
//!
//! ```
//! use predator_messages::topic;
//! assert_eq!(topic::CNN_INPUT.name, "cnn/input");
//! assert_eq!(topic::CNN_INPUT.payload_type_name(), "predator::v1::CnnInput");
//! ```

use core::marker::PhantomData;

use iceoryx2::prelude::ZeroCopySend;

use crate::layout::type_name_of;
use crate::{
    ApsFrame, ChaseSummary, CnnInput, CnnOutput, ControllerState, DvsEvent, EventBatchHeader,
    EventCredit, GroundTruth, NodeStats, PreyPosition, TopicQos, WorldState, APS_QOS, CREDIT_QOS,
    EVENTS_QOS, STAGE_QOS, STATS_QOS,
};

/// A topic whose samples are `T` (a fixed-size payload, or `[E]` for a slice of `E`) with the
/// user header `H`.
pub struct Topic<T: ?Sized + 'static, H: 'static = ()> {
    /// The name within an instance.
    pub name: &'static str,
    /// The settings every creator and opener uses.
    pub qos: TopicQos,
    payload: PhantomData<fn() -> (*const T, H)>,
}

impl<T: ?Sized, H> Clone for Topic<T, H> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T: ?Sized, H> Copy for Topic<T, H> {}

impl<T: ?Sized, H> core::fmt::Debug for Topic<T, H> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Topic").field("name", &self.name).finish()
    }
}

impl<T: ?Sized, H> Topic<T, H> {
    /// The topic `name` with the settings `qos` (for tests and tools; the pipeline's topics are
    /// the constants of this module).
    pub const fn new(name: &'static str, qos: TopicQos) -> Self {
        Self {
            name,
            qos,
            payload: PhantomData,
        }
    }
}

/// What a tool needs to know of a topic without knowing its types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicInfo {
    /// The name within an instance.
    pub name: &'static str,
    /// The payload's type name as iceoryx2 records it (the element's, for a slice).
    pub payload_type: &'static str,
    /// Whether samples are slices of the payload type.
    pub slice: bool,
    /// The user header's type name, when there is one.
    pub header_type: Option<&'static str>,
    /// The settings.
    pub qos: TopicQos,
}

impl<T: ZeroCopySend, H> Topic<T, H> {
    /// The payload's type name as iceoryx2 records it for the service.
    pub fn payload_type_name(&self) -> String {
        type_name_of::<T>()
    }
}

impl<E: ZeroCopySend, H: ZeroCopySend> Topic<[E], H> {
    /// The element's type name as iceoryx2 records it for the service.
    pub fn payload_type_name(&self) -> String {
        type_name_of::<E>()
    }

    /// The user header's type name.
    pub fn header_type_name(&self) -> String {
        type_name_of::<H>()
    }
}

/// DVS event batches (`[DvsEvent]` with an [`EventBatchHeader`]), from the sensor.
pub const DVS_EVENTS: Topic<[DvsEvent], EventBatchHeader> = Topic::new("dvs/events", EVENTS_QOS);
/// APS frames, from the sensor.
pub const APS_FRAMES: Topic<ApsFrame> = Topic::new("aps/frames", APS_QOS);
/// Event credits: how far each stage reading `dvs/events` has got.
pub const DVS_CREDIT: Topic<EventCredit> = Topic::new("dvs/credit", CREDIT_QOS);
/// Ground truth, from the sensor (labelled recordings, simulator).
pub const GROUND_TRUTH: Topic<GroundTruth> = Topic::new("truth/labels", STAGE_QOS);
/// CNN inputs, from the accumulator.
pub const CNN_INPUT: Topic<CnnInput> = Topic::new("cnn/input", STAGE_QOS);
/// CNN outputs, from the inferencer.
pub const CNN_OUTPUT: Topic<CnnOutput> = Topic::new("cnn/output", STAGE_QOS);
/// Prey position, from the extractor.
pub const PREY_POSITION: Topic<PreyPosition> = Topic::new("prey/position", STAGE_QOS);
/// Controller state, from the controller.
pub const CONTROLLER_STATE: Topic<ControllerState> = Topic::new("controller/state", STAGE_QOS);
/// The simulated world's state, from the world stage (at least 500 per simulated second).
pub const SIM_WORLD: Topic<WorldState> = Topic::new("sim/world", STAGE_QOS);
/// The chase's score so far, from the world stage.
pub const SIM_CHASE: Topic<ChaseSummary> = Topic::new("sim/chase", STAGE_QOS);
/// Counters of every node, about once a second.
pub const NODE_STATS: Topic<NodeStats> = Topic::new("runtime/stats", STATS_QOS);

/// The launcher's control requests ([`crate::ControlRequest`] -> [`crate::ControlReply`]), a
/// request-response service (not a topic of this table); an event service of the same name wakes
/// the launcher.
pub const CONTROL: &str = "launcher/control";

const fn row(name: &'static str, payload_type: &'static str, qos: TopicQos) -> TopicInfo {
    TopicInfo {
        name,
        payload_type,
        slice: false,
        header_type: None,
        qos,
    }
}

/// Every topic of the pipeline, in the order the data flows.
pub const ALL: &[TopicInfo] = &[
    TopicInfo {
        name: DVS_EVENTS.name,
        payload_type: "predator::v1::DvsEvent",
        slice: true,
        header_type: Some("predator::v1::EventBatchHeader"),
        qos: EVENTS_QOS,
    },
    row(APS_FRAMES.name, "predator::v1::ApsFrame", APS_QOS),
    row(DVS_CREDIT.name, "predator::v1::EventCredit", CREDIT_QOS),
    row(GROUND_TRUTH.name, "predator::v2::GroundTruth", STAGE_QOS),
    row(CNN_INPUT.name, "predator::v1::CnnInput", STAGE_QOS),
    row(CNN_OUTPUT.name, "predator::v1::CnnOutput", STAGE_QOS),
    row(PREY_POSITION.name, "predator::v1::PreyPosition", STAGE_QOS),
    row(
        CONTROLLER_STATE.name,
        "predator::v1::ControllerState",
        STAGE_QOS,
    ),
    row(SIM_WORLD.name, "predator::v1::WorldState", STAGE_QOS),
    row(SIM_CHASE.name, "predator::v1::ChaseSummary", STAGE_QOS),
    row(NODE_STATS.name, "predator::v2::NodeStats", STATS_QOS),
];

/// The row of [`ALL`] named `name`.
pub fn info(name: &str) -> Option<&'static TopicInfo> {
    ALL.iter().find(|t| t.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixed<T: ZeroCopySend>(t: Topic<T>) -> (String, bool, Option<String>, TopicQos) {
        (t.payload_type_name(), false, None, t.qos)
    }

    #[test]
    fn the_table_holds_every_constant_with_its_real_type_names_and_settings() {
        let events = (
            DVS_EVENTS.payload_type_name(),
            true,
            Some(DVS_EVENTS.header_type_name()),
            DVS_EVENTS.qos,
        );
        let constants = [
            (DVS_EVENTS.name, events),
            (APS_FRAMES.name, fixed(APS_FRAMES)),
            (DVS_CREDIT.name, fixed(DVS_CREDIT)),
            (GROUND_TRUTH.name, fixed(GROUND_TRUTH)),
            (CNN_INPUT.name, fixed(CNN_INPUT)),
            (CNN_OUTPUT.name, fixed(CNN_OUTPUT)),
            (PREY_POSITION.name, fixed(PREY_POSITION)),
            (CONTROLLER_STATE.name, fixed(CONTROLLER_STATE)),
            (SIM_WORLD.name, fixed(SIM_WORLD)),
            (SIM_CHASE.name, fixed(SIM_CHASE)),
            (NODE_STATS.name, fixed(NODE_STATS)),
        ];
        assert_eq!(constants.len(), ALL.len());
        for (name, (payload, slice, header, qos)) in constants {
            let row = info(name).unwrap_or_else(|| panic!("{name} is not in ALL"));
            assert_eq!(row.payload_type, payload, "{name}");
            assert_eq!(row.slice, slice, "{name}");
            assert_eq!(row.header_type.map(str::to_string), header, "{name}");
            assert_eq!(row.qos, qos, "{name}");
        }
    }
}
