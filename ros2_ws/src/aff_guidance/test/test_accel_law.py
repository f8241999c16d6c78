"""Acceleration-command baseline (docs/paper-notes.md §3.2): first-step closed forms and limits."""

import math

import numpy as np
import pytest

from aff_common.nn import lyapunov_p
from aff_guidance.guidance import GuidanceMeasurement, GuidanceParams, make_guidance
from aff_guidance.accel_law import AccelerationGuidance

DT = 0.02


def meas(r, lam, vel=(0.0, 0.0), psi=None, pos=(0.0, 0.0)):
    return GuidanceMeasurement(r, lam, np.array(pos, dtype=float), np.array(vel, dtype=float),
                               lam if psi is None else psi)


def test_factory_selects_the_acceleration_law():
    assert isinstance(make_guidance(GuidanceParams(mode='acceleration')), AccelerationGuidance)


def test_first_step_is_the_reference_model_acceleration_along_the_los():
    """At rest with R = R_c: a_R = -a_crm = omega_c^2 (R - R_com), along e_R."""
    prm = GuidanceParams(mode='acceleration')
    law = make_guidance(prm)
    lam = 0.6
    out = law.step(0.0, DT, meas(45.0, lam, pos=(3.0, 4.0)))
    a_r = prm.accel_omega_c ** 2 * (45.0 - prm.range_cmd)
    np.testing.assert_allclose(out.accel_cmd_ne, a_r * np.array([math.cos(lam), math.sin(lam)]),
                               rtol=1e-14)
    np.testing.assert_allclose(out.velocity_cmd_ne, out.accel_cmd_ne * DT, rtol=1e-14)
    np.testing.assert_array_equal(out.position_cmd_ne, [3.0, 4.0])
    assert out.heading_cmd == lam
    assert out.signals['R_c'] == 45.0


def test_acceleration_norm_is_limited():
    prm = GuidanceParams(mode='acceleration')
    out = make_guidance(prm).step(0.0, DT, meas(500.0, -2.0, vel=(3.0, -4.0)))
    assert np.linalg.norm(out.accel_cmd_ne) == pytest.approx(prm.accel_limit)


def test_lateral_channel_nulls_the_lateral_velocity():
    """With a steady LOS, a . e_l = -k_psi (v . e_l)."""
    prm = GuidanceParams(mode='acceleration', accel_k_psi=0.7)
    law = make_guidance(prm)
    out = law.step(0.0, DT, meas(prm.range_cmd, 0.0, vel=(0.0, 2.0)))
    np.testing.assert_allclose(out.accel_cmd_ne, [0.0, -0.7 * 2.0], atol=1e-15)


@pytest.mark.parametrize('on_command', [True, False])
def test_lateral_channel_acts_on_the_commanded_or_the_measured_velocity(on_command):
    """By default a . e_l = -k_psi (v_com . e_l): the measured lateral velocity stays out."""
    prm = GuidanceParams(mode='acceleration', accel_k_psi=0.7,
                         accel_lateral_on_command=on_command)
    law = make_guidance(prm)
    law.step(0.0, DT, meas(prm.range_cmd, 0.0, vel=(0.0, 2.0)))
    v_com_east = 2.0 - 0.7 * 2.0 * DT              # after the first step's lateral command
    out = law.step(DT, DT, meas(prm.range_cmd, 0.0, vel=(0.0, 5.0)))
    expected = -0.7 * (v_com_east if on_command else 5.0)
    assert out.signals['a_lat'] == pytest.approx(expected, abs=1e-12)


def test_training_signal_uses_the_2x2_lyapunov_solution_with_corrected_sign():
    prm = GuidanceParams(mode='acceleration')
    law = make_guidance(prm)
    k_p, k_d = prm.accel_omega_n ** 2, 2 * prm.accel_zeta * prm.accel_omega_n
    a = np.array([[0.0, 1.0], [-k_p, -k_d]])
    np.testing.assert_allclose(law.p_lyap, lyapunov_p(a, np.eye(2)))
    # e > 0 (too far): corrected sign makes the output-bias weight grow (more closing accel).
    law.step(0.0, DT, meas(60.0, 0.0))
    law.r_c = 50.0
    law.step(DT, DT, meas(60.0, 0.0))
    assert law.nn.W[0, 0] > 0.0


def test_pd_only_variant_keeps_zero_weights():
    law = make_guidance(GuidanceParams(mode='acceleration', gamma_w=0.0, gamma_v=0.0))
    for k in range(50):
        out = law.step(k * DT, DT, meas(60.0 - 0.1 * k, 0.1 * k * DT))
    assert out.signals['W_norm'] == 0.0 and out.signals['a_ad'] == 0.0


def test_dropped_sample_keeps_velocity_and_integrates_position():
    law = make_guidance(GuidanceParams(mode='acceleration'))
    for k in range(20):
        out = law.step(k * DT, DT, meas(60.0, 0.2))
    held = law.step(20 * DT, DT, meas(math.nan, math.nan))
    assert held.signals['hold'] == 1.0
    np.testing.assert_allclose(held.velocity_cmd_ne, out.velocity_cmd_ne)
    np.testing.assert_allclose(held.position_cmd_ne,
                               out.position_cmd_ne + out.velocity_cmd_ne * DT, rtol=1e-14)
    np.testing.assert_array_equal(held.accel_cmd_ne, [0.0, 0.0])
