"""
The uplink node: secondary -> primary flight computer (:mod:`aff_sim.datalink_node`).

Relays the guidance command (trajectory_msgs/MultiDOFJointTrajectory, ``tx``, the newest
at or before the tick) to the primary (``rx``); the graph places ``tx`` on
``secondary/guidance/command`` and ``rx`` on ``primary/guidance/command``.
"""

from aff_common.ros.simnode import run_node

from .datalink_node import build as build_link, DatalinkNode, SCHEMAS

SCHEMA = SCHEMAS['up']
"""This direction's parameters (the graph validates a run against it)."""


def build(values):
    """Validate this direction's parameters; return (LinkParams, seed)."""
    return build_link(values, SCHEMA)


class UplinkNode(DatalinkNode):
    """The secondary-to-primary direction."""

    def __init__(self, **kwargs):
        super().__init__('uplink', 'up', **kwargs)


def main(args=None):
    """Run the uplink node."""
    raise SystemExit(run_node(lambda: UplinkNode(), args))


if __name__ == '__main__':
    main()
