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

Parameters: ``seed``, ``preset`` (a name of :data:`aff_sensors.los_sensor.LOS_PRESETS`,
default ``ideal`` = the paper's ideal measurement; ``camera``) and the fields of
:class:`aff_sensors.los_sensor.LosSensorParams` (override the preset).
"""

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry

from aff_common.config import check_choice
from aff_common.ros.conversions import gap_aware, point_writer, state_from_odometry_cdr
from aff_common.ros.simnode import SimNode, run_node
from aff_common.schema import NodeSchema

from .los_sensor import LOS_PRESETS, LosSensorParams, make_los_sensor, relative_position_ned


SCHEMA = NodeSchema('los_sensor', {
    'seed': (1, 'noise seed'),
    'preset': ('ideal', 'noise preset: ' + ', '.join(LOS_PRESETS)),
    'nav_rate_hz': (50.0, 'rate of the navigation state over the downlink [Hz]'),
}, {'': LosSensorParams})


def build(values):
    """Validate the sensor's parameters; return (LosSensorParams, seed)."""
    preset = check_choice('los_sensor', 'preset', SCHEMA.scalar(values, 'preset'),
                          tuple(LOS_PRESETS))
    params = LosSensorParams.from_config({**LOS_PRESETS[preset], **SCHEMA.section(values, '')})
    return params, SCHEMA.scalar(values, 'seed')


class LosSensorNode(SimNode):
    """Measures the leader from the follower at each tick."""

    def __init__(self, **kwargs):
        super().__init__('los_sensor', 50.0, **kwargs)
        values = self.declare_schema(SCHEMA)
        params, seed = build(values)
        self.sensor = make_los_sensor(params, seed)
        self.camera = params.camera
        self.no_attitude = 0  # camera ticks without a navigation attitude yet
        self._pub = self.add_output('los', PointStamped)
        self._cdr = point_writer()
        self.add_input('leader/odom', Odometry, state_from_odometry_cdr, raw=True)
        self.add_input('odom', Odometry, state_from_odometry_cdr, raw=True)
        # the navigation attitude the camera's bearing is rotated back with (over the link)
        self.add_input('nav/odom', Odometry, gap_aware(state_from_odometry_cdr), 'latest',
                       SCHEMA.scalar(values, 'nav_rate_hz'), raw=True)
        self.start_schedule()

    def on_tick(self, t_ns, inputs):
        """Publish the measurement of tick t (NaN if dropped or if a truth was rejected)."""
        leader, follower = inputs['leader/odom'], inputs['odom']
        nav = self.held(inputs, 'nav/odom')
        relative = None
        if leader is not None and follower is not None:
            if not self.camera:
                m = self.sensor.measure(leader.position_ned, follower.position_ned)
            elif nav is None:  # no attitude to rotate the image bearing with: nothing
                self.no_attitude += 1
                m = None
            else:
                m = self.sensor.measure(leader.position_ned, follower.position_ned,
                                        follower.quaternion, nav.quaternion)
            relative = relative_position_ned(m) if m is not None and m.valid else None
        self._pub.publish(self._cdr(t_ns, relative))


    def report_counters(self, **extra):
        """Add the camera's out-of-view count."""
        if self.camera:
            extra = dict(extra, out_of_view=self.sensor.out_of_view,
                         no_attitude=self.no_attitude)
        super().report_counters(**extra)


def main(args=None):
    """Run the LOS sensor node."""
    raise SystemExit(run_node(lambda: LosSensorNode(), args))


if __name__ == '__main__':
    main()
