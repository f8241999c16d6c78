"""The raw (CDR) readers and the reused messages give exactly what the object path gives."""

import math
import random

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from aff_common import frames
from aff_common.ros.conversions import (joint_state_from_channels, odometry_from_state,
                                        stamp_ns_from_cdr, stamp_to_ns, state_from_odometry,
                                        state_from_odometry_cdr)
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


def test_a_reused_message_serialises_like_a_new_one():
    rng = random.Random(5)
    reused = None
    for k in range(5):
        state = VehicleState([rng.uniform(-9, 9) for _ in range(3)], [k, 0.0, -0.0],
                             frames.quat_from_euler(0.1 * k, 0.0, 1.0), [0.0, 0.1, 0.2])
        reused = odometry_from_state(k * 10_000_000, 'leader/base_link', state, reused)
        fresh = odometry_from_state(k * 10_000_000, 'leader/base_link', state)
        assert serialize_message(reused) == serialize_message(fresh)
    channels = {'a': 1.0, 'b': np.float64(-0.0), 'c': 3}
    msg = joint_state_from_channels(7, channels, 'map', None)
    again = joint_state_from_channels(7, channels, 'map', msg)
    assert again is msg and list(msg.position) == [1.0, -0.0, 3.0]
    assert math.copysign(1.0, msg.position[1]) == -1.0
