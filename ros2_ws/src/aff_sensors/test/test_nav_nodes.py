"""
The sensors node and the EKF node in-process (own context and domain), in lockstep.

Each publishes exactly what its core computes from the same inputs (the messages' values,
bit for bit; the altimeter's float32), keeps the lockstep stamps (a GPS fix stamped with its
measurement time, published its latency later), and rejects NaN inputs without stopping.
"""

import math

from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from sensor_msgs.msg import Imu, MagneticField, Range

from aff_common.frames import quat_from_euler
from aff_common.ros.conversions import (altimeter_from_range, gps_position_from_pose,
                                        gps_velocity_from_twist, imu_from_sample,
                                        magnetic_field_from_vector, odometry_from_state,
                                        pose_from_gps_position, range_from_altimeter,
                                        sample_from_imu, stamp_to_ns, state_from_odometry,
                                        twist_from_gps_velocity, vector_from_magnetic_field)
from aff_common.ros.qos import DATA_QOS
from aff_common.ros.testing import NodeHarness
from aff_common.state import VehicleState
from aff_sensors.ekf import EkfParams, NavFilter
from aff_sensors.ekf_node import EkfNode
from aff_sensors.nav_sensors import GpsFix, ImuSample, sensor_params, SensorSuite
from aff_sensors.sensors_node import SensorsNode

TICK = 10_000_000  # 100 Hz [ns]
DT = TICK / 1e9
N = 80
SENSOR_TOPICS = {'imu': Imu, 'gps/pose': PoseWithCovarianceStamped,
                 'gps/twist': TwistWithCovarianceStamped, 'mag': MagneticField,
                 'altimeter': Range}


def odom(k):
    """Return the plant's truth message of tick k: a climbing, accelerating, rolling turn."""
    t = k * DT
    state = VehicleState([5.0 * t, 0.5 * t * t, -4.0 - 0.2 * t], [5.0, t, -0.2],
                         quat_from_euler(0.1 * t, 0.02, 0.3 * t), [0.1, 0.0, 0.3])
    return odometry_from_state(k * TICK, 'follower/base_link', state)


def truth(k):
    """Return the plant's truth at tick k as the node sees it (through the message)."""
    return state_from_odometry(odom(k))


class Harness(NodeHarness):
    """A node under test and a peer that publishes its inputs and collects its outputs."""

    def __init__(self, node_class, params, inputs, outputs):
        super().__init__(node_class, params, 'nav_test_peer')
        self.pubs = {t: self.peer.create_publisher(kind, '/follower/' + t, DATA_QOS)
                     for t, kind in inputs.items()}
        self.got = {t: [] for t in outputs}
        for t, kind in outputs.items():
            self.peer.create_subscription(kind, '/follower/' + t, self.got[t].append, DATA_QOS)
        self.spin_until(lambda: all(p.get_subscription_count() == 1 for p in self.pubs.values())
                        and all(p.get_subscription_count() >= 1
                                for p in self.node._outputs.values()))


@pytest.fixture
def sensors_node():
    h = Harness(SensorsNode, {'preset': 'gtmax', 'seed': 5}, {'odom': Odometry},
                SENSOR_TOPICS)
    yield h
    h.close()


def test_sensors_node_publishes_the_core_samples_with_lockstep_stamps(sensors_node):
    h = sensors_node
    for k in range(N):
        h.pubs['odom'].publish(odom(k))
    h.spin_until(lambda: len(h.got['imu']) == N)
    suite = SensorSuite(sensor_params('gtmax'), 5, DT)
    expected = [suite.step(k * DT, truth(k)) for k in range(N)]
    assert [stamp_to_ns(m.header.stamp) for m in h.got['imu']] == [k * TICK for k in range(N)]
    for m, r in zip(h.got['imu'], expected):
        force, rate = sample_from_imu(m)
        np.testing.assert_array_equal(force, r.imu.specific_force_frd)
        np.testing.assert_array_equal(rate, r.imu.rate_frd)
        assert m.header.frame_id == 'follower/base_link' and m.orientation_covariance[0] == -1
    fixes = [r.gps for r in expected if r.gps is not None]
    assert len(fixes) == 8  # measured at ticks 0, 10, ..., 70, published at 5, ..., 75
    h.spin_until(lambda: len(h.got['gps/twist']) == len(h.got['gps/pose']) == 8)
    assert [stamp_to_ns(m.header.stamp) for m in h.got['gps/pose']] == [
        k * 10 * TICK for k in range(8)]  # the measurement times, 50 ms before publication
    for pose, twist, fix in zip(h.got['gps/pose'], h.got['gps/twist'], fixes):
        np.testing.assert_array_equal(gps_position_from_pose(pose), fix.position_ned)
        np.testing.assert_array_equal(gps_velocity_from_twist(twist), fix.velocity_ned)
        assert pose.header.frame_id == 'map'
        assert pose.pose.covariance[0] == pytest.approx((0.45 / 1.1774) ** 2)
    mags = [r.mag_frd for r in expected if r.mag_frd is not None]
    assert len(h.got['mag']) == len(mags) == 16
    for m, v in zip(h.got['mag'], mags):
        np.testing.assert_array_equal(vector_from_magnetic_field(m), v)
    ranges = [r.altimeter_range for r in expected if r.altimeter_range is not None]
    assert [altimeter_from_range(m) for m in h.got['altimeter']] == [
        float(np.float32(v)) for v in ranges]
    # A NaN truth is rejected and counted; the tick is still published (the last truth).
    bad = odom(N)
    bad.pose.pose.position.x = math.nan
    h.pubs['odom'].publish(bad)
    h.spin_until(lambda: len(h.got['imu']) == N + 1)
    assert sum(h.node.rejected.values()) == 1


@pytest.fixture
def ekf_node():
    inputs = dict(SENSOR_TOPICS, odom=Odometry)
    h = Harness(EkfNode, {'sensors.preset': 'gtmax', 'seed': 4}, inputs, {'nav/odom': Odometry})
    yield h
    h.close()


def test_ekf_node_publishes_the_core_filter_estimate(ekf_node):
    h = ekf_node
    prm = sensor_params('gtmax')
    suite = SensorSuite(prm, 9, DT)
    core = NavFilter(prm, EkfParams(), DT, truth(0).position_ned, truth(0).velocity_ned,
                     truth(0).quaternion)
    core.draw_alignment_error(np.random.default_rng(4))
    estimates = []
    for k in range(N):
        t_ns, r = k * TICK, suite.step(k * DT, truth(k))
        imu = imu_from_sample(t_ns, 'b', r.imu.specific_force_frd, r.imu.rate_frd, 1e-4, 1e-6)
        if k == 30:
            imu.angular_velocity.x = math.nan  # rejected: the node flies on the last sample
        h.pubs['imu'].publish(imu)
        h.pubs['odom'].publish(odom(k))
        fix = alt = None
        if r.gps is not None:
            stamp = round(r.gps.t / DT) * TICK
            h.pubs['gps/pose'].publish(pose_from_gps_position(stamp, r.gps.position_ned,
                                                              (0.1, 0.1, 0.4)))
            h.pubs['gps/twist'].publish(twist_from_gps_velocity(stamp, r.gps.velocity_ned,
                                                                0.001))
            fix = GpsFix(stamp / 1e9, r.gps.position_ned, r.gps.velocity_ned)
        if r.mag_frd is not None:
            h.pubs['mag'].publish(magnetic_field_from_vector(t_ns, 'b', r.mag_frd, 1e-14))
        if r.altimeter_range is not None:
            h.pubs['altimeter'].publish(range_from_altimeter(t_ns, 'b', r.altimeter_range,
                                                             0.0025, 0.15, 10.7))
            alt = float(np.float32(r.altimeter_range))
        sample = r.imu if k != 30 else ImuSample(k * DT, estimates[-1][0].specific_force_frd,
                                                 estimates[-1][0].rate_frd)
        core.step(ImuSample(k * DT, sample.specific_force_frd, sample.rate_frd), fix,
                  r.mag_frd, alt)
        estimates.append((sample, core.position_ned, core.velocity_ned, core.quaternion,
                          np.sqrt(core.covariance[0, 0])))
    h.spin_until(lambda: len(h.got['nav/odom']) == N)
    assert [stamp_to_ns(m.header.stamp) for m in h.got['nav/odom']] == [
        k * TICK for k in range(N)]
    for msg, (_, p, v, q, sigma_n) in zip(h.got['nav/odom'], estimates):
        state = state_from_odometry(msg)
        np.testing.assert_allclose(state.position_ned, p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(state.velocity_ned, v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.abs(state.quaternion @ q), 1.0, atol=1e-12)
        assert msg.pose.covariance[7] == pytest.approx(sigma_n ** 2, rel=1e-12)  # ENU y = N
        assert msg.twist.covariance[35] > 0.0
    assert sum(h.node.rejected.values()) == 1
    assert h.node.tick.filter.late_fixes_dropped == 0
    # The estimate followed the truth from its alignment error (the fixes pulled it in).
    assert np.linalg.norm(estimates[-1][1] - truth(N - 1).position_ned) < 1.0


def test_node_parameters_are_validated_before_anything_starts():
    from aff_common.config import ConfigError
    from aff_sensors import ekf_node, sensors_node
    with pytest.raises(ConfigError, match='preset'):
        sensors_node.build({'preset': 'radar'})
    with pytest.raises(ConfigError, match='ekf.sensors.gps_velocity_std'):
        ekf_node.build({'sensors.gps_velocity_std': -1.0})
    with pytest.raises(ConfigError, match='initial_attitude_std'):
        ekf_node.build({'initial_attitude_std': 0.0})
    sensors, params, seed = ekf_node.build({'sensors.preset': 'degraded', 'seed': 8})
    assert sensors.gps_rate_hz == 5.0 and params == EkfParams() and seed == 8
