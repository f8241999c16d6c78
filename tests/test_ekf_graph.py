"""
The ekf navigation in the whole graph: the helicopter flies on the filter's estimate.

``aff-sitl run --plant helicopter --navigation ekf --sensors gtmax`` for 10 s, read back from
the bag: every sensor topic at its rate, each GPS fix stamped with its measurement time and
matching the truth of that time, and the navigation estimate close to the truth with its
covariance filled in.
"""

import os
import sys

import numpy as np
import pytest

from aff_common.frames import quat_multiply, rotvec_from_quat
from aff_common.ros.conversions import (gps_position_from_pose, stamp_to_ns,
                                        state_from_odometry)
from aff_recording.bag import message_counts, read_messages

from conftest import aff_sitl

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tools'))
from compare_bags import compare, payloads  # noqa: E402 (the tool's own comparison)

pytestmark = pytest.mark.graph

TOPICS = ('/follower/odom', '/follower/primary/nav/odom', '/follower/gps/pose')


def test_helicopter_flies_on_the_ekf_with_gtmax_sensors(tmp_path):
    out = tmp_path / 'ekf'
    done = aff_sitl('run', '--plant', 'helicopter', '--navigation', 'ekf', '--sensors',
                    'gtmax', '--duration', '10', '--out', out, '--no-plot')
    assert done.returncode == 0, done.stderr[-3000:]
    counts = message_counts(str(out))
    assert {t: counts[t] for t in ('/follower/imu', '/follower/gps/pose', '/follower/gps/twist',
                                   '/follower/mag', '/follower/altimeter',
                                   '/follower/primary/nav/odom')} == {
        '/follower/imu': 1001, '/follower/gps/pose': 100, '/follower/gps/twist': 100,
        '/follower/mag': 201, '/follower/altimeter': 101, '/follower/primary/nav/odom': 1001}
    truth, nav, fixes = {}, {}, {}
    for topic, _, msg in read_messages(str(out), TOPICS):
        t = stamp_to_ns(msg.header.stamp)
        if topic == '/follower/gps/pose':
            fixes[t] = gps_position_from_pose(msg)
        else:
            (truth if topic == '/follower/odom' else nav)[t] = (state_from_odometry(msg), msg)
    # Fixes measured every 0.1 s, published 50 ms later with their measurement stamps.
    assert sorted(fixes) == [k * 100_000_000 for k in range(100)]
    errors = np.array([fixes[t] - truth[t][0].position_ned for t in fixes])
    assert np.all(np.abs(errors) < 5.0 * np.array([0.38, 0.38, 0.76]))
    assert errors[:, :2].std() == pytest.approx(0.38, rel=0.25)  # 200 samples: within 25 %
    late = [t for t in nav if t >= 2_000_000_000]
    dp = np.array([nav[t][0].position_ned - truth[t][0].position_ned for t in late])
    att = np.array([rotvec_from_quat(quat_multiply(
        truth[t][0].quaternion * [1.0, -1.0, -1.0, -1.0], nav[t][0].quaternion))
        for t in late])
    assert np.sqrt((dp ** 2).mean()) < 0.3  # [m] from 2 s on (the alignment error is 0.5 m)
    assert np.degrees(np.abs(att).max()) < 1.0
    cov = np.array(nav[late[-1]][1].pose.covariance).reshape(6, 6)
    assert 0.0 < cov[0, 0] < 0.3 ** 2 and 0.0 < cov[5, 5] < np.radians(1.0) ** 2


def test_the_ekf_graph_records_the_same_bag_per_node_and_composed(tmp_path):
    """Lockstep with the sensors and the filter: every payload equal in both layouts."""
    bags = {}
    for layout in ('per-node', 'one'):
        out = tmp_path / layout
        done = aff_sitl('run', '--plant', 'helicopter', '--navigation', 'ekf', '--sensors',
                        'degraded', '--duration', '4', '--seed', '3', '--processes', layout,
                        '--out', out, '--no-plot')
        assert done.returncode == 0, done.stderr[-3000:]
        bags[layout] = payloads(str(out), {'/sim/status'})
    assert len(bags['one']['/follower/gps/pose']) == 20  # 5 Hz
    assert compare(bags['per-node'], bags['one']) == []
