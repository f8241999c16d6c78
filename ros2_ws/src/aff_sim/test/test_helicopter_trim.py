"""
Trim of the helicopter model against docs/paper-notes.md §5.6-5.7 and the equilibrium property.

The §5.7/§5.6 figures are hand derivations [D] from the same formulas *without* the fuselage
download and, for the X-Cell, with eta_w = 1. So each set is checked twice:

* reference form (fuselage vertical area 0; X-Cell eta_w = 1): must reproduce the derivation
  to the precision it is printed with (half a unit of the last printed digit);
* full model: the download (3.3 % of the weight on the R-Max, 2 % on the X-Cell) raises the
  collective by ~0.2 deg and the power by ~3-5 %, and the X-Cell's eta_w = 0.9 (Table 15.1)
  another ~0.15 deg; the bands below are the target plus those known shifts, no more.
"""

import dataclasses
import math

import numpy as np
import pytest

from aff_sim.helicopter import DOWN, HelicopterModel, load_params, POS, RATES, trim, VEL

DEG = math.radians(1.0)


def _reference_form(params, wake_factor=None):
    fus = dataclasses.replace(params.fuselage, area_z=0.0)
    mr = params.main_rotor
    if wake_factor is not None:
        mr = dataclasses.replace(mr, wake_factor=wake_factor)
    return dataclasses.replace(params, fuselage=fus, main_rotor=mr)


@pytest.fixture(scope='module')
def rmax():
    return load_params('rmax')


@pytest.fixture(scope='module')
def xcell():
    return load_params('xcell')


def test_rmax_hover_matches_the_derivation(rmax):
    tr = trim(HelicopterModel(_reference_form(rmax)))
    assert tr.controls[0] / DEG == pytest.approx(8.3, abs=0.05)      # collective
    assert tr.controls[3] / DEG == pytest.approx(11.7, abs=0.05)     # tail-rotor pitch
    assert tr.roll / DEG == pytest.approx(3.6, abs=0.05)             # bank
    assert tr.b1 / DEG == pytest.approx(0.32, abs=0.01)
    assert abs(tr.pitch) < 1e-6 and abs(tr.a1) < 1e-6                # CG under the hub
    assert tr.power_main / 1e3 == pytest.approx(8.7, abs=0.05)       # kW
    assert tr.torque_main == pytest.approx(98.0, abs=0.5)            # N m
    assert tr.thrust_tail == pytest.approx(54.0, abs=0.5)            # N
    assert tr.power_tail / 1e3 == pytest.approx(0.8, abs=0.05)
    assert tr.ct_main == pytest.approx(0.00437, abs=1e-5)  # T = W cos(bank) < W
    assert tr.inflow_main == pytest.approx(0.0468, abs=1e-4)  # sqrt(C_T/2)


def test_rmax_hover_full_model(rmax):
    tr = trim(HelicopterModel(rmax))
    assert tr.within_limits
    assert 8.3 <= tr.controls[0] / DEG <= 8.3 + 0.3       # + download ~0.2 deg
    assert 11.7 - 0.05 <= tr.controls[3] / DEG <= 11.7 + 0.3
    assert 3.6 - 0.05 <= tr.roll / DEG <= 3.6 + 0.2
    assert 8.7 <= tr.power_main / 1e3 <= 8.7 * 1.05
    # The roll balances the tail thrust: bank to the side opposite the thrust (cw rotor: right).
    assert tr.thrust_tail > 0 and tr.roll > 0 and tr.b1 > 0


def test_xcell_hover_matches_the_derivation(xcell):
    tr = trim(HelicopterModel(_reference_form(xcell, wake_factor=1.0)))
    assert tr.ct_main == pytest.approx(0.0021, abs=5e-5)
    assert tr.controls[0] / DEG == pytest.approx(5.5, abs=0.05)
    assert tr.torque_main == pytest.approx(6.3, abs=0.05)
    assert tr.power_main / 1e3 == pytest.approx(1.05, abs=0.05)       # ~1.1 kW (§5.6)
    assert tr.inflow_main == pytest.approx(0.032, abs=5e-4)


def test_xcell_hover_full_model(xcell):
    tr = trim(HelicopterModel(xcell))
    assert tr.ct_main == pytest.approx(0.0021, abs=5e-5)
    # 5.5-5.6 deg, + 0.15 deg for eta_w = 0.9 and + 0.1 deg for the download.
    assert 5.5 <= tr.controls[0] / DEG <= 5.6 + 0.2
    # 6.3 N m, + 0.1 (eta_w) + 0.1 (download).
    assert 6.3 <= tr.torque_main <= 6.3 + 0.25
    assert tr.within_limits


@pytest.mark.parametrize('name', ['rmax', 'xcell'])
@pytest.mark.parametrize('speed,heading', [(0.0, 0.0), (9.144, 0.0), (9.144, 2.0),
                                           (20.0, -1.0)])
def test_trim_is_an_equilibrium(name, speed, heading):
    model = HelicopterModel(load_params(name))
    tr = trim(model, speed=speed, heading=heading)
    d = model.derivatives(0.0, tr.state, tr.controls)
    # Velocity, attitude, rates, flapping and servos are steady ...
    assert np.max(np.abs(d[3:])) < 1e-8
    # ... and the position moves at the commanded ground velocity.
    v = [speed * math.cos(heading), speed * math.sin(heading), 0.0]
    np.testing.assert_allclose(d[POS], v, atol=1e-9)
    assert tr.yaw == heading and tr.within_limits
    # Simulating the trim for 1 s leaves it (almost) where it was.
    x = tr.state
    for _ in range(100):
        x = model.step(x, tr.controls, 0.01)
    np.testing.assert_allclose(x[VEL], tr.state[VEL], atol=1e-6)
    np.testing.assert_allclose(x[RATES], 0.0, atol=1e-7)


def test_trim_does_not_depend_on_heading_in_calm_air(rmax):
    model = HelicopterModel(rmax)
    a = trim(model, speed=10.0, heading=0.0)
    b = trim(model, speed=10.0, heading=2.1)
    np.testing.assert_allclose(a.controls, b.controls, atol=1e-8)
    assert (a.roll, a.pitch) == pytest.approx((b.roll, b.pitch), abs=1e-8)


def test_forward_flight_trends(rmax):
    model = HelicopterModel(rmax)
    hover, cruise, fast = (trim(model, speed=v) for v in (0.0, 10.0, 20.0))
    # Translational lift: less power at 10 m/s than in hover (the power bucket).
    assert cruise.power < 0.9 * hover.power
    # The nose goes down further with speed to tilt the thrust against the drag.
    assert 0.0 > cruise.pitch > fast.pitch
    # Forward flight needs forward stick.
    assert fast.controls[2] > cruise.controls[2] > 0.0


def test_trim_rejects_a_negative_speed(rmax):
    with pytest.raises(ValueError, match='speed'):
        trim(HelicopterModel(rmax), speed=-1.0)


def test_rotation_direction_mirrors_the_lateral_trim(rmax):
    cw = trim(HelicopterModel(rmax))
    ccw_params = dataclasses.replace(rmax, main_rotor=dataclasses.replace(rmax.main_rotor,
                                                                          rotation='ccw'))
    ccw = trim(HelicopterModel(ccw_params))
    # Same collective, pedal, power; lateral quantities change sign.
    assert ccw.controls[0] == pytest.approx(cw.controls[0], abs=1e-9)
    assert ccw.controls[3] == pytest.approx(cw.controls[3], abs=1e-9)
    assert ccw.power == pytest.approx(cw.power, rel=1e-9)
    assert ccw.controls[1] == pytest.approx(-cw.controls[1], abs=1e-9)
    assert (ccw.roll, ccw.b1) == pytest.approx((-cw.roll, -cw.b1), abs=1e-9)
    # The aerodynamic side force (tail thrust minus the disc tilt's share) flips with it.
    side_cw = HelicopterModel(rmax).outputs(cw.state)['force_body'][1]
    side_ccw = HelicopterModel(ccw_params).outputs(ccw.state)['force_body'][1]
    assert side_cw < -40.0 and side_ccw == pytest.approx(-side_cw, rel=1e-9)


def test_hub_ahead_of_the_cg_is_trimmed_by_a_forward_disc_tilt(rmax):
    ahead = dataclasses.replace(rmax, main_rotor=dataclasses.replace(rmax.main_rotor,
                                                                     hub_x=0.05))
    tr = trim(HelicopterModel(ahead))
    # Thrust ahead of the CG pitches the nose up; the disc tilts forward relative to the body
    # (a1 < 0) so that thrust offset and hub spring cancel, and the body hangs nose up.
    assert tr.a1 < 0.0 and tr.pitch > 0.0
    mr = ahead.main_rotor
    moment = (mr.hub_stiffness + tr.thrust_main * mr.hub_height) * tr.a1 \
        + mr.hub_x * tr.thrust_main
    assert abs(moment) < 1e-3 * mr.hub_x * tr.thrust_main


def test_trim_at_altitude_uses_the_local_density(rmax):
    model = HelicopterModel(rmax)
    low = trim(model)
    high = trim(model, altitude=2000.0)
    assert high.state[DOWN] == -2000.0
    d = model.derivatives(0.0, high.state, high.controls)
    assert np.max(np.abs(d[3:])) < 1e-8
    # Thinner air (ISA 2 km: 0.82 of sea level) needs more collective. Induced power grows as
    # 1/sqrt(rho) (+10 %, two thirds of the hover power) while profile power falls as rho
    # (-18 %, one third): net +1-2 %.
    assert high.controls[0] > low.controls[0] + math.radians(1.0)
    assert 1.0 < high.power_main / low.power_main < 1.04
