"""The summary's navigation error: nav/odom against the truth odom, read from a bag."""

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from aff_common.frames import quat_from_euler
from aff_common.ros.conversions import odometry_from_state
from aff_common.state import VehicleState
from aff_common.topics import NAV
from aff_recording import bag
from aff_recording.chain_stats import navigation_errors

TICK = 10_000_000


def write_bag(path, n=50, nav_topic=NAV):
    writer = bag.BagWriter(path)
    for topic in ('/follower/odom', nav_topic):
        writer.add_topic(topic, 'nav_msgs/msg/Odometry')
    for k in range(n):
        t = k * 0.01
        truth = VehicleState([10.0 * t, 0.0, -20.0], [10.0, 0.0, 0.0],
                             quat_from_euler(0.1, 0.0, 0.5), [0.0, 0.0, 0.0])
        # The estimate: 0.3 m East and 0.4 m up (0.5 m), 0.1 m/s North, 2 deg of heading
        # on the last ten ticks only.
        heading = 0.5 + (math.radians(2.0) if k >= n - 10 else 0.0)
        nav = VehicleState(truth.position_ned + [0.0, 0.3, -0.4], [10.1, 0.0, 0.0],
                           quat_from_euler(0.1, 0.0, heading), [0.0, 0.0, 0.0])
        writer.write('/follower/odom', serialize_message(
            odometry_from_state(k * TICK, 'follower/base_link', truth)), k * TICK)
        writer.write(nav_topic, serialize_message(
            odometry_from_state(k * TICK, 'follower/base_link', nav)), k * TICK)
    writer.close()


def test_navigation_error_magnitudes(tmp_path):
    write_bag(tmp_path / 'b')
    err = navigation_errors(bag.open_bag(str(tmp_path / 'b')))
    assert err['position_m']['rms'] == pytest.approx(0.5, abs=1e-9)
    assert err['position_m']['max'] == pytest.approx(0.5, abs=1e-9)
    assert err['velocity_mps']['max'] == pytest.approx(0.1, abs=1e-9)
    # 2 deg on 10 of 50 ticks: RMS 2 / sqrt(5) deg.
    assert err['attitude_deg']['max'] == pytest.approx(2.0, abs=1e-9)
    assert err['attitude_deg']['rms'] == pytest.approx(2.0 / np.sqrt(5.0), abs=1e-9)


def test_no_navigation_topic_no_figures(tmp_path):
    write_bag(tmp_path / 'b', nav_topic='/follower/other')
    assert navigation_errors(bag.open_bag(str(tmp_path / 'b'))) is None
