"""Steady wind and Dryden turbulence of the helicopter model."""

import math

import numpy as np
import pytest

from aff_common.config import ConfigError
from aff_sim.helicopter import (
    DrydenTurbulence, HelicopterModel, isa_density, load_params, POS, trim, VEL, Wind, WindParams,
)


@pytest.fixture(scope='module')
def params():
    return load_params('rmax')


def _rotor_state(tr):
    return np.concatenate([tr.controls, [tr.roll, tr.pitch, tr.a1, tr.b1, tr.thrust_main,
                                         tr.thrust_tail, tr.torque_main, tr.power]])


def test_airspeed_not_ground_speed_sets_the_rotor_state(params):
    calm = HelicopterModel(params)
    # Hovering over the ground in a 6 m/s wind blowing to the South (from the North) is flying
    # at 6 m/s airspeed towards the North.
    windy = HelicopterModel(params, wind=Wind(WindParams(steady_ned=(-6.0, 0.0, 0.0))))
    hover_in_wind = trim(windy, speed=0.0, heading=0.0)
    cruise_calm = trim(calm, speed=6.0, heading=0.0)
    np.testing.assert_allclose(_rotor_state(hover_in_wind), _rotor_state(cruise_calm),
                               rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(hover_in_wind.airspeed_body, cruise_calm.airspeed_body,
                               atol=1e-8)
    # Flying with the wind at its speed is a hover relative to the air.
    tail = HelicopterModel(params, wind=Wind(WindParams(steady_ned=(0.0, 6.0, 0.0))))
    drift = trim(tail, speed=6.0, heading=math.pi / 2)
    hover = trim(calm, speed=0.0, heading=math.pi / 2)
    np.testing.assert_allclose(_rotor_state(drift), _rotor_state(hover), rtol=1e-6, atol=1e-8)
    assert np.linalg.norm(drift.airspeed_body) < 1e-8
    # And it is an equilibrium of the windy model: the ground velocity stays at 6 m/s East.
    x = drift.state
    for _ in range(100):
        x = tail.step(x, drift.controls, 0.01)
    np.testing.assert_allclose(x[POS][1], 6.0, atol=1e-6)
    np.testing.assert_allclose(x[VEL], drift.state[VEL], atol=1e-6)


def test_crosswind_trim_is_an_equilibrium(params):
    model = HelicopterModel(params, wind=Wind(WindParams(steady_ned=(2.0, -4.0, 0.0))))
    tr = trim(model, speed=5.0, heading=0.3)
    d = model.derivatives(0.0, tr.state, tr.controls)
    assert np.max(np.abs(d[3:])) < 1e-8


def test_wind_is_off_by_default(params):
    model = HelicopterModel(params)
    assert model.wind is None and model.wind_ned() == (0.0, 0.0, 0.0)
    wind = Wind()
    assert wind.turbulence is None and wind.velocity_ned() == (0.0, 0.0, 0.0)
    # WindParams are accepted directly.
    steady = HelicopterModel(params, wind=WindParams(steady_ned=(1.0, 2.0, 0.0)))
    assert steady.wind_ned() == (1.0, 2.0, 0.0)
    wind.advance(0.1)
    assert wind.velocity_ned() == (0.0, 0.0, 0.0)


def _series(params, dt, n):
    turb = DrydenTurbulence(params)
    return np.array([turb.advance(dt) for _ in range(n)])


def test_turbulence_is_reproducible_from_its_seed():
    p = WindParams(turbulence=True, seed=42)
    a, b = _series(p, 0.01, 500), _series(p, 0.01, 500)
    np.testing.assert_array_equal(a, b)
    c = _series(WindParams(turbulence=True, seed=43), 0.01, 500)
    assert np.max(np.abs(a - c)) > 0.1
    # reset() restarts the sequence.
    turb = DrydenTurbulence(p)
    first = [turb.advance(0.01) for _ in range(10)]
    turb.reset()
    np.testing.assert_array_equal(first, [turb.advance(0.01) for _ in range(10)])


@pytest.mark.parametrize('dt', [0.05, 0.002])
def test_turbulence_has_the_specified_rms_and_correlation(dt):
    p = WindParams(turbulence=True, sigma_u=1.5, sigma_v=1.0, sigma_w=0.6, length_u=20.0,
                   length_v=10.0, length_w=5.0, reference_airspeed=10.0, seed=7)
    duration = 4000.0 if dt > 0.01 else 400.0
    x = _series(p, dt, int(duration / dt))
    rms = np.sqrt(np.mean(x ** 2, axis=0))
    # About duration / (2 L/V) independent samples: 1000 (u) at dt 0.05, so the RMS
    # estimate has ~2-3 % scatter; 100 at dt 0.002, ~7 %. Bands are 3-4 sigma.
    tol = 0.08 if dt > 0.01 else 0.25
    np.testing.assert_allclose(rms, [1.5, 1.0, 0.6], rtol=tol)
    if dt > 0.01:
        # Dryden u is first order: autocorrelation exp(-V tau / L_u) = exp(-0.5) at tau = 1 s.
        u = x[:, 0]
        lag = int(round(1.0 / dt))
        rho = np.mean(u[:-lag] * u[lag:]) / np.mean(u * u)
        assert rho == pytest.approx(math.exp(-0.5), abs=0.06)


def test_turbulence_moves_the_helicopter_reproducibly(params):
    def run(seed):
        wind = Wind(WindParams(turbulence=True, sigma_u=2.0, sigma_v=2.0, sigma_w=1.0,
                               seed=seed))
        model = HelicopterModel(params, wind=wind)
        tr = trim(model)
        x = tr.state
        for _ in range(200):
            x = model.step(x, tr.controls, 0.01)
        return x

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a, b)
    assert np.linalg.norm(a[VEL] - c[VEL]) > 1e-3


def test_gusts_follow_the_mean_wind_axes():
    wind = Wind(WindParams(steady_ned=(0.0, 5.0, 0.0), turbulence=True, sigma_u=1.0,
                           sigma_v=0.0, sigma_w=0.0, seed=3))
    for _ in range(20):
        wind.advance(0.05)
        gn, ge, gd = wind.gust_ned()
        # Only the along-wind component: the wind blows East, so the gust is East only.
        assert abs(gn) < 1e-12 and abs(gd) < 1e-12
        assert wind.velocity_ned()[1] == pytest.approx(5.0 + ge)


def test_isa_density():
    assert isa_density(0.0) == pytest.approx(1.225, abs=1e-3)
    assert isa_density(1000.0) == pytest.approx(1.1117, abs=1e-3)   # ISA table
    assert isa_density(0.0, 15.0) < isa_density(0.0)


@pytest.mark.parametrize('mapping,match', [
    ({'sigma_u': -1.0}, 'sigma_u'),
    ({'speed': 3.0}, 'unknown key'),
    ({'steady_ned': [1.0, 2.0]}, 'steady_ned'),
    ({'turbulence': 'yes'}, 'turbulence'),
    ({'length_w': 0.0}, 'length_w'),
    ({'seed': 1.5}, 'seed'),
])
def test_wind_config_errors(mapping, match):
    with pytest.raises(ConfigError, match=match):
        WindParams.from_config(mapping)


def test_wind_config_ok():
    p = WindParams.from_config({'steady_ned': [1, 2, 0], 'turbulence': True, 'seed': 5})
    assert p.steady_ned == (1.0, 2.0, 0.0) and p.turbulence and p.seed == 5
