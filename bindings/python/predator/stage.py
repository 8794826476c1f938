"""A predator stage in Python, on top of the iceoryx2 Python bindings.

`Stage()` opens the instance the launcher started this process in (its environment), then
`stage.input(topic)` / `stage.output(topic)` open a topic's services with the topic's settings,
and `stage.run(...)` sleeps until an input has samples or a period elapses, publishes the node's
counters every second (so `predator status` shows its rates), and returns on SIGINT or SIGTERM
(other signals that cut the wait short do not stop it). Leaving the `with` block releases every
port, so the next stage sees a publisher that stopped, not one that died.

The services are the launcher's: it creates every topic's services before it starts the first
node, so ports open them (never create them). Opening fails, saying why, when no launcher of the
instance runs with that file prefix.
"""

import ctypes
import json
import math
import os
import signal
import time
from typing import Callable, Dict, List, Optional, Sequence

import iceoryx2 as iox2

from . import _generated as g

HOUSEKEEPING_PERIOD_S = 1.0
"""How often the counters are published and dead nodes cleaned up, in seconds."""
LATENCY_WINDOW = 4096
"""Latencies kept per interval for the percentiles (the newest ones)."""


class StageError(Exception):
    """A stage cannot start: the environment, a service or a port says why."""


def now_host_ns() -> int:
    """Host CLOCK_MONOTONIC in ns, the clock of every stamp's `*_host_ns`."""
    return time.monotonic_ns()


class _Counters:
    """Samples in and out, drops, latency from origin: what `NodeStats` carries."""

    def __init__(self) -> None:
        self.samples_in = 0
        self.samples_out = 0
        self.dropped = 0
        self.stale = 0
        self.rejected = 0
        self.newest_origin = g.Stamp()
        # The latencies of the current interval, and the newest of each side.
        self._in_latency: List[float] = []
        self._out_latency: List[float] = []
        self._last = {"in": 0.0, "out": 0.0}
        self._timed_output = False
        self._rates = (0, 0, 0)

    def _record(self, side: str, origin_host_ns: int) -> None:
        window = self._out_latency if side == "out" else self._in_latency
        us = max(now_host_ns() - origin_host_ns, 0) / 1000.0
        self._last[side] = us
        window.append(us)
        if len(window) > LATENCY_WINDOW:
            del window[0]

    def received(self, stamp: g.Stamp, gap: int) -> None:
        self.samples_in += 1
        self.dropped += gap
        self.newest_origin = g.Stamp.from_buffer_copy(stamp)
        self._record("in", stamp.origin_host_ns)

    def published(self, origin_host_ns: int) -> None:
        self.samples_out += 1
        self._timed_output = True
        self._record("out", origin_host_ns)

    def fill(self, stats: g.NodeStats, now_ns: int) -> None:
        t0, in0, out0 = self._rates
        dt = (now_ns - t0) / 1e9
        if t0 and dt > 0:
            stats.in_rate_hz = (self.samples_in - in0) / dt
            stats.out_rate_hz = (self.samples_out - out0) / dt
        self._rates = (now_ns, self.samples_in, self.samples_out)
        stats.samples_in = self.samples_in
        stats.samples_out = self.samples_out
        stats.dropped = self.dropped
        stats.stale = self.stale
        stats.rejected = self.rejected
        # A node that publishes reports latency at its output; a sink at its input. The
        # percentiles (nearest rank) are over this interval's latencies only.
        side = "out" if self._timed_output else "in"
        window = self._out_latency if side == "out" else self._in_latency
        stats.last_latency_us = self._last[side]
        stats.latency_samples = len(window)
        if window:
            ordered = sorted(window)

            def rank(q: float) -> float:
                return ordered[max(math.ceil(q * len(ordered)), 1) - 1]

            stats.p50_latency_us = rank(0.5)
            stats.p90_latency_us = rank(0.9)
            stats.p99_latency_us = rank(0.99)
        self._in_latency = []
        self._out_latency = []
        stats.stamp.origin_t_us = self.newest_origin.origin_t_us
        stats.stamp.origin_host_ns = self.newest_origin.origin_host_ns


def _pubsub_builder(node, name: str, topic: g.Topic):
    payload = iox2.Slice[topic.payload] if topic.slice else topic.payload
    builder = node.service_builder(iox2.ServiceName.new(name)).publish_subscribe(payload)
    if topic.header is not None:
        builder = builder.user_header(topic.header)
    q = topic.qos
    return (
        builder.history_size(q.history)
        .subscriber_max_buffer_size(q.subscriber_max_buffer)
        .max_subscribers(q.max_subscribers)
        .max_publishers(q.max_publishers)
        .max_nodes(q.max_nodes)
        .enable_safe_overflow(q.safe_overflow)
    )


def _event_builder(node, name: str):
    q = g.EVENT_QOS
    return (
        node.service_builder(iox2.ServiceName.new(name))
        .event()
        .max_nodes(q.max_nodes)
        .max_listeners(q.max_listeners)
        .max_notifiers(q.max_notifiers)
        .event_id_max_value(q.event_id_max_value)
        .notifier_dropped_event(iox2.EventId.new(q.notifier_dropped_event))
        .notifier_dead_event(iox2.EventId.new(q.notifier_dead_event))
    )


class Output:
    """Publishes a topic's samples: stamps them, counts them and wakes the readers."""

    def __init__(self, stage: "Stage", topic: g.Topic, publisher, notifier) -> None:
        self.topic = topic
        self._stage = stage
        self._publisher = publisher
        self._notifier = notifier
        self._seq = 0

    def _stamp(self, stamp: g.Stamp, origin: Optional[g.Stamp]) -> None:
        now = now_host_ns()
        stamp.seq = self._seq
        stamp.origin_t_us = origin.origin_t_us if origin is not None else now // 1000
        stamp.origin_host_ns = origin.origin_host_ns if origin is not None else now
        stamp.published_host_ns = now

    def _sent(self, stamp: g.Stamp) -> int:
        self._notifier.notify_with_custom_event_id(iox2.EventId.new(g.EVENT_SAMPLE))
        self._seq += 1
        self._stage._counters.published(stamp.origin_host_ns)
        return stamp.seq

    def publish(self, fill: Callable, origin: Optional[g.Stamp] = None) -> int:
        """Loans a zeroed slot, lets `fill(message)` write it in place, sets its stamp (the
        next seq, `origin`'s sensor and host time, or now when it has none), sends it and
        wakes the readers. Returns the seq sent."""
        assert not self.topic.slice, "use publish_events for a slice topic"
        sample = self._publisher.loan_uninit()
        size = ctypes.sizeof(self.topic.payload)
        ctypes.memset(sample.payload_ptr, 0, size)
        message = self.topic.payload.from_address(sample.payload_ptr)
        fill(message)
        self._stamp(message.stamp, origin)
        stamp = g.Stamp.from_buffer_copy(message.stamp)
        sample.assume_init().send()
        return self._sent(stamp)

    def publish_events(
        self, header: g.EventBatchHeader, events: Sequence, origin: Optional[g.Stamp] = None
    ) -> int:
        """Sends `events` (DvsEvent values, time-ordered) with `header` (its stamp is set as
        `publish` sets a message's). Returns the seq sent."""
        assert self.topic.slice, "use publish for a fixed-size topic"
        sample = self._publisher.loan_slice_uninit(len(events))
        slot = self.topic.header.from_address(sample.user_header_ptr)
        ctypes.memmove(ctypes.addressof(slot), ctypes.addressof(header), ctypes.sizeof(slot))
        self._stamp(slot.stamp, origin)
        stamp = g.Stamp.from_buffer_copy(slot.stamp)
        array = (self.topic.payload * len(events)).from_address(sample.payload_ptr)
        for i, event in enumerate(events):
            array[i] = event
        sample.assume_init().send()
        return self._sent(stamp)

    def close(self) -> None:
        for port in (self._notifier, self._publisher):
            port.delete()


class Input:
    """Receives a topic's samples and counts them (seq gaps count as dropped)."""

    def __init__(
        self, stage: "Stage", topic: g.Topic, subscriber, listener, deadline_s: Optional[float]
    ) -> None:
        self.topic = topic
        self.deadline_s = deadline_s
        self._stage = stage
        self._subscriber = subscriber
        self.listener = listener
        self._last_seq: Optional[int] = None

    def _arrived(self, stamp: g.Stamp) -> None:
        last, self._last_seq = self._last_seq, stamp.seq
        gap = stamp.seq - last - 1 if last is not None and stamp.seq > last else 0
        self._stage._counters.received(stamp, gap)

    def consume_events(self) -> None:
        """Takes the pending wake-ups (a publisher's samples, stops and deaths)."""
        self.listener.try_wait()

    def drain(self, handler: Callable, limit: int = 64) -> int:
        """Hands each waiting sample, oldest first, to `handler` (the message, or the header and
        the events for a slice topic); at most `limit` of them. A message is valid only during
        the call: copy it (`type(m).from_buffer_copy(m)`) to keep it. Stops early after
        `Stage.stop()`. Returns how many."""
        n = 0
        while n < limit:
            sample = self._subscriber.receive()
            if sample is None:
                break
            try:
                if self.topic.slice:
                    header = self.topic.header.from_address(sample.user_header_ptr)
                    self._arrived(header.stamp)
                    count = sample.header.number_of_elements
                    events = (self.topic.payload * count).from_address(sample.payload_ptr)
                    handler(header, events)
                else:
                    message = self.topic.payload.from_address(sample.payload_ptr)
                    self._arrived(message.stamp)
                    handler(message)
            finally:
                sample.delete()
            n += 1
            if self._stage._stop:
                break
        return n

    def close(self) -> None:
        for port in (self.listener, self._subscriber):
            port.delete()


class Stage:
    """One node of a running instance, as the launcher started it.

    The instance and node name are `PREDATOR_INSTANCE` and `PREDATOR_NODE`, or, in a process
    the launcher did not start, `instance` and `node`; `params` is the node's `params` table
    (`PREDATOR_PARAMS`, `{}` when unset). The iceoryx2 file prefix is
    `PREDATOR_IOX2_PREFIX` (else the instance's own), the config `PREDATOR_IOX2_CONFIG` (else
    iceoryx2's defaults).
    """

    def __init__(self, instance: Optional[str] = None, node: Optional[str] = None) -> None:
        env = os.environ
        self.instance = env.get(g.ENV_INSTANCE) or instance
        self.name = env.get(g.ENV_NODE) or node
        if not self.instance or not self.name:
            raise StageError(
                f"{g.ENV_INSTANCE} and {g.ENV_NODE} are not set: is this started by "
                "`predator launch` (or given instance= and node=)?"
            )
        try:
            self.params = json.loads(env.get(g.ENV_PARAMS, "{}"))
        except json.JSONDecodeError as e:
            raise StageError(f"{g.ENV_PARAMS} is not JSON: {e}") from None
        config_path = env.get(g.ENV_IOX2_CONFIG)
        config = (
            iox2.config.from_file(iox2.FilePath.new(config_path))
            if config_path
            else iox2.config.default()
        )
        prefix = env.get(g.ENV_IOX2_PREFIX) or g.IOX2_PREFIX_TEMPLATE.format(
            instance=self.instance
        )
        config.global_cfg.prefix = iox2.FileName.new(prefix)
        self._node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"{self.instance}/{self.name}"))
            .config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self._counters = _Counters()
        self._services: List = []
        self._ports: List = []
        self._stats_seq = 0
        self._stop = False
        stats = self._open_pubsub(g.RUNTIME_STATS)
        self._stats = stats.publisher_builder().create()

    def service_name(self, topic: g.Topic) -> str:
        """The full service name of `topic` in this instance."""
        return g.SERVICE_NAME_TEMPLATE.format(instance=self.instance, topic=topic.name)

    def _open(self, builder, what: str, name: str):
        try:
            service = builder.open()
        except Exception as e:  # the bindings' open errors share no base class
            hint = (
                f"is the launcher of instance `{self.instance}` running, with the file prefix "
                "of this process?"
                if "DoesNotExist" in repr(e)
                else "it exists with other settings or types: is this kit generated from the "
                "messages/ of the running predator?"
            )
            raise StageError(f"cannot open the {what} service `{name}` ({e!r}): {hint}") from None
        self._services.append(service)
        return service

    def _open_pubsub(self, topic: g.Topic):
        name = self.service_name(topic)
        return self._open(_pubsub_builder(self._node, name, topic), "publish-subscribe", name)

    def _open_event(self, topic: g.Topic):
        name = self.service_name(topic)
        return self._open(_event_builder(self._node, name), "event", name)

    def output(self, topic: g.Topic) -> Output:
        """Opens `topic` for publishing."""
        builder = self._open_pubsub(topic).publisher_builder()
        if topic.slice:
            builder = builder.initial_max_slice_len(topic.qos.max_slice_len).allocation_strategy(
                iox2.AllocationStrategy.Static
            )
        port = Output(
            self, topic, builder.create(), self._open_event(topic).notifier_builder().create()
        )
        self._ports.append(port)
        return port

    def input(
        self, topic: g.Topic, buffer: Optional[int] = None, deadline_s: Optional[float] = None
    ) -> Input:
        """Opens `topic` for reading, with a buffer of `buffer` samples (the topic's largest
        when None; newest wins when it is full). An input silent for `deadline_s` seconds is
        counted stale and reported to `run`'s `on_stale` (None: never)."""
        subscriber = (
            self._open_pubsub(topic)
            .subscriber_builder()
            .buffer_size(buffer or topic.qos.subscriber_max_buffer)
            .create()
        )
        listener = self._open_event(topic).listener_builder().create()
        port = Input(self, topic, subscriber, listener, deadline_s)
        self._ports.append(port)
        return port

    def rejected(self) -> None:
        """Counts one input sample the stage skipped as malformed."""
        self._counters.rejected += 1

    def stop(self) -> None:
        """Makes `run` return after the current handler."""
        self._stop = True

    def publish_stats(self) -> None:
        """Publishes the node's counters now (`run` does it every second)."""
        stats = g.NodeStats()
        encoded = self.name.encode()[: g.NAME_LEN]
        ctypes.memmove(stats.node, encoded, len(encoded))
        stats.pid = os.getpid()
        now = now_host_ns()
        self._counters.fill(stats, now)
        stats.stamp.seq = self._stats_seq
        stats.stamp.published_host_ns = now
        self._stats_seq += 1
        self._stats.send_copy(stats)

    def run(
        self,
        inputs: Optional[Dict[Input, Callable]] = None,
        period_s: Optional[float] = None,
        on_tick: Optional[Callable[[], None]] = None,
        on_stale: Optional[Callable[[Input], None]] = None,
    ) -> str:
        """Sleeps until an input has samples (then drains it into its handler, see
        `Input.drain`), an input misses its deadline (then counts it stale and calls
        `on_stale(input)`) or `period_s` elapses (then calls `on_tick`); publishes the counters
        every second. Returns "signal" on SIGINT/SIGTERM, "stopped" after `stop()`."""
        inputs = inputs or {}
        self._stop = False
        waitset = (
            iox2.WaitSetBuilder.new()
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        guards = [(self._attach(waitset, i), i, h) for i, h in inputs.items()]
        housekeeping = waitset.attach_interval(iox2.Duration.from_secs_f64(HOUSEKEEPING_PERIOD_S))
        tick = waitset.attach_interval(iox2.Duration.from_secs_f64(period_s)) if period_s else None
        with _Signals() as signals:
            wake = waitset.attach_notification_fd(iox2.FileDescriptor.non_owning_new(signals.fd))
            while not self._stop and not signals.caught:
                ids, _ = waitset.wait_and_process_with_timeout(iox2.Duration.from_secs(1))
                for id in ids:
                    for guard, port, handler in guards:
                        if id.has_event_from(guard):
                            port.consume_events()
                            port.drain(handler)
                        elif id.has_missed_deadline(guard):
                            self._counters.stale += 1
                            if on_stale is not None:
                                on_stale(port)
                    if tick is not None and on_tick is not None and id.has_event_from(tick):
                        on_tick()
                    if id.has_event_from(housekeeping):
                        self.publish_stats()
                        self._node.try_cleanup_dead_nodes()
                    if id.has_event_from(wake):
                        signals.take()
            for guard in [wake, housekeeping, tick] + [g for g, _, _ in guards]:
                if guard is not None:
                    guard.delete()
        waitset.delete()
        self.publish_stats()
        return "signal" if signals.caught else "stopped"

    @staticmethod
    def _attach(waitset, port: Input):
        if port.deadline_s is None:
            return waitset.attach_notification(port.listener)
        return waitset.attach_deadline(port.listener, iox2.Duration.from_secs_f64(port.deadline_s))

    def close(self) -> None:
        """Releases every port, service and the node (readers see a clean stop)."""
        for port in reversed(self._ports):
            port.close()
        self._ports.clear()
        if self._stats is not None:
            self._stats.delete()
            self._stats = None
        # Services and the node have no delete(): dropping the last reference releases them.
        self._services.clear()
        self._node = None

    def __enter__(self) -> "Stage":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Signals:
    """SIGINT and SIGTERM stop the wait loop: their handlers note the signal and write to a
    pipe the wait set sleeps on (so a signal that comes just before the wait still wakes it).
    SIGUSR1 and SIGUSR2 are taken and ignored, as a Rust stage does. SIGTSTP suspends the
    process with SIGSTOP, as a Rust stage does: the kernel discards SIGTSTP's default action in
    a process group without a parent in the session (a stage started by a daemon, or under
    nohup), but nobody can discard SIGSTOP. Other signals keep their default action (SIGCONT
    resumes)."""

    STOP = (signal.SIGINT, signal.SIGTERM)
    IGNORED = (signal.SIGUSR1, signal.SIGUSR2)

    def __enter__(self) -> "_Signals":
        self.caught: Optional[int] = None
        self.fd, self._write = os.pipe()
        for fd in (self.fd, self._write):
            os.set_blocking(fd, False)
        self._old_fd = signal.set_wakeup_fd(self._write, warn_on_full_buffer=False)
        self._old = {s: signal.signal(s, self._caught) for s in self.STOP}
        self._old.update({s: signal.signal(s, lambda *_: None) for s in self.IGNORED})
        self._old[signal.SIGTSTP] = signal.signal(signal.SIGTSTP, self._suspend)
        return self

    @staticmethod
    def _suspend(_signum: int, _frame) -> None:
        os.kill(os.getpid(), signal.SIGSTOP)

    def _caught(self, signum: int, _frame) -> None:
        self.caught = signum

    def take(self) -> None:
        try:
            while os.read(self.fd, 64):
                pass
        except BlockingIOError:
            pass

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        signal.set_wakeup_fd(self._old_fd)
        os.close(self.fd)
        os.close(self._write)
