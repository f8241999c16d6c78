"""
The orchestrator's guarantees: determinism, isolation, clean shutdown, clear errors.

Short runs (a few simulated seconds) of the full graph, each in its own ROS domain.
"""

import os
import subprocess
import sys
import time

import pytest
from sensor_msgs.msg import JointState

from aff_recording.bag import open_bag
from aff_bringup.graph import recorded_topics

import conftest
from conftest import aff_sitl, bag_message_count, DEMO_MODES, processes_of, WaitForTopics

DATA_TOPICS = [t for t in recorded_topics('point_mass') if t != '/sim/status']

NOISY = """
los_sensor:
  ros__parameters:
    preset: noisy
navigation:
  ros__parameters:
    position_noise_std: 0.3
    velocity_noise_std: 0.05
"""


def payloads(bag_dir):
    """Return {topic: [raw CDR bytes, in stamp order]} of a bag's data topics."""
    result = {t: [] for t in DATA_TOPICS}
    for topic, _, _, _, data in open_bag(bag_dir).raw_messages(DATA_TOPICS):
        result[topic].append(bytes(data))
    return result


@pytest.mark.graph
def test_lockstep_is_deterministic_and_parallel_runs_do_not_cross_talk(tmp_path,
                                                                       launch_run):
    """Three runs at once: the same seed twice gives identical payloads, another seed not."""
    config = tmp_path / 'noisy.yaml'
    config.write_text(NOISY)
    args = ('--duration', 12, '--config', config)
    runs = [launch_run(*args, '--seed', 5, name='a'), launch_run(*args, '--seed', 5, name='b'),
            launch_run(*args, '--seed', 6, name='c')]
    for run in runs:
        run.wait_until_started()
    results = [run.finish() for run in runs]
    assert [r[0] for r in results] == [0, 0, 0], [r[2][-2000:] for r in results]
    assert len({run.domain_id for run in runs}) == 3
    a, b, c = (payloads(run.out_dir) for run in runs)
    assert len(a['/clock']) == 1201 and len(a['/follower/secondary/los']) == 601
    for topic in DATA_TOPICS:
        assert a[topic] == b[topic], f'{topic} differs between two runs with the same seed'
    assert a['/follower/secondary/los'] != c['/follower/secondary/los']
    assert a['/follower/actuators'] != c['/follower/actuators']


@pytest.mark.graph
def test_ctrl_c_finalises_the_bag_and_leaves_no_process(launch_run):
    """SIGINT mid-run: exit 130, a readable bag with what was recorded, no orphans."""
    run = launch_run('--duration', 200)
    run.wait_until_started()
    time.sleep(3.0)
    run.interrupt()
    code, _, err = run.finish(timeout=120)
    assert code == 130, err
    assert 'interrupted' in err and 'Traceback' not in err
    assert bag_message_count(run.out_dir) > 100
    assert processes_of(run.out_dir) == []


@pytest.mark.graph
def test_a_node_crash_stops_the_run_naming_the_node(launch_run):
    """A node killed mid-run: exit 1 naming it, the bag still finalised, no orphans."""
    run = launch_run('--duration', 200)
    run.wait_until_started()
    time.sleep(2.0)
    os.kill(run.node_pid('guidance'), 9)
    code, _, err = run.finish(timeout=120)
    assert code == 1, err
    assert "node 'guidance' exited with code -9" in err
    assert bag_message_count(run.out_dir) > 50
    assert processes_of(run.out_dir) == []


BAD_CONFIGS = [
    ('guidance:\n  ros__parameters:\n    alpah: 0.3\n', "unknown key 'alpah'"),
    ('guidance:\n  ros__parameters:\n    alpha: fast\n', 'guidance.alpha'),
    ('guidance:\n  ros__parameters:\n    gamma_w: -0.5\n', 'guidance.gamma_w: must be >= 0'),
    ('guidance:\n  ros__parameters:\n    tau: 0.0\n', 'guidance.tau: must be > 0'),
    ('los_sensor:\n  ros__parameters:\n    rate_hz: 30.0\n', 'los_sensor.rate_hz = 30 Hz'),
    ('autopilot:\n  ros__parameters:\n    rate_hz: 50.0\n',
     'autopilot.rate_hz = 50 Hz must be a whole multiple'),
    ('plant:\n  ros__parameters:\n    point_mass:\n      max_accel: -1.0\n',
     'max_accel: must be > 0'),
    ('pilot:\n  ros__parameters:\n    gain: 1.0\n', "'pilot' is not allowed"),
    ('leader:\n  ros__parameters:\n    scenario: /no/such/box.yaml\n', '/no/such/box.yaml'),
]


@pytest.mark.parametrize('content,message', BAD_CONFIGS)
def test_bad_configuration_is_one_clear_line_and_starts_nothing(tmp_path, content, message):
    """Exit 2, one line naming the key, no traceback, no output directory, no process."""
    config = tmp_path / 'bad.yaml'
    config.write_text(content)
    out = tmp_path / 'never'
    done = aff_sitl('run', '--config', config, '--out', out, timeout=120)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not out.exists()


@pytest.mark.parametrize('args,message', [
    (('--config', '/no/such/file.yaml'), 'no such file'),
    (('--duration', '-3'), 'plant.duration: must be > 0'),
    (('--duration', '1.005'), 'not a whole number of exchange steps'),
    (('--guidance', 'psychic'), "invalid choice: 'psychic'"),
])
def test_bad_flags_are_rejected(tmp_path, args, message):
    """Flags are checked like the file: exit 2 and a message, nothing started."""
    done = aff_sitl('run', '--out', tmp_path / 'never', *args, timeout=120)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr
    assert not (tmp_path / 'never').exists()


def _wait_until_flying(demo, mode):
    """Block until the ``mode`` graph of a demo has sent an actuator command."""
    started = next(ln for ln in demo.stdout_lines
                   if ln.startswith(f'[{mode}]') and 'clock started' in ln)
    with WaitForTopics(int(started.split('ROS_DOMAIN_ID ')[1].split(')')[0]),
                       [('/follower/actuators', JointState)]) as flying:
        assert flying.wait(60.0), f'the {mode} autopilot never published'


@pytest.mark.graph
def test_demo_runs_the_modes_at_once_and_ctrl_c_finalises_every_bag(launch_run):
    """The three modes fly in parallel, each in its own domain; Ctrl-C ends them all."""
    # Runs long enough that none ends before the Ctrl-C, however loaded the machine.
    demo = launch_run('--plant', 'point_mass', '--duration', 2000, name='demo', command='demo')
    demo.wait_until_started(graphs=3)
    for mode in DEMO_MODES:
        _wait_until_flying(demo, mode)
    demo.interrupt()
    code, out, err = demo.finish(timeout=300)
    assert code == 130, err
    assert 'demo interrupted' in err and 'Traceback' not in err
    domains = {ln.split('ROS_DOMAIN_ID ')[1].split(')')[0] for ln in out.splitlines()
               if 'clock started' in ln}
    assert len(domains) == 3, out
    for mode in DEMO_MODES:
        assert bag_message_count(os.path.join(demo.out_dir, mode)) > 0, mode
    assert processes_of(demo.out_dir) == []


@pytest.mark.graph
def test_a_failing_demo_run_stops_the_others_and_is_named(launch_run):
    """A run of one mode dies: exit 1 naming the mode, the other runs stopped, no orphans."""
    # Composed, as the demo flies by default: its container dies with every node in it (a
    # node's own process dying is test_a_node_crash_stops_the_run_naming_the_node's).
    demo = launch_run('--plant', 'point_mass', '--duration', 2000, name='demo', command='demo')
    demo.wait_until_started(graphs=3)
    _wait_until_flying(demo, 'proportional')
    os.kill(demo.node_pid('autopilot', run='proportional'), 9)
    code, _, err = demo.finish(timeout=300)
    assert code == 1, err
    assert 'the container of nodes plant, leader, navigation, autopilot' in err
    assert 'exited with code -9 before the end of the run' in err
    assert 'the proportional run failed (exit 1); the other runs were stopped' in err
    for mode in DEMO_MODES:
        assert bag_message_count(os.path.join(demo.out_dir, mode)) > 0, mode
    assert processes_of(demo.out_dir) == []


def test_bad_demo_configuration_is_said_once_and_starts_nothing(tmp_path):
    """The demo checks its three configurations before it starts any of them."""
    config = tmp_path / 'bad.yaml'
    config.write_text(BAD_CONFIGS[0][0])
    done = aff_sitl('demo', '--config', config, '--out', tmp_path / 'never', timeout=120)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and BAD_CONFIGS[0][1] in lines[0], lines
    done = aff_sitl('demo', '--jobs', '0', '--out', tmp_path / 'never', timeout=120)
    assert done.returncode == 2 and "'0' is not a whole number >= 1" in done.stderr
    assert not (tmp_path / 'never').exists()


DEMO_JOBS = {jobs: conftest.flight(f'jobs{jobs}', lambda tmp, jobs=jobs: [
    'demo', '--plant', 'point_mass', '--duration', 4, '--no-plot', '--jobs', jobs,
    '--out', tmp], timeout=600) for jobs in (1, 3)}


@pytest.fixture(scope='module')
def jobs1():
    """Fly the demo's modes one after another (4 s each); return the output directory."""
    return DEMO_JOBS[1]()[0]


@pytest.fixture(scope='module')
def jobs3():
    """Fly the demo's modes at once; return the output directory."""
    return DEMO_JOBS[3]()[0]


@pytest.mark.graph
def test_demo_gives_the_same_bags_in_parallel_and_one_after_another(jobs1, jobs3):
    """--jobs 3 and --jobs 1 record identical payloads for each mode (lockstep)."""
    for mode in DEMO_MODES:
        one, three = (payloads(out / mode) for out in (jobs1, jobs3))
        assert len(one['/clock']) == 401
        assert one == three, mode


class _FakeItem:
    nodeid = 'tests/test_x.py::test_y'

    def __init__(self, marked):
        self.marked = marked

    def get_closest_marker(self, name):
        return name if self.marked and name == 'graph' else None


@pytest.mark.parametrize('marked', [False, True])
def test_a_test_that_flies_a_graph_must_be_marked(monkeypatch, marked):
    monkeypatch.setitem(conftest._running, 'item', _FakeItem(marked))
    conftest.require_graph_marker('[setup] ready')  # nothing flew: never a failure
    if marked:
        conftest.require_graph_marker('(ROS_DOMAIN_ID 7); clock started')
    else:
        with pytest.raises(pytest.fail.Exception, match='mark it @pytest.mark.graph'):
            conftest.require_graph_marker('(ROS_DOMAIN_ID 7); clock started')


def test_a_failed_flight_fails_its_readers_with_the_commands_error():
    """A module fixture reading a flight that exited non-zero gets the error, not a bag."""
    failing = conftest.Flight('failing', lambda tmp: ['run', '--duration', '-1', '--out', tmp],
                              timeout=60)
    with pytest.raises(AssertionError, match=r'failing: exit 2\n.*plant.duration: must be > 0'):
        failing()


def test_a_child_in_a_session_of_its_own_keeps_its_parents_priority():
    """`nice aff-sitl ...`: every node, each a session (an autogroup) of its own, stays nice."""
    probe = ('import os, subprocess\n'
             'from aff_bringup.orchestrator import session_child\n'
             'os.nice(7)\n'
             'child = subprocess.run(["cat", "/proc/self/autogroup"], capture_output=True,\n'
             '                       text=True, start_new_session=True,\n'
             '                       preexec_fn=session_child(15))\n'
             'print(child.returncode, child.stdout.strip())\n')
    done = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    code, _, group = done.stdout.strip().partition(' ')
    if os.path.exists('/proc/self/autogroup'):  # Linux with autogroups (this machine, CI)
        assert code == '0' and group.endswith(' nice 7'), group
        with open('/proc/self/autogroup', encoding='ascii') as f:
            ours = f.read().split()  # empty in the kernel's default group (CI's pytest is there)
        assert group.split()[0] != (ours or [''])[0]  # a group of its own
    else:  # no autogroups: the process's own nice value is all there is, and it is inherited
        assert code == '1', done.stdout


def test_a_run_at_a_lower_priority_waits_longer_before_it_gives_up():
    """The start-up, stall and shutdown limits grow with the kernel's weight per nice step."""
    from aff_bringup.orchestrator import patience
    probe = ('import os\nfrom aff_bringup.orchestrator import patience\n'
             'os.nice(10)\nprint(patience())\n')
    done = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert float(done.stdout) / patience() == pytest.approx(1.25 ** 10)  # 9.3
