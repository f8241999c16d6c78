"""
The recorder node as a real process: readiness, end-of-run protocol, signals, bag contents.

The test process plays the plant: it publishes on two lockstep topics (RELIABLE, VOLATILE,
KEEP_ALL) and 'finished' on /sim/status, in its own rclpy Context. DDS stays on loopback in a
domain of its own (ROS_DOMAIN_ID leased machine-wide as the orchestrator does,
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), set for this process and inherited by the
recorder. Waits are bounded by deadlines that only turn a hang into a failure; nothing is
asserted about timing.
"""

import contextlib
import json
import signal
import subprocess
import sys
import time

from builtin_interfaces.msg import Time
import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
import yaml

from aff_recording import bag
from aff_common.ros.domain import DomainLease

DEADLINE_S = 60.0
DT_NS = 10_000_000
DATA_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_ALL)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST, depth=10)
CHANNELS = ['collective', 'lateral_cyclic', 'longitudinal_cyclic', 'pedal', 'throttle']


@pytest.fixture
def ros_env(monkeypatch):
    """Give the test its own DDS domain on loopback (this process and its children)."""
    lease = DomainLease()   # the orchestrator's machine-wide lock: no other run shares it
    monkeypatch.setenv('ROS_DOMAIN_ID', str(lease.domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    yield lease.domain_id
    lease.release()


class FakePlant:
    """Publisher side of the test, in its own rclpy Context."""

    def __init__(self, domain):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('fake_plant', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clock_pub = self.node.create_publisher(Clock, '/clock', DATA_QOS)
        self.act_pub = self.node.create_publisher(JointState, '/follower/actuators', DATA_QOS)
        self.status_pub = self.node.create_publisher(String, '/sim/status', LATCHED_QOS)
        self.ready = []
        self.node.create_subscription(String, '/sim/ready', lambda m: self.ready.append(m.data),
                                      LATCHED_QOS)

    def spin_until(self, predicate, what, proc=None):
        deadline = time.monotonic() + DEADLINE_S
        while not predicate():
            if proc is not None and proc.poll() is not None and not predicate():
                raise AssertionError(f'recorder exited ({proc.returncode}) before {what}')
            if time.monotonic() > deadline:
                raise AssertionError(f'no {what} within {DEADLINE_S} s')
            self.executor.spin_once(timeout_sec=0.05)

    def wait_ready(self, proc):
        self.spin_until(lambda: 'recorder' in self.ready
                        and self.clock_pub.get_subscription_count() > 0
                        and self.act_pub.get_subscription_count() > 0, 'readiness', proc)

    def publish_tick(self, k):
        ns = k * DT_NS
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        self.clock_pub.publish(Clock(clock=stamp))
        joints = JointState(name=CHANNELS, position=[float(k + i) for i in range(5)])
        joints.header.stamp = stamp
        self.act_pub.publish(joints)   # velocity, effort empty: the wire bytes stay exact

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_recorder(tmp_path, bag_dir, extra=None):
    params = {'output_dir': str(bag_dir),
              'topics': ['/clock:rosgraph_msgs/msg/Clock',
                         '/follower/actuators:sensor_msgs/msg/JointState'],
              'metadata_json': '{"config": {"plant": "point_mass"}, "run": {"seed": "3"}}',
              'drain_quiet_s': 0.5, 'flush_period_s': 0.2, **(extra or {})}
    params_file = tmp_path / 'recorder.yaml'
    params_file.write_text(yaml.safe_dump({'recorder': {'ros__parameters': params}}))
    return subprocess.Popen(
        [sys.executable, '-m', 'aff_recording.recorder_node', '--ros-args', '--params-file',
         str(params_file)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(proc):
    """Reap the recorder; kill it only if it hangs (a failure anyway)."""
    try:
        return proc.communicate(timeout=DEADLINE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError('recorder did not exit') from None


@contextlib.contextmanager
def until_exit(plant, proc):
    """Run the block, then wait for the recorder to exit by itself (0); reap it either way."""
    try:
        yield
        plant.spin_until(lambda: proc.poll() is not None, 'recorder exit')
    finally:
        _, err = stop(proc)
        plant.close()
    assert proc.returncode == 0, err


def check_values(bag_dir, n_clock, n_act):
    """Check times and values of the first ticks through rosbags (strict CDR reader)."""
    got = {'/clock': [], '/follower/actuators': []}
    with Reader(bag_dir) as reader:
        store = get_typestore(Stores.EMPTY)
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        conns = [c for c in reader.connections if c.topic in got]
        for conn, timestamp, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == '/clock':
                got['/clock'].append((timestamp, msg.clock.sec * 10**9 + msg.clock.nanosec))
            else:
                got['/follower/actuators'].append(
                    (timestamp, list(msg.name), [float(v) for v in msg.position],
                     len(msg.velocity), len(msg.effort)))
    assert got['/clock'] == [(k * DT_NS, k * DT_NS) for k in range(n_clock)]
    assert got['/follower/actuators'] == [
        (k * DT_NS, CHANNELS, [float(k + i) for i in range(5)], 0, 0) for k in range(n_act)]


def record_ticks(ros_env, tmp_path, bag_dir, n, extra=None):
    """Record ``n`` ticks of the fake plant, then 'finished'; return (recorder, its stderr)."""
    plant = FakePlant(ros_env)
    proc = start_recorder(tmp_path, bag_dir, extra)
    try:
        plant.wait_ready(proc)
        for k in range(n):
            plant.publish_tick(k)
        # The end-of-run rule for the plant: every sample acknowledged, then 'finished' (a
        # lost sample is repaired only at the next DDS heartbeat, ~3 s, after the drain).
        for pub in (plant.clock_pub, plant.act_pub):
            assert pub.wait_for_all_acked(Duration(seconds=DEADLINE_S))
        plant.status_pub.publish(String(data='finished'))
        plant.spin_until(lambda: proc.poll() is not None, 'recorder exit')
    finally:
        _, err = stop(proc)
        plant.close()
    return proc, err


def test_records_exactly_what_was_published_and_exits_by_itself(ros_env, tmp_path):
    n = 200
    bag_dir = tmp_path / 'run'
    proc, err = record_ticks(ros_env, tmp_path, bag_dir, n)
    assert proc.returncode == 0, err
    assert f'to {bag_dir}' in err.strip().splitlines()[-1]   # final line: count and path
    counts = bag.message_counts(bag_dir)
    assert counts['/clock'] == n
    assert counts['/follower/actuators'] == n
    assert counts['/sim/status'] == 1
    assert counts['/sim/ready'] >= 1     # discovered: its own readiness message
    info = bag.read_bag_info(bag_dir)
    assert info['message_count'] == sum(counts.values())
    by_topic = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {t: by_topic[t]['message_count'] for t in counts} == counts
    [offered] = by_topic['/follower/actuators']['topic_metadata']['offered_qos_profiles']
    assert (offered['reliability'], offered['durability']) == ('reliable', 'volatile')
    [offered] = by_topic['/sim/status']['topic_metadata']['offered_qos_profiles']
    assert offered['durability'] == 'transient_local'
    status = [m.data for _, _, m in bag.read_messages(bag_dir, ['/sim/status'])]
    assert status == ['finished']
    assert bag.read_metadata(bag_dir)['config'] == {'plant': 'point_mass'}
    assert bag.read_metadata(bag_dir)['run'] == {'seed': '3'}
    check_values(bag_dir, n, n)


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_run_leaves_a_finalised_bag(ros_env, tmp_path, signum):
    bag_dir = tmp_path / 'run'
    plant = FakePlant(ros_env)
    proc = start_recorder(tmp_path, bag_dir)
    mcap = bag_dir / 'run_0.mcap'
    first = 50

    def flushed():   # the recorder flushes every 0.2 s: read the live file as far as it goes
        if not mcap.is_file():
            return False
        return bag.open_bag(mcap).message_counts().get('/follower/actuators', 0) >= first

    with until_exit(plant, proc):
        plant.wait_ready(proc)
        for k in range(first):
            plant.publish_tick(k)
        plant.spin_until(flushed, f'{first} messages on disk', proc)
        for k in range(first, first + 20):
            plant.publish_tick(k)
        proc.send_signal(signum)
    opened = bag.open_bag(bag_dir)
    assert opened.complete                          # summary written: finalised
    counts = opened.message_counts()
    n = counts['/follower/actuators']
    assert first <= n <= first + 20
    assert bag.read_bag_info(bag_dir)['message_count'] == sum(counts.values())
    assert first <= counts['/clock'] <= first + 20
    check_values(bag_dir, counts['/clock'], n)   # a prefix of what was sent, in order


def test_bad_configuration_exits_2_with_one_line(ros_env, tmp_path):
    proc = start_recorder(tmp_path, tmp_path / 'x', {'output_dir': ''})
    _, err = stop(proc)
    assert proc.returncode == 2
    assert 'output_dir' in err
    proc = start_recorder(tmp_path, tmp_path / 'y', {'topics': ['/clock']})
    _, err = stop(proc)
    assert proc.returncode == 2
    assert "topics: bad entry '/clock'" in err
    assert not (tmp_path / 'y').exists()


def test_discovered_topics_get_a_qos_compatible_with_every_offer():
    from aff_recording.recorder_node import adapted_qos
    best_effort = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE, depth=5)
    latched = adapted_qos([LATCHED_QOS, LATCHED_QOS])
    assert (latched.reliability, latched.durability) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
    mixed = adapted_qos([LATCHED_QOS, DATA_QOS, best_effort])
    assert (mixed.reliability, mixed.durability) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    assert mixed.history == HistoryPolicy.KEEP_ALL


def test_topic_and_metadata_parameters_are_validated():
    from aff_common.config import ConfigError
    from aff_recording.recorder_node import parse_metadata_json, parse_topic_spec
    assert parse_topic_spec('/clock:rosgraph_msgs/Clock') == ('/clock',
                                                              'rosgraph_msgs/msg/Clock')
    for bad in ['/clock', ':std_msgs/msg/String', '/x:String']:
        with pytest.raises(ConfigError, match='topics: bad entry'):
            parse_topic_spec(bad)
    assert parse_metadata_json('') == {}
    assert parse_metadata_json('{"run": {"seed": "1"}}') == {'run': {'seed': '1'}}
    for bad in ['{', '[1]', '{"run": {"seed": 1}}', '{"run": "x"}']:
        with pytest.raises(ConfigError, match='metadata_json'):
            parse_metadata_json(bad)


def test_a_failing_live_view_stops_alone_and_the_recording_goes_on(ros_env, tmp_path):
    """
    The live view never ends a recording: a vehicle's 'odometry' that is not one raises.

    Here /clock: the live view raises inside, stops, and the bag gets every message.
    """
    import socket

    from aff_recording import live
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    n = 50
    bag_dir = tmp_path / 'run'
    proc, err = record_ticks(ros_env, tmp_path, bag_dir, n, {'live': live.config_json(
        '127.0.0.1', port, [live.LiveVehicle('x', '/clock')])})
    assert proc.returncode == 0, err
    assert err.count('live view stopped: error(') == 1  # struct.error, once
    check_values(bag_dir, n, n)


def test_closes_once_every_node_said_done_without_waiting_for_quiet(ros_env, tmp_path):
    """Lockstep's end: after 'finished', the nodes' /sim/done closes the bag, all in it."""
    n = 50
    bag_dir = tmp_path / 'run'
    plant = FakePlant(ros_env)
    done_pub = plant.node.create_publisher(String, '/sim/done', LATCHED_QOS)
    # A quiet period longer than the test's deadline: only /sim/done can end the recording.
    proc = start_recorder(tmp_path, bag_dir, {'done_nodes': ['/fake_plant'],
                                              'drain_quiet_s': 10 * DEADLINE_S,
                                              'drain_max_s': 10 * DEADLINE_S})
    with until_exit(plant, proc):
        plant.wait_ready(proc)
        for k in range(n):
            plant.publish_tick(k)
        plant.status_pub.publish(String(data=f'finished {(n - 1) * DT_NS / 1e9:.3f}'))
        # What a node says after its last tick (the recorder waits for all of it).
        done_pub.publish(String(data=json.dumps({'node': '/fake_plant', 'sent': {
            '/clock': n, '/follower/actuators': n, '/not/recorded': 3}})))
    counts = bag.message_counts(bag_dir)
    assert (counts['/clock'], counts['/follower/actuators'], counts['/sim/status']) == (n, n, 1)
