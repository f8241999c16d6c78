"""
Compiling the scalar hot paths with numba, bit for bit (ROS-free).

:func:`jit` compiles a function in nopython mode without fastmath and with Python's error
model: every floating-point operation is the IEEE one CPython does, in the source's order (no
contraction into fused multiply-adds, no reassociation), and ``math`` functions call the same
libm, so a compiled function returns the bits of its Python source (``func.py_func``). The
machine code is cached in ``__pycache__`` (``cache=True``). Without numba the functions run as
Python, with the same results.

:func:`fma` is the one deliberate fused multiply-add: :func:`dot3` and the matrix helpers below
write short dot and matrix-vector products as fixed FMA chains, the ones OpenBLAS's SkylakeX
kernels compute for numpy (those of the machine where they were written):

* ``x @ y`` (1-D, length n <= 6): ``fma(x[n-1], y[n-1], ... fma(x[1], y[1], x[0] * y[0]))``;
* ``A.T @ x`` (A a C-ordered 3x3, so the product's matrix is F-ordered): row i of ``A.T`` the
  same chain as a dot product;
* ``A @ x`` (A C-ordered 3x3): ``fma(A[i,2], x[2], fma(A[i,0], x[0], A[i,1] * x[1]))``.

What these chains define is exact and the same on every machine (``py_func`` with the exact
:func:`_fma_py` gives the compiled bits). numpy's own products are not: which kernel OpenBLAS
runs depends on the CPU (and on ``OPENBLAS_CORETYPE``), and its Haswell, Sandybridge or Prescott
kernels fuse in another order or not at all. So compiled code equals numpy's products to rounding
(:func:`dot_rounding_bound`), and bit for bit only where OpenBLAS happens to run the same chain.
The project's promise is bit-identity between its engines and between runs **on one machine**
(both engines call these same functions); across CPUs and BLAS kernels results agree to
rounding (docs/performance.md).

:func:`hypot` is ``math.hypot`` of two numbers. Compiled code's ``math.hypot`` is libm's,
which rounds differently from CPython's own algorithm (the last bit of about 0.2 % of random
arguments); compiled code calling :func:`hypot` runs CPython's algorithm instead (the one of
CPython 3.10 and 3.11, see :func:`_cpython_hypot`), bit for bit where :data:`HYPOT_EXACT`.
:func:`jitable` makes a plain Python function callable from compiled code while it stays plain
Python for Python callers.
"""

import fractions
import math
import platform
import sys

try:
    import numba
    from numba import types
    from numba.extending import intrinsic
except ImportError:  # pragma: no cover - numba is pinned in requirements.lock
    numba = None


def jit(func):
    """Return ``func`` compiled (nopython, no fastmath, cached); itself without numba."""
    if numba is None:
        func.py_func = func
        return func
    return numba.njit(cache=True, fastmath=False, error_model='python')(func)


def jitable(func):
    """Return ``func`` itself, made callable from compiled code (compiled there, inline)."""
    if numba is not None:
        numba.extending.register_jitable(func)
    return func


def _fma_py(a, b, c):
    """Return ``a * b + c`` rounded once (exact rational arithmetic; slow)."""
    return float(fractions.Fraction(a) * fractions.Fraction(b) + fractions.Fraction(c))


if numba is None:
    fma = _fma_py
else:
    @intrinsic
    def _fma(typingctx, a, b, c):
        sig = types.float64(types.float64, types.float64, types.float64)

        def codegen(context, builder, signature, args):
            return builder.fma(*args)
        return sig, codegen

    @numba.extending.overload(_fma_py, jit_options={'cache': True})
    def _fma_overload(a, b, c):
        return lambda a, b, c: _fma(a, b, c)

    fma = _fma_py
    """``a * b + c`` rounded once: the hardware FMA in compiled code, exact Python otherwise."""


_UNIT_ROUNDOFF = 2.0 ** -53


def dot_rounding_bound(x, y):
    """
    Return the most two evaluations of the dot product ``x . y`` can differ by.

    Any evaluation order, with or without fused multiply-adds, is within
    ``gamma_n sum |x_i y_i|`` of the exact value (Higham, *Accuracy and Stability of Numerical
    Algorithms*, 2nd ed., Eq. 3.5), ``gamma_n = n u / (1 - n u)`` with ``u = 2^-53`` and ``n``
    the length; two evaluations (ours and a BLAS kernel's) so differ by at most twice that.
    ``x``, ``y``: 1-D sequences of floats of one length; the bound is in their product's unit.
    """
    n = len(x)
    gamma = n * _UNIT_ROUNDOFF / (1.0 - n * _UNIT_ROUNDOFF)
    total = math.fsum(abs(float(a) * float(b)) for a, b in zip(x, y))
    return 2.0 * gamma * total * (1.0 + 1e-15)   # (and a few ulps for rounding the bound)

@jit
def dot3(x0, x1, x2, y0, y1, y2):
    """Return ``x @ y`` of two 3-vectors as the FMA chain above (numpy's to rounding)."""
    return fma(x2, y2, fma(x1, y1, x0 * y0))


@jit
def matvec3(a, x, out):
    """Write ``A @ x`` (A C-ordered (3, 3), x (3,)) into ``out``, as the FMA chains above."""
    for i in range(3):
        out[i] = fma(a[i, 2], x[2], fma(a[i, 0], x[0], a[i, 1] * x[1]))


@jit
def matvec3_t(a, x, out):
    """Write ``A.T @ x`` (A C-ordered (3, 3), x (3,)) into ``out``, as the FMA chains above."""
    for i in range(3):
        out[i] = fma(a[2, i], x[2], fma(a[1, i], x[1], a[0, i] * x[0]))


HYPOT_EXACT = (numba is not None and sys.version_info[:2] in ((3, 10), (3, 11))
               and platform.machine().lower() in ('x86_64', 'amd64'))
"""
True where compiled :func:`hypot` returns the bits of ``math.hypot``.

CPython 3.10 and 3.11 compute ``math.hypot`` as :func:`_cpython_hypot` does (the form of
bpo-41513, 2020); 3.12 changed the algorithm (python/cpython#102734: the squares' low parts
are summed differently), so there the compiled form may differ in the last bit and callers
keep their Python path. On x86-64 the C compiler that built
CPython had no fused multiply-add to contract into (elsewhere it may have had).
"""

_VELTKAMP = 134217729.0   # 2**27 + 1: splits a double into two halves of 26 and 27 bits


@jit
def _halves(x):
    """Return ``(hi, lo)`` with ``hi + lo == x`` exactly and ``hi`` of 26 significant bits."""
    t = x * _VELTKAMP
    hi = t - (t - x)
    return hi, x - hi


@jit
def _neumaier(total, carry, term):
    """Return ``total + term`` and the carry plus its rounding error (|total| >= |term|)."""
    new = total + term
    return new, carry + ((total - new) + term)


@jit
def _cpython_hypot(x, y):
    """
    Return ``sqrt(x^2 + y^2)`` as CPython 3.10 and 3.11's ``math.hypot(x, y)`` computes it.

    The algorithm (described in CPython's ``Modules/mathmodule.c``, ``vector_norm``; this is
    a rewrite of the method, not of its code): an infinity wins over a NaN, a NaN gives NaN,
    two zeros give 0. Otherwise both magnitudes are scaled by the power of two that brings the
    larger into [0.5, 1), each is split into halves whose products are exact, and the squares'
    parts are summed with compensated (Neumaier) additions onto a running total started at 1
    (so the total always dominates), the high-by-high and cross terms each with its own
    carry, the low-by-low terms into a third sum. The square root of that sum is corrected
    once: the exact square of the root, split the same way, is subtracted with the same
    compensated additions, and half the remainder over the root is added to it (one Newton
    step). If the larger magnitude is subnormal (frexp exponent below -1023), the values are
    divided by it instead and their plain squares summed, without the correction.
    """
    x, y = abs(x), abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    big = y if y > x else x
    if big == 0.0:
        return big
    exponent = math.frexp(big)[1]
    total, c1, c2, c3 = 1.0, 0.0, 0.0, 0.0
    if exponent < -1023:
        q = x / big
        total, c1 = _neumaier(total, c1, q * q)
        q = y / big
        total, c1 = _neumaier(total, c1, q * q)
        return big * math.sqrt(total - 1.0 + c1)
    scale = math.ldexp(1.0, -exponent)
    hi, lo = _halves(x * scale)
    total, c1 = _neumaier(total, c1, hi * hi)
    total, c2 = _neumaier(total, c2, 2.0 * hi * lo)
    c3 += lo * lo
    hi, lo = _halves(y * scale)
    total, c1 = _neumaier(total, c1, hi * hi)
    total, c2 = _neumaier(total, c2, 2.0 * hi * lo)
    c3 += lo * lo
    root = math.sqrt(total - 1.0 + (c1 + c2 + c3))
    hi, lo = _halves(root)
    total, c1 = _neumaier(total, c1, -hi * hi)
    total, c2 = _neumaier(total, c2, -2.0 * hi * lo)
    total, c3 = _neumaier(total, c3, -lo * lo)
    rest = total - 1.0 + (c1 + c2 + c3)
    return (root + rest / (2.0 * root)) / scale


def hypot(x, y):
    """
    Return ``math.hypot(x, y)``; in compiled code CPython's algorithm (:func:`_cpython_hypot`).

    Bit for bit the same in both where :data:`HYPOT_EXACT` (tested).
    """
    return math.hypot(x, y)


if numba is not None:
    @numba.extending.overload(hypot, jit_options={'cache': True})
    def _hypot_overload(x, y):
        return lambda x, y: _cpython_hypot(x, y)
