"""
The three-dimensional extension of the paper's guidance law (docs/guidance-3d.md), ROS-free.

The paper closes with "we can extend this approach to three-dimensional formation flight by
modifying the joint performance variables". Here the joint performance variables are two:

* the horizontal range R (paper Eq. 1), flown by the paper's planar law, **unchanged** (the
  law object of ``mode`` is used as it is: its commands are bit-identical to the 2-D law's);
* the leader's height above the follower, ``Z = R tan(epsilon)`` from the LOS elevation
  epsilon (:func:`aff_common.los.height_from_elevation`), kept at ``Z_com = -H_com``
  (``height_offset_cmd`` H_com: the follower above the leader) by the paper's scalar law
  written for the vertical channel (:class:`VerticalChannel`).

The slant range ``S = sqrt(R^2 + Z^2)`` then follows its command
``S_com = sqrt(R_com^2 + H_com^2)``: ``|S - S_com| <= |R - R_com| + |Z - Z_com|``.

Vertical kinematics: ``Z_dot = -w_F + w_L`` (w the climb rates [m/s, up]), the paper's Eq. 5
with ``cos(psi_F - lambda_A)`` replaced by 1: the follower's climb rate is the control, the
leader's climb rate the unknown the NN learns. One guidance step of the vertical channel
(the same arrangement as docs/paper-notes.md §2.8, including both trap corrections):

```
h     = (Z_com - Z_c) / tau                   unhedged filter derivative (§0.2)
e     = Z - Z_c
mu    = [1, u(t-), u(t- - d), Z(t), Z(t-d), Z(t-2d)] / (norm_speed, norm_range)
V_ad  = W^T sigma_bar(V^T mu)                 (0 in the proportional mode)
NN update with e~ = -e, P = Q / (2 alpha)     (Eq. 12, corrected sign, §0.1)
nu    = -h + alpha e + V_ad + T dV_ad/dt      (Eq. 8 with c = 1: no Remark 1 needed)
w_com_sat = clip(rate_limit(nu, accel_limit), -climb_rate_max, climb_rate_max)
V_h   = w_F - nu                              (Eq. 14 form)
Z_c  += (h - V_h) dt                          (Eq. 15)
push u = w_com_sat
output: climb-rate command w_com_sat (Down velocity -w_com_sat), its Down position
        command integrated and kept within position_leash of the own height
```

so that ``e_dot = -alpha e - V_ad + w_L`` exactly (the vertical Eq. 9). A dropped LOS sample
(or a NaN elevation) holds the last climb-rate command and freezes Z_c, the NN and the delay
lines, as the planar laws do.

Signals added (SI): Z, Z_c, Z_com, e_z, h_z, V_ad_z, V_ad_rate_z, V_h_z, w_com (= nu),
w_com_sat, w_F, W_norm_z, V_norm_z, S (measured slant range), S_com, H_com, hold_z (0/1).
Frames and units: NED [m], [m/s], [m/s^2]; heights and climb rates up positive.
"""

import math

from aff_common.los import height_from_elevation
from aff_common.nn import lyapunov_p, ShlNetwork, with_bias

from .interface import DelayLine, GuidanceOutput


class VerticalChannel:
    """
    The paper's scalar adaptive law on ``Z``, the leader's height above the follower.

    Parameters
    ----------
    params : aff_guidance.params.GuidanceParams
        ``alpha``, ``tau``, ``lyap_q``, the NN fields, ``n1``, ``delay``, ``norm_range``,
        ``norm_speed``, ``nn_rate_lead``, ``accel_limit``, ``climb_rate_max``,
        ``height_offset_cmd``, ``position_leash`` and ``literal_eq12_sign`` are used; the NN
        is off in the ``'proportional'`` mode.

    """

    def __init__(self, params):
        self.params = params
        self.z_com = -params.height_offset_cmd
        self.p_lyap = float(lyapunov_p(-params.alpha, params.lyap_q)[0, 0])
        m = params.delay_steps
        self._u_taps = [j * m for j in range(params.n1 - 1)]
        self._z_taps = [j * m for j in range(params.n1)]
        self.nn = None
        if params.mode != 'proportional':
            self.nn = ShlNetwork(1 + len(self._u_taps) + len(self._z_taps), params.activation,
                                 1, params.gamma_w, params.gamma_v,
                                 params.nn_w_max * params.norm_speed, params.nn_v_max)
        self._initialised = False
        self.signals = {}

    def restart(self):
        """Start again at the next valid sample (filter, hedge, delay lines; NN kept)."""
        self._initialised = False

    def _initialise(self, z, down, climb):
        self.z_c = z
        self.p_com = float(down)
        self.w_sat = climb
        self.v_h = 0.0
        self._u_hist = DelayLine(self._u_taps[-1] + 1 if self._u_taps else 1, climb)
        self._z_hist = DelayLine(self._z_taps[-1] + 1, z)
        self._initialised = True

    def _advance_position(self, down, dt):
        """Return the Down position command at this tick (leashed) and advance it by dt."""
        leash = self.params.position_leash
        if leash > 0.0 and abs(self.p_com - down) > leash:
            self.p_com = down + math.copysign(leash, self.p_com - down)
        out = self.p_com
        self.p_com -= self.w_sat * dt        # Down decreases while climbing
        return out

    def step(self, dt, z, down, velocity_down):
        """
        Run one vertical step.

        Parameters
        ----------
        dt : float
            Guidance step [s].
        z : float
            Measured height of the leader above the follower Z [m, up]; NaN: a dropped
            sample (:meth:`hold`).
        down, velocity_down : float
            Own Down position [m] and velocity [m/s] (navigation; NED).

        Returns
        -------
        tuple of float
            ``(position, velocity, acceleration)`` command [m, m/s, m/s^2; Down].

        """
        climb = -float(velocity_down)
        if not math.isfinite(z):
            return self.hold(dt, down)
        if not self._initialised:
            self._initialise(float(z), down, climb)
        prm = self.params
        self._z_hist.push(float(z))
        h = (self.z_com - self.z_c) / prm.tau
        e = float(z) - self.z_c
        x = [self._u_hist.get(k) / prm.norm_speed for k in self._u_taps]
        x += [self._z_hist.get(k) / prm.norm_range for k in self._z_taps]
        mu = with_bias(x)
        y, trace = self.nn.forward(mu) if self.nn is not None else ((0.0,), None)
        v_ad = float(y[0])
        v_ad_rate = 0.0
        if self.nn is not None:
            e_tilde = e if prm.literal_eq12_sign else -e
            self.nn.update(mu, 2.0 * e_tilde * self.p_lyap, dt, prm.k_w, prm.k_v, trace)
            if prm.nn_rate_lead:
                v_ad_rate = (float(self.nn.output(mu)[0]) - v_ad) / dt
        nu = -h + prm.alpha * e + v_ad + prm.nn_rate_lead * v_ad_rate
        w_prev = self.w_sat
        step_max = prm.accel_limit * dt
        w_sat = w_prev + min(max(nu - w_prev, -step_max), step_max)
        self.w_sat = min(max(w_sat, -prm.climb_rate_max), prm.climb_rate_max)
        v_h = climb - nu
        self.v_h = v_h
        self.z_c += (h - v_h) * dt
        self._u_hist.push(self.w_sat)
        p_out = self._advance_position(float(down), dt)
        self.signals = {
            'Z': float(z), 'Z_c': self.z_c, 'Z_com': self.z_com, 'e_z': e, 'h_z': h,
            'V_ad_z': v_ad, 'V_ad_rate_z': v_ad_rate, 'V_h_z': v_h, 'w_com': nu,
            'w_com_sat': self.w_sat, 'w_F': climb,
            'W_norm_z': self.nn.w_norm if self.nn is not None else 0.0,
            'V_norm_z': self.nn.v_norm if self.nn is not None else 0.0,
            'H_com': -self.z_com, 'hold_z': 0.0,
        }
        return p_out, -self.w_sat, -(self.w_sat - w_prev) / dt

    def hold(self, dt, down):
        """
        Keep the last climb-rate command through a dropped sample; freeze everything else.

        Before the first valid sample: hold the own height (zero climb rate).
        """
        if not self._initialised:
            return float(down), 0.0, 0.0
        p_out = self._advance_position(float(down), dt)
        self.signals = {**self.signals, 'hold_z': 1.0}
        return p_out, -self.w_sat, 0.0


class SlantGuidance:
    """
    A planar guidance law plus the vertical channel: the three-dimensional formation law.

    Parameters
    ----------
    planar : object
        The paper's planar law of ``params.mode`` (``step``, ``hold``, ``restart``), used
        unchanged for the horizontal range and the heading.
    params : aff_guidance.params.GuidanceParams
        With ``vertical_mode = 'offset'``.

    """

    def __init__(self, planar, params):
        self.planar = planar
        self.params = params
        self.vertical = VerticalChannel(params)
        self.s_com = slant_command(params)

    @property
    def last(self):
        """The planar law's last output (its ``hold`` repeats it)."""
        return self.planar.last

    def restart(self):
        """Restart both channels at the next valid sample, NN weights kept."""
        self.planar.restart()
        self.vertical.restart()

    def _combine(self, out, vertical, z):
        s = math.hypot(out.signals['R'], z) if math.isfinite(z) else math.nan
        signals = {**out.signals, **self.vertical.signals, 'S': s, 'S_com': self.s_com}
        return GuidanceOutput(out.position_cmd_ne, out.velocity_cmd_ne, out.accel_cmd_ne,
                              out.heading_cmd, signals, tuple(float(v) for v in vertical),
                              out.heading_rate)

    def step(self, t, dt, meas):
        """
        Run one tick: the planar law on R and lambda_A, the vertical channel on Z.

        Parameters
        ----------
        t, dt : float
            Tick time and step [s].
        meas : aff_guidance.interface.GuidanceMeasurement
            With ``elevation``, ``down`` and ``velocity_down``.

        Returns
        -------
        GuidanceOutput
            With ``vertical`` set.

        """
        out = self.planar.step(t, dt, meas)
        z = math.nan
        if meas.los_valid and math.isfinite(meas.elevation):
            z = height_from_elevation(float(meas.range), float(meas.elevation))
        vertical = self.vertical.step(dt, z, meas.down, meas.velocity_down)
        return self._combine(out, vertical, z)

    def hold(self, t, dt, meas):
        """Handle a dropped LOS sample in both channels (see the planar law's ``hold``)."""
        out = self.planar.hold(t, dt, meas)
        return self._combine(out, self.vertical.hold(dt, meas.down), math.nan)


def slant_command(params):
    """Return the commanded slant range ``sqrt(R_com^2 + H_com^2)`` [m] of ``params``."""
    return math.hypot(params.range_cmd, params.height_offset_cmd)
