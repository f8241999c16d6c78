"""
The paper loop with the helicopter: guidance (50 Hz) -> JK autopilot (100 Hz) -> 6-DOF plant.

Flown in one process by aff_bringup.loop.fly_formation, on the ROS graph's schedule
(the guidance tick at t uses the state at t; the autopilot flies each guidance command from
the next tick on, a one-sample delay) and with the graph's autopilot values
(jk_autopilot.PAPER_LOOP). 70 s of the paper's box scenario cover the hover start, the
leader's acceleration, a straight leg and the first 10 deg/s turn. With the default
``nn_q_outer = 1`` the loop fell into a 1.6 s pitch/roll limit cycle (pitch swinging 33 deg
peak to peak on the 30-40 s straight leg, bank 22 deg in the turn, heading 12 deg off
lambda_A); this test is its regression guard. The longest test of the package (70 s).
"""

import math

import numpy as np
import pytest

from aff_common.frames import wrap_angle
from aff_common.units import FT
from aff_bringup.loop import fly_formation


@pytest.fixture(scope='module')
def run():
    """Per guidance tick: t [s], R [m], roll, pitch [rad], heading - LOS angle [rad]."""
    r = fly_formation('helicopter', 70.0)
    roll, pitch, heading = r.at_guidance_ticks(r.follower_euler).T
    return r.t_guidance, r.range, roll, pitch, wrap_angle(heading - r.los_azimuth)


def test_attitudes_stay_within_the_paper_axes(run):
    t, _, roll, pitch, _ = run
    late = t > 15.0
    # docs/paper-notes.md §6.3 item 6: bank <= 15 deg in the turns (coordinated 9.3 deg plus the
    # 3.8 deg hover-trim roll), pitch <= 20 deg; the start-up transient is excluded.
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
