"""
Acceleration-command guidance baseline (paper Ref. [10], Fig. 12), reconstructed; ROS-free.

Ref. [10] was not available; this is the reconstruction of docs/paper-notes.md §3.2. Polar relative
kinematics (exact, 2-D), with ``e_R = [cos l, sin l]``, ``e_l = [-sin l, cos l]``::

    R_ddot = R l_dot^2 + (a_L - a_F) . e_R

* Hedged second-order reference model on R_com:
  ``a_crm = w_c^2 (R_com - R_c) - 2 z_c w_c R_c_dot``, ``R_c_ddot = a_crm + a_h``.
* Range channel (relative degree 2): ``a_R = R l_dot^2 - a_crm + K_p e + K_d e_dot + a_ad`` with
  ``e = R - R_c``, so that
  ``e_ddot = -K_p e - K_d e_dot + (a_L . e_R - a_ad) + (a_R - a_F . e_R)``;
  the last term is removed by the hedge ``a_h = a_R - a_F,meas . e_R`` (PCH: desired minus
  achieved, the pseudo-control being ``-a_F . e_R``).
* ``R_dot``, ``l_dot`` and the achieved acceleration ``a_F`` come from first-order filtered
  derivatives ``s / (tau_f s + 1)`` of R, the unwrapped lambda_A and the own velocity (the
  "error observer" of Ref. [10] replaced by the filtered-derivative option of
  docs/paper-notes.md §3.2).
* NN (same SHL structure and gains as the velocity law) estimates ``a_L . e_R``; inputs
  ``[1, a_R(t-), a_R(t-d-), R(t), R(t-d), R(t-2d)]`` (n1 - 1 delayed pseudo-controls, like the
  notes' check), normalised by ``accel_norm`` and ``norm_range``. Training signal
  ``r = -E^T P B`` with ``E = [e, e_dot]``, ``B = [0, 1]^T``, ``A^T P + P A = -q I``,
  ``A = [[0, 1], [-K_p, -K_d]]``; the minus is the Eq. 12 sign correction (e = R - R_c).
* Lateral channel (pure pursuit on the track): ``a_l = (v . e_R) l_dot - k_psi (v . e_l)``,
  which makes ``v . e_l`` decay at the rate ``k_psi``
  (``d/dt (v . e_l) = a . e_l - l_dot v . e_R``);
  for a velocity along the heading and small angles it is the notes'
  ``V_F (l_dot + k_psi (l - psi_F))``, but it stays correct for any speed sign. ``v`` is the
  commanded velocity ``v_com`` (``accel_lateral_on_command``, default) or the measured ``v_F``.
* The NN's adaptation rate (this tick's update, same mu) is added to ``a_R`` with the lead
  ``nn_rate_lead``, as in the velocity law (docs/flight-quality.md §3, §5).
* ``a_com = a_R e_R + a_l e_l`` limited to ``|a_com| <= accel_limit``, integrated twice:
  ``v_com += a_com dt`` (``|v_com| <= v_max``), ``P_com += v_com dt`` (leashed like the velocity
  law). The output carries ``a_com`` as feed-forward and ``psi_com = lambda_A``.

Mode ``'acceleration'`` with ``gamma_w = gamma_v = 0`` is the PD-only variant.

Signals (SI): R, R_c, R_c_dot, R_com, e, e_dot, R_dot, lambda_dot, a_crm, a_R, a_lat, a_ad,
a_ad_rate, a_h, a_F_R, V_com (along-LOS speed of v_com), V_com_sat (|v_com|), V_F, cos_term,
lambda, W_norm, V_norm, V_ad (= a_ad), V_h (= a_h), remark1 (always 0), hold (0/1).
"""

import math

import numpy as np

from aff_common.nn import lyapunov_p, ShlNetwork

from .interface import GuidanceLaw, GuidanceOutput


class AccelerationGuidance(GuidanceLaw):
    """
    Hedged acceleration-command guidance with an adaptive NN (docs/paper-notes.md §3.2).

    A dropped LOS sample (``hold``, :class:`aff_guidance.interface.GuidanceLaw`) keeps v_com,
    integrates P_com and freezes everything else.

    Parameters
    ----------
    params : aff_guidance.params.GuidanceParams
        Mode ``'acceleration'``; the ``accel_*`` fields, the NN fields and the limits are used.

    """

    def __init__(self, params):
        if params.mode != 'acceleration':
            raise ValueError(f'AccelerationGuidance: mode {params.mode!r} is not acceleration')
        super().__init__(params)
        self.k_p = params.accel_omega_n ** 2
        self.k_d = 2.0 * params.accel_zeta * params.accel_omega_n
        a = np.array([[0.0, 1.0], [-self.k_p, -self.k_d]])
        self.p_lyap = lyapunov_p(a, params.accel_lyap_q * np.eye(2))
        self.nn = ShlNetwork(self.n_nn_inputs, params.activation, 1, params.gamma_w,
                             params.gamma_v, params.nn_w_max * params.accel_norm,
                             params.nn_v_max)

    def _initialise(self, meas):
        self.r_c = float(meas.range)
        self.r_c_dot = 0.0
        self.lam = float(meas.los_angle)
        self._r_f = self.r_c
        self._lam_f = self.lam
        self._vel_f = np.array(meas.velocity_ne, dtype=float)
        self.v_com = self._vel_f.copy()
        self.p_com = np.array(meas.position_ne, dtype=float)
        self._init_histories(0.0, meas.range)

    def _derivative(self, value, state, dt):
        """Return (rate, new state) of the filtered derivative s/(tau s + 1), explicit Euler."""
        rate = (value - state) / self.params.accel_deriv_tau
        return rate, state + rate * dt

    def _held_velocity(self, meas):
        return self.v_com.copy()

    def _tick(self, dt, meas):
        prm = self.params
        big_r = float(meas.range)
        psi = float(meas.heading)
        v_f = meas.speed
        vel = np.asarray(meas.velocity_ne, dtype=float)
        e_r = np.array([math.cos(self.lam), math.sin(self.lam)])
        e_l = np.array([-e_r[1], e_r[0]])
        r_dot, self._r_f = self._derivative(big_r, self._r_f, dt)
        lam_dot, self._lam_f = self._derivative(self.lam, self._lam_f, dt)
        a_meas, self._vel_f = self._derivative(vel, self._vel_f, dt)

        e = big_r - self.r_c
        e_dot = r_dot - self.r_c_dot
        a_crm = (prm.accel_omega_c ** 2 * (prm.range_cmd - self.r_c)
                 - 2.0 * prm.accel_zeta_c * prm.accel_omega_c * self.r_c_dot)
        mu = self._mu(prm.accel_norm)
        y, trace = self.nn.forward(mu)
        a_ad = float(y[0])
        pb = self.p_lyap[:, 1]
        e_vec = np.array([e, e_dot])
        sign = 1.0 if prm.literal_eq12_sign else -1.0
        self.nn.update(mu, sign * float(e_vec @ pb), dt, prm.k_w, prm.k_v, trace)
        # The adaptation rate as a lead, as in the velocity law (docs/flight-quality.md §3).
        a_ad_rate = ((float(self.nn.output(mu)[0]) - a_ad) / dt if prm.nn_rate_lead else 0.0)
        a_r = (big_r * lam_dot ** 2 - a_crm + self.k_p * e + self.k_d * e_dot + a_ad
               + prm.nn_rate_lead * a_ad_rate)
        # Pure pursuit on the track: turn the velocity with the LOS and null its lateral part.
        # On the commanded velocity (default): the channel shapes the command's own track and
        # the autopilot closes the loop on the vehicle once; on the measured velocity it closes
        # a second, unhedged loop around the autopilot's lag (docs/flight-quality.md §5).
        v_lat = self.v_com if prm.accel_lateral_on_command else vel
        a_lat = float(v_lat @ e_r) * lam_dot - prm.accel_k_psi * float(v_lat @ e_l)
        a_cmd = a_r * e_r + a_lat * e_l
        n = math.hypot(a_cmd[0], a_cmd[1])
        if n > prm.accel_limit:
            a_cmd = a_cmd * (prm.accel_limit / n)

        a_f_r = float(a_meas @ e_r)
        a_h = a_r - a_f_r
        r_c_ddot = a_crm + a_h
        self.r_c += self.r_c_dot * dt
        self.r_c_dot += r_c_ddot * dt
        self._u_hist.push(float(a_cmd @ e_r))

        self.v_com = self.v_com + a_cmd * dt
        speed = math.hypot(self.v_com[0], self.v_com[1])
        if speed > prm.v_max:
            self.v_com = self.v_com * (prm.v_max / speed)
        p_out = self._advance_position(meas.position_ne, self.v_com, dt)
        signals = {
            'R': big_r, 'R_c': self.r_c, 'R_c_dot': self.r_c_dot, 'R_com': prm.range_cmd,
            'e': e, 'e_dot': e_dot, 'R_dot': r_dot, 'lambda_dot': lam_dot, 'a_crm': a_crm,
            'a_R': a_r, 'a_lat': a_lat, 'a_ad': a_ad, 'a_ad_rate': a_ad_rate, 'a_h': a_h,
            'a_F_R': a_f_r,
            'V_com': float(self.v_com @ e_r), 'V_com_sat': math.hypot(*self.v_com), 'V_F': v_f,
            'cos_term': math.cos(psi - self.lam), 'lambda': self.lam,
            'W_norm': self.nn.w_norm, 'V_norm': self.nn.v_norm, 'V_ad': a_ad, 'V_h': a_h,
            'remark1': 0.0, 'hold': 0.0,
        }
        return GuidanceOutput(p_out, self.v_com.copy(), a_cmd, self.lam, signals)
