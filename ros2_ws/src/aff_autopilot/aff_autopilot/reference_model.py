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

from aff_common.frames import quat_multiply_floats, quat_normalize_floats

# The hot path (``*_floats`` methods, used by the autopilot's step) works on lists of Python
# floats: the same IEEE operations, in the same order, as the numpy forms they replace, without
# numpy's per-call cost on 3-vectors. Norms stay numpy dot products (BLAS may fuse multiply-adds:
# a Python sum of squares could differ in the last bit).


def quat_error_floats(q1, q2):
    """Return :func:`quat_error` as a list of floats."""
    w1, x1, y1, z1 = q1.tolist() if isinstance(q1, np.ndarray) else q1
    w2, x2, y2, z2 = q2.tolist() if isinstance(q2, np.ndarray) else q2
    # conj(q2) (x) q1, written out.
    w = w2 * w1 + x2 * x1 + y2 * y1 + z2 * z1
    x = w2 * x1 - x2 * w1 - y2 * z1 + z2 * y1
    y = w2 * y1 + x2 * z1 - y2 * w1 - z2 * x1
    z = w2 * z1 - x2 * y1 + y2 * x1 - z2 * w1
    s = 2.0 if w >= 0.0 else -2.0
    return [s * x, s * y, s * z]


def quat_error(q1, q2):
    """
    Return the small-angle error vector q~(q1, q2) = 2 sign(eta) vec(q2^-1 (x) q1) [rad].

    It is the rotation from attitude ``q2`` to attitude ``q1`` (both ``[w, x, y, z]``
    body -> NED), expressed in the body frame of ``q2``; the sign picks the short way round.
    """
    return np.array(quat_error_floats(q1, q2))


def quat_integrate_floats(q, rates, dt):
    """Return :func:`quat_integrate` as a tuple of floats (``q``, ``rates`` sequences)."""
    r = np.asarray(rates, dtype=float)
    angle = math.sqrt(float(r @ r)) * dt
    if angle < 1e-12:
        return tuple(float(c) for c in q)
    s = dt / angle
    half = 0.5 * angle
    sh = math.sin(half)
    r0, r1, r2 = r.tolist()
    dq = (math.cos(half), sh * (r0 * s), sh * (r1 * s), sh * (r2 * s))
    return quat_normalize_floats(quat_multiply_floats(q, dq))


def quat_integrate(q, rates, dt):
    """Return ``q (x) exp(rates dt / 2)``: ``q`` advanced by body rates [rad/s] over ``dt`` [s]."""
    return np.array(quat_integrate_floats(q, rates, dt))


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
        p_rm [m; NED], v_rm [m/s; NED] (copies of the state).
    p, v : list of float
        The state itself, p_rm and v_rm, as the hot path keeps it.

    """

    def __init__(self, kp, kd, accel_max_horizontal, accel_max_vertical):
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self._kp, self._kd = self.kp.tolist(), self.kd.tolist()
        self.accel_max_horizontal = float(accel_max_horizontal)
        self.accel_max_vertical = float(accel_max_vertical)
        self.p = [0.0, 0.0, 0.0]
        self.v = [0.0, 0.0, 0.0]

    @property
    def position(self):
        """Return p_rm [m; NED] (a new array)."""
        return np.array(self.p)

    @property
    def velocity(self):
        """Return v_rm [m/s; NED] (a new array)."""
        return np.array(self.v)

    def reset(self, position, velocity):
        """Start the model at ``position`` [m; NED] and ``velocity`` [m/s; NED]."""
        self.p = np.asarray(position, dtype=float).tolist()
        self.v = np.asarray(velocity, dtype=float).tolist()

    def accel_floats(self, position_cmd, velocity_cmd, accel_cmd):
        """Return :meth:`accel` as a list of floats (the commands sequences of 3 floats)."""
        (kp0, kp1, kp2), (kd0, kd1, kd2) = self._kp, self._kd
        (p0, p1, p2), (v0, v1, v2) = self.p, self.v
        pc0, pc1, pc2 = position_cmd
        vc0, vc1, vc2 = velocity_cmd
        ac0, ac1, ac2 = accel_cmd
        a0 = kp0 * (pc0 - p0) + kd0 * (vc0 - v0) + ac0
        a1 = kp1 * (pc1 - p1) + kd1 * (vc1 - v1) + ac1
        a2 = kp2 * (pc2 - p2) + kd2 * (vc2 - v2) + ac2
        h = np.array((a0, a1))
        n = math.sqrt(float(h @ h))
        limit = self.accel_max_horizontal
        if n > limit:
            s = limit / n
            a0, a1 = a0 * s, a1 * s
        a2 = min(max(a2, -self.accel_max_vertical), self.accel_max_vertical)
        return [a0, a1, a2]

    def accel(self, position_cmd, velocity_cmd, accel_cmd):
        """Return the limited, unhedged a_crm [m/s^2; NED] for the commands (NED SI)."""
        return np.array(self.accel_floats(*(np.asarray(c, dtype=float).tolist() for c in (
            position_cmd, velocity_cmd, accel_cmd))))

    def advance_floats(self, a_crm, a_hedge, dt):
        """:meth:`advance` with ``a_crm`` and ``a_hedge`` sequences of 3 floats."""
        p, v = self.p, self.v
        v = [v[0] + dt * (a_crm[0] - a_hedge[0]), v[1] + dt * (a_crm[1] - a_hedge[1]),
             v[2] + dt * (a_crm[2] - a_hedge[2])]
        self.p = [p[0] + dt * v[0], p[1] + dt * v[1], p[2] + dt * v[2]]
        self.v = v

    def advance(self, a_crm, a_hedge, dt):
        """Integrate the model over ``dt`` [s] with v_rm' = a_crm - a_h (semi-implicit Euler)."""
        self.advance_floats(np.asarray(a_crm, dtype=float).tolist(),
                            np.asarray(a_hedge, dtype=float).tolist(), dt)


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
        q_rm ``[w, x, y, z]`` body -> NED (a copy of the state).
    rates : ndarray, shape (3,)
        w_rm [rad/s; body FRD of q_rm] (a copy).
    q, w : tuple of 4 floats, list of 3 floats
        The state itself, q_rm and w_rm, as the hot path keeps it.

    """

    def __init__(self, kq, kw, rate_max):
        self.kq = np.asarray(kq, dtype=float)
        self.kw = np.asarray(kw, dtype=float)
        self.rate_max = np.asarray(rate_max, dtype=float)
        # Constants of accel, as floats: K_q / K_w, the limits, K_w.
        self._ratio = (self.kq / self.kw).tolist()
        self._rate_min, self._rate_max = (-self.rate_max).tolist(), self.rate_max.tolist()
        self._kw = self.kw.tolist()
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.w = [0.0, 0.0, 0.0]

    @property
    def quaternion(self):
        """Return q_rm (a new array)."""
        return np.array(self.q)

    @property
    def rates(self):
        """Return w_rm [rad/s; body FRD] (a new array)."""
        return np.array(self.w)

    def reset(self, quaternion, rates):
        """Start the model at attitude ``quaternion`` and body ``rates`` [rad/s]."""
        self.q = quat_normalize_floats(quaternion)
        self.w = np.asarray(rates, dtype=float).tolist()

    def accel_floats(self, quaternion_cmd, rates_cmd):
        """Return :meth:`accel` as a list of floats (``rates_cmd`` a sequence of 3 floats)."""
        e0, e1, e2 = quat_error_floats(quaternion_cmd, self.q)
        (k0, k1, k2), (lo0, lo1, lo2), (hi0, hi1, hi2) = self._ratio, self._rate_min, \
            self._rate_max
        (kw0, kw1, kw2), (w0, w1, w2) = self._kw, self.w
        wc0, wc1, wc2 = rates_cmd
        d0 = min(max(k0 * e0 + wc0, lo0), hi0)
        d1 = min(max(k1 * e1 + wc1, lo1), hi1)
        d2 = min(max(k2 * e2 + wc2, lo2), hi2)
        return [kw0 * (d0 - w0), kw1 * (d1 - w1), kw2 * (d2 - w2)]

    def accel(self, quaternion_cmd, rates_cmd):
        """Return the unhedged alpha_crm [rad/s^2; body FRD] towards ``quaternion_cmd``."""
        return np.array(self.accel_floats(quaternion_cmd,
                                          np.asarray(rates_cmd, dtype=float).tolist()))

    def advance_floats(self, alpha_crm, alpha_hedge, dt):
        """:meth:`advance` with ``alpha_crm`` and ``alpha_hedge`` sequences of 3 floats."""
        w = self.w
        self.w = w = [w[0] + dt * (alpha_crm[0] - alpha_hedge[0]),
                      w[1] + dt * (alpha_crm[1] - alpha_hedge[1]),
                      w[2] + dt * (alpha_crm[2] - alpha_hedge[2])]
        self.q = quat_integrate_floats(self.q, w, dt)

    def advance(self, alpha_crm, alpha_hedge, dt):
        """Integrate over ``dt`` [s] with w_rm' = alpha_crm - alpha_h (semi-implicit Euler)."""
        self.advance_floats(np.asarray(alpha_crm, dtype=float).tolist(),
                            np.asarray(alpha_hedge, dtype=float).tolist(), dt)
