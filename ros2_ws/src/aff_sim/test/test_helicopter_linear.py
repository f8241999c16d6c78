"""
Linearised hover of the helicopter model: docs/paper-notes.md §4.5/§5.7, the §5.9 signs, steps.

Closed forms used (hover, quasi-static flapping): L_p = -tau_e (K_beta + T h)/I_xx,
M_q = -tau_e (K_beta + T h)/I_yy, Z_w = -(rho Omega R pi R^2/m) 2 a sigma lambda0/(16 lambda0 +
a sigma) (Gavrilets Eq. 15.9, eta_w = 1), dC_T/dtheta0 = (a sigma/6) 16 lambda0/(16 lambda0 +
a sigma); body-flap modes s^2 + s/tau_e + L_b = 0. They are evaluated at the model's own trim
(thrust, inflow) so they can be held to a few per cent; the §5.7 figures are two-digit
derivations and are held to their printed precision plus the fuselage's effect.
"""

import dataclasses
import math

import numpy as np
import pytest

from aff_common.frames import quat_to_dcm, quat_to_euler
from aff_sim.helicopter import (
    A1, ACT, B1, HelicopterModel, inversion_model, LINEAR_STATE_NAMES, linearize, load_params,
    modes, QUAT, RATES, trim, VEL,
)

IDX = {name: i for i, name in enumerate(LINEAR_STATE_NAMES)}


@pytest.fixture(scope='module')
def hover():
    params = load_params('rmax')
    model = HelicopterModel(params)
    tr = trim(model)
    a, b, states, inputs = linearize(model, tr)
    return params, model, tr, a, b


def _flap_modes(a):
    out = {}
    for mode in modes(a):
        if mode.frequency > 5.0:
            out[mode.dominant[0]] = mode
    return out


def test_linear_model_layout(hover):
    _, _, _, a, b = hover
    assert a.shape == (14, 14) and b.shape == (14, 4)
    # Kinematics: d(north)/du = cos(pitch) cos(yaw) = 1 in hover, d(roll)/dp = 1.
    assert a[IDX['north'], IDX['u']] == pytest.approx(1.0, abs=1e-6)
    assert a[IDX['roll'], IDX['p']] == pytest.approx(1.0, abs=1e-9)
    # Gravity: du/dpitch = -g.
    assert a[IDX['u'], IDX['pitch']] == pytest.approx(-9.80665, rel=1e-3)


def test_hover_inversion_model_matches_paper_notes(hover):
    params, model, tr, a, b = hover
    mr, body = params.main_rotor, params.body
    inv = inversion_model(model, tr)
    stiffness = mr.hub_stiffness + tr.thrust_main * mr.hub_height
    tau = mr.flap_time_constant
    l_p, m_q, n_r = np.diag(inv.a_hat)
    # Closed forms at this trim (the tail rotor and fins add < 1 %).
    assert l_p == pytest.approx(-tau * stiffness / body.ixx, rel=0.01)
    assert m_q == pytest.approx(-tau * stiffness / body.iyy, rel=0.01)
    # §4.5 / §5.7 figures (two digits).
    assert l_p == pytest.approx(-32.0, abs=0.5)
    assert m_q == pytest.approx(-16.0, abs=0.25)
    assert n_r == pytest.approx(-0.5, abs=0.05)
    l_lat, m_lon, n_ped = np.diag(inv.b_hat)
    assert l_lat == pytest.approx(stiffness / body.ixx * mr.lat_gain, rel=0.01)
    assert l_lat == pytest.approx(22.0, rel=0.05)
    assert m_lon == pytest.approx(-stiffness / body.iyy * mr.lon_gain, rel=0.01)
    assert m_lon == pytest.approx(-11.0, rel=0.05)   # forward stick: nose down
    assert n_ped == pytest.approx(45.0, rel=0.05)
    np.testing.assert_array_equal(inv.trim_controls, tr.controls)
    # Z_dc: -89 m/s^2/rad without the download; the download grows with the inflow and
    # takes ~3 % of it back.
    assert -89.0 * 1.0 <= inv.z_dc <= -89.0 * 0.95


def test_heave_and_collective_derivatives_closed_form():
    params = load_params('rmax')
    ref = dataclasses.replace(params, fuselage=dataclasses.replace(params.fuselage, area_z=0.0))
    model = HelicopterModel(ref)
    tr = trim(model)
    a, b, _, _ = linearize(model, tr)
    mr = ref.main_rotor
    a_sigma = mr.lift_slope * mr.solidity
    lam = tr.inflow_main
    rho = model.density(0.0)
    omega_r = mr.omega * mr.radius
    k = rho * math.pi * mr.radius ** 2 * omega_r / ref.body.mass
    z_w = -k * 2.0 * a_sigma * lam / (16.0 * lam + a_sigma)
    z_dc = -k * omega_r * (a_sigma / 6.0) * 16.0 * lam / (16.0 * lam + a_sigma)
    assert a[IDX['w'], IDX['w']] == pytest.approx(z_w, rel=0.02)
    assert a[IDX['w'], IDX['w']] == pytest.approx(-0.48, abs=0.01)       # §5.7, rotor only
    assert b[IDX['w'], 0] == pytest.approx(z_dc, rel=0.02)
    assert b[IDX['w'], 0] == pytest.approx(-89.0, abs=1.0)               # §4.5, §5.7
    # The full model's fuselage adds heave damping: §5.7 quotes ~ -0.58 assuming the
    # downwash does not change with w; with dv_i/dw = 1/2 it is about half that increment.
    _, _, _, a_full, _ = _full()
    assert -0.58 <= a_full[IDX['w'], IDX['w']] < a[IDX['w'], IDX['w']]


def _full():
    params = load_params('rmax')
    model = HelicopterModel(params)
    tr = trim(model)
    return (params, model, tr) + linearize(model, tr)[:2]


def test_body_flap_modes(hover):
    params, _, tr, a, _ = hover
    flap = _flap_modes(a)
    roll, pitch = flap['p'], flap['q']
    # §5.7: roll 12.6 rad/s, zeta 0.20; pitch 8.9 rad/s, zeta 0.28.
    assert roll.frequency == pytest.approx(12.6, abs=0.15)
    assert roll.damping == pytest.approx(0.20, abs=0.01)
    assert pitch.frequency == pytest.approx(8.9, abs=0.1)
    assert pitch.damping == pytest.approx(0.28, abs=0.01)
    # And the 2x2 closed form s^2 + s/tau + L_b = 0 at this trim.
    mr = params.main_rotor
    l_b = (mr.hub_stiffness + tr.thrust_main * mr.hub_height) / params.body.ixx
    assert roll.frequency == pytest.approx(math.sqrt(l_b), rel=0.01)


def test_hover_modes_are_all_stable_or_neutral_except_none_fast(hover):
    _, _, _, a, _ = hover
    for mode in modes(a):
        # Hover of a helicopter: lightly damped/slightly unstable slow modes are possible,
        # but nothing faster than 1 rad/s may be unstable.
        if mode.frequency > 1.0:
            assert mode.eigenvalue.real < 0.0


# ------------------------------------------------------------------ §5.9 signs
def _flap_equilibrium(model, x, u):
    """Steady (a1, b1) with everything else frozen: the flap equations are linear in a1, b1."""
    x = x.copy()
    x[A1:B1 + 1] = 0.0
    d = model.derivatives(0.0, x, u)
    tau = model.params.main_rotor.flap_time_constant
    return tau * d[13], tau * d[14]


def test_rotor_flaps_away_from_the_incoming_air(hover):
    params, model, tr, a, _ = hover
    u0 = tr.controls.copy()
    u0[1:3] = 0.0
    x = tr.state.copy()
    x[ACT] = u0
    x[VEL] = 0.0
    a1_0, b1_0 = _flap_equilibrium(model, x, u0)
    assert abs(a1_0) < 1e-12 and abs(b1_0) < 1e-12
    x_side = x.copy()
    x_side[4] = 5.0                       # v > 0: air comes from the right
    a1_s, b1_s = _flap_equilibrium(model, x_side, u0)
    assert b1_s < 0.0                     # the disc tilts left, away from it
    x_fwd = x.copy()
    x_fwd[3] = 5.0                        # u > 0: air comes from the front
    a1_f, _ = _flap_equilibrium(model, x_fwd, u0)
    assert a1_f > 0.0                     # the disc tilts aft
    # Magnitude: da1/dmu = 2 K_mu (4 theta0/3 - lambda0).
    mr = params.main_rotor
    mu = 5.0 / (mr.omega * mr.radius)
    slope = 2.0 * mr.speed_flap_gain * (4.0 / 3.0 * u0[0] - tr.inflow_main)
    assert a1_f == pytest.approx(slope * mu, rel=0.05)
    assert b1_s == pytest.approx(-slope * mu, rel=0.05)
    # The same signs in the linear model.
    assert a[IDX['a1'], IDX['u']] > 0.0 and a[IDX['b1'], IDX['v']] < 0.0


def test_hover_fuselage_force_is_a_download(hover):
    params, model, tr, _, _ = hover
    out = model.outputs(tr.state)
    fx, fy, fz = out['fuselage_force']
    assert fz > 0.0                       # FRD z is down
    vi = out['induced_velocity_main']
    expected = 0.5 * out['density'] * params.fuselage.area_z * vi * vi
    assert fz == pytest.approx(expected, rel=1e-6)
    assert fz == pytest.approx(26.0, rel=0.1)     # §5.7: ~26 N, 3.3 % of the weight
    assert fx == 0.0 and fy == 0.0


@pytest.mark.parametrize('speed', [0.0, 10.0])
def test_pitch_rate_meets_a_damping_stabiliser_moment(speed):
    params = load_params('rmax')
    no_ht = dataclasses.replace(params, horizontal_fin=dataclasses.replace(
        params.horizontal_fin, area=0.0))
    with_ht, without = HelicopterModel(params), HelicopterModel(no_ht)
    tr = trim(with_ht, speed=speed)
    x = tr.state.copy()
    x[RATES][1] = 0.5                     # q > 0: nose pitching up
    m_with = with_ht.outputs(x)['moment_body'][1]
    m_without = without.outputs(x)['moment_body'][1]
    assert m_with - m_without < 0.0       # the stabiliser pushes the nose down
    if speed > 0.0:
        a_with = linearize(with_ht, tr)[0]
        a_without = linearize(without, trim(without, speed=speed))[0]
        assert a_with[IDX['q'], IDX['q']] < a_without[IDX['q'], IDX['q']]


# ------------------------------------------------------------------ step responses
def _simulate(model, tr, delta, seconds, dt=0.01):
    x = tr.state
    u = tr.controls + np.asarray(delta)
    out = []
    for k in range(int(round(seconds / dt))):
        x = model.step(x, u, dt)
        out.append(((k + 1) * dt, x))
    return out


def test_collective_step_climbs(hover):
    params, model, tr, a, b = hover
    step = math.radians(1.0)
    z_w, z_dc = a[IDX['w'], IDX['w']], b[IDX['w'], 0]
    run = dict(_simulate(model, tr, [step, 0, 0, 0], 3.0))
    # Early on: the vertical acceleration is Z_dc times the servo's collective increment.
    x = run[0.3]
    d = model.derivatives(0.0, x, tr.controls + [step, 0, 0, 0])
    predicted = z_dc * (x[ACT][0] - tr.controls[0]) + z_w * x[VEL][2]
    assert d[5] < 0.0
    assert d[5] == pytest.approx(predicted, rel=0.1)
    # After 3 s: the first-order heave response (time constant 1/|Z_w| ~ 2 s).
    v_down = (quat_to_dcm(run[3.0][QUAT]) @ run[3.0][VEL])[2]
    expected = -(z_dc * step / z_w) * (1.0 - math.exp(z_w * 3.0))
    assert v_down < 0.0                   # climbing
    assert v_down == pytest.approx(expected, rel=0.15)


def test_forward_cyclic_pitches_nose_down_and_accelerates_forward(hover):
    params, model, tr, a, b = hover
    inv = inversion_model(model, tr)
    stick = 0.05
    run = dict(_simulate(model, tr, [0, 0, stick, 0], 2.0))
    q_qs = -inv.b_hat[1, 1] * stick / inv.a_hat[1, 1]      # quasi-steady pitch rate
    assert q_qs < 0.0
    assert run[0.5][11] == pytest.approx(q_qs, rel=0.3)
    pitch = quat_to_euler(run[1.0][QUAT])[1]
    assert pitch < math.radians(-1.0)
    v_north = [(quat_to_dcm(run[t][QUAT]) @ run[t][VEL])[0] for t in (1.0, 2.0)]
    assert 0.0 < v_north[0] < v_north[1]
    # Forward acceleration ~ g x pitch once the disc and body have tilted.
    assert v_north[1] == pytest.approx(0.62, rel=0.3)


def test_lateral_cyclic_and_pedal_signs(hover):
    params, model, tr, a, b = hover
    run = dict(_simulate(model, tr, [0, 0.05, 0, 0], 0.5))
    assert run[0.5][10] > 0.0                           # roll rate right
    run = dict(_simulate(model, tr, [0, 0, 0, math.radians(1.0)], 0.5))
    assert run[0.5][12] > 0.0                           # nose right (cw rotor)
    # Cyclic acts through the disc: lateral stick tilts it right, forward stick forward.
    assert b[IDX['b1'], 1] > 0 and b[IDX['a1'], 2] < 0 and b[IDX['r'], 3] > 0


def test_fin_and_tail_rotor_give_weathercock_stability():
    params = load_params('rmax')
    no_fin = dataclasses.replace(params, vertical_fin=dataclasses.replace(
        params.vertical_fin, area=0.0))
    n_v = {}
    for label, p in (('fin', params), ('no_fin', no_fin)):
        model = HelicopterModel(p)
        a = linearize(model, trim(model, speed=10.0))[0]
        n_v[label] = a[IDX['r'], IDX['v']]
    # Sideslip from the right (v > 0) yaws the nose right, into the wind (N_v > 0) ...
    assert n_v['no_fin'] > 0.0                # tail rotor alone (its thrust grows)
    assert n_v['fin'] > n_v['no_fin']         # ... and the fin adds to it in forward flight
