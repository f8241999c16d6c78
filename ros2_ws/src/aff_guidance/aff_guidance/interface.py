"""
Measurement and output types shared by every guidance law, plus a delay line (ROS-free).

Frames and units: world NED horizontal ``(North, East)`` [m], [m/s], [m/s^2]; angles
[rad, from North, clockwise].
"""

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class GuidanceMeasurement:
    """
    What the follower knows at one guidance tick.

    Attributes
    ----------
    range : float
        Horizontal range R to the leader [m] (LOS sensor); NaN if the sample was dropped.
    los_angle : float
        LOS angle lambda_A [rad, from North, clockwise] (LOS sensor; any multiple of 2 pi,
        the law unwraps it); NaN if the sample was dropped.
    position_ne : numpy.ndarray, shape (2,)
        Own position [m; North, East] (navigation).
    velocity_ne : numpy.ndarray, shape (2,)
        Own velocity [m/s; North, East] (navigation).
    heading : float
        Own heading (yaw) [rad, from North, clockwise] (navigation).

    """

    range: float
    los_angle: float
    position_ne: np.ndarray
    velocity_ne: np.ndarray
    heading: float

    @property
    def los_valid(self):
        """True if both LOS values are finite (the sample was not dropped)."""
        return math.isfinite(self.range) and math.isfinite(self.los_angle)

    @property
    def speed(self):
        """Speed along the heading ``V_F = v . [cos psi, sin psi]`` [m/s]."""
        v = np.asarray(self.velocity_ne, dtype=float)
        return float(v[0] * math.cos(self.heading) + v[1] * math.sin(self.heading))


@dataclasses.dataclass(frozen=True)
class GuidanceOutput:
    """
    The trajectory command of one guidance tick (paper Eq. 23) and internal signals.

    Attributes
    ----------
    position_cmd_ne : numpy.ndarray, shape (2,)
        Integrated position command P_com at the tick [m; North, East].
    velocity_cmd_ne : numpy.ndarray, shape (2,)
        Velocity command [m/s; North, East].
    accel_cmd_ne : numpy.ndarray, shape (2,)
        Acceleration feed-forward [m/s^2; North, East].
    heading_cmd : float
        Heading command = lambda_A, unwrapped (continuous) [rad, from North, clockwise].
    signals : dict of str to float
        Internal signals, SI (see each law's documentation).

    """

    position_cmd_ne: np.ndarray
    velocity_cmd_ne: np.ndarray
    accel_cmd_ne: np.ndarray
    heading_cmd: float
    signals: dict


class DelayLine:
    """
    Fixed-length history of scalars; ``get(k)`` is the value pushed ``k`` pushes ago.

    Parameters
    ----------
    length : int
        Number of samples kept (``get`` accepts 0 .. length - 1).
    initial : float
        Value the history is filled with.

    """

    def __init__(self, length, initial=0.0):
        self._buf = np.full(max(int(length), 1), float(initial))
        self._head = 0

    def push(self, value):
        """Store ``value`` as the newest sample."""
        self._head = (self._head + 1) % self._buf.size
        self._buf[self._head] = value

    def get(self, k):
        """Return the sample pushed ``k`` pushes ago (0 = newest)."""
        return float(self._buf[(self._head - k) % self._buf.size])
