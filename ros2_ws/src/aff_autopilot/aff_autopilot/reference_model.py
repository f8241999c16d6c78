"""
Hedged reference models of the Johnson-Kannan autopilot (docs/paper-notes.md §4.4, §4.6). ROS-free.

* :class:`TranslationalReferenceModel`: per NED axis a second-order model with an acceleration
  limit (horizontal norm and vertical separately),

      a_crm = clip(K_p (p_c - p_rm) + K_d (v_c - v_rm) + a_c),
      p_rm' = v_rm,   v_rm' = a_crm - a_h.

* :class:`AttitudeReferenceModel`: a quaternion model with a body-rate limit,

      w_dem = clip((K_q / K_w) q~(q_cmd, q_rm) + w_c, +-rate_max),
      alpha_crm = K_w (w_dem - w_rm)   (= K_q q~ + K_w (w_c - w_rm) inside the limit),
      q_rm' = 1/2 q_rm (x) [0, w_rm],   w_rm' = alpha_crm - alpha_h.

``a_crm`` / ``alpha_crm`` (unhedged) is the feed-forward of the pseudo-control; the hedge only
moves the model state (docs/paper-notes.md §2.6 and §4.3).
"""

import math

import numpy as np

from aff_common.frames import quat_multiply, quat_normalize


def quat_error(q1, q2):
    """
    Return the small-angle error vector q~(q1, q2) = 2 sign(eta) vec(q2^-1 (x) q1) [rad].

    It is the rotation from attitude ``q2`` to attitude ``q1`` (both ``[w, x, y, z]``
    body -> NED), expressed in the body frame of ``q2``; the sign picks the short way round.
    """
    # Python floats: the same arithmetic as on numpy scalars, faster.
    w1, x1, y1, z1 = q1.tolist() if isinstance(q1, np.ndarray) else q1
    w2, x2, y2, z2 = q2.tolist() if isinstance(q2, np.ndarray) else q2
    # conj(q2) (x) q1, written out.
    w = w2 * w1 + x2 * x1 + y2 * y1 + z2 * z1
    x = w2 * x1 - x2 * w1 - y2 * z1 + z2 * y1
    y = w2 * y1 + x2 * z1 - y2 * w1 - z2 * x1
    z = w2 * z1 - x2 * y1 + y2 * x1 - z2 * w1
    s = 2.0 if w >= 0.0 else -2.0
    return np.array([s * x, s * y, s * z])


def quat_integrate(q, rates, dt):
    """Return ``q (x) exp(rates dt / 2)``: ``q`` advanced by body rates [rad/s] over ``dt`` [s]."""
    rates = np.asarray(rates, dtype=float)
    angle = math.sqrt(float(rates @ rates)) * dt
    if angle < 1e-12:
        return np.asarray(q, dtype=float).copy()
    axis = rates * (dt / angle)
    dq = np.concatenate(([math.cos(0.5 * angle)], math.sin(0.5 * angle) * axis))
    return quat_normalize(quat_multiply(q, dq))


def _clip_norm(v, limit):
    """Return ``v`` scaled down so that its norm is at most ``limit``."""
    n = math.sqrt(float(v @ v))
    return v * (limit / n) if n > limit else v


class TranslationalReferenceModel:
    """
    Outer-loop reference model (NED, per axis second order, acceleration limited).

    Parameters
    ----------
    kp, kd : array_like, shape (3,)
        Stiffness [1/s^2] and damping [1/s] per NED axis.
    accel_max_horizontal : float
        Limit of the horizontal norm of a_crm [m/s^2].
    accel_max_vertical : float
        Limit of |a_crm, down| [m/s^2].

    Attributes
    ----------
    position, velocity : ndarray, shape (3,)
        p_rm [m; NED], v_rm [m/s; NED].

    """

    def __init__(self, kp, kd, accel_max_horizontal, accel_max_vertical):
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.accel_max_horizontal = float(accel_max_horizontal)
        self.accel_max_vertical = float(accel_max_vertical)
        self.position = np.zeros(3)
        self.velocity = np.zeros(3)

    def reset(self, position, velocity):
        """Start the model at ``position`` [m; NED] and ``velocity`` [m/s; NED]."""
        self.position = np.array(position, dtype=float)
        self.velocity = np.array(velocity, dtype=float)

    def accel(self, position_cmd, velocity_cmd, accel_cmd):
        """Return the limited, unhedged a_crm [m/s^2; NED] for the commands (NED SI)."""
        a = (self.kp * (np.asarray(position_cmd) - self.position)
             + self.kd * (np.asarray(velocity_cmd) - self.velocity) + np.asarray(accel_cmd))
        a[:2] = _clip_norm(a[:2], self.accel_max_horizontal)
        a[2] = min(max(a[2], -self.accel_max_vertical), self.accel_max_vertical)
        return a

    def advance(self, a_crm, a_hedge, dt):
        """Integrate the model over ``dt`` [s] with v_rm' = a_crm - a_h (semi-implicit Euler)."""
        self.velocity = self.velocity + dt * (np.asarray(a_crm) - np.asarray(a_hedge))
        self.position = self.position + dt * self.velocity


class AttitudeReferenceModel:
    """
    Inner-loop quaternion reference model with a body-rate limit.

    Parameters
    ----------
    kq, kw : array_like, shape (3,)
        Stiffness [1/s^2] and damping [1/s] per body axis (roll, pitch, yaw).
    rate_max : array_like, shape (3,)
        Limit of the demanded body rate per axis [rad/s].

    Attributes
    ----------
    quaternion : ndarray, shape (4,)
        q_rm ``[w, x, y, z]`` body -> NED.
    rates : ndarray, shape (3,)
        w_rm [rad/s; body FRD of q_rm].

    """

    def __init__(self, kq, kw, rate_max):
        self.kq = np.asarray(kq, dtype=float)
        self.kw = np.asarray(kw, dtype=float)
        self.rate_max = np.asarray(rate_max, dtype=float)
        self._ratio, self._rate_min = self.kq / self.kw, -self.rate_max   # constants of accel
        self.quaternion = np.array([1.0, 0.0, 0.0, 0.0])
        self.rates = np.zeros(3)

    def reset(self, quaternion, rates):
        """Start the model at attitude ``quaternion`` and body ``rates`` [rad/s]."""
        self.quaternion = quat_normalize(quaternion)
        self.rates = np.array(rates, dtype=float)

    def accel(self, quaternion_cmd, rates_cmd):
        """Return the unhedged alpha_crm [rad/s^2; body FRD] towards ``quaternion_cmd``."""
        demand = self._ratio * quat_error(quaternion_cmd, self.quaternion) + rates_cmd
        demand = np.clip(demand, self._rate_min, self.rate_max)
        return self.kw * (demand - self.rates)

    def advance(self, alpha_crm, alpha_hedge, dt):
        """Integrate over ``dt`` [s] with w_rm' = alpha_crm - alpha_h (semi-implicit Euler)."""
        self.rates = self.rates + dt * (np.asarray(alpha_crm) - np.asarray(alpha_hedge))
        self.quaternion = quat_integrate(self.quaternion, self.rates, dt)
