"""
The single boundary between ROS messages (ENU/FLU, REP 103) and the cores (NED/FRD, SI).

Every node converts here and nowhere else. Functions that read a message return ``None``
when it holds a non-finite number, so a node can reject and count it instead of
propagating it.

Functions that build a message take an optional ``msg`` to fill instead of a new one: a
publisher can reuse one message object, since rclpy's ``publish`` converts and sends it
before it returns (a nested message costs tens of microseconds to construct). Every field
that varies is set on every call, so a reused message carries nothing of the previous one.
"""

from array import array
import math
import struct

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, Transform, Twist
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from .. import frames
from ..state import VehicleState

WORLD_FRAME = 'map'


# --- time -------------------------------------------------------------------------------

def stamp_to_ns(stamp):
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(t_ns):
    """Return integer nanoseconds as a builtin_interfaces/Time."""
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def set_stamp(stamp, t_ns):
    """Set a builtin_interfaces/Time in place to integer nanoseconds (no new message)."""
    stamp.sec, stamp.nanosec = divmod(t_ns, 1_000_000_000)


def _finite(values):
    return all(math.isfinite(v) for v in values)


# --- datalink gaps ---------------------------------------------------------------------
#
# In lockstep a receiver waits for a message at each of its ticks, so a link that delivers
# nothing at a tick still publishes: the message type's default message, stamped with the
# tick, whose header.frame_id is LINK_GAP_FRAME. Readers of a link's output take it as
# NO_SAMPLE (no data this tick; not a rejected input).

LINK_GAP_FRAME = 'datalink/gap'


class _NoSample:
    __slots__ = ()

    def __repr__(self):
        return 'NO_SAMPLE'


NO_SAMPLE = _NoSample()
"""What a reader's convert returns for a datalink gap: no sample this tick."""

_GAP_FRAME_CDR = struct.pack('<I', len(LINK_GAP_FRAME) + 1) + LINK_GAP_FRAME.encode() + b'\x00'


def link_gap_cdr(msg_type):
    """Return the serialized gap message of ``msg_type`` (a type with a Header), stamp 0."""
    msg = msg_type()
    msg.header.frame_id = LINK_GAP_FRAME
    return serialize_message(msg)


def is_link_gap(msg):
    """Return True if ``msg`` (a message with a Header, or its CDR bytes) is a link gap."""
    if isinstance(msg, (bytes, bytearray, memoryview)):
        data = bytes(msg)
        if data[:2] == _CDR_LE:
            return data[12:12 + len(_GAP_FRAME_CDR)] == _GAP_FRAME_CDR
        return False
    return msg.header.frame_id == LINK_GAP_FRAME


def gap_aware(convert):
    """Return ``convert`` wrapped so that a link gap gives NO_SAMPLE (messages or CDR bytes)."""
    def wrapped(msg):
        return NO_SAMPLE if is_link_gap(msg) else convert(msg)
    return wrapped


def restamp_cdr(data, t_ns):
    """Return CDR bytes of a message with a leading Header, its stamp set to ``t_ns`` [ns]."""
    out = bytearray(data)
    fmt = _STAMP_LE if out[:2] == _CDR_LE else struct.Struct('>iI')
    fmt.pack_into(out, 4, *divmod(t_ns, 1_000_000_000))
    return bytes(out)


# --- odometry ---------------------------------------------------------------------------

def odometry_from_state(t_ns, child_frame, state, msg=None):
    """
    Return a nav_msgs/Odometry (map ENU, twist in the FLU child frame) of a VehicleState.

    ``msg``, if given, is filled and returned (a publisher's reused message).
    """
    if msg is None:
        msg = Odometry()
    header = msg.header
    set_stamp(header.stamp, t_ns)
    header.frame_id = WORLD_FRAME
    msg.child_frame_id = child_frame
    pose, twist = msg.pose.pose, msg.twist.twist
    p = pose.position
    p.x, p.y, p.z = frames.ned_to_enu(state.position_ned)
    o = pose.orientation
    o.w, o.x, o.y, o.z = frames.quat_ned_frd_to_enu_flu(state.quaternion)
    v_frd = frames.quat_to_dcm(state.quaternion).T @ state.velocity_ned
    lin = twist.linear
    lin.x, lin.y, lin.z = frames.frd_to_flu(v_frd)
    ang = twist.angular
    ang.x, ang.y, ang.z = frames.frd_to_flu(state.rates_frd)
    return msg


def state_from_odometry(msg):
    """Return the VehicleState of a nav_msgs/Odometry, or None if it holds NaN/Inf."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return _state_from_values(p.x, p.y, p.z, o.x, o.y, o.z, o.w,
                              lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)


def _state_from_values(px, py, pz, ox, oy, oz, ow, vx, vy, vz, wx, wy, wz):
    if not _finite((px, py, pz, ow, ox, oy, oz, vx, vy, vz, wx, wy, wz)):
        return None
    norm = math.sqrt(ow * ow + ox * ox + oy * oy + oz * oz)
    if norm < 0.5:
        return None
    q = frames.quat_enu_flu_to_ned_frd(np.array([ow, ox, oy, oz]) / norm)
    v_ned = frames.quat_to_dcm(q) @ frames.flu_to_frd([vx, vy, vz])
    return VehicleState(frames.enu_to_ned([px, py, pz]), v_ned, q,
                        frames.flu_to_frd([wx, wy, wz]))


# --- serialized (CDR) messages of raw subscriptions --------------------------------------
#
# Taking a message as an object costs rclpy a Python object per nested message (an Odometry
# is 13 of them, ~40 us); a raw subscription hands over the CDR bytes, and the few numbers a
# node needs are read with one struct call. The numbers are the same doubles. Only plain
# little-endian CDR (what Fast DDS sends here) is read this way; any other encapsulation is
# deserialised by rclpy and converted as an object, so an unusual publisher still works.

_CDR_LE = b'\x00\x01'
_STAMP_LE = struct.Struct('<iI')
_ODOM_LE = struct.Struct('<7d288x6d')  # pose (position, orientation xyzw), covariance, twist


def stamp_ns_from_cdr(data):
    """Return the leading builtin_interfaces/Time (a Header's, a Clock's) of CDR bytes [ns]."""
    if data[:2] == _CDR_LE:
        sec, nanosec = _STAMP_LE.unpack_from(data, 4)
    else:
        sec, nanosec = struct.unpack_from('>iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def _skip_cdr_string(data, offset):
    """Return the body offset after the string at body ``offset`` (aligned length, bytes)."""
    offset += -offset % 4
    (length,) = struct.unpack_from('<I', data, 4 + offset)
    return offset + 4 + length


def state_from_odometry_cdr(data):
    """
    Return the VehicleState of a serialized nav_msgs/Odometry, or None if it holds NaN/Inf.

    The same result as :func:`state_from_odometry` of the deserialised message.
    """
    if data[:2] != _CDR_LE:
        return state_from_odometry(deserialize_message(data, Odometry))
    # Offsets count from the body, after the 4-byte encapsulation: CDR aligns to its start.
    offset = _skip_cdr_string(data, 8)  # header: stamp, then frame_id
    offset = _skip_cdr_string(data, offset)  # child_frame_id
    offset += -offset % 8
    return _state_from_values(*_ODOM_LE.unpack_from(data, offset + 4))


# --- guidance command (REP 147 command_trajectory) --------------------------------------

class TrajectoryCommand:
    """
    Guidance command in the cores' conventions (paper Eq. 23).

    Attributes
    ----------
    position_ned : ndarray (3,)  [m; NED]
    velocity_ned : ndarray (3,)  [m/s; NED]
    accel_ned : ndarray (3,)     [m/s^2; NED] feed-forward
    heading : float              [rad, from North, clockwise]

    """

    __slots__ = ('position_ned', 'velocity_ned', 'accel_ned', 'heading')

    def __init__(self, position_ned, velocity_ned, accel_ned, heading):
        self.position_ned = np.asarray(position_ned, dtype=float)
        self.velocity_ned = np.asarray(velocity_ned, dtype=float)
        self.accel_ned = np.asarray(accel_ned, dtype=float)
        self.heading = float(heading)


def trajectory_from_command(t_ns, command, msg=None):
    """
    Return a one-point trajectory_msgs/MultiDOFJointTrajectory (map ENU) of a command.

    ``msg``, if given, is a message this function returned before: it is filled again and
    returned (a publisher's reused message).
    """
    if msg is None:
        msg = MultiDOFJointTrajectory()
        msg.header.frame_id = WORLD_FRAME
        msg.joint_names = ['follower']
        point = MultiDOFJointTrajectoryPoint()
        point.transforms = [Transform()]
        point.velocities, point.accelerations = [Twist()], [Twist()]
        msg.points = [point]
    set_stamp(msg.header.stamp, t_ns)
    point = msg.points[0]
    tf = point.transforms[0]
    tr, r = tf.translation, tf.rotation
    tr.x, tr.y, tr.z = frames.ned_to_enu(command.position_ned)
    r.w, r.x, r.y, r.z = frames.quat_ned_frd_to_enu_flu(
        frames.quat_from_euler(0.0, 0.0, command.heading))
    vel, acc = point.velocities[0].linear, point.accelerations[0].linear
    vel.x, vel.y, vel.z = frames.ned_to_enu(command.velocity_ned)
    acc.x, acc.y, acc.z = frames.ned_to_enu(command.accel_ned)
    return msg


def command_from_trajectory(msg):
    """Return the TrajectoryCommand of a MultiDOFJointTrajectory, or None if malformed/NaN."""
    if len(msg.points) != 1 or len(msg.points[0].transforms) != 1:
        return None
    point = msg.points[0]
    tr, r = point.transforms[0].translation, point.transforms[0].rotation
    vel = point.velocities[0].linear if point.velocities else None
    acc = point.accelerations[0].linear if point.accelerations else None
    values = [tr.x, tr.y, tr.z, r.w, r.x, r.y, r.z]
    values += [vel.x, vel.y, vel.z] if vel else []
    values += [acc.x, acc.y, acc.z] if acc else []
    if not _finite(values):
        return None
    q = frames.quat_enu_flu_to_ned_frd(frames.quat_normalize([r.w, r.x, r.y, r.z]))
    v = frames.enu_to_ned([vel.x, vel.y, vel.z]) if vel else np.zeros(3)
    a = frames.enu_to_ned([acc.x, acc.y, acc.z]) if acc else np.zeros(3)
    return TrajectoryCommand(frames.enu_to_ned([tr.x, tr.y, tr.z]), v, a,
                             frames.quat_to_euler(q)[2])


# --- named channels (actuators, internal signals) ---------------------------------------

def joint_state_from_channels(t_ns, channels, frame_id='', msg=None):
    """
    Return a sensor_msgs/JointState whose ``name``/``position`` hold the given channels.

    ``msg``, if given, is filled and returned (a publisher's reused message).
    """
    if msg is None:
        msg = JointState()
    header = msg.header
    set_stamp(header.stamp, t_ns)
    header.frame_id = frame_id
    msg.name = list(channels)
    # One C-level conversion to doubles instead of a float() per value: the same numbers.
    msg.position = array('d', channels.values())
    return msg


def channels_from_joint_state(msg, expected_names=None):
    """
    Return ``{name: value}`` of a JointState, or None if NaN/Inf or the layout is wrong.

    ``expected_names``, if given, must match ``msg.name`` exactly (same order).
    """
    names, values = list(msg.name), list(msg.position)
    if len(names) != len(values) or not _finite(values):
        return None
    if expected_names is not None and names != list(expected_names):
        return None
    return dict(zip(names, values))


# --- line-of-sight measurement ----------------------------------------------------------

LOS_FRAME = 'follower/level'
"""Follower-centred, level frame with the axes of ``map`` (ENU)."""


def point_from_relative_position(t_ns, relative_ned, msg=None):
    """
    Return a geometry_msgs/PointStamped of the measured leader position.

    ``relative_ned`` is leader minus follower [m; NED], or None for a dropped sample,
    which is published with NaN coordinates (an explicit "no measurement this tick").
    ``msg``, if given, is filled and returned (a publisher's reused message).
    """
    if msg is None:
        msg = PointStamped()
    header = msg.header
    set_stamp(header.stamp, t_ns)
    header.frame_id = LOS_FRAME
    rel = frames.ned_to_enu(relative_ned) if relative_ned is not None else [math.nan] * 3
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in rel)
    return msg


def relative_position_from_point(msg):
    """Return leader minus follower [m; NED] of a LOS PointStamped, or None if no measurement."""
    p = msg.point
    if not _finite((p.x, p.y, p.z)):
        return None
    return frames.enu_to_ned([p.x, p.y, p.z])
