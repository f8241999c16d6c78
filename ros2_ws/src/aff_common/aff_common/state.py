"""
The vehicle state every core works with (ROS-free): position, velocity, attitude and rates.

One type for the plant's truth, the navigation estimate and what the autopilot flies on;
``aff_common.ros.conversions`` turns it into nav_msgs/Odometry and back. Frames and units:
NED [m], [m/s], quaternion ``[w, x, y, z]`` body FRD -> NED, rates [rad/s; body FRD].
"""

import numpy as np

from . import frames


class VehicleState:
    """
    Vehicle state in the cores' conventions (a value: the arrays are copies).

    Parameters
    ----------
    position_ned : array_like, shape (3,)
        [m; NED].
    velocity_ned : array_like, shape (3,)
        [m/s; NED].
    quaternion : array_like, shape (4,)
        [w, x, y, z; body FRD -> NED].
    rates_frd : array_like, shape (3,)
        [rad/s; body FRD].
    euler : sequence of 3 floats, optional
        The ZYX Euler angles (roll, pitch, heading) [rad] ``quaternion`` was built from; kept
        exactly (see :meth:`from_euler`). Without them they are computed from the quaternion.

    """

    __slots__ = ('position_ned', 'velocity_ned', 'quaternion', 'rates_frd', '_euler')

    def __init__(self, position_ned, velocity_ned, quaternion, rates_frd, euler=None):
        self.position_ned = np.array(position_ned, dtype=float)
        self.velocity_ned = np.array(velocity_ned, dtype=float)
        self.quaternion = np.array(quaternion, dtype=float)
        self.rates_frd = np.array(rates_frd, dtype=float)
        self._euler = None if euler is None else tuple(euler)

    @classmethod
    def from_euler(cls, position_ned, velocity_ned, euler, rates_frd):
        """
        Return the state with the attitude given as ZYX Euler angles (roll, pitch, heading).

        The angles are kept, so ``heading`` returns the heading given, bit for bit (a
        quaternion round trip would change its last digits).
        """
        return cls(position_ned, velocity_ned, frames.quat_from_euler(*euler), rates_frd, euler)

    @property
    def euler(self):
        """Return (roll, pitch, heading) [rad; ZYX, NED/FRD]."""
        if self._euler is None:
            self._euler = frames.quat_to_euler(self.quaternion)
        return self._euler

    @property
    def heading(self):
        """Return the heading [rad, from North, clockwise]."""
        return self.euler[2]

    def replace(self, **changes):
        """Return a copy with the given fields (``position_ned``, ...) replaced."""
        fields = {name: getattr(self, name) for name in self.__slots__[:4]}
        euler = self._euler if 'quaternion' not in changes else None
        return VehicleState(**{**fields, **changes}, euler=euler)
