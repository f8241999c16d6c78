"""
Frames and attitude math shared by every package (numpy only, no ROS).

Conventions
-----------
* Quaternions are ``[w, x, y, z]`` (scalar first), Hamilton product, and rotate
  vectors from the body frame to the world frame: ``v_world = q * v_body * q^-1``.
  ROS messages use ``(x, y, z, w)``; only the node conversion modules reorder.
* World frames: ``map`` ENU on the wire (REP 103), NED inside the helicopter model
  and autopilot. Body frames: FLU on the wire, FRD inside.
* Euler angles are ZYX (yaw, pitch, roll) as in aerospace use. In NED/FRD the yaw
  is the compass heading (0 = North, positive clockwise seen from above); in
  ENU/FLU the yaw is measured from East, counter-clockwise (REP 103).
  ``heading_ned = pi/2 - yaw_enu``.
"""

import math

import numpy as np

# The ENU <-> NED (and FLU <-> FRD) swap is its own inverse.
_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v):
    """Convert a vector (or an (N, 3) array of them) between ENU and NED; self-inverse."""
    return np.asarray(v, dtype=float) @ _ENU_NED.T


ned_to_enu = enu_to_ned


def flu_to_frd(v):
    """Convert a body vector between FLU and FRD; self-inverse."""
    return np.asarray(v, dtype=float) @ _FLU_FRD.T


frd_to_flu = flu_to_frd


def _floats(v):
    """
    Return a 1-D array's elements as Python floats (anything else unchanged).

    Arithmetic on Python floats is the same IEEE arithmetic as on numpy scalars, several times
    faster: the scalar formulas below give the same bits either way.
    """
    return v.tolist() if isinstance(v, np.ndarray) and v.ndim == 1 else v


def quat_multiply_floats(q1, q2):
    """Return the Hamilton product ``q1 * q2`` of two ``[w, x, y, z]`` quaternions as floats."""
    w1, x1, y1, z1 = _floats(q1)
    w2, x2, y2, z2 = _floats(q2)
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def quat_multiply(q1, q2):
    """Return the Hamilton product ``q1 * q2`` of two ``[w, x, y, z]`` quaternions."""
    return np.array(quat_multiply_floats(q1, q2))


def quat_normalize_floats(q):
    """Return ``q`` (4,) scaled to unit norm, with a non-negative scalar part, as floats."""
    a = np.asarray(q, dtype=float)
    # numpy's dot, not a Python sum of squares: BLAS may fuse multiply-adds, and the norm
    # keeps the bits it always had.
    n = math.sqrt(a @ a)
    if n == 0.0:
        return (math.nan,) * 4      # numpy's 0 / 0, as before (a caller rejects non-finite)
    w, x, y, z = a.tolist()
    w, x, y, z = w / n, x / n, y / n, z / n
    return (-w, -x, -y, -z) if w < 0.0 else (w, x, y, z)


def quat_normalize(q):
    """Return ``q`` (4,) scaled to unit norm, with a non-negative scalar part."""
    return np.array(quat_normalize_floats(q))


def quat_to_dcm_floats(q):
    """Return the rotation matrix of :func:`quat_to_dcm` as 9 floats, row by row."""
    w, x, y, z = _floats(q)
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )


def quat_to_dcm(q):
    """
    Return the rotation matrix ``C`` with ``v_world = C @ v_body``.

    Parameters
    ----------
    q : array_like, shape (4,)
        Unit quaternion ``[w, x, y, z]``, body -> world.

    """
    # Built flat and reshaped: numpy makes a flat list into an array faster than nested ones.
    return np.array(quat_to_dcm_floats(q)).reshape(3, 3)


def _euler_to_quat(roll, pitch, yaw, cos, sin):
    cr, sr = cos(roll / 2), sin(roll / 2)
    cp, sp = cos(pitch / 2), sin(pitch / 2)
    cy, sy = cos(yaw / 2), sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_from_euler_floats(roll, pitch, yaw):
    """Return the ``[w, x, y, z]`` quaternion of scalar ZYX Euler angles [rad] as floats."""
    # math's cos and sin: the same values as numpy's for float64, faster.
    return _euler_to_quat(roll, pitch, yaw, math.cos, math.sin)


def quat_from_euler(roll, pitch, yaw):
    """Return the ``[w, x, y, z]`` quaternion of ZYX Euler angles [rad]."""
    if isinstance(roll, float) and isinstance(pitch, float) and isinstance(yaw, float):
        return np.array(quat_from_euler_floats(roll, pitch, yaw))
    return np.array(_euler_to_quat(roll, pitch, yaw, np.cos, np.sin))


def _yaw(w, x, y, z):
    # numpy's arctan2 (and arcsin below) are kept: math's differ in the last bit for some
    # arguments.
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_to_yaw(q):
    """Return the ZYX yaw (heading in NED) [rad] of a unit quaternion (the third Euler angle)."""
    return _yaw(*_floats(q))


def quat_to_euler(q):
    """Return ZYX Euler angles ``(roll, pitch, yaw)`` [rad] of a unit quaternion."""
    w, x, y, z = _floats(q)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    pitch = np.arcsin(min(max(s, -1.0), 1.0) if isinstance(s, float) else np.clip(s, -1.0, 1.0))
    return roll, pitch, _yaw(w, x, y, z)


# The constant rotation between the ENU/FLU and NED/FRD attitude conventions:
# q_enu_flu = Q_ENU_NED * q_ned_frd * Q_FLU_FRD (both are 180-degree rotations).
_Q_ENU_NED = np.array([0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0])
_Q_FLU_FRD = np.array([0.0, 1.0, 0.0, 0.0])


_Q_ENU_NED_FLOATS = tuple(_Q_ENU_NED.tolist())
_Q_FLU_FRD_FLOATS = tuple(_Q_FLU_FRD.tolist())


def quat_ned_frd_to_enu_flu_floats(q):
    """Return :func:`quat_ned_frd_to_enu_flu` as 4 floats (the same operations, no arrays)."""
    return quat_normalize_floats(quat_multiply_floats(
        quat_multiply_floats(_Q_ENU_NED_FLOATS, q), _Q_FLU_FRD_FLOATS))


def quat_ned_frd_to_enu_flu(q):
    """Convert a body(FRD)->NED attitude quaternion to body(FLU)->ENU."""
    return np.array(quat_ned_frd_to_enu_flu_floats(q))


quat_enu_flu_to_ned_frd = quat_ned_frd_to_enu_flu  # both rotations are their own inverse
quat_enu_flu_to_ned_frd_floats = quat_ned_frd_to_enu_flu_floats


def yaw_enu_to_heading(yaw_enu):
    """Convert an ENU yaw (from East, CCW) to a NED heading (from North, CW) [rad]."""
    return np.pi / 2 - yaw_enu


def wrap_angle(a):
    """Wrap an angle (or an array of them) to [-pi, pi) [rad]."""
    if isinstance(a, float):
        # A scalar: Python's float % is numpy's (fmod, then the divisor's sign), faster.
        return (a + np.pi) % (2 * np.pi) - np.pi
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def unwrap_near(angle, reference):
    """Return ``angle`` shifted by a multiple of 2 pi to lie within pi of ``reference``."""
    return reference + wrap_angle(angle - reference)


def euler_rates(roll, pitch, rates_body):
    """
    Return the ZYX Euler-angle rates of body rates (the attitude kinematics in Euler form).

    Parameters
    ----------
    roll, pitch : float
        Current roll and pitch [rad] (singular at pitch = +-pi/2).
    rates_body : array_like, shape (3,)
        Body rates p, q, r [rad/s; body FRD].

    Returns
    -------
    tuple of float
        (roll rate, pitch rate, yaw rate) [rad/s].

    """
    p, q, r = rates_body
    sr, cr = np.sin(roll), np.cos(roll)
    qr = q * sr + r * cr
    return (p + qr * np.tan(pitch), q * cr - r * sr, qr / np.cos(pitch))


def skew(v):
    """Return the cross-product matrix ``[v x]`` of a 3-vector (``skew(a) @ b == a x b``)."""
    x, y, z = _floats(v)
    return np.array([0.0, -z, y, z, 0.0, -x, -y, x, 0.0]).reshape(3, 3)


def quat_from_rotvec(phi):
    """
    Return the unit quaternion ``[w, x, y, z]`` of a rotation vector (the exponential map).

    Parameters
    ----------
    phi : array_like, shape (3,)
        Rotation axis times angle [rad], in the frame the rotation acts in.

    """
    x, y, z = _floats(phi)
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-8:  # second-order series: exact to double precision there
        return np.array([1.0 - angle * angle / 8.0, x / 2.0, y / 2.0, z / 2.0])
    s = math.sin(angle / 2.0) / angle
    return np.array([math.cos(angle / 2.0), x * s, y * s, z * s])


def rotvec_from_quat(q):
    """Return the rotation vector [rad] of a unit quaternion ``[w, x, y, z]`` (the log map)."""
    w, x, y, z = _floats(quat_normalize(q))
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])
    angle = 2.0 * math.atan2(s, w)
    return np.array([x, y, z]) * (angle / s)
