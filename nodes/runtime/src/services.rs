//! Creating and opening a topic's two services (publish-subscribe and event) with the topic's
//! settings: the one place stages, the launcher and tools do it, so no participant can ask for
//! settings another did not create the service with.
//!
//! The launcher creates every topic's services ([`TopicServices::create_all`]) before it starts
//! the first node and holds them while it runs. So whichever process starts first, and in
//! whatever language, it opens services that already have the instance's settings: a foreign
//! process that opens with iceoryx2's defaults can no longer create them with those defaults
//! and make the stages that come later fail to open.

use std::any::Any;

use iceoryx2::prelude::{EventId, Node, ServiceName};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::Service;
use predator_messages::topic::{self, Topic};
use predator_messages::{DvsEvent, EventBatchHeader, EventQos, TopicQos, EVENT_QOS};

use crate::{Instance, Payload, RuntimeError};

/// The DVS event batch topic type.
pub type EventTopic = Topic<[DvsEvent], EventBatchHeader>;
/// A publish-subscribe service of this runtime.
pub type PubSub<S, T, H> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, H>;
/// The DVS event batch service.
pub type EventPubSub<S> = PubSub<S, [DvsEvent], EventBatchHeader>;

/// Applies a topic's settings to a publish-subscribe builder: every participant of a topic,
/// creator or opener, asks for the same, so opening can never fail on a mismatch.
pub fn with_qos<P, H, S>(
    builder: iceoryx2::service::builder::publish_subscribe::Builder<P, H, S>,
    q: &TopicQos,
) -> iceoryx2::service::builder::publish_subscribe::Builder<P, H, S>
where
    P: core::fmt::Debug + ?Sized + iceoryx2::prelude::ZeroCopySend + iceoryx2::prelude::IceoryxSend,
    H: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend,
    S: Service,
{
    builder
        .history_size(q.history)
        .subscriber_max_buffer_size(q.subscriber_max_buffer)
        .max_subscribers(q.max_subscribers)
        .max_publishers(q.max_publishers)
        .max_nodes(q.max_nodes)
        .enable_safe_overflow(q.safe_overflow)
}

/// Applies the event service settings to an event builder.
pub fn event_with_qos<S: Service>(
    builder: iceoryx2::service::builder::event::Builder<S>,
    q: &EventQos,
) -> iceoryx2::service::builder::event::Builder<S> {
    builder
        .max_nodes(q.max_nodes)
        .max_listeners(q.max_listeners)
        .max_notifiers(q.max_notifiers)
        .event_id_max_value(q.event_id_max_value)
        .notifier_dropped_event(EventId::new(q.notifier_dropped_event))
        .notifier_dead_event(EventId::new(q.notifier_dead_event))
}

/// Opens (or creates) the publish-subscribe service of the fixed-size `topic`.
pub fn open_topic<S: Service, T: Payload>(
    node: &Node<S>,
    instance: &Instance,
    topic: Topic<T>,
) -> Result<PubSub<S, T, ()>, RuntimeError> {
    let name = instance.service_name(topic.name)?;
    let builder = node.service_builder(&name).publish_subscribe::<T>();
    with_qos(builder, &topic.qos)
        .open_or_create()
        .map_err(|e| RuntimeError::iox("open", name.as_str(), e))
}

/// Opens (or creates) the publish-subscribe service of the DVS event batch `topic`.
pub fn open_event_topic<S: Service>(
    node: &Node<S>,
    instance: &Instance,
    topic: EventTopic,
) -> Result<EventPubSub<S>, RuntimeError> {
    let name = instance.service_name(topic.name)?;
    let builder = node
        .service_builder(&name)
        .publish_subscribe::<[DvsEvent]>()
        .user_header::<EventBatchHeader>();
    with_qos(builder, &topic.qos)
        .open_or_create()
        .map_err(|e| RuntimeError::iox("open", name.as_str(), e))
}

/// Opens (or creates) the event service called `name` (the full name of its topic's
/// publish-subscribe service) with [`EVENT_QOS`].
pub fn open_event_service<S: Service>(
    node: &Node<S>,
    name: &ServiceName,
) -> Result<EventFactory<S>, RuntimeError> {
    event_with_qos(node.service_builder(name).event(), &EVENT_QOS)
        .open_or_create()
        .map_err(|e| RuntimeError::iox("open event service", name.as_str(), e))
}

/// Both services of every topic of [`topic::ALL`], created with their settings and held until
/// dropped.
pub struct TopicServices<S: Service> {
    held: Vec<(&'static str, Box<dyn Any>, EventFactory<S>)>,
}

impl<S: Service + 'static> TopicServices<S> {
    /// Creates (or opens) the publish-subscribe and event service of every topic of the
    /// instance.
    pub fn create_all(node: &Node<S>, instance: &Instance) -> Result<Self, RuntimeError> {
        let mut held = Self { held: Vec::new() };
        held.push(node, instance, topic::DVS_EVENTS.name, |n, i| {
            Ok(Box::new(open_event_topic(n, i, topic::DVS_EVENTS)?))
        })?;
        held.fixed(node, instance, topic::APS_FRAMES)?;
        held.fixed(node, instance, topic::DVS_CREDIT)?;
        held.fixed(node, instance, topic::GROUND_TRUTH)?;
        held.fixed(node, instance, topic::CNN_INPUT)?;
        held.fixed(node, instance, topic::CNN_OUTPUT)?;
        held.fixed(node, instance, topic::PREY_POSITION)?;
        held.fixed(node, instance, topic::CONTROLLER_STATE)?;
        held.fixed(node, instance, topic::SIM_WORLD)?;
        held.fixed(node, instance, topic::SIM_CHASE)?;
        held.fixed(node, instance, topic::NODE_STATS)?;
        Ok(held)
    }

    fn fixed<T: Payload>(
        &mut self,
        node: &Node<S>,
        instance: &Instance,
        topic: Topic<T>,
    ) -> Result<(), RuntimeError> {
        self.push(node, instance, topic.name, |n, i| {
            Ok(Box::new(open_topic(n, i, topic)?))
        })
    }

    fn push(
        &mut self,
        node: &Node<S>,
        instance: &Instance,
        name: &'static str,
        pubsub: impl FnOnce(&Node<S>, &Instance) -> Result<Box<dyn Any>, RuntimeError>,
    ) -> Result<(), RuntimeError> {
        let service = pubsub(node, instance)?;
        let events = open_event_service(node, &instance.service_name(name)?)?;
        self.held.push((name, service, events));
        Ok(())
    }

    /// The topics held, in the order of [`topic::ALL`].
    pub fn topics(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.held.iter().map(|(name, _, _)| *name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::ipc;
    use predator_messages::CnnOutput;

    fn instance(tag: &str) -> Instance {
        Instance::new(&format!("sv{tag}{}", std::process::id()), None).unwrap()
    }

    #[test]
    fn the_launcher_holds_both_services_of_every_topic_of_the_table() {
        let instance = instance("a");
        let node = instance.create_node::<ipc::Service>("launcher").unwrap();
        let services = TopicServices::create_all(&node, &instance).unwrap();
        let held: Vec<_> = services.topics().collect();
        let table: Vec<_> = topic::ALL.iter().map(|t| t.name).collect();
        assert_eq!(held, table);
    }

    /// What a foreign process does that knows nothing of the settings: it opens (or creates)
    /// cnn/output and its event service with iceoryx2's defaults, and holds them.
    fn open_with_defaults(
        node: &Node<ipc::Service>,
        instance: &Instance,
    ) -> (
        PubSub<ipc::Service, CnnOutput, ()>,
        EventFactory<ipc::Service>,
    ) {
        let name = instance.service_name(topic::CNN_OUTPUT.name).unwrap();
        let ps = node
            .service_builder(&name)
            .publish_subscribe::<CnnOutput>()
            .open_or_create()
            .unwrap();
        let ev = node
            .service_builder(&name)
            .event()
            .open_or_create()
            .unwrap();
        (ps, ev)
    }

    #[test]
    fn a_foreign_process_with_iceoryx2_defaults_cannot_break_a_stage_once_the_services_exist() {
        // Without the launcher's services, the first to open creates: with the defaults, the
        // stage that comes later cannot open either service with the topic's settings.
        let first = instance("b");
        let foreign = first.create_node::<ipc::Service>("foreign").unwrap();
        let held = open_with_defaults(&foreign, &first);
        let stage = first.create_node::<ipc::Service>("stage").unwrap();
        let name = first.service_name(topic::CNN_OUTPUT.name).unwrap();
        let err = open_topic(&stage, &first, topic::CNN_OUTPUT).err().unwrap();
        assert!(err.to_string().contains("DoesNotSupport"), "{err}");
        let err = open_event_service(&stage, &name).err().unwrap();
        assert!(err.to_string().contains("DoesNotSupport"), "{err}");
        drop(held);

        // With them, the foreign process opens what exists, and the stage opens it too.
        let second = instance("c");
        let launcher = second.create_node::<ipc::Service>("launcher").unwrap();
        let _services = TopicServices::create_all(&launcher, &second).unwrap();
        let foreign = second.create_node::<ipc::Service>("foreign").unwrap();
        let _held = open_with_defaults(&foreign, &second);
        let stage = second.create_node::<ipc::Service>("stage").unwrap();
        let name = second.service_name(topic::CNN_OUTPUT.name).unwrap();
        let ps = open_topic(&stage, &second, topic::CNN_OUTPUT).unwrap();
        let ev = open_event_service(&stage, &name).unwrap();
        assert!(ps.publisher_builder().create().is_ok());
        assert!(ev.listener_builder().create().is_ok());
    }
}
