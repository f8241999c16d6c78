"""
The plant node in-process (own context and domain), both fidelities, in lockstep.

It waits for /sim/start, then advances exactly one step per actuator command, holds the last
valid command when one is rejected, and the helicopter hovers on its trim controls.
"""

import math

from nav_msgs.msg import Odometry
import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from aff_common.ros.conversions import joint_state_from_channels, state_from_odometry
from aff_common.ros.qos import DATA_QOS, LATCHED_QOS
from aff_common.ros.testing import NodeHarness
from aff_sim.plant_node import PlantNode

STEP = 10_000_000  # 100 Hz [ns]


class Harness(NodeHarness):
    def __init__(self, fidelity):
        super().__init__(PlantNode, {'fidelity': fidelity, 'duration': 1.0}, 'plant_test_peer')
        self.odom, self.clock, self.rotor, self.status = [], [], [], []
        self.peer.create_subscription(Odometry, '/follower/odom', self.odom.append, DATA_QOS)
        self.peer.create_subscription(Clock, '/clock', self.clock.append, DATA_QOS)
        self.peer.create_subscription(JointState, '/follower/rotor_state', self.rotor.append,
                                      DATA_QOS)
        self.peer.create_subscription(String, '/sim/status', self.status.append, LATCHED_QOS)
        self.actuators = self.peer.create_publisher(JointState, '/follower/actuators', DATA_QOS)
        self.start = self.peer.create_publisher(String, '/sim/start', LATCHED_QOS)
        self.spin_until(lambda: self.actuators.get_subscription_count() == 1
                        and self.node._outputs['/follower/odom'].get_subscription_count() >= 1)



@pytest.fixture
def harness(request):
    h = Harness(request.param)
    yield h
    h.close()


@pytest.mark.parametrize('harness', ['point_mass'], indirect=True)
def test_point_mass_plant_steps_once_per_command_and_holds_rejected_ones(harness):
    harness.executor.spin_once(timeout_sec=0.2)
    assert harness.odom == []  # nothing before /sim/start
    harness.start.publish(String(data='start'))
    harness.spin_until(lambda: len(harness.odom) == 1)
    command = {'velocity_north': 2.0, 'velocity_east': 0.0, 'heading': 0.0}
    harness.actuators.publish(joint_state_from_channels(0, command))
    harness.spin_until(lambda: len(harness.odom) == 2)
    bad = dict(command, velocity_north=math.nan)
    harness.actuators.publish(joint_state_from_channels(STEP, bad))
    harness.spin_until(lambda: len(harness.odom) == len(harness.clock) == 3)
    assert harness.node.rejected['/follower/actuators'] == 1
    v = [state_from_odometry(m).velocity_ned[0] for m in harness.odom]
    # First-order lag tau_v = 2 s toward 2 m/s, 0.01 s steps; the NaN step held 2 m/s.
    assert v[1] == pytest.approx(2.0 * (1 - math.exp(-0.01 / 2.0)), rel=1e-6)
    assert v[2] == pytest.approx(2.0 * (1 - math.exp(-0.02 / 2.0)), rel=1e-6)
    assert [c.clock.nanosec for c in harness.clock] == [0, STEP, 2 * STEP]


@pytest.mark.parametrize('harness', ['helicopter'], indirect=True)
def test_helicopter_plant_hovers_on_its_trim_controls_and_reports_the_rotor(harness):
    harness.start.publish(String(data='start'))
    trim = harness.node.tick.backend.hold_command()
    for k in range(101):  # 1 s, then 'finished'
        harness.spin_until(lambda k=k: len(harness.odom) == k + 1)
        harness.actuators.publish(joint_state_from_channels(k * STEP, trim))
    harness.spin_until(lambda: any(s.data.startswith('finished') for s in harness.status))
    first, last = (state_from_odometry(m) for m in (harness.odom[0], harness.odom[-1]))
    assert first.position_ned[2] == pytest.approx(-20.0)
    assert abs(last.position_ned[2] - first.position_ned[2]) < 0.01  # trimmed: no drift
    assert math.degrees(first.euler[0]) == pytest.approx(3.8, abs=0.5)  # tail-rotor bank
    rotor = dict(zip(harness.rotor[-1].name, harness.rotor[-1].position))
    weight = 80.0 * 9.80665
    assert 0.95 * weight < rotor['thrust_main'] < 1.1 * weight
    assert rotor['command_faults'] == 0.0
