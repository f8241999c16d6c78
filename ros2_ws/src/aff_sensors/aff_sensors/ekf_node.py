"""
The EKF navigation node: what the follower knows of itself, from its sensors.

Ticks at the IMU rate (default 100 Hz) and publishes ``nav/odom`` (nav_msgs/Odometry, pose
in ``map`` ENU, twist in ``follower/base_link`` FLU, both covariances filled) from the
15-state filter of :mod:`aff_sensors.ekf`, fed by the sensors node's ``imu`` ('same'),
``gps/pose`` and ``gps/twist`` ('latest' at the GPS rate, each fix expected
``gps_latency_ticks`` after its stamp), ``mag`` and ``altimeter`` ('latest' at their rates;
each sample is fused once). The navigation fidelity ``ekf``; ``truth`` is
:mod:`aff_sensors.navigation_node`.

Initial alignment: at the first tick the filter starts from the plant's truth (``odom``)
with an error drawn (``seed``) from its initial covariance, standing in for the pre-flight
alignment (a surveyed position, a levelled and compass-aligned attitude); after that tick
the truth is not used. Parameters: ``seed``, ``sensors.preset`` and ``sensors.<field>``
(the same sensor set as the sensors node: the filter's noise model and the rates and
latency it waits for) and the fields of :class:`aff_sensors.ekf.EkfParams`. The tick is
:class:`aff_sensors.ekf.EkfTick`.
"""

from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, MagneticField, Range

from aff_common.lockstep import NS_PER_S, period_ns
from aff_common.ros.conversions import (altimeter_from_range_cdr, gps_position_from_pose_cdr,
                                        gps_velocity_from_twist_cdr, imu_sample_from_cdr,
                                        odometry_covariance_writer, stamped_cdr,
                                        state_from_odometry_cdr,
                                        vector_from_magnetic_field_cdr)
from aff_common.ros.simnode import run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema

from .ekf import EkfParams, EkfTick
from .nav_sensors import SENSOR_PRESETS, sensor_params, SensorParams

SCHEMA = NodeSchema('ekf', {
    'seed': (4, 'initial alignment error seed'),
    'sensors.preset': ('ideal', 'the sensor set: ' + ', '.join(SENSOR_PRESETS)),
}, {'': EkfParams, 'sensors.': SensorParams})


def build(values):
    """Validate the filter's parameters; return (SensorParams, EkfParams, seed)."""
    sensors = sensor_params(SCHEMA.scalar(values, 'sensors.preset'),
                            SCHEMA.section(values, 'sensors.'), 'ekf.sensors')
    return (sensors, EkfParams.from_config(SCHEMA.section(values, ''), 'ekf'),
            SCHEMA.scalar(values, 'seed'))


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    sensors, params, seed = build(values)
    sensors.ticks_per_sample(rate_hz, 'ekf.sensors')  # ConfigError if not
    period = period_ns(rate_hz)
    latency = sensors.gps_latency_ticks * period  # a fix is stamped with its measurement
    return Binding(EkfTick(sensors, params, seed, period / NS_PER_S), (
        In('imu', 'imu', Imu, stamped_cdr(imu_sample_from_cdr)),
        In('gps_pose', 'gps/pose', PoseWithCovarianceStamped,
           stamped_cdr(gps_position_from_pose_cdr), 'latest', sensors.gps_rate_hz, latency),
        In('gps_twist', 'gps/twist', TwistWithCovarianceStamped,
           stamped_cdr(gps_velocity_from_twist_cdr), 'latest', sensors.gps_rate_hz, latency),
        In('mag', 'mag', MagneticField, stamped_cdr(vector_from_magnetic_field_cdr),
           'latest', sensors.mag_rate_hz),
        In('altimeter', 'altimeter', Range, stamped_cdr(altimeter_from_range_cdr), 'latest',
           sensors.altimeter_rate_hz),
        In('truth', 'odom', Odometry, state_from_odometry_cdr),
    ), (
        Out('nav', 'nav/odom', Odometry, odometry_covariance_writer(f'{vehicle}/base_link')),
    ))


class EkfNode(TickNode):
    """Runs the filter at each IMU tick and publishes its estimate."""

    def __init__(self, **kwargs):
        super().__init__('ekf', 100.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the EKF navigation node."""
    raise SystemExit(run_node(lambda: EkfNode(), args))


if __name__ == '__main__':
    main()
