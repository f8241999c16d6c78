"""
Single-hidden-layer (SHL) neural network and its adaptive update law, ROS-free.

Shared by the guidance law (Moon et al. 2007, Eqs. 10-12: 6 inputs, 8 sigmoids, 1 output)
and the adaptive autopilot (Johnson & Kannan 2005: 18-5-7).

Conventions
-----------
* Input ``mu`` (``n_in``,) **includes the input bias b1 = 1 as its first element**, as in the
  paper's Eq. 11 ``mu = [1, u_d, y_d]`` and the autopilot's 18 inputs. The network does not
  prepend it; :func:`with_bias` builds such a vector. Row 0 of ``V`` therefore holds the
  hidden-layer thresholds.
* ``V`` has shape (``n_in``, ``n_h``); ``W`` has shape (``n_h + 1``, ``n_out``); row 0 of ``W``
  multiplies the hidden bias b2 = 1, which is prepended to the sigmoid outputs:
  ``sigma_bar = [1, sigma_1 .. sigma_nh]``.
* Output ``y = W^T sigma_bar(V^T mu)``, sigmoids ``sigma_i(z) = 1 / (1 + exp(-a_i z))``
  with per-neuron activation potentials ``a_i``.
* Update law (explicit Euler over ``dt``), with ``r`` (``n_out``,) the training signal supplied
  by the caller (guidance: the scalar ``2 e~ P B``; autopilot: ``e^T P B``) and ``damping_w``,
  ``damping_v`` the sigma-modification (constant ``k``) or e-modification (``kappa |e|``) factors::

      Wdot = -Gamma_W [(sigma_bar - sigma' V^T mu) r^T + damping_w W]
      Vdot = -Gamma_V [mu r^T W^T sigma' + damping_v V]

  The sign convention of ``r`` is the caller's business (see the guidance law's Eq. 12 note).

A network of one output (the guidance law's) runs the elementwise parts of its forward pass
and the whole update compiled (:mod:`aff_common.compiled`: :func:`_sigmoid_output`,
:func:`_update_one`): the sigmoids are scipy's ``expit`` (``1 / (1 + exp(-x))``, the same
libm) and the update the numpy form's elementwise operations, bit for bit; ``r^T W^T`` of one
output is exact products plus zero (BLAS turns a -0 product into +0). The output
``W^T sigma_bar`` is a fixed FMA chain (:mod:`aff_common.compiled`), equal to numpy's BLAS dot
product to rounding (bit for bit where OpenBLAS's kernel runs the same chain). ``V^T mu`` stays
numpy's. Several outputs (the autopilot's) keep the numpy form.
"""

import math

import numpy as np
from scipy.special import expit

from .compiled import fma, jit, numba


def with_bias(x):
    """Return ``[1, x...]`` (the b1 bias prepended), as a float array."""
    if type(x) is list and all(type(v) is float for v in x):
        return np.array([1.0, *x])    # the guidance law's form, without the conversions
    return np.concatenate(([1.0], np.asarray(x, dtype=float).ravel()))


def _frobenius(m):
    """Return the Frobenius norm of ``m`` (np.linalg.norm's sum of squares, minus its checks)."""
    flat = m.ravel()
    return math.sqrt(flat @ flat)


@jit
def _sigmoid_output(a, z, w, y, s):
    """
    Write ``y = W^T sigma_bar`` and ``s = sigma`` of one output for ``z = V^T mu``.

    ``a`` (n_h,) activation potentials, ``w`` (n_h + 1, 1) output weights, ``y`` (1,) and
    ``s`` (n_h,) the outputs (numpy's bits).
    """
    acc = w[0, 0] * 1.0
    for i in range(z.size):
        s[i] = 1.0 / (1.0 + math.exp(-(a[i] * z[i])))
        acc = fma(w[i + 1, 0], s[i], acc)
    y[0] = acc


@jit
def _update_one(w, v, mu, z, s, a, r, dt, gamma_w, gamma_v, damping_w, damping_v, w_new,
                v_new):
    """
    Write the new ``W``, ``V`` of a one-output network after one update (numpy's bits).

    The operations of :meth:`ShlNetwork.update`'s numpy form, element by element, in its
    order: ``r`` is the scalar training signal, ``w_new``, ``v_new`` the outputs (shaped as
    ``w``, ``v``), the other arguments as there.
    """
    n_in, n_h = v.shape
    d = np.empty(n_h)
    w_new[0, 0] = w[0, 0] + dt * (-gamma_w * (1.0 * r + damping_w * w[0, 0]))
    for k in range(n_h):
        d[k] = a[k] * s[k] * (1.0 - s[k])
        sb = s[k] - d[k] * z[k]
        w_new[k + 1, 0] = w[k + 1, 0] + dt * (-gamma_w * (sb * r + damping_w * w[k + 1, 0]))
    for k in range(n_h):
        rwd = (r * w[k + 1, 0] + 0.0) * d[k]
        for i in range(n_in):
            v_new[i, k] = v[i, k] + dt * (-gamma_v * (mu[i] * rwd + damping_v * v[i, k]))


def lyapunov_p(a, q):
    """
    Solve ``A^T P + P A = -Q`` for the symmetric P (paper Eq. 13).

    Parameters
    ----------
    a : array_like, shape (n, n) or scalar
        Hurwitz error-dynamics matrix ``A``.
    q : array_like, shape (n, n) or scalar
        Positive definite ``Q``.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``P``; for a scalar ``A = -alpha`` this is ``Q / (2 alpha)``.

    """
    from scipy.linalg import solve_continuous_lyapunov  # here: half a second to import
    a = np.atleast_2d(np.asarray(a, dtype=float))
    q = np.atleast_2d(np.asarray(q, dtype=float))
    # scipy solves a X + X a^H = q; pass a = A^T, q = -Q.
    p = solve_continuous_lyapunov(a.T, -q)
    return 0.5 * (p + p.T)


class ShlNetwork:
    """
    SHL NN ``y = W^T sigma_bar(V^T mu)`` with sigmoid hidden layer and adaptive update.

    Parameters
    ----------
    n_in : int
        Input size **including** the bias element ``mu[0] = 1``.
    activation : array_like, shape (n_h,)
        Activation potentials ``a_i`` > 0 of the hidden sigmoids; use distinct values
        (with ``V(0) = 0`` identical ones keep the neurons identical forever).
    n_out : int
        Output size.
    gamma_w, gamma_v : float
        Learning rates ``Gamma_W``, ``Gamma_V`` (scalars). Units follow the caller's ``r``
        and output units (``Gamma_V`` scales with 1/length^2 when outputs are lengths/s).
    w_norm_max, v_norm_max : float, optional
        Frobenius-norm bounds applied after each update (projection by scaling); ``None`` or
        0 means unbounded.
    w0, v0 : array_like, optional
        Initial weights; zeros by default (the network starts with zero output).

    """

    def __init__(self, n_in, activation, n_out=1, gamma_w=1.0, gamma_v=1.0,
                 w_norm_max=None, v_norm_max=None, w0=None, v0=None):
        self.a = np.asarray(activation, dtype=float).ravel()
        self.n_in = int(n_in)
        self.n_h = self.a.size
        self.n_out = int(n_out)
        self.gamma_w = float(gamma_w)
        self.gamma_v = float(gamma_v)
        self.w_norm_max = w_norm_max or None
        self.v_norm_max = v_norm_max or None
        self.W = (np.zeros((self.n_h + 1, self.n_out)) if w0 is None
                  else np.array(w0, dtype=float).reshape(self.n_h + 1, self.n_out))
        self.V = (np.zeros((self.n_in, self.n_h)) if v0 is None
                  else np.array(v0, dtype=float).reshape(self.n_in, self.n_h))
        # One output: the compiled forms (module docstring); several: numpy's.
        self._compiled = self.n_out == 1 and numba is not None
        if self._compiled:
            warm_up()

    def sigma_bar(self, z):
        """Return ``[1, sigma_1(z_1) .. sigma_nh(z_nh)]`` (``n_h + 1``,)."""
        return np.concatenate(([1.0], expit(self.a * np.asarray(z, dtype=float))))

    def sigma_prime(self, z):
        """
        Return the Jacobian ``d sigma_bar / d z``, shape (``n_h + 1``, ``n_h``).

        The first row (the b2 bias) is zero; below it ``diag(a_i s_i (1 - s_i))``.

        """
        s = expit(self.a * np.asarray(z, dtype=float))
        return np.vstack((np.zeros(self.n_h), np.diag(self.a * s * (1.0 - s))))

    def output(self, mu):
        """Return ``y = W^T sigma_bar(V^T mu)`` (``n_out``,) for input ``mu`` (``n_in``,)."""
        return self.forward(mu)[0]

    def forward(self, mu):
        """
        Return ``(y, trace)``: the output for ``mu`` and what :meth:`update` can reuse.

        ``trace`` is ``(mu, V^T mu, sigma(V^T mu))`` for the current ``V``; passed to
        ``update`` with the same ``mu`` before ``V`` changes, it saves computing them again
        (the same values, so the same update).
        """
        mu = np.asarray(mu, dtype=float)
        z = self.V.T @ mu
        if self._compiled:
            y, s = np.empty(1), np.empty(self.n_h)    # (arrays made here cost less)
            _sigmoid_output(self.a, z, self.W, y, s)
            return y, (mu, z, s)
        s = expit(self.a * z)
        return self.W.T @ np.concatenate(([1.0], s)), (mu, z, s)

    def update(self, mu, r, dt, damping_w=0.0, damping_v=0.0, trace=None):
        """
        Advance the weights by one explicit-Euler step of the update law.

        Parameters
        ----------
        mu : array_like, shape (n_in,)
            Input with ``mu[0] = 1``, the same one used for the output of this step.
        r : array_like, shape (n_out,) or scalar
            Training signal (the caller's ``2 e~ P B`` or ``e^T P B``).
        dt : float
            Step [s].
        damping_w, damping_v : float
            Sigma-modification gains ``k_W``, ``k_V`` or e-modification ``kappa |e|``.
        trace : tuple, optional
            :meth:`forward`'s trace for this ``mu`` and the current ``V``.

        """
        if trace is None:
            mu = np.asarray(mu, dtype=float)
            z = self.V.T @ mu
            s = expit(self.a * z)
        else:
            mu, z, s = trace
        if self._compiled:
            r = float(np.asarray(r, dtype=float).reshape(-1)[0]) if type(r) is not float else r
            w, v = np.empty(self.W.shape), np.empty(self.V.shape)
            _update_one(self.W, self.V, mu, z, s, self.a, r, float(dt), self.gamma_w,
                        self.gamma_v, float(damping_w), float(damping_v), w, v)
            self.W = self._bound(w, self.w_norm_max)
            self.V = self._bound(v, self.v_norm_max)
            return
        r = np.asarray(r, dtype=float).reshape(-1)    # a scalar becomes (1,)
        # sigma' is diag(a s (1 - s)) under a zero row, so its products are elementwise (the
        # same values as the matrix products, whose other terms are exact zeros; for speed).
        d = self.a * s * (1.0 - s)
        sb = np.concatenate(([1.0], s))
        sb[1:] -= d * z                              # sigma_bar - sigma' V^T mu
        rw = r @ self.W.T                            # r^T W^T, (n_h + 1,)
        w_dot = -self.gamma_w * (sb[:, None] * r + damping_w * self.W)
        v_dot = -self.gamma_v * (mu[:, None] * (rw[1:] * d) + damping_v * self.V)
        self.W = self._bound(self.W + dt * w_dot, self.w_norm_max)
        self.V = self._bound(self.V + dt * v_dot, self.v_norm_max)

    @staticmethod
    def _bound(m, limit):
        if limit is None:
            return m
        n = _frobenius(m)
        return m * (limit / n) if n > limit else m

    @property
    def w_norm(self):
        """Frobenius norm of ``W``."""
        return _frobenius(self.W)

    @property
    def v_norm(self):
        """Frobenius norm of ``V``."""
        return _frobenius(self.V)


_warm = []


def warm_up():
    """
    Compile (or load from numba's cache) the one-output forms; return the seconds it took.

    Once per process (later calls return 0); a one-output :class:`ShlNetwork` calls it when
    it is built, so a node does not compile in its first step.
    """
    import time
    if _warm or numba is None:
        return 0.0
    _warm.append(True)
    start = time.perf_counter()
    a, z, w, v = np.ones(2), np.zeros(2), np.zeros((3, 1)), np.zeros((3, 2))
    _sigmoid_output(a, z, w, np.empty(1), np.empty(2))
    _update_one(w, v, np.ones(3), z, np.full(2, 0.5), a, 1.0, 0.01, 1.0, 1.0, 0.0, 0.0,
                np.empty((3, 1)), np.empty((3, 2)))
    return time.perf_counter() - start
