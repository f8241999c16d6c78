"""
The own-ship navigation node: what the follower knows of itself.

Ticks at its rate (default 100 Hz) on ``/follower/odom`` (truth) and publishes
``/follower/primary/nav/odom`` (nav_msgs/Odometry): truth plus seeded noise
(:class:`aff_sensors.navigation.NavigationTick`). The names are relative (``odom``,
``nav/odom``); the graph starts the node in ``/follower/primary`` (the primary flight
computer) with ``odom`` remapped to the vehicle's ``/follower/odom``.
"""

from nav_msgs.msg import Odometry

from aff_common.ros.conversions import odometry_writer, state_from_odometry_cdr
from aff_common.ros.simnode import run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema

from .navigation import NavigationParams, NavigationTick


SCHEMA = NodeSchema('navigation', {'seed': (2, 'noise seed')}, {'': NavigationParams})


def build(values):
    """Validate the navigation parameters; return (NavigationParams, seed)."""
    return (NavigationParams.from_config(SCHEMA.section(values, '')),
            SCHEMA.scalar(values, 'seed'))


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    return Binding(NavigationTick(*build(values)),
                   (In('truth', 'odom', Odometry, state_from_odometry_cdr),),
                   (Out('nav', 'nav/odom', Odometry, odometry_writer(f'{vehicle}/base_link')),))


class NavigationNode(TickNode):
    """Publishes the navigation estimate at each tick."""

    def __init__(self, **kwargs):
        super().__init__('navigation', 100.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the navigation node."""
    raise SystemExit(run_node(lambda: NavigationNode(), args))


if __name__ == '__main__':
    main()
