"""
The navigation sensors node: IMU, GPS, magnetometer and altimeter emulated from truth.

Ticks at the IMU rate (default 100 Hz, the plant's exchange rate) on ``odom`` (the plant's
truth, ``/follower/odom`` in the graph) and publishes, from :mod:`aff_sensors.nav_sensors`:

- ``imu`` (sensor_msgs/Imu, ``follower/base_link`` FLU, no orientation) at every tick;
- ``gps/pose`` (geometry_msgs/PoseWithCovarianceStamped, ``map`` ENU) and ``gps/twist``
  (geometry_msgs/TwistWithCovarianceStamped, ``map`` ENU) at the GPS rate, each fix
  published ``gps_latency_ticks`` after it was measured and stamped with its measurement
  time (so a reader must know the latency to know when to expect it);
- ``mag`` (sensor_msgs/MagneticField, FLU) at the magnetometer rate;
- ``altimeter`` (sensor_msgs/Range, slant range along body down; +-inf: no return) at the
  altimeter rate.

Every message but the GPS fix is stamped with its tick. The tick is
:class:`aff_sensors.nav_sensors.SensorsTick`; the writers hold the messages' fixed fields
(frames, covariances, the altimeter's limits). Parameters: ``seed``, ``preset``
(a name of :data:`aff_sensors.nav_sensors.SENSOR_PRESETS`) and the fields of
:class:`aff_sensors.nav_sensors.SensorParams` (they override the preset).
"""

from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, MagneticField, Range

from aff_common.frames import frd_to_flu, ned_to_enu
from aff_common.lockstep import NS_PER_S, period_ns
from aff_common.ros.conversions import (altimeter_writer, CdrWriter, imu_from_sample,
                                        magnetic_field_from_vector, pose_from_gps_position,
                                        state_from_odometry_cdr, twist_from_gps_velocity)
from aff_common.ros.simnode import run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema

from .nav_sensors import SENSOR_PRESETS, sensor_params, SensorParams, SensorsTick


SCHEMA = NodeSchema('sensors', {
    'seed': (3, 'noise and bias seed'),
    'preset': ('ideal', 'sensor set: ' + ', '.join(SENSOR_PRESETS)),
}, {'': SensorParams})


def build(values):
    """Validate the sensors' parameters; return (SensorParams, seed)."""
    preset = SCHEMA.scalar(values, 'preset')
    return (sensor_params(preset, SCHEMA.section(values, ''), 'sensors'),
            SCHEMA.scalar(values, 'seed'))


# The writers: a template of each message (its frame and covariances) whose vector fields
# each sample sets (aff_common.ros.conversions.CdrWriter): the bytes of the message that
# the builder of conversions makes, serialized.

def _fill_xyz(*path):
    """Return ``fill(msg, numbers)`` setting x, y, z of the vectors at ``path`` (in turn)."""
    def fill(msg, numbers):
        for i, name in enumerate(path):
            vector = msg
            for part in name.split('.'):
                vector = getattr(vector, part)
            vector.x, vector.y, vector.z = numbers[3 * i:3 * i + 3]
    return fill


def _imu_writer(frame_id, accel_variance, gyro_variance):
    """Return ``write(t_ns, (specific force, rate) [FRD])``: :func:`imu_from_sample`'s bytes."""
    write = CdrWriter(imu_from_sample(0, frame_id, (0.0,) * 3, (0.0,) * 3, accel_variance,
                                      gyro_variance),
                      _fill_xyz('linear_acceleration', 'angular_velocity'), 6)
    return lambda t_ns, sample: write(t_ns, (*frd_to_flu(sample[0]), *frd_to_flu(sample[1])))


def _gps_pose_writer(variances_ned):
    """Return ``write(t_ns, position [m; NED])``: :func:`pose_from_gps_position`'s bytes."""
    write = CdrWriter(pose_from_gps_position(0, (0.0,) * 3, variances_ned),
                      _fill_xyz('pose.pose.position'), 3)
    return lambda t_ns, position_ned: write(t_ns, ned_to_enu(position_ned))


def _gps_twist_writer(variance):
    """Return ``write(t_ns, velocity [m/s; NED])``: :func:`twist_from_gps_velocity`'s bytes."""
    write = CdrWriter(twist_from_gps_velocity(0, (0.0,) * 3, variance),
                      _fill_xyz('twist.twist.linear'), 3)
    return lambda t_ns, velocity_ned: write(t_ns, ned_to_enu(velocity_ned))


def _mag_writer(frame_id, variance):
    """Return ``write(t_ns, field [T; FRD])``: :func:`magnetic_field_from_vector`'s bytes."""
    write = CdrWriter(magnetic_field_from_vector(0, frame_id, (0.0,) * 3, variance),
                      _fill_xyz('magnetic_field'), 3)
    return lambda t_ns, field_frd: write(t_ns, frd_to_flu(field_frd))


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    params, seed = build(values)
    period = period_ns(rate_hz)
    dt = period / NS_PER_S
    body = f'{vehicle}/base_link'
    sh, sv = params.gps_position_std_h ** 2, params.gps_position_std_v ** 2
    measured = -params.gps_latency_ticks * period  # a fix is stamped with its measurement
    return Binding(SensorsTick(params, seed, dt), (
        In('truth', 'odom', Odometry, state_from_odometry_cdr),
    ), (
        Out('imu', 'imu', Imu, _imu_writer(body, params.accel_noise_density ** 2 / dt,
                                           params.gyro_noise_density ** 2 / dt)),
        Out('gps_pose', 'gps/pose', PoseWithCovarianceStamped, _gps_pose_writer((sh, sh, sv)),
            offset_ns=measured),
        Out('gps_twist', 'gps/twist', TwistWithCovarianceStamped,
            _gps_twist_writer(params.gps_velocity_std ** 2), offset_ns=measured),
        Out('mag', 'mag', MagneticField, _mag_writer(body, params.mag_noise_std ** 2)),
        Out('altimeter', 'altimeter', Range, altimeter_writer(
            body, params.altimeter_noise_std ** 2, params.altimeter_min_range,
            params.altimeter_max_range)),
    ))


class SensorsNode(TickNode):
    """Samples the sensors from the truth at each tick."""

    def __init__(self, **kwargs):
        super().__init__('sensors', 100.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the sensors node."""
    raise SystemExit(run_node(lambda: SensorsNode(), args))


if __name__ == '__main__':
    main()
