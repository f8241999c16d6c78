"""
The guidance command every core works with (ROS-free): the trajectory of paper Eq. 23.

One type for what guidance sends, what the autopilot flies and what the in-process loop
passes between them; ``aff_common.ros.conversions`` turns it into a
trajectory_msgs/MultiDOFJointTrajectory and back. Frames and units: NED [m], [m/s],
[m/s^2]; heading [rad, from North, clockwise].
"""

import numpy as np


class TrajectoryCommand:
    """
    Trajectory command (paper Eq. 23): ``theta_com = phi_com = 0`` is implied.

    Parameters
    ----------
    position_ned : array_like, shape (3,)
        P_com [m; NED].
    velocity_ned : array_like, shape (3,)
        V_com [m/s; NED].
    accel_ned : array_like, shape (3,), optional
        Feed-forward acceleration [m/s^2; NED] (zeros for the paper's guidance law).
    heading : float, optional
        psi_com = lambda_A [rad, from North, clockwise].
    heading_rate : float, optional
        Feed-forward heading rate [rad/s, about Down] (0 in Eq. 23); on the wire the first
        velocity's angular z (ENU: about Up, negated).

    The vectors are float arrays (not copied when they already are); the consumers check
    that they are finite.
    """

    __slots__ = ('position_ned', 'velocity_ned', 'accel_ned', 'heading', 'heading_rate')

    def __init__(self, position_ned, velocity_ned, accel_ned=(0.0, 0.0, 0.0), heading=0.0,
                 heading_rate=0.0):
        self.position_ned = np.asarray(position_ned, dtype=float)
        self.velocity_ned = np.asarray(velocity_ned, dtype=float)
        self.accel_ned = np.asarray(accel_ned, dtype=float)
        self.heading = float(heading)
        self.heading_rate = float(heading_rate)
