"""
The passive line-of-sight sensor node: range and angles of the leader, from the two truths.

Ticks at its rate (default 50 Hz) on ``/leader/odom`` and ``/follower/odom`` and
publishes ``/follower/secondary/los`` (geometry_msgs/PointStamped): the measured leader position
relative to the follower in ``follower/level`` (follower-centred, axes of ``map`` ENU),
built from the noisy range, azimuth and elevation. A dropped sample is published with NaN
coordinates, an explicit "no measurement this tick" that keeps lockstep going.

The names are relative: in its namespace (the secondary flight computer,
``/follower/secondary``) the node publishes ``los`` and reads ``odom``, the geometry of its
own vehicle (remapped to the vehicle's truth ``/follower/odom``: the sensor sees the
world); ``leader/odom`` is the vehicle it measures, which the graph remaps to
``/leader/odom`` (``-r leader/odom:=/leader/odom``), so another follower can be told
to measure any vehicle without a change here.

It also reads ``nav/odom``, the navigation state from the primary over the downlink: the
``camera`` preset (:class:`aff_sensors.los_sensor.CameraLosSensor`) measures the bearing in
the body frame (true attitude) and rotates it back to the world with the navigation
attitude; the world-frame presets ignore it.

Parameters: ``seed``, ``model`` (``standard``, the built-in sensors, or an installed
plug-in model, docs/plugins.md, with its own parameters under ``<model>.``), ``preset`` (a
name of :data:`aff_sensors.los_sensor.LOS_PRESETS`, default ``ideal`` = the paper's ideal
measurement; ``camera``) and the fields of :class:`aff_sensors.los_sensor.LosSensorParams`
(override the preset). The tick is :class:`aff_sensors.los_sensor.LosSensorTick`.
"""

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry

from aff_common.config import check_choice
from aff_common.plugins import LOS_SENSORS
from aff_common.ros.conversions import gap_aware, point_writer, state_from_odometry_cdr
from aff_common.ros.simnode import run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema

from .los_sensor import LOS_PRESETS, LosSensorParams, LosSensorTick


SCHEMA = NodeSchema('los_sensor', {
    'seed': (1, 'noise seed'),
    'model': ('standard', 'sensor model: standard (the presets) or an installed plug-in'),
    'preset': ('ideal', 'noise preset: ' + ', '.join(LOS_PRESETS)),
    'nav_rate_hz': (50.0, 'rate of the navigation state over the downlink [Hz]'),
}, {'': LosSensorParams}, plugin_sections=LOS_SENSORS.parameter_sections)
"""The node's parameters: its own, LosSensorParams' (the standard model's), and each
installed plug-in model's own under ``<model>.`` (docs/plugins.md)."""


def build(values):
    """
    Validate the sensor's parameters; return (LosSensorParams, seed, model, model params).

    ``model`` is the loaded plug-in of ``model`` (:data:`aff_common.plugins.LOS_SENSORS`),
    its parameters those of section ``<model>.`` (None for the standard model). Every
    plug-in section given is checked by its model, flown or not.
    """
    preset = check_choice('los_sensor', 'preset', SCHEMA.scalar(values, 'preset'),
                          tuple(LOS_PRESETS))
    params = LosSensorParams.from_config({**LOS_PRESETS[preset], **SCHEMA.section(values, '')})
    name = SCHEMA.scalar(values, 'model')
    model = LOS_SENSORS.get(name, 'los_sensor.model')
    own = LOS_SENSORS.params_of(SCHEMA, values, name, 'los_sensor.model')
    return params, SCHEMA.scalar(values, 'seed'), model, own


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    params, seed, model, own = build(values)
    return Binding(
        LosSensorTick(model.make_sensor(own, params, seed)),
        (In('leader', 'leader/odom', Odometry, state_from_odometry_cdr),
         In('follower', 'odom', Odometry, state_from_odometry_cdr),
         # the navigation attitude the camera's bearing is rotated back with (over the link)
         In('nav', 'nav/odom', Odometry, gap_aware(state_from_odometry_cdr), 'latest',
            SCHEMA.scalar(values, 'nav_rate_hz'))),
        (Out('los', 'los', PointStamped, point_writer()),))  # None: NaN, no measurement


class LosSensorNode(TickNode):
    """Measures the leader from the follower at each tick."""

    def __init__(self, **kwargs):
        super().__init__('los_sensor', 50.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the LOS sensor node."""
    raise SystemExit(run_node(lambda: LosSensorNode(), args))


if __name__ == '__main__':
    main()
