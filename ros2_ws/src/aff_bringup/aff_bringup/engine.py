"""
The in-process engine: a run's nodes, their own ticks, the graph's schedule, no middleware.

:func:`fly` takes a resolved run (:class:`aff_bringup.runconfig.RunConfig`, as ``aff-sitl run``
builds it) and runs every placed node's binding (its module's ``bind``:
:mod:`aff_common.ros.ticknode`), the same tick objects the ROS nodes run, fed the same CDR bytes
through the same readers and writers. So nothing of a node's behaviour is written here, and a
lockstep graph run and this engine compute the same bits (tests/test_engines.py).

The schedule is the lockstep one (:mod:`aff_common.ros.simnode`): every node ticks at
``t = k * period`` (integer ns), each input reads the stamp its rule, producer rate and latency
name (:func:`aff_common.lockstep.needed_stamp`), and every output is stamped with the tick plus
its port's offset (the plant's state one period on). Within one instant the nodes run in an
order where each same-instant input's producer runs first ('previous' inputs and outputs
stamped later need none): as in the graph, a tick depends only on its inputs and its own state,
so any such order gives the same bits. The plant's ``state_at_start()`` is published first, as
the outputs of the tick one period before 0 (its ports stamp them 0); the run ends after the
ticks at ``t = duration`` (the plant's last state is stamped there), as a graph run's bag does.

A message that several ports read with the same reader (the truth odometry: the sensors, the
EKF, the LOS sensor) is read once and the value handed to each: ticks never change their
inputs (tests/test_engines.py holds the engine's bytes equal to the graph's, where each
subscriber reads its own copy).

What the recorder would have recorded is returned as a :class:`MemoryBag`, which the summary,
chain statistics and figures read as they read a bag (``raw_messages``).
"""

import dataclasses
import importlib
import math

from aff_common.config import ConfigError
from aff_common.lockstep import needed_stamp, NS_PER_S, period_ns

from . import graph

_KEPT_SAMPLES = 4
"""Samples kept per topic: the newest, and enough older ones for 'previous' and latencies."""


_UNREAD = object()


class StalledError(RuntimeError):
    """A tick's input stamp was never published: the graph would have stalled there."""


class MemoryBag:
    """
    A run's messages in memory, read as :class:`aff_recording.bag.Bag` reads a bag.

    ``messages`` is ``[(topic, stamp_ns, cdr_bytes)]`` in publication order; ``types`` maps a
    topic to its ROS type name. A message's log time is its stamp (the engine has no wall
    clock), so log-time order is stamp order, ties in publication order.
    """

    complete = True

    def __init__(self, types, metadata):
        self.types = types
        self.metadata = metadata
        self.messages = []

    def mcap_metadata(self):
        """Return the metadata records a bag of the run holds (its configuration)."""
        return self.metadata

    def raw_messages(self, topics=None, log_time_order=True):
        """Yield ``(topic, type_name, log_time_ns, publish_time_ns, cdr_bytes)``."""
        wanted = None if topics is None else set([topics] if isinstance(topics, str)
                                                 else topics)
        messages = self.messages
        if log_time_order:
            messages = sorted(messages, key=lambda m: m[1])
        for topic, stamp, data in messages:
            if wanted is None or topic in wanted:
                yield topic, self.types.get(topic, ''), stamp, stamp, data

    def topics(self):
        """Return ``{topic: message count}``."""
        counts = {}
        for topic, _, _ in self.messages:
            counts[topic] = counts.get(topic, 0) + 1
        return counts


@dataclasses.dataclass
class Flight:
    """What :func:`fly` returns: the recorded messages and each node's counters."""

    bag: MemoryBag
    counters: dict


class _Stage:
    """One placed node: its tick, its period, its resolved ports."""

    def __init__(self, spec, binding, period, rates):
        self.key = spec.key
        self.tick = binding.tick
        self.period = period
        # (keyword, topic, rule, producer period, latency, reader)
        self.inputs = [(p.name, spec.resolve(p.topic), p.rule,
                        period_ns(p.rate_hz) if p.rate_hz else period, p.latency_ns, p.read)
                       for p in binding.inputs]
        # (name, topic, stamp offset, writer)
        self.outputs = [(p.name, spec.resolve(p.topic), p.offset_ns, p.write)
                        for p in binding.outputs]


def _vehicle_name(spec):
    return spec.namespace.strip('/').split('/')[0] or 'follower'


def _stages(config):
    stages = []
    for spec, values in config.placed:
        module = importlib.import_module(spec.module)
        rate = config.rates[spec.name]
        binding = module.bind(module.SCHEMA.declared_values(values), rate, _vehicle_name(spec))
        stages.append(_Stage(spec, binding, period_ns(rate), config.rates))
    return stages


def _order(stages):
    """Return the stages in an order where each same-instant input's producer runs first."""
    producer = {topic: (s, offset) for s in stages for _, topic, offset, _ in s.outputs}
    order, placed = [], set()
    while len(order) < len(stages):
        ready = [s for s in stages if s.key not in placed and all(
            rule == 'previous' or topic not in producer or producer[topic][1] > 0
            or producer[topic][0].key in placed
            for _, topic, rule, _, _, _ in s.inputs)]
        if not ready:
            raise ConfigError('the graph has a same-tick cycle: no order of its nodes works')
        order.append(ready[0])
        placed.add(ready[0].key)
    return order


def fly(config, progress=None, observe=None):
    """
    Fly a resolved lockstep run in process; return its :class:`Flight`.

    ``progress(t_s)``, if given, is called once per simulated second. ``observe`` maps node
    keys to ``callback(t_ns, outputs)``, called with each tick's outputs, what the node
    publishes and what it only reports (a tick's ``measurement``, the command an autopilot
    flew; read-only). Raises ConfigError
    (exit 2) for what only the graph can fly (realtime mode), :class:`StalledError` if an
    input's stamp never appears (what would stall the graph).
    """
    if config.time_mode != 'lockstep':
        raise ConfigError(f'--mode {config.time_mode}: the in-process engine flies lockstep '
                          f'only (a wall clock needs the graph)')
    stages = _order(_stages(config))
    observe = observe or {}
    bag = MemoryBag(graph.recorded_topics(config.fidelity, config.navigation,
                                          config.namespaces), config.recorded_metadata())
    record = bag.messages.append
    store = {topic: {} for s in stages for _, topic, _, _ in s.outputs}

    def publish(stage, t, outputs):
        for name, topic, offset, write in stage.outputs:
            if name in outputs:
                stamp = t + offset
                data = write(stamp, outputs[name])
                samples = store[topic]
                samples[stamp] = (data, {})  # the bytes, and what each reader made of them
                if len(samples) > _KEPT_SAMPLES:
                    del samples[next(iter(samples))]   # the oldest (insertion order)
                record((topic, stamp, data))

    for stage in stages:  # the plant's start state, stamped 0 (as its node publishes it)
        start = getattr(stage.tick, 'state_at_start', None)
        if start is not None:
            publish(stage, -stage.period, start())
    base = math.gcd(*(s.period for s in stages))
    end = round(config.duration * NS_PER_S)
    for t in range(0, end + 1, base):
        if progress is not None and t % NS_PER_S == 0:
            progress(t / NS_PER_S)
        for stage in stages:
            if t % stage.period:
                continue
            given = {}
            for name, topic, rule, producer_period, latency, read in stage.inputs:
                stamp = None if t < latency else needed_stamp(rule, t - latency,
                                                              producer_period)
                if stamp is None:
                    given[name] = None
                    continue
                sample = store.get(topic, {}).get(stamp)
                if sample is None:
                    raise StalledError(f'{stage.key} at t = {t / NS_PER_S:.3f} s: {topic} '
                                       f'stamped {stamp / NS_PER_S:.3f} s was never published')
                data, values = sample
                value = values.get(read, _UNREAD)
                if value is _UNREAD:
                    value = values[read] = read(data)
                given[name] = value
            outputs = stage.tick.tick(t, **given)
            publish(stage, t, outputs)
            if stage.key in observe:
                observe[stage.key](t, outputs)
    return Flight(bag, {s.key: s.tick.counters() for s in stages})
