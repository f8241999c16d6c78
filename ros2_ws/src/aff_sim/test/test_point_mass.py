"""Point-mass plant: closed-form lag responses, acceleration and yaw-rate limits, step rules."""

import math

import numpy as np
import pytest

from aff_common import compiled
from aff_common.config import ConfigError
from aff_sim import point_mass
from aff_sim.point_mass import FIDELITY, PointMassParams, PointMassPlant


def run(plant, v_cmd, psi_cmd, dt, n):
    """Step ``n`` times and return the (time, velocity, heading) history after each step."""
    out = []
    for k in range(n):
        plant.step(v_cmd, psi_cmd, dt)
        out.append(((k + 1) * dt, plant.velocity_ned[:2].copy(), plant.heading))
    return out


def test_unsaturated_velocity_is_the_first_order_closed_form():
    prm = PointMassParams()                      # tau 2 s, 3 m/s^2: 1 m/s of error is linear
    plant = PointMassPlant(prm, (5.0, -3.0, 0.0), 0.0)
    v_cmd = np.array([0.8, -0.6])
    for t, v, _ in run(plant, v_cmd, 0.0, 0.02, 300):
        decay = math.exp(-t / prm.velocity_time_constant)
        np.testing.assert_allclose(v, v_cmd * (1 - decay), rtol=1e-6)
    tau, t = prm.velocity_time_constant, 6.0
    expected_p = np.array([5.0, -3.0]) + v_cmd * (t - tau * (1 - math.exp(-t / tau)))
    np.testing.assert_allclose(plant.position_ned[:2], expected_p, rtol=1e-6)
    assert plant.position_ned[2] == -prm.altitude and plant.velocity_ned[2] == 0.0
    # Acceleration reported = (v_cmd - v) / tau.
    np.testing.assert_allclose(plant.accel_ned[:2], (v_cmd - plant.velocity_ned[:2]) / tau)


def test_unsaturated_heading_is_the_first_order_closed_form():
    prm = PointMassParams()
    plant = PointMassPlant(prm, (0.0, 0.0), 1.0)
    for t, _, psi in run(plant, [0.0, 0.0], 1.2, 0.01, 200):
        expected = 1.2 - 0.2 * math.exp(-t / prm.heading_time_constant)
        assert psi == pytest.approx(expected, rel=1e-6)


def test_acceleration_limit_then_exponential_tail():
    prm = PointMassParams()
    plant = PointMassPlant(prm, (0.0, 0.0), 0.0)
    hist = run(plant, [0.0, 30.0], 0.0, 0.02, 600)
    speeds = np.array([v[1] for _, v, _ in hist])
    dv = np.diff(np.concatenate([[0.0], speeds]))
    assert np.max(dv) <= prm.max_accel * 0.02 * (1 + 1e-12)
    # Saturated at 3 m/s^2 until the error is tau * a_max = 6 m/s, i.e. until t = 8 s.
    assert speeds[49] == pytest.approx(3.0 * 1.0)             # t = 1 s
    assert speeds[399] == pytest.approx(24.0)                # t = 8 s
    assert speeds[599] == pytest.approx(30.0 - 6.0 * math.exp(-2.0))   # t = 12 s
    # Distance: 1/2 a t^2 = 96 m at 8 s, then the linear-lag integral.
    assert plant.position_ned[1] == pytest.approx(96.0 + 30.0 * 4 - 6.0 * 2 * (1 - math.exp(-2)))


def test_yaw_rate_limit_and_shortest_way_round():
    prm = PointMassParams()
    plant = PointMassPlant(prm, (0.0, 0.0), 0.0)
    hist = run(plant, [0.0, 0.0], math.pi / 2, 0.02, 100)
    psi = np.array([0.0] + [p for _, _, p in hist])
    assert np.max(np.diff(psi)) <= prm.max_yaw_rate * 0.02 * (1 + 1e-12)
    assert psi[50] == pytest.approx(prm.max_yaw_rate * 1.0)   # still saturated at t = 1 s
    assert plant.yaw_rate == pytest.approx(prm.max_yaw_rate)
    # From 170 deg to -170 deg the short way is +20 deg, through 180 deg.
    plant = PointMassPlant(prm, (0.0, 0.0), math.radians(170.0))
    plant.step([0.0, 0.0], math.radians(-170.0), 0.1)        # 20 deg > knee 15 deg: saturated
    assert plant.yaw_rate == pytest.approx(prm.max_yaw_rate)
    assert plant.heading == pytest.approx(math.radians(170.0) + prm.max_yaw_rate * 0.1)
    plant.step([0.0, 0.0], math.radians(-170.0), 10.0)
    assert plant.heading == pytest.approx(math.radians(-170.0))


def test_result_does_not_depend_on_the_exchange_step():
    prm = PointMassParams()
    a, b = PointMassPlant(prm, (1.0, 2.0), 0.5), PointMassPlant(prm, (1.0, 2.0), 0.5)
    a.step([12.0, -4.0], -2.0, 2.0)
    for _ in range(100):
        b.step([12.0, -4.0], -2.0, 0.02)
    np.testing.assert_allclose(a.position_ned, b.position_ned, rtol=1e-12)
    np.testing.assert_allclose(a.velocity_ned, b.velocity_ned, rtol=1e-12)
    assert a.heading == pytest.approx(b.heading, abs=1e-12)


@pytest.mark.parametrize('dt', [0.003, 0.0, -0.002, 0.001, math.nan, math.inf])
def test_dt_must_be_a_whole_number_of_substeps(dt):
    plant = PointMassPlant(PointMassParams(), (0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match='substep'):
        plant.step([1.0, 0.0], 0.0, dt)
    np.testing.assert_array_equal(plant.velocity_ned, 0.0)


def test_usual_exchange_steps_are_accepted():
    plant = PointMassPlant(PointMassParams(), (0.0, 0.0), 0.0)
    assert [plant.substeps(dt) for dt in (0.002, 0.01, 0.02, 0.1, 0.3)] == [1, 5, 10, 50, 150]


@pytest.mark.parametrize('v_cmd, psi_cmd', [([math.nan, 0.0], 0.0), ([0.0, math.inf], 0.0),
                                            ([1.0, 0.0], math.nan)])
def test_non_finite_commands_are_rejected_without_integrating(v_cmd, psi_cmd):
    plant = PointMassPlant(PointMassParams(), (3.0, 4.0), 0.25)
    with pytest.raises(ValueError, match='non-finite'):
        plant.step(v_cmd, psi_cmd, 0.02)
    np.testing.assert_array_equal(plant.position_ned, [3.0, 4.0, -20.0])
    assert plant.heading == 0.25


def test_speed_along_heading():
    plant = PointMassPlant(PointMassParams(), (0.0, 0.0), math.pi / 3, velocity_ne=(2.0, 1.0))
    assert plant.speed_along_heading() == pytest.approx(2.0 * 0.5 + 1.0 * math.sqrt(3) / 2)


def test_params_from_config():
    prm = PointMassParams.from_config({'velocity_time_constant': 1, 'altitude': 30})
    assert (prm.velocity_time_constant, prm.altitude, prm.max_accel) == (1.0, 30.0, 3.0)
    assert FIDELITY == 'point_mass'


@pytest.mark.parametrize('mapping, words', [
    ({'tau': 1.0}, ["'tau'", 'velocity_time_constant']),
    ({'velocity_time_constant': 0.0}, ['velocity_time_constant', '> 0.0']),
    ({'heading_time_constant': -1}, ['heading_time_constant']),
    ({'max_accel': 'fast'}, ['max_accel', 'number']),
    ({'substep': 0}, ['substep']),
    ({'altitude': -5}, ['altitude', '>= 0.0']),
])
def test_params_config_errors(mapping, words):
    with pytest.raises(ConfigError) as err:
        PointMassParams.from_config(mapping)
    for word in words:
        assert word in str(err.value)


def test_compiled_substeps_match_their_python_source_bit_for_bit():
    if not compiled.HYPOT_EXACT:
        pytest.skip('the plant runs its Python source here')
    assert point_mass._STEP is point_mass._integrate
    rng = np.random.default_rng(5)
    saturated = 0
    for _ in range(3000):
        state = (rng.normal(size=4) * [300.0, 300.0, 10.0, 10.0]).tolist()
        psi, psi_cmd = rng.uniform(-4.0, 4.0, 2).tolist()
        v_cmd = (rng.normal(size=2) * rng.choice([0.01, 1.0, 20.0])).tolist()
        if rng.uniform() < 0.05:
            v_cmd = state[2:]              # no velocity error: the unaccelerated branch
        args = (*state, psi, *v_cmd, psi_cmd, int(rng.integers(1, 8)), 0.002, 2.0, 3.0, 0.5,
                0.5236)
        compiled_out = point_mass._integrate(*args)
        python_out = point_mass._integrate.py_func(*args)
        assert np.array(compiled_out).tobytes() == np.array(python_out).tobytes()
        saturated += math.hypot(v_cmd[0] - state[2], v_cmd[1] - state[3]) > 6.0
    assert saturated > 500   # the acceleration limit's branch was flown too
