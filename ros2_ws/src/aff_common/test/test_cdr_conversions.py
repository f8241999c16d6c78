"""The raw (CDR) readers and the writers give exactly what the message-object path gives."""

import math
import random

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message

from aff_common import frames
from rosgraph_msgs.msg import Clock

from aff_common.ros.conversions import (
    altimeter_from_range, altimeter_from_range_cdr, altimeter_writer, gps_position_from_pose,
    gps_position_from_pose_cdr, gps_velocity_from_twist, gps_velocity_from_twist_cdr,
    imu_from_sample, imu_sample_from_cdr, magnetic_field_from_vector, odometry_covariance_writer,
    pose_from_gps_position, range_from_altimeter, sample_from_imu, stamped_cdr,
    twist_from_gps_velocity, vector_from_magnetic_field, vector_from_magnetic_field_cdr,
    CdrWriter, channels_from_joint_state, clock_writer, command_from_trajectory,
    command_from_trajectory_cdr, joint_state_from_channels, joint_state_reader,
    joint_state_writer, ns_to_stamp, odometry_from_state, odometry_values_cdr, odometry_writer,
    point_from_relative_position, point_writer, rate_command_from_vector3,
    rate_command_writer, relative_position_from_point,
    relative_position_from_point_cdr, serialized_as_sent, stamp_ns_from_cdr, stamp_to_ns,
    state_from_odometry, state_from_odometry_cdr, trajectory_from_command, trajectory_writer,
    TrajectoryCommand, vector3_from_rate_command)
from aff_common.ros.domain import DomainLease
from aff_common.ros.qos import DATA_QOS
from aff_common.state import VehicleState

_FIELDS = ('position_ned', 'velocity_ned', 'quaternion', 'rates_frd')


def _bits(state):
    """Return the state's numbers as bytes (so -0.0 differs from 0.0 and NaN equals NaN)."""
    return None if state is None else b''.join(getattr(state, f).tobytes() for f in _FIELDS)


def _odometry(rng, frame, child, special):
    state = VehicleState([rng.uniform(-500, 500) for _ in range(3)],
                         [rng.uniform(-30, 30) for _ in range(3)],
                         frames.quat_from_euler(*(rng.uniform(-3, 3) for _ in range(3))),
                         [rng.uniform(-1, 1) for _ in range(3)])
    msg = odometry_from_state(rng.randrange(0, 10**12), child, state)
    msg.header.frame_id = frame
    msg.pose.covariance = [rng.random() for _ in range(36)]
    if special is not None:  # one field NaN, Inf, a signed zero or a degenerate quaternion
        field, value = special
        obj, name = field.rsplit('.', 1)
        setattr(eval('msg.' + obj), name, value)  # noqa: S307 (a test's own field names)
    return msg


_SPECIALS = [None, ('pose.pose.position.x', math.nan), ('twist.twist.angular.z', math.inf),
             ('pose.pose.position.z', -0.0), ('twist.twist.linear.y', 0.0),
             ('pose.pose.orientation.w', -math.inf), ('pose.pose.orientation.x', 0.0)]


@pytest.mark.parametrize('special', _SPECIALS)
def test_state_from_odometry_cdr_is_bit_identical_to_the_object_path(special):
    rng = random.Random(7)
    for frame_len in range(0, 9):  # every string length moves the doubles' alignment
        for child_len in (0, 1, 3, 18, 19):
            msg = _odometry(rng, 'm' * frame_len, 'c' * child_len, special)
            data = serialize_message(msg)
            assert stamp_ns_from_cdr(data) == stamp_to_ns(msg.header.stamp)
            expected = state_from_odometry(msg)
            assert _bits(state_from_odometry_cdr(data)) == _bits(expected)
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            v, w = msg.twist.twist.linear, msg.twist.twist.angular
            sent = (p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z, w.x, w.y, w.z)
            assert np.array(odometry_values_cdr(data)).tobytes() == np.array(sent).tobytes()
            if special is not None and not math.isfinite(special[1]):
                assert expected is None  # NaN/Inf still rejected


def test_state_from_odometry_cdr_reads_big_endian_through_rclpy():
    msg = _odometry(random.Random(3), 'map', 'follower/base_link', None)
    data = bytearray(serialize_message(msg))
    assert data[:2] == b'\x00\x01'
    # A big-endian buffer is deserialised by rclpy: here a corrupt one must not be misread.
    data[1] = 0
    with pytest.raises(Exception):  # noqa: B017 (rclpy raises its own error types)
        state_from_odometry_cdr(bytes(data))


def _random_state(rng):
    return VehicleState([rng.uniform(-500, 500) for _ in range(3)],
                        [rng.uniform(-30, 30) for _ in range(3)],
                        frames.quat_from_euler(*(rng.uniform(-3, 3) for _ in range(3))),
                        [rng.choice((rng.uniform(-1, 1), -0.0, math.nan)) for _ in range(3)])


@pytest.mark.parametrize('child', ['', 'c', 'follower/base_link', 'leader/base_link'])
def test_the_odometry_writer_gives_the_bytes_of_the_message(child):
    rng = random.Random(11)
    write = odometry_writer(child)
    for _ in range(50):
        t_ns, state = rng.randrange(0, 10**12), _random_state(rng)
        assert write(t_ns, state) == serialized_as_sent(odometry_from_state(t_ns, child, state))


def test_the_other_writers_give_the_bytes_of_their_messages():
    rng = random.Random(12)
    trajectory, point, clock = trajectory_writer(), point_writer(), clock_writer()
    joints = {frame: joint_state_writer(frame) for frame in ('', 'map', 'follower/base_link')}
    for k in range(50):
        t_ns = rng.randrange(0, 10**12)
        command = TrajectoryCommand(*([rng.uniform(-99, 99) for _ in range(3)] for _ in range(3)),
                                    rng.uniform(-4, 4))
        assert trajectory(t_ns, command) == serialized_as_sent(
            trajectory_from_command(t_ns, command))
        relative = None if k % 5 == 0 else [rng.uniform(-50, 50), -0.0, rng.uniform(-9, 9)]
        assert point(t_ns, relative) == serialized_as_sent(
            point_from_relative_position(t_ns, relative))
        assert clock(t_ns) == serialized_as_sent(Clock(clock=ns_to_stamp(t_ns)))
        names = ('a', 'bb', 'ccc', 'dddd')[:1 + k % 4]  # a second layout: a second template
        channels = {n: rng.choice((rng.uniform(-5, 5), -0.0, 2, math.inf)) for n in names}
        for frame, write in joints.items():
            assert write(t_ns, channels) == serialized_as_sent(
                joint_state_from_channels(t_ns, channels, frame))


def _same(a, b):
    """Return True if two reader results hold the same bits (arrays, tuples, floats, None)."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if a is None or b is None:
        return a is b
    return np.asarray(a, dtype=float).tobytes() == np.asarray(b, dtype=float).tobytes()


@pytest.mark.filterwarnings('ignore:invalid value encountered in matmul:RuntimeWarning')
def test_the_sensor_readers_of_cdr_give_what_the_object_readers_give():
    rng = random.Random(13)  # (Inf through the frame swaps' products gives NaN: a warning)
    special = (-0.0, math.nan, math.inf, -math.inf)
    for k in range(60):
        t_ns, frame = rng.randrange(0, 10**12), 'b' * (k % 9)  # every alignment of the doubles
        vec = [rng.choice((rng.uniform(-20, 20),) * 3 + special) for _ in range(3)]
        vec2 = [rng.uniform(-3, 3) for _ in range(3)]
        measured = rng.choice((rng.uniform(0.1, 12.0), 1.0 / 3.0, math.inf, -math.inf, math.nan))
        messages = [
            (imu_from_sample(t_ns, frame, vec, vec2, 0.01, 0.002), sample_from_imu,
             imu_sample_from_cdr),
            (imu_from_sample(t_ns, frame, vec2, vec, 0.01, 0.002), sample_from_imu,
             imu_sample_from_cdr),
            (pose_from_gps_position(t_ns, vec, (0.2, 0.2, 0.5)), gps_position_from_pose,
             gps_position_from_pose_cdr),
            (twist_from_gps_velocity(t_ns, vec, 0.01), gps_velocity_from_twist,
             gps_velocity_from_twist_cdr),
            (magnetic_field_from_vector(t_ns, frame, vec, 1e-14), vector_from_magnetic_field,
             vector_from_magnetic_field_cdr),
            (range_from_altimeter(t_ns, frame, measured, 0.01, 0.15, 10.7),
             altimeter_from_range, altimeter_from_range_cdr)]
        for msg, read_object, read_cdr in messages:
            data = serialized_as_sent(msg)
            expected = read_object(deserialize_message(data, type(msg)))  # as received
            assert _same(read_cdr(data), expected)
            stamped = stamped_cdr(read_cdr)(data)
            assert _same(stamped, None if expected is None else (t_ns, expected))


def test_the_altimeter_writer_gives_the_bytes_of_the_message():
    rng = random.Random(14)
    for frame in ('', 'follower/base_link', 'abc'):
        write = altimeter_writer(frame, 0.01, 0.15, 10.7)
        for _ in range(40):  # float32 rounding of arbitrary doubles, and the REP 117 infinities
            t_ns = rng.randrange(0, 10**12)
            measured = rng.choice((rng.uniform(0.0, 12.0), math.inf, -math.inf, math.nan))
            assert write(t_ns, measured) == serialized_as_sent(range_from_altimeter(
                t_ns, frame, measured, 0.01, 0.15, 10.7))


def test_the_covariance_odometry_writer_gives_the_bytes_of_the_message():
    rng = random.Random(15)
    write = odometry_covariance_writer('follower/base_link')
    for k in range(30):
        t_ns, state = rng.randrange(0, 10**12), _random_state(rng)
        covs = [np.array([rng.choice((rng.uniform(-1, 1), -0.0)) for _ in range(36)]).reshape(
            6, 6) for _ in range(2)]
        if k % 5 == 0:
            covs[k % 2] = None  # no covariance: zeros, as the message's default
        assert write(t_ns, (state, *covs)) == serialized_as_sent(odometry_from_state(
            t_ns, 'follower/base_link', state, *covs))


def test_the_rate_command_is_flu_on_the_wire_frd_in_the_core_nan_for_none():
    write = rate_command_writer('follower/base_link')
    msg = vector3_from_rate_command(7, 'follower/base_link', [0.1, -0.2, 0.3])
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (0.1, 0.2, -0.3)  # FRD -> FLU
    assert write(7, [0.1, -0.2, 0.3]) == serialized_as_sent(msg)
    assert rate_command_from_vector3(msg).tolist() == [0.1, -0.2, 0.3]
    none = vector3_from_rate_command(7, 'follower/base_link', None)
    assert math.isnan(none.vector.x) and rate_command_from_vector3(none) is None
    assert write(7, None) == serialized_as_sent(none)


def test_a_writer_refuses_a_template_whose_numbers_it_cannot_find():
    def fill_twice(msg, numbers):  # the same marker in two fields: its place is ambiguous
        msg.point.x = msg.point.y = numbers[0]
    with pytest.raises(ValueError, match='exactly once'):
        CdrWriter(point_from_relative_position(0, None), fill_twice, 1)


def test_serialized_as_sent_is_what_the_middleware_delivers():
    """A message object published through Fast DDS arrives as exactly these bytes."""
    rng = random.Random(13)
    command = TrajectoryCommand([1.0, 2.0, 3.0], [-0.0, 4.0, 5.0], [6.0, 7.0, 8.0], 1.5)
    messages = [odometry_from_state(5, 'follower/base_link', _random_state(rng)),
                trajectory_from_command(6, command),
                point_from_relative_position(7, [1.0, 2.0, 3.0]),
                joint_state_from_channels(8, {'a': 1.0, 'bb': 2.0, 'ccc': 3.0}, 'map'),
                Clock(clock=ns_to_stamp(9))]
    lease = DomainLease()
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    try:
        node = rclpy.create_node('cdr_test', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        received = {}
        pairs = []
        for k, msg in enumerate(messages):
            topic = f'cdr_{k}'
            node.create_subscription(type(msg), topic, lambda data, k=k: received.setdefault(
                k, data), DATA_QOS, raw=True)
            pairs.append((node.create_publisher(type(msg), topic, DATA_QOS), msg))
        for _ in range(200):
            if all(pub.get_subscription_count() for pub, _ in pairs):
                break
            executor.spin_once(timeout_sec=0.05)
        for pub, msg in pairs:
            pub.publish(msg)
        for _ in range(200):
            if len(received) == len(messages):
                break
            executor.spin_once(timeout_sec=0.05)
        assert len(received) == len(messages)
        for k, msg in enumerate(messages):
            assert received[k] == serialized_as_sent(msg), type(msg).__name__
    finally:
        rclpy.try_shutdown(context=context)
        lease.release()


def _command_bits(command):
    if command is None:
        return None
    return b''.join(np.asarray(getattr(command, f), dtype=float).tobytes()
                    for f in ('position_ned', 'velocity_ned', 'accel_ned', 'heading'))


@pytest.mark.filterwarnings('ignore:invalid value encountered in matmul')  # Inf in frames
def test_the_readers_of_the_other_inputs_give_what_the_object_path_gives():
    rng = random.Random(14)
    actuators = ('collective', 'lat', 'lon', 'pedal')
    read_joints, read_any = joint_state_reader(actuators), joint_state_reader()
    read_as_sent = joint_state_reader(finite_only=False)
    for k in range(60):
        special = rng.choice((None, math.nan, math.inf, -0.0))
        numbers = [rng.uniform(-9, 9) for _ in range(13)]
        if special is not None:  # anywhere but the heading, which the builder takes as an angle
            numbers[rng.choice([i for i in range(13) if i != 9])] = special
        command = TrajectoryCommand(numbers[:3], numbers[3:6], numbers[6:9], numbers[9])
        msg = trajectory_from_command(k, command)
        msg.points[0].transforms[0].rotation.w = numbers[10]  # any quaternion, also invalid
        if k % 7 == 0:
            msg.points[0].accelerations = []  # optional fields, as another publisher may send
        if k % 11 == 0:
            msg.joint_names = ['a', 'bc']
        assert _command_bits(command_from_trajectory_cdr(serialized_as_sent(msg))) == \
            _command_bits(command_from_trajectory(msg))

        relative = [numbers[11], numbers[12], special or 1.0]
        point = point_from_relative_position(k, relative)
        expected = relative_position_from_point(point)
        got = relative_position_from_point_cdr(serialized_as_sent(point))
        assert (got is None and expected is None) or got.tobytes() == expected.tobytes()

        names = actuators if k % 3 else actuators[:3] + ('yaw',)  # a wrong layout too
        msg = joint_state_from_channels(k, dict(zip(names, numbers)), 'f' * (k % 5))
        for read, expected_names in ((read_joints, actuators), (read_any, None)):
            got = read(serialized_as_sent(msg))
            expected = channels_from_joint_state(msg, expected_names)
            assert got == expected and (got is None or [math.copysign(1, v) for v in got.values()]
                                        == [math.copysign(1, v) for v in expected.values()])
        got = read_as_sent(serialized_as_sent(msg))  # what a bag holds, NaN and Inf included
        assert list(got) == list(msg.name)
        assert np.array(list(got.values())).tobytes() == np.array(msg.position).tobytes()


def test_a_truncated_message_is_rejected_not_raised():
    command = TrajectoryCommand([1.0, 2.0, 3.0], [0.0] * 3, [0.0] * 3, 0.5)
    for data, read in ((serialized_as_sent(trajectory_from_command(0, command)),
                        command_from_trajectory_cdr),
                       (serialized_as_sent(point_from_relative_position(0, [1.0, 2.0, 3.0])),
                        relative_position_from_point_cdr),
                       (serialized_as_sent(joint_state_from_channels(0, {'a': 1.0})),
                        joint_state_reader())):
        assert read(data) is not None
        assert read(data[:len(data) // 2]) is None
