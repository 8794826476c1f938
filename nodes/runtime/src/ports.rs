//! Typed input and output ports that stamp, count and notify.

use std::cell::Cell;
use std::rc::Rc;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{AllocationStrategy, EventId};
use iceoryx2::sample::Sample;
use iceoryx2::service::Service;
use predator_messages::{
    DvsEvent, EventBatchHeader, Stamp, EVENT_NOTIFIER_DEAD, EVENT_NOTIFIER_DROPPED, EVENT_SAMPLE,
    MAX_EVENTS_PER_BATCH,
};

use crate::stats::{Counters, SeqTracker};
use crate::{clock, Payload, RuntimeError};

/// Identity of an input port within its process: what a [`crate::Wake`] names, so a handler
/// asks `wake.has_data(&input)` and never counts positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PortId(u32);

impl PortId {
    pub(crate) fn next() -> Self {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        Self(NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed))
    }
}

/// Something the stage loop can sleep on: an input's event listener and its deadline.
pub trait Wakeable<S: Service> {
    /// The input's identity.
    fn id(&self) -> PortId;
    /// The listener whose events wake the loop.
    fn listener(&self) -> &Listener<S>;
    /// How long the input may stay silent before it is reported stale.
    fn deadline(&self) -> Option<Duration>;
    /// The full service name, for messages.
    fn service(&self) -> &str;
}

/// Takes the pending events of `listener`; logs when the upstream stage stopped or died.
pub(crate) fn consume_events<S: Service>(listener: &Listener<S>, service: &str) {
    let result = listener.try_wait(|activation| match activation.id.as_value() {
        EVENT_NOTIFIER_DEAD => tracing::warn!(service, "the publisher of this input died"),
        EVENT_NOTIFIER_DROPPED => tracing::info!(service, "the publisher of this input stopped"),
        _ => {}
    });
    if let Err(e) = result {
        tracing::warn!(service, error = ?e, "cannot read input events");
    }
}

/// Counts one received sample and the gap in its publisher's sequence before it.
fn arrived(seq: &Cell<SeqTracker>, counters: &Counters, stamp: &Stamp) {
    let mut tracker = seq.get();
    let gap = tracker.observe(stamp.seq);
    seq.set(tracker);
    counters.received(stamp, gap);
}

/// Publishes fixed-size messages of type `T`.
pub struct Output<S: Service, T: Payload> {
    pub(crate) service: String,
    pub(crate) factory: iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>,
    pub(crate) publisher: Publisher<S, T, ()>,
    pub(crate) notifier: Notifier<S>,
    pub(crate) seq: Cell<u64>,
    pub(crate) counters: Rc<Counters>,
}

impl<S: Service, T: Payload> Output<S, T> {
    /// Loans a slot in shared memory, lets `fill` write the message in place, sets its stamp
    /// (the next `seq`, `origin`'s sensor and host time, now as publish time), sends it and wakes
    /// the readers. Returns the `seq` sent.
    ///
    /// `fill` gets the slot as it is: it must write every field readers use (the stamp is
    /// written after it).
    pub fn publish(&self, origin: &Stamp, fill: impl FnOnce(&mut T)) -> Result<u64, RuntimeError> {
        match self.try_publish(origin, |m| {
            fill(m);
            Ok::<(), std::convert::Infallible>(())
        })? {
            Ok(seq) => Ok(seq),
            Err(never) => match never {},
        }
    }

    /// Like [`Self::publish`], but `fill` may refuse: then nothing is sent (the slot goes back)
    /// and its error is returned in the inner `Err`.
    pub fn try_publish<E>(
        &self,
        origin: &Stamp,
        fill: impl FnOnce(&mut T) -> Result<(), E>,
    ) -> Result<Result<u64, E>, RuntimeError> {
        self.send(origin, fill, true)
    }

    /// Like [`Self::publish`], but the node's counters take no latency for it: a repeat of an
    /// older decision (a keep-alive), or an output whose latency the stage records itself
    /// ([`crate::Counters::output_latency`]: the controller's, at the Twist it wrote).
    pub fn publish_untimed(
        &self,
        origin: &Stamp,
        fill: impl FnOnce(&mut T),
    ) -> Result<u64, RuntimeError> {
        match self.send(
            origin,
            |m| {
                fill(m);
                Ok::<(), std::convert::Infallible>(())
            },
            false,
        )? {
            Ok(seq) => Ok(seq),
            Err(never) => match never {},
        }
    }

    fn send<E>(
        &self,
        origin: &Stamp,
        fill: impl FnOnce(&mut T) -> Result<(), E>,
        timed: bool,
    ) -> Result<Result<u64, E>, RuntimeError> {
        let mut slot = self
            .publisher
            .loan_uninit()
            .map_err(|e| RuntimeError::iox("loan a sample on", &self.service, e))?;
        // SAFETY: the slot is shared memory mapped from a file, so each of its bytes holds a value
        // (zero from the kernel or an earlier sample), and `T: Payload` guarantees that every bit
        // pattern is a valid `T`. No reference to it escapes `fill`.
        let message: &mut T = unsafe { &mut *slot.payload_mut().as_mut_ptr() };
        if let Err(e) = fill(message) {
            return Ok(Err(e));
        }
        let seq = self.seq.get();
        *message.stamp_mut() = Stamp {
            seq,
            origin_t_us: origin.origin_t_us,
            origin_host_ns: origin.origin_host_ns,
            published_host_ns: clock::now_host_ns(),
        };
        // SAFETY: every byte of the slot is initialised (see above) and the message is valid.
        let slot = unsafe { slot.assume_init() };
        slot.send()
            .map_err(|e| RuntimeError::iox("send on", &self.service, e))?;
        self.notifier
            .notify_with_custom_event_id(EventId::new(EVENT_SAMPLE))
            .map_err(|e| RuntimeError::iox("notify on", &self.service, e))?;
        self.seq.set(seq + 1);
        if timed {
            self.counters.published(origin.origin_host_ns);
        } else {
            self.counters.published_untimed();
        }
        Ok(Ok(seq))
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Readers connected now (stages and probes).
    pub fn readers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory as _;
        self.factory.dynamic_config().number_of_subscribers()
    }
}

/// Publishes DVS event batches.
pub struct EventOutput<S: Service> {
    pub(crate) service: String,
    pub(crate) factory: iceoryx2::service::port_factory::publish_subscribe::PortFactory<
        S,
        [DvsEvent],
        EventBatchHeader,
    >,
    pub(crate) publisher: Publisher<S, [DvsEvent], EventBatchHeader>,
    pub(crate) notifier: Notifier<S>,
    pub(crate) seq: Cell<u64>,
    pub(crate) counters: Rc<Counters>,
}

impl<S: Service> EventOutput<S> {
    /// The `seq` the next [`Self::publish`] sends.
    pub fn next_seq(&self) -> u64 {
        self.seq.get()
    }

    /// Readers connected now (stages and probes).
    pub fn readers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory as _;
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// The allocation every event publisher uses: room for the largest batch from the start, so a
    /// reader never has to follow a growing segment.
    pub(crate) const ALLOCATION: AllocationStrategy = AllocationStrategy::Static;
    /// Largest batch [`Self::publish`] takes.
    pub const MAX_EVENTS: usize = MAX_EVENTS_PER_BATCH;

    /// Sends `events` (time-ordered, at most [`Self::MAX_EVENTS`]) with `header` (its stamp is
    /// replaced by the next `seq` and `origin`). Returns the `seq` sent.
    pub fn publish(
        &self,
        header: EventBatchHeader,
        origin: &Stamp,
        events: &[DvsEvent],
    ) -> Result<u64, RuntimeError> {
        let mut slot = self
            .publisher
            .loan_slice_uninit(events.len())
            .map_err(|e| RuntimeError::iox("loan an event batch on", &self.service, e))?;
        let seq = self.seq.get();
        *slot.user_header_mut() = EventBatchHeader {
            stamp: Stamp {
                seq,
                origin_t_us: origin.origin_t_us,
                origin_host_ns: origin.origin_host_ns,
                published_host_ns: clock::now_host_ns(),
            },
            ..header
        };
        let slot = slot.write_from_slice(events);
        slot.send()
            .map_err(|e| RuntimeError::iox("send on", &self.service, e))?;
        self.notifier
            .notify_with_custom_event_id(EventId::new(EVENT_SAMPLE))
            .map_err(|e| RuntimeError::iox("notify on", &self.service, e))?;
        self.seq.set(seq + 1);
        self.counters.published(origin.origin_host_ns);
        Ok(seq)
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// Receives fixed-size messages of type `T`.
pub struct Input<S: Service, T: Payload> {
    pub(crate) id: PortId,
    pub(crate) service: String,
    pub(crate) subscriber: Subscriber<S, T, ()>,
    pub(crate) listener: Listener<S>,
    pub(crate) deadline: Option<Duration>,
    pub(crate) seq: Cell<SeqTracker>,
    pub(crate) counters: Rc<Counters>,
}

impl<S: Service, T: Payload> Input<S, T> {
    fn take(&self) -> Result<Option<Sample<S, T, ()>>, RuntimeError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| RuntimeError::iox("receive on", &self.service, e))?;
        if let Some(s) = &sample {
            arrived(&self.seq, &self.counters, s.payload().stamp());
        }
        Ok(sample)
    }

    /// Hands each waiting sample, oldest first, to `f`; at most `max` of them, so one busy input
    /// cannot starve the loop's timers. Stops at the first error of `f` and returns it (the
    /// samples after it stay waiting). Returns how many were handed over.
    pub fn drain(
        &self,
        max: usize,
        mut f: impl FnMut(&T) -> Result<(), RuntimeError>,
    ) -> Result<usize, RuntimeError> {
        let mut n = 0;
        while n < max {
            match self.take()? {
                Some(sample) => f(sample.payload())?,
                None => break,
            }
            n += 1;
        }
        Ok(n)
    }

    /// The newest waiting sample; older waiting ones are counted as dropped. For stages that
    /// must keep up (inference) rather than see everything.
    pub fn newest(&self) -> Result<Option<Sample<S, T, ()>>, RuntimeError> {
        let mut newest = None;
        while let Some(sample) = self.take()? {
            if newest.replace(sample).is_some() {
                self.counters.discarded(1);
            }
        }
        Ok(newest)
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

impl<S: Service, T: Payload> Wakeable<S> for Input<S, T> {
    fn id(&self) -> PortId {
        self.id
    }
    fn listener(&self) -> &Listener<S> {
        &self.listener
    }
    fn deadline(&self) -> Option<Duration> {
        self.deadline
    }
    fn service(&self) -> &str {
        &self.service
    }
}

/// Receives DVS event batches.
pub struct EventInput<S: Service> {
    pub(crate) id: PortId,
    pub(crate) service: String,
    pub(crate) subscriber: Subscriber<S, [DvsEvent], EventBatchHeader>,
    pub(crate) listener: Listener<S>,
    pub(crate) deadline: Option<Duration>,
    pub(crate) seq: Cell<SeqTracker>,
    pub(crate) counters: Rc<Counters>,
}

impl<S: Service> EventInput<S> {
    /// Hands each waiting batch, oldest first, to `f` (header, events); at most `max` of them.
    /// Stops at the first error of `f` and returns it. Returns how many were handed over.
    pub fn drain(
        &self,
        max: usize,
        mut f: impl FnMut(&EventBatchHeader, &[DvsEvent]) -> Result<(), RuntimeError>,
    ) -> Result<usize, RuntimeError> {
        let mut n = 0;
        while n < max {
            let Some(sample) = self
                .subscriber
                .receive()
                .map_err(|e| RuntimeError::iox("receive on", &self.service, e))?
            else {
                break;
            };
            let header = *sample.user_header();
            arrived(&self.seq, &self.counters, &header.stamp);
            f(&header, sample.payload())?;
            n += 1;
        }
        Ok(n)
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

impl<S: Service> Wakeable<S> for EventInput<S> {
    fn id(&self) -> PortId {
        self.id
    }
    fn listener(&self) -> &Listener<S> {
        &self.listener
    }
    fn deadline(&self) -> Option<Duration> {
        self.deadline
    }
    fn service(&self) -> &str {
        &self.service
    }
}
