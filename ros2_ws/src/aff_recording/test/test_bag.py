"""
aff_recording.bag: write a bag, read it back with two independent readers (rosbags, mcap_ros2).

Every value written is checked after the round trip, as are metadata.yaml (rosbag2 Jazzy,
version 9), the MCAP metadata records and the recovery of unfinished files.
"""

import json
import math
import shutil

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, Transform, Twist
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk, StreamReader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
import yaml

from aff_recording import bag

N = 25
DT_NS = 10_000_000
CHANNELS = ['collective', 'lateral_cyclic', 'longitudinal_cyclic', 'pedal', 'throttle']
CONFIG = {'scenario': 'box', 'plant': 'point_mass', 'los_rate_hz': '50.0'}
RUN = {'seed': '42', 'version': '0.1.0'}
TOPICS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/leader/odom': 'nav_msgs/msg/Odometry',
    '/follower/actuators': 'sensor_msgs/msg/JointState',
    '/follower/guidance/command': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    '/follower/los': 'geometry_msgs/msg/PointStamped',
}
RELIABLE_KEEP_ALL = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE,
                               history=HistoryPolicy.KEEP_ALL)


def _stamp(k):
    ns = 1_000_000_000 + k * DT_NS   # start at 1 s so starting_time != 0
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), ns


def make_messages(seed=7):
    """Return [(topic, message, log_time_ns)] interleaved tick by tick, and the values."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(N):
        stamp, ns = _stamp(k)
        values = rng.normal(size=12)
        clock = Clock(clock=stamp)
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id = stamp, 'map'
        odom.child_frame_id = 'leader/base_link'
        odom.pose.pose.position.x, odom.pose.pose.position.y = values[0], values[1]
        odom.pose.pose.position.z = values[2]
        odom.pose.pose.orientation.z = math.sin(values[3] / 2)
        odom.pose.pose.orientation.w = math.cos(values[3] / 2)
        odom.twist.twist.linear.x = values[4]
        odom.pose.covariance[0] = values[5]
        joints = JointState()
        joints.header.stamp = stamp
        joints.name = CHANNELS
        joints.position = [float(v) for v in values[6:11]]
        # Filled, because rclpy's serialize_message (rmw_fastrtps) pads an empty float64[]
        # with 8 stray bytes that strict readers (rosbags) reject; recorded (wire) bytes are
        # exact (test_recorder_node checks that with empty velocity/effort).
        joints.velocity = [0.5 * k] * 5
        joints.effort = [-0.25 * k] * 5
        traj = MultiDOFJointTrajectory()
        traj.header.stamp, traj.header.frame_id = stamp, 'map'
        traj.joint_names = ['follower/base_link']
        point = MultiDOFJointTrajectoryPoint()
        transform = Transform()
        transform.translation.x, transform.translation.y = values[0] - 20.0, values[1]
        transform.rotation.w = 1.0
        velocity = Twist()
        velocity.linear.x = values[11]
        acceleration = Twist()
        acceleration.linear.y = -values[11]
        point.transforms, point.velocities, point.accelerations = (
            [transform], [velocity], [acceleration])
        point.time_from_start.nanosec = DT_NS
        traj.points = [point]
        los = PointStamped()
        los.header.stamp, los.header.frame_id = stamp, 'follower/los'
        los.point.x, los.point.y, los.point.z = values[7], values[8], values[9]
        out += [('/clock', clock, ns), ('/leader/odom', odom, ns),
                ('/follower/actuators', joints, ns), ('/follower/guidance/command', traj, ns),
                ('/follower/los', los, ns)]
    return out


def key_fields(topic, m):
    """Return the checked fields of a message from any of the three readers, as plain data."""
    def t(stamp):
        return (int(stamp.sec), int(stamp.nanosec))

    if topic == '/clock':
        return t(m.clock)
    if topic == '/leader/odom':
        p, q = m.pose.pose.position, m.pose.pose.orientation
        return (t(m.header.stamp), m.header.frame_id, m.child_frame_id, p.x, p.y, p.z, q.z, q.w,
                m.twist.twist.linear.x, float(m.pose.covariance[0]),
                float(m.pose.covariance[35]))
    if topic == '/follower/actuators':
        return (t(m.header.stamp), list(m.name), [float(v) for v in m.position],
                [float(v) for v in m.velocity], [float(v) for v in m.effort])
    if topic == '/follower/guidance/command':
        point = m.points[0]
        return (t(m.header.stamp), m.header.frame_id, list(m.joint_names), len(m.points),
                point.transforms[0].translation.x, point.transforms[0].translation.y,
                point.transforms[0].rotation.w, point.velocities[0].linear.x,
                point.accelerations[0].linear.y, t(point.time_from_start))
    if topic == '/follower/los':
        return (t(m.header.stamp), m.header.frame_id, m.point.x, m.point.y, m.point.z)
    raise AssertionError(topic)


@pytest.fixture(scope='module')
def written(tmp_path_factory):
    """Write the reference bag once; return (bag_dir, [(topic, msg, ns)], writer)."""
    bag_dir = tmp_path_factory.mktemp('bags') / 'run_ref'
    messages = make_messages()
    writer = bag.BagWriter(bag_dir, metadata={'config': CONFIG})
    writer.add_metadata('run', RUN)
    for topic, type_name in TOPICS.items():
        qos = bag.qos_profiles_yaml([RELIABLE_KEEP_ALL]) if topic == '/leader/odom' else ''
        writer.add_topic(topic, type_name, qos)
    writer.add_topic('/silent', 'std_msgs/msg/String')
    for topic, msg, ns in messages:
        writer.write(topic, serialize_message(msg), ns, ns + 1)
    writer.close()
    writer.close()  # idempotent
    return bag_dir, messages, writer


def expected_by_topic(messages):
    out = {}
    for topic, msg, _ in messages:
        out.setdefault(topic, []).append(key_fields(topic, msg))
    return out


def test_bag_directory_layout(written):
    bag_dir, _, writer = written
    assert sorted(p.name for p in bag_dir.iterdir()) == ['metadata.yaml', 'run_ref_0.mcap']
    assert writer.mcap_path == bag_dir / 'run_ref_0.mcap'


def test_odometry_schema_has_every_nested_type_in_rosbag2_layout():
    text = bag.message_definition('nav_msgs/msg/Odometry')
    odom_msg = (bag._interface_file('nav_msgs/msg/Odometry', '.msg').read_text())
    assert text.startswith(odom_msg)
    sections = text.split('\n' + '=' * 80 + '\n')
    # Depth first, dependencies sorted by name, each type once (what rosbag2 writes).
    assert [s.splitlines()[0] for s in sections[1:]] == [
        'MSG: geometry_msgs/PoseWithCovariance', 'MSG: geometry_msgs/Pose',
        'MSG: geometry_msgs/Point', 'MSG: geometry_msgs/Quaternion',
        'MSG: geometry_msgs/TwistWithCovariance', 'MSG: geometry_msgs/Twist',
        'MSG: geometry_msgs/Vector3', 'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']


def test_definitions_parse_with_no_other_type_knowledge():
    # An empty type store learns every type from the schema text alone.
    for type_name in [*TOPICS.values(), 'rcl_interfaces/msg/Log', 'std_msgs/msg/String']:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(bag.message_definition(type_name), type_name))
        assert type_name in store.fielddefs


def test_rosbags_reader_reads_values_counts_and_metadata(written):
    bag_dir, messages, _ = written
    expected = expected_by_topic(messages)
    got, log_times = {}, {}
    with Reader(bag_dir) as reader:
        assert reader.message_count == 5 * N
        assert reader.duration == (N - 1) * DT_NS + 1      # rosbags: end - start + 1
        assert reader.start_time == 1_000_000_000
        assert reader.ros_distro == 'jazzy'
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in conns.items()} == {**TOPICS,
                                                             '/silent': 'std_msgs/msg/String'}
        assert {t: c.msgcount for t, c in conns.items()} == {
            **{t: N for t in TOPICS}, '/silent': 0}
        offered = conns['/leader/odom'].ext.offered_qos_profiles
        assert [(q.reliability.name, q.durability.name, q.history.name) for q in offered] == [
            ('RELIABLE', 'VOLATILE', 'KEEP_ALL')]
        store = get_typestore(Stores.EMPTY)
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, timestamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            got.setdefault(conn.topic, []).append(key_fields(conn.topic, msg))
            log_times.setdefault(conn.topic, []).append(timestamp)
    assert got == expected
    assert log_times['/follower/los'] == [_stamp(k)[1] for k in range(N)]


def test_mcap_ros2_reader_reads_values_and_times(written):
    bag_dir, messages, writer = written
    expected = expected_by_topic(messages)
    got = {}
    with open(writer.mcap_path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert (schema.encoding, channel.message_encoding) == ('ros2msg', 'cdr')
            assert message.publish_time == message.log_time + 1
            got.setdefault(channel.topic, []).append(key_fields(channel.topic, decoded))
        summary = reader.get_summary()
    assert got == expected
    assert summary.statistics.message_count == 5 * N
    assert {c.topic: c.metadata['topic_type_hash'] for c in summary.channels.values()}[
        '/leader/odom'] == bag.type_description_hash('nav_msgs/msg/Odometry')


def test_metadata_yaml_is_rosbag2_jazzy_v9(written):
    bag_dir, _, _ = written
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 5 * N
    assert info['starting_time'] == {'nanoseconds_since_epoch': 1_000_000_000}
    assert info['duration'] == {'nanoseconds': (N - 1) * DT_NS}
    assert info['relative_file_paths'] == ['run_ref_0.mcap']
    assert info['files'] == [{'path': 'run_ref_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': 1_000_000_000},
                              'duration': {'nanoseconds': (N - 1) * DT_NS},
                              'message_count': 5 * N}]
    assert (info['compression_format'], info['compression_mode']) == ('', '')
    assert (info['custom_data'], info['ros_distro']) == ({}, 'jazzy')
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {name: t['message_count'] for name, t in topics.items()} == {
        **{t: N for t in TOPICS}, '/silent': 0}
    odom = topics['/leader/odom']['topic_metadata']
    assert odom['type'] == 'nav_msgs/msg/Odometry'
    assert odom['serialization_format'] == 'cdr'
    assert odom['type_description_hash'].startswith('RIHS01_')
    assert len(odom['type_description_hash']) == len('RIHS01_') + 64
    assert odom['offered_qos_profiles'] == [{
        'history': 'keep_all', 'depth': 10, 'reliability': 'reliable',
        'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
        'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'system_default',
        'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False}]
    assert topics['/clock']['topic_metadata']['offered_qos_profiles'] == []


def test_mcap_metadata_records_hold_config_and_rosbag2_record(written):
    bag_dir, _, writer = written
    records = bag.read_metadata(bag_dir)
    assert records['config'] == CONFIG
    assert records['run'] == RUN
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert yaml.safe_load(records['rosbag2']['serialized_metadata']) == info
    with open(writer.mcap_path, 'rb') as stream:   # the plain mcap reader sees the same
        assert {m.name: m.metadata for m in make_reader(stream).iter_metadata()} == records


@pytest.mark.parametrize('which', ['dir', 'mcap'])
def test_own_reader_round_trip(written, which):
    bag_dir, messages, writer = written
    path = bag_dir if which == 'dir' else writer.mcap_path
    got = {}
    for topic, log_time, msg in bag.read_messages(path):
        got.setdefault(topic, []).append((log_time, key_fields(topic, msg)))
    expected = {}
    for topic, msg, ns in messages:
        expected.setdefault(topic, []).append((ns, key_fields(topic, msg)))
    assert got == expected
    assert bag.message_counts(path) == {**{t: N for t in TOPICS}, '/silent': 0}
    opened = bag.open_bag(path)
    assert opened.complete
    assert opened.topics()['/follower/los'] == 'geometry_msgs/msg/PointStamped'
    only = [t for t, _, _ in bag.read_messages(path, topics=['/clock'])]
    assert only == ['/clock'] * N


def _write_small_chunks(bag_dir, messages, chunk_size=1500):
    writer = bag.BagWriter(bag_dir, metadata={'config': CONFIG}, chunk_size=chunk_size)
    for topic, type_name in TOPICS.items():
        writer.add_topic(topic, type_name)
    for topic, msg, ns in messages:
        writer.write(topic, serialize_message(msg), ns)
    return writer


@pytest.mark.parametrize('compression', ['zstd', 'none', 'lz4'])
def test_the_chunk_reader_gives_what_the_mcap_package_gives(tmp_path, compression):
    # Small chunks whose log times overlap (each tick's messages logged out of order, one
    # late), ties in log time, and every compression the writer offers (lz4: the mcap
    # package's own record reader); streamed and in memory, in both orders, any topic set.
    messages = make_messages()
    writer = bag.BagWriter(tmp_path / 'b', chunk_size=1500, compression=compression)
    for topic, type_name in TOPICS.items():
        writer.add_topic(topic, type_name)
    for i, (topic, msg, ns) in enumerate(messages):
        writer.write(topic, serialize_message(msg), ns + (7 * DT_NS if i % 9 == 4 else 0), i)
    writer.close()
    with open(writer.mcap_path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    starts = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert any(b.message_start_time < a.message_end_time for a, b in zip(starts, starts[1:]))

    def library(topics, log_time_order):
        with open(writer.mcap_path, 'rb') as stream:
            return [(c.topic, s.name, m.log_time, m.publish_time, m.data) for s, c, m in
                    make_reader(stream).iter_messages(topics, log_time_order=log_time_order)]
    kept = bag.open_bag(tmp_path / 'b', in_memory=True)
    for topics in (None, ['/clock', '/follower/los'], ['/silent']):
        for order in (True, False):
            expected = library(topics, order)
            assert list(bag.open_bag(tmp_path / 'b').raw_messages(topics, order)) == expected
            assert list(kept.raw_messages(topics, order)) == expected
    assert len(library(None, True)) == len(messages)


def test_truncated_file_recovers_every_complete_chunk(tmp_path):
    messages = make_messages()
    writer = _write_small_chunks(tmp_path / 'full', messages)
    writer.close()
    with open(writer.mcap_path, 'rb') as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if isinstance(r, Chunk)]
    per_chunk = [sum(isinstance(r, Message) for r in breakup_chunk(c)) for c in chunks]
    assert len(chunks) > 4
    with open(writer.mcap_path, 'rb') as stream:
        index = make_reader(stream).get_summary().chunk_indexes
    half = len(index) // 2
    cut = index[half].chunk_start_offset + index[half].chunk_length // 2  # mid-chunk
    truncated = tmp_path / 'trunc' / 'trunc_0.mcap'
    truncated.parent.mkdir()
    truncated.write_bytes(writer.mcap_path.read_bytes()[:cut])
    opened = bag.open_bag(truncated.parent)   # a directory without metadata.yaml
    assert not opened.complete
    counts = opened.message_counts()
    # Exactly the messages of the chunks before the cut one, i.e. the first ones written.
    assert opened.recovered_count == sum(per_chunk[:half]) == sum(counts.values())
    got = [(t, ns, key_fields(t, m)) for t, ns, m in opened.messages(log_time_order=False)]
    want = [(t, ns, key_fields(t, m)) for t, m, ns in messages]
    assert got == want[:sum(per_chunk[:half])]
    assert bag.read_metadata(truncated) == {'config': CONFIG}
    assert opened.bag_info() is None


def test_unclosed_writer_loses_only_the_chunk_being_filled(tmp_path):
    messages = make_messages()
    writer = bag.BagWriter(tmp_path / 'crash', chunk_size=10 * 1024 * 1024)
    for topic, type_name in TOPICS.items():
        writer.add_topic(topic, type_name)
    for topic, msg, ns in messages[:30]:
        writer.write(topic, serialize_message(msg), ns)
    writer.flush()
    for topic, msg, ns in messages[30:40]:
        writer.write(topic, serialize_message(msg), ns)
    # The writer is still open (as after a crash): the file ends after the flushed chunk.
    opened = bag.open_bag(tmp_path / 'crash' / 'crash_0.mcap')
    assert not opened.complete
    assert opened.recovered_count is None
    got = [(t, ns) for t, _, ns, _, _ in opened.raw_messages()]
    assert got == [(t, ns) for t, _, ns in messages[:30]]
    assert opened.recovered_count == 30
    writer.close()
    assert bag.open_bag(tmp_path / 'crash').complete
    assert sum(bag.message_counts(tmp_path / 'crash').values()) == 40


def test_writer_rejects_misuse(tmp_path):
    # A run directory may already hold params/ and logs/, but not a bag.
    (tmp_path / 'run' / 'logs').mkdir(parents=True)
    bag.BagWriter(tmp_path / 'run').close()
    with pytest.raises(FileExistsError, match='already holds a bag'):
        bag.BagWriter(tmp_path / 'run')
    (tmp_path / 'half').mkdir()
    (tmp_path / 'half' / 'half_0.mcap').write_bytes(b'')
    with pytest.raises(FileExistsError, match='already holds a bag'):
        bag.BagWriter(tmp_path / 'half')
    with pytest.raises(ValueError, match='compression'):
        bag.BagWriter(tmp_path / 'c', compression='gzip')
    writer = bag.BagWriter(tmp_path / 'ok', compression='lz4')
    assert writer.add_topic('/a', 'std_msgs/String') == writer.add_topic('/a',
                                                                          'std_msgs/msg/String')
    with pytest.raises(ValueError, match='already added'):
        writer.add_topic('/a', 'std_msgs/msg/Int32')
    with pytest.raises(KeyError, match='/b'):
        writer.write('/b', b'', 0)
    with pytest.raises(TypeError, match='str to str'):
        writer.add_metadata('bad', {'seed': 1})
    with pytest.raises(ValueError, match='pkg/msg/Type'):
        writer.add_topic('/c', 'String')
    writer.close()
    with pytest.raises(ValueError, match='closed'):
        writer.write('/a', b'', 0)
    assert bag.message_counts(tmp_path / 'ok') == {'/a': 0}
    shutil.rmtree(tmp_path / 'ok')


def test_leading_stamp_and_first_field():
    los = PointStamped()
    los.header.stamp = Time(sec=12, nanosec=345)
    assert bag.cdr_leading_stamp_ns(serialize_message(los)) == 12_000_000_345
    assert bag.cdr_leading_stamp_ns(serialize_message(Clock(clock=Time(sec=3)))) == 3 * 10**9
    assert bag.cdr_leading_stamp_ns(b'\x00\x01') is None
    assert bag.first_field_type('nav_msgs/msg/Odometry') == 'std_msgs/msg/Header'
    assert bag.first_field_type('rosgraph_msgs/msg/Clock') == 'builtin_interfaces/msg/Time'
    assert bag.first_field_type('std_msgs/msg/String') == 'string'
    assert bag.first_field_type('geometry_msgs/msg/Point') == 'float64'


def test_qos_yaml_matches_rosbag2_infinite_durations():
    latched = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST, depth=50)
    from rclpy.duration import Infinite
    latched.lifespan = Infinite
    [entry] = yaml.safe_load(bag.qos_profiles_yaml([latched]))
    assert entry['history'] == 'keep_last' and entry['depth'] == 50
    assert entry['durability'] == 'transient_local'
    assert entry['lifespan'] == {'sec': 9223372036, 'nsec': 854775807}
    assert bag.qos_profiles_yaml([]) == ''
    assert json.loads(json.dumps(entry)) == entry


def test_definition_falls_back_to_rosbags_when_no_msg_file(monkeypatch):
    monkeypatch.setattr(bag, '_interface_file', lambda type_name, suffix: None)
    text = bag.message_definition('nav_msgs/msg/Odometry')
    assert 'MSG: std_msgs/Header' in text and 'MSG: geometry_msgs/Quaternion' in text
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, 'nav_msgs/msg/Odometry'))
    assert 'geometry_msgs/msg/TwistWithCovariance' in store.fielddefs
    assert bag.type_description_hash('nav_msgs/msg/Odometry') == ''
