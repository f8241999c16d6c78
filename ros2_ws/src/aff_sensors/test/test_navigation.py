"""Navigation estimate: ideal = truth, noise statistics, fixed random-stream layout."""

import math

import numpy as np
import pytest

from aff_common.config import ConfigError
from aff_sensors.navigation import Navigation, NavigationParams

N = 20000
P, V, PSI = np.array([100.0, -50.0, -20.0]), np.array([9.0, 1.0, 0.0]), 0.4


def test_ideal_is_exact_truth():
    est = Navigation(NavigationParams(), 0).estimate(P, V, PSI)
    np.testing.assert_array_equal(est.position_ned, P)
    np.testing.assert_array_equal(est.velocity_ned, V)
    assert est.heading == PSI


def test_noise_statistics_match_the_parameters():
    nav = Navigation(NavigationParams(position_noise_std=1.5, velocity_noise_std=0.2,
                                      heading_noise_std=0.03), 4)
    ests = [nav.estimate(P, V, PSI) for _ in range(N)]
    dp = np.array([e.position_ned for e in ests]) - P
    dv = np.array([e.velocity_ned for e in ests]) - V
    dpsi = np.array([e.heading for e in ests]) - PSI
    np.testing.assert_allclose(np.std(dp, axis=0), 1.5, rtol=0.03)
    np.testing.assert_allclose(np.std(dv, axis=0), 0.2, rtol=0.03)
    assert np.std(dpsi) == pytest.approx(0.03, rel=0.03)
    assert np.all(np.abs(np.mean(dp, axis=0)) < 4 * 1.5 / math.sqrt(N))


def test_same_seed_same_stream_and_fixed_layout():
    prm = NavigationParams(position_noise_std=1.0)
    first = Navigation(prm, 9).estimate(P, V, PSI).position_ned
    nav1, nav2 = Navigation(prm, 9), Navigation(
        NavigationParams(position_noise_std=1.0, velocity_noise_std=0.5), 9)
    for _ in range(100):
        e1, e2 = nav1.estimate(P, V, PSI), nav2.estimate(P, V, PSI)
        np.testing.assert_array_equal(e1.position_ned, e2.position_ned)
        assert not np.array_equal(e1.velocity_ned, e2.velocity_ned)
    np.testing.assert_array_equal(first, Navigation(prm, 9).estimate(P, V, PSI).position_ned)
    assert not np.array_equal(first, Navigation(prm, 10).estimate(P, V, PSI).position_ned)


def test_heading_stays_wrapped():
    nav = Navigation(NavigationParams(heading_noise_std=0.2), 2)
    psi = np.array([nav.estimate(P, V, math.pi - 0.01).heading for _ in range(2000)])
    assert np.all((psi >= -math.pi) & (psi < math.pi)) and psi.min() < -3.0


def test_config_errors():
    with pytest.raises(ConfigError, match='heading_noise_std'):
        NavigationParams.from_config({'heading_noise_std': -0.1})
    with pytest.raises(ConfigError, match="'gps_noise'"):
        NavigationParams.from_config({'gps_noise': 1.0})
    assert NavigationParams.from_config({'position_noise_std': 2}).position_noise_std == 2.0
