"""
The autopilot node (the paper's primary flight computer).

Ticks at its rate (default 100 Hz) on ``/follower/nav/odom`` (same tick) and
``/follower/guidance/command`` (the newest command stamped strictly before the tick: a
real computer's one-sample delay, which also lets guidance and autopilot run in
parallel) and publishes ``/follower/actuators`` (sensor_msgs/JointState).

Fidelity ``point_mass``: the tracking law of :mod:`aff_autopilot.point_mass_tracker`,
channels ``velocity_north`` [m/s], ``velocity_east`` [m/s], ``heading`` [rad, from North,
clockwise]. Before the first command it holds: zero velocity, current heading. A
rejected command (NaN/Inf) keeps the last valid one. The helicopter autopilot comes in a
later issue behind the same topics.
"""

from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.ros.conversions import (command_from_trajectory, joint_state_from_channels,
                                        state_from_odometry)
from aff_common.ros.simnode import SimNode, run_node
from aff_common.schema import NodeSchema

from .point_mass_tracker import PointMassTracker, TrackerParams


SCHEMA = NodeSchema('autopilot', {
    'command_rate_hz': (50.0, 'rate of the guidance command [Hz]'),
}, {'': TrackerParams})


def build(values):
    """Validate the autopilot parameters; return TrackerParams (raises ConfigError)."""
    return TrackerParams.from_config(SCHEMA.section(values, ''))


class AutopilotNode(SimNode):
    """Turns the guidance command into actuator commands."""

    def __init__(self, **kwargs):
        super().__init__('autopilot', 100.0, **kwargs)
        values = self.declare_schema(SCHEMA)
        self.tracker = PointMassTracker(build(values))
        command_rate = SCHEMA.scalar(values, 'command_rate_hz')
        self._command = None
        self._pub = self.add_output('/follower/actuators', JointState)
        self.add_input('/follower/guidance/command', MultiDOFJointTrajectory,
                       command_from_trajectory, 'previous', command_rate)
        self.add_input('/follower/nav/odom', Odometry, state_from_odometry)
        self.start_schedule()

    def on_tick(self, t_ns, inputs):
        """Publish the actuator command of tick t."""
        nav = inputs['/follower/nav/odom']
        if nav is None:
            nav = self._last_nav
        self._last_nav = nav
        if nav is None:
            return
        if inputs['/follower/guidance/command'] is not None:
            self._command = inputs['/follower/guidance/command']
        c = self._command
        if c is None:
            velocity, heading = (0.0, 0.0), nav.heading
        else:
            velocity, heading = self.tracker.step(
                c.position_ned[:2], c.velocity_ned[:2], c.heading,
                nav.position_ned[:2], nav.velocity_ned[:2], nav.heading)
        self._pub.publish(joint_state_from_channels(t_ns, {
            'velocity_north': velocity[0], 'velocity_east': velocity[1], 'heading': heading}))

    _last_nav = None


def main(args=None):
    """Run the autopilot node."""
    raise SystemExit(run_node(lambda: AutopilotNode(), args))


if __name__ == '__main__':
    main()
