"""
The guidance node in-process, with its own rclpy context and domain.

Lockstep behaviour, the command equals the core law's, and NaN inputs are rejected and counted.
"""

import math

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.frames import quat_from_euler
from aff_common.ros.conversions import (command_from_trajectory, odometry_from_state,
                                        point_from_relative_position)
from aff_common.ros.qos import DATA_QOS
from aff_common.ros.testing import NodeHarness
from aff_common.state import VehicleState
from aff_guidance.guidance import make_guidance
from aff_guidance.guidance_node import GuidanceNode
from aff_guidance.interface import GuidanceMeasurement
from aff_guidance.params import GuidanceParams

TICK = 20_000_000  # 50 Hz [ns]


class Harness(NodeHarness):
    """A GuidanceNode and a test node sharing one private context."""

    def __init__(self, **params):
        super().__init__(GuidanceNode, params, 'guidance_test_peer')
        self.los_pub = self.peer.create_publisher(PointStamped, '/follower/los', DATA_QOS)
        self.nav_pub = self.peer.create_publisher(Odometry, '/follower/nav/odom', DATA_QOS)
        self.commands, self.states = [], []
        command_sub = self.peer.create_subscription(
            MultiDOFJointTrajectory, '/follower/guidance/command', self.commands.append,
            DATA_QOS)
        self.peer.create_subscription(JointState, '/follower/guidance/state',
                                      self.states.append, DATA_QOS)
        self.spin_until(lambda: self.los_pub.get_subscription_count() == 1
                        and self.nav_pub.get_subscription_count() == 1
                        and command_sub.get_publisher_count() == 1)

    def publish_nav(self, t_ns, north, east, heading, position=None):
        state = VehicleState(position if position is not None else [north, east, -20.0],
                             [0.0, 0.0, 0.0], quat_from_euler(0.0, 0.0, heading), [0.0] * 3)
        self.nav_pub.publish(odometry_from_state(t_ns, 'follower/base_link', state))

    def publish_los(self, t_ns, relative_ned):
        self.los_pub.publish(point_from_relative_position(t_ns, relative_ned))


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


def test_a_tick_waits_for_every_input_and_matches_the_core_law(harness):
    """Lockstep: no command until both inputs of the tick arrived; then the law's output."""
    law = make_guidance(GuidanceParams())
    relative = np.array([60.96, 0.0, 20.0])  # leader 200 ft North, 20 m below
    harness.publish_los(0, relative)
    harness.spin_for(0.3)
    assert harness.commands == []
    harness.publish_nav(0, -60.96, 0.0, 0.0)
    harness.spin_until(lambda: len(harness.commands) == 1)
    # Tick 1 arrives in the other order: the stamp, not the arrival, pairs the inputs.
    harness.publish_nav(TICK, -60.9, 0.0, 0.0)
    harness.publish_los(TICK, relative - [0.06, 0.0, 0.0])
    harness.spin_until(lambda: len(harness.commands) == len(harness.states) == 2)

    for k, (north, rel) in enumerate([(-60.96, relative), (-60.9, relative - [0.06, 0, 0])]):
        expected = law.step(k * 0.02, 0.02, GuidanceMeasurement(
            range=math.hypot(rel[0], rel[1]), los_angle=math.atan2(rel[1], rel[0]),
            position_ne=np.array([north, 0.0]), velocity_ne=np.zeros(2), heading=0.0))
        got = command_from_trajectory(harness.commands[k])
        np.testing.assert_allclose(got.position_ned[:2], expected.position_cmd_ne, atol=1e-9)
        np.testing.assert_allclose(got.velocity_ned[:2], expected.velocity_cmd_ne, atol=1e-9)
        assert got.heading == pytest.approx(expected.heading_cmd, abs=1e-9)
    signals = dict(zip(harness.states[1].name, harness.states[1].position))
    assert signals['R_com'] == pytest.approx(30.48)
    assert signals['R'] == pytest.approx(60.9)


def test_nan_inputs_are_rejected_counted_and_never_propagated(harness):
    """A NaN nav sample and a NaN (dropped) LOS sample: counted, finite commands go on."""
    harness.publish_nav(0, -60.96, 0.0, 0.0)
    harness.publish_los(0, [60.96, 0.0, 20.0])
    harness.publish_nav(TICK, -60.9, 0.0, 0.0, position=[math.nan, 0.0, -20.0])
    harness.publish_los(TICK, [60.9, 0.0, 20.0])
    harness.publish_nav(2 * TICK, -60.8, 0.0, 0.0)
    harness.publish_los(2 * TICK, None)  # dropout: NaN point
    harness.spin_until(lambda: len(harness.commands) == 3)
    assert harness.node.rejected['/follower/nav/odom'] == 1
    assert harness.node.tick.los_missing == 1
    for msg in harness.commands:
        c = command_from_trajectory(msg)
        assert c is not None and np.all(np.isfinite(c.position_ned))


def test_stale_navigation_is_held_then_falls_back_and_recovers():
    """A downlink outage: the last sample for 0.1 s, then no command; back with the data."""
    h = Harness(nav_age_limit_s=0.1)  # 5 ticks
    try:
        gap = Odometry()
        gap.header.frame_id = 'datalink/gap'
        for k in range(20):
            h.publish_los(k * TICK, [60.96 - 0.01 * k, 0.0, 20.0])
            if 1 <= k <= 10:  # ticks 1..10: nothing over the link
                gap.header.stamp.sec, gap.header.stamp.nanosec = divmod(k * TICK, 10**9)
                h.nav_pub.publish(gap)
            else:
                h.publish_nav(k * TICK, -60.96 + 0.01 * k, 0.0, 0.0)
        h.spin_until(lambda: len(h.commands) == len(h.states) == 20)
        commands = [command_from_trajectory(m) for m in h.commands]
        # held for ticks 1..5 (age 1..5 ticks <= 0.1 s), no command at ticks 6..10
        assert [k for k, c in enumerate(commands) if c is None] == list(range(6, 11))
        assert all(m.header.frame_id == 'datalink/gap' for m in h.commands[6:11])
        holds = [dict(zip(m.name, m.position))['hold'] for m in h.states]
        assert holds == [0.0] * 6 + [2.0] * 5 + [0.0] * 9
        assert h.node.tick.fallback_ticks == 5 and h.node.rejected == {}
        # the law is frozen in the fallback: the weights and R_com are those of tick 5
        s5, s8 = (dict(zip(h.states[k].name, h.states[k].position)) for k in (5, 8))
        assert s8['W_norm'] == s5['W_norm'] and s8['R_com'] == s5['R_com']
    finally:
        h.close()


def test_a_leader_out_of_view_is_held_then_falls_back_and_recovers():
    """LOS dropouts (the camera's leader out of view): the law's hold, then no command."""
    h = Harness(los_age_limit_s=0.1)  # 5 ticks
    try:
        for k in range(20):
            h.publish_nav(k * TICK, -60.96 + 0.01 * k, 0.0, 0.0)
            h.publish_los(k * TICK, None if 3 <= k <= 12 else [60.96 - 0.01 * k, 0.0, 20.0])
        h.spin_until(lambda: len(h.commands) == len(h.states) == 20)
        holds = [dict(zip(m.name, m.position))['hold'] for m in h.states]
        # the law's own hold for 5 ticks, then the fallback until the leader is back
        assert holds == [0.0] * 3 + [1.0] * 5 + [2.0] * 5 + [0.0] * 7
        commands = [command_from_trajectory(m) for m in h.commands]
        assert [k for k, c in enumerate(commands) if c is None] == list(range(8, 13))
        assert h.node.tick.los_missing == 10 and h.node.tick.fallback_ticks == 5
        assert h.node.rejected == {}  # a dropout is no measurement, not a bad message
        # restarted from the fresh sample: the command filter starts at the measured range
        # (e = R - R_c = 0), where it had drifted from it before the dropout
        s2, s13 = (dict(zip(h.states[k].name, h.states[k].position)) for k in (2, 13))
        assert s2['e'] != 0.0 and s13['e'] == 0.0
    finally:
        h.close()


def test_the_3d_law_commands_the_vertical_channel_from_the_los_elevation():
    """
    ``vertical_mode: offset`` (docs/guidance-3d.md): the LOS sample's height reaches the law.

    The leader 10 m above the follower: the node's command climbs (Down velocity < 0) and
    equals the core law fed the elevation of the same sample; the planar default holds Down.
    """
    law = make_guidance(GuidanceParams(vertical_mode='offset'))
    h = Harness(vertical_mode='offset')
    try:
        relative = np.array([30.0, 5.0, -10.0])            # NED: leader 10 m above
        for k in range(3):
            h.publish_nav(k * TICK, -30.0, 0.0, 0.0)
            h.publish_los(k * TICK, relative)
        h.spin_until(lambda: len(h.commands) == len(h.states) == 3)
        for k in range(3):
            r = math.hypot(relative[0], relative[1])
            expected = law.step(k * 0.02, 0.02, GuidanceMeasurement(
                range=r, los_angle=math.atan2(relative[1], relative[0]),
                position_ne=np.array([-30.0, 0.0]), velocity_ne=np.zeros(2), heading=0.0,
                elevation=math.atan2(10.0, r), down=-20.0, velocity_down=0.0))
            got = command_from_trajectory(h.commands[k])
            np.testing.assert_allclose(got.position_ned[:2], expected.position_cmd_ne,
                                       atol=1e-9)
            np.testing.assert_allclose(
                [got.position_ned[2], got.velocity_ned[2], got.accel_ned[2]],
                expected.vertical, atol=1e-9)
        assert command_from_trajectory(h.commands[2]).velocity_ned[2] < 0.0   # climbing
        signals = dict(zip(h.states[2].name, h.states[2].position))
        assert signals['Z'] == pytest.approx(10.0) and signals['S_com'] == pytest.approx(30.48)
    finally:
        h.close()


def test_the_planar_default_holds_the_initial_altitude(harness):
    relative = np.array([30.0, 5.0, -10.0])
    for k in range(2):
        harness.publish_nav(k * TICK, -30.0, 0.0, 0.0, position=[-30.0, 0.0, -20.0 - k])
        harness.publish_los(k * TICK, relative)
    harness.spin_until(lambda: len(harness.commands) == 2)
    for msg in harness.commands:
        c = command_from_trajectory(msg)
        assert c.position_ned[2] == -20.0 and c.velocity_ned[2] == 0.0
        assert c.accel_ned[2] == 0.0
    assert 'Z' not in harness.states[-1].name
