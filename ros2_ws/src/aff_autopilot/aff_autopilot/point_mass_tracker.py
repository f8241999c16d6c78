"""
Trajectory tracker for the ``point_mass`` plant (ROS-free).

The guidance law sends the paper's Eq. 23 trajectory command: integrated position P_com,
velocity V_com and heading psi_com = lambda_A (docs/paper-notes.md §4.8). The point-mass plant
takes a velocity and a heading command, so this autopilot only closes a proportional position
loop around the velocity feed-forward:

    v = V_com + k_p * clip_norm(P_com - P, max_position_error)

The clip is the 50 ft wind-up guard of docs/paper-notes.md §4.8: a large position error (a
saturated plant, a hover start) cannot ask for more than ``k_p * max_position_error`` of
correction. A heading-rate feed-forward in the command (guidance sends one with a bearing
offset, docs/formations.md §4.2) is turned into a heading lead, ``psi_com + T r``: the
plant's heading is a first-order lag of time constant T, which follows a ramp of rate r
T r behind, and the lead removes that.
Horizontal only, NED [m], [m/s], headings [rad, from North, clockwise].
"""

import dataclasses
import math

import numpy as np

from aff_common.config import dataclass_from_config


@dataclasses.dataclass(frozen=True)
class TrackerParams:
    """
    Parameters of the point-mass tracker.

    Attributes
    ----------
    position_gain : float
        Proportional gain k_p of the position loop [1/s], >= 0 (0 = velocity feed-forward only).
    max_position_error : float
        Position error magnitude beyond which the correction stops growing [m], > 0
        (default 15.24 m = 50 ft, docs/paper-notes.md §4.8).
    heading_lead : float
        Lead T [s] on a commanded heading rate, >= 0: the heading sent is
        ``heading_cmd + T heading_rate`` (default 0.5 s, the point-mass plant's
        ``heading_time_constant``); no rate (the paper's Eq. 23) sends the command as it is.

    """

    position_gain: float = 0.5
    max_position_error: float = 15.24
    heading_lead: float = 0.5

    @classmethod
    def from_config(cls, mapping, section='autopilot.point_mass'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        return dataclass_from_config(cls, section, mapping, ranges={
            'position_gain': (0.0, None, False), 'max_position_error': (0.0, None, True),
            'heading_lead': (0.0, None, False)})


def _horizontal(name, value):
    """Return the North, East part of a (2,) or (3,) vector as floats, rejecting non-finite."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        v = value.tolist()
    elif isinstance(value, (list, tuple)) and all(isinstance(x, (float, int)) for x in value):
        v = [float(x) for x in value]
    else:
        v = np.asarray(value, dtype=float).reshape(-1).tolist()
    if len(v) not in (2, 3):
        raise ValueError(f'{name} must have 2 or 3 components, got {len(v)}')
    if not math.isfinite(v[0] + v[1]):   # finite only if both are (cheaper than np.all)
        raise ValueError(f'{name} is not finite: {v}')
    return v[0], v[1]


class PointMassTracker:
    """
    Position-plus-feed-forward velocity tracker for the point-mass plant.

    Parameters
    ----------
    params : TrackerParams
        Gains and the wind-up guard.

    Attributes
    ----------
    guard_active : bool
        True if the last :meth:`step` clipped the position error.

    """

    def __init__(self, params):
        self.params = params
        self.guard_active = False

    def step(self, position_cmd_ne, velocity_cmd_ne, heading_cmd, position_ne, velocity_ne,
             heading, heading_rate=0.0):
        """
        Return the plant commands for one autopilot tick.

        Parameters
        ----------
        position_cmd_ne : array_like, shape (2,) or (3,)
            Commanded position P_com [m; NED, horizontal part used].
        velocity_cmd_ne : array_like, shape (2,) or (3,)
            Commanded velocity V_com [m/s; NED, horizontal part used].
        heading_cmd : float
            Commanded heading [rad, from North, clockwise]; passed through.
        position_ne : array_like, shape (2,) or (3,)
            Estimated position [m; NED].
        velocity_ne, heading : array_like, float
            Estimated velocity [m/s; NED] and heading [rad]; unused by this proportional law,
            kept so that every autopilot has the same inputs.
        heading_rate : float
            Commanded heading rate [rad/s, clockwise] (0: none); adds the ``heading_lead``.

        Returns
        -------
        (numpy.ndarray, float)
            Velocity command [m/s; North, East] and heading command [rad].

        Raises
        ------
        ValueError
            If a command or the position is not finite.

        """
        # Scalar form on Python floats: the numpy 2-vector operations, element by element.
        pc_n, pc_e = _horizontal('position_cmd_ne', position_cmd_ne)
        p_n, p_e = _horizontal('position_ne', position_ne)
        e_n, e_e = pc_n - p_n, pc_e - p_e
        v_n, v_e = _horizontal('velocity_cmd_ne', velocity_cmd_ne)
        if not math.isfinite(heading_cmd):
            raise ValueError(f'heading_cmd is not finite: {heading_cmd!r}')
        norm = math.hypot(e_n, e_e)
        limit = self.params.max_position_error
        self.guard_active = norm > limit
        if self.guard_active:
            s = limit / norm
            e_n, e_e = e_n * s, e_e * s
        k = self.params.position_gain
        if heading_rate:
            if not math.isfinite(heading_rate):
                raise ValueError(f'heading_rate is not finite: {heading_rate!r}')
            heading_cmd = heading_cmd + self.params.heading_lead * heading_rate
        return np.array((v_n + k * e_n, v_e + k * e_e)), float(heading_cmd)
