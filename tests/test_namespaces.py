"""
Two followers side by side in one ROS domain, in the namespaces /follower and /follower_2.

Each follower is the whole chain (plant, its two computers and the datalink) with
its own configuration, both measuring the one leader. Two reference graphs, each in a
domain of its own, fly one follower alone. Lockstep makes every payload a function of
the configuration only, so a follower flown beside another must publish byte for byte
what it publishes alone, and no endpoint of one namespace may be matched to the other's.
"""

import math
import os
import time

import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from aff_bringup import graph, orchestrator, runconfig
from aff_common.ros.qos import DATA_QOS, LATCHED_QOS
from aff_common.topics import FOLLOWER_NS
from aff_recording import bag

pytestmark = pytest.mark.graph  # starts three graphs

DURATION = 2.0  # [s] of sim time
SECOND = '/follower_2'
# The second follower: another start point, a noisy LOS sensor, noisy navigation.
OTHER = """
plant:
  ros__parameters: {initial_north: -40.0, initial_east: 15.0}
los_sensor:
  ros__parameters: {preset: noisy}
navigation:
  ros__parameters: {position_noise_std: 0.3, velocity_noise_std: 0.05}
"""


def full_names(endpoints):
    """Return the sorted full names of the nodes of rclpy TopicEndpointInfos."""
    return sorted(graph.resolve_name(e.node_name, e.node_namespace) for e in endpoints)


class Graph:
    """Node processes in a ROS domain of their own, their outputs collected raw."""

    def __init__(self, out_dir, placed):
        """Start ``placed``: ``[(NodeSpec, params)]``; the handshake counts are this graph's."""
        self.nodes = [spec for spec, _ in placed]
        self.lease = orchestrator.lease_domain()
        log_dir = os.path.join(out_dir, 'logs')
        param_dir = os.path.join(out_dir, 'params')
        os.makedirs(param_dir, exist_ok=True)
        os.makedirs(log_dir, exist_ok=True)
        env = orchestrator.run_environment(self.lease.domain_id, log_dir)
        self.processes = {}
        self.received = {}
        self.finished = 0
        self.monitor = None
        try:
            self._start(env, placed, param_dir, log_dir)
        except BaseException:
            self.close()
            raise

    def _start(self, env, placed, param_dir, log_dir):
        with orchestrator.ros_environment(env):
            self.monitor = orchestrator.Monitor()
            node = self.monitor.node
            node.create_subscription(String, '/sim/status', self._on_status, LATCHED_QOS)
            # The collector reads every output, in the recorder's place in the counts.
            for spec in self.nodes:
                for topic, type_name in graph.output_types(spec, 'point_mass').items():
                    self.received[topic] = []
                    node.create_subscription(
                        bag.get_message_class(type_name), topic,
                        lambda data, t=topic: self.received[t].append(bytes(data)),
                        DATA_QOS, raw=True)
            for spec, params in placed:
                params = dict(params, expected_subscribers=graph.expected_subscribers(
                    spec, self.nodes))
                # A directory per namespace: each follower has its own plant.yaml, ...
                directory = os.path.join(param_dir, spec.namespace.strip('/'))
                os.makedirs(directory, exist_ok=True)
                path = orchestrator.write_param_file(directory, spec, params)
                self.processes[spec.fqn] = orchestrator.Process(
                    spec, path, os.path.join(log_dir, f'{spec.fqn[1:].replace("/", "_")}.log'),
                    env)

    def _on_status(self, msg):
        self.finished += msg.data.startswith('finished')

    def wait_until_ready(self):
        """Wait for every node's readiness (by full name), then start the plants."""
        orchestrator.wait_until_ready(self.monitor, self.processes, list(self.processes))
        self.monitor.start()

    def done(self, expected):
        """Spin a little; return whether every plant finished and each topic has its count."""
        orchestrator.check_alive(self.processes)
        self.monitor.spin(0.02)
        plants = sum(spec.name == 'plant' for spec in self.nodes)
        return self.finished == plants and all(
            len(self.received[t]) >= n for t, n in expected.items() if t in self.received)

    def counts(self):
        """Return ``{topic: messages received}``."""
        return {t: len(m) for t, m in self.received.items()}

    def endpoints(self, topic):
        """Return the full names of the nodes publishing and subscribing ``topic``."""
        node = self.monitor.node
        return (full_names(node.get_publishers_info_by_topic(topic)),
                full_names(node.get_subscriptions_info_by_topic(topic)))

    def close(self):
        """Stop the processes (SIGINT, SIGTERM, SIGKILL) and release the domain."""
        for proc in self.processes.values():
            proc.stop()
        if self.monitor:
            self.monitor.close()
        self.lease.release()


def placed_follower(namespace, config):
    """Return ``[(NodeSpec, params)]`` of the follower chain in ``namespace``."""
    return [(spec, config.params[spec.name]) for spec in graph.follower_nodes(namespace)]


def expected_counts(nodes, rates):
    """Return ``{topic: messages}`` of a lockstep run of DURATION: one per tick 0..end."""
    counts = {}
    for spec in nodes:
        for topic in graph.output_types(spec, 'point_mass'):
            if topic != '/clock':
                counts[topic] = round(DURATION * rates[spec.name]) + 1
    return counts


def test_two_followers_in_one_domain_do_not_cross_talk(tmp_path):
    config_file = tmp_path / 'other.yaml'
    config_file.write_text(OTHER)
    first = runconfig.resolve(duration=DURATION, seed=1)
    second = runconfig.resolve(config_file=str(config_file), duration=DURATION, seed=2)
    leader = [(graph.producer_of('/leader/odom'), first.params['leader'])]
    follower_1 = placed_follower(FOLLOWER_NS, first)
    follower_2 = placed_follower(SECOND, second)
    both_nodes = [spec for spec, _ in leader + follower_1 + follower_2]
    expected = expected_counts(both_nodes, first.rates)
    assert expected['/follower/secondary/los'] == expected[SECOND + '/secondary/los'] == 101

    graphs = {}
    try:  # the three graphs at once, each in its own domain
        graphs['alone_1'] = Graph(str(tmp_path / 'alone_1'), leader + follower_1)
        graphs['alone_2'] = Graph(str(tmp_path / 'alone_2'), leader + follower_2)
        graphs['both'] = Graph(str(tmp_path / 'both'), leader + follower_1 + follower_2)
        for g in graphs.values():
            g.wait_until_ready()

        deadline = time.monotonic() + 120.0
        pending = dict(graphs)
        while pending:
            assert time.monotonic() < deadline, {name: (g.finished, g.counts())
                                                 for name, g in pending.items()}
            for name, g in list(pending.items()):
                if g.done(expected):
                    del pending[name]
        for g in graphs.values():  # outputs already on their way
            g.monitor.spin(0.1)
        both = graphs['both']
        # Matching (the run is over: discovery has long settled): each namespace's topics
        # connect its own nodes (and the collector) only.
        collector = '/aff_sitl_orchestrator'
        for namespace in (FOLLOWER_NS, SECOND):
            own = [spec.fqn for spec in graph.follower_nodes(namespace)]
            for spec in graph.follower_nodes(namespace):
                for topic in graph.output_types(spec, 'point_mass'):
                    if topic == '/clock':  # global: both plants publish it
                        continue
                    pubs, subs = both.endpoints(topic)
                    assert pubs == [spec.fqn], topic
                    readers = [n.fqn for n in both_nodes if topic in n.inputs]
                    assert sorted(subs) == sorted(readers + [collector]), topic
                    assert set(readers) <= set(own), topic
        pubs, subs = both.endpoints('/leader/odom')
        assert pubs == ['/leader/leader']
        assert sorted(subs) == sorted([collector, '/follower/secondary/los_sensor',
                                       SECOND + '/secondary/los_sensor'])
    finally:
        for g in graphs.values():
            g.close()

    received = graphs['both'].received
    alone = {**graphs['alone_1'].received, **graphs['alone_2'].received}
    for topic, count in expected.items():
        assert len(received[topic]) == count, topic
        # Beside the other follower, each publishes exactly what it publishes alone.
        assert received[topic] == alone[topic], f'{topic} changed beside the other follower'
    assert received['/leader/odom'] == graphs['alone_1'].received['/leader/odom']
    # ...and the two are different flights, so the equalities above are not trivial.
    for spec in graph.follower_nodes():
        for topic in spec.outputs:
            # (an ideal link's counters are the same on both: nothing random in them)
            if topic in expected and not topic.endswith('link/status'):
                other = SECOND + topic[len(FOLLOWER_NS):]
                if topic.endswith('autopilot/rate_command'):
                    # The point mass has no rate loop: NaN on both, only the frames differ.
                    rate_class = bag.get_message_class('geometry_msgs/msg/Vector3Stamped')
                    for name in (topic, other):
                        vector = deserialize_message(received[name][-1], rate_class).vector
                        assert all(map(math.isnan, (vector.x, vector.y, vector.z))), name
                    continue
                assert received[topic] != received[other], topic
    start = [deserialize_message(received[ns + '/odom'][0], bag.get_message_class(
        'nav_msgs/msg/Odometry')).pose.pose.position for ns in (FOLLOWER_NS, SECOND)]
    # ENU on the wire: x = East, y = North.
    assert (start[0].y, start[0].x) == (-60.96, 0.0)
    assert (start[1].y, start[1].x) == (-40.0, 15.0)
