"""
The live view (``aff-sitl run --live``, docs/live.md), seen by a client as Foxglove sees it.

A client speaking ``foxglove.sdk.v1`` (the ``websockets`` package; the server is foxglove-sdk's)
subscribes to every channel the server advertises during a 30 s lockstep run (point mass,
composed) and keeps what it receives; the checks compare it with the run's bag and with the
same run flown without ``--live``.
"""

import asyncio
import base64
import json
import os
import signal
import socket
import struct
import sys
import threading

import pytest

from aff_bringup import graph
from aff_recording.bag import open_bag
from aff_recording.live import SCENE_TOPIC, TF_TOPIC

from conftest import aff_sitl, flight, LaunchedRun, processes_of

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tools'))
from compare_bags import compare, payloads  # noqa: E402 (the tool's own comparison)

pytestmark = pytest.mark.graph

RUN = ['--plant', 'point_mass', '--duration', 30, '--no-plot', '--processes', 'one']
SUBPROTOCOL = 'foxglove.sdk.v1'
RANGE_CMD = 100 * 0.3048  # the guidance's default commanded range [m]

PLAIN = flight('live_plain', lambda tmp: ['run', *RUN, '--out', tmp / 'run'])


def free_port():
    """Return a TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Client:
    """
    A foxglove.sdk.v1 client in a thread: it subscribes to every channel as it is advertised.

    ``channels`` {id: advertised channel}, ``messages`` {channel id: [(log time, bytes)]},
    ``times`` (the server's time messages); it ends when the server closes the connection.
    """

    def __init__(self, port, stall=None):
        self.url = f'ws://127.0.0.1:{port}'
        self.channels, self.messages, self.times = {}, {}, []
        self.error = None
        self.stall = stall  # a threading.Event: read nothing after subscribing until it is set
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        try:
            asyncio.run(self._session())
        except Exception as exc:  # noqa: B902 -- said by the test
            self.error = exc

    async def _connect(self):
        import websockets
        for _ in range(1200):  # the recorder starts its server first; wait for it (bounded)
            sock = socket.socket()
            if self.stall is not None:  # a slow link: a 4 kB receive window
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            try:
                sock.connect(('127.0.0.1', int(self.url.rsplit(':', 1)[1])))
                return await websockets.connect(self.url, sock=sock, max_size=None,
                                                subprotocols=[SUBPROTOCOL], max_queue=1)
            except OSError:
                sock.close()
                await asyncio.sleep(0.05)
        raise AssertionError(f'no server on {self.url}')

    async def _session(self):
        import websockets
        ws = await self._connect()
        subscriptions = {}
        try:
            async for frame in ws:
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message['op'] == 'advertise':
                        new = [c for c in message['channels'] if c['id'] not in self.channels]
                        for c in new:
                            self.channels[c['id']] = c
                            subscriptions[len(subscriptions) + 1] = c['id']
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                            {'id': sub, 'channelId': cid}
                            for sub, cid in subscriptions.items()
                            if cid in {c['id'] for c in new}]}))
                        while self.stall is not None and not self.stall.is_set():
                            await asyncio.sleep(0.1)
                elif frame[0] == 1:  # message data: subscription, log time, payload
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    self.messages.setdefault(subscriptions[sub], []).append(
                        (log_time, bytes(frame[13:])))
                elif frame[0] == 2:  # time
                    self.times.append(struct.unpack_from('<Q', frame, 1)[0])
        except websockets.ConnectionClosed:
            pass

    def by_topic(self):
        """Return {topic: [(log time, payload)]} of what was received."""
        return {self.channels[cid]['topic']: got for cid, got in self.messages.items()}


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    """Fly 30 s with --live, a client connected throughout; return (bag, client, stdout)."""
    out = tmp_path_factory.mktemp('live') / 'run'
    port = free_port()
    run = LaunchedRun(out, *RUN, '--live', port)
    client = Client(port)
    try:
        code, stdout, stderr = run.finish(timeout=600)
        client.thread.join(60)
    finally:
        run.kill()
        for pid in processes_of(out):
            os.kill(pid, signal.SIGKILL)
    assert code == 0, stderr[-3000:]
    assert client.error is None, repr(client.error)
    assert not client.thread.is_alive()
    return out, client, stdout


def bag_channels(bag_dir):
    """Return {topic: (schema name, schema text)} of a bag, read by the mcap package."""
    from mcap.reader import make_reader
    path = next(os.path.join(bag_dir, f) for f in os.listdir(bag_dir) if f.endswith('.mcap'))
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    return {c.topic: (summary.schemas[c.schema_id].name,
                      summary.schemas[c.schema_id].data.decode())
            for c in summary.channels.values()}


def test_every_recorded_topic_is_advertised_with_the_bags_schema(live):
    bag_dir, client, stdout = live
    assert f'live view: {client.url}' in stdout
    advertised = {c['topic']: c for c in client.channels.values()}
    recorded = bag_channels(bag_dir)
    assert set(recorded) == set(graph.recorded_topics('point_mass'))
    assert set(recorded) <= set(advertised)
    for topic, (name, text) in recorded.items():
        channel = advertised[topic]
        assert (channel['schemaName'], channel['schemaEncoding'], channel['encoding']) == (
            name, 'ros2msg', 'cdr'), topic
        assert channel['schema'] == text, topic
    # Besides the bag's topics only the scene and the frames.
    assert set(advertised) - set(recorded) == {SCENE_TOPIC, TF_TOPIC}
    assert advertised[SCENE_TOPIC]['schemaName'] == 'foxglove.SceneUpdate'
    assert advertised[TF_TOPIC]['schemaName'] == 'foxglove.FrameTransforms'


def test_payloads_are_the_bags_at_the_same_stamps(live):
    bag_dir, client, _ = live
    received = client.by_topic()
    bag = {}
    for topic, _, log_time, _, data in open_bag(str(bag_dir)).raw_messages():
        bag.setdefault(topic, []).append((log_time, bytes(data)))
    odom = received['/follower/odom']
    # The client was connected before the clock started and kept up: every message, in order.
    assert len(bag['/follower/odom']) == 3001
    assert odom == bag['/follower/odom']
    assert received['/clock'] == bag['/clock']
    assert received['/follower/secondary/los'] == bag['/follower/secondary/los']
    # /clock drives the server's time: one time message per clock tick, the last at 30 s.
    assert client.times == [t for t, _ in bag['/clock']]
    assert client.times[-1] == 30_000_000_000


def _decode(channel, payload):
    """Decode a protobuf message with the FileDescriptorSet the server advertised."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema']))
    pool = descriptor_pool.DescriptorPool()
    for proto in files.file:
        pool.Add(proto)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel['schemaName']))
    return cls.FromString(payload)


def test_the_scene_has_each_vehicle_its_los_line_and_range_ring(live):
    bag_dir, client, _ = live
    channels = {c['topic']: c for c in client.channels.values()}
    received = client.by_topic()
    t_last, last = received[SCENE_TOPIC][-1]
    scene = _decode(channels[SCENE_TOPIC], last)
    entities = {e.id: e for e in scene.entities}
    assert set(entities) == {'leader', 'leader/trail', 'follower', 'follower/trail',
                             'follower/los', 'follower/range'}
    for name in ('leader', 'follower'):
        assert entities[name].frame_id == f'{name}/base_link' and entities[name].frame_locked
        assert len(entities[name].cubes) == 1 and not entities[name].cylinders  # point mass
    assert entities['leader'].cubes[0].color.r > entities['follower'].cubes[0].color.r
    # The ring's points lie at the commanded range from the target, the LOS line's last point.
    los = entities['follower/los'].lines[0].points
    ring = entities['follower/range'].lines[0].points
    target = los[1]
    for p in ring:
        assert ((p.x - target.x) ** 2 + (p.y - target.y) ** 2) ** 0.5 == pytest.approx(
            RANGE_CMD, rel=1e-9)
        assert p.z == target.z
    # The frames: map -> each vehicle's base_link, from its odometry at the same stamp.
    tf = _decode(channels[TF_TOPIC], received[TF_TOPIC][-1][1])
    assert {(t.parent_frame_id, t.child_frame_id) for t in tf.transforms} <= {
        ('map', 'leader/base_link'), ('map', 'follower/base_link')}
    children = {_decode(channels[TF_TOPIC], p).transforms[0].child_frame_id
                for _, p in received[TF_TOPIC]}
    assert children == {'leader/base_link', 'follower/base_link'}
    assert t_last == 30_000_000_000  # a scene per 0.1 s of /clock, the last at the end


def test_the_bag_is_the_same_without_the_live_view(live):
    bag_dir, _, _ = live
    tmp, _ = PLAIN()
    assert compare(payloads(str(bag_dir), {'/sim/status'}),
                   payloads(str(tmp / 'run'), {'/sim/status'})) == []


def test_a_client_that_reads_nothing_never_holds_the_run_up(tmp_path):
    """A client that subscribes to everything, then stalls: the SDK drops for it alone."""
    port = free_port()
    run = LaunchedRun(tmp_path / 'run', *RUN, '--live', port)
    stalled = threading.Event()
    client = Client(port, stall=stalled)
    try:
        code, _, stderr = run.finish(timeout=600)
    finally:
        stalled.set()
        run.kill()
    client.thread.join(60)
    assert code == 0, stderr[-3000:]
    assert client.error is None and len(client.channels) == 17
    tmp, _ = PLAIN()
    plain = payloads(str(tmp / 'run'), {'/sim/status'})
    assert compare(payloads(str(tmp_path / 'run'), {'/sim/status'}), plain) == []
    # What reached it is its queue (BACKLOG messages) and the socket buffers: the SDK dropped
    # the rest for it, and the recorder's exit did not wait for it (LiveView.close).
    assert not client.thread.is_alive()
    odom = dict(client.by_topic()).get('/follower/odom', [])
    assert len(odom) < len(plain['/follower/odom']) == 3001


def test_a_port_in_use_is_refused_before_anything_starts(tmp_path):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        done = aff_sitl('run', *RUN, '--live', port, '--out', tmp_path / 'run')
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines == [f'aff-sitl: error: --live: cannot listen on 127.0.0.1:{port}: Address '
                     'already in use (port in use; choose another with --live PORT)']
    assert not (tmp_path / 'run').exists()


@pytest.mark.parametrize('address', ['x:y', '0', '127.0.0.1:70000', 'no.such.host.invalid:9'])
def test_a_bad_address_is_one_line_and_exit_2(tmp_path, address):
    done = aff_sitl('run', *RUN, '--live', address, '--out', tmp_path / 'run')
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1
    assert done.stderr.startswith('aff-sitl: error: --live: ')


def test_a_formations_scene_has_each_follower_on_its_target():
    """The live scene's vehicles of a string of three helicopters (no flight: the run's table)."""
    from aff_bringup import formation, orchestrator, runconfig
    chosen = formation.load_formation(os.path.join(
        os.path.dirname(__file__), '..', 'docs', 'examples', 'formation_string3.yaml'))
    vehicles = orchestrator.live_vehicles(runconfig.resolve(plant='helicopter',
                                                            formation=chosen))
    assert [(v.name, v.odom, v.leader, v.rotor, v.target) for v in vehicles] == [
        ('leader', '/leader/odom', True, False, None),
        ('follower_1', '/follower_1/odom', False, True, 'leader'),
        ('follower_2', '/follower_2/odom', False, True, 'follower_1'),
        ('follower_3', '/follower_3/odom', False, True, 'follower_2')]
    assert [v.range_cmd for v in vehicles[1:]] == [pytest.approx(RANGE_CMD)] * 3


def test_view_serves_a_bag_as_it_was_recorded(tmp_path):
    """aff-sitl view: every message of the bag, per topic, to a client; the scene too."""
    import subprocess
    tmp, _ = PLAIN()
    port = free_port()
    proc = subprocess.Popen([sys.executable, '-m', 'aff_bringup.cli', 'view', str(tmp / 'run'),
                             '--live', str(port), '--rate', '2'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    client = Client(port)
    try:
        stdout, stderr = proc.communicate(timeout=300)
        client.thread.join(60)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr[-3000:]
    assert client.error is None, repr(client.error)
    counts = open_bag(str(tmp / 'run')).message_counts()
    got = client.by_topic()
    assert {t: len(got.get(t, [])) for t in counts} == counts
    assert f'[view] done: {sum(counts.values())} messages served' in stdout
    assert len(got[SCENE_TOPIC]) > 0 and len(client.times) == counts['/clock']


def test_view_of_a_missing_bag_is_one_line_and_exit_2(tmp_path):
    done = aff_sitl('view', tmp_path / 'nothing', '--live', str(free_port()))
    assert done.returncode == 2
    assert done.stderr.strip().count('\n') == 0 and 'aff-sitl: error:' in done.stderr


NODE_CLIENT = os.path.join(os.path.dirname(__file__), '..', 'tools', 'foxglove_client')


def test_foxglove_client_code_decodes_every_message(tmp_path):
    """
    Foxglove's own client code (npm: @foxglove/ws-protocol, @foxglove/rosmsg2-serialization).

    tools/foxglove_client/decode_all.cjs connects to ``aff-sitl view`` of a 30 s bag, offering
    both subprotocol names, subscribes to every channel and decodes each ros2msg/CDR message
    with the schema the server advertised: every message of every topic, no error.
    """
    import shutil
    import subprocess
    modules = os.path.join(NODE_CLIENT, 'node_modules')
    assert shutil.which('node') and os.path.isdir(modules), (
        'Node.js and tools/foxglove_client/node_modules are needed: make test installs them '
        '(npm ci); run it, or `make tools/foxglove_client/node_modules/.installed`')
    tmp, _ = PLAIN()
    port = free_port()
    server = subprocess.Popen([sys.executable, '-m', 'aff_bringup.cli', 'view',
                               str(tmp / 'run'), '--live', str(port), '--rate', '4'],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(600):  # the server listens once the bag is open (bounded wait)
            with socket.socket() as probe:
                if probe.connect_ex(('127.0.0.1', port)) == 0:
                    break
            threading.Event().wait(0.05)
        done = subprocess.run(['node', os.path.join(NODE_CLIENT, 'decode_all.cjs'),
                               f'ws://127.0.0.1:{port}'], capture_output=True, text=True,
                              timeout=300)
        server.communicate(timeout=60)
    finally:
        server.kill()
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    counts = open_bag(str(tmp / 'run')).message_counts()
    assert report['errors'] == []
    assert report['decoded'] == counts
    assert report['received'][SCENE_TOPIC] > 0
