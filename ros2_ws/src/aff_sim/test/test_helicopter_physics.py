"""Physics invariants, frames, bad input and divergence of the helicopter model."""

import math

import numpy as np
import pytest

from aff_common.frames import (
    enu_to_ned, euler_rates, quat_enu_flu_to_ned_frd, quat_from_euler, quat_ned_frd_to_enu_flu,
    quat_to_dcm, quat_to_euler,
)
from aff_common.units import G0
from aff_sim.helicopter import (
    ACT, DivergenceError, HelicopterModel, load_params, pack_state, POS, QUAT, RATES,
    state_from_euler, trim, unpack_state, VEL,
)


@pytest.fixture(scope='module')
def params():
    return load_params('rmax')


def _inertia(params):
    b = params.body
    return np.diag([b.ixx, b.iyy, b.izz])


def test_torque_free_body_conserves_energy_and_angular_momentum(params):
    # Rotor, fuselage, fins and gravity off: Euler's equations of a free asymmetric top.
    model = HelicopterModel(params, aerodynamics=False, gravity=False)
    inertia = _inertia(params)
    x = state_from_euler(0.3, -0.2, 1.0, velocity_body=(3.0, -1.0, 2.0),
                         rates_body=(1.5, -2.0, 0.7))

    def invariants(x):
        omega = x[RATES]
        energy = 0.5 * omega @ inertia @ omega
        h_world = quat_to_dcm(x[QUAT]) @ (inertia @ omega)
        v_world = quat_to_dcm(x[QUAT]) @ x[VEL]
        return energy, h_world, v_world

    e0, h0, v0 = invariants(x)
    u = x[ACT].copy()
    for _ in range(1000):  # 10 s, through many tumbling periods
        x = model.step(x, u, 0.01)
    e1, h1, v1 = invariants(x)
    # RK4 at 2 ms on a motion with |omega| ~ 2.6 rad/s: truncation ~ (h w)^4 ~ 1e-10 per step.
    assert e1 == pytest.approx(e0, rel=1e-8)
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-7 * np.linalg.norm(h0))
    # No force: the world-frame velocity is constant although the body one rotates.
    np.testing.assert_allclose(v1, v0, atol=1e-9)
    assert np.linalg.norm(x[VEL] - (quat_to_dcm(x[QUAT]).T @ v0)) < 1e-9


def test_quaternion_norm_is_kept(params):
    model = HelicopterModel(params, aerodynamics=False, gravity=False)
    x = state_from_euler(0.1, 0.2, 0.3, rates_body=(2.0, -1.5, 2.5))
    for _ in range(300):
        x = model.step(x, x[ACT], 0.01)
        assert abs(np.linalg.norm(x[QUAT]) - 1.0) < 1e-12
        assert x[QUAT][0] >= 0.0


def test_free_fall_accelerates_at_g(params):
    model = HelicopterModel(params, aerodynamics=False)
    # A tilted, spinning body: gravity still acts straight down in NED.
    x = state_from_euler(0.5, -0.4, 2.0, rates_body=(0.3, 0.2, -0.5))
    t = 2.0
    for _ in range(200):
        x = model.step(x, x[ACT], 0.01)
    v_ned = quat_to_dcm(x[QUAT]) @ x[VEL]
    np.testing.assert_allclose(v_ned, [0.0, 0.0, G0 * t], atol=1e-9)
    np.testing.assert_allclose(x[POS], [0.0, 0.0, 0.5 * G0 * t * t], atol=1e-9)
    # The derivative itself: v_dot_body = -omega x v + g_body.
    x0 = state_from_euler(0.5, -0.4, 2.0)
    d = model.derivatives(0.0, x0, x0[ACT])
    np.testing.assert_allclose(quat_to_dcm(x0[QUAT]) @ d[VEL], [0, 0, G0], atol=1e-12)


def test_position_rate_uses_the_frames_rotation(params):
    # The hot path writes the rotation out in scalars; it must equal aff_common's.
    model = HelicopterModel(params, aerodynamics=False, gravity=False)
    q = quat_from_euler(0.4, -0.7, 2.5)
    x = pack_state(velocity_body=(1.0, 2.0, -3.0), quaternion=q)
    d = model.derivatives(0.0, x, x[ACT])
    np.testing.assert_allclose(d[POS], quat_to_dcm(q) @ [1.0, 2.0, -3.0], atol=1e-14)


def test_frame_conversions_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(20):
        roll, yaw = rng.uniform(-math.pi, math.pi, 2)
        pitch = rng.uniform(-1.5, 1.5)
        q = quat_from_euler(roll, pitch, yaw)
        np.testing.assert_allclose(quat_to_euler(q), (roll, pitch, yaw), atol=1e-12)
        q_back = quat_enu_flu_to_ned_frd(quat_ned_frd_to_enu_flu(q))
        assert min(np.linalg.norm(q_back - q), np.linalg.norm(q_back + q)) < 1e-12
        v = rng.normal(size=3)
        np.testing.assert_allclose(enu_to_ned(enu_to_ned(v)), v, atol=1e-15)
    x = pack_state(position_ned=(1, 2, 3), velocity_body=(4, 5, 6), rates_body=(7, 8, 9),
                   a1=0.1, b1=-0.2, actuators=(0.1, 0.2, 0.3, 0.4))
    s = unpack_state(x)
    assert (s.a1, s.b1) == (0.1, -0.2)
    np.testing.assert_array_equal(
        pack_state(s.position_ned, s.velocity_body, s.quaternion, s.rates_body, s.a1, s.b1,
                   s.actuators), x)


def test_euler_rates_match_the_quaternion_kinematics(params):
    # d/dt of quat_to_euler(q(t)) under q_dot = q * [0, omega] / 2 equals euler_rates().
    model = HelicopterModel(params, aerodynamics=False, gravity=False)
    roll, pitch, yaw = 0.4, -0.3, 1.2
    omega = (0.7, -0.5, 0.9)
    x = state_from_euler(roll, pitch, yaw, rates_body=omega)
    qdot = model.derivatives(0.0, x, x[ACT])[QUAT]
    h = 1e-6
    e_plus = np.array(quat_to_euler(x[QUAT] + h * qdot))
    e_minus = np.array(quat_to_euler(x[QUAT] - h * qdot))
    np.testing.assert_allclose((e_plus - e_minus) / (2 * h), euler_rates(roll, pitch, omega),
                               atol=1e-8)


def test_bad_commands_are_rejected_counted_and_never_integrated(params):
    model = HelicopterModel(params)
    tr = trim(model)
    good = model.step(tr.state, tr.controls, 0.01)
    bad_cmd = tr.controls.copy()
    bad_cmd[0] = math.nan
    bad_cmd[3] = math.inf
    x = model.step(tr.state, bad_cmd, 0.01)
    assert np.all(np.isfinite(x))
    # NaN/Inf channels hold the servo where it was (here the trim), so nothing changes.
    np.testing.assert_allclose(x, good, atol=1e-12)
    assert model.command_faults['nonfinite'] == 2
    assert model.command_faults['nonfinite:collective'] == 1
    assert model.command_faults['nonfinite:pedal'] == 1
    x = model.step(tr.state, [None, 'x', tr.controls[2], tr.controls[3]], 0.01)
    np.testing.assert_allclose(x, good, atol=1e-12)
    assert model.command_faults['nonfinite'] == 4
    # Out of range: clipped to the limit, counted.
    x = tr.state
    for _ in range(300):
        x = model.step(x, [1.0, 5.0, -5.0, tr.controls[3]], 0.01)
    act = params.actuators
    assert x[ACT][0] == pytest.approx(act.collective_max, abs=1e-6)
    assert x[ACT][1] == pytest.approx(1.0, abs=1e-6) and x[ACT][2] == pytest.approx(-1.0, abs=1e-6)
    assert model.command_faults['clipped'] == 900
    assert model.command_faults['clipped:lateral_cyclic'] == 300


def test_servo_rate_limit(params):
    model = HelicopterModel(params, aerodynamics=False, gravity=False)
    x = pack_state()
    x = model.step(x, [0.2, 1.0, 0.0, 0.0], 0.1)
    act = params.actuators
    # A large step moves at the rate limit (the lag alone would go much further in 0.1 s).
    assert x[ACT][0] == pytest.approx(act.collective_rate * 0.1, rel=1e-9)
    assert x[ACT][1] == pytest.approx(act.cyclic_rate * 0.1, rel=1e-9)


def test_divergence_raises_a_dedicated_error(params):
    model = HelicopterModel(params, aerodynamics=False, gravity=False)
    x = pack_state(rates_body=(60.0, 0.0, 0.0))
    with pytest.raises(DivergenceError, match='body rate') as info:
        model.step(x, x[ACT], 0.01)
    assert 'rates=' in str(info.value) and info.value.state.shape == (19,)
    x = pack_state()
    x[VEL][1] = math.nan
    with pytest.raises(DivergenceError, match='non-finite'):
        model.step(x, x[ACT], 0.01)
    with pytest.raises(ValueError, match='dt'):
        model.step(pack_state(), [0, 0, 0, 0], 0.0)


def test_step_substeps_at_500_hz(params):
    # One 0.01 s step equals five 2 ms steps (same RK4 sub-steps), whatever the caller's dt.
    model = HelicopterModel(params)
    tr = trim(model)
    x0 = tr.state.copy()
    x0[10] = 0.2
    one = model.step(x0, tr.controls, 0.01)
    five = x0
    for _ in range(5):
        five = model.step(five, tr.controls, 0.002)
    np.testing.assert_allclose(one, five, atol=1e-11)
