"""
The graph table places each node, and the parameter file the orchestrator writes reaches it.

Nodes are placed by name, namespace and remapping; rcl matches a file's keys against the
node's full name, and a key that does not match is silently ignored.
"""

import importlib

import pytest
import rclpy

from aff_bringup import graph, orchestrator, runconfig
from aff_common.ros.domain import DomainLease
from aff_common.ros.simnode import SimNode
from aff_common.topics import TOPIC_TYPES

# Not the graph's data: the run control, the logs, and rclpy's own.
CONTROL = {'/sim/ready', '/sim/status', '/sim/start', '/sim/done', '/rosout', '/parameter_events'}


def node_class(spec):
    """Return the SimNode subclass that ``python -m spec.module`` runs."""
    module = importlib.import_module(spec.module)
    return next(v for v in vars(module).values() if isinstance(v, type)
                and issubclass(v, SimNode) and v.__module__ == module.__name__)


def plain(value):
    """Return a parameter value as the YAML file holds it (arrays as lists)."""
    return list(value) if not isinstance(value, str) and hasattr(value, '__len__') else value


def test_the_table_resolves_to_the_recorded_names():
    produced = {t for n in graph.NODES + graph.OPTIONAL_NODES for t in n.outputs}
    assert sorted(produced) == sorted(t for t in TOPIC_TYPES if t != '/sim/status')
    for navigation in graph.NAVIGATIONS:  # each graph reads only what it produces
        nodes = graph.navigation_nodes(navigation)
        assert all(t in {t for n in nodes for t in n.outputs} for n in nodes for t in n.inputs)
        assert [n.name for n in nodes].count('navigation') == (navigation == 'truth')
        assert set(graph.recorded_topics('helicopter', navigation)) == {
            t for n in nodes for t in n.outputs} | {'/sim/status'}
    los = graph.producer_of('/follower/secondary/los')
    assert los.inputs == {'/leader/odom': 'same', '/follower/odom': 'same',
                          '/follower/secondary/nav/odom': 'latest'}
    assert los.ros_arguments() == ['-r', '__node:=los_sensor', '-r', '__ns:=/follower/secondary',
                                   '-r', 'leader/odom:=/leader/odom', '-r', 'odom:=/follower/odom']
    ekf = graph.EKF
    assert ekf.fqn == '/follower/primary/ekf' and ekf.outputs == ['/follower/primary/nav/odom']
    assert set(ekf.inputs) == set(graph.SENSORS.outputs) | {'/follower/odom'}
    assert [n.fqn for n in graph.follower_nodes('/follower_2')] == [
        '/follower_2/plant', '/follower_2/primary/navigation', '/follower_2/primary/autopilot',
        '/follower_2/secondary/los_sensor', '/follower_2/secondary/guidance',
        '/follower_2/downlink', '/follower_2/uplink']
    second = graph.follower_nodes('/follower_2')
    assert graph.producer_of('/follower_2/secondary/los', second).inputs \
        == {'/leader/odom': 'same', '/follower_2/odom': 'same',
            '/follower_2/secondary/nav/odom': 'latest'}
    assert graph.producer_of('/follower_2/actuators', second).fqn == \
        '/follower_2/primary/autopilot'


def test_nothing_on_the_secondary_reads_the_primary():
    # The two computers meet only through the datalink nodes.
    for node in graph.NODES:
        for topic in node.inputs:
            producer = graph.producer_of(topic)
            if node.computer and producer.computer:
                assert producer.computer == node.computer, (node.fqn, topic)
    downlink, uplink = graph.producer_of('/follower/secondary/nav/odom'), graph.producer_of(
        '/follower/primary/guidance/command')
    assert downlink.inputs == {'/follower/primary/nav/odom': 'same',
                               '/follower/primary/autopilot/rate_command': 'same'}
    assert downlink.outputs == ['/follower/secondary/nav/odom',
                                '/follower/secondary/autopilot/rate_command',
                                '/follower/downlink/status']
    assert uplink.inputs == {'/follower/secondary/guidance/command': 'latest'}


@pytest.mark.parametrize('spec', graph.NODES, ids=graph.NODE_NAMES)
def test_the_orchestrators_parameter_file_reaches_the_placed_node(tmp_path, spec):
    # Non-default values everywhere: seeds, mode, duration, and every handshake count.
    config = runconfig.resolve(seed=4, guidance='proportional', duration=7.0)
    values = config.params[spec.name]
    path = orchestrator.write_param_file(str(tmp_path), spec, values)
    lease = DomainLease()
    context = rclpy.context.Context()
    rclpy.init(args=['node', '--ros-args', *spec.ros_arguments(), '--params-file', path],
               context=context, domain_id=lease.domain_id)
    try:
        node = node_class(spec)(context=context)
        assert node.get_fully_qualified_name() == spec.fqn
        for key, value in values.items():
            assert plain(node.get_parameter(key).value) == plain(value), key
        assert {p.topic_name for p in node.publishers} - CONTROL == set(
            graph.output_types(spec, 'point_mass'))
        assert {s.topic_name for s in node.subscriptions} - CONTROL == set(spec.inputs)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        lease.release()


def test_a_config_file_may_key_nodes_by_name_or_full_name(tmp_path):
    short, full = tmp_path / 'short.yaml', tmp_path / 'full.yaml'
    short.write_text('guidance:\n  ros__parameters: {alpha: 0.4}\n'
                     'leader:\n  ros__parameters: {initial_east: 3.0}\n')
    full.write_text('/follower/secondary/guidance:\n  ros__parameters: {alpha: 0.4}\n'
                    'leader/leader:\n  ros__parameters: {initial_east: 3.0}\n')
    expected = {'guidance': {'alpha': 0.4}, 'leader': {'initial_east': 3.0}}
    assert runconfig.load_parameter_file(str(short)) == expected
    assert runconfig.load_parameter_file(str(full)) == expected
    # A run's own parameter file, as written for the node, reads back as its values.
    written = orchestrator.write_param_file(str(tmp_path), graph.producer_of(
        '/follower/secondary/los'), {'seed': 11, 'preset': 'noisy'})
    assert runconfig.load_parameter_file(written) == {'los_sensor': {'seed': 11,
                                                                     'preset': 'noisy'}}
    twice = tmp_path / 'twice.yaml'
    twice.write_text(short.read_text() + full.read_text())
    with pytest.raises(runconfig.ConfigError, match='guidance is given twice'):
        runconfig.load_parameter_file(str(twice))
