"""Point-mass tracker: the proportional law in numbers, the wind-up guard, config errors."""

import math

import numpy as np
import pytest

from aff_autopilot.point_mass_tracker import PointMassTracker, TrackerParams
from aff_common.config import ConfigError
from aff_common.units import FT


def test_small_error_is_proportional():
    trk = PointMassTracker(TrackerParams())
    v, psi = trk.step([10.0, 5.0], [3.0, -1.0], 0.7, [8.0, 6.0], [0.0, 0.0], 0.0)
    # 3 + 0.5 * 2 = 4, -1 + 0.5 * (-1) = -1.5
    np.testing.assert_allclose(v, [4.0, -1.5])
    assert psi == 0.7 and not trk.guard_active


def test_large_error_is_clipped_to_50_ft():
    trk = PointMassTracker(TrackerParams())
    # 30 m North, 40 m East error (50 m) -> clipped to 15.24 m along (0.6, 0.8).
    v, _ = trk.step([30.0, 40.0, -20.0], [1.0, 2.0, 0.0], 0.0, [0.0, 0.0, -20.0], [0, 0], 0.0)
    np.testing.assert_allclose(v, [1.0 + 0.5 * 15.24 * 0.6, 2.0 + 0.5 * 15.24 * 0.8])
    assert trk.guard_active
    assert TrackerParams().max_position_error == pytest.approx(50 * FT)


def test_zero_gain_is_pure_feed_forward():
    trk = PointMassTracker(TrackerParams.from_config({'position_gain': 0}))
    v, _ = trk.step([100.0, 0.0], [2.0, 3.0], 0.0, [0.0, 0.0], [0, 0], 0.0)
    np.testing.assert_allclose(v, [2.0, 3.0])


def test_closed_loop_error_decays_at_the_gain():
    # With a perfect velocity plant, e' = -k_p e: e(t) = e0 exp(-k_p t) below the guard.
    trk = PointMassTracker(TrackerParams())
    p, dt = np.array([0.0, 0.0]), 1e-3
    for k in range(2000):
        t = k * dt
        p_cmd = np.array([10.0 + 2.0 * t, 0.0])
        v, _ = trk.step(p_cmd, [2.0, 0.0], 0.0, p, [0, 0], 0.0)
        p = p + v * dt
    error_at_2s = (10.0 + 2.0 * 2.0) - p[0]
    assert error_at_2s == pytest.approx(10.0 * math.exp(-1.0), rel=1e-3)


def test_non_finite_inputs_raise():
    trk = PointMassTracker(TrackerParams())
    with pytest.raises(ValueError, match='position_cmd_ne'):
        trk.step([math.nan, 0.0], [0.0, 0.0], 0.0, [0.0, 0.0], [0, 0], 0.0)
    with pytest.raises(ValueError, match='heading_cmd'):
        trk.step([0.0, 0.0], [0.0, 0.0], math.inf, [0.0, 0.0], [0, 0], 0.0)


@pytest.mark.parametrize('mapping, words', [
    ({'kp': 1.0}, ["'kp'", 'position_gain']),
    ({'position_gain': -0.1}, ['position_gain', '>= 0.0']),
    ({'max_position_error': 0.0}, ['max_position_error', '> 0.0']),
    ({'max_position_error': True}, ['max_position_error', 'number']),
])
def test_config_errors(mapping, words):
    with pytest.raises(ConfigError) as err:
        TrackerParams.from_config(mapping)
    for word in words:
        assert word in str(err.value)
