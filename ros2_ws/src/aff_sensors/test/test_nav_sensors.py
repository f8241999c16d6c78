"""The navigation sensors' emulation: error statistics, rates, latency, ranges, seeds, config."""

import math

import numpy as np
import pytest

from aff_common.config import ConfigError
from aff_common.frames import quat_from_euler, quat_to_dcm
from aff_common.state import VehicleState
from aff_common.units import G0
from aff_sensors.nav_sensors import (imu_truth, SENSOR_PRESETS, sensor_params, SensorParams,
                                     SensorSuite)

DT = 0.01


def hover(t, height=5.0, heading=0.3):
    """Return a vehicle at rest, ``height`` [m] above the ground, banked 0.1 rad."""
    return VehicleState([1.0, 2.0, -height], [0.0, 0.0, 0.0],
                        quat_from_euler(0.1, 0.0, heading), [0.0, 0.0, 0.0])


def run(params, n, seed=0, state=hover):
    suite = SensorSuite(params, seed, DT)
    return suite, [suite.step(k * DT, state(k * DT)) for k in range(n)]


def test_imu_truth_of_a_constant_acceleration_and_rotation():
    q0 = quat_from_euler(0.0, 0.0, 0.0)
    q1 = quat_from_euler(0.0, 0.0, 0.02)  # 2 rad/s of yaw over 10 ms
    force, rate = imu_truth(q0, np.zeros(3), q1, np.array([0.01, 0.0, 0.0]), DT)
    np.testing.assert_allclose(rate, [0.0, 0.0, 2.0], atol=1e-12)
    c_mid = quat_to_dcm(quat_from_euler(0.0, 0.0, 0.01))
    np.testing.assert_allclose(force, c_mid.T @ np.array([1.0, 0.0, -G0]), atol=1e-12)


def test_ideal_sensors_measure_the_truth():
    suite, out = run(sensor_params('ideal'), 50)
    c = quat_to_dcm(hover(0).quaternion)
    for r in out:
        np.testing.assert_allclose(r.imu.specific_force_frd, c.T @ [0.0, 0.0, -G0], atol=1e-12)
        np.testing.assert_allclose(r.imu.rate_frd, 0.0, atol=1e-12)
    fixes = [r.gps for r in out if r.gps is not None]
    assert [f.t for f in fixes] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(fixes[0].position_ned, [1.0, 2.0, -5.0])
    mags = [r.mag_frd for r in out if r.mag_frd is not None]
    assert len(mags) == 10
    np.testing.assert_allclose(mags[0], c.T @ np.array(SensorParams().mag_field_ned))
    ranges = [r.altimeter_range for r in out if r.altimeter_range is not None]
    assert ranges[0] == pytest.approx(5.0 / math.cos(0.1))


def test_noise_and_bias_statistics_match_the_gtmax_figures():
    prm = sensor_params('gtmax')
    suite, out = run(prm, 20000, seed=3)
    force = np.array([r.imu.specific_force_frd for r in out])
    rate = np.array([r.imu.rate_frd for r in out])
    c = quat_to_dcm(hover(0).quaternion)
    # The white noise: differences of consecutive samples (the bias barely moves in 10 ms).
    np.testing.assert_allclose(np.std(np.diff(force, axis=0), axis=0) / math.sqrt(2.0),
                               prm.accel_noise_density / math.sqrt(DT), rtol=0.03)
    np.testing.assert_allclose(np.std(np.diff(rate, axis=0), axis=0) / math.sqrt(2.0),
                               prm.gyro_noise_density / math.sqrt(DT), rtol=0.03)
    # The mean error is the (walked) bias the suite holds, well within the walk's spread.
    walk = prm.accel_bias_walk * math.sqrt(20000 * DT)
    np.testing.assert_allclose(force.mean(axis=0) - c.T @ [0.0, 0.0, -G0], suite.accel_bias,
                               atol=2.0 * walk + 4.0 * prm.accel_noise_density / math.sqrt(
                                   DT * 20000))
    fixes = [r.gps for r in out if r.gps is not None]
    assert len(fixes) == 2000  # 10 Hz over 200 s (the last, of tick 19990, out at 19995)
    assert fixes[0].t == 0.0 and fixes[1].t == pytest.approx(0.1)
    pos = np.array([f.position_ned for f in fixes]) - [1.0, 2.0, -5.0]
    np.testing.assert_allclose(np.std(pos, axis=0), [prm.gps_position_std_h] * 2
                               + [prm.gps_position_std_v], rtol=0.06)
    ranges = np.array([r.altimeter_range for r in out if r.altimeter_range is not None])
    assert np.std(ranges) == pytest.approx(prm.altimeter_noise_std, rel=0.06)


def test_gps_fixes_are_released_after_their_latency():
    prm = sensor_params('ideal', {'gps_latency_ticks': 3, 'gps_rate_hz': 20.0})
    _, out = run(prm, 30)
    ticks = [k for k, r in enumerate(out) if r.gps is not None]
    assert ticks == [3, 8, 13, 18, 23, 28]
    assert [out[k].gps.t for k in ticks] == pytest.approx([(k - 3) * DT for k in ticks])


def test_altimeter_reports_no_return_outside_its_range():
    prm = sensor_params('gtmax')
    _, high = run(prm, 20, state=lambda t: hover(t, height=20.0))
    _, low = run(prm, 20, state=lambda t: hover(t, height=0.05))
    assert {r.altimeter_range for r in high if r.altimeter_range is not None} == {math.inf}
    assert {r.altimeter_range for r in low if r.altimeter_range is not None} == {-math.inf}


def test_seeded_streams_are_independent_per_sensor():
    base = sensor_params('gtmax')
    _, a = run(base, 200, seed=5)
    _, b = run(base, 200, seed=5)
    _, c = run(sensor_params('gtmax', {'mag_noise_std': 1e-6}), 200, seed=5)
    _, d = run(base, 200, seed=6)
    for x, y, z in zip(a, b, c):
        np.testing.assert_array_equal(x.imu.specific_force_frd, y.imu.specific_force_frd)
        np.testing.assert_array_equal(x.imu.specific_force_frd, z.imu.specific_force_frd)
        if x.gps is not None:
            np.testing.assert_array_equal(x.gps.position_ned, z.gps.position_ned)
    assert not np.array_equal(a[0].imu.rate_frd, d[0].imu.rate_frd)


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match='gyro_noise_density'):
        SensorParams.from_config({'gyro_noise_density': -1.0})
    with pytest.raises(ConfigError, match='mag_field_ned'):
        SensorParams.from_config({'mag_field_ned': (1.0, 2.0)})
    with pytest.raises(ConfigError, match='gps_latency_ticks'):
        SensorParams.from_config({'gps_latency_ticks': 1.5})
    with pytest.raises(ConfigError, match='altimeter_max_range'):
        SensorParams.from_config({'altimeter_min_range': 5.0, 'altimeter_max_range': 4.0})
    with pytest.raises(ConfigError, match="'radar'"):
        sensor_params('radar')
    with pytest.raises(ConfigError, match='gps_rate_hz'):
        SensorSuite(sensor_params('ideal', {'gps_rate_hz': 30.0}), 0, DT)
    assert set(SENSOR_PRESETS) == {'ideal', 'gtmax', 'degraded'}
    assert sensor_params('degraded').gps_rate_hz == 5.0
