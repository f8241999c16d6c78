"""
SimNode: the base of every node of the graph (lockstep and realtime with one node code).

Lockstep protocol (deterministic)
---------------------------------
Every node ticks at its own rate, at sim times ``t = k * period`` (integer nanoseconds).
Each input declares which stamp it needs at tick ``t`` (``'same'``: exactly ``t``;
``'latest'``: the newest tick of the producer at or before ``t``; ``'previous'``: the
newest producer tick strictly before ``t``, the one-sample delay of a real computer).
Received messages wait in an inbox keyed by stamp; the tick fires as soon as every
needed stamp is there, and publishes each output exactly once, stamped ``t``. A rejected
message (NaN/Inf, wrong layout) still counts as arrived, as ``None``, so the schedule
never stalls and the node decides how to hold. Nothing depends on arrival order or on
wall time, so two runs with the same configuration give identical payloads.

Realtime
--------
A timer on the ROS clock (``/clock`` from the plant, ``use_sim_time``) calls the same
tick with the latest input of each topic, as on a real flight computer.

Start-up handshake
------------------
Once every publisher has matched the number of subscribers the orchestrator expects
(parameter ``expected_subscribers``, by fully-qualified topic name) and every input sees
a publisher, the node publishes its fully-qualified name (``/follower/guidance``) on
``/sim/ready``. The orchestrator starts the clock when all nodes are ready, so no sample
is lost to discovery.

End of a lockstep run
---------------------
The plant publishes ``finished <T>`` on ``/sim/status``. A node whose ticks have passed
``T`` (its last tick at or before ``T`` is done) publishes on ``/sim/done`` its full name
and how many messages it sent on each output (JSON): the recorder, told which nodes to
expect, closes the bag once every node said so and it holds that many of each, instead
of waiting for a quiet second.

Names
-----
Nodes give their topics relative names (``odom``, ``nav/odom``), placed by the namespace
they are started in (``-r __ns:=/follower``); ``/clock`` and the ``/sim/*`` run control
stay global. ``on_tick`` gets its inputs keyed by the names the node gave; the rejection
counters and the handshake use the resolved names (``/follower/nav/odom``).
"""

from collections import Counter
import cProfile
import json
import os
import sys
import time
import traceback

from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from .conversions import stamp_ns_from_cdr, stamp_to_ns
from .qos import DATA_QOS, LATCHED_QOS
from ..choices import STAMP_RULES, TIME_MODES
from ..config import ConfigError
from ..lockstep import needed_stamp, NS_PER_S, period_ns  # noqa: F401 (nodes import them here)
from ..process import spare_final_collection
from ..tick import Held

_PARAMETER_TYPES = {
    bool: Parameter.Type.BOOL, int: Parameter.Type.INTEGER, float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING, tuple: Parameter.Type.DOUBLE_ARRAY,
}


class _Input:
    def __init__(self, topic, convert, stamp_rule, producer_period, stamp_of, latency_ns=0):
        if stamp_rule not in STAMP_RULES:  # anything else would silently act as 'previous'
            raise ValueError(f'{topic}: stamp rule {stamp_rule!r} is not one of '
                             f'{", ".join(STAMP_RULES)}')
        self.topic = topic  # as the node gave it; resolved_name once subscribed
        self.resolved_name = topic
        self.convert = convert
        self.stamp_rule = stamp_rule
        self.producer_period = producer_period
        self.stamp_of = stamp_of
        self.latency_ns = latency_ns
        self.inbox = {}
        self.latest = None
        self.has_latest = False
        self.subscription = None

    def needed_stamp(self, t_ns):
        """Return the producer stamp this input needs at tick t, or None if none exists."""
        if self.latency_ns:  # the sample stamped s is published at the producer's s + latency
            t_ns -= self.latency_ns
            if t_ns < 0:
                return None
        return needed_stamp(self.stamp_rule, t_ns, self.producer_period)


def _header_stamp(msg):
    return stamp_to_ns(msg.header.stamp)


BACK_PRESSURE_LIMIT_S = 60.0
"""How long a data publisher waits for a reader that does not take its messages [s]."""


class BackPressuredPublisher:
    """
    A data publisher whose ``publish`` waits while a reader lags, instead of failing.

    Data topics are reliable and KEEP_ALL (:data:`~aff_common.ros.qos.DATA_QOS`): when a
    reader (the recorder, on a machine busy with other runs) has not acknowledged what the
    writer holds, Fast DDS blocks the write for its ``max_blocking_time`` (100 ms) and then
    refuses it ("cannot publish data"), and nothing of the sample was sent. This tries again
    until the reader catches up, up to :data:`BACK_PRESSURE_LIMIT_S`, so a slow reader slows
    the run (lockstep waits anyway) rather than stopping it. Everything else is the
    publisher's.
    """

    def __init__(self, publisher):
        self._publisher = publisher
        self.sent = 0  # messages published (the end of a lockstep run, /sim/done)

    def publish(self, msg):
        """Publish ``msg`` (a message or its CDR bytes), waiting out a lagging reader."""
        deadline = None
        while True:
            try:
                self._publisher.publish(msg)
                self.sent += 1
                return
            except _rclpy.RCLError as exc:
                if 'cannot publish data' not in str(exc):
                    raise
                now = time.monotonic()
                deadline = deadline or now + BACK_PRESSURE_LIMIT_S
                if now > deadline:
                    raise RuntimeError(f'{self._publisher.topic_name}: a reader took none of '
                                       f'its messages for {BACK_PRESSURE_LIMIT_S:.0f} s') from None

    def __getattr__(self, name):
        return getattr(self._publisher, name)


class SimNode(Node):
    """
    Node base class: parameters, QoS, the lockstep inbox, realtime timers, readiness.

    Subclasses call :meth:`add_input` / :meth:`add_output` in ``__init__``, then
    :meth:`start_schedule`, and implement :meth:`on_tick`.
    """

    def __init__(self, name, default_rate_hz, **kwargs):
        super().__init__(name, **kwargs)
        self.time_mode = self.declare_parameter(
            'time_mode', 'lockstep', ParameterDescriptor(
                description='lockstep (deterministic, the schedule sets time) or realtime',
                read_only=True)).value
        if self.time_mode not in TIME_MODES:
            raise ConfigError(f'{name}.time_mode: {self.time_mode!r} is not allowed; '
                              f'choose one of: {", ".join(TIME_MODES)}')
        self.rate_hz = self.declare_parameter(
            'rate_hz', float(default_rate_hz), ParameterDescriptor(
                description='tick rate of this node [Hz]', read_only=True)).value
        self.period_ns = period_ns(self.rate_hz)
        expected = self.declare_parameter(
            'expected_subscribers', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                description="start-up handshake: 'topic=count' per output topic",
                read_only=True)).value or []
        self._expected = {}
        for item in expected:
            topic, _, count = item.partition('=')
            self._expected[topic] = int(count)
        self.rejected = Counter()
        self.ticks = 0
        self._inputs = []
        self._held = {}  # topic -> Held (see held())
        self._outputs = {}
        self._next_tick = 0
        self._last_realtime_tick = -1
        self._ready_pub = self.create_publisher(String, '/sim/ready', LATCHED_QOS)
        self._end_ns = None  # lockstep: the end of the run, from 'finished <T>' [ns]
        self._done_pub = None
        if self.time_mode == 'lockstep':
            self._done_pub = self.create_publisher(String, '/sim/done', LATCHED_QOS)
            self.create_subscription(String, '/sim/status', self._on_status, LATCHED_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._ready_timer = None
        self._built_at = self._ready_at = None  # time.monotonic() [s]

    # --- declaration helpers ----------------------------------------------------------

    def vehicle_frame(self, frame):
        """
        Return ``<vehicle>/<frame>``: the vehicle is the first part of the node's namespace.

        ``base_link`` of a node in ``/follower/primary`` is ``follower/base_link``, in
        ``/follower_2`` ``follower_2/base_link``; in ``/`` it is ``follower/<frame>``.
        """
        return f'{self.vehicle_name()}/{frame}'

    def vehicle_name(self):
        """Return the node's vehicle: the first part of its namespace (``follower`` in ``/``)."""
        return self.get_namespace().strip('/').split('/')[0] or 'follower'

    def declare_schema(self, schema):
        """
        Declare the parameters of ``schema`` (typed, no value); return those that were set.

        Defaults live only in the schema and its dataclasses, applied by the node's
        ``build`` function, which the orchestrator runs too: a parameter file in other
        units converts only what it gives.
        """
        values = {}
        for name, default, doc in schema.declarations():
            try:
                value = self.declare_parameter(
                    name, _PARAMETER_TYPES[type(default)],
                    ParameterDescriptor(description=f'{doc} (default {default!r})',
                                        read_only=True)).value
            except (InvalidParameterTypeException, TypeError) as exc:
                raise ConfigError(f'{self.get_name()}.{name}: wrong type, expected '
                                  f'{type(default).__name__} like {default!r} ({exc})') from None
            if value is not None:
                values[name] = tuple(value) if isinstance(default, tuple) else value
        return values

    def add_input(self, topic, msg_type, convert, stamp_rule='same', producer_rate_hz=None,
                  stamp_of=None, raw=False, latency_ns=0, gates_realtime=True):
        """
        Subscribe to an input of the tick.

        ``convert(msg)`` returns the core value, or None to reject the message (counted).
        With ``raw``, ``msg`` is the serialized message (CDR bytes, no Python message object
        is built) and ``convert`` and ``stamp_of`` read the bytes; ``stamp_of`` defaults to
        the header's stamp either way.

        ``latency_ns`` is for a producer that stamps a sample with its measurement time and
        publishes it that much later (a sensor's latency): the rule then picks among the
        stamps at or before ``t - latency_ns``, and before the first such stamp the input
        is None.

        In realtime mode the ticks start once every input has a first sample. An input with
        ``gates_realtime=False`` does not hold them back (it is None until its first
        sample): for a producer that itself starts only once this node's outputs flow
        (waiting for it would hold both back for ever).
        """
        producer = period_ns(producer_rate_hz) if producer_rate_hz else self.period_ns
        if stamp_of is None:
            stamp_of = stamp_ns_from_cdr if raw else _header_stamp
        item = _Input(topic, convert, stamp_rule, producer, stamp_of, latency_ns)
        item.gates_realtime = gates_realtime
        item.subscription = self.create_subscription(
            msg_type, topic, lambda msg, item=item: self._on_message(item, msg), DATA_QOS,
            raw=raw)
        item.resolved_name = item.subscription.topic_name
        self._inputs.append(item)

    def add_output(self, topic, msg_type):
        """Create a data publisher; the start-up handshake waits for its subscribers."""
        pub = BackPressuredPublisher(self.create_publisher(msg_type, topic, DATA_QOS))
        self._outputs[pub.topic_name] = pub  # the handshake counts are by resolved name
        return pub

    def start_schedule(self):
        """Start the readiness handshake and, in realtime mode, the tick timer."""
        self._cpu_at_start = time.process_time()
        self._built_at = time.monotonic()  # the run's phase timings (aff_bringup.timing)
        self._ready_timer = self.create_timer(0.05, self._check_ready, clock=self._steady)
        if self.time_mode == 'realtime':
            self.create_timer(self.period_ns / NS_PER_S, self._on_realtime_timer)

    # --- the tick -----------------------------------------------------------------------

    def on_tick(self, t_ns, inputs):
        """Compute and publish this node's outputs for tick ``t_ns`` (override)."""
        raise NotImplementedError

    def held(self, inputs, topic):
        """
        Return this tick's value of ``topic``, or the last valid one if there is none.

        None (rejected) and NO_SAMPLE (a datalink gap) keep the last valid value; its age
        is :meth:`held_age`. None before the first valid value.
        """
        held = self._held.get(topic)
        if held is None:
            held = self._held[topic] = Held()
        return held.update(inputs[topic])

    def held_age(self, topic):
        """Return the ticks since :meth:`held` last got a valid ``topic`` (0: this tick)."""
        held = self._held.get(topic)
        return 0 if held is None else held.age

    def _on_message(self, item, msg):
        value = item.convert(msg)
        if value is None:  # NO_SAMPLE (a datalink gap) is no rejection
            self.rejected[item.resolved_name] += 1
            self.get_logger().warn(
                f'rejected a message on {item.resolved_name} (non-finite or malformed); '
                f'{self.rejected[item.resolved_name]} so far', throttle_duration_sec=5.0)
        if self.time_mode == 'realtime':
            if value is not None:
                item.latest, item.has_latest = value, True
            return
        item.inbox[item.stamp_of(msg)] = value
        self._fire_ready_ticks()

    def _fire_ready_ticks(self):
        # Per message: a lookup per input and no temporary lists (this runs for every
        # message a node takes, most of them finding the tick not yet complete).
        while True:
            t = self._next_tick
            inputs = {}
            for item in self._inputs:
                s = item.needed_stamp(t)
                if s is None:
                    inputs[item.topic] = None
                elif s in item.inbox:
                    inputs[item.topic] = item.inbox[s]
                else:
                    return
            for item in self._inputs:
                s = item.needed_stamp(t)
                inbox = item.inbox
                if s is not None:  # keep the used sample: a later tick may need it again
                    # A topic's stamps arrive in order (one publisher, reliable), so the
                    # older ones are the first keys of the (insertion-ordered) inbox.
                    while True:
                        oldest = next(iter(inbox))
                        if oldest >= s:
                            break
                        del inbox[oldest]
            self._next_tick += self.period_ns
            self.ticks += 1
            stop = self.on_tick(t, inputs) is False
            if self._end_ns is not None:
                self._say_done_at_the_end()
            if stop:
                return

    def _on_realtime_timer(self):
        if not all(item.has_latest for item in self._inputs if item.gates_realtime):
            self.get_logger().info('waiting for inputs', throttle_duration_sec=5.0)
            return
        t = self.get_clock().now().nanoseconds
        t -= t % self.period_ns
        if t <= self._last_realtime_tick:
            return  # the timer fired twice within one period: one output per tick
        self._last_realtime_tick = t
        self.ticks += 1
        self.on_tick(t, {item.topic: item.latest for item in self._inputs})

    # --- the end of a lockstep run ---------------------------------------------------------

    def _on_status(self, msg):
        word, _, end = msg.data.partition(' ')
        if word == 'finished' and end and self._end_ns is None:
            self._end_ns = round(float(end) * NS_PER_S)
            self._say_done_at_the_end()

    def _say_done_at_the_end(self):
        """Once past the run's end, say on /sim/done how many messages each output sent."""
        if self._done_pub is None or self._next_tick <= self._end_ns:
            return
        sent = {topic: pub.sent for topic, pub in self._outputs.items()}
        self._done_pub.publish(String(data=json.dumps(
            {'node': self.get_fully_qualified_name(), 'sent': sent})))
        self._done_pub = None  # once

    # --- readiness ----------------------------------------------------------------------

    def _check_ready(self):
        for topic, pub in self._outputs.items():
            if pub.get_subscription_count() < self._expected.get(topic, 1):
                return
        if any(item.subscription.get_publisher_count() < 1 for item in self._inputs):
            return
        # The full name: two namespaces may each run a node of this name.
        self._ready_pub.publish(String(data=self.get_fully_qualified_name()))
        self._ready_at = time.monotonic()
        self._ready_timer.cancel()

    def report_counters(self, **extra):
        """Print this node's counters as one JSON line on stderr (read by the orchestrator)."""
        counters = {'node': self.get_name(), 'fqn': self.get_fully_qualified_name(),
                    'ticks': self.ticks,
                    'rejected': dict(self.rejected), 'cpu_s': time.process_time(),
                    'cpu_after_start_s': time.process_time() - self._cpu_at_start,
                    'built_at': self._built_at, 'ready_at': self._ready_at, **extra}
        print('AFF_COUNTERS ' + json.dumps(counters), file=sys.stderr, flush=True)


def spin(node, done=None):
    """
    Run ``node``'s callbacks until its context shuts down or the future ``done`` completes.

    rclpy's EventsExecutor takes about a third less CPU per message than the default
    SingleThreadedExecutor, with the same callbacks in the same order per subscription. Its
    ``spin()`` never returned on a signal here (no callback ran either), so it is driven
    by ``spin_once`` with a short timeout: Ctrl-C, SIGTERM and shutdown end the loop within
    0.1 s.
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not (done is not None and done.done()):
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()


class NodeFailure(Exception):
    """The node cannot go on (e.g. a diverged model): exit 1 with this one-line reason."""


def _profiler():
    """
    Return the cProfile profiler of ``AFF_PROFILE_DIR`` runs.

    Wall time by default; ``AFF_PROFILE_CPU=1`` times with the process's CPU time instead,
    which leaves out the waits (in ``spin_once``) and, on a loaded machine, the time the
    process was not running.
    """
    if os.environ.get('AFF_PROFILE_CPU') == '1':
        return cProfile.Profile(time.process_time)
    return cProfile.Profile()


def run_node(node_factory, args=None):
    """
    Run a node with the Jazzy main() pattern; ConfigError exits 2, NodeFailure 1, one line.

    Ctrl-C and SIGTERM end the spin; the node's counters are reported on the way out.
    """
    rclpy.init(args=args)
    spare_final_collection()
    node = None
    code = 0
    profile_dir = os.environ.get('AFF_PROFILE_DIR')  # developers: cProfile each node
    profiler = _profiler() if profile_dir else None
    try:
        node = node_factory()
        if profiler:
            profiler.enable()
        spin(node)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except NodeFailure as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if profiler:
            profiler.disable()
            profiler.dump_stats(os.path.join(profile_dir, f'{node.get_name()}.prof'))
        if node is not None:
            node.report_counters()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _failing_node(exc, nodes):
    """Return the node of ``nodes`` in whose code ``exc`` was raised, or None."""
    for frame, _ in traceback.walk_tb(exc.__traceback__):
        owner = frame.f_locals.get('self')
        if any(owner is node for node in nodes):
            return owner
    return None


def run_nodes(node_factories, args=None):
    """
    Run several nodes in one process on one executor, as a ROS 2 component container does.

    ``node_factories`` is a list of ``(name, factory)``; each factory builds its node with
    its own ``--ros-args`` (name, namespace, remappings, parameter file). Exit codes,
    signals and counters are those of :func:`run_node`, per node: ConfigError exits 2,
    NodeFailure 1, with one ``error:`` line and an ``AFF_FAILED <name>`` line naming the
    node; each node prints its own counters line on the way out. The nodes stay separate
    rclpy nodes talking over topics: only the process and the executor are shared.
    """
    rclpy.init(args=args)
    spare_final_collection()
    nodes = []
    code = 0
    profile_dir = os.environ.get('AFF_PROFILE_DIR')
    profiler = _profiler() if profile_dir else None
    executor = None
    building = None
    try:
        for name, factory in node_factories:
            building = name
            nodes.append(factory())
        building = None
        if profiler:
            profiler.enable()
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        context = rclpy.get_default_context()
        while context.ok():
            executor.spin_once(timeout_sec=0.1)
    except (ConfigError, NodeFailure) as exc:
        failed = _failing_node(exc, nodes)
        name = building or (failed.get_fully_qualified_name() if failed else 'unknown')
        print(f'error: {exc}', file=sys.stderr, flush=True)
        print(f'AFF_FAILED {name}', file=sys.stderr, flush=True)
        code = 2 if isinstance(exc, ConfigError) else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if profiler:
            profiler.disable()
            profiler.dump_stats(os.path.join(profile_dir, 'container.prof'))
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.report_counters()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
