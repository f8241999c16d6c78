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
import signal
import subprocess
import tempfile
import time

from mcap.reader import make_reader
import pytest

from aff_common.ros.domain import DomainLease
from aff_recording import bag
from conftest import AFF_SITL, aff_sitl, flight, processes_of

DURATION = 4.0
STATE = '/follower/secondary/guidance/state'


RECORDED = flight('recorded', lambda tmp: [
    'run', '--duration', DURATION, '--out', tmp / 'run', '--guidance', 'adaptive'])


@pytest.fixture(scope='module')
def recorded():
    """Record a 4 s lockstep run of the whole graph (adaptive guidance)."""
    return RECORDED()[0] / 'run'


class RawListener:
    """Raw subscriptions to the given topics in a free domain of its own."""

    def __init__(self, topics, qos_by_topic):
        import rclpy
        self.lease = DomainLease()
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
    from aff_recording import replay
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


def replay_until_received(recorded, expected, *args):
    """
    Replay ``recorded`` until every topic of ``expected`` has its count of messages.

    ``expected`` is ``{topic: payloads}``, ``args`` those of ``aff-sitl replay``; returns
    (received payloads by topic, stdout, stderr) once the player exited 0.
    """
    topics = list(expected)
    listener, proc = _replay_and_listen(recorded, topics, *args)
    try:
        listener.spin_until(lambda: listener.counts() == {t: len(v)
                                                          for t, v in expected.items()}, proc)
        stdout, stderr = proc.communicate()
    finally:
        listener.close()
    assert proc.returncode == 0, stderr
    return {t: [bytes(d) for d in listener.received[t]] for t in topics}, stdout, stderr


@pytest.mark.parametrize('subset', ['all', 'window'])
@pytest.mark.graph
def test_replay_delivers_the_recorded_payloads_in_order(recorded, subset):
    counts = bag.message_counts(recorded)
    if subset == 'all':
        topics, args, window = sorted(counts), ['--rate', 20], {}
    else:
        topics = ['/follower/secondary/guidance/state', '/leader/odom']
        args = ['--rate', 5, '--topics', *topics, '--start', 1.0, '--end', 2.5]
        window = {'start': 1.0, 'end': 2.5}
    expected = _recorded_payloads(recorded, topics, **window)
    received, stdout, stderr = replay_until_received(recorded, expected, *args)
    total = sum(len(v) for v in expected.values())
    assert f'done: {total} messages published' in stdout
    for topic in topics:
        assert received[topic] == expected[topic], topic
    if subset == 'window':
        # 1.0 s .. 2.5 s at 50 Hz, both ends included
        assert len(expected['/follower/secondary/guidance/state']) == 76


@pytest.mark.graph
def test_replay_loop_repeats_the_window_until_interrupted(recorded):
    topic = '/follower/secondary/guidance/state'
    expected = _recorded_payloads(recorded, [topic], end=1.0)[topic]
    assert len(expected) == 51
    listener, proc = _replay_and_listen(recorded, [topic], '--rate', 10, '--topics', topic,
                                        '--end', 1.0, '--loop')
    try:
        deadline = time.monotonic() + 300.0
        while len(listener.received[topic]) < 3 * len(expected):
            assert time.monotonic() < deadline and proc.poll() is None, proc.poll()
            listener.executor.spin_once(timeout_sec=0.05)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        listener.close()
    assert proc.returncode == 130, stderr
    got = [bytes(d) for d in listener.received[topic]]
    assert got[:3 * len(expected)] == expected * 3


@pytest.mark.graph
def test_replay_publishes_its_own_clock_when_the_bag_clock_is_not_played(recorded):
    from rosgraph_msgs.msg import Clock
    from rclpy.serialization import deserialize_message
    from aff_recording import replay
    qos = replay.recorded_qos(bag.open_bag(recorded))
    listener = RawListener({'/clock': 'rosgraph_msgs/msg/Clock',
                            '/leader/odom': 'nav_msgs/msg/Odometry'}, qos)
    try:
        proc = subprocess.Popen(
            AFF_SITL + ['replay', str(recorded), '--domain-id', str(listener.lease.domain_id),
                        '--wait-for-subscribers', '--topics', '/leader/odom', '--clock', '50',
                        '--rate', '10', '--end', '2'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            stdin=subprocess.DEVNULL)
        listener.spin_until(lambda: listener.counts() == {'/clock': 101, '/leader/odom': 101},
                            proc)
        proc.communicate()
    finally:
        listener.close()
    stamps = [deserialize_message(d, Clock).clock for d in listener.received['/clock']]
    assert [s.sec * 1_000_000_000 + s.nanosec for s in stamps] == [
        k * 20_000_000 for k in range(101)]  # the bag time on a 50 Hz grid, 0 .. 2 s


@pytest.mark.graph
def test_replay_offers_the_recorded_qos(recorded):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
    from aff_recording import replay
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
@pytest.mark.graph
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
        assert 'messages published' not in result.stdout


# --- resim ----------------------------------------------------------------------------------

def copy_bag(src, dst, change=None, skip=(), metadata=True):
    """Copy a bag message by message; ``change(topic, t_ns, cdr)`` may return new bytes."""
    source = bag.open_bag(src)
    meta = {k: v for k, v in source.mcap_metadata().items() if k in ('config', 'aff_sitl')}
    with bag.BagWriter(dst, metadata=meta if metadata else None) as writer:
        for topic, type_name in source.topics().items():
            if topic not in skip:
                writer.add_topic(topic, type_name)
        for topic, _, log_ns, pub_ns, data in source.raw_messages():
            if topic in skip:
                continue
            if change:
                data = change(topic, log_ns, data) or data
            writer.write(topic, data, log_ns, pub_ns)


@pytest.mark.parametrize('nodes', ['guidance', 'guidance,autopilot', 'plant,navigation',
                                   'plant,leader,los_sensor,navigation,guidance,autopilot'])
@pytest.mark.graph
def test_resim_with_the_same_code_and_config_is_bit_identical(recorded, nodes, tmp_path):
    result = aff_sitl('resim', recorded, '--nodes', nodes, cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'outputs are bit-identical to the recording' in result.stdout
    counts = bag.message_counts(recorded)
    outputs = [t for n in graph_nodes(nodes) for t in n.outputs]
    for topic in outputs:  # every recorded output was re-produced, all identical
        if topic in counts:
            n = counts[topic]
            assert f'{topic:<30}{n:>9}{n:>8}{n:>10}' in result.stdout
        else:  # helicopter-only outputs: a point-mass run neither records nor compares them
            assert topic not in result.stdout
    assert os.listdir(tmp_path) == []  # no bag without --set / --out
    # The re-run nodes (logs in a temporary aff-resim-* directory) are all gone.
    assert processes_of(os.path.join(tempfile.gettempdir(), 'aff-resim-')) == []


def graph_nodes(names):
    from aff_bringup import graph
    return [n for n in graph.NODES if n.name in names.split(',')]


@pytest.mark.graph
def test_resim_reports_the_first_divergence_field_and_values(recorded, tmp_path):
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    tampered = tmp_path / 'tampered'
    original = {}

    def change(topic, t_ns, data):
        if topic == STATE and t_ns in (2_000_000_000, 3_000_000_000):
            msg = deserialize_message(data, JointState)
            original[t_ns] = msg.position[msg.name.index('R_com')]
            msg.position[msg.name.index('R_com')] += 0.25
            return serialize_message(msg)
        return None
    copy_bag(recorded, tampered, change)
    result = aff_sitl('resim', tampered, '--nodes', 'guidance', cwd=tmp_path)
    assert result.returncode == 1, result.stdout + result.stderr
    names = next(m for _, _, m in bag.read_messages(recorded, [STATE])).name
    index = names.index('R_com')
    r_com = original[2_000_000_000]
    assert (f'first divergence: {STATE} at t = 2.000 s (message 100), field '
            f'position[{index}] (R_com): recorded {r_com + 0.25!r}, re-run {r_com!r}'
            in result.stdout)
    n = bag.message_counts(recorded)['/follower/secondary/guidance/state']
    assert f'{"/follower/secondary/guidance/state":<30}{n:>9}{n:>8}{n - 2:>10}' in result.stdout


@pytest.mark.graph
def test_resim_set_writes_a_new_bag_and_a_comparison(recorded, tmp_path):
    out = tmp_path / 'alpha'
    result = aff_sitl('resim', recorded, '--nodes', 'guidance', '--set', 'guidance.alpha=0.5',
                      '--out', out)
    assert result.returncode == 1, result.stderr  # the outputs differ from the recording
    assert 'first divergence: /follower/secondary/guidance/state at t = 0.020 s' in result.stdout
    assert f'new bag and resim.json: {out}' in result.stdout
    with open(out / 'resim.json', encoding='utf-8') as f:
        report = json.load(f)
    assert report['overrides'] == ['guidance.alpha=0.5'] and not report['identical']
    assert set(report['metrics']) == {'recorded', 'rerun'}
    assert (report['metrics']['recorded']['final_range_ft']
            == pytest.approx(json.load(open(recorded / 'summary.json'))['final_range_ft']))
    new, old = bag.open_bag(out), bag.open_bag(recorded)
    assert new.message_counts() == old.message_counts()
    config = json.loads(new.mcap_metadata()['config']['guidance'])
    assert config['alpha'] == 0.5
    # Topics not re-run are copied unchanged; the re-run ones are the new outputs.
    for topic in ('/follower/secondary/los', '/follower/primary/nav/odom', '/follower/actuators'):
        assert ([d for *_, d in new.raw_messages(topic)]
                == [d for *_, d in old.raw_messages(topic)])
    # The new bag is self-consistent: re-running it reproduces it bit for bit.
    again = aff_sitl('resim', out, '--nodes', 'guidance', cwd=tmp_path)
    assert again.returncode == 0, again.stdout + again.stderr
    assert 'bit-identical' in again.stdout


@pytest.mark.parametrize('case', ['unknown_node', 'set_not_rerun', 'set_unknown_param',
                                  'set_schedule', 'set_bad_value', 'no_config', 'no_topic',
                                  'missing', 'not_mcap'])
@pytest.mark.graph
def test_resim_bad_input_exits_2_and_writes_nothing(recorded, case, tmp_path):
    path, args = recorded, ['--nodes', 'guidance']
    expected = {
        'unknown_node': "--nodes: 'pilot' is not a node of the graph",
        'set_not_rerun': "node 'autopilot' is not re-run",
        'set_unknown_param': 'guidance',
        'set_schedule': 'rate_hz sets the recorded schedule',
        'set_bad_value': 'alpha',
        'no_config': 'no recorded configuration',
        'no_topic': 'no messages on /follower/secondary/los (aff-sitl resim needs them)',
        'missing': 'no such file or directory',
        'not_mcap': 'not an MCAP file',
    }[case]
    if case == 'unknown_node':
        args = ['--nodes', 'guidance,pilot']
    elif case == 'set_not_rerun':
        args += ['--set', 'autopilot.rate_hz=50']
    elif case == 'set_unknown_param':
        args += ['--set', 'guidance.no_such_gain=1']
    elif case == 'set_schedule':
        args += ['--set', 'guidance.rate_hz=25']
    elif case == 'set_bad_value':
        args += ['--set', 'guidance.alpha=-1']
    elif case == 'no_config':
        path = tmp_path / 'plain'
        copy_bag(recorded, path, metadata=False)
    elif case == 'no_topic':
        path = tmp_path / 'no_los'
        copy_bag(recorded, path, skip=('/follower/secondary/los',))
    elif case == 'missing':
        path = tmp_path / 'missing'
    else:
        path = tmp_path / 'x.mcap'
        path.write_text('not a bag')
    before = sorted(os.listdir(tmp_path))
    result = aff_sitl('resim', path, *args, '--out', tmp_path / 'new', cwd=tmp_path)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.startswith('aff-sitl: error: ')
    assert expected in result.stderr
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.graph
def test_resim_of_a_truncated_bag_compares_the_recovered_part(recorded, tmp_path):
    src = bag.open_bag(recorded).mcap_path
    data = src.read_bytes()
    with open(src, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    # The recorder ends a chunk each second, so a run has several: cut in the last one, as a
    # crash would (half the file may hold every chunk, the summary being the rest).
    assert len(chunks) >= 2
    last = max(chunks, key=lambda c: c.chunk_start_offset)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:last.chunk_start_offset + last.chunk_length // 2])
    recovered = sum(bag.open_bag(cut).message_counts().values())
    assert 0 < recovered < sum(bag.message_counts(recorded).values())
    result = aff_sitl('resim', cut, '--nodes', 'guidance', cwd=tmp_path)
    assert f'recovered {recovered} messages' in result.stderr
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'bit-identical' in result.stdout
    # The comparison stops where the first played input or recorded output ends.
    cutoff = min(max(log_ns for topic_, _, log_ns, _, _ in bag.open_bag(cut).raw_messages(t))
                 for t in ('/follower/secondary/los', '/follower/secondary/nav/odom', STATE,
                           '/follower/secondary/guidance/command'))
    assert f'comparing up to t = {cutoff * 1e-9:.2f} s' in result.stdout
    compared = sum(1 for *_, log_ns, _, _ in bag.open_bag(cut).raw_messages(
        '/follower/secondary/guidance/state') if log_ns <= cutoff)
    assert f'{"/follower/secondary/guidance/state":<30}{compared:>9}{compared:>8}{compared:>10}' \
        in result.stdout


PROPORTIONAL = flight('proportional', lambda tmp: [
    'run', '--duration', 40, '--guidance', 'proportional', '--no-plot', '--processes', 'one',
    '--out', tmp / 'run'])


@pytest.fixture(scope='module')
def proportional():
    """Record 40 s of proportional guidance (composed); return the bag directory."""
    return PROPORTIONAL()[0] / 'run'


@pytest.mark.graph
def test_resim_alpha_study_gives_the_proportional_offset_v_over_alpha(proportional, tmp_path):
    """Closed loop on the recorded leader: the no-NN range offset is V_L / alpha (Fig. 9)."""
    import numpy as np
    from aff_common.units import FT
    from aff_recording import summary
    run = proportional
    study = tmp_path / 'alpha_0.5'
    # The whole loop, the datalink included (its recorded outputs would cut the loop open).
    result = aff_sitl('resim', run, '--nodes',
                      'plant,los_sensor,navigation,guidance,autopilot,downlink,uplink',
                      '--set', 'guidance.alpha=0.5', '--out', study)
    assert result.returncode == 1, result.stderr  # a different law: outputs differ
    v_leader = 30.0  # [ft/s] from t = 20 s; 12 s later the offset has settled
    for path, alpha in ((run, 0.25), (study, 0.5)):
        s = summary.load_series(path)
        window = (s['t'] >= 32.0) & (s['t'] <= 40.0)
        offset = np.mean(s['R'][window] - s['sig_R_com'][window]) / FT
        assert offset == pytest.approx(v_leader / alpha, abs=3.0), (path, offset)
    with open(study / 'resim.json', encoding='utf-8') as f:
        metrics = json.load(f)['metrics']
    assert metrics['rerun']['final_range_ft'] != metrics['recorded']['final_range_ft']


@pytest.mark.graph
def test_run_draws_its_figures_by_default(recorded):
    names = sorted(os.listdir(recorded / 'figures'))
    assert names == sorted(f'{n}.{e}' for n in ('fig08_trajectory', 'fig10_panels_run',
                                                'fig11_nn_output') for e in ('png', 'svg'))


HELICOPTER = flight('helicopter', lambda tmp: [
    'run', '--duration', 1, '--plant', 'helicopter', '--no-plot', '--out', tmp / 'run'])


@pytest.fixture(scope='module')
def helicopter():
    """Record 1 s of the helicopter graph (a process per node); return the bag directory."""
    return HELICOPTER()[0] / 'run'


@pytest.mark.graph
def test_resim_of_a_helicopter_bag_compares_its_extra_outputs(helicopter, tmp_path):
    run = helicopter
    counts = bag.message_counts(run)
    assert counts['/follower/rotor_state'] == counts['/follower/primary/autopilot/state'] == 101
    result = aff_sitl('resim', run, '--nodes',
                      'plant,leader,los_sensor,navigation,guidance,autopilot', cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    for topic in ('/follower/rotor_state', '/follower/primary/autopilot/state'):
        assert f'{topic:<30}{101:>9}{101:>8}{101:>10}' in result.stdout


def test_replay_topic_selection_includes_then_excludes():
    from aff_recording import baginput, replay
    available = {'/clock', '/leader/odom', '/follower/odom'}
    assert replay.select_topics(available) == ['/clock', '/follower/odom', '/leader/odom']
    assert replay.select_topics(available, exclude=['/clock']) == ['/follower/odom',
                                                                   '/leader/odom']
    assert replay.select_topics(available, ['/clock', '/leader/odom'],
                                ['/leader/odom']) == ['/clock']
    with pytest.raises(baginput.BadInput, match='no topic left to play'):
        replay.select_topics(available, ['/clock'], ['/clock'])
