"""The guidance node's tick without ROS: the LOS of a relative position, holds, fall-back."""

import math

import numpy as np
import pytest

from aff_common.frames import quat_from_euler
from aff_common.state import VehicleState
from aff_common.tick import NO_SAMPLE
from aff_guidance.guidance_tick import GuidanceTick, los_from_relative_position, NO_LOS
from aff_guidance.params import GuidanceParams

PERIOD = 20_000_000  # 50 Hz [ns]


def nav(north):
    return VehicleState([north, 0.0, -20.0], [0.0, 0.0, 0.0], quat_from_euler(0.0, 0.0, 0.0),
                        [0.0] * 3)


def test_the_los_of_a_relative_position():
    """Leader 30 m North, 40 m East, 10 m above: horizontal range, bearing, elevation up."""
    r, lam, elevation = los_from_relative_position(np.array([30.0, 40.0, -10.0]))
    assert r == 50.0 and lam == pytest.approx(math.atan2(40.0, 30.0))
    assert elevation == pytest.approx(math.atan2(10.0, 50.0))
    assert los_from_relative_position(None) is los_from_relative_position(NO_SAMPLE) is NO_LOS


def test_no_navigation_falls_back_then_a_stale_one_is_held_up_to_its_limit():
    tick = GuidanceTick(GuidanceParams(), PERIOD, nav_age_limit_s=0.04, los_age_limit_s=2.0)
    rel = np.array([60.96, 0.0, 0.0])
    out = tick.tick(0, rel, NO_SAMPLE)  # nothing over the link yet: a gap, hold = 2
    assert out['command'] is None and out['state'] == {'hold': 2.0, 'los_missing': 0.0}
    assert tick.tick(PERIOD, rel, nav(-60.96))['command'] is not None
    commands = [tick.tick(k * PERIOD, rel, NO_SAMPLE)['command'] for k in range(2, 6)]
    assert [c is None for c in commands] == [False, False, True, True]  # 2 ticks = 0.04 s
    assert tick.counters() == {'los_missing': 0, 'fallback_ticks': 3}
