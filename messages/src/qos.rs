//! Quality of service of each topic, in one place so that creators and openers never disagree
//! (a mismatch is an open error in iceoryx2).

/// Settings a stage uses to create (or open) a publish-subscribe service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    /// Samples a late joiner receives on connecting.
    pub history: usize,
    /// Largest subscriber buffer; readers may ask for less (a probe asks for what it needs).
    pub subscriber_max_buffer: usize,
    /// Readers at once (stages, probes, recorders).
    pub max_subscribers: usize,
    /// Writers at once (two, so a restarted stage can come up while the old one is cleaned).
    pub max_publishers: usize,
    /// Most iceoryx2 nodes that may hold the service at once ([`MAX_IOX2_NODES`]).
    pub max_nodes: usize,
    /// Newest wins: a full subscriber buffer drops its oldest sample, nothing ever blocks.
    pub safe_overflow: bool,
    /// Largest number of events a batch holds (slices only; 0 for fixed-size payloads).
    pub max_slice_len: usize,
}

/// Every stage output: newest wins, nothing ever blocks on a slow reader.
pub const STAGE_QOS: TopicQos = TopicQos {
    history: 1,
    subscriber_max_buffer: 32,
    max_subscribers: 8,
    max_publishers: 2,
    max_nodes: MAX_IOX2_NODES,
    safe_overflow: true,
    max_slice_len: 0,
};

/// DVS event batches: like [`STAGE_QOS`], with a bounded batch size.
pub const EVENTS_QOS: TopicQos = TopicQos {
    max_slice_len: MAX_EVENTS_PER_BATCH,
    ..STAGE_QOS
};

/// APS frames (180 kB each): few readers, short buffers, so the shared memory stays small.
pub const APS_QOS: TopicQos = TopicQos {
    history: 1,
    subscriber_max_buffer: 4,
    max_subscribers: 4,
    max_publishers: 2,
    max_slice_len: 0,
    ..STAGE_QOS
};

/// Event credits: no history (a dead reader's last credit must not reach a new replay), room for
/// a few readers.
pub const CREDIT_QOS: TopicQos = TopicQos {
    history: 0,
    subscriber_max_buffer: 16,
    max_subscribers: 2,
    max_publishers: 8,
    max_slice_len: 0,
    ..STAGE_QOS
};

/// Node counters: every node of an instance publishes on one service.
pub const STATS_QOS: TopicQos = TopicQos {
    history: 0,
    subscriber_max_buffer: 64,
    max_subscribers: 4,
    max_publishers: 32,
    max_slice_len: 0,
    ..STAGE_QOS
};

/// Largest DVS event batch; sources split larger bursts.
pub const MAX_EVENTS_PER_BATCH: usize = 8192;

/// Most nodes in one launch config.
pub const MAX_NODES: usize = 16;

/// Most iceoryx2 nodes in one instance (stage nodes, the launcher, probes, control clients).
pub const MAX_IOX2_NODES: usize = 64;

/// Event id: a sample was published. A publisher notifies the topic's event service with it after
/// every sample it sends.
pub const EVENT_SAMPLE: usize = 1;
/// Event id: a notifier was dropped (its stage stopped cleanly).
pub const EVENT_NOTIFIER_DROPPED: usize = 2;
/// Event id: a notifier's process died.
pub const EVENT_NOTIFIER_DEAD: usize = 3;

/// Settings of the event service that shares each topic's name: publishers notify it after each
/// sample ([`EVENT_SAMPLE`]), readers sleep on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventQos {
    /// Most iceoryx2 nodes that may hold the service at once.
    pub max_nodes: usize,
    /// Most listeners (readers) at once.
    pub max_listeners: usize,
    /// Most notifiers (writers) at once.
    pub max_notifiers: usize,
    /// Largest event id in use.
    pub event_id_max_value: usize,
    /// The event a listener gets when a notifier is dropped.
    pub notifier_dropped_event: usize,
    /// The event a listener gets when a notifier's process died.
    pub notifier_dead_event: usize,
}

/// The event service of every topic.
pub const EVENT_QOS: EventQos = EventQos {
    max_nodes: MAX_IOX2_NODES,
    max_listeners: 16,
    max_notifiers: 16,
    event_id_max_value: 255,
    notifier_dropped_event: EVENT_NOTIFIER_DROPPED,
    notifier_dead_event: EVENT_NOTIFIER_DEAD,
};
