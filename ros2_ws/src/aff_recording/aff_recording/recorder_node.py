"""
The recorder node: every topic of the run, raw (CDR), into a rosbag2-compatible MCAP bag.

It replaces ``ros2 bag record`` (not installable here) and writes what that tool writes, so
``ros2 bag info/play`` and Foxglove read the result (see :mod:`aff_recording.bag`).

Time stamps
-----------
The bag's times are simulation time [ns]. ``log_time`` (= ``publish_time``) of a message is
its own ``header.stamp`` when its type starts with a ``std_msgs/Header`` (the sim time of
the data, independent of the order in which topics arrive; 0 is a valid stamp), otherwise
the latest ``/clock`` received (0 before the first one). A ``/clock`` message is
logged at the time it carries. Stamps are read straight from the CDR bytes (Header and
Clock begin with a ``builtin_interfaces/Time``); nothing else is deserialised except
``/sim/status``.

Protocol
--------
- Readiness: once every declared topic's subscription sees a publisher, the node publishes
  its name (std_msgs/String) on ``/sim/ready`` (RELIABLE, TRANSIENT_LOCAL, depth 50).
- End of run: after 'finished' on ``/sim/status`` (recorded too, TRANSIENT_LOCAL) and
  ``drain_quiet_s`` of wall time with no message (at most ``drain_max_s`` after 'finished'),
  the node closes the bag and exits 0. Or at once, once every node of ``done_nodes`` has
  said on ``/sim/done`` how many messages it sent on each topic (a lockstep node does
  after its last tick, :mod:`aff_common.ros.simnode`) and the bag holds that many.
- SIGINT/SIGTERM: the node's own handlers (rclpy's are off) request a stop; within one tick
  (0.1 s) it stops taking messages, closes the bag (finalised, readable) and exits 0. A
  signal never interrupts a bag write half-way.
- A configuration error (e.g. empty ``output_dir``) exits 2 with one line on stderr.
- A full disk (ENOSPC, EDQUOT): the node stops taking messages at once, keeps the bag up to
  its last complete chunk, with metadata.yaml (:class:`aff_recording.bag.BagWriter`), says so
  in one line on stderr (``recorder: disk full: ... writing <path>; ...``) and exits 3
  (:data:`aff_recording.bag.DISK_FULL_EXIT`).
"""

from collections import Counter
import contextlib
import json
import signal
import sys
import time

from aff_common.config import ConfigError
from aff_common.process import spare_final_collection
from aff_common.ros.qos import DATA_QOS, LATCHED_ALL_QOS, LATCHED_QOS
from aff_common.ros.simnode import spin
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from std_msgs.msg import String

from .live import LiveView, parse_config as parse_live_config
from .bag import (BagWriter, cdr_leading_stamp_ns, DISK_FULL_EXIT, DiskFull, first_field_type,
                  get_message_class, normalize_type, qos_profiles_yaml)

STATUS_TOPIC = '/sim/status'
READY_TOPIC = '/sim/ready'
DONE_TOPIC = '/sim/done'
FINISHED = 'finished'

DECLARED_QOS = DATA_QOS
"""The lockstep publishers' profile (aff_common.ros.qos): reliable, volatile, unbounded."""

_LATCHED_TOPICS = (STATUS_TOPIC, READY_TOPIC)
_DISCOVERY_PERIOD_S = 0.5
_TICK_PERIOD_S = 0.1


def parse_topic_spec(spec):
    """Return ``(topic, 'pkg/msg/Type')`` from ``'name:pkg/msg/Type'``; ConfigError if bad."""
    name, sep, type_name = spec.partition(':')
    try:
        if not sep or not name:
            raise ValueError(spec)
        return name, normalize_type(type_name)
    except ValueError:
        raise ConfigError(
            f'topics: bad entry {spec!r}; expected name:pkg/msg/Type, '
            f'e.g. /clock:rosgraph_msgs/msg/Clock') from None


def parse_metadata_json(text):
    """Return ``{name: {key: value}}`` from the ``metadata_json`` parameter; ConfigError if bad."""
    if not text.strip():
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f'metadata_json: not valid JSON ({exc})') from None
    if not isinstance(value, dict) or not all(
            isinstance(data, dict) and all(isinstance(k, str) and isinstance(v, str)
                                           for k, v in data.items())
            for data in value.values()):
        raise ConfigError('metadata_json: expected a JSON object of str->str objects, '
                          'e.g. {"config": {"seed": "1"}}')
    return value


def adapted_qos(offered):
    """
    Return a subscription QoS compatible with every offered profile (rosbag2's rule).

    Reliable only if every publisher is, transient-local only if every publisher is;
    history KEEP_ALL so that the recorder itself never drops.

    """
    reliable = bool(offered) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_ALL)


class Recorder(Node):
    """Subscribe raw to the declared (and discovered) topics and write them to one bag."""

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        output_dir = self._declare('output_dir', '', 'bag directory (required); it may exist '
                                   '(a run directory with params/, logs/) but must not hold '
                                   'a bag yet')
        specs = self._declare('topics', Parameter.Type.STRING_ARRAY, "topics to record from "
                              "the start, each 'name:pkg/msg/Type' (e.g. "
                              "'/clock:rosgraph_msgs/msg/Clock')") or []
        self._discover_all = self._declare('discover_all', True, 'also record every other '
                                           'topic that appears in the graph (polled every '
                                           f'{_DISCOVERY_PERIOD_S} s)')
        metadata_text = self._declare('metadata_json', '', 'JSON object {name: {key: value}} '
                                      'of str->str maps, written as MCAP metadata records')
        self._drain_quiet_s = self._declare('drain_quiet_s', 1.0, "after 'finished' on "
                                            f'{STATUS_TOPIC}, close once no message arrived '
                                            'for this long [s, wall time]')
        self._drain_max_s = self._declare('drain_max_s', 30.0, "close at the latest this "
                                          "long after 'finished' [s, wall time]")
        self._flush_period_s = self._declare('flush_period_s', 1.0, 'end the MCAP chunk and '
                                             'flush the file this often, bounding what a '
                                             'crash loses [s, wall time; 0: only when full]')
        live = parse_live_config(self._declare(
            'live', '', 'the live view (aff-sitl run --live; docs/live.md): JSON {host, port, '
            'vehicles}; empty: none'))
        self._done_nodes = set(self._declare(
            'done_nodes', Parameter.Type.STRING_ARRAY, "lockstep: close as soon as each of "
            f"these nodes (full names) said on {DONE_TOPIC} what it sent, after 'finished', "
            'and all of it is recorded') or [])
        self._end_tolerance_s = self._declare(
            'end_stamp_tolerance_s', 0.0, "lockstep: after 'finished <t>', also wait until "
            'every stamped declared topic has a message stamped at least t minus this '
            '(a reliable resend can come late) [s; 0: off]')
        if not isinstance(output_dir, str) or not output_dir:
            raise ConfigError('output_dir: required, got an empty string')
        for key in ('drain_quiet_s', 'drain_max_s', 'flush_period_s', 'end_tolerance_s'):
            if getattr(self, '_' + key) < 0.0:
                raise ConfigError(f'{key}: must be >= 0, got {getattr(self, "_" + key)}')
        declared = [parse_topic_spec(s) for s in specs if s]
        metadata = parse_metadata_json(metadata_text)

        # The live view's server, in this process: it only reads what the bag gets.
        self._live = LiveView(*live, topics=declared + [(STATUS_TOPIC, 'std_msgs/msg/String')]
                              ) if live else None
        self._writer = BagWriter(output_dir, metadata=metadata)
        self._subs = {}      # topic -> (type_name, Subscription)
        self._skipped = set()
        self._registered = set()   # topics added to the bag (on their first message)
        self._declared = []
        self._clock_ns = 0
        self._last_message = time.monotonic()
        self._last_flush = time.monotonic()
        self._unflushed = 0
        self._finished_at = None
        self._end_ns = None  # sim time [ns] that 'finished <t>' announced
        self._last_stamp = {}
        self._ready_sent = False
        self._done = set()  # the done_nodes heard on /sim/done
        self._sent = Counter()  # what they said they sent, by topic
        self._received = Counter()  # messages recorded, by topic
        self._stop_requested = False
        self.disk_full = None  # the DiskFull that stopped the recording
        self.done = Future()

        self._ready_pub = self.create_publisher(String, READY_TOPIC, LATCHED_QOS)
        for topic, type_name in declared:
            qos = LATCHED_QOS if topic in _LATCHED_TOPICS else DECLARED_QOS
            self._declared.append(self._subscribe(topic, type_name, qos))
        if STATUS_TOPIC not in self._subs:
            self._subscribe(STATUS_TOPIC, 'std_msgs/msg/String', LATCHED_QOS)
        if self._done_nodes:  # run control, not recorded; every node's sample is kept
            self.create_subscription(String, DONE_TOPIC, self._on_done, LATCHED_ALL_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(_TICK_PERIOD_S, self._on_tick, clock=steady)
        if self._discover_all:
            self.create_timer(_DISCOVERY_PERIOD_S, self._discover, clock=steady)
            self._discover()
        self._times = {'built_at': time.monotonic()}  # the run's phases (aff_bringup.timing)
        self.get_logger().info(
            f'recording {len(self._declared)} declared topics'
            f'{" and any discovered" if self._discover_all else ""} to {self._writer.bag_dir}')

    @property
    def bag_dir(self):
        """The bag directory being written."""
        return self._writer.bag_dir

    def _declare(self, name, default, description):
        descriptor = ParameterDescriptor(description=description, read_only=True)
        value = self.declare_parameter(name, default, descriptor).value
        return list(value) if isinstance(value, (list, tuple)) else value

    def _subscribe(self, topic, type_name, qos):
        """Subscribe raw to ``topic``; return its resolved name."""
        msg_class = get_message_class(type_name)
        first = first_field_type(type_name)
        if first == 'builtin_interfaces/msg/Time' and type_name == 'rosgraph_msgs/msg/Clock':
            stamp = 'clock'
        elif first == 'std_msgs/msg/Header':
            stamp = 'header'
        else:
            stamp = None
        events = SubscriptionEventCallbacks(
            incompatible_qos=lambda event, t=topic: self.get_logger().warning(
                f'{t}: a publisher offers an incompatible QoS '
                f'(policy {event.last_policy_kind}); its messages are not recorded'))
        name = self.resolve_topic_name(topic)
        sub = self.create_subscription(
            msg_class, name, lambda data, n=name, s=stamp: self._on_message(n, data, s), qos,
            raw=True, event_callbacks=events)
        self._subs[name] = (type_name, sub)
        if self._live is not None:
            self._live.add_topic(name, type_name)
        return name

    def _on_message(self, topic, data, stamp):
        if self._writer.closed or self.disk_full is not None:
            return
        t = cdr_leading_stamp_ns(data) if stamp is not None else None
        if t is None or t < 0:
            t = self._clock_ns
        elif stamp == 'clock':
            self._clock_ns = t
        if topic not in self._registered:
            self._add_topic(topic)
        try:
            self._writer.write(topic, data, t, t)
        except DiskFull as exc:
            self._stop_on_full_disk(exc)
            return
        if self._live is not None:
            try:
                self._live.on_message(topic, data, t)
            except Exception as exc:  # noqa: B902 -- the live view must never end the recording
                self.get_logger().error(f'live view stopped: {exc!r}')
                self._live.close()
                self._live = None
        self._unflushed += 1
        self._received[topic] += 1
        self._last_message = time.monotonic()
        if stamp is not None:
            self._last_stamp[topic] = t
        if topic == STATUS_TOPIC and self._finished_at is None:
            word, _, end = deserialize_message(data, String).data.partition(' ')
            if word == FINISHED:
                self._finished_at = self._last_message
                self._end_ns = round(float(end) * 1e9) if end else None
        if self._finished_at is not None:  # the last of what the nodes said they sent?
            self._end_if_all_done()

    def _on_done(self, msg):
        done = json.loads(msg.data)
        if done['node'] in self._done_nodes and done['node'] not in self._done:
            self._done.add(done['node'])
            self._sent.update({t: n for t, n in done['sent'].items() if t in self._subs})
        self._end_if_all_done()

    def _end_if_all_done(self):
        """Close now if the run finished, every node said what it sent, and all of it is here."""
        if (self._done_nodes and self._finished_at is not None
                and self._done >= self._done_nodes and not self.done.done()
                and all(self._received[t] >= n for t, n in self._sent.items())):
            self.done.set_result(True)

    def _add_topic(self, topic):
        offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        self._writer.add_topic(topic, self._subs[topic][0], qos_profiles_yaml(offered))
        self._registered.add(topic)

    def _discover(self):
        if self._writer.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or topic_or_service_is_hidden(topic):
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue  # only subscribers so far: wait until the offered QoS is known
            if len(types) != 1:
                self.get_logger().warning(f'{topic}: several types {types}; not recorded')
                self._skipped.add(topic)
                continue
            try:
                self._subscribe(topic, types[0], adapted_qos(offered))
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(f'{topic}: type {types[0]} not importable ({exc}); '
                                          'not recorded')
                self._skipped.add(topic)

    def _stop_on_full_disk(self, exc):
        """Stop recording now: nothing more fits (the bag is kept at close)."""
        if self.disk_full is None:
            self.disk_full = exc
            if not self.done.done():
                self.done.set_result(True)

    def request_stop(self):
        """Ask the node to close the bag and end at its next tick (safe in a signal handler)."""
        self._stop_requested = True

    def _on_tick(self):
        now = time.monotonic()
        if self._stop_requested and not self.done.done():
            self.done.set_result(True)
            return
        if not self._ready_sent and all(
                self._subs[t][1].get_publisher_count() > 0 for t in self._declared):
            self._ready_pub.publish(String(data=self.get_name()))
            self._ready_sent = True
            self._times['ready_at'] = time.monotonic()
            self.get_logger().info('every declared topic has a publisher: ready')
        if self.disk_full is not None:
            return
        if (self._flush_period_s > 0.0 and self._unflushed
                and now - self._last_flush >= self._flush_period_s):
            try:
                self._writer.flush()
            except DiskFull as exc:
                self._stop_on_full_disk(exc)
                return
            self._unflushed = 0
            self._last_flush = now
        if self._finished_at is not None and not self.done.done() and (
                (now - self._last_message >= self._drain_quiet_s and self._tail_complete())
                or now - self._finished_at >= self._drain_max_s):
            self.done.set_result(True)

    def _tail_complete(self):
        """Lockstep: every stamped declared topic reached the end (a late resend may come)."""
        if self._end_tolerance_s <= 0.0 or self._end_ns is None:
            return True
        due = self._end_ns - round(self._end_tolerance_s * 1e9)
        return all(self._last_stamp.get(t, -1) >= due for t in self._declared
                   if t in self._last_stamp or self._subs[t][0] != 'std_msgs/msg/String')

    def close(self):
        """
        Close the bag (idempotent) and log the final line: message count and bag path.

        After a full disk the line (on stderr) says so and what the bag keeps.

        """
        if self._live is not None:
            self._live.close()
            self._live = None
        if self._writer.closed:
            return
        self._times['drained_at'] = time.monotonic()
        for topic in self._subs:
            if topic not in self._writer.topics():
                # Subscribed but silent: listed with 0 messages, as ros2 bag record does.
                try:
                    self._add_topic(topic)
                except Exception:  # noqa: B902 -- graph queries fail after shutdown
                    self._writer.add_topic(topic, self._subs[topic][0])
        try:
            self._writer.close()
        except DiskFull as exc:
            self.disk_full = exc
        self._times['closed_at'] = time.monotonic()
        self.report_counters()  # before the final line, which says what the bag holds
        if self.disk_full is not None:
            with contextlib.suppress(OSError):  # the log may be on the full disk too
                print(f'recorder: {disk_full_line(self.disk_full, self._writer)}',
                      file=sys.stderr, flush=True)
            return
        info = self._writer.bag_info()
        line = (f'recorded {info["message_count"]} messages on '
                f'{len(info["topics_with_message_count"])} topics to {self._writer.bag_dir}')
        if self.context.ok():
            self.get_logger().info(line)
        else:  # shut down from outside: no /rosout any more, plain stderr
            print(f'[recorder] {line}', file=sys.stderr)


    def report_counters(self):
        """Print the node's times (monotonic [s]) as the nodes' counters line, on stderr."""
        record = {'node': self.get_name(), 'fqn': self.get_fully_qualified_name(),
                  'finished_at': self._finished_at, **self._times}
        with contextlib.suppress(OSError):  # the log may be on a full disk
            print('AFF_COUNTERS ' + json.dumps(record), file=sys.stderr, flush=True)


def disk_full_line(exc, writer):
    """Return the one line that says the disk is full and what the bag keeps."""
    kept = writer.kept
    if kept is None:
        return (f'{exc}; the bag is cut at its last complete chunk (no room left for '
                f'{writer.bag_dir}/metadata.yaml)')
    end_s = (kept['starting_time']['nanoseconds_since_epoch']
             + kept['duration']['nanoseconds']) / 1e9
    return (f'{exc}; the bag keeps its first {kept["message_count"]} messages (to t = '
            f'{end_s:.2f} s, its last complete chunk), with metadata.yaml')


def main(args=None):
    """Run the recorder until 'finished' + quiet, SIGINT/SIGTERM or shutdown; return 0."""
    # rclpy's own handlers shut the context down (or raise KeyboardInterrupt) at any point,
    # even inside a bag write; ours only ask the node to stop at its next tick.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    spare_final_collection()
    try:
        node = Recorder()
    except (ConfigError, FileExistsError) as exc:
        print(f'recorder: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except DiskFull as exc:
        print(f'recorder: {exc}; nothing recorded', file=sys.stderr)
        rclpy.try_shutdown()
        return DISK_FULL_EXIT
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: node.request_stop())
    try:
        spin(node, node.done)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if node.disk_full is None else DISK_FULL_EXIT


if __name__ == '__main__':
    sys.exit(main())
