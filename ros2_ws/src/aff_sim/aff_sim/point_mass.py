"""
Fidelity level ``point_mass``: the paper's guidance-design model of the follower (ROS-free).

Moon et al. (2007) design the guidance law on a point-mass model whose velocity points along body
x (docs/paper-notes.md §1, §4.8). This plant is that model in the horizontal plane at constant
altitude:

* the horizontal velocity vector follows its command through a first-order lag of time constant
  ``velocity_time_constant``, with the acceleration magnitude clipped to ``max_accel``;
* the heading follows its command (shortest way round) through a first-order lag of time
  constant ``heading_time_constant``, with the rate clipped to ``max_yaw_rate``.

The commands are held constant over a step, and along a constant command the error keeps its
direction, so each substep is integrated in closed form (linear decay while saturated, then
exponential). The result is exact for any ``substep``; the substep only fixes the granularity at
which a future coupled model would update. Frames and units: NED [m], [m/s], headings
[rad, from North, clockwise].
"""

import dataclasses
import math

import numpy as np

from aff_common.compiled import HYPOT_EXACT, hypot, jit, jitable
from aff_common.config import dataclass_from_config
from aff_common.frames import wrap_angle

_TWO_PI = 2 * math.pi

FIDELITY = 'point_mass'
"""Name of this fidelity level in configurations (``plant.fidelity``)."""


@dataclasses.dataclass(frozen=True)
class PointMassParams:
    """
    Parameters of the point-mass plant.

    Attributes
    ----------
    velocity_time_constant : float
        Lag of the velocity response [s], > 0 (tau_v = 2 s as in the [V] check of
        docs/paper-notes.md §0.3).
    max_accel : float
        Limit on the horizontal acceleration magnitude [m/s^2], > 0.
    heading_time_constant : float
        Lag of the heading response [s], > 0.
    max_yaw_rate : float
        Limit on the heading rate [rad/s], > 0 (default 30 deg/s).
    substep : float
        Internal integration step [s], > 0; must divide every exchange ``dt`` exactly.
    altitude : float
        Constant height above the NED origin [m], >= 0 (position Down = -altitude).

    """

    velocity_time_constant: float = 2.0
    max_accel: float = 3.0
    heading_time_constant: float = 0.5
    max_yaw_rate: float = 0.5236
    substep: float = 0.002
    altitude: float = 20.0

    @classmethod
    def from_config(cls, mapping, section='plant.point_mass'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        positive = (0.0, None, True)
        return dataclass_from_config(cls, section, mapping, ranges={
            'velocity_time_constant': positive, 'max_accel': positive,
            'heading_time_constant': positive, 'max_yaw_rate': positive,
            'substep': positive, 'altitude': (0.0, None, False)})


@jitable
def _saturated_lag(error, tau, limit, h):
    """
    Propagate ``dE/dt = -min(E / tau, limit)`` exactly over ``h`` [s] from ``E = error >= 0``.

    Returns ``(E(h), integral of E over [0, h])``.

    """
    knee = tau * limit          # below this error the lag is linear (unsaturated)
    integral = 0.0
    if error > knee:
        t_sat = (error - knee) / limit
        if t_sat >= h:
            return error - limit * h, error * h - 0.5 * limit * h * h
        integral = error * t_sat - 0.5 * limit * t_sat * t_sat
        error, h = knee, h - t_sat
    decay = math.exp(-h / tau)
    return error * decay, integral + error * tau * (1.0 - decay)


@jit
def _integrate(pn, pe, vn, ve, psi, vcn, vce, heading_cmd, n, h, tau_v, a_max, tau_h,
               rate_max):
    """
    Integrate ``n`` substeps of ``h`` [s] with the commands held; return the new state.

    Scalars (NED North, East [m], [m/s], headings [rad]): the same operations in the same
    order as the 2-vector numpy form. Returns ``(pn, pe, vn, ve, an, ae, heading, yaw_rate)``:
    position, velocity, the acceleration at the end [m/s^2], the heading wrapped to
    [-pi, pi) and the heading rate at the end [rad/s]. Compiled where :func:`hypot` is
    ``math.hypot`` bit for bit (``aff_common.compiled.HYPOT_EXACT``), its Python source
    elsewhere.
    """
    for _ in range(n):
        # Velocity: the error v_cmd - v keeps its direction, so only its magnitude moves.
        en, ee = vcn - vn, vce - ve
        mag = hypot(en, ee)
        if mag > 0.0:
            un, ue = en / mag, ee / mag
            mag, integral = _saturated_lag(mag, tau_v, a_max, h)
            pn, pe = pn + vcn * h - un * integral, pe + vce * h - ue * integral
            vn, ve = vcn - un * mag, vce - ue * mag
        else:
            pn, pe = pn + vn * h, pe + ve * h
        # Heading: same law on the wrapped (shortest-way) heading error.
        d = (heading_cmd - psi + math.pi) % _TWO_PI - math.pi   # wrap_angle's float form
        mag, _ = _saturated_lag(abs(d), tau_h, rate_max, h)
        psi = psi + d - math.copysign(mag, d)
    en, ee = vcn - vn, vce - ve
    mag = hypot(en, ee)
    scale = min(1.0 / tau_v, a_max / mag) if mag > 0.0 else 0.0
    d = (heading_cmd - psi + math.pi) % _TWO_PI - math.pi
    return (pn, pe, vn, ve, en * scale, ee * scale, (psi + math.pi) % _TWO_PI - math.pi,
            math.copysign(min(abs(d) / tau_h, rate_max), d))


_STEP = _integrate if HYPOT_EXACT else _integrate.py_func
_warm = []


def warm_up():
    """
    Compile (or load from numba's cache) the substep loop; return the seconds it took.

    Once per process (later calls return 0); :class:`PointMassPlant` calls it when it is
    built, so a node does not compile in its first step.
    """
    import time
    if _warm or _STEP is not _integrate:
        return 0.0
    _warm.append(True)
    start = time.perf_counter()
    _integrate(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1, 0.002, 2.0, 3.0, 0.5, 0.5)
    return time.perf_counter() - start


def substeps(params, dt):
    """
    Return the number of substeps of ``params`` in ``dt`` [s].

    Raises
    ------
    ValueError
        If ``dt`` is not a positive whole multiple of ``params.substep``.

    """
    n = dt / params.substep if math.isfinite(dt) else math.nan
    if not (n >= 0.5 and abs(n - round(n)) <= 1e-9 * max(1.0, n)):
        raise ValueError(
            f'point_mass: dt = {dt!r} s is not a positive whole multiple of the substep '
            f'{params.substep!r} s')
    return int(round(n))


class PointMassPlant:
    """
    Horizontal point mass at constant altitude (fidelity ``point_mass``).

    Parameters
    ----------
    params : PointMassParams
        Plant parameters.
    position_ned : array_like, shape (2,) or (3,)
        Initial position [m; NED]; the Down component is replaced by ``-params.altitude``.
    heading : float
        Initial heading [rad, from North, clockwise].
    velocity_ne : array_like, shape (2,), optional
        Initial horizontal velocity [m/s; North, East] (default: hover).

    Attributes
    ----------
    position_ned : numpy.ndarray, shape (3,)
        Position [m; NED].
    velocity_ned : numpy.ndarray, shape (3,)
        Velocity [m/s; NED] (Down component always 0).
    accel_ned : numpy.ndarray, shape (3,)
        Acceleration at the end of the last step [m/s^2; NED].
    heading : float
        Heading [rad, from North, clockwise, in [-pi, pi)].
    yaw_rate : float
        Heading rate at the end of the last step [rad/s, positive clockwise].

    """

    def __init__(self, params, position_ned=(0.0, 0.0, 0.0), heading=0.0, velocity_ne=(0.0, 0.0)):
        self.params = params
        p = np.asarray(position_ned, dtype=float).reshape(-1)
        self.position_ned = np.array([p[0], p[1], -params.altitude])
        v = np.asarray(velocity_ne, dtype=float).reshape(2)
        self.velocity_ned = np.array([v[0], v[1], 0.0])
        self.accel_ned = np.zeros(3)
        self.heading = float(wrap_angle(heading))
        self.yaw_rate = 0.0
        self._dt = self._n = None     # the last step's dt and its substep count
        warm_up()

    def substeps(self, dt):
        """Return the number of substeps in ``dt`` [s] (:func:`substeps`)."""
        return substeps(self.params, dt)

    def step(self, velocity_cmd_ne, heading_cmd, dt):
        """
        Advance the plant by exactly ``dt`` [s] with the commands held constant.

        Parameters
        ----------
        velocity_cmd_ne : array_like, shape (2,)
            Commanded horizontal velocity [m/s; North, East].
        heading_cmd : float
            Commanded heading [rad, from North, clockwise]; any multiple of 2 pi.
        dt : float
            Step [s], a whole multiple of ``params.substep``.

        Raises
        ------
        ValueError
            Non-finite command, wrong shape, or ``dt`` not a multiple of the substep. The
            state is unchanged when this is raised.

        """
        if (type(velocity_cmd_ne) is tuple and len(velocity_cmd_ne) == 2
                and type(velocity_cmd_ne[0]) is float and type(velocity_cmd_ne[1]) is float):
            vcn, vce = velocity_cmd_ne     # the backend's form, without numpy's conversion
        else:
            v_cmd = np.asarray(velocity_cmd_ne, dtype=float)
            if v_cmd.shape != (2,):
                raise ValueError(f'velocity_cmd_ne must have shape (2,), got {v_cmd.shape}')
            vcn, vce = v_cmd.tolist()
        if not (math.isfinite(vcn + vce) and math.isfinite(heading_cmd)):
            raise ValueError(
                f'non-finite command: velocity {[vcn, vce]}, heading {heading_cmd!r}')
        if dt != self._dt:
            self._n, self._dt = self.substeps(dt), dt   # the same dt every exchange: once
        n = self._n
        prm = self.params
        p, v, a = self.position_ned, self.velocity_ned, self.accel_ned
        pn, pe, _ = p.tolist()
        vn, ve, _ = v.tolist()
        p[0], p[1], v[0], v[1], a[0], a[1], self.heading, self.yaw_rate = _STEP(
            pn, pe, vn, ve, self.heading, vcn, vce, float(heading_cmd), n, dt / n,
            float(prm.velocity_time_constant), float(prm.max_accel),
            float(prm.heading_time_constant), float(prm.max_yaw_rate))

    def speed_along_heading(self):
        """Return the speed along the heading, ``v . [cos psi, sin psi]`` [m/s]."""
        return float(self.velocity_ned[0] * math.cos(self.heading)
                     + self.velocity_ned[1] * math.sin(self.heading))
