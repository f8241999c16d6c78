"""
The composed mode (``--processes one``): the same nodes in one container process.

It must record what the per-node graph records, bit for bit, and fail as clearly: a node
that fails is named, the exit codes are those of its own process, the bag is finalised
(the recorder is a process apart) and no process is left.
"""

import json
import os
import subprocess
import sys
import textwrap
import time

import pytest

from aff_bringup import container, graph, orchestrator, timing

from conftest import bag_message_count, flight, processes_of

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tools'))
from compare_bags import compare, payloads  # noqa: E402 (the tool's own comparison)


def _summary(run_dir):
    with open(os.path.join(run_dir, 'summary.json'), encoding='utf-8') as f:
        return json.load(f)


def _layout_flight(plant, layout):
    """Declare 20 s of lockstep on ``plant`` in ``layout`` (a flight: flown once, ahead)."""
    return flight(f'{layout.replace("-", "_")}_{plant}', lambda tmp: [
        'run', '--plant', plant, '--duration', 20, '--no-plot', '--processes', layout,
        '--out', tmp / 'run'])


LAYOUT_FLIGHTS = {f.name: f for f in (_layout_flight(plant, layout)
                                      for plant in ('point_mass', 'helicopter')
                                      for layout in graph.PROCESS_LAYOUTS)}


@pytest.mark.graph
@pytest.mark.parametrize('plant, per_node, one', [
    ('point_mass', 'per_node_point_mass', 'one_point_mass'),
    ('helicopter', 'per_node_helicopter', 'one_helicopter')], ids=['point_mass', 'helicopter'])
def test_composed_and_per_node_graphs_record_identical_bags(plant, per_node, one):
    """20 s lockstep in either layout: every data topic's payloads are equal."""
    results = {}
    for layout, name in (('per-node', per_node), ('one', one)):
        tmp, done = LAYOUT_FLIGHTS[name]()
        results[layout] = (tmp / 'run', done)
    assert '9 nodes in 2 processes' in results['one'][1].stdout
    apart, composed = (payloads(str(results[layout][0]), {'/sim/status'})
                       for layout in ('per-node', 'one'))
    assert set(apart) == set(graph.recorded_topics(plant)) - {'/sim/status'}
    assert len(composed['/clock']) == 2001 and len(composed['/follower/secondary/los']) == 1001
    assert compare(apart, composed) == []
    # The ideal datalink hands on every message as it was sent, in its own tick.
    assert composed['/follower/secondary/nav/odom'] == composed[
        '/follower/primary/nav/odom'][::2]
    assert composed['/follower/primary/guidance/command'] == composed[
        '/follower/secondary/guidance/command']
    # Per node as in its own process: an exit code and a counters record each.
    summary = _summary(results['one'][0])
    assert summary['exit_codes'] == {name: 0 for name in graph.NODE_NAMES + ['recorder']}
    # Where the wall time went: every phase, in order, adding up to the total.
    for run_dir, _ in results.values():
        phases = _summary(run_dir)['wall_phases_s']
        assert list(phases) == [p for p, _, _ in timing.PHASES] + ['total']
        assert sum(phases.values()) - phases['total'] == pytest.approx(phases['total'],
                                                                       abs=0.01)
    with open(os.path.join(results['one'][0], 'logs', 'container.log'),
              encoding='utf-8') as f:
        records = [json.loads(line.split(' ', 1)[1]) for line in f
                   if line.startswith('AFF_COUNTERS ')]
    ticks = {r['node']: r['ticks'] for r in records}
    assert ticks == {'plant': 2001, 'leader': 1001, 'los_sensor': 1001, 'navigation': 2001,
                     'guidance': 1001, 'autopilot': 2001, 'downlink': 1001, 'uplink': 1001}


@pytest.mark.graph
def test_a_killed_container_stops_the_run_with_a_finalised_bag(launch_run):
    """SIGKILL of the container: exit 1, one line naming its nodes, the bag kept, no orphan."""
    run = launch_run('--duration', 200, '--processes', 'one')
    run.wait_until_started()
    time.sleep(2.0)
    pid = run.node_pid('guidance')  # the container holds every node's parameter file
    assert pid == run.node_pid('plant')
    os.kill(pid, 9)
    code, _, err = run.finish(timeout=120)
    assert code == 1, err
    assert ('run failed: the container of nodes plant, leader, navigation, autopilot, '
            'los_sensor, guidance, downlink, uplink exited with code -9 before the end of the '
            'run') in err
    assert 'Traceback' not in err
    assert bag_message_count(run.out_dir) > 50
    assert processes_of(run.out_dir) == []


@pytest.mark.graph
def test_ctrl_c_stops_the_container_and_finalises_the_bag(launch_run):
    """SIGINT mid-run in composed mode: exit 130, every node's counters, no orphans."""
    run = launch_run('--duration', 200, '--processes', 'one')
    run.wait_until_started()
    time.sleep(3.0)
    run.interrupt()
    code, _, err = run.finish(timeout=120)
    assert code == 130, err
    assert 'interrupted' in err and 'Traceback' not in err
    assert bag_message_count(run.out_dir) > 100
    with open(os.path.join(run.out_dir, 'logs', 'container.log'), encoding='utf-8') as f:
        nodes = [json.loads(line.split(' ', 1)[1])['node'] for line in f
                 if line.startswith('AFF_COUNTERS ')]
    assert sorted(nodes) == sorted(graph.NODE_NAMES)
    assert processes_of(run.out_dir) == []


def test_the_container_command_line_is_one_group_per_node():
    """The orchestrator's command line parses back into each node's own --ros-args."""
    argv = ['aff_sim.plant_node', '--ros-args', '-r', '__node:=plant', '-r',
            '__ns:=/follower', '--params-file', 'p.yaml', '--',
            'aff_sim.leader_node', '--ros-args', '-r', '__ns:=/leader', '--']
    assert container.parse_command(argv) == [
        ('aff_sim.plant_node', ['-r', '__node:=plant', '-r', '__ns:=/follower',
                                '--params-file', 'p.yaml']),
        ('aff_sim.leader_node', ['-r', '__ns:=/leader'])]
    assert container.full_name(['-r', '__node:=plant', '-r', '__ns:=/follower']) == \
        '/follower/plant'
    for bad in ([], ['aff_sim.plant_node'], ['--ros-args', '-r', 'a:=b']):
        with pytest.raises(ValueError):
            container.parse_command(bad)
    assert container.node_class('aff_sim.plant_node').__name__ == 'PlantNode'
    assert container.node_class('aff_guidance.guidance_node').__name__ == 'GuidanceNode'


def _container(tmp_path, nodes):
    """Run the container on ``[(spec, params), ...]`` until it exits; return it."""
    argv = [sys.executable, '-m', 'aff_bringup.container']
    for spec, params in nodes:
        path = orchestrator.write_param_file(str(tmp_path), spec, params)
        argv += [spec.module, '--ros-args', *spec.ros_arguments(), '--params-file', path, '--']
    env = dict(os.environ, ROS_DOMAIN_ID='0', ROS_AUTOMATIC_DISCOVERY_RANGE='OFF')
    return subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env,
                          stdin=subprocess.DEVNULL)


def test_a_bad_parameter_in_the_container_exits_2_naming_the_node(tmp_path):
    """Each node gets only its own parameter file; a wrong type is its ConfigError, exit 2."""
    nodes = {spec.name: spec for spec in graph.NODES}
    done = _container(tmp_path, [(nodes['navigation'], {'seed': 3}),
                                 (nodes['guidance'], {'alpha': 'fast'})])
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert any(ln.startswith('error: guidance.alpha: wrong type') for ln in lines), lines
    assert 'AFF_FAILED /follower/secondary/guidance' in lines
    assert 'Traceback' not in done.stderr
    # The node built before it was stopped cleanly and reported, as in its own process.
    records = [json.loads(ln.split(' ', 1)[1]) for ln in lines
               if ln.startswith('AFF_COUNTERS ')]
    assert [r['node'] for r in records] == ['navigation']


FAILING = textwrap.dedent("""
    import sys
    from aff_common.ros.simnode import NodeFailure, run_nodes, SimNode

    class Quiet(SimNode):
        def __init__(self, **kwargs):
            super().__init__('quiet', 10.0, **kwargs)
            self.start_schedule()

    class Failing(SimNode):
        def __init__(self, **kwargs):
            super().__init__('failing', 10.0, **kwargs)
            self.start_schedule()
            self.create_timer(0.2, self.give_up)

        def give_up(self):
            raise NodeFailure('failing: gave up at its first timer')

    sys.exit(run_nodes([
        ('/a/quiet', lambda: Quiet(cli_args=['--ros-args', '-r', '__ns:=/a'])),
        ('/b/failing', lambda: Failing(cli_args=['--ros-args', '-r', '__ns:=/b']))],
        args=['test']))
""")


def test_a_node_failure_while_spinning_exits_1_naming_the_node(tmp_path):
    """NodeFailure in one node's callback: exit 1, that node named, all nodes reported."""
    env = dict(os.environ, ROS_DOMAIN_ID='0', ROS_AUTOMATIC_DISCOVERY_RANGE='OFF')
    done = subprocess.run([sys.executable, '-c', FAILING], capture_output=True, text=True,
                          timeout=120, env=env, stdin=subprocess.DEVNULL)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.splitlines()
    assert 'error: failing: gave up at its first timer' in lines
    assert 'AFF_FAILED /b/failing' in lines
    assert sorted(json.loads(ln.split(' ', 1)[1])['node'] for ln in lines
                  if ln.startswith('AFF_COUNTERS ')) == ['failing', 'quiet']


def test_the_orchestrator_names_the_failed_node_of_a_container(tmp_path):
    """RunFailed's message: the node of the AFF_FAILED line, else the container's nodes."""
    log = tmp_path / 'container.log'
    proc = orchestrator.Container.__new__(orchestrator.Container)
    proc.name, proc.nodes, proc.log_path = 'container', ['plant', 'guidance'], str(log)
    log.write_text('error: guidance.alpha: wrong type\nAFF_FAILED /follower/secondary/guidance\n')
    assert proc.exit_message(2) == ("node 'guidance' (/follower/secondary/guidance) failed in the "
                                    'container, which exited with code 2')
    log.write_text('AFF_COUNTERS {"node": "plant", "ticks": 5}\n')
    assert proc.exit_message(-9) == ('the container of nodes plant, guidance exited with '
                                     'code -9')
    assert proc.node_counters() == {'plant': {'node': 'plant', 'ticks': 5}, 'guidance': None}
