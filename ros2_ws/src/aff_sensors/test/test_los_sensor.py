"""LOS sensor: ideal = truth, noise statistics, fixed random-stream layout, dropouts, inverse."""

import math

import numpy as np
import pytest

from aff_common.config import ConfigError
from aff_common.los import range_and_los_angle
from aff_sensors.los_sensor import (
    LOS_PRESETS, LosSensor, LosSensorParams, relative_position_ned)

N = 20000
LEADER = np.array([40.0, 30.0, 0.0])          # ground vehicle
FOLLOWER = np.array([0.0, 0.0, -30.0])        # 30 m up: R = 50 m, az = atan2(30, 40)


def draws(params, seed=7, n=N, leader=LEADER, follower=FOLLOWER):
    sensor = LosSensor(params, seed)
    return [sensor.measure(leader, follower) for _ in range(n)]


def test_ideal_is_exact_truth():
    rng = np.random.default_rng(3)
    sensor = LosSensor(LosSensorParams(), seed=0)
    for _ in range(200):
        p_l, p_f = rng.uniform(-500, 500, 3), rng.uniform(-500, 500, 3)
        m = sensor.measure(p_l, p_f)
        r, az = range_and_los_angle(p_l, p_f)
        assert m.valid and m.range == r and m.azimuth == az
        assert m.elevation == math.atan2(p_f[2] - p_l[2], r)
    m = sensor.measure(LEADER, FOLLOWER)
    assert (m.range, m.azimuth) == (50.0, math.atan2(30.0, 40.0))
    assert m.elevation == pytest.approx(-math.atan2(30.0, 50.0))   # leader below: negative


def test_elevation_is_positive_when_the_leader_is_above():
    m = LosSensor(LosSensorParams(), 0).measure([10.0, 0.0, -15.0], [0.0, 0.0, -5.0])
    assert m.elevation == pytest.approx(math.pi / 4)


def test_noise_statistics_match_the_parameters():
    prm = LosSensorParams(range_noise_std=2.0, azimuth_noise_std=0.01, elevation_noise_std=0.02,
                          range_bias=1.5, azimuth_bias=-0.003, elevation_bias=0.004)
    ms = draws(prm)
    r = np.array([m.range for m in ms]) - 50.0
    az = np.array([m.azimuth for m in ms]) - math.atan2(30.0, 40.0)
    el = np.array([m.elevation for m in ms]) + math.atan2(30.0, 50.0)
    # Sample std of a std is about std / sqrt(2 N) = 0.5 %; allow 3 %. Means within 4 sigma.
    for x, std, bias in [(r, 2.0, 1.5), (az, 0.01, -0.003), (el, 0.02, 0.004)]:
        assert np.std(x) == pytest.approx(std, rel=0.03)
        assert abs(np.mean(x) - bias) < 4 * std / math.sqrt(N)
    assert abs(np.corrcoef(r, az)[0, 1]) < 4 / math.sqrt(N)


def test_same_seed_same_stream_and_other_seed_differs():
    prm = LosSensorParams(range_noise_std=1.0, azimuth_noise_std=0.01)
    a, b, c = draws(prm, 11, 50), draws(prm, 11, 50), draws(prm, 12, 50)
    assert a == b
    assert [m.range for m in a] != [m.range for m in c]


def test_changing_one_parameter_does_not_shift_the_other_streams():
    base = draws(LosSensorParams(range_noise_std=1.0), n=500)
    other = draws(LosSensorParams(range_noise_std=1.0, azimuth_noise_std=0.05,
                                  elevation_noise_std=0.05), n=500)
    assert [m.range for m in base] == [m.range for m in other]
    # A dropout rate changes validity only; the surviving values are the same draws.
    lossy = draws(LosSensorParams(range_noise_std=1.0, dropout_probability=0.3), n=500)
    kept = [(b.range, m.range) for b, m in zip(base, lossy) if m.valid]
    assert 250 < len(kept) < 450 and all(x == y for x, y in kept)


def test_dropout_fraction():
    ms = draws(LosSensorParams(dropout_probability=0.2))
    lost = np.mean([not m.valid for m in ms])
    assert abs(lost - 0.2) < 4 * math.sqrt(0.2 * 0.8 / N)
    invalid = next(m for m in ms if not m.valid)
    assert math.isnan(invalid.range) and math.isnan(invalid.azimuth)
    assert np.all(np.isnan(relative_position_ned(invalid)))
    assert all(m.valid for m in draws(LosSensorParams(dropout_probability=0.0), n=2000))
    assert not any(m.valid for m in draws(LosSensorParams(dropout_probability=1.0), n=2000))


def test_range_noise_never_makes_range_negative():
    ms = draws(LosSensorParams(range_noise_std=5.0), leader=[1.0, 0.0, 0.0],
               follower=[0.0, 0.0, 0.0], n=5000)
    r = np.array([m.range for m in ms])
    assert r.min() == 0.0 and np.mean(r == 0.0) > 0.3   # clipped, not reflected


def test_beyond_max_range_is_invalid():
    sensor = LosSensor(LosSensorParams(max_range=49.0), 0)
    assert not sensor.measure(LEADER, FOLLOWER).valid
    assert LosSensor(LosSensorParams(max_range=50.0), 0).measure(LEADER, FOLLOWER).valid


def test_azimuth_stays_wrapped():
    # Leader due South: az = +-pi; noise around it must stay in [-pi, pi).
    ms = draws(LosSensorParams(azimuth_noise_std=0.1), leader=[-10.0, 0.0, 0.0],
               follower=[0.0, 0.0, 0.0], n=2000)
    az = np.array([m.azimuth for m in ms])
    assert np.all((az >= -math.pi) & (az < math.pi)) and az.min() < -3.0 and az.max() > 3.0


def test_relative_position_round_trip():
    rng = np.random.default_rng(5)
    sensor = LosSensor(LosSensorParams(), 1)
    for _ in range(200):
        p_l, p_f = rng.uniform(-300, 300, 3), rng.uniform(-300, 300, 3)
        np.testing.assert_allclose(relative_position_ned(sensor.measure(p_l, p_f)), p_l - p_f,
                                   atol=1e-9)


def test_presets_and_config_errors():
    assert LosSensorParams.from_preset('ideal') == LosSensorParams()
    noisy = LosSensorParams.from_preset('noisy', {'dropout_probability': 0.1})
    assert noisy.range_noise_std > 0 and noisy.dropout_probability == 0.1
    assert set(LOS_PRESETS) == {'ideal', 'noisy', 'camera'}
    with pytest.raises(ConfigError, match='ideal, noisy'):
        LosSensorParams.from_preset('perfect')
    for mapping, word in [({'dropout_probability': 1.5}, 'dropout_probability'),
                          ({'range_noise_std': -1.0}, 'range_noise_std'),
                          ({'max_range': 0.0}, 'max_range'),
                          ({'azimuth_noise': 0.1}, "'azimuth_noise'")]:
        with pytest.raises(ConfigError, match=word):
            LosSensorParams.from_config(mapping)
