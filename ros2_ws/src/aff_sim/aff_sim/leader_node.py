"""
The leader node: the scripted ground vehicle's truth on ``odom``.

The graph starts it in ``/leader``, so it publishes ``/leader/odom``.

Ticks on ``/clock`` at its own rate (default 50 Hz) and publishes the exact
closed-form state of :class:`aff_sim.leader.LeaderTrajectory` (map ENU, twist in the
``leader/base_link`` FLU frame): the tick is :class:`aff_sim.leader.LeaderTick`.

Parameters: ``scenario`` (a name from :data:`aff_sim.leader.SCENARIOS` or a YAML path),
``initial_north``/``initial_east`` [m], ``initial_heading_deg`` [deg, from North].
"""

import math

from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from aff_common.config import check_number
from aff_common.ros.conversions import odometry_writer
from aff_common.ros.simnode import run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema

from .leader import LeaderTick, LeaderTrajectory, load_scenario, SCENARIOS


SCHEMA = NodeSchema('leader', {
    'scenario': ('paper_box', 'scenario name (' + ', '.join(SCENARIOS)
                 + ') or path to a segments YAML'),
    'initial_north': (0.0, 'initial position North of the map origin [m]'),
    'initial_east': (0.0, 'initial position East of the map origin [m]'),
    'initial_heading_deg': (0.0, 'initial heading [deg, from North, clockwise]'),
})


def build(values):
    """Validate the leader's parameters; return its trajectory (raises ConfigError)."""
    scalar = SCHEMA.scalar
    scenario = load_scenario(scalar(values, 'scenario'))
    north = check_number('leader', 'initial_north', scalar(values, 'initial_north'))
    east = check_number('leader', 'initial_east', scalar(values, 'initial_east'))
    heading = math.radians(check_number('leader', 'initial_heading_deg',
                                        scalar(values, 'initial_heading_deg')))
    return LeaderTrajectory(scenario, (north, east, 0.0), heading)


def _clock_tick(data):
    """Read a ``/clock`` sample's CDR bytes: only its stamp (a Clock's first field) is used."""
    return True


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    # The child frame is the leader's whatever the namespace (the node always was).
    return Binding(LeaderTick(build(values)),
                   (In('clock', '/clock', Clock, _clock_tick),),
                   (Out('odom', 'odom', Odometry, odometry_writer('leader/base_link')),))


class LeaderNode(TickNode):
    """Publishes the leader's truth at each of its ticks."""

    def __init__(self, **kwargs):
        super().__init__('leader', 50.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the leader node."""
    raise SystemExit(run_node(lambda: LeaderNode(), args))


if __name__ == '__main__':
    main()
