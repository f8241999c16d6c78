"""
The paper loop with the helicopter: guidance (50 Hz) -> JK autopilot (100 Hz) -> 6-DOF plant.

The schedule is the ROS graph's (the guidance tick at t uses the state at t; the autopilot
flies each guidance command from the next tick on, a one-sample delay). 70 s of the paper's
box scenario cover the hover start, the leader's acceleration, a straight leg and the first
10 deg/s turn. The autopilot runs the paper loop's configuration PAPER_LOOP_JK (what the
orchestrator sets for ``--plant helicopter``). With the default ``nn_q_outer = 1`` the loop fell
into a 1.6 s pitch/roll limit cycle (pitch swinging 33 deg peak to peak on the 30-40 s straight
leg, bank 22 deg in the turn, heading 12 deg off lambda_A); this test is its regression guard.
The longest test of the package (70 s).
"""

import math

import numpy as np
import pytest

from aff_autopilot.jk_autopilot import JkAutopilot, JkParams, JkPlantModel, TrajectoryCommand
from aff_common.frames import wrap_angle
from aff_common.units import FT
from aff_guidance.guidance import GuidanceMeasurement, GuidanceParams, make_guidance
from aff_sim.helicopter import HelicopterModel, load_params
from aff_sim.helicopter.atmosphere import WindParams
from aff_sim.leader import LeaderTrajectory, paper_box
from aff_sim.plant_backends import HelicopterBackend

ALTITUDE = 20.0                    # [m]
PAPER_LOOP_JK = {'nn_q_outer': 0.2}


def fly_paper_loop(duration, jk=None):
    """Return per-guidance-tick arrays t [s], R [m], roll, pitch [rad], heading - LOS [rad]."""
    law = make_guidance(GuidanceParams.from_config({'velocity_direction': 'heading'}))
    plant = HelicopterBackend('rmax', WindParams(), -200.0 * FT, 0.0, ALTITUDE, 0.0)
    model = HelicopterModel(load_params('rmax'))
    ap = JkAutopilot(JkParams.from_config(jk or {}), JkPlantModel.from_helicopter(model))
    leader = LeaderTrajectory(paper_box())
    active = None
    hold = None
    rows = []
    for k in range(int(round(duration * 100))):
        t = 0.01 * k
        st = plant.vehicle_state()
        new = None
        if k % 2 == 0:
            lead = leader.state(t)
            dn = lead.position_ned[0] - st.position_ned[0]
            de = lead.position_ned[1] - st.position_ned[1]
            los = math.atan2(de, dn)
            new = law.step(t, 0.02, GuidanceMeasurement(
                math.hypot(dn, de), los, st.position_ned[:2], st.velocity_ned[:2], st.heading))
            roll, pitch, yaw = st.euler
            rows.append((t, math.hypot(dn, de), roll, pitch, float(wrap_angle(yaw - los))))
        if active is None:
            if hold is None:
                hold = TrajectoryCommand(st.position_ned.copy(), (0.0, 0.0, 0.0),
                                         heading=st.heading)
            cmd = hold
        else:
            cmd = TrajectoryCommand([*active.position_cmd_ne, -ALTITUDE],
                                    [*active.velocity_cmd_ne, 0.0],
                                    [*active.accel_cmd_ne, 0.0], active.heading_cmd)
        ap.step(t, 0.01, cmd, st)
        plant.step(ap.command_dict(), 0.01)
        if new is not None:
            active = new
    return np.array(rows).T


@pytest.fixture(scope='module')
def run():
    return fly_paper_loop(70.0, PAPER_LOOP_JK)


def test_attitudes_stay_within_the_paper_axes(run):
    t, _, roll, pitch, _ = run
    late = t > 15.0
    # paper-notes 6.3 item 6: bank <= 15 deg in the turns (coordinated 9.3 deg plus the 3.8 deg
    # hover-trim roll), pitch <= 20 deg; the start-up transient is excluded.
    assert np.degrees(np.abs(roll[late])).max() <= 15.0
    assert np.degrees(np.abs(pitch[late])).max() <= 15.0


def test_no_limit_cycle_on_the_straight_leg(run):
    # 30-40 s: the leader drives straight at 30 ft/s, the follower holds 30 ft/s behind it;
    # the level-flight trim pitch is a few degrees. The limit cycle swung pitch by +-19 deg.
    t, _, roll, pitch, _ = run
    leg = (t >= 30.0) & (t < 40.0)
    assert np.degrees(np.ptp(pitch[leg])) <= 5.0
    assert np.degrees(np.ptp(roll[leg])) <= 5.0


def test_range_and_heading_tracking(run):
    t, big_r, _, _, heading_error = run
    settled = t > 30.0
    error = big_r[settled] / FT - 100.0
    assert np.abs(error).max() <= 5.0                    # acceptance: 20 ft
    assert math.sqrt(float(np.mean(error ** 2))) <= 2.0   # acceptance: 6 ft
    assert np.degrees(np.abs(heading_error[t > 15.0])).max() <= 10.0
