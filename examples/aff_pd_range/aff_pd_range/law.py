"""
PD range keeping along the line of sight: an example guidance plug-in, no NN (ROS-free).

Each guidance tick, with the range R and LOS angle lambda_A of the LOS sensor:

* range error ``e = R - R_com`` (``R_com`` the guidance node's ``range_cmd``);
* range rate ``R_dot`` from a first-order filtered difference of R, ``s / (T_d s + 1)``
  (``deriv_tau`` T_d);
* speed command along the LOS ``V_com = k_p e + k_d R_dot``, rate limited by the node's
  ``accel_limit`` and saturated to ``[v_min, v_max]`` (the node's, as the proportional law);
* velocity command ``V_com_sat [cos lambda_A, sin lambda_A]`` (along the LOS), heading
  command ``lambda_A`` (pure pursuit; ``lambda_A - bearing_offset`` with an offset), the
  position command integrated from the velocity command and leashed to the own position,
  no acceleration feed-forward (the paper's Eq. 23 form, as the proportional law sends).

There is no estimate of the leader's velocity along the LOS to feed forward (the built-in
proportional law has none either; only the adaptive law's NN output ``V_ad`` learns it), so
on a straight leg at the leader's speed V_L the law holds the offset where its speed command
equals V_L: with ``R_dot = 0``, ``k_p e_ss = V_L``, i.e.

    e_ss = R - R_com = V_L / k_p            (the derivative term only damps the approach)

30 ft/s and the default ``k_p = 0.5 1/s`` give 60 ft (18.29 m); the proportional law's is
``V_L / alpha`` (120 ft with alpha = 0.25, README's campaign table). A dropped LOS sample
keeps the last speed command along the last LOS angle and freezes the filter
(:class:`aff_guidance.interface.GuidanceLaw`'s hold).

Signals (SI): R, R_com, e, R_dot, V_com, V_com_sat, V_F (own velocity along the LOS),
lambda, hold (0/1). Frames and units: NED horizontal (North, East) [m], [m/s]; angles [rad,
from North, clockwise].
"""

import dataclasses
import math

import numpy as np

from aff_common.config import dataclass_from_config
from aff_guidance.interface import GuidanceLaw, GuidanceOutput

NAME = 'pd_range'


@dataclasses.dataclass(frozen=True)
class PdRangeParams:
    """
    The law's own parameters: the guidance node's ``pd_range.<field>`` (SI, unit-free in ft).

    Attributes
    ----------
    kp : float
        Proportional gain on the range error [1/s], > 0.
    kd : float
        Derivative gain on the range rate [-], >= 0.
    deriv_tau : float
        Time constant of the range-rate filter [s], > 0.

    """

    kp: float = dataclasses.field(
        default=0.5, metadata={'doc': 'PD range keeping: gain on the range error [1/s]'})
    kd: float = dataclasses.field(
        default=0.5, metadata={'doc': 'PD range keeping: gain on the range rate [-]'})
    deriv_tau: float = dataclasses.field(
        default=0.2, metadata={'doc': 'PD range keeping: range-rate filter time constant [s]'})

    @classmethod
    def from_config(cls, mapping):
        """Build from ``{field: value}``; ConfigError naming ``guidance.pd_range.<field>``."""
        return dataclass_from_config(cls, f'guidance.{NAME}', mapping, ranges={
            'kp': (0.0, None, True), 'kd': (0.0, None, False),
            'deriv_tau': (0.0, None, True)})


class PdRangeGuidance(GuidanceLaw):
    """
    The PD range-keeping law's core (see the module).

    Parameters
    ----------
    pd : PdRangeParams
        Its gains.
    guidance : aff_guidance.params.GuidanceParams
        The node's parameters: ``range_cmd``, ``v_min``, ``v_max``, ``accel_limit``,
        ``position_leash``, ``bearing_offset`` and the LOS tracker's are used.

    """

    def __init__(self, pd, guidance):
        super().__init__(guidance)
        self.pd = pd

    def _initialise(self, meas):
        self.lam = float(meas.los_angle)
        self.p_com = np.array(meas.position_ne, dtype=float)
        self.r_prev = float(meas.range)
        self.r_dot = 0.0
        self.v_sat = float(np.dot(meas.velocity_ne, self._los()))
        self._init_histories(0.0, meas.range)  # the base class's delay lines (no NN here)

    def _los(self):
        return np.array([math.cos(self.lam), math.sin(self.lam)])

    def _held_velocity(self, meas):
        return self.v_sat * self._los()

    def _tick(self, dt, meas):
        prm, pd = self.params, self.pd
        big_r = float(meas.range)
        raw = (big_r - self.r_prev) / dt
        self.r_prev = big_r
        self.r_dot += (raw - self.r_dot) * (dt / (pd.deriv_tau + dt))
        e = big_r - prm.range_cmd
        v_com = pd.kp * e + pd.kd * self.r_dot
        step_max = prm.accel_limit * dt
        v_sat = self.v_sat + min(max(v_com - self.v_sat, -step_max), step_max)
        self.v_sat = min(max(v_sat, prm.v_min), prm.v_max)
        direction = self._los()
        v_cmd = self.v_sat * direction
        p_out = self._advance_position(meas.position_ne, v_cmd, dt)
        signals = {
            'R': big_r, 'R_com': prm.range_cmd, 'e': e, 'R_dot': self.r_dot, 'V_com': v_com,
            'V_com_sat': self.v_sat, 'V_F': float(np.dot(meas.velocity_ne, direction)),
            'lambda': self.lam, 'hold': 0.0,
        }
        return GuidanceOutput(p_out, v_cmd, np.zeros(2), self.heading_command(), signals,
                              heading_rate=self.heading_rate_command())


class PdRangeLaw:
    """The plug-in object (:class:`aff_common.plugins.GuidanceLawPlugin`) of ``pd_range``."""

    name = NAME
    params_type = PdRangeParams
    schema_fields = tuple(f.name for f in dataclasses.fields(PdRangeParams))

    def params_from_config(self, mapping, units):
        """Return PdRangeParams; its gains and time constant are the same in ft and SI."""
        return PdRangeParams.from_config(mapping)

    def make_core(self, params, guidance):
        """Return the law's core for one follower."""
        return PdRangeGuidance(params, guidance)


PD_RANGE = PdRangeLaw()
"""The entry point ``pd_range`` of the group ``aff_sitl.guidance_laws`` (setup.py)."""
