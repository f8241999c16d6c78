"""
The uplink node: secondary -> primary flight computer (:mod:`aff_sim.datalink_node`).

Relays the guidance command (trajectory_msgs/MultiDOFJointTrajectory, ``tx``, the newest
at or before the tick) to the primary (``rx``); the graph places ``tx`` on
``secondary/guidance/command`` and ``rx`` on ``primary/guidance/command``.
"""

from aff_common.ros.simnode import run_node
from aff_common.ros.ticknode import TickNode

from .datalink_node import bind as bind_link, build as build_link, SCHEMAS

SCHEMA = SCHEMAS['up']
"""This direction's parameters (the graph validates a run against it)."""


def build(values):
    """Validate this direction's parameters; return (LinkParams, seed)."""
    return build_link(values, SCHEMA)


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    return bind_link(values, rate_hz, 'up')


class UplinkNode(TickNode):
    """The secondary-to-primary direction."""

    def __init__(self, **kwargs):
        super().__init__('uplink', 50.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the uplink node."""
    raise SystemExit(run_node(lambda: UplinkNode(), args))


if __name__ == '__main__':
    main()
