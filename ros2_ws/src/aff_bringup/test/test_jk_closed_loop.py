"""
Closed loop: the Johnson-Kannan autopilot (100 Hz) flying the R-Max-class helicopter core.

In process, no ROS: ``aff_bringup.loop.fly_autopilot`` (the graph's plant, navigation and
autopilot, a command source in place of guidance) holds each command over the 10 ms plant step
(RK4 sub-stepped at 2 ms, a 500 Hz plant). Targets from the issue: hover RMS, step
overshoot and settling, coordinated-turn tracking, NN benefit under model error, PCH under
collective saturation. Simulated times are kept short; the longest test says so.
"""

import dataclasses
import math

import numpy as np
import pytest

from aff_autopilot.jk_autopilot import JkAutopilot, JkParams, JkPlantModel, TrajectoryCommand
from aff_bringup.loop import fly_autopilot
from aff_common.units import FT, G0
from aff_sim.helicopter import HelicopterModel, load_params, QUAT, trim, VEL, Wind, WindParams

V_TURN = 30.0 * FT                 # [m/s] 30 ft/s
TURN_RATE = math.radians(10.0)     # [rad/s]


@pytest.fixture(scope='module')
def params():
    return load_params('rmax')


@pytest.fixture(scope='module')
def model(params):
    return HelicopterModel(params)


@pytest.fixture(scope='module')
def plant(model):
    return JkPlantModel.from_helicopter(model)


def hold(position):
    cmd = TrajectoryCommand(tuple(position), (0.0, 0.0, 0.0))
    return lambda t: cmd


def rms(v):
    v = np.asarray(v)
    return float(np.sqrt(np.mean(np.sum(v ** 2, axis=1)) if v.ndim == 2 else np.mean(v ** 2)))


class TurnPath:
    """Straight legs joined by three 90 deg right turns at TURN_RATE, flown at V_TURN, level."""

    def __init__(self, legs=(8.0, 5.0, 5.0, 5.0)):
        turn_time = (math.pi / 2) / TURN_RATE
        self.segments = []             # (t0, t1, heading0 [rad], heading rate [rad/s], start NE)
        t, psi, p = 0.0, 0.0, np.zeros(2)
        for i, leg in enumerate(legs):
            for length, rate in ((leg, 0.0), (turn_time, TURN_RATE)):
                if rate and i == len(legs) - 1:
                    break
                self.segments.append((t, t + length, psi, rate, p.copy()))
                p = p + self._offset(length, psi, rate)
                t += length
                psi += rate * length
        self.duration = t

    @staticmethod
    def _offset(tau, psi0, rate):
        if rate == 0.0:
            return V_TURN * tau * np.array([math.cos(psi0), math.sin(psi0)])
        radius = V_TURN / rate
        psi = psi0 + rate * tau
        return radius * np.array([math.sin(psi) - math.sin(psi0), math.cos(psi0) - math.cos(psi)])

    def at(self, t):
        """Return (position NE [m], heading [rad], heading rate [rad/s]) at time ``t``."""
        for t0, t1, psi0, rate, p0 in self.segments:
            if t < t1 or t1 == self.duration:
                tau = t - t0
                return p0 + self._offset(tau, psi0, rate), psi0 + rate * tau, rate

    def command(self, t):
        p, psi, rate = self.at(t)
        c, s = math.cos(psi), math.sin(psi)
        return TrajectoryCommand((p[0], p[1], 0.0), (V_TURN * c, V_TURN * s, 0.0),
                                 (-s * V_TURN * rate, c * V_TURN * rate, 0.0), psi, rate)


def fly_turns(autopilot, model, duration=None):
    """Fly the turn path from trim at V_TURN; return (run, path, cross-track, speed error)."""
    path = TurnPath()
    x0 = trim(model, speed=V_TURN).state
    run = fly_autopilot(autopilot, model, path.command, duration or path.duration, x0)
    psi = run.heading_cmd
    err = run.follower_position[:, :2] - run.position_cmd[:, :2]
    cross = err[:, 0] * -np.sin(psi) + err[:, 1] * np.cos(psi)
    speed = np.hypot(run.follower_velocity[:, 0], run.follower_velocity[:, 1]) - V_TURN
    return run, path, cross, speed


# ------------------------------------------------------------------ hover
def test_hover_hold_still_air(model, plant):
    # Start disturbed: 0.5 m/s sideways and 3 deg of extra roll; 60 s of hover hold.
    ap = JkAutopilot(JkParams(), plant)
    x0 = trim(model).state.copy()
    x0[VEL][1] += 0.5
    x0[QUAT] = np.array([math.cos(0.5 * math.radians(6.75)), math.sin(0.5 * math.radians(6.75)),
                         0.0, 0.0])
    run = fly_autopilot(ap, model, hold((0.0, 0.0, 0.0)), 60.0, x0)
    error = run.follower_position - run.position_cmd
    assert rms(error) <= 0.3
    assert np.abs(error[run.t > 30.0]).max() < 0.05    # and it has settled
    assert np.all(np.isfinite(run.actuators))
    assert model.command_faults['clipped'] == 0


def test_hover_hold_in_wind_and_turbulence(params, plant):
    # 5 m/s wind from the South plus moderate Dryden turbulence (1.5, 1.5, 1.0 m/s RMS).
    wind = Wind(WindParams(steady_ned=(5.0, 0.0, 0.0), turbulence=True, sigma_u=1.5,
                           sigma_v=1.5, sigma_w=1.0, seed=7))
    windy = HelicopterModel(params, wind)
    ap = JkAutopilot(JkParams(), plant)
    run = fly_autopilot(ap, windy, hold((0.0, 0.0, 0.0)), 60.0, trim(windy).state)
    error = run.follower_position - run.position_cmd
    assert rms(error) <= 1.0
    assert ap.nn.w_norm <= ap.params.nn_w_max


# ------------------------------------------------------------------ steps
@pytest.mark.parametrize('target, axis', [((10.0, 0.0, 0.0), 0), ((0.0, 0.0, -5.0), 2)])
def test_step_response(model, plant, target, axis):
    ap = JkAutopilot(JkParams(), plant)
    run = fly_autopilot(ap, model, hold(target), 20.0, trim(model).state)
    size = abs(target[axis])
    progress = run.follower_position[:, axis] * math.copysign(1.0, target[axis])
    overshoot = progress.max() - size
    assert overshoot <= 0.10 * size
    assert progress[run.t >= 5.0].min() > 0.8 * size          # and it got there
    late = run.t >= 10.0
    assert np.abs(run.follower_position[late] - np.array(target)).max() <= 0.02 * size
    assert np.abs(run.follower_velocity[late]).max() <= 0.05           # no oscillation left
    assert np.abs(run.follower_euler[late, 2]).max() < math.radians(1.0)  # heading held


# ------------------------------------------------------------------ coordinated turns
def test_coordinated_turns_at_30_ft_s(model, plant):
    """50 s of simulated flight: one of the two longest tests."""
    ap = JkAutopilot(JkParams(), plant)
    run, path, cross, speed = fly_turns(ap, model)
    assert rms(cross) <= 1.0
    assert rms(speed) <= 0.3
    assert np.abs(run.follower_position[:, 2]).max() < 0.5
    # Bank: steady part of each turn (after 3 s in it) against the straight leg before it.
    coordinated = math.atan(V_TURN * TURN_RATE / G0)
    turns = [s for s in path.segments if s[3] > 0.0]
    for t0, t1, _, _, _ in turns:
        bank = run.follower_euler[run.window(t0 + 3.0, t1), 0].mean()
        level = run.follower_euler[run.window(t0 - 3.0, t0), 0].mean()
        assert bank - level == pytest.approx(coordinated, abs=math.radians(1.0))
    # Heading follows psi = course (paper Eq. 23 with psi = lambda).
    late = run.t > 5.0
    heading_error = np.angle(np.exp(1j * (run.follower_euler[late, 2] - run.heading_cmd[late])))
    assert np.abs(heading_error).max() < math.radians(5.0)


# ------------------------------------------------------------------ NN under model error
def test_nn_halves_the_tracking_error_under_model_error(params, plant):
    """Two 50 s runs (NN on and off): with the turns test, the longest of the suite."""
    body = params.body
    wrong = dataclasses.replace(params, body=dataclasses.replace(
        body, mass=1.2 * body.mass, ixx=1.3 * body.ixx, iyy=0.7 * body.iyy, izz=1.3 * body.izz))
    heavy = HelicopterModel(wrong)
    bad_plant = plant.replace(b_hat=plant.b_hat @ np.diag([1.5, 0.5, 1.5]))
    errors, nets = {}, {}
    for nn in (False, True):
        ap = JkAutopilot(JkParams(nn_enabled=nn), bad_plant)
        run, _, _, _ = fly_turns(ap, heavy)
        errors[nn] = rms(run.follower_position - run.position_cmd)
        nets[nn] = ap
    assert errors[True] * 2.0 <= errors[False]
    assert errors[True] < 0.6
    nn = nets[True].nn
    assert 0.1 < nn.w_norm <= nets[True].params.nn_w_max
    assert nn.v_norm <= nets[True].params.nn_v_max


# ------------------------------------------------------------------ PCH
def test_collective_saturation_does_not_wind_up_the_weights(params):
    # Only 0.01 rad of collective above hover trim: a 10 m climb command saturates it.
    hover = trim(HelicopterModel(params))
    act = dataclasses.replace(params.actuators, collective_max=hover.controls[0] + 0.01)
    limited = HelicopterModel(dataclasses.replace(params, actuators=act))
    plant = JkPlantModel.from_helicopter(limited)
    peak = {}
    for hedge in (True, False):
        ap = JkAutopilot(JkParams(hedge=hedge), plant)
        run = fly_autopilot(ap, limited, hold((0.0, 0.0, -10.0)), 20.0, hover.state)
        saturated = np.mean(run.actuators[:, 0] >= act.collective_max - 1e-12)
        assert saturated > 0.2
        peak[hedge] = run.autopilot['nn_w_norm'].max()
        if hedge:
            # The reference model waits for the vehicle: small error, and it still climbs.
            assert np.abs(run.autopilot['p_rm'] - run.follower_position).max() < 0.3
            assert run.follower_position[-1, 2] == pytest.approx(-10.0, abs=0.2)
    assert peak[True] < 2.0
    assert peak[False] > 5.0 * peak[True]


# ------------------------------------------------------------------ guidance-style command
def test_eq23_command_from_hover_with_the_windup_guard(model, plant):
    # Paper Eq. 23 as the guidance sends it: P_com = integral of V_com, psi = lambda_A, no
    # acceleration feed-forward. V_com steps from 0 to 30 ft/s towards North-East at t = 1 s,
    # and P_com starts 30 m ahead, so the 50 ft guard has to hold the error down at first.
    lam = math.radians(45.0)
    axis = np.array([math.cos(lam), math.sin(lam), 0.0])

    def command(t):
        v = V_TURN if t >= 1.0 else 0.0
        p = (30.0 + V_TURN * max(t - 1.0, 0.0)) * axis
        return TrajectoryCommand(tuple(p), tuple(v * axis), heading=lam)

    ap = JkAutopilot(JkParams(), plant)
    run = fly_autopilot(ap, model, command, 30.0, trim(model).state)
    guard = run.autopilot['guard_active']
    assert guard[:100].all() and not guard[run.t > 20.0].any()
    late = run.t > 22.0
    speed = run.follower_velocity[late] @ axis
    assert np.abs(speed - V_TURN).max() < 0.2
    assert np.abs(run.follower_position[late] - run.position_cmd[late]).max() < 0.3
    heading_error = np.angle(np.exp(1j * (run.follower_euler[late, 2] - lam)))
    assert np.abs(heading_error).max() < math.radians(2.0)


@pytest.mark.parametrize('heading_deg', [179.0, -179.0])
def test_pirouette_in_hover_holds_position(model, plant, heading_deg):
    # A near-180 deg heading command turns the short way at the limited lead, without tilting
    # the rotor the wrong way (tilt and yaw stay separable in the quaternion error).
    psi = math.radians(heading_deg)
    cmd = TrajectoryCommand((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), heading=psi)
    ap = JkAutopilot(JkParams(), plant)
    run = fly_autopilot(ap, model, lambda t: cmd, 10.0, trim(model).state)
    yaw_rate = run.follower_rates[:, 2]
    assert np.sign(yaw_rate[np.argmax(np.abs(yaw_rate))]) == math.copysign(1.0, heading_deg)
    assert np.abs(yaw_rate).max() < 0.75
    assert np.abs(run.follower_position).max() < 0.3
    late = run.t > 7.0
    heading_error = np.angle(np.exp(1j * (run.follower_euler[late, 2] - psi)))
    assert np.abs(heading_error).max() < math.radians(1.0)


def test_the_autopilot_flies_on_what_nav_fn_shows(model, plant):
    # A navigation bias of 1 m North: the autopilot holds the *seen* position, so the truth
    # settles 1 m South of the command.
    def biased(t, nav):
        return nav.replace(position_ned=nav.position_ned + np.array([1.0, 0, 0]))

    ap = JkAutopilot(JkParams(), plant)
    run = fly_autopilot(ap, model, hold((0.0, 0.0, 0.0)), 15.0, trim(model).state, nav_fn=biased)
    np.testing.assert_allclose(run.follower_position[-1], [-1.0, 0.0, 0.0], atol=0.05)
    np.testing.assert_allclose(run.position_cmd[-1], 0.0)


def test_sideways_flight_at_30_ft_s_with_the_nose_north(model, plant):
    # Guidance variant (a) of docs/paper-notes.md §4.8 can fly off the nose: 30 ft/s due East,
    # heading North. The trim schedule sees no forward speed, so the NN has to learn the fin and
    # tail-rotor trim (without it the nose weathervanes ~50 deg and the error is metres).
    east = np.array([0.0, 1.0, 0.0])

    def command(t):
        ramp = min(t / 5.0, 1.0)
        along = 0.5 * V_TURN * t * t / 5.0 if t < 5.0 else V_TURN * (t - 2.5)
        return TrajectoryCommand(tuple(along * east), tuple(ramp * V_TURN * east),
                                 tuple((V_TURN / 5.0 if t < 5.0 else 0.0) * east), 0.0)

    ap = JkAutopilot(JkParams(), plant)
    run = fly_autopilot(ap, model, command, 30.0, trim(model).state)
    late = run.t > 15.0
    assert rms(run.follower_position[late] - run.position_cmd[late]) < 0.1
    assert np.abs(run.follower_euler[late, 2]).max() < math.radians(2.0)
