"""
The navigation EKF against its own claims, on a closed-form helicopter trajectory.

The trajectory: a level turn on a 50 m circle at 5 m/s (coordinated roll, heading along the
track) with a 2 m, 0.3 rad/s climb-and-descent oscillation and a 0.05 rad pitch oscillation,
at 5 m above the ground (in the sonar's range). The sensors are emulated from it by
:class:`aff_sensors.nav_sensors.SensorSuite` at 100 Hz, as the sensors node does.

Chi-square bounds: the 99 % two-sided interval of a chi-square variable with k degrees of
freedom, by the Wilson-Hilferty approximation (within 0.1 % of the exact quantiles at the
k >= 100 used here). Over N seeds the mean NEES at one time is chi^2(15 N) / N; the mean
NIS of M updates of m dimensions is chi^2(m M) / M.
"""

import math

import numpy as np
import pytest

from aff_common.config import ConfigError
from aff_common.frames import quat_from_euler
from aff_common.state import VehicleState
from aff_common.units import G0
from aff_sensors.ekf import EkfParams, EkfTick, NavFilter
from aff_sensors.nav_sensors import GpsFix, ImuSample, sensor_params, SensorsTick, SensorSuite

DT = 0.01
RADIUS, OMEGA = 50.0, 0.1  # [m], [rad/s]
Z99 = 2.5758


def chi2_interval(k, z=Z99):
    """Return the (low, high) two-sided quantiles of chi^2(k) (Wilson-Hilferty)."""
    c = 2.0 / (9.0 * k)
    return tuple(k * (1.0 - c + s * z * math.sqrt(c)) ** 3 for s in (-1.0, 1.0))


def truth_at(t):
    """Return the trajectory's VehicleState at t [s] (rates unused: the IMU differences)."""
    p = np.array([RADIUS * math.sin(OMEGA * t), RADIUS * (1.0 - math.cos(OMEGA * t)),
                  -5.0 - 2.0 * math.sin(0.3 * t)])
    v = np.array([RADIUS * OMEGA * math.cos(OMEGA * t), RADIUS * OMEGA * math.sin(OMEGA * t),
                  -0.6 * math.cos(0.3 * t)])
    roll = math.atan(RADIUS * OMEGA ** 2 / G0)
    q = quat_from_euler(roll, 0.05 * math.sin(0.2 * t), OMEGA * t)
    return VehicleState(p, v, q, [0.0, 0.0, OMEGA])


def make_filter(sensors, params, seed, attitude_error=None, position_error=None):
    """Return a filter whose initial error is drawn from its P0 (or the errors given)."""
    x0 = truth_at(0.0)
    f = NavFilter(sensors, params, DT, x0.position_ned, x0.velocity_ned, x0.quaternion)
    e = np.random.default_rng(1000 + seed).standard_normal(9) * np.sqrt(
        np.diag(f.covariance)[:9])
    if attitude_error is not None:
        e[6:9] = attitude_error
    if position_error is not None:
        e[0:3] = position_error
    f.apply_error(-e)
    return f


def fly(seed, duration, preset='gtmax', params=EkfParams(), outage=(), record=False, **init):
    """
    Fly the trajectory; return (errors (n, 15), covariance diagonals (n, 15), NEES (n,), f).

    ``outage`` is (start, end) [s]: GPS fixes measured in it are dropped.
    """
    sensors = sensor_params(preset)
    suite = SensorSuite(sensors, seed, DT)
    f = make_filter(sensors, params, seed, **init)
    f.record_innovations = record
    n = round(duration / DT) + 1
    errors, sigmas, nees = np.empty((n, 15)), np.empty((n, 15)), np.empty(n)
    for k in range(n):
        t = k * DT
        truth = truth_at(t)
        r = suite.step(t, truth)
        gps = r.gps
        if gps is not None and outage and outage[0] <= gps.t < outage[1]:
            gps = None
        f.step(r.imu, gps, r.mag_frd, r.altimeter_range)
        dx = f.error_state(truth.position_ned, truth.velocity_ned, truth.quaternion,
                           suite.accel_bias, suite.gyro_bias)
        errors[k], sigmas[k] = dx, np.sqrt(np.diag(f.covariance))
        nees[k] = dx @ np.linalg.solve(f.covariance, dx)
    return errors, sigmas, nees, f, suite


def test_ideal_imu_dead_reckons_the_trajectory():
    """Without aiding, the ideal IMU of the truth integrates back to the truth."""
    sensors = sensor_params('ideal')
    suite = SensorSuite(sensors, 0, DT)
    x0 = truth_at(0.0)
    f = NavFilter(sensors, EkfParams(), DT, x0.position_ned, x0.velocity_ned, x0.quaternion)
    for k in range(round(60.0 / DT) + 1):
        truth = truth_at(k * DT)
        f.step(suite.step(k * DT, truth).imu)
    dx = f.error_state(truth.position_ned, truth.velocity_ned, truth.quaternion,
                       np.zeros(3), np.zeros(3))
    assert np.abs(dx[0:3]).max() < 2e-3  # [m] after 60 s: only the trapezoid's O(dt^2)
    assert np.abs(dx[3:6]).max() < 1e-4
    assert np.abs(dx[6:9]).max() < 1e-9


def test_nees_and_nis_are_consistent_over_seeds():
    seeds, duration = range(12), 30.0
    runs = [fly(s, duration, record=True) for s in seeds]
    nees = np.array([r[2] for r in runs])
    low, high = (b / len(seeds) for b in chi2_interval(15 * len(seeds)))
    for t in (5.0, 10.0, 20.0, 30.0):
        mean = nees[:, round(t / DT)].mean()
        assert low < mean < high, (t, mean, low, high)
    for kind, dof in (('gps', 6), ('mag', 3), ('altimeter', 1)):
        values = [v for r in runs for k, v, _ in r[3].innovations if k == kind]
        m = len(values)
        lo, hi = (b / m for b in chi2_interval(dof * m))
        assert lo < np.mean(values) < hi, (kind, np.mean(values), lo, hi)


def test_converges_from_a_10_deg_attitude_and_20_m_position_error():
    params = EkfParams(initial_position_std=20.0, initial_attitude_std=0.2)
    att = np.radians([3.0, -4.0, 10.0])  # 10 deg in heading, 5 deg of tilt
    errors, sigmas, nees, _, _ = fly(3, 30.0, params=params, attitude_error=att,
                                     position_error=[20.0, -20.0, 5.0])
    assert np.linalg.norm(errors[0, 0:3]) > 28.0
    k = round(20.0 / DT)
    assert np.abs(errors[k:, 0:3]).max() < 1.0  # [m] from 20 s on
    assert np.degrees(np.abs(errors[k:, 6:9]).max()) < 0.5
    assert np.all(np.abs(errors[k:, :9]) < 4.0 * sigmas[k:, :9])
    assert nees[-1] < chi2_interval(15)[1]


@pytest.mark.parametrize('seed', [4, 5])
def test_bias_estimates_converge_to_the_simulated_biases(seed):
    errors, sigmas, _, f, suite = fly(seed, 60.0)
    sensors = sensor_params('gtmax')
    assert np.abs(suite.accel_bias).max() > 0.02 and np.abs(suite.gyro_bias).max() > 1e-3
    ba_err, bg_err = errors[-1, 9:12], errors[-1, 12:15]
    assert np.all(np.abs(ba_err) < 3.0 * sigmas[-1, 9:12])
    assert np.all(np.abs(bg_err) < 3.0 * sigmas[-1, 12:15])
    assert np.all(sigmas[-1, 9:12] < 0.1 * sensors.accel_bias_std)
    assert np.all(sigmas[-1, 12:15] < 0.1 * sensors.gyro_bias_std)
    assert np.abs(ba_err).max() < 0.01  # [m/s^2], of biases up to 0.15
    assert np.abs(bg_err).max() < 2e-4  # [rad/s], of biases up to 5e-3
    np.testing.assert_allclose(f.accel_bias, suite.accel_bias, atol=0.01)


def test_a_10_s_gps_outage_grows_the_position_error_within_the_bias_and_tilt_bound():
    """
    Keep the horizontal position error within the outage bound.

    Without GPS, the horizontal position error grows from its start as at most
    ``dp0 + dv0 t + 0.5 (b_a + g dtheta) t^2 + N_a t^1.5 / sqrt(3)``, each term the
    filter's 3-sigma at the outage's start (b_a the horizontal accel-bias, dtheta the tilt
    uncertainty, N_a the accelerometer's white noise density).
    """
    start, length = 30.0, 10.0
    errors, sigmas, _, _, _ = fly(6, start + length + 0.1, outage=(start, start + length))
    sensors = sensor_params('gtmax')
    k0, k1 = round(start / DT), round((start + length) / DT)
    s0 = 3.0 * sigmas[k0]
    tau = np.arange(k1 - k0 + 1) * DT
    bound = (s0[0:2].max() + s0[3:5].max() * tau + 0.5 * (
        s0[9:11].max() + G0 * s0[6:8].max()) * tau ** 2
        + 3.0 * sensors.accel_noise_density * tau ** 1.5 / math.sqrt(3.0))
    horizontal = np.linalg.norm(errors[k0:k1 + 1, 0:2], axis=1)
    assert np.all(horizontal <= math.sqrt(2.0) * bound)
    assert bound[-1] < 3.0  # [m]: what the gtmax set promises after 10 s
    # The filter knows it is coasting: its horizontal sigma grows, within the same bound.
    assert sigmas[k1, 0] > 3.0 * sigmas[k0, 0]
    assert 3.0 * sigmas[k1, 0:2].max() <= bound[-1]
    assert np.all(np.abs(errors[k1, 0:2]) < 3.0 * sigmas[k1, 0:2])
    # And the first fixes after the outage pull it back.
    assert horizontal[-1] > 0.3 and np.linalg.norm(errors[-1, 0:2]) < 0.6 * horizontal[-1]


def test_a_late_fix_fused_by_replay_equals_the_fix_fused_on_time():
    sensors = sensor_params('gtmax')
    on_time = sensor_params('gtmax', {'gps_latency_ticks': 0})
    suite_late, suite_now = SensorSuite(sensors, 7, DT), SensorSuite(on_time, 7, DT)
    late = make_filter(sensors, EkfParams(), 7)
    now = make_filter(sensors, EkfParams(), 7)
    for k in range(round(3.0 / DT) + 1):
        truth = truth_at(k * DT)
        a, b = suite_late.step(k * DT, truth), suite_now.step(k * DT, truth)
        if a.gps is not None:
            assert a.gps.t == pytest.approx(k * DT - 0.05)
        late.step(a.imu, a.gps, a.mag_frd, a.altimeter_range)
        now.step(b.imu, b.gps, b.mag_frd, b.altimeter_range)
        if a.gps is not None:  # both have fused the same fixes now
            np.testing.assert_allclose(late.position_ned, now.position_ned, atol=1e-9)
            np.testing.assert_allclose(late.covariance, now.covariance, atol=1e-12)
    assert late.late_fixes_dropped == 0


def test_a_fix_older_than_the_history_is_dropped_and_counted():
    sensors = sensor_params('gtmax', {'gps_latency_ticks': 30})
    suite = SensorSuite(sensors, 8, DT)
    f = make_filter(sensors, EkfParams(history_ticks=20), 8)
    for k in range(100):
        r = suite.step(k * DT, truth_at(k * DT))
        f.step(r.imu, r.gps, r.mag_frd, r.altimeter_range)
    assert f.late_fixes_dropped == 7  # fixes of ticks 0, 10, ..., 60 published at 30..90
    with pytest.raises(ConfigError, match='history_ticks'):
        EkfParams.from_config({'history_ticks': -1})
    with pytest.raises(ConfigError, match="'gain'"):
        EkfParams.from_config({'gain': 1.0})


def test_a_long_step_integrates_over_its_length_and_a_step_back_is_refused():
    sensors = sensor_params('ideal')
    f = NavFilter(sensors, EkfParams(), DT, np.zeros(3), [1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    level = np.array([0.0, 0.0, -G0])
    f.step(ImuSample(0.0, level, np.zeros(3)))
    f.covariance = np.zeros((15, 15))  # what the step adds is then its process noise alone
    f.step(ImuSample(0.03, level, np.zeros(3)))  # three ticks' length
    np.testing.assert_allclose(f.position_ned, [0.03, 0.0, 0.0], atol=1e-12)
    # The velocity noise of 3 ticks at the filter's floor density, 1e-4 m/s^2/sqrt(Hz).
    assert f.covariance[3, 3] == pytest.approx(3 * 1e-4 ** 2 * DT, rel=1e-9)
    with pytest.raises(ValueError, match='does not follow'):
        f.step(ImuSample(0.03, level, np.zeros(3)))


def test_the_node_ticks_align_once_and_fuse_each_stamped_sample_once():
    # The sensors tick's samples, held as the EKF's 'latest' inputs would hold them: the
    # EKF tick fuses each stamp once and a fix only when pose and twist have one stamp.
    sensors = sensor_params('gtmax')
    source = SensorsTick(sensors, 3, DT)
    tick = EkfTick(sensors, EkfParams(), 4, DT)
    assert source.tick(0, None) == {} and tick.counters() == {'late_gps_fixes_dropped': 0}
    core = None
    held = {}
    for k in range(60):
        t_ns = k * 10_000_000
        out = source.tick(t_ns, truth_at(k * DT))
        latency = sensors.gps_latency_ticks * 10_000_000
        for name, stamp in (('gps_pose', t_ns - latency), ('gps_twist', t_ns - latency),
                            ('mag', t_ns), ('altimeter', t_ns)):
            if name in out:
                held[name] = (stamp, out[name])
        if k == 25:  # a pose and a twist of different stamps: no fix
            held['gps_twist'] = (held['gps_twist'][0] + 1, held['gps_twist'][1])
        nav = tick.tick(t_ns, (t_ns, out['imu']), held.get('gps_pose'), held.get('gps_twist'),
                        held.get('mag'), held.get('altimeter'), truth_at(k * DT))['nav']
        if core is None:
            x0 = truth_at(0.0)
            core = NavFilter(sensors, EkfParams(), DT, x0.position_ned, x0.velocity_ned,
                             x0.quaternion)
            core.draw_alignment_error(np.random.default_rng(4))
        fix = None
        if 'gps_pose' in out and k != 25:
            fix = GpsFix((t_ns - latency) / 1e9, out['gps_pose'], out['gps_twist'])
        core.step(ImuSample(k * DT, *out['imu']), fix, out.get('mag'), out.get('altimeter'))
        np.testing.assert_array_equal(nav[0].position_ned, core.position_ned)
        assert nav[1].shape == nav[2].shape == (6, 6)
