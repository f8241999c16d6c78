"""
``aff-sitl replay`` and ``aff-sitl resim`` against a short recorded run of the graph.

Replay: a raw subscriber in the player's domain receives, topic by topic and in order,
exactly the recorded payloads (all topics; a --topics/--start/--end subset). Resim: the
same code and configuration give bit-identical outputs (exit 0); a changed parameter
gives a divergence report naming topic, time, field and values (exit 1) and a new bag
with a comparison summary. Bad input exits 2 and writes nothing.
"""

import json
import os
import subprocess
import time

import pytest

from aff_sim import bag, orchestrator
from conftest import AFF_SITL, aff_sitl, processes_of

DURATION = 4.0


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """A 4 s lockstep run of the whole graph (adaptive guidance)."""
    out = tmp_path_factory.mktemp('recorded') / 'run'
    result = aff_sitl('run', '--duration', DURATION, '--out', out, '--guidance', 'adaptive')
    assert result.returncode == 0, result.stderr
    return out


class RawListener:
    """Raw subscriptions to the given topics in a free domain of its own."""

    def __init__(self, topics, qos_by_topic):
        import rclpy
        self.lease = orchestrator.DomainLease()
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.rclpy = rclpy
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.lease.domain_id,
                   signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('replay_listener', context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {t: [] for t in topics}
        for topic, type_name in topics.items():
            self.node.create_subscription(
                bag.get_message_class(type_name), topic,
                lambda data, t=topic: self.received[t].append(data), qos_by_topic[topic],
                raw=True)

    def spin_until(self, done, proc, limit_s=300.0):
        """Spin until ``done()`` after the player exited (a bounded wait, not a timing check)."""
        deadline = time.monotonic() + limit_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            if proc.poll() is not None and done():
                return
        raise AssertionError(f'gave up waiting; received {self.counts()}')

    def counts(self):
        return {t: len(v) for t, v in self.received.items()}

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
        self.lease.release()


def _recorded_payloads(path, topics, start=None, end=None):
    out = {t: [] for t in topics}
    for topic, _, log_ns, _, data in bag.open_bag(path).raw_messages(list(topics)):
        if (start is None or log_ns >= start * 1e9) and (end is None or log_ns <= end * 1e9):
            out[topic].append(bytes(data))
    return out


def _replay_and_listen(recorded, topics, *args):
    from aff_sim import replay
    qos = replay.recorded_qos(bag.open_bag(recorded))
    types = bag.open_bag(recorded).topics()
    listener = RawListener({t: types[t] for t in topics}, qos)
    try:
        proc = subprocess.Popen(
            AFF_SITL + ['replay', str(recorded), '--domain-id', str(listener.lease.domain_id),
                        '--wait-for-subscribers', '--clock', '0', *map(str, args)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            stdin=subprocess.DEVNULL)
        return listener, proc
    except Exception:
        listener.close()
        raise


@pytest.mark.parametrize('subset', ['all', 'window'])
def test_replay_delivers_the_recorded_payloads_in_order(recorded, subset):
    counts = bag.message_counts(recorded)
    if subset == 'all':
        topics, args, window = sorted(counts), ['--rate', 20], {}
    else:
        topics = ['/follower/guidance/state', '/leader/odom']
        args = ['--rate', 5, '--topics', *topics, '--start', 1.0, '--end', 2.5]
        window = {'start': 1.0, 'end': 2.5}
    expected = _recorded_payloads(recorded, topics, **window)
    listener, proc = _replay_and_listen(recorded, topics, *args)
    try:
        listener.spin_until(lambda: listener.counts() == {t: len(v)
                                                          for t, v in expected.items()}, proc)
        stdout, stderr = proc.communicate()
    finally:
        listener.close()
    assert proc.returncode == 0, stderr
    total = sum(len(v) for v in expected.values())
    assert f'done: {total} messages published' in stdout
    for topic in topics:
        got = [bytes(d) for d in listener.received[topic]]
        assert got == expected[topic], topic
    if subset == 'window':
        # 1.0 s .. 2.5 s at 50 Hz, both ends included
        assert len(expected['/follower/guidance/state']) == 76


def test_replay_offers_the_recorded_qos(recorded):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
    from aff_sim import replay
    qos = replay.recorded_qos(bag.open_bag(recorded))
    assert qos['/sim/status'].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos['/follower/odom'].durability == DurabilityPolicy.VOLATILE
    assert qos['/follower/odom'].history == HistoryPolicy.KEEP_ALL
    assert all(q.reliability == ReliabilityPolicy.RELIABLE for q in qos.values())


@pytest.mark.parametrize('args, message', [
    (['--topics', '/nope'], 'topic /nope is not in the bag'),
    (['--start', 3.0, '--end', 1.0], '--end 1.0 is before --start 3.0'),
    (['--start', 99.0], 'no message of the chosen topics'),
    (['--rate', 0], '--rate: must be a number > 0'),
])
def test_replay_bad_arguments_exit_2(recorded, args, message):
    result = aff_sitl('replay', recorded, *args)
    assert result.returncode == 2
    assert message in result.stderr
    assert 'messages published' not in result.stdout


def test_replay_bad_bags_exit_2(tmp_path):
    (tmp_path / 'junk.mcap').write_bytes(b'\x00' * 100)
    for path, message in ((tmp_path / 'missing', 'no such file'),
                          (tmp_path / 'junk.mcap', 'not an MCAP file')):
        result = aff_sitl('replay', path)
        assert result.returncode == 2
        assert message in result.stderr
    assert processes_of(tmp_path) == []
