"""GuidanceParams: paper defaults, feet conversion, validation messages."""

import numpy as np
import pytest
import yaml

from aff_common.config import ConfigError
from aff_common.units import FT
from aff_guidance.params import GuidanceParams

FEET_YAML = """
range_cmd: 100.0
v_min: -15.0
v_max: 60.0
accel_limit: 9.0
norm_range: 100.0
norm_speed: 30.0
position_leash: 50.0
gamma_v: 0.5
k_v: 0.1
gamma_w: 0.5
alpha: 0.25
"""

SI_YAML = f"""
range_cmd: {100 * FT!r}
v_min: {-15 * FT!r}
v_max: {60 * FT!r}
accel_limit: {9 * FT!r}
norm_range: {100 * FT!r}
norm_speed: {30 * FT!r}
position_leash: {50 * FT!r}
gamma_v: {0.5 / FT ** 2!r}
k_v: {0.1 * FT ** 2!r}
gamma_w: 0.5
alpha: 0.25
"""


def test_defaults_are_the_paper_values_in_si():
    p = GuidanceParams()
    assert (p.alpha, p.gamma_w, p.k_w, p.tau) == (0.25, 0.5, 0.2, 3.0)
    assert p.k_v == pytest.approx(0.1 * 0.3048 ** 2)
    assert p.gamma_v == pytest.approx(0.5 / 0.3048 ** 2)
    assert p.gamma_v == pytest.approx(5.382, abs=1e-3)
    assert p.range_cmd == pytest.approx(30.48)
    assert (p.v_min, p.v_max) == pytest.approx((-4.572, 18.288))
    np.testing.assert_allclose(p.activation, np.linspace(0.2, 1.6, 8))
    assert (p.n1, p.delay, p.delay_steps, p.rate_hz) == (3, 0.5, 25, 50.0)
    assert p.lyap_q == 2 * p.alpha      # P = 1


def test_feet_yaml_equals_si_yaml():
    ft = GuidanceParams.from_config(yaml.safe_load(FEET_YAML), units='ft')
    si = GuidanceParams.from_config(yaml.safe_load(SI_YAML), units='si')
    for key in yaml.safe_load(FEET_YAML):
        assert getattr(ft, key) == pytest.approx(getattr(si, key), rel=1e-15), key
    assert ft.gamma_v == pytest.approx(GuidanceParams().gamma_v, rel=1e-15)
    assert ft.k_v == pytest.approx(GuidanceParams().k_v, rel=1e-15)


def test_feet_does_not_touch_unit_free_fields():
    p = GuidanceParams.from_config({'tau': 2.0, 'c_min': 0.4, 'k_w': 0.3}, units='ft')
    assert (p.tau, p.c_min, p.k_w) == (2.0, 0.4, 0.3)


def test_activation_list_becomes_tuple():
    p = GuidanceParams.from_config({'activation': [0.5, 1.0, 1.5]})
    assert p.activation == (0.5, 1.0, 1.5)


@pytest.mark.parametrize('mapping, units, words', [
    ({'alhpa': 0.25}, 'si', ["unknown key 'alhpa'", 'alpha']),
    ({'alpha': '0.25'}, 'si', ['guidance.alpha', 'expected a number', "'0.25'"]),
    ({'alpha': True}, 'si', ['guidance.alpha', 'expected a number']),
    ({'gamma_w': -0.5}, 'si', ['guidance.gamma_w', '>= 0.0', '-0.5']),
    ({'k_v': -1.0}, 'si', ['guidance.k_v', '>= 0.0']),
    ({'tau': 0.0}, 'si', ['guidance.tau', '> 0.0', '0.0']),
    ({'tau': -3.0}, 'si', ['guidance.tau', '> 0.0']),
    ({'delay': 0.51}, 'si', ['guidance.delay', 'whole number of guidance steps', '0.51']),
    ({'v_min': 10.0, 'v_max': 5.0}, 'si', ['guidance.v_min', '< v_max', '10.0']),
    ({'v_min': 5.0, 'v_max': 5.0}, 'si', ['guidance.v_min', '< v_max']),
    ({'mode': 'pid'}, 'si', ['guidance.mode', "'pid'", 'adaptive, proportional, acceleration']),
    ({'velocity_direction': 'up'}, 'si', ['velocity_direction', 'heading, los']),
    ({'n1': 2.5}, 'si', ['guidance.n1', 'whole number', '2.5']),
    ({'n1': 0}, 'si', ['guidance.n1', '>= 1']),
    ({'activation': [1.0, 1.0]}, 'si', ['guidance.activation', 'distinct']),
    ({'activation': [1.0, -1.0]}, 'si', ['guidance.activation', '> 0.0']),
    ({'activation': 1.0}, 'si', ['guidance.activation', 'list of numbers']),
    ({'c_min': 1.5}, 'si', ['guidance.c_min', '<= 1.0']),
    ({'literal_eq12_sign': 1}, 'si', ['literal_eq12_sign', 'true or false']),
    ({'alpha': float('nan')}, 'si', ['guidance.alpha', 'finite']),
    ({}, 'meters', ['guidance.units', "'meters'", 'si, ft']),
    ({'speed_lead': 0.4}, 'si', ['guidance.speed_lead_wn', 'must be > 0', '0.4']),
    ({'speed_lead': -0.4}, 'si', ['guidance.speed_lead', '>= 0.0', '-0.4']),
    ({'speed_lead_zeta': 0.0}, 'si', ['guidance.speed_lead_zeta', '> 0.0']),
    ({'speed_feedforward_wn': -1.0}, 'si', ['guidance.speed_feedforward_wn', '>= 0.0']),
    ({'speed_feedforward_wn': 0.3, 'accel_feedforward': True}, 'si',
     ['guidance.speed_feedforward_wn', '0.3', 'accel_feedforward false']),
    ({'speed_feedforward_wn': 0.3, 'command_filter_wn': 2.0}, 'si',
     ['guidance.speed_feedforward_wn', 'command_filter_wn 0']),
])
def test_config_errors_name_key_value_and_range(mapping, units, words):
    with pytest.raises(ConfigError) as info:
        GuidanceParams.from_config(mapping, units=units)
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_direct_construction_is_validated_too():
    with pytest.raises(ConfigError, match='guidance.tau'):
        GuidanceParams(tau=0.0)


def test_direct_construction_accepts_a_list_of_activations():
    assert GuidanceParams(activation=[0.5, 1.0]).activation == (0.5, 1.0)
