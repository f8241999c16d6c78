"""
The autopilot node in-process (point mass), with its own rclpy context and domain.

Stale guidance commands are held, then the hover fallback, then the recovery.
"""

from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.frames import quat_from_euler
from aff_common.ros.conversions import (odometry_from_state, set_stamp, TrajectoryCommand,
                                        trajectory_from_command)
from aff_common.ros.domain import DomainLease
from aff_common.ros.qos import DATA_QOS
from aff_common.state import VehicleState
from aff_autopilot.autopilot_node import AutopilotNode

TICK = 10_000_000  # the autopilot's 100 Hz [ns]; guidance commands every second tick


@pytest.fixture
def harness():
    lease = DomainLease()
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    node = AutopilotNode(context=context, namespace='/follower', parameter_overrides=[
        Parameter('command_age_limit_s', value=0.05)])  # 5 ticks
    peer = rclpy.create_node('autopilot_test_peer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(peer)
    nav = peer.create_publisher(Odometry, '/follower/nav/odom', DATA_QOS)
    cmd = peer.create_publisher(MultiDOFJointTrajectory, '/follower/guidance/command', DATA_QOS)
    got = []
    peer.create_subscription(JointState, '/follower/actuators', got.append, DATA_QOS)

    def spin_until(condition, timeout=10.0):
        deadline = peer.get_clock().now().nanoseconds + timeout * 1e9
        while not condition():
            assert peer.get_clock().now().nanoseconds < deadline, 'timed out'
            executor.spin_once(timeout_sec=0.05)

    spin_until(lambda: nav.get_subscription_count() == cmd.get_subscription_count() == 1
               and node._outputs['/follower/actuators'].get_subscription_count() == 1)
    yield node, nav, cmd, got, spin_until
    executor.shutdown()
    node.destroy_node()
    peer.destroy_node()
    rclpy.try_shutdown(context=context)
    lease.release()


def test_stale_commands_are_held_then_the_vehicle_hovers_and_recovers(harness):
    node, nav, cmd, got, spin_until = harness
    forward = TrajectoryCommand([10.0, 0.0, -20.0], [5.0, 0.0, 0.0], [0.0] * 3, 0.0)
    gap = MultiDOFJointTrajectory()
    gap.header.frame_id = 'datalink/gap'
    for k in range(30):
        north = 0.1 * k  # the vehicle creeps North
        nav.publish(odometry_from_state(k * TICK, 'follower/base_link', VehicleState(
            [north, 0.0, -20.0], [0.0] * 3, quat_from_euler(0.0, 0.0, 0.0), [0.0] * 3)))
        if k % 2 == 0:
            if k == 0 or k >= 20:  # a command at 0 and from 0.2 s on; gaps in between
                cmd.publish(trajectory_from_command(k * TICK, forward))
            else:
                set_stamp(gap.header.stamp, k * TICK)
                cmd.publish(gap)
    spin_until(lambda: len(got) == 30)
    v_north = [dict(zip(m.name, m.position))['velocity_north'] for m in got]
    # tick 0: no command yet (hold); 1-2: the command of tick 0; 3-7: held (age 1..5 ticks)
    assert v_north[0] == 0.0
    tracking = [5.0 + min(0.5 * (10.0 - 0.1 * k), 0.5 * 10.0) for k in range(30)]
    for k in range(1, 8):
        assert v_north[k] == pytest.approx(tracking[k]), k
    # 8-20: hover hold at the position of tick 8 (0.8 m North): back towards it
    for k in range(8, 21):
        assert v_north[k] == pytest.approx(0.5 * (0.8 - 0.1 * k)), k
    # from tick 21 the fresh command of tick 20 again
    for k in range(21, 30):
        assert v_north[k] == pytest.approx(tracking[k]), k
    assert node.tick.fallback_ticks == 13 and node.rejected == {}


def test_a_commanded_heading_rate_leads_the_point_mass_heading(harness):
    """The command's heading rate (its angular z on the wire) reaches the tracker's lead."""
    node, nav, cmd, got, spin_until = harness
    turning = TrajectoryCommand([0.0, 0.0, -20.0], [5.0, 0.0, 0.0], [0.0] * 3, 0.3, 0.2)
    for k in range(4):
        nav.publish(odometry_from_state(k * TICK, 'follower/base_link', VehicleState(
            [0.0, 0.0, -20.0], [0.0] * 3, quat_from_euler(0.0, 0.0, 0.0), [0.0] * 3)))
        if k % 2 == 0:
            cmd.publish(trajectory_from_command(k * TICK, turning))
    spin_until(lambda: len(got) == 4)
    heading = [dict(zip(m.name, m.position))['heading'] for m in got]
    # tick 0 holds the current heading; from tick 1 the command, led by 0.5 s x 0.2 rad/s
    assert heading[0] == 0.0
    assert heading[1:] == [pytest.approx(0.3 + 0.5 * 0.2, abs=1e-12)] * 3
