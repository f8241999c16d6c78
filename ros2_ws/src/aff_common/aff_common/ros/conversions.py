"""
The single boundary between ROS messages (ENU/FLU, REP 103) and the cores (NED/FRD, SI).

Every node converts here and nowhere else. Functions that read a message return ``None``
when it holds a non-finite number, so a node can reject and count it instead of
propagating it.

The nodes of the loop publish through writers (``odometry_writer`` and its kind) that give
the serialized message directly: the same bytes as the message object that
``odometry_from_state`` and its kind build (for tests, tools, and messages whose every
field varies, like a filter's covariances).
"""

from array import array
import functools
import math
import struct

from builtin_interfaces.msg import Time
from geometry_msgs.msg import (PointStamped, PoseWithCovarianceStamped, Transform, Twist,
                               TwistWithCovarianceStamped, Vector3Stamped)
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, MagneticField, Range
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from .. import frames
from ..tick import NO_SAMPLE  # noqa: F401 (readers return it; nodes import it here)
from ..command import TrajectoryCommand
from ..state import VehicleState

WORLD_FRAME = 'map'
_ZERO_STATE = VehicleState(np.zeros(3), np.zeros(3), [1.0, 0.0, 0.0, 0.0], np.zeros(3))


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
    return all(map(math.isfinite, values))


# --- datalink gaps ---------------------------------------------------------------------
#
# In lockstep a receiver waits for a message at each of its ticks, so a link that delivers
# nothing at a tick still publishes: the message type's default message, stamped with the
# tick, whose header.frame_id is LINK_GAP_FRAME. Readers of a link's output take it as
# NO_SAMPLE (no data this tick; not a rejected input).

LINK_GAP_FRAME = 'datalink/gap'



_GAP_FRAME_CDR = struct.pack('<I', len(LINK_GAP_FRAME) + 1) + LINK_GAP_FRAME.encode() + b'\x00'


def link_gap_cdr(msg_type):
    """Return the serialized gap message of ``msg_type`` (a type with a Header), stamp 0."""
    msg = msg_type()
    msg.header.frame_id = LINK_GAP_FRAME
    return serialized_as_sent(msg)


def is_link_gap(msg):
    """Return True if ``msg`` (a message with a Header, or its CDR bytes) is a link gap."""
    if isinstance(msg, (bytes, bytearray, memoryview)):
        data = bytes(msg)
        if data[:2] == _CDR_LE:
            return data[12:12 + len(_GAP_FRAME_CDR)] == _GAP_FRAME_CDR
        return False
    return msg.header.frame_id == LINK_GAP_FRAME


@functools.cache  # one wrapper per reader: the engine reads a message once per reader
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

def _odometry_numbers(state):
    """
    Return the 13 numbers of a VehicleState's Odometry, in message order.

    Position [m; map ENU], orientation x, y, z, w (body FLU to ENU), linear and angular
    velocity [m/s, rad/s; FLU child frame].
    """
    east_north_up = frames.ned_to_enu(state.position_ned)
    w, x, y, z = frames.quat_ned_frd_to_enu_flu_floats(state.quaternion)
    v_frd = frames.quat_to_dcm(state.quaternion).T @ state.velocity_ned
    return (*east_north_up, x, y, z, w, *frames.frd_to_flu(v_frd),
            *frames.frd_to_flu(state.rates_frd))


def _fill_odometry(msg, numbers):
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    (p.x, p.y, p.z, o.x, o.y, o.z, o.w, lin.x, lin.y, lin.z,
     ang.x, ang.y, ang.z) = numbers


def odometry_from_state(t_ns, child_frame, state, pose_covariance=None,
                        twist_covariance=None):
    """
    Return a nav_msgs/Odometry (map ENU, twist in the FLU child frame) of a VehicleState.

    ``pose_covariance`` (6x6: position [m^2; NED], then the attitude error as a small
    rotation about the NED axes [rad^2]) and ``twist_covariance`` (6x6: body velocity
    [(m/s)^2; FRD], body rates [(rad/s)^2; FRD]), if given, fill the message's covariances
    in its frames (ENU for the pose, FLU for the twist); without them they are zero.
    """
    msg = Odometry(child_frame_id=child_frame)
    msg.header.stamp, msg.header.frame_id = ns_to_stamp(t_ns), WORLD_FRAME
    _fill_odometry(msg, _odometry_numbers(state))
    if pose_covariance is not None:
        msg.pose.covariance = _covariance_6(pose_covariance, _ENU_NED_6)
    if twist_covariance is not None:
        msg.twist.covariance = _covariance_6(twist_covariance, _FLU_FRD_6)
    return msg


_ENU_NED_6 = np.kron(np.eye(2), frames.enu_to_ned(np.eye(3)))
_FLU_FRD_6 = np.kron(np.eye(2), frames.flu_to_frd(np.eye(3)))


def _covariance_6(cov, swap):
    """Return a 6x6 covariance in the swapped axes, row-major, as the messages hold it."""
    cov = np.asarray(cov, dtype=float)
    return array('d', (swap @ cov @ swap.T).ravel().tolist())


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
    # Floats, not arrays: the same IEEE divisions and products, without numpy's overhead.
    q = np.array(frames.quat_enu_flu_to_ned_frd_floats((ow / norm, ox / norm, oy / norm,
                                                        oz / norm)))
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


def odometry_values_cdr(data):
    """
    Return the 13 numbers of a serialized nav_msgs/Odometry as sent (ENU/FLU, unchecked).

    ``(px, py, pz, ox, oy, oz, ow, vx, vy, vz, wx, wy, wz)``: the pose's position [m, ENU]
    and orientation (x, y, z, w), the twist's linear [m/s] and angular [rad/s] parts (FLU).
    Any encapsulation other than plain little-endian CDR is deserialised by rclpy.
    """
    if data[:2] != _CDR_LE:
        msg = deserialize_message(data, Odometry)
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        return p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z, w.x, w.y, w.z
    # Offsets count from the body, after the 4-byte encapsulation: CDR aligns to its start.
    offset = _skip_cdr_string(data, 8)  # header: stamp, then frame_id
    offset = _skip_cdr_string(data, offset)  # child_frame_id
    offset += -offset % 8
    return _ODOM_LE.unpack_from(data, offset + 4)


def state_from_odometry_cdr(data):
    """
    Return the VehicleState of a serialized nav_msgs/Odometry, or None if it holds NaN/Inf.

    The same result as :func:`state_from_odometry` of the deserialised message.
    """
    if data[:2] != _CDR_LE:
        return state_from_odometry(deserialize_message(data, Odometry))
    return _state_from_values(*odometry_values_cdr(data))


class _CdrCursor:
    """Reads plain little-endian CDR fields in order; offsets count from the body."""

    def __init__(self, data, offset):
        self.data, self.offset = data, offset

    def count(self):
        """Read a uint32 (a sequence's or a string's length)."""
        self.offset += -self.offset % 4
        (value,) = struct.unpack_from('<I', self.data, 4 + self.offset)
        self.offset += 4
        return value

    def skip_string(self):
        length = self.count()  # first: count() moves the offset past the length field
        self.offset += length

    def string(self):
        length = self.count()
        start = 4 + self.offset
        self.offset += length
        return self.data[start:start + length - 1].decode()

    def doubles(self, n):
        self.offset += -self.offset % 8
        values = struct.unpack_from(f'<{n}d', self.data, 4 + self.offset)
        self.offset += 8 * n
        return values

    def floats(self, n):
        """Read ``n`` float32 as Python floats (the same values rclpy gives of the fields)."""
        self.offset += -self.offset % 4
        values = struct.unpack_from(f'<{n}f', self.data, 4 + self.offset)
        self.offset += 4 * n
        return values


def joint_state_reader(expected_names=None, finite_only=True):
    """
    Return ``read(data) -> {name: value} | None``: :func:`channels_from_joint_state` of CDR.

    The reader remembers the bytes between the stamp and the positions of the last message
    (frame, names, count): a message that repeats them is read with one struct call.
    ``finite_only=False`` (reading a bag back) keeps NaN/Inf positions as they were sent.
    """
    expected = None if expected_names is None else tuple(expected_names)
    last = [None, (), 0, None]  # the repeated bytes, names, positions' offset, struct

    def read(data):
        if data[:2] != _CDR_LE:
            msg = deserialize_message(data, JointState)
            if finite_only:
                return channels_from_joint_state(msg, expected_names)
            return dict(zip(msg.name, msg.position))
        if last[0] is None or not data.startswith(last[0], 12):
            cursor = _CdrCursor(data, 8)
            cursor.skip_string()  # frame_id
            names = tuple(cursor.string() for _ in range(cursor.count()))
            if cursor.count() != len(names):
                return None
            cursor.offset += -cursor.offset % 8
            last[:] = data[12:4 + cursor.offset], names, cursor.offset, struct.Struct(
                f'<{len(names)}d')
        _, names, offset, values = last
        numbers = values.unpack_from(data, 4 + offset)
        if (finite_only and not _finite(numbers)) or (expected is not None
                                                       and names != expected):
            return None
        return dict(zip(names, numbers))
    return _or_none_if_malformed(read)


def _or_none_if_malformed(read):
    """Wrap a CDR reader: bytes too short or not UTF-8 where a string is give None."""
    def guarded(data):
        try:
            return read(data)
        except (struct.error, UnicodeDecodeError):
            return None
    return guarded


def _header_message_reader(msg_type, read_object):
    """
    Make ``read(data)`` of a stamped message from ``read_fields(cursor)``.

    The cursor stands after the header; bytes that are not plain little-endian CDR are
    deserialised by rclpy and read as an object by ``read_object``.
    """
    def decorate(read_fields):
        @_or_none_if_malformed
        def read(data):
            if data[:2] != _CDR_LE:
                return read_object(deserialize_message(data, msg_type))
            cursor = _CdrCursor(data, 8)
            cursor.skip_string()  # the header's frame_id
            return read_fields(cursor)
        read.__doc__ = read_fields.__doc__
        return read
    return decorate


# (lambdas: the object readers are defined further down)
@_header_message_reader(MultiDOFJointTrajectory, lambda msg: command_from_trajectory(msg))
def command_from_trajectory_cdr(cursor):
    """:func:`command_from_trajectory` of a serialized MultiDOFJointTrajectory."""
    for _ in range(cursor.count()):  # joint_names
        cursor.skip_string()
    if cursor.count() != 1 or cursor.count() != 1:  # one point, one transform
        return None
    pose = cursor.doubles(7)  # translation xyz, rotation xyzw
    twists = [cursor.doubles(6) if cursor.count() else None for _ in range(2)]
    return _command_from_values(pose, *(t[:3] if t else None for t in twists),
                                twists[0][5] if twists[0] else 0.0)


@_header_message_reader(PointStamped, lambda msg: relative_position_from_point(msg))
def relative_position_from_point_cdr(cursor):
    """:func:`relative_position_from_point` of a serialized PointStamped."""
    return _relative_position_from_values(cursor.doubles(3))


# --- serialized (CDR) messages of publishers --------------------------------------------
#
# A publisher's messages differ from one another only in their stamp and some float64
# fields; frames, names, covariances and sizes stay. Converting a message object to C and
# serializing it costs rclpy ~25 us of an Odometry (more on a loaded machine); writing the
# numbers into a copy of bytes that rclpy serialized once costs ~2 us. The bytes are those
# rclpy would send for the message object (tests compare them); ``publish`` takes them as
# they are.

_SENTINEL = 0x7E5A_5A5A_5A5A_0000  # the bit patterns of the template's marker doubles


_PRIMITIVE_SIZES = {
    'boolean': 1, 'octet': 1, 'char': 1, 'uint8': 1, 'int8': 1, 'int16': 2, 'uint16': 2,
    'int32': 4, 'uint32': 4, 'float': 4, 'int64': 8, 'uint64': 8, 'double': 8}


def _cdr_padding(msg, offset=0, gaps=None):
    """
    Return ``(end, [(offset, length), ...])``: where ``msg`` ends, and its alignment gaps.

    Offsets count from the start of the CDR body (after the 4-byte encapsulation), to which
    plain CDR aligns each primitive by its size.
    """
    gaps = [] if gaps is None else gaps
    for field, field_type in msg.get_fields_and_field_types().items():
        offset = _cdr_field_padding(field_type, getattr(msg, field), offset, gaps)
    return offset, gaps


def _cdr_align(offset, size, gaps):
    gap = -offset % size
    if gap:
        gaps.append((offset, gap))
    return offset + gap


def _cdr_field_padding(field_type, value, offset, gaps):
    if field_type in _PRIMITIVE_SIZES:
        size = _PRIMITIVE_SIZES[field_type]
        return _cdr_align(offset, size, gaps) + size
    if field_type == 'string' or field_type.startswith('string<'):
        return _cdr_align(offset, 4, gaps) + 4 + len(value.encode()) + 1
    if field_type.startswith('sequence<'):
        element_type = field_type[len('sequence<'):-1].split(',')[0]
        offset = _cdr_align(offset, 4, gaps) + 4
    elif field_type.endswith(']'):
        element_type = field_type[:field_type.index('[')]
    else:
        return _cdr_padding(value, offset, gaps)[0]
    for element in value:
        offset = _cdr_field_padding(element_type, element, offset, gaps)
    return offset


def serialized_as_sent(msg):
    """
    Return the CDR bytes that the DDS writer sends of ``msg`` (little-endian CDR).

    rclpy's ``serialize_message`` gives the same fields, but leaves the alignment gaps
    unwritten (whatever its buffer held) and may add unwritten bytes after the last field;
    the DDS writer zeroes the gaps and sends the exact length.
    """
    end, gaps = _cdr_padding(msg)
    data = bytearray(serialize_message(msg)[:4 + end])
    for offset, length in gaps:
        data[4 + offset:4 + offset + length] = bytes(length)
    return bytes(data)


class CdrWriter:
    """
    Serialized messages of one shape: a template's CDR bytes with stamp and numbers set.

    Parameters
    ----------
    template : ROS message
        A message holding every field that stays the same; its Header (or a Clock's clock)
        is its first field, as in every message of this graph.
    fill : callable
        ``fill(msg, numbers)`` sets the ``count`` float64 fields that vary, in any order.
    count : int
        How many numbers vary.

    Calling ``writer(t_ns, numbers)`` returns the message's CDR bytes with the stamp
    ``t_ns`` [ns] and those numbers.

    """

    def __init__(self, template, fill, count):
        markers = [struct.pack('<Q', _SENTINEL + i) for i in range(count)]
        fill(template, [struct.unpack('<d', m)[0] for m in markers])
        data = serialized_as_sent(template)
        if data[:2] != _CDR_LE:
            raise ValueError('CdrWriter: rclpy did not serialize little-endian CDR')
        offsets = []
        for marker in markers:
            offset = data.find(marker)
            if offset < 0 or data.find(marker, offset + 1) >= 0:
                raise ValueError(f'CdrWriter: a number of {type(template).__name__} was not '
                                 'found exactly once in its serialized template')
            offsets.append(offset)
        # One struct per run of numbers that lie next to each other in the bytes.
        order = sorted(range(count), key=offsets.__getitem__)
        self._runs = []
        for index in order:
            run = self._runs[-1] if self._runs else None
            if run and offsets[index] == run[0] + 8 * len(run[1]):
                run[1].append(index)
            else:
                self._runs.append((offsets[index], [index]))
        self._runs = [(offset, struct.Struct(f'<{len(indices)}d'), tuple(indices))
                      for offset, indices in self._runs]
        self._template = data

    def __call__(self, t_ns, numbers):
        """Return the CDR bytes of the message at stamp ``t_ns`` [ns] holding ``numbers``."""
        data = bytearray(self._template)
        _STAMP_LE.pack_into(data, 4, *divmod(t_ns, 1_000_000_000))
        for offset, packer, indices in self._runs:
            packer.pack_into(data, offset, *[numbers[i] for i in indices])
        return bytes(data)


def odometry_writer(child_frame):
    """Return ``write(t_ns, state) -> bytes``: :func:`odometry_from_state` serialized."""
    write = CdrWriter(odometry_from_state(0, child_frame, _ZERO_STATE), _fill_odometry, 13)
    return lambda t_ns, state: write(t_ns, _odometry_numbers(state))


def _fill_odometry_covariances(msg, numbers):
    _fill_odometry(msg, numbers[:13])
    msg.pose.covariance, msg.twist.covariance = numbers[13:49], numbers[49:]


_ZERO_COVARIANCE = (0.0,) * 36


def odometry_covariance_writer(child_frame):
    """
    Return ``write(t_ns, (state, pose_cov, twist_cov)) -> bytes``: a filter's estimate.

    The bytes of :func:`odometry_from_state` with both covariances (None: zeros), serialized
    from the same numbers without a message object.
    """
    zero = np.zeros((6, 6))
    write = CdrWriter(odometry_from_state(0, child_frame, _ZERO_STATE, zero, zero),
                      _fill_odometry_covariances, 85)

    def covariance(cov, swap):
        return _ZERO_COVARIANCE if cov is None else _covariance_6(cov, swap)

    return lambda t_ns, estimate: write(t_ns, (
        *_odometry_numbers(estimate[0]), *covariance(estimate[1], _ENU_NED_6),
        *covariance(estimate[2], _FLU_FRD_6)))


def clock_writer():
    """Return ``write(t_ns) -> bytes``: a serialized rosgraph_msgs/Clock."""
    write = CdrWriter(Clock(), lambda msg, numbers: None, 0)
    return lambda t_ns: write(t_ns, ())


# --- guidance command (REP 147 command_trajectory) --------------------------------------

def _trajectory_numbers(command):
    """
    Return the 14 numbers of a command's trajectory point, in message order.

    Position [m; map ENU], orientation x, y, z, w (heading, level), velocity and
    acceleration [m/s, m/s^2; ENU], the yaw rate about Up [rad/s] (``0.0 - heading_rate``:
    a zero rate is +0.0 on the wire, as in a default Twist).
    """
    w, x, y, z = frames.quat_ned_frd_to_enu_flu_floats(
        frames.quat_from_euler(0.0, 0.0, command.heading))
    return (*frames.ned_to_enu(command.position_ned), x, y, z, w,
            *frames.ned_to_enu(command.velocity_ned), *frames.ned_to_enu(command.accel_ned),
            0.0 - getattr(command, 'heading_rate', 0.0))


def _fill_trajectory(msg, numbers):
    point = msg.points[0]
    tr, r = point.transforms[0].translation, point.transforms[0].rotation
    vel, acc = point.velocities[0].linear, point.accelerations[0].linear
    (tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w, vel.x, vel.y, vel.z,
     acc.x, acc.y, acc.z, point.velocities[0].angular.z) = numbers


def trajectory_from_command(t_ns, command):
    """Return a one-point trajectory_msgs/MultiDOFJointTrajectory (map ENU) of a command."""
    point = MultiDOFJointTrajectoryPoint(transforms=[Transform()], velocities=[Twist()],
                                         accelerations=[Twist()])
    msg = MultiDOFJointTrajectory(joint_names=['follower'], points=[point])
    msg.header.stamp, msg.header.frame_id = ns_to_stamp(t_ns), WORLD_FRAME
    _fill_trajectory(msg, _trajectory_numbers(command))
    return msg


def trajectory_writer():
    """Return ``write(t_ns, command) -> bytes``: :func:`trajectory_from_command` serialized."""
    zero = TrajectoryCommand(np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
    write = CdrWriter(trajectory_from_command(0, zero), _fill_trajectory, 14)
    return lambda t_ns, command: write(t_ns, _trajectory_numbers(command))


def command_from_trajectory(msg):
    """Return the TrajectoryCommand of a MultiDOFJointTrajectory, or None if malformed/NaN."""
    if len(msg.points) != 1 or len(msg.points[0].transforms) != 1:
        return None
    point = msg.points[0]
    tr, r = point.transforms[0].translation, point.transforms[0].rotation
    vel = point.velocities[0].linear if point.velocities else None
    acc = point.accelerations[0].linear if point.accelerations else None
    return _command_from_values((tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w),
                                (vel.x, vel.y, vel.z) if vel else None,
                                (acc.x, acc.y, acc.z) if acc else None,
                                point.velocities[0].angular.z if point.velocities else 0.0)


def _command_from_values(pose, velocity, accel, yaw_rate_up=0.0):
    """
    Return the command of translation xyz + rotation xyzw, velocity, acceleration (or None).

    ``yaw_rate_up`` is the first velocity's angular z [rad/s; ENU, about Up].
    """
    values = [*pose, *(velocity or ()), *(accel or ()), yaw_rate_up]
    if not _finite(values):
        return None
    x, y, z, w = pose[3:]
    q = frames.quat_enu_flu_to_ned_frd_floats(frames.quat_normalize_floats([w, x, y, z]))
    v = frames.enu_to_ned(velocity) if velocity else np.zeros(3)
    a = frames.enu_to_ned(accel) if accel else np.zeros(3)
    return TrajectoryCommand(frames.enu_to_ned(pose[:3]), v, a, frames.quat_to_euler(q)[2],
                             0.0 - yaw_rate_up)


# --- the autopilot's body angular-rate command ------------------------------------------

def _fill_vector3(msg, numbers):
    msg.vector.x, msg.vector.y, msg.vector.z = numbers


def _rate_numbers(rates_frd):
    if rates_frd is None:
        return (math.nan,) * 3
    return tuple(float(v) for v in frames.frd_to_flu(rates_frd))


def vector3_from_rate_command(t_ns, frame_id, rates_frd):
    """
    Return a geometry_msgs/Vector3Stamped of a body angular-rate command.

    ``rates_frd`` is (p, q, r) [rad/s; body FRD], written in FLU (``frame_id``, the
    vehicle's ``<name>/base_link``); None (an autopilot without rate commands) is written
    as NaN.
    """
    msg = Vector3Stamped()
    msg.header.stamp, msg.header.frame_id = ns_to_stamp(t_ns), frame_id
    _fill_vector3(msg, _rate_numbers(rates_frd))
    return msg


def rate_command_writer(frame_id):
    """Return ``write(t_ns, rates_frd) -> bytes``: :func:`vector3_from_rate_command` serialized."""
    write = CdrWriter(vector3_from_rate_command(0, frame_id, None), _fill_vector3, 3)
    return lambda t_ns, rates_frd: write(t_ns, _rate_numbers(rates_frd))


def rate_command_from_vector3(msg):
    """Return (p, q, r) [rad/s; body FRD] of a rate command, or None if NaN (none)."""
    v = msg.vector
    if not _finite((v.x, v.y, v.z)):
        return None
    return frames.flu_to_frd([v.x, v.y, v.z])


# --- named channels (actuators, internal signals) ---------------------------------------

def joint_state_from_channels(t_ns, channels, frame_id=''):
    """Return a sensor_msgs/JointState whose ``name``/``position`` hold the given channels."""
    msg = JointState(name=list(channels))
    msg.header.stamp, msg.header.frame_id = ns_to_stamp(t_ns), frame_id
    # One C-level conversion to doubles instead of a float() per value: the same numbers.
    msg.position = array('d', channels.values())
    return msg


def joint_state_writer(frame_id=''):
    """
    Return ``write(t_ns, channels) -> bytes``: :func:`joint_state_from_channels` serialized.

    A writer keeps the channel names of its first call; another set of names (or order)
    makes a new template.
    """
    writers = {}

    def write(t_ns, channels):
        names = tuple(channels)
        cdr = writers.get(names)
        if cdr is None:
            def fill(msg, numbers):
                msg.position = array('d', numbers)
            template = joint_state_from_channels(0, dict.fromkeys(names, 0.0), frame_id)
            cdr = writers[names] = CdrWriter(template, fill, len(names))
        return cdr(t_ns, tuple(channels.values()))
    return write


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


def _point_numbers(relative_ned):
    if relative_ned is None:
        return (math.nan,) * 3
    return tuple(float(v) for v in frames.ned_to_enu(relative_ned))


def _fill_point(msg, numbers):
    msg.point.x, msg.point.y, msg.point.z = numbers


def point_from_relative_position(t_ns, relative_ned):
    """
    Return a geometry_msgs/PointStamped of the measured leader position.

    ``relative_ned`` is leader minus follower [m; NED], or None for a dropped sample,
    which is published with NaN coordinates (an explicit "no measurement this tick").
    """
    msg = PointStamped()
    msg.header.stamp, msg.header.frame_id = ns_to_stamp(t_ns), LOS_FRAME
    _fill_point(msg, _point_numbers(relative_ned))
    return msg


def point_writer():
    """Return ``write(t_ns, relative_ned) -> bytes``: the serialized LOS PointStamped."""
    write = CdrWriter(point_from_relative_position(0, None), _fill_point, 3)
    return lambda t_ns, relative_ned: write(t_ns, _point_numbers(relative_ned))


def relative_position_from_point(msg):
    """Return leader minus follower [m; NED] of a LOS PointStamped, or None if no measurement."""
    p = msg.point
    return _relative_position_from_values((p.x, p.y, p.z))


def _relative_position_from_values(xyz):
    if not _finite(xyz):
        return None
    return frames.enu_to_ned(list(xyz))



# --- navigation sensors -----------------------------------------------------------------
#
# The sensors' frames: body readings in the vehicle's ``<name>/base_link`` (FLU on the wire,
# FRD in the cores), GPS in ``map`` (ENU on the wire, NED in the cores). Variances go into
# the messages' covariance fields, per axis; a part the sensor does not measure is marked
# as the message defines (Imu: orientation_covariance[0] = -1) or with a huge variance.

UNKNOWN_VARIANCE = 1.0e12
"""The variance that marks a quantity a message carries but the sensor does not measure."""


def _diag9(variances):
    v = [float(x) for x in variances]
    return array('d', [v[0], 0.0, 0.0, 0.0, v[1], 0.0, 0.0, 0.0, v[2]])


def _diag36(variances):
    cov = np.zeros((6, 6))
    np.fill_diagonal(cov, variances)
    return array('d', cov.ravel().tolist())


def imu_from_sample(t_ns, frame_id, specific_force_frd, rate_frd, accel_variance,
                    gyro_variance, msg=None):
    """
    Return a sensor_msgs/Imu of one IMU sample (no orientation: covariance[0] = -1).

    Specific force [m/s^2; FRD] and rate [rad/s; FRD] become ``linear_acceleration`` and
    ``angular_velocity`` in FLU; the variances [per axis] fill their covariance diagonals.
    """
    if msg is None:
        msg = Imu()
        msg.orientation_covariance[0] = -1.0
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    a, w = msg.linear_acceleration, msg.angular_velocity
    a.x, a.y, a.z = frames.frd_to_flu(specific_force_frd)
    w.x, w.y, w.z = frames.frd_to_flu(rate_frd)
    msg.linear_acceleration_covariance = _diag9([accel_variance] * 3)
    msg.angular_velocity_covariance = _diag9([gyro_variance] * 3)
    return msg


def sample_from_imu(msg):
    """Return (specific force [m/s^2; FRD], rate [rad/s; FRD]) of an Imu, or None if NaN."""
    a, w = msg.linear_acceleration, msg.angular_velocity
    return _imu_sample_from_values((a.x, a.y, a.z, w.x, w.y, w.z))


def _imu_sample_from_values(values):
    if not _finite(values):
        return None
    return frames.flu_to_frd(values[:3]), frames.flu_to_frd(values[3:])


def pose_from_gps_position(t_ns, position_ned, variances_ned, msg=None):
    """
    Return a geometry_msgs/PoseWithCovarianceStamped in ``map`` of a GPS position fix.

    ``variances_ned`` [m^2] per NED axis; the orientation (identity) is marked unknown.
    """
    if msg is None:
        msg = PoseWithCovarianceStamped()
        msg.pose.pose.orientation.w = 1.0
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = WORLD_FRAME
    p = msg.pose.pose.position
    p.x, p.y, p.z = frames.ned_to_enu(position_ned)
    var_enu = frames.ned_to_enu(variances_ned)
    msg.pose.covariance = _diag36(list(var_enu) + [UNKNOWN_VARIANCE] * 3)
    return msg


def gps_position_from_pose(msg):
    """Return the position [m; NED] of a GPS PoseWithCovarianceStamped, or None if NaN."""
    p = msg.pose.pose.position
    return _ned_from_enu_values([p.x, p.y, p.z])


def _ned_from_enu_values(xyz):
    """Return a finite ENU vector's NED twin, or None if NaN/Inf."""
    return frames.enu_to_ned(xyz) if _finite(xyz) else None


def twist_from_gps_velocity(t_ns, velocity_ned, variance, msg=None):
    """
    Return a geometry_msgs/TwistWithCovarianceStamped in ``map`` of a GPS velocity.

    ``variance`` [(m/s)^2] per axis; the angular part is marked unknown.
    """
    if msg is None:
        msg = TwistWithCovarianceStamped()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = WORLD_FRAME
    v = msg.twist.twist.linear
    v.x, v.y, v.z = frames.ned_to_enu(velocity_ned)
    msg.twist.covariance = _diag36([variance] * 3 + [UNKNOWN_VARIANCE] * 3)
    return msg


def gps_velocity_from_twist(msg):
    """Return the velocity [m/s; NED] of a GPS TwistWithCovarianceStamped, or None if NaN."""
    v = msg.twist.twist.linear
    return _ned_from_enu_values([v.x, v.y, v.z])


def magnetic_field_from_vector(t_ns, frame_id, field_frd, variance, msg=None):
    """Return a sensor_msgs/MagneticField of a body-frame reading [T; FRD -> FLU]."""
    if msg is None:
        msg = MagneticField()
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    m = msg.magnetic_field
    m.x, m.y, m.z = frames.frd_to_flu(field_frd)
    msg.magnetic_field_covariance = _diag9([variance] * 3)
    return msg


def vector_from_magnetic_field(msg):
    """Return the field [T; FRD] of a MagneticField, or None if NaN."""
    m = msg.magnetic_field
    return _frd_from_flu_values([m.x, m.y, m.z])


def _frd_from_flu_values(xyz):
    return frames.flu_to_frd(xyz) if _finite(xyz) else None


def range_from_altimeter(t_ns, frame_id, measured, variance, min_range, max_range,
                         field_of_view=0.35, msg=None):
    """
    Return a sensor_msgs/Range (ULTRASOUND) of an altimeter reading [m].

    ``measured`` is the slant range, or -inf/+inf for too close/no return (REP 117).
    The message's fields are float32.
    """
    if msg is None:
        msg = Range()
        msg.radiation_type = Range.ULTRASOUND
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = frame_id
    msg.field_of_view = float(field_of_view)
    msg.min_range, msg.max_range = float(min_range), float(max_range)
    msg.range = float(measured)
    msg.variance = float(variance)
    return msg


_FLOAT32_LE = struct.Struct('<f')


def altimeter_writer(frame_id, variance, min_range, max_range, field_of_view=0.35):
    """
    Return ``write(t_ns, measured) -> bytes``: :func:`range_from_altimeter` serialized.

    Only the stamp and the range vary: they are packed into the bytes of a template, the
    range as float32 as rclpy converts it (a C cast from the double; struct packs the same).
    """
    template = serialized_as_sent(range_from_altimeter(0, frame_id, 0.0, variance, min_range,
                                                       max_range, field_of_view))
    cursor = _CdrCursor(template, 8)
    cursor.skip_string()  # the header's frame_id
    cursor.offset += 1  # radiation_type (uint8)
    cursor.floats(3)  # field_of_view, min_range, max_range
    offset = 4 + cursor.offset + -cursor.offset % 4

    def write(t_ns, measured):
        data = bytearray(template)
        _STAMP_LE.pack_into(data, 4, *divmod(t_ns, 1_000_000_000))
        _FLOAT32_LE.pack_into(data, offset, float(measured))
        return bytes(data)
    return write


def altimeter_from_range(msg):
    """Return the range [m] of a Range (+-inf: no return), or None if NaN."""
    return _altitude_from_value(float(msg.range))


def _altitude_from_value(value):
    return None if math.isnan(value) else value


# The sensors' messages as the EKF reads them: CDR bytes in, the object readers' values out
# (the same doubles; Range's float32 unpacked as rclpy unpacks it), without a message object.

@_header_message_reader(Imu, sample_from_imu)
def imu_sample_from_cdr(cursor):
    """:func:`sample_from_imu` of a serialized Imu."""
    # orientation (4), its covariance (9), angular_velocity (3), its covariance (9),
    # linear_acceleration (3)
    v = cursor.doubles(28)
    return _imu_sample_from_values(v[25:28] + v[13:16])


@_header_message_reader(PoseWithCovarianceStamped, gps_position_from_pose)
def gps_position_from_pose_cdr(cursor):
    """:func:`gps_position_from_pose` of a serialized PoseWithCovarianceStamped."""
    return _ned_from_enu_values(list(cursor.doubles(3)))


@_header_message_reader(TwistWithCovarianceStamped, gps_velocity_from_twist)
def gps_velocity_from_twist_cdr(cursor):
    """:func:`gps_velocity_from_twist` of a serialized TwistWithCovarianceStamped."""
    return _ned_from_enu_values(list(cursor.doubles(3)))


@_header_message_reader(MagneticField, vector_from_magnetic_field)
def vector_from_magnetic_field_cdr(cursor):
    """:func:`vector_from_magnetic_field` of a serialized MagneticField."""
    return _frd_from_flu_values(list(cursor.doubles(3)))


@_header_message_reader(Range, altimeter_from_range)
def altimeter_from_range_cdr(cursor):
    """:func:`altimeter_from_range` of a serialized Range."""
    cursor.offset += 1  # radiation_type (uint8)
    _, _, _, measured = cursor.floats(4)  # field_of_view, min_range, max_range, range
    return _altitude_from_value(measured)


def stamped_cdr(read):
    """Return ``read(data) -> (stamp [ns], value)`` of a CDR reader; None if it rejects."""
    def stamped(data):
        value = read(data)
        return None if value is None else (stamp_ns_from_cdr(data), value)
    stamped.__doc__ = read.__doc__
    return stamped
