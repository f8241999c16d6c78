"""
The downlink node: primary -> secondary flight computer (:mod:`aff_sim.datalink_node`).

Relays the primary's navigation state (nav_msgs/Odometry, ``tx``) and the autopilot's body
angular-rate command (geometry_msgs/Vector3Stamped, ``tx_rate_command``) to the secondary
(``rx``, ``rx_rate_command``), one link frame per tick; the graph places ``tx`` on
``primary/nav/odom``, ``rx`` on ``secondary/nav/odom``, and the rate command on
``primary/autopilot/rate_command`` and ``secondary/autopilot/rate_command``.
"""

from aff_common.ros.simnode import run_node
from aff_common.ros.ticknode import TickNode

from .datalink_node import bind as bind_link, build as build_link, SCHEMAS

SCHEMA = SCHEMAS['down']
"""This direction's parameters (the graph validates a run against it)."""


def build(values):
    """Validate this direction's parameters; return (LinkParams, seed)."""
    return build_link(values, SCHEMA)


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    return bind_link(values, rate_hz, 'down')


class DownlinkNode(TickNode):
    """The primary-to-secondary direction."""

    def __init__(self, **kwargs):
        super().__init__('downlink', 50.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the downlink node."""
    raise SystemExit(run_node(lambda: DownlinkNode(), args))


if __name__ == '__main__':
    main()
