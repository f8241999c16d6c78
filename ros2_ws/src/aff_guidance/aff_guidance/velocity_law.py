"""
The paper's adaptive velocity-command guidance law (Moon et al. 2007, Sec. III), ROS-free.

One :meth:`VelocityGuidance.step` per guidance tick (docs/paper-notes.md §2.8):

* heading command ``psi_com = lambda_A`` (pure pursuit, Eq. 2), unwrapped; with a
  ``bearing_offset`` beta, ``lambda_A - beta`` (deviated pursuit, docs/formations.md), with
  the low-passed LOS rate as the heading-rate feed-forward (``heading_rate_feedforward``);
* command filter ``1/(tau s + 1)`` on R_com with unhedged derivative ``h = (R_com - R_c)/tau``;
* error ``e = R - R_c`` (Eq. 6), ``c = cos(psi_F - lambda_A)``;
* desired pseudo-control ``nu = -h + alpha e + V_ad + T_lead dV_ad/dt`` and speed command
  ``V_com = nu / c`` (Eq. 8, with the **unhedged** h: docs/paper-notes.md §0.2). ``dV_ad/dt`` is
  the rate at which this tick's weight update moves the NN output (same mu), ``T_lead`` is
  ``nn_rate_lead``: the lead damps the adaptation loop e <-> V_ad, which the paper's gains
  leave at a damping ratio of 0.05 (docs/flight-quality.md); 0 is the paper's Eq. 8;
* SHL NN ``V_ad = W^T sigma_bar(V^T mu)`` (Eqs. 10-11) with
  ``mu = [1, u(t-), u(t-d-), ..., R(t), R(t-d), ...]`` normalised; u is the previous samples of the
  sent pseudo-control ``V_com_sat c`` (no algebraic loop);
* update Eq. 12 with the **corrected sign**: training signal ``2 e~ P`` with ``e~ = R_c - R``
  (docs/paper-notes.md §0.1) and ``P = Q/(2 alpha)`` (Eq. 13); sigma-modification ``k_W, k_V``;
* Remark 1: if ``c < c_min`` (this includes ``c < -c_min``, facing away) the speed command is held
  at the previous sent value while the heading command turns the vehicle;
* rate limit (``accel_limit``) and saturation ``[v_min, v_max]``;
* PCH hedge (Eq. 14) ``V_h = (V_F - V_com) c``, written as ``V_h = V_F c - nu``: identical
  whenever Eq. 8 defines ``V_com``, and it stays defined through Remark 1, where ``V_com`` is the
  held value. Hedged filter state (Eq. 15) ``R_c += (h - V_h) dt``. With this,
  ``e_dot = -alpha e - V_ad + V_L cos(psi_L - lambda_A)`` (Eq. 9) exactly, whatever the speed
  lag, saturation or hold (docs/paper-notes.md §2.6);
* output (Eq. 23): velocity command ``V_com_sat`` along the current heading
  (docs/paper-notes.md §4.8 reading (a); ``velocity_direction='los'`` uses lambda_A), position
  command ``P_com += v_cmd dt`` (the output at tick k is P_com integrated up to t_k, then
  advanced), kept within ``position_leash`` of the own position.

* speed pre-filter (``speed_prefilter_wn`` > 0; off in GuidanceParams, on with the helicopter:
  ``aff_autopilot.jk_autopilot.GUIDANCE_LOOP``): the speed sent is V_com_sat through F(s),
  the inverse of a second-order model of the autopilot's and vehicle's speed response
  (``speed_model_wn``, ``speed_model_zeta``) times a well damped target response
  (``speed_prefilter_wn``, ``speed_prefilter_zeta``), so that the vehicle follows the
  pseudo-control without the autopilot's resonant overshoot
  (docs/flight-quality.md §4.2); the hedge still uses the measured V_F;
* low-frequency lead (``speed_lead`` T_c > 0): ``T_c D V_com_sat`` added to the sent speed,
  D the smooth differentiator ``s w_a^2 / (s^2 + 2 z_a w_a s + w_a^2)`` (``speed_lead_wn``,
  ``speed_lead_zeta``): it takes back the pre-filter's ramp lag at low frequency only; and
  the acceleration feed-forward ``D V_com_sat`` along the command with its own ``w_f``
  (``speed_feedforward_wn`` > 0, z 1; held over a dropped sample), which takes the
  autopilot reference model's lag a / w_o^2 out of a long acceleration
  (docs/flight-quality.md §6.5);
* optional command filter (``command_filter_wn`` > 0; off by default): the velocity vector
  sent is a critically damped second-order filter of ``V_com_sat`` along its direction, and
  the acceleration feed-forward is the filter's own derivative, so P_com, V_com and a_com are
  consistent; the hedge still uses the measured V_F, so the filter's lag is hedged like the
  autopilot's (docs/flight-quality.md §4.1: it buys attitude smoothness with range error).

Mode ``'proportional'`` is the same law with the NN off (V_ad = 0; paper Fig. 9).
``literal_eq12_sign`` and ``literal_hedged_derivative`` reproduce the two traps of the printed
paper (docs/paper-notes.md §0.1, §0.2) for the tests only.

Dropped LOS sample: ``hold`` (:class:`aff_guidance.interface.GuidanceLaw`; also called by
``step`` when ``range`` or ``los_angle`` is NaN) keeps the last speed command along the current
heading (or the last LOS angle) and the heading command, integrates P_com, and freezes R_c, the
NN and the delay lines.

Signals (SI): R, R_c, R_com, e, h, V_ad, V_ad_rate, V_h, V_com (unsaturated; the held value in
Remark 1), V_com_sat, V_F, nu, cos_term, lambda, W_norm, V_norm, remark1 (0/1), hold (0/1).
"""

import math

import numpy as np

from aff_common.nn import lyapunov_p, ShlNetwork

from .interface import GuidanceLaw, GuidanceOutput


def _speed_rate(state, v, wn, zeta, dt):
    """
    Advance the speed-rate filter one step; return its new state (filtered speed, rate).

    ``D(s) = s wn^2 / (s^2 + 2 zeta wn s + wn^2)`` on the speed ``v`` [m/s]: the rate [m/s^2]
    of a constant acceleration passes (after about 2 zeta / wn [s]), a component at
    w >> wn with the gain wn^2 / w. ``state`` (filtered speed [m/s], rate [m/s^2]), ``wn``
    [rad/s], ``zeta`` [-], ``dt`` [s]; semi-implicit Euler.
    """
    y1, y2 = state
    y2 = y2 + dt * (wn * wn * (v - y1) - 2.0 * zeta * wn * y2)
    return y1 + dt * y2, y2


class VelocityGuidance(GuidanceLaw):
    """
    Adaptive (or proportional) velocity-command guidance law.

    Parameters
    ----------
    params : aff_guidance.params.GuidanceParams
        Mode ``'adaptive'`` or ``'proportional'``.

    """

    def __init__(self, params):
        if params.mode not in ('adaptive', 'proportional'):
            raise ValueError(f'VelocityGuidance: mode {params.mode!r} is not a velocity law')
        super().__init__(params)
        self.p_lyap = float(lyapunov_p(-params.alpha, params.lyap_q)[0, 0])
        self.nn = None
        if params.mode == 'adaptive':
            self.nn = ShlNetwork(self.n_nn_inputs, params.activation, 1, params.gamma_w,
                                 params.gamma_v, params.nn_w_max * params.norm_speed,
                                 params.nn_v_max)

    def _initialise(self, meas):
        c = math.cos(meas.heading - meas.los_angle)
        self.r_c = float(meas.range)
        self.lam = float(meas.los_angle)
        self.p_com = np.array(meas.position_ne, dtype=float)
        self.v_sat = meas.speed
        self.v_h = 0.0
        self.v_f = self.v_sat * self._direction(float(meas.heading))
        self.v_sent = self.v_sat
        # The speed pre-filter's states in steady state at v_sat (its DC gain is 1).
        wd = self.params.speed_prefilter_wn
        self._pre = [self.v_sat / (wd * wd) if wd > 0.0 else 0.0, 0.0]
        # The speed-rate filters' states (filtered speed, its rate), at rest at v_sat.
        self._rate = (self.v_sat, 0.0)
        self._ff = (self.v_sat, 0.0)
        self.a_f = np.zeros(2)
        self._init_histories(self.v_sat * c, meas.range)

    def _direction(self, heading):
        ang = heading if self.params.velocity_direction == 'heading' else self.lam
        return np.array([math.cos(ang), math.sin(ang)])

    def _prefilter(self, dt):
        """
        Return the speed to send [m/s]: V_com_sat through the speed pre-filter (if on).

        F(s) = (w_d^2 / w_p^2) (s^2 + 2 z_p w_p s + w_p^2) / (s^2 + 2 z_d w_d s + w_d^2): the
        inverse of the modelled speed response of autopilot and vehicle (w_p, z_p) times the
        target response (w_d, z_d); without a model (w_p = 0) the target response alone. DC
        gain 1; semi-implicit Euler at the guidance step (docs/flight-quality.md §4.2).
        """
        prm = self.params
        wd = prm.speed_prefilter_wn
        if wd <= 0.0:
            self.v_sent = self.v_sat
            return self.v_sent
        wp = prm.speed_model_wn
        a1, a0 = 2.0 * prm.speed_prefilter_zeta * wd, wd * wd
        x1, x2 = self._pre
        if wp > 0.0:
            b1, b0 = 2.0 * prm.speed_model_zeta * wp, wp * wp
            k = a0 / b0
            self.v_sent = k * ((b0 - a0) * x1 + (b1 - a1) * x2 + self.v_sat)
        else:
            self.v_sent = a0 * x1
        x2 = x2 + dt * (-a0 * x1 - a1 * x2 + self.v_sat)
        self._pre = [x1 + dt * x2, x2]
        return self.v_sent

    def _sent_speed(self, dt):
        """
        Return the speed to send [m/s]: the pre-filtered V_com_sat plus the low-frequency lead.

        The lead ``T_c D V_com_sat`` (``speed_lead`` > 0) gives back the pre-filter's ramp lag
        (docs/flight-quality.md §6.5).
        """
        prm = self.params
        v_send = self._prefilter(dt)
        if prm.speed_lead > 0.0:
            self._rate = _speed_rate(self._rate, self.v_sat, prm.speed_lead_wn,
                                     prm.speed_lead_zeta, dt)
            v_send = self.v_sent = v_send + prm.speed_lead * self._rate[1]
        return v_send

    def _held_acceleration(self, meas):
        if self.params.speed_feedforward_wn > 0.0:
            return self._ff[1] * self._direction(float(meas.heading))
        return np.zeros(2)

    def _held_velocity(self, meas):
        if self.params.command_filter_wn > 0.0:
            return self.v_f
        return self.v_sent * self._direction(float(meas.heading))

    def _tick(self, dt, meas):
        prm = self.params
        big_r = float(meas.range)
        psi = float(meas.heading)
        v_f = meas.speed
        c = math.cos(psi - self.lam)

        h = (prm.range_cmd - self.r_c) / prm.tau
        e = big_r - self.r_c
        mu = self._mu(prm.norm_speed)
        y, trace = self.nn.forward(mu) if self.nn is not None else ((0.0,), None)
        v_ad = float(y[0])
        remark1 = c < prm.c_min
        # The rate at which this tick's weight update moves the NN output (docs/
        # flight-quality.md): its lead term damps the adaptation loop e <-> V_ad.
        v_ad_rate = 0.0
        # Dead-zone (docs/flight-quality.md): no adaptation on the noise band of e.
        e_train = e
        if prm.nn_dead_zone > 0.0:
            e_train = math.copysign(max(abs(e) - prm.nn_dead_zone, 0.0), e)
        if (self.nn is not None and not (remark1 and prm.freeze_nn_in_remark1)
                and (e_train != 0.0 or prm.nn_dead_zone == 0.0)):
            e_tilde = e_train if prm.literal_eq12_sign else -e_train
            self.nn.update(mu, 2.0 * e_tilde * self.p_lyap, dt, prm.k_w, prm.k_v, trace)
            if prm.nn_rate_lead:
                v_ad_rate = (float(self.nn.output(mu)[0]) - v_ad) / dt
        feed_forward = h - self.v_h if prm.literal_hedged_derivative else h
        nu = -feed_forward + prm.alpha * e + v_ad + prm.nn_rate_lead * v_ad_rate
        v_com = self.v_sat if remark1 else nu / c

        v_prev = self.v_sat
        step_max = prm.accel_limit * dt
        v_sat = v_prev + min(max(v_com - v_prev, -step_max), step_max)
        self.v_sat = min(max(v_sat, prm.v_min), prm.v_max)

        direction = self._direction(psi)
        v_cmd = self._sent_speed(dt) * direction
        if prm.accel_feedforward:
            accel = (self.v_sat - v_prev) / dt * direction
        elif prm.speed_feedforward_wn > 0.0:
            self._ff = _speed_rate(self._ff, self.v_sat, prm.speed_feedforward_wn, 1.0, dt)
            accel = self._ff[1] * direction
        else:
            accel = np.zeros(2)
        if prm.command_filter_wn > 0.0:
            # The command filter (docs/flight-quality.md §4.1): the sent velocity is the
            # critically damped second-order filter of V_com_sat's vector, its acceleration
            # feed-forward the filter's own derivative (a consistent P_com, V_com, a_com).
            wn = prm.command_filter_wn
            a_dot = (wn * wn * (v_cmd - self.v_f)
                     - 2.0 * prm.command_filter_zeta * wn * self.a_f)
            lead = prm.command_filter_lead
            v_cmd, accel = self.v_f + lead * self.a_f, self.a_f + lead * a_dot
            self.v_f = self.v_f + self.a_f * dt
            self.a_f = self.a_f + a_dot * dt
        v_h = v_f * c - nu
        self.v_h = v_h
        self.r_c += (h - v_h) * dt
        self._u_hist.push(self.v_sat * c)
        p_out = self._advance_position(meas.position_ne, v_cmd, dt)
        signals = {
            'R': big_r, 'R_c': self.r_c, 'R_com': prm.range_cmd, 'e': e, 'h': h,
            'V_ad': v_ad, 'V_ad_rate': v_ad_rate, 'V_h': v_h, 'V_com': v_com,
            'V_com_sat': self.v_sat, 'V_F': v_f,
            'nu': nu, 'cos_term': c, 'lambda': self.lam,
            'W_norm': self.nn.w_norm if self.nn is not None else 0.0,
            'V_norm': self.nn.v_norm if self.nn is not None else 0.0,
            'remark1': float(remark1), 'hold': 0.0,
        }
        return GuidanceOutput(p_out, v_cmd, accel, self.heading_command(), signals,
                              heading_rate=self.heading_rate_command())
